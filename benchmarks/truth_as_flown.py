"""Study: the evaluation's old truth (half a sample of delay) against the sampled loop.

``python benchmarks/truth_as_flown.py [--processes N]``

For the first ``N`` held-out inner processes of ``dnnmrft evaluate`` (each with its drawn
controller: the inner test's rate, even samples a measured derivative, odd ones a
backward difference), the optimal gains for that controller are scored twice: on the
true process flown by the controller (the evaluation's truth) and on the continuous
loop with half a controller sample of extra delay (``flights.as_flown``, the truth of
earlier versions). It prints, per derivative form, the median and largest relative
gain-margin gap and phase-margin gap [deg]. Seconds on 2 cores for the default 40.
"""

from __future__ import annotations

import argparse

import numpy as np

from dnnmrft_cli.training.evaluation import EVALUATION_SEED, NORMALISING_BETA
from dnnmrft_cli.training.evaluation_samples import draw_samples
from dnnmrft_cli.training.evaluation_truth import FlownLoop
from dnnmrft_cli.training.flights import as_flown
from dnnmrft_cli.tuning.results import tune


def main() -> None:
    """Print the table (module docstring)."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--processes", type=int, default=40)
    args = parser.parse_args()
    rows: dict[str, list[tuple[float, float]]] = {"measured": [], "difference": []}
    for spec in draw_samples("inner", args.processes, EVALUATION_SEED, NORMALISING_BETA):
        controller = spec.inner_controller
        rate = controller.rate_hz
        assert rate is not None  # noqa: S101 - the evaluation draws a rate
        gains = tune("roll", spec.inner, controller=controller).gains
        truth = FlownLoop(spec.inner, controller).margins(gains)
        old = FlownLoop(as_flown(spec.inner, rate)).margins(gains)
        rows[controller.derivative].append(
            (
                abs(old.gain_margin / truth.gain_margin - 1.0),
                abs(old.phase_margin_deg - truth.phase_margin_deg),
            )
        )
    print("| derivative | processes | GM gap median / max | PM gap median / max [deg] |")
    print("|---|---|---|---|")
    for form, values in rows.items():
        v = np.array(values)
        print(
            f"| {form} | {len(v)} | {np.median(v[:, 0]):.1%} / {np.max(v[:, 0]):.1%} |"
            f" {np.median(v[:, 1]):.2f} / {np.max(v[:, 1]):.2f} |"
        )


if __name__ == "__main__":
    main()
