"""Refinement beyond the classes: fit the candidate model's simulated cycle to the measured one.

A class is at best within ``J*`` of the truth. Starting from the network's top classes,
a few damped Gauss-Newton (Levenberg-Marquardt) steps on the logarithms of the time
constants and delay fit the steady MRFT cycle that each candidate model produces to the
measured cycle:

* the model is flown in simulation by the ideal law at the beta *measured* from the
  log's switching points and with the measured relay bias (the real-time guards of the
  flight act through that switching; at ``STEPS_PER_PERIOD`` steps per measured period),
  its gain scaled so that ``|G(j W0)| = 1``;
* the residual is the output shape over the cycle's phase (the measured shape fitted by
  an affine map of the simulated one, so that noise on the logged extremes does not bias
  it) and ``WEIGHT_PERIOD`` times the log-ratio of the periods, plus a weak pull
  (``PRIOR``) towards the starting class that settles directions the cycle cannot see;
* every candidate and its finite-difference Jacobian are one batch of the simulator.

The best candidate replaces the best class only where its fit error is lower. Time
constants stay within ``BOUND_FACTOR`` of the domain's box; a fit that ends outside the
box itself is reported, not hidden.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from dnnmrft_cli.identification.features import PHASE_POINTS
from dnnmrft_cli.identification.flights import predicted_period, unit_gain
from dnnmrft_cli.mrft.kernel import simulate_mrft_compiled
from dnnmrft_cli.mrft.law import MrftParameters
from dnnmrft_cli.mrft.segments import find_segments
from dnnmrft_cli.plant.cascade import LateralCascade
from dnnmrft_cli.plant.models import InnerProcess
from dnnmrft_cli.serialise import Result

__all__ = ["Fit", "MeasuredCycle", "Model", "fit_cycle", "recover_gain"]

Array = NDArray[np.float64]
#: Builds the (batched) process of parameter rows ``(M, P)`` (seconds), gains unset.
Model = Callable[[Array], InnerProcess | LateralCascade]

STEPS_PER_PERIOD = 400
#: Longest simulation step [s].
MAX_STEP_S = 2.5e-4
#: Cycles simulated before the one compared.
SETTLE_CYCLES = 4
WEIGHT_PERIOD = 3.0
PRIOR = 0.02
BOUND_FACTOR = 1.5
ITERATIONS = 8
#: Grid points added to the starts.
GRID_STARTS = 2
#: Relative step of the finite differences (in log parameters).
DIFF_STEP = 0.02


@dataclass(frozen=True)
class MeasuredCycle:
    """What the fit compares against: the normalised cycle shape, period, beta and bias."""

    shape: Array
    period_s: float
    beta: float
    bias: float

    @classmethod
    def from_features(cls, features: Array) -> MeasuredCycle:
        """From a feature vector (:mod:`.features`).

        The relay bias that matters is the command's offset from the process's trim,
        which a log does not record; over a steady cycle of an integrating process the
        mean input is zero, so it follows from the duty cycle ``d``: ``bias / h = 1 - 2 d``.
        """
        duty = float(features[PHASE_POINTS + 1])
        return cls(
            np.asarray(features[:PHASE_POINTS], dtype=float),
            math.exp(float(features[PHASE_POINTS])),
            float(features[PHASE_POINTS + 2]),
            1.0 - 2.0 * duty,
        )


@dataclass(frozen=True)
class Fit(Result):
    """The best parameters found, their fit error and that of the best start."""

    parameters: Array
    error: float
    start_error: float
    start_index: int
    refined: bool
    iterations: int


def _simulate(model: Model, rows: Array, cycle: MeasuredCycle) -> tuple[Array, Array]:
    """Shapes ``(M, PHASE_POINTS)`` and periods ``(M,)`` of the cycles of ``rows``."""
    beta = float(np.clip(cycle.beta, -0.95, 0.95))
    process = unit_gain(model(rows), beta)
    longest = float(np.nanmax(predicted_period(process, beta), initial=cycle.period_s))
    dt = _step(process, cycle)
    duration = (SETTLE_CYCLES + 2.2) * min(max(longest, cycle.period_s), 3 * cycle.period_s)
    law = MrftParameters(beta=beta, h=1.0, bias=cycle.bias, hold_time_s=0.0, confirm_samples=1)
    response = simulate_mrft_compiled(process, law, dt=dt, duration=duration)
    t = response.t
    shapes = np.full((rows.shape[0], PHASE_POINTS), np.nan)
    periods = np.full(rows.shape[0], np.nan)
    rows_u, rows_e = np.atleast_2d(response.u), np.atleast_2d(response.e)
    for m, (u, e) in enumerate(zip(rows_u, rows_e, strict=True)):
        rises = np.flatnonzero(u[1:] > u[:-1]) + 1
        if rises.size < 3:
            continue
        first, last = int(rises[-2]), int(rises[-1])
        # The cycle from one rising edge to the next, linearly interpolated at the phase
        # points, normalised like the log's cycle (extremes at +-1).
        y = -e[first : last + 1]
        top, bottom = float(y.max()), float(y.min())
        if not top > bottom:
            continue
        phase = np.arange(PHASE_POINTS) * ((last - first) / PHASE_POINTS)
        shapes[m] = (np.interp(phase, np.arange(y.size), y) - 0.5 * (top + bottom)) / (
            0.5 * (top - bottom)
        )
        periods[m] = t[last] - t[first]
    return shapes, periods


def _step(process: InnerProcess | LateralCascade, cycle: MeasuredCycle) -> float:
    """The simulation step: ``STEPS_PER_PERIOD`` per measured period, at most ``MAX_STEP_S``.

    The model stands for the continuous process: a coarse step would add its own hold
    delay (half a step) to the loop, which for a fast attitude loop is as long as the
    process delay itself (at 3 ms the QDrone roll cycle lengthens by 4 %). The
    controller's sampling in flight is part of the delay the fit finds.
    """
    del process
    return min(cycle.period_s / STEPS_PER_PERIOD, MAX_STEP_S)


def _residuals(shapes: Array, periods: Array, cycle: MeasuredCycle, prior: Array) -> Array:
    """``(M, R)`` residual vectors (module docstring); rows of failed cycles are ``nan``.

    The affine map ``a s + c`` of each simulated shape ``s`` closest to the measured one
    is solved in closed form (least squares on two unknowns).
    """
    target = cycle.shape
    mean_s = shapes.mean(axis=1, keepdims=True)
    centred = shapes - mean_s
    variance = np.sum(centred**2, axis=1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        slope = np.sum(centred * (target - target.mean()), axis=1, keepdims=True) / variance
        fitted = target.mean() + slope * centred
        shape_error = (target - fitted) / math.sqrt(PHASE_POINTS)
        period_error = WEIGHT_PERIOD * np.log(periods / cycle.period_s)
    out = np.concatenate([shape_error, period_error[:, None], PRIOR * prior], axis=1)
    bad = ~(np.all(np.isfinite(shapes), axis=1) & np.isfinite(periods) & (variance[:, 0] > 0))
    out[bad] = np.nan
    return np.asarray(out)


def _grid_starts(
    model: Model, cycle: MeasuredCycle, box: tuple[Array, Array], per_axis: int, keep: int
) -> Array:
    """The ``keep`` best points (log parameters) of a log grid of the box, one simulation."""
    low, high = np.log(np.asarray(box[0], dtype=float)), np.log(np.asarray(box[1], dtype=float))
    axes = [np.linspace(lo, hi, per_axis) for lo, hi in zip(low, high, strict=True)]
    points = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, low.size)
    shapes, periods = _simulate(model, np.exp(points), cycle)
    res = _residuals(shapes, periods, cycle, np.zeros_like(points))
    cost = np.where(np.isfinite(res).all(axis=1), np.sum(res**2, axis=1), np.inf)
    best = np.argsort(cost)[:keep]
    return np.asarray(points[best[np.isfinite(cost[best])]])


def fit_cycle(
    model: Model,
    cycle: MeasuredCycle,
    starts: Sequence[Array],
    box: tuple[Array, Array],
    iterations: int = ITERATIONS,
    grid: int = 0,
) -> Fit:
    """Levenberg-Marquardt from each of ``starts`` (parameter rows, seconds); the best fit.

    ``box`` is the domain's ``(low, high)``; parameters stay within ``BOUND_FACTOR`` of it.
    ``grid`` > 0 adds the ``GRID_STARTS`` best points of a ``grid``-per-axis log grid of
    the box to the starts (the fit has local minima; the grid costs one simulation).
    Each iteration is one simulation: every start's trial point and its finite-difference
    probes; a rejected trial falls back to the start's previous point and Jacobian.
    The weak pull of each start is towards its own starting point.
    """
    low = np.log(np.asarray(box[0], dtype=float) / BOUND_FACTOR)
    high = np.log(np.asarray(box[1], dtype=float) * BOUND_FACTOR)
    origin = np.clip(np.log(np.asarray(starts, dtype=float)), low, high)
    n_starts = origin.shape[0]
    if grid > 0:
        origin = np.concatenate([origin, _grid_starts(model, cycle, box, grid, GRID_STARTS)])
    k, p = origin.shape
    scale = (high - low) / (2 * math.log(BOUND_FACTOR) + 1.0)
    probe = DIFF_STEP * np.eye(p)

    def evaluate(points: Array) -> tuple[Array, Array]:
        """Residuals at ``points (K, P)`` and their Jacobians ``(K, R, P)``, one simulation."""
        rows = np.concatenate([points[:, None, :], points[:, None, :] + probe[None]], axis=1)
        shapes, periods = _simulate(model, np.exp(rows.reshape(-1, p)), cycle)
        anchors = np.repeat(origin, p + 1, axis=0)
        res = _residuals(shapes, periods, cycle, (rows.reshape(-1, p) - anchors) / scale)
        res = res.reshape(k, p + 1, -1)
        jac = np.moveaxis((res[:, 1:, :] - res[:, :1, :]) / DIFF_STEP, 1, 2)
        return res[:, 0, :], jac

    def total(res: Array) -> Array:
        return np.where(np.isfinite(res).all(axis=1), np.sum(res**2, axis=1), np.inf)

    theta = origin.copy()
    current, jac = evaluate(theta)
    cost = total(current)
    start_cost = cost.copy()
    damping = np.full(k, 1e-2)
    steps = 0
    for _ in range(iterations):
        trial = theta.copy()
        for j in range(k):
            jj = jac[j]
            if not (np.isfinite(cost[j]) and np.all(np.isfinite(jj))):
                continue
            normal = jj.T @ jj
            lhs = normal + damping[j] * np.diag(np.diag(normal) + 1e-9)
            trial[j] = np.clip(theta[j] + np.linalg.solve(lhs, -jj.T @ current[j]), low, high)
        if np.array_equal(trial, theta):
            break
        steps += 1
        res, trial_jac = evaluate(trial)
        new_cost = total(res)
        better = new_cost < cost
        theta[better], current[better], cost[better] = trial[better], res[better], new_cost[better]
        jac[better] = trial_jac[better]
        damping = np.where(better, damping / 3, damping * 10)
    best = int(np.argmin(cost))
    best_start = int(np.argmin(start_cost[:n_starts]))
    refined = bool(cost[best] < start_cost[best_start])
    chosen = theta[best] if refined else origin[best_start]
    return Fit(
        parameters=np.exp(chosen),
        error=float(math.sqrt(cost[best] if refined else start_cost[best_start])),
        start_error=float(math.sqrt(start_cost[best_start])),
        start_index=best if refined else best_start,
        refined=refined,
        iterations=steps,
    )


def recover_gain(
    model: Model, parameters: Array, cycle: MeasuredCycle, amplitude: float, h: float
) -> float:
    """The process gain from the measured amplitude: exact for the fitted model.

    The fitted model (gain scaled to ``|G(j W0)| = 1``) is flown once more with the
    relay at ``h = 1``, and its cycle is measured by the same segment finder as the
    log's; the gain is that model's times ``(amplitude / h) / a_sim``.
    """
    beta = float(np.clip(cycle.beta, -0.95, 0.95))
    process = unit_gain(model(np.asarray(parameters, dtype=float)[None]), beta)
    dt = _step(process, cycle)
    law = MrftParameters(beta=beta, h=1.0, bias=cycle.bias, hold_time_s=0.0, confirm_samples=1)
    duration = (SETTLE_CYCLES + 6) * cycle.period_s * 1.3
    response = simulate_mrft_compiled(process, law, dt=dt, duration=duration)
    u, y = np.atleast_2d(response.u)[0], -np.atleast_2d(response.e)[0]
    segments = find_segments(response.t, u, y, reference=np.zeros_like(response.t))
    if not segments or not math.isfinite(segments[-1].amplitude):
        return math.nan
    a_sim = max(segments, key=lambda s: s.n_cycles).amplitude
    gain = _unit_gain_value(process)
    return gain * (amplitude / h) / a_sim


def _unit_gain_value(process: InnerProcess | LateralCascade) -> float:
    value = process.outer.K if isinstance(process, LateralCascade) else process.K
    return float(np.reshape(np.asarray(value, dtype=float), -1)[0])
