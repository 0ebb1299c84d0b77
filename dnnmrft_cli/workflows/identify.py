"""Identify a log and store what it found: :func:`identify` (``dnnmrft identify``)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from dnnmrft_cli.identification.identify import IdentificationModels
from dnnmrft_cli.identification.identify_log import Identification, identify_log
from dnnmrft_cli.mrft.inspection import Inspection
from dnnmrft_cli.mrft.segments import MrftSegment
from dnnmrft_cli.plant.models import InnerProcess
from dnnmrft_cli.progress import Steps
from dnnmrft_cli.workspace import Workspace, WorkspaceLike

__all__ = ["identify"]


def identify(
    source: str | Path | Inspection | MrftSegment,
    *,
    loops: str | Sequence[str] = "all",
    profile: str | None = None,
    workspace: WorkspaceLike = None,
    models: IdentificationModels | str | Path | None = None,
    write: bool = True,
    steps: Steps | None = None,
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
    """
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
    )  # fmt: skip
    if space is not None and write:
        for record in result.records():
            space.write_identification(record)
    return result
