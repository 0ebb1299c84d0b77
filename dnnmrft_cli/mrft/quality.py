"""How trustworthy a segment's steady cycles are: the quality flags and spreads.

* ``too_few_cycles``: fewer than ``MIN_STEADY_CYCLES`` (3) steady cycles;
* ``saturation``: a flat top. The output: the median curvature at the peaks (or at the
  troughs) of the local fits is below ``FLAT_TOP_CURVATURE`` (0.3) of ``A W^2``, the
  curvature of a sinusoid of the same amplitude (the SOIPTD cycles give 0.55-1.1, an
  output clipped at 80 % of its amplitude about 0), or the output sits exactly at its
  extreme for 3 or more consecutive samples in at least half the steady cycles (a
  clipped sensor). The command: when actuator limits are given, a level within
  ``h / 100`` of one of them (a command clipped before it was logged keeps two flat
  levels and cannot otherwise be told from an unclipped one);
* ``drift``: the cycle means (time averages of ``y`` over each cycle) trend, on a
  least-squares line over the steady cycles, by more than ``DRIFT_FRACTION`` (10 %) of
  the amplitude from the first to the last steady cycle;
* ``asymmetry``: the mean times at ``+h`` and at ``-h`` per cycle differ by more than
  ``ASYMMETRY_TOLERANCE`` (10 %): their ratio ``T+/T-`` (``asymmetry_ratio``) is outside
  ``[1/1.1, 1.1]``. A biased relay on an integrating process is asymmetric by design
  (the relay spends ``(h - bias) / 2h`` of each cycle at ``+h``): the flag reports it.

The *spread* of a quantity is its cycle-to-cycle standard deviation over its mean over
the steady cycles, measurement noise included (a 120 Hz log of a 0.1 s cycle alone
gives a period spread of about 3 %). :func:`output_return` tells an output that
oscillates with the relay from one that only trends.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from dnnmrft_cli.mrft.cycle_output import Output
from dnnmrft_cli.mrft.local_fits import FIT_HALF_WIDTH, fit_at, range_max
from dnnmrft_cli.mrft.switching import Timing
from dnnmrft_cli.serialise import Result

__all__ = [
    "ASYMMETRY_TOLERANCE",
    "DRIFT_FRACTION",
    "FLAT_TOP_CURVATURE",
    "Quality",
    "drift",
    "flat_tops",
    "output_return",
    "spread",
]

Array = NDArray[np.float64]
Mask = NDArray[np.bool_]

#: Trend of the cycle means over the steady cycles, as a fraction of the amplitude.
DRIFT_FRACTION = 0.10
#: Largest relative difference of the times at ``+h`` and ``-h``.
ASYMMETRY_TOLERANCE = 0.10
#: Peak curvature below this fraction of ``A W^2`` is a flat top.
FLAT_TOP_CURVATURE = 0.3


@dataclass(frozen=True)
class Quality(Result):
    """How trustworthy a segment's cycles are (thresholds in the module docstring)."""

    too_few_cycles: bool
    saturation: bool
    drift: bool
    asymmetry: bool
    period_spread: float
    amplitude_spread: float
    asymmetry_ratio: float
    drift_fraction: float
    peak_curvature: float


def spread(values: Array) -> float:
    """Standard deviation over mean of the finite values (``nan`` under 2)."""
    finite = values[np.isfinite(values)]
    if finite.size < 2 or not np.mean(finite) > 0:
        return np.nan
    return float(np.std(finite, ddof=1) / np.mean(finite))


def drift(centres: Array, means: Array, amplitude: float) -> float:
    """Trend of the cycle means from the first to the last cycle, over the amplitude."""
    ok = np.isfinite(means)
    if ok.sum() < 2 or not amplitude > 0:
        return np.nan
    slope = np.polyfit(centres[ok], means[ok], 1)[0]
    return float(abs(slope) * (centres[ok][-1] - centres[ok][0]) / amplitude)


def _held_extreme(t: Array, y: Array, lo: Array, hi: Array, sign: float) -> Mask:
    """Three or more consecutive samples of each ``[lo, hi]`` exactly at its extreme."""
    z = sign * y
    first = np.searchsorted(t, lo, "left")
    stop = np.searchsorted(t, hi, "right")
    top = range_max(z, first, stop)
    if z.size < 3:
        return np.zeros(lo.size, dtype=bool)
    lowest_of_three = np.minimum(np.minimum(z[:-2], z[1:-1]), z[2:])
    held = range_max(lowest_of_three, first, stop - 2)
    return np.asarray(held >= top - 1e-12 * np.maximum(1.0, np.abs(top)))


def flat_tops(t: Array, y: Array, timing: Timing, output: Output, sel: Mask) -> tuple[float, bool]:
    """Median peak curvature over ``A W^2`` (the flatter of peaks and troughs), clipping."""
    peaks, troughs = output.peaks, output.troughs
    idx = np.flatnonzero(sel & peaks.ok & troughs.ok)
    if idx.size == 0:
        return np.nan, False
    omega = 2 * np.pi / timing.periods[idx]
    scale = 0.5 * (peaks.value[idx] - troughs.value[idx]) * omega**2
    positive = scale > 0
    if not positive.any():
        return np.nan, False
    tops = -peaks.curvature[idx][positive] / scale[positive]
    bottoms = troughs.curvature[idx][positive] / scale[positive]
    lo, hi = timing.starts[idx], timing.ends[idx]
    clipped = _held_extreme(t, y, lo, hi, 1.0) | _held_extreme(t, y, lo, hi, -1.0)
    curvature = float(min(np.median(tops), np.median(bottoms)))
    return curvature, bool(clipped.sum() >= 0.5 * idx.size)


def output_return(
    edges: Array, timing: Timing, output: Output, sel: Mask, t: Array, y: Array
) -> float:
    """Median ``|y(next rising edge) - y(rising edge)| / (2 A)`` over the steady cycles."""
    idx = np.flatnonzero(sel & np.isfinite(output.amplitude) & (output.amplitude > 0))
    if idx.size == 0:
        return np.nan
    period = timing.periods[idx]
    omega, half_width = 2 * np.pi / period, FIT_HALF_WIDTH * period
    start = fit_at(t, y, edges[timing.rise_idx[idx]], omega, half_width)
    stop = fit_at(t, y, edges[timing.rise_idx[idx + 1]], omega, half_width)
    ratios = np.abs(stop.value - start.value) / (2 * output.amplitude[idx])
    ratios = ratios[start.ok & stop.ok]
    return float(np.median(ratios)) if ratios.size else np.nan
