"""Frequency grids and phase/magnitude crossings of exact frequency responses.

Every process here exposes ``frequency_response(omega)`` with the true delay (no Pade
fit). Crossings are found on a logarithmic grid and refined by a bracketed root finder
(Illinois regula falsi in log-frequency), vectorised over many targets at once.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "FrequencyResponse",
    "crossings",
    "frequency_at_phase",
    "log_grid",
    "process_grid",
    "refine_roots",
    "unwrapped_phase",
    "wrap_phase",
]

ComplexFn = Callable[[NDArray[np.float64]], NDArray[np.complex128]]


class FrequencyResponse(Protocol):
    """Anything with an exact frequency response and time scales for grids."""

    @property
    def integrators(self) -> int:
        """Poles at the origin."""
        ...

    def frequency_response(self, omega: NDArray[np.float64]) -> NDArray[np.complex128]:
        """``G(j omega)``."""
        ...

    def time_scale(self) -> float:
        """Slowest time constant in seconds."""
        ...

    def fast_scale(self) -> float:
        """Fastest time constant or delay in seconds."""
        ...


def log_grid(low: float, high: float, per_decade: int) -> NDArray[np.float64]:
    """Logarithmically spaced frequencies from ``low`` to ``high`` (rad/s)."""
    n = max(2, int(np.ceil(np.log10(high / low) * per_decade)) + 1)
    return np.logspace(np.log10(low), np.log10(high), n)


def process_grid(process: FrequencyResponse, per_decade: int = 100) -> NDArray[np.float64]:
    """A grid from two decades below the slowest to two above the fastest dynamics.

    Wide and fine enough for the ISE integral to converge to about 1e-7 relative on the
    seed's loops (``benchmarks/`` and the tests measure it against finer grids).
    """
    return log_grid(1e-2 / process.time_scale(), 1e2 / process.fast_scale(), per_decade)


def unwrapped_phase(
    response: NDArray[np.complex128], start: NDArray[np.float64] | float = 0.0
) -> NDArray[np.float64]:
    """Continuous phase (rad) along the last axis, on the branch nearest ``start``.

    ``start`` is matched at the first sample: ``-m pi/2`` for ``m`` poles at the origin.
    """
    phase = np.unwrap(np.angle(response), axis=-1)
    first = phase[..., :1]
    turns = np.round((np.asarray(start, dtype=float)[..., None] - first) / (2 * np.pi))
    return np.asarray(phase + 2 * np.pi * turns)


def crossings(values: NDArray[np.float64], level: float) -> NDArray[np.intp]:
    """Indices ``i`` where ``values`` crosses ``level`` between samples i and i+1."""
    above = values >= level
    return np.flatnonzero(above[:-1] != above[1:])


def refine_roots(
    fn: Callable[[NDArray[np.float64]], NDArray[np.float64]],
    low: NDArray[np.float64],
    high: NDArray[np.float64],
    iterations: int = 40,
    rtol: float = 1e-12,
) -> NDArray[np.float64]:
    """Roots of ``fn`` in the brackets ``[low, high]`` (elementwise, positive x).

    ``fn`` maps an array of frequencies to real values of opposite signs at the two
    ends of each bracket. Illinois regula falsi in ``log x``.
    """
    with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
        # Brackets without a sign change (callers mark their roots nan) may overflow.
        return _illinois(fn, low, high, iterations, rtol)


def _illinois(
    fn: Callable[[NDArray[np.float64]], NDArray[np.float64]],
    low: NDArray[np.float64],
    high: NDArray[np.float64],
    iterations: int,
    rtol: float,
) -> NDArray[np.float64]:
    a = np.log(np.asarray(low, dtype=float))
    b = np.log(np.asarray(high, dtype=float))
    fa = fn(np.exp(a))
    fb = fn(np.exp(b))
    side = np.zeros(a.shape)
    for _ in range(iterations):
        denom = fb - fa
        c = np.where(denom != 0, b - fb * (b - a) / np.where(denom != 0, denom, 1.0), 0.5 * (a + b))
        fc = fn(np.exp(c))
        left = np.sign(fc) == np.sign(fa)
        # Replace the end with the same sign; halve the other end's value if it stays.
        a_new = np.where(left, c, a)
        fa_new = np.where(left, fc, np.where(side == -1, fa / 2, fa))
        b_new = np.where(left, b, c)
        fb_new = np.where(left, np.where(side == 1, fb / 2, fb), fc)
        side = np.where(left, 1, -1)
        a, fa, b, fb = a_new, fa_new, b_new, fb_new
        if np.all((np.abs(b - a) <= rtol) | (np.abs(fc) <= 1e-13)):
            break
    return np.asarray(np.exp(np.where(np.abs(fa) < np.abs(fb), a, b)), dtype=float)


def frequency_at_phase(
    fr: ComplexFn,
    target: NDArray[np.float64] | float,
    grid: NDArray[np.float64],
    grid_response: NDArray[np.complex128] | None = None,
    integrators: int = 1,
) -> NDArray[np.float64]:
    """Lowest frequency where the unwrapped phase of ``fr`` first falls to ``target``.

    ``fr`` evaluates elementwise: ``fr(w)[i]`` is the response of process ``i`` at
    ``w[i]`` for a batch, or simply ``G(j w)`` for one process. ``grid_response`` is the
    response on ``grid``: shape ``(F,)`` for one process (targets may then be any array)
    or ``(N, F)`` for a batch (one target per process). ``nan`` where the phase never
    reaches the target on the grid. The phase is unwrapped from the low end of the
    grid, starting near ``-pi/2`` per integrator.
    """
    response = fr(grid) if grid_response is None else grid_response
    phase = unwrapped_phase(response, -np.pi / 2 * integrators)
    targets = np.asarray(target, dtype=float)
    flat = targets.reshape(-1)
    rows = phase if phase.ndim == 2 else np.broadcast_to(phase, (flat.size, phase.size))
    below = rows <= flat[:, None]
    has = below.any(axis=1) & ~below[:, 0]
    idx = np.where(has, np.argmax(below, axis=1), 1)
    lo, hi = grid[idx - 1], grid[idx]

    def residual(w: NDArray[np.float64]) -> NDArray[np.float64]:
        return wrap_phase(np.angle(fr(w.reshape(targets.shape)).reshape(-1)) - flat)

    roots = refine_roots(residual, lo, hi)
    return np.where(has, roots, np.nan).reshape(targets.shape)


def wrap_phase(angle: NDArray[np.float64]) -> NDArray[np.float64]:
    """``angle`` mapped into [-pi, pi)."""
    return np.asarray((angle + np.pi) % (2 * np.pi) - np.pi)
