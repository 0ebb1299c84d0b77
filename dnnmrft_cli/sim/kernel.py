"""The compiled core of the simulator: one function that moves a batch of vehicles.

:func:`advance` moves every vehicle of a batch from physics step ``k0`` to ``k1`` (numba,
parallel over vehicles). Everything a vehicle carries between calls lives in arrays
(slots named in :mod:`dnnmrft_cli.sim.layout`), so a caller can stop at any controller
tick, read the measured error and choose a relay output for the next tick (the MRFT
switches S1/S2 of seed Fig. controller_struct) with the package's own MRFT law, and can
run a long flight in chunks (checking for an interrupt between them).

Per physics step (``dt``): the rotor commands issued at the inner ticks reach the
rotors after ``motor_delay_s`` (a ring of past commands, exact sub-step switching
times), each rotor's FOPTD (Eq. actdyn) is integrated exactly, and the rigid body
(:mod:`~dnnmrft_cli.sim.dynamics`) by the second-order Adams-Bashforth method (Heun's on
the first step). The sensors are :mod:`~dnnmrft_cli.sim.sensors`, the controller and the
MRFT switch :mod:`~dnnmrft_cli.sim.control`.
"""

from __future__ import annotations

import math
import sys

import numpy as np
from numba import njit, prange  # type: ignore[import-untyped]

from dnnmrft_cli.sim import control, dynamics, layout, noise, rotation, sensors
from dnnmrft_cli.sim import jit as _jit
from dnnmrft_cli.sim.control import inner, outer
from dnnmrft_cli.sim.dynamics import air_velocity, derivative, rotor
from dnnmrft_cli.sim.gusts import gust_tables
from dnnmrft_cli.sim.layout import (
    D_INNER,
    D_LOG,
    D_OUTER,
    D_POSITION,
    L_ACC,
    L_ATT,
    L_ATT_REF,
    L_MRFT,
    L_POS,
    L_POS_REF,
    L_SATURATED,
    L_T,
    L_TRUE_ATT,
    L_TRUE_POS,
    L_TRUE_VEL,
    L_UCMD,
    L_YAW_REF_TRAJ,
    LOG_COLUMNS,
    NBODY,
    NCTL,
    NHIST,
    NLOG,
    NPAR,
    NSTATE,
    NSTORE,
    OV_ADD,
    P_TAU_MOT,
    P_TPROP,
    R_PX,
    R_PY,
    R_PZ,
    R_YAW,
    S_ACC,
    S_FAIL_T,
    S_HOVER_C,
    S_MEAS_AT,
    S_PEST,
    S_RB,
    S_RC,
    S_SAT,
    S_SATLOG,
    S_UCMD,
    ST_DIVERGED,
    ST_GROUND,
    ST_NONFINITE,
    ST_OK,
    ST_TILT,
    STATUS,
    X_HAVE_PREV,
    X_PREV,
    X_PX,
    X_PY,
    X_PZ,
    X_QW,
    X_QX,
    X_QY,
    X_QZ,
    X_ROTOR,
    X_VX,
)
from dnnmrft_cli.sim.noise import GAUSS_TABLE_SIZE
from dnnmrft_cli.sim.rotation import euler, matrix_at
from dnnmrft_cli.sim.sensors import measure

__all__ = [
    "GAUSS_TABLE_SIZE",
    "LOG_COLUMNS",
    "NCTL",
    "NHIST",
    "NLOG",
    "NPAR",
    "NSTATE",
    "NSTORE",
    "STATUS",
    "advance",
    "gust_tables",
]

_COS_80 = math.cos(math.radians(80.0))
_HUGE = 1e300

# Contraction, reassociation and fast functions, no "no-NaN" assumption. Under these
# flags LLVM folds ``math.isfinite`` to True, so the failure check tests with ordered
# comparisons, which are false for NaN (``tests/sim/test_flight.py`` checks it).
_FASTMATH = {"nsz", "arcp", "contract", "afn", "reassoc"}


@njit(cache=_jit.CACHED, parallel=True, fastmath=_FASTMATH, error_model="numpy")
def advance(  # noqa: C901, PLR0912, PLR0915 - the whole loop, kept in one compiled unit
    k0: int,
    k1: int,
    dt: float,
    divisions: np.ndarray,
    params: np.ndarray,
    switch_t: np.ndarray,
    ctl: np.ndarray,
    ref: np.ndarray,
    wind: np.ndarray,
    wind_dt: float,
    fans: np.ndarray,
    state: np.ndarray,
    hist: np.ndarray,
    cmd_ring: np.ndarray,
    store: np.ndarray,
    rng: np.ndarray,
    table: np.ndarray,
    status: np.ndarray,
    override_code: np.ndarray,
    override_value: np.ndarray,
    log: np.ndarray,
    div_dist: float,
) -> None:
    """Advance every vehicle from physics step ``k0`` to ``k1`` (see the module docstring).

    ``divisions`` (``D_*`` slots) = physics steps per inner tick, inner ticks per outer
    tick, physics steps per position sample, inner ticks per log row. ``ref`` holds one
    row per outer tick (``R_*`` slots). At ``k1`` (a tick) the sensors are read and the
    overridden channel's error stored, so the caller can choose the next override value
    before the controller runs there. A negative override code only selects the channel
    whose error is measured.
    """
    inner_div, outer_div = divisions[D_INNER], divisions[D_OUTER]
    pos_div, log_every = divisions[D_POSITION], divisions[D_LOG]
    t_inner = inner_div * dt
    inv_inner = 1.0 / t_inner
    t_outer = outer_div * t_inner
    n_ref = ref.shape[0]
    ring = cmd_ring.shape[1]
    for v in prange(state.shape[0]):
        if status[v] != ST_OK:
            continue
        x = state[v]
        d1 = np.empty(NSTATE)
        d2 = np.empty(NSTATE)
        xp = np.empty(NSTATE)
        past = np.empty(NHIST)
        cmd = np.empty(4)
        f_start = np.empty(4)
        par = np.empty(NPAR)
        loaded = -1
        code = max(override_code[v], 0)  # < 0: measure that channel's error only
        mcode = abs(override_code[v])
        value = override_value[v]
        wx, wy, wz = air_velocity(v, k0 * dt, x[X_PX], x[X_PY], x[X_PZ], wind, wind_dt, fans)
        for k in range(k0, k1 + 1):
            t = k * dt
            phase = 1 if t >= switch_t[v] else 0
            if phase != loaded:  # a private copy: no shared array views in the loop
                for c in range(NPAR):
                    par[c] = params[v, phase, c]
                loaded = phase
            on_tick = k % inner_div == 0
            if k == k1 and not on_tick:
                break
            if on_tick:
                tick = k // inner_div
                ref_row = ref[min((tick // outer_div), n_ref - 1)]
                # the wind is sampled at the inner rate and held for its physics steps
                wx, wy, wz = air_velocity(v, t, x[X_PX], x[X_PY], x[X_PZ], wind, wind_dt, fans)
                if store[v, S_MEAS_AT] != k:
                    measure(v, k, dt, pos_div, par, hist, store, rng, table, ref_row, mcode, past)
                if k == k1:
                    break
                if tick % outer_div == 0:
                    outer(v, t_outer, ctl, store, ref_row, code, value)
                sat = inner(v, ctl, store, code, value, cmd)
                for i in range(4):
                    cmd_ring[v, tick % ring, i] = cmd[i]
                if sat:  # the command of this tick is clipped for one inner period
                    store[v, S_SATLOG] = 1.0
                    store[v, S_SAT] += inner_div
                # failure checks on the true state
                r22 = 1.0 - 2.0 * (x[X_QX] * x[X_QX] + x[X_QY] * x[X_QY])  # b_z . i_z
                err2 = (x[X_PX] - ref_row[R_PX]) ** 2 + (x[X_PY] - ref_row[R_PY]) ** 2
                err2 += (x[X_PZ] - ref_row[R_PZ]) ** 2
                failed = ST_OK
                if not (err2 < _HUGE and abs(r22) < 2.0):  # NaN or infinity
                    failed = ST_NONFINITE
                elif x[X_PZ] < 0.0:
                    failed = ST_GROUND
                elif r22 < _COS_80:
                    failed = ST_TILT
                elif err2 > div_dist * div_dist:
                    failed = ST_DIVERGED
                if tick % log_every == 0 and tick // log_every < log.shape[1]:
                    li = tick // log_every
                    log[v, li, L_T] = t
                    me = euler(matrix_at(store, v, S_RB))
                    sp = euler(matrix_at(store, v, S_RC))
                    tr = euler(rotation.rotation(x[X_QW], x[X_QX], x[X_QY], x[X_QZ]))
                    for c in range(3):
                        log[v, li, L_POS + c] = store[v, S_PEST + c]
                        log[v, li, L_ATT + c] = me[c]
                        log[v, li, L_POS_REF + c] = ref_row[R_PX + c]
                        log[v, li, L_ATT_REF + c] = sp[c]
                        log[v, li, L_ACC + c] = store[v, S_ACC + c]
                        log[v, li, L_TRUE_POS + c] = x[X_PX + c]
                        log[v, li, L_TRUE_VEL + c] = x[X_VX + c]
                        log[v, li, L_TRUE_ATT + c] = tr[c]
                    log[v, li, L_YAW_REF_TRAJ] = ref_row[R_YAW]
                    for c in range(4):
                        log[v, li, L_UCMD + c] = store[v, S_UCMD + c]
                    log[v, li, L_MRFT] = code if code <= OV_ADD else 0
                    log[v, li, L_SATURATED] = store[v, S_SATLOG]
                    store[v, S_SATLOG] = 0.0
                if failed != ST_OK:
                    status[v] = failed
                    store[v, S_FAIL_T] = t
                    break
            # -- physics step [t, t + dt] --------------------------------------------------
            tau = par[P_TAU_MOT]
            j0 = math.floor((t - tau) * inv_inner + 1e-9)
            j1 = math.floor((t + dt - tau) * inv_inner - 1e-9)
            tp = par[P_TPROP]
            if j1 != j0:
                h1 = (j1 * t_inner + tau) - t
                e1 = math.exp(-h1 / tp)
                e2 = math.exp(-(dt - h1) / tp)
            else:
                e1 = 1.0
                e2 = math.exp(-dt / tp)
            for i in range(4):
                c0 = cmd_ring[v, j0 % ring, i] if j0 >= 0 else store[v, S_HOVER_C]
                c1 = cmd_ring[v, j1 % ring, i] if j1 >= 0 else store[v, S_HOVER_C]
                f_start[i] = x[X_ROTOR + i]
                x[X_ROTOR + i] = rotor(x[X_ROTOR + i], c0, c1, e1, e2)
            derivative(x, f_start[0], f_start[1], f_start[2], f_start[3], par, wx, wy, wz, d1)
            if x[X_HAVE_PREV] > 0.0:  # Adams-Bashforth 2: one evaluation per step
                for c in range(NBODY):
                    x[c] += dt * (1.5 * d1[c] - 0.5 * x[X_PREV + c])
                    x[X_PREV + c] = d1[c]
            else:  # first step: Heun
                for c in range(NBODY):
                    xp[c] = x[c] + dt * d1[c]
                f = X_ROTOR
                derivative(xp, x[f], x[f + 1], x[f + 2], x[f + 3], par, wx, wy, wz, d2)
                for c in range(NBODY):
                    x[c] += 0.5 * dt * (d1[c] + d2[c])
                    x[X_PREV + c] = d1[c]
                x[X_HAVE_PREV] = 1.0
            n = math.sqrt(x[X_QW] ** 2 + x[X_QX] ** 2 + x[X_QY] ** 2 + x[X_QZ] ** 2)
            for c in range(X_QW, X_QZ + 1):
                x[c] /= n
            slot = (k + 1) % hist.shape[1]
            for c in range(NHIST):
                hist[v, slot, c] = x[c]


_jit.guard_cache(
    advance,
    (_jit, layout, rotation, noise, dynamics, sensors, control, sys.modules[__name__]),
)
