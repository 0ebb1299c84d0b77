"""The class tables the network picks from (``models/inner_classes.json``, lateral too).

A table holds, per class: its normalised process (``|G(j W0)| = 1`` at the domain's
MRFT beta), the test frequency ``W0``, the simulated period, the exact amplitude scale
``s_k``, the optimal normalised gains per controller structure, and the joint-cost
matrix between the classes (``inf`` clipped to :data:`COST_CLIP`). The inner table has
one group of classes at beta -0.73; the lateral table one group per inner class, each
with its own beta and the inner class's normalised PD
(:mod:`dnnmrft_cli.training.lateral_classes`).

``s_k = h |G_k(j W0)| / a_sim,k`` (method notes section 5) is measured when the table is
built (:mod:`dnnmrft_cli.training.class_table_build`, under the planned law); at run time
``|G(j W0)| = s_k a0 / h``. This module is the tables' types and reader (what
identification needs), and the lowest-cost class of a process.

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

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dnnmrft_cli.errors import DnnMrftError, ModelFileError, ResultFormatError, SpecError
from dnnmrft_cli.identification.class_costs import COST_CLIP, OUTER_CONSTRAINTS
from dnnmrft_cli.identification.domains import DomainName
from dnnmrft_cli.json_files import json_object, read_json_object
from dnnmrft_cli.mrft.law import MrftParameters
from dnnmrft_cli.plant.cascade import LateralCascade
from dnnmrft_cli.plant.controller import PidGains
from dnnmrft_cli.plant.models import InnerProcess, LateralProcess
from dnnmrft_cli.serialise import Result
from dnnmrft_cli.tuning.cascade import INNER_CONSTRAINTS
from dnnmrft_cli.tuning.optimal import Constraints

__all__ = [
    "INNER_LAW",
    "LATERAL_LAW",
    "SCHEMA",
    "ClassEntry",
    "ClassGroup",
    "ClassTable",
    "Law",
    "class_table_from_bytes",
    "class_table_of",
    "clipped_costs",
    "load_class_table",
    "lowest_cost_class",
]

SCHEMA = "dnnmrft.classes/1"
#: Controller structures stored per domain.
STRUCTURES: dict[DomainName, tuple[str, ...]] = {"inner": ("pd",), "lateral": ("pd", "pid")}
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
    #: What the classes came from (built tables only; not in the JSON): the inner cover
    #: (:class:`~dnnmrft_cli.training.classes.Classes`), or the lateral group with its
    #: beta choice (:class:`~dnnmrft_cli.training.lateral_classes.LateralGroup`).
    found: Any = field(default=None, compare=False, metadata={"json": False})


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
            out["joint_cost"] = clipped_costs(group.joint_cost).tolist()
            return out
        out.update(j_star=self.j_star, law=self.law.to_dict())
        out["groups"] = [
            {
                "inner_class": g.inner_class,
                "beta": g.beta,
                "inner_gains": g.inner_gains.to_dict() if g.inner_gains else None,
                "classes": [c.to_dict() for c in g.classes],
                "joint_cost": clipped_costs(g.joint_cost).tolist(),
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

    The cost is training's (:func:`~dnnmrft_cli.identification.class_costs.class_costs`):
    the ISE of the class's normalised PD on ``process`` normalised at the group's beta,
    over ``process``'s own optimum. ``constraints`` default to those the classes were
    tuned in: the inner loop's phase-margin box for an inner process, the outer loop's
    for a cascade (:func:`~dnnmrft_cli.training.joint_cost.optimal_tuning`). The
    class of a stored identification that names none (``identify``, ``plan``) and the
    evaluation's true class are this one.
    """
    from dnnmrft_cli.identification.class_costs import class_costs

    if constraints is None:
        lateral = isinstance(process, LateralCascade)
        constraints = OUTER_CONSTRAINTS if lateral else INNER_CONSTRAINTS
    gains = [c.gains["pd"] for c in group.classes]
    costs = class_costs([process], gains, group.beta, constraints)
    return int(group.classes[int(np.argmin(costs[0]))].id)


def clipped_costs(matrix: Array) -> Array:
    """``matrix`` with NaN and values above :data:`COST_CLIP` (``inf``) stored as the clip."""
    return np.asarray(np.minimum(np.nan_to_num(matrix, nan=COST_CLIP, posinf=COST_CLIP), COST_CLIP))


# -- files ------------------------------------------------------------------------------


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
