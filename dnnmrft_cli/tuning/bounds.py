"""Margins over the models a test cannot reject, and gains that keep their promise there.

An identification's :class:`~dnnmrft_cli.plant.model_set.ModelSet` holds the models whose
fit cost is within a threshold of the best fit: ``theta = theta_hat + W u`` in
log-parameter space, ``|u| <= radius(c)`` the set at one-sided confidence ``c``. A lateral
cascade has two sets (the inner loop's and its own); their ``u`` are concatenated.

* :func:`margin_bounds`: each margin as the point value, the one-sided 95 % lower bound
  (its smallest value over the set at confidence 0.95) and the 90 % interval whose lower
  end is that bound (smallest and largest over the same set).
* :func:`robust_constraints`: the constraints that make a tuning meet a request over the
  set at ``confidence`` (default 0.99): the request is raised on the point model until
  the bound meets it (a fixed-point iteration on the ratio of request to bound, at most
  :data:`MAX_ROUNDS` tunings).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from dnnmrft_cli.errors import ConstraintError, SpecError, UnstableLoopError
from dnnmrft_cli.plant.cascade import LateralCascade
from dnnmrft_cli.plant.controller import PidGains
from dnnmrft_cli.plant.digital import CONTINUOUS, DigitalController
from dnnmrft_cli.plant.model_set import CONFIDENCE_RANGE, whitened_bound
from dnnmrft_cli.plant.models import InnerProcess, LateralProcess
from dnnmrft_cli.serialise import Result
from dnnmrft_cli.tuning.loop import GriddedLoop
from dnnmrft_cli.tuning.margins import StabilityMargins, stability_margins
from dnnmrft_cli.tuning.optimal import GM_CEILING, Constraints, LoopTuning

__all__ = [
    "CONFIDENCE_RANGE",
    "MAX_ROUNDS",
    "Bound",
    "MarginBounds",
    "Robustness",
    "UncertainLoop",
    "check_confidence",
    "robust_tuning",
]

#: Most tunings the robust search makes.
MAX_ROUNDS = 8
#: The bisection stops when the level is known to this (of the way to the ceiling).
LEVEL_STEP = 1 / 16
#: Frequency points per decade of a set model's grid (its margins are refined off the
#: grid by root finding; the grid only brackets the crossovers).
SET_GRID_PER_DECADE = 50

Array = NDArray[np.float64]


class ParameterSet(Protocol):
    """What the bounds need of a model set."""

    @property
    def dimension(self) -> int: ...

    def radius(self, confidence: float) -> float: ...

    def process_at(self, u: Array) -> InnerProcess | LateralProcess: ...


def check_confidence(confidence: float, what: str = "--confidence") -> float:
    """``confidence`` if it lies in (0.5, 1), else SpecError naming ``what``."""
    lo, hi = CONFIDENCE_RANGE
    if isinstance(confidence, bool) or not (
        isinstance(confidence, int | float) and math.isfinite(confidence) and lo < confidence < hi
    ):
        msg = f"{what} must lie strictly between {lo:g} and {hi:g}, got {confidence!r}"
        raise SpecError(msg)
    return float(confidence)


@dataclass(frozen=True)
class Bound(Result):
    """A margin: ``value`` on the point model, ``lower_95`` and ``interval_90``."""

    value: float
    lower_95: float
    interval_90: tuple[float, float]


@dataclass(frozen=True)
class MarginBounds(Result):
    """Gain and phase margin (deg) of one loop's gains over its consistent set."""

    gain_margin: Bound
    phase_margin_deg: Bound


@dataclass(frozen=True)
class UncertainLoop:
    """One loop and the sets of models behind it (an inner loop, or a cascade's two).

    ``inner_set``/``outer_set``: for an inner loop only ``inner_set`` (and ``outer`` is
    ``None``); for a cascade, the inner loop's set and the lateral one (either may be
    ``None``: that part is taken as its point model).
    """

    inner: InnerProcess
    inner_set: ParameterSet | None
    controller: DigitalController = CONTINUOUS
    outer: LateralProcess | None = None
    outer_set: ParameterSet | None = None
    inner_gains: PidGains | None = None
    inner_controller: DigitalController = CONTINUOUS

    @property
    def _sets(self) -> list[ParameterSet]:
        return [s for s in (self.inner_set, self.outer_set) if s is not None]

    @property
    def dimension(self) -> int:
        """Length of ``u`` (0: no set, the bounds are the point values)."""
        return sum(s.dimension for s in self._sets)

    def radius(self, confidence: float) -> float:
        """The set's radius at ``confidence`` (the sets share one calibration)."""
        sets = self._sets
        return max(s.radius(confidence) for s in sets) if sets else 0.0

    def loop_at(self, u: Array) -> GriddedLoop:
        """The gridded loop of the model at ``u``."""
        inner, outer = self.inner, self.outer
        rest = np.asarray(u, dtype=float)
        if self.inner_set is not None:
            k = self.inner_set.dimension
            found = self.inner_set.process_at(rest[:k])
            inner = found if isinstance(found, InnerProcess) else inner
            rest = rest[k:]
        if self.outer is None:
            return GriddedLoop(inner, SET_GRID_PER_DECADE, controller=self.controller)
        if self.outer_set is not None:
            found = self.outer_set.process_at(rest[: self.outer_set.dimension])
            outer = found if isinstance(found, LateralProcess) else outer
        if self.inner_gains is None or outer is None:
            msg = "a cascade's bounds need its inner gains"
            raise SpecError(msg)
        cascade = LateralCascade(inner, self.inner_gains, outer, self.inner_controller)
        return GriddedLoop(cascade, SET_GRID_PER_DECADE, controller=self.controller)

    def margins_of(self, gains: PidGains) -> Callable[[Array], StabilityMargins]:
        """``u -> margins`` of ``gains`` (each model evaluated once, kept for both margins)."""
        cache: dict[bytes, StabilityMargins] = {}

        def at(u: Array) -> StabilityMargins:
            key = np.asarray(u, dtype=float).tobytes()
            if key not in cache:
                try:
                    cache[key] = stability_margins(self.loop_at(u), gains)
                except UnstableLoopError:  # the model's inner loop is unstable already
                    cache[key] = _UNSTABLE
            return cache[key]

        return at

    def lower_bounds(self, gains: PidGains, confidence: float) -> tuple[float, float]:
        """Smallest gain margin and phase margin (deg) over the set at ``confidence``."""
        at = self.margins_of(gains)
        return self._bound(at, confidence, "gain")[0], self._bound(at, confidence, "phase")[0]

    def _bound(
        self, at: Callable[[Array], StabilityMargins], confidence: float, which: str
    ) -> tuple[float, float]:
        def g(u: Array) -> float:
            m = at(u)
            if not m.stable:
                return 0.0 if which == "gain" else -180.0
            value = m.gain_margin if which == "gain" else m.phase_margin_deg
            # no crossover: unbounded; a large finite stand-in keeps differences finite
            return float(value) if math.isfinite(value) else 1e3

        n = self.dimension
        if n == 0:
            value = g(np.zeros(0))
            return value, value
        return whitened_bound(g, n, self.radius(confidence))

    def bounds(self, gains: PidGains) -> MarginBounds:
        """Value, one-sided 95 % lower bound and 90 % interval of both margins."""
        at = self.margins_of(gains)
        point = at(np.zeros(self.dimension))
        out = []
        for which, value in (("gain", point.gain_margin), ("phase", point.phase_margin_deg)):
            lower, upper = self._bound(at, 0.95, which)
            shown = [_unbounded(v) for v in (lower, upper)]
            out.append(Bound(float(value), shown[0], (shown[0], shown[1])))
        return MarginBounds(out[0], out[1])


#: The margins of a model whose loop is unstable whatever the gains under study.
_UNSTABLE = StabilityMargins(
    stable=False, gain_margin=0.0, phase_margin_deg=-180.0, gain_crossover_rad_s=math.nan,
    phase_crossover_rad_s=math.nan, delay_margin_s=0.0, lower_gain_margin=math.nan,
)  # fmt: skip


def _unbounded(value: float) -> float:
    return math.inf if value >= 1e3 else float(value)


@dataclass(frozen=True)
class Robustness(Result):
    """What keeping the promise over the set cost, and whether it was kept.

    ``confidence``: the one-sided confidence the request holds at over the set;
    ``gain_margin``/``phase_margin_deg``: the bounds reached there; ``met``: whether they
    meet the request; ``nominal_ise``: the ISE of the tuning on the point model alone
    (``--nominal``), ``ise_increase_pct`` what the robust gains cost against it (on the
    point model); ``rounds``: the tunings the search made.
    """

    confidence: float
    gain_margin: float
    phase_margin_deg: float
    met: bool
    nominal_ise: float
    ise_increase_pct: float
    rounds: int


def robust_tuning(
    tune_with: Callable[[Constraints], LoopTuning],
    loop: UncertainLoop,
    constraints: Constraints,
    confidence: float,
) -> tuple[LoopTuning, Robustness]:
    """The cheapest tuning found that meets ``constraints`` over the set at ``confidence``.

    The requests on the point model lie on one path of a level ``s`` in [0, 1]: at 0 the
    request itself, at 1 the search's ceiling (the phase-margin floor raised towards the
    box's top, the gain margin towards :data:`GM_CEILING`, each only where its bound
    falls short at ``s = 0``). The smallest ``s`` whose tuning's bounds meet the request
    is found by bisection to :data:`LEVEL_STEP` (the ISE grows with ``s``), at most
    :data:`MAX_ROUNDS` tunings.
    Where even the ceiling does not meet it, the tuning whose bounds came closest is
    returned with ``met`` false.
    """
    floor_pm = constraints.box[0]
    want_gm = constraints.min_gain_margin
    top_pm = constraints.phase_margin_deg[1] - 1.0
    nominal = tune_with(constraints)
    tried: list[tuple[float, LoopTuning, float, float]] = []

    def judge(level: float, tuned: LoopTuning) -> bool:
        gm_low, pm_low = loop.lower_bounds(tuned.gains, confidence)
        tried.append((level, tuned, gm_low, pm_low))
        return _meets(gm_low, pm_low, want_gm, floor_pm)

    if judge(0.0, nominal):
        return nominal, _robustness(confidence, tried[-1], nominal, 1, want_gm, floor_pm)
    _, _, gm0, pm0 = tried[0]
    raise_gm = want_gm is not None and gm0 < want_gm * (1 - 1e-3)
    raise_pm = pm0 < floor_pm - 0.05 or not raise_gm

    def request(level: float) -> Constraints:
        pm = floor_pm + level * (top_pm - floor_pm) if raise_pm else None
        gm = want_gm
        if raise_gm and want_gm is not None:
            gm = want_gm * (0.99 * GM_CEILING / want_gm) ** level
        return replace(constraints, min_gain_margin=gm, min_phase_margin_deg=pm)

    def attempt(level: float) -> bool | None:
        try:
            tuned = tune_with(request(level))
        except ConstraintError:
            return None
        return judge(level, tuned)

    rounds = 1 + _bisect(attempt)
    meeting = [t for t in tried if _meets(t[2], t[3], want_gm, floor_pm)]
    if meeting:
        chosen = min(meeting, key=lambda t: t[1].ise)
    else:
        chosen = min(tried, key=lambda t: _shortfall(t[2], t[3], want_gm, floor_pm))
    return chosen[1], _robustness(confidence, chosen, nominal, rounds, want_gm, floor_pm)


def _bisect(attempt: Callable[[float], bool | None]) -> int:
    """Bracket, then bisect the smallest level that ``attempt`` passes; the tunings made."""
    low, high, rounds = 0.0, None, 0
    for level in (0.25, 1.0):  # a moderate raise, then the ceiling
        rounds += 1
        if attempt(level):
            high = level
            break
        low = level
    while high is not None and rounds < MAX_ROUNDS - 1 and high - low > LEVEL_STEP:
        mid = 0.5 * (low + high)
        rounds += 1
        if attempt(mid):
            high = mid
        else:
            low = mid
    return rounds


def _meets(gm_low: float, pm_low: float, want_gm: float | None, floor_pm: float) -> bool:
    gm_ok = want_gm is None or gm_low >= want_gm * (1 - 1e-3)
    return gm_ok and gm_low > 1.0 and pm_low >= floor_pm - 0.05


def _shortfall(gm_low: float, pm_low: float, want_gm: float | None, floor_pm: float) -> float:
    """How far the bounds fall short of the request (an unstable model: far)."""
    short = max(
        0.0 if want_gm is None else (want_gm - gm_low) / want_gm,
        (floor_pm - pm_low) / max(floor_pm, 1.0),
    )
    return short if gm_low > 1.0 else 1e6 + short


def _robustness(
    confidence: float,
    chosen: tuple[float, LoopTuning, float, float],
    nominal: LoopTuning,
    rounds: int,
    want_gm: float | None,
    floor_pm: float,
) -> Robustness:
    _, tuned, gm_low, pm_low = chosen
    return Robustness(
        confidence, gm_low, pm_low, _meets(gm_low, pm_low, want_gm, floor_pm), nominal.ise,
        100.0 * (tuned.ise / nominal.ise - 1.0), rounds,
    )  # fmt: skip
