"""Whether a candidate's cycles make it an MRFT segment (step 4 of the segment search).

A candidate (:mod:`.relay_chains`) is kept when its periods are resolved (timing
uncertainty at most ``TIMING_NOISE``, 20 %), regular over its steady cycles (robust
period spread at most ``REGULARITY``, 10 %, plus twice the timing uncertainty), and,
with the output: the output comes back after each cycle (median change over a cycle at
most ``OUTPUT_RETURN``, 30 %, of its peak-to-peak) and the betas the switches imply
agree (standard deviation at most ``BETA_SPREAD``, 0.2) and lie in ``(-1, 1)``. Without
the output, three regular steady cycles are needed. Implied betas from
``INVERTED_BETA`` (0.98) up mean the output is logged with the opposite sign.
"""

from __future__ import annotations

import numpy as np

from dnnmrft_cli.mrft.cycles import CycleAnalysis

__all__ = [
    "BETA_SPREAD",
    "INVERTED_BETA",
    "OUTPUT_RETURN",
    "REGULARITY",
    "TIMING_NOISE",
    "follows_output",
    "is_mrft",
    "regular",
]

#: Largest relative timing uncertainty of a period.
TIMING_NOISE = 0.2
#: Largest robust spread of the steady periods (beyond the timing uncertainty).
REGULARITY = 0.1
#: Largest median change of the output over a cycle, over its peak-to-peak.
OUTPUT_RETURN = 0.3
#: Largest standard deviation of the per-cycle betas of an MRFT segment.
BETA_SPREAD = 0.2
#: Implied betas from this value up mean the output is logged with the opposite sign.
INVERTED_BETA = 0.98


def regular(cycles: CycleAnalysis, with_output: bool) -> bool:
    """Resolved and regular switching (module docstring)."""
    if cycles.n_steady == 0 or not cycles.timing_noise <= TIMING_NOISE:
        return False
    if cycles.n_steady >= 3:
        return bool(cycles.period_scatter <= REGULARITY + 2 * cycles.timing_noise)
    return with_output


def follows_output(cycles: CycleAnalysis, highest: float = 1.0) -> bool:
    """The output oscillates with the relay and every switch implies one beta < ``highest``."""
    if not cycles.output_return <= OUTPUT_RETURN:
        return False
    betas = cycles.betas[cycles.steady_from :]
    betas = betas[np.isfinite(betas)]
    if betas.size == 0:
        return False
    spread = float(np.std(betas)) if betas.size > 1 else 0.0
    return bool(-1 < np.median(betas) < highest and spread <= BETA_SPREAD)


def is_mrft(cycles: CycleAnalysis, with_output: bool) -> bool:
    """Whether a candidate's cycles make it an MRFT segment (module docstring)."""
    return regular(cycles, with_output) and (not with_output or follows_output(cycles))
