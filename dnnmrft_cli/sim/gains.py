"""Gains for the simulated flight controller: tuned on a vehicle, or read from `dnnmrft tune`.

A :class:`~dnnmrft_cli.tuning.results.Tuning` (what ``dnnmrft tune`` gives) sets the gains
of its loop and, for x and y, of the inner loop beneath. What no file sets is tuned here on
the vehicle's own hover linearisation with the same tuner (``pd-pd`` for x/y unless asked,
ISE-optimal PD for roll and pitch in the seed's ``[20, 90]`` deg phase-margin box, and for
altitude and yaw in :data:`SUPPORT_CONSTRAINTS`, ``[45, 90]`` deg), except that a file for
one lateral axis also sets the other (x from y, pitch from roll, and back), as for a
symmetric vehicle.

Gains tuned for another vehicle are refused: each file's process must answer like the
vehicle's own near the tuned loop's crossover (magnitude within a factor
:data:`MATCH_FACTOR`, phase within :data:`MATCH_PHASE_DEG`), unless the caller asks
otherwise (applying Gains Set I to the payload
dynamics is exactly such a deliberate mismatch).
"""

from __future__ import annotations

import cmath
import math
from collections.abc import Mapping, Sequence
from typing import cast

import numpy as np

from dnnmrft_cli.errors import SpecError
from dnnmrft_cli.loops import LATERAL_LOOPS, LOOPS, MRFT_BETA
from dnnmrft_cli.mrft.describing_function import harmonic_balance_phase
from dnnmrft_cli.plant.controller import PidGains
from dnnmrft_cli.plant.digital import CONTINUOUS
from dnnmrft_cli.plant.frequency import frequency_at_phase
from dnnmrft_cli.plant.models import InnerProcess, LateralProcess
from dnnmrft_cli.sim.flight import FlightGains
from dnnmrft_cli.sim.vehicle import LinearParameters, Vehicle
from dnnmrft_cli.tuning.optimal import Constraints
from dnnmrft_cli.tuning.results import Tuning, tune_named_loop

__all__ = ["MATCH_FACTOR", "SUPPORT_CONSTRAINTS", "Tunings", "flight_gains"]

#: Phase-margin box of the altitude and yaw loops when tuned here. The seed tunes only
#: x/y and roll/pitch; with its 20 deg inner bound for these too, the payload figure-eight,
#: a 5 m/s gusty one and the steps tip over, and the 8 s figure-eight saturates the rotors;
#: with 45 deg they fly (``python docs/sim_comparison.py``, docs/simulation.md).
SUPPORT_CONSTRAINTS = Constraints(phase_margin_deg=(45.0, 90.0))
#: Largest ratio between the magnitudes of a file's process and the vehicle's, and the
#: largest phase difference [deg], near the MRFT test frequency (:func:`_mismatch`).
MATCH_FACTOR = 1.5
MATCH_PHASE_DEG = 20.0
#: The loops, lateral ones first: a lateral tuning sets its inner loop too.
_LOOPS = tuple(loop.name for loop in sorted(LOOPS, key=lambda loop: not loop.is_lateral))
#: Loop -> the loop that mirrors it on the other horizontal axis (a symmetric vehicle).
_MIRROR = {loop.name: loop.twin for loop in LOOPS if loop.twin is not None}


#: Tunings to fly: a sequence, or a mapping from where each came from (a file) to it.
Tunings = Sequence[Tuning] | Mapping[str, Tuning]


def _labelled(tuning: Tunings) -> list[tuple[str, Tuning]]:
    if isinstance(tuning, Mapping):
        return [(str(where), t) for where, t in tuning.items()]
    return [(f"{t.loop} gains", t) for t in tuning]


def _mismatch(tuning: Tuning, own: InnerProcess | LateralProcess) -> str | None:
    """Why the tuning's process is not ``own``, or None if it matches.

    The processes are compared as a controller sees them, by their frequency response
    at half, once and twice the tuned loop's gain crossover (from the tuning's margins;
    an inner loop without them: ``own``'s MRFT test frequency at the paper's beta): the
    magnitudes within a factor :data:`MATCH_FACTOR`, the phases (at and above the
    crossover) within :data:`MATCH_PHASE_DEG`. An
    identified process can have other parameters than the vehicle's own (a single MRFT
    cycle does not fix all of them) and still the same response where the loop crosses
    over; another vehicle's does not (the payload QDrone's roll is 28 deg off at twice
    the test frequency).
    """
    other = tuning.process
    if not isinstance(other, type(own)):
        return None
    omega0 = _crossover(tuning)
    if omega0 is None:
        if isinstance(own, LateralProcess):
            return None  # its test frequency is the cascade's, which needs the inner loop
        omega0 = _test_frequency(own)
    for factor in (0.5, 1.0, 2.0):
        a = complex(own.frequency_response(factor * omega0))
        b = complex(other.frequency_response(factor * omega0))
        ratio = abs(b) / abs(a)
        phase = math.degrees(cmath.phase(b / a))
        where = f"at {factor:g} x the loop's crossover {omega0:.3g} rad/s"
        if abs(math.log(ratio)) > math.log(MATCH_FACTOR):
            return f"the response's magnitude is {ratio:.3g} x the vehicle's {where}"
        # below the crossover the loop gain is high and its phase does not set the
        # margins (a robust tuning's crossover sits lower, where an identified model's
        # lags, which one cycle does not fix, may differ): phases at and above it
        if factor >= 1.0 and abs(phase) > MATCH_PHASE_DEG:
            return f"the response's phase is {phase:+.1f} deg off the vehicle's {where}"
    return None


def _test_frequency(process: InnerProcess) -> float:
    """The MRFT test frequency [rad/s] at beta -0.73 (phase ``-pi + arcsin(beta)``)."""
    grid = np.logspace(-2, 5, 4000)
    omega = frequency_at_phase(
        process.frequency_response, harmonic_balance_phase(MRFT_BETA), grid,
        process.frequency_response(grid), process.integrators,
    )  # fmt: skip
    return float(np.asarray(omega).reshape(-1)[0])


def _crossover(tuning: Tuning) -> float | None:
    """The gain crossover [rad/s] in a tuning's margins, if it holds a usable one."""
    value = tuning.margins.gain_crossover_rad_s
    if math.isfinite(value) and value > 0:
        return float(value)
    return None


def _from_files(
    vehicle: Vehicle,
    lin: LinearParameters,
    tuning: Tunings,
    *,
    check_vehicle: bool,
) -> tuple[dict[str, PidGains], dict[str, str]]:
    chosen: dict[str, PidGains] = {}
    source: dict[str, str] = {}
    for where, each in _labelled(tuning):
        for part in each.loops:  # the inner loop (x, y), then the loop itself
            if check_vehicle:
                why = _mismatch(part, lin.loop(part.loop))
                if why:
                    what = "" if part is each else " (its inner loop)"
                    msg = (
                        f"{where} was tuned for another {part.loop} process{what} than "
                        f"vehicle '{vehicle.name}' has ({why})"
                    )
                    raise SpecError(msg)
            chosen[part.loop] = part.gains
            source[part.loop] = f"file:{where}"
    return chosen, source


def flight_gains(
    vehicle: Vehicle,
    tuning: Tunings = (),
    *,
    lateral_structure: str = "pd-pd",
    min_gain_margin: float | None = None,
    check_vehicle: bool = True,
    as_flown: bool = False,
) -> tuple[FlightGains, dict[str, str]]:
    """Gains of every loop and where each came from (``file:...``, ``mirrored``, ``tuned``).

    ``min_gain_margin`` constrains the x/y loops tuned here (the seed's ``gamma_m``).
    The loops tuned here are tuned for the continuous PID of the seed, or with
    ``as_flown`` for the vehicle's own controllers (:meth:`Vehicle.controllers`: its
    inner and outer rates).
    """
    flown = vehicle.controllers() if as_flown else {}
    lin: LinearParameters = vehicle.linear_parameters()
    chosen, source = _from_files(vehicle, lin, tuning, check_vehicle=check_vehicle)
    for loop, other in _MIRROR.items():
        if loop not in chosen and other in chosen and source[other] != "mirrored":
            chosen[loop] = chosen[other]
            source[loop] = "mirrored"
    for loop in _LOOPS:
        if loop in chosen:
            continue
        if loop in LATERAL_LOOPS:
            # a lateral loop acts through an inner loop, whose process is an InnerProcess
            inner = cast("InnerProcess", lin.loop(LATERAL_LOOPS[loop]))
            constraints = (
                None if min_gain_margin is None else Constraints(min_gain_margin=min_gain_margin)
            )
            tuned = tune_named_loop(
                loop, lin.loop(loop), inner, structure=lateral_structure, constraints=constraints,
                controller=flown.get(loop, CONTINUOUS),
                inner_controller=flown.get(LATERAL_LOOPS[loop], CONTINUOUS),
            )  # fmt: skip
            if LATERAL_LOOPS[loop] not in chosen and tuned.inner is not None:
                chosen[LATERAL_LOOPS[loop]] = tuned.inner.gains
                source[LATERAL_LOOPS[loop]] = "tuned"
        else:
            tuned = tune_named_loop(
                loop, lin.loop(loop), constraints=SUPPORT_CONSTRAINTS,
                controller=flown.get(loop, CONTINUOUS),
            )  # fmt: skip
        chosen[loop] = tuned.gains
        source[loop] = "tuned"
    return FlightGains(**{loop: chosen[loop] for loop in _LOOPS}), source
