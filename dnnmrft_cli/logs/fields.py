"""Reading a dotted field path out of any decoded message, and the value transforms."""

from __future__ import annotations

import math
import operator
import re
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dnnmrft_cli.logs.base import LogError, LogReader, Source
from dnnmrft_cli.loops import MARKER_CODES, find_loop

__all__ = [
    "apply_transform",
    "compile_getter",
    "get_field",
    "loop_code",
    "read_plan",
    "source_value",
    "stream_source_series",
    "transform_columns",
]

_PART = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)?((?:\[\d+\])*)$")
TRANSFORMS = ("quaternion_roll", "quaternion_pitch", "quaternion_yaw", "loop_name")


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
    """Code of a loop name in the ``mrft`` marker (0: none or unknown; see ``loops``)."""
    if isinstance(value, bytes):
        value = value.decode("utf-8", "replace")
    if isinstance(value, int | float) and not isinstance(value, bool):
        code = int(value) if math.isfinite(value) else 0
        return code if 0 <= code <= len(MARKER_CODES) else 0
    loop = find_loop(str(value))
    return 0 if loop is None else loop.marker_code


def source_value(message: Any, source: Source) -> float:
    """``apply_transform(get_field(message, source.field), source)``."""
    return apply_transform(get_field(message, source.field), source)


_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
_QUATERNION = ("w", "x", "y", "z")


def read_plan(sources: Sequence[Source], sample: Any) -> tuple[list[str], list[list[int]]]:
    """The field paths to read from each message, and which of them each source uses.

    A quaternion transform of an object or mapping with ``w, x, y, z`` reads the four
    components (``pose.orientation.w``, ...), so that the values read are numbers;
    anything else reads ``source.field``. Paths are shared between sources (three Euler
    angles read one quaternion). ``sample`` is a message of the topic (:class:`LogError`
    when it lacks a field, as :func:`get_field`).
    """
    paths: list[str] = []
    columns: list[list[int]] = []
    for source in sources:
        wanted = [source.field]
        if source.transform in {"quaternion_roll", "quaternion_pitch", "quaternion_yaw"}:
            value = get_field(sample, source.field)
            listed = isinstance(value, Sequence) or hasattr(value, "__len__")
            if isinstance(value, Mapping) or not listed:
                prefix = f"{source.field}." if source.field else ""
                wanted = [prefix + part for part in _QUATERNION]
        for path in wanted:
            if path not in paths:
                paths.append(path)
        columns.append([paths.index(path) for path in wanted])
    return paths, columns


def _path_steps(path: str, sample: Any) -> list[Callable[[Any], Any]]:
    """``path`` as a chain of attribute/key lookups and ``[i]`` indices (``sample``'s kind)."""
    steps: list[Callable[[Any], Any]] = []
    value = sample
    for part in path.split("."):
        match = _PART.match(part)
        if match is None:
            msg = f"bad field path '{path}'"
            raise LogError(msg)
        name, indices = match.group(1), match.group(2)
        if name:
            mapping = isinstance(value, Mapping)
            steps.append(operator.itemgetter(name) if mapping else operator.attrgetter(name))
            value = _member(value, name, path)
        for index in re.findall(r"\[(\d+)\]", indices):
            steps.append(operator.itemgetter(int(index)))
            value = get_field(value, f"[{index}]")
    return steps


def _chain(steps: list[Callable[[Any], Any]]) -> Callable[[Any], Any]:
    if len(steps) == 1:
        return steps[0]

    def get(message: Any) -> Any:
        for step in steps:
            message = step(message)
        return message

    return get


def compile_getter(paths: Sequence[str], sample: Any) -> Callable[[Any], Any]:
    """A fast reader of ``paths`` for messages shaped like ``sample``.

    Returns the value for one path, a tuple of values for several (as
    :func:`operator.attrgetter`). Plain dotted paths of objects become one
    :func:`operator.attrgetter` (C speed); mappings and ``[i]`` indices become chains of
    :func:`operator.itemgetter`/``attrgetter``, decided by ``sample`` (a message of the
    topic; :class:`LogError` when it lacks a field). Where :func:`get_field` would raise
    :class:`LogError` on a later message, the getter raises ``AttributeError``,
    ``KeyError``, ``IndexError`` or ``TypeError`` instead: callers then ask
    :func:`get_field` for that message.
    """
    if not paths:
        msg = "a profile source needs at least one field path to read"
        raise LogError(msg)
    plain = all(path and all(_NAME.match(part) for part in path.split(".")) for path in paths)
    if plain and not isinstance(sample, Mapping):
        return operator.attrgetter(*paths)
    chains = [_chain(_path_steps(path, sample)) if path else (lambda m: m) for path in paths]
    if len(chains) == 1:
        return chains[0]
    return lambda message: tuple([chain(message) for chain in chains])


def transform_columns(columns: Sequence[Sequence[Any]], source: Source) -> NDArray[np.float64]:
    """:func:`apply_transform` over many messages at once, vectorised.

    ``columns`` are what :func:`read_plan` assigned to ``source`` (float arrays or
    sequences of field values): one column, or four (``w, x, y, z``) for a quaternion
    read by components. Raises ``TypeError`` or ``ValueError`` for a value that is not
    a number.
    """
    if source.transform is None:
        numbers = np.asarray(columns[0], dtype=float)
        if numbers.shape != (len(columns[0]),):
            msg = "a field value is not one number"
            raise TypeError(msg)  # e.g. arrays: one at a time by apply_transform
    elif source.transform == "loop_name":
        return np.array([float(loop_code(v)) for v in columns[0]], dtype=float)
    elif source.transform in TRANSFORMS:
        if len(columns) == 4:
            w, x, y, z = (np.asarray(c, dtype=float) for c in columns)
        else:
            q = np.array([_quaternion(v, source.order) for v in columns[0]], dtype=float)
            w, x, y, z = q.reshape(len(columns[0]), 4).T
        with np.errstate(over="ignore", invalid="ignore"):  # a corrupt quaternion: NaN/inf
            if source.transform == "quaternion_roll":
                numbers = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
            elif source.transform == "quaternion_pitch":
                numbers = np.arcsin(np.clip(2 * (w * y - z * x), -1.0, 1.0))
            else:
                numbers = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    else:
        msg = f"unknown transform '{source.transform}'; expected one of {', '.join(TRANSFORMS)}"
        raise LogError(msg)
    if source.scale != 1.0 or source.offset != 0.0:
        numbers = numbers * source.scale + source.offset
    return numbers


def stream_source_series(
    reader: LogReader, source: Source
) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    """One source of ``reader`` read message by message (the fallback of array fast paths)."""
    times: list[int] = []
    values: list[float] = []
    for _, t_ns, row in reader.messages({source.topic}):
        try:
            values.append(source_value(row, source))
        except (TypeError, ValueError) as err:
            raw = get_field(row, source.field)
            msg = f"{source.path}: value {raw!r} is not a number"
            raise LogError(msg) from err
        times.append(t_ns)
    return np.asarray(times, dtype=np.int64), np.asarray(values, dtype=np.float64)
