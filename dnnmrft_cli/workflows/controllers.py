"""Which controller each loop's gains will fly on: what was asked, else what the log said.

The rate of a loop is, in this order: the caller's (``--controller-rate roll=500,y=250``
or one value for every loop), the one its identification recorded (the log's parameters,
else the command's update times, :mod:`dnnmrft_cli.logs.controller_rates`), else none:
the continuous PID of the paper, said in a note. The derivative form is the caller's
(``--derivative``), else the recorded one, else the measured rate. A lateral loop and its
inner loop are both sampled or both continuous. Each choice is said in a note.

A log read with an autopilot's profile (:data:`MEASURED_ONLY`: PX4's and ArduPilot's
rate controllers feed the gyro's rate and the estimator's velocity) cannot have a
differenced derivative: asking for one is refused.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass

from dnnmrft_cli.errors import SpecError
from dnnmrft_cli.loops import LATERAL_LOOPS, LOOPS
from dnnmrft_cli.plant.digital import CONTINUOUS, DERIVATIVES, Derivative, DigitalController

__all__ = ["ChosenControllers", "RateSpec", "choose_controllers", "parse_derivative"]

#: A rate per loop (Hz), one rate for all, ``"roll=500,y=250"`` or ``"500"`` text.
RateSpec = str | float | Mapping[str, float] | None
#: Built-in profiles whose firmware forms the derivative from a measured rate, by name.
MEASURED_ONLY = {"px4": "PX4", "ardupilot": "ArduPilot"}
#: The controller a loop's identification recorded, with where it came from.
Recorded = Callable[[str], "tuple[DigitalController, str] | None"]


@dataclass(frozen=True)
class ChosenControllers:
    """The loop's controller, its inner loop's (x/y; else continuous) and what was said."""

    controller: DigitalController
    inner_controller: DigitalController
    notes: tuple[str, ...]


def parse_derivative(text: str | None) -> Derivative | None:
    """``measured``/``difference`` (``None`` stays ``None``), else SpecError."""
    if text is None:
        return None
    for form in DERIVATIVES:
        if text == form:
            return form
    msg = f"--derivative must be one of {', '.join(DERIVATIVES)}, not {text!r}"
    raise SpecError(msg)


def _rates(spec: RateSpec, loops: tuple[str, ...]) -> dict[str, float]:
    if spec is None:
        return {}
    if isinstance(spec, str):
        return DigitalController.parse_rates(spec, loops)
    if isinstance(spec, Mapping):
        unknown = sorted(set(spec) - set(loops))
        if unknown:
            msg = f"controller rates: no loop {unknown[0]!r} here; loops: {', '.join(loops)}"
            raise SpecError(msg)
        return {k: float(v) for k, v in spec.items()}
    if isinstance(spec, bool) or not isinstance(spec, int | float) or not math.isfinite(spec):
        msg = f"a controller rate is a number of Hz, got {spec!r}"
        raise SpecError(msg)
    return dict.fromkeys(loops, float(spec))


def choose_controllers(
    loop: str,
    rates: RateSpec = None,
    derivative: Derivative | None = None,
    recorded: Recorded | None = None,
    profile: str | None = None,
) -> ChosenControllers:
    """The controllers of ``loop`` (and its inner loop) under the module's rules.

    ``profile`` is the profile the loop's log was read with (``None``: no log).
    """
    firmware = MEASURED_ONLY.get(profile or "")
    if firmware is not None and derivative not in (None, "measured"):
        msg = (
            f"--derivative {derivative}: the log was read with the {profile} profile, and "
            f"{firmware}'s controllers feed a measured rate (--derivative measured)"
        )
        raise SpecError(msg)
    inner = LATERAL_LOOPS.get(loop)
    names = (loop,) if inner is None else (inner, loop)
    given = _rates(rates, tuple(each.name for each in LOOPS))
    notes: list[str] = []
    chosen: dict[str, DigitalController] = {}
    for name in names:
        found = None if recorded is None else recorded(name)
        if name in given:
            form = derivative or (found[0].derivative if found and found[0].sampled else None)
            controller = DigitalController(given[name], form or "measured")
            source = "--controller-rate"
        elif found is not None and found[0].sampled:
            controller, source = found
            if derivative is not None:
                controller = DigitalController(controller.rate_hz, derivative)
        else:
            if derivative is not None and derivative != "measured":
                msg = (
                    f"--derivative {derivative} needs a controller rate for the {name} loop "
                    "(give --controller-rate)"
                )
                raise SpecError(msg)
            controller, source = CONTINUOUS, ""
        chosen[name] = controller
        if controller.sampled:
            notes.append(f"{name} controller: {controller.describe()} ({source})")
        else:
            notes.append(
                f"{name} controller: continuous (no rate known: give --controller-rate for "
                "the margins as the vehicle flies them)"
            )
    if inner is not None and chosen[inner].sampled != chosen[loop].sampled:
        missing = loop if chosen[inner].sampled else inner
        msg = (
            f"the {loop} cascade needs the rates of both loops, {inner} and {loop}: "
            f"give the {missing} rate with --controller-rate"
        )
        raise SpecError(msg)
    return ChosenControllers(chosen[loop], chosen.get(inner or "", CONTINUOUS), tuple(notes))
