"""Study: do the held-out tests tell the identified loop from the true one?

``python benchmarks/identifiability.py [--processes N] [--workers W] [--noise-free]``

For the first ``N`` held-out inner tests of ``dnnmrft evaluate`` (noise, bias, rates and
guards as drawn there), the fit error (RMS residual, fraction of the amplitude) of the
identified model, as ``identify`` chose it, beside the fit error of the *true* loop as
flown on the same test (the best of the refinement's three responses: the periodic
response, the logged wave, the logged wave with the switches placed for the true loop).

* Where the truth fits better (by more than ``--margin``, default 1 %), the search
  missed a better model: work on the refinement can close that gap.
* Where it does not, the identified model explains the test as well as the truth does,
  and no fit to this test can prefer the truth. The margin errors left there are what
  the test itself leaves undetermined: if more than 5 % of all tests miss a target
  this way, a 95th percentile at that target is out of reach of any identification
  from these tests.

It prints the split, the margin errors on each side, and the same per log rate.
"""

from __future__ import annotations

import argparse
import math
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass

import numpy as np

from dnnmrft_cli.errors import DnnMrftError
from dnnmrft_cli.identification.features import cycle_features
from dnnmrft_cli.identification.identify import MODES, _model_inner, _pair_beta
from dnnmrft_cli.identification.refinement import (
    MeasuredCycle,
    fit_error,
    with_placed_switches,
)
from dnnmrft_cli.mrft.segments import MrftSegment
from dnnmrft_cli.training import evaluation as ev
from dnnmrft_cli.training import evaluation_run as er
from dnnmrft_cli.training import evaluation_samples as es
from dnnmrft_cli.training.flights import as_flown


@dataclass(frozen=True)
class Row:
    """One test: its log rate, the two fit errors and the margin errors."""

    log_hz: float
    #: Controller ticks per log sample (1: the log runs at the controller's rate).
    ticks_per_sample: float
    identified_fit: float
    true_fit: float
    pm_error_deg: float
    gm_error: float


def _true_fit(segment: MrftSegment, point: np.ndarray) -> float:
    """The true loop's best fit error over the refinement's three responses."""
    modes = MODES["inner"]
    folded = segment.cycles.folded
    assert segment.last_cycle is not None  # noqa: S101
    assert folded is not None  # noqa: S101
    base = MeasuredCycle.from_features(
        cycle_features(segment.last_cycle, segment.beta), beta=_pair_beta(segment)
    )
    errors = [fit_error(_model_inner, base.with_folded(folded), point, modes)]
    logged = base.with_logged_wave(folded)
    if logged is not None:
        errors.append(fit_error(_model_inner, logged, point, modes))
        placed = with_placed_switches(_model_inner, logged, point, modes)
        errors.append(fit_error(_model_inner, placed, point, modes))
    return min(errors)


def _row(spec: es.SampleSpec) -> Row | None:
    from dnnmrft_cli.identification.identify import identify_segment

    with np.errstate(all="ignore"):
        c = spec.inner_conditions
        segment = es._fly_one(spec.inner, c, spec.inner_h, spec.inner_seed, ev.INNER_LOOP)  # noqa: SLF001
        if segment is None or segment.cycles.folded is None:
            return None
        models = er._models(None)  # noqa: SLF001
        try:
            found = identify_segment(segment, models, loop=ev.INNER_LOOP, log_rate_hz=c.log_hz)
        except DnnMrftError:
            return None
        flown = as_flown(spec.inner, c.controller_hz)
        point = np.array([flown.T_prop, flown.T1, flown.tau])
        actual = es._true_margins(flown, found.tuning.gains)  # noqa: SLF001
        pm, gm = es.margin_errors(found.tuning.margins, actual)
        ticks = c.controller_hz / c.log_hz
        return Row(c.log_hz, ticks, found.fit_error, _true_fit(segment, point), pm, gm)


def _p95(values: np.ndarray) -> float:
    return ev.order_statistic(values, 0.95) if values.size else math.nan


def _summary(name: str, rows: list[Row], total: int) -> str:
    pm = np.array([r.pm_error_deg for r in rows])
    gm = np.array([r.gm_error for r in rows])
    if not rows:
        return f"{name:28s}    0"
    miss_pm = float(np.count_nonzero(pm > ev.TARGETS.phase_margin_error_p95_deg)) / total
    miss_gm = float(np.count_nonzero(gm > ev.TARGETS.gain_margin_error_p95)) / total
    return (
        f"{name:28s} {len(rows):4d}  |dPM| median {np.median(pm):5.2f} 95th {_p95(pm):5.2f} deg"
        f"  |dGM|/GM median {100 * np.median(gm):6.1f} 95th {100 * _p95(gm):7.1f} %"
        f"  beyond target, of all tests: PM {100 * miss_pm:4.1f} %  GM {100 * miss_gm:4.1f} %"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--processes", type=int, default=200)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--margin", type=float, default=0.01)
    parser.add_argument("--noise-free", action="store_true")
    args = parser.parse_args()
    specs = es.draw_samples("inner", args.processes, ev.EVALUATION_SEED, ev.NORMALISING_BETA)
    if args.noise_free:
        specs = [es.without_noise(s) for s in specs]
    with ProcessPoolExecutor(args.workers) as pool:
        rows = [r for r in pool.map(_row, specs) if r is not None]
    total = len(rows)
    missed = [r for r in rows if r.true_fit < (1.0 - args.margin) * r.identified_fit]
    tied = [r for r in rows if r.true_fit >= (1.0 - args.margin) * r.identified_fit]
    print(f"{total} inner tests identified ({'noise-free' if args.noise_free else 'with noise'});"
          f" the truth fits better by more than {100 * args.margin:.0f} %"
          f" in {len(missed)} ({100 * len(missed) / max(total, 1):.1f} %)")  # fmt: skip
    print(_summary("all", rows, total))
    print(_summary("truth fits better (search)", missed, total))
    print(_summary("truth no better (the test)", tied, total))
    ratios = sorted({r.ticks_per_sample for r in rows})
    split = ", ".join(
        f"{ratio:g}: {sum(r.ticks_per_sample == ratio for r in missed)}" for ratio in ratios
    )
    print(f"the search's misses by controller ticks per log sample: {split}")
    print("per log rate, tests where the truth fits no better:")
    for rate in sorted({r.log_hz for r in rows}):
        print(_summary(f"  {rate:6.0f} Hz", [r for r in tied if r.log_hz == rate], total))


if __name__ == "__main__":
    main()
