"""The HTML report: :func:`report_html` (``dnnmrft report html``).

One self-contained page built from the workspace's results (identifications, tunings,
the replay) and the logs they name, re-read for display only: nothing is identified,
tuned or flown here. plotly.js is inlined once (from the ``plotly`` package, the
``report`` extra), each figure's data sits in its own ``application/json`` block (``<``,
``>`` and ``&`` escaped, so no string from a log can close it), and every text from a
log or a result is HTML-escaped. The page needs no network to open.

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

import numpy as np

from dnnmrft_cli.errors import SpecError
from dnnmrft_cli.progress import Steps, counted
from dnnmrft_cli.report import figures as fig
from dnnmrft_cli.report.sources import (
    check_output,
    inspect_again,
    load_sources,
    model_cycle,
    upward_crossing,
)
from dnnmrft_cli.serialise import Result
from dnnmrft_cli.staging import write_text_atomic
from dnnmrft_cli.workspace import Workspace

__all__ = ["REPORT_SCHEMA", "HtmlReport", "report_html"]

REPORT_SCHEMA = "dnnmrft.report/1"
#: Where the MRFT cycle is shown around its segment [s].
_CYCLE_MARGIN_S = 0.5
_STYLE = """
body{font-family:system-ui,sans-serif;margin:2em auto;max-width:1100px;color:#222}
h1{font-size:1.6em}h2{border-bottom:1px solid #ccc;padding-bottom:.2em;margin-top:2em}
table{border-collapse:collapse;margin:.5em 0}td,th{border:1px solid #ddd;padding:.25em .6em;
text-align:left}th{background:#f4f4f4}.fig{height:420px}.note{color:#666;font-size:.9em}
.warn{color:#a40}
"""


@dataclass(frozen=True)
class HtmlReport(Result):
    """``dnnmrft.report/1``: the page written, its size, sections and figures."""

    SCHEMA = REPORT_SCHEMA

    path: str
    bytes: int
    figures: int
    sections: tuple[str, ...]
    notes: tuple[str, ...] = ()


def _plotly_js() -> str:
    try:
        path = resources.files("plotly") / "package_data" / "plotly.min.js"
        return path.read_text(encoding="utf-8")
    except (ModuleNotFoundError, FileNotFoundError, OSError) as err:
        msg = "the HTML report needs plotly.js: pip install 'dnnmrft[report]'"
        raise SpecError(msg) from err


def _e(value: object) -> str:
    return html.escape(str(value), quote=True)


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

    def section(self, title: str) -> None:
        self.sections.append(title)
        self.parts.append(f"<h2>{_e(title)}</h2>")

    def add(self, markup: str) -> None:
        self.parts.append(markup)

    def note(self, text: str) -> None:
        self.notes.append(text)
        self.parts.append(f'<p class="note">{_e(text)}</p>')

    def figure(self, figure: Mapping[str, Any]) -> None:
        n = len(self.figures)
        text = json.dumps(figure, allow_nan=False, separators=(",", ":"))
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


def _log_summary(page: _Page, logs: Mapping[str, Any]) -> None:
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
                [[c.name, c.source, c.samples, c.median_rate_hz] for c in found.channels],
            )
        )


def _loop_section(
    page: _Page,
    loop: str,
    ident: Mapping[str, Any],
    tuning: Mapping[str, Any] | None,
    found: Any,  # noqa: ANN401 - an Inspection or None
) -> None:
    from dnnmrft_cli.loops import LOOP_CHANNELS

    page.section(f"Loop {loop}")
    process = ident["process"]
    rows = [[k, process[k]] for k in ("K", "T_prop", "T1", "T2", "tau") if k in process]
    rows += [
        ["class (confidence)", f"{ident.get('class_id')} ({_number(ident.get('confidence'), 3)})"],
        ["in domain", "yes" if ident.get("in_domain") else "NO"],
    ]
    page.add(_table(["identified", "value"], rows))
    alternatives = ident.get("alternatives") or []
    if alternatives:
        page.add(
            _table(
                ["class", "probability", "joint cost with the first"],
                [
                    [a.get("class_id"), a.get("probability"), a.get("joint_cost")]
                    for a in alternatives
                ],
            )
        )
    for warning in ident.get("warnings") or []:
        page.add(f'<p class="warn">warning: {_e(warning)}</p>')
    tuned = tuning or ident.get("tuning")
    if tuned is not None:
        g, m = tuned["gains"], tuned["margins"]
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
                        tuned.get("structure"),
                        g["kp"],
                        g.get("ki", 0.0),
                        g["kd"],
                        m.get("gain_margin"),
                        m.get("phase_margin_deg"),
                        m.get("delay_margin_s"),
                    ]
                ],
            )
        )
    seg = ident.get("mrft")  # absent from an identification entered by hand
    output, command = LOOP_CHANNELS.get(loop, (loop, ""))
    channels = {} if found is None else {c.name: c for c in found.channels}
    if isinstance(seg, dict) and output in channels and command in channels:
        lo, hi = float(seg["t_start"]) - _CYCLE_MARGIN_S, float(seg["t_end"])
        y, u = channels[output], channels[command]
        ky = (y.t >= lo) & (y.t <= hi)
        ku = (u.t >= lo) & (u.t <= hi)
        model = model_cycle(ident, upward_crossing(y.t[ky], y.values[ky], seg))
        page.figure(
            fig.limit_cycle(
                loop,
                y.t[ky],
                y.values[ky],
                np.interp(y.t[ky], u.t[ku], u.values[ku]) if ku.any() else y.values[ky] * np.nan,
                model,
            )
        )
    if tuned is not None:
        page.figure(fig.bode(tuned))
        page.figure(fig.nyquist(tuned))
        curve = tuned.get("tradeoff")
        if isinstance(curve, dict) and curve.get("min_gain_margin"):
            page.figure(fig.tradeoff(loop, tuned))


def _flight_section(page: _Page, found: Any) -> None:  # noqa: ANN401 - an Inspection
    channels = {c.name: c for c in found.channels}
    page.section("Flight")

    def pairs(names: Sequence[str]) -> list[tuple[str, np.ndarray, np.ndarray]]:
        return [(n, channels[n].t, channels[n].values) for n in names if n in channels]

    for title, unit, names in (
        ("Position against set-point", "m", ("x", "x_ref", "y", "y_ref", "z", "z_ref")),
        (
            "Attitude against set-point",
            "rad",
            ("roll", "roll_ref", "pitch", "pitch_ref", "yaw", "yaw_ref"),
        ),
    ):
        if any(n in channels for n in names):
            page.figure(fig.flight_series(title, unit, pairs(names)))
    if "u_thrust" in channels:
        page.figure(
            fig.flight_series(
                "Thrust command on its range", "u_thrust", pairs(("u_thrust",)), (0.0, 1.0)
            )
        )
    torques = pairs(("u_roll", "u_pitch", "u_yaw"))
    if torques:
        page.figure(fig.flight_series("Torque commands", "normalised", torques))
        page.figure(fig.spectrum(torques))


def _replay_section(page: _Page, replay: Mapping[str, Any]) -> None:
    page.section("Replay")
    page.add(
        f"<p>{_e(replay['log']['path'])}: vehicle {_e(replay.get('vehicle'))} "
        f"({_e(replay.get('vehicle_source'))}), simulated flight {_e(replay.get('status'))}</p>"
    )

    def cm(metrics: Mapping[str, Any] | None, key: str) -> object:
        value = None if metrics is None else metrics.get(key)
        return None if value is None else 100.0 * float(value)

    rows = [
        [
            "measured",
            cm(replay["measured"], "rmse_plane"),
            cm(replay["measured"], "ce_avg"),
            cm(replay["measured"], "ce_max"),
        ],
        [
            "simulated",
            cm(replay.get("simulated"), "rmse_plane"),
            cm(replay.get("simulated"), "ce_avg"),
            cm(replay.get("simulated"), "ce_max"),
        ],
    ]
    for what in replay.get("what_ifs") or []:
        m = what.get("metrics")
        rows.append(
            [
                f"what-if: {what.get('label')} ({what.get('status')})",
                cm(m, "rmse_plane"),
                cm(m, "ce_avg"),
                cm(m, "ce_max"),
            ]
        )
    page.add(_table(["flight", "RMSE [cm]", "CE_avg [cm]", "CE_max [cm]"], rows))
    d = replay.get("discrepancy")
    if isinstance(d, dict):
        page.add(
            _table(
                ["simulation against flight", "x [cm]", "y [cm]", "z [cm]"],
                [["RMSE", cm(d, "x"), cm(d, "y"), cm(d, "z")]],
            )
        )
    for note in replay.get("notes") or []:
        page.add(f'<p class="note">note: {_e(note)}</p>')
    series = replay.get("series")
    if isinstance(series, dict) and series.get("t"):
        page.figure(fig.replay_paths(series, replay.get("plane_axes") or (0, 1)))
        page.figure(fig.replay_errors(series))


def report_html(
    workspace: Workspace | str | Path | None = None,
    out: str | Path = "report.html",
    *,
    steps: Steps | None = None,
) -> HtmlReport:
    """Write the report of ``workspace``'s results to ``out`` (module docstring).

    Raises :class:`MissingResultError` for an empty workspace, :class:`SpecError` without
    plotly.js or for an output that cannot be written (checked before any work).
    ``steps`` hears of each log read again and each loop drawn.
    """
    target = Path(out)
    check_output(target, "report")
    results = load_sources(workspace)
    plotly_js = _plotly_js()
    page = _Page()
    found_notes: list[str] = []
    logs = {path: inspect_again(path, found_notes, steps) for path in results.logs}
    for note in found_notes:
        page.note(note)
    _log_summary(page, logs)
    for loop, ident in counted(steps, "drawing the loops", list(results.identifications.items())):
        log = ident.get("log", {}).get("path") if isinstance(ident.get("log"), dict) else None
        _loop_section(page, loop, ident, results.tunings.get(loop), logs.get(str(log)))
    flight_log = results.flight_log
    if flight_log is not None and logs.get(flight_log) is not None:
        _flight_section(page, logs[flight_log])
    if results.replay is not None:
        _replay_section(page, results.replay)
    text = page.render(f"dnnmrft report: {results.root}", plotly_js)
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
    )
