"""The options several commands share (``--workspace``, ``--json``, ``--quiet``...).

Each command's declaration lives with its command (``tune_commands``, ``plan_command``...);
the options they have in common are written once here. Only typer is imported: the
command modules import this at start-up.
"""

from __future__ import annotations

from typing import Annotated

import typer

from dnnmrft_cli.cli.output import set_quiet

__all__ = ["JsonOpt", "LoopOpt", "ModelsOpt", "ProfileOpt", "QuietOpt", "WorkspaceOpt"]

WorkspaceOpt = Annotated[
    str | None,
    typer.Option(
        "--workspace",
        help="Results folder (default ./dnnmrft_results, or $DNNMRFT_WORKSPACE).",
        show_default=False,
    ),
]
ProfileOpt = Annotated[
    str | None,
    typer.Option(
        help="Built-in profile (dnnmrft, mavros, px4, ardupilot) or a TOML file "
        "(default: picked from the log's format and topics).",
        show_default=False,
    ),
]
ModelsOpt = Annotated[
    str | None,
    typer.Option(
        help="Folder of the networks and class tables (default: the installed models).",
        show_default=False,
    ),
]
JsonOpt = Annotated[bool, typer.Option("--json", help="Print one JSON object instead of a table.")]
QuietOpt = Annotated[
    bool,
    typer.Option(
        "--quiet",
        "-q",
        help="No progress bars and no notes on stderr (warnings and errors stay).",
        callback=set_quiet,
    ),
]
LoopOpt = Annotated[
    str,
    typer.Option(
        "--loop",
        help="Loop: roll, pitch, yaw, altitude (z) or the lateral x (via pitch), y (via roll).",
    ),
]
