"""The lateral cascade as its two digital controllers fly it, lifted to the outer rate.

The outer loop is broken at the outer controller's sampled command ``r_in[k]`` (the inner
reference, held for one outer period ``T_o``). Between that command and what the outer
controller measures lie:

* the inner loop, closed by ``cascade.inner_gains`` under ``cascade.inner_controller`` at
  ``T_i``: ``u[j] = kp (r_in - theta[j]) + I[j] - kd D[j]`` (the law of
  :mod:`dnnmrft_cli.plant.digital`, its derivative form and filter), the attitude
  process behind a zero-order hold with its fractional delay ``tau_in``;
* the lateral process driven by the continuous tilt ``theta(t)`` (not a sampled one);
  its delay ``tau_lat`` commutes through the LTI lateral dynamics and is taken as a
  delay of the measured position and velocity: the outer controller at ``t = k T_o``
  measures ``y(k T_o - tau_lat)`` and ``y'(k T_o - tau_lat)``, exactly (an intersample
  output map at the fractional offset).

For an integer ratio ``N = T_o / T_i`` (the outer sample coincides with an inner one, and
the inner controller uses the new command at that same sample) the result is exact: with
``H(z)`` the inner-rate transfer from the inner reference to the measured output and
``z_m = e^{j (w T_o + 2 pi m) / N}``, the hold and the decimation give::

    P(e^{j w T_o}) = e^{-j w T_o q} (1/N) sum_{m<N} z_m^p H(z_m) (1 - e^{-j w T_o})/(1 - z_m^-1)

(``q`` outer and ``p`` inner samples place the measurement instant). ``H`` comes from
one structured solve per point (the combined five-state continuous plant discretised at
``T_i``; its two integrators factored out exactly, so low frequencies keep their digits)
and the delay as ``z^-d``: no delay-line states, ``N`` points per frequency.

For a non-integer ratio the loop is periodic, not time-invariant at the outer rate: the
inner controller picks up each new command at its next sample, after a wait that cycles
over ``[0, T_i)``. The paths are then its average time-invariant part: the outer command
held (``ZOH`` at ``T_o``), sampled by the inner controller, and the output sampled at
``T_o``, keeping of the inner sampler's aliases only the one that stays at the command's
frequency (the others move to frequencies a non-integer ratio makes incoherent)::

    P(e^{j w T_o}) = 1/(T_o T_i) sum_n G_in G_lat ZOH_i ZOH_o W(e^{j w_n T_i}),
    w_n = w + 2 pi n / T_o,

``W`` the inner loop's reference-to-command transfer at ``T_i``. This amounts to a
pickup wait of half an inner sample on average. A continuous inner controller
(``rate_hz=None``) under a sampled outer one takes the same sum with the continuous
closed inner loop, which is then exact. The sums keep ``2 * ALIASES`` terms (their
terms fall as ``|w_n|^-6`` or faster).

``tests/plant/test_sampled_cascade.py`` checks the exact lift against the time-domain
multirate loop of :func:`dnnmrft_cli.plant.sampled_loop.digital_loop`, and the
non-integer average against a simulation of the periodic loop.
"""

from __future__ import annotations

import functools
import math

import numpy as np
from numpy.typing import NDArray

from dnnmrft_cli.errors import ResourceLimitError, SpecError, UnstableLoopError
from dnnmrft_cli.plant.cascade import ClosedInnerLoop, LateralCascade
from dnnmrft_cli.plant.digital import DigitalController
from dnnmrft_cli.plant.discretisation import expm_batch, zoh_discretise
from dnnmrft_cli.plant.sampled_paths import LoopPaths, derivative_paths, sampled_process_paths

__all__ = ["ALIASES", "MAX_RATIO", "cascade_paths", "inner_spectral_radius", "rate_ratio"]

Complex = NDArray[np.complex128]
Float = NDArray[np.float64]

#: The largest ``T_o / T_i``: an inner loop at 100 kHz under an outer one at 100 Hz.
MAX_RATIO = 1000
#: Half the number of alias terms of the non-integer (and continuous-inner) sum.
ALIASES = 24
#: A ratio within this relative distance of an integer is that integer.
_INTEGER_TOLERANCE = 1e-9
#: Points per solve batch: bounds the memory of one call (about 2 MB per array).
_CHUNK = 1 << 17


def rate_ratio(inner: DigitalController, outer: DigitalController) -> tuple[float, bool]:
    """``(T_o / T_i, whether it is an integer)``; refuses an outer loop faster than its inner."""
    ratio = outer.period_s / inner.period_s
    if ratio < 1.0 - _INTEGER_TOLERANCE:
        msg = (
            f"the outer controller ({outer.rate_hz:g} Hz) runs faster than the inner one "
            f"({inner.rate_hz:g} Hz); a cascade's outer loop is the slower"
        )
        raise SpecError(msg)
    if ratio > MAX_RATIO:
        msg = f"the inner controller runs more than {MAX_RATIO} times faster than the outer one"
        raise ResourceLimitError(msg)
    whole = round(ratio)
    return ratio, abs(ratio - whole) <= _INTEGER_TOLERANCE * ratio


def cascade_paths(
    cascade: LateralCascade, outer: DigitalController, omega: NDArray[np.float64]
) -> LoopPaths:
    """The lateral loop's paths at ``omega`` (rad/s, up to ``pi / T_o``), broken at ``r_in``.

    ``proportional``: command to the measured position at the outer samples;
    ``derivative``: to the measured velocity (``outer.derivative == "measured"``) or the
    backward difference of the position, through ``outer``'s filter; ``integral``:
    ``T_o z^-1 / (1 - z^-1)`` times the proportional path; ``s = (1 - z^-1) / T_o``.
    Raises :class:`UnstableLoopError` when the inner loop is unstable as flown (the lifted
    paths would then hide unstable poles from a Nyquist count).
    """
    if not outer.sampled:
        msg = "cascade_paths needs a sampled outer controller (a rate)"
        raise SpecError(msg)
    if cascade.inner.batch_size is not None or cascade.outer.batch_size is not None:
        msg = "cascade_paths takes one cascade, not a batch"
        raise SpecError(msg)
    w = np.asarray(omega, dtype=float)
    inner = cascade.inner_controller
    if inner.sampled:
        radius = inner_spectral_radius(cascade)
        if not radius < 1.0:
            msg = (
                f"the inner loop is unstable as flown ({inner.describe()}): spectral radius "
                f"{radius:.4g}"
            )
            raise UnstableLoopError(msg)
        ratio, whole = rate_ratio(inner, outer)
        if whole:
            position, velocity = _lifted(cascade, outer.period_s, round(ratio), w)
        else:
            position, velocity = _averaged(cascade, outer.period_s, w)
    else:
        position, velocity = _averaged(cascade, outer.period_s, w)
    z_inv = np.exp(-1j * w * outer.period_s)
    p, i, d, s = derivative_paths(outer, z_inv, position, velocity)
    return LoopPaths(w, p, i, d, s)


# -- the combined plant ---------------------------------------------------------------


def _combined(cascade: LateralCascade) -> tuple[Float, Float]:
    """``(A, B)`` of ``x = (theta, theta', theta'', y, y')`` driven by the inner command."""
    a_in, b_in, _ = cascade.inner.state_space()
    a_lat, b_lat, _ = cascade.outer.state_space()
    n_in = a_in.shape[1]
    n = n_in + a_lat.shape[1]
    a = np.zeros((n, n))
    a[:n_in, :n_in] = a_in[0]
    a[n_in:, n_in:] = a_lat[0]
    a[n_in:, 0] = b_lat[0]  # the lateral process is driven by the tilt theta = x[0]
    b = np.zeros(n)
    b[:n_in] = b_in[0]
    return a, b


def _flows(a: Float, b: Float, times: list[float]) -> tuple[Float, Float]:
    """``e^{A t}`` and ``int_0^t e^{A s} ds B`` for each ``t`` (one batched exponential)."""
    n = a.shape[0]
    m = np.zeros((len(times), n + 1, n + 1))
    m[:, :n, :n] = a
    m[:, :n, n] = b
    e = expm_batch(m * np.asarray(times, dtype=float)[:, None, None])
    return e[:, :n, :n], e[:, :n, n]


def _split(delay: float, step: float) -> tuple[int, float]:
    """``delay = d step + eps`` with ``0 <= eps < step`` (as :func:`zoh_discretise`)."""
    whole = math.floor(delay / step + 1e-9)
    return whole, min(max(delay - whole * step, 0.0), step)


def _measurement_instant(tau: float, step: float, ratio: int) -> tuple[int, int, float]:
    """``(q, p, delta)``: ``k T_o - tau = (k - q) T_o + p T_i + delta``, ``0 <= delta < T_i``."""
    back = math.ceil(tau / step - 1e-9)  # inner samples from the one at or before the instant
    delta = (back - tau / step) * step
    if delta < 1e-9 * step:
        delta = 0.0
    q = -(-back // ratio)
    return q, q * ratio - back, delta


def _resolvent(
    w: Complex, delta: Float, g_now: Float, g_prev: Float, z_inv: Complex, n_in: int
) -> Complex:
    """``((w + 1) I - Phi)^-1 (g_now + g_prev z^-1)`` for the cascade's ``Phi = I + delta``.

    ``w = z - 1``. The first column of each block of ``delta`` is zero (an integrator:
    nothing depends on the angle in the inner block, nor on the position in the lateral
    one), so each block is solved with its integrator's ``1/w`` factored out exactly.
    """
    rhs = g_now[None, :] + g_prev[None, :] * z_inv[:, None]
    out = np.empty_like(rhs)
    for lo, hi in ((0, n_in), (n_in, delta.shape[0])):
        block = delta[lo:hi, lo:hi]
        h = rhs[:, lo:hi].copy()
        if lo:
            h += _times(out[:, :lo], delta[lo:hi, :lo].T)
        tail = _solve_shifted(w, block[1:, 1:], h[:, 1:])
        out[:, lo + 1 : hi] = tail
        out[:, lo] = (h[:, 0] + _times(tail, block[0, 1:])) / w
    return out


def _times(v: Complex, m: Float) -> Complex:
    """``v @ m`` for a complex ``v`` and a real ``m`` (two real products: BLAS, no casts)."""
    return np.asarray(v.real @ m + 1j * (v.imag @ m))


def _solve_shifted(w: Complex, r: Float, h: Complex) -> Complex:
    """``(w I - r)^-1 h`` for each row, ``r`` 1x1 or 2x2 (explicit, no cancellation)."""
    if r.shape[0] == 1:
        return np.asarray(h / (w - r[0, 0])[:, None])
    d00, d11 = w - r[0, 0], w - r[1, 1]
    det = d00 * d11 - r[0, 1] * r[1, 0]
    x0 = (d11 * h[:, 0] + r[0, 1] * h[:, 1]) / det
    x1 = (r[1, 0] * h[:, 0] + d00 * h[:, 1]) / det
    return np.stack([x0, x1], axis=1)


def _inner_feedback(
    cascade: LateralCascade, z_inv: Complex, theta: Complex, rate: Complex
) -> Complex:
    """``W = u / r_in`` of the inner loop at ``T_i`` from the sampled angle and rate paths."""
    gains = cascade.inner_gains
    controller = cascade.inner_controller
    p, i, d, _ = derivative_paths(controller, z_inv, theta, rate)
    forward = gains.kp + gains.ki * controller.period_s * z_inv / (1.0 - z_inv)
    return np.asarray(forward / (1.0 + gains.kp * p + gains.ki * i + gains.kd * d))


def _lifted(
    cascade: LateralCascade, period: float, ratio: int, omega: Float
) -> tuple[Complex, Complex]:
    """Exact measured position and velocity per outer command (integer ``ratio``)."""
    n_in, d, q, p, g_now, g_prev, g1, g2, out_map, step_minus_identity = _lift_parts(cascade, ratio)
    lateral = slice(n_in, step_minus_identity.shape[0])

    big = omega * period
    hold_num = -np.expm1(-1j * big)
    shift = np.exp(-1j * big * q)
    angles = (big[:, None] + 2.0 * np.pi * np.arange(ratio)[None, :]) / ratio
    flat = angles.ravel()
    result = np.empty((flat.size, 2), dtype=complex)
    for start in range(0, flat.size, _CHUNK):
        theta_m = flat[start : start + _CHUNK]
        sin = np.sin(theta_m)
        versine = 2.0 * np.sin(0.5 * theta_m) ** 2  # 1 - cos, exact near z = 1
        w_shift = -versine + 1j * sin  # z - 1
        z_inv = (1.0 - versine) - 1j * sin
        v = _resolvent(w_shift, step_minus_identity, g_now, g_prev, z_inv, n_in)
        delay = np.exp(-1j * d * theta_m)
        feedback = _inner_feedback(cascade, z_inv, v[:, 0] * delay, v[:, 1] * delay)
        x_out = _times(v, out_map.T) + g1[lateral][None, :] * z_inv[:, None] + g2[lateral][None, :]
        hold = 1.0 / (versine + 1j * sin)  # 1 / (1 - z^-1)
        weight = feedback * hold * np.exp(1j * (p - d) * theta_m)
        result[start : start + theta_m.size] = x_out * weight[:, None]
    lifted = result.reshape(omega.size, ratio, 2).mean(axis=1)
    factor = hold_num * shift
    return lifted[:, 0] * factor, lifted[:, 1] * factor


@functools.lru_cache(maxsize=64)
def _lift_parts(
    cascade: LateralCascade, ratio: int
) -> tuple[int, int, int, int, Float, Float, Float, Float, Float, Float]:
    """What the lift needs of the plant, whatever the frequency (kept per cascade).

    A margin's root refinement evaluates the same loop at a few dozen frequencies
    apart: the plant's exponentials are computed once for them.
    """
    step = cascade.inner_controller.period_s
    a, b = _combined(cascade)
    n_in = cascade.inner.state_space()[0].shape[1]
    d, eps = _split(float(cascade.inner.tau), step)
    q, p, delta = _measurement_instant(float(cascade.outer.tau), step, ratio)
    phis, gammas = _flows(a, b, [step, step - eps, eps, delta, max(delta - eps, 0.0)])
    g_now, g_prev = gammas[1], phis[1] @ gammas[2]
    if delta <= eps:  # the measurement falls before the delayed command changes
        g1, g2 = gammas[3], np.zeros_like(b)
    else:
        g1, g2 = phis[4] @ gammas[2], gammas[4]
    lateral = slice(n_in, a.shape[0])
    out_map = phis[3][lateral]
    step_minus_identity = phis[0] - np.eye(a.shape[0])
    return n_in, d, q, p, g_now, g_prev, g1, g2, out_map, step_minus_identity


def _averaged(cascade: LateralCascade, period: float, omega: Float) -> tuple[Complex, Complex]:
    """The alias sum of the average time-invariant part (non-integer ratio, continuous inner)."""
    n = np.arange(-ALIASES, ALIASES)
    w_n = (omega[:, None] + 2.0 * np.pi * n[None, :] / period).ravel()
    s = 1j * w_n
    zoh_outer = -np.expm1(-s * period) / s
    inner = cascade.inner_controller
    if inner.sampled:
        step = inner.period_s
        paths = sampled_process_paths(zoh_discretise(cascade.inner, step), inner, w_n)
        z_inv = np.exp(-1j * w_n * step)
        gains = cascade.inner_gains
        forward = gains.kp + gains.ki * step * z_inv / (1.0 - z_inv)
        loop = gains.kp * paths.proportional + gains.ki * paths.integral
        feedback = forward / (1.0 + loop + gains.kd * paths.derivative)
        zoh_inner = -np.expm1(-s * step) / s
        tilt = cascade.inner.frequency_response(w_n) * zoh_inner * feedback / step
    else:
        tilt = ClosedInnerLoop(cascade.inner, cascade.inner_gains).frequency_response(w_n)
    terms = (tilt * cascade.outer.frequency_response(w_n) * zoh_outer / period).reshape(
        omega.size, n.size
    )
    return terms.sum(axis=1), (terms * s.reshape(terms.shape)).sum(axis=1)


@functools.lru_cache(maxsize=64)
def inner_spectral_radius(cascade: LateralCascade) -> float:
    """Largest eigenvalue magnitude of the inner loop as flown (< 1: stable)."""
    controller = cascade.inner_controller
    gains = cascade.inner_gains
    step = controller.period_s
    a_x, b_x = zoh_discretise(cascade.inner, step).augmented(0)
    n = a_x.shape[0]
    integral = gains.ki != 0.0
    difference = controller.derivative == "difference"
    filtered = controller.derivative_filter_hz is not None
    size = n + int(integral) + int(difference) + int(filtered)
    i_at, prev_at = n, n + int(integral)
    f_at = prev_at + int(difference)
    derivative = np.zeros(size)
    if difference:
        derivative[0] = 1.0 / step
        derivative[prev_at] = -1.0 / step
    else:
        derivative[1] = 1.0
    if filtered:
        a = math.exp(-2.0 * math.pi * float(controller.derivative_filter_hz or 0.0) * step)
        derivative = (1.0 - a) * derivative
        derivative[f_at] += a
    u = -gains.kd * derivative
    u[0] -= gains.kp
    if integral:
        u[i_at] += 1.0
    m = np.zeros((size, size))
    m[:n, :n] = a_x
    m[:n] += np.outer(b_x, u)
    if integral:
        m[i_at, i_at] = 1.0
        m[i_at, 0] = -gains.ki * step
    if difference:
        m[prev_at, 0] = 1.0
    if filtered:
        m[f_at] = derivative
    return float(np.max(np.abs(np.linalg.eigvals(m))))
