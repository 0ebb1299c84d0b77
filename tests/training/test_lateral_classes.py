"""Lateral classes per inner class: the cascades' joint cost, the lateral beta, the cover."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from dnnmrft_cli.identification.class_costs import OUTER_CONSTRAINTS
from dnnmrft_cli.identification.domains import LATERAL_BOX
from dnnmrft_cli.plant.cascade import LateralCascade
from dnnmrft_cli.plant.models import InnerProcess, LateralProcess
from dnnmrft_cli.training.classes import J_STAR
from dnnmrft_cli.training.joint_cost import joint_cost, mrft_frequency, normalised
from dnnmrft_cli.training.lateral_classes import cascades, lateral_beta, lateral_group
from dnnmrft_cli.training.mrft_beta import _rule, rule_deterioration
from dnnmrft_cli.tuning.cascade import tune_inner
from dnnmrft_cli.tuning.ise import integral_square_error
from dnnmrft_cli.tuning.loop import GriddedLoop
from dnnmrft_cli.tuning.optimal import tune_loop
from dnnmrft_cli.tuning.results import tune

# The QDrone's roll loop (normalised) closed by its optimal PD.
INNER = normalised(InnerProcess(K=1.0, T_prop=0.064, T1=0.2494, tau=0.0009))
GAINS = tune_inner(INNER).gains
CORNERS = cascades(INNER, GAINS, LATERAL_BOX.grid(2))


@pytest.fixture(scope="module")
def matrix():
    return joint_cost(CORNERS, -0.73)


def test_cascades_are_normalised_through_the_outer_gain(matrix):
    for original, unit in zip(CORNERS, matrix.processes, strict=True):
        omega = mrft_frequency(unit, -0.73)
        response = complex(unit.frequency_response(np.array(omega)))
        assert abs(response) == pytest.approx(1.0, rel=1e-9)
        target = -math.pi + math.asin(-0.73)
        assert math.remainder(np.angle(response) - target, 2 * math.pi) == pytest.approx(
            0, abs=1e-6
        )
        # only the outer K moves; the inner loop is the class's own
        assert unit.inner == original.inner
        assert unit.inner_gains == original.inner_gains
        assert (unit.outer.T2, unit.outer.tau) == (original.outer.T2, original.outer.tau)


def test_lateral_joint_cost_is_a_joint_cost(matrix):
    assert np.array_equal(np.diag(matrix.deterioration), np.ones(len(CORNERS)))
    sym = matrix.symmetric
    assert np.array_equal(sym, sym.T)
    assert np.all(sym >= matrix.deterioration)
    assert np.all(sym >= 1.0 - 1e-9)  # the outer box [0.5, 90] deg holds every optimum
    assert np.all(sym[~np.eye(len(CORNERS), dtype=bool)] > 1.0)  # distinct corners differ
    # the outer K does not matter
    scaled = [replace(c, outer=replace(c.outer, K=10.0**k)) for k, c in enumerate(CORNERS)]
    np.testing.assert_allclose(
        joint_cost(scaled, -0.73).deterioration, matrix.deterioration, rtol=1e-6
    )


def test_each_entry_is_the_ise_ratio(matrix):
    """J(i, j) recomputed from the tuned gains and the exact ISE of the cascade."""
    i, j = 0, 3
    loop = GriddedLoop(matrix.processes[j])
    gi, gj = matrix.gains[i], matrix.gains[j]
    ise = integral_square_error(
        loop, np.array([gi.kp, gj.kp]), np.array([gi.ki, gj.ki]), np.array([gi.kd, gj.kd])
    )
    assert matrix.deterioration[i, j] == pytest.approx(ise[0] / ise[1], rel=1e-12)


def test_class_controllers_are_what_dnnmrft_tune_gives():
    """The outer PD (step) and PID (ramp) of a class are tune's for that cascade."""
    outer = LateralProcess(K=1.1516, T2=1.1629, tau=0.0005)
    inner = InnerProcess(K=68.0, T_prop=0.064, T1=0.2494, tau=0.0009)
    cascade = LateralCascade(inner, tune_inner(inner).gains, outer)
    for structure, reference, name in (("pd", "step", "pd-pd"), ("pid", "ramp", "pd-pid")):
        mine = tune_loop(cascade, structure, reference, OUTER_CONSTRAINTS).gains
        theirs = tune("y", outer, inner=inner, structure=name).gains
        assert (mine.kp, mine.ki, mine.kd) == pytest.approx(
            (theirs.kp, theirs.ki, theirs.kd), rel=1e-9
        )


def test_lateral_beta_min_max_reproduces_each_rule_and_picks_the_min_max():
    chosen = lateral_beta(INNER, GAINS, per_axis=2)
    choice = chosen.choice
    assert choice.worst_case == pytest.approx(float(np.min(choice.worst)))
    assert np.all(choice.worst >= 1 - 1e-6)
    tuned = [tune_loop(c, "pd", "step", OUTER_CONSTRAINTS) for c in CORNERS]
    cost = rule_deterioration([_rule(t) for t in tuned], CORNERS, np.array([t.ise for t in tuned]))
    # rule i measured on its own process at its own beta gives back its optimum
    assert np.diag(cost) == pytest.approx(np.ones(len(CORNERS)), rel=1e-6)
    np.testing.assert_allclose(cost.max(axis=1), choice.worst, rtol=1e-9)
    if chosen.kept_fixed:
        assert chosen.beta == -0.73
        assert choice.fixed_worst <= choice.worst_case + 0.01
    else:
        assert chosen.beta == choice.beta


def test_every_lateral_candidate_is_covered_by_construction():
    group = lateral_group(0, INNER, GAINS, per_axis=3, beta=-0.73)
    classes = group.classes
    sym = classes.candidates.symmetric
    members = np.array(classes.members)
    assert np.all(sym[members].min(axis=0) <= J_STAR)
    assert np.all(sym[members[classes.assignment], np.arange(sym.shape[0])] <= J_STAR)
    assert group.beta.beta == -0.73
