"""What a flight log holds: its channels and every MRFT segment in it (``dnnmrft inspect``)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from dnnmrft_cli.logs.base import Channel, LogError, TopicInfo
from dnnmrft_cli.logs.extract import read_log
from dnnmrft_cli.logs.profiles import builtin_profiles, load_profile
from dnnmrft_cli.logs.registry import FAMILY
from dnnmrft_cli.loops import LOOP_CHANNELS
from dnnmrft_cli.mrft.segments import MrftSegment, find_log_segments

__all__ = ["INSPECT_SCHEMA", "MIN_STEADY_CYCLES", "Inspection", "inspect_log"]

INSPECT_SCHEMA = "dnnmrft.inspect/1"
#: Fewer steady cycles than this and a segment cannot identify its loop.
MIN_STEADY_CYCLES = 3


@dataclass(frozen=True)
class Inspection:
    """A log's format, channels and MRFT segments."""

    path: str
    format: str
    profile: str
    duration_s: float
    topics: list[TopicInfo]
    channels: list[Channel]
    missing: list[str]
    segments: list[MrftSegment]

    @property
    def usable_segments(self) -> list[MrftSegment]:
        """Segments with at least :data:`MIN_STEADY_CYCLES` steady cycles."""
        return [s for s in self.segments if s.n_cycles >= MIN_STEADY_CYCLES]

    @property
    def loops_checked(self) -> list[str]:
        """Loops whose command channel the log has."""
        names = {c.name for c in self.channels}
        return [loop for loop, (_, command) in LOOP_CHANNELS.items() if command in names]

    def to_dict(self, details: bool = False) -> dict[str, Any]:
        """The ``dnnmrft.inspect/1`` object (``details``: every cycle and the 1 kHz cycle)."""
        return {
            "schema": INSPECT_SCHEMA,
            "path": self.path,
            "format": self.format,
            "profile": self.profile,
            "duration_s": self.duration_s,
            "channels": [
                {"name": c.name, "source": c.source, "rate_hz": c.rate_hz, "samples": c.samples}
                for c in self.channels
            ],
            "missing_channels": self.missing,
            "topics": [
                {"name": t.name, "type": t.type, "count": t.count, "rate_hz": t.rate_hz}
                for t in self.topics
            ],
            "loops_checked": self.loops_checked,
            "segments": [s.to_dict(details) for s in self.segments],
        }


def inspect_log(path: str | Path, profile: str = "dnnmrft", **options: str) -> Inspection:
    """Read ``path`` with ``profile`` and find the MRFT segments of every loop.

    Raises :class:`LogError` when the profile finds none of its channels, or when a
    user's profile file names topics (or CSV columns) the log lacks; the message lists
    what the log has. Built-in profiles cover many set-ups, so a partial match is fine
    for them (the report lists the channels not found).
    """
    chosen = load_profile(profile)
    data = read_log(str(path), chosen, **options)
    have = ", ".join(t.name for t in data.topics[:40]) or "nothing"
    have += f" (and {len(data.topics) - 40} more)" if len(data.topics) > 40 else ""
    if not data.channels:
        msg = f"profile '{chosen.name}' finds none of its channels in {path}; the log has: {have}"
        raise LogError(msg)
    if profile not in builtin_profiles() and data.missing:
        # A user's own profile names what their rig logs: a missing topic is a mistake.
        sources = chosen.for_family(FAMILY[data.format])
        absent = sorted(
            {s.topic or s.field for name in data.missing for s in sources.get(name, ())}
        )
        msg = f"profile {profile} names what {path} does not have: {', '.join(absent)}; "
        msg += f"the log has: {have}"
        raise LogError(msg)
    segments = find_log_segments(data.channels)
    return Inspection(
        path=str(path),
        format=data.format,
        profile=chosen.name,
        duration_s=data.duration_s,
        topics=data.topics,
        channels=sorted(data.channels.values(), key=lambda c: c.name),
        missing=data.missing,
        segments=segments,
    )
