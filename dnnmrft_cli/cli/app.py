"""The ``dnnmrft`` command line: parse, call one library function, render.

Only typer is imported at start-up; numpy, scipy and the library load inside the
command that needs them, so ``dnnmrft --help`` stays instant. Every
:class:`~dnnmrft_cli.errors.DnnMrftError` becomes one ``error:`` line on stderr and the
error's exit code (see ``EXIT_CODES_HELP``); anything else is a bug: its traceback is
kept, with a line asking to report it (exit 1).

The command's arrays are small (a few hundred processes at most), where the threads of
the BLAS library spin against each other more than they help: at a load of 5 on the
2-core machine a (20 x 48) by (48 x 129) complex product took 1.6 ms with OpenBLAS's
threads and 0.15 ms with one. The command line runs BLAS on one thread unless
``OPENBLAS_NUM_THREADS`` (or ``OMP_NUM_THREADS``) says otherwise; the library leaves
that to its caller.
"""

from __future__ import annotations

import os
import sys
import traceback
from typing import Annotated

if "OMP_NUM_THREADS" not in os.environ:  # before anything loads numpy
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import typer

from dnnmrft_cli.cli.output import set_quiet
from dnnmrft_cli.errors import EXIT_INTERNAL, EXIT_INTERRUPTED, DnnMrftError
from dnnmrft_cli.sim import options as SIM  # noqa: N812 - defaults of simulate
from dnnmrft_cli.version import __version__

__all__ = ["app", "main"]

EXIT_CODES_HELP = (
    "Exit codes: 0 success (also inspect of a log without MRFT segments); "
    "1 internal error (a bug: please report it); 2 usage or bad input; "
    "3 the log holds nothing usable for the command; "
    "4 a result the command needs is missing from the workspace; "
    "5 a model file is missing, corrupt or tampered with; 130 interrupted."
)

app = typer.Typer(
    name="dnnmrft",
    help=(
        "Identify multirotor control loops from MRFT flight tests (DNN-MRFT) and tune "
        "them: optimal PD/PID gains with their gain and phase margins."
    ),
    epilog=EXIT_CODES_HELP,
    context_settings={"help_option_names": ["-h", "--help"]},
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
ProfileOpt = Annotated[
    str | None,
    typer.Option(
        help="Built-in profile (dnnmrft, mavros, px4, ardupilot) or a TOML file "
        "(default: picked from the log's format and topics).",
        show_default=False,
    ),
]
ModelsOpt = Annotated[
    str | None,
    typer.Option(
        help="Folder of the networks and class tables (default: the installed models).",
        show_default=False,
    ),
]
JsonOpt = Annotated[bool, typer.Option("--json", help="Print one JSON object instead of a table.")]
QuietOpt = Annotated[
    bool,
    typer.Option(
        "--quiet",
        "-q",
        help="No progress bars and no notes on stderr (warnings and errors stay).",
        callback=set_quiet,
    ),
]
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
    loop: Annotated[
        str | None,
        typer.Option(
            "--loop",
            help="Loop to tune (as for margins). Default: every loop identified in the "
            "workspace, inner loops first.",
            show_default=False,
        ),
    ] = None,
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
    quiet: QuietOpt = False,
    save: Annotated[bool, typer.Option(help="Write the result to the workspace.")] = True,
) -> None:
    """Optimal (ISE) PD/PID gains with their margins: one loop, or every identified loop."""
    from dnnmrft_cli.cli.tune_commands import run_tune

    run_tune(loop, process, inner, structure, gm, pm, tradeoff, workspace, as_json, save)


@app.command()
def margins(
    loop: LoopOpt,
    gains: Annotated[
        str,
        typer.Option(
            help=(
                "Gains of the loop: 'kp=..,ki=..,kd=..' (log units) or a 'dnnmrft tune' "
                "result file (for x/y it also gives the inner gains)."
            )
        ),
    ],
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
        typer.Option(
            help="Gains of the inner loop of a lateral loop: 'kp=..,kd=..' or a tuning file.",
            show_default=False,
        ),
    ] = None,
    warn_gm: Annotated[float, typer.Option(help="Warn below this gain margin.")] = 1.2,
    warn_pm: Annotated[float, typer.Option(help="Warn below this phase margin (deg).")] = 6.0,
    workspace: WorkspaceOpt = None,
    as_json: JsonOpt = False,
    quiet: QuietOpt = False,
) -> None:
    """Predict the margins of existing gains on (new) dynamics; warn near instability."""
    from dnnmrft_cli.cli.tune_commands import run_margins

    run_margins(loop, gains, process, inner, inner_gains, warn_gm, warn_pm, workspace, as_json)


@app.command()
def inspect(
    log: Annotated[
        str,
        typer.Argument(
            help="Flight log: ROS1 .bag, ROS2 bag folder, MCAP, CSV, ULog, DataFlash .bin."
        ),
    ],
    profile: ProfileOpt = None,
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
    quiet: QuietOpt = False,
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
    ] = SIM.DEFAULT_SCENARIO,
    loop: Annotated[str, typer.Option(help="Loop of the mrft scenario.")] = SIM.DEFAULTS.loop,
    vehicle: Annotated[
        str, typer.Option(help="Built-in vehicle (qdrone, qdrone-payload) or a vehicle TOML.")
    ] = SIM.DEFAULT_VEHICLE,
    gains: Annotated[
        list[str] | None,
        typer.Option(
            help="A 'dnnmrft tune' result file (repeatable); loops it does not set are tuned.",
            show_default=False,
        ),
    ] = None,
    structure: Annotated[
        str, typer.Option(help="Lateral structure of the gains tuned here: pd-pd or pd-pid.")
    ] = SIM.DEFAULTS.structure,
    gm: Annotated[
        float | None,
        typer.Option(
            "--gm", help="Minimum gain margin of x/y when tuned here.", show_default=False
        ),
    ] = SIM.DEFAULTS.gm,
    size: Annotated[str, typer.Option(help="Figure-eight size LENGTHxWIDTH [m].")] = "x".join(
        f"{v:g}" for v in SIM.DEFAULTS.size_m
    ),
    lap: Annotated[float, typer.Option(help="Figure-eight lap time [s].")] = SIM.DEFAULTS.lap_s,
    laps: Annotated[int, typer.Option(help="Figure-eight laps.")] = SIM.DEFAULTS.laps,
    plane: Annotated[str, typer.Option(help="Figure-eight plane: xy or yz.")] = SIM.DEFAULTS.plane,
    waypoints: Annotated[
        str | None,
        typer.Option(help="CSV of t,x,y,z[,yaw] (waypoints scenario).", show_default=False),
    ] = SIM.DEFAULTS.waypoints,
    duration: Annotated[
        float | None,
        typer.Option(
            help="Length of the hover or MRFT flight and its log [s] (MRFT test: 2 s to "
            "2 s before the end; default 11 s hover, 10 s MRFT, 14 s for x and y).",
            show_default=False,
        ),
    ] = SIM.DEFAULTS.duration_s,
    h: Annotated[
        float | None, typer.Option(help="MRFT relay amplitude (command units).", show_default=False)
    ] = SIM.DEFAULTS.h,
    beta: Annotated[float, typer.Option(help="MRFT beta.")] = SIM.DEFAULTS.beta,
    wind: Annotated[float, typer.Option(help="Wind speed [m/s].")] = SIM.DEFAULTS.wind_m_s,
    wind_model: Annotated[
        str, typer.Option(help="steady, gusty or fans.")
    ] = SIM.DEFAULTS.wind_model,
    wind_dir: Annotated[
        float, typer.Option(help="Direction the wind blows toward [deg, 0 = +x].")
    ] = SIM.DEFAULTS.wind_dir_deg,
    payload_at: Annotated[
        float | None,
        typer.Option(help="Attach the payload at this flight time [s].", show_default=False),
    ] = SIM.DEFAULTS.payload_at_s,
    payload: Annotated[
        str | None,
        typer.Option(
            help="Vehicle after the payload change (default: the vehicle's '-payload' preset).",
            show_default=False,
        ),
    ] = SIM.DEFAULTS.payload,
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
    ] = SIM.DEFAULTS.log_rate_hz,
    tilt_limit: Annotated[
        float | None,
        typer.Option(
            help="Largest commanded tilt [deg]; 0: none (default; steps: 35).",
            show_default=False,
        ),
    ] = SIM.DEFAULTS.tilt_limit_deg,
    seed: Annotated[int, typer.Option(help="Noise and gust seed.")] = SIM.DEFAULTS.seed,
    force: Annotated[bool, typer.Option(help="Overwrite OUT if it exists.")] = False,
    allow_saturation: Annotated[
        bool,
        typer.Option(help="Fly a reference beyond the thrust limits (warns with the time)."),
    ] = SIM.DEFAULTS.allow_saturation,
    as_json: JsonOpt = False,
    quiet: QuietOpt = False,
) -> None:
    """Fly a scenario on the nonlinear simulator, write the log, print the tracking metrics."""
    from dnnmrft_cli.cli.simulate import SimulateArgs, run_simulate

    args = SimulateArgs(
        out=out, scenario=scenario, vehicle=vehicle, gains=tuple(gains or ()), size=size,
        fmt=fmt, force=force, as_json=as_json,
    )  # fmt: skip
    options = SIM.SimulationOptions(
        loop=loop, lap_s=lap, laps=laps, plane=plane, waypoints=waypoints,
        duration_s=duration, h=h, beta=beta, structure=structure, gm=gm, wind_m_s=wind,
        wind_model=wind_model, wind_dir_deg=wind_dir, payload=payload, payload_at_s=payload_at,
        log_rate_hz=log_rate, tilt_limit_deg=tilt_limit, seed=seed,
        allow_saturation=allow_saturation,
    )  # fmt: skip
    run_simulate(args, options)


@app.command()
def plan(
    loop: Annotated[
        str,
        typer.Option(
            help="all, or loops separated by commas: roll, pitch, yaw, altitude (z), x, y."
        ),
    ] = "all",
    amplitude: Annotated[
        float | None,
        typer.Option(
            help="Target oscillation amplitude of the loop's output (rad for roll, pitch, "
            "yaw; m for altitude, x, y). Default per loop (docs/plan.md).",
            show_default=False,
        ),
    ] = None,
    log_rate: Annotated[
        float | None,
        typer.Option(
            help="Log rate [Hz] for the confirmation's sample count (default: the "
            "controller rate).",
            show_default=False,
        ),
    ] = None,
    rate: Annotated[
        float | None,
        typer.Option(
            help="Controller rate [Hz] of the firmware's MRFT (default: the QDrone's, "
            "500 Hz attitude, 250 Hz altitude and position).",
            show_default=False,
        ),
    ] = None,
    models: ModelsOpt = None,
    workspace: WorkspaceOpt = None,
    as_json: JsonOpt = False,
    quiet: QuietOpt = False,
) -> None:
    """What to fly: each loop's MRFT beta, relay amplitude h, hold, confirmation, test length."""
    from dnnmrft_cli.cli.plan_command import run_plan

    run_plan(loop, amplitude, log_rate, rate, models, workspace, as_json)


@app.command()
def identify(
    log: Annotated[
        str,
        typer.Argument(
            help="Flight log with MRFT tests: ROS1 .bag, ROS2 bag folder, MCAP, CSV, ULog, "
            "DataFlash .bin."
        ),
    ],
    loop: Annotated[
        str,
        typer.Option(
            help="all, or loops separated by commas: roll, pitch, yaw, altitude (z), x, y."
        ),
    ] = "all",
    profile: ProfileOpt = None,
    models: ModelsOpt = None,
    workspace: WorkspaceOpt = None,
    as_json: JsonOpt = False,
    quiet: QuietOpt = False,
) -> None:
    """Identify each MRFT-tested loop (DNN-MRFT): class, process, tuned gains and margins."""
    from dnnmrft_cli.cli.identify_command import run_identify

    run_identify(log, loop, profile, models, workspace, as_json)


@app.command()
def replay(
    log: Annotated[
        str,
        typer.Argument(help="Flight log with a position reference (x_ref, y_ref, z_ref)."),
    ],
    gains: Annotated[
        list[str] | None,
        typer.Option(
            help="A 'dnnmrft tune' result file (repeatable; default: the workspace's tunings).",
            show_default=False,
        ),
    ] = None,
    vehicle: Annotated[
        str | None,
        typer.Option(
            help="Built-in vehicle or a vehicle TOML (default: the workspace's identified "
            "loops on the qdrone preset).",
            show_default=False,
        ),
    ] = None,
    gm: Annotated[
        float | None,
        typer.Option(
            "--gm", help="What-if: x/y re-tuned for this minimum gain margin.", show_default=False
        ),
    ] = None,
    structure: Annotated[
        str | None,
        typer.Option(
            help="What-if: x/y re-tuned with this structure (pd-pd, pd-pid).", show_default=False
        ),
    ] = None,
    wind: Annotated[
        float | None,
        typer.Option(help="What-if: a steady wind along +x [m/s].", show_default=False),
    ] = None,
    seed: Annotated[int, typer.Option(help="Seed of the simulated sensor noise.")] = 0,
    profile: ProfileOpt = None,
    workspace: WorkspaceOpt = None,
    as_json: JsonOpt = False,
    quiet: QuietOpt = False,
) -> None:
    """Fly the log's reference again on the simulator: measured against simulated tracking."""
    from dnnmrft_cli.cli.replay_command import run_replay

    run_replay(log, gains, vehicle, profile, workspace, gm, structure, wind, seed, as_json)


report_app = typer.Typer(
    name="report",
    help="Render the workspace's results: html (one self-contained page) or rrd (a rerun "
    "recording).",
    no_args_is_help=True,
)
app.add_typer(report_app)


@report_app.command("html")
def report_html(
    out: Annotated[str, typer.Option("-o", "--out", help="The page to write.")] = "report.html",
    workspace: WorkspaceOpt = None,
    as_json: JsonOpt = False,
    quiet: QuietOpt = False,
) -> None:
    """One self-contained HTML page: logs, loops with Bode/Nyquist and margins, replay."""
    from dnnmrft_cli.cli.report_command import run_report_html

    run_report_html(out, workspace, as_json)


@report_app.command("rrd")
def report_rrd(
    out: Annotated[str, typer.Option("-o", "--out", help="The recording to write.")] = "flight.rrd",
    workspace: WorkspaceOpt = None,
    as_json: JsonOpt = False,
    quiet: QuietOpt = False,
) -> None:
    """A rerun recording: 3-D paths, every loop's channels, MRFT segments, the replay."""
    from dnnmrft_cli.cli.report_command import run_report_rrd

    run_report_rrd(out, workspace, as_json)


@app.command()
def train(
    loop: Annotated[
        str,
        typer.Option(help="Domain to train: all, inner (SOIPTD) or lateral (x/y)."),
    ] = "all",
    quick: Annotated[
        bool, typer.Option(help="Coarse classes and little data: a check in about a minute.")
    ] = False,
    output: Annotated[
        str | None,
        typer.Option(
            help="Folder to write the models to (default: the package's models/).",
            show_default=False,
        ),
    ] = None,
    seed: Annotated[int, typer.Option(help="Seed of the data and the training.")] = 0,
    as_json: JsonOpt = False,
    quiet: QuietOpt = False,
) -> None:
    """Regenerate the class tables, training data and networks from scratch (CPU; needs torch)."""
    from dnnmrft_cli.cli.identify_command import run_train

    run_train(loop, quick, output, seed, as_json)


@app.command()
def evaluate(
    loop: Annotated[str, typer.Option(help="Domain: inner (as roll) or lateral (as y).")] = "inner",
    processes: Annotated[int, typer.Option(help="Held-out random processes (1 to 5000).")] = 1000,
    seed: Annotated[int, typer.Option(help="Seed of the samples (training uses 0).")] = 9,
    models: ModelsOpt = None,
    workers: Annotated[int, typer.Option(help="Worker processes.")] = 2,
    as_json: JsonOpt = False,
    quiet: QuietOpt = False,
    write_card: Annotated[
        bool,
        typer.Option(help="Put the figures in the models' card.md and refresh the manifest."),
    ] = False,
) -> None:
    """DNN-MRFT identification against the MRFT + describing-function baseline."""
    from dnnmrft_cli.cli.evaluate_command import run_evaluate

    run_evaluate(loop, processes, seed, models, workers, as_json, write_card)


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``dnnmrft`` script; returns the exit code."""
    args = sys.argv[1:] if argv is None else argv
    set_quiet(False)  # an earlier call in this process may have set it
    try:
        code = app(args=args, prog_name="dnnmrft", standalone_mode=False)
        if code == EXIT_INTERRUPTED:  # typer turns Ctrl-C into Exit(130), returned here
            raise KeyboardInterrupt  # noqa: TRY301 - one place says "interrupted"
    except DnnMrftError as err:
        print(f"error: {err}", file=sys.stderr)
        return err.exit_code
    except typer.Exit as err:
        return int(err.exit_code)
    except (typer.Abort, KeyboardInterrupt):
        print("interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except typer.TyperException as err:
        return _usage_error(err)
    except Exception:  # noqa: BLE001 (a bug: keep its traceback, ask for a report)
        traceback.print_exc()
        print(
            f"internal error: this is a bug in dnnmrft {__version__}; please report it "
            "to the dnnmrft developers with the lines above and the command you ran",
            file=sys.stderr,
        )
        return EXIT_INTERNAL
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
