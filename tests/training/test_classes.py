"""Classes by joint cost: the set cover's guarantee, and coverage measured two ways."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from dnnmrft_cli.errors import SpecError
from dnnmrft_cli.plant.controller import PidGains
from dnnmrft_cli.plant.models import InnerProcess
from dnnmrft_cli.training.classes import J_STAR, coverage, discretise, domain_classes
from dnnmrft_cli.training.joint_cost import MRFT_BETA, JointCost


def _grid(n: int) -> list[InnerProcess]:
    """n per axis, log-spaced over the seed's SOIPTD domain."""
    axes = (np.geomspace(0.015, 0.3, n), np.geomspace(0.2, 2.0, n), np.geomspace(0.0005, 0.03, n))
    return [
        InnerProcess(K=1.0, T_prop=float(a), T1=float(b), tau=float(c))
        for a, b, c in itertools.product(*axes)
    ]


@pytest.fixture(scope="module")
def classes():
    return domain_classes(_grid(3))


def _chain(n: int, step: float) -> JointCost:
    """A synthetic 1-D domain whose cost grows by ``step`` per index of distance."""
    index = np.arange(n)
    cost = 1.0 + step * np.abs(index[:, None] - index[None, :])
    dummy = InnerProcess(K=1.0, T_prop=0.1, T1=0.5, tau=0.01)
    return JointCost(MRFT_BETA, (dummy,) * n, (PidGains(1.0),) * n, cost)


def test_every_candidate_is_within_j_star_of_its_class(classes):
    cost = classes.candidates.symmetric
    members = np.array(classes.members)
    assert np.all(cost[members[classes.assignment], np.arange(cost.shape[0])] <= J_STAR)
    assert len(set(classes.members)) == len(classes.members)


@pytest.mark.parametrize(
    ("n", "step", "expected"),
    [(9, 0.05, 2), (10, 0.05, 2), (11, 0.05, 3), (7, 0.2, 7), (5, 0.01, 1)],
)
def test_a_chain_needs_one_class_per_covering_interval(n, step, expected):
    """Cost 1 + step |i - j|: at 1.10 a class covers the 2 (1.10 - 1) / step + 1 nearest."""
    assert len(discretise(_chain(n, step)).members) == expected


def test_coverage_agrees_with_the_matrix_on_the_candidates(classes):
    """The coverage path (tuning each sample anew) against the joint-cost matrix."""
    candidates = _grid(3)
    measured = coverage(classes, candidates)
    expected = classes.candidates.symmetric[list(classes.members)].min(axis=0)
    assert measured.cost == pytest.approx(expected, rel=1e-9)
    assert measured.covered == 1.0
    on_classes = coverage(classes, list(classes.processes))
    assert on_classes.cost == pytest.approx(np.ones(len(classes.members)), rel=1e-12)


def test_bad_targets_and_empty_samples_are_refused(classes):
    with pytest.raises(SpecError, match="at least 1"):
        discretise(classes.candidates, 0.9)
    with pytest.raises(SpecError, match="at least one sample"):
        coverage(classes, [])
