"""The repository keeps its promises to a new user: README commands, CI, samples."""

from __future__ import annotations

import os
import re
from pathlib import Path

import pytest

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
    assert install_test in _blocks((ROOT / "docs" / "testing.md").read_text())[0]
    # The test run needs every extra whose tests CI runs (the browser, the recording).
    assert "pip install -e '.[test,train,report,rerun]'" in install_test


def test_sample_workspace_is_readable():
    from dnnmrft_cli.plant.models import InnerProcess, LateralProcess
    from dnnmrft_cli.workspace import Workspace

    ws = Workspace(ROOT / "samples" / "qdrone")
    roll, y = ws.identification("roll"), ws.identification("y")
    assert isinstance(roll.process, InnerProcess)
    assert roll.process.K == 68
    assert roll.identified is None  # entered by hand from the paper's table
    assert isinstance(y.process, LateralProcess)
    assert y.process.T2 == 1.1629
    assert y.inner_loop == "roll"


def _pyproject():
    import tomllib

    return tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))


def test_ci_runs_the_default_run_then_the_slow_tests_and_pytest_prints_the_slowest():
    pytest_options = _pyproject()["tool"]["pytest"]["ini_options"]
    options = pytest_options["addopts"]
    assert "--durations=15" in options.split()
    assert "-m 'not slow'" in options  # the default run leaves the slow tests out
    assert any(m.startswith("slow:") for m in pytest_options["markers"])
    lines = (ROOT / ".ci" / "run").read_text().splitlines()
    # The README's test command, ended by its first failing step (lint, types, tests).
    first = next(i for i, line in enumerate(lines) if line.endswith("python -m pytest || exit 1"))
    after = lines[first + 1 :]
    # then, side by side: the numeric tests under another OpenBLAS kernel (in the
    # background), the tests root cannot run (as another user) and every slow test; the
    # run fails if any of them does.
    assert 'second_kernel_pass >"$kernel_log" 2>&1 &' in after
    assert "unprivileged_pass || status=$?" in after
    assert "python -m pytest -m slow || status=$?" in after
    assert 'wait "$kernel_pass" || status=$?' in after
    assert lines[-1] == 'exit "$status"'


#: What a test that skips for root checks before it skips: write access or the uid.
ROOT_CHECKS = ("os.W_OK", "geteuid()", "getuid()", "(root)")


def _skips_for_root(function, source: str) -> bool:
    """Whether a test's body skips when it runs as root (a write check or the uid)."""
    import ast

    text = ast.get_source_segment(source, function) or ""
    skips = any(
        isinstance(node, ast.Call) and ast.unparse(node.func).endswith("skip")
        for node in ast.walk(function)
    )
    return skips and any(s in text for s in ROOT_CHECKS)


def _tests_that_skip_for_root() -> list[str]:
    import ast

    found = []
    for path in sorted((ROOT / "tests").rglob("test_*.py")):
        source = path.read_text(encoding="utf-8")
        if not any(s in source for s in ROOT_CHECKS):
            continue
        for node in ast.walk(ast.parse(source)):
            test = isinstance(node, ast.FunctionDef) and node.name.startswith("test_")
            if test and _skips_for_root(node, source):
                found.append(f"{path.relative_to(ROOT).as_posix()}::{node.name}")
    return found


def test_ci_runs_every_test_that_skips_for_root_as_an_unprivileged_user():
    run = (ROOT / ".ci" / "run").read_text()
    listed = re.search(r"UNPRIVILEGED_TESTS=\((.*?)\)", run, flags=re.DOTALL)
    assert listed is not None
    named = listed.group(1).split()
    found = _tests_that_skip_for_root()
    assert "tests/cli/test_cli.py::test_read_only_workspace_is_reported_before_tuning" in found
    assert sorted(named) == sorted(found)
    # Run as that user: privileges dropped for good (uid, gid and groups), not sudo.
    assert 'setpriv --reuid="$user" --regid="$user" --clear-groups' in run


@pytest.mark.slow  # a pytest process of its own
def test_a_run_asked_for_an_openblas_kernel_refuses_to_run_on_another():
    import subprocess
    import sys

    from tests.conftest import OPENBLAS_KERNEL_ENV

    one_test = f"{__file__}::test_sample_workspace_is_readable"
    result = subprocess.run(
        [sys.executable, "-m", "pytest", "-p", "no:cacheprovider", one_test],
        cwd=ROOT,
        env={**os.environ, OPENBLAS_KERNEL_ENV: "NoSuchKernel"},
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert result.returncode == pytest.ExitCode.USAGE_ERROR, result.stdout + result.stderr
    assert "not NoSuchKernel (OPENBLAS_CORETYPE=" in result.stderr


# What the tests' golden values (tests/golden/, samples/flights/manifest.json) and the
# readers depend on: each is bounded from above, and the installed release is admitted.
CAPPED = ("numpy", "scipy", "numba", "rosbags", "mcap", "pyulog", "pymavlink", "control", "typer")


def test_libraries_the_golden_values_depend_on_are_capped():
    from importlib.metadata import version

    from packaging.requirements import Requirement

    requirements = {r.name: r for r in map(Requirement, _pyproject()["project"]["dependencies"])}
    for name in CAPPED:
        specifier = requirements[name].specifier
        assert any(s.operator in {"<", "<=", "==", "~="} for s in specifier), name
        assert specifier.contains(version(name)), (name, version(name), str(specifier))
    extras = _pyproject()["project"]["optional-dependencies"]
    assert extras["train"] == ["torch==2.13.0"]
    # Viewers open recordings of their own minor version and one back: one minor only.
    (rerun,) = map(Requirement, extras["rerun"])
    minors = {v for v in (f"0.{m}.{p}" for m in range(100) for p in (0, 9)) if rerun.specifier.contains(v)}
    assert len({v.rsplit(".", 1)[0] for v in minors}) == 1, str(rerun.specifier)


def test_real_log_skips_with_the_reason_and_fails_under_ci(monkeypatch, tmp_path):
    from tests.conftest import REAL_LOGS_ENV, real_log

    monkeypatch.setenv(REAL_LOGS_ENV, str(tmp_path))
    monkeypatch.delenv("CI", raising=False)
    with pytest.raises(pytest.skip.Exception, match=r"missing\.ulg not found in .*DNNMRFT_REAL"):
        real_log("missing.ulg")
    monkeypatch.setenv("CI", "true")
    with pytest.raises(pytest.fail.Exception, match="CI needs it"):
        real_log("missing.ulg")
    (tmp_path / "there.BIN").write_bytes(b"x")
    assert real_log("there.BIN") == tmp_path / "there.BIN"
