"""The kernel's sensors: delayed, noisy attitude, rates and position, and the MRFT error.

Attitude and body rates are delayed by ``attitude_delay_s``; position and velocity are
sampled at ``position_hz`` and delayed by ``position_delay_s`` (both interpolated in the
ring of past states), with white noise; between position samples the estimate moves with
the sampled velocity (the seed's kinematic filter at IMU rate).
"""

from __future__ import annotations

import math

import numpy as np

from dnnmrft_cli.sim.jit import jit
from dnnmrft_cli.sim.layout import (
    OV_ALTITUDE,
    OV_PITCH,
    OV_ROLL,
    OV_X,
    OV_Y,
    OV_YAW,
    P_N_ATT,
    P_N_POS,
    P_N_RATE,
    P_N_VEL,
    P_TAU_ATT,
    P_TAU_POS,
    R_PX,
    R_PY,
    R_PZ,
    S_ERR,
    S_MEAS_AT,
    S_PEST,
    S_PS,
    S_RATE,
    S_RB,
    S_RC,
    S_TS,
    X_PX,
    X_QW,
    X_QX,
    X_QY,
    X_QZ,
    X_VX,
    X_WX,
    X_WY,
    X_WZ,
)
from dnnmrft_cli.sim.noise import gauss
from dnnmrft_cli.sim.rotation import euler, matrix_at, rotation, wrap

__all__ = ["interpolate_state", "measure"]


@jit(inline="always")
def interpolate_state(
    hist: np.ndarray, v: int, s: float, k_now: int, out: np.ndarray, lo: int, hi: int
) -> None:
    """State slots ``lo:hi`` at (fractional) physics step ``s`` from the ring.

    The quaternion, if among them, is renormalised.
    """
    size = hist.shape[1]
    s = min(max(s, 0.0, float(k_now - size + 2)), float(k_now))
    i = math.floor(s)
    f = s - i
    i0 = i % size
    i1 = (i + 1) % size if i < k_now else i0
    for c in range(lo, hi):
        out[c] = hist[v, i0, c] + f * (hist[v, i1, c] - hist[v, i0, c])
    if lo <= X_QW and hi > X_QZ:
        n = math.sqrt(out[X_QW] ** 2 + out[X_QX] ** 2 + out[X_QY] ** 2 + out[X_QZ] ** 2)
        for c in range(X_QW, X_QZ + 1):
            out[c] /= n


@jit(inline="always")
def measure(  # noqa: PLR0915 - the sensors of one vehicle, one compiled unit
    v: int,
    k: int,
    dt: float,
    pos_div: int,
    par: np.ndarray,
    hist: np.ndarray,
    store: np.ndarray,
    rng: np.ndarray,
    table: np.ndarray,
    ref_row: np.ndarray,
    code: int,
    past: np.ndarray,
) -> None:
    """Sensors at the tick of physics step ``k``: attitude, rates, position estimate.

    ``past`` is scratch space for a state of the ring; ``code`` selects the channel whose
    error the MRFT sees (stored in ``S_ERR``).
    """
    t = k * dt
    interpolate_state(hist, v, k - par[P_TAU_ATT] / dt, k, past, X_QW, X_WZ + 1)
    r = rotation(past[X_QW], past[X_QX], past[X_QY], past[X_QZ])
    n_att, n_rate = par[P_N_ATT], par[P_N_RATE]
    p, q, w = past[X_WX], past[X_WY], past[X_WZ]
    if n_att > 0.0 or n_rate > 0.0:
        # attitude noise: a small rotation n (body axes), R (I + [n]x) to first order
        nx = n_att * gauss(rng, table, v)
        ny = n_att * gauss(rng, table, v)
        nz = n_att * gauss(rng, table, v)
        r = (
            r[0] + r[1] * nz - r[2] * ny,
            r[1] - r[0] * nz + r[2] * nx,
            r[2] + r[0] * ny - r[1] * nx,
            r[3] + r[4] * nz - r[5] * ny,
            r[4] - r[3] * nz + r[5] * nx,
            r[5] + r[3] * ny - r[4] * nx,
            r[6] + r[7] * nz - r[8] * ny,
            r[7] - r[6] * nz + r[8] * nx,
            r[8] + r[6] * ny - r[7] * nx,
        )
        p += n_rate * gauss(rng, table, v)
        q += n_rate * gauss(rng, table, v)
        w += n_rate * gauss(rng, table, v)
    for c in range(9):
        store[v, S_RB + c] = r[c]
    store[v, S_RATE], store[v, S_RATE + 1], store[v, S_RATE + 2] = p, q, w
    k_sample = (k // pos_div) * pos_div
    t_sample = k_sample * dt
    if t_sample > store[v, S_TS] or k == 0:
        interpolate_state(hist, v, k_sample - par[P_TAU_POS] / dt, k, past, X_PX, X_VX + 3)
        n_pos, n_vel = par[P_N_POS], par[P_N_VEL]
        if n_pos > 0.0 or n_vel > 0.0:
            z1, z2, z3 = gauss(rng, table, v), gauss(rng, table, v), gauss(rng, table, v)
            z4, z5, z6 = gauss(rng, table, v), gauss(rng, table, v), gauss(rng, table, v)
        else:
            z1 = z2 = z3 = z4 = z5 = z6 = 0.0
        store[v, S_PS] = past[X_PX] + n_pos * z1
        store[v, S_PS + 1] = past[X_PX + 1] + n_pos * z2
        store[v, S_PS + 2] = past[X_PX + 2] + n_pos * z3
        store[v, S_PS + 3] = past[X_VX] + n_vel * z4
        store[v, S_PS + 4] = past[X_VX + 1] + n_vel * z5
        store[v, S_PS + 5] = past[X_VX + 2] + n_vel * z6
        store[v, S_TS] = t_sample
    age = t - store[v, S_TS]
    for c in range(3):
        store[v, S_PEST + c] = store[v, S_PS + c] + age * store[v, S_PS + 3 + c]
        store[v, S_PEST + 3 + c] = store[v, S_PS + 3 + c]
    # the error the MRFT of the overridden channel sees
    err = 0.0
    if code in (OV_ROLL, OV_PITCH, OV_YAW):
        axis = 0 if code == OV_ROLL else (1 if code == OV_PITCH else 2)
        sp = euler(matrix_at(store, v, S_RC))
        me = euler(r)
        err = wrap(sp[axis] - me[axis])
    elif code == OV_ALTITUDE:
        err = ref_row[R_PZ] - store[v, S_PEST + 2]
    elif code in (OV_X, OV_Y):
        psi = math.atan2(r[3], r[0])
        cy, sy = math.cos(psi), math.sin(psi)
        ex = ref_row[R_PX] - store[v, S_PEST]
        ey = ref_row[R_PY] - store[v, S_PEST + 1]
        err = cy * ex + sy * ey if code == OV_X else -sy * ex + cy * ey
    store[v, S_ERR] = err
    store[v, S_MEAS_AT] = k
