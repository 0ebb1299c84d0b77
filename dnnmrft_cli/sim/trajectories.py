"""Reference trajectories for the nonlinear multirotor simulator (seed section TrajGen).

World frame ENU (z up), metres, seconds, radians. Every trajectory is a frozen dataclass
with

* ``duration_s``: the time the reference moves (or is defined) for [s];
* ``start_position``: where the reference starts, a 3-tuple [m];
* ``sample(t)``: a :class:`Reference` with position, velocity and acceleration from exact
  analytic derivatives (the seed feeds ``p_dot_ref`` and ``p_ddot_ref`` forward, Eq.
  outer_loop_controller). Before ``t = 0`` and after ``duration_s`` the reference holds its
  end point at rest;
* ``curve()``: the whole reference geometry as a :class:`~dnnmrft_cli.sim.curve.Curve`, for
  the contouring error.

The seed's benchmark is :class:`FigureEight`: a Lemniscate of Gerono (Eq. TrajGen) whose
phase ``sigma(t)`` is a minimum-snap polynomial, rest to rest (the seed flies a
``3 x 1.5 m`` one in 8 s and a ``1.5 x 0.75 m`` one in the y-z plane).
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol, cast

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dnnmrft_cli.errors import SpecError
from dnnmrft_cli.sim.curve import Curve, GeronoCurve, PointCurve, PolylineCurve, plane_axes
from dnnmrft_cli.sim.min_snap import PiecewisePolynomial, min_snap

__all__ = [
    "FigureEight",
    "Hover",
    "Reference",
    "Steps",
    "TimeCurve",
    "Trajectory",
    "Waypoints",
    "dense_sample",
    "parse_size",
    "peaks",
]

Vec3 = tuple[float, float, float]


@dataclass(frozen=True, eq=False)
class Reference:
    """A sampled reference: what the position controller is asked to follow.

    Attributes
    ----------
    t : ndarray, shape (n,)
        Times [s].
    p : ndarray, shape (n, 3)
        Position reference [m], ENU world frame.
    v : ndarray, shape (n, 3)
        Velocity reference [m/s] (exact derivative of ``p``).
    a : ndarray, shape (n, 3)
        Acceleration reference [m/s^2] (exact second derivative of ``p``).
    yaw : ndarray, shape (n,)
        Yaw reference [rad].

    """

    t: NDArray[np.float64]
    p: NDArray[np.float64]
    v: NDArray[np.float64]
    a: NDArray[np.float64]
    yaw: NDArray[np.float64]


class Trajectory(Protocol):
    """What the simulator needs from a reference trajectory."""

    @property
    def duration_s(self) -> float:
        """Length of the reference [s]."""
        ...

    @property
    def start_position(self) -> Vec3:
        """Position reference at ``t = 0`` [m]."""
        ...

    def sample(self, t: ArrayLike) -> Reference:
        """The reference at the times ``t`` [s]."""
        ...

    def curve(self) -> Curve:
        """The whole reference geometry (for the contouring error)."""
        ...


def _as_curve(curve: GeronoCurve | PointCurve | PolylineCurve | TimeCurve) -> Curve:
    """The curve, typed as the :class:`~dnnmrft_cli.sim.curve.Curve` protocol.

    All four classes provide everything the protocol reads, but the protocol declares
    ``closed``, ``u_min`` and ``u_max`` as settable attributes while these classes (frozen
    dataclasses, properties) make them read-only, which mypy will not match structurally.
    """
    return cast("Curve", curve)


def _times(t: ArrayLike) -> NDArray[np.float64]:
    out: NDArray[np.float64] = np.atleast_1d(np.asarray(t, dtype=float)).ravel()
    return out


def _shown(value: object) -> str:
    """``value`` as a user typed it: plain numbers, not ``np.float64(...)``."""
    try:
        return str(np.asarray(value, dtype=float).tolist())
    except (TypeError, ValueError):
        return repr(value)


def _vec3(value: Sequence[float] | ArrayLike, what: str) -> Vec3:
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        msg = f"{what} must be three numbers, got {_shown(value)}"
        raise SpecError(msg) from None
    if array.shape != (3,) or not np.all(np.isfinite(array)):
        msg = f"{what} must be three finite numbers, got {_shown(value)}"
        raise SpecError(msg)
    return (float(array[0]), float(array[1]), float(array[2]))


def _positive(value: float, what: str) -> float:
    try:
        number = float(value)
    except (TypeError, ValueError):
        msg = f"{what} must be a number, got {value!r}"
        raise SpecError(msg) from None
    if not (math.isfinite(number) and number > 0.0):
        msg = f"{what} must be positive and finite, got {value!r}"
        raise SpecError(msg)
    return number


def _at_rest(t: NDArray[np.float64], position: Vec3) -> Reference:
    n = t.size
    return Reference(
        t=t,
        p=np.tile(np.asarray(position, dtype=float), (n, 1)),
        v=np.zeros((n, 3)),
        a=np.zeros((n, 3)),
        yaw=np.zeros(n),
    )


_SIZE = re.compile(r"^\s*([^\sxX×*]+)\s*[xX×*]\s*([^\sxX×*]+?)\s*m?\s*$")


def parse_size(text: str) -> tuple[float, float]:
    """Parse a figure-eight size ``"LENGTHxWIDTH"`` in metres, e.g. ``"3x1.5"``.

    ``x``, ``X``, ``×`` or ``*`` separate the two numbers; spaces and a trailing ``m`` are
    allowed (``"3 x 1.5 m"``).

    Returns
    -------
    length, width : float
        Both positive and finite [m].

    Raises
    ------
    SpecError
        If the text is not two positive numbers separated by ``x``.

    """
    match = _SIZE.match(text)
    hint = "expected LENGTHxWIDTH in metres, e.g. '3x1.5'"
    if match is None:
        msg = f"figure-eight size {text!r} is not understood; {hint}"
        raise SpecError(msg)
    numbers: list[float] = []
    for part in match.groups():
        try:
            number = float(part)
        except ValueError:
            msg = f"figure-eight size {text!r}: {part!r} is not a number; {hint}"
            raise SpecError(msg) from None
        if not (math.isfinite(number) and number > 0.0):
            msg = f"figure-eight size {text!r}: sizes must be positive and finite; {hint}"
            raise SpecError(msg)
        numbers.append(number)
    return numbers[0], numbers[1]


def dense_sample(trajectory: Trajectory, dt_s: float = 1e-3) -> Reference:
    """The reference every ``dt_s`` seconds from ``0`` to ``duration_s`` (both included)."""
    n = max(2, math.ceil(trajectory.duration_s / dt_s) + 1)
    return trajectory.sample(np.linspace(0.0, trajectory.duration_s, n))


def peaks(reference: Reference) -> tuple[float, float]:
    """Largest speed [m/s] and acceleration magnitude [m/s^2] of a sampled reference."""
    if reference.t.size == 0:
        return 0.0, 0.0
    speed = float(np.max(np.linalg.norm(reference.v, axis=1)))
    acceleration = float(np.max(np.linalg.norm(reference.a, axis=1)))
    return speed, acceleration


@dataclass(frozen=True)
class FigureEight:
    """Figure-eight (Lemniscate of Gerono, seed Eq. TrajGen) with a minimum-snap phase.

    ``p = centre + (length / 2) cos(sigma) e_long + (width / 2) sin(2 sigma) e_short``: the
    geometry of :class:`~dnnmrft_cli.sim.curve.GeronoCurve` (``plane_axes`` gives the long
    and short axes: y and x in ``xy``, y and z in ``yz``). The phase ``sigma(t)`` is the
    minimum-snap polynomial through ``sigma(k lap_s) = 2 pi k``, ``k = 0 .. laps``, rest to
    rest, so position, velocity and acceleration start and end at rest at the first point
    ``centre + (length / 2) e_long``.

    Parameters
    ----------
    length, width : float
        Extent along the long and the short axis [m] (the seed's ``3 x 1.5`` is ``r = 1.5``).
    lap_s : float
        Time per lap [s] (the seed's fastest is 8 s).
    laps : int
        Number of laps, ``>= 1``.
    plane : str
        ``"xy"`` (horizontal, fixed altitude) or ``"yz"`` (vertical).
    centre : tuple of float
        Centre of the figure [m].

    Raises
    ------
    SpecError
        On non-positive sizes or lap time, a non-integer or zero lap count, or an unknown
        plane.

    """

    length: float = 3.0
    width: float = 1.5
    lap_s: float = 8.0
    laps: int = 1
    plane: str = "xy"
    centre: Vec3 = (0.0, 0.0, 1.0)
    _phase: PiecewisePolynomial = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "length", _positive(self.length, "figure-eight length"))
        object.__setattr__(self, "width", _positive(self.width, "figure-eight width"))
        object.__setattr__(self, "lap_s", _positive(self.lap_s, "lap time"))
        if isinstance(self.laps, bool) or not isinstance(self.laps, int | np.integer):
            msg = f"laps must be an integer >= 1, got {self.laps!r}"
            raise SpecError(msg)
        if self.laps < 1:
            msg = f"laps must be >= 1, got {self.laps}"
            raise SpecError(msg)
        object.__setattr__(self, "laps", int(self.laps))
        try:
            plane_axes(self.plane)
        except ValueError as error:
            msg = f"figure-eight {error}"
            raise SpecError(msg) from None
        object.__setattr__(self, "centre", _vec3(self.centre, "figure-eight centre"))
        k = np.arange(self.laps + 1, dtype=float)
        object.__setattr__(self, "_phase", min_snap(k * self.lap_s, 2.0 * np.pi * k))

    @property
    def duration_s(self) -> float:
        """``laps * lap_s`` [s]."""
        return self.laps * self.lap_s

    @property
    def start_position(self) -> Vec3:
        """``centre + (length / 2) e_long`` (``sigma = 0``) [m]."""
        p = self.geometry().point(np.zeros(1))[0]
        return (float(p[0]), float(p[1]), float(p[2]))

    def phase(self, t: ArrayLike, order: int = 0) -> NDArray[np.float64]:
        """``sigma(t)`` [rad] or its ``order``-th time derivative (held outside the run)."""
        return self._phase.evaluate(_times(t), order)

    def geometry(self) -> GeronoCurve:
        """The figure-eight's geometry, parameter ``u = sigma`` in ``[0, 2 pi]``."""
        return GeronoCurve(self.length, self.width, self.plane, self.centre)

    def curve(self) -> Curve:
        """The figure-eight's :class:`~dnnmrft_cli.sim.curve.GeronoCurve` (``u = sigma``)."""
        return _as_curve(self.geometry())

    def sample(self, t: ArrayLike) -> Reference:
        """Position, velocity and acceleration by the chain rule through ``sigma(t)``.

        ``v = p'(sigma) sigma_dot`` and ``a = p''(sigma) sigma_dot^2 + p'(sigma) sigma_ddot``;
        yaw is zero.
        """
        times = _times(t)
        geometry = self.geometry()
        sigma = self.phase(times)
        sigma_dot = self.phase(times, 1)[:, None]
        sigma_ddot = self.phase(times, 2)[:, None]
        d1 = geometry.d1(sigma)
        return Reference(
            t=times,
            p=geometry.point(sigma),
            v=d1 * sigma_dot,
            a=geometry.d2(sigma) * sigma_dot**2 + d1 * sigma_ddot,
            yaw=np.zeros(times.size),
        )

    def peak_speed(self, dt_s: float = 1e-3) -> float:
        """Largest speed over a sample every ``dt_s`` seconds [m/s]."""
        return peaks(dense_sample(self, dt_s))[0]

    def peak_acceleration(self, dt_s: float = 1e-3) -> float:
        """Largest acceleration magnitude over a sample every ``dt_s`` seconds [m/s^2]."""
        return peaks(dense_sample(self, dt_s))[1]


@dataclass(frozen=True)
class Hover:
    """Hold ``position`` for ``duration_s`` seconds (zero velocity and acceleration)."""

    position: Vec3 = (0.0, 0.0, 1.0)
    duration_s: float = 10.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "position", _vec3(self.position, "hover position"))
        object.__setattr__(self, "duration_s", _positive(self.duration_s, "hover duration"))

    @property
    def start_position(self) -> Vec3:
        """The hover position [m]."""
        return self.position

    def sample(self, t: ArrayLike) -> Reference:
        """The constant reference."""
        return _at_rest(_times(t), self.position)

    def curve(self) -> Curve:
        """The single hover point (a :class:`~dnnmrft_cli.sim.curve.PointCurve`)."""
        return _as_curve(PointCurve(self.position))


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
        object.__setattr__(self, "start", _vec3(self.start, "step start"))
        object.__setattr__(self, "duration_s", _positive(self.duration_s, "step duration"))
        steps: list[tuple[float, Vec3]] = []
        for item in self.steps:
            try:
                time, offset = item
                when = float(time)
            except (TypeError, ValueError):
                msg = f"each step must be (time, (dx, dy, dz)), got {item!r}"
                raise SpecError(msg) from None
            if not (0.0 <= when <= self.duration_s):
                msg = f"step time {when} s is outside [0, {self.duration_s}] s"
                raise SpecError(msg)
            if steps and when <= steps[-1][0]:
                msg = f"step times must be strictly increasing, got {when} s after {steps[-1][0]} s"
                raise SpecError(msg)
            steps.append((when, _vec3(offset, f"step offset at {when} s")))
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
        times = _times(t)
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
            return _as_curve(PointCurve(self.start))
        return _as_curve(PolylineCurve(vertices))


@dataclass(frozen=True)
class Waypoints:
    """Per-axis minimum-snap trajectory through timed waypoints, rest to rest.

    Each of x, y, z (and yaw, when given) is :func:`~dnnmrft_cli.sim.min_snap.min_snap`
    through its waypoint values. The reference holds the first waypoint before
    ``times[0]`` (which may be later than 0) and the last one after ``times[-1]``.

    Parameters
    ----------
    times : sequence of float
        Strictly increasing waypoint times [s], ``times[0] >= 0``, at least two.
    positions : sequence of 3-sequences
        Waypoint positions [m].
    yaws : sequence of float, optional
        Waypoint yaw angles [rad]; unwrapped (``numpy.unwrap``) so that the reference turns
        the short way. Without them the yaw reference is zero.

    Raises
    ------
    SpecError
        On fewer than two waypoints, non-increasing, negative or non-finite times,
        non-finite values or mismatched lengths.

    """

    times: tuple[float, ...]
    positions: tuple[Vec3, ...]
    yaws: tuple[float, ...] | None = None
    _axes: tuple[PiecewisePolynomial, ...] = field(init=False, repr=False, compare=False)
    _yaw: PiecewisePolynomial | None = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        try:
            times = np.asarray(self.times, dtype=float)
        except (TypeError, ValueError):
            msg = "waypoint times must be numbers"
            raise SpecError(msg) from None
        if times.ndim != 1 or times.size < 2:
            msg = f"need at least two waypoints, got {times.size}"
            raise SpecError(msg)
        if not np.all(np.isfinite(times)):
            msg = "waypoint times must be finite"
            raise SpecError(msg)
        if times[0] < 0.0:
            msg = f"waypoint times must start at or after 0 s, got {times[0]} s"
            raise SpecError(msg)
        bad = np.flatnonzero(np.diff(times) <= 0.0)
        if bad.size:
            i = int(bad[0])
            msg = (
                f"waypoint times must be strictly increasing: {times[i + 1]} s follows "
                f"{times[i]} s (waypoint {i + 2})"
            )
            raise SpecError(msg)
        if len(self.positions) != times.size:
            msg = f"{times.size} waypoint times but {len(self.positions)} positions"
            raise SpecError(msg)
        positions = tuple(
            _vec3(p, f"waypoint {i + 1} position") for i, p in enumerate(self.positions)
        )
        object.__setattr__(self, "times", tuple(float(x) for x in times))
        object.__setattr__(self, "positions", positions)
        xyz = np.asarray(positions, dtype=float)
        object.__setattr__(self, "_axes", tuple(min_snap(times, xyz[:, k]) for k in range(3)))
        yaw_poly: PiecewisePolynomial | None = None
        if self.yaws is not None:
            try:
                yaws = np.asarray(self.yaws, dtype=float)
            except (TypeError, ValueError):
                msg = "waypoint yaws must be numbers"
                raise SpecError(msg) from None
            if yaws.shape != times.shape or not np.all(np.isfinite(yaws)):
                msg = f"need {times.size} finite waypoint yaws, got {_shown(self.yaws)}"
                raise SpecError(msg)
            object.__setattr__(self, "yaws", tuple(float(y) for y in yaws))
            yaw_poly = min_snap(times, np.unwrap(yaws))
        object.__setattr__(self, "_yaw", yaw_poly)

    @classmethod
    def from_csv(cls, path: str | Path) -> Waypoints:
        """Read waypoints from a CSV file with a header ``t,x,y,z`` and optional ``yaw``.

        Columns may be in any order and separated by commas or whitespace; other columns
        are ignored; ``#`` starts a comment line. Units: s, m, rad.

        Raises
        ------
        SpecError
            If the file cannot be read, a column is missing, a cell is not a number, there
            are fewer than two rows or the times are not strictly increasing.

        """
        where = str(path)
        try:
            text = Path(path).read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as error:
            msg = f"cannot read waypoint file {where}: {error}"
            raise SpecError(msg) from None
        lines = [
            (number, line.strip())
            for number, line in enumerate(text.splitlines(), start=1)
            if line.strip() and not line.lstrip().startswith("#")
        ]
        if not lines:
            msg = f"waypoint file {where} is empty; expected a header t,x,y,z[,yaw]"
            raise SpecError(msg)

        def cells(line: str) -> list[str]:
            return [c.strip() for c in re.split(r"\s*,\s*|\s+", line)]

        header = [name.lower() for name in cells(lines[0][1])]
        missing = [name for name in ("t", "x", "y", "z") if name not in header]
        if missing:
            msg = (
                f"waypoint file {where}: missing column(s) {', '.join(missing)} in header "
                f"{lines[0][1]!r}; expected t,x,y,z[,yaw]"
            )
            raise SpecError(msg)
        wanted = ["t", "x", "y", "z"] + (["yaw"] if "yaw" in header else [])
        columns = [header.index(name) for name in wanted]
        rows: list[list[float]] = []
        for number, line in lines[1:]:
            row = cells(line)
            if len(row) != len(header):
                msg = (
                    f"waypoint file {where}, line {number}: {len(row)} values for "
                    f"{len(header)} columns"
                )
                raise SpecError(msg)
            try:
                rows.append([float(row[c]) for c in columns])
            except ValueError:
                msg = f"waypoint file {where}, line {number}: not a number in {line!r}"
                raise SpecError(msg) from None
        if len(rows) < 2:
            msg = f"waypoint file {where}: need at least two waypoints, got {len(rows)}"
            raise SpecError(msg)
        data = np.asarray(rows, dtype=float)
        try:
            return cls(
                times=tuple(data[:, 0].tolist()),
                positions=tuple((float(r[1]), float(r[2]), float(r[3])) for r in data),
                yaws=tuple(data[:, 4].tolist()) if data.shape[1] > 4 else None,
            )
        except SpecError as error:
            msg = f"waypoint file {where}: {error}"
            raise SpecError(msg) from None

    @property
    def duration_s(self) -> float:
        """Time of the last waypoint [s]."""
        return self.times[-1]

    @property
    def start_position(self) -> Vec3:
        """The first waypoint [m]."""
        return self.positions[0]

    def sample(self, t: ArrayLike) -> Reference:
        """Per-axis minimum-snap position, velocity, acceleration and yaw."""
        times = _times(t)

        def axes(order: int) -> NDArray[np.float64]:
            return np.column_stack([axis.evaluate(times, order) for axis in self._axes])

        yaw = np.zeros(times.size) if self._yaw is None else self._yaw.evaluate(times)
        return Reference(t=times, p=axes(0), v=axes(1), a=axes(2), yaw=yaw)

    def curve(self) -> Curve:
        """The reference path with time as its parameter (a :class:`TimeCurve`)."""
        return _as_curve(TimeCurve(self))


@dataclass(frozen=True)
class TimeCurve:
    """A trajectory's path as a :class:`~dnnmrft_cli.sim.curve.Curve` with ``u = t``.

    ``point(u) = sample(u).p``, ``d1 = v`` and ``d2 = a`` over ``0 <= u <= duration_s``.
    Where the trajectory is at rest ``d1`` is zero.
    """

    trajectory: Trajectory
    closed: bool = False
    u_min: float = 0.0
    u_max: float = field(init=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "u_max", float(self.trajectory.duration_s))

    def point(self, u: NDArray[np.float64]) -> NDArray[np.float64]:
        """Positions at times ``u``."""
        return self.trajectory.sample(u).p

    def d1(self, u: NDArray[np.float64]) -> NDArray[np.float64]:
        """Velocities at times ``u``."""
        return self.trajectory.sample(u).v

    def d2(self, u: NDArray[np.float64]) -> NDArray[np.float64]:
        """Accelerations at times ``u``."""
        return self.trajectory.sample(u).a
