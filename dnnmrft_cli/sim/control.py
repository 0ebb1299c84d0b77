"""The kernel's flight controller (seed section Control_fbl) and the MRFT switch.

At the outer ticks (:func:`outer`): the commanded acceleration of Eq.
outer_loop_controller (PID per horizon-frame axis with velocity and acceleration
feed-forward; the altitude gains are in ``u_thrust`` units and divided by ``k_b``), the
commanded frame ``c_z, c_y, c_x`` and the collective command of Eq.
uz_feedback_linearization. At the inner ticks (:func:`inner`): the rotation-vector
attitude error of Eq. rodrigues_formula and PD on the body rates, then the inverse of
Eq. motor_commands_to_force (:func:`mix`), clipped to ``[0, 1]``.

Overrides (MRFT): ``OV_ROLL``, ``OV_PITCH``, ``OV_YAW`` replace ``u_roll``, ``u_pitch``,
``u_yaw`` (S1), roll and pitch holding the lateral outer loops at a level attitude;
``OV_ALTITUDE`` replaces ``u_thrust`` (S1); ``OV_X`` and ``OV_Y`` replace the x and y
commanded accelerations (S2). A code plus ``OV_ADD`` adds the value to that command
instead (small-signal excitation for the linearisation check).

A tilt limit (``C_TILT``, the largest angle between ``c_z`` and vertical; 0 = none)
scales the horizontal commanded acceleration down when the command would tilt further.
"""

from __future__ import annotations

import math

import numpy as np

from dnnmrft_cli.sim.jit import jit
from dnnmrft_cli.sim.layout import (
    C_AG,
    C_KB,
    C_PITCH,
    C_ROLL,
    C_TILT,
    C_X,
    C_Y,
    C_YAW,
    C_Z,
    KD,
    KI,
    KP,
    OV_ADD,
    OV_ALTITUDE,
    OV_PITCH,
    OV_ROLL,
    OV_X,
    OV_Y,
    OV_YAW,
    R_AX,
    R_COS_YAW,
    R_PX,
    R_SIN_YAW,
    R_VX,
    S_ACC,
    S_INT,
    S_PEST,
    S_RATE,
    S_RB,
    S_RC,
    S_UCMD,
    S_UT,
)
from dnnmrft_cli.sim.rotation import matrix_at, rotation_vector

__all__ = ["inner", "mix", "outer"]


@jit(inline="always")
def outer(  # noqa: C901, PLR0915 - one compiled unit per tick
    v: int,
    t_outer: float,
    ctl: np.ndarray,
    store: np.ndarray,
    ref_row: np.ndarray,
    code: int,
    value: float,
) -> None:
    """Eqs. outer_loop_controller to uz_feedback_linearization at an outer tick."""
    # heading of the body x axis (ZYX yaw): cos and sin straight from the matrix
    r00, r10 = store[v, S_RB], store[v, S_RB + 3]
    norm_h = math.sqrt(r00 * r00 + r10 * r10)
    cps, sps = (r00 / norm_h, r10 / norm_h) if norm_h > 1e-9 else (1.0, 0.0)
    e = (
        ref_row[R_PX] - store[v, S_PEST],
        ref_row[R_PX + 1] - store[v, S_PEST + 1],
        ref_row[R_PX + 2] - store[v, S_PEST + 2],
    )
    ev = (
        ref_row[R_VX] - store[v, S_PEST + 3],
        ref_row[R_VX + 1] - store[v, S_PEST + 4],
        ref_row[R_VX + 2] - store[v, S_PEST + 5],
    )
    add = code > OV_ADD
    if add:
        code -= OV_ADD
    hold_lateral = code in (OV_ROLL, OV_PITCH) and not add
    for c in range(3):
        if hold_lateral and c < 2:
            continue
        store[v, S_INT + c] += e[c] * t_outer
    # horizon frame (yaw-aligned)
    ehx, ehy = cps * e[0] + sps * e[1], -sps * e[0] + cps * e[1]
    vhx, vhy = cps * ev[0] + sps * ev[1], -sps * ev[0] + cps * ev[1]
    ix, iy = store[v, S_INT], store[v, S_INT + 1]
    ihx, ihy = cps * ix + sps * iy, -sps * ix + cps * iy
    ahx = ctl[v, C_X + KP] * ehx + ctl[v, C_X + KI] * ihx + ctl[v, C_X + KD] * vhx
    ahy = ctl[v, C_Y + KP] * ehy + ctl[v, C_Y + KI] * ihy + ctl[v, C_Y + KD] * vhy
    kb = ctl[v, C_KB]
    ahz = ctl[v, C_Z + KP] * e[2] + ctl[v, C_Z + KI] * store[v, S_INT + 2]
    ahz = (ahz + ctl[v, C_Z + KD] * ev[2]) / kb
    if hold_lateral:
        ahx, ahy = 0.0, 0.0
    elif code == OV_X:
        ahx = ahx + value if add else value
    elif code == OV_Y:
        ahy = ahy + value if add else value
    ax = cps * ahx - sps * ahy + ref_row[R_AX]
    ay = sps * ahx + cps * ahy + ref_row[R_AX + 1]
    az = ahz + ref_row[R_AX + 2]
    if (code in (OV_X, OV_Y) and not add) or hold_lateral:  # an MRFT runs about hover
        ax, ay = cps * ahx - sps * ahy, sps * ahx + cps * ahy
    tilt = ctl[v, C_TILT]
    if tilt > 0.0:
        vertical = az + ctl[v, C_AG]
        horizontal = math.sqrt(ax * ax + ay * ay)
        limit = max(vertical, 0.0) * math.tan(tilt)
        if horizontal > limit:
            ax *= limit / horizontal
            ay *= limit / horizontal
    store[v, S_ACC], store[v, S_ACC + 1], store[v, S_ACC + 2] = ax, ay, az
    pcx, pcy, pcz = ax, ay, az + ctl[v, C_AG]
    norm = math.sqrt(pcx * pcx + pcy * pcy + pcz * pcz)
    if norm < 1e-9:  # free fall commanded: keep the thrust axis vertical
        pcx, pcy, pcz, norm = 0.0, 0.0, 1e-9, 1e-9
    czx, czy, czz = pcx / norm, pcy / norm, pcz / norm
    hx, hy = ref_row[R_COS_YAW], ref_row[R_SIN_YAW]
    # c_y = c_z x [cos psi_ref, sin psi_ref, 0]
    cyx, cyy, cyz = -czz * hy, czz * hx, czx * hy - czy * hx
    n = math.sqrt(cyx * cyx + cyy * cyy + cyz * cyz)
    cyx, cyy, cyz = cyx / n, cyy / n, cyz / n
    cxx = cyy * czz - cyz * czy
    cxy = cyz * czx - cyx * czz
    cxz = cyx * czy - cyy * czx
    rc = (cxx, cyx, czx, cxy, cyy, czy, cxz, cyz, czz)
    for c in range(9):
        store[v, S_RC + c] = rc[c]
    ut = kb * norm
    if code == OV_ALTITUDE:
        ut = ut + value if add else value
    store[v, S_UT] = ut


@jit(inline="always")
def inner(
    v: int,
    ctl: np.ndarray,
    store: np.ndarray,
    code: int,
    value: float,
    cmd_out: np.ndarray,
) -> bool:
    """Attitude PD at an inner tick and the inverse mixing; returns True if saturated."""
    rb = matrix_at(store, v, S_RB)
    rc = matrix_at(store, v, S_RC)
    # E = R_B^T R_C: the rotation from the body to the commanded frame, in body axes
    e = (
        rb[0] * rc[0] + rb[3] * rc[3] + rb[6] * rc[6],
        rb[0] * rc[1] + rb[3] * rc[4] + rb[6] * rc[7],
        rb[0] * rc[2] + rb[3] * rc[5] + rb[6] * rc[8],
        rb[1] * rc[0] + rb[4] * rc[3] + rb[7] * rc[6],
        rb[1] * rc[1] + rb[4] * rc[4] + rb[7] * rc[7],
        rb[1] * rc[2] + rb[4] * rc[5] + rb[7] * rc[8],
        rb[2] * rc[0] + rb[5] * rc[3] + rb[8] * rc[6],
        rb[2] * rc[1] + rb[5] * rc[4] + rb[8] * rc[7],
        rb[2] * rc[2] + rb[5] * rc[5] + rb[8] * rc[8],
    )
    ex, ey, ez = rotation_vector(e)
    p, q, r = store[v, S_RATE], store[v, S_RATE + 1], store[v, S_RATE + 2]
    u_roll = ctl[v, C_ROLL + KP] * ex - ctl[v, C_ROLL + KD] * p
    u_pitch = ctl[v, C_PITCH + KP] * ey - ctl[v, C_PITCH + KD] * q
    u_yaw = ctl[v, C_YAW + KP] * ez - ctl[v, C_YAW + KD] * r
    add = code > OV_ADD
    if add:
        code -= OV_ADD
    if code == OV_ROLL:
        u_roll = u_roll + value if add else value
    elif code == OV_PITCH:
        u_pitch = u_pitch + value if add else value
    elif code == OV_YAW:
        u_yaw = u_yaw + value if add else value
    ut = store[v, S_UT]
    store[v, S_UCMD], store[v, S_UCMD + 1] = ut, u_roll
    store[v, S_UCMD + 2], store[v, S_UCMD + 3] = u_pitch, u_yaw
    saturated: bool = mix(ut, u_roll, u_pitch, u_yaw, cmd_out)
    return saturated


@jit(inline="always")
def mix(ut: float, u_roll: float, u_pitch: float, u_yaw: float, cmd_out: np.ndarray) -> bool:
    """Inverse of Eq. motor_commands_to_force with the usual saturation priorities.

    Roll and pitch torque first, then collective thrust, yaw last: roll/pitch are scaled
    down only if they alone exceed the rotors' range, the collective is shifted to fit
    them, and the yaw command is clipped to the room left. Returns True if anything was
    reduced (the rotors are saturated).
    """
    spread = 2.0 * (abs(u_roll) + abs(u_pitch))  # max - min of the roll/pitch part
    saturated = False
    if spread > 1.0:
        scale = 1.0 / spread
        u_roll *= scale
        u_pitch *= scale
        saturated = True
    # rotor signs (Eq. motor_commands_to_force): roll + - - +, pitch + + - -, yaw + - + -
    c0 = u_roll + u_pitch
    c1 = -u_roll + u_pitch
    c2 = -u_roll - u_pitch
    c3 = u_roll - u_pitch
    hi = max(c0, c1, c2, c3) + ut
    lo = min(c0, c1, c2, c3) + ut
    if hi > 1.0:
        ut -= hi - 1.0
        saturated = True
    elif lo < 0.0:
        ut -= lo
        saturated = True
    c0 += ut
    c1 += ut
    c2 += ut
    c3 += ut
    # room for +u_yaw: rotors 0 and 2 go up, 1 and 3 down
    up_room = max(min(1.0 - c0, 1.0 - c2, c1, c3), 0.0)
    down_room = max(min(c0, c2, 1.0 - c1, 1.0 - c3), 0.0)
    if u_yaw > up_room:
        u_yaw = up_room
        saturated = True
    elif u_yaw < -down_room:
        u_yaw = -down_room
        saturated = True
    cmd_out[0] = min(max(c0 + u_yaw, 0.0), 1.0)
    cmd_out[1] = min(max(c1 - u_yaw, 0.0), 1.0)
    cmd_out[2] = min(max(c2 + u_yaw, 0.0), 1.0)
    cmd_out[3] = min(max(c3 - u_yaw, 0.0), 1.0)
    return saturated
