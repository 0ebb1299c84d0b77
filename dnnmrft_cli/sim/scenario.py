"""Scenarios of ``dnnmrft simulate``: what to fly, and what the flight measured.

Scenarios: ``hover`` (hold a point), ``mrft`` (an MRFT test of one loop from hover, with
the limit cycle the linear model predicts beside the one flown), ``figure8`` (seed Eq.
TrajGen), ``steps`` (position steps) and ``waypoints`` (a CSV of timed waypoints). The
result holds the tracking metrics of the trajectory window (seed section Performance
Assessment), the flight's status (a crash is reported as such, seed Flight 2, never as
a number), the rotor-saturation time, and the log streams in the ``dnnmrft`` profile.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dnnmrft_cli.errors import SpecError
from dnnmrft_cli.loops import LOOP_CHANNELS
from dnnmrft_cli.mrft.law import MrftParameters
from dnnmrft_cli.sim.flight import Fan, Flight, FlightGains, MrftInjection, Wind, fly
from dnnmrft_cli.sim.metrics import TrackingMetrics, tracking_metrics
from dnnmrft_cli.sim.trajectories import (
    FigureEight,
    Hover,
    Steps,
    Trajectory,
    Waypoints,
    dense_sample,
)
from dnnmrft_cli.sim.vehicle import GRAVITY, Vehicle

__all__ = [
    "MRFT_DEFAULTS",
    "SCENARIOS",
    "WIND_MODELS",
    "Scenario",
    "SimulationResult",
    "build_scenario",
    "make_wind",
    "simulate",
]

SCENARIOS = ("hover", "mrft", "figure8", "steps", "waypoints")
#: Largest relay amplitude of an x/y MRFT [m/s^2] (a tilt of about 27 deg).
MAX_LATERAL_H = 5.0
#: Longest flight [s] (its log is kept at the inner-loop rate in memory).
MAX_FLIGHT_S = 900.0
WIND_MODELS = ("steady", "gusty", "fans")
#: Per loop: relay amplitude h (command units) and extremum confirmation samples.
MRFT_DEFAULTS: dict[str, tuple[float, int]] = {
    "roll": (0.06, 5),
    "pitch": (0.06, 5),
    "yaw": (0.4, 5),
    "altitude": (0.1, 10),
    "x": (1.0, 10),
    "y": (1.0, 10),
}
_LOG_CHANNELS = (
    "x", "y", "z", "roll", "pitch", "yaw", "x_ref", "y_ref", "z_ref",
    "roll_ref", "pitch_ref", "yaw_ref", "u_thrust", "u_roll", "u_pitch", "u_yaw",
    "a_x", "a_y", "a_z", "mrft",
)  # fmt: skip


@dataclass(frozen=True)
class Scenario:
    """What to fly: a trajectory, its lead-in and tail, and MRFT tests (flight time)."""

    name: str
    trajectory: Trajectory
    lead_s: float = 2.0
    tail_s: float = 2.0
    mrft: tuple[MrftInjection, ...] = ()
    #: Default tilt limit [deg] of this scenario (0: none, the seed's law).
    tilt_limit_deg: float = 0.0

    @property
    def duration_s(self) -> float:
        """Whole flight [s]."""
        return self.lead_s + self.trajectory.duration_s + self.tail_s


def mrft_parameters(loop: str, h: float | None = None, beta: float = -0.73) -> MrftParameters:
    """The MRFT law for ``loop`` (defaults: :data:`MRFT_DEFAULTS`, beta -0.73).

    ``h`` must fit the command: below 0.5 for the normalised torque and thrust commands
    (a rotor command spans 0 to 1), below ``MAX_LATERAL_H`` m/s^2 for x and y.
    """
    default_h, confirm = MRFT_DEFAULTS[loop]
    h = default_h if h is None else h
    limit = MAX_LATERAL_H if loop in ("x", "y") else 0.5
    unit = "m/s^2" if loop in ("x", "y") else "(normalised command)"
    if not (math.isfinite(h) and 0.0 < h < limit):
        msg = f"the {loop} MRFT amplitude h must be in (0, {limit:g}) {unit}, not {h:g}"
        raise SpecError(msg)
    return MrftParameters(beta=beta, h=h, confirm_samples=confirm)


def build_scenario(
    name: str,
    *,
    loop: str = "roll",
    size: tuple[float, float] = (3.0, 1.5),
    lap_s: float = 8.0,
    laps: int = 1,
    plane: str = "xy",
    waypoints: str | Path | None = None,
    duration_s: float | None = None,
    mrft_h: float | None = None,
    mrft_beta: float = -0.73,
) -> Scenario:
    """The scenario ``name`` (:data:`SCENARIOS`) with the command's options."""
    centre = (0.0, 0.0, 1.5) if plane == "yz" else (0.0, 0.0, 1.0)
    if duration_s is not None and not (math.isfinite(duration_s) and duration_s > 0.0):
        msg = f"the duration must be a positive number of seconds, not {duration_s:g}"
        raise SpecError(msg)
    scenario = _scenario(name, loop, size, lap_s, laps, plane, centre, waypoints,
                         duration_s, mrft_h, mrft_beta)  # fmt: skip
    if scenario.duration_s > MAX_FLIGHT_S:
        msg = (
            f"a {scenario.duration_s:.0f} s flight is longer than the {MAX_FLIGHT_S:.0f} s "
            "the simulator holds (fewer laps, or a shorter one)"
        )
        raise SpecError(msg)
    lowest = float(dense_sample(scenario.trajectory, 1e-2).p[:, 2].min())
    if lowest <= 0.0:
        msg = f"the reference goes down to z = {lowest:.2f} m, into the ground (z = 0)"
        raise SpecError(msg)
    return scenario


def _scenario(
    name: str,
    loop: str,
    size: tuple[float, float],
    lap_s: float,
    laps: int,
    plane: str,
    centre: tuple[float, float, float],
    waypoints: str | Path | None,
    duration_s: float | None,
    mrft_h: float | None,
    mrft_beta: float,
) -> Scenario:
    if name == "hover":
        return Scenario(name, Hover((0.0, 0.0, 1.0), duration_s or 10.0), 1.0, 0.0)
    if name == "mrft":
        if loop not in MRFT_DEFAULTS:
            msg = f"no MRFT for loop '{loop}' (loops: {', '.join(MRFT_DEFAULTS)})"
            raise SpecError(msg)
        length = duration_s or (10.0 if loop in ("x", "y") else 6.0)
        test = MrftInjection(loop, mrft_parameters(loop, mrft_h, mrft_beta), 2.0, 2.0 + length)
        return Scenario(name, Hover((0.0, 0.0, 1.0), length + 4.0), 0.0, 0.0, (test,))
    if name == "figure8":
        traj = FigureEight(size[0], size[1], lap_s, laps, plane, centre)
        return Scenario(name, traj, 2.0, 2.0)
    if name == "steps":
        # a 1 m step asks the seed's outer PD (kp ~ 60 /s^2) for ~60 m/s^2: without a
        # tilt limit the rotors saturate and the vehicle dips 39 cm; 35 deg, as flight
        # stacks limit it (PX4's default is 45 deg), keeps the response a step response
        return Scenario(name, Steps(), 1.0, 2.0, tilt_limit_deg=35.0)
    if name == "waypoints":
        if waypoints is None:
            msg = "the waypoints scenario needs --waypoints FILE (CSV: t,x,y,z[,yaw])"
            raise SpecError(msg)
        return Scenario(name, Waypoints.from_csv(waypoints), 2.0, 2.0)
    msg = f"unknown scenario '{name}' (scenarios: {', '.join(SCENARIOS)})"
    raise SpecError(msg)


def make_wind(speed: float, model: str = "steady", direction_deg: float = 0.0) -> Wind:
    """Wind of ``speed`` [m/s] blowing toward ``direction_deg`` (0 = +x, 90 = +y).

    ``steady``: uniform; ``gusty``: the same mean with Dryden-type gusts of 20 %
    intensity and 5 m length scale; ``fans``: the seed's two lateral fan jets, 3 m
    upwind of the origin, 1.5 m apart, 0.6 m jet radius, ``speed`` on their axes.
    """
    if model not in WIND_MODELS:
        msg = f"unknown wind model '{model}' (models: {', '.join(WIND_MODELS)})"
        raise SpecError(msg)
    if not (math.isfinite(speed) and speed >= 0.0):
        msg = f"wind speed must be >= 0 m/s, not {speed}"
        raise SpecError(msg)
    a = math.radians(direction_deg)
    d = (math.cos(a), math.sin(a), 0.0)
    if model == "fans":
        side = (-d[1], d[0], 0.0)
        fans = tuple(
            Fan(
                centre=(-3.0 * d[0] + o * side[0], -3.0 * d[1] + o * side[1], 1.0),
                direction=d,
                speed=speed,
                radius_m=0.6,
            )
            for o in (-0.75, 0.75)
        )
        return Wind(fans=fans)
    mean = (speed * d[0], speed * d[1], 0.0)
    return Wind(mean=mean, gust_intensity=0.2 if model == "gusty" else 0.0)


@dataclass(frozen=True)
class MrftCycle:
    """The limit cycle of one MRFT test, flown and predicted by the linear model."""

    loop: str
    period_s: float
    amplitude: float
    beta: float
    cycles: int
    model_period_s: float
    model_amplitude: float

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready."""
        return {
            "loop": self.loop,
            "period_s": self.period_s,
            "amplitude": self.amplitude,
            "beta": self.beta,
            "cycles": self.cycles,
            "model_period_s": self.model_period_s,
            "model_amplitude": self.model_amplitude,
        }


@dataclass(frozen=True)
class SimulationResult:
    """One simulated flight and what it measured.

    Attributes
    ----------
    scenario : Scenario
        What was flown.
    vehicle, payload : Vehicle
        The vehicle, and the one after the payload change (or None).
    gains : FlightGains
        The controller's gains; ``gain_sources`` says where each loop's came from.
    flight : Flight
        The logged flight (one vehicle).
    metrics : TrackingMetrics or None
        Over the trajectory window; None if the flight failed.
    mrft : list of MrftCycle
        One per MRFT test.
    warnings : list of str
        Rotor saturation and the like.

    """

    scenario: Scenario
    vehicle: Vehicle
    payload: Vehicle | None
    payload_at_s: float | None
    wind: Wind
    gains: FlightGains
    gain_sources: dict[str, str]
    flight: Flight
    metrics: TrackingMetrics | None
    mrft: list[MrftCycle] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)

    @property
    def status(self) -> str:
        """``ok`` or why the flight ended."""
        return self.flight.status[0]

    def to_dict(self) -> dict[str, Any]:
        """The ``dnnmrft.simulation/1`` object."""
        failed = self.status != "ok"
        return {
            "schema": "dnnmrft.simulation/1",
            "scenario": self.scenario.name,
            "vehicle": self.vehicle.name,
            "payload": None if self.payload is None else self.payload.name,
            "payload_at_s": self.payload_at_s,
            "status": self.status,
            "failure_time_s": float(self.flight.failure_time_s[0]) if failed else None,
            "duration_s": self.scenario.duration_s,
            "trajectory_window_s": [
                self.scenario.lead_s,
                self.scenario.lead_s + self.scenario.trajectory.duration_s,
            ],
            "saturation_s": float(self.flight.saturation_s[0]),
            "metrics": None if self.metrics is None else self.metrics.to_dict(),
            "mrft": [c.to_dict() for c in self.mrft],
            "gains": self.gains.to_dict(),
            "gain_sources": self.gain_sources,
            "wind": {
                "mean_m_s": list(self.wind.mean),
                "gust_intensity": self.wind.gust_intensity,
                "fans": len(self.wind.fans),
            },
            "warnings": self.warnings,
        }

    def channels(self, rate_hz: float | None = None) -> tuple[NDArray[np.float64], dict[str, Any]]:
        """Log times and canonical channels, decimated to ``rate_hz``, cut at a failure."""
        f = self.flight
        every = 1
        if rate_hz is not None:
            every = max(1, round(1.0 / (rate_hz * f.dt_log)))
        keep = np.isfinite(f.column("x"))
        idx = np.flatnonzero(keep)[::every]
        out = {name: f.column(name)[idx] for name in _LOG_CHANNELS}
        out["mrft"] = out["mrft"].astype(np.int64)
        return f.t[idx], out


def _thrust_check(vehicle: Vehicle, trajectory: Trajectory) -> str | None:
    """Why the reference itself needs more collective thrust than the rotors have."""
    ref = dense_sample(trajectory, 1e-3)
    need = np.linalg.norm(ref.a + np.array([0.0, 0.0, GRAVITY]), axis=1).max()
    available = vehicle.thrust_to_weight * GRAVITY  # full collective, as an acceleration
    if need > available:
        return (
            f"the reference needs {need / GRAVITY:.2f} g of thrust at its peak and vehicle "
            f"'{vehicle.name}' has {vehicle.thrust_to_weight:.2f} g (fly it slower or smaller)"
        )
    return None


def _mrft_cycle(
    result_flight: Flight, test: MrftInjection, vehicle: Vehicle, gains: FlightGains
) -> MrftCycle:
    from dnnmrft_cli.mrft.segments import find_segments
    from dnnmrft_cli.mrft.simulator import simulate_mrft
    from dnnmrft_cli.plant.cascade import LateralCascade

    loop = test.loop
    t = result_flight.t
    out, command = LOOP_CHANNELS[loop]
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
    if loop in ("x", "y"):
        inner_name = "roll" if loop == "y" else "pitch"
        inner = lin.roll if loop == "y" else lin.pitch
        outer = lin.y if loop == "y" else lin.x
        # the MRFT simulator runs a cascade at one rate: 1 kHz, as the seed's reference
        # code, so that the sampled tilt driving the lateral model is close to continuous
        process: Any = LateralCascade(inner, getattr(gains, inner_name), outer)
        rate = 1000.0
    else:
        process = lin.loop(loop)
        rate = vehicle.inner_hz if loop in ("roll", "pitch", "yaw") else vehicle.outer_hz
    model = simulate_mrft(process, test.params, dt=1.0 / rate, duration=12.0).limit_cycle()
    model_period, model_amplitude = float(model.period_s), float(model.amplitude)
    if not segments:
        return MrftCycle(loop, math.nan, math.nan, math.nan, 0, model_period, model_amplitude)
    s = max(segments, key=lambda seg: seg.n_cycles)
    return MrftCycle(
        loop, s.period_s, s.amplitude, s.beta, s.n_cycles, model_period, model_amplitude,
    )  # fmt: skip


def _preflight(
    scenario: Scenario,
    vehicle: Vehicle,
    payload: Vehicle | None,
    payload_at_s: float | None,
    allow_saturation: bool,
) -> tuple[Vehicle | None, list[str]]:
    """The payload vehicle (with the flight's rates) and warnings; raises on bad input."""
    warnings: list[str] = []
    if payload is not None:
        if payload_at_s is None or not (0.0 <= payload_at_s < scenario.duration_s):
            msg = (
                f"the payload must be attached at a time in [0, {scenario.duration_s:g}) s "
                f"of this flight (--payload-at), not {payload_at_s}"
            )
            raise SpecError(msg)
        payload = vehicle.with_payload(payload)
    for v in (vehicle, payload):
        problem = None if v is None else _thrust_check(v, scenario.trajectory)
        if problem and not allow_saturation:
            raise SpecError(problem + "; --allow-saturation flies it anyway")
        if problem:
            warnings.append(problem)
    return payload, warnings


def _vehicle_during(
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


def simulate(
    scenario: Scenario,
    vehicle: Vehicle,
    gains: FlightGains,
    *,
    gain_sources: dict[str, str] | None = None,
    payload: Vehicle | None = None,
    payload_at_s: float | None = None,
    wind: Wind | None = None,
    seed: int = 0,
    allow_saturation: bool = False,
    tilt_limit_deg: float | None = None,
) -> SimulationResult:
    """Fly ``scenario`` once and measure it (module docstring).

    ``tilt_limit_deg`` (None: the scenario's default) bounds the commanded tilt.
    """
    payload, warnings = _preflight(scenario, vehicle, payload, payload_at_s, allow_saturation)
    wind = wind or Wind()
    flight = fly(
        [vehicle],
        gains,
        scenario.trajectory,
        lead_s=scenario.lead_s,
        tail_s=scenario.tail_s,
        payload=payload,
        payload_at_s=payload_at_s,
        wind=wind,
        mrft=scenario.mrft or None,
        seed=seed,
        tilt_limit_deg=scenario.tilt_limit_deg if tilt_limit_deg is None else tilt_limit_deg,
    )
    metrics = None
    if flight.status[0] == "ok" and not scenario.mrft:
        metrics = _metrics(flight, scenario)
    saturation = float(flight.saturation_s[0])
    if saturation > 0.0:
        warnings.append(f"rotors saturated for {saturation:.3f} s")
    cycles = []
    if flight.status[0] == "ok":  # a crashed test is reported as the crash, not a cycle
        for test in scenario.mrft:
            flown = _vehicle_during(test, vehicle, payload, payload_at_s, warnings)
            cycles.append(_mrft_cycle(flight, test, flown, gains))
    return SimulationResult(
        scenario=scenario,
        vehicle=vehicle,
        payload=payload,
        payload_at_s=payload_at_s,
        wind=wind,
        gains=gains,
        gain_sources=gain_sources or {},
        flight=flight,
        metrics=metrics,
        mrft=cycles,
        warnings=warnings,
    )


def _metrics(flight: Flight, scenario: Scenario) -> TrackingMetrics:
    t = flight.t
    lo = scenario.lead_s
    hi = lo + scenario.trajectory.duration_s
    sel = (t >= lo - 1e-9) & (t <= hi + 1e-9)
    p = np.column_stack([flight.column(c)[sel] for c in ("x", "y", "z")])
    p_ref = np.column_stack([flight.column(c)[sel] for c in ("x_ref", "y_ref", "z_ref")])
    v = np.column_stack([flight.column(c)[sel] for c in ("true_vx", "true_vy", "true_vz")])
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
        saturated=flight.column("saturated")[sel] > 0,
        plane_axes=axes,
    )
