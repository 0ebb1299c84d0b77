"""The not-a-knot cubic spline: exact on cubics, and scipy's CubicSpline on any nodes."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.interpolate
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from dnnmrft_cli.errors import SpecError
from dnnmrft_cli.spline import CubicSpline

spacings = arrays(np.float64, st.integers(3, 40), elements=st.floats(0.02, 3.0))


def nodes_from(gaps, start):
    return start + np.concatenate([[0.0], np.cumsum(gaps)])


def evaluation_points(x):
    """Inside, on every node, and a tenth of the span beyond each end (extrapolated)."""
    span = x[-1] - x[0]
    return np.concatenate([np.linspace(x[0] - 0.1 * span, x[-1] + 0.1 * span, 301), x])


@given(
    gaps=spacings,
    start=st.floats(-5, 5),
    coefficients=arrays(np.float64, 4, elements=st.floats(-3, 3)),
)
def test_reproduces_any_cubic(gaps, start, coefficients):
    """Not-a-knot reproduces a cubic polynomial exactly (an independent oracle)."""
    x = nodes_from(gaps, start)
    spline = CubicSpline.fit(x, np.polyval(coefficients, x))
    at = evaluation_points(x)
    scale = np.max(np.abs(np.polyval(np.abs(coefficients), np.abs(at)))) + 1.0
    np.testing.assert_allclose(spline(at), np.polyval(coefficients, at), rtol=0, atol=1e-10 * scale)


@given(gaps=spacings, start=st.floats(-5, 5), data=st.data())
def test_matches_scipy(gaps, start, data):
    x = nodes_from(gaps, start)
    y = data.draw(arrays(np.float64, (x.size, 2), elements=st.floats(-10, 10)))
    ours = CubicSpline.fit(x, y)
    theirs = scipy.interpolate.CubicSpline(x, y)
    at = evaluation_points(x)
    # Uneven nodes make the spline overshoot (to 100x the data): compare on its own scale.
    scale = max(1.0, float(np.max(np.abs(theirs(at)))))
    np.testing.assert_allclose(ours(at), theirs(at), rtol=0, atol=1e-10 * scale)
    # At the nodes the spline is the data up to rounding of its own (overshooting) scale.
    np.testing.assert_allclose(ours(x), y, rtol=0, atol=1e-12 * scale)
    for column in range(2):
        np.testing.assert_allclose(
            CubicSpline.fit(x, y[:, column])(at), ours(at)[:, column], atol=1e-12 * scale
        )


def test_test_point_table_nodes():
    """The optimiser's table: 41 uniform nodes over the beta box, a smooth function."""
    x = np.linspace(-0.99, 0.9, 41)
    y = np.log(1.0 + np.exp(2 * x)) - np.arcsin(0.9 * x)
    at = np.random.default_rng(0).uniform(-0.99, 0.9, 1000)
    ours = CubicSpline.fit(x, y)(at)
    theirs = scipy.interpolate.CubicSpline(x, y)(at)
    np.testing.assert_allclose(ours, theirs, rtol=0, atol=1e-12 * np.abs(y).max())
    assert ours.shape == at.shape


@pytest.mark.parametrize(
    ("x", "y"),
    [
        ([0.0, 1.0, 2.0], [0.0, 1.0, 0.0]),
        ([0.0, 1.0, 1.0, 2.0], [0.0, 1.0, 1.0, 0.0]),
        ([0.0, 1.0, 2.0, 3.0], [0.0, 1.0]),
    ],
)
def test_refuses_bad_nodes(x, y):
    with pytest.raises(SpecError, match="nodes"):
        CubicSpline.fit(x, y)
