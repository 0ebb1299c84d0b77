"""The identification domains: the seed's boxes, log-spaced grids, log-uniform samples."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dnnmrft_cli.errors import SpecError
from dnnmrft_cli.identification.domains import INNER_BOX, LATERAL_BOX, Box
from dnnmrft_cli.plant.models import InnerProcess, LateralProcess


def test_boxes_are_the_seeds() -> None:
    assert INNER_BOX.names == ("T_prop", "T1", "tau")
    assert INNER_BOX.lows == (0.015, 0.2, 0.0005)
    assert INNER_BOX.highs == (0.3, 2.0, 0.03)
    assert LATERAL_BOX.names == ("T2", "tau")
    assert LATERAL_BOX.lows == (0.2, 0.0005)
    assert LATERAL_BOX.highs == (6.0, 0.15)


def test_grid_is_log_spaced_with_corners() -> None:
    grid = INNER_BOX.grid(4)
    assert grid.shape == (64, 3)
    for axis, (lo, hi) in enumerate(zip(INNER_BOX.lows, INNER_BOX.highs, strict=True)):
        values = np.unique(grid[:, axis])
        assert values.size == 4
        assert values[0] == pytest.approx(lo)
        assert values[-1] == pytest.approx(hi)
        ratios = values[1:] / values[:-1]
        assert ratios == pytest.approx(np.full(3, (hi / lo) ** (1 / 3)))
    assert INNER_BOX.contains(grid).all()
    # One point per axis: the geometric centre.
    centre = LATERAL_BOX.grid(1)
    assert centre[0] == pytest.approx([math.sqrt(0.2 * 6.0), math.sqrt(0.0005 * 0.15)])


def test_sample_is_log_uniform_and_seeded() -> None:
    points = LATERAL_BOX.sample(np.random.default_rng(3), 20000)
    again = LATERAL_BOX.sample(np.random.default_rng(3), 20000)
    np.testing.assert_array_equal(points, again)
    assert LATERAL_BOX.contains(points).all()
    # log-uniform: the fraction below the geometric mean is one half, below the
    # arithmetic mean much more than one half.
    for axis, (lo, hi) in enumerate(zip(LATERAL_BOX.lows, LATERAL_BOX.highs, strict=True)):
        below_geo = np.mean(points[:, axis] < math.sqrt(lo * hi))
        assert below_geo == pytest.approx(0.5, abs=0.02)
        assert np.mean(points[:, axis] < (lo + hi) / 2) > 0.75


def test_contains_refuses_outside_points() -> None:
    assert INNER_BOX.contains([0.1, 1.0, 0.01])
    assert not INNER_BOX.contains([0.1, 2.5, 0.01])
    assert not INNER_BOX.contains([0.01, 1.0, 0.01])
    np.testing.assert_array_equal(LATERAL_BOX.contains([[1.0, 0.1], [1.0, 0.2]]), [True, False])
    with pytest.raises(SpecError, match="2 parameters"):
        LATERAL_BOX.contains([1.0, 0.1, 0.2])


def test_processes_from_points() -> None:
    process = INNER_BOX.process([0.064, 0.2494, 0.0009], K=68.0)
    assert process == InnerProcess(K=68.0, T_prop=0.064, T1=0.2494, tau=0.0009)
    np.testing.assert_allclose(INNER_BOX.point(process), [0.064, 0.2494, 0.0009])
    outer = LATERAL_BOX.lateral_processes(LATERAL_BOX.grid(2))
    assert len(outer) == 4
    assert all(isinstance(p, LateralProcess) and p.K == 1.0 for p in outer)
    with pytest.raises(SpecError, match="inner domain"):
        LATERAL_BOX.inner_processes(LATERAL_BOX.grid(2))


def test_bad_arguments_are_one_line_errors() -> None:
    with pytest.raises(SpecError, match="points per axis"):
        INNER_BOX.grid(0)
    with pytest.raises(SpecError, match="points per axis"):
        INNER_BOX.grid(10**4)
    with pytest.raises(SpecError, match="0 to"):
        INNER_BOX.sample(np.random.default_rng(0), -1)
    with pytest.raises(SpecError, match="low < high"):
        Box("inner", ("T1",), (2.0,), (1.0,))


@settings(max_examples=50, deadline=None)
@given(st.integers(min_value=1, max_value=12), st.integers(min_value=0, max_value=2**32 - 1))
def test_grid_and_sample_stay_inside(per_axis: int, seed: int) -> None:
    grid = LATERAL_BOX.grid(per_axis)
    assert grid.shape == (per_axis**2, 2)
    assert LATERAL_BOX.contains(grid).all()
    points = INNER_BOX.sample(np.random.default_rng(seed), 50)
    assert INNER_BOX.contains(points).all()
