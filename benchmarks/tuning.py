"""Benchmark: ISE-optimal tuning in the frequency domain against the seed's approach.

*Ours* is :func:`dnnmrft_cli.tuning.optimal.tune_loop`: exact infinite-horizon ISE by
Parseval on the exact frequency response, vectorised coarse search and a short bounded
Nelder-Mead.

The *baseline* re-implements the seed's approach (MATLAB ``fminsearchbnd`` over a
Simulink simulation): bounded Nelder-Mead over the same homogeneous-rule variables and
bounds (``beta``, ``phi_m`` [, ``log10 c2``], mapped to gains by ``_Problem.gains``), each
candidate costed by a time-domain simulation of the exactly ZOH-discretised closed loop
(:func:`sampled_loop`, ``dt = 1 ms``) over ``T_sim = 30 max(tau, time constants)``, with
``ISE = sum(e^2) dt``; ``inf`` when the loop is unstable or ``|e| > 1000``.

Both optima are then evaluated with the exact ISE, so that the times compare searches that
reach the same optimum. Run ``python benchmarks/tuning.py`` (``--help`` for options); the
exit code is 0 unless ``--check`` is given and a target is missed.
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import TypeVar

import numpy as np
import scipy.optimize
from numpy.typing import NDArray

from dnnmrft_cli.plant.cascade import LateralCascade
from dnnmrft_cli.plant.controller import PidGains
from dnnmrft_cli.plant.frequency import FrequencyResponse
from dnnmrft_cli.plant.models import InnerProcess, LateralProcess
from dnnmrft_cli.plant.sampled_loop import SampledLoop, sampled_loop
from dnnmrft_cli.tuning.ise import integral_square_error
from dnnmrft_cli.tuning.loop import GriddedLoop, Reference
from dnnmrft_cli.tuning.optimal import Constraints, LoopTuning, Structure, _Problem, tune_loop

Array = NDArray[np.float64]
T = TypeVar("T")

#: QDrone roll (inner) and lateral processes of the seed.
INNER = InnerProcess(K=68.0, T_prop=0.064, T1=0.2494, tau=0.0009)
LATERAL = LateralProcess(K=1.1516, T2=1.1629, tau=0.0005)
INNER_CONSTRAINTS = Constraints((20.0, 90.0))
OUTER_CONSTRAINTS = Constraints()

#: Baseline simulation: step, horizon factor and divergence threshold of the seed's code.
DT = 1e-3
HORIZON_FACTOR = 30.0
DIVERGED = 1000.0
#: Steps simulated between two divergence checks.
CHUNK = 1000

#: Targets.
INNER_TARGET_S = 0.050
CASCADE_TARGET_S = 0.5
SPEEDUP_TARGET = 20.0
ISE_TOLERANCE = 0.005


# -- the baseline: bounded Nelder-Mead over a time-domain simulation ------------------


def simulated_ise(loop: SampledLoop, reference: Array, integral: bool) -> float:
    """``sum(e^2) dt`` of the discrete closed loop driven by ``reference``.

    ``inf`` when the loop is unstable (spectral radius >= 1) or the error exceeds
    ``DIVERGED``. Without an integral term the error integrator state of the loop is
    dropped (it feeds nothing back and would sit at eigenvalue 1).
    """
    a, b, c = loop.a, loop.b_r, loop.c_y
    if not integral:
        a, b, c = a[:-1, :-1], b[:-1], c[:-1]
    if np.max(np.abs(np.linalg.eigvals(a))) >= 1.0:
        return math.inf
    n = reference.size
    drive = np.outer(reference, b)
    states = np.empty((n, b.size))
    x = np.zeros(b.size)
    dot = np.dot
    total = 0.0
    for start in range(0, n, CHUNK):
        stop = min(start + CHUNK, n)
        for k in range(start, stop):
            states[k] = x
            x = dot(a, x) + drive[k]
        error = reference[start:stop] - states[start:stop] @ c
        if not np.all(np.abs(error) <= DIVERGED):
            return math.inf
        total += float(error @ error)
    return total * loop.dt


def reference_signal(reference: Reference, horizon: float) -> Array:
    """Unit step or unit ramp sampled at ``DT`` over ``[0, horizon]``."""
    t = np.arange(round(horizon / DT) + 1) * DT
    return np.ones_like(t) if reference == "step" else t


@dataclass(frozen=True)
class BaselineResult:
    params: Array
    gains: PidGains
    evaluations: int
    simulated_ise: float


def baseline_tune(
    process: FrequencyResponse,
    build: Callable[[PidGains], SampledLoop],
    horizon: float,
    structure: Structure,
    reference: Reference,
    constraints: Constraints,
    start: Array,
) -> BaselineResult:
    """The seed's tuning: bounded Nelder-Mead, each candidate costed by a simulation."""
    problem = _Problem(GriddedLoop(process), structure, reference, constraints)
    bounds = problem.bounds()
    signal = reference_signal(reference, horizon)
    integral = structure == "pid"

    def gains_of(params: Array) -> PidGains | None:
        kp, ki, kd, _, _, _ = problem.gains(params[None, :])
        values = (float(kp[0]), float(ki[0]), float(kd[0]))
        return PidGains(*values) if all(math.isfinite(v) for v in values) else None

    def cost(params: Array) -> float:
        gains = gains_of(params)
        return math.inf if gains is None else simulated_ise(build(gains), signal, integral)

    scale = cost(start)
    if not math.isfinite(scale):
        msg = f"baseline start point {start} is unstable"
        raise RuntimeError(msg)
    result = scipy.optimize.minimize(
        lambda x: cost(x) / scale,
        start,
        method="Nelder-Mead",
        bounds=bounds,
        options={"xatol": 1e-4, "fatol": 1e-7, "maxfev": 200 * len(bounds)},
    )
    params = np.asarray(result.x)
    gains = gains_of(params)
    if gains is None:
        msg = "baseline optimum has no valid gains"
        raise RuntimeError(msg)
    return BaselineResult(params, gains, int(result.nfev) + 1, float(result.fun) * scale)


def horizon_of(*processes: InnerProcess | LateralProcess) -> float:
    """``T_sim = 30 max(tau, time constants)`` over the processes in the loop."""
    times = [float(p.tau) for p in processes] + [float(p.lags()[0].max()) for p in processes]
    return HORIZON_FACTOR * max(times)


def baseline_inner(start: Array) -> BaselineResult:
    return baseline_tune(
        INNER,
        lambda g: sampled_loop(INNER, g, DT),
        horizon_of(INNER),
        "pd",
        "step",
        INNER_CONSTRAINTS,
        start[:2],
    )


def baseline_cascade(
    structure: Structure, reference: Reference, start: Array
) -> tuple[BaselineResult, BaselineResult]:
    inner = baseline_inner(start)
    outer = baseline_tune(
        LateralCascade(INNER, inner.gains, LATERAL),
        lambda g: sampled_loop(LATERAL, g, DT, inner=INNER, inner_gains=inner.gains),
        horizon_of(INNER, LATERAL),
        structure,
        reference,
        OUTER_CONSTRAINTS,
        start if structure == "pid" else start[:2],
    )
    return inner, outer


# -- ours -----------------------------------------------------------------------------


def ours_inner() -> LoopTuning:
    return tune_loop(INNER, "pd", "step", INNER_CONSTRAINTS)


def ours_cascade(structure: Structure, reference: Reference) -> tuple[LoopTuning, LoopTuning]:
    inner = ours_inner()
    outer = tune_loop(LateralCascade(INNER, inner.gains, LATERAL), structure, reference)
    return inner, outer


# -- report ---------------------------------------------------------------------------


def timed(function: Callable[[], T], repeats: int, warmup: bool) -> tuple[float, T]:
    """Median wall time of ``repeats`` calls (after one untimed call if ``warmup``)."""
    if warmup:
        function()
    times = []
    value = None
    for _ in range(repeats):
        start = time.perf_counter()
        value = function()
        times.append(time.perf_counter() - start)
    assert value is not None  # noqa: S101
    return statistics.median(times), value


def exact_ise(process: FrequencyResponse, gains: PidGains, reference: Reference) -> float:
    arrays = (np.array([v]) for v in (gains.kp, gains.ki, gains.kd))
    return float(integral_square_error(GriddedLoop(process), *arrays, reference)[0])


def verdict(ok: bool) -> str:
    return "PASS" if ok else "FAIL"


def describe(params: Array) -> str:
    text = f"beta={params[0]:+.4f} phi_m={math.degrees(params[1]):7.3f} deg"
    if params.size > 2:
        text += f" c2={10.0 ** params[2]:.4g}"
    return text


def ours_params(tuning: LoopTuning) -> Array:
    rule = tuning.rule
    values = [rule["beta"], math.radians(rule["phi_m_deg"])]
    if tuning.structure == "pid":
        values.append(math.log10(rule["c2"]))
    return np.array(values)


def show_gains(g: PidGains) -> str:
    return f"kp={g.kp:.5g} ki={g.ki:.5g} kd={g.kd:.5g}"


@dataclass(frozen=True)
class Case:
    name: str
    target_s: float
    ours: Callable[[], tuple[LoopTuning, LoopTuning]]
    baseline: Callable[[Array], tuple[BaselineResult, BaselineResult]]
    reference: Reference
    horizon: float
    integral: bool


def run_case(case: Case, start: Array, repeats: int, baseline_repeats: int) -> list[bool]:
    t_ours, (inner_o, outer_o) = timed(case.ours, repeats, warmup=True)
    t_base, (inner_b, outer_b) = timed(lambda: case.baseline(start), baseline_repeats, False)
    ratio = t_base / t_ours
    is_cascade = case.name != "inner"

    def process_of(inner_gains: PidGains) -> FrequencyResponse:
        return LateralCascade(INNER, inner_gains, LATERAL) if is_cascade else INNER

    def loop_of(gains: PidGains, inner_gains: PidGains) -> SampledLoop:
        if is_cascade:
            return sampled_loop(LATERAL, gains, DT, inner=INNER, inner_gains=inner_gains)
        return sampled_loop(INNER, gains, DT)

    ise_o = exact_ise(process_of(inner_o.gains), outer_o.gains, case.reference)
    ise_b = exact_ise(process_of(inner_b.gains), outer_b.gains, case.reference)
    rel = ise_b / ise_o - 1.0
    signal = reference_signal(case.reference, case.horizon)
    sim_o = simulated_ise(loop_of(outer_o.gains, inner_o.gains), signal, case.integral)
    sim_b = outer_b.simulated_ise

    evaluations = outer_b.evaluations + (inner_b.evaluations if is_cascade else 0)
    print(f"\n== {case.name} ==")
    print(f"  ours      {describe(ours_params(outer_o))}  {show_gains(outer_o.gains)}")
    print(f"  baseline  {describe(outer_b.params)}  {show_gains(outer_b.gains)}")
    print(f"  baseline simulations: {evaluations} of {signal.size} steps"
          f" (T_sim = {case.horizon:.3f} s, dt = {DT * 1e3:g} ms)")
    print(f"  exact ISE      ours {ise_o:.6g}   baseline {ise_b:.6g}"
          f"   rel. diff {100 * rel:+.3f} %")
    print(f"  simulated ISE  ours {sim_o:.6g}   baseline {sim_b:.6g}"
          f"   (discretised cost, finite horizon)")
    print(f"  time           ours {1e3 * t_ours:.1f} ms (median of {repeats})"
          f"   baseline {t_base:.2f} s (median of {baseline_repeats})   ratio {ratio:.0f}x")
    checks = [
        (f"ours <= {1e3 * case.target_s:g} ms", t_ours <= case.target_s),
        (f"baseline/ours >= {SPEEDUP_TARGET:g}x", ratio >= SPEEDUP_TARGET),
        (f"exact ISE within {100 * ISE_TOLERANCE:g} %", abs(rel) <= ISE_TOLERANCE),
    ]
    for label, ok in checks:
        print(f"  {verdict(ok)}  {label}")
    return [ok for _, ok in checks]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=11, help="timed runs of ours (11)")
    parser.add_argument(
        "--baseline-repeats", type=int, default=1, help="timed runs of the baseline (1)"
    )
    parser.add_argument(
        "--start",
        choices=("reference", "centre"),
        default="reference",
        help="baseline start: the reference rule (beta=-0.73, phi_m=20 deg, c2=1) or the"
        " centre of the box",
    )
    parser.add_argument("--check", action="store_true", help="exit 1 if a target is missed")
    args = parser.parse_args(argv)

    if args.start == "reference":
        start = np.array([-0.73, math.radians(20.0), 0.0])
    else:
        box = _Problem(GriddedLoop(INNER), "pid", "step", OUTER_CONSTRAINTS).bounds()
        start = np.array([(lo + hi) / 2 for lo, hi in box])
    outer_horizon = horizon_of(INNER, LATERAL)
    cases = [
        Case("inner", INNER_TARGET_S, lambda: (ours_inner(),) * 2,
             lambda s: (baseline_inner(s),) * 2, "step", horizon_of(INNER), False),
        Case("cascade pd-pd step", CASCADE_TARGET_S, lambda: ours_cascade("pd", "step"),
             lambda s: baseline_cascade("pd", "step", s), "step", outer_horizon, False),
        Case("cascade pd-pid ramp", CASCADE_TARGET_S, lambda: ours_cascade("pid", "ramp"),
             lambda s: baseline_cascade("pid", "ramp", s), "ramp", outer_horizon, True),
    ]
    print("Optimal tuning benchmark: ours (exact frequency-domain ISE) vs baseline")
    print("(bounded Nelder-Mead over a ZOH time-domain simulation, numpy state loop)")
    print(f"baseline start: {describe(start)}; cascade times include the inner tuning")
    began = time.perf_counter()
    results = []
    for case in cases:
        results += run_case(case, start, args.repeats, args.baseline_repeats)
    passed = sum(results)
    print(f"\n{passed}/{len(results)} checks passed; total {time.perf_counter() - began:.0f} s")
    return 1 if args.check and passed < len(results) else 0


if __name__ == "__main__":
    sys.exit(main())
