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

**The test's own floor**: per test, the models the test cannot reject around the truth
(the same :class:`~dnnmrft_cli.plant.model_set.ModelSet` machinery as ``identify``'s,
centred on the true loop as flown: its Jacobian and noise on the true loop's best fit,
the calibration of :data:`~dnnmrft_cli.identification.uncertainty.CALIBRATION`), and the
spread of the gain margin of the identified gains over them: the larger of ``upper - GM``
and ``GM - lower`` over ``GM`` (one-sided 95 % bounds). ``|dGM|/GM`` is printed beside it:
no identification from the test can promise a gain-margin error below its floor.
"""

from __future__ import annotations

import argparse
import math
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, replace

import numpy as np

from dnnmrft_cli.errors import DnnMrftError
from dnnmrft_cli.identification.domains import INNER_BOX
from dnnmrft_cli.identification.features import cycle_features
from dnnmrft_cli.identification.identify import MODES, _model_inner, _pair_beta
from dnnmrft_cli.identification.refinement import (
    MeasuredCycle,
    fit_error,
    with_placed_switches,
)
from dnnmrft_cli.identification.uncertainty import model_set, timing_spread
from dnnmrft_cli.mrft.segments import MrftSegment
from dnnmrft_cli.plant.controller import PidGains
from dnnmrft_cli.plant.model_set import whitened_bound
from dnnmrft_cli.plant.models import InnerProcess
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
    #: The test's own floor of ``|dGM|/GM`` (module docstring; NaN: no set).
    gm_floor: float = math.nan


def _true_cycles(segment: MrftSegment, point: np.ndarray) -> list[tuple[float, MeasuredCycle, int]]:
    """The true loop's fit error, cycle and placed switches for each of the three responses."""
    modes = MODES["inner"]
    folded = segment.cycles.folded
    assert segment.last_cycle is not None  # noqa: S101
    assert folded is not None  # noqa: S101
    base = MeasuredCycle.from_features(
        cycle_features(segment.last_cycle, segment.beta), beta=_pair_beta(segment)
    )
    periodic = base.with_folded(folded)
    out = [(fit_error(_model_inner, periodic, point, modes), periodic, 0)]
    logged = base.with_logged_wave(folded)
    if logged is not None:
        out.append((fit_error(_model_inner, logged, point, modes), logged, 0))
        placed = with_placed_switches(_model_inner, logged, point, modes)
        free = 0 if placed.wave is None else int(np.count_nonzero(placed.wave.slack > 0))
        out.append((fit_error(_model_inner, placed, point, modes), placed, free))
    return out


def _true_fit(segment: MrftSegment, point: np.ndarray) -> float:
    """The true loop's best fit error over the refinement's three responses."""
    return min(e for e, _, _ in _true_cycles(segment, point))


def gm_floor(
    segment: MrftSegment, true: InnerProcess, hold_s: float, gains: PidGains, timing_s: float
) -> float:
    """The test's own floor of ``|dGM|/GM`` for ``gains`` (module docstring)."""
    from model_set_coverage import CONFIDENCE, gain_margin

    flown = replace(true, tau=float(true.tau) + hold_s)
    point = np.array([flown.T_prop, flown.T1, flown.tau])
    _, cycle, free = min(_true_cycles(segment, point), key=lambda item: item[0])
    around, _ = model_set(
        _model_inner, cycle, point, MODES["inner"], free, true, INNER_BOX, timing_s
    )
    if around is None:
        return math.nan

    def g(u: np.ndarray) -> float:
        process = around.process_at(u)
        assert isinstance(process, InnerProcess)  # noqa: S101
        return gain_margin(replace(process, tau=min(float(process.tau) + hold_s, 1.0)), gains)

    gm = gain_margin(flown, gains)
    low, high = whitened_bound(g, around.dimension, around.radius(CONFIDENCE))
    return max(high - gm, gm - low) / gm


def _row(spec: es.SampleSpec) -> Row | None:
    from dnnmrft_cli.identification.identify import identify_segment

    with np.errstate(all="ignore"):
        c = spec.inner_conditions
        segment = es._fly_one(spec.inner, c, spec.inner_h, spec.inner_seed, ev.INNER_LOOP)  # noqa: SLF001
        if segment is None or segment.cycles.folded is None:
            return None
        models = er._models(None)  # noqa: SLF001
        try:
            found = identify_segment(
                segment, models, loop=ev.INNER_LOOP, log_rate_hz=c.log_hz,
                test_rate_hz=c.controller_hz,
            )  # fmt: skip
        except DnnMrftError:
            return None
        flown = as_flown(spec.inner, c.controller_hz)
        point = np.array([flown.T_prop, flown.T1, flown.tau])
        actual = es._true_margins(flown, found.tuning.gains)  # noqa: SLF001
        pm, gm = es.margin_errors(found.tuning.margins, actual)
        ticks = c.controller_hz / c.log_hz
        timing = timing_spread(c.log_hz, c.controller_hz)
        floor = gm_floor(segment, spec.inner, found.test_hold_s, found.tuning.gains, timing)
        return Row(c.log_hz, ticks, found.fit_error, _true_fit(segment, point), pm, gm, floor)


def _p95(values: np.ndarray) -> float:
    return ev.order_statistic(values, 0.95) if values.size else math.nan


def _summary(name: str, rows: list[Row], total: int) -> str:
    pm = np.array([r.pm_error_deg for r in rows])
    gm = np.array([r.gm_error for r in rows])
    if not rows:
        return f"{name:28s}    0"
    floor = np.array([r.gm_floor for r in rows])
    floor = floor[np.isfinite(floor)]
    miss_pm = float(np.count_nonzero(pm > ev.TARGETS.phase_margin_error_p95_deg)) / total
    miss_gm = float(np.count_nonzero(gm > ev.TARGETS.gain_margin_error_p95)) / total
    return (
        f"{name:28s} {len(rows):4d}  |dPM| median {np.median(pm):5.2f} 95th {_p95(pm):5.2f} deg"
        f"  |dGM|/GM median {100 * np.median(gm):6.1f} 95th {100 * _p95(gm):7.1f} %"
        f" (the test's floor median {100 * np.median(floor):6.1f} 95th {100 * _p95(floor):7.1f} %)"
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
