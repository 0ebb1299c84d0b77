"""Every value a user can type into tune/margins: a result or one error line, quickly.

No floating-point warning may reach the user, and no value may hang or raise anything but
a typed error (section 5 of the bad-input campaign).
"""

from __future__ import annotations

import math
import warnings

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from dnnmrft_cli.cli.app import main

_numbers = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, -0.0, 5e-324, 1e-308, 1e308, 1e30, -1.0, 1e-4, 100.0, 1.0]),
    st.floats(min_value=1e-5, max_value=2.0),
)
_text = st.one_of(_numbers.map(repr), st.sampled_from(["", "abc", "1e999", "nan", "0x10", " "]))


def _one_error_or_success(capsys, args: list[str]) -> None:
    capsys.readouterr()
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a numpy warning would reach the user: a bug (exit 1)
        code = main([*args, "--no-save"] if args[0] == "tune" else args)
    out = capsys.readouterr()
    errors = [line for line in out.err.splitlines() if line.startswith("error:")]
    assert "Traceback" not in out.err
    if code == 0:
        assert not errors
        assert "phase margin" in out.out
    else:
        assert code == 2, out.err
        assert len(errors) == 1, out.err


@pytest.mark.slow
@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(K=_text, T_prop=_text, T1=_text, tau=_text)
def test_inner_process_values(capsys, K, T_prop, T1, tau):
    spec = f"K={K},T_prop={T_prop},T1={T1},tau={tau}"
    _one_error_or_success(capsys, ["tune", "--loop", "roll", "--process", spec])


@pytest.mark.slow
@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(K=_text, T2=_text, tau=_text)
def test_lateral_process_values(capsys, K, T2, tau):
    inner = "K=68,T_prop=0.064,T1=0.2494,tau=0.0009"
    spec = f"K={K},T2={T2},tau={tau}"
    _one_error_or_success(capsys, ["tune", "--loop", "y", "--inner", inner, "--process", spec])


@pytest.mark.slow
@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(kp=_text, kd=_text, gm=_numbers, pm=_numbers)
def test_gains_and_limits(capsys, kp, kd, gm, pm):
    process = "K=68,T_prop=0.064,T1=0.2494,tau=0.0009"
    _one_error_or_success(
        capsys,
        ["margins", "--loop", "roll", "--process", process, "--gains", f"kp={kp},kd={kd}",
         "--warn-gm", repr(gm) if math.isfinite(gm) else "nan", "--warn-pm", repr(pm)],
    )  # fmt: skip
