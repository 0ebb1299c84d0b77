"""plan: what to fly for each loop's MRFT test, checked against flights and the law."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from dnnmrft_cli.errors import MissingResultError, ModelFileError, ResultFormatError, SpecError
from dnnmrft_cli.identification.identify_log import IDENTIFICATION_SCHEMA
from dnnmrft_cli.identification.plan import (
    COMMAND_LIMITS,
    CONFIRM_SAMPLES,
    DEFAULT_TARGET,
    TRANSIENT_CYCLES,
    parameter_lines,
)
from dnnmrft_cli.loops import LOOP_NAMES
from dnnmrft_cli.mrft.law import MrftParameters
from dnnmrft_cli.mrft.segments import find_segments
from dnnmrft_cli.mrft.simulator import simulate_mrft
from dnnmrft_cli.mrft.steady import REFERENCE_CYCLES
from dnnmrft_cli.plant.models import InnerProcess, LateralProcess
from dnnmrft_cli.workflows.plan import plan
from dnnmrft_cli.workspace import Workspace

ROOT = Path(__file__).resolve().parents[2]
FLIGHT = ROOT / "samples" / "flights" / "qdrone_mrft.bag"
QDRONE_ROLL = {"kind": "soiptd", "K": 68.0, "T_prop": 0.064, "T1": 0.2494, "tau": 0.0009}


def write_tables(
    folder: Path, *, inner_beta=None, lateral=None, law=None, inner_gains=None
) -> Path:
    """Valid class tables with the given betas, and their manifest.

    ``lateral`` maps an inner class to its group's beta (one class per group); ``law`` is
    (confirm samples, rate) of both tables (default: the class tables' own laws);
    ``inner_gains`` are the normalised PDs of the inner classes (default: one class).
    """
    from dnnmrft_cli.identification.class_table import (
        INNER_LAW,
        LATERAL_LAW,
        ClassEntry,
        ClassGroup,
        ClassTable,
        Law,
    )
    from dnnmrft_cli.identification.model_files import write_manifest
    from dnnmrft_cli.plant.controller import PidGains
    from dnnmrft_cli.training.class_table_build import write_class_table

    folder.mkdir(parents=True, exist_ok=True)
    pd = PidGains(1.0, 0.0, 0.1)
    one = np.ones((1, 1))
    inner_law, lateral_law = (INNER_LAW, LATERAL_LAW) if law is None else (Law(0.02, *law),) * 2
    if inner_beta is not None:
        process = InnerProcess(K=1.0, T_prop=0.05, T1=0.5, tau=0.005)
        entries = tuple(
            ClassEntry(i, process, 20.0, 0.3, 0.65, {"pd": g})
            for i, g in enumerate(inner_gains or [pd])
        )
        cost = np.full((len(entries), len(entries)), 2.0)
        np.fill_diagonal(cost, 1.0)
        table = ClassTable(
            "inner", 1.1, inner_law, (ClassGroup(None, inner_beta, None, entries, cost),)
        )
        write_class_table(table, folder / "inner_classes.json")
    if lateral is not None:
        groups = tuple(
            ClassGroup(k, b, pd, (ClassEntry(i, LateralProcess(K=1.0, T2=1.0, tau=0.01), 5.0, 1.2, 0.7,
                                             {"pd": pd, "pid": pd}),), one)
            for i, (k, b) in enumerate(sorted(lateral.items()))
        )  # fmt: skip
        write_class_table(
            ClassTable("lateral", 1.1, lateral_law, groups), folder / "lateral_classes.json"
        )
    write_manifest(folder)
    return folder


def workspace(tmp_path: Path, **loops) -> Workspace:
    """A workspace holding hand-written identification files (as a user may write them)."""
    ws = Workspace(tmp_path / "ws")
    for loop, data in loops.items():
        path = ws.identification_path(loop)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps({"schema": IDENTIFICATION_SCHEMA, "loop": loop, **data}))
    return ws


@pytest.fixture(scope="module")
def flown():
    """The simulated QDrone MRFT flight of samples/flights, as inspect measures it."""
    from dnnmrft_cli.mrft.inspection import inspect_log

    return {s.loop: s for s in inspect_log(str(FLIGHT)).usable_segments}


@pytest.fixture(scope="module")
def qdrone_workspace(tmp_path_factory):
    """The QDrone's roll and pitch identified as class 0; lateral beta -0.73 for it."""
    from dnnmrft_cli.sim.vehicle import PRESETS

    linear = PRESETS["qdrone"].linear_parameters()
    tmp = tmp_path_factory.mktemp("qdrone")
    ws = workspace(
        tmp,
        roll={"process": linear.roll.to_dict(), "class_id": 0},
        pitch={"process": linear.pitch.to_dict(), "class_id": 0},
    )
    return ws, write_tables(tmp / "models", lateral={0: -0.73}, law=(10, 250.0))  # as flown


@pytest.mark.parametrize(
    ("loop", "h_tolerance", "period_tolerance"),
    [("roll", 0.05, 0.02), ("pitch", 0.05, 0.02), ("altitude", 0.05, 0.02),
     ("x", 0.08, 0.04), ("y", 0.08, 0.04)],
)  # fmt: skip
def test_h_for_the_flown_amplitude_is_the_flown_h(flown, qdrone_workspace, loop, h_tolerance,
                                                  period_tolerance):  # fmt: skip
    """The independent oracle: the nonlinear simulator's flight at known h and beta -0.73.

    Asked for the amplitude inspect measured, plan gives back the h that was flown
    (within 4 % on the inner loops and 7 % on x/y, measured: the vehicle's sensor delays
    and, for x/y, the inner loop's own 500 Hz that plan's one-rate cascade runs at 250 Hz)
    and the period (1.4 %, 3.5 %).
    """
    ws, models = qdrone_workspace
    segment = flown[loop]
    (planned,) = plan(loop, ws, target_amplitude=segment.amplitude, models=models).loops
    assert planned.h == pytest.approx(segment.h, rel=h_tolerance)
    assert planned.period_s == pytest.approx(segment.period_s, rel=period_tolerance)
    assert planned.beta == -0.73
    assert planned.process_source == ("identified" if loop in ("roll", "pitch") else "typical")


@pytest.mark.parametrize("loop", ["roll", "yaw", "altitude"])
def test_the_planned_test_gives_the_target_amplitude_and_enough_steady_cycles(loop):
    """Flown for min_test_s at the controller rate, the law gives what inspect needs.

    The segment finder measures the amplitude asked for (0.5 %: the scale is exact for
    the model) and at least the REFERENCE_CYCLES steady cycles it judges steadiness by.
    """
    (p,) = plan(loop, target_amplitude=0.7 * DEFAULT_TARGET[loop]).loops
    law = MrftParameters(
        beta=p.beta, h=p.h, hold_time_s=p.hold_s, confirm_samples=p.confirm_samples
    )
    response = simulate_mrft(p.process, law, dt=1 / p.controller_rate_hz, duration=p.min_test_s)
    (segment,) = find_segments(response.t, response.u, response.y)
    assert segment.amplitude == pytest.approx(p.target_amplitude, rel=5e-3)
    assert segment.n_cycles >= REFERENCE_CYCLES
    assert p.min_cycles == TRANSIENT_CYCLES + REFERENCE_CYCLES
    assert p.min_test_s == pytest.approx(p.min_cycles * p.period_s)


def test_h_is_proportional_to_the_target_and_inverse_to_the_gain(tmp_path):
    """The MRFT of a linear process is homogeneous: twice a0 is twice h; twice K half h."""
    one = plan("roll", target_amplitude=0.02).loops[0]
    two = plan("roll", target_amplitude=0.04).loops[0]
    assert two.h == pytest.approx(2 * one.h, rel=1e-3)
    ws = workspace(tmp_path, roll={"process": {**QDRONE_ROLL, "K": 136.0}})
    stiff = plan("roll", ws, target_amplitude=0.02).loops[0]
    assert stiff.process_source == "identified"
    assert stiff.h == pytest.approx(one.h / 2, rel=1e-3)
    assert one.scale == pytest.approx(one.h * one.gain / one.target_amplitude)


def test_the_describing_function_underestimates_the_sampled_cycle():
    """The scale s is below the DF's pi/4 (the DF predicts a smaller cycle: +13..25 %)."""
    p = plan("roll").loops[0]
    assert 0.55 < p.scale < math.pi / 4


def test_confirmation_and_hold_are_the_simulators_law(tmp_path):
    """Without tables: the simulator's samples at the QDrone's rates, 20 ms hold."""
    from dnnmrft_cli.sim.scenario import mrft_parameters

    for loop in LOOP_NAMES:  # the law the simulator flies, and the h it accepts
        assert mrft_parameters(loop).confirm_samples == CONFIRM_SAMPLES[loop]
        limit = COMMAND_LIMITS[loop][0]
        assert mrft_parameters(loop, h=0.99 * limit).h == 0.99 * limit
        with pytest.raises(SpecError, match=f"must be in \\(0, {limit:g}\\)"):
            mrft_parameters(loop, h=limit)
    result = plan(["roll", "altitude"], models=tmp_path / "no-models")
    roll, altitude = result.loops
    assert (roll.hold_s, roll.confirm_s, roll.confirm_samples) == (0.02, 5 / 500, 5)
    assert (altitude.confirm_s, altitude.confirm_samples) == (10 / 250, 10)
    assert altitude.confirm_log_samples == 10  # the log at the controller rate


def test_rates_turn_the_confirmation_time_into_samples(tmp_path):
    none = tmp_path / "no-models"  # the simulator's law: 10 ms
    p = plan("roll", controller_rate_hz=1000, log_rate_hz=200, models=none).loops[0]
    assert p.confirm_s == 0.01
    assert p.confirm_samples == 10
    assert p.confirm_log_samples == pytest.approx(2.0)
    slow = plan("roll", controller_rate_hz=250, log_rate_hz=50, models=none).loops[0]
    assert slow.confirm_samples == 3  # 2.5 rounds up: never shorter than planned
    assert any("fewer than 20 times" in w for w in slow.warnings)


def test_betas_and_law_come_from_the_class_tables(tmp_path):
    models = write_tables(tmp_path / "models", inner_beta=-0.75, lateral={1: -0.5, 3: -0.6})
    ws = workspace(tmp_path, roll={"process": QDRONE_ROLL, "class_id": 3})
    roll, y = plan(["y", "roll"], ws, models=models).loops
    assert (roll.loop, roll.beta, y.loop, y.beta) == ("roll", -0.75, "y", -0.6)
    assert roll.beta_source == "the inner class table"
    assert y.beta_source == "lateral class table, roll class 3"
    assert roll.confirm_s == 5 / 1000  # the tables' laws: 5 and 10 samples at 1 kHz
    assert y.confirm_s == 10 / 1000
    assert (roll.confirm_samples, y.confirm_samples) == (3, 3)  # at 500 and 250 Hz, rounded up
    other = write_tables(tmp_path / "other", inner_beta=-0.75, law=(8, 400.0))
    assert plan("roll", models=other).loops[0].confirm_s == 8 / 400


def test_without_tables_the_inner_beta_is_the_seeds(tmp_path):
    p = plan("pitch", models=tmp_path / "none").loops[0]
    assert p.beta == -0.73
    assert "no inner class table" in p.beta_source


def test_a_lateral_loop_needs_its_inner_class(tmp_path):
    models = write_tables(tmp_path / "models", lateral={0: -0.7})
    with pytest.raises(MissingResultError, match="no identification of the pitch loop"):
        plan("x", workspace(tmp_path / "a"), models=models)
    with pytest.raises(MissingResultError, match="no identification of the pitch loop"):
        plan("x", None, models=models)
    ws = workspace(tmp_path / "b", roll={"process": QDRONE_ROLL})
    with pytest.raises(MissingResultError, match=r"roll\.json names none \(no class_id\) and no"):
        plan("y", ws, models=models)  # no inner table to find the class in
    ws = workspace(tmp_path / "c", roll={"process": QDRONE_ROLL, "class_id": 5})
    with pytest.raises(ModelFileError, match="no group for inner class 5"):
        plan("y", ws, models=models)
    with pytest.raises(ModelFileError, match=r"lateral class table .* is not installed"):
        plan("y", ws, models=tmp_path / "none")
    inner_only = write_tables(tmp_path / "inner_only", inner_beta=-0.73)
    with pytest.raises(ModelFileError, match=r"lateral class table .* is not installed"):
        plan("y", ws, models=inner_only)
    bad = workspace(tmp_path / "d", roll={"process": QDRONE_ROLL, "class_id": "1"})
    with pytest.raises(ResultFormatError, match="field class_id: expected an integer"):
        plan("y", bad, models=models)


@pytest.mark.parametrize("order", [(0, 1), (1, 0)])
def test_an_inner_identification_without_class_takes_its_lowest_cost_class(tmp_path, order):
    """As identify does: the class whose controller is the process's own optimum wins.

    One class holds the optimal normalised PD of the QDrone roll (its own optimum, cost
    1 by construction), the other a PD at a tenth of it; the lateral beta is that of the
    first class's group, wherever it stands in the table.
    """
    from dnnmrft_cli.plant.controller import PidGains
    from dnnmrft_cli.training.joint_cost import normalised
    from dnnmrft_cli.tuning.cascade import INNER_CONSTRAINTS, tune_inner

    roll = InnerProcess.from_dict(QDRONE_ROLL)
    best = tune_inner(normalised(roll, -0.73), INNER_CONSTRAINTS).gains
    poor = PidGains(best.kp / 10, 0.0, best.kd / 10)
    gains = [best, poor] if order == (0, 1) else [poor, best]
    models = write_tables(tmp_path / "m", inner_beta=-0.73, inner_gains=gains,
                          lateral={0: -0.61, 1: -0.52})  # fmt: skip
    ws = workspace(tmp_path, roll={"process": QDRONE_ROLL})  # no class_id: the paper's table
    (y,) = plan("y", ws, models=models).loops
    winner = order.index(0)
    assert y.beta == (-0.61, -0.52)[winner]
    assert y.beta_source == (
        f"lateral class table, roll class {winner}, the lowest joint cost for its process"
    )


def test_all_leaves_out_lateral_loops_it_cannot_plan_with_a_note(tmp_path):
    models = write_tables(tmp_path / "models", lateral={0: -0.7})
    ws = workspace(tmp_path, roll={"process": QDRONE_ROLL, "class_id": 0})
    result = plan("all", ws, models=models)
    assert [p.loop for p in result.loops] == ["roll", "pitch", "yaw", "altitude", "y"]
    assert len(result.notes) == 1
    assert result.notes[0].startswith("x left out: the x beta depends on the class of the pitch")


def test_corrupt_or_tampered_tables_are_model_file_errors(tmp_path):
    from dnnmrft_cli.identification.model_files import write_manifest

    folder = write_tables(tmp_path / "models", inner_beta=-0.73)
    table = folder / "inner_classes.json"
    table.write_text(table.read_text().replace("-0.73", "-0.5"))
    with pytest.raises(ModelFileError, match="does not match the manifest"):
        plan("roll", models=folder)
    table.write_text("{not json")
    write_manifest(folder)
    with pytest.raises(ModelFileError, match="not valid JSON"):
        plan("roll", models=folder)
    table.write_text(json.dumps({"schema": "dnnmrft.classes/1", "domain": "inner", "beta": 1.5}))
    write_manifest(folder)
    with pytest.raises(ModelFileError, match=r"class table .* is not valid"):
        plan("roll", models=folder)
    (folder / "lateral_classes.json").unlink(missing_ok=True)
    write_tables(folder, lateral={0: -0.7})
    (folder / "inner_classes.json").unlink()
    with pytest.raises(ModelFileError, match=r"inner_classes\.json"):
        plan("roll", models=folder)  # listed in the manifest but gone


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        (
            {"target_amplitude": 0.0},
            r"target amplitude of the roll loop must lie in \(0, 0.349\] rad",
        ),
        ({"target_amplitude": -1.0}, "got -1"),
        ({"target_amplitude": math.nan}, "got nan"),
        ({"target_amplitude": 0.5}, "got 0.5"),
        ({"log_rate_hz": 0.0}, r"log rate must lie in \[10, 100000\] Hz, got 0"),
        ({"log_rate_hz": math.inf}, "got inf"),
        ({"controller_rate_hz": 1e6}, r"controller rate must lie in \[10, 100000\] Hz"),
    ],
)
def test_bounded_inputs_are_one_line_errors(kwargs, message):
    with pytest.raises(SpecError, match=message) as err:
        plan("roll", **kwargs)
    assert "\n" not in str(err.value)


def test_a_target_in_metres_has_its_own_bound():
    assert plan("altitude", target_amplitude=0.5).loops[0].target_amplitude == 0.5
    with pytest.raises(SpecError, match=r"altitude loop must lie in \(0, 1\] m, got 2"):
        plan("altitude", target_amplitude=2.0)
    per_loop = plan(["roll", "altitude"], target_amplitude={"altitude": 0.02})
    assert [p.target_amplitude for p in per_loop.loops] == [DEFAULT_TARGET["roll"], 0.02]


def test_unknown_loops_are_refused():
    with pytest.raises(SpecError, match="unknown loop 'rol'; expected all or one of roll"):
        plan("rol")
    with pytest.raises(SpecError, match="no loop to plan"):
        plan([])
    assert [p.loop for p in plan(["z", "roll", "altitude"]).loops] == ["roll", "altitude"]


def test_an_amplitude_beyond_the_command_range_warns():
    p = plan("yaw", target_amplitude=0.1).loops[0]
    assert p.h > COMMAND_LIMITS["yaw"][0]
    assert any("beyond the command range" in w for w in p.warnings)


def test_json_has_the_schema_fields():
    data = json.loads(plan(["roll", "altitude"]).to_json())
    assert data["schema"] == "dnnmrft.plan/1"
    for entry in data["loops"]:
        assert {"loop", "beta", "h", "hold_s", "confirm_s", "min_cycles"} <= set(entry)
        assert isinstance(entry["min_cycles"], int)


def test_parameter_lines_carry_the_plans_values():
    (p,) = plan("altitude").loops
    px4 = dict(line.removeprefix("param set ").split(" ") for line in parameter_lines(p, "px4"))
    assert set(px4) == {"MRFT_ALT_BETA", "MRFT_ALT_H", "MRFT_ALT_HOLD", "MRFT_ALT_CONF"}
    assert float(px4["MRFT_ALT_BETA"]) == p.beta
    assert float(px4["MRFT_ALT_H"]) == pytest.approx(p.h, rel=1e-3)
    assert int(px4["MRFT_ALT_CONF"]) == p.confirm_samples
    ardupilot = dict(line.split(",") for line in parameter_lines(p, "ardupilot"))
    assert float(ardupilot["MRFT_POSZ_HOLD"]) == p.hold_s
    assert all(len(name) <= 16 for name in (*px4, *ardupilot))  # both firmwares' limit
    with pytest.raises(SpecError, match="unknown parameter style"):
        parameter_lines(p, "betaflight")
