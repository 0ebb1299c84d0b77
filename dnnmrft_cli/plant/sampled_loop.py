"""Time-domain simulation of the linear loops as a digital controller runs them.

The plant is discretised exactly (ZOH, fractional delays included); the controller runs
at the same step with ``u = kp e + ki sum(e) dt - kd dy/dt``, where ``dy/dt`` is the
measured rate (the second state of the plant realisation). A cascade feeds the outer
controller's output to the inner loop as its reference and the inner output (the tilt)
to the lateral process. The disturbance enters at the input of the outermost process
(a force, expressed in that process's input units).

The whole loop is one linear time-invariant system ``X[k+1] = A X[k] + B_r r[k] +
B_d d[k]``; this is the independent time-domain check of the frequency-domain ISE and
the baseline the tuning benchmark compares against.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from dnnmrft_cli.errors import SpecError
from dnnmrft_cli.plant.controller import PidGains
from dnnmrft_cli.plant.discretisation import zoh_discretise
from dnnmrft_cli.plant.models import InnerProcess, LateralProcess

__all__ = ["SampledLoop", "sampled_loop"]


@dataclass(frozen=True)
class SampledLoop:
    """Closed loop in discrete time: ``X+ = A X + b_r r + b_d d``; ``y = c_y X``.

    ``y`` is the controlled output (the tracking error is ``r - y``); ``dt`` in seconds.
    Without an integral term the error-integral state does not feed back, and its
    eigenvalue is 0, so :meth:`spectral_radius` is the loop's own.
    """

    dt: float
    a: NDArray[np.float64]
    b_r: NDArray[np.float64]
    b_d: NDArray[np.float64]
    c_y: NDArray[np.float64]

    def simulate(
        self, reference: NDArray[np.float64], disturbance: NDArray[np.float64] | None = None
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Responses to sampled inputs: ``(t [s], y)`` with ``y[k]`` at ``t = k dt``."""
        r = np.asarray(reference, dtype=float)
        d = np.zeros_like(r) if disturbance is None else np.asarray(disturbance, dtype=float)
        x = np.zeros(self.a.shape[0])
        y = np.empty(r.size)
        a, b_r, b_d, c_y = self.a, self.b_r, self.b_d, self.c_y
        for k in range(r.size):
            y[k] = c_y @ x
            x = a @ x + b_r * r[k] + b_d * d[k]
        return np.asarray(np.arange(r.size) * self.dt, dtype=float), y

    def spectral_radius(self) -> float:
        """Largest eigenvalue magnitude (< 1 for a stable loop)."""
        return float(np.max(np.abs(np.linalg.eigvals(self.a))))


def _delayed(
    process: InnerProcess | LateralProcess, dt: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    return zoh_discretise(process, dt).augmented(0)


def sampled_loop(
    process: InnerProcess | LateralProcess,
    gains: PidGains,
    dt: float,
    inner: InnerProcess | None = None,
    inner_gains: PidGains | None = None,
) -> SampledLoop:
    """Discrete closed loop of ``process`` under ``gains``.

    With ``inner`` and ``inner_gains`` the loop is the lateral cascade: ``process`` is the
    lateral process and its input is the output of the inner loop closed with its PD.
    """
    a_o, b_o = _delayed(process, dt)
    size_o = a_o.shape[0]
    if inner is None:
        size = size_o + 1
        a = np.zeros((size, size))
        a[:size_o, :size_o] = a_o
        z = size_o  # integrator of the error
        # u = kp (r - y) + ki z - kd y'
        u_x = np.zeros(size)
        u_x[0] -= gains.kp
        u_x[1] -= gains.kd
        u_x[z] += gains.ki
        a += np.outer(np.pad(b_o, (0, 1)), u_x)
        b_r = np.pad(b_o, (0, 1)) * gains.kp
        a[z, 0] = -dt
        a[z, z] = 1.0 if gains.ki != 0 else 0.0
        b_r[z] = dt
        b_d = np.pad(b_o, (0, 1))
        c_y = np.zeros(size)
        c_y[0] = 1.0
        return SampledLoop(dt, a, b_r, b_d, c_y)
    if inner_gains is None:
        msg = "a cascade needs the inner loop's gains"
        raise SpecError(msg)
    a_i, b_i = _delayed(inner, dt)
    size_i = a_i.shape[0]
    size = size_i + size_o + 1
    oi, oo, z = 0, size_i, size_i + size_o
    a = np.zeros((size, size))
    a[oi:oo, oi:oo] = a_i
    a[oo:z, oo:z] = a_o
    # Lateral process input: inner output (tilt), sampled, plus the disturbance.
    a[oo:z, oi] += b_o
    # Outer PID output is the inner reference: r_in = kp_o (r - y) + ki_o z - kd_o y'.
    r_in_x = np.zeros(size)
    r_in_x[oo] -= gains.kp
    r_in_x[oo + 1] -= gains.kd
    r_in_x[z] += gains.ki
    # Inner PD: u = kp_i (r_in - theta) - kd_i theta'.
    u_x = inner_gains.kp * r_in_x
    u_x[oi] -= inner_gains.kp
    u_x[oi + 1] -= inner_gains.kd
    b_in = np.zeros(size)
    b_in[oi:oo] = b_i
    a += np.outer(b_in, u_x)
    b_r = b_in * inner_gains.kp * gains.kp
    a[z, oo] = -dt
    a[z, z] = 1.0 if gains.ki != 0 else 0.0
    b_r[z] = dt
    b_d = np.zeros(size)
    b_d[oo:z] = b_o
    c_y = np.zeros(size)
    c_y[oo] = 1.0
    return SampledLoop(dt, a, b_r, b_d, c_y)
