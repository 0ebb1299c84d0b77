"""Folding the steady cycles onto one period: each sample keeps its value at its phase."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from dnnmrft_cli.mrft.folded_cycle import MAX_CYCLES, MAX_SAMPLES, fold_cycles
from dnnmrft_cli.mrft.law import MrftParameters
from dnnmrft_cli.mrft.segments import find_segments
from dnnmrft_cli.mrft.simulator import simulate_mrft
from dnnmrft_cli.plant.models import InnerProcess


def _wave(phase):
    return np.sin(2 * np.pi * phase) + 0.2 * np.cos(6 * np.pi * phase)


@given(
    period=st.floats(0.05, 2.0),
    rate=st.floats(100.0, 2000.0),
    cycles=st.integers(1, 30),
    offset=st.floats(0.0, 1.0),
    duty=st.floats(0.2, 0.8),
)
def test_every_folded_sample_is_the_signal_at_its_phase(period, rate, cycles, offset, duty):
    t = np.arange(0.0, (cycles + 1) * period, 1.0 / rate)
    start = offset * period * 0.5
    starts = start + period * np.arange(cycles)
    y = _wave((t - start) / period)
    folded = fold_cycles(t, y, starts, starts + duty * period, starts + period)
    if folded is None:
        assert period * rate * cycles < 8 + 2 * cycles
        return
    assert folded.cycles <= min(cycles, MAX_CYCLES)
    assert folded.t.size <= MAX_SAMPLES
    assert np.all((folded.phase >= 0) & (folded.phase < 1))
    np.testing.assert_allclose(folded.y, _wave(folded.phase), atol=1e-9)
    assert folded.period_s == pytest.approx(period, rel=1e-9)
    assert folded.duty == pytest.approx(duty, rel=1e-9)
    # The most recent cycles are the ones kept.
    assert folded.t[-1] >= starts[-1]


def test_a_segment_folds_its_last_steady_cycles():
    process = InnerProcess(K=68.0, T_prop=0.064, T1=0.2494, tau=0.0009)
    law = MrftParameters(beta=-0.73, h=0.05, confirm_samples=1, hold_time_s=0.0)
    run = simulate_mrft(process, law, dt=1.0 / 240, duration=8.0)
    t, u, y = run.t[::2], run.u[::2], -run.e[::2]  # a 120 Hz log of a 240 Hz loop
    segment = find_segments(t, u, y, reference=np.zeros_like(t))[-1]
    folded = segment.cycles.folded
    assert folded is not None
    assert folded.cycles == min(segment.n_cycles, MAX_CYCLES)
    assert folded.period_s == pytest.approx(segment.period_s, rel=5e-3)
    # Within half a log interval of the law's half-and-half duty (no bias).
    assert folded.duty == pytest.approx(0.5, abs=0.5 / (120 * folded.period_s))
    # Samples at nearly the same phase in different cycles agree (the cycle is periodic).
    order = np.argsort(folded.phase)
    close = np.diff(folded.phase[order]) < 0.005
    gaps = np.abs(np.diff(folded.y[order]))[close]
    assert gaps.size > 10
    assert np.max(gaps) < 0.05 * segment.amplitude
