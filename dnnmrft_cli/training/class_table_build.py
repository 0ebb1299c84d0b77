"""Building the class tables that ``dnnmrft train`` ships (``models/inner_classes.json``...).

The inner classes are a greedy set cover of a grid of the inner box by joint cost
(:mod:`.classes`, :mod:`.joint_cost`); the lateral table has one group per inner class,
each with its own beta (:mod:`.lateral_classes`). Each class's amplitude scale
``s_k = h |G_k(j W0)| / a_sim,k`` (method notes section 5) is measured by the package's
batched MRFT simulator (:func:`~dnnmrft_cli.mrft.simulator.simulate_mrft`) under the
planned law (hold 20 ms; confirmation 5 samples inner, 10 lateral; 1 kHz), all classes
of a group in one batch, from rest for :data:`SETTLE_CYCLES` cycles and then
:data:`STEADY_CYCLES` more; the amplitude is the mean half peak-to-peak of ``y`` over
those last cycles (between rising edges of the relay), which must agree within 1 %.
The table's format, its reader and what identification reads of it:
:mod:`dnnmrft_cli.identification.class_table`.
"""

from __future__ import annotations

import itertools
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from dnnmrft_cli.errors import SpecError
from dnnmrft_cli.identification.class_table import (
    INNER_LAW,
    LATERAL_LAW,
    ClassEntry,
    ClassGroup,
    ClassTable,
    Law,
    clipped_costs,
)
from dnnmrft_cli.identification.domains import INNER_BOX
from dnnmrft_cli.mrft.simulator import MrftResponse, simulate_mrft
from dnnmrft_cli.plant.cascade import LateralCascade
from dnnmrft_cli.plant.controller import PidGains
from dnnmrft_cli.plant.models import InnerProcess, LateralProcess
from dnnmrft_cli.serialise import Result, to_json
from dnnmrft_cli.staging import write_text_atomic
from dnnmrft_cli.training.classes import J_STAR, Classes, discretise
from dnnmrft_cli.training.joint_cost import MRFT_BETA, joint_cost, mrft_frequency, optimal_tuning
from dnnmrft_cli.training.lateral_classes import LateralGroup, lateral_group

__all__ = [
    "FULL",
    "QUICK",
    "Grids",
    "amplitude_scales",
    "build_inner_table",
    "build_lateral_table",
    "build_tables",
    "class_cascade",
    "inner_classes",
    "inner_table_for",
    "lateral_table_for",
    "write_class_table",
]

#: Steady cycles measured at the end of each simulation, after SETTLE_CYCLES others.
STEADY_CYCLES = 8
SETTLE_CYCLES = 6
#: Largest spread (max - min over the mean) of the measured cycles' amplitudes.
SETTLED_SPREAD = 0.01
#: The joint cost at which the lateral candidates are covered (the table promises J*).
LATERAL_COVER = 1.05
#: Most worker processes of a lateral build.
MAX_WORKERS = 64
#: Shortest simulation [s].
MIN_SIMULATION_S = 2.0
#: Longest simulation of one group [s] (bounded time for a mistaken class).
MAX_SIMULATION_S = 600.0
Progress = Callable[[str], None]
#: An MRFT simulator with the signature of :func:`simulate_mrft` (called with ``dt`` and
#: ``duration`` as keywords).
Simulator = Callable[..., MrftResponse]
Array = NDArray[np.float64]


def class_cascade(lateral: ClassTable, inner: ClassTable, class_id: int) -> LateralCascade:
    """Lateral class ``class_id`` as its controller sees it (its group's inner loop closed)."""
    group = lateral.group_of(class_id)
    entry = next(c for c in group.classes if c.id == class_id)
    inner_entry = inner.classes[int(group.inner_class or 0)]
    if not isinstance(inner_entry.process, InnerProcess) or group.inner_gains is None:
        msg = "a lateral class needs the inner class table"
        raise SpecError(msg)
    if not isinstance(entry.process, LateralProcess):
        msg = "class_cascade takes a lateral class table"
        raise SpecError(msg)
    return LateralCascade(inner_entry.process, group.inner_gains, entry.process)


# -- amplitude scales -------------------------------------------------------------------


def amplitude_scales(
    processes: Sequence[InnerProcess | LateralCascade],
    beta: float,
    law: Law,
    h: float = 1.0,
    simulator: Simulator = simulate_mrft,
) -> tuple[Array, Array, Array]:
    """``(s, period_s, W0)`` of each process from one batched simulation of the law.

    ``s = h |G(j W0)| / a_sim`` with ``W0`` at ``beta``'s test phase and ``a_sim`` the
    simulated amplitude (module docstring). Single processes of one kind; lateral
    cascades must share their inner loop.
    """
    if not processes:
        msg = "amplitude scales need at least one process"
        raise SpecError(msg)
    w0 = np.array([mrft_frequency(p, beta) for p in processes])
    magnitude = np.array(
        [
            float(np.abs(p.frequency_response(np.array(w))))
            for p, w in zip(processes, w0, strict=True)
        ]
    )
    # The DF period 2 pi / W0 is within about 10 % of the cycle's: simulate
    # SETTLE_CYCLES + STEADY_CYCLES of them, and again twice as long where the last
    # cycles have not settled.
    cycles_needed = SETTLE_CYCLES + STEADY_CYCLES + 1
    duration = max(MIN_SIMULATION_S, cycles_needed * 1.15 * float(np.max(2 * np.pi / w0)))
    batch = _batch(processes)
    for _ in range(2):
        if duration > MAX_SIMULATION_S:
            msg = (
                f"a class's MRFT cycle is too slow to simulate "
                f"({duration:.0f} s > {MAX_SIMULATION_S:g} s)"
            )
            raise SpecError(msg)
        response = simulator(
            batch, law.parameters(beta, h), dt=1.0 / law.rate_hz, duration=duration
        )
        period, amplitude, settled = _steady(response)
        if settled.all():
            break
        duration *= 2.0
    else:
        worst = int(np.argmin(settled))
        msg = f"process {worst} did not settle to {STEADY_CYCLES} steady MRFT cycles"
        raise SpecError(msg)
    return h * magnitude / amplitude, period, w0


def _batch(
    processes: Sequence[InnerProcess | LateralCascade],
) -> InnerProcess | LateralCascade:
    first = processes[0]
    if isinstance(first, LateralCascade):
        cascades = [p for p in processes if isinstance(p, LateralCascade)]
        if len(cascades) != len(processes) or any(
            (c.inner, c.inner_gains) != (first.inner, first.inner_gains) for c in cascades
        ):
            msg = "lateral processes simulated together must share their inner loop"
            raise SpecError(msg)
        outer = {
            n: np.array([float(getattr(c.outer, n)) for c in cascades]) for n in ("K", "T2", "tau")
        }
        return LateralCascade(first.inner, first.inner_gains, LateralProcess(**outer))
    inner = [p for p in processes if isinstance(p, InnerProcess)]
    if len(inner) != len(processes):
        msg = "processes simulated together must be of one kind"
        raise SpecError(msg)
    names = ("K", "T_prop", "T1", "tau")
    return InnerProcess(**{n: np.array([float(getattr(p, n)) for p in inner]) for n in names})


def _steady(response: MrftResponse) -> tuple[Array, Array, NDArray[np.bool_]]:
    """Mean period and half peak-to-peak of the last STEADY_CYCLES cycles, and whether settled.

    Settled: at least SETTLE_CYCLES cycles before them, and their amplitudes within
    SETTLED_SPREAD of each other.
    """
    t = response.t
    rows_y, rows_u = np.atleast_2d(response.y), np.atleast_2d(response.u)
    n = rows_y.shape[0]
    period, amplitude = np.full(n, np.nan), np.full(n, np.nan)
    settled = np.zeros(n, dtype=bool)
    for i, (y, u) in enumerate(zip(rows_y, rows_u, strict=True)):
        edges = np.flatnonzero(u[1:] > u[:-1]) + 1
        if edges.size < SETTLE_CYCLES + STEADY_CYCLES + 1:
            continue
        last = edges[-(STEADY_CYCLES + 1) :]
        halves = np.array([np.ptp(y[a:b]) / 2 for a, b in itertools.pairwise(last)])
        period[i] = float(np.mean(np.diff(t[last])))
        amplitude[i] = float(np.mean(halves))
        settled[i] = bool(np.ptp(halves) <= SETTLED_SPREAD * amplitude[i] and amplitude[i] > 0)
    return period, amplitude, settled


# -- building ---------------------------------------------------------------------------


def _entries(
    first_id: int,
    processes: Sequence[InnerProcess | LateralProcess],
    gains: Sequence[Mapping[str, PidGains]],
    scales: tuple[Array, Array, Array],
) -> tuple[ClassEntry, ...]:
    s, period, w0 = scales
    return tuple(
        ClassEntry(first_id + k, p, float(w0[k]), float(period[k]), float(s[k]), dict(gains[k]))
        for k, p in enumerate(processes)
    )


def _note(progress: Progress | None, text: str) -> None:
    if progress is not None:
        progress(text)


def inner_classes(
    per_axis: int = 6, j_star: float = J_STAR, beta: float = MRFT_BETA
) -> Classes[InnerProcess]:
    """The inner classes: greedy set cover of a ``per_axis`` grid of the inner box."""
    return discretise(joint_cost(INNER_BOX.inner_processes(INNER_BOX.grid(per_axis)), beta), j_star)


def build_inner_table(
    per_axis: int = 6,
    j_star: float = J_STAR,
    beta: float = MRFT_BETA,
    law: Law = INNER_LAW,
    progress: Progress | None = None,
    simulator: Simulator = simulate_mrft,
) -> ClassTable:
    """The inner class table from a ``per_axis`` grid of the inner box (module docstring)."""
    start = time.perf_counter()
    _note(progress, f"inner classes: joint cost of {per_axis**INNER_BOX.dimension} candidates")
    classes = inner_classes(per_axis, j_star, beta)
    members = list(classes.members)
    processes = classes.processes
    _note(progress, f"inner classes: {len(members)}; simulating their MRFT cycles")
    with np.errstate(over="ignore", divide="ignore", invalid="ignore", under="ignore"):
        scales = amplitude_scales(processes, beta, law, simulator=simulator)
    gains = [{"pd": classes.candidates.gains[m]} for m in members]
    cost = clipped_costs(classes.candidates.deterioration[np.ix_(members, members)])
    group = ClassGroup(None, beta, None, _entries(0, processes, gains, scales), cost, classes)
    return ClassTable("inner", j_star, law, (group,), time.perf_counter() - start)


def build_lateral_table(
    inner_table: ClassTable,
    per_axis: int = 8,
    beta_per_axis: int = 3,
    j_star: float = J_STAR,
    law: Law = LATERAL_LAW,
    progress: Progress | None = None,
    beta: float | None = None,
    cover: float = LATERAL_COVER,
    workers: int = 1,
    simulator: Simulator = simulate_mrft,
) -> ClassTable:
    """The lateral class table: one group per inner class (:mod:`.lateral_classes`).

    ``beta`` given holds every group's lateral beta there instead of the min-max. The
    candidates are covered at ``cover`` (tighter than ``j_star``: between the grid
    points the lateral joint cost rises faster than the inner one). ``workers`` > 1
    builds the groups in that many processes (the result is the same).
    """
    if inner_table.domain != "inner":
        msg = "the lateral class table is built on the inner class table"
        raise SpecError(msg)
    if not 1 <= workers <= MAX_WORKERS:
        msg = f"the lateral classes take 1 to {MAX_WORKERS} worker processes, got {workers}"
        raise SpecError(msg)
    start = time.perf_counter()
    jobs: list[_GroupJob] = []
    for k, entry in enumerate(inner_table.classes):
        inner = entry.process
        if not isinstance(inner, InnerProcess):
            msg = "the inner class table holds a lateral process"
            raise SpecError(msg)
        gains = entry.gains["pd"]
        jobs.append(
            _GroupJob(k, inner, gains, per_axis, beta_per_axis, cover, beta, law, simulator)
        )
    n = len(jobs)
    if workers == 1 or n == 1:
        built = []
        for job in jobs:
            _note(progress, f"lateral classes of inner class {job.inner_class} of {n}")
            built.append(job())
    else:
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor, as_completed

        context = multiprocessing.get_context("spawn")
        results: dict[int, ClassGroup] = {}
        with ProcessPoolExecutor(min(workers, n), mp_context=context) as pool:
            futures = {pool.submit(job): job.inner_class for job in jobs}
            for future in as_completed(futures):
                results[futures[future]] = future.result()
                _note(progress, f"lateral classes: {len(results)} of {n} inner classes done")
        built = [results[k] for k in range(n)]
    groups: list[ClassGroup] = []
    next_id = 0
    for group in built:
        entries = tuple(replace(c, id=next_id + i) for i, c in enumerate(group.classes))
        groups.append(replace(group, classes=entries))
        next_id += len(entries)
    return ClassTable("lateral", j_star, law, tuple(groups), time.perf_counter() - start)


@dataclass(frozen=True)
class _GroupJob:
    """The lateral group of one inner class, as a picklable call (ids from 0)."""

    inner_class: int
    inner: InnerProcess
    inner_gains: PidGains
    per_axis: int
    beta_per_axis: int
    cover: float
    beta: float | None
    law: Law
    simulator: Simulator

    def __call__(self) -> ClassGroup:
        with np.errstate(over="ignore", divide="ignore", invalid="ignore", under="ignore"):
            found = lateral_group(
                self.inner_class, self.inner, self.inner_gains, per_axis=self.per_axis,
                beta_per_axis=self.beta_per_axis, j_star=self.cover, beta=self.beta,
            )  # fmt: skip
            return _lateral_group(found, 0, self.law, self.simulator)


def _lateral_group(
    found: LateralGroup, first_id: int, law: Law, simulator: Simulator = simulate_mrft
) -> ClassGroup:
    classes = found.classes
    members = list(classes.members)
    cascades = classes.processes
    beta = found.beta.beta
    gains = [
        {
            "pd": classes.candidates.gains[m],
            "pid": optimal_tuning(c, "pid", "ramp").gains,
        }
        for m, c in zip(members, cascades, strict=True)
    ]
    scales = amplitude_scales(cascades, beta, law, simulator=simulator)
    outer = [c.outer for c in cascades]
    cost = clipped_costs(classes.candidates.deterioration[np.ix_(members, members)])
    entries = _entries(first_id, outer, gains, scales)
    return ClassGroup(found.inner_class, beta, found.inner_gains, entries, cost, found)


@dataclass(frozen=True)
class Grids(Result):
    """Points per axis of a build: inner candidates, lateral candidates, lateral beta grid.

    ``lateral_beta_per_axis`` ``None`` holds every lateral beta at -0.73 (no min-max).
    """

    inner_per_axis: int
    lateral_per_axis: int
    lateral_beta_per_axis: int | None


#: The class tables of ``dnnmrft train`` and of ``train --quick`` (tests).
FULL = Grids(8, 12, 3)
QUICK = Grids(2, 1, None)


def inner_table_for(
    quick: bool, progress: Progress | None = None, simulator: Simulator = simulate_mrft
) -> ClassTable:
    """The inner class table of ``dnnmrft train`` (``quick``: the coarse grid)."""
    grids = QUICK if quick else FULL
    return build_inner_table(per_axis=grids.inner_per_axis, progress=progress, simulator=simulator)


def lateral_table_for(
    inner: ClassTable,
    quick: bool,
    progress: Progress | None = None,
    workers: int | None = None,
    simulator: Simulator = simulate_mrft,
) -> ClassTable:
    """The lateral class table of ``dnnmrft train`` on ``inner``'s classes.

    The groups are built in ``workers`` processes (default: both cores for the full
    build, one for the quick one, where starting workers costs more than it saves).
    """
    grids = QUICK if quick else FULL
    beta_axis = grids.lateral_beta_per_axis
    return build_lateral_table(
        inner,
        per_axis=grids.lateral_per_axis,
        beta_per_axis=beta_axis or 1,
        progress=progress,
        beta=MRFT_BETA if beta_axis is None else None,
        workers=(1 if quick else 2) if workers is None else workers,
        simulator=simulator,
    )


def build_tables(
    quick: bool,
    progress: Progress | None = None,
    workers: int | None = None,
    simulator: Simulator = simulate_mrft,
) -> tuple[ClassTable, ClassTable]:
    """The inner and lateral class tables of ``dnnmrft train`` (``quick``: coarse grids).

    ``simulator`` measures the amplitude scales (any simulator with the signature and
    results of :func:`simulate_mrft`).
    """
    inner = inner_table_for(quick, progress, simulator)
    return inner, lateral_table_for(inner, quick, progress, workers, simulator)


def write_class_table(table: ClassTable, path: Path) -> None:
    """Write ``table`` as JSON to ``path`` atomically."""
    write_text_atomic(Path(path), to_json(table.to_dict()) + "\n")
