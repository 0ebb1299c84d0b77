"""``dnnmrft tune`` and ``dnnmrft margins``: their declarations, then their bodies.

The bodies resolve the inputs, call the workflow, render and save; they import the
library when they run (the command line imports this module at start-up).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from dnnmrft_cli.cli import output
from dnnmrft_cli.cli.flags import (
    ConfidenceOpt,
    ControllerRateOpt,
    DerivativeOpt,
    JsonOpt,
    LoopOpt,
    NominalOpt,
    QuietOpt,
    WorkspaceOpt,
)
from dnnmrft_cli.errors import SpecError, UnstableLoopError
from dnnmrft_cli.loops import LATERAL_LOOPS, loop_named

if TYPE_CHECKING:
    from dnnmrft_cli.plant.controller import PidGains
    from dnnmrft_cli.plant.models import InnerProcess, LateralProcess
    from dnnmrft_cli.workspace import Workspace

__all__ = ["margins_command", "run_margins", "run_tune", "tune_command"]


def tune_command(
    loop: Annotated[
        str | None,
        typer.Option(
            "--loop",
            help="Loop to tune (as for margins). Default: every loop identified in the "
            "workspace, inner loops first.",
            show_default=False,
        ),
    ] = None,
    process: Annotated[
        str | None,
        typer.Option(
            help=(
                "Process of the loop: 'K=..,T_prop=..,T1=..,tau=..' (inner loops) or "
                "'K=..,T2=..,tau=..' (x, y). Default: the latest identification in the workspace."
            ),
            show_default=False,
        ),
    ] = None,
    inner: Annotated[
        str | None,
        typer.Option(
            help="Inner (attitude) process of a lateral loop: 'K=..,T_prop=..,T1=..,tau=..'.",
            show_default=False,
        ),
    ] = None,
    structure: Annotated[
        str | None,
        typer.Option(
            help="pd (inner loops); pd-pd (step) or pd-pid (ramp) for x, y.", show_default=False
        ),
    ] = None,
    gm: Annotated[
        float | None,
        typer.Option(
            "--gm",
            help="Minimum gain margin of the tuned (outer) loop, e.g. 1.5.",
            show_default=False,
        ),
    ] = None,
    pm: Annotated[
        float | None,
        typer.Option(
            "--pm",
            help="Minimum phase margin in degrees of the tuned (outer) loop.",
            show_default=False,
        ),
    ] = None,
    tradeoff: Annotated[
        str | None,
        typer.Option(
            help=(
                "Also compute the ISE increase for these minimum gain margins, "
                "e.g. '1.2,1.5,2' (seed Fig. PerfGM)."
            ),
            show_default=False,
        ),
    ] = None,
    controller_rate: ControllerRateOpt = None,
    derivative: DerivativeOpt = None,
    confidence: ConfidenceOpt = 0.99,
    nominal: NominalOpt = False,
    workspace: WorkspaceOpt = None,
    as_json: JsonOpt = False,
    quiet: QuietOpt = False,  # noqa: ARG001 - its callback sets it
    save: Annotated[bool, typer.Option(help="Write the result to the workspace.")] = True,
) -> None:
    """Optimal (ISE) PD/PID gains with their margins: one loop, or every identified loop."""
    flown = _Flown(controller_rate, derivative, confidence, nominal)
    run_tune(loop, process, inner, structure, gm, pm, tradeoff, workspace, as_json, save, flown)


def margins_command(
    loop: LoopOpt,
    gains: Annotated[
        str,
        typer.Option(
            help=(
                "Gains of the loop: 'kp=..,ki=..,kd=..' (log units) or a 'dnnmrft tune' "
                "result file (for x/y it also gives the inner gains)."
            )
        ),
    ],
    process: Annotated[
        str | None,
        typer.Option(
            help="Process of the loop (as for tune). Default: the workspace's.", show_default=False
        ),
    ] = None,
    inner: Annotated[
        str | None, typer.Option(help="Inner process of a lateral loop.", show_default=False)
    ] = None,
    inner_gains: Annotated[
        str | None,
        typer.Option(
            help="Gains of the inner loop of a lateral loop: 'kp=..,kd=..' or a tuning file.",
            show_default=False,
        ),
    ] = None,
    warn_gm: Annotated[float, typer.Option(help="Warn below this gain margin.")] = 1.2,
    warn_pm: Annotated[float, typer.Option(help="Warn below this phase margin (deg).")] = 6.0,
    controller_rate: ControllerRateOpt = None,
    derivative: DerivativeOpt = None,
    workspace: WorkspaceOpt = None,
    as_json: JsonOpt = False,
    quiet: QuietOpt = False,  # noqa: ARG001 - its callback sets it
) -> None:
    """Predict the margins of existing gains on (new) dynamics; warn near instability."""
    flown = _Flown(controller_rate, derivative)
    run_margins(
        loop, gains, process, inner, inner_gains, warn_gm, warn_pm, workspace, as_json, flown
    )


@dataclass(frozen=True)
class _Flown:
    """How the gains fly and over which models (the options tune and margins share)."""

    controller_rate: str | None = None
    derivative: str | None = None
    confidence: float = 0.99
    nominal: bool = False

    def __post_init__(self) -> None:
        from dnnmrft_cli.tuning.bounds import check_confidence

        check_confidence(self.confidence, "--confidence")

    def tuning(self) -> dict[str, object]:
        """The keywords of the tuning workflows."""
        return {
            "controller_rate": self.controller_rate, "derivative": self.derivative,
            "confidence": self.confidence, "nominal": self.nominal,
        }  # fmt: skip


def _say(kind: str, lines: tuple[str, ...]) -> None:
    say = output.note if kind == "note" else output.warning
    for line in lines:
        say(line)


def _specs(
    loop: str, process: str | None, inner: str | None
) -> tuple[InnerProcess | LateralProcess | None, InnerProcess | None]:
    """The processes given as text (``None`` where the workspace's are to be used)."""
    from dnnmrft_cli.plant.models import InnerProcess, LateralProcess

    if loop not in LATERAL_LOOPS:
        if inner is not None:
            msg = f"--inner applies to the lateral loops x and y, not to {loop}"
            raise SpecError(msg)
        return (None if process is None else InnerProcess.from_spec(process, "--process")), None
    outer = None if process is None else LateralProcess.from_spec(process, "--process")
    return outer, None if inner is None else InnerProcess.from_spec(inner, "--inner")


def _levels(text: str | None) -> list[float] | None:
    if text is None:
        return None
    try:
        return [float(part) for part in text.split(",") if part.strip()]
    except ValueError:
        msg = f"--tradeoff takes gain margins separated by commas, e.g. '1.2,1.5,2', not '{text}'"
        raise SpecError(msg) from None


def _tune_all(
    structure: str | None,
    gm: float | None,
    pm: float | None,
    workspace: Workspace,
    as_json: bool,
    save: bool,
    flown: _Flown,
) -> None:
    """``dnnmrft tune`` without ``--loop``: every identified loop, stored once all are tuned."""
    from dnnmrft_cli.cli.render_tuning import print_workspace_tuning
    from dnnmrft_cli.workflows.tune import tune_workspace

    with output.progress() as steps:
        result = tune_workspace(
            workspace, structure=structure, gm=gm, pm=pm, write=save, steps=steps,
            **flown.tuning(),  # type: ignore[arg-type]
        )  # fmt: skip
    _say("note", result.notes)
    for tuning in result.loops:
        _say("note", tuning.notes)
    saved = [workspace.tuning_path(t.loop) for t in result.loops] if save else []
    if as_json:
        print(result.to_json())
    else:
        print_workspace_tuning(result, saved)
    for tuning in result.loops:
        _say("warning", tuning.warnings)


def run_tune(
    loop: str | None,
    process: str | None,
    inner: str | None,
    structure: str | None,
    gm: float | None,
    pm: float | None,
    tradeoff: str | None,
    workspace_option: str | None,
    as_json: bool,
    save: bool,
    flown: _Flown | None = None,
) -> None:
    """``dnnmrft tune``: one loop (``--loop``), else every loop identified in the workspace."""
    from dnnmrft_cli.cli.render_tuning import print_tuning
    from dnnmrft_cli.workflows.tune import tune
    from dnnmrft_cli.workspace import Workspace

    workspace = Workspace.resolve(workspace_option)
    flown = flown or _Flown()
    if loop is None:
        given = [
            f
            for f, v in (("--process", process), ("--inner", inner), ("--tradeoff", tradeoff))
            if v is not None
        ]
        if given:
            msg = f"{given[0]} applies to one loop: give it with --loop"
            raise SpecError(msg)
        _tune_all(structure, gm, pm, workspace, as_json, save, flown)
        return
    name = loop_named(loop).name
    plant, inner_plant = _specs(name, process, inner)
    with output.progress() as steps:
        result = tune(
            name, plant, inner=inner_plant, structure=structure, gm=gm, pm=pm,
            tradeoff=_levels(tradeoff), workspace=workspace, write=save, steps=steps,
            **flown.tuning(),  # type: ignore[arg-type]
        )  # fmt: skip
    _say("note", result.notes)
    saved = workspace.tuning_path(name) if save else None
    if as_json:
        print(result.to_json())
    else:
        print_tuning(result, saved)
    _say("warning", result.warnings)


def _gains(spec: str, loop: str, option: str) -> PidGains:
    """Gains from ``kp=..,kd=..`` text, or from a tuning file (``tune``'s JSON)."""
    from dnnmrft_cli.plant.controller import PidGains
    from dnnmrft_cli.tuning.gains_file import read_tuning_file

    path = Path(spec)
    if spec.lower().endswith(".json") or (path.exists() and "=" not in spec):
        tuning = read_tuning_file(path)
        try:
            return tuning.gains_of(loop)
        except SpecError as err:
            msg = f"gains file {path}: {err}"
            raise SpecError(msg) from err
    return PidGains.from_spec(spec, option)


def run_margins(
    loop: str,
    gains: str,
    process: str | None,
    inner: str | None,
    inner_gains: str | None,
    warn_gm: float,
    warn_pm: float,
    workspace_option: str | None,
    as_json: bool,
    flown: _Flown | None = None,
) -> None:
    """``dnnmrft margins``."""
    from dnnmrft_cli.cli.render_tuning import print_margins
    from dnnmrft_cli.serialise import to_json
    from dnnmrft_cli.workflows.tune import margins
    from dnnmrft_cli.workspace import Workspace

    name = loop_named(loop).name
    workspace = Workspace.resolve(workspace_option)
    inner_name = LATERAL_LOOPS.get(name)
    if inner_name is None and inner_gains is not None:
        msg = f"--inner-gains applies to the lateral loops x and y, not to {name}"
        raise SpecError(msg)
    outer_gains = _gains(gains, name, "--gains")
    parsed_inner = None
    if inner_name is not None:
        if inner_gains is None:
            if not gains.lower().endswith(".json"):
                msg = f"the {name} loop needs --inner-gains (the inner PD's 'kp=..,kd=..')"
                raise SpecError(msg)
            inner_gains = gains  # a lateral tuning file holds its inner loop's gains too
        parsed_inner = _gains(inner_gains, inner_name, "--inner-gains")
    plant, inner_plant = _specs(name, process, inner)
    result = margins(
        name, plant, outer_gains, inner=inner_plant, inner_gains=parsed_inner,
        warn_gm=warn_gm, warn_pm=warn_pm, workspace=workspace,
        controller_rate=None if flown is None else flown.controller_rate,
        derivative=None if flown is None else flown.derivative,
    )  # fmt: skip
    _say("note", result.notes)
    if as_json:
        print(to_json(result))
    else:
        print_margins(result)
    _say("warning", result.warnings)
    if not result.stable:
        msg = "the closed loop is unstable with these gains on this process"
        raise UnstableLoopError(msg)
