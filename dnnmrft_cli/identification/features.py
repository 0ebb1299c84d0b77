"""The network's input: one steady MRFT cycle as a fixed-length feature vector.

Method-notes section 5 feeds the network the last full steady cycle at 1 kHz, zero-padded
to 1000 * ceil(longest period) samples (3000 inputs for the inner domain). Here the same
cycle is described by ``PHASE_POINTS`` samples of the normalised output over the cycle's
phase (from one rising edge of the relay to the next), plus three scalars:

* ``log(period)`` [log s]: time is not normalised, the period is information;
* the duty cycle of the relay (the fraction of the cycle at ``+h``), which carries the
  relay bias;
* the beta implied by the switching points (what the real-time guards and the law
  produced), because the guards move it.

Resampling over the phase rather than padding makes the input independent of the
period's length and of the logging rate (the cycle is already a 1 kHz spline of the
logged samples), and 67 inputs instead of 3000 let a network of a few tens of thousands
of weights do the job: the shipped weights stay far below 10 MB and train in minutes.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from dnnmrft_cli.loops import MRFT_BETA
from dnnmrft_cli.mrft.last_cycle import LastCycle

__all__ = [
    "FEATURES",
    "FEATURE_VERSION",
    "PHASE_POINTS",
    "cycle_features",
    "lateral_input",
]

#: Samples of the normalised output over one cycle.
PHASE_POINTS = 64
#: Length of a feature vector.
FEATURES = PHASE_POINTS + 3
#: Stored in the network's metadata; a network trained on other features is refused.
FEATURE_VERSION = "phase64+logT+duty+beta/1"


def cycle_features(cycle: LastCycle, beta: float) -> NDArray[np.float64]:
    """The feature vector of one cycle (module docstring); ``beta`` as measured.

    A ``beta`` that is not finite (no switching point carried it) enters as the
    seed's -0.73, the value the tests are flown at.
    """
    y = np.asarray(cycle.y, dtype=float)
    n = y.size
    phase = np.arange(PHASE_POINTS) * (n / PHASE_POINTS)
    shape = np.interp(phase, np.arange(n), y)
    duty = float(np.mean(np.asarray(cycle.u) > 0))
    measured = beta if math.isfinite(beta) else MRFT_BETA
    return np.concatenate([shape, [math.log(cycle.period_s), duty, measured]])


def lateral_input(
    features: NDArray[np.float64], inner_class: int, inner_classes: int
) -> NDArray[np.float64]:
    """The lateral network's input: the cycle's features and the inner class, one-hot."""
    one_hot = np.zeros(inner_classes)
    one_hot[inner_class] = 1.0
    return np.concatenate([np.asarray(features, dtype=float), one_hot])
