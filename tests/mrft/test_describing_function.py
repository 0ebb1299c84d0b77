"""The MRFT describing function (Eq. mrft_df) and the harmonic balance (Eq. hb)."""

from __future__ import annotations

import doctest

import control
import numpy as np
import pytest
from scipy.optimize import brentq

from dnnmrft_cli.errors import PhysicalRangeError
from dnnmrft_cli.mrft import describing_function as df_module
from dnnmrft_cli.mrft.describing_function import (
    LimitCycle,
    harmonic_balance_phase,
    mrft_describing_function,
    predict_limit_cycle,
)
from dnnmrft_cli.mrft.law import MrftLaw, MrftParameters
from dnnmrft_cli.plant.cascade import LateralCascade
from dnnmrft_cli.plant.controller import PidGains
from dnnmrft_cli.plant.models import InnerProcess, LateralProcess

QDRONE_ROLL = InnerProcess(K=68.0, T_prop=0.064, T1=0.2494, tau=0.0009)


class ScalarMrft:
    """The law as a stateful scalar nonlinearity for ``control.describing_function``."""

    def __init__(self, beta: float, h: float) -> None:
        params = MrftParameters(beta=beta, h=h, hold_time_s=0.0, confirm_samples=1)
        self._law = MrftLaw(params, size=1, dt=1.0)

    def _isstatic(self) -> bool:
        return False  # control then runs one warm-up cycle first

    def __call__(self, x: float) -> float:
        return float(self._law.step(np.array([x]))[0])


@pytest.mark.parametrize("beta", [-0.9, -0.73, -0.3, 0.0, 0.3, 0.7])
@pytest.mark.parametrize("amplitude", [0.05, 1.0, 7.5])
def test_describing_function_matches_python_control(beta: float, amplitude: float) -> None:
    h = 0.6
    numeric = control.describing_function(ScalarMrft(beta, h), amplitude, num_points=2000)
    analytic = mrft_describing_function(beta, h, amplitude)
    scale = 4 * h / (np.pi * amplitude)
    assert abs(complex(np.ravel(numeric)[0]) - complex(analytic)) <= 1e-2 * scale


def test_describing_function_broadcasts_and_has_the_mrft_phase() -> None:
    beta = np.array([-0.73, 0.0, 0.5])[:, None]
    amplitude = np.array([0.5, 2.0])
    n = mrft_describing_function(beta, 1.0, amplitude)
    assert n.shape == (3, 2)
    np.testing.assert_allclose(np.abs(n), 4 / (np.pi * amplitude) * np.ones((3, 1)))
    np.testing.assert_allclose(np.angle(n), -np.arcsin(beta) * np.ones((1, 2)))


def test_harmonic_balance_phase() -> None:
    np.testing.assert_allclose(
        harmonic_balance_phase([-0.73, 0.0]), [-np.pi - 0.8183, -np.pi], atol=1e-4
    )


@pytest.mark.parametrize("beta", [-0.9, -0.73, 0.0, 0.4])
def test_prediction_satisfies_the_harmonic_balance(beta: float) -> None:
    h = 0.06
    cycle = predict_limit_cycle(QDRONE_ROLL, beta, h)
    assert isinstance(cycle.frequency_rad_s, float)
    g = complex(QDRONE_ROLL.frequency_response(cycle.frequency_rad_s))
    balance = complex(mrft_describing_function(beta, h, cycle.amplitude)) * g
    assert abs(balance + 1) < 1e-9
    assert cycle.period_s == pytest.approx(2 * np.pi / cycle.frequency_rad_s)


def test_prediction_is_the_lowest_frequency_at_the_test_phase() -> None:
    # Independent root: the SOIPTD phase is monotonic, -pi/2 - atan - atan - tau w.
    p = QDRONE_ROLL
    beta = -0.73

    def phase(w: float) -> float:
        return -np.pi / 2 - np.arctan(p.T_prop * w) - np.arctan(p.T1 * w) - p.tau * w

    w0 = brentq(lambda w: phase(w) - (-np.pi + np.arcsin(beta)), 1e-3, 1e4, xtol=1e-12)
    cycle = predict_limit_cycle(p, beta, 0.06)
    assert cycle.frequency_rad_s == pytest.approx(w0, rel=1e-9)
    assert cycle.amplitude == pytest.approx(4 * 0.06 * abs(p.frequency_response(w0)) / np.pi)


def test_batch_prediction_equals_single_predictions() -> None:
    batch = InnerProcess(
        K=np.array([68.0, 10.0, 3.0]),
        T_prop=np.array([0.064, 0.3, 0.015]),
        T1=np.array([0.2494, 2.0, 0.2]),
        tau=np.array([0.0009, 0.03, 0.0005]),
    )
    h = np.array([0.06, 0.1, 0.2])
    cycles = predict_limit_cycle(batch, -0.73, h)
    assert isinstance(cycles.period_s, np.ndarray)
    assert cycles.period_s.shape == (3,)
    for i in range(3):
        one = InnerProcess(
            K=float(batch.K[i]),  # type: ignore[index]
            T_prop=float(batch.T_prop[i]),  # type: ignore[index]
            T1=float(batch.T1[i]),  # type: ignore[index]
            tau=float(batch.tau[i]),  # type: ignore[index]
        )
        single = predict_limit_cycle(one, -0.73, float(h[i]))
        assert cycles.frequency_rad_s[i] == pytest.approx(single.frequency_rad_s, rel=1e-9)  # type: ignore[index]
        assert cycles.amplitude[i] == pytest.approx(single.amplitude, rel=1e-9)  # type: ignore[index]


def test_many_betas_for_one_process() -> None:
    betas = np.array([-0.8, -0.73, 0.0])
    cycles = predict_limit_cycle(QDRONE_ROLL, betas, 0.06)
    assert np.all(np.diff(cycles.frequency_rad_s) < 0)  # more lead, higher frequency
    assert cycles.to_dict()["period_s"] == pytest.approx(list(2 * np.pi / cycles.frequency_rad_s))


def test_lateral_and_cascade_predictions() -> None:
    outer = LateralProcess(K=3.0, T2=1.0, tau=0.02)
    lateral = predict_limit_cycle(outer, -0.73, 0.1)
    phase = np.angle(outer.frequency_response(lateral.frequency_rad_s))
    assert abs(np.exp(1j * (phase - (-np.pi + np.arcsin(-0.73)))) - 1) < 1e-9
    cascade = LateralCascade(QDRONE_ROLL, PidGains(0.4, 0.0, 0.06), outer)
    cycle = predict_limit_cycle(cascade, -0.73, 0.1)
    g = complex(cascade.frequency_response(np.array(cycle.frequency_rad_s)))
    assert abs(complex(mrft_describing_function(-0.73, 0.1, cycle.amplitude)) * g + 1) < 1e-9
    # The closed inner loop adds lag: the cascade oscillates slower than the bare process.
    assert cycle.period_s > lateral.period_s


def test_batched_cascade_prediction_solves_each_member() -> None:
    outer = LateralProcess(K=np.array([3.0, 9.81]), T2=np.array([1.0, 2.0]), tau=0.02)
    cycles = predict_limit_cycle(
        LateralCascade(QDRONE_ROLL, PidGains(0.4, 0.0, 0.06), outer), -0.73, 0.1
    )
    for i, (k, t2) in enumerate([(3.0, 1.0), (9.81, 2.0)]):
        single = LateralCascade(
            QDRONE_ROLL, PidGains(0.4, 0.0, 0.06), LateralProcess(K=k, T2=t2, tau=0.02)
        )
        one = predict_limit_cycle(single, -0.73, 0.1)
        assert cycles.period_s[i] == pytest.approx(one.period_s, rel=1e-12)  # type: ignore[index]
        assert cycles.amplitude[i] == pytest.approx(one.amplitude, rel=1e-12)  # type: ignore[index]
    mismatched = LateralCascade(
        InnerProcess(K=np.array([1.0, 2.0, 3.0]), T_prop=0.1, T1=1.0, tau=0.01),
        PidGains(0.4, 0.0, 0.06),
        outer,
    )
    with pytest.raises(PhysicalRangeError):
        predict_limit_cycle(mismatched, -0.73, 0.1)


def test_no_crossing_gives_nan() -> None:
    # Without delay the lateral phase stays above -pi: no beta <= 0 can balance it.
    p = LateralProcess(K=1.0, T2=1.0, tau=0.0)
    cycle = predict_limit_cycle(p, -0.5, 1.0)
    assert np.isnan(cycle.frequency_rad_s)
    assert np.isnan(cycle.amplitude)
    assert cycle.to_dict() == {"frequency_rad_s": None, "period_s": None, "amplitude": None}


@pytest.mark.parametrize(
    ("beta", "h", "amplitude"),
    [(1.0, 1.0, 1.0), (-1.2, 1.0, 1.0), (0.0, 0.0, 1.0), (0.0, 1.0, 0.0)],
)
def test_invalid_arguments_raise(beta: float, h: float, amplitude: float) -> None:
    with pytest.raises(PhysicalRangeError):
        mrft_describing_function(beta, h, amplitude)
    if amplitude > 0:
        with pytest.raises(PhysicalRangeError):
            predict_limit_cycle(QDRONE_ROLL, beta, h)


def test_limit_cycle_to_dict_with_arrays() -> None:
    cycle = LimitCycle(
        np.array([1.0, np.nan]), np.array([2 * np.pi, np.nan]), np.array([0.5, np.nan])
    )
    assert cycle.to_dict() == {
        "frequency_rad_s": [1.0, None],
        "period_s": [2 * np.pi, None],
        "amplitude": [0.5, None],
    }


def test_docstring_examples() -> None:
    assert doctest.testmod(df_module, raise_on_error=True).attempted > 0
