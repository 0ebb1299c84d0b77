"""Predicted tracking along the performance-robustness trade-off (seed Fig. PerfGM).

:func:`predict_tracking` takes a lateral loop's tuning that holds a trade-off curve
(``dnnmrft tune --loop y --tradeoff 1.2,1.5,2``) and flies the seed's figure-eight
(3 x 1.5 m in 8 s, the ``simulate`` default) once per minimum gain margin of the curve,
once without the constraint and once at the tuning's own constraint, all in one batch.
Each flight's lateral loops (x and y) are tuned at that minimum gain margin with the
tuning's structure, on a vehicle whose lateral and attitude loops are the tuning's
processes: the loop tuned and its inner loop, mirrored onto the other axis (a
quadrotor's x and y are alike; the seed's curve is that of a configuration, both axes
tuned alike); thrust, altitude and yaw are the base vehicle's. The RMSE increase is
over the unconstrained flight (each flight of the batch draws its own sensor noise, so
equal tunings are flown once). The seed reports 107.3 % for ``pd-pid`` at a minimum
gain margin of 1.5 (with an ISE increase of 46.78 %).
"""

from __future__ import annotations

from dataclasses import replace

from dnnmrft_cli.errors import SpecError
from dnnmrft_cli.loops import LATERAL_LOOPS, loop_named
from dnnmrft_cli.plant.models import InnerProcess, LateralProcess
from dnnmrft_cli.progress import Steps
from dnnmrft_cli.sim.flight import fly
from dnnmrft_cli.sim.gains import flight_gains
from dnnmrft_cli.sim.identified_vehicle import vehicle_from_loops
from dnnmrft_cli.sim.options import DEFAULTS
from dnnmrft_cli.sim.outcome import scenario_metrics
from dnnmrft_cli.sim.scenario import build_scenario
from dnnmrft_cli.sim.vehicle import Vehicle, preset
from dnnmrft_cli.tuning.results import Tuning
from dnnmrft_cli.tuning.robustness import PredictedTracking

__all__ = ["BASE_VEHICLE", "TRAJECTORY", "predict_tracking"]

#: The vehicle whose thrust, altitude and yaw the flights keep.
BASE_VEHICLE = "qdrone"
#: What is flown (the ``simulate`` default figure-eight).
TRAJECTORY = (
    f"figure-eight {DEFAULTS.size_m[0]:g} x {DEFAULTS.size_m[1]:g} m in {DEFAULTS.lap_s:g} s"
)


def _vehicle(tuning: Tuning, base: Vehicle) -> tuple[Vehicle, tuple[str, ...]]:
    if tuning.inner is None:
        msg = f"the {tuning.loop} tuning holds no inner loop"
        raise SpecError(msg)
    loop = loop_named(tuning.loop)
    twin = loop_named(loop.twin)  # the other lateral axis
    processes: dict[str, InnerProcess | LateralProcess] = {}
    for lateral in (loop, twin):
        processes[lateral.name] = tuning.process
        if lateral.inner is not None:
            processes[lateral.inner] = tuning.inner.process
    vehicle, notes = vehicle_from_loops(base, processes, name=f"{base.name} ({tuning.loop} loops)")
    kept = tuple(n for n in notes if "not identified" not in n)
    return vehicle, kept


def predict_tracking(
    tuning: Tuning,
    *,
    vehicle: Vehicle | None = None,
    seed: int = 0,
    steps: Steps | None = None,
) -> Tuning:
    """``tuning`` with its trade-off's predicted tracking (module docstring).

    ``vehicle`` is the base vehicle (default :data:`BASE_VEHICLE`). Raises
    :class:`SpecError` for a tuning without a trade-off curve or of an inner loop (the
    figure-eight exercises the lateral loops).
    """
    curve = tuning.tradeoff
    if curve is None:
        msg = f"the {tuning.loop} tuning holds no trade-off curve (tune it with a trade-off)"
        raise SpecError(msg)
    if tuning.loop not in LATERAL_LOOPS:
        msg = (
            f"the predicted tracking of the trade-off is for the lateral loops x and y, "
            f"not {tuning.loop}"
        )
        raise SpecError(msg)
    base = vehicle if vehicle is not None else preset(BASE_VEHICLE)
    flown, notes = _vehicle(tuning, base)
    chosen = tuning.constraints.min_gain_margin
    levels: list[float | None] = [None, *(float(v) for v in curve.min_gain_margin)]
    if chosen not in levels:  # else that flight is the chosen one
        levels.append(chosen)
    gains = [
        flight_gains(flown, (), lateral_structure=tuning.structure, min_gain_margin=level)[0]
        for level in levels
    ]
    scenario = build_scenario("figure8")
    flight = fly(
        [flown] * len(levels), gains, scenario.trajectory, lead_s=scenario.lead_s,
        tail_s=scenario.tail_s, seed=seed, steps=steps, label="flying the trade-off",
    )  # fmt: skip
    rmse: list[float | None] = [
        scenario_metrics(flight, scenario, i).rmse_plane if status == "ok" else None
        for i, status in enumerate(flight.status)
    ]
    base_rmse = rmse[0]

    def increase(value: float | None) -> float | None:
        if value is None or base_rmse is None or base_rmse <= 0.0:
            return None
        return 100.0 * (value / base_rmse - 1.0)

    along = rmse[1 : 1 + len(curve.min_gain_margin)]
    chosen_rmse = rmse[levels.index(chosen)]
    tracking = PredictedTracking(
        trajectory=TRAJECTORY,
        vehicle=flown.name,
        unconstrained_rmse_m=base_rmse,
        rmse_m=tuple(along),
        rmse_increase_pct=tuple(increase(v) for v in along),
        chosen_rmse_m=chosen_rmse,
        chosen_rmse_increase_pct=increase(chosen_rmse),
        notes=notes,
    )
    return replace(tuning, tradeoff=replace(curve, tracking=tracking))
