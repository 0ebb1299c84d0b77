from __future__ import annotations

import numpy as np
import pytest

from dnnmrft_cli.errors import PhysicalRangeError
from dnnmrft_cli.plant.cascade import LateralCascade
from dnnmrft_cli.plant.controller import PidGains
from dnnmrft_cli.plant.models import LateralProcess
from dnnmrft_cli.plant.sampled_loop import sampled_loop
from dnnmrft_cli.tuning.ise import integral_square_error
from dnnmrft_cli.tuning.loop import GriddedLoop

INNER_PD = PidGains(1.5102, 0.0, 0.17045)
OUTER_PD = PidGains(62.18, 0.0, 15.40)
OUTER_PID = PidGains(84.43, 536.05, 19.77)


def _ise(process, gains, reference="step", per_decade=100):
    loop = GriddedLoop(process, per_decade)
    return float(
        integral_square_error(
            loop, np.array([gains.kp]), np.array([gains.ki]), np.array([gains.kd]), reference
        )[0]
    )


def _simulated_ise(process, gains, reference, dt, horizon, inner=None, inner_gains=None):
    loop = sampled_loop(process, gains, dt, inner, inner_gains)
    t = np.arange(int(horizon / dt)) * dt
    r = np.ones_like(t) if reference == "step" else t
    _, y = loop.simulate(r)
    e = r - y
    return float(np.sum(0.5 * (e[1:] ** 2 + e[:-1] ** 2)) * dt)


def test_analytic_second_order_loop():
    """P control of K/(s (T s + 1)): ISE = (T K kp + 1) / (2 K kp) (standard I2 integral)."""
    k, t, kp = 2.0, 0.5, 3.0
    value = _ise(LateralProcess(K=k, T2=t, tau=0.0), PidGains(kp))
    assert value == pytest.approx((t * k * kp + 1) / (2 * k * kp), rel=1e-5)


def test_inner_pd_matches_time_domain_simulation(qdrone_roll):
    exact = _ise(qdrone_roll, INNER_PD)
    simulated = _simulated_ise(qdrone_roll, INNER_PD, "step", 1e-4, 6.0)
    assert simulated == pytest.approx(exact, rel=5e-3)


def test_cascade_pd_and_pid_match_time_domain_simulation(qdrone_roll, qdrone_y):
    cascade = LateralCascade(qdrone_roll, INNER_PD, qdrone_y)
    exact_pd = _ise(cascade, OUTER_PD, "step")
    sim_pd = _simulated_ise(qdrone_y, OUTER_PD, "step", 2e-4, 10.0, qdrone_roll, INNER_PD)
    assert sim_pd == pytest.approx(exact_pd, rel=5e-3)
    exact_pid = _ise(cascade, OUTER_PID, "ramp")
    sim_pid = _simulated_ise(qdrone_y, OUTER_PID, "ramp", 2e-4, 10.0, qdrone_roll, INNER_PD)
    assert sim_pid == pytest.approx(exact_pid, rel=5e-3)


def test_grid_is_converged(qdrone_roll, qdrone_y):
    cascade = LateralCascade(qdrone_roll, INNER_PD, qdrone_y)
    for process, gains, ref in [(qdrone_roll, INNER_PD, "step"), (cascade, OUTER_PID, "ramp")]:
        assert _ise(process, gains, ref, 100) == pytest.approx(
            _ise(process, gains, ref, 400), rel=1e-5
        )


def test_unstable_and_divergent_loops_cost_infinity(qdrone_roll, qdrone_y):
    assert _ise(qdrone_roll, PidGains(30.0, 0.0, 0.1)) == np.inf
    cascade = LateralCascade(qdrone_roll, INNER_PD, qdrone_y)
    # A PD has a steady-state error to a ramp: the integral diverges.
    assert _ise(cascade, OUTER_PD, "ramp") == np.inf
    # Negative gain on an integrating process is unstable (the search's arrays may hold
    # one; a PidGains refuses it).
    loop = GriddedLoop(qdrone_roll)
    ise = integral_square_error(loop, np.array([-1.0]), np.array([0.0]), np.array([0.1]), "step")
    assert float(ise[0]) == np.inf
    with pytest.raises(PhysicalRangeError, match=r"gain kp must be in \[0, 1e\+09\], not -1"):
        PidGains(-1.0, 0.0, 0.1)


def test_nyquist_stability_agrees_with_discrete_eigenvalues(qdrone_roll):
    """The argument-principle test against the spectral radius of the sampled loop."""
    loop = GriddedLoop(qdrone_roll)
    verdicts = []
    for kp in np.geomspace(0.3, 60, 25):
        gains = PidGains(float(kp), 0.0, 0.17)
        stable = bool(
            loop.is_stable(
                loop.loop_response(np.array([kp]), np.zeros(1), np.array([0.17])), np.zeros(1)
            )[0]
        )
        radius = sampled_loop(qdrone_roll, gains, 1e-4).spectral_radius()
        verdicts.append(stable)
        assert stable == (radius < 1), kp
    assert any(verdicts)
    assert not all(verdicts)
