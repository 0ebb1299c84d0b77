"""Benchmark: cold ``dnnmrft identify``, Python start included, against ``dnnmrft inspect``.

``python benchmarks/identify_cold.py [--runs N] [--models DIR]`` times, round after
round (one untimed round first), each a fresh process:

* ``dnnmrft inspect`` and ``dnnmrft identify`` of a one-loop MRFT log: the roll test of
  ``samples/flights/qdrone_mrft.csv`` (its rows from 1.0 to 5.0 s, written to a
  temporary folder);
* the same two commands on the five-loop sample bag ``samples/flights/qdrone_mrft.bag``.

``inspect`` reads the same log and finds the same segments: the ratio
identify / inspect (medians) is what identification adds, measured in the same rounds.
The baseline of the target is ``python -c "import numpy"``, timed in the same rounds: the
one-loop identify (its bounds included) must take at most :data:`NUMPY_RATIO` times as
long (medians). The absolute times of the first targets (identify <= 1.5 s for one loop,
<= 3 s for the bag, on the project's 2-core machine) are printed beside it with the
machine and its load; on a loaded machine only the ratio says much.
"""

from __future__ import annotations

import argparse
import csv
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BAG = ROOT / "samples" / "flights" / "qdrone_mrft.bag"
CSV = ROOT / "samples" / "flights" / "qdrone_mrft.csv"
TARGETS = {"one loop": 1.5, "five loops": 3.0}
#: Cold one-loop identify, bounds included, over ``python -c "import numpy"`` (medians).
NUMPY_RATIO = 8.0


def cli() -> list[str]:
    script = Path(sys.executable).with_name("dnnmrft")
    return [str(script)] if script.exists() else [sys.executable, "-m", "dnnmrft_cli"]


def one_loop_log(folder: Path) -> Path:
    """The roll test of the sample CSV alone."""
    out = folder / "roll_mrft.csv"
    with CSV.open(newline="") as src, out.open("w", newline="") as dst:
        reader = csv.reader(src)
        writer = csv.writer(dst)
        header = next(reader)
        writer.writerow(header)
        for row in reader:
            if 1.0 <= float(row[0]) <= 5.0:
                writer.writerow(row)
    return out


def run_once(argv: list[str]) -> float:
    start = time.perf_counter()
    done = subprocess.run(argv, capture_output=True, check=False, cwd=ROOT)  # noqa: S603
    elapsed = time.perf_counter() - start
    if done.returncode != 0:
        sys.exit(f"{' '.join(argv)} failed ({done.returncode}): {done.stderr.decode()[-300:]}")
    return elapsed


def load() -> str:
    return " ".join(f"{v:.2f}" for v in os.getloadavg())


def machine() -> str:
    try:
        text = subprocess.run(["lscpu"], capture_output=True, text=True, check=False).stdout  # noqa: S607
        name = next(
            (line.split(":", 1)[1].strip() for line in text.splitlines() if "Model name" in line),
            "unknown CPU",
        )
    except OSError:
        name = "unknown CPU"
    return f"{name}, {os.cpu_count()} cores"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--models", default=None)
    args = parser.parse_args(argv)
    models = ["--models", args.models] if args.models else []
    print(f"machine: {machine()}; load at start: {load()}")
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        logs = {"one loop": one_loop_log(folder), "five loops": BAG}
        commands: dict[str, list[str]] = {"import numpy": [sys.executable, "-c", "import numpy"]}
        for name, log in logs.items():
            commands[f"inspect, {name}"] = [*cli(), "inspect", str(log)]
            commands[f"identify, {name}"] = [
                *cli(), "identify", str(log), "--workspace", str(folder / "ws"), *models,
            ]  # fmt: skip
        for argv_ in commands.values():  # warm the file cache and the bytecode
            run_once(argv_)
        times: dict[str, list[float]] = {name: [] for name in commands}
        for _ in range(args.runs):
            for name, argv_ in commands.items():
                times[name].append(run_once(argv_))
    print(f"{'command':<22} {'min [s]':>8} {'median [s]':>11}")
    for name, values in times.items():
        print(f"{name:<22} {min(values):8.3f} {statistics.median(values):11.3f}")
    for name, target in TARGETS.items():
        ident = statistics.median(times[f"identify, {name}"])
        base = statistics.median(times[f"inspect, {name}"])
        verdict = "PASS" if ident <= target else "FAIL"
        print(
            f"{name}: identify / inspect = {ident / base:.2f} (+{ident - base:.3f} s);"
            f" identify median {ident:.3f} s, target <= {target} s: {verdict}"
        )
    ident = statistics.median(times["identify, one loop"])
    numpy_s = statistics.median(times["import numpy"])
    verdict = "PASS" if ident <= NUMPY_RATIO * numpy_s else "FAIL"
    print(
        f"one loop: identify / import numpy = {ident / numpy_s:.2f} (target <= {NUMPY_RATIO:g}):"
        f" {verdict}"
    )
    print(f"load at end: {load()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
