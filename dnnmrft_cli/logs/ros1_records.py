"""The records of a ROS1 bag (format 2.0), read directly: connections, chunks, index data.

:class:`Ros1Bag` maps the bag into memory, reads the bag header (where the index is),
the connection and chunk info records at the end, and the index data records after each
chunk: ``(time, offset)`` of every message per connection, as numpy arrays. A chunk is
decompressed once (``none``, ``bz2``, ``lz4``) and its message data records are checked
against the index with numpy: the record header of each message is compared with that of
the first message of the same header length (same field names and order, ``op=2``,
its connection and time as indexed); a record that differs is read field by field (as
``rosbags`` does, skipping connection records in front of it).

Every length read from the bag is checked against the space that holds it, so a damaged
bag is a :class:`LogError`. A bag without an index (a recording cut off) is refused, as
``rosbags`` refuses it. Message order is ``rosbags``': by time, then chunk, then offset.
"""

from __future__ import annotations

import bz2
import struct
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dnnmrft_cli.logs.base import LogError, map_file
from dnnmrft_cli.logs.bulk_decode import Payloads, merged_messages

__all__ = ["MAGIC", "Connection", "Ros1Bag", "normalize_msgtype"]

MAGIC = b"#ROSBAG V2.0\n"
_U32 = struct.Struct("<I")
#: Longest message data record header compared in bulk [bytes] (writers make about 40).
_MAX_HEADER = 4096
_OP_MESSAGE, _OP_HEADER, _OP_INDEX, _OP_CHUNK, _OP_INFO, _OP_CONNECTION = 2, 3, 4, 5, 6, 7


@dataclass(frozen=True)
class Connection:
    """A connection record: id, topic, ROS2-style type name, definition text."""

    id: int
    topic: str
    msgtype: str
    msgdef: str


@dataclass
class _Chunk:
    pos: int
    compression: str
    size: int
    data_start: int
    data_size: int
    #: connection -> (times [ns], record offsets in the uncompressed chunk).
    index: dict[int, tuple[NDArray[np.int64], NDArray[np.int64]]] = field(default_factory=dict)


def normalize_msgtype(name: str) -> str:
    """``pkg/Type`` as ``pkg/msg/Type`` (the names ``rosbags`` gives ROS1 types)."""
    path = PurePosixPath(name)
    if path.parent.name not in {"msg", "action"}:
        path = path.parent / "msg" / path.name
    return str(path)


class Ros1Bag:
    """One ROS1 bag (see the module's docstring)."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.raw: NDArray[np.uint8] = map_file(path)
        self.size = int(self.raw.size)
        if self.raw[: len(MAGIC)].tobytes() != MAGIC:
            msg = "not a ROS1 bag (no '#ROSBAG V2.0' at its start)"
            raise LogError(msg)
        header, _, _ = self._record(len(MAGIC), "the bag header")
        if _u8(header, "op") != _OP_HEADER:
            msg = "the bag does not start with a bag header record"
            raise LogError(msg)
        index_pos = _u64(header, "index_pos")
        if index_pos == 0:
            msg = "the bag is not indexed (a recording cut off?); reindex it (rosbag reindex)"
            raise LogError(msg)
        if not len(MAGIC) < index_pos <= self.size:
            msg = f"the bag header points to an index at {index_pos}, outside the file"
            raise LogError(msg)
        self.connections: dict[int, Connection] = {}
        self.chunks: list[_Chunk] = []
        chunk_positions: list[int] = []
        pos = index_pos
        while pos < self.size:
            header, start, end = self._record(pos, f"the index record at {pos}")
            op = _u8(header, "op")
            if op == _OP_CONNECTION:
                self._connection(header, start, end)
            elif op == _OP_INFO:
                chunk_positions.append(_u64(header, "chunk_pos"))
            pos = end
        for chunk_pos in sorted(set(chunk_positions)):
            self.chunks.append(self._chunk(chunk_pos))
        self._totals()

    def close(self) -> None:
        """Release the mapping."""
        self.raw = np.empty(0, dtype=np.uint8)
        self.chunks = []

    # --- records -------------------------------------------------------------------------

    def _record(self, pos: int, what: str) -> tuple[dict[str, bytes], int, int]:
        """``(header fields, data start, record end)`` of the record at ``pos``."""
        raw = self.raw
        if pos + 4 > self.size:
            msg = f"{what} is truncated"
            raise LogError(msg)
        header_size = int(_U32.unpack_from(raw.data, pos)[0])
        if header_size > self.size - pos - 8:
            msg = f"{what} is truncated or corrupt (header of {header_size} bytes)"
            raise LogError(msg)
        header = _fields(raw.data, pos + 4, pos + 4 + header_size, what)
        data_pos = pos + 4 + header_size
        data_size = int(_U32.unpack_from(raw.data, data_pos)[0])
        if data_size > self.size - data_pos - 4:
            msg = f"{what} is truncated or corrupt (data of {data_size} bytes)"
            raise LogError(msg)
        return header, data_pos + 4, data_pos + 4 + data_size

    def _connection(self, header: dict[str, bytes], start: int, end: int) -> None:
        ident = _u32(header, "conn")
        body = _fields(self.raw.data, start, end, f"connection {ident}")
        try:
            topic = (body.get("topic") or header.get("topic") or b"").decode()
            msgtype = body["type"].decode()
            msgdef = body.get("message_definition", b"").decode()
        except (KeyError, UnicodeDecodeError) as err:
            msg = f"connection {ident} has no valid type or topic ({err})"
            raise LogError(msg) from None
        self.connections.setdefault(
            ident, Connection(ident, topic, normalize_msgtype(msgtype), msgdef)
        )

    def _chunk(self, pos: int) -> _Chunk:
        header, start, end = self._record(pos, f"the chunk at {pos}")
        if _u8(header, "op") != _OP_CHUNK:
            msg = f"no chunk record at offset {pos}"
            raise LogError(msg)
        compression = header.get("compression", b"").decode(errors="replace")
        chunk = _Chunk(pos, compression, _u32(header, "size"), start, end - start)
        if compression == "none" and chunk.size != chunk.data_size:
            msg = f"the chunk at {pos} claims {chunk.size} bytes for {chunk.data_size}"
            raise LogError(msg)
        at = end
        while at < self.size:
            index, data, after = self._record(at, f"the index data at {at}")
            if _u8(index, "op") != _OP_INDEX:
                break
            ident, count = _u32(index, "conn"), _u32(index, "count")
            if _u32(index, "ver") != 1 or count * 12 != after - data:
                msg = f"the index data at {at} does not match its count"
                raise LogError(msg)
            rows = self.raw[data:after].view("<u4").reshape(-1, 3).astype(np.int64)
            times = rows[:, 0] * 1_000_000_000 + rows[:, 1]
            old = chunk.index.get(ident)
            if old is not None:
                times, offsets = (
                    np.concatenate([old[0], times]),
                    np.concatenate([old[1], rows[:, 2]]),
                )
                chunk.index[ident] = (times, offsets)
            else:
                chunk.index[ident] = (times, rows[:, 2])
            at = after
        return chunk

    def _totals(self) -> None:
        self.counts: dict[int, int] = {}
        self.spans: dict[int, tuple[int, int]] = {}
        for chunk in self.chunks:
            for ident, (times, _) in chunk.index.items():
                if times.size == 0:
                    continue
                if ident not in self.connections:
                    msg = f"the index names connection {ident}, which the bag does not define"
                    raise LogError(msg)
                first, last = int(times.min()), int(times.max())
                if ident in self.spans:
                    first = min(first, self.spans[ident][0])
                    last = max(last, self.spans[ident][1])
                self.spans[ident] = (first, last)
                self.counts[ident] = self.counts.get(ident, 0) + int(times.size)
        stamps = [s for span in self.spans.values() for s in span]
        self.start, self.end = min(stamps, default=0), max(stamps, default=0)

    # --- messages ----------------------------------------------------------------------

    def chunk_data(self, chunk: _Chunk) -> NDArray[np.uint8]:
        """A chunk's records, decompressed (a view of the file when uncompressed)."""
        raw = self.raw[chunk.data_start : chunk.data_start + chunk.data_size]
        where = f"the chunk at {chunk.pos}"
        if chunk.compression == "none":
            return raw
        if chunk.compression == "bz2":
            try:
                out = bz2.BZ2Decompressor().decompress(raw.tobytes(), max_length=chunk.size + 1)
            except (OSError, ValueError) as err:
                msg = f"{where} does not decompress ({err})"
                raise LogError(msg) from None
        elif chunk.compression == "lz4":
            import lz4.frame  # type: ignore[import-untyped]

            try:
                out = lz4.frame.LZ4FrameDecompressor().decompress(
                    raw.tobytes(), max_length=chunk.size + 1
                )
            except RuntimeError as err:
                msg = f"{where} does not decompress ({err})"
                raise LogError(msg) from None
        else:
            msg = f"{where} has compression '{chunk.compression}' (none, bz2 or lz4)"
            raise LogError(msg)
        if len(out) != chunk.size:
            msg = f"{where} holds {len(out)} bytes, its record says {chunk.size}"
            raise LogError(msg)
        return np.frombuffer(out, dtype=np.uint8)

    def batches(
        self, idents: set[int]
    ) -> Iterator[tuple[int, dict[int, tuple[NDArray[np.int64], Payloads]]]]:
        """Per chunk: ``(chunk position, {connection: (times, payloads)})``."""
        for chunk in self.chunks:
            wanted = {i: v for i, v in chunk.index.items() if i in idents and v[0].size}
            if not wanted:
                continue
            data = self.chunk_data(chunk)
            where = f"the chunk at {chunk.pos}"
            out = {}
            for ident, (times, offsets) in wanted.items():
                out[ident] = (times, _payloads(data, ident, times, offsets, where))
            yield chunk.pos, out

    def messages(self, idents: set[int]) -> Iterator[tuple[int, int, memoryview]]:
        """``(connection, time, payload)`` of the connections' messages in time order."""
        return merged_messages(self.batches(idents))


def _fields(raw: Any, start: int, end: int, what: str) -> dict[str, bytes]:
    """The ``name=value`` fields of a record header in ``raw[start:end]``."""
    out: dict[str, bytes] = {}
    pos = start
    while pos < end:
        if pos + 4 > end:
            msg = f"{what} has a damaged header"
            raise LogError(msg)
        size = int(_U32.unpack_from(raw, pos)[0])
        if size > end - pos - 4:
            msg = f"{what} has a damaged header"
            raise LogError(msg)
        item = bytes(raw[pos + 4 : pos + 4 + size])
        name, sep, value = item.partition(b"=")
        if not sep:
            msg = f"{what} has a header field without '='"
            raise LogError(msg)
        out[name.decode(errors="replace")] = value
        pos += 4 + size
    return out


def _value(header: dict[str, bytes], name: str, size: int) -> int:
    value = header.get(name)
    if value is None or len(value) != size:
        msg = f"a record header lacks a valid '{name}' field"
        raise LogError(msg)
    return int.from_bytes(value, "little")


def _u8(header: dict[str, bytes], name: str) -> int:
    return _value(header, name, 1)


def _u32(header: dict[str, bytes], name: str) -> int:
    return _value(header, name, 4)


def _u64(header: dict[str, bytes], name: str) -> int:
    return _value(header, name, 8)


def _time(header: dict[str, bytes]) -> int:
    value = _u64(header, "time")
    return (value & 0xFFFFFFFF) * 1_000_000_000 + (value >> 32)


def _payloads(
    data: NDArray[np.uint8],
    ident: int,
    times: NDArray[np.int64],
    offsets: NDArray[np.int64],
    where: str,
) -> Payloads:
    """Payload positions of the indexed message data records (checked, see the module)."""
    size = int(data.size)
    starts = np.empty(offsets.size, dtype=np.int64)
    sizes = np.empty(offsets.size, dtype=np.int64)
    ok = np.zeros(offsets.size, dtype=bool)
    u32 = np.ndarray((max(size - 3, 0),), dtype="<u4", buffer=data, strides=(1,))
    inside = offsets + 8 <= size
    header_sizes = np.zeros(offsets.size, dtype=np.int64)
    header_sizes[inside] = u32[offsets[inside]]
    inside &= offsets + 8 + header_sizes <= size
    for header_size in np.unique(header_sizes[inside]).tolist():
        if header_size > _MAX_HEADER:
            continue  # not a header a writer makes: read field by field below
        group = np.flatnonzero(inside & (header_sizes == header_size))
        template = _template(data, int(offsets[group[0]]), int(header_size), where)
        if template is None:
            continue
        constant, conn_at, time_at = template
        heads = data[offsets[group, None] + 4 + np.arange(header_size)]
        good = np.all(heads[:, constant] == heads[0, constant], axis=1)
        good &= heads[:, conn_at : conn_at + 4].copy().view("<u4")[:, 0] == ident
        stamp = heads[:, time_at : time_at + 8].copy().view("<u4").astype(np.int64)
        good &= stamp[:, 0] * 1_000_000_000 + stamp[:, 1] == times[group]
        group = group[good]
        data_at = offsets[group] + 4 + header_size
        lengths = u32[data_at].astype(np.int64)
        fits = data_at + 4 + lengths <= size
        group, data_at, lengths = group[fits], data_at[fits], lengths[fits]
        starts[group], sizes[group], ok[group] = data_at + 4, lengths, True
    for i in np.flatnonzero(~ok).tolist():
        starts[i], sizes[i] = _slow(data, ident, int(times[i]), int(offsets[i]), where)
    return Payloads(data, starts, sizes)


def _template(
    data: NDArray[np.uint8], offset: int, header_size: int, where: str
) -> tuple[NDArray[np.intp], int, int] | None:
    """Which header bytes all messages share, and where conn and time are (``None``: other op)."""
    raw = data.data
    start, end = offset + 4, offset + 4 + header_size
    header = _fields(raw, start, end, where)
    if header.get("op") != b"\x02" or len(header.get("conn", b"")) != 4:
        return None
    if len(header.get("time", b"")) != 8:
        return None
    variable = np.zeros(header_size, dtype=bool)
    places = {}
    pos = start
    while pos < end:
        size = int(_U32.unpack_from(raw, pos)[0])
        name = bytes(raw[pos + 4 : pos + 4 + size]).partition(b"=")[0]
        value_at = pos + 4 + len(name) + 1 - start
        places[name] = value_at
        if name in {b"conn", b"time"}:
            variable[value_at : value_at + (4 if name == b"conn" else 8)] = True
        pos += 4 + size
    return np.flatnonzero(~variable), places[b"conn"], places[b"time"]


def _slow(
    data: NDArray[np.uint8], ident: int, t_ns: int, offset: int, where: str
) -> tuple[int, int]:
    """One message data record read field by field (connection records before it skipped)."""
    raw = data.data
    size = int(data.size)
    pos = offset
    while True:
        if pos + 4 > size:
            msg = f"{where}: the index points past the chunk's end"
            raise LogError(msg)
        header_size = int(_U32.unpack_from(raw, pos)[0])
        if header_size > size - pos - 8:
            msg = f"{where}: a record at {pos} runs past the chunk's end"
            raise LogError(msg)
        header = _fields(raw, pos + 4, pos + 4 + header_size, where)
        data_at = pos + 4 + header_size
        length = int(_U32.unpack_from(raw, data_at)[0])
        if length > size - data_at - 4:
            msg = f"{where}: a record at {pos} runs past the chunk's end"
            raise LogError(msg)
        if header.get("op") != bytes([_OP_CONNECTION]):
            break
        pos = data_at + 4 + length
    if header.get("op") != bytes([_OP_MESSAGE]):
        msg = f"{where}: the index points to a record that is not message data"
        raise LogError(msg)
    if _u32(header, "conn") != ident or _time(header) != t_ns:
        msg = f"{where}: a message record does not match the index (connection or time)"
        raise LogError(msg)
    return data_at + 4, length
