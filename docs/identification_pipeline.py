"""The seed's pipeline with DNN-MRFT identification: identify, tune, fly the figure-eight.

Run: python docs/identification_pipeline.py [--models DIR] [--attribute] [--refly]
     [--sensitivity] [--json | --write-doc [--label TEXT]]

``--models`` is a folder of models written by ``dnnmrft train`` (default: the installed
models, ``models/``). For each QDrone preset (``qdrone``: no payload; ``qdrone-payload``:
the re-identification of the seed's Flight 3):

1. **Identification.** ``dnnmrft identify samples/flights/<vehicle>_mrft.bag`` (every loop
   of the simulated MRFT flight: roll, pitch, altitude, x, y) into a fresh workspace,
   then ``dnnmrft tune --workspace`` (every identified loop, the tool's default
   structures: PD inner loops, PD_in/PD_out for x and y). The identified parameters are
   printed beside the true ones (the preset's hover linearisation, which for roll and y
   is the seed's Table MRFT_OAC_results).
2. **Joint cost** ``J`` of the identified gains on the TRUE linear process: their ISE
   over that of the optimal gains ``dnnmrft tune`` gives for the true process (unit
   step; the gains in the log's units, so a gain error counts). For x and y on the true
   cascade with the inner loop as flown (the true attitude process closed by the
   identified inner PD) against the optimal outer PD for that same cascade (as
   ``dnnmrft evaluate`` scores lateral loops); ``J_casc`` is the whole cascade (both
   identified PDs) against both loops tuned on the truth, which can fall below 1 where
   the identified inner PD leaves the inner phase-margin box.
   ``J`` is computed on two truths: the preset's *nominal* linearisation, and the
   *effective* process as the flight controller sees it. The nominal delays already
   hold the vehicle's measurement delays (inner: motor + attitude delay; lateral:
   position - attitude delay; altitude: motor + position delay); the effective process
   adds the controller's sampling, a command held for one controller period ``T``
   (zero-order hold) modelled as a delay ``T / 2``: +1 ms for roll and pitch (500 Hz
   inner loop), +2 ms for altitude (250 Hz outer loop), and +1 ms for x and y
   (``(T_out - T_in) / 2``: their command is held 4 ms but the inner loop that takes it
   samples it every 2 ms, already in the inner process). The script checks both truths
   against the nonlinear simulator's small-signal response at each loop's crossover
   (:func:`simulator_check`).
3. **Flight.** The 3 x 1.5 m figure-eight in 8 s (one lap, the sample figure-eight's seed,
   so the reference flight is ``samples/flights/<vehicle>_figure8``), once with the
   identified gains and once with gains tuned on the true parameters
   (:func:`dnnmrft_cli.sim.gains.flight_gains`, what the samples flew: tuned on the
   nominal linearisation), and once with gains tuned on the effective process (what a
   perfect identification of the loop as flown gives). The RMSE ratio to the latter is
   the pipeline's figure; the ratio to the former is printed beside it. Altitude is
   tuned from its identification in the phase-margin box the reference flight's altitude
   has (``dnnmrft tune --loop altitude --pm 45``, the simulator's
   :data:`~dnnmrft_cli.sim.gains.SUPPORT_CONSTRAINTS`), so that the flights differ by the
   identification only; yaw is not in the MRFT flights and flies the same gains (tuned
   on the nominal linearisation) in all.

Targets (issue 9): ``J <= 1.05`` for every loop, on the effective process (what the
controller flies); the nominal ``J`` is printed beside it with the ``J`` that gains tuned
on the effective process score on the nominal one (a perfect identification cannot do
better there); RMSE within 10 % of the reference, either way (``|ratio - 1| <= 0.1``).

Options: ``--attribute`` also flies the reference gains with the identified ones put in
for one group of loops at a time; ``--refly`` flies the x and y MRFT tests again with
the identified inner PDs (the seed's order: inner loops identified and tuned first) and
scores and flies that identification too; ``--sensitivity`` flies the reference gains
with the x and y PDs scaled by known factors (how the ``J`` and RMSE targets relate);
``--write-doc`` runs all three and rewrites the pipeline section of
``docs/paper-comparison.md`` from the run (``--label`` names the models there).
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import math
import os
import shutil
import sys
import tempfile
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

os.environ.setdefault("NUMBA_NUM_THREADS", "1")  # one vehicle: the threads only wait

from dnnmrft_cli.errors import SpecError
from dnnmrft_cli.identification.class_costs import OUTER_CONSTRAINTS
from dnnmrft_cli.identification.identify import IdentificationModels
from dnnmrft_cli.identification.identify_log import Identification
from dnnmrft_cli.loops import LATERAL_LOOPS
from dnnmrft_cli.plant.cascade import LateralCascade
from dnnmrft_cli.plant.controller import PidGains
from dnnmrft_cli.plant.models import InnerProcess, LateralProcess
from dnnmrft_cli.sim.flight import FlightGains, MrftInjection
from dnnmrft_cli.sim.gains import SUPPORT_CONSTRAINTS, flight_gains
from dnnmrft_cli.sim.scenario import Scenario, build_scenario, mrft_parameters
from dnnmrft_cli.sim.simulate import SimulationResult, simulate
from dnnmrft_cli.sim.trajectories import Hover
from dnnmrft_cli.sim.vehicle import PRESETS, LinearParameters, Vehicle
from dnnmrft_cli.tuning.ise import integral_square_error
from dnnmrft_cli.tuning.loop import GriddedLoop
from dnnmrft_cli.tuning.optimal import tune_loop
from dnnmrft_cli.tuning.results import Tuning, tune
from dnnmrft_cli.workflows.identify import identify
from dnnmrft_cli.workflows.tune import tune_workspace
from dnnmrft_cli.workspace import Workspace

ROOT = Path(__file__).resolve().parents[1]
FLIGHTS = ROOT / "samples" / "flights"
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
#: The seed's Table MRFT_OAC_results (roll and y loops), per vehicle.
PAPER: dict[str, dict[str, dict[str, float]]] = {
    "qdrone": {
        "roll": {"K": 68.0, "T_prop": 0.064, "T1": 0.2494, "tau": 0.0009},
        "y": {"K": 1.1516, "T2": 1.1629, "tau": 0.0005},
    },
    "qdrone-payload": {
        "roll": {"K": 37.46, "T_prop": 0.0498, "T1": 0.1938, "tau": 0.014},
        "y": {"K": 5.01, "T2": 6.0, "tau": 0.0005},
    },
}
J_TARGET = 1.05
#: Largest relative RMSE difference from the reference flight (either way).
RMSE_TOLERANCE = 0.10
#: The altitude loop's phase-margin floor in the flights (the simulator's support loops).
ALTITUDE_PM_DEG = SUPPORT_CONSTRAINTS.phase_margin_deg[0]
#: Figure-eight of the seed's flights: size [m], lap [s], laps.
FIGURE8_SIZE_M = (3.0, 1.5)
FIGURE8_LAP_S = 8.0
FIGURE8_LAPS = 1


# ----------------------------------------------------------------------- the truths


def effective_parameters(vehicle: Vehicle) -> LinearParameters:
    """The hover linearisation with the controller's sampling as delays.

    A command held for one controller period ``T`` lags by ``T / 2``: roll, pitch and yaw
    get ``T_in / 2`` (``inner_hz``), altitude ``T_out / 2`` (``outer_hz``). The lateral
    command is held ``T_out`` too, but the inner loop it drives samples it every
    ``T_in``, and that half period is already in the inner process: x and y get
    ``(T_out - T_in) / 2`` (the simulator's small-signal response shows exactly this,
    :func:`simulator_check`).
    """
    lin = vehicle.linear_parameters()
    inner_half = 0.5 / vehicle.inner_hz
    outer_half = 0.5 / vehicle.outer_hz

    def delayed(process: Any, extra: float) -> Any:  # noqa: ANN401 - either process kind
        return replace(process, tau=float(process.tau) + extra)

    return LinearParameters(
        roll=delayed(lin.roll, inner_half),
        pitch=delayed(lin.pitch, inner_half),
        yaw=delayed(lin.yaw, inner_half),
        altitude=delayed(lin.altitude, outer_half),
        x=delayed(lin.x, outer_half - inner_half),
        y=delayed(lin.y, outer_half - inner_half),
    )


def truths(vehicle: Vehicle) -> dict[str, LinearParameters]:
    """``nominal`` (the preset's linearisation) and ``effective`` (with the hold)."""
    return {"nominal": vehicle.linear_parameters(), "effective": effective_parameters(vehicle)}


#: Periods of the test sinusoid fitted by :func:`simulator_check` (6, the default of
#: ``measured_response``, leaves 0.5 deg of transient on the payload's roll; 60: 0.03).
CHECK_PERIODS = 60


def simulator_check(vehicle: Vehicle, loop: str, omega: float) -> dict[str, float]:
    """Both truths against the nonlinear simulator's small-signal response at ``omega``.

    :func:`dnnmrft_cli.sim.linearisation.measured_response` (every loop closed with
    :func:`flight_gains`, a small sinusoid added to ``loop``'s command, command and
    output sampled as the controller sees them); x and y against the cascade closed by
    the same inner PD. Returns the phase error [deg] of each truth and the effective
    one's ``|G|`` error.
    """
    from dnnmrft_cli.sim.linearisation import measured_response

    gains, _ = flight_gains(vehicle)
    measured = complex(measured_response(vehicle, gains, loop, [omega], periods=CHECK_PERIODS)[0])
    out = {}
    for name, truth in truths(vehicle).items():
        model: Any = truth.loop(loop)
        if loop in LATERAL_LOOPS:
            inner = truth.loop(LATERAL_LOOPS[loop])
            assert isinstance(inner, InnerProcess)  # noqa: S101
            model = LateralCascade(inner, getattr(gains, LATERAL_LOOPS[loop]), model)
        ratio = measured / complex(model.frequency_response(np.array([omega]))[0])
        out[f"phase_error_{name}_deg"] = math.degrees(math.atan2(ratio.imag, ratio.real))
        out[f"magnitude_error_{name}"] = abs(ratio) - 1.0
    return out


# ----------------------------------------------------------------------- joint cost


def ise(process: InnerProcess | LateralCascade, gains: PidGains) -> float:
    """ISE of ``gains`` on ``process`` for a unit step (``inf`` if unstable)."""
    kp, ki, kd = (np.array([v]) for v in (gains.kp, gains.ki, gains.kd))
    with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
        return float(integral_square_error(GriddedLoop(process), kp, ki, kd, "step")[0])


@dataclass(frozen=True)
class LoopCost:
    """One loop's gains scored on a truth.

    ``j``: their ISE over the optimum's (module docstring); ``cascade``: for x/y, the
    whole cascade against both loops tuned on the truth; ``pm_deg``: the phase margin
    the gains have there (for x/y that of the outer loop on the flown cascade). ``j`` can
    fall below 1 only where the gains leave the phase-margin box the optimum respects.
    """

    j: float
    pm_deg: float
    cascade: float | None = None


def _phase_margin(process: InnerProcess | LateralCascade, gains: PidGains) -> float:
    from dnnmrft_cli.tuning.margins import stability_margins

    with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
        margins = stability_margins(GriddedLoop(process), gains)
    return float(margins.phase_margin_deg) if margins.stable else math.nan


def loop_cost(loop: str, tuning: Tuning, truth: LinearParameters) -> LoopCost:
    """The joint cost of one identified loop's gains on ``truth`` (module docstring)."""
    if loop not in LATERAL_LOOPS:
        process = truth.loop(loop)
        assert isinstance(process, InnerProcess)  # noqa: S101 - an inner loop's process
        optimum = tune(loop, process)
        j = ise(process, tuning.gains) / ise(process, optimum.gains)
        return LoopCost(j, _phase_margin(process, tuning.gains))
    inner_name = LATERAL_LOOPS[loop]
    inner, outer = truth.loop(inner_name), truth.loop(loop)
    assert isinstance(inner, InnerProcess)  # noqa: S101
    assert isinstance(outer, LateralProcess)  # noqa: S101
    assert tuning.inner is not None  # noqa: S101 - a cascade's tuning holds its inner loop
    flown = LateralCascade(inner, tuning.inner.gains, outer)
    best_outer = tune_loop(flown, "pd", "step", OUTER_CONSTRAINTS)
    j = ise(flown, tuning.gains) / ise(flown, best_outer.gains)
    both = tune(loop, outer, inner=inner)
    assert both.inner is not None  # noqa: S101
    optimal = LateralCascade(inner, both.inner.gains, outer)
    cascade = ise(flown, tuning.gains) / ise(optimal, both.gains)
    return LoopCost(j, _phase_margin(flown, tuning.gains), cascade)


def true_tuning(loop: str, truth: LinearParameters) -> Tuning:
    """``dnnmrft tune`` of ``loop`` on ``truth`` (x/y: the cascade on its inner process)."""
    if loop in LATERAL_LOOPS:
        inner = truth.loop(LATERAL_LOOPS[loop])
        assert isinstance(inner, InnerProcess)  # noqa: S101
        return tune(loop, truth.loop(loop), inner=inner)
    return tune(loop, truth.loop(loop))


# ----------------------------------------------------------------------- the pipeline


@dataclass(frozen=True)
class VehicleIdentification:
    """One vehicle's sample MRFT flight identified and tuned."""

    vehicle: str
    identification: Identification
    tunings: dict[str, Tuning]


def identify_vehicle(
    name: str, models: IdentificationModels, workspace: Path
) -> VehicleIdentification:
    """``dnnmrft identify`` of the vehicle's MRFT sample, then ``dnnmrft tune --workspace``."""
    space = Workspace(workspace)
    found = identify(FLIGHTS / f"{name}_mrft.bag", workspace=space, models=models)
    tuned = tune_workspace(space)
    return VehicleIdentification(name, found, {t.loop: t for t in tuned.loops})


def pipeline_tunings(identified: VehicleIdentification) -> dict[str, Tuning]:
    """The tunings flown, by label: the workspace's, altitude in the flights' PM box."""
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


def fly_figure8(vehicle: Vehicle, gains: FlightGains, sources: dict[str, str]) -> SimulationResult:
    """The seed's figure-eight (3 x 1.5 m, 8 s, one lap) with the sample's seed."""
    scenario = build_scenario(
        "figure8", size=FIGURE8_SIZE_M, lap_s=FIGURE8_LAP_S, laps=FIGURE8_LAPS
    )
    return simulate(scenario, vehicle, gains, gain_sources=sources, seed=FIGURE8_SEED[vehicle.name])


def effective_gains(vehicle: Vehicle) -> tuple[FlightGains, dict[str, str]]:
    """Gains tuned on the effective process (a perfect identification's), yaw as flown.

    Roll, pitch, x and y as ``dnnmrft tune`` gives them, altitude in the flights' box;
    yaw (not identified) as :func:`flight_gains` tunes it.
    """
    effective = truths(vehicle)["effective"]
    tunings = {
        f"effective {loop}": true_tuning(loop, effective) for loop in ("roll", "pitch", "x", "y")
    }
    tunings["effective altitude"] = tune("altitude", effective.altitude, pm=ALTITUDE_PM_DEG)
    return flight_gains(vehicle, tunings, check_vehicle=False)


@dataclass(frozen=True)
class FlightComparison:
    """The figure-eight with identified gains against gains tuned on the truth.

    ``reference`` flies :func:`flight_gains` (tuned on the nominal linearisation, what the
    samples fly), ``effective_reference`` the gains tuned on the effective process;
    ``x_kp`` the x PD's ``kp`` of the three (identified, nominal, effective).
    """

    identified: SimulationResult
    reference: SimulationResult
    effective_reference: SimulationResult
    check: str | None
    x_kp: tuple[float, float, float] = (math.nan, math.nan, math.nan)

    @staticmethod
    def rmse(result: SimulationResult) -> float:
        """Plane RMSE [m] (``inf`` for a failed flight)."""
        m = result.metrics
        return math.inf if m is None or result.status != "ok" else float(m.rmse_plane)

    @property
    def ratio(self) -> float:
        """RMSE with identified gains over RMSE with the (nominal) true-parameter gains."""
        return self.rmse(self.identified) / self.rmse(self.reference)

    @property
    def ratio_effective(self) -> float:
        """RMSE with identified gains over RMSE with the gains tuned on the effective process."""
        return self.rmse(self.identified) / self.rmse(self.effective_reference)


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
    identified: VehicleIdentification, models: IdentificationModels, workspace: Path
) -> VehicleIdentification:
    """The seed's order: x and y MRFT tests flown with the identified inner gains.

    The samples fly their lateral tests with inner gains tuned on the true parameters;
    identification models the inner loop as closed by the PD tuned on the identified
    inner process. Here the lateral tests are flown again (the sample's seed and log
    rate) with the identified roll and pitch PDs, identified with the inner loops of
    the sample (from ``workspace``, copied), and everything tuned again.
    """
    name = identified.vehicle
    vehicle = PRESETS[name]
    reference, sources = flight_gains(vehicle)
    inner = {loop: identified.tunings[loop].gains for loop in ("roll", "pitch")}
    gains = replace(reference, **inner)
    again = workspace.parent / f"{workspace.name}-refly"
    shutil.copytree(workspace, again)
    log = again / "lateral_mrft.csv"
    simulate(
        lateral_scenario(name),
        vehicle,
        gains,
        gain_sources={**sources, "roll": "identified", "pitch": "identified"},
        seed=MRFT_SEED[name],
        out=log,
        log_rate_hz=LOG_RATE_HZ,
    )
    space = Workspace(again)
    lateral = identify(log, loops=("x", "y"), workspace=space, models=models)
    merged = {r.loop: r for r in identified.identification.loops}
    merged.update({r.loop: r for r in lateral.loops})
    found = replace(lateral, loops=tuple(merged[loop] for loop in LOOPS if loop in merged))
    tuned = tune_workspace(space)
    return VehicleIdentification(name, found, {t.loop: t for t in tuned.loops})


# ----------------------------------------------------------------------- printing


def _process_text(process: InnerProcess | LateralProcess | dict[str, float]) -> str:
    values = process if isinstance(process, dict) else process.to_dict()
    keys = ("K", "T_prop", "T1", "tau") if "T1" in values else ("K", "T2", "tau")
    return ", ".join(f"{k} {float(values[k]):.4g}" for k in keys)


def _f(value: float | None, digits: int = 4) -> str:
    if value is None:
        return "-"
    return "inf" if math.isinf(value) else f"{value:.{digits}f}"


def model_errors(
    loop: str, tuning: Tuning, truth: LinearParameters, period_s: float
) -> tuple[float, float, float]:
    """``|G_model| / |G_true| - 1`` at ``2 pi / T0`` and at the crossover; phase error there.

    The phase error [deg] is ``arg(G_model / G_true)`` at the crossover (the MRFT fixes
    the phase at its own frequency).

    ``G`` is what the tuned controller sees: the process, or for x/y the cascade closed
    by the identified inner PD (model: the identified inner process; truth: the true one).
    The crossover is that of the tuned loop on the model.
    """
    model: InnerProcess | LateralCascade
    true: InnerProcess | LateralCascade
    if loop in LATERAL_LOOPS:
        assert tuning.inner is not None  # noqa: S101
        inner_model, inner_true = tuning.inner.process, truth.loop(LATERAL_LOOPS[loop])
        outer_model, outer_true = tuning.process, truth.loop(loop)
        assert isinstance(inner_model, InnerProcess)  # noqa: S101
        assert isinstance(inner_true, InnerProcess)  # noqa: S101
        assert isinstance(outer_model, LateralProcess)  # noqa: S101
        assert isinstance(outer_true, LateralProcess)  # noqa: S101
        model = LateralCascade(inner_model, tuning.inner.gains, outer_model)
        true = LateralCascade(inner_true, tuning.inner.gains, outer_true)
    else:
        found, own = tuning.process, truth.loop(loop)
        assert isinstance(found, InnerProcess)  # noqa: S101
        assert isinstance(own, InnerProcess)  # noqa: S101
        model, true = found, own
    omegas = np.array([2.0 * math.pi / period_s, float(tuning.margins.gain_crossover_rad_s)])
    ratio = model.frequency_response(omegas) / true.frequency_response(omegas)
    phase = math.degrees(float(np.angle(ratio[1])))
    return float(abs(ratio[0]) - 1.0), float(abs(ratio[1]) - 1.0), phase


def cost_rows(identified: VehicleIdentification) -> list[dict[str, Any]]:
    """Per loop: identified and true parameters, and J on both truths."""
    vehicle = PRESETS[identified.vehicle]
    worlds = truths(vehicle)
    rows = []
    by_loop = {r.loop: r for r in identified.identification.loops}
    for loop in LOOPS:
        result = by_loop[loop]
        tuning = identified.tunings[loop]
        costs = {name: loop_cost(loop, tuning, truth) for name, truth in worlds.items()}
        at_w0, at_wc, phase_wc = model_errors(
            loop, tuning, worlds["effective"], float(result.mrft.period_s)
        )
        rows.append(
            {
                "loop": loop,
                "identified": result.process.to_dict(),
                "nominal": worlds["nominal"].loop(loop).to_dict(),
                "effective": worlds["effective"].loop(loop).to_dict(),
                "paper": PAPER[identified.vehicle].get(loop),
                "class_id": result.class_id,
                "in_domain": result.in_domain,
                "warnings": list(result.warnings),
                "gains": tuning.gains.to_dict(),
                "j_nominal": costs["nominal"].j,
                "j_effective": costs["effective"].j,
                "pm_predicted_deg": tuning.margins.phase_margin_deg,
                "pm_effective_deg": costs["effective"].pm_deg,
                "j_nominal_of_effective_optimum": loop_cost(
                    loop, true_tuning(loop, worlds["effective"]), worlds["nominal"]
                ).j,
                "j_cascade_nominal": costs["nominal"].cascade,
                "j_cascade_effective": costs["effective"].cascade,
                "gain_crossover_rad_s": tuning.margins.gain_crossover_rad_s,
                "magnitude_error_w0": at_w0,
                "magnitude_error_wc": at_wc,
                "phase_error_wc_deg": phase_wc,
            }
        )
    return rows


def print_costs(name: str, rows: list[dict[str, Any]], title: str | None = None) -> None:
    """Markdown tables: parameters, then joint costs."""
    print(f"### {name}: {title or f'`samples/flights/{name}_mrft.bag`'}")
    print()
    print(
        "| loop | identified | true (preset, nominal) | seed table | class "
        "| abs(G) error at W0 / w_c, phase error at w_c (effective) |"
    )
    print("|---|---|---|---|---|---|")
    for r in rows:
        paper = _process_text(r["paper"]) if r["paper"] else "-"
        domain = "" if r["in_domain"] else " (out of domain)"
        errors = (
            f"{100 * r['magnitude_error_w0']:+.1f} % / {100 * r['magnitude_error_wc']:+.1f} %, "
            f"{r['phase_error_wc_deg']:+.1f} deg"
        )
        print(
            f"| {r['loop']} | {_process_text(r['identified'])} | "
            f"{_process_text(r['nominal'])} | {paper} | {r['class_id']}{domain} | {errors} |"
        )
    print()
    print(
        "| loop | J nominal | J effective | J_casc nominal | J_casc effective "
        "| PM predicted / effective [deg] | J nominal of the effective optimum "
        "| J effective <= 1.05 |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for r in rows:
        ok = r["j_effective"] <= J_TARGET
        print(
            f"| {r['loop']} | {_f(r['j_nominal'])} | {_f(r['j_effective'])} | "
            f"{_f(r['j_cascade_nominal'])} | {_f(r['j_cascade_effective'])} | "
            f"{r['pm_predicted_deg']:.2f} / {r['pm_effective_deg']:.2f} | "
            f"{_f(r['j_nominal_of_effective_optimum'])} | {'PASS' if ok else 'FAIL'} |"
        )
    for r in rows:
        for warning in r["warnings"]:
            print(f"* {r['loop']}: {warning}")
    print()


def flight_row(name: str, flights: FlightComparison) -> dict[str, Any]:
    """The figure-eight figures of one vehicle."""

    def facts(result: SimulationResult) -> dict[str, Any]:
        m = result.metrics
        return {
            "status": result.status,
            "rmse_plane_m": FlightComparison.rmse(result),
            "rmse_3d_m": None if m is None else m.rmse_3d,
            "ce_max_m": None if m is None else m.ce_max,
            "saturation_s": float(result.flight.saturation_s[0]),
        }

    return {
        "vehicle": name,
        "identified": facts(flights.identified),
        "reference": facts(flights.reference),
        "effective_reference": facts(flights.effective_reference),
        "ratio": flights.ratio,
        "ratio_effective": flights.ratio_effective,
        "effective_over_nominal": FlightComparison.rmse(flights.effective_reference)
        / FlightComparison.rmse(flights.reference),
        "x_kp": list(flights.x_kp),
        "vehicle_check": flights.check,
    }


def print_flights(rows: list[dict[str, Any]], title: str = "") -> None:
    """Markdown table of the figure-eights."""
    print(f"### Figure-eight 3 x 1.5 m, 8 s lap{title}")
    print()
    print(
        "| vehicle | RMSE identified [cm] | RMSE `flight_gains` (nominal) [cm] "
        "| RMSE tuned on effective [cm] | ratio to nominal-tuned | ratio to effective-tuned "
        "| within 10 % (effective) |"
    )
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        ident, ref, perfect = r["identified"], r["reference"], r["effective_reference"]

        def cm(facts: dict[str, Any]) -> str:
            text = f"{100 * facts['rmse_plane_m']:.2f}"
            if facts["status"] != "ok":
                text = facts["status"]
            if facts["saturation_s"] > 0:
                text += f" (rotors saturated {facts['saturation_s']:.2f} s)"
            return text

        ok = abs(r["ratio_effective"] - 1.0) <= RMSE_TOLERANCE
        print(
            f"| {r['vehicle']} | {cm(ident)} | {cm(ref)} | {cm(perfect)} | {r['ratio']:.3f} | "
            f"{r['ratio_effective']:.3f} | {'PASS' if ok else 'FAIL'} |"
        )
    for r in rows:
        kp = r["x_kp"]
        print(
            f"* {r['vehicle']}: the gains tuned on the effective process fly "
            f"{r['effective_over_nominal']:.3f} x the RMSE of `flight_gains`; x PD kp "
            f"{kp[0]:.2f} identified, {kp[1]:.2f} nominal-tuned, {kp[2]:.2f} effective-tuned"
        )
    for r in rows:
        if r["vehicle_check"]:
            print(f"* {r['vehicle']}: `dnnmrft simulate --gains` refuses: {r['vehicle_check']}")
    print()


def print_simulator_checks(rows_by_vehicle: dict[str, list[dict[str, Any]]]) -> None:
    """Both truths against the simulator's response, at each loop's gain crossover."""
    print("### The nominal and the effective process against the simulator's response")
    print()
    print(
        "| vehicle | loop | w_c [rad/s] | phase error nominal [deg] "
        "| phase error effective [deg] | abs(G) error effective |"
    )
    print("|---|---|---|---|---|---|")
    for name, rows in rows_by_vehicle.items():
        vehicle = PRESETS[name]
        for r in rows:
            omega = float(r["gain_crossover_rad_s"])
            c = simulator_check(vehicle, r["loop"], omega)
            print(
                f"| {name} | {r['loop']} | {omega:.2f} | {c['phase_error_nominal_deg']:+.3f} | "
                f"{c['phase_error_effective_deg']:+.3f} | {c['magnitude_error_effective']:+.2e} |"
            )
    print()


#: Loop groups whose identified gains ``--attribute`` flies alone.
GROUPS = (("roll", "pitch"), ("altitude",), ("x",), ("y",), ("x", "y"))


def attribution(identified: VehicleIdentification) -> dict[str, float]:
    """RMSE ratio with the identified gains of one group of loops, the others true."""
    vehicle = PRESETS[identified.vehicle]
    ours, _ = flight_gains(vehicle, pipeline_tunings(identified), check_vehicle=False)
    reference, _ = flight_gains(vehicle)
    base = FlightComparison.rmse(fly_figure8(vehicle, reference, {}))
    out = {}
    for group in GROUPS:
        mixed = replace(reference, **{loop: getattr(ours, loop) for loop in group})
        out["+".join(group)] = FlightComparison.rmse(fly_figure8(vehicle, mixed, {})) / base
    return out


#: Factors ``--sensitivity`` scales the true-parameter x/y PD by.
SCALES = (0.8, 0.9, 0.95, 1.05, 1.1, 1.2)


def sensitivity(name: str) -> list[tuple[float, float, float]]:
    """``(c, J effective, RMSE ratio)`` with the x and y PDs of ``flight_gains`` times ``c``.

    How the two targets relate for the lateral loops: the figure-eight's RMSE against the
    step ISE, for outer gains off by a known factor (no identification involved).
    """
    vehicle = PRESETS[name]
    effective = truths(vehicle)["effective"]
    reference, _ = flight_gains(vehicle)
    base = FlightComparison.rmse(fly_figure8(vehicle, reference, {}))
    own = true_tuning("y", vehicle.linear_parameters())
    out = []
    for c in SCALES:
        g = reference.y
        scaled = PidGains(kp=c * g.kp, ki=c * g.ki, kd=c * g.kd)
        flown = fly_figure8(vehicle, replace(reference, x=scaled, y=scaled), {})
        j = loop_cost("y", replace(own, gains=scaled), effective).j
        out.append((c, j, FlightComparison.rmse(flown) / base))
    return out


def models_digest(folder: Path | None) -> str:
    """The first 12 hex digits of the models' manifest.json sha256 (which models ran)."""
    import hashlib

    from dnnmrft_cli.identification.model_files import MANIFEST, models_folder

    path = (folder or models_folder()) / MANIFEST
    return hashlib.sha256(path.read_bytes()).hexdigest()[:12]


@dataclass
class Report:
    """Everything one run measured (the JSON output is this, as a dict)."""

    models: str
    manifest_sha256: str
    costs: dict[str, list[dict[str, Any]]] = field(default_factory=dict)
    flights: list[dict[str, Any]] = field(default_factory=list)
    attribution: dict[str, dict[str, float]] = field(default_factory=dict)
    refly_costs: dict[str, list[dict[str, Any]]] = field(default_factory=dict)
    refly_flights: list[dict[str, Any]] = field(default_factory=list)
    sensitivity: dict[str, list[tuple[float, float, float]]] = field(default_factory=dict)


def run(args: argparse.Namespace) -> Report:
    """Identify, score and fly both vehicles (and the options' extras)."""
    models = IdentificationModels.load(args.models)
    report = Report(str(args.models or "installed (models/)"), models_digest(args.models))
    with tempfile.TemporaryDirectory(prefix="dnnmrft-pipeline-") as tmp:
        for name in VEHICLES:
            identified = identify_vehicle(name, models, Path(tmp) / name)
            report.costs[name] = cost_rows(identified)
            report.flights.append(flight_row(name, compare_flights(identified)))
            if args.attribute:
                report.attribution[name] = attribution(identified)
            if args.refly:
                again = refly_lateral(identified, models, Path(tmp) / name)
                report.refly_costs[name] = cost_rows(again)
                report.refly_flights.append(flight_row(name, compare_flights(again)))
            if args.sensitivity:
                report.sensitivity[name] = sensitivity(name)
    return report


def print_report(report: Report) -> None:
    """Every table of ``report`` as markdown, and the verdict."""
    print(f"models: {report.models}, manifest sha256 {report.manifest_sha256}")
    print()
    for name, rows in report.costs.items():
        print_costs(name, rows)
    print_flights(report.flights)
    for name, ratios in report.attribution.items():
        text = ", ".join(f"{group} {ratio:.3f}" for group, ratio in ratios.items())
        print(f"* {name}: RMSE ratio with the identified gains of one group only: {text}")
    if report.attribution:
        print()
    title = "x and y re-flown with the identified inner PDs"
    for name, rows in report.refly_costs.items():
        print_costs(name, [r for r in rows if r["loop"] in LATERAL_LOOPS], title)
    if report.refly_flights:
        print_flights(report.refly_flights, f", {title}")
    print_simulator_checks(report.costs)
    if report.sensitivity:
        print("### The x and y PD of the true-parameter gains times c")
        print()
        print("| vehicle | c | J effective (y) | RMSE ratio |")
        print("|---|---|---|---|")
        for name, points in report.sensitivity.items():
            for c, j, ratio in points:
                print(f"| {name} | {c:g} | {j:.4f} | {ratio:.3f} |")
        print()
    worst = max(r["j_effective"] for rows in report.costs.values() for r in rows)
    ratio = max((r["ratio_effective"] for r in report.flights), key=lambda v: abs(v - 1.0))
    verdict = "PASS" if worst <= J_TARGET and abs(ratio - 1.0) <= RMSE_TOLERANCE else "FAIL"
    print(f"worst J (effective) {worst:.4f} (target {J_TARGET}), worst RMSE ratio to the "
          f"effective-tuned gains {ratio:.3f} "
          f"(target within {RMSE_TOLERANCE:.0%} of 1): {verdict}")  # fmt: skip


# ----------------------------------------------------------------------- the doc section

DOC = ROOT / "docs" / "paper-comparison.md"
DOC_HEADING = "## DNN-MRFT identification of the QDrone samples (issue 9)"


def _blocks(text: str) -> dict[str, list[str]]:
    """The printed report's sections, by their ``### `` heading."""
    out: dict[str, list[str]] = {}
    current: list[str] = []
    for line in text.splitlines():
        if line.startswith("### "):
            current = out.setdefault(line[4:], [])
        elif line.startswith("worst "):
            current = out.setdefault("verdict", [])
            current.append(line)
        else:
            current.append(line)
    return out


def _reflow(text: str) -> str:
    """Paragraphs and bullets wrapped at 90 columns; tables, code and headings as they are."""
    import textwrap

    merged: list[str] = []
    for line in text.splitlines():
        keep = not line.strip() or line.startswith(("|", "#", "    "))
        joins = merged and merged[-1] and not merged[-1].startswith(("|", "#", "    "))
        if not keep and joins and not line.startswith("* "):
            merged[-1] += " " + line.strip()
        else:
            merged.append(line)
    lines: list[str] = []
    for line in merged:
        if not line.strip() or line.startswith(("|", "#", "    ")):
            lines.append(line)
            continue
        indent = "  " if line.startswith("* ") else ""
        lines.extend(
            textwrap.wrap(
                line,
                90,
                subsequent_indent=indent,
                break_on_hyphens=False,
                break_long_words=False,
            )
        )
    return "\n".join(lines).rstrip() + "\n"


def _commit() -> str:
    import subprocess

    try:
        done = subprocess.run(  # noqa: S603 - a fixed command
            ["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"],  # noqa: S607
            capture_output=True, text=True, check=True, timeout=10,
        )  # fmt: skip
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return done.stdout.strip() or "unknown"


def doc_section(report: Report, label: str | None = None) -> str:
    """The section of ``docs/paper-comparison.md`` for ``report`` (every option's run).

    ``label`` names the models in the text (default: the installed ones or the folder).
    """
    buffer = io.StringIO()
    with contextlib.redirect_stdout(buffer):
        print_report(report)
    blocks = _blocks(buffer.getvalue())

    def table(title: str) -> str:
        return "\n".join(blocks[title]).strip("\n")

    def row(vehicle: str, loop: str, rows: dict[str, list[dict[str, Any]]]) -> dict[str, Any]:
        return next(r for r in rows[vehicle] if r["loop"] == loop)

    def flight(vehicle: str, rows: list[dict[str, Any]]) -> dict[str, Any]:
        return next(r for r in rows if r["vehicle"] == vehicle)

    def groups(vehicle: str) -> str:
        return ", ".join(f"{k} {v:.3f}" for k, v in report.attribution[vehicle].items())

    def scaled(vehicle: str, c: float) -> tuple[float, float, float]:
        return next(t for t in report.sensitivity[vehicle] if abs(t[0] - c) < 1e-9)

    qdrone, payload = VEHICLES
    qp, qa, qx, qy = (row(qdrone, loop, report.costs) for loop in ("pitch", "altitude", "x", "y"))
    px, py = row(payload, "x", report.costs), row(payload, "y", report.costs)
    rx, ry = row(payload, "x", report.refly_costs), row(payload, "y", report.refly_costs)
    fq, fp = flight(qdrone, report.flights), flight(payload, report.flights)
    rfq, rfp = flight(qdrone, report.refly_flights), flight(payload, report.refly_flights)
    figure = blocks["Figure-eight 3 x 1.5 m, 8 s lap"]
    figure_table = "\n".join(line for line in figure if line.startswith("|"))
    figure_notes = "\n".join(
        line for line in figure if line.startswith("* ") and "tuned on the effective" in line
    )
    refusal = next(f["vehicle_check"] for f in report.flights if f["vehicle_check"])
    q9, p9, q8, p8 = (
        scaled(qdrone, 0.9),
        scaled(payload, 0.9),
        scaled(qdrone, 0.8),
        scaled(payload, 0.8),
    )

    def ident(r: dict[str, Any], key: str) -> float:
        return float(r["identified"][key])

    def true(r: dict[str, Any], key: str) -> float:
        return float(r["nominal"][key])

    if label is None:
        installed = report.models.startswith("installed")
        label = "the installed models (`models/`)" if installed else f"`{report.models}`"
    text = DOC_TEMPLATE.format(
        models=label, digest=report.manifest_sha256, commit=_commit(),
        verdict=blocks["verdict"][0], simulator=table(
            "The nominal and the effective process against the simulator's response"
        ),
        qdrone=table(f"{qdrone}: `samples/flights/{qdrone}_mrft.bag`"),
        payload=table(f"{payload}: `samples/flights/{payload}_mrft.bag`"),
        figure_table=figure_table, figure_notes=figure_notes,
        groups_q=groups(qdrone), groups_p=groups(payload),
        sens=table("The x and y PD of the true-parameter gains times c"),
        j9q=q9[1], j9p=p9[1], r9q=q9[2], r9p=p9[2], j8q=q8[1], j8p=p8[1], r8q=q8[2], r8p=p8[2],
        refusal=refusal,
        pK=ident(qp, "K"), pT1=ident(qp, "T1"), tK=true(qp, "K"), tT1=true(qp, "T1"),
        pratio=ident(qp, "K") / ident(qp, "T1"), tratio=true(qp, "K") / true(qp, "T1"),
        aK=ident(qa, "K"), aT1=ident(qa, "T1"), taK=true(qa, "K"), taT1=true(qa, "T1"),
        pyT2=ident(py, "T2"), pxT2=ident(px, "T2"), ptT2=true(px, "T2"),
        xtau=1000 * ident(qx, "tau"), xtrue=1000 * true(qx, "tau"),
        xeff=1000 * float(qx["effective"]["tau"]), xphase=qx["phase_error_wc_deg"],
        xj=qx["j_effective"], xalone=report.attribution[qdrone]["x"],
        xK=ident(qx, "K"), xT2=ident(qx, "T2"), yK=ident(qy, "K"), yT2=ident(qy, "T2"),
        ytau=1000 * ident(qy, "tau"),
        g0=100 * py["magnitude_error_w0"], g1=100 * ry["magnitude_error_w0"],
        yj0=py["j_effective"], yj1=ry["j_effective"], rxj=rx["j_effective"],
        rxphase=rx["phase_error_wc_deg"], rq=rfq["ratio_effective"], rp=rfp["ratio_effective"],
        sq=fq["ratio_effective"], sp=fp["ratio_effective"],
    )  # fmt: skip
    return _reflow(text)


def write_doc(section: str, path: Path = DOC) -> None:
    """Replace the section in ``path`` (from its heading to the next ``## `` or the end)."""
    text = path.read_text(encoding="utf-8")
    start = text.find(DOC_HEADING)
    if start < 0:
        text = text.rstrip("\n") + "\n\n" + section
    else:
        end = text.find("\n## ", start + len(DOC_HEADING))
        rest = "" if end < 0 else text[end:]
        text = text[:start] + section.rstrip("\n") + ("\n" + rest if rest else "\n")
    path.write_text(text, encoding="utf-8")


DOC_TEMPLATE = """## DNN-MRFT identification of the QDrone samples (issue 9)

`python docs/identification_pipeline.py --attribute --refly --sensitivity [--models DIR]`
(about 50 s on this 2-core AMD EPYC machine at a load average of about 7; `--models`
defaults to the installed `models/`; `--write-doc` runs every option and rewrites this
section) runs the seed's pipeline on the simulated MRFT flights of `samples/flights/`:
`dnnmrft identify samples/flights/<vehicle>_mrft.bag` (roll, pitch, altitude, x, y)
into a fresh workspace, `dnnmrft tune --workspace` (every identified loop, the default
structures: PD inner loops, PD_in/PD_out for x and y), then the 3 x 1.5 m figure-eight
in 8 s with those gains, against the same flight (the sample figure-eight's seed) with
gains tuned on the true process. `tests/identification/test_pipeline.py` holds the
targets (slow, against the shipped models) and the checks of the scoring below.

Measured with {models}, manifest sha256 `{digest}...`, at commit {commit}. The run's
verdict line:

    {verdict}

### What "true" means: the nominal and the effective process

`J` is the ISE (unit step, exact, `tuning.ise`) of the identified gains on the TRUE
linear process over the ISE of the optimal gains `dnnmrft tune` gives for that process
(the gains in the log's units, so a gain error counts). For x and y the process is the
true cascade with the inner loop as flown by the pipeline (the true attitude process
closed by the identified inner PD), against the optimal outer PD for that cascade (as
`dnnmrft evaluate` scores lateral loops); `J_casc` is the whole cascade (both identified
PDs) against both loops tuned on the truth.

Two truths. *Nominal*: the preset's hover linearisation (for roll and y the seed's
Table MRFT_OAC_results; its delays already hold the vehicle's measurement delays:
inner `tau` = motor + attitude delay, lateral `tau` = position - attitude delay,
altitude motor + position delay). *Effective*: the loop as the flight controller flies
it, which also holds its sampling, each command held for one controller period: +1 ms
(half of 2 ms) for roll and pitch (500 Hz), +2 ms for altitude (250 Hz), and +1 ms for
x and y, `(T_out - T_in) / 2`: their command is held 4 ms, but the inner loop it drives
samples it every 2 ms and that half period is already in the inner process. The
simulator agrees: its small-signal response at each loop's crossover
(`dnnmrft_cli.sim.linearisation.measured_response`, 60 periods; table below) is within a
few hundredths of a degree of the effective process and tenths of a degree to 2 deg off
the nominal one. Half an outer period for x and y, as the simulator's own
`sampled_model_response` models the lateral loops (the inner hold, then the lateral
command held a whole outer period), is 1 ms too much: the inner loop's half period
counts twice there. A test also holds the effective `J` of the nominal-tuned roll PD
within 0.003 of a time-domain simulation of the PD sampled at 500 Hz, for both vehicles.
So the target is held on the effective process; the nominal `J` is printed beside it,
with the `J` that a *perfect* identification of the effective process scores on the
nominal one (the nominal `J <= 1.05` is out of reach of a correct identification where
that exceeds 1.05). `J` below 1 means the gains leave the 20 deg phase-margin box on the
true loop (the predicted / true phase margins are printed).

{simulator}

### QDrone, no payload (`samples/flights/qdrone_mrft.bag`)

{qdrone}

### QDrone with payload (`samples/flights/qdrone-payload_mrft.bag`, the re-identification of Flight 3)

{payload}

### The figure-eight with the identified gains (the seed's Flights 1 and 3)

Altitude flies its identification tuned in the phase-margin box the reference flight's
altitude has (`dnnmrft tune --loop altitude --pm 45`, the simulator's support loops),
so that the flights differ by the identification only; yaw is not in the MRFT flights
and flies the same gains in all. Two references, as for `J`: `flight_gains` (tuned on
the nominal linearisation: what the samples fly; these flights reproduce the samples'
recorded RMSE, checked against `samples/flights/manifest.json`), and the gains tuned on
the effective process, which a perfect identification of the loop as flown gives.
**The target is held against the second**: the gains tuned on the effective process are
softer and fly the figure-eight worse than `flight_gains` (the notes under the table), so
against `flight_gains` a correct identification of what the logs hold cannot meet
"within 10 %" on the QDrone (tested).

{figure_table}

{figure_notes}

* **Which loops cost it** (`--attribute`: `flight_gains` with the identified gains of one
  group put in, RMSE ratio to `flight_gains`): QDrone {groups_q}; payload {groups_p}.
* **The RMSE target is much tighter than the `J` target for x and y** (`--sensitivity`:
  the x/y PDs of `flight_gains` times a factor `c`, no identification; RMSE ratio to
  `flight_gains`). The figure-eight's tracking error scales about as the inverse of the
  outer gain, while the step ISE is flat around its optimum: a PD 10 % too soft costs `J`
  {j9q:.4f} / {j9p:.4f} (QDrone / payload) but {r9q:.3f} / {r9p:.3f} times the RMSE, 20 %
  too soft `J` {j8q:.4f} / {j8p:.4f} and {r8q:.3f} / {r8p:.3f}; a stiffer PD lowers the
  RMSE while `J` rises. RMSE within 10 % needs the outer gains within about 7-8 %
  (interpolated), i.e. the cascade's `|G|` and phase at the crossover nearly right.

{sens}

* **`dnnmrft simulate --gains` checks that a gains file was tuned for the vehicle flown**
  by the frequency response near the tuned loop's crossover (magnitude within 1.5 x,
  phase within 20 deg at 0.5, 1 and 2 times it), not parameter by parameter: an
  identified model matches near the test and crossover frequencies, not in its
  parameters (below). Where an identified loop is refused, e.g. "{refusal}", the CLI path
  of this pipeline (`dnnmrft simulate --gains W/tuning/*.json`) stops there; the script
  flies the gains through the library with the check off.

### What the identification gets right and wrong here

* **Parameters are not recovered one by one**, only the response near the test and
  crossover frequencies: QDrone pitch K {pK:.1f} / T1 {pT1:.3f} s (true {tK:.0f} / {tT1:.4f}
  s; at the crossover the process is nearly `K / (T1 s)`, so K / T1 is what counts:
  {pratio:.0f} against {tratio:.0f}), altitude K {aK:.2f} / T1 {aT1:.3f} s (true {taK:.2f} /
  {taT1:.3f} s), payload lateral T2 {pyT2:.2f} (y) and {pxT2:.2f} s (x) (true {ptT2:.0f} s).
  Where the phase at the crossover is off, so are the tuned gains: QDrone x has `tau`
  {xtau:.1f} ms (true {xtrue:.1f} ms, {xeff:.1f} ms effective) and a phase error of
  {xphase:+.1f} deg at its crossover (`J` {xj:.4f}, RMSE ratio {xalone:.3f} with it alone).
* **x and y differ** although the vehicle's x and y dynamics are the same (QDrone x: K
  {xK:.2f}, T2 {xT2:.2f} s, `tau` {xtau:.1f} ms; y: K {yK:.2f}, T2 {yT2:.2f} s, `tau`
  {ytau:.1f} ms).
* **Truths outside the training domain**: the payload roll/pitch `T1` 0.1938 s is under
  the inner box's 0.2 s, its altitude `T1` 5 s over 2 s, and its lateral `T2` 6 s is the
  lateral box's edge.
* **The inner loop of the lateral tests.** Identification models a lateral test as flown
  with the PD `dnnmrft tune` gives the *identified* inner process; the sample flights fly
  their x/y tests with the PD tuned on the *true* inner dynamics. `--refly` flies the x/y
  tests again with the identified inner PDs (the seed's order): the payload y model's
  `|G|` error at the test frequency goes from {g0:+.1f} % to {g1:+.1f} % and its `J` from
  {yj0:.4f} to {yj1:.4f}; the payload x `J` is {rxj:.4f} (phase error {rxphase:+.1f} deg at
  its crossover); RMSE ratio to the effective-tuned gains {rq:.3f} (QDrone) and {rp:.3f}
  (payload), against {sq:.3f} and {sp:.3f} from the samples.
"""


def main(argv: list[str] | None = None) -> int:
    """Parse the options, run, print the tables (or JSON)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--models", type=Path, default=None, help="models folder")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--attribute", action="store_true", help="RMSE per loop group")
    parser.add_argument(
        "--refly", action="store_true", help="also fly x/y MRFT with the identified inner PDs"
    )
    parser.add_argument(
        "--sensitivity", action="store_true", help="J and RMSE of scaled true x/y gains"
    )
    parser.add_argument(
        "--write-doc", action="store_true",
        help="every option, and the section of docs/paper-comparison.md rewritten",
    )  # fmt: skip
    parser.add_argument("--label", default=None, help="what to call the models in the doc")
    args = parser.parse_args(argv)
    if args.write_doc:
        args.attribute = args.refly = args.sensitivity = True
    report = run(args)
    if args.write_doc:
        write_doc(doc_section(report, args.label))
        print(f"{DOC}: section '{DOC_HEADING[3:]}' written")
    elif args.json:
        print(json.dumps(asdict(report), indent=1, default=float))
    else:
        print_report(report)
    return 0


if __name__ == "__main__":
    sys.exit(main())
