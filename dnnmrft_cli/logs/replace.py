"""Writing a log without ever losing the old one: stage beside the target, then rename.

:func:`replacing` hands out a path inside a staging folder beside the target
(:func:`dnnmrft_cli.staging.staging_folder`: stale staging entries of killed runs are
removed first, files get the umask's mode) and renames the finished log onto the
target. Any :class:`OSError` (a full disk, a read-only folder), also one a library
wraps in its own exception, becomes one :class:`LogError` line naming the file.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from pathlib import Path

from dnnmrft_cli.logs.base import LogError, error_text
from dnnmrft_cli.staging import apply_umask, not_replaceable, staging_folder

__all__ = ["check_target", "replacing"]


def check_target(path: Path, *, overwrite: bool) -> None:
    """:class:`LogError` where ``path`` cannot be written (or replaced).

    Only a regular file or a ROS2 bag folder is ever replaced, and only with
    ``overwrite``; a folder that is not a bag, a device or a pipe never is.
    """
    if not path.name:
        msg = "the output needs a file name"
        raise LogError(msg)
    if not path.parent.is_dir():
        msg = f"cannot write {path}: the folder {path.parent} does not exist"
        raise LogError(msg)
    if not (path.exists() or path.is_symlink()):
        return
    is_bag = path.is_dir() and not path.is_symlink() and (path / "metadata.yaml").is_file()
    if path.is_dir() and not is_bag:
        msg = f"{path} is a folder but not a ROS2 bag; choose another output"
        raise LogError(msg)
    there = None if is_bag else not_replaceable(path)
    if there is not None:
        msg = f"{path} is {there}, not a regular file; choose another output"
        raise LogError(msg)
    if not overwrite:
        msg = f"{path} exists already; it is replaced only when overwriting is asked for"
        raise LogError(msg)


def _os_error(err: BaseException) -> OSError | None:
    """The :class:`OSError` behind ``err`` (itself, or its cause or context)."""
    seen: set[int] = set()
    current: BaseException | None = err
    while current is not None and id(current) not in seen:
        if isinstance(current, OSError):
            return current
        seen.add(id(current))
        current = current.__cause__ or current.__context__
    return None


@contextlib.contextmanager
def replacing(path: Path, *, overwrite: bool) -> Iterator[Path]:
    """A path beside ``path`` to write the new log; renamed onto ``path`` when the block ends.

    The staging folder (``.NAME.<pid>.*.tmp`` in ``path``'s folder) is removed in any
    case; an :class:`OSError` becomes a :class:`LogError` naming ``path``.
    """
    try:
        with staging_folder(path) as staging:
            new = staging / path.name
            yield new
            check_target(path, overwrite=overwrite)  # again: something may have appeared
            apply_umask(new)
            _install(new, path, staging)
    except LogError:
        raise
    except Exception as err:
        cause = _os_error(err)
        if cause is None:
            raise
        msg = f"cannot write {path}: {error_text(cause)}"
        raise LogError(msg) from err


def _install(new: Path, path: Path, staging: Path) -> None:
    """Rename ``new`` onto ``path``; an old directory (or a file for a directory) goes aside."""
    exists = path.exists() or path.is_symlink()
    if exists and (new.is_dir() or (path.is_dir() and not path.is_symlink())):
        old = staging / ".replaced"
        path.replace(old)
        try:
            new.replace(path)
        except OSError:
            old.replace(path)
            raise
        return
    new.replace(path)
