"""``dnnmrft plan``: the table, the JSON, and one line with its exit code for bad input."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from dnnmrft_cli.identification.identify_log import IDENTIFICATION_SCHEMA
from tests.cli.test_cli import run_in_process
from tests.identification.test_plan import QDRONE_ROLL, write_tables


def _identified_roll(ws: Path, **extra) -> None:
    folder = ws / "identification"
    folder.mkdir(parents=True)
    data = {"schema": IDENTIFICATION_SCHEMA, "loop": "roll", "process": QDRONE_ROLL, **extra}
    (folder / "roll.json").write_text(json.dumps(data))


def test_json_plans_every_loop_it_can(tmp_path):
    models = write_tables(tmp_path / "models", lateral={2: -0.65})
    _identified_roll(tmp_path / "ws", class_id=2)
    result = run_in_process(
        "plan", "--workspace", tmp_path / "ws", "--models", models, "--json", "--log-rate", "1000"
    )
    assert result.returncode == 0, result.stderr
    data = json.loads(result.stdout)
    assert data["schema"] == "dnnmrft.plan/1"
    assert [p["loop"] for p in data["loops"]] == ["roll", "pitch", "yaw", "altitude", "y"]
    y = data["loops"][-1]
    assert y["beta"] == -0.65
    assert y["confirm_s"] == pytest.approx(0.01)  # the lateral table's law: 10 samples at 1 kHz
    assert y["confirm_log_samples"] == pytest.approx(10)
    assert result.stderr.startswith(
        "note: x left out: the x beta depends on the class of the pitch"
    )


def test_table_with_parameter_lines(tmp_path):
    result = run_in_process(
        "plan", "--loop", "roll,altitude", "--workspace", tmp_path, "--models", tmp_path / "none"
    )
    assert result.returncode == 0, result.stderr
    out = " ".join(result.stdout.split())  # the console wraps long lines
    assert "dnnmrft plan" in out
    assert "5 @ 500 Hz" in out
    assert "10 @ 250 Hz" in out
    assert "param set MRFT_ROLL_BETA -0.73" in out
    assert "MRFT_POSZ_CONF,10" in out
    assert "not stock parameters" in out
    assert "yaw" not in out.split("PX4-style")[0]


@pytest.mark.parametrize(
    ("args", "code", "message"),
    [
        (["--loop", "x"], 4, "no identification of the pitch loop: identify it first"),
        (["--loop", "sideways"], 2, "unknown loop 'sideways'"),
        (["--loop", ","], 2, "--loop takes all or loop names"),
        (["--amplitude", "0"], 2, "target amplitude of the roll loop must lie in (0, 0.349] rad"),
        (["--amplitude", "abc"], 2, "Invalid value for '--amplitude'"),
        (["--log-rate", "-5"], 2, "the log rate must lie in [10, 100000] Hz, got -5"),
        (["--rate", "1e9"], 2, "the controller rate must lie in [10, 100000] Hz"),
    ],
)
def test_bad_input_is_one_line_with_its_exit_code(tmp_path, args, code, message):
    result = run_in_process("plan", "--workspace", tmp_path, *args)
    assert result.returncode == code
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith("error: ")
    assert message in lines[0]


def test_a_missing_inner_loop_exits_4_and_a_missing_table_5(tmp_path):
    # With the installed tables an inner identification without a class_id stands for
    # its lowest-cost class; without any inner identification the lateral beta is unknown.
    (tmp_path / "a").mkdir()
    result = run_in_process("plan", "--loop", "y", "--workspace", tmp_path / "a")
    assert result.returncode == 4
    assert "holds no identification of the roll loop" in result.stderr
    assert "('dnnmrft identify LOG' stores it)" in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1
    _identified_roll(tmp_path / "b", class_id=0)
    result = run_in_process(
        "plan", "--loop", "y", "--workspace", tmp_path / "b", "--models", tmp_path / "none"
    )
    assert result.returncode == 5
    assert len(result.stderr.strip().splitlines()) == 1
    assert "lateral class table" in result.stderr
    assert "is not installed" in result.stderr


def test_help_lists_plan():
    result = run_in_process("--help")
    assert result.returncode == 0
    assert "plan" in result.stdout
