"""The compiled core of the simulator: physics, sensors and the flight controller.

One function, :func:`advance`, moves a batch of vehicles from physics step ``k0`` to
``k1`` (numba, parallel over vehicles). Everything a vehicle carries between calls lives
in arrays, so a caller can stop at any controller tick, read the measured error and
choose a relay output for the next tick (the MRFT switches S1/S2 of seed Fig.
controller_struct) with the package's own MRFT law.

Per physics step (``dt``): the rotor commands issued at the inner ticks reach the
rotors after ``motor_delay_s`` (a ring of past commands, exact sub-step switching
times), each rotor's FOPTD (Eq. actdyn) is integrated exactly, and the rigid body (full
Newton-Euler, Eqs. NEE, ForceB, TorqueB: thrust along ``b_z``, gravity, linear body drag
on airspeed, rotational drag, gyroscopic term) by the second-order Adams-Bashforth
method (Heun's on the first step); the attitude is a unit quaternion.

Sensors: attitude and body rates delayed by ``attitude_delay_s``, position and velocity
sampled at ``position_hz`` and delayed by ``position_delay_s`` (both interpolated in a
ring of past states), with white noise; between position samples the estimate moves
with the sampled velocity (the seed's kinematic filter at IMU rate).

Controller (seed section Control_fbl), at the outer ticks: the commanded acceleration of
Eq. outer_loop_controller (PID per horizon-frame axis with velocity and acceleration
feed-forward; the altitude gains are in ``u_thrust`` units and divided by ``k_b``), the
commanded frame ``c_z, c_y, c_x`` and the collective command of Eq.
uz_feedback_linearization; at the inner ticks: the rotation-vector attitude error of Eq.
rodrigues_formula (both singularities handled) and PD on the body rates, then the
inverse of Eq. motor_commands_to_force, clipped to ``[0, 1]``.

Overrides (MRFT): code 1-3 replaces ``u_roll``, ``u_pitch``, ``u_yaw`` and holds the
lateral outer loops at a level attitude (S1); 4 replaces ``u_thrust`` (S1, altitude);
5 and 6 replace the x and y commanded accelerations (S2). Codes 11-16 add the value to
that command instead (small-signal excitation for the linearisation check), and a
negative code only selects the channel whose error is measured.

A tilt limit (``C_TILT``, the largest angle between ``c_z`` and vertical; 0 = none)
scales the horizontal commanded acceleration down when the command would tilt further.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange  # type: ignore[import-untyped]

__all__ = [
    "GAUSS_TABLE_SIZE",
    "LOG_COLUMNS",
    "NCTL",
    "NPAR",
    "NSTATE",
    "NSTORE",
    "STATUS",
    "advance",
    "gust_tables",
]

# -- parameter vector (per vehicle, per payload state) -----------------------------------------
P_MASS, P_MLAT, P_JX, P_JY, P_JZ, P_FMAX, P_ARM_R, P_ARM_P, P_CTAU = range(9)
P_TPROP, P_TAU_MOT, P_DX, P_DY, P_DZ, P_LX, P_LY, P_LZ = range(9, 17)
P_TAU_ATT, P_TAU_POS, P_N_ATT, P_N_RATE, P_N_POS, P_N_VEL, P_G = range(17, 24)
NPAR = 24

# -- controller vector ---------------------------------------------------------------------------
# kp, ki, kd for x, y, z (u_thrust units), roll, pitch, yaw; k_b; a_g
C_X, C_Y, C_Z, C_ROLL, C_PITCH, C_YAW = 0, 3, 6, 9, 12, 15
C_KB, C_AG, C_TILT = 18, 19, 20
NCTL = 21

# -- rigid-body state ----------------------------------------------------------------------------
# p (3), v (3), q (w, x, y, z), omega (3), rotor thrust fractions (4); then the body
# derivative of the previous step (13) and a flag that it is valid (Adams-Bashforth 2)
NSTATE = 31
_PREV = 17
_HAVE_PREV = 30
NHIST = 13

# -- controller/sensor store ---------------------------------------------------------------------
S_INT = 0  # position error integral, world (3)
S_RC = 3  # commanded frame, row-major (9)
S_UT = 12  # collective command
S_ACC = 13  # commanded acceleration, world (3)
S_PS = 16  # last position sample: p (3), v (3)
S_TS = 22  # time of the last position sample
S_PEST = 23  # position estimate (3), velocity estimate (3)
S_RATE = 32  # measured body rates (3)
S_ERR = 35  # error of the overridden channel at the last measurement
S_MEAS_AT = 36  # physics step of the last measurement
S_UCMD = 37  # u_thrust, u_roll, u_pitch, u_yaw (4)
S_SAT = 41  # physics steps with a saturated rotor
S_SATLOG = 42  # a rotor saturated since the last log row
S_FAIL_T = 43  # time of failure
S_HOVER_C = 44  # initial rotor command
S_RB = 45  # measured attitude, row-major rotation matrix (9)
NSTORE = 54

#: Samples in the table of normals the sensor noise is drawn from (a power of two).
GAUSS_TABLE_SIZE = 1 << 13
#: Vehicle status codes.
STATUS = {0: "ok", 1: "diverged", 2: "ground contact", 3: "tilt beyond 80 deg", 4: "non-finite"}

#: Columns of a log row.
LOG_COLUMNS = (
    "t",
    "x", "y", "z", "roll", "pitch", "yaw",
    "x_ref", "y_ref", "z_ref", "yaw_ref_traj",
    "roll_ref", "pitch_ref", "yaw_ref",
    "u_thrust", "u_roll", "u_pitch", "u_yaw",
    "a_x", "a_y", "a_z",
    "mrft",
    "true_x", "true_y", "true_z", "true_vx", "true_vy", "true_vz",
    "true_roll", "true_pitch", "true_yaw",
    "saturated",
)  # fmt: skip
NLOG = len(LOG_COLUMNS)
_COS_80 = math.cos(math.radians(80.0))
_HUGE = 1e300


@njit(cache=True, inline="always", error_model="numpy")
def _gauss(rng: np.ndarray, table: np.ndarray, v: int) -> float:
    """A standard normal: a draw from ``table`` (i.i.d. normals) at a xorshift64* index.

    The table (:data:`GAUSS_TABLE_SIZE` samples, shared by all vehicles) makes a draw a
    few nanoseconds instead of a logarithm and a square root; draws are independent, each
    uniform over the table, so the noise is white with the table's (normal) distribution.
    """
    x = rng[v]
    x ^= x >> np.uint64(12)
    x ^= x << np.uint64(25)
    x ^= x >> np.uint64(27)
    rng[v] = x
    i = ((x * np.uint64(2685821657736338717)) >> np.uint64(40)) & np.uint64(table.size - 1)
    value: float = table[i]
    return value


@njit(cache=True, inline="always", error_model="numpy")
def _rot(qw: float, qx: float, qy: float, qz: float) -> tuple[float, ...]:
    return (
        1.0 - 2.0 * (qy * qy + qz * qz), 2.0 * (qx * qy - qw * qz), 2.0 * (qx * qz + qw * qy),
        2.0 * (qx * qy + qw * qz), 1.0 - 2.0 * (qx * qx + qz * qz), 2.0 * (qy * qz - qw * qx),
        2.0 * (qx * qz - qw * qy), 2.0 * (qy * qz + qw * qx), 1.0 - 2.0 * (qx * qx + qy * qy),
    )  # fmt: skip


@njit(cache=True, inline="always", error_model="numpy")
def _euler(r: tuple[float, ...]) -> tuple[float, float, float]:
    """ZYX Euler angles (roll, pitch, yaw) of a row-major rotation matrix."""
    s = min(1.0, max(-1.0, -r[6]))
    return math.atan2(r[7], r[8]), math.asin(s), math.atan2(r[3], r[0])


@njit(cache=True, inline="always", error_model="numpy")
def _rotation_vector(e: tuple[float, ...]) -> tuple[float, float, float]:
    """Inverse Rodrigues formula (Eq. rodrigues_formula), both singularities handled."""
    c = min(1.0, max(-1.0, 0.5 * (e[0] + e[4] + e[8] - 1.0)))
    vx, vy, vz = e[7] - e[5], e[2] - e[6], e[3] - e[1]
    delta = math.acos(c)
    if delta < 1e-4:  # small angle: delta / (2 sin delta) -> 1/2
        return 0.5 * vx, 0.5 * vy, 0.5 * vz
    if delta > math.pi - 1e-3:  # near pi: the axis from the symmetric part
        # R_ii = c + (1 - c) n_i^2 (exact); the antisymmetric part is too small to divide
        w = 1.0 / (1.0 - c)
        ax = math.sqrt(max(0.0, (e[0] - c) * w))
        ay = math.sqrt(max(0.0, (e[4] - c) * w))
        az = math.sqrt(max(0.0, (e[8] - c) * w))
        # signs relative to the largest component (R_ij + R_ji = 2 (1 - c) n_i n_j), then
        # the sign of that one from the antisymmetric part (2 sin(delta) n)
        if ax >= ay and ax >= az:
            ay = math.copysign(ay, e[1] + e[3])
            az = math.copysign(az, e[2] + e[6])
            flip = vx < 0.0
        elif ay >= az:
            ax = math.copysign(ax, e[1] + e[3])
            az = math.copysign(az, e[5] + e[7])
            flip = vy < 0.0
        else:
            ax = math.copysign(ax, e[2] + e[6])
            ay = math.copysign(ay, e[5] + e[7])
            flip = vz < 0.0
        n = math.sqrt(ax * ax + ay * ay + az * az)
        k = -delta / n if flip else delta / n
        return k * ax, k * ay, k * az
    k = delta / (2.0 * math.sin(delta))
    return k * vx, k * vy, k * vz


@njit(cache=True, inline="always", error_model="numpy")
def _deriv(
    x: np.ndarray,
    f1: float,
    f2: float,
    f3: float,
    f4: float,
    par: np.ndarray,
    wx: float,
    wy: float,
    wz: float,
    out: np.ndarray,
) -> None:
    qw, qx, qy, qz = x[6], x[7], x[8], x[9]
    r = _rot(qw, qx, qy, qz)
    fmax = par[P_FMAX]
    thrust = fmax * (f1 + f2 + f3 + f4)
    ax, ay, az = x[3] - wx, x[4] - wy, x[5] - wz
    bx = -par[P_DX] * (r[0] * ax + r[3] * ay + r[6] * az)
    by = -par[P_DY] * (r[1] * ax + r[4] * ay + r[7] * az)
    bz = -par[P_DZ] * (r[2] * ax + r[5] * ay + r[8] * az)
    fx = thrust * r[2] + r[0] * bx + r[1] * by + r[2] * bz
    fy = thrust * r[5] + r[3] * bx + r[4] * by + r[5] * bz
    fz = thrust * r[8] + r[6] * bx + r[7] * by + r[8] * bz - par[P_MASS] * par[P_G]
    out[0], out[1], out[2] = x[3], x[4], x[5]
    out[3] = fx / par[P_MLAT]
    out[4] = fy / par[P_MLAT]
    out[5] = fz / par[P_MASS]
    p, q, s = x[10], x[11], x[12]
    jx, jy, jz = par[P_JX], par[P_JY], par[P_JZ]
    tx = par[P_ARM_R] * fmax * (f1 - f2 - f3 + f4) - par[P_LX] * p
    ty = par[P_ARM_P] * fmax * (f1 + f2 - f3 - f4) - par[P_LY] * q
    tz = par[P_CTAU] * fmax * (f1 - f2 + f3 - f4) - par[P_LZ] * s
    out[10] = (tx - (q * jz * s - s * jy * q)) / jx
    out[11] = (ty - (s * jx * p - p * jz * s)) / jy
    out[12] = (tz - (p * jy * q - q * jx * p)) / jz
    out[6] = -0.5 * (qx * p + qy * q + qz * s)
    out[7] = 0.5 * (qw * p + qy * s - qz * q)
    out[8] = 0.5 * (qw * q + qz * p - qx * s)
    out[9] = 0.5 * (qw * s + qx * q - qy * p)


@njit(cache=True, inline="always", error_model="numpy")
def _wind(
    v: int,
    t: float,
    px: float,
    py: float,
    pz: float,
    wind: np.ndarray,
    wind_dt: float,
    fans: np.ndarray,
) -> tuple[float, float, float]:
    n = wind.shape[1]
    s = t * (1.0 / wind_dt)
    i = min(max(math.floor(s), 0), n - 2) if n > 1 else 0
    if n > 1:
        f = min(max(s - i, 0.0), 1.0)
        wx = wind[v, i, 0] + f * (wind[v, i + 1, 0] - wind[v, i, 0])
        wy = wind[v, i, 1] + f * (wind[v, i + 1, 1] - wind[v, i, 1])
        wz = wind[v, i, 2] + f * (wind[v, i + 1, 2] - wind[v, i, 2])
    else:
        wx, wy, wz = wind[v, 0, 0], wind[v, 0, 1], wind[v, 0, 2]
    for j in range(fans.shape[1]):
        # a fan: centre (3), unit direction (3), speed, jet radius (1/e^2 half-width)
        rx, ry, rz = px - fans[v, j, 0], py - fans[v, j, 1], pz - fans[v, j, 2]
        along = rx * fans[v, j, 3] + ry * fans[v, j, 4] + rz * fans[v, j, 5]
        if along > 0.0:
            radial2 = max(rx * rx + ry * ry + rz * rz - along * along, 0.0)
            w = fans[v, j, 6] * math.exp(-2.0 * radial2 / (fans[v, j, 7] * fans[v, j, 7]))
            wx += w * fans[v, j, 3]
            wy += w * fans[v, j, 4]
            wz += w * fans[v, j, 5]
    return wx, wy, wz


@njit(cache=True, inline="always", error_model="numpy")
def _interp_state(
    hist: np.ndarray, v: int, s: float, k_now: int, out: np.ndarray, lo: int, hi: int
) -> None:
    """State components ``lo:hi`` at (fractional) physics step ``s`` from the ring.

    The quaternion (6:10), if among them, is renormalised.
    """
    size = hist.shape[1]
    s = min(max(s, 0.0, float(k_now - size + 2)), float(k_now))
    i = math.floor(s)
    f = s - i
    i0 = i % size
    i1 = (i + 1) % size if i < k_now else i0
    for c in range(lo, hi):
        out[c] = hist[v, i0, c] + f * (hist[v, i1, c] - hist[v, i0, c])
    if lo <= 6 and hi >= 10:
        n = math.sqrt(out[6] ** 2 + out[7] ** 2 + out[8] ** 2 + out[9] ** 2)
        for c in range(6, 10):
            out[c] /= n


@njit(cache=True, inline="always", error_model="numpy")
def _matrix(store: np.ndarray, v: int, b: int) -> tuple[float, ...]:
    """The row-major 3x3 matrix at ``store[v, b:b + 9]`` as a tuple (no array view)."""
    return (
        store[v, b], store[v, b + 1], store[v, b + 2],
        store[v, b + 3], store[v, b + 4], store[v, b + 5],
        store[v, b + 6], store[v, b + 7], store[v, b + 8],
    )  # fmt: skip


@njit(cache=True, inline="always", error_model="numpy")
def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@njit(cache=True, inline="always", error_model="numpy")
def _measure(  # noqa: PLR0915 - the sensors of one vehicle, one compiled unit
    v: int,
    k: int,
    dt: float,
    pos_div: int,
    par: np.ndarray,
    hist: np.ndarray,
    store: np.ndarray,
    rng: np.ndarray,
    gauss: np.ndarray,
    ref_row: np.ndarray,
    code: int,
    tmp: np.ndarray,
) -> None:
    """Sensors at the tick of physics step ``k``: attitude, rates, position estimate."""
    t = k * dt
    _interp_state(hist, v, k - par[P_TAU_ATT] / dt, k, tmp, 6, 13)
    r = _rot(tmp[6], tmp[7], tmp[8], tmp[9])
    n_att, n_rate = par[P_N_ATT], par[P_N_RATE]
    p, q, w = tmp[10], tmp[11], tmp[12]
    if n_att > 0.0 or n_rate > 0.0:
        # attitude noise: a small rotation n (body axes), R (I + [n]x) to first order
        nx = n_att * _gauss(rng, gauss, v)
        ny = n_att * _gauss(rng, gauss, v)
        nz = n_att * _gauss(rng, gauss, v)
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
        p += n_rate * _gauss(rng, gauss, v)
        q += n_rate * _gauss(rng, gauss, v)
        w += n_rate * _gauss(rng, gauss, v)
    for c in range(9):
        store[v, S_RB + c] = r[c]
    store[v, S_RATE], store[v, S_RATE + 1], store[v, S_RATE + 2] = p, q, w
    k_sample = (k // pos_div) * pos_div
    t_sample = k_sample * dt
    if t_sample > store[v, S_TS] or k == 0:
        _interp_state(hist, v, k_sample - par[P_TAU_POS] / dt, k, tmp, 0, 6)
        n_pos, n_vel = par[P_N_POS], par[P_N_VEL]
        if n_pos > 0.0 or n_vel > 0.0:
            z1, z2, z3 = _gauss(rng, gauss, v), _gauss(rng, gauss, v), _gauss(rng, gauss, v)
            z4, z5, z6 = _gauss(rng, gauss, v), _gauss(rng, gauss, v), _gauss(rng, gauss, v)
        else:
            z1 = z2 = z3 = z4 = z5 = z6 = 0.0
        store[v, S_PS] = tmp[0] + n_pos * z1
        store[v, S_PS + 1] = tmp[1] + n_pos * z2
        store[v, S_PS + 2] = tmp[2] + n_pos * z3
        store[v, S_PS + 3] = tmp[3] + n_vel * z4
        store[v, S_PS + 4] = tmp[4] + n_vel * z5
        store[v, S_PS + 5] = tmp[5] + n_vel * z6
        store[v, S_TS] = t_sample
    age = t - store[v, S_TS]
    for c in range(3):
        store[v, S_PEST + c] = store[v, S_PS + c] + age * store[v, S_PS + 3 + c]
        store[v, S_PEST + 3 + c] = store[v, S_PS + 3 + c]
    # the error the MRFT of the overridden channel sees
    err = 0.0
    if code in (1, 2, 3):
        sp = _euler(_matrix(store, v, S_RC))
        me = _euler(r)
        err = _wrap(sp[code - 1] - me[code - 1])
    elif code == 4:
        err = ref_row[2] - store[v, S_PEST + 2]
    elif code in (5, 6):
        psi = math.atan2(r[3], r[0])
        cy, sy = math.cos(psi), math.sin(psi)
        ex = ref_row[0] - store[v, S_PEST]
        ey = ref_row[1] - store[v, S_PEST + 1]
        err = cy * ex + sy * ey if code == 5 else -sy * ex + cy * ey
    store[v, S_ERR] = err
    store[v, S_MEAS_AT] = k


@njit(cache=True, inline="always", error_model="numpy")
def _outer(  # noqa: C901, PLR0915 - one compiled unit per tick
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
        ref_row[0] - store[v, S_PEST],
        ref_row[1] - store[v, S_PEST + 1],
        ref_row[2] - store[v, S_PEST + 2],
    )
    ev = (
        ref_row[3] - store[v, S_PEST + 3],
        ref_row[4] - store[v, S_PEST + 4],
        ref_row[5] - store[v, S_PEST + 5],
    )
    add = code > 10
    if add:
        code -= 10
    hold_lateral = code in (1, 2) and not add
    for c in range(3):
        if hold_lateral and c < 2:
            continue
        store[v, S_INT + c] += e[c] * t_outer
    # horizon frame (yaw-aligned)
    ehx, ehy = cps * e[0] + sps * e[1], -sps * e[0] + cps * e[1]
    vhx, vhy = cps * ev[0] + sps * ev[1], -sps * ev[0] + cps * ev[1]
    ix, iy = store[v, S_INT], store[v, S_INT + 1]
    ihx, ihy = cps * ix + sps * iy, -sps * ix + cps * iy
    ahx = ctl[v, C_X] * ehx + ctl[v, C_X + 1] * ihx + ctl[v, C_X + 2] * vhx
    ahy = ctl[v, C_Y] * ehy + ctl[v, C_Y + 1] * ihy + ctl[v, C_Y + 2] * vhy
    kb = ctl[v, C_KB]
    ahz = (ctl[v, C_Z] * e[2] + ctl[v, C_Z + 1] * store[v, S_INT + 2] + ctl[v, C_Z + 2] * ev[2])
    ahz /= kb
    if hold_lateral:
        ahx, ahy = 0.0, 0.0
    elif code == 5:
        ahx = ahx + value if add else value
    elif code == 6:
        ahy = ahy + value if add else value
    ax = cps * ahx - sps * ahy + ref_row[6]
    ay = sps * ahx + cps * ahy + ref_row[7]
    az = ahz + ref_row[8]
    if (code in (5, 6) and not add) or hold_lateral:  # an MRFT runs about hover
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
    hx, hy = ref_row[10], ref_row[11]  # cos and sin of the reference yaw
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
    if code == 4:
        ut = ut + value if add else value
    store[v, S_UT] = ut


@njit(cache=True, inline="always", error_model="numpy")
def _inner(
    v: int,
    ctl: np.ndarray,
    store: np.ndarray,
    code: int,
    value: float,
    cmd_out: np.ndarray,
) -> bool:
    """Attitude PD at an inner tick and the inverse mixing; returns True if saturated."""
    rb = _matrix(store, v, S_RB)
    rc = _matrix(store, v, S_RC)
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
    ex, ey, ez = _rotation_vector(e)
    p, q, r = store[v, S_RATE], store[v, S_RATE + 1], store[v, S_RATE + 2]
    u_roll = ctl[v, C_ROLL] * ex - ctl[v, C_ROLL + 2] * p
    u_pitch = ctl[v, C_PITCH] * ey - ctl[v, C_PITCH + 2] * q
    u_yaw = ctl[v, C_YAW] * ez - ctl[v, C_YAW + 2] * r
    add = code > 10
    if add:
        code -= 10
    if code == 1:
        u_roll = u_roll + value if add else value
    elif code == 2:
        u_pitch = u_pitch + value if add else value
    elif code == 3:
        u_yaw = u_yaw + value if add else value
    ut = store[v, S_UT]
    store[v, S_UCMD], store[v, S_UCMD + 1] = ut, u_roll
    store[v, S_UCMD + 2], store[v, S_UCMD + 3] = u_pitch, u_yaw
    return _mix(ut, u_roll, u_pitch, u_yaw, cmd_out)


@njit(cache=True, inline="always", error_model="numpy")
def _mix(ut: float, u_roll: float, u_pitch: float, u_yaw: float, cmd_out: np.ndarray) -> bool:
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


@njit(cache=True, inline="always", error_model="numpy")
def _motor(f: float, c0: float, c1: float, e1: float, e2: float) -> float:
    """Exact FOPTD rotor: input ``c0`` then ``c1``, with decay factors ``e1``, ``e2``."""
    f = c0 + (f - c0) * e1
    return c1 + (f - c1) * e2


@njit(cache=True, parallel=True, error_model="numpy")
def gust_tables(
    mean: np.ndarray,
    sigma: np.ndarray,
    a: np.ndarray,
    ramp_steps: np.ndarray,
    n: int,
    rng: np.ndarray,
    gauss: np.ndarray,
) -> np.ndarray:
    """Wind samples ``(rows, n, 3)``: ``mean`` plus AR(1) gusts, smoothly ramped in.

    Per row and axis ``g[0] ~ N(0, sigma^2)``, ``g[i] = a g[i-1] + sigma sqrt(1 - a^2) z``
    (the Dryden longitudinal form sampled exactly); the sum is multiplied by the
    smoothstep of ``i / ramp_steps`` (1 when ``ramp_steps`` is 0).
    """
    rows = mean.shape[0]
    out = np.empty((rows, n, 3))
    for r in prange(rows):
        scale = sigma[r] * math.sqrt(max(1.0 - a[r] * a[r], 0.0))
        for c in range(3):
            g = sigma[r] * _gauss(rng, gauss, r) if sigma[r] > 0.0 else 0.0
            for i in range(n):
                if i > 0 and sigma[r] > 0.0:
                    g = a[r] * g + scale * _gauss(rng, gauss, r)
                x = min(i / ramp_steps[r], 1.0) if ramp_steps[r] > 0.0 else 1.0
                out[r, i, c] = (mean[r, c] + g) * (x * x * (3.0 - 2.0 * x))
    return out


# Contraction, reassociation and fast functions, no "no-NaN" assumption. Under these
# flags LLVM folds ``math.isfinite`` to True, so the failure check tests with ordered
# comparisons, which are false for NaN (``tests/sim/test_flight.py`` checks it).
_FASTMATH = {"nsz", "arcp", "contract", "afn", "reassoc"}


@njit(cache=True, parallel=True, fastmath=_FASTMATH, error_model="numpy")
def advance(  # noqa: C901, PLR0912, PLR0915 - the whole loop, kept in one compiled unit
    k0: int,
    k1: int,
    dt: float,
    divisions: np.ndarray,
    params: np.ndarray,
    switch_t: np.ndarray,
    ctl: np.ndarray,
    ref: np.ndarray,
    wind: np.ndarray,
    wind_dt: float,
    fans: np.ndarray,
    state: np.ndarray,
    hist: np.ndarray,
    cmd_ring: np.ndarray,
    store: np.ndarray,
    rng: np.ndarray,
    gauss: np.ndarray,
    status: np.ndarray,
    override_code: np.ndarray,
    override_value: np.ndarray,
    log: np.ndarray,
    div_dist: float,
) -> None:
    """Advance every vehicle from physics step ``k0`` to ``k1`` (see the module docstring).

    ``divisions`` = (physics steps per inner tick, inner ticks per outer tick, physics
    steps per position sample, inner ticks per log row). ``ref`` holds one row per outer
    tick: reference position, velocity, acceleration (world), yaw, and the yaw's cosine
    and sine. At ``k1`` (a tick)
    the sensors are read and the overridden channel's error stored, so the caller can
    choose the next override value before the controller runs there.
    """
    inner_div, outer_div = divisions[0], divisions[1]
    pos_div, log_every = divisions[2], divisions[3]
    t_inner = inner_div * dt
    inv_inner = 1.0 / t_inner
    t_outer = outer_div * t_inner
    n_ref = ref.shape[0]
    ring = cmd_ring.shape[1]
    for v in prange(state.shape[0]):
        if status[v] != 0:
            continue
        x = state[v]
        d1 = np.empty(NSTATE)
        d2 = np.empty(NSTATE)
        xp = np.empty(NSTATE)
        tmp = np.empty(NHIST)
        cmd = np.empty(4)
        f_start = np.empty(4)
        par = np.empty(NPAR)
        loaded = -1
        code = max(override_code[v], 0)  # < 0: measure that channel's error only
        mcode = abs(override_code[v])
        value = override_value[v]
        wx, wy, wz = _wind(v, k0 * dt, x[0], x[1], x[2], wind, wind_dt, fans)
        for k in range(k0, k1 + 1):
            t = k * dt
            phase = 1 if t >= switch_t[v] else 0
            if phase != loaded:  # a private copy: no shared array views in the loop
                for c in range(NPAR):
                    par[c] = params[v, phase, c]
                loaded = phase
            on_tick = k % inner_div == 0
            if k == k1 and not on_tick:
                break
            if on_tick:
                tick = k // inner_div
                ref_row = ref[min((tick // outer_div), n_ref - 1)]
                # the wind is sampled at the inner rate and held for its physics steps
                wx, wy, wz = _wind(v, t, x[0], x[1], x[2], wind, wind_dt, fans)
                if store[v, S_MEAS_AT] != k:
                    _measure(v, k, dt, pos_div, par, hist, store, rng, gauss, ref_row, mcode, tmp)
                if k == k1:
                    break
                if tick % outer_div == 0:
                    _outer(v, t_outer, ctl, store, ref_row, code, value)
                sat = _inner(v, ctl, store, code, value, cmd)
                for i in range(4):
                    cmd_ring[v, tick % ring, i] = cmd[i]
                if sat:  # the command of this tick is clipped for one inner period
                    store[v, S_SATLOG] = 1.0
                    store[v, S_SAT] += inner_div
                # failure checks on the true state
                r22 = 1.0 - 2.0 * (x[7] * x[7] + x[8] * x[8])  # b_z . i_z
                err2 = (x[0] - ref_row[0]) ** 2 + (x[1] - ref_row[1]) ** 2
                err2 += (x[2] - ref_row[2]) ** 2
                failed = 0
                if not (err2 < _HUGE and abs(r22) < 2.0):  # NaN or infinity
                    failed = 4
                elif x[2] < 0.0:
                    failed = 2
                elif r22 < _COS_80:
                    failed = 3
                elif err2 > div_dist * div_dist:
                    failed = 1
                if tick % log_every == 0 and tick // log_every < log.shape[1]:
                    li = tick // log_every
                    log[v, li, 0] = t
                    me = _euler(_matrix(store, v, S_RB))
                    for c in range(3):
                        log[v, li, 1 + c] = store[v, S_PEST + c]
                        log[v, li, 4 + c] = me[c]
                        log[v, li, 7 + c] = ref_row[c]
                    log[v, li, 10] = ref_row[9]
                    sp = _euler(_matrix(store, v, S_RC))
                    log[v, li, 11], log[v, li, 12], log[v, li, 13] = sp[0], sp[1], sp[2]
                    for c in range(4):
                        log[v, li, 14 + c] = store[v, S_UCMD + c]
                    for c in range(3):
                        log[v, li, 18 + c] = store[v, S_ACC + c]
                        log[v, li, 22 + c] = x[c]
                        log[v, li, 25 + c] = x[3 + c]
                    log[v, li, 21] = code if code <= 10 else 0
                    tr = _euler(_rot(x[6], x[7], x[8], x[9]))
                    log[v, li, 28], log[v, li, 29], log[v, li, 30] = tr[0], tr[1], tr[2]
                    log[v, li, 31] = store[v, S_SATLOG]
                    store[v, S_SATLOG] = 0.0
                if failed:
                    status[v] = failed
                    store[v, S_FAIL_T] = t
                    break
            # -- physics step [t, t + dt] --------------------------------------------------
            tau = par[P_TAU_MOT]
            j0 = math.floor((t - tau) * inv_inner + 1e-9)
            j1 = math.floor((t + dt - tau) * inv_inner - 1e-9)
            tp = par[P_TPROP]
            if j1 != j0:
                h1 = (j1 * t_inner + tau) - t
                e1 = math.exp(-h1 / tp)
                e2 = math.exp(-(dt - h1) / tp)
            else:
                e1 = 1.0
                e2 = math.exp(-dt / tp)
            for i in range(4):
                c0 = cmd_ring[v, j0 % ring, i] if j0 >= 0 else store[v, S_HOVER_C]
                c1 = cmd_ring[v, j1 % ring, i] if j1 >= 0 else store[v, S_HOVER_C]
                f_start[i] = x[13 + i]
                x[13 + i] = _motor(x[13 + i], c0, c1, e1, e2)
            _deriv(x, f_start[0], f_start[1], f_start[2], f_start[3], par, wx, wy, wz, d1)
            if x[_HAVE_PREV] > 0.0:  # Adams-Bashforth 2: one evaluation per step
                for c in range(13):
                    x[c] += dt * (1.5 * d1[c] - 0.5 * x[_PREV + c])
                    x[_PREV + c] = d1[c]
            else:  # first step: Heun
                for c in range(13):
                    xp[c] = x[c] + dt * d1[c]
                _deriv(xp, x[13], x[14], x[15], x[16], par, wx, wy, wz, d2)
                for c in range(13):
                    x[c] += 0.5 * dt * (d1[c] + d2[c])
                    x[_PREV + c] = d1[c]
                x[_HAVE_PREV] = 1.0
            n = math.sqrt(x[6] ** 2 + x[7] ** 2 + x[8] ** 2 + x[9] ** 2)
            for c in range(6, 10):
                x[c] /= n
            slot = (k + 1) % hist.shape[1]
            for c in range(NHIST):
                hist[v, slot, c] = x[c]
