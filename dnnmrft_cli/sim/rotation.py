"""Rotations of the kernel: quaternion to matrix, ZYX Euler angles, the rotation vector.

Matrices are row-major 9-tuples (no arrays: numba keeps them in registers).
"""

from __future__ import annotations

import math

import numpy as np

from dnnmrft_cli.sim.jit import jit

__all__ = ["euler", "matrix_at", "rotation", "rotation_vector", "wrap"]


@jit(inline="always")
def rotation(qw: float, qx: float, qy: float, qz: float) -> tuple[float, ...]:
    """The rotation matrix of the unit quaternion ``(qw, qx, qy, qz)``."""
    return (
        1.0 - 2.0 * (qy * qy + qz * qz), 2.0 * (qx * qy - qw * qz), 2.0 * (qx * qz + qw * qy),
        2.0 * (qx * qy + qw * qz), 1.0 - 2.0 * (qx * qx + qz * qz), 2.0 * (qy * qz - qw * qx),
        2.0 * (qx * qz - qw * qy), 2.0 * (qy * qz + qw * qx), 1.0 - 2.0 * (qx * qx + qy * qy),
    )  # fmt: skip


@jit(inline="always")
def euler(r: tuple[float, ...]) -> tuple[float, float, float]:
    """ZYX Euler angles (roll, pitch, yaw) of a row-major rotation matrix."""
    s = min(1.0, max(-1.0, -r[6]))
    return math.atan2(r[7], r[8]), math.asin(s), math.atan2(r[3], r[0])


@jit(inline="always")
def rotation_vector(e: tuple[float, ...]) -> tuple[float, float, float]:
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


@jit(inline="always")
def matrix_at(store: np.ndarray, v: int, b: int) -> tuple[float, ...]:
    """The row-major 3x3 matrix at ``store[v, b:b + 9]`` as a tuple (no array view)."""
    return (
        store[v, b], store[v, b + 1], store[v, b + 2],
        store[v, b + 3], store[v, b + 4], store[v, b + 5],
        store[v, b + 6], store[v, b + 7], store[v, b + 8],
    )  # fmt: skip


@jit(inline="always")
def wrap(a: float) -> float:
    """``a`` wrapped into ``[-pi, pi)``."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi
