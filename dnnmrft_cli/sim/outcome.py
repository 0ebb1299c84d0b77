"""What a simulated flight measured: tracking metrics, MRFT cycles, the hover offset.

The tracking metrics are those of the trajectory window (seed section Performance
Assessment), on the logged position; an MRFT test's cycle is found in the log as
``dnnmrft inspect`` finds it and set beside the cycle the linear model predicts; a hover
reports its steady-state offset (the mean position error over its last seconds, Table ess).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dnnmrft_cli.loops import loop_named
from dnnmrft_cli.serialise import Result
from dnnmrft_cli.sim.flight import Flight, FlightGains, MrftInjection
from dnnmrft_cli.sim.metrics import TrackingMetrics, tracking_metrics
from dnnmrft_cli.sim.scenario import Scenario
from dnnmrft_cli.sim.trajectories import Trajectory, dense_sample
from dnnmrft_cli.sim.vehicle import GRAVITY, Vehicle

__all__ = [
    "HOVER_OFFSET_WINDOW_S",
    "MrftCycle",
    "hover_offset",
    "mrft_cycle",
    "scenario_metrics",
    "thrust_problem",
    "vehicle_during",
]

#: The hover offset is the mean error over the last this many seconds of the hover.
HOVER_OFFSET_WINDOW_S = 3.0


@dataclass(frozen=True)
class MrftCycle(Result):
    """The limit cycle of one MRFT test, flown and predicted by the linear model.

    ``period_s``, ``amplitude``, ``beta``, ``cycles``: the steady cycles of the flown test
    as ``dnnmrft inspect`` finds them in the log (NaN and 0 cycles where it finds none);
    ``model_*``: the cycle of the same MRFT on the vehicle's hover linearisation.
    """

    loop: str
    period_s: float
    amplitude: float
    beta: float
    cycles: int
    model_period_s: float
    model_amplitude: float


def thrust_problem(vehicle: Vehicle, trajectory: Trajectory) -> str | None:
    """Why the reference itself needs more collective thrust than the rotors have."""
    # at least 2000 samples of the reference, and one every millisecond
    dt_s = min(1e-3, trajectory.duration_s / 2000.0)
    derivatives = getattr(trajectory, "derivatives", None)
    if derivatives is None:
        a = dense_sample(trajectory, dt_s).a
    else:  # waypoints: only the acceleration, the axes together (a 500 s flight: 500k times)
        n = max(2, math.ceil(trajectory.duration_s / dt_s) + 1)
        a = derivatives(np.linspace(0.0, trajectory.duration_s, n), (2,))[0]
    need = np.linalg.norm(a + np.array([0.0, 0.0, GRAVITY]), axis=1).max()
    available = vehicle.thrust_to_weight * GRAVITY  # full collective, as an acceleration
    if need > available:
        return (
            f"the reference needs {need / GRAVITY:.2f} g of thrust at its peak and vehicle "
            f"'{vehicle.name}' has {vehicle.thrust_to_weight:.2f} g (fly it slower or smaller)"
        )
    return None


def mrft_cycle(
    result_flight: Flight, test: MrftInjection, vehicle: Vehicle, gains: FlightGains
) -> MrftCycle:
    """The flown cycle of ``test`` (found in the log) beside the linear model's."""
    from dnnmrft_cli.mrft.segments import find_segments
    from dnnmrft_cli.mrft.simulator import simulate_mrft
    from dnnmrft_cli.plant.cascade import LateralCascade
    from dnnmrft_cli.plant.models import InnerProcess, LateralProcess

    loop = test.loop
    found = loop_named(loop)
    t = result_flight.t
    out, command = found.output, found.command
    ref = result_flight.column(f"{out}_ref")
    keep = np.isfinite(result_flight.column(out))
    segments = find_segments(
        t[keep],
        result_flight.column(command)[keep],
        result_flight.column(out)[keep],
        [(test.start_s, test.stop_s)],
        reference=ref[keep],
        loop=loop,
    )
    lin = vehicle.linear_parameters()
    if found.inner is not None:
        # the MRFT simulator runs a cascade at one rate: 1 kHz, as the seed's reference
        # code, so that the sampled tilt driving the lateral model is close to continuous
        inner, outer = lin.loop(found.inner), lin.loop(loop)
        assert isinstance(inner, InnerProcess)  # noqa: S101 - an inner loop's process
        assert isinstance(outer, LateralProcess)  # noqa: S101 - a lateral loop's process
        process: Any = LateralCascade(inner, getattr(gains, found.inner), outer)
        rate = 1000.0
    else:
        process = lin.loop(loop)
        rate = vehicle.inner_hz if found.at_inner_rate else vehicle.outer_hz
    model = simulate_mrft(process, test.params, dt=1.0 / rate, duration=12.0).limit_cycle()
    model_period, model_amplitude = float(model.period_s), float(model.amplitude)
    if not segments:
        return MrftCycle(loop, math.nan, math.nan, math.nan, 0, model_period, model_amplitude)
    s = max(segments, key=lambda seg: seg.n_cycles)
    return MrftCycle(
        loop, s.period_s, s.amplitude, s.beta, s.n_cycles, model_period, model_amplitude,
    )  # fmt: skip


def vehicle_during(
    test: MrftInjection,
    vehicle: Vehicle,
    payload: Vehicle | None,
    payload_at_s: float | None,
    warnings: list[str],
) -> Vehicle:
    """The vehicle an MRFT test flew (the payload vehicle if attached before it)."""
    if payload is None or payload_at_s is None or payload_at_s >= test.stop_s:
        return vehicle
    if payload_at_s <= test.start_s:
        return payload
    warnings.append(
        f"the payload is attached during the {test.loop} MRFT test; its model cycle is "
        "the vehicle's before the payload"
    )
    return vehicle


def scenario_metrics(flight: Flight, scenario: Scenario, vehicle: int = 0) -> TrackingMetrics:
    """Tracking metrics of the trajectory window, on the logged (estimated) position.

    ``vehicle``: which vehicle of a batch.
    """
    t = flight.t
    lo = scenario.lead_s
    hi = lo + scenario.trajectory.duration_s
    sel = (t >= lo - 1e-9) & (t <= hi + 1e-9)
    def cols(names: tuple[str, str, str]) -> NDArray[np.float64]:
        return np.column_stack([flight.column(c, vehicle)[sel] for c in names])

    p = cols(("x", "y", "z"))
    p_ref = cols(("x_ref", "y_ref", "z_ref"))
    v = cols(("true_vx", "true_vy", "true_vz"))
    a = np.gradient(v, t[sel], axis=0) if sel.sum() > 1 else np.zeros_like(v)
    curve = scenario.trajectory.curve()
    plane = getattr(scenario.trajectory, "plane", "xy")
    axes = (1, 2) if plane == "yz" else (0, 1)
    return tracking_metrics(
        t[sel],
        p,
        p_ref,
        curve=curve,
        v=v,
        a=a,
        saturated=flight.column("saturated", vehicle)[sel] > 0,
        plane_axes=axes,
    )


def hover_offset(flight: Flight, scenario: Scenario) -> tuple[float, float, float]:
    """Mean logged position less the reference over the hover's last seconds [m].

    The window is the last :data:`HOVER_OFFSET_WINDOW_S` of the trajectory window, or its
    second half if that is shorter (the first half is the vehicle settling).
    """
    t = flight.t
    end = scenario.lead_s + scenario.trajectory.duration_s
    window = min(HOVER_OFFSET_WINDOW_S, 0.5 * scenario.trajectory.duration_s)
    sel = (t >= end - window - 1e-9) & (t <= end + 1e-9)
    offset = [
        float(np.mean(flight.column(axis)[sel] - flight.column(f"{axis}_ref")[sel]))
        for axis in ("x", "y", "z")
    ]
    return offset[0], offset[1], offset[2]
