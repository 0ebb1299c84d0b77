"""DNN-MRFT identification of one MRFT segment: class, refined parameters, gain, tuning.

For a segment of an inner loop (roll, pitch, altitude; yaw with the same network):

1. the last steady cycle's features (:mod:`.features`) go through the inner network:
   class probabilities, the top classes and their joint cost with the first;
2. the refinement (:mod:`.refinement`) fits the cycle from the top three classes and
   keeps the fit only where it beats the best class's own cycle;
3. the gain ``K`` comes from the measured amplitude and relay amplitude through the
   fitted model's simulated cycle (the exact amplitude scale of that model);
4. ``dnnmrft tune`` tunes the identified process (default structure), margins included.

A lateral segment (x, y) needs the inner loop it acts through (identified from the
same log, or from the workspace): its inner class selects the lateral classes, and the
lateral model is the identified inner process, closed by the PD that ``dnnmrft tune``
gives it, times the lateral process.

The cycle is *in domain* unless a check below fails; each failure is a warning:
the period outside the domain's range, a low network confidence, a poor fit (the
refinement keeps the parameters in the box, so a cycle from outside the domain fits
poorly), or a measured beta the planned law would not give.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any, overload

import numpy as np
from numpy.typing import NDArray

from dnnmrft_cli.errors import MissingResultError, ModelFileError, NothingUsableError, SpecError
from dnnmrft_cli.identification.class_costs import predicted_period, unit_gain
from dnnmrft_cli.identification.class_table import ClassEntry, ClassGroup, ClassTable
from dnnmrft_cli.identification.domains import INNER_BOX, LATERAL_BOX, Box
from dnnmrft_cli.identification.features import FEATURE_VERSION, cycle_features, lateral_input
from dnnmrft_cli.identification.refinement import (
    Fit,
    MeasuredCycle,
    Model,
    fit_cycle,
    fit_error,
    recover_gain,
    with_placed_switches,
)
from dnnmrft_cli.identification.uncertainty import model_set, timing_spread
from dnnmrft_cli.loops import Loop, loop_named
from dnnmrft_cli.mrft.law import MrftParameters
from dnnmrft_cli.mrft.segments import MrftSegment, find_segments
from dnnmrft_cli.mrft.simulator import simulate_mrft
from dnnmrft_cli.plant.cascade import LateralCascade
from dnnmrft_cli.plant.controller import PidGains
from dnnmrft_cli.plant.digital import CONTINUOUS, Derivative, DigitalController
from dnnmrft_cli.plant.model_set import ModelSet
from dnnmrft_cli.plant.models import InnerProcess, LateralProcess
from dnnmrft_cli.serialise import Result
from dnnmrft_cli.tuning.results import Tuning, tune

__all__ = [
    "BETA_TOLERANCE",
    "Alternative",
    "IdentificationModels",
    "LoopIdentification",
    "identify_segment",
]

Array = NDArray[np.float64]
#: Largest difference between the measured beta and what the planned law gives.
BETA_TOLERANCE = 0.06
#: Lowest top-class probability that is not flagged.
MIN_CONFIDENCE = 0.25
#: Largest fit error (RMS shape residual, see :mod:`.refinement`) that is not flagged.
MAX_FIT_ERROR = 0.12
#: Margin on the domain's period range [fraction].
PERIOD_MARGIN = 0.15
#: The controller rate assumed for the beta check where the log is slower [Hz] (the
#: planned law's confirmation samples are the loop's ``confirm_samples``).
PLANNED_RATE_HZ = {"inner": 500.0, "lateral": 250.0}
TOP = 3
#: Cycles flown by the beta check (three of transient, three steady).
EXPECTED_CYCLES = 6
#: Points per axis of the refinement's grid of starts, per domain.
GRID = {"inner": 6, "lateral": 10}
#: The parameters that are time constants of the free response, per domain (the
#: refinement fits the rest of the transient out of the folded cycles with them).
MODES = {"inner": (0, 1), "lateral": (0,)}
#: The fit to the logged wave (:mod:`.wave_response`): its iterations and pull towards
#: the starts (none: where it fits better than the periodic response, the log's switches
#: are where the controller switched, and the samples settle the parameters).
WAVE_ITERATIONS = 12
WAVE_PRIOR = 0.0
#: Rounds of placing the switches for the best model so far and fitting again.
PLACEMENTS = 2
#: The smallest process delay an inner loop is given where the fitted delay less the
#: test's hold falls below it [s] (with a warning: below the domain).
MIN_DELAY_S = 1e-4


@dataclass(frozen=True)
class IdentificationModels:
    """What identification runs on: both class tables and both networks."""

    inner_table: ClassTable
    lateral_table: ClassTable
    inner_network: Any = field(repr=False)
    lateral_network: Any = field(repr=False)

    @classmethod
    def load(cls, folder: Any = None) -> IdentificationModels:  # noqa: ANN401 - Path or None
        """The shipped models (or those in ``folder``), every file checked."""
        from dnnmrft_cli.identification.class_table import class_table_from_bytes
        from dnnmrft_cli.identification.model_files import INNER_TABLE, LATERAL_TABLE, Models

        models = Models.load(folder)  # every file read once and checked: those bytes are used
        inner = class_table_from_bytes(
            models.read_bytes(INNER_TABLE), models.path(INNER_TABLE), "inner"
        )
        lateral = class_table_from_bytes(
            models.read_bytes(LATERAL_TABLE), models.path(LATERAL_TABLE), "lateral"
        )
        if len(lateral.groups) != len(inner.classes):
            msg = (
                f"model files in {models.folder}: the lateral class table has"
                f" {len(lateral.groups)} groups for {len(inner.classes)} inner classes"
                " (trained on other inner classes; run the training again)"
            )
            raise ModelFileError(msg)
        return cls(
            inner,
            lateral,
            models.network("inner", feature_version=FEATURE_VERSION, classes=len(inner.classes)),
            models.network(
                "lateral", feature_version=FEATURE_VERSION, classes=len(lateral.classes)
            ),
        )


@dataclass(frozen=True)
class Alternative(Result):
    """A candidate class: its probability and its joint cost with the top class."""

    class_id: int
    probability: float
    joint_cost: float


@dataclass(frozen=True)
class LoopIdentification(Result):
    """One identified loop (an entry of ``dnnmrft identify``'s ``loops``).

    Attributes
    ----------
    loop : str
        The loop's canonical name (:data:`dnnmrft_cli.loops.LOOPS`).
    process : InnerProcess or LateralProcess
        The identified process: SOIPTD ``K`` [output unit / (command unit s)],
        ``T_prop``, ``T1``, ``tau`` [s] for an inner loop; lateral ``K`` [m / (inner
        loop reference unit s)], ``T2``, ``tau`` [s] for x/y (seen through the closed
        inner loop).
    class_id : int
        The class the network put the cycle in (an id of the class table).
    confidence : float
        The network's probability of that class [0-1].
    alternatives : tuple of Alternative
        The top classes, the first one included: id, probability [0-1] and joint cost
        with the first (dimensionless, the ISE ratio of seed Eq. Jc).
    mrft : MrftSegment
        The MRFT segment identified (times [s], relay ``h`` and ``bias`` [command
        unit], ``beta`` [-], period [s], amplitude [output unit]).
    in_domain : bool
        No in-domain check failed (each failure is one of ``warnings``).
    tuning : Tuning
        ``dnnmrft tune``'s result for the identified process (gains in the log's units).
    refined : bool
        The refinement's fit replaced the top class's parameters.
    fit_error, class_fit_error : float
        RMS shape residual [-, relative to the cycle's amplitude] of the fitted model's
        cycle and of the top class's own cycle.
    planned_beta : float
        The beta [-] the class table's law plans for this loop.
    expected_beta : float
        The beta [-] the planned law would show flying the fitted model (NaN: none).
    inner_loop, inner_source : str or None
        For x/y: the inner loop it acts through, and where that came from (``log``
        or ``workspace``); ``None`` for an inner loop.
    warnings : tuple of str
        The in-domain checks that failed, and why ``uncertainty`` is ``None`` where it is.
    test_rate_hz : float or None
        The rate [Hz] of the controller that flew the test (``None``: not known, a file
        of ``dnnmrft.identification/2`` or before).
    test_hold_s : float
        What the fit's delay held of the test's own sampling and ``process`` does not
        [s]: half a period of ``test_rate_hz`` for an inner loop, 0 for x/y (whose
        delay is the process's); 0 in a file of ``dnnmrft.identification/2`` or before,
        whose ``process`` kept it in ``tau``. The loop as the test flew it is
        ``process`` with ``tau + test_hold_s``.
    uncertainty : ModelSet or None
        The models consistent with the test around ``process``
        (:mod:`.uncertainty`); ``None`` where it cannot be computed (a warning says
        why) and in a file of ``dnnmrft.identification/2`` or before.

    """

    loop: str
    process: InnerProcess | LateralProcess
    class_id: int
    confidence: float
    alternatives: tuple[Alternative, ...]
    mrft: MrftSegment
    in_domain: bool
    tuning: Tuning
    refined: bool
    fit_error: float
    class_fit_error: float
    planned_beta: float
    expected_beta: float
    inner_loop: str | None = None
    inner_source: str | None = None
    warnings: tuple[str, ...] = ()
    test_rate_hz: float | None = None
    test_hold_s: float = 0.0
    uncertainty: ModelSet | None = None

    def as_tested(self) -> InnerProcess | LateralProcess:
        """``process`` as the test flew it: its delay with the test's hold."""
        return _with_hold(self.process, self.test_hold_s)


@overload
def _with_hold(process: InnerProcess, hold_s: float) -> InnerProcess: ...
@overload
def _with_hold(process: LateralProcess, hold_s: float) -> LateralProcess: ...
@overload
def _with_hold(
    process: InnerProcess | LateralProcess, hold_s: float
) -> InnerProcess | LateralProcess: ...
def _with_hold(
    process: InnerProcess | LateralProcess, hold_s: float
) -> InnerProcess | LateralProcess:
    """``process`` with ``hold_s`` [s] more delay (itself where ``hold_s`` is 0)."""
    return process if hold_s == 0 else replace(process, tau=float(process.tau) + hold_s)


def _model_inner(rows: Array) -> InnerProcess:
    rows = np.atleast_2d(rows)
    return InnerProcess(K=np.ones(rows.shape[0]), T_prop=rows[:, 0], T1=rows[:, 1], tau=rows[:, 2])


def _model_lateral(inner: InnerProcess, gains: PidGains) -> Model:
    def model(rows: Array) -> LateralCascade:
        rows = np.atleast_2d(rows)
        outer = LateralProcess(K=np.ones(rows.shape[0]), T2=rows[:, 0], tau=rows[:, 1])
        return LateralCascade(inner, gains, outer)

    return model


def _point(process: InnerProcess | LateralProcess) -> Array:
    if isinstance(process, InnerProcess):
        return np.array([float(process.T_prop), float(process.T1), float(process.tau)])
    return np.array([float(process.T2), float(process.tau)])


def _softmax(logits: Array) -> Array:
    z = logits - np.max(logits)
    e = np.exp(z)
    return np.asarray(e / e.sum())


def _period_range(box: Box, model: Model, beta: float) -> tuple[float, float]:
    corners = np.array([box.lows, box.highs], dtype=float)
    periods = predicted_period(model(corners), beta)
    return float(np.nanmin(periods)), float(np.nanmax(periods))


def _expected_beta(
    model: Model, parameters: Array, loop: str, kind: str, beta: float, log_hz: float
) -> float:
    """The beta the log would show if the planned law flew the fitted model.

    The model runs at the log's rate or the typical controller rate, whichever is
    faster, with the planned guards, for ``EXPECTED_CYCLES`` of its cycles; the beta is
    measured from the switching points by the segment finder, as in the log.
    """
    rate = max(log_hz, PLANNED_RATE_HZ[kind])
    law = MrftParameters(beta=beta, h=1.0, confirm_samples=loop_named(loop).confirm_samples)
    built = model(parameters[None])
    if not isinstance(built, InnerProcess | LateralCascade):
        return math.nan
    process = unit_gain(built, beta)
    period = float(predicted_period(process, beta)[0])
    if not math.isfinite(period):
        return math.nan
    response = simulate_mrft(process, law, dt=1.0 / rate, duration=EXPECTED_CYCLES * period)
    t, u, y = response.t, np.atleast_2d(response.u)[0], -np.atleast_2d(response.e)[0]
    found = find_segments(t, u, y, reference=np.zeros_like(t))
    return float(found[-1].beta) if found else math.nan


def _pair_beta(segment: MrftSegment) -> float | None:
    """The setpoint-free beta of the steady cycles (:mod:`dnnmrft_cli.mrft.beta`)."""
    betas = np.asarray(segment.cycles.betas, dtype=float)[segment.cycles.steady_from :]
    betas = betas[np.isfinite(betas)]
    return float(np.median(betas)) if betas.size else None


@dataclass(frozen=True)
class _Setup:
    """What differs between the domains: table group, network input, model, box."""

    group: ClassGroup
    network: Any
    x: Array
    model: Model
    box: Box
    inner_loop: str | None
    source: str | None


def _setup(
    loop: Loop,
    features: Array,
    models: IdentificationModels,
    inner: LoopIdentification | None,
    inner_found: tuple[InnerProcess | None, int | None, float],
) -> _Setup:
    """The domain's table, network input, model and box.

    ``inner_found`` is the workspace's inner process, its class and the hold its test
    had [s] (used where ``inner`` is ``None``). The lateral model is the inner process as
    its loop flies (the inner test's hold as delay: the inner controller holds its
    command) closed by the inner gains, times the lateral process.
    """
    if loop.kind == "inner":
        group = models.inner_table.groups[0]
        return _Setup(group, models.inner_network, features, _model_inner, INNER_BOX, None, None)
    source = "workspace"
    inner_process, inner_class, hold = inner_found
    if inner is not None:
        source = "log"
        inner_class = inner.class_id
        inner_process = inner.process if isinstance(inner.process, InnerProcess) else None
        hold = inner.test_hold_s
    if inner_process is None or inner_class is None:
        msg = f"the {loop.name} loop needs an identified inner loop"
        raise MissingResultError(msg)
    flown = _with_hold(inner_process, hold)
    inner_gains = inner.tuning.gains if inner is not None else tune(str(loop.inner), flown).gains
    x = lateral_input(features, inner_class, len(models.inner_table.classes))
    group = models.lateral_table.group(inner_class)
    model = _model_lateral(flown, inner_gains)
    return _Setup(group, models.lateral_network, x, model, LATERAL_BOX, loop.inner, source)


def _test_rate(test_rate_hz: float | None, log_rate_hz: float) -> float:
    """The rate of the controller that flew the test [Hz] (the log's where not given)."""
    rate = log_rate_hz if test_rate_hz is None else test_rate_hz
    try:
        DigitalController(rate)
    except SpecError as err:
        msg = f"the rate of the controller that flew the test: {err}"
        raise SpecError(msg) from None
    return float(rate)


def _process_delay(fitted: float, hold: float, rate: float, low: float) -> tuple[float, str]:
    """The process's delay: the fitted delay less the test's hold; a warning below ``low``."""
    delay = fitted - hold
    if delay >= low:
        return delay, ""
    warning = (
        f"the fitted delay {1e3 * fitted:.2f} ms less the test's hold {1e3 * hold:.2f} ms"
        f" (half a period at {rate:g} Hz) is {1e3 * delay:.2f} ms, below the domain's"
        f" {1e3 * low:.2f} ms: the controller that flew the test ran faster than {rate:g} Hz,"
        f" or the loop is outside the domain (delay taken as {1e3 * max(delay, MIN_DELAY_S):.2f}"
        " ms)"
    )
    return max(delay, MIN_DELAY_S), warning


def _classify(setup: _Setup) -> tuple[list[ClassEntry], tuple[Alternative, ...], float]:
    """The top classes of the group, their alternatives entry and the top probability."""
    x = np.asarray(setup.x, dtype=np.float32)[None]
    logits = np.asarray(setup.network.logits(x)[0], dtype=float)
    ids = [c.id for c in setup.group.classes]
    probabilities = _softmax(logits[ids])
    order = [int(i) for i in np.argsort(-probabilities)[:TOP]]
    cost = np.asarray(setup.group.joint_cost, dtype=float)
    top = order[0]
    alternatives = tuple(
        Alternative(
            setup.group.classes[i].id,
            float(probabilities[i]),
            float(max(cost[top, i], cost[i, top])),
        )
        for i in order
    )
    return [setup.group.classes[i] for i in order], alternatives, float(probabilities[top])


def _warnings(
    setup: _Setup,
    measured: MeasuredCycle,
    fit: Fit,
    confidence: float,
    beta: tuple[float, float, float],
) -> list[str]:
    """The in-domain checks of the module docstring; each failure is one warning."""
    warnings: list[str] = []
    planned, flown, expected = beta
    low, high = _period_range(setup.box, setup.model, planned)
    if not low * (1 - PERIOD_MARGIN) <= measured.period_s <= high * (1 + PERIOD_MARGIN):
        warnings.append(
            f"the cycle's period {measured.period_s:.3g} s is outside the domain's"
            f" {low:.3g}-{high:.3g} s"
        )
    if confidence < MIN_CONFIDENCE:
        warnings.append(f"low confidence: the top class has probability {confidence:.2f}")
    if fit.error > MAX_FIT_ERROR:
        warnings.append(
            f"the cycle's shape fits the model poorly (error {fit.error:.3f} > {MAX_FIT_ERROR})"
        )
    if math.isfinite(flown) and math.isfinite(expected) and abs(flown - expected) > BETA_TOLERANCE:
        warnings.append(
            f"the test's measured beta {flown:.3f} is not what beta {planned:.3f} with the"
            f" planned guards gives ({expected:.3f} +- {BETA_TOLERANCE}): fly beta {planned:.3f}"
        )
    return warnings


def _on_logged_wave(
    model: Model,
    periodic: MeasuredCycle,
    logged: MeasuredCycle,
    fit: Fit,
    starts: list[Array],
    box: tuple[Array, Array],
    kind: str,
) -> tuple[Fit, MeasuredCycle, int]:
    """The best of ``fit`` (periodic response) and the fits to the logged wave.

    Two fits to the logged wave (:mod:`.wave_response`): with the switches where the
    log put them, and with them placed within their sample intervals (for a log slower
    than the controller). Each is tried only where the best parameters so far already
    answer it better, and starts from those and the classes. The placed switches are
    free parameters (one per switch that may move), so their fit must beat the others
    by what fitting the noise alone gains (Akaike's two per parameter: the squared
    error times ``1 + 2 S / N``, ``S`` switches, ``N`` samples).

    Returns the best fit, the cycle it was fitted to and the switches it placed.
    """
    modes = MODES[kind]
    best, cycle, placed_switches = fit, periodic, 0
    if fit_error(model, logged, best.parameters, modes) < best.error:
        on_wave = fit_cycle(model, logged, [best.parameters, *starts], box,
                            iterations=WAVE_ITERATIONS, modes=modes, prior=WAVE_PRIOR)  # fmt: skip
        if on_wave.error < best.error:
            best, cycle = on_wave, logged
    score = best.error**2
    for _ in range(PLACEMENTS):
        placed = with_placed_switches(model, logged, best.parameters, modes)
        if placed.wave is None or placed.samples is None:
            break
        free = int(np.count_nonzero(placed.wave.slack > 0))
        penalty = 1.0 + 2.0 * free / max(placed.samples[1].size, 1)
        if fit_error(model, placed, best.parameters, modes) ** 2 * penalty >= score:
            break
        on_placed = fit_cycle(
            model, placed, [best.parameters, *starts], box,
            iterations=WAVE_ITERATIONS, modes=modes, prior=WAVE_PRIOR,
        )  # fmt: skip
        if on_placed.error**2 * penalty >= score:
            break
        best, score, cycle, placed_switches = on_placed, on_placed.error**2 * penalty, placed, free
    return best, cycle, placed_switches


def _flown_tuning(
    name: str,
    process: InnerProcess | LateralProcess,
    controller: DigitalController,
    uncertainty: ModelSet | None,
    inner: LoopIdentification | None,
    inner_process: InnerProcess | None,
) -> tuple[Tuning, str | None]:
    """The tuning of the identified loop as the test's controller flies it, bounds included.

    On the point model (``tune``'s ``nominal``: the bounds over the test's models are
    reported; ``dnnmrft tune`` makes them hold). A lateral loop's inner loop flies at its
    own test's rate where it was identified now, else (from the workspace) as the
    continuous loop with its test's hold as delay. A controller too slow for the loop
    (under ten times its oscillation) leaves the continuous loop with the test's hold,
    and says so.
    """
    inner_set = None if inner is None else inner.uncertainty
    inner_controller = CONTINUOUS
    inner_model = inner_process
    if inner is not None:
        flown = inner.process if inner.test_rate_hz else inner.as_tested()
        inner_model = flown if isinstance(flown, InnerProcess) else None
        if inner.test_rate_hz:
            inner_controller = (
                inner.tuning.controller
                if inner.tuning.controller.sampled
                else (DigitalController(inner.test_rate_hz))
            )
    elif isinstance(inner_model, InnerProcess) and controller.rate_hz:
        inner_model = _with_hold(inner_model, 0.5 / controller.rate_hz)
    try:
        if isinstance(process, InnerProcess):
            return tune(
                name, process, controller=controller, uncertainty=uncertainty, nominal=True
            ), None
        return tune(
            name, process, inner=inner_model, controller=controller,
            inner_controller=inner_controller, uncertainty=uncertainty,
            inner_uncertainty=inner_set, nominal=True,
        ), None  # fmt: skip
    except SpecError as err:  # the controller cannot fly this loop: the effective loop
        if isinstance(process, InnerProcess):
            fallback = tune(name, _with_hold(process, controller.period_s / 2))
        else:
            tested = inner.as_tested() if inner is not None else inner_model
            fallback = tune(
                name, process, inner=tested if isinstance(tested, InnerProcess) else None
            )
        return fallback, f"tuned as the continuous loop with the test's hold: {err}"


def identify_segment(
    segment: MrftSegment,
    models: IdentificationModels,
    *,
    loop: str | None = None,
    inner: LoopIdentification | None = None,
    inner_process: InnerProcess | None = None,
    inner_class: int | None = None,
    log_rate_hz: float = 500.0,
    test_rate_hz: float | None = None,
    derivative: Derivative = "measured",
) -> LoopIdentification:
    """Identify one segment (module docstring).

    ``loop`` defaults to the segment's. A lateral loop needs its inner loop: ``inner``
    (identified now) or ``inner_process`` with ``inner_class`` (from the workspace; its
    test taken to be flown at ``test_rate_hz`` too). ``log_rate_hz`` is the log's rate
    (for the beta check); ``test_rate_hz`` the rate of the controller that flew the test
    (default: the log's).

    The test's own sampling is separated from the process: the switches of a log are
    placed at the middle of their sample intervals, half a controller period before the
    controller made them on average, so an inner loop's fitted delay is the process's plus
    ``1 / (2 test_rate_hz)`` (``test_hold_s``), which ``process`` leaves out (the tuning
    counts the hold of the controller it tunes for). A lateral loop's model carries the
    inner loop's hold, which takes that half period, so its fitted delay is the process's.
    """
    spec = loop_named(loop or segment.loop)
    rate = _test_rate(test_rate_hz, log_rate_hz)
    hold = 0.5 / rate if spec.kind == "inner" else 0.0
    cycle = segment.last_cycle
    if cycle is None:
        msg = f"the {spec.name} MRFT segment has no full steady cycle to identify"
        raise NothingUsableError(msg)
    features = cycle_features(cycle, segment.beta)
    measured = MeasuredCycle.from_features(features, beta=_pair_beta(segment))
    if segment.cycles.folded is not None:
        measured = measured.with_folded(segment.cycles.folded)
    setup = _setup(spec, features, models, inner, (inner_process, inner_class, 0.5 / rate))
    entries, alternatives, confidence = _classify(setup)
    starts = [_point(e.process) for e in entries]
    box = (np.asarray(setup.box.lows), np.asarray(setup.box.highs))
    fit = fit_cycle(
        setup.model, measured, starts, box, grid=GRID[spec.kind], modes=MODES[spec.kind]
    )
    folded = segment.cycles.folded
    logged = measured.with_logged_wave(folded) if folded is not None else None
    fitted_to, placed = measured, 0
    if logged is not None:
        fit, fitted_to, placed = _on_logged_wave(
            setup.model, measured, logged, fit, [fit.parameters, *starts], box, spec.kind
        )
    p = fit.parameters
    gain = recover_gain(setup.model, p, measured, segment.amplitude, segment.h)
    if not (math.isfinite(gain) and gain > 0):
        msg = f"the {spec.name} cycle could not be reproduced by any model of the domain"
        raise NothingUsableError(msg)
    process: InnerProcess | LateralProcess
    delay, low_delay = _process_delay(float(p[-1]), hold, rate, float(setup.box.lows[-1]))
    if spec.kind == "inner":
        process = InnerProcess(K=gain, T_prop=float(p[0]), T1=float(p[1]), tau=delay)
    else:
        process = LateralProcess(K=gain, T2=float(p[0]), tau=delay)
    planned = setup.group.beta
    expected = _expected_beta(setup.model, p, spec.name, spec.kind, planned, log_rate_hz)
    warnings = _warnings(setup, measured, fit, confidence, (planned, segment.beta, expected))
    if low_delay:
        warnings.append(low_delay)
    uncertainty, why = model_set(
        setup.model, fitted_to, p, MODES[spec.kind], placed, process, setup.box,
        timing_spread(log_rate_hz, rate),
    )  # fmt: skip
    tuning, why_not = _flown_tuning(
        spec.name, process, DigitalController(rate, derivative), uncertainty, inner, inner_process
    )
    if why_not:
        warnings.append(why_not)
    return LoopIdentification(
        loop=spec.name,
        process=process,
        class_id=entries[0].id,
        confidence=confidence,
        alternatives=alternatives,
        mrft=segment,
        in_domain=not warnings,
        uncertainty=uncertainty,
        tuning=tuning,
        refined=fit.refined,
        fit_error=fit.error,
        class_fit_error=fit.start_error,
        planned_beta=planned,
        expected_beta=expected,
        inner_loop=setup.inner_loop,
        inner_source=setup.source,
        warnings=(*warnings, why) if why else tuple(warnings),
        test_rate_hz=rate,
        test_hold_s=hold,
    )
