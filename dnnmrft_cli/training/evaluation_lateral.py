"""The lateral samples of ``dnnmrft evaluate``: two tests, two identifications, the cascade.

Per sample (:mod:`.evaluation`): the inner test is flown and identified; the inner loop
is tuned for the inner controller and those gains fly the lateral test (the inner loop
at the inner rate); the lateral loop is identified through them and tuned, as
``dnnmrft tune --loop y`` would, for both controllers; every tuning is scored on the
true cascade as both controllers fly it (the inner loop closed by the flown gains,
lifted to the outer rate). :func:`~.evaluation_samples.evaluate_sample` calls
:func:`lateral_sample`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, is_dataclass, replace
from types import SimpleNamespace
from typing import TYPE_CHECKING, cast

from dnnmrft_cli.errors import DnnMrftError, SpecError
from dnnmrft_cli.plant.cascade import LateralCascade
from dnnmrft_cli.plant.digital import CONTINUOUS
from dnnmrft_cli.plant.models import InnerProcess, LateralProcess
from dnnmrft_cli.training.baseline import INNER_RULE, LATERAL_RULE, baseline_tuning
from dnnmrft_cli.training.evaluation import INNER_LOOP, LATERAL_LOOP, Sample
from dnnmrft_cli.training.evaluation_requests import LATERAL_GM, LATERAL_REQUESTS, RequestScore
from dnnmrft_cli.training.evaluation_samples import (
    Identified,
    Identifier,
    SampleSpec,
    Truth,
    _Baseline,
    _fly_one,
    _identify,
    _refused,
    _sample,
    _score_baseline,
    _score_identified,
    _Scores,
    _stable,
    true_outer,
)
from dnnmrft_cli.training.evaluation_truth import (
    FlownLoop,
    cascade_truth,
    is_robust,
    model_process,
    no_gains,
    score_request,
    tune_options,
)
from dnnmrft_cli.training.flights import Conditions, as_flown

if TYPE_CHECKING:
    from dnnmrft_cli.identification.class_table import ClassTable
    from dnnmrft_cli.mrft.segments import MrftSegment
    from dnnmrft_cli.plant.controller import PidGains
    from dnnmrft_cli.tuning.loop import Reference
    from dnnmrft_cli.tuning.optimal import Constraints, LoopTuning, Structure
    from dnnmrft_cli.tuning.results import Tuning

__all__ = ["lateral_sample"]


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

    def truth(self, cascade: LateralCascade) -> Truth:
        """The true cascade as the sample's two controllers fly it, and continuous."""
        from dnnmrft_cli.identification.class_costs import OUTER_CONSTRAINTS

        spec = self.spec
        outer_controller = spec.outer_controller or CONTINUOUS
        return Truth(
            cascade_truth(
                cascade.inner, cascade.inner_gains, cascade.outer, spec.inner_controller,
                outer_controller,
            ),
            FlownLoop(cascade),
            as_flown(cascade, self.conditions.controller_hz),
            OUTER_CONSTRAINTS,
        )  # fmt: skip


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
    base = _score_baseline(test.truth(cascade), lateral_segment, LATERAL_RULE)
    return replace(base, seconds=base.seconds + seconds)


def _flying(found: Identified, tuning: Tuning) -> Identified:
    """``found`` with the tuning the user flew (the inner gains of the lateral test)."""
    if is_dataclass(found) and not isinstance(found, type):
        return cast("Identified", replace(found, tuning=tuning))
    return cast("Identified", SimpleNamespace(**{**vars(found), "tuning": tuning}))


@dataclass(frozen=True)
class _LateralModel:
    """The identified cascade: both processes, the flown inner gains, both identifications."""

    inner: InnerProcess
    outer: LateralProcess
    inner_found: Identified
    outer_found: Identified
    spec: SampleSpec

    def tune(self, structure: str, gm: float | None) -> Tuning:
        """``dnnmrft tune --loop y`` of the model for the sample's controllers."""
        from dnnmrft_cli.tuning.results import tune

        return tune(
            LATERAL_LOOP, self.outer, inner=self.inner, structure=structure, gm=gm,
            controller=self.spec.outer_controller or CONTINUOUS,
            inner_controller=self.spec.inner_controller,
            **tune_options(self.outer_found, self.inner_found),
        )  # fmt: skip

    def nominal_pd(self, inner_gains: PidGains) -> LoopTuning:
        """The optimal outer PD on the point model, the inner loop closed by ``inner_gains``.

        What ``tune --loop y --nominal`` gives the outer loop without the bounds (the
        figures beside the baseline's; its inner PD is the one the test flew).
        """
        from dnnmrft_cli.identification.class_costs import OUTER_CONSTRAINTS
        from dnnmrft_cli.tuning.optimal import tune_loop

        cascade = LateralCascade(self.inner, inner_gains, self.outer, self.spec.inner_controller)
        controller = self.spec.outer_controller or CONTINUOUS
        return tune_loop(cascade, "pd", "step", OUTER_CONSTRAINTS, controller=controller)


def _lateral_requests(model: _LateralModel, truth: Truth) -> tuple[RequestScore, ...]:
    """``--gm 1.5`` with pd-pd (step) and pd-pid (ramp), each scored on the truth."""
    robust = is_robust(tune_options(model.outer_found, model.inner_found))
    constraints = replace(truth.constraints, min_gain_margin=LATERAL_GM)
    scores = []
    for (name, margin, value), structure in zip(LATERAL_REQUESTS, ("pd-pd", "pd-pid"), strict=True):
        try:
            tuning = model.tune(structure, value)
        except DnnMrftError as err:
            scores.append(no_gains(name, margin, value, f"{LATERAL_LOOP} tuning: {err}"))
            continue
        optimum: tuple[Structure, Reference, Constraints] = (
            ("pd", "step", constraints) if structure == "pd-pd" else ("pid", "ramp", constraints)
        )
        scores.append(
            score_request(name, margin, value, tuning, truth.flown, optimum, robust=robust)
        )
    return tuple(scores)


@dataclass(frozen=True)
class _Lateral:
    """The lateral part of a sample: scores, requests, the lateral identification's time.

    ``scores`` is ``None`` where the sample got no gains (``failure`` says why).
    """

    scores: _Scores | None
    failure: str = ""
    requests: tuple[RequestScore, ...] = ()
    seconds: float = 0.0


def _no_gains(why: str, seconds: float = 0.0) -> _Lateral:
    return _Lateral(None, why, _refused(LATERAL_REQUESTS, why), seconds)


def _lateral_identified(
    test: _LateralTest, found: Identified, identifier: Identifier, lateral_table: ClassTable
) -> _Lateral:
    """The lateral part of a sample whose inner loop was identified (module docstring)."""
    from dnnmrft_cli.identification.class_costs import OUTER_CONSTRAINTS
    from dnnmrft_cli.identification.class_table import lowest_cost_class
    from dnnmrft_cli.tuning.results import tune

    spec = test.spec
    rate = spec.inner_conditions.controller_hz
    inner_model = model_process(found, rate)
    try:
        inner_tuning = tune(
            INNER_LOOP, inner_model, controller=spec.inner_controller, **tune_options(found)
        )
    except DnnMrftError as err:
        return _no_gains(f"{INNER_LOOP} tuning: {err}")
    group = lateral_table.group(found.class_id)
    flown_gains = inner_tuning.gains
    cascade, lateral_segment = test.fly(flown_gains, group.beta)
    if lateral_segment is None:
        return _no_gains("the lateral test was not read back")
    lateral, seconds, failure = _identify(
        identifier, lateral_segment, LATERAL_LOOP, _flying(found, inner_tuning), test.conditions
    )
    if lateral is None:
        return _no_gains(failure, seconds)
    if not isinstance(lateral.process, LateralProcess):
        msg = "the identified lateral loop is not a lateral process"
        raise SpecError(msg)
    model = _LateralModel(inner_model, lateral.process, found, lateral, spec)
    truth = test.truth(cascade)
    requests = _lateral_requests(model, truth)
    try:
        tuning = model.nominal_pd(flown_gains)
    except DnnMrftError as err:
        return _Lateral(None, f"{LATERAL_LOOP} tuning: {err}", requests, seconds)
    view = LateralCascade(as_flown(inner_model, rate), flown_gains, model.outer)
    true_class = lowest_cost_class(truth.test_view, group, OUTER_CONSTRAINTS)
    scores = _score_identified(truth, view, tuning, lateral, lateral_segment, true_class)
    scores = replace(scores, in_domain=found.in_domain and lateral.in_domain)
    return _Lateral(scores, "", requests, seconds)


def lateral_sample(spec: SampleSpec, identifier: Identifier, lateral_table: ClassTable) -> Sample:
    """One lateral sample (:mod:`.evaluation`): both tests flown, identified and scored."""
    if spec.outer is None or spec.outer_conditions is None:
        msg = "a lateral sample needs its lateral process"
        raise SpecError(msg)
    test = _LateralTest(spec, true_outer(spec), spec.outer_conditions)
    conditions = spec.inner_conditions
    segment = _fly_one(spec.inner, conditions, spec.inner_h, spec.inner_seed, INNER_LOOP)
    if segment is None:
        return Sample(spec.index, read_back=False, failure="the inner test was not read back")
    base = _lateral_baseline(test, segment)
    found, seconds, failure = _identify(identifier, segment, INNER_LOOP, None, conditions)
    if found is None:
        outcome = _no_gains(failure)
    else:
        outcome = _lateral_identified(test, found, identifier, lateral_table)
    return _sample(
        spec.index, outcome.scores, base, seconds + outcome.seconds, outcome.failure,
        outcome.requests,
    )  # fmt: skip
