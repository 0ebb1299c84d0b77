"""Margins of the loop as a digital controller flies it, against independent routes.

python-control's margins of the discretised loop (c2d, zero-order hold, a whole number of
samples of delay), and the discrete closed loop's own eigenvalues: gains scaled by the
gain margin put the sampled closed loop on the stability boundary.
"""

from __future__ import annotations

import control
import numpy as np
import pytest

from dnnmrft_cli.plant.controller import PidGains
from dnnmrft_cli.plant.digital import DigitalController
from dnnmrft_cli.plant.models import InnerProcess, LateralProcess
from dnnmrft_cli.tuning.loop import GriddedLoop
from dnnmrft_cli.tuning.margins import stability_margins

QDRONE_ROLL = {"K": 68.0, "T_prop": 0.064, "T1": 0.2494}
INNER_PD = PidGains(1.5102, 0.0, 0.17045)


def _discrete_loop(process: InnerProcess, gains: PidGains, rate_hz: float, derivative: str):
    """``L(z)`` from python-control's c2d of the output and rate paths, combined per ``z``.

    The factors are evaluated one by one: their product as one transfer function of
    order 11 loses the cancellations at ``z = 1`` in floating point.
    """
    period = 1.0 / rate_hz
    den = np.polymul([1.0, 0.0], np.polymul([process.T_prop, 1.0], [process.T1, 1.0]))
    y = control.sample_system(control.tf([process.K], den), period, "zoh")
    rate = control.sample_system(control.tf([process.K, 0.0], den), period, "zoh")
    steps = round(process.tau / period)

    def loop(z):
        out, measured = y(z), rate(z)
        d_path = measured if derivative == "measured" else (1 - 1 / z) / period * out
        i_path = period / (z - 1) * out
        return z**-steps * (gains.kp * out + gains.ki * i_path + gains.kd * d_path)

    return loop


def _brute_force_margins(loop, rate_hz):
    """GM and PM of python-control's discrete loop on a dense grid of ``w T`` in (0, pi]."""
    theta = np.linspace(1e-4, np.pi, 400_001)
    response = loop(np.exp(1j * theta))
    phase = np.unwrap(np.angle(response))
    gain = np.abs(response)
    # phase crossovers: the phase passes -pi - 2 pi k (and at pi, where L is real)
    level = np.floor((phase + np.pi) / (2 * np.pi))
    hit = np.nonzero(np.diff(level) != 0)[0]
    # the gain at the crossing, interpolated in log between the two samples around it
    target = -np.pi + 2 * np.pi * np.maximum(level[hit], level[hit + 1])
    frac = (phase[hit] - target) / (phase[hit] - phase[hit + 1])
    at = np.exp(np.log(gain[hit]) + frac * np.log(gain[hit + 1] / gain[hit]))
    gm = float(np.min(1.0 / at)) if hit.size else np.inf
    cross = np.nonzero(np.diff(np.sign(gain - 1.0)) != 0)[0]
    pm = min(np.degrees((phase[i] + np.pi) % (2 * np.pi)) for i in cross)
    return gm, pm, theta[hit[0]] * rate_hz if hit.size else np.nan


@pytest.mark.parametrize(
    ("rate_hz", "derivative", "ki"),
    [(250.0, "measured", 0.0), (500.0, "difference", 0.0), (1000.0, "measured", 0.4)],
)
def test_sampled_margins_agree_with_python_controls_discrete_loop(rate_hz, derivative, ki):
    process = InnerProcess(**QDRONE_ROLL, tau=1 / rate_hz)
    gains = PidGains(INNER_PD.kp, ki, INNER_PD.kd)
    ours = stability_margins(
        GriddedLoop(process, controller=DigitalController(rate_hz, derivative)), gains
    )
    gm, pm, w_pc = _brute_force_margins(
        _discrete_loop(process, gains, rate_hz, derivative), rate_hz
    )
    assert ours.stable
    assert ours.gain_margin == pytest.approx(gm, rel=1e-4)
    assert ours.phase_margin_deg == pytest.approx(pm, abs=0.01)
    assert ours.phase_crossover_rad_s == pytest.approx(w_pc, rel=1e-3)


@pytest.mark.parametrize("derivative", ["measured", "difference"])
def test_gains_scaled_by_the_gain_margin_sit_on_the_sampled_stability_boundary(derivative):
    rate = 250.0
    process = InnerProcess(**QDRONE_ROLL, tau=0.0023)  # a fractional delay
    controller = DigitalController(rate, derivative)
    margins = stability_margins(GriddedLoop(process, controller=controller), INNER_PD)
    radius = []
    for factor in (0.99, 1.01):
        k = factor * margins.gain_margin
        loop = _closed_loop_matrix(
            process, PidGains(k * INNER_PD.kp, 0.0, k * INNER_PD.kd), rate, derivative
        )
        radius.append(np.max(np.abs(np.linalg.eigvals(loop))))
    assert radius[0] < 1.0 < radius[1]


def _closed_loop_matrix(process, gains, rate, derivative):
    """State matrix of the sampled loop: exact ZOH with the fractional delay, law stepped."""
    from dnnmrft_cli.plant.discretisation import zoh_discretise

    a_p, b_p = zoh_discretise(process, 1.0 / rate).augmented(0)
    n = a_p.shape[0]
    size = n + 1  # + the previous output (for the difference)
    a = np.zeros((size, size))
    a[:n, :n] = a_p
    u = np.zeros(size)
    u[0] -= gains.kp
    if derivative == "measured":
        u[1] -= gains.kd
    else:
        u[0] -= gains.kd * rate
        u[n] += gains.kd * rate
    a[:n] += np.outer(b_p, u)
    a[n, 0] = 1.0
    return a


def test_the_same_gains_lose_margin_at_a_slower_rate():
    process = InnerProcess(**QDRONE_ROLL, tau=0.001)
    gm = [
        stability_margins(
            GriddedLoop(process, controller=DigitalController(f, "difference")), INNER_PD
        ).gain_margin
        for f in (100.0, 250.0, 1000.0, 8000.0, 64000.0)
    ]
    continuous = stability_margins(GriddedLoop(process), INNER_PD).gain_margin
    assert gm == sorted(gm)
    assert gm[-1] == pytest.approx(continuous, rel=0.02)


def test_a_negative_real_loop_at_nyquist_is_a_phase_crossover():
    """A P controller on K/s sampled at T: L(-1) = -K T kp / 2, GM = 2 / (K T kp)."""
    rate, k, kp = 10.0, 5.0, 1.0
    process = LateralProcess(K=k, T2=1e-4, tau=0.0)
    margins = stability_margins(
        GriddedLoop(process, controller=DigitalController(rate)), PidGains(kp)
    )
    # K/(s (T2 s + 1)) with T2 = T / 1000: L(-1) = -K T kp / 2 to about 0.2 %
    assert margins.gain_margin == pytest.approx(2.0 * rate / (k * kp), rel=0.005)
