"""Cycle statistics on relay cycles of known period, amplitude and beta; the windowed
helpers against the whole-array masks they replace; the numpy spline against scipy's."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.interpolate import CubicSpline

from dnnmrft_cli.mrft.cycle_output import cycle_means, largest_gaps
from dnnmrft_cli.mrft.last_cycle import spline
from dnnmrft_cli.mrft.local_fits import range_max
from dnnmrft_cli.mrft.segments import find_segments


def sine_relay(
    period: float, amplitude: float, lag: float, offset: float, rate: float, cycles: int, t0: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``u = +-h`` switching every half period from ``t0``; ``y = c - A sin(W (t - t0) - lag)``.

    The relay leaves ``+h`` at ``y = c - A sin(lag)`` and ``-h`` at ``c + A sin(lag)``:
    an implied beta of ``-sin(lag)``. Logged at ``rate`` from a random phase.
    """
    t = np.arange(0.0, t0 + (cycles + 0.25) * period, 1 / rate) + 0.37 / rate
    phase = (t - t0) / period
    u = np.where(phase < 0, 0.0, np.where(np.mod(phase, 1.0) < 0.5, 0.05, -0.05))
    u[phase < 0] = -0.05  # the relay's -h before its first rising edge
    y = offset - amplitude * np.sin(2 * np.pi * phase - lag)
    return t, u, y


@settings(max_examples=int(__import__("os").environ.get("DNNMRFT_EXAMPLES", "40")), deadline=None)
@given(
    period=st.floats(0.1, 2.0),
    amplitude=st.floats(1e-3, 10.0),
    # beta down to -0.84: nearer -1 a coarse log can switch on the far side of the
    # peak, and such cycles carry no beta (docs/mrft.md).
    lag=st.floats(0.1, 1.0),
    offset=st.floats(-100.0, 100.0),
    # From 22 samples per cycle: at 21 a symmetric relay's states take 11 and 10 samples,
    # the asymmetry tolerance's 1.1 exactly.
    samples_per_cycle=st.floats(22.0, 400.0),
    cycles=st.integers(5, 60),
)
def test_known_relay_cycle_gives_its_period_amplitude_and_beta(
    period: float,
    amplitude: float,
    lag: float,
    offset: float,
    samples_per_cycle: float,
    cycles: int,
) -> None:
    rate = samples_per_cycle / period
    t, u, y = sine_relay(period, amplitude, lag, offset, rate, cycles, 3.3 * period)
    (segment,) = find_segments(t, u, y)
    # Every full cycle is steady: there is no transient.
    assert segment.n_cycles == segment.cycles.n_cycles >= cycles - 1
    # Edges are known to a sample interval; the line fit over N cycles divides that.
    assert segment.period_s == pytest.approx(period, rel=1 / samples_per_cycle / cycles + 1e-9)
    # A sinusoid is fitted exactly (the fit's frequency is the measured one).
    assert segment.amplitude == pytest.approx(amplitude, rel=2e-3)
    assert segment.beta == pytest.approx(-np.sin(lag), abs=0.02 + 4 / samples_per_cycle)
    # The setpoint comes from y at the logged switching samples: within one sample's
    # change of the sinusoid (A 2 pi / samples per cycle).
    slack = amplitude * (0.02 + 2 * np.pi / samples_per_cycle) + 1e-9 * abs(offset)
    assert segment.setpoint == pytest.approx(offset, abs=slack)
    assert not segment.quality.saturation
    assert not segment.quality.drift
    assert not segment.quality.asymmetry


finite = st.floats(-1e3, 1e3, allow_nan=False)


@given(
    values=st.lists(finite, min_size=1, max_size=60),
    bounds=st.lists(st.tuples(st.integers(0, 62), st.integers(0, 62)), min_size=1, max_size=20),
)
def test_range_max_is_the_max_of_each_slice(values: list[float], bounds: list) -> None:
    a = np.asarray(values)
    start = np.array([lo for lo, _ in bounds], dtype=np.intp)
    stop = np.array([hi for _, hi in bounds], dtype=np.intp)
    start, stop = np.minimum(start, a.size), np.minimum(stop, a.size)
    expected = [a[lo:hi].max() if hi > lo else -np.inf for lo, hi in zip(start, stop, strict=True)]
    np.testing.assert_array_equal(range_max(a, start, stop), expected)


@given(
    steps=st.lists(st.floats(1e-3, 1.0), min_size=2, max_size=80),
    windows=st.lists(st.tuples(st.floats(-1.0, 50.0), st.floats(0.0, 20.0)), min_size=1),
    seed=st.integers(0, 2**31),
)
def test_gaps_and_means_by_index_match_the_masks(
    steps: list[float], windows: list, seed: int
) -> None:
    t = np.cumsum(steps)
    y = np.random.default_rng(seed).standard_normal(t.size)
    lo = np.array([a for a, _ in windows])
    hi = lo + np.array([w for _, w in windows])
    gaps, means = largest_gaps(t, lo, hi), cycle_means(t, y, lo, hi)
    for k in range(lo.size):
        inside = t[(t > lo[k]) & (t < hi[k])]
        gap = np.max(np.diff(np.concatenate([[lo[k]], inside, [hi[k]]])))
        assert gaps[k] == gap  # the same subtraction of the same two times: exact
        keep = (t >= lo[k]) & (t <= hi[k])
        if keep.sum() < 2:
            assert np.isnan(means[k])
        else:
            tt, yy = t[keep], y[keep]
            mean = np.sum(0.5 * (yy[1:] + yy[:-1]) * np.diff(tt)) / (tt[-1] - tt[0])
            assert means[k] == pytest.approx(mean, rel=1e-9, abs=1e-9)


@given(
    steps=st.lists(st.floats(1e-3, 1.0), min_size=3, max_size=60),
    seed=st.integers(0, 2**31),
)
def test_spline_is_scipys_not_a_knot_spline(steps: list[float], seed: int) -> None:
    x = np.concatenate([[0.0], np.cumsum(steps)])
    y = np.random.default_rng(seed).standard_normal(x.size)
    grid = np.linspace(x[0], x[-1], 97)
    np.testing.assert_allclose(spline(x, y, grid), CubicSpline(x, y)(grid), atol=1e-8)
