"""The log's parameters and the controller rates and derivative forms they imply.

Oracles: logs written by the formats' layouts (binfixtures) and read back by pyulog and
pymavlink as well as by the readers; pyulog's own writer; the real logs in
``../shared/real-logs``; the firmware rules (docs/logs.md, "Controller rates") worked
by hand for the parameters written.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dnnmrft_cli.logs.base import LogError, LogReader
from dnnmrft_cli.logs.controller_rates import (
    ControllerRate,
    command_update_rate,
    controller_rate,
    controller_rates,
)
from dnnmrft_cli.logs.extract import extract, read_log
from dnnmrft_cli.logs.profiles import load_profile, parse_profile
from dnnmrft_cli.logs.registry import open_log
from dnnmrft_cli.loops import LOOP_NAMES
from dnnmrft_cli.plant.digital import DigitalController
from tests.cli.test_cli import run_in_process
from tests.conftest import real_log
from tests.logs.binfixtures import write_dataflash, write_ulog
from tests.logs.test_csv import write_csv

PX4 = load_profile("px4")
ARDUPILOT = load_profile("ardupilot")
DNNMRFT = load_profile("dnnmrft")
#: The same channels without the rates the sample profile states (a rig that says none).
NO_RATES = dataclasses.replace(DNNMRFT, rates_hz={})

START_US = 1_000_000


def _px4_log(tmp_path, parameters, changed=(), rate_hz=800.0, seconds=1.0):
    """A ULog with attitude, torque and acceleration set-points at ``rate_hz``."""
    n = int(seconds * rate_hz)
    t = (START_US + np.arange(n) * (1e6 / rate_hz)).astype(np.uint64)
    phase = np.arange(n) * 0.1
    topics = {
        "vehicle_attitude": {"q": np.tile(np.float32([1, 0, 0, 0]), (n, 1))},
        "vehicle_torque_setpoint": {
            "xyz": np.stack([np.sin(phase), np.cos(phase), np.sin(2 * phase)], 1).astype(np.float32)
        },
        "vehicle_local_position_setpoint": {
            "acceleration": np.stack([np.sin(phase)] * 3, 1).astype(np.float32)
        },
    }
    return write_ulog(
        tmp_path / "flight.ulg",
        topics,
        t,
        parameters=parameters,
        changed_parameters=changed,
    )


def _parm(names, values, times_us):
    return {
        "PARM": {
            "TimeUS": np.asarray(times_us, dtype=np.uint64),
            "Name": list(names),
            "Value": np.asarray(values, dtype=np.float32),
        }
    }


def _ardupilot_log(tmp_path, names, values, times_us=None, rate_hz=400.0, seconds=1.0):
    """A DataFlash log with PARM records and RATE commands at ``rate_hz``."""
    n = int(seconds * rate_hz)
    t = START_US + np.arange(n) * (1e6 / rate_hz)
    phase = np.arange(n) * 0.1
    times = times_us if times_us is not None else [START_US - 1000 + k for k in range(len(names))]
    messages = {
        **_parm(names, values, times),
        "RATE": {
            "TimeUS": t.astype(np.uint64),
            "ROut": np.sin(phase),
            "POut": np.cos(phase),
            "YOut": np.sin(2 * phase),
            "AOut": 0.5 + 0.1 * np.sin(phase),
        },
    }
    formats = {"PARM": "QNf", "RATE": "Qffff"}
    return write_dataflash(tmp_path / "flight.bin", messages, formats)


# --- the parameters the readers give ------------------------------------------------------


def test_ulog_parameters_read_back_as_pyulog_reads_them(tmp_path):
    import pyulog

    written = {"IMU_GYRO_RATEMAX": 800, "IMU_INTEG_RATE": 250, "MC_ROLL_P": 6.5}
    changed = [(1_200_000, "MC_ROLL_P", 7.25), (1_300_000, "MC_ROLL_P", 7.25)]
    path = _px4_log(tmp_path, written, changed)
    log = read_log(str(path), PX4)
    assert dict(log.parameters) == {k: float(v) for k, v in written.items()}
    assert dict(log.parameters) == {
        k: float(v) for k, v in pyulog.ULog(str(path)).initial_parameters.items()
    }
    # The repeated value is no change; the change is timed from the log's start.
    assert len(log.parameter_changes) == 1
    change = log.parameter_changes[0]
    assert (change.name, change.value) == ("MC_ROLL_P", 7.25)
    assert change.t == pytest.approx((1_200_000 - START_US) * 1e-6, abs=2e-3)
    assert log.parameter("MC_ROLL_P") == 6.5
    assert log.parameter("MC_ROLL_P", t=change.t - 0.01) == 6.5
    assert log.parameter("MC_ROLL_P", t=change.t) == 7.25
    assert log.parameter("NOT_THERE") is None
    with pytest.raises(TypeError):
        log.parameters["MC_ROLL_P"] = 1.0  # type: ignore[index]


def test_pyulogs_own_writer_round_trips_the_parameters(tmp_path):
    import pyulog

    ulog = pyulog.ULog(str(real_log("px4_events_v114.ulg")))
    ulog.initial_parameters["IMU_GYRO_RATEMAX"] = 250
    ulog.initial_parameters["IMU_INTEG_RATE"] = 200
    path = tmp_path / "rewritten.ulg"
    ulog.write_ulog(str(path))
    log = read_log(str(path), PX4)
    assert log.parameters["IMU_GYRO_RATEMAX"] == 250.0
    assert log.parameters["MC_ROLL_P"] == pytest.approx(6.5)
    rates = controller_rates(log, ["roll", "x"])
    assert rates["roll"].rate_hz == 250.0
    assert rates["roll"].proportional_rate_hz == 200.0
    assert rates["x"].rate_hz == pytest.approx(100.0)  # 200 Hz / round(0.01 * 200)


def test_dataflash_parameters_read_back_as_pymavlink_reads_them(tmp_path):
    from pymavlink import mavutil

    names = ["SCHED_LOOP_RATE", "ATC_RAT_RLL_P", "ATC_RAT_RLL_P", "SCHED_LOOP_RATE"]
    values = [400.0, 0.135, 0.15, 400.0]
    times = [START_US - 3000, START_US - 2000, START_US + 500_000, START_US + 600_000]
    path = _ardupilot_log(tmp_path, names, values, times)
    log = read_log(str(path), ARDUPILOT)
    assert dict(log.parameters) == {
        "SCHED_LOOP_RATE": 400.0,
        "ATC_RAT_RLL_P": pytest.approx(0.135),
    }
    assert [(c.name, c.value) for c in log.parameter_changes] == [
        ("ATC_RAT_RLL_P", pytest.approx(0.15))
    ]
    assert log.parameter_changes[0].t == pytest.approx(0.503, abs=1e-6)  # from PARM's start
    reference = mavutil.mavlink_connection(str(path))
    while reference.recv_match(type="PARM") is not None:
        pass
    final = {c.name: c.value for c in log.parameter_changes}
    assert {**log.parameters, **final} == pytest.approx(dict(reference.params))


def test_formats_without_parameters_have_none(tmp_path):
    t = np.arange(0, 1, 0.01)
    path = write_csv(tmp_path / "log.csv", {"t": t, "u_roll": np.sin(t), "roll": t})
    log = read_log(str(path), DNNMRFT)
    assert dict(log.parameters) == {}
    assert log.parameter_changes == ()


def test_parameters_that_cannot_be_read_leave_the_log_readable(tmp_path, monkeypatch):
    path = _px4_log(tmp_path, {"IMU_GYRO_RATEMAX": 800})

    from dnnmrft_cli.logs.ulog import UlogReader

    def broken(self: LogReader) -> None:
        msg = "the parameters are corrupt"
        raise LogError(msg)

    monkeypatch.setattr(UlogReader, "parameters", broken)
    with open_log(path) as reader:
        log = extract(reader, PX4)
    assert "u_roll" in log.channels
    assert dict(log.parameters) == {}
    assert any("the parameters are corrupt" in note for note in log.notes)


def test_a_parm_type_without_values_gives_no_parameters(tmp_path):
    messages = {
        "PARM": {"TimeUS": np.array([START_US], dtype=np.uint64), "Name": ["SCHED_LOOP_RATE"]},
        "RATE": {"TimeUS": np.array([START_US, START_US + 2500]), "ROut": np.array([0.0, 1.0])},
    }
    path = write_dataflash(tmp_path / "odd.bin", messages, {"PARM": "QN", "RATE": "Qf"})
    log = read_log(str(path), ARDUPILOT)
    assert dict(log.parameters) == {}
    assert "u_roll" in log.channels


# --- rates chosen from the parameters ---------------------------------------------------


def test_px4_rates_from_the_parameters(tmp_path):
    parameters = {"IMU_GYRO_RATEMAX": 800, "IMU_INTEG_RATE": 250, "EKF2_PREDICT_US": 10000}
    log = read_log(str(_px4_log(tmp_path, parameters)), PX4)
    rates = controller_rates(log, LOOP_NAMES)
    for loop in ("roll", "pitch", "yaw"):
        assert rates[loop].rate_hz == 800.0
        assert rates[loop].source == "IMU_GYRO_RATEMAX"
        assert rates[loop].proportional_rate_hz == 250.0
        assert rates[loop].warning is None
    # EKF2 gathers round(10 ms * 250 Hz) = round(2.5) = 3 IMU samples (C roundf).
    for loop in ("altitude", "x", "y"):
        assert rates[loop].rate_hz == pytest.approx(250.0 / 3)
        assert rates[loop].parameters == {"IMU_INTEG_RATE": 250.0, "EKF2_PREDICT_US": 10000.0}
    assert all(r.derivative == "measured" for r in rates.values())
    assert all(r.derivative_source == "profile px4" for r in rates.values())


def test_px4_position_rate_without_ekf2_predict_us_is_the_fixed_10_ms(tmp_path):
    log = read_log(str(_px4_log(tmp_path, {"IMU_INTEG_RATE": 200, "IMU_GYRO_RATEMAX": 400})), PX4)
    rate = controller_rates(log, ["z"])["altitude"]
    assert rate.rate_hz == pytest.approx(100.0)
    assert "fixed 10 ms" in rate.source


def test_px4_position_loops_with_another_estimator_fall_back(tmp_path):
    parameters = {"IMU_INTEG_RATE": 200, "IMU_GYRO_RATEMAX": 400, "SYS_MC_EST_GROUP": 1}
    log = read_log(str(_px4_log(tmp_path, parameters)), PX4)
    rate = controller_rates(log, ["x"])["x"]
    assert rate.source == "command updates (a_x)"
    assert rate.rate_hz == pytest.approx(800.0, rel=1e-3)
    assert rate.warning is not None
    assert "SYS_MC_EST_GROUP" in rate.warning
    assert "subsampled" in rate.warning


def test_ardupilot_rates_from_sched_loop_rate(tmp_path):
    log = read_log(str(_ardupilot_log(tmp_path, ["SCHED_LOOP_RATE"], [400.0])), ARDUPILOT)
    rates = controller_rates(log, LOOP_NAMES)
    assert {r.rate_hz for r in rates.values()} == {400.0}
    assert {r.source for r in rates.values()} == {"SCHED_LOOP_RATE"}
    assert all(r.proportional_rate_hz is None for r in rates.values())
    assert rates["roll"].warning is None


def test_ardupilot_fast_rate_thread(tmp_path):
    names = ["SCHED_LOOP_RATE", "FSTRATE_ENABLE", "FSTRATE_DIV", "INS_GYRO_RATE"]
    path = _ardupilot_log(tmp_path, names, [400.0, 1.0, 2.0, 1.0], rate_hz=1000.0)
    rates = controller_rates(read_log(str(path), ARDUPILOT), ["roll", "y"])
    assert rates["roll"].rate_hz == 1000.0  # 2 kHz gyro / 2
    assert rates["roll"].proportional_rate_hz == 400.0
    assert rates["roll"].warning is not None
    assert "FSTRATE_ENABLE" in rates["roll"].warning
    assert rates["y"].rate_hz == 400.0  # the position controller stays in the main loop


def test_ardupilot_loop_rate_is_clamped_as_the_scheduler_does(tmp_path):
    path = _ardupilot_log(tmp_path, ["SCHED_LOOP_RATE"], [20.0], rate_hz=50.0)
    rate = controller_rates(read_log(str(path), ARDUPILOT), ["roll"])["roll"]
    assert rate.rate_hz == 50.0
    assert rate.warning is not None
    assert "outside" in rate.warning


def test_a_rate_parameter_changed_during_the_log_is_named(tmp_path):
    changed = [(START_US + 400_000, "IMU_GYRO_RATEMAX", 400)]
    log = read_log(str(_px4_log(tmp_path, {"IMU_GYRO_RATEMAX": 800}, changed)), PX4)
    rate = controller_rates(log, ["roll"])["roll"]
    assert rate.rate_hz == 800.0
    assert rate.warning is not None
    assert "IMU_GYRO_RATEMAX to 400" in rate.warning
    assert "next boot" in rate.warning


def test_a_command_faster_than_the_parameters_is_named(tmp_path):
    log = read_log(str(_px4_log(tmp_path, {"IMU_GYRO_RATEMAX": 250}, rate_hz=1000.0)), PX4)
    rate = controller_rates(log, ["roll"])["roll"]
    assert rate.rate_hz == 250.0
    assert rate.warning is not None
    assert "faster than the 250 Hz" in rate.warning


# --- the fallbacks ----------------------------------------------------------------------


def test_without_parameters_the_rate_comes_from_the_commands_updates(tmp_path):
    # A 250 Hz controller logged at 1 kHz: each command held for 4 samples.
    t = np.arange(4000) / 1000.0
    held = np.repeat(np.sin(np.arange(1000) * 0.3), 4)
    path = write_csv(tmp_path / "log.csv", {"t": t, "u_roll": held, "roll": 0 * t})
    rate = controller_rates(read_log(str(path), NO_RATES), ["roll"])["roll"]
    assert rate.rate_hz == pytest.approx(250.0, rel=1e-6)
    assert rate.source == "command updates (u_roll)"
    assert rate.warning is not None
    assert "subsampled" in rate.warning
    assert rate.derivative == "measured"
    assert rate.derivative_source == "profile dnnmrft"


def test_a_ulog_without_rate_parameters_says_which_it_lacks(tmp_path):
    log = read_log(str(_px4_log(tmp_path, {"MC_ROLL_P": 6.5}, rate_hz=500.0)), PX4)
    rate = controller_rates(log, ["pitch"])["pitch"]
    assert rate.rate_hz == pytest.approx(500.0, rel=1e-3)
    assert rate.warning is not None
    assert "IMU_GYRO_RATEMAX" in rate.warning


def test_a_profile_rate_and_derivative_are_used_where_the_log_has_no_parameters(tmp_path):
    t = np.arange(0, 1, 0.001)
    path = write_csv(tmp_path / "log.csv", {"t": t, "u_roll": np.sin(40 * t), "roll": t})
    profile = parse_profile(
        {
            "name": "rig",
            "csv": {"channels": {"roll": {"field": "roll"}, "u_roll": {"field": "u_roll"}}},
            "controller": {"rate_hz": {"roll": 500}, "derivative": {"*": "difference"}},
        },
        "rig.toml",
    )
    log = read_log(str(path), profile)
    rates = controller_rates(log, ["roll", "yaw"])
    assert rates["roll"].rate_hz == 500.0
    assert rates["roll"].source == "profile rig"
    assert rates["roll"].warning is None
    assert rates["roll"].derivative == "difference"
    # No command for yaw: continuous, said so.
    assert rates["yaw"].rate_hz is None
    assert rates["yaw"].warning is not None
    assert "u_yaw" in rates["yaw"].warning
    assert rates["yaw"].controller() == DigitalController()


def test_a_profile_without_a_controller_table_gets_the_measured_default():
    profile = parse_profile({"channels": {"roll": {"field": "roll"}}}, "mine.toml")
    rate = controller_rate("roll", format_name="csv", parameters={}, command=None, profile=profile)
    assert rate.derivative == "measured"
    assert rate.derivative_source.startswith("default")


@pytest.mark.parametrize(
    ("controller", "says"),
    [
        ({"derivative": "gyro"}, "not one of measured, difference"),
        ({"derivative": {"rol": "measured"}}, "unknown loop 'rol'"),
        ({"rate_hz": 0.1}, "not a rate"),
        ({"rate_hz": {"z": True}}, "not a rate"),
        ({"rate_hz": {"z": 100, "altitude": 200}}, "given twice"),
        ({"rates": 100}, "unknown key(s) rates"),
        ("fast", "must be a table"),
    ],
)
def test_a_bad_controller_table_is_one_clear_error(controller, says):
    with pytest.raises(LogError) as caught:
        parse_profile({"channels": {"roll": {"field": "roll"}}, "controller": controller}, "p")
    assert says in str(caught.value)


def test_the_built_in_profiles_say_measured():
    for name in ("px4", "ardupilot", "mavros", "dnnmrft"):
        assert load_profile(name).derivative_for("roll") == "measured"


def test_an_unknown_loop_is_the_one_loop_error(tmp_path):
    from dnnmrft_cli.errors import UnknownLoopError

    log = read_log(str(_px4_log(tmp_path, {})), PX4)
    with pytest.raises(UnknownLoopError):
        controller_rates(log, ["rol"])


def test_a_controller_rate_round_trips_through_json(tmp_path):
    log = read_log(str(_px4_log(tmp_path, {"IMU_GYRO_RATEMAX": 800, "IMU_INTEG_RATE": 250})), PX4)
    rate = controller_rates(log, ["roll"])["roll"]
    again = ControllerRate.from_dict(rate.to_dict())
    assert again == rate
    assert again.controller().describe() == "800 Hz, measured derivative"


# --- the update-time estimate ----------------------------------------------------------


@settings(max_examples=60, deadline=None)
@given(
    rate=st.floats(20.0, 2000.0),
    jitter=st.floats(0.0, 0.2),
    every=st.integers(1, 8),
    seed=st.integers(0, 2**31 - 1),
)
def test_the_update_rate_of_a_jittered_subsampled_command(rate, jitter, every, seed):
    """Logged every ``every``-th update with jitter up to ``jitter`` of an update interval.

    Each interval lies within ``every * T +- 2 jitter T``, so the median does too: the
    estimate is the logged rate ``rate / every`` within that bound. A logger that keeps
    every update gives the controller's rate; one that subsamples gives its own (the
    warning's case).
    """
    rng = np.random.default_rng(seed)
    period = 1.0 / rate
    n = 200
    t = (np.arange(n) * every + rng.uniform(-jitter, jitter, n)) * period
    got = command_update_rate(t)
    assert got is not None
    low = 1.0 / ((every + 2 * jitter) * period)
    high = 1.0 / ((every - 2 * jitter) * period)
    assert low * (1 - 1e-9) <= got <= high * (1 + 1e-9)


@settings(max_examples=40, deadline=None)
@given(rate=st.floats(20.0, 1000.0), repeat=st.integers(1, 6), seed=st.integers(0, 2**31 - 1))
def test_a_held_command_logged_faster_gives_the_controllers_rate(rate, repeat, seed):
    rng = np.random.default_rng(seed)
    n = 150
    values = np.repeat(rng.normal(size=n), repeat)
    t = np.arange(n * repeat) / (rate * repeat)
    got = command_update_rate(t, values)
    assert got == pytest.approx(rate, rel=1e-6)


@settings(max_examples=40, deadline=None)
@given(
    rate=st.floats(20.0, 1000.0),
    gaps=st.lists(st.integers(5, 290), max_size=20, unique=True),
    pause=st.floats(0.0, 5.0),
)
def test_gaps_do_not_move_the_median(rate, gaps, pause):
    """Up to 20 dropped samples of 300 and a pause in logging: most intervals stay T."""
    t = np.arange(300) / rate
    t[150:] += pause
    t = np.delete(t, gaps)
    assert command_update_rate(t) == pytest.approx(rate, rel=1e-6)


def test_too_few_updates_give_no_rate():
    assert command_update_rate([0.0, 0.01]) is None
    assert command_update_rate([0.0, 0.01, 0.02], [1.0, 1.0, 1.0]) is None
    assert command_update_rate([]) is None
    with pytest.raises(ValueError, match="3 times for 2 values"):
        command_update_rate([0.0, 1.0, 2.0], [1.0, 2.0])


# --- the real logs ----------------------------------------------------------------------


@pytest.mark.parametrize(
    ("name", "profile", "expected"),
    [
        # PX4 1.14 SITL: rate controller 800 Hz, attitude 250 Hz, EKF2 3 samples of 250 Hz.
        ("px4_events_v114.ulg", PX4, {"roll": 800.0, "yaw": 800.0, "x": 250.0 / 3}),
        # Older PX4: 400 Hz and 200 Hz, EKF2's fixed 10 ms period.
        ("px4_sample_log_small.ulg", PX4, {"pitch": 400.0, "altitude": 100.0}),
        # An ArduPlane excerpt: SCHED_LOOP_RATE 50.
        ("ardupilot_test.BIN", ARDUPILOT, {"roll": 50.0, "altitude": 50.0}),
    ],
)
def test_the_real_logs_rates(name, profile, expected):
    log = read_log(str(real_log(name)), profile)
    rates = controller_rates(log, expected)
    for loop, hz in expected.items():
        assert rates[loop].rate_hz == pytest.approx(hz)
        assert rates[loop].derivative == "measured"


def test_the_real_logs_parameters():
    v114 = read_log(str(real_log("px4_events_v114.ulg")), PX4)
    assert v114.parameters["IMU_GYRO_RATEMAX"] == 800.0
    assert v114.parameters["IMU_INTEG_RATE"] == 250.0
    assert v114.parameters["MC_ROLL_P"] == pytest.approx(6.5)
    assert v114.parameters["MPC_XY_P"] == pytest.approx(0.95)
    sample = read_log(str(real_log("px4_sample_log_small.ulg")), PX4)
    assert sample.parameters["IMU_GYRO_RATEMAX"] == 400.0
    assert "EKF2_PREDICT_US" not in sample.parameters
    plane = read_log(str(real_log("ardupilot_test.BIN")), ARDUPILOT)
    assert plane.parameters["SCHED_LOOP_RATE"] == 50.0
    assert len(plane.parameters) == 809
    # The v1.14 log's commands are logged at 50 Hz, its rate controller runs at 800 Hz:
    # what the update times alone would have said, and why the parameters come first.
    torque = v114.channel("u_roll")
    assert torque is not None
    assert command_update_rate(torque.t, torque.values) == pytest.approx(50.0, rel=1e-3)


@pytest.mark.parametrize(
    "name", ["px4_events_v114.ulg", "px4_sample_log_small.ulg", "ardupilot_test.BIN"]
)
def test_inspect_still_reads_every_real_log(name):
    done = run_in_process("inspect", real_log(name))
    assert done.returncode == 0, done.stderr
    assert "Traceback" not in done.stderr
