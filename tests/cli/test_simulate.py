"""`dnnmrft simulate` as a user runs it: logs every reader opens, metrics, bad input."""

from __future__ import annotations

import json

import numpy as np
import pytest

from dnnmrft_cli.logs.extract import read_log
from dnnmrft_cli.logs.profiles import load_profile
from tests.cli.test_cli import run as run_process
from tests.cli.test_cli import run_here
from tests.cli.test_cli import run_in_process as run


def _one_error(result, *words):
    assert result.returncode == 2, result.stdout + result.stderr
    errors = [line for line in result.stderr.splitlines() if line.startswith("error:")]
    assert len(errors) == 1, result.stderr
    assert "Traceback" not in result.stderr
    for word in words:
        assert word in errors[0], errors[0]


# The bag stays in the default run (it is where the kernel compiles, below); the other
# formats are slow tests.
@pytest.mark.parametrize(
    ("name", "fmt"),
    [("f8.bag", None),
     *(pytest.param(name, fmt, marks=pytest.mark.slow) for name, fmt in
       [("f8.mcap", None), ("f8.csv", None), ("f8_ros2", "ros2-mcap"),
        ("f8_sqlite", "ros2-sqlite3")])],
)  # fmt: skip
def test_figure_eight_log_reads_back(tmp_path, name, fmt):
    out = tmp_path / name
    args = ["simulate", "--scenario", "figure8", "-o", str(out), "--json", "--log-rate", "100"]
    # A real process, as a user runs it. It is also the suite's first flight: numba's
    # first compile of the kernel took 35 s in a fresh process here but 110-150 s inside
    # the pytest process (mostly system time in mmap/munmap), so it happens here.
    result = run_process(*args, *(["--format", fmt] if fmt else []))
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout)
    assert report["status"] == "ok"
    metrics = report["metrics"]
    assert 0 < metrics["ce_avg"] < metrics["rmse_plane"] < 0.05
    data = read_log(str(out), load_profile("dnnmrft"))
    x, x_ref = data.channels["x"], data.channels["x_ref"]
    assert x.values.size == report["log"]["samples"]
    assert np.sqrt(np.mean((x.values - x_ref.values) ** 2)) < 0.05
    assert np.ptp(data.channels["y_ref"].values) == pytest.approx(3.0, abs=1e-3)


@pytest.mark.slow
@pytest.mark.slow
def test_mrft_log_is_found_by_inspect(tmp_path):
    out = tmp_path / "roll.bag"
    result = run("simulate", "--scenario", "mrft", "--loop", "roll", "-o", str(out), "--json")
    assert result.returncode == 0, result.stderr
    cycle = json.loads(result.stdout)["mrft"][0]
    inspected = run("inspect", str(out), "--json")
    assert inspected.returncode == 0, inspected.stderr
    segments = [s for s in json.loads(inspected.stdout)["segments"] if s["loop"] == "roll"]
    assert len(segments) == 1
    assert segments[0]["period_s"] == pytest.approx(cycle["period_s"], rel=0.01)
    assert segments[0]["beta"] == pytest.approx(-0.73, abs=0.03)


@pytest.mark.slow
@pytest.mark.slow
def test_table_output_and_existing_output(tmp_path):
    out = tmp_path / "hover.csv"
    first = run("simulate", "--scenario", "hover", "--duration", "3", "-o", str(out))
    assert first.returncode == 0, first.stderr
    assert "RMSE" in first.stdout
    assert "status" in first.stdout
    before = out.read_bytes()
    again = run("simulate", "--scenario", "hover", "--duration", "4", "-o", str(out))
    _one_error(again, "exists", "--force")
    assert out.read_bytes() == before  # nothing the user had is lost
    forced = run("simulate", "--scenario", "hover", "--duration", "4", "-o", str(out), "--force")
    assert forced.returncode == 0, forced.stderr
    assert out.read_bytes() != before


def test_payload_and_wind_run(tmp_path):
    out = tmp_path / "p.csv"
    result = run(
        "simulate", "--scenario", "figure8", "--lap", "10", "--payload-at", "3", "--wind", "3",
        "--wind-model", "gusty", "-o", str(out), "--json",
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout)
    assert report["payload"] == "qdrone-payload"
    assert report["wind"]["gust_intensity"] > 0


@pytest.mark.slow
@pytest.mark.slow
def test_gains_file_is_used_and_checked(tmp_path):
    ws = tmp_path / "ws"
    tuned = run("tune", "--loop", "y", "--process", "K=1.1516,T2=1.1629,tau=0.0005",
                "--inner", "K=68,T_prop=0.064,T1=0.2494,tau=0.0009", "--workspace", str(ws))  # fmt: skip
    assert tuned.returncode == 0, tuned.stderr
    gains = ws / "tuning" / "y.json"
    ok = run("simulate", "--gains", str(gains), "-o", str(tmp_path / "a.csv"), "--json")
    assert ok.returncode == 0, ok.stderr
    sources = json.loads(ok.stdout)["gain_sources"]
    assert sources["y"].startswith("file:")
    assert sources["x"] == "mirrored"
    other = run("simulate", "--gains", str(gains), "--vehicle", "qdrone-payload",
                "-o", str(tmp_path / "b.csv"))  # fmt: skip
    _one_error(other, "tuned for another")
    # the outer process matches, the inner (roll) one does not
    ws2 = tmp_path / "ws2"
    mixed = run("tune", "--loop", "y", "--process", "K=1.1516,T2=1.1629,tau=0.0005",
                "--inner", "K=37.46,T_prop=0.0498,T1=0.1938,tau=0.014", "--workspace", str(ws2))  # fmt: skip
    assert mixed.returncode == 0, mixed.stderr
    _one_error(run("simulate", "--gains", str(ws2 / "tuning" / "y.json"),
                   "-o", str(tmp_path / "c.csv")), "roll process")  # fmt: skip


def _one_error_here(capsys, *args, words):
    """As :func:`_one_error`, with the command run in this process (no interpreter start)."""
    code, err = run_here(capsys, *args)
    assert code == 2, err
    errors = [line for line in err.splitlines() if line.startswith("error:")]
    assert len(errors) == 1, err
    assert "Traceback" not in err
    for word in words:
        assert word in errors[0], errors[0]


@pytest.mark.parametrize(
    ("args", "words"),
    [
        (["--scenario", "loop-the-loop"], ["unknown scenario"]),
        (["--vehicle", "x500"], ["unknown vehicle"]),
        (["--lap", "3"], ["thrust", "--allow-saturation"]),
        (["--wind-dir", "nan", "--wind", "3"], ["--wind-dir"]),
        (["--seed", "-1"], ["--seed"]),
        (["--scenario", "hover", "--duration", "1e7"], ["longer than"]),
        (["--scenario", "hover", "--duration", "0"], ["duration"]),
        (["--payload-at", "nan"], ["payload"]),
        (["--payload-at", "-5"], ["payload"]),
        (["--plane", "yz", "--size", "3x4", "--lap", "30"], ["ground"]),
        (["--scenario", "mrft", "--loop", "roll", "--h", "5"], ["amplitude"]),
        (["--scenario", "mrft", "--loop", "y", "--h", "50"], ["amplitude"]),
        (["--format", "ulog"], ["unknown log format"]),
        (["--size", "3by2"], ["size"]),
        (["--size", "1e30x1", "--allow-saturation"], ["each size must be in (0, 1000] m"]),
        (["--scenario", "mrft", "--loop", "spin"], ["loop"]),
        (["--wind", "-1"], ["wind"]),
        (["--plane", "xz"], ["plane"]),
        (["--gains", "/nonexistent/y.json"], ["does not exist"]),
    ],
)
def test_bad_input_is_one_line(capsys, tmp_path, args, words):
    _one_error_here(capsys, "simulate", *args, "-o", str(tmp_path / "o.csv"), words=words)
    assert not (tmp_path / "o.csv").exists()


def test_malformed_vehicle_file(capsys, tmp_path):
    bad = tmp_path / "v.toml"
    bad.write_text("mass_kg = [1,\n")
    _one_error_here(capsys, "simulate", "--vehicle", str(bad), "-o", str(tmp_path / "o.csv"),
                    words=["TOML"])  # fmt: skip


def test_an_output_name_over_255_bytes_is_one_error(tmp_path):
    out = tmp_path / ("a" * 300 + ".csv")
    _one_error(run("simulate", "-o", str(out)), "a file name has at most 255")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.slow
def test_outputs_that_are_never_replaced(tmp_path):
    folder = tmp_path / "plain"
    folder.mkdir()
    _one_error(run("simulate", "-o", str(folder), "--force"), "not a ROS2 bag")
    _one_error(run("simulate", "-o", "/dev/null", "--force", "--format", "csv"),
               "not a regular file")  # fmt: skip
    _one_error(run("simulate", "-o", ""), "path")


def test_options_the_scenario_does_not_use_are_warned_about(tmp_path):
    result = run("simulate", "--scenario", "hover", "--lap", "5", "--format", "csv",
                 "-o", str(tmp_path / "h.bag"))  # fmt: skip
    assert result.returncode == 0, result.stderr
    assert "--lap has no effect on the hover scenario" in result.stderr
    assert "suffix says bag" in result.stderr


def test_beyond_thrust_with_allow_saturation_warns_with_the_saturation_time(tmp_path):
    result = run("simulate", "--lap", "4", "-o", str(tmp_path / "o.csv"), "--allow-saturation")
    assert result.returncode == 0, result.stderr
    assert "warning:" in result.stderr
    assert "saturated for" in result.stderr


@pytest.mark.slow
@pytest.mark.slow
def test_steps_and_waypoints(tmp_path):
    steps = run("simulate", "--scenario", "steps", "-o", str(tmp_path / "s.csv"), "--json")
    assert steps.returncode == 0, steps.stderr
    report = json.loads(steps.stdout)
    assert report["status"] == "ok"
    assert report["metrics"]["rmse_3d"] > 0.1  # a step is tracked with a lag, by design
    wp = tmp_path / "wp.csv"
    wp.write_text("t,x,y,z\n0,0,0,1\n3,1,0,1.2\n6,1,1,1\n9,0,0,1\n")
    result = run("simulate", "--scenario", "waypoints", "--waypoints", str(wp),
                 "-o", str(tmp_path / "w.bag"), "--json")  # fmt: skip
    assert result.returncode == 0, result.stderr
    m = json.loads(result.stdout)["metrics"]
    assert m["ce_max"] < 0.01
    assert m["rmse_3d"] < 0.02
    _one_error(run("simulate", "--scenario", "waypoints", "-o", str(tmp_path / "x.csv")),
               "--waypoints")  # fmt: skip
    _one_error(run("simulate", "--tilt-limit", "95", "-o", str(tmp_path / "y.csv")), "tilt")


# -- bad values: each refused with its valid range, exit 2, before anything is flown ---------


@pytest.mark.parametrize(
    ("args", "words"),
    [
        (["--laps", "1000000"], ["number of figure-eight laps must be in [1, 1000]", "--laps"]),
        (["--lap", "1e-6"], ["lap time must be in [1, 900] s", "--lap"]),
        (["--wind", "1e30"], ["wind speed must be in [0, 30] m/s", "--wind"]),
        (["--wind", "nan"], ["wind speed must be in [0, 30] m/s, not nan", "--wind"]),
        (["--log-rate", "inf"], ["log rate must be in [0.1, 20000] Hz, not inf", "--log-rate"]),
        (["--log-rate", "1e4"], ["log rate must be in [0.1, 500] Hz", "--log-rate"]),
        (["--log-rate", "0"], ["log rate must be in [0.1,", "--log-rate"]),
        (["--scenario", "hover", "--duration", "1e-9"],
         ["hover length must be in [2, 900] s, not 1e-09", "--duration"]),
        (["--scenario", "mrft", "--duration", "3"],
         ["MRFT flight length must be in [6, 900] s, not 3", "--duration"]),
        (["--scenario", "hover", "--duration", "1e7"], ["longer than the 900 s", "--duration"]),
        (["--beta", "2"], ["MRFT beta must be in [-0.99, 0.9]", "--beta"]),
        (["--gm", "nan"], ["minimum gain margin must be in [1, 100], not nan", "--gm"]),
        (["--tilt-limit", "-1"], ["tilt limit must be in [0, 89.9] deg", "--tilt-limit"]),
        (["--seed", "-1"], ["seed must be in [0, 9223372036854775807], not -1", "--seed"]),
        (["--payload-at", "inf"], ["payload time must be in [0, 900] s, not inf", "--payload-at"]),
        (["--structure", "pid"], ["structure must be pd-pd or pd-pid, not 'pid'", "--structure"]),
        (["--lap", "3"], ["g of thrust at its peak", "--allow-saturation"]),
        (["--scenario", "waypoints"], ["needs a waypoint file", "--waypoints"]),
    ],
)  # fmt: skip
def test_bad_values_are_refused_with_their_range(capsys, tmp_path, args, words):
    out = tmp_path / "o.csv"
    code, err = run_here(capsys, "simulate", *args, "-o", str(out))
    assert code == 2, err
    errors = [line for line in err.splitlines() if line.startswith("error:")]
    assert len(errors) == 1, err
    for word in words:
        assert word in errors[0], errors[0]
    assert not out.exists()


_VEHICLE = """name = "v"
mass_kg = 1.125
thrust_to_weight = 1.9
inertia_kg_m2 = [0.0077, 0.0077, 0.0138]
arm_roll_m = 0.1
arm_pitch_m = 0.1
yaw_coefficient_m = 0.016
motor_time_constant_s = 0.064
motor_delay_s = 0.0005
drag_n_s_m = [1.0, 1.0, 1.0]
rotational_drag_n_m_s = [0.03, 0.03, 0.05]
"""


@pytest.mark.parametrize(
    ("extra", "words"),
    [
        ("position_hz = 1e-9\n", ["position_hz 1e-09 is below 1 Hz"]),
        ("physics_hz = 1e9\n", ["physics_hz 1e+09 is above the 20000 Hz"]),
        ("motor_delay_s = 1e6\n", ["motor_delay_s 1e+06 s", "0 to 1 s"]),
    ],
)
def test_vehicle_sizes_are_bounded(capsys, tmp_path, extra, words):
    path = tmp_path / "v.toml"
    text = _VEHICLE if "motor_delay_s" not in extra else _VEHICLE.replace(
        "motor_delay_s = 0.0005\n", ""
    )
    path.write_text(text + extra)
    code, err = run_here(capsys, "simulate", "--vehicle", str(path), "-o", str(tmp_path / "o.csv"))
    assert code == 2, err
    (line,) = [line for line in err.splitlines() if line.startswith("error:")]
    for word in words:
        assert word in line, line


@pytest.mark.parametrize(
    ("kp", "words"),
    [
        (None, ["gain kp must be in [0, 1e+09], not nan"]),
        (-1.0, ["gain kp must be in [0, 1e+09], not -1"]),
        ("Infinity", ["gain kp must be in [0, 1e+09], not inf"]),
        (True, ["field gains.kp: expected a number, got true"]),
    ],
)
def test_gains_files_with_unusable_gains(capsys, tmp_path, kp, words):
    from dnnmrft_cli.plant.models import InnerProcess
    from dnnmrft_cli.tuning.results import tune

    path = tmp_path / "roll.json"
    data = tune("roll", InnerProcess(K=68.0, T_prop=0.064, T1=0.2494, tau=0.0009)).to_dict()
    data["gains"]["kp"] = kp
    path.write_text(json.dumps(data))
    code, err = run_here(capsys, "simulate", "--gains", str(path), "-o", str(tmp_path / "o.csv"))
    assert code == 2, err
    (line,) = [line for line in err.splitlines() if line.startswith("error:")]
    assert str(path) in line
    for word in words:
        assert word in line, line


@pytest.mark.slow
def test_hover_log_is_as_long_as_asked_and_reports_its_offset(tmp_path):
    out = tmp_path / "h.csv"
    result = run("simulate", "--scenario", "hover", "--duration", "14", "--wind", "1",
                 "--wind-dir", "90", "-o", str(out), "--json")  # fmt: skip
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout)
    assert report["duration_s"] == 14.0
    assert report["log"]["samples"] == 7000  # 14 s at the 500 Hz inner rate
    data = read_log(str(out), load_profile("dnnmrft"))
    t = data.channels["x"].t
    assert t[-1] - t[0] == pytest.approx(14.0 - 1.0 / 500.0, abs=1e-6)
    # Table ess: d w a_g / (m g Kp), 13.96 mm for the QDrone (docs/simulation.md)
    assert report["hover_offset_m"][1] == pytest.approx(0.01396, rel=0.02)
    table = run("simulate", "--scenario", "hover", "--duration", "4", "-o", str(tmp_path / "t.csv"))
    assert table.returncode == 0, table.stderr
    assert "steady-state offset x, y, z (mm)" in table.stdout


def test_read_only_output_folder_is_reported_before_flying(capsys, tmp_path, monkeypatch):
    import tempfile

    from dnnmrft_cli.sim import flight, simulate

    def refuse(*args, **kwargs):
        raise PermissionError(13, "Permission denied")

    def never(*args, **kwargs):
        msg = "flew before checking the output"
        raise AssertionError(msg)

    monkeypatch.setattr(tempfile, "mkstemp", refuse)
    monkeypatch.setattr(simulate, "fly", never)
    monkeypatch.setattr(flight, "fly", never)
    code, err = run_here(capsys, "simulate", "-o", str(tmp_path / "o.csv"))
    assert code == 2, err
    assert f"error: cannot write into the folder {tmp_path}: Permission denied" in err


@pytest.mark.slow
def test_interrupt_stops_promptly_and_keeps_the_old_log(tmp_path):
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "h.csv"
    out.write_text("the old log\n")
    # As from a terminal: a shell without job control starts background jobs with
    # SIGINT ignored (nohup ... &), and Python keeps an inherited SIG_IGN, so the
    # child gets the default disposition back before it starts.
    process = subprocess.Popen(
        [sys.executable, "-m", "dnnmrft_cli", "simulate", "--scenario", "hover",
         "--duration", "900", "-o", str(out), "--force"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),  # noqa: PLW1509
    )  # fmt: skip
    time.sleep(4.0)  # imported, flying
    process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=60)
    assert process.returncode == 130, err
    assert err.strip().splitlines()[-1] == "interrupted"
    assert out.read_text() == "the old log\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["h.csv"]  # no staging left


def test_the_flag_table_sets_every_option_once_and_is_the_help():
    """One table: each library option set by exactly one flag, each flag in --help with
    its default from sim/options.py, and a refused value names the table's flag."""
    from dnnmrft_cli.cli.simulate import FLAGS, TABLE
    from dnnmrft_cli.sim.options import DEFAULTS, SimulationOptions

    sets = [f.sets for f in TABLE if f.sets in SimulationOptions.names()]
    assert sorted(sets) == sorted(SimulationOptions.names())
    assert len({f.flag for f in TABLE}) == len(TABLE)
    assert (FLAGS["lap_s"], FLAGS["log_format"], FLAGS["overwrite"]) == (
        "--lap", "--format", "--force",
    )  # fmt: skip
    text = " ".join(run("simulate", "--help").stdout.split())
    for flag in TABLE:
        assert flag.flag in text
    assert f"--laps <int> Figure-eight laps. [default: {DEFAULTS.laps}]" in text
    refused = run("simulate", "-o", "o.csv", "--wind-dir", "400")
    assert refused.returncode == 2
    assert refused.stderr.strip().endswith("(--wind-dir)")
