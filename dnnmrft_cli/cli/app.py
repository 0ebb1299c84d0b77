"""The ``dnnmrft`` command line: parse, call one library function, render.

Only typer is imported at start-up; numpy, scipy and the library load inside the
command that needs them, so ``dnnmrft --help`` stays instant. Every
:class:`~dnnmrft_cli.errors.DnnMrftError` becomes one line on stderr and exit code 2.
"""

from __future__ import annotations

import sys
import warnings
from typing import Annotated

import typer

from dnnmrft_cli import __version__
from dnnmrft_cli.errors import DnnMrftError

__all__ = ["app", "main"]

app = typer.Typer(
    name="dnnmrft",
    help=(
        "Identify multirotor control loops from MRFT flight tests (DNN-MRFT) and tune "
        "them: optimal PD/PID gains with their gain and phase margins."
    ),
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
)

WorkspaceOpt = Annotated[
    str | None,
    typer.Option(
        "--workspace",
        help="Results folder (default ./dnnmrft_results, or $DNNMRFT_WORKSPACE).",
        show_default=False,
    ),
]
JsonOpt = Annotated[bool, typer.Option("--json", help="Print one JSON object instead of a table.")]
LoopOpt = Annotated[
    str,
    typer.Option(
        "--loop",
        help="Loop: roll, pitch, yaw, altitude (z) or the lateral x (via pitch), y (via roll).",
    ),
]


def _version(value: bool) -> None:
    if value:
        typer.echo(f"dnnmrft {__version__}")
        raise typer.Exit


@app.callback()
def _root(
    version: Annotated[
        bool,
        typer.Option(
            "--version", callback=_version, is_eager=True, help="Show the version and exit."
        ),
    ] = False,
) -> None:
    """DNN-MRFT identification and optimal tuning of multirotor loops."""


@app.command()
def tune(
    loop: LoopOpt,
    process: Annotated[
        str | None,
        typer.Option(
            help=(
                "Process of the loop: 'K=..,T_prop=..,T1=..,tau=..' (inner loops) or "
                "'K=..,T2=..,tau=..' (x, y). Default: the latest identification in the workspace."
            ),
            show_default=False,
        ),
    ] = None,
    inner: Annotated[
        str | None,
        typer.Option(
            help="Inner (attitude) process of a lateral loop: 'K=..,T_prop=..,T1=..,tau=..'.",
            show_default=False,
        ),
    ] = None,
    structure: Annotated[
        str | None,
        typer.Option(
            help="pd (inner loops); pd-pd (step) or pd-pid (ramp) for x, y.", show_default=False
        ),
    ] = None,
    gm: Annotated[
        float | None,
        typer.Option(
            "--gm",
            help="Minimum gain margin of the tuned (outer) loop, e.g. 1.5.",
            show_default=False,
        ),
    ] = None,
    pm: Annotated[
        float | None,
        typer.Option(
            "--pm",
            help="Minimum phase margin in degrees of the tuned (outer) loop.",
            show_default=False,
        ),
    ] = None,
    tradeoff: Annotated[
        str | None,
        typer.Option(
            help=(
                "Also compute the ISE increase for these minimum gain margins, "
                "e.g. '1.2,1.5,2' (seed Fig. PerfGM)."
            ),
            show_default=False,
        ),
    ] = None,
    workspace: WorkspaceOpt = None,
    as_json: JsonOpt = False,
    save: Annotated[bool, typer.Option(help="Write the result to the workspace.")] = True,
) -> None:
    """Optimal (ISE) PD/PID gains with their margins, for one loop or a lateral cascade."""
    from dnnmrft_cli.cli.commands import run_tune

    run_tune(loop, process, inner, structure, gm, pm, tradeoff, workspace, as_json, save)


@app.command()
def margins(
    loop: LoopOpt,
    gains: Annotated[str, typer.Option(help="Gains of the loop: 'kp=..,ki=..,kd=..' (log units).")],
    process: Annotated[
        str | None,
        typer.Option(
            help="Process of the loop (as for tune). Default: the workspace's.", show_default=False
        ),
    ] = None,
    inner: Annotated[
        str | None, typer.Option(help="Inner process of a lateral loop.", show_default=False)
    ] = None,
    inner_gains: Annotated[
        str | None,
        typer.Option(help="Gains of the inner loop of a lateral loop.", show_default=False),
    ] = None,
    warn_gm: Annotated[float, typer.Option(help="Warn below this gain margin.")] = 1.2,
    warn_pm: Annotated[float, typer.Option(help="Warn below this phase margin (deg).")] = 6.0,
    workspace: WorkspaceOpt = None,
    as_json: JsonOpt = False,
) -> None:
    """Predict the margins of existing gains on (new) dynamics; warn near instability."""
    from dnnmrft_cli.cli.commands import run_margins

    run_margins(loop, gains, process, inner, inner_gains, warn_gm, warn_pm, workspace, as_json)


@app.command()
def inspect(
    log: Annotated[
        str,
        typer.Argument(
            help="Flight log: ROS1 .bag, ROS2 bag folder, MCAP, CSV, ULog, DataFlash .bin."
        ),
    ],
    profile: Annotated[
        str,
        typer.Option(help="Built-in profile (dnnmrft, mavros, px4, ardupilot) or a TOML file."),
    ] = "dnnmrft",
    msg_dir: Annotated[
        str | None,
        typer.Option(
            help="Folder of .msg definitions for bags that do not embed them.", show_default=False
        ),
    ] = None,
    delimiter: Annotated[
        str | None, typer.Option(help="CSV delimiter (default: detected).", show_default=False)
    ] = None,
    time_column: Annotated[
        str | None,
        typer.Option(help="CSV time column (default: t, time, timestamp...).", show_default=False),
    ] = None,
    time_unit: Annotated[
        str | None,
        typer.Option(
            help="CSV time unit: s, ms, us or ns (default: from the name, else s).",
            show_default=False,
        ),
    ] = None,
    details: Annotated[
        bool, typer.Option(help="With --json: every cycle and the 1 kHz last cycle.")
    ] = False,
    as_json: JsonOpt = False,
) -> None:
    """Channels of a flight log and every MRFT segment in it (h, bias, beta, cycles, quality)."""
    from dnnmrft_cli.cli.commands import run_inspect

    options = {
        "msg_dir": msg_dir,
        "delimiter": delimiter,
        "time_column": time_column,
        "time_unit": time_unit,
    }
    run_inspect(log, profile, {k: v for k, v in options.items() if v is not None}, details, as_json)


@app.command()
def simulate(
    out: Annotated[
        str,
        typer.Option(
            "-o", "--out", help="Log to write (suffix .bag, .mcap, .csv, or a ROS2 bag folder)."
        ),
    ],
    scenario: Annotated[
        str, typer.Option(help="hover, mrft, figure8, steps or waypoints.")
    ] = "figure8",
    loop: Annotated[str, typer.Option(help="Loop of the mrft scenario.")] = "roll",
    vehicle: Annotated[
        str, typer.Option(help="Built-in vehicle (qdrone, qdrone-payload) or a vehicle TOML.")
    ] = "qdrone",
    gains: Annotated[
        list[str] | None,
        typer.Option(
            help="A 'dnnmrft tune' result file (repeatable); loops it does not set are tuned.",
            show_default=False,
        ),
    ] = None,
    structure: Annotated[
        str, typer.Option(help="Lateral structure of the gains tuned here: pd-pd or pd-pid.")
    ] = "pd-pd",
    gm: Annotated[
        float | None,
        typer.Option(
            "--gm", help="Minimum gain margin of x/y when tuned here.", show_default=False
        ),
    ] = None,
    size: Annotated[str, typer.Option(help="Figure-eight size LENGTHxWIDTH [m].")] = "3x1.5",
    lap: Annotated[float, typer.Option(help="Figure-eight lap time [s].")] = 8.0,
    laps: Annotated[int, typer.Option(help="Figure-eight laps.")] = 1,
    plane: Annotated[str, typer.Option(help="Figure-eight plane: xy or yz.")] = "xy",
    waypoints: Annotated[
        str | None,
        typer.Option(help="CSV of t,x,y,z[,yaw] (waypoints scenario).", show_default=False),
    ] = None,
    duration: Annotated[
        float | None,
        typer.Option(help="Hover length, or MRFT test length [s].", show_default=False),
    ] = None,
    h: Annotated[
        float | None, typer.Option(help="MRFT relay amplitude (command units).", show_default=False)
    ] = None,
    beta: Annotated[float, typer.Option(help="MRFT beta.")] = -0.73,
    wind: Annotated[float, typer.Option(help="Wind speed [m/s].")] = 0.0,
    wind_model: Annotated[str, typer.Option(help="steady, gusty or fans.")] = "steady",
    wind_dir: Annotated[
        float, typer.Option(help="Direction the wind blows toward [deg, 0 = +x].")
    ] = 0.0,
    payload_at: Annotated[
        float | None,
        typer.Option(help="Attach the payload at this flight time [s].", show_default=False),
    ] = None,
    payload: Annotated[
        str | None,
        typer.Option(
            help="Vehicle after the payload change (default: the vehicle's '-payload' preset).",
            show_default=False,
        ),
    ] = None,
    fmt: Annotated[
        str | None,
        typer.Option(
            "--format",
            help="bag, ros2-mcap, ros2-sqlite3, mcap or csv (default: from the suffix).",
            show_default=False,
        ),
    ] = None,
    log_rate: Annotated[
        float | None,
        typer.Option(help="Log rate [Hz] (default: the inner-loop rate).", show_default=False),
    ] = None,
    tilt_limit: Annotated[
        float | None,
        typer.Option(
            help="Largest commanded tilt [deg]; 0: none (default; steps: 35).",
            show_default=False,
        ),
    ] = None,
    seed: Annotated[int, typer.Option(help="Noise and gust seed.")] = 0,
    force: Annotated[bool, typer.Option(help="Overwrite OUT if it exists.")] = False,
    allow_saturation: Annotated[
        bool,
        typer.Option(help="Fly a reference beyond the thrust limits (warns with the time)."),
    ] = False,
    as_json: JsonOpt = False,
) -> None:
    """Fly a scenario on the nonlinear simulator, write the log, print the tracking metrics."""
    from dnnmrft_cli.cli.simulate import SimulateOptions, run_simulate

    options = SimulateOptions(
        out=out, scenario=scenario, loop=loop, vehicle=vehicle, gains=gains or [],
        structure=structure, gm=gm, size=size, lap=lap, laps=laps, plane=plane,
        waypoints=waypoints, duration=duration, h=h, beta=beta, wind=wind,
        wind_model=wind_model, wind_dir=wind_dir, payload_at=payload_at, payload=payload,
        fmt=fmt, log_rate=log_rate, tilt_limit=tilt_limit, seed=seed, force=force,
        allow_saturation=allow_saturation, as_json=as_json,
    )  # fmt: skip
    run_simulate(options)


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``dnnmrft`` script; returns the exit code."""
    args = sys.argv[1:] if argv is None else argv
    # Floating-point warnings of numpy (overflow on an extreme input, say) are not
    # messages for a user: results are checked for finiteness where it matters.
    warnings.filterwarnings("ignore", category=RuntimeWarning)
    try:
        app(args=args, prog_name="dnnmrft", standalone_mode=False)
    except DnnMrftError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    except typer.Exit as err:
        return int(err.exit_code)
    except (typer.Abort, KeyboardInterrupt):
        print("interrupted", file=sys.stderr)
        return 130
    except typer.TyperException as err:
        return _usage_error(err)
    return 0


def _usage_error(err: typer.TyperException) -> int:
    """One line for a command-line mistake (typer's click-style exceptions)."""
    ctx = getattr(err, "ctx", None)
    if type(err).__name__ == "NoArgsIsHelpError" and ctx is not None:
        print(ctx.get_help())
        return 0
    format_message = getattr(err, "format_message", None)
    text = format_message() if callable(format_message) else str(err)
    command = f" {ctx.command_path}" if ctx is not None and hasattr(ctx, "command_path") else ""
    hint = f" (see '{command.strip()} --help')" if command else ""
    print(f"error: {text}{hint}", file=sys.stderr)
    return int(getattr(err, "exit_code", 2) or 2)
