"""The bounded Nelder-Mead: known minima, the bounds, the budget, and scipy's steps."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.optimize

from dnnmrft_cli.errors import SpecError
from dnnmrft_cli.tuning.nelder_mead import nelder_mead

EPS = float(np.finfo(float).eps)


def rosenbrock(x):
    return float(np.sum(100.0 * (x[1:] - x[:-1] ** 2) ** 2 + (1.0 - x[:-1]) ** 2))


def start_simplex(x0, step):
    x0 = np.asarray(x0, dtype=float)
    return np.vstack([x0, x0 + np.diag(np.broadcast_to(step, x0.shape))])


@pytest.mark.parametrize("seed", range(5))
def test_reaches_the_minimum_of_a_quadratic(seed):
    """``(x - c)' A (x - c)``, A positive definite: the minimum is ``c``, value 0."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 4))
    q = np.linalg.qr(rng.normal(size=(n, n)))[0]
    a = q @ np.diag(rng.uniform(0.5, 5.0, n)) @ q.T
    c = rng.uniform(-1, 1, n)
    bounds = np.array([[-3.0, 3.0]] * n)
    result = nelder_mead(
        lambda x: float((x - c) @ a @ (x - c)),
        start_simplex(rng.uniform(-2, 2, n), 0.5),
        bounds,
        xatol=1e-9,
        fatol=1e-14,
        maxfev=4000,
    )
    np.testing.assert_allclose(result.x, c, atol=1e-6)
    assert result.fun == pytest.approx(0.0, abs=1e-11)


@pytest.mark.parametrize("n", [2, 3])
def test_reaches_the_rosenbrock_minimum(n):
    result = nelder_mead(
        rosenbrock,
        start_simplex(np.full(n, -0.5), 0.3),
        np.array([[-2.0, 2.0]] * n),
        xatol=1e-10,
        fatol=1e-14,
        maxfev=5000,
    )
    np.testing.assert_allclose(result.x, np.ones(n), atol=1e-6)


def test_minimum_on_a_bound():
    """A separable quadratic: the bounded minimum is its centre clipped to the box."""
    centre = np.array([2.0, -0.3, -5.0])
    weights = np.array([1.0, 3.0, 0.5])
    bounds = np.array([[-1.0, 1.0], [-1.0, 1.0], [-2.0, 0.0]])
    seen = []

    def cost(x):
        seen.append(x)
        return float(weights @ (x - centre) ** 2)

    result = nelder_mead(
        cost, start_simplex([0.0, 0.5, -1.0], 0.4), bounds, xatol=1e-10, fatol=1e-14
    )
    np.testing.assert_allclose(result.x, np.clip(centre, bounds[:, 0], bounds[:, 1]), atol=1e-7)
    visited = np.array(seen)
    assert np.all(visited >= bounds[:, 0])
    assert np.all(visited <= bounds[:, 1])


def test_infinite_region_is_avoided():
    """``inf`` outside the unit disc (an infeasible rule): the minimum inside is found."""

    def cost(x):
        return math.inf if x @ x > 1 else float((x[0] - 0.5) ** 2 + (x[1] + 0.25) ** 2)

    result = nelder_mead(
        cost, start_simplex([-0.5, 0.5], 0.2), np.array([[-2.0, 2.0]] * 2), xatol=1e-9, fatol=1e-14
    )
    np.testing.assert_allclose(result.x, [0.5, -0.25], atol=1e-6)


@pytest.mark.parametrize("maxfev", [1, 3, 17, 60])
def test_evaluation_budget(maxfev):
    calls = []

    def cost(x):
        calls.append(1)
        return rosenbrock(x)

    result = nelder_mead(
        cost,
        start_simplex([-1.2, 1.0], 0.1),
        np.array([[-2.0, 2.0]] * 2),
        xatol=0,
        fatol=0,
        maxfev=maxfev,
    )
    assert len(calls) == result.nfev == maxfev


def test_default_budget_is_200_per_variable():
    result = nelder_mead(
        rosenbrock, start_simplex([-1.2, 1.0], 0.1), np.array([[-2.0, 2.0]] * 2), xatol=0, fatol=0
    )
    assert result.nfev <= 400


CASES = {
    "rosenbrock": (rosenbrock, [-1.2, 1.0], 0.3, [(-2, 2), (-1, 3)], {}),
    "rosenbrock, tight": (
        rosenbrock,
        [-1.2, 1.0],
        0.3,
        [(-2, 2), (-1, 3)],
        {"xatol": 1e-9, "fatol": 1e-12, "maxfev": 3000},
    ),
    "on a bound": (
        rosenbrock,
        [0.5, 0.5, 0.5],
        0.3,
        [(-2, 0.8)] * 3,
        {"xatol": 1e-8, "fatol": 1e-10, "maxfev": 2000},
    ),
    "budget spent": (
        rosenbrock,
        [-1.2, 1.0],
        0.3,
        [(-2, 2), (-1, 3)],
        {"xatol": 0, "fatol": 0, "maxfev": 37},
    ),
    "simplex above the box": (
        rosenbrock,
        [1.9, 0.5],
        0.3,
        [(-2, 2), (-1, 3)],
        {"xatol": 1e-8, "fatol": 1e-10, "maxfev": 1000},
    ),
    "plateaus (shrinks)": (
        lambda x: float(np.floor(10 * np.sum((x - 0.3) ** 2))),
        [-1.0, 1.0],
        0.4,
        [(-2, 2), (-2, 2)],
        {"xatol": 1e-8, "fatol": 1e-10, "maxfev": 1000},
    ),
    "with inf": (
        lambda x: math.inf if x[0] > 0.9 else rosenbrock(x),
        [-1.0, 0.0],
        0.4,
        [(-2, 2), (-2, 2)],
        {"xatol": 1e-8, "fatol": 1e-10, "maxfev": 1000},
    ),
}


@pytest.mark.parametrize("name", list(CASES))
def test_follows_scipy(name):
    """Same simplex and options: scipy's bounded Nelder-Mead takes the same steps."""
    func, x0, step, bounds, options = CASES[name]
    simplex = start_simplex(x0, step)
    ours = nelder_mead(func, simplex, np.array(bounds, dtype=float), **options)
    theirs = scipy.optimize.minimize(
        func,
        simplex[0],
        method="Nelder-Mead",
        bounds=bounds,
        options={"initial_simplex": simplex, **options},
    )
    assert ours.nfev == theirs.nfev
    # A coordinate near 0 is a difference of vertices of the box's size: rounding of that size.
    box = float(np.abs(np.array(bounds, dtype=float)).max())
    np.testing.assert_allclose(ours.x, theirs.x, rtol=1e-12, atol=64 * EPS * box)
    assert ours.fun == pytest.approx(theirs.fun, rel=1e-12, abs=1e-300)


def test_refuses_a_bad_simplex():
    with pytest.raises(SpecError, match="simplex"):
        nelder_mead(rosenbrock, np.zeros((2, 2)), np.array([[-1.0, 1.0]] * 2))
