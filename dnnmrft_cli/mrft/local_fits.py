"""Local sinusoid fits of the output, many at once, each over its own window of samples.

Around an instant ``t0`` the output is fitted by ``a + b cos(W (t - t0)) + c sin(W (t -
t0))``, ``W`` the cycle's angular frequency, over the samples within ``half_width`` of
``t0`` (at least the ``FIT_MIN_SAMPLES`` nearest). Every fit of a call is solved
together: the windows are found by :func:`numpy.searchsorted` on the time array and
gathered into one padded block, so the cost is that of the samples in the windows, not
of the log. :func:`extremes` moves each fit to the vertex of its sinusoid (the peak or
trough of a cycle); :func:`range_max` is the maximum over index windows, for the gap
and clipping checks of the cycle statistics.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

__all__ = ["FIT_HALF_WIDTH", "FIT_MIN_SAMPLES", "Fits", "extremes", "fit_at", "range_max"]

Array = NDArray[np.float64]
Index = NDArray[np.intp]

#: Half width of the local fits, as a fraction of the cycle period.
FIT_HALF_WIDTH = 0.1
#: Fewest samples in a local fit.
FIT_MIN_SAMPLES = 5
#: Largest padded block (windows x samples) solved at once.
_BLOCK = 1 << 20
#: Condition number above which a fit's standard error is the residual's alone.
_ILL_CONDITIONED = 1e12


@dataclass(frozen=True)
class Fits:
    """``M`` local fits: at ``t0`` [s] the value, second derivative and standard error.

    ``nan`` (``value``) where no fit was possible; :attr:`ok` marks the others.
    """

    t0: Array
    value: Array
    curvature: Array
    sigma: Array

    @property
    def ok(self) -> NDArray[np.bool_]:
        """Which fits exist."""
        return np.asarray(np.isfinite(self.value))

    @classmethod
    def empty(cls, m: int) -> Fits:
        """``m`` missing fits."""
        nan = np.full(m, np.nan)
        return cls(nan.copy(), nan.copy(), nan.copy(), nan.copy())

    def where(self, choose: NDArray[np.bool_], other: Fits) -> Fits:
        """These fits where ``choose``, ``other``'s elsewhere."""
        return Fits(
            np.where(choose, self.t0, other.t0),
            np.where(choose, self.value, other.value),
            np.where(choose, self.curvature, other.curvature),
            np.where(choose, self.sigma, other.sigma),
        )


def range_max(values: Array, start: Index, stop: Index) -> Array:
    """``max(values[start:stop])`` for each pair, ``-inf`` for an empty range."""
    out = np.full(start.size, -np.inf)
    use = stop > start
    if not use.any():
        return out
    ext = np.concatenate([values, [-np.inf]])
    pairs = np.column_stack([start[use], stop[use]]).ravel()
    out[use] = np.maximum.reduceat(ext, pairs)[::2]
    return out


def _windows(t: Array, t0: Array, half_width: Array) -> tuple[Index, Index]:
    """Index windows ``[lo, hi)``: the samples within ``half_width``, or the nearest few."""
    lo = np.searchsorted(t, t0 - half_width, "left")
    hi = np.searchsorted(t, t0 + half_width, "right")
    few = hi - lo < FIT_MIN_SAMPLES
    if few.any():
        k = min(FIT_MIN_SAMPLES, t.size)
        centre = np.searchsorted(t, t0[few])
        starts = np.clip(centre[:, None] + np.arange(-k, 1)[None, :], 0, t.size - k)
        near = t0[few][:, None]
        reach = np.maximum(near - t[starts], t[starts + k - 1] - near)
        best = starts[np.arange(starts.shape[0]), np.argmin(reach, axis=1)]
        lo[few], hi[few] = best, best + k
    return lo, hi


def _blocks(lo: Index, hi: Index) -> list[tuple[slice, Index, NDArray[np.bool_]]]:
    """The windows in blocks of rows: row slice, padded sample indices, mask."""
    width = int(np.max(hi - lo, initial=0))
    rows = max(1, _BLOCK // max(width, 1))
    out = []
    for first in range(0, lo.size, rows):
        part = slice(first, min(first + rows, lo.size))
        idx = lo[part, None] + np.arange(width)[None, :]
        out.append((part, idx, idx < hi[part, None]))
    return out


def _inverse(gram: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Inverses of symmetric ``(M, 3, 3)`` matrices, and which are well conditioned.

    The adjugate over the determinant; an ill-conditioned one (Frobenius condition
    number over ``_ILL_CONDITIONED``) gets the pseudo-inverse, as a least-squares solve
    would give the minimum-norm coefficients.
    """
    a, b, c = gram[:, 0, 0], gram[:, 0, 1], gram[:, 0, 2]
    d, e, f = gram[:, 1, 1], gram[:, 1, 2], gram[:, 2, 2]
    adj = np.empty_like(gram)
    adj[:, 0, 0] = d * f - e * e
    adj[:, 0, 1] = adj[:, 1, 0] = c * e - b * f
    adj[:, 0, 2] = adj[:, 2, 0] = b * e - c * d
    adj[:, 1, 1] = a * f - c * c
    adj[:, 1, 2] = adj[:, 2, 1] = b * c - a * e
    adj[:, 2, 2] = a * d - b * b
    det = a * adj[:, 0, 0] + b * adj[:, 0, 1] + c * adj[:, 0, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        inverse = adj / det[:, None, None]
        cond = np.linalg.norm(gram, axis=(1, 2)) * np.linalg.norm(inverse, axis=(1, 2))
    good = np.isfinite(cond) & (cond < _ILL_CONDITIONED)
    if not good.all():
        inverse[~good] = np.linalg.pinv(gram[~good])
    return inverse, good


def _solve(
    t: Array, y: Array, t0: Array, omega: Array, half_width: Array
) -> tuple[Array, Array, NDArray[np.bool_]]:
    """Coefficients ``(M, 3)``, standard error of ``a + b`` and a validity mask."""
    m = t0.size
    coef = np.full((m, 3), np.nan)
    sigma = np.full(m, np.nan)
    ok = np.zeros(m, dtype=bool)
    if m == 0 or t.size < 3:
        return coef, sigma, ok
    lo, hi = _windows(t, t0, half_width)
    for part, raw, mask in _blocks(lo, hi):
        idx = np.minimum(raw, t.size - 1)
        phase = omega[part, None] * (t[idx] - t0[part, None])
        weight = mask.astype(float)
        basis = np.stack([weight, np.cos(phase) * weight, np.sin(phase) * weight], axis=-1)
        count = mask.sum(axis=1)
        # About the window's mean: the solve keeps its digits under a large offset.
        mean = np.einsum("ml,ml->m", y[idx], weight) / np.maximum(count, 1)
        values = (y[idx] - mean[:, None]) * weight
        gram = np.einsum("mli,mlj->mij", basis, basis)
        rhs = np.einsum("mli,ml->mi", basis, values)
        inverse, good = _inverse(gram)
        c = np.einsum("mij,mj->mi", inverse, rhs)
        resid = values - np.einsum("mli,mi->ml", basis, c)
        dof = count - 3
        sigma_y = np.sqrt(np.einsum("ml,ml->m", resid, resid) / np.maximum(dof, 1))
        sigma_y = np.where(dof > 0, sigma_y, 0.0)
        var = inverse[:, 0, 0] + inverse[:, 1, 1] + 2 * inverse[:, 0, 1]
        c[:, 0] += mean
        coef[part] = c
        sigma[part] = np.where(good, sigma_y * np.sqrt(np.maximum(var, 0.0)), sigma_y)
        ok[part] = count >= 3
    return coef, sigma, ok


def fit_at(t: Array, y: Array, t0: Array, omega: Array, half_width: Array) -> Fits:
    """The local fits evaluated at their own ``t0``: value, curvature, standard error."""
    t0 = np.asarray(t0, dtype=float)
    omega = np.broadcast_to(np.asarray(omega, dtype=float), t0.shape)
    half_width = np.broadcast_to(np.asarray(half_width, dtype=float), t0.shape)
    coef, sigma, ok = _solve(t, y, t0, omega, half_width)
    value = np.where(ok, coef[:, 0] + coef[:, 1], np.nan)
    return Fits(t0.copy(), value, -coef[:, 1] * omega**2, np.where(ok, sigma, np.nan))


def _best_samples(z: Array, lo: Index, hi: Index) -> tuple[Index, Index]:
    """In each window, the best sample of a 3-sample running mean, and the best raw one."""
    smooth = z.copy()
    if z.size >= 3:
        smooth[1:-1] = (z[:-2] + z[1:-1] + z[2:]) / 3
    best_smooth = np.zeros(lo.size, dtype=np.intp)
    best_raw = np.zeros(lo.size, dtype=np.intp)
    for part, raw, mask in _blocks(lo, hi):
        idx = np.minimum(raw, z.size - 1)
        plain = np.where(mask, z[idx], -np.inf)
        inner = np.where(mask, smooth[idx], -np.inf)
        # A window's first and last samples have no neighbour inside it: raw values.
        rows = np.arange(idx.shape[0])
        inner[:, 0] = plain[:, 0]
        last = np.maximum(hi[part] - lo[part] - 1, 0)
        inner[rows, last] = plain[rows, last]
        best_smooth[part] = lo[part] + np.argmax(inner, axis=1)
        best_raw[part] = lo[part] + np.argmax(plain, axis=1)
    return best_smooth, best_raw


def extremes(t: Array, y: Array, lo: Array, hi: Array, sign: float, omega: Array) -> Fits:
    """Maximum (``sign = +1``) or minimum (``-1``) of ``y`` on each ``[lo, hi]`` [s].

    Starts at the best sample of a 3-sample running mean and moves to the vertex of the
    fitted sinusoid (kept inside ``[lo, hi]``) until it stays put (at most 4 moves), so
    the result does not depend on which noisy sample happened to be largest. A window
    whose fits have no vertex of the right kind gives its best raw sample (curvature and
    error 0); an empty window gives no fit.
    """
    lo = np.asarray(lo, dtype=float)
    hi = np.asarray(hi, dtype=float)
    omega = np.broadcast_to(np.asarray(omega, dtype=float), lo.shape)
    first = np.searchsorted(t, lo, "left")
    stop = np.searchsorted(t, hi, "right")
    filled = stop > first
    z = sign * y
    smooth_at, raw_at = _best_samples(z, first, np.maximum(stop, first + 1))
    t0 = np.where(filled, t[np.minimum(smooth_at, t.size - 1)], np.nan)
    half_width = FIT_HALF_WIDTH * 2 * np.pi / omega
    best = Fits.empty(lo.size)
    active = np.flatnonzero(filled)
    for _ in range(4):
        if active.size == 0:
            break
        coef, _, ok = _solve(t, z, t0[active], omega[active], half_width[active])
        moves = ok & (coef[:, 1] > 0)  # a vertex of the right kind
        active = active[moves]
        coef = coef[moves]
        hw = half_width[active]
        shift = np.clip(np.arctan2(coef[:, 2], coef[:, 1]) / omega[active], -hw, hw)
        t0[active] = np.clip(t0[active] + shift, lo[active], hi[active])
        fits = fit_at(t, y, t0[active], omega[active], hw)
        for name in ("t0", "value", "curvature", "sigma"):
            getattr(best, name)[active] = getattr(fits, name)
        active = active[np.abs(shift) >= 1e-3 * hw]
    fallback = filled & ~best.ok
    k = raw_at[fallback]
    best.t0[fallback], best.value[fallback] = t[k], y[k]
    best.curvature[fallback] = best.sigma[fallback] = 0.0
    return best
