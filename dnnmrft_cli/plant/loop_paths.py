"""The three paths of a PID loop, continuous or as a digital controller runs it.

A PID ``u = kp e + ki integral(e) - kd D`` on a process ``P`` has the loop transfer
function ``L = kp P_p + ki P_i + kd P_d``: :class:`LoopPaths` holds the three paths on a
frequency grid, and ``s``, the controller's differentiator (the ISE's ``1/s`` of a step).

* Continuous (:data:`~dnnmrft_cli.plant.digital.CONTINUOUS`): ``P_p = P``,
  ``P_i = P / s``, ``P_d = s P`` with ``s = j w`` and the true delay.
* Sampled at ``T`` (:class:`~dnnmrft_cli.plant.digital.DigitalController` with a rate):
  ``z = e^{j w T}``, ``P_p = P_y(z)`` the exact zero-order-hold discretisation of the
  delayed process (:mod:`dnnmrft_cli.plant.discretisation`, fractional delays
  included), ``P_i = T z^-1 / (1 - z^-1) P_y(z)``, ``P_d = F(z) P_r(z)`` where ``P_r`` is
  the sampled measured rate (the process's second state) or the difference
  ``(1 - z^-1)/T P_y(z)``, and ``F`` the optional first-order filter; ``s = (1 - z^-1)/T``.
  The grid ends at the Nyquist frequency ``pi / T``, where ``L`` is real.
* A lateral cascade with sampled controllers is lifted to the outer rate
  (:mod:`dnnmrft_cli.plant.sampled_cascade`).

With these, the Nyquist test, the margins and the ISE of :mod:`dnnmrft_cli.tuning` are
the same formulas in both cases (``docs/tuning.md``, "The loop as flown").
"""

from __future__ import annotations

import functools

import numpy as np
from numpy.typing import NDArray

from dnnmrft_cli.errors import SpecError
from dnnmrft_cli.plant.cascade import LateralCascade
from dnnmrft_cli.plant.digital import CONTINUOUS, DigitalController
from dnnmrft_cli.plant.discretisation import DiscreteProcess, zoh_discretise
from dnnmrft_cli.plant.frequency import FrequencyResponse, log_grid, process_grid
from dnnmrft_cli.plant.models import InnerProcess, LateralProcess
from dnnmrft_cli.plant.sampled_cascade import cascade_paths
from dnnmrft_cli.plant.sampled_paths import LoopPaths, sampled_process_paths

__all__ = ["LoopPaths", "controller_grid", "loop_paths", "sampled_process_paths"]



def controller_grid(
    process: FrequencyResponse, controller: DigitalController, per_decade: int = 100
) -> NDArray[np.float64]:
    """The process's grid, cut at the Nyquist frequency of a sampled controller.

    Near Nyquist the sampled delay line turns the phase quickly, so the grid is filled
    there with steps of at most ``pi / (8 (d + 4))`` in ``w T`` (``d`` the delay in
    samples) and ends exactly at ``pi / T``.
    """
    grid = process_grid(process, per_decade)
    if not controller.sampled:
        return grid
    period = controller.period_s
    nyquist = controller.nyquist_rad_s
    delay = _largest_delay(process)
    low = min(grid[0], 0.01 * nyquist)
    body = log_grid(low, nyquist, per_decade)
    steps = int(np.ceil(8 * (delay / period + 4)))
    top = np.linspace(0.0, nyquist, steps + 1)[1:]
    merged = np.unique(np.concatenate([body[body < nyquist], top[top >= body[0]]]))
    merged[-1] = nyquist
    return np.asarray(merged)


def _largest_delay(process: FrequencyResponse) -> float:
    delays = [float(np.max(getattr(process, "tau", 0.0)))]
    delays.extend(
        float(np.max(getattr(getattr(process, part), "tau", 0.0)))
        for part in ("inner", "outer")
        if hasattr(process, part)
    )
    return max(delays)


def loop_paths(
    process: FrequencyResponse,
    controller: DigitalController,
    omega: NDArray[np.float64],
) -> LoopPaths:
    """The paths of ``process`` under ``controller`` at ``omega`` (any frequencies)."""
    w = np.asarray(omega, dtype=float)
    if not controller.sampled:
        if getattr(getattr(process, "inner_controller", CONTINUOUS), "sampled", False):
            msg = "a sampled inner loop needs a sampled outer controller (give both rates)"
            raise SpecError(msg)
        p = process.frequency_response(w)
        s = 1j * w
        return LoopPaths(w, p, p / s, p * s, s)
    if isinstance(process, InnerProcess | LateralProcess):
        return sampled_process_paths(_discrete(process, controller.period_s), controller, w)
    if not isinstance(process, LateralCascade):
        msg = f"no sampled paths for a {type(process).__name__}"
        raise SpecError(msg)
    return cascade_paths(process, controller, w)


@functools.lru_cache(maxsize=256)
def _cached_discrete(process: InnerProcess | LateralProcess, period: float) -> DiscreteProcess:
    return zoh_discretise(process, period)


def _discrete(process: InnerProcess | LateralProcess, period: float) -> DiscreteProcess:
    """The process discretised at ``period``, kept per process (one process is hashable).

    A margin's root refinement evaluates one loop at a few dozen frequencies apart; a
    batch (arrays, not hashable) is discretised each time.
    """
    try:
        return _cached_discrete(process, period)
    except TypeError:
        return zoh_discretise(process, period)
