"""ArduPilot DataFlash logs (``.bin``) through ``pymavlink``.

``pymavlink``'s :class:`~pymavlink.DFReader.DFReader_binary` indexes the file: it reads
the ``FMT`` records (message id, length, name, format characters, column names) and
``FMTU`` (units; the unit ``#`` marks an instance column), and lists the offset of every
record. The records are then decoded per message type with numpy, applying the same
format-character multipliers as pymavlink (``c C e E``: / 100, ``L``: / 1e7); other
units stay as logged (ATT angles in degrees, for instance).

Topics are the message types that carry a time column (``ATT``, ``RATE``, ``PIDR``,
``CTUN``, ``RCOU``, ...); ``FMT``, ``FMTU``, ``UNIT`` and ``MULT`` are metadata, not
topics. A type with an instance column (``XKF1`` core ``C``, ``IMU`` ``I``, ...) is one
topic per instance: ``TYPE`` for the lowest instance value, ``TYPE[i]`` for the others
(``XKF1``, ``XKF1[1]``). Fields are the column names. Times come from ``TimeUS`` [µs]
(or ``TimeMS`` [ms] in old logs), returned in ns. :class:`TopicInfo` ``type`` is the
type's format characters (``QccccCCCC`` for ATT: uint64 TimeUS, eight 16-bit centidegree values).

PID messages (``PIDR``, ``PIDP``, ``PIDY``, ``PIDA``, ...) hold the terms but not their
sum; the reader adds a derived field ``Out`` = ``P + I + D + FF`` (+ ``DFF`` where
logged): the controller's output, the command of the loop.

A log cut mid-record (a download or excerpt that stops anywhere) is read up to its last
complete record. Like pymavlink, indexing stops at a record of a type no ``FMT``
described. A file with no complete data record is a :class:`LogError`.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from dnnmrft_cli.logs.base import (
    LogError,
    LogReader,
    ReaderParameters,
    Source,
    TopicInfo,
    error_text,
    fold_parameters,
    log_file_size,
    silenced,
)
from dnnmrft_cli.logs.fields import stream_source_series

__all__ = ["PARAMETER_TYPE", "PID_OUTPUT", "DataflashReader"]

#: Types that describe the log rather than the flight.
METADATA_TYPES = frozenset({"FMT", "FMTU", "UNIT", "MULT"})
#: The derived output field of PID messages and the terms it sums.
PID_OUTPUT = "Out"
PID_TERMS = ("P", "I", "D", "FF", "DFF")
#: The message type of the vehicle's parameters (``Name``, ``Value``; newer logs add
#: ``Default``).
PARAMETER_TYPE = "PARM"
_TIME_COLUMNS = {"TimeUS": 1000, "TimeMS": 1_000_000}
#: numpy layout of each format character (pymavlink's FORMAT_TO_STRUCT, little-endian).
_DTYPES: dict[str, Any] = {
    "a": ("<i2", (32,)),
    "b": "i1",
    "B": "u1",
    "g": "<f2",
    "h": "<i2",
    "H": "<u2",
    "i": "<i4",
    "I": "<u4",
    "f": "<f4",
    "d": "<f8",
    "n": "S4",
    "N": "S16",
    "Z": "S64",
    "c": "<i2",
    "C": "<u2",
    "e": "<i4",
    "E": "<u4",
    "L": "<i4",
    "M": "u1",
    "q": "<i8",
    "Q": "<u8",
}
#: Records gathered at a time when decoding a column (bounds the index array's memory).
_CHUNK = 1 << 16

Series = tuple[NDArray[np.int64], NDArray[np.float64]]


class _Formats(dict[int, Any]):
    """pymavlink's format table, refusing formats shorter than a record header.

    ``DFReader_binary.init_arrays`` steps from record to record by the length its FMT
    record declares (``ofs += mlen``); a (corrupt) length of 0 never advances, and the
    indexer loops forever appending offsets. Such a format is left out, so that its
    records end the indexing as those of an undescribed type do.
    """

    def __setitem__(self, key: int, value: Any) -> None:
        if getattr(value, "len", 0) >= 3:
            super().__setitem__(key, value)


def _index(path: Path) -> Any:
    """The file indexed by pymavlink: ``formats``, ``offsets``, ``data_map``."""
    from pymavlink import DFReader  # type: ignore[import-untyped]

    class _Indexed(DFReader.DFReader_binary):  # type: ignore[misc, name-defined]
        """DFReader_binary with its Python indexer and without its clock set-up.

        The clock set-up scans the whole log in Python (times come from the TimeUS
        columns here); the Python indexer reports corrupt bytes through ``sys.stderr``,
        which can be silenced, where the Cython one prints from C. Its format table
        is a :class:`_Formats`, which keeps the indexer from looping forever.
        """

        def init_arrays_fast(self, progress_callback: Any = None) -> None:
            table: dict[int, Any] = vars(self)["formats"]
            self.formats = _Formats(table)
            self.init_arrays(progress_callback)

        def init_clock(self) -> None:
            self.clock = None

    return _Indexed(str(path))


@dataclass
class _Column:
    index: int
    char: str
    offset: int  # byte offset in the record body
    dtype: np.dtype[Any]
    divisor: float | None  # pymavlink divides scaled integers by 1 / multiplier


@dataclass
class _Type:
    type_id: int
    name: str
    format: str
    length: int
    columns: dict[str, _Column]
    offsets: NDArray[np.int64]  # of complete records, in file order
    time_column: str
    instance: str | None = None  # the instance column (unit '#' in FMTU)
    cache: dict[str, NDArray[Any]] = field(default_factory=dict)

    @property
    def is_pid(self) -> bool:
        return self.name.startswith("PID") and all(t in self.columns for t in ("P", "I", "D"))


@dataclass
class _Topic:
    name: str
    kind: _Type
    rows: NDArray[np.int64]  # indices into kind.offsets (one instance)
    t_ns: NDArray[np.int64]


@dataclass
class DataflashReader(LogReader):
    """Reader of ArduPilot DataFlash ``.bin`` logs (pymavlink's index, numpy decoding)."""

    format: ClassVar[str] = "dataflash"
    _topics: dict[str, _Topic] = field(default_factory=dict, init=False, repr=False)
    _buffer: bytes = field(default=b"", init=False, repr=False)

    def open(self) -> None:
        """Index and check the file; :class:`LogError` when no complete record is found."""
        if self._topics:
            return
        size = log_file_size(self.path)
        if size == 0:
            msg = f"{self.path} is empty"
            raise LogError(msg)
        try:
            with silenced():
                reader = _index(self.path)
                try:
                    buffer = bytes(reader.data_map)
                    kinds = _types(reader, len(buffer))
                finally:
                    reader.close()
        except LogError:
            raise
        except Exception as err:  # pymavlink raises anything on corrupt input
            msg = f"{self.path}: not a readable DataFlash log ({error_text(err)})"
            raise LogError(msg) from err
        self._buffer = buffer
        topics: dict[str, _Topic] = {}
        for kind in kinds:
            for topic in _split(kind, buffer):
                topics[topic.name] = topic
        if not topics:
            msg = f"{self.path}: no complete DataFlash data record (not a DataFlash log or corrupt)"
            raise LogError(msg)
        self._topics = topics

    def close(self) -> None:
        """Drop the file's bytes and decoded columns."""
        self._topics = {}
        self._buffer = b""

    def _topic(self, name: str) -> _Topic:
        self.open()
        try:
            return self._topics[name]
        except KeyError:
            have = ", ".join(sorted(self._topics))
            msg = f"{self.path}: no message type '{name}' (the log has {have})"
            raise LogError(msg) from None

    def topics(self) -> list[TopicInfo]:
        """Every message type (and instance) with its record count and mean rate."""
        self.open()
        infos = []
        for topic in self._topics.values():
            n = topic.t_ns.size
            span = (int(topic.t_ns.max()) - int(topic.t_ns.min())) * 1e-9 if n > 1 else 0.0
            rate = (n - 1) / span if span > 0 else 0.0
            infos.append(TopicInfo(topic.name, topic.kind.format, n, rate))
        return infos

    def fields(self, topic: str) -> list[str]:
        """The column names of ``topic`` (with the derived ``Out`` of PID messages)."""
        kind = self._topic(topic).kind
        derived = [PID_OUTPUT] if kind.is_pid and PID_OUTPUT not in kind.columns else []
        return [*kind.columns, *derived]

    def has_field(self, topic: str, path: str) -> bool:
        """True when ``topic`` has the column ``path``."""
        self.open()
        return topic in self._topics and path.partition("[")[0] in self.fields(topic)

    def start_ns(self) -> int:
        """The earliest record time [ns]."""
        self.open()
        return min(int(t.t_ns.min()) for t in self._topics.values())

    def duration_s(self) -> float:
        """From the earliest to the latest record time [s]."""
        self.open()
        last = max(int(t.t_ns.max()) for t in self._topics.values())
        return (last - self.start_ns()) * 1e-9

    def messages(self, topics: set[str] | None = None) -> Iterator[tuple[str, int, Any]]:
        """Yield ``(type, t_ns, record)`` in file order; ``record`` maps column -> value.

        Values are as pymavlink gives them: numbers with the format multipliers applied
        (floats) or plain (ints), strings without their NUL padding, ``a`` arrays as lists.
        """
        self.open()
        names = [n for n in self._topics if topics is None or n in topics]
        if not names:
            return
        tables = {n: self._records(self._topics[n]) for n in names}
        where = np.concatenate([self._topics[n].kind.offsets[self._topics[n].rows] for n in names])
        which = np.concatenate(
            [np.full(self._topics[n].rows.size, k, dtype=np.int64) for k, n in enumerate(names)]
        )
        index = np.concatenate([np.arange(self._topics[n].rows.size) for n in names])
        for position in np.argsort(where, kind="stable").tolist():
            name = names[int(which[position])]
            row = int(index[position])
            record = {k: v[row] for k, v in tables[name].items()}
            yield name, int(self._topics[name].t_ns[row]), record

    def _records(self, topic: _Topic) -> dict[str, list[Any]]:
        """Every column of ``topic`` as Python values (the :meth:`messages` rows)."""
        kind = topic.kind
        out: dict[str, list[Any]] = {}
        for name, column in kind.columns.items():
            raw = self._column(kind, name)[topic.rows]
            if column.char in "nNZ":
                out[name] = [_text(v) for v in raw.tolist()]
            elif column.divisor is not None:
                out[name] = (raw.astype(np.float64) / column.divisor).tolist()
            else:
                out[name] = raw.tolist()
        if kind.is_pid and PID_OUTPUT not in out:
            out[PID_OUTPUT] = self._pid_output(kind)[topic.rows].tolist()
        return out

    def _column(self, kind: _Type, name: str) -> NDArray[Any]:
        """One column of every complete record of ``kind``, raw (as stored)."""
        cached = kind.cache.get(name)
        if cached is None:
            column = kind.columns[name]
            cached = _gather(self._buffer, kind.offsets + 3 + column.offset, column.dtype)
            kind.cache[name] = cached
        return cached

    def _numbers(self, kind: _Type, name: str) -> NDArray[np.float64] | None:
        """A numeric column as float64 with pymavlink's multiplier; ``None`` if not numeric."""
        if name == PID_OUTPUT and kind.is_pid and name not in kind.columns:
            return self._pid_output(kind)
        column = kind.columns.get(name)
        if column is None or column.char in "anNZ":
            return None
        with np.errstate(invalid="ignore", over="ignore"):  # corrupt values become NaN/inf
            values = self._column(kind, name).astype(np.float64)
        return values / column.divisor if column.divisor is not None else values

    def _pid_output(self, kind: _Type) -> NDArray[np.float64]:
        total = np.zeros(kind.offsets.size)
        for term in PID_TERMS:
            if term in kind.columns:
                values = self._numbers(kind, term)
                if values is not None:
                    total = total + values
        return total

    def parameters(self) -> ReaderParameters:
        """The vehicle's parameters from the ``PARM`` records.

        ArduPilot writes every parameter when logging starts (spread over its first
        seconds) and a record for each one set while it logs: the first record of a name
        is its initial value, a later one with another value a change at its ``TimeUS``
        [ns]. A log without ``PARM`` records (or whose ``PARM`` lacks ``Name`` or
        ``Value``) has none.
        """
        self.open()
        topic = self._topics.get(PARAMETER_TYPE)
        if topic is None or not {"Name", "Value"} <= set(topic.kind.columns):
            return {}, ()
        names = [_text(v) for v in self._column(topic.kind, "Name")[topic.rows].tolist()]
        values = self._numbers(topic.kind, "Value")
        if values is None:
            return {}, ()
        initial: dict[str, float] = {}
        later: list[tuple[float, str, float]] = []
        for t_ns, name, value in zip(
            topic.t_ns.tolist(), names, values[topic.rows].tolist(), strict=True
        ):
            if name in initial:
                later.append((t_ns, name, value))
            else:
                initial[name] = value
        return fold_parameters(initial, later)

    def extract_sources(self, sources: dict[str, Source]) -> dict[str, Series] | None:
        """Whole-column extraction: ``{name: (t_ns, values)}``.

        A field the type lacks gives an empty series (the channel is then reported
        missing); transforms and text columns go message by message.
        """
        self.open()
        out: dict[str, Series] = {}
        for name, source in sources.items():
            topic = self._topic(source.topic)
            if not self.has_field(source.topic, source.field):
                out[name] = (np.empty(0, dtype=np.int64), np.empty(0))
                continue
            values = None if source.transform else self._numbers(topic.kind, source.field)
            if values is None:
                out[name] = stream_source_series(self, source)
                continue
            out[name] = (topic.t_ns.copy(), values[topic.rows] * source.scale + source.offset)
        return out


def _text(value: bytes) -> str:
    """Decode text as pymavlink does: UTF-8 (else Latin-1), cut at the first NUL."""
    try:
        text = value.decode("utf-8")
    except UnicodeDecodeError:
        text = value.decode("ISO-8859-1")
    return text.partition("\0")[0]


def _gather(buffer: bytes, starts: NDArray[np.int64], dtype: np.dtype[Any]) -> NDArray[Any]:
    """``dtype`` values at byte offsets ``starts`` of ``buffer``."""
    data = np.frombuffer(buffer, dtype=np.uint8)
    width = dtype.itemsize
    raw = np.empty((starts.size, width), dtype=np.uint8)
    span = np.arange(width, dtype=np.int64)
    for lo in range(0, starts.size, _CHUNK):
        chunk = starts[lo : lo + _CHUNK]
        raw[lo : lo + chunk.size] = data[chunk[:, None] + span]
    values = raw.reshape(-1).view(dtype.base)
    return values.reshape(starts.size, *dtype.shape)


def _types(reader: Any, size: int) -> list[_Type]:
    """The decodable, timed message types of an indexed log."""
    kinds: list[_Type] = []
    for type_id, fmt in sorted(reader.formats.items()):
        name = str(fmt.name)
        offsets = np.asarray(reader.offsets[type_id], dtype=np.int64)
        if name in METADATA_TYPES or offsets.size == 0:
            continue
        columns: dict[str, _Column] = {}
        position = 0
        try:
            for i, char in enumerate(fmt.format):
                dtype = np.dtype(_DTYPES[char])
                if i < len(fmt.columns):
                    mult = fmt.msg_mults[i]
                    divisor = 1 / mult if mult is not None and 0.0 < mult < 1.0 else None
                    columns.setdefault(fmt.columns[i], _Column(i, char, position, dtype, divisor))
                position += dtype.itemsize
        except KeyError:
            continue  # a format character pymavlink would refuse too
        if position + 3 != fmt.len:
            continue  # FMT length and format disagree: pymavlink cannot unpack these either
        time_column = next((c for c in _TIME_COLUMNS if c in columns), None)
        if time_column is None or columns[time_column].char not in "bBhHiIqQ":
            continue
        complete = offsets[offsets + fmt.len <= size]
        instance = fmt.instance_field if fmt.instance_field in columns else None
        if complete.size:
            kinds.append(
                _Type(
                    type_id,
                    name,
                    str(fmt.format),
                    int(fmt.len),
                    columns,
                    complete,
                    time_column,
                    instance,
                )
            )
    return kinds


def _split(kind: _Type, buffer: bytes) -> list[_Topic]:
    """One topic per instance of ``kind`` (one topic when it has no instance column)."""
    time = kind.columns[kind.time_column]
    t_ns = _gather(buffer, kind.offsets + 3 + time.offset, time.dtype).astype(np.int64)
    t_ns = t_ns * _TIME_COLUMNS[kind.time_column]
    everything = np.arange(kind.offsets.size, dtype=np.int64)
    if kind.instance is None:
        return [_Topic(kind.name, kind, everything, t_ns)]
    column = kind.columns[kind.instance]
    values = _gather(buffer, kind.offsets + 3 + column.offset, column.dtype)
    topics = []
    for k, value in enumerate(np.unique(values).tolist()):
        rows = everything[values == value]
        label = _text(value) if isinstance(value, bytes) else value
        name = kind.name if k == 0 else f"{kind.name}[{label}]"
        topics.append(_Topic(name, kind, rows, t_ns[rows]))
    return topics
