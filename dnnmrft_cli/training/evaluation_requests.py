"""The requests an evaluation tunes for, scored on the loop as flown, and their figures.

Each held-out sample is tuned as a user would tune it, for the controller that will fly
the gains (its rates, holds and derivative form: :mod:`.evaluation_truth`), and the
gains are scored on the TRUE loop as that controller flies it:

* inner domain (roll): ``PM >= 20 deg``, the phase-margin floor ``dnnmrft tune`` keeps,
  tuned by its default (over the identification's model set where it has one), and the
  same with ``--nominal`` (the point model);
* lateral domain (y through roll): ``--gm 1.5`` with ``pd-pd`` (step) and with ``pd-pid``
  (ramp), the inner loop closed by the inner gains the user flew.

Per request and sample (:class:`RequestScore`): the true gain and phase margins, the
predicted ones (the point model's), the one-sided 95 % lower bounds where the tuning has
them, the joint cost ``J`` (ISE of the gains on the true loop as flown over that of the
optimum for it under the same constraint) and, where no gains came, why.

The figures (:func:`request_figures`) and the issue's targets (:data:`REQUEST_TARGETS`):

* ``met``: the fraction of tests with gains whose true loop meets the request (a gain
  margin to 0.1 %, a phase margin to 0.05 deg), ``reached``: at least 0.95 of it;
* ``bound holds``: the fraction with a lower bound whose truth is at or above it (to the
  same tolerances), ``lower / true GM``: the median ratio of the gain-margin bound to the
  true gain margin;
* ``J`` median and 95th percentile, ``|dGM|/GM`` and ``|dPM|`` 95th percentiles of the
  predicted margins against the true ones (``inf`` where one side is unstable);
* ``unstable``: gains that destabilise the true loop, ``no gains``: tests that got none,
  each with its reason counted.

Percentiles are order statistics (:func:`order_statistic`).
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from dnnmrft_cli.serialise import Result

__all__ = [
    "GM_TOLERANCE",
    "INNER_REQUESTS",
    "LATERAL_REQUESTS",
    "PM_TOLERANCE_DEG",
    "REACH",
    "REQUEST_TARGETS",
    "RequestCheck",
    "RequestFigures",
    "RequestScore",
    "RequestTargets",
    "margin_gap",
    "order_statistic",
    "reason_of",
    "relative_gap",
    "request_checks",
    "request_figures",
]

Array = NDArray[np.float64]
Margin = Literal["gain", "phase"]

#: A gain margin meets a request to this relative tolerance; a phase margin to this [deg].
GM_TOLERANCE = 1e-3
PM_TOLERANCE_DEG = 0.05
#: ``reached``: the true margin is at least this fraction of the request.
REACH = 0.95
#: The lateral requests' minimum gain margin (``--gm``).
LATERAL_GM = 1.5
#: The requests of each domain: name, the margin requested, its value.
INNER_REQUESTS: tuple[tuple[str, Margin, float], ...] = (
    ("roll PM >= 20 deg", "phase", 20.0),
    ("roll --nominal", "phase", 20.0),
)
LATERAL_REQUESTS: tuple[tuple[str, Margin, float], ...] = (
    ("y pd-pd --gm 1.5", "gain", LATERAL_GM),
    ("y pd-pid --gm 1.5", "gain", LATERAL_GM),
)


def order_statistic(values: Array, q: float) -> float:
    """The smallest value with at least the fraction ``q`` at or below it (nan ignored)."""
    v = np.sort(values[~np.isnan(values)])
    if v.size == 0:
        return math.nan
    return float(v[min(max(math.ceil(q * v.size) - 1, 0), v.size - 1)])


@dataclass(frozen=True)
class RequestScore(Result):
    """One request on one sample (module docstring); ``nan`` where there is no value.

    Margins: gain margin [-], phase margin [deg]; an unstable true loop has
    ``stable`` false and its margins as :func:`~dnnmrft_cli.tuning.margins.stability_margins`
    gives them. ``floor_gm`` is the test's own ``|dGM|/GM`` floor (the spread of the gain
    margin over the models the test cannot reject around the truth), where computed.
    """

    name: str
    margin: Margin
    requested: float
    gains: bool = False
    robust: bool = False
    stable: bool = False
    predicted_stable: bool = False
    true_gm: float = math.nan
    true_pm: float = math.nan
    predicted_gm: float = math.nan
    predicted_pm: float = math.nan
    lower_gm: float = math.nan
    lower_pm: float = math.nan
    j: float = math.nan
    floor_gm: float = math.nan
    failure: str = ""

    @property
    def true_margin(self) -> float:
        """The true margin the request is on; ``-inf`` for an unstable true loop."""
        if not self.stable:
            return -math.inf
        return self.true_gm if self.margin == "gain" else self.true_pm

    def meets(self, fraction: float = 1.0) -> bool:
        """The true loop has at least ``fraction`` of the request (to the tolerances)."""
        want = fraction * self.requested
        if self.margin == "gain":
            return self.true_margin >= want * (1 - GM_TOLERANCE)
        return self.true_margin >= want - PM_TOLERANCE_DEG

    def bound_holds(self, margin: Margin) -> bool | None:
        """The truth is at or above the one-sided 95 % lower bound (``None``: no bound)."""
        lower = self.lower_gm if margin == "gain" else self.lower_pm
        if math.isnan(lower):
            return None
        if not self.stable:
            return False
        if margin == "gain":
            return self.true_gm >= lower * (1 - GM_TOLERANCE)
        return self.true_pm >= lower - PM_TOLERANCE_DEG

    def errors(self) -> tuple[float, float]:
        """``(|dGM|/GM, |dPM| deg)`` of the predicted margins against the true ones."""
        if not self.gains:
            return math.nan, math.nan
        if self.predicted_stable != self.stable:
            return math.inf, math.inf
        return (
            relative_gap(self.predicted_gm, self.true_gm),
            margin_gap(self.predicted_pm, self.true_pm),
        )


def relative_gap(predicted: float, actual: float) -> float:
    """``|predicted - actual| / |actual|``; 0 for two equal infinities, NaN for a NaN."""
    if math.isnan(predicted) or math.isnan(actual):
        return math.nan
    if math.isinf(predicted) or math.isinf(actual):
        return 0.0 if predicted == actual else math.inf
    return abs(predicted - actual) / abs(actual)


def margin_gap(predicted: float, actual: float) -> float:
    """``|predicted - actual|``; 0 for two equal infinities."""
    if math.isinf(predicted) and predicted == actual:
        return 0.0
    return abs(predicted - actual)


def reason_of(failure: str) -> str:
    """A failure without its particulars (what follows `` (`` or ``; ``), to count alike.

    >>> reason_of("roll tuning: no gains keep every model stable (lower GM 0.8); re-test")
    'roll tuning: no gains keep every model stable'
    """
    text = failure.split(" (", 1)[0].split("; ", 1)[0].strip()
    return text or "no reason given"


@dataclass(frozen=True)
class RequestFigures(Result):
    """One request's figures over the samples read back (module docstring).

    Fractions over the tests that got gains (``met``, ``reached``) or a bound (``*_holds``);
    ``failures`` counts the reasons of the tests that got no gains, most frequent first.
    """

    name: str
    margin: Margin
    requested: float
    tests: int
    robust: int
    no_gains: int
    unstable: int
    met: float
    reached: float
    gm_bound_holds: float
    pm_bound_holds: float
    bounded: int
    lower_to_true_gm_median: float
    j_median: float
    j_p95: float
    gm_error_median: float
    gm_error_p95: float
    pm_error_median_deg: float
    pm_error_p95_deg: float
    floor_gm_median: float
    floor_gm_p95: float
    failures: tuple[tuple[str, int], ...] = ()
    #: Tests with gains whose true loop has no optimum under the constraint (``J`` nan,
    #: left out of its percentiles).
    no_optimum: int = 0


def request_figures(scores: list[RequestScore]) -> RequestFigures:
    """The figures of one request's scores (all of one ``name``)."""
    if not scores:
        msg = "request figures need at least one score"
        raise ValueError(msg)
    first = scores[0]
    given = [s for s in scores if s.gains]

    def column(values: list[float]) -> Array:
        return np.array(values, dtype=float)

    def fraction(flags: list[bool]) -> float:
        return float(np.mean(flags)) if flags else math.nan

    gm_holds = [h for s in given if (h := s.bound_holds("gain")) is not None]
    pm_holds = [h for s in given if (h := s.bound_holds("phase")) is not None]
    ratio = column(
        [s.lower_gm / s.true_gm for s in given if s.stable and not math.isnan(s.lower_gm)]
    )
    errors = [s.errors() for s in given]
    gm_error = column([e[0] for e in errors])
    pm_error = column([e[1] for e in errors])
    j = column([s.j for s in given])
    floor = column([s.floor_gm for s in given])
    reasons = Counter(reason_of(s.failure) for s in scores if not s.gains)
    return RequestFigures(
        name=first.name,
        margin=first.margin,
        requested=first.requested,
        tests=len(scores),
        robust=sum(s.robust for s in given),
        no_gains=len(scores) - len(given),
        unstable=sum(not s.stable for s in given),
        met=fraction([s.meets() for s in given]),
        reached=fraction([s.meets(REACH) for s in given]),
        gm_bound_holds=fraction(gm_holds),
        pm_bound_holds=fraction(pm_holds),
        bounded=len(gm_holds),
        lower_to_true_gm_median=order_statistic(ratio, 0.5),
        j_median=order_statistic(j, 0.5),
        j_p95=order_statistic(j, 0.95),
        gm_error_median=order_statistic(gm_error, 0.5),
        gm_error_p95=order_statistic(gm_error, 0.95),
        pm_error_median_deg=order_statistic(pm_error, 0.5),
        pm_error_p95_deg=order_statistic(pm_error, 0.95),
        floor_gm_median=order_statistic(floor, 0.5),
        floor_gm_p95=order_statistic(floor, 0.95),
        failures=tuple(reasons.most_common()),
        no_optimum=int(np.sum(np.isnan(j))),
    )


@dataclass(frozen=True)
class RequestTargets(Result):
    """The issue's targets of one request; ``None``: the figure is printed, not judged."""

    met_at_least: float | None = None
    reached_at_least: float | None = None
    bound_holds_range: tuple[float, float] | None = None
    lower_to_true_gm_at_least: float | None = None
    j_median_at_most: float | None = None
    j_p95_at_most: float | None = None
    gm_error_p95_at_most: float | None = None
    pm_error_p95_at_most_deg: float | None = None
    unstable_at_most: int = 0


#: Targets by request name (issue "What it must show").
REQUEST_TARGETS: dict[str, RequestTargets] = {
    "roll PM >= 20 deg": RequestTargets(
        met_at_least=0.97, reached_at_least=0.995, bound_holds_range=(0.93, 0.98),
        lower_to_true_gm_at_least=0.6,
    ),
    "roll --nominal": RequestTargets(
        j_median_at_most=1.02, j_p95_at_most=1.06, pm_error_p95_at_most_deg=2.0
    ),
    "y pd-pd --gm 1.5": RequestTargets(
        met_at_least=0.97, reached_at_least=0.995, bound_holds_range=(0.93, 0.98),
        j_median_at_most=1.03, j_p95_at_most=1.10, gm_error_p95_at_most=0.05,
        pm_error_p95_at_most_deg=2.0,
    ),
    "y pd-pid --gm 1.5": RequestTargets(
        met_at_least=0.97, reached_at_least=0.995, bound_holds_range=(0.93, 0.98),
        j_median_at_most=1.03, j_p95_at_most=1.10, gm_error_p95_at_most=0.05,
        pm_error_p95_at_most_deg=2.0,
    ),
}  # fmt: skip


@dataclass(frozen=True)
class RequestCheck(Result):
    """One request's figure against its target (``target`` as text: ``>= 0.97``)."""

    request: str
    figure: str
    value: float
    target: str
    passed: bool | None


def _at_least(value: float, bound: float | None) -> tuple[str, bool | None]:
    if bound is None:
        return "", None
    return f">= {bound:g}", bool(value >= bound)


def _at_most(value: float, bound: float | None) -> tuple[str, bool | None]:
    if bound is None:
        return "", None
    return f"<= {bound:g}", bool(value <= bound)


def request_checks(figures: RequestFigures) -> tuple[RequestCheck, ...]:
    """Every figure of one request, with its target and PASS/FAIL where it has one.

    A fraction over no tests (``nan``: no gains, no bounds) fails its target.
    """
    t = REQUEST_TARGETS.get(figures.name, RequestTargets())
    f = figures
    what = "GM" if f.margin == "gain" else "PM"
    unit = "" if f.margin == "gain" else " deg"
    holds = t.bound_holds_range
    rows: list[tuple[str, float, tuple[str, bool | None]]] = [
        (f"true {what} >= {f.requested:g}{unit}, fraction", f.met,
         _at_least(f.met, t.met_at_least)),
        (f"true {what} >= {REACH:g} of it, fraction", f.reached,
         _at_least(f.reached, t.reached_at_least)),
        ("gains that destabilise the true loop", float(f.unstable),
         _at_most(f.unstable, t.unstable_at_most)),
        ("no gains", float(f.no_gains), ("", None)),
    ]  # fmt: skip
    for name, value in (("GM", f.gm_bound_holds), ("PM", f.pm_bound_holds)):
        judged: tuple[str, bool | None] = ("", None)
        if holds is not None:
            judged = (f"in [{holds[0]:g}, {holds[1]:g}]", bool(holds[0] <= value <= holds[1]))
        rows.append((f"true {name} >= its 95 % lower bound, fraction", value, judged))
    rows += [
        ("lower bound / true GM, median", f.lower_to_true_gm_median,
         _at_least(f.lower_to_true_gm_median, t.lower_to_true_gm_at_least)),
        ("J (same constraint), median", f.j_median, _at_most(f.j_median, t.j_median_at_most)),
        ("J (same constraint), 95th percentile", f.j_p95, _at_most(f.j_p95, t.j_p95_at_most)),
        ("no true optimum under the constraint (J left out)", float(f.no_optimum), ("", None)),
        ("|dGM|/GM, 95th percentile", f.gm_error_p95,
         _at_most(f.gm_error_p95, t.gm_error_p95_at_most)),
        ("|dGM|/GM floor of the test, 95th percentile", f.floor_gm_p95, ("", None)),
        ("|dPM| deg, 95th percentile", f.pm_error_p95_deg,
         _at_most(f.pm_error_p95_deg, t.pm_error_p95_at_most_deg)),
    ]  # fmt: skip
    out = []
    for figure, value, (target, verdict) in rows:
        passed = False if verdict is not None and math.isnan(value) else verdict
        out.append(RequestCheck(f.name, figure, value, target, passed))
    return tuple(out)
