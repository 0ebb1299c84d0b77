from __future__ import annotations

import contextlib

import control
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from dnnmrft_cli.errors import DnnMrftError, PhysicalRangeError, SpecError
from dnnmrft_cli.plant.models import InnerProcess, LateralProcess

OMEGA = np.logspace(-2, 4, 200)


def _exact(num: float, den: list[float], tau: float) -> np.ndarray:
    """python-control's rational part times the exact delay."""
    rational = control.tf([num], den)(1j * OMEGA)
    return np.asarray(rational) * np.exp(-1j * OMEGA * tau)


def test_inner_frequency_response_matches_python_control(qdrone_roll):
    p = qdrone_roll
    den = np.polymul(np.polymul([p.T_prop, 1], [p.T1, 1]), [1, 0])
    np.testing.assert_allclose(
        p.frequency_response(OMEGA), _exact(p.K, list(den), p.tau), rtol=1e-12
    )


def test_lateral_frequency_response_matches_python_control(qdrone_y):
    p = qdrone_y
    np.testing.assert_allclose(
        p.frequency_response(OMEGA), _exact(p.K, [p.T2, 1, 0], p.tau), rtol=1e-12
    )


def test_state_space_realises_the_transfer_function(qdrone_roll):
    a, b, c = qdrone_roll.state_space()
    sys = control.ss(a[0], b[0][:, None], c[None, :], 0)
    delay = np.exp(-1j * OMEGA * qdrone_roll.tau)
    np.testing.assert_allclose(
        np.asarray(sys(1j * OMEGA)).ravel() * delay,
        qdrone_roll.frequency_response(OMEGA),
        rtol=1e-9,
    )


def test_batch_equals_single_processes():
    k = np.array([1.0, 50.0, 300.0])
    tp = np.array([0.015, 0.1, 0.3])
    t1 = np.array([0.2, 1.0, 2.0])
    tau = np.array([0.0005, 0.01, 0.03])
    batch = InnerProcess(K=k, T_prop=tp, T1=t1, tau=tau)
    assert batch.batch_size == 3
    response = batch.frequency_response(OMEGA)
    each = batch.frequency_response_each(np.array([1.0, 2.0, 3.0]))
    for i in range(3):
        single = InnerProcess(K=k[i], T_prop=tp[i], T1=t1[i], tau=tau[i])
        np.testing.assert_allclose(response[i], single.frequency_response(OMEGA), rtol=1e-14)
        np.testing.assert_allclose(each[i], single.frequency_response(float(i + 1)), rtol=1e-14)
    a, _, _ = batch.state_space()
    assert a.shape == (3, 3, 3)


def test_spec_round_trip(qdrone_roll):
    assert InnerProcess.from_dict(qdrone_roll.to_dict()) == qdrone_roll
    spec = ",".join(
        f"{k}={v}" for k, v in reversed(list(qdrone_roll.to_dict().items())) if k != "kind"
    )
    assert InnerProcess.from_spec(spec) == qdrone_roll


@pytest.mark.parametrize(
    ("spec", "error"),
    [
        ("K=68,T_prop=0.064,T1=0.25", SpecError),  # missing tau
        ("K=68,T_prop=0.064,T1=0.25,tau=0.001,T2=1", SpecError),  # unknown
        ("K=68,T_prop=x,T1=0.25,tau=0.001", SpecError),
        ("K=68;T_prop=0.064", SpecError),
        ("", SpecError),
        ("K=68,K=2,T1=0.25,tau=0.001", SpecError),
        ("K=68,T_prop=-0.064,T1=0.25,tau=0.001", PhysicalRangeError),
        ("K=68,T_prop=0.064,T1=0.25,tau=-0.001", PhysicalRangeError),
        ("K=0,T_prop=0.064,T1=0.25,tau=0.001", PhysicalRangeError),
        ("K=inf,T_prop=0.064,T1=0.25,tau=0.001", SpecError),
    ],
)
def test_bad_specs_raise_one_clear_error(spec, error):
    with pytest.raises(error) as info:
        InnerProcess.from_spec(spec)
    assert "\n" not in str(info.value)


@given(st.text(max_size=60))
def test_any_text_parses_or_raises_a_user_error(text):
    with contextlib.suppress(DnnMrftError):
        InnerProcess.from_spec(text)


def test_domain_check(payload_roll, qdrone_y):
    assert payload_roll.outside_domain() == ["T1=0.1938 outside [0.2, 2] s"]
    assert qdrone_y.outside_domain() == []
    assert LateralProcess(K=1.0, T2=7.0, tau=0.2).outside_domain() == [
        "T2=7 outside [0.2, 6] s",
        "tau=0.2 outside [0.0005, 0.15] s",
    ]
