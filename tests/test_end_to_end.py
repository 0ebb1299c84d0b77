"""What a new user does first, on every sample format: identify -> tune -> replay -> report.

The same simulated flights are bundled as a ROS1 bag, a ROS2 MCAP bag and a CSV file;
the chain must give the same numbers from each (the CSV keeps 4 decimals, the bags
float64, so the identified parameters agree to the CSV's rounding and the replayed
metrics closely), and the identified loops must be right: the gains ``dnnmrft tune``
gives each identified process are within ``J <= 1.05`` of the optimum on the true loop
(the simulated QDrone's hover linearisation as its flight controller flies it), the
target of ``docs/paper-comparison.md`` (measured there: worst 1.032, altitude).
"""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import pytest

from dnnmrft_cli.loops import LATERAL_LOOPS
from dnnmrft_cli.plant.cascade import LateralCascade
from dnnmrft_cli.plant.models import InnerProcess, LateralProcess
from dnnmrft_cli.sim.vehicle import PRESETS
from dnnmrft_cli.tuning.ise import gains_ise
from dnnmrft_cli.tuning.optimal import Constraints, tune_loop
from dnnmrft_cli.tuning.results import LATERAL_PM_FLOOR_DEG, tune
from dnnmrft_cli.workspace import Workspace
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


#: The target of docs/paper-comparison.md ("DNN-MRFT identification of the QDrone samples").
J_TARGET = 1.05
#: Each loop's true process, by loop name.
Truth = dict[str, InnerProcess | LateralProcess]


def _as_flown() -> Truth:
    """The sample vehicle's loops as its flight controller flies them: the truth.

    The QDrone preset's hover linearisation (what samples/make_samples.py flew) with each
    command's hold as half a controller period of delay: the inner rate's for roll and
    pitch, the outer rate's for altitude, the difference for x and y, whose inner loop
    already holds its half period (docs/paper-comparison.md, "What true means": within
    hundredths of a degree of the simulator's own small-signal response).
    """
    vehicle = PRESETS["qdrone"]
    linear = vehicle.linear_parameters()
    inner, outer = 0.5 / vehicle.inner_hz, 0.5 / vehicle.outer_hz
    lateral = outer - inner
    held = {"roll": inner, "pitch": inner, "altitude": outer, "x": lateral, "y": lateral}
    return {loop: replace(linear.loop(loop), tau=float(linear.loop(loop).tau) + extra)
            for loop, extra in held.items()}  # fmt: skip


def _joint_cost(loop: str, space: Workspace, truth: Truth) -> float:
    """``J`` of ``dnnmrft tune``'s gains for the identified ``loop`` on the true loop.

    Inner: the ISE of those gains on the true process over that of the true process's own
    optimum. x and y: on the true cascade closed by the inner PD tuned from the
    identification (what is flown), over the optimal outer PD for that same cascade.
    """
    process = space.identification(loop).process
    if loop not in LATERAL_LOOPS:
        true = truth[loop]
        assert isinstance(process, InnerProcess)
        assert isinstance(true, InnerProcess)
        return gains_ise(true, tune(loop, process).gains, "step") / gains_ise(
            true, tune(loop, true).gains, "step"
        )
    inner_loop = LATERAL_LOOPS[loop]
    inner = space.identification(inner_loop).process
    true_inner, true_outer = truth[inner_loop], truth[loop]
    assert isinstance(inner, InnerProcess)
    assert isinstance(process, LateralProcess)
    assert isinstance(true_inner, InnerProcess)
    assert isinstance(true_outer, LateralProcess)
    tuning = tune(loop, process, inner=inner)
    assert tuning.inner is not None
    flown = LateralCascade(true_inner, tuning.inner.gains, true_outer)
    best = tune_loop(flown, "pd", "step", Constraints((LATERAL_PM_FLOOR_DEG, 90.0)))
    return gains_ise(flown, tuning.gains, "step") / best.ise


@pytest.mark.slow
@pytest.mark.parametrize("fmt", list(FORMATS))
def test_every_format_identifies_loops_tuned_within_j_of_the_truth(chains, fmt):
    truth = _as_flown()
    space = Workspace(chains[fmt])
    costs = {loop: _joint_cost(loop, space, truth) for loop in truth}
    assert all(j <= J_TARGET for j in costs.values()), costs
