"""The MRFT law (seed Eq. mrft_algorithm) with the flight controller's guards."""

from __future__ import annotations

import doctest
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dnnmrft_cli.errors import PhysicalRangeError
from dnnmrft_cli.mrft import law as law_module
from dnnmrft_cli.mrft.law import MrftLaw, MrftParameters, run_mrft_law

DT = 0.01


def reference_law(  # noqa: PLR0912 (a literal transcription, one branch per case)
    errors: list[float], beta: float, h: float, bias: float, hold_steps: int, confirm: int
) -> list[float]:
    """Scalar transcription of the law in the paper's variables (b1, b2, e_max, e_min)."""
    out: list[float] = []
    u = 1
    e_max = e_min = 0.0  # confirmed since the relay switched into +h / -h
    cand_max = cand_min = 0.0
    count = 0
    armed = True  # the first state may be left with e_max = e_min = 0
    last_switch = 0
    for k, e in enumerate(errors):
        if k == 0:
            u = 1 if e >= 0 else -1
            cand_max, cand_min = max(e, 0.0), min(e, 0.0)
            out.append(bias + h * u)
            continue
        if u > 0:
            if e > cand_max:
                cand_max, count = e, 0
            else:
                count += 1
            if count >= confirm:
                e_max, armed = cand_max, True
            b2 = beta * e_max
            leave = armed and e < -b2
        else:
            if e < cand_min:
                cand_min, count = e, 0
            else:
                count += 1
            if count >= confirm:
                e_min, armed = cand_min, True
            b1 = -beta * e_min
            leave = armed and e > b1
        if leave and k - last_switch >= hold_steps:
            u, last_switch, armed, count = -u, k, False, 0
            if u > 0:
                cand_max, e_max = e, 0.0
            else:
                cand_min, e_min = e, 0.0
        out.append(bias + h * u)
    return out


errors_strategy = st.lists(
    st.one_of(st.integers(-4, 4).map(float), st.floats(-10.0, 10.0)), min_size=1, max_size=150
)
params_strategy = st.builds(
    MrftParameters,
    beta=st.floats(-0.99, 0.99),
    h=st.floats(0.01, 5.0),
    bias=st.floats(-2.0, 2.0),
    hold_time_s=st.sampled_from([0.0, DT, 0.05, 0.123]),
    confirm_samples=st.integers(1, 6),
)


@settings(max_examples=150, deadline=None)
@given(errors=errors_strategy, params=params_strategy)
def test_law_matches_scalar_transcription(errors: list[float], params: MrftParameters) -> None:
    u = run_mrft_law(params, errors, DT)
    expected = reference_law(
        errors,
        params.beta,
        params.h,
        params.bias,
        params.hold_steps(DT),
        params.confirm_samples,
    )
    np.testing.assert_array_equal(u, expected)


@settings(max_examples=150, deadline=None)
@given(errors=errors_strategy, params=params_strategy)
def test_output_is_bias_plus_minus_h_and_hold_is_respected(
    errors: list[float], params: MrftParameters
) -> None:
    u = run_mrft_law(params, errors, DT)
    levels = {params.bias - params.h, params.bias + params.h}
    assert set(u.tolist()) <= levels
    switches = np.concatenate([[0], np.flatnonzero(np.diff(u) != 0) + 1])
    assert np.all(np.diff(switches) * DT >= params.hold_time_s - 1e-12)


@settings(max_examples=150, deadline=None)
@given(errors=errors_strategy, h=st.floats(0.01, 5.0))
def test_beta_zero_without_guards_is_a_relay_with_memory(errors: list[float], h: float) -> None:
    params = MrftParameters(beta=0.0, h=h, hold_time_s=0.0, confirm_samples=1)
    u = run_mrft_law(params, errors, DT)
    relay = []
    last = h if errors[0] >= 0 else -h
    for e in errors:
        last = h if e > 0 else -h if e < 0 else last
        relay.append(last)
    np.testing.assert_array_equal(u, relay)


@settings(max_examples=40, deadline=None)
@given(
    rows=st.integers(1, 5).flatmap(
        lambda n: st.lists(
            st.lists(st.floats(-3, 3), min_size=40, max_size=40), min_size=n, max_size=n
        )
    ),
    params=params_strategy,
)
def test_batched_law_equals_each_loop(rows: list[list[float]], params: MrftParameters) -> None:
    batch = run_mrft_law(params, np.array(rows), DT)
    for i, row in enumerate(rows):
        np.testing.assert_array_equal(batch[i], run_mrft_law(params, row, DT))


def sinusoid(amplitude: float, cycles: int, per_cycle: int) -> np.ndarray:
    theta = 2 * np.pi * np.arange(cycles * per_cycle) / per_cycle
    return amplitude * np.sin(theta)


@pytest.mark.parametrize("beta", [-0.73, -0.3, 0.0, 0.4])
def test_switching_levels_on_a_sinusoid(beta: float) -> None:
    # Leaves +h when e falls to -beta e_max, leaves -h when e rises to -beta e_min.
    params = MrftParameters(beta=beta, h=1.0, hold_time_s=0.0, confirm_samples=1)
    e = sinusoid(2.0, 4, 2000)
    u = run_mrft_law(params, e, DT)
    down = np.flatnonzero(np.diff(u) < 0)[1:] + 1
    up = np.flatnonzero(np.diff(u) > 0)[1:] + 1
    step = 2 * np.pi * 2.0 / 2000  # largest change of e per sample
    assert np.all(np.abs(e[down] - (-beta * 2.0)) <= step)
    assert np.all(np.abs(e[up] - (beta * 2.0)) <= step)
    assert np.all(e[down] < -beta * 2.0)
    assert np.all(e[up] > beta * 2.0)


def test_no_stale_extreme_after_the_amplitude_drops() -> None:
    # Three large cycles, then small ones: the small cycles switch at 0.73 of their own
    # extremes, not at once (a stale e_max = 1 would switch right after the switch in).
    params = MrftParameters(beta=-0.73, h=1.0, hold_time_s=0.0, confirm_samples=5)
    e = np.concatenate([sinusoid(1.0, 3, 1000), sinusoid(0.1, 3, 1000)])
    u = run_mrft_law(params, e, DT)
    switches = np.flatnonzero(np.diff(u) != 0) + 1
    late = switches[switches > 3000]
    assert late.size == 6
    np.testing.assert_allclose(np.abs(e[late]), 0.073, atol=2 * np.pi * 0.1 / 1000)
    # Each switch leads the zero crossing of e by arcsin(0.73) of a cycle.
    lead = np.arcsin(0.73) / (2 * np.pi) * 1000
    crossings = np.flatnonzero(np.diff(np.sign(e[3000:])) != 0) + 3001
    for s in late[:-1]:  # the last one leads the end of the record
        nxt = crossings[crossings > s][0]
        assert abs((nxt - s) - lead) <= 2


def test_extremum_counts_only_after_confirmation() -> None:
    # beta = -0.95: the threshold 0.95 e_max comes 50 samples after the peak, so a
    # confirmation of 100 samples delays the switch to exactly peak + 100.
    params = MrftParameters(beta=-0.95, h=1.0, hold_time_s=0.0, confirm_samples=100)
    e = sinusoid(1.0, 2, 1000)
    u = run_mrft_law(params, e, DT)
    first_down = int(np.flatnonzero(np.diff(u) < 0)[0]) + 1
    assert first_down == 250 + 100
    quick = MrftParameters(beta=-0.95, h=1.0, hold_time_s=0.0, confirm_samples=1)
    first_quick = int(np.flatnonzero(np.diff(run_mrft_law(quick, e, DT)) < 0)[0]) + 1
    threshold = 250 + math.ceil(np.arccos(0.95) / (2 * np.pi) * 1000)
    assert first_quick in (threshold, threshold + 1)


def test_hold_time_spaces_the_switches() -> None:
    params = MrftParameters(beta=0.0, h=1.0, hold_time_s=5 * DT, confirm_samples=1)
    e = np.tile([1.0, -1.0], 30)
    u = run_mrft_law(params, e, DT)
    switches = np.flatnonzero(np.diff(u) != 0) + 1
    assert np.all(np.diff(switches) == 5)  # the first sample the hold allows
    assert switches[0] == 5


def test_first_output_and_bias() -> None:
    params = MrftParameters(beta=-0.5, h=0.2, bias=0.45)
    law = MrftLaw(params, size=3, dt=DT)
    np.testing.assert_allclose(law.step(np.array([0.0, 1.0, -1e-9])), [0.65, 0.65, 0.25])
    np.testing.assert_array_equal(law.relay_state, [1.0, 1.0, -1.0])
    e_max, e_min = law.extremes
    np.testing.assert_array_equal(e_max, 0.0)
    np.testing.assert_array_equal(e_min, 0.0)


def test_extremes_are_reported_in_the_papers_signs() -> None:
    params = MrftParameters(beta=-0.73, h=1.0, hold_time_s=0.0, confirm_samples=2)
    law = MrftLaw(params, size=1, dt=DT)
    for e in [0.1, 0.5, 0.9, 0.8, 0.7]:
        law.step(np.array([e]))
    np.testing.assert_array_equal(law.extremes[0], [0.9])
    for e in [0.5, -0.2, -0.6, -0.5, -0.45]:
        law.step(np.array([e]))
    np.testing.assert_array_equal(law.relay_state, [-1.0])
    np.testing.assert_array_equal(law.extremes[1], [-0.6])


@pytest.mark.parametrize(
    ("kwargs", "fragment"),
    [
        ({"beta": 1.0, "h": 1.0}, "beta must be in (-1, 1)"),
        ({"beta": -1.0, "h": 1.0}, "beta must be in (-1, 1)"),
        ({"beta": math.nan, "h": 1.0}, "beta must be finite"),
        ({"beta": 0.0, "h": 0.0}, "h must be > 0"),
        ({"beta": 0.0, "h": -1.0}, "h must be > 0"),
        ({"beta": 0.0, "h": 1.0, "bias": math.inf}, "bias must be finite"),
        ({"beta": 0.0, "h": 1.0, "hold_time_s": -0.01}, "hold time must be >= 0"),
        ({"beta": 0.0, "h": 1.0, "confirm_samples": 0}, "confirm_samples"),
        ({"beta": 0.0, "h": 1.0, "confirm_samples": 2.5}, "confirm_samples"),
        ({"beta": 0.0, "h": 1.0, "confirm_samples": True}, "confirm_samples"),
        ({"beta": "0.1", "h": 1.0}, "must be a number"),
    ],
)
def test_invalid_parameters_raise_one_line(kwargs: dict[str, object], fragment: str) -> None:
    with pytest.raises(PhysicalRangeError) as info:
        MrftParameters(**kwargs)  # type: ignore[arg-type]
    assert fragment in str(info.value)
    assert "\n" not in str(info.value)


def test_invalid_law_setup_raises() -> None:
    params = MrftParameters(beta=0.0, h=1.0)
    with pytest.raises(PhysicalRangeError):
        MrftLaw(params, size=1, dt=0.0)
    with pytest.raises(PhysicalRangeError):
        MrftLaw(params, size=0, dt=DT)
    with pytest.raises(PhysicalRangeError):
        run_mrft_law(params, np.zeros((2, 2, 2)), DT)


def test_parameters_round_trip_and_hold_steps() -> None:
    params = MrftParameters(beta=-0.73, h=0.06, bias=0.5)
    assert MrftParameters(**params.to_dict()) == params  # type: ignore[arg-type]
    assert params.hold_steps(1e-3) == 20
    assert params.hold_steps(0.003) == 7
    assert MrftParameters(beta=0.0, h=1.0, hold_time_s=0.0).hold_steps(1e-3) == 0


def test_docstring_examples() -> None:
    assert doctest.testmod(law_module, raise_on_error=True).attempted > 0
