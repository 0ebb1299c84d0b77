"""The replay and the report of a 10-minute log at 1 kHz: time and page size.

``python benchmarks/long_log_report.py [--minutes M] [--folder DIR]``

Flies the QDrone figure-eight for ``M`` minutes on the simulator (500 Hz log), resamples
the log to 1 kHz (every channel linearly; the MRFT marker left out: there is none),
then times, as fresh processes, ``dnnmrft inspect`` of that log (the baseline: reading
it once), ``dnnmrft replay``, ``dnnmrft report html`` and (with the ``rerun`` extra)
``dnnmrft report rrd``, and prints each time with its ratio to the baseline, the page's
size against the 15 MB it must stay under, and the recording's size.
"""

from __future__ import annotations

import argparse
import importlib.util
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

LAP_S = 8.0
PAGE_LIMIT = 15e6


def _run(*args: str) -> float:
    start = time.perf_counter()
    subprocess.run([sys.executable, "-m", "dnnmrft_cli", *args], check=True,  # noqa: S603
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # fmt: skip
    return time.perf_counter() - start


def _resample(source: Path, target: Path, rate_hz: float) -> int:
    header = source.read_text().split("\n", 1)[0].split(",")
    data = np.genfromtxt(source, delimiter=",", skip_header=1, filling_values=np.nan)
    keep = [j for j, name in enumerate(header) if name != "mrft"]
    t = data[:, 0]
    fine = np.arange(t[0], t[-1], 1.0 / rate_hz)
    columns = [fine] + [np.interp(fine, t, data[:, j]) for j in keep[1:]]
    names = ",".join(header[j] for j in keep)
    np.savetxt(target, np.column_stack(columns), delimiter=",", header=names, comments="",
               fmt="%.5f")  # fmt: skip
    return fine.size


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=10.0)
    parser.add_argument("--folder", type=Path, default=None)
    args = parser.parse_args()
    folder = args.folder or Path(tempfile.mkdtemp(prefix="long-log-"))
    folder.mkdir(parents=True, exist_ok=True)
    laps = max(1, round(60.0 * args.minutes / LAP_S))
    raw, log = folder / "long500.csv", folder / "long1k.csv"
    _run("simulate", "--scenario", "figure8", "--laps", str(laps), "--lap", str(LAP_S),
         "--log-rate", "500", "-o", str(raw))  # fmt: skip
    rows = _resample(raw, log, 1000.0)
    space, page = folder / "ws", folder / "report.html"
    baseline = _run("inspect", str(log))
    replay = _run("replay", str(log), "--vehicle", "qdrone", "--workspace", str(space))
    report = _run("report", "html", "-o", str(page), "--workspace", str(space))
    size = page.stat().st_size
    recording = folder / "flight.rrd"
    rrd = None
    if importlib.util.find_spec("rerun") is not None:
        rrd = _run("report", "rrd", "-o", str(recording), "--workspace", str(space))
    print(f"log: {laps} laps, {rows} rows at 1 kHz, {log.stat().st_size / 1e6:.0f} MB ({folder})")
    print(f"inspect (baseline) {baseline:6.1f} s")
    print(f"replay             {replay:6.1f} s  {replay / baseline:5.1f} x inspect")
    print(f"report html        {report:6.1f} s  {report / baseline:5.1f} x inspect")
    if rrd is not None:
        print(f"report rrd         {rrd:6.1f} s  {rrd / baseline:5.1f} x inspect"
              f"  ({recording.stat().st_size / 1e6:.0f} MB)")  # fmt: skip
    verdict = "PASS" if size < PAGE_LIMIT else "FAIL"
    print(f"page {size / 1e6:.1f} MB (limit {PAGE_LIMIT / 1e6:.0f} MB) {verdict}")


if __name__ == "__main__":
    main()
