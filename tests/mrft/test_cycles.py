"""Steady MRFT cycles measured from logs: accuracy against the clean simulation, beta, flags.

The logs are simulated: the MRFT loop runs at 1 kHz without measurement noise (noise in
the loop changes the cycle itself), and is then sampled as a flight log would be:
at 120 Hz to 1 kHz, with timing jitter, dropped samples and short gaps, and output noise
added after the fact. The truth is ``MrftResponse.limit_cycle`` of the clean 1 kHz
simulation over the same (steady) cycles.
"""

from __future__ import annotations

import functools
import json

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from dnnmrft_cli.mrft.cycles import Switches, analyse_cycles
from dnnmrft_cli.mrft.law import MrftParameters
from dnnmrft_cli.mrft.segments import MrftSegment, find_segments
from dnnmrft_cli.mrft.simulator import MrftResponse, simulate_mrft
from dnnmrft_cli.plant.models import InnerProcess

DT = 1e-3
H = 0.06
EPS = float(np.finfo(float).eps)
# SOIPTD processes across D_att (K, T_prop, T1, tau): cycles of 0.096 to 1.78 s.
PROCESSES = [
    (68.0, 0.064, 0.2494, 0.0009),  # QDrone roll, 0.29 s
    (5.0, 0.1, 1.0, 0.01),  # 0.64 s
    (10.0, 0.015, 0.2, 0.0005),  # fastest corner, 0.096 s
    (10.0, 0.03, 0.3, 0.002),  # 0.18 s
    (10.0, 0.015, 2.0, 0.03),  # 0.36 s
    (10.0, 0.3, 2.0, 0.03),  # slowest corner, 1.78 s
]
BIASES = (-0.5, -0.25, 0.0, 0.25, 0.5)  # in units of h
DURATION = 20.0


def batch(rows: list[tuple[float, float, float, float]]) -> InnerProcess:
    k, t_prop, t1, tau = (np.array(col) for col in zip(*rows, strict=True))
    return InnerProcess(K=k, T_prop=t_prop, T1=t1, tau=tau)


@functools.cache
def simulations(beta: float = -0.73) -> dict[float, MrftResponse]:
    """Clean 1 kHz MRFT runs of every process, one batch per relay bias."""
    processes = batch(PROCESSES)
    return {
        b: simulate_mrft(processes, MrftParameters(beta=beta, h=H, bias=b * H), DT, DURATION)
        for b in BIASES
    }


def as_logged(
    t: np.ndarray,
    y: np.ndarray,
    u: np.ndarray,
    rate: float,
    rng: np.random.Generator,
    jitter: float = 0.0,
    drop: float = 0.0,
    gap: int = 1,
    noise: float = 0.0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Sample a 1 kHz response like a flight log.

    Sample times ``k / rate`` moved by up to ``jitter`` sample intervals; ``drop`` of the
    samples lost in runs of ``gap``; the command held (zero-order hold, as logged from
    the controller), the output interpolated, plus white noise of ``noise`` times the
    steady amplitude.
    """
    n = int((t[-1] - t[0]) * rate)
    times = t[0] + (np.arange(n) + rng.uniform(-jitter, jitter, n)) / rate
    times = times[(times >= t[0]) & (times <= t[-1])]
    keep = np.ones(times.size, dtype=bool)
    for start in rng.integers(0, times.size, int(drop * times.size / gap)):
        keep[start : start + gap] = False
    times = np.sort(times[keep])
    held = u[np.clip(np.floor((times - t[0]) / DT + 1e-9).astype(int), 0, t.size - 1)]
    amplitude = np.ptp(y[t > t[-1] / 2]) / 2
    measured = np.interp(times, t, y) + noise * amplitude * rng.standard_normal(times.size)
    return times, held, measured


def steady_truth(response: MrftResponse, segment: MrftSegment, index: int) -> tuple[float, float]:
    """Period and amplitude of the clean run over the cycles the segment measured.

    The period is ``limit_cycle`` from the segment's first steady rising edge on (the
    true edge lies after the last sample before it); the amplitude is
    ``limit_cycle``'s (the mean half peak-to-peak between rising edges of ``u``) over
    exactly the cycles the segment measured: a cycle with a hole in the log is not
    measured, and on loops whose cycle wanders (some biased ones do, by up to 15 %)
    leaving it out of one side only would compare different things.
    """
    switches, cycles = segment.switches, segment.cycles
    rising = np.flatnonzero(switches.rising)
    settle = float(switches.t_before[rising[cycles.steady_from]])
    period = float(np.asarray(response.limit_cycle(settle_s=settle).period_s)[index])
    u, y = response.u[index], response.y[index]
    edges = np.flatnonzero(u[1:] > u[:-1]) + 1
    used = np.flatnonzero(cycles.valid & (np.arange(cycles.n_cycles) >= cycles.steady_from))
    first = np.searchsorted(response.t[edges], switches.t_before[rising[used]], "right")
    halves = [np.ptp(y[edges[k] : edges[k + 1]]) / 2 for k in first]
    return period, float(np.mean(halves))


@pytest.mark.slow
@settings(
    max_examples=40,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
)
@given(
    process=st.integers(0, len(PROCESSES) - 1),
    bias=st.sampled_from(BIASES),
    rate=st.floats(120.0, 1000.0),
    jitter=st.floats(0.0, 0.2),
    drop=st.floats(0.0, 0.05),
    gap=st.integers(1, 4),
    noise=st.floats(0.0, 0.05),
    seed=st.integers(0, 2**32 - 1),
)
def test_period_and_amplitude_within_one_percent_of_the_simulation(
    process: int,
    bias: float,
    rate: float,
    jitter: float,
    drop: float,
    gap: int,
    noise: float,
    seed: int,
) -> None:
    # Measured over 1500 random cases (these and two more processes, nine biases) and
    # 2000 examples of this test: worst 0.47 % (period), 0.62 % (amplitude). With output
    # noise up to 10 % of the amplitude: 0.60 % and 2.3 % (outside this domain).
    response = simulations()[bias]
    rng = np.random.default_rng(seed)
    t, u, y = as_logged(
        response.t, response.y[process], response.u[process], rate, rng, jitter, drop, gap, noise
    )
    segments = find_segments(t, u, y)
    assert len(segments) == 1
    segment = segments[0]
    assert segment.n_cycles >= 6  # 8 to 150 seen: 20 s of MRFT, cycles of 0.1 to 1.8 s
    assert segment.h == pytest.approx(H, rel=1e-9)
    # The mean of the relay levels bias +- h: their rounding.
    assert segment.bias == pytest.approx(bias * H, abs=4 * EPS * (1 + abs(bias)) * H)
    period, amplitude = steady_truth(response, segment, process)
    assert segment.period_s == pytest.approx(period, rel=0.01)
    assert segment.amplitude == pytest.approx(amplitude, rel=0.01)


@pytest.mark.slow
def test_clean_one_kilohertz_log_reproduces_limit_cycle_exactly() -> None:
    response = simulations()[0.0]
    for i in range(len(PROCESSES)):
        segment = find_segments(response.t, response.u[i], response.y[i])[0]
        period, amplitude = steady_truth(response, segment, i)
        # Every steady cycle was measured: the truth is limit_cycle's, plainly.
        rising = np.flatnonzero(segment.switches.rising)
        settle = float(segment.switches.t_before[rising[segment.cycles.steady_from]])
        assert amplitude == np.asarray(response.limit_cycle(settle_s=settle).amplitude)[i]
        assert segment.period_s == pytest.approx(period, rel=1e-3)
        assert segment.amplitude == pytest.approx(amplitude, rel=2e-3)
        assert not segment.quality.too_few_cycles
        assert not segment.quality.saturation
        assert not segment.quality.drift
        assert not segment.quality.asymmetry
        assert segment.quality.asymmetry_ratio == pytest.approx(1.0, abs=0.02)


@pytest.mark.parametrize("beta", [-0.9, -0.73, -0.5, 0.0, 0.3, 0.6])
def test_beta_recovered_from_the_switching_points(beta: float) -> None:
    # The law's beta is recovered within 0.015 on these processes, at 1 kHz and at
    # 250 Hz, with or without the reference, and the setpoint the switches imply is
    # the one the law used.
    rows = [PROCESSES[0], PROCESSES[1], PROCESSES[3]]
    response = simulate_mrft(batch(rows), MrftParameters(beta=beta, h=H), DT, 12.0, setpoint=0.1)
    rng = np.random.default_rng(7)
    for i in range(len(rows)):
        for rate in (1000.0, 250.0):
            t, u, y = as_logged(response.t, response.y[i], response.u[i], rate, rng)
            (plain,) = find_segments(t, u, y)
            (with_ref,) = find_segments(t, u, y, reference=np.full(t.size, 0.1))
            assert plain.beta == pytest.approx(beta, abs=0.03)
            assert with_ref.beta == pytest.approx(beta, abs=0.03)
            # r = (y(d) + beta y_lo) / (1 + beta) magnifies errors as beta nears -1.
            assert plain.setpoint == pytest.approx(0.1, abs=0.02 * plain.amplitude / (1 + beta))
            assert with_ref.setpoint == pytest.approx(0.1)


@pytest.mark.slow  # about 5 s on 2 cores
def test_beta_of_a_biased_relay_needs_the_reference() -> None:
    # With bias 0.5 h on the QDrone roll the cycle sits wholly on one side of the
    # setpoint: the +h state is left on confirming its extreme (e_max < 0), so only the
    # -h switches carry beta, and telling which needs the setpoint.
    response = simulations()[0.5]
    t, u, y = response.t, response.u[0], response.y[0]
    (plain,) = find_segments(t, u, y)
    (with_ref,) = find_segments(t, u, y, reference=np.zeros(t.size))
    assert np.isnan(plain.beta)
    assert with_ref.beta == pytest.approx(-0.73, abs=0.03)
    # A smaller bias keeps both states informative.
    small = simulate_mrft(
        batch([PROCESSES[0]]), MrftParameters(beta=-0.73, h=H, bias=0.25 * H), DT, 15.0
    )
    (segment,) = find_segments(small.t, small.u[0], small.y[0])
    assert segment.beta == pytest.approx(-0.73, abs=0.03)


@pytest.mark.parametrize(
    "rate", [pytest.param(1000.0, marks=pytest.mark.slow), 333.0, 120.0]  # 1 kHz: 4.5 s
)
def test_last_cycle_is_the_network_input(rate: float) -> None:
    response = simulations()[0.25]
    rng = np.random.default_rng(3)
    t, u, y = as_logged(response.t, response.y[0], response.u[0], rate, rng, 0.2, 0.02, 2, 0.02)
    (segment,) = find_segments(t, u, y)
    last = segment.last_cycle
    assert last is not None
    assert abs(last.y.size - last.period_s * 1000) <= 1
    assert last.u.size == last.y.size == last.t.size
    np.testing.assert_allclose(np.diff(last.t), 1e-3)
    assert last.y.max() == pytest.approx(1.0)
    assert last.y.min() == pytest.approx(-1.0)
    assert set(np.unique(last.u)) == {-1.0, 1.0}
    assert last.u[0] == 1.0
    assert last.u[-1] == -1.0
    # +h for (h - bias) / 2h of the cycle: 37.5 % at bias 0.25 h.
    assert np.mean(last.u > 0) == pytest.approx(0.375, abs=0.03)
    # It is the last steady cycle and matches the clean output there.
    assert last.period_s == pytest.approx(segment.period_s, rel=0.03)
    clean = np.interp(last.t_start + last.t, response.t, response.y[0])
    clean = (clean - last.centre) / last.half_range
    assert np.max(np.abs(clean - last.y)) < 0.15  # 2 % output noise, normalised


def test_asymmetry_flags_a_biased_relay() -> None:
    runs = simulations()
    for bias, expected in ((0.0, 1.0), (0.25, 0.375 / 0.625), (-0.5, 0.75 / 0.25)):
        (segment,) = find_segments(runs[bias].t, runs[bias].u[0], runs[bias].y[0])
        assert segment.quality.asymmetry_ratio == pytest.approx(expected, rel=0.03)
        assert segment.quality.asymmetry is (bias != 0.0)


def test_saturation_flags_a_clipped_output() -> None:
    response = simulations()[0.0]
    t, u, y = response.t, response.u[0], response.y[0]
    amplitude = np.ptp(y[t > 10]) / 2
    centre = 0.5 * (y[t > 10].max() + y[t > 10].min())
    clipped = np.clip(y, centre - 0.8 * amplitude, centre + 0.8 * amplitude)
    (plain,) = find_segments(t, u, y)
    (exact,) = find_segments(t, u, clipped)
    rng = np.random.default_rng(0)
    noisy = clipped + 0.01 * amplitude * rng.standard_normal(t.size)
    (shape,) = find_segments(t, u, noisy)
    assert not plain.quality.saturation
    assert plain.quality.peak_curvature > 0.8
    assert exact.quality.saturation
    assert shape.quality.saturation  # by the curvature of the fitted tops
    assert shape.quality.peak_curvature < 0.3
    # Command limits: a level at the limit.
    (limited,) = find_segments(t, u, y, command_limits=(-H, 1.0))
    assert limited.quality.saturation


def test_drift_flags_a_trending_output() -> None:
    response = simulations()[0.0]
    t, u, y = response.t, response.u[0], response.y[0]
    amplitude = np.ptp(y[t > 10]) / 2
    (plain,) = find_segments(t, u, y)
    (trend,) = find_segments(t, u, y + 0.5 * amplitude * t / t[-1])
    assert not plain.quality.drift
    assert plain.quality.drift_fraction < 0.01
    assert trend.quality.drift
    assert trend.quality.drift_fraction == pytest.approx(
        0.5 * (trend.cycles.t_start[-1] - trend.cycles.t_start[trend.cycles.steady_from]) / t[-1],
        rel=0.1,
    )


def test_transient_is_skipped_and_spreads_reported() -> None:
    response = simulations()[0.0]
    (segment,) = find_segments(response.t, response.u[0], response.y[0])
    cycles = segment.cycles
    # From rest the QDrone roll cycles are 0.197, 0.268, 0.288 s, then 0.292 s.
    assert cycles.period_s[0] < 0.2
    assert 1 <= cycles.steady_from <= 3
    assert segment.n_cycles == cycles.n_cycles - cycles.steady_from
    assert segment.quality.period_spread < 0.005
    assert segment.quality.amplitude_spread < 0.005
    entries = cycles.cycles_dict()
    assert [e["steady"] for e in entries].count(True) == segment.n_cycles
    json.dumps(segment.to_dict(details=True))


def test_timing_only_without_the_output() -> None:
    response = simulations()[0.0]
    t, u = response.t, response.u[3]
    (segment,) = find_segments(t, u)
    period, _ = steady_truth(response, segment, 3)
    assert segment.period_s == pytest.approx(period, rel=1e-3)
    assert np.isnan(segment.amplitude)
    assert np.isnan(segment.beta)
    assert segment.last_cycle is None
    assert segment.to_dict()["amplitude"] is None


def test_analyse_cycles_on_hand_made_switches() -> None:
    # A square wave of period 1 s, edges known to 10 ms, and y = -sin: four cycles.
    rising = np.array([True, False] * 5)
    times = np.arange(10) * 0.5
    switches = Switches(times - 0.005, times + 0.005, rising)
    t = np.arange(0, 5.0, 0.01)
    y = -np.sin(2 * np.pi * t - np.pi / 4)
    cycles = analyse_cycles(switches, 1.0, 0.0, t, y, t_command=t)
    assert cycles.n_cycles == 4
    assert cycles.period == pytest.approx(1.0)
    np.testing.assert_allclose(cycles.amplitude, 1.0, rtol=1e-6)
    # The relay leaves +h at y = -0.707, an eighth of a period after the trough, and
    # leaves -h at +0.707: beta = (-0.707 - 0.707) / 2 (a phase lead of 45 deg).
    np.testing.assert_allclose(cycles.betas, -np.sqrt(0.5), rtol=1e-3)
    assert cycles.quality.too_few_cycles is False
    assert cycles.output_return < 1e-6
