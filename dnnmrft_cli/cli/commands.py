"""Bodies of the commands: resolve inputs, call the library, render, save."""

from __future__ import annotations

import json
import math
import sys
from typing import Any, TypeVar

from dnnmrft_cli.cli.render import print_inspection, print_margins, print_tuning
from dnnmrft_cli.errors import ConstraintError, SpecError, UnstableLoopError
from dnnmrft_cli.plant.controller import PidGains
from dnnmrft_cli.plant.models import InnerProcess, LateralProcess
from dnnmrft_cli.tuning.optimal import Constraints
from dnnmrft_cli.tuning.results import (
    canonical_loop,
    check_margins,
    inner_loop_of,
    tune_named_loop,
)
from dnnmrft_cli.workspace import Workspace

__all__ = ["run_inspect", "run_margins", "run_tune"]


def _jsonable(value: Any) -> Any:  # noqa: ANN401 (any JSON value)
    """``value`` with every non-finite float as ``None`` (JSON has no NaN or Infinity)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    return value


def _note(message: str) -> None:
    print(f"note: {message}", file=sys.stderr)


P = TypeVar("P", InnerProcess, LateralProcess)


def _process(kind: type[P], spec: str | None, loop: str, workspace: Workspace, option: str) -> P:
    """The process of ``loop`` from its ``option`` text, else from the workspace."""
    if spec is not None:
        process = kind.from_spec(spec, option)
    else:
        process = kind.from_dict(workspace.read_identification(loop)["process"])
    for problem in process.outside_domain():
        _note(f"{loop} process {problem} (the seed's domain); results are extrapolated")
    return process


def _processes(
    loop: str, process: str | None, inner: str | None, workspace: Workspace
) -> tuple[InnerProcess | LateralProcess, InnerProcess | None]:
    inner_name = inner_loop_of(loop)
    if inner_name is None:
        if inner is not None:
            msg = f"--inner applies to the lateral loops x and y, not to {loop}"
            raise SpecError(msg)
        return _process(InnerProcess, process, loop, workspace, "--process"), None
    outer = _process(LateralProcess, process, loop, workspace, "--process")
    return outer, _process(InnerProcess, inner, inner_name, workspace, "--inner")


def _constraints(lateral: bool, gm: float | None, pm: float | None) -> Constraints:
    floor = 0.5 if lateral else 20.0
    if pm is not None and not 0 < pm < 90:
        msg = f"--pm must be between 0 and 90 deg, got {pm:g}"
        raise ConstraintError(msg)
    if gm is not None and gm <= 1:
        msg = f"--gm must be greater than 1 (a gain margin of 1 is the stability limit), got {gm:g}"
        raise ConstraintError(msg)
    if pm is not None and pm <= floor:
        _note(f"--pm {pm:g} is below the loop's own phase-margin floor of {floor:g} deg: no effect")
        pm = None
    return Constraints((floor, 90.0), gm, min_phase_margin_deg=pm)


def _levels(text: str | None) -> list[float] | None:
    if text is None:
        return None
    try:
        levels = [float(part) for part in text.split(",") if part.strip()]
    except ValueError:
        msg = f"--tradeoff takes gain margins separated by commas, e.g. '1.2,1.5,2', not '{text}'"
        raise SpecError(msg) from None
    bad = [v for v in levels if not 1 < v < 20]
    if not levels or bad:
        msg = f"--tradeoff gain margins must lie between 1 and 20, got '{text}'"
        raise SpecError(msg)
    return levels


def run_tune(
    loop: str,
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
    """``dnnmrft tune``."""
    name = canonical_loop(loop)
    workspace = Workspace.resolve(workspace_option)
    plant, inner_plant = _processes(name, process, inner, workspace)
    constraints = _constraints(inner_plant is not None, gm, pm)
    levels = _levels(tradeoff)
    result = tune_named_loop(name, plant, inner_plant, structure, constraints, levels)
    result = _jsonable(result)
    saved = workspace.write_tuning(name, result) if save else None
    if as_json:
        print(json.dumps(_jsonable(result), indent=2, allow_nan=False))
    else:
        print_tuning(result, saved)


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
    if not (math.isfinite(warn_gm) and warn_gm >= 1):
        msg = f"--warn-gm must be a number >= 1, got {warn_gm:g}"
        raise SpecError(msg)
    if not (math.isfinite(warn_pm) and 0 <= warn_pm < 90):
        msg = f"--warn-pm must be between 0 and 90 deg, got {warn_pm:g}"
        raise SpecError(msg)
    name = canonical_loop(loop)
    workspace = Workspace.resolve(workspace_option)
    plant, inner_plant = _processes(name, process, inner, workspace)
    parsed_inner = None
    if inner_plant is not None:
        if inner_gains is None:
            msg = f"the {name} loop needs --inner-gains (the inner PD's 'kp=..,kd=..')"
            raise SpecError(msg)
        parsed_inner = PidGains.from_spec(inner_gains, "--inner-gains")
    elif inner_gains is not None:
        msg = f"--inner-gains applies to the lateral loops x and y, not to {name}"
        raise SpecError(msg)
    check = check_margins(
        name,
        plant,
        PidGains.from_spec(gains, "--gains"),
        inner_plant,
        parsed_inner,
        warn_gm,
        warn_pm,
    )
    output: dict[str, Any] = check.result
    if as_json:
        print(json.dumps(_jsonable(output), indent=2, allow_nan=False))
    else:
        print_margins(output)
    for warning in check.warnings:
        print(f"warning: {warning}", file=sys.stderr)
    if not check.stable:
        msg = "the closed loop is unstable with these gains on this process"
        raise UnstableLoopError(msg)


def run_inspect(
    log: str, profile: str, options: dict[str, str], details: bool, as_json: bool
) -> None:
    """``dnnmrft inspect``: print the report, then fail if it holds no usable segment."""
    from dnnmrft_cli.logs.base import LogError
    from dnnmrft_cli.mrft.inspection import MIN_STEADY_CYCLES, inspect_log

    report = inspect_log(log, profile, **options)
    if as_json:
        print(json.dumps(_jsonable(report.to_dict(details)), indent=2, allow_nan=False))
    else:
        print_inspection(report)
    if not report.segments:
        loops = ", ".join(report.loops_checked) or "none: no command channel found"
        msg = f"no MRFT segment in {log} (loops checked: {loops})"
        raise LogError(msg)
    if not report.usable_segments:
        short = ", ".join(
            f"{s.loop} {s.t_start:.1f}-{s.t_end:.1f} s has {s.n_cycles}" for s in report.segments
        )
        msg = f"no MRFT segment has {MIN_STEADY_CYCLES} steady cycles ({short})"
        raise LogError(msg)
