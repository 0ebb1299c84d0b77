"""From a reader and a profile to canonical channels (one float conversion per channel)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dnnmrft_cli.logs.base import Channel, LogError, LogReader, Source, TopicInfo
from dnnmrft_cli.logs.fields import source_value
from dnnmrft_cli.logs.profiles import LOOP_CHANNELS, Profile
from dnnmrft_cli.logs.registry import FAMILY

__all__ = ["LogData", "extract", "read_log"]

#: Channels whose NaN samples are dropped (set-points are often NaN when unused).
OPTIONAL = frozenset({"x_ref", "y_ref", "z_ref", "roll_ref", "pitch_ref", "yaw_ref", "a_z", "mrft"})
LOOP_SIGNALS = frozenset(name for pair in LOOP_CHANNELS.values() for name in pair)


@dataclass(frozen=True)
class LogData:
    """What a log holds, in canonical channels. Times in seconds from the log's start."""

    format: str
    duration_s: float
    topics: list[TopicInfo]
    channels: dict[str, Channel]
    #: Channels the profile maps but the log lacks (none of their sources is present).
    missing: list[str]

    def channel(self, name: str) -> Channel | None:
        """The channel or ``None``."""
        return self.channels.get(name)


def _choose(
    sources: dict[str, tuple[Source, ...]],
    topics: dict[str, TopicInfo],
    format_name: str,
    reader: LogReader | None = None,
) -> tuple[dict[str, Source], list[str]]:
    """Pick each channel's first alternative that the log has.

    An alternative counts when its topic (for CSV: its column) is in the log and, where
    the reader can tell, the topic has the field. Returns the choice and the channels
    with none.
    """
    chosen: dict[str, Source] = {}
    missing: list[str] = []
    for name, listed in sources.items():
        alternatives = listed
        if reader is not None:
            alternatives = tuple(
                s for s in listed if reader.has_field(s.topic, s.field) is not False
            )
        present = [
            s
            for s in alternatives
            if s.topic in topics or (format_name == "csv" and s.field in topics)
        ]
        if present:
            chosen[name] = present[0]
        else:
            missing.append(name)
    return chosen, missing


def _stream(
    reader: LogReader, chosen: dict[str, Source]
) -> dict[str, tuple[NDArray[np.int64], NDArray[np.float64]]]:
    by_topic: dict[str, list[tuple[str, Source]]] = {}
    for name, source in chosen.items():
        by_topic.setdefault(source.topic, []).append((name, source))
    times: dict[str, list[int]] = {name: [] for name in chosen}
    values: dict[str, list[float]] = {name: [] for name in chosen}
    for topic, t_ns, message in reader.messages(set(by_topic)):
        for name, source in by_topic.get(topic, ()):
            value = _value(message, source, name)
            times[name].append(t_ns)
            values[name].append(value)
    return {
        name: (np.asarray(times[name], dtype=np.int64), np.asarray(values[name], dtype=float))
        for name in chosen
    }


def _value(message: Any, source: Source, name: str) -> float:
    try:
        return source_value(message, source)
    except (TypeError, ValueError) as err:
        msg = f"channel {name} ({source.label}): value is not a number"
        raise LogError(msg) from err


def _check(
    name: str, t: NDArray[np.float64], v: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    if name in OPTIONAL:
        keep = np.isfinite(v)
        t, v = t[keep], v[keep]
    elif v.size and not np.all(np.isfinite(v)):
        bad = int(np.argmax(~np.isfinite(v)))
        count = int(np.sum(~np.isfinite(v)))
        msg = (
            f"channel {name} has {count} NaN or infinite sample(s), the first at t = {t[bad]:.3f} s"
        )
        raise LogError(msg)
    steps = np.diff(t)
    if steps.size and np.any(steps < 0):
        bad = int(np.argmax(steps < 0))
        msg = (
            f"channel {name}: timestamps go backwards at t = {t[bad + 1]:.6f} s "
            f"(after {t[bad]:.6f} s)"
        )
        raise LogError(msg)
    if steps.size and np.any(steps == 0):
        bad = int(np.argmax(steps == 0))
        msg = f"channel {name}: duplicate timestamp t = {t[bad]:.6f} s"
        raise LogError(msg)
    return t, v


def extract(reader: LogReader, profile: Profile) -> LogData:
    """Read the profile's channels from an open reader."""
    format_name = str(reader.options.get("format", reader.format))
    topics = {t.name: t for t in reader.topics()}
    chosen, missing = _choose(profile.for_family(FAMILY[format_name]), topics, format_name, reader)
    raw = reader.extract_sources(chosen)
    if raw is None:
        raw = _stream(reader, chosen)
    start = reader.start_ns()
    channels: dict[str, Channel] = {}
    for name, (t_ns, values) in raw.items():
        t = (np.asarray(t_ns, dtype=np.int64) - start).astype(float) * 1e-9
        t, v = _check(name, t, np.asarray(values, dtype=float))
        if t.size == 0:
            missing.append(name)
            continue
        channels[name] = Channel(name, chosen[name].label, t, v)
    return LogData(
        format_name, reader.duration_s(), list(topics.values()), channels, sorted(missing)
    )


def read_log(path: str, profile: Profile, **options: Any) -> LogData:
    """Open ``path`` (any supported format) and read ``profile``'s channels."""
    from dnnmrft_cli.logs.registry import open_log

    with open_log(path, **options) as reader:
        return extract(reader, profile)
