"""Which cycles of a segment are steady: the run at its end that agrees with itself.

The references are the medians, one per parity of the cycle index (a biased relay may
settle on a cycle that repeats every two relay cycles: long, short, long, ...), of the
*reference cycles*: the last half, at least ``REFERENCE_CYCLES`` (8), of the run of
cycles at the end whose periods agree with the last ``REFERENCE_CYCLES`` cycles (the
rule below on the periods alone). The run is found from the end backwards, so an
irregular start of any length is left out of the references: a relay that chatters at
its hold time for seconds before the oscillation grows (40 ms "cycles" in front of
0.77 s ones) would otherwise make up much of the last half of the cycles: the
references' scatter then took in the chatter, the chatter counted as steady, and the
segment was refused as irregular.
Within the run, half of any test longer than a few cycles is steady: a transient
that converges (periods within the tolerance, amplitudes not yet) stays a minority.
A cycle agrees when its period is within ``STEADY_TOLERANCE`` (5 %) of its reference
plus the larger of three times the scatter of the reference cycles about the references
and its timing uncertainty (half a sample interval per edge, twice that for the
reference); likewise its amplitude, with three times its fit uncertainty. The scatter
is a robust standard deviation: the larger of 1.4826 median absolute deviations and the
10-90 % range over 2.563 (both equal the standard deviation of Gaussian values). The
second keeps a loop that wanders between two nearby limit cycles (a sampled relay: long
runs at one period, then at another, their amplitudes some percent apart) steady
throughout, where the median absolute deviation of a two-valued series is near 0; its
periods agree with the last cycles' whichever cycle they are in, so the run the
references come from spans both. Going back from the last cycle, the steady run ends at
the first two consecutive cycles that disagree; one disagreeing cycle inside the run
(noise, a gap) does not end it, and neither does a pair preceded by
``REFERENCE_CYCLES`` agreeing cycles (a disturbance inside a long steady run, such as a
brief rotor saturation, rather than the transient). The run is found behind any start
when the last 6 measured cycles are steady: the per-parity medians of the last 8 then
have 3 steady cycles of 4 each (with 5, a start of short cycles takes over one of them).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "MIN_STEADY_CYCLES",
    "REFERENCE_CYCLES",
    "STEADY_TOLERANCE",
    "reference_cycles",
    "steady_from",
]

Array = NDArray[np.float64]
Mask = NDArray[np.bool_]
Index = NDArray[np.intp]

#: Relative tolerance of a steady cycle's period and amplitude (module docstring).
STEADY_TOLERANCE = 0.05
#: Fewest reference cycles (the last half of the period-consistent run when more).
REFERENCE_CYCLES = 8
#: Fewer steady cycles than this raise ``too_few_cycles``.
MIN_STEADY_CYCLES = 3
#: 10-90 % range of Gaussian values in standard deviations.
_DECILE_RANGE = 2.563


def _scatter(deviations: Array) -> float:
    """Robust standard deviation of ``deviations`` about 0 (module docstring)."""
    mad = 1.4826 * float(np.median(np.abs(deviations)))
    if deviations.size < 10:
        return mad
    low, high = np.quantile(deviations, [0.1, 0.9])
    return max(mad, float(high - low) / _DECILE_RANGE)


def agreement(values: Array, errors: Array, tail: Index, error_factor: float) -> Mask:
    """Which values agree with the per-parity references of ``tail`` (module docstring)."""
    n = values.size
    refs = np.empty(n)
    for parity in (0, 1):
        same = tail[tail % 2 == parity]
        refs[parity::2] = np.median(values[same if same.size else tail])
    scatter = _scatter(values[tail] - refs[tail])
    ref_err = float(np.median(errors[tail]))
    allowed = STEADY_TOLERANCE * refs + np.maximum(
        3 * scatter, error_factor * (errors + 2 * ref_err)
    )
    with np.errstate(invalid="ignore"):
        return np.asarray(np.abs(values - refs) <= allowed)


def _run_start(flags: Mask) -> int:
    """Index into ``flags`` of the first cycle of the agreeing run at the end.

    The last ``m`` with ``flags[m]`` and ``flags[m - 1]`` both False ends the run there,
    unless the ``REFERENCE_CYCLES`` cycles before that pair all agree: then the pair is a
    disturbance inside a long steady run (a brief rotor saturation), not the transient,
    and the run goes on past it.
    """
    both = ~flags & np.concatenate([[True], ~flags[:-1]])
    agreed = np.concatenate([[0], np.cumsum(flags)])
    ends = [
        int(m)
        for m in np.flatnonzero(both)
        if m < REFERENCE_CYCLES + 1
        or agreed[m - 1] - agreed[m - 1 - REFERENCE_CYCLES] < REFERENCE_CYCLES
    ]
    return min(ends[-1] + 1, flags.size - 1) if ends else 0


def reference_cycles(periods: Array, period_err: Array, good: Index) -> Index:
    """The reference cycles among the measured ``good`` ones (module docstring).

    The last half, at least ``REFERENCE_CYCLES``, of the run at the end whose periods
    agree with those of the last ``REFERENCE_CYCLES`` measured cycles.
    """
    last = good[-REFERENCE_CYCLES:]
    flags = agreement(periods, period_err, last, 1.0)[good]
    run = good.size - _run_start(flags)
    return good[-max(REFERENCE_CYCLES, run // 2) :]


def steady_from(
    periods: Array,
    period_err: Array,
    measured: Mask,
    amplitude: Array | None = None,
    amplitude_err: Array | None = None,
) -> int:
    """Index of the first cycle of the steady run at the end (module docstring).

    ``measured`` marks the cycles that could be measured; with the amplitudes (and their
    errors) the amplitude must agree too. Returns ``periods.size`` when nothing is.
    """
    n = periods.size
    good = np.flatnonzero(measured)
    if good.size < MIN_STEADY_CYCLES:
        return int(good[0]) if good.size else n
    tail = reference_cycles(periods, period_err, good)
    agree = agreement(periods, period_err, tail, 1.0)
    if amplitude is not None and amplitude_err is not None:
        agree &= agreement(amplitude, amplitude_err, tail, 3.0)
    start = int(good[_run_start(agree[good])])
    while start < n - 1 and not agree[start]:
        start += 1
    return start
