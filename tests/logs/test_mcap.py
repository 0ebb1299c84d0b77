"""Plain MCAP files: ROS2 CDR (through rosbags), JSON, protobuf, ROS1 and mixed channels."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from mcap.writer import CompressionType, IndexType, Writer

from dnnmrft_cli.logs.base import LogError, MissingDefinitionError
from dnnmrft_cli.logs.extract import read_log
from dnnmrft_cli.logs.mcap_log import McapReader
from dnnmrft_cli.logs.profiles import load_profile
from dnnmrft_cli.logs.registry import detect_format, open_log
from tests.logs.rosfixtures import (
    COMPRESSIONS,
    T0_NS,
    Record,
    typestore_for,
    write_dnnmrft_bag,
    write_records,
)
from tests.logs.test_rosbag import MAVROS_MSGS, check_round_trip, flight, mavros_records

MCAP_KINDS = [
    (kind, compression)
    for kind in ("mcap-ros2", "mcap-json", "mcap-protobuf", "mcap-mixed")
    for compression in COMPRESSIONS[kind]
]
MARKER = [(0.05, "roll"), (0.15, "")]


@pytest.mark.parametrize(("kind", "compression"), MCAP_KINDS)
def test_dnnmrft_profile_round_trip(tmp_path: Path, kind: str, compression: str | None) -> None:
    t, channels = flight()
    path = write_dnnmrft_bag(tmp_path / "log.mcap", kind, t, channels, MARKER, compression=compression)
    assert detect_format(path) == "mcap"
    check_round_trip(path, t, channels, "mcap")
    with open_log(path) as reader:
        assert isinstance(reader, McapReader)
        assert reader.delegated == (kind == "mcap-ros2")


def test_decoded_message_kinds(tmp_path: Path) -> None:
    t, channels = flight(n=5)
    path = write_dnnmrft_bag(tmp_path / "mixed.mcap", "mcap-mixed", t, channels, MARKER)
    with open_log(path) as reader:
        assert not reader.delegated
        first = {}
        for topic, _, message in reader.messages():
            first.setdefault(topic, message)
        types = {info.name: info.type for info in reader.topics()}
    assert isinstance(first["/uav/accel_command"], dict)  # json
    assert first["/uav/accel_command"]["vector"]["x"] == channels["a_x"][0]
    assert type(first["/uav/command"]).__module__ != "builtins"  # protobuf message
    assert first["/uav/command"].DESCRIPTOR.full_name == "geometry_msgs.WrenchStamped"
    assert first["/uav/command"].wrench.torque.x == channels["u_roll"][0]
    assert first["/uav/pose"].pose.position.x == channels["x"][0]  # cdr, rosbags object
    assert first["/uav/mrft"].data == "roll"  # ros1 serialisation
    assert types["/uav/command"] == "geometry_msgs.WrenchStamped"
    assert types["/uav/pose"] == "geometry_msgs/msg/PoseStamped"


@pytest.mark.parametrize("kind", ["mcap-ros2", "mcap-json"])
def test_topics_rates_and_times(tmp_path: Path, kind: str) -> None:
    t = np.arange(101) / 100.0
    path = write_dnnmrft_bag(tmp_path / "r.mcap", kind, t, {"z": np.ones(101)}, [(0.25, "z"), (0.75, "")])
    with open_log(path) as reader:
        topics = {info.name: info for info in reader.topics()}
        assert topics["/uav/pose"].count == 101
        assert topics["/uav/pose"].rate_hz == pytest.approx(100.0)
        assert topics["/uav/mrft"].rate_hz == pytest.approx(2.0)
        assert reader.start_ns() == T0_NS
        assert reader.duration_s() == pytest.approx(1.0)
        stamps = [t_ns for _, t_ns, _ in reader.messages({"/uav/mrft"})]
        assert stamps == [T0_NS + 250_000_000, T0_NS + 750_000_000]
    data = read_log(str(path), load_profile("dnnmrft"))
    np.testing.assert_array_equal(data.channels["mrft"].values, [4.0, 0.0])  # "z" = altitude


def test_ros2_mcap_renamed_is_read_through_rosbags(tmp_path: Path) -> None:
    t, channels = flight(n=10)
    path = write_dnnmrft_bag(tmp_path / "x.mcap", "mcap-ros2", t, channels, MARKER)
    renamed = path.rename(tmp_path / "recording.log")
    assert detect_format(renamed) == "mcap"
    check_round_trip(renamed, t, channels, "mcap")


def test_mcap_with_custom_types(tmp_path: Path) -> None:
    records, truth = mavros_records(n=6)
    path = write_records(tmp_path / "m.mcap", "mcap-ros2", records,
                         typestore=typestore_for("mcap-ros2", MAVROS_MSGS))
    data = read_log(str(path), load_profile("mavros"))
    np.testing.assert_array_equal(data.channels["u_pitch"].values, -truth["c1"])


def _write_raw(path: Path, channels: list[tuple[str, str, str, bytes, list[bytes]]], **kwargs: object) -> Path:
    """channels: (topic, message encoding, schema encoding, schema data, messages).

    The schema is named after the topic's first two parts (``/my_pkg/Thing`` ->
    ``my_pkg/msg/Thing``).
    """
    with path.open("wb") as stream:
        writer = Writer(stream, **kwargs)  # type: ignore[arg-type]
        writer.start(profile="", library="test")
        ids = []
        for topic, encoding, schema_encoding, schema_data, _ in channels:
            package, name = [*topic.strip("/").split("/"), "x"][:2]
            schema_name = f"{package}/msg/{name}"
            schema = writer.register_schema(schema_name, schema_encoding, schema_data) if schema_encoding else 0
            ids.append(writer.register_channel(topic, encoding, schema))
        for i in range(max(len(c[4]) for c in channels)):
            for channel_id, (_, _, _, _, messages) in zip(ids, channels, strict=True):
                if i < len(messages):
                    t_ns = T0_NS + i * 10_000_000 + channel_id
                    writer.add_message(channel_id, t_ns, messages[i], t_ns)
        writer.finish()
    return path


def _json_vectors(values: list[float]) -> list[bytes]:
    return [json.dumps({"vector": {"x": v, "y": 0.0, "z": 0.0}}).encode() for v in values]


def test_unindexed_mcap_is_scanned(tmp_path: Path) -> None:
    path = _write_raw(
        tmp_path / "plain.mcap",
        [("/uav/accel_command", "json", "", b"", _json_vectors([1.0, 2.0, 3.0]))],
        use_chunking=False, use_statistics=False, use_summary_offsets=False,
        index_types=IndexType.NONE, repeat_channels=False, repeat_schemas=False,
    )
    with open_log(path) as reader:
        (info,) = reader.topics()
        assert (info.name, info.count, info.type) == ("/uav/accel_command", 3, "json")
        assert info.rate_hz == pytest.approx(100.0)
    data = read_log(str(path), load_profile("dnnmrft"))
    np.testing.assert_array_equal(data.channels["a_x"].values, [1.0, 2.0, 3.0])
    np.testing.assert_allclose(data.channels["a_x"].t, [0.0, 0.01, 0.02])


def test_unsupported_encoding_only_fails_when_read(tmp_path: Path) -> None:
    path = _write_raw(
        tmp_path / "cbor.mcap",
        [
            ("/uav/accel_command", "json", "jsonschema", b"{}", _json_vectors([1.0, 2.0])),
            ("/uav/command", "cbor", "", b"", [b"\xa0", b"\xa0"]),
        ],
        compression=CompressionType.NONE,
    )
    with open_log(path) as reader:
        assert len(list(reader.messages({"/uav/accel_command"}))) == 2
        with pytest.raises(LogError, match="message encoding 'cbor' is not supported") as err:
            list(reader.messages({"/uav/command"}))
    assert "\n" not in str(err.value)


def _one_line_error(path: Path, profile: str = "dnnmrft", **options: object) -> str:
    with pytest.raises(LogError) as err:
        read_log(str(path), load_profile(profile), **options)
    text = str(err.value)
    assert text
    assert "\n" not in text
    return text


@pytest.mark.parametrize("kind", ["mcap-ros2", "mcap-json", "mcap-mixed"])
@pytest.mark.parametrize("fraction", [0.5, 0.99])
def test_truncated_mcap(tmp_path: Path, kind: str, fraction: float) -> None:
    t, channels = flight(n=300)
    path = write_dnnmrft_bag(tmp_path / "t.mcap", kind, t, channels, MARKER)
    data = path.read_bytes()
    whole = read_log(str(path), load_profile("dnnmrft"))
    path.write_bytes(data[: int(len(data) * fraction)])
    if kind == "mcap-ros2" and fraction > 0.9:
        # Cut inside the summary: the package's record reader scans the complete data
        # section (the mcap package and rosbags refuse the file).
        cut = read_log(str(path), load_profile("dnnmrft"))
        assert set(cut.channels) == set(whole.channels)
        for name, channel in whole.channels.items():
            np.testing.assert_array_equal(cut.channels[name].values, channel.values)
        return
    assert str(path) in _one_line_error(path)


@pytest.mark.parametrize("kind", ["mcap-ros2", "mcap-protobuf"])
def test_corrupt_chunk(tmp_path: Path, kind: str) -> None:
    t, channels = flight(n=300)
    path = write_dnnmrft_bag(tmp_path / "c.mcap", kind, t, channels, MARKER, compression="zstd")
    data = bytearray(path.read_bytes())
    middle = len(data) // 3
    data[middle : middle + 64] = b"\x00" * 64
    path.write_bytes(bytes(data))
    _one_line_error(path)


def test_cdr_without_schema_and_missing_definitions(tmp_path: Path) -> None:
    vector = typestore_for("mcap-ros2").types["geometry_msgs/msg/Vector3Stamped"]
    ts = typestore_for("mcap-ros2")
    raw = bytes(ts.serialize_cdr(
        vector(header=ts.types["std_msgs/msg/Header"](stamp=ts.types["builtin_interfaces/msg/Time"](sec=0, nanosec=0), frame_id=""),
               vector=ts.types["geometry_msgs/msg/Vector3"](x=1.0, y=2.0, z=3.0)),
        "geometry_msgs/msg/Vector3Stamped"))
    no_schema = _write_raw(tmp_path / "noschema.mcap", [("/uav/accel_command", "cdr", "", b"", [raw])])
    assert "without a schema" in _one_line_error(no_schema)
    # A ros2msg schema naming a custom type without its text: the type is unknown.
    custom = _write_raw(
        tmp_path / "custom.mcap",
        [("/my_pkg/Holder", "cdr", "ros2msg", b"my_pkg/Thing thing", [raw]),
         ("/uav/accel_command", "json", "", b"", _json_vectors([1.0]))],
    )
    with open_log(custom) as reader:
        assert len(list(reader.messages({"/uav/accel_command"}))) == 1
        with pytest.raises(LogError) as err:
            list(reader.messages({"/my_pkg/Holder"}))
    text = str(err.value)
    assert "my_pkg/msg/Thing" in text
    assert "message definition folder" in text
    assert isinstance(err.value, MissingDefinitionError)
    assert "--msg-dir" not in text  # flag names live in the command line only
    assert "\n" not in text


def test_bad_protobuf_schema(tmp_path: Path) -> None:
    path = _write_raw(tmp_path / "pb.mcap", [("/uav/accel_command", "protobuf", "protobuf", b"\xff\xfe junk", [b""])])
    assert "protobuf" in _one_line_error(path)


def test_mcap_reader_bad_files(tmp_path: Path) -> None:
    fake = tmp_path / "fake.mcap"
    fake.write_bytes(b"\x89MCAP0\r\n")
    with pytest.raises(LogError) as err, McapReader(fake, {"format": "mcap"}):
        pass
    assert "\n" not in str(err.value)
    garbage = tmp_path / "garbage.mcap"
    garbage.write_bytes(b"\x89MCAP0\r\n" + bytes(range(256)) * 4)
    with pytest.raises(LogError), McapReader(garbage, {}):
        pass
    reader = McapReader(garbage, {})
    with pytest.raises(LogError, match="not open"):
        reader.topics()


def test_msg_dir_checked_for_mcap(tmp_path: Path) -> None:
    path = write_dnnmrft_bag(tmp_path / "j.mcap", "mcap-json", [0.0], {"a_x": [1.0]})
    assert "not a directory" in _one_line_error(path, msg_dir=str(tmp_path / "nowhere"))


def test_records_are_validated(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="compression"):
        write_records(tmp_path / "x.mcap", "mcap-json", [], compression="bz2")
    with pytest.raises(ValueError, match="unknown kind"):
        write_records(tmp_path / "x.mcap", "mcap-cbor", [])
    record = Record("/t", "std_msgs/msg/String", T0_NS, {"data": "x"})
    assert write_records(tmp_path / "ok.mcap", "mcap-json", [record]).is_file()


def test_has_field(tmp_path: Path) -> None:
    t, channels = flight(n=3)
    mixed = write_dnnmrft_bag(tmp_path / "m.mcap", "mcap-mixed", t, channels, MARKER)
    ros2 = write_dnnmrft_bag(tmp_path / "r.mcap", "mcap-ros2", t, channels, MARKER)
    with open_log(mixed) as reader:
        assert reader.has_field("/uav/pose", "pose.orientation") is True  # cdr
        assert reader.has_field("/uav/pose", "pose.nope") is False
        assert reader.has_field("/uav/mrft", "data") is True  # ros1
        assert reader.has_field("/uav/accel_command", "vector.x") is None  # json: cannot tell
        assert reader.has_field("/nowhere", "x") is False
    with open_log(ros2) as reader:
        assert reader.has_field("/uav/command", "wrench.force.z") is True
        assert reader.has_field("/uav/command", "wrench.force.w") is False
