"""The output over each cycle: peak and trough, amplitude, mean, each relay state's extreme.

A cycle's amplitude is half the peak-to-peak of the output ``y`` over it (rising edge to
rising edge), the peak and the trough each taken from a local fit
(:func:`~dnnmrft_cli.mrft.local_fits.extremes`) rather than from the raw extreme
samples, which at 120 Hz miss the peak of a 0.1 s cycle by up to 3.4 % and with noise
overshoot it. Its mean is the time average (trapezoids, from one cumulative sum over the
log). For beta, the lowest output in the ``+h`` state and the highest in the ``-h``
state are kept too. A cycle with an output gap longer than a quarter period, or not
valid in its timing, is not measured (``nan``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from dnnmrft_cli.mrft.local_fits import Fits, extremes, range_max
from dnnmrft_cli.mrft.switching import Switches, Timing

__all__ = ["OUTPUT_GAP", "Output", "cycle_means", "largest_gaps", "measure_output"]

Array = NDArray[np.float64]

#: An output gap longer than this fraction of the period leaves a cycle unmeasured.
OUTPUT_GAP = 0.25


@dataclass(frozen=True)
class Output:
    """Per-cycle output measurements (``nan`` where a cycle was not measured)."""

    amplitude: Array
    amplitude_err: Array
    means: Array
    peaks: Fits
    troughs: Fits
    state_peaks: Fits  # highest output in the -h state
    state_troughs: Fits  # lowest output in the +h state


def largest_gaps(t: Array, lo: Array, hi: Array) -> Array:
    """Longest stretch of each ``[lo, hi]`` without a sample of ``t`` [s]."""
    first = np.searchsorted(t, lo, "right")
    stop = np.searchsorted(t, hi, "left")
    empty = stop <= first
    a = np.minimum(first, t.size - 1)
    b = np.clip(stop - 1, 0, t.size - 1)
    inner = range_max(np.diff(t), first, stop - 1)
    edges = np.maximum(t[a] - lo, hi - t[b])
    return np.where(empty, hi - lo, np.maximum(edges, inner))


def cycle_means(t: Array, y: Array, lo: Array, hi: Array) -> Array:
    """Time average of ``y`` over the samples in each ``[lo, hi]`` (``nan`` under 2)."""
    area = np.concatenate([[0.0], np.cumsum(0.5 * (y[1:] + y[:-1]) * np.diff(t))])
    first = np.searchsorted(t, lo, "left")
    last = np.searchsorted(t, hi, "right") - 1
    enough = last - first >= 1
    a, b = np.where(enough, first, 0), np.where(enough, last, 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        means = (area[b] - area[a]) / (t[b] - t[a])
    return np.where(enough, means, np.nan)


def measure_output(switches: Switches, timing: Timing, t: Array, y: Array) -> Output:
    """Peak, trough, amplitude and mean of every measurable cycle."""
    n = timing.starts.size
    lo, hi = timing.starts, timing.ends
    measured = timing.valid & (largest_gaps(t, lo, hi) <= OUTPUT_GAP * timing.periods)
    omega = 2 * np.pi / timing.periods
    fall = switches.time[timing.fall_idx]
    trough = extremes(t, y, lo, hi, -1.0, omega)
    peak = extremes(t, y, lo, hi, 1.0, omega)
    measured &= trough.ok & peak.ok
    missing = Fits.empty(n)
    trough, peak = trough.where(measured, missing), peak.where(measured, missing)
    # Beta needs the extreme of each state: the cycle's own when it lies in that state.
    in_plus = measured & (trough.t0 <= fall)
    in_minus = measured & (peak.t0 >= fall)
    state_trough = trough.where(in_plus, missing)
    state_peak = peak.where(in_minus, missing)
    redo = np.flatnonzero(measured & ~in_plus)
    if redo.size:
        found = extremes(t, y, lo[redo], fall[redo], -1.0, omega[redo])
        for name in ("t0", "value", "curvature", "sigma"):
            getattr(state_trough, name)[redo] = getattr(found, name)
    redo = np.flatnonzero(measured & ~in_minus)
    if redo.size:
        found = extremes(t, y, fall[redo], hi[redo], 1.0, omega[redo])
        for name in ("t0", "value", "curvature", "sigma"):
            getattr(state_peak, name)[redo] = getattr(found, name)
    amplitude = np.where(measured, 0.5 * (peak.value - trough.value), np.nan)
    error = np.where(measured, 0.5 * np.hypot(peak.sigma, trough.sigma), np.nan)
    means = np.where(measured, cycle_means(t, y, lo, hi), np.nan)
    return Output(amplitude, error, means, peak, trough, state_peak, state_trough)
