"""The linear controller law of every loop: PID with the derivative on the measurement.

``u = kp e + ki integral(e) - kd dy/dt`` with ``e = r - y`` (method-notes section 3):
no derivative kick on reference steps. The loop transfer function ``C(s) P(s)`` with
``C(s) = kp + ki/s + kd s`` is the same as for a textbook PID, so margins do not depend
on where the derivative acts; the closed-loop responses to the reference do.
Gains are in the log's units.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from dnnmrft_cli.errors import PhysicalRangeError, SpecError
from dnnmrft_cli.plant.models import parse_assignments
from dnnmrft_cli.serialise import Result

__all__ = ["PidGains"]


@dataclass(frozen=True)
class PidGains(Result):
    """PID gains ``kp`` [u/y], ``ki`` [u/(y s)], ``kd`` [u s/y]; ``ki = 0`` is a PD.

    Each gain is a finite number in ``[0, MAX_GAIN]``; anything else (NaN, a negative
    or an absurdly large gain, a boolean) is refused with :class:`PhysicalRangeError`.
    """

    #: Largest gain accepted, in any unit: far beyond any multirotor loop.
    MAX_GAIN: ClassVar[float] = 1e9

    kp: float
    ki: float = 0.0
    kd: float = 0.0

    def __post_init__(self) -> None:
        for name in ("kp", "ki", "kd"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | float | np.floating):
                msg = f"gain {name} must be a number, got {value!r}"
                raise PhysicalRangeError(msg)
            if not (math.isfinite(value) and 0.0 <= value <= self.MAX_GAIN):
                msg = (
                    f"gain {name} must be in [0, {self.MAX_GAIN:g}], not {float(value):g} "
                    "(u = kp e + ki integral(e) - kd dy/dt)"
                )
                raise PhysicalRangeError(msg)
            object.__setattr__(self, name, float(value))

    @classmethod
    def from_spec(cls, text: str, what: str = "gains") -> PidGains:
        """Parse ``"kp=1.2,kd=0.3"`` (``ki`` and ``kd`` default to 0)."""
        values = parse_assignments(text, what)
        unknown = sorted(set(values) - {"kp", "ki", "kd"})
        if unknown:
            msg = f"{what}: unknown gain(s) {', '.join(unknown)}; expected kp, ki, kd"
            raise SpecError(msg)
        if "kp" not in values:
            msg = f"{what}: kp is required"
            raise SpecError(msg)
        negative = [k for k, v in values.items() if v < 0]
        if negative:
            shown = ", ".join(f"{k}={values[k]:g}" for k in negative)
            msg = f"{what}: gains must be >= 0 (u = kp e + ki integral(e) - kd dy/dt), got {shown}"
            raise SpecError(msg)
        return cls(values["kp"], values.get("ki", 0.0), values.get("kd", 0.0))

    @property
    def integrators(self) -> int:
        """Poles at the origin the controller adds to the loop (1 with an I term)."""
        return 1 if self.ki != 0.0 else 0

    def frequency_response(self, omega: NDArray[np.float64]) -> NDArray[np.complex128]:
        """``C(j omega) = kp + ki/(j omega) + kd j omega``."""
        s = 1j * np.asarray(omega, dtype=float)
        return np.asarray(self.kp + self.ki / s + self.kd * s, dtype=complex)
