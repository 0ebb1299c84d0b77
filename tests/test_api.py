"""The public library: every call documented, workspaces taken one way, the CLI's results.

The command line and the library both call the workflows layer, so a command's JSON is
the library call's result, and ``write=False`` without a workspace touches none.
"""

from __future__ import annotations

import inspect
import json
from pathlib import Path

import pytest

import dnnmrft_cli as d
from dnnmrft_cli.workspace import ENV_VAR, Workspace
from tests.cli.test_cli import run_in_process

ROOT = Path(__file__).resolve().parents[1]
ROLL = d.InnerProcess(K=68.0, T_prop=0.064, T1=0.2494, tau=0.0009)
Y = d.LateralProcess(K=1.1516, T2=1.1629, tau=0.0005)
MRFT_LOG = ROOT / "samples" / "flights" / "qdrone_mrft.bag"
FIGURE8_CSV = ROOT / "samples" / "flights" / "qdrone_figure8.csv"


def _calls() -> list[str]:
    return [
        name
        for name in d.__all__
        if name[0].islower() and not name.startswith("_") and inspect.isfunction(getattr(d, name))
    ]


def test_api_md_lists_every_exported_call_and_type():
    text = (ROOT / "docs" / "api.md").read_text()
    assert len(_calls()) >= 10
    for name in _calls():
        assert f"`d.{name}(" in text, name
    for name in d.__all__:
        if name[0].isupper() and name != "LOOPS":
            assert f"d.{name}" in text, name


def test_error_kinds_are_exported_beside_the_root():
    from dnnmrft_cli import errors

    for name in errors.__all__:
        if name.endswith("Error"):
            assert getattr(d, name) is getattr(errors, name)
            assert issubclass(getattr(d, name), d.DnnMrftError)


@pytest.mark.parametrize("call", ["tune_workspace", "plan", "report_html", "report_rrd"])
def test_every_workspace_call_takes_a_path_or_a_workspace_the_same_way(call):
    parameter = inspect.signature(getattr(d, call)).parameters["workspace"]
    assert parameter.default is None


@pytest.mark.parametrize("bad", [3, 2.5, ["ws"], b"ws", object()])
def test_a_workspace_of_another_type_is_a_spec_error(bad):
    with pytest.raises(d.SpecError, match="the workspace must be a Workspace, a folder path"):
        d.tune_workspace(bad)
    with pytest.raises(d.SpecError):
        d.plan("roll", bad)


def test_a_path_a_string_and_a_workspace_give_the_same_tuning(tmp_path):
    space = Workspace(tmp_path / "ws")
    space.write_identification(d.IdentificationRecord("roll", ROLL))
    space.write_identification(d.IdentificationRecord("y", Y, inner_loop="roll"))
    results = [
        d.tune_workspace(w).to_dict()["loops"] for w in (space, space.root, str(space.root))
    ]
    assert results[0] == results[1] == results[2]
    assert d.tune("y", workspace=str(space.root)) == d.tune("y", Y, inner=ROLL)


def test_write_false_without_a_workspace_touches_none(tmp_path, monkeypatch):
    """Neither the default folder nor $DNNMRFT_WORKSPACE is read or created."""
    poisoned = tmp_path / "poisoned"
    (poisoned / "identification").mkdir(parents=True)
    (poisoned / "identification" / "roll.json").write_text("not json")
    monkeypatch.setenv(ENV_VAR, str(poisoned))
    monkeypatch.chdir(tmp_path)
    before = sorted(p.name for p in tmp_path.iterdir())
    found = d.identify(MRFT_LOG, loops=["roll", "y"], write=False)
    assert [e.loop for e in found.loops] == ["roll", "y"]
    flown = d.replay(FIGURE8_CSV, vehicle="qdrone", seed=102, write=False)
    assert flown.status == "ok"
    assert sorted(p.name for p in tmp_path.iterdir()) == before
    with pytest.raises(d.WorkspaceError, match=r"roll\.json"):  # given, it is read
        d.identify(MRFT_LOG, loops=["y"], write=False, workspace=poisoned)


def test_the_command_prints_what_the_library_returns(tmp_path):
    space = tmp_path / "ws"
    got = run_in_process(
        "tune", "--loop", "roll", "--process", "K=68,T_prop=0.064,T1=0.2494,tau=0.0009",
        "--gm", "2", "--json", "--workspace", space,
    )  # fmt: skip
    assert got.returncode == 0, got.stderr
    assert json.loads(got.stdout) == d.tune("roll", ROLL, gm=2.0).to_dict()
    assert Workspace(space).tuning("roll") == d.tune("roll", ROLL, gm=2.0)


@pytest.mark.slow
def test_the_trade_off_of_the_command_and_of_the_library_are_one(tmp_path):
    """``d.tune(..., tradeoff=...)`` carries the predicted tracking, as the command does."""
    got = run_in_process(
        "tune", "--loop", "y", "--process", "K=1.1516,T2=1.1629,tau=0.0005",
        "--inner", "K=68,T_prop=0.064,T1=0.2494,tau=0.0009", "--tradeoff", "1.5",
        "--json", "--no-save", "--workspace", tmp_path / "ws",
    )  # fmt: skip
    assert got.returncode == 0, got.stderr
    library = d.tune("y", Y, inner=ROLL, tradeoff=[1.5])
    assert library.tradeoff is not None
    assert library.tradeoff.tracking is not None
    assert json.loads(got.stdout) == library.to_dict()
    assert not (tmp_path / "ws").exists()


def test_results_read_back_as_the_objects_they_were(tmp_path):
    space = Workspace(tmp_path / "ws")
    identified = d.identify(MRFT_LOG, loops=["roll", "y"], workspace=space)
    for record in identified.records():
        back = space.identification(record.loop)
        assert back.to_dict() == record.to_dict()
        assert back.identified is not None
        assert back.profile == "dnnmrft"
    tuned = d.tune_workspace(space, write=True)
    assert {t.loop: t for t in space.tunings().values()} == {t.loop: t for t in tuned.loops}
