"""MRFT loop simulation speed: batched against one process at a time, in the same run.

``python benchmarks/mrft.py`` prints the time of 10 s of MRFT at 1 kHz for one SOIPTD
process, for one lateral cascade, and for a batch of 1000 processes, and the speed-up of
the batch over simulating the same 1000 processes one by one (estimated from 20 of them).
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import statistics
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from dnnmrft_cli.mrft.law import MrftParameters
from dnnmrft_cli.mrft.simulator import simulate_mrft
from dnnmrft_cli.plant.cascade import LateralCascade
from dnnmrft_cli.plant.controller import PidGains
from dnnmrft_cli.plant.models import InnerProcess, LateralProcess

PARAMS = MrftParameters(beta=-0.73, h=0.06)
DURATION, DT, BATCH, SAMPLED = 10.0, 1e-3, 1000, 20


def timed(fn: Callable[[], Any], repeats: int = 3) -> float:
    fn()
    times: list[float] = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def main() -> None:
    rng = np.random.default_rng(0)
    batch = InnerProcess(
        K=rng.uniform(1, 100, BATCH),
        T_prop=rng.uniform(0.015, 0.3, BATCH),
        T1=rng.uniform(0.2, 2.0, BATCH),
        tau=rng.uniform(0.0005, 0.03, BATCH),
    )
    roll = InnerProcess(K=68.0, T_prop=0.064, T1=0.2494, tau=0.0009)
    cascade = LateralCascade(
        roll, PidGains(1.51, 0.0, 0.17), LateralProcess(K=1.1516, T2=1.1629, tau=0.0005)
    )
    single = timed(lambda: simulate_mrft(roll, PARAMS, DT, DURATION))
    casc = timed(lambda: simulate_mrft(cascade, MrftParameters(beta=-0.73, h=0.05), DT, DURATION))
    batched = timed(lambda: simulate_mrft(batch, PARAMS, DT, DURATION), repeats=1)
    one_by_one = timed(
        lambda: [simulate_mrft(batch.member(i), PARAMS, DT, DURATION) for i in range(SAMPLED)],
        repeats=1,
    ) * (BATCH / SAMPLED)
    steps = int(DURATION / DT)
    print(f"MRFT simulation, {DURATION:g} s at {1 / DT:g} Hz ({steps} steps)")
    print(f"  one SOIPTD process      {single * 1e3:8.1f} ms")
    print(f"  one lateral cascade     {casc * 1e3:8.1f} ms")
    print(f"  batch of {BATCH}           {batched:8.2f} s")
    print(f"  {BATCH} one by one (est.)  {one_by_one:8.2f} s  (from {SAMPLED} processes)")
    print(f"  batch speed-up          {one_by_one / batched:8.1f}x")


if __name__ == "__main__":
    main()
