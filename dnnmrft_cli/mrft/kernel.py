"""The MRFT simulator of :mod:`.simulator` as one compiled loop, for small batches.

:func:`~dnnmrft_cli.mrft.simulator.simulate_mrft` steps a batch with a fixed number of
numpy operations per sample: the right trade for thousands of processes, but for the
dozen candidate models of one identification the per-operation overhead is all the
cost. :func:`simulate_mrft_compiled` (used to measure the class tables' amplitude
scales in training) runs the same law (:class:`~.law.MrftLaw`, guards
included), the same exact discretisation and the same cascade as ``simulate_mrft``
(without measurement noise) in a loop compiled by numba, and returns the same
:class:`~.simulator.MrftResponse`; the two agree to rounding (tested).

numba caches the compiled loop beside this file (or in its user cache folder); where no
cache folder is writable it compiles on every run (about a second).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numba import njit  # type: ignore[import-untyped]
from numpy.typing import ArrayLike, NDArray

from dnnmrft_cli.mrft.law import MrftParameters
from dnnmrft_cli.mrft.simulator import MrftResponse, Simulated, check_run, size_of
from dnnmrft_cli.plant.cascade import LateralCascade
from dnnmrft_cli.plant.discretisation import DiscreteProcess, zoh_discretise

__all__ = ["simulate_mrft_compiled"]

Array = NDArray[np.float64]


def _njit(function: Any) -> Any:  # noqa: ANN401 - numba's dispatcher
    try:
        return njit(cache=True)(function)
    except RuntimeError:  # numba: "cannot cache function ...: no locator available"
        return njit(cache=False)(function)


@_njit
def _run(  # noqa: C901, PLR0912, PLR0915 - one loop, kept whole for the compiler
    phi_a: Array,
    gn_a: Array,
    gp_a: Array,
    d_a: NDArray[np.intp],
    phi_b: Array,
    gn_b: Array,
    gp_b: Array,
    d_b: NDArray[np.intp],
    cascade: bool,
    gains: Array,
    law: Array,
    setpoint: Array,
    dt: float,
    steps: int,
) -> tuple[Array, Array, Array]:
    """Bank ``a`` is the process (the inner one of a cascade), ``b`` the lateral one."""
    n_proc, n_a = gn_a.shape
    n_b = gn_b.shape[1]
    beta, h, bias, hold, confirm = law[0], law[1], law[2], law[3], law[4]
    y_rec = np.empty((n_proc, steps))
    u_rec = np.empty((n_proc, steps))
    e_rec = np.empty((n_proc, steps))
    for i in range(n_proc):
        xa = np.zeros(n_a)
        xb = np.zeros(n_b)
        new_a = np.empty(n_a)
        new_b = np.empty(n_b)
        ua = np.zeros(steps)  # inputs of bank a (before t = 0: zero)
        ub = np.zeros(steps)
        state = 1.0
        candidate = 0.0
        count = 0
        confirmed = 0.0
        armed = True
        since = 0
        integral = 0.0
        for k in range(steps):
            y = xb[0] if cascade else xa[0]
            e = setpoint[i] - y
            if k == 0:
                state = 1.0 if e >= 0 else -1.0
                candidate = abs(e)
            else:
                z = state * e
                if z > candidate:
                    candidate = z
                    count = 0
                else:
                    count += 1
                if count >= confirm:
                    confirmed = candidate
                    armed = True
                since += 1
                if armed and z < -beta * confirmed and since >= hold:
                    state = -state
                    candidate = -z
                    count = 0
                    confirmed = 0.0
                    armed = False
                    since = 0
            u = bias + h * state
            y_rec[i, k] = y
            u_rec[i, k] = u
            e_rec[i, k] = e
            if cascade:
                theta = xa[0]
                inner_error = u - theta
                ua[k] = gains[0] * inner_error + gains[1] * integral - gains[2] * xa[1]
                integral += dt * inner_error
                ub[k] = theta
                j = k - d_b[i]
                now_b = ub[j] if j >= 0 else 0.0
                prev_b = ub[j - 1] if j >= 1 else 0.0
                for r in range(n_b):
                    acc = gn_b[i, r] * now_b + gp_b[i, r] * prev_b
                    for c in range(n_b):
                        acc += phi_b[i, r, c] * xb[c]
                    new_b[r] = acc
                xb[:] = new_b
            else:
                ua[k] = u
            j = k - d_a[i]
            now_a = ua[j] if j >= 0 else 0.0
            prev_a = ua[j - 1] if j >= 1 else 0.0
            for r in range(n_a):
                acc = gn_a[i, r] * now_a + gp_a[i, r] * prev_a
                for c in range(n_a):
                    acc += phi_a[i, r, c] * xa[c]
                new_a[r] = acc
            xa[:] = new_a
    return y_rec, u_rec, e_rec


def _tiled(disc: DiscreteProcess, size: int) -> tuple[Array, Array, Array, NDArray[np.intp]]:
    def rows(a: Array) -> Array:
        return np.ascontiguousarray(np.broadcast_to(a, (size, *a.shape[1:])))

    delay = np.ascontiguousarray(np.broadcast_to(disc.delay_steps, (size,)).astype(np.intp))
    return rows(disc.phi), rows(disc.gamma_now), rows(disc.gamma_prev), delay


def simulate_mrft_compiled(
    process: Simulated,
    params: MrftParameters,
    dt: float = 1e-3,
    duration: float = 10.0,
    setpoint: ArrayLike = 0.0,
) -> MrftResponse:
    """:func:`~dnnmrft_cli.mrft.simulator.simulate_mrft` without noise, compiled."""
    check_run(dt, duration, 0.0)
    batch = size_of(process)
    size = batch or 1
    steps = int(np.floor(duration / dt + 1e-9)) + 1
    r = np.ascontiguousarray(np.broadcast_to(np.asarray(setpoint, dtype=float), (size,)))
    law = np.array(
        [params.beta, params.h, params.bias, params.hold_steps(dt), params.confirm_samples],
        dtype=float,
    )
    if isinstance(process, LateralCascade):
        a = _tiled(zoh_discretise(process.inner, dt), size)
        b = _tiled(zoh_discretise(process.outer, dt), size)
        g = process.inner_gains
        gains = np.array([g.kp, g.ki, g.kd])
        y, u, e = _run(*a, *b, True, gains, law, r, dt, steps)  # noqa: FBT003
    else:
        a = _tiled(zoh_discretise(process, dt), size)
        empty = (np.zeros((size, 1, 1)), np.zeros((size, 1)), np.zeros((size, 1)))
        b = (*empty, np.zeros(size, dtype=np.intp))
        y, u, e = _run(*a, *b, False, np.zeros(3), law, r, dt, steps)  # noqa: FBT003
    t = np.arange(steps, dtype=float) * dt

    def shaped(rec: Array) -> Array:
        return np.asarray(rec[0].copy() if batch is None else rec)

    return MrftResponse(t, shaped(y), shaped(u), shaped(e), params, dt)

