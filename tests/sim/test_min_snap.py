from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dnnmrft_cli.errors import SpecError
from dnnmrft_cli.sim import min_snap as ms
from dnnmrft_cli.sim.min_snap import PiecewisePolynomial, hermite7, min_snap

EPS = float(np.finfo(float).eps)
#: The smallest normal double, the floor for the subnormal values hypothesis draws (5e-324
#: and up): there the rounding is a few subnormal steps, absolute, not relative to the size.
TINY = float(np.finfo(float).tiny)


def _closed_form(t, t0, duration, x0, x1, order):
    """x0 + (x1 - x0) (35 s^4 - 84 s^5 + 70 s^6 - 20 s^7) and its time derivatives."""
    coefficients = np.zeros(8)
    coefficients[4:] = [35.0, -84.0, 70.0, -20.0]
    poly = np.polynomial.Polynomial(coefficients).deriv(order)
    s = (t - t0) / duration
    value = (x1 - x0) * poly(s) / duration**order
    return value + (x0 if order == 0 else 0.0)


def _jumps(pp: PiecewisePolynomial, order: int) -> tuple[float, float]:
    """Largest jump of the order-th derivative at interior knots, and its scale."""
    starts, ends = pp.piece_ends(order)
    scale = max(np.max(np.abs(starts)), np.max(np.abs(ends)), 1e-300)
    if starts.size < 2:
        return 0.0, scale
    return float(np.max(np.abs(ends[:-1] - starts[1:]))), scale


def _term_scale(pp: PiecewisePolynomial, order: int) -> float:
    """Largest sum of the magnitudes of the terms a piece adds up for its ``order``-th
    derivative (time units): what the rounding of the coefficients (a BLAS product) and of
    their sum acts on, also where the terms cancel to a rest end's zero."""
    terms = np.abs(pp._derivative_coefficients(order)).sum(axis=1)
    return float(np.max(terms / pp.durations**order))


def test_hermite_basis_is_exact_inverse():
    ends, hermite = ms._end_matrix(), ms._hermite_matrix()
    # Each entry to the rounding of its 8-term product (and of 1/6 in B): 10 eps |E| |B|.
    bound = 10 * EPS * (np.abs(ends) @ np.abs(hermite))
    assert np.all(np.abs(ends @ hermite - np.eye(8)) <= bound)


@pytest.mark.parametrize(
    ("t0", "duration", "x0", "x1"), [(0.0, 8.0, 0.0, 2 * np.pi), (1.5, 2.5, 2.0, -1.0)]
)
def test_two_knots_reduce_to_the_closed_form(t0, duration, x0, x1):
    pp = min_snap([t0, t0 + duration], [x0, x1])
    t = np.linspace(t0, t0 + duration, 101)
    for order in range(5):
        expected = _closed_form(t, t0, duration, x0, x1, order)
        scale = np.max(np.abs(expected))
        np.testing.assert_allclose(pp.evaluate(t, order), expected, rtol=0, atol=1e-12 * scale)


def test_evaluate_holds_end_values_outside_and_keeps_shape():
    pp = min_snap([0.0, 1.0, 3.0], [1.0, 4.0, -2.0])
    before, after = np.array([-5.0, -0.1]), np.array([3.1, 100.0])
    np.testing.assert_array_equal(pp.evaluate(before), [1.0, 1.0])  # s = 0: exactly c_0
    np.testing.assert_allclose(pp.evaluate(after), -2.0, rtol=0, atol=64 * EPS * _term_scale(pp, 0))
    np.testing.assert_array_equal(pp.evaluate(after), pp.evaluate(3.0))
    for order in range(1, 8):
        np.testing.assert_array_equal(pp.evaluate(np.r_[before, after], order), 0.0)
    grid = np.linspace(-1.0, 4.0, 12).reshape(3, 4)
    assert pp.evaluate(grid, 2).shape == (3, 4)
    assert pp.evaluate(0.5).shape == ()
    np.testing.assert_array_equal(pp.evaluate(grid, 8), 0.0)


def test_rest_to_rest_at_both_ends():
    pp = min_snap([0.0, 0.7, 2.0, 2.4, 5.0], [0.0, 1.0, -1.0, 3.0, 2.0])
    for order in (1, 2, 3):
        # Zero up to the rounding of the terms that cancel there: 64 eps of their size
        # (measured up to 0.9 eps of it, 1.1e-12 in the acceleration, with Haswell's kernel).
        atol = 64 * EPS * _term_scale(pp, order)
        np.testing.assert_allclose(pp.evaluate([0.0, 5.0], order), 0.0, rtol=0, atol=atol)


def test_continuous_up_to_the_sixth_derivative_and_not_the_seventh():
    pp = min_snap([0.0, 1.0, 1.5, 4.0, 6.0], [0.0, 2.0, 1.0, -3.0, 0.5])
    for order in range(7):
        jump, scale = _jumps(pp, order)
        assert jump <= 1e-9 * scale, (order, jump, scale)
    jump, scale = _jumps(pp, 7)
    assert jump > 1e-3 * scale  # degree 7 leaves the 7th derivative free


def test_snap_integral_matches_quadrature():
    pp = min_snap([0.0, 1.0, 2.5, 3.0], [0.0, 1.0, -2.0, 0.5])
    nodes, weights = np.polynomial.legendre.leggauss(8)
    total = 0.0
    for a, b in zip(pp.breaks[:-1], pp.breaks[1:], strict=True):
        t = 0.5 * (b - a) * nodes + 0.5 * (a + b)
        total += 0.5 * (b - a) * float(np.sum(weights * pp.evaluate(t, 4) ** 2))
    assert pp.snap_integral() == pytest.approx(total, rel=1e-12)


def test_two_knot_snap_integral_is_the_closed_form_value():
    # integral_0^1 (d4/ds4 of 35 s^4 - 84 s^5 + 70 s^6 - 20 s^7)^2 ds = 100800 (exact).
    duration, rise = 2.0, 3.0
    pp = min_snap([0.0, duration], [0.0, rise])
    assert pp.snap_integral() == pytest.approx(100800.0 * rise**2 / duration**7, rel=1e-12)


def test_derivatives_match_finite_differences():
    pp = min_snap([0.0, 0.8, 2.0, 3.5], [1.0, -1.0, 2.0, 0.0])
    t = np.linspace(0.05, 3.45, 57)
    h = 1e-5
    for order in range(4):
        numeric = (pp.evaluate(t + h, order) - pp.evaluate(t - h, order)) / (2 * h)
        exact = pp.evaluate(t, order + 1)
        scale = np.max(np.abs(exact))
        np.testing.assert_allclose(exact, numeric, rtol=0, atol=1e-5 * scale)


def test_perturbing_interior_derivatives_raises_the_snap():
    times = np.array([0.0, 1.0, 2.2, 3.0, 4.5])
    values = np.array([0.0, 1.5, -0.5, 2.0, 1.0])
    best = min_snap(times, values)
    knots = np.column_stack([best.evaluate(times, r) for r in range(4)])
    # hermite7 with the optimal knot derivatives is the same polynomial.
    # The knot derivatives carry their evaluation's rounding, times B's entries (to 84).
    size = float(np.max(np.abs(best.coefficients)))
    np.testing.assert_allclose(
        hermite7(times, knots).coefficients, best.coefficients, rtol=0, atol=1e4 * EPS * size
    )
    j_best = best.snap_integral()
    rng = np.random.default_rng(7)
    for _ in range(40):
        perturbed = knots.copy()
        perturbed[1:-1, 1:] += rng.normal(scale=rng.choice([1e-3, 1e-1, 1.0]), size=(3, 3))
        assert hermite7(times, perturbed).snap_integral() > j_best
    # Tiny perturbations raise it quadratically: the gradient is zero at the optimum.
    for r in (1, 2, 3):
        perturbed = knots.copy()
        perturbed[2, r] += 1e-4
        increase = hermite7(times, perturbed).snap_integral() - j_best
        assert 0.0 < increase < 1e-6 * j_best


@pytest.mark.parametrize("seed", [3, 11, 29])
def test_matches_the_exact_kkt_solve_of_the_same_qp(seed):
    """Independent formulation: raw coefficients in local time, Gauss quadrature, KKT solve.

    The equality-constrained QP ``min c^T G c`` subject to ``A c = b`` is solved exactly
    from its KKT system ``[[2 G, A^T], [A, 0]] [c; lambda] = [0; b]`` (one direct
    factorisation: no iteration that could stall, unlike SLSQP).
    """
    rng = np.random.default_rng(seed)
    times = np.concatenate([[0.0], np.cumsum(rng.uniform(0.6, 1.6, size=3))])
    values = rng.uniform(-2.0, 2.0, size=4)
    durations = np.diff(times)
    m = durations.size

    def basis(tau, r):
        return np.array([math.perm(k, r) * tau ** (k - r) if k >= r else 0.0 for k in range(8)])

    rows, rhs = [], []

    def constrain(piece, tau, r, value, other=None, other_tau=0.0):
        row = np.zeros(8 * m)
        row[8 * piece : 8 * piece + 8] = basis(tau, r)
        if other is not None:
            row[8 * other : 8 * other + 8] -= basis(other_tau, r)
        rows.append(row)
        rhs.append(value)

    for i in range(m):
        constrain(i, 0.0, 0, values[i])
        constrain(i, durations[i], 0, values[i + 1])
    for r in (1, 2, 3):
        constrain(0, 0.0, r, 0.0)
        constrain(m - 1, durations[-1], r, 0.0)
        for i in range(m - 1):
            constrain(i, durations[i], r, 0.0, other=i + 1)
    a_eq, b_eq = np.array(rows), np.array(rhs)
    assert np.linalg.matrix_rank(a_eq) == a_eq.shape[0]  # independent constraints

    nodes, weights = np.polynomial.legendre.leggauss(6)  # exact for the degree-6 snap^2
    gram = np.zeros((8 * m, 8 * m))
    for i, duration in enumerate(durations):
        taus = 0.5 * duration * (nodes + 1.0)
        snap = np.array([basis(tau, 4) for tau in taus])
        gram[8 * i : 8 * i + 8, 8 * i : 8 * i + 8] = (
            0.5 * duration * snap.T @ (weights[:, None] * snap)
        )

    n, p = gram.shape[0], a_eq.shape[0]
    kkt = np.block([[2.0 * gram, a_eq.T], [a_eq, np.zeros((p, p))]])
    solution = np.linalg.solve(kkt, np.concatenate([np.zeros(n), b_eq]))
    coefficients, multipliers = solution[:n], solution[n:]
    # The oracle checks itself: feasible, and stationary (the KKT conditions hold).
    # Feasible to the rounding of the constraint products (terms up to 1e5 here).
    products = float(np.max(np.abs(a_eq) @ np.abs(coefficients)))
    np.testing.assert_allclose(a_eq @ coefficients, b_eq, rtol=0, atol=64 * EPS * products)
    stationarity = 2.0 * gram @ coefficients + a_eq.T @ multipliers
    np.testing.assert_allclose(stationarity, 0.0, rtol=0, atol=1e-8 * np.max(np.abs(multipliers)))
    optimum = float(coefficients @ gram @ coefficients)

    ours = min_snap(times, values)
    assert ours.snap_integral() == pytest.approx(optimum, rel=1e-8)
    t = np.linspace(times[0], times[-1], 41)
    piece = np.clip(np.searchsorted(times, t, side="right") - 1, 0, m - 1)
    for order in range(5):
        theirs = np.array(
            [
                basis(tt - times[i], order) @ coefficients[8 * i : 8 * i + 8]
                for tt, i in zip(t, piece, strict=True)
            ]
        )
        scale = float(np.max(np.abs(theirs)))
        np.testing.assert_allclose(ours.evaluate(t, order), theirs, rtol=0, atol=1e-8 * scale)


@settings(max_examples=60, deadline=None)
@given(
    start=st.floats(-10.0, 10.0),
    # Interval ratios up to 10: beyond that the rounding of the knot derivatives to double
    # alone makes the 4th-derivative jumps grow past 1e-9 (about 3e-9 at a ratio of 25).
    durations=st.lists(st.floats(0.5, 5.0), min_size=1, max_size=6),
    data=st.data(),
)
def test_property_interpolates_rests_and_is_smooth(start, durations, data):
    times = start + np.concatenate([[0.0], np.cumsum(durations)])
    values = np.array(
        data.draw(st.lists(st.floats(-10.0, 10.0), min_size=times.size, max_size=times.size))
    )
    pp = min_snap(times, values)
    value_scale = max(1.0, float(np.max(np.abs(values))))
    np.testing.assert_allclose(pp.evaluate(times), values, rtol=0, atol=1e-10 * value_scale)
    dense = np.linspace(times[0], times[-1], 201)
    for order in (1, 2, 3):
        scale = float(np.max(np.abs(pp.evaluate(dense, order))))
        np.testing.assert_allclose(
            pp.evaluate(times[[0, -1]], order), 0.0, atol=1e-10 * scale + TINY
        )
    for order in range(1, 5):
        # Relative to the derivative's largest value anywhere, not only at the knots: where
        # it is ~0 at every knot (values 0, 2, 0) the jumps are rounding of the interior size.
        jump, ends = _jumps(pp, order)
        scale = max(ends, float(np.max(np.abs(pp.evaluate(dense, order)))))
        assert jump <= 1e-9 * scale + TINY, (order, jump, scale)


@pytest.mark.parametrize(
    ("times", "values"),
    [
        ([0.0], [1.0]),
        ([0.0, 0.0], [1.0, 2.0]),
        ([0.0, 2.0, 1.0], [1.0, 2.0, 3.0]),
        ([0.0, np.inf], [1.0, 2.0]),
        ([0.0, 1.0], [1.0, 2.0, 3.0]),
        ([0.0, 1.0], [1.0, np.nan]),
    ],
)
def test_bad_knots_raise_value_error(times, values):
    with pytest.raises(SpecError, match="knot"):
        min_snap(times, values)


def test_negative_order_and_bad_shapes_raise():
    pp = min_snap([0.0, 1.0], [0.0, 1.0])
    with pytest.raises(SpecError, match="order"):
        pp.evaluate([0.5], -1)
    with pytest.raises(SpecError, match="coefficients"):
        PiecewisePolynomial(np.array([0.0, 1.0]), np.zeros((2, 8)))
    with pytest.raises(SpecError, match="knot_derivatives"):
        hermite7([0.0, 1.0], np.zeros((2, 3)))


def test_stacked_polynomials_agree_with_each_one_to_the_rounding_of_its_terms():
    times = np.cumsum(np.r_[0.0, np.random.default_rng(5).uniform(0.05, 0.3, 40)])
    values = np.random.default_rng(6).normal(size=(3, times.size))
    polys = [min_snap(times, v) for v in values]
    stack = ms.StackedPolynomials(tuple(polys))
    t = np.linspace(times[0] - 0.5, times[-1] + 0.5, 997)  # beyond both ends too
    got = stack.evaluate(t, (0, 1, 2, 3, 8))
    for order, values_at in zip((0, 1, 2, 3, 8), got, strict=True):
        assert values_at.shape == (t.size, 3)
        for axis, pp in enumerate(polys):
            scale = _term_scale(pp, order) if order < 8 else 0.0
            np.testing.assert_allclose(
                values_at[:, axis], pp.evaluate(t, order), rtol=0, atol=16 * EPS * scale
            )


def test_stacked_polynomials_need_shared_knots_and_valid_orders():
    a = min_snap([0.0, 1.0, 2.0], [0.0, 1.0, 0.0])
    b = min_snap([0.0, 1.5, 2.0], [0.0, 1.0, 0.0])
    with pytest.raises(SpecError, match="share their knot times"):
        ms.StackedPolynomials((a, b))
    with pytest.raises(SpecError, match="share their knot times"):
        ms.StackedPolynomials(())
    with pytest.raises(SpecError, match="orders must be >= 0"):
        ms.StackedPolynomials((a,)).evaluate([0.5], (0, -1))
