"""Bulk decoding of ROS messages: the fields of every message of a topic at once, with numpy.

``rosbags`` deserialises one message at a time into an object. For the profiles' channels
only a few numbers per message are wanted, and the message types are fixed
(``geometry_msgs/PoseStamped``, ``Vector3Stamped``, ``WrenchStamped``, mavros' targets,
...). :func:`decode_fields` walks a type's definition (from the ``rosbags`` type store)
once for all messages together: each field's byte offset is an integer per message (one
Python integer while every message has the same layout, an array once a string or a
sequence makes them differ), aligned as the serialisation demands, and the wanted fields
are gathered from the payload bytes with one numpy indexing each.

Serialisations
--------------
- CDR (ROS2): a 4-byte encapsulation header (``00 01`` little-endian, ``00 00``
  big-endian); every primitive is aligned to its size relative to the end of that header;
  strings are a ``uint32`` length that counts a NUL terminator, then the bytes;
  sequences a ``uint32`` count (their elements aligned only when there are any). At most
  3 bytes of padding may follow the message.
- ROS1: little-endian, no alignment, strings without a terminator; the message fills
  the payload exactly.

Each message is checked as ``rosbags`` checks it (lengths within the payload, string
terminators, sequence counts, the size at the end); a message that fails is a
:class:`LogError` naming its index. Where a sequence of strings or messages has a
different count in different messages, each count is walked apart. Types the walk does
not take (``wstring``, ``float128``) and indices past a sequence's end in some message
raise :class:`Unsupported`: the caller then decodes with ``rosbags``. Strings that are not
wanted (a header's ``frame_id``) are not decoded, only checked for valid UTF-8 where they
hold non-ASCII bytes.
"""

from __future__ import annotations

import heapq
import re
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from dnnmrft_cli.logs.base import LogError

if TYPE_CHECKING:
    from rosbags.typesys.store import Typestore

__all__ = ["Payloads", "Unsupported", "decode_fields", "field_kind", "merged_messages"]

_SIZES = {
    "bool": 1, "byte": 1, "char": 1, "octet": 1, "int8": 1, "uint8": 1, "int16": 2,
    "uint16": 2, "int32": 4, "uint32": 4, "float32": 4, "int64": 8, "uint64": 8,
    "float64": 8,
}  # fmt: skip
_KINDS = {
    "bool": "u", "byte": "i", "char": "u", "octet": "u", "int8": "i", "uint8": "u",
    "int16": "i", "uint16": "u", "int32": "i", "uint32": "u", "float32": "f",
    "int64": "i", "uint64": "u", "float64": "f",
}  # fmt: skip
_PART = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)((?:\[\d+\])*)$")
_PLACEHOLDER = "structure_needs_at_least_one_member"
#: Nodetype values of rosbags (``rosbags.interfaces.Nodetype``), compared as ints.
_BASE, _NAME, _ARRAY, _SEQUENCE = 1, 2, 3, 4

Pos = int | NDArray[np.int64]


class Unsupported(Exception):  # noqa: N818 - a signal to fall back, not an error to report
    """The type (or a wanted field) cannot be decoded in bulk: use ``rosbags``."""


class _Split(Exception):  # noqa: N818 - a signal inside the walk
    """A sequence of strings or messages has different counts: walk each count apart."""

    def __init__(self, counts: NDArray[np.int64]) -> None:
        super().__init__("split")
        self.counts = counts


@dataclass(frozen=True)
class Payloads:
    """Serialised messages: ``data[starts[i] : starts[i] + sizes[i]]`` is message ``i``."""

    data: NDArray[np.uint8]
    starts: NDArray[np.int64]
    sizes: NDArray[np.int64]

    def __len__(self) -> int:
        return int(self.starts.size)

    def take(self, index: NDArray[np.intp]) -> Payloads:
        """The messages at ``index`` (same buffer)."""
        return Payloads(self.data, self.starts[index], self.sizes[index])


def merged_messages(
    batches: Iterable[tuple[int, dict[int, tuple[NDArray[np.int64], Payloads]]]],
) -> Iterator[tuple[int, int, memoryview]]:
    """``(ident, time, payload)`` of per-chunk batches, in time, then chunk, then offset order.

    ``batches`` yields ``(order, {ident: (times, payloads)})`` with ``order`` the chunk's
    place in the file (what the MCAP and ROS1 record readers' ``batches`` give).
    """
    lists = []
    for order, batch in batches:
        rows: list[tuple[int, int, int, int, memoryview]] = []
        for ident, (times, payloads) in batch.items():
            view = payloads.data.data
            starts, sizes = payloads.starts.tolist(), payloads.sizes.tolist()
            rows.extend(
                (t, order, s, ident, view[s : s + n])
                for t, s, n in zip(times.tolist(), starts, sizes, strict=True)
            )
        rows.sort(key=lambda row: (row[0], row[2]))
        lists.append(rows)
    for t, _, _, ident, payload in heapq.merge(*lists, key=lambda row: row[:3]):
        yield ident, t, payload


def _kind(desc: Any) -> int:
    return int(desc[0])


def field_kind(typestore: Typestore, msgtype: str, path: str) -> str | None:
    """``message``, ``array`` (array or sequence), ``string``, ``number`` or ``None`` (no field)."""
    desc: Any = (_NAME, msgtype)
    for part in path.split(".") if path else []:
        match = _PART.match(part)
        if match is None or _kind(desc) != _NAME:
            return None
        fields = dict(typestore.fielddefs[desc[1]][1]) if desc[1] in typestore.fielddefs else {}
        if match.group(1) not in fields:
            return None
        desc = fields[match.group(1)]
        for _ in re.findall(r"\[(\d+)\]", match.group(2)):
            if _kind(desc) not in {_ARRAY, _SEQUENCE}:
                return None
            desc = desc[1][0]
    kind = _kind(desc)
    if kind == _NAME:
        return "message"
    if kind in {_ARRAY, _SEQUENCE}:
        return "array"
    return "string" if desc[1][0] == "string" else "number"


class _Walk:
    """One pass over a type for a group of messages of one byte order."""

    def __init__(
        self, typestore: Typestore, payloads: Payloads, wanted: set[str], *, cdr: bool, big: bool
    ) -> None:
        self.typestore = typestore
        self.data = payloads.data
        self.origin = payloads.starts + (4 if cdr else 0)
        self.room = payloads.sizes - (4 if cdr else 0)  # bytes after the origin
        self.min_room = int(self.room.min()) if self.room.size else 0
        self.cdr, self.order = cdr, ">" if big else "<"
        self.wanted = wanted
        #: path -> (position, base type) of wanted numbers; strings decoded at once.
        self.found: dict[str, tuple[Pos, str]] = {}
        self.strings: dict[str, list[str]] = {}
        self.max_sequence = int(getattr(typestore, "max_sequence_length", 2**32))

    # --- reading ----------------------------------------------------------------------

    def _check(self, pos: Pos, size: int | NDArray[np.int64]) -> None:
        """Every message has ``size`` bytes at ``pos`` (LogError naming the first that has not)."""
        if isinstance(pos, int) and isinstance(size, int) and pos + size <= self.min_room:
            return
        short = np.asarray(pos + size > self.room)
        if short.any():
            first = int(np.argmax(np.broadcast_to(short, self.room.shape)))
            msg = f"message {first} is truncated or corrupt (its fields run past its end)"
            raise LogError(msg)

    def gather(self, pos: Pos, base: str) -> NDArray[Any]:
        """The ``base``-typed value at ``pos`` of every message."""
        size = _SIZES[base]
        dtype = np.dtype(f"{self.order}{_KINDS[base]}{size}")
        where = self.origin + pos
        if size == 1:
            single: NDArray[Any] = self.data[where].view(dtype)
            return single
        view = np.ndarray((self.data.size - size + 1,), dtype=dtype, buffer=self.data, strides=(1,))
        values: NDArray[Any] = view[where]
        return values

    def align(self, pos: Pos, size: int) -> Pos:
        if not self.cdr or size == 1:
            return pos
        return (pos + size - 1) & -size

    @staticmethod
    def uniform(values: NDArray[np.int64]) -> Pos:
        if values.size and int(values.min()) == int(values.max()):
            return int(values[0])
        return values

    # --- the walk -----------------------------------------------------------------------

    def message(self, msgtype: str, pos: Pos, path: str) -> Pos:
        definition = self.typestore.fielddefs.get(msgtype)
        if definition is None:
            raise Unsupported(msgtype)
        for name, desc in definition[1]:
            if not self.cdr and name == _PLACEHOLDER:  # not serialised in ROS1
                if f"{path}.{name}" if path else name in self.wanted:
                    raise Unsupported(name)
                continue
            pos = self.field(desc, pos, f"{path}.{name}" if path else name)
        return pos

    def field(self, desc: Any, pos: Pos, path: str) -> Pos:
        kind = _kind(desc)
        if kind == _NAME:
            return self.message(desc[1], pos, path)
        if kind == _BASE:
            return self.base(desc[1][0], pos, path)
        sub = desc[1][0]
        if kind == _ARRAY:
            return self.items(sub, int(desc[1][1]), pos, path)
        if kind == _SEQUENCE:
            pos = self.align(pos, 4)
            self._check(pos, 4)
            count = self.uniform(self.gather(pos, "uint32").astype(np.int64))
            pos = pos + 4
            minimum = _minimum(sub, cdr=self.cdr)
            if np.any(np.asarray(count) > self.max_sequence):
                msg = "a message has a sequence longer than the type store's maximum"
                raise LogError(msg)
            self._check(pos, count * minimum)
            if _kind(sub) == _BASE and not _is_string(sub):
                return self.numbers(sub[1][0], count, pos, path)
            if not isinstance(count, int):
                raise _Split(count)  # strings or messages, a different count per message
            return self.items(sub, count, pos, path)
        raise Unsupported(path)

    def base(self, base: str, pos: Pos, path: str) -> Pos:
        if base == "string":
            return self.string(pos, path)
        if base not in _SIZES:
            raise Unsupported(base)
        size = _SIZES[base]
        pos = self.align(pos, size)
        self._check(pos, size)
        if path in self.wanted:
            self.found[path] = (pos, base)
        return pos + size

    def string(self, pos: Pos, path: str) -> Pos:
        pos = self.align(pos, 4)
        self._check(pos, 4)
        length = self.uniform(self.gather(pos, "uint32").astype(np.int64))
        if self.cdr and np.any(np.asarray(length) < 1):
            msg = "a message has a string without its terminator (length 0)"
            raise LogError(msg)
        self._check(pos + 4, length)
        if self.cdr:
            ends = self.origin + pos + 3 + length
            if np.any(self.data[ends] != 0):
                msg = "a message has a string without its terminator"
                raise LogError(msg)
        text = length - (1 if self.cdr else 0)
        begin = self.origin + pos + 4
        if path in self.wanted:
            self.strings[path] = self.decode(begin, np.broadcast_to(text, begin.shape))
        else:
            self.check_utf8(begin, text)
        return pos + 4 + length

    def decode(self, begin: NDArray[np.int64], sizes: NDArray[np.int64]) -> list[str]:
        """The strings at ``begin`` (UTF-8, as rosbags decodes them)."""
        raw: Any = self.data.tobytes() if self.data.size < 1 << 16 else self.data.data
        try:
            return [
                bytes(raw[a : a + n]).decode()
                for a, n in zip(begin.tolist(), sizes.tolist(), strict=True)
            ]
        except UnicodeDecodeError as err:
            msg = f"a message has a string that is not UTF-8 ({err.reason})"
            raise LogError(msg) from None

    def check_utf8(self, begin: NDArray[np.int64], sizes: Pos) -> None:
        """Strings not wanted are checked, not decoded: only those with non-ASCII bytes."""
        if isinstance(sizes, int):
            if sizes == 0:
                return
            rows = max(1, (1 << 22) // sizes)  # bounded index arrays, however long the strings
            offsets = np.arange(sizes)
            wide = np.concatenate(
                [
                    np.any(self.data[begin[i : i + rows, None] + offsets] >= 0x80, axis=1)
                    for i in range(0, begin.size, rows)
                ]
            )
            suspects = np.flatnonzero(wide)
        else:
            suspects = np.arange(begin.size)
        if suspects.size:
            every = np.broadcast_to(sizes, begin.shape)
            self.decode(begin[suspects], every[suspects])

    def items(self, sub: Any, count: int, pos: Pos, path: str) -> Pos:
        """A fixed number of elements (an array, or a sequence of one count for all)."""
        if _kind(sub) == _BASE and not _is_string(sub):
            return self.numbers(sub[1][0], count, pos, path)
        for index in range(count):
            pos = self.field(sub, pos, f"{path}[{index}]")
        return pos

    def numbers(self, base: str, count: Pos, pos: Pos, path: str) -> Pos:
        """``count`` numbers of type ``base`` (aligned only where there are any)."""
        if base not in _SIZES:
            raise Unsupported(base)
        size = _SIZES[base]
        if isinstance(count, int):
            pos = self.align(pos, size) if count else pos
        else:
            pos = np.where(count > 0, self.align(pos, size), pos)
        self._check(pos, count * size)
        prefix = f"{path}["
        for want in self.wanted:
            if want.startswith(prefix) and want.endswith("]") and want[len(prefix) : -1].isdigit():
                index = int(want[len(prefix) : -1])
                if np.any(np.asarray(count) <= index):
                    raise Unsupported(want)  # the fallback names the message without it
                self.found[want] = (pos + index * size, base)
        return pos + count * size

    def finish(self, end: Pos) -> None:
        """The size check at the end of each message (as ``rosbags``)."""
        spare = self.room - end
        bad = (spare < 0) | (spare > 3) if self.cdr else spare != 0
        if np.any(bad):
            first = int(np.argmax(np.broadcast_to(bad, self.room.shape)))
            msg = f"message {first} does not match its type's size"
            raise LogError(msg)


def _minimum(sub: Any, *, cdr: bool) -> int:
    """The fewest bytes one sequence element takes (``rosbags``' sequence length check)."""
    if _is_string(sub):
        return 5 if cdr else 4
    if _kind(sub) == _BASE:
        return _SIZES.get(sub[1][0], 0)
    return 1 if cdr else 0


def _is_string(desc: Any) -> bool:
    return _kind(desc) == _BASE and desc[1][0] == "string"


def _values(walk: _Walk, path: str) -> NDArray[np.float64] | list[str]:
    if path in walk.strings:
        return walk.strings[path]
    pos, base = walk.found[path]
    values = walk.gather(pos, base)
    with np.errstate(invalid="ignore"):  # a signalling NaN of float32 stays NaN
        numbers: NDArray[np.float64] = (values != 0 if base == "bool" else values).astype(
            np.float64
        )
    return numbers


def decode_fields(
    typestore: Typestore, msgtype: str, payloads: Payloads, paths: list[str], *, ros1: bool
) -> dict[str, NDArray[np.float64] | list[str]]:
    """The values of ``paths`` in every message: float arrays, or lists of str for strings.

    ``paths`` are dotted field names with ``[i]`` indices into arrays and sequences of
    numbers. Raises :class:`Unsupported` where the type or a path is not for bulk
    decoding, :class:`LogError` for a message that ``rosbags`` would refuse.
    """
    if msgtype not in typestore.fielddefs:
        raise Unsupported(msgtype)
    for path in paths:
        if field_kind(typestore, msgtype, path) not in {"number", "string"}:
            raise Unsupported(path)
    wanted = set(paths)
    if len(payloads) == 0:
        return {path: np.empty(0) for path in paths}
    if ros1:
        return _decode_group(typestore, msgtype, payloads, wanted, cdr=False, big=False)
    flag = _encapsulation(payloads)
    if np.all(flag == flag[0]):
        return _decode_group(typestore, msgtype, payloads, wanted, cdr=True, big=not flag[0])
    return _mixed(typestore, msgtype, payloads, wanted, flag)


def _mixed(
    typestore: Typestore,
    msgtype: str,
    payloads: Payloads,
    wanted: set[str],
    flag: NDArray[np.uint8],
) -> dict[str, NDArray[np.float64] | list[str]]:
    """Messages of both byte orders: each order decoded apart, the values put back in place."""
    parts = []
    for big in (False, True):
        index = np.flatnonzero(flag == (0 if big else 1))
        group = payloads.take(index)
        parts.append((index, _decode_group(typestore, msgtype, group, wanted, cdr=True, big=big)))
    return _merge(parts, len(payloads))


def _merge(
    parts: list[tuple[NDArray[np.intp], dict[str, NDArray[np.float64] | list[str]]]], count: int
) -> dict[str, NDArray[np.float64] | list[str]]:
    """Values decoded for groups of messages (``index`` each) back in message order."""
    out: dict[str, Any] = {}
    for index, part in parts:
        for path, values in part.items():
            if isinstance(values, list):
                merged = out.setdefault(path, [""] * count)
                for i, value in zip(index.tolist(), values, strict=True):
                    merged[i] = value
            else:
                out.setdefault(path, np.empty(count))[index] = values
    return out


def _encapsulation(payloads: Payloads) -> NDArray[np.uint8]:
    """The CDR byte-order flag of every message (1 little-endian, 0 big-endian)."""
    if np.any(payloads.sizes < 4):
        first = int(np.argmax(payloads.sizes < 4))
        msg = f"message {first} is too short for a CDR header"
        raise LogError(msg)
    head = payloads.data[payloads.starts]
    flag = payloads.data[payloads.starts + 1]
    if np.any(head != 0) or np.any(flag > 1):
        first = int(np.argmax((head != 0) | (flag > 1)))
        msg = f"message {first} has an invalid or unsupported CDR encapsulation"
        raise LogError(msg)
    return flag


def _decode_group(
    typestore: Typestore,
    msgtype: str,
    payloads: Payloads,
    wanted: set[str],
    *,
    cdr: bool,
    big: bool,
) -> dict[str, NDArray[np.float64] | list[str]]:
    walk = _Walk(typestore, payloads, wanted, cdr=cdr, big=big)
    try:
        end = walk.message(msgtype, 0, "")
    except _Split as split:
        parts = []
        for count in np.unique(split.counts).tolist():
            index = np.flatnonzero(split.counts == count)
            group = payloads.take(index)
            parts.append(
                (index, _decode_group(typestore, msgtype, group, wanted, cdr=cdr, big=big))
            )
        return _merge(parts, len(payloads))
    walk.finish(end)
    return {path: _values(walk, path) for path in wanted}
