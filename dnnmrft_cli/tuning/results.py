"""``tune`` and ``margins``: the library calls behind ``dnnmrft tune`` and ``dnnmrft margins``.

Each returns a frozen result object (:class:`Tuning`, schema ``dnnmrft.tuning/2``;
:class:`Margins`, schema ``dnnmrft.margins/2``) that the command line renders as a table
or as JSON (through :mod:`dnnmrft_cli.serialise`) and that later stages read back with
``Tuning.from_dict`` / ``Margins.from_dict``.

Loops are named as in :mod:`dnnmrft_cli.loops`: inner loops ``roll``, ``pitch``,
``yaw``, ``altitude``; lateral loops ``x`` (through ``pitch``) and ``y`` (through ``roll``).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, ParamSpec, TypeVar

import numpy as np

from dnnmrft_cli.errors import (
    ConstraintError,
    PhysicalRangeError,
    SpecError,
)
from dnnmrft_cli.loops import LATERAL_LOOPS, loop_named
from dnnmrft_cli.plant.cascade import LateralCascade
from dnnmrft_cli.plant.controller import PidGains
from dnnmrft_cli.plant.digital import CONTINUOUS, DigitalController
from dnnmrft_cli.plant.frequency import frequency_at_phase, process_grid
from dnnmrft_cli.plant.models import InnerProcess, LateralProcess, check_process_of
from dnnmrft_cli.serialise import Result
from dnnmrft_cli.tuning.bounds import (
    MarginBounds,
    ParameterSet,
    Robustness,
    UncertainLoop,
    check_confidence,
    robust_tuning,
)
from dnnmrft_cli.tuning.cascade import CascadeStructure, tune_cascade, tune_inner
from dnnmrft_cli.tuning.loop import GriddedLoop, Reference
from dnnmrft_cli.tuning.margins import StabilityMargins, stability_margins
from dnnmrft_cli.tuning.optimal import Constraints, LoopTuning, Structure, tune_loop
from dnnmrft_cli.tuning.robustness import RobustnessCurve, robustness_curve

__all__ = [
    "INNER_PM_FLOOR_DEG",
    "LATERAL_PM_FLOOR_DEG",
    "MAX_TRADEOFF_LEVELS",
    "Cost",
    "LoopMargins",
    "Margins",
    "Tuning",
    "WorkspaceTuning",
    "margins",
    "tune",
    "tune_named_loop",
]

#: Phase-margin floor (deg) of an inner loop tuned alone: the reference code's box.
INNER_PM_FLOOR_DEG = 20.0
#: Phase-margin floor (deg) of the outer loop of a lateral cascade.
LATERAL_PM_FLOOR_DEG = 0.5
#: The MRFT test whose oscillation a controller must outrun ten times (the seed's inner
#: loops' beta).
TEST_BETA = -0.73
#: Most minimum-gain-margin levels in one trade-off curve (each is one tuning).
MAX_TRADEOFF_LEVELS = 20
#: Range of a trade-off level (minimum gain margin).
TRADEOFF_RANGE = (1.0, 20.0)
_STRUCTURES_LATERAL = ("pd-pd", "pd-pid")
_P = ParamSpec("_P")
_R = TypeVar("_R")


@dataclass(frozen=True)
class Cost(Result):
    """Cost of a tuned loop.

    ``ise`` is the ISE for its unit reference; ``ise_increase_pct`` its increase over
    the optimum without the robustness constraints (percent).
    """

    ise: float
    ise_increase_pct: float


@dataclass(frozen=True)
class Tuning(Result):
    """One tuned loop (``dnnmrft.tuning/2``); for ``x``/``y`` also its inner loop.

    ``gains`` are in the log's units (``u = kp e + ki integral(e) - kd dy/dt``);
    ``margins`` are those of this loop (the outer loop with the inner loop closed, for a
    cascade). ``rule`` holds the homogeneous rule's parameters behind the gains.
    ``tradeoff`` is the performance-robustness curve when asked for. ``notes`` are
    remarks for the user (a process outside the seed's domain, a constraint without
    effect); ``warnings`` flag results that deserve care. ``controller`` is how the gains
    fly (rate, derivative form), the loop every margin and cost here is computed on.
    ``bounds`` are the margins over the models the test cannot reject (value, one-sided
    95 % lower bound, 90 % interval; ``None`` without an identification's model set);
    ``robustness`` what holding the request over that set cost (``None``: tuned on the
    point model, ``nominal``).
    """

    SCHEMA = "dnnmrft.tuning/3"
    #: ``/1`` wrote an infinite margin as ``null`` (read back as NaN); ``/2`` had no
    #: controller (read back as the continuous PID it was computed for).
    READS = ("dnnmrft.tuning/1", "dnnmrft.tuning/2")

    loop: str
    structure: str
    reference: str
    process: InnerProcess | LateralProcess
    gains: PidGains
    rule: Mapping[str, float]
    margins: StabilityMargins
    cost: Cost
    constraints: Constraints
    inner: Tuning | None = None
    tradeoff: RobustnessCurve | None = None
    notes: tuple[str, ...] = ()
    warnings: tuple[str, ...] = ()
    controller: DigitalController = CONTINUOUS
    bounds: MarginBounds | None = None
    robustness: Robustness | None = None

    def __post_init__(self) -> None:
        check_process_of(self.loop, self.process)

    @property
    def loops(self) -> tuple[Tuning, ...]:
        """The inner loop (if any), then this loop: the columns of a table."""
        return (self.inner, self) if self.inner is not None else (self,)

    def gains_of(self, loop: str) -> PidGains:
        """The gains of ``loop``: this loop's, or its inner loop's (else SpecError)."""
        for each in self.loops:
            if each.loop == loop:
                return each.gains
        msg = f"it holds no gains of the {loop} loop (it is a tuning of {self.loop})"
        raise SpecError(msg)


@dataclass(frozen=True)
class LoopMargins(Result):
    """Predicted margins of given gains on one loop's process, flown by ``controller``."""

    loop: str
    process: InnerProcess | LateralProcess
    gains: PidGains
    margins: StabilityMargins
    controller: DigitalController = CONTINUOUS

    def __post_init__(self) -> None:
        check_process_of(self.loop, self.process)


@dataclass(frozen=True)
class Margins(Result):
    """Margins of existing gains on (possibly new) dynamics (``dnnmrft.margins/2``).

    For ``x``/``y``, ``inner`` holds the inner loop's margins and the outer margins are
    those with the inner loop closed. ``stable`` is false when any loop is unstable;
    ``warnings`` name the loops that are unstable or near instability. ``controller`` is
    how the gains fly (the inner loop's is in ``inner``).
    """

    SCHEMA = "dnnmrft.margins/3"
    #: ``/1`` wrote an infinite margin as ``null`` (read back as NaN); ``/2`` had no
    #: controller (the continuous PID).
    READS = ("dnnmrft.margins/1", "dnnmrft.margins/2")

    loop: str
    process: InnerProcess | LateralProcess
    gains: PidGains
    margins: StabilityMargins
    stable: bool
    inner: LoopMargins | None = None
    warnings: tuple[str, ...] = ()
    notes: tuple[str, ...] = ()
    controller: DigitalController = CONTINUOUS

    def __post_init__(self) -> None:
        check_process_of(self.loop, self.process)

    @property
    def loops(self) -> tuple[LoopMargins | Margins, ...]:
        """The inner loop (if any), then this loop: the columns of a table."""
        return (self.inner, self) if self.inner is not None else (self,)


def _domain_notes(loop: str, process: InnerProcess | LateralProcess) -> list[str]:
    return [
        f"{loop} process {problem} (the seed's domain); results are extrapolated"
        for problem in process.outside_domain()
    ]


def _constraints(
    gm: float | None, pm: float | None, notes: list[str], *, lateral: bool
) -> Constraints:
    floor = LATERAL_PM_FLOOR_DEG if lateral else INNER_PM_FLOOR_DEG
    if pm is not None and not (math.isfinite(pm) and 0 < pm < 90):
        msg = f"the minimum phase margin must be between 0 and 90 deg, got {pm:g}"
        raise ConstraintError(msg)
    if gm is not None and not (math.isfinite(gm) and gm > 1):
        msg = (
            "the minimum gain margin must be greater than 1 (a gain margin of 1 is the "
            f"stability limit), got {gm:g}"
        )
        raise ConstraintError(msg)
    if pm is not None and pm <= floor:
        notes.append(
            f"a minimum phase margin of {pm:g} deg is below the loop's own floor of "
            f"{floor:g} deg: no effect"
        )
        pm = None
    return Constraints((floor, 90.0), gm, min_phase_margin_deg=pm)


def _levels(tradeoff: Sequence[float] | None) -> list[float] | None:
    if tradeoff is None:
        return None
    levels = [float(v) for v in tradeoff]
    lo, hi = TRADEOFF_RANGE
    if not levels or len(levels) > MAX_TRADEOFF_LEVELS:
        msg = (
            f"a trade-off curve takes 1 to {MAX_TRADEOFF_LEVELS} minimum gain margins, "
            f"got {len(levels)}"
        )
        raise SpecError(msg)
    bad = [v for v in levels if not (math.isfinite(v) and lo < v < hi)]
    if bad:
        msg = f"trade-off gain margins must lie between {lo:g} and {hi:g}, got {bad[0]:g}"
        raise SpecError(msg)
    return levels


def _box_warnings(loop: str, tuned: LoopTuning) -> list[str]:
    """A warning when the tuned phase margin left the box the tuner promised."""
    lo, hi = tuned.constraints.box
    pm = tuned.margins.phase_margin_deg
    if math.isfinite(pm) and lo - 0.05 <= pm <= hi + 0.05:
        return []
    return [
        (
            f"{loop} loop: the tuned phase margin {pm:.3g} deg is outside [{lo:g}, {hi:g}] "
            "deg; these gains are not trustworthy for this process"
        )
    ]


def _tuning(
    loop: str,
    structure: str,
    process: InnerProcess | LateralProcess,
    tuned: LoopTuning,
    **extra: Any,  # noqa: ANN401 (the optional fields of Tuning)
) -> Tuning:
    return Tuning(
        loop=loop,
        structure=structure,
        reference=tuned.reference,
        process=process,
        gains=tuned.gains,
        rule=dict(tuned.rule),
        margins=tuned.margins,
        cost=Cost(tuned.ise, tuned.ise_increase_pct),
        constraints=tuned.constraints,
        **extra,
    )


def _quiet_numerics(func: Callable[_P, _R]) -> Callable[_P, _R]:
    """Run ``func`` with numpy's floating-point warnings off.

    The frequency-domain numerics meet overflow and log(0) at extreme (but physical)
    parameters by design: they turn them into inf/NaN and check every result for
    finiteness (an infinite ISE is an unstable candidate, a NaN margin one without a
    crossover). The warnings are not messages for a user; this scope replaces a global
    warnings filter.
    """

    @functools.wraps(func)
    def quiet(*args: _P.args, **kwargs: _P.kwargs) -> _R:
        with np.errstate(over="ignore", divide="ignore", invalid="ignore", under="ignore"):
            return func(*args, **kwargs)

    return quiet


def _inner_process(name: str, process: InnerProcess | LateralProcess) -> InnerProcess:
    """``process`` if it is an inner (SOIPTD) process, else SpecError for loop ``name``."""
    if not isinstance(process, InnerProcess):
        msg = f"the {name} loop needs an inner process (K, T_prop, T1, tau)"
        raise SpecError(msg)
    return process


def _optimal(what: str, compute: Callable[[], _R]) -> _R:
    """``compute()``; gains of the optimum outside their range are a ConstraintError."""
    try:
        return compute()
    except PhysicalRangeError as err:  # the optimum's gains, not the caller's input
        msg = f"no usable controller for this {what}: the optimal gains leave the range ({err})"
        raise ConstraintError(msg) from err


@_quiet_numerics
def tune(
    loop: str,
    process: InnerProcess | LateralProcess,
    *,
    inner: InnerProcess | None = None,
    structure: str | None = None,
    gm: float | None = None,
    pm: float | None = None,
    tradeoff: Sequence[float] | None = None,
    controller: DigitalController = CONTINUOUS,
    inner_controller: DigitalController = CONTINUOUS,
    uncertainty: ParameterSet | None = None,
    inner_uncertainty: ParameterSet | None = None,
    confidence: float = 0.99,
    nominal: bool = False,
) -> Tuning:
    """Optimal (ISE) gains of ``loop`` with their margins.

    Inner loops get an ISE-optimal PD for a step, its phase margin in [20, 90] deg;
    ``x``/``y`` a ``pd-pd`` (step, the default) or ``pd-pid`` (ramp) cascade on the
    ``inner`` process. ``gm``/``pm`` are a minimum gain margin / phase margin (deg) of
    the tuned loop (the outer loop of a cascade); their ISE cost is in ``cost``.
    ``tradeoff`` lists minimum gain margins for the performance-robustness curve
    (seed Fig. PerfGM), at most :data:`MAX_TRADEOFF_LEVELS`. ``controller`` is how the
    loop's gains fly (its rate and derivative form; continuous by default, the paper's
    loops), ``inner_controller`` the inner loop's for ``x``/``y``. A controller's rate is
    at least ten times the loop's oscillation frequency (SpecError).

    ``uncertainty`` (and ``inner_uncertainty``) are the identification's sets of models
    the test cannot reject (:mod:`dnnmrft_cli.tuning.bounds`): the gains then meet the
    request and the phase-margin floor over the set at one-sided ``confidence``, unless
    ``nominal`` (tuned on the point model; the bounds are still reported). Where no gains
    meet the request over the set, the closest are returned with a warning; gains that
    leave a model of the set unstable are a :class:`ConstraintError`.

    >>> import dnnmrft_cli as d
    >>> t = d.tune("roll", d.InnerProcess(K=68, T_prop=0.064, T1=0.2494, tau=0.0009))
    >>> round(t.margins.phase_margin_deg, 1), t.structure
    (20.0, 'pd')
    """
    name = loop_named(loop).name
    notes = _domain_notes(name, process)
    levels = _levels(tradeoff)
    confidence = check_confidence(confidence, "confidence")
    has_set = uncertainty is not None or inner_uncertainty is not None
    robust = has_set and not nominal
    inner_name = LATERAL_LOOPS.get(name)
    if inner_name is not None:
        if not isinstance(process, LateralProcess) or not isinstance(inner, InnerProcess):
            msg = (
                f"the {name} loop needs a lateral process (K, T2, tau) and the inner "
                f"{inner_name} process (K, T_prop, T1, tau)"
            )
            raise SpecError(msg)
        notes += _domain_notes(inner_name, inner)
        chosen = "pd-pd" if structure is None else structure
        if chosen not in _STRUCTURES_LATERAL:
            msg = f"the structure of a lateral loop must be pd-pd or pd-pid, not '{chosen}'"
            raise SpecError(msg)
        constraints = _constraints(gm, pm, notes, lateral=True)
        request = _Request(
            controller, inner_controller, uncertainty, inner_uncertainty, confidence,
            robust=robust, has_set=has_set, levels=levels,
        )  # fmt: skip
        return _tune_lateral(name, inner_name, process, inner, chosen, constraints, notes, request)
    if inner is not None or inner_controller != CONTINUOUS:
        msg = f"an inner process applies to the lateral loops x and y, not to {name}"
        raise SpecError(msg)
    plant = _inner_process(name, process)
    if structure is not None and structure != "pd":
        msg = f"the structure of the {name} loop must be pd, not '{structure}'"
        raise SpecError(msg)
    if inner_uncertainty is not None:
        msg = f"an inner loop's model set applies to the lateral loops x and y, not to {name}"
        raise SpecError(msg)
    constraints = _constraints(gm, pm, notes, lateral=False)
    _check_rate(name, plant, controller)
    robustness = None
    if robust:
        tuned, robustness = _robust_inner(
            name, plant, constraints, uncertainty, controller, confidence
        )
    else:
        tuned = _optimal(f"{name} process", lambda: tune_inner(plant, constraints, controller))
    curve = None
    if levels:
        curve = robustness_curve(plant, "pd", "step", levels, constraints, controller)
    bounds = UncertainLoop(plant, uncertainty, controller).bounds(tuned.gains) if has_set else None
    warnings = _box_warnings(name, tuned) + _robust_warnings(name, robustness, constraints)
    warnings += _bound_warnings(name, bounds)
    return _tuning(
        name, "pd", plant, tuned, tradeoff=curve, notes=tuple(notes),
        warnings=tuple(warnings), controller=controller, bounds=bounds,
        robustness=robustness,
    )  # fmt: skip


@dataclass(frozen=True)
class _Request:
    """How one call of :func:`tune` flies and over which models (its keyword options)."""

    controller: DigitalController
    inner_controller: DigitalController
    uncertainty: ParameterSet | None
    inner_uncertainty: ParameterSet | None
    confidence: float
    robust: bool
    has_set: bool
    levels: list[float] | None


def _tune_lateral(
    name: str,
    inner_name: str,
    process: LateralProcess,
    inner: InnerProcess,
    chosen: str,
    constraints: Constraints,
    notes: list[str],
    req: _Request,
) -> Tuning:
    """:func:`tune` of a lateral cascade: the inner PD, then the outer loop on it."""
    cascade_structure: CascadeStructure = "pd-pd" if chosen == "pd-pd" else "pd-pid"
    _check_rate(inner_name, inner, req.inner_controller)
    if not req.robust:
        result = _optimal(
            f"{name} cascade",
            lambda: tune_cascade(
                inner, process, cascade_structure, constraints,
                inner_controller=req.inner_controller, outer_controller=req.controller,
            ),
        )  # fmt: skip
        inner_tuned, outer_tuned = result.inner, result.outer
        inner_robust = outer_robust = None
        _check_rate(name, LateralCascade(inner, inner_tuned.gains, process), req.controller)
    else:
        inner_tuned, inner_robust = _robust_inner(
            inner_name, inner, None, req.inner_uncertainty, req.inner_controller, req.confidence
        )
        _check_rate(name, LateralCascade(inner, inner_tuned.gains, process), req.controller)
        outer_tuned, outer_robust = _robust_outer(
            name, inner, inner_tuned.gains, req.inner_uncertainty, req.inner_controller,
            process, req.uncertainty, req.controller, cascade_structure, constraints,
            req.confidence,
        )  # fmt: skip
    curve = None
    if req.levels:
        cascade = LateralCascade(inner, inner_tuned.gains, process, req.inner_controller)
        curve = robustness_curve(
            cascade, outer_tuned.structure, outer_tuned.reference, req.levels, constraints,
            req.controller,
        )  # fmt: skip
    inner_loop = UncertainLoop(inner, req.inner_uncertainty, req.inner_controller)
    outer_loop = UncertainLoop(
        inner, req.inner_uncertainty, req.controller, process, req.uncertainty,
        inner_tuned.gains, req.inner_controller,
    )  # fmt: skip
    inner_bounds = inner_loop.bounds(inner_tuned.gains) if req.has_set else None
    outer_bounds = outer_loop.bounds(outer_tuned.gains) if req.has_set else None
    inner_tuning = _tuning(
        inner_name, "pd", inner, inner_tuned, controller=req.inner_controller,
        bounds=inner_bounds, robustness=inner_robust,
        warnings=tuple(
            _robust_warnings(inner_name, inner_robust, constraints=None)
            + _bound_warnings(inner_name, inner_bounds)
        ),
    )  # fmt: skip
    warnings = _box_warnings(inner_name, inner_tuned) + _box_warnings(name, outer_tuned)
    warnings += _robust_warnings(name, outer_robust, constraints)
    warnings += _bound_warnings(name, outer_bounds)
    return _tuning(
        name, chosen, process, outer_tuned, inner=inner_tuning, tradeoff=curve,
        notes=tuple(notes), warnings=tuple(warnings), controller=req.controller,
        bounds=outer_bounds, robustness=outer_robust,
    )  # fmt: skip


def _check_rate(
    name: str, process: InnerProcess | LateralCascade, controller: DigitalController
) -> None:
    """A controller at least ten times faster than the loop's oscillation (else SpecError).

    The oscillation frequency is that of the seed's MRFT test of the loop (beta
    :data:`TEST_BETA`: the process's phase at ``-pi + arcsin(beta)``).
    """
    if controller.rate_hz is None:
        return
    grid = process_grid(process)
    omega = frequency_at_phase(
        process.frequency_response, -math.pi + math.asin(TEST_BETA), grid,
        process.frequency_response(grid), process.integrators,
    )  # fmt: skip
    w180 = float(np.asarray(omega).reshape(-1)[0])
    if math.isfinite(w180) and controller.rate_hz < 10.0 * w180 / (2 * math.pi):
        msg = (
            f"a {controller.rate_hz:g} Hz controller is too slow for the {name} loop: its "
            f"MRFT test oscillates at about {w180 / (2 * math.pi):.3g} Hz, and it must run "
            f"at least ten times faster ({10 * w180 / (2 * math.pi):.3g} Hz)"
        )
        raise SpecError(msg)


def _robust_inner(
    name: str,
    plant: InnerProcess,
    constraints: Constraints | None,
    uncertainty: ParameterSet | None,
    controller: DigitalController,
    confidence: float,
) -> tuple[LoopTuning, Robustness]:
    """The inner PD whose phase-margin floor (and request) hold over the set."""
    request = constraints or Constraints((INNER_PM_FLOOR_DEG, 90.0))
    loop = UncertainLoop(plant, uncertainty, controller)
    tuned, robustness = _optimal(
        f"{name} process",
        lambda: robust_tuning(
            _one_loop(plant, "pd", "step", request, controller), loop, request, confidence
        ),
    )
    _refuse_unstable(name, robustness)
    return tuned, robustness


def _robust_outer(
    name: str,
    inner: InnerProcess,
    inner_gains: PidGains,
    inner_set: ParameterSet | None,
    inner_controller: DigitalController,
    outer: LateralProcess,
    outer_set: ParameterSet | None,
    controller: DigitalController,
    structure: CascadeStructure,
    constraints: Constraints,
    confidence: float,
) -> tuple[LoopTuning, Robustness]:
    """The outer controller whose request holds over both loops' sets."""
    cascade = LateralCascade(inner, inner_gains, outer, inner_controller)
    shape: tuple[Structure, Reference] = ("pd", "step") if structure == "pd-pd" else ("pid", "ramp")
    loop = UncertainLoop(
        inner, inner_set, controller, outer, outer_set, inner_gains, inner_controller
    )
    grid = GriddedLoop(cascade, controller=controller)
    tuned, robustness = _optimal(
        f"{name} cascade",
        lambda: robust_tuning(
            _one_loop(cascade, shape[0], shape[1], constraints, controller, grid), loop,
            constraints,
            confidence,
        ),
    )  # fmt: skip
    _refuse_unstable(name, robustness)
    return tuned, robustness


def _one_loop(
    process: InnerProcess | LateralCascade,
    structure: Structure,
    reference: Reference,
    constraints: Constraints,
    controller: DigitalController,
    grid: GriddedLoop | None = None,
) -> Callable[[Constraints], LoopTuning]:
    """``constraints -> tuning`` of one loop on one grid, its baseline computed once."""
    grid = grid or GriddedLoop(process, controller=controller)
    baseline = tune_loop(process, structure, reference, constraints.baseline, grid)

    def tuned(request: Constraints) -> LoopTuning:
        return tune_loop(process, structure, reference, request, grid, baseline=baseline)

    return tuned


def _refuse_unstable(name: str, robustness: Robustness) -> None:
    if robustness.gain_margin <= 1.0:
        msg = (
            f"no {name} gains keep every model the test allows stable (lower gain margin "
            f"{robustness.gain_margin:.3g} at confidence {robustness.confidence:g}); "
            "re-test with a longer test, a faster log or less noise (dnnmrft plan)"
        )
        raise ConstraintError(msg)


#: A 95 % lower gain-margin bound below this says the test cannot vouch for the gains.
USELESS_BOUND = 1.1


def _bound_warnings(name: str, bounds: MarginBounds | None) -> list[str]:
    """A warning where the test's noise leaves the gain margin's lower bound useless."""
    if bounds is None or not bounds.gain_margin.lower_95 < USELESS_BOUND:
        return []
    gm = bounds.gain_margin
    return [
        (
            f"{name} loop: the test leaves the gain margin's 95 % lower bound at "
            f"{gm.lower_95:.3g} (value {gm.value:.3g}): the test cannot vouch for these gains; "
            "fly a longer test, log faster or with less noise (dnnmrft plan)"
        )
    ]


def _robust_warnings(
    name: str, robustness: Robustness | None, constraints: Constraints | None
) -> list[str]:
    if robustness is None or robustness.met:
        return []
    asked = []
    if constraints is not None and constraints.min_gain_margin is not None:
        asked.append(f"gain margin {constraints.min_gain_margin:g}")
    floor = constraints.box[0] if constraints is not None else INNER_PM_FLOOR_DEG
    asked.append(f"phase margin {floor:g} deg")
    return [
        (
            f"{name} loop: no gains meet {' and '.join(asked)} over the models the test "
            f"allows at confidence {robustness.confidence:g}; the best reach gain margin "
            f"{robustness.gain_margin:.3g} and phase margin {robustness.phase_margin_deg:.3g} "
            "deg there: a longer test, a faster log or less noise would allow more "
            "(dnnmrft plan)"
        )
    ]


@_quiet_numerics
def tune_named_loop(
    loop: str,
    process: InnerProcess | LateralProcess,
    inner: InnerProcess | None = None,
    structure: str | None = None,
    constraints: Constraints | None = None,
    controller: DigitalController = CONTINUOUS,
    inner_controller: DigitalController = CONTINUOUS,
) -> Tuning:
    """:func:`tune` with explicit outer ``constraints``.

    For callers that hold a :class:`Constraints` (the simulator's support loops).
    """
    name = loop_named(loop).name
    inner_name = LATERAL_LOOPS.get(name)
    if constraints is None or inner_name is not None:
        gm = None if constraints is None else constraints.min_gain_margin
        pm = None if constraints is None else constraints.min_phase_margin_deg
        return tune(
            name, process, inner=inner, structure=structure, gm=gm, pm=pm,
            controller=controller, inner_controller=inner_controller,
        )  # fmt: skip
    plant = _inner_process(name, process)
    tuned = tune_inner(plant, constraints, controller)
    return _tuning(name, "pd", plant, tuned, controller=controller)


def _describe(m: StabilityMargins) -> str:
    return f"gain margin {m.gain_margin:.3g}, phase margin {m.phase_margin_deg:.3g} deg"


def _flag(loop: str, m: StabilityMargins, gm_limit: float, pm_limit: float) -> list[str]:
    if not m.stable:
        return [f"{loop} loop is UNSTABLE ({_describe(m)})"]
    if m.gain_margin < gm_limit or m.phase_margin_deg < pm_limit:
        return [
            (
                f"{loop} loop is near instability ({_describe(m)}; "
                f"warning below {gm_limit:g} / {pm_limit:g} deg)"
            )
        ]
    if not math.isfinite(m.gain_margin) and not math.isfinite(m.phase_margin_deg):
        return [f"{loop} loop has no gain or phase crossover"]
    return []


@_quiet_numerics
def margins(
    loop: str,
    process: InnerProcess | LateralProcess,
    gains: PidGains,
    *,
    inner: InnerProcess | None = None,
    inner_gains: PidGains | None = None,
    warn_gm: float = 1.2,
    warn_pm: float = 6.0,
    controller: DigitalController = CONTINUOUS,
    inner_controller: DigitalController = CONTINUOUS,
) -> Margins:
    """Predict the margins of ``gains`` (and ``inner_gains``) on possibly new dynamics.

    The seed's Flight 2 analysis: Gains Set I on the payload dynamics gave GM 1.12 and
    PM 3.45 deg, and the vehicle crashed. A loop whose gain margin is below ``warn_gm``
    or phase margin below ``warn_pm`` (deg) is flagged as near instability.
    ``controller`` (and ``inner_controller``) say how the gains fly (continuous by
    default).
    """
    if not (math.isfinite(warn_gm) and warn_gm >= 1):
        msg = f"the warning gain margin must be a number >= 1, got {warn_gm:g}"
        raise SpecError(msg)
    if not (math.isfinite(warn_pm) and 0 <= warn_pm < 90):
        msg = f"the warning phase margin must be between 0 and 90 deg, got {warn_pm:g}"
        raise SpecError(msg)
    name = loop_named(loop).name
    for given, what in ((gains, name), (inner_gains, "inner")):
        if given is not None and given.kp == given.ki == given.kd == 0.0:
            msg = f"the {what} gains are all zero: there is no feedback to assess"
            raise SpecError(msg)
    notes = _domain_notes(name, process)
    warnings: list[str] = []
    inner_name = LATERAL_LOOPS.get(name)
    inner_result = None
    stable = True
    if inner_name is not None:
        if not isinstance(process, LateralProcess) or not isinstance(inner, InnerProcess):
            msg = (
                f"the {name} loop needs a lateral process (K, T2, tau) and the inner "
                f"{inner_name} process (K, T_prop, T1, tau)"
            )
            raise SpecError(msg)
        if inner_gains is None:
            msg = f"the {name} loop needs the gains of its inner {inner_name} loop"
            raise SpecError(msg)
        notes += _domain_notes(inner_name, inner)
        inner_margins = stability_margins(
            GriddedLoop(inner, controller=inner_controller), inner_gains
        )
        inner_result = LoopMargins(inner_name, inner, inner_gains, inner_margins, inner_controller)
        stable = inner_margins.stable
        warnings += _flag(inner_name, inner_margins, warn_gm, warn_pm)
        loop_margins = stability_margins(
            GriddedLoop(
                LateralCascade(inner, inner_gains, process, inner_controller),
                controller=controller,
            ),
            gains,
        )
    else:
        if inner is not None or inner_gains is not None:
            msg = f"an inner process and inner gains apply to x and y, not to {name}"
            raise SpecError(msg)
        loop_margins = stability_margins(
            GriddedLoop(_inner_process(name, process), controller=controller), gains
        )
    stable = stable and loop_margins.stable
    warnings += _flag(name, loop_margins, warn_gm, warn_pm)
    return Margins(
        loop=name, process=process, gains=gains, margins=loop_margins, stable=stable,
        inner=inner_result, warnings=tuple(warnings), notes=tuple(notes),
        controller=controller,
    )  # fmt: skip


@dataclass(frozen=True)
class WorkspaceTuning(Result):
    """Every loop identified in a workspace, tuned (``dnnmrft.tunings/2``).

    ``loops`` holds one :class:`Tuning` per identified loop, inner loops first (in the
    order of :data:`dnnmrft_cli.loops.LOOPS`), then the lateral cascades; each is what
    :func:`tune` gives for that loop alone. ``notes`` are remarks on the workspace
    (files that name no loop).
    """

    SCHEMA = "dnnmrft.tunings/3"
    #: ``/1`` wrote an infinite margin as ``null`` (read back as NaN); ``/2``'s tunings
    #: had no controller.
    READS = ("dnnmrft.tunings/1", "dnnmrft.tunings/2")

    workspace: str
    loops: tuple[Tuning, ...]
    notes: tuple[str, ...] = ()
