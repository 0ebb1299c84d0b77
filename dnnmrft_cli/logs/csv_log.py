"""CSV logs: a header row, one time column, one column per signal.

The delimiter (``,``, ``;``, tab, ``|``) is detected from the header unless given
(``delimiter`` option). The time column is the first of ``t``, ``time``, ``timestamp``,
``time_s``, ``t_s``, ``time_ms``, ``time_us``, ``time_ns``, ``timestamp_us`` (any case),
or the one named by the ``time_column`` option. Its unit comes from the ``time_unit``
option (``s``, ``ms``, ``us``, ``ns``), else from a suffix of its name (``_ms``, ``_us``,
``_ns``, ``_s``), else seconds. Empty cells are NaN; a column that is not numeric is
kept as text (the ``mrft`` marker holds loop names).
"""

from __future__ import annotations

import csv
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from dnnmrft_cli.logs.base import LogError, LogReader, Source, TopicInfo
from dnnmrft_cli.logs.fields import apply_transform

__all__ = ["CsvReader"]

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


@dataclass
class CsvReader(LogReader):
    """Reader of CSV logs (options: ``delimiter``, ``time_column``, ``time_unit``)."""

    format: ClassVar[str] = "csv"

    def open(self) -> None:
        """Parse the whole file (CSV logs are small next to bags)."""
        try:
            text = self.path.read_text(encoding="utf-8-sig")
        except (OSError, UnicodeDecodeError) as err:
            msg = f"cannot read {self.path} as text: {err}"
            raise LogError(msg) from err
        lines = text.splitlines()
        if not lines or not lines[0].strip():
            msg = f"{self.path}: no header row"
            raise LogError(msg)
        delimiter = self.options.get("delimiter") or _delimiter(lines[0])
        rows = list(csv.reader(lines, delimiter=delimiter))
        header = [name.strip() for name in rows[0]]
        if len(set(header)) != len(header):
            msg = f"{self.path}: repeated column names in the header"
            raise LogError(msg)
        body = [row for row in rows[1:] if any(cell.strip() for cell in row)]
        for number, row in enumerate(body, start=2):
            if len(row) != len(header):
                msg = f"{self.path}: line {number} has {len(row)} fields, the header {len(header)}"
                raise LogError(msg)
        if not body:
            msg = f"{self.path}: a header but no data rows"
            raise LogError(msg)
        time_name = _time_column(header, self.options.get("time_column"), self.path.name)
        columns = {name: [row[i].strip() for row in body] for i, name in enumerate(header)}
        scale = _time_scale(time_name, self.options.get("time_unit"))
        try:
            seconds = np.array([float(v) if v else np.nan for v in columns.pop(time_name)])
        except ValueError as err:
            msg = f"{self.path}: time column '{time_name}' is not numeric ({err})"
            raise LogError(msg) from err
        if not np.all(np.isfinite(seconds)):
            msg = f"{self.path}: time column '{time_name}' has empty or NaN cells"
            raise LogError(msg)
        self._t_ns = np.round(seconds * scale).astype(np.int64)
        self._columns: dict[str, NDArray[np.float64] | list[str]] = {
            name: _numeric(values) for name, values in columns.items()
        }

    def topics(self) -> list[TopicInfo]:
        """One entry per signal column (type ``float`` or ``text``)."""
        span = float(self._t_ns[-1] - self._t_ns[0]) * 1e-9
        rate = (self._t_ns.size - 1) / span if span > 0 else 0.0
        return [
            TopicInfo(name, "text" if isinstance(v, list) else "float", len(v), rate)
            for name, v in self._columns.items()
        ]

    def start_ns(self) -> int:
        """The first time stamp."""
        return int(self._t_ns.min())

    def duration_s(self) -> float:
        """Last minus first time stamp."""
        return float(self._t_ns.max() - self._t_ns.min()) * 1e-9

    def messages(self, topics: set[str] | None = None) -> Iterator[tuple[str, int, Any]]:
        """One ``("", t_ns, row)`` per data row; ``row`` maps column names to values."""
        del topics
        names = list(self._columns)
        for k, t_ns in enumerate(self._t_ns.tolist()):
            yield "", t_ns, {name: self._columns[name][k] for name in names}

    def extract_sources(
        self, sources: dict[str, Source]
    ) -> dict[str, tuple[NDArray[np.int64], NDArray[np.float64]]]:
        """Whole columns at once."""
        out: dict[str, tuple[NDArray[np.int64], NDArray[np.float64]]] = {}
        for name, source in sources.items():
            column = self._columns[source.field]
            if isinstance(column, list) or source.transform is not None:
                values = np.array([apply_transform(v, source) for v in _cells(column)])
            else:
                values = column * source.scale + source.offset
            out[name] = (self._t_ns, values)
        return out


def _cells(column: NDArray[np.float64] | list[str]) -> list[Any]:
    return column if isinstance(column, list) else column.tolist()


def _delimiter(header: str) -> str:
    counts = {d: header.count(d) for d in DELIMITERS}
    best = max(counts, key=lambda d: counts[d])
    if counts[best] == 0:
        msg = "cannot find the delimiter in the header (expected , ; tab or |)"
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


def _numeric(values: list[str]) -> NDArray[np.float64] | list[str]:
    try:
        return np.array([float(v) if v else np.nan for v in values])
    except ValueError:
        return values
