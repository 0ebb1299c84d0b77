"""The control loops of a multirotor, in one table.

Every name, alias, channel and code of a loop is defined here and nowhere else. This
module imports nothing of the package, so every layer may use it.

Inner loops (``roll``, ``pitch``, ``yaw``, ``altitude``) act on the attitude and
thrust and use the SOIPTD model; the lateral loops ``x`` (through ``pitch``) and ``y``
(through ``roll``) act on the closed inner loop.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

__all__ = [
    "INNER_LOOPS",
    "LATERAL_LOOPS",
    "LOOPS",
    "LOOP_CHANNELS",
    "LOOP_NAMES",
    "MARKER_CODES",
    "Loop",
    "find_loop",
    "known_loops_text",
]


@dataclass(frozen=True)
class Loop:
    """One control loop.

    ``output``/``command`` are its canonical measured-output and command channels
    (see ``logs/profiles``). ``marker_code`` is its code in a log's ``mrft`` marker
    channel (0 means no MRFT test); ``override_code`` is the code with which the
    simulator's MRFT switch replaces this loop's controller. ``at_inner_rate`` says
    whether the simulator steps its controller at the inner-loop rate (else at the
    outer-loop rate).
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

    @property
    def is_lateral(self) -> bool:
        """Whether this loop acts through an inner loop (``x``, ``y``)."""
        return self.kind == "lateral"


LOOPS: tuple[Loop, ...] = (
    Loop("roll", (), "inner", None, "roll", "u_roll", 1, 1, at_inner_rate=True),
    Loop("pitch", (), "inner", None, "pitch", "u_pitch", 2, 2, at_inner_rate=True),
    Loop("yaw", (), "inner", None, "yaw", "u_yaw", 3, 3, at_inner_rate=True),
    Loop(
        "altitude",
        ("z", "alt", "thrust"),
        "inner",
        None,
        "z",
        "u_thrust",
        4,
        4,
        at_inner_rate=False,
    ),
    Loop("x", (), "lateral", "pitch", "x", "a_x", 5, 5, at_inner_rate=False),
    Loop("y", (), "lateral", "roll", "y", "a_y", 6, 6, at_inner_rate=False),
)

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
