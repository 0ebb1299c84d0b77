"""What the simulator needs from a reference trajectory, and helpers shared by all of them.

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
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Protocol, cast

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dnnmrft_cli.errors import SpecError
from dnnmrft_cli.sim.curve import Curve

__all__ = ["Reference", "Trajectory", "Vec3", "as_curve", "dense_sample", "peaks"]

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


def as_curve(curve: Any) -> Curve:  # noqa: ANN401 - any of the package's curve classes
    """The curve, typed as the :class:`~dnnmrft_cli.sim.curve.Curve` protocol.

    All four classes provide everything the protocol reads, but the protocol declares
    ``closed``, ``u_min`` and ``u_max`` as settable attributes while these classes (frozen
    dataclasses, properties) make them read-only, which mypy will not match structurally.
    """
    return cast("Curve", curve)


def times_of(t: ArrayLike) -> NDArray[np.float64]:
    out: NDArray[np.float64] = np.atleast_1d(np.asarray(t, dtype=float)).ravel()
    return out


def shown(value: object) -> str:
    """``value`` as a user typed it: plain numbers, not ``np.float64(...)``."""
    try:
        return str(np.asarray(value, dtype=float).tolist())
    except (TypeError, ValueError):
        return repr(value)


def vec3(value: Sequence[float] | ArrayLike, what: str) -> Vec3:
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as err:
        msg = f"{what} must be three numbers, got {shown(value)}"
        raise SpecError(msg) from err
    if array.shape != (3,) or not np.all(np.isfinite(array)):
        msg = f"{what} must be three finite numbers, got {shown(value)}"
        raise SpecError(msg)
    return (float(array[0]), float(array[1]), float(array[2]))


def positive(value: float, what: str) -> float:
    try:
        number = float(value)
    except (TypeError, ValueError) as err:
        msg = f"{what} must be a number, got {value!r}"
        raise SpecError(msg) from err
    if not (math.isfinite(number) and number > 0.0):
        msg = f"{what} must be positive and finite, got {value!r}"
        raise SpecError(msg)
    return number


def at_rest(t: NDArray[np.float64], position: Vec3) -> Reference:
    n = t.size
    return Reference(
        t=t,
        p=np.tile(np.asarray(position, dtype=float), (n, 1)),
        v=np.zeros((n, 3)),
        a=np.zeros((n, 3)),
        yaw=np.zeros(n),
    )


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
