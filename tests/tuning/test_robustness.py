from __future__ import annotations

import numpy as np
import pytest

from dnnmrft_cli.plant.cascade import LateralCascade
from dnnmrft_cli.plant.controller import PidGains
from dnnmrft_cli.tuning.robustness import robustness_curve

INNER_PD = PidGains(1.5102, 0.0, 0.17045)


@pytest.mark.slow
def test_pid_trade_off_is_steep_and_pd_flat(qdrone_roll, qdrone_y):
    """Seed Fig. PerfGM: the PD_in/PD_out curve is flat, the PD_in/PID_out one is not."""
    cascade = LateralCascade(qdrone_roll, INNER_PD, qdrone_y)
    levels = [1.2, 1.5, 2.0]
    pid = robustness_curve(cascade, "pid", "ramp", levels)
    pd = robustness_curve(cascade, "pd", "step", levels)
    assert np.all(np.diff(pid.ise_increase_pct) > 0)
    assert np.all(pid.gain_margin >= np.array(levels) * (1 - 1e-3))
    assert np.all(
        pd.ise_increase_pct[pd.min_gain_margin <= pd.unconstrained.margins.gain_margin] < 1e-6
    )
    assert pd.ise_increase_pct[-1] < pid.ise_increase_pct[-1] / 5
    assert set(pid.to_dict()) >= {"min_gain_margin", "ise_increase_pct"}
    # A gain-margin constraint given with the curve does not move its baseline.
    from dnnmrft_cli.tuning.optimal import Constraints

    again = robustness_curve(cascade, "pid", "ramp", levels, Constraints(min_gain_margin=2.5))
    np.testing.assert_allclose(again.ise_increase_pct, pid.ise_increase_pct, atol=0.5)
    assert np.all(again.ise_increase_pct >= 0)
