"""Refinement beyond the classes: fit the candidate model's periodic cycle to the measured one.

A class is at best within ``J*`` of the truth. Starting from the network's top classes,
a few damped Gauss-Newton (Levenberg-Marquardt) steps on the logarithms of the time
constants and delay fit each candidate model's steady cycle to the measured one.

The model's cycle is computed exactly, without stepping time: a steady MRFT cycle is the
periodic response of the linear process to the relay's rectangular wave, and the
measured cycle fixes that wave (its period ``T`` and the fraction ``d`` of it at
``+h``; the mean input of an integrating process's steady cycle is zero, so the relay
bias is ``1 - 2d`` of ``h``). Its Fourier series,

    y(t) = 2 Re sum_{k >= 1} G(j k w) c_k e^{j k w t},   c_k = (1 - e^{-j 2 pi k d}) / (j pi k),

with ``w = 2 pi / T`` and the true delay in ``G``, gives the output over the cycle. The
fitted model is then one whose periodic response to the measured wave has the measured
shape and switches where the measured cycle switched, that is, has the measured beta
(the setpoint-free ratio of :mod:`dnnmrft_cli.mrft.beta`: ``(y(dT) - y(T)) /
(y_hi - y_lo)``, extremes of the output in the ``-h`` and ``+h`` states).

The measured cycle is, where the segment has them, every logged output sample of its
last steady cycles folded onto one period (:mod:`dnnmrft_cli.mrft.folded_cycle`).
Residual: at each folded sample, the output less its least-squares fit by the model's
periodic response at the sample's phase, an offset, a drift and the free response of the
model's lags (``modes``: the rest of the transient in the earliest cycles), as a
fraction of the samples' amplitude; then a weak pull (``PRIOR``) towards the starting
point, which settles directions the cycle cannot see. The samples' phases run from the
measured switching instants, so the fit already matches the output where the relay
switched: a beta residual beside them only pulls the fit towards the beta measured at
the few samples next to the switches, noisier than the samples themselves (on 200
held-out inner tests, dropping it took the 95th percentile of the phase-margin error
from 3.9 to 3.2 deg). Without folded samples the shape at ``PHASE_POINTS`` phase points
of one resampled cycle takes the samples' place (the measured shape fitted by an affine
map of the model's), with ``WEIGHT_BETA`` times the beta difference. The real-time
guards of the flight act through the switching instants, which the wave takes from the
log.

The fit has local minima, so besides the given starts (the network's top classes) it
can start from the best points of a log grid of the box (:func:`fit_cycle`'s ``grid``).
The best fit replaces the best start only where its error is lower. The parameters stay
in the domain's box: the cycle does not tell every direction apart (a longer lag for a
shorter delay), and the box is what is known of the vehicle besides the cycle.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from functools import cached_property

import numpy as np
from numpy.typing import NDArray

from dnnmrft_cli.identification.features import PHASE_POINTS
from dnnmrft_cli.identification.wave_response import RelayWave, place_switches, wave_response
from dnnmrft_cli.mrft.folded_cycle import FoldedCycle
from dnnmrft_cli.plant.frequency import FrequencyResponse
from dnnmrft_cli.serialise import Result

__all__ = [
    "Fit",
    "FitInformation",
    "MeasuredCycle",
    "Model",
    "fit_cycle",
    "fit_error",
    "fit_information",
    "periodic_cycle",
    "recover_gain",
    "with_placed_switches",
]

Array = NDArray[np.float64]
#: Builds the batched process (unit gain) of parameter rows ``(M, P)`` [s].
Model = Callable[[Array], FrequencyResponse]

#: Harmonics of the Fourier series (the output's decay as ``1/k^3`` or faster).
HARMONICS = 48
#: Samples of the cycle for its extremes (a multiple of ``PHASE_POINTS``).
SAMPLES = 2 * PHASE_POINTS
WEIGHT_BETA = 1.0
PRIOR = 0.02
ITERATIONS = 8
#: Grid points added to the starts.
GRID_STARTS = 2
#: Step of the finite differences (in log parameters).
DIFF_STEP = 0.02


@dataclass(frozen=True)
class MeasuredCycle:
    """What the fit compares against: the shape over the phase, period, duty, beta.

    With ``samples`` (the steady cycles folded onto one period: phases, outputs, times)
    the fit compares the model's periodic response with every folded sample instead of
    with ``shape`` (module docstring).
    """

    shape: Array
    period_s: float
    duty: float
    beta: float
    samples: tuple[Array, Array, Array] | None = None
    #: With the samples: the model answers this logged wave (:mod:`.wave_response`)
    #: instead of the periodic mean wave.
    wave: RelayWave | None = None

    def with_folded(self, folded: FoldedCycle) -> MeasuredCycle:
        """The same cycle measured on the folded samples (their period and duty)."""
        t = np.asarray(folded.t, dtype=float)
        samples = (np.asarray(folded.phase, dtype=float), np.asarray(folded.y, dtype=float),
                   t - t[0])  # fmt: skip
        return replace(self, period_s=folded.period_s, duty=folded.duty, samples=samples)

    def with_logged_wave(self, folded: FoldedCycle) -> MeasuredCycle | None:
        """The folded cycle compared with the model's answer to the logged wave.

        ``None`` where the segment's switches do not span the samples.
        """
        widths = folded.switch_width if folded.switch_width.size else None
        wave = RelayWave.around(
            folded.switch_t, folded.switch_rising, np.asarray(folded.t, dtype=float),
            folded.period_s, widths,
        )  # fmt: skip
        return None if wave is None else replace(self.with_folded(folded), wave=wave)

    @cached_property
    def sample_basis(self) -> NDArray[np.complex128]:
        """``exp(j 2 pi k phase)`` over the harmonics and the folded samples' phases."""
        if self.samples is None:
            return np.zeros((HARMONICS, 0), dtype=complex)
        k = np.arange(1, HARMONICS + 1)
        return np.asarray(np.exp(2j * np.pi * np.outer(k, self.samples[0])), dtype=complex)

    @cached_property
    def sample_scale(self) -> float:
        """The folded outputs' amplitude: ``sqrt(2)`` times their deviation from a line.

        (A sinusoid's amplitude from its standard deviation: the residual is a fraction
        of the amplitude.)
        """
        if self.samples is None:
            return 1.0
        _, y, t = self.samples
        trend = np.column_stack([np.ones_like(t), t])
        coef, *_ = np.linalg.lstsq(trend, y, rcond=None)
        return float(math.sqrt(2.0) * np.std(y - trend @ coef)) or 1.0

    @classmethod
    def from_features(cls, features: Array, beta: float | None = None) -> MeasuredCycle:
        """From a feature vector (:mod:`.features`); ``beta`` replaces the feature's."""
        return cls(
            np.asarray(features[:PHASE_POINTS], dtype=float),
            math.exp(float(features[PHASE_POINTS])),
            float(features[PHASE_POINTS + 1]),
            float(features[PHASE_POINTS + 2]) if beta is None else beta,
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


def _harmonics(model: Model, rows: Array, period_s: float, duty: float) -> NDArray[np.complex128]:
    """``G(j k w) c_k`` ``(M, K)``: the periodic response's Fourier coefficients (halved)."""
    k = np.arange(1, HARMONICS + 1)
    omega = np.asarray(k * (2 * np.pi / period_s), dtype=np.float64)
    response = np.asarray(model(rows).frequency_response(omega), dtype=complex)
    response = np.atleast_2d(response)  # (M, K)
    coefficients = (1 - np.exp(-2j * np.pi * k * duty)) / (1j * np.pi * k)
    return np.asarray(response * coefficients)


def _dense(harmonics: NDArray[np.complex128], duty: float) -> Array:
    k = np.arange(1, HARMONICS + 1)
    phase = np.append(np.arange(SAMPLES) / SAMPLES, duty)
    basis = np.exp(2j * np.pi * np.outer(k, phase))  # (K, S + 1)
    return np.asarray(2 * np.real(harmonics @ basis))


def periodic_cycle(model: Model, rows: Array, period_s: float, duty: float) -> Array:
    """Output ``(M, SAMPLES + 1)`` over one cycle (from the rising edge) of each model.

    The periodic response to the unit relay wave of the given period and duty, its mean
    removed (module docstring); the last column is the output at the falling edge.
    """
    return _dense(_harmonics(model, rows, period_s, duty), duty)


def _measures(cycles: Array, duty: float) -> tuple[Array, Array, Array]:
    """Normalised shapes ``(M, PHASE_POINTS)``, betas and half ranges of ``cycles``."""
    y = cycles[:, :SAMPLES]
    top, bottom = y.max(axis=1), y.min(axis=1)
    half = 0.5 * (top - bottom)
    shape = (y[:, :: SAMPLES // PHASE_POINTS] - 0.5 * (top + bottom)[:, None]) / half[:, None]
    fall = min(max(round(duty * SAMPLES), 1), SAMPLES - 1)
    y_lo = y[:, : fall + 1].min(axis=1)  # lowest output in the +h state
    y_hi = np.maximum(y[:, fall:].max(axis=1), y[:, 0])  # highest in the -h state
    with np.errstate(divide="ignore", invalid="ignore"):
        beta = (cycles[:, SAMPLES] - y[:, 0]) / (y_hi - y_lo)
    return shape, beta, half


def _residuals(shapes: Array, betas: Array, cycle: MeasuredCycle, prior: Array) -> Array:
    """``(M, R)`` residual vectors (module docstring); rows of failed cycles are ``nan``.

    The affine map ``a s + c`` of each model shape ``s`` closest to the measured one is
    solved in closed form (least squares on two unknowns).
    """
    target = cycle.shape
    centred = shapes - shapes.mean(axis=1, keepdims=True)
    variance = np.sum(centred**2, axis=1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        slope = np.sum(centred * (target - target.mean()), axis=1, keepdims=True) / variance
        shape_error = (target - (target.mean() + slope * centred)) / math.sqrt(PHASE_POINTS)
    beta_error = WEIGHT_BETA * (betas - cycle.beta)
    out = np.concatenate([shape_error, beta_error[:, None], prior], axis=1)
    bad = ~(np.all(np.isfinite(shapes), axis=1) & np.isfinite(betas) & (variance[:, 0] > 0))
    out[bad] = np.nan
    return np.asarray(out)


def _nuisance(t: Array, modes: Array) -> Array:
    """``(M, 2 + Q, N)``: offset, drift and the free response of each model's lags."""
    m, n = modes.shape[0], t.size
    span = float(t[-1] - t[0]) or 1.0
    with np.errstate(invalid="ignore", divide="ignore", over="ignore", under="ignore"):
        decays = np.exp(-t[None, None, :] / modes[:, :, None])  # (M, Q, N)
    trend = [np.ones((m, 1, n)), np.broadcast_to(t / span, (m, 1, n))]
    return np.concatenate([*trend, decays], axis=1)


def _sample_residuals(
    values: Array, modes: Array, shapes: Array, betas: Array, cycle: MeasuredCycle, prior: Array
) -> Array:
    """``(M, N + P)`` residuals on the folded samples (rows of failed models ``nan``).

    Each model's periodic response ``v`` at the samples' phases is fitted to the samples
    by ``a v + c0 + c1 t + sum_i d_i exp(-t / T_i)`` in closed form (least squares): the
    gain, the integrator's offset, the drift of a test whose relay wave has a mean, and
    the free response of the model's lags ``modes (M, Q)`` [s], the rest of the
    transient in the earliest folded cycles. The residual is a fraction of the samples'
    amplitude, over ``sqrt(N)`` (an RMS).
    """
    if cycle.samples is None:
        msg = "the cycle has no folded samples"
        raise ValueError(msg)
    _, y, t = cycle.samples
    n = y.size
    with np.errstate(invalid="ignore", divide="ignore", over="ignore", under="ignore"):
        design = np.concatenate([values[:, None, :], _nuisance(t, modes)], axis=1)  # (M, C, N)
        normal = design @ np.swapaxes(design, 1, 2)  # (M, C, C)
        ridge = 1e-10 * np.trace(normal, axis1=1, axis2=2)[:, None, None] + 1e-300
        normal = normal + ridge * np.eye(normal.shape[1])[None]
        rhs = design @ y  # (M, C)
        good = np.all(np.isfinite(normal), axis=(1, 2)) & np.all(np.isfinite(rhs), axis=1)
        coef = np.zeros_like(rhs)
        if good.any():
            coef[good] = np.linalg.solve(normal[good], rhs[good][..., None])[..., 0]
        fitted = np.einsum("mc,mcn->mn", coef, design)
        shape_error = (y[None, :] - fitted) / (cycle.sample_scale * math.sqrt(n))
        spread = np.std(values, axis=1)
    out = np.concatenate([shape_error, prior], axis=1)
    ok = np.all(np.isfinite(shapes), axis=1) & np.isfinite(betas) & good & (spread > 0)
    out[~ok] = np.nan
    return np.asarray(out)


def _evaluate(
    model: Model, points: Array, cycle: MeasuredCycle, prior: Array, modes: tuple[int, ...] = ()
) -> Array:
    rows = np.exp(points)
    harmonics = _harmonics(model, rows, cycle.period_s, cycle.duty)
    shapes, betas, _ = _measures(_dense(harmonics, cycle.duty), cycle.duty)
    if cycle.samples is None:
        return _residuals(shapes, betas, cycle, prior)
    if cycle.wave is not None:
        values = wave_response(model(rows), cycle.wave)
    else:
        values = np.asarray(2 * np.real(harmonics @ cycle.sample_basis))
    lags = rows[:, list(modes)] if modes else np.zeros((rows.shape[0], 0))
    return _sample_residuals(values, lags, shapes, betas, cycle, prior)


def _total(res: Array) -> Array:
    return np.where(np.isfinite(res).all(axis=1), np.sum(res**2, axis=1), np.inf)


def _grid_starts(
    model: Model,
    cycle: MeasuredCycle,
    box: tuple[Array, Array],
    per_axis: int,
    keep: int,
    modes: tuple[int, ...] = (),
) -> Array:
    """The ``keep`` best points (log parameters) of a log grid of the box."""
    low, high = np.log(np.asarray(box[0], dtype=float)), np.log(np.asarray(box[1], dtype=float))
    axes = [np.linspace(lo, hi, per_axis) for lo, hi in zip(low, high, strict=True)]
    points = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, low.size)
    cost = _total(_evaluate(model, points, cycle, np.zeros_like(points), modes))
    best = np.argsort(cost)[:keep]
    return np.asarray(points[best[np.isfinite(cost[best])]])


def fit_cycle(
    model: Model,
    cycle: MeasuredCycle,
    starts: Sequence[Array],
    box: tuple[Array, Array],
    iterations: int = ITERATIONS,
    grid: int = 0,
    modes: tuple[int, ...] = (),
    prior: float = PRIOR,
) -> Fit:
    """Levenberg-Marquardt from each of ``starts`` (parameter rows, seconds); the best fit.

    ``box`` is the domain's ``(low, high)``; parameters stay in it.
    ``grid`` > 0 adds the ``GRID_STARTS`` best points of a ``grid``-per-axis log grid of
    the box to the starts. Each iteration evaluates every start's trial point with its
    finite-difference probes at once; a rejected trial keeps the previous point and
    Jacobian and raises the damping. Each start's weak pull is towards itself.
    ``modes`` are the parameter columns that are time constants of the model's free
    response (fitted out of the folded samples' transient). ``prior`` weighs the pull
    towards the starts.
    """
    low = np.log(np.asarray(box[0], dtype=float))
    high = np.log(np.asarray(box[1], dtype=float))
    origin = np.clip(np.log(np.asarray(starts, dtype=float)), low, high)
    n_starts = origin.shape[0]
    if grid > 0:
        origin = np.concatenate([origin, _grid_starts(model, cycle, box, grid, GRID_STARTS, modes)])
    k, p = origin.shape
    scale = high - low
    probe = DIFF_STEP * np.eye(p)

    def evaluate(points: Array) -> tuple[Array, Array]:
        """Residuals at ``points (K, P)`` and their Jacobians ``(K, R, P)``."""
        rows = np.concatenate([points[:, None, :], points[:, None, :] + probe[None]], axis=1)
        flat = rows.reshape(-1, p)
        anchors = np.repeat(origin, p + 1, axis=0)
        res = _evaluate(model, flat, cycle, prior * (flat - anchors) / scale, modes)
        res = res.reshape(k, p + 1, -1)
        jac = np.moveaxis((res[:, 1:, :] - res[:, :1, :]) / DIFF_STEP, 1, 2)
        return res[:, 0, :], jac

    theta = origin.copy()
    current, jac = evaluate(theta)
    cost = _total(current)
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
        new_cost = _total(res)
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


def with_placed_switches(
    model: Model, cycle: MeasuredCycle, parameters: Array, modes: tuple[int, ...] = ()
) -> MeasuredCycle:
    """``cycle`` with its logged switches placed within their intervals for one model.

    (:func:`.wave_response.place_switches`, with this module's offset, drift and
    free-response columns.)
    """
    if cycle.wave is None or cycle.samples is None:
        return cycle
    rows = np.asarray(parameters, dtype=float)[None]
    lags = rows[:, list(modes)] if modes else np.zeros((1, 0))
    nuisance = _nuisance(cycle.samples[2], lags)[0]
    placed = place_switches(model(rows), cycle.wave, cycle.samples[1], nuisance)
    return replace(cycle, wave=placed)


def fit_error(
    model: Model, cycle: MeasuredCycle, parameters: Array, modes: tuple[int, ...] = ()
) -> float:
    """The fit error (RMS residual, no pull towards a start) of one parameter row."""
    point = np.log(np.asarray(parameters, dtype=float))[None]
    res = _evaluate(model, point, cycle, np.zeros_like(point), modes)
    return float(math.sqrt(_total(res)[0]))


def recover_gain(
    model: Model, parameters: Array, cycle: MeasuredCycle, amplitude: float, h: float
) -> float:
    """The process gain from the measured amplitude: exact for the fitted model.

    The model (unit gain) answers the unit relay wave with half a peak-to-peak of
    ``a_1``; the output is linear in the gain and in ``h``, so ``K = amplitude / (h a_1)``.
    """
    cycles = periodic_cycle(model, np.asarray(parameters, dtype=float)[None], cycle.period_s,
                            cycle.duty)  # fmt: skip
    _, _, half = _measures(cycles, cycle.duty)
    return float(amplitude / (h * half[0]))


#: Lags of the residual's autocorrelation read for the independent samples (at most).
CORRELATION_LAGS = 50


@dataclass(frozen=True)
class FitInformation:
    """What the samples tell of the parameters at a fit (:func:`fit_information`).

    ``information`` is ``J^T J / sigma^2`` over ``(log a, log p_1, ..., log p_P, c_1,
    ...)``: the gain of the model's answer (``a = K h``), the model's parameters and the
    linear nuisances (offset, drift, free response); ``sigma`` the residual's standard
    deviation per sample [output unit]; ``n_independent`` the samples counted as
    independent; ``counted`` the parameters the degrees of freedom took off.
    """

    information: Array
    sigma: float
    n_independent: float
    samples: int
    counted: int


def independent_samples(residual: Array) -> float:
    """``n / (1 + 2 sum rho_k)``: the residual's samples counted as independent.

    ``rho_k`` its autocorrelation at lag ``k`` (time order), summed while positive
    (the initial positive sequence), at most :data:`CORRELATION_LAGS` lags; white noise
    gives about ``n``.
    """
    r = np.asarray(residual, dtype=float) - float(np.mean(residual))
    n = r.size
    power = float(r @ r)
    if n < 4 or power <= 0:
        return float(n)
    total = 0.0
    for k in range(1, min(CORRELATION_LAGS, n // 4) + 1):
        rho = float(r[:-k] @ r[k:]) / power
        if rho <= 0:
            break
        total += rho
    return float(n / (1.0 + 2.0 * total))


def fit_information(
    model: Model,
    cycle: MeasuredCycle,
    parameters: Array,
    modes: tuple[int, ...] = (),
    free_switches: int = 0,
) -> FitInformation | None:
    """The information the folded samples hold on the fit's parameters at ``parameters``.

    The residual is the one the fit minimises (the samples less their least-squares fit
    by ``a v + c0 + c1 t + sum_i d_i exp(-t / T_i)``, :func:`_sample_residuals`), here in
    the output's units; its Jacobian ``J`` over ``(log a, log parameters, c)`` comes from
    central differences of the model's answer ``v`` (step ``DIFF_STEP`` in the log
    parameters) and the nuisances' exact derivatives. ``sigma^2 = RSS / (n_indep - k)``,
    ``k`` the parameters fitted with the ``free_switches`` the fit placed (as the fit
    counts them). ``None`` without folded samples, where the answer's gain is not
    positive, or where the samples do not outnumber the parameters.
    """
    if cycle.samples is None:
        return None
    _, y, t = cycle.samples
    theta = np.log(np.asarray(parameters, dtype=float))
    p = theta.size
    probe = DIFF_STEP * np.eye(p)
    rows = np.exp(np.concatenate([theta[None], theta + probe, theta - probe]))
    with np.errstate(invalid="ignore", divide="ignore", over="ignore", under="ignore"):
        if cycle.wave is not None:
            values = wave_response(model(rows), cycle.wave)
        else:
            harmonics = _harmonics(model, rows, cycle.period_s, cycle.duty)
            values = np.asarray(2 * np.real(harmonics @ cycle.sample_basis))
        v0, dv = values[0], (values[1 : 1 + p] - values[1 + p :]) / (2 * DIFF_STEP)
        lags = rows[0, list(modes)]
        nuisance = _nuisance(t, lags[None])[0]  # (C, N)
        design = np.concatenate([v0[None], nuisance])
        coef, *_ = np.linalg.lstsq(design.T, y, rcond=None)
    gain = float(coef[0])
    if not (np.all(np.isfinite(values)) and np.all(np.isfinite(coef)) and gain > 0):
        return None
    residual = y - design.T @ coef
    columns = [gain * v0]
    for i in range(p):
        column = gain * dv[i]
        if i in modes:
            j = 2 + modes.index(i)
            column = column + coef[1 + j] * nuisance[j] * t / rows[0, i]
        columns.append(column)
    jac = np.column_stack([*columns, *nuisance])
    order = np.argsort(t, kind="stable")
    n_indep = min(independent_samples(residual[order]), float(y.size))
    counted = jac.shape[1] + int(free_switches)
    if n_indep <= counted:
        return None
    variance = float(residual @ residual) / (n_indep - counted)
    if not variance > 0:
        return None
    return FitInformation(jac.T @ jac / variance, math.sqrt(variance), n_indep, y.size, counted)
