"""MRFT limit cycles in simulation, against exact solutions and the DF (Eqs. hb, mrft_df)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import brentq

from dnnmrft_cli.errors import PhysicalRangeError
from dnnmrft_cli.mrft.describing_function import predict_limit_cycle
from dnnmrft_cli.mrft.law import MrftParameters
from dnnmrft_cli.mrft.simulator import MrftResponse, simulate_mrft
from dnnmrft_cli.plant.cascade import LateralCascade
from dnnmrft_cli.plant.controller import PidGains
from dnnmrft_cli.plant.discretisation import zoh_discretise
from dnnmrft_cli.plant.models import InnerProcess, LateralProcess

DT = 1e-3
QDRONE_ROLL = (68.0, 0.064, 0.2494, 0.0009)
# QDrone roll, the middle and the slow corner of D_att (T_prop, T1, tau in seconds).
SOIPTD = [QDRONE_ROLL, (5.0, 0.1, 1.0, 0.01), (10.0, 0.3, 2.0, 0.03)]
ROLL_GAINS = PidGains(kp=0.4, ki=0.0, kd=0.06)  # phase margin 39 deg on the QDrone roll


def inner(k: float, t_prop: float, t1: float, tau: float) -> InnerProcess:
    return InnerProcess(K=k, T_prop=t_prop, T1=t1, tau=tau)


def batch(rows: list[tuple[float, float, float, float]]) -> InnerProcess:
    k, t_prop, t1, tau = (np.array(col) for col in zip(*rows, strict=True))
    return InnerProcess(K=k, T_prop=t_prop, T1=t1, tau=tau)


def exact_cycle(process: InnerProcess, beta: float, h: float, guess: float) -> tuple[float, float]:
    """Exact symmetric MRFT cycle (period, amplitude) from the full Fourier series.

    For a square wave u of period T (+h on [0, T/2)), the periodic output is
    ``sum over odd k of 4h/(pi k) |G(jkW)| sin(kWt + arg G(jkW))``; the cycle is the T at
    which the error ``e = -y`` at the switch, ``t = T/2``, is ``-beta`` times its maximum
    over the +h half (all harmonics kept, continuous time).
    """
    k = np.arange(1, 402, 2)

    def output(period: float) -> np.ndarray:
        w = 2 * np.pi / period
        g = process.frequency_response(k * w)
        t = np.linspace(0, period / 2, 4001)
        weights = 4 * h / (np.pi * k) * np.abs(g)
        return (weights[:, None] * np.sin(np.outer(k, w * t) + np.angle(g)[:, None])).sum(axis=0)

    def residual(period: float) -> float:
        e = -output(period)
        return float(e[-1] + beta * e.max())

    period = brentq(residual, 0.95 * guess, 1.2 * guess, xtol=1e-9)
    return period, float(np.abs(output(period)).max())


def deviation(measured: object, predicted: object) -> np.ndarray:
    return np.asarray(measured) / np.asarray(predicted) - 1.0


@pytest.mark.parametrize("beta", [0.0, -0.5, -0.73, 0.4])
def test_integrator_with_delay_matches_its_exact_cycle(beta: float) -> None:
    # K e^{-Ls}/s (T2 at its physical floor, 0.1 ms, a tenth of a step): the output is a
    # triangle with slopes +-Kh, so the MRFT cycle is exact: amplitude K h L / (1 - beta),
    # period 4 L / (1 - beta). Sampling adds at most one step of delay per switch.
    gain, delay, h = 2.0, 0.1, 0.5
    process = LateralProcess(K=gain, T2=1e-4, tau=delay)  # T2 at its physical floor
    cycle = simulate_mrft(process, MrftParameters(beta=beta, h=h), DT, 6.0).limit_cycle()
    period, amplitude = 4 * delay / (1 - beta), gain * h * delay / (1 - beta)
    assert 0 <= cycle.period_s - period <= 4 * DT / (1 - beta) + 1e-9
    assert 0 <= cycle.amplitude - amplitude <= gain * h * DT / (1 - beta) + 1e-9


def test_soiptd_cycles_deviate_from_the_describing_function_as_measured() -> None:
    # Measured at 1 kHz with the flight guards (20 ms hold, 5-sample confirmation):
    # period +6.26, +6.72, +5.65 %; amplitude (half peak-to-peak) +16.4, +16.3, +13.6 %.
    # The DF keeps the first harmonic only; both errors are positive on all three.
    processes = batch(SOIPTD)
    params = MrftParameters(beta=-0.73, h=0.06)
    measured = simulate_mrft(processes, params, DT, 12.0).limit_cycle(settle_s=6.0)
    predicted = predict_limit_cycle(processes, params.beta, params.h)
    period_dev = deviation(measured.period_s, predicted.period_s)
    amplitude_dev = deviation(measured.amplitude, predicted.amplitude)
    assert np.all((period_dev > 0.05) & (period_dev < 0.07)), period_dev
    assert np.all((amplitude_dev > 0.13) & (amplitude_dev < 0.17)), amplitude_dev


def test_soiptd_cycles_match_the_exact_periodic_solution() -> None:
    # Against all harmonics in continuous time the DF's error disappears: what remains
    # is the 1 kHz sampling (about one step of extra delay per switch). Measured:
    # period +0.97, +0.79, +0.20 %; amplitude +2.55, +1.96, +0.51 %. The exact cycle
    # itself lies off the DF by +5.24, +5.88, +5.44 % in period and by +13.5, +14.0,
    # +13.0 % in amplitude.
    processes = batch(SOIPTD)
    params = MrftParameters(beta=-0.73, h=0.06)
    measured = simulate_mrft(processes, params, DT, 12.0).limit_cycle(settle_s=6.0)
    predicted = predict_limit_cycle(processes, params.beta, params.h)
    for i, row in enumerate(SOIPTD):
        guess = float(np.asarray(predicted.period_s)[i])
        period, amplitude = exact_cycle(inner(*row), params.beta, params.h, guess)
        # The DF itself is short by 5.2-5.9 % on the period and 13-14 % on the amplitude.
        assert 0.05 < period / guess - 1 < 0.06
        assert 0.125 < amplitude / float(np.asarray(predicted.amplitude)[i]) - 1 < 0.145
        assert 0 < float(np.asarray(measured.period_s)[i]) / period - 1 < 0.01
        assert 0 < float(np.asarray(measured.amplitude)[i]) / amplitude - 1 < 0.03


@pytest.mark.slow
def test_plain_relay_oscillates_near_the_phase_crossover() -> None:
    # beta = 0 is the Astrom-Hagglund relay: phase -180 deg, amplitude 4 h |G| / pi.
    # Measured: period +3.40, +4.71 %; amplitude +5.37, +7.43 % (the relay's transient
    # on the middle process takes about 20 s to settle).
    rows = [SOIPTD[0], SOIPTD[1]]
    h = 0.06
    measured = simulate_mrft(batch(rows), MrftParameters(beta=0.0, h=h), DT, 30.0).limit_cycle(
        settle_s=20.0
    )
    for i, (k, t_prop, t1, tau) in enumerate(rows):
        w180 = brentq(
            lambda w, a=t_prop, b=t1, d=tau: (
                np.arctan(a * w) + np.arctan(b * w) + d * w - np.pi / 2
            ),
            1e-3,
            1e4,
            xtol=1e-12,
        )
        process = inner(k, t_prop, t1, tau)
        predicted = predict_limit_cycle(process, 0.0, h)
        assert predicted.frequency_rad_s == pytest.approx(w180, rel=1e-9)
        amplitude = 4 * h * abs(process.frequency_response(w180)) / np.pi
        assert 0.03 < float(np.asarray(measured.period_s)[i]) * w180 / (2 * np.pi) - 1 < 0.05
        assert 0.05 < float(np.asarray(measured.amplitude)[i]) / amplitude - 1 < 0.08


def test_batch_equals_each_process_exactly() -> None:
    rows = [SOIPTD[0], (20.0, 0.015, 2.0, 0.0257), (3.0, 0.2, 0.5, 0.0005)]  # delays differ
    params = MrftParameters(beta=-0.73, h=0.06, bias=0.01)
    together = simulate_mrft(batch(rows), params, DT, 2.0, setpoint=np.array([0.0, 0.1, -0.2]))
    for i, row in enumerate(rows):
        alone = simulate_mrft(inner(*row), params, DT, 2.0, setpoint=[0.0, 0.1, -0.2][i])
        np.testing.assert_array_equal(together.y[i], alone.y)
        np.testing.assert_array_equal(together.u[i], alone.u)
        np.testing.assert_array_equal(together.e[i], alone.e)
    assert together.y.shape == (3, 2001)
    assert together.t.shape == (2001,)


def test_loop_replays_through_the_augmented_state_space() -> None:
    # Independent plumbing check: feed the recorded u through the delay-line realisation.
    process = InnerProcess(K=20.0, T_prop=0.05, T1=0.5, tau=0.0123)
    response = simulate_mrft(process, MrftParameters(beta=-0.6, h=0.1, bias=0.02), DT, 1.5)
    a, b = zoh_discretise(process, DT).augmented(0)
    x = np.zeros(a.shape[0])
    replay = np.empty_like(response.y)
    for k, u in enumerate(response.u):
        replay[k] = x[0]
        x = a @ x + b * u
    np.testing.assert_allclose(response.y, replay, rtol=1e-9, atol=1e-9 * np.abs(replay).max())
    np.testing.assert_array_equal(response.e, -response.y)


def test_bias_shifts_u_and_the_integrator_balances_it() -> None:
    h, bias = 0.06, 0.02
    process = inner(*QDRONE_ROLL)
    response = simulate_mrft(process, MrftParameters(beta=-0.73, h=h, bias=bias), DT, 8.0)
    np.testing.assert_array_equal(np.unique(response.u), [bias - h, bias + h])
    # The process integrates its input: over whole steady cycles u averages to zero,
    # so the relay spends (h - bias) / 2h of each cycle at +h.
    rising = np.flatnonzero(np.diff(response.u) > 0) + 1
    start, stop = rising[-6], rising[-1]
    assert abs(np.mean(response.u[start:stop])) < 0.01 * h
    assert np.mean(response.u[start:stop] > bias) == pytest.approx((h - bias) / (2 * h), abs=0.01)
    symmetric = simulate_mrft(process, MrftParameters(beta=-0.73, h=h), DT, 8.0).limit_cycle()
    assert np.isfinite(response.limit_cycle().period_s)
    assert response.limit_cycle().period_s != pytest.approx(symmetric.period_s, rel=1e-3)


def test_hold_time_is_respected_in_the_loop() -> None:
    # The QDrone roll half-cycle is 146 ms; a 200 ms hold stretches it.
    params = MrftParameters(beta=-0.73, h=0.06, hold_time_s=0.2)
    response = simulate_mrft(inner(*QDRONE_ROLL), params, DT, 6.0)
    switches = np.flatnonzero(np.diff(response.u) != 0) + 1
    assert switches.size > 10
    assert np.all(np.diff(response.t[switches]) >= 0.2 - 1e-12)
    assert response.limit_cycle().period_s >= 0.4


def test_cascade_oscillates_near_its_prediction() -> None:
    # Outer MRFT on the lateral process through the PD-closed QDrone roll loop.
    # Measured: period +2.32 %, amplitude +3.16 %.
    cascade = LateralCascade(
        inner(*QDRONE_ROLL), ROLL_GAINS, LateralProcess(K=3.0, T2=1.0, tau=0.02)
    )
    params = MrftParameters(beta=-0.73, h=0.1)
    measured = simulate_mrft(cascade, params, DT, 12.0).limit_cycle(settle_s=6.0)
    predicted = predict_limit_cycle(cascade, params.beta, params.h)
    assert 0 < deviation(measured.period_s, predicted.period_s) < 0.035
    assert 0 < deviation(measured.amplitude, predicted.amplitude) < 0.045


def test_cascade_replays_through_the_closed_inner_loop() -> None:
    # The MRFT output is the inner reference: rebuild the cascade from the delay-line
    # realisations and the PD law, feed it the recorded u, and compare outputs.
    gains = PidGains(kp=0.4, ki=0.5, kd=0.06)
    roll, lateral = inner(*QDRONE_ROLL), LateralProcess(K=3.0, T2=1.0, tau=0.0155)
    response = simulate_mrft(
        LateralCascade(roll, gains, lateral), MrftParameters(beta=-0.73, h=0.1), DT, 2.0
    )
    a_i, b_i = zoh_discretise(roll, DT).augmented(0)
    a_o, b_o = zoh_discretise(lateral, DT).augmented(0)
    xi, xo, integral = np.zeros(a_i.shape[0]), np.zeros(a_o.shape[0]), 0.0
    replay = np.empty_like(response.y)
    for k, r_in in enumerate(response.u):
        replay[k] = xo[0]
        command = gains.kp * (r_in - xi[0]) + gains.ki * integral - gains.kd * xi[1]
        integral += DT * (r_in - xi[0])
        xo = a_o @ xo + b_o * xi[0]
        xi = a_i @ xi + b_i * command
    np.testing.assert_allclose(response.y, replay, rtol=1e-9, atol=1e-9 * np.abs(replay).max())
    assert np.ptp(response.y[1000:]) > 0


def test_batched_cascade_matches_single_cascades() -> None:
    rolls = batch([QDRONE_ROLL, (50.0, 0.05, 0.3, 0.002)])
    lateral = LateralProcess(K=3.0, T2=1.0, tau=0.02)
    params = MrftParameters(beta=-0.73, h=0.1)
    together = simulate_mrft(LateralCascade(rolls, ROLL_GAINS, lateral), params, DT, 1.0)
    for i, row in enumerate([QDRONE_ROLL, (50.0, 0.05, 0.3, 0.002)]):
        alone = simulate_mrft(LateralCascade(inner(*row), ROLL_GAINS, lateral), params, DT, 1.0)
        np.testing.assert_array_equal(together.y[i], alone.y)


def test_setpoint_centres_the_cycle() -> None:
    response = simulate_mrft(inner(*QDRONE_ROLL), MrftParameters(beta=-0.73, h=0.06), DT, 6.0, 0.3)
    tail = response.y[3000:]
    assert (tail.max() + tail.min()) / 2 == pytest.approx(0.3, abs=1e-3)


def test_noise_enters_the_measurement_only_and_is_seeded() -> None:
    process = inner(*QDRONE_ROLL)
    params = MrftParameters(beta=-0.73, h=0.06)
    noise = 2.5e-4  # 1 % of the amplitude
    first = simulate_mrft(process, params, DT, 6.0, noise_std=noise, seed=7)
    again = simulate_mrft(process, params, DT, 6.0, noise_std=noise, seed=7)
    np.testing.assert_array_equal(first.e, again.e)
    measured_noise = -first.e - first.y
    assert np.std(measured_noise) == pytest.approx(noise, rel=0.05)
    assert abs(np.mean(measured_noise)) < 0.1 * noise
    # In-loop noise fakes extrema and threshold crossings: the cycle comes early (about
    # -2 % here; -8 % at 2 % noise, and it breaks up at 5 %).
    clean = simulate_mrft(process, params, DT, 6.0).limit_cycle()
    noisy = first.limit_cycle()
    assert -0.04 < deviation(noisy.period_s, clean.period_s) < 0


def test_limit_cycle_needs_two_rising_edges_and_to_dict() -> None:
    response = simulate_mrft(inner(*QDRONE_ROLL), MrftParameters(beta=-0.73, h=0.06), DT, 0.3)
    assert np.isnan(response.limit_cycle().period_s)
    data = response.to_dict()
    assert set(data) == {"dt", "params", "t", "y", "u", "e"}
    assert len(data["t"]) == 301  # type: ignore[arg-type]
    assert isinstance(response, MrftResponse)


@pytest.mark.parametrize(
    "kwargs",
    [{"dt": 0.0}, {"dt": -1e-3}, {"duration": 1e-4}, {"noise_std": -1.0}, {"dt": float("nan")}],
)
def test_invalid_simulation_settings_raise(kwargs: dict[str, float]) -> None:
    with pytest.raises(PhysicalRangeError):
        simulate_mrft(inner(*QDRONE_ROLL), MrftParameters(beta=-0.73, h=0.06), **kwargs)  # type: ignore[arg-type]


def test_cascade_batches_must_agree() -> None:
    rolls = batch([QDRONE_ROLL, QDRONE_ROLL])
    laterals = LateralProcess(K=np.array([1.0, 2.0, 3.0]), T2=1.0, tau=0.02)
    with pytest.raises(PhysicalRangeError):
        simulate_mrft(LateralCascade(rolls, ROLL_GAINS, laterals), MrftParameters(beta=0.0, h=1.0))
