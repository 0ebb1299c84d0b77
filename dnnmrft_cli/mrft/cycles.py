"""Steady MRFT cycles measured in a logged segment: period, amplitude, beta, quality.

A segment (found by :mod:`dnnmrft_cli.mrft.segments`) is a run of relay switches, each
known only to lie between two logged command samples: the last one at the old level and
the first one at the new level. Everything here works on those irregular samples; only
the network's input (the last cycle) is resampled, to 1 kHz, at the end.

Cycles. A cycle runs from a rising edge of ``u`` to the next (as in
:meth:`~dnnmrft_cli.mrft.simulator.MrftResponse.limit_cycle`). Its period is the time
between the edges, each edge at the middle of its sample interval; its amplitude is
half the peak-to-peak of the output ``y`` over the cycle, the peak and the trough each
taken from a local least-squares fit rather than from the raw extreme samples, which at
120 Hz miss the peak of a 0.1 s cycle by up to 3.4 % and with noise overshoot it.

Local fits. Around an extreme or a switching instant ``t0`` the output is fitted by
``a + b cos(W (t - t0)) + c sin(W (t - t0))``, ``W = 2 pi / T`` the cycle's angular
frequency, over the samples within ``FIT_HALF_WIDTH`` (0.1) ``T`` of ``t0`` (at least
the 5 nearest samples), re-centred on the fitted vertex until it stays put. For a
sinusoid this is exact at any width; the MRFT output of the SOIPTD processes is close
to one (third harmonic 1.5-4 % of the first), so the fit stays nearly unbiased where a
parabola through the 5 samples of a 120 Hz log of a 0.1 s cycle loses 0.4 %.

Steady cycles (the transient is skipped). References are the medians of the last
``REFERENCE_CYCLES`` (8) cycles, one per parity of the cycle index: a biased relay may
settle on a cycle that repeats every two relay cycles (long, short, long, ...). A cycle
agrees when its period is within ``STEADY_TOLERANCE`` (5 %) of its reference plus the
larger of three times the scatter of those last cycles about the references (1.4826
median absolute deviation: measurement noise, and the wander that some loops keep for
good) and its timing uncertainty (half a sample interval per edge, twice that for the
reference); likewise its amplitude, with three times its fit uncertainty. Going back
from the last cycle, the steady run ends at the first two consecutive cycles that
disagree; one disagreeing cycle inside the run (noise, a gap) does not end it. Cycles
with a hole in the samples are not measured and are skipped: a command gap longer than
``HIDDEN_STATE`` (3/4) of the shorter relay state (it may hide a whole state, so the
cycle may be two), or an output gap longer than a quarter period. The *spread* of a quantity is its
cycle-to-cycle standard deviation over its mean over the steady cycles, measurement
noise included (a 120 Hz log of a 0.1 s cycle alone gives a period spread of about 3 %).

Segment values, over the steady cycles:

* ``period``: the common slope of two weighted least-squares lines through the rising
  and the falling edge times against their cycle number (each cycle counting
  ``round(period / median period)``, so one whose middle switches fell in a gap counts
  two; weights ``1 / width^2``, so an edge inside a gap counts little; the error falls
  as ``N^-1.5``). At 120 Hz the edges on the lines are within 0.3 ms (standard
  deviation) of the true switches where each sample interval alone leaves 2.4 ms;
* ``amplitude_mean``: the mean of the cycle amplitudes;
* ``beta``: implied by the switching points. The law (Eq. mrft_algorithm) leaves ``+h``
  when ``e = r - y`` falls to ``-beta e_max`` and leaves ``-h`` when it rises to
  ``-beta e_min``, ``e_max`` (``e_min``) the extreme error since the switch into the
  state. With a logged reference ``r``, each switch gives ``beta = -e_switch /
  e_extreme`` and the two of a cycle are averaged. Without one, a falling switch ``d``
  and the next rising switch ``s`` together give ``beta = (y(d) - y(s)) / (y_hi -
  y_lo)``, ``y_lo`` the lowest output in the ``+h`` state before ``d`` and ``y_hi`` the
  highest in the ``-h`` state before ``s``: ``r`` cancels, so no setpoint is needed and
  the estimate holds on asymmetric (biased) and transient cycles, where the mean of
  ``y`` is not the setpoint. The setpoint the law used follows as ``r = (y(d) + beta
  y_lo) / (1 + beta)`` (``setpoint``). ``y`` at a switch is the local fit at the edge
  time on the fitted line (clipped to the edge's sample interval). A state whose extreme
  has the wrong sign (``e_max <= 0``; without a reference: a switch within
  ``DEGENERATE_STATE`` (3 %) of the peak-to-peak of the state's extreme) was left on
  confirming that extreme, its threshold being passed already: this happens when a
  large relay bias pushes the whole cycle to one side of the setpoint. Such cycles carry
  no beta; with only such cycles and no reference, ``beta`` is ``nan``.

On clean simulations the estimate is within 0.015 of the law's beta for beta from -0.9
to 0.6; what it recovers is the beta the sampled law realised, which on the fastest
processes of the domain (a 0.1 s cycle at 1 kHz) is up to 0.035 short of its setting.

Quality flags and their thresholds:

* ``too_few_cycles``: fewer than ``MIN_STEADY_CYCLES`` (3) steady cycles;
* ``saturation``: a flat top. The output: the median curvature at the peaks (or at the
  troughs) of the local fits is below ``FLAT_TOP_CURVATURE`` (0.3) of ``A W^2``, the
  curvature of a sinusoid of the same amplitude (the SOIPTD cycles give 0.55-1.1, an
  output clipped at 80 % of its amplitude about 0), or the output sits exactly at its
  extreme for 3 or more consecutive samples in at least half the steady cycles (a
  clipped sensor). The command: when actuator limits are given, a level within
  ``h / 100`` of one of them (a command clipped before it was logged keeps two flat
  levels and cannot otherwise be told from an unclipped one);
* ``drift``: the cycle means (time averages of ``y`` over each cycle) trend, on a
  least-squares line over the steady cycles, by more than ``DRIFT_FRACTION`` (10 %) of
  the amplitude from the first to the last steady cycle;
* ``asymmetry``: the mean times at ``+h`` and at ``-h`` per cycle differ by more than
  ``ASYMMETRY_TOLERANCE`` (10 %): their ratio ``T+/T-`` (``asymmetry_ratio``) is outside
  ``[1/1.1, 1.1]``. A biased relay on an integrating process is asymmetric by design
  (the relay spends ``(h - bias) / 2h`` of each cycle at ``+h``): the flag reports it.

Accuracy (property tests in ``tests/mrft/test_cycles.py``): on simulated SOIPTD MRFT
loops (cycles of 0.096 to 1.8 s) logged at 120 Hz to 1 kHz with timing jitter up to 20 %
of the sample interval, up to 5 % of the samples dropped (single or in gaps of up to 4),
relay bias within ``+-0.5 h`` and output noise up to 5 % of the amplitude, period and
amplitude stay within 1 % of the clean 1 kHz simulation's over the same cycles (20 s of
MRFT: 8 to 200 steady cycles). Worst errors over 1500 random cases: 0.47 % (period) and
0.62 % (amplitude). The limit is the output noise: at 10 % of the amplitude the amplitude
comes out up to 2.3 % high (the fitted extremes lean towards the noise) while the period
stays within 0.6 %. Fewer than about 10 samples per cycle (a 0.1 s cycle logged below
100 Hz) was not tested.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import CubicSpline

__all__ = [
    "ASYMMETRY_TOLERANCE",
    "DRIFT_FRACTION",
    "FLAT_TOP_CURVATURE",
    "MIN_STEADY_CYCLES",
    "STEADY_TOLERANCE",
    "CycleAnalysis",
    "LastCycle",
    "Quality",
    "Switches",
    "analyse_cycles",
]

Array = NDArray[np.float64]
Mask = NDArray[np.bool_]

#: Relative tolerance of a steady cycle's period and amplitude (module docstring).
STEADY_TOLERANCE = 0.05
#: Number of last cycles that set the steady references.
REFERENCE_CYCLES = 8
#: Fewer steady cycles than this raise ``too_few_cycles``.
MIN_STEADY_CYCLES = 3
#: Trend of the cycle means over the steady cycles, as a fraction of the amplitude.
DRIFT_FRACTION = 0.10
#: Largest relative difference of the times at ``+h`` and ``-h``.
ASYMMETRY_TOLERANCE = 0.10
#: Peak curvature below this fraction of ``A W^2`` is a flat top.
FLAT_TOP_CURVATURE = 0.3
#: Half width of the local fits, as a fraction of the cycle period.
FIT_HALF_WIDTH = 0.1
#: A command gap this fraction of the shorter relay state long may hide a whole state.
HIDDEN_STATE = 0.75
#: Fewest samples in a local fit.
FIT_MIN_SAMPLES = 5
#: A relay state whose switch lies closer to its extreme than this fraction of the
#: peak-to-peak was left on confirming the extreme (its threshold was passed already).
DEGENERATE_STATE = 0.03
#: Rate of the network's input [Hz] (method-notes section 5).
NETWORK_RATE_HZ = 1000.0


def _num(value: float) -> float | None:
    return float(value) if np.isfinite(value) else None


@dataclass(frozen=True)
class Switches:
    """Relay switches of one segment, in time order, alternating in direction.

    Attributes
    ----------
    t_before : ndarray
        ``(S,)`` time [s] of the last command sample at the old level.
    t_after : ndarray
        ``(S,)`` time [s] of the first command sample at the new level.
    rising : ndarray of bool
        ``(S,)`` True for a switch from ``-h`` to ``+h``.

    """

    t_before: Array
    t_after: Array
    rising: Mask

    @property
    def time(self) -> Array:
        """Best estimate of each switching instant: the middle of its interval [s]."""
        return np.asarray(0.5 * (self.t_before + self.t_after))

    @property
    def width(self) -> Array:
        """Length of each switch's uncertainty interval [s]."""
        return np.asarray(self.t_after - self.t_before)

    @property
    def count(self) -> int:
        """Number of switches."""
        return int(self.rising.size)


@dataclass(frozen=True)
class LastCycle:
    """The last full steady cycle, resampled for the network (method-notes section 5).

    From one rising edge of ``u`` to the next at ``RATE_HZ`` (``round(period * 1000)``
    samples): ``y`` is the output centred on the middle of its range and divided by its
    half peak-to-peak, so its extremes are exactly ``+-1``; ``u`` is the relay signal
    over ``h`` (``+1`` until the falling edge, ``-1`` after). Time is not normalised:
    the length is the period. ``t`` [s] is from the cycle's rising edge ``t_start``.
    """

    RATE_HZ: ClassVar[float] = NETWORK_RATE_HZ

    t_start: float
    period_s: float
    t: Array
    y: Array
    u: Array
    centre: float
    half_range: float

    def to_dict(self) -> dict[str, object]:
        """JSON-ready: scalars and lists."""
        return {
            "rate_hz": self.RATE_HZ,
            "t_start": self.t_start,
            "period_s": self.period_s,
            "centre": self.centre,
            "half_range": self.half_range,
            "y": self.y.tolist(),
            "u": self.u.tolist(),
        }


@dataclass(frozen=True)
class Quality:
    """How trustworthy a segment's cycles are (thresholds in the module docstring)."""

    too_few_cycles: bool
    saturation: bool
    drift: bool
    asymmetry: bool
    period_spread: float
    amplitude_spread: float
    asymmetry_ratio: float
    drift_fraction: float
    peak_curvature: float

    def to_dict(self) -> dict[str, object]:
        """JSON-ready; ``nan`` becomes ``None``."""
        return {
            "too_few_cycles": self.too_few_cycles,
            "saturation": self.saturation,
            "drift": self.drift,
            "asymmetry": self.asymmetry,
            "period_spread": _num(self.period_spread),
            "amplitude_spread": _num(self.amplitude_spread),
            "asymmetry_ratio": _num(self.asymmetry_ratio),
            "drift_fraction": _num(self.drift_fraction),
            "peak_curvature": _num(self.peak_curvature),
        }


@dataclass(frozen=True)
class CycleAnalysis:
    """Every cycle of a segment and the summary over its steady ones.

    Per-cycle arrays are ``(C,)`` over all full cycles (rising edge to rising edge),
    transient included; ``steady_from`` indexes the first steady cycle and ``valid``
    marks the cycles that could be measured. Output-based values are ``nan`` without
    an output.

    Attributes
    ----------
    t_start, period_s, amplitude, mean, time_plus : ndarray
        Per cycle: rising edge [s], period [s], amplitude, mean output, time at ``+h``.
    betas : ndarray
        Per cycle, the setpoint-free beta of its two switches (module docstring).
    n_steady : int
        Steady cycles that were measured.
    period, amplitude_mean, beta, setpoint : float
        Over the steady cycles.
    period_scatter : float
        Robust cycle-to-cycle spread of the steady periods (1.4826 MAD / median).
    timing_noise : float
        Typical timing uncertainty of a steady period, relative to it.
    output_return : float
        Median over the steady cycles of ``|y(end) - y(start)|`` over the peak-to-peak:
        near 0 when the output oscillates with the relay, near 1 when it only trends.

    """

    t_start: Array
    period_s: Array
    amplitude: Array
    mean: Array
    time_plus: Array
    valid: Mask
    betas: Array
    steady_from: int
    n_steady: int
    period: float
    amplitude_mean: float
    beta: float
    setpoint: float
    period_scatter: float
    timing_noise: float
    output_return: float
    quality: Quality
    last_cycle: LastCycle | None = field(default=None)

    @property
    def n_cycles(self) -> int:
        """Number of full cycles, transient included."""
        return int(self.t_start.size)

    def cycles_dict(self) -> list[dict[str, object]]:
        """One JSON-ready entry per cycle."""
        return [
            {
                "t_start": float(self.t_start[i]),
                "period_s": float(self.period_s[i]),
                "amplitude": _num(float(self.amplitude[i])),
                "steady": bool(i >= self.steady_from and self.valid[i]),
            }
            for i in range(self.n_cycles)
        ]


# --- local fits ---------------------------------------------------------------------


@dataclass(frozen=True)
class _Fit:
    t0: float
    value: float
    curvature: float  # second derivative at t0
    sigma: float  # standard error of ``value``


def _window(t: Array, t0: float, half_width: float) -> NDArray[np.intp]:
    """Samples within ``half_width`` of ``t0``, or the ``FIT_MIN_SAMPLES`` nearest."""
    lo = int(np.searchsorted(t, t0 - half_width, "left"))
    hi = int(np.searchsorted(t, t0 + half_width, "right"))
    if hi - lo >= FIT_MIN_SAMPLES:
        return np.arange(lo, hi)
    centre = int(np.searchsorted(t, t0))
    near = np.arange(max(0, centre - FIT_MIN_SAMPLES), min(t.size, centre + FIT_MIN_SAMPLES))
    order = np.argsort(np.abs(t[near] - t0), kind="stable")[:FIT_MIN_SAMPLES]
    return np.sort(near[order])


def _sinusoid(t: Array, y: Array, t0: float, omega: float, half_width: float) -> Array | None:
    """Coefficients ``(a, b, c)`` of ``a + b cos(W dt) + c sin(W dt)`` near ``t0``."""
    idx = _window(t, t0, half_width)
    if idx.size < 3:
        return None
    phase = omega * (t[idx] - t0)
    basis = np.column_stack([np.ones(idx.size), np.cos(phase), np.sin(phase)])
    coef, *_ = np.linalg.lstsq(basis, y[idx], rcond=None)
    return np.asarray(coef, dtype=float)


def _fit_at(t: Array, y: Array, t0: float, omega: float, half_width: float) -> _Fit | None:
    """The local sinusoid fit evaluated at ``t0``: value, curvature, standard error."""
    idx = _window(t, t0, half_width)
    if idx.size < 3:
        return None
    phase = omega * (t[idx] - t0)
    basis = np.column_stack([np.ones(idx.size), np.cos(phase), np.sin(phase)])
    coef, *_ = np.linalg.lstsq(basis, y[idx], rcond=None)
    a, b = float(coef[0]), float(coef[1])
    dof = idx.size - 3
    resid = y[idx] - basis @ coef
    sigma_y = float(np.sqrt(resid @ resid / dof)) if dof > 0 else 0.0
    gram = basis.T @ basis
    if np.linalg.cond(gram) < 1e12:
        cov = np.linalg.inv(gram)
        sigma = sigma_y * float(np.sqrt(max(cov[0, 0] + cov[1, 1] + 2 * cov[0, 1], 0.0)))
    else:
        sigma = sigma_y
    return _Fit(t0, a + b, -b * omega**2, sigma)


def _extreme(t: Array, y: Array, lo: float, hi: float, sign: float, omega: float) -> _Fit | None:
    """Maximum (``sign = +1``) or minimum (``-1``) of ``y`` on ``[lo, hi]`` by local fits.

    Starts at the best sample of a 3-sample running mean and moves to the vertex of the
    fitted sinusoid (kept inside ``[lo, hi]``) until it stays put, so the result does
    not depend on which noisy sample happened to be largest.
    """
    inside = np.flatnonzero((t >= lo) & (t <= hi))
    if inside.size == 0:
        return None
    z = sign * y[inside]
    smooth = z.copy()
    if z.size >= 3:
        smooth[1:-1] = (z[:-2] + z[1:-1] + z[2:]) / 3
    t0 = float(t[inside[int(np.argmax(smooth))]])
    half_width = FIT_HALF_WIDTH * 2 * np.pi / omega
    best: _Fit | None = None
    for _ in range(4):
        coef = _sinusoid(t, sign * y, t0, omega, half_width)
        if coef is None or coef[1] <= 0:  # no vertex of the right kind here
            break
        shift = float(np.clip(np.arctan2(coef[2], coef[1]) / omega, -half_width, half_width))
        t0 = float(np.clip(t0 + shift, lo, hi))
        best = _fit_at(t, y, t0, omega, half_width)
        if abs(shift) < 1e-3 * half_width:
            break
    if best is None:
        k = inside[int(np.argmax(z))]
        return _Fit(float(t[k]), float(y[k]), 0.0, 0.0)
    return best


# --- per-cycle measurements -----------------------------------------------------------


@dataclass(frozen=True)
class _Timing:
    """Per-cycle timing from the switches (all full cycles, rising edge to rising edge)."""

    rise_idx: NDArray[np.intp]
    fall_idx: NDArray[np.intp]
    starts: Array
    periods: Array
    period_err: Array
    time_plus: Array
    valid: Mask


def _timing(switches: Switches, t_command: Array | None) -> _Timing:
    times, width = switches.time, switches.width
    rise_idx = np.flatnonzero(switches.rising)
    n = max(rise_idx.size - 1, 0)
    first, nxt = rise_idx[:n], rise_idx[1 : n + 1]
    fall_idx = first + 1  # switches alternate: one falling switch per cycle
    starts = times[first]
    periods = times[nxt] - starts
    time_plus = times[fall_idx] - starts
    valid = np.ones(n, dtype=bool)
    if n and t_command is not None and t_command.size > 1:
        shorter = float(np.median(np.minimum(time_plus, periods - time_plus)))
        dt = np.diff(t_command)
        for i in range(n):
            lo = int(np.searchsorted(t_command, switches.t_before[first[i]], "left"))
            hi = int(np.searchsorted(t_command, switches.t_after[nxt[i]], "right"))
            if hi - lo >= 2 and float(np.max(dt[lo : hi - 1])) > HIDDEN_STATE * shorter:
                valid[i] = False
    return _Timing(
        rise_idx, fall_idx, starts, periods, 0.5 * (width[first] + width[nxt]), time_plus, valid
    )


@dataclass
class _Output:
    """Per-cycle output measurements (``None`` where a cycle was not measured)."""

    amplitude: Array
    amplitude_err: Array
    means: Array
    peaks: list[_Fit | None]
    troughs: list[_Fit | None]
    state_peaks: list[_Fit | None]  # highest output in the -h state
    state_troughs: list[_Fit | None]  # lowest output in the +h state

    @classmethod
    def empty(cls, n: int) -> _Output:
        nan = np.full(n, np.nan)
        return cls(
            nan.copy(), nan.copy(), nan.copy(), [None] * n, [None] * n, [None] * n, [None] * n
        )


def _max_gap(t: Array, lo: float, hi: float) -> float:
    """Longest stretch of ``[lo, hi]`` without a sample of ``t`` [s]."""
    inside = t[(t > lo) & (t < hi)]
    return float(np.max(np.diff(np.concatenate([[lo], inside, [hi]]))))


def _cycle_mean(t: Array, y: Array, lo: float, hi: float) -> float:
    inside = (t >= lo) & (t <= hi)
    if inside.sum() < 2:
        return np.nan
    tt, yy = t[inside], y[inside]
    return float(np.sum(0.5 * (yy[1:] + yy[:-1]) * np.diff(tt)) / (tt[-1] - tt[0]))


def _measure_output(switches: Switches, timing: _Timing, t: Array, y: Array) -> _Output:
    n = timing.starts.size
    out = _Output.empty(n)
    for i in range(n):
        lo, period = float(timing.starts[i]), float(timing.periods[i])
        hi = lo + period
        if not timing.valid[i] or _max_gap(t, lo, hi) > 0.25 * period:
            continue
        omega = 2 * np.pi / period
        fall = float(switches.time[timing.fall_idx[i]])
        # Amplitude: the extremes over the whole cycle. Beta: those of each state.
        trough = _extreme(t, y, lo, hi, -1.0, omega)
        peak = _extreme(t, y, lo, hi, 1.0, omega)
        if trough is None or peak is None:
            continue
        out.peaks[i], out.troughs[i] = peak, trough
        out.state_troughs[i] = trough if trough.t0 <= fall else _extreme(t, y, lo, fall, -1, omega)
        out.state_peaks[i] = peak if peak.t0 >= fall else _extreme(t, y, fall, hi, 1.0, omega)
        out.amplitude[i] = 0.5 * (peak.value - trough.value)
        out.amplitude_err[i] = 0.5 * float(np.hypot(peak.sigma, trough.sigma))
        out.means[i] = _cycle_mean(t, y, lo, hi)
    return out


# --- steady cycles --------------------------------------------------------------------


def _agreement(values: Array, errors: Array, tail: NDArray[np.intp], error_factor: float) -> Mask:
    """Which values agree with the per-parity references of ``tail`` (module docstring)."""
    n = values.size
    refs = np.empty(n)
    for parity in (0, 1):
        same = tail[tail % 2 == parity]
        refs[parity::2] = np.median(values[same if same.size else tail])
    scatter = 1.4826 * float(np.median(np.abs(values[tail] - refs[tail])))
    ref_err = float(np.median(errors[tail]))
    allowed = STEADY_TOLERANCE * refs + np.maximum(
        3 * scatter, error_factor * (errors + 2 * ref_err)
    )
    with np.errstate(invalid="ignore"):
        return np.asarray(np.abs(values - refs) <= allowed)


def _steady_from(timing: _Timing, output: _Output | None) -> int:
    """First cycle of the steady run at the end (module docstring)."""
    n = timing.periods.size
    measured = timing.valid.copy()
    if output is not None:
        measured &= np.isfinite(output.amplitude)
    good = np.flatnonzero(measured)
    if good.size < MIN_STEADY_CYCLES:
        return int(good[0]) if good.size else n
    tail = good[-REFERENCE_CYCLES:]
    agree = _agreement(timing.periods, timing.period_err, tail, 1.0)
    if output is not None:
        agree &= _agreement(output.amplitude, output.amplitude_err, tail, 3.0)
    flags = agree[good]
    start = int(good[-1])
    for m in range(good.size - 1, -1, -1):
        if not flags[m] and (m == 0 or not flags[m - 1]):
            break
        start = int(good[m])
    while start < n - 1 and not agree[start]:
        start += 1
    return start


def _fit_edges(
    switches: Switches, timing: _Timing, steady: int, typical: float
) -> tuple[float, Array]:
    """Period and edge times over the steady cycles from two parallel lines.

    Rising and falling edges are each ``offset + period k``, ``k`` the cycle number:
    each cycle counts ``round(period / typical)`` (a cycle whose middle switches were
    lost in a gap counts two). Edge times are moved onto the lines, but kept inside
    their sample intervals.
    """
    times, width = switches.time, switches.width
    edges = times.copy()
    rise = timing.rise_idx[steady:]
    if rise.size < 2:
        return float(timing.periods[steady]), edges
    counts = np.maximum(np.round(timing.periods[steady:] / typical), 1.0)
    number = np.concatenate([[0.0], np.cumsum(counts)])  # of each rising edge in ``rise``
    span = np.arange(rise[0], rise[-1] + 1)
    falling = ~switches.rising[span]
    k = np.empty(span.size)
    k[~falling] = number
    k[falling] = number[:-1]  # the falling edge inside each cycle
    basis = np.column_stack([k, (~falling).astype(float), falling.astype(float)])
    root = 1.0 / np.maximum(width[span], 1e-9)
    coef, *_ = np.linalg.lstsq(basis * root[:, None], times[span] * root, rcond=None)
    edges[span] = np.clip(basis @ coef, switches.t_before[span], switches.t_after[span])
    return float(coef[0]), edges


# --- summaries ------------------------------------------------------------------------


def _spread(values: Array) -> float:
    finite = values[np.isfinite(values)]
    if finite.size < 2 or not np.mean(finite) > 0:
        return np.nan
    return float(np.std(finite, ddof=1) / np.mean(finite))


def _drift(centres: Array, means: Array, amplitude: float) -> float:
    ok = np.isfinite(means)
    if ok.sum() < 2 or not amplitude > 0:
        return np.nan
    slope = np.polyfit(centres[ok], means[ok], 1)[0]
    return float(abs(slope) * (centres[ok][-1] - centres[ok][0]) / amplitude)


def _repeated_extreme(y: Array, sign: float) -> bool:
    """Three or more consecutive samples exactly at the extreme of ``y`` (clipping)."""
    z = sign * y
    top = float(np.max(z))
    at = np.abs(z - top) <= 1e-12 * max(1.0, abs(top))
    if at.sum() < 3:
        return False
    runs = np.diff(np.concatenate([[0], at.astype(np.int8), [0]]))
    return bool(np.max(np.flatnonzero(runs == -1) - np.flatnonzero(runs == 1)) >= 3)


def _flat_tops(
    t: Array, y: Array, timing: _Timing, output: _Output, sel: Mask
) -> tuple[float, bool]:
    """Median peak curvature over ``A W^2`` (the flatter of peaks and troughs), clipping."""
    tops, bottoms = [], []
    clipped = counted = 0
    for i in np.flatnonzero(sel):
        peak, trough = output.peaks[i], output.troughs[i]
        if peak is None or trough is None:
            continue
        counted += 1
        scale = 0.5 * (peak.value - trough.value) * (2 * np.pi / timing.periods[i]) ** 2
        if scale > 0:
            tops.append(-peak.curvature / scale)
            bottoms.append(trough.curvature / scale)
        lo = timing.starts[i]
        cycle = y[(t >= lo) & (t <= lo + timing.periods[i])]
        if cycle.size and (_repeated_extreme(cycle, 1.0) or _repeated_extreme(cycle, -1.0)):
            clipped += 1
    if not tops:
        return np.nan, False
    curvature = float(min(np.median(tops), np.median(bottoms)))
    return curvature, counted > 0 and clipped >= 0.5 * counted


def _output_return(
    edges: Array, timing: _Timing, output: _Output, sel: Mask, t: Array, y: Array
) -> float:
    """Median ``|y(next rising edge) - y(rising edge)| / (2 A)`` over the steady cycles."""
    ratios = []
    for i in np.flatnonzero(sel & np.isfinite(output.amplitude)):
        period = float(timing.periods[i])
        omega, half_width = 2 * np.pi / period, FIT_HALF_WIDTH * period
        start = _fit_at(t, y, float(edges[timing.rise_idx[i]]), omega, half_width)
        stop = _fit_at(t, y, float(edges[timing.rise_idx[i + 1]]), omega, half_width)
        if start is not None and stop is not None and output.amplitude[i] > 0:
            ratios.append(abs(stop.value - start.value) / (2 * output.amplitude[i]))
    return float(np.median(ratios)) if ratios else np.nan


@dataclass(frozen=True)
class _Betas:
    pair: Array  # setpoint-free beta of each cycle's two switches
    reported: Array  # the law's own ratios with a reference, else ``pair``
    usable: Mask  # no state left on confirming its extreme
    setpoint: Array


def _betas(
    edges: Array, timing: _Timing, output: _Output, t: Array, y: Array, reference: Array | None
) -> _Betas:
    """Beta and setpoint implied by the switches of each cycle (module docstring)."""
    n = timing.starts.size
    pair, own, setpoint = np.full(n, np.nan), np.full(n, np.nan), np.full(n, np.nan)
    usable = np.zeros(n, dtype=bool)
    for i in range(n):
        trough, peak = output.state_troughs[i], output.state_peaks[i]
        if trough is None or peak is None or not peak.value > trough.value:
            continue
        rise = float(edges[timing.rise_idx[i]])
        down = float(edges[timing.fall_idx[i]])  # leaves +h
        up = float(edges[timing.rise_idx[i + 1]])  # leaves -h
        omega, half_width = 2 * np.pi / (up - rise), FIT_HALF_WIDTH * (up - rise)
        at_down = _fit_at(t, y, down, omega, half_width)
        at_up = _fit_at(t, y, up, omega, half_width)
        if at_down is None or at_up is None:
            continue
        y_lo, y_hi, y_down, y_up = trough.value, peak.value, at_down.value, at_up.value
        pair[i] = (y_down - y_up) / (y_hi - y_lo)
        if reference is not None:
            r_down, r_up = float(np.interp(down, t, reference)), float(np.interp(up, t, reference))
            e_max = float(np.interp(trough.t0, t, reference)) - y_lo
            e_min = float(np.interp(peak.t0, t, reference)) - y_hi
            setpoint[i] = 0.5 * (r_down + r_up)
            # Each switch on its own: a state with e_max <= 0 (e_min >= 0) carries none.
            ratios = [-(r_down - y_down) / e_max] if e_max > 0 else []
            ratios += [-(r_up - y_up) / e_min] if e_min < 0 else []
            usable[i] = bool(ratios)
            own[i] = float(np.mean(ratios)) if ratios else np.nan
        else:
            gap = min(y_down - y_lo, y_hi - y_up)
            usable[i] = gap >= DEGENERATE_STATE * (y_hi - y_lo)
            if abs(1 + pair[i]) > 1e-6:
                setpoint[i] = (y_down + pair[i] * y_lo) / (1 + pair[i])
    return _Betas(pair, own if reference is not None else pair, usable, setpoint)


def _last_cycle(t: Array, y: Array, rise: float, fall: float, next_rise: float) -> LastCycle | None:
    """Resample one cycle at 1 kHz with a cubic spline through the logged samples."""
    period = next_rise - rise
    n = round(period * NETWORK_RATE_HZ)
    lo = max(int(np.searchsorted(t, rise, "left")) - 2, 0)
    hi = min(int(np.searchsorted(t, next_rise, "right")) + 2, t.size)
    if n < 2 or hi - lo < 4:
        return None
    grid = np.arange(n) / NETWORK_RATE_HZ
    values = np.asarray(CubicSpline(t[lo:hi], y[lo:hi])(rise + grid), dtype=float)
    top, bottom = float(values.max()), float(values.min())
    centre, half = 0.5 * (top + bottom), 0.5 * (top - bottom)
    if not half > 0:
        return None
    relay = np.where(grid < fall - rise, 1.0, -1.0)
    return LastCycle(rise, period, grid, (values - centre) / half, relay, centre, half)


@dataclass
class _Summary:
    """Output-based results over the steady cycles (``nan`` without an output)."""

    betas: Array
    beta: float = np.nan
    setpoint: float = np.nan
    drift_fraction: float = np.nan
    curvature: float = np.nan
    output_return: float = np.nan
    clipped: bool = False
    last: LastCycle | None = None


def _summarise_output(
    timing: _Timing,
    output: _Output,
    sel: Mask,
    edges: Array,
    t: Array,
    y: Array,
    reference: Array | None,
) -> _Summary:
    betas = _betas(edges, timing, output, t, y, reference)
    summary = _Summary(betas.pair)
    chosen = sel & betas.usable & np.isfinite(betas.reported)
    if chosen.any():
        summary.beta = float(np.mean(betas.reported[chosen]))
        summary.setpoint = float(np.nanmean(betas.setpoint[chosen]))
    amplitude = float(np.mean(output.amplitude[sel]))
    centres = timing.starts[sel] + 0.5 * timing.periods[sel]
    summary.drift_fraction = _drift(centres, output.means[sel], amplitude)
    summary.curvature, summary.clipped = _flat_tops(t, y, timing, output, sel)
    summary.output_return = _output_return(edges, timing, output, sel, t, y)
    last = int(np.flatnonzero(sel)[-1])
    summary.last = _last_cycle(
        t,
        y,
        float(edges[timing.rise_idx[last]]),
        float(edges[timing.fall_idx[last]]),
        float(edges[timing.rise_idx[last + 1]]),
    )
    return summary


def analyse_cycles(
    switches: Switches,
    h: float,
    bias: float,
    t_y: Array | None = None,
    y: Array | None = None,
    reference: Array | None = None,
    command_limits: tuple[float, float] | None = None,
    t_command: Array | None = None,
) -> CycleAnalysis:
    """Measure the cycles of one segment (module docstring for the method).

    Parameters
    ----------
    switches : Switches
        The segment's relay switches, alternating.
    h, bias : float
        Relay amplitude and bias from the two command levels (``u = bias +- h``).
    t_y, y : ndarray, optional
        Output samples (``t_y`` increasing, seconds); without them only the timing
        (period, times at ``+h``) is measured and the rest is ``nan``.
    reference : ndarray, optional
        Setpoint at ``t_y``; when given, ``beta`` comes from each switch's error
        ``e = r - y`` against the extreme error before it, as in the law.
    command_limits : (float, float), optional
        Actuator limits of the command, for the ``saturation`` flag.
    t_command : ndarray, optional
        The command's sample times over the segment: a cycle with a command gap that
        may hide a relay state is not measured.

    Returns
    -------
    CycleAnalysis

    """
    timing = _timing(switches, t_command)
    n_cycles = timing.starts.size
    output = None
    if t_y is not None and y is not None and y.size >= FIT_MIN_SAMPLES:
        output = _measure_output(switches, timing, t_y, y)
    steady = _steady_from(timing, output)
    sel = np.zeros(n_cycles, dtype=bool)
    sel[steady:] = timing.valid[steady:]
    if output is not None:
        sel &= np.isfinite(output.amplitude)
    n_steady = int(sel.sum())
    periods = timing.periods
    period = amplitude = scatter = noise = asymmetry = np.nan
    edges = switches.time.copy()
    summary = _Summary(np.full(n_cycles, np.nan))
    if n_steady:
        typical = float(np.median(periods[sel]))
        period, edges = _fit_edges(switches, timing, steady, typical)
        scatter = 1.4826 * float(np.median(np.abs(periods[sel] - typical))) / typical
        noise = float(np.median(timing.period_err[sel])) / typical
        plus = timing.time_plus[sel]
        asymmetry = float(np.mean(plus) / np.mean(periods[sel] - plus))
        if output is not None and t_y is not None and y is not None:
            amplitude = float(np.mean(output.amplitude[sel]))
            summary = _summarise_output(timing, output, sel, edges, t_y, y, reference)
    saturated = summary.clipped or bool(summary.curvature < FLAT_TOP_CURVATURE)
    if command_limits is not None:
        low, high = sorted(command_limits)
        saturated = saturated or bias + h >= high - h / 100 or bias - h <= low + h / 100
    quality = Quality(
        too_few_cycles=n_steady < MIN_STEADY_CYCLES,
        saturation=bool(saturated),
        drift=bool(summary.drift_fraction > DRIFT_FRACTION),
        asymmetry=bool(abs(np.log(asymmetry)) > np.log1p(ASYMMETRY_TOLERANCE)),
        period_spread=_spread(periods[sel]),
        amplitude_spread=_spread(output.amplitude[sel]) if output is not None else np.nan,
        asymmetry_ratio=asymmetry,
        drift_fraction=summary.drift_fraction,
        peak_curvature=summary.curvature,
    )
    return CycleAnalysis(
        t_start=timing.starts,
        period_s=periods,
        amplitude=output.amplitude if output is not None else np.full(n_cycles, np.nan),
        mean=output.means if output is not None else np.full(n_cycles, np.nan),
        time_plus=timing.time_plus,
        valid=timing.valid if output is None else timing.valid & np.isfinite(output.amplitude),
        betas=summary.betas,
        steady_from=steady,
        n_steady=n_steady,
        period=float(period),
        amplitude_mean=amplitude,
        beta=summary.beta,
        setpoint=summary.setpoint,
        period_scatter=scatter,
        timing_noise=noise,
        output_return=summary.output_return,
        quality=quality,
        last_cycle=summary.last,
    )
