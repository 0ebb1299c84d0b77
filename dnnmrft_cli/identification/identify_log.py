"""Every MRFT segment of a log identified (the stage behind ``dnnmrft identify``).

Inner loops are identified first, so that a lateral loop (x, y) uses the inner loop it
acts through from the same log; without one there, ``inner_from`` supplies an earlier
identification of that inner loop (the workflow layer hands the workspace's), and
without either the lateral loop cannot be identified (:class:`MissingResultError`,
exit 4). This module reads and writes no workspace: :class:`IdentificationRecord` is
what the workspace keeps of one loop (the last segment of that loop in the log).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Self

from dnnmrft_cli.errors import (
    MissingResultError,
    NothingUsableError,
    ProcessError,
    ResultFormatError,
)
from dnnmrft_cli.identification.class_table import lowest_cost_class
from dnnmrft_cli.identification.identify import (
    IdentificationModels,
    LoopIdentification,
    identify_segment,
)
from dnnmrft_cli.logs.log_file import LogReference, log_reference
from dnnmrft_cli.loops import LATERAL_LOOPS, LOOP_CHANNELS, LOOPS, find_loop, loop_named
from dnnmrft_cli.mrft.inspection import MIN_STEADY_CYCLES, Inspection, inspect_log
from dnnmrft_cli.mrft.segments import MrftSegment
from dnnmrft_cli.plant.digital import Derivative
from dnnmrft_cli.plant.models import InnerProcess, LateralProcess, check_process_of
from dnnmrft_cli.progress import Steps, counted
from dnnmrft_cli.serialise import Result, jsonable

__all__ = [
    "IDENTIFICATION_SCHEMA",
    "IDENTIFY_SCHEMA",
    "Identification",
    "IdentificationRecord",
    "InnerSource",
    "LogReference",
    "identify_log",
]

IDENTIFY_SCHEMA = "dnnmrft.identify/3"
IDENTIFICATION_SCHEMA = "dnnmrft.identification/3"
#: The earlier versions still read: /1 before +-inf was written apart from NaN (a ``null``
#: float reads as NaN); /2 before the test's hold was taken out of an inner process's
#: delay (its ``process`` keeps it: ``test_hold_s`` reads as 0, ``test_rate_hz`` as not
#: known).
_IDENTIFY_READS = ("dnnmrft.identify/2", "dnnmrft.identify/1")
_IDENTIFICATION_READS = ("dnnmrft.identification/2", "dnnmrft.identification/1")

#: Where a lateral loop's inner loop comes from when the log has none: the inner loop's
#: name -> its identified process and class (``None``: not identified anywhere).
InnerSource = Callable[[str], "tuple[InnerProcess, int | None] | None"]


@dataclass(frozen=True)
class Identification(Result):
    """``dnnmrft.identify/3``: every loop identified in one log.

    ``profile`` is the profile the log was read with. It is not written in the command's
    output (``None`` after reading that back, and for a segment given alone); the
    workspace's records keep it, so that the report reads the log again as it was read.
    """

    SCHEMA = IDENTIFY_SCHEMA
    READS = _IDENTIFY_READS

    log: LogReference
    loops: tuple[LoopIdentification, ...]
    notes: tuple[str, ...] = ()
    profile: str | None = field(default=None, metadata={"json": False})

    def records(self) -> tuple[IdentificationRecord, ...]:
        """What the workspace keeps: the last identification of each loop, in order."""
        last: dict[str, LoopIdentification] = {}
        for entry in self.loops:
            last[entry.loop] = entry
        source = f"dnnmrft identify {self.log.path}"
        return tuple(
            IdentificationRecord.of(entry, self.log, source, self.profile)
            for entry in last.values()
        )


@dataclass(frozen=True)
class IdentificationRecord(Result):
    """``dnnmrft.identification/3``: one loop's identification as the workspace keeps it.

    ``process`` is the loop's identified process (SOIPTD for an inner loop, lateral for
    x/y); ``class_id`` its class (``None``: not known, as for a process entered by hand
    from a paper's table); ``inner_loop`` the loop a lateral loop acts through; ``log``
    the log it came from (path and sha256; ``None`` when entered by hand); ``source`` the
    command (or the reference) that made it; ``profile`` the profile the log was read
    with (``None``: not known). ``identified`` is the whole
    :class:`LoopIdentification` when ``dnnmrft identify`` made it (its segment, fit and
    tuning), ``None`` for a hand-entered process.

    The file is flat: ``identified``'s own fields when there is one, else ``loop``,
    ``process`` and what else is known, then ``log`` and ``source``.
    """

    SCHEMA = IDENTIFICATION_SCHEMA
    READS = _IDENTIFICATION_READS

    loop: str
    process: InnerProcess | LateralProcess
    class_id: int | None = None
    inner_loop: str | None = None
    log: LogReference | None = None
    source: str = ""
    profile: str | None = None
    identified: LoopIdentification | None = None

    @classmethod
    def of(
        cls,
        identified: LoopIdentification,
        log: LogReference | None,
        source: str,
        profile: str | None = None,
    ) -> Self:
        """The record of one loop ``identify`` identified in ``log``."""
        return cls(
            identified.loop, identified.process, identified.class_id, identified.inner_loop,
            log, source, profile, identified,
        )  # fmt: skip

    def to_dict(self) -> dict[str, Any]:
        """The flat ``dnnmrft.identification/3`` object."""
        if self.identified is None:
            return super().to_dict()
        tail = {"log": jsonable(self.log), "source": self.source, "profile": self.profile}
        return {"schema": self.SCHEMA, **self.identified.to_dict(), **tail}

    @classmethod
    def from_dict(cls, obj: Any, where: str = "") -> Self:  # noqa: ANN401 (any JSON)
        """The record in a flat ``dnnmrft.identification`` object (schema and fields checked).

        An object with an ``mrft`` segment is one ``identify`` wrote (read whole as its
        :class:`LoopIdentification`); any other holds the process and what else is known.
        """
        if isinstance(obj, Mapping) and "mrft" in obj:
            extra = ("schema", "log", "source", "profile")
            tail = _RecordTail.from_dict({k: obj[k] for k in extra if k in obj}, where)
            own = {k: v for k, v in obj.items() if k not in extra}
            identified = LoopIdentification.from_dict(own, where)
            record = cls.of(identified, tail.log, tail.source, tail.profile)
        else:
            record = super().from_dict(obj, where)
        found = find_loop(record.loop)
        if found is None or found.name != record.loop:
            msg = f"{where}: field loop: unknown loop {record.loop!r}"
            raise ResultFormatError(msg)
        try:
            check_process_of(record.loop, record.process)
        except ProcessError as err:
            msg = f"{where}: field process: {err}"
            raise ResultFormatError(msg) from None
        return record


@dataclass(frozen=True)
class _RecordTail(Result):
    """The fields a record adds to its identification (read by the generic reader)."""

    SCHEMA = IDENTIFICATION_SCHEMA
    READS = _IDENTIFICATION_READS

    log: LogReference | None
    source: str = ""
    profile: str | None = None


def _wanted(loops: str | Sequence[str]) -> list[str]:
    if isinstance(loops, str):
        loops = [loops]
    names: list[str] = []
    for item in loops:
        if item == "all":
            names.extend(loop.name for loop in LOOPS)
        else:
            names.append(loop_named(item, also=("all",)).name)
    return list(dict.fromkeys(names))


def _log_rate(inspection: Inspection, loop: str) -> float:
    command = LOOP_CHANNELS[loop][1]
    for channel in inspection.channels:
        if channel.name == command and channel.samples >= 2:
            return float(channel.median_rate_hz)
    return math.nan


def _inner_class(process: InnerProcess, class_id: int | None, models: IdentificationModels) -> int:
    """``class_id`` where the models have it, else the class of lowest cost for ``process``."""
    if class_id is not None and 0 <= class_id < len(models.inner_table.classes):
        return class_id
    return lowest_cost_class(process, models.inner_table.groups[0])


def _segments(inspection: Inspection, wanted: list[str], log: str) -> list[MrftSegment]:
    if not inspection.segments:
        checked = ", ".join(inspection.loops_checked) or "none: no command channel found"
        msg = f"no MRFT segment in {log} (loops searched: {checked})"
        raise NothingUsableError(msg)
    chosen = [s for s in inspection.usable_segments if s.loop in wanted]
    if not chosen:
        found = [s for s in inspection.segments if s.loop in wanted]
        if not found:
            present = ", ".join(sorted({s.loop for s in inspection.segments}))
            msg = f"no MRFT segment of {', '.join(wanted)} in {log} (segments of: {present})"
            raise NothingUsableError(msg)
        short = ", ".join(
            f"{s.loop} {s.t_start:.1f}-{s.t_end:.1f} s has {s.n_cycles}" for s in found
        )
        msg = f"too few steady cycles to identify (need {MIN_STEADY_CYCLES}; {short})"
        raise NothingUsableError(msg)
    return sorted(chosen, key=lambda s: (s.loop in LATERAL_LOOPS, s.t_start))


def identify_log(
    source: str | Path | Inspection | MrftSegment,
    *,
    loops: str | Sequence[str] = "all",
    profile: str | None = None,
    models: IdentificationModels | str | Path | None = None,
    inner_from: InnerSource | None = None,
    inner_where: str = "",
    steps: Steps | None = None,
    controller_rates: Mapping[str, float] | None = None,
) -> Identification:
    """Identify every usable MRFT segment of a log (module docstring).

    ``source`` is a log path, an :class:`Inspection` of one, or one
    :class:`MrftSegment` (its ``loop`` named; the result's log is then empty).
    ``inner_from`` supplies the inner loop of a lateral segment whose inner loop is not
    in the log (``inner_where`` names where it looks, for the message when it has none).
    ``models`` are loaded models or their folder (default: the installed models), read
    only once the log has segments to identify. ``steps`` hears of the reading, the
    segment search and each loop identified. ``controller_rates`` gives, per loop, the
    rate [Hz] of the controller that flew its test (default: the rate the inspection
    read from the log, :attr:`Inspection.controller_rates`, else the log's rate of the
    loop's command; :func:`~.identify.identify_segment`'s ``test_rate_hz``).
    """
    derivatives: dict[str, Derivative] = {}
    if isinstance(source, MrftSegment):
        chosen = [source]
        reference = LogReference("", "")
        rates = {source.loop: 500.0}
        inspection = None
    else:
        inspection = (
            source if isinstance(source, Inspection) else inspect_log(source, profile, steps=steps)
        )
        path = Path(inspection.path)
        chosen = _segments(inspection, _wanted(loops), str(path))
        reference = log_reference(path)
        rates = {s.loop: _log_rate(inspection, s.loop) for s in chosen}
        # the rate each loop's controller ran at, as the log tells it (its parameters,
        # its profile, else the command's updates), where the caller gives none
        told = {r.loop: r.rate_hz for r in inspection.controller_rates if r.rate_hz}
        controller_rates = {**told, **(controller_rates or {})}
        derivatives = {r.loop: r.derivative for r in inspection.controller_rates}
    loaded = (
        models
        if isinstance(models, IdentificationModels)
        else IdentificationModels.load(None if models is None else Path(models))
    )
    done: dict[str, LoopIdentification] = {}
    results: list[LoopIdentification] = []
    for segment in counted(steps, "identifying", chosen):
        rate = rates.get(segment.loop, math.nan)
        result = _identify_one(
            segment, loaded, done, (inner_from, inner_where),
            (
                rate if math.isfinite(rate) else 500.0,
                (controller_rates or {}).get(segment.loop),
                derivatives.get(segment.loop, "measured"),
            ),
        )  # fmt: skip
        done[segment.loop] = result
        results.append(result)
    notes = []
    if inspection is not None:
        wanted = _wanted(loops)
        notes = [*inspection.notes] + [
            f"{s.loop} segment {s.t_start:.1f}-{s.t_end:.1f} s skipped: {s.n_cycles} steady"
            f" cycles (need {MIN_STEADY_CYCLES})"
            for s in inspection.segments
            if s.loop in wanted and s not in chosen
        ]
    profile_used = None if inspection is None else inspection.profile
    return Identification(reference, tuple(results), tuple(notes), profile_used)


def _identify_one(
    segment: MrftSegment,
    models: IdentificationModels,
    done: dict[str, LoopIdentification],
    earlier: tuple[InnerSource | None, str],
    rates: tuple[float, float | None, Derivative],
) -> LoopIdentification:
    rate, test_rate, derivative = rates
    if segment.loop not in LATERAL_LOOPS:
        return identify_segment(
            segment, models, log_rate_hz=rate, test_rate_hz=test_rate, derivative=derivative
        )
    inner_name = LATERAL_LOOPS[segment.loop]
    if inner_name in done:
        return identify_segment(
            segment, models, inner=done[inner_name], log_rate_hz=rate, test_rate_hz=test_rate,
            derivative=derivative,
        )  # fmt: skip
    inner_from, where = earlier
    found = None if inner_from is None else inner_from(inner_name)
    if found is None:
        elsewhere = f" nor identified in {where}" if where else ""
        msg = (
            f"the {segment.loop} loop acts through {inner_name}, which is neither in this log"
            f"{elsewhere}: identify {inner_name} first"
        )
        raise MissingResultError(msg)
    process, class_id = found
    return identify_segment(
        segment, models, inner_process=process,
        inner_class=_inner_class(process, class_id, models), log_rate_hz=rate,
        test_rate_hz=test_rate, derivative=derivative,
    )  # fmt: skip
