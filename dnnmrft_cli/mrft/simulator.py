"""MRFT experiments in simulation: the law of :mod:`.law` closing a sampled loop.

The process is discretised exactly (:func:`~dnnmrft_cli.plant.discretisation.zoh_discretise`:
zero-order hold, fractional delays included) and the law runs at the same step ``dt``,
as on a flight controller::

    y[k] = x[k][0]            e[k] = r - (y[k] + noise)        u[k] = MRFT(e[k])
    x[k+1] = Phi x[k] + Gamma_now u[k-d] + Gamma_prev u[k-d-1]

The process is driven by the whole output ``u = bias +- h`` (inputs before ``t = 0`` are
0): the model is linear about the true trim, so a bias is a trim error, and the limit
cycle turns asymmetric. A batch of processes (1-D parameter arrays) runs in lock step:
each sample is a fixed number of numpy operations on ``(N,)`` arrays; past inputs sit in
one ring buffer per process, read at each process's own delay.

A :class:`~dnnmrft_cli.plant.cascade.LateralCascade` is run as flown: the MRFT output is
the reference ``r_in`` of the inner loop, closed by its PID with the derivative on the
measurement (``u_in = kp (r_in - theta) + ki int(r_in - theta) - kd theta'``, ``theta'``
the second state of the inner process), and the inner output ``theta``, sampled, drives
the lateral process through its own delay (seed Eq. eq_closed_loop_lat).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dnnmrft_cli.errors import PhysicalRangeError
from dnnmrft_cli.mrft.describing_function import LimitCycle
from dnnmrft_cli.mrft.law import MrftLaw, MrftParameters
from dnnmrft_cli.plant.cascade import LateralCascade
from dnnmrft_cli.plant.discretisation import DiscreteProcess, zoh_discretise
from dnnmrft_cli.plant.models import InnerProcess, LateralProcess
from dnnmrft_cli.serialise import Result

__all__ = ["MrftResponse", "check_run", "simulate_mrft", "size_of"]

Array = NDArray[np.float64]
Simulated = InnerProcess | LateralProcess | LateralCascade


@dataclass(frozen=True)
class MrftResponse(Result):
    """Sampled response of an MRFT experiment.

    ``t (K,)`` [s]; ``y``, ``u``, ``e`` are ``(K,)`` for one process and ``(N, K)`` for a
    batch: ``y`` the true process output, ``u`` the MRFT output (``bias +- h``) and
    ``e = r - y_measured`` the error the law saw (measured output = ``r - e``).
    """

    t: Array
    y: Array
    u: Array
    e: Array
    params: MrftParameters
    dt: float

    def limit_cycle(self, settle_s: float | None = None) -> LimitCycle:
        """The steady cycle measured after ``settle_s`` [s] (default: the second half).

        Cycles run between rising edges of ``u``; the period is their mean length and the
        amplitude the mean half peak-to-peak of ``y`` over them. ``nan`` without two
        rising edges after ``settle_s``.
        """
        start = self.t[-1] / 2 if settle_s is None else settle_s
        rows_y, rows_u = np.atleast_2d(self.y), np.atleast_2d(self.u)
        period = np.full(rows_y.shape[0], np.nan)
        amplitude = np.full(rows_y.shape[0], np.nan)
        for i, (y, u) in enumerate(zip(rows_y, rows_u, strict=True)):
            edges = np.flatnonzero(u[1:] > u[:-1]) + 1
            edges = edges[self.t[edges] >= start]
            if edges.size < 2:
                continue
            period[i] = float(np.mean(np.diff(self.t[edges])))
            halves = [np.ptp(y[a:b]) / 2 for a, b in itertools.pairwise(edges)]
            amplitude[i] = float(np.mean(halves))
        if self.y.ndim == 1:
            return LimitCycle(2 * np.pi / period[0], float(period[0]), float(amplitude[0]))
        return LimitCycle(2 * np.pi / period, period, amplitude)
class _DelayedBank:
    """N discretised processes with input ring buffers, advanced one sample at a time.

    States are stored ``(n, N)`` and ``Phi`` as ``(n, n, N)`` so that one step is a few
    vector operations over the batch.
    """

    def __init__(self, disc: DiscreteProcess, size: int) -> None:
        def tiled(a: Array) -> Array:
            return np.broadcast_to(a, (size, *a.shape[1:])) if a.shape[0] == 1 else a

        self.phi = np.ascontiguousarray(np.moveaxis(tiled(disc.phi), 0, -1))
        self.g_now = np.ascontiguousarray(tiled(disc.gamma_now).T)
        self.g_prev = np.ascontiguousarray(tiled(disc.gamma_prev).T)
        delay = np.broadcast_to(disc.delay_steps, (size,)).astype(np.intp)
        self.x = np.zeros((disc.order, size))
        # Doubled ring: u[k] is written at slots k % L and k % L + L, so u[k - d] is at
        # slot k % L + L - d with 0 < L - d: no wrap-around per process.
        self._length = int(delay.max()) + 2
        self._ring = np.zeros((2 * self._length, size))
        self._flat = self._ring.reshape(-1)
        self._base = (self._length - delay) * size + np.arange(size)
        self._size = size
        self._k = 0

    @property
    def output(self) -> Array:
        """``x[0]`` of every process (a view)."""
        return np.asarray(self.x[0])

    @property
    def rate(self) -> Array:
        """``x[1]``, the output's derivative (a view)."""
        return np.asarray(self.x[1])

    def advance(self, u: Array) -> None:
        """Apply the inputs ``u[k] (N,)`` of this sample and move to the next."""
        slot = self._k % self._length
        self._ring[slot] = u
        self._ring[slot + self._length] = u
        now = self._base + slot * self._size
        u_now = self._flat[now]
        u_prev = self._flat[now - self._size]
        self.x = (self.phi * self.x[None]).sum(axis=1) + self.g_now * u_now + self.g_prev * u_prev
        self._k += 1


def size_of(process: Simulated) -> int | None:
    """The batch size of ``process`` (``None`` for a single one); cascades must agree."""
    if isinstance(process, LateralCascade):
        sizes = {s for s in (process.inner.batch_size, process.outer.batch_size) if s}
        if len(sizes) > 1:
            msg = "inner and lateral batches of a cascade must have the same length"
            raise PhysicalRangeError(msg)
        return sizes.pop() if sizes else None
    return process.batch_size


def check_run(dt: float, duration: float, noise_std: float) -> None:
    """Refuse a step, duration or noise level that cannot be simulated."""
    if not (np.isfinite(dt) and dt > 0):
        msg = f"time step must be > 0 s, got {dt:g}"
        raise PhysicalRangeError(msg)
    if not (np.isfinite(duration) and duration >= dt):
        msg = f"duration must be at least one step ({dt:g} s), got {duration:g}"
        raise PhysicalRangeError(msg)
    if not (np.isfinite(noise_std) and noise_std >= 0):
        msg = f"noise_std must be >= 0, got {noise_std:g}"
        raise PhysicalRangeError(msg)


def simulate_mrft(
    process: Simulated,
    params: MrftParameters,
    dt: float = 1e-3,
    duration: float = 10.0,
    setpoint: ArrayLike = 0.0,
    noise_std: float = 0.0,
    seed: int | None = None,
) -> MrftResponse:
    """Simulate the MRFT on ``process`` (one or a batch) from rest for ``duration`` [s].

    Parameters
    ----------
    process : InnerProcess, LateralProcess or LateralCascade
        Single, or a batch (1-D parameter arrays, N processes).
    params : MrftParameters
        The law (Eq. mrft_algorithm) and its guards.
    dt : float
        Sample time of plant and law [s].
    duration : float
        Length [s]; samples at ``t = 0, dt, ..., duration``.
    setpoint : float or (N,) array
        Reference ``r`` in output units.
    noise_std : float
        Standard deviation of white Gaussian noise added to the measured output.
    seed : int, optional
        Seed of the noise generator.

    Returns
    -------
    MrftResponse
        ``(K,)`` signals for one process, ``(N, K)`` for a batch.

    """
    check_run(dt, duration, noise_std)
    batch = size_of(process)
    size = batch or 1
    steps = int(np.floor(duration / dt + 1e-9)) + 1
    r = np.broadcast_to(np.asarray(setpoint, dtype=float), (size,)).copy()
    rng = np.random.default_rng(seed)
    law = MrftLaw(params, size, dt)
    y_rec = np.empty((steps, size))
    u_rec = np.empty((steps, size))
    e_rec = np.empty((steps, size))
    if isinstance(process, LateralCascade):
        inner = _DelayedBank(zoh_discretise(process.inner, dt), size)
        outer = _DelayedBank(zoh_discretise(process.outer, dt), size)
        kp, ki, kd = process.inner_gains.kp, process.inner_gains.ki, process.inner_gains.kd
        integral = np.zeros(size)
        for k in range(steps):
            y = outer.output
            e = r - (y + noise_std * rng.standard_normal(size) if noise_std else y)
            u = law.step(e)
            theta = inner.output
            inner_error = u - theta
            command = kp * inner_error + ki * integral - kd * inner.rate
            integral = integral + dt * inner_error
            outer.advance(theta)
            inner.advance(command)
            y_rec[k], u_rec[k], e_rec[k] = y, u, e
    else:
        bank = _DelayedBank(zoh_discretise(process, dt), size)
        for k in range(steps):
            y = bank.output
            e = r - (y + noise_std * rng.standard_normal(size) if noise_std else y)
            u = law.step(e)
            bank.advance(u)
            y_rec[k], u_rec[k], e_rec[k] = y, u, e
    t = np.arange(steps, dtype=float) * dt

    def shaped(rec: Array) -> Array:
        return rec[:, 0].copy() if batch is None else np.ascontiguousarray(rec.T)

    return MrftResponse(t, shaped(y_rec), shaped(u_rec), shaped(e_rec), params, dt)
