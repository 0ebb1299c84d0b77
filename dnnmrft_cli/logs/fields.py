"""Reading a dotted field path out of any decoded message, and the value transforms."""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from typing import Any

from dnnmrft_cli.logs.base import LogError, Source
from dnnmrft_cli.logs.profiles import LOOP_CODES

__all__ = ["apply_transform", "get_field", "loop_code", "source_value"]

_PART = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)?((?:\[\d+\])*)$")
TRANSFORMS = ("quaternion_roll", "quaternion_pitch", "quaternion_yaw", "loop_name")
_LOOP_ALIASES = {"z": "altitude", "alt": "altitude", "thrust": "altitude"}


def get_field(message: Any, path: str) -> Any:
    """``message`` at ``path``: attributes or keys separated by dots, ``[i]`` indices.

    ``pose.position.x`` reads ``message.pose.position.x`` or ``message["pose"]["position"]
    ["x"]``; ``q[0]`` reads element 0 of ``q``. An empty path returns the message.
    """
    value = message
    if not path:
        return value
    for part in path.split("."):
        match = _PART.match(part)
        if match is None or not part:
            msg = f"bad field path '{path}'"
            raise LogError(msg)
        name, indices = match.group(1), match.group(2)
        if name:
            value = _member(value, name, path)
        for index in re.findall(r"\[(\d+)\]", indices):
            try:
                value = value[int(index)]
            except (IndexError, KeyError, TypeError) as err:
                msg = f"field '{path}': no element {index}"
                raise LogError(msg) from err
    return value


def _member(value: Any, name: str, path: str) -> Any:
    if isinstance(value, Mapping):
        if name in value:
            return value[name]
    elif hasattr(value, name):
        return getattr(value, name)
    msg = f"field '{path}': no '{name}' in the message"
    raise LogError(msg)


def _quaternion(value: Any, order: str) -> tuple[float, float, float, float]:
    """``(w, x, y, z)`` from an object with ``x, y, z, w`` or a 4-sequence."""
    if isinstance(value, Sequence | Mapping) or hasattr(value, "__len__"):
        if isinstance(value, Mapping):
            return (float(value["w"]), float(value["x"]), float(value["y"]), float(value["z"]))
        q = [float(v) for v in value]
        if len(q) != 4:
            msg = f"a quaternion needs 4 elements, got {len(q)}"
            raise LogError(msg)
        if order == "wxyz":
            return q[0], q[1], q[2], q[3]
        return q[3], q[0], q[1], q[2]
    return (float(value.w), float(value.x), float(value.y), float(value.z))


def apply_transform(value: Any, source: Source) -> float:
    """The channel value of one message's field (transform, then scale and offset)."""
    if source.transform is None:
        number = float(value)
    elif source.transform == "loop_name":
        return float(loop_code(value))
    elif source.transform in TRANSFORMS:
        w, x, y, z = _quaternion(value, source.order)
        if source.transform == "quaternion_roll":
            number = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
        elif source.transform == "quaternion_pitch":
            number = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
        else:
            number = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    else:
        msg = f"unknown transform '{source.transform}'; expected one of {', '.join(TRANSFORMS)}"
        raise LogError(msg)
    return number * source.scale + source.offset


def loop_code(value: Any) -> int:
    """Code of a loop name in the ``mrft`` marker (0: none or unknown; see LOOP_CODES)."""
    if isinstance(value, bytes):
        value = value.decode("utf-8", "replace")
    if isinstance(value, int | float) and not isinstance(value, bool):
        code = int(value) if math.isfinite(value) else 0
        return code if 0 <= code <= len(LOOP_CODES) else 0
    name = str(value).strip().lower()
    return LOOP_CODES.get(_LOOP_ALIASES.get(name, name), 0)


def source_value(message: Any, source: Source) -> float:
    """``apply_transform(get_field(message, source.field), source)``."""
    return apply_transform(get_field(message, source.field), source)
