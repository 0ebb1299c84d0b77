"""The MRFT beta of a domain by min-max over its optimal rules (method notes section 4).

Each process's ISE-optimal PD comes from a homogeneous rule: constants ``(beta, c1, c3)``
that turn the MRFT test point ``(W0, |G(j W0)|)`` at that ``beta`` into gains
(:mod:`dnnmrft_cli.tuning.homogeneous_rules`). Rule ``i`` applied to process ``j`` is
what the tool does with ``j`` if it flies the MRFT at rule ``i``'s beta: it measures
``j``'s test point there and applies the constants. The deterioration is the ISE of
those gains on ``j`` over ``j``'s optimum. The min-max rule is the one whose worst
deterioration over the domain is smallest; its beta is the domain's MRFT beta.
:func:`choose_beta` also reports the best rule with beta fixed at the seed's -0.73, so
that the choice can be kept at -0.73 where that is as good.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from dnnmrft_cli.errors import PhysicalRangeError, SpecError
from dnnmrft_cli.identification.class_costs import OUTER_CONSTRAINTS
from dnnmrft_cli.plant.cascade import LateralCascade
from dnnmrft_cli.plant.controller import PidGains
from dnnmrft_cli.serialise import Result
from dnnmrft_cli.training.joint_cost import MRFT_BETA, Normalisable, mrft_frequency, optimal_tuning
from dnnmrft_cli.tuning.cascade import INNER_CONSTRAINTS
from dnnmrft_cli.tuning.homogeneous_rules import TuningRule
from dnnmrft_cli.tuning.ise import gains_ise
from dnnmrft_cli.tuning.loop import GriddedLoop, Reference
from dnnmrft_cli.tuning.optimal import Constraints, LoopTuning, Structure

__all__ = ["BetaChoice", "choose_beta", "rule_deterioration"]

Array = NDArray[np.float64]
#: Most processes in one min-max (each rule is tried on every process).
MAX_PROCESSES = 500


def _rule(tuned: LoopTuning) -> TuningRule:
    r = tuned.rule
    return TuningRule(*(np.array([float(r[k])]) for k in ("beta", "c1", "c2", "c3")))


def rule_deterioration(
    rules: Sequence[TuningRule],
    processes: Sequence[Normalisable],
    optimum: Array,
    reference: Reference = "step",
) -> Array:
    """``[i, j]``: ISE of rule ``i`` applied to process ``j`` over ``optimum[j]``.

    A rule whose gains on ``j`` are no PID gains (negative or not finite) costs ``inf``.
    """
    out = np.empty((len(rules), len(processes)))
    for j, process in enumerate(processes):
        loop = GriddedLoop(process)
        for i, rule in enumerate(rules):
            omega0 = mrft_frequency(process, float(rule.beta[0]))
            magnitude = np.abs(process.frequency_response(np.array([omega0])))
            gains = _gains(*rule.gains(np.array([omega0]), magnitude))
            out[i, j] = np.inf if gains is None else gains_ise(loop, gains, reference) / optimum[j]
    return out


def _gains(kp: Array, ki: Array, kd: Array) -> PidGains | None:
    try:
        return PidGains(float(kp[0]), float(ki[0]), float(kd[0]))
    except PhysicalRangeError:
        return None


@dataclass(frozen=True)
class BetaChoice(Result):
    """The min-max rule's beta and worst deterioration, and the same with beta = -0.73.

    ``worst[i]`` is rule ``i``'s worst deterioration over the processes; ``betas[i]`` its
    beta. ``fixed_beta``/``fixed_worst`` are the min-max among the rules tuned with beta
    held at ``fixed_beta``.
    """

    beta: float
    worst_case: float
    betas: Array
    worst: Array
    fixed_beta: float
    fixed_worst: float


def choose_beta(
    processes: Sequence[Normalisable],
    fixed_beta: float = MRFT_BETA,
    structure: Structure = "pd",
    reference: Reference = "step",
    constraints: Constraints | None = None,
) -> BetaChoice:
    """Min-max beta over ``processes`` (module docstring).

    ``constraints`` default to the inner loop's for inner processes and the outer loop's
    for cascades.
    """
    if not 1 <= len(processes) <= MAX_PROCESSES:
        msg = f"the beta min-max takes 1 to {MAX_PROCESSES} processes, got {len(processes)}"
        raise SpecError(msg)
    if constraints is None:
        lateral = isinstance(processes[0], LateralCascade)
        constraints = OUTER_CONSTRAINTS if lateral else INNER_CONSTRAINTS
    free = [optimal_tuning(p, structure, reference, constraints) for p in processes]
    held = replace(constraints, beta_range=(fixed_beta - 1e-6, fixed_beta + 1e-6))
    fixed = [optimal_tuning(p, structure, reference, held) for p in processes]
    optimum = np.array([t.ise for t in free])
    free_cost = rule_deterioration([_rule(t) for t in free], processes, optimum, reference)
    fixed_cost = rule_deterioration([_rule(t) for t in fixed], processes, optimum, reference)
    worst = free_cost.max(axis=1)
    best = int(np.argmin(worst))
    return BetaChoice(
        beta=float(free[best].rule["beta"]),
        worst_case=float(worst[best]),
        betas=np.array([float(t.rule["beta"]) for t in free]),
        worst=worst,
        fixed_beta=fixed_beta,
        fixed_worst=float(fixed_cost.max(axis=1).min()),
    )
