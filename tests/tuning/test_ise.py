from __future__ import annotations

import control
import numpy as np
import pytest
from scipy import integrate

from dnnmrft_cli.errors import PhysicalRangeError
from dnnmrft_cli.plant.cascade import LateralCascade
from dnnmrft_cli.plant.controller import PidGains
from dnnmrft_cli.plant.digital import CONTINUOUS, DigitalController
from dnnmrft_cli.plant.models import InnerProcess, LateralProcess
from dnnmrft_cli.plant.sampled_loop import sampled_loop
from dnnmrft_cli.tuning.ise import gains_ise, integral_square_error
from dnnmrft_cli.tuning.loop import GriddedLoop

INNER_PD = PidGains(1.5102, 0.0, 0.17045)
OUTER_PD = PidGains(62.18, 0.0, 15.40)
OUTER_PID = PidGains(84.43, 536.05, 19.77)


def _ise(process, gains, reference="step", per_decade=100):
    return gains_ise(GriddedLoop(process, per_decade), gains, reference)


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


# -- gains_ise: the one ISE of given gains ---------------------------------------------------
def test_derivative_on_the_measurement_analytic():
    """PD of K/(s (T s + 1)), kd on y: E = (T s + 1 + K kd) / (T s^2 + (1 + K kd) s + K kp).

    The standard I2 integral: ISE = (T K kp + (1 + K kd)^2) / (2 K kp (1 + K kd)).
    """
    k, t = 2.0, 0.5
    for kp, kd in [(3.0, 0.0), (3.0, 0.4), (1.5, 1.0)]:
        expected = (t * k * kp + (1 + k * kd) ** 2) / (2 * k * kp * (1 + k * kd))
        value = gains_ise(LateralProcess(K=k, T2=t, tau=0.0), PidGains(kp, 0.0, kd))
        assert value == pytest.approx(expected, rel=1e-5)


def test_python_controls_step_response_integrated_gives_the_same_ise():
    """An independent route: python-control's step response of the error, integrated.

    The delay is a third-order Pade approximant (its error at the loop's crossover is far
    below the tolerance); the response is integrated by the trapezoidal rule over 20 s,
    by when it has settled.
    """
    k, t2, tau = 1.8, 0.35, 0.02
    gains = PidGains(2.0, 0.0, 0.6)
    s = control.tf("s")
    plant = k * control.tf(*control.pade(tau, 3)) / (s * (t2 * s + 1))
    closed = control.feedback(1, (gains.kp + gains.kd * s) * plant)  # 1 / (1 + C P)
    error = control.minreal((1 + gains.kd * s * plant) * closed, verbose=False)
    time = np.linspace(0.0, 20.0, 200_001)
    e = np.asarray(control.step_response(error, time).outputs).reshape(-1)
    assert abs(e[-1]) < 1e-9 * abs(e[0])  # settled: the horizon holds the integral
    simulated = float(integrate.trapezoid(e**2, time))
    exact = gains_ise(LateralProcess(K=k, T2=t2, tau=tau), gains)
    assert exact == pytest.approx(simulated, rel=2e-5)


def test_one_gains_or_many_on_a_process_or_its_grid(qdrone_roll):
    many = [INNER_PD, PidGains(0.8, 0.0, 0.1), PidGains(30.0, 0.0, 0.1)]
    values = gains_ise(qdrone_roll, many)
    assert values.shape == (3,)
    loop = GriddedLoop(qdrone_roll)
    for gains, value in zip(many, values, strict=True):
        single = gains_ise(loop, gains)
        assert isinstance(single, float)
        assert single == pytest.approx(value, rel=1e-10)  # the same grid and integrand
    assert np.isfinite(values[:2]).all()
    assert values[2] == np.inf  # unstable
    assert gains_ise(qdrone_roll, INNER_PD, "step", CONTINUOUS) == pytest.approx(
        values[0], rel=1e-10
    )


def _simulated_sampled_ise(process, gains, controller, reference, horizon_s):
    """``T sum e[k]^2`` of the digital loop stepped in time: an independent route.

    The process is discretised by python-control (c2d, zero-order hold) with its
    delay a whole number of samples; the law is stepped here sample by sample.
    """
    period = controller.period_s
    num = [process.K]
    den = np.polymul([1.0, 0.0], np.polymul([process.T_prop, 1.0], [process.T1, 1.0]))
    plant = control.ss(control.tf(num, den))
    # c2d keeps the continuous state at the samples: y = C x, and the measured rate is
    # C A x (C B = 0 for a relative degree of 3).
    disc = control.sample_system(plant, period, "zoh")
    a, b, c = np.asarray(disc.A), np.asarray(disc.B)[:, 0], np.asarray(disc.C)[0]
    rate_row = (np.asarray(plant.C) @ np.asarray(plant.A))[0]
    delay = round(process.tau / period)
    steps = int(horizon_s / period)
    x = np.zeros(a.shape[0])
    queue = [0.0] * delay
    integral, previous_y, total = 0.0, 0.0, 0.0
    for k in range(steps):
        y = float(c @ x)
        r = 1.0 if reference == "step" else k * period
        e = r - y
        total += period * e * e
        derivative = (
            float(rate_row @ x)
            if controller.derivative == "measured"
            else (y - previous_y) / period
        )
        u = gains.kp * e + integral - gains.kd * derivative
        integral += gains.ki * period * e
        previous_y = y
        queue.append(u)
        x = a @ x + b * queue.pop(0)
    return total


@pytest.mark.parametrize("derivative", ["measured", "difference"])
@pytest.mark.parametrize("rate_hz", [100.0, 500.0])
def test_a_digital_controllers_ise_is_its_sampled_errors(derivative, rate_hz):
    """The sampled ISE by Parseval on the unit circle against the loop stepped in time."""
    process = InnerProcess(K=68.0, T_prop=0.064, T1=0.2494, tau=2 / rate_hz)
    gains = PidGains(0.6, 0.0, 0.08)
    controller = DigitalController(rate_hz, derivative)
    exact = gains_ise(process, gains, "step", controller)
    simulated = _simulated_sampled_ise(process, gains, controller, "step", 6.0)
    assert exact == pytest.approx(simulated, rel=1e-3)
    continuous = gains_ise(process, gains)
    assert exact != pytest.approx(continuous, rel=1e-3)  # the hold and sampling count


def test_a_faster_controller_approaches_the_continuous_ise():
    process = InnerProcess(K=68.0, T_prop=0.064, T1=0.2494, tau=0.004)
    gains = PidGains(0.6, 0.0, 0.08)
    continuous = gains_ise(process, gains)
    gaps = [
        abs(gains_ise(process, gains, "step", DigitalController(f)) / continuous - 1)
        for f in (250.0, 1000.0, 8000.0)
    ]
    assert gaps[0] > gaps[1] > gaps[2]
    assert gaps[2] < 0.02
