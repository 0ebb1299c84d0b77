"""A model's response to the relay wave as logged, switch by switch.

A real relay test is not exactly periodic: the law switches on controller ticks, the
confirmation guard waits a whole number of them, and a bias or a slow transient moves
each cycle a little. Folded onto one period, the noise-free cycles of the true loop
scatter by 1-10 % of the amplitude around the periodic response to the mean wave (up
to 14 % among the held-out tests; most at slow controllers), which a fit then spends on
wrong time constants (``benchmarks/refinement_wave_study.py`` prints the figures).

The response to the logged wave itself, the unit relay wave (levels ``+-1``) switching
at every logged switch from one and a half periods before the first sample on, has no
such error where the log places every switch where the controller made it (a log at
the controller's rate: each switch half a controller period early, the hold's delay).
A slower log only brackets each switch within its sample interval, and the integrator
keeps each switch's error as an offset of the rest of the output: there the periodic
response fits better, and the refinement keeps whichever fits the samples better.

Written as one period ``L`` of a periodic wave (the window and a margin), its Fourier
coefficients are exact sums over the switches,

    W_k = sum_i D_i exp(-j w_k t_i) / (j w_k L),   w_k = 2 pi k / L,

``D_i = +-2`` the jump at switch ``i`` (and the jump that closes the period), and the
response ``sum_k G(j w_k) W_k exp(j w_k t)`` comes from one inverse real FFT per model
on a grid of at least ``POINTS_PER_PERIOD`` points per cycle, interpolated linearly at
the samples' times. The wave's mean (a biased relay's drift) is left out: the fit's
offset and drift columns take it, and the free response of the model's lags takes what
the history before the window leaves (its switches are more than a delay before the
first sample).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from functools import cached_property

import numpy as np
from numpy.typing import NDArray

from dnnmrft_cli.plant.frequency import FrequencyResponse

__all__ = ["POINTS_PER_PERIOD", "RelayWave", "place_switches", "wave_response"]

Array = NDArray[np.float64]
#: Grid points per cycle of the inverse FFT (linear interpolation error ~1e-4).
POINTS_PER_PERIOD = 256
#: Switches kept before the first sample [periods].
HISTORY_PERIODS = 1.5
#: Margin after the last sample [periods] (where the period closes).
MARGIN_PERIODS = 0.5
#: Largest FFT grid (bounds the work for a long window).
MAX_GRID = 1 << 15


@dataclass(frozen=True)
class RelayWave:
    """The logged switches around a window of samples, times relative to the first sample.

    ``times`` [s] increasing, ``jumps`` ``+2`` (rising) or ``-2`` (falling); ``samples``
    are the output samples' times [s] from the first; ``period_s`` the mean cycle.
    """

    times: Array
    jumps: Array
    samples: Array
    period_s: float
    #: How far each switch may move either way (half its sample interval) [s].
    slack: Array = field(default_factory=lambda: np.zeros(0))

    @classmethod
    def around(
        cls,
        switch_t: Array,
        rising: Array,
        sample_t: Array,
        period_s: float,
        widths: Array | None = None,
    ) -> RelayWave | None:
        """The switches from ``HISTORY_PERIODS`` before the first sample to the last one.

        ``widths`` are the switches' sample intervals. ``None`` with fewer than two
        switches in that span.
        """
        t0 = float(sample_t[0])
        lo = t0 - HISTORY_PERIODS * period_s
        hi = float(sample_t[-1])
        keep = (switch_t >= lo) & (switch_t <= hi)
        if int(np.count_nonzero(keep)) < 2:
            return None
        jumps = np.where(np.asarray(rising, dtype=bool)[keep], 2.0, -2.0)
        return cls(
            times=np.asarray(switch_t[keep] - t0, dtype=float),
            jumps=np.asarray(jumps, dtype=float),
            samples=np.asarray(sample_t - t0, dtype=float),
            period_s=float(period_s),
            slack=np.zeros(int(np.count_nonzero(keep)))
            if widths is None
            else 0.5 * np.asarray(widths, dtype=float)[keep],
        )

    @cached_property
    def grid(self) -> tuple[float, float, int]:
        """``(start, L, F)``: the period's start [s], its length [s] and the FFT size."""
        start = float(self.times[0]) - 1e-9 * self.period_s
        end = float(self.samples[-1]) + MARGIN_PERIODS * self.period_s
        length = end - start
        need = POINTS_PER_PERIOD * length / self.period_s
        size = min(1 << max(math.ceil(math.log2(max(need, 16.0))), 4), MAX_GRID)
        return start, length, size

    @cached_property
    def coefficients(self) -> tuple[Array, NDArray[np.complex128]]:
        """``(w_k, W_k)`` for ``k = 1 .. F/2`` (module docstring)."""
        start, length, size = self.grid
        k = np.arange(1, size // 2 + 1)
        omega = 2.0 * np.pi * k / length
        times = self.times - start
        # Closing jump at the period's start (the level before the first switch is the
        # level after the last one).
        closing = -float(np.sum(self.jumps))
        jumps = np.append(self.jumps, closing)
        times = np.append(times, 0.0)
        phase = np.exp(-1j * np.outer(omega, times))  # (K, S + 1)
        coefficients = (phase @ jumps) / (1j * omega * length)
        return np.asarray(omega, dtype=float), np.asarray(coefficients, dtype=complex)

    @cached_property
    def interpolation(self) -> tuple[NDArray[np.intp], Array]:
        """Grid index below each sample and the weight of the one above."""
        start, length, size = self.grid
        position = (self.samples - start) / length * size
        below = np.clip(np.floor(position).astype(np.intp), 0, size - 1)
        return below, np.asarray(position - below, dtype=float)


def wave_response(process: FrequencyResponse, wave: RelayWave) -> Array:
    """``(M, N)``: each model of the batch answering the unit wave, at the samples' times."""
    omega, coefficients = wave.coefficients
    _, _, size = wave.grid
    response = np.atleast_2d(np.asarray(process.frequency_response(omega), dtype=complex))
    spectrum = np.zeros((response.shape[0], size // 2 + 1), dtype=complex)
    spectrum[:, 1:] = response * coefficients[None, :]
    spectrum[:, -1] = spectrum[:, -1].real  # the Nyquist term of a real signal
    grid = np.fft.irfft(spectrum, n=size, axis=1) * size
    grid = np.concatenate([grid, grid[:, :1]], axis=1)  # periodic: one point past the end
    below, weight = wave.interpolation
    return np.asarray(grid[:, below] * (1.0 - weight) + grid[:, below + 1] * weight)



def _on_grid(grid: Array, wave: RelayWave) -> Array:
    """Values of periodic grid rows ``(..., F)`` at the samples (linear interpolation)."""
    grid = np.concatenate([grid, grid[..., :1]], axis=-1)
    below, weight = wave.interpolation
    return np.asarray(grid[..., below] * (1.0 - weight) + grid[..., below + 1] * weight)


def _impulses(process: FrequencyResponse, wave: RelayWave) -> Array:
    """``(S, N)``: one model's response to a unit impulse at each switch, at the samples."""
    omega, _ = wave.coefficients
    start, length, size = wave.grid
    response = np.asarray(process.frequency_response(omega), dtype=complex).reshape(-1)
    spectrum = np.zeros((wave.times.size, size // 2 + 1), dtype=complex)
    spectrum[:, 1:] = response[None, :] * np.exp(-1j * np.outer(wave.times - start, omega))
    spectrum[:, 1:] /= length
    spectrum[:, -1] = spectrum[:, -1].real
    return _on_grid(np.fft.irfft(spectrum, n=size, axis=1) * size, wave)


def place_switches(
    process: FrequencyResponse, wave: RelayWave, y: Array, nuisance: Array, rounds: int = 2
) -> RelayWave:
    """The switches moved within their sample intervals to fit ``y`` best for one model.

    A log slower than the controller brackets each switch within a sample interval; the
    integrator keeps each switch's error in the output after it. For a given model (one
    row), a switch moved by ``d`` changes the output by ``-D d`` times the model's
    impulse response from it (to first order), so the moves come from one bounded
    linear least-squares problem (each move within half the switch's interval of where
    the log put it, with the gain, ``nuisance`` columns ``(C, N)`` and the model's
    answer to the wave free), re-linearised ``rounds`` times.
    """
    from scipy.optimize import lsq_linear

    if not np.any(wave.slack > 0):
        return wave
    moved = wave
    offset = np.zeros_like(wave.times)
    for _ in range(rounds):
        v = wave_response(process, moved)[0]
        base = np.vstack([v[None], nuisance])  # (B, N)
        gain = np.linalg.lstsq(base.T, y, rcond=None)[0][0]
        if not (np.isfinite(gain) and gain != 0.0):
            return moved
        # Columns in units of the move [s]: d(output)/d(move) = -gain D g.
        columns = -gain * moved.jumps[:, None] * _impulses(process, moved)
        design = np.vstack([base, columns]).T  # (N, B + S)
        low = np.concatenate([np.full(base.shape[0], -np.inf), -wave.slack - offset])
        high = np.concatenate([np.full(base.shape[0], np.inf), wave.slack - offset])
        high = np.maximum(high, low + 1e-12)
        scale = np.sqrt(np.sum(design**2, axis=0)) + 1e-300
        solved = lsq_linear(design / scale, y, bounds=(low * scale, high * scale), method="bvls")
        step = (solved.x / scale)[base.shape[0] :]
        offset = offset + step
        moved = replace(moved, times=wave.times + offset)
    return moved
