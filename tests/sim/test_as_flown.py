"""The simulator's own controllers against the margins the tool computes for them.

The QDrone's attitude PD runs at 500 Hz on the measured rate (:meth:`Vehicle.controllers`).
Its roll gains scaled by the gain margin of the loop as flown put the nonlinear simulator
on its stability boundary: a forced oscillation at the phase crossover settles at 0.95 of
the margin and grows at 1.05. The continuous loop promises twice that margin.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from dnnmrft_cli.plant.controller import PidGains
from dnnmrft_cli.sim.flight import Excitation, fly
from dnnmrft_cli.sim.gains import flight_gains
from dnnmrft_cli.sim.trajectories import Hover
from dnnmrft_cli.sim.vehicle import PRESETS
from dnnmrft_cli.tuning.loop import GriddedLoop
from dnnmrft_cli.tuning.margins import stability_margins

QUIET = replace(
    PRESETS["qdrone"], attitude_noise_rad=0.0, rate_noise_rad_s=0.0, position_noise_m=0.0,
    velocity_noise_m_s=0.0,
)  # fmt: skip


def _growth(gains, factor, margins) -> float:
    """Roll amplitude in the last second over that in the second second of the flight."""
    k = factor * margins.gain_margin
    scaled = replace(gains, roll=PidGains(k * gains.roll.kp, 0.0, k * gains.roll.kd))
    excitation = Excitation("roll", (0.002,), (margins.phase_crossover_rad_s,), 0.5)
    flight = fly([QUIET], scaled, Hover((0.0, 0.0, 1.0), 4.0), lead_s=0.0, tail_s=0.0,
                 mrft=excitation)  # fmt: skip
    assert flight.status == ["ok"]
    roll, t = flight.column("true_roll"), flight.t
    return float(np.abs(roll[t > 3.0]).max() / np.abs(roll[(t > 1.0) & (t < 2.0)]).max())


def test_the_gain_margin_as_flown_is_the_simulators_stability_boundary():
    gains, _ = flight_gains(QUIET, as_flown=True)
    roll = QUIET.linear_parameters().loop("roll")
    flown = stability_margins(GriddedLoop(roll, controller=QUIET.controllers()["roll"]), gains.roll)
    continuous = stability_margins(GriddedLoop(roll), gains.roll)
    assert continuous.gain_margin > 1.8 * flown.gain_margin  # the hold and sampling count
    assert _growth(gains, 0.95, flown) < 1.0
    assert _growth(gains, 1.05, flown) > 1.5


def test_the_vehicles_controllers_are_its_rates_on_measured_derivatives():
    controllers = QUIET.controllers()
    assert controllers["roll"].rate_hz == QUIET.inner_hz
    assert controllers["y"].rate_hz == QUIET.outer_hz
    assert {c.derivative for c in controllers.values()} == {"measured"}
