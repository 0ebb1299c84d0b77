"""Identify a log and store what it found: :func:`identify` (``dnnmrft identify``)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

from dnnmrft_cli.identification.identify import IdentificationModels
from dnnmrft_cli.identification.identify_log import Identification, identify_log
from dnnmrft_cli.loops import LOOPS, loop_named
from dnnmrft_cli.mrft.inspection import Inspection
from dnnmrft_cli.mrft.segments import MrftSegment
from dnnmrft_cli.plant.digital import DigitalController
from dnnmrft_cli.plant.models import InnerProcess
from dnnmrft_cli.progress import Steps
from dnnmrft_cli.workspace import Workspace, WorkspaceLike

__all__ = ["identify"]


def _rates(spec: str | float | Mapping[str, float] | None) -> dict[str, float] | None:
    """``controller_rate`` as rates per loop name (``None``: the log's own)."""
    if spec is None:
        return None
    names = tuple(each.name for each in LOOPS)
    if isinstance(spec, str):
        return DigitalController.parse_rates(spec, names)
    given = spec if isinstance(spec, Mapping) else dict.fromkeys(names, spec)
    # each checked as a controller's rate is (a number of Hz in its range)
    return {
        loop_named(k).name: float(DigitalController(v).rate_hz or 0.0) for k, v in given.items()
    }


def identify(
    source: str | Path | Inspection | MrftSegment,
    *,
    loops: str | Sequence[str] = "all",
    profile: str | None = None,
    workspace: WorkspaceLike = None,
    models: IdentificationModels | str | Path | None = None,
    write: bool = True,
    steps: Steps | None = None,
    controller_rate: str | float | Mapping[str, float] | None = None,
) -> Identification:
    """Identify every usable MRFT segment of a log and store one result per loop.

    ``source`` is a log path, an :class:`~dnnmrft_cli.mrft.inspection.Inspection` of
    one, or one :class:`~dnnmrft_cli.mrft.segments.MrftSegment` (its ``loop`` named).
    ``workspace`` (a :class:`~dnnmrft_cli.workspace.Workspace` or a folder; default: the
    usual one) supplies the inner loop of a lateral segment whose inner loop is not in
    the log, and receives the results when ``write``; nothing is written unless every
    segment asked for was identified. With ``write=False`` and no ``workspace`` given,
    no workspace is read or written at all. ``models`` are loaded models or their
    folder (default: the installed ones). ``steps`` hears of each stage.
    ``controller_rate`` (Hz: one for every loop, per loop, or ``"roll=500,y=250"``) is the
    rate of the controller that flew each test, where the log's own (its parameters, its
    profile, else the command's updates: ``dnnmrft inspect``) is not to be taken.
    """
    rates = _rates(controller_rate)
    space = None if workspace is None and not write else Workspace.of(workspace)
    if space is not None and write:
        space.check_writable()

    def stored_inner(loop: str) -> tuple[InnerProcess, int | None] | None:
        record = None if space is None else space.find_identification(loop)
        if record is None or not isinstance(record.process, InnerProcess):
            return None
        return record.process, record.class_id

    result = identify_log(
        source, loops=loops, profile=profile, models=models, inner_from=stored_inner,
        inner_where="" if space is None else f"the workspace {space.root}/", steps=steps,
        controller_rates=rates,
    )  # fmt: skip
    if space is not None and write:
        for record in result.records():
            space.write_identification(record)
    return result
