"""The package's own MCAP, ROS1 and sqlite3 record readers against rosbags and mcap.

Oracles: ``rosbags``' ``AnyReader`` (iterate + deserialize) and ``mcap``'s reader give the
same messages, with the same timestamps, in the same order, as the native readers
(:mod:`dnnmrft_cli.logs.mcap_records`, :mod:`dnnmrft_cli.logs.ros1_records`), on every
sample log and on logs written with each compression; the profile's channels read in
bulk equal the values ``source_value`` reads from rosbags' message objects.
"""

from __future__ import annotations

import struct
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from mcap.writer import CompressionType, IndexType, Writer
from rosbags.highlevel import AnyReader

from dnnmrft_cli.logs.base import LogError
from dnnmrft_cli.logs.extract import read_log
from dnnmrft_cli.logs.fields import source_value
from dnnmrft_cli.logs.mcap_records import McapFile
from dnnmrft_cli.logs.profiles import load_profile
from dnnmrft_cli.logs.registry import FAMILY, detect_format, open_log
from dnnmrft_cli.logs.ros1_records import Ros1Bag
from dnnmrft_cli.logs.rosbag import RosbagReader
from tests.logs.rosfixtures import T0_NS, typestore_for, write_dnnmrft_bag
from tests.logs.test_rosbag import flight

SAMPLES = Path(__file__).resolve().parents[2] / "samples" / "flights"
SAMPLE_LOGS = sorted(
    [*SAMPLES.glob("*.bag"), *(p for p in SAMPLES.iterdir() if (p / "metadata.yaml").is_file())]
)
MARKER = [(0.05, "roll"), (0.15, "")]
#: numpy's and libm's atan2 and asin on the same quaternion: a few ulps of angles up to pi.
ANGLE_ULPS = 8 * float(np.finfo(float).eps) * np.pi
WRITTEN = [
    ("rosbag1", None), ("rosbag1", "bz2"), ("rosbag1", "lz4"),
    ("rosbag2-mcap", None), ("rosbag2-mcap", "file"), ("rosbag2-mcap", "storage"),
    ("rosbag2-sqlite3", None), ("rosbag2-sqlite3", "file"),
    ("mcap-ros2", None), ("mcap-ros2", "zstd"), ("mcap-ros2", "lz4"),
]  # fmt: skip


def _rosbags_stream(path: Path) -> list[tuple[str, int, bytes]]:
    target = path
    if path.is_file() and path.suffix not in {".bag", ".mcap"}:
        pytest.skip("rosbags picks its reader from the name")
    with AnyReader([target]) as reader:
        return [(c.topic, t, bytes(raw)) for c, t, raw in reader.messages()]


def _native_stream(reader: RosbagReader) -> list[tuple[str, int, bytes]]:
    native = reader._native  # the raw payloads the reader decodes
    assert native is not None
    return [(wire.topic, t, bytes(raw)) for wire, t, raw in native.messages(None)]


def _oracle_channels(path: Path, profile: str) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """The profile's chosen sources, message by message from rosbags' objects."""
    with open_log(path) as reader:
        fmt = str(reader.options["format"])
        topics = {t.name for t in reader.topics()}
        start = reader.start_ns()
        chosen = {}
        for name, alternatives in load_profile(profile).for_family(FAMILY[fmt]).items():
            present = [s for s in alternatives if s.topic in topics and reader.has_field(s.topic, s.field)]
            if present:
                chosen[name] = present[0]
    out: dict[str, tuple[list[float], list[float]]] = {name: ([], []) for name in chosen}
    with AnyReader([path]) as reader:
        for connection, t_ns, raw in reader.messages():
            message: Any = None
            for name, source in chosen.items():
                if source.topic != connection.topic:
                    continue
                message = message or reader.deserialize(raw, connection.msgtype)
                out[name][0].append((t_ns - start) * 1e-9)
                out[name][1].append(source_value(message, source))
    return {name: (np.array(t), np.array(v)) for name, (t, v) in out.items()}


def _assert_channels(data: Any, oracle: dict[str, tuple[np.ndarray, np.ndarray]]) -> None:
    """Times exactly; values exactly, quaternion angles to a few ulps (numpy's and math's
    atan2 and asin on the same arguments)."""
    for name, channel in data.channels.items():
        t, values = oracle[name]
        keep = np.isfinite(values)
        np.testing.assert_array_equal(channel.t, t[keep])
        if name in {"roll", "pitch", "yaw", "yaw_ref"}:
            np.testing.assert_allclose(channel.values, values[keep], rtol=0, atol=ANGLE_ULPS)
        else:
            np.testing.assert_array_equal(channel.values, values[keep])
    assert set(oracle) - set(data.channels) <= {"mrft"}  # a marker of only "" is dropped


@pytest.mark.slow
@pytest.mark.parametrize("path", SAMPLE_LOGS, ids=lambda p: p.name)
def test_samples_against_rosbags(path: Path) -> None:
    """Same messages, times and order as rosbags; channels as rosbags' objects give them."""
    want = _rosbags_stream(path)
    with open_log(path) as reader:
        assert isinstance(reader, RosbagReader)
        assert reader.native
        assert _native_stream(reader) == want
        assert [(topic, t) for topic, t, _ in reader.messages()] == [(p, t) for p, t, _ in want]
    _assert_channels(read_log(str(path), load_profile("dnnmrft")), _oracle_channels(path, "dnnmrft"))


def _written(tmp_path: Path, kind: str, compression: str | None) -> Path:
    t, channels = flight(n=300)
    name = {"rosbag1": "log.bag", "mcap-ros2": "log.mcap"}.get(kind, "log")
    return write_dnnmrft_bag(tmp_path / name, kind, t, channels, MARKER, compression=compression)


@pytest.mark.parametrize(("kind", "compression"), WRITTEN)
def test_written_logs_same_messages_as_rosbags(tmp_path: Path, kind: str, compression: str | None) -> None:
    path = _written(tmp_path, kind, compression)
    with open_log(path) as reader:
        delegate = getattr(reader, "_delegate", None) or reader
        assert delegate.native
        assert _native_stream(delegate) == _rosbags_stream(path)
    _assert_channels(read_log(str(path), load_profile("dnnmrft")), _oracle_channels(path, "dnnmrft"))


def _mcap_stream(path: Path) -> list[tuple[str, int, bytes]]:
    from mcap.reader import make_reader

    with path.open("rb") as handle:
        reader = make_reader(handle)
        return [(c.topic, m.log_time, m.data) for _, c, m in reader.iter_messages(log_time_order=True)]


def _mcap_file(path: Path, records: list[tuple[int, int, bytes]], **options: Any) -> Path:
    """Channel 1 ``/a`` and 2 ``/b`` (raw CDR bytes), messages ``(channel, t, data)`` as given."""
    store = typestore_for("mcap-ros2")
    text = store.generate_msgdef("std_msgs/msg/Float64", ros_version=2)[0].encode()
    with path.open("wb") as stream:
        writer = Writer(stream, **options)
        writer.start(profile="ros2", library="test")
        schema = writer.register_schema("std_msgs/msg/Float64", "ros2msg", text)
        writer.register_channel("/a", "cdr", schema)
        writer.register_channel("/b", "cdr", schema)
        for channel, t_ns, data in records:
            writer.add_message(channel, t_ns, data, t_ns)
        writer.finish()
    return path


def _float64(value: float) -> bytes:
    return b"\x00\x01\x00\x00" + struct.pack("<d", value)


@pytest.mark.parametrize(
    "options",
    [
        {},
        {"compression": CompressionType.LZ4, "chunk_size": 200},
        {"index_types": IndexType.NONE, "chunk_size": 300},  # chunks walked record by record
        {"use_chunking": False},  # messages outside chunks
        {"use_chunking": False, "use_summary_offsets": False, "use_statistics": False,
         "index_types": IndexType.NONE, "repeat_channels": False, "repeat_schemas": False},
    ],
    ids=["default", "lz4-small-chunks", "no-message-index", "unchunked", "no-summary"],
)
def test_mcap_layouts_against_the_mcap_library(tmp_path: Path, options: dict[str, Any]) -> None:
    rng = np.random.default_rng(5)
    times = T0_NS + np.cumsum(rng.integers(0, 3, 200)) * 1000  # ties and out-of-order below
    records = [(int(rng.integers(1, 3)), int(t), _float64(float(i))) for i, t in enumerate(times)]
    records[50], records[51] = records[51], records[50]
    path = _mcap_file(tmp_path / "l.mcap", records, **options)
    log = McapFile(path)
    got = [(log.channels[c].topic, t, bytes(raw)) for c, t, raw in log.messages({1, 2})]
    want = _mcap_stream(path)
    for topic in ("/a", "/b"):
        mine = [(t, d) for tp, t, d in got if tp == topic]
        theirs = [(t, d) for tp, t, d in want if tp == topic]
        assert [t for t, _ in mine] == sorted(t for t, _ in theirs)
        assert sorted(mine) == sorted(theirs)
    assert log.counts == {c: sum(1 for r in records if r[0] == c) for c in (1, 2)}
    with open_log(path) as reader:
        values = [float(m.data) for _, _, m in reader.messages({"/a"})]
    assert sorted(values) == sorted(float(struct.unpack("<d", r[2][4:])[0]) for r in records if r[0] == 1)


def test_ros1_bag_record_reader_on_its_own(tmp_path: Path) -> None:
    path = _written(tmp_path, "rosbag1", "lz4")
    bag = Ros1Bag(path)
    try:
        topics = {c.topic: c for c in bag.connections.values()}
        assert topics["/uav/pose"].msgtype == "geometry_msgs/msg/PoseStamped"
        assert bag.counts[topics["/uav/pose"].id] == 300
        assert bag.start == T0_NS
    finally:
        bag.close()


# --- damaged files: one LogError, quickly ------------------------------------------------


def test_ros1_bag_without_index(tmp_path: Path) -> None:
    path = _written(tmp_path, "rosbag1", None)
    data = bytearray(path.read_bytes())
    at = data.index(b"index_pos=") + len(b"index_pos=")
    data[at : at + 8] = bytes(8)
    path.write_bytes(bytes(data))
    with pytest.raises(LogError, match="not indexed"):
        read_log(str(path), load_profile("dnnmrft"))
    data[at : at + 8] = struct.pack("<Q", 10**12)
    path.write_bytes(bytes(data))
    with pytest.raises(LogError, match="outside the file"):
        read_log(str(path), load_profile("dnnmrft"))


def test_ros1_chunk_claiming_a_huge_size(tmp_path: Path) -> None:
    path = _written(tmp_path, "rosbag1", "bz2")
    data = bytearray(path.read_bytes())
    at = data.index(b"size=") + len(b"size=")
    data[at : at + 4] = struct.pack("<I", 2**32 - 1)
    path.write_bytes(bytes(data))
    with pytest.raises(LogError, match=r"holds .* bytes, its record says"):
        read_log(str(path), load_profile("dnnmrft"))


def test_mcap_chunk_claiming_a_huge_size(tmp_path: Path) -> None:
    path = _written(tmp_path, "mcap-ros2", "zstd")
    log = McapFile(path)
    chunk = log.chunks[0]
    log.close()
    data = bytearray(path.read_bytes())
    data[chunk.offset + 9 + 16 : chunk.offset + 9 + 24] = struct.pack("<Q", 2**40)
    path.write_bytes(bytes(data))
    with pytest.raises(LogError, match="claims"):
        McapFile(path)
    assert detect_format(path) == "mcap"
    # The mcap package (the reader of files the record reader refuses) ignores the field.
    data_read = read_log(str(path), load_profile("dnnmrft"))
    assert data_read.channels["x"].samples == 300


def test_mcap_message_index_pointing_elsewhere_is_walked(tmp_path: Path) -> None:
    path = _mcap_file(tmp_path / "i.mcap", [(1, T0_NS + i, _float64(i)) for i in range(50)])
    log = McapFile(path)
    chunk = log.chunks[0]
    offset = chunk.index_offsets[1]
    log.close()
    data = bytearray(path.read_bytes())
    data[offset + 15 + 8 : offset + 15 + 16] = struct.pack("<Q", 7)  # first entry's record offset
    path.write_bytes(bytes(data))
    log = McapFile(path)
    values = [struct.unpack("<d", bytes(raw)[4:])[0] for _, _, raw in log.messages({1})]
    assert values == [float(i) for i in range(50)]


def test_bad_mcap_headers(tmp_path: Path) -> None:
    path = tmp_path / "x.mcap"
    path.write_bytes(b"\x89MCAP0\r\n" + b"\x01" + struct.pack("<Q", 2**60))
    with pytest.raises(LogError, match="runs past the end"):
        McapFile(path)
    path.write_bytes(b"\x89MCAP0\r\n")
    with pytest.raises(LogError, match="not an MCAP file"):
        McapFile(path)
