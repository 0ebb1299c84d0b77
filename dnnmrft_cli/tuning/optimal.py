"""ISE-optimal tuning through the homogeneous tuning rules (seed section V).

The decision variables are those of a homogeneous rule, not the gains themselves
(the seed found that this removes the local minima of the parallel form):

* phase-margin form ``(beta, phi_m[, c2])`` when no gain margin is asked for;
* gain-margin form ``(beta, gamma_m[, c2])`` when ``min_gain_margin`` is set, so that the
  constraint is a bound on ``gamma_m``.

For every candidate the MRFT test point ``Omega_0`` of the process at ``beta`` is solved
on its exact frequency response, the gains follow from the rule, and the exact ISE comes
from :func:`integral_square_error`. A vectorised coarse search over the whole box is
followed by a bounded Nelder-Mead refinement. Margin constraints are enforced on the
loop's true margins (all crossovers, so conditionally stable loops are handled), not only
on the rule's nominal ones.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, replace
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from dnnmrft_cli.errors import ConstraintError, UnstableLoopError
from dnnmrft_cli.mrft.describing_function import harmonic_balance_phase
from dnnmrft_cli.plant.controller import PidGains
from dnnmrft_cli.plant.digital import CONTINUOUS, DigitalController
from dnnmrft_cli.plant.frequency import FrequencyResponse, frequency_at_phase
from dnnmrft_cli.serialise import Result
from dnnmrft_cli.spline import CubicSpline
from dnnmrft_cli.tuning.homogeneous_rules import TuningRule, gm_rule, pm_rule
from dnnmrft_cli.tuning.ise import gains_ise, integral_square_error
from dnnmrft_cli.tuning.loop import GriddedLoop, Reference, grid_margins
from dnnmrft_cli.tuning.margins import StabilityMargins, stability_margins
from dnnmrft_cli.tuning.nelder_mead import nelder_mead

__all__ = ["Constraints", "LoopTuning", "Structure", "tune_loop"]

Structure = Literal["pd", "pid"]
Array = NDArray[np.float64]

#: Test-phase parameter range searched. The reference code's is [-0.9, -0.1]; the lateral
#: PID's ISE optimum lies beyond -0.9 on the seed's QDrone, and slow lateral processes
#: have theirs at beta > 0 (phase-lead rules), so the search covers both.
BETA_RANGE = (-0.99, 0.9)
#: ``c2 = T_i / (2 pi / Omega_0)`` range searched for a PID, in periods of the test.
C2_RANGE = (0.05, 50.0)
#: Largest gain margin the gain-margin form searches.
GM_CEILING = 20.0


@dataclass(frozen=True)
class Constraints(Result):
    """Margin constraints of one loop.

    ``phase_margin_deg`` is the loop's phase-margin box (the inner loop's is ``(20, 90)``,
    the reference code's), part of the problem itself. The robust-tuning constraints
    are ``min_gain_margin`` (the ``gamma_m`` lower bound) and ``min_phase_margin_deg``
    (raises the box's lower end); ``None`` leaves them off, and the ISE increase is
    measured against the optimum without them. ``beta_range`` is the box of the rule's
    test-phase parameter.
    """

    phase_margin_deg: tuple[float, float] = (0.5, 90.0)
    min_gain_margin: float | None = None
    beta_range: tuple[float, float] = BETA_RANGE
    min_phase_margin_deg: float | None = None

    def __post_init__(self) -> None:
        lo, hi = self.phase_margin_deg
        if not 0 < lo < hi <= 90:
            msg = f"phase margin bounds must satisfy 0 < min < max <= 90 deg, got [{lo:g}, {hi:g}]"
            raise ConstraintError(msg)
        b_lo, b_hi = self.beta_range
        if not -1 < b_lo < b_hi < 1:
            msg = f"beta range must satisfy -1 < min < max < 1, got [{b_lo:g}, {b_hi:g}]"
            raise ConstraintError(msg)
        gm = self.min_gain_margin
        if gm is not None and not 1.0 < gm < GM_CEILING:
            msg = f"minimum gain margin must be in (1, {GM_CEILING:g}), got {gm:g}"
            raise ConstraintError(msg)
        pm = self.min_phase_margin_deg
        if pm is not None and not 0 < pm < hi:
            msg = f"minimum phase margin must be in (0, {hi:g}) deg, got {pm:g}"
            raise ConstraintError(msg)

    @property
    def is_default(self) -> bool:
        """True when only the phase-margin box applies."""
        return self.min_gain_margin is None and self.min_phase_margin_deg is None

    @property
    def box(self) -> tuple[float, float]:
        """The phase-margin interval searched: the box, raised by ``min_phase_margin_deg``."""
        lo, hi = self.phase_margin_deg
        return (max(lo, self.min_phase_margin_deg or lo), hi)

    @property
    def baseline(self) -> Constraints:
        """The same problem without the robust-tuning constraints."""
        return replace(self, min_gain_margin=None, min_phase_margin_deg=None)

    def met_by(self, margins: StabilityMargins) -> bool:
        """Whether ``margins`` satisfy every constraint (to 0.1 % / 0.05 deg)."""
        lo, hi = self.box
        if not lo - 0.05 <= margins.phase_margin_deg <= hi + 0.05:
            return False
        gm = self.min_gain_margin
        return gm is None or margins.gain_margin >= gm * (1 - 1e-3)


@dataclass(frozen=True)
class LoopTuning:
    """Result of one optimal tuning: gains, the rule behind them, margins and cost."""

    structure: Structure
    reference: Reference
    gains: PidGains
    rule: dict[str, float]
    margins: StabilityMargins
    ise: float
    ise_unconstrained: float
    constraints: Constraints

    @property
    def ise_increase_pct(self) -> float:
        """ISE increase over the unconstrained optimum, percent."""
        return 100.0 * (self.ise / self.ise_unconstrained - 1.0)


@dataclass(frozen=True)
class _Problem:
    """One optimisation: the process on its grid, what to tune, and the constraints.

    ``check_margins`` adds the penalty on the loop's true (grid) margins to the cost;
    without it only the rule's own box applies, which is exact for loops with a single
    crossover and is verified afterwards.
    """

    loop: GriddedLoop
    structure: Structure
    reference: Reference
    constraints: Constraints
    check_margins: bool = True

    @property
    def gm_form(self) -> bool:
        return self.constraints.min_gain_margin is not None

    def bounds(self) -> list[tuple[float, float]]:
        if self.gm_form:
            margin = (float(self.constraints.min_gain_margin or 1.0), GM_CEILING)
        else:
            lo, hi = self.constraints.box
            margin = (math.radians(lo), math.radians(hi))
        out = [self.constraints.beta_range, margin]
        if self.structure == "pid":
            out.append((math.log10(C2_RANGE[0]), math.log10(C2_RANGE[1])))
        return out

    def rule(self, params: Array) -> TuningRule:
        beta, margin = params[:, 0], params[:, 1]
        c2 = 10.0 ** params[:, 2] if self.structure == "pid" else np.full(beta.shape, np.inf)
        return gm_rule(beta, margin, c2) if self.gm_form else pm_rule(beta, margin, c2)

    def test_point(self, beta: Array) -> tuple[Array, Array]:
        process = self.loop.process
        omega0 = frequency_at_phase(
            process.frequency_response,
            harmonic_balance_phase(beta),
            self.loop.grid,
            self.loop.response,
            process.integrators,
        )
        safe = np.where(np.isfinite(omega0), omega0, 1.0)
        magnitude = np.abs(process.frequency_response(safe))
        return omega0, magnitude

    @functools.cached_property
    def _test_point_table(self) -> CubicSpline | None:
        """Spline of ``log Omega_0`` and ``log |P(j Omega_0)|`` (two columns) over the beta box.

        The optimiser only needs a smooth map from the rule's variables to gains; the
        final result is recomputed with the exact test point. ``None`` when the process
        phase does not reach every test phase of the box on the grid.
        """
        lo, hi = self.constraints.beta_range
        nodes = np.linspace(lo, hi, 41)
        omega0, magnitude = self.test_point(nodes)
        if not np.all(np.isfinite(omega0)):
            return None
        return CubicSpline.fit(nodes, np.log(np.stack([omega0, magnitude], axis=1)))

    def gains(
        self, params: Array, exact: bool = True
    ) -> tuple[Array, Array, Array, TuningRule, Array, Array]:
        """Gains of each row of ``params`` (``kp`` is ``nan`` for an infeasible rule)."""
        rule = self.rule(params)
        table = None if exact else self._test_point_table
        if table is None:
            omega0, magnitude = self.test_point(params[:, 0])
        else:
            omega0, magnitude = np.exp(table(params[:, 0])).T
        kp, ki, kd = rule.gains(np.where(np.isfinite(omega0), omega0, 1.0), magnitude)
        bad = ~rule.valid | ~np.isfinite(omega0)
        kp = np.where(bad, np.nan, kp)
        return kp, ki, kd, rule, omega0, magnitude

    def cost(self, params: Array) -> Array:
        """Penalised ISE of each row of ``params``; ``inf`` for infeasible rules."""
        kp, ki, kd, _, _, _ = self.gains(params, exact=False)
        ok = np.isfinite(kp) & np.isfinite(ki) & np.isfinite(kd)
        kp, ki, kd = (np.where(ok, v, 1.0) for v in (kp, ki, kd))
        value = integral_square_error(self.loop, kp, ki, kd, self.reference)
        if not self.check_margins:
            return np.where(ok & np.isfinite(value), value, np.inf)
        open_loop = self.loop.loop_response(kp, ki, kd)
        gm, pm = grid_margins(self.loop, open_loop, ki)
        lo, hi = self.constraints.box
        violation = np.maximum(lo - pm, 0.0) / 10.0 + np.maximum(pm - hi, 0.0) / 10.0
        if self.constraints.min_gain_margin is not None:
            violation += np.maximum(self.constraints.min_gain_margin - gm, 0.0)
        penalised = value * (1.0 + 1100.0 * violation)
        return np.where(ok & np.isfinite(value), penalised, np.inf)


def _coarse_points(bounds: list[tuple[float, float]], per_axis: int) -> Array:
    axes = [np.linspace(lo, hi, per_axis) for lo, hi in bounds]
    mesh = np.meshgrid(*axes, indexing="ij")
    return np.stack([m.reshape(-1) for m in mesh], axis=1)


def _optimise(problem: _Problem) -> Array:
    bounds = problem.bounds()
    per_axis = 11 if len(bounds) == 2 else 9
    points = _coarse_points(bounds, per_axis)
    costs = problem.cost(points)
    if not np.isfinite(costs).any():
        msg = "no stable controller of this structure meets the constraints"
        raise ConstraintError(msg)
    scale = float(np.min(costs))
    order = np.argsort(costs)
    # Margin-constrained problems have a rougher cost: give them more starts.
    n_starts = len(bounds) - (0 if problem.check_margins else 1)
    starts = points[order[:n_starts]]
    best_x, best_f = starts[0], 1.0
    lower = np.array([b[0] for b in bounds])
    upper = np.array([b[1] for b in bounds])
    step = (upper - lower) / (per_axis - 1)

    def refine(start: Array, size: Array) -> tuple[Array, float]:
        simplex = np.clip(np.vstack([start, start + np.diag(size)]), lower, upper)
        # A vertex pushed back onto a bound would collapse the simplex: step inwards.
        simplex[1:] = np.where(simplex[1:] == simplex[0], simplex[0] - np.diag(size), simplex[1:])
        result = nelder_mead(
            lambda x: float(problem.cost(x[None, :])[0]) / scale,
            simplex,
            np.array(bounds),
            xatol=1e-4,
            fatol=1e-7,
            maxfev=300,
        )
        return result.x, result.fun

    for start in starts:
        x, f = refine(start, step)
        if f < best_f:
            best_x, best_f = x, f
    if problem.check_margins:
        # Nelder-Mead stalls on the kinks of a penalised cost: restart once, smaller.
        x, f = refine(best_x, step / 4)
        if f < best_f:
            best_x = x
    return np.asarray(best_x)


def _result(problem: _Problem, params: Array, ise_unconstrained: float | None) -> LoopTuning:
    kp, ki, kd, rule, omega0, magnitude = problem.gains(params[None, :])
    gains = PidGains(float(kp[0]), float(ki[0]), float(kd[0]))
    margins = stability_margins(problem.loop, gains)
    ise = gains_ise(problem.loop, gains, problem.reference)
    if not (margins.stable and math.isfinite(ise)):
        msg = "the optimal controller came out unstable; the process is outside what can be tuned"
        raise UnstableLoopError(msg)
    margin_name = "gamma_m" if problem.gm_form else "phi_m_deg"
    margin_value = params[1] if problem.gm_form else math.degrees(params[1])
    info = {
        "beta": float(params[0]),
        margin_name: float(margin_value),
        "c1": float(rule.c1[0]),
        "c2": float(rule.c2[0]),
        "c3": float(rule.c3[0]),
        "omega0_rad_s": float(omega0[0]),
        "process_gain_at_omega0": float(magnitude[0]),
    }
    return LoopTuning(
        structure=problem.structure,
        reference=problem.reference,
        gains=gains,
        rule=info,
        margins=margins,
        ise=ise,
        ise_unconstrained=ise if ise_unconstrained is None else ise_unconstrained,
        constraints=problem.constraints,
    )


def _pm_form(
    loop: GriddedLoop, structure: Structure, reference: Reference, constraints: Constraints
) -> LoopTuning:
    """Optimum over the phase-margin box (``constraints`` without a gain margin).

    First with the box on the rule's nominal margin alone (exact when the loop crosses
    0 dB once); if the result's true phase margin leaves the box, again with the
    penalty on the loop's true margins.
    """
    fast = _Problem(loop, structure, reference, constraints, check_margins=False)
    result = _result(fast, _optimise(fast), None)
    if constraints.met_by(result.margins):
        return result
    checked = _Problem(loop, structure, reference, constraints, check_margins=True)
    return _result(checked, _optimise(checked), None)


def tune_loop(
    process: FrequencyResponse,
    structure: Structure = "pd",
    reference: Reference = "step",
    constraints: Constraints | None = None,
    loop: GriddedLoop | None = None,
    controller: DigitalController = CONTINUOUS,
    baseline: LoopTuning | None = None,
) -> LoopTuning:
    """ISE-optimal PD or PID for ``process`` and a unit step or ramp reference.

    ``controller`` is how the gains will fly (continuous by default); a given ``loop``
    carries its own. ``baseline`` is the optimum of the same loop without the
    robust-tuning constraints where the caller has it (a search that tunes one loop
    under many requests), else computed.

    ``constraints`` default to the unconstrained problem with the phase margin in
    (0.5, 90) deg. With robust-tuning constraints (``min_gain_margin``,
    ``min_phase_margin_deg``) the optimum without them is computed too, so that the ISE
    increase is reported. Raises :class:`ConstraintError` when nothing meets them.
    """
    constraints = constraints or Constraints()
    loop = loop or GriddedLoop(process, controller=controller)
    if reference == "ramp" and structure == "pd" and process.integrators < 2:
        msg = "a PD on this loop has a steady-state error to a ramp: use a PID (pd-pid)"
        raise ConstraintError(msg)
    unconstrained = baseline or _pm_form(loop, structure, reference, constraints.baseline)
    if constraints.is_default:
        return unconstrained
    if constraints.met_by(unconstrained.margins):
        return replace(unconstrained, constraints=constraints)
    tuned = None
    if constraints.min_phase_margin_deg is not None or constraints.min_gain_margin is None:
        # The phase-margin form under the raised box; with a gain margin too, it is the
        # answer where it already meets it (the gain-margin form's gamma_m box ends at
        # GM_CEILING on the rule's continuous loop, short of some sampled loops' optimum).
        tuned = _pm_form(loop, structure, reference, replace(constraints, min_gain_margin=None))
        if not constraints.met_by(tuned.margins):
            tuned = None if constraints.min_gain_margin is not None else tuned
    if tuned is None:
        problem = _Problem(loop, structure, reference, constraints)
        tuned = _result(problem, _optimise(problem), None)
    if not constraints.met_by(tuned.margins):
        msg = f"no {structure.upper()} meets {_describe(constraints)}"
        raise ConstraintError(msg)
    # The constrained set lies inside the unconstrained one: a better constrained
    # optimum means the baseline search stopped short, and it is the baseline.
    return replace(tuned, ise_unconstrained=min(unconstrained.ise, tuned.ise))


def _describe(constraints: Constraints) -> str:
    parts = []
    if constraints.min_gain_margin is not None:
        parts.append(f"a gain margin of {constraints.min_gain_margin:g}")
    lo, hi = constraints.box
    parts.append(f"a phase margin in [{lo:g}, {hi:g}] deg")
    return " and ".join(parts)
