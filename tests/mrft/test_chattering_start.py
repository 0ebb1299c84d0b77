"""An MRFT whose start chatters, or is otherwise irregular, is still found and measured.

The regression (issue 16, part 3): a slow roll process started from hover flips its relay
at the hold time for its first 5 s (the in-loop noise fakes extrema while the oscillation
is smaller than it) and only then settles into its cycle. With the steady references
taken as the last half of all cycles, those were mostly 40 ms chattering "cycles" and
the test was refused ("no MRFT segment"). The references are now the last half of the
run at the end whose periods agree (:mod:`dnnmrft_cli.mrft.steady`).

The truth for the measured cycle is the noise-free output of the same run (the
simulator records the process output before the noise is added), over the cycles after
the chatter, measured by :meth:`~dnnmrft_cli.mrft.simulator.MrftResponse.limit_cycle`.
A run of the same process without noise is not the truth here: the noise in the loop
that makes the start chatter also changes the cycle itself (law.py: it fakes extrema),
and the noise-free run's cycle is 3.2 % longer and 8.3 % larger.
"""

from __future__ import annotations

import functools
import itertools
from pathlib import Path

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from dnnmrft_cli.logs.stream import Stream
from dnnmrft_cli.logs.write import write_flight
from dnnmrft_cli.mrft.inspection import inspect_log
from dnnmrft_cli.mrft.law import MrftLaw, MrftParameters
from dnnmrft_cli.mrft.segments import MrftSegment, find_segments
from dnnmrft_cli.mrft.simulator import MrftResponse, simulate_mrft
from dnnmrft_cli.mrft.steady import REFERENCE_CYCLES, steady_from
from dnnmrft_cli.plant.discretisation import zoh_discretise
from dnnmrft_cli.plant.models import InnerProcess

#: The slow roll: T_prop and T1 of a quarter second, 20 ms of delay; 500 Hz loop and log.
SLOW_ROLL = InnerProcess(K=5.0, T_prop=0.245, T1=0.245, tau=0.02)
DT = 0.002
LAW = MrftParameters(beta=-0.73, h=0.06)  # the flight defaults: 20 ms hold, 5 samples
#: Measurement noise in the loop: 1.6 % of the steady amplitude.
NOISE = 1.5e-4
SHORT_S = 0.1


@functools.cache
def chattering_run() -> MrftResponse:
    return simulate_mrft(SLOW_ROLL, LAW, DT, 11.5, noise_std=NOISE, seed=0)


def switch_times(t: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Every relay switch and the rising ones [s] (the first sample after each change)."""
    changed = np.flatnonzero(np.diff(u) != 0) + 1
    return t[changed], t[changed[u[changed] > u[changed - 1]]]


def after_the_chatter(run: MrftResponse) -> tuple[float, np.ndarray]:
    """End of the last short half-period [s] and the rising edges after it [s]."""
    switches, rising = switch_times(run.t, run.u)
    halves = np.diff(switches)
    end = float(switches[1:][halves < SHORT_S][-1])
    return end, rising[rising > end]


def test_the_simulated_start_chatters_as_reported():
    """The premise: most half-periods are short, for 5 s, and they fill the last half."""
    run = chattering_run()
    switches, rising = switch_times(run.t, run.u)
    halves = np.diff(switches)
    # 61 of 88 here; ranges, as a switch inside the chatter may move with the BLAS kernel.
    assert 80 <= halves.size <= 95
    assert 55 <= np.count_nonzero(halves < SHORT_S) <= 70
    end, steady_edges = after_the_chatter(run)
    assert 5.0 < end < 6.5
    assert steady_edges.size - 1 >= 6
    assert np.mean(np.diff(steady_edges)) == pytest.approx(0.77, rel=0.01)
    # The last half of the cycles (at least 8), the earlier references: a third or more
    # are chattering (8 of 22 here), so their scatter took in the chatter, which then
    # counted as steady and the segment was refused as irregular.
    periods = np.diff(rising)
    last_half = periods[-max(REFERENCE_CYCLES, periods.size // 2) :]
    assert np.count_nonzero(last_half < 2 * SHORT_S) >= last_half.size / 3


def _logged(tmp_path: Path) -> Path:
    run = chattering_run()
    measured = -run.e  # r - e with r = 0: the output with the noise the loop saw
    stream = Stream(run.t, {"roll": measured, "u_roll": run.u})
    return write_flight(tmp_path / "slow_roll.csv", "csv", [stream])


def test_inspect_finds_the_steady_cycles_after_a_chattering_start(tmp_path):
    """Found, its steady cycles are those after the chatter, measured to 1 % and 2 %."""
    run = chattering_run()
    found = inspect_log(_logged(tmp_path))
    assert [s.loop for s in found.usable_segments] == ["roll"]
    segment: MrftSegment = found.usable_segments[0]
    end, edges = after_the_chatter(run)
    starts = segment.cycles.t_start[segment.cycles.steady]
    assert starts[0] > end  # no chattering cycle counts as steady
    assert segment.n_cycles == edges.size - 1  # and every cycle after it does
    np.testing.assert_allclose(starts, edges[:-1], atol=DT)
    truth = run.limit_cycle(settle_s=float(edges[0]))  # the noise-free output
    assert segment.period_s == pytest.approx(truth.period_s, rel=0.01)
    assert segment.amplitude == pytest.approx(truth.amplitude, rel=0.02)
    assert segment.beta == pytest.approx(LAW.beta, abs=0.05)


def test_without_noise_the_loop_runs_another_cycle():
    """Why the truth is the same run's noise-free output, not a noise-free run."""
    run = chattering_run()
    _, edges = after_the_chatter(run)
    noisy = run.limit_cycle(settle_s=float(edges[0]))
    clean = simulate_mrft(SLOW_ROLL, LAW, DT, 11.5).limit_cycle(settle_s=6.0)
    assert clean.period_s / noisy.period_s - 1 == pytest.approx(0.032, abs=0.005)
    assert clean.amplitude / noisy.amplitude - 1 == pytest.approx(0.083, abs=0.01)


@pytest.mark.slow
def test_identify_succeeds_after_a_chattering_start(tmp_path):
    import dnnmrft_cli as d

    result = d.identify(_logged(tmp_path), write=False, workspace=tmp_path / "workspace")
    (roll,) = result.loops
    assert roll.loop == "roll"
    assert roll.in_domain
    assert roll.mrft.n_cycles >= 6
    found, true = roll.process, SLOW_ROLL
    assert isinstance(found, InnerProcess)
    # One MRFT cycle identifies the process (the seed's DNN-MRFT), here to a few percent.
    gain = found.K
    assert gain == pytest.approx(true.K, rel=0.1)
    assert found.T_prop + found.T1 == pytest.approx(true.T_prop + true.T1, rel=0.1)
    assert found.tau == pytest.approx(true.tau, rel=0.25)
    assert not (tmp_path / "workspace").exists()


# --- property: an irregular start of any length ----------------------------------------


@settings(max_examples=100)
@given(
    chatter=st.lists(st.floats(0.04, 0.26), max_size=400),
    transition=st.lists(st.tuples(st.floats(0.3, 1.6), st.floats(0.05, 1.2)), max_size=3),
    n_steady=st.integers(6, 40),
    scatter=st.floats(0.0, 0.01),
    seed=st.integers(0, 2**32 - 1),
)
def test_an_irregular_start_never_hides_the_steady_run(
    chatter, transition, n_steady, scatter, seed
):
    """Per-cycle values of a steady run (period 1, amplitude 1) behind any start."""
    rng = np.random.default_rng(seed)
    periods = np.concatenate(
        [chatter, [p for p, _ in transition], 1 + scatter * rng.standard_normal(n_steady)]
    )
    amplitudes = np.concatenate(
        [
            rng.uniform(0.001, 0.1, len(chatter)),
            [a for _, a in transition],
            1 + scatter * rng.standard_normal(n_steady),
        ]
    )
    n = periods.size
    first = n - n_steady
    start = steady_from(
        periods, np.full(n, 1e-3), np.ones(n, dtype=bool), amplitudes, np.full(n, 1e-3)
    )
    assert first - len(transition) <= start <= first


def _relay_run(process: InnerProcess, flips: list[int], samples: int) -> tuple[np.ndarray, ...]:
    """``flips`` half-periods [samples] of an open-loop relay, then the MRFT law.

    The law starts afresh (its first sample sets the relay from the error's sign), so
    the switching stays a two-level relay throughout. Returns ``t, y, u`` and the time
    the law took over [s].
    """
    a, b = zoh_discretise(process, DT).augmented(0)
    law = MrftLaw(LAW, 1, DT)
    prefix = np.concatenate(
        [np.full(n, LAW.h if i % 2 == 0 else -LAW.h) for i, n in enumerate(flips)] or [[]]
    )
    x = np.zeros(a.shape[0])
    y, u = np.empty(prefix.size + samples), np.empty(prefix.size + samples)
    for k in range(y.size):
        y[k] = x[0]
        u[k] = prefix[k] if k < prefix.size else law.step(-x[:1])[0]
        x = a @ x + b * u[k]
    return np.arange(y.size) * DT, y, u, prefix.size * DT


def relay_cycles(t: np.ndarray, y: np.ndarray, edges: np.ndarray) -> tuple[np.ndarray, ...]:
    """Period [s] and amplitude (half the output's peak-to-peak) of each cycle between
    consecutive rising ``edges`` [s], as :meth:`MrftResponse.limit_cycle` measures them."""
    index = np.searchsorted(t, edges)
    amplitudes = [np.ptp(y[a:b]) / 2 for a, b in itertools.pairwise(index)]
    return np.diff(edges), np.array(amplitudes)


@pytest.mark.slow
@settings(max_examples=25)
@given(
    count=st.integers(0, 200),
    lengths=st.lists(st.integers(5, 30), min_size=1, max_size=20),
)
def test_random_short_flips_before_the_law_never_hide_its_cycle(count, lengths):
    """``count`` open-loop flips of 10-60 ms (up to 12 s), then 10 s of MRFT on the slow roll.

    The flips repeat the drawn ``lengths`` [samples], so they chatter as regularly as a
    relay at its hold time or as irregularly as noise; a biased pattern (long up, short
    down) leaves the process far off, and the law then takes a few cycles to settle. The
    law's *settled* cycles are the run at the end within 1 % (period) and 2 % (amplitude)
    of its last cycle: the sampled law has more than one cycle (0.792 s, or after some
    starts 0.800 s and 2.6 % larger), so the truth is the run's own. Every settled cycle is
    steady, no flip is, and the segment measures the settled cycles.
    """
    flips = [lengths[i % len(lengths)] for i in range(count)]
    t, y, u, takeover = _relay_run(SLOW_ROLL, flips, round(10.0 / DT))
    _, rising = switch_times(t, u)
    periods, amplitudes = relay_cycles(t, y, rising[rising >= takeover])
    off = (np.abs(periods / periods[-1] - 1) > 0.01) | (
        np.abs(amplitudes / amplitudes[-1] - 1) > 0.02
    )
    settled = periods.size - (np.flatnonzero(off)[-1] + 1 if off.any() else 0)
    assume(settled >= 5)  # else 10 s of MRFT were too short for this start
    segment = find_segments(t, u, y)[-1]
    steady = segment.cycles.t_start[segment.cycles.steady]
    assert steady[0] > takeover - DT  # no flip counts as steady
    assert segment.n_cycles >= settled  # and every settled cycle does
    assert steady[0] <= rising[rising >= takeover][periods.size - settled] + DT
    assert segment.period_s == pytest.approx(np.mean(periods[-settled:]), rel=0.01)
    assert segment.amplitude == pytest.approx(np.mean(amplitudes[-settled:]), rel=0.02)
