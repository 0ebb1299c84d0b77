"""The records of an MCAP file, read directly: schemas, channels, chunks and messages.

:class:`McapFile` maps the file into memory and reads its summary (schemas, channels,
chunk indexes, statistics) when the file has one, else scans the data section once.
Messages are found without a record-by-record walk where the chunk indexes point to
message index records: ``(log_time, offset)`` pairs per channel and chunk, checked
against the records they point to with numpy (opcode ``0x05``, channel id, log time,
length within the chunk). A chunk without them, or whose index does not match, is
walked record by record. Each chunk is decompressed once (``zstd``, ``lz4``) and its
CRC checked when the file gives one.

Every length read from the file is checked against the space that holds it (the file,
the record, the chunk), so a damaged file is a :class:`LogError`, never a read past the
end or an allocation the file does not justify.

Message order is ``rosbags``': by log time, then by the chunk's place in the file, then
by the record's place in the chunk.
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dnnmrft_cli.logs.base import LogError, map_file
from dnnmrft_cli.logs.bulk_decode import Payloads, merged_messages

__all__ = ["MAGIC", "Channel", "Chunk", "McapFile", "Schema"]

MAGIC = b"\x89MCAP0\r\n"
#: Largest decompressed chunk accepted [bytes].
MAX_CHUNK = 1 << 31
_MESSAGE, _CHUNK, _MESSAGE_INDEX, _CHUNK_INDEX = 0x05, 0x06, 0x07, 0x08
_HEADER, _FOOTER, _SCHEMA, _CHANNEL, _STATISTICS, _DATA_END = 0x01, 0x02, 0x03, 0x04, 0x0B, 0x0F
_U16, _U32, _U64 = struct.Struct("<H"), struct.Struct("<I"), struct.Struct("<Q")
_RECORD = struct.Struct("<BQ")
#: Message record: opcode, length, channel id, sequence, log time, publish time (31 bytes).
_MESSAGE_HEAD = 31


@dataclass(frozen=True)
class Schema:
    """A schema record."""

    id: int
    name: str
    encoding: str
    data: bytes


@dataclass(frozen=True)
class Channel:
    """A channel record."""

    id: int
    schema_id: int
    topic: str
    message_encoding: str


@dataclass
class Chunk:
    """Where a chunk's records are, and (once known) its messages per channel."""

    offset: int  # of the chunk record in the file
    start_time: int
    end_time: int
    compression: str
    data_start: int  # of the (compressed) records in the file
    data_size: int
    size: int  # uncompressed
    crc: int
    index_offsets: dict[int, int] = field(default_factory=dict)
    #: channel -> (log times, record offsets in the uncompressed records).
    found: dict[int, tuple[NDArray[np.int64], NDArray[np.int64]]] | None = None


class _Cursor:
    """Reads little-endian fields of one record, inside ``[pos, end)`` only."""

    def __init__(self, raw: Any, pos: int, end: int, what: str) -> None:
        self.raw = raw.data if isinstance(raw, np.ndarray) else raw
        self.pos, self.end, self.what = pos, end, what

    def take(self, size: int) -> int:
        if size < 0 or self.pos + size > self.end:
            msg = f"{self.what} is truncated or corrupt"
            raise LogError(msg)
        start = self.pos
        self.pos += size
        return start

    def u16(self) -> int:
        return int(_U16.unpack_from(self.raw, self.take(2))[0])

    def u32(self) -> int:
        return int(_U32.unpack_from(self.raw, self.take(4))[0])

    def u64(self) -> int:
        return int(_U64.unpack_from(self.raw, self.take(8))[0])

    def blob(self, size: int) -> bytes:
        start = self.take(size)
        return bytes(self.raw[start : start + size])

    def text(self) -> str:
        try:
            return self.blob(self.u32()).decode()
        except UnicodeDecodeError:
            msg = f"{self.what} holds a string that is not UTF-8"
            raise LogError(msg) from None


def _schema(cur: _Cursor) -> Schema:
    return Schema(cur.u16(), cur.text(), cur.text(), cur.blob(cur.u32()))


def _channel(cur: _Cursor) -> Channel:
    ident, schema, topic, encoding = cur.u16(), cur.u16(), cur.text(), cur.text()
    cur.take(cur.u32())  # metadata
    return Channel(ident, schema, topic, encoding)


class McapFile:
    """One MCAP file (see the module's docstring). Use :meth:`close` when done."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.raw: NDArray[np.uint8] = map_file(path)
        self.size = int(self.raw.size)
        self.profile = ""
        self.schemas: dict[int, Schema] = {}
        self.channels: dict[int, Channel] = {}
        self.chunks: list[Chunk] = []
        self.counts: dict[int, int] = {}
        self.spans: dict[int, tuple[int, int]] = {}
        #: Messages outside chunks: channel -> (log times, record offsets in the file).
        self.loose: dict[int, tuple[NDArray[np.int64], NDArray[np.int64]]] = {}
        if self.size < 2 * len(MAGIC) or self.raw[: len(MAGIC)].tobytes() != MAGIC:
            msg = "not an MCAP file (no magic at its start)"
            raise LogError(msg)
        self._read_header()
        self._stat_total: int | None = None
        indexed = self._read_summary()
        if indexed:
            self._totals()
        if not indexed or self._stat_total not in {None, sum(self.counts.values())}:
            self.chunks, self.loose = [], {}  # messages outside the chunk indexes: scan
            self._scan()
            self._totals()

    def close(self) -> None:
        """Release the mapping."""
        self.raw = np.empty(0, dtype=np.uint8)
        self.chunks = []

    # --- opening ---------------------------------------------------------------------

    def _record(self, pos: int, limit: int, what: str) -> tuple[int, int, int]:
        """``(opcode, content start, content end)`` of the record at ``pos`` (before ``limit``)."""
        if pos + 9 > limit:
            msg = f"{what} is truncated"
            raise LogError(msg)
        opcode, length = _RECORD.unpack_from(self.raw.data, pos)
        if length > limit - pos - 9:
            msg = f"{what}: a record at offset {pos} runs past the end of the file"
            raise LogError(msg)
        return opcode, pos + 9, pos + 9 + length

    def _read_header(self) -> None:
        opcode, start, end = self._record(len(MAGIC), self.size, "the header")
        if opcode != _HEADER:
            msg = "the file does not start with a header record"
            raise LogError(msg)
        self.profile = _Cursor(self.raw, start, end, "the header").text()
        self.data_start = end

    def _read_summary(self) -> bool:
        """Read the summary section; False when there is none (or no usable footer)."""
        footer = self.size - len(MAGIC) - 29
        if footer < self.data_start or self.raw[self.size - len(MAGIC) :].tobytes() != MAGIC:
            return False
        opcode, start, end = self._record(footer, self.size - len(MAGIC), "the footer")
        if opcode != _FOOTER or end - start < 16:
            return False
        summary = int(_U64.unpack_from(self.raw.data, start)[0])
        if summary == 0:
            return False
        if not self.data_start <= summary <= footer:
            msg = f"the footer points to a summary at {summary}, outside the file"
            raise LogError(msg)
        pos = summary
        while pos < footer:
            opcode, start, end = self._record(pos, footer, "the summary")
            cur = _Cursor(self.raw, start, end, "a summary record")
            if opcode == _SCHEMA:
                schema = _schema(cur)
                self.schemas[schema.id] = schema
            elif opcode == _CHANNEL:
                channel = _channel(cur)
                self.channels[channel.id] = channel
            elif opcode == _CHUNK_INDEX:
                self.chunks.append(self._chunk_index(cur))
            elif opcode == _STATISTICS:
                self._stat_total = cur.u64()
            pos = end
        self.chunks.sort(key=lambda chunk: chunk.offset)
        return True

    def _chunk_index(self, cur: _Cursor) -> Chunk:
        start_time, end_time, offset, length = cur.u64(), cur.u64(), cur.u64(), cur.u64()
        offsets = {}
        for _ in range(cur.u32() // 10):
            ident = cur.u16()
            offsets[ident] = cur.u64()
        cur.u64()  # message index length
        compression = cur.text()
        if not self.data_start <= offset <= self.size - length:
            msg = f"a chunk index points to a chunk at {offset}, outside the file"
            raise LogError(msg)
        chunk = self._chunk(offset, offset + length)
        if chunk.compression != compression:
            msg = f"the chunk at {offset} does not match its index"
            raise LogError(msg)
        chunk.start_time, chunk.end_time = start_time, end_time
        chunk.index_offsets = offsets
        return chunk

    def _chunk(self, offset: int, limit: int) -> Chunk:
        opcode, start, end = self._record(offset, max(limit, offset), f"the chunk at {offset}")
        if opcode != _CHUNK:
            msg = f"no chunk record at offset {offset}"
            raise LogError(msg)
        cur = _Cursor(self.raw, start, end, f"the chunk at {offset}")
        start_time, end_time, size, crc = cur.u64(), cur.u64(), cur.u64(), cur.u32()
        compression = cur.text()
        data_size = cur.u64()
        data_start = cur.take(data_size)
        if size > MAX_CHUNK or (compression == "" and size != data_size):
            msg = f"the chunk at {offset} claims {size} bytes uncompressed"
            raise LogError(msg)
        return Chunk(offset, start_time, end_time, compression, data_start, data_size, size, crc)

    def _scan(self) -> None:
        """No summary: walk the data section (top-level records and inside every chunk)."""
        pos, limit = self.data_start, self.size
        loose: dict[int, tuple[list[int], list[int]]] = {}
        while pos < limit:
            if pos + 9 > limit:
                msg = f"the file is truncated (it ends inside a record at offset {pos})"
                raise LogError(msg)
            opcode, length = _RECORD.unpack_from(self.raw.data, pos)
            if opcode == _FOOTER or (opcode == _DATA_END and length == 4):
                break
            if length > limit - pos - 9:
                msg = f"the file is truncated (the record at offset {pos} runs past its end)"
                raise LogError(msg)
            start, end = pos + 9, pos + 9 + length
            cur = _Cursor(self.raw, start, end, f"the record at {pos}")
            if opcode == _SCHEMA:
                schema = _schema(cur)
                self.schemas.setdefault(schema.id, schema)
            elif opcode == _CHANNEL:
                channel = _channel(cur)
                self.channels.setdefault(channel.id, channel)
            elif opcode == _MESSAGE and length >= 22:
                ident, t_ns = cur.u16(), _U64.unpack_from(self.raw.data, start + 6)[0]
                times, offsets = loose.setdefault(ident, ([], []))
                times.append(int(t_ns))
                offsets.append(pos)
            elif opcode == _CHUNK:
                chunk = self._chunk(pos, end)
                data = self.chunk_data(chunk)
                chunk.found = self._walk(data, f"the chunk at {pos}", self.schemas, self.channels)
                if chunk.found:
                    chunk.start_time = min(int(t[0].min()) for t in chunk.found.values())
                    chunk.end_time = max(int(t[0].max()) for t in chunk.found.values())
                self.chunks.append(chunk)
            pos = end
        self.loose = {
            ident: (_log_times(np.asarray(t, dtype=np.uint64)), np.asarray(o, dtype=np.int64))
            for ident, (t, o) in loose.items()
        }

    def _walk(
        self,
        data: NDArray[np.uint8],
        what: str,
        schemas: dict[int, Schema] | None = None,
        channels: dict[int, Channel] | None = None,
    ) -> dict[int, tuple[NDArray[np.int64], NDArray[np.int64]]]:
        """Every message record of a chunk's records, one record at a time."""
        found: dict[int, tuple[list[int], list[int]]] = {}
        pos, size = 0, int(data.size)
        raw = data.data
        while pos < size:
            if pos + 9 > size:
                msg = f"{what} ends inside a record"
                raise LogError(msg)
            opcode, length = _RECORD.unpack_from(raw, pos)
            if length > size - pos - 9:
                msg = f"{what}: a record runs past the end of the chunk"
                raise LogError(msg)
            if opcode == _MESSAGE:
                if length < 22:
                    msg = f"{what}: a message record of {length} bytes"
                    raise LogError(msg)
                ident = _U16.unpack_from(raw, pos + 9)[0]
                times, offsets = found.setdefault(ident, ([], []))
                times.append(_U64.unpack_from(raw, pos + 15)[0])
                offsets.append(pos)
            elif opcode == _SCHEMA and schemas is not None:
                schema = _schema(_Cursor(raw, pos + 9, pos + 9 + length, what))
                schemas.setdefault(schema.id, schema)
            elif opcode == _CHANNEL and channels is not None:
                channel = _channel(_Cursor(raw, pos + 9, pos + 9 + length, what))
                channels.setdefault(channel.id, channel)
            pos += 9 + length
        return {
            ident: (_log_times(np.asarray(t, dtype=np.uint64)), np.asarray(o, dtype=np.int64))
            for ident, (t, o) in found.items()
        }

    def _totals(self) -> None:
        """Message counts and first/last log times per channel (exact, from the indexes)."""
        spans: dict[int, tuple[int, int]] = {}
        counts: dict[int, int] = {}

        def add(ident: int, times: NDArray[np.int64]) -> None:
            if times.size == 0:
                return
            first, last = int(times.min()), int(times.max())
            if ident in spans:
                first, last = min(first, spans[ident][0]), max(last, spans[ident][1])
            spans[ident] = (first, last)
            counts[ident] = counts.get(ident, 0) + int(times.size)

        for ident, (times, _) in self.loose.items():
            add(ident, times)
        for chunk in self.chunks:
            if chunk.found is None and not chunk.index_offsets:
                chunk.found = self._walk(self.chunk_data(chunk), f"the chunk at {chunk.offset}")
            if chunk.found is not None:
                for ident, (times, _) in chunk.found.items():
                    add(ident, times)
            else:
                for ident in chunk.index_offsets:
                    add(ident, self._index_times(chunk, ident))
        self.spans, self.counts = spans, counts
        stamps = [s for span in spans.values() for s in span]
        self.start = min(stamps, default=0)
        self.end = max(stamps, default=0)

    def _index_pairs(self, chunk: Chunk, ident: int) -> NDArray[np.uint64]:
        offset = chunk.index_offsets[ident]
        opcode, start, end = self._record(offset, self.size, f"the message index at {offset}")
        cur = _Cursor(self.raw, start, end, f"the message index at {offset}")
        if opcode != _MESSAGE_INDEX or cur.u16() != ident:
            msg = f"no message index of channel {ident} at offset {offset}"
            raise LogError(msg)
        size = cur.u32()
        begin = cur.take(size)
        pairs = self.raw[begin : begin + size - size % 16].view("<u8")
        return np.asarray(pairs).reshape(-1, 2)

    def _index_times(self, chunk: Chunk, ident: int) -> NDArray[np.int64]:
        return _log_times(self._index_pairs(chunk, ident)[:, 0])

    # --- messages ----------------------------------------------------------------------

    def chunk_data(self, chunk: Chunk) -> NDArray[np.uint8]:
        """The chunk's records, decompressed (a view of the file when uncompressed)."""
        compressed = self.raw[chunk.data_start : chunk.data_start + chunk.data_size]
        where = f"the chunk at {chunk.offset}"
        if chunk.compression == "":
            data = compressed
        else:
            data = np.frombuffer(_decompress(chunk, compressed.tobytes(), where), dtype=np.uint8)
        if data.size != chunk.size:
            msg = f"{where} holds {data.size} bytes, its record says {chunk.size}"
            raise LogError(msg)
        if chunk.crc and zlib.crc32(data.data) != chunk.crc:
            msg = f"{where} fails its CRC check"
            raise LogError(msg)
        return data

    def _messages_of(
        self, chunk: Chunk, data: NDArray[np.uint8], idents: set[int]
    ) -> dict[int, tuple[NDArray[np.int64], NDArray[np.int64]]]:
        """Log times and record offsets of the channels' messages in one chunk."""
        if chunk.found is None and chunk.index_offsets:
            found: dict[int, tuple[NDArray[np.int64], NDArray[np.int64]]] | None = {}
            for ident in idents & set(chunk.index_offsets):
                pairs = self._index_pairs(chunk, ident)
                times = _log_times(pairs[:, 0])
                if pairs.size and int(pairs[:, 1].max()) >= data.size:
                    found = None
                    break
                offsets = pairs[:, 1].astype(np.int64)
                if not _indexed_ok(data, ident, times, offsets):
                    found = None
                    break
                found[ident] = (times, offsets)  # type: ignore[index]
            if found is not None:
                return found
        if chunk.found is None:
            chunk.found = self._walk(data, f"the chunk at {chunk.offset}")
        return {i: v for i, v in chunk.found.items() if i in idents}

    def batches(
        self, idents: set[int]
    ) -> Iterator[tuple[int, dict[int, tuple[NDArray[np.int64], Payloads]]]]:
        """Per chunk (and once for messages outside chunks): ``(order, {channel: (t, payloads)})``.

        ``order`` is the chunk's file offset (its place in the order of messages).
        """
        loose = {i: v for i, v in self.loose.items() if i in idents}
        if loose:
            yield 0, {i: (t, _payloads(self.raw, o)) for i, (t, o) in loose.items()}
        for chunk in self.chunks:
            if chunk.index_offsets and not idents & set(chunk.index_offsets):
                continue
            if chunk.found is not None and not idents & set(chunk.found):
                continue
            data = self.chunk_data(chunk)
            found = self._messages_of(chunk, data, idents)
            if found:
                yield chunk.offset, {i: (t, _payloads(data, o)) for i, (t, o) in found.items()}

    def messages(self, idents: set[int]) -> Iterator[tuple[int, int, memoryview]]:
        """``(channel, log time, payload)`` of the channels' messages in log-time order."""
        return merged_messages(self.batches(idents))


def _log_times(values: NDArray[np.uint64]) -> NDArray[np.int64]:
    """Log times as int64 (:class:`LogError` for one past 2**63 ns, year 2262)."""
    if values.size and int(values.max()) >= 1 << 63:
        msg = f"a message has log time {int(values.max())} ns, past 2**63 (the file is corrupt)"
        raise LogError(msg)
    return values.astype(np.int64)


def _decompress(chunk: Chunk, compressed: bytes, where: str) -> bytes:
    """A chunk's records from its compressed bytes (at most ``chunk.size`` bytes)."""
    if chunk.compression == "zstd":
        import zstandard

        try:
            out = zstandard.ZstdDecompressor().decompress(compressed, max_output_size=chunk.size)
        except zstandard.ZstdError as err:
            msg = f"{where} does not decompress ({err})"
            raise LogError(msg) from None
        return bytes(out)
    if chunk.compression == "lz4":
        import lz4.frame  # type: ignore[import-untyped]

        try:
            return bytes(
                lz4.frame.LZ4FrameDecompressor().decompress(compressed, max_length=chunk.size + 1)
            )
        except RuntimeError as err:
            msg = f"{where} does not decompress ({err})"
            raise LogError(msg) from None
    msg = f"{where} has compression '{chunk.compression}' (zstd, lz4 or none)"
    raise LogError(msg)


def _payloads(data: NDArray[np.uint8], offsets: NDArray[np.int64]) -> Payloads:
    """Payload positions of message records at ``offsets`` (checked against ``data``)."""
    if offsets.size == 0:
        return Payloads(data, offsets, offsets)
    view = np.ndarray((max(data.size - 8, 0),), dtype="<u8", buffer=data, offset=1, strides=(1,))
    if np.any(offsets + _MESSAGE_HEAD > data.size):
        msg = "a message record runs past the end of its chunk"
        raise LogError(msg)
    lengths = view[offsets].astype(np.int64)
    if np.any(lengths < 22) or np.any(offsets + 9 + lengths > data.size):
        msg = "a message record has a length that does not fit its chunk"
        raise LogError(msg)
    return Payloads(data, offsets + _MESSAGE_HEAD, lengths - 22)


def _indexed_ok(
    data: NDArray[np.uint8], ident: int, times: NDArray[np.int64], offsets: NDArray[np.int64]
) -> bool:
    """Whether message index entries point to message records of ``ident`` at ``times``."""
    if offsets.size == 0:
        return True
    if offsets.min() < 0 or int(offsets.max()) + _MESSAGE_HEAD > data.size:
        return False
    if np.any(data[offsets] != _MESSAGE):
        return False
    channel = np.ndarray((data.size - 1,), dtype="<u2", buffer=data, strides=(1,))[offsets + 9]
    if np.any(channel != ident):
        return False
    stamp = np.ndarray((data.size - 7,), dtype="<u8", buffer=data, strides=(1,))[offsets + 15]
    return bool(np.all(stamp.astype(np.int64) == times))
