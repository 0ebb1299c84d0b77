"""Describing function of the MRFT and the limit cycle it predicts (seed Eqs. mrft_df, hb).

The first harmonic of the MRFT output for an error ``a sin(W t)`` gives (Eq. mrft_df)::

    N(a) = 4h / (pi a) (sqrt(1 - beta^2) - j beta)

and the harmonic balance ``N(a0) G(j W0) = -1`` (Eq. hb) puts the oscillation where the
process phase is ``-pi + arcsin(beta)``, with output amplitude ``a0 = 4 h |G(j W0)| / pi``.
The DF keeps the first harmonic only: for the seed's SOIPTD processes a simulated cycle
is a few percent slower and larger than predicted (see ``tests/mrft``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dnnmrft_cli.errors import PhysicalRangeError
from dnnmrft_cli.plant.cascade import LateralCascade
from dnnmrft_cli.plant.frequency import (
    FrequencyResponse,
    frequency_at_phase,
    process_grid,
)
from dnnmrft_cli.plant.models import InnerProcess, LateralProcess
from dnnmrft_cli.serialise import Result

__all__ = [
    "LimitCycle",
    "harmonic_balance_phase",
    "mrft_describing_function",
    "predict_limit_cycle",
]

FloatOrArray = float | NDArray[np.float64]


@dataclass(frozen=True)
class LimitCycle(Result):
    """A periodic MRFT motion: predicted by the DF or measured in a response.

    Floats for one process, ``(N,)`` arrays for a batch; ``nan`` where there is none.

    Attributes
    ----------
    frequency_rad_s : float or ndarray
        ``W0`` [rad/s].
    period_s : float or ndarray
        ``2 pi / W0`` [s].
    amplitude : float or ndarray
        Amplitude of the process output (half peak-to-peak), in output units.

    """

    frequency_rad_s: FloatOrArray
    period_s: FloatOrArray
    amplitude: FloatOrArray


def _check_beta_h(beta: ArrayLike, h: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    b = np.asarray(beta, dtype=float)
    amp = np.asarray(h, dtype=float)
    if not np.all((b > -1.0) & (b < 1.0)):
        msg = "MRFT beta must be in (-1, 1)"
        raise PhysicalRangeError(msg)
    if not np.all(amp > 0) or not np.all(np.isfinite(amp)):
        msg = "MRFT relay amplitude h must be finite and > 0"
        raise PhysicalRangeError(msg)
    return b, amp


def harmonic_balance_phase(beta: ArrayLike) -> NDArray[np.float64]:
    """Process phase [rad] at the MRFT limit cycle: ``-pi + arcsin(beta)`` (Eq. hb)."""
    b, _ = _check_beta_h(beta, 1.0)
    return np.asarray(-np.pi + np.arcsin(b))


def mrft_describing_function(
    beta: ArrayLike, h: ArrayLike, amplitude: ArrayLike
) -> NDArray[np.complex128]:
    """``N(a) = 4h/(pi a) (sqrt(1 - beta^2) - j beta)`` (Eq. mrft_df), broadcast.

    ``amplitude`` is the amplitude ``a > 0`` of the sinusoidal error at the law's input.

    Examples
    --------
    >>> complex(mrft_describing_function(0.0, np.pi / 4, 1.0))
    (1+0j)

    """
    b, amp = _check_beta_h(beta, h)
    a = np.asarray(amplitude, dtype=float)
    if not np.all(a > 0):
        msg = "describing-function amplitude must be > 0"
        raise PhysicalRangeError(msg)
    return np.asarray(4.0 * amp / (np.pi * a) * (np.sqrt(1.0 - b**2) - 1j * b), dtype=complex)


def predict_limit_cycle(process: FrequencyResponse, beta: ArrayLike, h: ArrayLike) -> LimitCycle:
    """Limit cycle of the MRFT with ``beta`` and ``h`` on ``process`` by Eq. hb.

    ``W0`` is the lowest frequency where the exact phase (true delay) reaches
    ``-pi + arcsin(beta)``; the output amplitude is ``a0 = 4 h |G(j W0)| / pi``.
    ``process`` is an :class:`InnerProcess` or :class:`LateralProcess` (single or a batch
    of N, with ``beta`` and ``h`` scalars or ``(N,)``) or anything with an exact
    ``frequency_response`` and time scales, such as a
    :class:`~dnnmrft_cli.plant.cascade.LateralCascade` (whose inner or lateral process
    may be a batch: each member cascade is solved in turn). ``nan`` where the phase
    never reaches the target.

    Examples
    --------
    >>> cycle = predict_limit_cycle(
    ...     InnerProcess(K=68.0, T_prop=0.064, T1=0.2494, tau=0.0009), beta=-0.73, h=0.06)
    >>> round(cycle.period_s, 3), round(cycle.amplitude, 3)
    (0.275, 0.022)

    """
    b, amp = _check_beta_h(beta, h)
    if isinstance(process, LateralCascade):
        members = _cascade_members(process)
        if members is not None:
            return _stack(members, b, amp)
    target = np.asarray(-np.pi + np.arcsin(b))
    if isinstance(process, InnerProcess | LateralProcess) and process.batch_size is not None:
        omega, magnitude = _batch_test_point(process, target)
    else:
        omega = frequency_at_phase(
            process.frequency_response,
            target,
            process_grid(process),
            integrators=process.integrators,
        )
        safe = np.where(np.isfinite(omega), omega, 1.0)
        magnitude = np.abs(process.frequency_response(safe))
    a0 = np.where(np.isfinite(omega), 4.0 * amp * magnitude / np.pi, np.nan)
    return LimitCycle(_plain(omega), _plain(2.0 * np.pi / omega), _plain(a0))


def _batch_test_point(
    process: InnerProcess | LateralProcess, target: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``(W0, |G(j W0)|)`` of each process of a batch, one target phase each."""
    batch = process.batch_size or 1
    grid = process_grid(process)
    omega = frequency_at_phase(
        process.frequency_response_each,
        np.broadcast_to(target, (batch,)).copy(),
        grid,
        process.frequency_response(grid),
        process.integrators,
    )
    safe = np.where(np.isfinite(omega), omega, 1.0)
    return omega, np.abs(process.frequency_response_each(safe))


def _cascade_members(cascade: LateralCascade) -> list[LateralCascade] | None:
    """The single cascades of a batched cascade; ``None`` when it is single."""
    sizes = {s for s in (cascade.inner.batch_size, cascade.outer.batch_size) if s}
    if not sizes:
        return None
    if len(sizes) > 1:
        msg = "inner and lateral batches of a cascade must have the same length"
        raise PhysicalRangeError(msg)
    return [
        LateralCascade(cascade.inner.member(i), cascade.inner_gains, cascade.outer.member(i))
        for i in range(sizes.pop())
    ]


def _stack(
    members: list[LateralCascade], beta: NDArray[np.float64], h: NDArray[np.float64]
) -> LimitCycle:
    betas = np.broadcast_to(beta, (len(members),))
    hs = np.broadcast_to(h, (len(members),))
    cycles = [predict_limit_cycle(m, b, a) for m, b, a in zip(members, betas, hs, strict=True)]
    return LimitCycle(
        np.array([c.frequency_rad_s for c in cycles], dtype=float),
        np.array([c.period_s for c in cycles], dtype=float),
        np.array([c.amplitude for c in cycles], dtype=float),
    )


def _plain(value: NDArray[np.float64]) -> FloatOrArray:
    arr = np.asarray(value, dtype=float)
    return float(arr) if arr.ndim == 0 else arr
