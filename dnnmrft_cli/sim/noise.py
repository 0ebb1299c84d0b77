"""White noise for the kernel: normals drawn from a table at xorshift64* indices."""

from __future__ import annotations

import numpy as np

from dnnmrft_cli.sim.jit import jit

__all__ = ["GAUSS_TABLE_SIZE", "gauss"]

#: Samples in the table of normals the sensor noise is drawn from (a power of two).
GAUSS_TABLE_SIZE = 1 << 13


@jit(inline="always")
def gauss(rng: np.ndarray, table: np.ndarray, v: int) -> float:
    """A standard normal: a draw from ``table`` (i.i.d. normals) at a xorshift64* index.

    The table (:data:`GAUSS_TABLE_SIZE` samples, shared by all vehicles) makes a draw a
    few nanoseconds instead of a logarithm and a square root; draws are independent, each
    uniform over the table, so the noise is white with the table's (normal) distribution.
    """
    x = rng[v]
    x ^= x >> np.uint64(12)
    x ^= x << np.uint64(25)
    x ^= x >> np.uint64(27)
    rng[v] = x
    i = ((x * np.uint64(2685821657736338717)) >> np.uint64(40)) & np.uint64(table.size - 1)
    value: float = table[i]
    return value
