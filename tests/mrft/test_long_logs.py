"""Logs of any length: the same statistics on a short and a long log of one test.

The long log is the short one continued along its own periodic orbit: the sampled MRFT
loop of the QDrone roll settles on a cycle of exactly 148 steps (2 ms), which the test
checks, so repeating that cycle is what the simulator would go on to produce (40 times
cheaper than simulating the 600 s).
"""

from __future__ import annotations

import functools

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from dnnmrft_cli.mrft.cycles import Switches, analyse_cycles
from dnnmrft_cli.mrft.law import MrftParameters
from dnnmrft_cli.mrft.segments import find_segments
from dnnmrft_cli.mrft.simulator import simulate_mrft
from dnnmrft_cli.plant.models import InnerProcess

ROLL = InnerProcess(K=68.0, T_prop=0.064, T1=0.2494, tau=0.0009)
DT = 2e-3  # a 500 Hz loop and log
EPS = float(np.finfo(float).eps)


@functools.cache
def short_test() -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """14 s of roll MRFT at 500 Hz, and the length of its periodic orbit in samples."""
    response = simulate_mrft(ROLL, MrftParameters(beta=-0.73, h=0.06), DT, 14.0)
    u, y = np.asarray(response.u), np.asarray(response.y)
    atol = 64 * EPS * np.abs(y).max()  # periodic to the rounding of the output's size
    for steps in range(50, 1000):
        if np.array_equal(u[-2 * steps : -steps], u[-steps:]) and np.allclose(
            y[-2 * steps : -steps], y[-steps:], rtol=0, atol=atol
        ):
            return np.asarray(response.t), u, y, steps
    pytest.fail("the 14 s MRFT did not settle on a periodic orbit")


def continued(duration: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The short test continued along its orbit to ``duration`` s."""
    t, u, y, steps = short_test()
    extra = round((duration - t[-1]) / DT)
    reps = -(-extra // steps)
    u_long = np.concatenate([u, np.tile(u[-steps:], reps)[:extra]])
    y_long = np.concatenate([y, np.tile(y[-steps:], reps)[:extra]])
    return np.arange(u_long.size) * DT, u_long, y_long


def test_short_and_long_logs_of_one_test_agree() -> None:
    t, u, y, steps = short_test()
    (short,) = find_segments(t, u, y)
    lt, lu, ly = continued(604.0)
    (long,) = find_segments(lt, lu, ly)
    # Every cycle after the transient is counted: about 2040 in 604 s.
    assert long.cycles.n_cycles == pytest.approx(604.0 / (steps * DT), abs=3)
    assert long.n_cycles >= long.cycles.n_cycles - 3
    assert short.n_cycles >= short.cycles.n_cycles - 3
    assert long.period_s == pytest.approx(short.period_s, rel=0.005)
    assert long.amplitude == pytest.approx(short.amplitude, rel=0.005)
    # The orbit's own period, exactly: both logs measure it.
    assert long.period_s == pytest.approx(steps * DT, rel=1e-4)
    assert long.beta == pytest.approx(short.beta, abs=0.01)


def test_the_segment_search_is_linear_in_the_samples() -> None:
    # Not a timing: the work counted in local fits is per cycle, so a 4x longer log has
    # 4x the cycles and the same statistics (this ran 7.1 s at 604 s before).
    t, u, y = continued(60.0)
    (a,) = find_segments(t, u, y)
    t, u, y = continued(240.0)
    (b,) = find_segments(t, u, y)
    assert b.cycles.n_cycles == pytest.approx(4 * a.cycles.n_cycles, rel=0.02)
    assert b.n_cycles >= b.cycles.n_cycles - 3
    assert b.period_s == pytest.approx(a.period_s, rel=1e-4)
    assert b.amplitude == pytest.approx(a.amplitude, rel=1e-4)


def wandering_relay(
    runs: list[int], rate: float, amplitudes: tuple[float, float], periods: tuple[float, float]
) -> tuple[Switches, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A relay loop that alternates runs of two limit cycles (as a sampled relay does).

    Cycle ``k`` is ``y = -A_k sin(2 pi (t - t_k) / T_k)`` from its rising edge ``t_k``,
    with ``(A, T)`` switching between the two pairs after each run. Returns the
    switches, the output samples and each cycle's true ``A`` and ``T``.
    """
    kinds = np.concatenate([np.full(n, i % 2) for i, n in enumerate(runs)])
    amplitude = np.asarray(amplitudes)[kinds]
    period = np.asarray(periods)[kinds]
    starts = np.concatenate([[0.0], np.cumsum(period)])
    t = np.arange(0.0, starts[-1] + 2.5 / rate, 1 / rate)  # samples beyond the last edge
    k = np.clip(np.searchsorted(starts, t, "right") - 1, 0, period.size - 1)
    y = -amplitude[k] * np.sin(2 * np.pi * (t - starts[k]) / period[k])
    edges = np.sort(np.concatenate([starts, starts[:-1] + period / 2]))
    rising = np.arange(edges.size) % 2 == 0
    before = t[np.clip(np.searchsorted(t, edges, "left") - 1, 0, t.size - 1)]
    after = t[np.clip(np.searchsorted(t, edges, "left"), 0, t.size - 1)]
    return Switches(before, np.maximum(after, before + 1e-9), rising), t, y, amplitude, period


@settings(max_examples=25, deadline=None)
@given(
    runs=st.lists(st.integers(1, 12), min_size=6, max_size=20),
    rate=st.floats(200.0, 1000.0),
    step=st.floats(0.0, 0.08),
)
def test_a_loop_wandering_between_two_cycles_is_steady_throughout(
    runs: list[int], rate: float, step: float
) -> None:
    # The 120 s roll test of `dnnmrft simulate` wanders like this (0.292 and 0.300 s,
    # amplitudes 7 % apart) and was refused with 1 steady cycle of 405. The references
    # are the last half of the cycles: each cycle makes up at least 15 % of them here.
    kinds = np.concatenate([np.full(n, i % 2) for i, n in enumerate(runs)])
    assume(kinds.size >= 20)
    share = float(np.mean(kinds[kinds.size // 2 :]))
    assume(0.15 <= share <= 0.85)
    switches, t, y, amplitude, period = wandering_relay(
        runs, rate, (0.026, 0.026 * (1 + step)), (0.292, 0.292 * (1 + step / 3))
    )
    cycles = analyse_cycles(switches, 0.06, 0.0, t, y, t_command=t)
    assert cycles.n_cycles == period.size
    # All steady; only a first cycle has nothing before it to tell it from a transient.
    assert cycles.n_steady >= cycles.n_cycles - 1
    steady = cycles.steady
    assert cycles.amplitude_mean == pytest.approx(float(np.mean(amplitude[steady])), rel=2e-3)
    np.testing.assert_allclose(cycles.amplitude, amplitude, rtol=2e-3)
    np.testing.assert_allclose(cycles.period_s, period, atol=1.01 / rate)
