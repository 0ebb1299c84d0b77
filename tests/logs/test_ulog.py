from __future__ import annotations

import math
import struct

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from dnnmrft_cli.logs import ulog_scan
from dnnmrft_cli.logs.base import LogError, Source
from dnnmrft_cli.logs.extract import _choose, _stream, read_log
from dnnmrft_cli.logs.fields import get_field
from dnnmrft_cli.logs.profiles import load_profile
from dnnmrft_cli.logs.registry import MAGIC, detect_format, open_log
from dnnmrft_cli.logs.ulog import UlogReader
from tests.conftest import real_log
from tests.logs.binfixtures import write_ulog
from tests.logs.guard import time_guard

ULOG_MAGIC = MAGIC["ulog"]

PX4 = load_profile("px4")
ATTITUDE = ("roll", "pitch", "yaw")
POSITION = ("x", "y", "z")
COMMANDS = ("u_roll", "u_pitch", "u_yaw", "u_thrust")
#: numpy's and libm's atan2 and asin on the same quaternion: a few ulps of angles up to pi.
ANGLE_ULPS = 8 * float(np.finfo(float).eps) * np.pi


def quaternions(roll, pitch, yaw):
    """PX4's q (w, x, y, z; float32) of ZYX Euler angles."""
    x, y, z, w = Rotation.from_euler("ZYX", np.column_stack([yaw, pitch, roll])).as_quat().T
    return np.column_stack([w, x, y, z]).astype(np.float32)


def expected_angles(q):
    """What the vectorised transforms give for float32 q (float64 arithmetic)."""
    w, x, y, z = (q[:, i].astype(np.float64) for i in range(4))
    return {
        "roll": np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y)),
        "pitch": np.arcsin(np.clip(2 * (w * y - z * x), -1, 1)),
        "yaw": np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)),
    }


def _assert_same_values(fast, slow, source: Source) -> None:
    """The array path against message by message: the same arithmetic on the same doubles,
    so equal, but for a quaternion's angles, numpy's atan2 and asin against libm's."""
    if not str(source.transform).startswith("quaternion_"):
        np.testing.assert_array_equal(fast, slow)
    else:
        np.testing.assert_allclose(fast, slow, rtol=0, atol=ANGLE_ULPS)


def mrft_flight(n_att=1000, n_ctl=2000, n_pos=200, t0_us=5_000_000, new_topics=False):
    """A roll limit cycle under a relay: attitude 250 Hz, commands 500 Hz, position 50 Hz."""
    t_att = t0_us + np.arange(n_att, dtype=np.uint64) * 4000
    t_ctl = t0_us + 1000 + np.arange(n_ctl, dtype=np.uint64) * 2000
    t_pos = t0_us + 500 + np.arange(n_pos, dtype=np.uint64) * 20000
    s_att = (t_att - t0_us) * 1e-6
    s_ctl = (t_ctl - t0_us) * 1e-6
    s_pos = (t_pos - t0_us) * 1e-6
    roll = 0.05 * np.sin(2 * np.pi * 2.5 * s_att)
    pitch = 0.02 * np.cos(2 * np.pi * 0.5 * s_att)
    yaw = 1.2 + 0.1 * s_att
    relay = np.where(np.sin(2 * np.pi * 2.5 * s_ctl - 0.3) > 0, 0.08, -0.04).astype(np.float32)
    thrust = (0.45 + 0.01 * np.sin(s_ctl)).astype(np.float32)
    topics = {
        "vehicle_attitude": {"q": quaternions(roll, pitch, yaw)},
        "vehicle_local_position": {
            "x": (0.5 * s_pos).astype(np.float32),
            "y": np.full(n_pos, -2.0, np.float32),
            "z": (-1.5 - 0.1 * np.sin(s_pos)).astype(np.float32),
            "vx": np.zeros(n_pos, np.float32),
        },
        "vehicle_local_position.1": {
            "x": np.full(n_pos, 99.0, np.float32),
            "y": np.full(n_pos, 99.0, np.float32),
            "z": np.full(n_pos, 99.0, np.float32),
            "vx": np.zeros(n_pos, np.float32),
        },
        "vehicle_attitude_setpoint": {
            "q_d": quaternions(np.zeros(n_att), np.zeros(n_att), np.full(n_att, 1.2)),
            "thrust_body": np.zeros((n_att, 3), np.float32),
        },
        "vehicle_local_position_setpoint": {
            "x": np.ones(n_pos, np.float32),
            "y": np.full(n_pos, -2.0, np.float32),
            "z": np.full(n_pos, -1.5, np.float32),
            "acceleration": np.tile(np.array([0.1, -0.2, 0.3], np.float32), (n_pos, 1)),
        },
    }
    stamps = {
        "vehicle_attitude": t_att,
        "vehicle_local_position": t_pos,
        "vehicle_local_position.1": t_pos + 7,
        "vehicle_attitude_setpoint": t_att + 3,
        "vehicle_local_position_setpoint": t_pos + 11,
    }
    if new_topics:
        torque = np.column_stack([relay, -relay / 2, np.full(n_ctl, 0.01, np.float32)])
        thrust_sp = np.column_stack([np.zeros(n_ctl), np.zeros(n_ctl), -thrust]).astype(np.float32)
        topics["vehicle_torque_setpoint"] = {"xyz": torque.astype(np.float32)}
        topics["vehicle_thrust_setpoint"] = {"xyz": thrust_sp}
        stamps["vehicle_torque_setpoint"] = t_ctl
        stamps["vehicle_thrust_setpoint"] = t_ctl + 1
    else:
        control = np.zeros((n_ctl, 8), np.float32)
        control[:, 0] = relay
        control[:, 1] = -relay / 2
        control[:, 2] = 0.01
        control[:, 3] = thrust
        topics["actuator_controls_0"] = {"timestamp_sample": t_ctl - 100, "control": control}
        stamps["actuator_controls_0"] = t_ctl
    return topics, stamps


@pytest.mark.parametrize("new_topics", [False, True], ids=["pre-1.14", "1.14"])
def test_px4_round_trip_is_exact(tmp_path, new_topics):
    topics, stamps = mrft_flight(new_topics=new_topics)
    path = write_ulog(tmp_path / "flight.ulg", topics, stamps, info={"sys_name": "PX4"})
    assert detect_format(path) == "ulog"
    data = read_log(str(path), PX4)
    assert data.format == "ulog"
    t0 = min(int(s[0]) for s in stamps.values())

    def seconds(t_us):
        return ((np.asarray(t_us, dtype=np.int64) * 1000) - t0 * 1000).astype(float) * 1e-9

    angles = expected_angles(topics["vehicle_attitude"]["q"])
    for name in ATTITUDE:
        channel = data.channels[name]
        np.testing.assert_array_equal(channel.t, seconds(stamps["vehicle_attitude"]))
        # The reader's vectorised transform: the same numpy operations on the same doubles.
        np.testing.assert_array_equal(channel.values, angles[name])
        assert channel.rate_hz == pytest.approx(250)
    np.testing.assert_allclose(data.channels["roll"].values[:250].max(), 0.05, atol=1e-6)
    position = topics["vehicle_local_position"]
    np.testing.assert_array_equal(data.channels["x"].values, position["x"].astype(float))
    np.testing.assert_array_equal(data.channels["y"].values, position["y"].astype(float))
    np.testing.assert_array_equal(data.channels["z"].values, -position["z"].astype(float))
    np.testing.assert_array_equal(data.channels["z"].t, seconds(stamps["vehicle_local_position"]))
    if new_topics:
        torque = topics["vehicle_torque_setpoint"]["xyz"].astype(float)
        commands = [torque[:, 0], torque[:, 1], torque[:, 2]]
        commands.append(-topics["vehicle_thrust_setpoint"]["xyz"][:, 2].astype(float))
        assert data.channels["u_thrust"].source == "-vehicle_thrust_setpoint:xyz[2]"
    else:
        control = topics["actuator_controls_0"]["control"].astype(float)
        commands = [control[:, i] for i in range(4)]
        assert data.channels["u_roll"].source == "actuator_controls_0:control[0]"
    for name, expected in zip(COMMANDS, commands, strict=True):
        np.testing.assert_array_equal(data.channels[name].values, expected)
        assert data.channels[name].rate_hz == pytest.approx(500)
    assert set(np.unique(data.channels["u_roll"].values)) == {np.float32(0.08), np.float32(-0.04)}
    assert data.channels["u_thrust"].values.min() > 0.4
    np.testing.assert_allclose(data.channels["yaw_ref"].values, 1.2, atol=1e-6)
    np.testing.assert_array_equal(data.channels["z_ref"].values, 1.5)
    np.testing.assert_array_equal(data.channels["a_x"].values, np.float32(0.1))
    np.testing.assert_array_equal(data.channels["a_y"].values, np.float32(-0.2))
    np.testing.assert_array_equal(data.channels["a_z"].values, -np.float32(0.3))
    assert data.missing == []
    assert data.duration_s == pytest.approx((max(int(s[-1]) for s in stamps.values()) - t0) * 1e-6)


def test_streaming_matches_the_array_fast_path(tmp_path):
    topics, stamps = mrft_flight(n_att=300, n_ctl=600, n_pos=60)
    path = write_ulog(tmp_path / "flight.ulg", topics, stamps)
    with open_log(path) as reader:
        chosen, _ = _choose(PX4.for_family("ulog"), {t.name: t for t in reader.topics()}, "ulog")
        fast = reader.extract_sources(chosen)
        slow = _stream(reader, chosen)
    assert fast is not None
    assert set(fast) == set(slow)
    for name in fast:
        np.testing.assert_array_equal(fast[name][0], slow[name][0])
        _assert_same_values(fast[name][1], slow[name][1], chosen[name])


def test_topics_instances_and_messages(tmp_path):
    topics, stamps = mrft_flight(n_att=20, n_ctl=40, n_pos=4)
    path = write_ulog(tmp_path / "flight.ulg", topics, stamps)
    with UlogReader(path) as reader:
        infos = {t.name: t for t in reader.topics()}
        assert {"vehicle_local_position", "vehicle_local_position.1"} <= set(infos)
        assert infos["vehicle_local_position"].count == 4
        assert infos["vehicle_local_position"].type == "vehicle_local_position"
        assert infos["vehicle_attitude"].rate_hz == pytest.approx(250)
        assert "q[3]" in reader.fields("vehicle_attitude")
        assert reader.has_field("vehicle_attitude", "q")
        assert reader.has_field("actuator_controls_0", "control[3]")
        assert not reader.has_field("vehicle_attitude", "quat")
        assert not reader.has_field("no_such_topic", "x")
        rows = list(reader.messages({"vehicle_local_position.1", "actuator_controls_0"}))
        times = [t for _, t, _ in rows]
        assert times == sorted(times)
        assert {name for name, _, _ in rows} == {"vehicle_local_position.1", "actuator_controls_0"}
        first = next(row for name, _, row in rows if name == "vehicle_local_position.1")
        assert first["x"] == 99.0
        assert first["timestamp"] == int(stamps["vehicle_local_position.1"][0])
        control = next(row for name, _, row in rows if name == "actuator_controls_0")
        assert get_field(control, "control[3]") == pytest.approx(0.45, abs=1e-3)
        assert len(control["control"]) == 8
        assert reader.start_ns() == int(stamps["vehicle_attitude"][0]) * 1000  # the header time
        with pytest.raises(LogError, match="no topic 'nope'"):
            reader.fields("nope")


def test_missing_field_falls_through_to_the_next_alternative(tmp_path):
    n = 50
    t = 1_000_000 + np.arange(n, dtype=np.uint64) * 10_000
    topics = {
        "vehicle_attitude": {"q": quaternions(np.zeros(n), np.zeros(n), np.zeros(n))},
        # An old set-point with Euler angles only: the profile's q_d is absent.
        "vehicle_attitude_setpoint": {"roll_body": np.full(n, 0.1, np.float32)},
    }
    data = read_log(str(write_ulog(tmp_path / "old.ulg", topics, t)), PX4)
    # q_d is absent, so the profile's next alternative on the same topic serves.
    np.testing.assert_allclose(data.channels["roll_ref"].values, 0.1, rtol=1e-6)
    assert "pitch_ref" in data.missing  # no pitch_body either
    assert "u_roll" in data.missing
    np.testing.assert_array_equal(data.channels["roll"].values, 0.0)


def test_other_transforms_go_message_by_message(tmp_path):
    n = 30
    t = 2_000_000 + np.arange(n, dtype=np.uint64) * 1000
    marker = np.where(np.arange(n) > 10, 1, 0).astype(np.uint8)  # LOOP_CODES: 1 = roll
    q = quaternions(np.zeros(n), np.zeros(n), np.zeros(n))  # w = 1
    path = write_ulog(tmp_path / "marker.ulg", {"mrft_status": {"loop": marker, "q": q}}, t)
    with open_log(path) as reader:
        out = reader.extract_sources(
            {
                "mrft": Source("mrft_status", "loop", "loop_name"),
                # Read in x, y, z, w order, (1, 0, 0, 0) is x = 1: a half turn in roll.
                "roll": Source("mrft_status", "q", "quaternion_roll", order="xyzw"),
            }
        )
    assert out is not None
    np.testing.assert_array_equal(out["mrft"][1], marker.astype(float))
    np.testing.assert_array_equal(out["mrft"][0], t.astype(np.int64) * 1000)
    np.testing.assert_array_equal(out["roll"][1], math.pi)  # atan2(+0, -1): pi, exactly


@settings(max_examples=30, deadline=None)
@given(
    values=st.lists(
        st.floats(allow_nan=False, allow_infinity=False, width=32), min_size=1, max_size=60
    ),
    steps=st.lists(st.integers(1, 50_000), min_size=60, max_size=60),
    start=st.integers(0, 2**40),
)
def test_property_series_round_trip(tmp_path_factory, values, steps, start):
    n = len(values)
    stamps = start + np.cumsum([0, *steps[: n - 1]]).astype(np.uint64)
    control = np.zeros((n, 8), np.float32)
    control[:, 0] = values
    path = tmp_path_factory.mktemp("ulog") / "p.ulg"
    write_ulog(path, {"actuator_controls_0": {"control": control}}, stamps)
    data = read_log(str(path), PX4)
    channel = data.channels["u_roll"]
    np.testing.assert_array_equal(
        channel.values, np.asarray(values, dtype=np.float32).astype(float)
    )
    expected_t = ((stamps.astype(np.int64) - int(stamps[0])) * 1000).astype(float) * 1e-9
    np.testing.assert_array_equal(channel.t, expected_t)
    assert data.duration_s == pytest.approx(float(stamps[-1] - stamps[0]) * 1e-6)


def assert_one_line(err: pytest.ExceptionInfo[LogError]) -> None:
    text = str(err.value)
    assert text
    assert "\n" not in text


@pytest.mark.parametrize(
    "content",
    [
        pytest.param(ULOG_MAGIC + b"\x01\x00", id="truncated-header"),
        pytest.param(ULOG_MAGIC, id="magic-only"),
        pytest.param(
            ULOG_MAGIC + b"\x01" + bytes(8) + np.random.default_rng(3).bytes(4000),
            id="random-after-magic",
        ),
        pytest.param(
            ULOG_MAGIC + b"\x01" + bytes(8) + np.random.default_rng(4).bytes(20000),
            id="more-random",
        ),
        pytest.param(ULOG_MAGIC + b"\x01" + bytes(8) + b"\xff" * 500, id="ff-after-header"),
        pytest.param(ULOG_MAGIC + b"\x01" + bytes(8), id="header-only"),
    ],
)
def test_corrupt_ulog_is_a_one_line_error(tmp_path, capfd, content):
    path = tmp_path / "bad.ulg"
    path.write_bytes(content)
    with pytest.raises(LogError) as err:
        read_log(str(path), PX4)
    assert_one_line(err)
    assert str(path) in str(err.value)
    out, errors = capfd.readouterr()
    assert out == ""
    assert errors == ""


def ulog_message_offsets(blob):
    """``(offset, type)`` of each message after the 16-byte header."""
    offset, out = 16, []
    while offset + 3 <= len(blob):
        size = int.from_bytes(blob[offset : offset + 2], "little")
        out.append((offset, chr(blob[offset + 2])))
        offset += 3 + size
    return out


def test_definitions_without_data_is_an_error(tmp_path):
    topics, stamps = mrft_flight(n_att=5, n_ctl=5, n_pos=5)
    whole = write_ulog(tmp_path / "whole.ulg", topics, stamps).read_bytes()
    kinds = ulog_message_offsets(whole)
    assert [k for _, k in kinds[:2]] == ["B", "F"]
    first_subscription = next(offset for offset, kind in kinds if kind == "A")
    cut = tmp_path / "cut.ulg"
    cut.write_bytes(whole[:first_subscription])  # flags and formats, nothing logged
    with pytest.raises(LogError, match="no data") as err:
        read_log(str(cut), PX4)
    assert_one_line(err)


def test_empty_ulog_reader_is_an_error(tmp_path):
    path = tmp_path / "empty.ulg"
    path.write_bytes(b"")
    with pytest.raises(LogError) as err, UlogReader(path):
        pass
    assert_one_line(err)


def test_truncated_log_keeps_what_is_complete(tmp_path):
    topics, stamps = mrft_flight(n_att=400, n_ctl=800, n_pos=80)
    whole = write_ulog(tmp_path / "whole.ulg", topics, stamps).read_bytes()
    cut = tmp_path / "cut.ulg"
    cut.write_bytes(whole[: len(whole) * 2 // 3 + 5])  # mid-message
    full = read_log(str(tmp_path / "whole.ulg"), PX4)
    part = read_log(str(cut), PX4)
    n = part.channels["roll"].samples
    assert 0 < n < full.channels["roll"].samples
    np.testing.assert_array_equal(part.channels["roll"].values, full.channels["roll"].values[:n])


def test_real_px4_log_has_attitude_position_and_commands():
    real_ulog = real_log("px4_sample_log_small.ulg")
    data = read_log(str(real_ulog), PX4)
    assert data.format == "ulog"
    for name in (*ATTITUDE, *POSITION, *COMMANDS):
        assert name in data.channels, f"{name} missing; found {sorted(data.channels)}"
        assert np.all(np.isfinite(data.channels[name].values))
    rates = {t.name: t.rate_hz for t in data.topics}
    for name in ATTITUDE:
        channel = data.channels[name]
        assert np.all(np.abs(channel.values) <= math.pi)
        assert channel.rate_hz == pytest.approx(rates["vehicle_attitude"], rel=1e-9)
        assert channel.rate_hz == pytest.approx(200, rel=0.05)
    # Parked then a short hop: small angles, centimetres to a metre of height.
    assert np.abs(data.channels["roll"].values).max() < 0.2
    assert np.abs(data.channels["pitch"].values).max() < 0.2
    assert 0.0 < data.channels["z"].values.max() < 5.0
    assert data.channels["z"].rate_hz == pytest.approx(rates["vehicle_local_position"], rel=1e-9)
    for name in COMMANDS:
        channel = data.channels[name]
        assert channel.source.startswith("actuator_controls_0:")
        assert np.abs(channel.values).max() <= 1.0
        assert channel.rate_hz == pytest.approx(rates["actuator_controls_0"], rel=1e-9)
    assert data.channels["u_thrust"].values.min() >= 0.0
    assert data.channels["u_thrust"].values.max() > 0.2
    assert "roll_ref" in data.channels
    assert data.duration_s > 60  # the last message (mission) is logged minutes later


def test_real_px4_log_fast_path_matches_streaming():
    real_ulog = real_log("px4_sample_log_small.ulg")
    with open_log(real_ulog) as reader:
        chosen, _ = _choose(PX4.for_family("ulog"), {t.name: t for t in reader.topics()}, "ulog")
        fast = reader.extract_sources(chosen)
        slow = _stream(reader, chosen)
        names = {t.name for t in reader.topics()}
    assert fast is not None
    for name in fast:
        np.testing.assert_array_equal(fast[name][0], slow[name][0])
        _assert_same_values(fast[name][1], slow[name][1], chosen[name])
    assert {"actuator_outputs", "actuator_outputs.1", "vehicle_imu.2"} <= names


# --- the check of the message chain before pyulog (logs/ulog_scan.py) ---------------------


def test_pyulog_endless_loop_reproducer_ends_with_one_line(tmp_path):
    """A corrupt header of size 15000 within 15000 bytes of the end looped pyulog 1.3 forever."""
    path = tmp_path / "loop.ulg"
    path.write_bytes(ULOG_MAGIC + b"\x01" + bytes(8) + bytes(50000) + struct.pack("<H", 15000) + b"Z" + bytes(10))
    with time_guard(20.0), pytest.raises(LogError, match="holds no data messages") as err:
        read_log(str(path), PX4)
    assert_one_line(err)


def test_scan_keeps_an_intact_file_as_it_is(tmp_path):
    topics, stamps = mrft_flight(n_att=50, n_ctl=100, n_pos=10)
    whole = write_ulog(tmp_path / "whole.ulg", topics, stamps).read_bytes()
    checked = ulog_scan.scan(whole)
    assert checked.data is whole
    assert checked.dropped == 0


def test_a_corrupt_region_is_skipped_up_to_the_next_sync(tmp_path):
    topics, stamps = mrft_flight(n_att=200, n_ctl=400, n_pos=40)
    whole = write_ulog(tmp_path / "whole.ulg", topics, stamps).read_bytes()
    data_messages = [offset for offset, kind in ulog_message_offsets(whole) if kind == "D"]
    at = data_messages[len(data_messages) // 2]
    garbage = bytes(300) + struct.pack("<H", 60000) + b"Z" + bytes(40)
    sync = struct.pack("<HB", 8, ord("S")) + ulog_scan.SYNC
    spliced = tmp_path / "spliced.ulg"
    spliced.write_bytes(whole[:at] + garbage + sync + whole[at:])
    checked = ulog_scan.scan(spliced.read_bytes())
    assert checked.dropped == len(garbage) + len(sync)  # the garbage and the sync message
    with time_guard(20.0):
        full, mended = read_log(str(tmp_path / "whole.ulg"), PX4), read_log(str(spliced), PX4)
    for name, channel in full.channels.items():
        np.testing.assert_array_equal(mended.channels[name].values, channel.values)
        np.testing.assert_array_equal(mended.channels[name].t, channel.t)


def _message(kind, payload):
    return struct.pack("<HB", len(payload), ord(kind)) + payload


def test_subscriptions_of_impossible_formats_are_dropped():
    formats = [
        b"wide:deep[65535] a;",  # 65535 x 65535 fields flattened
        b"deep:uint8_t[65535] b;",
        b"loop:loop x;",  # recursive
        b"fine:uint64_t timestamp;float x;",
    ]
    blob = ULOG_MAGIC + b"\x01" + bytes(8) + _message("B", bytes(40))
    blob += b"".join(_message("F", text) for text in formats)
    for msg_id, name in enumerate((b"wide", b"loop", b"fine", b"deep")):
        blob += _message("A", b"\x00" + struct.pack("<H", msg_id) + name)
    checked = ulog_scan.scan(blob)
    assert checked.dropped_subscriptions == ["wide", "loop"]
    kept = [kind for _, kind in ulog_message_offsets(checked.data)]
    assert kept == ["B", "F", "F", "F", "F", "A", "A"]


def test_appended_data_offsets_follow_the_dropped_bytes():
    fmt = _message("F", b"t:uint64_t timestamp;")
    sub = _message("A", b"\x00\x00\x00t")
    data = [_message("D", b"\x00\x00" + struct.pack("<Q", k)) for k in range(1, 7)]
    head = ULOG_MAGIC + b"\x01" + bytes(8)
    flags_size = 3 + 40
    body = fmt + sub + data[0] + bytes(5) + data[1] + data[2]  # zeros: a corrupt header
    appended_at = len(head) + flags_size + len(body) + 7  # 7 bytes of junk before it
    flags = _message("B", bytes(8) + b"\x01" + bytes(7) + struct.pack("<3Q", appended_at, 0, 0))
    appended = sub + data[3] + data[4] + data[5]  # pyulog ends the subscriptions of a segment
    blob = head + flags + body + b"\x01\x02\x03\x04\x05\x06\x07" + appended
    assert blob.index(appended) == appended_at
    checked = ulog_scan.scan(blob)
    new_offset = struct.unpack_from("<Q", checked.data, len(head) + 3 + 16)[0]
    assert checked.data[new_offset:] == appended
    import io

    import pyulog

    parts = pyulog.ULog(io.BytesIO(checked.data)).data_list
    stamps = np.sort(np.concatenate([part.data["timestamp"] for part in parts]))
    np.testing.assert_array_equal(stamps, [1, 4, 5, 6])  # 2, 3 follow the corrupt header


def test_the_real_px4_log_passes_the_chain_check_unchanged():
    content = real_log("px4_sample_log_small.ulg").read_bytes()
    checked = ulog_scan.scan(content)
    assert checked.data is content
    assert checked.dropped_subscriptions == []
