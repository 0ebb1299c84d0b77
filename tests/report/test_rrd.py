"""``dnnmrft report rrd``: a rerun recording of the workspace's results.

Checked with rerun itself: ``rerun rrd verify`` loads the file, and rerun's own RRD
reader gives back every logged channel sample for sample (the log's times to the
nanosecond, its values exactly), the replayed series of ``replay.json``, one MRFT text
entry at each segment's start and end, and the default blueprint.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tests.cli.test_cli import run_in_process

SAMPLES = Path(__file__).resolve().parents[2] / "samples" / "flights"

try:
    import rerun as rr
except ImportError:  # the ``rerun`` extra is not installed
    rr = None
    if os.environ.get("CI", "").strip().lower() == "true":
        pytest.fail("rerun-sdk is missing; CI installs the rerun extra", pytrace=False)
pytestmark = pytest.mark.skipif(rr is None, reason="rerun-sdk (the rerun extra) is not installed")


def _rerun_cli() -> str:
    beside = Path(sys.executable).parent / "rerun"
    return str(beside) if beside.exists() else (shutil.which("rerun") or "rerun")


@pytest.fixture(scope="module")
def recording(filled, tmp_path_factory) -> tuple[Path, dict]:
    out = tmp_path_factory.mktemp("rrd") / "flight.rrd"
    result = run_in_process("report", "rrd", "-o", out, "--workspace", filled, "--json")
    assert result.returncode == 0, result.stderr
    return out, json.loads(result.stdout)


def _columns(path: Path) -> dict[str, list]:
    """Entity path -> its non-static chunks' record batches, from rerun's reader."""
    reader = rr.chunk.RrdReader(path)
    out: dict[str, list] = {}
    for chunk in reader.stream():
        if not chunk.is_static:
            out.setdefault(chunk.entity_path, []).append(chunk.to_record_batch())
    return out


def _series(batches: list, component: str) -> tuple[np.ndarray, list]:
    times, values = [], []
    for b in batches:
        names = b.schema.names
        times.append(b.column(names.index("time")).cast("int64").to_numpy())
        values += b.column(names.index(component)).to_pylist()
    return np.concatenate(times), values


def test_rerun_verifies_the_recording(recording, tmp_path):
    out, summary = recording
    assert summary["schema"] == "dnnmrft.rrd/1"
    assert summary["bytes"] == out.stat().st_size
    assert summary["rerun_version"] == rr.__version__
    done = subprocess.run(
        [_rerun_cli(), "rrd", "verify", str(out)],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
        env={**os.environ, "HOME": str(tmp_path)},  # its first-run notice goes there
    )
    assert done.returncode == 0, done.stderr
    assert "verified without error" in done.stdout + done.stderr


def test_every_loop_channel_comes_back_sample_for_sample(recording, filled):
    from dnnmrft_cli.mrft.inspection import inspect_log

    out, summary = recording
    columns = _columns(out)
    log = inspect_log(SAMPLES / "qdrone_mrft.bag")
    root = "/qdrone_mrft.bag"
    checked = 0
    for channel, place in (("roll", "loops/roll"), ("u_roll", "loops/roll/command"),
                           ("z_ref", "loops/altitude"), ("a_x", "loops/x/command"),
                           ("a_z", "other")):  # fmt: skip
        found = next(c for c in log.channels if c.name == channel)
        entity = f"{root}/{place}/{channel}"
        assert entity in summary["entities"]
        t_ns, values = _series(columns[entity], "Scalars:scalars")
        np.testing.assert_array_equal(t_ns, np.round(np.asarray(found.t) * 1e9).astype(np.int64))
        np.testing.assert_array_equal(np.concatenate(values), np.asarray(found.values))
        checked += 1
    assert checked == 5


def test_the_replay_and_the_mrft_segments_are_in_it(recording, filled):
    from dnnmrft_cli.mrft.inspection import inspect_log

    out, summary = recording
    columns = _columns(out)
    stored = json.loads((filled / "replay.json").read_text())["series"]
    root = "/qdrone_figure8.bag"
    simulated = np.array(stored["simulated"], dtype=float)  # null (no sample) -> NaN
    flown = np.all(np.isfinite(simulated), axis=1)
    assert flown.sum() > 1000
    t_ns, x = _series(columns[f"{root}/loops/x/replay"], "Scalars:scalars")
    np.testing.assert_array_equal(t_ns, np.round(np.asarray(stored["t"])[flown] * 1e9))
    # float64 from replay.json to rerun's scalars and back: an exact copy.
    np.testing.assert_array_equal(np.concatenate(x), simulated[flown, 0])
    _, points = _series(columns[f"{root}/world/vehicle/replay"], "Points3D:positions")
    np.testing.assert_allclose(np.asarray(points)[:, 0, :], simulated[flown], rtol=0, atol=1e-6)

    segments = inspect_log(SAMPLES / "qdrone_mrft.bag").segments
    assert summary["segments"] == len(segments) > 0
    t_ns, entries = _series(columns["/qdrone_mrft.bag/mrft"], "TextLog:text")
    texts = [text for (text,) in entries]
    assert len(texts) == 2 * len(segments)
    starts = sorted(round(s.t_start * 1e9) for s in segments)
    assert sorted(t for t, text in zip(t_ns, texts, strict=True) if "starts" in text) == starts
    for seg in segments:
        assert f"/qdrone_mrft.bag/loops/{seg.loop}/mrft" in summary["entities"]
    for loop in ("roll", "pitch", "altitude", "x", "y"):  # the identified loops' model cycles
        assert f"/qdrone_mrft.bag/loops/{loop}/model" in summary["entities"]


def test_the_recording_carries_a_blueprint(recording):
    out, _ = recording
    reader = rr.chunk.RrdReader(out)
    assert len(reader.recordings()) == 1
    blueprints = reader.blueprints()
    assert len(blueprints) == 1
    views = {c.entity_path for c in reader.stream(store=blueprints[0])}
    assert any(p.startswith("/view/") for p in views)
    assert any(p.startswith("/container/") for p in views)


def test_odd_log_names_are_escaped(tmp_path):
    log = tmp_path / "a b <x>.csv"
    rows = ["t,x,y,z,x_ref,y_ref,z_ref"]
    rows += [f"{0.01 * i:.2f},{0.001 * i:.4f},0,1,{0.001 * i:.4f},0,1" for i in range(400)]
    log.write_text("\n".join(rows) + "\n")
    space = tmp_path / "ws"
    assert run_in_process("replay", log, "--vehicle", "qdrone", "--workspace", space).returncode == 0
    out = tmp_path / "f.rrd"
    result = run_in_process("report", "rrd", "-o", out, "--workspace", space, "--json")
    assert result.returncode == 0, result.stderr
    root = "/" + rr.escape_entity_path_part("a b <x>.csv")
    entities = json.loads(result.stdout)["entities"]
    assert f"{root}/world/replay" in entities
    assert set(_columns(out)) >= {f"{root}/loops/x/x", f"{root}/loops/x/replay"}


def test_results_that_name_no_log_have_nothing_to_record(tmp_path):
    samples = Path(__file__).resolve().parents[2] / "samples" / "qdrone"  # entered by hand
    result = run_in_process("report", "rrd", "-o", tmp_path / "f.rrd", "--workspace", samples)
    assert result.returncode == 4
    assert "name no log" in result.stderr
    assert not (tmp_path / "f.rrd").exists()


def test_without_rerun_it_says_which_extra_to_install(filled, tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "rerun", None)  # import rerun raises ImportError
    result = run_in_process("report", "rrd", "-o", tmp_path / "f.rrd", "--workspace", filled)
    assert result.returncode == 2
    assert "pip install 'dnnmrft[rerun]'" in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "f.rrd").exists()
