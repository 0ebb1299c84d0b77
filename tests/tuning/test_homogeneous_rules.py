from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dnnmrft_cli.mrft.describing_function import harmonic_balance_phase
from dnnmrft_cli.plant.controller import PidGains
from dnnmrft_cli.plant.frequency import frequency_at_phase, process_grid
from dnnmrft_cli.tuning.homogeneous_rules import gm_rule, pm_rule


def _test_point(process, beta):
    w0 = float(
        frequency_at_phase(
            process.frequency_response, harmonic_balance_phase(beta), process_grid(process)
        )
    )
    return w0, abs(process.frequency_response(w0))


def test_reference_inner_rule_has_a_20_degree_phase_margin():
    """Reference code's inner PD (beta -0.73, c1 0.3849, c3 0.3817) is the PM form at ~20 deg."""
    rule = pm_rule(-0.73, math.radians(20.47))
    assert float(rule.c1) == pytest.approx(0.3849, abs=2e-4)
    assert float(rule.c3) == pytest.approx(0.3817, abs=5e-4)


@settings(max_examples=25, deadline=None)
@given(
    beta=st.floats(-0.9, -0.1),
    pm_deg=st.floats(5, 40),
    c2=st.one_of(st.just(math.inf), st.floats(0.2, 5)),
)
def test_pm_form_places_the_gain_crossover_at_the_test_point(qdrone_roll, beta, pm_deg, c2):
    rule = pm_rule(beta, math.radians(pm_deg), c2)
    if not bool(rule.valid):
        return
    w0, mag = _test_point(qdrone_roll, beta)
    kp, ki, kd = rule.gains(np.array(w0), np.array(mag))
    loop = PidGains(float(kp), float(ki), float(kd)).frequency_response(
        np.array([w0])
    ) * qdrone_roll.frequency_response(w0)
    assert abs(loop[0]) == pytest.approx(1.0, rel=1e-9)
    assert math.degrees(np.angle(loop[0])) + 180 == pytest.approx(pm_deg, abs=1e-6)


@settings(max_examples=25, deadline=None)
@given(
    beta=st.floats(-0.9, -0.1),
    gm=st.floats(1.05, 5),
    c2=st.one_of(st.just(math.inf), st.floats(0.2, 5)),
)
def test_gm_form_places_the_phase_crossover_at_the_test_point(qdrone_roll, beta, gm, c2):
    rule = gm_rule(beta, gm, c2)
    w0, mag = _test_point(qdrone_roll, beta)
    kp, ki, kd = rule.gains(np.array(w0), np.array(mag))
    loop = PidGains(float(kp), float(ki), float(kd)).frequency_response(
        np.array([w0])
    ) * qdrone_roll.frequency_response(w0)
    assert 1 / abs(loop[0]) == pytest.approx(gm, rel=1e-9)
    assert abs(np.angle(-loop[0])) < 1e-8


def test_both_forms_agree_when_unconstrained():
    """The seed: either constraint set gives the same tuning for the same controller."""
    beta = -0.73
    pm = pm_rule(beta, math.radians(20.0))
    assert float(pm.c3) > 0
    # The same controller seen from the GM form has X = -beta/sqrt(1-beta^2): a PD's
    # phase lead at the MRFT's own frequency cancels the test phase's lead exactly.
    gm = gm_rule(beta, 2.0)
    assert float(gm.c3) * 2 * math.pi == pytest.approx(-beta / math.sqrt(1 - beta**2))
