"""The steady cycles folded onto one period: every logged output sample at its phase.

One resampled cycle (:mod:`.last_cycle`) carries the noise of one cycle and the
interpolation error of a spline through a few samples per cycle (a 0.13 s cycle logged
at 125 Hz has 16). The steady cycles of a segment together hold many more samples, at
phases that drift from cycle to cycle wherever the period is not a multiple of the log's
interval: folded onto one period (each sample's phase measured from its cycle's rising
edge, on the fitted edge lines of :func:`.switching.fit_edges`), they describe the
periodic cycle with the noise averaged over the cycles and no interpolation at all.

The identification's refinement fits a model's response to these samples; the segment's
switches as logged (each at the middle of its sample interval, not moved onto the edge
lines) go with them, for the response to the wave as flown.
The last ``MAX_CYCLES`` steady cycles are kept, and at most ``MAX_SAMPLES`` samples (the
most recent cycles first), so a long test at 1 kHz costs no more than a short one.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from dnnmrft_cli.serialise import Result

__all__ = ["MAX_CYCLES", "MAX_SAMPLES", "FoldedCycle", "fold_cycles"]

Array = NDArray[np.float64]

#: Most steady cycles folded (the last ones).
MAX_CYCLES = 12
#: Most samples kept.
MAX_SAMPLES = 4096


@dataclass(frozen=True)
class FoldedCycle(Result):
    """Logged output samples of the last steady cycles, each at its phase in ``[0, 1)``.

    ``t`` [s] are the samples' times, ``phase`` their fraction of their cycle from its
    rising edge, ``y`` the output as logged (the law's sign); ``period_s`` and ``duty``
    (the fraction of the cycle at ``+h``) are the means over the folded cycles.
    """

    period_s: float
    duty: float
    cycles: int
    t: Array = field(metadata={"json": False})
    phase: Array = field(metadata={"json": False})
    y: Array = field(metadata={"json": False})
    #: The segment's logged switches (times [s]; rising or not), as measured.
    switch_t: Array = field(default_factory=lambda: np.zeros(0), metadata={"json": False})
    switch_rising: Array = field(
        default_factory=lambda: np.zeros(0, dtype=bool), metadata={"json": False}
    )
    #: Each switch's sample interval (it happened somewhere in it) [s].
    switch_width: Array = field(default_factory=lambda: np.zeros(0), metadata={"json": False})


def fold_cycles(
    t: Array,
    y: Array,
    starts: Array,
    falls: Array,
    ends: Array,
    switches: tuple[Array, NDArray[np.bool_], Array] | None = None,
) -> FoldedCycle | None:
    """Fold the samples of the cycles ``[starts[i], ends[i])`` (``t`` increasing).

    Each cycle runs from its rising edge ``starts[i]`` through its falling edge
    ``falls[i]`` to the next rising edge ``ends[i]`` [s]; the last cycles are kept up to
    the module's limits. ``switches`` (times, rising, interval widths) are the logged
    switches, kept with the samples. ``None`` without a cycle or with fewer than 8 samples in all.
    """
    starts, downs, ends = (np.asarray(a, dtype=float) for a in (starts, falls, ends))
    n = starts.size
    if n < 1:
        return None
    chosen: list[int] = []
    total = 0
    for c in range(n - 1, -1, -1):
        count = int(np.searchsorted(t, ends[c], "left") - np.searchsorted(t, starts[c], "left"))
        if chosen and (len(chosen) >= MAX_CYCLES or total + count > MAX_SAMPLES):
            break
        chosen.append(c)
        total += count
    keep = np.array(sorted(chosen))
    pieces_t, pieces_phase, pieces_y = [], [], []
    for c in keep:
        lo, hi = np.searchsorted(t, starts[c], "left"), np.searchsorted(t, ends[c], "left")
        pieces_t.append(t[lo:hi])
        pieces_phase.append((t[lo:hi] - starts[c]) / (ends[c] - starts[c]))
        pieces_y.append(y[lo:hi])
    times = np.concatenate(pieces_t)[:MAX_SAMPLES]
    if times.size < 8:
        return None
    phase = np.concatenate(pieces_phase)[:MAX_SAMPLES]
    periods = ends[keep] - starts[keep]
    duty = float(np.mean((downs[keep] - starts[keep]) / periods))
    switch_t, switch_rising, switch_width = (
        switches if switches is not None else (np.zeros(0), np.zeros(0, dtype=bool), np.zeros(0))
    )
    return FoldedCycle(
        period_s=float(np.mean(periods)),
        duty=duty,
        cycles=int(keep.size),
        t=np.asarray(times, dtype=float),
        phase=np.clip(np.asarray(phase, dtype=float), 0.0, np.nextafter(1.0, 0.0)),
        y=np.asarray(np.concatenate(pieces_y)[:MAX_SAMPLES], dtype=float),
        switch_t=np.asarray(switch_t, dtype=float),
        switch_rising=np.asarray(switch_rising, dtype=bool),
        switch_width=np.asarray(switch_width, dtype=float),
    )
