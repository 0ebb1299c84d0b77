"""Tracking metrics: RMSE, exact contouring errors and the flight summary."""

from __future__ import annotations

import json
import math
from dataclasses import FrozenInstanceError, dataclass
from functools import cache

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from dnnmrft_cli.errors import SpecError
from dnnmrft_cli.sim import contouring, metrics
from dnnmrft_cli.sim.curve import GeronoCurve, PointCurve, PolylineCurve, plane_axes
from dnnmrft_cli.sim.metrics import (
    TrackingMetrics,
    contouring_errors,
    rmse,
    tracking_metrics,
)

TWO_PI = 2.0 * math.pi
EPS = float(np.finfo(float).eps)
SEED_EIGHT = GeronoCurve(3.0, 1.5)  # the seed's 3 x 1.5 m horizontal figure-eight
VERTICAL_EIGHT = GeronoCurve(1.5, 0.75, plane="yz", centre=(0.2, -0.1, 1.5))
CURVES = {"xy": SEED_EIGHT, "yz": VERTICAL_EIGHT}
SETTINGS = settings(max_examples=60, deadline=None)


def _in_plane(curve: GeronoCurve) -> list[int]:
    return sorted(plane_axes(curve.plane))


def _normal(curve: GeronoCurve, u: float) -> NDArray[np.float64]:
    """Unit normal in the plane of the figure-eight at ``u`` (perpendicular to d1)."""
    a_long, a_short = plane_axes(curve.plane)
    t = curve.d1(np.array([u]))[0]
    n = np.zeros(3)
    n[a_long], n[a_short] = -t[a_short], t[a_long]
    return n / np.linalg.norm(n)


@cache
def _dense(curve: GeronoCurve, count: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    u = np.linspace(0.0, TWO_PI, count, endpoint=False)
    return u, curve.point(u)


@cache
def _radius_min(curve: GeronoCurve) -> float:
    """Smallest radius of curvature of the figure-eight."""
    u, _ = _dense(curve, 20_000)
    cols = _in_plane(curve)
    t1, t2 = curve.d1(u)[:, cols], curve.d2(u)[:, cols]
    cross = np.abs(t1[:, 0] * t2[:, 1] - t1[:, 1] * t2[:, 0])
    return float(np.min(np.linalg.norm(t1, axis=1) ** 3 / np.maximum(cross, 1e-300)))


def _safe_offset(curve: GeronoCurve, u: float, window: float = 0.3) -> float:
    """An offset along the normal below which ``curve.point(u)`` is the unique nearest point.

    It stays well inside the smallest radius of curvature and well inside the distance from
    ``p(u)`` to the rest of the curve (``|u' - u| > window``), e.g. the other branch at the
    self-intersection.
    """
    us, ps = _dense(curve, 100_000)
    gap = np.abs((us - u + math.pi) % TWO_PI - math.pi)
    others = ps[gap > window]
    sampled = float(np.min(np.linalg.norm(others - curve.point(np.array([u]))[0], axis=1)))
    # The curve is nowhere nearer than the nearest sample less half the sample spacing.
    half_spacing = 0.5 * float(np.max(np.linalg.norm(np.diff(ps, axis=0), axis=1)))
    other = max(sampled - half_spacing, 0.0)
    return 0.4 * min(other, _radius_min(curve))


def _rounding(*points: NDArray[np.float64]) -> float:
    """8 eps of the largest coordinate: what rounding leaves of a distance between points
    of this size (a difference of coordinates, squared, summed, square-rooted)."""
    return 8 * EPS * max(float(np.max(np.abs(p))) for p in points)


def _circular_gap(a: NDArray[np.float64] | float, b: NDArray[np.float64] | float) -> float:
    return float(np.max(np.abs((np.asarray(a) - np.asarray(b) + math.pi) % TWO_PI - math.pi)))


# --- RMSE ---------------------------------------------------------------------------------


def test_rmse_matches_a_hand_computation() -> None:
    p_ref = np.array([[0.0, 0.0, 1.0], [1.0, 2.0, 1.0], [-1.0, 0.5, 1.0]])
    error = np.array([[3.0, 4.0, 0.0], [0.0, 0.0, 12.0], [1.0, -1.0, 2.0]])
    p = p_ref + error
    tol = 8 * EPS * np.abs(p).max()  # rounding of the coordinates' size, not of the RMSE's
    assert rmse(p, p_ref) == pytest.approx(math.sqrt((25.0 + 0.0 + 2.0) / 3.0), abs=tol)
    assert rmse(p, p_ref, axes=(0, 1, 2)) == pytest.approx(
        math.sqrt((25.0 + 144.0 + 6.0) / 3.0), abs=tol
    )
    assert rmse(p, p_ref, axes=(1, 2)) == pytest.approx(
        math.sqrt((16.0 + 144.0 + 5.0) / 3.0), abs=tol
    )
    assert rmse(p_ref, p_ref) == 0.0


@pytest.mark.parametrize("axes", [(), (0, 0), (3,), (0, -1)])
def test_rmse_rejects_invalid_axes(axes: tuple[int, ...]) -> None:
    with pytest.raises(SpecError, match="axes"):
        rmse(np.zeros((2, 3)), np.zeros((2, 3)), axes=axes)


def test_rmse_rejects_mismatched_or_empty_arrays() -> None:
    with pytest.raises(SpecError, match="alike"):
        rmse(np.zeros((2, 3)), np.zeros((3, 3)))
    with pytest.raises(SpecError, match="alike"):
        rmse(np.zeros((0, 3)), np.zeros((0, 3)))
    with pytest.raises(SpecError, match=r"shape \(n, 3\)"):
        rmse(np.zeros((2, 2)), np.zeros((2, 2)))


# --- contouring error on the figure-eight ---------------------------------------------


def test_the_figure_eight_crosses_itself_at_its_centre() -> None:
    for curve in CURVES.values():
        a, b = curve.point(np.array([math.pi / 2, 3 * math.pi / 2]))
        atol = 8 * EPS * np.abs(curve.point(np.linspace(0.0, TWO_PI, 64))).max()
        np.testing.assert_allclose(a, curve.centre, atol=atol)
        np.testing.assert_allclose(b, curve.centre, atol=atol)


@SETTINGS
@given(
    plane=st.sampled_from(["xy", "yz"]),
    u=st.floats(0.0, TWO_PI, exclude_max=True),
    fraction=st.floats(-1.0, 1.0),
    three_d=st.booleans(),
)
def test_offset_along_the_normal_is_the_contouring_error(
    plane: str, u: float, fraction: float, three_d: bool
) -> None:
    curve = CURVES[plane]
    d = fraction * _safe_offset(curve, u)
    q = curve.point(np.array([u])) + d * _normal(curve, u)
    axes = None if three_d else _in_plane(curve)
    distance, u_star = contouring_errors(q, curve, axes=axes)
    assert abs(distance[0] - abs(d)) <= 1e-9
    if abs(d) > 1e-12:
        assert _circular_gap(u_star[0], u) <= 1e-9
    else:
        np.testing.assert_allclose(curve.point(u_star), q, atol=1e-9)


@SETTINGS
@given(
    plane=st.sampled_from(["xy", "yz"]),
    branch=st.sampled_from([math.pi / 2, 3 * math.pi / 2]),
    delta=st.floats(1e-3, 0.05),
    delta_sign=st.sampled_from([-1.0, 1.0]),
    fraction=st.floats(-1.0, 1.0).filter(lambda f: abs(f) > 1e-3),
)
def test_points_near_the_crossing_pick_their_own_branch(
    plane: str, branch: float, delta: float, delta_sign: float, fraction: float
) -> None:
    curve = CURVES[plane]
    u = branch + delta_sign * delta
    d = fraction * _safe_offset(curve, u)
    q = curve.point(np.array([u])) + d * _normal(curve, u)
    distance, u_star = contouring_errors(q, curve, axes=_in_plane(curve))
    assert abs(distance[0] - abs(d)) <= 1e-9
    assert _circular_gap(u_star[0], u) <= 1e-9


def test_offsets_at_the_crossing_along_either_branch_normal() -> None:
    """The seed's eight crosses itself at right angles, at inflection points: a point
    offset from the centre along one branch's normal lies (to third order) on the other
    branch, so its contouring error is far below the offset and its nearest point is on
    the other branch; the distance to the branch it was offset from would be wrong."""
    curve = SEED_EIGHT
    tree, half_spacing = _brute_force(curve)
    _, samples = _dense(curve, 4096)
    for u in (math.pi / 2, 3 * math.pi / 2):
        other = TWO_PI - u  # the other branch's parameter at the centre
        for d in (-0.01, 0.01):
            q = curve.point(np.array([u])) + d * _normal(curve, u)
            distance, u_star = contouring_errors(q, curve, axes=(0, 1))
            brute, _ = tree.query(q[:, :2])
            assert distance[0] < 1e-5
            assert distance[0] <= brute[0] + _rounding(q[:, :2], samples[:, :2])
            assert brute[0] ** 2 - distance[0] ** 2 <= 3.0 * half_spacing**2
            assert _circular_gap(u_star[0], other) < 0.01


@cache
def _brute_force(curve: GeronoCurve) -> tuple[cKDTree, float]:
    """A 1e6-sample tree of the in-plane curve and half its largest sample spacing."""
    _, ps = _dense(curve, 1_000_000)
    flat = ps[:, _in_plane(curve)]
    spacing = float(np.max(np.linalg.norm(np.diff(flat, axis=0), axis=1)))
    return cKDTree(flat), 0.5 * spacing


@pytest.mark.slow
@settings(max_examples=20, deadline=None)
@given(plane=st.sampled_from(["xy", "yz"]), seed=st.integers(0, 2**32 - 1))
def test_against_brute_force_dense_sampling(plane: str, seed: int) -> None:
    curve = CURVES[plane]
    cols = _in_plane(curve)
    rng = np.random.default_rng(seed)
    n = 200
    u = rng.uniform(0.0, TWO_PI, n)
    direction = rng.normal(size=(n, 2))
    direction /= np.linalg.norm(direction, axis=1)[:, None]
    q = curve.point(u)
    q[:, cols] += direction * rng.uniform(0.0, 0.3, n)[:, None]
    q[:, 3 - sum(cols)] += rng.normal(0.0, 0.5, n)  # ignored in-plane
    distance, u_star = contouring_errors(q, curve, axes=cols)
    tree, half_spacing = _brute_force(curve)
    brute, _ = tree.query(q[:, cols])
    atol = _rounding(q[:, cols], _dense(curve, 4096)[1][:, cols])
    # Never worse than a dense sample, and within the sampling resolution of the best one:
    # |q - p(u_j)|^2 <= CE^2 + (1 + kappa CE) (ds / 2)^2 for the sample u_j nearest to u*.
    assert np.all(distance <= brute + atol)
    # Squares carry the distances' rounding times (brute + distance).
    assert np.all(brute**2 - distance**2 <= 4.0 * half_spacing**2 + 2 * atol * (brute + distance))
    np.testing.assert_allclose(
        np.linalg.norm(curve.point(u_star)[:, cols] - q[:, cols], axis=1), distance, atol=atol
    )


@SETTINGS
@given(
    plane=st.sampled_from(["xy", "yz"]),
    seed=st.integers(0, 2**32 - 1),
    spread=st.floats(0.0, 0.5),
    three_d=st.booleans(),
)
def test_never_worse_than_a_sample_or_the_time_matched_reference(
    plane: str, seed: int, spread: float, three_d: bool
) -> None:
    curve = CURVES[plane]
    axes = [0, 1, 2] if three_d else _in_plane(curve)
    rng = np.random.default_rng(seed)
    u_ref = np.sort(rng.uniform(0.0, TWO_PI, 100))
    p_ref = curve.point(u_ref)
    p = p_ref + rng.normal(0.0, spread, p_ref.shape)
    distance, _ = contouring_errors(p, curve, axes=None if three_d else axes)
    tracking = np.linalg.norm((p - p_ref)[:, axes], axis=1)
    tol = _rounding(p[:, axes], _dense(curve, 4096)[1][:, axes])
    assert np.all(distance <= tracking + tol)
    for count in (4096, 10_007):
        _, ps = _dense(curve, count)
        nearest, _ = cKDTree(ps[:, axes]).query(p[:, axes])
        assert np.all(distance <= nearest + tol)


def test_in_plane_error_ignores_the_out_of_plane_offset() -> None:
    curve = VERTICAL_EIGHT
    u = np.linspace(0.1, 6.0, 7)
    q = curve.point(u)
    q[:, 0] += 0.25  # x is out of the y-z plane
    in_plane, u_in = contouring_errors(q, curve, axes=(1, 2))
    full, _ = contouring_errors(q, curve)
    np.testing.assert_allclose(in_plane, 0.0, atol=_rounding(q[:, 1:]))
    np.testing.assert_allclose(full, 0.25, atol=_rounding(q))
    assert _circular_gap(u_in, u) <= 1e-9


def test_non_finite_points_give_nan_and_empty_input_is_empty() -> None:
    q = SEED_EIGHT.point(np.array([0.3, 1.0]))
    q[1, 2] = np.nan
    distance, u = contouring_errors(q, SEED_EIGHT)
    assert distance[0] == pytest.approx(0.0, abs=_rounding(q[0]))
    assert np.isnan(distance[1])
    assert np.isnan(u[1])
    distance, u = contouring_errors(np.zeros((0, 3)), SEED_EIGHT)
    assert distance.shape == u.shape == (0,)


def test_contouring_errors_validates_its_arguments() -> None:
    with pytest.raises(SpecError, match=r"shape \(n, 3\)"):
        contouring_errors(np.zeros(3), SEED_EIGHT)
    with pytest.raises(SpecError, match="samples"):
        contouring_errors(np.zeros((1, 3)), SEED_EIGHT, samples=2)
    with pytest.raises(SpecError, match="seeds"):
        contouring_errors(np.zeros((1, 3)), SEED_EIGHT, seeds=0)
    with pytest.raises(SpecError, match="axes"):
        contouring_errors(np.zeros((1, 3)), SEED_EIGHT, axes=(0, 5))


def test_few_samples_still_converge_to_the_exact_foot() -> None:
    u = np.array([0.2, 1.3, 2.9, 4.4])
    q = SEED_EIGHT.point(u) + 0.05 * np.array([_normal(SEED_EIGHT, x) for x in u])
    distance, u_star = contouring_errors(q, SEED_EIGHT, samples=64, axes=(0, 1))
    np.testing.assert_allclose(distance, 0.05, atol=_rounding(q[:, :2]))
    assert _circular_gap(u_star, u) <= 1e-9


# --- other smooth curves: flat distances and open ends -------------------------------


@dataclass(frozen=True)
class Arc:
    """A circular arc of ``radius`` about the origin in the x-y plane, ``u`` = angle."""

    radius: float
    u_min: float
    u_max: float
    closed: bool

    def point(self, u: NDArray[np.float64]) -> NDArray[np.float64]:
        u = np.atleast_1d(u)
        return self.radius * np.column_stack([np.cos(u), np.sin(u), np.zeros_like(u)])

    def d1(self, u: NDArray[np.float64]) -> NDArray[np.float64]:
        u = np.atleast_1d(u)
        return self.radius * np.column_stack([-np.sin(u), np.cos(u), np.zeros_like(u)])

    def d2(self, u: NDArray[np.float64]) -> NDArray[np.float64]:
        return -self.point(u)


def test_circle_centre_where_the_distance_is_flat() -> None:
    circle = Arc(0.7, 0.0, TWO_PI, closed=True)
    tol = 8 * EPS * circle.radius  # the rounding of the circle's coordinates
    distance, _ = contouring_errors(np.zeros((1, 3)), circle)
    assert distance[0] == pytest.approx(0.7, abs=tol)
    angle = np.linspace(0.0, TWO_PI, 13)
    near_centre = 1e-7 * np.column_stack([np.cos(angle), np.sin(angle), np.zeros(13)])
    beyond = 0.3 * np.column_stack([np.cos(angle), np.sin(angle), np.zeros(13)])
    for offset, q in ((1e-7, near_centre), (0.3, beyond)):
        distance, u_star = contouring_errors(q, circle)
        np.testing.assert_allclose(distance, 0.7 - offset, atol=tol)
        assert _circular_gap(u_star, angle) <= 1e-6


def test_golden_section_fallback_finds_an_interior_minimum() -> None:
    circle = Arc(0.7, 0.0, TWO_PI, closed=True)
    theta = np.array([0.4, 2.0, 5.5])
    q = 0.3 * np.column_stack([np.cos(theta), np.sin(theta), np.zeros(3)])
    shape = contouring._Projected(circle, [0, 1, 2])
    u = contouring._golden(shape, q, theta - 0.01, theta + 0.003)
    np.testing.assert_allclose(u, theta, atol=1e-6)
    edge = contouring._golden(shape, q, theta + 0.001, theta + 0.01)  # minimum at the end
    np.testing.assert_allclose(edge, theta + 0.001, atol=1e-6)


def test_open_arc_ends_are_clamped() -> None:
    arc = Arc(1.0, 0.0, math.pi / 2, closed=False)
    q = np.array([[2.0, -1.0, 0.0], [-1.0, 2.0, 0.0], [0.6, 0.8, 0.5], [0.0, 0.0, 0.0]])
    distance, u = contouring_errors(q, arc, samples=50)
    tol = _rounding(q)
    assert distance[0] == pytest.approx(math.hypot(1.0, 1.0), abs=tol)
    assert u[0] == 0.0  # the clamped ends are the end samples: u_min, u_max exactly
    assert distance[1] == pytest.approx(math.hypot(1.0, 1.0), abs=tol)
    assert u[1] == math.pi / 2
    assert distance[2] == pytest.approx(0.5, abs=tol)
    assert u[2] == pytest.approx(math.atan2(0.8, 0.6), abs=1e-9)
    assert distance[3] == pytest.approx(1.0, abs=tol)


# --- polylines and points -----------------------------------------------------------


L_SHAPE = PolylineCurve(np.array([[0.0, 0.0, 1.0], [2.0, 0.0, 1.0], [2.0, 1.0, 1.0]]))


@pytest.mark.parametrize(
    ("q", "distance", "u"),
    [
        ((1.0, 0.5, 1.0), 0.5, 0.5),  # above the first segment
        ((-1.0, -1.0, 1.0), math.sqrt(2.0), 0.0),  # beyond the first end
        ((-3.0, 0.0, 1.0), 3.0, 0.0),  # on the extension of the first segment
        ((2.0, 3.0, 1.0), 2.0, 2.0),  # beyond the last end
        ((3.0, -1.0, 1.0), math.sqrt(2.0), 1.0),  # outside the corner
        ((2.5, 0.5, 1.0), 0.5, 1.5),  # beside the second segment
        ((1.9, 0.05, 1.0), 0.05, 0.95),  # inside the corner, nearer the first
        ((1.0, 0.0, 1.3), 0.3, 0.5),  # above the plane
    ],
)
def test_polyline_exact_segment_distances(
    q: tuple[float, float, float], distance: float, u: float
) -> None:
    got, u_star = contouring_errors(np.array([q]), L_SHAPE)
    # u is a segment index plus a fraction: the coordinates' rounding over a segment's
    # length, which is at least 1 here.
    tol = _rounding(np.array(q), L_SHAPE.vertices)
    assert got[0] == pytest.approx(distance, abs=tol)
    assert u_star[0] == pytest.approx(u, abs=tol)


@SETTINGS
@given(seed=st.integers(0, 2**32 - 1), vertices=st.integers(2, 9), closed=st.booleans())
def test_polyline_against_dense_sampling(seed: int, vertices: int, closed: bool) -> None:
    rng = np.random.default_rng(seed)
    v = rng.uniform(-1.0, 1.0, (vertices, 3))
    if closed:
        v = np.vstack([v, v[:1]])
    curve = PolylineCurve(v, closed=closed)
    q = rng.uniform(-2.0, 2.0, (50, 3))
    distance, u = contouring_errors(q, curve)
    dense_u = np.linspace(curve.u_min, curve.u_max, 20_001)
    brute, _ = cKDTree(curve.point(dense_u)).query(q)
    tol = _rounding(q, v)
    assert np.all(distance <= brute + tol)
    assert np.all(brute - distance <= 2e-3)
    assert np.all((curve.u_min <= u) & (u <= curve.u_max))
    np.testing.assert_allclose(np.linalg.norm(curve.point(u) - q, axis=1), distance, atol=tol)


def test_polyline_degenerate_segments_and_single_vertex() -> None:
    repeated = PolylineCurve(np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]))
    distance, u = contouring_errors(np.array([[-1.0, 0.0, 0.0], [0.5, 2.0, 0.0]]), repeated)
    # Small dyadic coordinates: every product, sum and square root here is exact.
    np.testing.assert_array_equal(distance, [1.0, 2.0])
    np.testing.assert_array_equal(u, [0.0, 1.5])
    single = PolylineCurve(np.array([[1.0, 2.0, 3.0]]))
    distance, u = contouring_errors(np.array([[1.0, 2.0, 4.0]]), single)
    assert distance[0] == pytest.approx(1.0)
    assert u[0] == 0.0


def test_polyline_in_plane_projection() -> None:
    curve = PolylineCurve(np.array([[0.0, 0.0, 0.0], [0.0, 2.0, 2.0]]))
    distance, u = contouring_errors(np.array([[5.0, 1.0, 0.0]]), curve, axes=(1, 2))
    # Exact: the fraction 2 / 8, the gap (0.5, -0.5), its square 0.5; sqrt rounds correctly.
    assert distance[0] == math.sqrt(0.5)
    assert u[0] == 0.25


def test_point_curve_is_the_distance_to_the_point() -> None:
    hover = PointCurve((1.0, -2.0, 1.5))
    q = np.array([[1.0, -2.0, 1.5], [4.0, 2.0, 1.5], [1.0, -2.0, 0.5]])
    distance, u = contouring_errors(q, hover)
    # Exact: the differences are 0, 3, 4 and -1, their squares sum to 0, 25, 1.
    np.testing.assert_array_equal(distance, [0.0, 5.0, 1.0])
    np.testing.assert_array_equal(u, 0.0)
    distance, _ = contouring_errors(q, hover, axes=(0, 1))
    np.testing.assert_array_equal(distance, [0.0, 5.0, 0.0])


# --- tracking_metrics ---------------------------------------------------------------


def _lap(
    curve: GeronoCurve, n: int = 801, period: float = 8.0
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    t = np.linspace(0.0, period, n)
    return t, curve.point(TWO_PI * t / period)


def test_tracking_metrics_of_a_perfect_lap() -> None:
    t, p_ref = _lap(SEED_EIGHT)
    result = tracking_metrics(t, p_ref, p_ref, curve=SEED_EIGHT)
    assert result.rmse_plane == 0.0
    assert result.rmse_3d == 0.0
    assert result.ce_avg is not None
    assert result.ce_max is not None
    assert result.ce_max <= _rounding(p_ref[:, :2])
    assert result.peak_speed is None
    assert result.peak_acceleration is None
    assert result.saturation_s is None
    assert result.duration_s == 8.0
    assert result.samples == 801
    assert result.plane_axes == (0, 1)


def test_tracking_metrics_summary_values() -> None:
    curve = SEED_EIGHT
    t, p_ref = _lap(curve, n=9, period=8.0)
    offset = np.zeros_like(p_ref)
    offset[:, 2] = 0.1  # a height error: no in-plane error at all
    offset[2, 0] = 0.02  # a lateral error at the centre (u = pi / 2), along x
    p = p_ref + offset
    v = np.zeros((9, 3))
    v[3] = (3.0, 4.0, 0.0)
    a = np.zeros((9, 3))
    a[5] = (0.0, 0.0, -9.0)
    saturated = np.zeros((9, 4), dtype=bool)
    saturated[[2, 3, 8], 1] = True  # held 1 s each, except the last sample
    result = tracking_metrics(t, p, p_ref, curve=curve, v=v, a=a, saturated=saturated)
    # The errors are differences of coordinates: rounding of the coordinates' size.
    tol = 8 * EPS * np.abs(p).max()
    assert result.rmse_plane == pytest.approx(math.sqrt(0.02**2 / 9), abs=tol)
    assert result.rmse_3d == pytest.approx(math.sqrt((9 * 0.01 + 0.02**2) / 9), abs=tol)
    ce, _ = contouring_errors(p, curve, axes=(0, 1))
    assert result.ce_avg == pytest.approx(float(np.mean(ce)), abs=tol)
    assert result.ce_max == pytest.approx(float(np.max(ce)), abs=tol)
    # The crossing: 2 cm along x from the centre is ~1.41 cm from both branches.
    assert result.ce_max == pytest.approx(0.02 / math.sqrt(2.0), abs=1e-6)
    assert result.ce_avg == pytest.approx(result.ce_max / 9, abs=tol)
    assert result.peak_speed == 5.0
    assert result.peak_acceleration == 9.0
    assert result.saturation_s == 2.0
    assert result.duration_s == 8.0
    assert result.samples == 9
    one_motor = tracking_metrics(t, p, p_ref, saturated=saturated[:, 1])
    assert one_motor.saturation_s == 2.0
    assert one_motor.ce_avg is None


def test_vertical_figure_eight_uses_its_own_plane() -> None:
    curve = VERTICAL_EIGHT
    t, p_ref = _lap(curve, n=101)
    p = p_ref.copy()
    p[:, 0] += 0.5  # out of the y-z plane: invisible in-plane
    p[:, 2] += 0.01
    result = tracking_metrics(t, p, p_ref, curve=curve)
    assert result.plane_axes == (1, 2)
    tol = 8 * EPS * np.abs(p).max()  # the rounding of p + offset
    assert result.rmse_plane == pytest.approx(0.01, abs=tol)
    assert result.rmse_3d == pytest.approx(math.hypot(0.5, 0.01), abs=tol)
    assert result.ce_max is not None
    assert result.ce_max <= 0.01 + tol
    seed_plane = tracking_metrics(t, p, p_ref, curve=curve, plane_axes=(0, 1))
    assert seed_plane.plane_axes == (0, 1)
    assert seed_plane.rmse_plane == pytest.approx(0.5, abs=tol)


def test_to_dict_is_json_ready() -> None:
    t, p_ref = _lap(SEED_EIGHT, n=5)
    p = p_ref.copy()
    p[0, 0] = np.nan
    result = tracking_metrics(t, p, p_ref, curve=SEED_EIGHT, v=np.ones((5, 3)))
    data = result.to_dict()
    text = json.dumps(data, allow_nan=False)
    assert json.loads(text) == data
    assert data["rmse_plane"] is None  # not finite
    assert data["ce_avg"] is None
    assert data["peak_speed"] == pytest.approx(math.sqrt(3.0))
    assert data["saturation_s"] is None
    assert data["samples"] == 5
    assert data["plane_axes"] == [0, 1]
    assert set(data) == {
        "rmse_plane",
        "rmse_3d",
        "ce_avg",
        "ce_max",
        "peak_speed",
        "peak_acceleration",
        "saturation_s",
        "duration_s",
        "samples",
        "plane_axes",
    }
    with pytest.raises(FrozenInstanceError):
        result.samples = 3  # type: ignore[misc]


def test_single_sample_flight() -> None:
    p = np.array([[0.0, 0.1, 1.0]])
    result = tracking_metrics([2.0], p, p, curve=PointCurve((0.0, 0.0, 1.0)), saturated=[True])
    assert result.duration_s == 0.0
    assert result.saturation_s == 0.0
    assert result.ce_max == pytest.approx(0.1)
    assert isinstance(result, TrackingMetrics)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"t": np.zeros(4)}, "same n"),
        ({"t": np.array([0.0, 1.0, 0.5])}, "non-decreasing"),
        ({"p_ref": np.zeros((2, 3))}, "same n"),
        ({"v": np.zeros((2, 3))}, "v has 2 samples"),
        ({"a": np.zeros((3, 2))}, r"shape \(n, 3\)"),
        ({"saturated": np.zeros(2, dtype=bool)}, "saturated"),
        ({"plane_axes": (0, 1, 2)}, "two axes"),
        ({"plane_axes": (1, 1)}, "axes"),
    ],
)
def test_tracking_metrics_validates_its_arguments(kwargs: dict[str, object], match: str) -> None:
    arguments: dict[str, object] = {
        "t": np.arange(3.0),
        "p": np.zeros((3, 3)),
        "p_ref": np.zeros((3, 3)),
    }
    arguments.update(kwargs)
    with pytest.raises(SpecError, match=match):
        tracking_metrics(**arguments)  # type: ignore[arg-type]


def test_public_names() -> None:
    assert metrics.__all__ == sorted(metrics.__all__)
    assert set(metrics.__all__) == {
        "TrackingMetrics",
        "contouring_errors",
        "rmse",
        "tracking_metrics",
    }
