"""The last full steady cycle, resampled at 1 kHz for the network (method-notes section 5).

The logged output over the cycle (with two samples of margin each side) is interpolated
by a cubic spline with not-a-knot ends (the same curve as
``scipy.interpolate.CubicSpline``'s default, solved here with numpy alone so that
reading a log does not import scipy).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from dnnmrft_cli.serialise import Result
from dnnmrft_cli.spline import CubicSpline

__all__ = ["NETWORK_RATE_HZ", "LastCycle", "last_cycle", "spline"]

Array = NDArray[np.float64]

#: Rate of the network's input [Hz] (method-notes section 5).
NETWORK_RATE_HZ = 1000.0


@dataclass(frozen=True)
class LastCycle(Result):
    """The last full steady cycle, resampled for the network (method-notes section 5).

    From one rising edge of ``u`` to the next at ``RATE_HZ`` (``round(period * 1000)``
    samples): ``y`` is the output centred on the middle of its range and divided by its
    half peak-to-peak, so its extremes are exactly ``+-1``; ``u`` is the relay signal
    over ``h`` (``+1`` until the falling edge, ``-1`` after). Time is not normalised:
    the length is the period. ``t`` [s] is from the cycle's rising edge ``t_start``:
    not written, recomputed on reading (``RATE_HZ`` samples per second from 0).
    """

    RATE_HZ: ClassVar[float] = NETWORK_RATE_HZ

    t_start: float
    period_s: float
    t: Array = field(metadata={"json": False})
    y: Array
    u: Array
    centre: float
    half_range: float

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: the rate, the scalars and the 1 kHz ``y`` and ``u``."""
        return {"rate_hz": self.RATE_HZ, **super().to_dict()}

    @classmethod
    def _build(cls, values: dict[str, Any]) -> LastCycle:
        """``t`` recomputed from the samples of ``y`` (``rate_hz`` is not read)."""
        grid = np.arange(np.size(values["y"])) / cls.RATE_HZ
        return cls(**{"t": grid, **values})


def spline(x: Array, y: Array, xq: Array) -> Array:
    """The not-a-knot cubic spline through ``(x, y)`` at ``xq`` (end pieces extended)."""
    return CubicSpline.fit(x, y)(xq)


def last_cycle(t: Array, y: Array, rise: float, fall: float, next_rise: float) -> LastCycle | None:
    """Resample one cycle at 1 kHz with a cubic spline through the logged samples."""
    period = next_rise - rise
    n = round(period * NETWORK_RATE_HZ)
    lo = max(int(np.searchsorted(t, rise, "left")) - 2, 0)
    hi = min(int(np.searchsorted(t, next_rise, "right")) + 2, t.size)
    if n < 2 or hi - lo < 4:
        return None
    grid = np.arange(n) / NETWORK_RATE_HZ
    values = spline(t[lo:hi], y[lo:hi], rise + grid)
    top, bottom = float(values.max()), float(values.min())
    centre, half = 0.5 * (top + bottom), 0.5 * (top - bottom)
    if not half > 0:
        return None
    relay = np.where(grid < fall - rise, 1.0, -1.0)
    return LastCycle(rise, period, grid, (values - centre) / half, relay, centre, half)
