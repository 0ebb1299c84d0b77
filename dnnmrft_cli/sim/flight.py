"""Fly vehicles through a scenario: the Python side of the simulator.

:func:`fly` builds the arrays of :mod:`dnnmrft_cli.sim.kernel` for a batch of vehicles
(each with its own gains, payload change and wind), runs it, and, for an MRFT test,
closes the relay loop at the loop's rate with the package's MRFT law
(:class:`dnnmrft_cli.mrft.law.MrftLaw`), exactly as a flight controller would.

Timeline: the vehicle hovers at the trajectory's start for ``lead_s``, flies the
trajectory (``t = lead_s`` is the trajectory's time 0), then holds its end for
``tail_s``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TypeVar

import numba  # type: ignore[import-untyped]
import numpy as np
from numpy.typing import NDArray

from dnnmrft_cli.errors import SpecError
from dnnmrft_cli.loops import LOOPS
from dnnmrft_cli.mrft.law import MrftLaw, MrftParameters
from dnnmrft_cli.plant.controller import PidGains
from dnnmrft_cli.sim import kernel
from dnnmrft_cli.sim.trajectories import Trajectory
from dnnmrft_cli.sim.vehicle import GRAVITY, GRAVITY_ESTIMATE, Vehicle

__all__ = [
    "OVERRIDE_CODES",
    "STEPPED_AT_INNER_RATE",
    "Excitation",
    "Fan",
    "Flight",
    "FlightGains",
    "MrftInjection",
    "Wind",
    "fly",
    "wind_tables",
]

#: Override codes of the kernel's MRFT switch (``loops.Loop.override_code``).
OVERRIDE_CODES = {loop.name: loop.override_code for loop in LOOPS}
#: Loops whose controller the kernel steps at the inner-loop rate.
STEPPED_AT_INNER_RATE = frozenset(loop.name for loop in LOOPS if loop.at_inner_rate)
_T = TypeVar("_T")


@dataclass(frozen=True)
class FlightGains:
    """Gains of every loop of the flight controller.

    Outer x, y: commanded acceleration per metre; altitude: ``u_thrust`` per metre;
    inner roll, pitch, yaw: normalised torque per radian.
    """

    x: PidGains
    y: PidGains
    altitude: PidGains
    roll: PidGains
    pitch: PidGains
    yaw: PidGains

    def vector(self) -> NDArray[np.float64]:
        """The kernel's controller vector (without ``k_b``, ``a_g``)."""
        out = np.zeros(kernel.NCTL)
        for i, g in enumerate((self.x, self.y, self.altitude, self.roll, self.pitch, self.yaw)):
            out[3 * i : 3 * i + 3] = (g.kp, g.ki, g.kd)
        return out

    def to_dict(self) -> dict[str, dict[str, float]]:
        """Loop name to gains."""
        return {
            name: getattr(self, name).to_dict()
            for name in ("x", "y", "altitude", "roll", "pitch", "yaw")
        }


@dataclass(frozen=True)
class Fan:
    """A fan's jet: from ``centre`` along ``direction``, ``speed`` [m/s] on its axis.

    Gaussian profile of 1/e^2 half-width ``radius_m``, no decay along the axis.
    """

    centre: tuple[float, float, float]
    direction: tuple[float, float, float]
    speed: float
    radius_m: float = 0.5


@dataclass(frozen=True)
class Wind:
    """Wind of one flight: a mean plus Dryden-type gusts, plus fan jets.

    The gusts are the first-order (Dryden longitudinal) Markov process on each axis,
    standard deviation ``gust_intensity * |mean|`` and time constant
    ``gust_length_m / max(|mean|, 1 m/s)``, sampled every 20 ms. The mean and the gusts
    rise smoothly from 0 over the first ``ramp_s`` seconds (a vehicle that took off into
    the wind, not one hit by a wall of air at t = 0).
    """

    mean: tuple[float, float, float] = (0.0, 0.0, 0.0)
    gust_intensity: float = 0.0
    gust_length_m: float = 5.0
    fans: tuple[Fan, ...] = ()
    ramp_s: float = 1.5


def wind_tables(
    winds: Sequence[Wind], duration_s: float, rng: np.random.Generator, dt: float
) -> NDArray[np.float64]:
    """Wind velocity samples every ``dt`` over ``duration_s`` (fans excluded).

    Shape ``(len(winds), n, 3)``; all zeros and ``n = 2`` when every wind is calm.
    """
    mean = np.array([w.mean for w in winds], dtype=float)
    if not mean.any() and not any(w.gust_intensity for w in winds):
        return np.zeros((len(winds), 2, 3))  # calm: the kernel interpolates a constant
    n = math.ceil(duration_s / dt) + 2
    speed = np.linalg.norm(mean, axis=1)
    sigma = np.array([w.gust_intensity for w in winds]) * speed
    length = np.array([w.gust_length_m for w in winds], dtype=float)
    a = np.exp(-dt * np.maximum(speed, 1.0) / length)
    ramp = np.array([w.ramp_s for w in winds], dtype=float) / dt
    seeds = rng.integers(1, 2**63 - 1, size=len(winds), dtype=np.int64).astype(np.uint64)
    gauss = rng.standard_normal(kernel.GAUSS_TABLE_SIZE)
    out: NDArray[np.float64] = kernel.gust_tables(mean, sigma, a, ramp, n, seeds, gauss)
    return out


@dataclass(frozen=True)
class MrftInjection:
    """An MRFT test of one loop between ``start_s`` and ``stop_s`` (flight time)."""

    loop: str
    params: MrftParameters
    start_s: float
    stop_s: float

    def __post_init__(self) -> None:
        if self.loop not in OVERRIDE_CODES:
            msg = f"no MRFT for loop '{self.loop}' (loops: {', '.join(OVERRIDE_CODES)})"
            raise SpecError(msg)
        if not self.stop_s > self.start_s >= 0.0:
            msg = "the MRFT must start at t >= 0 and stop after it starts"
            raise SpecError(msg)


@dataclass(frozen=True)
class Excitation:
    """Sinusoids added to one loop's command from ``start_s`` on.

    Vehicle ``i`` gets ``amplitude[i] sin(omega[i] (t - start_s))`` (the linearisation
    check).
    """

    loop: str
    amplitude: tuple[float, ...]
    omega_rad_s: tuple[float, ...]
    start_s: float = 0.0


@dataclass(frozen=True)
class Flight:
    """The logged flights of a batch.

    Attributes
    ----------
    t : ndarray, shape (n,)
        Log times [s] (inner ticks, decimated by ``log_every``).
    columns : dict of str to ndarray, shape (vehicles, n)
        :data:`dnnmrft_cli.sim.kernel.LOG_COLUMNS` (NaN after a failure).
    status : list of str
        ``ok`` or why the flight ended (diverged, ground contact, tilt, non-finite).
    failure_time_s : ndarray, shape (vehicles,)
        When it ended (NaN if ok).
    saturation_s : ndarray, shape (vehicles,)
        Time with at least one rotor command clipped [s].
    lead_s : float
        Flight time of the trajectory's start.
    dt_log : float
        Log interval [s].

    """

    t: NDArray[np.float64]
    columns: dict[str, NDArray[np.float64]]
    status: list[str]
    failure_time_s: NDArray[np.float64]
    saturation_s: NDArray[np.float64]
    lead_s: float
    dt_log: float

    def column(self, name: str, vehicle: int = 0) -> NDArray[np.float64]:
        """One column of one vehicle."""
        out: NDArray[np.float64] = self.columns[name][vehicle]
        return out


def _param_vector(v: Vehicle) -> NDArray[np.float64]:
    p = np.zeros(kernel.NPAR)
    p[kernel.P_MASS] = v.mass_kg
    p[kernel.P_MLAT] = v.lateral_mass_kg
    p[kernel.P_JX : kernel.P_JZ + 1] = v.inertia_kg_m2
    p[kernel.P_FMAX] = v.max_rotor_thrust_n
    p[kernel.P_ARM_R] = v.arm_roll_m
    p[kernel.P_ARM_P] = v.arm_pitch_m
    p[kernel.P_CTAU] = v.yaw_coefficient_m
    p[kernel.P_TPROP] = v.motor_time_constant_s
    p[kernel.P_TAU_MOT] = v.motor_delay_s
    p[kernel.P_DX : kernel.P_DZ + 1] = v.drag_n_s_m
    p[kernel.P_LX : kernel.P_LZ + 1] = v.rotational_drag_n_m_s
    p[kernel.P_TAU_ATT] = v.attitude_delay_s
    p[kernel.P_TAU_POS] = v.position_delay_s
    p[kernel.P_N_ATT] = v.attitude_noise_rad
    p[kernel.P_N_RATE] = v.rate_noise_rad_s
    p[kernel.P_N_POS] = v.position_noise_m
    p[kernel.P_N_VEL] = v.velocity_noise_m_s
    p[kernel.P_G] = GRAVITY
    return p


def _broadcast(value: _T | Sequence[_T], n: int, what: str) -> list[_T]:
    if isinstance(value, Sequence) and not isinstance(value, str | tuple):
        items = list(value)
        if len(items) != n:
            msg = f"{what}: {len(items)} given for {n} vehicles"
            raise SpecError(msg)
        return items
    return [value] * n  # type: ignore[list-item]


def _start(test: MrftInjection) -> float:
    return test.start_s


def _run_mrft(
    test: MrftInjection,
    k_now: int,
    run: Callable[[int, int], None],
    codes: NDArray[np.int64],
    values: NDArray[np.float64],
    store: NDArray[np.float64],
    log: NDArray[np.float64],
    dims: tuple[float, int, int, int, int],
) -> int:
    """Fly to ``test.start_s``, run the relay loop to ``test.stop_s``; the step reached.

    The relay is centred on the loop's trim: the mean command over the last 0.5 s before
    the test (0 for torques at hover, the hover thrust for altitude), as a flight
    controller's trim estimate would hold it.
    """
    dt, inner_div, steps_per_outer, log_every, k_end = dims
    code = OVERRIDE_CODES[test.loop]
    step = inner_div if test.loop in STEPPED_AT_INNER_RATE else steps_per_outer
    k_start = max(round(test.start_s / (dt * step)) * step, k_now)
    k_stop = min(round(test.stop_s / (dt * step)) * step, k_end)
    if k_stop <= k_start:
        msg = f"the {test.loop} MRFT test ends before it starts (or after the flight)"
        raise SpecError(msg)
    codes[:] = -code  # measure the loop's error, no override yet
    run(k_now, k_start)
    command = {1: 15, 2: 16, 3: 17, 4: 14, 5: 18, 6: 19}[code]  # log columns
    written = -(-(k_start // inner_div) // log_every)  # log rows of the ticks before k_start
    window = max(1, round(0.5 / (dt * inner_div * log_every)))
    recent = log[:, max(written - window, 0) : written, command]
    trim = np.nanmean(recent, axis=1) if recent.shape[1] else np.zeros(len(codes))
    if test.loop != "altitude":
        trim = np.zeros(len(codes))
    law = MrftLaw(test.params, len(codes), dt * step)
    codes[:] = code
    for k in range(k_start, k_stop, step):
        values[:] = trim + law.step(store[:, kernel.S_ERR])
        run(k, k + step)
    codes[:] = 0
    values[:] = 0.0
    return k_stop


def _drive(
    mrft: MrftInjection | Sequence[MrftInjection] | Excitation | None,
    run: Callable[[int, int], None],
    codes: NDArray[np.int64],
    values: NDArray[np.float64],
    store: NDArray[np.float64],
    log: NDArray[np.float64],
    dims: tuple[float, int, int, int, int],
) -> None:
    """Run the whole flight: plain, with an excitation, or with MRFT tests."""
    dt, inner_div, steps_per_outer, _, k_end = dims
    if mrft is None:
        run(0, k_end)
        return
    if isinstance(mrft, Excitation):
        step = inner_div if mrft.loop in STEPPED_AT_INNER_RATE else steps_per_outer
        k_start = round(mrft.start_s / (dt * step)) * step
        run(0, k_start)
        codes[:] = 10 + OVERRIDE_CODES[mrft.loop]
        amplitude = np.asarray(mrft.amplitude, dtype=float)
        omega = np.asarray(mrft.omega_rad_s, dtype=float)
        for k in range(k_start, k_end, step):
            values[:] = amplitude * np.sin(omega * (k - k_start) * dt)
            run(k, k + step)
    else:
        tests = [mrft] if isinstance(mrft, MrftInjection) else sorted(mrft, key=_start)
        k = 0
        for test in tests:
            k = _run_mrft(test, k, run, codes, values, store, log, dims=dims)
        run(k, k_end)


def fly(  # noqa: C901, PLR0915 - one scenario, all its knobs by keyword
    vehicles: Sequence[Vehicle],
    gains: FlightGains | Sequence[FlightGains],
    trajectory: Trajectory,
    *,
    lead_s: float = 2.0,
    tail_s: float = 2.0,
    payload: Vehicle | Sequence[Vehicle | None] | None = None,
    payload_at_s: float | None = None,
    wind: Wind | Sequence[Wind] | None = None,
    mrft: MrftInjection | Sequence[MrftInjection] | Excitation | None = None,
    tilt_limit_deg: float = 0.0,
    seed: int = 0,
    log_every: int = 1,
    divergence_m: float = 3.0,
) -> Flight:
    """Fly each vehicle with its gains through ``trajectory``; see the module docstring.

    ``payload`` (the vehicle after the change, e.g. from
    :meth:`Vehicle.from_identified`) takes over at flight time ``payload_at_s``. All
    vehicles of a batch must share the rates of the first. ``divergence_m``: a position
    error beyond it ends the flight as diverged. ``tilt_limit_deg`` (0 = none) bounds the
    commanded tilt (not in the seed's law; off by default).
    """
    nv = len(vehicles)
    if nv == 0:
        msg = "no vehicle to fly"
        raise SpecError(msg)
    first = vehicles[0]
    inner_div, outer_div, pos_div = first.divisions()
    for v in vehicles[1:]:
        if v.divisions() != (inner_div, outer_div, pos_div) or v.physics_hz != first.physics_hz:
            msg = "all vehicles of a batch must run at the same rates"
            raise SpecError(msg)
    dt = 1.0 / first.physics_hz
    total_s = lead_s + trajectory.duration_s + tail_s
    steps_per_outer = inner_div * outer_div
    n_outer = math.ceil(total_s / (dt * steps_per_outer))
    k_end = n_outer * steps_per_outer
    t_outer = np.arange(n_outer + 1, dtype=np.float64) * (dt * steps_per_outer)
    r = trajectory.sample(t_outer - lead_s)
    ref = np.column_stack([r.p, r.v, r.a, r.yaw, np.cos(r.yaw), np.sin(r.yaw)]).astype(np.float64)

    gain_list = _broadcast(gains, nv, "gains")
    payload_list = _broadcast(payload, nv, "payload")
    wind_list = _broadcast(wind if wind is not None else Wind(), nv, "wind")

    params = np.zeros((nv, 2, kernel.NPAR))
    switch_t = np.full(nv, np.inf)
    ctl = np.zeros((nv, kernel.NCTL))
    for i, v in enumerate(vehicles):
        params[i, 0] = _param_vector(v)
        after = payload_list[i]
        params[i, 1] = _param_vector(v.with_payload(after) if after is not None else v)
        if after is not None and payload_at_s is not None:
            switch_t[i] = payload_at_s
        ctl[i] = gain_list[i].vector()
        ctl[i, kernel.C_KB] = v.hover_command / GRAVITY_ESTIMATE  # k_b = u_T0 / a_g
        ctl[i, kernel.C_AG] = GRAVITY_ESTIMATE
        ctl[i, kernel.C_TILT] = math.radians(tilt_limit_deg)

    rng = np.random.default_rng(seed)
    wind_dt = 0.02  # gust time constants are >= 0.5 s (L / V), far below 25 Hz
    wind_tab = wind_tables(wind_list, total_s + 1.0, rng, wind_dt)
    n_fans = max(len(w.fans) for w in wind_list)
    fans = np.zeros((nv, n_fans, 8))
    for i, w in enumerate(wind_list):
        for j, f in enumerate(w.fans):
            d = np.asarray(f.direction, dtype=float)
            fans[i, j] = (*f.centre, *(d / np.linalg.norm(d)), f.speed, f.radius_m)

    # initial state: hover at the reference start, rotors at the hover command
    state = np.zeros((nv, kernel.NSTATE))
    state[:, 0:3] = ref[0, 0:3]
    state[:, 6] = 1.0
    hover = np.array([v.hover_command for v in vehicles])
    state[:, 13:17] = hover[:, None]
    hist_len = math.ceil(max(
        max(v.attitude_delay_s, v.position_delay_s) for v in (*vehicles, *(
            p for p in payload_list if p is not None))
    ) / dt + pos_div) + 4
    hist = np.repeat(state[:, None, : kernel.NHIST], hist_len, axis=1).copy()
    max_motor_delay = max(
        v.motor_delay_s for v in (*vehicles, *(p for p in payload_list if p is not None))
    )
    ring = math.ceil(max_motor_delay / (dt * inner_div)) + 4
    cmd_ring = np.repeat(hover[:, None, None], ring, axis=1).repeat(4, axis=2).copy()
    store = np.zeros((nv, kernel.NSTORE))
    store[:, kernel.S_RC : kernel.S_RC + 9] = np.eye(3).ravel()
    store[:, kernel.S_UT] = hover
    store[:, kernel.S_UCMD] = hover
    store[:, kernel.S_MEAS_AT] = -1.0
    store[:, kernel.S_TS] = -1.0
    store[:, kernel.S_FAIL_T] = np.nan
    store[:, kernel.S_HOVER_C] = hover
    store[:, kernel.S_RB : kernel.S_RB + 9] = np.eye(3).ravel()
    seeds = rng.integers(1, 2**63 - 1, size=nv, dtype=np.int64).astype(np.uint64)
    gauss = rng.standard_normal(kernel.GAUSS_TABLE_SIZE)
    status = np.zeros(nv, dtype=np.int64)
    codes = np.zeros(nv, dtype=np.int64)
    values = np.zeros(nv)
    n_ticks = k_end // inner_div
    n_log = -(-n_ticks // log_every)  # rows at ticks 0, log_every, ... below n_ticks
    log = np.empty((nv, n_log, kernel.NLOG))  # rows after a failure: NaN, below
    divisions = np.array([inner_div, outer_div, pos_div, log_every], dtype=np.int64)

    def run(k0: int, k1: int) -> None:
        kernel.advance(
            k0, k1, dt, divisions, params, switch_t, ctl, ref, wind_tab, wind_dt, fans,
            state, hist, cmd_ring, store, seeds, gauss, status, codes, values, log, divergence_m,
        )  # fmt: skip

    # no more threads than vehicles: an idle worker only spins (and, on a busy machine,
    # takes a core from the one that works)
    threads = numba.get_num_threads()
    numba.set_num_threads(max(1, min(nv, threads)))
    try:
        _drive(mrft, run, codes, values, store, log,
               (dt, inner_div, steps_per_outer, log_every, k_end))  # fmt: skip
    finally:
        numba.set_num_threads(threads)

    t = np.arange(n_log, dtype=np.float64) * (dt * inner_div * log_every)
    failed = np.flatnonzero(status != 0)
    if failed.size:  # rows the kernel never wrote
        written = np.floor(store[failed, kernel.S_FAIL_T] / (dt * inner_div * log_every))
        for i, last in zip(failed.tolist(), written.astype(np.int64).tolist(), strict=True):
            log[i, last + 1 :] = np.nan
    columns = {name: log[:, :, i] for i, name in enumerate(kernel.LOG_COLUMNS)}
    names = [kernel.STATUS[int(s)] for s in status]
    return Flight(
        t=t,
        columns=columns,
        status=names,
        failure_time_s=store[:, kernel.S_FAIL_T].copy(),
        saturation_s=store[:, kernel.S_SAT] * dt,
        lead_s=lead_s,
        dt_log=dt * inner_div * log_every,
    )
