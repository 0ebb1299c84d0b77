"""Time-domain simulation of the linear loops as a digital controller runs them.

The plant is discretised exactly (ZOH, fractional delays included); the controller runs
at the same step with ``u = kp e + ki sum(e) dt - kd dy/dt``, where ``dy/dt`` is the
measured rate (the second state of the plant realisation). A cascade feeds the outer
controller's output to the inner loop as its reference and the inner output (the tilt)
to the lateral process. The disturbance enters at the input of the outermost process
(a force, expressed in that process's input units).

The whole loop is one linear time-invariant system ``X[k+1] = A X[k] + B_r r[k] +
B_d d[k]``; this is the independent time-domain check of the frequency-domain ISE and
the baseline the tuning benchmark compares against.

:func:`digital_loop` is the loop as its digital controllers fly it
(:class:`~dnnmrft_cli.plant.digital.DigitalController`): each controller at its own rate
with its derivative form (measured rate or backward difference), filter and integral
(``I[k+1] = I[k] + ki T e[k]``); a cascade is multirate (the inner PID at ``T_i``, the
outer at ``T_o = N T_i`` holding its command), its tilt and lateral motion one continuous
plant stepped exactly at ``T_i``, the lateral delay a delay of the measurement. It is
built state by state, step by step (the ``N`` inner steps composed), independently of
the frequency-domain paths of :mod:`dnnmrft_cli.plant.sampled_cascade`, which its tests
check against it. :func:`sampled_loop` is unchanged: one step ``dt`` for every loop.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from dnnmrft_cli.errors import ResourceLimitError, SpecError
from dnnmrft_cli.plant.controller import PidGains
from dnnmrft_cli.plant.digital import DigitalController
from dnnmrft_cli.plant.discretisation import expm_batch, zoh_discretise
from dnnmrft_cli.plant.models import InnerProcess, LateralProcess

__all__ = ["SampledLoop", "digital_loop", "sampled_loop"]


@dataclass(frozen=True)
class SampledLoop:
    """Closed loop in discrete time: ``X+ = A X + b_r r + b_d d``; ``y = c_y X``.

    ``y`` is the controlled output (the tracking error is ``r - y``); ``dt`` in seconds.
    Without an integral term the error-integral state does not feed back, and its
    eigenvalue is 0, so :meth:`spectral_radius` is the loop's own.
    """

    dt: float
    a: NDArray[np.float64]
    b_r: NDArray[np.float64]
    b_d: NDArray[np.float64]
    c_y: NDArray[np.float64]

    def simulate(
        self, reference: NDArray[np.float64], disturbance: NDArray[np.float64] | None = None
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Responses to sampled inputs: ``(t [s], y)`` with ``y[k]`` at ``t = k dt``."""
        r = np.asarray(reference, dtype=float)
        d = np.zeros_like(r) if disturbance is None else np.asarray(disturbance, dtype=float)
        x = np.zeros(self.a.shape[0])
        y = np.empty(r.size)
        a, b_r, b_d, c_y = self.a, self.b_r, self.b_d, self.c_y
        for k in range(r.size):
            y[k] = c_y @ x
            x = a @ x + b_r * r[k] + b_d * d[k]
        return np.asarray(np.arange(r.size) * self.dt, dtype=float), y

    def spectral_radius(self) -> float:
        """Largest eigenvalue magnitude (< 1 for a stable loop)."""
        return float(np.max(np.abs(np.linalg.eigvals(self.a))))


def _delayed(
    process: InnerProcess | LateralProcess, dt: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    return zoh_discretise(process, dt).augmented(0)


def sampled_loop(
    process: InnerProcess | LateralProcess,
    gains: PidGains,
    dt: float,
    inner: InnerProcess | None = None,
    inner_gains: PidGains | None = None,
) -> SampledLoop:
    """Discrete closed loop of ``process`` under ``gains``.

    With ``inner`` and ``inner_gains`` the loop is the lateral cascade: ``process`` is the
    lateral process and its input is the output of the inner loop closed with its PD.
    """
    a_o, b_o = _delayed(process, dt)
    size_o = a_o.shape[0]
    if inner is None:
        size = size_o + 1
        a = np.zeros((size, size))
        a[:size_o, :size_o] = a_o
        z = size_o  # integrator of the error
        # u = kp (r - y) + ki z - kd y'
        u_x = np.zeros(size)
        u_x[0] -= gains.kp
        u_x[1] -= gains.kd
        u_x[z] += gains.ki
        a += np.outer(np.pad(b_o, (0, 1)), u_x)
        b_r = np.pad(b_o, (0, 1)) * gains.kp
        a[z, 0] = -dt
        a[z, z] = 1.0 if gains.ki != 0 else 0.0
        b_r[z] = dt
        b_d = np.pad(b_o, (0, 1))
        c_y = np.zeros(size)
        c_y[0] = 1.0
        return SampledLoop(dt, a, b_r, b_d, c_y)
    if inner_gains is None:
        msg = "a cascade needs the inner loop's gains"
        raise SpecError(msg)
    a_i, b_i = _delayed(inner, dt)
    size_i = a_i.shape[0]
    size = size_i + size_o + 1
    oi, oo, z = 0, size_i, size_i + size_o
    a = np.zeros((size, size))
    a[oi:oo, oi:oo] = a_i
    a[oo:z, oo:z] = a_o
    # Lateral process input: inner output (tilt), sampled, plus the disturbance.
    a[oo:z, oi] += b_o
    # Outer PID output is the inner reference: r_in = kp_o (r - y) + ki_o z - kd_o y'.
    r_in_x = np.zeros(size)
    r_in_x[oo] -= gains.kp
    r_in_x[oo + 1] -= gains.kd
    r_in_x[z] += gains.ki
    # Inner PD: u = kp_i (r_in - theta) - kd_i theta'.
    u_x = inner_gains.kp * r_in_x
    u_x[oi] -= inner_gains.kp
    u_x[oi + 1] -= inner_gains.kd
    b_in = np.zeros(size)
    b_in[oi:oo] = b_i
    a += np.outer(b_in, u_x)
    b_r = b_in * inner_gains.kp * gains.kp
    a[z, oo] = -dt
    a[z, z] = 1.0 if gains.ki != 0 else 0.0
    b_r[z] = dt
    b_d = np.zeros(size)
    b_d[oo:z] = b_o
    c_y = np.zeros(size)
    c_y[oo] = 1.0
    return SampledLoop(dt, a, b_r, b_d, c_y)


# -- the loop as its digital controllers fly it ----------------------------------------


class _Rows:
    """Linear functionals over ``(X, r, d)``: one row per quantity, states allotted in turn."""

    def __init__(self) -> None:
        self.size = 0

    def take(self, count: int) -> int:
        start = self.size
        self.size += count
        return start


def _unit(width: int, index: int) -> NDArray[np.float64]:
    row = np.zeros(width)
    row[index] = 1.0
    return row


def _flow(
    a: NDArray[np.float64], inputs: NDArray[np.float64], times: list[float]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``e^{A t}`` and ``int_0^t e^{A s} ds [inputs]`` (``inputs`` n x m) for each ``t``."""
    n, m = inputs.shape
    big = np.zeros((len(times), n + m, n + m))
    big[:, :n, :n] = a
    big[:, :n, n:] = inputs
    e = expm_batch(big * np.asarray(times, dtype=float)[:, None, None])
    return e[:, :n, :n], e[:, :n, n:]


@dataclass(frozen=True)
class _Pid:
    """One digital PID's states (integral, previous output, filtered derivative)."""

    gains: PidGains
    controller: DigitalController
    integral: int | None
    previous: int | None
    filtered: int | None

    @classmethod
    def allot(cls, rows: _Rows, gains: PidGains, controller: DigitalController) -> _Pid:
        integral = rows.take(1) if gains.ki != 0.0 else None
        previous = rows.take(1) if controller.derivative == "difference" else None
        filtered = rows.take(1) if controller.derivative_filter_hz is not None else None
        return cls(gains, controller, integral, previous, filtered)

    def law(
        self,
        width: int,
        error: NDArray[np.float64],
        output: NDArray[np.float64],
        rate: NDArray[np.float64],
    ) -> tuple[NDArray[np.float64], dict[int, NDArray[np.float64]]]:
        """``u = kp e + I - kd D_f`` as a row, and the rows of the controller's next states."""
        period = self.controller.period_s
        if self.previous is None:
            derivative = rate
        else:
            derivative = (output - _unit(width, self.previous)) / period
        updates: dict[int, NDArray[np.float64]] = {}
        if self.filtered is not None:
            hz = float(self.controller.derivative_filter_hz or 0.0)
            a = math.exp(-2.0 * math.pi * hz * period)
            derivative = a * _unit(width, self.filtered) + (1.0 - a) * derivative
            updates[self.filtered] = derivative
        if self.previous is not None:
            updates[self.previous] = output
        u = self.gains.kp * error - self.gains.kd * derivative
        if self.integral is not None:
            u = u + _unit(width, self.integral)
            updates[self.integral] = _unit(width, self.integral) + self.gains.ki * period * error
        return u, updates


@dataclass(frozen=True)
class _Plant:
    """A continuous plant behind a held, delayed input, stepped exactly over ``T``.

    ``x' = A x + B u(t - tau) + B_d d``: over a step the delayed input is ``u[j-d-1]`` for
    the first ``eps`` and ``u[j-d]`` after (``tau = d T + eps``); the disturbance is not
    delayed. Rows of the state at ``j T + offset`` are built by flowing the two pieces.
    """

    a: NDArray[np.float64]
    b: NDArray[np.float64]
    b_d: NDArray[np.float64]
    period: float
    delay_steps: int
    eps: float
    states: int
    queue: int

    @classmethod
    def allot(
        cls,
        rows: _Rows,
        a: NDArray[np.float64],
        b: NDArray[np.float64],
        b_d: NDArray[np.float64],
        period: float,
        tau: float,
    ) -> _Plant:
        steps = math.floor(tau / period + 1e-9)
        eps = min(max(tau - steps * period, 0.0), period)
        states = rows.take(a.shape[0])
        queue = rows.take(steps + 1)  # u[j-1], ..., u[j-d-1]
        return cls(a, b, b_d, period, steps, eps, states, queue)

    def at(self, width: int, u: NDArray[np.float64], offset: float) -> list[NDArray[np.float64]]:
        """Rows of the plant's state at ``j T + offset`` (``0 <= offset <= T``)."""
        n = self.a.shape[0]
        x = np.zeros((n, width))
        x[:, self.states : self.states + n] = np.eye(n)
        older = _unit(width, self.queue + self.delay_steps)
        newer = u if self.delay_steps == 0 else _unit(width, self.queue + self.delay_steps - 1)
        inputs = np.stack([self.b, self.b_d], axis=1)
        first = min(offset, self.eps)
        phi, gam = _flow(self.a, inputs, [first, max(offset - first, 0.0)])
        x = phi[0] @ x + np.outer(gam[0][:, 0], older) + np.outer(gam[0][:, 1], _unit(width, -1))
        if offset > first:
            x = phi[1] @ x + np.outer(gam[1][:, 0], newer)
            x = x + np.outer(gam[1][:, 1], _unit(width, -1))
        return list(x)

    def step(self, width: int, u: NDArray[np.float64]) -> dict[int, NDArray[np.float64]]:
        """Rows of the next plant state and input queue (``u``, the input, enters it)."""
        updates = dict(enumerate(self.at(width, u, self.period), start=self.states))
        updates[self.queue] = u
        for i in range(1, self.delay_steps + 1):
            updates[self.queue + i] = _unit(width, self.queue + i - 1)
        return updates


def _map(updates: dict[int, NDArray[np.float64]], width: int) -> NDArray[np.float64]:
    """The square map of ``(X, r, d)``: the updated rows, the others kept."""
    m = np.eye(width)
    for index, row in updates.items():
        m[index] = row
    return m


def digital_loop(
    process: InnerProcess | LateralProcess,
    gains: PidGains,
    controller: DigitalController,
    inner: InnerProcess | None = None,
    inner_gains: PidGains | None = None,
    inner_controller: DigitalController | None = None,
) -> SampledLoop:
    """The loop as its digital controllers fly it, one sample of ``controller`` a step.

    One loop: ``process`` behind a zero-order hold at ``controller``'s period with its
    fractional delay, under the law of :mod:`dnnmrft_cli.plant.digital` (the derivative
    measured, the process's second state, or a backward difference; the optional filter;
    ``I[k+1] = I[k] + ki T e[k]``). The disturbance adds to the process input.

    A cascade (``inner``, ``inner_gains``, ``inner_controller``): the inner PID runs at
    ``T_i`` on the tilt and its rate, the outer at ``T_o = N T_i`` (``N`` an integer; else
    :class:`SpecError`) holding its command, the inner reference, for ``N`` inner steps.
    The tilt drives ``process`` continuously (the attitude and lateral dynamics are one
    continuous plant stepped exactly at ``T_i``), and the lateral delay is a delay of the
    measured position and velocity (``y(k T_o - tau)``, an exact intersample output of
    the plant). The disturbance adds to the lateral input, held over ``T_o``. ``y`` is the
    measured position at the outer samples; the result steps at ``T_o``.
    """
    if not controller.sampled:
        msg = "digital_loop needs a controller with a rate"
        raise SpecError(msg)
    if inner is None:
        return _single_digital(process, gains, controller)
    if inner_gains is None or inner_controller is None or not inner_controller.sampled:
        msg = "a digital cascade needs the inner loop's gains and a sampled inner controller"
        raise SpecError(msg)
    ratio = controller.period_s / inner_controller.period_s
    whole = round(ratio)
    if whole < 1 or abs(ratio - whole) > 1e-9 * ratio:
        msg = f"the outer period must be a whole number of inner periods, got {ratio:.6g}"
        raise SpecError(msg)
    if whole > 1000:
        msg = "the inner controller runs more than 1000 times faster than the outer one"
        raise ResourceLimitError(msg)
    return _cascade_digital(process, gains, controller, inner, inner_gains, inner_controller)


def _single_digital(
    process: InnerProcess | LateralProcess, gains: PidGains, controller: DigitalController
) -> SampledLoop:
    a, b, _ = process.state_space()
    rows = _Rows()
    plant = _Plant.allot(
        rows, a[0], b[0], np.zeros_like(b[0]), controller.period_s, float(process.tau)
    )
    pid = _Pid.allot(rows, gains, controller)
    size = rows.size
    width = size + 2
    output, rate = _unit(width, plant.states), _unit(width, plant.states + 1)
    u, updates = pid.law(width, _unit(width, size) - output, output, rate)
    updates.update(plant.step(width, u + _unit(width, size + 1)))
    m = _map(updates, width)
    return SampledLoop(
        controller.period_s, m[:size, :size], m[:size, size], m[:size, size + 1], output[:size]
    )


def _cascade_digital(
    process: InnerProcess | LateralProcess,
    gains: PidGains,
    controller: DigitalController,
    inner: InnerProcess,
    inner_gains: PidGains,
    inner_controller: DigitalController,
) -> SampledLoop:
    a_in, b_in, _ = inner.state_space()
    a_lat, b_lat, _ = process.state_space()
    n_in, n_lat = a_in.shape[1], a_lat.shape[1]
    a = np.zeros((n_in + n_lat, n_in + n_lat))
    a[:n_in, :n_in] = a_in[0]
    a[n_in:, n_in:] = a_lat[0]
    a[n_in:, 0] = b_lat[0]
    b = np.concatenate([b_in[0], np.zeros(n_lat)])
    b_d = np.concatenate([np.zeros(n_in), b_lat[0]])
    step = inner_controller.period_s
    ratio = round(controller.period_s / step)
    rows = _Rows()
    plant = _Plant.allot(rows, a, b, b_d, step, float(inner.tau))
    inner_pid = _Pid.allot(rows, inner_gains, inner_controller)
    held = rows.take(1)  # the outer command, the inner reference
    tau = float(process.tau)
    back = math.ceil(tau / step - 1e-9)
    offset = max((back - tau / step) * step, 0.0)
    measured = rows.take(2 * back)  # (y, y') at j' T + offset for j' = j-1, ..., j-back
    outer_pid = _Pid.allot(rows, gains, controller)
    size = rows.size
    width = size + 2
    pos, vel = plant.states + n_in, plant.states + n_in + 1

    # The inner step: the inner PID on the tilt, the plant, the measurement queue.
    theta, rate = _unit(width, plant.states), _unit(width, plant.states + 1)
    u, updates = inner_pid.law(width, _unit(width, held) - theta, theta, rate)
    updates.update(plant.step(width, u))
    if back:
        now = plant.at(width, u, offset)
        updates[measured] = now[n_in]
        updates[measured + 1] = now[n_in + 1]
        for i in range(1, back):
            updates[measured + 2 * i] = _unit(width, measured + 2 * i - 2)
            updates[measured + 2 * i + 1] = _unit(width, measured + 2 * i - 1)
    inner_step = _map(updates, width)

    # The outer sample: the measured position and velocity, the outer PID, the command.
    if back:
        y_row = _unit(width, measured + 2 * back - 2)
        v_row = _unit(width, measured + 2 * back - 1)
    else:
        y_row, v_row = _unit(width, pos), _unit(width, vel)
    command, updates = outer_pid.law(width, _unit(width, size) - y_row, y_row, v_row)
    updates[held] = command
    outer_step = _map(updates, width)
    m = np.linalg.matrix_power(inner_step, ratio) @ outer_step
    return SampledLoop(
        controller.period_s, m[:size, :size], m[:size, size], m[:size, size + 1], y_row[:size]
    )
