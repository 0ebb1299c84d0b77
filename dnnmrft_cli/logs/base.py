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
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from types import TracebackType
from typing import Any, ClassVar, Self

import numpy as np
from numpy.typing import NDArray

from dnnmrft_cli.errors import DnnMrftError

__all__ = ["Channel", "LogError", "LogReader", "Source", "TopicInfo", "error_text", "silenced"]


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


@dataclass(frozen=True)
class TopicInfo:
    """One topic (ROS, MCAP), message type (DataFlash, ULog) or column (CSV) of a log."""

    name: str
    type: str
    count: int
    #: Mean message rate [Hz] over the topic's own time span (0 for a single message).
    rate_hz: float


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
    def label(self) -> str:
        """``topic/field`` as shown to users."""
        return f"{self.topic}:{self.field}" if self.topic else self.field


@dataclass(frozen=True)
class Channel:
    """A canonical channel: ``t`` [s] from the log's start and ``values`` (float64)."""

    name: str
    source: str
    t: NDArray[np.float64]
    values: NDArray[np.float64]

    @property
    def samples(self) -> int:
        """Number of samples."""
        return int(self.t.size)

    @property
    def rate_hz(self) -> float:
        """Mean sample rate [Hz]."""
        if self.t.size < 2 or self.t[-1] <= self.t[0]:
            return 0.0
        return float((self.t.size - 1) / (self.t[-1] - self.t[0]))


@dataclass
class LogReader:
    """Base class of the format readers (context managers over one path)."""

    #: Short format name, e.g. ``rosbag1``, ``csv``.
    format: ClassVar[str] = ""
    path: Path
    options: dict[str, Any] = field(default_factory=dict)

    @classmethod
    def sniff(cls, path: Path) -> bool:
        """True when ``path`` looks like this format (from its content, not its name)."""
        raise NotImplementedError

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

    def source_series(self, source: Source) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
        """One source read message by message (the fallback of array fast paths)."""
        from dnnmrft_cli.logs.fields import get_field, source_value

        times: list[int] = []
        values: list[float] = []
        for _, t_ns, row in self.messages({source.topic}):
            try:
                values.append(source_value(row, source))
            except (TypeError, ValueError) as err:
                raw = get_field(row, source.field)
                msg = f"{source.label}: value {raw!r} is not a number"
                raise LogError(msg) from err
            times.append(t_ns)
        return np.asarray(times, dtype=np.int64), np.asarray(values, dtype=np.float64)

    def extract_sources(
        self, sources: dict[str, Source]
    ) -> dict[str, tuple[NDArray[np.int64], NDArray[np.float64]]] | None:
        """Optional fast path: ``{name: (t_ns, values)}`` without streaming (``None``: stream)."""
        del sources
        return None
