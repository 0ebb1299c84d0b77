r"""The HTML report (``dnnmrft report html``): :func:`render_html`.

One self-contained page rendered from a :class:`~dnnmrft_cli.report.view.ReportView`,
which the application layer (:func:`dnnmrft_cli.workflows.report.report_html`, the
library call) gathers from the workspace's results and the logs they name: nothing is
identified, tuned, flown or computed here. plotly.js is inlined once (from the
``plotly`` package, the ``report`` extra), each figure's data sits in its own
``application/json`` block (``<``, ``>`` and ``&`` escaped, so no string from a log can
close it), and every text from a log or a result is HTML-escaped, its control and format
characters (ESC, BEL, the right-to-left override) shown as escapes (``\x1b``,
``\u202e``), in the figures too, by the terminal's helper
(:func:`~dnnmrft_cli.printable.printable`). The page needs no network to open.

Sections: the logs (format, duration, profile, channels, MRFT segments per loop); per
loop the measured limit cycle over the identified model's, the identified parameters
with confidence and alternatives, the gains with their predicted margins, Bode and
Nyquist plots with the margins marked; the flight (position and attitude against their
set-points, the commands on their range, the command spectrum); the robustness trade-off
where a tuning holds one; the replay (paths, errors, the Table OACexps metrics).
"""

from __future__ import annotations

import html
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

from dnnmrft_cli.errors import SpecError
from dnnmrft_cli.printable import printable
from dnnmrft_cli.report import figures as fig
from dnnmrft_cli.report.view import LogView, LoopView, ReplayView, ReportView, Trace
from dnnmrft_cli.serialise import Result
from dnnmrft_cli.staging import write_text_atomic

__all__ = ["REPORT_SCHEMA", "HtmlReport", "plotly_js", "render_html"]

REPORT_SCHEMA = "dnnmrft.report/1"
_STYLE = """
body{font-family:system-ui,sans-serif;margin:2em auto;max-width:1100px;color:#222}
h1{font-size:1.6em}h2{border-bottom:1px solid #ccc;padding-bottom:.2em;margin-top:2em}
table{border-collapse:collapse;margin:.5em 0}td,th{border:1px solid #ddd;padding:.25em .6em;
text-align:left}th{background:#f4f4f4}.fig{height:420px}.note{color:#666;font-size:.9em}
.warn{color:#a40}
"""


@dataclass(frozen=True)
class HtmlReport(Result):
    """``dnnmrft.report/1``: the page written, its size, sections and figures.

    ``warnings``: a log changed since the results it carries were made (the page says
    so too); ``notes``: logs that could not be read again, files left out.
    """

    SCHEMA = REPORT_SCHEMA

    path: str
    bytes: int
    figures: int
    sections: tuple[str, ...]
    notes: tuple[str, ...] = ()
    warnings: tuple[str, ...] = ()


def plotly_js() -> str:
    """plotly.js, from the ``plotly`` package (:class:`SpecError` naming the extra without)."""
    try:
        path = resources.files("plotly") / "package_data" / "plotly.min.js"
        return path.read_text(encoding="utf-8")
    except (ModuleNotFoundError, FileNotFoundError, OSError) as err:
        msg = "the HTML report needs plotly.js: pip install 'dnnmrft[report]'"
        raise SpecError(msg) from err


def _e(value: object) -> str:
    return html.escape(printable(str(value)), quote=True)


def _printable_strings(value: Any) -> Any:  # noqa: ANN401 - a figure's JSON tree
    """A figure's tree with :func:`printable` applied to every string in it."""
    if isinstance(value, str):
        return printable(value)
    if isinstance(value, Mapping):
        return {k: _printable_strings(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        first = value[0] if value else None
        if value and (first is None or isinstance(first, int | float)):
            return value  # a series of numbers, NaN as None (the bulk of a figure)
        return [_printable_strings(v) for v in value]
    return value


def _number(value: object, digits: int = 4) -> str:
    if isinstance(value, bool) or value is None:
        return "-" if value is None else ("yes" if value else "no")
    if isinstance(value, int | float):
        return f"{value:.{digits}g}" if math.isfinite(value) else "-"
    return _e(value)


def _table(header: Sequence[str], rows: Sequence[Sequence[object]]) -> str:
    head = "".join(f"<th>{_e(h)}</th>" for h in header)
    body = "".join(
        "<tr>"
        + "".join(f"<td>{_number(c) if not isinstance(c, str) else _e(c)}</td>" for c in row)
        + "</tr>"
        for row in rows
    )
    return f"<table><tr>{head}</tr>{body}</table>"


class _Page:
    """The page being built: sections of HTML and the figures' data."""

    def __init__(self) -> None:
        self.parts: list[str] = []
        self.figures: list[str] = []
        self.sections: list[str] = []
        self.notes: list[str] = []
        self.warnings: list[str] = []

    def section(self, title: str) -> None:
        self.sections.append(title)
        self.parts.append(f"<h2>{_e(title)}</h2>")

    def add(self, markup: str) -> None:
        self.parts.append(markup)

    def note(self, text: str) -> None:
        self.notes.append(text)
        self.parts.append(f'<p class="note">{_e(text)}</p>')

    def warn(self, text: str) -> None:
        self.warnings.append(text)
        self.parts.append(f'<p class="warn">warning: {_e(text)}</p>')

    def figure(self, figure: Mapping[str, Any]) -> None:
        n = len(self.figures)
        text = json.dumps(_printable_strings(figure), allow_nan=False, separators=(",", ":"))
        safe = text.replace("&", "\\u0026").replace("<", "\\u003c").replace(">", "\\u003e")
        self.figures.append(safe)
        self.parts.append(
            f'<div class="fig" id="fig-{n}"></div>'
            f'<script type="application/json" id="fig-data-{n}">{safe}</script>'
        )

    def render(self, title: str, plotly_js: str) -> str:
        loader = (
            "document.querySelectorAll('div.fig').forEach(function(d){"
            "var f=JSON.parse("
            "document.getElementById(d.id.replace('fig-','fig-data-')).textContent);"
            "Plotly.newPlot(d,f.data,f.layout,{responsive:true,displaylogo:false});});"
        )
        return (
            '<!DOCTYPE html><html lang="en"><head><meta charset="utf-8">'
            f"<title>{_e(title)}</title><style>{_STYLE}</style>"
            f"<script>{plotly_js}</script></head><body><h1>{_e(title)}</h1>"
            + "".join(self.parts)
            + f"<script>{loader}</script></body></html>"
        )


# --------------------------------------------------------------------------- sections


def _log_summary(page: _Page, logs: Mapping[str, LogView | None]) -> None:
    page.section("Logs")
    for path, found in logs.items():
        if found is None:
            continue
        segments: dict[str, int] = {}
        for s in found.segments:
            segments[s.loop] = segments.get(s.loop, 0) + 1
        page.add(
            _table(
                ["log", "format", "duration [s]", "profile", "MRFT segments per loop"],
                [
                    [
                        path,
                        found.format,
                        found.duration_s,
                        found.profile,
                        ", ".join(f"{k}: {v}" for k, v in sorted(segments.items())) or "none",
                    ]
                ],
            )
        )
        page.add(
            _table(
                ["topic (or column)", "type", "messages", "rate [Hz]"],
                [[t.name, t.type, t.count, t.rate_hz] for t in found.topics],
            )
        )
        page.add(
            _table(
                ["channel", "source", "samples", "rate [Hz]"],
                [[c.name, c.source, c.samples, c.rate_hz] for c in found.channels],
            )
        )


def _loop_section(page: _Page, view: LoopView) -> None:
    loop = view.loop
    page.section(f"Loop {loop}")
    rows: list[list[object]] = [[k, v] for k, v in view.parameters.items()]
    domain = {None: "-", True: "yes", False: "NO"}[view.in_domain]
    rows += [
        ["class (confidence)", f"{_number(view.class_id)} ({_number(view.confidence, 3)})"],
        ["in domain", domain],
    ]
    page.add(_table(["identified", "value"], rows))
    if view.alternatives:
        page.add(
            _table(
                ["class", "probability", "joint cost with the first"],
                [[a.class_id, a.probability, a.joint_cost] for a in view.alternatives],
            )
        )
    for warning in view.warnings:
        page.add(f'<p class="warn">warning: {_e(warning)}</p>')
    g = view.gains
    if g is not None:
        page.add(
            _table(
                [
                    "structure",
                    "kp",
                    "ki",
                    "kd",
                    "gain margin",
                    "phase margin [deg]",
                    "delay margin [s]",
                ],
                [
                    [
                        g.structure,
                        g.kp,
                        g.ki,
                        g.kd,
                        g.gain_margin,
                        g.phase_margin_deg,
                        g.delay_margin_s,
                    ]
                ],
            )
        )
    if view.cycle is not None:
        page.figure(fig.limit_cycle(loop, view.cycle))
    if g is not None and view.open_loop is not None:
        page.figure(fig.bode(loop, g, view.open_loop))
        page.figure(fig.nyquist(loop, g, view.open_loop))
    if view.tradeoff is not None:
        page.figure(fig.tradeoff(loop, view.tradeoff))


def _flight_section(page: _Page, found: LogView) -> None:
    page.section("Flight")

    def traces(names: Sequence[str]) -> list[Trace]:
        return [Trace(c.name, c.t, c.values) for n in names if (c := found.channel(n)) is not None]

    for title, unit, names in (
        ("Position against set-point", "m", ("x", "x_ref", "y", "y_ref", "z", "z_ref")),
        (
            "Attitude against set-point",
            "rad",
            ("roll", "roll_ref", "pitch", "pitch_ref", "yaw", "yaw_ref"),
        ),
    ):
        shown = traces(names)
        if shown:
            page.figure(fig.flight_series(title, unit, shown))
    thrust = traces(("u_thrust",))
    if thrust:
        page.figure(fig.flight_series("Thrust command on its range", "u_thrust", thrust,
                                      (0.0, 1.0)))  # fmt: skip
    torques = traces(("u_roll", "u_pitch", "u_yaw"))
    if torques:
        page.figure(fig.flight_series("Torque commands", "normalised", torques))
        page.figure(fig.spectrum(found.spectrum))


def _replay_section(page: _Page, replay: ReplayView) -> None:
    page.section("Replay")
    page.add(
        f"<p>{_e(replay.log)}: vehicle {_e(replay.vehicle)} "
        f"({_e(replay.vehicle_source)}), simulated flight {_e(replay.status)}</p>"
    )
    rows = [[m.label, m.rmse_cm, m.ce_avg_cm, m.ce_max_cm] for m in replay.metrics]
    page.add(_table(["flight", "RMSE [cm]", "CE_avg [cm]", "CE_max [cm]"], rows))
    if replay.discrepancy_cm is not None:
        page.add(
            _table(
                ["simulation against flight", "x [cm]", "y [cm]", "z [cm]"],
                [["RMSE", *replay.discrepancy_cm]],
            )
        )
    for note in replay.notes:
        page.add(f'<p class="note">note: {_e(note)}</p>')
    if replay.series is not None:
        page.figure(fig.replay_paths(replay.series, replay.plane_axes))
        page.figure(fig.replay_errors(replay.series))


def render_html(view: ReportView, target: Path, plotly: str) -> HtmlReport:
    """Write the page of ``view`` to ``target`` (staged, then renamed) with ``plotly``.

    :class:`SpecError` when the page cannot be written.
    """
    page = _Page()
    for warning in view.warnings:
        page.warn(warning)
    for note in view.notes:
        page.note(note)
    _log_summary(page, view.logs)
    for loop in view.loops:
        _loop_section(page, loop)
    flight = None if view.flight is None else view.logs.get(view.flight)
    if flight is not None:
        _flight_section(page, flight)
    if view.replay is not None:
        _replay_section(page, view.replay)
    text = page.render(f"dnnmrft report: {view.root}", plotly)
    try:
        write_text_atomic(target, text)
    except OSError as err:
        msg = f"cannot write the report to {target}: {err.strerror or err}"
        raise SpecError(msg) from err
    return HtmlReport(
        str(target),
        len(text.encode("utf-8")),
        len(page.figures),
        tuple(page.sections),
        tuple(page.notes),
        tuple(page.warnings),
    )
