"""The control loops of a multirotor, in one table.

Every per-loop fact is defined here and nowhere else: names and aliases, which loop is
lateral and through which inner loop, channels and codes, units and limits of the
command, the MRFT test's defaults (its beta too), and the names firmware gives the axis. This module
imports nothing of the package but its errors, so every layer may use it.

Inner loops (``roll``, ``pitch``, ``yaw``, ``altitude``) act on the attitude and
thrust and use the SOIPTD model; the lateral loops ``x`` (through ``pitch``) and ``y``
(through ``roll``) act on the closed inner loop.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

from dnnmrft_cli.errors import UnknownLoopError

__all__ = [
    "INNER_LOOPS",
    "LATERAL_LOOPS",
    "LOOPS",
    "LOOP_CHANNELS",
    "LOOP_NAMES",
    "MARKER_CODES",
    "MRFT_BETA",
    "Loop",
    "find_loop",
    "known_loops_text",
    "loop_named",
]

#: The seed's MRFT beta, -0.73: the value its tests are flown at (every loop's default),
#: its inner tuning rule is derived for, and processes are normalised at
#: (``|G(j W0)| = 1``). A class table that chose another beta says so.
MRFT_BETA = -0.73
#: The command of an attitude or thrust loop: a normalised rotor command (a rotor spans 0..1).
NORMALISED = "normalised command"
#: The command of a lateral loop: an acceleration set-point.
ACCELERATION = "m/s^2"


@dataclass(frozen=True)
class Loop:
    """One control loop.

    ``output``/``command`` are its canonical measured-output and command channels
    (see ``logs/profiles``). ``marker_code`` is its code in a log's ``mrft`` marker
    channel (0 means no MRFT test); ``override_code`` is the code with which the
    simulator's MRFT switch replaces this loop's controller. ``at_inner_rate`` says
    whether its controller runs at the inner-loop rate (else at the outer-loop rate).

    ``twin`` is the loop that mirrors it on the other horizontal axis (``roll`` and
    ``pitch``, ``x`` and ``y``; none for ``yaw`` and ``altitude``).

    Units and limits: ``output_unit`` of the measured output, ``command_unit`` of the
    command (and of an MRFT relay amplitude ``h``); ``command_limit`` is the amplitude an
    MRFT relay must stay below (half the span of a normalised rotor command; about 27 deg
    of tilt for a lateral acceleration). ``trimmed`` says whether the command sits at a
    non-zero trim at hover (the thrust), on which a relay is centred.

    MRFT test defaults: ``mrft_h`` is the simulator's relay amplitude (command units),
    ``confirm_samples`` the extremum confirmation samples at the controller rate,
    ``target_amplitude`` the output amplitude ``dnnmrft plan`` aims at (output units),
    ``mrft_s`` the simulator's default MRFT flight [s], ``probe_amplitude`` the command
    amplitude of the simulator's small-signal linearisation check (command units).

    ``px4_axis``/``ardupilot_axis`` name the axis in the parameter names suggested for
    an MRFT-capable PX4 (``MRFT_ROLL_BETA``) or ArduPilot (``MRFT_RLL_BETA``) firmware.
    """

    name: str
    aliases: tuple[str, ...]
    kind: Literal["inner", "lateral"]
    inner: str | None
    output: str
    command: str
    marker_code: int
    override_code: int
    at_inner_rate: bool
    twin: str | None
    output_unit: str
    command_unit: str
    command_limit: float
    trimmed: bool
    mrft_h: float
    confirm_samples: int
    target_amplitude: float
    mrft_s: float
    probe_amplitude: float
    px4_axis: str
    ardupilot_axis: str

    @property
    def is_lateral(self) -> bool:
        """Whether this loop acts through an inner loop (``x``, ``y``)."""
        return self.kind == "lateral"


#: Default flight of a simulated MRFT test [s]: an inner loop, a lateral loop.
_INNER_MRFT_S = 10.0
_LATERAL_MRFT_S = 14.0

LOOPS: tuple[Loop, ...] = (
    Loop(
        "roll", (), "inner", None, "roll", "u_roll", 1, 1, at_inner_rate=True, twin="pitch",
        output_unit="rad", command_unit=NORMALISED, command_limit=0.5, trimmed=False,
        mrft_h=0.06, confirm_samples=5, target_amplitude=0.03, mrft_s=_INNER_MRFT_S,
        probe_amplitude=0.004, px4_axis="ROLL", ardupilot_axis="RLL",
    ),
    Loop(
        "pitch", (), "inner", None, "pitch", "u_pitch", 2, 2, at_inner_rate=True, twin="roll",
        output_unit="rad", command_unit=NORMALISED, command_limit=0.5, trimmed=False,
        mrft_h=0.06, confirm_samples=5, target_amplitude=0.03, mrft_s=_INNER_MRFT_S,
        probe_amplitude=0.004, px4_axis="PTCH", ardupilot_axis="PIT",
    ),
    Loop(
        "yaw", (), "inner", None, "yaw", "u_yaw", 3, 3, at_inner_rate=True, twin=None,
        output_unit="rad", command_unit=NORMALISED, command_limit=0.5, trimmed=False,
        mrft_h=0.4, confirm_samples=5, target_amplitude=0.015, mrft_s=_INNER_MRFT_S,
        probe_amplitude=0.004, px4_axis="YAW", ardupilot_axis="YAW",
    ),
    Loop(
        "altitude", ("z", "alt", "thrust"), "inner", None, "z", "u_thrust", 4, 4,
        at_inner_rate=False, twin=None,
        output_unit="m", command_unit=NORMALISED, command_limit=0.5, trimmed=True,
        mrft_h=0.1, confirm_samples=10, target_amplitude=0.01, mrft_s=_INNER_MRFT_S,
        probe_amplitude=0.004, px4_axis="ALT", ardupilot_axis="POSZ",
    ),
    Loop(
        "x", (), "lateral", "pitch", "x", "a_x", 5, 5, at_inner_rate=False, twin="y",
        output_unit="m", command_unit=ACCELERATION, command_limit=5.0, trimmed=False,
        mrft_h=1.0, confirm_samples=10, target_amplitude=0.02, mrft_s=_LATERAL_MRFT_S,
        probe_amplitude=0.1, px4_axis="X", ardupilot_axis="POSX",
    ),
    Loop(
        "y", (), "lateral", "roll", "y", "a_y", 6, 6, at_inner_rate=False, twin="x",
        output_unit="m", command_unit=ACCELERATION, command_limit=5.0, trimmed=False,
        mrft_h=1.0, confirm_samples=10, target_amplitude=0.02, mrft_s=_LATERAL_MRFT_S,
        probe_amplitude=0.1, px4_axis="Y", ardupilot_axis="POSY",
    ),
)  # fmt: skip

#: Every loop name, in the table's order.
LOOP_NAMES: tuple[str, ...] = tuple(loop.name for loop in LOOPS)
#: The inner loops, in the table's order.
INNER_LOOPS: tuple[str, ...] = tuple(loop.name for loop in LOOPS if not loop.is_lateral)
#: Lateral loop -> the inner loop it acts through.
LATERAL_LOOPS: dict[str, str] = {loop.name: loop.inner for loop in LOOPS if loop.inner is not None}

#: Loop -> its (measured output, command) channels.
LOOP_CHANNELS: dict[str, tuple[str, str]] = {
    loop.name: (loop.output, loop.command) for loop in LOOPS
}
#: Loop -> its code in the ``mrft`` marker channel (0 = no MRFT test).
MARKER_CODES: dict[str, int] = {loop.name: loop.marker_code for loop in LOOPS}

_BY_NAME: dict[str, Loop] = {key: loop for loop in LOOPS for key in (loop.name, *loop.aliases)}


def find_loop(name: str) -> Loop | None:
    """The loop called ``name`` or one of its aliases (any case), else ``None``."""
    return _BY_NAME.get(name.strip().lower())


def known_loops_text() -> str:
    """The loop names and aliases, for a message: ``roll, pitch, ..., altitude (z)``."""
    return ", ".join(
        f"{loop.name} ({', '.join(loop.aliases)})" if loop.aliases else loop.name for loop in LOOPS
    )


def loop_named(name: object, *, also: Sequence[str] = ()) -> Loop:
    """The loop called ``name`` or one of its aliases (any case).

    Anything else is the one :class:`~dnnmrft_cli.errors.UnknownLoopError`, whose
    message lists the loops and their aliases; ``also`` are the other words the caller
    accepts in its place (``all``), named first in the message.
    """
    found = find_loop(name) if isinstance(name, str) else None
    if found is None:
        shown = f"'{name}'" if isinstance(name, str) else repr(name)
        extra = "".join(f"{word} or " for word in also)
        msg = f"unknown loop {shown}; expected {extra}one of {known_loops_text()}"
        raise UnknownLoopError(msg)
    return found
