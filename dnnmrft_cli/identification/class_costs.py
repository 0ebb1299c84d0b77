"""What a class's controller costs a process, as identification needs it at run time.

The normalisation MRFT measures (a process's gain scaled so that ``|G(j W0)| = 1`` at the
describing function's test frequency ``W0``, where the phase is ``-pi + arcsin(beta)``:
:func:`predicted_period`, :func:`unit_gain`), and the deterioration of each class's
optimal normalised controller on a process over the process's own optimum
(:func:`class_costs`, clipped to [1, :data:`COST_CLIP`]). ``identify`` and ``plan`` pick
the lowest-cost class of a stored process with it
(:func:`~dnnmrft_cli.identification.class_table.lowest_cost_class`); the offline
pipeline (:mod:`dnnmrft_cli.training`) labels its training data and scores its
evaluation with the same functions.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from dnnmrft_cli.plant.cascade import ClosedInnerLoop, LateralCascade
from dnnmrft_cli.plant.controller import PidGains
from dnnmrft_cli.plant.frequency import FrequencyResponse
from dnnmrft_cli.plant.models import InnerProcess, LateralProcess
from dnnmrft_cli.tuning.ise import gains_ise
from dnnmrft_cli.tuning.loop import Reference
from dnnmrft_cli.tuning.optimal import Constraints, tune_loop
from dnnmrft_cli.tuning.results import LATERAL_PM_FLOOR_DEG

__all__ = [
    "COST_CLIP",
    "OUTER_CONSTRAINTS",
    "class_costs",
    "predicted_period",
    "unit_gain",
]

Array = NDArray[np.float64]
Process = InnerProcess | LateralCascade
#: Deteriorations are clipped to [1, COST_CLIP] (method-notes section 5); unstable = clip.
COST_CLIP = 1000.0
#: The outer loop's phase-margin box in a cascade, as ``dnnmrft tune`` tunes it.
OUTER_CONSTRAINTS = Constraints(phase_margin_deg=(LATERAL_PM_FLOOR_DEG, 90.0))


def _phase(process: FrequencyResponse, omega: Array) -> Array:
    """Unwrapped phase ``(N, F)`` of each process of the batch on ``omega``.

    SOIPTD and lateral processes are written out (``-pi/2 - sum atan(w T) - w tau``);
    a cascade adds its closed inner loop's phase, computed once (one inner loop per
    batch), to its lateral processes'.
    """
    if isinstance(process, LateralCascade):
        closed = ClosedInnerLoop(process.inner, process.inner_gains).frequency_response(omega)
        inner = np.unwrap(np.angle(np.atleast_2d(closed)), axis=-1)
        return np.asarray(inner + _phase(process.outer, omega))
    if isinstance(process, InnerProcess | LateralProcess):
        lags = process.lags()  # (N, L)
        tau = np.atleast_1d(np.asarray(process.tau, dtype=float))[:, None]
        phase = -np.pi / 2 - omega[None, :] * tau
        for i in range(lags.shape[1]):
            phase = phase - np.arctan(omega[None, :] * lags[:, i : i + 1])
        return np.asarray(phase)
    response = np.atleast_2d(process.frequency_response(omega))
    return np.asarray(np.unwrap(np.angle(response), axis=-1))


def predicted_period(process: FrequencyResponse, beta: float, points: int = 800) -> Array:
    """The describing function's period [s] (phase ``-pi + arcsin(beta)``) of each process.

    Found on a log grid from 0.01 to 1e4 rad/s, interpolated linearly in ``log omega``;
    a batch gives ``(N,)``, a single process ``(1,)``.
    """
    omega = np.logspace(-2, 4, points)
    phase = _phase(process, omega)
    target = -np.pi + np.arcsin(beta)
    below = phase <= target
    first = np.argmax(below, axis=1)
    found = below[np.arange(below.shape[0]), first] & (first > 0)
    i = np.maximum(first, 1)
    rows = np.arange(phase.shape[0])
    p0, p1 = phase[rows, i - 1], phase[rows, i]
    frac = (p0 - target) / np.where(p0 != p1, p0 - p1, 1.0)
    log_w = np.log(omega[i - 1]) + frac * (np.log(omega[i]) - np.log(omega[i - 1]))
    return np.where(found, 2 * np.pi / np.exp(log_w), np.nan)


def unit_gain(process: InnerProcess | LateralCascade, beta: float) -> InnerProcess | LateralCascade:
    """The batch with each gain scaled so that ``|G(j W0)| = 1`` at its predicted ``W0``.

    Then every process's cycle has about the describing function's amplitude ``4 h / pi``
    and the noise fractions mean the same for all; the cycle's shape does not depend on
    the gain.
    """
    omega = 2 * np.pi / predicted_period(process, beta)
    omega = np.where(np.isfinite(omega), omega, 1.0)
    if isinstance(process, LateralCascade):
        outer = process.outer
        inner_loop = ClosedInnerLoop(process.inner, process.inner_gains)
        magnitude = np.abs(
            inner_loop.frequency_response(omega) * outer.frequency_response_each(omega)
        )
        return replace(process, outer=replace(outer, K=_scaled(outer.K, magnitude)))
    magnitude = np.abs(process.frequency_response_each(omega))
    return replace(process, K=_scaled(process.K, magnitude))


def _scaled(gain: float | Array, magnitude: Array) -> float | Array:
    if np.ndim(gain) == 0:
        return float(gain) / float(np.reshape(magnitude, -1)[0])
    return np.asarray(gain) / magnitude


def class_costs(
    processes: Sequence[Process],
    gains: Sequence[PidGains],
    beta: float,
    constraints: Constraints,
    structure: str = "pd",
    reference: Reference = "step",
) -> Array:
    """Deteriorations ``(P, N)`` of every class's controller on every process.

    The ISE of class ``i``'s normalised controller on process ``p`` (normalised as MRFT
    measures it) over ``p``'s own optimum, clipped to [1, COST_CLIP].
    """
    out = np.empty((len(processes), len(gains)))
    for p, process in enumerate(processes):
        unit = unit_gain(process, beta)
        own = tune_loop(unit, structure, reference, constraints)  # type: ignore[arg-type]
        out[p] = gains_ise(unit, gains, reference) / own.ise
    return np.clip(np.nan_to_num(out, nan=COST_CLIP, posinf=COST_CLIP), 1.0, COST_CLIP)
