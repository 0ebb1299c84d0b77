"""A process on a fixed frequency grid, ready for many controllers at once.

Computing the loop's paths once and then sweeping controllers over them is what makes
the tuning fast: one ISE or stability check is a few vector operations on the grid.
The paths are those of the controller as it flies (:mod:`dnnmrft_cli.plant.loop_paths`):
the continuous PID (``P``, ``P/s``, ``s P``), or a digital controller at its rate, on a
grid that ends at its Nyquist frequency. The Nyquist test, the margins and the ISE take
the same form in both cases.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from dnnmrft_cli.plant.controller import PidGains
from dnnmrft_cli.plant.digital import CONTINUOUS, DigitalController
from dnnmrft_cli.plant.frequency import FrequencyResponse, unwrapped_phase
from dnnmrft_cli.plant.loop_paths import controller_grid, loop_paths

__all__ = ["GriddedLoop", "Reference", "grid_margins"]

Reference = Literal["step", "ramp"]


@dataclass(frozen=True)
class GriddedLoop:
    """``process`` under ``controller`` on ``grid`` (rad/s).

    ``response`` is the continuous ``P(j grid)`` (the MRFT test point is a property of
    the process); the loop's paths are those of ``controller`` (continuous by default).
    """

    process: FrequencyResponse
    per_decade: int = 100
    controller: DigitalController = CONTINUOUS
    grid: NDArray[np.float64] = field(init=False)
    response: NDArray[np.complex128] = field(init=False)
    #: Unwrapped phase of ``response`` (rad), starting near ``-pi/2`` per integrator.
    phase: NDArray[np.float64] = field(init=False)
    #: The proportional, integral and derivative paths, and the controller's ``s``.
    _p_prop: NDArray[np.complex128] = field(init=False, repr=False)
    _p_over_s: NDArray[np.complex128] = field(init=False, repr=False)
    _p_times_s: NDArray[np.complex128] = field(init=False, repr=False)
    s: NDArray[np.complex128] = field(init=False, repr=False)
    #: Trapezoidal weights in ``log omega`` for ``int f(omega) d omega`` on ``grid``.
    weights: NDArray[np.float64] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        grid = controller_grid(self.process, self.controller, self.per_decade)
        response = self.process.frequency_response(grid)
        paths = loop_paths(self.process, self.controller, grid)
        object.__setattr__(self, "grid", grid)
        object.__setattr__(self, "response", response)
        object.__setattr__(
            self, "phase", unwrapped_phase(response, -np.pi / 2 * self.process.integrators)
        )
        object.__setattr__(self, "_p_prop", paths.proportional)
        object.__setattr__(self, "_p_over_s", paths.integral)
        object.__setattr__(self, "_p_times_s", paths.derivative)
        object.__setattr__(self, "s", paths.s)
        du = np.diff(np.log(grid))
        weights = np.zeros_like(grid)
        weights[:-1] += 0.5 * du
        weights[1:] += 0.5 * du
        object.__setattr__(self, "weights", weights * grid)

    def loop_response(
        self, kp: NDArray[np.float64], ki: NDArray[np.float64], kd: NDArray[np.float64]
    ) -> NDArray[np.complex128]:
        """``L = C P`` for M controllers: shape ``(M, F)``."""
        return np.asarray(
            kp[:, None] * self._p_prop
            + ki[:, None] * self._p_over_s
            + kd[:, None] * self._p_times_s
        )

    @property
    def sampled(self) -> bool:
        """True when the controller is digital (the grid ends at its Nyquist frequency)."""
        return self.controller.sampled

    def open_loop_at(self, gains: PidGains, omega: NDArray[np.float64]) -> NDArray[np.complex128]:
        """``L`` of one controller at any frequencies (for root refinement off the grid)."""
        paths = loop_paths(self.process, self.controller, np.asarray(omega, dtype=float))
        return np.asarray(
            gains.kp * paths.proportional + gains.ki * paths.integral + gains.kd * paths.derivative
        )

    def derivative_path(self, kd: NDArray[np.float64]) -> NDArray[np.complex128]:
        """``kd j omega P`` for M controllers (the measured-rate feedback)."""
        return np.asarray(kd[:, None] * self._p_times_s)

    def loop_type(self, ki: NDArray[np.float64]) -> NDArray[np.intp]:
        """Poles of ``L = C P`` at the origin for each controller."""
        return np.asarray(self.process.integrators + (np.asarray(ki) != 0).astype(np.intp))

    def is_stable(
        self,
        loop: NDArray[np.complex128],
        ki: NDArray[np.float64],
    ) -> NDArray[np.bool_]:
        """Nyquist (argument principle) test of each closed loop ``1 + L``.

        With ``m`` poles of ``L`` at the origin and none in the open right half plane,
        ``F(s) = s^m (1 + L(s))`` has no poles in the closed right half plane and
        ``F(0) > 0``; the closed loop is stable iff the phase of ``F(j omega)`` rises by
        exactly ``m pi/2`` from 0 to infinity (the big arc adds ``-m pi``).
        """
        m = self.loop_type(ki)
        closed = 1.0 + loop
        # (j w)^m only adds the constant m pi/2 along the axis: count the turns of 1 + L.
        start = np.angle(closed[:, 0]) + m * np.pi / 2
        start = (start + np.pi) % (2 * np.pi) - np.pi
        turn = np.sum(np.angle(closed[:, 1:] / closed[:, :-1]), axis=-1)
        end = start + turn
        start_ok = np.abs(start) < np.pi / 2
        end_ok = np.abs(end - m * np.pi / 2) < np.pi / 2
        return np.asarray(start_ok & end_ok & np.all(np.isfinite(closed), axis=-1))


def grid_margins(
    loop: GriddedLoop, open_loop: NDArray[np.complex128], ki: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Upper gain margin and phase margin (deg) of M loops, interpolated on the grid.

    A fast, vectorised estimate (to the grid's resolution) of what
    :func:`dnnmrft_cli.tuning.margins.stability_margins` computes exactly; used to
    enforce margin constraints inside the optimiser. ``inf`` where no crossover exists.
    """
    loop_type = loop.loop_type(ki)
    log_mag = np.log(np.abs(open_loop))
    phase = unwrapped_phase(open_loop, np.asarray(-np.pi / 2 * loop_type, dtype=float))
    lm0, lm1 = log_mag[:, :-1], log_mag[:, 1:]
    ph0, ph1 = phase[:, :-1], phase[:, 1:]
    gc = (lm0 >= 0) != (lm1 >= 0)
    frac = np.where(gc, lm0 / np.where(gc, lm0 - lm1, 1.0), 0.0)
    ph_at = ph0 + frac * (ph1 - ph0)
    pm = np.degrees((ph_at + 2 * np.pi) % (2 * np.pi) - np.pi)
    pm_min = np.min(np.where(gc, pm, np.inf), axis=-1)
    turns0 = np.floor((ph0 + np.pi) / (2 * np.pi))
    turns1 = np.floor((ph1 + np.pi) / (2 * np.pi))
    pc = turns0 != turns1
    level = -np.pi + 2 * np.pi * np.maximum(turns0, turns1)
    frac = np.where(pc, (ph0 - level) / np.where(pc, ph0 - ph1, 1.0), 0.0)
    lm_at = lm0 + frac * (lm1 - lm0)
    upper = pc & (lm_at < 0)
    gm_min = np.min(np.where(upper, np.exp(-lm_at), np.inf), axis=-1)
    if loop.sampled:
        # At the Nyquist frequency a sampled loop is real: -1 < L < 0 there is a phase
        # crossover at the grid's end, which the turns above may not see.
        end = open_loop[:, -1]
        at_end = (end.real < 0) & (np.abs(end) < 1)
        gm_min = np.minimum(gm_min, np.where(at_end, 1.0 / np.abs(end), np.inf))
    return gm_min, pm_min
