"""Write ROS bags and MCAP files with the real libraries, for tests (and benchmarks).

The main entry point is :func:`write_dnnmrft_bag`: canonical channel arrays in, a log in
the ``dnnmrft`` profile's layout out::

    from tests.logs.rosfixtures import write_dnnmrft_bag

    path = write_dnnmrft_bag(tmp_path / "run.bag", "rosbag1", t, {"roll": roll, "u_roll": u},
                             mrft_marker=[(0.0, "roll")])
    data = read_log(str(path), load_profile("dnnmrft"))

Messages are described as plain trees (nested dicts in the ROS2 field layout, e.g.
``{"header": {"stamp": {"sec": 1, "nanosec": 0}}, "pose": {"position": {"x": 1.0}}}``;
missing fields are zero/empty) and serialised per kind:

=================== =====================================================================
kind                what is written
=================== =====================================================================
``rosbag1``         ROS1 bag (``rosbags.rosbag1.Writer``; compression ``bz2``, ``lz4``)
``rosbag2-sqlite3`` ROS2 bag directory, sqlite3 storage (compression ``file``, ``message``)
``rosbag2-mcap``    ROS2 bag directory, MCAP storage (``file``, ``message``, ``storage``)
``mcap-ros2``       plain MCAP, profile ros2, ros2msg schemas, CDR (``zstd``, ``lz4``)
``mcap-json``       plain MCAP, JSON messages (jsonschema schemas)
``mcap-protobuf``   plain MCAP, protobuf messages (descriptors built from the ROS types)
``mcap-mixed``      plain MCAP: poses CDR, command protobuf, set-points JSON, marker ROS1
=================== =====================================================================
"""

from __future__ import annotations

import functools
import json
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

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
T0_NS = 1_700_000_000_000_000_000

POSE, STRING = "geometry_msgs/msg/PoseStamped", "std_msgs/msg/String"
VECTOR, WRENCH = "geometry_msgs/msg/Vector3Stamped", "geometry_msgs/msg/WrenchStamped"
#: topic -> (message type, {channel: field path}) of the dnnmrft profile.
DNNMRFT_TOPICS: dict[str, tuple[str, dict[str, str]]] = {
    "/uav/pose": (
        POSE,
        {"x": "pose.position.x", "y": "pose.position.y", "z": "pose.position.z",
         "roll": "", "pitch": "", "yaw": ""},
    ),
    "/uav/reference": (
        POSE,
        {"x_ref": "pose.position.x", "y_ref": "pose.position.y", "z_ref": "pose.position.z"},
    ),
    "/uav/attitude_setpoint": (
        VECTOR,
        {"roll_ref": "vector.x", "pitch_ref": "vector.y", "yaw_ref": "vector.z"},
    ),
    "/uav/command": (
        WRENCH,
        {"u_thrust": "wrench.force.z", "u_roll": "wrench.torque.x",
         "u_pitch": "wrench.torque.y", "u_yaw": "wrench.torque.z"},
    ),
    "/uav/accel_command": (VECTOR, {"a_x": "vector.x", "a_y": "vector.y", "a_z": "vector.z"}),
}


@dataclass(frozen=True)
class Record:
    """One message: topic, ROS2 type name, log time [ns] and the field tree."""

    topic: str
    msgtype: str
    t_ns: int
    fields: dict[str, Any]


def quaternion_from_euler(roll: float, pitch: float, yaw: float) -> tuple[float, float, float, float]:
    """``(x, y, z, w)`` of the ZYX (yaw, pitch, roll) rotation."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
        cr * cp * cy + sr * sp * sy,
    )


def _set(tree: dict[str, Any], path: str, value: Any) -> None:
    *parents, last = path.split(".")
    for part in parents:
        tree = tree.setdefault(part, {})
    tree[last] = value


def _stamp(t_ns: int) -> dict[str, Any]:
    return {"stamp": {"sec": t_ns // 10**9, "nanosec": t_ns % 10**9}, "frame_id": "map"}


def _tree(
    topic: str, fields: dict[str, str], values: dict[str, np.ndarray], i: int, stamp: int
) -> dict[str, Any]:
    """The field tree of sample ``i`` on one dnnmrft topic."""

    def value(name: str) -> float:
        return float(values[name][i]) if name in values else 0.0

    tree: dict[str, Any] = {"header": _stamp(stamp)}
    for name, path in fields.items():
        if path:
            _set(tree, path, value(name))
    if topic == "/uav/pose":
        q = quaternion_from_euler(value("roll"), value("pitch"), value("yaw"))
        _set(tree, "pose.orientation", dict(zip("xyzw", q, strict=True)))
    if topic == "/uav/reference":
        q = quaternion_from_euler(0.0, 0.0, value("yaw_ref"))
        _set(tree, "pose.orientation", dict(zip("xyzw", q, strict=True)))
    return tree


def dnnmrft_records(
    t: Sequence[float] | np.ndarray,
    channels: Mapping[str, Sequence[float] | np.ndarray],
    mrft_marker: Iterable[tuple[float, str]] | None = None,
    *,
    t0_ns: int = T0_NS,
) -> list[Record]:
    """The messages of the dnnmrft profile for ``channels`` sampled at ``t`` [s].

    A topic is written when any of its channels is given; its other channels are written
    as 0 (orientation: the identity). ``yaw_ref`` also sets ``/uav/reference``'s
    orientation. Times are ``t0_ns + round(t * 1e9)``; ``mrft_marker`` adds
    ``std_msgs/String`` messages on ``/uav/mrft`` at ``(t, loop name)``.
    """
    times = np.asarray(t, dtype=float)
    values = {name: np.asarray(v, dtype=float) for name, v in channels.items()}
    known = {c for _, fields in DNNMRFT_TOPICS.values() for c in fields}
    unknown = sorted(set(values) - known)
    if unknown:
        msg = f"not dnnmrft channels: {unknown}"
        raise ValueError(msg)
    for name, v in values.items():
        if v.shape != times.shape:
            msg = f"channel {name} has shape {v.shape}, t has {times.shape}"
            raise ValueError(msg)
    t_ns = [t0_ns + round(float(x) * 1e9) for x in times]
    records: list[Record] = []
    for topic, (msgtype, fields) in DNNMRFT_TOPICS.items():
        if any(name in values for name in fields):
            records.extend(
                Record(topic, msgtype, stamp, _tree(topic, fields, values, i, stamp))
                for i, stamp in enumerate(t_ns)
            )
    for when, name in mrft_marker or ():
        records.append(Record("/uav/mrft", STRING, t0_ns + round(when * 1e9), {"data": name}))
    records.sort(key=lambda r: r.t_ns)
    return records


def typestore_for(kind: str, extra_msgs: Mapping[str, str] | None = None) -> Any:
    """The rosbags type store a kind is written with (ROS1 Noetic or ROS2 Humble).

    ``extra_msgs`` maps type names (``mavros_msgs/msg/ActuatorControl``) to ``.msg`` text.
    """
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    if not extra_msgs:
        return _shared_store("ros1" if kind == "rosbag1" else "ros2")
    typestore = get_typestore(Stores.ROS1_NOETIC if kind == "rosbag1" else Stores.ROS2_HUMBLE)
    for name, text in extra_msgs.items():
        typestore.register(get_types_from_msg(text, name))
    return typestore


@functools.lru_cache(maxsize=2)
def _shared_store(ros: str) -> Any:
    """The default stores, built once (register nothing into them)."""
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS1_NOETIC if ros == "ros1" else Stores.ROS2_HUMBLE)


def _message(typestore: Any, typename: str, tree: Mapping[str, Any]) -> Any:
    """A rosbags message object of ``typename`` from a field tree (missing fields: zero)."""
    from rosbags.interfaces import Nodetype

    _, fields = typestore.fielddefs[typename]
    kwargs: dict[str, Any] = {}
    for name, (kind, rest) in fields:
        given = tree.get(name)
        if kind == Nodetype.NAME:
            kwargs[name] = _message(typestore, rest, given or {})
        elif kind == Nodetype.BASE:
            base = rest[0]
            default: Any = "" if base == "string" else (False if base == "bool" else 0)
            kwargs[name] = default if given is None else given
        else:
            (sub_kind, sub), size = rest
            if sub_kind == Nodetype.BASE and sub[0] != "string":
                dtype = np.dtype({"byte": "uint8", "char": "uint8"}.get(sub[0], sub[0]))
                array = np.zeros(size, dtype=dtype) if given is None else np.asarray(given, dtype=dtype)
                kwargs[name] = array
            elif sub_kind == Nodetype.BASE:
                kwargs[name] = list(given or [""] * size)
            else:
                items = given or [{}] * size
                kwargs[name] = [_message(typestore, sub, item) for item in items]
    return typestore.types[typename](**kwargs)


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
    if kind == "rosbag1":
        _write_rosbag1(target, records, compression, typestore)
    elif kind.startswith("rosbag2"):
        _write_rosbag2(target, kind, records, compression, typestore)
    else:
        _write_mcap(target, kind, records, compression, typestore)
    return target


def _write_rosbag1(path: Path, records: Sequence[Record], compression: str | None, typestore: Any) -> None:
    from rosbags.rosbag1 import Writer

    writer = Writer(path)
    if compression:
        writer.set_compression(Writer.CompressionFormat[compression.upper()])
    with writer:
        connections: dict[tuple[str, str], Any] = {}
        for record in records:
            key = (record.topic, record.msgtype)
            if key not in connections:
                connections[key] = writer.add_connection(record.topic, record.msgtype, typestore=typestore)
            message = _message(typestore, record.msgtype, record.fields)
            writer.write(connections[key], record.t_ns, typestore.serialize_ros1(message, record.msgtype))


def _write_rosbag2(
    path: Path, kind: str, records: Sequence[Record], compression: str | None, typestore: Any
) -> None:
    from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin, Writer

    plugin = StoragePlugin.MCAP if kind == "rosbag2-mcap" else StoragePlugin.SQLITE3
    writer = Writer(path, version=9, storage_plugin=plugin)
    if compression:
        writer.set_compression(CompressionMode[compression.upper()], CompressionFormat.ZSTD)
    with writer:
        connections: dict[tuple[str, str], Any] = {}
        for record in records:
            key = (record.topic, record.msgtype)
            if key not in connections:
                connections[key] = writer.add_connection(record.topic, record.msgtype, typestore=typestore)
            message = _message(typestore, record.msgtype, record.fields)
            writer.write(connections[key], record.t_ns, typestore.serialize_cdr(message, record.msgtype))


#: Message encoding per topic in the "mcap-mixed" kind (others: cdr).
MIXED = {"/uav/command": "protobuf", "/uav/attitude_setpoint": "json",
         "/uav/accel_command": "json", "/uav/mrft": "ros1"}


def _write_mcap(
    path: Path, kind: str, records: Sequence[Record], compression: str | None, typestore: Any
) -> None:
    from mcap.writer import CompressionType, Writer

    if path.exists():
        msg = f"{path} exists already"
        raise FileExistsError(msg)
    chunk_compression = CompressionType[(compression or "none").upper()]
    ros1_store = typestore_for("rosbag1")
    with path.open("xb") as stream:
        writer = Writer(stream, compression=chunk_compression)
        writer.start(profile="ros2" if kind == "mcap-ros2" else "", library="dnnmrft tests")
        channels: dict[str, tuple[int, str]] = {}
        protobuf: dict[str, Any] = {}
        for record in records:
            encoding = {
                "mcap-ros2": "cdr", "mcap-json": "json", "mcap-protobuf": "protobuf"
            }.get(kind) or MIXED.get(record.topic, "cdr")
            if record.topic not in channels:
                if encoding == "cdr":
                    text = typestore.generate_msgdef(record.msgtype, ros_version=2)[0]
                    schema = writer.register_schema(record.msgtype, "ros2msg", text.encode())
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
