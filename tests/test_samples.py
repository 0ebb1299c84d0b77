"""The sample flight logs in ``samples/flights/`` are there, small, and what they claim.

``samples/make_samples.py`` writes them and ``samples/flights/manifest.json``; these
tests read every log back (``inspect_log``, ``read_log``) and check it against the
manifest and against the golden values of ``tests/golden/samples.json`` (written by
``tests/golden/regenerate.py``), and re-fly one flight to check that the script's
numbers are reproducible. Every comparison has a stated tolerance: nothing compares the
logs' bytes (they depend on the versions of rosbags, mcap, bz2 and zstd that wrote them)
or the simulator's floating-point results bit for bit (its kernel is compiled with
fastmath, so another CPU or numba release rounds differently).

Time: see ``docs/testing.md``; the re-flight is marked slow (on a fresh checkout numba
first compiles the simulator's kernel for it, about 30 s, and caches it under
``dnnmrft_cli/sim/__pycache__``, or ``NUMBA_CACHE_DIR``, for later runs).
"""

from __future__ import annotations

import importlib.util
import json
import sys
from functools import cache
from pathlib import Path
from typing import Any

import numba
import numpy as np
import pytest

from dnnmrft_cli.logs.extract import read_log
from dnnmrft_cli.logs.profiles import load_profile
from dnnmrft_cli.mrft.inspection import inspect_log
from tests.golden import regenerate as golden

ROOT = Path(__file__).resolve().parent.parent
SAMPLES = ROOT / "samples"
FLIGHTS = SAMPLES / "flights"
MANIFEST = json.loads((FLIGHTS / "manifest.json").read_text(encoding="utf-8"))
LIMIT_BYTES = 5_000_000
LOOPS = ("roll", "pitch", "altitude", "x", "y")
FORMATS = ("bag", "ros2-mcap", "csv")
VEHICLES = ("qdrone", "qdrone-payload")
PERIOD_TOLERANCE = 0.03
AMPLITUDE_TOLERANCE = 0.10
RMSE_LIMIT_M = 0.05
#: Re-flying a flight on another machine: the limit cycle's period and amplitude within
#: REFLY_REL of the manifest's, every logged sample within half a rounding step plus
#: REFLY_ATOL (channel units: m, rad, ...) of the re-flown value. Measured: a CPU without
#: FMA (NUMBA_CPU_NAME=generic) moves period and amplitude by < 2e-14 relative and no
#: logged sample at all; a change of the simulator's physics moves them by far more.
REFLY_REL = 1e-6
REFLY_ATOL = 1e-6
GOLDEN = json.loads(golden.GOLDEN.read_text(encoding="utf-8"))


def _files(scenario: str) -> list[tuple[dict[str, Any], dict[str, Any]]]:
    return [
        (fl, f) for fl in MANIFEST["flights"] if fl["scenario"] == scenario for f in fl["files"]
    ]


def _id(case: tuple[dict[str, Any], dict[str, Any]]) -> str:
    return case[1]["path"]


@cache
def _script() -> Any:
    """``samples/make_samples.py`` as a module (no bytecode left in ``samples/``)."""
    spec = importlib.util.spec_from_file_location("make_samples", SAMPLES / "make_samples.py")
    assert spec is not None
    assert spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules["make_samples"] = module  # dataclasses look their module up
    before, sys.dont_write_bytecode = sys.dont_write_bytecode, True
    try:
        spec.loader.exec_module(module)
    finally:
        sys.dont_write_bytecode = before
    return module


@cache
def _channels(path: str) -> dict[str, Any]:
    return read_log(str(SAMPLES / path), load_profile("dnnmrft")).channels


def test_the_manifest_lists_every_log_and_the_logs_match_it():
    listed = {f["path"] for fl in MANIFEST["flights"] for f in fl["files"]}
    present = {p.relative_to(SAMPLES).as_posix() for p in FLIGHTS.iterdir()}
    assert present - {"flights/manifest.json"} == listed
    assert set(GOLDEN["logs"]) == listed, "rerun tests/golden/regenerate.py"
    assert GOLDEN["tolerances"] == {"samples": "exact", **golden.TOLERANCES}


@pytest.mark.parametrize("path", sorted(GOLDEN["logs"]))
def test_each_log_decodes_to_its_golden_values(path):
    # Within the golden file's tolerances; "rerun tests/golden/regenerate.py" when the
    # samples were rewritten on purpose (samples/make_samples.py).
    channels = _channels(path)
    actual = {"logs": {path: {n: golden.channel_stats(c.t, c.values) for n, c in channels.items()}}}
    expected = {"logs": {path: GOLDEN["logs"][path]}}
    assert golden.differences(expected, actual) == []


def test_every_vehicle_has_both_flights_in_every_format_with_its_own_gains():
    flights = {(fl["vehicle"], fl["scenario"]): fl for fl in MANIFEST["flights"]}
    assert set(flights) == {(v, s) for v in VEHICLES for s in ("mrft", "figure8")}
    for fl in flights.values():
        assert sorted(f["format"] for f in fl["files"]) == sorted(FORMATS)
        assert fl["status"] == "ok"
        assert set(fl["gain_sources"].values()) == {"tuned"}  # on the vehicle itself
        assert isinstance(fl["seed"], int)
    assert len({fl["seed"] for fl in flights.values()}) == len(flights)
    for vehicle in VEHICLES:
        assert [t["loop"] for t in flights[vehicle, "mrft"]["mrft"]] == list(LOOPS)
        assert flights[vehicle, "figure8"]["mrft"] == []
        assert flights[vehicle, "figure8"]["duration_s"] == 12.0
    # the payload vehicle flies with its own gains (Gains Set II), not the QDrone's
    assert flights["qdrone", "mrft"]["gains"] != flights["qdrone-payload", "mrft"]["gains"]


def test_samples_stay_under_five_megabytes():
    total = sum(
        p.stat().st_size
        for p in SAMPLES.rglob("*")
        if p.is_file()
        and "__pycache__" not in p.parts
        and "tuning" not in p.relative_to(SAMPLES).parts[1:2]  # `dnnmrft tune`, git-ignored
    )
    assert total <= LIMIT_BYTES


@pytest.mark.parametrize("case", _files("mrft"), ids=_id)
def test_inspect_finds_each_mrft_test_with_the_recorded_cycle(case):
    flight, file = case
    found = inspect_log(SAMPLES / file["path"], "dnnmrft")
    assert found.format == {"bag": "rosbag1", "ros2-mcap": "rosbag2", "csv": "csv"}[file["format"]]
    usable = {s.loop: s for s in found.usable_segments}
    assert sorted(usable) == sorted(LOOPS)
    assert len(found.usable_segments) == len(LOOPS)
    for test in flight["mrft"]:
        s = usable[test["loop"]]
        assert test["start_s"] - 0.05 <= s.t_start < s.t_end <= test["stop_s"] + 0.05
        assert s.h == pytest.approx(test["h"], rel=1e-3)
        assert s.n_cycles >= 6
        assert s.period_s == pytest.approx(test["period_s"], rel=PERIOD_TOLERANCE)
        assert s.amplitude == pytest.approx(test["amplitude"], rel=AMPLITUDE_TOLERANCE)
        assert s.period_s == pytest.approx(test["model_period_s"], rel=0.05)


@pytest.mark.parametrize("case", _files("figure8"), ids=_id)
def test_figure_eights_track_their_reference(case):
    flight, file = case
    channels = _channels(file["path"])
    t = channels["x"].t
    lo, hi = flight["trajectory_window_s"]
    assert t[-1] == pytest.approx(flight["duration_s"], abs=0.02)
    window = (t >= lo) & (t <= hi)
    error = np.column_stack(
        [channels[a].values - channels[f"{a}_ref"].values for a in ("x", "y", "z")]
    )[window]
    rmse = float(np.sqrt(np.mean(np.sum(error**2, axis=1))))
    assert rmse < RMSE_LIMIT_M
    assert rmse == pytest.approx(flight["metrics"]["rmse_3d_m"], abs=2e-3)
    ref = np.column_stack([channels[f"{a}_ref"].values for a in ("x", "y")])[window]
    assert np.ptp(ref[:, 1]) == pytest.approx(3.0, abs=0.01)  # 3 m long, along y
    assert np.ptp(ref[:, 0]) == pytest.approx(1.5, abs=0.01)
    assert inspect_log(SAMPLES / file["path"]).usable_segments == []


@pytest.mark.parametrize("flight", MANIFEST["flights"], ids=lambda fl: fl["name"])
def test_the_three_formats_of_a_flight_hold_the_same_numbers(flight):
    by_format = {f["format"]: _channels(f["path"]) for f in flight["files"]}
    csv = by_format["csv"]
    assert len(csv) == 20
    for fmt in ("bag", "ros2-mcap"):
        other = by_format[fmt]
        assert set(other) == set(csv)
        for name, channel in csv.items():
            if name == "mrft":
                continue  # a marker in the ROS logs, a column in the CSV
            np.testing.assert_allclose(other[name].t, channel.t, atol=1e-9, err_msg=name)
            np.testing.assert_allclose(other[name].values, channel.values, atol=1e-9, err_msg=name)
        assert other["x"].samples == flight["samples"]


@pytest.mark.slow
def test_the_script_reproduces_its_numbers():
    # Fails once the simulator flies differently: rerun samples/make_samples.py and
    # tests/golden/regenerate.py, review, commit.
    script = _script()
    entry = next(fl for fl in MANIFEST["flights"] if fl["name"] == "qdrone_mrft")
    flight = next(f for f in script.FLIGHTS if f.name == "qdrone_mrft")
    assert flight.seed == entry["seed"]
    threads = numba.get_num_threads()
    numba.set_num_threads(1)  # one vehicle: threads only wait on each other on a busy CPU
    try:
        result = script.fly(flight)
    finally:
        numba.set_num_threads(threads)
    for test, cycle in zip(entry["mrft"], result.mrft, strict=True):
        assert cycle.loop == test["loop"]
        assert cycle.cycles == test["cycles"]
        assert cycle.period_s == pytest.approx(test["period_s"], rel=REFLY_REL)
        assert cycle.amplitude == pytest.approx(test["amplitude"], rel=REFLY_REL)
        assert cycle.model_period_s == pytest.approx(test["model_period_s"], rel=REFLY_REL)
    t, channels = result.channels(script.RATE_HZ)  # not rounded
    logged = _channels("flights/qdrone_mrft.csv")
    half_step = 0.5 * 10.0 ** -MANIFEST["decimals"]
    np.testing.assert_allclose(logged["x"].t, t, rtol=0, atol=1e-6)  # logged to 1 us
    for name in ("x", "z", "roll", "pitch", "u_roll", "u_thrust", "a_x"):
        np.testing.assert_allclose(
            logged[name].values, channels[name], rtol=0, atol=half_step + REFLY_ATOL, err_msg=name
        )
    np.testing.assert_array_equal(logged["mrft"].values, channels["mrft"])  # loop codes
