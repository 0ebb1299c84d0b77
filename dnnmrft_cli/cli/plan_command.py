"""``dnnmrft plan``: its declaration, then its body (what to fly for each loop's MRFT test)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from dnnmrft_cli.cli import output
from dnnmrft_cli.cli.flags import JsonOpt, ModelsOpt, QuietOpt, WorkspaceOpt
from dnnmrft_cli.errors import MissingResultError, SpecError

__all__ = ["plan_command", "run_plan"]


def plan_command(
    loop: Annotated[
        str,
        typer.Option(
            help="all, or loops separated by commas: roll, pitch, yaw, altitude (z), x, y."
        ),
    ] = "all",
    amplitude: Annotated[
        float | None,
        typer.Option(
            help="Target oscillation amplitude of the loop's output (rad for roll, pitch, "
            "yaw; m for altitude, x, y). Default per loop (docs/plan.md).",
            show_default=False,
        ),
    ] = None,
    log_rate: Annotated[
        float | None,
        typer.Option(
            help="Log rate [Hz] for the confirmation's sample count (default: the "
            "controller rate).",
            show_default=False,
        ),
    ] = None,
    rate: Annotated[
        float | None,
        typer.Option(
            help="Controller rate [Hz] of the firmware's MRFT (default: the QDrone's, "
            "500 Hz attitude, 250 Hz altitude and position).",
            show_default=False,
        ),
    ] = None,
    models: ModelsOpt = None,
    workspace: WorkspaceOpt = None,
    as_json: JsonOpt = False,
    quiet: QuietOpt = False,  # noqa: ARG001 - its callback sets it
) -> None:
    """What to fly: each loop's MRFT beta, relay amplitude h, hold, confirmation, test length."""
    run_plan(loop, amplitude, log_rate, rate, models, workspace, as_json)


def run_plan(
    loop: str,
    amplitude: float | None,
    log_rate: float | None,
    rate: float | None,
    models: str | None,
    workspace_option: str | None,
    as_json: bool,
) -> None:
    """``dnnmrft plan``."""
    from dnnmrft_cli.cli.render_plan import print_plan
    from dnnmrft_cli.workflows.plan import plan
    from dnnmrft_cli.workspace import Workspace

    workspace = Workspace.resolve(workspace_option)
    loops = [part for part in loop.split(",") if part.strip()]
    if not loops:
        msg = "--loop takes all or loop names, e.g. 'roll' or 'roll,pitch'"
        raise SpecError(msg)
    try:
        result = plan(
            loops, workspace, target_amplitude=amplitude, log_rate_hz=log_rate,
            controller_rate_hz=rate, models=None if models is None else Path(models),
        )  # fmt: skip
    except MissingResultError as err:
        msg = f"{err} ('dnnmrft identify LOG' stores it)"
        raise MissingResultError(msg) from err
    for note in result.notes:
        output.note(note)
    if as_json:
        print(result.to_json())
    else:
        print_plan(result)
    for loop_plan in result.loops:
        for warning in loop_plan.warnings:
            output.warning(warning)
