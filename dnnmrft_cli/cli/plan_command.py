"""Body of ``dnnmrft plan``: what to fly for each loop's MRFT test."""

from __future__ import annotations

from pathlib import Path

from dnnmrft_cli.cli import output
from dnnmrft_cli.errors import MissingResultError, SpecError
from dnnmrft_cli.workspace import Workspace

__all__ = ["run_plan"]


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
