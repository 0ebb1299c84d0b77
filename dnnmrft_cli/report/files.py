"""Where a report is written: the output checked before any work is done."""

from __future__ import annotations

import os
from pathlib import Path

from dnnmrft_cli.errors import SpecError

__all__ = ["check_output"]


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
