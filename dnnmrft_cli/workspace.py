"""The results workspace: where each command leaves its results for the next one.

Layout (``./dnnmrft_results/`` unless ``--workspace`` or ``DNNMRFT_WORKSPACE`` says
otherwise)::

    identification/<loop>.json   latest identification of a loop (IdentificationRecord)
    tuning/<loop>.json           latest tuning of a loop (Tuning)
    replay.json                  latest replay of a flight (Replay, with its series)

The workspace takes and hands out result objects only: nothing outside this module reads
or writes its JSON. Every file is read back through its type's ``from_dict`` (schema and
fields checked, :class:`~dnnmrft_cli.errors.ResultFormatError` naming the file and the
field otherwise) and written to a staging file in the same folder that is renamed over
the old one, so a crash never leaves a half-written result and never loses the previous
one.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, TypeVar

from dnnmrft_cli.errors import MissingResultError, SpecError, WorkspaceError
from dnnmrft_cli.json_files import read_json_object
from dnnmrft_cli.loops import LOOP_NAMES, find_loop
from dnnmrft_cli.serialise import Result, jsonable
from dnnmrft_cli.staging import file_kind, path_problem, write_text_atomic

if TYPE_CHECKING:
    from dnnmrft_cli.identification.identify_log import IdentificationRecord
    from dnnmrft_cli.sim.replay import Replay
    from dnnmrft_cli.tuning.results import Tuning

__all__ = [
    "DEFAULT_WORKSPACE",
    "ENV_VAR",
    "Workspace",
    "WorkspaceLike",
    "read_result",
    "write_json_atomic",
]

DEFAULT_WORKSPACE = "dnnmrft_results"
ENV_VAR = "DNNMRFT_WORKSPACE"

R = TypeVar("R", bound=Result)


def write_json_atomic(path: Path, data: object) -> None:
    """Write ``data`` as strict JSON to ``path`` via a staging file and an atomic rename."""
    text = json.dumps(jsonable(data), indent=2, allow_nan=False) + "\n"
    try:
        write_text_atomic(path, text)
    except OSError as err:
        msg = f"cannot write {path}: {err.strerror or err}"
        raise WorkspaceError(msg) from err


def read_result(
    path: Path, kind: type[R], what: str, error: type[WorkspaceError] = WorkspaceError
) -> R:
    """The ``kind`` result stored in ``path`` (bounded read, schema and fields checked)."""
    data = read_json_object(path, what, error)
    return kind.from_dict(data, where=str(path))


@dataclass(frozen=True)
class Workspace:
    """A results folder; nothing is created until something is written."""

    root: Path

    @classmethod
    def resolve(cls, option: str | os.PathLike[str] | None) -> Workspace:
        """The folder from the option, else ``$DNNMRFT_WORKSPACE``, else the default.

        :class:`WorkspaceError` (exit 2) for a path no folder can have (a name over 255
        bytes) and for one where a file is (``--workspace afile``, or ``afile/sub``): a
        folder not there yet is fine (it is created when something is written).
        """
        chosen = option or os.environ.get(ENV_VAR) or DEFAULT_WORKSPACE
        root = Path(chosen)
        problem = path_problem(root)
        if problem is not None:
            msg = f"the workspace {root} cannot be a folder: {problem}"
            raise WorkspaceError(msg)
        space = cls(root)
        space.check_folder()
        return space

    @classmethod
    def of(cls, workspace: WorkspaceLike) -> Workspace:
        """``workspace`` as a :class:`Workspace`: one, a folder path, or ``None`` (default).

        Anything else is a :class:`SpecError` (never an ``AttributeError`` later).
        """
        if isinstance(workspace, Workspace):
            return workspace
        if workspace is None or isinstance(workspace, str | os.PathLike):
            if isinstance(workspace, str) and not workspace.strip():
                msg = "the workspace must be a folder path, not an empty string"
                raise SpecError(msg)
            return cls.resolve(workspace)
        msg = (
            "the workspace must be a Workspace, a folder path or None, not a "
            f"{type(workspace).__name__}"
        )
        raise SpecError(msg)

    # -- where things live -------------------------------------------------------------
    @property
    def identification_folder(self) -> Path:
        """The folder of the identifications."""
        return self.root / "identification"

    @property
    def tuning_folder(self) -> Path:
        """The folder of the tunings."""
        return self.root / "tuning"

    def identification_path(self, loop: str) -> Path:
        """Where the latest identification of ``loop`` lives."""
        return self.identification_folder / f"{loop}.json"

    def tuning_path(self, loop: str) -> Path:
        """Where the latest tuning of ``loop`` lives."""
        return self.tuning_folder / f"{loop}.json"

    @property
    def replay_path(self) -> Path:
        """Where the latest replay lives."""
        return self.root / "replay.json"

    def _listing(self, folder: Path) -> list[Path]:
        try:
            paths = sorted(folder.glob("*.json")) if folder.is_dir() else []
        except OSError as err:
            msg = f"cannot list {folder}: {err.strerror or err}"
            raise WorkspaceError(msg) from err
        return [p for p in paths if not p.name.startswith(".")]

    def tuning_files(self) -> list[Path]:
        """The stored tunings (``tuning/*.json``, staging files left out), sorted."""
        return self._listing(self.tuning_folder)

    def identified_loops(self) -> tuple[list[str], list[str]]:
        """The loops with an ``identification/<loop>.json``, and notes.

        Loops come in the order of :data:`dnnmrft_cli.loops.LOOPS` (inner loops first); a
        JSON file whose name is not a loop is left out with a note.
        """
        found: set[str] = set()
        notes: list[str] = []
        for path in self._listing(self.identification_folder):
            loop = find_loop(path.stem)
            if loop is None or loop.name != path.stem:
                notes.append(f"{path} does not name a loop; left out")
                continue
            found.add(loop.name)
        return [name for name in LOOP_NAMES if name in found], notes

    # -- identifications ---------------------------------------------------------------
    def identification(self, loop: str) -> IdentificationRecord:
        """The latest identification of ``loop``.

        :class:`MissingResultError` if there is none, a :class:`WorkspaceError` (its
        :class:`~dnnmrft_cli.errors.ResultFormatError` kind for a malformed file) if the
        file is unreadable or malformed, or holds another loop.
        """
        from dnnmrft_cli.identification.identify_log import IdentificationRecord

        path = self.identification_path(loop)
        if not (path.exists() or path.is_symlink()):
            msg = f"no identification of the {loop} loop in {self.root}/"
            raise MissingResultError(msg)
        record = read_result(path, IdentificationRecord, "identification file")
        if record.loop != loop:
            msg = f"{path} holds an identification of the {record.loop} loop, not of {loop}"
            raise WorkspaceError(msg)
        return record

    def find_identification(self, loop: str) -> IdentificationRecord | None:
        """:meth:`identification`, or ``None`` where there is none."""
        try:
            return self.identification(loop)
        except MissingResultError:
            return None

    def identifications(self) -> tuple[dict[str, IdentificationRecord], list[str]]:
        """Every loop's identification (inner loops first), and notes on the folder."""
        loops, notes = self.identified_loops()
        return {loop: self.identification(loop) for loop in loops}, notes

    def write_identification(self, record: IdentificationRecord) -> Path:
        """Store an identification atomically and return its path."""
        path = self.identification_path(record.loop)
        write_json_atomic(path, record.to_dict())
        return path

    # -- tunings -------------------------------------------------------------------------
    def tuning(self, loop: str) -> Tuning:
        """The latest tuning of ``loop`` (:class:`MissingResultError` if there is none)."""
        from dnnmrft_cli.tuning.results import Tuning

        path = self.tuning_path(loop)
        if not (path.exists() or path.is_symlink()):
            msg = f"no tuning of the {loop} loop in {self.root}/"
            raise MissingResultError(msg)
        return read_result(path, Tuning, "tuning file")

    def tunings(self) -> dict[Path, Tuning]:
        """Every stored tuning, by its file."""
        from dnnmrft_cli.tuning.results import Tuning

        return {path: read_result(path, Tuning, "tuning file") for path in self.tuning_files()}

    def write_tuning(self, tuning: Tuning) -> Path:
        """Store a tuning atomically (under its loop's name) and return its path."""
        path = self.tuning_path(tuning.loop)
        write_json_atomic(path, tuning.to_dict())
        return path

    # -- the replay ----------------------------------------------------------------------
    def replay(self) -> Replay | None:
        """The latest replay with its stored series, or ``None`` where there is none."""
        from dnnmrft_cli.sim.replay import Replay

        if not (self.replay_path.exists() or self.replay_path.is_symlink()):
            return None
        return read_result(self.replay_path, Replay, "replay file")

    def write_replay(self, replay: Replay) -> Path:
        """Store a replay, its series included, atomically and return its path."""
        write_json_atomic(self.replay_path, replay.to_dict(series=True))
        return self.replay_path

    # -- writing -------------------------------------------------------------------------
    def _nearest(self) -> Path:
        """The workspace, or its nearest ancestor that is there."""
        folder = self.root
        try:
            while not (folder.exists() or folder.is_symlink()) and folder != folder.parent:
                folder = folder.parent
        except OSError as err:
            msg = f"cannot use the workspace {self.root}: {err.strerror or err}"
            raise WorkspaceError(msg) from err
        return folder

    def check_folder(self) -> Path:
        """:class:`WorkspaceError` where a file (not a folder) is in the workspace's place.

        Returns the workspace or its nearest ancestor that is there (a folder).
        """
        folder = self._nearest()
        if not folder.is_dir():
            try:
                kind = file_kind(folder.stat().st_mode)
            except OSError:
                kind = "a broken link"
            msg = f"the workspace {self.root} is not a folder ({folder} is {kind})"
            raise WorkspaceError(msg)
        return folder

    def check_writable(self) -> None:
        """:class:`WorkspaceError` now if results could not be written here later."""
        folder = self.check_folder()
        if not os.access(folder, os.W_OK | os.X_OK):
            msg = f"the workspace {self.root} is not writable ({folder})"
            raise WorkspaceError(msg)


#: What the library's calls take as ``workspace=``: a :class:`Workspace`, a folder path,
#: or ``None`` (``$DNNMRFT_WORKSPACE``, else ``./dnnmrft_results``).
WorkspaceLike = Workspace | str | os.PathLike[str] | None
