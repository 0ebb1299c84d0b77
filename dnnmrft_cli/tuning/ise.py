"""Infinite-horizon integral of the squared error (seed Eq. ISE), exactly.

By Parseval, ``ISE = (1/pi) int_0^inf |E(j w)|^2 dw`` for a stable loop, with the error
of a unit step reference ``E = (1 + kd s P) / (s (1 + C P))`` (derivative on the
measurement) and of a unit ramp ``E = (1 + kd s P) / (s^2 (1 + C P))``. The integral is
taken on the exact frequency response with the true delay, by the trapezoidal rule in
``log w`` (exponentially convergent for these smooth integrands) plus analytic tails.
Unlike a time-domain simulation this has no step size and no horizon.

:func:`gains_ise` is the one place that asks for the ISE of given gains on a process (the
tuner's result, the joint cost, the classes' coverage, the training costs, the evaluation,
the choice of beta); its ``controller`` says how the gains act: :data:`CONTINUOUS_PID`
(the default) is the continuous PID with the derivative on the measurement of
:mod:`dnnmrft_cli.plant.controller`, evaluated by :func:`integral_square_error`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import ClassVar, Protocol, overload

import numpy as np
from numpy.typing import NDArray

from dnnmrft_cli.plant.controller import PidGains
from dnnmrft_cli.plant.frequency import FrequencyResponse
from dnnmrft_cli.tuning.loop import GriddedLoop, Reference

__all__ = ["CONTINUOUS_PID", "ContinuousPid", "Controller", "gains_ise", "integral_square_error"]


def _abs2(z: NDArray[np.complex128]) -> NDArray[np.float64]:
    return np.asarray(z.real**2 + z.imag**2)


def integral_square_error(
    loop: GriddedLoop,
    kp: NDArray[np.float64],
    ki: NDArray[np.float64],
    kd: NDArray[np.float64],
    reference: Reference = "step",
) -> NDArray[np.float64]:
    """ISE of each controller ``(kp[i], ki[i], kd[i])`` on ``loop``; ``inf`` if unstable.

    Unit step or unit ramp reference; the value is in ``(output unit)^2 s``.
    """
    kp, ki, kd = (np.atleast_1d(np.asarray(v, dtype=float)) for v in (kp, ki, kd))
    kp, ki, kd = np.broadcast_arrays(kp, ki, kd)
    open_loop = loop.loop_response(kp, ki, kd)
    order = 1 if reference == "step" else 2
    numerator = 1.0 + loop.derivative_path(kd)
    closed = 1.0 + open_loop
    w = loop.grid
    power = _abs2(numerator) / (_abs2(closed) * w ** (2 * order))
    body = power @ loop.weights
    # |E|^2 is flat below the grid and falls as w^(-2 order) above it.
    tails = power[:, 0] * w[0] + power[:, -1] * w[-1] / (2 * order - 1)
    value = (body + tails) / np.pi
    stable = loop.is_stable(open_loop, ki)
    # A steady-state error (a ramp on a type-1 loop) makes the integral diverge.
    loop_type = loop.loop_type(ki)
    finite = np.isfinite(value) & (loop_type >= order)
    return np.where(stable & finite, value, np.inf)


class Controller(Protocol):
    """How PID gains act on a loop, for the ISE: :meth:`ise` of M controllers on ``loop``."""

    #: What the controller is, for messages (``continuous PID``).
    name: ClassVar[str]

    def ise(
        self,
        loop: GriddedLoop,
        kp: NDArray[np.float64],
        ki: NDArray[np.float64],
        kd: NDArray[np.float64],
        reference: Reference,
    ) -> NDArray[np.float64]:
        """ISE of each controller ``(kp[i], ki[i], kd[i])``; ``inf`` where unstable."""
        ...


@dataclass(frozen=True)
class ContinuousPid:
    """``u = kp e + ki integral(e) - kd dy/dt`` in continuous time (no hold, no sampling)."""

    name: ClassVar[str] = "continuous PID"

    def ise(
        self,
        loop: GriddedLoop,
        kp: NDArray[np.float64],
        ki: NDArray[np.float64],
        kd: NDArray[np.float64],
        reference: Reference,
    ) -> NDArray[np.float64]:
        """:func:`integral_square_error`."""
        return integral_square_error(loop, kp, ki, kd, reference)


#: The controller every ISE is taken with unless another is named.
CONTINUOUS_PID = ContinuousPid()

Gridded = FrequencyResponse | GriddedLoop


@overload
def gains_ise(
    process: Gridded,
    gains: PidGains,
    reference: Reference = "step",
    controller: Controller = CONTINUOUS_PID,
) -> float: ...
@overload
def gains_ise(
    process: Gridded,
    gains: Sequence[PidGains],
    reference: Reference = "step",
    controller: Controller = CONTINUOUS_PID,
) -> NDArray[np.float64]: ...
def gains_ise(
    process: Gridded,
    gains: PidGains | Sequence[PidGains],
    reference: Reference = "step",
    controller: Controller = CONTINUOUS_PID,
) -> float | NDArray[np.float64]:
    """The ISE of ``gains`` on ``process`` for a unit ``reference``; ``inf`` if unstable.

    ``process`` is a process (or cascade) or the :class:`GriddedLoop` of one (to share its
    grid between calls); ``gains`` one :class:`PidGains` (a float comes back) or several
    (an array, one ISE each). The value is in ``(output unit)^2 s``. Overflow in the
    integrand of a loop far from stable is that loop's ``inf``, not a warning.
    """
    loop = process if isinstance(process, GriddedLoop) else GriddedLoop(process)
    many = list(gains) if not isinstance(gains, PidGains) else [gains]
    kp, ki, kd = (np.array([getattr(g, name) for g in many]) for name in ("kp", "ki", "kd"))
    with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
        values = np.asarray(controller.ise(loop, kp, ki, kd, reference), dtype=float)
    return float(values[0]) if isinstance(gains, PidGains) else values
