"""DNN-MRFT identification against the non-parametric baseline, in one run.

``python benchmarks/identification.py [--loop inner|lateral|both] [--processes N]
[--seed S] [--models DIR] [--workers W] [--by-log-rate] [--noise-free] [--check]`` runs
:func:`dnnmrft_cli.training.evaluation.evaluate` on N held-out random processes
(default 200; ``--processes 1000`` for the issue's figure) and prints each figure for
DNN-MRFT beside the baseline's (MRFT + describing function + fixed rule), the issue's
target with PASS/FAIL, whether DNN-MRFT beats the baseline, and the ratio of the wall
time of identification (network, refinement, tuning) over the baseline's (describing
function and rule), both measured on the same samples in this run. ``--by-log-rate``
adds DNN-MRFT's J, ``|dPM|`` and ``|dGM|/GM`` per log rate. ``--noise-free`` flies the
same tests without their noise (bias, rates and guards kept): the method's own error.
``--check`` exits 1 on a FAIL.
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import subprocess
import sys
from pathlib import Path

from dnnmrft_cli.training.evaluation import EVALUATION_SEED, Evaluation, figures_by_log_rate
from dnnmrft_cli.training.evaluation_run import evaluate


def _machine() -> str:
    try:
        text = subprocess.run(["lscpu"], capture_output=True, text=True, check=False).stdout  # noqa: S607
        name = next(
            line.split(":", 1)[1].strip() for line in text.splitlines() if "Model name" in line
        )
    except (OSError, StopIteration):
        name = platform.processor() or "unknown"
    return f"{name}, {os.cpu_count()} cores, load {os.getloadavg()[0]:.2f}"


def _value(value: float | None) -> str:
    if value is None or math.isnan(value):
        return "n/a"
    return f"{value:.4g}"


def _print(result: Evaluation) -> bool:
    """Print one domain's figures; whether every target passed."""
    d, b = result.dnnmrft, result.baseline
    print(
        f"\n{result.domain}: {result.read_back} of {result.processes} tests read back "
        f"(seed {result.seed}, models {result.models}); J = inf: no gains (DNN-MRFT "
        f"{d.refused}, baseline {b.refused}), unstable (DNN-MRFT {d.unstable}, baseline "
        f"{b.unstable}); DNN-MRFT in domain {_value(result.in_domain_fraction)}"
    )
    di, bi = result.dnnmrft_in_domain, result.baseline_in_domain
    print(
        f"on the {di.samples} samples in domain: J median {_value(di.j_median)} / "
        f"{_value(bi.j_median)}, 95th {_value(di.j_p95)} / {_value(bi.j_p95)}, worst "
        f"{_value(di.j_worst)} / {_value(bi.j_worst)}, |G| error median "
        f"{_value(di.magnitude_error_median)} / {_value(bi.magnitude_error_median)}, "
        f"|dPM| 95th {_value(di.phase_margin_error_p95_deg)} / "
        f"{_value(bi.phase_margin_error_p95_deg)} (DNN-MRFT / baseline)"
    )
    print(f"{'figure':38s} {'DNN-MRFT':>10s} {'baseline':>10s} {'target':>8s}  result  beats")
    ok = True
    for check in result.checks():
        verdict = "" if check.passed is None else ("PASS" if check.passed else "FAIL")
        ok = ok and check.passed is not False
        beats = "" if check.beats_baseline is None else ("yes" if check.beats_baseline else "no")
        target = "" if check.target is None else f"<= {check.target:g}"
        print(
            f"{check.figure:38s} {_value(check.value):>10s} {_value(check.baseline):>10s} "
            f"{target:>8s}  {verdict:6s}  {beats}"
        )
    print(
        f"wall time, identification / baseline: {result.time_ratio:.4g} (sums over the "
        f"samples, compilation included), {result.median_time_ratio:.4g} (medians per "
        f"sample: {result.identify_median_s * 1e3:.4g} ms / "
        f"{result.baseline_median_s * 1e6:.4g} us)"
    )
    return ok


def _print_by_rate(result: Evaluation) -> None:
    header = ("log rate", "samples", "J median", "J 95th", "|dPM| median", "|dPM| 95th",
              "|dGM|/GM median", "95th")  # fmt: skip
    widths = (9, 7, 9, 8, 12, 10, 15, 6)
    print(" ".join(f"{h:>{w}s}" for h, w in zip(header, widths, strict=True)))
    for rate, f in figures_by_log_rate(result, "dnnmrft"):
        print(
            f"{rate:7.0f}Hz {f.samples:7d} {_value(f.j_median):>9s} {_value(f.j_p95):>8s} "
            f"{_value(f.phase_margin_error_median_deg):>12s} "
            f"{_value(f.phase_margin_error_p95_deg):>10s} "
            f"{_value(f.gain_margin_error_median):>15s} {_value(f.gain_margin_error_p95):>6s}"
        )


def main() -> int:
    """Run the benchmark (module docstring)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--loop", choices=("inner", "lateral", "both"), default="both")
    parser.add_argument("--processes", type=int, default=200)
    parser.add_argument("--seed", type=int, default=EVALUATION_SEED)
    parser.add_argument("--models", type=Path, default=None)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--by-log-rate", action="store_true")
    parser.add_argument("--noise-free", action="store_true")
    parser.add_argument("--check", action="store_true")
    args = parser.parse_args()
    print(f"machine: {_machine()}")
    domains = ("inner", "lateral") if args.loop == "both" else (args.loop,)
    ok = True
    for domain in domains:

        def progress(done: int, total: int, domain: str = domain) -> None:
            if done == total or done % max(total // 20, 1) == 0:
                print(f"  {domain}: {done}/{total}", file=sys.stderr, flush=True)

        result = evaluate(
            domain, args.processes, args.seed, args.models, args.workers, progress=progress,
            noise_free=args.noise_free,
        )  # fmt: skip
        if args.noise_free:
            print(f"{domain}: the same tests flown without noise (bias, rates, guards kept)")
        ok = _print(result) and ok
        if args.by_log_rate:
            _print_by_rate(result)
        print(f"({result.seconds:.0f} s)")
    return 1 if args.check and not ok else 0


if __name__ == "__main__":
    raise SystemExit(main())
