"""From a reader and a profile to canonical channels (one float conversion per channel)."""

from __future__ import annotations

import math
import numbers
from array import array
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dnnmrft_cli.logs.base import (
    Channel,
    LogError,
    LogReader,
    ParameterChange,
    Source,
    TopicInfo,
    error_text,
)
from dnnmrft_cli.logs.fields import (
    apply_transform,
    compile_getter,
    read_plan,
    source_value,
    transform_columns,
)
from dnnmrft_cli.logs.profiles import OPTIONAL_CHANNELS, Profile
from dnnmrft_cli.logs.registry import FAMILY
from dnnmrft_cli.loops import LOOP_CHANNELS

__all__ = ["LogData", "extract", "read_log", "source_place"]

LOOP_SIGNALS = frozenset(name for pair in LOOP_CHANNELS.values() for name in pair)
#: How a ROS-family format is named in a note.
_ROS_TITLES = {"rosbag1": "ROS 1 bag", "rosbag2": "ROS 2 bag", "mcap": "MCAP"}


@dataclass(frozen=True)
class LogData:
    """What a log holds, in canonical channels. Times in seconds from the log's start."""

    format: str
    duration_s: float
    topics: list[TopicInfo]
    channels: dict[str, Channel]
    #: Channels the profile maps but the log lacks (none of their sources is present).
    missing: list[str]
    #: What the reading did that the user should hear of, one line each: samples of a
    #: measured or command channel dropped for NaN, a channel left out with no finite
    #: sample (each names the log's topic and field).
    notes: list[str] = field(default_factory=list)
    #: The autopilot's parameters at the log's start, name -> value (read-only): PX4
    #: ULog and ArduPilot DataFlash ``PARM``; empty for ROS bags, MCAP and CSV. An
    #: optional part: a log whose parameters cannot be read is read without them (a note).
    parameters: Mapping[str, float] = field(default_factory=lambda: MappingProxyType({}))
    #: Parameters set while the log ran, in log order, ``t`` [s] from the log's start.
    parameter_changes: tuple[ParameterChange, ...] = ()
    #: The profile the channels were read with (``None`` for a hand-built log).
    profile: Profile | None = None

    def channel(self, name: str) -> Channel | None:
        """The channel or ``None``."""
        return self.channels.get(name)

    def parameter(self, name: str, t: float | None = None) -> float | None:
        """The value of parameter ``name`` in force at ``t`` [s] (``None``: at the start).

        ``None`` when the log does not have it. Changes logged at or before ``t`` apply.
        """
        value = self.parameters.get(name)
        if t is None:
            return value
        for change in self.parameter_changes:
            if change.t > t:
                break
            if change.name == name:
                value = change.value
        return value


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


class _Topic:
    """What is read from one topic's messages, and the values read so far.

    The first message fixes the plan (:func:`read_plan`) and the getter
    (:func:`compile_getter`). When its values are all numbers they go straight into a
    C ``double`` array (nothing of the message is kept), else into a list.
    """

    def __init__(self, channels: list[tuple[str, Source]], sample: Any) -> None:
        self.channels = channels
        paths, self.columns_of = read_plan([source for _, source in channels], sample)
        self.width = len(paths)
        self.getter = compile_getter(paths, sample)
        self.stamps = array("q")
        try:
            first = self.getter(sample)
        except (AttributeError, KeyError, IndexError, TypeError, ValueError) as err:
            for name, source in channels:
                _value(sample, source, name)  # raises the LogError that names the field
            msg = f"topic {channels[0][1].topic}: cannot read the profile's fields ({err})"
            raise LogError(msg) from err
        values = first if self.width > 1 else (first,)
        self.numeric = all(isinstance(v, numbers.Real) for v in values)
        self.numbers = array("d")
        self.objects: list[Any] = []
        if self.numeric:
            self.add = self.numbers.extend if self.width > 1 else self.numbers.append
        else:
            self.add = self.objects.append

    def add_slow(self, message: Any, t_ns: int) -> None:
        """Where the fast path failed: the message redone, with errors that name the field."""
        if self.numeric:
            del self.numbers[len(self.stamps) * self.width :]  # a failed extend may leave a part
        for name, source in self.channels:
            _value(message, source, name)  # raises the LogError that names the field
        topic = self.channels[0][1].topic
        try:
            row = self.getter(message)
            if self.numeric:
                values = row if self.width > 1 else (row,)
                self.numbers.extend([float(v) for v in values])
            else:
                self.objects.append(row)
        except (AttributeError, KeyError, IndexError, TypeError, ValueError) as err:
            msg = f"topic {topic}: a message does not have the profile's fields as numbers"
            raise LogError(msg) from err
        try:
            self.stamps.append(t_ns)
        except (TypeError, OverflowError) as err:
            msg = f"topic {topic}: a message time ({t_ns!r:.40}) is not a time in nanoseconds"
            raise LogError(msg) from err

    def arrays(self) -> dict[str, NDArray[np.float64]]:
        """Every channel's values."""
        count = len(self.stamps)
        if self.numeric:
            table: Any = np.frombuffer(self.numbers, dtype=float).reshape(count, self.width)
            columns: list[Any] = list(table.T)
        else:
            columns = list(zip(*self.objects, strict=True)) if self.width > 1 else [self.objects]
            if count == 0:
                columns = [[] for _ in range(self.width)]
        out = {}
        for (name, source), indices in zip(self.channels, self.columns_of, strict=True):
            mine = [columns[i] for i in indices]
            try:
                out[name] = transform_columns(mine, source)
            except (TypeError, ValueError):
                out[name] = _slow_values(mine, source, name)
        return out


def _stream(
    reader: LogReader, chosen: dict[str, Source]
) -> dict[str, tuple[NDArray[np.int64], NDArray[np.float64]]]:
    """Stream the messages; per message, one compiled getter reads the topic's fields.

    Numbers go into C arrays at once (the message is dropped), so the cost per message
    is close to the reader's own; each channel is converted with
    :func:`transform_columns` at the end. Where the fast path fails, the message is
    redone with :func:`source_value`, whose errors name the channel.
    """
    by_topic: dict[str, list[tuple[str, Source]]] = {}
    for name, source in chosen.items():
        by_topic.setdefault(source.topic, []).append((name, source))
    topics: dict[str, _Topic] = {}
    for topic, t_ns, message in reader.messages(set(by_topic)):
        try:
            state = topics[topic]
        except KeyError:
            if topic not in by_topic:
                continue
            state = topics[topic] = _Topic(by_topic[topic], message)
        try:
            state.add(state.getter(message))
        except (AttributeError, KeyError, IndexError, TypeError, ValueError):
            state.add_slow(message, t_ns)
            continue
        try:
            state.stamps.append(t_ns)
        except (TypeError, OverflowError) as err:
            msg = f"topic {topic}: a message time ({t_ns!r:.40}) is not a time in nanoseconds"
            raise LogError(msg) from err
    out: dict[str, tuple[NDArray[np.int64], NDArray[np.float64]]] = {}
    for state in topics.values():
        stamps = np.frombuffer(state.stamps, dtype=np.int64).copy()
        for name, values in state.arrays().items():
            out[name] = (stamps, values)
    empty = (np.empty(0, dtype=np.int64), np.empty(0))
    return {name: out.get(name, empty) for name in chosen}


def _value(message: Any, source: Source, name: str) -> float:
    try:
        return source_value(message, source)
    except (TypeError, ValueError) as err:
        msg = f"channel {name} ({source.path}): value is not a number"
        raise LogError(msg) from err


def _slow_values(columns: list[Any], source: Source, name: str) -> NDArray[np.float64]:
    """One value at a time (where :func:`transform_columns` failed): names the bad value."""
    if len(columns) == 4:
        values: Any = [dict(zip("wxyz", q, strict=True)) for q in zip(*columns, strict=True)]
    else:
        values = columns[0]
    out = []
    for value in values:
        try:
            out.append(apply_transform(value, source))
        except (TypeError, ValueError) as err:
            msg = f"channel {name} ({source.path}): value is not a number"
            raise LogError(msg) from err
    return np.asarray(out, dtype=float)


def source_place(format_name: str, source: Source) -> str:
    """Where ``source`` lies in a log of ``format_name``, as the format calls it.

    >>> source_place("ulog", Source("trajectory_setpoint", "velocity[0]"))
    'ULog topic trajectory_setpoint, field velocity[0]'
    >>> source_place("dataflash", Source("ATT", "Roll"))
    'DataFlash message ATT, field Roll'
    >>> source_place("csv", Source("", "roll"))
    'CSV column roll'
    >>> source_place("rosbag2", Source("/uav/pose", "pose.position.x"))
    'ROS 2 bag topic /uav/pose, field pose.position.x'
    """
    if format_name == "csv":
        return f"CSV column {source.field}"
    if format_name == "ulog":
        return f"ULog topic {source.topic}, field {source.field}"
    if format_name == "dataflash":
        return f"DataFlash message {source.topic}, field {source.field}"
    title = _ROS_TITLES.get(format_name, format_name)
    return f"{title} topic {source.topic}, field {source.field}"


def _finite(
    name: str,
    t: NDArray[np.float64],
    v: NDArray[np.float64],
    *,
    optional: bool,
    place: str,
) -> tuple[NDArray[np.float64], NDArray[np.float64], str | None]:
    """The finite samples of a channel, and a note on what was dropped (``None``: none).

    An optional channel's NaN or infinite samples are set-points absent at those times
    (PX4's ``trajectory_setpoint`` says "not controlled" with NaN): dropped without a
    note. A measured or command channel's are gaps: dropped, with a note that names the
    log's topic and field, how many and when. A channel left with no sample is left out
    (a note either way).
    """
    keep = np.isfinite(v)
    if keep.all():
        return t, v, None
    count = int(v.size - np.count_nonzero(keep))
    if not keep.any():
        note = f"channel {name} ({place}) has no finite sample ({count} NaN or infinite): left out"
        if not optional:
            note += ", as if not logged"
        return t[keep], v[keep], note
    if optional:
        return t[keep], v[keep], None
    first = int(np.argmax(~keep))
    gaps = (
        f"channel {name} ({place}): {count} of {v.size} samples NaN or infinite, the first "
        f"at t = {t[first]:.3f} s; dropped (the channel has gaps there)"
    )
    return t[keep], v[keep], gaps


def _check_times(name: str, t: NDArray[np.float64]) -> None:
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


def _parameters(
    reader: LogReader, start_ns: int
) -> tuple[Mapping[str, float], tuple[ParameterChange, ...], str | None]:
    """The reader's parameters, changes timed from the log's start, and a note on a failure.

    Parameters are an optional part: a reader that cannot give them leaves them empty
    with a note, and the log is read as before.
    """
    try:
        initial, changes = reader.parameters()
    except LogError as err:
        return MappingProxyType({}), (), f"{err}; read without its parameters"
    except (ValueError, TypeError, KeyError, IndexError, OverflowError) as err:
        what = error_text(err)
        return MappingProxyType({}), (), f"the log's parameters cannot be read ({what}): left out"
    timed = tuple(
        ParameterChange((c.t - start_ns) * 1e-9, c.name, c.value)
        for c in changes
        if math.isfinite(c.t)
    )
    return MappingProxyType(dict(initial)), timed, None


def extract(reader: LogReader, profile: Profile) -> LogData:
    """Read the profile's channels from an open reader.

    NaN and infinite samples are dropped before the times are checked. In an optional
    channel (:attr:`Profile.optional_channels`: the set-points, the marker, and what the
    profile marks optional) they are set-points absent at those times, as PX4 logs an
    axis it does not control; in a measured or command channel they are gaps, each
    told in :attr:`LogData.notes` with the log's topic and field. A channel with no
    finite sample is left out with a note (not listed as missing: the log has it). No
    NaN makes a log unreadable. The autopilot's parameters (:meth:`LogReader.parameters`)
    come with the channels, change times counted from the log's start; parameters that
    cannot be read are left out with a note, never a refusal.
    """
    format_name = str(reader.options.get("format", reader.format))
    topics = {t.name: t for t in reader.topics()}
    chosen, missing = _choose(profile.for_family(FAMILY[format_name]), topics, format_name, reader)
    raw = reader.extract_sources(chosen)
    if raw is None:
        raw = _stream(reader, chosen)
    elif len(raw) < len(chosen):  # the fast path left these channels to the stream
        rest = _stream(reader, {n: s for n, s in chosen.items() if n not in raw})
        raw = {name: raw[name] if name in raw else rest[name] for name in chosen}
    start = reader.start_ns()
    optional = profile.optional_channels
    channels: dict[str, Channel] = {}
    notes: list[str] = []
    seconds: dict[int, NDArray[np.float64]] = {}  # channels of one time base share it
    for name, (t_ns, values) in raw.items():
        t = seconds.get(id(t_ns))
        if t is None:
            t = (np.asarray(t_ns, dtype=np.int64) - start).astype(float)
            t *= 1e-9
            seconds[id(t_ns)] = t
        if t.size == 0:
            missing.append(name)
            continue
        place = source_place(format_name, chosen[name])
        t, v, note = _finite(
            name, t, np.asarray(values, dtype=float), optional=name in optional, place=place
        )
        if note is not None:
            notes.append(note)
        if t.size == 0:  # no finite sample: left out, with the note (never refused)
            continue
        _check_times(name, t)
        channels[name] = Channel(name, chosen[name].label(), t, v, chosen[name])
    # A reference's velocity and acceleration are seldom logged: not worth reporting.
    quiet = OPTIONAL_CHANNELS | profile.optional
    reported = sorted(name for name in missing if name not in quiet)
    parameters, changes, failed = _parameters(reader, start)
    if failed is not None:
        notes.append(failed)
    return LogData(
        format_name,
        reader.duration_s(),
        list(topics.values()),
        channels,
        reported,
        notes,
        parameters=parameters,
        parameter_changes=changes,
        profile=profile,
    )


def read_log(path: str, profile: Profile, **options: Any) -> LogData:
    """Open ``path`` (any supported format) and read ``profile``'s channels."""
    from dnnmrft_cli.logs.registry import open_log

    with open_log(path, **options) as reader:
        return extract(reader, profile)
