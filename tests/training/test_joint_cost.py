"""The joint cost between SOIPTD processes: normalisation, optimality, invariances."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from dnnmrft_cli.errors import SpecError
from dnnmrft_cli.plant.models import InnerProcess
from dnnmrft_cli.training.joint_cost import (
    MRFT_BETA,
    joint_cost,
    mrft_frequency,
    normalised,
)
from dnnmrft_cli.tuning.loop import GriddedLoop
from dnnmrft_cli.tuning.margins import stability_margins

# Corners and the middle of the seed's SOIPTD domain, and the QDrone's roll loop.
DOMAIN = [
    InnerProcess(K=68.0, T_prop=0.064, T1=0.2494, tau=0.0009),
    InnerProcess(K=1.0, T_prop=0.07, T1=0.2494, tau=0.0009),
    InnerProcess(K=1.0, T_prop=0.2, T1=1.0, tau=0.02),
    InnerProcess(K=3.0, T_prop=0.015, T1=0.2, tau=0.0005),
    InnerProcess(K=0.5, T_prop=0.3, T1=2.0, tau=0.03),
    InnerProcess(K=2.0, T_prop=0.1, T1=0.6, tau=0.005),
]


@pytest.fixture(scope="module")
def matrix():
    return joint_cost(DOMAIN)


@pytest.mark.parametrize("beta", [MRFT_BETA, -0.5, -0.1])
@pytest.mark.parametrize("process", DOMAIN)
def test_normalised_gain_is_one_at_the_mrft_test_phase(process, beta):
    unit = normalised(process, beta)
    omega = mrft_frequency(unit, beta)
    response = complex(unit.frequency_response(omega))
    assert abs(response) == pytest.approx(1.0, rel=1e-9)
    target = -math.pi + math.asin(beta)  # Eq. hb
    assert math.remainder(np.angle(response) - target, 2 * math.pi) == pytest.approx(0.0, abs=1e-6)
    # Only K changes, and the test frequency does not depend on it.
    assert (unit.T_prop, unit.T1, unit.tau) == (process.T_prop, process.T1, process.tau)
    assert (
        pytest.approx(unit.K, rel=1e-9) == normalised(replace(process, K=process.K * 37.0), beta).K
    )


def test_each_controller_costs_one_on_its_own_process(matrix):
    assert np.array_equal(np.diag(matrix.deterioration), np.ones(len(DOMAIN)))
    assert np.array_equal(matrix.symmetric, matrix.symmetric.T)
    assert np.all(matrix.symmetric >= matrix.deterioration)


def test_below_one_only_where_the_foreign_controller_leaves_the_box(matrix):
    """C_j is ISE-optimal on G_j within [20, 90] deg: C_i can only beat it outside."""
    for i, gains in enumerate(matrix.gains):
        for j, process in enumerate(matrix.processes):
            margins = stability_margins(GriddedLoop(process), gains)
            value = matrix.deterioration[i, j]
            if not np.isfinite(value):
                assert not margins.stable, (i, j)
            elif value < 1 - 1e-6:
                assert margins.phase_margin_deg < 20.0 - 0.05, (i, j, value)


def test_the_gain_of_a_process_does_not_matter():
    scaled = [replace(p, K=p.K * 10.0 ** (k - 2)) for k, p in enumerate(DOMAIN[:3])]
    assert np.allclose(
        joint_cost(scaled).deterioration, joint_cost(DOMAIN[:3]).deterioration, rtol=1e-6
    )


def test_near_processes_cost_nearly_nothing_far_ones_more_than_j_star():
    base = DOMAIN[5]
    near = replace(base, T1=base.T1 * 1.002)
    far = DOMAIN[2]
    j = joint_cost([base, near, far]).symmetric
    assert j[0, 1] == pytest.approx(1.0, abs=5e-3)
    assert j[0, 2] > 1.10


def test_sizes_are_bounded():
    with pytest.raises(SpecError, match="1 to 2000 processes"):
        joint_cost([])
