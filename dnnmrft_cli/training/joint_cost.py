"""The joint cost between processes of one domain (seed "Identification Steps" 2-6).

DNN-MRFT identifies a class, and the loop is then tuned with that class's optimal
controller. What a wrong class costs is the *deterioration*: the ISE of class ``i``'s
optimal controller on process ``j`` over the ISE of ``j``'s own optimal controller,
``J(i, j) = Q(C_i on G_j) / Q(C_j on G_j)``, for a unit step. The controllers act on
processes normalised the way MRFT measures them: each process's gain is scaled so that
``|G(j W0)| = 1`` at its MRFT test frequency ``W0``, where the process phase is
``-pi + arcsin(beta)`` (Eq. hb), because the relay amplitude fixes only that product.
The symmetrised joint cost is ``max(J(i, j), J(j, i))``; the domain is discretised so
that every process is within ``J* = 1.10`` of some class.

Each optimal controller is the ISE-optimal PD of ``dnnmrft tune`` (phase margin in
[20, 90] deg). ``J(i, j)`` can fall below 1 only where ``C_i`` leaves ``G_j``'s
phase-margin box, which ``C_j`` must respect.

The lateral (outer) loop is the same with :class:`LateralCascade` processes: the outer
controller sees ``G_in,cl G_out`` (the inner process closed by its PD), the *outer* gain
``K`` is scaled so that ``|G_in,cl G_out (j W0)| = 1`` at the lateral beta's test phase,
and the controllers are the outer loop's of ``dnnmrft tune`` (phase margin in
[0.5, 90] deg): a PD for a unit step, or a PID for a unit ramp.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Generic, TypeVar, overload

import numpy as np
from numpy.typing import NDArray

from dnnmrft_cli.errors import SpecError
from dnnmrft_cli.identification.class_costs import OUTER_CONSTRAINTS
from dnnmrft_cli.loops import MRFT_BETA
from dnnmrft_cli.mrft.describing_function import harmonic_balance_phase
from dnnmrft_cli.plant.cascade import LateralCascade
from dnnmrft_cli.plant.controller import PidGains
from dnnmrft_cli.plant.frequency import FrequencyResponse, frequency_at_phase
from dnnmrft_cli.plant.models import InnerProcess
from dnnmrft_cli.serialise import Result
from dnnmrft_cli.tuning.cascade import INNER_CONSTRAINTS
from dnnmrft_cli.tuning.ise import gains_ise
from dnnmrft_cli.tuning.loop import GriddedLoop, Reference
from dnnmrft_cli.tuning.optimal import Constraints, LoopTuning, Structure, tune_loop

__all__ = [
    "MRFT_BETA",
    "OUTER_CONSTRAINTS",
    "JointCost",
    "Normalisable",
    "joint_cost",
    "mrft_frequency",
    "normalised",
    "optimal_tuning",
]

#: A process a class can be: an inner (SOIPTD) process or a lateral cascade.
P = TypeVar("P", InnerProcess, LateralCascade)
Normalisable = InnerProcess | LateralCascade

#: Most processes in one joint-cost matrix (each adds a tuning and a row of ISEs).
MAX_PROCESSES = 2000


def mrft_frequency(process: FrequencyResponse, beta: float = MRFT_BETA) -> float:
    """``W0`` [rad/s]: the lowest frequency where the process phase is ``-pi + arcsin(beta)``."""
    loop = GriddedLoop(process)
    omega = frequency_at_phase(
        process.frequency_response,
        harmonic_balance_phase(beta),
        loop.grid,
        loop.response,
        process.integrators,
    )
    value = float(np.asarray(omega).reshape(-1)[0])
    if not math.isfinite(value):
        msg = f"the process phase never reaches the MRFT test phase of beta {beta:g}"
        raise SpecError(msg)
    return value


@overload
def normalised(process: InnerProcess, beta: float = MRFT_BETA) -> InnerProcess: ...
@overload
def normalised(process: LateralCascade, beta: float = MRFT_BETA) -> LateralCascade: ...
def normalised(process: Normalisable, beta: float = MRFT_BETA) -> Normalisable:
    """``process`` with its gain scaled so that ``|G(j W0)| = 1`` (module docstring).

    For a cascade the outer process's ``K`` is scaled; the inner loop is left as it is.
    """
    omega = mrft_frequency(process, beta)
    magnitude = float(np.abs(process.frequency_response(np.array(omega))))
    if isinstance(process, LateralCascade):
        outer = replace(process.outer, K=float(process.outer.K) / magnitude)
        return replace(process, outer=outer)
    return replace(process, K=float(process.K) / magnitude)


def optimal_tuning(
    process: Normalisable,
    structure: Structure = "pd",
    reference: Reference = "step",
    constraints: Constraints | None = None,
) -> LoopTuning:
    """The optimal controller of ``dnnmrft tune`` for ``process``.

    An inner process gets the PD of the inner loop (phase margin in [20, 90] deg), a
    cascade the outer loop's controller (phase margin in [0.5, 90] deg) unless
    ``constraints`` say otherwise.
    """
    if constraints is None:
        constraints = (
            OUTER_CONSTRAINTS if isinstance(process, LateralCascade) else INNER_CONSTRAINTS
        )
    return tune_loop(process, structure, reference, constraints)


@dataclass(frozen=True)
class JointCost(Result, Generic[P]):
    """Deteriorations between processes (module docstring).

    ``deterioration[i, j]`` is ``J(i, j)``: the ISE of controller ``i`` on process ``j``
    over that of controller ``j``; ``inf`` where controller ``i`` makes process ``j``
    unstable. ``processes`` are normalised (``|G(j W0)| = 1``) and ``gains`` are their
    optimal controllers (``structure`` for a unit ``reference``), in the normalised
    units; ``constraints`` the phase-margin box they were tuned in.
    """

    beta: float
    processes: tuple[P, ...]
    gains: tuple[PidGains, ...]
    deterioration: NDArray[np.float64]
    structure: Structure = "pd"
    reference: Reference = "step"
    constraints: Constraints = INNER_CONSTRAINTS

    @property
    def symmetric(self) -> NDArray[np.float64]:
        """``max(J(i, j), J(j, i))``."""
        return np.asarray(np.maximum(self.deterioration, self.deterioration.T))


def joint_cost(
    processes: Sequence[P],
    beta: float = MRFT_BETA,
    constraints: Constraints | None = None,
    structure: Structure = "pd",
    reference: Reference = "step",
) -> JointCost[P]:
    """The joint-cost matrix of ``processes`` at MRFT ``beta`` (module docstring).

    ``constraints`` default to those of :func:`optimal_tuning`.
    """
    if not 1 <= len(processes) <= MAX_PROCESSES:
        msg = f"a joint-cost matrix takes 1 to {MAX_PROCESSES} processes, got {len(processes)}"
        raise SpecError(msg)
    normal = tuple(normalised(p, beta) for p in processes)
    if constraints is None:
        lateral = isinstance(normal[0], LateralCascade)
        constraints = OUTER_CONSTRAINTS if lateral else INNER_CONSTRAINTS
    tuned = [optimal_tuning(p, structure, reference, constraints) for p in normal]
    gains = tuple(t.gains for t in tuned)
    n = len(normal)
    cost = np.empty((n, n))
    for j, process in enumerate(normal):
        ise = gains_ise(process, gains, reference)
        cost[:, j] = ise / ise[j]
    return JointCost(beta, normal, gains, cost, structure, reference, constraints)
