"""Classes of the lateral domain, per inner class (seed "Identification Steps"; method notes 4).

The lateral MRFT and the outer controller see ``G_in,cl G_out``: a lateral process
(``T2``, ``tau`` of the seed's lateral box) through the inner loop closed by its PD. The
paper discretises the lateral domain once per inner class, and so does this module: for
inner class ``k`` the inner loop is class ``k``'s normalised process closed by its
normalised optimal PD (the cascade does not depend on the inner gain: the normalised
PD scales inversely with it).

Per inner class:

1. the lateral MRFT beta, by the min-max over the outer PD's optimal rules of a coarse
   grid of the lateral box (:func:`~.mrft_beta.choose_beta`), kept at -0.73 where the
   best rule held at -0.73 is within :data:`BETA_TOLERANCE` of the min-max's worst
   deterioration (:func:`lateral_beta`);
2. candidates on a log-spaced grid of the lateral box, normalised at that beta (the
   outer ``K`` scaled so that ``|G_in,cl G_out (j W0)| = 1``), with their optimal outer
   PDs for a unit step, as ``dnnmrft tune`` gives them (phase margin in [0.5, 90] deg);
3. the greedy set cover of their symmetrised joint-cost matrix at ``J* = 1.10``
   (:func:`~.classes.discretise`): every candidate is within ``J*`` of a class.

The classes are placed by the default cascade structure (PD-PD, step); the class table
also keeps each class's optimal PID for a ramp (PD-PID).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from dnnmrft_cli.identification.domains import LATERAL_BOX
from dnnmrft_cli.plant.cascade import LateralCascade
from dnnmrft_cli.plant.controller import PidGains
from dnnmrft_cli.plant.models import InnerProcess
from dnnmrft_cli.serialise import Result
from dnnmrft_cli.training.classes import J_STAR, Classes, Coverage, coverage, discretise
from dnnmrft_cli.training.joint_cost import MRFT_BETA, joint_cost
from dnnmrft_cli.training.mrft_beta import BetaChoice, choose_beta

__all__ = [
    "BETA_TOLERANCE",
    "LateralBeta",
    "LateralGroup",
    "cascades",
    "group_coverage",
    "lateral_beta",
    "lateral_group",
]

#: The seed's -0.73 is kept where its worst deterioration exceeds the min-max's by at most this.
BETA_TOLERANCE = 0.01


def cascades(
    inner: InnerProcess, inner_gains: PidGains, points: ArrayLike
) -> tuple[LateralCascade, ...]:
    """Cascades of ``inner`` closed by ``inner_gains`` with the lateral processes of ``points``.

    ``points`` are rows ``(T2, tau)`` of the lateral box; every lateral ``K`` is 1.
    """
    return tuple(
        LateralCascade(inner, inner_gains, outer) for outer in LATERAL_BOX.lateral_processes(points)
    )


@dataclass(frozen=True)
class LateralBeta(Result):
    """The lateral MRFT beta of one inner class and the min-max behind it.

    ``beta`` is the one used: ``choice.fixed_beta`` (-0.73) where ``kept_fixed``, else
    the min-max rule's ``choice.beta``.
    """

    beta: float
    kept_fixed: bool
    choice: BetaChoice


def lateral_beta(
    inner: InnerProcess,
    inner_gains: PidGains,
    per_axis: int = 3,
    tolerance: float = BETA_TOLERANCE,
) -> LateralBeta:
    """The lateral beta of an inner class over a ``per_axis`` grid (module docstring, 1)."""
    choice = choose_beta(cascades(inner, inner_gains, LATERAL_BOX.grid(per_axis)), MRFT_BETA)
    kept = choice.fixed_worst <= choice.worst_case + tolerance
    return LateralBeta(choice.fixed_beta if kept else choice.beta, kept, choice)


@dataclass(frozen=True)
class LateralGroup(Result):
    """The lateral classes of one inner class.

    ``inner`` is inner class ``inner_class``'s normalised process and ``inner_gains``
    its normalised optimal PD; ``classes`` the lateral classes at ``beta.beta``.
    """

    inner_class: int
    inner: InnerProcess
    inner_gains: PidGains
    beta: LateralBeta
    classes: Classes[LateralCascade]


def lateral_group(
    inner_class: int,
    inner: InnerProcess,
    inner_gains: PidGains,
    *,
    per_axis: int = 8,
    beta_per_axis: int = 3,
    j_star: float = J_STAR,
    beta: float | None = None,
) -> LateralGroup:
    """The lateral classes of one inner class (module docstring).

    ``beta`` given skips the min-max (the choice then records that beta alone).
    """
    if beta is None:
        chosen = lateral_beta(inner, inner_gains, beta_per_axis)
    else:
        nothing = np.array([], dtype=float)
        chosen = LateralBeta(
            beta, kept_fixed=True, choice=BetaChoice(beta, np.nan, nothing, nothing, beta, np.nan)
        )
    candidates = cascades(inner, inner_gains, LATERAL_BOX.grid(per_axis))
    classes = discretise(joint_cost(candidates, chosen.beta), j_star)
    return LateralGroup(inner_class, inner, inner_gains, chosen, classes)


def group_coverage(
    group: LateralGroup, rng: np.random.Generator, n: int, j_star: float | None = None
) -> Coverage:
    """The joint cost of ``n`` random lateral processes with their best class of ``group``.

    The processes are drawn log-uniformly over the lateral box and seen through the
    group's inner loop.
    """
    samples = cascades(group.inner, group.inner_gains, LATERAL_BOX.sample(rng, n))
    return coverage(group.classes, samples, j_star)
