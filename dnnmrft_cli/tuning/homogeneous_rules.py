"""Homogeneous tuning rules (seed Eqs. nonparamtunrul, PMconstraints, GMconstraints).

A rule ``(c1, c2, c3)`` turns the MRFT's test point ``(Omega_0, |G(j Omega_0)|)`` into
PID gains: ``Kc = c1/|G|``, ``Ti = c2 2pi/Omega_0``, ``Td = c3 2pi/Omega_0`` (``c2 = inf``
for a PD). The test point is where the process phase is ``-pi + arcsin(beta)``.

* Phase-margin form: the loop crosses 0 dB at ``Omega_0`` with phase ``-pi + phi_m``.
* Gain-margin form: the loop crosses ``-pi`` at ``Omega_0`` with gain ``1/gamma_m``.

Writing ``X = 2 pi c3 - 1/(2 pi c2)`` (the controller's phase lead at ``Omega_0`` is
``arctan X``), the PM form is ``X = tan(phi_m - arcsin beta)``, ``c1 = 1/sqrt(1 + X^2)``
and the GM form is ``X = -beta/sqrt(1 - beta^2)``, ``c1 = 1/(gamma_m sqrt(1 + X^2))``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

__all__ = ["TuningRule", "gm_rule", "pm_rule"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class TuningRule:
    """Homogeneous rule constants (arrays broadcast together); ``c2 = inf`` is a PD."""

    beta: Array
    c1: Array
    c2: Array
    c3: Array

    def gains(self, omega0: Array, magnitude: Array) -> tuple[Array, Array, Array]:
        """``(kp, ki, kd)`` for the test point ``(Omega_0 [rad/s], |G(j Omega_0)|)``."""
        kp = self.c1 / magnitude
        period = 2 * np.pi / omega0
        ki = np.where(np.isinf(self.c2), 0.0, kp / (self.c2 * period))
        kd = kp * self.c3 * period
        return np.asarray(kp), np.asarray(ki), np.asarray(kd)

    @property
    def valid(self) -> NDArray[np.bool_]:
        """Rules with a non-negative derivative and a positive gain."""
        return np.asarray((self.c3 >= 0) & (self.c1 > 0) & np.isfinite(self.c1))


def _integral_lead(c2: Array) -> Array:
    return np.where(np.isinf(c2), 0.0, 1.0 / (2 * np.pi * np.where(np.isinf(c2), 1.0, c2)))


def pm_rule(
    beta: Array | float, phase_margin: Array | float, c2: Array | float = np.inf
) -> TuningRule:
    """Rule with phase margin ``phase_margin`` (rad) at ``Omega_0`` (Eq. PMconstraints)."""
    b, pm, c2a = np.broadcast_arrays(
        *(np.asarray(v, dtype=float) for v in (beta, phase_margin, c2))
    )
    x = np.tan(pm - np.arcsin(b))
    c3 = (x + _integral_lead(c2a)) / (2 * np.pi)
    c1 = 1.0 / np.sqrt(1.0 + x**2)
    # Beyond a quarter turn of lead the tangent wraps: no PD/PID reaches that phase.
    c1 = np.where(np.abs(pm - np.arcsin(b)) < np.pi / 2, c1, np.nan)
    return TuningRule(b, c1, c2a, c3)


def gm_rule(
    beta: Array | float, gain_margin: Array | float, c2: Array | float = np.inf
) -> TuningRule:
    """Rule with gain margin ``gain_margin`` at ``Omega_0`` (Eq. GMconstraints)."""
    b, gm, c2a = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (beta, gain_margin, c2)))
    x = -b / np.sqrt(1.0 - b**2)
    c3 = (x + _integral_lead(c2a)) / (2 * np.pi)
    c1 = 1.0 / (gm * np.sqrt(1.0 + x**2))
    return TuningRule(b, c1, c2a, c3)
