"""Shared fixtures: the seed's identified QDrone dynamics (Table MRFT_OAC_results)."""

from __future__ import annotations

import pytest

from dnnmrft_cli.plant.models import InnerProcess, LateralProcess

QDRONE_ROLL = "K=68,T_prop=0.064,T1=0.2494,tau=0.0009"
QDRONE_Y = "K=1.1516,T2=1.1629,tau=0.0005"
PAYLOAD_ROLL = "K=37.46,T_prop=0.0498,T1=0.1938,tau=0.014"
PAYLOAD_Y = "K=5.01,T2=6,tau=0.0005"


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
