"""The physics of the kernel: rigid body, rotors and the air the vehicle flies in.

:func:`derivative` is the full Newton-Euler body (Eqs. NEE, ForceB, TorqueB: thrust
along ``b_z``, gravity, linear body drag on airspeed, rotational drag, gyroscopic term)
with a unit-quaternion attitude; :func:`rotor` the exact FOPTD step of a rotor (Eq.
actdyn); :func:`air_velocity` the wind (a gust table plus fan jets) at a point.
"""

from __future__ import annotations

import math

import numpy as np

from dnnmrft_cli.sim.jit import jit
from dnnmrft_cli.sim.layout import (
    F_CENTRE,
    F_DIRECTION,
    F_RADIUS,
    F_SPEED,
    P_ARM_P,
    P_ARM_R,
    P_CTAU,
    P_DX,
    P_DY,
    P_DZ,
    P_FMAX,
    P_G,
    P_JX,
    P_JY,
    P_JZ,
    P_LX,
    P_LY,
    P_LZ,
    P_MASS,
    P_MLAT,
    X_PX,
    X_PY,
    X_PZ,
    X_QW,
    X_QX,
    X_QY,
    X_QZ,
    X_VX,
    X_VY,
    X_VZ,
    X_WX,
    X_WY,
    X_WZ,
)
from dnnmrft_cli.sim.rotation import rotation

__all__ = ["air_velocity", "derivative", "rotor"]


@jit(inline="always")
def derivative(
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
    """``out[:NBODY]``: time derivative of the body state ``x`` with rotor thrusts ``f``."""
    qw, qx, qy, qz = x[X_QW], x[X_QX], x[X_QY], x[X_QZ]
    r = rotation(qw, qx, qy, qz)
    fmax = par[P_FMAX]
    thrust = fmax * (f1 + f2 + f3 + f4)
    ax, ay, az = x[X_VX] - wx, x[X_VY] - wy, x[X_VZ] - wz  # airspeed, world
    bx = -par[P_DX] * (r[0] * ax + r[3] * ay + r[6] * az)
    by = -par[P_DY] * (r[1] * ax + r[4] * ay + r[7] * az)
    bz = -par[P_DZ] * (r[2] * ax + r[5] * ay + r[8] * az)
    fx = thrust * r[2] + r[0] * bx + r[1] * by + r[2] * bz
    fy = thrust * r[5] + r[3] * bx + r[4] * by + r[5] * bz
    fz = thrust * r[8] + r[6] * bx + r[7] * by + r[8] * bz - par[P_MASS] * par[P_G]
    out[X_PX], out[X_PY], out[X_PZ] = x[X_VX], x[X_VY], x[X_VZ]
    out[X_VX] = fx / par[P_MLAT]
    out[X_VY] = fy / par[P_MLAT]
    out[X_VZ] = fz / par[P_MASS]
    p, q, s = x[X_WX], x[X_WY], x[X_WZ]
    jx, jy, jz = par[P_JX], par[P_JY], par[P_JZ]
    tx = par[P_ARM_R] * fmax * (f1 - f2 - f3 + f4) - par[P_LX] * p
    ty = par[P_ARM_P] * fmax * (f1 + f2 - f3 - f4) - par[P_LY] * q
    tz = par[P_CTAU] * fmax * (f1 - f2 + f3 - f4) - par[P_LZ] * s
    out[X_WX] = (tx - (q * jz * s - s * jy * q)) / jx
    out[X_WY] = (ty - (s * jx * p - p * jz * s)) / jy
    out[X_WZ] = (tz - (p * jy * q - q * jx * p)) / jz
    out[X_QW] = -0.5 * (qx * p + qy * q + qz * s)
    out[X_QX] = 0.5 * (qw * p + qy * s - qz * q)
    out[X_QY] = 0.5 * (qw * q + qz * p - qx * s)
    out[X_QZ] = 0.5 * (qw * s + qx * q - qy * p)


@jit(inline="always")
def air_velocity(
    v: int,
    t: float,
    px: float,
    py: float,
    pz: float,
    wind: np.ndarray,
    wind_dt: float,
    fans: np.ndarray,
) -> tuple[float, float, float]:
    """Wind velocity at time ``t`` and position ``p`` for vehicle ``v`` (table + fans)."""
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
    cx, dx = F_CENTRE, F_DIRECTION
    for j in range(fans.shape[1]):
        rx, ry, rz = px - fans[v, j, cx], py - fans[v, j, cx + 1], pz - fans[v, j, cx + 2]
        along = rx * fans[v, j, dx] + ry * fans[v, j, dx + 1] + rz * fans[v, j, dx + 2]
        if along > 0.0:
            radial2 = max(rx * rx + ry * ry + rz * rz - along * along, 0.0)
            radius = fans[v, j, F_RADIUS]
            w = fans[v, j, F_SPEED] * math.exp(-2.0 * radial2 / (radius * radius))
            wx += w * fans[v, j, dx]
            wy += w * fans[v, j, dx + 1]
            wz += w * fans[v, j, dx + 2]
    return wx, wy, wz


@jit(inline="always")
def rotor(f: float, c0: float, c1: float, e1: float, e2: float) -> float:
    """Exact FOPTD rotor: input ``c0`` then ``c1``, with decay factors ``e1``, ``e2``."""
    f = c0 + (f - c0) * e1
    return c1 + (f - c1) * e2
