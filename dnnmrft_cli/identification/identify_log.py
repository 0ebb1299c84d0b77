"""``dnnmrft identify``: every MRFT segment of a log identified, and the workspace updated.

Inner loops are identified first, so that a lateral loop (x, y) uses the inner loop it
acts through from the same log; without one there, the workspace's latest
identification of that inner loop is used (the result says which), and without either
the lateral loop cannot be identified (:class:`MissingResultError`, exit 4).

The workspace keeps one identification per loop (``identification/<loop>.json``, the
last segment of that loop in the log). Nothing is written unless every segment asked
for was identified: a failed run never replaces good results.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from dnnmrft_cli.errors import MissingResultError, NothingUsableError, SpecError, WorkspaceError
from dnnmrft_cli.identification.identify import (
    IdentificationModels,
    LoopIdentification,
    identify_segment,
)
from dnnmrft_cli.logs.log_file import LogReference, log_reference
from dnnmrft_cli.loops import LATERAL_LOOPS, LOOP_CHANNELS, LOOPS, find_loop
from dnnmrft_cli.mrft.inspection import MIN_STEADY_CYCLES, Inspection, inspect_log
from dnnmrft_cli.mrft.segments import MrftSegment
from dnnmrft_cli.plant.models import InnerProcess
from dnnmrft_cli.progress import Steps, counted
from dnnmrft_cli.serialise import Result
from dnnmrft_cli.workspace import Workspace

__all__ = ["IDENTIFY_SCHEMA", "Identification", "LogReference", "identify"]

IDENTIFY_SCHEMA = "dnnmrft.identify/1"
#: Lateral loop -> the inner loop it acts through.
INNER_OF = {loop.name: loop.inner for loop in LOOPS if loop.inner is not None}


@dataclass(frozen=True)
class Identification(Result):
    """``dnnmrft.identify/1``: every loop identified in one log."""

    SCHEMA = IDENTIFY_SCHEMA

    log: LogReference
    loops: tuple[LoopIdentification, ...]
    notes: tuple[str, ...] = ()


def _wanted(loops: str | Sequence[str]) -> list[str]:
    if isinstance(loops, str):
        loops = [loops]
    names: list[str] = []
    for item in loops:
        if item == "all":
            names.extend(loop.name for loop in LOOPS)
        else:
            found = find_loop(item)
            if found is None:
                known = ", ".join(loop.name for loop in LOOPS)
                msg = f"unknown loop '{item}' (loops: all, {known})"
                raise SpecError(msg)
            names.append(found.name)
    return list(dict.fromkeys(names))


def _log_rate(inspection: Inspection, loop: str) -> float:
    command = LOOP_CHANNELS[loop][1]
    for channel in inspection.channels:
        if channel.name == command and channel.samples >= 2:
            return float(channel.median_rate_hz)
    return math.nan


def _workspace_inner(
    workspace: Workspace, loop: str, models: IdentificationModels
) -> tuple[InnerProcess, int]:
    data = workspace.read_identification(loop)
    try:
        process = InnerProcess.from_dict(dict(data["process"]))
    except (SpecError, KeyError, TypeError, ValueError) as err:
        msg = f"the workspace's {loop} identification holds no SOIPTD process: {err}"
        raise WorkspaceError(msg) from err
    class_id = data.get("class_id")
    if isinstance(class_id, int) and 0 <= class_id < len(models.inner_table.classes):
        return process, class_id
    return process, _lowest_cost_class(process, models)


def _lowest_cost_class(process: InnerProcess, models: IdentificationModels) -> int:
    from dnnmrft_cli.identification.dataset import class_costs
    from dnnmrft_cli.tuning.cascade import INNER_CONSTRAINTS

    table = models.inner_table
    costs = class_costs(
        [process], [c.gains["pd"] for c in table.classes], float(table.beta or -0.73),
        INNER_CONSTRAINTS,
    )  # fmt: skip
    return int(table.classes[int(np.argmin(costs[0]))].id)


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


def identify(
    source: str | Path | Inspection | MrftSegment,
    *,
    loops: str | Sequence[str] = "all",
    profile: str | None = None,
    workspace: Workspace | None = None,
    models: IdentificationModels | str | Path | None = None,
    write: bool = True,
    steps: Steps | None = None,
) -> Identification:
    """Identify every usable MRFT segment of a log (module docstring).

    ``source`` is a log path, an :class:`Inspection` of one, or one
    :class:`MrftSegment` (its ``loop`` named; the result's log is then empty).
    ``workspace`` (default: the usual one) supplies inner loops for lateral segments and
    receives the results when ``write``. ``models`` are loaded models or their folder
    (default: the installed models), read only once the log has segments to identify.
    ``steps`` hears of the reading, the segment search and each loop identified.
    """
    space = workspace or Workspace.resolve(None)
    if write:
        space.check_writable()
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
    loaded = (
        models
        if isinstance(models, IdentificationModels)
        else IdentificationModels.load(None if models is None else Path(models))
    )
    done: dict[str, LoopIdentification] = {}
    results: list[LoopIdentification] = []
    for segment in counted(steps, "identifying", chosen):
        rate = rates.get(segment.loop, math.nan)
        result = _identify_one(segment, loaded, done, space, rate if math.isfinite(rate) else 500.0)
        done[segment.loop] = result
        results.append(result)
    notes = []
    if inspection is not None:
        wanted = _wanted(loops)
        notes = [
            f"{s.loop} segment {s.t_start:.1f}-{s.t_end:.1f} s skipped: {s.n_cycles} steady"
            f" cycles (need {MIN_STEADY_CYCLES})"
            for s in inspection.segments
            if s.loop in wanted and s not in chosen
        ]
    identification = Identification(reference, tuple(results), tuple(notes))
    if write:
        for loop, result in done.items():
            space.write_identification(loop, _workspace_record(result, reference))
    return identification


def _identify_one(
    segment: MrftSegment,
    models: IdentificationModels,
    done: dict[str, LoopIdentification],
    space: Workspace,
    rate: float,
) -> LoopIdentification:
    if segment.loop not in LATERAL_LOOPS:
        return identify_segment(segment, models, log_rate_hz=rate)
    inner_name = str(INNER_OF[segment.loop])
    if inner_name in done:
        return identify_segment(segment, models, inner=done[inner_name], log_rate_hz=rate)
    try:
        process, class_id = _workspace_inner(space, inner_name, models)
    except MissingResultError as err:
        msg = (
            f"the {segment.loop} loop acts through {inner_name}, which is neither in this log"
            f" nor identified in the workspace {space.root}/: identify {inner_name} first"
        )
        raise MissingResultError(msg) from err
    return identify_segment(
        segment, models, inner_process=process, inner_class=class_id, log_rate_hz=rate
    )


def _workspace_record(result: LoopIdentification, log: LogReference) -> dict[str, Any]:
    record = result.to_dict()
    record.pop("loop", None)
    return {**record, "log": log.to_dict(), "source": f"dnnmrft identify {log.path}"}
