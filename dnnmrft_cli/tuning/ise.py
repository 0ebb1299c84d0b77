"""Infinite-horizon integral of the squared error (seed Eq. ISE), exactly.

By Parseval, ``ISE = (1/pi) int_0^inf |E(j w)|^2 dw`` for a stable loop, with the error
of a unit step reference ``E = (1 + kd s P) / (s (1 + C P))`` (derivative on the
measurement) and of a unit ramp ``E = (1 + kd s P) / (s^2 (1 + C P))``. The integral is
taken on the exact frequency response with the true delay, by the trapezoidal rule in
``log w`` (exponentially convergent for these smooth integrands) plus analytic tails.
Unlike a time-domain simulation this has no step size and no horizon.

:func:`gains_ise` is the one place that asks for the ISE of given gains on a process (the
tuner's result, the joint cost, the classes' coverage, the training costs, the evaluation,
the choice of beta); its ``controller`` says how the gains act: the continuous PID with
the derivative on the measurement of :mod:`dnnmrft_cli.plant.controller` (the default),
or a digital controller at its rate (:class:`~dnnmrft_cli.plant.digital.DigitalController`).

For a digital controller the error is the sampled one and the ISE is ``T sum e[k]^2``: by
Parseval on the unit circle, ``(1/pi) int_0^{pi/T} |N|^2 / (|1 + L|^2 |s|^{2 n}) dw``
with ``s = (1 - z^-1)/T`` (a sampled step is ``1/(T s)``, a ramp ``T z^-1/(T s)^2``)
and ``N = 1 + kd P_d``: the continuous formula with ``j w`` replaced by the
controller's ``s``, up to the Nyquist frequency and without the upper tail.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import overload

import numpy as np
from numpy.typing import NDArray

from dnnmrft_cli.errors import SpecError
from dnnmrft_cli.plant.controller import PidGains
from dnnmrft_cli.plant.digital import CONTINUOUS, DigitalController
from dnnmrft_cli.plant.frequency import FrequencyResponse
from dnnmrft_cli.tuning.loop import GriddedLoop, Reference

__all__ = ["gains_ise", "integral_square_error"]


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
    power = _abs2(numerator) / (_abs2(closed) * _abs2(loop.s[None, :]) ** order)
    body = power @ loop.weights
    # |E|^2 is flat below the grid and falls as w^(-2 order) above it (a sampled loop's
    # integral ends at the grid's end, its Nyquist frequency).
    tails = power[:, 0] * w[0]
    if not loop.sampled:
        tails = tails + power[:, -1] * w[-1] / (2 * order - 1)
    value = (body + tails) / np.pi
    stable = loop.is_stable(open_loop, ki)
    # A steady-state error (a ramp on a type-1 loop) makes the integral diverge.
    loop_type = loop.loop_type(ki)
    finite = np.isfinite(value) & (loop_type >= order)
    return np.where(stable & finite, value, np.inf)


Gridded = FrequencyResponse | GriddedLoop


@overload
def gains_ise(
    process: Gridded,
    gains: PidGains,
    reference: Reference = "step",
    controller: DigitalController = CONTINUOUS,
) -> float: ...
@overload
def gains_ise(
    process: Gridded,
    gains: Sequence[PidGains],
    reference: Reference = "step",
    controller: DigitalController = CONTINUOUS,
) -> NDArray[np.float64]: ...
def gains_ise(
    process: Gridded,
    gains: PidGains | Sequence[PidGains],
    reference: Reference = "step",
    controller: DigitalController = CONTINUOUS,
) -> float | NDArray[np.float64]:
    """The ISE of ``gains`` on ``process`` for a unit ``reference``; ``inf`` if unstable.

    ``process`` is a process (or cascade) or the :class:`GriddedLoop` of one (to share its
    grid between calls; its own controller then applies and ``controller`` must be left
    at its default); ``gains`` one :class:`PidGains` (a float comes back) or several
    (an array, one ISE each). The value is in ``(output unit)^2 s``. Overflow in the
    integrand of a loop far from stable is that loop's ``inf``, not a warning.
    """
    if isinstance(process, GriddedLoop):
        if controller not in (CONTINUOUS, process.controller):
            msg = "a gridded loop carries its controller: grid it with that controller"
            raise SpecError(msg)
        loop = process
    else:
        loop = GriddedLoop(process, controller=controller)
    many = list(gains) if not isinstance(gains, PidGains) else [gains]
    kp, ki, kd = (np.array([getattr(g, name) for g in many]) for name in ("kp", "ki", "kd"))
    with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
        values = np.asarray(integral_square_error(loop, kp, ki, kd, reference), dtype=float)
    return float(values[0]) if isinstance(gains, PidGains) else values
