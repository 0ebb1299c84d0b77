"""The library's simulate(): option ranges, bounded sizes, chunked flights, the cache."""

from __future__ import annotations

import dataclasses
import json
import math
import os
import subprocess
import sys
import tracemalloc

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from dnnmrft_cli.errors import PhysicalRangeError, ResourceLimitError, SpecError
from dnnmrft_cli.sim import flight as flight_module
from dnnmrft_cli.sim import jit, kernel, options
from dnnmrft_cli.sim import simulate as simulate_module
from dnnmrft_cli.sim.min_snap import min_snap
from dnnmrft_cli.sim.options import DEFAULTS, RANGES, SimulationOptions
from dnnmrft_cli.sim.simulate import SimulationResult, simulate
from dnnmrft_cli.sim.waypoints import MAX_WAYPOINTS, Waypoints

EPS = float(np.finfo(float).eps)

#: Option field -> RANGES key (the rest are checked by SimulationOptions.check).
_FIELDS = {
    "lap_s": "lap_s",
    "beta": "beta",
    "wind_m_s": "wind_m_s",
    "wind_dir_deg": "wind_dir_deg",
    "tilt_limit_deg": "tilt_limit_deg",
    "gm": "gm",
    "log_rate_hz": "log_rate_hz",
    "payload_at_s": "payload_at_s",
}


def _outside(key: str) -> st.SearchStrategy[float]:
    low, high, _, _ = RANGES[key]
    return st.one_of(
        st.just(math.nan),
        st.just(math.inf),
        st.just(-math.inf),
        st.floats(max_value=low, exclude_max=True, allow_nan=False, allow_infinity=False),
        st.floats(min_value=high, exclude_min=True, allow_nan=False, allow_infinity=False),
    )


@given(st.sampled_from(sorted(_FIELDS)).flatmap(lambda f: st.tuples(st.just(f), _outside(_FIELDS[f]))))
def test_every_value_outside_its_range_is_refused_with_the_range(case):
    name, value = case
    low, high, _unit, what = RANGES[_FIELDS[name]]
    with pytest.raises(PhysicalRangeError) as info:
        dataclasses.replace(DEFAULTS, **{name: value}).check()
    text = str(info.value)
    assert text.startswith(f"{what} must be in [{low:g}, {high:g}]"), text
    assert options.option_of(info.value) == name
    assert "--" not in text  # the library names no flag


@given(st.sampled_from(sorted(_FIELDS)).flatmap(lambda f: st.tuples(st.just(f), st.booleans())))
def test_booleans_are_not_numbers(case):
    name, value = case
    with pytest.raises(SpecError, match="must be a number"):
        dataclasses.replace(DEFAULTS, **{name: value}).check()


def test_unknown_option_names_are_refused():
    with pytest.raises(SpecError, match="unknown simulation option"):
        simulate("hover", lap=3.0)


def test_memory_is_estimated_before_anything_is_allocated(monkeypatch):
    monkeypatch.setattr(simulate_module, "MAX_MEMORY_BYTES", 50 << 20)

    def never(*args, **kwargs):
        msg = "flew past the memory limit"
        raise AssertionError(msg)

    monkeypatch.setattr(simulate_module, "fly", never)
    with pytest.raises(ResourceLimitError, match=r"would take about .* GiB"):
        simulate("hover", duration_s=600.0)


@pytest.mark.parametrize(
    ("fmt", "duration_s", "fits"),
    [(None, 900.0, True), ("csv", 900.0, True), ("mcap", 600.0, True), ("mcap", 899.0, False),
     ("ros2-mcap", 899.0, False), ("bag", 899.0, False)],
)  # fmt: skip
def test_memory_estimate_against_the_measured_peaks(fmt, duration_s, fits):
    """The 899 s hover to MCAP peaked at 2.73 GB resident, to CSV at 1.22 GB (docstring)."""
    vehicle = simulate_module.load_vehicle("qdrone")
    scenario = simulate_module.build_scenario("hover", duration_s=duration_s)
    need = simulate_module.memory_bytes(vehicle, scenario, simulate_module.Wind(), fmt)
    assert (need <= options.MAX_MEMORY_BYTES) is fits
    measured = {("csv", 900.0): 1.22e9, ("mcap", 899.0): 2.73e9, ("ros2-mcap", 899.0): 2.73e9}
    if (fmt, duration_s) in measured:  # an estimate, from above, within 15 %
        assert measured[fmt, duration_s] <= need <= 1.15 * measured[fmt, duration_s]


def test_a_lower_log_rate_fits_a_long_ros_log(tmp_path):
    vehicle = simulate_module.load_vehicle("qdrone")
    scenario = simulate_module.build_scenario("hover", duration_s=899.0)
    need = simulate_module.memory_bytes(vehicle, scenario, simulate_module.Wind(), "mcap", 100.0)
    assert need <= options.MAX_MEMORY_BYTES
    with pytest.raises(ResourceLimitError, match=r"logged at 500 Hz as mcap .* lower log rate"):
        simulate("hover", duration_s=899.0, out=tmp_path / "h.mcap")
    assert list(tmp_path.iterdir()) == []


def test_flights_run_in_chunks_and_an_interrupt_stops_them(monkeypatch, tmp_path):
    real = kernel.advance
    calls: list[tuple[int, int]] = []

    def recording(k0, k1, *args):
        calls.append((k0, k1))
        if len(calls) == 4:
            raise KeyboardInterrupt
        real(k0, k1, *args)

    monkeypatch.setattr(kernel, "advance", recording)
    monkeypatch.setattr(flight_module, "CHUNK_VEHICLE_S", 50.0)
    out = tmp_path / "h.csv"
    with pytest.raises(KeyboardInterrupt):
        simulate("hover", duration_s=600.0, out=out)
    assert len(calls) == 4
    dt = 1.0 / 1000.0
    longest = max(flight_module.CHUNK_S, 50.0)  # one vehicle
    # Steps times the rounded dt: within 2 eps of the chunk's length.
    assert all((k1 - k0) * dt <= longest * (1 + 2 * EPS) for k0, k1 in calls)
    assert [k0 for k0, _ in calls[1:]] == [k1 for _, k1 in calls[:-1]]  # contiguous
    assert not out.exists()
    assert list(tmp_path.iterdir()) == []


def test_chunks_do_not_change_the_flight(monkeypatch):
    whole = simulate("hover", duration_s=4.0, seed=3).flight.column("x")
    monkeypatch.setattr(flight_module, "CHUNK_S", 0.004)  # one outer tick per call
    monkeypatch.setattr(flight_module, "CHUNK_VEHICLE_S", 0.0)
    chunked = simulate("hover", duration_s=4.0, seed=3).flight.column("x")
    # the same arithmetic in the same order: only the call boundaries differ, so the same bits
    np.testing.assert_array_equal(chunked, whole)


def test_result_is_a_frozen_result_with_the_schema(tmp_path):
    result = simulate("hover", duration_s=3.0, out=tmp_path / "h.csv")
    assert isinstance(result, SimulationResult)
    with pytest.raises(dataclasses.FrozenInstanceError):
        result.warnings = ()  # type: ignore[misc]
    data = json.loads(result.to_json())
    assert data["schema"] == "dnnmrft.simulation/1"
    assert data["log"]["samples"] == 1500
    assert data["log"]["path"] == str(tmp_path / "h.csv")
    assert len(data["hover_offset_m"]) == 3
    assert data["metrics"]["samples"] > 0


def test_waypoints_are_bounded_and_linear_in_memory(tmp_path):
    n = 5000
    t = np.arange(n) * 0.1
    tracemalloc.start()
    trajectory = Waypoints(tuple(t), tuple((math.cos(x / 20), math.sin(x / 20), 1.0) for x in t))
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert peak < 64 << 20  # the dense solve took 8.6 GB here
    assert trajectory.duration_s == pytest.approx(t[-1])
    too_many = np.arange(MAX_WAYPOINTS + 1, dtype=float)
    with pytest.raises(ResourceLimitError, match=f"more than the {MAX_WAYPOINTS}"):
        Waypoints(tuple(too_many), tuple((0.0, 0.0, 1.0) for _ in too_many))


def test_min_snap_of_many_knots_is_optimal_everywhere():
    """The optimum is C6 (module docstring): a certificate of the banded solve."""
    rng = np.random.default_rng(4)
    times = np.cumsum(rng.uniform(0.5, 1.5, 20_000))
    pp = min_snap(times, rng.normal(size=times.size))
    for order, tol in ((1, 1e-9), (2, 1e-9), (3, 1e-9), (4, 1e-7), (5, 1e-6), (6, 1e-5)):
        starts, ends = pp.piece_ends(order)
        scale = max(np.max(np.abs(starts)), 1.0)
        assert np.max(np.abs(ends[:-1] - starts[1:])) < tol * scale, order


def test_compile_check_reads_numbas_own_index():
    """Fails loudly when a numba upgrade moves the cache index ``will_compile`` reads."""
    index = kernel.advance._cache._cache_file._load_index()
    assert isinstance(index, dict)
    assert jit.will_compile(kernel.advance) is (not index and not kernel.advance.signatures)


def test_compile_note_also_with_numba_cache_dir(tmp_path):
    code = "from dnnmrft_cli.sim import jit, kernel; print(jit.will_compile(kernel.advance))"
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)}
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True
    )
    assert out.stdout.strip() == "True"  # an empty cache folder: numba will compile


def test_options_are_documented_defaults_of_the_command_line():
    import inspect

    from dnnmrft_cli.cli.simulate import TABLE, simulate_command

    params = inspect.signature(simulate_command).parameters
    assert list(params) == [f.name for f in TABLE]
    assert params["lap"].default == DEFAULTS.lap_s
    assert params["beta"].default == DEFAULTS.beta
    assert params["scenario"].default == options.DEFAULT_SCENARIO
    assert params["size"].default == "3x1.5"
    assert set(SimulationOptions.names()) >= {"lap_s", "wind_m_s", "seed"}
