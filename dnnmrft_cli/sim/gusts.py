"""Gust tables: the wind's mean plus Dryden-type gusts, sampled ahead of a flight."""

from __future__ import annotations

import math
import sys

import numpy as np
from numba import prange  # type: ignore[import-untyped]

from dnnmrft_cli.sim import jit as _jit
from dnnmrft_cli.sim import noise
from dnnmrft_cli.sim.jit import jit
from dnnmrft_cli.sim.noise import gauss

__all__ = ["gust_tables"]


@jit(parallel=True)
def gust_tables(
    mean: np.ndarray,
    sigma: np.ndarray,
    a: np.ndarray,
    ramp_steps: np.ndarray,
    n: int,
    rng: np.ndarray,
    table: np.ndarray,
) -> np.ndarray:
    """Wind samples ``(rows, n, 3)``: ``mean`` plus AR(1) gusts, smoothly ramped in.

    Per row and axis ``g[0] ~ N(0, sigma^2)``, ``g[i] = a g[i-1] + sigma sqrt(1 - a^2) z``
    (the Dryden longitudinal form sampled exactly); the sum is multiplied by the
    smoothstep of ``i / ramp_steps`` (1 when ``ramp_steps`` is 0).
    """
    rows = mean.shape[0]
    out = np.empty((rows, n, 3))
    for r in prange(rows):
        scale = sigma[r] * math.sqrt(max(1.0 - a[r] * a[r], 0.0))
        for c in range(3):
            g = sigma[r] * gauss(rng, table, r) if sigma[r] > 0.0 else 0.0
            for i in range(n):
                if i > 0 and sigma[r] > 0.0:
                    g = a[r] * g + scale * gauss(rng, table, r)
                x = min(i / ramp_steps[r], 1.0) if ramp_steps[r] > 0.0 else 1.0
                out[r, i, c] = (mean[r, c] + g) * (x * x * (3.0 - 2.0 * x))
    return out


_jit.guard_cache(gust_tables, (_jit, noise, sys.modules[__name__]))
