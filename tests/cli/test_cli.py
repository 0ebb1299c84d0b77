"""The command line as a user runs it: real subprocesses, exit codes, stderr, files."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time

import pytest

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


def test_help_is_fast_and_imports_nothing_heavy():
    code = (
        "import sys, time; t = time.perf_counter(); import dnnmrft_cli.cli.app as a; "
        "print(time.perf_counter() - t); print(sorted(m for m in ('numpy', 'scipy', 'control', 'torch') if m in sys.modules))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    ).stdout.split("\n")
    assert out[1] == "[]"
    start = time.perf_counter()
    assert run("--help").returncode == 0
    assert time.perf_counter() - start < 5  # generous: a cold interpreter on a loaded CI box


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
    assert data["schema"] == "dnnmrft.tuning/1"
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
    from dnnmrft_cli.plant.models import InnerProcess, LateralProcess
    from dnnmrft_cli.workspace import Workspace

    ws = Workspace(tmp_path / "ws")
    ws.write_identification("roll", {"process": InnerProcess.from_spec(QDRONE_ROLL).to_dict()})
    ws.write_identification("y", {"process": LateralProcess.from_spec(QDRONE_Y).to_dict()})
    result = run("tune", "--loop", "y", "--json", env={"DNNMRFT_WORKSPACE": str(ws.root)})
    assert result.returncode == 0, result.stderr
    assert json.loads(result.stdout)["margins"]["gain_margin"] == pytest.approx(1.30, abs=0.03)
    assert (ws.root / "tuning" / "y.json").is_file()


def test_table_output(tmp_path):
    result = run("tune", "--loop", "roll", "--process", QDRONE_ROLL, "--workspace", str(tmp_path))
    assert result.returncode == 0
    assert "gain margin" in result.stdout
    assert "phase margin" in result.stdout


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
    assert data["schema"] == "dnnmrft.margins/1"
    assert data["margins"]["gain_margin"] == pytest.approx(1.12, abs=0.02)
    assert data["margins"]["phase_margin_deg"] == pytest.approx(3.45, abs=0.5)
    assert "near instability" in result.stderr


@pytest.mark.parametrize(
    "args",
    [
        ["tune", "--loop", "roll", "--process", "K=68,T_prop=0.064"],
        ["tune", "--loop", "roll", "--process", "K=68,T_prop=-0.064,T1=0.25,tau=0.001"],
        ["tune", "--loop", "roll", "--process", "K=68;T_prop=0.064"],
        ["tune", "--loop", "wobble", "--process", QDRONE_ROLL],
        ["tune", "--loop", "roll", "--process", QDRONE_ROLL, "--gm", "0.8"],
        ["tune", "--loop", "roll", "--process", QDRONE_ROLL, "--pm", "120"],
        ["tune", "--loop", "roll", "--process", QDRONE_ROLL, "--pm", "88", "--gm", "19"],
        ["tune", "--loop", "roll", "--process", QDRONE_ROLL, "--structure", "pd-pid"],
        ["tune", "--loop", "y", "--process", QDRONE_Y],
        ["tune", "--loop", "roll", "--inner", QDRONE_ROLL, "--process", QDRONE_ROLL],
        ["tune", "--loop", "roll"],
        ["tune", "--process", QDRONE_ROLL],
        ["tune", "--loop", "roll", "--process", QDRONE_ROLL, "--gm", "abc"],
        ["tune", "--loop", "roll", "--process", QDRONE_ROLL, "--tradeoff", "0.5"],
        ["margins", "--loop", "roll", "--process", QDRONE_ROLL, "--gains", "kp=-1,kd=0.01"],
        ["margins", "--loop", "roll", "--process", QDRONE_ROLL, "--gains", "kp=1", "--warn-gm", "nan"],
        ["margins", "--loop", "roll", "--process", QDRONE_ROLL, "--gains", "kp=1", "--warn-pm", "-5"],
        ["margins", "--loop", "roll", "--process", QDRONE_ROLL, "--gains", "kp=30,kd=0.1"],
        ["margins", "--loop", "roll", "--process", QDRONE_ROLL, "--gains", "kd=0.1"],
        [
            "margins",
            "--loop",
            "y",
            "--process",
            QDRONE_Y,
            "--inner",
            QDRONE_ROLL,
            "--gains",
            "kp=1",
        ],
    ],
)
def test_bad_input_is_one_line_and_exit_2(args, tmp_path):
    result = run(*args, "--workspace", str(tmp_path / "empty"))
    assert result.returncode == 2, result.stdout
    errors = [line for line in result.stderr.splitlines() if line.startswith("error:")]
    assert len(errors) == 1, result.stderr
    assert "Traceback" not in result.stderr


def test_non_finite_results_are_null_in_json_and_saved(tmp_path):
    """No delay: no phase crossover, an infinite gain margin; JSON says null, not Infinity."""
    process = "K=68,T_prop=0.064,T1=0.2494,tau=0"
    result = run("tune", "--loop", "roll", "--process", process, "--tradeoff", "1.5", "--json",
                 "--workspace", str(tmp_path))  # fmt: skip
    assert result.returncode == 0, result.stderr
    assert "Infinity" not in result.stdout
    assert "NaN" not in result.stdout
    data = json.loads(result.stdout)
    assert data["margins"]["gain_margin"] is None
    assert json.loads((tmp_path / "tuning" / "roll.json").read_text()) == data


def test_numpy_warnings_do_not_reach_the_user():
    result = run("margins", "--loop", "roll", "--process", QDRONE_ROLL, "--gains", "kp=0,kd=0")
    assert "Warning" not in result.stderr
    assert result.stderr.count("error:") <= 1


def test_failed_write_keeps_the_previous_result(tmp_path):
    from dnnmrft_cli.workspace import write_json_atomic

    target = tmp_path / "tuning" / "roll.json"
    write_json_atomic(target, {"a": 1})
    with pytest.raises(ValueError):
        write_json_atomic(target, {"a": float("nan")})
    assert json.loads(target.read_text()) == {"a": 1}
    assert [p.name for p in target.parent.iterdir()] == ["roll.json"]


def test_corrupt_workspace_file(tmp_path):
    (tmp_path / "identification").mkdir()
    (tmp_path / "identification" / "roll.json").write_text("{not json")
    result = run("tune", "--loop", "roll", "--workspace", str(tmp_path))
    assert result.returncode == 2
    assert result.stderr.count("error:") == 1
