"""The reader protocol every log format implements, and what reading produces.

Readers stream at the bottom: :meth:`LogReader.messages` yields ``(topic, t_ns, message)``
with integer-nanosecond timestamps and the decoded message (an object with attributes,
a dict, or a row mapping; :func:`dnnmrft_cli.logs.fields.get_field` reads all of
them). Channels are assembled from the stream by :func:`dnnmrft_cli.logs.extract.extract`
with one conversion to float arrays per channel at the end. Formats whose library hands
out whole arrays (ULog, DataFlash) may override :meth:`LogReader.extract_sources`.
"""

from __future__ import annotations

import contextlib
import io
import math
import stat
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType, TracebackType
from typing import Any, ClassVar, Self

import numpy as np
from numpy.typing import NDArray

from dnnmrft_cli.errors import DnnMrftError
from dnnmrft_cli.staging import file_kind

__all__ = [
    "CONVERSIONS",
    "MAX_LOG_BYTES",
    "Channel",
    "LogError",
    "LogReader",
    "MissingDefinitionError",
    "ParameterChange",
    "ReaderParameters",
    "Source",
    "TopicInfo",
    "error_text",
    "fold_parameters",
    "log_file_size",
    "map_file",
    "silenced",
]

#: The largest log file a reader accepts [bytes] (4 GiB); a larger one is refused before
#: anything is read (readers hold a log's columns in memory).
MAX_LOG_BYTES = 4 << 30


@contextlib.contextmanager
def silenced() -> Iterator[None]:
    """Swallow what a parsing library prints to stdout or stderr while it reads a log."""
    sink = io.StringIO()
    with contextlib.redirect_stdout(sink), contextlib.redirect_stderr(sink):
        yield


def error_text(err: BaseException) -> str:
    """A library's exception as ``Type: message`` on one line (for :class:`LogError`)."""
    text = " ".join(str(err).split())
    return f"{type(err).__name__}: {text}" if text else type(err).__name__


class LogError(DnnMrftError):
    """A log cannot be read: missing, truncated, corrupt, or not what the profile needs."""


class MissingDefinitionError(LogError):
    """A ROS message type in the log has no definition (neither embedded nor given)."""


def _bytes_text(count: int) -> str:
    """``4 GiB``, ``1.5 MiB``, ``1000 bytes``."""
    for unit, size in (("GiB", 2**30), ("MiB", 2**20), ("KiB", 2**10)):
        if count >= size:
            return f"{count / size:.3g} {unit}"
    return f"{count} bytes"


def log_file_size(path: Path, limit: int | None = None) -> int:
    """The size of the log file ``path`` [bytes], checked before anything reads it.

    :class:`LogError` for a path that does not exist, a directory, a named pipe, a
    device or a socket (reading one would wait or never end), and for a file larger
    than ``limit`` (default :data:`MAX_LOG_BYTES`).
    """
    try:
        info = path.stat()
    except FileNotFoundError as err:
        msg = f"{path}: no such file or directory"
        raise LogError(msg) from err
    except OSError as err:
        msg = f"cannot read {path}: {err.strerror or err}"
        raise LogError(msg) from err
    if stat.S_ISDIR(info.st_mode):
        msg = f"{path} is a directory, not a log file"
        raise LogError(msg)
    if not stat.S_ISREG(info.st_mode):
        msg = f"{path} is {file_kind(info.st_mode)}, not a log file"
        raise LogError(msg)
    limit = MAX_LOG_BYTES if limit is None else limit
    if info.st_size > limit:
        msg = f"{path} is {_bytes_text(info.st_size)}; logs of up to {_bytes_text(limit)} are read"
        raise LogError(msg)
    return info.st_size


def map_file(path: Path) -> NDArray[np.uint8]:
    """The bytes of ``path`` as a read-only memory map; :class:`LogError` if it cannot be."""
    try:
        return np.memmap(path, dtype=np.uint8, mode="r")
    except (OSError, ValueError) as err:
        msg = f"cannot read {path}: {err}"
        raise LogError(msg) from None


@dataclass(frozen=True)
class TopicInfo:
    """One topic (ROS, MCAP), message type (DataFlash, ULog) or column (CSV) of a log."""

    name: str
    type: str
    count: int
    #: Mean message rate [Hz] over the topic's own time span (0 for a single message).
    rate_hz: float


#: Scales shown as unit conversions by :meth:`Source.label` (magnitude -> text). Only
#: the angle scales are unambiguous; any other scale is shown as a factor (``x0.01``).
CONVERSIONS: dict[float, str] = {
    math.pi / 180: "deg->rad",
    math.pi / 18000: "cdeg->rad",
}


@dataclass(frozen=True)
class Source:
    """Where a canonical channel comes from in a log.

    ``field`` is a dotted path into the message (``pose.position.x``, ``q[0]``, a CSV
    column name); ``transform`` post-processes the value: ``quaternion_roll``,
    ``quaternion_pitch``, ``quaternion_yaw`` read a quaternion (``field`` names the
    object with ``x, y, z, w``, or a 4-sequence ``w, x, y, z`` when ``order = "wxyz"``);
    ``scale`` and ``offset`` map the value to SI units (``value * scale + offset``).
    """

    topic: str
    field: str
    transform: str | None = None
    scale: float = 1.0
    offset: float = 0.0
    order: str = "xyzw"

    @property
    def path(self) -> str:
        """``topic:field`` (just ``field`` for a CSV column), without conversions."""
        return f"{self.topic}:{self.field}" if self.topic else self.field

    def label(self) -> str:
        """The source as shown to users, with its sign and unit conversion.

        ``-NKF1:PD`` for a scale of -1, ``ATT:Roll deg->rad`` for a scale of pi/180,
        ``-ATT:Yaw deg->rad`` for -pi/180, ``AETR:Thr x0.01`` for another scale,
        ``vehicle_attitude:q quaternion_roll`` for a transform and ``... +2`` for an
        offset; a plain source is :attr:`path`.
        """
        magnitude = abs(self.scale)
        sign = "-" if self.scale < 0 else ""
        parts = [sign + self.path]
        if self.transform is not None:
            parts.append(self.transform)
        conversion = next(
            (text for value, text in CONVERSIONS.items() if math.isclose(magnitude, value)), None
        )
        if conversion is not None:
            parts.append(conversion)
        elif magnitude != 1.0:
            parts.append(f"x{magnitude:g}")
        if self.offset != 0.0:
            parts.append(f"{self.offset:+g}")
        return " ".join(parts)


@dataclass(frozen=True)
class Channel:
    """A canonical channel: ``t`` [s] from the log's start and ``values`` (float64).

    ``source`` is the text of :meth:`Source.label` (``-NKF1:PD``, ``ATT:Roll deg->rad``),
    what the ``source`` column of ``inspect`` shows; ``origin`` is the profile's
    :class:`Source` itself (``None`` for channels built by hand). Rates: :attr:`rate_hz`
    is the mean over the channel's span, :attr:`median_rate_hz` the inverse of the median
    step (the logging rate where samples have gaps); show :attr:`samples` over
    :attr:`duration_s` beside them so that a sparse channel is not read as a fast one.
    """

    name: str
    source: str
    t: NDArray[np.float64]
    values: NDArray[np.float64]
    origin: Source | None = None

    @property
    def samples(self) -> int:
        """Number of samples."""
        return int(self.t.size)

    @property
    def duration_s(self) -> float:
        """Time from the first to the last sample [s] (0 for fewer than 2 samples)."""
        if self.t.size < 2:
            return 0.0
        return float(self.t[-1] - self.t[0])

    @property
    def rate_hz(self) -> float:
        """Mean sample rate [Hz]: ``(samples - 1) / duration_s`` (0 when undefined)."""
        span = self.duration_s
        return float((self.t.size - 1) / span) if span > 0 else 0.0

    @property
    def median_rate_hz(self) -> float:
        """Inverse of the median time step [Hz] (0 for fewer than 2 samples)."""
        if self.t.size < 2:
            return 0.0
        step = float(np.median(np.diff(self.t)))
        return 1.0 / step if step > 0 else 0.0


@dataclass(frozen=True)
class ParameterChange:
    """An autopilot parameter set while the log ran: when, which, and its new value.

    ``t`` counts seconds from the log's start (as channel times do) where the change
    comes from :attr:`~dnnmrft_cli.logs.extract.LogData.parameter_changes`; a reader's
    :meth:`LogReader.parameters` gives it in the log's own nanoseconds.
    """

    t: float
    name: str
    value: float


#: What :meth:`LogReader.parameters` returns: the values at the log's start and the
#: changes after it (``t`` in the log's nanoseconds, in log order).
ReaderParameters = tuple[Mapping[str, float], tuple[ParameterChange, ...]]


def fold_parameters(
    initial: Mapping[str, float], later: Iterable[tuple[float, str, float]]
) -> ReaderParameters:
    """``initial`` (read-only) and the ``later`` records that change a value in force.

    ``later`` are ``(t, name, value)`` in log order; one whose value equals the value in
    force (NaN equal to NaN) is a repeat, not a change. A name not in ``initial`` is a
    change where it first appears.
    """
    current = dict(initial)
    changes: list[ParameterChange] = []
    for t, name, value in later:
        known = current.get(name)
        if known is not None and (known == value or (math.isnan(known) and math.isnan(value))):
            continue
        current[name] = value
        changes.append(ParameterChange(t, name, value))
    return MappingProxyType(dict(initial)), tuple(changes)


@dataclass
class LogReader:
    """Base class of the format readers (context managers over one path)."""

    #: Short format name, e.g. ``rosbag1``, ``csv``.
    format: ClassVar[str] = ""
    path: Path
    options: dict[str, Any] = field(default_factory=dict)

    def __enter__(self) -> Self:
        self.open()
        return self

    def __exit__(
        self,
        kind: type[BaseException] | None,
        value: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    def open(self) -> None:
        """Open the file (raise :class:`LogError` for a corrupt or truncated one)."""

    def close(self) -> None:
        """Release the file."""

    def topics(self) -> list[TopicInfo]:
        """Every topic/type/column the log holds."""
        raise NotImplementedError

    def start_ns(self) -> int:
        """Timestamp of the first message [ns]; channel times are relative to it."""
        raise NotImplementedError

    def duration_s(self) -> float:
        """Time from the first to the last message [s]."""
        raise NotImplementedError

    def messages(self, topics: set[str] | None = None) -> Iterator[tuple[str, int, Any]]:
        """Yield ``(topic, t_ns, message)`` in log order, only for ``topics`` if given."""
        raise NotImplementedError

    def has_field(self, topic: str, path: str) -> bool | None:
        """Whether ``topic`` has field ``path``; ``None`` when the reader cannot tell."""
        del topic, path
        return None

    def extract_sources(
        self, sources: dict[str, Source]
    ) -> dict[str, tuple[NDArray[np.int64], NDArray[np.float64]]] | None:
        """Optional fast path: ``{name: (t_ns, values)}`` without streaming (``None``: stream)."""
        del sources
        return None

    def parameters(self) -> ReaderParameters:
        """The autopilot's parameters the log holds: ``(initial, changes)``.

        Only formats that log them have any (PX4 ULog, ArduPilot DataFlash); the others
        give ``({}, ())``. A change is a logged value that differs from the one in force
        (a repeated dump of the same values is no change). May raise :class:`LogError`;
        :func:`~dnnmrft_cli.logs.extract.extract` turns that into a note, never a refusal.
        """
        return {}, ()
