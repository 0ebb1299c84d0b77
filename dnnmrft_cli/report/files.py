"""Where a report is written: the output checked before any work is done."""

from __future__ import annotations

import os
from pathlib import Path

from dnnmrft_cli.errors import SpecError
from dnnmrft_cli.staging import not_replaceable, path_problem

__all__ = ["check_output"]


def check_output(target: Path, what: str) -> None:
    """:class:`SpecError` unless ``target`` can be written (checked before any work).

    Refused: a path no file can have (a name over 255 bytes), a missing or unwritable
    folder, and anything there but a regular file (a folder, a named pipe, a device such
    as ``/dev/null``, a socket: :func:`~dnnmrft_cli.staging.not_replaceable`, the check
    ``simulate -o`` makes too).
    """
    problem = path_problem(target)
    if problem is not None:
        msg = f"cannot write the {what} to {target}: {problem}"
        raise SpecError(msg)
    parent = target.parent if str(target.parent) else Path()
    if not target.name or not parent.is_dir():
        why = "no file name" if not target.name else "no such folder"
        msg = f"cannot write the {what} to {target}: {why}"
        raise SpecError(msg)
    there = not_replaceable(target)
    if there is not None:
        msg = f"cannot write the {what} to {target}: it is {there}, which is never replaced"
        raise SpecError(msg)
    if not os.access(parent, os.W_OK | os.X_OK):
        msg = f"cannot write the {what} to {target}: the folder is not writable"
        raise SpecError(msg)
