"""What a report is built from: the workspace's stored results and the logs they name.

Shared by the HTML page (:mod:`~dnnmrft_cli.report.html`) and the rerun recording
(:mod:`~dnnmrft_cli.report.rrd`). Logs are re-read for display only; nothing here
identifies, tunes or flies, except :func:`model_cycle`, which simulates the identified
model's MRFT limit cycle (the stored parameters, the logged relay) to draw it over the
measured one.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dnnmrft_cli.errors import DnnMrftError, MissingResultError, SpecError, WorkspaceError
from dnnmrft_cli.json_files import read_json_object
from dnnmrft_cli.progress import Steps
from dnnmrft_cli.workspace import Workspace

__all__ = [
    "ReportSources",
    "check_output",
    "inspect_again",
    "load_sources",
    "model_cycle",
    "upward_crossing",
]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class ReportSources:
    """The workspace's results, as their stored JSON objects.

    ``identifications`` and ``tunings`` by loop; ``replay`` with its stored series, or
    ``None``; ``logs`` the paths of the logs they name, each once, in that order.
    """

    root: Path
    identifications: dict[str, dict[str, Any]]
    tunings: dict[str, dict[str, Any]]
    replay: dict[str, Any] | None

    @property
    def logs(self) -> list[str]:
        """The logs the results name: identifications' first, the replay's last."""
        paths = [
            str(d["log"]["path"])
            for d in self.identifications.values()
            if isinstance(d.get("log"), dict)
        ]
        if self.replay is not None:
            paths.append(str(self.replay["log"]["path"]))
        return list(dict.fromkeys(p for p in paths if p))

    @property
    def flight_log(self) -> str | None:
        """The log of the flight to show: the replay's, else the first one named."""
        if self.replay is not None:
            return str(self.replay["log"]["path"])
        return next(iter(self.logs), None)


def load_sources(workspace: Workspace | str | Path | None) -> ReportSources:
    """The results of ``workspace``; :class:`MissingResultError` when it holds none."""
    from dnnmrft_cli.tuning.gains_file import read_tuning_file
    from dnnmrft_cli.tuning.results import identified_loops

    space = workspace if isinstance(workspace, Workspace) else Workspace.resolve(workspace)
    loops, _ = identified_loops(space)
    identifications = {loop: space.read_identification(loop) for loop in loops}
    tunings = {}
    for path in space.tuning_files():
        data = read_tuning_file(path)
        tunings[str(data["loop"])] = data
    replay = None
    if space.replay_path.is_file():
        replay = read_json_object(space.replay_path, "replay file", WorkspaceError)
        if replay.get("schema") != "dnnmrft.replay/1":
            msg = f"{space.replay_path} is not a dnnmrft.replay/1 result"
            raise WorkspaceError(msg)
    if not (identifications or tunings or replay):
        msg = (
            f"the workspace {space.root}/ holds no results to report: run "
            "'dnnmrft identify LOG' first (then 'dnnmrft tune', 'dnnmrft replay LOG')"
        )
        raise MissingResultError(msg)
    return ReportSources(space.root, identifications, tunings, replay)


def check_output(target: Path, what: str) -> None:
    """:class:`SpecError` unless ``target`` can be written (checked before any work)."""
    parent = target.parent if str(target.parent) else Path()
    if target.is_dir() or not parent.is_dir():
        why = "it is a folder" if target.is_dir() else "no such folder"
        msg = f"cannot write the {what} to {target}: {why}"
        raise SpecError(msg)
    if not os.access(parent, os.W_OK | os.X_OK):
        msg = f"cannot write the {what} to {target}: the folder is not writable"
        raise SpecError(msg)


def inspect_again(
    path: str,
    notes: list[str],
    steps: Steps | None = None,
) -> Any:  # noqa: ANN401 - an Inspection or None
    """``path`` inspected again for display, or ``None`` with a note saying why not."""
    from dnnmrft_cli.mrft.inspection import inspect_log

    if not Path(path).exists():
        notes.append(f"the log {path} is no longer there: its summary and series are left out")
        return None
    try:
        return inspect_log(path, steps=steps)
    except DnnMrftError as err:
        notes.append(f"the log {path} could not be read again ({err})")
        return None


def upward_crossing(t: Array, y: Array, seg: Mapping[str, Any]) -> float:
    """Where the measured cycle crosses its set-point upwards, 3.5 periods before the end.

    The identified model's steady cycle is drawn from there, over the last steady cycles.
    """
    period = float(seg["period_s"])
    after = t >= float(seg["t_end"]) - 3.5 * period
    e = y - float(seg.get("setpoint", 0.0))
    if seg.get("output_inverted"):
        e = -e
    up = np.flatnonzero(after[:-1] & (e[:-1] < 0) & (e[1:] >= 0))
    return float(t[up[0]]) if up.size else float(seg["t_end"]) - 3 * period


def model_cycle(ident: Mapping[str, Any], t_align: float) -> tuple[Array, Array] | None:
    """The identified model's last three steady MRFT cycles, shifted to ``t_align``.

    Simulated with the stored parameters and the logged test's ``beta`` and ``h``;
    ``None`` where the identification holds no usable model.
    """
    from dnnmrft_cli.mrft.law import MrftParameters
    from dnnmrft_cli.mrft.simulator import simulate_mrft
    from dnnmrft_cli.plant.models import InnerProcess
    from dnnmrft_cli.report.figures import loop_process

    seg = ident["mrft"]
    process = ident["process"]
    try:
        if process.get("kind") == "lateral":
            tuning = ident["tuning"]
            plant: Any = loop_process({"process": process, "inner": tuning["inner"]})
        else:
            plant = InnerProcess.from_dict(process)
        period = float(seg["period_s"])
        response = simulate_mrft(
            plant,
            MrftParameters(beta=float(seg["beta"]), h=float(seg["h"])),
            dt=min(1e-3, period / 200),
            duration=12 * period,
        )
    except (KeyError, TypeError, ValueError, SpecError):
        return None
    t, y = np.asarray(response.t), np.asarray(response.y)
    last = t >= t[-1] - 3 * period
    t, y = t[last], y[last]
    up = np.flatnonzero((y[:-1] < 0) & (y[1:] >= 0))
    shift = t_align - (t[up[0]] if up.size else t[0])
    return t + shift, y + float(seg.get("setpoint", 0.0))
