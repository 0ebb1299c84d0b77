"""`dnnmrft inspect` as a user runs it."""

from __future__ import annotations

import json

import numpy as np
import pytest

from dnnmrft_cli.mrft.law import MrftParameters
from dnnmrft_cli.mrft.simulator import simulate_mrft
from dnnmrft_cli.plant.models import InnerProcess
from tests.cli.test_cli import run_in_process as run
from tests.conftest import real_log

ROLL = InnerProcess(K=68.0, T_prop=0.064, T1=0.2494, tau=0.0009)


def mrft_csv(path, duration, rate=250.0, lead=1.0, marker=True):
    """A roll MRFT (beta -0.73, h 0.06) after `lead` s of hover, logged at `rate`."""
    response = simulate_mrft(ROLL, MrftParameters(beta=-0.73, h=0.06), 1e-3, duration)
    step = round(1000 / rate)
    t = np.concatenate([np.arange(0, lead, 1 / rate), lead + response.t[::step]])
    roll = np.concatenate([np.zeros(t.size - response.t[::step].size), response.y[::step]])
    u = np.concatenate([np.zeros(t.size - response.t[::step].size), response.u[::step]])
    names = ["t", "roll", "u_roll"] + (["mrft"] if marker else [])
    lines = [",".join(names)]
    for k in range(t.size):
        row = [f"{t[k]:.6f}", f"{roll[k]:.8f}", f"{u[k]:.6f}"]
        if marker:
            row.append("roll" if t[k] >= lead else "")
        lines.append(",".join(row))
    path.write_text("\n".join(lines) + "\n")
    return path


def _one_error(result):
    errors = [line for line in result.stderr.splitlines() if line.startswith("error:")]
    assert len(errors) == 1, result.stderr
    assert "Traceback" not in result.stderr
    return errors[0]


@pytest.mark.parametrize("marker", [True, False])
def test_finds_the_simulated_segment(tmp_path, marker):
    path = mrft_csv(tmp_path / "flight.csv", 6.0, marker=marker)
    result = run("inspect", str(path), "--json")
    assert result.returncode == 0, result.stderr
    data = json.loads(result.stdout)
    assert data["schema"] == "dnnmrft.inspect/1"
    assert data["format"] == "csv"
    assert {c["name"] for c in data["channels"]} >= {"roll", "u_roll"}
    assert all(set(c) >= {"name", "source", "rate_hz", "samples"} for c in data["channels"])
    (segment,) = data["segments"]
    assert segment["loop"] == "roll"
    assert segment["h"] == pytest.approx(0.06, rel=1e-3)
    assert segment["bias"] == pytest.approx(0.0, abs=1e-4)
    assert segment["beta"] == pytest.approx(-0.73, abs=0.03)
    assert segment["n_cycles"] >= 10
    truth = simulate_mrft(ROLL, MrftParameters(beta=-0.73, h=0.06), 1e-3, 6.0).limit_cycle()
    assert segment["period_s"] == pytest.approx(truth.period_s, rel=0.01)
    assert segment["amplitude"] == pytest.approx(truth.amplitude, rel=0.01)
    assert segment["t_start"] == pytest.approx(1.0, abs=0.05)
    assert set(segment) >= {"t_start", "t_end", "quality"}


def test_table_output(tmp_path):
    result = run("inspect", str(mrft_csv(tmp_path / "f.csv", 4.0)))
    assert result.returncode == 0, result.stderr
    assert "MRFT segments" in result.stdout
    for row in ("start [s]", "period [s]", "beta [-]", "steady cycles [count]", "h [command"):
        assert row in result.stdout
    assert " rad" in result.stdout  # the roll amplitude's unit


@pytest.mark.parametrize(
    ("name", "profile", "reason", "expected"),
    [
        (
            "px4_sample_log_small.ulg",
            "px4",
            "picked from the ULog format",
            {"roll", "pitch", "yaw", "x", "y", "z", "u_roll", "u_thrust"},
        ),
        (
            "ardupilot_test.BIN",
            "ardupilot",
            "picked from the DataFlash format",
            {"roll", "pitch", "yaw", "x", "y", "z", "u_roll", "u_thrust"},
        ),
        (
            # PX4 1.14: trajectory_setpoint holds NaN on the axes it does not control.
            "px4_events_v114.ulg",
            "px4",
            "picked from the ULog format",
            {"roll", "pitch", "yaw", "x", "y", "z", "u_roll", "u_thrust", "a_x", "a_y"}
            | {"x_ref", "vx_ref", "vy_ref", "vz_ref", "ax_ref", "ay_ref", "az_ref"},
        ),
    ],
)
def test_real_logs_without_a_profile(name, profile, reason, expected):
    # No --profile: the profile is picked from the format; no segment is a finding (0).
    result = run("inspect", str(real_log(name)), "--json")
    assert result.returncode == 0, result.stderr
    assert "note: no MRFT segment in" in result.stderr
    data = json.loads(result.stdout)
    assert (data["profile"], data["profile_picked"], data["profile_reason"]) == (
        profile,
        True,
        reason,
    )
    assert {c["name"] for c in data["channels"]} >= expected
    assert data["segments"] == []
    table = run("inspect", str(real_log(name)))
    assert table.returncode == 0, table.stderr
    assert f"profile {profile} ({reason})" in " ".join(table.stdout.split())
    assert "MRFT segments: none" in table.stdout


#: The real logs the folder holds (README.md): each must be there.
REAL_LOGS = ("px4_sample_log_small.ulg", "px4_events_v114.ulg", "ardupilot_test.BIN")


def test_every_real_log_is_read_without_a_profile():
    # Through the installed command in a subprocess: every log of the folder, also
    # one added later, exits 0 (no MRFT segment is a finding) and prints no error.
    from tests.cli.test_cli import run as run_subprocess
    from tests.conftest import real_logs_folder

    folder = real_log(REAL_LOGS[0]).parent
    assert folder == real_logs_folder()
    logs = sorted(p for p in folder.iterdir() if p.is_file() and p.name != "README.md")
    assert {p.name for p in logs} >= set(REAL_LOGS)
    for log in logs:
        result = run_subprocess("inspect", str(log))
        assert result.returncode == 0, f"{log.name}: {result.stderr}"
        assert "error:" not in result.stderr
        assert "note: no MRFT segment in" in result.stderr


def test_the_px4_114_set_points_keep_their_finite_samples():
    # Compared with pyulog's own arrays: NaN samples (uncontrolled axes) dropped, every
    # finite one kept with its value and time; none of it is worth a note.
    from pyulog import ULog

    path = real_log("px4_events_v114.ulg")
    result = run("inspect", str(path), "--json")
    assert result.returncode == 0, result.stderr
    assert "note: channel" not in result.stderr
    samples = {c["name"]: c for c in json.loads(result.stdout)["channels"]}
    from dnnmrft_cli.logs.extract import read_log
    from dnnmrft_cli.logs.profiles import load_profile

    data = read_log(str(path), load_profile("px4"))
    log = ULog(str(path))
    (setpoint,) = [d for d in log.data_list if d.name == "trajectory_setpoint"]
    stamps = setpoint.data["timestamp"].astype(np.int64)
    fields = {"vx_ref": ("velocity[0]", 1), "vy_ref": ("velocity[1]", 1),
              "vz_ref": ("velocity[2]", -1), "ax_ref": ("acceleration[0]", 1),
              "ay_ref": ("acceleration[1]", 1), "az_ref": ("acceleration[2]", -1)}  # fmt: skip
    dropped = 0
    for name, (column, sign) in fields.items():
        raw = setpoint.data[column].astype(float)
        finite = np.isfinite(raw)
        dropped += int(np.count_nonzero(~finite))
        channel = data.channels[name]
        np.testing.assert_array_equal(channel.values, sign * raw[finite])
        t = (stamps[finite] - log.start_timestamp) * 1e-6  # pyulog's start [us]
        np.testing.assert_allclose(channel.t, t, rtol=0, atol=1e-9)
        assert samples[name]["samples"] == int(np.count_nonzero(finite))
    assert dropped == 50 + 50 + 3 + 50  # vx, vy, vz, az: NaN where not controlled
    for name in ("x_ref", "y_ref", "z_ref"):  # vehicle_local_position_setpoint: NaN too
        assert 0 < data.channels[name].samples < data.channels["x"].samples


def test_ardupilot_sources_show_sign_and_unit_conversion():
    result = run("inspect", str(real_log("ardupilot_test.BIN")), "--json")
    sources = {c["name"]: c["source"] for c in json.loads(result.stdout)["channels"]}
    assert sources["z"] == "-NKF1:PD"
    assert sources["roll"] == "ATT:Roll deg->rad"
    table = run("inspect", str(real_log("ardupilot_test.BIN"))).stdout
    assert "-NKF1:PD" in table
    assert "ATT:Roll deg->rad" in table


def test_rate_column_is_the_median_rate_beside_samples_over_span(tmp_path):
    # roll at 250 Hz for 3 s; its set-point only every 0.5 s: 7 samples over 3 s, median 2 Hz
    # (a mean rate over the log's span would read as 2.3 Hz; a set-point's NaN is no sample).
    t = np.arange(0, 3.0 + 1e-9, 0.004)
    lines = ["t,roll,u_roll,roll_ref"]
    for k, a in enumerate(t):
        ref = f"{a:.3f}" if k % 125 == 0 else "nan"
        lines.append(f"{a:.4f},{0.01 * np.sin(a):.6f},{0.02 * np.cos(a):.6f},{ref}")
    path = tmp_path / "sparse.csv"
    path.write_text("\n".join(lines) + "\n")
    result = run("inspect", str(path), "--json")
    assert result.returncode == 0, result.stderr
    channels = {c["name"]: c for c in json.loads(result.stdout)["channels"]}
    assert channels["roll_ref"]["samples"] == 7
    assert channels["roll_ref"]["median_rate_hz"] == pytest.approx(2.0)
    assert channels["roll_ref"]["duration_s"] == pytest.approx(3.0)
    assert channels["roll"]["median_rate_hz"] == pytest.approx(250.0)
    table = run("inspect", str(path)).stdout
    assert "median rate [Hz]" in table
    assert "samples/span [s]" in table
    assert "7 / 3.0" in table
    assert "751 / 3.0" in table


def test_too_few_cycles(tmp_path):
    path = mrft_csv(tmp_path / "short.csv", 0.6)
    result = run("inspect", str(path), "--json")
    assert result.returncode == 0, result.stderr
    assert "note: no MRFT segment has 3 steady cycles (roll" in result.stderr
    (segment,) = json.loads(result.stdout)["segments"]
    assert segment["quality"]["too_few_cycles"] is True


def test_normal_flight_has_no_segment(tmp_path):
    t = np.arange(0, 5, 0.004)
    path = tmp_path / "hover.csv"
    path.write_text(
        "t,roll,u_roll\n"
        + "\n".join(f"{a:.4f},{0.01 * np.sin(a):.6f},{0.02 * np.cos(3 * a):.6f}" for a in t)
    )
    result = run("inspect", str(path))
    assert result.returncode == 0, result.stderr
    assert "MRFT segments: none" in result.stdout
    assert "note: no MRFT segment in" in result.stderr
    assert "profile dnnmrft (the default: no autopilot format or MAVROS topics)" in " ".join(
        result.stdout.split()
    )
    data = json.loads(run("inspect", str(path), "--json").stdout)
    assert data["segments"] == []
    assert data["profile"] == "dnnmrft"


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda p: p.write_bytes(b""), "is empty"),
        (lambda p: p.mkdir(), "not a ROS2 bag"),
        (lambda p: p.write_bytes(b"ULog\x01\x12\x35\x01garbage"), ""),
        (lambda p: p.write_bytes(b"\xa3\x95\x80\x00\x00"), ""),
        (lambda p: p.write_bytes(b"#ROSBAG V2.0\n\x00\x01\x02"), ""),
        (lambda p: p.write_bytes(b"\x89MCAP0\r\n\x00\x01"), ""),
        (lambda p: p.write_text("t,roll,u_roll\n0,1,0\n0.2,1,0\n0.1,1,0\n"), "backwards"),
        (lambda p: p.write_text("t,roll,u_roll\n0,1,0\n0.1,1,0\n0.1,1,0\n"), "duplicate"),
        (lambda p: p.write_text("t,speed,rpm\n0,1,0\n0.1,1,0\n"), "finds none of its channels"),
    ],
)
def test_bad_logs_are_one_line(tmp_path, make, message):
    path = tmp_path / "log"
    make(path)
    result = run("inspect", str(path))
    assert result.returncode == 2, result.stdout
    assert message in _one_error(result)


def test_nan_in_a_measured_column_is_a_note_naming_it(tmp_path):
    path = tmp_path / "gap.csv"
    path.write_text("t,roll,u_roll,u_pitch\n0,1,0,nan\n0.1,nan,0,nan\n0.2,1,0,nan\n")
    result = run("inspect", str(path), "--json")
    assert result.returncode == 0, result.stderr
    notes = [line for line in result.stderr.splitlines() if line.startswith("note: channel")]
    gap = (
        "note: channel roll (CSV column roll): 1 of 3 samples NaN or infinite, the first at "
        "t = 0.100 s; dropped (the channel has gaps there)"
    )
    never = (
        "note: channel u_pitch (CSV column u_pitch) has no finite sample (3 NaN or infinite): "
        "left out, as if not logged"
    )
    assert notes == [gap, never]
    channels = {c["name"]: c for c in json.loads(result.stdout)["channels"]}
    assert channels["roll"]["samples"] == 2
    assert "u_pitch" not in channels
    quiet = run("inspect", str(path), "--quiet")
    assert quiet.returncode == 0
    assert "note:" not in quiet.stderr


def test_user_profile_naming_missing_topics(tmp_path):
    log = mrft_csv(tmp_path / "f.csv", 2.0)
    good = tmp_path / "good.toml"
    good.write_text("[csv.channels]\nroll = { field = 'roll' }\nu_roll = { field = 'u_roll' }\n")
    assert run("inspect", str(log), "--profile", str(good)).returncode == 0
    bad = tmp_path / "bad.toml"
    bad.write_text("[csv.channels]\nroll = { field = 'roll' }\nu_roll = { field = 'torque_x' }\n")
    line = _one_error(run("inspect", str(log), "--profile", str(bad)))
    assert "torque_x" in line
    assert "the log has: roll, u_roll" in line


def test_profile_errors(tmp_path):
    log = mrft_csv(tmp_path / "f.csv", 2.0)
    assert "no profile" in _one_error(run("inspect", str(log), "--profile", "nope"))
    bad = tmp_path / "p.toml"
    bad.write_text("[channels]\nroll = { topic = 'a' }\n")
    assert "'field' is required" in _one_error(run("inspect", str(log), "--profile", str(bad)))
    assert "no such file" in _one_error(run("inspect", str(tmp_path / "missing.bag")))
