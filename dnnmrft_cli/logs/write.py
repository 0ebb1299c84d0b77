"""Writing flight logs in the ``dnnmrft`` profile's layout: ROS bags, MCAP and CSV.

:func:`write_flight` takes canonical channels (``x``, ``roll``, ``u_roll``, ``mrft``, ...)
in one or more :class:`Stream` objects, each sampled on its own time base, and writes
them as what a ROS rig running the ``dnnmrft`` layout would record
(``dnnmrft_cli/logs/profiles/dnnmrft.toml``):

- ``/uav/pose``, ``geometry_msgs/msg/PoseStamped``: x, y, z and roll, pitch, yaw;
- ``/uav/reference``, ``geometry_msgs/msg/PoseStamped``: x_ref, y_ref, z_ref;
- ``/uav/attitude_setpoint``, ``geometry_msgs/msg/Vector3Stamped``: roll_ref, pitch_ref,
  yaw_ref;
- ``/uav/command``, ``geometry_msgs/msg/WrenchStamped``: u_thrust (``force.z``), u_roll,
  u_pitch, u_yaw (``torque``);
- ``/uav/accel_command``, ``geometry_msgs/msg/Vector3Stamped``: a_x, a_y, a_z;
- ``/uav/mrft``, ``std_msgs/msg/String``: mrft, as the loop's name.

A topic is written when its stream has at least one of its channels; its other fields are
0. Roll, pitch and yaw become the pose's orientation quaternion (ZYX, the inverse of the
readers' ``quaternion_roll``/``pitch``/``yaw``); ``yaw_ref`` also sets the orientation of
``/uav/reference`` (when they are in one stream). Every sample is one message per topic,
with the header stamp equal to the log time (frame ``map``; ``base_link`` for the command;
ROS1 headers count ``seq`` from 0). The ``mrft`` marker (loop codes of
:data:`~dnnmrft_cli.loops.MARKER_CODES`, 0 for none) is a message at the stream's
first sample and then only where the code changes, holding the loop's name (``""`` for
none), as a rig publishes it.

Formats (:data:`FORMATS`):

- ``bag``: a ROS1 bag (``rosbags.rosbag1``, Noetic types; connection records carry the
  message definitions);
- ``ros2-mcap``, ``ros2-sqlite3``: a ROS2 bag directory (``rosbags.rosbag2``, Humble
  types, bag version 9) with that storage plugin;
- ``mcap``: one plain MCAP file, profile ``ros2``, ``ros2msg`` schemas and CDR messages
  (what ``ros2 bag record -s mcap`` stores inside its directory, readable by any MCAP ROS2
  decoder);
- ``csv``: one CSV file, column ``t`` [s] and one column per channel (see
  :func:`write_flight` for streams on different time bases).

Output is atomic: the log is written into a temporary folder next to the target and then
renamed onto it; nothing is left behind on failure. :func:`write_messages` is the layer
below, for already built message objects (the tests write other layouts with it).
"""

from __future__ import annotations

import contextlib
import shutil
import tempfile
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dnnmrft_cli import __version__
from dnnmrft_cli.logs.base import LogError, error_text
from dnnmrft_cli.logs.profiles import CANONICAL_CHANNELS
from dnnmrft_cli.loops import MARKER_CODES

if TYPE_CHECKING:
    from rosbags.typesys.store import Typestore

__all__ = [
    "FORMATS",
    "MARKER_TOPIC",
    "START_NS",
    "TOPICS",
    "Message",
    "Stream",
    "check_target",
    "flight_messages",
    "message_objects",
    "quaternion_from_euler",
    "ros2_schema",
    "topic_columns",
    "typestore_for",
    "write_flight",
    "write_messages",
]

FORMATS = ("bag", "ros2-mcap", "ros2-sqlite3", "mcap", "csv")
#: Default log time of the first sample [ns since the epoch] (2023-11-14 22:13:20 UTC).
START_NS = 1_700_000_000_000_000_000

POSE, VECTOR = "geometry_msgs/msg/PoseStamped", "geometry_msgs/msg/Vector3Stamped"
WRENCH, STRING = "geometry_msgs/msg/WrenchStamped", "std_msgs/msg/String"
ORIENTATION = "pose.orientation"
MARKER_TOPIC = "/uav/mrft"
#: topic -> (message type, {channel: field path}); ``pose.orientation`` takes the Euler
#: angles as a quaternion.
TOPICS: dict[str, tuple[str, dict[str, str]]] = {
    "/uav/pose": (
        POSE,
        {
            "x": "pose.position.x",
            "y": "pose.position.y",
            "z": "pose.position.z",
            "roll": ORIENTATION,
            "pitch": ORIENTATION,
            "yaw": ORIENTATION,
        },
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
        {
            "u_thrust": "wrench.force.z",
            "u_roll": "wrench.torque.x",
            "u_pitch": "wrench.torque.y",
            "u_yaw": "wrench.torque.z",
        },
    ),
    "/uav/accel_command": (VECTOR, {"a_x": "vector.x", "a_y": "vector.y", "a_z": "vector.z"}),
}
#: topic -> channels of (roll, pitch, yaw) of its orientation (``None``: 0).
EULER: dict[str, tuple[str | None, str | None, str | None]] = {
    "/uav/pose": ("roll", "pitch", "yaw"),
    "/uav/reference": (None, None, "yaw_ref"),
}
#: Header frames (the others: ``map``, the ENU world frame).
FRAMES = {"/uav/command": "base_link"}
LOOP_NAMES = {0: "", **{code: name for name, code in MARKER_CODES.items()}}
_ROS = {"bag": "ros1", "ros2-mcap": "ros2", "ros2-sqlite3": "ros2", "mcap": "ros2"}
_DTYPES = {"byte": "uint8", "char": "uint8"}
_SCALARS = (str, bytes, bool, int, float, np.generic)


class Message(NamedTuple):
    """One message to write: topic, type name, log time [ns] and the message object."""

    topic: str
    msgtype: str
    t_ns: int
    data: Any


@dataclass(frozen=True, eq=False)
class Stream:
    """Canonical channels sampled on one time base.

    Parameters
    ----------
    t : NDArray[float64]
        Sample times [s], strictly increasing (by 1 ns at least); ``t = 0`` is logged at
        ``start_ns``.
    channels : Mapping[str, NDArray[float64]]
        Canonical channel name -> values at ``t``. ``mrft`` holds loop codes (integers
        0 to 6, as floats or ints). The arrays are copied (read-only).

    Raises
    ------
    ValueError
        For an unknown channel name, a shape that is not ``t``'s, times that are not finite
        and strictly increasing, or a marker value that is not a loop code.

    """

    t: NDArray[np.float64]
    channels: Mapping[str, NDArray[np.float64]]

    def __post_init__(self) -> None:
        t = _frozen(self.t)
        if t.ndim != 1:
            msg = f"t must be one-dimensional, not of shape {t.shape}"
            raise ValueError(msg)
        if not np.all(np.isfinite(t)) or np.any(np.diff(_nanoseconds(t)) <= 0):
            msg = "t must be finite and strictly increasing (by 1 ns at least)"
            raise ValueError(msg)
        unknown = sorted(set(self.channels) - set(CANONICAL_CHANNELS))
        if unknown:
            msg = f"not canonical channels: {', '.join(unknown)}"
            raise ValueError(msg)
        channels = {name: _frozen(values) for name, values in self.channels.items()}
        for name, values in channels.items():
            if values.shape != t.shape:
                msg = f"channel {name} has shape {values.shape}, t has {t.shape}"
                raise ValueError(msg)
        marker = channels.get("mrft")
        codes = np.arange(len(LOOP_NAMES))
        if marker is not None and not np.all(np.isin(marker, codes)):
            bad = np.unique(marker[~np.isin(marker, codes)])[:3].tolist()
            msg = f"mrft holds loop codes 0 to {codes[-1]} (MARKER_CODES), not {bad}"
            raise ValueError(msg)
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "channels", channels)


def _frozen(values: ArrayLike) -> NDArray[np.float64]:
    array = np.array(values, dtype=np.float64)
    array.flags.writeable = False
    return array


def _nanoseconds(t: NDArray[np.float64]) -> NDArray[np.int64]:
    return np.round(t * 1e9).astype(np.int64)


def quaternion_from_euler(
    roll: ArrayLike, pitch: ArrayLike, yaw: ArrayLike
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """The quaternion of the ZYX (yaw, then pitch, then roll) rotation, elementwise.

    Parameters
    ----------
    roll, pitch, yaw : ArrayLike
        Euler angles [rad] (numbers or arrays that broadcast together).

    Returns
    -------
    tuple of NDArray[float64]
        ``(x, y, z, w)``, a unit quaternion; the readers' ``quaternion_roll``,
        ``quaternion_pitch`` and ``quaternion_yaw`` give the angles back for pitch in
        ``(-pi/2, pi/2)`` and roll, yaw in ``(-pi, pi]`` (to ~1e-16 / cos(pitch): roll and
        yaw are lost at gimbal lock).

    """
    half = [np.asarray(angle, dtype=np.float64) / 2 for angle in (roll, pitch, yaw)]
    (cr, cp, cy), (sr, sp, sy) = (np.cos(a) for a in half), (np.sin(a) for a in half)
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


def topic_columns(
    stream: Stream, *, start_ns: int = START_NS
) -> dict[str, tuple[str, NDArray[np.int64], dict[str, Any]]]:
    """The dnnmrft topics of one stream, as columns of field values.

    Parameters
    ----------
    stream : Stream
        The channels; a topic is included when the stream has one of its channels (the
        marker: ``mrft``).
    start_ns : int
        Log time of ``t = 0`` [ns].

    Returns
    -------
    dict
        topic -> ``(message type, log times [ns], columns)``. ``columns`` is the ROS2
        field tree of the messages (``{"header": {"stamp": {"sec": ...}}, "pose": ...}``)
        whose leaves are arrays with one value per message, or one value for all; see
        :func:`message_objects`. Header stamps are the log times.

    """
    t_ns = start_ns + _nanoseconds(stream.t)
    values = stream.channels
    out: dict[str, tuple[str, NDArray[np.int64], dict[str, Any]]] = {}
    for topic, (msgtype, fields) in TOPICS.items():
        if not any(name in values for name in fields):
            continue
        columns = _header(topic, t_ns)
        for name, path in fields.items():
            if path != ORIENTATION:
                _set(columns, path, values.get(name, 0.0))
        if topic in EULER:
            angles = [values.get(name, 0.0) if name else 0.0 for name in EULER[topic]]
            quaternion = quaternion_from_euler(*angles)
            _set(columns, ORIENTATION, dict(zip("xyzw", quaternion, strict=True)))
        out[topic] = (msgtype, t_ns, columns)
    if "mrft" in values:
        codes = values["mrft"].astype(np.int64)
        changes = np.flatnonzero(np.diff(codes, prepend=-1))
        columns = {"data": [LOOP_NAMES[code] for code in codes[changes].tolist()]}
        out[MARKER_TOPIC] = (STRING, t_ns[changes], columns)
    return out


def _header(topic: str, t_ns: NDArray[np.int64]) -> dict[str, Any]:
    sec, nanosec = np.divmod(t_ns, 10**9)
    stamp = {"sec": sec, "nanosec": nanosec}
    return {"header": {"stamp": stamp, "frame_id": FRAMES.get(topic, "map")}}


def message_objects(
    typestore: Typestore, typename: str, columns: Mapping[str, Any], count: int
) -> list[Any]:
    """``count`` message objects of ``typename`` from columns of field values.

    Parameters
    ----------
    typestore : Typestore
        The ``rosbags`` type store the messages belong to.
    typename : str
        The message type (``geometry_msgs/msg/PoseStamped``).
    columns : Mapping[str, Any]
        Nested field tree. A leaf of a number or string field is one value for every
        message or a sequence (array) of ``count`` values. A leaf of an array or sequence
        field is a sequence of ``count`` per-message values: array-likes for fields of
        numbers or strings, lists of column trees for one message each for fields of
        messages. Fields not given are 0, ``False``, empty or zero-filled.
    count : int
        Number of messages.

    Returns
    -------
    list
        The message objects, built once each (no per-message work beyond the type's
        constructors).

    Raises
    ------
    ValueError
        For a field the type lacks or a column of the wrong length.

    """
    from rosbags.interfaces import Nodetype

    _, fields = typestore.fielddefs[typename]
    unknown = sorted(set(columns) - {name for name, _ in fields})
    if unknown:
        msg = f"{typename} has no field {', '.join(unknown)}"
        raise ValueError(msg)
    values: list[list[Any]] = []
    for name, (kind, rest) in fields:
        given = columns.get(name)
        if kind == Nodetype.NAME:
            assert isinstance(rest, str)  # noqa: S101 - narrows the type
            values.append(message_objects(typestore, rest, given or {}, count))
        elif kind == Nodetype.BASE:
            values.append(_column(given, str(rest[0]), count, name))
        else:
            values.append(_array_column(typestore, given, rest, count, name))
    cls: Callable[..., Any] = typestore.types[typename]
    if not values:
        return [cls() for _ in range(count)]
    return [cls(*row) for row in zip(*values, strict=True)]


def _column(given: Any, base: str, count: int, name: str) -> list[Any]:
    if given is None:
        default: Any = {"string": "", "bool": False, "float32": 0.0, "float64": 0.0}.get(base, 0)
        return [default] * count
    if isinstance(given, np.ndarray) and given.ndim == 0:
        given = given.item()
    if isinstance(given, _SCALARS):
        value = given.item() if isinstance(given, np.generic) else given
        return [value] * count
    column = given.tolist() if isinstance(given, np.ndarray) else list(given)
    if len(column) != count:
        msg = f"field {name}: {len(column)} values for {count} messages"
        raise ValueError(msg)
    return column


def _array_column(typestore: Typestore, given: Any, rest: Any, count: int, name: str) -> list[Any]:
    from rosbags.interfaces import Nodetype

    (kind, sub), size = rest
    items: list[Any] = [None] * count if given is None else list(given)
    if len(items) != count:
        msg = f"field {name}: {len(items)} values for {count} messages"
        raise ValueError(msg)
    if kind == Nodetype.BASE and sub[0] != "string":
        dtype = np.dtype(_DTYPES.get(sub[0], sub[0]))
        return [np.zeros(size, dtype) if v is None else np.asarray(v, dtype) for v in items]
    if kind == Nodetype.BASE:
        return [[""] * size if v is None else list(v) for v in items]
    return [
        [message_objects(typestore, sub, tree, 1)[0] for tree in (v or [{}] * size)] for v in items
    ]


def typestore_for(fmt: str) -> Typestore:
    """The (shared) type store a format is written with: ROS1 Noetic for ``bag``, else Humble.

    Register nothing into it; build a store of your own for other types.
    """
    from dnnmrft_cli.logs.rosbag import default_typestore

    return default_typestore(_ROS.get(fmt, "ros2"), {})


def flight_messages(
    streams: Sequence[Stream], typestore: Typestore, *, start_ns: int = START_NS
) -> list[Message]:
    """Every message of the streams in log-time order (ties: in :data:`TOPICS`' order).

    Parameters
    ----------
    streams : Sequence[Stream]
        The channels; see :func:`write_flight`.
    typestore : Typestore
        The store the message objects are built from (ROS1 headers get ``seq`` numbers).
    start_ns : int
        Log time of ``t = 0`` [ns].

    Returns
    -------
    list[Message]
        The messages, sorted by log time.

    """
    header = {name for name, _ in typestore.fielddefs["std_msgs/msg/Header"][1]}
    labels: list[tuple[str, str]] = []
    stamps: list[NDArray[np.int64]] = [np.empty(0, dtype=np.int64)]
    objects: list[Any] = []
    for stream in _checked(streams):
        for topic, (msgtype, t_ns, columns) in topic_columns(stream, start_ns=start_ns).items():
            if "seq" in header and "header" in columns:
                columns["header"]["seq"] = np.arange(t_ns.size)
            objects.extend(message_objects(typestore, msgtype, columns, t_ns.size))
            labels.extend([(topic, msgtype)] * t_ns.size)
            stamps.append(t_ns)
    every = np.concatenate(stamps)
    times = every.tolist()
    out = []
    for i in np.argsort(every, kind="stable").tolist():
        topic, msgtype = labels[i]
        out.append(Message(topic, msgtype, times[i], objects[i]))
    return out


def _checked(streams: Sequence[Stream]) -> Sequence[Stream]:
    """``streams``, or :class:`ValueError` where a channel or a topic is split between two."""
    owner: dict[str, int] = {}
    for index, stream in enumerate(streams):
        for name in stream.channels:
            topic = next((t for t, (_, f) in TOPICS.items() if name in f), MARKER_TOPIC)
            for key in (name, topic):
                if owner.setdefault(key, index) != index:
                    msg = f"{key} is in two streams ({owner[key]} and {index}); give it one"
                    raise ValueError(msg)
    return streams


def write_flight(
    path: Path | str,
    fmt: str,
    streams: Sequence[Stream],
    *,
    start_ns: int = START_NS,
    overwrite: bool = False,
) -> Path:
    """Write canonical channels as a ``fmt`` log in the dnnmrft layout.

    Parameters
    ----------
    path : Path or str
        The file to write (a directory for ``ros2-*``). Its folder must exist.
    fmt : str
        One of :data:`FORMATS`.
    streams : Sequence[Stream]
        The channels, each stream on its own time base (say pose and command at 500 Hz,
        the reference at 100 Hz). A channel, and the channels of one topic, belong to one
        stream. The CSV reader needs every row filled, so ``csv`` writes one row per
        sample of the stream with the most samples and holds the other streams' channels
        (zero-order hold: the last sample at or before the row, the first sample before
        that); streams on one time base are written as they are.
    start_ns : int
        Log time of ``t = 0`` [ns since the epoch] (not used by ``csv``, whose ``t`` is
        the streams' time).
    overwrite : bool
        Replace an existing file or ROS2 bag at ``path`` (once the new log is complete).

    Returns
    -------
    Path
        ``path``, the log to open.

    Raises
    ------
    LogError
        For an unknown format, a ``path`` that exists (without ``overwrite``) or that is a
        directory other than a ROS2 bag, a missing folder, or a failed write. Nothing is
        left at ``path`` or beside it then.
    ValueError
        For streams that put a channel or a topic into two streams, or hold nothing.

    """
    if fmt not in FORMATS:
        msg = f"unknown log format '{fmt}'; expected one of {', '.join(FORMATS)}"
        raise LogError(msg)
    target = Path(path)
    _checked(streams)
    if not any(stream.t.size for stream in streams):
        msg = "nothing to write: the streams have no samples"
        raise ValueError(msg)
    check_target(target, overwrite=overwrite)
    if fmt == "csv":
        with _replacing(target, overwrite=overwrite) as temporary:
            _write_csv(temporary, streams)
        return target
    typestore = typestore_for(fmt)
    messages = flight_messages(streams, typestore, start_ns=start_ns)
    if not messages:
        msg = "nothing to write: the streams have no channel of a dnnmrft topic"
        raise ValueError(msg)
    return write_messages(target, fmt, messages, typestore=typestore, overwrite=overwrite)


def write_messages(
    path: Path | str,
    fmt: str,
    messages: Iterable[Message],
    *,
    typestore: Typestore | None = None,
    compression: str | None = None,
    overwrite: bool = False,
) -> Path:
    """Write message objects, in the order given, as a ROS format of :data:`FORMATS`.

    Parameters
    ----------
    path : Path or str
        The file to write (a directory for ``ros2-*``).
    fmt : str
        ``bag``, ``ros2-mcap``, ``ros2-sqlite3`` or ``mcap``.
    messages : Iterable[Message]
        The messages (objects of ``typestore``'s types); one connection (channel) per
        topic and type, in order of appearance.
    typestore : Typestore, optional
        The store that serialises them and gives the definitions (default:
        :func:`typestore_for`).
    compression : str, optional
        Passed to the library (default: none): ``bz2`` or ``lz4`` for ``bag``; ``file``,
        ``message`` or ``storage`` (zstd) for ``ros2-*``; ``zstd`` or ``lz4`` chunks for
        ``mcap``.
    overwrite : bool
        Replace an existing file or ROS2 bag.

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    LogError
        As :func:`write_flight`.

    """
    if fmt not in _ROS:
        msg = f"write_messages writes {', '.join(_ROS)}, not '{fmt}'"
        raise LogError(msg)
    target = Path(path)
    check_target(target, overwrite=overwrite)
    store = typestore if typestore is not None else typestore_for(fmt)
    with _replacing(target, overwrite=overwrite) as temporary:
        if fmt == "bag":
            _write_bag(temporary, messages, store, compression)
        elif fmt == "mcap":
            _write_mcap(temporary, messages, store, compression)
        else:
            _write_rosbag2(temporary, fmt, messages, store, compression)
    return target


def _write_bag(
    path: Path, messages: Iterable[Message], typestore: Typestore, compression: str | None
) -> None:
    from rosbags.rosbag1 import Writer

    writer = Writer(path)
    if compression:
        writer.set_compression(Writer.CompressionFormat[compression.upper()])
    _write_with(writer, messages, typestore, typestore.serialize_ros1)


def _write_rosbag2(
    path: Path,
    fmt: str,
    messages: Iterable[Message],
    typestore: Typestore,
    compression: str | None,
) -> None:
    from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin, Writer

    plugin = StoragePlugin.MCAP if fmt == "ros2-mcap" else StoragePlugin.SQLITE3
    writer = Writer(path, version=9, storage_plugin=plugin)
    if compression:
        writer.set_compression(CompressionMode[compression.upper()], CompressionFormat.ZSTD)
    _write_with(writer, messages, typestore, typestore.serialize_cdr)


def _write_with(
    writer: Any,
    messages: Iterable[Message],
    typestore: Typestore,
    serialize: Callable[[Any, str], memoryview],
) -> None:
    """Open a ``rosbags`` writer, add one connection per topic and type, write, close."""
    with writer:
        connections: dict[tuple[str, str], Any] = {}
        for topic, msgtype, t_ns, data in messages:
            connection = connections.get((topic, msgtype))
            if connection is None:
                connection = writer.add_connection(topic, msgtype, typestore=typestore)
                connections[topic, msgtype] = connection
            writer.write(connection, t_ns, serialize(data, msgtype))


def ros2_schema(writer: Any, typestore: Typestore, msgtype: str) -> int:
    """Register ``msgtype``'s ``ros2msg`` schema (with its dependencies) on an MCAP writer."""
    text = typestore.generate_msgdef(msgtype, ros_version=2)[0]
    schema: int = writer.register_schema(msgtype, "ros2msg", text.encode())
    return schema


def _write_mcap(
    path: Path, messages: Iterable[Message], typestore: Typestore, compression: str | None
) -> None:
    from mcap.writer import CompressionType, Writer

    serialize = typestore.serialize_cdr
    with path.open("xb") as stream:
        writer: Any = Writer(stream, compression=CompressionType[(compression or "none").upper()])
        writer.start(profile="ros2", library=f"dnnmrft {__version__}")
        channels: dict[tuple[str, str], list[int]] = {}
        for topic, msgtype, t_ns, data in messages:
            channel = channels.get((topic, msgtype))
            if channel is None:
                schema = ros2_schema(writer, typestore, msgtype)
                channel = channels[topic, msgtype] = [
                    writer.register_channel(topic, "cdr", schema),
                    0,
                ]
            writer.add_message(channel[0], t_ns, bytes(serialize(data, msgtype)), t_ns, channel[1])
            channel[1] += 1
        writer.finish()


def _write_csv(path: Path, streams: Sequence[Stream]) -> None:
    """Columns ``t`` and the channels (:data:`CANONICAL_CHANNELS` order) on one time base."""
    base = max(streams, key=lambda stream: stream.t.size)
    held: dict[str, NDArray[np.float64]] = {}
    for stream in streams:
        if stream.t.size == 0:
            continue
        if np.array_equal(stream.t, base.t):
            held.update(stream.channels)
            continue
        index = np.clip(np.searchsorted(stream.t, base.t, side="right") - 1, 0, None)
        held.update({name: values[index] for name, values in stream.channels.items()})
    names = [name for name in CANONICAL_CHANNELS if name in held]
    cells = [list(map(repr, base.t.tolist()))]
    for name in names:
        if name == "mrft":
            cells.append([LOOP_NAMES[code] for code in held[name].astype(np.int64).tolist()])
        else:
            cells.append(list(map(repr, held[name].tolist())))
    with path.open("x", encoding="utf-8", newline="\n") as handle:
        handle.write(",".join(["t", *names]) + "\n")
        handle.writelines(",".join(row) + "\n" for row in zip(*cells, strict=True))


def check_target(path: Path, *, overwrite: bool) -> None:
    """:class:`LogError` where ``path`` cannot be written (or replaced).

    Only a regular file or a ROS2 bag folder is ever replaced, and only with
    ``overwrite``; a folder that is not a bag, a device or a pipe never is.
    """
    if not path.name:
        msg = "the output needs a file name"
        raise LogError(msg)
    if not path.parent.is_dir():
        msg = f"cannot write {path}: the folder {path.parent} does not exist"
        raise LogError(msg)
    if not (path.exists() or path.is_symlink()):
        return
    is_bag = path.is_dir() and not path.is_symlink() and (path / "metadata.yaml").is_file()
    if path.is_dir() and not is_bag:
        msg = f"{path} is a folder but not a ROS2 bag; choose another output"
        raise LogError(msg)
    if not (is_bag or path.is_file()):
        msg = f"{path} is not a regular file; choose another output"
        raise LogError(msg)
    if not overwrite:
        msg = f"{path} exists already; use --force to replace it"
        raise LogError(msg)


@contextlib.contextmanager
def _replacing(path: Path, *, overwrite: bool) -> Iterator[Path]:
    """A temporary path beside ``path`` to write; renamed onto ``path`` when the block ends.

    The temporary folder (``.NAME.*.tmp`` in ``path``'s folder) is removed in any case;
    an :class:`OSError` becomes a :class:`LogError`.
    """
    try:
        staging = Path(tempfile.mkdtemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent))
    except OSError as err:
        msg = f"cannot write {path}: {error_text(err)}"
        raise LogError(msg) from err
    try:
        new = staging / path.name
        yield new
        check_target(path, overwrite=overwrite)  # again: something may have appeared
        _install(new, path, staging)
    except OSError as err:
        msg = f"cannot write {path}: {error_text(err)}"
        raise LogError(msg) from err
    finally:
        shutil.rmtree(staging, ignore_errors=True)


def _install(new: Path, path: Path, staging: Path) -> None:
    """Rename ``new`` onto ``path``; an old directory (or a file for a directory) goes aside."""
    exists = path.exists() or path.is_symlink()
    if exists and (new.is_dir() or (path.is_dir() and not path.is_symlink())):
        old = staging / ".replaced"
        path.replace(old)
        try:
            new.replace(path)
        except OSError:
            old.replace(path)
            raise
        return
    new.replace(path)
