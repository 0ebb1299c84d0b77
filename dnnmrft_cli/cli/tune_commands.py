"""Bodies of ``dnnmrft tune`` and ``dnnmrft margins``: resolve inputs, call, render, save."""

from __future__ import annotations

from pathlib import Path

from dnnmrft_cli.cli import output
from dnnmrft_cli.cli.render_tuning import print_margins, print_tuning, print_workspace_tuning
from dnnmrft_cli.errors import SpecError, UnstableLoopError
from dnnmrft_cli.loops import LATERAL_LOOPS, loop_named
from dnnmrft_cli.plant.controller import PidGains
from dnnmrft_cli.plant.models import InnerProcess, LateralProcess
from dnnmrft_cli.serialise import to_json
from dnnmrft_cli.tuning.gains_file import read_tuning_file
from dnnmrft_cli.workflows.tune import margins, tune, tune_workspace
from dnnmrft_cli.workspace import Workspace

__all__ = ["run_margins", "run_tune"]


def _say(kind: str, lines: tuple[str, ...]) -> None:
    say = output.note if kind == "note" else output.warning
    for line in lines:
        say(line)


def _specs(
    loop: str, process: str | None, inner: str | None
) -> tuple[InnerProcess | LateralProcess | None, InnerProcess | None]:
    """The processes given as text (``None`` where the workspace's are to be used)."""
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
) -> None:
    """``dnnmrft tune`` without ``--loop``: every identified loop, stored once all are tuned."""
    with output.progress() as steps:
        result = tune_workspace(
            workspace, structure=structure, gm=gm, pm=pm, write=save, steps=steps
        )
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
) -> None:
    """``dnnmrft tune``: one loop (``--loop``), else every loop identified in the workspace."""
    workspace = Workspace.resolve(workspace_option)
    if loop is None:
        given = [
            f
            for f, v in (("--process", process), ("--inner", inner), ("--tradeoff", tradeoff))
            if v is not None
        ]
        if given:
            msg = f"{given[0]} applies to one loop: give it with --loop"
            raise SpecError(msg)
        _tune_all(structure, gm, pm, workspace, as_json, save)
        return
    name = loop_named(loop).name
    plant, inner_plant = _specs(name, process, inner)
    with output.progress() as steps:
        result = tune(
            name, plant, inner=inner_plant, structure=structure, gm=gm, pm=pm,
            tradeoff=_levels(tradeoff), workspace=workspace, write=save, steps=steps,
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
) -> None:
    """``dnnmrft margins``."""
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
