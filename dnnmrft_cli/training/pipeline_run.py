"""One run of the seed's pipeline on the QDrone samples, as rows a page prints.

:func:`run_pipeline` identifies and tunes both vehicles (:mod:`.pipeline_check`), scores
every loop on both truths (:func:`cost_rows`, :mod:`.pipeline_truth`) and flies the
figure-eights (:func:`flight_row`), with the extras asked for; its :class:`Report` is
what ``docs/identification_pipeline.py`` prints, writes as JSON and quotes in
``docs/paper-comparison.md``.
"""

from __future__ import annotations

import tempfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from dnnmrft_cli.identification.identify import IdentificationModels
from dnnmrft_cli.plant.controller import PidGains
from dnnmrft_cli.plant.models import InnerProcess, LateralProcess
from dnnmrft_cli.serialise import Result
from dnnmrft_cli.sim.simulate import SimulationResult
from dnnmrft_cli.sim.vehicle import PRESETS
from dnnmrft_cli.training.pipeline_check import (
    J_TARGET,
    LOOPS,
    RMSE_TOLERANCE,
    VEHICLES,
    FlightComparison,
    SensitivityPoint,
    VehicleIdentification,
    attribution,
    compare_flights,
    identify_vehicle,
    refly_lateral,
    rmse,
)
from dnnmrft_cli.training.pipeline_check import sensitivity as gains_sensitivity
from dnnmrft_cli.training.pipeline_truth import (
    PAPER,
    SimulatorCheck,
    loop_cost,
    model_errors,
    simulator_check,
    true_tuning,
    truths,
)

__all__ = [
    "CostRow",
    "FlightFacts",
    "FlightRow",
    "Report",
    "cost_rows",
    "flight_row",
    "models_digest",
    "run_pipeline",
    "simulator_checks",
]


@dataclass(frozen=True)
class CostRow(Result):
    """One identified loop: its process beside the truths, and its gains' ``J`` on each.

    ``paper`` is the seed's table's process (None: not in it); ``j_*`` the joint cost on
    the nominal and the effective truth, ``j_cascade_*`` (x/y) that of the whole cascade
    (:class:`~dnnmrft_cli.training.pipeline_truth.LoopCost`);
    ``j_nominal_of_effective_optimum`` the nominal ``J`` of the gains tuned on the
    effective process (what a perfect identification scores there); ``magnitude_error_*``
    ``|G_model| / |G_effective| - 1`` at the MRFT frequency and at the crossover, and
    ``phase_error_wc_deg`` the phase error there
    (:func:`~dnnmrft_cli.training.pipeline_truth.model_errors`).
    """

    loop: str
    identified: InnerProcess | LateralProcess
    nominal: InnerProcess | LateralProcess
    effective: InnerProcess | LateralProcess
    paper: InnerProcess | LateralProcess | None
    class_id: int
    in_domain: bool
    warnings: tuple[str, ...]
    gains: PidGains
    j_nominal: float
    j_effective: float
    pm_predicted_deg: float
    pm_effective_deg: float
    j_nominal_of_effective_optimum: float
    j_cascade_nominal: float | None
    j_cascade_effective: float | None
    gain_crossover_rad_s: float
    magnitude_error_w0: float
    magnitude_error_wc: float
    phase_error_wc_deg: float


def cost_rows(identified: VehicleIdentification) -> tuple[CostRow, ...]:
    """Per loop of :data:`~.pipeline_check.LOOPS`: the parameters, and ``J`` on both truths."""
    worlds = truths(PRESETS[identified.vehicle])
    rows = []
    by_loop = {r.loop: r for r in identified.identification.loops}
    for loop in LOOPS:
        result = by_loop[loop]
        tuning = identified.tunings[loop]
        costs = {name: loop_cost(loop, tuning, truth) for name, truth in worlds.items()}
        at_w0, at_wc, phase_wc = model_errors(
            loop, tuning, worlds["effective"], float(result.mrft.period_s)
        )
        perfect = true_tuning(loop, worlds["effective"])
        rows.append(
            CostRow(
                loop=loop,
                identified=result.process,
                nominal=worlds["nominal"].loop(loop),
                effective=worlds["effective"].loop(loop),
                paper=PAPER[identified.vehicle].get(loop),
                class_id=result.class_id,
                in_domain=result.in_domain,
                warnings=tuple(result.warnings),
                gains=tuning.gains,
                j_nominal=costs["nominal"].j,
                j_effective=costs["effective"].j,
                pm_predicted_deg=tuning.margins.phase_margin_deg,
                pm_effective_deg=costs["effective"].pm_deg,
                j_nominal_of_effective_optimum=loop_cost(loop, perfect, worlds["nominal"]).j,
                j_cascade_nominal=costs["nominal"].cascade,
                j_cascade_effective=costs["effective"].cascade,
                gain_crossover_rad_s=tuning.margins.gain_crossover_rad_s,
                magnitude_error_w0=at_w0,
                magnitude_error_wc=at_wc,
                phase_error_wc_deg=phase_wc,
            )
        )
    return tuple(rows)


@dataclass(frozen=True)
class FlightFacts(Result):
    """One figure-eight flown: its status and tracking figures.

    RMSE in the plane and in 3-D [m], the largest contouring error [m] (None: no
    metrics), the time a rotor was saturated [s].
    """

    status: str
    rmse_plane_m: float
    rmse_3d_m: float | None
    ce_max_m: float | None
    saturation_s: float

    @classmethod
    def of(cls, result: SimulationResult) -> FlightFacts:
        """The facts of a flown figure-eight."""
        m = result.metrics
        return cls(
            status=result.status,
            rmse_plane_m=rmse(result),
            rmse_3d_m=None if m is None else m.rmse_3d,
            ce_max_m=None if m is None else m.ce_max,
            saturation_s=float(result.flight.saturation_s[0]),
        )


@dataclass(frozen=True)
class FlightRow(Result):
    """One vehicle's figure-eights (:class:`~.pipeline_check.FlightComparison`).

    ``ratio`` / ``ratio_effective``: RMSE identified over that of the nominal-tuned /
    effective-tuned gains; ``effective_over_nominal`` the effective-tuned RMSE over the
    nominal-tuned one; ``x_kp`` the x PD's ``kp`` (identified, nominal, effective);
    ``vehicle_check`` what ``dnnmrft simulate --gains`` says of the identified gains.
    """

    vehicle: str
    identified: FlightFacts
    reference: FlightFacts
    effective_reference: FlightFacts
    ratio: float
    ratio_effective: float
    effective_over_nominal: float
    x_kp: tuple[float, float, float]
    vehicle_check: str | None


def flight_row(name: str, flights: FlightComparison) -> FlightRow:
    """The figure-eight figures of one vehicle."""
    return FlightRow(
        vehicle=name,
        identified=FlightFacts.of(flights.identified),
        reference=FlightFacts.of(flights.reference),
        effective_reference=FlightFacts.of(flights.effective_reference),
        ratio=flights.ratio,
        ratio_effective=flights.ratio_effective,
        effective_over_nominal=rmse(flights.effective_reference) / rmse(flights.reference),
        x_kp=flights.x_kp,
        vehicle_check=flights.check,
    )


@dataclass(frozen=True)
class Report(Result):
    """Everything one run measured, by vehicle (the extras empty where not asked for).

    ``models`` names the models (``installed (models/)`` or their folder),
    ``manifest_sha256`` the first 12 hex digits of their manifest's sha256.
    """

    models: str
    manifest_sha256: str
    costs: dict[str, tuple[CostRow, ...]] = field(default_factory=dict)
    flights: tuple[FlightRow, ...] = ()
    attribution: dict[str, dict[str, float]] = field(default_factory=dict)
    refly_costs: dict[str, tuple[CostRow, ...]] = field(default_factory=dict)
    refly_flights: tuple[FlightRow, ...] = ()
    sensitivity: dict[str, tuple[SensitivityPoint, ...]] = field(default_factory=dict)

    @property
    def worst_j(self) -> float:
        """The largest effective ``J`` of any identified loop."""
        return max(r.j_effective for rows in self.costs.values() for r in rows)

    @property
    def worst_ratio(self) -> float:
        """The RMSE ratio to the effective-tuned gains furthest from 1."""
        return max((r.ratio_effective for r in self.flights), key=lambda v: abs(v - 1.0))

    @property
    def passed(self) -> bool:
        """Both targets met: ``J <= J_TARGET`` and the RMSE ratio within the tolerance."""
        return self.worst_j <= J_TARGET and abs(self.worst_ratio - 1.0) <= RMSE_TOLERANCE


def models_digest(folder: Path | None) -> str:
    """The first 12 hex digits of the models' manifest.json sha256 (which models ran)."""
    from dnnmrft_cli.identification.model_files import MANIFEST, models_folder, sha256

    return sha256(((folder or models_folder()) / MANIFEST).read_bytes())[:12]


def run_pipeline(
    models: Path | None,
    flights: Path,
    *,
    attribute: bool = False,
    refly: bool = False,
    sensitivity: bool = False,
) -> Report:
    """Identify, score and fly both vehicles (and the extras asked for).

    ``models``: a folder written by ``dnnmrft train`` (None: the installed models);
    ``flights``: the folder of the sample flights (``samples/flights``).
    """
    loaded = IdentificationModels.load(models)
    costs: dict[str, tuple[CostRow, ...]] = {}
    flown: list[FlightRow] = []
    ratios: dict[str, dict[str, float]] = {}
    refly_costs: dict[str, tuple[CostRow, ...]] = {}
    refly_flights: list[FlightRow] = []
    points: dict[str, tuple[SensitivityPoint, ...]] = {}
    with tempfile.TemporaryDirectory(prefix="dnnmrft-pipeline-") as tmp:
        for name in VEHICLES:
            identified = identify_vehicle(name, loaded, flights)
            costs[name] = cost_rows(identified)
            flown.append(flight_row(name, compare_flights(identified)))
            if attribute:
                ratios[name] = attribution(identified)
            if refly:
                folder = Path(tmp) / name
                folder.mkdir()
                again = refly_lateral(identified, loaded, folder)
                refly_costs[name] = cost_rows(again)
                refly_flights.append(flight_row(name, compare_flights(again)))
            if sensitivity:
                points[name] = gains_sensitivity(name)
    return Report(
        str(models or "installed (models/)"), models_digest(models), costs, tuple(flown),
        ratios, refly_costs, tuple(refly_flights), points,
    )  # fmt: skip


def simulator_checks(costs: Mapping[str, Sequence[CostRow]]) -> tuple[SimulatorCheck, ...]:
    """Both truths against the simulator's response at each row's gain crossover."""
    return tuple(
        simulator_check(PRESETS[name], r.loop, float(r.gain_crossover_rad_s))
        for name, rows in costs.items()
        for r in rows
    )
