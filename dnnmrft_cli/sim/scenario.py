"""Scenarios of :func:`~dnnmrft_cli.sim.simulate`: what to fly.

Scenarios (:data:`~dnnmrft_cli.sim.options.SCENARIOS`): ``hover`` (hold a point),
``mrft`` (an MRFT test of one loop from hover), ``figure8`` (seed Eq. TrajGen), ``steps``
(position steps) and ``waypoints`` (a CSV of timed waypoints). Sizes the user controls
(the flight's length, the number of laps) are checked before anything is built.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from dnnmrft_cli.errors import ResourceLimitError, SpecError
from dnnmrft_cli.loops import loop_named
from dnnmrft_cli.mrft.law import MrftParameters
from dnnmrft_cli.sim.flight import Fan, MrftInjection, Wind
from dnnmrft_cli.sim.options import DEFAULTS, MAX_FLIGHT_S, RANGES, SCENARIOS, check_range, tag
from dnnmrft_cli.sim.trajectories import (
    FigureEight,
    Hover,
    Steps,
    Trajectory,
    Waypoints,
    dense_sample,
)

__all__ = [
    "MAX_FLIGHT_S",
    "SCENARIOS",
    "WIND_MODELS",
    "Scenario",
    "build_scenario",
    "make_wind",
    "mrft_parameters",
]

WIND_MODELS = ("steady", "gusty", "fans")
#: Default flight length of the hover scenario [s] (an MRFT test's: ``Loop.mrft_s``).
HOVER_S = 11.0
#: Hover before and after an MRFT test [s].
MRFT_MARGIN_S = 2.0
_HOVER_LEAD_S = 1.0


@dataclass(frozen=True)
class Scenario:
    """What to fly: a trajectory, its lead-in and tail, and MRFT tests (flight time)."""

    name: str
    trajectory: Trajectory
    lead_s: float = 2.0
    tail_s: float = 2.0
    mrft: tuple[MrftInjection, ...] = ()
    #: Default tilt limit [deg] of this scenario (0: none, the seed's law).
    tilt_limit_deg: float = 0.0

    @property
    def duration_s(self) -> float:
        """Whole flight [s]."""
        return self.lead_s + self.trajectory.duration_s + self.tail_s


def mrft_parameters(
    loop: str, h: float | None = None, beta: float = DEFAULTS.beta
) -> MrftParameters:
    """The MRFT law for ``loop`` (defaults: the loop's ``mrft_h``, the seed's beta -0.73).

    The extremum confirmation samples are the loop's ``confirm_samples``
    (:mod:`dnnmrft_cli.loops`). ``h`` must fit the command: below the loop's
    ``command_limit``, 0.5 for the normalised torque and thrust commands (a rotor command
    spans 0 to 1), 5 m/s^2 for x and y.
    """
    found = loop_named(loop)
    h = found.mrft_h if h is None else h
    limit = found.command_limit
    if not (math.isfinite(h) and 0.0 < h < limit):
        msg = (
            f"the {found.name} MRFT amplitude h must be in (0, {limit:g}) "
            f"{found.command_unit}, not {h:g}"
        )
        raise tag(SpecError(msg), "h")
    return MrftParameters(beta=beta, h=h, confirm_samples=found.confirm_samples)


def build_scenario(
    name: str,
    *,
    loop: str = DEFAULTS.loop,
    size: tuple[float, float] = DEFAULTS.size_m,
    lap_s: float = DEFAULTS.lap_s,
    laps: int = DEFAULTS.laps,
    plane: str = DEFAULTS.plane,
    waypoints: str | Path | None = DEFAULTS.waypoints,
    duration_s: float | None = DEFAULTS.duration_s,
    mrft_h: float | None = DEFAULTS.h,
    mrft_beta: float = DEFAULTS.beta,
) -> Scenario:
    """The scenario ``name`` (:data:`SCENARIOS`) with its options.

    ``duration_s`` is the whole flight of ``hover`` and ``mrft`` (their log is that long);
    other scenarios take their length from the trajectory. Flights longer than
    :data:`MAX_FLIGHT_S` are refused before the trajectory is built.
    """
    centre = (0.0, 0.0, 1.5) if plane == "yz" else (0.0, 0.0, 1.0)
    if name == "figure8":
        check_range("lap_s", lap_s)
        check_range("laps", laps)
        _check_length(laps * lap_s + 4.0, "laps")
    scenario = _scenario(name, loop, size, lap_s, laps, plane, centre, waypoints,
                         duration_s, mrft_h, mrft_beta)  # fmt: skip
    _check_length(scenario.duration_s, "duration_s" if name in ("hover", "mrft") else None)
    lowest = float(dense_sample(scenario.trajectory, 1e-2).p[:, 2].min())
    if lowest <= 0.0:
        msg = f"the reference goes down to z = {lowest:.2f} m, into the ground (z = 0)"
        raise SpecError(msg)
    return scenario


def _check_length(duration_s: float, option: str | None) -> None:
    if duration_s > MAX_FLIGHT_S:
        msg = (
            f"a {duration_s:.0f} s flight is longer than the {MAX_FLIGHT_S:.0f} s the "
            "simulator holds"
        )
        err = ResourceLimitError(msg)
        raise tag(err, option) if option else err


def _length(key: str, duration_s: float | None, default: float) -> float:
    """The flight length of a hover or MRFT scenario, checked against ``RANGES[key]``."""
    if duration_s is None:
        return default
    _, high, _, what = RANGES[key]
    if isinstance(duration_s, bool) or not isinstance(duration_s, int | float):
        msg = f"{what} must be a number of seconds, not {duration_s!r}"
        raise SpecError(msg)
    if math.isfinite(duration_s) and duration_s > high:
        _check_length(duration_s, "duration_s")
    return float(check_range(key, duration_s))


def _scenario(
    name: str,
    loop: str,
    size: tuple[float, float],
    lap_s: float,
    laps: int,
    plane: str,
    centre: tuple[float, float, float],
    waypoints: str | Path | None,
    duration_s: float | None,
    mrft_h: float | None,
    mrft_beta: float,
) -> Scenario:
    if name == "hover":
        total = _length("hover_s", duration_s, HOVER_S)
        return Scenario(name, Hover((0.0, 0.0, 1.0), total - _HOVER_LEAD_S), _HOVER_LEAD_S, 0.0)
    if name == "mrft":
        found = loop_named(loop)
        total = _length("mrft_s", duration_s, found.mrft_s)
        params = mrft_parameters(found.name, mrft_h, mrft_beta)
        test = MrftInjection(found.name, params, MRFT_MARGIN_S, total - MRFT_MARGIN_S)
        return Scenario(name, Hover((0.0, 0.0, 1.0), total), 0.0, 0.0, (test,))
    if name == "figure8":
        traj = FigureEight(size[0], size[1], lap_s, laps, plane, centre)
        return Scenario(name, traj, 2.0, 2.0)
    if name == "steps":
        # a 1 m step asks the seed's outer PD (kp ~ 60 /s^2) for ~60 m/s^2: without a
        # tilt limit the rotors saturate and the vehicle dips 39 cm; 35 deg, as flight
        # stacks limit it (PX4's default is 45 deg), keeps the response a step response
        return Scenario(name, Steps(), 1.0, 2.0, tilt_limit_deg=35.0)
    if name == "waypoints":
        if waypoints is None:
            msg = "the waypoints scenario needs a waypoint file (CSV: t,x,y,z[,yaw])"
            raise tag(SpecError(msg), "waypoints")
        return Scenario(name, Waypoints.from_csv(waypoints), 2.0, 2.0)
    msg = f"unknown scenario '{name}' (scenarios: {', '.join(SCENARIOS)})"
    raise SpecError(msg)


def make_wind(speed: float, model: str = "steady", direction_deg: float = 0.0) -> Wind:
    """Wind of ``speed`` [m/s] blowing toward ``direction_deg`` (0 = +x, 90 = +y).

    ``steady``: uniform; ``gusty``: the same mean with Dryden-type gusts of 20 %
    intensity and 5 m length scale; ``fans``: the seed's two lateral fan jets, 3 m
    upwind of the origin, 1.5 m apart, 0.6 m jet radius, ``speed`` on their axes.
    """
    if model not in WIND_MODELS:
        msg = f"unknown wind model '{model}' (models: {', '.join(WIND_MODELS)})"
        raise SpecError(msg)
    check_range("wind_m_s", speed)
    if not math.isfinite(direction_deg):
        msg = f"the wind direction must be a finite angle, not {direction_deg}"
        raise SpecError(msg)
    a = math.radians(direction_deg)
    d = (math.cos(a), math.sin(a), 0.0)
    if model == "fans":
        side = (-d[1], d[0], 0.0)
        fans = tuple(
            Fan(
                centre=(-3.0 * d[0] + o * side[0], -3.0 * d[1] + o * side[1], 1.0),
                direction=d,
                speed=speed,
                radius_m=0.6,
            )
            for o in (-0.75, 0.75)
        )
        return Wind(fans=fans)
    mean = (speed * d[0], speed * d[1], 0.0)
    return Wind(mean=mean, gust_intensity=0.2 if model == "gusty" else 0.0)
