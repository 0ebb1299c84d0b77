"""What a flight log holds: its channels and every MRFT segment in it (``dnnmrft inspect``).

Without a profile, the profile is picked from the log (:func:`pick_profile`): a ULog is
read with ``px4``, a DataFlash log with ``ardupilot``, a ROS log (bag, MCAP) with MAVROS
topics (``/mavros/...``) with ``mavros``, anything else with ``dnnmrft``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from dnnmrft_cli.logs.base import Channel, LogError, TopicInfo
from dnnmrft_cli.logs.controller_rates import ControllerRate, controller_rates
from dnnmrft_cli.logs.extract import LogData, extract
from dnnmrft_cli.logs.profiles import builtin_profiles, load_profile
from dnnmrft_cli.logs.registry import FAMILY, open_log
from dnnmrft_cli.loops import LOOP_CHANNELS
from dnnmrft_cli.mrft.segments import MrftSegment, find_log_segments
from dnnmrft_cli.progress import Steps, stage
from dnnmrft_cli.serialise import Result, jsonable

__all__ = [
    "DEFAULT_PROFILE",
    "INSPECT_SCHEMA",
    "MIN_STEADY_CYCLES",
    "ChannelSummary",
    "Inspection",
    "inspect_log",
    "pick_profile",
    "read_channels",
]

INSPECT_SCHEMA = "dnnmrft.inspect/1"
#: Fewer steady cycles than this and a segment cannot identify its loop.
MIN_STEADY_CYCLES = 3
#: The profile of logs written by ``dnnmrft simulate`` and of other set-ups.
DEFAULT_PROFILE = "dnnmrft"
#: Profile of each log format that has one autopilot's own message set.
_FORMAT_PROFILES = {
    "ulog": ("px4", "the ULog format"),
    "dataflash": ("ardupilot", "the DataFlash format"),
}
_MAVROS_PREFIX = "/mavros/"


def pick_profile(format_name: str, topics: Sequence[TopicInfo]) -> tuple[str, str]:
    """The built-in profile for a log of ``format_name`` with ``topics``, and why.

    >>> pick_profile("ulog", [])
    ('px4', 'picked from the ULog format')
    >>> pick_profile("mcap", [TopicInfo("/mavros/imu/data", "sensor_msgs/msg/Imu", 10, 50.0)])
    ('mavros', 'picked from the MAVROS topics')
    >>> pick_profile("csv", [])
    ('dnnmrft', 'the default: no autopilot format or MAVROS topics')
    """
    if format_name in _FORMAT_PROFILES:
        name, what = _FORMAT_PROFILES[format_name]
        return name, f"picked from {what}"
    if FAMILY.get(format_name) == "ros" and any(t.name.startswith(_MAVROS_PREFIX) for t in topics):
        return "mavros", "picked from the MAVROS topics"
    return DEFAULT_PROFILE, "the default: no autopilot format or MAVROS topics"


@dataclass(frozen=True)
class ChannelSummary(Result):
    """What ``inspect --json`` writes of a channel: its samples are not written.

    Rates [Hz] and duration [s] as :class:`~dnnmrft_cli.logs.base.Channel` defines them.
    """

    name: str
    source: str
    rate_hz: float
    median_rate_hz: float
    samples: int
    duration_s: float

    @classmethod
    def of(cls, channel: Channel) -> ChannelSummary:
        """The summary of ``channel``."""
        return cls(
            channel.name, channel.source, channel.rate_hz, channel.median_rate_hz,
            channel.samples, channel.duration_s,
        )  # fmt: skip


@dataclass(frozen=True)
class Inspection(Result):
    """A log's format, channels and MRFT segments (JSON schema ``dnnmrft.inspect/1``).

    ``profile_picked`` is True when the profile was picked from the log (no profile
    given); ``profile_reason`` says from what. ``channel_summaries`` are the channels'
    names, sources, rates and sizes (filled from ``channels`` when not given): what the
    JSON's ``channels`` holds. ``channels`` themselves (the samples) and ``notes`` are
    not written: empty after reading (:meth:`from_dict`), summaries and segments kept.
    """

    SCHEMA = INSPECT_SCHEMA

    path: str
    format: str
    profile: str
    duration_s: float
    topics: tuple[TopicInfo, ...]
    channels: tuple[Channel, ...] = field(metadata={"json": False})
    missing: tuple[str, ...]
    segments: tuple[MrftSegment, ...]
    profile_picked: bool = False
    profile_reason: str = ""
    #: What the reading did that the user should hear of (:attr:`LogData.notes
    #: <dnnmrft_cli.logs.extract.LogData.notes>`: NaN samples dropped, channels left out);
    #: printed as notes, not part of the JSON.
    notes: tuple[str, ...] = field(default=(), metadata={"json": False})
    channel_summaries: tuple[ChannelSummary, ...] = field(default=(), repr=False)
    #: Each checked loop's controller rate and derivative form, as the log tells them
    #: (:mod:`dnnmrft_cli.logs.controller_rates`): what the loop's gains will fly on.
    controller_rates: tuple[ControllerRate, ...] = ()

    def __post_init__(self) -> None:
        if self.channels and not self.channel_summaries:
            summaries = tuple(ChannelSummary.of(c) for c in self.channels)
            object.__setattr__(self, "channel_summaries", summaries)

    @property
    def usable_segments(self) -> list[MrftSegment]:
        """Segments with at least :data:`MIN_STEADY_CYCLES` steady cycles."""
        return [s for s in self.segments if s.n_cycles >= MIN_STEADY_CYCLES]

    @property
    def loops_checked(self) -> list[str]:
        """Loops whose command channel the log has."""
        names = {c.name for c in self.channel_summaries}
        return [loop for loop, (_, command) in LOOP_CHANNELS.items() if command in names]

    def to_dict(self, details: bool = False) -> dict[str, Any]:
        """The ``dnnmrft.inspect/1`` object (``details``: every cycle and the 1 kHz cycle)."""
        out: dict[str, Any] = {
            "schema": INSPECT_SCHEMA,
            "path": self.path,
            "format": self.format,
            "profile": self.profile,
            "profile_picked": self.profile_picked,
            "profile_reason": self.profile_reason,
            "duration_s": self.duration_s,
            "channels": [c.to_dict() for c in self.channel_summaries],
            "missing_channels": list(self.missing),
            "topics": [
                {"name": t.name, "type": t.type, "count": t.count, "rate_hz": t.rate_hz}
                for t in self.topics
            ],
            "loops_checked": self.loops_checked,
            "controller_rates": [r.to_dict() for r in self.controller_rates],
            "segments": [s.to_dict(details) for s in self.segments],
        }
        return dict(jsonable(out))

    @classmethod
    def _written(cls, data: dict[str, Any]) -> dict[str, Any]:
        """The JSON's names back to the fields (``loops_checked`` is derived: not read)."""
        renamed = {"channels": "channel_summaries", "missing_channels": "missing"}
        return {renamed.get(k, k): v for k, v in data.items() if k != "loops_checked"}

    @classmethod
    def _build(cls, values: dict[str, Any]) -> Inspection:
        """Read back without the channels' samples (class docstring)."""
        return cls(**{"channels": (), **values})


def _listing(topics: Sequence[TopicInfo]) -> str:
    have = ", ".join(t.name for t in topics[:40]) or "nothing"
    return have + (f" (and {len(topics) - 40} more)" if len(topics) > 40 else "")


def inspect_log(
    path: str | Path, profile: str | None = None, *, steps: Steps | None = None, **options: str
) -> Inspection:
    """Read ``path`` with ``profile`` and find the MRFT segments of every loop.

    ``profile`` is a built-in profile's name or a profile TOML file; ``None`` picks the
    built-in one for the log (:func:`pick_profile`). :func:`read_channels` reads the
    channels only. ``options`` go to the reader
    (``msg_dir``, CSV ``delimiter``, ``time_column``, ``time_unit``); ``steps`` hears of
    the reading and of each loop searched (:mod:`dnnmrft_cli.progress`).

    Raises :class:`LogError` when the profile finds none of its channels, or when a
    user's profile file names topics (or CSV columns) the log lacks; the message lists
    what the log has. Built-in profiles cover many set-ups, so a partial match is fine
    for them (the report lists the channels not found).
    """
    return _inspect(path, profile, options, segments=True, steps=steps)


def read_channels(
    path: str | Path, profile: str | None = None, *, steps: Steps | None = None, **options: str
) -> Inspection:
    """:func:`inspect_log` without looking for MRFT segments (``segments`` is empty)."""
    return _inspect(path, profile, options, segments=False, steps=steps)


def _inspect(
    path: str | Path,
    profile: str | None,
    options: dict[str, str],
    *,
    segments: bool,
    steps: Steps | None,
) -> Inspection:
    stage(steps, f"reading {Path(path).name}")
    with open_log(path, **options) as reader:
        format_name = str(reader.options.get("format", reader.format))
        picked = profile is None
        reason = ""
        if profile is None:
            profile, reason = pick_profile(format_name, reader.topics())
        chosen = load_profile(profile)
        data = extract(reader, chosen)
    if not data.channels:
        msg = f"profile '{chosen.name}' finds none of its channels in {path}"
        if picked:
            msg += f" ({reason})"
        msg += f"; the log has: {_listing(data.topics)}"
        raise LogError(msg)
    if profile not in builtin_profiles() and data.missing:
        # A user's own profile names what their rig logs: a missing topic is a mistake.
        sources = chosen.for_family(FAMILY[data.format])
        absent = sorted(
            {s.topic or s.field for name in data.missing for s in sources.get(name, ())}
        )
        msg = f"profile {profile} names what {path} does not have: {', '.join(absent)}; "
        msg += f"the log has: {_listing(data.topics)}"
        raise LogError(msg)
    return Inspection(
        path=str(path),
        format=data.format,
        profile=chosen.name,
        duration_s=data.duration_s,
        topics=tuple(data.topics),
        channels=tuple(sorted(data.channels.values(), key=lambda c: c.name)),
        missing=tuple(data.missing),
        segments=tuple(find_log_segments(data.channels, steps)) if segments else (),
        profile_picked=picked,
        profile_reason=reason,
        notes=tuple(data.notes),
        controller_rates=tuple(controller_rates(data, _commanded(data)).values()),
    )


def _commanded(data: LogData) -> list[str]:
    """The loops whose command channel ``data`` has."""
    return [loop for loop, (_, command) in LOOP_CHANNELS.items() if command in data.channels]
