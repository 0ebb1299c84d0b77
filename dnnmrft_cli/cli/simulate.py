"""Body of ``dnnmrft simulate``: parse the options, call the library's ``simulate``, render.

The flight itself, every check of the options' values and the log are
:func:`dnnmrft_cli.sim.simulate.simulate`; this module maps flags to its options, says
which flag a refused value came from, warns about options the scenario ignores, and
prints the :class:`~dnnmrft_cli.sim.simulate.SimulationResult` as a table or as JSON.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import TYPE_CHECKING

from dnnmrft_cli.cli import output
from dnnmrft_cli.errors import SpecError
from dnnmrft_cli.sim.options import DEFAULTS, SimulationOptions, option_of

if TYPE_CHECKING:
    from dnnmrft_cli.sim.simulate import SimulationResult

__all__ = ["FLAGS", "SimulateArgs", "run_simulate"]

#: The flag of each library option.
FLAGS = {
    "loop": "--loop",
    "size_m": "--size",
    "lap_s": "--lap",
    "laps": "--laps",
    "plane": "--plane",
    "waypoints": "--waypoints",
    "duration_s": "--duration",
    "h": "--h",
    "beta": "--beta",
    "structure": "--structure",
    "gm": "--gm",
    "wind_m_s": "--wind",
    "wind_model": "--wind-model",
    "wind_dir_deg": "--wind-dir",
    "payload": "--payload",
    "payload_at_s": "--payload-at",
    "log_rate_hz": "--log-rate",
    "tilt_limit_deg": "--tilt-limit",
    "seed": "--seed",
    "allow_saturation": "--allow-saturation",
    "overwrite": "--force",
    "log_format": "--format",
}
#: Options that only some scenarios use, and those scenarios.
_SCENARIO_OPTIONS = {
    "loop": ("mrft",),
    "h": ("mrft",),
    "beta": ("mrft",),
    "duration_s": ("hover", "mrft"),
    "size_m": ("figure8",),
    "lap_s": ("figure8",),
    "laps": ("figure8",),
    "plane": ("figure8",),
    "waypoints": ("waypoints",),
}


@dataclass(frozen=True)
class SimulateArgs:
    """The command line of ``dnnmrft simulate`` besides the library's options."""

    out: str
    scenario: str
    vehicle: str
    gains: tuple[str, ...]
    size: str
    fmt: str | None
    force: bool
    as_json: bool


def _flagged(err: SpecError, flag: str) -> SpecError:
    """``err`` with the flag it concerns appended."""
    return type(err)(f"{err} ({flag})")


def _check_flags(options: SimulationOptions) -> None:
    try:
        options.check()
    except SpecError as err:
        option = option_of(err)
        if option in FLAGS:
            raise _flagged(err, FLAGS[option]) from err
        raise


def _unused_options(scenario: str, options: SimulationOptions) -> None:
    """A warning for each option the chosen scenario does not use."""
    for name, scenarios in _SCENARIO_OPTIONS.items():
        if scenario not in scenarios and getattr(options, name) != getattr(DEFAULTS, name):
            output.warning(f"{FLAGS[name]} has no effect on the {scenario} scenario")


def _compile_notes(options: SimulationOptions) -> None:
    """Say so when numba will compile the kernel now (the run then waits 30 s to 2 min)."""
    from dnnmrft_cli.sim import jit, kernel

    windy = options.wind_m_s > 0.0
    if not jit.CACHED:
        output.note(f"compiling the simulator (30 s to 2 min): {jit.UNCACHED_NOTE}")
    elif jit.will_compile(kernel.advance) or (windy and jit.will_compile(kernel.gust_tables)):
        output.note("compiling the simulator, once (30 s to 2 min)")


def run_simulate(args: SimulateArgs, options: SimulationOptions) -> None:
    """``dnnmrft simulate`` (``args.size`` replaces ``options.size_m``)."""
    from dnnmrft_cli.sim.simulate import simulate
    from dnnmrft_cli.sim.trajectories import parse_size

    if not args.out.strip():
        msg = "-o needs a path for the log"
        raise SpecError(msg)
    chosen = dataclasses.replace(options, size_m=parse_size(args.size))
    _check_flags(chosen)
    _unused_options(args.scenario, chosen)
    _compile_notes(chosen)
    try:
        with output.progress() as steps:
            result = simulate(
                args.scenario,
                args.vehicle,
                tunings=list(args.gains),
                options=chosen,
                out=args.out,
                log_format=args.fmt,
                overwrite=args.force,
                steps=steps,
            )
    except SpecError as err:
        option = option_of(err)
        if option in FLAGS:
            raise _flagged(err, FLAGS[option]) from err
        raise
    for warning in result.warnings:
        output.warning(warning)
    for note in result.notes:
        output.note(note)
    if args.as_json:
        print(result.to_json())
    else:
        _print(result)


def _cm(value: float | None) -> str:
    return "-" if value is None else f"{100.0 * value:.2f}"


def _print(result: SimulationResult) -> None:
    from rich.console import Console
    from rich.table import Table

    console = Console()
    title = f"dnnmrft simulate: {result.scenario.name} ({result.vehicle.name})"
    if result.payload is not None and result.payload_at_s is not None:
        title += f", payload '{result.payload.name}' at {result.payload_at_s:g} s"
    table = Table(title=title)
    table.add_column("")
    table.add_column("value", justify="right")
    status = result.status
    if status != "ok":
        status = f"{status.upper()} at t = {result.failure_time_s:.2f} s"
    table.add_row("status", status)
    m = result.metrics
    if m is not None:
        table.add_row("RMSE in plane (cm)", _cm(m.rmse_plane))
        table.add_row("RMSE 3-D (cm)", _cm(m.rmse_3d))
        table.add_row("CE avg (cm)", _cm(m.ce_avg))
        table.add_row("CE max (cm)", _cm(m.ce_max))
        table.add_row("peak speed (m/s)", f"{m.peak_speed:.2f}")
        table.add_row("peak acceleration (m/s^2)", f"{m.peak_acceleration:.2f}")
    if result.hover_offset_m is not None:
        x, y, z = (1000.0 * c for c in result.hover_offset_m)
        table.add_row("steady-state offset x, y, z (mm)", f"{x:.2f}, {y:.2f}, {z:.2f}")
    table.add_row("rotor saturation (s)", f"{result.saturation_s:.3f}")
    for cycle in result.mrft:
        table.add_row(
            f"MRFT {cycle.loop} period (s) (model)",
            f"{cycle.period_s:.4f} ({cycle.model_period_s:.4f})",
        )
        table.add_row(
            f"MRFT {cycle.loop} amplitude (model)",
            f"{cycle.amplitude:.5g} ({cycle.model_amplitude:.5g})",
        )
    console.print(table)
    tuned = [k for k, v in result.gain_sources.items() if v == "tuned"]
    if tuned:
        console.print(f"gains tuned here on the vehicle's linearisation: {', '.join(tuned)}")
    log = result.log
    if log is not None:
        console.print(
            f"log: {log.path} ({log.format}, {log.samples} samples at {log.rate_hz:g} Hz, "
            f"{log.samples / log.rate_hz:g} s)"
        )
