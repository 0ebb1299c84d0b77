"""tune_workspace: every identified loop of a workspace, each as ``tune`` gives it alone."""

from __future__ import annotations

import json

import pytest

from dnnmrft_cli.errors import MissingResultError, ResultFormatError, SpecError
from dnnmrft_cli.identification.identify_log import IdentificationRecord
from dnnmrft_cli.plant.models import InnerProcess, LateralProcess
from dnnmrft_cli.tuning.results import Tuning, WorkspaceTuning, tune
from dnnmrft_cli.workflows.tune import tune as tune_loop_of
from dnnmrft_cli.workflows.tune import tune_workspace
from dnnmrft_cli.workspace import Workspace

ROLL = InnerProcess(K=68.0, T_prop=0.064, T1=0.2494, tau=0.0009)
PITCH = InnerProcess(K=60.0, T_prop=0.05, T1=0.3, tau=0.002)
ALTITUDE = InnerProcess(K=21.4, T_prop=0.064, T1=1.149, tau=0.0014)
Y = LateralProcess(K=1.1516, T2=1.1629, tau=0.0005)
X = LateralProcess(K=1.3, T2=0.9, tau=0.01)
PROCESSES = {"y": Y, "altitude": ALTITUDE, "x": X, "roll": ROLL, "pitch": PITCH}
INNER = {"x": PITCH, "y": ROLL}


def _workspace(tmp_path, processes):
    ws = Workspace(tmp_path / "ws")
    for loop, process in processes.items():  # written in no particular order
        ws.write_identification(IdentificationRecord(loop, process))
    return ws


@pytest.fixture(scope="module")
def five_loops(tmp_path_factory):
    ws = _workspace(tmp_path_factory.mktemp("five"), PROCESSES)
    return ws, tune_workspace(ws, gm=1.5)


def test_inner_loops_come_first_in_the_loop_table_order(five_loops):
    _, result = five_loops
    assert [t.loop for t in result.loops] == ["roll", "pitch", "altitude", "x", "y"]


def test_each_loop_is_what_tune_gives_it_alone(five_loops):
    """The independent check: the same loop through the one-loop call, compared whole."""
    ws, result = five_loops
    for tuning in result.loops:
        alone = tune(tuning.loop, PROCESSES[tuning.loop], inner=INNER.get(tuning.loop), gm=1.5)
        assert {**tuning.to_dict(), "notes": []} == alone.to_dict()
        # the one-loop workflow on the same workspace says the same of the controller
        assert tuning.to_dict() == tune_loop_of(tuning.loop, gm=1.5, workspace=ws).to_dict()


def test_gm_constrains_inner_loops_alone_and_the_outer_loop_of_each_cascade(five_loops):
    _, result = five_loops
    for tuning in result.loops:
        assert tuning.margins.gain_margin >= 1.5 - 1e-3, tuning.loop
    # The inner loop of a cascade keeps the cascade's own inner tuning (no gm there):
    cascade_inner = next(t for t in result.loops if t.loop == "y").inner
    assert cascade_inner is not None
    assert cascade_inner.to_dict() == tune("y", Y, inner=ROLL).inner.to_dict()  # type: ignore[union-attr]


def test_result_json_holds_every_tuning(five_loops):
    ws, result = five_loops
    data = json.loads(result.to_json())
    assert data["schema"] == WorkspaceTuning.SCHEMA
    assert data["workspace"] == str(ws.root)
    assert [d["schema"] for d in data["loops"]] == [Tuning.SCHEMA] * 5
    assert [d["loop"] for d in data["loops"]] == ["roll", "pitch", "altitude", "x", "y"]


def test_nothing_is_written_by_the_library_call(five_loops):
    ws, _ = five_loops
    assert not (ws.root / "tuning").exists()


def test_write_stores_each_tuning_as_it_reads_back(tmp_path):
    ws = _workspace(tmp_path, {"roll": ROLL, "y": Y})
    result = tune_workspace(ws, gm=1.5, write=True)
    for tuning in result.loops:
        assert ws.tuning(tuning.loop) == tuning


def test_structure_applies_to_the_cascades(tmp_path):
    ws = _workspace(tmp_path, {"roll": ROLL, "y": Y})
    result = tune_workspace(ws, structure="pd-pid")
    assert [t.structure for t in result.loops] == ["pd", "pd-pid"]
    assert result.loops[1].gains.ki > 0
    assert [t.structure for t in tune_workspace(ws, structure="pd").loops[:1]] == ["pd"]
    with pytest.raises(SpecError, match="pd-pd or pd-pid"):
        tune_workspace(ws, structure="pid")


def test_an_empty_workspace_is_missing_results(tmp_path):
    """No folder at all, or an identification folder without a loop's file."""
    empty = Workspace(tmp_path / "empty")
    (empty.root / "identification").mkdir(parents=True)
    (empty.root / "identification" / "notes.json").write_text("{}")
    for ws in (Workspace(tmp_path / "none"), empty):
        with pytest.raises(MissingResultError, match="nothing to tune: no loop is identified"):
            tune_workspace(ws)


def test_a_lateral_loop_needs_its_inner_identification(tmp_path):
    ws = _workspace(tmp_path, {"roll": ROLL, "x": X})
    with pytest.raises(MissingResultError, match="x loop acts through the pitch loop: no iden"):
        tune_workspace(ws)


def test_files_that_name_no_loop_are_left_out_with_a_note(tmp_path):
    ws = _workspace(tmp_path, {"roll": ROLL})
    folder = ws.root / "identification"
    (folder / "notes.json").write_text("{}")
    (folder / "z.json").write_text("{}")  # an alias, never a file the workspace writes
    (folder / "readme.txt").write_text("")
    loops, notes = ws.identified_loops()
    assert loops == ["roll"]
    assert len(notes) == 2
    assert all("does not name a loop" in n for n in notes)
    assert [t.loop for t in tune_workspace(ws).loops] == ["roll"]


def test_a_process_of_the_wrong_kind_names_its_file(tmp_path):
    ws = _workspace(tmp_path, {"roll": ROLL})
    path = ws.identification_path("y")
    path.write_text(json.dumps({**IdentificationRecord("roll", ROLL).to_dict(), "loop": "y"}))
    with pytest.raises(ResultFormatError, match=r"y\.json: field process: the y loop needs a lateral"):
        tune_workspace(ws)
