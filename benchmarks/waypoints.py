"""Waypoints against a figure-eight of the same length: time and peak memory of ``simulate``.

``python benchmarks/waypoints.py`` flies, in this one process, ``simulate("waypoints")``
through ``--rows`` waypoints (5,000) ``--step`` seconds apart (0.1 s: a 499.9 s flight)
along two paths, each written to a temporary CSV:

* ``mission``: a path that never repeats (x drifts at 2 cm/s, y swings 1.5 m every 20 s);
* ``laps``: the figure-eight itself (3 m by 1.5 m, a lap every 10 s: 50 identical laps),
  sampled at the waypoint times;

and ``simulate("figure8")`` of the same duration (50 laps), all on the ``qdrone`` preset
with the gains tuned there, no log written (the flight, its metrics, the contouring errors
against the whole reference curve). Each is flown once to warm up (numba's kernel), then
timed ``--repeats`` times (the median of wall and CPU time), then flown once more under
``tracemalloc`` for its peak of allocated memory (numpy's arrays included). It prints
each and the ratios waypoints / figure-eight; the target (issue 17) is at most 2 for the
CPU time and the peak. Exit status 0, or with ``--check`` 1 when a ratio is above 2.

The figure-eight's contouring errors are against one closed lap; those of ``laps``
against the open 50-lap curve the waypoints make, where each of a point's nearest laps
is a local minimum of its own to refine: that path costs more per point.

Run it on an idle machine: it prints the load average beside the times.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # as the command line, before numpy

import argparse
import math
import statistics
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path
from typing import Any

from dnnmrft_cli.sim.simulate import simulate

#: Largest ratio waypoints / figure-eight of the same duration (time and memory).
TARGET = 2.0
LAPS = 50


def write_waypoints(path: Path, rows: int, step: float, kind: str) -> float:
    """A CSV of ``rows`` waypoints ``step`` seconds apart; returns the last time [s]."""
    from dnnmrft_cli.sim.figure_eight import FigureEight

    t = [i * step for i in range(rows)]
    if kind == "laps":
        duration = t[-1]
        eight = FigureEight(length=3.0, width=1.5, lap_s=duration / LAPS, laps=LAPS)
        xyz = eight.sample(t).p.tolist()
    else:
        w = 2.0 * math.pi / 20.0
        xyz = [[0.02 * ti, 0.75 * (1.0 - math.cos(w * ti)), 1.0] for ti in t]
    rows_ = zip(t, xyz, strict=True)
    lines = ["t,x,y,z"] + [f"{ti!r},{x!r},{y!r},{z!r}" for ti, (x, y, z) in rows_]
    path.write_text("\n".join(lines) + "\n")
    return t[-1]


def fly(name: str, **options: Any) -> float | None:
    """One flight; its contouring error CE_avg [m], a sanity figure."""
    result = simulate(name, "qdrone", **options)
    if result.status != "ok" or result.metrics is None:
        msg = f"{name}: {result.status}"
        raise SystemExit(msg)
    return result.metrics.ce_avg


def timed(name: str, repeats: int, **options: Any) -> tuple[float, float]:
    """Median wall and CPU seconds of ``repeats`` flights."""
    walls, cpus = [], []
    for _ in range(repeats):
        wall, cpu = time.perf_counter(), time.process_time()
        fly(name, **options)
        walls.append(time.perf_counter() - wall)
        cpus.append(time.process_time() - cpu)
    return statistics.median(walls), statistics.median(cpus)


def peak_bytes(name: str, **options: Any) -> int:
    """Peak of the memory allocated while flying (tracemalloc)."""
    tracemalloc.start()
    try:
        fly(name, **options)
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--rows", type=int, default=5000, help="waypoints (default 5000)")
    parser.add_argument("--step", type=float, default=0.1, help="seconds between waypoints")
    parser.add_argument("--repeats", type=int, default=1, help="timed flights of each")
    parser.add_argument("--check", action="store_true", help="exit 1 if a ratio is above 2")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as folder:
        paths = {k: Path(folder) / f"{k}.csv" for k in ("mission", "laps")}
        duration = 0.0
        for kind, csv in paths.items():
            duration = write_waypoints(csv, args.rows, args.step, kind)
        cases: dict[str, tuple[str, dict[str, Any]]] = {
            "figure-eight": ("figure8", {"lap_s": duration / LAPS, "laps": LAPS}),
            **{f"waypoints {k}": ("waypoints", {"waypoints": str(v)}) for k, v in paths.items()},
        }
        print(f"{args.rows} waypoints {args.step:g} s apart: {duration:g} s; figure-eight "
              f"{LAPS} laps of {duration / LAPS:g} s; load average {os.getloadavg()}")  # fmt: skip
        fly("hover", duration_s=2.0)  # the kernel compiled or loaded from its cache
        rows = {}
        for label, (name, options) in cases.items():
            ce = fly(name, **options)
            wall, cpu = timed(name, args.repeats, **options)
            peak = peak_bytes(name, **options)
            rows[label] = (wall, cpu, peak)
            mib, cm = peak / 2**20, 100.0 * (ce or 0.0)
            print(f"{label:>17}: {wall:7.2f} s wall, {cpu:7.2f} s CPU, peak {mib:7.1f} MiB "
                  f"(tracemalloc), CE_avg {cm:.3f} cm")  # fmt: skip
    f_wall, f_cpu, f_peak = rows["figure-eight"]
    ok = True
    for label, (wall, cpu, peak) in rows.items():
        if label == "figure-eight":
            continue
        ratios = {"wall": wall / f_wall, "CPU": cpu / f_cpu, "peak memory": peak / f_peak}
        passed = ratios["CPU"] <= TARGET and ratios["peak memory"] <= TARGET
        ok = ok and passed
        shown = ", ".join(f"{k} {v:.2f}" for k, v in ratios.items())
        print(f"{label} / figure-eight: {shown}: {'PASS' if passed else 'FAIL'} (<= {TARGET:g})")
    return 0 if ok or not args.check else 1


if __name__ == "__main__":
    sys.exit(main())
