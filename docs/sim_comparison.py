"""Print the simulated flights of docs/paper-comparison.md: ``python docs/sim_comparison.py``.

The seed's Flights 1-7 (Table OACexps) and its vertical figure-eight (Table
V8figWindExp), flown on the nonlinear simulator with the QDrone presets (whose hover
linearisations are the seed's identified parameters, Table MRFT_OAC_results):

* Gains Set I: PD_in/PD_out tuned (unconstrained) on the no-payload parameters;
* Gains Set II: the same tuning on the payload parameters;
* robust PID: PD_in/PID_out with a minimum gain margin of 1.5, on the no-payload ones;
* altitude and yaw: tuned on each vehicle as ``dnnmrft simulate`` does
  (``dnnmrft_cli/sim/gains.py``).

Wind: the seed's "5 m/s applied laterally from two wind sources" as two fan jets
(``make_wind(5, "fans")``), and a steady 5 m/s for comparison; the seed flew those
flights with a 10 s lap. Every flight also runs with its sensor noise from seed 0.
"""

from __future__ import annotations

from dataclasses import replace

from dnnmrft_cli.sim.flight import Wind
from dnnmrft_cli.sim.gains import flight_gains
from dnnmrft_cli.sim.scenario import build_scenario, make_wind
from dnnmrft_cli.sim.simulate import SimulationResult, simulate
from dnnmrft_cli.sim.vehicle import PRESETS

QDRONE = PRESETS["qdrone"]
PAYLOAD = PRESETS["qdrone-payload"]


def row(label: str, result: SimulationResult, seed: str) -> str:
    m = result.metrics
    if m is None or result.status != "ok":
        t = result.flight.failure_time_s[0]
        flown = f"{result.status} at t = {t:.2f} s"
        return f"| {label} | {flown} | | | {seed} |"
    sat = result.flight.saturation_s[0]
    extra = f" (rotors saturated {sat:.2f} s)" if sat > 0 else ""
    ce_max = 100 * (m.ce_max or 0.0)
    return (
        f"| {label} | {100 * m.rmse_plane:.2f}{extra} | {100 * (m.ce_avg or 0.0):.2f} | "
        f"{ce_max:.2f} | {seed} |"
    )


def main() -> None:
    set_one, _ = flight_gains(QDRONE)
    set_two, _ = flight_gains(PAYLOAD)
    robust, _ = flight_gains(QDRONE, lateral_structure="pd-pid", min_gain_margin=1.5)
    free_pid, _ = flight_gains(QDRONE, lateral_structure="pd-pid")
    # the payload vehicle flown with the no-payload altitude/yaw gains too (what Flight 2
    # flew: the whole Gains Set I)
    set_one_all = set_one
    fig8 = build_scenario("figure8")
    fig8_10 = build_scenario("figure8", lap_s=10.0)
    fans = make_wind(5.0, "fans")
    steady = make_wind(5.0, "steady", 0.0)

    print("| flight (seed) | RMSE [cm] | CE_avg [cm] | CE_max [cm] | seed RMSE / CE_avg / CE_max |")
    print("|---|---|---|---|---|")
    print(row("1: PD/PD Gains Set I, no payload", simulate(fig8, QDRONE, set_one),
              "2.6 / 1.07 / 3.88"))  # fmt: skip
    f2 = simulate(fig8, QDRONE, set_one_all, payload=PAYLOAD, payload_at_s=0.0)
    print(row("2: Gains Set I, payload", f2, "unstable (crashed)"))
    print(row("3: Gains Set II, payload", simulate(fig8, PAYLOAD, set_two), "3.42 / 1.76 / 8.01"))
    print(row("4: PD/PID GM >= 1.5, no payload", simulate(fig8, QDRONE, robust),
              "4.22 / 1.81 / 10.4"))  # fmt: skip
    print(row("5: PD/PID GM >= 1.5, payload",
              simulate(fig8, QDRONE, robust, payload=PAYLOAD, payload_at_s=0.0),
              "3.33 / 1.53 / 7.64"))  # fmt: skip
    print(row("6: PD/PD, 5 m/s fans, 10 s lap", simulate(fig8_10, QDRONE, set_one, wind=fans),
              "3.78 / 1.99 / 7.33"))  # fmt: skip
    print(row("7: PD/PID GM >= 1.5, 5 m/s fans, 10 s lap",
              simulate(fig8_10, QDRONE, robust, wind=fans), "3.59 / 1.47 / 5.26"))  # fmt: skip
    print(row("6': PD/PD, steady 5 m/s, 10 s lap",
              simulate(fig8_10, QDRONE, set_one, wind=steady), "-"))  # fmt: skip
    print(row("7': PD/PID GM >= 1.5, steady 5 m/s, 10 s lap",
              simulate(fig8_10, QDRONE, robust, wind=steady), "-"))  # fmt: skip
    vertical = build_scenario("figure8", size=(1.5, 0.75), plane="yz")
    for label, wind in (("fans", make_wind(5.0, "fans")), ("steady", steady)):
        print(row(f"vertical 1.5 x 0.75 m (y-z), PD/PID GM >= 1.5, 5 m/s {label}",
                  simulate(vertical, QDRONE, robust, wind=wind), "1.3 (RMSE)"))  # fmt: skip

    # The seed: simulating the figure-eight, the RMSE "would increase by 107.3 %".
    a = simulate(fig8, QDRONE, free_pid).metrics
    b = simulate(fig8, QDRONE, robust).metrics
    if a is not None and b is not None:
        rise = 100 * (b.rmse_plane / a.rmse_plane - 1)
        print(
            f"\nPD/PID figure-eight RMSE: unconstrained {100 * a.rmse_plane:.2f} cm, "
            f"GM >= 1.5 {100 * b.rmse_plane:.2f} cm: +{rise:.1f} % (seed: +107.3 %)"
        )

    # Flight 2 under harsher conditions: gusts and a mid-flight attachment
    print("\nGains Set I on the payload dynamics, other conditions:")
    for label, kwargs in (
        ("payload attached in hover at t = 1 s", {"payload_at_s": 1.0}),
        ("gusty 3 m/s wind", {"payload_at_s": 0.0, "wind": make_wind(3.0, "gusty")}),
        ("8 s lap, two laps", {"payload_at_s": 0.0}),
    ):
        scenario = build_scenario("figure8", laps=2) if "two laps" in label else fig8
        r = simulate(scenario, QDRONE, set_one, payload=PAYLOAD, **kwargs)
        print(" ", row(label, r, "-"))
    noisy = replace(PAYLOAD, attitude_noise_rad=1e-3, rate_noise_rad_s=1e-2)
    r = simulate(fig8, QDRONE, set_one, payload=noisy, payload_at_s=0.0, wind=Wind())
    print(" ", row("5x attitude and rate noise", r, "-"))


def checks() -> None:
    """The linearisation and MRFT numbers of docs/simulation.md."""
    import numpy as np

    from dnnmrft_cli.sim.linearisation import check_linearisation

    print("\nhover linearisation, 0.2-2x the MRFT frequency (max |magnitude error|, |phase|):")
    for name in ("qdrone", "qdrone-payload"):
        vehicle = PRESETS[name]
        gains, _ = flight_gains(vehicle)
        for loop in ("roll", "pitch", "yaw", "altitude", "x", "y"):
            c = check_linearisation(vehicle, gains, loop, points=7)
            print(
                f"  {name:<15} {loop:<9} {100 * np.max(np.abs(c.magnitude_error)):.3f} %"
                f"  {np.max(np.abs(c.phase_error_deg)):.2f} deg"
            )
    print("\nMRFT (beta -0.73), flown / linear model - 1, period and amplitude:")
    quiet = replace(QDRONE, attitude_noise_rad=0.0, rate_noise_rad_s=0.0,
                    position_noise_m=0.0, velocity_noise_m_s=0.0)  # fmt: skip
    gains, _ = flight_gains(QDRONE)
    for label, vehicle in (("noise-free", quiet), ("with noise", QDRONE)):
        for loop in ("roll", "pitch", "yaw", "altitude", "x", "y"):
            m = simulate(build_scenario("mrft", loop=loop), vehicle, gains).mrft[0]
            print(
                f"  {label:<10} {loop:<9} {100 * (m.period_s / m.model_period_s - 1):+.2f} %"
                f"  {100 * (m.amplitude / m.model_amplitude - 1):+.2f} %"
                f"  (period {m.period_s:.4f} s, model {m.model_period_s:.4f} s)"
            )


def choices() -> None:
    """The measurements behind two choices of docs/simulation.md."""
    import numpy as np

    import dnnmrft_cli.sim.gains as gains_module
    from dnnmrft_cli.tuning.optimal import Constraints

    print("\naltitude and yaw phase-margin box (status, in-plane RMSE cm, saturation s):")
    chosen = gains_module.SUPPORT_CONSTRAINTS
    fig8 = build_scenario("figure8")
    fig8_10 = build_scenario("figure8", lap_s=10.0)
    for box in ((20.0, 90.0), (45.0, 90.0)):
        gains_module.SUPPORT_CONSTRAINTS = Constraints(phase_margin_deg=box)
        try:
            set_one, _ = flight_gains(QDRONE)
            set_two, _ = flight_gains(PAYLOAD)
            cells = []
            for label, scenario, vehicle, gains, wind in (
                ("Flight 1", fig8, QDRONE, set_one, None),
                ("Flight 3", fig8, PAYLOAD, set_two, None),
                ("5 m/s fans", fig8_10, QDRONE, set_one, make_wind(5.0, "fans")),
                ("5 m/s gusty", fig8_10, QDRONE, set_one, make_wind(5.0, "gusty")),
                ("steps", build_scenario("steps"), QDRONE, set_one, None),
            ):
                r = simulate(scenario, vehicle, gains, wind=wind)
                rmse = "-" if r.metrics is None else f"{100 * r.metrics.rmse_plane:.2f}"
                cells.append(f"{label}: {r.status}, {rmse}, {r.flight.saturation_s[0]:.2f}")
            print(f"  [{box[0]:g}, {box[1]:g}] deg: " + "; ".join(cells))
        finally:
            gains_module.SUPPORT_CONSTRAINTS = chosen

    r = simulate(fig8, QDRONE, flight_gains(QDRONE)[0])
    t = r.flight.t
    window = (t >= r.scenario.lead_s) & (t <= r.scenario.lead_s + 8.0)
    err = [r.flight.column(f"true_{a}")[window] - r.flight.column(f"{a}_ref")[window]
           for a in ("x", "y")]  # fmt: skip
    true_rmse = float(np.sqrt(np.mean(err[0] ** 2 + err[1] ** 2)))
    logged = r.metrics.rmse_plane if r.metrics else float("nan")
    print(f"\nFlight 1 RMSE on the logged position {100 * logged:.2f} cm, "
          f"on the true one {100 * true_rmse:.2f} cm")  # fmt: skip

    print("\nsteps (1 m in x, then y, then 0.5 m in z), lowest true altitude before the z step:")
    set_one, _ = flight_gains(QDRONE)
    for limit in (35.0, 0.0):
        r = simulate(build_scenario("steps"), QDRONE, set_one, tilt_limit_deg=limit)
        t, z = r.flight.t, r.flight.column("true_z")
        dip = 1.0 - float(z[(t > 1.0) & (t < 11.0)].min())
        print(
            f"  tilt limit {limit:g} deg: {r.status}, dip {100 * dip:.1f} cm, "
            f"rotors saturated {r.flight.saturation_s[0]:.2f} s"
        )


if __name__ == "__main__":
    main()
    checks()
    choices()
