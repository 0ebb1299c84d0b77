"""Linearising the simulator around hover reproduces the plant models (issue: 2 %, 2 deg)."""

from __future__ import annotations

import numpy as np
import pytest

from dnnmrft_cli.sim.gains import flight_gains
from dnnmrft_cli.sim.linearisation import check_linearisation, sampled_model_response
from dnnmrft_cli.sim.vehicle import PRESETS


def test_aliasing_sum_of_an_integrator_is_the_exact_zoh_result():
    """``K/s`` behind a hold of period T, sampled every T: ``K T / (z - 1)`` exactly."""
    k, period = 3.0, 0.004
    omega = np.array([1.0, 10.0, 100.0, 500.0])
    z = np.exp(1j * omega * period)
    got = sampled_model_response(lambda w: k / (1j * w), omega, period, terms=20000)
    np.testing.assert_allclose(got, k * period / (z - 1.0), rtol=2e-4)


@pytest.mark.parametrize("vehicle", ["qdrone", "qdrone-payload"])
@pytest.mark.parametrize("loop", ["roll", "pitch", "yaw", "altitude", "x", "y"])
def test_small_signal_response_matches_the_model(vehicle, loop):
    v = PRESETS[vehicle]
    gains = flight_gains(v)[0]
    check = check_linearisation(v, gains, loop, points=7, band=(0.2, 2.0))
    assert np.max(np.abs(check.magnitude_error)) < 0.02
    assert np.max(np.abs(check.phase_error_deg)) < 2.0
