"""What DNN-MRFT identification achieves on held-out processes, beside the baseline.

``dnnmrft evaluate`` and ``benchmarks/identification.py`` (issue "What it must show").

Samples: ``processes`` random processes, log-uniform over the domain's box (not class
points), each with a random gain ``K = c K1`` (``K1`` gives ``|G(j W0)| = 1`` at beta
-0.73, ``c`` log-uniform over :data:`GAIN_RANGE`), a random relay amplitude ``h``
(:data:`RELAY_RANGE`) and random conditions (rates, guards, relay bias, noise:
:func:`.flights.random_conditions`). Each sample draws from its own generator
``default_rng([seed, index])``: the figures do not depend on the workers. The training
data come from seed 0; the default :data:`EVALUATION_SEED` is another.

Inner loop (flown as roll): one simulated MRFT test at the inner table's beta, read back
by the segment finder; DNN-MRFT identifies it (:func:`.identify.identify_segment`), the
baseline (:mod:`.baseline`) reads it by the describing function. Then, for each:

* joint cost ``J`` = ISE of its gains on the TRUE loop as flown / ISE of
  ``dnnmrft tune``'s optimum for it (gains in true units, so a gain error counts); gains
  that destabilise the true loop, or no gains at all (identification refused), count as
  ``J = inf``. The loop as flown is the true process with the hold of the controller
  that flew the test (:func:`.flights.as_flown`: half a controller period of delay),
  the loop the gains meet when that controller flies them; ``J_nominal`` is the same
  against the process without the hold (reported beside, no target);
* ``|G(j W0)|`` error: ``|G_model(j Wm)| / |G_true(j Wm)| - 1`` at the measured test
  frequency ``Wm = 2 pi / T0`` (the baseline's ``G_model`` is the describing function's
  ``pi a0 / (4 h)``);
* class accuracy: the identified class is the lowest-cost class of the true process
  (:func:`.dataset.class_costs`, as the training labels);
* margins: those predicted (``dnnmrft tune`` on the identified model) against those the
  same gains have on the true loop as flown (:func:`~dnnmrft_cli.tuning.margins.stability_margins`):
  ``|dPM|`` [deg] and ``|dGM| / GM``. The baseline predicts only the rule's nominal
  phase margin.

Lateral loop (flown as y, through roll), on cascades with IDENTIFIED inner loops: each
sample draws a true inner and a true lateral process; the inner test is flown and
identified; the lateral test is flown on the true inner process closed by the PD tuned
from that identification (what a user flies) at the beta of the identified inner
class's group, and identified with that inner identification. ``J`` is the ISE of the
outer gains on that true cascade (the true processes, the inner loop closed by the gains
flown) over the ISE of ``dnnmrft tune``'s optimal outer PD for the same true cascade;
the ``|G|`` error, class (the lowest-cost class of the identified inner class's group
on that cascade) and margins are those of the outer loop. The baseline does the same
with its own inner gains and its lateral rule, at that rule's beta. (Against the
optimum of both loops tuned on the truth, the ratio also carries the inner loop's error
and falls below 1 wherever the flown inner gains leave the inner phase-margin box, a
faster inner loop than ``dnnmrft tune`` allows: that is why it is not the figure.)

Percentiles are order statistics (the smallest value with at least the fraction ``q`` of
the samples at or below it), so infinite values stay infinite; samples whose (inner)
test the segment finder cannot read back are left out of every figure and counted.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol, cast

import numpy as np
from numpy.typing import NDArray

from dnnmrft_cli.errors import DnnMrftError, ResourceLimitError, SpecError
from dnnmrft_cli.identification.baseline import (
    INNER_RULE,
    LATERAL_RULE,
    FixedRule,
    baseline_tuning,
)
from dnnmrft_cli.identification.domains import INNER_BOX, LATERAL_BOX, DomainName
from dnnmrft_cli.identification.flights import (
    Conditions,
    as_flown,
    fly,
    random_conditions,
    unit_gain,
)
from dnnmrft_cli.loops import MRFT_BETA
from dnnmrft_cli.plant.cascade import LateralCascade
from dnnmrft_cli.plant.controller import PidGains
from dnnmrft_cli.plant.models import InnerProcess, LateralProcess
from dnnmrft_cli.serialise import Result
from dnnmrft_cli.tuning.results import INNER_PM_FLOOR_DEG, LATERAL_PM_FLOOR_DEG

if TYPE_CHECKING:
    from dnnmrft_cli.identification.class_table import ClassTable
    from dnnmrft_cli.identification.identify import IdentificationModels
    from dnnmrft_cli.mrft.segments import MrftSegment
    from dnnmrft_cli.tuning.loop import Reference
    from dnnmrft_cli.tuning.margins import StabilityMargins
    from dnnmrft_cli.tuning.results import Tuning

__all__ = [
    "EVALUATION_SEED",
    "GAIN_RANGE",
    "MAX_PROCESSES",
    "MAX_SEED",
    "RELAY_RANGE",
    "SCHEMA",
    "SECONDS_PER_SAMPLE",
    "TARGETS",
    "Check",
    "Evaluation",
    "Figures",
    "Sample",
    "SampleSpec",
    "Targets",
    "card_block",
    "check_card_output",
    "check_request",
    "draw_samples",
    "estimated_seconds",
    "evaluate",
    "evaluate_sample",
    "figures",
    "figures_by_log_rate",
    "format_duration",
    "format_value",
    "magnitude_error",
    "margin_errors",
    "merged_card_section",
    "relative_ise",
    "true_outer",
    "write_card_evaluation",
]

SCHEMA = "dnnmrft.evaluate/2"
#: ``/1`` wrote an infinite ``J`` (no gains, an unstable loop) as ``null`` (read as NaN).
_READS = ("dnnmrft.evaluate/1",)
Array = NDArray[np.float64]
Progress = Callable[[int, int], None]
#: Most processes one evaluation may take (bounded time).
MAX_PROCESSES = 5000
#: Default seed of the held-out samples (training draws from seed 0).
EVALUATION_SEED = 9
#: Largest seed: the seeds are 32-bit words (numpy's ``SeedSequence`` takes any size).
MAX_SEED = 2**32 - 1
#: CPU seconds one sample takes a worker (fly, read back, identify, baseline, score), with
#: the shipped models on the 2-core AMD EPYC: ``/usr/bin/time python -m dnnmrft_cli
#: evaluate --loop inner --processes 30 --workers 1 --json`` took 21.6 s user+sys, and
#: ``--loop lateral --processes 8`` 27.2 s, ``--loop inner --processes 1`` 1.8 s (the
#: start: 1.1 s): (21.6 - 1.1) / 30 = 0.68 s inner, (27.2 - 1.1) / 8 = 3.3 s lateral (a
#: lateral sample flies and identifies an inner test first). docs/identification.md.
SECONDS_PER_SAMPLE: dict[str, float] = {"inner": 0.7, "lateral": 3.3}
#: Seconds of a run whatever its size (imports, the models read, each worker's start).
START_SECONDS = 5.0
#: Range of ``c = |G(j W0)|`` at beta -0.73 (log-uniform): the random gain.
GAIN_RANGE = (1e-2, 1e2)
#: Range of the relay amplitude ``h`` (log-uniform).
RELAY_RANGE = (1e-2, 10.0)
#: The beta the gain is normalised at (the seed's, :data:`~dnnmrft_cli.loops.MRFT_BETA`).
NORMALISING_BETA = MRFT_BETA
INNER_LOOP = "roll"
LATERAL_LOOP = "y"
INNER_CONFIRM = (5, 10)
LATERAL_CONFIRM = (10, 14)
_DOMAINS: tuple[DomainName, ...] = ("inner", "lateral")


@dataclass(frozen=True)
class Targets(Result):
    """The issue's targets for DNN-MRFT."""

    j_median: float = 1.02
    j_p95: float = 1.06
    magnitude_error_median: float = 0.03
    phase_margin_error_p95_deg: float = 2.0
    gain_margin_error_p95: float = 0.05


TARGETS = Targets()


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


#: ``(segment, loop, inner identification or None, log rate [Hz]) -> identified loop``.
Identifier = Callable[["MrftSegment", str, Identified | None, float], Identified]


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


@dataclass(frozen=True)
class Sample(Result):
    """The outcome of one sample for DNN-MRFT and for the baseline; ``nan`` where none."""

    index: int
    read_back: bool
    identified: bool = False
    in_domain: bool = False
    j: float = math.nan
    j_baseline: float = math.nan
    #: ``J`` against the process without the controller's hold (module docstring).
    j_nominal: float = math.nan
    j_baseline_nominal: float = math.nan
    magnitude_error: float = math.nan
    magnitude_error_baseline: float = math.nan
    class_correct: bool | None = None
    phase_margin_error_deg: float = math.nan
    gain_margin_error: float = math.nan
    phase_margin_error_baseline_deg: float = math.nan
    phase_margin_deg: float = math.nan
    phase_margin_baseline_deg: float = math.nan
    identify_s: float = 0.0
    baseline_s: float = 0.0
    failure: str = ""
    #: Log rate of the test scored (the lateral test's for a lateral sample) [Hz].
    log_hz: float = math.nan


@dataclass(frozen=True)
class Figures(Result):
    """One method's figures over the samples read back."""

    method: str
    samples: int
    refused: int
    unstable: int
    j_median: float
    j_p95: float
    j_worst: float
    j_nominal_median: float
    j_nominal_p95: float
    magnitude_error_median: float
    class_accuracy: float
    phase_margin_error_p95_deg: float
    gain_margin_error_p95: float
    phase_margin_error_median_deg: float
    gain_margin_error_median: float
    below_floor: float


@dataclass(frozen=True)
class Check(Result):
    """One figure against its target, beside the baseline's."""

    figure: str
    value: float
    target: float | None
    baseline: float
    passed: bool | None
    beats_baseline: bool | None


@dataclass(frozen=True)
class Evaluation(Result):
    """``dnnmrft.evaluate/2``: the figures of DNN-MRFT and the baseline on one domain."""

    SCHEMA = SCHEMA
    READS = _READS

    domain: DomainName
    processes: int
    seed: int
    models: str
    read_back: int
    dnnmrft: Figures
    baseline: Figures
    #: The same over the samples DNN-MRFT calls in domain (no warning).
    dnnmrft_in_domain: Figures
    baseline_in_domain: Figures
    targets: Targets
    in_domain_fraction: float
    identify_seconds: float
    baseline_seconds: float
    identify_median_s: float
    baseline_median_s: float
    seconds: float
    samples: tuple[Sample, ...] = field(default=(), repr=False, metadata={"json": False})
    #: The tests flown without noise (bias, rates and guards kept): a study of the
    #: method's own error, not the issue's figure.
    noise_free: bool = False

    @property
    def time_ratio(self) -> float:
        """Wall time of DNN-MRFT identification over the baseline's, summed over samples.

        The sums include each worker's first identification (its numba compilation).
        """
        if self.baseline_seconds <= 0:
            return math.inf
        return self.identify_seconds / self.baseline_seconds

    @property
    def median_time_ratio(self) -> float:
        """The same ratio of the median times per sample (compilation left out)."""
        if not self.baseline_median_s > 0:
            return math.inf
        return self.identify_median_s / self.baseline_median_s

    def checks(self) -> tuple[Check, ...]:
        """Every figure: DNN-MRFT, its target (if any), the baseline, PASS and beat."""
        d, b, t = self.dnnmrft, self.baseline, self.targets
        rows: list[tuple[str, float, float | None, float, bool]] = [
            ("joint cost J, median", d.j_median, t.j_median, b.j_median, True),
            ("joint cost J, 95th percentile", d.j_p95, t.j_p95, b.j_p95, True),
            ("joint cost J, worst", d.j_worst, None, b.j_worst, True),
            ("J nominal (no hold), median", d.j_nominal_median, None, b.j_nominal_median, True),
            ("J nominal (no hold), 95th percentile", d.j_nominal_p95, None, b.j_nominal_p95,
             True),
            ("|G(jW0)| error, median", d.magnitude_error_median, t.magnitude_error_median,
             b.magnitude_error_median, True),
            ("class accuracy", d.class_accuracy, None, b.class_accuracy, False),
            ("|dPM| deg, 95th percentile", d.phase_margin_error_p95_deg,
             t.phase_margin_error_p95_deg, b.phase_margin_error_p95_deg, True),
            ("|dGM|/GM, 95th percentile", d.gain_margin_error_p95, t.gain_margin_error_p95,
             b.gain_margin_error_p95, True),
            ("true PM below the floor, fraction", d.below_floor, None, b.below_floor, False),
        ]  # fmt: skip
        out = []
        for name, value, target, base, lower_better in rows:
            passed = None if target is None else bool(value <= target)
            beats = None
            if lower_better and not math.isnan(base) and not math.isnan(value):
                beats = bool(value < base or value == base == 0)
            out.append(Check(name, value, target, base, passed, beats))
        return tuple(out)


# --------------------------------------------------------------------------- scoring


@dataclass(frozen=True)
class Truth:
    """What a sample is scored on: the loop as flown and, for ``J_nominal``, without hold."""

    flown: InnerProcess | LateralCascade
    optimum_ise: float
    nominal: InnerProcess | LateralCascade
    nominal_optimum_ise: float

    def j(self, gains: PidGains, reference: str) -> tuple[float, float]:
        """``J`` of ``gains`` on the loop as flown and on the nominal process."""
        return (
            relative_ise(self.flown, gains, self.optimum_ise, reference),
            relative_ise(self.nominal, gains, self.nominal_optimum_ise, reference),
        )


def relative_ise(
    process: InnerProcess | LateralCascade, gains: PidGains, optimum_ise: float, reference: str
) -> float:
    """ISE of ``gains`` on ``process`` over ``optimum_ise``; ``inf`` if unstable."""
    from dnnmrft_cli.tuning.ise import gains_ise

    return gains_ise(process, gains, cast("Reference", reference)) / optimum_ise


def magnitude_error(model: complex, true: complex) -> float:
    """``|model| / |true| - 1`` (absolute value) of two frequency-response values."""
    return abs(abs(model) / abs(true) - 1.0)


def _relative_gap(predicted: float, actual: float) -> float:
    if math.isnan(predicted) or math.isnan(actual):
        return math.nan
    if math.isinf(predicted) or math.isinf(actual):
        return 0.0 if predicted == actual else math.inf
    return abs(predicted - actual) / abs(actual)


def _gap(predicted: float, actual: float) -> float:
    if math.isinf(predicted) and predicted == actual:
        return 0.0
    return abs(predicted - actual)


def margin_errors(predicted: StabilityMargins, actual: StabilityMargins) -> tuple[float, float]:
    """``(|dPM| deg, |dGM| / GM)`` of predicted margins against the true ones.

    A loop the prediction calls stable that is unstable has both errors ``inf``.
    """
    if predicted.stable != actual.stable:
        return math.inf, math.inf
    return (
        _gap(predicted.phase_margin_deg, actual.phase_margin_deg),
        _relative_gap(predicted.gain_margin, actual.gain_margin),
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
    from dnnmrft_cli.tuning.loop import GriddedLoop
    from dnnmrft_cli.tuning.margins import stability_margins

    with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
        return stability_margins(GriddedLoop(process), gains)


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
    model: Any,  # noqa: ANN401 - the identified model (InnerProcess or LateralCascade)
    identified: Identified,
    segment: MrftSegment,
    true_class: int,
) -> _Scores:
    """The identified loop's figures on the true loop as flown (module docstring)."""
    process = truth.flown
    tuning = identified.tuning
    j, j_nominal = truth.j(tuning.gains, tuning.reference)
    omega = 2 * math.pi / segment.period_s
    magnitude = magnitude_error(_response(model, omega), _response(process, omega))
    actual = _true_margins(process, tuning.gains)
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
    process = truth.flown
    j, j_nominal = truth.j(base.gains, "step")
    omega = 2 * math.pi / segment.period_s
    magnitude = abs(base.magnitude / abs(_response(process, omega)) - 1.0)
    actual = _true_margins(process, base.gains)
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
        if domain == "inner":
            specs.append(SampleSpec(index, inner, conditions, h, flight_seed))
            continue
        outer = LATERAL_BOX.lateral_processes(LATERAL_BOX.sample(rng, 1)[0])[0]
        outer_gain = _log_uniform(rng, GAIN_RANGE)
        outer_conditions = random_conditions(rng, NORMALISING_BETA, LATERAL_CONFIRM)
        specs.append(
            SampleSpec(
                index, inner, conditions, h, flight_seed, outer, outer_conditions,
                _log_uniform(rng, RELAY_RANGE), int(rng.integers(2**31)), outer_gain,
            )
        )  # fmt: skip
    return specs


def _without_noise(spec: SampleSpec) -> SampleSpec:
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
    log_hz: float,
) -> tuple[Identified | None, float, str]:
    start = time.perf_counter()
    try:
        found = identifier(segment, loop, inner, log_hz)
    except DnnMrftError as err:
        return None, time.perf_counter() - start, f"{loop}: {err}"
    return found, time.perf_counter() - start, ""


def _inner_sample(spec: SampleSpec, identifier: Identifier, table: ClassTable) -> Sample:
    from dnnmrft_cli.identification.class_table import lowest_cost_class
    from dnnmrft_cli.tuning.cascade import INNER_CONSTRAINTS
    from dnnmrft_cli.tuning.results import tune

    true = spec.inner
    conditions = spec.inner_conditions
    segment = _fly_one(true, conditions, spec.inner_h, spec.inner_seed, INNER_LOOP)
    if segment is None:
        return Sample(spec.index, read_back=False, failure="the test was not read back")
    flown = as_flown(true, conditions.controller_hz)
    truth = Truth(flown, tune(INNER_LOOP, flown).cost.ise, true, tune(INNER_LOOP, true).cost.ise)
    base_segment: MrftSegment | None = segment
    if conditions.beta != INNER_RULE.beta:
        base_conditions = replace(conditions, beta=INNER_RULE.beta)
        base_segment = _fly_one(true, base_conditions, spec.inner_h, spec.inner_seed, INNER_LOOP)
    base = _score_baseline(truth, base_segment, INNER_RULE)
    found, seconds, failure = _identify(identifier, segment, INNER_LOOP, None, conditions.log_hz)
    if found is None:
        return _sample(spec.index, None, base, seconds, failure)
    true_class = lowest_cost_class(flown, table.groups[0], INNER_CONSTRAINTS)
    scores = _score_identified(truth, found.process, found, segment, true_class)
    return _sample(spec.index, scores, base, seconds, "")


def _sample(
    index: int, scores: _Scores | None, base: _Baseline, seconds: float, failure: str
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
    )


@dataclass(frozen=True)
class _LateralTest:
    """The true cascade of one lateral sample and how its lateral test is flown."""

    spec: SampleSpec
    outer: LateralProcess
    conditions: Conditions

    def fly(self, gains: PidGains, beta: float) -> tuple[LateralCascade, MrftSegment | None]:
        """The true cascade closed by the inner ``gains``, and its test at ``beta``.

        No segment when the inner gains destabilise the true inner loop.
        """
        spec = self.spec
        cascade = LateralCascade(spec.inner, gains, self.outer)
        if not _stable(spec.inner, gains):
            return cascade, None
        flown = replace(self.conditions, beta=beta)
        return cascade, _fly_one(cascade, flown, spec.outer_h, spec.outer_seed, LATERAL_LOOP)


def _outer_optimum(cascade: LateralCascade) -> float:
    """ISE of ``dnnmrft tune``'s optimal outer PD (unit step) on ``cascade``."""
    from dnnmrft_cli.identification.joint_cost import OUTER_CONSTRAINTS
    from dnnmrft_cli.tuning.optimal import tune_loop

    return tune_loop(cascade, "pd", "step", OUTER_CONSTRAINTS).ise


def _outer_truth(test: _LateralTest, cascade: LateralCascade) -> Truth:
    """The true cascade as its lateral test flew it, and without the hold."""
    flown = as_flown(cascade, test.conditions.controller_hz)
    return Truth(flown, _outer_optimum(flown), cascade, _outer_optimum(cascade))


def _lateral_baseline(test: _LateralTest, segment: MrftSegment) -> _Baseline:
    """The baseline's inner gains close the inner loop it flies its lateral test on."""
    start = time.perf_counter()
    try:
        inner_gains = baseline_tuning(segment, INNER_RULE).gains
    except DnnMrftError:
        return _Baseline(seconds=time.perf_counter() - start)
    seconds = time.perf_counter() - start
    cascade, lateral_segment = test.fly(inner_gains, LATERAL_RULE.beta)
    if lateral_segment is None:
        return _Baseline(seconds=seconds)
    base = _score_baseline(_outer_truth(test, cascade), lateral_segment, LATERAL_RULE)
    return replace(base, seconds=base.seconds + seconds)


def _lateral_sample(spec: SampleSpec, identifier: Identifier, lateral_table: ClassTable) -> Sample:
    from dnnmrft_cli.identification.class_table import lowest_cost_class
    from dnnmrft_cli.identification.joint_cost import OUTER_CONSTRAINTS

    if spec.outer is None or spec.outer_conditions is None:
        msg = "a lateral sample needs its lateral process"
        raise SpecError(msg)
    test = _LateralTest(spec, true_outer(spec), spec.outer_conditions)
    conditions = spec.inner_conditions
    segment = _fly_one(spec.inner, conditions, spec.inner_h, spec.inner_seed, INNER_LOOP)
    if segment is None:
        return Sample(spec.index, read_back=False, failure="the inner test was not read back")
    base = _lateral_baseline(test, segment)
    found, seconds, failure = _identify(identifier, segment, INNER_LOOP, None, conditions.log_hz)
    if found is None:
        return _sample(spec.index, None, base, seconds, failure)
    group = lateral_table.group(found.class_id)
    flown_gains = found.tuning.gains
    cascade, lateral_segment = test.fly(flown_gains, group.beta)
    if lateral_segment is None:
        return _sample(spec.index, None, base, seconds, "the lateral test was not read back")
    lateral, more, failure = _identify(
        identifier, lateral_segment, LATERAL_LOOP, found, test.conditions.log_hz
    )
    seconds += more
    if lateral is None:
        return _sample(spec.index, None, base, seconds, failure)
    if not isinstance(found.process, InnerProcess) or not isinstance(
        lateral.process, LateralProcess
    ):
        msg = "the identified loops are not an inner and a lateral process"
        raise SpecError(msg)
    model = LateralCascade(found.process, flown_gains, lateral.process)
    truth = _outer_truth(test, cascade)
    true_class = lowest_cost_class(truth.flown, group, OUTER_CONSTRAINTS)
    scores = _score_identified(truth, model, lateral, lateral_segment, true_class)
    in_domain = found.in_domain and lateral.in_domain
    return _sample(spec.index, replace(scores, in_domain=in_domain), base, seconds, "")


# --------------------------------------------------------------------------- figures


def _order_statistic(values: Array, q: float) -> float:
    """The smallest value with at least the fraction ``q`` at or below it (nan ignored)."""
    v = np.sort(values[~np.isnan(values)])
    if v.size == 0:
        return math.nan
    return float(v[min(max(math.ceil(q * v.size) - 1, 0), v.size - 1)])


def figures(samples: tuple[Sample, ...], method: str, floor_deg: float) -> Figures:
    """One method's figures (``"dnnmrft"`` or ``"baseline"``) over the samples read back.

    ``below_floor`` is the fraction whose gains give the true loop a phase margin below
    the loop's floor ``floor_deg`` (the phase-margin box ``dnnmrft tune`` keeps): where
    ``J < 1``, that is why.
    """
    read = [s for s in samples if s.read_back]
    base = method == "baseline"

    def column(name: str) -> Array:
        return np.array([float(getattr(s, name)) for s in read], dtype=float)

    j = column("j_baseline" if base else "j")
    j_nominal = column("j_baseline_nominal" if base else "j_nominal")
    magnitude = column("magnitude_error_baseline" if base else "magnitude_error")
    pm = column("phase_margin_error_baseline_deg" if base else "phase_margin_error_deg")
    gm = np.full(len(read), np.nan) if base else column("gain_margin_error")
    classes = [s.class_correct for s in read if s.class_correct is not None]
    accuracy = math.nan if base or not classes else float(np.mean(classes))
    true_pm = column("phase_margin_baseline_deg" if base else "phase_margin_deg")
    refused = int(np.sum(np.isinf(j) & np.isnan(true_pm)))
    unstable = int(np.sum(np.isneginf(true_pm)))
    known = true_pm[~np.isnan(true_pm)]
    below = float(np.mean(known < floor_deg - 0.05)) if known.size else math.nan
    return Figures(
        method=method,
        samples=len(read),
        refused=refused,
        unstable=unstable,
        j_median=_order_statistic(j, 0.5),
        j_p95=_order_statistic(j, 0.95),
        j_worst=float(np.max(j)) if j.size else math.nan,
        j_nominal_median=_order_statistic(j_nominal, 0.5),
        j_nominal_p95=_order_statistic(j_nominal, 0.95),
        magnitude_error_median=_order_statistic(magnitude, 0.5),
        class_accuracy=accuracy,
        phase_margin_error_p95_deg=_order_statistic(pm, 0.95),
        gain_margin_error_p95=_order_statistic(gm, 0.95),
        phase_margin_error_median_deg=_order_statistic(pm, 0.5),
        gain_margin_error_median=_order_statistic(gm, 0.5),
        below_floor=below,
    )


def figures_by_log_rate(result: Evaluation, method: str) -> tuple[tuple[float, Figures], ...]:
    """One method's figures over the samples of each log rate, slowest log first."""
    floor = INNER_PM_FLOOR_DEG if result.domain == "inner" else LATERAL_PM_FLOOR_DEG
    rates = sorted({s.log_hz for s in result.samples if s.read_back and math.isfinite(s.log_hz)})
    return tuple(
        (rate, figures(tuple(s for s in result.samples if s.log_hz == rate), method, floor))
        for rate in rates
    )


# --------------------------------------------------------------------------- running

#: Models loaded in this process, by folder (each worker loads its own once).
_LOADED: dict[str, IdentificationModels] = {}


def _models(folder: str | None) -> IdentificationModels:
    from dnnmrft_cli.identification.identify import IdentificationModels

    key = folder or ""
    if key not in _LOADED:
        _LOADED[key] = IdentificationModels.load(None if folder is None else Path(folder))
    return _LOADED[key]


def _identifier(models: IdentificationModels) -> Identifier:
    from dnnmrft_cli.identification.identify import LoopIdentification, identify_segment

    def identify(
        segment: MrftSegment, loop: str, inner: Identified | None, log_hz: float
    ) -> Identified:
        known = cast("LoopIdentification | None", inner)
        return identify_segment(segment, models, loop=loop, inner=known, log_rate_hz=log_hz)

    return identify


def evaluate_sample(
    spec: SampleSpec, identifier: Identifier, tables: tuple[ClassTable, ClassTable]
) -> Sample:
    """One sample (module docstring) with ``identifier`` and the (inner, lateral) tables."""
    with np.errstate(over="ignore", divide="ignore", invalid="ignore", under="ignore"):
        if spec.outer is None or spec.outer_conditions is None:
            sample = _inner_sample(spec, identifier, tables[0])
            return replace(sample, log_hz=spec.inner_conditions.log_hz)
        sample = _lateral_sample(spec, identifier, tables[1])
        return replace(sample, log_hz=spec.outer_conditions.log_hz)


def _job(job: tuple[SampleSpec, str | None]) -> Sample:
    spec, folder = job
    models = _models(folder)
    return evaluate_sample(spec, _identifier(models), (models.inner_table, models.lateral_table))


def estimated_seconds(domain: str, processes: int, workers: int) -> float:
    """The wall time an evaluation of ``processes`` samples on ``workers`` should take [s].

    :data:`SECONDS_PER_SAMPLE` of the domain per sample, shared by the workers that have
    a core each (more workers than cores run no faster), plus :data:`START_SECONDS`.
    """
    parallel = max(1, min(workers, os.cpu_count() or 1))
    return START_SECONDS + processes * SECONDS_PER_SAMPLE[domain] / parallel


def format_duration(seconds: float) -> str:
    """``2.3 h``, ``18 min``, ``40 s``."""
    if seconds >= 5400:  # from 1.5 h on, in hours
        return f"{seconds / 3600:.1f} h"
    return f"{seconds / 60:.0f} min" if seconds >= 120 else f"{seconds:.0f} s"


def check_request(
    domain: str,
    processes: int,
    seed: int,
    workers: int,
    time_budget_s: float | None = None,
) -> None:
    """:class:`SpecError` (exit 2) for an evaluation :func:`evaluate` would refuse.

    Every bound is checked before any work; ``time_budget_s`` given, the run's
    :func:`estimated_seconds` must fit in it.
    """
    if domain not in _DOMAINS:
        msg = f"the evaluation domain is inner or lateral, not '{domain}'"
        raise SpecError(msg)
    if not 1 <= processes <= MAX_PROCESSES:
        msg = f"an evaluation takes 1 to {MAX_PROCESSES} processes, got {processes}"
        raise SpecError(msg)
    if not 0 <= seed <= MAX_SEED:
        msg = f"the seed of an evaluation is an integer in [0, 2^32 - 1], got {seed}"
        raise SpecError(msg)
    most = max(os.cpu_count() or 1, 2)
    if not 1 <= workers <= most:
        msg = f"an evaluation runs on 1 to {most} worker processes, got {workers}"
        raise SpecError(msg)
    if time_budget_s is None:
        return
    if not time_budget_s > 0:  # NaN too
        msg = f"the time budget must be a positive number of seconds, got {time_budget_s}"
        raise SpecError(msg)
    estimate = estimated_seconds(domain, processes, workers)
    if estimate > time_budget_s:
        msg = (
            f"an evaluation of {processes} {domain} processes on {workers} worker"
            f"{'s' if workers > 1 else ''} would take about {format_duration(estimate)}"
            f" ({SECONDS_PER_SAMPLE[domain]:g} s a sample and worker, measured), more than"
            f" the time budget of {format_duration(time_budget_s)}: take fewer processes,"
            " more workers, or a larger budget"
        )
        raise ResourceLimitError(msg)


def evaluate(
    domain: str = "inner",
    processes: int = 1000,
    seed: int = EVALUATION_SEED,
    models: Path | None = None,
    workers: int = 2,
    progress: Progress | None = None,
    *,
    noise_free: bool = False,
    time_budget_s: float | None = None,
) -> Evaluation:
    """DNN-MRFT and the baseline on ``processes`` held-out samples of ``domain`` (module docstring).

    ``models`` is a folder of models (default: the installed ones); ``workers`` worker
    processes fly and identify the samples; ``progress(done, total)`` after each.
    ``noise_free`` flies the same samples without their noise (a study of the method's
    own error). ``time_budget_s`` given, a run estimated to take longer
    (:func:`estimated_seconds`) is refused before any work (:class:`ResourceLimitError`).
    """
    check_request(domain, processes, seed, workers, time_budget_s)
    begin = time.perf_counter()
    folder = None if models is None else str(models)
    loaded = _models(folder)  # every file checked before any work
    beta = float(loaded.inner_table.beta or NORMALISING_BETA)
    name: DomainName = "inner" if domain == "inner" else "lateral"
    specs = draw_samples(name, processes, seed, beta)
    if noise_free:
        specs = [_without_noise(spec) for spec in specs]
    jobs = [(spec, folder) for spec in specs]
    results: list[Sample] = []
    if workers == 1:
        for job in jobs:
            results.append(_job(job))
            if progress is not None:
                progress(len(results), len(jobs))
    else:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            for sample in pool.map(_job, jobs):
                results.append(sample)
                if progress is not None:
                    progress(len(results), len(jobs))
    samples = tuple(results)
    read = [s for s in samples if s.read_back]
    floor = INNER_PM_FLOOR_DEG if name == "inner" else LATERAL_PM_FLOOR_DEG
    in_domain = tuple(s for s in read if s.in_domain)
    return Evaluation(
        domain=name,
        processes=processes,
        seed=seed,
        models=folder or "installed",
        read_back=len(read),
        dnnmrft=figures(samples, "dnnmrft", floor),
        baseline=figures(samples, "baseline", floor),
        dnnmrft_in_domain=figures(in_domain, "dnnmrft", floor),
        baseline_in_domain=figures(in_domain, "baseline", floor),
        targets=TARGETS,
        in_domain_fraction=float(np.mean([s.in_domain for s in read])) if read else math.nan,
        identify_seconds=float(sum(s.identify_s for s in read)),
        baseline_seconds=float(sum(s.baseline_s for s in read)),
        identify_median_s=_order_statistic(np.array([s.identify_s for s in read]), 0.5),
        baseline_median_s=_order_statistic(np.array([s.baseline_s for s in read]), 0.5),
        seconds=time.perf_counter() - begin,
        samples=samples,
        noise_free=noise_free,
    )


# --------------------------------------------------------------------------- model card


def format_value(value: float | None) -> str:
    """A figure for a table: ``n/a`` for none, ``inf`` kept, 4 significant digits."""
    if value is None or math.isnan(value):
        return "n/a"
    return f"{value:.4g}"


def card_block(result: Evaluation, command: str) -> str:
    """The model card's markdown block of one domain's evaluation."""
    lines = [
        f"### {result.domain}",
        "",
        (
            f"`{command}`: {result.read_back} of {result.processes} held-out random processes"
            f" read back (seed {result.seed}); J = inf where a method gave no gains (DNN-MRFT"
            f" {result.dnnmrft.refused}, baseline {result.baseline.refused}) or gains that"
            f" destabilise the true loop (DNN-MRFT {result.dnnmrft.unstable}, baseline"
            f" {result.baseline.unstable}); DNN-MRFT in domain"
            f" {format_value(result.in_domain_fraction)}"
            f" (in-domain samples: J median {format_value(result.dnnmrft_in_domain.j_median)},"
            f" 95th {format_value(result.dnnmrft_in_domain.j_p95)}; baseline on them"
            f" {format_value(result.baseline_in_domain.j_median)},"
            f" {format_value(result.baseline_in_domain.j_p95)});"
            f" identification / baseline wall time {result.median_time_ratio:.3g}"
            " (medians per sample)."
        ),
        "",
        "| figure | DNN-MRFT | baseline | target |",
        "|---|---|---|---|",
    ]
    for check in result.checks():
        target = "" if check.target is None else f"<= {check.target:g}"
        verdict = "" if check.passed is None else (" PASS" if check.passed else " FAIL")
        lines.append(
            f"| {check.figure} | {format_value(check.value)} | {format_value(check.baseline)}"
            f" | {target}{verdict} |"
        )
    return "\n".join(lines)


def merged_card_section(existing: str, block: str, domain: str) -> str:
    """The card's evaluation section with ``block`` in place of ``domain``'s (others kept)."""
    blocks: dict[str, str] = {}
    for part in existing.split("### ")[1:]:
        name = part.split("\n", 1)[0].strip()
        if name in _DOMAINS:
            blocks[name] = "### " + part.strip()
    blocks[domain] = block.strip()
    return "\n\n".join(blocks[d] for d in _DOMAINS if d in blocks)


def check_card_output(folder: Path) -> None:
    """:class:`SpecError` (exit 2) where the card and manifest of ``folder`` cannot be replaced.

    Asked before an evaluation whose figures go into the card, so that a folder that
    cannot take them is refused before the work.
    """
    from dnnmrft_cli.identification.model_card import CARD
    from dnnmrft_cli.identification.model_files import MANIFEST
    from dnnmrft_cli.identification.model_output import check_output

    check_output(folder, "models folder", (CARD, MANIFEST), must_exist=True)


def write_card_evaluation(folder: Path, result: Evaluation, command: str) -> None:
    """Put ``result`` in the card of ``folder`` (other domain's block kept), then the manifest.

    The new card and manifest are staged and renamed into place, the manifest last
    (:mod:`.model_output`): an interrupted write leaves both as they were.
    """
    from dnnmrft_cli.errors import ModelFileError
    from dnnmrft_cli.identification.model_card import (
        CARD,
        EVALUATION_END,
        EVALUATION_START,
        with_evaluation,
    )
    from dnnmrft_cli.identification.model_output import install, staged_models
    from dnnmrft_cli.identification.network import read_model_file

    check_card_output(folder)
    path = folder / CARD
    try:
        card = read_model_file(path).decode("utf-8")
    except UnicodeDecodeError as err:
        msg = f"the model card {path} is not UTF-8 text"
        raise ModelFileError(msg) from err
    if EVALUATION_START not in card or EVALUATION_END not in card:
        msg = f"the model card {path} has no evaluation section"
        raise ModelFileError(msg)
    existing = card.partition(EVALUATION_START)[2].partition(EVALUATION_END)[0]
    section = merged_card_section(existing, card_block(result, command), result.domain)
    try:
        with staged_models(folder) as staging:
            (staging / CARD).write_text(with_evaluation(card, section), encoding="utf-8")
            install(staging, folder)
    except OSError as err:
        msg = f"cannot write the model card {path}: {err.strerror or err}"
        raise SpecError(msg) from err
