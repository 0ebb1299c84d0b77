"""The class tables the network picks from (``models/inner_classes.json``, lateral too).

A table holds, per class: its normalised process (``|G(j W0)| = 1`` at the domain's
MRFT beta), the test frequency ``W0``, the simulated period, the exact amplitude scale
``s_k``, the optimal normalised gains per controller structure, and the joint-cost
matrix between the classes (``inf`` clipped to :data:`COST_CLIP`). The inner table has
one group of classes at beta -0.73; the lateral table one group per inner class, each
with its own beta and the inner class's normalised PD (:mod:`.lateral_classes`).

``s_k = h |G_k(j W0)| / a_sim,k`` (method notes section 5) is measured by the package's
batched MRFT simulator (:func:`~dnnmrft_cli.mrft.simulator.simulate_mrft`) under the
planned law (hold 20 ms; confirmation 5 samples inner, 10 lateral; 1 kHz), all classes
of a group in one batch, from rest for :data:`SETTLE_CYCLES` cycles and then
:data:`STEADY_CYCLES` more; the amplitude is the mean half peak-to-peak of ``y`` over
those last cycles (between rising edges of the relay), which must agree within 1 %.
At run time ``|G(j W0)| = s_k a0 / h``.

JSON (schema ``dnnmrft.classes/1``)::

    {"schema", "domain": "inner", "beta", "j_star", "law": {"hold_time_s",
     "confirm_samples", "rate_hz"}, "classes": [{"id", "process": {"K", "T_prop", "T1",
     "tau"}, "W0", "period_s", "s", "gains": {"pd": {"kp", "ki", "kd"}}}], "joint_cost"}
    {"schema", "domain": "lateral", "j_star", "law", "groups": [{"inner_class", "beta",
     "inner_gains", "classes": [... "process": {"K", "T2", "tau"}, "gains": {"pd", "pid"}],
     "joint_cost"}]}

Lateral class ids are global (consecutive over the groups).
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dnnmrft_cli.errors import DnnMrftError, ModelFileError, ResultFormatError, SpecError
from dnnmrft_cli.identification.classes import J_STAR, Classes, discretise
from dnnmrft_cli.identification.domains import INNER_BOX, DomainName
from dnnmrft_cli.identification.joint_cost import (
    MRFT_BETA,
    OUTER_CONSTRAINTS,
    joint_cost,
    mrft_frequency,
    optimal_tuning,
)
from dnnmrft_cli.identification.lateral_classes import LateralGroup, lateral_group
from dnnmrft_cli.json_files import json_object, read_json_object
from dnnmrft_cli.mrft.law import MrftParameters
from dnnmrft_cli.mrft.simulator import MrftResponse, simulate_mrft
from dnnmrft_cli.plant.cascade import LateralCascade
from dnnmrft_cli.plant.controller import PidGains
from dnnmrft_cli.plant.models import InnerProcess, LateralProcess
from dnnmrft_cli.serialise import Result, to_json
from dnnmrft_cli.staging import write_text_atomic
from dnnmrft_cli.tuning.cascade import INNER_CONSTRAINTS
from dnnmrft_cli.tuning.optimal import Constraints

__all__ = [
    "COST_CLIP",
    "INNER_LAW",
    "LATERAL_LAW",
    "SCHEMA",
    "ClassEntry",
    "ClassGroup",
    "ClassTable",
    "Grids",
    "Law",
    "amplitude_scales",
    "build_inner_table",
    "build_lateral_table",
    "build_tables",
    "class_cascade",
    "class_table_from_bytes",
    "class_table_of",
    "load_class_table",
    "lowest_cost_class",
    "write_class_table",
]

SCHEMA = "dnnmrft.classes/1"
#: Joint costs above this (an unstable pairing is ``inf``) are stored as this.
COST_CLIP = 1000.0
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
#: Controller structures stored per domain.
STRUCTURES: dict[DomainName, tuple[str, ...]] = {"inner": ("pd",), "lateral": ("pd", "pid")}
Progress = Callable[[str], None]
#: An MRFT simulator with the signature of :func:`simulate_mrft` (called with ``dt`` and
#: ``duration`` as keywords).
Simulator = Callable[..., MrftResponse]
Array = NDArray[np.float64]


@dataclass(frozen=True)
class Law(Result):
    """The MRFT law the amplitude scales were simulated with (the planned flight law)."""

    hold_time_s: float
    confirm_samples: int
    rate_hz: float

    def parameters(self, beta: float, h: float = 1.0) -> MrftParameters:
        """The law's :class:`MrftParameters` at ``beta`` and relay amplitude ``h``."""
        return MrftParameters(
            beta=beta, h=h, hold_time_s=self.hold_time_s, confirm_samples=self.confirm_samples
        )


#: Inner loops (roll, pitch; the table serves altitude too): hold 20 ms, confirm 5 at 1 kHz.
INNER_LAW = Law(0.02, 5, 1000.0)
#: Lateral loops (x, y): hold 20 ms, confirm 10 at 1 kHz.
LATERAL_LAW = Law(0.02, 10, 1000.0)


@dataclass(frozen=True)
class ClassEntry(Result):
    """One class: normalised process, test frequency, simulated period, ``s_k``, gains.

    ``process`` is the inner process, or for a lateral class the outer process (its
    ``K`` normalised through the group's inner loop). ``gains`` maps a structure
    (``pd``, ``pid``) to the optimal normalised controller.
    """

    id: int
    process: InnerProcess | LateralProcess
    W0: float
    period_s: float
    s: float
    gains: Mapping[str, PidGains]

    def to_dict(self) -> dict[str, Any]:
        """The class as in the table's JSON (the process without its ``kind``)."""
        names = ("K", *type(self.process).LAGS, "tau")
        return {
            "id": self.id,
            "process": {n: float(getattr(self.process, n)) for n in names},
            "W0": self.W0,
            "period_s": self.period_s,
            "s": self.s,
            "gains": {k: g.to_dict() for k, g in self.gains.items()},
        }


@dataclass(frozen=True)
class ClassGroup(Result):
    """Classes sharing one MRFT beta: the whole inner table, or one inner class's lateral ones.

    ``inner_class`` and ``inner_gains`` (the inner class's normalised PD) are ``None``
    for the inner domain. ``joint_cost[i, j]`` is ``J(i, j)`` between the group's classes
    (clipped to :data:`COST_CLIP` in built and loaded tables).
    """

    inner_class: int | None
    beta: float
    inner_gains: PidGains | None
    classes: tuple[ClassEntry, ...]
    joint_cost: Array
    #: What the classes came from (built tables only; not in the JSON): the inner cover,
    #: or the lateral group with its beta choice.
    found: Classes[Any] | LateralGroup | None = field(
        default=None, compare=False, metadata={"json": False}
    )


@dataclass(frozen=True)
class ClassTable(Result):
    """A domain's class table (module docstring). ``seconds`` is the build time (not in JSON)."""

    SCHEMA = SCHEMA

    domain: DomainName
    j_star: float
    law: Law
    groups: tuple[ClassGroup, ...]
    seconds: float = field(default=math.nan, compare=False, metadata={"json": False})

    @property
    def beta(self) -> float | None:
        """The inner table's beta; ``None`` for the lateral table (one per group)."""
        return self.groups[0].beta if self.domain == "inner" else None

    @property
    def classes(self) -> tuple[ClassEntry, ...]:
        """Every class, in id order."""
        return tuple(c for g in self.groups for c in g.classes)

    @property
    def joint_cost(self) -> Array:
        """``(N, N)`` over all classes; between lateral groups :data:`COST_CLIP`."""
        n = len(self.classes)
        out = np.full((n, n), COST_CLIP)
        start = 0
        for group in self.groups:
            m = len(group.classes)
            out[start : start + m, start : start + m] = group.joint_cost
            start += m
        return out

    def group(self, inner_class: int) -> ClassGroup:
        """The lateral group of ``inner_class``."""
        for g in self.groups:
            if g.inner_class == inner_class:
                return g
        msg = f"the lateral class table has no group for inner class {inner_class}"
        raise SpecError(msg)

    def group_of(self, class_id: int) -> ClassGroup:
        """The group holding class ``class_id``."""
        for g in self.groups:
            if any(c.id == class_id for c in g.classes):
                return g
        msg = f"the {self.domain} class table has no class {class_id}"
        raise SpecError(msg)

    @classmethod
    def from_dict(cls, obj: object, where: str = "") -> ClassTable:  # type: ignore[override]
        """The table in a ``dnnmrft.classes/1`` object, every field and range checked.

        The table's own reader (that of :func:`load_class_table`, whose errors are
        :class:`ModelFileError`); here the one error of results,
        :class:`~dnnmrft_cli.errors.ResultFormatError`, naming ``where``.
        """
        where = where or "class table"
        if not isinstance(obj, dict):
            msg = f"{where}: expected a class table object, got a {type(obj).__name__}"
            raise ResultFormatError(msg)
        try:
            return _parse(obj)
        except (DnnMrftError, KeyError, TypeError, ValueError, AttributeError) as err:
            msg = f"{where}: {_problem(err)}"
            raise ResultFormatError(msg) from err

    def to_dict(self) -> dict[str, Any]:
        """The table's JSON object (module docstring)."""
        out: dict[str, Any] = {"schema": SCHEMA, "domain": self.domain}
        if self.domain == "inner":
            group = self.groups[0]
            out.update(beta=group.beta, j_star=self.j_star, law=self.law.to_dict())
            out.update(classes=[c.to_dict() for c in group.classes])
            out["joint_cost"] = _clipped(group.joint_cost).tolist()
            return out
        out.update(j_star=self.j_star, law=self.law.to_dict())
        out["groups"] = [
            {
                "inner_class": g.inner_class,
                "beta": g.beta,
                "inner_gains": g.inner_gains.to_dict() if g.inner_gains else None,
                "classes": [c.to_dict() for c in g.classes],
                "joint_cost": _clipped(g.joint_cost).tolist(),
            }
            for g in self.groups
        ]
        return out


def lowest_cost_class(
    process: InnerProcess | LateralCascade,
    group: ClassGroup,
    constraints: Constraints | None = None,
) -> int:
    """The id of the class of ``group`` whose controller costs ``process`` the least.

    The cost is training's (:func:`~dnnmrft_cli.identification.dataset.class_costs`):
    the ISE of the class's normalised PD on ``process`` normalised at the group's beta,
    over ``process``'s own optimum. ``constraints`` default to those the classes were
    tuned in: the inner loop's phase-margin box for an inner process, the outer loop's
    for a cascade (:func:`~dnnmrft_cli.identification.joint_cost.optimal_tuning`). The
    class of a stored identification that names none (``identify``, ``plan``) and the
    evaluation's true class are this one.
    """
    from dnnmrft_cli.identification.dataset import class_costs

    if constraints is None:
        lateral = isinstance(process, LateralCascade)
        constraints = OUTER_CONSTRAINTS if lateral else INNER_CONSTRAINTS
    gains = [c.gains["pd"] for c in group.classes]
    costs = class_costs([process], gains, group.beta, constraints)
    return int(group.classes[int(np.argmin(costs[0]))].id)


def _clipped(matrix: Array) -> Array:
    return np.asarray(np.minimum(np.nan_to_num(matrix, nan=COST_CLIP, posinf=COST_CLIP), COST_CLIP))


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
    cost = _clipped(classes.candidates.deterioration[np.ix_(members, members)])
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
    cost = _clipped(classes.candidates.deterioration[np.ix_(members, members)])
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


# -- files ------------------------------------------------------------------------------


def write_class_table(table: ClassTable, path: Path) -> None:
    """Write ``table`` as JSON to ``path`` atomically."""
    write_text_atomic(Path(path), to_json(table.to_dict()) + "\n")


def load_class_table(path: Path, domain: DomainName | None = None) -> ClassTable:
    """The class table in ``path``, validated; :class:`ModelFileError` on anything wrong.

    ``domain`` given, the table must be of that domain.
    """
    path = Path(path)
    return class_table_of(read_json_object(path, "class table", ModelFileError), path, domain)


def class_table_from_bytes(data: bytes, path: Path, domain: DomainName | None = None) -> ClassTable:
    """The class table in ``data`` (the checked bytes of the model file ``path``)."""
    where = f"class table {path}"
    return class_table_of(json_object(data, where, ModelFileError), path, domain)


def class_table_of(
    data: dict[str, Any], path: Path, domain: DomainName | None = None
) -> ClassTable:
    """The class table of the JSON object ``data`` read from ``path``, validated."""
    try:
        table = _parse(data)
    except (DnnMrftError, KeyError, TypeError, ValueError, AttributeError) as err:
        msg = f"class table {path} is not valid: {_problem(err)}"
        raise ModelFileError(msg) from err
    if domain is not None and table.domain != domain:
        msg = f"class table {path} is of the {table.domain} domain, not {domain}"
        raise ModelFileError(msg)
    return table


def _problem(err: Exception) -> str:
    """What is wrong in a class table, in one line."""
    return f"missing {err}" if isinstance(err, KeyError) else str(err).splitlines()[0]


class _InvalidError(ValueError):
    """One thing wrong in a class table (becomes a ModelFileError)."""


def _parse(data: dict[str, Any]) -> ClassTable:
    if data.get("schema") != SCHEMA:
        msg = f"schema is {data.get('schema')!r}, expected {SCHEMA!r}"
        raise _InvalidError(msg)
    domain = data["domain"]
    if domain not in STRUCTURES:
        msg = f"domain is {domain!r}, expected 'inner' or 'lateral'"
        raise _InvalidError(msg)
    j_star = _number(data["j_star"], "j_star", 1.0, 10.0)
    law_data = _mapping(data["law"], "law")
    confirm = law_data["confirm_samples"]
    if isinstance(confirm, bool) or not isinstance(confirm, int) or not 1 <= confirm <= 1000:
        msg = f"law confirm_samples must be an integer in [1, 1000], got {confirm!r}"
        raise _InvalidError(msg)
    law = Law(
        _number(law_data["hold_time_s"], "law hold_time_s", 0.0, 1.0),
        confirm,
        _number(law_data["rate_hz"], "law rate_hz", 1.0, 1e6),
    )
    if domain == "inner":
        group = _group(data, None, domain, 0, inner_class=None)
        return ClassTable("inner", j_star, law, (group,))
    raw_groups = data["groups"]
    if not isinstance(raw_groups, list) or not raw_groups:
        msg = "groups must be a non-empty list"
        raise _InvalidError(msg)
    groups: list[ClassGroup] = []
    next_id = 0
    for raw in raw_groups:
        g = _mapping(raw, "group")
        inner_class = g["inner_class"]
        if isinstance(inner_class, bool) or not isinstance(inner_class, int) or inner_class < 0:
            msg = f"inner_class must be an integer >= 0, got {inner_class!r}"
            raise _InvalidError(msg)
        if any(x.inner_class == inner_class for x in groups):
            msg = f"inner class {inner_class} has two groups"
            raise _InvalidError(msg)
        gains = _gains(g["inner_gains"], f"inner_gains of group {inner_class}")
        groups.append(_group(g, gains, domain, next_id, inner_class=inner_class))
        next_id += len(groups[-1].classes)
    return ClassTable("lateral", j_star, law, tuple(groups))


def _group(
    data: Mapping[str, Any],
    inner_gains: PidGains | None,
    domain: DomainName,
    first_id: int,
    *,
    inner_class: int | None,
) -> ClassGroup:
    beta = _number(data["beta"], "beta", -0.999, 0.999)
    raw = data["classes"]
    if not isinstance(raw, list) or not raw:
        msg = "classes must be a non-empty list"
        raise _InvalidError(msg)
    entries = tuple(_entry(c, domain, first_id + k) for k, c in enumerate(raw))
    n = len(entries)
    try:
        cost = np.array(data["joint_cost"], dtype=float)
    except (TypeError, ValueError) as err:
        msg = "joint_cost must be a square matrix of numbers"
        raise _InvalidError(msg) from err
    if cost.shape != (n, n):
        msg = f"joint_cost must be {n} x {n} (one row per class), got shape {cost.shape}"
        raise _InvalidError(msg)
    if not np.all(np.isfinite(cost) & (cost >= 0) & (cost <= COST_CLIP)):
        msg = f"joint_cost values must lie in [0, {COST_CLIP:g}]"
        raise _InvalidError(msg)
    if not np.allclose(np.diag(cost), 1.0, rtol=1e-9):
        msg = "joint_cost must be 1 on its diagonal (a class's own controller)"
        raise _InvalidError(msg)
    return ClassGroup(inner_class, beta, inner_gains, entries, cost)


def _entry(raw: object, domain: DomainName, expected_id: int) -> ClassEntry:
    data = _mapping(raw, "class")
    class_id = data["id"]
    if class_id != expected_id or isinstance(class_id, bool):
        msg = f"class ids must run 0, 1, ... in order; expected {expected_id}, got {class_id!r}"
        raise _InvalidError(msg)
    kind = InnerProcess if domain == "inner" else LateralProcess
    values = _mapping(data["process"], f"process of class {class_id}")
    names = ("K", *kind.LAGS, "tau")
    if set(values) != set(names):
        msg = f"process of class {class_id} must have exactly {', '.join(names)}"
        raise _InvalidError(msg)
    process = kind(
        **{n: _number(values[n], f"{n} of class {class_id}", 0.0, math.inf) for n in names}
    )
    gains_data = _mapping(data["gains"], f"gains of class {class_id}")
    wanted = STRUCTURES[domain]
    if set(gains_data) != set(wanted):
        msg = f"gains of class {class_id} must be given for {', '.join(wanted)}"
        raise _InvalidError(msg)
    gains = {k: _gains(gains_data[k], f"{k} gains of class {class_id}") for k in wanted}
    return ClassEntry(
        class_id,
        process,
        _number(data["W0"], f"W0 of class {class_id}", 1e-6, 1e6),
        _number(data["period_s"], f"period_s of class {class_id}", 1e-6, 1e6),
        _number(data["s"], f"s of class {class_id}", 1e-3, 1e3),
        gains,
    )


def _gains(raw: object, what: str) -> PidGains:
    data = _mapping(raw, what)
    if set(data) != {"kp", "ki", "kd"}:
        msg = f"{what} must have exactly kp, ki, kd"
        raise _InvalidError(msg)
    return PidGains(
        *(_number(data[k], f"{what} {k}", 0.0, PidGains.MAX_GAIN) for k in ("kp", "ki", "kd"))
    )


def _mapping(raw: object, what: str) -> Mapping[str, Any]:
    if not isinstance(raw, dict):
        msg = f"{what} must be a JSON object"
        raise _InvalidError(msg)
    return raw


def _number(raw: object, what: str, lo: float, hi: float) -> float:
    if isinstance(raw, bool) or not isinstance(raw, int | float):
        msg = f"{what} must be a number, got {raw!r}"
        raise _InvalidError(msg)
    value = float(raw)
    if not (math.isfinite(value) and lo <= value <= hi):
        msg = f"{what} must be a finite number in [{lo:g}, {hi:g}], got {value:g}"
        raise _InvalidError(msg)
    return value
