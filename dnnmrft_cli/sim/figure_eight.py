"""The seed's benchmark trajectory: a figure-eight (Lemniscate of Gerono, Eq. TrajGen).

Its phase ``sigma(t)`` is a minimum-snap polynomial, rest to rest (the seed flies a
``3 x 1.5 m`` one in 8 s and a ``1.5 x 0.75 m`` one in the y-z plane).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dnnmrft_cli.errors import SpecError
from dnnmrft_cli.sim.curve import Curve, GeronoCurve, plane_axes
from dnnmrft_cli.sim.min_snap import PiecewisePolynomial, min_snap
from dnnmrft_cli.sim.reference import (
    Reference,
    Vec3,
    as_curve,
    dense_sample,
    peaks,
    positive,
    times_of,
    vec3,
)

__all__ = ["FigureEight", "parse_size"]

_SIZE = re.compile(r"^\s*([^\sxX×*]+)\s*[xX×*]\s*([^\sxX×*]+?)\s*m?\s*$")


#: Largest figure-eight length or width [m]: beyond any motion-capture or test field.
MAX_SIZE_M = 1000.0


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
        except ValueError as err:
            msg = f"figure-eight size {text!r}: {part!r} is not a number; {hint}"
            raise SpecError(msg) from err
        if not (math.isfinite(number) and 0.0 < number <= MAX_SIZE_M):
            msg = (
                f"figure-eight size {text!r}: each size must be in (0, {MAX_SIZE_M:g}] m; {hint}"
            )
            raise SpecError(msg)
        numbers.append(number)
    return numbers[0], numbers[1]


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
        object.__setattr__(self, "length", positive(self.length, "figure-eight length"))
        object.__setattr__(self, "width", positive(self.width, "figure-eight width"))
        object.__setattr__(self, "lap_s", positive(self.lap_s, "lap time"))
        if isinstance(self.laps, bool) or not isinstance(self.laps, int | np.integer):
            msg = f"laps must be an integer >= 1, got {self.laps!r}"
            raise SpecError(msg)
        if self.laps < 1:
            msg = f"laps must be >= 1, got {self.laps}"
            raise SpecError(msg)
        object.__setattr__(self, "laps", int(self.laps))
        try:
            plane_axes(self.plane)
        except SpecError as error:
            msg = f"figure-eight {error}"
            raise SpecError(msg) from error
        object.__setattr__(self, "centre", vec3(self.centre, "figure-eight centre"))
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
        return self._phase.evaluate(times_of(t), order)

    def geometry(self) -> GeronoCurve:
        """The figure-eight's geometry, parameter ``u = sigma`` in ``[0, 2 pi]``."""
        return GeronoCurve(self.length, self.width, self.plane, self.centre)

    def curve(self) -> Curve:
        """The figure-eight's :class:`~dnnmrft_cli.sim.curve.GeronoCurve` (``u = sigma``)."""
        return as_curve(self.geometry())

    def sample(self, t: ArrayLike) -> Reference:
        """Position, velocity and acceleration by the chain rule through ``sigma(t)``.

        ``v = p'(sigma) sigma_dot`` and ``a = p''(sigma) sigma_dot^2 + p'(sigma) sigma_ddot``;
        yaw is zero.
        """
        times = times_of(t)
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
