"""The ``dnnmrft`` profile's ROS layout: which topic and field holds each channel.

:func:`topic_columns` turns one :class:`~dnnmrft_cli.logs.stream.Stream` into the
topics' field columns, :func:`flight_messages` turns streams into the messages of a
flight in log-time order.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from dnnmrft_cli.logs.base import LogError
from dnnmrft_cli.logs.messages import Message, message_objects
from dnnmrft_cli.logs.stream import LOOP_NAMES, START_NS, Stream, nanoseconds, quaternion_from_euler

if TYPE_CHECKING:
    from rosbags.typesys.store import Typestore

__all__ = [
    "EULER",
    "FRAMES",
    "MARKER_TOPIC",
    "POSE",
    "STRING",
    "TOPICS",
    "VECTOR",
    "WRENCH",
    "check_streams",
    "flight_messages",
    "topic_columns",
]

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
    t_ns = start_ns + nanoseconds(stream.t)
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
    for stream in check_streams(streams):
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


def check_streams(streams: Sequence[Stream]) -> Sequence[Stream]:
    """``streams``, or :class:`LogError` where a channel or a topic is split between two."""
    owner: dict[str, int] = {}
    for index, stream in enumerate(streams):
        for name in stream.channels:
            topic = next((t for t, (_, f) in TOPICS.items() if name in f), MARKER_TOPIC)
            for key in (name, topic):
                if owner.setdefault(key, index) != index:
                    msg = f"{key} is in two streams ({owner[key]} and {index}); give it one"
                    raise LogError(msg)
    return streams
