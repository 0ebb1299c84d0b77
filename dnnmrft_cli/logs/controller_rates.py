"""The rate each loop's controller ran at in a log, and how it formed its derivative.

A loop's margins depend on the controller as it flies: its rate (the command is held
between samples) and whether its derivative is a measured rate or a difference of the
output (``dnnmrft_cli.plant.digital``). :func:`controller_rates` reads both from a log:

* **The rate, from the autopilot's parameters** where the log has them
  (:attr:`LogData.parameters <dnnmrft_cli.logs.extract.LogData.parameters>`):

  - PX4 (ULog). Roll, pitch, yaw: the rate controller runs on every
    ``vehicle_angular_velocity``, published at ``IMU_GYRO_RATEMAX``; the attitude
    controller, which makes the rate set-point (the proportional path), on every
    ``vehicle_attitude``, which EKF2 publishes with each integrated IMU sample
    (``IMU_INTEG_RATE``). x, y, altitude: the position controller runs on every
    ``vehicle_local_position``, which EKF2 publishes at each filter update: the IMU
    samples are gathered ``n = max(round(EKF2_PREDICT_US * 1e-6 * IMU_INTEG_RATE), 1)``
    at a time, so the rate is ``IMU_INTEG_RATE / n`` (``EKF2_PREDICT_US`` clamped to
    1000-100000 µs as EKF2 does; 10000 µs where the log lacks it, the fixed 10 ms
    filter period of PX4 before the parameter). Altitude is one of these loops: PX4's
    thrust set-point is the position controller's, passed on by the faster loops.
  - ArduPilot (DataFlash ``PARM``). Every loop runs in the main loop at
    ``SCHED_LOOP_RATE`` (clamped to 50-2000 Hz as the scheduler does): the rate
    controller, the attitude controller and the position controller (``x``, ``y``,
    altitude). With Copter's fast rate thread (``FSTRATE_ENABLE`` > 0) the rate
    controller runs at the gyro rate (1 kHz times ``2**INS_GYRO_RATE``) divided by
    ``FSTRATE_DIV``, the attitude controller still at ``SCHED_LOOP_RATE``.

  These parameters take effect at boot: a value changed during the log is named in a
  warning, and the value at the log's start is used.
* **Else the profile's** ``[controller] rate_hz`` (a rig that knows its rate says so).
* **Else the command's update times**: the inverse of the median interval between the
  updates of the loop's command channel (:func:`command_update_rate`), with a warning:
  a logger that subsamples the command shows its own rate, not the controller's.
* **Else none**: ``rate_hz`` is ``None`` (the continuous controller), with a warning.

Where the rate comes from the parameters and the command updates more than
:data:`FASTER_THAN_PARAMETERS` times faster, a warning says the parameters may not
describe the controller that flew.

**The derivative** comes from the profile's ``[controller] derivative``: the built-in
profiles (``px4``, ``ardupilot``, ``mavros``, ``dnnmrft``) say ``measured`` (PX4 and
ArduPilot feed the gyro's rate and the estimator's velocity; the simulator flies PDs on
the measured rates); a profile that names none gets ``measured``, and
:attr:`ControllerRate.derivative_source` says it was the default.

>>> rate = ControllerRate("roll", 800.0, "IMU_GYRO_RATEMAX", "measured", "profile px4")
>>> rate.describe()
'800 Hz (IMU_GYRO_RATEMAX), measured derivative (profile px4)'
>>> rate.controller().describe()
'800 Hz, measured derivative'
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from dnnmrft_cli.logs.base import Channel, ParameterChange
from dnnmrft_cli.logs.extract import LogData
from dnnmrft_cli.logs.profiles import Profile
from dnnmrft_cli.loops import LOOP_CHANNELS, loop_named
from dnnmrft_cli.plant.digital import Derivative, DigitalController
from dnnmrft_cli.serialise import Result

__all__ = [
    "FASTER_THAN_PARAMETERS",
    "ControllerRate",
    "command_update_rate",
    "controller_rate",
    "controller_rates",
]

#: A command that updates this many times faster than the rate the parameters give is
#: named in a warning (the parameters may not describe the controller that flew).
FASTER_THAN_PARAMETERS = 1.5
#: Fewest intervals between updates :func:`command_update_rate` estimates a rate from.
MIN_INTERVALS = 2
#: EKF2's filter period where a PX4 log lacks ``EKF2_PREDICT_US`` [µs] (the fixed 10 ms
#: of PX4 before the parameter) and the clamp EKF2 applies to the parameter.
PX4_PREDICT_US_DEFAULT = 10000.0
PX4_PREDICT_US_RANGE = (1000.0, 100000.0)
#: ``SYS_MC_EST_GROUP`` of EKF2, whose update rate the PX4 position loops are read from.
PX4_EKF2_GROUP = 2.0
#: ArduPilot's scheduler clamps ``SCHED_LOOP_RATE`` to this range [Hz].
ARDUPILOT_LOOP_RANGE = (50.0, 2000.0)
#: The gyro rate of ArduPilot's fast sampling at ``INS_GYRO_RATE`` 0 [Hz] (doubled per step).
ARDUPILOT_GYRO_BASE_HZ = 1000.0
ARDUPILOT_FSTRATE_DIV_RANGE = (1.0, 10.0)

_ATTITUDE_LOOPS = frozenset(("roll", "pitch", "yaw"))


@dataclass(frozen=True)
class ControllerRate(Result):
    """One loop's controller as a log tells it: its rate and its derivative's form.

    ``rate_hz`` [Hz] is the rate at which the loop's command is computed and held
    (``None``: the log tells none, the continuous controller); ``source`` says where it
    came from: the parameters (``IMU_GYRO_RATEMAX``, ``SCHED_LOOP_RATE``, ...), the
    profile (``profile NAME``), the command's updates (``command updates (u_roll)``) or
    ``none``. ``proportional_rate_hz`` is the rate of the proportional path where the
    firmware runs it slower (PX4's attitude controller at ``IMU_INTEG_RATE`` feeding a
    rate controller at ``IMU_GYRO_RATEMAX``), from ``proportional_source``; ``None`` where
    it runs at ``rate_hz``. ``derivative`` is ``measured`` (a gyro, a velocity estimate)
    or ``difference`` (of the output), from ``derivative_source``. ``parameters`` holds
    the values the rate was read from; ``warning`` what the user should hear of, or
    ``None``.
    """

    loop: str
    rate_hz: float | None
    source: str
    derivative: Derivative
    derivative_source: str
    warning: str | None = None
    proportional_rate_hz: float | None = None
    proportional_source: str | None = None
    parameters: dict[str, float] = field(default_factory=dict)

    def controller(self, derivative_filter_hz: float | None = None) -> DigitalController:
        """The :class:`DigitalController` of this rate and derivative form.

        Without a rate it is the continuous controller (whose derivative is measured).
        """
        if self.rate_hz is None:
            return DigitalController()
        return DigitalController(self.rate_hz, self.derivative, derivative_filter_hz)

    def describe(self) -> str:
        """``'800 Hz (IMU_GYRO_RATEMAX), measured derivative (profile px4)'``."""
        rate = "continuous" if self.rate_hz is None else f"{self.rate_hz:.4g} Hz ({self.source})"
        if self.proportional_rate_hz is not None:
            rate += f", proportional path {self.proportional_rate_hz:.4g} Hz"
            rate += f" ({self.proportional_source})"
        return f"{rate}, {self.derivative} derivative ({self.derivative_source})"


@dataclass(frozen=True)
class _FromParameters:
    """What a firmware's parameters say of one loop's rate."""

    rate_hz: float
    source: str
    used: dict[str, float]
    proportional_rate_hz: float | None = None
    proportional_source: str | None = None
    warnings: tuple[str, ...] = ()


def command_update_rate(t: ArrayLike, values: ArrayLike | None = None) -> float | None:
    """The rate [Hz] at which a command updates: the inverse of its median update interval.

    ``t`` [s] are the samples' times (increasing). With ``values``, a sample that repeats
    the previous value is no update: a logger that writes faster than the controller
    repeats the held command, and the controller's own updates remain. ``None`` with
    fewer than :data:`MIN_INTERVALS` intervals. The median is robust to gaps (a dropout,
    a pause in logging) and to jitter smaller than half an interval; a log subsampled by
    its logger gives the logger's rate.

    >>> command_update_rate([0.0, 0.002, 0.004, 0.006, 0.5, 0.502])
    500.0
    >>> command_update_rate([0.0, 0.001, 0.002, 0.003, 0.004], [1.0, 1.0, 2.0, 2.0, 3.0])
    500.0
    """
    times = np.asarray(t, dtype=float).ravel()
    if values is not None:
        data = np.asarray(values, dtype=float).ravel()
        if data.size != times.size:
            msg = f"{times.size} times for {data.size} values"
            raise ValueError(msg)
        if data.size:
            keep = np.empty(data.size, dtype=bool)
            keep[0] = True
            keep[1:] = data[1:] != data[:-1]
            times = times[keep]
    steps = np.diff(times[np.isfinite(times)])
    steps = steps[steps > 0]
    if steps.size < MIN_INTERVALS:
        return None
    median = float(np.median(steps))
    return 1.0 / median if median > 0 else None


def _rate(parameters: Mapping[str, float], name: str) -> float | None:
    """A parameter's value when it is a positive, finite number of Hz, else ``None``."""
    value = parameters.get(name)
    if value is None or not math.isfinite(value) or value <= 0:
        return None
    return float(value)


def _px4(loop: str, parameters: Mapping[str, float]) -> _FromParameters | str:
    """PX4's rate for ``loop``, or why the parameters do not give it."""
    integ = _rate(parameters, "IMU_INTEG_RATE")
    if loop in _ATTITUDE_LOOPS:
        gyro = _rate(parameters, "IMU_GYRO_RATEMAX")
        if gyro is None:
            return "the log has no IMU_GYRO_RATEMAX (the rate controller's rate)"
        used = {"IMU_GYRO_RATEMAX": gyro}
        if integ is None or integ >= gyro:
            return _FromParameters(gyro, "IMU_GYRO_RATEMAX", used)
        used["IMU_INTEG_RATE"] = integ
        return _FromParameters(gyro, "IMU_GYRO_RATEMAX", used, integ, "IMU_INTEG_RATE")
    if integ is None:
        return "the log has no IMU_INTEG_RATE (from which EKF2's update rate follows)"
    group = parameters.get("SYS_MC_EST_GROUP")
    if group is not None and group != PX4_EKF2_GROUP:
        return (
            f"SYS_MC_EST_GROUP is {group:g}, not EKF2 ({PX4_EKF2_GROUP:g}), whose update "
            "rate the position controller's is read from"
        )
    used = {"IMU_INTEG_RATE": integ}
    predict = parameters.get("EKF2_PREDICT_US")
    if predict is None or not math.isfinite(predict):
        predict_us = PX4_PREDICT_US_DEFAULT
        told = f"IMU_INTEG_RATE (EKF2's fixed {PX4_PREDICT_US_DEFAULT / 1000:g} ms period)"
    else:
        lo, hi = PX4_PREDICT_US_RANGE
        predict_us = min(max(float(predict), lo), hi)
        used["EKF2_PREDICT_US"] = float(predict)
        told = "IMU_INTEG_RATE, EKF2_PREDICT_US"
    gathered = max(math.floor(predict_us * 1e-6 * integ + 0.5), 1)  # C roundf, positive
    return _FromParameters(integ / gathered, told, used)


def _ardupilot(loop: str, parameters: Mapping[str, float]) -> _FromParameters | str:
    """ArduPilot's rate for ``loop``, or why the parameters do not give it."""
    logged = _rate(parameters, "SCHED_LOOP_RATE")
    if logged is None:
        return "the log has no SCHED_LOOP_RATE (the main loop's rate)"
    lo, hi = ARDUPILOT_LOOP_RANGE
    main = min(max(logged, lo), hi)
    warnings: list[str] = []
    if main != logged:
        warnings.append(f"SCHED_LOOP_RATE {logged:g} is outside {lo:g}-{hi:g} Hz: {main:g} used")
    used = {"SCHED_LOOP_RATE": logged}
    fast = parameters.get("FSTRATE_ENABLE")
    if loop not in _ATTITUDE_LOOPS or fast is None or not fast > 0:
        return _FromParameters(main, "SCHED_LOOP_RATE", used, warnings=tuple(warnings))
    step = parameters.get("INS_GYRO_RATE")
    doublings = 0 if step is None or not math.isfinite(step) else min(max(round(step), 0), 3)
    gyro = ARDUPILOT_GYRO_BASE_HZ * 2.0**doublings
    div_lo, div_hi = ARDUPILOT_FSTRATE_DIV_RANGE
    logged_div = parameters.get("FSTRATE_DIV", 1.0)
    divisor = float(round(logged_div)) if math.isfinite(logged_div) else 1.0
    divisor = min(max(divisor, div_lo), div_hi)
    used.update({"FSTRATE_ENABLE": fast, "FSTRATE_DIV": divisor})
    if step is not None:
        used["INS_GYRO_RATE"] = step
    warnings.append(
        f"the fast rate thread (FSTRATE_ENABLE {fast:g}) runs at most at {gyro / divisor:g} Hz: "
        "an IMU without fast sampling runs at 1 kHz, and FSTRATE_ENABLE 1 lowers the rate "
        "under load"
    )
    return _FromParameters(
        gyro / divisor,
        "INS_GYRO_RATE / FSTRATE_DIV",
        used,
        main,
        "SCHED_LOOP_RATE",
        tuple(warnings),
    )


#: Format -> the firmware rules that read its parameters.
_FIRMWARE = {"ulog": _px4, "dataflash": _ardupilot}


def _changed(used: Mapping[str, float], changes: Sequence[ParameterChange]) -> str | None:
    """A warning naming the parameters in ``used`` that the log changed, else ``None``."""
    seen = [c for c in changes if c.name in used]
    if not seen:
        return None
    listed = ", ".join(f"{c.name} to {c.value:g} at t = {c.t:.3f} s" for c in seen[:3])
    more = f" (and {len(seen) - 3} more)" if len(seen) > 3 else ""
    return (
        f"the log changes {listed}{more}; these take effect at the next boot: "
        "the values at the log's start are used"
    )


def _joined(warnings: Iterable[str | None]) -> str | None:
    told = [w for w in warnings if w]
    return "; ".join(told) if told else None


def controller_rate(
    loop: str,
    *,
    format_name: str,
    parameters: Mapping[str, float],
    command: Channel | None,
    profile: Profile | None = None,
    changes: Sequence[ParameterChange] = (),
) -> ControllerRate:
    """One loop's :class:`ControllerRate` from what a log holds.

    ``format_name`` is the log's format (``ulog``, ``dataflash``, ``csv``, ...): it says
    which firmware's rules read ``parameters``; ``command`` is the loop's command
    channel (``None`` when the log lacks it); ``profile`` gives the derivative form and
    a rate where the parameters give none; ``changes`` are the parameter changes during
    the log. The order of sources is the module's (parameters, profile, command updates).
    """
    name = loop_named(loop).name
    derivative: Derivative = "measured"
    derivative_source = "default: the profile names none"
    if profile is not None and (form := profile.derivative_for(name)) is not None:
        derivative, derivative_source = form, f"profile {profile.name}"
    command_name = LOOP_CHANNELS[name][1]
    updates = None if command is None else command_update_rate(command.t, command.values)

    rules = _FIRMWARE.get(format_name)
    found = None if rules is None else rules(name, parameters)
    if isinstance(found, _FromParameters):
        warnings: list[str | None] = [*found.warnings, _changed(found.used, changes)]
        if updates is not None and updates > FASTER_THAN_PARAMETERS * found.rate_hz:
            warnings.append(
                f"the command {command_name} updates at {updates:.4g} Hz, faster than the "
                f"{found.rate_hz:g} Hz the parameters give: they may not describe the "
                "controller that flew"
            )
        return ControllerRate(
            name,
            found.rate_hz,
            found.source,
            derivative,
            derivative_source,
            _joined(warnings),
            found.proportional_rate_hz,
            found.proportional_source,
            found.used,
        )
    why = found  # the reason the parameters give no rate, or None (no firmware rules)
    if profile is not None and (given := profile.rate_for(name)) is not None:
        source = f"profile {profile.name}"
        return ControllerRate(name, given, source, derivative, derivative_source, why)
    lo, hi = DigitalController.RATE_RANGE
    if updates is not None and lo <= updates <= hi:
        warning = (
            f"the rate is read from the updates of {command_name} (median interval "
            f"{1e3 / updates:.4g} ms): a log its logger subsampled shows the logger's rate, "
            "not the controller's; give the controller's rate where it is known"
        )
        source = f"command updates ({command_name})"
        told = _joined([why, warning])
        return ControllerRate(name, updates, source, derivative, derivative_source, told)
    if updates is not None:
        missing = f"the updates of {command_name} give {updates:.3g} Hz, no controller rate"
    elif command is None:
        missing = f"the log has no {command_name} to time"
    else:
        missing = f"{command_name} has too few updates to time"
    told = _joined([why, f"{missing}: the controller is taken as continuous"])
    return ControllerRate(name, None, "none", derivative, derivative_source, told)


def controller_rates(
    log: LogData, loops: Iterable[str], *, profile: Profile | None = None
) -> dict[str, ControllerRate]:
    """Each loop's :class:`ControllerRate` in ``log``, keyed by loop name, in order.

    ``loops`` are loop names or aliases (an unknown one is the one
    :class:`~dnnmrft_cli.errors.UnknownLoopError`); ``profile`` defaults to the one the
    log was read with (:attr:`LogData.profile <dnnmrft_cli.logs.extract.LogData.profile>`).
    """
    chosen = profile if profile is not None else log.profile
    out: dict[str, ControllerRate] = {}
    for loop in loops:
        name = loop_named(loop).name
        out[name] = controller_rate(
            name,
            format_name=log.format,
            parameters=log.parameters,
            command=log.channel(LOOP_CHANNELS[name][1]),
            profile=chosen,
            changes=log.parameter_changes,
        )
    return out
