"""The held-out samples of ``dnnmrft evaluate``: drawn, flown, identified and scored.

:func:`draw_samples` draws each sample from its own generator;
:func:`~dnnmrft_cli.training.evaluation_run.evaluate_sample`
flies its tests, has them identified (by DNN-MRFT, through the ``Identifier`` it is
given) and read by the baseline, and scores both on the truth (the method:
:mod:`.evaluation`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from dnnmrft_cli.errors import DnnMrftError, SpecError
from dnnmrft_cli.identification.class_costs import unit_gain
from dnnmrft_cli.identification.domains import INNER_BOX, LATERAL_BOX, DomainName
from dnnmrft_cli.plant.cascade import LateralCascade
from dnnmrft_cli.plant.controller import PidGains
from dnnmrft_cli.plant.digital import CONTINUOUS, Derivative, DigitalController
from dnnmrft_cli.plant.models import InnerProcess, LateralProcess
from dnnmrft_cli.training.baseline import (
    INNER_RULE,
    FixedRule,
    baseline_tuning,
)
from dnnmrft_cli.training.evaluation import (
    GAIN_RANGE,
    INNER_CONFIRM,
    INNER_LOOP,
    LATERAL_CONFIRM,
    NORMALISING_BETA,
    RELAY_RANGE,
    Sample,
)
from dnnmrft_cli.training.evaluation_requests import (
    INNER_REQUESTS,
    RequestScore,
    margin_gap,
    relative_gap,
)
from dnnmrft_cli.training.evaluation_truth import (
    FlownLoop,
    is_robust,
    model_process,
    no_gains,
    score_request,
    tune_options,
)
from dnnmrft_cli.training.flights import (
    Conditions,
    as_flown,
    at_controller_rate,
    fly,
    outer_rates,
    random_conditions,
)

if TYPE_CHECKING:
    from dnnmrft_cli.identification.class_table import ClassTable
    from dnnmrft_cli.mrft.segments import MrftSegment
    from dnnmrft_cli.tuning.loop import Reference
    from dnnmrft_cli.tuning.margins import StabilityMargins
    from dnnmrft_cli.tuning.optimal import Constraints, LoopTuning, Structure
    from dnnmrft_cli.tuning.results import Tuning

__all__ = [
    "Floor",
    "Identified",
    "Identifier",
    "SampleSpec",
    "Truth",
    "derivative_of",
    "draw_samples",
    "inner_sample",
    "magnitude_error",
    "margin_errors",
    "true_outer",
    "without_noise",
]


class Identified(Protocol):
    """What the evaluation reads of an identified loop (a ``LoopIdentification``)."""

    @property
    def process(self) -> InnerProcess | LateralProcess:
        """The identified process, its gain included."""
        ...

    @property
    def class_id(self) -> int:
        """The top class."""
        ...

    @property
    def tuning(self) -> Tuning:
        """``dnnmrft tune`` on the identified process (gains and predicted margins)."""
        ...

    @property
    def in_domain(self) -> bool:
        """No in-domain check failed."""
        ...


#: ``(segment, loop, inner identification or None, log rate [Hz], rate of the controller
#: that flew the test [Hz]) -> identified loop``.
Identifier = Callable[["MrftSegment", str, Identified | None, float, float], Identified]


#: ``(sample, its inner test, the identification, the gains) -> the test's own |dGM|/GM
#: floor`` (the spread of the gain margin of the gains over the models the test cannot
#: reject around the truth; ``benchmarks/identifiability.py``'s ``gm_floor``). A
#: module-level function, so that worker processes can take it.
Floor = Callable[["SampleSpec", "MrftSegment", Identified, PidGains], float]


@dataclass(frozen=True)
class SampleSpec:
    """One drawn sample: the true processes and the tests' conditions (module docstring)."""

    index: int
    inner: InnerProcess
    inner_conditions: Conditions
    inner_h: float
    inner_seed: int
    outer: LateralProcess | None = None
    outer_conditions: Conditions | None = None
    outer_h: float = 1.0
    outer_seed: int = 0
    #: ``c`` of the lateral process: its ``K`` is ``c K1`` (:func:`true_outer`).
    outer_gain: float = 1.0
    #: The controller the inner gains fly on: the inner test's rate, a derivative form.
    inner_controller: DigitalController = CONTINUOUS
    #: A lateral sample's outer controller: an integer division of the inner rate.
    outer_controller: DigitalController | None = None


@dataclass(frozen=True)
class Truth:
    """What a sample is scored on (:mod:`.evaluation_truth`).

    ``flown``: the true loop as the tuning's controller flies it; ``continuous``: the same
    process under the continuous PID (the paper's loop, ``J_nominal``); ``test_view``: the
    process as the MRFT test saw it (its hold in the delay), for the class and the
    ``|G|`` error; ``constraints``: the unconstrained problem of the loop (its
    phase-margin box) that ``J`` divides by.
    """

    flown: FlownLoop
    continuous: FlownLoop
    test_view: InnerProcess | LateralCascade
    constraints: Constraints

    def j(self, gains: PidGains, reference: str = "step") -> tuple[float, float]:
        """``J`` of ``gains`` on the loop as flown and on the continuous loop."""
        ref: Reference = "ramp" if reference == "ramp" else "step"
        return (
            self.flown.j(gains, "pd", ref, self.constraints),
            self.continuous.j(gains, "pd", ref, self.constraints),
        )


def magnitude_error(model: complex, true: complex) -> float:
    """``|model| / |true| - 1`` (absolute value) of two frequency-response values."""
    return abs(abs(model) / abs(true) - 1.0)


def margin_errors(predicted: StabilityMargins, actual: StabilityMargins) -> tuple[float, float]:
    """``(|dPM| deg, |dGM| / GM)`` of predicted margins against the true ones.

    A loop the prediction calls stable that is unstable has both errors ``inf``.
    """
    if predicted.stable != actual.stable:
        return math.inf, math.inf
    return (
        margin_gap(predicted.phase_margin_deg, actual.phase_margin_deg),
        relative_gap(predicted.gain_margin, actual.gain_margin),
    )


def _flight_gain(process: InnerProcess | LateralCascade, beta: float) -> float:
    """``|G(j W0)|`` of ``process`` at ``beta``: the gain :func:`.flights.fly` must fly."""
    unit = unit_gain(process, beta)
    if isinstance(process, LateralCascade) and isinstance(unit, LateralCascade):
        return float(process.outer.K) / float(unit.outer.K)
    assert isinstance(unit, InnerProcess)  # noqa: S101 - unit_gain keeps the kind
    assert isinstance(process, InnerProcess)  # noqa: S101
    return float(process.K) / float(unit.K)


def _fly_one(
    process: InnerProcess | LateralCascade, conditions: Conditions, h: float, seed: int, loop: str
) -> MrftSegment | None:
    gain = _flight_gain(process, conditions.beta)
    found = fly(process, conditions, seed, loop=loop, h=h, gain=gain)[0]
    return found if found is not None and found.last_cycle is not None else None


def _response(process: Any, omega: float) -> complex:  # noqa: ANN401 - any FrequencyResponse
    return complex(np.asarray(process.frequency_response(np.array([omega]))).reshape(-1)[0])


def _stable(process: InnerProcess, gains: PidGains) -> bool:
    from dnnmrft_cli.tuning.loop import GriddedLoop

    loop = GriddedLoop(process)
    kp, ki, kd = (np.array([v]) for v in (gains.kp, gains.ki, gains.kd))
    with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
        return bool(loop.is_stable(loop.loop_response(kp, ki, kd), ki)[0])


def _true_margins(process: InnerProcess | LateralCascade, gains: PidGains) -> StabilityMargins:
    """Margins of ``gains`` on ``process`` under the continuous PID (benchmarks use it)."""
    return FlownLoop(process).margins(gains)


@dataclass(frozen=True)
class _Scores:
    """DNN-MRFT's figures on one sample (``J = inf``: no gains)."""

    j: float = math.inf
    j_nominal: float = math.inf
    magnitude: float = math.nan
    class_correct: bool | None = None
    pm: float = math.nan
    gm: float = math.nan
    in_domain: bool = False
    true_pm: float = math.nan


def _score_identified(
    truth: Truth,
    model: Any,  # noqa: ANN401 - the identified model as the test saw it
    tuning: Tuning | LoopTuning,
    identified: Identified,
    segment: MrftSegment,
    true_class: int,
) -> _Scores:
    """``tuning``'s figures on the true loop as flown (module docstring).

    ``model`` is the identified process (or cascade) as the test saw it, compared with
    the truth's test view for the ``|G|`` error.
    """
    j, j_nominal = truth.j(tuning.gains, tuning.reference)
    omega = 2 * math.pi / segment.period_s
    magnitude = magnitude_error(_response(model, omega), _response(truth.test_view, omega))
    actual = truth.flown.margins(tuning.gains)
    pm, gm = margin_errors(tuning.margins, actual)
    correct = identified.class_id == true_class
    return _Scores(j, j_nominal, magnitude, correct, pm, gm, identified.in_domain, _pm_of(actual))


def _pm_of(margins: StabilityMargins) -> float:
    """The true phase margin; ``-inf`` for an unstable loop."""
    return margins.phase_margin_deg if margins.stable else -math.inf


@dataclass(frozen=True)
class _Baseline:
    """The baseline's figures on one sample, its gains and its time."""

    j: float = math.inf
    j_nominal: float = math.inf
    magnitude: float = math.nan
    pm: float = math.nan
    gains: PidGains | None = None
    seconds: float = 0.0
    true_pm: float = math.nan


def _score_baseline(truth: Truth, segment: MrftSegment | None, rule: FixedRule) -> _Baseline:
    """The baseline on one segment; ``J = inf`` and no gains when its test gave none."""
    if segment is None:
        return _Baseline()
    start = time.perf_counter()
    try:
        base = baseline_tuning(segment, rule)
    except DnnMrftError:
        return _Baseline(seconds=time.perf_counter() - start)
    seconds = time.perf_counter() - start
    j, j_nominal = truth.j(base.gains, "step")
    omega = 2 * math.pi / segment.period_s
    magnitude = abs(base.magnitude / abs(_response(truth.test_view, omega)) - 1.0)
    actual = truth.flown.margins(base.gains)
    pm = abs(base.nominal_phase_margin_deg - actual.phase_margin_deg) if actual.stable else math.inf
    return _Baseline(j, j_nominal, magnitude, pm, base.gains, seconds, _pm_of(actual))


# --------------------------------------------------------------------------- samples


def _unit_gain_of(process: InnerProcess | LateralCascade) -> float:
    """``K1``: the gain (outer gain of a cascade) giving ``|G(j W0)| = 1`` at beta -0.73."""
    unit = unit_gain(process, NORMALISING_BETA)
    if isinstance(unit, LateralCascade):
        return float(unit.outer.K)
    return float(unit.K)


def _log_uniform(rng: np.random.Generator, bounds: tuple[float, float]) -> float:
    return float(np.exp(rng.uniform(math.log(bounds[0]), math.log(bounds[1]))))


def true_outer(spec: SampleSpec) -> LateralProcess:
    """The true lateral process of a lateral sample: ``K = c K1``.

    ``K1`` gives ``|G(j W0)| = 1`` at beta -0.73 through the true inner process closed by
    its optimal PD (computed by the worker, not when drawing).
    """
    from dnnmrft_cli.tuning.results import tune

    if spec.outer is None:
        msg = "an inner sample has no lateral process"
        raise SpecError(msg)
    shape = replace(spec.outer, K=1.0)
    typical = LateralCascade(spec.inner, tune(INNER_LOOP, spec.inner).gains, shape)
    return replace(shape, K=spec.outer_gain * _unit_gain_of(typical))


def draw_samples(
    domain: DomainName, processes: int, seed: int, inner_beta: float
) -> list[SampleSpec]:
    """The held-out samples (module docstring)."""
    specs = []
    for index in range(processes):
        rng = np.random.default_rng([seed, index])
        point = INNER_BOX.sample(rng, 1)[0]
        shape = INNER_BOX.inner_processes(point)[0]
        inner = replace(shape, K=_log_uniform(rng, GAIN_RANGE) * _unit_gain_of(shape))
        conditions = random_conditions(rng, inner_beta, INNER_CONFIRM)
        h = _log_uniform(rng, RELAY_RANGE)
        flight_seed = int(rng.integers(2**31))
        rate = conditions.controller_hz
        if domain == "inner":
            inner_controller = DigitalController(rate, derivative_of(index))
            specs.append(
                SampleSpec(
                    index, inner, conditions, h, flight_seed, inner_controller=inner_controller
                )
            )
            continue
        outer = LATERAL_BOX.lateral_processes(LATERAL_BOX.sample(rng, 1)[0])[0]
        outer_gain = _log_uniform(rng, GAIN_RANGE)
        outer_conditions = random_conditions(rng, NORMALISING_BETA, LATERAL_CONFIRM)
        outer_h, outer_seed = _log_uniform(rng, RELAY_RANGE), int(rng.integers(2**31))
        # One vehicle: the lateral test flies the inner loop at the inner controller's rate.
        outer_conditions = at_controller_rate(rng, outer_conditions, rate)
        rates = outer_rates(rate)
        outer_controller = DigitalController(
            rates[int(rng.integers(len(rates)))], derivative_of(index)
        )
        specs.append(
            SampleSpec(
                index, inner, conditions, h, flight_seed, outer, outer_conditions,
                outer_h, outer_seed, outer_gain, DigitalController(rate), outer_controller,
            )
        )  # fmt: skip
    return specs


def derivative_of(index: int) -> Derivative:
    """The derivative form of sample ``index``: measured for even ones, a difference for odd.

    An inner sample's inner PD takes it; a lateral sample's outer PD takes it and its
    inner PD differentiates the measured rate (the gyro, as PX4 and ArduPilot do).
    """
    return "measured" if index % 2 == 0 else "difference"


def without_noise(spec: SampleSpec) -> SampleSpec:
    """The same sample flown without noise (its bias, rates and guards kept)."""
    quiet = replace(spec.inner_conditions, loop_noise=0.0, log_noise=0.0)
    outer = spec.outer_conditions
    if outer is not None:
        outer = replace(outer, loop_noise=0.0, log_noise=0.0)
    return replace(spec, inner_conditions=quiet, outer_conditions=outer)


def _identify(
    identifier: Identifier,
    segment: MrftSegment,
    loop: str,
    inner: Identified | None,
    conditions: Conditions,
) -> tuple[Identified | None, float, str]:
    start = time.perf_counter()
    try:
        found = identifier(segment, loop, inner, conditions.log_hz, conditions.controller_hz)
    except DnnMrftError as err:
        return None, time.perf_counter() - start, f"{loop}: {err}"
    return found, time.perf_counter() - start, ""


def _inner_truth(spec: SampleSpec) -> Truth:
    from dnnmrft_cli.tuning.cascade import INNER_CONSTRAINTS

    true = spec.inner
    return Truth(
        FlownLoop(true, spec.inner_controller),
        FlownLoop(true),
        as_flown(true, spec.inner_conditions.controller_hz),
        INNER_CONSTRAINTS,
    )


def _refused(
    requests: tuple[tuple[str, Any, float], ...], failure: str
) -> tuple[RequestScore, ...]:
    return tuple(no_gains(name, margin, value, failure) for name, margin, value in requests)


def _inner_requests(
    found: Identified, model: InnerProcess, truth: Truth, controller: DigitalController
) -> tuple[Tuning | None, tuple[RequestScore, ...]]:
    """The inner requests' scores, and the nominal tuning (``None``: no gains).

    The default tuning (over the identification's model set where it has one) and the
    ``--nominal`` one; without a set they are the same tuning.
    """
    from dnnmrft_cli.tuning.results import tune

    def tuned(options: dict[str, Any]) -> Tuning | str:
        try:
            return tune(INNER_LOOP, model, controller=controller, **options)
        except DnnMrftError as err:
            return f"{INNER_LOOP} tuning: {err}"

    default_options = tune_options(found)
    robust = is_robust(default_options)
    nominal = tuned(tune_options(found, nominal=True))
    default = tuned(default_options) if robust else nominal
    optimum: tuple[Structure, Reference, Constraints] = ("pd", "step", truth.constraints)
    scores = []
    for (name, margin, value), tuning, is_set in zip(
        INNER_REQUESTS, (default, nominal), (robust, False), strict=True
    ):
        if isinstance(tuning, str):
            scores.append(no_gains(name, margin, value, tuning))
        else:
            scores.append(
                score_request(name, margin, value, tuning, truth.flown, optimum, robust=is_set)
            )
    return (None if isinstance(nominal, str) else nominal), tuple(scores)


def inner_sample(
    spec: SampleSpec, identifier: Identifier, table: ClassTable, floor: Floor | None = None
) -> Sample:
    """One inner sample: its test flown, identified and read, its requests scored."""
    from dnnmrft_cli.identification.class_table import lowest_cost_class
    from dnnmrft_cli.tuning.cascade import INNER_CONSTRAINTS

    true = spec.inner
    conditions = spec.inner_conditions
    segment = _fly_one(true, conditions, spec.inner_h, spec.inner_seed, INNER_LOOP)
    if segment is None:
        return Sample(spec.index, read_back=False, failure="the test was not read back")
    truth = _inner_truth(spec)
    base_segment: MrftSegment | None = segment
    if conditions.beta != INNER_RULE.beta:
        base_conditions = replace(conditions, beta=INNER_RULE.beta)
        base_segment = _fly_one(true, base_conditions, spec.inner_h, spec.inner_seed, INNER_LOOP)
    base = _score_baseline(truth, base_segment, INNER_RULE)
    found, seconds, failure = _identify(identifier, segment, INNER_LOOP, None, conditions)
    if found is None:
        return _sample(spec.index, None, base, seconds, failure, _refused(INNER_REQUESTS, failure))
    model = model_process(found, conditions.controller_hz)
    nominal, requests = _inner_requests(found, model, truth, spec.inner_controller)
    if nominal is None:
        return _sample(spec.index, None, base, seconds, requests[0].failure, requests)
    true_class = lowest_cost_class(truth.test_view, table.groups[0], INNER_CONSTRAINTS)
    view = as_flown(model, conditions.controller_hz)
    scores = _score_identified(truth, view, nominal, found, segment, true_class)
    if floor is not None:
        value = floor(spec, segment, found, nominal.gains)
        requests = tuple(
            replace(r, floor_gm=value) if r.name == INNER_REQUESTS[1][0] else r for r in requests
        )
    return _sample(spec.index, scores, base, seconds, "", requests)


def _sample(
    index: int,
    scores: _Scores | None,
    base: _Baseline,
    seconds: float,
    failure: str,
    requests: tuple[RequestScore, ...] = (),
) -> Sample:
    own = scores or _Scores()
    return Sample(
        index=index,
        read_back=True,
        identified=scores is not None,
        in_domain=own.in_domain,
        j=own.j,
        j_baseline=base.j,
        j_nominal=own.j_nominal,
        j_baseline_nominal=base.j_nominal,
        magnitude_error=own.magnitude,
        magnitude_error_baseline=base.magnitude,
        class_correct=own.class_correct,
        phase_margin_error_deg=own.pm,
        gain_margin_error=own.gm,
        phase_margin_error_baseline_deg=base.pm,
        phase_margin_deg=own.true_pm,
        phase_margin_baseline_deg=base.true_pm,
        identify_s=seconds,
        baseline_s=base.seconds,
        failure=failure,
        requests=requests,
    )
