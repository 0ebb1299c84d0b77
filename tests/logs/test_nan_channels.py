"""NaN in a log's channels: optional set-points keep their finite samples, gaps are named.

PX4's ``trajectory_setpoint`` holds NaN on every axis it does not control; an
optional channel's NaN samples are set-points absent at those times (dropped, the log
never refused over them), a measured or command channel's are gaps (dropped, with a
note naming the topic and field as the log's format calls them).
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from dnnmrft_cli.logs.base import LogError
from dnnmrft_cli.logs.extract import read_log
from dnnmrft_cli.logs.profiles import OPTIONAL_ALWAYS, load_profile, parse_profile
from dnnmrft_cli.logs.write import Stream, write_flight
from tests.conftest import real_log
from tests.logs.binfixtures import write_dataflash, write_ulog

PX4 = load_profile("px4")
START_US = 1_000_000
N = 40
EPS = float(np.finfo(float).eps)


def _ulog(folder: Path, velocity: np.ndarray, torque: np.ndarray) -> tuple[Path, np.ndarray]:
    """A PX4 1.14-style ULog: trajectory_setpoint and vehicle_torque_setpoint at 50 Hz."""
    stamps = START_US + np.arange(N, dtype=np.uint64) * 20_000
    topics = {
        "trajectory_setpoint": {
            "position": np.zeros((N, 3), np.float32),
            "velocity": velocity.astype(np.float32),
            "acceleration": np.zeros((N, 3), np.float32),
        },
        "vehicle_torque_setpoint": {"xyz": torque.astype(np.float32)},
    }
    path = write_ulog(folder / "flight.ulg", topics, stamps)
    return path, (stamps - stamps[0]).astype(float) * 1e-6


finite_values = st.floats(-50.0, 50.0, allow_nan=False, width=32)
non_finite = st.sampled_from([np.nan, np.inf, -np.inf])


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    values=arrays(np.float32, (N,), elements=finite_values),
    mask=arrays(np.bool_, (N,)),
    bad=non_finite,
)
def test_any_mask_over_an_optional_channel_keeps_exactly_the_finite_samples(values, mask, bad):
    velocity = np.zeros((N, 3), np.float32)
    velocity[:, 0] = np.where(mask, bad, values)
    torque = np.full((N, 3), 0.01, np.float32)
    with tempfile.TemporaryDirectory() as folder:
        path, t = _ulog(Path(folder), velocity, torque)
        data = read_log(str(path), PX4)  # never refused over an optional channel
    keep = ~mask
    if keep.any():
        vx = data.channels["vx_ref"]
        np.testing.assert_array_equal(vx.values, values[keep].astype(float))
        # The reader's (t_ns - start) * 1e-9 against the test's t_us * 1e-6: an eps of t.
        np.testing.assert_allclose(vx.t, t[keep], rtol=0, atol=4 * EPS * t.max())
        assert data.notes == []  # absent set-points are the normal case: no note
    else:
        assert "vx_ref" not in data.channels
        (note,) = data.notes
        assert "vx_ref" in note
        assert "ULog topic trajectory_setpoint, field velocity[0]" in note
        assert "left out" in note
    assert "vx_ref" not in data.missing  # seldom logged: never listed as missing
    np.testing.assert_array_equal(data.channels["vy_ref"].values, 0.0)  # the others intact
    assert data.channels["u_roll"].samples == N


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    values=arrays(np.float32, (N,), elements=finite_values),
    mask=arrays(np.bool_, (N,)).filter(lambda m: m.any()),
    bad=non_finite,
)
def test_a_required_channel_with_gaps_names_topic_and_field(values, mask, bad):
    torque = np.zeros((N, 3), np.float32)
    torque[:, 0] = np.where(mask, bad, values)
    with tempfile.TemporaryDirectory() as folder:
        path, t = _ulog(Path(folder), np.zeros((N, 3), np.float32), torque)
        data = read_log(str(path), PX4)
    (note,) = data.notes
    assert note.startswith("channel u_roll (ULog topic vehicle_torque_setpoint, field xyz[0])")
    keep = ~mask
    if keep.any():
        assert f"{int(mask.sum())} of {N} samples NaN or infinite" in note
        assert f"the first at t = {t[int(np.argmax(mask))]:.3f} s" in note
        assert "dropped" in note
        np.testing.assert_array_equal(data.channels["u_roll"].values, values[keep].astype(float))
        atol = 4 * EPS * t.max()  # the reader's and the test's seconds, as above
        np.testing.assert_allclose(data.channels["u_roll"].t, t[keep], rtol=0, atol=atol)
    else:
        assert "no finite sample" in note
        assert "u_roll" not in data.channels
    assert "u_roll" not in data.missing  # it is in the log, just unusable: the note says so
    assert data.channels["u_pitch"].samples == N


def test_the_set_points_optional_in_every_profile():
    assert {"vx_ref", "vy_ref", "vz_ref", "ax_ref", "ay_ref", "az_ref"} <= OPTIONAL_ALWAYS
    assert {
        "x_ref",
        "y_ref",
        "z_ref",
        "roll_ref",
        "pitch_ref",
        "yaw_ref",
        "mrft",
    } <= OPTIONAL_ALWAYS
    assert not {"x", "roll", "u_roll", "u_thrust", "a_x", "a_y"} & OPTIONAL_ALWAYS


def test_a_profile_marks_more_channels_optional(tmp_path):
    torque = np.zeros((N, 3), np.float32)
    torque[::3, 2] = np.nan
    path, _ = _ulog(tmp_path, np.zeros((N, 3), np.float32), torque)
    profile = parse_profile(
        {
            "optional": ["u_yaw", "u_thrust"],
            "ulog": {
                "channels": {
                    "u_roll": {"topic": "vehicle_torque_setpoint", "field": "xyz[0]"},
                    "u_yaw": {"topic": "vehicle_torque_setpoint", "field": "xyz[2]"},
                    "u_thrust": {"topic": "vehicle_thrust_setpoint", "field": "xyz[2]"},
                }
            },
        },
        "rig.toml",
    )
    assert profile.optional == {"u_yaw", "u_thrust"}
    data = read_log(str(path), profile)
    assert data.notes == []
    assert data.channels["u_yaw"].samples == N - len(range(0, N, 3))
    assert data.missing == []  # the absent optional u_thrust is not reported either
    plain = read_log(str(path), load_profile("px4"))
    assert any("u_yaw" in note for note in plain.notes)


@pytest.mark.parametrize(
    ("optional", "message"),
    [("u_yaw", "a list of channel names"), (["u_yaw", 3], "a list"), (["speed"], "'speed'")],
)
def test_a_bad_optional_list_is_refused(optional, message):
    data = {"optional": optional, "channels": {"roll": {"field": "roll"}}}
    with pytest.raises(LogError, match=message):
        parse_profile(data, "rig.toml")


# --- every format names the place as it calls it -----------------------------------------


def _flight(gap: slice) -> Stream:
    t = np.arange(0.0, 1.0, 0.01)
    roll = 0.1 * np.sin(2 * np.pi * t)
    roll_ref = np.full(t.size, np.nan)  # a set-point never set
    u_roll = np.cos(2 * np.pi * t)
    u_roll[gap] = np.nan
    return Stream(t, {"roll": roll, "roll_ref": roll_ref, "u_roll": u_roll})


@pytest.mark.parametrize(
    ("fmt", "place"),
    [
        ("csv", "CSV column u_roll"),
        ("bag", "ROS 1 bag topic /uav/command, field wrench.torque.x"),
        ("ros2-sqlite3", "ROS 2 bag topic /uav/command, field wrench.torque.x"),
        ("mcap", "MCAP topic /uav/command, field wrench.torque.x"),
    ],
)
def test_the_dnnmrft_formats_name_column_or_topic_and_field(tmp_path, fmt, place):
    stream = _flight(slice(10, 15))
    path = write_flight(tmp_path / ("flight.csv" if fmt == "csv" else "flight"), fmt, [stream])
    data = read_log(str(path), load_profile("dnnmrft"))
    gap, never = sorted(data.notes, key=lambda n: "roll_ref" in n)
    assert gap == (
        f"channel u_roll ({place}): 5 of 100 samples NaN or infinite, the first at "
        "t = 0.100 s; dropped (the channel has gaps there)"
    )
    assert never.startswith("channel roll_ref (")
    assert "no finite sample (100 NaN" in never
    assert "roll_ref" not in data.channels
    expected = np.delete(stream.channels["u_roll"], np.s_[10:15])
    np.testing.assert_array_equal(data.channels["u_roll"].values, expected)  # a float64 copy
    assert data.channels["roll"].samples == 100


def test_dataflash_names_message_and_field(tmp_path):
    from tests.logs.test_dataflash import RATE_COLUMNS

    n = 50
    time_us = 1_000_000 + np.arange(n) * 4_000
    rate = {c: np.zeros(n) for c in RATE_COLUMNS}
    rate["TimeUS"] = time_us
    rate["ROut"] = np.linspace(-0.1, 0.1, n)
    rate["ROut"][7] = np.nan
    rate["YOut"] = np.full(n, np.nan)
    path = write_dataflash(
        tmp_path / "flight.bin", {"RATE": rate}, {"RATE": "Q" + "f" * (len(RATE_COLUMNS) - 1)}
    )
    data = read_log(str(path), load_profile("ardupilot"))
    notes = sorted(data.notes)
    assert notes[0].startswith("channel u_roll (DataFlash message RATE, field ROut): 1 of 50")
    assert notes[1].startswith("channel u_yaw (DataFlash message RATE, field YOut) has no finite")
    assert data.channels["u_roll"].samples == n - 1
    assert "u_yaw" not in data.channels


# --- the real PX4 1.14 log, rewritten by pyulog -------------------------------------------


def _rewritten(tmp_path: Path, change: dict[str, slice]) -> Path:
    """The real PX4 1.14 log with ``{topic/field: samples}`` set to NaN, written by pyulog."""
    from pyulog import ULog

    log = ULog(str(real_log("px4_events_v114.ulg")))
    for key, where in change.items():
        topic, name = key.split("/")
        (data,) = [d for d in log.data_list if d.name == topic and d.multi_id == 0]
        data.data[name][where] = np.nan
    path = tmp_path / "rewritten.ulg"
    log.write_ulog(str(path))
    return path


def test_the_real_log_with_no_velocity_set_point_at_all_is_read(tmp_path):
    every = slice(None)
    path = _rewritten(tmp_path, {f"trajectory_setpoint/velocity[{i}]": every for i in range(3)})
    data = read_log(str(path), PX4)
    assert not {"vx_ref", "vy_ref", "vz_ref"} & set(data.channels)
    assert {"ax_ref", "roll", "u_roll", "x_ref"} <= set(data.channels)
    assert len(data.notes) == 3
    assert all("ULog topic trajectory_setpoint, field velocity[" in n for n in data.notes)


def test_the_real_log_with_a_gap_in_a_command_names_it(tmp_path):
    path = _rewritten(tmp_path, {"vehicle_torque_setpoint/xyz[0]": slice(100, 130)})
    data = read_log(str(path), PX4)
    (note,) = data.notes
    assert note.startswith(
        "channel u_roll (ULog topic vehicle_torque_setpoint, field xyz[0]): 30 of 1558 samples"
    )
    original = read_log(str(real_log("px4_events_v114.ulg")), PX4).channels["u_roll"]
    kept = np.delete(np.arange(original.samples), np.s_[100:130])
    np.testing.assert_array_equal(data.channels["u_roll"].values, original.values[kept])
    np.testing.assert_array_equal(data.channels["u_roll"].t, original.t[kept])
