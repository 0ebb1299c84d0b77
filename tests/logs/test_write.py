"""dnnmrft_cli.logs.write: every format read back by our readers and checked by rosbags/mcap."""

from __future__ import annotations

import errno
import math
import os
import stat
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dnnmrft_cli.errors import DnnMrftError
from dnnmrft_cli.logs import write, writers
from dnnmrft_cli.logs.base import LogError, Source
from dnnmrft_cli.logs.extract import LogData, read_log
from dnnmrft_cli.logs.fields import apply_transform, transform_columns
from dnnmrft_cli.logs.profiles import CANONICAL_CHANNELS, OPTIONAL_CHANNELS, load_profile
from dnnmrft_cli.logs.write import FORMATS, START_NS, Stream, write_flight
from dnnmrft_cli.loops import MARKER_CODES
from tests.logs.test_rosbag import angle_tol

PROFILE = load_profile("dnnmrft")
EPS = float(np.finfo(float).eps)
ROLL = MARKER_CODES["roll"]
FAST = ("x", "y", "z", "roll", "pitch", "yaw", "roll_ref", "pitch_ref", "yaw_ref",
        "u_thrust", "u_roll", "u_pitch", "u_yaw", "a_x", "a_y", "a_z")
SLOW = ("x_ref", "y_ref", "z_ref")
ANGLES = {"roll", "pitch", "yaw"}
TYPES = {
    "/uav/pose": "geometry_msgs/msg/PoseStamped",
    "/uav/reference": "geometry_msgs/msg/PoseStamped",
    "/uav/attitude_setpoint": "geometry_msgs/msg/Vector3Stamped",
    "/uav/command": "geometry_msgs/msg/WrenchStamped",
    "/uav/accel_command": "geometry_msgs/msg/Vector3Stamped",
    "/uav/mrft": "std_msgs/msg/String",
}


def _name(fmt: str) -> str:
    return {"bag": "flight.bag", "mcap": "flight.mcap", "csv": "flight.csv"}.get(fmt, "flight")


def flight(seconds: float = 2.0) -> tuple[Stream, Stream]:
    """Pose, set-points, command and marker at 500 Hz; the position reference at 100 Hz."""
    rng = np.random.default_rng(7)
    t = np.arange(round(seconds * 500)) / 500.0
    fast = {name: rng.uniform(-1.0, 1.0, t.size) for name in FAST}
    fast["roll"] = rng.uniform(-3.0, 3.0, t.size)
    fast["yaw"] = rng.uniform(-3.0, 3.0, t.size)
    fast["pitch"] = rng.uniform(-1.4, 1.4, t.size)
    fast["mrft"] = np.where((t >= 0.5) & (t < 1.5), float(ROLL), 0.0)
    slow_t = np.arange(round(seconds * 100)) / 100.0
    slow = {name: rng.uniform(-5.0, 5.0, slow_t.size) for name in SLOW}
    return Stream(t, fast), Stream(slow_t, slow)


@pytest.fixture(scope="module")
def streams() -> tuple[Stream, Stream]:
    return flight()


def _compare(data: LogData, stream: Stream, names: tuple[str, ...]) -> None:
    atol = angle_tol(stream.channels.get("pitch", 0.0))
    for name in names:
        channel = data.channels[name]
        np.testing.assert_allclose(channel.t, stream.t, rtol=0, atol=1e-9)
        if name in ANGLES:
            np.testing.assert_allclose(channel.values, stream.channels[name], rtol=0, atol=atol)
        else:
            np.testing.assert_array_equal(channel.values, stream.channels[name])


@pytest.mark.parametrize("fmt", FORMATS)
def test_round_trip(tmp_path: Path, streams: tuple[Stream, Stream], fmt: str) -> None:
    fast, slow = streams
    path = write_flight(tmp_path / _name(fmt), fmt, [fast, slow])
    assert path == tmp_path / _name(fmt)
    assert sorted(p.name for p in tmp_path.iterdir()) == [_name(fmt)]  # no temporary left
    data = read_log(str(path), PROFILE)
    assert data.missing == []
    # The simulator logs its reference positions only (their derivatives are optional).
    assert set(data.channels) == set(CANONICAL_CHANNELS) - OPTIONAL_CHANNELS
    assert data.duration_s == pytest.approx(fast.t[-1], abs=1e-9)
    _compare(data, fast, FAST)
    marker = data.channels["mrft"]
    if fmt == "csv":
        assert data.format == "csv"
        _compare(data, Stream(fast.t, {"mrft": fast.channels["mrft"]}), ("mrft",))
        # The reference is held on the 500 Hz rows: its own samples, then held 4 rows.
        held = np.repeat(np.arange(slow.t.size), 5)
        for name in SLOW:
            np.testing.assert_allclose(data.channels[name].t, fast.t, rtol=0, atol=1e-9)
            np.testing.assert_array_equal(data.channels[name].values, slow.channels[name][held])
        return
    assert data.format == {"bag": "rosbag1", "mcap": "mcap"}.get(fmt, "rosbag2")
    _compare(data, slow, SLOW)
    np.testing.assert_allclose(marker.t, [0.0, 0.5, 1.5], rtol=0, atol=1e-9)
    np.testing.assert_array_equal(marker.values, [0.0, ROLL, 0.0])
    counts = {topic.name: topic.count for topic in data.topics}
    assert counts == dict.fromkeys(TYPES, fast.t.size) | {
        "/uav/reference": slow.t.size, "/uav/mrft": 3
    }


def _rosbags_oracle(path: Path) -> dict[str, tuple[str, list[int], list[object]]]:
    """topic -> (type, log times, messages), read with rosbags' own AnyReader."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    out: dict[str, tuple[str, list[int], list[object]]] = {}
    with AnyReader([path], default_typestore=get_typestore(Stores.EMPTY)) as reader:
        assert len({c.topic for c in reader.connections}) == len(reader.connections)
        for connection in reader.connections:
            out[connection.topic] = (connection.msgtype, [], [])
        for connection, t_ns, raw in reader.messages():
            _, stamps, messages = out[connection.topic]
            stamps.append(t_ns)
            messages.append(reader.deserialize(raw, connection.msgtype))
    return out


def _mcap_oracle(path: Path) -> dict[str, tuple[str, list[int], list[object]]]:
    """The same from the ``mcap`` library, messages decoded from the schemas' text."""
    from mcap.reader import make_reader
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    out: dict[str, tuple[str, list[int], list[object]]] = {}
    store = get_typestore(Stores.EMPTY)
    with path.open("rb") as handle:
        reader = make_reader(handle)
        assert reader.get_header().profile == "ros2"
        for schema, channel, message in reader.iter_messages(log_time_order=True):
            assert (channel.message_encoding, schema.encoding) == ("cdr", "ros2msg")
            assert message.publish_time == message.log_time
            if channel.topic not in out:
                out[channel.topic] = (schema.name, [], [])
                if schema.name not in store.fielddefs:
                    text = schema.data.decode()
                    types = get_types_from_msg(text.split("\n=====")[0], schema.name)
                    for part in text.split("MSG: ")[1:]:
                        name, _, body = part.partition("\n")
                        package, _, short = name.strip().partition("/")
                        types |= get_types_from_msg(body.split("\n=====")[0], f"{package}/msg/{short}")
                    store.register({k: v for k, v in types.items() if k not in store.fielddefs})
            _, stamps, messages = out[channel.topic]
            stamps.append(message.log_time)
            messages.append(store.deserialize_cdr(message.data, schema.name))
    return out


@pytest.mark.parametrize("fmt", ["bag", "ros2-mcap", "ros2-sqlite3", "mcap"])
def test_files_seen_by_the_libraries(tmp_path: Path, streams: tuple[Stream, Stream], fmt: str) -> None:
    fast, slow = streams
    path = write_flight(tmp_path / _name(fmt), fmt, [fast, slow], start_ns=START_NS + 123)
    topics = _mcap_oracle(path) if fmt == "mcap" else _rosbags_oracle(path)
    assert {topic: msgtype for topic, (msgtype, _, _) in topics.items()} == TYPES
    for topic, (_, stamps, messages) in topics.items():
        base = slow if topic == "/uav/reference" else fast
        expected = START_NS + 123 + np.round(base.t * 1e9).astype(np.int64)
        if topic == "/uav/mrft":
            expected = expected[[0, 250, 750]]
            assert [m.data for m in messages] == ["", "roll", ""]
        assert stamps == expected.tolist()
        for k, message in enumerate(messages):
            if topic != "/uav/mrft":
                stamp = message.header.stamp
                assert stamp.sec * 10**9 + stamp.nanosec == stamps[k]  # header = log time
                if fmt == "bag":
                    assert message.header.seq == k
    command = topics["/uav/command"][2][3]
    assert command.header.frame_id == "base_link"
    assert command.wrench.force.x == command.wrench.force.y == 0.0
    assert command.wrench.torque.x == fast.channels["u_roll"][3]
    assert command.wrench.force.z == fast.channels["u_thrust"][3]
    reference = topics["/uav/reference"][2][2]
    assert reference.header.frame_id == "map"
    assert reference.pose.position.z == slow.channels["z_ref"][2]
    assert (reference.pose.orientation.x, reference.pose.orientation.w) == (0.0, 1.0)  # no yaw_ref


def test_mcap_ros2_support_decodes_the_mcap(tmp_path: Path, streams: tuple[Stream, Stream]) -> None:
    decoder = pytest.importorskip("mcap_ros2.decoder")
    from mcap.reader import make_reader

    path = write_flight(tmp_path / "f.mcap", "mcap", list(streams))
    with path.open("rb") as handle:
        reader = make_reader(handle, decoder_factories=[decoder.DecoderFactory()])
        decoded = {}
        for _, channel, _, message in reader.iter_decoded_messages():
            decoded.setdefault(channel.topic, message)
    assert decoded["/uav/pose"].pose.position.x == streams[0].channels["x"][0]
    assert decoded["/uav/mrft"].data == ""


def _euler(quaternion: tuple[np.ndarray, ...]) -> list[np.ndarray]:
    x, y, z, w = quaternion
    return [
        transform_columns([w, x, y, z], Source("", "q", f"quaternion_{axis}"))
        for axis in ("roll", "pitch", "yaw")
    ]


@settings(max_examples=300, deadline=None)
@given(
    roll=st.floats(-math.pi / 2, math.pi / 2, exclude_min=True, exclude_max=True),
    pitch=st.floats(-math.pi / 2, math.pi / 2, exclude_min=True, exclude_max=True),
    yaw=st.floats(-math.pi, math.pi, exclude_min=True, exclude_max=True),
)
def test_property_quaternion_round_trip(roll: float, pitch: float, yaw: float) -> None:
    q = np.array(write.quaternion_from_euler(roll, pitch, yaw))
    # A sum of four products of sines and cosines: a few roundings of each unit-size term.
    assert float(q @ q) == pytest.approx(1.0, rel=0, abs=16 * EPS)
    quaternion = dict(zip("xyzw", q, strict=True))
    got = [apply_transform(quaternion, Source("", "q", f"quaternion_{axis}"))
           for axis in ("roll", "pitch", "yaw")]
    # Pitch always comes back (asin near +-1: to sqrt(eps)); roll and yaw are ill-conditioned
    # at gimbal lock (error ~ eps / cos(pitch)), so they are checked away from it.
    assert abs(got[1] - pitch) < 1e-7
    if abs(pitch) < math.pi / 2 - 1e-5:
        for angle, back in zip((roll, pitch, yaw), got, strict=True):
            assert abs(math.remainder(back - angle, 2 * math.pi)) < 1e-9


def test_quaternions_vectorised_and_known() -> None:
    rng = np.random.default_rng(1)
    roll, pitch, yaw = rng.uniform(-3, 3, 500), rng.uniform(-1.5, 1.5, 500), rng.uniform(-3, 3, 500)
    for got, angle in zip(_euler(write.quaternion_from_euler(roll, pitch, yaw)), (roll, pitch, yaw),
                          strict=True):
        np.testing.assert_allclose(got, angle, rtol=0, atol=angle_tol(pitch))
    half = math.sqrt(0.5)
    np.testing.assert_allclose(write.quaternion_from_euler(0.0, 0.0, math.pi / 2), (0, 0, half, half))
    np.testing.assert_allclose(write.quaternion_from_euler(math.pi / 2, 0.0, 0.0), (half, 0, 0, half))


# --- layout ---------------------------------------------------------------------------------


@pytest.mark.parametrize("fmt", ["bag", "mcap"])
def test_only_topics_with_channels_other_fields_zero(tmp_path: Path, fmt: str) -> None:
    t = np.arange(50) / 100.0
    stream = Stream(t, {"u_roll": np.sin(t), "yaw": t, "mrft": np.zeros(50)})
    path = write_flight(tmp_path / _name(fmt), fmt, [stream])
    data = read_log(str(path), PROFILE)
    assert {topic.name for topic in data.topics} == {"/uav/pose", "/uav/command", "/uav/mrft"}
    assert {topic.name: topic.count for topic in data.topics}["/uav/mrft"] == 1  # at the start
    for name in ("x", "y", "z", "roll", "pitch", "u_thrust", "u_pitch", "u_yaw"):
        np.testing.assert_array_equal(data.channels[name].values, np.zeros(50))
    np.testing.assert_allclose(data.channels["yaw"].values, t, rtol=0, atol=angle_tol(0.0))
    assert set(data.missing) == {"x_ref", "y_ref", "z_ref", "roll_ref", "pitch_ref", "yaw_ref",
                                 "a_x", "a_y", "a_z"}


def test_yaw_ref_also_orients_the_reference(tmp_path: Path) -> None:
    t = np.arange(20) / 50.0
    stream = Stream(t, {"x_ref": t, "yaw_ref": 0.4 * t})
    path = write_flight(tmp_path / "r.mcap", "mcap", [stream])
    reference = _mcap_oracle(path)["/uav/reference"][2]
    got = _euler(tuple(np.array([getattr(m.pose.orientation, a) for m in reference]) for a in "xyzw"))
    np.testing.assert_allclose(got[2], 0.4 * t, rtol=0, atol=angle_tol(0.0))


def test_marker_written_where_the_code_changes(tmp_path: Path) -> None:
    t = np.arange(10) / 10.0
    codes = [2, 2, 0, 0, 3, 3, 3, 6, 6, 0]
    path = write_flight(tmp_path / "m.bag", "bag", [Stream(t, {"mrft": np.array(codes)})])
    (msgtype, stamps, messages) = _rosbags_oracle(path)["/uav/mrft"]
    assert msgtype == "std_msgs/msg/String"
    assert [m.data for m in messages] == ["pitch", "", "yaw", "y", ""]
    assert stamps == [START_NS + k * 100_000_000 for k in (0, 2, 4, 7, 9)]
    np.testing.assert_array_equal(read_log(str(path), PROFILE).channels["mrft"].values,
                                  [2, 0, 3, 6, 0])


def test_csv_holds_slower_and_offset_streams(tmp_path: Path) -> None:
    fast = Stream(np.arange(10) / 10.0, {"roll": np.arange(10.0), "mrft": np.array([0] * 5 + [1] * 5)})
    offset = Stream(np.array([0.25, 0.55, 0.85]), {"u_roll": np.array([1.0, 2.0, 3.0])})
    path = write_flight(tmp_path / "h.csv", "csv", [offset, fast])
    lines = path.read_text(encoding="utf-8").splitlines()
    assert lines[0] == "t,roll,u_roll,mrft"
    assert lines[1] == "0.0,0.0,1.0,"  # before its first sample: the first sample
    assert lines[4] == "0.3,3.0,1.0,"
    assert lines[7] == "0.6,6.0,2.0,roll"
    data = read_log(str(path), PROFILE)
    np.testing.assert_array_equal(data.channels["u_roll"].values, [1, 1, 1, 1, 1, 1, 2, 2, 2, 3])
    np.testing.assert_array_equal(data.channels["mrft"].values, [0] * 5 + [1] * 5)


def test_stream_checks() -> None:
    t = np.arange(5) / 10.0
    with pytest.raises(LogError, match="not canonical channels: speed"):
        Stream(t, {"speed": t})
    with pytest.raises(LogError, match="shape"):
        Stream(t, {"x": t[:3]})
    with pytest.raises(LogError, match="strictly increasing"):
        Stream(t[::-1], {"x": t})
    with pytest.raises(LogError, match="strictly increasing"):
        Stream(np.array([0.0, 1e-10]), {"x": np.zeros(2)})  # the same nanosecond
    with pytest.raises(LogError, match="loop codes"):
        Stream(t, {"mrft": np.array([0, 1, 7, 0, 0])})
    with pytest.raises(LogError, match="loop codes"):
        Stream(t, {"mrft": np.array([0, 1.5, 1, 0, 0])})
    stream = Stream(list(t), {"x": list(t)})  # array-likes are converted and frozen
    assert stream.t.dtype == np.float64
    assert not stream.channels["x"].flags.writeable


@pytest.mark.parametrize(
    ("split", "key"),
    [((["x"], ["y"]), "/uav/pose"), ((["u_roll"], ["u_yaw"]), "/uav/command"),
     ((["roll", "mrft"], ["mrft"]), "mrft"), ((["x_ref"], ["y", "x_ref"]), "x_ref")],
)
def test_a_topic_belongs_to_one_stream(tmp_path: Path, split: tuple[list[str], ...], key: str) -> None:
    t = np.arange(3) / 10.0
    streams = [Stream(t, {name: np.zeros(3) for name in names}) for names in split]
    with pytest.raises(LogError, match=f"{key} is in two streams"):
        write_flight(tmp_path / "x.csv", "csv", streams)
    assert list(tmp_path.iterdir()) == []


def test_nothing_to_write(tmp_path: Path) -> None:
    with pytest.raises(LogError, match="no samples"):
        write_flight(tmp_path / "x.bag", "bag", [])
    with pytest.raises(LogError, match="no channel"):
        write_flight(tmp_path / "x.bag", "bag", [Stream(np.arange(3.0), {})])
    assert list(tmp_path.iterdir()) == []


def test_message_objects_fields() -> None:
    store = write.typestore_for("mcap")
    made = write.message_objects(
        store, "geometry_msgs/msg/PolygonStamped",
        {"header": {"frame_id": ["a", "b"]}, "polygon": {"points": [[{"x": [1.0]}], []]}}, 2,
    )
    assert [m.header.frame_id for m in made] == ["a", "b"]
    assert [len(m.polygon.points) for m in made] == [1, 0]
    assert made[0].polygon.points[0].x == 1.0
    (pose,) = write.message_objects(store, "geometry_msgs/msg/PoseWithCovariance", {}, 1)
    np.testing.assert_array_equal(pose.covariance, np.zeros(36))
    assert pose.pose.orientation.w == 0.0
    with pytest.raises(LogError, match="has no field nope"):
        write.message_objects(store, "geometry_msgs/msg/Point", {"nope": 1.0}, 1)
    with pytest.raises(LogError, match="3 values for 2 messages"):
        write.message_objects(store, "geometry_msgs/msg/Point", {"x": [1.0, 2.0, 3.0]}, 2)


# --- atomic output --------------------------------------------------------------------------


def _small(value: float = 1.0) -> list[Stream]:
    t = np.arange(20) / 100.0
    return [Stream(t, {"u_roll": np.full(20, value), "roll": np.zeros(20)})]


def test_unknown_format(tmp_path: Path) -> None:
    with pytest.raises(LogError, match="unknown log format 'rosbag'") as err:
        write_flight(tmp_path / "x", "rosbag", _small())
    assert "bag, ros2-mcap, ros2-sqlite3, mcap, csv" in str(err.value)
    with pytest.raises(LogError, match="not 'csv'"):
        write.write_messages(tmp_path / "x.csv", "csv", [])
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("fmt", FORMATS)
def test_existing_output_refused_then_replaced(tmp_path: Path, fmt: str) -> None:
    path = write_flight(tmp_path / _name(fmt), fmt, _small(1.0))
    with pytest.raises(LogError, match="exists already; it is replaced only when overwriting") as err:
        write_flight(path, fmt, _small(2.0))
    assert isinstance(err.value, DnnMrftError)
    assert "\n" not in str(err.value)
    np.testing.assert_array_equal(read_log(str(path), PROFILE).channels["u_roll"].values, 1.0)
    write_flight(path, fmt, _small(2.0), overwrite=True)
    np.testing.assert_array_equal(read_log(str(path), PROFILE).channels["u_roll"].values, 2.0)
    assert sorted(p.name for p in tmp_path.iterdir()) == [path.name]


def test_overwrite_across_kinds(tmp_path: Path) -> None:
    path = tmp_path / "run"
    write_flight(path, "ros2-mcap", _small(1.0))
    write_flight(path, "ros2-sqlite3", _small(2.0), overwrite=True)  # a bag for a bag
    assert sorted(p.suffix for p in path.iterdir()) == [".db3", ".yaml"]
    write_flight(path, "bag", _small(3.0), overwrite=True)  # a file for a bag directory
    assert path.is_file()
    write_flight(path, "ros2-mcap", _small(4.0), overwrite=True)  # a bag directory for a file
    assert sorted(p.name for p in path.iterdir()) == ["metadata.yaml", "run.mcap"]
    np.testing.assert_array_equal(read_log(str(path), PROFILE).channels["u_roll"].values, 4.0)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]


def test_a_folder_that_is_not_a_bag_is_kept(tmp_path: Path) -> None:
    folder = tmp_path / "results"
    folder.mkdir()
    (folder / "notes.txt").write_text("mine", encoding="utf-8")
    with pytest.raises(LogError, match="not a ROS2 bag"):
        write_flight(folder, "ros2-mcap", _small(), overwrite=True)
    assert (folder / "notes.txt").read_text(encoding="utf-8") == "mine"
    with pytest.raises(LogError, match="does not exist"):
        write_flight(tmp_path / "nowhere" / "x.bag", "bag", _small())
    assert sorted(p.name for p in tmp_path.iterdir()) == ["results"]


@pytest.mark.parametrize("fmt", FORMATS)
@pytest.mark.parametrize("existing", [False, True])
def test_failure_leaves_nothing_behind(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, fmt: str, existing: bool
) -> None:
    from rosbags.typesys.store import Typestore

    path = tmp_path / _name(fmt)
    if existing:
        write_flight(path, fmt, _small(1.0))
    calls = []

    def broken(*args: object, **kwargs: object) -> bytes:
        calls.append(args)
        if len(calls) > 5:
            msg = "serialiser broke"
            raise RuntimeError(msg)
        return original(*args, **kwargs)

    name = "serialize_ros1" if fmt == "bag" else "serialize_cdr"
    original = getattr(Typestore, name)
    monkeypatch.setattr(Typestore, name, broken)
    streams = _small(2.0)
    if fmt == "csv":
        streams = [Stream(np.arange(3.0), {"mrft": np.zeros(3), "x": np.zeros(3)})]
        monkeypatch.setattr(writers, "LOOP_NAMES", {})  # fails while the rows are formatted
    with pytest.raises((RuntimeError, KeyError)):
        write_flight(path, fmt, streams, overwrite=True)
    assert sorted(p.name for p in tmp_path.iterdir()) == ([path.name] if existing else [])
    monkeypatch.undo()
    if existing:  # the old log is untouched
        np.testing.assert_array_equal(read_log(str(path), PROFILE).channels["u_roll"].values, 1.0)


def test_os_errors_become_log_errors(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    def full(*args: object, **kwargs: object) -> None:
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(writers, "write_csv", full)
    with pytest.raises(LogError, match="No space left on device") as err:
        write_flight(tmp_path / "x.csv", "csv", _small())
    assert str(tmp_path / "x.csv") in str(err.value)
    assert list(tmp_path.iterdir()) == []


def test_stale_staging_of_a_killed_run_is_removed(tmp_path: Path) -> None:
    """A SIGKILL before the rename leaves ``.NAME.<pid>.*.tmp``; the next run removes it."""
    dead_pid = 2**22 + 12345  # above Linux's default pid_max: no such process
    stale = tmp_path / f".run.bag.{dead_pid}.abcd.tmp"
    stale.mkdir()
    (stale / "run.bag").write_bytes(b"half a bag")
    mine = tmp_path / f".run.bag.{os.getpid()}.live.tmp"  # a live run's: kept
    mine.mkdir()
    write_flight(tmp_path / "run.bag", "bag", _small())
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([mine.name, "run.bag"])


@pytest.mark.parametrize("fmt", ["csv", "bag", "ros2-mcap"])
def test_outputs_get_the_umask_mode(tmp_path: Path, fmt: str) -> None:
    old = os.umask(0o022)
    try:
        path = write_flight(tmp_path / _name(fmt), fmt, _small())
    finally:
        os.umask(old)
    files = [path] if path.is_file() else list(path.iterdir())
    for file in files:
        assert stat.S_IMODE(file.stat().st_mode) == 0o644, file


def test_a_full_disk_behind_a_library_error_is_one_line(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    class WriterError(Exception):
        pass

    def disk(*args: object, **kwargs: object) -> None:
        raise OSError(errno.ENOSPC, "No space left on device")

    def full(*args: object, **kwargs: object) -> None:
        try:
            disk()
        except OSError as err:
            msg = "could not write"
            raise WriterError(msg) from err

    monkeypatch.setattr(writers, "write_bag", full)
    with pytest.raises(LogError, match=r"cannot write .*run.bag: OSError: \[Errno 28\] No space") as err:
        write_flight(tmp_path / "run.bag", "bag", _small())
    assert "\n" not in str(err.value)
    assert list(tmp_path.iterdir()) == []
