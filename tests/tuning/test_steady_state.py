"""Seed Table ess, checked by simulating the sampled cascade."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dnnmrft_cli.plant.controller import PidGains
from dnnmrft_cli.plant.sampled_loop import sampled_loop
from dnnmrft_cli.tuning.steady_state import seed_table_error, steady_state_error

INNER_PD = PidGains(1.5102, 0.0, 0.17045)
OUTER = {"pd-pd": PidGains(62.18, 0.0, 15.40), "pd-pid": PidGains(63.0, 240.0, 13.2)}
CASES = ["step_reference", "ramp_reference", "step_disturbance", "ramp_disturbance"]
DT, HORIZON = 1e-3, 40.0


def _final_error(case, gains, qdrone_roll, qdrone_y):
    loop = sampled_loop(qdrone_y, gains, DT, qdrone_roll, INNER_PD)
    t = np.arange(int(HORIZON / DT)) * DT
    signal = np.ones_like(t) if case.startswith("step") else t
    zero = np.zeros_like(t)
    if case.endswith("reference"):
        _, y = loop.simulate(signal, zero)
        e = signal - y
    else:
        _, y = loop.simulate(zero, signal)
        e = -y
    return e


@pytest.mark.parametrize("structure", ["pd-pd", "pd-pid"])
@pytest.mark.parametrize("case", CASES)
def test_simulated_steady_state_errors(case, structure, qdrone_roll, qdrone_y):
    gains = OUTER[structure]
    expected = steady_state_error(case, qdrone_y, gains)
    e = _final_error(case, gains, qdrone_roll, qdrone_y)
    if math.isinf(expected):
        # The error keeps growing (linearly) without bound.
        half = e[e.size // 2]
        assert e[-1] < 1.8 * half < 0
    else:
        assert e[-1] == pytest.approx(expected, abs=2e-4 + 1e-3 * abs(expected))
        assert np.ptp(e[-2000:]) < 1e-3 + 1e-3 * abs(expected)  # settled


@pytest.mark.parametrize("structure", ["pd-pd", "pd-pid"])
@pytest.mark.parametrize("case", CASES)
def test_where_the_seed_table_agrees(case, structure, qdrone_y):
    """Identical except the two type-0 forms of the PD row (docs/paper-comparison.md)."""
    gains = OUTER[structure]
    ours = steady_state_error(case, qdrone_y, gains)
    seed = seed_table_error(case, qdrone_y, gains)
    if structure == "pd-pd" and case in ("ramp_reference", "step_disturbance"):
        assert ours != pytest.approx(seed, rel=1e-3)
        kk = gains.kp * qdrone_y.K
        if case == "step_disturbance":
            assert seed / ours == pytest.approx(kk / (1 + kk))
        else:
            assert seed / ours == pytest.approx(kk / ((1 + kk) * (1 + gains.kd * qdrone_y.K)))
    else:
        assert ours == seed
