"""Study: the test's hold in the fitted delay, inner and lateral, at two controller rates.

``python benchmarks/test_hold_study.py [--processes N] [--noise F]``

The first ``N`` held-out lateral samples of ``dnnmrft evaluate`` (seed 9), their inner
and lateral tests flown with the drawn bias and guards but by a 250 Hz and a 1 kHz
controller, logged at the controller's rate, with log noise ``F`` (default none), each
identified with ``test_rate_hz`` the controller's. Per sample and rate it prints the
true and identified inner and outer delays; then, over the tests whose lateral fit error
is under 0.003, the median of identified less true outer delay per rate (in the package's
simulator the lateral process is driven by the inner output sampled and held: half a
period, docs/identification.md, "Refinement").
"""

from __future__ import annotations

import argparse
from dataclasses import replace

import numpy as np

from dnnmrft_cli.identification.identify import IdentificationModels, identify_segment
from dnnmrft_cli.plant.cascade import LateralCascade
from dnnmrft_cli.training import evaluation as ev
from dnnmrft_cli.training import evaluation_samples as es

RATES_HZ = (250.0, 1000.0)
CLEAN_FIT = 0.003


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--processes", type=int, default=24)
    parser.add_argument("--noise", type=float, default=0.0)
    args = parser.parse_args()
    models = IdentificationModels.load()
    specs = es.draw_samples("lateral", args.processes, ev.EVALUATION_SEED, ev.NORMALISING_BETA)
    gaps: dict[float, list[float]] = {rate: [] for rate in RATES_HZ}
    np.seterr(all="ignore")
    for spec in specs:
        outer = es.true_outer(spec)
        assert spec.outer_conditions is not None  # noqa: S101
        for rate in RATES_HZ:
            inner_c, outer_c = (
                replace(c, controller_hz=rate, log_hz=rate, loop_noise=0.0, log_noise=args.noise)
                for c in (spec.inner_conditions, spec.outer_conditions)
            )
            segment = es._fly_one(spec.inner, inner_c, spec.inner_h, spec.inner_seed, "roll")  # noqa: SLF001
            if segment is None:
                continue
            inner = identify_segment(segment, models, loop="roll", log_rate_hz=rate,
                                     test_rate_hz=rate)  # fmt: skip
            group = models.lateral_table.group(inner.class_id)
            cascade = LateralCascade(spec.inner, inner.tuning.gains, outer)
            flown = replace(outer_c, beta=group.beta)
            lateral_segment = es._fly_one(cascade, flown, spec.outer_h, spec.outer_seed, "y")  # noqa: SLF001
            if lateral_segment is None:
                continue
            lateral = identify_segment(lateral_segment, models, loop="y", inner=inner,
                                       log_rate_hz=rate, test_rate_hz=rate)  # fmt: skip
            gap = float(lateral.process.tau) - float(outer.tau)
            if lateral.fit_error < CLEAN_FIT:
                gaps[rate].append(gap)
            print(
                f"{spec.index:3d} {rate:5.0f} Hz  inner tau {1e3 * float(spec.inner.tau):7.3f}"
                f" identified {1e3 * float(inner.process.tau):7.3f} ms  outer tau"
                f" {1e3 * float(outer.tau):7.3f} identified {1e3 * float(lateral.process.tau):7.3f}"
                f" ms  lateral fit error {lateral.fit_error:.4f}"
            )
    for rate, values in gaps.items():
        median = float(np.median(values)) if values else float("nan")
        print(
            f"{rate:5.0f} Hz: identified less true outer delay, median {1e3 * median:+.2f} ms"
            f" over {len(values)} tests with fit error < {CLEAN_FIT} (half a period:"
            f" {0.5e3 / rate:.2f} ms)"
        )


if __name__ == "__main__":
    main()
