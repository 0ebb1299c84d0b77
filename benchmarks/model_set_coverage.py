"""Study: do the identified model sets' gain-margin bounds hold on the truth?

``python benchmarks/model_set_coverage.py [--processes N] [--workers W] [--seed S]
[--factors 1,1.5,2,...]``

For the first ``N`` held-out inner tests of ``dnnmrft evaluate`` (noise, bias, rates and
guards as drawn there: the simulator's white noise), each identified with the rate of
the controller that flew it, the one-sided 95 % lower bound of the gain margin of the
tuned gains over the identified :class:`~dnnmrft_cli.plant.model_set.ModelSet`
(:func:`~dnnmrft_cli.plant.model_set.whitened_bound` of the margin over the ball of
radius ``factor * Phi^-1(0.95)``), against the true gain margin of the same gains. The
margins are those of ``tuning.margins.stability_margins`` on the continuous loop as the
test's controller flies it (the process with the test's hold as delay), the model's and
the truth's alike. Per calibration factor it prints the coverage (the fraction of tests
whose true margin is at least the bound: the target is 93-98 %) and the median of
lower bound / true margin (the target is at least 0.6), overall and per log rate; the
factor of :data:`dnnmrft_cli.identification.uncertainty.CALIBRATION` is marked.
"""

from __future__ import annotations

import argparse
import json
import math
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from statistics import NormalDist

import numpy as np

from dnnmrft_cli.errors import DnnMrftError
from dnnmrft_cli.identification import uncertainty
from dnnmrft_cli.identification.uncertainty import CALIBRATION
from dnnmrft_cli.plant.controller import PidGains
from dnnmrft_cli.plant.model_set import ModelSet, whitened_bound
from dnnmrft_cli.plant.models import InnerProcess
from dnnmrft_cli.training import evaluation as ev
from dnnmrft_cli.training import evaluation_run as er
from dnnmrft_cli.training import evaluation_samples as es
from dnnmrft_cli.training.flights import as_flown

CONFIDENCE = 0.95
FACTORS = (1.0, 1.5, 2.0, 2.5, 3.0, 4.0)


@dataclass(frozen=True)
class Row:
    """One test: its rates, the true and point gain margins, a lower bound per factor."""

    index: int
    log_hz: float
    controller_hz: float
    true_gm: float
    point_gm: float
    lower: tuple[float, ...]


def gain_margin(process: InnerProcess, gains: PidGains) -> float:
    """The gain margin of ``gains`` on ``process`` (an unstable loop: at most 1)."""
    from dnnmrft_cli.tuning.loop import GriddedLoop
    from dnnmrft_cli.tuning.margins import stability_margins

    with np.errstate(all="ignore"):
        margins = stability_margins(GriddedLoop(process), gains)
    gm = float(margins.gain_margin)
    if margins.stable:
        return gm
    return min(gm, 1.0) if math.isfinite(gm) else 0.0


def bounds(
    model_set: ModelSet, hold_s: float, gains: PidGains, factors: tuple[float, ...]
) -> tuple[float, ...]:
    """The lower bound of the gain margin over the set, per calibration factor."""

    def g(u: np.ndarray) -> float:
        process = model_set.process_at(u)
        assert isinstance(process, InnerProcess)  # noqa: S101
        return gain_margin(replace(process, tau=min(float(process.tau) + hold_s, 1.0)), gains)

    radius = NormalDist().inv_cdf(CONFIDENCE)
    return tuple(whitened_bound(g, model_set.dimension, f * radius)[0] for f in factors)


def _row(job: tuple[es.SampleSpec, tuple[float, ...]]) -> Row | None:
    from dnnmrft_cli.identification.identify import identify_segment

    spec, factors = job
    c = spec.inner_conditions
    with np.errstate(all="ignore"):
        segment = es._fly_one(spec.inner, c, spec.inner_h, spec.inner_seed, ev.INNER_LOOP)  # noqa: SLF001
        if segment is None:
            return None
        try:
            found = identify_segment(
                segment, er._models(None), loop=ev.INNER_LOOP, log_rate_hz=c.log_hz,  # noqa: SLF001
                test_rate_hz=c.controller_hz,
            )  # fmt: skip
        except DnnMrftError:
            return None
    if found.uncertainty is None:
        return None
    gains = found.tuning.gains
    true_gm = gain_margin(as_flown(spec.inner, c.controller_hz), gains)
    point = found.as_tested()
    assert isinstance(point, InnerProcess)  # noqa: S101
    lower = bounds(found.uncertainty, found.test_hold_s, gains, factors)
    return Row(spec.index, c.log_hz, c.controller_hz, true_gm, gain_margin(point, gains), lower)


def _set_weight(weight: float) -> None:
    uncertainty.TIMING_WEIGHT = weight


def summary(rows: list[Row], factors: tuple[float, ...], name: str) -> list[str]:
    """Coverage and median bound / truth per factor, for ``rows``."""
    true = np.array([r.true_gm for r in rows])
    lines = []
    for i, factor in enumerate(factors):
        lower = np.array([r.lower[i] for r in rows])
        held = float(np.mean(true >= lower)) if rows else math.nan
        ratio = float(np.median(lower / true)) if rows else math.nan
        mark = " <- CALIBRATION" if math.isclose(factor, CALIBRATION["inner"]) else ""
        lines.append(
            f"{name:>10s} {len(rows):4d} tests  factor {factor:4.2f}: bound holds in"
            f" {100 * held:5.1f} %, median lower bound / true GM {ratio:5.3f}{mark}"
        )
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--processes", type=int, default=200)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--seed", type=int, default=ev.EVALUATION_SEED)
    parser.add_argument("--factors", default=",".join(f"{f:g}" for f in FACTORS))
    parser.add_argument("--rows", help="write every test's row to this JSON file")
    parser.add_argument("--timing-weight", type=float, default=uncertainty.TIMING_WEIGHT)
    args = parser.parse_args()
    factors = tuple(sorted({float(f) for f in args.factors.split(",")} | {CALIBRATION["inner"]}))
    specs = es.draw_samples("inner", args.processes, args.seed, ev.NORMALISING_BETA)
    jobs = [(spec, factors) for spec in specs]
    with ProcessPoolExecutor(
        args.workers, initializer=_set_weight, initargs=(args.timing_weight,)
    ) as pool:
        rows = [r for r in pool.map(_row, jobs) if r is not None]
    if args.rows:
        Path(args.rows).write_text(json.dumps([asdict(r) for r in rows]))
    point = float(np.median([r.point_gm / r.true_gm for r in rows]))
    print(f"{len(rows)} of {len(specs)} inner tests with a model set (seed {args.seed});"
          f" point GM / true GM median {point:.3f}")  # fmt: skip
    for line in summary(rows, factors, "all"):
        print(line)
    for rate in sorted({r.log_hz for r in rows}):
        for line in summary([r for r in rows if r.log_hz == rate], factors, f"{rate:g} Hz"):
            print(line)


if __name__ == "__main__":
    main()
