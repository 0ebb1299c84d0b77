"""One writer a format: ROS1 bag, ROS2 bag (MCAP or sqlite3 storage), MCAP, CSV.

Each writes a new file (or bag folder) at a path that does not exist yet; the atomic
replace around them is :mod:`dnnmrft_cli.logs.replace`.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from dnnmrft_cli.logs.messages import Message, ros2_schema
from dnnmrft_cli.logs.profiles import CANONICAL_CHANNELS
from dnnmrft_cli.logs.stream import LOOP_NAMES, Stream
from dnnmrft_cli.version import __version__

if TYPE_CHECKING:
    from rosbags.typesys.store import Typestore

__all__ = ["write_bag", "write_csv", "write_mcap", "write_rosbag2"]


def write_bag(
    path: Path, messages: Iterable[Message], typestore: Typestore, compression: str | None
) -> None:
    """A ROS1 bag (``rosbags.rosbag1``; ``bz2`` or ``lz4`` compression)."""
    from rosbags.rosbag1 import Writer

    writer = Writer(path)
    if compression:
        writer.set_compression(Writer.CompressionFormat[compression.upper()])
    _write_with(writer, messages, typestore, typestore.serialize_ros1)


def write_rosbag2(
    path: Path,
    fmt: str,
    messages: Iterable[Message],
    typestore: Typestore,
    compression: str | None,
) -> None:
    """A ROS2 bag folder, bag version 9, MCAP or sqlite3 storage (zstd compression)."""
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


def write_mcap(
    path: Path, messages: Iterable[Message], typestore: Typestore, compression: str | None
) -> None:
    """One plain MCAP file: profile ``ros2``, ``ros2msg`` schemas, CDR messages."""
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


def write_csv(path: Path, streams: Sequence[Stream]) -> None:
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
