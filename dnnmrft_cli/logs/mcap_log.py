"""Plain ``.mcap`` files: ROS2 (CDR), ROS1, JSON and protobuf channels, mixed freely.

A file with the ``ros2`` profile whose channels are all CDR with ROS2 schemas is read by
:class:`~dnnmrft_cli.logs.rosbag.RosbagReader` (the package's own record reader and bulk
decoding, many times faster than the generic path). Any other file is read with the
``mcap`` package, and each channel is decoded by its message encoding:

- ``cdr`` (schema ``ros2msg``, ``ros2idl`` or ``omgidl``) and ``ros1`` (schema
  ``ros1msg``): ``rosbags`` message objects, types from the schemas, completed from
  ``--msg-dir`` and the default type store as for bags;
- ``json``: ``json.loads``, so messages are dicts (``pose.position.x`` reads keys);
- ``protobuf``: message objects from ``mcap_protobuf``'s decoder (fields are attributes).

Timestamps are the MCAP ``log_time`` [ns]. A file without a summary section (a recording
that was cut off) is scanned once on opening; a truncated file that the ``mcap`` reader
cannot parse is a :class:`LogError`.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from dnnmrft_cli.logs.base import LogError, LogReader, MissingDefinitionError, Source, TopicInfo
from dnnmrft_cli.logs.ros_types import (
    MISSING_HINT,
    check_options,
    missing_definition,
    one_line,
    reason,
    register_missing,
    type_has_field,
    types_from_definition,
)
from dnnmrft_cli.logs.rosbag import (
    RosbagReader,
    mcap_index_spans,
)

if TYPE_CHECKING:
    from mcap.reader import McapReader as LibReader
    from mcap.records import Channel, Schema
    from mcap.summary import Summary
    from rosbags.typesys.store import Typestore

__all__ = ["McapReader"]

MAGIC = b"\x89MCAP0\r\n"
#: Schema encodings rosbags reads, and how.
ROS_SCHEMAS = {"ros2msg": "msg", "ros2idl": "idl", "omgidl": "idl", "ros1msg": "msg"}
ENCODINGS = ("cdr", "ros1", "json", "protobuf")


@dataclass
class _Index:
    """Topics, counts and time spans of an MCAP file."""

    schemas: dict[int, Schema]
    channels: dict[int, Channel]
    counts: dict[int, int]
    spans: dict[int, tuple[int, int]]
    start: int
    end: int


@dataclass
class McapReader(LogReader):
    """A plain MCAP file (see the module's docstring for the encodings).

    Options: ``msg_dir`` and ``typestore`` as for :class:`RosbagReader`.
    """

    format: ClassVar[str] = "mcap"
    _delegate: RosbagReader | None = field(default=None, init=False, repr=False)
    _stream: IO[bytes] | None = field(default=None, init=False, repr=False)
    _reader: LibReader | None = field(default=None, init=False, repr=False)
    _index: _Index | None = field(default=None, init=False, repr=False)
    _stores: dict[str, Typestore] = field(default_factory=dict, init=False, repr=False)

    @property
    def delegated(self) -> bool:
        """True when the file is read by :class:`RosbagReader` (ROS2 CDR channels only)."""
        return self._delegate is not None

    def open(self) -> None:
        """Read the header and summary; hand ROS2-only files to :class:`RosbagReader`."""
        from mcap.reader import make_reader

        if self._index is not None or self._delegate is not None:
            return
        check_options(self.options)
        if _ros2_only(self.path):
            delegate = RosbagReader(self.path, {**self.options, "format": "mcap"})
            delegate.open()
            self._delegate = delegate
            return
        try:
            stream = self.path.open("rb")
        except OSError as err:
            msg = f"cannot read {self.path}: {one_line(err.strerror or err)}"
            raise LogError(msg) from None
        try:
            reader = make_reader(stream)
            index = _read_index(reader, self.path)
        except LogError:
            stream.close()
            raise
        except Exception as err:  # noqa: BLE001 - corrupt input can raise anything from the parser
            stream.close()
            raise self._error(err) from None
        self._stream, self._reader, self._index = stream, reader, index

    def _error(self, err: BaseException) -> LogError:
        what = "cannot read the MCAP file (truncated or corrupt?)"
        return LogError(f"{self.path}: {what}: {reason(err)}")

    def close(self) -> None:
        """Close the file."""
        delegate, self._delegate = self._delegate, None
        stream, self._stream = self._stream, None
        self._reader, self._index = None, None
        self._stores.clear()
        if delegate is not None:
            delegate.close()
        if stream is not None:
            stream.close()

    def _require(self) -> _Index:
        if self._index is None:
            msg = f"{self.path}: the reader is not open"
            raise LogError(msg)
        return self._index

    def topics(self) -> list[TopicInfo]:
        """Every topic with its schema name (or encoding), count and mean rate."""
        if self._delegate is not None:
            return self._delegate.topics()
        index = self._require()
        grouped: dict[str, list[int]] = {}
        for channel in index.channels.values():
            grouped.setdefault(channel.topic, []).append(channel.id)
        out = []
        for topic, ids in sorted(grouped.items()):
            types = sorted({self._type_name(index.channels[i]) for i in ids})
            count = sum(index.counts.get(i, 0) for i in ids)
            spans = [index.spans[i] for i in ids if i in index.spans]
            first = min((s[0] for s in spans), default=index.start)
            last = max((s[1] for s in spans), default=index.end)
            rate = (count - 1) / ((last - first) * 1e-9) if count > 1 and last > first else 0.0
            out.append(TopicInfo(topic, ",".join(types), count, rate))
        return out

    def _type_name(self, channel: Channel) -> str:
        schema = self._require().schemas.get(channel.schema_id)
        return schema.name if schema is not None and schema.name else channel.message_encoding

    def has_field(self, topic: str, path: str) -> bool | None:
        """Whether ``topic`` has ``path``: known for ROS (CDR, ROS1) channels, else ``None``."""
        if self._delegate is not None:
            return self._delegate.has_field(topic, path)
        index = self._require()
        channels = [c for c in index.channels.values() if c.topic == topic]
        if not channels:
            return False
        answers: set[bool | None] = set()
        for channel in channels:
            schema = index.schemas.get(channel.schema_id)
            if channel.message_encoding not in {"cdr", "ros1"} or schema is None:
                return None
            ros = "ros1" if channel.message_encoding == "ros1" else "ros2"
            try:
                typestore = self._typestore(ros)
            except LogError:
                return None
            answers.add(type_has_field(typestore, schema.name, path))
        return answers.pop() if len(answers) == 1 else None

    def start_ns(self) -> int:
        """``log_time`` of the first message [ns]."""
        if self._delegate is not None:
            return self._delegate.start_ns()
        return self._require().start

    def duration_s(self) -> float:
        """Time from the first to the last message [s]."""
        if self._delegate is not None:
            return self._delegate.duration_s()
        index = self._require()
        return (index.end - index.start) * 1e-9

    def messages(self, topics: set[str] | None = None) -> Iterator[tuple[str, int, Any]]:
        """Yield ``(topic, log_time_ns, decoded message)`` in log-time order."""
        if self._delegate is not None:
            yield from self._delegate.messages(topics)
            return
        index = self._require()
        reader = self._reader
        if reader is None:  # pragma: no cover - set together with the index
            msg = f"{self.path}: the reader is not open"
            raise LogError(msg)
        wanted = [c for c in index.channels.values() if topics is None or c.topic in topics]
        if not wanted:
            return
        decoders = {c.id: self._decoder(c) for c in wanted}
        names = sorted({c.topic for c in wanted})
        try:
            for _, channel, message in reader.iter_messages(names, log_time_order=True):
                decode = decoders.get(channel.id)
                if decode is not None:
                    yield channel.topic, message.log_time, decode(message.data)
        except Exception as err:  # noqa: BLE001 - corrupt data can raise anything from the decoders
            raise self._error(err) from None

    def extract_sources(
        self, sources: dict[str, Source]
    ) -> dict[str, tuple[NDArray[np.int64], NDArray[np.float64]]] | None:
        """ROS2 files: the delegate's bulk decoding; others stream (``None``)."""
        if self._delegate is not None:
            return self._delegate.extract_sources(sources)
        return None

    def _decoder(self, channel: Channel) -> Callable[[bytes], Any]:
        """The decoding function of one channel (LogError when it has none)."""
        index = self._require()
        schema = index.schemas.get(channel.schema_id)
        encoding = channel.message_encoding
        where = f"{self.path}: topic {channel.topic}"
        if encoding == "json":
            return json.loads
        if encoding == "protobuf":
            return self._protobuf_decoder(channel, schema, where)
        if encoding in {"cdr", "ros1"}:
            if schema is None or not schema.name:
                msg = f"{where}: {encoding} messages without a schema cannot be decoded"
                raise LogError(msg)
            typestore = self._typestore("ros1" if encoding == "ros1" else "ros2")
            missing = missing_definition(typestore, schema.name)
            if missing is not None:
                msg = f"{where}: no definition of message type {missing}; {MISSING_HINT}"
                raise MissingDefinitionError(msg)
            typename = schema.name
            if encoding == "ros1":
                return lambda data: typestore.deserialize_ros1(data, typename)
            return lambda data: typestore.deserialize_cdr(data, typename)
        msg = f"{where}: message encoding '{encoding}' is not supported ({', '.join(ENCODINGS)})"
        raise LogError(msg)

    def _protobuf_decoder(
        self, channel: Channel, schema: Schema | None, where: str
    ) -> Callable[[bytes], Any]:
        from mcap_protobuf.decoder import DecoderFactory

        try:
            decoder = DecoderFactory().decoder_for(channel.message_encoding, schema)
        except Exception as err:  # noqa: BLE001 - a bad descriptor set raises protobuf's own errors
            msg = f"{where}: bad protobuf schema ({one_line(err)})"
            raise LogError(msg) from None
        if decoder is None:
            msg = f"{where}: protobuf messages need a 'protobuf' schema (a FileDescriptorSet)"
            raise LogError(msg)
        return decoder

    def _typestore(self, ros: str) -> Typestore:
        """The type store of the file's ROS1 or ROS2 schemas (built once)."""
        from rosbags.typesys import Stores, TypesysError, get_typestore

        if ros in self._stores:
            return self._stores[ros]
        index = self._require()
        encodings = {"ros1msg"} if ros == "ros1" else {"ros2msg", "ros2idl", "omgidl"}
        typestore = get_typestore(Stores.EMPTY)
        names: set[str] = set()
        for schema in index.schemas.values():
            if schema.encoding not in encodings or not schema.name:
                continue
            names.add(schema.name)
            try:
                text = schema.data.decode("utf-8")
                types = types_from_definition(ROS_SCHEMAS[schema.encoding], text, schema.name)
                typestore.register({k: v for k, v in types.items() if k not in typestore.fielddefs})
            except (TypesysError, UnicodeDecodeError, ValueError) as err:
                what = f"bad {schema.encoding} schema for {schema.name}"
                msg = f"{self.path}: {what} ({one_line(err)})"
                raise LogError(msg) from None
        register_missing(typestore, names, ros, self.options)
        self._stores[ros] = typestore
        return typestore


def _ros2_only(path: Path) -> bool:
    """Whether the file has the ``ros2`` profile and only CDR channels with ROS2 schemas.

    Read with the package's record reader; a file it cannot read is left to the ``mcap``
    package (which then says what is wrong).
    """
    from dnnmrft_cli.logs.mcap_records import McapFile

    try:
        log = McapFile(path)
    except LogError:
        return False
    try:
        return (
            log.profile == "ros2"
            and bool(log.channels)
            and all(
                c.message_encoding == "cdr"
                and c.schema_id in log.schemas
                and log.schemas[c.schema_id].encoding in {"ros2msg", "ros2idl", "omgidl"}
                for c in log.channels.values()
            )
        )
    finally:
        log.close()


def _chunk_spans(path: Path, summary: Summary) -> dict[int, tuple[int, int]]:
    """Per-channel first/last log time: exact from the message indexes, else per chunk."""
    try:
        return mcap_index_spans(path, [c.message_index_offsets for c in summary.chunk_indexes])
    except (OSError, LogError):
        spans: dict[int, tuple[int, int]] = {}
        for chunk in summary.chunk_indexes:
            for channel_id in chunk.message_index_offsets:
                first, last = chunk.message_start_time, chunk.message_end_time
                if channel_id in spans:
                    first, last = min(first, spans[channel_id][0]), max(last, spans[channel_id][1])
                spans[channel_id] = (first, last)
        return spans


def _read_index(reader: LibReader, path: Path) -> _Index:
    """Schemas, channels, message counts and time spans: from the summary, else a scan."""
    summary = reader.get_summary()
    if summary is not None and summary.statistics is not None:
        stats = summary.statistics
        spans = _chunk_spans(path, summary)
        empty = stats.message_count == 0
        return _Index(
            dict(summary.schemas),
            dict(summary.channels),
            dict(stats.channel_message_counts),
            spans,
            0 if empty else stats.message_start_time,
            0 if empty else stats.message_end_time,
        )
    schemas: dict[int, Schema] = dict(summary.schemas) if summary is not None else {}
    channels: dict[int, Channel] = dict(summary.channels) if summary is not None else {}
    counts: dict[int, int] = {}
    spans = {}
    for schema, channel, message in reader.iter_messages(log_time_order=False):
        if schema is not None:
            schemas.setdefault(schema.id, schema)
        channels.setdefault(channel.id, channel)
        counts[channel.id] = counts.get(channel.id, 0) + 1
        t = message.log_time
        if channel.id in spans:
            first, last = spans[channel.id]
            spans[channel.id] = (min(first, t), max(last, t))
        else:
            spans[channel.id] = (t, t)
    start = min((s[0] for s in spans.values()), default=0)
    end = max((s[1] for s in spans.values()), default=0)
    return _Index(schemas, channels, counts, spans, start, end)
