"""Infinite-horizon integral of the squared error (seed Eq. ISE), exactly.

By Parseval, ``ISE = (1/pi) int_0^inf |E(j w)|^2 dw`` for a stable loop, with the error
of a unit step reference ``E = (1 + kd s P) / (s (1 + C P))`` (derivative on the
measurement) and of a unit ramp ``E = (1 + kd s P) / (s^2 (1 + C P))``. The integral is
taken on the exact frequency response with the true delay, by the trapezoidal rule in
``log w`` (exponentially convergent for these smooth integrands) plus analytic tails.
Unlike a time-domain simulation this has no step size and no horizon.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from dnnmrft_cli.tuning.loop import GriddedLoop, Reference

__all__ = ["integral_square_error"]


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
