"""Discretising a domain into classes by joint cost (seed "Identification Steps" 2-6).

A set of classes *covers* a set of processes at ``J*`` when every process has a class
whose symmetrised joint cost with it is at most ``J*`` (1.10 in the seed): identifying
that class and tuning with its controller then costs at most 10 % ISE over the
process's own optimum. :func:`discretise` chooses the classes among candidate processes
by a greedy set cover on their joint-cost matrix (each step adds the candidate that
covers most of the still uncovered ones, ties to the lowest index), which covers every
candidate by construction; :func:`coverage` measures the guarantee on other processes
of the domain (random points, say), which the candidates only sample.

Both domains use the same code: inner (SOIPTD) processes with their inner PDs, and
lateral cascades (one inner class's closed loop times a lateral process) with the outer
controllers of the joint-cost matrix (:mod:`.joint_cost`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Generic

import numpy as np
from numpy.typing import NDArray

from dnnmrft_cli.errors import SpecError
from dnnmrft_cli.serialise import Result
from dnnmrft_cli.training.joint_cost import (
    MRFT_BETA,
    JointCost,
    P,
    joint_cost,
    normalised,
    optimal_tuning,
)
from dnnmrft_cli.tuning.ise import gains_ise
from dnnmrft_cli.tuning.loop import GriddedLoop

__all__ = ["J_STAR", "Classes", "Coverage", "coverage", "discretise", "domain_classes"]

#: The seed's target joint cost between a process and its class.
J_STAR = 1.10


@dataclass(frozen=True)
class Classes(Result, Generic[P]):
    """Classes chosen among candidates.

    ``members[k]`` is the candidate index of class ``k``; ``assignment[c]`` the class
    that covers candidate ``c`` (its lowest cost).
    """

    j_star: float
    beta: float
    members: tuple[int, ...]
    assignment: NDArray[np.intp]
    candidates: JointCost[P]

    @property
    def processes(self) -> tuple[P, ...]:
        """The classes' (normalised) processes."""
        return tuple(self.candidates.processes[m] for m in self.members)


def discretise(candidates: JointCost[P], j_star: float = J_STAR) -> Classes[P]:
    """Greedy set cover of ``candidates`` at ``j_star`` (module docstring)."""
    if not j_star >= 1.0:
        msg = f"the target joint cost must be at least 1, got {j_star:g}"
        raise SpecError(msg)
    within = candidates.symmetric <= j_star  # within[i, j]: class i covers process j
    uncovered = np.ones(within.shape[0], dtype=bool)
    members: list[int] = []
    while uncovered.any():
        gain = (within & uncovered).sum(axis=1)
        best = int(np.argmax(gain))  # a candidate always covers itself: gain >= 1
        members.append(best)
        uncovered &= ~within[best]
    chosen = candidates.symmetric[members]
    assignment = np.asarray(np.argmin(chosen, axis=0), dtype=np.intp)
    return Classes(j_star, candidates.beta, tuple(members), assignment, candidates)


@dataclass(frozen=True)
class Coverage(Result):
    """How well classes serve other processes.

    ``cost[s]`` is the lowest symmetrised joint cost of sample ``s`` with any class,
    ``covered`` the fraction of samples within ``J*``.
    """

    j_star: float
    cost: NDArray[np.float64]
    covered: float


def coverage(classes: Classes[P], samples: Sequence[P], j_star: float | None = None) -> Coverage:
    """The joint cost of each of ``samples`` with its best class (module docstring).

    Samples are normalised at the classes' beta and tuned as the candidates were;
    ``covered`` counts those within ``j_star`` (default: the classes' own).
    """
    if not samples:
        msg = "coverage needs at least one sample process"
        raise SpecError(msg)
    beta = classes.beta
    tuning = classes.candidates
    reference = tuning.reference
    class_gains = [classes.candidates.gains[m] for m in classes.members]
    class_loops = [GriddedLoop(p) for p in classes.processes]
    best = np.empty(len(samples))
    class_ise = np.array(
        [gains_ise(loop, g, reference) for g, loop in zip(class_gains, class_loops, strict=True)]
    )
    for s, process in enumerate(samples):
        unit = normalised(process, beta)
        own = optimal_tuning(unit, tuning.structure, reference, tuning.constraints).gains
        loop = GriddedLoop(unit)
        forward = gains_ise(loop, class_gains, reference) / gains_ise(loop, own, reference)
        backward = np.array([gains_ise(cl, own, reference) for cl in class_loops]) / class_ise
        best[s] = float(np.min(np.maximum(forward, backward)))
    target = classes.j_star if j_star is None else j_star
    return Coverage(target, best, float(np.mean(best <= target)))


def domain_classes(
    candidates: Sequence[P], beta: float = MRFT_BETA, j_star: float = J_STAR
) -> Classes[P]:
    """Classes of ``candidates``: their joint cost, then :func:`discretise`."""
    return discretise(joint_cost(candidates, beta), j_star)
