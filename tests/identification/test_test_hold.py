"""The test's own sampling separated from the process (``identify_segment``'s ``test_rate_hz``).

A log's switches are placed at the middle of their sample intervals, half a controller
period before the controller made them on average, so the fit's delay is the process's
plus ``1 / (2 f)`` for an inner loop flown at ``f`` (docs/identification.md,
"Refinement"). The identified process leaves that hold out (``test_hold_s``), so the
same true process flown by a 250 Hz and by a 1 kHz controller identifies to the same
delay, where the fitted delays differ by the holds' 1.5 ms. The tests are flown by the
package's MRFT simulator (exact zero-order hold, the evaluation's generator) with a relay
bias and 1 % measurement noise, logged at the controller's rate.
"""

from __future__ import annotations

import math
from dataclasses import replace
from functools import cache

import numpy as np
import pytest
from threadpoolctl import threadpool_limits

from dnnmrft_cli.errors import SpecError
from dnnmrft_cli.identification.identify import (
    MIN_DELAY_S,
    IdentificationModels,
    LoopIdentification,
    identify_segment,
)
from dnnmrft_cli.identification.identify_log import IdentificationRecord
from dnnmrft_cli.mrft.segments import MrftSegment
from dnnmrft_cli.plant.models import InnerProcess
from dnnmrft_cli.training.flights import Conditions, fly
from tests.identification.test_pipeline import models_folder

RATES_HZ = (250.0, 1000.0)
NOISE = 0.01
BIAS = 0.1
#: Two processes of the domain whose delay one noisy test pins well (a moderate and a
#: small delay; the slow lags of the box's upper corner are left to the evaluation).
PROCESSES = {
    "moderate delay": InnerProcess(K=20.0, T_prop=0.05, T1=0.4, tau=0.006),
    "fast, small delay": InnerProcess(K=200.0, T_prop=0.02, T1=0.5, tau=0.003),
}
#: The two rates' process delays agree within this [s]; the holds differ by 1.5 ms.
AGREE_S = 0.4e-3
#: Each identified delay within this fraction of the true one.
DELAY_RTOL = 0.15


@cache
def _models() -> IdentificationModels:
    return IdentificationModels.load(models_folder())


@cache
def _segment(name: str, rate_hz: float) -> MrftSegment:
    beta = float(_models().inner_table.groups[0].beta)
    conditions = Conditions(beta, 5, rate_hz, rate_hz, BIAS, 0.0, NOISE)
    segment = fly(PROCESSES[name], conditions, 3, loop="roll")[0]
    assert segment is not None
    return segment


@cache
def _identified(name: str, rate_hz: float, declared_hz: float | None = None) -> LoopIdentification:
    with threadpool_limits(1), np.errstate(all="ignore"):
        return identify_segment(
            _segment(name, rate_hz), _models(), loop="roll", log_rate_hz=rate_hz,
            test_rate_hz=declared_hz,
        )  # fmt: skip


@pytest.mark.parametrize("name", PROCESSES)
def test_one_process_flown_at_two_rates_identifies_to_one_delay(name):
    slow, fast = (_identified(name, rate) for rate in RATES_HZ)
    true = float(PROCESSES[name].tau)
    assert isinstance(slow.process, InnerProcess)
    assert isinstance(fast.process, InnerProcess)
    assert slow.test_hold_s == pytest.approx(0.5 / RATES_HZ[0], rel=1e-12)
    assert fast.test_hold_s == pytest.approx(0.5 / RATES_HZ[1], rel=1e-12)
    assert abs(float(slow.process.tau) - float(fast.process.tau)) <= AGREE_S
    for found in (slow, fast):
        assert float(found.process.tau) == pytest.approx(true, rel=DELAY_RTOL)
        assert not any("hold" in w for w in found.warnings)
    # the delays as the tests flew them keep the holds' difference
    gap = float(slow.as_tested().tau) - float(fast.as_tested().tau)
    assert gap == pytest.approx(0.5 / RATES_HZ[0] - 0.5 / RATES_HZ[1], abs=AGREE_S)


def test_the_test_rate_defaults_to_the_logs():
    name = "moderate delay"
    declared = _identified(name, RATES_HZ[1], RATES_HZ[1])
    default = _identified(name, RATES_HZ[1])
    assert default.test_rate_hz == RATES_HZ[1]
    assert default.to_dict() == declared.to_dict()


def test_a_hold_longer_than_the_fitted_delay_is_floored_with_a_warning():
    """A 1 kHz test declared at 100 Hz: 5 ms of hold against a fitted delay of 3.5 ms."""
    found = _identified("fast, small delay", RATES_HZ[1], 100.0)
    assert isinstance(found.process, InnerProcess)
    assert float(found.process.tau) == MIN_DELAY_S
    assert not found.in_domain
    (warning,) = [w for w in found.warnings if "hold" in w]
    assert "100 Hz" in warning
    assert "below the domain" in warning


@pytest.mark.parametrize("rate", [0.0, -250.0, math.nan, math.inf, 1e9, True])
def test_a_test_rate_outside_the_controllers_range_is_refused(rate):
    with pytest.raises(SpecError, match="controller that flew the test"):
        identify_segment(_segment("moderate delay", RATES_HZ[1]), _models(), test_rate_hz=rate)


def test_the_hold_is_written_and_a_version_2_record_reads_with_its_process_whole():
    found = _identified("moderate delay", RATES_HZ[0])
    record = IdentificationRecord.of(found, None, "test")
    data = record.to_dict()
    assert data["schema"] == "dnnmrft.identification/3"
    assert data["test_rate_hz"] == RATES_HZ[0]
    back = IdentificationRecord.from_dict(data, "roll.json")
    assert back.identified is not None
    assert back.identified.test_hold_s == found.test_hold_s
    old = {k: v for k, v in data.items() if k not in ("test_rate_hz", "test_hold_s")}
    old["schema"] = "dnnmrft.identification/2"
    read = IdentificationRecord.from_dict(old, "roll.json")
    assert read.identified is not None
    assert read.identified.test_rate_hz is None
    assert read.identified.test_hold_s == 0.0
    assert read.identified.as_tested() == read.process == found.process


def test_as_tested_adds_the_hold_to_the_delay_only():
    found = _identified("moderate delay", RATES_HZ[0])
    assert found.as_tested() == replace(
        found.process, tau=float(found.process.tau) + found.test_hold_s
    )
