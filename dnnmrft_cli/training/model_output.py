"""Writing a set of model files without ever losing or mixing one: check, stage, swap.

``dnnmrft train`` and ``dnnmrft evaluate --write-card`` replace model files. Both check
the folder before any work (:func:`output_problem`: a folder, or a path where one can be
made, that this user can write, whose model files are regular files or absent), write
every new file into a staging folder inside it (:func:`staged_models`: a hidden
``.models.<pid>.<random>.tmp`` that the manifest never lists), and only once the whole
run has succeeded rename each file into place, the manifest last (:func:`install`):

* a failure or an interruption (Ctrl-C, ``KeyboardInterrupt``) before the swap leaves
  the folder as it was; one during the swap puts back the files already renamed (each
  old file is kept under a hard link until the swap is done), so the folder is again
  byte-identical to what it was;
* a run killed during the swap (SIGKILL, power loss) leaves new files beside the old
  manifest, whose sha256 sums they fail: every ``identify`` says so (exit 5) instead of
  using a mix of two model sets. ``dnnmrft train`` again repairs it.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import stat
from collections.abc import Iterable, Iterator
from pathlib import Path

from dnnmrft_cli.errors import SpecError
from dnnmrft_cli.identification.model_files import MANIFEST, is_model_file, manifest_text, sha256
from dnnmrft_cli.identification.network import MAX_FILE_BYTES, read_model_file
from dnnmrft_cli.staging import (
    file_kind,
    not_replaceable,
    path_problem,
    replace_onto,
    staging_folder,
)

__all__ = ["check_output", "install", "output_problem", "staged_models"]

#: The staging folder's name inside the models folder is ``.models.<pid>.<random>.tmp``.
_STAGING = "models"
#: Where the files being replaced are kept during the swap, inside the staging folder.
_PREVIOUS = ".previous"


def _existing_ancestor(folder: Path) -> tuple[Path, os.stat_result]:
    """The nearest of ``folder`` and its parents that exists, and its status."""
    probe = folder.absolute()
    while True:
        try:
            return probe, probe.stat()
        except (FileNotFoundError, NotADirectoryError):
            if probe.parent == probe:
                raise
            probe = probe.parent


def output_problem(
    folder: Path, names: Iterable[str] = (), *, must_exist: bool = False
) -> str | None:
    """Why model files named ``names`` cannot be written into ``folder``, or ``None``.

    ``folder`` must be a folder this user may write into (``os.access``: the permission
    bits, a read-only mount, and for root only the mount), or not exist yet (unless
    ``must_exist``) below a folder that may; a regular file, a device (``/dev/null``) or a
    pipe in its place or in place of a folder above it is refused. Each of ``names``
    already there must be a regular file (a pipe or a folder in its place would be
    replaced by the rename), and every model file already there (the new manifest lists
    them too) at most :data:`~.network.MAX_FILE_BYTES`.
    """
    if (why := path_problem(folder)) is not None:
        return why
    try:
        found, status = _existing_ancestor(folder)
    except OSError as err:
        return f"cannot be read ({err.strerror or err})"
    if found != folder.absolute():
        return "does not exist" if must_exist else _parent_problem(found, status)
    if not stat.S_ISDIR(status.st_mode):
        return f"is {file_kind(status.st_mode)}, not a folder"
    if not os.access(folder, os.W_OK | os.X_OK):
        return "is not writable"
    return _contents_problem(folder, names)


def _parent_problem(found: Path, status: os.stat_result) -> str | None:
    """Why a folder cannot be made below ``found`` (its nearest existing parent)."""
    if not stat.S_ISDIR(status.st_mode):
        return f"cannot be made: {found} is {file_kind(status.st_mode)}"
    if not os.access(found, os.W_OK | os.X_OK):
        return f"cannot be made: {found} is not writable"
    return None


def _contents_problem(folder: Path, names: Iterable[str]) -> str | None:
    """Why the files of the existing ``folder`` stop the swap (:func:`output_problem`)."""
    for name in names:
        if (kind := not_replaceable(folder / name)) is not None:
            return f"holds {kind} as {name}, which is never replaced"
    try:
        sizes = [(p.name, p.stat().st_size) for p in folder.iterdir() if is_model_file(p)]
    except OSError as err:
        return f"cannot be read ({err.strerror or err})"
    for name, size in sizes:
        if size > MAX_FILE_BYTES:
            return (
                f"holds {name} of {size} bytes, more than a model file's {MAX_FILE_BYTES}"
                " (the manifest lists every file: use a folder of models or an empty one)"
            )
    return None


def check_output(
    folder: Path, what: str, names: Iterable[str] = (), *, must_exist: bool = False
) -> None:
    """:class:`SpecError` (exit 2) saying why ``what`` ``folder`` cannot take the files."""
    why = output_problem(folder, names, must_exist=must_exist)
    if why is not None:
        msg = f"cannot write the {what} {folder}: it {why}"
        raise SpecError(msg)


@contextlib.contextmanager
def staged_models(folder: Path) -> Iterator[Path]:
    """A fresh staging folder inside ``folder`` (made if need be), removed when the block ends.

    A ``folder`` made here and left empty (a failed run) is removed again.
    """
    made = not folder.exists()
    folder.mkdir(parents=True, exist_ok=True)
    try:
        with staging_folder(folder / _STAGING) as staging:
            yield staging
    finally:
        if made:
            with contextlib.suppress(OSError):
                folder.rmdir()  # only if the run left it empty


def _final_hashes(staging: Path, folder: Path) -> dict[str, str]:
    """The sha256 of every model file the folder will hold: staged, else as it is."""
    hashes = {
        path.name: sha256(read_model_file(path))
        for path in sorted(folder.iterdir())
        if is_model_file(path) and not (staging / path.name).exists()
    }
    for path in sorted(staging.iterdir()):
        if is_model_file(path):
            hashes[path.name] = sha256(read_model_file(path))
    return hashes


def _keep(target: Path, previous: Path) -> None:
    """Keep the file being replaced under ``previous`` (a hard link, else a copy)."""
    try:
        os.link(target, previous)
    except OSError:
        shutil.copy2(target, previous)


def install(staging: Path, folder: Path) -> dict[str, str]:
    """Rename every file of ``staging`` into ``folder``, a new manifest last; the hashes.

    The manifest is computed over the folder as it will be (the staged files, and the
    model files of ``folder`` that none replaces). An exception during the swap
    (``KeyboardInterrupt`` included) puts back every file already renamed.
    """
    hashes = _final_hashes(staging, folder)
    (staging / MANIFEST).write_text(manifest_text(hashes), encoding="utf-8")
    names = [p.name for p in sorted(staging.iterdir()) if is_model_file(p)] + [MANIFEST]
    previous = staging / _PREVIOUS
    previous.mkdir()
    done: list[str] = []
    try:
        for name in names:
            target = folder / name
            if target.exists():
                _keep(target, previous / name)
            replace_onto(staging / name, target)
            done.append(name)
    except BaseException:
        for name in reversed(done):
            kept = previous / name
            if kept.exists():
                kept.replace(folder / name)
            else:
                (folder / name).unlink(missing_ok=True)
        raise
    return hashes
