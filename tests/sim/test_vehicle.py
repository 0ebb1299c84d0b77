"""Vehicles: presets, the hover linearisation, construction from identified parameters, TOML."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from dnnmrft_cli.errors import PhysicalRangeError, SpecError
from dnnmrft_cli.plant.models import InnerProcess, LateralProcess
from dnnmrft_cli.sim.vehicle import GRAVITY, PRESETS, Vehicle, load_vehicle, preset

EPS = float(np.finfo(float).eps)

# seed Table MRFT_OAC_results (Y and roll loops)
NO_PAYLOAD = {"K_in": 68.0, "T_prop": 0.064, "T1": 0.2494, "tau_in": 0.0009,
              "K_out": 1.1516, "T2": 1.1629, "tau_out": 0.0005}  # fmt: skip
PAYLOAD = {"K_in": 37.46, "T_prop": 0.0498, "T1": 0.1938, "tau_in": 0.014,
           "K_out": 5.01, "T2": 6.0, "tau_out": 0.0005}  # fmt: skip


@pytest.mark.parametrize(("name", "table"), [("qdrone", NO_PAYLOAD), ("qdrone-payload", PAYLOAD)])
def test_preset_linearises_to_the_seed_table(name, table):
    vehicle = PRESETS[name]
    lin = vehicle.linear_parameters()
    # tau_out comes back as (tau_out + attitude delay) - attitude delay: to the rounding of
    # the position delay, the larger of the two.
    tau_tol = 4 * EPS * vehicle.position_delay_s
    for loop in (lin.roll, lin.pitch):
        assert float(loop.K) == pytest.approx(table["K_in"], rel=1e-12)
        assert float(loop.T_prop) == pytest.approx(table["T_prop"], rel=1e-12)
        assert float(loop.T1) == pytest.approx(table["T1"], rel=1e-12)
        assert float(loop.tau) == pytest.approx(table["tau_in"], rel=1e-12)
    for loop in (lin.x, lin.y):
        assert float(loop.K) == pytest.approx(table["K_out"], rel=1e-12)
        assert float(loop.T2) == pytest.approx(table["T2"], rel=1e-12)
        assert float(loop.tau) == pytest.approx(table["tau_out"], rel=0, abs=tau_tol)


def test_qdrone_is_the_seeds_airframe():
    q = PRESETS["qdrone"]
    assert q.mass_kg == 1.125
    assert q.thrust_to_weight == pytest.approx(1.9)
    assert q.hover_command == pytest.approx(1 / 1.9)
    # K_out = T2 g / a_g when the lateral inertia is the mass; the seed's K_out < T2 asks
    # for 1.2 % more lateral inertia
    assert q.lateral_mass_kg / q.mass_kg == pytest.approx(
        GRAVITY * 1.1629 / (9.79 * 1.1516), rel=1e-12
    )
    assert PRESETS["qdrone-payload"].max_rotor_thrust_n == q.max_rotor_thrust_n


def test_linearisation_formulas_by_hand():
    v = PRESETS["qdrone"]
    lin = v.linear_parameters()
    f4 = 4 * v.max_rotor_thrust_n
    assert float(lin.altitude.K) == pytest.approx(f4 / v.drag_n_s_m[2])
    assert float(lin.altitude.T1) == pytest.approx(v.mass_kg / v.drag_n_s_m[2])
    assert float(lin.altitude.tau) == pytest.approx(v.motor_delay_s + v.position_delay_s)
    assert float(lin.yaw.K) == pytest.approx(
        f4 * v.yaw_coefficient_m / v.rotational_drag_n_m_s[2]
    )


def test_from_identified_round_trip():
    inner = InnerProcess(K=50.0, T_prop=0.03, T1=0.4, tau=0.005)
    outer = LateralProcess(K=2.0, T2=2.2, tau=0.002)
    v = Vehicle.from_identified(name="mine", inner=inner, outer=outer, mass_kg=2.0)
    lin = v.linear_parameters()
    assert float(lin.roll.K) == pytest.approx(50.0)
    assert float(lin.roll.tau) == pytest.approx(0.005)
    assert float(lin.y.K) == pytest.approx(2.0)
    assert float(lin.y.T2) == pytest.approx(2.2)
    assert float(lin.y.tau) == pytest.approx(0.002)
    assert v.thrust_to_weight == pytest.approx(1.9)


def test_rates_must_divide():
    with pytest.raises(PhysicalRangeError, match="divide"):
        replace(PRESETS["qdrone"], inner_hz=300.0)
    with pytest.raises(PhysicalRangeError, match="hover"):
        replace(PRESETS["qdrone"], max_rotor_thrust_n=2.0)
    with pytest.raises(PhysicalRangeError, match="positive"):
        replace(PRESETS["qdrone"], mass_kg=-1.0)


def test_toml_identified_and_physical(tmp_path):
    ident = tmp_path / "ident.toml"
    ident.write_text(
        'name = "quad"\nmass_kg = 1.5\nthrust_to_weight = 2.2\n'
        "[identified]\n"
        "inner = { K = 40.0, T_prop = 0.05, T1 = 0.3, tau = 0.004 }\n"
        "outer = { K = 1.0, T2 = 1.0, tau = 0.001 }\n"
    )
    v = load_vehicle(ident)
    assert v.name == "quad"
    assert v.thrust_to_weight == pytest.approx(2.2)
    assert float(v.linear_parameters().pitch.K) == pytest.approx(40.0)
    physical = tmp_path / "phys.toml"
    q = PRESETS["qdrone"].to_dict()
    lines = [f"{k} = {v!r}" if isinstance(v, str) else f"{k} = {v}" for k, v in q.items()]
    physical.write_text("\n".join(lines).replace("'", '"') + "\n")
    again = load_vehicle(physical)
    assert again == PRESETS["qdrone"]


IDENTIFIED = (
    "mass_kg = 1.0\n[identified]\ninner = { K = 1, T_prop = 0.05, T1 = 0.3, tau = 0.01 }\n"
    "outer = { K = 1, T2 = 1, tau = 0.001 }"
)


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("mass_kg = [", "not valid TOML"),
        ('mass_kg = "heavy"', "must be a number"),
        ("mass_kg = 1.0\nwings = 2", "unknown keys"),
        ("[identified]\ninner = { K = 1 }", "identified"),
        ("mass_kg = 1.0", "missing"),
        (IDENTIFIED.replace("[identified]\n", "[identified]\ninner_hz = 333\n"), "above the"),
        (IDENTIFIED.replace("tau = 0.001 }", "tau = 0.001, extra = 3 }"), "identified.outer"),
    ],
)
def test_bad_toml(tmp_path, text, match):
    path = tmp_path / "bad.toml"
    path.write_text(text + "\n")
    with pytest.raises(SpecError, match=match):
        load_vehicle(path)


def test_unknown_preset():
    with pytest.raises(SpecError, match="unknown vehicle"):
        preset("x500")
    with pytest.raises(SpecError, match="unknown vehicle"):
        load_vehicle("x500")
    assert math.isfinite(PRESETS["qdrone"].hover_command)
