"""``dnnmrft inspect``: its declaration, then its body (read the log, find the MRFT segments).

Kept apart from the tuning commands so that ``inspect`` imports no optimiser; the body
imports the readers when it runs (the command line imports this module at start-up).
"""

from __future__ import annotations

import json
from typing import Annotated

import typer

from dnnmrft_cli.cli import output
from dnnmrft_cli.cli.flags import JsonOpt, ProfileOpt, QuietOpt

__all__ = ["inspect_command", "run_inspect"]


def inspect_command(
    log: Annotated[
        str,
        typer.Argument(
            help="Flight log: ROS1 .bag, ROS2 bag folder, MCAP, CSV, ULog, DataFlash .bin."
        ),
    ],
    profile: ProfileOpt = None,
    msg_dir: Annotated[
        str | None,
        typer.Option(
            help="Folder of .msg definitions for bags that do not embed them.", show_default=False
        ),
    ] = None,
    delimiter: Annotated[
        str | None, typer.Option(help="CSV delimiter (default: detected).", show_default=False)
    ] = None,
    time_column: Annotated[
        str | None,
        typer.Option(help="CSV time column (default: t, time, timestamp...).", show_default=False),
    ] = None,
    time_unit: Annotated[
        str | None,
        typer.Option(
            help="CSV time unit: s, ms, us or ns (default: from the name, else s).",
            show_default=False,
        ),
    ] = None,
    details: Annotated[
        bool, typer.Option(help="With --json: every cycle and the 1 kHz last cycle.")
    ] = False,
    as_json: JsonOpt = False,
    quiet: QuietOpt = False,  # noqa: ARG001 - its callback sets it
) -> None:
    """Channels of a flight log and every MRFT segment in it (h, bias, beta, cycles, quality)."""
    options = {
        "msg_dir": msg_dir,
        "delimiter": delimiter,
        "time_column": time_column,
        "time_unit": time_unit,
    }
    run_inspect(log, profile, {k: v for k, v in options.items() if v is not None}, details, as_json)


def run_inspect(
    log: str, profile: str | None, options: dict[str, str], details: bool, as_json: bool
) -> None:
    """``dnnmrft inspect``: print the report; a log without MRFT segments is a finding."""
    from dnnmrft_cli.cli.render_inspection import print_inspection
    from dnnmrft_cli.logs.base import MissingDefinitionError
    from dnnmrft_cli.mrft.inspection import MIN_STEADY_CYCLES, inspect_log
    from dnnmrft_cli.serialise import jsonable

    try:
        with output.progress() as steps:
            report = inspect_log(log, profile, steps=steps, **options)
    except MissingDefinitionError as err:
        msg = f"{err} (--msg-dir FOLDER)"
        raise MissingDefinitionError(msg) from err
    if as_json:
        print(json.dumps(jsonable(report.to_dict(details)), indent=2, allow_nan=False))
    else:
        print_inspection(report)
    for note in report.notes:
        output.note(note)
    if not report.segments:
        loops = ", ".join(report.loops_checked) or "none: no command channel found"
        output.note(f"no MRFT segment in {log} (loops checked: {loops})")
    elif not report.usable_segments:
        short = ", ".join(
            f"{s.loop} {s.t_start:.1f}-{s.t_end:.1f} s has {s.n_cycles}" for s in report.segments
        )
        output.note(f"no MRFT segment has {MIN_STEADY_CYCLES} steady cycles ({short})")
