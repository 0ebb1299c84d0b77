"""Not-a-knot cubic spline interpolation, numpy only.

The same interpolant as scipy's ``CubicSpline(x, y)`` (its default ``bc_type``): a C2
piecewise cubic through every node whose third derivative is also continuous at the
second and the second-to-last node. The node slopes solve a tridiagonal system (Thomas
algorithm; the not-a-knot end rows keep it tridiagonal and every pivot positive for any
increasing nodes), and each piece is evaluated in Horner form; outside the nodes the end
pieces are extrapolated. One implementation serves the tuner (a smooth map of the test
point over beta) and the MRFT stage (the last cycle resampled at 1 kHz), without
importing ``scipy.interpolate``; the tests check it against scipy.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dnnmrft_cli.errors import SpecError

__all__ = ["CubicSpline"]

Array = NDArray[np.float64]

#: Fewest nodes of a not-a-knot spline (with 3 it is one parabola; not needed here).
MIN_NODES = 4


def _solve_tridiagonal(lower: Array, diag: Array, upper: Array, rhs: Array) -> Array:
    """Solve ``lower[i] x[i-1] + diag[i] x[i] + upper[i] x[i+1] = rhs[i]`` (rows of ``rhs``)."""
    n = diag.size
    c = np.empty(n)
    d = np.empty_like(rhs)
    c[0] = upper[0] / diag[0]
    d[0] = rhs[0] / diag[0]
    for i in range(1, n):
        pivot = diag[i] - lower[i] * c[i - 1]
        c[i] = upper[i] / pivot if i < n - 1 else 0.0
        d[i] = (rhs[i] - lower[i] * d[i - 1]) / pivot
    for i in range(n - 2, -1, -1):
        d[i] -= c[i] * d[i + 1]
    return d


class CubicSpline:
    """Not-a-knot cubic spline through ``(x[i], y[i])``; ``y`` may have columns.

    ``x`` must be strictly increasing with at least four nodes. Calling the spline on an
    array of shape ``S`` gives shape ``S`` (``y`` 1-D) or ``S + (k,)`` (``y`` of shape
    ``(n, k)``). Build it with :meth:`fit`. (A plain class: a dataclass costs about a
    millisecond of every cold start.)
    """

    __slots__ = ("coefficients", "x")

    def __init__(self, x: Array, coefficients: Array) -> None:
        self.x = x
        #: ``(4, n - 1[, k])``: ``c3, c2, c1, c0`` of each piece in ``(t - x[i])``.
        self.coefficients = coefficients

    @classmethod
    def fit(cls, x: ArrayLike, y: ArrayLike) -> CubicSpline:
        """The spline through nodes ``x`` and values ``y`` (``(n,)`` or ``(n, k)``)."""
        nodes = np.asarray(x, dtype=float)
        values = np.asarray(y, dtype=float)
        n = nodes.size
        if nodes.ndim != 1 or n < MIN_NODES or values.shape[0] != n:
            msg = f"need at least {MIN_NODES} nodes and one value row per node"
            raise SpecError(msg)
        dx = np.diff(nodes)
        if not np.all(dx > 0):
            msg = "spline nodes must be strictly increasing"
            raise SpecError(msg)
        table = values.reshape(n, -1)
        h = dx[:, None]
        slope = np.diff(table, axis=0) / h

        # Node slopes s: dx[i] s[i-1] + 2 (dx[i-1] + dx[i]) s[i] + dx[i-1] s[i+1]
        #                = 3 (dx[i] m[i-1] + dx[i-1] m[i]), plus the not-a-knot end rows.
        lower = np.zeros(n)
        diag = np.zeros(n)
        upper = np.zeros(n)
        rhs = np.empty((n, table.shape[1]))
        diag[1:-1] = 2 * (dx[:-1] + dx[1:])
        lower[1:-1] = dx[1:]
        upper[1:-1] = dx[:-1]
        rhs[1:-1] = 3 * (h[1:] * slope[:-1] + h[:-1] * slope[1:])
        span = nodes[2] - nodes[0]
        diag[0], upper[0] = dx[1], span
        rhs[0] = ((dx[0] + 2 * span) * dx[1] * slope[0] + dx[0] ** 2 * slope[1]) / span
        span = nodes[-1] - nodes[-3]
        diag[-1], lower[-1] = dx[-2], span
        rhs[-1] = (dx[-1] ** 2 * slope[-2] + (2 * span + dx[-1]) * dx[-2] * slope[-1]) / span
        s = _solve_tridiagonal(lower, diag, upper, rhs)

        # Hermite pieces from values and slopes.
        t = (s[:-1] + s[1:] - 2 * slope) / h
        coefficients = np.stack([t / h, (slope - s[:-1]) / h - t, s[:-1], table[:-1]])
        if values.ndim == 1:
            coefficients = coefficients[..., 0]
        return cls(nodes, coefficients)

    def __call__(self, at: ArrayLike) -> Array:
        """Values at ``at``; the end pieces continue beyond the nodes."""
        points = np.asarray(at, dtype=float)
        piece = np.clip(np.searchsorted(self.x, points, side="right") - 1, 0, self.x.size - 2)
        t = points - self.x[piece]
        c = self.coefficients[:, piece]
        if c.ndim > t.ndim + 1:
            t = t[..., None]
        out: Array = ((c[0] * t + c[1]) * t + c[2]) * t + c[3]
        return out
