"""Study: fit the response to the logged relay wave instead of the periodic response.

``python benchmarks/refinement_wave_study.py [--processes N] [--clean K]``

The refinement (:mod:`dnnmrft_cli.identification.refinement`) fits the model's periodic
response to the mean relay wave to the steady cycles folded onto one period. A real test
is not exactly periodic (the law switches on controller ticks, the confirmation guard
waits whole ticks), so this study asks whether the model's response to the logged wave
itself, switch by switch, fits better. It prints

1. for the first ``K`` held-out inner tests flown without noise: the folded residual
   (RMS, fraction of the amplitude) of the *true* loop as flown under the shipped
   periodic model and under the logged-wave model;
2. on ``N`` held-out inner tests (noise, bias, log rates as ``dnnmrft evaluate``): the
   median and 95th percentile of ``|dPM|`` for both models, the same samples in one run.

The logged-wave response is exact for exact switching instants: one period ``L`` of a
periodic wave spanning the window (from 1.5 cycles before its first sample), Fourier
coefficients summed over the switches, ``G(j w_k)`` applied, one inverse real FFT on a
grid of at least 256 points per cycle, interpolated at the samples. The wave's mean and
the history before the window go to the fit's offset, drift and free-response columns.
Nothing here is used by the package; the finding is in ``docs/identification.md``.
"""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass, replace
from multiprocessing import Pool
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dnnmrft_cli.identification import evaluation as ev
from dnnmrft_cli.identification import identify as idm
from dnnmrft_cli.identification import refinement as rf
from dnnmrft_cli.identification.features import cycle_features
from dnnmrft_cli.identification.flights import as_flown

Array = NDArray[np.float64]
POINTS_PER_PERIOD = 256
HISTORY_PERIODS = 1.5
MARGIN_PERIODS = 0.5


@dataclass(frozen=True)
class Wave:
    """Logged switches (times from the first sample, jumps +-2) and the samples' times."""

    times: Array
    jumps: Array
    samples: Array
    period_s: float

    def grid(self) -> tuple[float, float, int]:
        start = float(self.times[0]) - 1e-9 * self.period_s
        length = float(self.samples[-1]) + MARGIN_PERIODS * self.period_s - start
        size = 1 << max(math.ceil(math.log2(POINTS_PER_PERIOD * length / self.period_s)), 4)
        return start, length, size


def logged_wave(segment: Any) -> Wave:
    folded = segment.cycles.folded
    t0 = float(folded.t[0])
    times = np.asarray(segment.switches.time, dtype=float)
    keep = (times >= t0 - HISTORY_PERIODS * folded.period_s) & (times <= float(folded.t[-1]))
    jumps = np.where(np.asarray(segment.switches.rising)[keep], 2.0, -2.0)
    return Wave(times[keep] - t0, jumps, np.asarray(folded.t) - t0, folded.period_s)


def wave_response(process: Any, wave: Wave) -> Array:
    """``(M, N)``: each model answering the unit wave at the samples' times."""
    start, length, size = wave.grid()
    omega = 2.0 * np.pi * np.arange(1, size // 2 + 1) / length
    jumps = np.append(wave.jumps, -float(np.sum(wave.jumps)))  # closes the period
    times = np.append(wave.times - start, 0.0)
    coefficients = (np.exp(-1j * np.outer(omega, times)) @ jumps) / (1j * omega * length)
    response = np.atleast_2d(np.asarray(process.frequency_response(omega), dtype=complex))
    spectrum = np.zeros((response.shape[0], size // 2 + 1), dtype=complex)
    spectrum[:, 1:] = response * coefficients[None, :]
    spectrum[:, -1] = spectrum[:, -1].real
    grid = np.fft.irfft(spectrum, n=size, axis=1) * size
    grid = np.concatenate([grid, grid[:, :1]], axis=1)
    position = (wave.samples - start) / length * size
    below = np.clip(np.floor(position).astype(np.intp), 0, size - 1)
    weight = position - below
    return np.asarray(grid[:, below] * (1.0 - weight) + grid[:, below + 1] * weight)


_WAVE: list[Wave] = []
_PERIODIC = rf._evaluate  # noqa: SLF001 - the study swaps the shipped model's piece


def _wave_evaluate(
    model: rf.Model, points: Array, cycle: rf.MeasuredCycle, prior: Array,
    modes: tuple[int, ...] = (),
) -> Array:  # fmt: skip
    rows = np.exp(points)
    harmonics = rf._harmonics(model, rows, cycle.period_s, cycle.duty)  # noqa: SLF001
    shapes, betas, _ = rf._measures(rf._dense(harmonics, cycle.duty), cycle.duty)  # noqa: SLF001
    values = wave_response(model(rows), _WAVE[0])
    lags = rows[:, list(modes)] if modes else np.zeros((rows.shape[0], 0))
    return rf._sample_residuals(values, lags, shapes, betas, cycle, prior)  # noqa: SLF001


def _use(kind: str, segment: Any = None) -> None:
    _WAVE.clear()
    if kind == "wave":
        _WAVE.append(logged_wave(segment))
        rf._evaluate = _wave_evaluate  # noqa: SLF001
    else:
        rf._evaluate = _PERIODIC  # noqa: SLF001


def _truth_residual(spec: ev.SampleSpec, kind: str) -> float:
    conditions = replace(spec.inner_conditions, log_noise=0.0, loop_noise=0.0)
    segment = ev._fly_one(spec.inner, conditions, spec.inner_h, spec.inner_seed, ev.INNER_LOOP)  # noqa: SLF001
    if segment is None or segment.cycles.folded is None:
        return math.nan
    flown = as_flown(spec.inner, conditions.controller_hz)
    features = cycle_features(segment.last_cycle, segment.beta)
    cycle = rf.MeasuredCycle.from_features(features).with_folded(segment.cycles.folded)
    point = np.log(np.array([[flown.T_prop, flown.T1, flown.tau]]))
    _use(kind, segment)
    res = rf._evaluate(idm._model_inner, point, cycle, np.zeros_like(point), (0, 1))  # noqa: SLF001
    _use("periodic")
    n = cycle.samples[1].size if cycle.samples is not None else 0
    return float(np.sqrt(np.sum(res[0, :n] ** 2)))


def _margin_errors(spec: ev.SampleSpec) -> tuple[float, float]:
    import warnings

    warnings.simplefilter("ignore")
    np.seterr(all="ignore")
    models = ev._models(None)  # noqa: SLF001
    conditions = spec.inner_conditions
    segment = ev._fly_one(spec.inner, conditions, spec.inner_h, spec.inner_seed, ev.INNER_LOOP)  # noqa: SLF001
    if segment is None or segment.cycles.folded is None:
        return math.nan, math.nan
    flown = as_flown(spec.inner, conditions.controller_hz)
    out = []
    for kind in ("periodic", "wave"):
        _use(kind, segment)
        found = idm.identify_segment(segment, models, loop="roll", log_rate_hz=conditions.log_hz)
        actual = ev._true_margins(flown, found.tuning.gains)  # noqa: SLF001
        out.append(abs(found.tuning.margins.phase_margin_deg - actual.phase_margin_deg))
    _use("periodic")
    return out[0], out[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--processes", type=int, default=200)
    parser.add_argument("--clean", type=int, default=6)
    args = parser.parse_args()
    specs = ev.draw_samples("inner", max(args.processes, args.clean), ev.EVALUATION_SEED, -0.73)
    np.seterr(all="ignore")
    print("noise-free tests, folded residual of the true loop as flown (periodic / wave):")
    for spec in specs[: args.clean]:
        c = spec.inner_conditions
        print(f"  #{spec.index:<4d} controller {c.controller_hz:6.0f} Hz, log {c.log_hz:6.0f} Hz, "
              f"confirm {c.confirm_samples:2d}: {_truth_residual(spec, 'periodic'):.4f} / "
              f"{_truth_residual(spec, 'wave'):.4f}")  # fmt: skip
    with Pool(2) as pool:
        pairs = np.array(pool.map(_margin_errors, specs[: args.processes], chunksize=4))
    pairs = pairs[np.all(np.isfinite(pairs), axis=1)]
    for column, name in enumerate(("periodic (shipped)", "logged wave")):
        values = pairs[:, column]
        print(f"{name:20s} |dPM| median {np.median(values):.3f} deg, "
              f"95th {np.quantile(values, 0.95, method='inverted_cdf'):.3f} deg "
              f"({values.size} tests)")  # fmt: skip


if __name__ == "__main__":
    main()
