"""Class tables: exact amplitude scales, the JSON files, their validation on loading."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from dnnmrft_cli.errors import ModelFileError, SpecError
from dnnmrft_cli.identification.class_costs import COST_CLIP
from dnnmrft_cli.identification.class_table import (
    INNER_LAW,
    LATERAL_LAW,
    SCHEMA,
    ClassTable,
    Law,
    load_class_table,
    lowest_cost_class,
)
from dnnmrft_cli.mrft.simulator import simulate_mrft
from dnnmrft_cli.plant.models import InnerProcess, LateralProcess
from dnnmrft_cli.plant.sampled_loop import sampled_loop
from dnnmrft_cli.training.class_table_build import (
    amplitude_scales,
    build_inner_table,
    build_lateral_table,
    class_cascade,
    write_class_table,
)
from dnnmrft_cli.training.joint_cost import mrft_frequency, normalised
from dnnmrft_cli.tuning.cascade import INNER_CONSTRAINTS, tune_inner
from dnnmrft_cli.tuning.ise import gains_ise
from dnnmrft_cli.tuning.loop import GriddedLoop
from dnnmrft_cli.tuning.margins import stability_margins


@pytest.fixture(scope="module")
def inner_table() -> ClassTable:
    return build_inner_table(per_axis=2)


@pytest.fixture(scope="module")
def lateral_table(inner_table: ClassTable) -> ClassTable:
    # One inner class (the box's centre) keeps this fast; two lateral candidates per axis.
    centre = build_inner_table(per_axis=1)
    return build_lateral_table(centre, per_axis=2, beta=-0.73)


@pytest.mark.slow
def test_integrator_with_delay_has_the_exact_relay_cycle():
    """K e^{-tau s}/s under an ideal relay: a triangle of amplitude K h tau, period 4 tau.

    Then ``|G(j W0)| = K / W0`` with ``W0 = pi / (2 tau)``, so ``s = 2 / pi`` exactly
    (the describing function's pi/4 is off by the triangle's shape). The two 0.1 ms lags
    add about 0.2 ms to the delay of both the cycle and the phase: ``s`` is unchanged.
    """
    process = InnerProcess(K=2.0, T_prop=1e-4, T1=1e-4, tau=0.01)
    s, period, w0 = amplitude_scales([process], 0.0, Law(0.0, 1, 10_000.0), h=0.3)
    assert s[0] == pytest.approx(2 / math.pi, rel=0.01)
    assert period[0] == pytest.approx(4 * (0.01 + 2e-4), rel=0.01)
    assert w0[0] == pytest.approx(math.pi / 2 / (0.01 + 2e-4), rel=0.01)


def test_inner_scales_are_near_the_describing_function(inner_table):
    """The DF gives pi/4; the simulated cycles are 0..45 % larger (docs/mrft.md)."""
    for entry in inner_table.classes:
        assert math.pi / 4 / 1.45 < entry.s < math.pi / 4 * 1.02, entry
        # the simulated period is near the DF's 2 pi / W0: within 20 % (the guards
        # lengthen the fastest corner's cycle most, 15 % here)
        assert entry.period_s == pytest.approx(2 * math.pi / entry.W0, rel=0.2)


@pytest.mark.slow
def test_one_process_alone_gives_the_batchs_scale(inner_table):
    """A class simulated alone, measured by MrftResponse.limit_cycle, gives the same s_k."""
    entry = inner_table.classes[1]
    process = entry.process
    assert isinstance(process, InnerProcess)
    alone = simulate_mrft(process, INNER_LAW.parameters(-0.73), duration=30 * entry.period_s)
    cycle = alone.limit_cycle()
    magnitude = abs(complex(process.frequency_response(np.array(entry.W0))))
    assert magnitude == pytest.approx(1.0, rel=1e-9)
    assert entry.s == pytest.approx(1.0 * magnitude / cycle.amplitude, rel=1e-4)
    assert entry.period_s == pytest.approx(cycle.period_s, rel=2e-3)
    again = amplitude_scales([process], -0.73, INNER_LAW)
    assert again[0][0] == pytest.approx(entry.s, rel=1e-6)


def test_scales_do_not_depend_on_gain_or_relay_amplitude():
    base = InnerProcess(K=1.0, T_prop=0.064, T1=0.2494, tau=0.0009)
    unit = normalised(base)
    s1 = amplitude_scales([unit], -0.73, INNER_LAW, h=1.0)[0]
    s2 = amplitude_scales(
        [InnerProcess(K=68.0, T_prop=0.064, T1=0.2494, tau=0.0009)], -0.73, INNER_LAW, h=0.06
    )[0]
    assert s2 == pytest.approx(s1, rel=1e-6)


def test_inner_table_holds_normalised_classes_and_their_gains(inner_table):
    assert inner_table.domain == "inner"
    assert inner_table.beta == -0.73
    assert inner_table.law == INNER_LAW
    n = len(inner_table.classes)
    assert inner_table.joint_cost.shape == (n, n)
    assert np.array_equal(np.diag(inner_table.joint_cost), np.ones(n))
    for k, entry in enumerate(inner_table.classes):
        assert entry.id == k
        process = entry.process
        assert isinstance(process, InnerProcess)
        assert mrft_frequency(process, -0.73) == pytest.approx(entry.W0, rel=1e-12)
        assert abs(complex(process.frequency_response(np.array(entry.W0)))) == pytest.approx(1.0)
        assert set(entry.gains) == {"pd"}
        assert entry.gains["pd"] == tune_inner(process).gains


@pytest.mark.slow
def test_lateral_table_groups_and_global_ids(lateral_table):
    assert lateral_table.domain == "lateral"
    assert lateral_table.beta is None
    assert lateral_table.law == LATERAL_LAW
    assert [c.id for c in lateral_table.classes] == list(range(len(lateral_table.classes)))
    group = lateral_table.group(0)
    assert group.beta == -0.73
    for entry in group.classes:
        assert isinstance(entry.process, LateralProcess)
        assert set(entry.gains) == {"pd", "pid"}
        assert entry.gains["pd"].ki == 0.0
        assert entry.gains["pid"].ki > 0.0
        assert 0.4 < entry.s < 1.0
    centre = build_inner_table(per_axis=1)
    cascade = class_cascade(lateral_table, centre, group.classes[0].id)
    assert abs(complex(cascade.frequency_response(np.array(group.classes[0].W0)))) == pytest.approx(
        1.0
    )
    with pytest.raises(SpecError, match="no group"):
        lateral_table.group(7)


@pytest.mark.parametrize("which", ["inner", "lateral"])
def test_json_round_trip(which, inner_table, lateral_table, tmp_path):
    table = inner_table if which == "inner" else lateral_table
    path = tmp_path / f"{which}_classes.json"
    write_class_table(table, path)
    data = json.loads(path.read_text())
    assert data["schema"] == SCHEMA
    assert data["domain"] == which
    loaded = load_class_table(path, which)
    assert loaded.to_dict() == table.to_dict()
    assert loaded.classes == table.classes
    np.testing.assert_array_equal(loaded.joint_cost, table.joint_cost)
    assert not list(tmp_path.glob("*.tmp"))  # written through a staging file
    with pytest.raises(ModelFileError, match="not inner" if which == "lateral" else "not lateral"):
        load_class_table(path, "inner" if which == "lateral" else "lateral")


def test_infinite_costs_are_clipped(inner_table, tmp_path):
    group = inner_table.groups[0]
    cost = group.joint_cost.copy()
    cost[0, -1] = np.inf
    table = ClassTable(
        "inner", 1.1, INNER_LAW, (type(group)(None, -0.73, None, group.classes, cost),)
    )
    path = tmp_path / "c.json"
    write_class_table(table, path)
    assert load_class_table(path).joint_cost[0, -1] == COST_CLIP


def _tampered(path: Path, edit) -> Path:
    data = json.loads(path.read_text())
    edit(data)
    out = path.with_name("tampered.json")
    out.write_text(json.dumps(data))
    return out


def _set(keys, value):
    def edit(data):
        target = data
        for k in keys[:-1]:
            target = target[k]
        target[keys[-1]] = value

    return edit


def _delete(keys):
    def edit(data):
        target = data
        for k in keys[:-1]:
            target = target[k]
        del target[keys[-1]]

    return edit


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (_set(["schema"], "dnnmrft.classes/2"), "schema"),
        (_set(["domain"], "yaw"), "domain"),
        (_delete(["beta"]), "missing 'beta'"),
        (_set(["beta"], 1.5), "beta must be"),
        (_set(["j_star"], None), "j_star must be a number"),
        (_set(["law", "confirm_samples"], 2.5), "confirm_samples"),
        (_set(["classes"], []), "non-empty"),
        (_set(["classes", 0, "id"], 3), "class ids"),
        (_set(["classes", 0, "s"], -1.0), "s of class 0"),
        (_set(["classes", 0, "W0"], None), "W0 of class 0"),
        (_set(["classes", 0, "process", "T1"], -0.2), "class 0"),
        (_set(["classes", 0, "process", "T2"], 0.2), "exactly K, T_prop, T1, tau"),
        (_delete(["classes", 0, "gains", "pd"]), "gains of class 0"),
        (_set(["classes", 0, "gains", "pd", "kp"], "1"), "kp must be a number"),
        (_set(["joint_cost"], [[1.0]]), "joint_cost must be"),
        (_set(["joint_cost", 0, 1], 1e9), "joint_cost values"),
        (_set(["joint_cost", 0, 0], 2.0), "diagonal"),
        (_set(["joint_cost", 0], "x"), "joint_cost"),
    ],
)
def test_tampered_inner_tables_are_refused_in_one_line(edit, message, inner_table, tmp_path):
    path = tmp_path / "inner_classes.json"
    write_class_table(inner_table, path)
    bad = _tampered(path, edit)
    with pytest.raises(ModelFileError, match=message) as info:
        load_class_table(bad)
    assert "\n" not in str(info.value)
    assert str(bad) in str(info.value)
    assert info.value.exit_code == 5


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (_set(["groups"], []), "groups"),
        (_set(["groups", 0, "inner_class"], -1), "inner_class"),
        (_delete(["groups", 0, "inner_gains"]), "missing 'inner_gains'"),
        (_delete(["groups", 0, "classes", 0, "gains", "pid"]), "pd, pid"),
        (_set(["groups", 0, "classes", 0, "process"], {"K": 1.0, "T2": 1.0}), "exactly K, T2, tau"),
    ],
)
def test_tampered_lateral_tables_are_refused_in_one_line(edit, message, lateral_table, tmp_path):
    path = tmp_path / "lateral_classes.json"
    write_class_table(lateral_table, path)
    with pytest.raises(ModelFileError, match=message) as info:
        load_class_table(_tampered(path, edit))
    assert "\n" not in str(info.value)


def test_missing_truncated_and_non_json_files_are_model_file_errors(inner_table, tmp_path):
    with pytest.raises(ModelFileError, match="does not exist"):
        load_class_table(tmp_path / "absent.json")
    path = tmp_path / "inner_classes.json"
    write_class_table(inner_table, path)
    truncated = tmp_path / "truncated.json"
    truncated.write_text(path.read_text()[:100])
    with pytest.raises(ModelFileError, match="not valid JSON"):
        load_class_table(truncated)
    listing = tmp_path / "list.json"
    listing.write_text("[1, 2]")
    with pytest.raises(ModelFileError, match="JSON object"):
        load_class_table(listing)


@pytest.mark.slow
def test_a_parallel_lateral_build_is_the_serial_one(inner_table):
    """Two worker processes give the same table, ids renumbered over the groups."""
    group = inner_table.groups[0]
    fast = tuple(replace(c, id=i) for i, c in enumerate(group.classes[:2]))
    two = ClassTable(
        "inner",
        1.1,
        INNER_LAW,
        (replace(group, classes=fast, joint_cost=group.joint_cost[:2, :2]),),
    )
    serial = build_lateral_table(two, per_axis=2, beta=-0.73)
    parallel = build_lateral_table(two, per_axis=2, beta=-0.73, workers=2)
    assert parallel.to_dict() == serial.to_dict()
    assert [c.id for c in parallel.classes] == list(range(len(serial.classes)))
    with pytest.raises(SpecError, match="worker processes"):
        build_lateral_table(two, workers=0)


def _leaves(data, path=()):
    if isinstance(data, dict):
        for k, v in data.items():
            yield from _leaves(v, (*path, k))
    elif isinstance(data, list):
        for i, v in enumerate(data):
            yield from _leaves(v, (*path, i))
    else:
        yield path


_JSON_VALUES = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-(10**12), 10**12),
    st.floats(allow_nan=False, allow_infinity=False),
    st.text(max_size=5),
    st.lists(st.integers(-3, 3), max_size=3),
    st.dictionaries(st.text(max_size=3), st.integers(), max_size=2),
)


@settings(
    max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(data=st.data())
def test_any_edited_value_loads_or_is_one_model_file_error(
    data, inner_table, lateral_table, tmp_path
):
    table = data.draw(st.sampled_from([inner_table, lateral_table]))
    original = table.to_dict()
    leaves = list(_leaves(original))
    path = data.draw(st.sampled_from(leaves))
    value = data.draw(_JSON_VALUES)
    edited = json.loads(json.dumps(original))
    target = edited
    for k in path[:-1]:
        target = target[k]
    target[path[-1]] = value
    file = tmp_path / "edited.json"
    file.write_text(json.dumps(edited))
    message = ""
    try:
        loaded = load_class_table(file)
    except ModelFileError as err:
        message = str(err)
    else:
        assert loaded.domain == table.domain
    assert "\n" not in message


# -- the lowest-cost class ------------------------------------------------------------------
SHIPPED_INNER = Path(__file__).resolve().parents[2] / "models" / "inner_classes.json"


def _sampled_ise(process, gains, dt=2e-4, horizon=12.0):
    """The step response's ISE in the time domain: the sampled loop (plant/sampled_loop.py)."""
    t = np.arange(int(horizon / dt)) * dt
    _, y = sampled_loop(process, gains, dt).simulate(np.ones_like(t))
    e = 1.0 - y
    return float(np.sum(0.5 * (e[1:] ** 2 + e[:-1] ** 2)) * dt)


def test_each_class_of_the_shipped_table_picks_itself_or_a_lower_ise_outside_the_box():
    """A class's own PD is the optimum inside the [20, 90] deg phase-margin box.

    The joint cost compares ISEs only, so another class's PD can cost the process less
    where it leaves the box (classes 3 and 8 of the shipped table: 1 % lower ISE at a 16
    and 19 deg phase margin); any other choice would be wrong.
    """
    group = load_class_table(SHIPPED_INNER, "inner").groups[0]
    by_id = {c.id: c for c in group.classes}
    themselves = 0
    for entry in group.classes:
        process = replace(entry.process, K=7.3 * float(entry.process.K))  # any gain
        chosen = lowest_cost_class(process, group)
        if chosen == entry.id:
            themselves += 1
            continue
        other = by_id[chosen].gains["pd"]
        assert gains_ise(entry.process, other) < gains_ise(entry.process, entry.gains["pd"])
        margins = stability_margins(GriddedLoop(entry.process), other)
        assert margins.phase_margin_deg < INNER_CONSTRAINTS.phase_margin_deg[0]
    assert themselves >= len(group.classes) - 2


@pytest.mark.parametrize(
    "process",
    [
        pytest.param(  # the seed's QDrone roll
            InnerProcess(K=68.0, T_prop=0.064, T1=0.2494, tau=0.0009), marks=pytest.mark.slow
        ),
        # about 5 s each on 2 cores: the slow run
        pytest.param(InnerProcess(K=20.0, T_prop=0.1, T1=1.0, tau=0.02), marks=pytest.mark.slow),
        pytest.param(
            InnerProcess(K=150.0, T_prop=0.03, T1=0.4, tau=0.012), marks=pytest.mark.slow
        ),
    ],
)
def test_the_lowest_cost_class_is_the_brute_force_minimum(process):
    """Every class's PD flown on the normalised process in the time domain: the least ISE.

    Independent of the tool's route (its own normalisation, the frequency-domain ISE): the
    process is normalised here by ``joint_cost.normalised`` and each ISE is that of the
    sampled loop at 0.2 ms, over the ISE of the process's own optimal PD.
    """
    group = load_class_table(SHIPPED_INNER, "inner").groups[0]
    unit = normalised(process, group.beta)
    own = _sampled_ise(unit, tune_inner(unit).gains)
    costs = {c.id: _sampled_ise(unit, c.gains["pd"]) / own for c in group.classes}
    best = min(costs.values())
    chosen = lowest_cost_class(process, group)
    assert costs[chosen] <= best * 1.01  # within the time-domain ISE's accuracy
    second = sorted(costs.values())[1]
    if second > best * 1.02:  # a clear winner: the same one
        assert costs[chosen] == best
