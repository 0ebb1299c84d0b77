"""MRFT segments in a logged command signal, one loop at a time.

An MRFT segment is a stretch of the log where the loop's command is a two-level
switching signal ``bias +- h`` (Eq. mrft_algorithm: the relay plus its trim) that
switches at least ``MIN_SWITCHES`` (4) times, regularly, and, when the output is
logged, in step with the output's extremes. Normal closed-loop flight (a PID output:
continuous), sinusoids and noise give none.

Detection works on the logged samples as they are (any rate, uneven, with gaps):

1. *Jumps.* A jump is a change of the command between two consecutive samples that is
   ``JUMP_RATIO`` (4) times larger than the changes just before and just after it (the
   command is flat around a relay switch), or the same over two consecutive
   changes of one sign (a sample logged halfway through the switch: preferred when that
   middle sample lies off both levels).
2. *Chains.* Consecutive jumps join a chain while they alternate in sign, their sizes
   stay within a factor ``SIZE_RATIO`` (1.4) of the chain's median size ``2h``, and the
   samples between two of them (a plateau, at least 2 samples) lie within
   ``LEVEL_TOLERANCE`` (15 %) of ``2h`` of the plateau's median, all but 5 % of them
   (isolated glitches). A plateau may hold runs of one or two samples at the other
   level: a short relay state that lost samples (its two jumps have no flat
   neighbours, so they are not found as jumps); it is split there. A plateau may differ
   from the previous one at the same level by ``LEVEL_DRIFT`` (25 %) of ``2h`` (level
   jitter, a slowly varying trim); jumps under ``MINOR_RATIO`` (35 %) of ``2h`` are
   part of the plateau (quantisation, jitter). The jumps at the ends of a chain must
   have a flat plateau at the right level outside them too (else they lead into normal
   flight and are dropped). A chain of at least ``MIN_SWITCHES`` jumps is a candidate;
   it runs from the first sample of the plateau before its first jump to the last
   sample of the plateau after its last jump, each as long as the command stays as
   close to the level as on the chain's own plateaus, and at most as long as the
   chain's longest plateau.
3. *Quantisation.* A candidate is dropped when the command outside every candidate
   changes at least ``QUANTISED_CHANGES`` (20) times, each time by a whole multiple of
   ``2h``: the two levels are neighbouring values of a quantised controller output (a
   loop closed through a quantiser oscillates much like a relay).
4. *Cycles.* The candidate's cycles are measured (:func:`~dnnmrft_cli.mrft.cycles.
   analyse_cycles`) and it is kept when (:func:`_is_mrft`) its periods are resolved
   (timing uncertainty at most ``TIMING_NOISE``, 20 %), regular over its steady cycles
   (robust period spread at most ``REGULARITY``, 10 %, plus twice the timing
   uncertainty), and, with the output: the output comes back after each cycle (median
   change over a cycle at most ``OUTPUT_RETURN``, 30 %, of its peak-to-peak) and the
   betas the switches imply agree (standard deviation at most ``BETA_SPREAD``, 0.2) and
   lie in ``(-1, 1)``. Without the output, three regular steady cycles are needed.

With an ``mrft`` marker (the loop under MRFT, logged), the search is restricted to the
spans where the marker names this loop (:func:`marker_spans`).

Levels: ``h`` and ``bias`` are half the difference and the mean of the medians of the
upper and the lower plateaus' levels.

The law's sign convention is that ``+h`` drives the output up. An output logged with the
opposite sign makes every switch sit on an extreme (implied beta 1, at least
``INVERTED_BETA``, 0.98); the segment is then measured on the negated output and marked
``output_inverted``. A coarsely quantised command that only ever toggles between two values is a
relay for all the command can tell; with the output logged, it fails step 4.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dnnmrft_cli.errors import DnnMrftError
from dnnmrft_cli.logs.base import Channel
from dnnmrft_cli.loops import LOOP_CHANNELS, MARKER_CODES
from dnnmrft_cli.mrft.cycles import (
    CycleAnalysis,
    LastCycle,
    Quality,
    Switches,
    analyse_cycles,
)

__all__ = [
    "BETA_SPREAD",
    "JUMP_RATIO",
    "LEVEL_TOLERANCE",
    "MIN_SWITCHES",
    "MrftInputError",
    "MrftSegment",
    "find_channel_segments",
    "find_log_segments",
    "find_segments",
    "marker_spans",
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


class MrftInputError(DnnMrftError):
    """Signals that cannot be searched: mismatched lengths or unordered timestamps."""


def _num(value: float) -> float | None:
    return float(value) if np.isfinite(value) else None


@dataclass(frozen=True)
class MrftSegment:
    """One MRFT experiment found in a log (module docstrings of this and :mod:`.cycles`).

    Attributes
    ----------
    loop : str
        Canonical loop name (``roll``, ``altitude``, ...); ``""`` when not known.
    t_start, t_end : float
        First and last command sample of the segment [s].
    h, bias : float
        Relay amplitude and bias: the command levels are ``bias +- h``.
    beta : float
        Implied by the switching points over the steady cycles (``nan`` without the
        output, or when no cycle carries it).
    n_cycles : int
        Steady cycles (rising edge to rising edge, after the transient) measured.
    period_s, amplitude : float
        Over the steady cycles; the amplitude is half the output's peak-to-peak
        (``nan`` without the output).
    setpoint : float
        The setpoint the switching implies (the logged reference when given).
    quality : Quality
        Flags and spreads.
    output_inverted : bool
        The output was logged with the opposite sign to the command (``+h`` drives it
        down): the cycles, ``beta`` and ``last_cycle`` are those of the negated output
        (the law's convention); ``setpoint`` is in the logged sign.
    cycles : CycleAnalysis
        Every cycle, transient included.
    switches : Switches
        The relay switches.
    last_cycle : LastCycle or None
        The last full steady cycle at 1 kHz: the network's input.

    """

    loop: str
    t_start: float
    t_end: float
    h: float
    bias: float
    beta: float
    n_cycles: int
    period_s: float
    amplitude: float
    setpoint: float
    quality: Quality
    output_inverted: bool = False
    cycles: CycleAnalysis = field(repr=False, kw_only=True)
    switches: Switches = field(repr=False, kw_only=True)
    last_cycle: LastCycle | None = field(default=None, repr=False, kw_only=True)

    def to_dict(self, details: bool = False) -> dict[str, object]:
        """JSON-ready summary (the ``segments`` entries of ``dnnmrft inspect --json``).

        ``details`` adds every cycle and the last cycle's 1 kHz arrays.
        """
        out: dict[str, object] = {
            "loop": self.loop,
            "t_start": float(self.t_start),
            "t_end": float(self.t_end),
            "h": float(self.h),
            "bias": float(self.bias),
            "beta": _num(self.beta),
            "n_cycles": int(self.n_cycles),
            "period_s": _num(self.period_s),
            "amplitude": _num(self.amplitude),
            "setpoint": _num(self.setpoint),
            "output_inverted": self.output_inverted,
            "quality": self.quality.to_dict(),
        }
        if details:
            out["cycles"] = self.cycles.cycles_dict()
            out["last_cycle"] = None if self.last_cycle is None else self.last_cycle.to_dict()
        return out


# --- jumps and chains -----------------------------------------------------------------


@dataclass(frozen=True)
class _Jump:
    before: int  # last sample at the old level
    after: int  # first sample at the new level
    sign: int
    size: float


def _jumps(u: Array) -> list[_Jump]:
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
    jumps: list[_Jump] = []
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
        jumps.append(_Jump(k, after, 1 if change > 0 else -1, abs(change)))
        last_after = after
    return jumps


@dataclass
class _Chain:
    jumps: list[_Jump]
    levels: list[float]  # medians of the plateaus between consecutive jumps

    @property
    def size(self) -> float:
        return float(np.median([j.size for j in self.jumps]))


def _flat(plateau: Array, size: float) -> tuple[bool, float]:
    level = float(np.median(plateau))
    off = np.abs(plateau - level) > LEVEL_TOLERANCE * size
    return bool(off.sum() <= int(0.05 * plateau.size)), level


def _split_plateau(
    u: Array, start: int, at_other: NDArray[np.bool_], sign: int, size: float
) -> tuple[list[_Jump], list[float]] | None:
    """Split a plateau at runs of 1-2 samples at the other level (short relay states)."""
    seg = u[start : start + at_other.size]
    runs = np.diff(np.concatenate([[0], at_other.astype(np.int8), [0]]))
    run_starts, run_stops = np.flatnonzero(runs == 1), np.flatnonzero(runs == -1)
    if at_other[0] or at_other[-1] or np.any(run_stops - run_starts > 2):
        return None
    jumps: list[_Jump] = []
    levels: list[float] = []
    piece = 0
    for a, b in zip(run_starts.tolist(), run_stops.tolist(), strict=True):
        flat, level = _flat(seg[piece:a], size)
        if not flat:
            return None
        levels.extend([level, float(np.median(seg[a:b]))])
        into = abs(float(u[start + a] - u[start + a - 1]))
        out = abs(float(u[start + b] - u[start + b - 1]))
        jumps.append(_Jump(start + a - 1, start + a, -sign, into))
        jumps.append(_Jump(start + b - 1, start + b, sign, out))
        piece = b
    flat, level = _flat(seg[piece:], size)
    return (jumps, [*levels, level]) if flat else None


def _plateau(
    u: Array, start: int, stop: int, other: float, sign: int, size: float
) -> tuple[list[_Jump], list[float]] | None:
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


def _extend(chain: _Chain, jump: _Jump, u: Array) -> bool:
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
    merged = chain.levels + levels
    for m in range(max(len(chain.levels), 2), len(merged)):
        if abs(merged[m] - merged[m - 2]) > LEVEL_DRIFT * size:
            return False
    chain.jumps.extend([*inserted, jump])
    chain.levels = merged
    return True


def _chains(u: Array) -> list[_Chain]:
    """Alternating chains of jumps with flat plateaus between them (module docstring)."""
    chains: list[_Chain] = []
    current: _Chain | None = None
    for jump in _jumps(u):
        if current is None:
            current = _Chain([jump], [])
        elif jump.size < MINOR_RATIO * current.size:
            continue
        elif not _extend(current, jump, u):
            chains.append(current)
            current = _Chain([jump], [])
    if current is not None:
        chains.append(current)
    for chain in chains:
        _trim(chain, u)
    return [c for c in chains if len(c.jumps) >= MIN_SWITCHES]


def _outer_plateau_ok(chain: _Chain, samples: Array, same_level: int) -> bool:
    """The samples beyond an end jump are a plateau at the chain's level there."""
    size = chain.size
    if samples.size < MIN_PLATEAU_SAMPLES:
        return False
    if np.any(np.abs(samples - samples[0]) > LEVEL_TOLERANCE * size):
        return False
    if len(chain.levels) > abs(same_level):
        return abs(float(np.median(samples)) - chain.levels[same_level]) <= LEVEL_DRIFT * size
    return True


def _trim(chain: _Chain, u: Array) -> None:
    """Drop end jumps that lead out of the relay (into or out of normal flight).

    Plateaus inside a chain are checked as it grows; the ones before its first jump and
    after its last are checked here: their first ``MIN_PLATEAU_SAMPLES`` samples must be
    flat and at the level of the plateau two jumps further in.
    """
    while len(chain.jumps) >= 2:
        last = chain.jumps[-1]
        if _outer_plateau_ok(chain, u[last.after : last.after + MIN_PLATEAU_SAMPLES], -2):
            break
        chain.jumps.pop()
        chain.levels.pop()
    while len(chain.jumps) >= 2:
        first = chain.jumps[0]
        before = u[max(first.before - MIN_PLATEAU_SAMPLES + 1, 0) : first.before + 1]
        if _outer_plateau_ok(chain, before, 1):
            break
        chain.jumps.pop(0)
        chain.levels.pop(0)


def _extent(u: Array, chain: _Chain, t: Array) -> tuple[int, int]:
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


def _outside_changes(u: Array, extents: list[tuple[int, int]]) -> Array:
    """Sizes of the command's changes between samples outside every candidate."""
    outside = np.ones(u.size, dtype=bool)
    for start, stop in extents:
        outside[start + 1 : stop] = False
    du = np.abs(np.diff(u))
    return np.asarray(du[outside[1:] & outside[:-1] & (du > 0)])


def _quantisation_step(changes: Array, step: float) -> bool:
    """The two levels are one step of a quantised command (module docstring, step 3)."""
    changes = changes[changes > 1e-9 * step]
    if changes.size < QUANTISED_CHANGES:
        return False
    ratio = changes / step
    return bool(np.all(np.abs(ratio - np.round(ratio)) <= 0.01) and np.all(ratio > 0.5))


def _regular(cycles: CycleAnalysis, with_output: bool) -> bool:
    """Resolved and regular switching (module docstring, step 4)."""
    if cycles.n_steady == 0 or not cycles.timing_noise <= TIMING_NOISE:
        return False
    if cycles.n_steady >= 3:
        return bool(cycles.period_scatter <= REGULARITY + 2 * cycles.timing_noise)
    return with_output


def _follows_output(cycles: CycleAnalysis, highest: float = 1.0) -> bool:
    """The output oscillates with the relay and every switch implies one beta < ``highest``."""
    if not cycles.output_return <= OUTPUT_RETURN:
        return False
    betas = cycles.betas[cycles.steady_from :]
    betas = betas[np.isfinite(betas)]
    if betas.size == 0:
        return False
    spread = float(np.std(betas)) if betas.size > 1 else 0.0
    return bool(-1 < np.median(betas) < highest and spread <= BETA_SPREAD)


def _is_mrft(cycles: CycleAnalysis, with_output: bool) -> bool:
    """Whether a candidate's cycles make it an MRFT segment (module docstring, step 4)."""
    return _regular(cycles, with_output) and (not with_output or _follows_output(cycles))


# --- public API -----------------------------------------------------------------------


def marker_spans(t: ArrayLike, codes: ArrayLike, code: int) -> list[tuple[float, float]]:
    """Time spans [s] where the ``mrft`` marker equals ``code`` (held until it changes).

    A span ends at the next marker sample with another code; one still open at the
    last marker sample runs to ``inf``.

    Examples
    --------
    >>> marker_spans([0.0, 1.0, 2.0, 3.0], [0, 1, 1, 0], 1)
    [(1.0, 3.0)]

    """
    tm = np.asarray(t, dtype=float)
    values = np.asarray(codes, dtype=float)
    if tm.ndim != 1 or tm.shape != values.shape:
        msg = "marker times and codes must be 1-D arrays of the same length"
        raise MrftInputError(msg)
    on = np.isfinite(values) & (np.round(values) == code)
    edges = np.diff(np.concatenate([[0], on.astype(np.int8), [0]]))
    starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    return [
        (float(tm[a]), float(tm[b]) if b < tm.size else float("inf"))
        for a, b in zip(starts, stops, strict=True)
    ]


def _clean(t: ArrayLike, values: ArrayLike, what: str) -> tuple[Array, Array, NDArray[np.bool_]]:
    tt = np.asarray(t, dtype=float)
    vv = np.asarray(values, dtype=float)
    if tt.ndim != 1 or tt.shape != vv.shape:
        msg = f"{what}: time and values must be 1-D arrays of the same length"
        raise MrftInputError(msg)
    keep = np.isfinite(tt) & np.isfinite(vv)
    tt, vv = tt[keep], vv[keep]
    if tt.size > 1 and not np.all(np.diff(tt) > 0):
        msg = f"{what}: timestamps must be strictly increasing"
        raise MrftInputError(msg)
    return tt, vv, keep


def find_segments(
    t: ArrayLike,
    u: ArrayLike,
    y: ArrayLike | None = None,
    marker: Sequence[tuple[float, float]] | None = None,
    *,
    t_y: ArrayLike | None = None,
    reference: ArrayLike | None = None,
    command_limits: tuple[float, float] | None = None,
    loop: str = "",
) -> list[MrftSegment]:
    """Every MRFT segment of one loop, in time order (module docstring).

    Parameters
    ----------
    t : array_like
        ``(K,)`` command sample times [s], strictly increasing (samples with a
        non-finite time or value are dropped).
    u : array_like
        ``(K,)`` the loop's command.
    y : array_like, optional
        The loop's measured output, at ``t`` or at ``t_y``.
    marker : sequence of (float, float), optional
        Spans [s] where the log marks this loop as under MRFT (:func:`marker_spans`);
        segments are searched within them only.
    t_y : array_like, optional
        Sample times of ``y`` when they differ from ``t``.
    reference : array_like, optional
        Setpoint at the samples of ``y``; used for ``beta``.
    command_limits : (float, float), optional
        Actuator limits of the command (for the saturation flag).
    loop : str
        Loop name stored in the segments.

    Returns
    -------
    list of MrftSegment

    Raises
    ------
    MrftInputError
        Mismatched lengths, or timestamps that are not strictly increasing.

    """
    tc, uc, _ = _clean(t, u, "command")
    ty = yy = ref = None
    if y is not None:
        ty, yy, keep = _clean(t if t_y is None else t_y, y, "output")
        if reference is not None:
            r = np.asarray(reference, dtype=float)
            if r.shape != keep.shape:
                msg = "reference: must have one value per output sample"
                raise MrftInputError(msg)
            ref = r[keep] if np.all(np.isfinite(r[keep])) else None
    spans = [(-np.inf, np.inf)] if marker is None else list(marker)
    found: list[MrftSegment] = []
    for lo, hi in spans:
        idx = np.flatnonzero((tc >= lo) & (tc <= hi))
        if idx.size < 2 * MIN_SWITCHES:
            continue
        ts, us = tc[idx], uc[idx]
        chains = _chains(us)
        extents = [_extent(us, chain, ts) for chain in chains]
        changes = _outside_changes(us, extents)
        for chain, extent in zip(chains, extents, strict=True):
            segment = _segment(ts, chain, extent, changes, (ty, yy, ref), command_limits, loop)
            if segment is not None:
                found.append(segment)
    return sorted(found, key=lambda s: s.t_start)


def _segment(
    t: Array,
    chain: _Chain,
    extent: tuple[int, int],
    changes: Array,
    output: tuple[Array | None, Array | None, Array | None],
    command_limits: tuple[float, float] | None,
    loop: str,
) -> MrftSegment | None:
    start, stop = extent
    jumps = chain.jumps
    upper = [lv for lv, j in zip(chain.levels, jumps[:-1], strict=True) if j.sign > 0]
    lower = [lv for lv, j in zip(chain.levels, jumps[:-1], strict=True) if j.sign < 0]
    high, low = float(np.median(upper)), float(np.median(lower))
    h, bias = 0.5 * (high - low), 0.5 * (high + low)
    if _quantisation_step(changes, 2 * h):
        return None
    switches = Switches(
        t_before=np.array([t[j.before] for j in jumps]),
        t_after=np.array([t[j.after] for j in jumps]),
        rising=np.array([j.sign > 0 for j in jumps]),
    )
    t_y, y, reference = output
    ty = yy = ref = None
    if t_y is not None and y is not None:
        # The output over the segment, with a margin for the local fits at its ends.
        margin = float(np.max(np.diff(switches.time), initial=0.0))
        keep = (t_y >= t[start] - margin) & (t_y <= t[stop] + margin)
        if keep.sum() >= 2 * MIN_SWITCHES:
            ty, yy = t_y[keep], y[keep]
            ref = None if reference is None else reference[keep]
    t_command = t[start : stop + 1]
    cycles = analyse_cycles(switches, h, bias, ty, yy, ref, command_limits, t_command)
    inverted = False
    if yy is not None and not _follows_output(cycles, INVERTED_BETA):
        # The output may be logged with the opposite sign (e.g. a z axis pointing down).
        flipped = analyse_cycles(
            switches, h, bias, ty, -yy, None if ref is None else -ref, command_limits, t_command
        )
        if _follows_output(flipped, INVERTED_BETA):
            cycles, inverted = flipped, True
    if yy is not None and cycles.n_steady == 0:
        # The output does not cover the segment's cycles: timing from the command only.
        yy = None
        cycles = analyse_cycles(switches, h, bias, None, None, None, command_limits, t_command)
    if not _is_mrft(cycles, yy is not None):
        return None
    return MrftSegment(
        loop=loop,
        t_start=float(t[start]),
        t_end=float(t[stop]),
        h=h,
        bias=bias,
        beta=cycles.beta,
        n_cycles=cycles.n_steady,
        period_s=cycles.period,
        amplitude=cycles.amplitude_mean,
        setpoint=-cycles.setpoint if inverted else cycles.setpoint,
        quality=cycles.quality,
        output_inverted=inverted,
        cycles=cycles,
        switches=switches,
        last_cycle=cycles.last_cycle,
    )


def _held(channel: Channel | None, t: Array) -> Array | None:
    """``channel`` at the times ``t``, each value held until the next (set-points)."""
    if channel is None:
        return None
    ok = np.isfinite(channel.t) & np.isfinite(channel.values)
    tr, vr = channel.t[ok], channel.values[ok]
    if tr.size == 0:
        return None
    idx = np.clip(np.searchsorted(tr, t, "right") - 1, 0, tr.size - 1)
    return np.asarray(vr[idx], dtype=float)


def find_channel_segments(
    measured: Channel | None,
    command: Channel,
    marker: Channel | None = None,
    *,
    loop: str = "",
    reference: Channel | None = None,
    command_limits: tuple[float, float] | None = None,
) -> list[MrftSegment]:
    """:func:`find_segments` on log channels, each on its own time base.

    ``marker`` is the ``mrft`` channel (codes of ``MARKER_CODES``), used when ``loop``
    names a loop; ``reference`` is held between its samples.
    """
    spans = None
    if marker is not None and loop in MARKER_CODES:
        spans = marker_spans(marker.t, marker.values, MARKER_CODES[loop])
    if measured is None:
        return find_segments(
            command.t, command.values, None, spans, command_limits=command_limits, loop=loop
        )
    return find_segments(
        command.t,
        command.values,
        measured.values,
        spans,
        t_y=measured.t,
        reference=_held(reference, measured.t),
        command_limits=command_limits,
        loop=loop,
    )


def find_log_segments(channels: Mapping[str, Channel]) -> list[MrftSegment]:
    """MRFT segments of every canonical loop whose command is among ``channels``.

    The measured output (``LOOP_CHANNELS``), its reference (``<output>_ref``) and the
    ``mrft`` marker are used when present. Sorted by start time, then loop.
    """
    found: list[MrftSegment] = []
    marker = channels.get("mrft")
    for loop, (measured, command) in LOOP_CHANNELS.items():
        if command in channels:
            found.extend(
                find_channel_segments(
                    channels.get(measured),
                    channels[command],
                    marker,
                    loop=loop,
                    reference=channels.get(f"{measured}_ref"),
                )
            )
    return sorted(found, key=lambda s: (s.t_start, s.loop))
