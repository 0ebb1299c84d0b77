"""Simulated MRFT tests as a flight log records them: the network's training data.

A batch of processes is flown by the package's batched MRFT simulator
(:func:`dnnmrft_cli.mrft.simulator.simulate_mrft`) under one set of
:class:`Conditions` (the nuisances a real test has), then each process's log is read
back by the same segment finder ``dnnmrft inspect`` uses, so that training and run time
see the same cycles:

* the law runs at the controller rate with the real-time guards (hold time,
  confirmation samples) and a relay bias (a trim error, ``u = bias +- h``);
* the controller sees white measurement noise (``loop_noise``, a fraction of the
  describing-function amplitude ``4 h / pi``; at most 0.2 %: at a 1 kHz controller
  with 5 confirmation samples, 0.3 % already breaks up the test of 7 in 48 random
  domain processes (noise switches the relay early on slow cycles), 1 % a fifth of them
  at 500 Hz), and the log records the output with further
  zero-mean noise (``log_noise``; both together up to 10 % of the amplitude);
* the log keeps every ``decimation``-th sample (logging rates 120 Hz to 1 kHz), and the
  segment finder resamples the last steady cycle at 1 kHz with its spline.

A sensor delay is part of the process delay ``tau`` (the loop cannot tell them apart).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import overload

import numpy as np
from numpy.typing import NDArray

from dnnmrft_cli.identification.class_costs import predicted_period, unit_gain
from dnnmrft_cli.mrft.law import MrftParameters
from dnnmrft_cli.mrft.segments import MrftSegment, find_segments
from dnnmrft_cli.mrft.simulator import simulate_mrft
from dnnmrft_cli.plant.cascade import LateralCascade
from dnnmrft_cli.plant.models import InnerProcess

__all__ = [
    "OUTER_RATE_RANGE",
    "RATES",
    "Conditions",
    "as_flown",
    "at_controller_rate",
    "fly",
    "outer_rates",
    "random_conditions",
]

Array = NDArray[np.float64]

#: (controller rate, log rate) pairs [Hz] flown: controllers at 240 Hz to 1 kHz, logs at
#: 120 Hz to 1 kHz, each log an integer decimation of its controller.
RATES: tuple[tuple[float, float], ...] = (
    (1000.0, 1000.0),
    (1000.0, 500.0),
    (1000.0, 250.0),
    (1000.0, 200.0),
    (1000.0, 125.0),
    (500.0, 500.0),
    (500.0, 250.0),
    (500.0, 125.0),
    (480.0, 120.0),
    (250.0, 250.0),
    (250.0, 125.0),
    (240.0, 120.0),
)
#: Largest in-loop noise [fraction of the amplitude] and largest noise in all.
MAX_LOOP_NOISE = 0.002
MAX_NOISE = 0.10
#: Steady cycles flown after the transient, and the transient allowed for [cycles].
CYCLES_FLOWN = 10
TRANSIENT_CYCLES = 3


@dataclass(frozen=True)
class Conditions:
    """Nuisances of one simulated test (module docstring); ``bias`` is a fraction of ``h``."""

    beta: float
    confirm_samples: int
    controller_hz: float
    log_hz: float
    bias: float = 0.0
    loop_noise: float = 0.0
    log_noise: float = 0.0
    hold_time_s: float = 0.02

    @property
    def decimation(self) -> int:
        """Controller samples per logged sample."""
        return max(round(self.controller_hz / self.log_hz), 1)

    def law(self, h: float = 1.0) -> MrftParameters:
        """The MRFT law flown with relay amplitude ``h``."""
        return MrftParameters(
            beta=self.beta,
            h=h,
            bias=self.bias * h,
            hold_time_s=self.hold_time_s,
            confirm_samples=self.confirm_samples,
        )


@overload
def as_flown(process: InnerProcess, controller_hz: float) -> InnerProcess: ...
@overload
def as_flown(process: LateralCascade, controller_hz: float) -> LateralCascade: ...
def as_flown(
    process: InnerProcess | LateralCascade, controller_hz: float
) -> InnerProcess | LateralCascade:
    """The loop as an MRFT test at ``controller_hz`` saw it: the process and its hold.

    The test's relay holds each command for one period, which the loop sees as a delay
    of half a period on average (the zero-order hold's phase ``-w / (2 f)``). A
    cascade's inner and outer laws run at the same rate in the test, so only the inner
    command is held (the outer command is sampled by the inner loop at once): half a
    period on the inner process. This is the continuous process the segment finder's
    edges (each at the middle of its sample interval) measure, what an identification
    that keeps the test's hold in the delay fits. It is not the loop gains are scored
    on: the evaluation flies them on the true process with the digital controller the
    tuning was made for (:class:`~dnnmrft_cli.plant.digital.DigitalController`: its
    rate, exact hold and derivative form; :mod:`.evaluation`).
    """
    half = 0.5 / float(controller_hz)
    if isinstance(process, LateralCascade):
        inner = process.inner
        return replace(process, inner=replace(inner, tau=inner.tau + half))
    return replace(process, tau=process.tau + half)


def random_conditions(
    rng: np.random.Generator, beta: float, confirm: Sequence[int], *, clean: bool = False
) -> Conditions:
    """Conditions drawn uniformly: a rate pair, bias in +-0.5 h, noise up to 10 %.

    ``clean`` draws the rates and guards only (no bias, no noise).
    """
    controller, log = RATES[int(rng.integers(len(RATES)))]
    count = int(confirm[int(rng.integers(len(confirm)))])
    if clean:
        return Conditions(beta, count, controller, log)
    total = float(rng.uniform(0.0, MAX_NOISE))
    loop = min(total, float(rng.uniform(0.0, MAX_LOOP_NOISE)))
    extra = float(np.sqrt(max(total**2 - loop**2, 0.0)))
    return Conditions(beta, count, controller, log, float(rng.uniform(-0.5, 0.5)), loop, extra)


#: The outer (lateral) controller's rates an evaluation draws [Hz]: an integer division
#: of the inner controller's rate within this range.
OUTER_RATE_RANGE = (50.0, 250.0)


def outer_rates(inner_hz: float) -> tuple[float, ...]:
    """The outer controller rates ``inner_hz / n`` (``n`` an integer) in the range, fastest first.

    >>> outer_rates(1000.0)[:3], outer_rates(240.0)
    ((250.0, 200.0, 166.66666666666666), (240.0, 120.0, 80.0, 60.0))
    """
    lo, hi = OUTER_RATE_RANGE
    first = max(1, math.ceil(inner_hz / hi - 1e-9))
    last = math.floor(inner_hz / lo + 1e-9)
    return tuple(inner_hz / n for n in range(first, last + 1))


def at_controller_rate(
    rng: np.random.Generator, conditions: Conditions, controller_hz: float
) -> Conditions:
    """``conditions`` with the test's controller at ``controller_hz``.

    The log rate is kept where it is an integer decimation of that rate, else drawn
    among the :data:`RATES` pairs of that controller (so the drawn nuisances stay).
    """
    if conditions.controller_hz == controller_hz:
        return conditions
    logs = [log for rate, log in RATES if rate == controller_hz]
    if conditions.log_hz in logs or not logs:
        return replace(conditions, controller_hz=controller_hz)
    return replace(
        conditions, controller_hz=controller_hz, log_hz=logs[int(rng.integers(len(logs)))]
    )


def _times_gain(
    process: InnerProcess | LateralCascade, gain: float
) -> InnerProcess | LateralCascade:
    if isinstance(process, LateralCascade):
        return replace(process, outer=replace(process.outer, K=process.outer.K * gain))
    return replace(process, K=process.K * gain)


def fly(
    process: InnerProcess | LateralCascade,
    conditions: Conditions,
    seed: int,
    *,
    loop: str = "",
    h: float = 1.0,
    gain: float = 1.0,
) -> list[MrftSegment | None]:
    """Fly one MRFT test per process of the batch and read each log back (module docstring).

    Each process flies with its gain scaled so that ``|G(j W0)| = gain`` (1: the unit
    gain of :func:`unit_gain`); the noise fractions are of that cycle's amplitude.

    The test lasts ``TRANSIENT_CYCLES + CYCLES_FLOWN`` periods of the slowest process's
    predicted cycle. Each entry is the segment with the most steady cycles found in that
    process's log, ``None`` where the finder found none or no full last cycle.
    """
    process = unit_gain(process, conditions.beta)
    if gain != 1.0:
        process = _times_gain(process, gain)
    period = float(np.nanmax(predicted_period(process, conditions.beta)))
    if not np.isfinite(period):
        period = 5.0
    dt = 1.0 / conditions.controller_hz
    duration = (TRANSIENT_CYCLES + CYCLES_FLOWN) * period + 0.2
    amplitude = 4.0 * h * gain / np.pi
    response = simulate_mrft(
        process,
        conditions.law(h),
        dt=dt,
        duration=duration,
        noise_std=conditions.loop_noise * amplitude,
        seed=seed,
    )
    rng = np.random.default_rng(seed + 1)
    step = conditions.decimation
    t = response.t[::step]
    # The logged output is what the controller measured (r - e), plus the log's noise.
    measured = np.atleast_2d(-response.e)[:, ::step]
    if conditions.log_noise:
        measured = measured + conditions.log_noise * amplitude * rng.standard_normal(measured.shape)
    command = np.atleast_2d(response.u)[:, ::step]
    found: list[MrftSegment | None] = []
    for u_row, y_row in zip(command, measured, strict=True):
        segments = [
            s
            for s in find_segments(t, u_row, y_row, reference=np.zeros_like(t), loop=loop)
            if s.last_cycle is not None
        ]
        found.append(max(segments, key=lambda s: s.n_cycles) if segments else None)
    return found
