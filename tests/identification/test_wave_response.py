"""The model's response to the logged relay wave, and the switches placed in their intervals.

Oracles: the exact periodic response (Fourier series of the mean wave) for a periodic
switch train, and the MRFT simulator's own command at the controller's rate (the true
switching instants) for real tests.
"""

import numpy as np
import pytest

from dnnmrft_cli.identification.class_costs import unit_gain
from dnnmrft_cli.identification.features import cycle_features
from dnnmrft_cli.identification.identify import (
    IdentificationModels,
    _model_inner,
    _pair_beta,
    identify_segment,
)
from dnnmrft_cli.identification.refinement import (
    HARMONICS,
    MeasuredCycle,
    _harmonics,
    fit_error,
    with_placed_switches,
)
from dnnmrft_cli.identification.wave_response import RelayWave, wave_response
from dnnmrft_cli.mrft.simulator import simulate_mrft
from dnnmrft_cli.plant.models import InnerProcess
from dnnmrft_cli.training.flights import Conditions, as_flown, fly
from dnnmrft_cli.tuning.loop import GriddedLoop
from dnnmrft_cli.tuning.margins import stability_margins

TRUE = InnerProcess(K=3.0, T_prop=0.05, T1=0.45, tau=0.004)


def _lstsq_residual(columns, y):
    design = np.column_stack(columns)
    coef, *_ = np.linalg.lstsq(design, y, rcond=None)
    return np.sqrt(np.mean((y - design @ coef) ** 2)) / np.std(y)


def test_a_periodic_switch_train_gives_the_periodic_response():
    """Switches every half period: the periodic response plus offset, drift, lag modes."""
    period, duty = 0.24, 0.4
    rises = np.arange(-3, 12) * period
    switches = np.sort(np.concatenate([rises, rises + duty * period]))
    rising = np.isin(switches, rises)
    t = np.arange(0.0, 10 * period, 1 / 120)
    wave = RelayWave.around(switches, rising, t, period)
    assert wave is not None
    row = np.array([[0.036, 0.237, 0.0069]])
    v = wave_response(_model_inner(row), wave)[0]
    k = np.arange(1, HARMONICS + 1)
    phase = (t % period) / period
    periodic = 2 * np.real(_harmonics(_model_inner, row, period, duty) @ np.exp(
        2j * np.pi * np.outer(k, phase)))[0]  # fmt: skip
    modes = [np.exp(-t / 0.036), np.exp(-t / 0.237)]
    residual = _lstsq_residual([periodic, np.ones_like(t), t, *modes], v)
    assert residual < 1e-3


def _controller_switches(process, conditions, h=1.0, seed=3):
    """The simulator's own switching instants (controller rate) for the test ``fly`` flies."""
    from dnnmrft_cli.identification.class_costs import predicted_period
    from dnnmrft_cli.training.flights import CYCLES_FLOWN, TRANSIENT_CYCLES

    unit = unit_gain(process, conditions.beta)
    period = float(np.nanmax(predicted_period(unit, conditions.beta)))
    response = simulate_mrft(
        unit, conditions.law(h), dt=1 / conditions.controller_hz,
        duration=(TRANSIENT_CYCLES + CYCLES_FLOWN) * period + 0.2, noise_std=0.0, seed=seed,
    )  # fmt: skip
    u = np.atleast_2d(response.u)[0]
    index = np.flatnonzero(np.diff(u) != 0) + 1
    return response.t[index], u[index] > u[index - 1]


def _cycle(segment):
    features = cycle_features(segment.last_cycle, segment.beta)
    return MeasuredCycle.from_features(features, beta=_pair_beta(segment))


@pytest.mark.parametrize("rate", [250.0, 1000.0])
def test_a_log_at_the_controller_rate_is_the_logged_waves_answer(rate):
    """Noise-free, log at the controller's rate: the true loop as flown answers the
    logged wave to 0.3 % of the amplitude; the periodic mean wave misses by more."""
    conditions = Conditions(-0.73, 10, rate, rate, bias=0.3)
    segment = fly(TRUE, conditions, seed=3)[0]
    assert segment is not None
    assert segment.cycles.folded is not None
    flown = as_flown(TRUE, rate)
    point = np.array([flown.T_prop, flown.T1, flown.tau])
    periodic = _cycle(segment).with_folded(segment.cycles.folded)
    logged = _cycle(segment).with_logged_wave(segment.cycles.folded)
    assert logged is not None
    on_wave = fit_error(_model_inner, logged, point, (0, 1))
    assert on_wave < 0.003
    assert fit_error(_model_inner, periodic, point, (0, 1)) > 3 * on_wave


def test_switches_are_placed_where_the_controller_switched():
    """A 120 Hz log of a 240 Hz controller brackets each switch within 8.3 ms; placed for
    the true loop, the switches land on the controller's (less the hold's half period)."""
    conditions = Conditions(-0.73, 5, 240.0, 120.0, bias=-0.1)
    segment = fly(TRUE, conditions, seed=3)[0]
    assert segment is not None
    assert segment.cycles.folded is not None
    folded = segment.cycles.folded
    logged = _cycle(segment).with_logged_wave(folded)
    assert logged is not None
    assert logged.wave is not None
    flown = as_flown(TRUE, 240.0)
    point = np.array([flown.T_prop, flown.T1, flown.tau])
    placed = with_placed_switches(_model_inner, logged, point, (0, 1))
    assert placed.wave is not None
    truth_t, _ = _controller_switches(TRUE, conditions)
    t0 = float(folded.t[0])
    # The switches that act on the samples (after the first sample).
    late = logged.wave.times > 0.0
    expected = np.array([truth_t[np.argmin(np.abs(truth_t - (t0 + s)))] for s in
                         logged.wave.times[late]]) - t0 - 0.5 / 240.0  # fmt: skip
    logged_error = np.abs(logged.wave.times[late] - expected)
    placed_error = np.abs(placed.wave.times[late] - expected)
    assert logged_error.max() > 1.5e-3  # the log alone is off by a controller tick
    assert np.median(placed_error) < 0.5e-3
    assert fit_error(_model_inner, placed, point, (0, 1)) < 0.2 * fit_error(
        _model_inner, logged, point, (0, 1)
    )


@pytest.mark.slow
def test_noise_free_log_at_the_controller_rate_predicts_the_phase_margin():
    """Identified from a noise-free 500 Hz test, the tuned gains' predicted phase margin
    is that of the true loop as flown to 0.3 deg."""
    conditions = Conditions(-0.73, 5, 500.0, 500.0, bias=0.2)
    segment = fly(TRUE, conditions, seed=5)[0]
    assert segment is not None
    found = identify_segment(segment, IdentificationModels.load(), loop="roll",
                             log_rate_hz=500.0)  # fmt: skip
    flown = as_flown(unit_gain(TRUE, -0.73), 500.0)  # the gain ``fly`` flies
    actual = stability_margins(GriddedLoop(flown), found.tuning.gains)
    assert found.tuning.margins.phase_margin_deg == pytest.approx(
        actual.phase_margin_deg, abs=0.3
    )
