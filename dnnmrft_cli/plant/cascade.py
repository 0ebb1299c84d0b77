"""Processes seen through a closed inner loop (seed Eq. eq_closed_loop_lat).

The outer (lateral) MRFT and the outer controller see ``G_in,cl(s) G_out(s)``, where
``G_in,cl = kp G_in / (1 + C_in G_in)`` is the inner loop closed with its PD (derivative
on the measurement, so only ``kp`` acts on the inner reference).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from dnnmrft_cli.plant.controller import PidGains
from dnnmrft_cli.plant.digital import CONTINUOUS, DigitalController
from dnnmrft_cli.plant.models import InnerProcess, LateralProcess

__all__ = ["ClosedInnerLoop", "LateralCascade"]


@dataclass(frozen=True)
class ClosedInnerLoop:
    """Inner reference to inner output: ``(kp + ki/s) G / (1 + C G)``."""

    process: InnerProcess
    gains: PidGains

    def frequency_response(self, omega: NDArray[np.float64]) -> NDArray[np.complex128]:
        """Exact response with the true delay."""
        w = np.asarray(omega, dtype=float)
        g = self.process.frequency_response(w)
        s = 1j * w
        forward = self.gains.kp + self.gains.ki / s
        return np.asarray(forward * g / (1.0 + self.gains.frequency_response(w) * g))


@dataclass(frozen=True)
class LateralCascade:
    """The lateral process as its controller sees it: ``G_in,cl(s) G_out(s)``.

    ``inner`` is the attitude process, ``inner_gains`` its PD, ``outer`` the lateral
    process from tilt to position, ``inner_controller`` how the inner PD runs.
    """

    inner: InnerProcess
    inner_gains: PidGains
    outer: LateralProcess
    #: How the inner PD runs (its rate and derivative): with a rate, the outer loop's
    #: paths are the lifted multirate cascade (:mod:`dnnmrft_cli.plant.sampled_cascade`);
    #: :meth:`frequency_response` stays the continuous cascade.
    inner_controller: DigitalController = CONTINUOUS

    #: Poles at the origin (the lateral integrator; the closed inner loop has none).
    integrators = 1

    def frequency_response(self, omega: NDArray[np.float64]) -> NDArray[np.complex128]:
        """Exact response with both true delays."""
        w = np.asarray(omega, dtype=float)
        closed = ClosedInnerLoop(self.inner, self.inner_gains).frequency_response(w)
        return np.asarray(closed * self.outer.frequency_response(w))

    def time_scale(self) -> float:
        """Slowest time constant (seconds): sets the low end of frequency grids."""
        return max(self.outer.time_scale(), self.inner.time_scale())

    def fast_scale(self) -> float:
        """Fastest relevant time (seconds): sets the high end of frequency grids."""
        return min(self.inner.fast_scale(), self.outer.fast_scale())
