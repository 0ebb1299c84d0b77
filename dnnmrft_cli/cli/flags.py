"""The options several commands share (``--workspace``, ``--json``, ``--quiet``...).

Each command's declaration lives with its command (``tune_commands``, ``plan_command``...);
the options they have in common are written once here. Only typer is imported: the
command modules import this at start-up.
"""

from __future__ import annotations

from typing import Annotated

import typer

from dnnmrft_cli.cli.output import set_quiet

__all__ = [
    "ConfidenceOpt",
    "ControllerRateOpt",
    "DerivativeOpt",
    "JsonOpt",
    "LoopOpt",
    "ModelsOpt",
    "NominalOpt",
    "ProfileOpt",
    "QuietOpt",
    "WorkspaceOpt",
]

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
ControllerRateOpt = Annotated[
    str | None,
    typer.Option(
        "--controller-rate",
        help="Rate [Hz] the gains will fly at: one for every loop (500) or per loop "
        "(roll=500,y=250). Default: the rate the identification read from the log "
        "(its parameters, else the command's updates); none known: the continuous PID.",
        show_default=False,
    ),
]
DerivativeOpt = Annotated[
    str | None,
    typer.Option(
        "--derivative",
        help="How the controller forms its derivative: measured (a gyro, a velocity "
        "estimate) or difference (of the output). Default: the log's profile's, else measured.",
        show_default=False,
    ),
]
ConfidenceOpt = Annotated[
    float,
    typer.Option(
        "--confidence",
        help="One-sided confidence at which --gm/--pm and the phase-margin floor hold over "
        "the models the test cannot reject, in (0.5, 1).",
    ),
]
NominalOpt = Annotated[
    bool,
    typer.Option(
        "--nominal",
        help="Tune on the identified model alone (the bounds are still reported).",
    ),
]
