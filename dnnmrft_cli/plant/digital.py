"""The controller as it will fly: its rate, how it forms the derivative, any filter on it.

Margins, the ISE, the trade-off, tuning and the simulator take one
:class:`DigitalController` per loop. ``rate_hz=None`` is the continuous PID of
:mod:`dnnmrft_cli.plant.controller` (the paper's loops). A rate makes the loop the one a
digital controller runs: the process behind a zero-order hold, sampled at the
controller's rate, and the law::

    u[k] = kp e[k] + I[k] - kd D[k],      I[k+1] = I[k] + ki T e[k]

with ``T = 1 / rate_hz`` and ``D[k]`` the derivative: the measured rate (a gyro, a
velocity estimate) sampled with the output (``"measured"``), or the backward difference
``(y[k] - y[k-1]) / T`` (``"difference"``); optionally low-passed by a first-order filter
at ``derivative_filter_hz`` (``D_f[k] = a D_f[k-1] + (1 - a) D[k]``, ``a = e^{-2 pi f T}``).
The integral uses the error up to the previous sample (the update after the output), as
PX4's and ArduPilot's rate controllers do.

>>> DigitalController(500.0).describe()
'500 Hz, measured derivative'
>>> DigitalController.parse_rates("roll=500,y=250", ("roll", "y"))
{'roll': 500.0, 'y': 250.0}
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar, Literal

from dnnmrft_cli.errors import SpecError
from dnnmrft_cli.loops import find_loop
from dnnmrft_cli.serialise import Result

__all__ = ["CONTINUOUS", "DERIVATIVES", "Derivative", "DigitalController"]

Derivative = Literal["measured", "difference"]
DERIVATIVES: tuple[Derivative, ...] = ("measured", "difference")


@dataclass(frozen=True)
class DigitalController(Result):
    """One loop's controller timing: ``rate_hz`` (``None``: continuous), derivative form."""

    #: Rates accepted, Hz: below 1 Hz no multirotor loop runs, above 100 kHz none samples.
    RATE_RANGE: ClassVar[tuple[float, float]] = (1.0, 1e5)

    rate_hz: float | None = None
    derivative: Derivative = "measured"
    derivative_filter_hz: float | None = None

    def __post_init__(self) -> None:
        lo, hi = self.RATE_RANGE
        for name in ("rate_hz", "derivative_filter_hz"):
            value = getattr(self, name)
            if value is None:
                continue
            if isinstance(value, bool) or not isinstance(value, int | float):
                msg = f"controller {name} must be a number of Hz, got {value!r}"
                raise SpecError(msg)
            if not (math.isfinite(value) and lo <= value <= hi):
                msg = f"controller {name} must lie in [{lo:g}, {hi:g}] Hz, got {value:g}"
                raise SpecError(msg)
            object.__setattr__(self, name, float(value))
        if self.derivative not in DERIVATIVES:
            msg = f"derivative must be one of {', '.join(DERIVATIVES)}, got {self.derivative!r}"
            raise SpecError(msg)
        if self.rate_hz is None and (
            self.derivative != "measured" or self.derivative_filter_hz is not None
        ):
            msg = "a continuous controller has a measured derivative and no filter"
            raise SpecError(msg)

    @property
    def sampled(self) -> bool:
        """True for a digital controller (a rate), False for the continuous PID."""
        return self.rate_hz is not None

    @property
    def period_s(self) -> float:
        """Sample time ``T`` in seconds (``0`` for the continuous PID)."""
        return 0.0 if self.rate_hz is None else 1.0 / self.rate_hz

    @property
    def nyquist_rad_s(self) -> float:
        """``pi / T`` (``inf`` for the continuous PID)."""
        return math.inf if self.rate_hz is None else math.pi * self.rate_hz

    def describe(self) -> str:
        """``"500 Hz, measured derivative"`` or ``"continuous"``."""
        if self.rate_hz is None:
            return "continuous"
        text = f"{self.rate_hz:g} Hz, {self.derivative} derivative"
        if self.derivative_filter_hz is not None:
            text += f" filtered at {self.derivative_filter_hz:g} Hz"
        return text

    @staticmethod
    def parse_rates(text: str, loops: tuple[str, ...]) -> dict[str, float]:
        """``"500"`` (every loop of ``loops``) or ``"roll=500,y=250"``, in Hz (aliases too)."""
        text = text.strip()
        if not text:
            msg = "--controller-rate is empty; expected e.g. 500 or roll=500,y=250"
            raise SpecError(msg)
        if "=" not in text:
            return dict.fromkeys(loops, _rate(text, "--controller-rate"))
        rates: dict[str, float] = {}
        for part in text.split(","):
            given, _, value = part.partition("=")
            found = find_loop(given)
            name = given.strip() if found is None else found.name
            if name not in loops:
                msg = f"--controller-rate: no loop {name!r} here; loops: {', '.join(loops)}"
                raise SpecError(msg)
            if name in rates:
                msg = f"--controller-rate: {name!r} is given twice"
                raise SpecError(msg)
            rates[name] = _rate(value, f"--controller-rate {name}")
        return rates


def _rate(text: str, what: str) -> float:
    try:
        value = float(text)
    except ValueError:
        msg = f"{what}: not a number of Hz: {text.strip()!r}"
        raise SpecError(msg) from None
    lo, hi = DigitalController.RATE_RANGE
    if not (math.isfinite(value) and lo <= value <= hi):
        msg = f"{what}: a rate must lie in [{lo:g}, {hi:g}] Hz, got {text.strip()}"
        raise SpecError(msg)
    return value


#: The paper's continuous PID.
CONTINUOUS = DigitalController()
