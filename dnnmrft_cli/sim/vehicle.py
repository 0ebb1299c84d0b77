"""Multirotor vehicles for the nonlinear simulator (seed sections II-III).

A :class:`Vehicle` holds the physical parameters of the seed's model: the rigid body
(Eq. NEE-QCmodel), the thrust/torque mixing (Eq. motor_commands_to_force), one FOPTD
ESC/motor per rotor (Eq. actdyn), linear body drag, measurement delays and noise, and
the rates at which the physics, the inner loops, the outer loops and the position
sensor run. SI units throughout; commands are normalised (rotor command 1 = the rotor's
maximum thrust).

Command normalisation. The controller's collective command ``u_thrust`` and torque
commands ``u_roll``, ``u_pitch``, ``u_yaw`` mix into rotor commands
``c_i = u_thrust + s_phi,i u_roll + s_theta,i u_pitch + s_psi,i u_yaw`` with the sign
pattern of Eq. motor_commands_to_force, clipped to ``[0, 1]``; rotor ``i`` then makes
``f_max c_i`` after its FOPTD. So ``f_T = 4 f_max u_thrust`` and
``tau_phi = 4 l_phi f_max u_roll`` while no rotor saturates, and around hover:

* roll (pitch): ``K = 4 f_max l / lambda``, ``T1 = J / lambda``;
* yaw: ``K = 4 f_max c_tau / lambda_z``, ``T1 = J_z / lambda_z``;
* altitude (command ``u_thrust``): ``K = 4 f_max / d_z``, ``T1 = m / d_z``;
* lateral (command: acceleration [m/s^2], through the feedback linearisation):
  ``K = g m / (a_g d)``, ``T2 = m_lat / d``.

``m_lat`` is the translational inertia of the horizontal motion (``m`` unless the
identified lateral gain asks otherwise, see :meth:`Vehicle.from_identified`); ``a_g`` is
the controller's gravity estimate (9.79 m/s^2 in the seed), so ``K_out = T2 g / a_g``
(seed Table MRFT_OAC_results: K_out 1.1516 beside T2 1.1629). Delays: inner loops see
``motor_delay_s + attitude_delay_s``, altitude ``motor_delay_s + position_delay_s``.
The lateral model's delay is ``position_delay_s - attitude_delay_s``: its input, the
closed inner loop's output, is the *measured* tilt, which lags the tilt that moves the
vehicle by the attitude delay (so the two delays must satisfy ``position_delay_s >=
attitude_delay_s``).
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Any

from dnnmrft_cli.errors import PhysicalRangeError, ResourceLimitError, SpecError
from dnnmrft_cli.plant.digital import DigitalController
from dnnmrft_cli.plant.models import InnerProcess, LateralProcess
from dnnmrft_cli.serialise import Result

_Override = float | str | tuple[float, float, float]

__all__ = [
    "GRAVITY",
    "GRAVITY_ESTIMATE",
    "MAX_DELAY_S",
    "MAX_PHYSICS_HZ",
    "MIN_RATE_HZ",
    "PRESETS",
    "LinearParameters",
    "Vehicle",
    "load_vehicle",
    "preset",
]

#: Gravity of the simulated world [m/s^2].
GRAVITY = 9.81
#: The controller's estimate of gravity, ``a_g`` (seed: 9.79 m/s^2).
GRAVITY_ESTIMATE = 9.79
#: Fastest physics rate the simulator steps [Hz] (the QDrone's is 1 kHz).
MAX_PHYSICS_HZ = 20_000.0
#: Slowest rate of any part of the loop (physics, inner, outer, position sensor) [Hz].
MIN_RATE_HZ = 1.0
#: Longest motor or measurement delay [s].
MAX_DELAY_S = 1.0


@dataclass(frozen=True)
class LinearParameters(Result):
    """The vehicle's linearisation around hover, as DNN-MRFT would identify it.

    Attributes
    ----------
    roll, pitch, yaw, altitude : InnerProcess
        SOIPTD models from each loop's command to its output.
    x, y : LateralProcess
        Lateral models from commanded acceleration [m/s^2] to position [m].

    """

    roll: InnerProcess
    pitch: InnerProcess
    yaw: InnerProcess
    altitude: InnerProcess
    x: LateralProcess
    y: LateralProcess

    def loop(self, name: str) -> InnerProcess | LateralProcess:
        """The process of loop ``name`` (roll, pitch, yaw, altitude, x, y)."""
        process: InnerProcess | LateralProcess = getattr(self, name)
        return process


@dataclass(frozen=True, kw_only=True)
class Vehicle(Result):
    """Physical parameters of one multirotor (quadrotor, X mixing of the seed's matrix).

    Attributes
    ----------
    name : str
        Label.
    mass_kg : float
        Mass [kg] (what gravity pulls on).
    lateral_mass_kg : float
        Translational inertia of horizontal motion [kg]; ``mass_kg`` for a plain body.
    inertia_kg_m2 : tuple of float
        ``(J_x, J_y, J_z)`` [kg m^2].
    max_rotor_thrust_n : float
        Thrust of one rotor at command 1 [N].
    arm_roll_m, arm_pitch_m : float
        Moment arms ``l_phi``, ``l_theta`` [m] of Eq. motor_commands_to_force.
    yaw_coefficient_m : float
        ``k_tau / k_f`` [m]: reactive torque per unit thrust.
    motor_time_constant_s : float
        ``T_prop`` of the ESC/motor FOPTD [s].
    motor_delay_s : float
        Transport delay of the ESC/motor [s].
    drag_n_s_m : tuple of float
        Linear translational drag ``(d_x, d_y, d_z)`` in body axes [N s/m], on airspeed.
    rotational_drag_n_m_s : tuple of float
        Linear rotational drag ``(lambda_x, lambda_y, lambda_z)`` [N m s/rad].
    attitude_delay_s, position_delay_s : float
        Measurement delays of attitude/rates and of position/velocity [s].
    attitude_noise_rad, rate_noise_rad_s, position_noise_m, velocity_noise_m_s : float
        Standard deviations of white measurement noise.
    physics_hz, inner_hz, outer_hz, position_hz : float
        Rates of the physics, the inner loops (attitude), the outer loops (position and
        altitude) and the position sensor; each divides the physics rate, and the outer
        rate divides the inner rate.

    """

    name: str
    mass_kg: float
    lateral_mass_kg: float
    inertia_kg_m2: tuple[float, float, float]
    max_rotor_thrust_n: float
    arm_roll_m: float
    arm_pitch_m: float
    yaw_coefficient_m: float
    motor_time_constant_s: float
    motor_delay_s: float
    drag_n_s_m: tuple[float, float, float]
    rotational_drag_n_m_s: tuple[float, float, float]
    attitude_delay_s: float = 0.0
    position_delay_s: float = 0.0
    attitude_noise_rad: float = 0.0
    rate_noise_rad_s: float = 0.0
    position_noise_m: float = 0.0
    velocity_noise_m_s: float = 0.0
    physics_hz: float = 1000.0
    inner_hz: float = 500.0
    outer_hz: float = 250.0
    position_hz: float = 250.0

    def __post_init__(self) -> None:
        positive = {
            "mass_kg": self.mass_kg,
            "lateral_mass_kg": self.lateral_mass_kg,
            "max_rotor_thrust_n": self.max_rotor_thrust_n,
            "arm_roll_m": self.arm_roll_m,
            "arm_pitch_m": self.arm_pitch_m,
            "yaw_coefficient_m": self.yaw_coefficient_m,
            "motor_time_constant_s": self.motor_time_constant_s,
            **{f"inertia_kg_m2[{i}]": v for i, v in enumerate(self.inertia_kg_m2)},
            **{f"drag_n_s_m[{i}]": v for i, v in enumerate(self.drag_n_s_m)},
            **{f"rotational_drag_n_m_s[{i}]": v for i, v in enumerate(self.rotational_drag_n_m_s)},
            "physics_hz": self.physics_hz,
            "inner_hz": self.inner_hz,
            "outer_hz": self.outer_hz,
            "position_hz": self.position_hz,
        }
        for key, value in positive.items():
            if not (math.isfinite(value) and value > 0):
                msg = f"vehicle '{self.name}': {key} must be a positive number, not {value}"
                raise PhysicalRangeError(msg)
        non_negative = {
            "motor_delay_s": self.motor_delay_s,
            "attitude_delay_s": self.attitude_delay_s,
            "position_delay_s": self.position_delay_s,
            "attitude_noise_rad": self.attitude_noise_rad,
            "rate_noise_rad_s": self.rate_noise_rad_s,
            "position_noise_m": self.position_noise_m,
            "velocity_noise_m_s": self.velocity_noise_m_s,
        }
        for key, value in non_negative.items():
            if not (math.isfinite(value) and value >= 0):
                msg = f"vehicle '{self.name}': {key} must be >= 0, not {value}"
                raise PhysicalRangeError(msg)
        self._check_rates_and_delays()
        if self.position_delay_s < self.attitude_delay_s:
            msg = (
                f"vehicle '{self.name}': position_delay_s ({self.position_delay_s:g}) must be "
                f">= attitude_delay_s ({self.attitude_delay_s:g}) for the lateral model"
            )
            raise PhysicalRangeError(msg)
        if self.thrust_to_weight <= 1.0:
            msg = (
                f"vehicle '{self.name}': thrust-to-weight ratio {self.thrust_to_weight:.3g} "
                "cannot hover (needs > 1)"
            )
            raise PhysicalRangeError(msg)
        self.divisions()

    # -- rates ---------------------------------------------------------------------------
    def _check_rates_and_delays(self) -> None:
        """Rates within [MIN_RATE_HZ, MAX_PHYSICS_HZ], delays up to MAX_DELAY_S."""
        if self.physics_hz > MAX_PHYSICS_HZ:
            msg = (
                f"vehicle '{self.name}': physics_hz {self.physics_hz:g} is above the "
                f"{MAX_PHYSICS_HZ:g} Hz the simulator steps (valid: {MIN_RATE_HZ:g} to "
                f"{MAX_PHYSICS_HZ:g} Hz)"
            )
            raise ResourceLimitError(msg)
        for key in ("physics_hz", "inner_hz", "outer_hz", "position_hz"):
            value = getattr(self, key)
            if value < MIN_RATE_HZ:
                msg = (
                    f"vehicle '{self.name}': {key} {value:g} is below {MIN_RATE_HZ:g} Hz "
                    f"(valid: {MIN_RATE_HZ:g} Hz to physics_hz)"
                )
                raise PhysicalRangeError(msg)
        for key in ("motor_delay_s", "attitude_delay_s", "position_delay_s"):
            value = getattr(self, key)
            if value > MAX_DELAY_S:
                msg = (
                    f"vehicle '{self.name}': {key} {value:g} s is longer than the simulator "
                    f"takes (valid: 0 to {MAX_DELAY_S:g} s)"
                )
                raise PhysicalRangeError(msg)

    def divisions(self) -> tuple[int, int, int]:
        """Physics steps per inner tick, inner ticks per outer tick, steps per position sample.

        Raises :class:`PhysicalRangeError` if the rates do not divide each other.
        """

        def ratio(fast: float, slow: float, what: str) -> int:
            n = round(fast / slow)
            if n < 1 or abs(fast / slow - n) > 1e-9 * n:
                msg = f"vehicle '{self.name}': {what} must divide evenly ({fast:g} / {slow:g} Hz)"
                raise PhysicalRangeError(msg)
            return n

        return (
            ratio(self.physics_hz, self.inner_hz, "physics_hz / inner_hz"),
            ratio(self.inner_hz, self.outer_hz, "inner_hz / outer_hz"),
            ratio(self.physics_hz, self.position_hz, "physics_hz / position_hz"),
        )

    # -- derived quantities ----------------------------------------------------------------
    @property
    def thrust_to_weight(self) -> float:
        """All rotors at full command over the weight."""
        return 4.0 * self.max_rotor_thrust_n / (self.mass_kg * GRAVITY)

    @property
    def hover_command(self) -> float:
        """Collective command ``u_thrust`` that holds this vehicle at hover."""
        return self.mass_kg * GRAVITY / (4.0 * self.max_rotor_thrust_n)

    def controllers(self) -> dict[str, DigitalController]:
        """The controller each loop flies on here, by loop name.

        The inner loops (roll, pitch, yaw) at ``inner_hz``, altitude and x/y at
        ``outer_hz``, each on its measured rate (the simulator's PDs take the derivative
        from the sensed rates and velocities).
        """
        inner = DigitalController(self.inner_hz)
        outer = DigitalController(self.outer_hz)
        return {
            "roll": inner, "pitch": inner, "yaw": inner,
            "altitude": outer, "x": outer, "y": outer,
        }  # fmt: skip

    def linear_parameters(self) -> LinearParameters:
        """The hover linearisation (module docstring): what DNN-MRFT should identify."""
        f4 = 4.0 * self.max_rotor_thrust_n
        jx, jy, jz = self.inertia_kg_m2
        lx, ly, lz = self.rotational_drag_n_m_s
        dx, dy, dz = self.drag_n_s_m
        tp = self.motor_time_constant_s
        tau_att = self.motor_delay_s + self.attitude_delay_s

        def inner(k: float, t1: float, tau: float) -> InnerProcess:
            return InnerProcess(K=k, T_prop=tp, T1=t1, tau=tau)

        def lateral(d: float) -> LateralProcess:
            return LateralProcess(
                K=GRAVITY * self.mass_kg / (GRAVITY_ESTIMATE * d),
                T2=self.lateral_mass_kg / d,
                tau=self.position_delay_s - self.attitude_delay_s,
            )

        return LinearParameters(
            roll=inner(f4 * self.arm_roll_m / lx, jx / lx, tau_att),
            pitch=inner(f4 * self.arm_pitch_m / ly, jy / ly, tau_att),
            yaw=inner(f4 * self.yaw_coefficient_m / lz, jz / lz, tau_att),
            altitude=inner(f4 / dz, self.mass_kg / dz, self.motor_delay_s + self.position_delay_s),
            x=lateral(dx),
            y=lateral(dy),
        )

    # -- construction ----------------------------------------------------------------------
    @classmethod
    def from_identified(
        cls,
        *,
        name: str,
        inner: InnerProcess,
        outer: LateralProcess,
        mass_kg: float,
        thrust_to_weight: float | None = None,
        max_rotor_thrust_n: float | None = None,
        arm_m: float = 0.1,
        attitude_delay_s: float = 0.0004,
        **overrides: _Override,
    ) -> Vehicle:
        """Build a vehicle whose roll/pitch loops are ``inner`` and x/y loops ``outer``.

        This is the seed's "nonlinear simulation model utilising the parameters acquired
        from DNN-MRFT".

        ``J = 4 f_max l T1 / K`` and ``lambda = J / T1`` for roll and pitch; the attitude
        delay is ``min(attitude_delay_s, tau_in)`` and the motor delay the rest of
        ``tau_in``; the position delay is ``tau_out`` plus the attitude delay; the drag is
        ``d = m_lat / T2`` with ``m_lat = m g T2 / (a_g K_out)`` so that the lateral gain
        is ``K_out`` (for the QDrone ``m_lat / m = 1.012``). Altitude gets the same body
        drag ``d_z = d``, yaw ``J_z = 1.8 J_x`` with yaw's ``T1`` equal to roll's, and
        ``c_tau = 0.016 m``.
        ``max_rotor_thrust_n`` defaults from ``thrust_to_weight`` (default 1.9).
        ``overrides`` replace any other field (rates, noise, ...).
        """
        if max_rotor_thrust_n is None:
            ttw = 1.9 if thrust_to_weight is None else thrust_to_weight
            max_rotor_thrust_n = ttw * mass_kg * GRAVITY / 4.0
        k_in, t1 = float(inner.K), float(inner.T1)
        k_out, t2 = float(outer.K), float(outer.T2)
        for label, value in (("inner K", k_in), ("T1", t1), ("outer K", k_out), ("T2", t2)):
            if not value > 0:
                msg = f"vehicle '{name}': identified {label} must be > 0, not {value}"
                raise PhysicalRangeError(msg)
        f4 = 4.0 * max_rotor_thrust_n
        jx = f4 * arm_m * t1 / k_in
        lam = jx / t1
        m_lat = mass_kg * GRAVITY * t2 / (GRAVITY_ESTIMATE * k_out)
        d = m_lat / t2
        tau_in = float(inner.tau)
        att_delay = min(attitude_delay_s, tau_in)
        jz = 1.8 * jx
        values: dict[str, Any] = {
            "name": name,
            "mass_kg": mass_kg,
            "lateral_mass_kg": m_lat,
            "inertia_kg_m2": (jx, jx, jz),
            "max_rotor_thrust_n": max_rotor_thrust_n,
            "arm_roll_m": arm_m,
            "arm_pitch_m": arm_m,
            "yaw_coefficient_m": 0.016,
            "motor_time_constant_s": float(inner.T_prop),
            "motor_delay_s": tau_in - att_delay,
            "drag_n_s_m": (d, d, d),
            "rotational_drag_n_m_s": (lam, lam, jz / t1),
            "attitude_delay_s": att_delay,
            "position_delay_s": float(outer.tau) + att_delay,
        }
        values.update(overrides)
        return cls(**values)

    def with_payload(self, payload: Vehicle) -> Vehicle:
        """``payload`` with this vehicle's rates (the same flight controller)."""
        return replace(
            payload,
            physics_hz=self.physics_hz,
            inner_hz=self.inner_hz,
            outer_hz=self.outer_hz,
            position_hz=self.position_hz,
        )


# -- presets -----------------------------------------------------------------------------
def _qdrone(name: str, inner: InnerProcess, outer: LateralProcess, mass_kg: float) -> Vehicle:
    # The QDrone's motors: thrust-to-weight 1.9 at its own 1125 g (seed section Results).
    f_max = 1.9 * 1.125 * GRAVITY / 4.0
    return Vehicle.from_identified(
        name=name,
        inner=inner,
        outer=outer,
        mass_kg=mass_kg,
        max_rotor_thrust_n=f_max,
        attitude_delay_s=0.0004,
        attitude_noise_rad=2e-4,
        rate_noise_rad_s=2e-3,
        position_noise_m=1e-4,
        velocity_noise_m_s=2e-3,
    )


#: Built-in vehicles. ``qdrone``: the seed's QDrone, linearisation = Table MRFT_OAC_results
#: without payload; ``qdrone-payload``: with the balloon payload (the table's second row;
#: mass 1.2 kg, our choice: the seed calls the payload light-weight).
PRESETS: dict[str, Vehicle] = {
    "qdrone": _qdrone(
        "qdrone",
        InnerProcess(K=68.0, T_prop=0.064, T1=0.2494, tau=0.0009),
        LateralProcess(K=1.1516, T2=1.1629, tau=0.0005),
        1.125,
    ),
    "qdrone-payload": _qdrone(
        "qdrone-payload",
        InnerProcess(K=37.46, T_prop=0.0498, T1=0.1938, tau=0.014),
        LateralProcess(K=5.01, T2=6.0, tau=0.0005),
        1.2,
    ),
}


def preset(name: str) -> Vehicle:
    """A built-in vehicle by name."""
    try:
        return PRESETS[name]
    except KeyError as err:
        known = ", ".join(PRESETS)
        msg = f"unknown vehicle '{name}' (built-in: {known}; or give a vehicle TOML file)"
        raise SpecError(msg) from err


# -- TOML ----------------------------------------------------------------------------------
_TUPLES = ("inertia_kg_m2", "drag_n_s_m", "rotational_drag_n_m_s")
_IDENTIFIED_KEYS = (
    "mass_kg",
    "thrust_to_weight",
    "max_rotor_thrust_n",
    "arm_m",
    "attitude_delay_s",
)


def _number(table: dict[str, Any], key: str, where: str) -> float:
    value = table[key]
    if isinstance(value, bool) or not isinstance(value, int | float):
        msg = f"{where}: '{key}' must be a number, not {value!r}"
        raise SpecError(msg)
    return float(value)


def _from_identified_table(data: dict[str, Any], identified: object, where: str) -> Vehicle:
    if not isinstance(identified, dict) or not {"inner", "outer"} <= identified.keys():
        msg = f"{where}: [identified] needs tables 'inner' (K, T_prop, T1, tau) and 'outer'"
        raise SpecError(msg + " (K, T2, tau)")
    extra = set(identified) - {"inner", "outer"}
    if extra:
        msg = (
            f"{where}: unknown keys {sorted(extra)} in [identified] (it holds only 'inner' "
            "and 'outer'; other keys go above the [identified] line)"
        )
        raise SpecError(msg)
    for part, names in (("inner", {"K", "T_prop", "T1", "tau", "kind"}),
                        ("outer", {"K", "T2", "tau", "kind"})):  # fmt: skip
        table = identified[part]
        unknown = set(table) - names if isinstance(table, dict) else set()
        if unknown:
            msg = f"{where}: unknown keys {sorted(unknown)} in identified.{part}"
            raise SpecError(msg)
    try:
        inner = InnerProcess.from_dict(identified["inner"])
        outer = LateralProcess.from_dict(identified["outer"])
    except (TypeError, KeyError, ValueError) as err:
        msg = f"{where}: bad [identified] table: {err}"
        raise SpecError(msg) from err
    if "mass_kg" not in data:
        msg = f"{where}: 'mass_kg' is required"
        raise SpecError(msg)
    rest = {k: v for k, v in data.items() if k not in ("identified", "name", *_IDENTIFIED_KEYS)}
    unknown = set(rest) - {f.name for f in fields(Vehicle)}
    if unknown:
        msg = f"{where}: unknown keys {sorted(unknown)}"
        raise SpecError(msg)
    values = _physical_values(rest, where)
    return Vehicle.from_identified(
        name=str(data.get("name", Path(where).stem)),
        inner=inner,
        outer=outer,
        mass_kg=_number(data, "mass_kg", where),
        thrust_to_weight=_number(data, "thrust_to_weight", where)
        if "thrust_to_weight" in data
        else None,
        max_rotor_thrust_n=_number(data, "max_rotor_thrust_n", where)
        if "max_rotor_thrust_n" in data
        else None,
        arm_m=_number(data, "arm_m", where) if "arm_m" in data else 0.1,
        attitude_delay_s=_number(data, "attitude_delay_s", where)
        if "attitude_delay_s" in data
        else 0.0004,
        **values,
    )


def _physical_values(data: dict[str, Any], where: str) -> dict[str, _Override]:
    values: dict[str, _Override] = {}
    for key, value in data.items():
        if key in _TUPLES:
            if not (isinstance(value, list) and len(value) == 3):
                msg = f"{where}: '{key}' must be a list of three numbers"
                raise SpecError(msg)
            x, y, z = (_number({"v": v}, "v", f"{where}: {key}") for v in value)
            values[key] = (x, y, z)
        else:
            values[key] = _number(data, key, where)
    return values


def _from_table(data: dict[str, Any], where: str) -> Vehicle:
    if "identified" in data:
        return _from_identified_table(data, data["identified"], where)
    unknown = set(data) - {f.name for f in fields(Vehicle)} - {"thrust_to_weight"}
    if unknown:
        msg = f"{where}: unknown keys {sorted(unknown)}"
        raise SpecError(msg)
    values: dict[str, Any] = _physical_values({k: v for k, v in data.items() if k != "name"}, where)
    values["name"] = str(data.get("name", Path(where).stem))
    if "lateral_mass_kg" not in values and "mass_kg" in values:
        values["lateral_mass_kg"] = values["mass_kg"]
    ttw = values.pop("thrust_to_weight", None)
    if "max_rotor_thrust_n" not in values and ttw is not None and "mass_kg" in values:
        values["max_rotor_thrust_n"] = ttw * values["mass_kg"] * GRAVITY / 4.0
    try:
        return Vehicle(**values)
    except TypeError as err:
        msg = f"{where}: {err}".replace("Vehicle.__init__() ", "")
        raise SpecError(msg) from err


def load_vehicle(spec: str | Path) -> Vehicle:
    """A preset name or a vehicle TOML file (physical values, or ``[identified]``)."""
    text = str(spec)
    if text in PRESETS:
        return PRESETS[text]
    path = Path(text)
    if not path.is_file():
        preset(text)  # raises: neither a preset nor a file
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as err:
        msg = f"cannot read vehicle file {path}: {err}"
        raise SpecError(msg) from err
    except tomllib.TOMLDecodeError as err:
        msg = f"vehicle file {path} is not valid TOML: {err}"
        raise SpecError(msg) from err
    return _from_table(data, str(path))
