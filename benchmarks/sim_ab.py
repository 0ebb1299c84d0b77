"""CPU time of ``fly()`` in this tree against another tree of the package, alternating.

``python benchmarks/sim_ab.py OTHER [--rounds 3]`` where ``OTHER`` is a folder holding
another ``dnnmrft_cli`` (``mkdir /tmp/old && git archive 7e57573 dnnmrft_cli | tar -x -C
/tmp/old``: the simulator before its kernel was split). Each round runs one process per
tree: the median process CPU time of 40 single 10 s figure-eight flights and of 3 batches
of 200 vehicles (``time.process_time``, less sensitive to other work on the machine than
wall time). Prints each round and the ratio this / other of the medians over rounds.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

_CHILD = """
import json, statistics, time
from dnnmrft_cli.sim.flight import fly
from dnnmrft_cli.sim.gains import flight_gains
from dnnmrft_cli.sim.trajectories import FigureEight
from dnnmrft_cli.sim.vehicle import PRESETS
v = PRESETS["qdrone"]; g, _ = flight_gains(v); traj = FigureEight(3.0, 1.5, 8.0)
def cpu(vehicles, repeats, **kw):
    fly(vehicles, g, traj, lead_s=1.0, tail_s=1.0, **kw)
    out = []
    for _ in range(repeats):
        t = time.process_time(); fly(vehicles, g, traj, lead_s=1.0, tail_s=1.0, **kw)
        out.append(time.process_time() - t)
    return statistics.median(out)
print(json.dumps({"single": cpu([v], 40), "batch": cpu([v] * 200, 3, log_every=20)}))
"""


def _run(tree: Path, cache: Path | None) -> dict[str, float]:
    env = {**os.environ, "PYTHONPATH": str(tree)}
    if cache is not None:  # the other tree's kernel is cached apart from this one's
        env["NUMBA_CACHE_DIR"] = str(cache)
    env["OPENBLAS_NUM_THREADS"] = "1"
    out = subprocess.run(  # noqa: S603 - this interpreter, a fixed script
        [sys.executable, "-c", _CHILD], env=env, capture_output=True, text=True, check=True,
        cwd=tree,
    )  # fmt: skip
    result: dict[str, float] = json.loads(out.stdout.strip().splitlines()[-1])
    return result


def main() -> int:
    """Alternate the two trees and print the ratios."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("other", type=Path)
    parser.add_argument("--rounds", type=int, default=3)
    args = parser.parse_args()
    here = Path(__file__).resolve().parent.parent
    trees = {
        "this": (here, None),
        "other": (args.other, args.other / ".ab-cache"),
    }
    times: dict[str, list[dict[str, float]]] = {"this": [], "other": []}
    for i in range(args.rounds):
        for name, (tree, cache) in trees.items():
            r = _run(tree, cache)
            times[name].append(r)
            print(f"round {i + 1} {name:5s}: single {1e3 * r['single']:.2f} ms, "
                  f"batch of 200 {r['batch']:.3f} s (CPU)")  # fmt: skip
    for part in ("single", "batch"):
        this = statistics.median(r[part] for r in times["this"])
        other = statistics.median(r[part] for r in times["other"])
        print(f"{part}: this / other = {this / other:.2f}")
    print(f"load average (1 min) at end: {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
