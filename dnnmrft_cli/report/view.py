"""What the report shows: plain frozen records of numbers, arrays and strings.

The application layer (:mod:`dnnmrft_cli.workflows.report`) builds a :class:`ReportView`
from the workspace's stored results and the logs they name, computing once what the
figures need (the model's MRFT cycle, the open-loop frequency response, the spectra, the
replay's errors); the page (:mod:`.html`) and the recording (:mod:`.rrd`) render it and
compute nothing. Floats keep their meaning: NaN where a value is not known, ``inf``
where it is infinite (a gain margin without a phase crossover); a renderer leaves out
what is not finite.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "AlternativeView",
    "ChannelView",
    "CycleView",
    "GainsView",
    "LogView",
    "LoopView",
    "MetricsRow",
    "OpenLoopView",
    "PathView",
    "ReplaySeriesView",
    "ReplayView",
    "ReportView",
    "SegmentView",
    "TopicView",
    "Trace",
    "TradeoffView",
]

Array = NDArray[np.float64]
Complex = NDArray[np.complex128]


@dataclass(frozen=True)
class Trace:
    """One named curve: ``y`` against ``x``."""

    name: str
    x: Array
    y: Array


# --------------------------------------------------------------------------- logs


@dataclass(frozen=True)
class TopicView:
    """A topic (ROS, MCAP), message type (DataFlash, ULog) or column (CSV) of a log."""

    name: str
    type: str
    count: int
    rate_hz: float


@dataclass(frozen=True)
class ChannelView:
    """A canonical channel at full rate: ``t`` [s, log time], ``values``.

    ``rate_hz`` is the inverse of the median step (the logging rate).
    """

    name: str
    source: str
    t: Array
    values: Array
    rate_hz: float

    @property
    def samples(self) -> int:
        """Number of samples."""
        return int(self.t.size)


@dataclass(frozen=True)
class SegmentView:
    """A stored MRFT segment (the one a loop was identified from), as it was measured.

    ``output_at_ends`` is the logged output at ``t_start`` and ``t_end`` (``None``
    where the log has no output channel of the loop).
    """

    loop: str
    t_start: float
    t_end: float
    h: float
    beta: float
    period_s: float
    n_cycles: int
    output_at_ends: tuple[float, float] | None = None


@dataclass(frozen=True)
class PathView:
    """A 3-D path over time: ``t`` [s] and ``points`` ``(n, 3)`` [m]."""

    t: Array
    points: Array


@dataclass(frozen=True)
class LogView:
    """A log read again: its summary, every channel, the stored segments found in it.

    ``segments`` are the MRFT segments the workspace's identifications came from (the
    report does not search the log again). ``flight_path``/``reference_path``: the
    logged position and its set-point, each on its own ``x`` channel's times (``None``
    without all three axes); ``spectrum``: amplitude spectra of the torque commands.
    """

    path: str
    format: str
    duration_s: float
    profile: str
    topics: tuple[TopicView, ...]
    channels: tuple[ChannelView, ...]
    segments: tuple[SegmentView, ...] = ()
    flight_path: PathView | None = None
    reference_path: PathView | None = None
    spectrum: tuple[Trace, ...] = ()

    def channel(self, name: str) -> ChannelView | None:
        """The channel called ``name``, or ``None``."""
        return next((c for c in self.channels if c.name == name), None)


# --------------------------------------------------------------------------- loops


@dataclass(frozen=True)
class AlternativeView:
    """A candidate class: its probability and its joint cost with the top class."""

    class_id: int
    probability: float
    joint_cost: float


@dataclass(frozen=True)
class GainsView:
    """A loop's gains (``u = kp e + ki integral(e) - kd dy/dt``) and their margins.

    ``gain_margin_db`` is ``20 log10(gain_margin)``; crossovers in rad/s (NaN: none).
    """

    structure: str
    kp: float
    ki: float
    kd: float
    gain_margin: float
    gain_margin_db: float
    phase_margin_deg: float
    delay_margin_s: float
    gain_crossover_rad_s: float
    phase_crossover_rad_s: float


@dataclass(frozen=True)
class OpenLoopView:
    """The open loop ``L = C G`` (a lateral loop through its closed inner loop).

    ``w`` [rad/s]; ``magnitude_db``; ``phase_deg`` unwrapped, starting near -90 deg (the
    integrator); ``response`` is ``L(j w)`` itself; ``nyquist`` the part of the curve
    near -1 (``|L| < 6``), real against imaginary part. For a digital controller the
    frequencies end below its Nyquist frequency. ``band_*`` are the lowest and highest
    magnitude and phase over the models the test cannot reject (at 95 %), and
    ``band_nyquist`` those models' curves near -1 (empty without a model set).
    """

    w: Array
    response: Complex
    magnitude_db: Array
    phase_deg: Array
    nyquist: Trace
    band_db: tuple[Array, Array] | None = None
    band_phase_deg: tuple[Array, Array] | None = None
    band_nyquist: tuple[Trace, ...] = ()


@dataclass(frozen=True)
class CycleView:
    """The measured MRFT cycle and the identified model's steady cycle over it.

    ``t``, ``output``: the loop's output from half a second before the segment to its
    end; ``command`` the relay command at the output's samples (NaN where there is
    none); ``model`` the model's last three steady cycles, aligned on the measured
    cycle's upward crossing 3.5 periods before the end (``None``: no usable model).
    """

    t: Array
    output: Array
    command: Array
    model: Trace | None


@dataclass(frozen=True)
class TradeoffView:
    """The performance-robustness trade-off (seed Fig. PerfGM) and the tuning's own point.

    ``gain_margin`` reached at each level, ``ise_increase_pct`` (NaN: none); with the
    predicted tracking, ``rmse_increase_pct`` and the ``trajectory`` flown. The
    ``chosen_*`` values are the tuning's own (NaN: not known).
    """

    gain_margin: Array
    ise_increase_pct: Array
    chosen_gain_margin: float
    chosen_ise_increase_pct: float
    rmse_increase_pct: Array | None = None
    trajectory: str | None = None
    chosen_rmse_increase_pct: float = float("nan")


@dataclass(frozen=True)
class LoopView:
    """One identified loop as the page shows it.

    ``parameters`` are the identified process's (name -> value, in its units);
    ``class_id``, ``confidence``, ``in_domain`` ``None`` where not known (a process
    entered by hand); ``log`` the log it came from. ``gains`` and ``open_loop`` are the
    workspace's tuning of the loop (else the identification's own), ``cycle`` needs the
    log read again.
    """

    loop: str
    parameters: Mapping[str, float]
    class_id: int | None = None
    confidence: float | None = None
    in_domain: bool | None = None
    alternatives: tuple[AlternativeView, ...] = ()
    warnings: tuple[str, ...] = ()
    log: str | None = None
    gains: GainsView | None = None
    open_loop: OpenLoopView | None = None
    tradeoff: TradeoffView | None = None
    cycle: CycleView | None = None


# --------------------------------------------------------------------------- replay


@dataclass(frozen=True)
class MetricsRow:
    """One flight's tracking (seed Table OACexps) [cm]; ``None`` where not known."""

    label: str
    rmse_cm: float | None
    ce_avg_cm: float | None
    ce_max_cm: float | None


@dataclass(frozen=True)
class ReplaySeriesView:
    """The flight and its replay at the log's position samples.

    ``t`` [s]; ``reference``, ``measured``, ``simulated`` positions ``(n, 3)`` [m];
    ``simulated_angles`` ``(n, 3)`` [rad]; ``flight_error_cm``/``replay_error_cm`` the
    distance of flight and replay to the reference [cm] (NaN: no sample).
    """

    t: Array
    reference: Array
    measured: Array
    simulated: Array
    simulated_angles: Array
    flight_error_cm: Array
    replay_error_cm: Array


@dataclass(frozen=True)
class ReplayView:
    """The stored replay: what flew, its metrics, and its series where stored.

    ``metrics``: the flight, the replay and each what-if; ``discrepancy_cm`` the RMSE of
    the simulation against the flight per axis (x, y, z).
    """

    log: str
    vehicle: str
    vehicle_source: str
    status: str
    plane_axes: tuple[int, int]
    metrics: tuple[MetricsRow, ...]
    discrepancy_cm: tuple[float | None, float | None, float | None] | None = None
    notes: tuple[str, ...] = ()
    series: ReplaySeriesView | None = None


# --------------------------------------------------------------------------- the report


@dataclass(frozen=True)
class ReportView:
    """Everything one report shows.

    ``logs``: every log the results name (identifications' first, the replay's last),
    each with its view, or ``None`` where it could not be read again (a note says why);
    ``flight``: the log whose flight is shown (the replay's, else the first); ``notes``
    and ``warnings`` (a log changed since its results were made) go on the page and to
    the command's output.
    """

    root: str
    logs: Mapping[str, LogView | None] = field(default_factory=dict)
    loops: tuple[LoopView, ...] = ()
    flight: str | None = None
    replay: ReplayView | None = None
    notes: tuple[str, ...] = ()
    warnings: tuple[str, ...] = ()
