"""``dnnmrft replay``: its declaration, then its body.

The body parses, calls :func:`~dnnmrft_cli.workflows.replay.replay` and renders; it
imports the simulator when it runs (the command line imports this module at start-up).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Annotated

import typer

from dnnmrft_cli.cli import output
from dnnmrft_cli.cli.flags import JsonOpt, ProfileOpt, QuietOpt, WorkspaceOpt
from dnnmrft_cli.errors import SpecError
from dnnmrft_cli.sim.options import DEFAULTS as SIM_DEFAULTS
from dnnmrft_cli.sim.options import option_of

if TYPE_CHECKING:
    from rich.table import Table

    from dnnmrft_cli.sim.metrics import TrackingMetrics
    from dnnmrft_cli.sim.replay import Replay

__all__ = ["replay_command", "run_replay"]

_AXES = "xyz"
#: The flag of each simulator option a refused value can name (sim/options.py's ranges).
_FLAGS = {"seed": "--seed", "wind_m_s": "--wind"}


def replay_command(
    log: Annotated[
        str,
        typer.Argument(help="Flight log with a position reference (x_ref, y_ref, z_ref)."),
    ],
    gains: Annotated[
        list[str] | None,
        typer.Option(
            help="A 'dnnmrft tune' result file (repeatable; default: the workspace's tunings).",
            show_default=False,
        ),
    ] = None,
    vehicle: Annotated[
        str | None,
        typer.Option(
            help="Built-in vehicle or a vehicle TOML (default: the workspace's identified "
            "loops on the qdrone preset).",
            show_default=False,
        ),
    ] = None,
    gm: Annotated[
        float | None,
        typer.Option(
            "--gm", help="What-if: x/y re-tuned for this minimum gain margin.", show_default=False
        ),
    ] = None,
    structure: Annotated[
        str | None,
        typer.Option(
            help="What-if: x/y re-tuned with this structure (pd-pd, pd-pid).", show_default=False
        ),
    ] = None,
    wind: Annotated[
        float | None,
        typer.Option(help="What-if: a steady wind along +x [m/s].", show_default=False),
    ] = None,
    seed: Annotated[
        int, typer.Option(help="Seed of the simulated sensor noise.")
    ] = SIM_DEFAULTS.seed,
    profile: ProfileOpt = None,
    workspace: WorkspaceOpt = None,
    as_json: JsonOpt = False,
    quiet: QuietOpt = False,  # noqa: ARG001 - its callback sets it
) -> None:
    """Fly the log's reference again on the simulator: measured against simulated tracking."""
    run_replay(log, gains, vehicle, profile, workspace, gm, structure, wind, seed, as_json)


def run_replay(
    log: str,
    gains: list[str] | None,
    vehicle: str | None,
    profile: str | None,
    workspace: str | None,
    gm: float | None,
    structure: str | None,
    wind: float | None,
    seed: int,
    as_json: bool,
) -> None:
    """``dnnmrft replay``: fly the log's reference again, store and render."""
    from dnnmrft_cli.workflows.replay import replay
    from dnnmrft_cli.workspace import Workspace

    space = Workspace.resolve(workspace)
    try:
        with output.progress() as steps:
            result = replay(
                log, workspace=space, tunings=gains, vehicle=vehicle, profile=profile, gm=gm,
                structure=structure, wind_m_s=wind, seed=seed, steps=steps,
            )  # fmt: skip
    except SpecError as err:
        flag = _FLAGS.get(option_of(err) or "")
        if flag is None:
            raise
        msg = f"{err} ({flag})"
        raise type(err)(msg) from err
    if as_json:
        print(result.to_json())
    else:
        _print(result, str(space.replay_path))
    for warning in result.warnings:
        output.warning(warning)
    for note in result.notes:
        output.note(note)


def _cm(value: float | None) -> str:
    return "-" if value is None else f"{100.0 * value:.2f}"


def _row(table: Table, name: str, metrics: TrackingMetrics | None, status: str) -> None:
    from rich.markup import escape

    if metrics is None:
        table.add_row(escape(name), escape(status), "-", "-", "-")
        return
    table.add_row(name, status, _cm(metrics.rmse_plane), _cm(metrics.ce_avg), _cm(metrics.ce_max))


def _print(result: Replay, where: str) -> None:
    from rich.console import Console
    from rich.markup import escape
    from rich.table import Table

    from dnnmrft_cli.cli.render_tuning import number

    console = Console(highlight=False, soft_wrap=True)
    a, b = result.plane_axes
    plane = f"{_AXES[a]}-{_AXES[b]}"
    console.print(
        escape(
            f"replay of {result.log.path}: vehicle {result.vehicle} ({result.vehicle_source}), "
            f"reference moving {result.window_s[0]:.2f}-{result.window_s[1]:.2f} s, "
            f"metrics in {plane}"
        )
    )
    table = Table(title=escape("Tracking (Table OACexps columns) [cm]"))
    for column in ("flight", "status", f"RMSE {plane}", "CE_avg", "CE_max"):
        table.add_column(escape(column))
    _row(table, "measured", result.measured, "flown")
    _row(table, "simulated", result.simulated, result.status)
    for what in result.what_ifs:
        _row(table, f"what-if: {what.label}", what.metrics, what.status)
    console.print(table)
    d = result.discrepancy
    if d is not None:
        errors = Table(title="Simulation against flight (RMSE per axis)")
        for column in ("x [cm]", "y [cm]", "z [cm]", "roll [deg]", "pitch [deg]", "yaw [deg]"):
            errors.add_column(escape(column))
        deg = [None if v is None else 57.29577951308232 * v for v in (d.roll, d.pitch, d.yaw)]
        errors.add_row(_cm(d.x), _cm(d.y), _cm(d.z), *(number(v, 3) for v in deg))
        console.print(errors)
    sources = ", ".join(f"{loop} {src}" for loop, src in sorted(result.gain_sources.items()))
    console.print(escape(f"gains: {sources}"))
    console.print(escape(f"stored in {where}"))
