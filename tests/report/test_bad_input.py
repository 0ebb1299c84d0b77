"""Bad input to ``dnnmrft report html|rrd``: one line, the documented exit code, nothing lost.

Both kinds check the workspace and the output before any work (before plotly or rerun
is needed), so these run without either.
"""

from __future__ import annotations

import pytest

from tests.cli.test_cli import run_in_process

KINDS = [("html", "r.html"), ("rrd", "f.rrd")]


@pytest.mark.parametrize(("kind", "name"), KINDS)
def test_an_empty_workspace_says_what_to_run_first(kind, name, tmp_path):
    result = run_in_process("report", kind, "-o", tmp_path / name, "--workspace", tmp_path)
    assert result.returncode == 4
    assert "dnnmrft identify" in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1
    assert not (tmp_path / name).exists()


@pytest.mark.parametrize(("kind", "name"), KINDS)
def test_an_unwritable_output_is_refused_and_nothing_is_lost(kind, name, filled, tmp_path):
    result = run_in_process("report", kind, "-o", tmp_path / "no" / name, "--workspace", filled)
    assert result.returncode == 2
    assert len(result.stderr.strip().splitlines()) == 1
    existing = tmp_path / name
    existing.write_text("old")
    folder = run_in_process("report", kind, "-o", tmp_path, "--workspace", filled)
    assert folder.returncode == 2
    assert existing.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == [name]  # no staging left
