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

A ``[controller]`` table says how the rig's controller runs, where its logs cannot tell
(:mod:`dnnmrft_cli.logs.controller_rates`)::

    [controller]
    derivative = "measured"            # or "difference"; or per loop:
    # derivative = { "*" = "measured", yaw = "difference" }
    rate_hz = { roll = 500, pitch = 500, y = 100 }   # or one number for every loop

``derivative``: whether the controller's derivative is a measured rate (a gyro, a
velocity estimate: ``measured``) or a difference of the output (``difference``);
``rate_hz``: the controller's rate. Keys are loop names or aliases, ``*`` every loop.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from dnnmrft_cli.logs.base import LogError, Source
from dnnmrft_cli.loops import find_loop, known_loops_text
from dnnmrft_cli.plant.digital import DERIVATIVES, Derivative, DigitalController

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
#: The keys of a profile's ``[controller]`` table.
CONTROLLER_KEYS = ("derivative", "rate_hz")
#: The key of a ``[controller]`` entry that applies to every loop.
EVERY_LOOP = "*"
_SOURCE_KEYS = {"topic", "field", "transform", "scale", "offset", "order"}


@dataclass(frozen=True)
class Profile:
    """``channels[family][channel]`` is the tuple of alternative sources.

    ``optional`` holds the channels the profile marks optional (its ``optional`` list);
    :attr:`optional_channels` adds those optional in every profile. ``derivatives`` and
    ``rates_hz`` are its ``[controller]`` table, keyed by loop name (``*``: every loop):
    read them through :meth:`derivative_for` and :meth:`rate_for`.
    """

    name: str
    channels: dict[str, dict[str, tuple[Source, ...]]]
    optional: frozenset[str] = frozenset()
    derivatives: dict[str, Derivative] = field(default_factory=dict)
    rates_hz: dict[str, float] = field(default_factory=dict)

    def derivative_for(self, loop: str) -> Derivative | None:
        """The derivative form the profile gives ``loop`` (``None``: it says nothing)."""
        return self.derivatives.get(loop, self.derivatives.get(EVERY_LOOP))

    def rate_for(self, loop: str) -> float | None:
        """The controller rate [Hz] the profile gives ``loop`` (``None``: it says nothing)."""
        return self.rates_hz.get(loop, self.rates_hz.get(EVERY_LOOP))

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
    derivatives: dict[str, Derivative] = {}
    rates: dict[str, float] = {}
    for key, value in data.items():
        if key == "name":
            continue
        if key == "optional":
            optional = _optional(value, origin)
            continue
        if key == "controller":
            derivatives, rates = _controller(value, origin)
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
                f"(expected name, optional, controller, channels or {', '.join(FAMILIES)})"
            )
            raise LogError(msg)
    if not channels:
        msg = f"{origin}: the profile maps no channel"
        raise LogError(msg)
    return Profile(str(data.get("name", origin)), channels, optional, derivatives, rates)


def _per_loop(value: Any, where: str) -> dict[str, Any]:
    """One value for every loop (``{"*": value}``) or a table keyed by loop name or alias."""
    if not isinstance(value, dict):
        return {EVERY_LOOP: value}
    out: dict[str, Any] = {}
    for key, item in value.items():
        loop = find_loop(key) if key != EVERY_LOOP else None
        if key != EVERY_LOOP and loop is None:
            msg = f"{where}: unknown loop {key!r}; expected * or one of {known_loops_text()}"
            raise LogError(msg)
        name = EVERY_LOOP if loop is None else loop.name
        if name in out:
            msg = f"{where}: loop {name!r} is given twice"
            raise LogError(msg)
        out[name] = item
    return out


def _controller(value: Any, origin: str) -> tuple[dict[str, Derivative], dict[str, float]]:
    """A profile's ``[controller]`` table: derivative forms and rates per loop."""
    where = f"{origin}: controller"
    if not isinstance(value, dict):
        msg = f"{where} must be a table"
        raise LogError(msg)
    unknown = sorted(set(value) - set(CONTROLLER_KEYS))
    if unknown:
        msg = (
            f"{where}: unknown key(s) {', '.join(unknown)} (expected {', '.join(CONTROLLER_KEYS)})"
        )
        raise LogError(msg)
    derivatives: dict[str, Derivative] = {}
    for loop, form in _per_loop(value.get("derivative", {}), f"{where}.derivative").items():
        if form not in DERIVATIVES:
            msg = f"{where}.derivative: {form!r} is not one of {', '.join(DERIVATIVES)}"
            raise LogError(msg)
        derivatives[loop] = form
    rates: dict[str, float] = {}
    lo, hi = DigitalController.RATE_RANGE
    for loop, rate in _per_loop(value.get("rate_hz", {}), f"{where}.rate_hz").items():
        number = isinstance(rate, int | float) and not isinstance(rate, bool)
        if not (number and math.isfinite(rate) and lo <= rate <= hi):
            msg = f"{where}.rate_hz: {rate!r} is not a rate in [{lo:g}, {hi:g}] Hz"
            raise LogError(msg)
        rates[loop] = float(rate)
    return derivatives, rates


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
