"""MRFT segments in a logged command signal, one loop at a time.

An MRFT segment is a stretch of the log where the loop's command is a two-level
switching signal ``bias +- h`` (Eq. mrft_algorithm: the relay plus its trim) that
switches at least ``MIN_SWITCHES`` (4) times, regularly, and, when the output is
logged, in step with the output's extremes. Normal closed-loop flight (a PID output:
continuous), sinusoids and noise give none.

Detection works on the logged samples as they are (any rate, uneven, with gaps):

1-3. *Jumps, chains, quantisation* (:mod:`.relay_chains`): changes of the command that
   stand out of their neighbours join a chain while they alternate in sign, keep the
   chain's size ``2h`` and leave flat plateaus between them; a chain of at least
   ``MIN_SWITCHES`` (4) jumps is a candidate, unless the command outside every
   candidate moves in whole multiples of ``2h`` (a quantised controller output).
4. *Cycles.* The candidate's cycles are measured (:func:`~dnnmrft_cli.mrft.cycles.
   analyse_cycles`) and it is kept when they are resolved, regular and, with the
   output, follow it with one beta in ``(-1, 1)`` (:mod:`.acceptance`, thresholds
   there). Without the output, three regular steady cycles are needed.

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
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dnnmrft_cli.errors import DnnMrftError
from dnnmrft_cli.logs.base import Channel
from dnnmrft_cli.loops import LOOP_CHANNELS, MARKER_CODES
from dnnmrft_cli.mrft.acceptance import BETA_SPREAD, INVERTED_BETA, follows_output, is_mrft
from dnnmrft_cli.mrft.cycles import (
    CycleAnalysis,
    LastCycle,
    Quality,
    Switches,
    analyse_cycles,
)
from dnnmrft_cli.mrft.relay_chains import (
    JUMP_RATIO,
    LEVEL_TOLERANCE,
    MIN_SWITCHES,
    Chain,
    chain_extent,
    find_chains,
    outside_changes,
    quantisation_step,
)
from dnnmrft_cli.progress import Steps, counted
from dnnmrft_cli.serialise import Result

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


class MrftInputError(DnnMrftError):
    """Signals that cannot be searched: mismatched lengths or unordered timestamps."""


@dataclass(frozen=True)
class MrftSegment(Result):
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

    ``cycles``, ``switches`` and ``last_cycle`` are not written by :meth:`to_dict`
    (``details`` writes a per-cycle table and the last cycle). After reading
    (:meth:`from_dict`), ``switches`` is empty and ``cycles`` holds no per-cycle arrays,
    only the segment's summary (period, amplitude, beta, setpoint, quality);
    ``last_cycle`` is the one written with ``details``, else ``None``.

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
    cycles: CycleAnalysis = field(repr=False, kw_only=True, metadata={"json": False})
    switches: Switches = field(repr=False, kw_only=True, metadata={"json": False})
    last_cycle: LastCycle | None = field(
        default=None, repr=False, kw_only=True, metadata={"json": False}
    )

    def to_dict(self, details: bool = False) -> dict[str, Any]:
        """JSON-ready summary (the ``segments`` entries of ``dnnmrft inspect --json``).

        ``details`` adds every cycle and the last cycle's 1 kHz arrays.
        """
        out = super().to_dict()
        if details:
            out["cycles"] = self.cycles.cycles_dict()
            out["last_cycle"] = None if self.last_cycle is None else self.last_cycle.to_dict()
        return out

    @classmethod
    def _written(cls, data: dict[str, Any]) -> dict[str, Any]:
        """The per-cycle table of ``details`` is display only: not read back."""
        return {k: v for k, v in data.items() if k != "cycles"}

    @classmethod
    def _build(cls, values: dict[str, Any]) -> MrftSegment:
        """The segment read back: no switches, the cycles' summary only (class docstring)."""
        empty = np.zeros(0)
        cycles = CycleAnalysis(
            t_start=empty, period_s=empty, amplitude=empty, mean=empty, time_plus=empty,
            valid=np.zeros(0, dtype=bool), betas=empty, steady_from=0,
            n_steady=values["n_cycles"], period=values["period_s"],
            amplitude_mean=values["amplitude"], beta=values["beta"],
            setpoint=values["setpoint"], period_scatter=np.nan, timing_noise=np.nan,
            output_return=np.nan, quality=values["quality"],
            last_cycle=values.get("last_cycle"),
        )  # fmt: skip
        switches = Switches(empty, empty, np.zeros(0, dtype=bool))
        return cls(**{"cycles": cycles, "switches": switches, **values})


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
        span = slice(int(np.searchsorted(tc, lo, "left")), int(np.searchsorted(tc, hi, "right")))
        if span.stop - span.start < 2 * MIN_SWITCHES:
            continue
        ts, us = tc[span], uc[span]
        chains = find_chains(us)
        extents = [chain_extent(us, chain, ts) for chain in chains]
        changes = outside_changes(us, extents)
        for chain, extent in zip(chains, extents, strict=True):
            segment = _segment(ts, chain, extent, changes, (ty, yy, ref), command_limits, loop)
            if segment is not None:
                found.append(segment)
    return sorted(found, key=lambda s: s.t_start)


def _segment(
    t: Array,
    chain: Chain,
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
    if quantisation_step(changes, 2 * h):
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
        keep = slice(
            int(np.searchsorted(t_y, t[start] - margin, "left")),
            int(np.searchsorted(t_y, t[stop] + margin, "right")),
        )
        if keep.stop - keep.start >= 2 * MIN_SWITCHES:
            ty, yy = t_y[keep], y[keep]
            ref = None if reference is None else reference[keep]
    t_command = t[start : stop + 1]
    cycles = analyse_cycles(switches, h, bias, ty, yy, ref, command_limits, t_command)
    inverted = False
    if yy is not None and not follows_output(cycles, INVERTED_BETA):
        # The output may be logged with the opposite sign (e.g. a z axis pointing down).
        flipped = analyse_cycles(
            switches, h, bias, ty, -yy, None if ref is None else -ref, command_limits, t_command
        )
        if follows_output(flipped, INVERTED_BETA):
            cycles, inverted = flipped, True
    if yy is not None and cycles.n_steady == 0:
        # The output does not cover the segment's cycles: timing from the command only.
        yy = None
        cycles = analyse_cycles(switches, h, bias, None, None, None, command_limits, t_command)
    if not is_mrft(cycles, yy is not None):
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


def find_log_segments(
    channels: Mapping[str, Channel], steps: Steps | None = None
) -> list[MrftSegment]:
    """MRFT segments of every canonical loop whose command is among ``channels``.

    The measured output (``LOOP_CHANNELS``), its reference (``<output>_ref``) and the
    ``mrft`` marker are used when present. Sorted by start time, then loop. ``steps``
    hears of each loop searched.
    """
    found: list[MrftSegment] = []
    marker = channels.get("mrft")
    searched = [(loop, pair) for loop, pair in LOOP_CHANNELS.items() if pair[1] in channels]
    for loop, (measured, command) in counted(steps, "finding MRFT segments", searched):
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
