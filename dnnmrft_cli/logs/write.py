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

Output is atomic: the log is written into a staging folder next to the target and then
renamed onto it (:mod:`dnnmrft_cli.logs.replace`); nothing is left behind on failure,
and a full disk is one :class:`LogError` naming the file. :func:`write_messages` is the
layer below, for already built message objects (the tests write other layouts with it).

The jobs live in their own modules, and their public names are importable from here:
:mod:`~dnnmrft_cli.logs.stream` (:class:`Stream`, :data:`START_NS`,
:func:`quaternion_from_euler`), :mod:`~dnnmrft_cli.logs.layout` (:data:`TOPICS`,
:func:`topic_columns`, :func:`flight_messages`), :mod:`~dnnmrft_cli.logs.messages`
(:class:`Message`, :func:`message_objects`, :func:`typestore_for`,
:func:`ros2_schema`), :mod:`~dnnmrft_cli.logs.writers` (one writer a format) and
:mod:`~dnnmrft_cli.logs.replace` (:func:`check_target`, the atomic replace).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from dnnmrft_cli.logs import writers
from dnnmrft_cli.logs.base import LogError
from dnnmrft_cli.logs.layout import (
    MARKER_TOPIC,
    POSE,
    STRING,
    TOPICS,
    VECTOR,
    WRENCH,
    check_streams,
    flight_messages,
    topic_columns,
)
from dnnmrft_cli.logs.messages import (
    ROS_VERSION,
    Message,
    message_objects,
    ros2_schema,
    typestore_for,
)
from dnnmrft_cli.logs.replace import check_target, replacing
from dnnmrft_cli.logs.stream import LOOP_NAMES, START_NS, Stream, quaternion_from_euler

if TYPE_CHECKING:
    from rosbags.typesys.store import Typestore

__all__ = [
    "FORMATS",
    "LOOP_NAMES",
    "MARKER_TOPIC",
    "POSE",
    "START_NS",
    "STRING",
    "TOPICS",
    "VECTOR",
    "WRENCH",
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
        Also for streams that put a channel or a topic into two streams, or hold nothing.

    """
    if fmt not in FORMATS:
        msg = f"unknown log format '{fmt}'; expected one of {', '.join(FORMATS)}"
        raise LogError(msg)
    target = Path(path)
    check_streams(streams)
    if not any(stream.t.size for stream in streams):
        msg = "nothing to write: the streams have no samples"
        raise LogError(msg)
    check_target(target, overwrite=overwrite)
    if fmt == "csv":
        with replacing(target, overwrite=overwrite) as temporary:
            writers.write_csv(temporary, streams)
        return target
    typestore = typestore_for(fmt)
    messages = flight_messages(streams, typestore, start_ns=start_ns)
    if not messages:
        msg = "nothing to write: the streams have no channel of a dnnmrft topic"
        raise LogError(msg)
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
    if fmt not in ROS_VERSION:
        msg = f"write_messages writes {', '.join(ROS_VERSION)}, not '{fmt}'"
        raise LogError(msg)
    target = Path(path)
    check_target(target, overwrite=overwrite)
    store = typestore if typestore is not None else typestore_for(fmt)
    with replacing(target, overwrite=overwrite) as temporary:
        if fmt == "bag":
            writers.write_bag(temporary, messages, store, compression)
        elif fmt == "mcap":
            writers.write_mcap(temporary, messages, store, compression)
        else:
            writers.write_rosbag2(temporary, fmt, messages, store, compression)
    return target
