"""``dnnmrft replay``: a logged flight flown again on the simulator.

The sample figure-eight was flown by this simulator (the ``qdrone`` preset, the gains
``simulate`` tunes, seed 102). Replayed on that vehicle with those gains, the replay
must reproduce the log: the check of the whole chain (reading the reference, deriving
its velocity and acceleration, flying, aligning, scoring) against an independent
truth, the flight itself.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from dnnmrft_cli.sim.replay import MAX_SERIES_POINTS, REPLAY_SCHEMA
from dnnmrft_cli.workflows.replay import replay
from tests.cli.test_cli import run_in_process

SAMPLES = Path(__file__).resolve().parents[2] / "samples" / "flights"
FIGURE8 = SAMPLES / "qdrone_figure8"


@pytest.fixture(scope="module")
def own_vehicle(tmp_path_factory):
    space = tmp_path_factory.mktemp("ws")
    return replay(FIGURE8.with_suffix(".csv"), vehicle="qdrone", seed=102, workspace=space), space


def test_replaying_a_flight_on_its_own_vehicle_reproduces_it(own_vehicle):
    result, _ = own_vehicle
    assert result.status == "ok"
    m, s = result.measured, result.simulated
    assert s is not None
    assert s.rmse_plane == pytest.approx(m.rmse_plane, rel=0.01)
    assert s.ce_avg == pytest.approx(m.ce_avg, rel=0.02)
    assert s.ce_max == pytest.approx(m.ce_max, rel=0.02)
    d = result.discrepancy
    assert max(d.x, d.y, d.z) < 1e-3  # m: the log keeps 0.1 mm
    assert max(d.roll, d.pitch, d.yaw) < 5e-3  # rad
    # The window is where the reference moves: the lap flown from 2 s to 10 s.
    assert result.window_s[0] == pytest.approx(2.0, abs=0.2)
    assert result.window_s[1] == pytest.approx(10.0, abs=0.2)
    assert result.plane_axes == (0, 1)


def test_the_manifest_metrics_of_the_sample_are_the_measured_ones(own_vehicle):
    # The manifest scores the same flight over [2, 10] s at the simulator's rate; the
    # replay scores the log (125 Hz) over the window where the reference moves.
    result, _ = own_vehicle
    manifest = json.loads((SAMPLES / "manifest.json").read_text())
    flight = next(f for f in manifest["flights"] if f["name"] == "qdrone_figure8")
    assert result.measured.rmse_plane == pytest.approx(flight["metrics"]["rmse_plane_m"], rel=0.1)
    assert result.measured.ce_max == pytest.approx(flight["metrics"]["ce_max_m"], rel=0.05)


def test_the_workspace_keeps_the_replay_with_its_series(own_vehicle):
    result, space = own_vehicle
    data = json.loads((space / "replay.json").read_text())
    assert data["schema"] == REPLAY_SCHEMA
    assert data["measured"]["rmse_plane"] == pytest.approx(result.measured.rmse_plane)
    series = data["series"]
    n = len(series["t"])
    assert 0 < n <= MAX_SERIES_POINTS
    for key in ("reference", "measured", "simulated", "measured_angles", "simulated_angles"):
        assert np.asarray(series[key]).shape == (n, 3), key
    assert "series" not in result.to_dict()  # the command's JSON stays small


@pytest.mark.parametrize("suffix", [".bag", ".mcap"])
def test_every_sample_format_gives_the_same_numbers(own_vehicle, suffix, tmp_path):
    csv, _ = own_vehicle
    path = FIGURE8.with_suffix(suffix) if suffix == ".bag" else FIGURE8
    other = replay(path, vehicle="qdrone", seed=102, workspace=tmp_path)
    assert other.measured.rmse_plane == pytest.approx(csv.measured.rmse_plane, rel=1e-6)
    assert other.simulated.rmse_plane == pytest.approx(csv.simulated.rmse_plane, rel=1e-6)


def test_a_what_if_wind_costs_tracking(own_vehicle, tmp_path):
    calm, _ = own_vehicle
    windy = replay(FIGURE8.with_suffix(".csv"), vehicle="qdrone", seed=102, wind_m_s=4.0,
                   workspace=tmp_path)  # fmt: skip
    (what,) = windy.what_ifs
    assert what.label == "wind 4 m/s"
    assert what.status == "ok"
    assert what.metrics.rmse_plane > 1.2 * calm.simulated.rmse_plane
    assert windy.simulated.rmse_plane == pytest.approx(calm.simulated.rmse_plane)


def test_the_command_prints_the_table_and_json(tmp_path):
    args = ("replay", FIGURE8.with_suffix(".csv"), "--vehicle", "qdrone", "--seed", "102",
            "--workspace", tmp_path)  # fmt: skip
    table = run_in_process(*args)
    assert table.returncode == 0, table.stderr
    assert "measured" in table.stdout
    assert "simulated" in table.stdout
    assert "RMSE x-y" in table.stdout
    as_json = run_in_process(*args, "--json")
    assert as_json.returncode == 0, as_json.stderr
    data = json.loads(as_json.stdout)
    assert data["schema"] == REPLAY_SCHEMA
    assert math.isclose(data["simulated"]["rmse_plane"], data["measured"]["rmse_plane"], rel_tol=0.01)


def test_a_log_without_a_reference_exits_3(tmp_path):
    log = tmp_path / "no_reference.csv"
    rows = ["t,x,y,z"] + [f"{0.01 * i:.2f},0,0,1" for i in range(200)]
    log.write_text("\n".join(rows) + "\n")
    result = run_in_process("replay", log, "--vehicle", "qdrone", "--workspace", tmp_path / "ws")
    assert result.returncode == 3
    assert len(result.stderr.strip().splitlines()) == 1
    assert "no position reference" in result.stderr
    assert not (tmp_path / "ws" / "replay.json").exists()


def test_an_empty_workspace_says_which_command_to_run_first(tmp_path):
    result = run_in_process("replay", FIGURE8.with_suffix(".csv"), "--workspace", tmp_path)
    assert result.returncode == 4
    assert len(result.stderr.strip().splitlines()) == 1
    assert "dnnmrft identify" in result.stderr


def test_a_failed_replay_keeps_the_stored_one(own_vehicle):
    _, space = own_vehicle
    before = (space / "replay.json").read_bytes()
    bad = run_in_process("replay", FIGURE8.with_suffix(".csv"), "--vehicle", "qdrone",
                         "--structure", "pid", "--workspace", space)  # fmt: skip
    assert bad.returncode == 2
    assert len(bad.stderr.strip().splitlines()) == 1
    assert (space / "replay.json").read_bytes() == before


@pytest.mark.parametrize(
    ("flag", "value", "message"),
    [
        ("--seed", "-1", "the seed must be in [0, 9223372036854775807], not -1 (--seed)"),
        ("--seed", str(2**63), f"the seed must be in [0, 9223372036854775807], not {2**63} (--seed)"),
        ("--wind", "-3", "the wind speed must be in [0, 30] m/s, not -3 (--wind)"),
        ("--wind", "nan", "the wind speed must be in [0, 30] m/s, not nan (--wind)"),
    ],
)
def test_an_option_out_of_the_simulators_range_is_refused_before_any_work(
    tmp_path, flag, value, message
):
    """The ranges of sim/options.py, simulate's: exit 2 naming the range, nothing read."""
    ws = tmp_path / "ws"
    result = run_in_process("replay", tmp_path / "not_read.csv", "--vehicle", "qdrone",
                            flag, value, "--workspace", ws)  # fmt: skip
    assert result.returncode == 2, result.stderr
    assert result.stderr == f"error: {message}\n"
    assert not ws.exists()
    simulated = run_in_process("simulate", "-o", tmp_path / "o.csv", flag, value)
    assert simulated.returncode == 2
    assert simulated.stderr == result.stderr  # one range, one message, for both commands


def test_the_library_replay_refuses_a_negative_seed():
    from dnnmrft_cli.errors import PhysicalRangeError

    with pytest.raises(PhysicalRangeError, match=r"the seed must be in \[0, "):
        replay("not_read.csv", vehicle="qdrone", seed=-1, write=False)


def test_gains_of_another_vehicle_are_refused(tmp_path):
    tuned = run_in_process("tune", "--loop", "roll", "--process", "K=400,T_prop=0.02,T1=0.9,tau=0.02",
                           "--workspace", tmp_path)  # fmt: skip
    assert tuned.returncode == 0, tuned.stderr
    result = run_in_process("replay", FIGURE8.with_suffix(".csv"), "--vehicle", "qdrone",
                            "--gains", tmp_path / "tuning" / "roll.json", "--workspace", tmp_path)  # fmt: skip
    assert result.returncode == 2
    assert "another roll process" in result.stderr


@pytest.mark.parametrize("name", ["px4_sample_log_small.ulg", "ardupilot_test.BIN"])
def test_real_autopilot_logs_without_a_position_reference_exit_3(name, tmp_path):
    from tests.conftest import real_log

    log = real_log(name)
    result = run_in_process("replay", log, "--vehicle", "qdrone", "--workspace", tmp_path)
    assert result.returncode == 3
    (line,) = result.stderr.strip().splitlines()
    assert "x_ref, y_ref, z_ref missing; channels found: " in line
    assert not (tmp_path / "replay.json").exists()


def _figure_eight_csv(path, columns):
    from dnnmrft_cli.sim.figure_eight import FigureEight

    t = np.arange(-1.0, 9.0, 0.01)
    r = FigureEight().sample(t)
    data = {"t": t + 1.0}
    for i, axis in enumerate("xyz"):
        data[axis] = r.p[:, i]
        data[f"{axis}_ref"] = r.p[:, i]
        data[f"v{axis}_ref"] = r.v[:, i]
        data[f"a{axis}_ref"] = r.a[:, i]
    names = ["t", "x", "y", "z", "x_ref", "y_ref", "z_ref", *columns]
    rows = [",".join(names)]
    rows += [",".join(f"{data[n][k]:.6f}" for n in names) for k in range(t.size)]
    path.write_text("\n".join(rows) + "\n")
    return path


def test_logged_velocity_and_acceleration_references_are_flown(tmp_path):
    both = ["vx_ref", "vy_ref", "vz_ref", "ax_ref", "ay_ref", "az_ref"]
    log = _figure_eight_csv(tmp_path / "full.csv", both)
    result = replay(log, vehicle="qdrone", workspace=tmp_path / "ws", write=False)
    assert result.reference_source["velocity"] == "logged (vx_ref, vy_ref, vz_ref)"
    assert result.reference_source["acceleration"] == "logged (ax_ref, ay_ref, az_ref)"
    assert result.status == "ok"
    derived = replay(_figure_eight_csv(tmp_path / "p.csv", []), vehicle="qdrone",
                     workspace=tmp_path / "ws", write=False)  # fmt: skip
    assert derived.reference_source["velocity"] == "derived from the reference positions"
    # The same reference either way (exact samples): the same tracking, within the
    # derivatives' fit (a few per cent).
    assert result.simulated.rmse_plane == pytest.approx(derived.simulated.rmse_plane, rel=0.05)


def test_a_partly_logged_velocity_is_derived_with_a_note(tmp_path):
    log = _figure_eight_csv(tmp_path / "vx.csv", ["vx_ref"])
    result = replay(log, vehicle="qdrone", workspace=tmp_path / "ws", write=False)
    assert result.reference_source["velocity"] == "derived from the reference positions"
    assert any("vx_ref logged without vy_ref, vz_ref" in n for n in result.notes)


def test_logged_references_with_nan_stretches_are_flown(tmp_path):
    # PX4 writes NaN where an axis's set-point is not set; the reader drops those
    # samples. Across the 2 s without them the replay flies the positions' derivatives:
    # the tracking is the fully logged one's (an interpolation across the gap: 23x worse).
    both = ["vx_ref", "vy_ref", "vz_ref", "ax_ref", "ay_ref", "az_ref"]
    full = _figure_eight_csv(tmp_path / "full.csv", both)
    lines = full.read_text().splitlines()
    names = lines[0].split(",")
    rows = [lines[0]]
    for line in lines[1:]:
        cells = line.split(",")
        if 3.0 <= float(cells[0]) <= 5.0:
            for name in both:
                cells[names.index(name)] = "nan"
        rows.append(",".join(cells))
    gap = tmp_path / "gap.csv"
    gap.write_text("\n".join(rows) + "\n")
    import dnnmrft_cli as d

    flown = d.replay(gap, vehicle="qdrone", write=False)
    assert flown.status == "ok"
    assert flown.reference_source["velocity"] == "logged (vx_ref, vy_ref, vz_ref)"
    assert flown.reference_source["acceleration"] == "logged (ax_ref, ay_ref, az_ref)"
    logged = d.replay(full, vehicle="qdrone", write=False)
    assert flown.simulated.rmse_plane == pytest.approx(logged.simulated.rmse_plane, rel=0.01)


def test_the_px4_114_log_flies_its_logged_set_points(tmp_path):
    # trajectory_setpoint with NaN where an axis is not controlled: its finite samples
    # are flown. (The flight takes off and lands below the local origin, z_ref down to
    # -1.1 m, so the simulated vehicle meets the ground: a result, exit 0.)
    from tests.conftest import real_log

    log = real_log("px4_events_v114.ulg")
    result = run_in_process("replay", log, "--vehicle", "qdrone", "--workspace", tmp_path, "--json")
    assert result.returncode == 0, result.stderr
    data = json.loads(result.stdout)
    assert data["reference_source"]["velocity"] == "logged (vx_ref, vy_ref, vz_ref)"
    assert data["reference_source"]["acceleration"] == "logged (ax_ref, ay_ref, az_ref)"
    assert data["measured"]["rmse_plane"] > 0
