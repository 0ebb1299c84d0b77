r"""CSV logs: a header row, one time column, one column per signal.

The delimiter (``,``, ``;``, tab, ``|``) is detected from the header unless given
(``delimiter`` option, one character). The time column is the first of ``t``, ``time``,
``timestamp``, ``time_s``, ``t_s``, ``time_ms``, ``time_us``, ``time_ns``,
``timestamp_us`` (any case), or the one named by the ``time_column`` option. Its unit
comes from the ``time_unit`` option (``s``, ``ms``, ``us``, ``ns``), else from a suffix
of its name (``_ms``, ``_us``, ``_ns``, ``_s``), else seconds. Empty cells are NaN;
blank lines are skipped. Lines end in ``\n``, ``\r\n`` or a lone ``\r`` (old Mac files),
mixed as they come. Every header column has a name, none twice.

The file is read column-wise in blocks of about :data:`BLOCK_BYTES`: each block's
cells are split at C speed and converted one column at a time into float64 arrays, so
memory is the numbers (8 bytes a cell, less than the text) plus one block. A cell that
is not a number is kept as text beside its column (the ``mrft`` marker holds loop
names); a channel that reads such a column as numbers is a :class:`LogError` naming the
line and the column of the first one.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from dnnmrft_cli.logs.base import LogError, LogReader, Source, TopicInfo, log_file_size
from dnnmrft_cli.logs.fields import loop_code
from dnnmrft_cli.loops import MARKER_CODES

__all__ = ["BLOCK_BYTES", "MAX_COLUMNS", "MAX_LINE_BYTES", "CsvReader"]

TIME_COLUMNS = (
    "t",
    "time",
    "timestamp",
    "time_s",
    "t_s",
    "time_ms",
    "time_us",
    "time_ns",
    "timestamp_us",
    "timestamp_ns",
)
UNITS = {"s": 1e9, "ms": 1e6, "us": 1e3, "ns": 1.0}
DELIMITERS = (",", ";", "\t", "|")
#: Bytes read and converted at a time.
BLOCK_BYTES = 1 << 20
#: The longest line accepted [bytes] (a file without line breaks is not a CSV log).
MAX_LINE_BYTES = 1 << 20
#: The most columns accepted (each costs a little per block, whatever its size).
MAX_COLUMNS = 4096
_BOM = b"\xef\xbb\xbf"


@dataclass
class _Column:
    """One signal column: numbers (NaN where empty or text) and its text cells."""

    name: str
    parts: list[NDArray[np.float64]] = field(default_factory=list)
    text_rows: list[NDArray[np.int64]] = field(default_factory=list)
    text_values: list[str] = field(default_factory=list)
    numbers: NDArray[np.float64] = field(default_factory=lambda: np.empty(0))
    rows: NDArray[np.int64] = field(default_factory=lambda: np.empty(0, dtype=np.int64))

    def add(self, cells: list[str], first_row: int) -> None:
        numbers, rows, texts = _convert(cells)
        self.parts.append(numbers)
        if rows.size:
            self.text_rows.append(rows + first_row)
            self.text_values.extend(texts)

    def finish(self) -> None:
        self.numbers = np.concatenate(self.parts) if self.parts else np.empty(0)
        self.parts = []
        if self.text_rows:
            self.rows = np.concatenate(self.text_rows)
        self.text_rows = []

    @property
    def is_text(self) -> bool:
        return self.rows.size > 0

    def cell(self, row: int) -> Any:
        """The value of one row as read: its text, else the number."""
        where = int(np.searchsorted(self.rows, row))
        if where < self.rows.size and int(self.rows[where]) == row:
            return self.text_values[where]
        return float(self.numbers[row])


def _convert(cells: list[str]) -> tuple[NDArray[np.float64], NDArray[np.int64], list[str]]:
    """Cells as numbers (NaN for empty and text), and the rows and texts of text cells."""
    try:
        return np.array(cells, dtype=np.float64), np.empty(0, dtype=np.int64), []
    except ValueError:
        pass
    value: dict[str, float] = {}
    text: dict[str, str] = {}
    for cell in set(cells):  # a marker column repeats a few values: each is parsed once
        stripped = cell.strip()
        try:
            value[cell] = float(stripped) if stripped else math.nan
        except ValueError:
            value[cell] = math.nan
            text[cell] = stripped
    numbers = np.fromiter(map(value.__getitem__, cells), dtype=np.float64, count=len(cells))
    if not text:
        return numbers, np.empty(0, dtype=np.int64), []
    is_text = np.fromiter(map(text.__contains__, cells), dtype=bool, count=len(cells))
    rows = np.flatnonzero(is_text).astype(np.int64)
    return numbers, rows, [text[cells[i]] for i in rows.tolist()]


@dataclass
class CsvReader(LogReader):
    """Reader of CSV logs (options: ``delimiter``, ``time_column``, ``time_unit``)."""

    format: ClassVar[str] = "csv"

    def open(self) -> None:
        """Read the file column-wise; :class:`LogError` for anything that is not a CSV log."""
        log_file_size(self.path)
        delimiter = _chosen_delimiter(self.options.get("delimiter"))
        try:
            with self.path.open("rb") as handle:
                self._read(handle, delimiter)
        except OSError as err:
            msg = f"cannot read {self.path}: {err.strerror or err}"
            raise LogError(msg) from err

    def _read(self, handle: Any, delimiter: str | None) -> None:
        blocks = _blocks(handle, self.path.name)
        header_line: str | None = None
        line = 0
        pending: list[str] = []
        for first_line, lines in blocks:
            line = first_line
            if header_line is None:
                for k, text in enumerate(lines):
                    if text.strip():
                        header_line, pending, line = text, lines[k + 1 :], first_line + k + 1
                        break
                if header_line is None:
                    continue
                delimiter = delimiter or _delimiter(header_line, line - 1, self.path.name)
                self._start(header_line, line - 1, delimiter)
                self._add(pending, line, delimiter)
                continue
            self._add(lines, line, delimiter or ",")
        if header_line is None:
            msg = f"{self.path}: no header row"
            raise LogError(msg)
        self._finish()

    def _start(self, header_line: str, line: int, delimiter: str) -> None:
        """The header (file line ``line``): one named column each, no name twice."""
        header = [name.strip() for name in _rows([header_line], [line], delimiter, self.path)[0]]
        if len(header) > MAX_COLUMNS:
            msg = f"{self.path}: {len(header)} columns; CSV logs of up to {MAX_COLUMNS} are read"
            raise LogError(msg)
        if "" in header:
            msg = (
                f"{self.path}: line {line} (the header): column {header.index('') + 1} of "
                f"{len(header)} has no name"
            )
            raise LogError(msg)
        if len(set(header)) != len(header):
            twice = next(name for k, name in enumerate(header) if name in header[:k])
            msg = f"{self.path}: line {line} (the header): repeated column name '{_short(twice)}'"
            raise LogError(msg)
        self._header = header
        self._time_name = _time_column(header, self.options.get("time_column"), self.path.name)
        self._all = {name: _Column(name) for name in header}
        self._lines: list[NDArray[np.int64]] = []
        self._count = 0

    def _add(self, lines: list[str], first_line: int, delimiter: str) -> None:
        """One block of lines (``first_line``: the file line number of ``lines[0]``)."""
        numbers = np.arange(first_line, first_line + len(lines), dtype=np.int64)
        blank = [k for k, text in enumerate(lines) if not text.strip()]
        if blank:
            lines = [text for text in lines if text.strip()]
            numbers = np.delete(numbers, blank)
        if not lines:
            return
        width = len(self._header)
        rows = _split(lines, delimiter, width)
        if rows is None:
            table = _rows(lines, numbers.tolist(), delimiter, self.path)
            for k, row in enumerate(table):
                if len(row) != width:
                    msg = (
                        f"{self.path}: line {int(numbers[k])} has {len(row)} fields, "
                        f"the header {width}"
                    )
                    raise LogError(msg)
            cells = [cell for row in table for cell in row]
        else:
            bad, cells = rows
            if bad is not None:
                count = lines[bad].count(delimiter) + 1
                msg = (
                    f"{self.path}: line {int(numbers[bad])} has {count} fields, the header {width}"
                )
                raise LogError(msg)
        for j, name in enumerate(self._header):
            self._all[name].add(cells[j::width], self._count)
        self._lines.append(numbers)
        self._count += len(lines)

    def _finish(self) -> None:
        if self._count == 0:
            msg = f"{self.path}: a header but no data rows"
            raise LogError(msg)
        self._line = np.concatenate(self._lines)
        for column in self._all.values():
            column.finish()
        time = self._all.pop(self._time_name)
        if time.is_text:
            line = int(self._line[time.rows[0]])
            msg = (
                f"{self.path}: time column '{self._time_name}' is not numeric: "
                f"line {line} holds '{_short(time.text_values[0])}'"
            )
            raise LogError(msg)
        seconds = time.numbers
        if not np.all(np.isfinite(seconds)):
            line = int(self._line[int(np.argmax(~np.isfinite(seconds)))])
            msg = (
                f"{self.path}: time column '{self._time_name}' has empty or NaN cells (line {line})"
            )
            raise LogError(msg)
        scale = _time_scale(self._time_name, self.options.get("time_unit"))
        with np.errstate(over="ignore"):
            stamps = np.round(seconds * scale)
        if not np.all(np.abs(stamps) < 2.0**63):
            msg = f"{self.path}: time column '{self._time_name}' holds times beyond 292 years"
            raise LogError(msg)
        self._t_ns = stamps.astype(np.int64)
        self._columns = self._all

    def topics(self) -> list[TopicInfo]:
        """One entry per signal column (type ``float``, or ``text`` when a cell is text)."""
        span = float(self._t_ns[-1] - self._t_ns[0]) * 1e-9
        rate = (self._t_ns.size - 1) / span if span > 0 else 0.0
        return [
            TopicInfo(name, "text" if column.is_text else "float", self._count, rate)
            for name, column in self._columns.items()
        ]

    def start_ns(self) -> int:
        """The first time stamp."""
        return int(self._t_ns.min())

    def duration_s(self) -> float:
        """Last minus first time stamp."""
        return float(self._t_ns.max() - self._t_ns.min()) * 1e-9

    def messages(self, topics: set[str] | None = None) -> Iterator[tuple[str, int, Any]]:
        """One ``("", t_ns, row)`` per data row; ``row`` maps column names to values.

        Values are floats (NaN for an empty cell), or the cell's text where it is not a
        number.
        """
        del topics
        columns = list(self._columns.values())
        for k, t_ns in enumerate(self._t_ns.tolist()):
            yield (
                "",
                t_ns,
                {c.name: c.cell(k) if c.is_text else float(c.numbers[k]) for c in columns},
            )

    def extract_sources(
        self, sources: dict[str, Source]
    ) -> dict[str, tuple[NDArray[np.int64], NDArray[np.float64]]]:
        """Whole columns at once."""
        out: dict[str, tuple[NDArray[np.int64], NDArray[np.float64]]] = {}
        for name, source in sources.items():
            column = self._columns[source.field]
            if source.transform == "loop_name":
                values = _loop_codes(column)
            elif source.transform is not None:
                msg = (
                    f"channel {name}: the transform {source.transform} needs a quaternion, "
                    f"and a CSV column '{source.field}' holds one number a row"
                )
                raise LogError(msg)
            elif column.is_text:
                line = int(self._line[column.rows[0]])
                msg = (
                    f"{self.path}: line {line}, column '{column.name}': "
                    f"'{_short(column.text_values[0])}' is not a number (channel {name})"
                )
                raise LogError(msg)
            elif source.scale == 1.0 and source.offset == 0.0:
                values = column.numbers
            else:
                values = column.numbers * source.scale + source.offset
            out[name] = (self._t_ns, values)
        return out


def _loop_codes(column: _Column) -> NDArray[np.float64]:
    """The ``loop_name`` transform of a column: loop codes (0 for none or unknown)."""
    numbers = column.numbers
    with np.errstate(invalid="ignore"):
        whole = np.trunc(numbers)  # as loop_code: int() of the number
        known = np.isfinite(whole) & (whole >= 0) & (whole <= len(MARKER_CODES))
    codes = np.where(known, whole, 0.0)
    if column.is_text:
        named = {text: float(loop_code(text)) for text in set(column.text_values)}
        codes[column.rows] = [named[text] for text in column.text_values]
    return codes


def _rows(lines: list[str], numbers: list[int], delimiter: str, path: Any) -> list[list[str]]:
    """``lines`` (file lines ``numbers``) split by :mod:`csv`; its errors name the line."""
    rows: list[list[str]] = []
    try:
        for row in csv.reader(lines, delimiter=delimiter):
            rows.append(row)  # noqa: PERF402 (the count so far names the bad line)
    except csv.Error as err:
        msg = f"{path}: line {numbers[len(rows)]}: {err}"
        raise LogError(msg) from err
    return rows


def _short(text: str) -> str:
    return text if len(text) <= 40 else text[:37] + "..."


def _split(lines: list[str], delimiter: str, width: int) -> tuple[int | None, list[str]] | None:
    """The cells of unquoted lines, row after row, and the first line of another width.

    ``None`` when a line holds a quote: the :mod:`csv` module reads those.
    """
    if any('"' in text for text in lines):
        return None
    counts = [text.count(delimiter) for text in lines]
    if counts.count(width - 1) != len(counts):
        return next(k for k, c in enumerate(counts) if c != width - 1), []
    cells = delimiter.join(lines).split(delimiter)
    return None, cells


def _blocks(handle: Any, name: str) -> Iterator[tuple[int, list[str]]]:
    """Blocks of whole lines (without line ends) and the line number of each block's first."""
    carry = b""
    line = 1
    first = True
    while True:
        chunk = handle.read(BLOCK_BYTES)
        data = carry + chunk
        if first:
            data = data.removeprefix(_BOM)
            first = False
        end = _last_line_end(data) if chunk else len(data)
        if end == 0 and len(data) > MAX_LINE_BYTES:
            msg = f"{name}: line {line} is longer than {MAX_LINE_BYTES >> 20} MiB (not a CSV log)"
            raise LogError(msg)
        whole, carry = data[:end], data[end:]
        if whole:
            try:
                text = whole.decode("utf-8")
            except UnicodeDecodeError as err:
                before = whole[: err.start]
                where = line + before.count(b"\n") + before.count(b"\r") - before.count(b"\r\n")
                msg = f"{name}: line {where} is not UTF-8 text"
                raise LogError(msg) from err
            lines = text.replace("\r\n", "\n").replace("\r", "\n").split("\n")
            if lines[-1] == "":
                lines.pop()
            yield line, lines
            line += len(lines)
        if not chunk:
            return


def _last_line_end(data: bytes) -> int:
    r"""Where the last whole line of ``data`` ends (after its ``\n``, ``\r\n`` or ``\r``).

    A ``\r`` that ends ``data`` may be the first half of a ``\r\n`` cut by the block: it
    waits for the next block.
    """
    search = data[:-1] if data.endswith(b"\r") else data
    return max(search.rfind(b"\n"), search.rfind(b"\r")) + 1


def _chosen_delimiter(delimiter: Any) -> str | None:
    if delimiter is None or delimiter == "":
        return None
    if not isinstance(delimiter, str) or len(delimiter) != 1 or delimiter in '"\r\n':
        msg = (
            "the CSV delimiter must be one character other than a quote or a line break, "
            f"not {delimiter!r}"
        )
        raise LogError(msg)
    return delimiter


def _delimiter(header: str, line: int, name: str) -> str:
    counts = {d: header.count(d) for d in DELIMITERS}
    best = max(counts, key=lambda d: counts[d])
    if counts[best] == 0:
        msg = (
            f"{name}: line {line} (the header): cannot find the delimiter "
            "(expected , ; tab or |)"
        )
        raise LogError(msg)
    return best


def _time_column(header: list[str], chosen: str | None, name: str) -> str:
    if chosen is not None:
        if chosen not in header:
            msg = f"{name}: no column '{chosen}' (columns: {', '.join(header)})"
            raise LogError(msg)
        return chosen
    lowered = {h.lower(): h for h in header}
    for candidate in TIME_COLUMNS:
        if candidate in lowered:
            return lowered[candidate]
    expected, found = ", ".join(TIME_COLUMNS), ", ".join(header)
    msg = f"{name}: no time column (expected one of {expected}; columns: {found})"
    raise LogError(msg)


def _time_scale(column: str, unit: str | None) -> float:
    if unit is not None:
        if unit not in UNITS:
            msg = f"time unit must be one of {', '.join(UNITS)}, not '{unit}'"
            raise LogError(msg)
        return UNITS[unit]
    lowered = column.lower()
    for suffix in ("ms", "us", "ns", "s"):
        if lowered.endswith(f"_{suffix}"):
            return UNITS[suffix]
    return UNITS["s"]
