from __future__ import annotations

import contextlib

import control
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from dnnmrft_cli.errors import (
    DnnMrftError,
    PhysicalRangeError,
    ProcessError,
    ResultFormatError,
    SpecError,
)
from dnnmrft_cli.plant.models import (
    InnerProcess,
    LateralProcess,
    check_process_of,
    process_class,
)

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


# -- a process read from a file: every parameter checked by the class itself ----------------
ROLL = {"kind": "soiptd", "K": 68.0, "T_prop": 0.064, "T1": 0.2494, "tau": 0.0009}


@pytest.mark.parametrize(
    ("change", "field", "why"),
    [
        ({"K": True}, "K", "expected a number or a list of numbers, got true"),
        ({"tau": False}, "tau", "got false"),
        ({"T1": [0.2, True]}, "T1[1]", "expected a number, got true"),
        ({"K": None}, "K", "gain K must be finite, got nan"),
        ({"T1": "Infinity"}, "T1", "time constant T1 must be finite, got inf"),
        ({"K": -1}, "K", "gain K must lie in [1e-06, 1e+06], got -1"),
        ({"K": 0}, "K", "gain K must lie in [1e-06, 1e+06], got 0"),
        ({"T_prop": 1e9}, "T_prop", "got 1e+09"),
        ({"tau": -1e-9}, "tau", "time delay tau must lie in [0, 1] s"),
        ({"K": 10**400}, "K", "expected a number"),
        ({"K": [[68.0]]}, "K", "gain K must be a number or a 1-D array"),
        ({"kind": "lateral"}, "kind", 'expected "soiptd"'),
        ({"kind": 1}, "kind", "got 1"),
    ],
)
def test_a_bad_parameter_in_a_file_names_its_field(change, field, why):
    with pytest.raises(ResultFormatError) as info:
        InnerProcess.from_dict({**ROLL, **change}, "ws/roll.json")
    assert str(info.value).startswith(f"ws/roll.json: field {field}: ")
    assert why in str(info.value)


def test_a_missing_parameter_is_named_and_kind_may_be_left_out():
    with pytest.raises(ResultFormatError, match=r"ws/roll\.json: field K: missing"):
        InnerProcess.from_dict({k: v for k, v in ROLL.items() if k != "K"}, "ws/roll.json")
    no_kind = {k: v for k, v in ROLL.items() if k != "kind"}
    assert InnerProcess.from_dict(no_kind) == InnerProcess.from_dict(ROLL)


@pytest.mark.parametrize(
    "value",
    [True, np.bool_(False), np.array([True]), "68", None, [1.0, [2.0]], 10**400],  # noqa: FBT003
)
def test_the_constructor_refuses_what_is_no_number(value):
    """A boolean is no number (np.asarray(True, float) would be 1.0)."""
    with pytest.raises(ProcessError) as info:
        InnerProcess(K=value, T_prop=0.064, T1=0.2494, tau=0.0009)
    assert info.value.field == "K"
    assert isinstance(info.value, PhysicalRangeError)


def test_each_loop_takes_the_process_of_its_class(qdrone_roll, qdrone_y):
    for loop in ("roll", "pitch", "yaw", "altitude", "z"):
        assert process_class(loop) is InnerProcess
        check_process_of(loop, qdrone_roll)
        with pytest.raises(ProcessError, match=f"the {loop} loop needs a soiptd process"):
            check_process_of(loop, qdrone_y)
    for loop in ("x", "y"):
        assert process_class(loop) is LateralProcess
        check_process_of(loop, qdrone_y)
        with pytest.raises(
            ProcessError, match=r"needs a lateral process \(K, T2, tau\), not a soi"
        ):
            check_process_of(loop, qdrone_roll)
    assert process_class("wobble") is None
    check_process_of("wobble", qdrone_roll)  # the loop's own check names it
    batch = InnerProcess(K=np.array([1.0, 2.0]), T_prop=0.064, T1=0.2494, tau=0.0009)
    with pytest.raises(ProcessError, match="the roll loop has one process") as info:
        check_process_of("roll", batch)
    assert info.value.field == "process"
