"""Profiles: which topic and field of a log is which canonical channel.

A profile is a TOML file. Channels are grouped by *family* of formats (``ros`` for ROS1
and ROS2 bags and MCAP, ``csv``, ``ulog``, ``dataflash``), or listed under a plain
``[channels]`` table that applies to every family. Each channel takes one source or a
list of alternatives (the first one present in the log wins)::

    name = "myrig"

    [ros.channels]
    roll = { topic = "/uav/pose", field = "pose.orientation", transform = "quaternion_roll" }
    u_roll = { topic = "/uav/command", field = "wrench.torque.x" }

    [ulog.channels]
    u_roll = [
      { topic = "actuator_controls_0", field = "control[0]" },
      { topic = "vehicle_torque_setpoint", field = "xyz[0]" },
    ]

Source keys: ``topic``, ``field``, and optionally ``transform`` (``quaternion_roll``,
``quaternion_pitch``, ``quaternion_yaw``, ``loop_name``), ``order`` (``xyzw`` or
``wxyz`` for a quaternion given as 4 numbers), ``scale`` and ``offset``. Built-in
profiles: ``dnnmrft``, ``mavros``, ``px4``, ``ardupilot`` (``dnnmrft_cli/logs/profiles/``).

A top-level ``optional = ["u_yaw", ...]`` marks more channels optional, beside the
references, ``a_z``, the marker and :data:`OPTIONAL_CHANNELS` (:data:`OPTIONAL_ALWAYS`):
their NaN or infinite samples are set-points absent at those times, dropped (one with
no finite sample is left out, with a note), and a log is never refused over one
(:func:`dnnmrft_cli.logs.extract.extract`).
The profile's own optional channels are, like :data:`OPTIONAL_CHANNELS`, never listed
as missing.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

from dnnmrft_cli.logs.base import LogError, Source

__all__ = [
    "CANONICAL_CHANNELS",
    "OPTIONAL_ALWAYS",
    "OPTIONAL_CHANNELS",
    "Profile",
    "builtin_profiles",
    "load_profile",
]

CANONICAL_CHANNELS: tuple[str, ...] = (
    "x",
    "y",
    "z",
    "roll",
    "pitch",
    "yaw",
    "x_ref",
    "y_ref",
    "z_ref",
    "vx_ref",
    "vy_ref",
    "vz_ref",
    "ax_ref",
    "ay_ref",
    "az_ref",
    "roll_ref",
    "pitch_ref",
    "yaw_ref",
    "u_thrust",
    "u_roll",
    "u_pitch",
    "u_yaw",
    "a_x",
    "a_y",
    "a_z",
    "mrft",
)
#: Channels a log seldom has, left out of the missing ones a reading reports: the
#: reference's velocity and acceleration (a replay derives them from the positions).
OPTIONAL_CHANNELS: frozenset[str] = frozenset(
    ("vx_ref", "vy_ref", "vz_ref", "ax_ref", "ay_ref", "az_ref")
)
#: Channels optional in every profile: set-points (NaN where unused, as in PX4's
#: ``trajectory_setpoint``), the vertical acceleration set-point and the marker. Their
#: NaN or infinite samples are dropped; one with no finite sample is left out.
OPTIONAL_ALWAYS: frozenset[str] = OPTIONAL_CHANNELS | frozenset(
    ("x_ref", "y_ref", "z_ref", "roll_ref", "pitch_ref", "yaw_ref", "a_z", "mrft")
)
FAMILIES = ("ros", "csv", "ulog", "dataflash")
_SOURCE_KEYS = {"topic", "field", "transform", "scale", "offset", "order"}


@dataclass(frozen=True)
class Profile:
    """``channels[family][channel]`` is the tuple of alternative sources.

    ``optional`` holds the channels the profile marks optional (its ``optional`` list);
    :attr:`optional_channels` adds those optional in every profile.
    """

    name: str
    channels: dict[str, dict[str, tuple[Source, ...]]]
    optional: frozenset[str] = frozenset()

    @property
    def optional_channels(self) -> frozenset[str]:
        """Every channel whose NaN samples are dropped: :data:`OPTIONAL_ALWAYS` and ``optional``."""
        return OPTIONAL_ALWAYS | self.optional

    def for_family(self, family: str) -> dict[str, tuple[Source, ...]]:
        """Channels of one format family (family-specific entries override ``*``)."""
        merged = dict(self.channels.get("*", {}))
        merged.update(self.channels.get(family, {}))
        return merged


def _source(data: Any, where: str) -> Source:
    if not isinstance(data, dict):
        msg = f"{where}: a source is a table with topic and field"
        raise LogError(msg)
    unknown = sorted(set(data) - _SOURCE_KEYS)
    if unknown:
        msg = f"{where}: unknown key(s) {', '.join(unknown)}"
        raise LogError(msg)
    if "field" not in data:
        msg = f"{where}: 'field' is required"
        raise LogError(msg)
    try:
        return Source(
            topic=str(data.get("topic", "")),
            field=str(data["field"]),
            transform=None if data.get("transform") is None else str(data["transform"]),
            scale=float(data.get("scale", 1.0)),
            offset=float(data.get("offset", 0.0)),
            order=str(data.get("order", "xyzw")),
        )
    except (TypeError, ValueError) as err:
        msg = f"{where}: scale and offset must be numbers"
        raise LogError(msg) from err


def _channels(table: Any, where: str) -> dict[str, tuple[Source, ...]]:
    if not isinstance(table, dict):
        msg = f"{where} must be a table"
        raise LogError(msg)
    out: dict[str, tuple[Source, ...]] = {}
    for name, spec in table.items():
        if name not in CANONICAL_CHANNELS:
            msg = f"{where}: '{name}' is not a canonical channel ({', '.join(CANONICAL_CHANNELS)})"
            raise LogError(msg)
        specs = spec if isinstance(spec, list) else [spec]
        out[name] = tuple(_source(s, f"{where}.{name}") for s in specs)
    return out


def parse_profile(data: dict[str, Any], origin: str) -> Profile:
    """Build a profile from parsed TOML (``origin`` names it in messages)."""
    channels: dict[str, dict[str, tuple[Source, ...]]] = {}
    optional: frozenset[str] = frozenset()
    for key, value in data.items():
        if key == "name":
            continue
        if key == "optional":
            optional = _optional(value, origin)
            continue
        if key == "channels":
            channels["*"] = _channels(value, f"{origin}: channels")
        elif key in FAMILIES:
            if not isinstance(value, dict) or set(value) - {"channels"}:
                msg = f"{origin}: [{key}] holds only a 'channels' table"
                raise LogError(msg)
            channels[key] = _channels(value.get("channels", {}), f"{origin}: {key}.channels")
        else:
            msg = (
                f"{origin}: unknown table '{key}' "
                f"(expected name, optional, channels or {', '.join(FAMILIES)})"
            )
            raise LogError(msg)
    if not channels:
        msg = f"{origin}: the profile maps no channel"
        raise LogError(msg)
    return Profile(str(data.get("name", origin)), channels, optional)


def _optional(value: Any, origin: str) -> frozenset[str]:
    """A profile's ``optional`` list: canonical channel names."""
    if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
        msg = f"{origin}: optional is a list of channel names"
        raise LogError(msg)
    unknown = sorted(set(value) - set(CANONICAL_CHANNELS))
    if unknown:
        msg = (
            f"{origin}: optional: {', '.join(repr(n) for n in unknown)} not canonical "
            f"channel(s) ({', '.join(CANONICAL_CHANNELS)})"
        )
        raise LogError(msg)
    return frozenset(value)


def builtin_profiles() -> list[str]:
    """Names of the profiles shipped with the package."""
    folder = resources.files("dnnmrft_cli.logs") / "profiles"
    return sorted(
        p.name.removesuffix(".toml") for p in folder.iterdir() if p.name.endswith(".toml")
    )


def load_profile(name_or_path: str) -> Profile:
    """A built-in profile by name, or a user profile from a TOML file."""
    path = Path(name_or_path)
    if name_or_path in builtin_profiles():
        text = (
            resources.files("dnnmrft_cli.logs") / "profiles" / f"{name_or_path}.toml"
        ).read_text(encoding="utf-8")
        origin = f"profile {name_or_path}"
    elif path.is_file():
        try:
            text = path.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as err:
            msg = f"cannot read profile {path}: {err}"
            raise LogError(msg) from err
        origin = str(path)
    else:
        known = ", ".join(builtin_profiles())
        msg = f"no profile '{name_or_path}': not a file, and the built-in ones are {known}"
        raise LogError(msg)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        msg = f"{origin} is not valid TOML: {err}"
        raise LogError(msg) from err
    return parse_profile(data, origin)
