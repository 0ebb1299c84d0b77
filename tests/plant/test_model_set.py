"""The models consistent with a test (:mod:`dnnmrft_cli.plant.model_set`).

Against independent results: scipy's normal and chi-square quantiles for the radius;
closed forms of the bound of a linear, a monotone and a radial function over a ball; a
brute-force search over the ball's surface for a nonlinear one; and a Monte Carlo draw
of ``u ~ N(0, I)`` for what a one-sided bound at a confidence promises.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from dnnmrft_cli.errors import SpecError
from dnnmrft_cli.plant.model_set import ModelSet, whitened_bound
from dnnmrft_cli.plant.models import InnerProcess, LateralProcess

INNER = InnerProcess(K=68.0, T_prop=0.064, T1=0.2494, tau=0.0009)
NAMES = ("K", "T_prop", "T1", "tau")
W = np.array(
    [
        [0.05, 0.0, 0.0, 0.0],
        [0.02, 0.10, 0.0, 0.0],
        [-0.03, 0.05, 0.20, 0.0],
        [0.01, -0.04, 0.02, 0.30],
    ]
)


def _set(calibration: float = 1.0, w: np.ndarray = W) -> ModelSet:
    return ModelSet(INNER, NAMES, tuple(map(tuple, w)), 0.01, 800.0, calibration)


def test_the_process_at_u_moves_the_log_parameters_by_w_u():
    s = _set()
    assert s.process_at(np.zeros(4)) == INNER
    u = np.array([0.3, -1.0, 0.5, 2.0])
    moved = s.process_at(u)
    logs = np.log([INNER.K, INNER.T_prop, INNER.T1, INNER.tau]) + W @ u
    got = np.log([moved.K, moved.T_prop, moved.T1, moved.tau])
    np.testing.assert_allclose(got, logs, rtol=1e-12)
    # lower-triangular: the first direction moves every parameter, the last the delay only
    last = s.process_at([0, 0, 0, 1.0])
    assert (last.K, last.T_prop, last.T1) == (INNER.K, INNER.T_prop, INNER.T1)


def test_a_wide_set_stays_within_the_physical_range():
    s = _set()
    far = s.process_at([0, 0, 0, 100.0])  # tau e^30 times the centre's
    assert far.tau == InnerProcess.PHYSICAL["tau"][1]


def test_a_lateral_set():
    process = LateralProcess(K=1.15, T2=1.16, tau=0.0005)
    s = ModelSet(process, ("K", "T2", "tau"), ((0.1, 0, 0), (0, 0.2, 0), (0, 0, 0.3)), 1e-3, 99.0)
    assert s.dimension == 3
    moved = s.process_at([0, 1.0, 0])
    assert float(moved.T2) == pytest.approx(1.16 * math.exp(0.2), rel=1e-12)


@pytest.mark.parametrize("confidence", [0.6, 0.9, 0.95, 0.99, 0.999])
@pytest.mark.parametrize("calibration", [1.0, 2.5])
def test_the_radius_is_the_one_sided_normal_quantile_and_the_chi2_threshold(
    confidence, calibration
):
    r = _set(calibration).radius(confidence)
    assert r == pytest.approx(calibration * stats.norm.ppf(confidence), rel=1e-9)
    # the ends of a two-sided interval at 2c - 1 by one degree of freedom's chi2
    assert r == pytest.approx(calibration * math.sqrt(stats.chi2.ppf(2 * confidence - 1, 1)))


@pytest.mark.parametrize("confidence", [0.5, 1.0, 0.0, -0.2, 1.5, math.nan, math.inf, True, "0.9"])
def test_a_confidence_outside_a_half_to_one_is_refused(confidence):
    with pytest.raises(SpecError, match="confidence"):
        _set().radius(confidence)


@pytest.mark.parametrize(
    ("whitening", "calibration", "match"),
    [
        (np.triu(np.ones((4, 4))), 1.0, "lower-triangular"),
        (np.eye(3), 1.0, "4 x 4"),
        (np.eye(4) * math.nan, 1.0, "finite"),
        (np.eye(4), 0.0, "calibration"),
        (np.eye(4), -1.0, "calibration"),
        (np.eye(4), math.nan, "calibration"),
    ],
)
def test_a_malformed_set_is_refused(whitening, calibration, match):
    with pytest.raises(SpecError, match=match):
        ModelSet(INNER, NAMES, tuple(map(tuple, whitening)), 0.01, 100.0, calibration)


def test_the_set_is_written_and_read_back():
    s = _set(1.7)
    back = ModelSet.from_dict(s.to_dict(), "set.json")
    assert back == s
    np.testing.assert_array_equal(back.matrix, W)


def test_a_linear_function_is_bounded_exactly():
    a = np.array([1.0, -2.0, 0.5])
    low, high = whitened_bound(lambda u: 3.0 + float(a @ u), 3, 1.5)
    assert low == pytest.approx(3.0 - 1.5 * np.linalg.norm(a), rel=1e-12)
    assert high == pytest.approx(3.0 + 1.5 * np.linalg.norm(a), rel=1e-12)


def test_a_monotone_function_along_a_direction_is_bounded_exactly():
    """(The differences' gradient of ``exp(a u)`` is off ``a``'s direction by ``O(h^2)``.)"""
    a = np.array([0.3, 0.4])
    low, high = whitened_bound(lambda u: math.exp(float(a @ u)), 2, 2.0)
    assert low == pytest.approx(math.exp(-1.0), rel=1e-4)
    assert high == pytest.approx(math.exp(1.0), rel=1e-4)


def test_a_radial_function_without_gradient_at_the_centre_reaches_the_surface():
    low, high = whitened_bound(lambda u: float(u @ u), 4, 2.0)
    assert low == 0.0
    assert high == pytest.approx(4.0)


def test_a_nonlinear_function_is_bounded_near_a_brute_force_search():
    """A margin-like function: a ratio of a gain and a lag term over the ball."""

    def g(u: np.ndarray) -> float:
        return 2.0 * math.exp(-0.3 * u[0] + 0.1 * u[1] ** 2) / (1 + 0.2 * math.tanh(u[2]))

    radius = 1.645
    low, high = whitened_bound(g, 3, radius)
    rng = np.random.default_rng(0)
    points = rng.standard_normal((20000, 3))
    points = radius * points / np.linalg.norm(points, axis=1, keepdims=True)
    values = np.array([g(p) for p in points])
    assert low <= g(np.zeros(3)) <= high
    assert low == pytest.approx(values.min(), rel=0.03)
    assert high == pytest.approx(values.max(), rel=0.05)


def test_a_one_sided_bound_at_a_confidence_holds_that_often_for_a_gaussian_set():
    """u ~ N(0, I): the linear g's lower bound at radius Phi^-1(c) holds with probability c."""
    a = np.array([0.2, -0.5, 1.0, 0.1])
    s = _set()
    for confidence in (0.9, 0.95):
        low, _ = whitened_bound(lambda u, a=a: float(a @ u), 4, s.radius(confidence))
        draws = np.random.default_rng(1).standard_normal((40000, 4)) @ a
        held = float(np.mean(draws >= low))
        assert held == pytest.approx(confidence, abs=0.005)


@pytest.mark.parametrize(
    ("dimension", "radius", "match"),
    [(0, 1.0, "dimension"), (17, 1.0, "dimension"), (2.0, 1.0, "dimension"),
     (2, -1.0, "radius"), (2, math.nan, "radius"), (2, math.inf, "radius")],
)  # fmt: skip
def test_bad_bound_requests_are_refused(dimension, radius, match):
    with pytest.raises(SpecError, match=match):
        whitened_bound(lambda u: 0.0, dimension, radius)


def test_a_zero_radius_gives_the_value():
    assert whitened_bound(lambda u: 1.25 + float(u.sum()), 3, 0.0) == (1.25, 1.25)
