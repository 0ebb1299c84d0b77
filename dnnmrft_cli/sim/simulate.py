"""Fly one scenario on the nonlinear simulator and measure it: :func:`simulate`.

>>> from dnnmrft_cli.sim.simulate import simulate
>>> result = simulate("hover", duration_s=4.0)  # doctest: +SKIP
>>> result.status, result.hover_offset_m  # doctest: +SKIP
('ok', (..., ..., ...))

:func:`simulate` checks everything it is given before it allocates or flies anything:
the options' ranges, the output (it must be writable, and only an existing regular file
or ROS2 bag is replaced, with ``overwrite``), the thrust the reference needs, and the
memory the flight will take (at most :data:`~dnnmrft_cli.sim.options.MAX_MEMORY_BYTES`).
It returns a :class:`SimulationResult` (schema ``dnnmrft.simulation/1``): the status (a
crash is reported as such, seed Flight 2, never as a number), the tracking metrics of the
trajectory window, the rotor-saturation time, each MRFT test's cycle beside the model's,
the hover offset, warnings, notes, and the log it wrote. An interrupt
(``KeyboardInterrupt``) stops the flight within half a second of flight time; nothing
is written then, and an existing output is kept.
"""

from __future__ import annotations

import dataclasses
import os
import tempfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dnnmrft_cli.errors import PhysicalRangeError, ResourceLimitError, SpecError
from dnnmrft_cli.loops import LOOP_NAMES
from dnnmrft_cli.progress import Steps, stage
from dnnmrft_cli.serialise import Result
from dnnmrft_cli.sim.flight import Flight, FlightGains, Wind, flight_bytes, fly
from dnnmrft_cli.sim.metrics import TrackingMetrics
from dnnmrft_cli.sim.options import (
    DEFAULT_SCENARIO,
    DEFAULT_VEHICLE,
    DEFAULTS,
    MAX_MEMORY_BYTES,
    SimulationOptions,
    check_range,
    tag,
)
from dnnmrft_cli.sim.outcome import (
    MrftCycle,
    hover_offset,
    mrft_cycle,
    scenario_metrics,
    thrust_problem,
    vehicle_during,
)
from dnnmrft_cli.sim.scenario import Scenario, build_scenario, make_wind
from dnnmrft_cli.sim.vehicle import PRESETS, Vehicle, load_vehicle
from dnnmrft_cli.tuning.results import Tuning

__all__ = [
    "LOG_CHANNELS",
    "LogFile",
    "SimulationRecord",
    "SimulationResult",
    "WindSummary",
    "log_format_for",
    "memory_bytes",
    "simulate",
]

#: Channels of the written log (the ``dnnmrft`` profile).
LOG_CHANNELS = (
    "x", "y", "z", "roll", "pitch", "yaw", "x_ref", "y_ref", "z_ref",
    "roll_ref", "pitch_ref", "yaw_ref", "u_thrust", "u_roll", "u_pitch", "u_yaw",
    "a_x", "a_y", "a_z", "mrft",
)  # fmt: skip
_SUFFIX = {".bag": "bag", ".mcap": "mcap", ".csv": "csv"}
#: Memory of the process before the flight (Python, numpy, numba, the package) [bytes].
_BASE_BYTES = 192 << 20
#: Bytes per inner tick of the flight beyond :func:`flight_bytes` (metrics, channels).
_BYTES_PER_TICK = 256
#: Bytes per logged row the log writer of each format takes (none: no log written).
#: Measured as peak resident memory (``/usr/bin/time -f %M``) of 300 s and 899 s hovers
#: at 500 Hz: csv 0.53 / 1.22 GB, mcap 1.04 / 2.73 GB, ros2-mcap 1.04 / 2.73 GB, bag
#: 1.08 GB at 300 s, ros2-sqlite3 1.04 GB at 300 s, no log 0.24 / 0.38 GB; the slopes
#: less the flight's own, rounded up.
_WRITER_BYTES_PER_ROW = {
    None: 0,
    "csv": 1792,
    "mcap": 5632,
    "ros2-mcap": 5632,
    "ros2-sqlite3": 5632,
    "bag": 6144,
}


@dataclass(frozen=True)
class LogFile(Result):
    """The log a simulation wrote."""

    path: Path
    format: str
    samples: int
    rate_hz: float


@dataclass(frozen=True)
class WindSummary(Result):
    """What a simulation's JSON says of its wind: the mean [m/s], gusts, fan count."""

    mean_m_s: tuple[float, float, float]
    gust_intensity: float
    fans: int


@dataclass(frozen=True)
class SimulationRecord(Result):
    """What ``dnnmrft simulate --json`` writes of a flight (``dnnmrft.simulation/1``).

    :meth:`SimulationResult.to_dict` writes this record, and ``from_dict`` of either
    class reads it back: the flight's samples, the scenario, the vehicles and the wind
    are not written, only their names and the figures below. ``scenario``, ``vehicle``,
    ``payload``: names; ``status``: ``ok`` or why the flight ended, at
    ``failure_time_s`` [s]; ``duration_s`` and ``trajectory_window_s`` [s]; the rest as
    in :class:`SimulationResult`.
    """

    SCHEMA = "dnnmrft.simulation/1"

    scenario: str
    vehicle: str
    payload: str | None
    payload_at_s: float | None
    status: str
    failure_time_s: float | None
    duration_s: float
    trajectory_window_s: tuple[float, float]
    saturation_s: float
    metrics: TrackingMetrics | None
    hover_offset_m: tuple[float, float, float] | None
    mrft: tuple[MrftCycle, ...]
    gains: FlightGains
    gain_sources: Mapping[str, str]
    wind: WindSummary
    warnings: tuple[str, ...] = ()
    notes: tuple[str, ...] = ()
    log: LogFile | None = None


@dataclass(frozen=True)
class SimulationResult(Result):
    """One simulated flight and what it measured (module docstring).

    Attributes
    ----------
    scenario : Scenario
        What was flown.
    vehicle, payload : Vehicle
        The vehicle, and the one after the payload change (or None) at ``payload_at_s``.
    wind : Wind
        The wind it flew in.
    gains : FlightGains
        The controller's gains; ``gain_sources`` says where each loop's came from
        (``file:PATH``, ``mirrored``, ``tuned``, ``given``).
    flight : Flight
        The logged flight (one vehicle).
    metrics : TrackingMetrics or None
        Over the trajectory window; None if the flight failed or was an MRFT test.
    mrft : tuple of MrftCycle
        One per MRFT test (none for a crashed test).
    hover_offset_m : tuple of float or None
        Steady-state offset x, y, z of a hover [m] (see
        :func:`~dnnmrft_cli.sim.outcome.hover_offset`).
    warnings, notes : tuple of str
        Rotor saturation and the like; what the caller may want to know.
    log : LogFile or None
        The log written, if one was asked for.

    What is written is its :meth:`record` (:class:`SimulationRecord`): the flight's
    samples, scenario, vehicles and wind are not written, so :meth:`from_dict` reads
    the JSON back as that record.

    """

    SCHEMA = SimulationRecord.SCHEMA

    scenario: Scenario = field(metadata={"json": False})
    vehicle: Vehicle = field(metadata={"json": False})
    payload: Vehicle | None = field(metadata={"json": False})
    payload_at_s: float | None
    wind: Wind = field(metadata={"json": False})
    gains: FlightGains = field(metadata={"json": False})
    gain_sources: Mapping[str, str]
    flight: Flight = field(metadata={"json": False}, repr=False)
    metrics: TrackingMetrics | None
    mrft: tuple[MrftCycle, ...] = ()
    hover_offset_m: tuple[float, float, float] | None = None
    warnings: tuple[str, ...] = ()
    notes: tuple[str, ...] = ()
    log: LogFile | None = None

    @property
    def status(self) -> str:
        """``ok`` or why the flight ended."""
        return self.flight.status[0]

    @property
    def failure_time_s(self) -> float | None:
        """When the flight ended, if it failed [s]."""
        return None if self.status == "ok" else float(self.flight.failure_time_s[0])

    @property
    def saturation_s(self) -> float:
        """Time with a clipped rotor command [s]."""
        return float(self.flight.saturation_s[0])

    def record(self) -> SimulationRecord:
        """What is written of this flight (names and figures, no samples)."""
        s = self.scenario
        return SimulationRecord(
            scenario=s.name, vehicle=self.vehicle.name,
            payload=None if self.payload is None else self.payload.name,
            payload_at_s=self.payload_at_s, status=self.status,
            failure_time_s=self.failure_time_s, duration_s=s.duration_s,
            trajectory_window_s=(s.lead_s, s.lead_s + s.trajectory.duration_s),
            saturation_s=self.saturation_s, metrics=self.metrics,
            hover_offset_m=self.hover_offset_m, mrft=self.mrft, gains=self.gains,
            gain_sources=self.gain_sources,
            wind=WindSummary(self.wind.mean, self.wind.gust_intensity, len(self.wind.fans)),
            warnings=self.warnings, notes=self.notes, log=self.log,
        )  # fmt: skip

    def to_dict(self) -> dict[str, Any]:
        """The ``dnnmrft.simulation/1`` object: the :meth:`record`'s."""
        return self.record().to_dict()

    @classmethod
    def from_dict(cls, obj: object, where: str = "") -> SimulationRecord:  # type: ignore[override]
        """The written flight, as its :class:`SimulationRecord` (no samples are written)."""
        return SimulationRecord.from_dict(obj, where or cls.__name__)

    def channels(self, rate_hz: float | None = None) -> tuple[NDArray[np.float64], dict[str, Any]]:
        """Log times and canonical channels, decimated to ``rate_hz``, cut at a failure."""
        f = self.flight
        every = 1 if rate_hz is None else _log_every(f.dt_log, rate_hz)
        keep = np.isfinite(f.column("x"))
        idx = np.flatnonzero(keep)[::every]
        out = {name: f.column(name)[idx] for name in LOG_CHANNELS}
        out["mrft"] = out["mrft"].astype(np.int64)
        return f.t[idx], out


def _log_every(dt_log: float, rate_hz: float) -> int:
    return max(1, round(1.0 / (rate_hz * dt_log)))


def log_format_for(path: Path, fmt: str | None, warnings: list[str]) -> str:
    """The log format: ``fmt`` if given, else from the suffix (no suffix: a ROS2 bag)."""
    from dnnmrft_cli.logs.write import FORMATS

    suffix = path.suffix.lower()
    if fmt is not None:
        if fmt not in FORMATS:
            msg = f"unknown log format '{fmt}' (formats: {', '.join(FORMATS)})"
            raise tag(SpecError(msg), "log_format")
        implied = _SUFFIX.get(suffix)
        if implied is not None and implied != fmt:
            warnings.append(f"writing {fmt} into {path.name}, whose suffix says {implied}")
        return fmt
    if suffix in _SUFFIX:
        return _SUFFIX[suffix]
    if suffix == "":
        return "ros2-mcap"
    msg = f"cannot tell the log format from '{path.name}'; name the format ({', '.join(FORMATS)})"
    raise tag(SpecError(msg), "log_format")


def _check_output(path: Path, *, overwrite: bool) -> None:
    """Refuse an output that cannot be written, before anything is flown."""
    from dnnmrft_cli.logs.write import check_target
    from dnnmrft_cli.staging import path_problem

    problem = path_problem(path)
    if problem is not None:
        raise tag(SpecError(f"cannot write {path}: {problem}"), "out")
    if (path.exists() or path.is_symlink()) and not overwrite:
        msg = f"{path} exists already; it is replaced only when overwriting is asked for"
        raise tag(SpecError(msg), "overwrite")
    check_target(path, overwrite=overwrite)
    try:  # a real probe (permissions, read-only mounts), named as staging entries are
        fd, probe = tempfile.mkstemp(
            prefix=f".{path.name}.{os.getpid()}.", suffix=".tmp", dir=path.parent
        )
    except OSError as err:
        msg = f"cannot write into the folder {path.parent}: {err.strerror or err}"
        raise SpecError(msg) from err
    try:
        os.close(fd)
    finally:
        Path(probe).unlink(missing_ok=True)


def _payload_vehicle(options: SimulationOptions, vehicle: Vehicle) -> Vehicle | None:
    if options.payload_at_s is None:
        if options.payload is not None:
            msg = "a payload vehicle needs the flight time it is attached"
            raise SpecError(msg)
        return None
    if options.payload is not None:
        return load_vehicle(options.payload)
    name = f"{vehicle.name}-payload"
    if name not in PRESETS:
        msg = f"vehicle '{vehicle.name}' has no built-in payload variant; give a payload vehicle"
        raise SpecError(msg)
    return PRESETS[name]


def _gains(
    gains: FlightGains | None,
    tunings: Sequence[str | Path | Tuning],
    vehicle: Vehicle,
    options: SimulationOptions,
    sources: Mapping[str, str] | None,
) -> tuple[FlightGains, dict[str, str]]:
    if gains is not None and tunings:
        msg = "give the gains flown or the tunings to fly, not both"
        raise SpecError(msg)
    if gains is not None:
        given = dict.fromkeys(LOOP_NAMES, "given")
        return gains, dict(sources or given)
    from dnnmrft_cli.sim.gains import flight_gains
    from dnnmrft_cli.tuning.gains_file import read_tuning_file

    tuning = {
        f"{g.loop} gains" if isinstance(g, Tuning) else str(g): (
            g if isinstance(g, Tuning) else read_tuning_file(g)
        )
        for g in tunings
    }
    return flight_gains(
        vehicle, tuning, lateral_structure=options.structure, min_gain_margin=options.gm
    )


def _preflight(
    scenario: Scenario,
    vehicle: Vehicle,
    payload: Vehicle | None,
    options: SimulationOptions,
) -> tuple[Vehicle | None, list[str]]:
    """The payload vehicle (with the flight's rates) and warnings; raises on bad input."""
    warnings: list[str] = []
    at = options.payload_at_s
    if payload is not None:
        if at is None or not (0.0 <= at < scenario.duration_s):
            msg = (
                f"the payload must be attached at a time in [0, {scenario.duration_s:g}) s "
                f"of this flight, not {at}"
            )
            raise tag(PhysicalRangeError(msg), "payload_at_s")
        payload = vehicle.with_payload(payload)
    for v in (vehicle, payload):
        problem = None if v is None else thrust_problem(v, scenario.trajectory)
        if problem and not options.allow_saturation:
            msg = f"{problem}; allow saturation to fly it anyway"
            raise tag(SpecError(msg), "allow_saturation")
        if problem:
            warnings.append(problem)
    return payload, warnings


def memory_bytes(
    vehicle: Vehicle,
    scenario: Scenario,
    wind: Wind,
    log_format: str | None = None,
    log_rate_hz: float | None = None,
) -> int:
    """The memory :func:`simulate` will take for this flight and log [bytes], estimated."""
    windy = bool(any(wind.mean) or wind.gust_intensity)
    ticks = round(scenario.duration_s * vehicle.inner_hz)
    every = 1 if log_rate_hz is None else _log_every(1.0 / vehicle.inner_hz, log_rate_hz)
    need = _BASE_BYTES + flight_bytes([vehicle], scenario.duration_s, windy=windy)
    need += _BYTES_PER_TICK * ticks
    need += _WRITER_BYTES_PER_ROW.get(log_format, max(_WRITER_BYTES_PER_ROW.values())) * (
        -(-ticks // every)
    )
    return need


def _check_memory(
    vehicle: Vehicle,
    scenario: Scenario,
    wind: Wind,
    log_format: str | None,
    log_rate_hz: float | None,
) -> None:
    need = memory_bytes(vehicle, scenario, wind, log_format, log_rate_hz)
    if need > MAX_MEMORY_BYTES:
        rate = vehicle.inner_hz if log_rate_hz is None else log_rate_hz
        written = "" if log_format is None else f" logged at {rate:g} Hz as {log_format}"
        msg = (
            f"a {scenario.duration_s:g} s flight{written} would take about "
            f"{need / 2**30:.1f} GiB; the simulator takes at most "
            f"{MAX_MEMORY_BYTES / 2**30:g} GiB (a shorter flight or a lower log rate)"
        )
        raise tag(ResourceLimitError(msg), "duration_s")


def _options(options: SimulationOptions, changes: Mapping[str, Any]) -> SimulationOptions:
    unknown = sorted(set(changes) - set(SimulationOptions.names()))
    if unknown:
        msg = f"unknown simulation option(s) {', '.join(unknown)}"
        raise SpecError(msg)
    chosen = dataclasses.replace(options, **changes)
    chosen.check()
    return chosen


def simulate(
    scenario: str | Scenario = DEFAULT_SCENARIO,
    vehicle: str | Path | Vehicle = DEFAULT_VEHICLE,
    gains: FlightGains | None = None,
    *,
    tunings: Sequence[str | Path | Tuning] = (),
    options: SimulationOptions = DEFAULTS,
    wind: Wind | None = None,
    payload: Vehicle | None = None,
    gain_sources: Mapping[str, str] | None = None,
    out: str | Path | None = None,
    log_format: str | None = None,
    overwrite: bool = False,
    steps: Steps | None = None,
    **changes: Any,  # noqa: ANN401 - fields of SimulationOptions
) -> SimulationResult:
    """Fly ``scenario`` once, measure it and (with ``out``) write its log.

    Parameters
    ----------
    scenario
        A scenario name (:data:`~dnnmrft_cli.sim.options.SCENARIOS`), built with the
        options, or a :class:`~dnnmrft_cli.sim.scenario.Scenario`.
    vehicle
        A built-in vehicle name, a vehicle TOML file, or a
        :class:`~dnnmrft_cli.sim.vehicle.Vehicle`.
    gains
        The :class:`~dnnmrft_cli.sim.flight.FlightGains` to fly (every loop's gains), or
        None (``tunings`` set what they tune, the rest is tuned on the vehicle's
        linearisation).
    tunings
        ``dnnmrft tune`` result files or :class:`~dnnmrft_cli.tuning.results.Tuning`
        objects whose gains are flown.
    options, changes
        :class:`~dnnmrft_cli.sim.options.SimulationOptions`; keywords named like its
        fields replace them (``duration_s=20``, ``seed=3``).
    wind, payload
        A :class:`~dnnmrft_cli.sim.flight.Wind` or payload
        :class:`~dnnmrft_cli.sim.vehicle.Vehicle` in place of the options' wind and
        payload vehicle (the payload is attached at ``payload_at_s``).
    gain_sources
        Where given ``FlightGains`` came from (reported as is).
    out, log_format, overwrite
        Write the log there (format from the suffix unless given); replace an existing
        regular file or ROS2 bag only with ``overwrite``.
    steps
        Hears of the seconds flown and of the log written (:mod:`dnnmrft_cli.progress`).

    Raises
    ------
    SpecError, PhysicalRangeError, ResourceLimitError, LogError
        For anything it cannot fly or write, before flying.

    """
    opts = _options(options, changes)
    warnings: list[str] = []
    target = None if out is None else Path(out)
    fmt = None
    if target is not None:
        if not str(out).strip():
            msg = "the log needs a path"
            raise SpecError(msg)
        fmt = log_format_for(target, log_format, warnings)
        _check_output(target, overwrite=overwrite)
    flown = vehicle if isinstance(vehicle, Vehicle) else load_vehicle(vehicle)
    if payload is None:
        payload = _payload_vehicle(opts, flown)
    if opts.log_rate_hz is not None:
        check_range("log_rate_hz", opts.log_rate_hz, high=flown.inner_hz)
    plan = scenario if isinstance(scenario, Scenario) else _build(scenario, opts)
    chosen_gains, sources = _gains(gains, tunings, flown, opts, gain_sources)
    air = wind if wind is not None else make_wind(opts.wind_m_s, opts.wind_model, opts.wind_dir_deg)
    payload, more = _preflight(plan, flown, payload, opts)
    warnings += more
    _check_memory(flown, plan, air, fmt, opts.log_rate_hz)
    result = _fly(plan, flown, payload, air, chosen_gains, sources, opts, warnings, steps)
    if target is None or fmt is None:
        return result
    stage(steps, f"writing {target.name}")
    return _write(result, target, fmt, opts.log_rate_hz, overwrite=overwrite)


def _build(name: str, opts: SimulationOptions) -> Scenario:
    return build_scenario(
        name,
        loop=opts.loop,
        size=opts.size_m,
        lap_s=opts.lap_s,
        laps=opts.laps,
        plane=opts.plane,
        waypoints=opts.waypoints,
        duration_s=opts.duration_s,
        mrft_h=opts.h,
        mrft_beta=opts.beta,
    )


def _fly(
    scenario: Scenario,
    vehicle: Vehicle,
    payload: Vehicle | None,
    wind: Wind,
    gains: FlightGains,
    sources: Mapping[str, str],
    opts: SimulationOptions,
    warnings: list[str],
    steps: Steps | None = None,
) -> SimulationResult:
    tilt = scenario.tilt_limit_deg if opts.tilt_limit_deg is None else opts.tilt_limit_deg
    flight = fly(
        [vehicle],
        gains,
        scenario.trajectory,
        lead_s=scenario.lead_s,
        tail_s=scenario.tail_s,
        payload=payload,
        payload_at_s=opts.payload_at_s,
        wind=wind,
        mrft=scenario.mrft or None,
        seed=opts.seed,
        tilt_limit_deg=tilt,
        steps=steps,
    )
    ok = flight.status[0] == "ok"
    metrics = scenario_metrics(flight, scenario) if ok and not scenario.mrft else None
    offset = hover_offset(flight, scenario) if ok and scenario.name == "hover" else None
    saturation = float(flight.saturation_s[0])
    if saturation > 0.0:
        warnings.append(f"rotors saturated for {saturation:.3f} s")
    cycles = []
    if ok:  # a crashed test is reported as the crash, not a cycle
        for test in scenario.mrft:
            during = vehicle_during(test, vehicle, payload, opts.payload_at_s, warnings)
            cycles.append(mrft_cycle(flight, test, during, gains))
    return SimulationResult(
        scenario=scenario,
        vehicle=vehicle,
        payload=payload,
        payload_at_s=opts.payload_at_s,
        wind=wind,
        gains=gains,
        gain_sources=dict(sources),
        flight=flight,
        metrics=metrics,
        mrft=tuple(cycles),
        hover_offset_m=offset,
        warnings=tuple(warnings),
    )


def _write(
    result: SimulationResult, target: Path, fmt: str, rate_hz: float | None, *, overwrite: bool
) -> SimulationResult:
    from dnnmrft_cli.logs.write import Stream, write_flight

    notes = list(result.notes)
    dt_log = result.flight.dt_log
    if rate_hz is not None:
        actual = 1.0 / (_log_every(dt_log, rate_hz) * dt_log)
        if abs(actual - rate_hz) > 1e-6 * rate_hz:
            notes.append(
                f"logging at {actual:g} Hz: the log rate divides the inner-loop rate "
                f"({1.0 / dt_log:g} Hz)"
            )
    else:
        actual = 1.0 / dt_log
    t, channels = result.channels(rate_hz)
    written = write_flight(target, fmt, [Stream(t, channels)], overwrite=overwrite)
    log = LogFile(path=written, format=fmt, samples=len(t), rate_hz=actual)
    return dataclasses.replace(result, log=log, notes=tuple(notes))
