"""Steady-state errors of the lateral cascade (seed Table ess), from the final value theorem.

The model is the seed's: the lateral process ``K e^{-tau s}/(s (T2 s + 1))`` driven by the
inner loop closed with a PD (unit DC gain), the outer PD or PID with the derivative on
the measurement, no feed-forward. A disturbance is a force expressed in the lateral
process's input units (tilt), added at its input. Errors are ``e = r - y`` for a unit
step or unit ramp.

Two entries of the seed's table, written for ``PD_in/PD_out``, differ from what this
model gives: the seed has ``1/(1 + Kp K)`` for a ramp reference and
``-K/(1 + Kp K)`` for a step disturbance, the type-0 forms. With the integrator of
``G_out`` the final value theorem gives ``-1/Kp`` for the step disturbance, and for the
ramp ``(1 + Kd K)/(Kp K)``: the derivative acts on the measured position, whose rate is
the ramp's slope in steady state (with the derivative on the error it would be
``1/(Kp K)``). The tests check every entry by simulation; ``docs/paper-comparison.md``
records the difference.
"""

from __future__ import annotations

import math
from typing import Literal

from dnnmrft_cli.plant.controller import PidGains
from dnnmrft_cli.plant.models import LateralProcess

__all__ = ["SteadyStateCase", "seed_table_error", "steady_state_error"]

SteadyStateCase = Literal[
    "step_reference", "ramp_reference", "step_disturbance", "ramp_disturbance"
]


def steady_state_error(case: SteadyStateCase, outer: LateralProcess, gains: PidGains) -> float:
    """Final error of the cascade with ``gains`` on the outer loop (``inf`` if it grows)."""
    k = float(outer.K)  # type: ignore[arg-type]
    pid = gains.ki != 0.0
    if case == "step_reference":
        return 0.0
    if case == "ramp_reference":
        return 0.0 if pid else (1.0 + gains.kd * k) / (gains.kp * k)
    if case == "step_disturbance":
        return 0.0 if pid else -1.0 / gains.kp
    return -1.0 / gains.ki if pid else -math.inf


def seed_table_error(case: SteadyStateCase, outer: LateralProcess, gains: PidGains) -> float:
    """The seed's Table ess entry, as printed, for comparison."""
    k = float(outer.K)  # type: ignore[arg-type]
    pid = gains.ki != 0.0
    if case == "step_reference":
        return 0.0
    if case == "ramp_reference":
        return 0.0 if pid else 1.0 / (1.0 + gains.kp * k)
    if case == "step_disturbance":
        return 0.0 if pid else -k / (1.0 + gains.kp * k)
    return -1.0 / gains.ki if pid else -math.inf
