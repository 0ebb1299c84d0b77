"""The network's features and the simulated test flights, against independent results."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dnnmrft_cli.identification.class_costs import predicted_period, unit_gain
from dnnmrft_cli.identification.features import FEATURES, PHASE_POINTS, cycle_features
from dnnmrft_cli.mrft.last_cycle import last_cycle
from dnnmrft_cli.mrft.law import MrftParameters
from dnnmrft_cli.mrft.simulator import simulate_mrft
from dnnmrft_cli.plant.cascade import LateralCascade
from dnnmrft_cli.plant.controller import PidGains
from dnnmrft_cli.plant.models import InnerProcess, LateralProcess
from dnnmrft_cli.training.flights import Conditions, fly
from dnnmrft_cli.training.joint_cost import mrft_frequency

ROLL = InnerProcess(K=68.0, T_prop=0.064, T1=0.2494, tau=0.0009)


_RESPONSE = simulate_mrft(ROLL, MrftParameters(beta=-0.73, h=0.06), dt=1e-3, duration=3.0)


def _cycle(offset=0.0, scale=1.0):
    r = _RESPONSE
    rises = np.flatnonzero(np.diff(r.u) > 0) + 1
    falls = np.flatnonzero(np.diff(r.u) < 0) + 1
    a, b = r.t[rises[-2]], r.t[rises[-1]]
    f = r.t[falls[(r.t[falls] > a) & (r.t[falls] < b)][0]]
    return last_cycle(r.t, offset + scale * r.y, a, f, b), b - a


@settings(max_examples=30)
@given(st.floats(-50, 50), st.floats(1e-3, 1e3))
def test_features_do_not_see_the_output_offset_or_scale(offset, scale):
    base, _ = _cycle()
    moved, _ = _cycle(offset, scale)
    np.testing.assert_allclose(cycle_features(moved, -0.73), cycle_features(base, -0.73), atol=1e-7)


def test_features_carry_the_period_duty_and_beta():
    cycle, period = _cycle()
    f = cycle_features(cycle, -0.7)
    assert f.shape == (FEATURES,)
    assert f[PHASE_POINTS] == pytest.approx(math.log(period))
    assert f[PHASE_POINTS + 1] == pytest.approx(0.5, abs=0.01)  # no bias: half the cycle at +h
    assert f[PHASE_POINTS + 2] == -0.7
    assert cycle_features(cycle, math.nan)[PHASE_POINTS + 2] == -0.73
    assert f[:PHASE_POINTS].max() <= 1 + 1e-9
    assert f[:PHASE_POINTS].min() >= -1 - 1e-9


def test_predicted_period_is_the_exact_test_frequency():
    inner = InnerProcess(K=np.ones(3), T_prop=np.array([0.015, 0.064, 0.3]),
                         T1=np.array([0.2, 0.2494, 2.0]), tau=np.array([0.0005, 0.0009, 0.03]))  # fmt: skip
    got = predicted_period(inner, -0.73)
    want = [2 * math.pi / mrft_frequency(inner.member(i), -0.73) for i in range(3)]
    np.testing.assert_allclose(got, want, rtol=1e-4)
    cascade = LateralCascade(ROLL, PidGains(1.44, 0.0, 0.164), LateralProcess(K=1.0, T2=1.16, tau=0.05))
    assert predicted_period(cascade, -0.73)[0] == pytest.approx(
        2 * math.pi / mrft_frequency(cascade, -0.73), rel=1e-4
    )


def test_unit_gain_puts_the_test_point_at_one():
    scaled = unit_gain(ROLL, -0.73)
    omega = mrft_frequency(ROLL, -0.73)
    assert abs(scaled.frequency_response(omega)) == pytest.approx(1.0, rel=1e-4)


def test_a_clean_flight_reads_back_the_simulated_cycle():
    """The segment finder on the decimated log gives the simulator's own limit cycle."""
    conditions = Conditions(-0.73, 5, 1000.0, 250.0)
    segment = fly(ROLL, conditions, seed=1, h=0.06)[0]
    assert segment is not None
    scaled = unit_gain(ROLL, -0.73)
    r = simulate_mrft(scaled, conditions.law(0.06), dt=1e-3, duration=4.0)
    cycle = r.limit_cycle()
    assert segment.period_s == pytest.approx(cycle.period_s, rel=0.01)
    assert segment.amplitude == pytest.approx(cycle.amplitude, rel=0.02)


@pytest.mark.parametrize("bias", [-0.4, 0.25])
def test_relay_bias_shows_in_the_duty_cycle(bias):
    """Over a steady cycle of an integrating process the mean input is zero."""
    segment = fly(ROLL, Conditions(-0.73, 5, 1000.0, 1000.0, bias=bias), seed=2)[0]
    assert segment is not None
    duty = cycle_features(segment.last_cycle, segment.beta)[PHASE_POINTS + 1]
    assert 1 - 2 * duty == pytest.approx(bias, abs=0.02)
