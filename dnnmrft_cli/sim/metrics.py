"""Tracking metrics of a flown trajectory (seed section "Performance Assessment").

The seed judges trajectory tracking by two numbers:

* the root mean squared error of the time-matched position error (the seed's RMSE
  equation, over ``x`` and ``y``), which measures *temporal* tracking, and
* the contouring error ``CE_i``, the minimum Euclidean distance from each measured position
  to the *whole* reference curve (the seed's ``CE_i`` equation, again over ``x`` and
  ``y``), which measures *spatial* tracking, summarised by its mean ``CE_avg`` and its
  maximum ``CE_max``.

:func:`~dnnmrft_cli.sim.contouring.contouring_errors` (:mod:`.contouring`) computes
``CE_i`` exactly (to rounding) against a parametric :class:`~dnnmrft_cli.sim.curve.Curve`.
:func:`tracking_metrics` bundles both metrics
with the peak speed and acceleration, the saturated time and the duration of a flight in a
:class:`TrackingMetrics`, shared by the simulator, replay and report stages.

All lengths are in metres, times in seconds.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dnnmrft_cli.errors import SpecError
from dnnmrft_cli.serialise import Result
from dnnmrft_cli.sim import curve as _curve
from dnnmrft_cli.sim.contouring import check_axes, check_positions, contouring_errors
from dnnmrft_cli.sim.curve import Curve

__all__ = ["TrackingMetrics", "contouring_errors", "rmse", "tracking_metrics"]

_Array = NDArray[np.float64]
_Index = NDArray[np.intp]

#: The seed's metrics are over the horizontal plane (x, y).
_SEED_AXES: tuple[int, int] = (0, 1)


def rmse(p: ArrayLike, p_ref: ArrayLike, axes: Sequence[int] = _SEED_AXES) -> float:
    """Root mean squared tracking error over ``axes`` (the seed's RMSE equation).

    ``RMSE = sqrt(sum_i sum_{a in axes} (p_a - p_a^ref)_i^2 / N)``: with the default
    ``axes = (0, 1)`` this is the seed's definition over ``x`` and ``y``; ``(0, 1, 2)`` is
    the 3-D RMSE and ``(1, 2)`` the in-plane RMSE of a vertical (y-z) figure-eight.

    Parameters
    ----------
    p, p_ref
        Flown and time-matched reference positions, shape ``(n, 3)`` [m], ``n >= 1``.
    axes
        World axes (x = 0, y = 1, z = 2) the error is summed over.

    Returns
    -------
    float
        The RMSE [m]; non-finite positions propagate (``nan``).

    Raises
    ------
    SpecError
        On mismatched or empty arrays or invalid axes.

    """
    pa, pr = check_positions("p", p), check_positions("p_ref", p_ref)
    if pa.shape != pr.shape or pa.shape[0] == 0:
        msg = f"p and p_ref must be non-empty and alike, got {pa.shape} and {pr.shape}"
        raise SpecError(msg)
    cols = list(check_axes(axes))
    error = pa[:, cols] - pr[:, cols]
    return float(np.sqrt(np.mean(np.sum(error * error, axis=1))))


# --- summary -----------------------------------------------------------------------------


@dataclass(frozen=True)
class TrackingMetrics(Result):
    """Summary of how a flight tracked its reference (seed section "Performance Assessment").

    Attributes
    ----------
    rmse_plane
        The seed's RMSE equation [m] over the trajectory plane's axes (``plane_axes``);
        over ``(x, y)`` it is exactly the seed's metric.
    rmse_3d
        The same RMSE over all three axes [m].
    ce_avg
        ``CE_avg`` [m]: mean of the seed's in-plane contouring errors ``CE_i``; ``None``
        without a reference curve.
    ce_max
        ``CE_max`` [m]: largest ``CE_i``; ``None`` without a reference curve.
    peak_speed
        Largest speed ``|v|`` of the flown trajectory [m/s]; ``None`` without velocities.
    peak_acceleration
        Largest acceleration ``|a|`` of the flown trajectory [m/s^2]; ``None`` without
        accelerations.
    saturation_s
        Time with any motor saturated [s] (each sample held until the next); ``None``
        without saturation flags.
    duration_s
        Time from the first to the last sample [s].
    samples
        Number of samples ``N``.
    plane_axes
        World axes (x = 0, y = 1, z = 2) of ``rmse_plane`` and the contouring errors.

    """

    rmse_plane: float
    rmse_3d: float
    ce_avg: float | None
    ce_max: float | None
    peak_speed: float | None
    peak_acceleration: float | None
    saturation_s: float | None
    duration_s: float
    samples: int
    plane_axes: tuple[int, int] = _SEED_AXES


def _default_plane(curve: Curve | None) -> tuple[int, int]:
    """The plane of a figure-eight reference (its ``plane``), else the seed's x-y."""
    plane = getattr(curve, "plane", None)
    if isinstance(plane, str):
        a, b = sorted(_curve.plane_axes(plane))
        return (a, b)
    return _SEED_AXES


def _peak_norm(name: str, values: ArrayLike | None, n: int) -> float | None:
    """Largest row norm of an ``(n, 3)`` array, ``None`` if absent."""
    if values is None:
        return None
    array = check_positions(name, values)
    if array.shape[0] != n:
        msg = f"{name} has {array.shape[0]} samples, expected {n}"
        raise SpecError(msg)
    return float(np.max(np.sqrt(np.sum(array * array, axis=1))))


def _saturated_time(t: _Array, saturated: ArrayLike | None) -> float | None:
    """Time with any motor saturated, each sample held until the next (zero-order hold)."""
    if saturated is None:
        return None
    flags = np.asarray(saturated, dtype=bool)
    if flags.ndim == 2:
        flags = np.any(flags, axis=1)
    if flags.ndim != 1 or flags.shape[0] != t.shape[0]:
        msg = f"saturated must have shape (n,) or (n, motors) with n = {t.shape[0]}"
        raise SpecError(msg)
    return float(np.sum(np.diff(t)[flags[:-1]]))


def tracking_metrics(
    t: ArrayLike,
    p: ArrayLike,
    p_ref: ArrayLike,
    curve: Curve | None = None,
    v: ArrayLike | None = None,
    a: ArrayLike | None = None,
    saturated: ArrayLike | None = None,
    plane_axes: tuple[int, int] | None = None,
) -> TrackingMetrics:
    """Tracking metrics of one flight (seed section "Performance Assessment").

    Parameters
    ----------
    t
        Sample times [s], shape ``(n,)``, non-decreasing.
    p, p_ref
        Flown and time-matched reference positions, shape ``(n, 3)`` [m].
    curve
        The reference curve for the contouring errors; ``None`` leaves ``ce_avg`` and
        ``ce_max`` ``None``.
    v, a
        Flown velocities [m/s] and accelerations [m/s^2], shape ``(n, 3)``, for the peaks.
    saturated
        Motor saturation flags, shape ``(n,)`` (any motor) or ``(n, motors)``.
    plane_axes
        The trajectory plane: the axes of ``rmse_plane`` and of the contouring errors, which
        are measured in that plane like the seed's ``CE_i`` (points and curve projected),
        not in 3-D. ``None`` takes the ``plane`` of a
        :class:`~dnnmrft_cli.sim.curve.GeronoCurve` (``xy`` -> ``(0, 1)``, ``yz`` ->
        ``(1, 2)``) and otherwise the seed's ``(0, 1)``.

    Returns
    -------
    TrackingMetrics
        The summary.

    Raises
    ------
    SpecError
        On mismatched shapes, no samples, decreasing times or invalid axes.

    """
    times = np.asarray(t, dtype=float)
    pa, pr = check_positions("p", p), check_positions("p_ref", p_ref)
    n = pa.shape[0]
    if times.ndim != 1 or times.shape[0] != n or pr.shape[0] != n or n == 0:
        msg = f"t, p and p_ref must hold the same n >= 1 samples ({times.shape}, {pa.shape})"
        raise SpecError(msg)
    if np.any(np.diff(times) < 0.0):
        msg = "sample times must be non-decreasing"
        raise SpecError(msg)
    axes = _default_plane(curve) if plane_axes is None else plane_axes
    if len(axes) != 2:
        msg = f"plane_axes must name two axes, got {axes!r}"
        raise SpecError(msg)
    plane = check_axes(axes)
    ce_avg: float | None = None
    ce_max: float | None = None
    if curve is not None:
        ce, _ = contouring_errors(pa, curve, axes=plane)
        ce_avg, ce_max = float(np.mean(ce)), float(np.max(ce))
    return TrackingMetrics(
        rmse_plane=rmse(pa, pr, plane),
        rmse_3d=rmse(pa, pr, (0, 1, 2)),
        ce_avg=ce_avg,
        ce_max=ce_max,
        peak_speed=_peak_norm("v", v, n),
        peak_acceleration=_peak_norm("a", a, n),
        saturation_s=_saturated_time(times, saturated),
        duration_s=float(times[-1] - times[0]),
        samples=n,
        plane_axes=(plane[0], plane[1]),
    )
