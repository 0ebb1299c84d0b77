"""Steady MRFT cycles measured in a logged segment: period, amplitude, beta, quality.

A segment (found by :mod:`dnnmrft_cli.mrft.segments`) is a run of relay switches, each
known only to lie between two logged command samples (:mod:`.switching`). Everything
here works on those irregular samples; only the network's input (the last cycle) is
resampled, to 1 kHz, at the end (:mod:`.last_cycle`). The work is in index windows of
the time arrays (:func:`numpy.searchsorted`, cumulative sums, one padded block of local
fits for all cycles), so a log of any length costs time in proportion to its samples.

Cycles. A cycle runs from a rising edge of ``u`` to the next (as in
:meth:`~dnnmrft_cli.mrft.simulator.MrftResponse.limit_cycle`). Its period is the time
between the edges, each edge at the middle of its sample interval; its amplitude is
half the peak-to-peak of the output ``y`` over the cycle (:mod:`.cycle_output`), the
peak and the trough each taken from a local least-squares fit (:mod:`.local_fits`).

Local fits. Around an extreme or a switching instant ``t0`` the output is fitted by
``a + b cos(W (t - t0)) + c sin(W (t - t0))``, ``W = 2 pi / T`` the cycle's angular
frequency, over the samples within ``FIT_HALF_WIDTH`` (0.1) ``T`` of ``t0`` (at least
the 5 nearest samples), re-centred on the fitted vertex until it stays put. For a
sinusoid this is exact at any width; the MRFT output of the SOIPTD processes is close
to one (third harmonic 1.5-4 % of the first), so the fit stays nearly unbiased where a
parabola through the 5 samples of a 120 Hz log of a 0.1 s cycle loses 0.4 %.

Steady cycles (:mod:`.steady`): the transient is skipped; the steady run at the end is
the one that agrees with the last half of the run of cycles at the end whose periods
agree (so a chattering start of any length is no reference). Cycles with a hole in the samples
are not measured and are skipped: a command gap longer than ``HIDDEN_STATE`` (3/4) of
the shorter relay state (it may hide a whole state, so the cycle may be two), or an
output gap longer than a quarter period.

Segment values, over the steady cycles:

* ``period``: the common slope of two weighted least-squares lines through the rising
  and the falling edge times against their cycle number (:func:`.switching.fit_edges`;
  the error falls as ``N^-1.5``). At 120 Hz the edges on the lines are within 0.3 ms
  (standard deviation) of the true switches where each sample interval alone leaves
  2.4 ms;
* ``amplitude_mean``: the mean of the cycle amplitudes;
* ``beta`` and ``setpoint``: implied by the switching points (:mod:`.beta`). With only
  cycles whose state was left on confirming its extreme and no reference, ``beta`` is
  ``nan``.

On clean simulations the estimate is within 0.015 of the law's beta for beta from -0.9
to 0.6; what it recovers is the beta the sampled law realised, which on the fastest
processes of the domain (a 0.1 s cycle at 1 kHz) is up to 0.035 short of its setting.
Quality flags and their thresholds: :mod:`.quality`.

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
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dnnmrft_cli.mrft.beta import cycle_betas
from dnnmrft_cli.mrft.cycle_output import Output, measure_output
from dnnmrft_cli.mrft.folded_cycle import FoldedCycle, fold_cycles
from dnnmrft_cli.mrft.last_cycle import NETWORK_RATE_HZ, LastCycle, last_cycle
from dnnmrft_cli.mrft.local_fits import FIT_MIN_SAMPLES
from dnnmrft_cli.mrft.quality import (
    ASYMMETRY_TOLERANCE,
    DRIFT_FRACTION,
    FLAT_TOP_CURVATURE,
    Quality,
    drift,
    flat_tops,
    output_return,
    spread,
)
from dnnmrft_cli.mrft.steady import MIN_STEADY_CYCLES, STEADY_TOLERANCE, steady_from
from dnnmrft_cli.mrft.switching import Switches, Timing, cycle_timing, fit_edges
from dnnmrft_cli.serialise import Result, jsonable

__all__ = [
    "ASYMMETRY_TOLERANCE",
    "DRIFT_FRACTION",
    "FLAT_TOP_CURVATURE",
    "MIN_STEADY_CYCLES",
    "NETWORK_RATE_HZ",
    "STEADY_TOLERANCE",
    "CycleAnalysis",
    "LastCycle",
    "Quality",
    "Switches",
    "analyse_cycles",
]

Array = NDArray[np.float64]
Mask = NDArray[np.bool_]


@dataclass(frozen=True)
class CycleAnalysis(Result):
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
        Per cycle, the setpoint-free beta of its two switches (:mod:`.beta`).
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
    #: The last steady cycles' samples folded onto one period (:mod:`.folded_cycle`).
    folded: FoldedCycle | None = field(default=None, repr=False, metadata={"json": False})

    @property
    def n_cycles(self) -> int:
        """Number of full cycles, transient included."""
        return int(self.t_start.size)

    @property
    def steady(self) -> Mask:
        """Which cycles are steady and measured."""
        return np.asarray((np.arange(self.n_cycles) >= self.steady_from) & self.valid)

    def cycles_dict(self) -> list[dict[str, Any]]:
        """One JSON-ready entry per cycle."""
        steady = self.steady
        return [
            {
                "t_start": float(self.t_start[i]),
                "period_s": float(self.period_s[i]),
                "amplitude": jsonable(float(self.amplitude[i])),
                "steady": bool(steady[i]),
            }
            for i in range(self.n_cycles)
        ]


@dataclass(frozen=True)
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
    folded: FoldedCycle | None = None


def _summarise_output(
    timing: Timing,
    output: Output,
    sel: Mask,
    edges: Array,
    signals: tuple[Array, Array, Array | None],
    switches: Switches,
) -> _Summary:
    t, y, reference = signals
    betas = cycle_betas(edges, timing, output, t, y, reference)
    chosen = sel & betas.usable & np.isfinite(betas.reported)
    beta = setpoint = np.nan
    if chosen.any():
        beta = float(np.mean(betas.reported[chosen]))
        setpoint = float(np.nanmean(betas.setpoint[chosen]))
    amplitude = float(np.mean(output.amplitude[sel]))
    centres = timing.starts[sel] + 0.5 * timing.periods[sel]
    curvature, clipped = flat_tops(t, y, timing, output, sel)
    last = int(np.flatnonzero(sel)[-1])
    steady_idx = np.flatnonzero(sel)
    folded = fold_cycles(
        t,
        y,
        edges[timing.rise_idx[steady_idx]],
        edges[timing.fall_idx[steady_idx]],
        edges[timing.rise_idx[steady_idx + 1]],
        (switches.time, switches.rising, switches.width),
    )
    return _Summary(
        betas=betas.pair,
        beta=beta,
        setpoint=setpoint,
        drift_fraction=drift(centres, output.means[sel], amplitude),
        curvature=curvature,
        output_return=output_return(edges, timing, output, sel, t, y),
        clipped=clipped,
        last=last_cycle(
            t,
            y,
            float(edges[timing.rise_idx[last]]),
            float(edges[timing.fall_idx[last]]),
            float(edges[timing.rise_idx[last + 1]]),
        ),
        folded=folded,
    )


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
    timing = cycle_timing(switches, t_command)
    n_cycles = timing.starts.size
    output = None
    measured = timing.valid
    if t_y is not None and y is not None and y.size >= FIT_MIN_SAMPLES:
        output = measure_output(switches, timing, t_y, y)
        measured = measured & np.isfinite(output.amplitude)
        steady = steady_from(
            timing.periods, timing.period_err, measured, output.amplitude, output.amplitude_err
        )
    else:
        steady = steady_from(timing.periods, timing.period_err, measured)
    sel = np.zeros(n_cycles, dtype=bool)
    sel[steady:] = measured[steady:]
    n_steady = int(sel.sum())
    periods = timing.periods
    period = amplitude = scatter = noise = asymmetry = np.nan
    edges = switches.time.copy()
    summary = _Summary(np.full(n_cycles, np.nan))
    if n_steady:
        typical = float(np.median(periods[sel]))
        period, edges = fit_edges(switches, timing, steady, typical)
        scatter = 1.4826 * float(np.median(np.abs(periods[sel] - typical))) / typical
        noise = float(np.median(timing.period_err[sel])) / typical
        plus = timing.time_plus[sel]
        asymmetry = float(np.mean(plus) / np.mean(periods[sel] - plus))
        if output is not None and t_y is not None and y is not None:
            amplitude = float(np.mean(output.amplitude[sel]))
            summary = _summarise_output(
                timing, output, sel, edges, (t_y, y, reference), switches
            )
    saturated = summary.clipped or bool(summary.curvature < FLAT_TOP_CURVATURE)
    if command_limits is not None:
        low, high = sorted(command_limits)
        saturated = saturated or bias + h >= high - h / 100 or bias - h <= low + h / 100
    quality = Quality(
        too_few_cycles=n_steady < MIN_STEADY_CYCLES,
        saturation=bool(saturated),
        drift=bool(summary.drift_fraction > DRIFT_FRACTION),
        asymmetry=bool(abs(np.log(asymmetry)) > np.log1p(ASYMMETRY_TOLERANCE)),
        period_spread=spread(periods[sel]),
        amplitude_spread=spread(output.amplitude[sel]) if output is not None else np.nan,
        asymmetry_ratio=asymmetry,
        drift_fraction=summary.drift_fraction,
        peak_curvature=summary.curvature,
    )
    nan = np.full(n_cycles, np.nan)
    return CycleAnalysis(
        t_start=timing.starts,
        period_s=periods,
        amplitude=output.amplitude if output is not None else nan,
        mean=output.means if output is not None else nan.copy(),
        time_plus=timing.time_plus,
        valid=measured,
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
        folded=summary.folded,
    )
