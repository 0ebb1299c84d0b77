"""ROS logs read with the package's own record readers and bulk decoder.

:class:`NativeLog` holds one ROS1 bag (:class:`~dnnmrft_cli.logs.ros1_records.Ros1Bag`),
the sqlite3 databases of a ROS2 bag (:class:`~dnnmrft_cli.logs.sqlite_records.SqliteFile`),
or one or more MCAP files with ROS2 CDR messages
(:class:`~dnnmrft_cli.logs.mcap_records.McapFile`: a plain ``.mcap`` file, or the
storage files of a ROS2 bag), the type store of their message definitions, and per
topic its connections, message count and first and last time. :meth:`NativeLog.series`
decodes fields of every message of a topic at once
(:func:`~dnnmrft_cli.logs.bulk_decode.decode_fields`); :meth:`NativeLog.messages`
streams raw payloads in ``rosbags``' order (time, then file, chunk and offset).
"""

from __future__ import annotations

import heapq
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from dnnmrft_cli.logs.base import LogError
from dnnmrft_cli.logs.bulk_decode import decode_fields
from dnnmrft_cli.logs.mcap_records import McapFile
from dnnmrft_cli.logs.ros1_records import Ros1Bag
from dnnmrft_cli.logs.sqlite_records import SqliteFile

Records = Ros1Bag | McapFile | SqliteFile

if TYPE_CHECKING:
    from rosbags.typesys.store import Typestore

__all__ = ["NativeLog", "Wire"]

#: Schema encodings of ROS2 definitions in MCAP files, as ``types_from_definition`` names them.
ROS2_SCHEMAS = {"ros2msg": "msg", "ros2idl": "idl", "omgidl": "idl"}


@dataclass(frozen=True)
class Wire:
    """One connection (ROS1) or channel (MCAP): which file, its id, topic and type."""

    file: int
    ident: int
    topic: str
    msgtype: str


class NativeLog:
    """A ROS1 bag, ROS2 sqlite3 or MCAP files, read by the package (see the module's docstring)."""

    def __init__(self, files: list[Records], typestore: Typestore, *, ros1: bool) -> None:
        self.files = files
        self.typestore = typestore
        self.ros1 = ros1
        self.wires: list[Wire] = []
        self.counts: dict[str, int] = {}
        self.spans: dict[str, tuple[int, int]] = {}
        for number, log in enumerate(files):
            for ident, topic, msgtype in _channels(log):
                self.wires.append(Wire(number, ident, topic, msgtype))
                count = log.counts.get(ident, 0)
                self.counts[topic] = self.counts.get(topic, 0) + count
                if count and ident in log.spans:
                    first, last = log.spans[ident]
                    if topic in self.spans:
                        first, last = (
                            min(first, self.spans[topic][0]),
                            max(last, self.spans[topic][1]),
                        )
                    self.spans[topic] = (first, last)

    @classmethod
    def ros1_bag(cls, path: Path, typestore: Typestore) -> NativeLog:
        """A ROS1 bag; its definitions are registered into ``typestore`` (an empty store)."""
        from dnnmrft_cli.logs.ros_types import types_from_definition

        bag = Ros1Bag(path)
        types: dict[str, Any] = {}
        parsed: set[tuple[str, str]] = set()
        for connection in bag.connections.values():
            key = (connection.msgtype, connection.msgdef)
            if connection.msgdef and key not in parsed:  # topics of one type: parsed once
                parsed.add(key)
                types.update(types_from_definition("msg", connection.msgdef, connection.msgtype))
        _register(typestore, types)
        return cls([bag], typestore, ros1=True)

    @classmethod
    def sqlite_files(cls, paths: list[Path], typestore: Typestore) -> NativeLog:
        """rosbag2 sqlite3 databases (their types: ``typestore``, completed by the caller)."""
        files: list[Records] = []
        try:
            files.extend(SqliteFile(path) for path in paths)
        except LogError:
            for log in files:
                log.close()
            raise
        return cls(files, typestore, ros1=False)

    @classmethod
    def mcap_files(cls, paths: list[Path], typestore: Typestore) -> NativeLog:
        """MCAP files of ROS2 CDR channels; their schemas are registered into ``typestore``."""
        from dnnmrft_cli.logs.ros_types import types_from_definition

        files: list[Records] = []
        types: dict[str, Any] = {}
        parsed: set[tuple[str, str, bytes]] = set()
        try:
            for path in paths:
                mcap = McapFile(path)
                files.append(mcap)
                for schema in mcap.schemas.values():
                    key = (schema.name, schema.encoding, schema.data)
                    if schema.encoding in ROS2_SCHEMAS and schema.name and key not in parsed:
                        parsed.add(key)
                        text = schema.data.decode("utf-8", errors="replace")
                        types.update(
                            types_from_definition(ROS2_SCHEMAS[schema.encoding], text, schema.name)
                        )
        except LogError:
            for log in files:
                log.close()
            raise
        _register(typestore, types)
        return cls(files, typestore, ros1=False)

    def close(self) -> None:
        """Release the files."""
        for log in self.files:
            log.close()

    def topic_types(self) -> dict[str, set[str]]:
        """Topic -> its message types."""
        out: dict[str, set[str]] = {}
        for wire in self.wires:
            out.setdefault(wire.topic, set()).add(wire.msgtype)
        return out

    def messages(self, topics: set[str] | None) -> Iterator[tuple[Wire, int, memoryview]]:
        """``(wire, time, payload)`` in ``rosbags``' order."""
        streams = []
        for number, log in enumerate(self.files):
            wires = {
                w.ident: w
                for w in self.wires
                if w.file == number and (topics is None or w.topic in topics)
            }
            if wires:
                streams.append(
                    ((t, number, ident, raw) for ident, t, raw in log.messages(set(wires)))
                )
        by_key = {(w.file, w.ident): w for w in self.wires}
        for t, number, ident, raw in heapq.merge(*streams, key=lambda row: (row[0], row[1])):
            yield by_key[number, ident], t, raw

    def series(
        self, requests: dict[str, list[str]]
    ) -> dict[str, tuple[NDArray[np.int64], dict[str, NDArray[np.float64] | list[str]]] | None]:
        """Per topic: times and the values of its paths for every message, in log order.

        One pass over the chunks for all topics. ``None`` for a topic whose type (or
        several types) cannot be decoded in bulk
        (:class:`~dnnmrft_cli.logs.bulk_decode.Unsupported`): the caller streams it.
        """
        from dnnmrft_cli.logs.bulk_decode import Unsupported

        wires = {(w.file, w.ident): w for w in self.wires if w.topic in requests}
        types: dict[str, set[str]] = {}
        for wire in wires.values():
            types.setdefault(wire.topic, set()).add(wire.msgtype)
        skipped = {topic for topic in requests if len(types.get(topic, ())) != 1}
        parts: dict[str, list[tuple[NDArray[np.int64], NDArray[np.int64], dict[str, Any]]]] = {}
        for number, log in enumerate(self.files):
            idents = {ident for (file, ident), w in wires.items() if file == number}
            for order, batch in log.batches(idents):
                for ident, (stamps, payloads) in batch.items():
                    wire = wires[number, ident]
                    if wire.topic in skipped:
                        continue
                    try:
                        values = decode_fields(
                            self.typestore, wire.msgtype, payloads, requests[wire.topic],
                            ros1=self.ros1,
                        )  # fmt: skip
                    except Unsupported:
                        skipped.add(wire.topic)
                        continue
                    except LogError as err:
                        msg = f"topic {wire.topic}: {err}"
                        raise LogError(msg) from None
                    key = np.stack(
                        [np.full(stamps.size, number), np.full(stamps.size, order), payloads.starts]
                    )
                    parts.setdefault(wire.topic, []).append((stamps, key, values))
        return {
            topic: None if topic in skipped else _in_order(parts.get(topic, []), paths)
            for topic, paths in requests.items()
        }


def _in_order(
    parts: list[tuple[NDArray[np.int64], NDArray[np.int64], dict[str, Any]]], paths: list[str]
) -> tuple[NDArray[np.int64], dict[str, NDArray[np.float64] | list[str]]]:
    """Decoded batches joined and sorted as ``rosbags`` orders them (time, file, chunk, offset)."""
    if not parts:
        return np.empty(0, dtype=np.int64), {path: np.empty(0) for path in paths}
    stamps = np.concatenate([part[0] for part in parts])
    key = np.concatenate([part[1] for part in parts], axis=1)
    rank = np.lexsort((key[2], key[1], key[0], stamps))
    out: dict[str, NDArray[np.float64] | list[str]] = {}
    for path in paths:
        columns = [part[2][path] for part in parts]
        if isinstance(columns[0], list):
            every = [value for column in columns for value in column]
            out[path] = [every[i] for i in rank.tolist()]
        else:
            out[path] = np.concatenate(columns)[rank]
    return stamps[rank], out


def _channels(log: Records) -> list[tuple[int, str, str]]:
    """``(id, topic, message type)`` of a file's connections, channels or topics."""
    if isinstance(log, Ros1Bag):
        return [(c.id, c.topic, c.msgtype) for c in log.connections.values()]
    if isinstance(log, SqliteFile):
        return [(ident, topic, msgtype) for ident, (topic, msgtype) in log.topics.items()]
    out = []
    for channel in log.channels.values():
        schema = log.schemas.get(channel.schema_id)
        if channel.message_encoding != "cdr" or schema is None:
            msg = f"channel {channel.topic} is not ROS2 CDR with a schema"
            raise LogError(msg)
        out.append((channel.id, channel.topic, schema.name))
    return out


def _register(typestore: Typestore, types: dict[str, Any]) -> None:
    from rosbags.typesys import TypesysError

    new = {name: value for name, value in types.items() if name not in typestore.fielddefs}
    try:
        typestore.register(new)
    except TypesysError as err:
        msg = f"bad message definitions in the log ({' '.join(str(err).split())})"
        raise LogError(msg) from None
