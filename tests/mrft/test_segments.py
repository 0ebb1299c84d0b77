"""Finding MRFT segments in logged command signals, and nothing where there is none."""

from __future__ import annotations

import functools
import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dnnmrft_cli.errors import DnnMrftError
from dnnmrft_cli.logs.base import Channel
from dnnmrft_cli.loops import MARKER_CODES
from dnnmrft_cli.mrft.law import MrftParameters
from dnnmrft_cli.mrft.segments import (
    MrftInputError,
    find_channel_segments,
    find_log_segments,
    find_segments,
    marker_spans,
)
from dnnmrft_cli.mrft.simulator import simulate_mrft
from dnnmrft_cli.plant.discretisation import zoh_discretise
from dnnmrft_cli.plant.models import InnerProcess
from tests.conftest import real_log
from tests.mrft.test_cycles import as_logged

DT = 1e-3
H = 0.06
QDRONE_ROLL = InnerProcess(K=68.0, T_prop=0.064, T1=0.2494, tau=0.0009)


def pd_flight(
    duration: float, rng: np.random.Generator, noise: float = 0.002, quantum: float = 0.0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The QDrone roll under PD control (kp 0.4, kd 0.06) tracking a manoeuvring reference.

    The measurement (angle and rate) is noisy, so the command is noisy too; with a
    ``quantum`` the command is rounded to it. Returns ``t, y, u`` at 1 kHz.
    """
    a, b = zoh_discretise(QDRONE_ROLL, DT).augmented(0)
    n = round(duration / DT)
    t = np.arange(n) * DT
    phases = rng.uniform(0, 2 * np.pi, 3)
    reference = 0.05 * sum(
        np.sin(2 * np.pi * f * t + p) for f, p in zip((0.3, 0.7, 1.3), phases, strict=True)
    )
    reference += 0.05 * np.sign(np.sin(2 * np.pi * 0.2 * t))  # steps
    x = np.zeros(a.shape[0])
    y, u = np.empty(n), np.empty(n)
    for k in range(n):
        y[k] = x[0]
        command = 0.4 * (reference[k] - x[0] - noise * rng.standard_normal())
        command -= 0.06 * (x[1] + 20 * noise * rng.standard_normal())
        if quantum:
            command = quantum * np.round(command / quantum)
        u[k] = command
        x = a @ x + b * command
    return t, y, u


@functools.cache
def mrft_run(duration: float = 12.0, bias: float = 0.0) -> tuple[np.ndarray, ...]:
    response = simulate_mrft(QDRONE_ROLL, MrftParameters(beta=-0.73, h=H, bias=bias), DT, duration)
    return response.t, response.y, response.u


def stitched(pieces: list[tuple[np.ndarray, np.ndarray, np.ndarray]]) -> tuple[np.ndarray, ...]:
    """Pieces of flight one after the other on one 1 kHz time base."""
    t_all, y_all, u_all = [], [], []
    offset = 0.0
    for t, y, u in pieces:
        t_all.append(t - t[0] + offset)
        y_all.append(y)
        u_all.append(u)
        offset = t_all[-1][-1] + DT
    return np.concatenate(t_all), np.concatenate(y_all), np.concatenate(u_all)


def two_bursts(rng: np.random.Generator) -> tuple[np.ndarray, ...]:
    """PD flight 0-4 s, MRFT 4-14 s, PD 14-18 s, MRFT 18-28 s, PD 28-32 s."""
    mrft = mrft_run(10.0)
    return stitched([pd_flight(4, rng), mrft, pd_flight(4, rng), mrft, pd_flight(4, rng)])


# --- no segment where there is none --------------------------------------------------


@pytest.mark.parametrize("rate", [1000.0, 250.0, 120.0])
@pytest.mark.parametrize("noise", [0.0, 0.002, 0.01])
def test_pd_flight_has_no_segment(rate: float, noise: float) -> None:
    rng = np.random.default_rng(11)
    t, y, u = pd_flight(10, rng, noise)
    lt, lu, ly = as_logged(t, y, u, rate, rng, jitter=0.2, drop=0.02, gap=2)
    assert find_segments(lt, lu, ly) == []
    assert find_segments(lt, lu) == []


def test_quantised_pd_output_is_no_relay() -> None:
    # Rounded to 1e-3 the PD command dithers between neighbouring values: a two-level
    # signal, but the output does not follow it, and its steps are all one quantum.
    rng = np.random.default_rng(5)
    t, y, u = pd_flight(10, rng, 0.0005, quantum=1e-3)
    for rate in (1000.0, 200.0):
        lt, lu, ly = as_logged(t, y, u, rate, rng, jitter=0.1)
        assert find_segments(lt, lu, ly) == []
        assert find_segments(lt, lu) == []


@pytest.mark.slow
def test_sinusoid_noise_and_random_binary_commands_have_no_segment() -> None:
    rng = np.random.default_rng(2)
    t = np.arange(0, 20, DT)
    y = 0.1 * np.sin(2 * np.pi * 0.4 * t)
    commands = {
        "sinusoid": np.sin(2 * np.pi * 2 * t),
        "square sinusoid": np.sin(2 * np.pi * 2 * t) ** 3,
        "noise": rng.standard_normal(t.size),
        "random walk": np.cumsum(rng.standard_normal(t.size)),
        "random binary": np.where(rng.random(t.size) < 0.5, -1.0, 1.0),
        "random telegraph": np.where(np.cumsum(rng.random(t.size) < 0.02) % 2, -1.0, 1.0),
    }
    for name, u in commands.items():
        for rate in (1000.0, 120.0):
            lt, lu, ly = as_logged(t, y, u, rate, rng, jitter=0.1)
            assert find_segments(lt, lu, ly) == [], name
            if name != "random telegraph":  # a square wave, for all the command can tell
                assert find_segments(lt, lu) == [], name


@settings(max_examples=30, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    rate=st.floats(120.0, 1000.0),
    noise=st.floats(0.0, 0.2),
    quantum=st.sampled_from([0.0, 1e-3, 1e-2]),
)
def test_random_smooth_commands_have_no_segment(
    seed: int, rate: float, noise: float, quantum: float
) -> None:
    rng = np.random.default_rng(seed)
    t = np.arange(0, 10, DT)
    freqs = rng.uniform(0.1, 8, 6)
    u = sum(rng.normal() * np.sin(2 * np.pi * f * t + rng.uniform(0, 7)) for f in freqs)
    u = np.asarray(u) + noise * rng.standard_normal(t.size)
    if quantum:
        u = quantum * np.round(u / quantum)
    y = np.cumsum(np.cumsum(u)) * DT * DT  # the output of a double integrator
    lt, lu, ly = as_logged(t, y, u, rate, rng, jitter=0.2, drop=0.02)
    assert find_segments(lt, lu, ly) == []


# --- segments found -------------------------------------------------------------------


@pytest.mark.parametrize("rate", [1000.0, 150.0])
def test_two_bursts_are_found_separately(rate: float) -> None:
    rng = np.random.default_rng(4)
    t, y, u = two_bursts(rng)
    lt, lu, ly = as_logged(t, y, u, rate, rng, jitter=0.2, drop=0.01, noise=0.01)
    segments = find_segments(lt, lu, ly, loop="roll")
    assert len(segments) == 2
    for segment, start in zip(segments, (4.0, 18.0), strict=True):
        # The relay starts at +h on the first sample of the burst, ends with it.
        assert segment.t_start == pytest.approx(start + DT, abs=2.5 / rate)
        assert segment.t_end == pytest.approx(start + 10.0, abs=2.5 / rate)
        assert segment.h == pytest.approx(H, rel=1e-6)
        assert segment.bias == pytest.approx(0.0, abs=1e-9)
        assert segment.beta == pytest.approx(-0.73, abs=0.03)
        assert segment.period_s == pytest.approx(0.292, rel=0.01)
        assert segment.n_cycles >= 25
        assert segment.loop == "roll"
        assert not any(
            (segment.quality.too_few_cycles, segment.quality.saturation, segment.quality.drift)
        )
    # Without the output as well.
    assert len(find_segments(lt, lu)) == 2


def test_two_cycle_burst_is_reported_with_too_few_cycles() -> None:
    rng = np.random.default_rng(8)
    t, y, u = mrft_run()
    rising = np.flatnonzero(np.diff(u) > 0) + 1
    # From a little before a steady rising edge to a little after the second one after.
    cut = slice(rising[-6] - 30, rising[-4] + 60)
    burst = (t[cut], y[cut], u[cut])
    lt, ly, lu = stitched([pd_flight(3, rng), burst, pd_flight(3, rng)])
    (segment,) = find_segments(lt, lu, ly)
    assert segment.n_cycles == 2
    assert segment.quality.too_few_cycles
    assert segment.period_s == pytest.approx(0.292, rel=0.01)
    # Without the output, three regular cycles are needed to call it an MRFT.
    assert find_segments(lt, lu) == []


def test_marker_restricts_the_search() -> None:
    rng = np.random.default_rng(6)
    t, y, u = two_bursts(rng)
    assert marker_spans([0.0, 17.0, 29.0], [0, 1, 0], 1) == [(17.0, 29.0)]
    assert marker_spans([0.0, 17.0], [0, 1], 1) == [(17.0, float("inf"))]
    assert marker_spans([0.0, 1.0], [0, 0], 1) == []
    (second,) = find_segments(t, u, y, marker=[(17.0, 29.0)])
    assert second.t_start == pytest.approx(18.0, abs=0.01)
    assert find_segments(t, u, y, marker=[]) == []
    # The marker as a log channel, on its own (sparse) time base.
    code = MARKER_CODES["roll"]
    marker = Channel("mrft", "/uav/mrft", np.array([0.0, 3.9, 14.1]), np.array([0.0, code, 0.0]))
    command = Channel("u_roll", "/uav/command:wrench.torque.x", t, u)
    measured = Channel("roll", "/uav/pose:pose.orientation", t, y)
    (first,) = find_channel_segments(measured, command, marker, loop="roll")
    assert first.t_start == pytest.approx(4.0, abs=0.01)
    assert first.loop == "roll"
    # A marker naming another loop hides both.
    assert find_channel_segments(measured, command, marker, loop="pitch") == []


def test_channels_on_their_own_time_bases() -> None:
    rng = np.random.default_rng(9)
    t, y, u = two_bursts(rng)
    # Pose at 200 Hz, command at 250 Hz, both jittered; pitch under PD all along.
    tu, lu, _ = as_logged(t, y, u, 250.0, rng, jitter=0.2, drop=0.01)
    ty, _, ly = as_logged(t, y, u, 200.0, rng, jitter=0.2, drop=0.01, noise=0.01)
    tp, yp, up = pd_flight(t[-1] + DT, rng)
    channels = {
        "roll": Channel("roll", "/uav/pose", ty, ly),
        "u_roll": Channel("u_roll", "/uav/command", tu, lu),
        "pitch": Channel("pitch", "/uav/pose", tp, yp),
        "u_pitch": Channel("u_pitch", "/uav/command", tp, up),
        "roll_ref": Channel("roll_ref", "/uav/attitude_setpoint", np.array([0.0]), np.zeros(1)),
    }
    segments = find_log_segments(channels)
    assert [s.loop for s in segments] == ["roll", "roll"]
    for segment in segments:
        assert segment.period_s == pytest.approx(0.292, rel=0.01)
        assert segment.beta == pytest.approx(-0.73, abs=0.03)
        assert segment.setpoint == 0.0  # the logged reference
        entry = segment.to_dict()
        assert set(entry) >= {
            "loop", "t_start", "t_end", "h", "bias", "beta", "n_cycles", "period_s",
            "amplitude", "quality",
        }  # fmt: skip
        assert set(entry["quality"]) >= {"too_few_cycles", "saturation", "drift", "asymmetry"}
        json.dumps(entry)


def test_noisy_levels_and_switches_logged_halfway() -> None:
    # The command logged as the mean over each 5 ms (one sample halfway through every
    # switch), with 2 % noise on the levels and a trim wandering by 10 % of h.
    rng = np.random.default_rng(12)
    t, y, u = mrft_run(12.0, bias=0.01)
    steps = 5
    n = t.size // steps * steps
    tl = t[:n].reshape(-1, steps).mean(axis=1)
    ul = u[:n].reshape(-1, steps).mean(axis=1)
    yl = y[:n].reshape(-1, steps).mean(axis=1)
    ul = ul + 0.02 * H * rng.standard_normal(ul.size) + 0.1 * H * np.sin(2 * np.pi * tl / 12)
    assert np.sum((ul > 0.01 - 0.8 * H) & (ul < 0.01 + 0.8 * H)) > 50  # halfway samples
    (segment,) = find_segments(tl, ul, yl)
    assert segment.h == pytest.approx(H, rel=0.03)
    assert segment.bias == pytest.approx(0.01, abs=0.1 * H)
    assert segment.period_s == pytest.approx(
        simulate_mrft(QDRONE_ROLL, MrftParameters(beta=-0.73, h=H, bias=0.01), DT, 12.0)
        .limit_cycle()
        .period_s,
        rel=0.01,
    )


def test_bad_input() -> None:
    t, y, u = mrft_run()
    with pytest.raises(MrftInputError, match="strictly increasing"):
        find_segments(t[::-1], u[::-1], y[::-1])
    with pytest.raises(MrftInputError, match="strictly increasing"):
        find_segments(np.concatenate([t, t[-1:]]), np.concatenate([u, u[-1:]]))
    with pytest.raises(MrftInputError, match="same length"):
        find_segments(t, u[:-1])
    with pytest.raises(MrftInputError, match="same length"):
        find_segments(t, u, y[:-1])
    with pytest.raises(MrftInputError, match="reference"):
        find_segments(t, u, y, reference=np.zeros(3))
    assert issubclass(MrftInputError, DnnMrftError)
    assert find_segments([], []) == []
    assert find_segments(t[:5], u[:5], y[:5]) == []
    # Non-finite samples are dropped, not fatal.
    y_nan, u_nan = y.copy(), u.copy()
    y_nan[::97] = np.nan
    u_nan[5::101] = np.nan
    (segment,) = find_segments(t, u_nan, y_nan)
    assert segment.period_s == pytest.approx(0.292, rel=0.01)


def test_real_px4_flight_has_no_segment() -> None:
    # 20 min of PX4 flight (no MRFT): attitude at 200 Hz, actuator controls at 280 Hz.
    from pyulog import ULog
    from scipy.spatial.transform import Rotation

    log = ULog(str(real_log("px4_sample_log_small.ulg")))
    data = {d.name: d.data for d in log.data_list}
    controls, attitude = data["actuator_controls_0"], data["vehicle_attitude"]
    t_u, t_y = controls["timestamp"] * 1e-6, attitude["timestamp"] * 1e-6
    quaternion = np.column_stack([attitude[f"q[{i}]"] for i in (1, 2, 3, 0)])
    angles = Rotation.from_quat(quaternion).as_euler("xyz")
    for axis in range(3):
        command = controls[f"control[{axis}]"]
        assert find_segments(t_u, command, angles[:, axis], t_y=t_y) == []
        assert find_segments(t_u, command) == []
    assert find_segments(t_u, controls["control[3]"]) == []


def test_output_logged_with_the_opposite_sign() -> None:
    # A z axis pointing down under an upward thrust command: every switch then sits on
    # an output extreme (implied beta 1); the segment is measured on the negated output.
    t, y, u = mrft_run()
    (plain,) = find_segments(t, u, y)
    (inverted,) = find_segments(t, u, -y, reference=np.zeros(t.size))
    assert not plain.output_inverted
    assert inverted.output_inverted
    assert inverted.beta == pytest.approx(plain.beta, abs=0.005)
    assert inverted.period_s == pytest.approx(plain.period_s, rel=1e-12)
    assert inverted.amplitude == pytest.approx(plain.amplitude, rel=1e-12)
    assert inverted.setpoint == 0.0
    assert inverted.to_dict()["output_inverted"] is True


def test_output_that_misses_the_cycles_leaves_the_timing() -> None:
    t, y, u = mrft_run()
    # The output logged at 5 Hz: no cycle of 0.29 s can be measured on it.
    (sparse,) = find_segments(t, u, y[::200], t_y=t[::200])
    # The output logged only after the MRFT.
    (late,) = find_segments(t, u, y, t_y=t + 20.0)
    for segment in (sparse, late):
        assert segment.period_s == pytest.approx(0.292, rel=0.01)
        assert np.isnan(segment.amplitude)
        assert np.isnan(segment.beta)
