"""The QDrone presets' true loops, and the joint cost of a tuning on them.

What ``docs/identification_pipeline.py`` scores the seed's pipeline against (its
identify, tune and fly: :mod:`.pipeline_check`). Two truths per vehicle
(:func:`truths`): the preset's *nominal* hover linearisation (for roll and y the seed's
Table MRFT_OAC_results, :data:`PAPER`), whose delays already hold the vehicle's
measurement delays, and the *effective* process as the flight controller flies it
(:func:`effective_parameters`: the controller's sampling as delays). Both are checked
against the nonlinear simulator's small-signal response (:func:`simulator_check`).

The joint cost ``J`` of a loop's gains (:func:`loop_cost`) is their ISE (unit step,
:func:`~dnnmrft_cli.tuning.ise.gains_ise`) on the true process over that of the optimal
gains ``dnnmrft tune`` gives for it (:func:`true_tuning`), the gains in the log's units so
that a gain error counts. For x and y the process is the true cascade with the inner
loop as flown (the true attitude process closed by the identified inner PD), against
the optimal outer PD for that same cascade (as ``dnnmrft evaluate`` scores lateral
loops); ``cascade`` is the whole cascade (both identified PDs) against both loops tuned
on the truth, which can fall below 1 where the identified inner PD leaves the inner
phase-margin box.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from dnnmrft_cli.identification.class_costs import OUTER_CONSTRAINTS
from dnnmrft_cli.loops import LATERAL_LOOPS
from dnnmrft_cli.plant.cascade import LateralCascade
from dnnmrft_cli.plant.controller import PidGains
from dnnmrft_cli.plant.models import InnerProcess, LateralProcess
from dnnmrft_cli.serialise import Result
from dnnmrft_cli.sim.vehicle import LinearParameters, Vehicle
from dnnmrft_cli.training.flights import as_flown
from dnnmrft_cli.tuning.ise import gains_ise
from dnnmrft_cli.tuning.loop import GriddedLoop
from dnnmrft_cli.tuning.optimal import tune_loop
from dnnmrft_cli.tuning.results import Tuning, tune

__all__ = [
    "CHECK_PERIODS",
    "PAPER",
    "LoopCost",
    "SimulatorCheck",
    "effective_parameters",
    "loop_cost",
    "model_errors",
    "simulator_check",
    "true_tuning",
    "truths",
]

#: The seed's Table MRFT_OAC_results (roll and y loops), per vehicle.
PAPER: dict[str, dict[str, InnerProcess | LateralProcess]] = {
    "qdrone": {
        "roll": InnerProcess(K=68.0, T_prop=0.064, T1=0.2494, tau=0.0009),
        "y": LateralProcess(K=1.1516, T2=1.1629, tau=0.0005),
    },
    "qdrone-payload": {
        "roll": InnerProcess(K=37.46, T_prop=0.0498, T1=0.1938, tau=0.014),
        "y": LateralProcess(K=5.01, T2=6.0, tau=0.0005),
    },
}

#: Periods of the test sinusoid fitted by :func:`simulator_check` (6, the default of
#: ``measured_response``, leaves 0.5 deg of transient on the payload's roll; 60: 0.03).
CHECK_PERIODS = 60


# ----------------------------------------------------------------------- the truths


def effective_parameters(vehicle: Vehicle) -> LinearParameters:
    """The hover linearisation with the controller's sampling as delays.

    A command held for one controller period ``T`` lags by ``T / 2``
    (:func:`~dnnmrft_cli.training.flights.as_flown`): roll, pitch and yaw get ``T_in / 2``
    (``inner_hz``), altitude ``T_out / 2`` (``outer_hz``). The lateral command is held
    ``T_out`` too, but the inner loop it drives samples it every ``T_in``, and that half
    period is already in the inner process: x and y get ``(T_out - T_in) / 2`` (the
    simulator's small-signal response shows exactly this, :func:`simulator_check`).
    """
    lin = vehicle.linear_parameters()
    lateral_extra = 0.5 / vehicle.outer_hz - 0.5 / vehicle.inner_hz

    def lateral(process: LateralProcess) -> LateralProcess:
        return replace(process, tau=float(process.tau) + lateral_extra)

    return LinearParameters(
        roll=as_flown(lin.roll, vehicle.inner_hz),
        pitch=as_flown(lin.pitch, vehicle.inner_hz),
        yaw=as_flown(lin.yaw, vehicle.inner_hz),
        altitude=as_flown(lin.altitude, vehicle.outer_hz),
        x=lateral(lin.x),
        y=lateral(lin.y),
    )


def truths(vehicle: Vehicle) -> dict[str, LinearParameters]:
    """``nominal`` (the preset's linearisation) and ``effective`` (with the hold)."""
    return {"nominal": vehicle.linear_parameters(), "effective": effective_parameters(vehicle)}


def _inner(truth: LinearParameters, loop: str) -> InnerProcess:
    process = truth.loop(loop)
    assert isinstance(process, InnerProcess)  # noqa: S101 - roll, pitch, yaw, altitude
    return process


def _lateral(truth: LinearParameters, loop: str) -> LateralProcess:
    process = truth.loop(loop)
    assert isinstance(process, LateralProcess)  # noqa: S101 - x, y
    return process


@dataclass(frozen=True)
class SimulatorCheck(Result):
    """Both truths of one loop against the nonlinear simulator's response at ``omega``.

    ``phase_error_*_deg``: ``arg(G_sim / G_truth)`` [deg]; ``magnitude_error_*``:
    ``|G_sim / G_truth| - 1``.
    """

    vehicle: str
    loop: str
    omega_rad_s: float
    phase_error_nominal_deg: float
    magnitude_error_nominal: float
    phase_error_effective_deg: float
    magnitude_error_effective: float


def simulator_check(vehicle: Vehicle, loop: str, omega: float) -> SimulatorCheck:
    """Both truths against the nonlinear simulator's small-signal response at ``omega``.

    :func:`dnnmrft_cli.sim.linearisation.measured_response` (every loop closed with
    :func:`~dnnmrft_cli.sim.gains.flight_gains`, a small sinusoid added to ``loop``'s
    command, command and output sampled as the controller sees them); x and y against
    the cascade closed by the same inner PD.
    """
    from dnnmrft_cli.sim.gains import flight_gains
    from dnnmrft_cli.sim.linearisation import measured_response

    gains, _ = flight_gains(vehicle)
    measured = complex(measured_response(vehicle, gains, loop, [omega], periods=CHECK_PERIODS)[0])
    errors: dict[str, tuple[float, float]] = {}
    for name, truth in truths(vehicle).items():
        model: InnerProcess | LateralCascade
        if loop in LATERAL_LOOPS:
            inner_name = LATERAL_LOOPS[loop]
            inner_gains = getattr(gains, inner_name)
            model = LateralCascade(_inner(truth, inner_name), inner_gains, _lateral(truth, loop))
        else:
            model = _inner(truth, loop)
        ratio = measured / complex(model.frequency_response(np.array([omega]))[0])
        errors[name] = (math.degrees(math.atan2(ratio.imag, ratio.real)), abs(ratio) - 1.0)
    return SimulatorCheck(vehicle.name, loop, omega, *errors["nominal"], *errors["effective"])


# ----------------------------------------------------------------------- joint cost


@dataclass(frozen=True)
class LoopCost(Result):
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
        process = _inner(truth, loop)
        optimum = tune(loop, process)
        j = gains_ise(process, tuning.gains) / gains_ise(process, optimum.gains)
        return LoopCost(j, _phase_margin(process, tuning.gains))
    inner, outer = _inner(truth, LATERAL_LOOPS[loop]), _lateral(truth, loop)
    assert tuning.inner is not None  # noqa: S101 - a cascade's tuning holds its inner loop
    flown = LateralCascade(inner, tuning.inner.gains, outer)
    best_outer = tune_loop(flown, "pd", "step", OUTER_CONSTRAINTS)
    ise_flown = gains_ise(flown, tuning.gains)
    j = ise_flown / gains_ise(flown, best_outer.gains)
    both = tune(loop, outer, inner=inner)
    assert both.inner is not None  # noqa: S101
    optimal = LateralCascade(inner, both.inner.gains, outer)
    cascade = ise_flown / gains_ise(optimal, both.gains)
    return LoopCost(j, _phase_margin(flown, tuning.gains), cascade)


def true_tuning(loop: str, truth: LinearParameters) -> Tuning:
    """``dnnmrft tune`` of ``loop`` on ``truth`` (x/y: the cascade on its inner process)."""
    if loop in LATERAL_LOOPS:
        return tune(loop, truth.loop(loop), inner=_inner(truth, LATERAL_LOOPS[loop]))
    return tune(loop, truth.loop(loop))


def model_errors(
    loop: str, tuning: Tuning, truth: LinearParameters, period_s: float
) -> tuple[float, float, float]:
    """``|G_model| / |G_true| - 1`` at ``2 pi / T0`` and at the crossover; phase error there.

    The phase error [deg] is ``arg(G_model / G_true)`` at the crossover (the MRFT fixes
    the phase at its own frequency). ``G`` is what the tuned controller sees: the
    process, or for x/y the cascade closed by the identified inner PD (model: the
    identified inner process; truth: the true one). The crossover is that of the tuned
    loop on the model.
    """
    model: InnerProcess | LateralCascade
    true: InnerProcess | LateralCascade
    if loop in LATERAL_LOOPS:
        assert tuning.inner is not None  # noqa: S101
        inner_model, outer_model = tuning.inner.process, tuning.process
        assert isinstance(inner_model, InnerProcess)  # noqa: S101
        assert isinstance(outer_model, LateralProcess)  # noqa: S101
        model = LateralCascade(inner_model, tuning.inner.gains, outer_model)
        inner_true = _inner(truth, LATERAL_LOOPS[loop])
        true = LateralCascade(inner_true, tuning.inner.gains, _lateral(truth, loop))
    else:
        found = tuning.process
        assert isinstance(found, InnerProcess)  # noqa: S101
        model, true = found, _inner(truth, loop)
    omegas = np.array([2.0 * math.pi / period_s, float(tuning.margins.gain_crossover_rad_s)])
    ratio = model.frequency_response(omegas) / true.frequency_response(omegas)
    phase = math.degrees(float(np.angle(ratio[1])))
    return float(abs(ratio[0]) - 1.0), float(abs(ratio[1]) - 1.0), phase
