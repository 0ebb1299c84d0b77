"""``dnnmrft identify`` and ``dnnmrft train --quick``: from a log to the workspace.

The pipeline tests run on models trained here by ``train --quick`` (the CI check that
training works from scratch); the accuracy of the shipped models is tested in
``tests/identification/test_pipeline.py``.
"""

from __future__ import annotations

import hashlib
import json
import shutil
from pathlib import Path

import pytest

from dnnmrft_cli.identification.identify_log import IDENTIFICATION_SCHEMA, IDENTIFY_SCHEMA
from dnnmrft_cli.tuning.results import Tuning
from tests.cli.test_cli import run_in_process

SAMPLES = Path(__file__).resolve().parents[2] / "samples" / "flights"
MRFT_BAG = SAMPLES / "qdrone_mrft.bag"
FIGURE8_CSV = SAMPLES / "qdrone_figure8.csv"


@pytest.fixture(scope="session")
def quick_models(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("models")
    result = run_in_process("train", "--quick", "--output", folder, "--json")
    assert result.returncode == 0, result.stderr
    run = json.loads(result.stdout)
    assert run["schema"] == "dnnmrft.train/1"
    assert run["plan"]["quick"] is True
    for name in ("inner.safetensors", "lateral.safetensors", "inner_classes.json",
                 "lateral_classes.json", "card.md", "manifest.json"):  # fmt: skip
        assert (folder / name).is_file(), name
    return folder


def test_a_log_without_mrft_says_which_loops_were_searched(tmp_path):
    result = run_in_process("identify", FIGURE8_CSV, "--workspace", tmp_path / "ws")
    assert result.returncode == 3
    assert result.stderr.startswith(f"error: no MRFT segment in {FIGURE8_CSV} (loops searched: ")
    assert len(result.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "ws").exists()


def test_missing_models_exit_5(tmp_path):
    result = run_in_process("identify", MRFT_BAG, "--models", tmp_path, "--workspace", tmp_path / "ws")
    assert result.returncode == 5
    assert len(result.stderr.strip().splitlines()) == 1
    assert "manifest" in result.stderr


@pytest.mark.slow
def test_tampered_model_is_refused(tmp_path, quick_models):
    copy = tmp_path / "models"
    shutil.copytree(quick_models, copy)
    data = bytearray((copy / "inner.safetensors").read_bytes())
    data[-1] ^= 0x01
    (copy / "inner.safetensors").write_bytes(bytes(data))
    result = run_in_process("identify", MRFT_BAG, "--models", copy, "--workspace", tmp_path / "ws")
    assert result.returncode == 5
    assert "inner.safetensors" in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "ws").exists()


@pytest.mark.slow
def test_identify_json_workspace_and_tune(tmp_path, quick_models):
    ws = tmp_path / "ws"
    result = run_in_process(
        "identify", MRFT_BAG, "--models", quick_models, "--workspace", ws, "--json"
    )
    assert result.returncode == 0, result.stderr
    data = json.loads(result.stdout)
    assert data["schema"] == IDENTIFY_SCHEMA
    assert data["log"] == {
        "path": str(MRFT_BAG),
        "sha256": hashlib.sha256(MRFT_BAG.read_bytes()).hexdigest(),
    }
    loops = [entry["loop"] for entry in data["loops"]]
    assert loops == ["roll", "pitch", "altitude", "x", "y"]  # inner loops first
    for entry in data["loops"]:
        kind = "lateral" if entry["loop"] in ("x", "y") else "soiptd"
        assert entry["process"]["kind"] == kind
        assert entry["process"]["K"] > 0
        assert 0 < entry["confidence"] <= 1
        assert 1 <= len(entry["alternatives"]) <= 3
        assert entry["alternatives"][0]["class_id"] == entry["class_id"]
        assert entry["tuning"]["schema"] == Tuning.SCHEMA
        assert entry["mrft"]["loop"] == entry["loop"]
        assert isinstance(entry["in_domain"], bool)
    assert data["loops"][3]["inner_loop"] == "pitch"
    assert data["loops"][3]["inner_source"] == "log"
    stored = json.loads((ws / "identification" / "roll.json").read_text())
    assert stored["schema"] == IDENTIFICATION_SCHEMA
    assert stored["process"] == data["loops"][0]["process"]
    # tune with no loop re-tunes every identified loop from the workspace: --nominal on
    # the point model, as identify's own tuning (the same controller, the same bounds);
    # by default over the test's models, which costs ISE and keeps the floor there.
    nominal = run_in_process("tune", "--workspace", ws, "--json", "--nominal", "--no-save")
    assert nominal.returncode == 0, nominal.stderr
    first = json.loads(nominal.stdout)["loops"][0]
    assert first["gains"] == data["loops"][0]["tuning"]["gains"]
    assert first["controller"] == data["loops"][0]["tuning"]["controller"]
    assert first["bounds"] == data["loops"][0]["tuning"]["bounds"]
    tuned = run_in_process("tune", "--workspace", ws, "--json")
    assert tuned.returncode == 0, tuned.stderr
    robust = json.loads(tuned.stdout)["loops"][0]
    assert robust["robustness"]["confidence"] == 0.99
    assert robust["robustness"]["met"]
    assert robust["robustness"]["phase_margin_deg"] >= 20.0 - 0.05

    # A lateral loop alone takes its inner loop from the workspace.
    alone = run_in_process(
        "identify", MRFT_BAG, "--loop", "y", "--models", quick_models, "--workspace", ws,
        "--json",
    )  # fmt: skip
    assert alone.returncode == 0, alone.stderr
    y = json.loads(alone.stdout)["loops"]
    assert [e["loop"] for e in y] == ["y"]
    assert y[0]["inner_source"] == "workspace"

    # A failed run leaves every result as it was.
    before = {p.name: p.read_bytes() for p in (ws / "identification").iterdir()}
    failed = run_in_process("identify", FIGURE8_CSV, "--models", quick_models, "--workspace", ws)
    assert failed.returncode == 3
    assert {p.name: p.read_bytes() for p in (ws / "identification").iterdir()} == before


@pytest.mark.slow
def test_lateral_without_inner_identification_exits_4(tmp_path, quick_models):
    result = run_in_process(
        "identify", MRFT_BAG, "--loop", "x", "--models", quick_models, "--workspace",
        tmp_path / "ws",
    )  # fmt: skip
    assert result.returncode == 4
    assert result.stderr.startswith("error: the x loop acts through pitch, which is neither")
    assert len(result.stderr.strip().splitlines()) == 1


def test_unknown_loop_and_train_domain_are_usage_errors(tmp_path):
    result = run_in_process("identify", MRFT_BAG, "--loop", "roll,wobble", "--workspace", tmp_path)
    assert result.returncode == 2
    assert "unknown loop 'wobble'" in result.stderr
    result = run_in_process("train", "--loop", "yaw", "--output", tmp_path / "m")
    assert result.returncode == 2
    assert "all, inner or lateral" in result.stderr
