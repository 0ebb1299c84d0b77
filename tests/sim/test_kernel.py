"""Pieces of the compiled simulator against independent references (scipy, arithmetic)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from dnnmrft_cli.sim import control, rotation
from dnnmrft_cli.sim.flight import Wind, wind_tables

EPS = float(np.finfo(float).eps)


def _rotvec(matrix: np.ndarray) -> np.ndarray:
    return np.array(rotation.rotation_vector(tuple(matrix.ravel())))


@settings(max_examples=200, deadline=None)
@given(
    st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=3).filter(
        lambda v: np.linalg.norm(v) > 1e-3
    ),
    st.floats(0.0, np.pi - 1e-9),
)
def test_rotation_vector_is_scipys(axis, angle):
    """Eq. rodrigues_formula inverted, for every angle from 0 up to just below pi."""
    vec = np.asarray(axis) / np.linalg.norm(axis) * angle
    matrix = Rotation.from_rotvec(vec).as_matrix()
    got = _rotvec(matrix)
    # only at pi itself is the sign of the axis free (+v and -v are the same rotation)
    if angle > np.pi - 1e-7:
        assert min(np.linalg.norm(got - vec), np.linalg.norm(got + vec)) < 1e-6
    else:
        np.testing.assert_allclose(got, vec, atol=1e-6)


@settings(max_examples=200, deadline=None)
@given(
    st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=3).filter(
        lambda v: np.linalg.norm(v) > 1e-3
    ),
    st.floats(np.pi - 2e-3, np.pi - 1e-6),
)
def test_rotation_vector_near_pi(axis, angle):
    """The near-pi branch: axis and sign from the symmetric and antisymmetric parts."""
    vec = np.asarray(axis) / np.linalg.norm(axis) * angle
    got = _rotvec(Rotation.from_rotvec(vec).as_matrix())
    np.testing.assert_allclose(got, vec, atol=1e-6)


def test_rotation_vector_singularities():
    assert np.allclose(_rotvec(np.eye(3)), 0.0)
    vec = np.array([1e-7, -2e-7, 3e-7])
    theta = float(np.linalg.norm(vec))
    # The small-angle branch takes delta / (2 sin delta) as 1/2: the vector comes out short
    # by delta^2 / 6 of its length. Twice that, plus the entries' rounding (eps of delta).
    atol = theta * (theta**2 / 3 + 16 * EPS)
    tiny = Rotation.from_rotvec(vec).as_matrix()
    np.testing.assert_allclose(_rotvec(tiny), vec, rtol=0, atol=atol)
    for axis in np.eye(3):
        half_turn = Rotation.from_rotvec(np.pi * axis).as_matrix()
        got = _rotvec(half_turn)
        assert np.linalg.norm(got) == pytest.approx(np.pi, abs=1e-6)
        assert abs(got @ axis) == pytest.approx(np.pi, abs=1e-6)


def _mix(ut, ur, up, uy):
    out = np.empty(4)
    sat = control.mix(ut, ur, up, uy, out)
    return out, sat


def test_mixer_inverts_the_seed_matrix_when_unsaturated():
    out, sat = _mix(0.5, 0.05, -0.02, 0.01)
    assert not sat
    signs = np.array([[1, 1, 1, 1], [1, -1, -1, 1], [1, 1, -1, -1], [1, -1, 1, -1]])
    # Eq. motor_commands_to_force in normalised units: f_T = sum, torques = signs @ c
    # To the rounding of the mixer and of these 4-term sums: 64 eps of the commands.
    atol = 64 * np.finfo(float).eps * np.abs(out).sum()
    np.testing.assert_allclose(signs @ out / 4, [0.5, 0.05, -0.02, 0.01], rtol=0, atol=atol)


def test_mixer_gives_up_yaw_first_then_thrust():
    out, sat = _mix(0.5, 0.1, 0.1, 0.45)  # yaw alone would push a rotor past 1
    assert sat
    assert out.min() >= 0.0
    assert out.max() <= 1.0
    signs = np.array([[1, -1, -1, 1], [1, 1, -1, -1]])
    atol = 64 * np.finfo(float).eps * np.abs(out).sum()
    np.testing.assert_allclose(signs @ out / 4, [0.1, 0.1], rtol=0, atol=atol)  # roll, pitch kept
    out, sat = _mix(0.95, 0.1, 0.0, 0.0)  # roll needs room above: thrust gives it up
    assert sat
    assert out.max() == pytest.approx(1.0)
    assert (out[0] - out[1]) / 2 == pytest.approx(0.1)


def test_gust_statistics():
    """The gust table is the first-order Markov process it claims (std and correlation)."""
    rng = np.random.default_rng(3)
    wind = Wind(mean=(4.0, 0.0, 0.0), gust_intensity=0.25, gust_length_m=8.0, ramp_s=0.0)
    tables = wind_tables([wind] * 200, 60.0, rng, 0.02)
    gust = tables[:, :, :] - np.array([4.0, 0.0, 0.0])
    assert gust.std() == pytest.approx(0.25 * 4.0, rel=0.03)
    a = np.exp(-0.02 * 4.0 / 8.0)
    lag1 = np.mean(gust[:, 1:, :] * gust[:, :-1, :]) / np.mean(gust**2)
    assert lag1 == pytest.approx(a, abs=0.01)
    assert abs(gust.mean()) < 0.05


def test_wind_ramps_in_smoothly():
    rng = np.random.default_rng(0)
    table = wind_tables([Wind(mean=(0.0, 5.0, 0.0), ramp_s=1.0)], 3.0, rng, 0.02)[0]
    assert table[0, 1] == 0.0
    assert table[25, 1] == pytest.approx(2.5)  # half-way up the smoothstep
    assert np.all(table[50:, 1] == pytest.approx(5.0))
    assert np.all(np.diff(table[:, 1]) >= 0.0)
