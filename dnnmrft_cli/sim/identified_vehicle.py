"""A simulated vehicle whose hover linearisation is the identified loops (vehicle_from_loops).

The seed flies its "nonlinear simulation model utilising the parameters acquired from
DNN-MRFT". Each loop's process fixes some of the vehicle's physical parameters,
inverting :meth:`~dnnmrft_cli.sim.vehicle.Vehicle.linear_parameters`, with the mass, the
moment arms and the yaw coefficient taken from the base vehicle (a preset or a vehicle
file: what an identification cannot see), and the rotors' full thrust ``f4`` too:

* altitude: nothing. An altitude test runs well above ``1 / T1``, where the loop looks
  like ``f4 / (m s^2)`` and the identified ``K = f4 / d_z`` and ``T1 = m / d_z`` trade
  against ``T_prop`` (the QDrone sample's altitude comes out with ``K`` 3.7 times below
  the preset's and ``T1`` 5 times below); a vertical drag derived from them acts in
  body axes, so on a tilted vehicle it pushes sideways (the payload sample's ``d_z``
  would be 16 times the preset's and tip the figure-eight over). The thrust and the
  vertical drag stay the base vehicle's, with a note where the identified altitude
  differs from the vehicle's;
* roll, pitch, yaw ``K = f4 l / lambda``, ``T1 = J / lambda``: each axis's rotational
  drag and inertia;
* x, y ``K = g m / (a_g d)``, ``T2 = m_lat / d``: each axis's drag, and the lateral mass
  (one for both axes: the mean where both are identified);
* the motor time constant ``T_prop`` is roll's (else pitch's, else altitude's); the
  inner delay ``tau`` (roll's, else pitch's) is the loop as its controller flew it, the
  hold's half period included (:func:`~dnnmrft_cli.training.flights.as_flown`);
  the simulator holds its commands too, so the vehicle's own delay is ``tau`` less half
  an inner period (at least 0), split into the attitude measurement delay (the base's,
  at most that) and the motor delay; the lateral delay ``tau`` (x's and
  y's mean) is the position delay less the attitude delay.

A loop not identified keeps the base vehicle's process (its note says so). The vehicle's
structure shares some parameters between loops (one motor, one lateral mass, one pair
of delays), so an identified value a shared parameter cannot honour is reported in the
notes with the value the vehicle has (more than :data:`NOTE_TOLERANCE` apart).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import replace
from typing import TypeVar

from dnnmrft_cli.errors import PhysicalRangeError, SpecError
from dnnmrft_cli.loops import LOOP_NAMES, loop_named
from dnnmrft_cli.plant.models import InnerProcess, LateralProcess
from dnnmrft_cli.sim.vehicle import GRAVITY, GRAVITY_ESTIMATE, LinearParameters, Vehicle

__all__ = ["IDENTIFIABLE_LOOPS", "NOTE_TOLERANCE", "vehicle_from_loops"]

#: The loops a vehicle is built from: all of them.
IDENTIFIABLE_LOOPS = LOOP_NAMES
#: Relative difference between an identified parameter and the vehicle's that is noted.
NOTE_TOLERANCE = 0.01

Process = InnerProcess | LateralProcess


def _first(processes: Mapping[str, Process], loops: tuple[str, ...]) -> InnerProcess | None:
    """The first of the inner ``loops`` identified."""
    for loop in loops:
        found = processes.get(loop)
        if isinstance(found, InnerProcess):
            return found
    return None


_P = TypeVar("_P", InnerProcess, LateralProcess)


def _of_kind(
    processes: Mapping[str, Process], loop: str, base: LinearParameters, kind: type[_P]
) -> _P:
    """The identified process of ``loop`` (else the base's), of the model ``kind``."""
    found = processes.get(loop, base.loop(loop))
    if not isinstance(found, kind):
        names = "K, T_prop, T1, tau" if kind is InnerProcess else "K, T2, tau"
        msg = f"the {loop} loop needs a {kind.__name__} ({names})"
        raise PhysicalRangeError(msg)
    return found


def _gaps(vehicle: Vehicle, processes: Mapping[str, Process], hold: float) -> list[str]:
    """Notes where the vehicle's linearisation misses an identified parameter.

    The inner loops' delays are compared as flown (``hold`` added).
    """
    lin = vehicle.linear_parameters()
    notes = []
    for loop, process in processes.items():
        own = lin.loop(loop).to_dict()
        if not loop_named(loop).is_lateral:
            own["tau"] = float(own["tau"]) + hold
        for key, value in process.to_dict().items():
            if key == "kind" or not isinstance(value, int | float):
                continue
            have = float(own[key])
            scale = max(abs(float(value)), 1e-3 if key in ("tau", "T_prop") else 1e-12)
            if abs(have - float(value)) > NOTE_TOLERANCE * scale:
                notes.append(
                    f"{loop}: identified {key} {float(value):.4g}, the vehicle has {have:.4g} "
                    "(a parameter shared with other loops)"
                )
    return notes


def _canonical(processes: Mapping[str, Process]) -> dict[str, Process]:
    """``processes`` keyed by canonical loop names; two for one loop are refused."""
    out: dict[str, Process] = {}
    for key, process in processes.items():
        name = loop_named(key).name
        if name in out:
            msg = f"two processes of the {name} loop (one given as '{key}')"
            raise SpecError(msg)
        out[name] = process
    return out


def vehicle_from_loops(
    base: Vehicle, processes: Mapping[str, Process], name: str | None = None
) -> tuple[Vehicle, tuple[str, ...]]:
    """``base`` rebuilt so that its hover linearisation is ``processes`` (module docstring).

    ``processes`` maps loop names or aliases (:data:`IDENTIFIABLE_LOOPS`) to identified
    processes; a name that is no loop is an :class:`~dnnmrft_cli.errors.UnknownLoopError`.
    Returns the vehicle and its notes (loops kept from the base, shared parameters).
    """
    processes = _canonical(processes)
    lin = base.linear_parameters()
    notes = [
        f"{loop}: not identified; the {base.name} vehicle's own process is flown"
        for loop in IDENTIFIABLE_LOOPS
        if loop not in processes
    ]
    _of_kind(processes, "altitude", lin, InnerProcess)  # checked only: module docstring
    roll = _of_kind(processes, "roll", lin, InnerProcess)
    pitch = _of_kind(processes, "pitch", lin, InnerProcess)
    yaw = _of_kind(processes, "yaw", lin, InnerProcess)
    x = _of_kind(processes, "x", lin, LateralProcess)
    y = _of_kind(processes, "y", lin, LateralProcess)
    mass = base.mass_kg
    f4 = 4.0 * base.max_rotor_thrust_n
    d_z = base.drag_n_s_m[2]
    lam = [f4 * arm / float(p.K) for arm, p in ((base.arm_roll_m, roll), (base.arm_pitch_m, pitch))]
    lam.append(f4 * base.yaw_coefficient_m / float(yaw.K))
    inertia = (float(roll.T1) * lam[0], float(pitch.T1) * lam[1], float(yaw.T1) * lam[2])
    d_x, d_y = (GRAVITY * mass / (GRAVITY_ESTIMATE * float(p.K)) for p in (x, y))
    lateral = [p for loop, p in {"x": x, "y": y}.items() if loop in processes] or [x, y]
    drags = {id(x): d_x, id(y): d_y}
    m_lat = sum(float(p.T2) * drags[id(p)] for p in lateral) / len(lateral)
    motor = _first(processes, ("roll", "pitch", "altitude")) or roll
    attitude = _first(processes, ("roll", "pitch"))
    hold = 0.5 / base.inner_hz if attitude is not None else 0.0
    tau_in = max(float((attitude or roll).tau) - hold, 0.0)
    tau_out = sum(float(p.tau) for p in lateral) / len(lateral)
    attitude_delay = min(base.attitude_delay_s, tau_in)
    vehicle = replace(
        base,
        name=name or f"{base.name}-identified",
        lateral_mass_kg=m_lat,
        inertia_kg_m2=inertia,
        motor_time_constant_s=float(motor.T_prop),
        motor_delay_s=tau_in - attitude_delay,
        attitude_delay_s=attitude_delay,
        position_delay_s=tau_out + attitude_delay,
        drag_n_s_m=(d_x, d_y, d_z),
        rotational_drag_n_m_s=(lam[0], lam[1], lam[2]),
    )
    notes += _gaps(vehicle, processes, hold)
    return vehicle, tuple(notes)
