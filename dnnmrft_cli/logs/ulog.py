"""PX4 ULog files (``.ulg``) through ``pyulog``.

Topics are the logged uORB topics (the names of the ULog data messages). A topic logged
in several instances (``multi_id``) is named ``name`` for instance 0 and ``name.N`` for
instance ``N`` (``vehicle_local_position``, ``vehicle_local_position.1``). Fields are
named as ``pyulog`` names them: ``timestamp``, ``x``, array elements ``q[0]`` ...
``q[3]``, ``xyz[2]``, ``control[0]``, nested members ``previous.x``. Message times are
the ``timestamp`` field (µs since boot), returned in ns; channel times count from the
header's timestamp (the start of logging). :class:`TopicInfo` ``type`` is the ULog
message format name.

:meth:`UlogReader.extract_sources` reads whole pyulog arrays (no per-message work):
a plain field is its column, a quaternion transform reads ``field[0..3]`` (``order =
"wxyz"`` for PX4's ``q`` and ``q_d``) vectorised. :meth:`UlogReader.messages` yields one
nested dict per message (``row["q"][0]``, ``row["previous"]["x"]``) in time order.
"""

from __future__ import annotations

import io
import re
from collections.abc import Iterator
from dataclasses import dataclass, field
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
from dnnmrft_cli.logs.ulog_scan import scan

__all__ = ["UlogReader", "quaternion_angles"]

#: Transforms computed on whole arrays; any other goes through :meth:`UlogReader.messages`.
VECTOR_TRANSFORMS = ("quaternion_roll", "quaternion_pitch", "quaternion_yaw")
_KEY = re.compile(r"\[(\d+)\]|\.?([^.\[\]]+)")

Series = tuple[NDArray[np.int64], NDArray[np.float64]]


def quaternion_angles(
    transform: str,
    w: NDArray[np.float64],
    x: NDArray[np.float64],
    y: NDArray[np.float64],
    z: NDArray[np.float64],
) -> NDArray[np.float64]:
    """Roll, pitch or yaw [rad] of unit quaternions ``w + xi + yj + zk`` (ZYX Euler angles).

    The same formulas as :func:`dnnmrft_cli.logs.fields.apply_transform`, on arrays.
    """
    if transform == "quaternion_roll":
        return np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    if transform == "quaternion_pitch":
        return np.arcsin(np.clip(2 * (w * y - z * x), -1.0, 1.0))
    return np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def _parameters(ulog: Any) -> ReaderParameters | str:
    """``(initial, changes)`` of a parsed ULog, or why they cannot be read (never raises)."""
    try:
        initial = {str(k): float(v) for k, v in ulog.initial_parameters.items()}
        later = [(int(t) * 1000, str(k), float(v)) for t, k, v in ulog.changed_parameters]
    except (TypeError, ValueError, OverflowError) as err:
        return f"the ULog's parameters cannot be read ({error_text(err)})"
    return fold_parameters(initial, later)


def _path_keys(name: str) -> list[str | int]:
    """``heartbeats[0].timestamp`` -> ``["heartbeats", 0, "timestamp"]``."""
    keys: list[str | int] = []
    for index, member in _KEY.findall(name):
        keys.append(int(index) if index else member)
    return keys


def _row_tree(names: list[str]) -> dict[str | int, Any]:
    """Nested layout of a topic's flat pyulog field names (leaves: the flat name)."""
    tree: dict[str | int, Any] = {}
    for name in names:
        node = tree
        keys = _path_keys(name)
        for key in keys[:-1]:
            child = node.setdefault(key, {})
            if not isinstance(child, dict):  # a scalar and a member of the same name
                break
            node = child
        else:
            node.setdefault(keys[-1], name)
    return tree


def _build(node: dict[str | int, Any], columns: dict[str, list[Any]], i: int) -> Any:
    """The value of one message at ``node``: dicts for structs, lists for arrays."""
    items = [
        (key, _build(child, columns, i) if isinstance(child, dict) else columns[child][i])
        for key, child in node.items()
    ]
    if items and all(isinstance(key, int) for key, _ in items):
        items.sort(key=lambda kv: kv[0])
        return [value for _, value in items]
    return {str(key): value for key, value in items}


@dataclass
class _Topic:
    name: str
    type: str
    data: dict[str, NDArray[Any]]
    t_ns: NDArray[np.int64]


@dataclass
class UlogReader(LogReader):
    """Reader of PX4 ULog files (``pyulog.ULog``; the whole file is parsed on open)."""

    format: ClassVar[str] = "ulog"
    _topics: dict[str, _Topic] = field(default_factory=dict, init=False, repr=False)
    _opened: bool = field(default=False, init=False, repr=False)
    _start_ns: int = field(default=0, init=False, repr=False)
    _parameters: ReaderParameters | str = field(default=({}, ()), init=False, repr=False)

    def open(self) -> None:
        """Parse the file; :class:`LogError` when it is not ULog or holds no data."""
        if self._opened:
            return
        try:
            import pyulog  # type: ignore[import-untyped]
        except ImportError as err:  # pragma: no cover - pyulog is a core dependency
            msg = "reading ULog files needs pyulog (pip install pyulog)"
            raise LogError(msg) from err
        log_file_size(self.path)
        try:
            content = self.path.read_bytes()
        except OSError as err:
            msg = f"cannot read {self.path}: {err.strerror or err}"
            raise LogError(msg) from err
        checked = scan(content)  # pyulog can loop forever on some corrupt files
        del content
        try:
            with silenced():
                ulog = pyulog.ULog(io.BytesIO(checked.data))
        except Exception as err:  # pyulog raises anything on corrupt input
            msg = f"{self.path}: not a readable ULog file ({error_text(err)})"
            raise LogError(msg) from err
        topics: dict[str, _Topic] = {}
        for data in ulog.data_list:
            columns: dict[str, NDArray[Any]] = dict(data.data)
            stamps = columns.get("timestamp")
            if stamps is None or len(stamps) == 0:
                continue
            name = data.name if data.multi_id == 0 else f"{data.name}.{data.multi_id}"
            t_ns = np.asarray(stamps, dtype=np.int64) * 1000
            previous = topics.get(name)
            if previous is not None and set(previous.data) == set(columns):
                # The same instance subscribed twice: one topic, in time order.
                order = np.argsort(np.concatenate([previous.t_ns, t_ns]), kind="stable")
                columns = {
                    k: np.concatenate([previous.data[k], columns[k]])[order] for k in columns
                }
                t_ns = np.concatenate([previous.t_ns, t_ns])[order]
            elif previous is not None:
                continue
            topics[name] = _Topic(name, data.name, columns, t_ns)
        if not topics:
            detail = "corrupt" if getattr(ulog, "file_corruption", False) else "truncated?"
            msg = f"{self.path}: the ULog file holds no data messages ({detail})"
            raise LogError(msg)
        self._topics = topics
        self._parameters = _parameters(ulog)
        first = min(int(t.t_ns.min()) for t in topics.values())
        last = max(int(t.t_ns.max()) for t in topics.values())
        header = int(getattr(ulog, "start_timestamp", 0) or 0) * 1000
        self._start_ns = header if 0 < header <= last else first
        self._opened = True

    def close(self) -> None:
        """Drop the parsed arrays."""
        self._topics = {}
        self._parameters = ({}, ())
        self._opened = False

    def parameters(self) -> ReaderParameters:
        """The ULog's parameters: the definitions' ``P`` messages, and those logged later.

        Initial values are what PX4 wrote before the data (every parameter it has);
        changes are the ``P`` messages among the data (pyulog's ``changed_parameters``),
        timed by the last data timestamp before them [ns]. Integer parameters become
        floats.
        """
        self.open()
        if isinstance(self._parameters, str):
            raise LogError(self._parameters)
        return self._parameters

    def _topic(self, name: str) -> _Topic:
        self.open()
        try:
            return self._topics[name]
        except KeyError:
            msg = f"{self.path}: no topic '{name}' (the log has {', '.join(sorted(self._topics))})"
            raise LogError(msg) from None

    def topics(self) -> list[TopicInfo]:
        """Every logged topic instance with its message count and mean rate."""
        self.open()
        infos = []
        for topic in self._topics.values():
            n = topic.t_ns.size
            span = (int(topic.t_ns[-1]) - int(topic.t_ns[0])) * 1e-9 if n > 1 else 0.0
            rate = (n - 1) / span if span > 0 else 0.0
            infos.append(TopicInfo(topic.name, topic.type, n, rate))
        return infos

    def fields(self, topic: str) -> list[str]:
        """The flat pyulog field names of ``topic`` (``timestamp``, ``q[0]``, ...)."""
        return list(self._topic(topic).data)

    def has_field(self, topic: str, path: str) -> bool:
        """True when ``path`` (``x``, ``q`` for ``q[0..3]``, ``control[3]``) is in ``topic``."""
        self.open()
        if topic not in self._topics:
            return False
        names = self._topics[topic].data
        return path in names or any(n.startswith((f"{path}[", f"{path}.")) for n in names)

    def start_ns(self) -> int:
        """The log's start [ns]: the header timestamp, when logging began.

        PX4 also logs the last known message of rarely published topics when it
        subscribes to them, so a few messages may carry earlier timestamps (their
        channel times are then negative).
        """
        self.open()
        return self._start_ns

    def duration_s(self) -> float:
        """From the log's start to the latest message timestamp [s]."""
        self.open()
        last = max(int(t.t_ns.max()) for t in self._topics.values())
        return (last - self._start_ns) * 1e-9

    def messages(self, topics: set[str] | None = None) -> Iterator[tuple[str, int, Any]]:
        """Yield ``(topic, t_ns, row)`` in time order; ``row`` is a nested dict."""
        self.open()
        names = [n for n in self._topics if topics is None or n in topics]
        if not names:
            return
        times = np.concatenate([self._topics[n].t_ns for n in names])
        which = np.concatenate(
            [np.full(self._topics[n].t_ns.size, k, dtype=np.int64) for k, n in enumerate(names)]
        )
        index = np.concatenate([np.arange(self._topics[n].t_ns.size) for n in names])
        order = np.argsort(times, kind="stable")
        trees = [_row_tree(list(self._topics[n].data)) for n in names]
        columns = [{k: v.tolist() for k, v in self._topics[n].data.items()} for n in names]
        for position in order.tolist():
            k = int(which[position])
            yield names[k], int(times[position]), _build(trees[k], columns[k], int(index[position]))

    def extract_sources(self, sources: dict[str, Source]) -> dict[str, Series] | None:
        """Whole-array extraction: ``{name: (t_ns, values)}``.

        A field the topic lacks gives an empty series (the channel is then reported
        missing); a transform other than the quaternion angles is applied message by
        message through :meth:`messages`.
        """
        self.open()
        out: dict[str, Series] = {}
        for name, source in sources.items():
            topic = self._topic(source.topic)
            values = self._vector(topic, source)
            if values is None:
                if not self.has_field(source.topic, source.field):
                    out[name] = (np.empty(0, dtype=np.int64), np.empty(0))
                    continue
                out[name] = stream_source_series(self, source)
                continue
            out[name] = (topic.t_ns.copy(), values * source.scale + source.offset)
        return out

    def _vector(self, topic: _Topic, source: Source) -> NDArray[np.float64] | None:
        data = topic.data
        if source.transform is None:
            column = data.get(source.field)
            if column is None or column.dtype.kind not in "biuf":
                return None
            return np.asarray(column, dtype=np.float64)
        if source.transform in VECTOR_TRANSFORMS:
            parts = [data.get(f"{source.field}[{i}]") for i in range(4)]
            if any(p is None for p in parts) or f"{source.field}[4]" in data:
                return None
            with np.errstate(invalid="ignore", over="ignore"):  # corrupt values become NaN/inf
                q = [np.asarray(p, dtype=np.float64) for p in parts]
            w, x, y, z = q if source.order == "wxyz" else (q[3], q[0], q[1], q[2])
            return quaternion_angles(source.transform, w, x, y, z)
        return None
