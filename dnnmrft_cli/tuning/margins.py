"""Stability margins from the exact frequency response with the true delay.

Crossovers are located on a logarithmic grid and refined by root finding:

* gain crossovers ``|L(j w)| = 1``: the phase margin is the smallest
  ``180 + arg L`` over them (degrees), the delay margin the smallest ``PM / w_c``;
* phase crossovers ``arg L = -180 (mod 360)``: the (upper) gain margin is the smallest
  ``1/|L|`` over those where ``|L| < 1``, i.e. the factor by which the gain may grow.
  In a conditionally stable loop, crossovers with ``|L| > 1`` give the lower gain margin
  (the factor by which the gain may shrink), reported separately.

For an unstable loop the gain margin is ``1/|L|`` at its most critical phase crossover
(below 1: the factor the gain must shrink by).

The loop is the one the grid's controller flies (:class:`~dnnmrft_cli.tuning.loop.GriddedLoop`):
for a digital controller the crossovers are those of ``L(e^{j w T})`` up to the Nyquist
frequency, where ``L`` is real (a negative ``L`` there is a phase crossover).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from dnnmrft_cli.plant.controller import PidGains
from dnnmrft_cli.plant.frequency import crossings, refine_roots, unwrapped_phase, wrap_phase
from dnnmrft_cli.serialise import Result
from dnnmrft_cli.tuning.loop import GriddedLoop

__all__ = ["StabilityMargins", "stability_margins"]


@dataclass(frozen=True)
class StabilityMargins(Result):
    """Margins of one loop. ``inf`` or ``nan`` where a crossover does not exist."""

    stable: bool
    gain_margin: float
    phase_margin_deg: float
    gain_crossover_rad_s: float
    phase_crossover_rad_s: float
    delay_margin_s: float
    lower_gain_margin: float


def stability_margins(loop: GriddedLoop, gains: PidGains) -> StabilityMargins:
    """Gain, phase and delay margins of ``gains`` on the gridded process ``loop``."""
    kp, ki, kd = (np.array([v]) for v in (gains.kp, gains.ki, gains.kd))
    response = loop.loop_response(kp, ki, kd)[0]
    stable = bool(loop.is_stable(response[None, :], ki)[0])
    grid = loop.grid

    def open_loop(w: NDArray[np.float64]) -> NDArray[np.complex128]:
        return loop.open_loop_at(gains, w)

    # Gain crossovers.
    log_mag = np.log(np.abs(response))
    idx = crossings(log_mag, 0.0)
    w_gc = refine_roots(lambda w: np.log(np.abs(open_loop(w))), grid[idx], grid[idx + 1])
    pm = np.degrees(wrap_phase(np.angle(open_loop(w_gc)) + np.pi))
    if w_gc.size:
        k = int(np.argmin(pm))
        phase_margin, w_c = float(pm[k]), float(w_gc[k])
        positive = pm > 0
        delay = np.radians(pm[positive]) / w_gc[positive]
        delay_margin = float(delay.min()) if positive.all() else 0.0
    else:
        phase_margin, w_c, delay_margin = math.inf, math.nan, math.inf

    # Phase crossovers at -180 - 360 k.
    phase = unwrapped_phase(response, -np.pi / 2 * float(loop.loop_type(ki)[0]))
    lows: list[float] = []
    highs: list[float] = []
    top = -np.pi
    while top >= phase.min() - 2 * np.pi:
        hits = crossings(phase, top)
        lows.extend(grid[hits])
        highs.extend(grid[hits + 1])
        top -= 2 * np.pi
    w_pc = refine_roots(
        lambda w: wrap_phase(np.angle(open_loop(w)) + np.pi), np.array(lows), np.array(highs)
    )
    end = response[-1]
    if loop.sampled and end.real < 0 and not np.any(np.isclose(w_pc, grid[-1], rtol=1e-9)):
        w_pc = np.append(w_pc, grid[-1])
    gain_at = np.abs(open_loop(w_pc))
    upper = gain_at < 1.0
    if not stable:
        # Unstable: the most critical crossover tells by how much to lower the gain;
        # without a crossover above 0 dB on the grid the factor is unknown (nan).
        upper = np.zeros_like(upper)
        if w_pc.size and gain_at.max() >= 1.0:
            k = int(np.argmax(gain_at))
            gain_margin, w_p = float(1.0 / gain_at[k]), float(w_pc[k])
        else:
            gain_margin, w_p = math.nan, math.nan
    elif upper.any():
        k = int(np.argmax(np.where(upper, gain_at, -np.inf)))
        gain_margin, w_p = float(1.0 / gain_at[k]), float(w_pc[k])
    else:
        gain_margin, w_p = math.inf, math.nan
    lower = ~upper & (gain_at >= 1.0) & stable
    lower_gm = float(1.0 / gain_at[lower].min()) if lower.any() else math.nan
    return StabilityMargins(
        stable=stable,
        gain_margin=gain_margin,
        phase_margin_deg=phase_margin,
        gain_crossover_rad_s=w_c,
        phase_crossover_rad_s=w_p,
        delay_margin_s=delay_margin,
        lower_gain_margin=lower_gm,
    )
