# ruff: noqa: INP001, T201 - a script, not a module of the package; it prints its table
"""Regenerate the sample flight logs in ``samples/flights/`` (``samples/README.md``).

Run from anywhere::

    python samples/make_samples.py

For each vehicle (``qdrone``, ``qdrone-payload``: the built-in presets, each flown with
gains tuned on its own linearisation by :func:`dnnmrft_cli.sim.gains.flight_gains`) it
flies two simulated flights with fixed seeds:

- ``mrft``: hover at (0, 0, 1) m, then MRFT tests of roll, pitch, altitude, x and y one
  after another (each at the defaults of ``dnnmrft simulate``: ``h`` is each loop's
  ``mrft_h`` in :mod:`dnnmrft_cli.loops`, ``beta = -0.73``), 1.5 s of normal
  flight before, between and after the tests;
- ``figure8``: the 3 x 1.5 m figure-eight with an 8 s lap (``dnnmrft simulate --scenario figure8``),
  2 s of hover before and after.

Each flight is written at :data:`RATE_HZ` in three formats: a ROS1 bag (bz2 chunks), a
ROS2 bag directory with MCAP storage (file compression, zstd) and a CSV file, all three
holding the same numbers: every channel rounded to :data:`DECIMALS` decimals (0.1 mm,
0.1 mrad: about the simulated sensor noise, and what keeps ``samples/`` under 5 MB).
``samples/flights/manifest.json`` records, per flight, the seed, the gains, each MRFT
test's flown limit cycle beside the linear model's and, per file, its format, size and
SHA-256 (``tests/test_samples.py`` checks the logs against it). The script prints a
table of what it wrote, and whether each file's bytes changed from the previous
manifest.
"""

from __future__ import annotations

import hashlib
import json
import sys
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dnnmrft_cli import __version__
from dnnmrft_cli.logs.write import (
    Stream,
    flight_messages,
    typestore_for,
    write_flight,
    write_messages,
)
from dnnmrft_cli.sim.flight import MrftInjection
from dnnmrft_cli.sim.gains import flight_gains
from dnnmrft_cli.sim.scenario import Scenario, build_scenario, mrft_parameters
from dnnmrft_cli.sim.simulate import SimulationResult, simulate
from dnnmrft_cli.sim.trajectories import Hover
from dnnmrft_cli.sim.vehicle import PRESETS

HERE = Path(__file__).resolve().parent
OUT = HERE / "flights"
MANIFEST = OUT / "manifest.json"
SCHEMA = "dnnmrft.samples/1"

#: Log rate of every sample [Hz] (the simulator logs at 500 Hz; every 4th sample).
RATE_HZ = 125.0
#: Decimals every channel is rounded to before writing (all three formats alike).
DECIMALS = 4
#: Hover before the first MRFT test, between tests, after the last [s].
LEAD_S, GAP_S, TAIL_S = 1.5, 1.5, 1.5
#: MRFT loops in flight order, and each test's length per vehicle [s]: about 8.5
#: periods of the limit cycle the linear model predicts, plus 0.5 s, in 0.5 s steps (so
#: that at least :data:`MIN_STEADY_CYCLES` steady cycles follow the transient; checked).
LOOPS = ("roll", "pitch", "altitude", "x", "y")
TEST_S: dict[str, dict[str, float]] = {
    "qdrone": {"roll": 3.0, "pitch": 3.0, "altitude": 4.0, "x": 7.5, "y": 7.5},
    "qdrone-payload": {"roll": 3.5, "pitch": 3.5, "altitude": 5.0, "x": 10.0, "y": 10.0},
}
MIN_STEADY_CYCLES = 6
#: Channels of ``/uav/reference``.
REFERENCE = ("x_ref", "y_ref", "z_ref")
#: (vehicle, scenario) -> seed of the simulator's noise.
SEEDS: dict[tuple[str, str], int] = {
    ("qdrone", "mrft"): 101,
    ("qdrone", "figure8"): 102,
    ("qdrone-payload", "mrft"): 201,
    ("qdrone-payload", "figure8"): 202,
}
#: format -> (file name suffix, compression passed to the writer).
FORMATS: dict[str, tuple[str, str | None]] = {
    "bag": (".bag", "bz2"),
    "ros2-mcap": ("", "file"),
    "csv": (".csv", None),
}


@dataclass(frozen=True)
class Flight:
    """One sample flight: its name, vehicle, scenario and seed."""

    vehicle: str
    scenario: str

    @property
    def name(self) -> str:
        """File stem: ``<vehicle>_<scenario>``."""
        return f"{self.vehicle}_{self.scenario}"

    @property
    def seed(self) -> int:
        """The simulator's seed."""
        return SEEDS[self.vehicle, self.scenario]


FLIGHTS = tuple(Flight(v, s) for v in TEST_S for s in ("mrft", "figure8"))


def mrft_scenario(vehicle: str) -> Scenario:
    """Hover, then one MRFT test per loop of :data:`LOOPS`, :data:`GAP_S` apart."""
    tests = []
    t = LEAD_S
    for loop in LOOPS:
        length = TEST_S[vehicle][loop]
        tests.append(MrftInjection(loop, mrft_parameters(loop), t, t + length))
        t += length + GAP_S
    duration = t - GAP_S + TAIL_S
    return Scenario("mrft", Hover((0.0, 0.0, 1.0), duration), 0.0, 0.0, tuple(tests))


def scenario_of(flight: Flight) -> Scenario:
    """The scenario ``flight`` flies."""
    if flight.scenario == "mrft":
        return mrft_scenario(flight.vehicle)
    return build_scenario("figure8", size=(3.0, 1.5), lap_s=8.0, laps=1)


def fly(flight: Flight) -> SimulationResult:
    """Simulate ``flight`` (the vehicle with its own tuned gains, no wind)."""
    vehicle = PRESETS[flight.vehicle]
    gains, sources = flight_gains(vehicle)
    result = simulate(scenario_of(flight), vehicle, gains, gain_sources=sources, seed=flight.seed)
    if result.status != "ok":
        msg = f"{flight.name}: the flight failed ({result.status})"
        raise RuntimeError(msg)
    for cycle in result.mrft:
        if cycle.cycles < MIN_STEADY_CYCLES:
            msg = f"{flight.name}: {cycle.loop} MRFT has {cycle.cycles} steady cycles"
            raise RuntimeError(msg)
    return result


def log_channels(result: SimulationResult) -> tuple[NDArray[np.float64], dict[str, Any]]:
    """Times and channels as written: at :data:`RATE_HZ`, rounded to :data:`DECIMALS`."""
    t, channels = result.channels(RATE_HZ)
    rounded = {
        name: values if values.dtype.kind == "i" else np.round(values, DECIMALS) + 0.0
        for name, values in channels.items()
    }
    return np.round(t, 6) + 0.0, rounded


def streams_of(t: NDArray[np.float64], channels: dict[str, Any]) -> list[Stream]:
    """The position reference in a stream of its own, the rest in another (one time base).

    So ``/uav/reference`` keeps the identity orientation (the trajectories' heading is 0)
    rather than taking the attitude controller's yaw setpoint (``yaw_ref``, which the
    writer copies into it when both are in one stream).
    """
    ref = {name: channels[name] for name in REFERENCE}
    rest = {name: values for name, values in channels.items() if name not in REFERENCE}
    return [Stream(t, rest), Stream(t, ref)]


def write(path: Path, fmt: str, streams: list[Stream]) -> None:
    """Write ``streams`` as ``fmt`` (compressed as :data:`FORMATS` says)."""
    compression = FORMATS[fmt][1]
    if compression is None:
        write_flight(path, fmt, streams, overwrite=True)
        return
    store = typestore_for(fmt)
    messages = flight_messages(streams, store)
    write_messages(path, fmt, messages, typestore=store, compression=compression, overwrite=True)


def _files(path: Path) -> Iterator[Path]:
    if path.is_dir():
        yield from sorted(p for p in path.rglob("*") if p.is_file())
    else:
        yield path


def size_of(path: Path) -> int:
    """Bytes of a file, or of every file in a directory."""
    return sum(p.stat().st_size for p in _files(path))


def digest(path: Path) -> str:
    """SHA-256 of a file, or of a directory's files (relative name, then bytes)."""
    h = hashlib.sha256()
    for p in _files(path):
        if path.is_dir():
            h.update(p.relative_to(path).as_posix().encode() + b"\0")
        h.update(p.read_bytes())
    return h.hexdigest()


def flight_entry(flight: Flight, result: SimulationResult, samples: int) -> dict[str, Any]:
    """The manifest's facts about one flight (its files are added by the caller)."""
    scenario = result.scenario
    tests = []
    for test, cycle in zip(scenario.mrft, result.mrft, strict=True):
        tests.append(
            {
                "loop": test.loop,
                "start_s": test.start_s,
                "stop_s": test.stop_s,
                "h": test.params.h,
                "beta": test.params.beta,
                "period_s": cycle.period_s,
                "amplitude": cycle.amplitude,
                "cycles": cycle.cycles,
                "model_period_s": cycle.model_period_s,
                "model_amplitude": cycle.model_amplitude,
            }
        )
    metrics = None
    if result.metrics is not None:
        m = result.metrics
        metrics = {
            "rmse_plane_m": m.rmse_plane,
            "rmse_3d_m": m.rmse_3d,
            "ce_max_m": m.ce_max,
        }
    return {
        "name": flight.name,
        "vehicle": flight.vehicle,
        "scenario": flight.scenario,
        "seed": flight.seed,
        "duration_s": scenario.duration_s,
        "trajectory_window_s": [scenario.lead_s, scenario.lead_s + scenario.trajectory.duration_s],
        "rate_hz": RATE_HZ,
        "samples": samples,
        "status": result.status,
        "saturation_s": float(result.flight.saturation_s[0]),
        "warnings": result.warnings,
        "gains": result.gains.to_dict(),
        "gain_sources": result.gain_sources,
        "mrft": tests,
        "metrics": metrics,
        "files": [],
    }


def _pct(flown: float, model: float) -> str:
    return f"{100.0 * (flown / model - 1.0):+.1f}%"


def print_tables(flights: list[dict[str, Any]], rows: list[tuple[str, str, int, str]]) -> None:
    """What was written, and each MRFT test's limit cycle flown and predicted."""
    total = sum(size_of(p) for p in HERE.rglob("*") if p.is_file() and _counted(p))
    print(f"samples/flights: {RATE_HZ:g} Hz, every channel rounded to {DECIMALS} decimals")
    print(f"{'file':<38} {'format':<10} {'bytes':>9}  vs the last manifest")
    for rel, fmt, size, change in rows:
        print(f"{rel:<38} {fmt:<10} {size:>9}  {change}")
    print(f"{'samples/ (all files)':<38} {'':<10} {total:>9}  (limit 5000000)")
    print()
    print("MRFT tests: limit cycle flown (simulator's 500 Hz log) / linear model's prediction")
    head = ("flight", "loop", "period s", "model s", "diff", "amplitude", "model", "diff", "cycles")
    line = "{:<20} {:<9} {:>8} {:>8} {:>6} {:>9} {:>9} {:>6} {:>6}"
    print(line.format(*head))
    for entry in flights:
        for c in entry["mrft"]:
            print(
                line.format(
                    entry["name"],
                    c["loop"],
                    f"{c['period_s']:.4f}",
                    f"{c['model_period_s']:.4f}",
                    _pct(c["period_s"], c["model_period_s"]),
                    f"{c['amplitude']:.5f}",
                    f"{c['model_amplitude']:.5f}",
                    _pct(c["amplitude"], c["model_amplitude"]),
                    c["cycles"],
                )
            )
    print("(amplitude: rad for roll and pitch, m for altitude, x and y)")
    for entry in flights:
        if entry["metrics"]:
            m = entry["metrics"]
            print(
                f"{entry['name']}: tracking RMSE over the lap {100 * m['rmse_plane_m']:.2f} cm "
                f"in the plane, {100 * m['rmse_3d_m']:.2f} cm in 3-D"
            )
    for entry in flights:
        for warning in entry["warnings"]:
            print(f"{entry['name']}: {warning}")


def _counted(path: Path) -> bool:
    """Not a git-ignored leftover (bytecode, ``dnnmrft tune`` output in a workspace)."""
    parts = path.relative_to(HERE).parts
    return "__pycache__" not in parts and "tuning" not in parts[1:2]


def main() -> int:
    """Write every sample and the manifest; print the tables."""
    import numba  # type: ignore[import-untyped]

    # One vehicle per flight: the kernel's parallel loop has nothing to share out, and
    # on a busy machine its threads only wait on each other (same numbers either way).
    numba.set_num_threads(1)
    OUT.mkdir(parents=True, exist_ok=True)
    previous: dict[str, str] = {}
    if MANIFEST.is_file():
        old = json.loads(MANIFEST.read_text(encoding="utf-8"))
        previous = {f["path"]: f["sha256"] for fl in old["flights"] for f in fl["files"]}
    flights = []
    rows = []
    for flight in FLIGHTS:
        result = fly(flight)
        t, channels = log_channels(result)
        streams = streams_of(t, channels)
        entry = flight_entry(flight, result, int(t.size))
        for fmt, (suffix, compression) in FORMATS.items():
            path = OUT / f"{flight.name}{suffix}"
            write(path, fmt, streams)
            rel = path.relative_to(HERE).as_posix()
            sha = digest(path)
            size = size_of(path)
            entry["files"].append(
                {
                    "path": rel,
                    "format": fmt,
                    "compression": compression,
                    "bytes": size,
                    "sha256": sha,
                }
            )
            change = "new" if rel not in previous else "same"
            if previous.get(rel, sha) != sha:
                change = "changed"
            rows.append((rel, fmt, size, change))
        flights.append(entry)
    manifest = {
        "schema": SCHEMA,
        "generator": "samples/make_samples.py",
        "dnnmrft_version": __version__,
        "rate_hz": RATE_HZ,
        "decimals": DECIMALS,
        "flights": flights,
    }
    MANIFEST.write_text(json.dumps(manifest, indent=2) + "\n", encoding="utf-8")
    print_tables(flights, rows)
    return 0


if __name__ == "__main__":
    sys.exit(main())
