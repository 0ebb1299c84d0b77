"""Set-point references: hold a point (:class:`Hover`) or step between points (:class:`Steps`)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dnnmrft_cli.errors import SpecError
from dnnmrft_cli.sim.curve import Curve, PointCurve, PolylineCurve
from dnnmrft_cli.sim.reference import Reference, Vec3, as_curve, at_rest, positive, times_of, vec3

__all__ = ["Hover", "Steps"]


@dataclass(frozen=True)
class Hover:
    """Hold ``position`` for ``duration_s`` seconds (zero velocity and acceleration)."""

    position: Vec3 = (0.0, 0.0, 1.0)
    duration_s: float = 10.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "position", vec3(self.position, "hover position"))
        object.__setattr__(self, "duration_s", positive(self.duration_s, "hover duration"))

    @property
    def start_position(self) -> Vec3:
        """The hover position [m]."""
        return self.position

    def sample(self, t: ArrayLike) -> Reference:
        """The constant reference."""
        return at_rest(times_of(t), self.position)

    def curve(self) -> Curve:
        """The single hover point (a :class:`~dnnmrft_cli.sim.curve.PointCurve`)."""
        return as_curve(PointCurve(self.position))


_DEFAULT_STEPS: tuple[tuple[float, Vec3], ...] = (
    (2.0, (1.0, 0.0, 0.0)),
    (6.0, (0.0, 1.0, 0.0)),
    (10.0, (0.0, 0.0, 0.5)),
)


@dataclass(frozen=True)
class Steps:
    """Step changes of the position set point: ``start`` plus the offsets applied so far.

    At each ``(time, offset)`` in ``steps`` the set point jumps by ``offset`` [m]
    (cumulative). The velocity and acceleration references are zero throughout (a pure
    step reference, as used for the step-tuned ``PD_in / PD_out`` configuration).

    Raises
    ------
    SpecError
        If the step times are not strictly increasing within ``[0, duration_s]`` or an
        offset is not three finite numbers.

    """

    start: Vec3 = (0.0, 0.0, 1.0)
    steps: tuple[tuple[float, Vec3], ...] = _DEFAULT_STEPS
    duration_s: float = 14.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "start", vec3(self.start, "step start"))
        object.__setattr__(self, "duration_s", positive(self.duration_s, "step duration"))
        steps: list[tuple[float, Vec3]] = []
        for item in self.steps:
            try:
                time, offset = item
                when = float(time)
            except (TypeError, ValueError) as err:
                msg = f"each step must be (time, (dx, dy, dz)), got {item!r}"
                raise SpecError(msg) from err
            if not (0.0 <= when <= self.duration_s):
                msg = f"step time {when} s is outside [0, {self.duration_s}] s"
                raise SpecError(msg)
            if steps and when <= steps[-1][0]:
                msg = f"step times must be strictly increasing, got {when} s after {steps[-1][0]} s"
                raise SpecError(msg)
            steps.append((when, vec3(offset, f"step offset at {when} s")))
        object.__setattr__(self, "steps", tuple(steps))

    @property
    def start_position(self) -> Vec3:
        """The first set point [m]."""
        return self.start

    def set_points(self) -> NDArray[np.float64]:
        """Successive set points, shape ``(len(steps) + 1, 3)``: start, then each step's."""
        offsets = np.array([offset for _, offset in self.steps], dtype=float).reshape(-1, 3)
        out: NDArray[np.float64] = np.asarray(self.start, dtype=float) + np.vstack(
            [np.zeros((1, 3)), np.cumsum(offsets, axis=0)]
        )
        return out

    def sample(self, t: ArrayLike) -> Reference:
        """The set point in force at each time (a step applies from its time on)."""
        times = times_of(t)
        step_times = np.array([time for time, _ in self.steps], dtype=float)
        index = np.searchsorted(step_times, times, side="right")
        n = times.size
        return Reference(
            t=times,
            p=self.set_points()[index],
            v=np.zeros((n, 3)),
            a=np.zeros((n, 3)),
            yaw=np.zeros(n),
        )

    def curve(self) -> Curve:
        """Straight segments through the successive set points (a point without steps)."""
        vertices = self.set_points()
        if len(vertices) < 2:
            return as_curve(PointCurve(self.start))
        return as_curve(PolylineCurve(vertices))
