"""Study: do the identified model sets' gain-margin bounds hold on the truth?

``python benchmarks/model_set_coverage.py [--processes N] [--workers W] [--seed S]
[--factors 1,1.5,2,...] [--loop inner|lateral]``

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

``--loop lateral`` does the same for the lateral (y) loop of the held-out cascades: the
inner test identified, the lateral test flown on the true inner process closed by the
gains tuned from it, identified with that inner identification; the outer gains' gain
margin over the lateral set, seen through the identified inner process as its test
flew it, against the true cascade as flown (``flights.as_flown``).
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
from dnnmrft_cli.plant.cascade import LateralCascade
from dnnmrft_cli.plant.controller import PidGains
from dnnmrft_cli.plant.model_set import ModelSet, whitened_bound
from dnnmrft_cli.plant.models import InnerProcess, LateralProcess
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


def gain_margin(process: InnerProcess | LateralCascade, gains: PidGains) -> float:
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
    model_set: ModelSet,
    hold_s: float,
    gains: PidGains,
    factors: tuple[float, ...],
    inner: tuple[InnerProcess, PidGains] | None = None,
) -> tuple[float, ...]:
    """The lower bound of the gain margin over the set, per calibration factor.

    A lateral set's models are seen through ``inner`` (the inner process as flown and
    its gains).
    """

    def g(u: np.ndarray) -> float:
        process = model_set.process_at(u)
        if inner is not None:
            assert isinstance(process, LateralProcess)  # noqa: S101
            return gain_margin(LateralCascade(inner[0], inner[1], process), gains)
        assert isinstance(process, InnerProcess)  # noqa: S101
        return gain_margin(replace(process, tau=min(float(process.tau) + hold_s, 1.0)), gains)

    radius = NormalDist().inv_cdf(CONFIDENCE)
    return tuple(whitened_bound(g, model_set.dimension, f * radius)[0] for f in factors)


def _lateral_row(spec: es.SampleSpec, factors: tuple[float, ...]) -> Row | None:
    """A lateral sample: the inner test identified, the lateral test flown with its gains."""
    from dnnmrft_cli.identification.identify import identify_segment

    c, lc = spec.inner_conditions, spec.outer_conditions
    assert lc is not None  # noqa: S101
    models = er._models(None)  # noqa: SLF001
    with np.errstate(all="ignore"):
        segment = es._fly_one(spec.inner, c, spec.inner_h, spec.inner_seed, ev.INNER_LOOP)  # noqa: SLF001
        if segment is None:
            return None
        try:
            inner = identify_segment(segment, models, loop=ev.INNER_LOOP, log_rate_hz=c.log_hz,
                                     test_rate_hz=c.controller_hz)  # fmt: skip
            outer = es.true_outer(spec)
            cascade = LateralCascade(spec.inner, inner.tuning.gains, outer)
            beta = models.lateral_table.group(inner.class_id).beta
            flown = replace(lc, beta=beta)
            lateral_segment = es._fly_one(cascade, flown, spec.outer_h, spec.outer_seed, "y")  # noqa: SLF001
            if lateral_segment is None:
                return None
            found = identify_segment(
                lateral_segment, models, loop="y", inner=inner, log_rate_hz=lc.log_hz,
                test_rate_hz=lc.controller_hz,
            )  # fmt: skip
        except DnnMrftError:
            return None
    if found.uncertainty is None or not isinstance(found.process, LateralProcess):
        return None
    gains = found.tuning.gains
    as_tested = inner.as_tested()
    assert isinstance(as_tested, InnerProcess)  # noqa: S101
    true_gm = gain_margin(as_flown(cascade, lc.controller_hz), gains)
    point = gain_margin(LateralCascade(as_tested, inner.tuning.gains, found.process), gains)
    lower = bounds(found.uncertainty, 0.0, gains, factors, (as_tested, inner.tuning.gains))
    return Row(spec.index, lc.log_hz, lc.controller_hz, true_gm, point, lower)


def _row(job: tuple[es.SampleSpec, tuple[float, ...]]) -> Row | None:
    from dnnmrft_cli.identification.identify import identify_segment

    spec, factors = job
    if spec.outer is not None:
        return _lateral_row(spec, factors)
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


def summary(
    rows: list[Row], factors: tuple[float, ...], name: str, domain: str = "inner"
) -> list[str]:
    """Coverage and median bound / truth per factor, for ``rows``."""
    true = np.array([r.true_gm for r in rows])
    lines = []
    for i, factor in enumerate(factors):
        lower = np.array([r.lower[i] for r in rows])
        held = float(np.mean(true >= lower)) if rows else math.nan
        ratio = float(np.median(lower / true)) if rows else math.nan
        mark = " <- CALIBRATION" if math.isclose(factor, CALIBRATION[domain]) else ""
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
    parser.add_argument("--loop", choices=("inner", "lateral"), default="inner")
    args = parser.parse_args()
    factors = tuple(sorted({float(f) for f in args.factors.split(",")} | {CALIBRATION[args.loop]}))
    specs = es.draw_samples(args.loop, args.processes, args.seed, ev.NORMALISING_BETA)
    jobs = [(spec, factors) for spec in specs]
    with ProcessPoolExecutor(
        args.workers, initializer=_set_weight, initargs=(args.timing_weight,)
    ) as pool:
        rows = [r for r in pool.map(_row, jobs) if r is not None]
    if args.rows:
        Path(args.rows).write_text(json.dumps([asdict(r) for r in rows]))
    point = float(np.median([r.point_gm / r.true_gm for r in rows]))
    print(f"{len(rows)} of {len(specs)} {args.loop} tests with a model set (seed {args.seed});"
          f" point GM / true GM median {point:.3f}")  # fmt: skip
    for line in summary(rows, factors, "all", args.loop):
        print(line)
    for rate in sorted({r.log_hz for r in rows}):
        chosen = [r for r in rows if r.log_hz == rate]
        for line in summary(chosen, factors, f"{rate:g} Hz", args.loop):
            print(line)


if __name__ == "__main__":
    main()
