"""The seed's pipeline on the QDrone samples: identify, tune, fly the figure-eight.

What ``docs/identification_pipeline.py`` runs for each QDrone preset (``qdrone``: no
payload; ``qdrone-payload``: the re-identification of the seed's Flight 3):

1. :func:`identify_vehicle`: the sample MRFT flight ``<vehicle>_mrft.bag`` (roll, pitch,
   altitude, x, y) identified as ``dnnmrft identify`` does, and every identified loop
   tuned as ``dnnmrft tune --workspace`` does (the default structures: PD inner loops,
   PD_in/PD_out for x and y).
2. :func:`compare_flights`: the 3 x 1.5 m figure-eight in 8 s (one lap, the sample
   figure-eight's seed) with the identified gains, with gains tuned on the nominal
   linearisation (:func:`~dnnmrft_cli.sim.gains.flight_gains`, what the samples fly) and
   with gains tuned on the effective process (:func:`effective_gains`: what a perfect
   identification of the loop as flown gives). Altitude flies its identification tuned in
   the phase-margin box of the reference flight's altitude (:data:`ALTITUDE_PM_DEG`), so
   that the flights differ by the identification only; yaw is not in the MRFT flights and
   flies the same gains in all.
3. The extras: :func:`attribution` (the reference gains with the identified ones put in
   for one group of loops at a time), :func:`refly_lateral` (the x and y MRFT tests flown
   again with the identified inner PDs, the seed's order) and :func:`sensitivity` (the
   reference x and y PDs scaled by known factors: how the ``J`` and RMSE targets relate).

The truths and the joint cost are :mod:`.pipeline_truth`'s; a run's rows and report
:mod:`.pipeline_run`'s.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, replace
from pathlib import Path

from dnnmrft_cli.errors import MissingResultError, SpecError
from dnnmrft_cli.identification.identify import IdentificationModels
from dnnmrft_cli.identification.identify_log import Identification, identify_log
from dnnmrft_cli.loops import LATERAL_LOOPS, LOOP_NAMES
from dnnmrft_cli.plant.controller import PidGains
from dnnmrft_cli.plant.models import InnerProcess, LateralProcess
from dnnmrft_cli.sim.flight import FlightGains, MrftInjection
from dnnmrft_cli.sim.gains import SUPPORT_CONSTRAINTS, flight_gains
from dnnmrft_cli.sim.scenario import Scenario, build_scenario, mrft_parameters
from dnnmrft_cli.sim.simulate import SimulationResult, simulate
from dnnmrft_cli.sim.trajectories import Hover
from dnnmrft_cli.sim.vehicle import PRESETS, Vehicle
from dnnmrft_cli.training.pipeline_truth import loop_cost, true_tuning, truths
from dnnmrft_cli.tuning.results import Tuning, tune

__all__ = [
    "ALTITUDE_PM_DEG",
    "FIGURE8_SEED",
    "GROUPS",
    "J_TARGET",
    "LOOPS",
    "RMSE_TOLERANCE",
    "SCALES",
    "VEHICLES",
    "FlightComparison",
    "SensitivityPoint",
    "VehicleIdentification",
    "attribution",
    "compare_flights",
    "effective_gains",
    "fly_figure8",
    "identify_vehicle",
    "lateral_scenario",
    "pipeline_tunings",
    "refly_lateral",
    "rmse",
    "sensitivity",
    "vehicle_check",
]

VEHICLES = ("qdrone", "qdrone-payload")
#: Loops of the sample MRFT flights, in the order identified.
LOOPS = ("roll", "pitch", "altitude", "x", "y")
#: Seed of each vehicle's sample figure-eight and MRFT flight (samples/make_samples.py).
FIGURE8_SEED = {"qdrone": 102, "qdrone-payload": 202}
MRFT_SEED = {"qdrone": 101, "qdrone-payload": 201}
#: Length of each lateral MRFT test [s], and the hover around them, as the samples fly.
LATERAL_TEST_S = {"qdrone": 7.5, "qdrone-payload": 10.0}
HOVER_S = 1.5
#: Log rate of the samples [Hz].
LOG_RATE_HZ = 125.0
#: Largest joint cost of the identified gains on the effective process (issue 9).
J_TARGET = 1.05
#: Largest relative RMSE difference from the reference flight (either way).
RMSE_TOLERANCE = 0.10
#: The altitude loop's phase-margin floor in the flights (the simulator's support loops).
ALTITUDE_PM_DEG = SUPPORT_CONSTRAINTS.phase_margin_deg[0]
#: Figure-eight of the seed's flights: size [m], lap [s], laps.
FIGURE8_SIZE_M = (3.0, 1.5)
FIGURE8_LAP_S = 8.0
FIGURE8_LAPS = 1
#: Loop groups whose identified gains :func:`attribution` flies alone.
GROUPS = (("roll", "pitch"), ("altitude",), ("x",), ("y",), ("x", "y"))
#: Factors :func:`sensitivity` scales the true-parameter x/y PD by.
SCALES = (0.8, 0.9, 0.95, 1.05, 1.1, 1.2)


# ----------------------------------------------------------------------- identification


@dataclass(frozen=True)
class VehicleIdentification:
    """One vehicle's sample MRFT flight identified, and every identified loop tuned."""

    vehicle: str
    identification: Identification
    tunings: dict[str, Tuning]


def _tuned(
    processes: Mapping[str, InnerProcess | LateralProcess], loops: tuple[str, ...]
) -> dict[str, Tuning]:
    """``loops`` tuned as ``dnnmrft tune --workspace`` tunes them (x/y on their inner)."""
    out = {}
    for loop in loops:
        inner_name = LATERAL_LOOPS.get(loop)
        if inner_name is None:
            out[loop] = tune(loop, processes[loop])
            continue
        inner = processes.get(inner_name)
        if not isinstance(inner, InnerProcess):
            msg = f"the {loop} loop acts through the {inner_name} loop: it is not identified"
            raise MissingResultError(msg)
        out[loop] = tune(loop, processes[loop], inner=inner)
    return out


def _identified_loops(identification: Identification) -> dict[str, InnerProcess | LateralProcess]:
    """What the workspace keeps: each loop's last identified process, inner loops first."""
    # The processes as the tests flew them (the test's hold in the delay): the tuning
    # here is continuous and meets the controller's hold as delay.
    kept = {
        r.loop: r.process if r.identified is None else r.identified.as_tested()
        for r in identification.records()
    }
    return {loop: kept[loop] for loop in LOOP_NAMES if loop in kept}


def identify_vehicle(
    name: str, models: IdentificationModels, flights: Path
) -> VehicleIdentification:
    """``dnnmrft identify`` of ``flights/<name>_mrft.bag``, then ``dnnmrft tune --workspace``."""
    found = identify_log(flights / f"{name}_mrft.bag", models=models)
    processes = _identified_loops(found)
    return VehicleIdentification(name, found, _tuned(processes, tuple(processes)))


def pipeline_tunings(identified: VehicleIdentification) -> dict[str, Tuning]:
    """The tunings flown, by label: the identified ones, altitude in the flights' PM box."""
    out = {}
    for loop, tuning in identified.tunings.items():
        chosen = tuning
        if loop == "altitude":
            assert isinstance(tuning.process, InnerProcess)  # noqa: S101
            chosen = tune(loop, tuning.process, pm=ALTITUDE_PM_DEG)
        out[f"identified {loop}"] = chosen
    return out


def vehicle_check(vehicle: Vehicle, tunings: dict[str, Tuning]) -> str | None:
    """What ``dnnmrft simulate --gains`` says of the identified files (None: accepted)."""
    try:
        flight_gains(vehicle, tunings)
    except SpecError as err:
        return str(err)
    return None


# ----------------------------------------------------------------------- flights


def fly_figure8(vehicle: Vehicle, gains: FlightGains, sources: dict[str, str]) -> SimulationResult:
    """The seed's figure-eight (3 x 1.5 m, 8 s, one lap) with the sample's seed."""
    scenario = build_scenario(
        "figure8", size=FIGURE8_SIZE_M, lap_s=FIGURE8_LAP_S, laps=FIGURE8_LAPS
    )
    return simulate(scenario, vehicle, gains, gain_sources=sources, seed=FIGURE8_SEED[vehicle.name])


def effective_gains(vehicle: Vehicle) -> tuple[FlightGains, dict[str, str]]:
    """Gains tuned on the effective process (a perfect identification's), yaw as flown.

    Roll, pitch, x and y as ``dnnmrft tune`` gives them, altitude in the flights' box;
    yaw (not identified) as :func:`~dnnmrft_cli.sim.gains.flight_gains` tunes it.
    """
    effective = truths(vehicle)["effective"]
    tunings = {
        f"effective {loop}": true_tuning(loop, effective) for loop in ("roll", "pitch", "x", "y")
    }
    tunings["effective altitude"] = tune("altitude", effective.altitude, pm=ALTITUDE_PM_DEG)
    return flight_gains(vehicle, tunings, check_vehicle=False)


def rmse(result: SimulationResult) -> float:
    """Plane RMSE [m] of a figure-eight (``inf`` for a failed flight)."""
    m = result.metrics
    return math.inf if m is None or result.status != "ok" else float(m.rmse_plane)


@dataclass(frozen=True)
class FlightComparison:
    """The figure-eight with identified gains against gains tuned on the truth.

    ``reference`` flies :func:`~dnnmrft_cli.sim.gains.flight_gains` (tuned on the nominal
    linearisation, what the samples fly), ``effective_reference`` the gains tuned on the
    effective process; ``check`` is what ``dnnmrft simulate --gains`` says of the
    identified gains (None: accepted); ``x_kp`` the x PD's ``kp`` of the three
    (identified, nominal, effective).
    """

    identified: SimulationResult
    reference: SimulationResult
    effective_reference: SimulationResult
    check: str | None
    x_kp: tuple[float, float, float] = (math.nan, math.nan, math.nan)

    @property
    def ratio(self) -> float:
        """RMSE with identified gains over RMSE with the (nominal) true-parameter gains."""
        return rmse(self.identified) / rmse(self.reference)

    @property
    def ratio_effective(self) -> float:
        """RMSE with identified gains over RMSE with the gains tuned on the effective process."""
        return rmse(self.identified) / rmse(self.effective_reference)


def compare_flights(identified: VehicleIdentification) -> FlightComparison:
    """Fly the figure-eight with the identified and with the true-parameter gains."""
    vehicle = PRESETS[identified.vehicle]
    tunings = pipeline_tunings(identified)
    gains, sources = flight_gains(vehicle, tunings, check_vehicle=False)
    reference_gains, reference_sources = flight_gains(vehicle)
    perfect, perfect_sources = effective_gains(vehicle)
    return FlightComparison(
        fly_figure8(vehicle, gains, sources),
        fly_figure8(vehicle, reference_gains, reference_sources),
        fly_figure8(vehicle, perfect, perfect_sources),
        vehicle_check(vehicle, tunings),
        (gains.x.kp, reference_gains.x.kp, perfect.x.kp),
    )


# ----------------------------------------------------------------------- the extras


def lateral_scenario(name: str) -> Scenario:
    """Hover at (0, 0, 1) m with the x and y MRFT tests of the sample flight."""
    tests = []
    t = HOVER_S
    for loop in ("x", "y"):
        length = LATERAL_TEST_S[name]
        tests.append(MrftInjection(loop, mrft_parameters(loop), t, t + length))
        t += length + HOVER_S
    return Scenario("mrft", Hover((0.0, 0.0, 1.0), t), 0.0, 0.0, tuple(tests))


def refly_lateral(
    identified: VehicleIdentification, models: IdentificationModels, folder: Path
) -> VehicleIdentification:
    """The seed's order: x and y MRFT tests flown with the identified inner gains.

    The samples fly their lateral tests with inner gains tuned on the true parameters;
    identification models the inner loop as closed by the PD tuned on the identified
    inner process. Here the lateral tests are flown again (the sample's seed and log
    rate, the log written to ``folder/lateral_mrft.csv``) with the identified roll and
    pitch PDs, identified with the inner loops of the sample's identification, and
    tuned again.
    """
    name = identified.vehicle
    vehicle = PRESETS[name]
    reference, sources = flight_gains(vehicle)
    inner = {loop: identified.tunings[loop].gains for loop in ("roll", "pitch")}
    log = folder / "lateral_mrft.csv"
    simulate(
        lateral_scenario(name),
        vehicle,
        replace(reference, **inner),
        gain_sources={**sources, "roll": "identified", "pitch": "identified"},
        seed=MRFT_SEED[name],
        out=log,
        log_rate_hz=LOG_RATE_HZ,
    )
    stored = {r.loop: r for r in identified.identification.records()}

    def inner_from(loop: str) -> tuple[InnerProcess, int | None] | None:
        record = stored.get(loop)
        if record is None or not isinstance(record.process, InnerProcess):
            return None
        return record.process, record.class_id

    lateral = identify_log(log, loops=("x", "y"), models=models, inner_from=inner_from)
    merged = {r.loop: r for r in identified.identification.loops}
    merged.update({r.loop: r for r in lateral.loops})
    found = replace(lateral, loops=tuple(merged[loop] for loop in LOOPS if loop in merged))
    processes = {**_identified_loops(identified.identification), **_identified_loops(lateral)}
    again = _tuned(processes, tuple(_identified_loops(lateral)))
    return VehicleIdentification(name, found, {**identified.tunings, **again})


def attribution(identified: VehicleIdentification) -> dict[str, float]:
    """RMSE ratio with the identified gains of one group of loops, the others true.

    By group (``roll+pitch``, ``altitude``, ``x``, ``y``, ``x+y``: :data:`GROUPS`).
    """
    vehicle = PRESETS[identified.vehicle]
    ours, _ = flight_gains(vehicle, pipeline_tunings(identified), check_vehicle=False)
    reference, _ = flight_gains(vehicle)
    base = rmse(fly_figure8(vehicle, reference, {}))
    out = {}
    for group in GROUPS:
        mixed = replace(reference, **{loop: getattr(ours, loop) for loop in group})
        out["+".join(group)] = rmse(fly_figure8(vehicle, mixed, {})) / base
    return out


@dataclass(frozen=True)
class SensitivityPoint:
    """The x and y PDs of ``flight_gains`` times ``c``: ``J`` (effective, y), RMSE ratio."""

    c: float
    j_effective: float
    rmse_ratio: float


def sensitivity(name: str) -> tuple[SensitivityPoint, ...]:
    """:class:`SensitivityPoint` for each factor of :data:`SCALES`.

    How the two targets relate for the lateral loops: the figure-eight's RMSE against the
    step ISE, for outer gains off by a known factor (no identification involved).
    """
    vehicle = PRESETS[name]
    effective = truths(vehicle)["effective"]
    reference, _ = flight_gains(vehicle)
    base = rmse(fly_figure8(vehicle, reference, {}))
    own = true_tuning("y", vehicle.linear_parameters())
    out = []
    for c in SCALES:
        g = reference.y
        scaled = PidGains(kp=c * g.kp, ki=c * g.ki, kd=c * g.kd)
        flown = fly_figure8(vehicle, replace(reference, x=scaled, y=scaled), {})
        j = loop_cost("y", replace(own, gains=scaled), effective).j
        out.append(SensitivityPoint(c, j, rmse(flown) / base))
    return tuple(out)
