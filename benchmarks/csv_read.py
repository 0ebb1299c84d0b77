"""CSV log reading: peak memory against the file size, and time linear in the size.

Writes a synthetic dnnmrft-layout CSV (``t``, 19 float channels written with ``repr`` as
``write_flight`` does, the ``mrft`` marker as loop names) of ``--mb`` and twice that,
and reads each with ``read_log`` (profile ``dnnmrft``) in a fresh Python process that
reports its own peak RSS. The baseline, measured in the same run, is the standard
library's way: ``csv.reader`` and ``float()`` per cell into lists. Targets: peak RSS
of the whole process <= 3x the file, and time per MB of the 2x file within 1.5x of the
1x file's (linear). Run: ``python benchmarks/csv_read.py [--mb 40]``.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

CHANNELS = [
    "x", "y", "z", "roll", "pitch", "yaw", "x_ref", "y_ref", "z_ref", "roll_ref",
    "pitch_ref", "yaw_ref", "u_thrust", "u_roll", "u_pitch", "u_yaw", "a_x", "a_y", "a_z",
]  # fmt: skip
MEMORY_TARGET = 3.0
LINEAR_TARGET = 1.5

_CHILD = r"""
import csv, json, resource, sys, time
from dnnmrft_cli.logs.extract import read_log
from dnnmrft_cli.logs.profiles import load_profile
path, how = sys.argv[1], sys.argv[2]
start = time.perf_counter()
if how == "reader":
    read_log(path, load_profile("dnnmrft"))
elif how == "stdlib":
    with open(path, newline="") as handle:
        rows = csv.reader(handle)
        next(rows)
        columns = None
        for row in rows:
            if columns is None:
                columns = [[] for _ in row]
            for column, cell in zip(columns, row):
                try:
                    column.append(float(cell))
                except ValueError:
                    column.append(cell)
seconds = time.perf_counter() - start
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
print(json.dumps({"seconds": seconds, "peak": peak}))
"""


def write_csv(path: Path, rows: int, seed: int = 0) -> int:
    """A dnnmrft CSV of ``rows`` rows at 500 Hz; returns its size in bytes."""
    rng = np.random.default_rng(seed)
    t = np.arange(rows) / 500.0
    with path.open("w", encoding="utf-8") as handle:
        handle.write(",".join(["t", *CHANNELS, "mrft"]) + "\n")
        for lo in range(0, rows, 50_000):
            block = rng.normal(size=(min(50_000, rows - lo), len(CHANNELS)))
            times = t[lo : lo + len(block)]
            marker = np.where((times % 60) > 10, "roll", "")
            lines = (
                ",".join([repr(tk), *map(repr, values), m])
                for tk, values, m in zip(
                    times.tolist(), block.tolist(), marker.tolist(), strict=True
                )
            )
            handle.writelines(line + "\n" for line in lines)
    return path.stat().st_size


def measure(path: Path, how: str) -> dict[str, float]:
    """Seconds and peak RSS [bytes] of reading ``path`` in a fresh process."""
    out = subprocess.run(  # noqa: S603 - this interpreter on a file of ours
        [sys.executable, "-c", _CHILD, str(path), how],
        check=True,
        capture_output=True,
        text=True,
    )
    result: dict[str, float] = json.loads(out.stdout.strip().splitlines()[-1])
    return result


def main() -> int:
    """Print the measurements, the ratios and PASS/FAIL."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--mb", type=float, default=40.0, help="size of the smaller file [MB]")
    args = parser.parse_args()
    rows = int(args.mb * 1e6 / 390)  # about 390 bytes a row
    ok = True
    with tempfile.TemporaryDirectory() as folder:
        results = {}
        for factor in (1, 2):
            path = Path(folder) / f"log{factor}.csv"
            size = write_csv(path, rows * factor)
            ours, base = measure(path, "reader"), measure(path, "stdlib")
            results[factor] = (size, ours)
            print(
                f"{size / 1e6:7.1f} MB: reader {ours['seconds']:6.2f} s, peak "
                f"{ours['peak'] / 1e6:6.0f} MB ({ours['peak'] / size:.2f}x the file); "
                f"csv.reader+float {base['seconds']:6.2f} s, peak {base['peak'] / 1e6:6.0f} MB "
                f"({base['peak'] / size:.2f}x); time ratio {base['seconds'] / ours['seconds']:.2f}"
            )
            memory_ok = ours["peak"] <= MEMORY_TARGET * size
            ok &= memory_ok
            print(f"  {'PASS' if memory_ok else 'FAIL'}  peak RSS <= {MEMORY_TARGET:g}x the file")
        (s1, r1), (s2, r2) = results[1], results[2]
        growth = (r2["seconds"] / s2) / (r1["seconds"] / s1)
        linear = growth <= LINEAR_TARGET
        ok &= linear
        print(
            f"  {'PASS' if linear else 'FAIL'}  time per MB of the 2x file / the 1x file = "
            f"{growth:.2f} <= {LINEAR_TARGET:g}"
        )
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
