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
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from dnnmrft_cli.errors import SpecError
from dnnmrft_cli.mrft.describing_function import harmonic_balance_phase
from dnnmrft_cli.plant.controller import PidGains
from dnnmrft_cli.plant.frequency import frequency_at_phase
from dnnmrft_cli.plant.models import InnerProcess
from dnnmrft_cli.serialise import Result
from dnnmrft_cli.tuning.cascade import INNER_CONSTRAINTS, tune_inner
from dnnmrft_cli.tuning.ise import integral_square_error
from dnnmrft_cli.tuning.loop import GriddedLoop
from dnnmrft_cli.tuning.optimal import Constraints

__all__ = ["MRFT_BETA", "JointCost", "joint_cost", "mrft_frequency", "normalised"]

#: The MRFT beta of the seed's inner-loop tests.
MRFT_BETA = -0.73
#: Most processes in one joint-cost matrix (each adds a tuning and a row of ISEs).
MAX_PROCESSES = 2000


def mrft_frequency(process: InnerProcess, beta: float = MRFT_BETA) -> float:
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


def normalised(process: InnerProcess, beta: float = MRFT_BETA) -> InnerProcess:
    """``process`` with its gain scaled so that ``|G(j W0)| = 1`` (module docstring)."""
    omega = mrft_frequency(process, beta)
    magnitude = float(np.abs(process.frequency_response(omega)))
    return replace(process, K=float(process.K) / magnitude)


@dataclass(frozen=True)
class JointCost(Result):
    """Deteriorations between processes (module docstring).

    ``deterioration[i, j]`` is ``J(i, j)``: the ISE of controller ``i`` on process ``j``
    over that of controller ``j``; ``inf`` where controller ``i`` makes process ``j``
    unstable. ``processes`` are normalised (``|G(j W0)| = 1``) and ``gains`` are their
    optimal PDs, in the normalised units.
    """

    beta: float
    processes: tuple[InnerProcess, ...]
    gains: tuple[PidGains, ...]
    deterioration: NDArray[np.float64]

    @property
    def symmetric(self) -> NDArray[np.float64]:
        """``max(J(i, j), J(j, i))``."""
        return np.asarray(np.maximum(self.deterioration, self.deterioration.T))


def joint_cost(
    processes: Sequence[InnerProcess],
    beta: float = MRFT_BETA,
    constraints: Constraints = INNER_CONSTRAINTS,
) -> JointCost:
    """The joint-cost matrix of ``processes`` at MRFT ``beta`` (module docstring)."""
    if not 1 <= len(processes) <= MAX_PROCESSES:
        msg = f"a joint-cost matrix takes 1 to {MAX_PROCESSES} processes, got {len(processes)}"
        raise SpecError(msg)
    normal = tuple(normalised(p, beta) for p in processes)
    gains = tuple(tune_inner(p, constraints).gains for p in normal)
    kp, ki, kd = (np.array([getattr(g, name) for g in gains]) for name in ("kp", "ki", "kd"))
    n = len(normal)
    cost = np.empty((n, n))
    with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
        for j, process in enumerate(normal):
            ise = integral_square_error(GriddedLoop(process), kp, ki, kd, "step")
            cost[:, j] = ise / ise[j]
    return JointCost(beta, normal, gains, cost)
