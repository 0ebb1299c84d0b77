"""The refinement: a cycle of a known model is fitted back, and its gain recovered."""

import numpy as np
import pytest

from dnnmrft_cli.identification.class_costs import unit_gain
from dnnmrft_cli.identification.domains import INNER_BOX, LATERAL_BOX
from dnnmrft_cli.identification.features import cycle_features
from dnnmrft_cli.identification.identify import _model_inner, _model_lateral, _pair_beta
from dnnmrft_cli.identification.refinement import (
    MeasuredCycle,
    _measures,
    fit_cycle,
    periodic_cycle,
    recover_gain,
)
from dnnmrft_cli.plant.controller import PidGains
from dnnmrft_cli.plant.models import InnerProcess
from dnnmrft_cli.training.flights import Conditions, as_flown, fly

BOX = (np.asarray(INNER_BOX.lows), np.asarray(INNER_BOX.highs))


def _measured(process, conditions, h=1.0):
    segment = fly(process, conditions, seed=3, h=h)[0]
    assert segment is not None
    features = cycle_features(segment.last_cycle, segment.beta)
    return segment, MeasuredCycle.from_features(features, beta=_pair_beta(segment))


@pytest.mark.slow
def test_fit_reproduces_the_cycle_of_a_domain_process_from_poor_starts():
    true = np.array([0.05, 0.6, 0.008])
    process = InnerProcess(K=3.0, T_prop=true[0], T1=true[1], tau=true[2])
    _, cycle = _measured(process, Conditions(-0.73, 1, 1000.0, 1000.0, hold_time_s=0.0))
    starts = [true * np.array([2.0, 0.5, 2.5]), true * np.array([0.5, 2.0, 0.4])]
    fit = fit_cycle(_model_inner, cycle, starts, BOX, grid=4)
    assert fit.refined
    assert fit.error < 0.2 * fit.start_error
    assert fit.error < 0.02
    # The fitted model's periodic answer to the measured relay wave switches at the
    # measured beta: it is an MRFT limit cycle of that period.
    _, beta, _ = _measures(periodic_cycle(_model_inner, fit.parameters[None], cycle.period_s,
                                          cycle.duty), cycle.duty)  # fmt: skip
    assert beta[0] == pytest.approx(cycle.beta, abs=0.01)


def test_a_start_on_the_truth_is_kept_or_improved():
    true = np.array([0.064, 0.2494, 0.0009])
    process = InnerProcess(K=68.0, T_prop=true[0], T1=true[1], tau=true[2])
    _, cycle = _measured(process, Conditions(-0.73, 1, 4000.0, 1000.0, hold_time_s=0.0))
    fit = fit_cycle(_model_inner, cycle, [true], BOX, iterations=3)
    assert fit.error <= fit.start_error
    assert fit.start_error < 0.05


def test_gain_recovered_from_the_amplitude_is_exact_for_the_true_model():
    """Flown at h = 0.06 with |G(jW0)| = 1 (at the model's own step), the true gain returns."""
    true = np.array([0.064, 0.2494, 0.0009])
    process = InnerProcess(K=68.0, T_prop=true[0], T1=true[1], tau=true[2])
    flown = Conditions(-0.73, 1, 4000.0, 1000.0, hold_time_s=0.0)
    segment, cycle = _measured(process, flown, h=0.06)
    gain = recover_gain(_model_inner, true, cycle, segment.amplitude, segment.h)
    expected = float(unit_gain(process, cycle.beta).K)
    assert gain == pytest.approx(expected, rel=0.01)


@pytest.mark.slow
def test_lateral_fit_through_a_known_inner_loop():
    inner = InnerProcess(K=68.0, T_prop=0.064, T1=0.2494, tau=0.0009)
    gains = PidGains(1.44, 0.0, 0.164)
    model = _model_lateral(inner, gains)
    true = np.array([1.16, 0.02])
    cascade = model(true[None])
    _, cycle = _measured(cascade, Conditions(-0.73, 1, 1000.0, 1000.0, hold_time_s=0.0))
    box = (np.asarray(LATERAL_BOX.lows), np.asarray(LATERAL_BOX.highs))
    fit = fit_cycle(model, cycle, [np.array([0.3, 0.1])], box, grid=8)
    assert fit.error < 0.02
    assert np.all(np.isfinite(fit.parameters))


def test_periodic_cycle_of_an_integrator_is_the_exact_triangle():
    """``K/s`` under a symmetric unit relay of period T: a triangle of half range K T / 4."""

    class Integrator:
        integrators = 1

        def frequency_response(self, omega):
            return np.asarray(1.0 / (1j * omega))[None, :]

    cycle = periodic_cycle(lambda rows: Integrator(), np.ones((1, 1)), 2.0, 0.5)[0]
    y = cycle[:-1]
    # A pure integrator is the slowest decay (1/k^2): 64 harmonics round the corners by
    # about 0.6 %; the domain's lags make the series converge faster.
    assert 0.5 * (y.max() - y.min()) == pytest.approx(2.0 / 4, rel=1e-2)
    t = np.arange(y.size) / y.size * 2.0
    # Rising at slope 1 over the +h half (away from the rounded corners).
    n = y.size
    middle = slice(n // 10, n // 2 - n // 10)
    np.testing.assert_allclose(np.diff(y[middle]) / np.diff(t[middle]), 1.0, atol=0.05)
    assert np.argmin(y) in (0, n - 1, 1, n - 2)


def _phase_deg(process, omega):
    return float(np.degrees(np.angle(np.asarray(process.frequency_response(np.array([omega])))))
                 .reshape(-1)[0])  # fmt: skip


@pytest.mark.parametrize(
    ("controller_hz", "log_hz", "noise"), [(1000.0, 125.0, 0.0), (250.0, 250.0, 0.05)]
)
def test_the_folded_cycles_give_the_loop_as_flown(controller_hz, log_hz, noise):
    """The folded samples of a slow log fit the process with the controller's hold (half a
    period more delay), and a fit from poor starts finds its phase at the test frequency."""
    true = InnerProcess(K=3.0, T_prop=0.05, T1=0.45, tau=0.004)
    flown = as_flown(true, controller_hz)
    conditions = Conditions(-0.73, 1, controller_hz, log_hz, hold_time_s=0.0, log_noise=noise)
    segment, last = _measured(true, conditions)
    assert segment.cycles.folded is not None
    folded = last.with_folded(segment.cycles.folded)
    point = np.array([flown.T_prop, flown.T1, flown.tau])
    at_truth = fit_cycle(_model_inner, folded, [point], BOX, iterations=0, modes=(0, 1))
    assert at_truth.error < 0.015 + noise
    fit = fit_cycle(
        _model_inner, folded, [point * np.array([2.0, 0.5, 2.5])], BOX, grid=6, modes=(0, 1)
    )
    omega = 2 * np.pi / folded.period_s
    model = _model_inner(fit.parameters[None])
    assert _phase_deg(model, omega) == pytest.approx(_phase_deg(flown, omega), abs=1.0)
