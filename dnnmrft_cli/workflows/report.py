"""Gather what a report shows: :func:`report_html` and :func:`report_rrd` (``dnnmrft report``).

The workspace's stored results (identifications, tunings, the replay) are read as
objects, and each log they name is read again once for its series: its bytes are hashed
first and compared with the sha256 its results stored (a changed log gives a warning
naming it, and is still drawn as it is now), then its channels are read with the
profile the identification read it with (:func:`~dnnmrft_cli.mrft.inspection.read_channels`:
no MRFT segment search; the segments drawn are the stored ones). What the figures need
is computed here, once, by the stages that own it: the identified model's MRFT cycle by
the MRFT simulator, the open loop ``C G`` by the process and controller models of
:mod:`dnnmrft_cli.plant`; the margins are the stored ones. The result is a
:class:`~dnnmrft_cli.report.view.ReportView`, which :mod:`dnnmrft_cli.report` renders.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from dnnmrft_cli.errors import DnnMrftError, MissingResultError
from dnnmrft_cli.identification.identify import LoopIdentification
from dnnmrft_cli.identification.identify_log import IdentificationRecord
from dnnmrft_cli.logs.log_file import LogReference, log_sha256
from dnnmrft_cli.loops import LATERAL_LOOPS, LOOP_CHANNELS
from dnnmrft_cli.plant.cascade import LateralCascade
from dnnmrft_cli.plant.model_set import ModelSet
from dnnmrft_cli.plant.models import InnerProcess, LateralProcess
from dnnmrft_cli.progress import Steps, counted
from dnnmrft_cli.report.files import check_output
from dnnmrft_cli.report.html import HtmlReport, plotly_js, render_html
from dnnmrft_cli.report.rrd import RrdReport, render_rrd, rerun_module
from dnnmrft_cli.report.view import (
    AlternativeView,
    ChannelView,
    CycleView,
    GainsView,
    LogView,
    LoopView,
    MetricsRow,
    OpenLoopView,
    PathView,
    ReplaySeriesView,
    ReplayView,
    ReportView,
    SegmentView,
    TopicView,
    Trace,
    TradeoffView,
)
from dnnmrft_cli.tuning.bounds import UncertainLoop
from dnnmrft_cli.workspace import Workspace, WorkspaceLike

__all__ = [
    "CYCLE_MARGIN_S",
    "gather",
    "model_cycle",
    "open_loop",
    "report_html",
    "report_rrd",
    "spectra",
]

if TYPE_CHECKING:
    from dnnmrft_cli.mrft.inspection import Inspection
    from dnnmrft_cli.sim.metrics import TrackingMetrics
    from dnnmrft_cli.sim.replay import Replay
    from dnnmrft_cli.tuning.results import Tuning

Array = NDArray[np.float64]
#: Where the MRFT cycle is shown before its segment [s].
CYCLE_MARGIN_S = 0.5
#: Points of the open loop's frequency grid, and its span around the crossovers [decades].
OPEN_LOOP_POINTS = 900
OPEN_LOOP_SPAN = (-2.5, 2.0)
#: The part of the Nyquist curve drawn: ``|L|`` below this.
NYQUIST_NEAR = 6.0
#: Shortest command series whose spectrum is drawn [samples].
SPECTRUM_MIN_SAMPLES = 16
_TORQUES = ("u_roll", "u_pitch", "u_yaw")


# --------------------------------------------------------------------------- stored results


@dataclass(frozen=True)
class _Stored:
    """The workspace's results, as objects, and the logs they name."""

    root: Path
    identifications: dict[str, IdentificationRecord]
    tunings: dict[str, Tuning]
    replay: Replay | None
    notes: list[str] = field(default_factory=list)

    def references(self) -> dict[str, list[tuple[str | None, LogReference]]]:
        """Each log named (identifications' first, the replay's last), with who names it.

        Who: the identified loop's name, ``None`` for the replay.
        """
        named: dict[str, list[tuple[str | None, LogReference]]] = {}
        for loop, record in self.identifications.items():
            if record.log is not None and record.log.path:
                named.setdefault(record.log.path, []).append((loop, record.log))
        if self.replay is not None and self.replay.log.path:
            named.setdefault(self.replay.log.path, []).append((None, self.replay.log))
        return named

    def profile(self, path: str) -> str | None:
        """The profile the log was identified with (``None``: pick it from the log again)."""
        for record in self.identifications.values():
            if record.log is not None and record.log.path == path and record.profile:
                return record.profile
        return None

    @property
    def flight_log(self) -> str | None:
        """The log of the flight to show: the replay's, else the first one named."""
        if self.replay is not None:
            return self.replay.log.path
        return next(iter(self.references()), None)


def _stored(space: Workspace) -> _Stored:
    """The results of ``space``; :class:`MissingResultError` when it holds none."""
    identifications, notes = space.identifications()
    tunings = {tuning.loop: tuning for tuning in space.tunings().values()}
    replay = space.replay()
    if not (identifications or tunings or replay):
        msg = (
            f"the workspace {space.root}/ holds no results to report: run "
            "'dnnmrft identify LOG' first (then 'dnnmrft tune', 'dnnmrft replay LOG')"
        )
        raise MissingResultError(msg)
    return _Stored(space.root, identifications, tunings, replay, list(notes))


# --------------------------------------------------------------------------- the logs


def _listing(words: Sequence[str]) -> str:
    """``a``, ``a and b``, ``a, b and c``."""
    return words[0] if len(words) == 1 else f"{', '.join(words[:-1])} and {words[-1]}"


def _changed(path: str, named: Sequence[tuple[str | None, LogReference]]) -> str | None:
    """A warning when ``path``'s bytes are not those its results stored, else ``None``.

    :class:`OSError` when the log cannot be read.
    """
    now = log_sha256(Path(path))
    stale = [who for who, ref in named if ref.sha256 and ref.sha256 != now]
    if not stale:
        return None
    loops = [who for who in stale if who is not None]
    results = []
    if loops:
        results.append(f"the {_listing(loops)} identification{'s' if len(loops) > 1 else ''}")
    if None in stale:
        results.append("the replay")
    return (
        f"the log {path} has changed since {' and '.join(results)} (its sha256 is not the "
        "stored one): it is drawn as it is now, which may not match the stored results"
    )


def _channel_view(channel: Any) -> ChannelView:  # noqa: ANN401 - a logs Channel
    return ChannelView(
        channel.name, channel.source, np.asarray(channel.t, dtype=float),
        np.asarray(channel.values, dtype=float), float(channel.median_rate_hz),
    )  # fmt: skip


def _path(channels: dict[str, ChannelView], names: Sequence[str]) -> PathView | None:
    """The three channels on the first one's times, ``None`` unless all are there."""
    if not all(n in channels and channels[n].samples for n in names):
        return None
    t = channels[names[0]].t
    return PathView(t, np.column_stack([np.interp(t, channels[n].t, channels[n].values)
                                        for n in names]))  # fmt: skip


def _segment_view(segment: Any, channels: dict[str, ChannelView]) -> SegmentView:  # noqa: ANN401
    output = channels.get(LOOP_CHANNELS.get(segment.loop, ("", ""))[0])
    ends = None
    if output is not None and output.samples:
        at = np.interp([segment.t_start, segment.t_end], output.t, output.values)
        ends = (float(at[0]), float(at[1]))
    return SegmentView(
        segment.loop, float(segment.t_start), float(segment.t_end), float(segment.h),
        float(segment.beta), float(segment.period_s), int(segment.n_cycles), ends,
    )  # fmt: skip


def _log_view(found: Inspection, segments: Sequence[Any]) -> LogView:
    """The log read again, with the stored ``segments`` it holds."""
    channels = {c.name: _channel_view(c) for c in found.channels}
    return LogView(
        path=found.path,
        format=found.format,
        duration_s=float(found.duration_s),
        profile=found.profile,
        topics=tuple(
            TopicView(t.name, t.type, int(t.count), float(t.rate_hz)) for t in found.topics
        ),
        channels=tuple(channels.values()),
        segments=tuple(_segment_view(s, channels) for s in segments),
        flight_path=_path(channels, ("x", "y", "z")),
        reference_path=_path(channels, ("x_ref", "y_ref", "z_ref")),
    )


def spectra(log: LogView) -> tuple[Trace, ...]:
    """Amplitude spectra of the torque commands, each on its median rate [Hz]."""
    out = []
    for name in _TORQUES:
        c = log.channel(name)
        if c is None or c.samples < SPECTRUM_MIN_SAMPLES:
            continue
        dt = float(np.median(np.diff(c.t)))
        x = c.values - float(np.mean(c.values))
        amplitude = np.asarray(2.0 * np.abs(np.fft.rfft(x * np.hanning(x.size))) / x.size)
        f = np.asarray(np.fft.rfftfreq(x.size, dt), dtype=float)
        out.append(Trace(name, f[1:], amplitude[1:]))
    return tuple(out)


def _read_logs(
    stored: _Stored, notes: list[str], warnings: list[str], steps: Steps | None
) -> dict[str, LogView | None]:
    """Each log named, hashed and read once (``None``, with a note, where it is not)."""
    from dnnmrft_cli.mrft import inspection

    logs: dict[str, LogView | None] = {}
    for path, named in stored.references().items():
        logs[path] = None
        if not Path(path).exists():
            notes.append(f"the log {path} is no longer there: its summary and series are left out")
            continue
        try:
            changed = _changed(path, named)
            found = inspection.read_channels(path, stored.profile(path), steps=steps)
        except OSError as err:
            notes.append(f"the log {path} could not be read again ({err.strerror or err})")
            continue
        except DnnMrftError as err:
            notes.append(f"the log {path} could not be read again ({err})")
            continue
        if changed is not None:
            warnings.append(changed)
        segments = [
            record.identified.mrft
            for record in stored.identifications.values()
            if record.identified is not None and record.log is not None and record.log.path == path
        ]
        logs[path] = _log_view(found, segments)
    return logs


# --------------------------------------------------------------------------- the loops


def _upward_crossing(t: Array, y: Array, segment: Any) -> float:  # noqa: ANN401 - MrftSegment
    """Where the measured cycle crosses its set-point upwards, 3.5 periods before the end.

    In the law's sign (the output negated where it was logged inverted); the identified
    model's steady cycle is drawn from there, over the last steady cycles.
    """
    period = float(segment.period_s)
    after = t >= float(segment.t_end) - 3.5 * period
    e = y - float(segment.setpoint)
    if segment.output_inverted:
        e = -e
    up = np.flatnonzero(after[:-1] & (e[:-1] < 0) & (e[1:] >= 0))
    return float(t[up[0]]) if up.size else float(segment.t_end) - 3 * period


def model_cycle(identified: LoopIdentification, t_align: float) -> Trace | None:
    """The identified model's last three steady MRFT cycles, from ``t_align`` on.

    The model (a lateral loop: through its inner loop closed with the identification's
    inner gains) under the logged test's relay (``beta``, ``h``) from rest, simulated by
    :func:`~dnnmrft_cli.mrft.simulator.simulate_mrft` for twelve periods; in the logged
    sign around the logged set-point. ``None`` where the model cannot be flown.
    """
    from dnnmrft_cli.mrft.law import MrftParameters
    from dnnmrft_cli.mrft.simulator import simulate_mrft

    segment = identified.mrft
    process = identified.as_tested()  # the test's own hold in its delay
    inner = identified.tuning.inner
    plant: InnerProcess | LateralCascade
    if isinstance(process, InnerProcess):
        plant = process
    elif inner is not None and isinstance(inner.process, InnerProcess):
        plant = LateralCascade(inner.process, inner.gains, process)
    else:
        return None
    period = float(segment.period_s)
    if not (math.isfinite(period) and period > 0):
        return None
    try:
        response = simulate_mrft(
            plant, MrftParameters(beta=float(segment.beta), h=float(segment.h)),
            dt=min(1e-3, period / 200), duration=12 * period,
        )  # fmt: skip
    except (DnnMrftError, ValueError):
        return None
    t, y = np.asarray(response.t), np.asarray(response.y)
    last = t >= t[-1] - 3 * period
    t, y = t[last], y[last]
    up = np.flatnonzero((y[:-1] < 0) & (y[1:] >= 0))
    shift = t_align - (t[up[0]] if up.size else t[0])
    sign = -1.0 if segment.output_inverted else 1.0
    return Trace("identified model", t + shift, float(segment.setpoint) + sign * y)


def _cycle(record: IdentificationRecord, log: LogView | None) -> CycleView | None:
    identified = record.identified
    if identified is None or log is None:
        return None
    output_name, command_name = LOOP_CHANNELS.get(record.loop, (record.loop, ""))
    y, u = log.channel(output_name), log.channel(command_name)
    segment = identified.mrft
    if y is None:
        return None
    lo, hi = float(segment.t_start) - CYCLE_MARGIN_S, float(segment.t_end)
    ky = (y.t >= lo) & (y.t <= hi)
    if not ky.any():
        return None
    t, output = y.t[ky], y.values[ky]
    command = np.full_like(t, np.nan)
    if u is not None:
        ku = (u.t >= lo) & (u.t <= hi)
        if ku.any():
            command = np.interp(t, u.t[ku], u.values[ku])
    return CycleView(
        t, output, command, model_cycle(identified, _upward_crossing(t, output, segment))
    )


def open_loop(
    tuning: Tuning, sets: tuple[ModelSet | None, ModelSet | None] = (None, None)
) -> OpenLoopView:
    """The open loop ``C G`` of a tuned loop as its controller flies it, around its crossovers.

    ``G`` is the loop's process (a lateral loop: through its inner loop closed with the
    inner gains, :class:`~dnnmrft_cli.plant.cascade.LateralCascade`), ``C`` its PID, as
    the tuning's controllers fly them (:mod:`dnnmrft_cli.plant.loop_paths`); exact, the
    delays included, on 900 log-spaced frequencies from 2.5 decades below the gain
    crossover (else the phase crossover, else 10 rad/s) to 2 above, or to just below a
    digital controller's Nyquist frequency. ``sets`` (the loop's and, for x/y, its inner
    loop's models the test cannot reject) add the band: the loop of every model at the
    ends of the set's axes at 95 % (:mod:`dnnmrft_cli.tuning.bounds`).
    """
    m = tuning.margins
    marks = [m.gain_crossover_rad_s, m.phase_crossover_rad_s]
    known = [float(w) for w in marks if math.isfinite(w) and w > 0]
    centre = math.log10(known[0] if known else 10.0)
    top = min(centre + OPEN_LOOP_SPAN[1], math.log10(0.999 * tuning.controller.nyquist_rad_s))
    w = np.logspace(min(centre + OPEN_LOOP_SPAN[0], top - 1.0), top, OPEN_LOOP_POINTS)
    uncertain = _uncertain_loop(tuning, sets)
    response = uncertain.loop_at(np.zeros(uncertain.dimension)).open_loop_at(tuning.gains, w)
    phase = _phase_deg(response)
    near = np.abs(response) < NYQUIST_NEAR
    view = OpenLoopView(
        w, response, 20 * np.log10(np.abs(response)), phase,
        Trace("L(jw)", response.real[near], response.imag[near]),
    )  # fmt: skip
    if uncertain.dimension == 0:
        return view
    radius = uncertain.radius(0.95)
    curves = []
    for axis in range(uncertain.dimension):
        for sign in (-1.0, 1.0):
            u = np.zeros(uncertain.dimension)
            u[axis] = sign * radius
            try:
                curves.append(uncertain.loop_at(u).open_loop_at(tuning.gains, w))
            except DnnMrftError:  # a model whose inner loop is unstable: no curve
                continue
    if not curves:
        return view
    magnitude = 20 * np.log10(np.abs(np.stack(curves)))
    phases = np.stack([_phase_deg(c) for c in curves])
    traces = tuple(
        Trace(
            "model of the set", c.real[np.abs(c) < NYQUIST_NEAR], c.imag[np.abs(c) < NYQUIST_NEAR]
        )
        for c in curves
    )
    return replace(
        view, band_db=(magnitude.min(axis=0), magnitude.max(axis=0)),
        band_phase_deg=(phases.min(axis=0), phases.max(axis=0)), band_nyquist=traces,
    )  # fmt: skip


def _phase_deg(response: NDArray[np.complex128]) -> Array:
    phase = np.degrees(np.unwrap(np.angle(response)))
    return np.asarray(phase - 360.0 * round(float(phase[0] + 90.0) / 360.0))  # near -90 deg


def _uncertain_loop(tuning: Tuning, sets: tuple[ModelSet | None, ModelSet | None]) -> UncertainLoop:
    """The tuned loop with its sets: (own, inner) for x/y, (own, None) for an inner loop."""
    own, inner_set = sets
    inner = tuning.inner
    if (
        inner is not None
        and isinstance(inner.process, InnerProcess)
        and isinstance(tuning.process, LateralProcess)
    ):
        return UncertainLoop(
            inner.process, inner_set, tuning.controller, tuning.process, own, inner.gains,
            inner.controller,
        )  # fmt: skip
    plant = tuning.process
    if not isinstance(plant, InnerProcess):  # a lateral tuning without its inner loop
        msg = f"the {tuning.loop} tuning holds no inner loop to close"
        raise MissingResultError(msg)
    return UncertainLoop(plant, own, tuning.controller)


def _gains(tuning: Tuning) -> GainsView:
    g, m = tuning.gains, tuning.margins
    gm = float(m.gain_margin)
    gm_db = 20 * math.log10(gm) if math.isfinite(gm) and gm > 0 else math.nan
    return GainsView(
        tuning.structure, g.kp, g.ki, g.kd, gm, gm_db, float(m.phase_margin_deg),
        float(m.delay_margin_s), float(m.gain_crossover_rad_s), float(m.phase_crossover_rad_s),
    )  # fmt: skip


def _floats(values: Sequence[float | None]) -> Array:
    return np.asarray([math.nan if v is None else v for v in values], dtype=float)


def _tradeoff(tuning: Tuning) -> TradeoffView | None:
    curve = tuning.tradeoff
    if curve is None or not np.size(curve.min_gain_margin):
        return None
    view = TradeoffView(
        np.asarray(curve.gain_margin, dtype=float), np.asarray(curve.ise_increase_pct, dtype=float),
        float(tuning.margins.gain_margin), float(tuning.cost.ise_increase_pct),
    )  # fmt: skip
    tracking = curve.tracking
    if tracking is None:
        return view
    chosen = tracking.chosen_rmse_increase_pct
    return replace(
        view, rmse_increase_pct=_floats(tracking.rmse_increase_pct),
        trajectory=tracking.trajectory, chosen_rmse_increase_pct=math.nan if chosen is None
        else float(chosen),
    )  # fmt: skip


def _model_set(record: IdentificationRecord | None) -> ModelSet | None:
    return None if record is None or record.identified is None else record.identified.uncertainty


def _loop_view(
    record: IdentificationRecord,
    tuning: Tuning | None,
    logs: dict[str, LogView | None],
    inner_record: IdentificationRecord | None = None,
) -> LoopView:
    process = record.process
    identified = record.identified
    tuned = tuning if tuning is not None else (None if identified is None else identified.tuning)
    log = None if record.log is None or not record.log.path else record.log.path
    view = LoopView(
        loop=record.loop,
        parameters={f.name: float(getattr(process, f.name)) for f in fields(process)},
        class_id=record.class_id,
        log=log,
        gains=None if tuned is None else _gains(tuned),
        open_loop=None
        if tuned is None
        else open_loop(tuned, (_model_set(record), _model_set(inner_record))),
        tradeoff=None if tuned is None else _tradeoff(tuned),
        cycle=_cycle(record, None if log is None else logs.get(log)),
    )
    if identified is None:
        return view
    return replace(
        view, confidence=float(identified.confidence), in_domain=bool(identified.in_domain),
        alternatives=tuple(AlternativeView(a.class_id, a.probability, a.joint_cost)
                           for a in identified.alternatives),
        warnings=tuple(identified.warnings),
    )  # fmt: skip


# --------------------------------------------------------------------------- the replay


def _cm(metrics: TrackingMetrics | None, key: str) -> float | None:
    value = None if metrics is None else getattr(metrics, key)
    return None if value is None else 100.0 * float(value)


def _row(label: str, metrics: TrackingMetrics | None) -> MetricsRow:
    return MetricsRow(label, _cm(metrics, "rmse_plane"), _cm(metrics, "ce_avg"),
                      _cm(metrics, "ce_max"))  # fmt: skip


def _replay_view(replay: Replay) -> ReplayView:
    rows = [_row("measured", replay.measured), _row("simulated", replay.simulated)]
    rows += [_row(f"what-if: {w.label} ({w.status})", w.metrics) for w in replay.what_ifs]
    d = replay.discrepancy
    discrepancy = None if d is None else (100 * d.x, 100 * d.y, 100 * d.z)
    series = None
    s = replay.series
    if s is not None and np.size(s.t):
        series = ReplaySeriesView(
            s.t, s.reference, s.measured, s.simulated, s.simulated_angles,
            100 * np.linalg.norm(s.measured - s.reference, axis=1),
            100 * np.linalg.norm(s.simulated - s.reference, axis=1),
        )  # fmt: skip
    return ReplayView(
        replay.log.path, replay.vehicle, replay.vehicle_source, replay.status,
        (int(replay.plane_axes[0]), int(replay.plane_axes[1])), tuple(rows), discrepancy,
        tuple(replay.notes), series,
    )  # fmt: skip


# --------------------------------------------------------------------------- the report


def gather(workspace: WorkspaceLike = None, *, steps: Steps | None = None) -> ReportView:
    """What the report of ``workspace`` shows (module docstring).

    :class:`MissingResultError` for a workspace without results. ``steps`` hears of each
    log read again and each loop computed.
    """
    return _gather(_stored(Workspace.of(workspace)), steps)


def _gather(stored: _Stored, steps: Steps | None) -> ReportView:
    notes: list[str] = list(stored.notes)
    warnings: list[str] = []
    logs = _read_logs(stored, notes, warnings, steps)
    flight = stored.flight_log
    shown = None if flight is None else logs.get(flight)
    if flight is not None and shown is not None:
        logs[flight] = replace(shown, spectrum=spectra(shown))
    loops = tuple(
        _loop_view(
            record, stored.tunings.get(loop), logs,
            stored.identifications.get(LATERAL_LOOPS.get(loop, "")),
        )
        for loop, record in counted(steps, "drawing the loops",
                                    list(stored.identifications.items()))
    )  # fmt: skip
    replay = None if stored.replay is None else _replay_view(stored.replay)
    return ReportView(str(stored.root), logs, loops, flight, replay, tuple(notes),
                      tuple(warnings))  # fmt: skip


def report_html(
    workspace: WorkspaceLike = None,
    out: str | Path = "report.html",
    *,
    steps: Steps | None = None,
) -> HtmlReport:
    """Write the HTML report of ``workspace``'s results to ``out`` (:mod:`.report.html`).

    ``workspace`` is a :class:`~dnnmrft_cli.workspace.Workspace` or a folder (default:
    the usual one). Raises :class:`MissingResultError` for an empty workspace,
    :class:`~dnnmrft_cli.errors.SpecError` without plotly.js or for an output that
    cannot be written (checked before any work). ``steps`` hears of each log read again
    and each loop drawn. A log changed since its results were made is a warning in the
    result (and on the page); a log no longer there, a note.
    """
    target = Path(out)
    check_output(target, "report")
    stored = _stored(Workspace.of(workspace))
    plotly = plotly_js()
    return render_html(_gather(stored, steps), target, plotly)


def report_rrd(
    workspace: WorkspaceLike = None,
    out: str | Path = "flight.rrd",
    *,
    steps: Steps | None = None,
) -> RrdReport:
    """Write the rerun recording of ``workspace``'s results to ``out`` (:mod:`.report.rrd`).

    Raises :class:`MissingResultError` for an empty workspace or one whose results name
    no log, :class:`~dnnmrft_cli.errors.SpecError` without rerun-sdk or for an output
    that cannot be written (checked before any work). ``steps`` hears of each log read
    again and recorded. Warnings and notes as for :func:`report_html`.
    """
    target = Path(out)
    check_output(target, "recording")
    stored = _stored(Workspace.of(workspace))
    if not stored.references():
        msg = (
            f"the results in {stored.root}/ name no log to record (identifications entered "
            "by hand): run 'dnnmrft identify LOG' or 'dnnmrft replay LOG' first"
        )
        raise MissingResultError(msg)
    rr = rerun_module()
    return render_rrd(_gather(stored, steps), target, rr, steps=steps)
