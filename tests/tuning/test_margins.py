from __future__ import annotations

import control
import numpy as np
import pytest

from dnnmrft_cli.plant.cascade import LateralCascade
from dnnmrft_cli.plant.controller import PidGains
from dnnmrft_cli.plant.models import InnerProcess
from dnnmrft_cli.tuning.loop import GriddedLoop
from dnnmrft_cli.tuning.margins import stability_margins

INNER_PD = PidGains(1.5102, 0.0, 0.17045)
OUTER_PD = PidGains(62.18, 0.0, 15.40)
OUTER_PID = PidGains(84.43, 536.05, 19.77)


def _frd(process, gains):
    """The loop as python-control FRD data with the exact delay, on a dense grid."""
    omega = np.logspace(-1, 3.5, 15000)
    return control.frd(gains.frequency_response(omega) * process.frequency_response(omega), omega)


def _is_stable(process, gains):
    loop = GriddedLoop(process)
    kp, ki, kd = (np.array([v]) for v in (gains.kp, gains.ki, gains.kd))
    return bool(loop.is_stable(loop.loop_response(kp, ki, kd), ki)[0])


def _scaled(gains, factor):
    return PidGains(gains.kp * factor, gains.ki * factor, gains.kd * factor)


@pytest.mark.slow
@pytest.mark.parametrize("case", ["inner", "outer_pd"])
def test_against_python_control_margin(case, qdrone_roll, qdrone_y):
    process, gains = (
        (qdrone_roll, INNER_PD)
        if case == "inner"
        else (LateralCascade(qdrone_roll, INNER_PD, qdrone_y), OUTER_PD)
    )
    ours = stability_margins(GriddedLoop(process), gains)
    gm, pm, wpc, wgc = control.margin(_frd(process, gains))
    assert ours.stable
    assert ours.gain_margin == pytest.approx(gm, rel=2e-3)
    assert ours.phase_margin_deg == pytest.approx(pm, abs=0.05)
    assert ours.gain_crossover_rad_s == pytest.approx(wgc, rel=2e-3)
    assert ours.phase_crossover_rad_s == pytest.approx(wpc, rel=2e-3)


def test_margins_are_the_distances_to_instability(qdrone_roll, qdrone_y):
    cascade = LateralCascade(qdrone_roll, INNER_PD, qdrone_y)
    m = stability_margins(GriddedLoop(cascade), OUTER_PD)
    assert _is_stable(cascade, _scaled(OUTER_PD, m.gain_margin * 0.995))
    assert not _is_stable(cascade, _scaled(OUTER_PD, m.gain_margin * 1.005))
    # Extra delay equal to the delay margin makes the loop marginal.
    outer = type(qdrone_y)(K=qdrone_y.K, T2=qdrone_y.T2, tau=qdrone_y.tau + 0.99 * m.delay_margin_s)
    assert _is_stable(LateralCascade(qdrone_roll, INNER_PD, outer), OUTER_PD)
    outer = type(qdrone_y)(K=qdrone_y.K, T2=qdrone_y.T2, tau=qdrone_y.tau + 1.01 * m.delay_margin_s)
    assert not _is_stable(LateralCascade(qdrone_roll, INNER_PD, outer), OUTER_PD)


@pytest.mark.slow
def test_conditionally_stable_pid_loop(qdrone_roll, qdrone_y):
    """The outer PID loop's phase is below -180 deg at low frequency: it has a lower margin."""
    cascade = LateralCascade(qdrone_roll, INNER_PD, qdrone_y)
    m = stability_margins(GriddedLoop(cascade), OUTER_PID)
    assert m.stable
    assert 0 < m.lower_gain_margin < 1 < m.gain_margin
    assert m.phase_crossover_rad_s > m.gain_crossover_rad_s
    for factor, stable in [
        (m.gain_margin * 0.995, True),
        (m.gain_margin * 1.005, False),
        (m.lower_gain_margin * 1.005, True),
        (m.lower_gain_margin * 0.995, False),
    ]:
        assert _is_stable(cascade, _scaled(OUTER_PID, factor)) is stable, factor
    _, pm, _, _ = control.margin(_frd(cascade, OUTER_PID))
    assert pm == pytest.approx(m.phase_margin_deg, abs=0.05)


def test_unstable_loop_reports_a_gain_margin_below_one(qdrone_roll):
    m = stability_margins(GriddedLoop(qdrone_roll), PidGains(30.0, 0.0, 0.1))
    assert not m.stable
    assert m.gain_margin < 1
    assert m.phase_margin_deg < 0
    assert _is_stable(qdrone_roll, _scaled(PidGains(30.0, 0.0, 0.1), m.gain_margin * 0.99))


def test_no_delay_no_phase_crossover():
    m = stability_margins(
        GriddedLoop(InnerProcess(K=1.0, T_prop=0.05, T1=0.5, tau=0.0)), PidGains(1.0, 0.0, 0.5)
    )
    assert m.stable
    assert m.gain_margin == np.inf
    assert np.isnan(m.phase_crossover_rad_s)
