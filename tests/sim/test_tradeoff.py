"""The predicted tracking along the performance-robustness trade-off (seed Fig. PerfGM).

Checked on the seed's QDrone processes (its Table MRFT_OAC_results, as in
``samples/qdrone``): the flights of the trade-off against ``simulate`` flying the same
figure-eight with the same constraint through its own path (``--gm``), the order a
constraint imposes, and the seed's own figures where it gives them.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import dnnmrft_cli as d
from dnnmrft_cli.errors import SpecError
from dnnmrft_cli.sim.tradeoff import predict_tracking

SAMPLES = Path(__file__).resolve().parents[2] / "samples" / "qdrone" / "identification"
ROLL = d.InnerProcess.from_dict(json.loads((SAMPLES / "roll.json").read_text())["process"])
Y = d.LateralProcess.from_dict(json.loads((SAMPLES / "y.json").read_text())["process"])


@pytest.fixture(scope="module")
def pid():
    tuning = d.tune("y", Y, inner=ROLL, structure="pd-pid", gm=1.5, tradeoff=[1.2, 1.5, 2.0])
    return predict_tracking(tuning)


@pytest.mark.slow  # flies the figure-eight per margin (9 s fixture)
def test_a_tighter_margin_costs_tracking(pid):
    tracking = pid.tradeoff.tracking
    increase = np.asarray(tracking.rmse_increase_pct, dtype=float)
    assert np.all(np.diff(increase) > 0)  # the more margin, the worse the tracking
    assert increase[0] > 0  # even 1.2 is above the unconstrained 1.08
    # The seed: RMSE +107.3 % for pd-pid at a minimum gain margin of 1.5 (its ISE +46.78 %);
    # the ISE increase here is 38.8 % for the same processes, the RMSE follows it.
    assert 50.0 < increase[1] < 120.0
    assert tracking.chosen_rmse_m == tracking.rmse_m[1]  # gm 1.5 is a level: flown once
    assert tracking.unconstrained_rmse_m < tracking.rmse_m[0]


@pytest.mark.slow  # flies the figure-eight per margin (9 s fixture)
def test_the_trade_off_flights_are_those_simulate_flies(pid):
    # simulate builds its vehicle and gains by its own path: the vehicle the trade-off
    # flew, its x/y loops tuned with --gm 1.5 --structure pd-pid.
    from dnnmrft_cli.sim.tradeoff import _vehicle
    from dnnmrft_cli.sim.vehicle import preset

    flown, _ = _vehicle(pid, preset("qdrone"))
    result = d.simulate("figure8", flown, gm=1.5, structure="pd-pid", seed=0)
    predicted = pid.tradeoff.tracking.rmse_m[1]
    # Sensor noise differs between the two flights' draws: a few per cent.
    assert result.metrics.rmse_plane == pytest.approx(predicted, rel=0.05)


def test_pd_pd_is_flatter_in_ise_and_starts_with_more_margin():
    tuning = predict_tracking(d.tune("y", Y, inner=ROLL, structure="pd-pd", tradeoff=[1.5, 2.0]))
    curve = tuning.tradeoff
    # The seed: unconstrained pd-pd reaches a gain margin of 1.30 (pd-pid 1.038).
    assert curve.unconstrained_gain_margin == pytest.approx(1.30, abs=0.03)
    assert curve.tracking.chosen_rmse_increase_pct == pytest.approx(0.0, abs=1e-9)
    assert curve.tracking.rmse_increase_pct[1] > curve.tracking.rmse_increase_pct[0]


def test_only_lateral_tunings_with_a_curve_are_flown():
    with pytest.raises(SpecError, match="lateral loops"):
        predict_tracking(d.tune("roll", ROLL, tradeoff=[1.5]))
    with pytest.raises(SpecError, match="no trade-off"):
        predict_tracking(d.tune("y", Y, inner=ROLL))


@pytest.mark.slow  # flies the figure-eight per margin (9 s fixture)
def test_the_curve_with_its_tracking_survives_the_json_round_trip(pid):
    data = json.loads(pid.to_json())
    tracking = data["tradeoff"]["tracking"]
    assert tracking["trajectory"] == "figure-eight 3 x 1.5 m in 8 s"
    assert tracking["rmse_increase_pct"] == pytest.approx(list(pid.tradeoff.tracking.rmse_increase_pct))
