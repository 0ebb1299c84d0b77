"""``dnnmrft identify``: its declaration, then its body (parse, call, render).

The body imports the identification when it runs (the command line imports this module
at start-up).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Annotated

import typer

from dnnmrft_cli.cli import output
from dnnmrft_cli.cli.flags import (
    ControllerRateOpt,
    JsonOpt,
    ModelsOpt,
    ProfileOpt,
    QuietOpt,
    WorkspaceOpt,
)

if TYPE_CHECKING:
    from pathlib import Path

    from dnnmrft_cli.identification.identify import LoopIdentification
    from dnnmrft_cli.identification.identify_log import Identification

_UNITS = {"T_prop": " [s]", "T1": " [s]", "T2": " [s]", "tau": " [s]"}

__all__ = ["identify_command", "run_identify"]


def identify_command(
    log: Annotated[
        str,
        typer.Argument(
            help="Flight log with MRFT tests: ROS1 .bag, ROS2 bag folder, MCAP, CSV, ULog, "
            "DataFlash .bin."
        ),
    ],
    loop: Annotated[
        str,
        typer.Option(
            help="all, or loops separated by commas: roll, pitch, yaw, altitude (z), x, y."
        ),
    ] = "all",
    profile: ProfileOpt = None,
    models: ModelsOpt = None,
    controller_rate: ControllerRateOpt = None,
    workspace: WorkspaceOpt = None,
    as_json: JsonOpt = False,
    quiet: QuietOpt = False,  # noqa: ARG001 - its callback sets it
) -> None:
    """Identify each MRFT-tested loop (DNN-MRFT): class, process, tuned gains and margins."""
    run_identify(log, loop, profile, models, workspace, as_json, controller_rate)


def run_identify(
    log: str,
    loop: str,
    profile: str | None,
    models: str | None,
    workspace: str | None,
    as_json: bool,
    controller_rate: str | None = None,
) -> None:
    """``dnnmrft identify``: identify every MRFT segment, store, render."""
    from dnnmrft_cli.workflows.identify import identify
    from dnnmrft_cli.workspace import Workspace

    space = Workspace.resolve(workspace)
    loops = [part.strip() for part in loop.split(",") if part.strip()] or ["all"]
    with output.progress() as steps:
        result = identify(
            log, loops=loops, profile=profile, workspace=space, models=models, steps=steps,
            controller_rate=controller_rate,
        )  # fmt: skip
    if as_json:
        print(result.to_json())
    else:
        _print_identification(result, space.root)
    for entry in result.loops:
        for warning in entry.warnings:
            output.warning(f"{entry.loop}: {warning}")
    for note in result.notes:
        output.note(note)


def _alternatives(entry: LoopIdentification) -> str:
    from dnnmrft_cli.identification.class_costs import COST_CLIP

    def cost(value: float) -> str:
        return "unstable" if value >= COST_CLIP else f"J {value:.3g}"

    return ", ".join(
        f"{a.class_id} ({a.probability:.2f}, {cost(a.joint_cost)})" for a in entry.alternatives[1:]
    )


def _rate(entry: LoopIdentification) -> str:
    """The controller the tuning is for: its rate (``d``: a differenced derivative)."""
    c = entry.tuning.controller
    if c.rate_hz is None:
        return "-"
    return f"{c.rate_hz:g}" + (" d" if c.derivative == "difference" else "")


def _rows(entry: LoopIdentification) -> dict[str, str]:
    from dnnmrft_cli.cli.render_tuning import number

    values = entry.process.to_dict()
    process = {k: values.get(k) for k in ("K", "T_prop", "T1", "T2", "tau")}
    gains, margins, bounds = entry.tuning.gains, entry.tuning.margins, entry.tuning.bounds
    via = f"{entry.inner_loop} ({entry.inner_source})" if entry.inner_loop else "-"
    return {
        "class (p)": f"{entry.class_id} ({entry.confidence:.2f})",
        "next classes": _alternatives(entry) or "-",
        **{f"{k}{_UNITS.get(k, '')}": number(v) for k, v in process.items()},
        "refined (fit error)": f"{'yes' if entry.refined else 'no'} ({entry.fit_error:.3f})",
        "inner loop": via,
        "structure": entry.tuning.structure,
        "kp": number(gains.kp),
        "ki": number(gains.ki),
        "kd": number(gains.kd),
        "controller [Hz]": _rate(entry),
        "gain margin": number(margins.gain_margin, 3),
        "GM 95 % bound": "-" if bounds is None else number(bounds.gain_margin.lower_95, 3),
        "phase margin [deg]": number(margins.phase_margin_deg, 3),
        "PM 95 % bound": "-" if bounds is None else number(bounds.phase_margin_deg.lower_95, 3),
        "beta flown (expected)": f"{number(entry.mrft.beta, 3)} ({number(entry.expected_beta, 3)})",
        "in domain": "yes" if entry.in_domain else "NO",
    }


def _print_identification(result: Identification, root: Path) -> None:
    """One column per identified loop; the rows every loop has."""
    from rich.console import Console
    from rich.markup import escape
    from rich.table import Table

    console = Console()
    table = Table(title=escape(f"dnnmrft identify: {result.log.path}"))
    table.add_column("")
    columns = [_rows(entry) for entry in result.loops]
    for entry in result.loops:
        table.add_column(escape(entry.loop), justify="right")
    labels = list(dict.fromkeys(label for column in columns for label in column))
    for label in labels:
        table.add_row(escape(label), *(escape(c.get(label, "-")) for c in columns))
    console.print(table)
    console.print(
        escape(
            f"gains in log units (u = kp e + ki integral(e) - kd dy/dt); saved:"
            f" {root}/identification/<loop>.json"
        )
    )
