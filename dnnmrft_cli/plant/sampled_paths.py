"""The paths of a PID loop under a digital controller, from a sampled process.

:class:`LoopPaths` holds ``L = kp P_p + ki P_i + kd P_d``'s three paths and the
controller's ``s`` on a grid; :func:`derivative_paths` builds them from the sampled
output's and measured rate's responses (:mod:`dnnmrft_cli.plant.loop_paths` explains the
law), :func:`sampled_process_paths` from one discretised process. The lifted cascade
(:mod:`dnnmrft_cli.plant.sampled_cascade`) uses the same.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from dnnmrft_cli.plant.digital import DigitalController
from dnnmrft_cli.plant.discretisation import DiscreteProcess

__all__ = ["LoopPaths", "derivative_paths", "sampled_process_paths"]

Complex = NDArray[np.complex128]


@dataclass(frozen=True)
class LoopPaths:
    """``proportional``, ``integral``, ``derivative`` paths and ``s`` on ``omega`` (rad/s)."""

    omega: NDArray[np.float64]
    proportional: Complex
    integral: Complex
    derivative: Complex
    s: Complex


def _filter(controller: DigitalController, z_inv: Complex) -> Complex | float:
    if controller.derivative_filter_hz is None:
        return 1.0
    a = np.exp(-2 * np.pi * controller.derivative_filter_hz * controller.period_s)
    return np.asarray((1.0 - a) / (1.0 - a * z_inv))


def derivative_paths(
    controller: DigitalController, z_inv: Complex, output: Complex, rate: Complex
) -> tuple[Complex, Complex, Complex, Complex]:
    """``(P_p, P_i, P_d, s)`` from the sampled output and measured-rate responses."""
    period = controller.period_s
    s = np.asarray((1.0 - z_inv) / period)
    measured = rate if controller.derivative == "measured" else s * output
    integral = np.asarray(period * z_inv / (1.0 - z_inv) * output)
    return output, integral, np.asarray(_filter(controller, z_inv) * measured), s


def sampled_process_paths(
    discrete: DiscreteProcess, controller: DigitalController, omega: NDArray[np.float64]
) -> LoopPaths:
    """Paths of one discretised process (the first of the batch) at ``omega``.

    ``X(z) = (zI - Phi)^-1 (Gamma_now + Gamma_prev z^-1) z^-d U(z)``; the output is the
    first state, the measured rate the second.
    """
    w = np.asarray(omega, dtype=float)
    z = np.asarray(np.exp(1j * w * discrete.dt), dtype=complex)
    z_inv = np.asarray(1.0 / z, dtype=complex)
    n = discrete.order
    phi = discrete.phi[0]
    gamma = discrete.gamma_now[0][None, :] + discrete.gamma_prev[0][None, :] * z_inv[:, None]
    system = z[:, None, None] * np.eye(n)[None] - phi[None]
    x = np.linalg.solve(system, gamma[..., None])[..., 0]
    x = x * (z_inv ** int(discrete.delay_steps[0]))[:, None]
    p, i, d, s = derivative_paths(controller, z_inv, x[:, 0], x[:, 1])
    return LoopPaths(w, p, i, d, s)
