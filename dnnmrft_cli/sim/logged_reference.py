"""The reference trajectory a log flew, as a trajectory the simulator can fly again.

A log holds the position reference (``x_ref``, ``y_ref``, ``z_ref``, and ``yaw_ref``
where logged) as samples. The simulator's position law also feeds the reference's
velocity and acceleration forward (the seed's outer-loop law), so the replay needs them
too. Where the log holds them (``vx_ref``.. and ``ax_ref``.., all three axes of one),
those samples are flown, linearly interpolated (what the vehicle's controller was fed).
Where they are absent, they are derived from the reference positions: before the first
logged sample and after the last, and across a gap, a step longer than
:data:`GAP_STEPS` times the samples' median step (a set-point that was NaN there, as
PX4 logs an axis it does not control, whose samples the log reader dropped); and
everywhere where none is logged. Derived means: a
least-squares cubic spline through the samples, with a knot every
:data:`KNOT_SPACING_S` (at least every :data:`MIN_KNOT_SAMPLES` samples, at sample
times, so every knot interval holds samples), differentiated exactly. An interpolating
spline would follow the log's rounding: 0.1 mm steps at 125 Hz read as 1.6 m/s^2 of
acceleration; the least-squares one keeps the positions within the rounding and the
derivatives of a smooth reference within a few per cent
(``tests/sim/test_logged_reference.py`` checks it against the figure-eight's exact
derivatives).

The trajectory's ``t = 0`` is the first reference sample kept; before it and after
the last the reference holds its end point at rest, as every trajectory of the
simulator does (:mod:`dnnmrft_cli.sim.reference`). Its curve, for the contouring error,
is the same spline with the time as its parameter (:class:`SplineCurve`), so that the
distances come from the curve's own Newton refinement in ``O(n log n)``; a polyline
through the samples would cost one point-segment pair per sample and vertex (a
10-minute log at 1 kHz: 3.6e11 pairs).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dnnmrft_cli.errors import NothingUsableError, ResourceLimitError
from dnnmrft_cli.sim.curve import Curve
from dnnmrft_cli.sim.reference import Reference, Vec3, times_of

__all__ = [
    "KNOT_SPACING_S",
    "MAX_REPLAY_S",
    "LoggedTrajectory",
    "SplineCurve",
    "moving_window",
]

Array = NDArray[np.float64]

#: Spacing of the position spline's knots [s].
KNOT_SPACING_S = 0.04
#: Fewest reference samples between two knots.
MIN_KNOT_SAMPLES = 4
#: Fewest reference samples a replay needs.
MIN_SAMPLES = 8
#: Longest reference a replay flies [s] (the simulator's memory bounds it further).
MAX_REPLAY_S = 1800.0
#: A reference closer than this to its first (last) position has not started (has
#: ended) moving [m].
MOVING_TOLERANCE_M = 1e-6
#: A step between logged velocity (acceleration) samples longer than this many times
#: their median step is a gap: the set-point was absent there, and the positions'
#: derivative is flown instead of an interpolation across it.
GAP_STEPS = 5.0


def moving_window(
    t: ArrayLike, p: ArrayLike, tolerance_m: float = MOVING_TOLERANCE_M
) -> tuple[float, float]:
    """``(start, end)`` times [s] while the reference ``p`` (``(n, 3)``) moves.

    From the last sample still at the first position to the first sample already at the
    last position (within ``tolerance_m``); the whole span for a reference that never
    moves (a hover).
    """
    times = np.asarray(t, dtype=float)
    points = np.asarray(p, dtype=float)
    away_start = np.linalg.norm(points - points[0], axis=1) > tolerance_m
    away_end = np.linalg.norm(points - points[-1], axis=1) > tolerance_m
    if not np.any(away_start):
        return float(times[0]), float(times[-1])
    first = max(int(np.argmax(away_start)) - 1, 0)
    last = min(int(times.size - 1 - np.argmax(away_end[::-1])) + 1, times.size - 1)
    return float(times[first]), float(times[last])


def _knots(t: Array) -> Array:
    """Knot vector of a cubic least-squares spline over sample times ``t``."""
    step = float(np.median(np.diff(t)))
    every = max(MIN_KNOT_SAMPLES, math.ceil(KNOT_SPACING_S / step - 1e-9))
    inner = t[every:-every:every] if t.size > 2 * every else t[:0]
    return np.concatenate([np.repeat(t[0], 4), inner, np.repeat(t[-1], 4)])


@dataclass(frozen=True, eq=False)
class SplineCurve:
    """The reference spline as a :class:`~dnnmrft_cli.sim.curve.Curve` (``u``: time [s])."""

    spline: Any = field(repr=False)
    u_max: float
    u_min: float = 0.0
    closed: bool = False

    def _at(self, u: NDArray[np.float64], order: int) -> NDArray[np.float64]:
        at = np.clip(np.atleast_1d(np.asarray(u, dtype=float)).ravel(), self.u_min, self.u_max)
        f = self.spline if order == 0 else self.spline.derivative(order)
        # In order: the spline's knot search walks forward (10 times faster than at random).
        order_ = np.argsort(at, kind="stable")
        out = np.empty((at.size, 3))
        out[order_] = np.asarray(f(at[order_]), dtype=float).reshape(at.size, 3)
        return out

    def point(self, u: NDArray[np.float64]) -> NDArray[np.float64]:
        """Positions ``p(u)`` [m]."""
        return self._at(u, 0)

    def d1(self, u: NDArray[np.float64]) -> NDArray[np.float64]:
        """``dp/du`` [m/s]."""
        return self._at(u, 1)

    def d2(self, u: NDArray[np.float64]) -> NDArray[np.float64]:
        """``d2p/du2`` [m/s^2]."""
        return self._at(u, 2)


@dataclass(frozen=True, eq=False)
class LoggedTrajectory:
    """A logged reference (module docstring), flyable by :func:`~dnnmrft_cli.sim.flight.fly`.

    Build it with :meth:`from_samples`. ``t0`` is the log time of ``t = 0`` [s];
    ``times`` are the reference samples' times from it.
    """

    t0: float
    times: Array
    positions: Array
    yaws: Array
    _position: Any = field(repr=False)
    _yaw: Any = field(repr=False)
    #: Logged velocity and acceleration references: ``(times from t0, (m, 3) values)``.
    logged_velocity: tuple[Array, Array] | None = field(default=None, repr=False)
    logged_acceleration: tuple[Array, Array] | None = field(default=None, repr=False)

    @classmethod
    def from_samples(
        cls,
        t: ArrayLike,
        p: ArrayLike,
        yaw: ArrayLike | None = None,
        *,
        velocity: tuple[ArrayLike, ArrayLike] | None = None,
        acceleration: tuple[ArrayLike, ArrayLike] | None = None,
    ) -> LoggedTrajectory:
        """The trajectory through reference samples ``p`` (``(n, 3)``) at log times ``t``.

        ``yaw`` (``(n,)`` [rad], unwrapped here) defaults to zero. ``velocity`` and
        ``acceleration`` are logged references ``(log times, (m, 3) values)`` flown in
        place of the positions' derivatives. Raises
        :class:`NothingUsableError` for fewer than :data:`MIN_SAMPLES` samples or
        times that do not increase, :class:`ResourceLimitError` beyond
        :data:`MAX_REPLAY_S`.
        """
        from scipy.interpolate import make_lsq_spline

        times = np.asarray(t, dtype=float)
        points = np.asarray(p, dtype=float)
        if times.ndim != 1 or points.shape != (times.size, 3) or times.size < MIN_SAMPLES:
            msg = f"the reference needs at least {MIN_SAMPLES} samples of x, y and z"
            raise NothingUsableError(msg)
        if not (np.all(np.isfinite(times)) and np.all(np.diff(times) > 0)):
            msg = "the reference's sample times do not increase"
            raise NothingUsableError(msg)
        if not np.all(np.isfinite(points)):
            msg = "the reference positions hold NaN or infinite values"
            raise NothingUsableError(msg)
        span = float(times[-1] - times[0])
        if span > MAX_REPLAY_S:
            msg = f"the reference lasts {span:.0f} s; a replay flies at most {MAX_REPLAY_S:.0f} s"
            raise ResourceLimitError(msg)
        angles = np.zeros(times.size) if yaw is None else np.unwrap(np.asarray(yaw, dtype=float))
        rel = times - times[0]
        knots = _knots(rel)
        position = make_lsq_spline(rel, points, knots, k=3, axis=0)
        heading = make_lsq_spline(rel, angles, knots, k=3)
        t0 = float(times[0])
        return cls(
            t0, rel, points, angles, position, heading,
            _logged(velocity, t0, "velocity"), _logged(acceleration, t0, "acceleration"),
        )  # fmt: skip

    @property
    def duration_s(self) -> float:
        """From the first reference sample to the last [s]."""
        return float(self.times[-1])

    @property
    def start_position(self) -> Vec3:
        """The spline's position at ``t = 0`` [m]."""
        p = np.asarray(self._position(0.0), dtype=float)
        return float(p[0]), float(p[1]), float(p[2])

    def sample(self, t: ArrayLike) -> Reference:
        """Position, velocity, acceleration and yaw at ``t`` [s from ``t0``]."""
        at = times_of(t)
        inside = (at >= 0.0) & (at <= self.duration_s)
        clipped = np.clip(at, 0.0, self.duration_s)
        p = np.asarray(self._position(clipped), dtype=float).reshape(at.size, 3)
        v = self._derivative(self.logged_velocity, clipped, 1)
        a = self._derivative(self.logged_acceleration, clipped, 2)
        v[~inside] = 0.0
        a[~inside] = 0.0
        yaw = np.asarray(self._yaw(clipped), dtype=float).reshape(at.size)
        return Reference(t=at, p=p, v=v, a=a, yaw=yaw)

    def _derivative(self, logged: tuple[Array, Array] | None, t: Array, order: int) -> Array:
        """The logged samples at ``t`` where they cover it, else the positions' derivative."""
        out = np.empty((t.size, 3))
        covered = np.zeros(t.size, dtype=bool)
        if logged is not None:
            out[:], covered = _on_samples(logged, t)
        if not covered.all():
            rest = t[~covered]
            derived = self._position.derivative(order)(rest)
            out[~covered] = np.asarray(derived, dtype=float).reshape(rest.size, 3)
        return out

    def curve(self) -> Curve:
        """The reference spline as a curve (:class:`SplineCurve`)."""
        return SplineCurve(self._position, self.duration_s)


def _logged(
    samples: tuple[ArrayLike, ArrayLike] | None, t0: float, what: str
) -> tuple[Array, Array] | None:
    """Logged reference samples on times from ``t0``, checked; ``None`` when not given."""
    if samples is None:
        return None
    t = np.asarray(samples[0], dtype=float)
    values = np.asarray(samples[1], dtype=float)
    if t.ndim != 1 or values.shape != (t.size, 3) or t.size < 2:
        msg = f"the logged {what} reference needs at least 2 samples of all three axes"
        raise NothingUsableError(msg)
    if not (np.all(np.isfinite(t)) and np.all(np.diff(t) > 0) and np.all(np.isfinite(values))):
        msg = f"the logged {what} reference holds NaN values or times that do not increase"
        raise NothingUsableError(msg)
    return t - t0, values


def _on_samples(samples: tuple[Array, Array], t: Array) -> tuple[Array, NDArray[np.bool_]]:
    """Logged samples linearly interpolated at ``t``, and where they cover ``t``.

    Covered: from the first sample to the last, except strictly inside a gap (a step
    longer than :data:`GAP_STEPS` times the median step).
    """
    times, values = samples
    out = np.column_stack([np.interp(t, times, values[:, j]) for j in range(3)])
    covered = (t >= times[0]) & (t <= times[-1])
    steps = np.diff(times)
    gaps = steps > GAP_STEPS * float(np.median(steps))
    if np.any(gaps):
        before = np.clip(np.searchsorted(times, t, side="right") - 1, 0, steps.size - 1)
        covered &= ~(gaps[before] & (t > times[before]) & (t < times[before + 1]))
    return out, covered
