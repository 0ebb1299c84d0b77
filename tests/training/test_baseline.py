"""The non-parametric baseline: describing function, fixed rules, and its J against a simulation."""

from __future__ import annotations

import math
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

from dnnmrft_cli.errors import NothingUsableError
from dnnmrft_cli.plant.controller import PidGains
from dnnmrft_cli.plant.models import InnerProcess
from dnnmrft_cli.training.baseline import (
    INNER_RULE,
    LATERAL_RULE,
    baseline_tuning,
    describing_function_gain,
    typical_lateral_rule,
)
from dnnmrft_cli.tuning.homogeneous_rules import pm_rule

EPS = float(np.finfo(float).eps)


def _segment(amplitude: float, h: float, period: float) -> Any:
    """What the baseline reads of a segment: amplitude, relay amplitude and period."""
    return SimpleNamespace(amplitude=amplitude, h=h, period_s=period)


def test_describing_function_gain_and_rule_by_hand():
    # a0 = 0.2, h = 0.5: |G| = pi 0.2 / 2 = 0.314159...; Kp = 0.3849 / |G|, Kd = Kp 0.3817 T0.
    tuned = baseline_tuning(_segment(0.2, 0.5, 0.4), INNER_RULE)
    assert describing_function_gain(_segment(0.2, 0.5, 0.4)) == pytest.approx(0.3141592654)
    assert tuned.gains.kp == pytest.approx(1.2251748, rel=1e-6)
    assert tuned.gains.kd == pytest.approx(1.2251748 * 0.3817 * 0.4, rel=1e-6)
    assert tuned.gains.ki == 0.0


def test_the_gains_scale_with_the_measured_gain_and_period():
    one = baseline_tuning(_segment(0.2, 0.5, 0.4), INNER_RULE).gains
    two = baseline_tuning(_segment(0.4, 0.5, 0.8), INNER_RULE).gains
    assert two.kp == pytest.approx(one.kp / 2)
    assert two.kd == pytest.approx(one.kd)  # half the gain, twice the period


def test_the_inner_rule_is_the_phase_margin_form_at_its_nominal_margin():
    pm = math.radians(INNER_RULE.nominal_phase_margin_deg)
    rule = pm_rule(INNER_RULE.beta, pm)
    # c3 round trip through the margin: the margin's rounding (eps of the angles added,
    # atan(2 pi c3) + |asin(beta)|) comes back through tan's slope 1 + x^2, over 2 pi.
    x = 2 * math.pi * INNER_RULE.c3
    angles = math.atan(x) + abs(math.asin(INNER_RULE.beta))
    c3_tol = 16 * EPS * (1 + x**2) * angles / (2 * math.pi)
    assert float(rule.c3) == pytest.approx(INNER_RULE.c3, rel=0, abs=c3_tol)
    assert float(rule.c1) == pytest.approx(INNER_RULE.c1, abs=1e-4)  # the seed's 4 digits
    assert INNER_RULE.nominal_phase_margin_deg == pytest.approx(20.48, abs=0.01)


def test_the_lateral_rule_is_what_tune_gives_on_the_typical_cascade():
    found = typical_lateral_rule()
    assert found.beta == pytest.approx(LATERAL_RULE.beta, abs=1e-4)
    assert found.c1 == pytest.approx(LATERAL_RULE.c1, abs=1e-4)
    assert found.c3 == pytest.approx(LATERAL_RULE.c3, abs=1e-4)


@pytest.mark.parametrize("amplitude", [math.nan, 0.0, -1.0])
def test_a_segment_without_an_amplitude_is_refused(amplitude):
    with pytest.raises(NothingUsableError, match="describing function"):
        baseline_tuning(_segment(amplitude, 0.5, 0.4), INNER_RULE)


def simulated_ise(
    process: InnerProcess, gains: PidGains, dt: float = 1e-4, end: float = 25.0
) -> float:
    """ISE of a unit step by a time-domain simulation (an oracle independent of tuning.ise).

    ``K e^(-tau s) / (s (T_prop s + 1)(T1 s + 1))`` as ``T_prop T1 y''' + (T_prop + T1) y''
    + y' = K u(t - tau)``, integrated exactly over each step with the input held (zero-order
    hold by the matrix exponential); ``u = kp (1 - y) - kd y'`` (derivative on the
    measurement, as the package's controllers).
    """
    from scipy.linalg import expm

    k, a, b, tau = float(process.K), float(process.T_prop), float(process.T1), float(process.tau)
    system = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0 / (a * b), -(a + b) / (a * b)]])
    forcing = np.array([0.0, 0.0, k / (a * b)])
    block = np.zeros((4, 4))
    block[:3, :3] = system * dt
    block[:3, 3] = forcing * dt
    exact = expm(block)
    step, kick = exact[:3, :3], exact[:3, 3]
    lag = round(tau / dt)
    delayed = [0.0] * lag
    x = np.zeros(3)
    total = 0.0
    for _ in range(round(end / dt)):
        e = 1.0 - x[0]
        total += e * e * dt
        delayed.append(gains.kp * e - gains.kd * x[1])
        x = step @ x + kick * delayed.pop(0)
    return total


@pytest.mark.slow
def test_simulated_ise_oracle_matches_the_exact_ise_on_a_hand_made_case():
    """The oracle used by the evaluation tests agrees with the package's exact ISE (0.2 %)."""
    from dnnmrft_cli.tuning.ise import integral_square_error
    from dnnmrft_cli.tuning.loop import GriddedLoop

    process = InnerProcess(K=5.0, T_prop=0.05, T1=0.5, tau=0.01)
    gains = PidGains(kp=1.5, kd=0.3)
    exact = integral_square_error(
        GriddedLoop(process), np.array([gains.kp]), np.array([0.0]), np.array([gains.kd])
    )
    assert simulated_ise(process, gains) == pytest.approx(float(exact[0]), rel=2e-3)
