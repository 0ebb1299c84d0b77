"""The non-parametric baseline DNN-MRFT is judged against: MRFT, describing function, a fixed rule.

No network and no model: the MRFT test gives the period ``T0`` and the output amplitude
``a0`` for the relay amplitude ``h``; the describing function (Eq. hb) reads the process
gain at the test frequency ``W0 = 2 pi / T0`` as ``|G(j W0)| = pi a0 / (4 h)``, and a
fixed homogeneous rule (:mod:`dnnmrft_cli.tuning.homogeneous_rules`: ``Kp = c1 / |G|``,
``Td = c3 T0``, ``Kd = Kp Td``) gives the PD gains.

* Inner loops: the seed's rule, beta -0.73, ``c1 = 0.3849``, ``c3 = 0.3817`` (the
  phase-margin form at a nominal 20.5 deg).
* Lateral loops: the PD rule that ``dnnmrft tune`` finds for a typical cascade, the
  centres (geometric means) of the seed's boxes: inner ``T_prop`` 0.0671 s, ``T1``
  0.632 s, ``tau`` 3.87 ms, closed by its optimal PD; lateral ``T2`` 1.095 s, ``tau``
  8.66 ms. Its ISE-optimal outer PD is the rule's phase-margin form at beta -0.8637
  (``c1`` 0.3327, ``c3`` 0.4511, nominal phase margin 10.8 deg); the baseline flies
  the lateral test at that beta. :func:`typical_lateral_rule` recomputes it (the
  tests check the constants against it).

The rule's nominal phase margin (the margin it promises if the describing function were
exact) is its only margin prediction; it predicts no gain margin.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from dnnmrft_cli.errors import NothingUsableError
from dnnmrft_cli.loops import MRFT_BETA
from dnnmrft_cli.mrft.segments import MrftSegment
from dnnmrft_cli.plant.controller import PidGains
from dnnmrft_cli.plant.models import InnerProcess, LateralProcess
from dnnmrft_cli.serialise import Result

__all__ = [
    "INNER_RULE",
    "LATERAL_RULE",
    "BaselineTuning",
    "FixedRule",
    "baseline_tuning",
    "describing_function_gain",
    "typical_lateral_rule",
    "typical_processes",
]


@dataclass(frozen=True)
class FixedRule(Result):
    """A fixed homogeneous PD rule: the MRFT ``beta`` it is flown at, ``c1`` and ``c3``."""

    beta: float
    c1: float
    c3: float

    @property
    def nominal_phase_margin_deg(self) -> float:
        """The phase margin at ``W0`` were the describing function exact (PM form).

        The PD's lead at ``W0`` is ``arctan(2 pi c3)``; the process phase there is
        ``-pi + arcsin(beta)``.
        """
        return math.degrees(math.atan(2 * math.pi * self.c3) + math.asin(self.beta))

    def gains(self, period_s: float, magnitude: float) -> PidGains:
        """PD gains for the test point ``(T0, |G(j W0)|)``."""
        kp = self.c1 / magnitude
        return PidGains(kp=kp, ki=0.0, kd=kp * self.c3 * period_s)


#: The seed's fixed rule for inner loops.
INNER_RULE = FixedRule(beta=MRFT_BETA, c1=0.3849, c3=0.3817)
#: ``dnnmrft tune``'s rule on the typical cascade (module docstring).
LATERAL_RULE = FixedRule(beta=-0.8637, c1=0.3327, c3=0.4511)


@dataclass(frozen=True)
class BaselineTuning(Result):
    """The baseline's reading of one MRFT segment and the gains it gives."""

    rule: FixedRule
    period_s: float
    magnitude: float
    gains: PidGains
    nominal_phase_margin_deg: float


def describing_function_gain(segment: MrftSegment) -> float:
    """``|G(j W0)| = pi a0 / (4 h)`` from the segment's amplitude and relay amplitude."""
    return math.pi * segment.amplitude / (4.0 * segment.h)


def baseline_tuning(segment: MrftSegment, rule: FixedRule) -> BaselineTuning:
    """The baseline's gains from one segment (module docstring)."""
    magnitude = describing_function_gain(segment)
    period = segment.period_s
    if not (math.isfinite(magnitude) and magnitude > 0 and math.isfinite(period) and period > 0):
        msg = "the MRFT segment has no measured period and amplitude for the describing function"
        raise NothingUsableError(msg)
    return BaselineTuning(
        rule, period, magnitude, rule.gains(period, magnitude), rule.nominal_phase_margin_deg
    )


def typical_processes() -> tuple[InnerProcess, LateralProcess]:
    """The typical cascade of the lateral rule: the centres of the seed's boxes."""
    from dnnmrft_cli.identification.domains import INNER_BOX, LATERAL_BOX

    def centre(lows: tuple[float, ...], highs: tuple[float, ...]) -> NDArray[np.float64]:
        return np.asarray(np.sqrt(np.asarray(lows) * np.asarray(highs)), dtype=float)

    inner = INNER_BOX.inner_processes(centre(INNER_BOX.lows, INNER_BOX.highs))[0]
    outer = LATERAL_BOX.lateral_processes(centre(LATERAL_BOX.lows, LATERAL_BOX.highs))[0]
    return inner, outer


def typical_lateral_rule() -> FixedRule:
    """The rule behind ``dnnmrft tune``'s outer PD on the typical cascade (module docstring)."""
    from dnnmrft_cli.tuning.results import tune

    inner, outer = typical_processes()
    rule = tune("y", outer, inner=inner).rule
    return FixedRule(beta=rule["beta"], c1=rule["c1"], c3=rule["c3"])
