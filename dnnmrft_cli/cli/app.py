"""The ``dnnmrft`` command line: the app, its root options, ``main`` and its error handling.

Each command's declaration (its typer options) lives with its command in this package
(``tune_commands``, ``inspect_command``, ``simulate``...) and is registered on the app
here. Only typer is imported at start-up; numpy, scipy and the library load inside the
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

import atexit
import contextlib
import os
import signal
import sys
import threading
import traceback
from typing import TYPE_CHECKING, Annotated, Any, NoReturn

if "OMP_NUM_THREADS" not in os.environ:  # before anything loads numpy
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import typer

from dnnmrft_cli.cli.evaluate_command import evaluate_command
from dnnmrft_cli.cli.identify_command import identify_command
from dnnmrft_cli.cli.inspect_command import inspect_command
from dnnmrft_cli.cli.output import error_line, set_quiet
from dnnmrft_cli.cli.plan_command import plan_command
from dnnmrft_cli.cli.replay_command import replay_command
from dnnmrft_cli.cli.report_command import report_app
from dnnmrft_cli.cli.simulate import simulate_command
from dnnmrft_cli.cli.train_command import train_command
from dnnmrft_cli.cli.tune_commands import margins_command, tune_command
from dnnmrft_cli.errors import EXIT_BAD_INPUT, EXIT_INTERNAL, EXIT_INTERRUPTED, DnnMrftError
from dnnmrft_cli.version import __version__

if TYPE_CHECKING:
    from types import FrameType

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


# Each command's declaration lives with its command; the order here is --help's.
app.command("tune")(tune_command)
app.command("margins")(margins_command)
app.command("inspect")(inspect_command)
app.command("simulate")(simulate_command)
app.command("plan")(plan_command)
app.command("identify")(identify_command)
app.command("replay")(replay_command)
app.add_typer(report_app)
app.command("train")(train_command)
app.command("evaluate")(evaluate_command)


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``dnnmrft`` script; returns the exit code.

    Without ``argv`` (the script, ``python -m dnnmrft_cli``) it runs ``sys.argv`` and does
    not return: it ends the process itself (:func:`_run_script`), so that a Ctrl-C at any
    moment, the output's flushing and the interpreter's exit included, gives exit 130 and
    one ``interrupted`` line.
    """
    if argv is None:
        _run_script(sys.argv[1:])
    return _run(argv)


#: What the script's SIGINT handler has seen (:func:`_on_sigint`).
_sigint = {"working": True, "raised": False, "signalled": False, "said": False}


def _on_sigint(_signum: int, _frame: FrameType | None) -> None:
    """The script's SIGINT handler, in place from the start of the run to the process's end.

    The first SIGINT while the command works raises KeyboardInterrupt, which unwinds its
    staging; any later one, and any once the command is done, is only remembered: the run
    ends 130 whatever it was doing then (:func:`_run_script`).
    """
    _sigint["signalled"] = True
    if _sigint["working"] and not _sigint["raised"]:
        _sigint["raised"] = True
        raise KeyboardInterrupt


def _hold_sigint() -> None:
    """From here on a SIGINT waits (and is counted) instead of interrupting."""
    _sigint["working"] = False
    if hasattr(signal, "pthread_sigmask"):
        signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})


def _sigint_pending() -> bool:
    return hasattr(signal, "sigpending") and signal.SIGINT in signal.sigpending()


def _say_interrupted() -> int:
    """The one ``interrupted`` line (once per run); exit 130.

    A Ctrl-C that lands in a finaliser run later (a library's cleanup as the objects go)
    is the same interruption, not a second message: such "exception ignored" reports of
    a KeyboardInterrupt are dropped from here on.
    """
    if not _sigint["said"]:
        _sigint["said"] = True
        print("interrupted", file=sys.stderr)
        default = sys.unraisablehook

        def quiet(report: Any) -> None:  # noqa: ANN401 (sys.UnraisableHookArgs)
            if not isinstance(report.exc_value, KeyboardInterrupt):
                default(report)

        sys.unraisablehook = quiet
    return EXIT_INTERRUPTED


def _flush_output(code: int) -> int:
    """Write out what stdout holds; a failure is one line (a closed pipe is no failure)."""
    try:
        sys.stdout.flush()
    except BrokenPipeError:
        pass  # the reader went away (dnnmrft ... | head): nobody is left to tell
    except OSError as err:
        error_line(f"cannot write the output: {err}")
        return code or EXIT_BAD_INPUT
    return code


def _run_script(args: list[str]) -> NoReturn:
    """Run the command, then end the process with its exit code, Ctrl-C or not.

    The interpreter's own exit runs Python code (atexit, thread joins) where a
    KeyboardInterrupt kills the process by the signal (rc -2) and C code where a SIGINT is
    lost; so once the command is done, SIGINT is held, the output flushed, the threads
    joined and the atexit functions run here, and the process ends with ``os._exit``:
    130 if a SIGINT came at any point, else the command's code.
    """
    _sigint.update(working=True, raised=False, signalled=False, said=False)
    if signal.getsignal(signal.SIGINT) is not signal.SIG_IGN:  # as nohup ... & leaves it
        signal.signal(signal.SIGINT, _on_sigint)
    try:
        code = _run(args)
        _hold_sigint()
    except KeyboardInterrupt:  # the one the handler raised, after _run's own handling
        _hold_sigint()
        code = EXIT_INTERRUPTED
    code = _flush_output(code)
    for thread in threading.enumerate():
        if thread is not threading.current_thread() and not thread.daemon:
            thread.join()
    atexit._run_exitfuncs()  # noqa: SLF001 - what the interpreter's exit would run
    if _sigint["signalled"] or _sigint_pending():
        code = EXIT_INTERRUPTED
    if code == EXIT_INTERRUPTED:
        _say_interrupted()
    _flush_output(code)
    with contextlib.suppress(OSError):
        sys.stderr.flush()
    os._exit(code)


def _run(args: list[str]) -> int:
    """The command line ``args``: the command's exit code."""
    set_quiet(False)  # an earlier call in this process may have set it
    _sigint["said"] = False
    try:
        code = app(args=args, prog_name="dnnmrft", standalone_mode=False)
        if code == EXIT_INTERRUPTED:  # typer turns Ctrl-C into Exit(130), returned here
            raise KeyboardInterrupt  # noqa: TRY301 - one place says "interrupted"
    except DnnMrftError as err:
        error_line(err)
        return err.exit_code
    except typer.Exit as err:
        return int(err.exit_code)
    except (typer.Abort, KeyboardInterrupt):
        return _say_interrupted()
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
    error_line(f"{text}{hint}")
    return int(getattr(err, "exit_code", 2) or 2)
