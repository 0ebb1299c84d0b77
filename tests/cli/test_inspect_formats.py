"""An MRFT segment simulated with the MRFT simulator, written in every format, found again."""

from __future__ import annotations

import json

import numpy as np
import pytest

from dnnmrft_cli.logs.base import TopicInfo
from dnnmrft_cli.mrft.inspection import inspect_log, pick_profile
from dnnmrft_cli.mrft.law import MrftParameters
from dnnmrft_cli.mrft.simulator import simulate_mrft
from dnnmrft_cli.plant.models import InnerProcess
from tests.cli.test_cli import run_in_process as run
from tests.logs.binfixtures import write_dataflash, write_ulog
from tests.logs.rosfixtures import write_dnnmrft_bag

ROLL = InnerProcess(K=68.0, T_prop=0.064, T1=0.2494, tau=0.0009)
RATE_HZ = 250


@pytest.fixture(scope="module")
def flight():
    """5 s of roll MRFT (beta -0.73, h 0.06) at 1 kHz, logged at 250 Hz, and its truth."""
    response = simulate_mrft(ROLL, MrftParameters(beta=-0.73, h=0.06), 1e-3, 5.0)
    step = 1000 // RATE_HZ
    return response.t[::step], response.y[::step], response.u[::step], response.limit_cycle()


def _quaternions_wxyz(roll):
    return np.stack([np.cos(roll / 2), np.sin(roll / 2), 0 * roll, 0 * roll], axis=1)


def _write(kind, path, t, roll, u):
    if kind == "ulog":
        stamps = (1_000_000 + np.round(t * 1e6)).astype(np.uint64)
        control = np.zeros((t.size, 8), dtype=np.float32)
        control[:, 0] = u
        topics = {
            "vehicle_attitude": {"q": _quaternions_wxyz(roll).astype(np.float32)},
            "actuator_controls_0": {"control": control},
        }
        return write_ulog(path / "flight.ulg", topics, stamps), "px4"
    if kind == "dataflash":
        stamps = (1_000_000 + np.round(t * 1e6)).astype(np.uint64)
        zeros = np.zeros_like(t)
        messages = {
            "ATT": {"TimeUS": stamps, "Roll": np.degrees(roll), "Pitch": zeros, "Yaw": zeros},
            "RATE": {"TimeUS": stamps, "ROut": u, "POut": zeros, "YOut": zeros, "AOut": zeros},
        }
        formats = {"ATT": "Qfff", "RATE": "Qffff"}
        return write_dataflash(path / "flight.bin", messages, formats), "ardupilot"
    return write_dnnmrft_bag(path / f"flight-{kind}", kind, t, {"roll": roll, "u_roll": u}), "dnnmrft"


@pytest.mark.parametrize("kind", ["rosbag1", "rosbag2-sqlite3", "rosbag2-mcap", "mcap-json", "ulog", "dataflash"])
def test_segment_survives_every_format(kind, tmp_path, flight):
    t, roll, u, truth = flight
    path, profile = _write(kind, tmp_path, t, roll, u)
    report = inspect_log(path, profile)
    (segment,) = report.segments
    assert segment.loop == "roll"
    assert segment.h == pytest.approx(0.06, rel=1e-4)
    assert segment.beta == pytest.approx(-0.73, abs=0.03)
    assert segment.period_s == pytest.approx(truth.period_s, rel=0.01)
    assert segment.amplitude == pytest.approx(truth.amplitude, rel=0.01)
    assert segment.n_cycles >= 10


def test_cli_on_a_bag(tmp_path, flight):
    t, roll, u, _ = flight
    path, _ = _write("rosbag1", tmp_path, t, roll, u)
    result = run("inspect", str(path), "--json")
    assert result.returncode == 0, result.stderr
    data = json.loads(result.stdout)
    assert data["format"] == "rosbag1"
    assert [s["loop"] for s in data["segments"]] == ["roll"]
    roll = {c["source"] for c in data["channels"] if c["name"] == "roll"}
    assert roll == {"/uav/pose:pose.orientation quaternion_roll"}
    assert (data["profile"], data["profile_picked"]) == ("dnnmrft", True)


@pytest.mark.parametrize(("kind", "profile"), [("ulog", "px4"), ("dataflash", "ardupilot")])
def test_profile_picked_from_the_format(kind, profile, tmp_path, flight):
    t, roll, u, truth = flight
    path, _ = _write(kind, tmp_path, t, roll, u)
    report = inspect_log(path)
    assert (report.profile, report.profile_picked) == (profile, True)
    (segment,) = report.segments
    assert segment.period_s == pytest.approx(truth.period_s, rel=0.01)
    given = inspect_log(path, profile)
    assert given.profile_picked is False
    assert given.to_dict()["segments"] == report.to_dict()["segments"]


def test_mavros_topics_pick_the_mavros_profile(tmp_path):
    from tests.logs.rosfixtures import typestore_for, write_records
    from tests.logs.test_rosbag import MAVROS_MSGS, mavros_records

    records, _ = mavros_records()
    path = write_records(
        tmp_path / "mavros.bag", "rosbag1", records, typestore=typestore_for("rosbag1", MAVROS_MSGS)
    )
    report = inspect_log(path)
    assert (report.profile, report.profile_picked) == ("mavros", True)
    assert report.profile_reason == "picked from the MAVROS topics"
    assert {"u_roll", "roll"} <= {c.name for c in report.channels}


def test_pick_profile_needs_a_ros_log_for_mavros():
    topic = [TopicInfo("/mavros/local_position/pose", "geometry_msgs/msg/PoseStamped", 5, 50.0)]
    assert pick_profile("rosbag2", topic)[0] == "mavros"
    assert pick_profile("rosbag2", [TopicInfo("/uav/pose", "x", 5, 50.0)])[0] == "dnnmrft"
    assert pick_profile("csv", topic)[0] == "dnnmrft"  # a CSV column so named is no MAVROS
    assert pick_profile("ulog", topic)[0] == "px4"
    assert pick_profile("dataflash", [])[0] == "ardupilot"
