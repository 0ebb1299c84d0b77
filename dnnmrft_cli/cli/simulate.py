"""``dnnmrft simulate``: its flags (one table), its declaration, its body.

The flight itself, every check of the options' values and the log are
:func:`dnnmrft_cli.sim.simulate.simulate`; this module declares the command from
:data:`TABLE` (each flag, its help, its default from
:data:`~dnnmrft_cli.sim.options.DEFAULTS` and the library option it sets), says which flag
a refused value came from, warns about options the scenario ignores, and prints the
:class:`~dnnmrft_cli.sim.simulate.SimulationResult` as a table or as JSON. Only typer is
imported at start-up; the simulator loads when the command runs.
"""

from __future__ import annotations

import dataclasses
import inspect
from dataclasses import dataclass
from typing import TYPE_CHECKING, Annotated, Any

import typer

from dnnmrft_cli.cli import output
from dnnmrft_cli.cli.flags import JsonOpt, QuietOpt
from dnnmrft_cli.errors import SpecError
from dnnmrft_cli.sim.options import (
    DEFAULT_SCENARIO,
    DEFAULT_VEHICLE,
    DEFAULTS,
    SimulationOptions,
    option_of,
)

if TYPE_CHECKING:
    from dnnmrft_cli.sim.simulate import SimulationResult

__all__ = ["FLAGS", "TABLE", "Flag", "SimulateArgs", "run_simulate", "simulate_command"]


def _option(kind: Any, *decls: str, help: str, show_default: bool = True) -> Any:  # noqa: A002, ANN401
    """``kind`` with its typer option (typer's own ``help`` name)."""
    return Annotated[kind, typer.Option(*decls, help=help, show_default=show_default)]


@dataclass(frozen=True)
class Flag:
    """One parameter of ``dnnmrft simulate``, as the table :data:`TABLE` writes it.

    Attributes
    ----------
    name : str
        The parameter's name (its flag is ``--name`` with ``-`` for ``_`` unless the
        annotation names it).
    annotation : object
        Its type with its ``typer.Option`` (help, flag names).
    sets : str or None
        The field of :class:`~dnnmrft_cli.sim.options.SimulationOptions` it sets (its
        default is that field's in :data:`~dnnmrft_cli.sim.options.DEFAULTS`), or the
        keyword of :func:`~dnnmrft_cli.sim.simulate.simulate` a refused value names.
    scenarios : tuple of str
        The scenarios that use it (empty: every one).
    default : object
        Its default where it sets no option (``inspect.Parameter.empty``: required).

    """

    name: str
    annotation: Any
    sets: str | None = None
    scenarios: tuple[str, ...] = ()
    default: Any = inspect.Parameter.empty

    @property
    def flag(self) -> str:
        """The flag's long name, as the user types it."""
        for info in self.annotation.__metadata__:
            # in Annotated, typer keeps the first name where a default would go
            names = (info.default, *info.param_decls)
            longs = [d for d in names if isinstance(d, str) and d.startswith("--")]
            if longs:
                return str(longs[-1])
        return "--" + self.name.replace("_", "-")

    @property
    def value(self) -> Any:  # noqa: ANN401 - the option's own type
        """Its default."""
        if self.sets in _FIELDS and self.default is inspect.Parameter.empty:
            return getattr(DEFAULTS, self.sets)
        return self.default


_FIELDS = frozenset(SimulationOptions.names())

#: Every parameter of ``dnnmrft simulate``, in the order ``--help`` shows them.
TABLE: tuple[Flag, ...] = (
    Flag("out", _option(str, "-o", "--out",
         help="Log to write (suffix .bag, .mcap, .csv, or a ROS2 bag folder).")),
    Flag("scenario", _option(str, help="hover, mrft, figure8, steps or waypoints."),
         default=DEFAULT_SCENARIO),
    Flag("loop", _option(str, help="Loop of the mrft scenario."), "loop", ("mrft",)),
    Flag("vehicle", _option(str, help="Built-in vehicle (qdrone, qdrone-payload) or a vehicle "
         "TOML."), default=DEFAULT_VEHICLE),
    Flag("gains", _option(list[str] | None, help="A 'dnnmrft tune' result file (repeatable); "
         "loops it does not set are tuned.", show_default=False), default=None),
    Flag("structure", _option(str, help="Lateral structure of the gains tuned here: pd-pd or "
         "pd-pid."), "structure"),
    Flag("gm", _option(float | None, "--gm", help="Minimum gain margin of x/y when tuned here.",
         show_default=False), "gm"),
    Flag("size", _option(str, help="Figure-eight size LENGTHxWIDTH [m]."), "size_m",
         ("figure8",), default="x".join(f"{v:g}" for v in DEFAULTS.size_m)),
    Flag("lap", _option(float, help="Figure-eight lap time [s]."), "lap_s", ("figure8",)),
    Flag("laps", _option(int, help="Figure-eight laps."), "laps", ("figure8",)),
    Flag("plane", _option(str, help="Figure-eight plane: xy or yz."), "plane", ("figure8",)),
    Flag("waypoints", _option(str | None, help="CSV of t,x,y,z[,yaw] (waypoints scenario).",
         show_default=False), "waypoints", ("waypoints",)),
    Flag("duration", _option(float | None, help="Length of the hover or MRFT flight and its log "
         "[s] (MRFT test: 2 s to 2 s before the end; default 11 s hover, 10 s MRFT, 14 s for x "
         "and y).", show_default=False), "duration_s", ("hover", "mrft")),
    Flag("h", _option(float | None, help="MRFT relay amplitude (command units).",
         show_default=False), "h", ("mrft",)),
    Flag("beta", _option(float, help="MRFT beta."), "beta", ("mrft",)),
    Flag("wind", _option(float, help="Wind speed [m/s]."), "wind_m_s"),
    Flag("wind_model", _option(str, help="steady, gusty or fans."), "wind_model"),
    Flag("wind_dir", _option(float, help="Direction the wind blows toward [deg, 0 = +x]."),
         "wind_dir_deg"),
    Flag("payload_at", _option(float | None, help="Attach the payload at this flight time [s].",
         show_default=False), "payload_at_s"),
    Flag("payload", _option(str | None, help="Vehicle after the payload change (default: the "
         "vehicle's '-payload' preset).", show_default=False), "payload"),
    Flag("fmt", _option(str | None, "--format", help="bag, ros2-mcap, ros2-sqlite3, mcap or csv "
         "(default: from the suffix).", show_default=False), "log_format", default=None),
    Flag("log_rate", _option(float | None, help="Log rate [Hz] (default: the inner-loop rate).",
         show_default=False), "log_rate_hz"),
    Flag("tilt_limit", _option(float | None, help="Largest commanded tilt [deg]; 0: none "
         "(default; steps: 35).", show_default=False), "tilt_limit_deg"),
    Flag("seed", _option(int, help="Noise and gust seed."), "seed"),
    Flag("force", _option(bool, help="Overwrite OUT if it exists."), "overwrite", default=False),
    Flag("allow_saturation", _option(bool, help="Fly a reference beyond the thrust limits (warns "
         "with the time)."), "allow_saturation"),
    Flag("as_json", JsonOpt, default=False),
    Flag("quiet", QuietOpt, default=False),
)  # fmt: skip
#: The flag of each library option (and of ``simulate``'s ``log_format`` and ``overwrite``).
FLAGS = {f.sets: f.flag for f in TABLE if f.sets is not None}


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


def simulate_command(**values: Any) -> None:  # noqa: ANN401 - typer passes TABLE's parameters
    """Fly a scenario on the nonlinear simulator, write the log, print the tracking metrics."""
    args = SimulateArgs(
        out=values["out"], scenario=values["scenario"], vehicle=values["vehicle"],
        gains=tuple(values["gains"] or ()), size=values["size"], fmt=values["fmt"],
        force=values["force"], as_json=values["as_json"],
    )  # fmt: skip
    given = {f.sets: values[f.name] for f in TABLE if f.sets in _FIELDS and f.sets != "size_m"}
    run_simulate(args, SimulationOptions(**given))


simulate_command.__signature__ = inspect.Signature(  # type: ignore[attr-defined]
    [
        inspect.Parameter(f.name, inspect.Parameter.KEYWORD_ONLY, default=f.value,
                          annotation=f.annotation)
        for f in TABLE
    ]
)  # fmt: skip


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
    for flag in TABLE:
        name = flag.sets
        if not flag.scenarios or scenario in flag.scenarios or name is None:
            continue
        if getattr(options, name) != getattr(DEFAULTS, name):
            output.warning(f"{flag.flag} has no effect on the {scenario} scenario")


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
