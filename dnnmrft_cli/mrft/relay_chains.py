"""Relay chains in a logged command: alternating jumps with flat plateaus between them.

Steps 1-3 of the segment search (:mod:`dnnmrft_cli.mrft.segments`), on the logged
samples as they are (any rate, uneven, with gaps):

1. *Jumps.* A jump is a change of the command between two consecutive samples that is
   ``JUMP_RATIO`` (4) times larger than the changes just before and just after it (the
   command is flat around a relay switch), or the same over two consecutive
   changes of one sign (a sample logged halfway through the switch: preferred when that
   middle sample lies off both levels).
2. *Chains.* Consecutive jumps join a chain while they alternate in sign, their sizes
   stay within a factor ``SIZE_RATIO`` (1.4) of the chain's median size ``2h`` (a
   running median: two heaps), and the samples between two of them (a plateau, at
   least 2 samples) lie within ``LEVEL_TOLERANCE`` (15 %) of ``2h`` of the plateau's
   median, all but 5 % of them (isolated glitches). A plateau may hold runs of one or
   two samples at the other level: a short relay state that lost samples (its two
   jumps have no flat neighbours, so they are not found as jumps); it is split there.
   A plateau may differ from the previous one at the same level by ``LEVEL_DRIFT``
   (25 %) of ``2h`` (level jitter, a slowly varying trim); jumps under ``MINOR_RATIO``
   (35 %) of ``2h`` are part of the plateau (quantisation, jitter). The jumps at the
   ends of a chain must have a flat plateau at the right level outside them too (else
   they lead into normal flight and are dropped). A chain of at least
   ``MIN_SWITCHES`` jumps is a candidate; it runs from the first sample of the plateau
   before its first jump to the last sample of the plateau after its last jump, each as
   long as the command stays as close to the level as on the chain's own plateaus, and
   at most as long as the chain's longest plateau.
3. *Quantisation.* A candidate is dropped when the command outside every candidate
   changes at least ``QUANTISED_CHANGES`` (20) times, each time by a whole multiple of
   ``2h``: the two levels are neighbouring values of a quantised controller output (a
   loop closed through a quantiser oscillates much like a relay).

Each jump costs a bounded amount of work (its plateau, the last two levels, a heap
update), so a chain of any length is found in time linear in its samples.
"""

from __future__ import annotations

import heapq
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "JUMP_RATIO",
    "LEVEL_DRIFT",
    "LEVEL_TOLERANCE",
    "MINOR_RATIO",
    "MIN_PLATEAU_SAMPLES",
    "MIN_SWITCHES",
    "QUANTISED_CHANGES",
    "SIZE_RATIO",
    "Chain",
    "Jump",
    "chain_extent",
    "find_chains",
    "outside_changes",
    "quantisation_step",
]

Array = NDArray[np.float64]

#: A jump exceeds every neighbouring sample-to-sample change by this factor.
JUMP_RATIO = 4.0
#: Jumps of a chain stay within this factor of its median size.
SIZE_RATIO = 1.4
#: Samples of a plateau lie within this fraction of ``2h`` of its median.
LEVEL_TOLERANCE = 0.15
#: Consecutive plateaus at the same level differ by at most this fraction of ``2h``.
LEVEL_DRIFT = 0.25
#: Jumps below this fraction of ``2h`` are part of a plateau.
MINOR_RATIO = 0.35
#: Fewest switches of a segment.
MIN_SWITCHES = 4
#: Fewest samples on a plateau between two switches.
MIN_PLATEAU_SAMPLES = 2
#: Changes of the command outside the candidates that show it is quantised.
QUANTISED_CHANGES = 20


@dataclass(frozen=True)
class Jump:
    """A relay switch in the command: its last old and first new sample, sign, size."""

    before: int  # last sample at the old level
    after: int  # first sample at the new level
    sign: int
    size: float


def _jumps(u: Array) -> list[Jump]:
    """Sample-to-sample changes that stand out of their neighbours (module docstring)."""
    du = np.diff(u)
    s = np.abs(du)
    n = s.size
    if n == 0:
        return []
    floor = 1e-12 * max(1.0, float(np.max(np.abs(u))))
    pad = np.concatenate([[0.0], s, [0.0, 0.0]])  # s[k] is pad[k + 1]
    # One step k: neighbours k-1 and k+1 (a plateau of two samples has its jumps at
    # k-2 and k+2, so it stays visible).
    one = (s > JUMP_RATIO * np.maximum(pad[0:n], pad[2 : n + 2])) & (s > floor)
    # Two steps k, k+1 of one sign: neighbours k-1 and k+2.
    two = np.zeros(n, dtype=bool)
    size2 = np.zeros(n)
    if n >= 2:
        same = np.sign(du[:-1]) * np.sign(du[1:]) > 0
        size2[:-1] = np.abs(du[:-1] + du[1:])
        near2 = np.maximum(pad[0 : n - 1], pad[3 : n + 2])
        two[:-1] = same & (size2[:-1] > JUMP_RATIO * near2) & (size2[:-1] > floor)
    # A two-step jump wins when its middle sample is off both levels (a one-step jump
    # would leave it on a plateau), or when neither step stands out on its own.
    split = np.zeros(n, dtype=bool)
    split[:-1] = np.minimum(s[:-1], s[1:]) > LEVEL_TOLERANCE * size2[:-1]
    jumps: list[Jump] = []
    last_after = -1
    for index in np.flatnonzero(one | two):
        k = int(index)
        if k < last_after:
            continue
        use_two = bool(two[k] and (split[k] or not (one[k] or one[k + 1])))
        if not use_two and not one[k]:
            continue
        after = k + 2 if use_two else k + 1
        change = float(u[after] - u[k])
        jumps.append(Jump(k, after, 1 if change > 0 else -1, abs(change)))
        last_after = after
    return jumps


@dataclass
class _RunningMedian:
    """Median of a growing list of numbers: two heaps, ``O(log n)`` per number."""

    low: list[float] = field(default_factory=list)  # negated: a max-heap
    high: list[float] = field(default_factory=list)

    def add(self, value: float) -> None:
        if not self.low or value <= -self.low[0]:
            heapq.heappush(self.low, -value)
        else:
            heapq.heappush(self.high, value)
        if len(self.low) > len(self.high) + 1:
            heapq.heappush(self.high, -heapq.heappop(self.low))
        elif len(self.high) > len(self.low):
            heapq.heappush(self.low, -heapq.heappop(self.high))

    @property
    def value(self) -> float:
        if len(self.low) > len(self.high):
            return -self.low[0]
        return (-self.low[0] + self.high[0]) / 2


@dataclass
class Chain:
    """Alternating jumps and the medians of the plateaus between consecutive ones."""

    jumps: list[Jump]
    levels: list[float]
    _median: _RunningMedian | None = field(default=None, repr=False)

    @property
    def size(self) -> float:
        """Median jump size ``2h`` (kept up to date as jumps are added)."""
        if self._median is None:
            self._median = _RunningMedian()
            for jump in self.jumps:
                self._median.add(jump.size)
        return self._median.value

    def add(self, jumps: list[Jump], levels: list[float]) -> None:
        """Append jumps and plateau levels."""
        self.jumps.extend(jumps)
        self.levels.extend(levels)
        if self._median is not None:
            for jump in jumps:
                self._median.add(jump.size)

    def drop(self, first: bool) -> None:
        """Remove the first (or last) jump and the plateau level beside it."""
        self.jumps.pop(0 if first else -1)
        self.levels.pop(0 if first else -1)
        self._median = None  # rebuilt on the next use


def _median(values: Array) -> float:
    """``np.median`` of a short array, without its overhead (one sort)."""
    ordered = np.sort(values)
    half = ordered.size // 2
    if ordered.size % 2:
        return float(ordered[half])
    return float(0.5 * (ordered[half - 1] + ordered[half]))


def _flat(plateau: Array, size: float) -> tuple[bool, float]:
    level = _median(plateau)
    off = np.abs(plateau - level) > LEVEL_TOLERANCE * size
    return bool(np.count_nonzero(off) <= int(0.05 * plateau.size)), level


def _split_plateau(
    u: Array, start: int, at_other: NDArray[np.bool_], sign: int, size: float
) -> tuple[list[Jump], list[float]] | None:
    """Split a plateau at runs of 1-2 samples at the other level (short relay states)."""
    seg = u[start : start + at_other.size]
    runs = np.diff(np.concatenate([[0], at_other.astype(np.int8), [0]]))
    run_starts, run_stops = np.flatnonzero(runs == 1), np.flatnonzero(runs == -1)
    if at_other[0] or at_other[-1] or np.any(run_stops - run_starts > 2):
        return None
    jumps: list[Jump] = []
    levels: list[float] = []
    piece = 0
    for a, b in zip(run_starts.tolist(), run_stops.tolist(), strict=True):
        flat, level = _flat(seg[piece:a], size)
        if not flat:
            return None
        levels.extend([level, _median(seg[a:b])])
        into = abs(float(u[start + a] - u[start + a - 1]))
        out = abs(float(u[start + b] - u[start + b - 1]))
        jumps.append(Jump(start + a - 1, start + a, -sign, into))
        jumps.append(Jump(start + b - 1, start + b, sign, out))
        piece = b
    flat, level = _flat(seg[piece:], size)
    return (jumps, [*levels, level]) if flat else None


def _plateau(
    u: Array, start: int, stop: int, other: float, sign: int, size: float
) -> tuple[list[Jump], list[float]] | None:
    """The samples ``u[start..stop]`` between two jumps of a chain, as plateaus.

    Returns the jumps of any short states inside it and the levels of the pieces;
    ``None`` when this is not a plateau. ``sign`` is that of the jump before it.
    """
    if stop < start:
        return None
    seg = u[start : stop + 1]
    at_other = np.abs(seg - other) <= LEVEL_TOLERANCE * size
    if at_other.any():
        return _split_plateau(u, start, at_other, sign, size)
    flat, level = _flat(seg, size)
    return ([], [level]) if flat and seg.size >= MIN_PLATEAU_SAMPLES else None


def _extend(chain: Chain, jump: Jump, u: Array) -> bool:
    """Append ``jump`` (and any short state before it) to ``chain`` if it continues it."""
    last = chain.jumps[-1]
    size = chain.size
    if jump.sign != -last.sign or not 1 / SIZE_RATIO <= jump.size / size <= SIZE_RATIO:
        return False
    other = chain.levels[-1] if chain.levels else float(u[last.before])
    found = _plateau(u, last.after, jump.before, other, last.sign, size)
    if found is None:
        return False
    inserted, levels = found
    if any(not 1 / SIZE_RATIO <= j.size / size <= SIZE_RATIO for j in inserted):
        return False
    # Each new level against the one two plateaus before it (the same relay level).
    merged = chain.levels[-2:] + levels
    for m in range(max(len(merged) - len(levels), 2), len(merged)):
        if abs(merged[m] - merged[m - 2]) > LEVEL_DRIFT * size:
            return False
    chain.add([*inserted, jump], levels)
    return True


def find_chains(u: Array) -> list[Chain]:
    """Alternating chains of jumps with flat plateaus between them (module docstring)."""
    chains: list[Chain] = []
    current: Chain | None = None
    for jump in _jumps(u):
        if current is None:
            current = Chain([jump], [])
        elif jump.size < MINOR_RATIO * current.size:
            continue
        elif not _extend(current, jump, u):
            chains.append(current)
            current = Chain([jump], [])
    if current is not None:
        chains.append(current)
    for chain in chains:
        _trim(chain, u)
    return [c for c in chains if len(c.jumps) >= MIN_SWITCHES]


def _outer_plateau_ok(chain: Chain, samples: Array, same_level: int) -> bool:
    """The samples beyond an end jump are a plateau at the chain's level there."""
    size = chain.size
    if samples.size < MIN_PLATEAU_SAMPLES:
        return False
    if np.any(np.abs(samples - samples[0]) > LEVEL_TOLERANCE * size):
        return False
    if len(chain.levels) > abs(same_level):
        return abs(_median(samples) - chain.levels[same_level]) <= LEVEL_DRIFT * size
    return True


def _trim(chain: Chain, u: Array) -> None:
    """Drop end jumps that lead out of the relay (into or out of normal flight).

    Plateaus inside a chain are checked as it grows; the ones before its first jump and
    after its last are checked here: their first ``MIN_PLATEAU_SAMPLES`` samples must be
    flat and at the level of the plateau two jumps further in.
    """
    while len(chain.jumps) >= 2:
        last = chain.jumps[-1]
        if _outer_plateau_ok(chain, u[last.after : last.after + MIN_PLATEAU_SAMPLES], -2):
            break
        chain.drop(first=False)
    while len(chain.jumps) >= 2:
        first = chain.jumps[0]
        before = u[max(first.before - MIN_PLATEAU_SAMPLES + 1, 0) : first.before + 1]
        if _outer_plateau_ok(chain, before, 1):
            break
        chain.drop(first=True)


def chain_extent(u: Array, chain: Chain, t: Array) -> tuple[int, int]:
    """First and last sample of a chain's segment: the outer plateaus included.

    Each outer plateau runs while the command stays at the level as closely as it does
    on the chain's own plateaus (twice their 95th-percentile deviation, at most
    ``LEVEL_TOLERANCE``), and at most as long as the chain's longest plateau.
    """
    size = chain.size
    pairs = list(zip(chain.jumps[:-1], chain.jumps[1:], strict=True))
    longest = max(t[b.before] - t[a.after] for a, b in pairs)
    deviation = np.concatenate(
        [
            np.abs(u[a.after : b.before + 1] - lv)
            for (a, b), lv in zip(pairs, chain.levels, strict=True)
        ]
    )
    tolerance = min(LEVEL_TOLERANCE * size, 2 * float(np.quantile(deviation, 0.95)) + 1e-6 * size)
    first, last = chain.jumps[0], chain.jumps[-1]
    start, level = first.before, u[first.before]
    while (
        start > 0
        and abs(u[start - 1] - level) <= tolerance
        and t[first.before] - t[start - 1] <= longest
    ):
        start -= 1
    stop, level = last.after, u[last.after]
    while (
        stop < u.size - 1
        and abs(u[stop + 1] - level) <= tolerance
        and t[stop + 1] - t[last.after] <= longest
    ):
        stop += 1
    return start, stop


def outside_changes(u: Array, extents: list[tuple[int, int]]) -> Array:
    """Sizes of the command's changes between samples outside every candidate."""
    outside = np.ones(u.size, dtype=bool)
    for start, stop in extents:
        outside[start + 1 : stop] = False
    du = np.abs(np.diff(u))
    return np.asarray(du[outside[1:] & outside[:-1] & (du > 0)])


def quantisation_step(changes: Array, step: float) -> bool:
    """The two levels are one step of a quantised command (module docstring, step 3)."""
    changes = changes[changes > 1e-9 * step]
    if changes.size < QUANTISED_CHANGES:
        return False
    ratio = changes / step
    return bool(np.all(np.abs(ratio - np.round(ratio)) <= 0.01) and np.all(ratio > 0.5))
