"""Gains read back from a ``dnnmrft.tuning/1`` file (what ``tune`` writes).

A lateral tuning file holds the gains of its loop and, under ``inner``, those of the
inner loop beneath; either can be asked for by loop name.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from dnnmrft_cli.errors import SpecError
from dnnmrft_cli.json_files import read_json_object
from dnnmrft_cli.loops import find_loop
from dnnmrft_cli.plant.controller import PidGains
from dnnmrft_cli.tuning.results import Tuning

__all__ = ["gains_in", "pid_gains", "read_tuning_file"]


def read_tuning_file(path: str | Path) -> dict[str, Any]:
    """The ``dnnmrft.tuning/1`` object in ``path`` (its loop checked), else SpecError."""
    p = Path(path)
    data = read_json_object(p, "gains file")
    if data.get("schema") != Tuning.SCHEMA:
        msg = f"gains file {p} is not a tuning result (schema {Tuning.SCHEMA})"
        raise SpecError(msg)
    loop = data.get("loop")
    if not isinstance(loop, str) or find_loop(loop) is None:
        msg = f"gains file {p}: unknown loop {loop!r}"
        raise SpecError(msg)
    return data


def pid_gains(obj: Mapping[str, Any], where: str) -> PidGains:
    """The ``gains`` object of a tuning object (or of its ``inner``) as checked gains."""
    gains = obj.get("gains")
    if not isinstance(gains, Mapping) or "kp" not in gains:
        msg = f"{where}: no usable gains (a 'gains' object with kp, ki, kd)"
        raise SpecError(msg)
    values = {k: gains.get(k, 0.0) for k in ("kp", "ki", "kd")}
    for name, value in values.items():
        if isinstance(value, bool) or not isinstance(value, int | float):
            msg = f"{where}: gain {name} must be a number, not {value!r}"
            raise SpecError(msg)
    try:
        return PidGains(float(values["kp"]), float(values["ki"]), float(values["kd"]))
    except SpecError as err:
        msg = f"{where}: {err}"
        raise type(err)(msg) from err


def gains_in(data: Mapping[str, Any], loop: str, where: str) -> PidGains:
    """The gains of ``loop`` in a tuning object: its own, or its ``inner`` loop's."""
    if data.get("loop") == loop:
        return pid_gains(data, where)
    inner = data.get("inner")
    if isinstance(inner, Mapping) and inner.get("loop") == loop:
        return pid_gains(inner, f"{where} (inner {loop})")
    msg = f"{where} holds no gains of the {loop} loop (it is a tuning of {data.get('loop')})"
    raise SpecError(msg)
