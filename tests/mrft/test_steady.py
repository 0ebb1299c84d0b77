"""Where the steady run of a segment starts: after the transient, not after a disturbance."""

from __future__ import annotations

import numpy as np
import pytest

from dnnmrft_cli.mrft.steady import REFERENCE_CYCLES, steady_from


def _periods(n: int, transient: int, disturbed: list[int], seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    periods = 0.3 * (1 + 0.002 * rng.standard_normal(n))
    periods[:transient] = 0.3 * np.linspace(1.5, 1.15, transient)
    periods[disturbed] = 0.3 * 1.25
    return periods


@pytest.mark.parametrize("where", [40, 150, 297])
def test_a_disturbance_inside_a_long_run_does_not_end_it(where):
    """Two disturbed cycles (a brief rotor saturation) late in a long test."""
    periods = _periods(300, 6, [where, where + 1])
    start = steady_from(periods, np.full(300, 1e-4), np.ones(300, dtype=bool))
    assert start == 6


def test_the_transient_still_ends_the_run():
    """Disagreement with too few agreeing cycles before it is the transient's end."""
    agree_before = REFERENCE_CYCLES - 3
    periods = _periods(300, 6, [6 + agree_before, 7 + agree_before])
    start = steady_from(periods, np.full(300, 1e-4), np.ones(300, dtype=bool))
    assert start == 8 + agree_before
