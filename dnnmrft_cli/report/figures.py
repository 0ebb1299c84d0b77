"""The report's figures, as plotly figure objects (plain dicts: ``{"data", "layout"}``).

Each function takes records of :mod:`.view` (built by the application layer, which
computes what they hold) and returns one figure; nothing here computes a response, a
spectrum or an error. Long series are decimated for display to :data:`MAX_POINTS`
points per trace (the metrics in the results use every sample); values that are not
finite are left out (a gap in a trace, no marker for an infinite margin).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dnnmrft_cli.report.view import (
    CycleView,
    GainsView,
    OpenLoopView,
    ReplaySeriesView,
    Trace,
    TradeoffView,
)

__all__ = [
    "MAX_POINTS",
    "bode",
    "flight_series",
    "limit_cycle",
    "nyquist",
    "replay_errors",
    "replay_paths",
    "spectrum",
    "tradeoff",
]

Array = NDArray[np.float64]
Figure = dict[str, Any]
#: Most points of one trace.
MAX_POINTS = 4000
_AXES = "xyz"


def _thin(*arrays: Array) -> list[list[float | None]]:
    """The arrays decimated to :data:`MAX_POINTS`, as JSON-ready lists (NaN: gap)."""
    n = len(arrays[0])
    every = max(1, math.ceil(n / MAX_POINTS))
    out = []
    for a in arrays:
        kept = np.asarray(a, dtype=float)[::every]
        out.append([None if not math.isfinite(v) else round(float(v), 6) for v in kept])
    return out


def _line(x: Array, y: Array, name: str, **style: Any) -> dict[str, Any]:  # noqa: ANN401
    tx, ty = _thin(x, y)
    return {"type": "scatter", "mode": "lines", "x": tx, "y": ty, "name": name, **style}


def _layout(title: str, x: str, y: str, **more: Any) -> dict[str, Any]:  # noqa: ANN401
    return {
        "title": {"text": title},
        "xaxis": {"title": {"text": x}},
        "yaxis": {"title": {"text": y}},
        "margin": {"l": 60, "r": 20, "t": 50, "b": 90},
        # Below the x axis's title, not over it.
        "legend": {"orientation": "h", "y": -0.22, "yanchor": "top"},
        **more,
    }


def _finite(*values: float) -> bool:
    return all(math.isfinite(v) for v in values)


def bode(loop: str, m: GainsView, response: OpenLoopView) -> Figure:
    """Magnitude and phase of the open loop ``C G``, the margins marked.

    With a model set, the band of the models the test cannot reject (95 %) is shaded
    behind each curve.
    """
    w = response.w
    data = [
        *_band(w, response.band_db, "x", "y"),
        *_band(w, response.band_phase_deg, "x2", "y2"),
        _line(w, response.magnitude_db, "|L| [dB]", xaxis="x", yaxis="y"),
        _line(w, response.phase_deg, "phase [deg]", xaxis="x2", yaxis="y2"),
    ]
    shapes, notes = [], []
    wc, w180 = m.gain_crossover_rad_s, m.phase_crossover_rad_s
    if _finite(wc, m.phase_margin_deg):
        notes.append(f"PM {m.phase_margin_deg:.1f} deg at {wc:.3g} rad/s")
        shapes.append(
            {
                "type": "line",
                "xref": "x2",
                "yref": "y2",
                "x0": wc,
                "x1": wc,
                "y0": -180.0,
                "y1": -180.0 + m.phase_margin_deg,
                "line": {"color": "crimson", "width": 3},
            }
        )
    if _finite(w180, m.gain_margin_db):
        gm_db = m.gain_margin_db
        notes.append(f"GM {m.gain_margin:.3g} ({gm_db:.1f} dB) at {w180:.3g} rad/s")
        shapes.append(
            {
                "type": "line",
                "xref": "x",
                "yref": "y",
                "x0": w180,
                "x1": w180,
                "y0": -gm_db,
                "y1": 0.0,
                "line": {"color": "crimson", "width": 3},
            }
        )
    layout = _layout(f"Bode of the {loop} loop: " + "; ".join(notes), "", "|L| [dB]")
    layout.update(
        {
            "xaxis": {
                "type": "log",
                "anchor": "y",
                "domain": [0, 1],
                "matches": "x2",
                "showticklabels": False,
            },
            "yaxis": {"title": {"text": "|L| [dB]"}, "domain": [0.55, 1.0]},
            "xaxis2": {"type": "log", "anchor": "y2", "title": {"text": "frequency [rad/s]"}},
            "yaxis2": {"title": {"text": "phase [deg]"}, "domain": [0.0, 0.45]},
            "shapes": [
                *shapes,
                {
                    "type": "line",
                    "xref": "paper",
                    "yref": "y",
                    "x0": 0,
                    "x1": 1,
                    "y0": 0,
                    "y1": 0,
                    "line": {"dash": "dot", "color": "gray"},
                },
                {
                    "type": "line",
                    "xref": "paper",
                    "yref": "y2",
                    "x0": 0,
                    "x1": 1,
                    "y0": -180,
                    "y1": -180,
                    "line": {"dash": "dot", "color": "gray"},
                },
            ],
        }
    )
    return {"data": data, "layout": layout}


def _band(
    w: Array, band: tuple[Array, Array] | None, xaxis: str, yaxis: str
) -> list[dict[str, Any]]:
    """A shaded band between two curves (nothing without one)."""
    if band is None:
        return []
    low, high = band
    edge = {"width": 0, "color": "rgba(70, 130, 180, 0.0)"}
    return [
        _line(w, low, "models the test allows (95 %)", xaxis=xaxis, yaxis=yaxis, line=edge,
              showlegend=False, hoverinfo="skip"),
        _line(w, high, "models the test allows (95 %)", xaxis=xaxis, yaxis=yaxis, line=edge,
              fill="tonexty", fillcolor="rgba(70, 130, 180, 0.25)",
              showlegend=yaxis == "y", hoverinfo="skip"),
    ]  # fmt: skip


#: The unit circle of the Nyquist plot (a drawing constant).
_CIRCLE = np.linspace(0, 2 * np.pi, 200)


def nyquist(loop: str, m: GainsView, response: OpenLoopView) -> Figure:
    """The open loop's Nyquist curve near -1, with the unit circle and the margins."""
    curve = response.nyquist
    shade = {"color": "rgba(70, 130, 180, 0.35)", "width": 1}
    data = [
        *(
            _line(t.x, t.y, "models the test allows (95 %)", line=shade, showlegend=i == 0)
            for i, t in enumerate(response.band_nyquist)
        ),
        _line(curve.x, curve.y, curve.name),
        _line(
            np.cos(_CIRCLE), np.sin(_CIRCLE), "unit circle", line={"dash": "dot", "color": "gray"}
        ),
        {
            "type": "scatter",
            "mode": "markers",
            "x": [-1.0],
            "y": [0.0],
            "name": "-1",
            "marker": {"symbol": "x", "size": 12, "color": "crimson"},
        },
    ]
    if _finite(m.gain_margin) and m.gain_margin > 0:
        data.append(
            {
                "type": "scatter",
                "mode": "markers",
                "x": [-1.0 / m.gain_margin],
                "y": [0.0],
                "name": f"-1/GM (GM {m.gain_margin:.3g})",
                "marker": {"size": 9},
            }
        )
    layout = _layout(f"Nyquist of the {loop} loop", "Re L", "Im L")
    layout["xaxis"].update({"range": [-3, 1.5]})
    layout["yaxis"].update({"range": [-2.5, 2.5], "scaleanchor": "x"})
    return {"data": data, "layout": layout}


def limit_cycle(loop: str, cycle: CycleView) -> Figure:
    """The measured MRFT output and command, and the identified model's steady cycle."""
    data = [
        _line(cycle.t, cycle.output, f"{loop} measured"),
        _line(cycle.t, cycle.command, "command", yaxis="y2", line={"color": "gray", "width": 1}),
    ]
    if cycle.model is not None:
        data.append(_line(cycle.model.x, cycle.model.y, cycle.model.name, line={"dash": "dash"}))
    layout = _layout(f"MRFT limit cycle of the {loop} loop", "time [s]", "output")
    layout["yaxis2"] = {"overlaying": "y", "side": "right", "title": {"text": "command"}}
    layout["margin"]["r"] = 70
    return {"data": data, "layout": layout}


def replay_paths(series: ReplaySeriesView, plane: Sequence[int]) -> Figure:
    """Reference, flight and simulation in the replay's plane."""
    a, b = int(plane[0]), int(plane[1])
    data = [
        _line(p[:, a], p[:, b], name)
        for p, name in (
            (series.reference, "reference"),
            (series.measured, "flight"),
            (series.simulated, "simulation"),
        )
    ]
    layout = _layout("Replay: paths", f"{_AXES[a]} [m]", f"{_AXES[b]} [m]")
    layout["yaxis"]["scaleanchor"] = "x"
    return {"data": data, "layout": layout}


def replay_errors(series: ReplaySeriesView) -> Figure:
    """Position error of the flight and of the simulation against the reference."""
    data = [
        _line(series.t, series.flight_error_cm, "flight |error|"),
        _line(series.t, series.replay_error_cm, "simulation |error|"),
    ]
    return {"data": data, "layout": _layout("Replay: position error", "time [s]", "error [cm]")}


def flight_series(
    title: str,
    unit: str,
    traces: Sequence[Trace],
    limits: tuple[float, float] | None = None,
) -> Figure:
    """Channels over time, with a saturation range if given."""
    data = [_line(c.x, c.y, c.name) for c in traces]
    layout = _layout(title, "time [s]", unit)
    if limits is not None:
        layout["shapes"] = [
            {
                "type": "line",
                "xref": "paper",
                "yref": "y",
                "x0": 0,
                "x1": 1,
                "y0": v,
                "y1": v,
                "line": {"dash": "dot", "color": "crimson"},
            }
            for v in limits
        ]
    return {"data": data, "layout": layout}


def spectrum(traces: Sequence[Trace]) -> Figure:
    """Amplitude spectra of the commands (frequency [Hz] against amplitude)."""
    data = [_line(c.x, c.y, c.name) for c in traces]
    layout = _layout("Command spectrum", "frequency [Hz]", "amplitude")
    layout["xaxis"]["type"] = "log"
    layout["yaxis"]["type"] = "log"
    return {"data": data, "layout": layout}


def tradeoff(loop: str, curve: TradeoffView) -> Figure:
    """The performance-robustness trade-off (seed Fig. PerfGM) with the chosen tuning.

    ISE increase, and the predicted figure-eight RMSE increase where the tuning holds it,
    against the gain margin reached; the tuning's own point marked on both.
    """
    gm = curve.gain_margin
    data = [_line(gm, curve.ise_increase_pct, "ISE increase", mode="lines+markers")]
    chosen = [("ISE increase", curve.chosen_ise_increase_pct)]
    if curve.rmse_increase_pct is not None:
        data.append(_line(gm, curve.rmse_increase_pct, f"RMSE increase ({curve.trajectory})",
                          mode="lines+markers"))  # fmt: skip
        chosen.append(("RMSE increase", curve.chosen_rmse_increase_pct))
    for name, value in chosen:
        if _finite(curve.chosen_gain_margin, value):
            data.append({
                "type": "scatter", "mode": "markers", "x": [curve.chosen_gain_margin],
                "y": [value], "name": f"this tuning ({name})",
                "marker": {"size": 12, "symbol": "star", "color": "crimson"},
            })  # fmt: skip
    title = f"Robustness trade-off of the {loop} loop (the seed's Fig. PerfGM)"
    return {"data": data, "layout": _layout(title, "gain margin [-]", "increase [%]")}
