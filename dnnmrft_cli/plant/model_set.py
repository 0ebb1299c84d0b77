"""The models consistent with a test: a fitted process and the ellipsoid around it.

A :class:`ModelSet` is what a fit of a test determines: the fitted process (the centre)
and, in the space of the logarithms of its parameters (``log K``, the logs of its time
constants, ``log tau``), a lower-triangular whitening matrix ``W`` such that

    theta = theta_hat + W u,    |u| <= radius

are the models the test cannot reject at a confidence (``W W^T`` is the fit's
covariance, ``sigma^2 (J^T J)^-1``; :mod:`dnnmrft_cli.identification.uncertainty`).
:meth:`ModelSet.radius` is ``calibration * Phi^-1(confidence)``: the one-sided bound of
a scalar function of the model at that confidence, to first order, is its value at the
ball's point furthest along its gradient (a 90 % two-sided interval's ends are the
one-sided 95 % bounds, the one-degree-of-freedom threshold
``sqrt(chi2_1(2 c - 1)) = Phi^-1(c)``); ``calibration`` fits the threshold to what
the linearised noise model gives on simulated tests (calibrated there: below 1 where
it is conservative). :func:`whitened_bound` bounds any ``g(u)`` over the ball, so that
a function of two sets (an inner and a lateral loop) is bounded over their concatenated
``u``.

>>> from dnnmrft_cli.plant.models import InnerProcess
>>> p = InnerProcess(K=68.0, T_prop=0.064, T1=0.25, tau=0.001)
>>> s = ModelSet(p, ("K", "T_prop", "T1", "tau"), ((0.1, 0, 0, 0), (0, 0.2, 0, 0),
...              (0, 0, 0.3, 0), (0, 0, 0, 0.4)), 0.01, 1000.0, 1.0)
>>> round(float(s.process_at([1.0, 0, 0, 0]).K), 3), round(s.radius(0.95), 4)
(75.152, 1.6449)
>>> low, high = whitened_bound(lambda u: float(u[0] + 2 * u[1]), 4, 1.0)
>>> round(low, 6), round(high, 6)
(-2.236068, 2.236068)
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from statistics import NormalDist
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dnnmrft_cli.errors import SpecError
from dnnmrft_cli.plant.models import InnerProcess, LateralProcess
from dnnmrft_cli.serialise import Result

__all__ = ["CONFIDENCE_RANGE", "ModelSet", "whitened_bound"]

Array = NDArray[np.float64]
#: Confidences a bound is asked at: strictly between a half (the point value) and 1.
CONFIDENCE_RANGE = (0.5, 1.0)
#: The central differences' step as a fraction of the radius.
GRADIENT_STEP = 0.3
#: The largest dimension of a set (or of concatenated sets) bounded [parameters].
MAX_DIMENSION = 16


def _check_confidence(confidence: float) -> float:
    lo, hi = CONFIDENCE_RANGE
    if isinstance(confidence, bool) or not isinstance(confidence, int | float):
        msg = f"the confidence must be a number in ({lo:g}, {hi:g}), got {confidence!r}"
        raise SpecError(msg)
    if not lo < confidence < hi:  # NaN too
        msg = f"the confidence must lie in ({lo:g}, {hi:g}), got {confidence:g}"
        raise SpecError(msg)
    return float(confidence)


@dataclass(frozen=True)
class ModelSet(Result):
    """The fitted process and the models a test cannot reject around it (module docstring).

    Attributes
    ----------
    center : InnerProcess or LateralProcess
        The fitted process (one process, not a batch).
    names : tuple of str
        The parameters of ``theta``, in order: ``K``, then the time constants, then ``tau``.
    whitening : tuple of tuple of float
        ``W`` ``(p, p)``, lower-triangular: ``log theta = log theta_hat + W u``.
    sigma : float
        The residual's standard deviation per sample [output unit].
    n_independent : float
        The independent samples the fit counted.
    calibration : float
        The factor on ``Phi^-1(confidence)`` (positive).

    """

    center: InnerProcess | LateralProcess
    names: tuple[str, ...]
    whitening: tuple[tuple[float, ...], ...]
    sigma: float
    n_independent: float
    calibration: float = 1.0
    _matrix: Array = field(init=False, repr=False, compare=False, metadata={"json": False})

    def __post_init__(self) -> None:
        w = np.asarray(self.whitening, dtype=float)
        p = len(self.names)
        if self.center.batch_size is not None:
            msg = "a model set is centred on one process, not a batch"
            raise SpecError(msg)
        if not 1 <= p <= MAX_DIMENSION or w.shape != (p, p):
            msg = f"the whitening matrix must be {p} x {p} (one row per parameter), got {w.shape}"
            raise SpecError(msg)
        missing = [n for n in self.names if not hasattr(self.center, n)]
        if missing:
            msg = f"the {self.center.kind} process has no parameter {', '.join(missing)}"
            raise SpecError(msg)
        if not np.all(np.isfinite(w)) or np.any(np.triu(w, 1) != 0):
            msg = "the whitening matrix must be finite and lower-triangular"
            raise SpecError(msg)
        if not (math.isfinite(self.calibration) and self.calibration > 0):
            msg = f"the calibration factor must be a finite number > 0, got {self.calibration}"
            raise SpecError(msg)
        object.__setattr__(self, "whitening", tuple(tuple(float(v) for v in r) for r in w))
        object.__setattr__(self, "_matrix", w)

    @property
    def dimension(self) -> int:
        """``p``: the parameters of the set (the length of ``u``)."""
        return len(self.names)

    @property
    def matrix(self) -> Array:
        """``W`` as an array ``(p, p)``."""
        return self._matrix.copy()

    def radius(self, confidence: float) -> float:
        """``calibration * Phi^-1(confidence)``: the ball of a one-sided bound at it."""
        return self.calibration * NormalDist().inv_cdf(_check_confidence(confidence))

    def process_at(self, u: ArrayLike) -> InnerProcess | LateralProcess:
        """The process at ``u`` ``(p,)``: ``log theta = log theta_hat + W u``.

        Each parameter is kept within its physical range (``PHYSICAL`` of the process:
        a wide set reaches past it only where the test says nothing of the parameter).
        """
        point = np.asarray(u, dtype=float).reshape(-1)
        if point.shape != (self.dimension,) or not np.all(np.isfinite(point)):
            msg = f"u must be {self.dimension} finite numbers, got shape {point.shape}"
            raise SpecError(msg)
        shift = np.clip(self._matrix @ point, -700.0, 700.0)
        values: dict[str, Any] = {}
        for name, d in zip(self.names, shift, strict=True):
            lo, hi = self.center.PHYSICAL[name]
            values[name] = min(max(float(getattr(self.center, name)) * math.exp(float(d)), lo), hi)
        return replace(self.center, **values)


def whitened_bound(
    g: Callable[[Array], float], dimension: int, radius: float
) -> tuple[float, float]:
    """Lower and upper bound of ``g(u)`` over the ball ``|u| <= radius`` of ``R^dimension``.

    The gradient at 0 by central differences (step ``GRADIENT_STEP * radius``), then
    ``g`` exactly at ``-+ radius`` along it; the bounds are the least and greatest of
    those, ``g(0)``, the difference points and the ball's two points along the axis of
    the steepest component (so that a nonlinear ``g`` is not missed badly).
    ``2 dimension + 5`` evaluations; non-finite values of ``g`` away from 0 are left out
    (``g(0)`` not finite: both bounds are it). ``radius`` 0 gives ``(g(0), g(0))``.
    """
    if isinstance(dimension, bool) or not isinstance(dimension, int):
        msg = f"the dimension must be an integer, got {dimension!r}"
        raise SpecError(msg)
    if not 1 <= dimension <= MAX_DIMENSION:
        msg = f"the dimension must lie in [1, {MAX_DIMENSION}], got {dimension}"
        raise SpecError(msg)
    if not (math.isfinite(radius) and radius >= 0):
        msg = f"the radius must be a finite number >= 0, got {radius}"
        raise SpecError(msg)
    zero = np.zeros(dimension)
    centre = float(g(zero))
    if not math.isfinite(centre) or radius == 0:
        return centre, centre
    step = GRADIENT_STEP * radius
    values = [centre]
    gradient = np.zeros(dimension)
    for i in range(dimension):
        e = np.zeros(dimension)
        e[i] = step
        up, down = float(g(e)), float(g(-e))
        values += [up, down]
        gradient[i] = (up - down) / (2 * step) if math.isfinite(up - down) else 0.0
    norm = float(np.linalg.norm(gradient))
    directions: list[Array] = []
    if norm > 0:
        directions.append(gradient / norm)
        axis = np.zeros(dimension)
        axis[int(np.argmax(np.abs(gradient)))] = 1.0
        directions.append(axis)
    else:
        directions.append(np.eye(dimension)[0])
    for d in directions:
        values += [float(g(radius * d)), float(g(-radius * d))]
    finite = [v for v in values if math.isfinite(v)]
    return min(finite), max(finite)
