"""The performance-robustness trade-off (seed Fig. PerfGM).

For a range of minimum gain margins, the ISE-optimal controller under that constraint
and its ISE increase over the unconstrained optimum. The predicted tracking (RMSE
increase on a figure-eight) is added by the simulator
(:func:`dnnmrft_cli.sim.tradeoff.predict_tracking`), which lives above this layer; the
report draws both.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import NDArray

from dnnmrft_cli.plant.digital import CONTINUOUS, DigitalController
from dnnmrft_cli.plant.frequency import FrequencyResponse
from dnnmrft_cli.serialise import Result
from dnnmrft_cli.tuning.loop import GriddedLoop, Reference
from dnnmrft_cli.tuning.optimal import Constraints, LoopTuning, Structure, tune_loop

__all__ = ["PredictedTracking", "RobustnessCurve", "robustness_curve"]


@dataclass(frozen=True)
class RobustnessCurve(Result):
    """``ise_increase_pct[i]`` is the cost of requiring ``gain_margin >= min_gain_margin[i]``.

    ``gain_margin`` and ``phase_margin_deg`` are the margins actually reached.
    ``unconstrained`` is the optimum without a gain-margin constraint: not written;
    ``None`` after reading (``unconstrained_gain_margin`` is its written summary).
    ``tracking`` is the predicted tracking at each level, once the simulator has flown it
    (else ``None``).
    """

    min_gain_margin: NDArray[np.float64]
    gain_margin: NDArray[np.float64]
    phase_margin_deg: NDArray[np.float64]
    ise_increase_pct: NDArray[np.float64]
    unconstrained_gain_margin: float
    unconstrained: LoopTuning | None = field(default=None, metadata={"json": False})
    tracking: PredictedTracking | None = None


@dataclass(frozen=True)
class PredictedTracking(Result):
    """The figure-eight flown with the lateral loops tuned at each minimum gain margin.

    ``rmse_m[i]`` is the in-plane RMSE at ``min_gain_margin[i]`` of the curve (``None``:
    the flight failed), ``rmse_increase_pct[i]`` its increase over ``unconstrained_rmse_m``
    (both loops tuned without the constraint); ``chosen_*`` the same for the tuning's own
    constraint. ``trajectory`` and ``vehicle`` say what was flown.
    """

    trajectory: str
    vehicle: str
    unconstrained_rmse_m: float | None
    rmse_m: tuple[float | None, ...]
    rmse_increase_pct: tuple[float | None, ...]
    chosen_rmse_m: float | None
    chosen_rmse_increase_pct: float | None
    notes: tuple[str, ...] = ()


def robustness_curve(
    process: FrequencyResponse,
    structure: Structure,
    reference: Reference,
    min_gain_margins: NDArray[np.float64] | list[float],
    constraints: Constraints | None = None,
    controller: DigitalController = CONTINUOUS,
) -> RobustnessCurve:
    """Tune once per minimum gain margin (the grid of the process is shared).

    ``controller`` is how the gains fly (continuous by default).
    """
    base = replace(constraints or Constraints(), min_gain_margin=None)
    loop = GriddedLoop(process, controller=controller)
    unconstrained = tune_loop(process, structure, reference, base, loop)
    levels = np.asarray(min_gain_margins, dtype=float)
    results = [
        tune_loop(
            process,
            structure,
            reference,
            replace(base, min_gain_margin=float(level)),
            loop,
        )
        for level in levels
    ]
    # Every constrained optimum is also a candidate for the unconstrained one.
    best = min([unconstrained.ise, *(r.ise for r in results)])
    return RobustnessCurve(
        min_gain_margin=levels,
        gain_margin=np.array([r.margins.gain_margin for r in results]),
        phase_margin_deg=np.array([r.margins.phase_margin_deg for r in results]),
        ise_increase_pct=np.array([100.0 * (r.ise / best - 1.0) for r in results]),
        unconstrained_gain_margin=unconstrained.margins.gain_margin,
        unconstrained=unconstrained,
    )
