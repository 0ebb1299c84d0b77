"""One-dimensional minimum-snap piecewise polynomials (seed section "Trajectory Generation").

The seed follows Mellinger and Kumar (2011) and shapes its reference by minimising the
integral of the squared snap. :func:`min_snap` solves that problem exactly for a scalar
signal through timed knots:

* one polynomial of degree 7 per interval between consecutive knots;
* the signal passes through every knot value;
* rest to rest: velocity, acceleration and jerk are zero at the first and the last knot;
* velocity, acceleration and jerk are continuous at the interior knots;
* ``J = integral (d4 x / dt4)^2 dt`` is minimal.

Optimality then makes the 4th, 5th and 6th derivatives continuous too (the solution is the
C6 septic spline with those end conditions; the tests check it). With two knots the result
is the classic rest-to-rest polynomial ``x0 + (x1 - x0) (35 s^4 - 84 s^5 + 70 s^6 - 20 s^7)``,
``s = (t - t0) / T``.

The equality-constrained QP is solved by eliminating its constraints exactly: every piece
is the degree-7 Hermite interpolant of the value, velocity, acceleration and jerk at its
two ends, so the only unknowns are the velocity, acceleration and jerk at the interior
knots. The snap integral is a quadratic form in them; its normal equations (the reduced KKT
system, symmetric positive definite) are solved after a symmetric diagonal scaling. Each
piece is kept in its own normalised time ``s = (t - t_i) / T_i`` in ``[0, 1]`` so that the
coefficients stay of the order of the knot values whatever the time scale.

Accuracy: rounding the interior knot derivatives to double already limits the continuity
of the 4th derivative to about ``1e-10`` of its largest value for interval ratios up to 10
(a few ``1e-9`` at a ratio of 25); lower derivatives are continuous to ~``1e-12``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cache

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike, NDArray

from dnnmrft_cli.errors import SpecError

__all__ = ["DEGREE", "PiecewisePolynomial", "StackedPolynomials", "hermite7", "min_snap"]

#: Degree of every piece.
DEGREE = 7
_N = DEGREE + 1  # coefficients per piece
_ENDS = 4  # derivatives 0..3 prescribed at each end of a piece


def _falling(k: int, r: int) -> float:
    """``k! / (k - r)!``: the factor that the ``r``-th derivative puts on ``s^k``."""
    return float(math.perm(k, r)) if k >= r else 0.0


#: ``6 B``: the degree-7 Hermite basis has rational coefficients with denominators dividing 6,
#: so it is written out exactly instead of being taken from a (round-off prone) inversion.
_HERMITE_6 = np.array(
    [
        [6, 0, 0, 0, 0, 0, 0, 0],
        [0, 6, 0, 0, 0, 0, 0, 0],
        [0, 0, 3, 0, 0, 0, 0, 0],
        [0, 0, 0, 1, 0, 0, 0, 0],
        [-210, -120, -30, -4, 210, -90, 15, -1],
        [504, 270, 60, 6, -504, 234, -42, 3],
        [-420, -216, -45, -4, 420, -204, 39, -3],
        [120, 60, 12, 1, -120, 60, -12, 1],
    ],
    dtype=float,
)


def _end_matrix() -> NDArray[np.float64]:
    """``E`` with ``x = E c``: end derivatives in ``s`` from the monomial coefficients.

    ``x = (x(0), x'(0), x''(0), x'''(0), x(1), x'(1), x''(1), x'''(1))``, derivatives in
    the normalised time ``s``; ``c`` are the coefficients of ``s^0 .. s^7``.
    """
    ends = np.zeros((_N, _N))
    for r in range(_ENDS):
        ends[r, r] = _falling(r, r)
        for k in range(_N):
            ends[_ENDS + r, k] = _falling(k, r)
    return ends


def _hermite_matrix() -> NDArray[np.float64]:
    """``B = E^-1`` with ``c = B x``: monomial coefficients from the end derivatives."""
    out: NDArray[np.float64] = _HERMITE_6 / 6.0
    return out


@cache
def _snap_gram() -> NDArray[np.float64]:
    """``H`` with ``integral_0^1 (d4 q / ds4)^2 ds = c^T H c`` for ``q = sum c_k s^k``."""
    gram = np.zeros((_N, _N))
    for j in range(4, _N):
        for k in range(4, _N):
            gram[j, k] = _falling(j, 4) * _falling(k, 4) / (j + k - 7)
    return gram


@cache
def _end_snap_form() -> NDArray[np.float64]:
    """``B^T H B``: the snap integral of one piece as a form in its end derivatives."""
    b = _hermite_matrix()
    form: NDArray[np.float64] = b.T @ _snap_gram() @ b
    return 0.5 * (form + form.T)


def _end_scaling(duration: float) -> NDArray[np.float64]:
    """``diag(1, T, T^2, T^3, 1, T, T^2, T^3)``: time derivatives to ``s`` derivatives."""
    powers = duration ** np.arange(_ENDS, dtype=float)
    return np.concatenate([powers, powers])


def _check_knots(knot_times: ArrayLike) -> NDArray[np.float64]:
    times = np.asarray(knot_times, dtype=float)
    if times.ndim != 1 or times.size < 2:
        msg = f"need at least two knot times in a 1-D sequence, got shape {times.shape}"
        raise SpecError(msg)
    if not np.all(np.isfinite(times)):
        msg = "knot times must be finite"
        raise SpecError(msg)
    if not np.all(np.diff(times) > 0.0):
        msg = "knot times must be strictly increasing"
        raise SpecError(msg)
    return times


@dataclass(frozen=True, eq=False)
class PiecewisePolynomial:
    """A scalar piecewise polynomial of degree :data:`DEGREE` in per-piece normalised time.

    Piece ``i`` covers ``breaks[i] <= t <= breaks[i + 1]`` and is
    ``x(t) = sum_k coefficients[i, k] s^k`` with ``s = (t - breaks[i]) / T_i``,
    ``T_i = breaks[i + 1] - breaks[i]``. Outside ``[breaks[0], breaks[-1]]`` the signal holds
    its end value and all its derivatives are zero.

    Parameters
    ----------
    breaks : ndarray, shape (m + 1,)
        Strictly increasing knot times [s].
    coefficients : ndarray, shape (m, DEGREE + 1)
        Ascending monomial coefficients of each piece in its normalised time.

    """

    breaks: NDArray[np.float64]
    coefficients: NDArray[np.float64]

    def __post_init__(self) -> None:
        breaks = _check_knots(self.breaks)
        coefficients = np.asarray(self.coefficients, dtype=float)
        if coefficients.shape != (breaks.size - 1, _N):
            msg = (
                f"coefficients must have shape {(breaks.size - 1, _N)} for "
                f"{breaks.size} breaks, got {coefficients.shape}"
            )
            raise SpecError(msg)
        object.__setattr__(self, "breaks", breaks)
        object.__setattr__(self, "coefficients", coefficients)

    @property
    def durations(self) -> NDArray[np.float64]:
        """Length ``T_i`` of every piece [s], shape ``(m,)``."""
        return np.diff(self.breaks)

    @property
    def t_start(self) -> float:
        """First knot time [s]."""
        return float(self.breaks[0])

    @property
    def t_end(self) -> float:
        """Last knot time [s]."""
        return float(self.breaks[-1])

    def _derivative_coefficients(self, order: int) -> NDArray[np.float64]:
        """Coefficients of ``d^order x / ds^order``, shape ``(m, DEGREE + 1 - order)``."""
        factors = np.array([_falling(k, order) for k in range(order, _N)])
        out: NDArray[np.float64] = self.coefficients[:, order:] * factors
        return out

    def evaluate(self, t: ArrayLike, order: int = 0) -> NDArray[np.float64]:
        """Value (``order = 0``) or ``order``-th time derivative at the times ``t``.

        Parameters
        ----------
        t : array_like
            Times [s], any shape.
        order : int
            Derivative order, ``>= 0`` (0..4 are position to snap); exact, analytic.

        Returns
        -------
        ndarray
            Same shape as ``t``. Before the first and after the last knot the value is the
            end value and every derivative is zero.

        """
        if order < 0:
            msg = f"derivative order must be >= 0, got {order}"
            raise SpecError(msg)
        times = np.asarray(t, dtype=float)
        inside, piece, durations, s = self._locate(times.ravel())
        if order >= _N:
            result = np.zeros_like(s)
        else:
            coefficients = self._derivative_coefficients(order)[piece]
            result = coefficients[:, -1].copy()
            for k in range(coefficients.shape[1] - 2, -1, -1):
                result = result * s + coefficients[:, k]
            result /= durations**order
        if order > 0:
            result = np.where(inside, result, 0.0)
        out: NDArray[np.float64] = result.reshape(times.shape)
        return out

    def _locate(
        self, flat: NDArray[np.float64]
    ) -> tuple[NDArray[np.bool_], NDArray[np.intp], NDArray[np.float64], NDArray[np.float64]]:
        """For times ``flat``: inside the knots?, their piece, its length, and ``s``."""
        inside = (flat >= self.breaks[0]) & (flat <= self.breaks[-1])
        clipped = np.clip(flat, self.breaks[0], self.breaks[-1])
        piece = np.clip(
            np.searchsorted(self.breaks, clipped, side="right") - 1, 0, self.breaks.size - 2
        )
        durations = self.durations[piece]
        return inside, piece, durations, (clipped - self.breaks[piece]) / durations

    def piece_ends(self, order: int = 0) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``order``-th derivative at the start and at the end of every piece.

        Unlike :meth:`evaluate` at a knot, this gives both one-sided values, so that
        ``ends[:-1] - starts[1:]`` are the jumps at the interior knots.

        Returns
        -------
        starts, ends : ndarray, shape (m,)
            Derivatives at ``s = 0`` and at ``s = 1`` of each piece, in time units.

        """
        if order >= _N:
            zeros = np.zeros(self.breaks.size - 1)
            return zeros, zeros.copy()
        coefficients = self._derivative_coefficients(order)
        scale = self.durations**order
        return coefficients[:, 0] / scale, coefficients.sum(axis=1) / scale

    def snap_integral(self) -> float:
        """``integral (d4 x / dt4)^2 dt`` over all pieces, exact."""
        gram = _snap_gram()
        per_piece = np.einsum("ij,jk,ik->i", self.coefficients, gram, self.coefficients)
        return float(np.sum(per_piece / self.durations**7))


@dataclass(frozen=True, eq=False)
class StackedPolynomials:
    """Piecewise polynomials that share their knots (a trajectory's axes), evaluated together.

    For the contouring errors, which evaluate a waypoint trajectory's position, velocity
    and acceleration at millions of times: the pieces, the normalised times and their
    powers are found once for all the polynomials and orders, and each value is one dot
    product of its piece's coefficients (tabulated once per order) with the powers.
    :meth:`PiecewisePolynomial.evaluate` runs Horner's rule, so the two agree to the
    rounding of the terms, not to the bit.

    Parameters
    ----------
    polynomials : sequence of PiecewisePolynomial
        At least one; all with the same breaks.

    """

    polynomials: tuple[PiecewisePolynomial, ...]
    _tables: tuple[NDArray[np.float64], ...] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        polynomials = tuple(self.polynomials)
        if not polynomials or any(
            not np.array_equal(p.breaks, polynomials[0].breaks) for p in polynomials[1:]
        ):
            msg = "the polynomials evaluated together must share their knot times"
            raise SpecError(msg)
        tables = tuple(
            np.stack([p._derivative_coefficients(order) for p in polynomials], axis=1)  # noqa: SLF001
            for order in range(_N)
        )  # (pieces, polynomials, terms) for each order
        object.__setattr__(self, "polynomials", polynomials)
        object.__setattr__(self, "_tables", tables)

    def evaluate(self, t: ArrayLike, orders: Sequence[int]) -> list[NDArray[np.float64]]:
        """Value (order 0) and time derivatives of ``orders`` at the times ``t``.

        Returns
        -------
        list of ndarray
            For each order, shape ``(n, len(polynomials))`` for the ``n`` times of ``t``
            (flattened); outside the knots as :meth:`PiecewisePolynomial.evaluate`.

        """
        if any(order < 0 for order in orders):
            msg = f"derivative orders must be >= 0, got {list(orders)}"
            raise SpecError(msg)
        flat = np.asarray(t, dtype=float).ravel()
        inside, piece, durations, s = self.polynomials[0]._locate(flat)  # noqa: SLF001
        powers = np.empty((s.size, _N))
        powers[:, 0] = 1.0
        for k in range(1, _N):
            powers[:, k] = powers[:, k - 1] * s
        out = []
        for order in orders:
            if order >= _N:
                out.append(np.zeros((s.size, len(self.polynomials))))
                continue
            result = np.einsum("nak,nk->na", self._tables[order][piece], powers[:, : _N - order])
            if order > 0:
                result /= (durations**order)[:, None]
                result = np.where(inside[:, None], result, 0.0)
            out.append(result)
        return out


def _pieces_from_end_derivatives(
    times: NDArray[np.float64], derivatives: NDArray[np.float64]
) -> PiecewisePolynomial:
    """Hermite pieces from ``derivatives[k, r]`` (time units) at every knot ``k``.

    Each piece is built from its rise ``x(1) - x(0)`` and then offset by ``x(0)``, so a
    large common value (an altitude, a phase of many laps) costs no accuracy.
    """
    durations = np.diff(times)
    ends = np.concatenate([derivatives[:-1], derivatives[1:]], axis=1)
    ends[:, _ENDS] -= ends[:, 0]
    ends[:, 0] = 0.0
    powers = durations[:, None] ** np.arange(_ENDS, dtype=float)
    scaled = ends * np.concatenate([powers, powers], axis=1)
    coefficients = scaled @ _hermite_matrix().T
    coefficients[:, 0] += derivatives[:-1, 0]
    return PiecewisePolynomial(times, coefficients)


def hermite7(knot_times: ArrayLike, knot_derivatives: ArrayLike) -> PiecewisePolynomial:
    """Degree-7 Hermite interpolation of value, velocity, acceleration and jerk at knots.

    Parameters
    ----------
    knot_times : array_like, shape (m + 1,)
        Strictly increasing times [s].
    knot_derivatives : array_like, shape (m + 1, 4)
        Value and its first three time derivatives at every knot.

    Returns
    -------
    PiecewisePolynomial
        The unique degree-7 pieces matching those derivatives at both ends (continuous up
        to the jerk by construction). :func:`min_snap` is this with the optimal interior
        derivatives; other choices give a larger snap integral.

    """
    times = _check_knots(knot_times)
    derivatives = np.asarray(knot_derivatives, dtype=float)
    if derivatives.shape != (times.size, _ENDS):
        msg = f"knot_derivatives must have shape {(times.size, _ENDS)}, got {derivatives.shape}"
        raise SpecError(msg)
    return _pieces_from_end_derivatives(times, derivatives)


#: Upper bandwidth of the reduced system: a knot's 3 unknowns couple to the next knot's.
_BAND = 2 * (_ENDS - 1) - 1


def _solve_interior(times: NDArray[np.float64], rises: NDArray[np.float64]) -> NDArray[np.float64]:
    """The velocity, acceleration and jerk at the interior knots that minimise the snap.

    Piece ``i`` contributes ``y_i^T Q_i y_i`` with ``y_i`` its two ends' derivatives (time
    units), ``Q_i = D_i (B^T H B) D_i / T_i^7``. The unknowns of knot ``k`` (``r = 1..3``)
    couple only to those of knots ``k - 1`` and ``k + 1``, so the normal equations are
    banded (upper bandwidth :data:`_BAND`): assembled in band storage and solved by a
    banded Cholesky factorisation after a symmetric diagonal scaling, in time and memory
    linear in the number of knots. Returns the unknowns knot by knot, ``r`` fastest.
    """
    m = times.size - 1
    durations = np.diff(times)
    powers = durations[:, None] ** np.arange(_ENDS, dtype=float)
    d = np.concatenate([powers, powers], axis=1)  # (m, 8): _end_scaling of each piece
    q = d[:, :, None] * _end_snap_form()[None] * d[:, None, :] / durations[:, None, None] ** 7
    n = (_ENDS - 1) * (m - 1)
    band = np.zeros((_BAND + 1, n))
    rhs = np.zeros(n)
    pieces = np.arange(m)

    def unknown(end: int, r: int) -> tuple[NDArray[np.intp], NDArray[np.bool_]]:
        """Global index of derivative ``r`` at end ``end`` of every piece, and if it is free."""
        knot = pieces + end
        index = (_ENDS - 1) * (knot - 1) + (r - 1)
        return index, (knot >= 1) & (knot <= m - 1) & (r >= 1)

    known = (rises[:-1], rises[1:])  # the value (r = 0) at both ends of each piece
    for a_end in range(2):
        for a_r in range(_ENDS):
            ia, fa = unknown(a_end, a_r)
            if not fa.any():
                continue
            la = _ENDS * a_end + a_r
            contribution = q[:, la, 0] * known[0] + q[:, la, _ENDS] * known[1]
            np.add.at(rhs, ia[fa], -contribution[fa])
            for b_end in range(2):
                for b_r in range(1, _ENDS):
                    ib, fb = unknown(b_end, b_r)
                    both = fa & fb & (ia <= ib)
                    lb = _ENDS * b_end + b_r
                    np.add.at(band, (_BAND + ia[both] - ib[both], ib[both]), q[both, la, lb])
    scale = 1.0 / np.sqrt(band[_BAND])
    rows = np.arange(n)
    for offset in range(_BAND + 1):  # band[_BAND - offset, j] = A[j - offset, j]
        j = rows[offset:]
        band[_BAND - offset, offset:] *= scale[j - offset] * scale[j]
    try:
        solution = scipy.linalg.solveh_banded(band, scale * rhs)
    except np.linalg.LinAlgError as err:  # not positive definite: degenerate knot times
        msg = "the knot times are too unevenly spaced for a minimum-snap solve"
        raise SpecError(msg) from err
    out: NDArray[np.float64] = scale * solution
    return out


def min_snap(knot_times: ArrayLike, knot_values: ArrayLike) -> PiecewisePolynomial:
    """Rest-to-rest minimum-snap degree-7 piecewise polynomial through timed knots.

    Parameters
    ----------
    knot_times : array_like, shape (m + 1,)
        Strictly increasing, finite knot times [s], at least two.
    knot_values : array_like, shape (m + 1,)
        Values the signal passes through at those times.

    Returns
    -------
    PiecewisePolynomial
        Minimiser of ``integral (d4 x / dt4)^2 dt`` over degree-7 pieces through the knots,
        with zero velocity, acceleration and jerk at both ends and continuous velocity,
        acceleration and jerk inside (the optimum is continuous up to the 6th derivative).

    Raises
    ------
    SpecError
        On fewer than two knots, non-increasing or non-finite times, non-finite values or a
        length mismatch.

    """
    times = _check_knots(knot_times)
    values = np.asarray(knot_values, dtype=float)
    if values.shape != times.shape:
        msg = f"knot_values must have shape {times.shape}, got {values.shape}"
        raise SpecError(msg)
    if not np.all(np.isfinite(values)):
        msg = "knot values must be finite"
        raise SpecError(msg)
    m = times.size - 1
    derivatives = np.zeros((m + 1, _ENDS))
    derivatives[:, 0] = values
    if m > 1:
        # The snap does not see a constant offset: solve for the values less the first one.
        free = _solve_interior(times, values - values[0])
        derivatives[1:m, 1:] = free.reshape(m - 1, _ENDS - 1)
    return _pieces_from_end_derivatives(times, derivatives)
