"""The command line as a user runs it: real subprocesses, exit codes, stderr, files."""

from __future__ import annotations

import contextlib
import io
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from dnnmrft_cli.tuning.results import Margins, Tuning
from tests.conftest import PAYLOAD_ROLL, PAYLOAD_Y, QDRONE_ROLL, QDRONE_Y


def run(*args, cwd=None, env=None):
    full_env = {**os.environ, **(env or {})}
    return subprocess.run(
        [sys.executable, "-m", "dnnmrft_cli", *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        env=full_env,
        check=False,
    )


def run_in_process(*args):
    """The command line in this process, as :func:`run` reports it (no interpreter start).

    For the many tests that check what a command prints and returns; the tests of
    start-up, signals and installation keep real subprocesses.
    """
    from dnnmrft_cli.cli.app import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main([str(a) for a in args])
    return subprocess.CompletedProcess(list(args), code, out.getvalue(), err.getvalue())


def run_here(capsys, *args):
    """The command line in this process (fast): exit code and stderr."""
    from dnnmrft_cli.cli.app import main

    capsys.readouterr()
    code = main(list(args))
    return code, capsys.readouterr().err


def test_help_imports_nothing_heavy():
    """``--help`` is instant because the app's import loads no library (no timing here)."""
    heavy = ("numpy", "scipy", "control", "torch", "plotly", "rerun", "numba")
    code = (
        "import sys; import dnnmrft_cli.cli.app; "
        f"print(sorted(m for m in {heavy!r} if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
    result = run("--help")
    assert result.returncode == 0
    assert "simulate" in result.stdout


def test_version_and_command_help():
    assert run("--version").stdout.startswith("dnnmrft ")
    for command in ("tune", "margins"):
        result = run(command, "--help")
        assert result.returncode == 0
        assert "--loop" in result.stdout


def test_tune_inner_json_schema(tmp_path):
    result = run(
        "tune", "--loop", "roll", "--process", QDRONE_ROLL, "--json", "--workspace", str(tmp_path)
    )
    assert result.returncode == 0, result.stderr
    data = json.loads(result.stdout)
    assert data["schema"] == Tuning.SCHEMA
    assert data["loop"] == "roll"
    assert data["structure"] == "pd"
    assert set(data["gains"]) == {"kp", "ki", "kd"}
    assert set(data["margins"]) >= {
        "gain_margin",
        "phase_margin_deg",
        "gain_crossover_rad_s",
        "phase_crossover_rad_s",
        "delay_margin_s",
    }
    assert set(data["cost"]) == {"ise", "ise_increase_pct"}
    assert "constraints" in data
    assert data["process"]["K"] == 68
    saved = json.loads((tmp_path / "tuning" / "roll.json").read_text())
    assert saved == data


@pytest.mark.slow
def test_tune_cascade_with_gain_margin(tmp_path):
    result = run(
        "tune", "--loop", "y", "--inner", QDRONE_ROLL, "--process", QDRONE_Y,
        "--structure", "pd-pid", "--gm", "1.5", "--json", "--no-save", "--workspace", str(tmp_path),
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    data = json.loads(result.stdout)
    assert data["structure"] == "pd-pid"
    assert data["inner"]["loop"] == "roll"
    assert data["margins"]["gain_margin"] >= 1.5 * (1 - 1e-3)
    assert data["cost"]["ise_increase_pct"] > 10
    assert data["gains"]["ki"] > 0
    assert not (tmp_path / "tuning").exists()


@pytest.mark.slow
def test_tune_tradeoff_curve(tmp_path):
    result = run(
        "tune", "--loop", "roll", "--process", QDRONE_ROLL, "--tradeoff", "3,8", "--json", "--no-save",
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    curve = json.loads(result.stdout)["tradeoff"]
    assert curve["min_gain_margin"] == [3.0, 8.0]
    # The unconstrained inner PD already has GM 16.5: no constraint costs anything.
    assert curve["ise_increase_pct"] == [0.0, 0.0]
    table = run("tune", "--loop", "roll", "--process", QDRONE_ROLL, "--tradeoff", "3", "--no-save")
    assert "trade-off" in table.stdout


def test_tune_reads_the_workspace(tmp_path):
    from dnnmrft_cli.identification.identify_log import IdentificationRecord
    from dnnmrft_cli.plant.models import InnerProcess, LateralProcess
    from dnnmrft_cli.workspace import Workspace

    ws = Workspace(tmp_path / "ws")
    ws.write_identification(IdentificationRecord("roll", InnerProcess.from_spec(QDRONE_ROLL)))
    ws.write_identification(IdentificationRecord("y", LateralProcess.from_spec(QDRONE_Y)))
    result = run("tune", "--loop", "y", "--json", env={"DNNMRFT_WORKSPACE": str(ws.root)})
    assert result.returncode == 0, result.stderr
    assert json.loads(result.stdout)["margins"]["gain_margin"] == pytest.approx(1.30, abs=0.03)
    assert (ws.root / "tuning" / "y.json").is_file()


def test_table_output(tmp_path):
    result = run("tune", "--loop", "roll", "--process", QDRONE_ROLL, "--workspace", str(tmp_path))
    assert result.returncode == 0
    assert "gain margin" in result.stdout
    assert "phase margin" in result.stdout


@pytest.mark.slow
def test_margins_flight_two(tmp_path):
    """Seed Flight 2: Gains Set I on the payload dynamics is near instability."""
    tuned = json.loads(
        run(
            "tune",
            "--loop",
            "y",
            "--inner",
            QDRONE_ROLL,
            "--process",
            QDRONE_Y,
            "--json",
            "--no-save",
        ).stdout
    )
    g, gi = tuned["gains"], tuned["inner"]["gains"]
    result = run(
        "margins", "--loop", "y", "--inner", PAYLOAD_ROLL, "--process", PAYLOAD_Y,
        "--gains", f"kp={g['kp']},kd={g['kd']}", "--inner-gains", f"kp={gi['kp']},kd={gi['kd']}", "--json",
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    data = json.loads(result.stdout)
    assert data["schema"] == Margins.SCHEMA
    assert data["margins"]["gain_margin"] == pytest.approx(1.12, abs=0.02)
    assert data["margins"]["phase_margin_deg"] == pytest.approx(3.45, abs=0.5)
    assert "near instability" in result.stderr


BIG = ",".join(["1.5"] * 21)


@pytest.mark.parametrize(
    ("args", "code", "message"),
    [
        (["tune", "--loop", "roll", "--process", "K=68,T_prop=0.064"], 2, "--process: missing parameter(s) T1, tau"),
        (["tune", "--loop", "roll", "--process", "K=68,T_prop=-0.064,T1=0.25,tau=0.001"], 2, "time constant T_prop must lie in [0.0001, 100] s, got -0.064"),
        (["tune", "--loop", "roll", "--process", "K=68;T_prop=0.064"], 2, "value of 'K' is not a number"),
        (["tune", "--loop", "wobble", "--process", QDRONE_ROLL], 2, "unknown loop 'wobble'; expected one of roll, pitch, yaw, altitude (z"),
        (["tune", "--loop", "roll", "--process", QDRONE_ROLL, "--gm", "0.8"], 2, "minimum gain margin must be greater than 1"),
        (["tune", "--loop", "roll", "--process", QDRONE_ROLL, "--pm", "120"], 2, "minimum phase margin must be between 0 and 90 deg, got 120"),
        (["tune", "--loop", "roll", "--process", QDRONE_ROLL, "--controller-rate", "30"], 2, "too slow for the roll loop"),
        (["tune", "--loop", "roll", "--process", QDRONE_ROLL, "--structure", "pd-pid"], 2, "structure of the roll loop must be pd, not 'pd-pid'"),
        (["tune", "--loop", "y", "--inner", QDRONE_ROLL, "--process", QDRONE_Y, "--structure", ""], 2, "structure of a lateral loop must be pd-pd or pd-pid, not ''"),
        (["tune", "--loop", "y", "--process", QDRONE_Y], 4, "no identification of the roll loop in"),
        (["tune", "--loop", "roll", "--inner", QDRONE_ROLL, "--process", QDRONE_ROLL], 2, "--inner applies to the lateral loops x and y, not to roll"),
        (["tune", "--loop", "roll"], 4, "(pass the roll process with --process)"),
        (["tune", "--process", QDRONE_ROLL], 2, "--process applies to one loop: give it with --loop"),
        (["tune", "--loop", "roll", "--process", QDRONE_ROLL, "--gm", "abc"], 2, "Invalid value for '--gm'"),
        (["tune", "--loop", "roll", "--process", QDRONE_ROLL, "--tradeoff", "0.5"], 2, "trade-off gain margins must lie between 1 and 20, got 0.5"),
        (["tune", "--loop", "roll", "--process", QDRONE_ROLL, "--tradeoff", BIG], 2, "takes 1 to 20 minimum gain margins, got 21"),
        (["tune", "--loop", "roll", "--process", "K=68,T_prop=1e308,T1=0.2494,tau=0.0009"], 2, "T_prop must lie in [0.0001, 100] s, got 1e+308"),
        (["tune", "--loop", "roll", "--process", "K=68,T_prop=0.064,T1=5e-324,tau=0.0009"], 2, "T1 must lie in [0.0001, 100] s"),
        (["tune", "--loop", "roll", "--process", "K=68,T_prop=0.064,T1=0.2494,tau=1e30"], 2, "time delay tau must lie in [0, 1] s, got 1e+30"),
        (["tune", "--loop", "y", "--inner", "K=68,T_prop=1e-308,T1=0.2494,tau=0.0009", "--process", QDRONE_Y], 2, "T_prop must lie in"),
        (["tune", "--loop", "y", "--inner", QDRONE_ROLL, "--process", "K=5e-324,T2=0.88,tau=0.05"], 2, "gain K must lie in [1e-06, 1e+06], got 4.94066e-324"),
        (["margins", "--loop", "roll", "--process", "K=68,T_prop=0.064,T1=1e308,tau=0.0009", "--gains", "kp=1"], 2, "T1 must lie in"),
        (["tune", "--loop", "roll", "--process", "K=1e-6,T_prop=100,T1=0.0001,tau=0.0001"], 2, "no usable controller for this roll process: the optimal gains leave the range"),
        (["margins", "--loop", "roll", "--process", QDRONE_ROLL, "--gains", "kp=-1,kd=0.01"], 2, "gains must be >= 0"),
        (["margins", "--loop", "roll", "--process", QDRONE_ROLL, "--gains", "kp=1", "--warn-gm", "nan"], 2, "warning gain margin must be a number >= 1, got nan"),
        (["margins", "--loop", "roll", "--process", QDRONE_ROLL, "--gains", "kp=1", "--warn-pm", "-5"], 2, "warning phase margin must be between 0 and 90 deg, got -5"),
        (["margins", "--loop", "roll", "--process", QDRONE_ROLL, "--gains", "kp=30,kd=0.1"], 2, "the closed loop is unstable with these gains"),
        (["margins", "--loop", "roll", "--process", QDRONE_ROLL, "--gains", "kd=0.1"], 2, "--gains: kp is required"),
        (["margins", "--loop", "y", "--process", QDRONE_Y, "--inner", QDRONE_ROLL, "--gains", "kp=1"], 2, "the y loop needs --inner-gains"),
        (["margins", "--loop", "roll", "--process", QDRONE_ROLL, "--gains", "missing.json"], 2, "gains file missing.json does not exist"),
    ],
)
def test_bad_input_is_one_line_with_its_exit_code(args, code, message, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    got, err = run_here(capsys, *args, "--workspace", str(tmp_path / "empty"))
    assert got == code, err
    errors = [line for line in err.splitlines() if line.startswith("error:")]
    assert len(errors) == 1, err
    assert message in errors[0]
    assert "Traceback" not in err


@pytest.mark.parametrize(
    "args",
    [
        ["tune", "--loop", "roll", "--process", "K=68,T_prop=0.064,T1=0.2494,tau=1e-308"],
        ["tune", "--loop", "roll", "--process", "K=68,T_prop=0.064,T1=0.2494,tau=5e-324"],
        ["tune", "--loop", "y", "--inner", "K=68,T_prop=0.064,T1=0.2494,tau=1e-308", "--process", "K=1,T2=1,tau=1e-308"],
        ["margins", "--loop", "roll", "--process", "K=68,T_prop=0.064,T1=0.2494,tau=1e-305", "--gains", "kp=1.5,kd=0.17"],
    ],
)
def test_a_vanishing_delay_is_no_delay(capsys, args):
    """A delay far below every lag (1e-308 s) tunes like none (it once overflowed a grid)."""
    code, err = run_here(capsys, *args, "--no-save") if args[0] == "tune" else run_here(capsys, *args)
    assert code == 0, err
    assert "Traceback" not in err


def test_table_rows_keep_their_units(capsys):
    """Units in square brackets are text, not console markup."""
    capsys.readouterr()
    from dnnmrft_cli.cli.app import main

    main(["tune", "--loop", "y", "--inner", QDRONE_ROLL, "--process", QDRONE_Y,
          "--structure", "pd-pid", "--tradeoff", "1.5", "--no-save"])  # fmt: skip
    out = capsys.readouterr().out
    for label in ("kp [u/y]", "ki [u/(y s)]", "kd [u s/y]", "phase margin [deg]",
                  "gain crossover [rad/s]", "delay margin [s]", "ISE [y^2 s]", "ISE increase [%]"):  # fmt: skip
        assert label in out, label
    assert "unit step" in out
    assert "unit ramp" in out


def test_help_lists_the_exit_codes_and_h_is_help():
    result = run("-h")
    assert result.returncode == 0
    text = " ".join(result.stdout.split())
    assert "Exit codes: 0 success" in text
    assert "130 interrupted" in text
    assert run("tune", "-h").stdout == run("tune", "--help").stdout


def test_internal_error_keeps_the_traceback_and_asks_for_a_report(monkeypatch, capsys):
    from dnnmrft_cli.cli import app as app_module

    def broken(*_args, **_kwargs):
        message = "boom"
        raise ZeroDivisionError(message)

    monkeypatch.setattr(app_module, "app", broken)
    assert app_module.main(["tune"]) == 1
    err = capsys.readouterr().err
    assert "Traceback" in err
    assert "ZeroDivisionError: boom" in err
    assert "this is a bug in dnnmrft" in err


def test_ctrl_c_says_interrupted_and_exits_130(monkeypatch, capsys):
    from dnnmrft_cli.cli import app as app_module

    def interrupted(*_args, **_kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(app_module, "app", interrupted)
    assert app_module.main(["tune"]) == 130
    assert capsys.readouterr().err.strip() == "interrupted"


# Ctrl-C at any moment of a real process: exit 130 and one "interrupted" line, never a
# traceback or a death by the signal (rc -2). The child's stdout is a pipe filled to the
# brim before it starts, so the child cannot finish (its output waits in the last flush)
# until the test drains it: where each signal lands is known, with no timing involved.
_SIGNAL_WAIT_S = 120.0  # a bound on every wait below, never an assertion


def _full_pipe():
    """A pipe whose buffer is full: (read end, write end); a write to it blocks."""
    read_end, write_end = os.pipe()
    os.set_blocking(write_end, False)
    for size in (65536, 1):
        with contextlib.suppress(BlockingIOError):
            while True:
                os.write(write_end, b"\0" * size)
    os.set_blocking(write_end, True)
    return read_end, write_end


def _signalled_run(args, when, count):
    """``dnnmrft ARGS`` sent ``count`` SIGINTs ``when`` it works or when its output waits.

    Returns (exit code, stderr, stdout without the filler).
    """
    import select
    import signal

    read_end, write_end = _full_pipe()
    # stdout block-buffered, as a user's pipe is (PYTHONUNBUFFERED would write each print
    # at once): the output then waits in the flush at the end of the run
    env = {k: v for k, v in os.environ.items() if k != "PYTHONUNBUFFERED"}
    process = subprocess.Popen(
        [sys.executable, "-m", "dnnmrft_cli", *args],
        stdout=write_end, stderr=subprocess.PIPE, env=env,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),  # noqa: PLW1509
    )  # fmt: skip
    os.close(write_end)
    deadline = time.monotonic() + _SIGNAL_WAIT_S
    try:
        # "when": after the first line on stderr (the command runs, its handler is in place)
        assert select.select([process.stderr], [], [], _SIGNAL_WAIT_S)[0], "no stderr line"
        err = process.stderr.readline()
        if when == "exiting":  # the command is done: its output waits to be flushed
            wchan = Path(f"/proc/{process.pid}/wchan")  # Linux; elsewhere: at once
            while wchan.exists() and time.monotonic() < deadline:
                if "pipe_write" in wchan.read_text():
                    break
                time.sleep(0.01)
        for _ in range(count):
            process.send_signal(signal.SIGINT)
            time.sleep(0.01)
        out = b""
        while time.monotonic() < deadline:  # drain: the child may now finish
            if select.select([read_end], [], [], 1.0)[0]:
                chunk = os.read(read_end, 65536)
                if not chunk:
                    break
                out += chunk
        rest = process.communicate(timeout=max(1.0, deadline - time.monotonic()))[1]
    finally:
        os.close(read_end)
        if process.poll() is None:
            process.kill()
            process.wait()
    return process.returncode, (err + rest).decode(), out.lstrip(b"\0").decode()


@pytest.mark.parametrize("count", [1, 5])
@pytest.mark.parametrize("when", ["working", "exiting"])
def test_ctrl_c_at_any_moment_exits_130_with_one_line(tmp_path, when, count):
    """After the result is written, while the output is flushed and the process exits,
    as while it works: 130, one ``interrupted`` line, no traceback, no log left half done."""
    out = tmp_path / "h.csv"
    duration = "900" if when == "working" else "2"  # 900 s: still flying when signalled
    code, err, _ = _signalled_run(
        ["simulate", "--scenario", "hover", "--duration", duration, "-o", str(out),
         "--lap", "3", "--json"],  # --lap: a warning on stderr as the command starts
        when, count,
    )  # fmt: skip
    assert code == 130, err
    lines = err.strip().splitlines()
    assert lines[-1] == "interrupted", err
    assert lines.count("interrupted") == 1, err
    assert "Traceback" not in err
    if when == "working":
        assert list(tmp_path.iterdir()) == []  # the staged log went with the interrupt


def test_a_run_without_ctrl_c_keeps_its_output_and_code(tmp_path):
    """The same harness without a signal: the whole JSON and the command's own code."""
    code, err, out = _signalled_run(
        ["simulate", "--scenario", "hover", "--duration", "2", "-o", str(tmp_path / "h.csv"),
         "--lap", "3", "--json"],
        "exiting", 0,
    )  # fmt: skip
    assert code == 0, err
    assert json.loads(out)["log"]["samples"] == 1000
    assert err.strip() == "warning: --lap has no effect on the hover scenario"


@pytest.mark.slow
def test_margins_reads_gains_from_a_tuning_file(tmp_path):
    """A lateral tuning file gives both the outer and the inner gains."""
    run("tune", "--loop", "y", "--inner", QDRONE_ROLL, "--process", QDRONE_Y,
        "--workspace", str(tmp_path))  # fmt: skip
    saved = tmp_path / "tuning" / "y.json"
    tuned = json.loads(saved.read_text())
    from_file = run("margins", "--loop", "y", "--inner", QDRONE_ROLL, "--process", QDRONE_Y,
                    "--gains", str(saved), "--json")  # fmt: skip
    assert from_file.returncode == 0, from_file.stderr
    g, gi = tuned["gains"], tuned["inner"]["gains"]
    from_text = run("margins", "--loop", "y", "--inner", QDRONE_ROLL, "--process", QDRONE_Y,
                    "--gains", f"kp={g['kp']!r},ki={g['ki']!r},kd={g['kd']!r}",
                    "--inner-gains", f"kp={gi['kp']!r},kd={gi['kd']!r}", "--json")  # fmt: skip
    assert json.loads(from_file.stdout) == json.loads(from_text.stdout)
    # The margins of a file's own gains on its own process are the tuned margins.
    assert json.loads(from_file.stdout)["margins"]["phase_margin_deg"] == pytest.approx(
        tuned["margins"]["phase_margin_deg"], abs=0.05
    )
    # The inner gains alone, from the same file, for the roll loop.
    inner = run("margins", "--loop", "roll", "--process", QDRONE_ROLL, "--gains", str(saved))
    assert inner.returncode == 0, inner.stderr


def _roll_tuning_text(**gains: object) -> str:
    """A real ``tune`` result of the roll loop, its gains replaced by ``gains``."""
    from dnnmrft_cli.plant.models import InnerProcess
    from dnnmrft_cli.tuning.results import tune

    data = tune("roll", InnerProcess.from_spec(QDRONE_ROLL)).to_dict()
    data["gains"] = {**data["gains"], **gains}
    return json.dumps(data)


@pytest.mark.parametrize(
    ("content", "message"),
    [
        (lambda: _roll_tuning_text(kp=None), "field gains: gain kp must be in [0, 1e+09], not nan"),
        (lambda: _roll_tuning_text(kp=-2), "field gains: gain kp must be in [0, 1e+09], not -2"),
        (lambda: _roll_tuning_text(kp="Infinity"), "gain kp must be in [0, 1e+09], not inf"),
        (lambda: _roll_tuning_text(kp=True), "field gains.kp: expected a number, got true"),
        (lambda: _roll_tuning_text().replace('"loop": "roll"', '"loop": "yaw"'), "holds no gains of the roll loop"),
        ('{"schema": "other"}', 'schema "other" is not that of a Tuning'),
        ('{"loop": "roll"}', "no schema"),
        ("[" * 100000 + "]" * 100000, "nested too deeply"),
        (b"\xff\xfe{}", "not UTF-8 text"),
    ],
)
def test_bad_gains_files(tmp_path, content, message, capsys):
    path = tmp_path / "g.json"
    content = content() if callable(content) else content
    if isinstance(content, bytes):
        path.write_bytes(content)
    else:
        path.write_text(content)
    code, err = run_here(capsys, "margins", "--loop", "roll", "--process", QDRONE_ROLL, "--gains", str(path))
    assert code == 2, err
    assert err.count("error:") == 1
    assert message in err
    assert "Traceback" not in err


@pytest.mark.slow
def test_workspace_file_that_is_a_folder_or_nested_too_deeply(tmp_path):
    (tmp_path / "identification" / "roll.json").mkdir(parents=True)
    result = run("tune", "--loop", "roll", "--workspace", str(tmp_path))
    assert result.returncode == 2
    assert "identification file" in result.stderr
    assert "is not a regular file" in result.stderr
    (tmp_path / "identification" / "roll.json").rmdir()
    (tmp_path / "identification" / "roll.json").write_text("[" * 100000)
    result = run("tune", "--loop", "roll", "--workspace", str(tmp_path))
    assert result.returncode == 2
    assert "nested too deeply" in result.stderr or "not valid JSON" in result.stderr
    # A tuning target that is a folder: refused with the file named, nothing lost.
    (tmp_path / "tuning" / "roll.json").mkdir(parents=True)
    result = run("tune", "--loop", "roll", "--process", QDRONE_ROLL, "--workspace", str(tmp_path))
    assert result.returncode == 2
    assert result.stderr.count("error:") == 1
    assert "roll.json" in result.stderr
    assert (tmp_path / "tuning" / "roll.json").is_dir()


def test_read_only_workspace_is_reported_before_tuning(tmp_path):
    ws = tmp_path / "ws"
    ws.mkdir()
    ws.chmod(0o500)
    try:
        if os.access(ws, os.W_OK):
            pytest.skip("running as a user who can write anywhere (root)")
        result = run("tune", "--loop", "roll", "--process", QDRONE_ROLL, "--workspace", str(ws))
        assert result.returncode == 2
        assert "is not writable" in result.stderr
    finally:
        ws.chmod(0o700)


def test_non_finite_results_are_strict_json_and_saved(tmp_path):
    """No delay: no phase crossover, an infinite gain margin: the string "Infinity", not null.

    Strict JSON (no bare NaN or Infinity literal); NaN would be null, +-inf is a string.
    """
    process = "K=68,T_prop=0.064,T1=0.2494,tau=0"
    result = run("tune", "--loop", "roll", "--process", process, "--tradeoff", "1.5", "--json",
                 "--workspace", str(tmp_path))  # fmt: skip
    assert result.returncode == 0, result.stderr
    data = json.loads(result.stdout, parse_constant=lambda name: pytest.fail(f"bare {name}"))
    assert data["margins"]["gain_margin"] == "Infinity"
    assert data["margins"]["phase_crossover_rad_s"] is None  # NaN: no crossover frequency
    assert json.loads((tmp_path / "tuning" / "roll.json").read_text()) == data


def test_numpy_warnings_do_not_reach_the_user():
    result = run("margins", "--loop", "roll", "--process", QDRONE_ROLL, "--gains", "kp=1e-300,kd=0")
    assert "Warning" not in result.stderr
    assert result.stderr.count("error:") <= 1


def test_failed_write_keeps_the_previous_result(tmp_path):
    from dnnmrft_cli.workspace import write_json_atomic

    target = tmp_path / "tuning" / "roll.json"
    write_json_atomic(target, {"a": 1})
    with pytest.raises(TypeError):
        write_json_atomic(target, {"a": object()})
    assert json.loads(target.read_text()) == {"a": 1}
    assert [p.name for p in target.parent.iterdir()] == ["roll.json"]


def test_corrupt_workspace_file(tmp_path):
    (tmp_path / "identification").mkdir()
    (tmp_path / "identification" / "roll.json").write_text("{not json")
    result = run("tune", "--loop", "roll", "--workspace", str(tmp_path))
    assert result.returncode == 2
    assert result.stderr.count("error:") == 1
