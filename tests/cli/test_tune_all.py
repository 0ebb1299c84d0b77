"""``dnnmrft tune`` without ``--loop``: every loop identified in the workspace."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from dnnmrft_cli.identification.identify_log import IDENTIFICATION_SCHEMA
from dnnmrft_cli.tuning.results import WorkspaceTuning
from tests.cli.test_cli import run_in_process

SAMPLES = Path(__file__).resolve().parents[2] / "samples" / "qdrone"
PITCH = {"kind": "soiptd", "K": 60.0, "T_prop": 0.05, "T1": 0.3, "tau": 0.002}
X = {"kind": "lateral", "K": 1.3, "T2": 0.9, "tau": 0.01}


def _identify(ws: Path, loop: str, process: dict) -> None:
    folder = ws / "identification"
    folder.mkdir(parents=True, exist_ok=True)
    data = {"schema": IDENTIFICATION_SCHEMA, "loop": loop, "process": process}
    (folder / f"{loop}.json").write_text(json.dumps(data))


def _sample_workspace(tmp_path: Path) -> Path:
    ws = tmp_path / "ws"
    shutil.copytree(SAMPLES, ws)
    _identify(ws, "pitch", PITCH)
    _identify(ws, "x", X)
    return ws


@pytest.mark.slow
def test_every_file_equals_tune_of_that_loop(tmp_path):
    """tuning/<loop>.json of the whole-workspace run == ``tune --loop <loop> --json``."""
    ws = _sample_workspace(tmp_path)
    result = run_in_process("tune", "--workspace", ws, "--gm", "1.5", "--pm", "30")
    assert result.returncode == 0, result.stderr
    assert sorted(p.name for p in (ws / "tuning").iterdir()) == [
        "pitch.json", "roll.json", "x.json", "y.json",
    ]  # fmt: skip
    for loop in ("roll", "pitch", "x", "y"):
        saved = json.loads((ws / "tuning" / f"{loop}.json").read_text())
        alone = run_in_process(
            "tune", "--loop", loop, "--workspace", ws, "--gm", "1.5", "--pm", "30", "--json",
            "--no-save",
        )  # fmt: skip
        assert alone.returncode == 0, alone.stderr
        assert saved == json.loads(alone.stdout), loop
        assert f"saved: {ws / 'tuning' / f'{loop}.json'}" in result.stdout.replace("\n", "")


def test_json_is_one_tunings_object_in_loop_order(tmp_path):
    ws = _sample_workspace(tmp_path)
    result = run_in_process("tune", "--workspace", ws, "--json", "--no-save")
    assert result.returncode == 0, result.stderr
    data = json.loads(result.stdout)
    assert data["schema"] == WorkspaceTuning.SCHEMA
    assert [t["loop"] for t in data["loops"]] == ["roll", "pitch", "x", "y"]
    assert [t["structure"] for t in data["loops"]] == ["pd", "pd", "pd-pd", "pd-pd"]
    assert not (ws / "tuning").exists()


def test_structure_reaches_the_cascades(tmp_path):
    ws = _sample_workspace(tmp_path)
    result = run_in_process("tune", "--workspace", ws, "--structure", "pd-pid", "--json")
    assert result.returncode == 0, result.stderr
    data = json.loads(result.stdout)
    assert [t["structure"] for t in data["loops"]] == ["pd", "pd", "pd-pid", "pd-pid"]


def test_an_empty_workspace_exits_4_with_one_line(tmp_path):
    result = run_in_process("tune", "--workspace", tmp_path / "nothing")
    assert result.returncode == 4
    assert result.stdout == ""
    lines = result.stderr.splitlines()
    assert len(lines) == 1
    assert lines[0].startswith("error: nothing to tune: no loop is identified in")


def test_a_failed_run_writes_nothing(tmp_path):
    """roll tunes, x cannot (no pitch identified): no tuning file is written at all."""
    ws = tmp_path / "ws"
    shutil.copytree(SAMPLES, ws)
    _identify(ws, "x", X)
    result = run_in_process("tune", "--workspace", ws)
    assert result.returncode == 4
    assert result.stderr.strip() == (
        f"error: the x loop acts through the pitch loop: no identification of the pitch "
        f"loop in {ws}/"
    )
    assert not (ws / "tuning").exists()


def test_one_loop_options_need_a_loop(tmp_path):
    for option, value in (("--process", "K=1,T2=1,tau=0"), ("--inner", "K=1"), ("--tradeoff", "2")):
        result = run_in_process("tune", "--workspace", tmp_path, option, value)
        assert result.returncode == 2
        assert result.stderr.strip() == f"error: {option} applies to one loop: give it with --loop"
