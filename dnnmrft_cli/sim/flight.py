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
from dnnmrft_cli.loops import LOOPS, loop_named
from dnnmrft_cli.mrft.law import MrftLaw, MrftParameters
from dnnmrft_cli.plant.controller import PidGains
from dnnmrft_cli.progress import Steps, stage
from dnnmrft_cli.serialise import Result
from dnnmrft_cli.sim import kernel, layout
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
    "flight_bytes",
    "fly",
    "wind_tables",
]

#: Override codes of the kernel's MRFT switch (``loops.Loop.override_code``).
OVERRIDE_CODES = {loop.name: loop.override_code for loop in LOOPS}
#: Loops whose controller the kernel steps at the inner-loop rate.
STEPPED_AT_INNER_RATE = frozenset(loop.name for loop in LOOPS if loop.at_inner_rate)
_T = TypeVar("_T")
#: The kernel runs a batch in chunks of flight time between checks for an interrupt: at
#: least CHUNK_S, and CHUNK_VEHICLE_S vehicle-seconds (about 0.5 s of wall time on two
#: cores; each chunk ends in a barrier of the parallel loop, so fewer is faster).
CHUNK_S = 0.5
CHUNK_VEHICLE_S = 5000.0
#: Interval of the gust table [s]: gust time constants are >= 0.5 s (L / V), far below 25 Hz.
WIND_DT = 0.02


@dataclass(frozen=True)
class FlightGains(Result):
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
        out = np.zeros(layout.NCTL)
        slots = (layout.C_X, layout.C_Y, layout.C_Z, layout.C_ROLL, layout.C_PITCH, layout.C_YAW)
        loops = (self.x, self.y, self.altitude, self.roll, self.pitch, self.yaw)
        for slot, g in zip(slots, loops, strict=True):
            out[slot + layout.KP], out[slot + layout.KI], out[slot + layout.KD] = g.kp, g.ki, g.kd
        return out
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
    table = rng.standard_normal(kernel.GAUSS_TABLE_SIZE)
    out: NDArray[np.float64] = kernel.gust_tables(mean, sigma, a, ramp, n, seeds, table)
    return out


@dataclass(frozen=True)
class MrftInjection:
    """An MRFT test of one loop between ``start_s`` and ``stop_s`` (flight time)."""

    loop: str
    params: MrftParameters
    start_s: float
    stop_s: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "loop", loop_named(self.loop).name)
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

    def __post_init__(self) -> None:
        object.__setattr__(self, "loop", loop_named(self.loop).name)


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
    p = np.zeros(layout.NPAR)
    p[layout.P_MASS] = v.mass_kg
    p[layout.P_MLAT] = v.lateral_mass_kg
    p[layout.P_JX : layout.P_JZ + 1] = v.inertia_kg_m2
    p[layout.P_FMAX] = v.max_rotor_thrust_n
    p[layout.P_ARM_R] = v.arm_roll_m
    p[layout.P_ARM_P] = v.arm_pitch_m
    p[layout.P_CTAU] = v.yaw_coefficient_m
    p[layout.P_TPROP] = v.motor_time_constant_s
    p[layout.P_TAU_MOT] = v.motor_delay_s
    p[layout.P_DX : layout.P_DZ + 1] = v.drag_n_s_m
    p[layout.P_LX : layout.P_LZ + 1] = v.rotational_drag_n_m_s
    p[layout.P_TAU_ATT] = v.attitude_delay_s
    p[layout.P_TAU_POS] = v.position_delay_s
    p[layout.P_N_ATT] = v.attitude_noise_rad
    p[layout.P_N_RATE] = v.rate_noise_rad_s
    p[layout.P_N_POS] = v.position_noise_m
    p[layout.P_N_VEL] = v.velocity_noise_m_s
    p[layout.P_G] = GRAVITY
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
    command = layout.COMMAND_COLUMN[code]
    written = -(-(k_start // inner_div) // log_every)  # log rows of the ticks before k_start
    window = max(1, round(0.5 / (dt * inner_div * log_every)))
    recent = log[:, max(written - window, 0) : written, command]
    trim = np.nanmean(recent, axis=1) if recent.shape[1] else np.zeros(len(codes))
    if not loop_named(test.loop).trimmed:
        trim = np.zeros(len(codes))
    law = MrftLaw(test.params, len(codes), dt * step)
    codes[:] = code
    for k in range(k_start, k_stop, step):
        values[:] = trim + law.step(store[:, layout.S_ERR])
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
        codes[:] = layout.OV_ADD + OVERRIDE_CODES[mrft.loop]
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


def _rings(vehicles: Sequence[Vehicle], dt: float, inner_div: int, pos_div: int) -> tuple[int, int]:
    """Lengths of the ring of past states (sensor delays) and of past rotor commands."""
    delay = max(max(v.attitude_delay_s, v.position_delay_s) for v in vehicles)
    motor = max(v.motor_delay_s for v in vehicles)
    return math.ceil(delay / dt + pos_div) + 4, math.ceil(motor / (dt * inner_div)) + 4


def flight_bytes(
    vehicles: Sequence[Vehicle], duration_s: float, *, log_every: int = 1, windy: bool = True
) -> int:
    """The memory :func:`fly` allocates for ``vehicles`` over ``duration_s`` [bytes].

    The log (every inner tick), the reference (every outer tick, and its samples), the
    rings of past states and commands, and the gust table.
    """
    first = vehicles[0]
    inner_div, outer_div, pos_div = first.divisions()
    dt = 1.0 / first.physics_hz
    nv = len(vehicles)
    n_ticks = math.ceil(duration_s * first.inner_hz) + 1
    n_outer = math.ceil(n_ticks / outer_div) + 1
    hist_len, ring = _rings(vehicles, dt, inner_div, pos_div)
    n_wind = math.ceil((duration_s + 1.0) / WIND_DT) + 2 if windy else 2
    floats = (
        nv * (-(-n_ticks // log_every)) * layout.NLOG
        + n_outer * (layout.NREF + 4 * 10)  # the reference and the trajectory's samples
        + nv * (hist_len * layout.NHIST + ring * 4)
        + nv * n_wind * 3
    )
    return 8 * floats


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
    steps: Steps | None = None,
    label: str = "flying",
) -> Flight:
    """Fly each vehicle with its gains through ``trajectory``; see the module docstring.

    ``payload`` (the vehicle after the change, e.g. from
    :meth:`Vehicle.from_identified`) takes over at flight time ``payload_at_s``. All
    vehicles of a batch must share the rates of the first. ``divergence_m``: a position
    error beyond it ends the flight as diverged. ``tilt_limit_deg`` (0 = none) bounds the
    commanded tilt (not in the seed's law; off by default).

    The kernel runs in chunks of flight time (:data:`CHUNK_S`, :data:`CHUNK_VEHICLE_S`),
    so that an interrupt (``KeyboardInterrupt``) stops a long flight within one chunk;
    after each chunk ``steps`` hears of the seconds of flight done under ``label``.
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
    n_outer = math.ceil(total_s / (dt * steps_per_outer) - 1e-9)
    k_end = n_outer * steps_per_outer
    t_outer = np.arange(n_outer + 1, dtype=np.float64) * (dt * steps_per_outer)
    r = trajectory.sample(t_outer - lead_s)
    ref = np.column_stack([r.p, r.v, r.a, r.yaw, np.cos(r.yaw), np.sin(r.yaw)]).astype(np.float64)

    gain_list = _broadcast(gains, nv, "gains")
    payload_list = _broadcast(payload, nv, "payload")
    wind_list = _broadcast(wind if wind is not None else Wind(), nv, "wind")

    params = np.zeros((nv, 2, layout.NPAR))
    switch_t = np.full(nv, np.inf)
    ctl = np.zeros((nv, layout.NCTL))
    for i, v in enumerate(vehicles):
        params[i, 0] = _param_vector(v)
        after = payload_list[i]
        params[i, 1] = _param_vector(v.with_payload(after) if after is not None else v)
        if after is not None and payload_at_s is not None:
            switch_t[i] = payload_at_s
        ctl[i] = gain_list[i].vector()
        ctl[i, layout.C_KB] = v.hover_command / GRAVITY_ESTIMATE  # k_b = u_T0 / a_g
        ctl[i, layout.C_AG] = GRAVITY_ESTIMATE
        ctl[i, layout.C_TILT] = math.radians(tilt_limit_deg)

    rng = np.random.default_rng(seed)
    wind_tab = wind_tables(wind_list, total_s + 1.0, rng, WIND_DT)
    n_fans = max(len(w.fans) for w in wind_list)
    fans = np.zeros((nv, n_fans, layout.NFAN))
    for i, w in enumerate(wind_list):
        for j, f in enumerate(w.fans):
            d = np.asarray(f.direction, dtype=float)
            fans[i, j, layout.F_CENTRE : layout.F_CENTRE + 3] = f.centre
            fans[i, j, layout.F_DIRECTION : layout.F_DIRECTION + 3] = d / np.linalg.norm(d)
            fans[i, j, layout.F_SPEED] = f.speed
            fans[i, j, layout.F_RADIUS] = f.radius_m

    # initial state: hover at the reference start, rotors at the hover command
    state = np.zeros((nv, layout.NSTATE))
    state[:, layout.X_PX : layout.X_PX + 3] = ref[0, layout.R_PX : layout.R_PX + 3]
    state[:, layout.X_QW] = 1.0
    hover = np.array([v.hover_command for v in vehicles])
    state[:, layout.X_ROTOR : layout.X_ROTOR + 4] = hover[:, None]
    flown = (*vehicles, *(p for p in payload_list if p is not None))
    hist_len, ring = _rings(flown, dt, inner_div, pos_div)
    hist = np.repeat(state[:, None, : layout.NHIST], hist_len, axis=1).copy()
    cmd_ring = np.repeat(hover[:, None, None], ring, axis=1).repeat(4, axis=2).copy()
    store = np.zeros((nv, layout.NSTORE))
    store[:, layout.S_RC : layout.S_RC + 9] = np.eye(3).ravel()
    store[:, layout.S_UT] = hover
    store[:, layout.S_UCMD] = hover
    store[:, layout.S_MEAS_AT] = -1.0
    store[:, layout.S_TS] = -1.0
    store[:, layout.S_FAIL_T] = np.nan
    store[:, layout.S_HOVER_C] = hover
    store[:, layout.S_RB : layout.S_RB + 9] = np.eye(3).ravel()
    seeds = rng.integers(1, 2**63 - 1, size=nv, dtype=np.int64).astype(np.uint64)
    table = rng.standard_normal(kernel.GAUSS_TABLE_SIZE)
    status = np.zeros(nv, dtype=np.int64)
    codes = np.zeros(nv, dtype=np.int64)
    values = np.zeros(nv)
    n_ticks = k_end // inner_div
    n_log = -(-n_ticks // log_every)  # rows at ticks 0, log_every, ... below n_ticks
    log = np.empty((nv, n_log, layout.NLOG))  # rows after a failure: NaN, below
    divisions = np.zeros(4, dtype=np.int64)
    divisions[layout.D_INNER], divisions[layout.D_OUTER] = inner_div, outer_div
    divisions[layout.D_POSITION], divisions[layout.D_LOG] = pos_div, log_every
    chunk_s = max(CHUNK_S, CHUNK_VEHICLE_S / nv)
    chunk = steps_per_outer * max(1, round(chunk_s / (dt * steps_per_outer)))

    flight_s = math.ceil(k_end * dt - 1e-9)
    stage(steps, label, 0, flight_s)

    def run(k0: int, k1: int) -> None:
        lo = k0
        while True:  # chunks end on outer ticks; k0 == k1 still measures at k1
            hi = min(k1, (lo // chunk + 1) * chunk)
            kernel.advance(
                lo, hi, dt, divisions, params, switch_t, ctl, ref, wind_tab, WIND_DT, fans,
                state, hist, cmd_ring, store, seeds, table, status, codes, values, log,
                divergence_m,
            )  # fmt: skip
            stage(steps, label, min(flight_s, math.floor(hi * dt + 1e-9)), flight_s)
            if hi >= k1:
                return
            lo = hi

    # no more threads than vehicles: an idle worker only spins (and, on a busy machine,
    # takes a core from the one that works)
    threads = numba.get_num_threads()
    numba.set_num_threads(max(1, min(nv, threads)))
    try:
        _drive(mrft, run, codes, values, store, log,
               (dt, inner_div, steps_per_outer, log_every, k_end))  # fmt: skip
    finally:
        numba.set_num_threads(threads)

    stage(steps, label, flight_s, flight_s)
    t = np.arange(n_log, dtype=np.float64) * (dt * inner_div * log_every)
    failed = np.flatnonzero(status != layout.ST_OK)
    if failed.size:  # rows the kernel never wrote
        written = np.floor(store[failed, layout.S_FAIL_T] / (dt * inner_div * log_every))
        for i, last in zip(failed.tolist(), written.astype(np.int64).tolist(), strict=True):
            log[i, last + 1 :] = np.nan
    columns = {name: log[:, :, i] for i, name in enumerate(layout.LOG_COLUMNS)}
    names = [layout.STATUS[int(s)] for s in status]
    return Flight(
        t=t,
        columns=columns,
        status=names,
        failure_time_s=store[:, layout.S_FAIL_T].copy(),
        saturation_s=store[:, layout.S_SAT] * dt,
        lead_s=lead_s,
        dt_log=dt * inner_div * log_every,
    )
