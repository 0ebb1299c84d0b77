"""Relay switches of a segment and the timing of its cycles.

A switch is known only to lie between two logged command samples: the last one at the
old level and the first one at the new level; its best estimate is the middle. A cycle
runs from a rising switch to the next: its period, its time at ``+h`` and its timing
uncertainty (half a sample interval per edge) follow from the switches alone. A cycle
with a command gap longer than ``HIDDEN_STATE`` (3/4) of the shorter relay state may
hide a whole state (it may be two cycles) and is marked not valid. Over the steady
cycles, :func:`fit_edges` puts the rising and the falling edges on two parallel lines
against their cycle number: their common slope is the segment's period.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from dnnmrft_cli.mrft.local_fits import range_max
from dnnmrft_cli.serialise import Result

__all__ = ["HIDDEN_STATE", "Switches", "Timing", "cycle_timing", "fit_edges"]

Array = NDArray[np.float64]
Mask = NDArray[np.bool_]
Index = NDArray[np.intp]

#: A command gap this fraction of the shorter relay state long may hide a whole state.
HIDDEN_STATE = 0.75


@dataclass(frozen=True)
class Switches(Result):
    """Relay switches of one segment, in time order, alternating in direction.

    Attributes
    ----------
    t_before : ndarray
        ``(S,)`` time [s] of the last command sample at the old level.
    t_after : ndarray
        ``(S,)`` time [s] of the first command sample at the new level.
    rising : ndarray of bool
        ``(S,)`` True for a switch from ``-h`` to ``+h``.

    """

    t_before: Array
    t_after: Array
    rising: Mask

    @property
    def time(self) -> Array:
        """Best estimate of each switching instant: the middle of its interval [s]."""
        return np.asarray(0.5 * (self.t_before + self.t_after))

    @property
    def width(self) -> Array:
        """Length of each switch's uncertainty interval [s]."""
        return np.asarray(self.t_after - self.t_before)

    @property
    def count(self) -> int:
        """Number of switches."""
        return int(self.rising.size)


@dataclass(frozen=True)
class Timing:
    """Per-cycle timing from the switches (all full cycles, rising edge to rising edge).

    ``rise_idx`` indexes the rising switches (one more than cycles), ``fall_idx`` the
    falling switch inside each cycle; ``starts``, ``periods``, ``period_err`` and
    ``time_plus`` [s] are per cycle; ``valid`` marks cycles without a hiding gap.
    """

    rise_idx: Index
    fall_idx: Index
    starts: Array
    periods: Array
    period_err: Array
    time_plus: Array
    valid: Mask

    @property
    def ends(self) -> Array:
        """Each cycle's next rising edge [s]."""
        return np.asarray(self.starts + self.periods)


def cycle_timing(switches: Switches, t_command: Array | None) -> Timing:
    """The cycles' timing; ``t_command`` (the command's sample times) marks hiding gaps."""
    times, width = switches.time, switches.width
    rise_idx = np.flatnonzero(switches.rising)
    n = max(rise_idx.size - 1, 0)
    first, nxt = rise_idx[:n], rise_idx[1 : n + 1]
    fall_idx = first + 1  # switches alternate: one falling switch per cycle
    starts = times[first]
    periods = times[nxt] - starts
    time_plus = times[fall_idx] - starts
    valid = np.ones(n, dtype=bool)
    if n and t_command is not None and t_command.size > 1:
        shorter = float(np.median(np.minimum(time_plus, periods - time_plus)))
        lo = np.searchsorted(t_command, switches.t_before[first], "left")
        hi = np.searchsorted(t_command, switches.t_after[nxt], "right")
        longest = range_max(np.diff(t_command), lo, hi - 1)
        valid = ~((hi - lo >= 2) & (longest > HIDDEN_STATE * shorter))
    return Timing(
        rise_idx, fall_idx, starts, periods, 0.5 * (width[first] + width[nxt]), time_plus, valid
    )


def fit_edges(
    switches: Switches, timing: Timing, steady: int, typical: float
) -> tuple[float, Array]:
    """Period and edge times over the steady cycles from two parallel lines.

    Rising and falling edges are each ``offset + period k``, ``k`` the cycle number:
    each cycle counts ``round(period / typical)`` (a cycle whose middle switches were
    lost in a gap counts two); weights ``1 / width^2``, so an edge inside a gap counts
    little. Edge times are moved onto the lines, but kept inside their sample intervals.
    """
    times, width = switches.time, switches.width
    edges = times.copy()
    rise = timing.rise_idx[steady:]
    if rise.size < 2:
        return float(timing.periods[steady]), edges
    counts = np.maximum(np.round(timing.periods[steady:] / typical), 1.0)
    number = np.concatenate([[0.0], np.cumsum(counts)])  # of each rising edge in ``rise``
    span = np.arange(rise[0], rise[-1] + 1)
    falling = ~switches.rising[span]
    k = np.empty(span.size)
    k[~falling] = number
    k[falling] = number[:-1]  # the falling edge inside each cycle
    basis = np.column_stack([k, (~falling).astype(float), falling.astype(float)])
    root = 1.0 / np.maximum(width[span], 1e-9)
    coef, *_ = np.linalg.lstsq(basis * root[:, None], times[span] * root, rcond=None)
    edges[span] = np.clip(basis @ coef, switches.t_before[span], switches.t_after[span])
    return float(coef[0]), edges
