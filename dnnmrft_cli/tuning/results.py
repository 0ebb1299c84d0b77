"""The ``dnnmrft.tuning/1`` and ``dnnmrft.margins/1`` result objects, as JSON-ready dicts.

Loops are named as the tool names them: inner loops ``roll``, ``pitch``, ``yaw``,
``altitude``; lateral loops ``x`` (through ``pitch``) and ``y`` (through ``roll``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from dnnmrft_cli.errors import SpecError
from dnnmrft_cli.loops import INNER_LOOPS, LATERAL_LOOPS, find_loop, known_loops_text
from dnnmrft_cli.plant.cascade import LateralCascade
from dnnmrft_cli.plant.controller import PidGains
from dnnmrft_cli.plant.models import InnerProcess, LateralProcess
from dnnmrft_cli.tuning.cascade import (
    INNER_CONSTRAINTS,
    CascadeStructure,
    tune_cascade,
    tune_inner,
)
from dnnmrft_cli.tuning.loop import GriddedLoop
from dnnmrft_cli.tuning.margins import StabilityMargins, stability_margins
from dnnmrft_cli.tuning.optimal import Constraints, LoopTuning
from dnnmrft_cli.tuning.robustness import robustness_curve

__all__ = [
    "INNER_LOOPS",
    "LATERAL_LOOPS",
    "MarginCheck",
    "check_margins",
    "inner_loop_of",
    "tune_named_loop",
]

TUNING_SCHEMA = "dnnmrft.tuning/1"
MARGINS_SCHEMA = "dnnmrft.margins/1"


def canonical_loop(name: str) -> str:
    """``roll``, ``pitch``, ``yaw``, ``altitude`` (alias ``z``), ``x`` or ``y``."""
    found = find_loop(name)
    if found is None:
        msg = f"unknown loop '{name}'; expected one of {known_loops_text()}"
        raise SpecError(msg)
    return found.name


def inner_loop_of(loop: str) -> str | None:
    """The inner loop a lateral loop acts through, or ``None`` for an inner loop."""
    return LATERAL_LOOPS.get(loop)


def _loop_object(
    loop: str, process: InnerProcess | LateralProcess, tuning: LoopTuning
) -> dict[str, Any]:
    structure = tuning.structure
    return {
        "loop": loop,
        "structure": structure,
        "process": process.to_dict(),
        **{k: v for k, v in tuning.to_dict().items() if k != "structure"},
    }


def tune_named_loop(
    loop: str,
    process: InnerProcess | LateralProcess,
    inner: InnerProcess | None = None,
    structure: str | None = None,
    constraints: Constraints | None = None,
    tradeoff: list[float] | None = None,
) -> dict[str, Any]:
    """Tune ``loop`` and return its ``dnnmrft.tuning/1`` object.

    Inner loops get an ISE-optimal PD for a step; lateral loops a ``pd-pd`` (step) or
    ``pd-pid`` (ramp) cascade on ``inner``, with ``constraints`` on the outer loop.
    With ``tradeoff`` (minimum gain margins), the object also holds the
    performance-robustness curve of the tuned loop (seed Fig. PerfGM) under ``tradeoff``.
    """
    if loop in LATERAL_LOOPS:
        if not isinstance(process, LateralProcess) or inner is None:
            msg = f"the {loop} loop needs a lateral process (K, T2, tau) and its inner process"
            raise SpecError(msg)
        chosen = structure or "pd-pd"
        if chosen not in ("pd-pd", "pd-pid"):
            msg = f"structure of a lateral loop must be pd-pd or pd-pid, not '{chosen}'"
            raise SpecError(msg)
        cascade_structure: CascadeStructure = "pd-pd" if chosen == "pd-pd" else "pd-pid"
        result = tune_cascade(inner, process, cascade_structure, constraints)
        out = _loop_object(loop, process, result.outer)
        out["structure"] = chosen
        out["inner"] = _loop_object(LATERAL_LOOPS[loop], inner, result.inner)
        if tradeoff:
            cascade = LateralCascade(inner, result.inner.gains, process)
            curve = robustness_curve(
                cascade, result.outer.structure, result.outer.reference, tradeoff, constraints
            )
            out["tradeoff"] = curve.to_dict()
        return {"schema": TUNING_SCHEMA, **out}
    if not isinstance(process, InnerProcess):
        msg = f"the {loop} loop needs an inner process (K, T_prop, T1, tau)"
        raise SpecError(msg)
    if structure not in (None, "pd"):
        msg = f"structure of the {loop} loop must be pd, not '{structure}'"
        raise SpecError(msg)
    tuned = tune_inner(process, constraints)
    out = _loop_object(loop, process, tuned)
    if tradeoff:
        curve = robustness_curve(process, "pd", "step", tradeoff, constraints or INNER_CONSTRAINTS)
        out["tradeoff"] = curve.to_dict()
    return {"schema": TUNING_SCHEMA, **out}


@dataclass(frozen=True)
class MarginCheck:
    """Margins of existing gains and the warnings they deserve."""

    result: dict[str, Any]
    warnings: list[str]
    stable: bool


def _describe(margins: StabilityMargins) -> str:
    return f"gain margin {margins.gain_margin:.3g}, phase margin {margins.phase_margin_deg:.3g} deg"


def check_margins(
    loop: str,
    process: InnerProcess | LateralProcess,
    gains: PidGains,
    inner: InnerProcess | None = None,
    inner_gains: PidGains | None = None,
    warn_gain_margin: float = 1.2,
    warn_phase_margin_deg: float = 6.0,
) -> MarginCheck:
    """Predict the margins of ``gains`` (and ``inner_gains``) on possibly new dynamics.

    The seed's Flight 2 analysis: Gains Set I on the payload dynamics gave GM 1.12 and
    PM 3.45 deg, and the vehicle crashed. A loop whose gain margin is below
    ``warn_gain_margin`` or phase margin below ``warn_phase_margin_deg`` is flagged as
    near instability.
    """
    warnings: list[str] = []
    result: dict[str, Any] = {"schema": MARGINS_SCHEMA, "loop": loop}
    stable = True
    if loop in LATERAL_LOOPS:
        if not isinstance(process, LateralProcess) or inner is None or inner_gains is None:
            msg = f"the {loop} loop needs --process (K, T2, tau), --inner and --inner-gains"
            raise SpecError(msg)
        inner_margins = stability_margins(GriddedLoop(inner), inner_gains)
        inner_name = LATERAL_LOOPS[loop]
        result["inner"] = {
            "loop": inner_name,
            "process": inner.to_dict(),
            "gains": inner_gains.to_dict(),
            "margins": inner_margins.to_dict(),
        }
        stable = inner_margins.stable
        _flag(warnings, inner_name, inner_margins, warn_gain_margin, warn_phase_margin_deg)
        margins = stability_margins(GriddedLoop(LateralCascade(inner, inner_gains, process)), gains)
    else:
        if not isinstance(process, InnerProcess):
            msg = f"the {loop} loop needs an inner process (K, T_prop, T1, tau)"
            raise SpecError(msg)
        margins = stability_margins(GriddedLoop(process), gains)
    stable = stable and margins.stable
    _flag(warnings, loop, margins, warn_gain_margin, warn_phase_margin_deg)
    result.update(process=process.to_dict(), gains=gains.to_dict(), margins=margins.to_dict())
    result["warnings"] = warnings
    return MarginCheck(result, warnings, stable)


def _flag(
    warnings: list[str], loop: str, margins: StabilityMargins, gm_limit: float, pm_limit: float
) -> None:
    if not margins.stable:
        warnings.append(f"{loop} loop is UNSTABLE ({_describe(margins)})")
    elif margins.gain_margin < gm_limit or margins.phase_margin_deg < pm_limit:
        warnings.append(
            f"{loop} loop is near instability ({_describe(margins)}; "
            f"warning below {gm_limit:g} / {pm_limit:g} deg)"
        )
    elif not math.isfinite(margins.gain_margin) and not math.isfinite(margins.phase_margin_deg):
        warnings.append(f"{loop} loop has no gain or phase crossover")
