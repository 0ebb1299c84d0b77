"""Write ROS bags and MCAP files with the real libraries, for tests (and benchmarks).

The main entry point is :func:`write_dnnmrft_bag`: canonical channel arrays in, a log in
the ``dnnmrft`` profile's layout out::

    from tests.logs.rosfixtures import write_dnnmrft_bag

    path = write_dnnmrft_bag(tmp_path / "run.bag", "rosbag1", t, {"roll": roll, "u_roll": u},
                             mrft_marker=[(0.0, "roll")])
    data = read_log(str(path), load_profile("dnnmrft"))

The dnnmrft layout (topics, field paths, quaternions, header stamps) and the writers of
ROS1/ROS2 bags and ROS2 MCAP files are the package's (:mod:`dnnmrft_cli.logs.write`);
this module adds what only tests need: records written one by one, JSON, protobuf and
mixed MCAP files, compression, and bags without embedded definitions.

Messages are described as plain trees (nested dicts in the ROS2 field layout, e.g.
``{"header": {"stamp": {"sec": 1, "nanosec": 0}}, "pose": {"position": {"x": 1.0}}}``;
missing fields are zero/empty) and serialised per kind:

=================== =====================================================================
kind                what is written
=================== =====================================================================
``rosbag1``         ROS1 bag (format ``bag``; compression ``bz2``, ``lz4``)
``rosbag2-sqlite3`` ROS2 bag directory, format ``ros2-sqlite3`` (``file``, ``message``)
``rosbag2-mcap``    ROS2 bag directory, ``ros2-mcap`` (``file``, ``message``, ``storage``)
``mcap-ros2``       plain MCAP, format ``mcap``: ros2msg schemas, CDR (``zstd``, ``lz4``)
``mcap-json``       plain MCAP, JSON messages (jsonschema schemas)
``mcap-protobuf``   plain MCAP, protobuf messages (descriptors built from the ROS types)
``mcap-mixed``      plain MCAP: poses CDR, command protobuf, set-points JSON, marker ROS1
=================== =====================================================================
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from dnnmrft_cli.logs import write
from dnnmrft_cli.logs.write import MARKER_TOPIC, TOPICS, Message, Stream

__all__ = [
    "DNNMRFT_TOPICS",
    "KINDS",
    "T0_NS",
    "Record",
    "dnnmrft_records",
    "quaternion_from_euler",
    "strip_definitions",
    "typestore_for",
    "write_dnnmrft_bag",
    "write_records",
]

KINDS = (
    "rosbag1",
    "rosbag2-sqlite3",
    "rosbag2-mcap",
    "mcap-ros2",
    "mcap-json",
    "mcap-protobuf",
    "mcap-mixed",
)
#: Compression settings each kind accepts (``None``: uncompressed).
COMPRESSIONS: dict[str, tuple[str | None, ...]] = {
    "rosbag1": (None, "bz2", "lz4"),
    "rosbag2-sqlite3": (None, "file", "message"),
    "rosbag2-mcap": (None, "file", "message", "storage"),
    "mcap-ros2": (None, "zstd", "lz4"),
    "mcap-json": (None, "zstd", "lz4"),
    "mcap-protobuf": (None, "zstd", "lz4"),
    "mcap-mixed": (None, "zstd", "lz4"),
}
#: Default start of the written logs [ns since the epoch].
T0_NS = write.START_NS
#: The package writer's format of each kind it writes (the others are written here).
FORMATS = {"rosbag1": "bag", "rosbag2-sqlite3": "ros2-sqlite3", "rosbag2-mcap": "ros2-mcap",
           "mcap-ros2": "mcap"}
#: topic -> (message type, {channel: field path}) of the dnnmrft profile.
DNNMRFT_TOPICS = TOPICS


@dataclass(frozen=True)
class Record:
    """One message: topic, ROS2 type name, log time [ns] and the field tree."""

    topic: str
    msgtype: str
    t_ns: int
    fields: dict[str, Any]


def quaternion_from_euler(roll: float, pitch: float, yaw: float) -> tuple[float, float, float, float]:
    """``(x, y, z, w)`` of the ZYX (yaw, pitch, roll) rotation (the package's, as floats)."""
    x, y, z, w = write.quaternion_from_euler(roll, pitch, yaw)
    return float(x), float(y), float(z), float(w)


def _row(columns: Mapping[str, Any], i: int) -> dict[str, Any]:
    """Message ``i``'s field tree from :func:`write.topic_columns`' columns."""
    tree: dict[str, Any] = {}
    for name, value in columns.items():
        if isinstance(value, Mapping):
            tree[name] = _row(value, i)
        elif isinstance(value, np.ndarray | np.generic):
            tree[name] = (value[i] if value.ndim else value).item()
        elif isinstance(value, list):
            tree[name] = value[i]
        else:
            tree[name] = value
    return tree


def dnnmrft_records(
    t: Sequence[float] | np.ndarray,
    channels: Mapping[str, Sequence[float] | np.ndarray],
    mrft_marker: Iterable[tuple[float, str]] | None = None,
    *,
    t0_ns: int = T0_NS,
) -> list[Record]:
    """The messages of the dnnmrft profile for ``channels`` sampled at ``t`` [s].

    The layout is :func:`dnnmrft_cli.logs.write.topic_columns`': a topic is written when
    any of its channels is given; its other channels are written as 0 (orientation: the
    identity). ``yaw_ref`` also sets ``/uav/reference``'s orientation. Times are
    ``t0_ns + round(t * 1e9)``; ``mrft_marker`` adds ``std_msgs/String`` messages on
    ``/uav/mrft`` at ``(t, loop name)``, as given (the package writes a marker only where
    the loop changes).
    """
    stream = Stream(np.asarray(t, dtype=float), {k: np.asarray(v, dtype=float) for k, v in channels.items()})
    records: list[Record] = []
    for topic, (msgtype, t_ns, columns) in write.topic_columns(stream, start_ns=t0_ns).items():
        records.extend(Record(topic, msgtype, stamp, _row(columns, i)) for i, stamp in enumerate(t_ns.tolist()))
    for when, name in mrft_marker or ():
        records.append(Record(MARKER_TOPIC, write.STRING, t0_ns + round(when * 1e9), {"data": name}))
    records.sort(key=lambda r: r.t_ns)
    return records


def typestore_for(kind: str, extra_msgs: Mapping[str, str] | None = None) -> Any:
    """The rosbags type store a kind is written with (ROS1 Noetic or ROS2 Humble).

    ``extra_msgs`` maps type names (``mavros_msgs/msg/ActuatorControl``) to ``.msg`` text;
    without them, the package's shared store (register nothing into it).
    """
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    if not extra_msgs:
        return write.typestore_for(FORMATS.get(kind, "mcap"))
    typestore = get_typestore(Stores.ROS1_NOETIC if kind == "rosbag1" else Stores.ROS2_HUMBLE)
    for name, text in extra_msgs.items():
        typestore.register(get_types_from_msg(text, name))
    return typestore


def _columns(tree: Mapping[str, Any]) -> dict[str, Any]:
    """A field tree of one message as :func:`write.message_objects`' columns (of 1)."""
    columns: dict[str, Any] = {}
    for name, value in tree.items():
        if isinstance(value, Mapping):
            columns[name] = _columns(value)
        elif isinstance(value, list | tuple) and value and isinstance(value[0], Mapping):
            columns[name] = [[_columns(item) for item in value]]
        else:
            columns[name] = [value]
    return columns


def _message(typestore: Any, typename: str, tree: Mapping[str, Any]) -> Any:
    """A rosbags message object of ``typename`` from a field tree (missing fields: zero)."""
    return write.message_objects(typestore, typename, _columns(tree), 1)[0]


def write_records(
    path: str | Path,
    kind: str,
    records: Sequence[Record],
    *,
    compression: str | None = None,
    typestore: Any = None,
) -> Path:
    """Write ``records`` as ``kind`` to ``path`` (a new file, or a new directory for rosbag2)."""
    if kind not in KINDS:
        msg = f"unknown kind {kind!r}; expected one of {KINDS}"
        raise ValueError(msg)
    if compression not in COMPRESSIONS[kind]:
        msg = f"{kind} takes compression {COMPRESSIONS[kind]}, not {compression!r}"
        raise ValueError(msg)
    target = Path(path)
    typestore = typestore if typestore is not None else typestore_for(kind)
    if kind in FORMATS:
        messages = [
            Message(r.topic, r.msgtype, r.t_ns, _message(typestore, r.msgtype, r.fields)) for r in records
        ]
        return write.write_messages(target, FORMATS[kind], messages, typestore=typestore, compression=compression)
    _write_mcap(target, kind, records, compression, typestore)
    return target


#: Message encoding per topic in the "mcap-mixed" kind (others: cdr).
MIXED = {"/uav/command": "protobuf", "/uav/attitude_setpoint": "json",
         "/uav/accel_command": "json", "/uav/mrft": "ros1"}


def _write_mcap(
    path: Path, kind: str, records: Sequence[Record], compression: str | None, typestore: Any
) -> None:
    """The MCAP kinds the package does not write: JSON, protobuf, mixed encodings."""
    from mcap.writer import CompressionType, Writer

    if path.exists():
        msg = f"{path} exists already"
        raise FileExistsError(msg)
    chunk_compression = CompressionType[(compression or "none").upper()]
    ros1_store = typestore_for("rosbag1")
    with path.open("xb") as stream:
        writer = Writer(stream, compression=chunk_compression)
        writer.start(profile="", library="dnnmrft tests")
        channels: dict[str, tuple[int, str]] = {}
        protobuf: dict[str, Any] = {}
        for record in records:
            encoding = {"mcap-json": "json", "mcap-protobuf": "protobuf"}.get(kind) or MIXED.get(record.topic, "cdr")
            if record.topic not in channels:
                if encoding == "cdr":
                    schema = write.ros2_schema(writer, typestore, record.msgtype)
                elif encoding == "ros1":
                    text = ros1_store.generate_msgdef(record.msgtype)[0]
                    schema = writer.register_schema(record.msgtype, "ros1msg", text.encode())
                elif encoding == "json":
                    body = json.dumps({"title": record.msgtype, "type": "object"}).encode()
                    schema = writer.register_schema(record.msgtype, "jsonschema", body)
                else:
                    full_name, descriptors = _protobuf_schema(typestore, record.msgtype)
                    protobuf[record.msgtype] = _protobuf_class(full_name, descriptors)
                    schema = writer.register_schema(full_name, "protobuf", descriptors)
                channels[record.topic] = (writer.register_channel(record.topic, encoding, schema), encoding)
            channel_id, encoding = channels[record.topic]
            if encoding == "cdr":
                data = bytes(typestore.serialize_cdr(_message(typestore, record.msgtype, record.fields), record.msgtype))
            elif encoding == "ros1":
                message = _message(ros1_store, record.msgtype, record.fields)
                data = bytes(ros1_store.serialize_ros1(message, record.msgtype))
            elif encoding == "json":
                data = json.dumps(record.fields).encode()
            else:
                from google.protobuf import json_format

                data = json_format.ParseDict(record.fields, protobuf[record.msgtype]()).SerializeToString()
            writer.add_message(channel_id, record.t_ns, data, record.t_ns)
        writer.finish()


_PROTO_SCALARS = {
    "float64": "TYPE_DOUBLE", "float32": "TYPE_FLOAT", "int8": "TYPE_INT32", "int16": "TYPE_INT32",
    "int32": "TYPE_INT32", "int64": "TYPE_INT64", "uint8": "TYPE_UINT32", "uint16": "TYPE_UINT32",
    "uint32": "TYPE_UINT32", "uint64": "TYPE_UINT64", "bool": "TYPE_BOOL", "string": "TYPE_STRING",
    "byte": "TYPE_UINT32", "char": "TYPE_UINT32",
}


def _protobuf_schema(typestore: Any, typename: str) -> tuple[str, bytes]:
    """A protobuf FileDescriptorSet mirroring a ROS type (one .proto file per ROS package).

    ``geometry_msgs/msg/PoseStamped`` becomes ``geometry_msgs.PoseStamped`` with the same
    field names, so the dnnmrft profile's paths read it unchanged.
    """
    from google.protobuf import descriptor_pb2
    from rosbags.interfaces import Nodetype

    files: dict[str, descriptor_pb2.FileDescriptorProto] = {}
    done: set[str] = set()

    def add(name: str) -> None:
        if name in done:
            return
        done.add(name)
        package, _, short = name.split("/")
        proto = files.setdefault(
            package,
            descriptor_pb2.FileDescriptorProto(name=f"{package}.proto", package=package, syntax="proto3"),
        )
        message = proto.message_type.add(name=short)
        for number, (field_name, desc) in enumerate(typestore.fielddefs[name][1], start=1):
            label, (kind, rest) = "LABEL_OPTIONAL", desc
            if kind in {Nodetype.ARRAY, Nodetype.SEQUENCE}:
                label, (kind, rest) = "LABEL_REPEATED", rest[0]
            entry = message.field.add(name=field_name, number=number)
            entry.label = descriptor_pb2.FieldDescriptorProto.Label.Value(label)
            if kind == Nodetype.NAME:
                add(rest)
                sub_package = rest.split("/")[0]
                entry.type = descriptor_pb2.FieldDescriptorProto.TYPE_MESSAGE
                entry.type_name = f".{sub_package}.{rest.split('/')[-1]}"
                if sub_package != package and f"{sub_package}.proto" not in proto.dependency:
                    proto.dependency.append(f"{sub_package}.proto")
            else:
                entry.type = descriptor_pb2.FieldDescriptorProto.Type.Value(_PROTO_SCALARS[rest[0]])

    add(typename)
    package, _, short = typename.split("/")
    file_set = descriptor_pb2.FileDescriptorSet(file=list(files.values()))
    return f"{package}.{short}", file_set.SerializeToString()


def _protobuf_class(full_name: str, descriptors: bytes) -> Any:
    from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

    pool = descriptor_pool.DescriptorPool()
    file_set = descriptor_pb2.FileDescriptorSet.FromString(descriptors)
    pending = {f.name: f for f in file_set.file}

    def add(proto: Any) -> None:
        for dependency in proto.dependency:
            if dependency in pending:
                add(pending.pop(dependency))
        pool.Add(proto)

    while pending:
        add(pending.popitem()[1])
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(full_name))


def write_dnnmrft_bag(
    path: str | Path,
    kind: str,
    t: Sequence[float] | np.ndarray,
    channels: Mapping[str, Sequence[float] | np.ndarray],
    mrft_marker: list[tuple[float, str]] | None = None,
    *,
    compression: str | None = None,
    t0_ns: int = T0_NS,
) -> Path:
    """Write canonical channels sampled at ``t`` [s] as a ``kind`` log in the dnnmrft layout.

    Returns the path to open (the file, or the bag directory for ``rosbag2-*``). Reading
    it with ``read_log(path, load_profile("dnnmrft"))`` gives the channels back with
    times ``t - t_first`` where ``t_first`` is the earliest message (a marker included).
    See :func:`dnnmrft_records` for how channels map to messages.
    """
    records = dnnmrft_records(t, channels, mrft_marker, t0_ns=t0_ns)
    return write_records(path, kind, records, compression=compression)


def strip_definitions(bag_dir: str | Path) -> None:
    """Make a ROS2 sqlite3 bag look like a Humble one: no embedded message definitions."""
    import sqlite3

    for db in Path(bag_dir).glob("*.db3"):
        with sqlite3.connect(db) as connection:
            connection.execute("DELETE FROM message_definitions")
            connection.execute("UPDATE topics SET type_description_hash = ''")
        connection.close()
    from ruamel.yaml import YAML

    yaml = YAML(typ="safe")
    metadata = Path(bag_dir) / "metadata.yaml"
    info = yaml.load(metadata.read_text(encoding="utf-8"))
    for topic in info["rosbag2_bagfile_information"]["topics_with_message_count"]:
        topic["topic_metadata"].pop("type_description_hash", None)
    with metadata.open("w", encoding="utf-8") as handle:
        yaml.dump(info, handle)
