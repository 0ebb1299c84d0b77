"""Contouring errors (the seed's ``CE_i``): each flown position's distance to a curve.

The seed's contouring error ``CE_i`` is the minimum Euclidean distance from each measured
position to the *whole* reference curve (over ``x`` and ``y``). :func:`contouring_errors`
computes it exactly (to rounding) against a parametric
:class:`~dnnmrft_cli.sim.curve.Curve`, not against the nearest of a set of reference
samples: dense samples of the curve only seed a safeguarded Newton refinement on the
sample intervals around the nearest samples, in blocks of bounded memory.
:func:`check_axes` and :func:`check_positions` check the axes and position arrays
that the metrics take (:mod:`.metrics` too).

All lengths are in metres.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree

from dnnmrft_cli.errors import SpecError
from dnnmrft_cli.sim.curve import Curve, PointCurve, PolylineCurve

__all__ = ["check_axes", "check_positions", "contouring_errors"]

_Array = NDArray[np.float64]
_Index = NDArray[np.intp]

#: Golden-section ratio and iterations: 0.618**64 shrinks a sample interval below 1e-13 of it.
_GOLDEN = (math.sqrt(5.0) - 1.0) / 2.0
_GOLDEN_ITERATIONS = 64
#: The golden section stops once the widest bracket is this fraction of the widest interval.
_GOLDEN_SHRINK = 1e-9
_SQRT_EPS = math.sqrt(float(np.finfo(float).eps))
#: Newton iterations allowed per interval (bisection-safeguarded, so this is generous).
_NEWTON_ITERATIONS = 100
#: Point-segment pairs per block of the polyline distance (bounds the memory used).
_PAIRS_PER_BLOCK = 1 << 21
#: Point-interval pairs per block of a smooth curve's distances: the Newton and golden
#: iterations of one block hold a few arrays of this many rows (bounds the memory used).
_INTERVALS_PER_BLOCK = 1 << 17


def check_axes(axes: Sequence[int]) -> tuple[int, ...]:
    """Validate world axis indices (distinct, each 0, 1 or 2)."""
    out = tuple(int(a) for a in axes)
    if not out or len(set(out)) != len(out) or any(a not in {0, 1, 2} for a in out):
        msg = f"axes must be distinct world axes among 0, 1, 2 (got {axes!r})"
        raise SpecError(msg)
    return out


def check_positions(name: str, values: ArrayLike) -> _Array:
    """An ``(n, 3)`` float array, or a :class:`SpecError` naming ``name``."""
    out = np.asarray(values, dtype=float)
    if out.ndim != 2 or out.shape[1] != 3:
        msg = f"{name} must have shape (n, 3), got {out.shape}"
        raise SpecError(msg)
    return out


# --- contouring error --------------------------------------------------------------------


def _point_distances(q: _Array, curve: PointCurve, cols: list[int]) -> tuple[_Array, _Array]:
    """Distances to a single point; every ``u`` is ``u_min``."""
    position = np.asarray(curve.position, dtype=float)[cols]
    distance = np.sqrt(np.sum((q - position) ** 2, axis=1))
    return distance, np.full(q.shape[0], float(curve.u_min))


def _segment_distances(q: _Array, vertices: _Array) -> tuple[_Array, _Array]:
    """Exact distances from points ``q`` to the polyline through ``vertices``.

    Each point is projected on every segment (clamped to the segment, so the ends are
    handled exactly); blocks of points bound the memory to ``_PAIRS_PER_BLOCK`` pairs.
    Returns the distances and ``u = segment index + fraction``.
    """
    n = q.shape[0]
    if vertices.shape[0] == 1:
        return np.sqrt(np.sum((q - vertices[0]) ** 2, axis=1)), np.zeros(n)
    start = vertices[:-1]
    direction = vertices[1:] - start
    length2 = np.sum(direction * direction, axis=1)
    # Zero-length segments are their start vertex.
    inverse = np.divide(1.0, length2, out=np.zeros_like(length2), where=length2 > 0.0)
    distance = np.empty(n)
    u = np.empty(n)
    block = max(1, _PAIRS_PER_BLOCK // start.shape[0])
    for lo in range(0, n, block):
        qb = q[lo : lo + block]
        rel = qb[:, None, :] - start[None, :, :]
        fraction = np.clip(np.einsum("psd,sd->ps", rel, direction) * inverse, 0.0, 1.0)
        gap = rel - fraction[:, :, None] * direction[None, :, :]
        d2 = np.einsum("psd,psd->ps", gap, gap)
        best = np.argmin(d2, axis=1)
        rows = np.arange(qb.shape[0])
        distance[lo : lo + block] = np.sqrt(d2[rows, best])
        u[lo : lo + block] = best + fraction[rows, best]
    return distance, u


@dataclass(frozen=True)
class _Projected:
    """A curve restricted to some world axes, with the range and periodicity of ``u``."""

    curve: Curve
    cols: list[int]

    def evaluate(self, u: _Array) -> tuple[_Array, _Array, _Array]:
        """Projected ``p(u)``, ``p'(u)`` and ``p''(u)``.

        In one call, on the projected axes only, where the curve has
        ``derivatives(u, axes)`` (a waypoint trajectory's
        :class:`~dnnmrft_cli.sim.waypoints.TimeCurve`: one piece search for all three).
        """
        c = self.cols
        together = getattr(self.curve, "derivatives", None)
        if together is not None:
            p, d1, d2 = together(u, c)
            return p, d1, d2
        return self.curve.point(u)[:, c], self.curve.d1(u)[:, c], self.curve.d2(u)[:, c]

    def point(self, u: _Array) -> _Array:
        """Projected ``p(u)`` (the projected axes only where the curve has ``point_on``)."""
        on = getattr(self.curve, "point_on", None)
        if on is not None:
            out: _Array = on(u, self.cols)
            return out
        return self.curve.point(u)[:, self.cols]


def _dot(a: _Array, b: _Array) -> _Array:
    """Row-wise dot products over the last axis (of 2 or 3 coordinates)."""
    out: _Array = np.einsum("...i,...i->...", a, b)
    return out


def _dist2(p: _Array, q: _Array) -> _Array:
    """Squared distances between the rows of ``p`` and ``q``."""
    r = p - q
    return _dot(r, r)


def _g_f_fp(shape: _Projected, u: _Array, q: _Array) -> tuple[_Array, _Array, _Array]:
    """``g = |p(u) - q|^2``, ``f = g'/2 = p'.(p - q)`` and ``f' = p''.(p - q) + |p'|^2``."""
    p, t1, t2 = shape.evaluate(u)
    r = p - q
    return (
        _dot(r, r),
        _dot(t1, r),
        _dot(t2, r) + _dot(t1, t1),
    )


def _newton_bracketed(
    shape: _Projected, q: _Array, lo: _Array, hi: _Array, f_lo: _Array, f_hi: _Array
) -> _Array:
    """Roots of ``f`` in ``[lo, hi]`` given ``f(lo) < 0 < f(hi)`` (a local minimum of ``g``).

    Newton's method on ``f`` with its bracket kept up to date, from the secant's root
    (``f`` is nearly linear over a sample interval): a step that is undefined
    (``f' <= 0``) or leaves the bracket is replaced by bisection, so every interval
    converges to the local minimum it brackets.
    """
    lo, hi = lo.copy(), hi.copy()
    width = hi - lo
    u = np.clip(lo + width * (f_lo / (f_lo - f_hi)), lo, hi)
    active = np.arange(u.shape[0])
    for _ in range(_NEWTON_ITERATIONS):
        if active.size == 0:
            break
        ua = u[active]
        _, f, fp = _g_f_fp(shape, ua, q[active])
        below = f < 0.0
        lo[active] = np.where(below, ua, lo[active])
        hi[active] = np.where(below, hi[active], ua)
        la, ha = lo[active], hi[active]
        with np.errstate(divide="ignore", invalid="ignore"):
            newton = ua - f / fp
        inside = (fp > 0.0) & (newton >= la) & (newton <= ha)
        step = np.where(inside, newton, 0.5 * (la + ha))
        step = np.where(f == 0.0, ua, step)
        u[active] = step
        tol = 4.0 * np.finfo(float).eps * np.maximum(np.abs(ua), 1.0)
        # Newton's error squares each step: after a step below sqrt(eps) of the sample
        # interval the iterate is exact to the rounding, with no step more to confirm it.
        small = np.maximum(tol, _SQRT_EPS * width[active])
        converged = (f == 0.0) | (inside & (np.abs(step - ua) <= small)) | (ha - la <= tol)
        active = active[~converged]
    return u


def _golden(shape: _Projected, q: _Array, lo: _Array, hi: _Array) -> _Array:
    """A local minimum of ``g`` in ``[lo, hi]`` by golden-section search (the fallback)."""
    a, b = lo.copy(), hi.copy()
    c = b - _GOLDEN * (b - a)
    d = a + _GOLDEN * (b - a)
    gc = _dist2(shape.point(c), q)
    gd = _dist2(shape.point(d), q)
    width = np.max(hi - lo, initial=0.0)
    for _ in range(_GOLDEN_ITERATIONS):
        if np.max(b - a, initial=0.0) <= _GOLDEN_SHRINK * width:
            break  # g is flat to the second order at its minimum: the distance is exact
        left = gc < gd
        b = np.where(left, d, b)
        a = np.where(left, a, c)
        keep_u = np.where(left, c, d)
        keep_g = np.where(left, gc, gd)
        new_u = np.where(left, b - _GOLDEN * (b - a), a + _GOLDEN * (b - a))
        new_g = _dist2(shape.point(new_u), q)
        c, gc = np.where(left, new_u, keep_u), np.where(left, new_g, keep_g)
        d, gd = np.where(left, keep_u, new_u), np.where(left, keep_g, new_g)
    return np.where(gc < gd, c, d)


def _intervals(
    nearest: _Index, u_s: _Array, *, closed: bool, step: float
) -> tuple[_Index, _Index, _Array, _Array]:
    """The sample intervals on either side of each seed sample, shape ``(n, 2k)``.

    Returns the sample indices of both ends and their parameters; on a closed curve the
    interval after the last sample ends at ``u_max`` (the first sample, one period on).
    """
    n_s = u_s.shape[0]
    starts = np.concatenate([nearest - 1, nearest], axis=1)
    if closed:
        first = np.mod(starts, n_s)
        second = np.mod(first + 1, n_s)
        u_first = u_s[first]
        return first, second, u_first, u_first + step
    first = np.clip(starts, 0, n_s - 2)
    second = first + 1
    return first, second, u_s[first], u_s[second]


def _curve_distances(
    q: _Array, shape: _Projected, samples: int, seeds: int
) -> tuple[_Array, _Array]:
    """Exact distances from ``q`` to a smooth curve, vectorised over the points.

    1. Sample the curve at ``samples`` values of ``u`` (a closed curve without its
       repeated end) and find the ``seeds`` nearest samples of each point (``cKDTree``).
    2. Every sample interval adjoining a seed is a candidate: the distance is minimised on
       it by bracketed Newton where ``f = p'.(p - q)`` changes sign from ``-`` to ``+``
       (an interior local minimum), by golden section where ``g`` is not convex at an
       end (the point lies near a centre of curvature, where ``g`` is flat), and otherwise
       the minimum is at an end of the interval, i.e. at a sample.
    3. The best of all candidates and all interval ends wins, so the result is never
       worse than the nearest sample and picks the right branch where the curve crosses
       itself.

    Steps 2 and 3 run on blocks of points (:data:`_INTERVALS_PER_BLOCK` point-interval
    pairs), so the memory does not grow with the number of points: a 500 s flight logged
    at 500 Hz has 250,000 points and 4 million candidate intervals.
    """
    curve = shape.curve
    u_lo, u_hi = float(curve.u_min), float(curve.u_max)
    closed = bool(curve.closed)
    if closed:
        u_s = u_lo + (u_hi - u_lo) * np.arange(samples) / samples
        step = (u_hi - u_lo) / samples
    else:
        u_s = np.linspace(u_lo, u_hi, samples)
        step = 0.0
    p_s, d1_s, d2_s = shape.evaluate(u_s)
    k = min(seeds, u_s.shape[0])
    tree = cKDTree(p_s)
    bounds = getattr(curve, "speed_bounds", None)
    speed = None if bounds is None or closed else bounds(u_s, shape.cols)
    samples_at = _Samples(u_s, p_s, d1_s, d2_s, closed=closed, step=step, speed=speed)
    distance = np.empty(q.shape[0])
    u = np.empty(q.shape[0])
    block = max(1, _INTERVALS_PER_BLOCK // (2 * k))
    for lo in range(0, q.shape[0], block):
        qb = q[lo : lo + block]
        _, nearest = tree.query(qb, k=k)
        nearest = np.asarray(nearest, dtype=np.intp).reshape(qb.shape[0], k)
        distance[lo : lo + block], u[lo : lo + block] = _nearest_on_intervals(
            qb, nearest, shape, samples_at
        )
    return distance, u


@dataclass(frozen=True)
class _Samples:
    """The seed samples of a smooth curve: ``u``, ``p``, ``p'``, ``p''`` (projected)."""

    u: _Array
    p: _Array
    d1: _Array
    d2: _Array
    closed: bool
    step: float
    #: A bound on the speed ``|p'|`` over each interval between consecutive samples, where
    #: the curve gives one (``speed_bounds``, an open curve's): it rules intervals out.
    speed: _Array | None = None


def _could_be_nearer(
    s: _Samples,
    first: _Index,
    u_first: _Array,
    u_second: _Array,
    g_first: _Array,
    g_second: _Array,
) -> NDArray[np.bool_]:
    """Which intervals may hold a point nearer than the nearest of all their ends.

    With a speed bound ``V`` over an interval of length ``L``, every point of it is
    within ``V (u - a)`` of its start and ``V (b - u)`` of its end, so its distance is at
    least ``(d_a + d_b - V L) / 2``; an interval whose bound is above the nearest end
    (of any interval of the point) cannot win and is not refined. This prunes the
    far intervals of a slow stretch (where ``g`` is not convex at an end and the golden
    section would run) and changes no result. Without a bound every interval stays.
    """
    if s.speed is None:
        return np.ones(first.shape, dtype=bool)
    d_first, d_second = np.sqrt(g_first), np.sqrt(g_second)
    nearest_end = np.minimum(d_first.min(axis=1), d_second.min(axis=1))[:, None]
    reach = s.speed[np.clip(first, 0, s.speed.size - 1)] * (u_second - u_first)
    bound = 0.5 * (d_first + d_second - reach * (1.0 + 1e-9))
    slack = 16.0 * np.finfo(float).eps * (d_first + d_second)
    out: NDArray[np.bool_] = bound <= nearest_end + slack
    return out


def _nearest_on_intervals(
    q: _Array, nearest: _Index, shape: _Projected, s: _Samples
) -> tuple[_Array, _Array]:
    """Steps 2 and 3 of :func:`_curve_distances` for the points ``q`` and their seeds."""
    first, second, u_first, u_second = _intervals(nearest, s.u, closed=s.closed, step=s.step)
    rows = np.broadcast_to(np.arange(q.shape[0])[:, None], first.shape)
    q_pairs = q[rows]

    def at_samples(index: _Index) -> tuple[_Array, _Array, _Array]:
        r = s.p[index] - q_pairs
        t1 = s.d1[index]
        g = _dot(r, r)
        f = _dot(t1, r)
        fp = _dot(s.d2[index], r) + _dot(t1, t1)
        return g, f, fp

    g_first, f_first, fp_first = at_samples(first)
    g_second, f_second, fp_second = at_samples(second)
    g_inner = np.full(first.shape, np.inf)
    u_inner = np.zeros(first.shape)
    open_ = _could_be_nearer(s, first, u_first, u_second, g_first, g_second)

    newton = (f_first < 0.0) & (f_second > 0.0) & open_
    if np.any(newton):
        u_new = _newton_bracketed(
            shape, q_pairs[newton], u_first[newton], u_second[newton],
            f_first[newton], f_second[newton],
        )  # fmt: skip
        u_inner[newton] = u_new
        g_inner[newton] = _dist2(shape.point(u_new), q_pairs[newton])
    flat = ~newton & ((fp_first <= 0.0) | (fp_second <= 0.0)) & (u_second > u_first) & open_
    if np.any(flat):
        u_new = _golden(shape, q_pairs[flat], u_first[flat], u_second[flat])
        u_inner[flat] = u_new
        g_inner[flat] = _dist2(shape.point(u_new), q_pairs[flat])

    g_all = np.concatenate([g_inner, g_first, g_second], axis=1)
    u_all = np.concatenate([u_inner, u_first, u_second], axis=1)
    best = np.argmin(g_all, axis=1)
    pick = np.arange(q.shape[0])
    return np.sqrt(g_all[pick, best]), u_all[pick, best]


def contouring_errors(
    points: ArrayLike,
    curve: Curve,
    samples: int = 4096,
    *,
    axes: Sequence[int] | None = None,
    seeds: int = 8,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Contouring errors ``CE_i`` (the seed's ``CE_i`` equation) against a whole curve.

    ``CE_i = min_u |q_i - p(u)|`` over ``u_min <= u <= u_max``: the exact distance from each
    point to the nearest point of the curve, not to the nearest reference sample.

    * :class:`~dnnmrft_cli.sim.curve.PointCurve`: the distance to the point (``u* = u_min``).
    * :class:`~dnnmrft_cli.sim.curve.PolylineCurve`: exact point-to-segment distances, ends
      included (``u* = segment index + fraction``). A closed polyline repeats its first
      vertex last, as the :class:`~dnnmrft_cli.sim.curve.Curve` protocol requires.
    * Any other curve: ``samples`` samples in a ``cKDTree`` seed a bracketed (bisection-
      safeguarded) Newton solution of ``d/du |p(u) - q|^2 = 0`` on the sample intervals
      around the ``seeds`` nearest samples, with a golden-section fallback where the
      distance is not convex; the best candidate wins. The curve is assumed to vary
      little between samples (the default 4096 resolves the seed's figure-eights finely).

    Parameters
    ----------
    points
        Positions, shape ``(n, 3)`` [m]. Rows with a non-finite coordinate give ``nan``.
    curve
        The reference curve.
    samples
        Number of seed samples of a smooth curve (at least 3).
    axes
        World axes the distance is measured over: ``(0, 1)`` is the seed's in-plane
        definition, ``(1, 2)`` the plane of a vertical figure-eight; ``None`` (default)
        uses all three, i.e. the 3-D distance. Points and curve are both projected.
    seeds
        Nearest samples refined per point (at least 1).

    Returns
    -------
    distance : numpy.ndarray
        ``CE_i`` [m], shape ``(n,)``.
    u : numpy.ndarray
        Curve parameter of the nearest point, in ``[u_min, u_max]``, shape ``(n,)``.

    Raises
    ------
    SpecError
        On a wrong shape, invalid axes or too few samples or seeds.

    """
    q_all = check_positions("points", points)
    cols = list(check_axes((0, 1, 2) if axes is None else axes))
    if samples < 3 or seeds < 1:
        msg = f"need samples >= 3 and seeds >= 1 (got {samples} and {seeds})"
        raise SpecError(msg)
    distance = np.full(q_all.shape[0], np.nan)
    u = np.full(q_all.shape[0], np.nan)
    finite = np.all(np.isfinite(q_all), axis=1)
    if not np.any(finite):
        return distance, u
    q = q_all[finite][:, cols]
    if isinstance(curve, PointCurve):
        d, uu = _point_distances(q, curve, cols)
    elif isinstance(curve, PolylineCurve):
        vertices = np.asarray(curve.vertices, dtype=float)[:, cols]
        d, uu = _segment_distances(q, vertices)
    else:
        d, uu = _curve_distances(q, _Projected(curve, cols), samples, seeds)
    distance[finite] = d
    u[finite] = uu
    return distance, u
