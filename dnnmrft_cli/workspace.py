"""The results workspace: where each command leaves its JSON for the next one.

Layout (``./dnnmrft_results/`` unless ``--workspace`` or ``DNNMRFT_WORKSPACE`` says
otherwise)::

    identification/<loop>.json   latest identification of a loop (dnnmrft.identification/1)
    tuning/<loop>.json           latest tuning of a loop (dnnmrft.tuning/1)

Every file is written to a temporary file in the same folder and renamed over the old
one, so a crash never leaves a half-written result and never loses the previous one.
"""

from __future__ import annotations

import json
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from dnnmrft_cli.errors import WorkspaceError

__all__ = ["DEFAULT_WORKSPACE", "ENV_VAR", "Workspace", "write_json_atomic"]

DEFAULT_WORKSPACE = "dnnmrft_results"
ENV_VAR = "DNNMRFT_WORKSPACE"
IDENTIFICATION_SCHEMA = "dnnmrft.identification/1"


def write_json_atomic(path: Path, data: object) -> None:
    """Write ``data`` as JSON to ``path`` via a temporary file and an atomic rename."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    except OSError as err:
        msg = f"cannot write to {path.parent}: {err.strerror or err}"
        raise WorkspaceError(msg) from err
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as handle:
            json.dump(data, handle, indent=2, allow_nan=False)
            handle.write("\n")
            handle.flush()
            os.fsync(handle.fileno())
        Path(tmp).replace(path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


@dataclass(frozen=True)
class Workspace:
    """A results folder; nothing is created until something is written."""

    root: Path

    @classmethod
    def resolve(cls, option: str | Path | None) -> Workspace:
        """The folder from the option, else ``$DNNMRFT_WORKSPACE``, else the default."""
        chosen = option or os.environ.get(ENV_VAR) or DEFAULT_WORKSPACE
        return cls(Path(chosen))

    def identification_path(self, loop: str) -> Path:
        """Where the latest identification of ``loop`` lives."""
        return self.root / "identification" / f"{loop}.json"

    def tuning_path(self, loop: str) -> Path:
        """Where the latest tuning of ``loop`` lives."""
        return self.root / "tuning" / f"{loop}.json"

    def read_identification(self, loop: str) -> dict[str, Any]:
        """The latest identification of ``loop``; :class:`WorkspaceError` if there is none."""
        path = self.identification_path(loop)
        if not path.is_file():
            msg = (
                f"no identification of the {loop} loop in {self.root}/ "
                f"(run 'dnnmrft identify LOG' or pass the process with --process)"
            )
            raise WorkspaceError(msg)
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
            msg = f"cannot read {path}: {err}"
            raise WorkspaceError(msg) from err
        if not isinstance(data, dict) or data.get("schema") != IDENTIFICATION_SCHEMA:
            msg = f"{path} is not a {IDENTIFICATION_SCHEMA} result"
            raise WorkspaceError(msg)
        process = data.get("process")
        if not isinstance(process, dict):
            msg = f"{path} has no 'process' object"
            raise WorkspaceError(msg)
        return data

    def write_tuning(self, loop: str, data: object) -> Path:
        """Store a tuning result atomically and return its path."""
        path = self.tuning_path(loop)
        write_json_atomic(path, data)
        return path

    def write_identification(self, loop: str, data: dict[str, Any]) -> Path:
        """Store an identification result atomically (``schema`` is filled in)."""
        path = self.identification_path(loop)
        write_json_atomic(path, {"schema": IDENTIFICATION_SCHEMA, "loop": loop, **data})
        return path
