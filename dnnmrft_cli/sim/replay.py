"""Replay a logged flight on the nonlinear simulator: :func:`replay` (``dnnmrft replay``).

Did the identified model predict the flight? The reference trajectory the log flew
(:class:`~dnnmrft_cli.sim.logged_reference.LoggedTrajectory`) is flown again by the
simulator, on the vehicle given (``dnnmrft replay`` builds it from the workspace's
identified loops, :func:`~dnnmrft_cli.sim.identified_vehicle.vehicle_from_loops` on the
``qdrone`` preset) with the tunings given (the workspace's, or the files named; loops
without gains are tuned on the vehicle). Measured and simulated tracking are
computed alike over the window where the reference moves (the seed's RMSE, ``CE_avg``
and ``CE_max``, Table OACexps, in the plane the reference spans most), beside the
simulation-to-flight discrepancy per axis: the RMSE between the measured and the
simulated positions and angles at the log's samples.

What-ifs (``gm``, ``structure``, ``wind``) fly the same reference once more, with the
identified loops re-tuned under those constraints and in that wind: the tracking
predicted for a tuning before it is flown.

The heading is held at the measured yaw where the replay starts: a log's ``yaw_ref``
is the attitude loop's set-point (the yaw of the commanded attitude, which leaves the
heading while the vehicle tilts), not the trajectory's heading.

The flight starts :data:`LEAD_S` before the reference moves (or at the log's first
reference sample), hovering at the reference, and ends :data:`TAIL_S` after it stops.
The result keeps the series for display (at most :data:`MAX_SERIES_POINTS` samples:
decimated for display, never for the metrics); ``dnnmrft replay`` stores it in the
workspace (``replay.json``) as ``dnnmrft.replay/1``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dnnmrft_cli.errors import NothingUsableError, SpecError
from dnnmrft_cli.logs.base import Channel
from dnnmrft_cli.logs.log_file import LogReference, log_reference
from dnnmrft_cli.progress import Steps
from dnnmrft_cli.serialise import Result, jsonable
from dnnmrft_cli.sim.flight import Flight, FlightGains, Wind
from dnnmrft_cli.sim.gains import Tunings, flight_gains
from dnnmrft_cli.sim.logged_reference import LoggedTrajectory, moving_window
from dnnmrft_cli.sim.metrics import TrackingMetrics, tracking_metrics
from dnnmrft_cli.sim.vehicle import Vehicle

__all__ = ["REPLAY_SCHEMA", "AxisErrors", "Replay", "ReplaySeries", "WhatIf", "replay"]

REPLAY_SCHEMA = "dnnmrft.replay/1"
#: Flight before the reference starts moving [s] (the vehicle settles at hover).
LEAD_S = 2.0
#: Flight after the reference stops [s].
TAIL_S = 1.0
#: Most samples of each stored series (display only).
MAX_SERIES_POINTS = 20_000
#: The base vehicle the identified loops are applied to.
BASE_VEHICLE = "qdrone"
_POSITIONS = ("x", "y", "z")
_ANGLES = ("roll", "pitch", "yaw")
_REFERENCE = ("x_ref", "y_ref", "z_ref")
_VELOCITY_REFERENCE = ("vx_ref", "vy_ref", "vz_ref")
_ACCELERATION_REFERENCE = ("ax_ref", "ay_ref", "az_ref")

Array = NDArray[np.float64]


@dataclass(frozen=True)
class AxisErrors(Result):
    """RMSE between the measured and the simulated flight, per axis ([m], [rad])."""

    x: float
    y: float
    z: float
    roll: float | None
    pitch: float | None
    yaw: float | None


@dataclass(frozen=True)
class WhatIf(Result):
    """One what-if flight: what changed, the gains flown and the tracking predicted."""

    label: str
    gm: float | None
    structure: str | None
    wind_m_s: float | None
    gains: FlightGains
    status: str
    metrics: TrackingMetrics | None


@dataclass(frozen=True)
class ReplaySeries(Result):
    """The flight and its replay at the log's position samples, for display.

    ``t`` [s, log time]; ``reference``, ``measured``, ``simulated`` positions ``(n, 3)``
    [m]; ``measured_angles``, ``simulated_angles`` ``(n, 3)`` roll, pitch, yaw [rad]
    (NaN where the log has none).
    """

    t: Array
    reference: Array
    measured: Array
    simulated: Array
    measured_angles: Array
    simulated_angles: Array

    def __post_init__(self) -> None:
        """Refuse series of other shapes (:class:`ValueError` naming the field).

        ``t`` one finite time per sample; every other series one row of three per
        sample (``(0,)`` accepted for none, as an empty list reads).
        """
        t = np.asarray(self.t)
        if t.ndim != 1:
            msg = f"t has shape {t.shape}; expected a list of times [s]"
            raise ValueError(msg)
        if not np.all(np.isfinite(t)):
            msg = "t holds times that are not finite (null or Infinity)"
            raise ValueError(msg)
        n = t.size
        for name in ("reference", "measured", "simulated", "measured_angles",
                     "simulated_angles"):  # fmt: skip
            shape = np.shape(getattr(self, name))
            if shape != (n, 3) and not (n == 0 and shape == (0,)):
                msg = f"{name} has shape {shape}; expected {n} rows of 3 numbers, one per time in t"
                raise ValueError(msg)


@dataclass(frozen=True)
class Replay(Result):
    """``dnnmrft.replay/1``: a logged flight beside its replay (module docstring)."""

    SCHEMA = REPLAY_SCHEMA

    log: LogReference
    vehicle: str
    vehicle_source: str
    window_s: tuple[float, float]
    plane_axes: tuple[int, int]
    status: str
    measured: TrackingMetrics
    simulated: TrackingMetrics | None
    discrepancy: AxisErrors | None
    gains: FlightGains
    gain_sources: Mapping[str, str]
    reference_source: Mapping[str, str]
    what_ifs: tuple[WhatIf, ...] = ()
    notes: tuple[str, ...] = ()
    warnings: tuple[str, ...] = ()
    series: ReplaySeries | None = field(default=None, metadata={"json": False}, repr=False)

    def __post_init__(self) -> None:
        """Refuse a plane that is not two of the axes x, y, z (:class:`ValueError`)."""
        a, b = self.plane_axes
        if not (0 <= a <= 2 and 0 <= b <= 2 and a != b):
            msg = f"field plane_axes: [{a}, {b}] are not two different axes among 0, 1, 2 (x, y, z)"
            raise ValueError(msg)

    def to_dict(self, series: bool = False) -> dict[str, Any]:
        """The ``dnnmrft.replay/1`` object (``series``: with the stored series)."""
        out = super().to_dict()
        if series and self.series is not None:
            out["series"] = jsonable(self.series)
        return out


# --------------------------------------------------------------------------- the log


def _channels(inspection: Any) -> dict[str, Channel]:  # noqa: ANN401 - an Inspection
    return {c.name: c for c in inspection.channels}


def _reference(channels: Mapping[str, Channel], path: str) -> tuple[Array, Array]:
    """Reference times and positions ``(n, 3)``, on ``x_ref``'s times."""
    missing = [name for name in _REFERENCE if name not in channels]
    if missing or any(name not in channels for name in _POSITIONS):
        what = ", ".join(missing) if missing else "the measured position (x, y, z)"
        found = ", ".join(sorted(channels)) or "none"
        msg = (
            f"{path} has no position reference to replay ({what} missing; channels found: {found})"
        )
        raise NothingUsableError(msg)
    t = _common_times(channels, _REFERENCE)
    return t, np.column_stack([_on(channels[name], t) for name in _REFERENCE])


def _common_times(channels: Mapping[str, Channel], names: Sequence[str]) -> Array:
    """The times at which every one of ``names`` has a sample.

    A reader drops the samples of a set-point that is absent (NaN: PX4's "this axis is
    not controlled"), so that one axis's times can hold gaps another's has not; the axes
    are taken together only where all were logged, never interpolated across a gap.
    """
    t = np.asarray(channels[names[0]].t, dtype=float)
    for name in names[1:]:
        t = t[np.isin(t, np.asarray(channels[name].t, dtype=float))]
    return t


def _heading(channels: Mapping[str, Channel], t0: float) -> float:
    """The measured yaw at ``t0`` [rad] (0 without a yaw channel): the heading flown."""
    yaw = channels.get("yaw")
    if yaw is None or yaw.samples < 1:
        return 0.0
    return float(np.interp(t0, yaw.t, np.unwrap(yaw.values)))


def _on(channel: Channel, t: Array) -> Array:
    """``channel`` at times ``t`` (linear interpolation; its own samples where they match)."""
    if channel.t.size == t.size and np.array_equal(channel.t, t):
        return np.asarray(channel.values, dtype=float)
    return np.interp(t, channel.t, channel.values)


def _span(t: Array, p: Array) -> tuple[tuple[float, float], NDArray[np.bool_]]:
    """The moving window and the reference samples the flight covers."""
    start, end = moving_window(t, p)
    keep = (t >= start - LEAD_S - 1e-9) & (t <= end + TAIL_S + 1e-9)
    return (start, end), keep


def _plane(p: Array) -> tuple[int, int]:
    """The two axes the reference spans most (x, y for a hover)."""
    extent = np.ptp(p, axis=0) if p.size else np.zeros(3)
    if not np.any(extent > 1e-6):
        return (0, 1)
    a, b = sorted(int(i) for i in np.argsort(-extent, kind="stable")[:2])
    return (a, b)


# --------------------------------------------------------------------------- flights


def _fly(
    trajectory: LoggedTrajectory,
    vehicle: Vehicle,
    gains: FlightGains,
    wind: Wind | None,
    seed: int,
    steps: Steps | None = None,
    label: str = "flying the replay",
) -> Flight:
    from dnnmrft_cli.sim.flight import fly

    return fly(
        [vehicle], gains, trajectory, lead_s=0.0, tail_s=0.0, wind=wind, seed=seed,
        steps=steps, label=label,
    )  # fmt: skip


@dataclass(frozen=True)
class _Window:
    """The log's position samples, those while the reference moves, the reference there."""

    trajectory: LoggedTrajectory
    t: Array
    inside: NDArray[np.bool_]
    reference: Array
    plane: tuple[int, int]

    def on_flight(self, flight: Flight, names: Sequence[str]) -> Array:
        """Columns ``names`` of the flight at the log's times (NaN outside it)."""
        times = flight.t + self.trajectory.t0
        out = np.full((self.t.size, len(names)), np.nan)
        for j, name in enumerate(names):
            values = flight.column(name)
            good = np.isfinite(values)
            if int(np.count_nonzero(good)) >= 2:
                out[:, j] = np.interp(self.t, times[good], values[good], left=np.nan, right=np.nan)
        return out

    def tracking(self, p: Array) -> TrackingMetrics | None:
        """The seed's metrics of positions ``p`` (at the log's times) while the reference moves."""
        t, q, r = self.t[self.inside], p[self.inside], self.reference[self.inside]
        good = np.all(np.isfinite(q), axis=1) & np.all(np.isfinite(r), axis=1)
        if int(np.count_nonzero(good)) < 2:
            return None
        curve = self.trajectory.curve()
        return tracking_metrics(t[good], q[good], r[good], curve=curve, plane_axes=self.plane)


def _rms(values: Array) -> float | None:
    good = values[np.isfinite(values)]
    return float(math.sqrt(np.mean(good * good))) if good.size else None


def _discrepancy(measured: Array, simulated: Array, angles: Array, sim_angles: Array) -> AxisErrors:
    d = simulated - measured
    wrapped = (sim_angles - angles + np.pi) % (2 * np.pi) - np.pi
    pos = [_rms(d[:, j]) for j in range(3)]
    ang = [_rms(wrapped[:, j]) for j in range(3)]
    return AxisErrors(
        x=float(pos[0] or 0.0), y=float(pos[1] or 0.0), z=float(pos[2] or 0.0),
        roll=ang[0], pitch=ang[1], yaw=ang[2],
    )  # fmt: skip


def _what_if(
    window: _Window,
    vehicle: Vehicle,
    flown: FlightGains,
    changes: tuple[float | None, str | None, float | None],
    seed: int,
    steps: Steps | None = None,
) -> WhatIf:
    """The same reference flown with the loops re-tuned (``gm``, ``structure``) in a wind."""
    from dnnmrft_cli.sim.scenario import make_wind

    gm, structure, wind_m_s = changes
    gains = flown
    if gm is not None or structure is not None:
        # The vehicle's linearisation is the identified loops: re-tuned on it.
        gains, _ = flight_gains(
            vehicle, (), lateral_structure=structure or "pd-pd", min_gain_margin=gm
        )
    wind = None if wind_m_s is None else make_wind(wind_m_s)
    flight = _fly(window.trajectory, vehicle, gains, wind, seed, steps, "flying the what-if")
    status = flight.status[0]
    parts = [f"GM >= {gm:g}"] if gm is not None else []
    parts += [structure] if structure is not None else []
    parts += [f"wind {wind_m_s:g} m/s"] if wind_m_s is not None else []
    metrics = window.tracking(window.on_flight(flight, _POSITIONS)) if status == "ok" else None
    return WhatIf(", ".join(parts), gm, structure, wind_m_s, gains, status, metrics)


def _derivative(
    channels: Mapping[str, Channel], names: tuple[str, str, str], what: str
) -> tuple[tuple[Array, Array] | None, str, list[str]]:
    """A logged velocity or acceleration reference, where all three axes are logged."""
    present = [n for n in names if n in channels and channels[n].samples >= 2]
    if len(present) < 3:
        notes = []
        if present:
            notes.append(
                f"{', '.join(present)} logged without "
                f"{', '.join(n for n in names if n not in present)}: the {what} reference is "
                "derived from the reference positions"
            )
        return None, "derived from the reference positions", notes
    t = _common_times(channels, names)
    if t.size < 2:
        note = (
            f"{', '.join(names)} are never logged at the same times: the {what} reference is "
            "derived from the reference positions"
        )
        return None, "derived from the reference positions", [note]
    values = np.column_stack([_on(channels[n], t) for n in names])
    return (t, values), f"logged ({', '.join(names)})", []


def _window(
    channels: Mapping[str, Channel], path: str
) -> tuple[_Window, tuple[float, float], dict[str, str], list[str]]:
    """The trajectory to fly and the log's samples to compare, from the log's channels.

    Also where the velocity and acceleration references come from, with notes.
    """
    t_ref, p_ref = _reference(channels, path)
    moving, keep = _span(t_ref, p_ref)
    heading = _heading(channels, float(t_ref[keep][0]))
    velocity, v_source, notes = _derivative(channels, _VELOCITY_REFERENCE, "velocity")
    acceleration, a_source, more = _derivative(channels, _ACCELERATION_REFERENCE, "acceleration")
    trajectory = LoggedTrajectory.from_samples(
        t_ref[keep], p_ref[keep], np.full(int(np.count_nonzero(keep)), heading),
        velocity=velocity, acceleration=acceleration,
    )  # fmt: skip
    source = {"position": f"logged ({', '.join(_REFERENCE)})", "velocity": v_source,
              "acceleration": a_source}  # fmt: skip
    t = channels["x"].t
    inside = (t >= moving[0] - 1e-9) & (t <= moving[1] + 1e-9)
    reference = trajectory.sample(t - trajectory.t0).p
    window = _Window(trajectory, t, inside, reference, _plane(p_ref[keep]))
    return window, moving, source, notes + more


def _series(window: _Window, columns: Sequence[Array]) -> ReplaySeries:
    """The stored series over the replayed span, decimated to :data:`MAX_SERIES_POINTS`."""
    start = window.trajectory.t0
    span = (window.t >= start - 1e-9) & (window.t <= start + window.trajectory.duration_s + 1e-9)
    every = max(1, math.ceil(int(np.count_nonzero(span)) / MAX_SERIES_POINTS))
    kept = [
        np.asarray(c[span][::every], dtype=float) for c in (window.t, window.reference, *columns)
    ]
    return ReplaySeries(*kept)


def replay(
    log: str | Path,
    vehicle: Vehicle,
    *,
    vehicle_source: str = "given",
    tunings: Tunings = (),
    profile: str | None = None,
    gm: float | None = None,
    structure: str | None = None,
    wind_m_s: float | None = None,
    seed: int = 0,
    notes: Sequence[str] = (),
    steps: Steps | None = None,
) -> Replay:
    """Replay ``log``'s reference on ``vehicle`` and compare (module docstring).

    ``tunings`` are the gains to fly (loops without are tuned on the vehicle);
    ``vehicle_source`` says where the vehicle came from, ``notes`` what the caller found
    on the way (both go into the result). ``gm``, ``structure`` (``pd-pd``, ``pd-pid``)
    and ``wind_m_s`` ask for a what-if flight. ``steps`` hears of the reading and of each
    flight's seconds flown. Nothing is read but the log, nothing is written.

    Raises :class:`NothingUsableError` (the log has no reference), :class:`SpecError`
    (gains of another vehicle or loop, bad options).
    """
    from dnnmrft_cli.mrft.inspection import read_channels
    from dnnmrft_cli.sim.options import check_range

    if structure is not None and structure not in ("pd-pd", "pd-pid"):
        msg = f"the what-if structure is pd-pd or pd-pid (x, y), not '{structure}'"
        raise SpecError(msg)
    if wind_m_s is not None:
        check_range("wind_m_s", wind_m_s)
    flown, source, notes = vehicle, vehicle_source, list(notes)
    chosen, sources = flight_gains(flown, tunings)
    if not tunings:
        notes.append("no tuned gains given or in the workspace: every loop is tuned on the vehicle")
    read = read_channels(log, profile, steps=steps)
    notes += read.notes
    channels = _channels(read)
    window, moving, reference_source, more = _window(channels, str(log))
    notes += more
    flight = _fly(window.trajectory, flown, chosen, None, seed, steps)
    measured = np.column_stack([_on(channels[n], window.t) for n in _POSITIONS])
    nan = np.full(window.t.size, np.nan)
    angles = np.column_stack(
        [_on(channels[n], window.t) if n in channels else nan for n in _ANGLES]
    )
    simulated = window.on_flight(flight, _POSITIONS)
    sim_angles = window.on_flight(flight, _ANGLES)
    measured_metrics = window.tracking(measured)
    if measured_metrics is None:
        msg = f"{log}: the measured position has no samples while the reference moves"
        raise NothingUsableError(msg)
    status = flight.status[0]
    ok = status == "ok"
    inside = window.inside
    changes = (gm, structure, wind_m_s)
    asked = any(value is not None for value in changes)
    return Replay(
        log=log_reference(log),
        vehicle=flown.name,
        vehicle_source=source,
        window_s=moving,
        plane_axes=window.plane,
        status=status,
        measured=measured_metrics,
        simulated=window.tracking(simulated) if ok else None,
        discrepancy=_discrepancy(
            measured[inside], simulated[inside], angles[inside], sim_angles[inside]
        ) if ok else None,
        gains=chosen,
        gain_sources=dict(sources),
        reference_source=reference_source,
        what_ifs=(_what_if(window, flown, chosen, changes, seed, steps),) if asked else (),
        notes=tuple(notes),
        warnings=() if ok else (f"the simulated flight ended early: {status}",),
        series=_series(window, (measured, simulated, angles, sim_angles)),
    )  # fmt: skip
