"""The examples of docs/api.md and of the public modules' docstrings run as written."""

from __future__ import annotations

import doctest
import importlib
import shutil
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
FLAGS = doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE


@pytest.mark.slow
def test_api_md_examples_run(monkeypatch, tmp_path):
    # In a folder of its own with a copy of the samples its paths name: a workspace or a
    # file that the repository's folder holds (./dnnmrft_results after the README's first
    # command) is never read, and nothing is written there. $DNNMRFT_WORKSPACE names an
    # empty folder (tests/conftest.py).
    shutil.copytree(ROOT / "samples", tmp_path / "samples")
    monkeypatch.chdir(tmp_path)
    result = doctest.testfile(
        str(ROOT / "docs" / "api.md"), module_relative=False, optionflags=FLAGS, verbose=False
    )
    assert result.attempted > 10
    assert result.failed == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["samples"]


@pytest.mark.parametrize(
    "module", ["dnnmrft_cli", "dnnmrft_cli.serialise", "dnnmrft_cli.tuning.results"]
)
def test_docstring_examples_run(module, monkeypatch, tmp_path):
    monkeypatch.chdir(tmp_path)  # the same: nothing read from or written to the cwd
    result = doctest.testmod(importlib.import_module(module), optionflags=FLAGS)
    assert result.attempted > 0
    assert result.failed == 0
    assert list(tmp_path.iterdir()) == []
