"""Body of ``dnnmrft simulate``: build the scenario, fly it, write the log, print metrics."""

from __future__ import annotations

import json
import math
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rich.console import Console
from rich.table import Table

from dnnmrft_cli.errors import SpecError

__all__ = ["SimulateOptions", "format_for", "run_simulate"]

_SUFFIX = {".bag": "bag", ".mcap": "mcap", ".csv": "csv"}


@dataclass(frozen=True)
class SimulateOptions:
    """The command line of ``dnnmrft simulate`` (see its ``--help``)."""

    out: str
    scenario: str = "figure8"
    loop: str = "roll"
    vehicle: str = "qdrone"
    gains: list[str] | None = None
    structure: str = "pd-pd"
    gm: float | None = None
    size: str = "3x1.5"
    lap: float = 8.0
    laps: int = 1
    plane: str = "xy"
    waypoints: str | None = None
    duration: float | None = None
    h: float | None = None
    beta: float = -0.73
    wind: float = 0.0
    wind_model: str = "steady"
    wind_dir: float = 0.0
    payload_at: float | None = None
    payload: str | None = None
    fmt: str | None = None
    log_rate: float | None = None
    tilt_limit: float | None = None
    seed: int = 0
    force: bool = False
    allow_saturation: bool = False
    as_json: bool = False


def format_for(path: Path, fmt: str | None) -> str:
    """The log format: ``fmt`` if given, else from the suffix (no suffix: a ROS2 bag)."""
    from dnnmrft_cli.logs.write import FORMATS

    suffix = path.suffix.lower()
    if fmt is not None:
        if fmt not in FORMATS:
            msg = f"unknown log format '{fmt}' (formats: {', '.join(FORMATS)})"
            raise SpecError(msg)
        implied = _SUFFIX.get(suffix)
        if implied is not None and implied != fmt:
            _warn(f"writing {fmt} into {path.name}, whose suffix says {implied}")
        return fmt
    if suffix in _SUFFIX:
        return _SUFFIX[suffix]
    if suffix == "":
        return "ros2-mcap"
    msg = f"cannot tell the log format from '{path.name}'; pass --format ({', '.join(FORMATS)})"
    raise SpecError(msg)


def _payload(options: SimulateOptions, vehicle_name: str) -> Any:  # noqa: ANN401 - a Vehicle
    from dnnmrft_cli.sim.vehicle import PRESETS, load_vehicle

    if options.payload_at is None:
        if options.payload is not None:
            msg = "--payload needs --payload-at (the flight time it is attached)"
            raise SpecError(msg)
        return None
    if options.payload is not None:
        return load_vehicle(options.payload)
    name = f"{vehicle_name}-payload"
    if name not in PRESETS:
        msg = f"vehicle '{vehicle_name}' has no built-in payload variant; pass --payload FILE"
        raise SpecError(msg)
    return PRESETS[name]


def _warn(message: str) -> None:
    print(f"warning: {message}", file=sys.stderr)


#: Options that only some scenarios use, and those scenarios.
_SCENARIO_OPTIONS = {
    "loop": ("--loop", ("mrft",)),
    "h": ("--h", ("mrft",)),
    "beta": ("--beta", ("mrft",)),
    "duration": ("--duration", ("hover", "mrft")),
    "size": ("--size", ("figure8",)),
    "lap": ("--lap", ("figure8",)),
    "laps": ("--laps", ("figure8",)),
    "plane": ("--plane", ("figure8",)),
    "waypoints": ("--waypoints", ("waypoints",)),
}


def _unused_options(options: SimulateOptions) -> None:
    """A warning for each option the chosen scenario does not use."""
    defaults = SimulateOptions(out="")
    for attr, (flag, scenarios) in _SCENARIO_OPTIONS.items():
        if options.scenario in scenarios:
            continue
        if getattr(options, attr) != getattr(defaults, attr):
            _warn(f"{flag} has no effect on the {options.scenario} scenario")


def _check_numbers(options: SimulateOptions) -> None:
    for name, value in (
        ("--lap", options.lap),
        ("--wind", options.wind),
        ("--wind-dir", options.wind_dir),
        ("--beta", options.beta),
    ):
        if not math.isfinite(value):
            msg = f"{name} must be a finite number"
            raise SpecError(msg)
    if not 0 <= options.seed < 2**63:
        msg = f"--seed must be a non-negative integer below 2^63, not {options.seed}"
        raise SpecError(msg)
    if options.laps < 1:
        msg = "--laps must be at least 1"
        raise SpecError(msg)
    if options.tilt_limit is not None and not 0.0 <= options.tilt_limit < 90.0:
        msg = "--tilt-limit must be in [0, 90) deg (0: none)"
        raise SpecError(msg)
    if options.log_rate is not None and not options.log_rate > 0:
        msg = "--log-rate must be > 0 Hz"
        raise SpecError(msg)


def _compile_note() -> None:
    """Say so when numba has not compiled the kernel yet (the first run waits ~30-40 s)."""
    import os

    from dnnmrft_cli.sim import kernel

    here = Path(kernel.__file__).parent / "__pycache__"
    cached = list(here.glob("kernel.advance-*.nbi"))
    if not cached and not os.environ.get("NUMBA_CACHE_DIR"):
        print("note: compiling the simulator, once (about 30-40 s)", file=sys.stderr)


def run_simulate(options: SimulateOptions) -> None:
    """``dnnmrft simulate``."""
    from dnnmrft_cli.logs.write import Stream, check_target, write_flight
    from dnnmrft_cli.sim.gains import flight_gains, read_tuning_files
    from dnnmrft_cli.sim.scenario import build_scenario, make_wind, simulate
    from dnnmrft_cli.sim.trajectories import parse_size
    from dnnmrft_cli.sim.vehicle import load_vehicle
    from dnnmrft_cli.tuning.results import canonical_loop

    _check_numbers(options)
    if not options.out.strip():
        msg = "-o needs a path for the log"
        raise SpecError(msg)
    out = Path(options.out)
    fmt = format_for(out, options.fmt)
    check_target(out, overwrite=options.force)  # before flying: nothing is lost
    _unused_options(options)
    vehicle = load_vehicle(options.vehicle)
    payload = _payload(options, vehicle.name)
    loop = canonical_loop(options.loop) if options.scenario == "mrft" else options.loop
    scenario = build_scenario(
        options.scenario,
        loop=loop,
        size=parse_size(options.size),
        lap_s=options.lap,
        laps=options.laps,
        plane=options.plane,
        waypoints=options.waypoints,
        duration_s=options.duration,
        mrft_h=options.h,
        mrft_beta=options.beta,
    )
    tuning = read_tuning_files(options.gains or [])
    if options.structure not in ("pd-pd", "pd-pid"):
        msg = f"--structure must be pd-pd or pd-pid, not '{options.structure}'"
        raise SpecError(msg)
    gains, sources = flight_gains(
        vehicle, tuning, lateral_structure=options.structure, min_gain_margin=options.gm
    )
    wind = make_wind(options.wind, options.wind_model, options.wind_dir)
    _compile_note()
    result = simulate(
        scenario,
        vehicle,
        gains,
        gain_sources=sources,
        payload=payload,
        payload_at_s=options.payload_at,
        wind=wind,
        seed=options.seed,
        allow_saturation=options.allow_saturation,
        tilt_limit_deg=options.tilt_limit,
    )
    if options.log_rate is not None:
        every = max(1, round(vehicle.inner_hz / options.log_rate))
        if abs(vehicle.inner_hz / every - options.log_rate) > 1e-6 * options.log_rate:
            _warn(
                f"logging at {vehicle.inner_hz / every:g} Hz: the log rate divides the "
                f"inner-loop rate ({vehicle.inner_hz:g} Hz)"
            )
    t, channels = result.channels(options.log_rate)
    written = write_flight(out, fmt, [Stream(t, channels)], overwrite=options.force)
    report = result.to_dict()
    report["log"] = {"path": str(written), "format": fmt, "samples": len(t)}
    for warning in result.warnings:
        _warn(warning)
    if options.as_json:
        from dnnmrft_cli.cli.commands import _jsonable

        print(json.dumps(_jsonable(report), indent=2, allow_nan=False))
    else:
        _print(report)


def _cm(value: float | None) -> str:
    return "-" if value is None else f"{100.0 * value:.2f}"


def _print(report: dict[str, Any]) -> None:
    console = Console()
    title = f"dnnmrft simulate: {report['scenario']} ({report['vehicle']})"
    if report["payload"]:
        title += f", payload '{report['payload']}' at {report['payload_at_s']:g} s"
    table = Table(title=title)
    table.add_column("")
    table.add_column("value", justify="right")
    status = report["status"]
    if status != "ok":
        status = f"{status.upper()} at t = {report['failure_time_s']:.2f} s"
    table.add_row("status", status)
    m = report["metrics"]
    if m is not None:
        table.add_row("RMSE in plane (cm)", _cm(m["rmse_plane"]))
        table.add_row("RMSE 3-D (cm)", _cm(m["rmse_3d"]))
        table.add_row("CE avg (cm)", _cm(m["ce_avg"]))
        table.add_row("CE max (cm)", _cm(m["ce_max"]))
        table.add_row("peak speed (m/s)", f"{m['peak_speed']:.2f}")
        table.add_row("peak acceleration (m/s^2)", f"{m['peak_acceleration']:.2f}")
    table.add_row("rotor saturation (s)", f"{report['saturation_s']:.3f}")
    for cycle in report["mrft"]:
        table.add_row(
            f"MRFT {cycle['loop']} period (s) (model)",
            f"{cycle['period_s']:.4f} ({cycle['model_period_s']:.4f})",
        )
        table.add_row(
            f"MRFT {cycle['loop']} amplitude (model)",
            f"{cycle['amplitude']:.5g} ({cycle['model_amplitude']:.5g})",
        )
    console.print(table)
    tuned = [k for k, v in report["gain_sources"].items() if v == "tuned"]
    if tuned:
        console.print(f"gains tuned here on the vehicle's linearisation: {', '.join(tuned)}")
    log = report["log"]
    console.print(f"log: {log['path']} ({log['format']}, {log['samples']} samples)")
