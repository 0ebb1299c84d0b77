"""Reading the package's own JSON files (workspace results, gains files, model files) defensively.

A file may be missing, a folder or a pipe, huge, binary, truncated, or nested thousands
of levels deep; each case becomes one error of the caller's kind that names the file and
says what is wrong. :func:`read_bounded` is the one bounded read of a file (the model
files' bytes too), :func:`json_object` the one parse of a JSON object (a safetensors
header too), :func:`read_json_object` both.
"""

from __future__ import annotations

import json
import os
import stat
from pathlib import Path
from typing import Any

from dnnmrft_cli.errors import DnnMrftError, SpecError

__all__ = [
    "MAX_INTEGER_DIGITS",
    "MAX_JSON_BYTES",
    "json_object",
    "read_bounded",
    "read_json_object",
]

#: Largest result file read (a tuning with a trade-off curve is a few kB).
MAX_JSON_BYTES = 16 * 1024 * 1024
#: Most digits of an integer read (Python's own default limit on converting a string, which
#: ``PYTHONINTMAXSTRDIGITS=0`` lifts; the package's files hold counts and seeds).
MAX_INTEGER_DIGITS = 4300


def read_bounded(
    path: Path, what: str, error: type[DnnMrftError] = SpecError, limit: int = MAX_JSON_BYTES
) -> bytes:
    """The bytes of the regular file ``path`` (a ``what``), at most ``limit`` of them.

    A larger file is refused from its size, before anything is read (and a file that
    grows past ``limit`` while being read, after ``limit + 1`` bytes). Anything that is
    not a regular file (a folder, a pipe, a device) is refused without being read: its
    ``os.stat`` is checked first, and the file is opened without waiting (``O_NONBLOCK``:
    a pipe put in its place between the check and the open gives no writer to wait for)
    and checked again on the open descriptor.
    """
    try:
        try:
            status = path.stat()
        except FileNotFoundError:
            msg = f"{what} {path} does not exist"
            raise error(msg) from None
        if not stat.S_ISREG(status.st_mode):
            msg = f"{what} {path} is not a regular file"
            raise error(msg)
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
        with os.fdopen(fd, "rb") as handle:
            opened = os.fstat(handle.fileno())
            if not stat.S_ISREG(opened.st_mode):
                msg = f"{what} {path} is not a regular file"
                raise error(msg)
            if opened.st_size > limit:
                msg = f"{what} {path} is {opened.st_size} bytes, more than the {limit} read"
                raise error(msg)
            data = handle.read(limit + 1)
    except OSError as err:
        msg = f"cannot read {what} {path}: {err.strerror or err}"
        raise error(msg) from err
    if len(data) > limit:
        msg = f"{what} {path} grew past {limit} bytes while it was read"
        raise error(msg)
    return data


def _unique_keys(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in pairs:
        if key in out:
            msg = f"duplicate key {key!r}"
            raise ValueError(msg)
        out[key] = value
    return out


def _no_constant(token: str) -> object:
    msg = f"{token} is not JSON"
    raise ValueError(msg)


class _TooLongError(ValueError):
    """An integer with more digits than are read."""


def _bounded_int(text: str) -> int:
    digits = len(text.lstrip("-"))
    if digits > MAX_INTEGER_DIGITS:
        msg = f"holds an integer of {digits} digits, more than the {MAX_INTEGER_DIGITS} read"
        raise _TooLongError(msg)
    return int(text)


def json_object(
    text: str | bytes, name: str, error: type[DnnMrftError] = SpecError, *, strict: bool = False
) -> dict[str, Any]:
    """The JSON object in ``text`` (UTF-8 if bytes); ``error`` starting with ``name`` otherwise.

    ``name`` says what is read (``gains file g.json``). ``strict`` also refuses what
    Python's reader lets through and the JSON standard does not: a repeated key, and the
    constants ``NaN``, ``Infinity``, ``-Infinity``. An integer of more than
    :data:`MAX_INTEGER_DIGITS` digits and nesting deeper than the interpreter's recursion
    limit are refused either way.
    """
    if isinstance(text, bytes):
        try:
            text = text.decode("utf-8")
        except UnicodeDecodeError as err:
            msg = f"{name} is not UTF-8 text"
            raise error(msg) from err
    hooks: dict[str, Any] = (
        {"object_pairs_hook": _unique_keys, "parse_constant": _no_constant} if strict else {}
    )
    try:
        data = json.loads(text, parse_int=_bounded_int, **hooks)
    except json.JSONDecodeError as err:
        msg = f"{name} is not valid JSON ({err.msg} at line {err.lineno})"
        raise error(msg) from err
    except _TooLongError as err:
        msg = f"{name} {err}"
        raise error(msg) from err
    except ValueError as err:  # a strict hook's
        msg = f"{name} is not valid JSON ({err})"
        raise error(msg) from err
    except RecursionError as err:
        msg = f"{name} is nested too deeply"
        raise error(msg) from err
    if not isinstance(data, dict):
        msg = f"{name} does not hold a JSON object"
        raise error(msg)
    return data


def read_json_object(
    path: Path,
    what: str,
    error: type[DnnMrftError] = SpecError,
    limit: int = MAX_JSON_BYTES,
    *,
    strict: bool = False,
) -> dict[str, Any]:
    """The JSON object in file ``path`` (a ``what``): :func:`read_bounded`, :func:`json_object`."""
    return json_object(
        read_bounded(path, what, error, limit), f"{what} {path}", error, strict=strict
    )
