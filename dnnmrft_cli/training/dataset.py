"""Training data: simulated MRFT tests of class and off-grid processes, with their costs.

Every process is flown ``runs`` times under random :class:`~.flights.Conditions` (rates,
guards, bias, noise), and each test that the segment finder reads back gives one
sample: the cycle's features (:mod:`.features`), the process's lowest-cost class (the
label) and the row of deteriorations ``J(i, p)`` of every class's controller on the
process (the modified softmax loss's weights, method-notes section 5). Off-grid
processes are labelled with their lowest-cost class, not their nearest one.

The flights are run in batches of processes with similar periods (one simulation each)
over a pool of worker processes.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from dnnmrft_cli.identification.class_costs import (
    class_costs,
    predicted_period,
)
from dnnmrft_cli.identification.features import FEATURES, cycle_features
from dnnmrft_cli.plant.cascade import LateralCascade
from dnnmrft_cli.plant.controller import PidGains
from dnnmrft_cli.plant.models import InnerProcess, LateralProcess
from dnnmrft_cli.training.flights import Conditions, fly, random_conditions
from dnnmrft_cli.tuning.loop import Reference
from dnnmrft_cli.tuning.optimal import Constraints

__all__ = ["flight_samples", "parallel_costs"]

Array = NDArray[np.float64]
Process = InnerProcess | LateralCascade
#: Processes flown in one simulation.
BATCH = 48
Progress = Callable[[int, int], None]


def _costs_job(
    job: tuple[list[Process], list[PidGains], float, Constraints, str, Reference],
) -> Array:
    return class_costs(*job)


def parallel_costs(
    processes: Sequence[Process],
    gains: Sequence[PidGains],
    beta: float,
    constraints: Constraints,
    structure: str = "pd",
    reference: Reference = "step",
    workers: int | None = None,
) -> Array:
    """:func:`class_costs` over a pool of worker processes (chunks of ``BATCH``)."""
    jobs = [
        (list(processes[i : i + BATCH]), list(gains), beta, constraints, structure, reference)
        for i in range(0, len(processes), BATCH)
    ]
    count = workers or min(os.cpu_count() or 1, 2)
    with ProcessPoolExecutor(max_workers=count) as pool:
        parts = list(pool.map(_costs_job, jobs))
    return np.concatenate(parts) if parts else np.zeros((0, len(gains)))


def _batch_of(processes: Sequence[Process]) -> Process:
    """One batched process from single ones (cascades must share their inner loop)."""
    if isinstance(processes[0], LateralCascade):
        first = processes[0]
        outer = LateralProcess(
            K=np.array([float(p.outer.K) for p in processes]),  # type: ignore[union-attr]
            T2=np.array([float(p.outer.T2) for p in processes]),  # type: ignore[union-attr]
            tau=np.array([float(p.outer.tau) for p in processes]),  # type: ignore[union-attr]
        )
        return replace(first, outer=outer)
    return InnerProcess(
        K=np.array([float(p.K) for p in processes]),  # type: ignore[union-attr]
        T_prop=np.array([float(p.T_prop) for p in processes]),  # type: ignore[union-attr]
        T1=np.array([float(p.T1) for p in processes]),  # type: ignore[union-attr]
        tau=np.array([float(p.tau) for p in processes]),  # type: ignore[union-attr]
    )


def _fly_job(
    job: tuple[list[Process], Conditions, int, str],
) -> list[Array | None]:
    processes, conditions, seed, loop = job
    segments = fly(_batch_of(processes), conditions, seed, loop=loop)
    return [
        None if s is None or s.last_cycle is None else cycle_features(s.last_cycle, s.beta)
        for s in segments
    ]


def flight_samples(
    processes: Sequence[Process],
    *,
    beta: float,
    confirm: Sequence[int],
    runs: int,
    seed: int,
    loop: str = "",
    workers: int | None = None,
    progress: Progress | None = None,
) -> tuple[NDArray[np.float32], NDArray[np.intp]]:
    """Fly every process ``runs`` times; the features and the process index of each sample.

    Processes are sorted by predicted period and flown in batches of ``BATCH``; each run
    of a batch draws its own conditions from ``seed``. Tests the finder cannot read
    back give no sample.
    """
    periods = np.array([float(predicted_period(p, beta)[0]) for p in processes])
    order = np.argsort(np.nan_to_num(periods, nan=np.inf), kind="stable")
    rng = np.random.default_rng(seed)
    jobs: list[tuple[list[Process], Conditions, int, str]] = []
    members: list[NDArray[np.intp]] = []
    for start in range(0, len(order), BATCH):
        chunk = order[start : start + BATCH]
        for _ in range(runs):
            conditions = random_conditions(rng, beta, confirm)
            jobs.append(([processes[i] for i in chunk], conditions, int(rng.integers(2**31)), loop))
            members.append(chunk)
    rows: list[Array] = []
    index: list[int] = []
    count = workers or min(os.cpu_count() or 1, 2)
    done = 0
    with ProcessPoolExecutor(max_workers=count) as pool:
        for chunk, result in zip(members, pool.map(_fly_job, jobs), strict=True):
            for i, features in zip(chunk, result, strict=True):
                if features is not None:
                    rows.append(features)
                    index.append(int(i))
            done += 1
            if progress is not None:
                progress(done, len(jobs))
    x = (
        np.asarray(np.stack(rows), dtype=np.float32)
        if rows
        else np.zeros((0, FEATURES), np.float32)
    )
    return x, np.asarray(index, dtype=np.intp)
