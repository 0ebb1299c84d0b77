"""Exact zero-order-hold discretisation of delayed processes, batched.

For ``x' = A x + B u(t - tau)`` with ``u`` held over each step ``dt`` and
``tau = d dt + eps`` (``0 <= eps < dt``)::

    x[k+1] = Phi x[k] + Gamma_now u[k-d] + Gamma_prev u[k-d-1]

with ``Phi = e^{A dt}``, ``Gamma_now = int_0^{dt-eps} e^{As} ds B`` and
``Gamma_prev = e^{A (dt-eps)} int_0^{eps} e^{As} ds B``: exact for piecewise-constant
inputs, fractional delays included. All matrices are computed for a whole batch of
processes with one batched matrix exponential (:func:`expm_batch`: scaling and squaring
of a Taylor series, vectorised over the batch; the state matrices here are at most 6 x 6,
where a Python-level loop over the batch would cost more than the arithmetic).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from dnnmrft_cli.errors import PhysicalRangeError
from dnnmrft_cli.plant.models import Process

__all__ = ["DiscreteProcess", "expm_batch", "zoh_discretise"]

#: Taylor terms after scaling to a 1-norm <= 0.5: truncation below 1e-17 relative.
_TAYLOR_TERMS = 16


def expm_batch(m: NDArray[np.float64]) -> NDArray[np.float64]:
    """``e^M`` of each matrix of ``m (N, k, k)``: scaling and squaring of a Taylor series.

    Each matrix is scaled by ``2^-s`` to a 1-norm of at most 0.5, its series summed to
    ``_TAYLOR_TERMS`` terms, and squared back ``s`` times (each matrix its own ``s``).
    """
    norm = np.abs(m).sum(axis=1).max(axis=1)
    with np.errstate(divide="ignore"):
        s = np.where(norm > 0.5, np.ceil(np.log2(np.where(norm > 0, norm, 1.0) / 0.5)), 0.0)
    s = s.astype(np.intp)
    scaled = m / np.ldexp(1.0, s)[:, None, None]
    eye = np.broadcast_to(np.eye(m.shape[1]), m.shape)
    result = eye.copy()
    term = eye.copy()
    for k in range(1, _TAYLOR_TERMS + 1):
        term = term @ scaled / k
        result = result + term
    for i in range(int(s.max(initial=0))):
        more = s > i
        result[more] = result[more] @ result[more]
    return np.asarray(result)


@dataclass(frozen=True)
class DiscreteProcess:
    """A batch of N processes discretised at step ``dt`` [s].

    ``phi (N, n, n)``, ``gamma_now (N, n)``, ``gamma_prev (N, n)``, ``delay_steps (N,)``
    (the integer part ``d`` of ``tau/dt``). State ``x[0]`` is the output, ``x[1]`` its
    derivative.
    """

    dt: float
    phi: NDArray[np.float64]
    gamma_now: NDArray[np.float64]
    gamma_prev: NDArray[np.float64]
    delay_steps: NDArray[np.intp]

    @property
    def size(self) -> int:
        """Number of processes N."""
        return int(self.phi.shape[0])

    @property
    def order(self) -> int:
        """State dimension n."""
        return int(self.phi.shape[1])

    def augmented(self, index: int = 0) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """One process with its delay line as states: ``xi[k+1] = A xi[k] + B u[k]``.

        ``xi = (x, u[k-1], ..., u[k-d-1])``; the output is ``xi[0]``.
        """
        n, d = self.order, int(self.delay_steps[index])
        size = n + d + 1
        a = np.zeros((size, size))
        b = np.zeros(size)
        a[:n, :n] = self.phi[index]
        # u[k-d] is the input itself when d == 0, else the delay line entry d-1.
        if d == 0:
            b[:n] = self.gamma_now[index]
        else:
            a[:n, n + d - 1] = self.gamma_now[index]
        a[:n, n + d] = self.gamma_prev[index]
        b[n] = 1.0
        for i in range(1, d + 1):
            a[n + i, n + i - 1] = 1.0
        return a, b


def _input_integral(
    a: NDArray[np.float64], b: NDArray[np.float64], t: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``(e^{A t}, int_0^t e^{As} ds B)`` for a batch, via one augmented exponential."""
    n_batch, n, _ = a.shape
    m = np.zeros((n_batch, n + 1, n + 1))
    m[:, :n, :n] = a
    m[:, :n, n] = b
    e = expm_batch(m * t[:, None, None])
    return e[:, :n, :n], e[:, :n, n]


def zoh_discretise(process: Process, dt: float) -> DiscreteProcess:
    """Discretise a process (or a batch) exactly at step ``dt`` seconds."""
    if not dt > 0:
        msg = f"time step must be > 0 s, got {dt:g}"
        raise PhysicalRangeError(msg)
    a, b, _ = process.state_space()
    n_batch = a.shape[0]
    tau = np.broadcast_to(np.asarray(process.tau, dtype=float), (n_batch,))
    steps = np.floor(tau / dt + 1e-9).astype(np.intp)
    eps = np.clip(tau - steps * dt, 0.0, dt)
    phi, _ = _input_integral(a, b, np.full(n_batch, dt))
    phi_rest, gamma_now = _input_integral(a, b, dt - eps)
    _, gamma_eps = _input_integral(a, b, eps)
    gamma_prev = np.einsum("kij,kj->ki", phi_rest, gamma_eps)
    return DiscreteProcess(dt, phi, gamma_now, gamma_prev, steps)
