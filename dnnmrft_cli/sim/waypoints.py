"""Timed waypoints: a per-axis minimum-snap trajectory through them, read from a CSV."""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dnnmrft_cli.errors import ResourceLimitError, SpecError
from dnnmrft_cli.sim.curve import Curve
from dnnmrft_cli.sim.min_snap import PiecewisePolynomial, StackedPolynomials, min_snap
from dnnmrft_cli.sim.reference import Reference, Trajectory, Vec3, as_curve, shown, times_of, vec3

__all__ = ["MAX_WAYPOINTS", "MAX_WAYPOINT_FILE_BYTES", "TimeCurve", "Waypoints"]

#: Most waypoints a trajectory takes (a 900 s flight with a waypoint every 45 ms).
MAX_WAYPOINTS = 20_000
#: Largest waypoint file read [bytes] (20,000 rows of five numbers fit in 2 MB).
MAX_WAYPOINT_FILE_BYTES = 4 << 20


def _read_text(path: Path) -> str:
    """The text of a waypoint file no larger than :data:`MAX_WAYPOINT_FILE_BYTES`."""
    try:
        size = path.stat().st_size
        if size > MAX_WAYPOINT_FILE_BYTES:
            msg = (
                f"waypoint file {path} is {size / 2**20:.1f} MiB; the simulator reads at "
                f"most {MAX_WAYPOINT_FILE_BYTES >> 20} MiB ({MAX_WAYPOINTS} waypoints)"
            )
            raise ResourceLimitError(msg)
        return path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as err:
        msg = f"cannot read waypoint file {path}: {err}"
        raise SpecError(msg) from err


def _yaws(values: object, n: int) -> NDArray[np.float64]:
    """``n`` finite waypoint yaws [rad]."""
    try:
        yaws = np.asarray(values, dtype=float)
    except (TypeError, ValueError) as err:
        msg = "waypoint yaws must be numbers"
        raise SpecError(msg) from err
    if yaws.shape != (n,) or not np.all(np.isfinite(yaws)):
        msg = f"need {n} finite waypoint yaws, got {shown(values)}"
        raise SpecError(msg)
    return yaws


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
    _stacks: dict[tuple[int, ...], StackedPolynomials] = field(
        init=False, repr=False, compare=False, default_factory=dict
    )

    def __post_init__(self) -> None:
        try:
            times = np.asarray(self.times, dtype=float)
        except (TypeError, ValueError) as err:
            msg = "waypoint times must be numbers"
            raise SpecError(msg) from err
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
        if times.size > MAX_WAYPOINTS:
            msg = f"{times.size} waypoints are more than the {MAX_WAYPOINTS} the simulator takes"
            raise ResourceLimitError(msg)
        if len(self.positions) != times.size:
            msg = f"{times.size} waypoint times but {len(self.positions)} positions"
            raise SpecError(msg)
        positions = tuple(
            vec3(p, f"waypoint {i + 1} position") for i, p in enumerate(self.positions)
        )
        object.__setattr__(self, "times", tuple(float(x) for x in times))
        object.__setattr__(self, "positions", positions)
        xyz = np.asarray(positions, dtype=float)
        object.__setattr__(self, "_axes", tuple(min_snap(times, xyz[:, k]) for k in range(3)))
        yaw_poly: PiecewisePolynomial | None = None
        if self.yaws is not None:
            yaws = _yaws(self.yaws, times.size)
            object.__setattr__(self, "yaws", tuple(float(y) for y in yaws))
            yaw_poly = min_snap(times, np.unwrap(yaws))
        object.__setattr__(self, "_yaw", yaw_poly)

    def speed_bounds(self, t: ArrayLike, axes: Sequence[int] = (0, 1, 2)) -> NDArray[np.float64]:
        """An upper bound of the speed on ``axes`` over each interval between the times ``t``.

        ``t`` increasing; shape ``(n - 1,)``. Per piece, each axis's velocity is at most
        the sum of its coefficients' magnitudes over the piece's length; an interval takes
        the largest bound of the pieces it touches (the first or last piece's beyond the
        knots, where the reference is at rest: a bound all the same).
        """
        times = times_of(t)
        breaks = self._axes[0].breaks
        per_axis = np.stack(
            [np.abs(self._axes[i]._derivative_coefficients(1)).sum(axis=1) for i in axes]  # noqa: SLF001
        )
        piece_bound = np.sqrt(np.sum(per_axis**2, axis=0)) / np.diff(breaks)
        if times.size < 2:
            return np.zeros(0)
        last = breaks.size - 2
        lo = np.clip(np.searchsorted(breaks, times[:-1], side="right") - 1, 0, last)
        hi = np.clip(np.searchsorted(breaks, times[1:], side="left") - 1, 0, last)
        # pieces lo[j] .. lo[j + 1] - 1 (at least lo[j]), and hi[j] <= lo[j + 1]
        out: NDArray[np.float64] = np.maximum(np.maximum.reduceat(piece_bound, lo), piece_bound[hi])
        return out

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
        text = _read_text(Path(path))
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
            except ValueError as err:
                msg = f"waypoint file {where}, line {number}: not a number in {line!r}"
                raise SpecError(msg) from err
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
            raise type(error)(msg) from error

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
        times = times_of(t)

        def axes(order: int) -> NDArray[np.float64]:
            return np.column_stack([axis.evaluate(times, order) for axis in self._axes])

        yaw = np.zeros(times.size) if self._yaw is None else self._yaw.evaluate(times)
        return Reference(t=times, p=axes(0), v=axes(1), a=axes(2), yaw=yaw)

    def derivatives(
        self, t: ArrayLike, orders: Sequence[int], axes: Sequence[int] = (0, 1, 2)
    ) -> list[NDArray[np.float64]]:
        """The position (order 0) and its time derivatives of ``orders`` on ``axes``.

        Each ``(n, len(axes))``. What :class:`TimeCurve` reads for the contouring errors:
        only the orders and axes asked for, together
        (:class:`~dnnmrft_cli.sim.min_snap.StackedPolynomials`, equal to :meth:`sample`'s
        values to the rounding of their terms).
        """
        key = tuple(axes)
        stack = self._stacks.get(key)
        if stack is None:
            stack = self._stacks[key] = StackedPolynomials(tuple(self._axes[i] for i in key))
        return stack.evaluate(times_of(t), orders)

    def curve(self) -> Curve:
        """The reference path with time as its parameter (a :class:`TimeCurve`)."""
        return as_curve(TimeCurve(self))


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

    def derivatives(
        self, u: NDArray[np.float64], axes: Sequence[int] = (0, 1, 2)
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """Positions, velocities and accelerations at times ``u`` on ``axes``, together.

        The contouring errors evaluate all three at millions of times
        (:func:`~dnnmrft_cli.sim.metrics.contouring_errors`); a trajectory that can
        (:meth:`Waypoints.derivatives`) evaluates them at once, else they come from its
        sample.
        """
        p, v, a = self._at(u, (0, 1, 2), axes)
        return p, v, a

    def _at(
        self, u: NDArray[np.float64], orders: tuple[int, ...], axes: Sequence[int] = (0, 1, 2)
    ) -> list[NDArray[np.float64]]:
        together = getattr(self.trajectory, "derivatives", None)
        if together is not None:
            out: list[NDArray[np.float64]] = together(u, orders, axes)
            return out
        reference = self.trajectory.sample(u)
        cols = list(axes)
        return [(reference.p, reference.v, reference.a)[order][:, cols] for order in orders]

    def speed_bounds(self, u: NDArray[np.float64], axes: Sequence[int]) -> NDArray[np.float64]:
        """An upper bound of the speed on ``axes`` over each interval between the ``u``.

        Where the trajectory can (:meth:`Waypoints.speed_bounds`); else infinite, which
        rules nothing out in the contouring errors.
        """
        bounds = getattr(self.trajectory, "speed_bounds", None)
        if bounds is None:
            return np.full(max(np.asarray(u).size - 1, 0), np.inf)
        out: NDArray[np.float64] = bounds(u, axes)
        return out

    def point_on(self, u: NDArray[np.float64], axes: Sequence[int]) -> NDArray[np.float64]:
        """Positions at times ``u`` on ``axes`` only (the contouring errors' projection)."""
        return self._at(u, (0,), axes)[0]

    def point(self, u: NDArray[np.float64]) -> NDArray[np.float64]:
        """Positions at times ``u``."""
        return self._at(u, (0,))[0]

    def d1(self, u: NDArray[np.float64]) -> NDArray[np.float64]:
        """Velocities at times ``u``."""
        return self._at(u, (1,))[0]

    def d2(self, u: NDArray[np.float64]) -> NDArray[np.float64]:
        """Accelerations at times ``u``."""
        return self._at(u, (2,))[0]
