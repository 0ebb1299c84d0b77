"""The MRFT law as a flight controller runs it (seed Eq. mrft_algorithm), for N loops at once.

Eq. mrft_algorithm switches the relay output ``u`` between ``+h`` and ``-h``::

    u = +h  if e >= b1 or (e > -b2 and u(t-) = +h)
    u = -h  if e <= -b2 or (e < b1 and u(t-) = -h)

with ``b1 = -beta e_min`` and ``b2 = beta e_max``; ``e = r - y`` is the error. Read as
transitions, the relay leaves ``+h`` when the error falls below ``-b2 = -beta e_max`` and
leaves ``-h`` when it rises above ``b1 = -beta e_min``. This is the equation wherever its
two cases exclude each other (``beta >= 0``). For ``beta < 0`` (``b1 < 0 < -b2``) both
cases hold on ``[b1, -b2]``, and keeping the last output there would never switch, so
the transition reading is the one that gives the phase lead. A value exactly on the
threshold keeps the output, so ``beta = 0`` is a plain relay with memory at ``e = 0``.

Extremes. ``e_max`` is the largest error since the relay last switched to ``+h`` and
``e_min`` the smallest since it last switched to ``-h``; each restarts at the switch from
the error at that sample, so a stale extreme of the previous cycle never counts (it
would switch the relay straight back). On a cycle around the setpoint this makes
``e_max > 0`` the maximum of the positive half-wave, as in the paper: for ``beta < 0``
the switch into ``+h`` comes before the upward zero crossing and nothing before the
crossing beats the peak after it; ``e_min < 0`` likewise. As on the flight controllers,
extremes are not clipped at zero: when the error turns back without crossing zero (after
a setpoint step, or with a trim far off) the thresholds follow it and the relay keeps
switching, where a zero-referenced extreme would stay 0 and let the loop run away.

Guards used on real flight controllers:

* an extremum counts (is *confirmed*) only after ``confirm_samples`` consecutive samples
  fail to beat it, and the relay leaves ``+h`` (``-h``) only after a maximum (minimum)
  has been confirmed since the switch into it;
* no switching within ``hold_time_s`` of the last switch.

At the first sample the output is ``+h`` if ``e >= 0`` else ``-h``; that sample counts as
a switch for the hold, and the first state may be left with both extremes at 0 (the
start is a plain relay). The output is ``bias + relay``.

White measurement noise inside the loop fakes extrema and threshold crossings: at 1 kHz
with 5 confirmation samples the QDrone roll cycle shortens by about 2 % at a noise
standard deviation of 1 % of the amplitude, 8 % at 2 %, and breaks up at 5 %.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dnnmrft_cli.errors import PhysicalRangeError
from dnnmrft_cli.serialise import Result

__all__ = ["MrftLaw", "MrftParameters", "run_mrft_law"]


@dataclass(frozen=True)
class MrftParameters(Result):
    """Parameters of one MRFT experiment.

    Attributes
    ----------
    beta : float
        Phase parameter in ``(-1, 1)`` (Eq. mrft_algorithm); the loop oscillates where
        the process phase is ``-pi + arcsin(beta)`` (Eq. hb).
    h : float
        Relay amplitude (> 0), in the units of the loop's command.
    bias : float
        Constant added to the relay (trim, e.g. hover thrust); ``u = bias +- h``.
    hold_time_s : float
        No switching within this time [s] after a switch (>= 0; 20 ms in flight).
    confirm_samples : int
        An extremum counts after this many consecutive samples fail to beat it (>= 1).

    """

    beta: float
    h: float
    bias: float = 0.0
    hold_time_s: float = 0.02
    confirm_samples: int = 5

    def __post_init__(self) -> None:
        for name in ("beta", "h", "bias", "hold_time_s"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                msg = f"MRFT {name} must be a number, got {value!r}"
                raise PhysicalRangeError(msg)
            if not math.isfinite(value):
                msg = f"MRFT {name} must be finite, got {value!r}"
                raise PhysicalRangeError(msg)
        if not -1.0 < self.beta < 1.0:
            msg = f"MRFT beta must be in (-1, 1), got {self.beta:g}"
            raise PhysicalRangeError(msg)
        if not self.h > 0:
            msg = f"MRFT relay amplitude h must be > 0, got {self.h:g}"
            raise PhysicalRangeError(msg)
        if self.hold_time_s < 0:
            msg = f"MRFT hold time must be >= 0 s, got {self.hold_time_s:g}"
            raise PhysicalRangeError(msg)
        count = self.confirm_samples
        if isinstance(count, bool) or not isinstance(count, (int, np.integer)) or count < 1:
            msg = f"MRFT confirm_samples must be an integer >= 1, got {count!r}"
            raise PhysicalRangeError(msg)

    def hold_steps(self, dt: float) -> int:
        """Samples at step ``dt`` [s] the relay stays put after a switch."""
        return math.ceil(self.hold_time_s / dt - 1e-9)
class MrftLaw:
    """The MRFT law running on ``size`` loops in lock step at sample time ``dt`` [s].

    Call :meth:`step` once per sample with the errors of all loops; it returns their
    outputs. State is kept in ``(size,)`` arrays and every step is a fixed number of
    numpy operations, whatever ``size`` is.

    Examples
    --------
    >>> law = MrftLaw(MrftParameters(beta=0.0, h=1.0, hold_time_s=0.0), size=2, dt=0.01)
    >>> law.step(np.array([0.5, -0.5])).tolist()
    [1.0, -1.0]
    >>> law.step(np.array([-0.1, -0.2])).tolist()
    [-1.0, -1.0]

    """

    def __init__(self, params: MrftParameters, size: int, dt: float) -> None:
        if not dt > 0:
            msg = f"MRFT sample time must be > 0 s, got {dt:g}"
            raise PhysicalRangeError(msg)
        if size < 1:
            msg = f"MRFT needs at least one loop, got {size}"
            raise PhysicalRangeError(msg)
        self.params = params
        self.size = size
        self.dt = dt
        self._hold = params.hold_steps(dt)
        self._threshold_gain = -params.beta
        self._started = False
        # Relay state s = +-1; every extreme is kept in the direction of s: z = s e.
        self._state = np.ones(size)
        self._candidate = np.zeros(size)  # max of z since the switch
        self._count = np.zeros(size, dtype=np.intp)  # samples failing to beat it
        self._confirmed = np.zeros(size)  # last confirmed extreme of z
        self._armed = np.ones(size, dtype=bool)  # an extreme confirmed since the switch
        self._since = np.zeros(size, dtype=np.intp)  # samples since the last switch

    @property
    def relay_state(self) -> NDArray[np.float64]:
        """Present relay sign of each loop (``+1`` or ``-1``), a copy."""
        return self._state.copy()

    @property
    def extremes(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Confirmed ``(e_max, e_min)`` of each loop since the switch into its state.

        The extreme of the other state is reported as 0, as is one not confirmed yet.
        """
        up = self._state > 0
        return np.where(up, self._confirmed, 0.0), np.where(up, 0.0, -self._confirmed)

    def step(self, error: ArrayLike) -> NDArray[np.float64]:
        """Outputs ``u (size,)`` for the errors ``e = r - y`` of this sample."""
        e = np.asarray(error, dtype=float).reshape(self.size)
        if not self._started:
            self._started = True
            self._state = np.where(e >= 0, 1.0, -1.0)
            self._candidate = np.abs(e)
            return self._output()
        z = self._state * e
        beat = z > self._candidate
        self._candidate = np.where(beat, z, self._candidate)
        self._count = np.where(beat, 0, self._count + 1)
        confirmed = self._count >= self.params.confirm_samples
        self._confirmed = np.where(confirmed, self._candidate, self._confirmed)
        self._armed |= confirmed
        self._since += 1
        leave = self._armed & (z < self._threshold_gain * self._confirmed)
        switch = leave & (self._since >= self._hold)
        if switch.any():
            self._state = np.where(switch, -self._state, self._state)
            # The switching sample starts the new state's extreme: -z in its direction.
            self._candidate = np.where(switch, -z, self._candidate)
            self._count = np.where(switch, 0, self._count)
            self._confirmed = np.where(switch, 0.0, self._confirmed)
            self._armed &= ~switch
            self._since = np.where(switch, 0, self._since)
        return self._output()

    def _output(self) -> NDArray[np.float64]:
        return np.asarray(self.params.bias + self.params.h * self._state)


def run_mrft_law(params: MrftParameters, error: ArrayLike, dt: float) -> NDArray[np.float64]:
    """Run the law over recorded errors: ``error (K,)`` or ``(N, K)`` gives ``u`` alike.

    Useful on logged errors and as a reference in tests; ``dt`` [s] is the sample time.
    """
    e = np.asarray(error, dtype=float)
    rows = np.atleast_2d(e)
    if e.ndim > 2 or rows.shape[1] == 0:
        msg = "errors must be a non-empty (K,) or (N, K) array"
        raise PhysicalRangeError(msg)
    law = MrftLaw(params, rows.shape[0], dt)
    u = np.empty_like(rows)
    for k in range(rows.shape[1]):
        u[:, k] = law.step(rows[:, k])
    return u.reshape(e.shape)
