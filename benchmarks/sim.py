"""Flight simulator speed: one figure-eight, a Monte Carlo batch, and rotorpy on the same run.

``python benchmarks/sim.py`` times :func:`dnnmrft_cli.sim.flight.fly` (numba kernel, 1 kHz
physics, inner loops 500 Hz, outer loops 250 Hz, delayed noisy sensors) on the issue's
scenario: the QDrone preset with its tuned gains (``flight_gains``) flying
``FigureEight(length=3.0, width=1.5, lap_s=8.0)`` with a 1 s hover before and after
(10 s of flight, 10 000 physics steps).

1. **One vehicle**: the whole ``fly`` call (its Python setup, the kernel and the log), the
   median of ``--repeats`` calls after a warm-up call (which compiles or loads the
   kernel's cache). Real-time factor = simulated seconds / wall seconds; target >= 100x.
   The kernel-only share is measured by wrapping ``kernel.advance``. A sanity line gives
   the x-y RMSE (``tracking_metrics`` on the logged ``x, y, z`` against ``x_ref, y_ref,
   z_ref`` over the trajectory window ``t in [lead, lead + lap]``): a broken simulator must
   not pass on speed alone.
2. **A batch of ``--batch`` vehicles** (1000) flying the same figure-eight in one ``fly``
   call, each its own vehicle: mass (and translational inertia) +-10 %, each principal
   inertia +-20 %, each translational and rotational drag coefficient +-30 %, motor time
   constant +-20 % (uniform), all with the nominal vehicle's gains (a robustness Monte
   Carlo), logged at 25 Hz. Twice: without wind, and with each vehicle's own wind (mean
   speed uniform in [0, 5] m/s from a uniform random horizontal direction, Dryden-type
   gusts of intensity uniform in [0.1, 0.3] of the mean, each vehicle its own gust
   realisation). Throughput = simulated vehicle-seconds per wall second; target >= 1e4.
   A vehicle that fails (diverges, tilts over, touches the ground) stops being simulated,
   so only the seconds each vehicle actually flew are counted, and the number that stayed
   ``ok`` is printed.
3. **rotorpy** (``pip install rotorpy``; not a dependency of the project): its
   ``Environment`` with ``Multirotor(hummingbird quad_params)`` and ``SE3Control`` follows
   the same figure-eight (an adapter trajectory built from ``FigureEight.sample``) for the
   same 10 s at ``sim_rate=1000``. Its vehicle and controller are its own (0.5 kg
   Hummingbird, geometric SE(3) controller); the comparison is of simulator speed on the
   same reference and step. Timed: ``Environment`` construction and ``run`` (with the
   share inside ``rotorpy.simulate.simulate``), median of ``--rotorpy-repeats`` after a
   0.2 s warm-up run. If rotorpy cannot be imported or fails, that is printed and the rest
   still runs.

It prints this process's CPU time beside the wall times and the load average: run it on
an idle machine. Exit status 0, or with ``--check`` 1 when a target is missed.
"""

from __future__ import annotations

import os

# One BLAS thread (as in the other benchmarks): an idle OpenBLAS thread that spins would
# take a core from the kernel's prange threads. Set before numpy loads.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import contextlib
import dataclasses
import math
import statistics
import sys
import time
import traceback
from functools import partial
from typing import TYPE_CHECKING, Any, TypeVar

import numpy as np

from dnnmrft_cli.sim import kernel
from dnnmrft_cli.sim.flight import Flight, FlightGains, Wind, fly
from dnnmrft_cli.sim.gains import flight_gains
from dnnmrft_cli.sim.metrics import tracking_metrics
from dnnmrft_cli.sim.trajectories import FigureEight
from dnnmrft_cli.sim.vehicle import PRESETS, Vehicle

if TYPE_CHECKING:
    from collections.abc import Callable, Iterator

#: Targets.
RTF_TARGET = 100.0
THROUGHPUT_TARGET = 1e4
#: Sanity bound on the single flight's x-y RMSE [m] (not a tracking target: it only
#: catches a simulator that is fast because it is broken).
SANITY_RMSE_M = 0.10

LEAD_S = 1.0
TAIL_S = 1.0
FLIGHT_S = 10.0
#: Inner ticks (500 Hz) per log row in the batch: 25 Hz.
BATCH_LOG_EVERY = 20
MAX_WIND_M_S = 5.0

T = TypeVar("T")
NDArrayF = np.ndarray


# -- timing helpers ---------------------------------------------------------------------------


@dataclasses.dataclass
class Timing:
    wall: float
    cpu: float
    inner: float  # time inside the wrapped function (kernel.advance or rotorpy simulate)


@contextlib.contextmanager
def wrapped(module: object, name: str, totals: list[float]) -> Iterator[None]:
    """Replace ``module.name`` by a wrapper that adds its wall time to ``totals[0]``."""
    original = getattr(module, name)

    def timed_call(*args: object, **kwargs: object) -> object:
        start = time.perf_counter()
        try:
            return original(*args, **kwargs)
        finally:
            totals[0] += time.perf_counter() - start

    setattr(module, name, timed_call)
    try:
        yield
    finally:
        setattr(module, name, original)


def timed(fn: Callable[[], T], module: object, name: str) -> tuple[Timing, T]:
    totals = [0.0]
    with wrapped(module, name, totals):
        wall, cpu = time.perf_counter(), time.process_time()
        value = fn()
        wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    return Timing(wall, cpu, totals[0]), value


def medians(times: list[Timing]) -> Timing:
    return Timing(
        statistics.median(t.wall for t in times),
        statistics.median(t.cpu for t in times),
        statistics.median(t.inner for t in times),
    )


def verdict(ok: bool) -> str:
    return "PASS" if ok else "FAIL"


# -- scenario -----------------------------------------------------------------------------------


def flown_seconds(flight: Flight, total_s: float) -> NDArrayF:
    """Simulated seconds per vehicle: up to its failure, else the whole flight."""
    fail = flight.failure_time_s
    return np.where(np.isfinite(fail), np.minimum(fail, total_s), total_s)


def window_rmse(flight: Flight, trajectory: FigureEight, vehicle: int = 0) -> tuple[float, int]:
    """x-y RMSE over the trajectory window (finite log rows only) and the rows used."""
    t = flight.t
    mask = (t >= flight.lead_s - 1e-9) & (t <= flight.lead_s + trajectory.duration_s + 1e-9)
    p = np.column_stack([flight.column(n, vehicle)[mask] for n in ("x", "y", "z")])
    p_ref = np.column_stack([flight.column(n, vehicle)[mask] for n in ("x_ref", "y_ref", "z_ref")])
    finite = np.all(np.isfinite(p), axis=1) & np.all(np.isfinite(p_ref), axis=1)
    if not finite.any():
        return math.nan, 0
    metrics = tracking_metrics(t[mask][finite], p[finite], p_ref[finite], plane_axes=(0, 1))
    return float(metrics.rmse_plane), int(finite.sum())


def perturbed(nominal: Vehicle, rng: np.random.Generator) -> Vehicle:
    """One Monte Carlo vehicle (module docstring)."""
    mass = rng.uniform(0.9, 1.1)
    inertia = rng.uniform(0.8, 1.2, 3)
    drag = rng.uniform(0.7, 1.3, 3)
    rot_drag = rng.uniform(0.7, 1.3, 3)

    def scaled(values: tuple[float, float, float], factors: NDArrayF) -> tuple[float, float, float]:
        x, y, z = (float(v * f) for v, f in zip(values, factors, strict=True))
        return x, y, z

    return dataclasses.replace(
        nominal,
        name=f"{nominal.name}-mc",
        mass_kg=nominal.mass_kg * mass,
        lateral_mass_kg=nominal.lateral_mass_kg * mass,
        inertia_kg_m2=scaled(nominal.inertia_kg_m2, inertia),
        drag_n_s_m=scaled(nominal.drag_n_s_m, drag),
        rotational_drag_n_m_s=scaled(nominal.rotational_drag_n_m_s, rot_drag),
        motor_time_constant_s=nominal.motor_time_constant_s * rng.uniform(0.8, 1.2),
    )


def random_wind(rng: np.random.Generator) -> Wind:
    speed = rng.uniform(0.0, MAX_WIND_M_S)
    heading = rng.uniform(0.0, 2.0 * math.pi)
    mean = (speed * math.cos(heading), speed * math.sin(heading), 0.0)
    return Wind(mean=mean, gust_intensity=rng.uniform(0.1, 0.3))


# -- 1: one vehicle -----------------------------------------------------------------------------


def bench_single(
    vehicle: Vehicle, gains: FlightGains, trajectory: FigureEight, args: argparse.Namespace
) -> list[bool]:
    total_s = LEAD_S + trajectory.duration_s + TAIL_S

    def run() -> Flight:
        return fly(
            [vehicle], gains, trajectory, lead_s=LEAD_S, tail_s=TAIL_S,
            tilt_limit_deg=args.tilt_limit_deg, seed=args.seed,
        )  # fmt: skip

    warm, _ = timed(run, kernel, "advance")
    runs = [timed(run, kernel, "advance") for _ in range(args.repeats)]
    flight = runs[-1][1]
    med = medians([r[0] for r in runs])
    flown = float(flown_seconds(flight, total_s)[0])
    complete = flight.status[0] == "ok"
    rtf = flown / med.wall
    rtf_kernel = flown / med.inner
    rmse, rows = window_rmse(flight, trajectory)
    steps = round(flown * vehicle.physics_hz)

    print(
        f"\n== 1. one vehicle: {total_s:g} s figure-eight at {vehicle.physics_hz:g} Hz physics =="
    )
    print(
        f"  warm-up call {warm.wall:.3f} s (compiles the kernel, or loads numba's cache);"
        f" then median of {args.repeats}"
    )
    print(
        f"  fly() wall {1e3 * med.wall:.2f} ms  (cpu {1e3 * med.cpu:.2f} ms), of which kernel"
        f" {1e3 * med.inner:.2f} ms ({100 * med.inner / med.wall:.0f} %), Python setup and"
        f" log {1e3 * (med.wall - med.inner):.2f} ms"
    )
    end = (
        "the whole flight"
        if complete
        else f"ENDED EARLY: {flight.status[0]} at t = {flight.failure_time_s[0]:.3f} s"
    )
    print(f"  status: {flight.status[0]}; simulated {flown:.3f} s ({steps} physics steps), {end}")
    print(
        f"  real-time factor {rtf:.0f}x (kernel alone {rtf_kernel:.0f}x);"
        f" {1e9 * med.wall / max(steps, 1):.0f} ns per physics step"
    )
    window = f"t in [{LEAD_S:g}, {LEAD_S + trajectory.duration_s:g}] s"
    rmse_note = "" if complete else f" (only the {rows} rows logged before the failure)"
    print(
        f"  sanity: x-y RMSE {100 * rmse:.2f} cm over {window}{rmse_note};"
        f" saturated {flight.saturation_s[0]:.3f} s"
    )
    checks = [
        (
            f"real-time factor {rtf:.0f}x >= {RTF_TARGET:g}x over a complete {total_s:g} s flight"
            + ("" if complete else f" (it ended at {flown:.2f} s)"),
            rtf >= RTF_TARGET and complete,
        ),
        (
            f"sanity: status ok and x-y RMSE {100 * rmse:.2f} cm <= {100 * SANITY_RMSE_M:g} cm",
            complete and rmse <= SANITY_RMSE_M,
        ),
    ]
    for label, ok in checks:
        print(f"  {verdict(ok)}  {label}")
    args.results["rtf"] = rtf
    return [ok for _, ok in checks]


# -- 2: a Monte Carlo batch ---------------------------------------------------------------------


def bench_batch(
    nominal: Vehicle, gains: FlightGains, trajectory: FigureEight, args: argparse.Namespace
) -> list[bool]:
    total_s = LEAD_S + trajectory.duration_s + TAIL_S
    rng = np.random.default_rng(args.seed)
    vehicles = [perturbed(nominal, rng) for _ in range(args.batch)]
    winds = [random_wind(rng) for _ in range(args.batch)]
    speeds = np.array([math.hypot(*w.mean[:2]) for w in winds])

    def run(wind: list[Wind] | None, n: int | None = None) -> Flight:
        return fly(
            vehicles[:n], gains, trajectory, lead_s=LEAD_S, tail_s=TAIL_S,
            wind=None if wind is None else wind[:n], tilt_limit_deg=args.tilt_limit_deg,
            seed=args.seed, log_every=BATCH_LOG_EVERY,
        )  # fmt: skip

    run(winds, 8)  # warm-up: starts the kernel's thread pool
    print(
        f"\n== 2. batch of {args.batch} vehicles, {total_s:g} s each, one fly() call, log at"
        f" {vehicle_log_hz(nominal):g} Hz =="
    )
    print(
        "  each vehicle its own: mass +-10 %, inertia +-20 %, drag (translational and"
        " rotational) +-30 %, motor T +-20 %;"
    )
    print("  all with the nominal vehicle's gains; median of", args.batch_repeats)
    checks = []
    conditions: tuple[tuple[str, list[Wind] | None], ...] = (("no wind", None), ("own wind", winds))
    for label, wind in conditions:
        runs = [timed(partial(run, wind), kernel, "advance") for _ in range(args.batch_repeats)]
        flight = runs[-1][1]
        med = medians([r[0] for r in runs])
        flown = flown_seconds(flight, total_s)
        ok = np.array([s == "ok" for s in flight.status])
        rate = float(flown.sum()) / med.wall
        nominal_rate = args.batch * total_s / med.wall
        print(f"  -- {label}" + ("" if wind is None else f" (mean 0-{MAX_WIND_M_S:g} m/s, gusts)"))
        print(
            f"     wall {med.wall:.3f} s (cpu {med.cpu:.3f} s = {med.cpu / med.wall:.2f} cores),"
            f" kernel {med.inner:.3f} s ({100 * med.inner / med.wall:.0f} %), Python setup"
            f" and log {med.wall - med.inner:.3f} s"
        )
        failures: dict[str, int] = {}
        for s in flight.status:
            if s != "ok":
                failures[s] = failures.get(s, 0) + 1
        why = ", ".join(f"{k} {v}" for k, v in sorted(failures.items()))
        print(
            f"     ok {int(ok.sum())}/{args.batch}" + (f" (failed: {why})" if why else "")
            + f"; simulated {flown.sum():.0f} of {args.batch * total_s:.0f} vehicle-seconds"
        )  # fmt: skip
        if wind is not None and why:
            for lo, hi in ((0, 1), (1, 2), (2, 3), (3, 4), (4, MAX_WIND_M_S)):
                band = (speeds >= lo) & (speeds < hi)
                print(
                    f"       mean wind {lo}-{hi:g} m/s: ok {int(ok[band].sum())}/{int(band.sum())}"
                )
        print(
            f"     {rate:.4g} simulated vehicle-seconds per wall second"
            f" ({nominal_rate:.4g} if failed vehicles were counted for the whole flight);"
            f" kernel alone {float(flown.sum()) / med.inner:.4g}"
        )
        good = rate >= THROUGHPUT_TARGET
        checks.append(good)
        print(
            f"  {verdict(good)}  {label}: {rate:.4g} vehicle-s/s >= {THROUGHPUT_TARGET:g}"
            f" on {os.cpu_count()} cores"
        )
        args.results[f"batch {label}"] = rate
    return checks


def vehicle_log_hz(vehicle: Vehicle) -> float:
    return vehicle.inner_hz / BATCH_LOG_EVERY


# -- 3: rotorpy ---------------------------------------------------------------------------------


class RotorpyFigureEight:
    """rotorpy trajectory: our ``FigureEight`` reference, ``lead_s`` of hover first.

    ``update(t)`` returns rotorpy's flat outputs (``x, x_dot, x_ddot, x_dddot, x_ddddot,
    yaw, yaw_dot, yaw_ddot``). Position, velocity and acceleration are
    ``FigureEight.sample`` at ``t - lead_s``, tabulated once on the simulator's step (as
    our ``fly`` samples the reference once, vectorised); jerk and snap are central
    differences of the acceleration (rotorpy's ``SE3Control`` does not read them).
    """

    def __init__(self, trajectory: FigureEight, lead_s: float, total_s: float, rate_hz: float):
        self.rate = rate_hz
        t = np.arange(math.ceil(total_s * rate_hz) + 3) / rate_hz
        ref = trajectory.sample(t - lead_s)
        dt = 1.0 / rate_hz
        jerk = np.gradient(ref.a, dt, axis=0)
        self.table = {
            "x": ref.p, "x_dot": ref.v, "x_ddot": ref.a,
            "x_dddot": jerk, "x_ddddot": np.gradient(jerk, dt, axis=0),
        }  # fmt: skip
        self.yaw = ref.yaw
        self.n = t.size

    def update(self, t: float) -> dict[str, object]:
        i = self.n - 1 if not math.isfinite(t) else min(max(round(t * self.rate), 0), self.n - 1)
        out: dict[str, object] = {key: values[i] for key, values in self.table.items()}
        out.update(yaw=float(self.yaw[i]), yaw_dot=0.0, yaw_ddot=0.0)
        return out


def load_rotorpy() -> tuple[Any, Any, Any, dict[str, Any], str]:
    """rotorpy's environments module, Multirotor, SE3Control, hummingbird params, version."""
    from importlib.metadata import version

    import rotorpy.environments as rp_env
    from rotorpy.controllers.quadrotor_control import SE3Control
    from rotorpy.vehicles.hummingbird_params import quad_params
    from rotorpy.vehicles.multirotor import Multirotor

    return rp_env, Multirotor, SE3Control, quad_params, version("rotorpy")


def bench_rotorpy(trajectory: FigureEight, args: argparse.Namespace) -> None:
    total_s = LEAD_S + trajectory.duration_s + TAIL_S
    rate_hz = 1000
    print(f"\n== 3. rotorpy: the same {total_s:g} s figure-eight at sim_rate={rate_hz} ==")
    if args.no_rotorpy:
        print("  skipped (--no-rotorpy)")
        return
    try:
        rp_env, multirotor, se3_control, quad_params, version = load_rotorpy()
    except Exception as err:  # noqa: BLE001 - any failure to import: say so, go on
        print(f"  rotorpy NOT AVAILABLE ({type(err).__name__}: {err}); `pip install rotorpy`")
        print("  (the comparison is skipped; parts 1 and 2 above are unaffected)")
        return
    mass, k_eta = float(quad_params["mass"]), float(quad_params["k_eta"])
    hover = math.sqrt(mass * 9.81 / (4.0 * k_eta))
    start = np.array(trajectory.start_position)

    def rollout(t_final: float) -> dict[str, object]:
        initial = {
            "x": start.copy(), "v": np.zeros(3), "q": np.array([0.0, 0.0, 0.0, 1.0]),
            "w": np.zeros(3), "wind": np.zeros(3), "rotor_speeds": np.full(4, hover),
        }  # fmt: skip
        env = rp_env.Environment(
            vehicle=multirotor(quad_params, initial_state=initial),
            controller=se3_control(quad_params),
            trajectory=RotorpyFigureEight(trajectory, LEAD_S, total_s, rate_hz),
            sim_rate=rate_hz,
        )
        result: dict[str, object] = env.run(t_final=t_final, terminate=False)
        return result

    print(
        f"  rotorpy {version}: Multirotor(hummingbird quad_params: {mass:g} kg, aero on),"
        " SE3Control, default IMU and mocap, no wind."
    )
    print(
        "  NOTE: rotorpy's vehicle and controller are its own (not the QDrone, not our controller):"
    )
    print("  this compares simulator speed on the same reference and the same 1 ms step.")
    try:
        np.random.seed(args.seed)  # noqa: NPY002 - rotorpy's sensors draw from the global RNG
        warm, _ = timed(lambda: rollout(0.2), rp_env, "simulate")
        runs = [
            timed(lambda: rollout(total_s), rp_env, "simulate") for _ in range(args.rotorpy_repeats)
        ]
    except Exception:  # noqa: BLE001 - report rotorpy's failure, keep our results
        print("  rotorpy FAILED to run:")
        print("    " + traceback.format_exc().strip().replace("\n", "\n    "))
        return
    med = medians([r[0] for r in runs])
    result = runs[-1][1]
    t = np.asarray(result["time"])
    state, flat = result["state"], result["flat"]
    p = np.asarray(state["x"])  # type: ignore[index]
    p_ref = np.asarray(flat["x"])  # type: ignore[index]
    mask = (t >= LEAD_S - 1e-9) & (t <= LEAD_S + trajectory.duration_s + 1e-9)
    rmse = tracking_metrics(t[mask], p[mask], p_ref[mask], plane_axes=(0, 1)).rmse_plane
    simulated = float(t[-1])
    rtf = simulated / med.wall
    print(
        f"  warm-up 0.2 s run {warm.wall:.2f} s; then median of {args.rotorpy_repeats}:"
        f" wall {med.wall:.2f} s (cpu {med.cpu:.2f} s), of which simulate() {med.inner:.2f} s"
    )
    print(
        f"  exit: {result['exit']}; simulated {simulated:.3f} s ({t.size - 1} steps);"
        f" its x-y RMSE {100 * rmse:.2f} cm over the same window (its vehicle, its controller)"
    )
    print(f"  rotorpy real-time factor {rtf:.3g}x (simulate() alone {simulated / med.inner:.3g}x)")
    ours = args.results.get("rtf")
    if ours is not None:
        print(
            f"  ours {ours:.0f}x / rotorpy {rtf:.3g}x = {ours / rtf:.0f}x faster"
            " (one vehicle, whole-call wall times, same reference, same 1 kHz step)"
        )


# -- main ---------------------------------------------------------------------------------------


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--repeats", type=int, default=20, help="timed single flights (20)")
    parser.add_argument("--batch", type=int, default=1000, help="vehicles in the batch (1000)")
    parser.add_argument("--batch-repeats", type=int, default=3, help="timed batches (3)")
    parser.add_argument("--rotorpy-repeats", type=int, default=3, help="timed rotorpy runs (3)")
    parser.add_argument(
        "--quick", action="store_true", help="5 single flights, 1 batch, 1 rotorpy run"
    )
    parser.add_argument("--no-rotorpy", action="store_true", help="skip the rotorpy comparison")
    parser.add_argument(
        "--lap-s", type=float, default=8.0, help="figure-eight lap time (8, the issue's)"
    )
    parser.add_argument(
        "--tilt-limit-deg", type=float, default=0.0, help="fly()'s tilt limit (0 = none)"
    )
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--check", action="store_true", help="exit 1 if a target is missed")
    args = parser.parse_args(argv)
    if args.quick:
        args.repeats, args.batch_repeats, args.rotorpy_repeats = 5, 1, 1
    args.results = {}

    began = time.perf_counter()
    vehicle = PRESETS["qdrone"]
    start = time.perf_counter()
    gains, _ = flight_gains(vehicle)
    tuning_s = time.perf_counter() - start
    trajectory = FigureEight(length=3.0, width=1.5, lap_s=args.lap_s, laps=1, plane="xy")
    lead_tail = LEAD_S + TAIL_S
    print("Flight simulator speed (dnnmrft_cli.sim.flight.fly, numba kernel).")
    print(
        f"Vehicle: PRESETS['qdrone'] ({vehicle.mass_kg:g} kg, thrust/weight"
        f" {vehicle.thrust_to_weight:.2f}, physics {vehicle.physics_hz:g} Hz, inner"
        f" {vehicle.inner_hz:g} Hz, outer {vehicle.outer_hz:g} Hz); gains from flight_gains()"
        f" (tuned in {tuning_s:.2f} s, not timed below):"
    )
    for loop, pid in gains.to_dict().items():
        print(f"  {loop:<9}" + "  ".join(f"{k} {v:.4g}" for k, v in pid.items()))
    print(
        f"Trajectory: FigureEight(3.0 x 1.5 m, lap {args.lap_s:g} s; peak speed"
        f" {trajectory.peak_speed():.2f} m/s, peak acceleration"
        f" {trajectory.peak_acceleration():.2f} m/s^2) with {LEAD_S:g} s hover before and"
        f" {TAIL_S:g} s after: {lead_tail + trajectory.duration_s:g} s of flight;"
        f" tilt limit {args.tilt_limit_deg:g} deg (0 = none)"
    )
    if abs(lead_tail + trajectory.duration_s - FLIGHT_S) > 1e-9:
        print(f"  (not the issue's {FLIGHT_S:g} s: --lap-s changes the flight's length)")
    print(
        f"Numba threads {kernel_threads()}; load average (1 min) at start"
        f" {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores"
    )
    results = bench_single(vehicle, gains, trajectory, args)
    results += bench_batch(vehicle, gains, trajectory, args)
    bench_rotorpy(trajectory, args)
    passed = sum(results)
    print(f"\nload average (1 min) at end: {os.getloadavg()[0]:.2f}")
    print(f"{passed}/{len(results)} checks passed; total {time.perf_counter() - began:.0f} s")
    return 1 if args.check and passed < len(results) else 0


def kernel_threads() -> int:
    import numba  # type: ignore[import-untyped]

    return int(numba.get_num_threads())


if __name__ == "__main__":
    sys.exit(main())
