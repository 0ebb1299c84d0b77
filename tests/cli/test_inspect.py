"""`dnnmrft inspect` as a user runs it."""

from __future__ import annotations

import json

import numpy as np
import pytest

from dnnmrft_cli.mrft.law import MrftParameters
from dnnmrft_cli.mrft.simulator import simulate_mrft
from dnnmrft_cli.plant.models import InnerProcess
from tests.cli.test_cli import run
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
    assert "roll" in result.stdout


@pytest.mark.parametrize(
    ("name", "profile", "expected"),
    [
        (
            "px4_sample_log_small.ulg",
            "px4",
            {"roll", "pitch", "yaw", "x", "y", "z", "u_roll", "u_thrust"},
        ),
        (
            "ardupilot_test.BIN",
            "ardupilot",
            {"roll", "pitch", "yaw", "x", "y", "z", "u_roll", "u_thrust"},
        ),
    ],
)
def test_real_logs_hold_no_mrft_segment(name, profile, expected):
    result = run("inspect", str(real_log(name)), "--profile", profile, "--json")
    assert result.returncode == 2
    assert "no MRFT segment" in _one_error(result)
    data = json.loads(result.stdout)
    assert {c["name"] for c in data["channels"]} >= expected
    assert data["segments"] == []


def test_too_few_cycles(tmp_path):
    path = mrft_csv(tmp_path / "short.csv", 0.6)
    result = run("inspect", str(path), "--json")
    assert result.returncode == 2
    assert "steady cycles" in _one_error(result)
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
    assert result.returncode == 2
    assert "no MRFT segment" in _one_error(result)


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda p: p.write_bytes(b""), "is empty"),
        (lambda p: p.mkdir(), "not a ROS2 bag"),
        (lambda p: p.write_bytes(b"ULog\x01\x12\x35\x01garbage"), ""),
        (lambda p: p.write_bytes(b"\xa3\x95\x80\x00\x00"), ""),
        (lambda p: p.write_bytes(b"#ROSBAG V2.0\n\x00\x01\x02"), ""),
        (lambda p: p.write_bytes(b"\x89MCAP0\r\n\x00\x01"), ""),
        (lambda p: p.write_text("t,roll,u_roll\n0,1,0\n0.1,nan,0\n0.2,1,0\n"), "NaN"),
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
