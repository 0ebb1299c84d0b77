"""The MRFT beta by min-max over a domain's optimal rules."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from dnnmrft_cli.errors import SpecError
from dnnmrft_cli.plant.models import InnerProcess
from dnnmrft_cli.training.mrft_beta import _rule, choose_beta, rule_deterioration
from dnnmrft_cli.tuning.cascade import INNER_CONSTRAINTS, tune_inner

CORNERS = [
    InnerProcess(K=1.0, T_prop=float(a), T1=float(b), tau=float(c))
    for a, b, c in itertools.product((0.015, 0.3), (0.2, 2.0), (0.0005, 0.03))
]


@pytest.fixture(scope="module")
def choice():
    return choose_beta(CORNERS)


def test_each_rule_reproduces_its_own_optimum():
    """Rule i measured on process i (its MRFT test point at its beta) gives the tuned ISE."""
    tuned = [tune_inner(p, INNER_CONSTRAINTS) for p in CORNERS]
    cost = rule_deterioration([_rule(t) for t in tuned], CORNERS, np.array([t.ise for t in tuned]))
    assert np.diag(cost) == pytest.approx(np.ones(len(CORNERS)), rel=1e-6)


def test_the_choice_is_the_min_max(choice):
    assert choice.worst_case == pytest.approx(float(np.min(choice.worst)))
    assert choice.beta == choice.betas[int(np.argmin(choice.worst))]
    assert np.all(choice.worst >= 1 - 1e-6)  # every rule is optimal on its own process
    assert -1 < choice.beta < 0
    assert choice.fixed_beta == -0.73
    assert choice.fixed_worst >= 1 - 1e-6


def test_one_process_keeps_its_own_rule():
    single = choose_beta(CORNERS[:1])
    assert single.worst_case == pytest.approx(1.0, rel=1e-6)
    assert single.beta == pytest.approx(
        float(tune_inner(CORNERS[0], INNER_CONSTRAINTS).rule["beta"])
    )


def test_sizes_are_bounded():
    with pytest.raises(SpecError, match="1 to 500 processes"):
        choose_beta([])
