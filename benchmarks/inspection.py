"""``dnnmrft inspect`` speed: a long log against rosbags, and a cold start against numpy.

``python benchmarks/inspection.py`` times, in this run, on this machine:

(a) *long log*: ``python -m dnnmrft_cli inspect LOG --json`` (a fresh process: start-up,
    reading, segment search, JSON) on a 600 s, 500 Hz ROS2 MCAP log of the roll MRFT
    (about 1.5 M messages), against rosbags' ``AnyReader`` iterate+deserialize of the
    same log (the baseline, in this process). The log is generated once with
    ``dnnmrft simulate --scenario mrft --loop roll --duration 600 --log-rate 500
    --format ros2-mcap`` into the cache folder (``--cache``, default
    ``~/.cache/dnnmrft/benchmarks``; about 90 s the first time). Target: <= 6 s wall.
    In-process shares are printed too: ``read_log`` and ``find_log_segments``.
(b) *cold start*: ``python -m dnnmrft_cli inspect`` on the sample bag
    ``samples/flights/qdrone_mrft.bag`` in a fresh process, against ``python -c
    "import numpy"`` (the floor of any numpy program). Target: <= 1.0 s wall.

(The file is not called ``inspect.py``: as a script in ``benchmarks/`` that name would
shadow the standard library's ``inspect`` for every benchmark, numpy's import included.)

Each is the best of ``--repeats`` runs, interleaved with its baseline. Printed: the
machine (CPU model, load), wall times, the ratios, PASS/FAIL. Exit status 0, or with
``--check`` 1 when a target is missed.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
SAMPLE = ROOT / "samples" / "flights" / "qdrone_mrft.bag"
#: Wall-time targets [s].
LONG_TARGET_S = 6.0
COLD_TARGET_S = 1.0
DURATION_S = 600


def machine() -> str:
    """CPU model, CPUs and load average, for the wall times printed."""
    model = platform.processor() or platform.machine()
    lscpu = shutil.which("lscpu")
    if lscpu:
        out = subprocess.run([lscpu], capture_output=True, text=True, check=False).stdout  # noqa: S603 - a fixed tool
        model = next(
            (
                line.split(":", 1)[1].strip()
                for line in out.splitlines()
                if line.startswith("Model name")
            ),
            model,
        )
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    return f"{model}, {os.cpu_count()} CPUs, load {load:.2f}"


def long_log(cache: str | Path) -> Path:
    """The 600 s, 500 Hz roll MRFT log in ``cache``, simulated the first time."""
    path = Path(cache) / f"roll{DURATION_S}_500hz.mcap"
    if not path.exists():
        Path(cache).mkdir(parents=True, exist_ok=True)
        print(f"generating {path} (once) ...", flush=True)
        command = [
            sys.executable, "-m", "dnnmrft_cli", "simulate", "--scenario", "mrft",
            "--loop", "roll", "--duration", str(DURATION_S), "--log-rate", "500",
            "--format", "ros2-mcap", "-o", str(path),
        ]  # fmt: skip
        subprocess.run(command, check=True, stdout=subprocess.DEVNULL)  # noqa: S603 - our own CLI
    return path


def wall(command: list[str]) -> tuple[float, str]:
    """Seconds a fresh process takes, and its stdout."""
    start = time.perf_counter()
    done = subprocess.run(command, capture_output=True, text=True, check=False)  # noqa: S603 - our own CLI
    elapsed = time.perf_counter() - start
    if done.returncode != 0:
        msg = f"{' '.join(map(str, command))} failed:\n{done.stderr[-2000:]}"
        raise SystemExit(msg)
    return elapsed, done.stdout


def rosbags_pass(path: Path) -> tuple[float, int]:
    """Baseline of (a): rosbags' iterate+deserialize; returns (seconds, messages)."""
    from rosbags.highlevel import AnyReader

    start = time.perf_counter()
    count = 0
    with AnyReader([Path(path)]) as reader:
        for conn, _, raw in reader.messages():
            reader.deserialize(raw, conn.msgtype)
            count += 1
    return time.perf_counter() - start, count


def shares(path: Path) -> tuple[float, float]:
    """In-process: seconds of ``read_log`` and of ``find_log_segments``."""
    from dnnmrft_cli.logs.extract import read_log
    from dnnmrft_cli.logs.profiles import load_profile
    from dnnmrft_cli.mrft.segments import find_log_segments

    start = time.perf_counter()
    data = read_log(str(path), load_profile("dnnmrft"))
    read = time.perf_counter() - start
    start = time.perf_counter()
    find_log_segments(data.channels)
    return read, time.perf_counter() - start


def bench_long(cache: str | Path, repeats: int) -> bool:
    path = long_log(cache)
    command = [sys.executable, "-m", "dnnmrft_cli", "inspect", str(path), "--json"]
    ours: list[float] = []
    base: list[float] = []
    messages = 0
    report: dict[str, Any] = {}
    for _ in range(repeats):
        seconds, out = wall(command)
        ours.append(seconds)
        report = json.loads(out)
        seconds, messages = rosbags_pass(path)
        base.append(seconds)
    read, search = shares(path)
    best, baseline = min(ours), min(base)
    found = [(s["loop"], s["n_cycles"], s["period_s"]) for s in report["segments"]]
    print(f"(a) inspect of {path.name} ({messages} messages)")
    print(f"    segments found: {found}")
    print(f"    rosbags AnyReader iterate+deserialize: {baseline:.2f} s")
    print(f"    dnnmrft inspect --json (fresh process): {best:.2f} s")
    print(f"    ratio rosbags / inspect: {baseline / best:.2f}x")
    print(f"    in-process shares: read_log {read:.2f} s, find_log_segments {search:.2f} s")
    ok = best <= LONG_TARGET_S
    print(f"    target <= {LONG_TARGET_S:.1f} s wall: {'PASS' if ok else 'FAIL'}")
    return ok


def bench_cold(repeats: int) -> bool:
    command = [sys.executable, "-m", "dnnmrft_cli", "inspect", str(SAMPLE)]
    floor = [sys.executable, "-c", "import numpy"]
    ours: list[float] = []
    base: list[float] = []
    for _ in range(repeats):
        ours.append(wall(command)[0])
        base.append(wall(floor)[0])
    best, baseline = min(ours), min(base)
    print(f"(b) cold inspect of {SAMPLE.relative_to(ROOT)}")
    print(f"    python -c 'import numpy': {baseline:.2f} s")
    print(f"    python -m dnnmrft_cli inspect: {best:.2f} s")
    print(f"    ratio inspect / import numpy: {best / baseline:.2f}x")
    ok = best <= COLD_TARGET_S
    print(f"    target <= {COLD_TARGET_S:.1f} s wall: {'PASS' if ok else 'FAIL'}")
    return ok


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    default_cache = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache"))
    parser.add_argument("--cache", default=default_cache / "dnnmrft" / "benchmarks")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--skip-long", action="store_true", help="only the cold start")
    parser.add_argument("--check", action="store_true", help="exit 1 when a target is missed")
    args = parser.parse_args(argv)
    print(f"machine: {machine()}")
    ok = bench_cold(max(args.repeats, 3))
    if not args.skip_long:
        ok = bench_long(args.cache, args.repeats) and ok
    print(f"machine after: {machine()}")
    print("overall:", "PASS" if ok else "FAIL")
    return 1 if args.check and not ok else 0


if __name__ == "__main__":
    sys.exit(main())
