"""Tuning of the lateral cascade: PD_in / PD_out (step) and PD_in / PID_out (ramp).

The inner (attitude) loop is tuned first, on its own, as an ISE-optimal PD for a step
with the phase margin in [20, 90] deg. The outer loop is then tuned on the process it
really sees, ``G_in,cl G_out`` (seed Eq. eq_closed_loop_lat); its margins are those of
the outer loop with the inner loop closed.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from dnnmrft_cli.plant.cascade import LateralCascade
from dnnmrft_cli.plant.digital import CONTINUOUS, DigitalController
from dnnmrft_cli.plant.models import InnerProcess, LateralProcess
from dnnmrft_cli.tuning.optimal import Constraints, LoopTuning, tune_loop

__all__ = ["INNER_CONSTRAINTS", "CascadeStructure", "CascadeTuning", "tune_cascade", "tune_inner"]

CascadeStructure = Literal["pd-pd", "pd-pid"]

#: The inner loop's phase-margin box of the reference code.
INNER_CONSTRAINTS = Constraints(phase_margin_deg=(20.0, 90.0))


@dataclass(frozen=True)
class CascadeTuning:
    """Inner PD and outer PD/PID of one lateral axis."""

    structure: CascadeStructure
    inner: LoopTuning
    outer: LoopTuning


def tune_inner(
    process: InnerProcess,
    constraints: Constraints | None = None,
    controller: DigitalController = CONTINUOUS,
) -> LoopTuning:
    """ISE-optimal inner PD for a unit step; the phase margin defaults to [20, 90] deg."""
    return tune_loop(process, "pd", "step", constraints or INNER_CONSTRAINTS, controller=controller)


def tune_cascade(
    inner: InnerProcess,
    outer: LateralProcess,
    structure: CascadeStructure = "pd-pd",
    constraints: Constraints | None = None,
    inner_constraints: Constraints | None = None,
    inner_controller: DigitalController = CONTINUOUS,
    outer_controller: DigitalController = CONTINUOUS,
) -> CascadeTuning:
    """Tune the inner PD, then the outer controller on the cascade.

    ``pd-pd`` is tuned for a unit step, ``pd-pid`` for a unit ramp (seed section V).
    ``constraints`` apply to the outer loop. The controllers say how each loop flies
    (continuous by default; sampled, the outer loop is the lifted multirate cascade).
    """
    inner_tuning = tune_inner(inner, inner_constraints, inner_controller)
    cascade = LateralCascade(inner, inner_tuning.gains, outer, inner_controller)
    if structure == "pd-pd":
        outer_tuning = tune_loop(cascade, "pd", "step", constraints, controller=outer_controller)
    else:
        outer_tuning = tune_loop(cascade, "pid", "ramp", constraints, controller=outer_controller)
    return CascadeTuning(structure, inner_tuning, outer_tuning)
