"""The results workspace: where each command leaves its JSON for the next one.

Layout (``./dnnmrft_results/`` unless ``--workspace`` or ``DNNMRFT_WORKSPACE`` says
otherwise)::

    identification/<loop>.json   latest identification of a loop (dnnmrft.identification/1)
    tuning/<loop>.json           latest tuning of a loop (dnnmrft.tuning/1)
    replay.json                  latest replay of a flight (dnnmrft.replay/1)

Every file is written to a temporary file in the same folder and renamed over the old
one, so a crash never leaves a half-written result and never loses the previous one.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from dnnmrft_cli.errors import MissingResultError, WorkspaceError
from dnnmrft_cli.json_files import read_json_object
from dnnmrft_cli.serialise import jsonable
from dnnmrft_cli.staging import write_text_atomic

__all__ = ["DEFAULT_WORKSPACE", "ENV_VAR", "Workspace", "write_json_atomic"]

DEFAULT_WORKSPACE = "dnnmrft_results"
ENV_VAR = "DNNMRFT_WORKSPACE"
IDENTIFICATION_SCHEMA = "dnnmrft.identification/1"


def write_json_atomic(path: Path, data: object) -> None:
    """Write ``data`` as strict JSON to ``path`` via a staging file and an atomic rename."""
    text = json.dumps(jsonable(data), indent=2, allow_nan=False) + "\n"
    try:
        write_text_atomic(path, text)
    except OSError as err:
        msg = f"cannot write {path}: {err.strerror or err}"
        raise WorkspaceError(msg) from err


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

    def tuning_files(self) -> list[Path]:
        """The stored tunings (``tuning/*.json``, staging files left out), sorted."""
        folder = self.tuning_path("roll").parent
        try:
            paths = sorted(folder.glob("*.json")) if folder.is_dir() else []
        except OSError as err:
            msg = f"cannot list {folder}: {err.strerror or err}"
            raise WorkspaceError(msg) from err
        return [p for p in paths if not p.name.startswith(".")]

    @property
    def replay_path(self) -> Path:
        """Where the latest replay lives."""
        return self.root / "replay.json"

    def read_identification(self, loop: str) -> dict[str, Any]:
        """The latest identification of ``loop``.

        :class:`MissingResultError` if there is none, :class:`WorkspaceError` if the
        file is unreadable or malformed.
        """
        path = self.identification_path(loop)
        if not (path.exists() or path.is_symlink()):
            msg = f"no identification of the {loop} loop in {self.root}/"
            raise MissingResultError(msg)
        data = read_json_object(path, "identification file", WorkspaceError)
        if data.get("schema") != IDENTIFICATION_SCHEMA:
            msg = f"{path} is not a {IDENTIFICATION_SCHEMA} result"
            raise WorkspaceError(msg)
        process = data.get("process")
        if not isinstance(process, dict):
            msg = f"{path} has no 'process' object"
            raise WorkspaceError(msg)
        return data

    def check_writable(self) -> None:
        """:class:`WorkspaceError` now if results could not be written here later."""
        folder = self.root
        while not folder.exists() and folder != folder.parent:
            folder = folder.parent
        if not folder.is_dir():
            msg = f"the workspace {self.root} is not a folder ({folder} is a file)"
            raise WorkspaceError(msg)
        if not os.access(folder, os.W_OK | os.X_OK):
            msg = f"the workspace {self.root} is not writable ({folder})"
            raise WorkspaceError(msg)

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
