"""Shared fixtures: the seed's identified QDrone dynamics (Table MRFT_OAC_results), and
:func:`real_log`, the one lookup of the real flight logs in ``../shared/real-logs``."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from hypothesis import HealthCheck, settings

from dnnmrft_cli.plant.models import InnerProcess, LateralProcess
from dnnmrft_cli.workspace import ENV_VAR as WORKSPACE_ENV

# The simulator's kernel on one thread (before numba is imported, here and in the CLI
# subprocesses the tests start): on a loaded 2-core machine numba's parallel threads mostly
# wait on each other (tests/sim/test_linearisation.py took 34 s of CPU with two threads,
# 6.7 s with one). Every vehicle of a batch still flies, one after another; set
# NUMBA_NUM_THREADS to run the tests with more threads.
os.environ.setdefault("NUMBA_NUM_THREADS", "1")

QDRONE_ROLL = "K=68,T_prop=0.064,T1=0.2494,tau=0.0009"
QDRONE_Y = "K=1.1516,T2=1.1629,tau=0.0005"
PAYLOAD_ROLL = "K=37.46,T_prop=0.0498,T1=0.1938,tau=0.014"
PAYLOAD_Y = "K=5.01,T2=6,tau=0.0005"

# Property tests must not fail for the speed of the machine: no per-example deadline and
# no "too slow" health check (both are timings, and a loaded 2-core CI machine is slow).
settings.register_profile(
    "dnnmrft", deadline=None, suppress_health_check=[HealthCheck.too_slow], print_blob=True
)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "dnnmrft"))

#: Set by ``.ci/run`` for its second pass: the OpenBLAS kernel that pass must run on.
OPENBLAS_KERNEL_ENV = "DNNMRFT_OPENBLAS_KERNEL"


def openblas_kernel() -> str:
    """The kernel numpy's and scipy's OpenBLAS run, as threadpoolctl reports it."""
    import numpy as np  # noqa: F401 (both libraries loaded, so both are reported)
    import scipy.linalg  # noqa: F401

    try:
        from threadpoolctl import threadpool_info
    except ImportError:
        return "unknown (threadpoolctl is not installed)"
    found = {
        str(lib.get("architecture"))
        for lib in threadpool_info()
        if lib.get("internal_api") == "openblas"
    }
    return ",".join(sorted(found)) or "none"


def pytest_sessionstart(session: pytest.Session) -> None:
    """A run asked for one OpenBLAS kernel (``$DNNMRFT_OPENBLAS_KERNEL``) runs on it."""
    wanted = os.environ.get(OPENBLAS_KERNEL_ENV)
    if wanted and (running := openblas_kernel()) != wanted:
        coretype = os.environ.get("OPENBLAS_CORETYPE", "unset")
        msg = f"OpenBLAS runs {running}, not {wanted} (OPENBLAS_CORETYPE={coretype})"
        raise pytest.UsageError(msg)


def pytest_terminal_summary(terminalreporter: pytest.TerminalReporter) -> None:
    """The OpenBLAS kernel the run ran on, beside its results (tolerances: docs/testing.md)."""
    coretype = os.environ.get("OPENBLAS_CORETYPE", "unset")
    terminalreporter.write_line(
        f"OpenBLAS kernel: {openblas_kernel()} (OPENBLAS_CORETYPE={coretype})"
    )


@pytest.fixture(autouse=True)
def _workspace_outside_the_cwd(
    tmp_path_factory: pytest.TempPathFactory, monkeypatch: pytest.MonkeyPatch
) -> Path:
    """``$DNNMRFT_WORKSPACE`` names a fresh folder of this test's own (not yet created).

    No test reads or writes the default workspace, ``./dnnmrft_results``, of the folder it
    was started from (a clone where the README's first command ran has one), nor one that
    the environment names. A test that wants another workspace sets the variable itself
    (``monkeypatch.setenv``) or passes ``--workspace`` / ``workspace=``; one that needs the
    default deletes it (``monkeypatch.delenv``) in a folder of its own (``monkeypatch.chdir``).
    """
    folder = tmp_path_factory.mktemp("workspace") / "dnnmrft_results"
    monkeypatch.setenv(WORKSPACE_ENV, str(folder))
    return folder


@pytest.fixture(scope="session")
def qdrone_roll() -> InnerProcess:
    return InnerProcess.from_spec(QDRONE_ROLL)


@pytest.fixture(scope="session")
def qdrone_y() -> LateralProcess:
    return LateralProcess.from_spec(QDRONE_Y)


@pytest.fixture(scope="session")
def payload_roll() -> InnerProcess:
    return InnerProcess.from_spec(PAYLOAD_ROLL)


@pytest.fixture(scope="session")
def payload_y() -> LateralProcess:
    return LateralProcess.from_spec(PAYLOAD_Y)


#: Environment variable naming the folder of the real flight logs.
REAL_LOGS_ENV = "DNNMRFT_REAL_LOGS"
#: Where the real flight logs lie by default: ``shared/real-logs`` beside the repository.
DEFAULT_REAL_LOGS = Path(__file__).resolve().parents[2] / "shared" / "real-logs"


def real_logs_folder() -> Path:
    """``$DNNMRFT_REAL_LOGS`` if set, else ``../shared/real-logs`` beside the repository."""
    folder = os.environ.get(REAL_LOGS_ENV)
    return Path(folder) if folder else DEFAULT_REAL_LOGS


def real_log(name: str) -> Path:
    """Path of the real flight log ``name``; skips the test when it is not there.

    Under CI (``CI=true`` in the environment) a missing log fails the test instead: CI
    has ``shared/`` beside its clone, so a missing log there is a broken setup, not a
    packaged install.
    """
    path = real_logs_folder() / name
    if path.is_file():
        return path
    reason = (
        f"real flight log {name} not found in {path.parent} (set {REAL_LOGS_ENV} to its folder)"
    )
    if os.environ.get("CI", "").strip().lower() == "true":
        pytest.fail(f"{reason}; CI needs it", pytrace=False)
    pytest.skip(reason)
