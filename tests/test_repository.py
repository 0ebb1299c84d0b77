"""The repository keeps its promises to a new user: README commands, CI, samples."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def _blocks(text):
    return re.findall(r"```\n(.*?)```", text, flags=re.DOTALL)


def test_readme_opens_with_two_commands_and_ci_runs_the_second():
    readme = (ROOT / "README.md").read_text()
    install_run, install_test = (b.strip() for b in _blocks(readme)[:2])
    assert "pip install" in install_run
    assert "dnnmrft " in install_run
    assert "pip install" in install_test
    assert "pytest" in install_test
    assert install_test in (ROOT / ".ci" / "run").read_text()


def test_sample_workspace_is_readable():
    from dnnmrft_cli.plant.models import InnerProcess, LateralProcess
    from dnnmrft_cli.workspace import Workspace

    ws = Workspace(ROOT / "samples" / "qdrone")
    assert InnerProcess.from_dict(ws.read_identification("roll")["process"]).K == 68
    assert LateralProcess.from_dict(ws.read_identification("y")["process"]).T2 == 1.1629
