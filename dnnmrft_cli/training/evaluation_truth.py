"""The truth an evaluation scores on, and the tunings it asks for.

The truth (:class:`FlownLoop`) is the TRUE process flown by the controller the tuning
was made for: its rate, its zero-order hold and its derivative form
(:class:`~dnnmrft_cli.plant.digital.DigitalController`), the margins, ISE and optimum of
the sampled loop computed exactly (:mod:`dnnmrft_cli.tuning.loop`); a lateral cascade
carries the inner controller and is lifted to the outer rate
(:mod:`dnnmrft_cli.plant.sampled_cascade`). The continuous loop (the paper's) is the
same with :data:`~dnnmrft_cli.plant.digital.CONTINUOUS`.

The tunings are those ``dnnmrft tune`` makes of the identified model for that
controller. Two parts of the identification plug in here when it has them:

* the model without the test's own hold: an identification that separates it
  (``test_hold_s``, given the test's rate) gives the process without it; one that does
  not keeps the test's hold in its delay (``process + 1/(2 f)``,
  :func:`~dnnmrft_cli.training.flights.as_flown`), and :func:`model_process` takes that
  half sample off, so that a digital controller's own hold is not counted twice;
* the set of models the test cannot reject (``uncertainty``): passed to ``tune`` when
  both have it (:func:`tune_options`), the tuning then robust and its bounds read by
  :func:`lower_bounds`.
"""

from __future__ import annotations

import functools
import inspect
import math
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any

from dnnmrft_cli.errors import DnnMrftError
from dnnmrft_cli.plant.cascade import LateralCascade
from dnnmrft_cli.plant.digital import CONTINUOUS, DigitalController
from dnnmrft_cli.plant.models import InnerProcess
from dnnmrft_cli.training.evaluation_requests import Margin, RequestScore

if TYPE_CHECKING:
    from dnnmrft_cli.plant.controller import PidGains
    from dnnmrft_cli.tuning.loop import GriddedLoop, Reference
    from dnnmrft_cli.tuning.margins import StabilityMargins
    from dnnmrft_cli.tuning.optimal import Constraints, Structure
    from dnnmrft_cli.tuning.results import Tuning

__all__ = [
    "FlownLoop",
    "cascade_truth",
    "is_robust",
    "lower_bounds",
    "model_process",
    "no_gains",
    "score_request",
    "tune_options",
]


@dataclass(frozen=True)
class FlownLoop:
    """``process`` flown by ``controller``: margins, ISE and constrained optima, exact.

    The gridded loop is built once; optima are kept per (structure, reference,
    constraints).
    """

    process: InnerProcess | LateralCascade
    controller: DigitalController = CONTINUOUS
    _optima: dict[tuple[str, str, str], float] = field(
        default_factory=dict, init=False, repr=False, compare=False
    )

    @functools.cached_property
    def loop(self) -> GriddedLoop:
        """The process on its grid under the controller."""
        from dnnmrft_cli.tuning.loop import GriddedLoop

        return GriddedLoop(self.process, controller=self.controller)

    def margins(self, gains: PidGains) -> StabilityMargins:
        """The true margins of ``gains``."""
        import numpy as np

        from dnnmrft_cli.tuning.margins import stability_margins

        with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
            return stability_margins(self.loop, gains)

    def ise(self, gains: PidGains, reference: Reference = "step") -> float:
        """ISE of ``gains`` for a unit ``reference`` (``inf`` if unstable)."""
        from dnnmrft_cli.tuning.ise import gains_ise

        return gains_ise(self.loop, gains, reference)

    def optimum_ise(
        self, structure: Structure, reference: Reference, constraints: Constraints
    ) -> float:
        """ISE of ``dnnmrft tune``'s optimum under ``constraints`` (``nan``: none meets them)."""
        from dnnmrft_cli.tuning.optimal import tune_loop

        key = (structure, reference, constraints.to_json(None))
        if key not in self._optima:
            try:
                value = tune_loop(
                    self.process, structure, reference, constraints, loop=self.loop
                ).ise
            except DnnMrftError:
                value = math.nan
            self._optima[key] = value
        return self._optima[key]

    def j(
        self,
        gains: PidGains,
        structure: Structure,
        reference: Reference,
        constraints: Constraints,
    ) -> float:
        """ISE of ``gains`` over the optimum's under the same constraints."""
        return self.ise(gains, reference) / self.optimum_ise(structure, reference, constraints)


def model_process(found: Any, test_hz: float) -> InnerProcess:  # noqa: ANN401 - Identified
    """The identified inner process without the test's hold (module docstring).

    An identification that separates the hold (it has ``test_hold_s``) gives it;
    otherwise half a sample of ``test_hz`` comes off the fitted delay.
    """
    process = found.process
    if not isinstance(process, InnerProcess):
        msg = "an inner identification has an inner process"
        raise TypeError(msg)
    if getattr(found, "test_hold_s", None) is not None:
        return process
    return replace(process, tau=max(float(process.tau) - 0.5 / test_hz, 0.0))


@functools.cache
def _tune_takes_uncertainty() -> bool:
    from dnnmrft_cli.tuning.results import tune

    return "uncertainty" in inspect.signature(tune).parameters


def tune_options(
    found: Any,  # noqa: ANN401 - Identified
    inner: Any = None,  # noqa: ANN401 - the inner Identified of a lateral loop
    *,
    nominal: bool = False,
) -> dict[str, Any]:
    """``tune``'s keyword arguments for the default (robust) or ``--nominal`` tuning.

    The identification's model sets go to ``tune`` either way (a nominal tuning still
    reports its bounds over them). Empty where ``tune`` takes no model set; without a
    set the default tuning is the nominal one.
    """
    if not _tune_takes_uncertainty():
        return {}
    options: dict[str, Any] = {}
    if getattr(found, "uncertainty", None) is not None:
        options["uncertainty"] = found.uncertainty
    if inner is not None and getattr(inner, "uncertainty", None) is not None:
        options["inner_uncertainty"] = inner.uncertainty
    if nominal:
        options["nominal"] = True
    return options


def is_robust(options: dict[str, Any]) -> bool:
    """Whether ``tune`` with ``options`` tunes over a model set (not the point model)."""
    has_set = "uncertainty" in options or "inner_uncertainty" in options
    return has_set and not options.get("nominal", False)


def lower_bounds(tuning: Tuning) -> tuple[float, float]:
    """The tuning's one-sided 95 % lower bounds (gain margin, phase margin deg); nan: none."""
    bounds = getattr(tuning, "bounds", None)
    if bounds is None:
        return math.nan, math.nan
    return float(bounds.gain_margin.lower_95), float(bounds.phase_margin_deg.lower_95)


def score_request(
    name: str,
    margin: Margin,
    requested: float,
    tuning: Tuning,
    truth: FlownLoop,
    optimum: tuple[Structure, Reference, Constraints],
    *,
    robust: bool,
) -> RequestScore:
    """One request's score: ``tuning``'s gains on ``truth``.

    ``optimum`` is the problem ``J`` divides by (:mod:`.evaluation_requests`).
    """
    gains = tuning.gains
    true = truth.margins(gains)
    predicted = tuning.margins
    lower_gm, lower_pm = lower_bounds(tuning)
    structure, reference, constraints = optimum
    return RequestScore(
        name=name,
        margin=margin,
        requested=requested,
        gains=True,
        robust=robust,
        stable=bool(true.stable),
        true_gm=float(true.gain_margin),
        true_pm=float(true.phase_margin_deg),
        predicted_stable=bool(predicted.stable),
        predicted_gm=float(predicted.gain_margin),
        predicted_pm=float(predicted.phase_margin_deg),
        lower_gm=lower_gm,
        lower_pm=lower_pm,
        j=truth.j(gains, structure, reference, constraints),
    )


def cascade_truth(
    inner: InnerProcess,
    inner_gains: PidGains,
    outer: Any,  # noqa: ANN401 - LateralProcess
    inner_controller: DigitalController,
    controller: DigitalController,
) -> FlownLoop:
    """The true cascade, its inner loop closed by the flown gains, flown by both controllers."""
    cascade = LateralCascade(inner, inner_gains, outer, inner_controller)
    return FlownLoop(cascade, controller)


def no_gains(name: str, margin: Margin, requested: float, failure: str) -> RequestScore:
    """A request that got no gains, and why."""
    return RequestScore(name, margin, requested, failure=failure)
