"""Bounded Nelder-Mead simplex search, small and dependency-free (numpy only).

The algorithm is scipy's ``minimize(method="Nelder-Mead", bounds=...)`` step for step:
standard coefficients (reflection ``rho = 1``, expansion ``chi = 2``, contraction
``psi = 0.5``, shrink ``sigma = 0.5``), every trial point clipped to the bounds, a
starting simplex reflected into the box where it lies above an upper bound, and the
same stopping rule: the largest vertex distance from the best vertex ``<= xatol`` and
the largest function difference ``<= fatol``, or ``maxfev`` evaluations. It lives here
so that tuning does not import ``scipy.optimize`` (about 0.5 s of a cold start, for its
linear-programming and linear-algebra modules); the tests check it against scipy.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple

import numpy as np
from numpy.typing import NDArray

from dnnmrft_cli.errors import SpecError

if TYPE_CHECKING:
    from collections.abc import Callable

__all__ = ["Minimum", "nelder_mead"]

Array = NDArray[np.float64]

RHO, CHI, PSI, SIGMA = 1.0, 2.0, 0.5, 0.5


class Minimum(NamedTuple):
    """The best vertex ``x``, its value ``fun`` and the number of evaluations ``nfev``."""

    x: Array
    fun: float
    nfev: int


class _Exhausted(Exception):  # noqa: N818 - a control-flow signal, not an error
    """Raised by the counting wrapper when ``maxfev`` evaluations are spent."""


def nelder_mead(
    func: Callable[[Array], float],
    simplex: Array,
    bounds: Array,
    *,
    xatol: float = 1e-4,
    fatol: float = 1e-4,
    maxfev: int | None = None,
) -> Minimum:
    """Minimise ``func`` from the starting ``simplex`` (``(N + 1, N)``) inside ``bounds``.

    ``bounds`` is ``(N, 2)``: the lower and upper bound of each variable (lower <= upper).
    Without ``maxfev`` the search stops after ``200 N`` evaluations or iterations, as
    scipy's does. ``func`` gets a copy of each point and may return ``inf`` where it is
    undefined.
    """
    sim = np.array(simplex, dtype=float)
    n = sim.shape[1]
    lower, upper = np.asarray(bounds, dtype=float).T
    if sim.shape != (n + 1, n) or lower.shape != (n,) or np.any(lower > upper):
        msg = f"need an (N + 1, N) simplex and N ordered bounds, got {sim.shape} and {lower.shape}"
        raise SpecError(msg)
    f = _Counted(func, 200 * n if maxfev is None else maxfev)
    max_iterations = 200 * n if maxfev is None else None

    # A vertex above an upper bound is reflected into the box, then everything clipped.
    sim = np.clip(np.where(sim > upper, 2 * upper - sim, sim), lower, upper)
    fsim = np.full(n + 1, np.inf)
    try:
        for k in range(n + 1):
            fsim[k] = f(sim[k])
    except _Exhausted:
        pass
    order = np.argsort(fsim)
    sim, fsim = sim[order], fsim[order]

    iterations = 1
    while f.calls < f.budget and (max_iterations is None or iterations < max_iterations):
        if (
            np.max(np.abs(sim[1:] - sim[0])) <= xatol
            and np.max(np.abs(fsim[0] - fsim[1:])) <= fatol
        ):
            break
        try:
            _iterate(f, sim, fsim, lower, upper)
            iterations += 1
        except _Exhausted:
            pass
        order = np.argsort(fsim)
        sim, fsim = sim[order], fsim[order]
    return Minimum(x=sim[0], fun=float(np.min(fsim)), nfev=f.calls)


class _Counted:
    """``func`` on a copy of its point, counting calls; :class:`_Exhausted` past ``budget``."""

    def __init__(self, func: Callable[[Array], float], budget: int) -> None:
        self.func, self.budget, self.calls = func, budget, 0

    def __call__(self, x: Array) -> float:
        if self.calls >= self.budget:
            raise _Exhausted
        self.calls += 1
        return float(self.func(np.copy(x)))


def _iterate(f: _Counted, sim: Array, fsim: Array, lower: Array, upper: Array) -> None:
    """One Nelder-Mead step on the sorted simplex ``sim`` (values ``fsim``), in place."""
    n = sim.shape[1]
    xbar = np.add.reduce(sim[:-1], 0) / n
    worst = sim[-1].copy()
    xr = np.clip((1 + RHO) * xbar - RHO * worst, lower, upper)
    fxr = f(xr)
    if fxr < fsim[0]:
        xe = np.clip((1 + RHO * CHI) * xbar - RHO * CHI * worst, lower, upper)
        fxe = f(xe)
        sim[-1], fsim[-1] = (xe, fxe) if fxe < fxr else (xr, fxr)
        return
    if fxr < fsim[-2]:
        sim[-1], fsim[-1] = xr, fxr
        return
    if fxr < fsim[-1]:  # outside contraction
        xc = np.clip((1 + PSI * RHO) * xbar - PSI * RHO * worst, lower, upper)
        fxc = f(xc)
        if fxc <= fxr:
            sim[-1], fsim[-1] = xc, fxc
            return
    else:  # inside contraction
        xcc = np.clip((1 - PSI) * xbar + PSI * worst, lower, upper)
        fxcc = f(xcc)
        if fxcc < fsim[-1]:
            sim[-1], fsim[-1] = xcc, fxcc
            return
    for j in range(1, n + 1):  # shrink towards the best vertex
        sim[j] = np.clip(sim[0] + SIGMA * (sim[j] - sim[0]), lower, upper)
        fsim[j] = f(sim[j])
