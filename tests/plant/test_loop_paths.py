"""The paths of one loop, continuous or sampled, against python-control and the loop in time.

Single rate: python-control's c2d (zero-order hold) of the delay-free process times a
whole number of samples of delay gives the output and measured-rate paths; its
``stability_margins`` of the discrete loop give the margins. A fractional delay, the
derivative forms, the filter and the integral are checked against the closed loop of
:func:`~dnnmrft_cli.plant.sampled_loop.digital_loop`, stepped in time.
"""

from __future__ import annotations

import warnings

import control
import numpy as np
import pytest
from scipy.optimize import brentq

from dnnmrft_cli.plant.controller import PidGains
from dnnmrft_cli.plant.digital import CONTINUOUS, DigitalController
from dnnmrft_cli.plant.loop_paths import controller_grid, loop_paths
from dnnmrft_cli.plant.models import InnerProcess, LateralProcess
from dnnmrft_cli.plant.sampled_loop import digital_loop

ROLL = {"K": 68.0, "T_prop": 0.064, "T1": 0.2494}
LATERAL = {"K": 1.1516, "T2": 1.1629}
INNER_PD = PidGains(1.5102, 0.0, 0.17045)


def _python_control_paths(process, controller, omega, steps):
    """``(P_p, P_i, P_d)`` from python-control's c2d of the output and rate, ``z^-steps``."""
    period = controller.period_s
    den = [1.0, 0.0]
    for name in process.LAGS:
        den = np.polymul(den, [getattr(process, name), 1.0])
    y = control.sample_system(control.tf([process.K], den), period, "zoh")
    rate = control.sample_system(control.tf([process.K, 0.0], den), period, "zoh")
    z = np.exp(1j * omega * period)
    delay = z**-steps
    out = np.array([y(zz) for zz in z]) * delay
    measured = np.array([rate(zz) for zz in z]) * delay
    if controller.derivative == "difference":
        measured = (1 - 1 / z) / period * out
    if controller.derivative_filter_hz is not None:
        a = np.exp(-2 * np.pi * controller.derivative_filter_hz * period)
        measured = (1 - a) / (1 - a / z) * measured
    return out, period / (z - 1) * out, measured


CASES = [
    ("roll", 250.0, "measured", None, 2),
    ("roll", 500.0, "difference", None, 0),
    ("roll", 1000.0, "difference", 80.0, 7),
    ("lateral", 100.0, "measured", 20.0, 3),
]


def _process(kind, tau):
    return InnerProcess(**ROLL, tau=tau) if kind == "roll" else LateralProcess(**LATERAL, tau=tau)


@pytest.mark.parametrize(("kind", "rate", "derivative", "filter_hz", "steps"), CASES)
def test_sampled_paths_agree_with_python_controls_c2d(kind, rate, derivative, filter_hz, steps):
    controller = DigitalController(rate, derivative, filter_hz)
    process = _process(kind, steps / rate)
    omega = controller_grid(process, controller, per_decade=20)
    ours = loop_paths(process, controller, omega)
    theirs = _python_control_paths(process, controller, omega, steps)
    for got, want in zip((ours.proportional, ours.integral, ours.derivative), theirs, strict=True):
        # python-control's polynomial form loses digits near z = 1 (an integrator): 1e-7.
        np.testing.assert_allclose(got, want, rtol=1e-7)
    want_s = (1 - np.exp(-1j * omega / rate)) * rate
    # Two roundings of 1 - e^{-j w T}, each a few eps of 1, times the rate.
    assert np.all(np.abs(ours.s - want_s) <= 8 * np.finfo(float).eps * rate)


def test_the_grid_ends_at_nyquist_where_the_loop_is_real():
    controller = DigitalController(500.0, "difference", 100.0)
    process = InnerProcess(**ROLL, tau=0.0013)
    omega = controller_grid(process, controller)
    assert omega[-1] == pytest.approx(np.pi * 500.0, rel=1e-15)
    paths = loop_paths(process, controller, omega[-1:])
    loop = INNER_PD.kp * paths.proportional + INNER_PD.kd * paths.derivative
    assert abs(loop.imag[0]) <= 1e-12 * abs(loop[0])


def test_continuous_paths_are_the_process_its_integral_and_derivative():
    process = InnerProcess(**ROLL, tau=0.0009)
    omega = np.array([0.1, 3.0, 40.0, 900.0])
    paths = loop_paths(process, CONTINUOUS, omega)
    p = process.frequency_response(omega)
    np.testing.assert_allclose(paths.proportional, p, rtol=1e-15)
    np.testing.assert_allclose(paths.integral, p / (1j * omega), rtol=1e-15)
    np.testing.assert_allclose(paths.derivative, p * 1j * omega, rtol=1e-15)


def _closed_loop_of_matrices(loop, omega):
    """``c_y (zI - A)^-1 b_r`` of a :class:`SampledLoop`: its exact steady sinusoid gain."""
    z = np.exp(1j * omega * loop.dt)
    eye = np.eye(loop.a.shape[0])
    return np.array([loop.c_y @ np.linalg.solve(zz * eye - loop.a, loop.b_r) for zz in z])


def _closed_loop_of_paths(paths, gains, period):
    z_inv = np.exp(-1j * paths.omega * period)
    forward = gains.kp + gains.ki * period * z_inv / (1 - z_inv)
    loop = gains.kp * paths.proportional + gains.ki * paths.integral
    return forward * paths.proportional / (1 + loop + gains.kd * paths.derivative)


@pytest.mark.parametrize(
    ("kind", "rate", "derivative", "filter_hz", "tau", "gains"),
    [
        ("roll", 500.0, "measured", None, 0.0037, PidGains(1.5, 0.4, 0.17)),
        ("roll", 250.0, "difference", None, 0.0009, PidGains(1.2, 0.0, 0.12)),
        ("roll", 1000.0, "difference", 60.0, 0.0123, PidGains(0.8, 0.2, 0.07)),
        ("lateral", 50.0, "measured", 10.0, 0.0311, PidGains(1.0, 0.3, 0.8)),
    ],
)
def test_paths_give_the_closed_loop_stepped_in_time(kind, rate, derivative, filter_hz, tau, gains):
    """A fractional delay, each derivative form, the filter, the integral as documented."""
    controller = DigitalController(rate, derivative, filter_hz)
    process = _process(kind, tau)
    loop = digital_loop(process, gains, controller)
    assert loop.spectral_radius() < 1
    omega = np.geomspace(0.05, np.pi * rate, 40)
    ours = _closed_loop_of_paths(loop_paths(process, controller, omega), gains, 1 / rate)
    np.testing.assert_allclose(ours, _closed_loop_of_matrices(loop, omega), rtol=1e-8)
    # And one sinusoid, stepped: the steady amplitude and phase once the transient has
    # fallen below 1e-9 (from the loop's spectral radius), over 20 periods.
    w = omega[20]
    settle = int(np.log(1e-9) / np.log(loop.spectral_radius())) + 1
    k = np.arange(settle + int(20 * 2 * np.pi * rate / w))
    _, y = loop.simulate(np.sin(w * k / rate))
    tail = slice(settle, None)
    basis = np.stack([np.sin(w * k[tail] / rate), np.cos(w * k[tail] / rate)], axis=1)
    (c_sin, c_cos), *_ = np.linalg.lstsq(basis, y[tail], rcond=None)
    assert complex(c_sin, c_cos) == pytest.approx(ours[20], rel=1e-5)


def _margins_of(loop_at, nyquist):
    """GM (at the first phase crossover) and PM of ``loop_at(w)`` on (0, nyquist]."""
    w = np.geomspace(1e-2, nyquist, 20_001)
    response = loop_at(w)
    phase = np.unwrap(np.angle(response))
    level = np.floor((phase + np.pi) / (2 * np.pi))
    hit = np.nonzero(np.diff(level) != 0)[0]
    gm = np.inf
    if hit.size:
        i = hit[0]
        target = -np.pi + 2 * np.pi * max(level[i], level[i + 1])

        def phase_error(x):
            return np.unwrap(np.angle(loop_at(np.array([w[i], x]))))[1] - target

        w_pc = brentq(phase_error, w[i], w[i + 1], xtol=1e-13 * w[i])
        gm = 1 / abs(loop_at(np.array([w_pc]))[0])
    cross = np.nonzero(np.diff(np.sign(np.abs(response) - 1)) != 0)[0]
    pms = []
    for i in cross:
        w_gc = brentq(lambda x: abs(loop_at(np.array([x]))[0]) - 1, w[i], w[i + 1])
        pms.append(np.degrees(np.angle(loop_at(np.array([w_gc]))[0])) % 360 - 180)
    return gm, min(pms)


@pytest.mark.parametrize(
    ("rate", "derivative", "ki", "steps"),
    [(250.0, "measured", 0.0, 1), (500.0, "difference", 0.0, 3), (1000.0, "measured", 0.0, 9)],
)
def test_sampled_margins_agree_with_python_controls_stability_margins(rate, derivative, ki, steps):
    controller = DigitalController(rate, derivative)
    period = 1 / rate
    process = InnerProcess(**ROLL, tau=steps * period)
    gains = PidGains(INNER_PD.kp, ki, INNER_PD.kd)

    def loop_at(w):
        paths = loop_paths(process, controller, w)
        return (
            gains.kp * paths.proportional + gains.ki * paths.integral + gains.kd * paths.derivative
        )

    ours_gm, ours_pm = _margins_of(loop_at, np.pi * rate)
    # The discrete loop as python-control builds it: c2d of each path, the PD, z^-steps.
    den = np.polymul([1.0, 0.0], np.polymul([process.T_prop, 1.0], [process.T1, 1.0]))
    y = control.sample_system(control.tf([process.K], den), period, "zoh")
    delay = control.tf([1.0], [1.0] + [0.0] * steps, period)
    if derivative == "measured":
        rate_path = control.sample_system(control.tf([process.K, 0.0], den), period, "zoh")
        loop = delay * (gains.kp * y + gains.kd * rate_path)
    else:
        difference = control.tf([1.0, -1.0], [period, 0.0], period)
        loop = delay * y * (gains.kp + gains.kd * difference)
    # Its polynomial route loses the cancellations at z = 1 and falls back to its own
    # frequency grid, which limits the agreement to about 1e-4.
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        gm, pm, *_ = control.stability_margins(control.minreal(loop, verbose=False))
    assert ours_gm == pytest.approx(gm, rel=1e-4)
    assert ours_pm == pytest.approx(pm, abs=0.01)


@pytest.mark.parametrize("kind", ["roll", "lateral"])
def test_faster_controllers_converge_to_the_continuous_paths(kind):
    """250 Hz and 1 kHz paths differ, each off the continuous ones by about the hold."""
    process = _process(kind, 0.0021)
    omega = np.array([0.3, 3.0, 30.0, 150.0])
    continuous = loop_paths(process, CONTINUOUS, omega)
    errors = []
    for rate in (250.0, 1000.0, 4000.0):
        paths = loop_paths(process, DigitalController(rate), omega)
        # The hold's half-sample delay: the phase lags by w T / 2, to first order.
        ratio = paths.proportional / continuous.proportional
        np.testing.assert_allclose(
            np.angle(ratio), -omega / rate / 2, atol=0.05 * omega.max() / rate
        )
        errors.append(np.max(np.abs(ratio - 1)))
    assert errors[0] > 3.5 * errors[1] > 3.5**2 * errors[2]
