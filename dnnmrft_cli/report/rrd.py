"""The rerun recording (``dnnmrft report rrd``): :func:`render_rrd`.

One ``.rrd`` file for the rerun viewer, rendered from the same
:class:`~dnnmrft_cli.report.view.ReportView` as the HTML page (the application layer,
:func:`dnnmrft_cli.workflows.report.report_rrd`, gathers it): nothing is identified,
tuned, flown or computed here.

Layout of the recording, one timeline ``time`` (the log's time [s]); each log under its
own root, its file name escaped as one entity-path part (``/<log>/...``):

- ``/<log>/loops/<loop>/<channel>``: every loop's channels at full rate, sent as
  columns: output and set-point, the command under ``.../command/``; ``.../model``: the
  identified model's last steady cycles over the measured one; ``.../mrft``: markers at
  the start and end of each stored MRFT segment (those the identifications came from)
  on the output; ``.../replay``: the replayed output
  where the replay flew this log;
- ``/<log>/other/<channel>``: the log's channels that belong to no loop;
- ``/<log>/mrft``: one text entry per stored MRFT segment (loop, h, beta, period,
  cycles) at its start and end;
- ``/<log>/world/{reference,flight,replay}``: the 3-D paths (static), and
  ``/<log>/world/vehicle/{flight,replay}``: the vehicle's position over time.

The default blueprint holds one tab per log: the 3-D paths over the MRFT text log, beside
one tab per loop (its output over its command; a replayed log opens on x); the side
panels start collapsed. The file is written to a
staging file beside the target and renamed over it, so a failed run leaves what was
there. rerun-sdk is the ``rerun`` extra (about 700 MB); viewers open recordings of
their own minor version and one back, so the extra pins one minor version.
"""

from __future__ import annotations

import os
import re
import signal
import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dnnmrft_cli.errors import SpecError
from dnnmrft_cli.loops import LOOPS
from dnnmrft_cli.printable import printable
from dnnmrft_cli.progress import Steps, stage
from dnnmrft_cli.report.view import LogView, LoopView, ReplayView, ReportView
from dnnmrft_cli.serialise import Result
from dnnmrft_cli.staging import apply_umask, replace_onto, staging_folder

__all__ = ["RRD_SCHEMA", "RrdReport", "render_rrd", "rerun_module"]

RRD_SCHEMA = "dnnmrft.rrd/1"
#: The application id the viewer groups recordings by.
APPLICATION_ID = "dnnmrft"
#: The one timeline: the log's time [s].
TIMELINE = "time"
_POSITIONS = ("x", "y", "z")
_ANGLES = ("roll", "pitch", "yaw")
_REFERENCE_RGB = (150, 150, 150)
_FLIGHT_RGB = (31, 119, 180)
_REPLAY_RGB = (214, 39, 40)
_MODEL_RGB = (44, 160, 44)

#: Line and vehicle-marker radii, as shares of the path's extent (a hover test stays
#: within centimetres, a figure-eight spans metres).
_LINE_SHARE = 0.0015
_MARKER_SHARE = 0.015

Array = NDArray[np.float64]


def _extent(points: Array) -> float:
    """The largest side of the points' bounding box (1 mm at least) [m]."""
    return max(float(np.max(np.ptp(points, axis=0))), 1e-3)


@dataclass(frozen=True)
class RrdReport(Result):
    """``dnnmrft.rrd/1``: the recording written, its size and what it holds.

    ``entities``: the entity paths logged, in order; ``segments``: MRFT segments marked
    (the stored ones, of the loops identified from the logs read); ``warnings``: a log
    changed since the results it carries were made; ``notes``: logs not read again.
    """

    SCHEMA = RRD_SCHEMA

    path: str
    bytes: int
    rerun_version: str
    entities: tuple[str, ...]
    segments: int
    notes: tuple[str, ...] = ()
    warnings: tuple[str, ...] = ()


def rerun_module() -> Any:  # noqa: ANN401 - the rerun module
    """The ``rerun`` module (:class:`SpecError` naming the extra without it)."""
    try:
        import rerun as rr
    except ImportError as err:
        msg = "the rerun recording needs rerun-sdk: pip install 'dnnmrft[rerun]'"
        raise SpecError(msg) from err
    return rr


class _Recording:
    """The recording being written, and the entity paths it holds."""

    def __init__(self, rr: Any, stream: Any) -> None:  # noqa: ANN401
        self.rr = rr
        self.stream = stream
        self.entities: list[str] = []
        self.segments = 0

    def part(self, text: str) -> str:
        """``text`` as one entity-path part (control characters shown as escapes)."""
        return str(self.rr.escape_entity_path_part(printable(text)))

    def _entity(self, path: str) -> str:
        if path not in self.entities:
            self.entities.append(path)
        return path

    def scalars(
        self,
        path: str,
        t: Array,
        values: Array,
        name: str,
        rgb: tuple[int, int, int],
    ) -> None:
        """One time series, sent as columns (NaN samples left out)."""
        rr = self.rr
        keep = np.isfinite(t) & np.isfinite(values)
        if not keep.any():
            return
        entity = self._entity(path)
        self.stream.log(entity, rr.SeriesLines(names=printable(name), colors=[rgb]), static=True)
        self.stream.send_columns(
            entity,
            indexes=[rr.TimeColumn(TIMELINE, duration=np.asarray(t[keep], dtype=float))],
            columns=rr.Scalars.columns(scalars=np.asarray(values[keep], dtype=float)),
        )

    def markers(self, path: str, t: Sequence[float], values: Sequence[float], name: str) -> None:
        """Points on a time series (no line between them)."""
        rr = self.rr
        entity = self._entity(path)
        self.stream.log(
            entity, rr.SeriesPoints(names=printable(name), markers="diamond"), static=True
        )
        self.stream.send_columns(
            entity,
            indexes=[rr.TimeColumn(TIMELINE, duration=np.asarray(t, dtype=float))],
            columns=rr.Scalars.columns(scalars=np.asarray(values, dtype=float)),
        )

    def text(self, path: str, t: float, text: str) -> None:
        rr = self.rr
        self.stream.set_time(TIMELINE, duration=float(t))
        self.stream.log(self._entity(path), rr.TextLog(printable(text), level=rr.TextLogLevel.INFO))

    def path3d(self, path: str, points: Array, rgb: tuple[int, int, int]) -> None:
        keep = np.all(np.isfinite(points), axis=1)
        if np.count_nonzero(keep) < 2:
            return
        self.stream.log(
            self._entity(path),
            self.rr.LineStrips3D(
                [points[keep]], colors=[rgb], radii=[_LINE_SHARE * _extent(points[keep])]
            ),
            static=True,
        )

    def moving_point(self, path: str, t: Array, points: Array, rgb: tuple[int, int, int]) -> None:
        rr = self.rr
        keep = np.isfinite(t) & np.all(np.isfinite(points), axis=1)
        if not keep.any():
            return
        entity = self._entity(path)
        radius = _MARKER_SHARE * _extent(points[keep])
        self.stream.log(entity, rr.Points3D.from_fields(colors=[rgb], radii=[radius]), static=True)
        self.stream.send_columns(
            entity,
            indexes=[rr.TimeColumn(TIMELINE, duration=np.asarray(t[keep], dtype=float))],
            columns=rr.Points3D.columns(positions=np.asarray(points[keep], dtype=float)),
        )


def _log_label(path: str, taken: set[str]) -> str:
    """The log's file name, made unique among the recording's logs."""
    label = printable(Path(path).name) or "log"
    n = 2
    unique = label
    while unique in taken:
        unique = f"{label} ({n})"
        n += 1
    taken.add(unique)
    return unique


def _place_of_channel() -> dict[str, str]:
    """Canonical channel -> where in a log's tree it goes (``loops/<loop>[/command]``)."""
    out: dict[str, str] = {}
    for loop in LOOPS:
        out.setdefault(loop.output, f"loops/{loop.name}")
        out.setdefault(f"{loop.output}_ref", f"loops/{loop.name}")
        out.setdefault(loop.command, f"loops/{loop.name}/command")
    return out


def _log_channels(rec: _Recording, root: str, found: LogView) -> None:
    """Every channel of the log, each where :func:`_place_of_channel` says (or ``other``)."""
    places = _place_of_channel()
    for channel in found.channels:
        base = f"{root}/{places.get(channel.name, 'other')}"
        path = f"{base}/{rec.part(channel.name)}"
        rgb = _REFERENCE_RGB if channel.name.endswith("_ref") else _FLIGHT_RGB
        rec.scalars(path, channel.t, channel.values, channel.name, rgb)


def _segments(rec: _Recording, root: str, found: LogView, loops: Sequence[LoopView]) -> None:
    """The stored MRFT segments marked, and each loop's model cycle drawn."""
    for seg in found.segments:
        rec.segments += 1
        what = (
            f"MRFT test of {seg.loop}: h {seg.h:.4g}, beta {seg.beta:.3g}, "
            f"period {seg.period_s:.4g} s, {seg.n_cycles} cycles"
        )
        rec.text(f"{root}/mrft", seg.t_start, f"{what}: starts")
        rec.text(f"{root}/mrft", seg.t_end, f"{what}: ends")
        if seg.output_at_ends is not None:
            rec.markers(
                f"{root}/loops/{rec.part(seg.loop)}/mrft",
                [seg.t_start, seg.t_end],
                list(seg.output_at_ends),
                "MRFT start and end",
            )
    for loop in loops:
        if loop.log != found.path or loop.cycle is None or loop.cycle.model is None:
            continue
        model = loop.cycle.model
        rec.scalars(
            f"{root}/loops/{rec.part(loop.loop)}/model", model.x, model.y, model.name, _MODEL_RGB
        )


def _replay(rec: _Recording, root: str, replay: ReplayView) -> None:
    series = replay.series
    if series is None:
        return
    t = series.t
    rec.path3d(f"{root}/world/reference", series.reference, _REFERENCE_RGB)
    rec.path3d(f"{root}/world/flight", series.measured, _FLIGHT_RGB)
    rec.path3d(f"{root}/world/replay", series.simulated, _REPLAY_RGB)
    rec.moving_point(f"{root}/world/vehicle/flight", t, series.measured, _FLIGHT_RGB)
    rec.moving_point(f"{root}/world/vehicle/replay", t, series.simulated, _REPLAY_RGB)
    loops = {loop.output: loop.name for loop in LOOPS}
    for names, values in ((_POSITIONS, series.simulated), (_ANGLES, series.simulated_angles)):
        for i, name in enumerate(names):
            path = f"{root}/loops/{loops[name]}/replay"
            rec.scalars(path, t, values[:, i], "replay", _REPLAY_RGB)


def _flight_paths(rec: _Recording, root: str, found: LogView) -> None:
    """The logged 3-D path and reference, where no replay of this log holds them."""
    if found.flight_path is not None:
        rec.path3d(f"{root}/world/flight", found.flight_path.points, _FLIGHT_RGB)
        rec.moving_point(
            f"{root}/world/vehicle/flight", found.flight_path.t, found.flight_path.points,
            _FLIGHT_RGB,
        )  # fmt: skip
    if found.reference_path is not None:
        rec.path3d(f"{root}/world/reference", found.reference_path.points, _REFERENCE_RGB)


def _loop_view(rrb: Any, root: str, loop: str, entities: Sequence[str]) -> Any:  # noqa: ANN401
    """One loop: its output (with set-point, model, replay, MRFT marks) over its command."""
    origin = f"{root}/loops/{loop}"
    output = rrb.TimeSeriesView(
        origin=origin, contents=["+ $origin/**", "- $origin/command/**"], name=loop
    )
    if not any(e.startswith(f"{origin}/command/") for e in entities):
        return output
    command = rrb.TimeSeriesView(origin=f"{origin}/command", name=f"{loop} command")
    return rrb.Vertical(output, command, row_shares=[2, 1], name=loop)


def _blueprint(roots: Sequence[tuple[str, str]], entities: Sequence[str]) -> Any:  # noqa: ANN401
    """One tab per log: the 3-D paths over the MRFT text log, beside a tab per loop.

    A replayed log opens on its position loops (x, y, altitude first); the side panels
    start collapsed, leaving the room to the plots.
    """
    import rerun.blueprint as rrb

    tabs = []
    for root, label in roots:
        loops = [
            loop.name
            for loop in LOOPS
            if any(e.startswith(f"{root}/loops/{loop.name}/") for e in entities)
        ]
        if any(e.startswith(f"{root}/loops/") and e.endswith("/replay") for e in entities):
            first = [n for n in ("x", "y", "altitude") if n in loops]
            loops = first + [n for n in loops if n not in first]
        left: list[Any] = []
        if any(e.startswith(f"{root}/world/") for e in entities):
            left.append(rrb.Spatial3DView(origin=f"{root}/world", name="paths"))
        if f"{root}/mrft" in entities:
            left.append(rrb.TextLogView(origin=f"{root}/mrft", name="MRFT segments"))
        columns: list[Any] = []
        if left:
            columns.append(left[0] if len(left) == 1 else rrb.Vertical(*left, row_shares=[3, 2]))
        if loops:
            columns.append(
                rrb.Tabs(*(_loop_view(rrb, root, n, entities) for n in loops), name="loops")
            )
        if columns:
            shares = [2, 3] if len(columns) == 2 else None
            tabs.append(rrb.Horizontal(*columns, column_shares=shares, name=label))
    return rrb.Blueprint(
        rrb.Tabs(*tabs),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.TimePanel(state="collapsed", timeline=TIMELINE),
    )


def _record(rec: _Recording, view: ReportView, steps: Steps | None) -> list[tuple[str, str]]:
    taken: set[str] = set()
    roots = []
    replay_log = None if view.replay is None else view.replay.log
    for log_path, found in view.logs.items():
        label = _log_label(log_path, taken)
        root = "/" + rec.part(label)
        stage(steps, f"recording {label}")
        if found is not None:
            _log_channels(rec, root, found)
            _segments(rec, root, found, view.loops)
        if log_path == replay_log and view.replay is not None:
            _replay(rec, root, view.replay)
        elif found is not None:
            _flight_paths(rec, root, found)
        roots.append((root, label))
    return roots


#: How rerun-sdk's Rust side names the system error behind a failed write.
_OS_ERROR = re.compile(r"\(os error (\d+)\)")


def _os_error_text(err: RuntimeError) -> str | None:
    """The system's words for the I/O error behind a rerun ``RuntimeError``, or ``None``.

    rerun-sdk reports a failed file write (a full disk: ``No space left on device (os
    error 28)``) as a ``RuntimeError``; any other is a bug and keeps its traceback.
    """
    found = _OS_ERROR.search(str(err))
    if found is None:
        return None
    return os.strerror(int(found.group(1)))


def _uninterrupted(make: Callable[[], Any]) -> Any:  # noqa: ANN401 - what ``make`` makes
    """``make()`` with Ctrl-C held until it returns, then raised as ``KeyboardInterrupt``.

    A ``RecordingStream`` interrupted inside its constructor is left without its
    native handle, and its ``__del__`` then prints an ``AttributeError`` after the
    interruption; held, Ctrl-C interrupts before or after, never inside. Outside the
    main thread (where no signal handler can be set) ``make`` runs as it is.
    """
    if threading.current_thread() is not threading.main_thread():
        return make()
    caught: list[int] = []
    previous = signal.signal(signal.SIGINT, lambda signum, _frame: caught.append(signum))
    try:
        made = make()
    finally:
        signal.signal(signal.SIGINT, previous)
    if caught:
        if callable(previous):
            previous(signal.SIGINT, None)  # Python's own raises KeyboardInterrupt
        elif previous != signal.SIG_IGN:
            raise KeyboardInterrupt
    return made


def render_rrd(
    view: ReportView,
    target: Path,
    rr: Any,  # noqa: ANN401 - the rerun module
    *,
    steps: Steps | None = None,
) -> RrdReport:
    """Write the recording of ``view`` to ``target`` with the ``rr`` module (docstring).

    Written to a staging file beside ``target`` and renamed over it; :class:`SpecError`
    when it cannot be written. ``steps`` hears of each log recorded.
    """
    try:
        with staging_folder(target) as staging:
            staged = staging / target.name
            stream = _uninterrupted(
                lambda: rr.RecordingStream(
                    APPLICATION_ID, make_default=False, make_thread_default=False
                )
            )
            rec = _Recording(rr, stream)
            # Logged before the file sink is set: the stream buffers it, and the blueprint
            # (which needs the entity paths) goes with the sink.
            roots = _record(rec, view, steps)
            stream.save(staged, default_blueprint=_blueprint(roots, rec.entities))
            stream.flush()
            stream.disconnect()
            apply_umask(staged)
            replace_onto(staged, target)
    except OSError as err:
        msg = f"cannot write the recording to {target}: {err.strerror or err}"
        raise SpecError(msg) from err
    except RuntimeError as err:
        why = _os_error_text(err)
        if why is None:
            raise
        msg = f"cannot write the recording to {target}: {why}"
        raise SpecError(msg) from err
    return RrdReport(
        str(target),
        target.stat().st_size,
        str(rr.__version__),
        tuple(rec.entities),
        rec.segments,
        view.notes,
        view.warnings,
    )
