"""The nonlinear simulator against the linear theory it must reproduce."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from dnnmrft_cli.plant.controller import PidGains
from dnnmrft_cli.sim.flight import fly
from dnnmrft_cli.sim.gains import flight_gains
from dnnmrft_cli.sim.scenario import build_scenario, make_wind
from dnnmrft_cli.sim.simulate import simulate
from dnnmrft_cli.sim.trajectories import Hover
from dnnmrft_cli.sim.vehicle import GRAVITY, GRAVITY_ESTIMATE, PRESETS

QDRONE = PRESETS["qdrone"]
QUIET = replace(
    QDRONE, attitude_noise_rad=0.0, rate_noise_rad_s=0.0, position_noise_m=0.0,
    velocity_noise_m_s=0.0,
)  # fmt: skip


@pytest.fixture(scope="module")
def gains():
    return flight_gains(QDRONE)[0]


@pytest.fixture(scope="module")
def pid_gains():
    return flight_gains(QDRONE, lateral_structure="pd-pid", min_gain_margin=1.5)[0]


def _hold(gains, wind_speed, vehicle=QUIET, seconds=14.0):
    wind = make_wind(wind_speed, "steady", 90.0)  # blowing toward +y
    flight = fly([vehicle], gains, Hover((0.0, 0.0, 1.0), seconds), lead_s=0.0, tail_s=0.0,
                 wind=wind)  # fmt: skip
    assert flight.status == ["ok"]
    late = flight.t > seconds - 3.0
    return flight, late


def test_hover_stays_put(gains):
    flight, late = _hold(gains, 0.0, QDRONE)
    for axis in ("true_x", "true_y", "true_z"):
        ref = {"true_x": 0.0, "true_y": 0.0, "true_z": 1.0}[axis]
        assert np.abs(flight.column(axis)[late] - ref).max() < 2e-3
    assert flight.saturation_s[0] == 0.0


def test_table_ess_pd_pd_offset_under_steady_wind(gains):
    """Seed Table ess, PD_in/PD_out, constant disturbance: a constant offset.

    At rest in a wind ``w`` the drag ``d w`` is balanced by the tilt, ``m g a / a_g``,
    with ``a = kp e`` from the outer PD: ``e = -d w a_g / (m g kp)``.
    """
    w = 1.0
    flight, late = _hold(gains, w)
    d = QUIET.drag_n_s_m[1]
    expected = d * w * GRAVITY_ESTIMATE / (QUIET.mass_kg * GRAVITY * gains.y.kp)
    offset = np.mean(flight.column("true_y")[late])
    assert offset == pytest.approx(expected, rel=0.02)
    assert np.std(flight.column("true_y")[late]) < 0.02 * expected


def test_table_ess_pd_pid_no_offset_under_steady_wind(pid_gains):
    """Seed Table ess, PD_in/PID_out: no steady-state error under a constant disturbance."""
    flight, late = _hold(pid_gains, 1.0, seconds=25.0)
    d = QUIET.drag_n_s_m[1]
    pd_offset = d * GRAVITY_ESTIMATE / (QUIET.mass_kg * GRAVITY * pid_gains.y.kp)
    assert abs(np.mean(flight.column("true_y")[late])) < 0.02 * pd_offset


@pytest.mark.parametrize(
    ("loop", "period_tol", "amplitude_tol"),
    [("roll", 0.005, 0.01), ("pitch", 0.005, 0.01), ("yaw", 0.005, 0.01),
     ("altitude", 0.005, 0.01), ("x", 0.01, 0.02), ("y", 0.01, 0.02)],
)  # fmt: skip
def test_mrft_limit_cycle_is_the_linear_models(gains, loop, period_tol, amplitude_tol):
    """MRFT (beta -0.73) on the nonlinear simulator, noise-free, against the linear
    model of the vehicle run through the package's MRFT simulator at the loop's rate."""
    result = simulate(build_scenario("mrft", loop=loop), QUIET, gains)
    assert result.status == "ok"
    cycle = result.mrft[0]
    assert cycle.cycles >= 6
    assert cycle.beta == pytest.approx(-0.73, abs=0.02)
    assert cycle.period_s == pytest.approx(cycle.model_period_s, rel=period_tol)
    assert cycle.amplitude == pytest.approx(cycle.model_amplitude, rel=amplitude_tol)


def test_payload_change_switches_the_dynamics(gains):
    payload = PRESETS["qdrone-payload"]
    flight = fly([QUIET], gains, Hover((0.0, 0.0, 1.0), 8.0), lead_s=0.0, tail_s=0.0,
                 payload=replace(payload, attitude_noise_rad=0.0, rate_noise_rad_s=0.0,
                                 position_noise_m=0.0, velocity_noise_m_s=0.0),
                 payload_at_s=3.0)  # fmt: skip
    assert flight.status == ["ok"]
    z = flight.column("true_z")
    before = z[(flight.t > 2.0) & (flight.t < 3.0)]
    after = z[flight.t > 7.0]
    # heavier: the PD altitude loop settles lower, by the extra weight over its gain
    droop = (payload.mass_kg - QUIET.mass_kg) / (4 * QUIET.max_rotor_thrust_n) / gains.altitude.kp
    assert np.mean(before) == pytest.approx(1.0, abs=1e-4)
    assert 1.0 - np.mean(after) == pytest.approx(droop * GRAVITY, rel=0.05)


def test_divergence_is_reported_not_measured():
    unstable = replace(flight_gains(QDRONE)[0], roll=PidGains(kp=15.0, kd=0.0),
                       pitch=PidGains(kp=15.0, kd=0.0))  # fmt: skip
    result = simulate(build_scenario("hover", duration_s=6.0), QDRONE, unstable)
    assert result.status != "ok"
    assert result.metrics is None
    assert result.to_dict()["failure_time_s"] < 6.0
    t, channels = result.channels()
    assert t[-1] <= result.to_dict()["failure_time_s"] + 1e-9
    assert np.all(np.isfinite(channels["x"]))


def test_same_seed_same_flight(gains):
    a = simulate(build_scenario("figure8"), QDRONE, gains, seed=7, wind=make_wind(3, "gusty"))
    b = simulate(build_scenario("figure8"), QDRONE, gains, seed=7, wind=make_wind(3, "gusty"))
    c = simulate(build_scenario("figure8"), QDRONE, gains, seed=8, wind=make_wind(3, "gusty"))
    np.testing.assert_array_equal(a.flight.column("x"), b.flight.column("x"))
    assert not np.array_equal(a.flight.column("x"), c.flight.column("x"))


def test_figure_eight_tracks_and_reports_the_seed_metrics(gains):
    result = simulate(build_scenario("figure8"), QDRONE, gains)
    assert result.status == "ok"
    m = result.metrics
    assert m is not None
    assert 0.0 < m.ce_avg < m.rmse_plane < 0.05  # contouring error <= tracking error
    assert m.ce_max < 0.1
    assert m.peak_speed == pytest.approx(3.1, abs=0.2)  # the reference's 3.08 m/s


def test_thrust_limits_are_checked_before_flying(gains):
    from dnnmrft_cli.errors import SpecError

    fast = build_scenario("figure8", lap_s=3.0)
    with pytest.raises(SpecError, match="thrust"):
        simulate(fast, QDRONE, gains)
    result = simulate(fast, QDRONE, gains, allow_saturation=True)
    assert any("thrust" in w for w in result.warnings)


def test_mrft_trim_reads_only_what_was_flown(gains):
    """The altitude relay is centred on the logged trim: same result whatever ran before."""
    first = simulate(build_scenario("mrft", loop="altitude"), QUIET, gains).mrft[0]
    simulate(build_scenario("figure8"), QDRONE, gains)  # leaves other memory behind
    again = simulate(build_scenario("mrft", loop="altitude"), QUIET, gains).mrft[0]
    assert again == first


def test_non_finite_state_ends_the_flight(gains):
    """A vehicle whose state goes NaN is reported as such (the check survives fastmath)."""
    broken = replace(QDRONE, inertia_kg_m2=(1e-300, 1e-300, 1e-300))
    result = simulate(build_scenario("hover", duration_s=2.0), broken, gains)
    assert result.status == "non-finite"
    assert result.metrics is None


def test_mrft_model_is_the_vehicle_that_flew_it(gains):
    payload = PRESETS["qdrone-payload"]
    result = simulate(build_scenario("mrft", loop="roll"), QDRONE, gains, payload=payload,
                      payload_at_s=1.0)  # fmt: skip
    alone = simulate(build_scenario("mrft", loop="roll"), payload, gains)
    assert result.mrft[0].model_period_s == alone.mrft[0].model_period_s
    assert result.mrft[0].period_s == pytest.approx(result.mrft[0].model_period_s, rel=0.02)
    during = simulate(build_scenario("mrft", loop="roll"), QDRONE, gains, payload=payload,
                      payload_at_s=4.0)  # fmt: skip
    assert any("during the roll MRFT" in w for w in during.warnings)


def test_a_crashed_mrft_reports_no_cycle(gains):
    weak = replace(gains, roll=PidGains(kp=15.0, kd=0.0), pitch=PidGains(kp=15.0, kd=0.0))
    result = simulate(build_scenario("mrft", loop="y"), QDRONE, weak)
    assert result.status != "ok"
    assert result.mrft == ()
