"""The lateral cascade's lifted paths against the multirate loop stepped in time.

The independent side is :func:`~dnnmrft_cli.plant.sampled_loop.digital_loop`: the inner
PID at ``T_i``, the outer one at ``T_o = N T_i`` holding its command, one continuous
plant (tilt and lateral motion) stepped exactly, the lateral delay as a queue of measured
values. Its closed loop's exact sinusoidal gain ``c (zI - A)^-1 b``, a sinusoid stepped
through it, and its spectral radius at the gain margin the paths predict. A non-integer
ratio is checked against the periodic loop (both controllers on a common fine step, the
monodromy over the least common period).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from dnnmrft_cli.errors import ResourceLimitError, SpecError, UnstableLoopError
from dnnmrft_cli.plant.cascade import LateralCascade
from dnnmrft_cli.plant.controller import PidGains
from dnnmrft_cli.plant.digital import CONTINUOUS, DigitalController
from dnnmrft_cli.plant.loop_paths import controller_grid, loop_paths
from dnnmrft_cli.plant.models import InnerProcess, LateralProcess
from dnnmrft_cli.plant.sampled_cascade import (
    _averaged,
    _lifted,
    cascade_paths,
    inner_spectral_radius,
)
from dnnmrft_cli.plant.sampled_loop import _map, _Pid, _Plant, _Rows, _unit, digital_loop

ROLL = {"K": 68.0, "T_prop": 0.064, "T1": 0.2494}
LATERAL = {"K": 1.1516, "T2": 1.1629}
INNER_PD = PidGains(1.5102, 0.0, 0.17045)
OUTER_PD = PidGains(62.18, 0.0, 15.40)


def _cascade(tau_in, tau_lat, inner_gains, inner_controller):
    return LateralCascade(
        InnerProcess(**ROLL, tau=tau_in),
        inner_gains,
        LateralProcess(**LATERAL, tau=tau_lat),
        inner_controller,
    )


def _loop_of(cascade, gains, outer):
    return digital_loop(
        cascade.outer, gains, outer, cascade.inner, cascade.inner_gains, cascade.inner_controller
    )


def _closed_loop_of_matrices(loop, omega):
    z = np.exp(1j * omega * loop.dt)
    eye = np.eye(loop.a.shape[0])
    return np.array([loop.c_y @ np.linalg.solve(zz * eye - loop.a, loop.b_r) for zz in z])


def _open_loop(paths, gains):
    return gains.kp * paths.proportional + gains.ki * paths.integral + gains.kd * paths.derivative


def _closed_loop_of_paths(paths, gains, period):
    z_inv = np.exp(-1j * paths.omega * period)
    forward = gains.kp + gains.ki * period * z_inv / (1 - z_inv)
    return forward * paths.proportional / (1 + _open_loop(paths, gains))


# (inner Hz, outer Hz, inner derivative, inner filter, outer derivative, outer filter,
#  inner gains, outer gains, tau_in, tau_lat): whole and fractional delays, a measurement
# instant before and after the delayed command changes within its step, no delay at all.
CASES = [
    (500.0, 250.0, "measured", None, "measured", None, INNER_PD, OUTER_PD, 0.0009, 0.0005),
    (
        1000.0,
        250.0,
        "difference",
        150.0,
        "difference",
        None,
        PidGains(0.4, 0.1, 0.05),
        PidGains(5.0, 1.0, 3.0),
        0.03,
        0.0123,
    ),
    (
        1000.0,
        200.0,
        "measured",
        None,
        "difference",
        40.0,
        PidGains(1.2, 0.5, 0.15),
        PidGains(40.0, 20.0, 12.0),
        0.0034,
        0.0087,
    ),
    (
        400.0,
        400.0,
        "difference",
        None,
        "measured",
        60.0,
        INNER_PD,
        PidGains(30.0, 0.0, 9.0),
        0.0009,
        0.0,
    ),
    (
        800.0,
        160.0,
        "measured",
        100.0,
        "measured",
        None,
        INNER_PD,
        PidGains(40.0, 10.0, 14.0),
        0.0,
        0.0250,
    ),
    (
        500.0,
        100.0,
        "difference",
        None,
        "difference",
        None,
        PidGains(1.0, 0.0, 0.12),
        PidGains(20.0, 0.0, 8.0),
        0.004,
        0.006,
    ),
]


@pytest.mark.parametrize(
    ("f_in", "f_out", "d_in", "filt_in", "d_out", "filt_out", "g_in", "g_out", "tau_in", "tau_lat"),
    CASES,
)
def test_lifted_paths_give_the_multirate_loop_stepped_in_time(
    f_in, f_out, d_in, filt_in, d_out, filt_out, g_in, g_out, tau_in, tau_lat
):
    cascade = _cascade(tau_in, tau_lat, g_in, DigitalController(f_in, d_in, filt_in))
    outer = DigitalController(f_out, d_out, filt_out)
    loop = _loop_of(cascade, g_out, outer)
    assert loop.spectral_radius() < 1
    omega = np.geomspace(0.02, np.pi * f_out, 30)
    ours = _closed_loop_of_paths(cascade_paths(cascade, outer, omega), g_out, 1 / f_out)
    theirs = _closed_loop_of_matrices(loop, omega)
    # Near Nyquist the closed loop falls to 1e-11 of its peak, where the solve of the
    # loop's matrices (about 100 states) keeps absolute, not relative, digits.
    np.testing.assert_allclose(ours, theirs, rtol=1e-8, atol=1e-12 * np.abs(theirs).max())
    # loop_paths hands a sampled cascade to cascade_paths.
    wired = loop_paths(cascade, outer, omega)
    np.testing.assert_array_equal(wired.derivative, cascade_paths(cascade, outer, omega).derivative)


@pytest.mark.parametrize("w", [2.0, 9.0, 40.0])
def test_a_sinusoid_stepped_through_the_multirate_loop(w):
    """Steady amplitude and phase at the outer samples, once the transient has decayed."""
    cascade = _cascade(0.0009, 0.0005, INNER_PD, DigitalController(500.0))
    outer = DigitalController(250.0)
    loop = _loop_of(cascade, OUTER_PD, outer)
    settle = int(np.log(1e-10) / np.log(loop.spectral_radius())) + 1
    k = np.arange(settle + int(20 * 2 * np.pi * 250.0 / w))
    _, y = loop.simulate(np.sin(w * k / 250.0))
    basis = np.stack([np.sin(w * k[settle:] / 250.0), np.cos(w * k[settle:] / 250.0)], axis=1)
    (c_sin, c_cos), *_ = np.linalg.lstsq(basis, y[settle:], rcond=None)
    paths = cascade_paths(cascade, outer, np.array([w]))
    assert complex(c_sin, c_cos) == pytest.approx(
        _closed_loop_of_paths(paths, OUTER_PD, 1 / 250.0)[0], rel=1e-7
    )


def _gain_margin(loop_at, low, nyquist):
    """``1 / |L|`` at the first phase crossover of ``loop_at`` on ``[low, nyquist]``."""
    w = np.geomspace(low, nyquist, 4001)
    phase = np.unwrap(np.angle(loop_at(w)))
    i = int(np.nonzero(phase < -np.pi)[0][0]) - 1

    def error(x):
        return np.unwrap(np.angle(loop_at(np.array([w[i], x]))))[1] + np.pi

    w_pc = brentq(error, w[i], w[i + 1], xtol=1e-14 * w[i])
    return 1 / abs(loop_at(np.array([w_pc]))[0])


@pytest.mark.parametrize(
    ("f_in", "f_out", "d_in", "d_out", "tau_in", "tau_lat"),
    [
        (500.0, 250.0, "measured", "measured", 0.0009, 0.0005),
        (1000.0, 250.0, "difference", "difference", 0.03, 0.0123),
        (1000.0, 50.0, "measured", "difference", 0.0021, 0.0314),
    ],
)
def test_gains_scaled_by_the_gain_margin_put_the_multirate_loop_on_its_boundary(
    f_in, f_out, d_in, d_out, tau_in, tau_lat
):
    inner_gains = INNER_PD if tau_in < 0.01 else PidGains(0.5, 0.0, 0.06)
    cascade = _cascade(tau_in, tau_lat, inner_gains, DigitalController(f_in, d_in))
    outer = DigitalController(f_out, d_out)
    shape = PidGains(1.0, 0.0, 0.3)

    def loop_at(w):
        return _open_loop(cascade_paths(cascade, outer, w), shape)

    gm = _gain_margin(loop_at, 0.05, np.pi * f_out)

    def radius(scale):
        gains = PidGains(shape.kp * scale, 0.0, shape.kd * scale)
        return _loop_of(cascade, gains, outer).spectral_radius() - 1

    boundary = brentq(radius, 0.5 * gm, 2 * gm, xtol=1e-12 * gm)
    assert boundary == pytest.approx(gm, rel=1e-7)


def test_faster_controllers_converge_to_the_continuous_cascade():
    """250 Hz and 1 kHz give different paths; each step of 4x in rate cuts the gap ~4x."""
    omega = np.array([0.5, 2.0, 8.0, 25.0])
    continuous = _cascade(0.0009, 0.0005, INNER_PD, CONTINUOUS).frequency_response(omega)
    gaps = []
    for inner_hz, outer_hz in ((1000.0, 250.0), (4000.0, 1000.0), (16000.0, 4000.0)):
        cascade = _cascade(0.0009, 0.0005, INNER_PD, DigitalController(inner_hz))
        paths = cascade_paths(cascade, DigitalController(outer_hz), omega)
        gaps.append(np.max(np.abs(paths.proportional / continuous - 1)))
    assert gaps[0] > 0.02  # a 250 Hz outer hold is not negligible at 25 rad/s
    assert 3.5 < gaps[0] / gaps[1] < 4.5
    assert 3.5 < gaps[1] / gaps[2] < 4.5


def test_a_continuous_inner_loop_is_the_limit_of_fast_sampled_ones():
    omega = np.array([0.5, 5.0, 50.0, 250.0 * np.pi])
    outer = DigitalController(250.0)
    limit = cascade_paths(_cascade(0.0009, 0.0031, INNER_PD, CONTINUOUS), outer, omega)
    gaps = []
    for rate in (2500.0, 10000.0, 40000.0):
        cascade = _cascade(0.0009, 0.0031, INNER_PD, DigitalController(rate))
        gaps.append(
            np.max(np.abs(cascade_paths(cascade, outer, omega).derivative / limit.derivative - 1))
        )
    assert gaps[0] > 3.5 * gaps[1] > 3.5**2 * gaps[2]
    assert gaps[2] < 1e-3


def _periodic_radius(cascade, gains, outer, step):
    """Spectral radius of the periodic loop, both controllers on a fine common ``step``.

    The plant steps exactly at ``step`` (both delays are whole multiples of it); the inner
    PID updates every ``T_i``, the outer every ``T_o`` (first when both fall together), the
    measurement is the lateral state ``tau_lat`` ago. The map over the least common
    period is the loop's monodromy.
    """
    a_in, b_in, _ = cascade.inner.state_space()
    a_lat, b_lat, _ = cascade.outer.state_space()
    a = np.zeros((5, 5))
    a[:3, :3], a[3:, 3:], a[3:, 0] = a_in[0], a_lat[0], b_lat[0]
    b = np.r_[b_in[0], 0.0, 0.0]
    every_in = round(cascade.inner_controller.period_s / step)
    every_out = round(outer.period_s / step)
    back = round(cascade.outer.tau / step)
    rows = _Rows()
    plant = _Plant.allot(rows, a, b, np.zeros(5), step, float(cascade.inner.tau))
    held_u = rows.take(1)
    inner_pid = _Pid.allot(rows, cascade.inner_gains, cascade.inner_controller)
    held_r = rows.take(1)
    queue = rows.take(2 * back)
    outer_pid = _Pid.allot(rows, gains, outer)
    width = rows.size + 2
    updates = plant.step(width, _unit(width, held_u))
    if back:
        updates[queue] = _unit(width, plant.states + 3)
        updates[queue + 1] = _unit(width, plant.states + 4)
        for i in range(2, 2 * back):
            updates[queue + i] = _unit(width, queue + i - 2)
    fine = _map(updates, width)
    theta, rate = _unit(width, plant.states), _unit(width, plant.states + 1)
    u, updates = inner_pid.law(width, _unit(width, held_r) - theta, theta, rate)
    updates[held_u] = u
    inner_update = _map(updates, width)
    y = _unit(width, queue + 2 * back - 2) if back else _unit(width, plant.states + 3)
    v = _unit(width, queue + 2 * back - 1) if back else _unit(width, plant.states + 4)
    command, updates = outer_pid.law(width, _unit(width, rows.size) - y, y, v)
    updates[held_r] = command
    outer_update = _map(updates, width)
    m = np.eye(width)
    for j in range(math.lcm(every_in, every_out)):
        if j % every_out == 0:
            m = outer_update @ m
        if j % every_in == 0:
            m = inner_update @ m
        m = fine @ m
    size = rows.size
    return float(np.max(np.abs(np.linalg.eigvals(m[:size, :size]))))


@pytest.mark.parametrize(
    ("inner_ms", "outer_ms", "rel"),
    [(1.0, 4.0, 1e-9), (1.0, 3.7, 3e-3), (1.0, 2.5, 5e-3), (2.0, 4.6, 3e-3)],
)
def test_a_non_integer_ratio_is_approximated_by_its_average(inner_ms, outer_ms, rel):
    """The gain margin of the averaged paths against the periodic loop's boundary.

    A whole ratio (4) is exact, which checks the periodic loop itself; 3.7, 2.5 and 2.3
    are the average's approximation (measured: 0.04 %, 0.2 %, 0.08 %).
    """
    cascade = _cascade(0.0012, 0.0015, INNER_PD, DigitalController(1000.0 / inner_ms))
    outer = DigitalController(1000.0 / outer_ms)
    shape = PidGains(3.0, 0.0, 2.0)
    omega = controller_grid(cascade, outer)
    gm = _gain_margin(
        lambda w: _open_loop(cascade_paths(cascade, outer, w), shape), omega[0], omega[-1]
    )
    scaled = [PidGains(shape.kp * s, 0.0, shape.kd * s) for s in (gm * (1 - rel), gm * (1 + rel))]
    below, above = (_periodic_radius(cascade, g, outer, 1e-4) for g in scaled)
    assert below < 1 < above


def test_the_average_is_the_exact_lift_with_a_pickup_half_an_inner_sample_late():
    """At a whole ratio the average differs from the exact lift by ``e^{-j w T_i / 2}``."""
    cascade = _cascade(0.0012, 0.0015, INNER_PD, DigitalController(1000.0))
    omega = np.array([1.0, 5.0, 20.0, 100.0, 400.0])
    exact, _ = _lifted(cascade, 0.004, 4, omega)
    average, _ = _averaged(cascade, 0.004, omega)
    late = np.exp(-0.5j * omega * 1e-3)
    # Second order in w T_i: the pickup's spread over the inner sample.
    assert np.all(np.abs(average / exact - late) <= (omega * 1e-3) ** 2 / 4)


def test_bad_cascades_are_refused():
    omega = np.array([1.0, 10.0])
    fast_outer = _cascade(0.0009, 0.0005, INNER_PD, DigitalController(250.0))
    with pytest.raises(SpecError, match="faster than the inner"):
        cascade_paths(fast_outer, DigitalController(500.0), omega)
    with pytest.raises(SpecError, match="sampled outer"):
        cascade_paths(fast_outer, CONTINUOUS, omega)
    with pytest.raises(SpecError, match="sampled outer"):
        loop_paths(fast_outer, CONTINUOUS, omega)
    with pytest.raises(ResourceLimitError):
        cascade_paths(
            _cascade(0.0009, 0.0005, INNER_PD, DigitalController(1e5)),
            DigitalController(10.0),
            omega,
        )
    # The continuous inner PD of the QDrone is unstable with a 30 ms delay at 1 kHz.
    unstable = _cascade(0.03, 0.0005, INNER_PD, DigitalController(1000.0))
    assert inner_spectral_radius(unstable) > 1
    with pytest.raises(UnstableLoopError, match="inner loop is unstable"):
        cascade_paths(unstable, DigitalController(250.0), omega)
    with pytest.raises(SpecError, match="whole number"):
        _loop_of(
            _cascade(0.0009, 0.0005, INNER_PD, DigitalController(1000.0)),
            OUTER_PD,
            DigitalController(300.0),
        )
