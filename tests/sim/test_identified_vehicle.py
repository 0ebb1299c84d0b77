"""A vehicle built from identified loops has those loops as its hover linearisation."""

from __future__ import annotations

from dataclasses import fields, replace

import pytest

from dnnmrft_cli.errors import SpecError, UnknownLoopError
from dnnmrft_cli.sim.identified_vehicle import IDENTIFIABLE_LOOPS, vehicle_from_loops
from dnnmrft_cli.sim.vehicle import preset

INNER = ("roll", "pitch", "yaw", "altitude")


def _as_flown(vehicle):
    """The preset's loops as its controller flies them (the hold's half period added)."""
    lin = vehicle.linear_parameters()
    hold = 0.5 / vehicle.inner_hz
    return {
        loop: replace(lin.loop(loop), tau=lin.loop(loop).tau + hold)
        if loop in INNER
        else lin.loop(loop)
        for loop in IDENTIFIABLE_LOOPS
    }


@pytest.mark.parametrize("name", ["qdrone", "qdrone-payload"])
def test_the_presets_own_loops_give_the_preset_back(name):
    base = preset(name)
    built, notes = vehicle_from_loops(base, _as_flown(base))
    assert notes == ()
    for f in fields(base):
        if f.name == "name":
            continue
        assert getattr(built, f.name) == pytest.approx(getattr(base, f.name), rel=1e-12), f.name


def test_each_axis_takes_its_own_identified_gain_and_lag():
    base = preset("qdrone")
    loops = _as_flown(base)
    loops["roll"] = replace(loops["roll"], K=80.0, T1=0.3)
    loops["pitch"] = replace(loops["pitch"], K=50.0, T1=0.2)
    loops["x"] = replace(loops["x"], K=0.9, T2=0.9)
    loops["y"] = replace(loops["y"], K=0.9, T2=0.9)
    built, notes = vehicle_from_loops(base, loops)
    lin = built.linear_parameters()
    for loop in ("roll", "pitch", "x", "y"):
        for key, value in loops[loop].to_dict().items():
            if key not in ("kind", "tau"):
                assert lin.loop(loop).to_dict()[key] == pytest.approx(value, rel=1e-12)
    assert notes == ()


def test_shared_parameters_are_noted_and_missing_loops_keep_the_base():
    base = preset("qdrone")
    loops = _as_flown(base)
    del loops["yaw"]
    loops["pitch"] = replace(loops["pitch"], T_prop=0.03, tau=0.01)  # roll's motor is flown
    built, notes = vehicle_from_loops(base, loops)
    assert any(n.startswith("yaw: not identified") for n in notes)
    assert any(n.startswith("pitch: identified T_prop 0.03") for n in notes)
    assert any(n.startswith("pitch: identified tau 0.01") for n in notes)
    assert built.linear_parameters().yaw == pytest.approx(base.linear_parameters().yaw)
    assert built.motor_time_constant_s == base.motor_time_constant_s


def test_an_unknown_loop_is_refused():
    roll = preset("qdrone").linear_parameters().roll
    with pytest.raises(UnknownLoopError, match="unknown loop 'wobble'; expected one of roll"):
        vehicle_from_loops(preset("qdrone"), {"wobble": roll})


def test_an_alias_names_its_loop_and_two_names_of_one_loop_are_refused():
    base = preset("qdrone")
    loops = _as_flown(base)
    slow = replace(loops["roll"], T1=2.0 * loops["roll"].T1)
    canonical, _ = vehicle_from_loops(base, {**loops, "roll": slow})
    assert canonical.inertia_kg_m2[0] != pytest.approx(base.inertia_kg_m2[0])
    del loops["roll"]
    assert vehicle_from_loops(base, {**loops, " ROLL": slow})[0] == canonical  # any case
    with pytest.raises(SpecError, match="two processes of the altitude loop"):
        vehicle_from_loops(base, {**loops, "thrust": loops["altitude"]})
