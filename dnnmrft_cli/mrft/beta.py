"""Beta and setpoint implied by the switching points of each cycle.

The law (Eq. mrft_algorithm) leaves ``+h`` when ``e = r - y`` falls to ``-beta e_max``
and leaves ``-h`` when it rises to ``-beta e_min``, ``e_max`` (``e_min``) the extreme
error since the switch into the state. With a logged reference ``r``, each switch gives
``beta = -e_switch / e_extreme`` and the two of a cycle are averaged. Without one, a
falling switch ``d`` and the next rising switch ``s`` together give ``beta = (y(d) -
y(s)) / (y_hi - y_lo)``, ``y_lo`` the lowest output in the ``+h`` state before ``d`` and
``y_hi`` the highest in the ``-h`` state before ``s``: ``r`` cancels, so no setpoint is
needed and the estimate holds on asymmetric (biased) and transient cycles, where the
mean of ``y`` is not the setpoint. The setpoint the law used follows as ``r = (y(d) +
beta y_lo) / (1 + beta)``. ``y`` at a switch is the local fit at the edge time on the
fitted line (clipped to the edge's sample interval). A state whose extreme has the
wrong sign (``e_max <= 0``; without a reference: a switch within ``DEGENERATE_STATE``
(3 %) of the peak-to-peak of the state's extreme) was left on confirming that extreme,
its threshold being passed already: this happens when a large relay bias pushes the
whole cycle to one side of the setpoint. Such cycles carry no beta.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from dnnmrft_cli.mrft.cycle_output import Output
from dnnmrft_cli.mrft.local_fits import FIT_HALF_WIDTH, fit_at
from dnnmrft_cli.mrft.switching import Timing

__all__ = ["DEGENERATE_STATE", "Betas", "cycle_betas"]

Array = NDArray[np.float64]
Mask = NDArray[np.bool_]

#: A relay state whose switch lies closer to its extreme than this fraction of the
#: peak-to-peak was left on confirming the extreme (its threshold was passed already).
DEGENERATE_STATE = 0.03


@dataclass(frozen=True)
class Betas:
    """Per cycle: the setpoint-free beta, the one reported, usability and setpoint."""

    pair: Array  # setpoint-free beta of each cycle's two switches
    reported: Array  # the law's own ratios with a reference, else ``pair``
    usable: Mask  # no state left on confirming its extreme
    setpoint: Array


def cycle_betas(
    edges: Array, timing: Timing, output: Output, t: Array, y: Array, reference: Array | None
) -> Betas:
    """Beta and setpoint implied by the switches of each cycle (module docstring)."""
    n = timing.starts.size
    pair, own, setpoint = np.full(n, np.nan), np.full(n, np.nan), np.full(n, np.nan)
    usable = np.zeros(n, dtype=bool)
    trough, peak = output.state_troughs, output.state_peaks
    idx = np.flatnonzero(trough.ok & peak.ok & (peak.value > trough.value))
    rise = edges[timing.rise_idx[idx]]
    down = edges[timing.fall_idx[idx]]  # leaves +h
    up = edges[timing.rise_idx[idx + 1]]  # leaves -h
    omega, half_width = 2 * np.pi / (up - rise), FIT_HALF_WIDTH * (up - rise)
    at_down = fit_at(t, y, down, omega, half_width)
    at_up = fit_at(t, y, up, omega, half_width)
    fitted = at_down.ok & at_up.ok
    idx, down, up = idx[fitted], down[fitted], up[fitted]
    y_lo, y_hi = trough.value[idx], peak.value[idx]
    y_down, y_up = at_down.value[fitted], at_up.value[fitted]
    pair[idx] = (y_down - y_up) / (y_hi - y_lo)
    if reference is not None:
        r_down, r_up = np.interp(down, t, reference), np.interp(up, t, reference)
        e_max = np.interp(trough.t0[idx], t, reference) - y_lo
        e_min = np.interp(peak.t0[idx], t, reference) - y_hi
        setpoint[idx] = 0.5 * (r_down + r_up)
        # Each switch on its own: a state with e_max <= 0 (e_min >= 0) carries none.
        has_down, has_up = e_max > 0, e_min < 0
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio_down = np.where(has_down, -(r_down - y_down) / e_max, 0.0)
            ratio_up = np.where(has_up, -(r_up - y_up) / e_min, 0.0)
            count = has_down.astype(float) + has_up.astype(float)
            own[idx] = np.where(count > 0, (ratio_down + ratio_up) / count, np.nan)
        usable[idx] = count > 0
    else:
        gap = np.minimum(y_down - y_lo, y_hi - y_up)
        usable[idx] = gap >= DEGENERATE_STATE * (y_hi - y_lo)
        beta = pair[idx]
        with np.errstate(divide="ignore", invalid="ignore"):
            point = (y_down + beta * y_lo) / (1 + beta)
        setpoint[idx] = np.where(np.abs(1 + beta) > 1e-6, point, np.nan)
    return Betas(pair, own if reference is not None else pair, usable, setpoint)
