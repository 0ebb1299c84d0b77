"""A check of a ULog file's message chain before ``pyulog`` parses it.

``pyulog`` (1.3) can run forever or for hours on corrupt input, so the reader walks the
chain of message headers (``uint16 size, uint8 type``) first, at one ``struct`` call a
message, and hands ``pyulog`` only what it can parse in bounded time:

* **The endless loop.** In ``ULog._read_file_definitions``, a header that
  ``_check_packet_corruption`` calls corrupt (type 0, size 0 or size > 10000) is
  stepped over by one byte with ``seek(-2 - header.msg_size, 1)``. That assumes the
  whole payload was read; where the file ends sooner, ``read()`` returned fewer bytes
  and the seek lands ``msg_size - len(data)`` bytes *before* the header. The parser
  then walks forward byte by byte to the same header and jumps back again, forever
  (a header of size 15000 within 15000 bytes of the end is enough). The fix upstream
  is to seek back by ``2 + len(data)``, or to stop when ``len(data) < msg_size``.
* **Hours on garbage.** After a corrupt header in the data section ``pyulog`` advances
  one byte and reads a whole payload (up to 64 KiB) per byte: a large corrupt region
  costs its size times 64 KiB of reads.
* **Exponential formats.** Nested formats are flattened field by field
  (``_parse_nested_type``); ``A: B[65535] b;`` with ``B: C[65535] c;`` is 4e9 fields.

The walk keeps every intact message in place and drops, exactly where ``pyulog``
would skip or resynchronise: a header of type 0 or size 0, a type ``pyulog`` does not
read in that section, or a message running past the end of the file (everything up
to the next sync sequence is dropped, or the rest of the file when there is none), and
the subscriptions (``A``) of formats that cannot fit a ULog message (more than 65535
bytes flattened, nested deeper than :data:`MAX_DEPTH`, or recursive). Appended data
(the ``B`` message's offsets) keeps its segments, with the offsets moved to the new
positions. Every step advances, so the walk and ``pyulog``'s parse of its output are
linear in the file size.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field

__all__ = ["SYNC", "Scan", "scan"]

#: The payload of a ULog sync message (``S``).
SYNC = b"\x2f\x73\x13\x20\x25\x0c\xbb\x12"
HEADER_BYTES = 16
#: Types ``pyulog`` reads in the definitions section; ``A``, ``L``, ``C`` end it.
DEFINITION_TYPES = frozenset(b"BFIMPQ")
SECTION_END = frozenset(b"ALC")
#: Types ``pyulog`` reads in the data section.
DATA_TYPES = frozenset(b"IMPQALCDOS")
MAX_MESSAGE = 0xFFFF
MAX_DEPTH = 32
_BASE_SIZES = {
    "int8_t": 1,
    "uint8_t": 1,
    "int16_t": 2,
    "uint16_t": 2,
    "int32_t": 4,
    "uint32_t": 4,
    "int64_t": 8,
    "uint64_t": 8,
    "float": 4,
    "double": 8,
    "bool": 1,
    "char": 1,
}
_HEADER = struct.Struct("<HB")
_INSPECTED = frozenset(b"FBA")  # messages whose payload the walk reads
_PLAIN_DATA = DATA_TYPES - _INSPECTED
_APPENDED = struct.Struct("<3Q")


@dataclass
class Scan:
    """What the walk found: the bytes to parse and what was left out."""

    data: bytes
    #: Bytes of the file not handed to pyulog (corrupt regions, a cut last message).
    dropped: int = 0
    #: Subscriptions dropped for an impossible format.
    dropped_subscriptions: list[str] = field(default_factory=list)


def _format_fields(payload: bytes) -> tuple[str, list[tuple[str, int]]] | None:
    """``name`` and ``(type, count)`` of a format message, as pyulog parses it; ``None``: bad."""
    text = payload.decode("utf-8", "ignore")
    parts = text.split(":")
    if len(parts) < 2:
        return None
    fields: list[tuple[str, int]] = []
    for item in parts[1].split(";"):
        if not item:
            continue
        words = item.split(" ")
        if len(words) < 2:
            return None
        kind = words[0]
        start = kind.find("[")
        if start < 0:
            fields.append((kind, 0))
            continue
        try:
            count = int(kind[start + 1 : kind.find("]")])
        except ValueError:
            return None
        if not 0 <= count <= MAX_MESSAGE:
            return None
        fields.append((kind[:start], count))
    return parts[0], fields


class _Formats:
    """Flattened byte sizes of the formats (``None``: recursive, too deep or too big)."""

    def __init__(self) -> None:
        self.fields: dict[str, list[tuple[str, int]]] = {}
        self.sizes: dict[str, int | None] = {}

    def size(self, name: str, depth: int = 0) -> int | None:
        if name in self.sizes:
            return self.sizes[name]
        if depth > MAX_DEPTH or name not in self.fields:
            return None
        self.sizes[name] = None  # a format met again while it is sized is recursive
        total = 0
        for kind, count in self.fields[name]:
            one = _BASE_SIZES.get(kind)
            if one is None:
                one = self.size(kind, depth + 1)
                if one is None:
                    return None
            total += one * max(count, 1)
            if total > MAX_MESSAGE:
                return None
        self.sizes[name] = total
        return total


def _appended_offsets(payload: bytes) -> list[int]:
    """The appended-data offsets of a ``B`` message (empty without the flag)."""
    if len(payload) < 40 or not payload[8] & 1:
        return []
    offsets = list(_APPENDED.unpack_from(payload, 16))
    while offsets and offsets[-1] == 0:
        offsets.pop()
    return offsets


def scan(data: bytes) -> Scan:
    """The messages of ``data`` (a whole ULog file) that pyulog can parse in bounded time."""
    size = len(data)
    if size <= HEADER_BYTES:
        return Scan(data)
    walk = _Walk(data)
    walk.run()
    return walk.result()


class _Walk:
    """One pass over the message chain, keeping runs of intact messages."""

    def __init__(self, data: bytes) -> None:
        self.data = data
        self.runs: list[tuple[int, int]] = []  # [start, end) of kept bytes, in order
        self.formats = _Formats()
        self.dropped_subscriptions: list[str] = []
        self.boundaries: list[int] = []
        self.flag_at: int | None = None  # offset of the B message's payload
        self.offsets_valid = True
        self.start = HEADER_BYTES

    def drop(self, pos: int, resume: int) -> None:
        """Leave out ``[pos, resume)``."""
        self.runs.append((self.start, pos))
        self.start = resume

    def run(self) -> None:
        data, size = self.data, len(self.data)
        unpack = _HEADER.unpack_from
        plain = _PLAIN_DATA
        definitions = True
        pos = HEADER_BYTES
        limit = size
        while pos + 3 <= size:
            msg_size, msg_type = unpack(data, pos)
            end = pos + 3 + msg_size
            if msg_type in plain and msg_size and end <= limit and not definitions:
                pos = end  # the common case: a data message, nothing to check
                continue
            limit = self.boundaries[0] if self.boundaries else size
            if definitions and msg_type in SECTION_END:
                definitions = False
            known = DEFINITION_TYPES if definitions else DATA_TYPES
            if end > limit and limit < size:  # crosses into appended data: pyulog skips it
                boundary = self.boundaries.pop(0)
                self.drop(pos, boundary)
                pos = boundary
            elif end > size:  # the last message, cut: pyulog stops there too
                self.drop(pos, size)
                pos = size
            elif msg_type == 0 or msg_size == 0 or (msg_type not in known and msg_size > 10000):
                found = data.find(SYNC, pos + 1, limit)  # corrupt: resynchronise
                resume = limit if found < 0 else found + len(SYNC)
                self.drop(pos, resume)
                if found < 0 and limit < size:
                    self.boundaries.pop(0)
                pos = resume
            else:
                if msg_type not in known:  # a type pyulog skips in this section
                    self.drop(pos, end)
                elif msg_type in _INSPECTED:
                    self._message(msg_type, pos, end, definitions)
                pos = end
            limit = self.boundaries[0] if self.boundaries else size
        self.runs.append((self.start, min(pos, size)))

    def _message(self, msg_type: int, pos: int, end: int, definitions: bool) -> None:
        payload = self.data[pos + 3 : end]
        if msg_type == ord("F"):
            parsed = _format_fields(payload)
            if parsed is not None:
                self.formats.fields[parsed[0]] = parsed[1]
        elif msg_type == ord("B") and definitions and self.flag_at is None:
            self.flag_at = pos + 3
            offsets = _appended_offsets(payload)
            valid = offsets == sorted(set(offsets)) and all(
                end < o < len(self.data) for o in offsets
            )
            self.offsets_valid = valid
            self.boundaries = offsets if valid else []
        elif msg_type == ord("A") and len(payload) > 3:
            name = payload[3:].decode("utf-8", "ignore")
            if name in self.formats.fields and self.formats.size(name) is None:
                self.drop(pos, end)
                self.dropped_subscriptions.append(name)

    def result(self) -> Scan:
        data = self.data
        kept = [(a, b) for a, b in self.runs if b > a]
        total = sum(b - a for a, b in kept)
        whole = len(kept) == 1 and kept[0] == (HEADER_BYTES, len(data))
        appended = self.flag_at is not None and bool(data[self.flag_at + 8] & 1)
        if whole and (self.offsets_valid or not appended):
            return Scan(data, 0, self.dropped_subscriptions)
        out = bytearray(data[:HEADER_BYTES])
        moved: dict[int, int] = {}
        flag_at = None
        for a, b in kept:
            moved[a] = len(out)
            if self.flag_at is not None and a <= self.flag_at < b:
                flag_at = len(out) + self.flag_at - a
            out += data[a:b]
        if flag_at is not None and flag_at + 40 <= len(out) and appended:
            old = (
                _appended_offsets(bytes(out[flag_at : flag_at + 40])) if self.offsets_valid else []
            )
            new = [moved.get(offset, 0) for offset in old]
            if 0 in new or not self.offsets_valid:
                new = []  # a segment lost: read the rest in order
            _APPENDED.pack_into(out, flag_at + 16, *(new + [0] * (3 - len(new))))
        return Scan(bytes(out), len(data) - HEADER_BYTES - total, self.dropped_subscriptions)
