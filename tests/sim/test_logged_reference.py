"""The logged reference as a trajectory: positions, exact derivatives, window, bounds."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dnnmrft_cli.errors import NothingUsableError, ResourceLimitError
from dnnmrft_cli.sim.figure_eight import FigureEight
from dnnmrft_cli.sim.logged_reference import MAX_REPLAY_S, LoggedTrajectory, moving_window


def _figure_eight_log(rate_hz: float = 125.0, decimals: int = 4):
    truth = FigureEight()  # 3 x 1.5 m, one 8 s lap, the seed's fastest
    t = np.arange(-2.0, 10.0 + 1e-9, 1.0 / rate_hz)
    r = truth.sample(t)
    return t, r, np.round(r.p, decimals)


def test_rounded_figure_eight_gives_its_exact_derivatives_back():
    # The sample logs keep 4 decimals (0.1 mm) at 125 Hz: an interpolating spline would
    # read the rounding as accelerations of 1.6 m/s^2; the least-squares one must not.
    t, truth, p = _figure_eight_log()
    trajectory = LoggedTrajectory.from_samples(t, p)
    got = trajectory.sample(t - t[0])
    assert trajectory.t0 == pytest.approx(-2.0)
    assert np.max(np.abs(got.p - truth.p)) < 1e-4
    speed, accel = np.max(np.abs(truth.v)), np.max(np.abs(truth.a))
    assert np.max(np.abs(got.v - truth.v)) < 0.005 * speed
    assert np.max(np.abs(got.a - truth.a)) < 0.04 * accel


def test_before_and_after_the_reference_holds_its_ends_at_rest():
    t, _, p = _figure_eight_log()
    trajectory = LoggedTrajectory.from_samples(t, p)
    outside = trajectory.sample(np.array([-1.0, trajectory.duration_s + 3.0]))
    np.testing.assert_array_equal(outside.v, 0.0)
    np.testing.assert_array_equal(outside.a, 0.0)
    np.testing.assert_allclose(outside.p[1], trajectory.sample([trajectory.duration_s]).p[0])
    curve = trajectory.curve()
    assert (curve.u_min, curve.u_max) == (0.0, trajectory.duration_s)
    np.testing.assert_allclose(curve.point(np.array([1.0])), trajectory.sample([1.0]).p)
    np.testing.assert_allclose(curve.d1(np.array([1.0])), trajectory.sample([1.0]).v)


@settings(max_examples=40, deadline=None)
@given(
    coefficients=st.lists(st.floats(-2.0, 2.0), min_size=12, max_size=12),
    rate=st.sampled_from([50.0, 120.0, 250.0, 1000.0]),
    length=st.floats(0.5, 20.0),
)
def test_a_cubic_reference_is_reproduced_exactly(coefficients, rate, length):
    # Cubic splines hold every cubic: positions, velocities and accelerations of a cubic
    # reference come back to rounding, whatever the rate and the length.
    c = np.array(coefficients).reshape(4, 3)
    t = np.arange(0.0, length, 1.0 / rate)
    if t.size < 8:
        return
    u = t / length
    p = c[0] + np.outer(u, c[1]) + np.outer(u**2, c[2]) + np.outer(u**3, c[3])
    v = (c[1] + 2 * np.outer(u, c[2]) + 3 * np.outer(u**2, c[3])) / length
    a = (2 * c[2] + 6 * np.outer(u, c[3])) / length**2
    got = LoggedTrajectory.from_samples(t, p).sample(t)
    scale = 1.0 + np.max(np.abs(c))
    np.testing.assert_allclose(got.p, p, atol=1e-9 * scale)
    np.testing.assert_allclose(got.v, v, atol=1e-7 * scale)
    np.testing.assert_allclose(got.a, a, atol=1e-5 * scale)


def test_the_moving_window_brackets_the_motion():
    t = np.arange(0.0, 10.0, 0.01)
    p = np.zeros((t.size, 3))
    p[:, 0] = np.clip(t - 3.0, 0.0, 4.0)  # moves from 3 s to 7 s
    start, end = moving_window(t, p)
    assert start == pytest.approx(3.0, abs=0.011)
    assert end == pytest.approx(7.0, abs=0.011)
    hover = np.ones((t.size, 3))
    assert moving_window(t, hover) == (t[0], t[-1])


@pytest.mark.parametrize(
    ("t", "p"),
    [
        (np.arange(5.0), np.zeros((5, 3))),  # too few samples
        (np.array([0.0, 1.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0]), np.zeros((8, 3))),  # repeats
        (np.arange(8.0), np.full((8, 3), np.nan)),
    ],
)
def test_unusable_references_are_refused(t, p):
    with pytest.raises(NothingUsableError):
        LoggedTrajectory.from_samples(t, p)


def test_a_reference_longer_than_the_bound_is_refused_before_fitting():
    t = np.linspace(0.0, MAX_REPLAY_S + 1.0, 100)
    with pytest.raises(ResourceLimitError, match="at most"):
        LoggedTrajectory.from_samples(t, np.zeros((t.size, 3)))


def test_logged_velocity_and_acceleration_are_flown_in_place_of_the_derivatives():
    # Positions rounded to 1 cm at 50 Hz: their derivatives are poor; the logged
    # velocity and acceleration (exact here) must be what the trajectory gives.
    t, truth, _ = _figure_eight_log(rate_hz=50.0)
    coarse = np.round(truth.p, 2)
    derived = LoggedTrajectory.from_samples(t, coarse).sample(t - t[0])
    logged = LoggedTrajectory.from_samples(
        t, coarse, velocity=(t, truth.v), acceleration=(t, truth.a)
    )
    at = np.linspace(0.0, logged.duration_s, 2001)  # between the samples, too
    got = logged.sample(at)
    exact = FigureEight().sample(at + logged.t0)
    # Linear interpolation of 50 Hz samples: within a fraction of a per cent.
    assert np.max(np.abs(got.v - exact.v)) < 2e-3 * np.max(np.abs(exact.v))
    assert np.max(np.abs(got.a - exact.a)) < 5e-3 * np.max(np.abs(exact.a))
    assert np.max(np.abs(derived.a - truth.a)) > 10 * np.max(np.abs(got.a - exact.a))
    # Positions still come from the position spline.
    np.testing.assert_allclose(got.p, LoggedTrajectory.from_samples(t, coarse).sample(at).p)


def test_a_logged_derivative_with_gaps_is_refused():
    t, truth, p = _figure_eight_log()
    bad = truth.v.copy()
    bad[5, 1] = np.nan
    with pytest.raises(NothingUsableError, match="velocity"):
        LoggedTrajectory.from_samples(t, p, velocity=(t, bad))


def test_where_the_logged_velocity_is_absent_the_positions_derivative_is_flown():
    # Velocity and acceleration logged from 1 s on, with a 2 s gap (PX4 logs NaN on an
    # axis it does not control; the reader drops those samples): before the first
    # sample and inside the gap the trajectory flies the positions' derivatives, as
    # where none is logged; elsewhere the logged samples, interpolated.
    t, truth, p = _figure_eight_log(rate_hz=50.0)
    rel = t - t[0]
    logged = ((rel >= 1.0) & (rel < 4.0)) | (rel >= 6.0)
    trajectory = LoggedTrajectory.from_samples(
        t, p, velocity=(t[logged], truth.v[logged]), acceleration=(t[logged], truth.a[logged])
    )
    derived = LoggedTrajectory.from_samples(t, p)
    at = np.linspace(0.0, trajectory.duration_s, 3001)
    got, spline = trajectory.sample(at), derived.sample(at)
    kept = rel[logged]
    before, after = kept[kept < 5.0][-1], kept[kept > 5.0][0]  # the gap's ends
    absent = (at < kept[0]) | ((at > before) & (at < after))
    np.testing.assert_array_equal(got.v[absent], spline.v[absent])
    np.testing.assert_array_equal(got.a[absent], spline.a[absent])
    exact = FigureEight().sample(at[~absent] + trajectory.t0)
    assert np.max(np.abs(got.v[~absent] - exact.v)) < 2e-3 * np.max(np.abs(exact.v))
    assert np.max(np.abs(got.a[~absent] - exact.a)) < 5e-3 * np.max(np.abs(exact.a))
    # An interpolation across the gap would be far off the reference there.
    middle = (at > 4.5) & (at < 5.5)
    across = np.column_stack(
        [np.interp(at[middle], rel[logged], truth.v[logged, j]) for j in range(3)]
    )
    inside = FigureEight().sample(at[middle] + trajectory.t0).v
    assert np.max(np.abs(across - inside)) > 0.3 * np.max(np.abs(truth.v))
    assert np.max(np.abs(got.v[middle] - inside)) < 0.01 * np.max(np.abs(truth.v))
