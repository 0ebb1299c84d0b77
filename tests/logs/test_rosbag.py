"""ROS1 bags and ROS2 bags (sqlite3, MCAP storage) through RosbagReader, written for real."""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from dnnmrft_cli.logs.base import LogError, MissingDefinitionError
from dnnmrft_cli.logs.extract import read_log
from dnnmrft_cli.logs.profiles import load_profile
from dnnmrft_cli.logs.registry import detect_format, open_log
from dnnmrft_cli.logs.ros_types import types_from_msg_dir
from dnnmrft_cli.logs.rosbag import RosbagReader
from tests.logs.rosfixtures import (
    COMPRESSIONS,
    T0_NS,
    Record,
    quaternion_from_euler,
    strip_definitions,
    typestore_for,
    write_dnnmrft_bag,
    write_records,
)

BAG_KINDS = [
    (kind, compression)
    for kind in ("rosbag1", "rosbag2-sqlite3", "rosbag2-mcap")
    for compression in COMPRESSIONS[kind]
]
ALL_CHANNELS = (
    "x", "y", "z", "roll", "pitch", "yaw", "x_ref", "y_ref", "z_ref", "roll_ref",
    "pitch_ref", "yaw_ref", "u_thrust", "u_roll", "u_pitch", "u_yaw", "a_x", "a_y", "a_z",
)


EPS = float(np.finfo(float).eps)


def angle_tol(pitch: np.ndarray | float) -> float:
    """Euler angles back from the float64 quaternion of them: the quaternion's rounding (eps
    of its unit size) through atan2 and asin, whose slopes grow as 1 / cos(pitch); 16 eps of
    pi over the cosine of the largest pitch."""
    return 16 * EPS * np.pi / float(np.cos(np.max(np.abs(pitch))))


def _target(tmp_path: Path, kind: str, name: str = "log") -> Path:
    return tmp_path / (f"{name}.bag" if kind == "rosbag1" else name)


def flight(n: int = 60, rate: float = 200.0, seed: int = 0) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """A little flight: uneven sampling, angles well inside (-pi/2, pi/2) for pitch."""
    rng = np.random.default_rng(seed)
    t = np.cumsum(rng.uniform(0.5, 1.5, n) / rate)
    t -= t[0]
    channels = {name: rng.uniform(-1.0, 1.0, n) for name in ALL_CHANNELS}
    channels["roll"] = rng.uniform(-3.0, 3.0, n)
    channels["yaw"] = rng.uniform(-3.0, 3.0, n)
    channels["pitch"] = rng.uniform(-1.4, 1.4, n)
    return t, channels


def check_round_trip(path: Path, t: np.ndarray, channels: dict[str, np.ndarray], fmt: str) -> None:
    data = read_log(str(path), load_profile("dnnmrft"))
    assert data.format == fmt
    atol = angle_tol(channels.get("pitch", 0.0))
    for name, values in channels.items():
        channel = data.channels[name]
        np.testing.assert_allclose(channel.t, t - t[0], rtol=0, atol=1e-9)
        if name in {"roll", "pitch", "yaw", "yaw_ref"}:
            np.testing.assert_allclose(channel.values, values, rtol=0, atol=atol)
        else:
            np.testing.assert_array_equal(channel.values, values)
    mrft = data.channels["mrft"]
    np.testing.assert_allclose(mrft.t, [0.05, 0.15], atol=1e-9)
    np.testing.assert_array_equal(mrft.values, [1.0, 0.0])  # roll = code 1, "" = none
    assert data.missing == []
    assert data.duration_s == pytest.approx(max(t[-1], 0.15) - t[0], abs=1e-9)
    counts = {topic.name: topic.count for topic in data.topics}
    assert counts == {
        "/uav/accel_command": t.size, "/uav/attitude_setpoint": t.size, "/uav/command": t.size,
        "/uav/mrft": 2, "/uav/pose": t.size, "/uav/reference": t.size,
    }


@pytest.mark.parametrize(("kind", "compression"), BAG_KINDS)
def test_dnnmrft_profile_round_trip(tmp_path: Path, kind: str, compression: str | None) -> None:
    t, channels = flight()
    path = write_dnnmrft_bag(
        _target(tmp_path, kind), kind, t, channels, [(0.05, "roll"), (0.15, "")], compression=compression
    )
    check_round_trip(path, t, channels, "rosbag1" if kind == "rosbag1" else "rosbag2")


@pytest.mark.parametrize("kind", ["rosbag1", "rosbag2-sqlite3", "rosbag2-mcap"])
def test_topics_rates_and_times(tmp_path: Path, kind: str) -> None:
    t = np.arange(101) / 100.0  # 100 Hz for 1 s
    path = write_dnnmrft_bag(
        _target(tmp_path, kind), kind, t, {"roll": np.zeros(101), "u_roll": np.ones(101)},
        [(0.25, "roll"), (0.75, "roll")],
    )
    with open_log(path) as reader:
        topics = {info.name: info for info in reader.topics()}
        assert set(topics) == {"/uav/pose", "/uav/command", "/uav/mrft"}
        assert topics["/uav/pose"].type == "geometry_msgs/msg/PoseStamped"
        assert topics["/uav/pose"].count == 101
        assert topics["/uav/pose"].rate_hz == pytest.approx(100.0)
        assert topics["/uav/mrft"].rate_hz == pytest.approx(2.0)  # 2 messages 0.5 s apart
        assert reader.start_ns() == T0_NS
        assert reader.duration_s() == pytest.approx(1.0)
        stream = list(reader.messages({"/uav/mrft"}))
        assert [(topic, t_ns) for topic, t_ns, _ in stream] == [
            ("/uav/mrft", T0_NS + 250_000_000), ("/uav/mrft", T0_NS + 750_000_000)
        ]
        assert stream[0][2].data == "roll"
        everything = list(reader.messages())
        assert len(everything) == 204
        stamps = [t_ns for _, t_ns, _ in everything]
        assert stamps == sorted(stamps)


def test_euler_angles_from_known_quaternions(tmp_path: Path) -> None:
    angles = [(0.0, 0.0, 0.0), (0.3, -0.2, 1.0), (-2.5, 1.2, -3.0), (math.pi / 2, 0.0, math.pi / 2)]
    t = np.arange(len(angles)) * 0.01
    roll, pitch, yaw = (np.array(a) for a in zip(*angles, strict=True))
    path = write_dnnmrft_bag(tmp_path / "q.bag", "rosbag1", t, {"roll": roll, "pitch": pitch, "yaw": yaw})
    data = read_log(str(path), load_profile("dnnmrft"))
    atol = angle_tol(pitch)
    for name, values in (("roll", roll), ("pitch", pitch), ("yaw", yaw)):
        np.testing.assert_allclose(data.channels[name].values, values, rtol=0, atol=atol)
    x, y, z, w = quaternion_from_euler(0.3, -0.2, 1.0)
    assert x * x + y * y + z * z + w * w == pytest.approx(1.0)


@pytest.mark.parametrize(("kind", "suffix"), [("rosbag1", ".csv"), ("rosbag1", ""), ("rosbag1", ".mcap")])
def test_format_from_content_not_name(tmp_path: Path, kind: str, suffix: str) -> None:
    t, channels = flight(n=10)
    path = write_dnnmrft_bag(tmp_path / "real.bag", kind, t, channels, [(0.05, "roll"), (0.15, "")])
    renamed = path.rename(tmp_path / f"renamed{suffix}")
    assert detect_format(renamed) == "rosbag1"
    check_round_trip(renamed, t, channels, "rosbag1")
    with open_log(renamed) as reader:
        assert isinstance(reader, RosbagReader)
        assert reader.native  # read by the package's record reader, whatever the name


@pytest.mark.parametrize("name", ["run", "run.bag"])
def test_rosbag2_directory_detected(tmp_path: Path, name: str) -> None:
    path = write_dnnmrft_bag(tmp_path / name, "rosbag2-mcap", [0.0, 0.01], {"z": [1.0, 2.0]})
    assert detect_format(path) == "rosbag2"
    assert detect_format(next(path.glob("*.mcap"))) == "mcap"
    data = read_log(str(path), load_profile("dnnmrft"))
    np.testing.assert_array_equal(data.channels["z"].values, [1.0, 2.0])


# --- hypothesis: values and times survive a bag bit for bit --------------------------------

SERIES = st.lists(
    st.tuples(
        st.integers(min_value=1, max_value=10**9),  # step to the next message [ns]
        st.floats(allow_nan=False, allow_infinity=False, width=64),
    ),
    min_size=1,
    max_size=40,
)


@pytest.mark.slow
@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(series=SERIES, kind=st.sampled_from(["rosbag1", "rosbag2-sqlite3", "rosbag2-mcap"]),
       start=st.integers(min_value=1, max_value=2**31 - 10**6))
def test_float_series_round_trip_exactly(tmp_path_factory: pytest.TempPathFactory,
                                         series: list[tuple[int, float]], kind: str, start: int) -> None:
    folder = tmp_path_factory.mktemp("series")
    stamps = list(np.cumsum([step for step, _ in series]) + start * 10**9)
    values = [value for _, value in series]
    records = [
        Record("/uav/accel_command", "geometry_msgs/msg/Vector3Stamped", int(t_ns),
               {"header": {"stamp": {"sec": int(t_ns) // 10**9, "nanosec": int(t_ns) % 10**9}},
                "vector": {"x": v, "y": -v, "z": 0.0}})
        for t_ns, v in zip(stamps, values, strict=True)
    ]
    path = write_records(_target(folder, kind), kind, records)
    with open_log(path) as reader:
        got = list(reader.messages({"/uav/accel_command"}))
        assert [t_ns for _, t_ns, _ in got] == [int(s) for s in stamps]
        got_x = np.array([m.vector.x for _, _, m in got])
        np.testing.assert_array_equal(got_x.view(np.int64), np.array(values).view(np.int64))
        assert reader.start_ns() == int(stamps[0])
    data = read_log(str(path), load_profile("dnnmrft"))
    a_x = data.channels["a_x"]
    np.testing.assert_array_equal(a_x.values, values)  # value * scale + offset: -0.0 may become 0.0
    np.testing.assert_array_equal(data.channels["a_y"].values, -np.array(values))
    expected_t = (np.array(stamps, dtype=np.int64) - int(stamps[0])).astype(float) * 1e-9
    np.testing.assert_array_equal(a_x.t, expected_t)


# --- mavros: custom message types, --msg-dir ---------------------------------------------

MAVROS_MSGS = {
    "mavros_msgs/msg/ActuatorControl": """\
# raw servo values for direct actuator controls
uint8 PX4_MIX_FLIGHT_CONTROL = 0
uint8 PX4_MIX_FLIGHT_CONTROL_VTOL_ALT = 1
uint8 PX4_MIX_PAYLOAD = 2
uint8 PX4_MIX_MANUAL_PASSTHROUGH = 3
#uint8 PX4_MIX_FC_MC_VIRT = 4

std_msgs/Header header
uint8 group_mix
float32[8] controls
""",
    "mavros_msgs/msg/AttitudeTarget": """\
# Message for SET_ATTITUDE_TARGET
std_msgs/Header header

uint8 type_mask
uint8 IGNORE_ROLL_RATE = 1 # body_rate.x
uint8 IGNORE_PITCH_RATE = 2 # body_rate.y
uint8 IGNORE_YAW_RATE = 4 # body_rate.z
uint8 IGNORE_THRUST = 64
uint8 IGNORE_ATTITUDE = 128 # orientation field

geometry_msgs/Quaternion orientation
geometry_msgs/Vector3 body_rate
float32 thrust
""",
    "mavros_msgs/msg/PositionTarget": """\
std_msgs/Header header
uint8 coordinate_frame
uint8 FRAME_LOCAL_NED = 1
uint16 type_mask
uint16 IGNORE_PX = 1
geometry_msgs/Point position
geometry_msgs/Vector3 velocity
geometry_msgs/Vector3 acceleration_or_force
float32 yaw
float32 yaw_rate
""",
}


def mavros_records(n: int = 20, actuators: bool = True) -> tuple[list[Record], dict[str, np.ndarray]]:
    rng = np.random.default_rng(3)
    truth = {name: rng.uniform(-1, 1, n).astype(np.float32).astype(float)
             for name in ("c0", "c1", "c2", "c3", "thrust", "roll", "pitch", "yaw", "ax", "px")}
    records = []
    for i in range(n):
        t_ns = T0_NS + i * 10_000_000
        head = {"stamp": {"sec": t_ns // 10**9, "nanosec": t_ns % 10**9}, "frame_id": "map"}
        q = dict(zip("xyzw", quaternion_from_euler(truth["roll"][i], truth["pitch"][i], truth["yaw"][i]), strict=True))
        records.append(Record("/mavros/local_position/pose", "geometry_msgs/msg/PoseStamped", t_ns,
                              {"header": head, "pose": {"position": {"x": float(i), "z": 2.0}, "orientation": q}}))
        if actuators:
            controls = [truth[f"c{k}"][i] for k in range(4)] + [0.0] * 4
            records.append(Record("/mavros/target_actuator_control", "mavros_msgs/msg/ActuatorControl", t_ns + 1,
                                  {"header": head, "controls": controls}))
        records.append(Record("/mavros/setpoint_raw/target_attitude", "mavros_msgs/msg/AttitudeTarget", t_ns + 2,
                              {"header": head, "orientation": q, "thrust": truth["thrust"][i]}))
        records.append(Record("/mavros/setpoint_raw/target_local", "mavros_msgs/msg/PositionTarget", t_ns + 3,
                              {"header": head, "position": {"x": truth["px"][i]},
                               "acceleration_or_force": {"x": truth["ax"][i]}}))
    return records, truth


@pytest.mark.parametrize("kind", ["rosbag1", "rosbag2-mcap"])
def test_mavros_profile(tmp_path: Path, kind: str) -> None:
    records, truth = mavros_records()
    path = write_records(_target(tmp_path, kind), kind, records, typestore=typestore_for(kind, MAVROS_MSGS))
    data = read_log(str(path), load_profile("mavros"))
    ch = data.channels
    np.testing.assert_array_equal(ch["u_roll"].values, truth["c0"])
    np.testing.assert_array_equal(ch["u_pitch"].values, -truth["c1"])  # FRD -> FLU
    np.testing.assert_array_equal(ch["u_yaw"].values, -truth["c2"])
    np.testing.assert_array_equal(ch["u_thrust"].values, truth["c3"])
    assert ch["u_thrust"].source == "/mavros/target_actuator_control:controls[3]"
    atol = angle_tol(truth["pitch"])
    for name in ("roll", "pitch", "yaw"):
        np.testing.assert_allclose(ch[name].values, truth[name], rtol=0, atol=atol)
        np.testing.assert_allclose(ch[f"{name}_ref"].values, truth[name], rtol=0, atol=atol)
    np.testing.assert_array_equal(ch["x"].values, np.arange(20.0))
    np.testing.assert_array_equal(ch["x_ref"].values, truth["px"])  # the target_local alternative
    np.testing.assert_array_equal(ch["a_x"].values, truth["ax"])
    assert ch["a_x"].source == "/mavros/setpoint_raw/target_local:acceleration_or_force.x"


def test_mavros_thrust_alternative(tmp_path: Path) -> None:
    records, truth = mavros_records(actuators=False)
    path = write_records(tmp_path / "m.bag", "rosbag1", records, typestore=typestore_for("rosbag1", MAVROS_MSGS))
    data = read_log(str(path), load_profile("mavros"))
    assert data.channels["u_thrust"].source == "/mavros/setpoint_raw/target_attitude:thrust"
    np.testing.assert_array_equal(data.channels["u_thrust"].values, truth["thrust"])
    assert {"u_roll", "u_pitch", "u_yaw"} <= set(data.missing)


def _humble_mavros_bag(tmp_path: Path) -> tuple[Path, dict[str, np.ndarray]]:
    records, truth = mavros_records(n=8)
    path = write_records(tmp_path / "humble", "rosbag2-sqlite3", records,
                         typestore=typestore_for("rosbag2-sqlite3", MAVROS_MSGS))
    strip_definitions(path)
    return path, truth


def test_unknown_type_without_definitions_is_one_line(tmp_path: Path) -> None:
    path, _ = _humble_mavros_bag(tmp_path)
    with open_log(path) as reader:  # opening works: the default store has the geometry_msgs
        assert {t.name for t in reader.topics()} >= {"/mavros/target_actuator_control"}
        poses = list(reader.messages({"/mavros/local_position/pose"}))
        assert len(poses) == 8
    with pytest.raises(LogError) as err:
        read_log(str(path), load_profile("mavros"))
    text = str(err.value)
    assert "\n" not in text
    assert "mavros_msgs/msg/" in text
    assert "message definition folder" in text
    assert isinstance(err.value, MissingDefinitionError)
    assert "--msg-dir" not in text  # flag names live in the command line only


def _write_msgs(folder: Path, layout: str) -> Path:
    for name, text in MAVROS_MSGS.items():
        package, _, short = name.split("/")
        if layout == "workspace":
            target = folder / "src" / package / "msg" / f"{short}.msg"
        elif layout == "package":
            target = folder / package / f"{short}.msg"
        elif layout == "msg-folder":
            target = folder / package / "msg" / f"{short}.msg"
        else:
            target = folder / f"{short}.msg"
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_text(text, encoding="utf-8")
    if layout == "workspace":
        return folder / "src"
    if layout == "msg-folder":
        return folder / "mavros_msgs" / "msg"
    return folder


@pytest.mark.parametrize("layout", ["workspace", "package", "msg-folder", "flat"])
def test_msg_dir_layouts(tmp_path: Path, layout: str) -> None:
    path, truth = _humble_mavros_bag(tmp_path)
    msg_dir = _write_msgs(tmp_path / "defs", layout)
    data = read_log(str(path), load_profile("mavros"), msg_dir=str(msg_dir))
    np.testing.assert_array_equal(data.channels["u_roll"].values, truth["c0"])
    np.testing.assert_array_equal(data.channels["u_thrust"].values, truth["c3"])
    atol = angle_tol(truth["pitch"])
    np.testing.assert_allclose(data.channels["roll_ref"].values, truth["roll"], rtol=0, atol=atol)


def test_types_from_msg_dir(tmp_path: Path) -> None:
    folder = _write_msgs(tmp_path / "flat", "flat")
    assert types_from_msg_dir(folder) == {}  # flat files need a package
    types = types_from_msg_dir(folder, ["mavros_msgs"])
    assert "mavros_msgs/msg/ActuatorControl" in types
    (folder / "Broken.msg").write_text("float64[ x\n", encoding="utf-8")
    with pytest.raises(LogError, match=r"Broken\.msg") as err:
        types_from_msg_dir(folder, ["mavros_msgs"])
    assert "\n" not in str(err.value)
    with pytest.raises(LogError, match="not a directory"):
        types_from_msg_dir(tmp_path / "nope")


# --- bad input: each a one-line LogError ----------------------------------------------------


def _one_line_error(path: Path, **options: object) -> str:
    with pytest.raises(LogError) as err:
        read_log(str(path), load_profile("dnnmrft"), **options)
    text = str(err.value)
    assert text
    assert "\n" not in text
    return text


def _small(tmp_path: Path, kind: str, n: int = 400) -> Path:
    t, channels = flight(n=n)
    return write_dnnmrft_bag(_target(tmp_path, kind), kind, t, channels, [(0.05, "roll")])


@pytest.mark.parametrize("fraction", [0.3, 0.6, 0.97])
def test_truncated_ros1_bag(tmp_path: Path, fraction: float) -> None:
    path = _small(tmp_path, "rosbag1")
    data = path.read_bytes()
    path.write_bytes(data[: int(len(data) * fraction)])
    text = _one_line_error(path)
    assert str(path) in text


@pytest.mark.parametrize("kind", ["rosbag2-sqlite3", "rosbag2-mcap"])
def test_truncated_ros2_storage(tmp_path: Path, kind: str) -> None:
    path = _small(tmp_path, kind)
    storage = next(p for p in path.iterdir() if p.suffix in {".db3", ".mcap"})
    data = storage.read_bytes()
    storage.write_bytes(data[: len(data) // 2])
    _one_line_error(path)


def test_corrupt_bytes_in_ros1_bag(tmp_path: Path) -> None:
    path = _small(tmp_path, "rosbag1")
    data = bytearray(path.read_bytes())
    rng = np.random.default_rng(1)
    data[4096 : 4096 + 512] = rng.integers(0, 256, 512, dtype=np.uint8).tobytes()
    path.write_bytes(bytes(data))
    _one_line_error(path)


def test_corrupt_index_of_ros1_bag(tmp_path: Path) -> None:
    path = _small(tmp_path, "rosbag1")
    data = bytearray(path.read_bytes())
    data[-300:] = b"\xff" * 300
    path.write_bytes(bytes(data))
    _one_line_error(path)


def test_empty_files_and_directories(tmp_path: Path) -> None:
    empty = tmp_path / "empty.bag"
    empty.write_bytes(b"")
    assert "empty" in _one_line_error(empty)
    with pytest.raises(LogError) as err, RosbagReader(empty, {"format": "rosbag1"}):
        pass
    assert "\n" not in str(err.value)
    folder = tmp_path / "folder"
    folder.mkdir()
    (folder / "notes.txt").write_text("hello", encoding="utf-8")
    assert "not a ROS2 bag" in _one_line_error(folder)
    with pytest.raises(LogError, match=r"metadata\.yaml"), RosbagReader(folder, {"format": "rosbag2"}):
        pass
    assert "no such file" in _one_line_error(tmp_path / "missing.bag")


def test_broken_rosbag2_metadata_and_missing_storage(tmp_path: Path) -> None:
    path = _small(tmp_path, "rosbag2-sqlite3", n=10)
    shutil.copytree(path, tmp_path / "copy")
    for storage in path.glob("*.db3"):
        storage.unlink()
    _one_line_error(path)
    broken = tmp_path / "copy"
    (broken / "metadata.yaml").write_text("rosbag2_bagfile_information: [unclosed\n  : :", encoding="utf-8")
    _one_line_error(broken)
    (broken / "metadata.yaml").write_text("just: text\n", encoding="utf-8")
    _one_line_error(broken)


def test_bad_options(tmp_path: Path) -> None:
    path = _small(tmp_path, "rosbag2-sqlite3", n=5)
    strip_definitions(path)
    assert "unknown type store" in _one_line_error(path, typestore="ros9_nope")
    assert "not a directory" in _one_line_error(path, msg_dir=str(tmp_path / "none"))


def test_reader_must_be_open(tmp_path: Path) -> None:
    reader = RosbagReader(_small(tmp_path, "rosbag1", n=5), {"format": "rosbag1"})
    with pytest.raises(LogError, match="not open"):
        reader.topics()
    with pytest.raises(LogError, match="not open"):
        list(reader.messages())


@pytest.mark.parametrize("kind", ["rosbag1", "rosbag2-sqlite3"])
def test_has_field_from_the_type_store(tmp_path: Path, kind: str) -> None:
    records, _ = mavros_records(n=3)
    path = write_records(_target(tmp_path, kind), kind, records, typestore=typestore_for(kind, MAVROS_MSGS))
    with open_log(path) as reader:
        assert reader.has_field("/mavros/local_position/pose", "pose.orientation") is True
        assert reader.has_field("/mavros/local_position/pose", "pose.position.q") is False
        assert reader.has_field("/mavros/target_actuator_control", "controls[3]") is True
        assert reader.has_field("/mavros/target_actuator_control", "controls[8]") is False
        assert reader.has_field("/nowhere", "x") is False


def test_alternatives_fall_through_on_missing_fields(tmp_path: Path) -> None:
    t, channels = flight(n=10)
    path = write_dnnmrft_bag(tmp_path / "f.bag", "rosbag1", t, channels)
    profile = tmp_path / "p.toml"
    profile.write_text(
        'name = "alt"\n[ros.channels]\n'
        'u_roll = [{ topic = "/uav/command", field = "wrench.torque.q" },'
        ' { topic = "/uav/command", field = "wrench.torque.x" }]\n',
        encoding="utf-8",
    )
    data = read_log(str(path), load_profile(str(profile)))
    assert data.channels["u_roll"].source == "/uav/command:wrench.torque.x"
    np.testing.assert_array_equal(data.channels["u_roll"].values, channels["u_roll"])
