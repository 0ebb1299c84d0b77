"""Benchmark: ISE-optimal tuning in the frequency domain against the seed's approach.

*Ours* is :func:`dnnmrft_cli.tuning.optimal.tune_loop`: exact infinite-horizon ISE by
Parseval on the exact frequency response, a vectorised coarse search and a short bounded
Nelder-Mead.

The *baseline* re-implements the seed's approach (MATLAB ``fminsearchbnd`` over a
Simulink simulation): bounded Nelder-Mead (scipy, default initial simplex as
``fminsearch``) over the same homogeneous-rule variables and bounds (``beta``, ``phi_m``
[, ``log10 c2``], mapped to gains by ``_Problem.gains``), each candidate costed by a
time-domain simulation of the exactly ZOH-discretised closed loop (:func:`sampled_loop`,
``dt = 1 ms``) over ``T_sim = 30 max(tau, time constants)``, ``ISE = sum(e^2) dt``, and
``inf`` when the loop is unstable or ``|e| > 1000``. The simulation iterates
``x = A x + b r`` with numpy (about 3x faster than ``scipy.signal.dlsim``, which runs the
same Python loop with more overhead per step). It starts from the reference rule
(``beta = -0.73``, ``phi_m = 20 deg``, ``c2 = 1``) and from the centre of the box.

Both optima are evaluated with the exact ISE, so that the times compare searches that
reach the same optimum; the speed-up is taken against the faster baseline start. A
cascade is the whole pipeline: inner tuning, then the outer tuning on the cascade that
this inner tuning gives. Run ``python benchmarks/tuning.py`` (``--help`` for options);
the exit code is 0 unless ``--check`` is given and a target is missed.
"""

from __future__ import annotations

import os
import platform
import shutil
import subprocess

# One BLAS thread: the loops here are tiny, and an idle OpenBLAS thread that spins would
# take the second core (and inflate the CPU times) for nothing. Set before numpy loads.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import functools
import math
import statistics
import sys
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, Self, TypeVar

import numpy as np
import scipy.optimize
from numpy.typing import NDArray

from dnnmrft_cli.plant.cascade import LateralCascade
from dnnmrft_cli.plant.controller import PidGains
from dnnmrft_cli.plant.models import InnerProcess, LateralProcess
from dnnmrft_cli.plant.sampled_loop import SampledLoop, sampled_loop
from dnnmrft_cli.tuning.ise import integral_square_error
from dnnmrft_cli.tuning.loop import GriddedLoop, Reference
from dnnmrft_cli.tuning.optimal import Constraints, LoopTuning, Structure, _Problem, tune_loop

if TYPE_CHECKING:
    from collections.abc import Callable

    from dnnmrft_cli.plant.frequency import FrequencyResponse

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
#: Baseline Nelder-Mead tolerances (on the cost normalised by its value at the start).
NM_OPTIONS = {"xatol": 1e-4, "fatol": 1e-7}

#: Targets.
INNER_TARGET_S = 0.050
CASCADE_TARGET_S = 0.5
SPEEDUP_TARGET = 20.0
ISE_TOLERANCE = 0.005


# -- the baseline: bounded Nelder-Mead over a time-domain simulation ------------------


def simulated_ise(loop: SampledLoop, reference: Array, *, integral: bool) -> float:
    """``sum(e^2) dt`` of the discrete closed loop driven by ``reference``.

    ``inf`` when the loop is unstable (spectral radius >= 1) or the error exceeds
    ``DIVERGED``. Without an integral term the error-integral state of the loop is
    dropped: it feeds nothing back, so the simulation is one state smaller.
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
    t: Array = np.arange(round(horizon / DT) + 1, dtype=float) * DT
    return np.ones_like(t) if reference == "step" else t


def horizon_of(*processes: InnerProcess | LateralProcess) -> float:
    """``T_sim = 30 max(tau, time constants)`` over the processes of the loop."""
    times = [float(p.tau) for p in processes] + [float(p.lags()[0].max()) for p in processes]
    return HORIZON_FACTOR * max(times)


@dataclass(frozen=True)
class BaselineResult:
    params: Array
    gains: PidGains
    evaluations: int
    simulated_ise: float


def baseline_tune(
    process: FrequencyResponse,
    build: Callable[[PidGains], SampledLoop],
    *,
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
        if gains is None:
            return math.inf
        return simulated_ise(build(gains), signal, integral=integral)

    x0 = start[: len(bounds)]
    scale = cost(x0)
    if not math.isfinite(scale):
        msg = f"baseline start point {x0} is unstable"
        raise RuntimeError(msg)
    result = scipy.optimize.minimize(
        lambda x: cost(x) / scale,
        x0,
        method="Nelder-Mead",
        bounds=bounds,
        options={**NM_OPTIONS, "maxfev": 200 * len(bounds)},
    )
    params = np.asarray(result.x)
    gains = gains_of(params)
    if gains is None:
        msg = "baseline optimum has no valid gains"
        raise RuntimeError(msg)
    return BaselineResult(params, gains, int(result.nfev) + 1, float(result.fun) * scale)


def baseline_inner(start: Array) -> BaselineResult:
    return baseline_tune(
        INNER,
        lambda g: sampled_loop(INNER, g, DT),
        horizon=horizon_of(INNER),
        structure="pd",
        reference="step",
        constraints=INNER_CONSTRAINTS,
        start=start,
    )


def baseline_cascade(
    structure: Structure, reference: Reference, start: Array
) -> tuple[BaselineResult, BaselineResult]:
    inner = baseline_inner(start)
    outer = baseline_tune(
        LateralCascade(INNER, inner.gains, LATERAL),
        lambda g: sampled_loop(LATERAL, g, DT, inner=INNER, inner_gains=inner.gains),
        horizon=horizon_of(INNER, LATERAL),
        structure=structure,
        reference=reference,
        constraints=OUTER_CONSTRAINTS,
        start=start,
    )
    return inner, outer


# -- ours -----------------------------------------------------------------------------


def ours_inner() -> LoopTuning:
    return tune_loop(INNER, "pd", "step", INNER_CONSTRAINTS)


def ours_cascade(structure: Structure, reference: Reference) -> tuple[LoopTuning, LoopTuning]:
    inner = ours_inner()
    outer = tune_loop(LateralCascade(INNER, inner.gains, LATERAL), structure, reference)
    return inner, outer


def ours_params(tuning: LoopTuning) -> Array:
    rule = tuning.rule
    values = [rule["beta"], math.radians(rule["phi_m_deg"])]
    if tuning.structure == "pid":
        values.append(math.log10(rule["c2"]))
    return np.array(values)


# -- report ---------------------------------------------------------------------------


@dataclass(frozen=True)
class Case:
    name: str
    target_s: float
    structure: Structure
    reference: Reference
    cascade: bool

    def ours(self) -> tuple[LoopTuning, LoopTuning]:
        if not self.cascade:
            tuning = ours_inner()
            return tuning, tuning
        return ours_cascade(self.structure, self.reference)

    def baseline(self, start: Array) -> tuple[BaselineResult, BaselineResult]:
        if not self.cascade:
            result = baseline_inner(start)
            return result, result
        return baseline_cascade(self.structure, self.reference, start)

    def process(self, inner_gains: PidGains) -> FrequencyResponse:
        return LateralCascade(INNER, inner_gains, LATERAL) if self.cascade else INNER

    def loop(self, gains: PidGains, inner_gains: PidGains) -> SampledLoop:
        if self.cascade:
            return sampled_loop(LATERAL, gains, DT, inner=INNER, inner_gains=inner_gains)
        return sampled_loop(INNER, gains, DT)

    @property
    def horizon(self) -> float:
        return horizon_of(INNER, LATERAL) if self.cascade else horizon_of(INNER)


@dataclass
class Timings:
    wall: list[float]
    cpu: list[float]

    def __iadd__(self, other: Timings) -> Self:
        self.wall += other.wall
        self.cpu += other.cpu
        return self

    @property
    def median(self) -> tuple[float, float]:
        """Median wall and CPU (this process) time in seconds."""
        return statistics.median(self.wall), statistics.median(self.cpu)


def timed(function: Callable[[], T], repeats: int) -> tuple[Timings, T]:
    """Wall and CPU times of ``repeats`` calls (at least one) and the last value."""
    times = Timings([], [])
    while True:
        wall, cpu = time.perf_counter(), time.process_time()
        value = function()
        times.wall.append(time.perf_counter() - wall)
        times.cpu.append(time.process_time() - cpu)
        if len(times.wall) >= repeats:
            return times, value


def exact_ise(process: FrequencyResponse, gains: PidGains, reference: Reference) -> float:
    kp, ki, kd = (np.array([v]) for v in (gains.kp, gains.ki, gains.kd))
    return float(integral_square_error(GriddedLoop(process), kp, ki, kd, reference)[0])


def machine() -> str:
    """``lscpu``'s model name (else the platform's processor) and the number of cores."""
    model = platform.processor() or "unknown CPU"
    lscpu = shutil.which("lscpu")
    if lscpu is not None:
        out = subprocess.run([lscpu], capture_output=True, text=True, check=False).stdout  # noqa: S603
        model = next(
            (
                line.split(":", 1)[1].strip()
                for line in out.splitlines()
                if line.startswith("Model name:")
            ),
            model,
        )
    return f"{model}, {os.cpu_count()} cores"


def verdict(ok: bool) -> str:
    return "PASS" if ok else "FAIL"


def row(label: str, params: Array, gains: PidGains, cells: str) -> str:
    c2 = f"{10.0 ** params[2]:7.4f}" if params.size > 2 else f"{'-':>7}"
    return (
        f"  {label:<15}{params[0]:+8.4f}{math.degrees(params[1]):8.3f}{c2}"
        f"{gains.kp:9.4g}{gains.ki:9.4g}{gains.kd:9.4g}{cells}"
    )


def run_case(
    case: Case, starts: dict[str, Array], repeats: int, baseline_repeats: int
) -> list[bool]:
    """Time and compare one case; print its table and return its check results."""
    signal = reference_signal(case.reference, case.horizon)
    case.ours()  # warm-up
    # Half of our repeats before the baseline, half after: load changes hit both.
    times_ours, (inner_o, outer_o) = timed(case.ours, (repeats + 1) // 2)
    baselines = {
        name: timed(functools.partial(case.baseline, start), baseline_repeats)
        for name, start in starts.items()
    }
    more, _ = timed(case.ours, repeats // 2)
    times_ours += more
    t_ours, cpu_ours = times_ours.median
    ise_o = exact_ise(case.process(inner_o.gains), outer_o.gains, case.reference)
    sim_o = simulated_ise(
        case.loop(outer_o.gains, inner_o.gains), signal, integral=case.structure == "pid"
    )

    print(
        f"\n== {case.name} ==  (T_sim = {case.horizon:.3f} s: {signal.size} steps of "
        f"{DT * 1e3:g} ms per baseline simulation)"
    )
    print(
        f"  {'':<15}{'beta':>8}{'phi_m':>8}{'c2':>7}{'kp':>9}{'ki':>9}{'kd':>9}"
        f"{'exact ISE':>12}{'rel.':>9}{'sim. ISE':>11}{'sims':>8}{'time':>10}{'cpu':>10}"
    )
    ours_cells = (
        f"{ise_o:12.6g}{'':>9}{sim_o:11.6g}{'-':>8}{1e3 * t_ours:8.1f}ms{1e3 * cpu_ours:8.1f}ms"
    )
    print(row("ours", ours_params(outer_o), outer_o.gains, ours_cells))
    rels: dict[str, float] = {}
    t_base: dict[str, float] = {}
    cpu_of: dict[str, float] = {}
    for name, (times, (inner_b, outer_b)) in baselines.items():
        t_base[name], cpu_base = times.median
        cpu_of[name] = cpu_base
        ise_b = exact_ise(case.process(inner_b.gains), outer_b.gains, case.reference)
        rels[name] = ise_b / ise_o - 1.0
        sims = (
            f"{inner_b.evaluations}+{outer_b.evaluations}"
            if case.cascade
            else (f"{outer_b.evaluations}")
        )
        cells = (
            f"{ise_b:12.6g}{100 * rels[name]:+8.3f}%{outer_b.simulated_ise:11.6g}"
            f"{sims:>8}{t_base[name]:9.2f}s{cpu_base:9.2f}s"
        )
        print(row(f"NM {name}", outer_b.params, outer_b.gains, cells))
        if case.cascade:
            # The outer search alone: the baseline's outer gains on our cascade.
            cross = exact_ise(case.process(inner_o.gains), outer_b.gains, case.reference)
            print(
                f"  {'':<15}(its outer gains on our cascade: exact ISE {cross:.6g}, "
                f"{100 * (cross / ise_o - 1.0):+.3f} %)"
            )
    fastest = min(t_base, key=lambda name: t_base[name])
    ratio = t_base[fastest] / t_ours
    cpu_ratio = cpu_of[fastest] / cpu_ours
    print(
        f"  ours: median of {len(times_ours.wall)} (after a warm-up); baseline: median of "
        f"{baseline_repeats}; sims = simulations (inner+outer)"
    )
    print(
        f"  CPU-time ratio (NM {fastest} / ours, informative: less sensitive to load than"
        f" wall time): {cpu_ratio:.1f}x"
    )
    speed_label = (
        f"speed-up {ratio:.1f}x >= {SPEEDUP_TARGET:g}x (against the faster baseline, NM {fastest})"
    )
    checks = [
        (f"ours {1e3 * t_ours:.1f} ms <= {1e3 * case.target_s:g} ms", t_ours <= case.target_s),
        (speed_label, ratio >= SPEEDUP_TARGET),
    ]
    checks += [
        (
            f"exact ISE of NM {name} within {100 * ISE_TOLERANCE:g} % of ours ({100 * rel:+.3f} %)",
            abs(rel) <= ISE_TOLERANCE,
        )
        for name, rel in rels.items()
    ]
    for label, ok in checks:
        print(f"  {verdict(ok)}  {label}")
    return [ok for _, ok in checks]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--repeats", type=int, default=12, help="timed runs of ours (12)")
    parser.add_argument(
        "--baseline-repeats", type=int, default=1, help="timed runs of the baseline (1)"
    )
    parser.add_argument(
        "--start",
        choices=("both", "reference", "centre"),
        default="both",
        help="baseline start: the reference rule (beta=-0.73, phi_m=20 deg, c2=1), the"
        " centre of the box, or both (default)",
    )
    parser.add_argument("--check", action="store_true", help="exit 1 if a target is missed")
    args = parser.parse_args(argv)

    box = _Problem(GriddedLoop(INNER), "pid", "step", OUTER_CONSTRAINTS).bounds()
    all_starts = {
        "reference": np.array([-0.73, math.radians(20.0), 0.0]),
        "centre": np.array([(lo + hi) / 2 for lo, hi in box]),
    }
    starts = {k: v for k, v in all_starts.items() if args.start in {"both", k}}
    cases = [
        Case("inner PD, step", INNER_TARGET_S, "pd", "step", cascade=False),
        Case("cascade PD/PD, step", CASCADE_TARGET_S, "pd", "step", cascade=True),
        Case("cascade PD/PID, ramp", CASCADE_TARGET_S, "pid", "ramp", cascade=True),
    ]
    print("Optimal tuning: ours (tune_loop, exact ISE) vs the seed's approach (bounded")
    print("Nelder-Mead over a 1 ms ZOH simulation, numpy state loop). Cascade times include")
    print("the inner tuning. Baseline starts:")
    for name, start in starts.items():
        print(
            f"  {name:<10} beta={start[0]:+.4f} phi_m={math.degrees(start[1]):.2f} deg"
            f" c2={10.0 ** start[2]:.4g} (c2 for a PID only)"
        )
    print("rel. = exact ISE / ours - 1 (each on the cascade its own inner tuning gives);")
    print("sim. ISE = the baseline's cost, sum(e^2) dt over T_sim, at that row's gains.")
    print("Checks use wall time; cpu is this process's CPU time (the same on an idle machine).")
    print(f"machine: {machine()}")
    print(f"load average (1 min) at start: {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    began = time.perf_counter()
    results: list[bool] = []
    for case in cases:
        results += run_case(case, starts, args.repeats, args.baseline_repeats)
    passed = sum(results)
    print(f"\nload average (1 min) at end: {os.getloadavg()[0]:.2f}")
    print(f"\n{passed}/{len(results)} checks passed; total {time.perf_counter() - began:.0f} s")
    return 1 if args.check and passed < len(results) else 0


if __name__ == "__main__":
    sys.exit(main())
