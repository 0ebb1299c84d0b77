"""Reading the package's own JSON files (workspace results, gains files) defensively.

A result file may be missing, a folder, huge, binary, truncated, or nested thousands of
levels deep; each case becomes one error that names the file and says what is wrong.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from dnnmrft_cli.errors import DnnMrftError, SpecError

__all__ = ["MAX_JSON_BYTES", "read_json_object"]

#: Largest result file read (a tuning with a trade-off curve is a few kB).
MAX_JSON_BYTES = 16 * 1024 * 1024


def read_json_object(
    path: Path, what: str, error: type[DnnMrftError] = SpecError
) -> dict[str, Any]:
    """The JSON object in ``path``; ``error`` (with ``what`` and the path) otherwise."""
    try:
        if not path.exists():
            msg = f"{what} {path} does not exist"
            raise error(msg)
        if not path.is_file():
            msg = f"{what} {path} is not a regular file"
            raise error(msg)
        size = path.stat().st_size
        if size > MAX_JSON_BYTES:
            msg = f"{what} {path} is {size} bytes, more than the {MAX_JSON_BYTES} a result has"
            raise error(msg)
        text = path.read_text(encoding="utf-8")
    except OSError as err:
        msg = f"cannot read {what} {path}: {err.strerror or err}"
        raise error(msg) from err
    except UnicodeDecodeError as err:
        msg = f"{what} {path} is not UTF-8 text"
        raise error(msg) from err
    try:
        data = json.loads(text)
    except json.JSONDecodeError as err:
        msg = f"{what} {path} is not valid JSON ({err.msg} at line {err.lineno})"
        raise error(msg) from err
    except RecursionError as err:
        msg = f"{what} {path} is nested too deeply to be a result"
        raise error(msg) from err
    if not isinstance(data, dict):
        msg = f"{what} {path} does not hold a JSON object"
        raise error(msg)
    return data
