"""What a new user does first, on every sample format: identify -> tune -> replay -> report.

The same simulated flights are bundled as a ROS1 bag, a ROS2 MCAP bag and a CSV file;
the chain must give the same numbers from each (the CSV keeps 4 decimals, the bags
float64, so the identified parameters agree to the CSV's rounding and the replayed
metrics closely).
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tests.cli.test_cli import run_in_process

SAMPLES = Path(__file__).resolve().parent.parent / "samples" / "flights"
FORMATS = {
    "ros1": (SAMPLES / "qdrone_mrft.bag", SAMPLES / "qdrone_figure8.bag"),
    "ros2-mcap": (SAMPLES / "qdrone_mrft", SAMPLES / "qdrone_figure8"),
    "csv": (SAMPLES / "qdrone_mrft.csv", SAMPLES / "qdrone_figure8.csv"),
}


@pytest.fixture(scope="module")
def chains(tmp_path_factory) -> dict[str, Path]:
    out = {}
    for name, (mrft, figure8) in FORMATS.items():
        space = tmp_path_factory.mktemp(name)
        for args in (
            ("identify", mrft),
            ("tune", "--gm", "1.5"),
            ("replay", figure8, "--structure", "pd-pd"),
            ("report", "html", "-o", space / "report.html"),
        ):
            result = run_in_process(*args, "--workspace", space)
            assert result.returncode == 0, (name, args, result.stderr)
        out[name] = space
    return out


def _read(space: Path, name: str) -> dict:
    return json.loads((space / name).read_text())


@pytest.mark.slow
def test_every_format_identifies_the_same_loops(chains):
    base = chains["ros1"]
    loops = sorted(p.name for p in (base / "identification").glob("*.json"))
    assert loops == ["altitude.json", "pitch.json", "roll.json", "x.json", "y.json"]
    for space in chains.values():
        for loop in loops:
            mine = _read(space, f"identification/{loop}")["process"]
            ref = _read(base, f"identification/{loop}")["process"]
            for key, value in ref.items():
                if key != "kind":
                    assert mine[key] == pytest.approx(value, rel=2e-3), (space, loop, key)


@pytest.mark.slow
def test_every_format_replays_and_reports_the_same_flight(chains):
    base = _read(chains["ros1"], "replay.json")
    for space in chains.values():
        replay = _read(space, "replay.json")
        assert replay["measured"]["rmse_plane"] == pytest.approx(base["measured"]["rmse_plane"], rel=1e-3)
        (what,) = replay["what_ifs"]
        assert what["status"] == base["what_ifs"][0]["status"]
        if what["metrics"] is not None:
            assert what["metrics"]["rmse_plane"] == pytest.approx(
                base["what_ifs"][0]["metrics"]["rmse_plane"], rel=0.02
            )
        page = (space / "report.html").read_text(encoding="utf-8")
        assert "<h2>Replay</h2>" in page
        assert "<h2>Loop y</h2>" in page
