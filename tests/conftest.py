"""Shared fixtures: the seed's identified QDrone dynamics (Table MRFT_OAC_results), and
:func:`real_log`, the one lookup of the real flight logs in ``../shared/real-logs``."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from hypothesis import HealthCheck, settings

from dnnmrft_cli.plant.models import InnerProcess, LateralProcess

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
