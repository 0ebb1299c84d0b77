"""Study: how well each response of the refinement explains a noise-free test of the truth.

``python benchmarks/refinement_wave_study.py [--processes N]``

For the first ``N`` held-out inner tests of ``dnnmrft evaluate`` flown without noise,
the folded-sample fit error (RMS residual, fraction of the amplitude) of the *true* loop
as flown under the three responses the refinement compares
(:mod:`dnnmrft_cli.identification.wave_response`): the periodic response to the mean
wave, the response to the logged wave, and the same with the switches placed within
their sample intervals for the true loop. Where the log runs at the controller's rate
the logged wave is exact; where it is slower, only placing the switches makes it so.
"""

from __future__ import annotations

import argparse
from dataclasses import replace

import numpy as np

from dnnmrft_cli.identification.features import cycle_features
from dnnmrft_cli.identification.identify import _model_inner, _pair_beta
from dnnmrft_cli.identification.refinement import (
    MeasuredCycle,
    fit_error,
    with_placed_switches,
)
from dnnmrft_cli.training import evaluation as ev
from dnnmrft_cli.training import evaluation_samples as es
from dnnmrft_cli.training.flights import as_flown

MODES = (0, 1)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--processes", type=int, default=12)
    args = parser.parse_args()
    np.seterr(all="ignore")
    specs = es.draw_samples("inner", args.processes, ev.EVALUATION_SEED, -0.73)
    print("test  controller   log  confirm  bias   periodic  logged  placed")
    for spec in specs:
        c = replace(spec.inner_conditions, log_noise=0.0, loop_noise=0.0)
        segment = es._fly_one(spec.inner, c, spec.inner_h, spec.inner_seed, ev.INNER_LOOP)  # noqa: SLF001
        if segment is None or segment.cycles.folded is None or segment.last_cycle is None:
            continue
        folded = segment.cycles.folded
        base = MeasuredCycle.from_features(
            cycle_features(segment.last_cycle, segment.beta), beta=_pair_beta(segment)
        )
        flown = as_flown(spec.inner, c.controller_hz)
        point = np.array([flown.T_prop, flown.T1, flown.tau])
        periodic = fit_error(_model_inner, base.with_folded(folded), point, MODES)
        logged_cycle = base.with_logged_wave(folded)
        if logged_cycle is None:
            continue
        logged = fit_error(_model_inner, logged_cycle, point, MODES)
        placed_cycle = with_placed_switches(_model_inner, logged_cycle, point, MODES)
        placed = fit_error(_model_inner, placed_cycle, point, MODES)
        print(f"#{spec.index:<4d} {c.controller_hz:7.0f} Hz {c.log_hz:5.0f} {c.confirm_samples:5d}"
              f"   {c.bias:+.2f}   {periodic:.4f}  {logged:.4f}  {placed:.4f}")  # fmt: skip


if __name__ == "__main__":
    main()
