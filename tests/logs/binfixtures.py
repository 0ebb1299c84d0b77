"""Writers of small PX4 ULog and ArduPilot DataFlash files by their documented layouts.

They let tests build logs with known content without a flight controller:

* :func:`write_ulog` follows the ULog file format (docs.px4.io, "ULog File Format"): a
  16-byte header (``ULog`` magic ``55 4c 6f 67 01 12 35``, version byte, uint64
  timestamp [µs]), then messages ``uint16 size, uint8 type, payload``: the ``B`` flag bits
  (first, version 1), ``I`` info, ``F`` formats (``name:type field;...``), ``A``
  add-logged (multi_id, msg_id, name), ``D`` data (msg_id, packed fields), ``L`` strings,
  ``P`` parameters (``uint8 key_len``, key ``int32_t NAME`` or ``float NAME``, value): in
  the definitions the initial values, among the data a change.
* :func:`write_dataflash` follows the ArduPilot DataFlash ``.bin`` layout: records
  ``A3 95 <type id> <packed body>``; record 128 is ``FMT`` (``BBnNZ``: Type, Length, Name,
  Format, Columns) and describes every type, itself first; ``FMTU`` (``QBNN``: TimeUS,
  FmtType, UnitIds, MultIds) marks an instance column with the unit ``#``.

Values are little-endian and packed without padding, as both formats require.
"""

from __future__ import annotations

import struct
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

ULOG_MAGIC = b"ULog\x01\x12\x35"

_ULOG_TYPES: dict[str, str] = {
    "float32": "float",
    "float64": "double",
    "int8": "int8_t",
    "uint8": "uint8_t",
    "int16": "int16_t",
    "uint16": "uint16_t",
    "int32": "int32_t",
    "uint32": "uint32_t",
    "int64": "int64_t",
    "uint64": "uint64_t",
    "bool": "bool",
}


def _ulog_message(kind: bytes, payload: bytes) -> bytes:
    return struct.pack("<HB", len(payload), kind[0]) + payload


def _ulog_parameter(name: str, value: float) -> bytes:
    """A ``P`` message: ``int32_t`` for a Python int, ``float`` (float32) otherwise."""
    if isinstance(value, int) and not isinstance(value, bool):
        key, packed = f"int32_t {name}".encode(), struct.pack("<i", value)
    else:
        key, packed = f"float {name}".encode(), struct.pack("<f", value)
    return _ulog_message(b"P", bytes([len(key)]) + key + packed)


def _split_instance(key: str) -> tuple[str, int]:
    """``name.N`` -> (name, N); ``name`` -> (name, 0): the reader's topic naming."""
    base, dot, suffix = key.rpartition(".")
    if dot and suffix.isdigit():
        return base, int(suffix)
    return key, 0


def _ulog_layout(
    name: str, fields: Mapping[str, Any], stamps: np.ndarray[Any, Any]
) -> tuple[str, np.dtype[Any], dict[str, np.ndarray[Any, Any]]]:
    """The ``F`` format text, the packed record dtype and the columns of one topic."""
    descr: list[tuple[str, str] | tuple[str, str, tuple[int, ...]]] = [("timestamp", "<u8")]
    parts = ["uint64_t timestamp"]
    columns: dict[str, np.ndarray[Any, Any]] = {"timestamp": stamps}
    for field, raw in fields.items():
        values = np.asarray(raw)
        if values.shape[0] != stamps.size:
            msg = f"{name}.{field}: {values.shape[0]} values for {stamps.size} timestamps"
            raise ValueError(msg)
        ulog_type = _ULOG_TYPES[values.dtype.name]
        little = values.dtype.newbyteorder("<").str
        if values.ndim == 2:
            parts.append(f"{ulog_type}[{values.shape[1]}] {field}")
            descr.append((field, little, (values.shape[1],)))
        else:
            parts.append(f"{ulog_type} {field}")
            descr.append((field, little))
        columns[field] = values
    return f"{name}:" + "".join(p + ";" for p in parts), np.dtype(descr), columns


def write_ulog(
    path: str | Path,
    topics: Mapping[str, Mapping[str, Any]],
    timestamps_us: Any,
    *,
    start_us: int | None = None,
    info: Mapping[str, str] | None = None,
    strings: Sequence[tuple[int, str]] = (),
    parameters: Mapping[str, float] | None = None,
    changed_parameters: Sequence[tuple[int, str, float]] = (),
) -> Path:
    """Write a ULog file holding ``topics`` and return its path.

    Parameters
    ----------
    topics
        ``{topic: {field: values}}``. A topic key ``name.N`` is instance (multi_id) ``N``
        of ``name``. 1-D values are scalar fields, 2-D ``(n, k)`` values are array fields
        ``type[k] field`` (read back as ``field[0]`` ... ``field[k-1]``). The ULog type
        comes from the array's dtype (float32 -> ``float``, float64 -> ``double``,
        integers, bool).
    timestamps_us
        The ``timestamp`` field [µs]: one array for every topic, or ``{topic: array}``.
    start_us
        Header timestamp [µs] (default: the first data timestamp).
    info
        ``I`` messages (``{key: text}``, e.g. ``sys_name``).
    strings
        ``L`` logged strings as ``(timestamp_us, text)`` (level INFO).
    parameters
        Initial ``P`` messages (``{name: value}``; a Python int is ``int32_t``, a float
        ``float``).
    changed_parameters
        ``P`` messages among the data as ``(timestamp_us, name, value)``: each after the
        data messages up to its time (a reader times it by the last data before it).
    """
    location = Path(path)
    stamps = {
        key: np.asarray(
            timestamps_us[key] if isinstance(timestamps_us, Mapping) else timestamps_us,
            dtype=np.uint64,
        )
        for key in topics
    }
    all_stamps = [s for s in stamps.values() if s.size]
    first = int(min(int(s.min()) for s in all_stamps)) if all_stamps else 0
    out = bytearray(
        ULOG_MAGIC + b"\x01" + struct.pack("<Q", first if start_us is None else start_us)
    )
    out += _ulog_message(b"B", bytes(16) + struct.pack("<3Q", 0, 0, 0))
    for key, text in (info or {}).items():
        name = f"char[{len(text.encode())}] {key}".encode()
        out += _ulog_message(b"I", bytes([len(name)]) + name + text.encode())

    formats: dict[str, str] = {}
    layouts: dict[str, tuple[np.dtype[Any], dict[str, np.ndarray[Any, Any]]]] = {}
    for key, fields in topics.items():
        name, _ = _split_instance(key)
        spec, dtype, columns = _ulog_layout(name, fields, stamps[key])
        if formats.setdefault(name, spec) != spec:
            msg = f"instances of {name} must have the same fields"
            raise ValueError(msg)
        layouts[key] = (dtype, columns)
    for spec in formats.values():
        out += _ulog_message(b"F", spec.encode())
    for name, value in (parameters or {}).items():
        out += _ulog_parameter(name, value)

    rows: list[tuple[int, int, bytes]] = []
    for msg_id, key in enumerate(topics):
        name, multi_id = _split_instance(key)
        out += _ulog_message(b"A", struct.pack("<BH", multi_id, msg_id) + name.encode())
        dtype, columns = layouts[key]
        table = np.zeros(stamps[key].size, dtype=dtype)
        for field, values in columns.items():
            table[field] = values
        prefix = struct.pack("<H", msg_id)
        rows.extend(
            (int(stamps[key][i]), msg_id, _ulog_message(b"D", prefix + table[i : i + 1].tobytes()))
            for i in range(table.size)
        )
    logged = [
        (t, -1, _ulog_message(b"L", b"6" + struct.pack("<Q", t) + text.encode()))
        for t, text in strings
    ]
    changed = [
        (t, len(topics) + k, _ulog_parameter(name, value))
        for k, (t, name, value) in enumerate(changed_parameters)
    ]
    for _, _, blob in sorted(rows + logged + changed, key=lambda r: (r[0], r[1])):
        out += blob
    location.write_bytes(bytes(out))
    return location


# --- DataFlash --------------------------------------------------------------------------

DF_HEAD = b"\xa3\x95"
FMT_ID = 128
#: Struct code and multiplier of each DataFlash format character (ArduPilot AP_Logger).
DF_CHARS: dict[str, tuple[str, float | None]] = {
    "a": ("32h", None),
    "b": ("b", None),
    "B": ("B", None),
    "h": ("h", None),
    "H": ("H", None),
    "i": ("i", None),
    "I": ("I", None),
    "f": ("f", None),
    "d": ("d", None),
    "n": ("4s", None),
    "N": ("16s", None),
    "Z": ("64s", None),
    "c": ("h", 0.01),
    "C": ("H", 0.01),
    "e": ("i", 0.01),
    "E": ("I", 0.01),
    "L": ("i", 1e-7),
    "M": ("B", None),
    "q": ("q", None),
    "Q": ("Q", None),
}
_FMT_FORMAT = "BBnNZ"
_FMT_COLUMNS = "Type,Length,Name,Format,Columns"
_FMTU_FORMAT = "QBNN"
_FMTU_COLUMNS = "TimeUS,FmtType,UnitIds,MultIds"


def df_struct(format_chars: str) -> str:
    """The ``struct`` layout of a DataFlash record body."""
    return "<" + "".join(DF_CHARS[c][0] for c in format_chars)


def df_decoded(char: str, values: Any) -> np.ndarray[Any, Any]:
    """What a reader gets back for physical ``values`` written as format ``char``.

    Scaled integer characters (``c C e E``: x100, ``L``: x1e7) store
    ``round(value / multiplier)``, read back as ``stored / (1 / multiplier)``.
    """
    if char in "anNZ":
        msg = f"format character {char!r} is not a number"
        raise ValueError(msg)
    code, mult = DF_CHARS[char]
    array = np.asarray(values, dtype=float)
    if mult is None:
        return array.astype(np.dtype(f"<{code}")).astype(float)
    stored = np.round(array / mult).astype(np.dtype(f"<{code}"))
    return stored.astype(float) / (1 / mult)


def _stored(char: str, value: Any) -> Any:
    code, mult = DF_CHARS[char]
    if char in "nNZ":
        text = value if isinstance(value, bytes) else str(value).encode()
        return text[: int(code[:-1])]
    if char == "a":
        return tuple(int(v) for v in value)
    if mult is not None:
        return round(float(value) / mult)
    if code in "fd":
        return float(value)
    return int(value)


def _df_record(type_id: int, format_chars: str, values: Sequence[Any]) -> bytes:
    flat: list[Any] = []
    for char, value in zip(format_chars, values, strict=True):
        stored = _stored(char, value)
        if isinstance(stored, tuple):
            flat.extend(stored)
        else:
            flat.append(stored)
    return DF_HEAD + bytes([type_id]) + struct.pack(df_struct(format_chars), *flat)


def _fmt_record(type_id: int, name: str, format_chars: str, columns: str) -> bytes:
    length = 3 + struct.calcsize(df_struct(format_chars))
    return _df_record(FMT_ID, _FMT_FORMAT, (type_id, length, name, format_chars, columns))


def write_dataflash(
    path: str | Path,
    messages: Mapping[str, Mapping[str, Any]],
    formats: Mapping[str, str],
    *,
    instances: Mapping[str, str] | None = None,
    type_ids: Mapping[str, int] | None = None,
    tail: bytes = b"",
) -> Path:
    """Write an ArduPilot DataFlash log and return its path.

    Parameters
    ----------
    messages
        ``{type: {column: values}}`` in column order; every type needs a ``TimeUS``
        column [µs] (or ``TimeMS`` [ms] for old-style logs). Records of all types are
        written interleaved in time order, after all ``FMT`` records.
    formats
        ``{type: format characters}`` (``"Qccc"``, one character per column; see
        :data:`DF_CHARS`). Values are physical: ``c`` columns take degrees and store
        centidegrees, as ArduPilot does (:func:`df_decoded` gives what is read back).
    instances
        ``{type: column}``: the column that numbers instances of a type (written as an
        ``FMTU`` record with unit ``#`` in that column).
    type_ids
        Message ids (default: 129, 130, ... in order, skipping ids in use).
    tail
        Bytes appended after the last record (e.g. a cut record or garbage).
    """
    location = Path(path)
    ids: dict[str, int] = dict(type_ids or {})
    free = (i for i in range(129, 256) if i not in ids.values())
    for name in messages:
        ids.setdefault(name, next(free))
    out = bytearray(_fmt_record(FMT_ID, "FMT", _FMT_FORMAT, _FMT_COLUMNS))
    fmtu_id = next(free) if instances else None
    if fmtu_id is not None:
        out += _fmt_record(fmtu_id, "FMTU", _FMTU_FORMAT, _FMTU_COLUMNS)
    for name, columns in messages.items():
        out += _fmt_record(ids[name], name, formats[name], ",".join(columns))
    for name, column in (instances or {}).items():
        cols = list(messages[name])
        unit_ids = "".join("#" if c == column else "-" for c in cols)
        assert fmtu_id is not None
        out += _df_record(fmtu_id, _FMTU_FORMAT, (0, ids[name], unit_ids, "-" * len(cols)))
    rows: list[tuple[float, int, bytes]] = []
    for order, (name, columns) in enumerate(messages.items()):
        chars = formats[name]
        if len(chars) != len(columns):
            msg = f"{name}: {len(chars)} format characters for {len(columns)} columns"
            raise ValueError(msg)
        time_key = "TimeUS" if "TimeUS" in columns else "TimeMS"
        arrays = [np.asarray(v) if not isinstance(v, list) else v for v in columns.values()]
        n = len(arrays[0])
        times = np.asarray(columns[time_key], dtype=float) * (1.0 if time_key == "TimeUS" else 1e3)
        for k in range(n):
            values = [a[k] for a in arrays]
            rows.append((float(times[k]), order, _df_record(ids[name], chars, values)))
    for _, _, blob in sorted(rows, key=lambda r: (r[0], r[1])):
        out += blob
    out += tail
    location.write_bytes(bytes(out))
    return location
