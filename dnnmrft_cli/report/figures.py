"""The report's figures, as plotly figure objects (plain dicts: ``{"data", "layout"}``).

Each function takes stored results (the workspace's JSON objects, the log's channels)
and returns one figure; nothing here identifies, tunes or flies. Long series are
decimated for display to :data:`MAX_POINTS` points per trace (the metrics in the
results use every sample).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dnnmrft_cli.plant.cascade import LateralCascade
from dnnmrft_cli.plant.controller import PidGains
from dnnmrft_cli.plant.models import InnerProcess, LateralProcess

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


def _gains(data: Mapping[str, Any]) -> PidGains:
    g = data["gains"]
    return PidGains(float(g["kp"]), float(g.get("ki", 0.0)), float(g["kd"]))


def loop_process(tuning: Mapping[str, Any]) -> InnerProcess | LateralCascade:
    """The process a tuned loop's controller acts on (a cascade for x and y)."""
    process = tuning["process"]
    if process.get("kind") == "lateral":
        inner = tuning["inner"]
        return LateralCascade(
            InnerProcess.from_dict(inner["process"]),
            _gains(inner),
            LateralProcess.from_dict(process),
        )
    return InnerProcess.from_dict(process)


def _open_loop(tuning: Mapping[str, Any]) -> tuple[Array, NDArray[np.complex128]]:
    margins = tuning["margins"]
    marks = [margins.get("gain_crossover_rad_s"), margins.get("phase_crossover_rad_s")]
    known = [float(m) for m in marks if isinstance(m, int | float) and m > 0]
    centre = known[0] if known else 10.0
    w = np.logspace(math.log10(centre) - 2.5, math.log10(centre) + 2.0, 900)
    response = _gains(tuning).frequency_response(w) * loop_process(tuning).frequency_response(w)
    return w, np.asarray(response)


def bode(tuning: Mapping[str, Any]) -> Figure:
    """Magnitude and phase of the open loop ``C G``, the margins marked."""
    w, L = _open_loop(tuning)
    magnitude = 20 * np.log10(np.abs(L))
    phase = np.degrees(np.unwrap(np.angle(L)))
    phase -= 360.0 * round(float(phase[0] + 90.0) / 360.0)  # start near -90 deg (one integrator)
    m = tuning["margins"]
    data = [
        _line(w, magnitude, "|L| [dB]", xaxis="x", yaxis="y"),
        _line(w, phase, "phase [deg]", xaxis="x2", yaxis="y2"),
    ]
    shapes, notes = [], []
    wc, w180 = m.get("gain_crossover_rad_s"), m.get("phase_crossover_rad_s")
    if isinstance(wc, int | float):
        notes.append(f"PM {m['phase_margin_deg']:.1f} deg at {wc:.3g} rad/s")
        shapes.append(
            {
                "type": "line",
                "xref": "x2",
                "yref": "y2",
                "x0": wc,
                "x1": wc,
                "y0": -180.0,
                "y1": -180.0 + m["phase_margin_deg"],
                "line": {"color": "crimson", "width": 3},
            }
        )
    if isinstance(w180, int | float) and isinstance(m.get("gain_margin"), int | float):
        gm_db = 20 * math.log10(m["gain_margin"])
        notes.append(f"GM {m['gain_margin']:.3g} ({gm_db:.1f} dB) at {w180:.3g} rad/s")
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
    layout = _layout(f"Bode of the {tuning['loop']} loop: " + "; ".join(notes), "", "|L| [dB]")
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


def nyquist(tuning: Mapping[str, Any]) -> Figure:
    """The open loop's Nyquist curve near -1, with the unit circle and the margins."""
    _, L = _open_loop(tuning)
    near = np.abs(L) < 6.0
    theta = np.linspace(0, 2 * np.pi, 200)
    m = tuning["margins"]
    data = [
        _line(L.real[near], L.imag[near], "L(jw)"),
        _line(np.cos(theta), np.sin(theta), "unit circle", line={"dash": "dot", "color": "gray"}),
        {
            "type": "scatter",
            "mode": "markers",
            "x": [-1.0],
            "y": [0.0],
            "name": "-1",
            "marker": {"symbol": "x", "size": 12, "color": "crimson"},
        },
    ]
    if isinstance(m.get("gain_margin"), int | float) and m["gain_margin"] > 0:
        data.append(
            {
                "type": "scatter",
                "mode": "markers",
                "x": [-1.0 / m["gain_margin"]],
                "y": [0.0],
                "name": f"-1/GM (GM {m['gain_margin']:.3g})",
                "marker": {"size": 9},
            }
        )
    layout = _layout(f"Nyquist of the {tuning['loop']} loop", "Re L", "Im L")
    layout["xaxis"].update({"range": [-3, 1.5]})
    layout["yaxis"].update({"range": [-2.5, 2.5], "scaleanchor": "x"})
    return {"data": data, "layout": layout}


def limit_cycle(
    loop: str, t: Array, y: Array, u: Array, model: tuple[Array, Array] | None
) -> Figure:
    """The measured MRFT output and command, and the identified model's steady cycle."""
    data = [
        _line(t, y, f"{loop} measured"),
        _line(t, u, "command", yaxis="y2", line={"color": "gray", "width": 1}),
    ]
    if model is not None:
        data.append(_line(model[0], model[1], "identified model", line={"dash": "dash"}))
    layout = _layout(f"MRFT limit cycle of the {loop} loop", "time [s]", "output")
    layout["yaxis2"] = {"overlaying": "y", "side": "right", "title": {"text": "command"}}
    layout["margin"]["r"] = 70
    return {"data": data, "layout": layout}


def replay_paths(series: Mapping[str, Any], plane: Sequence[int]) -> Figure:
    """Reference, flight and simulation in the replay's plane."""
    a, b = int(plane[0]), int(plane[1])
    data = []
    for key, name in (
        ("reference", "reference"),
        ("measured", "flight"),
        ("simulated", "simulation"),
    ):
        p = np.asarray(series[key], dtype=float)
        data.append(_line(p[:, a], p[:, b], name))
    layout = _layout("Replay: paths", f"{_AXES[a]} [m]", f"{_AXES[b]} [m]")
    layout["yaxis"]["scaleanchor"] = "x"
    return {"data": data, "layout": layout}


def replay_errors(series: Mapping[str, Any]) -> Figure:
    """Position error of the flight and of the simulation against the reference."""
    t = np.asarray(series["t"], dtype=float)
    ref = np.asarray(series["reference"], dtype=float)
    data = []
    for key, name in (("measured", "flight"), ("simulated", "simulation")):
        e = np.linalg.norm(np.asarray(series[key], dtype=float) - ref, axis=1)
        data.append(_line(t, 100 * e, f"{name} |error|"))
    return {"data": data, "layout": _layout("Replay: position error", "time [s]", "error [cm]")}


def flight_series(
    title: str,
    unit: str,
    pairs: Sequence[tuple[str, Array, Array]],
    limits: tuple[float, float] | None = None,
) -> Figure:
    """Channels over time (``(name, t, values)``), with a saturation range if given."""
    data = [_line(t, v, name) for name, t, v in pairs]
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


def spectrum(pairs: Sequence[tuple[str, Array, Array]]) -> Figure:
    """Amplitude spectra of commands (``(name, t, values)``), each on its mean rate."""
    data = []
    for name, t, v in pairs:
        if t.size < 16:
            continue
        dt = float(np.median(np.diff(t)))
        x = np.asarray(v, dtype=float) - float(np.mean(v))
        amplitude = np.asarray(
            2.0 * np.abs(np.fft.rfft(x * np.hanning(x.size))) / max(x.size, 1), dtype=float
        )
        f = np.asarray(np.fft.rfftfreq(x.size, dt), dtype=float)
        data.append(_line(f[1:], amplitude[1:], name))
    layout = _layout("Command spectrum", "frequency [Hz]", "amplitude")
    layout["xaxis"]["type"] = "log"
    layout["yaxis"]["type"] = "log"
    return {"data": data, "layout": layout}


def tradeoff(loop: str, tuning: Mapping[str, Any]) -> Figure:
    """The performance-robustness trade-off (seed Fig. PerfGM) with the chosen tuning.

    ISE increase, and the predicted figure-eight RMSE increase where the tuning holds it,
    against the gain margin reached; the tuning's own point marked on both.
    """
    curve = tuning["tradeoff"]
    gm = np.asarray(curve["gain_margin"], dtype=float)

    def values(key: str, source: Mapping[str, Any]) -> Array:
        return np.asarray([np.nan if v is None else v for v in source[key]], dtype=float)

    data = [_line(gm, values("ise_increase_pct", curve), "ISE increase", mode="lines+markers")]
    chosen_gm = tuning.get("margins", {}).get("gain_margin")
    chosen = [("ISE increase", tuning.get("cost", {}).get("ise_increase_pct"))]
    tracking = curve.get("tracking")
    if isinstance(tracking, Mapping):
        data.append(_line(gm, values("rmse_increase_pct", tracking),
                          f"RMSE increase ({tracking.get('trajectory')})",
                          mode="lines+markers"))  # fmt: skip
        chosen.append(("RMSE increase", tracking.get("chosen_rmse_increase_pct")))
    for name, value in chosen:
        if chosen_gm is not None and value is not None:
            data.append({
                "type": "scatter", "mode": "markers", "x": [chosen_gm], "y": [value],
                "name": f"this tuning ({name})",
                "marker": {"size": 12, "symbol": "star", "color": "crimson"},
            })  # fmt: skip
    title = f"Robustness trade-off of the {loop} loop (the seed's Fig. PerfGM)"
    return {"data": data, "layout": _layout(title, "gain margin [-]", "increase [%]")}
