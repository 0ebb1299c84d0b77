"""The simulator linearised around hover, against the linear plant models.

:func:`measured_response` flies one vehicle per test frequency with a small sinusoid
added to a loop's command while every loop stays closed, and fits command and output
over whole periods at the loop's rate: ``G = Y / U`` is the small-signal response of
the nonlinear simulator from that command to that output, sampled as the controller
sees it.

:func:`sampled_model_response` is what the linear model predicts for the same samples:
a command held for one controller period ``T`` (zero-order hold) and an output sampled
every ``T`` give ``H(w) = (1/T) sum_m G(j w_m) (1 - exp(-j w_m T)) / (j w_m)``,
``w_m = w + 2 pi m / T`` (the ZOH aliasing sum; ``G`` with its true delay). For the
lateral loops ``G = G_in,cl G_out`` with the inner PD closed in continuous time and the
inner hold modelled as a delay of half an inner period (the only approximation).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from dnnmrft_cli.loops import MRFT_BETA, loop_named
from dnnmrft_cli.mrft.describing_function import harmonic_balance_phase
from dnnmrft_cli.plant.frequency import frequency_at_phase, process_grid
from dnnmrft_cli.serialise import Result, jsonable
from dnnmrft_cli.sim.errors import SimulationError
from dnnmrft_cli.sim.flight import Excitation, FlightGains, fly
from dnnmrft_cli.sim.trajectories import Hover
from dnnmrft_cli.sim.vehicle import Vehicle

__all__ = [
    "ResponseCheck",
    "check_linearisation",
    "measured_response",
    "sampled_model_response",
]


ComplexFn = Callable[[NDArray[np.float64]], NDArray[np.complex128]]


def sampled_model_response(
    g: ComplexFn, omega: NDArray[np.float64], period_s: float, terms: int = 400
) -> NDArray[np.complex128]:
    """The ZOH aliasing sum of ``g`` at ``omega`` for controller period ``period_s``."""
    w = np.asarray(omega, dtype=float)
    m = np.arange(-terms, terms + 1)
    wm = w[:, None] + 2.0 * np.pi * m[None, :] / period_s
    hold = (1.0 - np.exp(-1j * wm * period_s)) / (1j * wm)
    values = g(wm.ravel()).reshape(wm.shape)
    out: NDArray[np.complex128] = (values * hold).sum(axis=1) / period_s
    return out


def _model(vehicle: Vehicle, gains: FlightGains, loop: str) -> tuple[ComplexFn, float]:
    lin = vehicle.linear_parameters()
    inner_period = 1.0 / vehicle.inner_hz
    outer_period = 1.0 / vehicle.outer_hz
    found = loop_named(loop)
    inner_loop = found.inner
    if inner_loop is None:
        process = lin.loop(loop)
        period = inner_period if found.at_inner_rate else outer_period
        return process.frequency_response, period
    inner = lin.loop(inner_loop)
    outer = lin.loop(loop)
    pd = getattr(gains, inner_loop)

    def cascade(w: NDArray[np.float64]) -> NDArray[np.complex128]:
        s = 1j * w
        gi = inner.frequency_response(w) * np.exp(-s * inner_period / 2.0)
        closed = pd.kp * gi / (1.0 + (pd.kp + pd.kd * s) * gi)
        out: NDArray[np.complex128] = closed * outer.frequency_response(w)
        return out

    return cascade, outer_period


@dataclass(frozen=True)
class ResponseCheck(Result):
    """Measured against predicted response of one loop.

    Attributes
    ----------
    loop : str
        Loop name.
    omega_rad_s : ndarray
        Test frequencies.
    measured, model : ndarray of complex
        Simulator and linear-model responses (command units to output units).
    magnitude_error : ndarray
        ``|measured| / |model| - 1``.
    phase_error_deg : ndarray
        ``angle(measured / model)`` [deg].
    omega_mrft_rad_s : float
        Where the model's phase is ``-180 + arcsin(-0.73)`` deg (the MRFT's test point).

    """

    loop: str
    omega_rad_s: NDArray[np.float64]
    measured: NDArray[np.complex128]
    model: NDArray[np.complex128]
    magnitude_error: NDArray[np.float64]
    phase_error_deg: NDArray[np.float64]
    omega_mrft_rad_s: float

    def to_dict(self) -> dict[str, object]:
        """JSON-ready."""
        return {
            **super().to_dict(),
            "max_magnitude_error": jsonable(np.max(np.abs(self.magnitude_error))),
            "max_phase_error_deg": jsonable(np.max(np.abs(self.phase_error_deg))),
        }


def _fit(t: NDArray[np.float64], y: NDArray[np.float64], omega: float) -> complex:
    """Complex amplitude ``Y`` of ``y ~ Re(Y e^{j w t}) + c0 + c1 t`` (least squares)."""
    basis = np.column_stack([np.cos(omega * t), -np.sin(omega * t), np.ones_like(t), t])
    coef, *_ = np.linalg.lstsq(basis, y, rcond=None)
    return complex(coef[0], coef[1])


def mrft_frequency(
    vehicle: Vehicle, gains: FlightGains, loop: str, beta: float = MRFT_BETA
) -> float:
    """Frequency [rad/s] where the loop's model phase is ``-pi + arcsin(beta)``."""
    fn, _ = _model(vehicle, gains, loop)
    lin = vehicle.linear_parameters()
    grid = process_grid(lin.loop(loop))
    target = float(harmonic_balance_phase(beta))
    return float(np.ravel(frequency_at_phase(fn, target, grid, integrators=1))[0])


def measured_response(
    vehicle: Vehicle,
    gains: FlightGains,
    loop: str,
    omega: Sequence[float] | NDArray[np.float64],
    amplitude: float | None = None,
    periods: int = 6,
) -> NDArray[np.complex128]:
    """Small-signal response of the simulator from ``loop``'s command to its output."""
    found = loop_named(loop)
    output, command = found.output, found.command
    w = np.asarray(omega, dtype=float)
    amp = found.probe_amplitude if amplitude is None else amplitude
    settle = max(2.0, float(4 * 2 * np.pi / w.min()))
    window = max(1.0, float(periods * 2 * np.pi / w.min()))
    start = 1.0
    duration = start + settle + window
    trajectory = Hover(position=(0.0, 0.0, 1.0), duration_s=duration)
    noiseless = _noiseless(vehicle)
    flight = fly(
        [noiseless] * len(w),
        gains,
        trajectory,
        lead_s=0.0,
        tail_s=0.0,
        mrft=Excitation(loop, (amp,) * len(w), tuple(w), start),
    )
    failed = [s for s in flight.status if s != "ok"]
    if failed:
        msg = f"the linearisation flight of {loop} failed: {failed[0]}"
        raise SimulationError(msg)
    every = 1 if found.at_inner_rate else round(vehicle.inner_hz / vehicle.outer_hz)
    t = flight.t[::every]
    out = np.empty(len(w), dtype=complex)
    for i, wi in enumerate(w):
        lo = start + settle
        # whole periods of this frequency
        hi = lo + max(periods, math.ceil(window * wi / (2 * np.pi))) * 2 * np.pi / wi
        sel = (t >= lo) & (t < min(hi, t[-1]))
        u = flight.column(command, i)[::every][sel]
        y = flight.column(output, i)[::every][sel]
        out[i] = _fit(t[sel], y, wi) / _fit(t[sel], u, wi)
    return out


def _noiseless(vehicle: Vehicle) -> Vehicle:

    return replace(
        vehicle,
        attitude_noise_rad=0.0,
        rate_noise_rad_s=0.0,
        position_noise_m=0.0,
        velocity_noise_m_s=0.0,
    )


def check_linearisation(
    vehicle: Vehicle,
    gains: FlightGains,
    loop: str,
    points: int = 9,
    band: tuple[float, float] = (0.2, 2.0),
) -> ResponseCheck:
    """Measured against model response over ``band`` times the MRFT frequency."""
    w0 = mrft_frequency(vehicle, gains, loop)
    omega = w0 * np.geomspace(band[0], band[1], points)
    measured = measured_response(vehicle, gains, loop, omega)
    fn, period = _model(vehicle, gains, loop)
    model = sampled_model_response(fn, omega, period)
    ratio = measured / model
    return ResponseCheck(
        loop=loop,
        omega_rad_s=omega,
        measured=measured,
        model=model,
        magnitude_error=np.abs(ratio) - 1.0,
        phase_error_deg=np.degrees(np.angle(ratio)),
        omega_mrft_rad_s=w0,
    )
