"""Writing results without ever losing the old one: stage beside, then rename.

Every output (a workspace JSON, a simulated log) is first written under a staging name
``.NAME.<pid>.<random>.tmp`` in the output's own folder and renamed onto ``NAME`` when it
is complete. A run killed before the rename (SIGKILL, power loss) leaves its staging
entry behind; the next run of the same output removes the entries whose process is gone.
Files get the permissions the user's umask gives a new file (``0o666 & ~umask``), as
other tools' outputs do, not ``mkstemp``'s private ``0o600``.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path

__all__ = [
    "apply_umask",
    "file_mode",
    "remove_stale_staging",
    "staging_folder",
    "write_bytes_atomic",
    "write_text_atomic",
]


def file_mode() -> int:
    """The mode a new regular file gets under the current umask."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


def apply_umask(path: Path) -> None:
    """Give a fresh output the modes the umask gives new files and folders.

    For a file, or a folder such as a ROS2 bag and all in it: the libraries that write
    them (sqlite, rosbags) may have used fixed modes.
    """
    mode = file_mode()
    folder_mode = mode | ((mode & 0o444) >> 2)  # x wherever r: 0o644 -> 0o755, 0o600 -> 0o700
    if path.is_symlink():
        return
    if path.is_dir():
        for entry in path.rglob("*"):
            if not entry.is_symlink():
                entry.chmod(folder_mode if entry.is_dir() else mode)
        path.chmod(folder_mode)
    elif path.is_file():
        path.chmod(mode)


def _prefix(path: Path) -> str:
    return f".{path.name}."


def _pid_alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def remove_stale_staging(path: Path) -> list[Path]:
    """Remove staging entries of ``path`` left by runs that no longer exist; return them."""
    removed: list[Path] = []
    prefix = _prefix(path)
    try:
        entries = list(path.parent.iterdir())
    except OSError:
        return removed
    for entry in entries:
        name = entry.name
        if not (name.startswith(prefix) and name.endswith(".tmp")):
            continue
        pid_text = name[len(prefix) :].split(".", 1)[0]
        if not pid_text.isdigit() or _pid_alive(int(pid_text)):
            continue
        if entry.is_dir() and not entry.is_symlink():
            shutil.rmtree(entry, ignore_errors=True)
        else:
            with contextlib.suppress(OSError):
                entry.unlink()
        removed.append(entry)
    return removed


@contextlib.contextmanager
def staging_folder(path: Path) -> Iterator[Path]:
    """A fresh staging folder beside ``path``, removed when the block ends.

    Stale staging entries of ``path`` are removed first. :class:`OSError` propagates:
    callers turn it into their layer's error with the path in the message.
    """
    remove_stale_staging(path)
    staging = Path(
        tempfile.mkdtemp(prefix=f"{_prefix(path)}{os.getpid()}.", suffix=".tmp", dir=path.parent)
    )
    try:
        yield staging
    finally:
        shutil.rmtree(staging, ignore_errors=True)


def write_bytes_atomic(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` through a staging file and an atomic rename.

    The file gets the umask's mode; :class:`OSError` propagates.
    """
    path.parent.mkdir(parents=True, exist_ok=True)
    remove_stale_staging(path)
    fd, tmp = tempfile.mkstemp(
        prefix=f"{_prefix(path)}{os.getpid()}.", suffix=".tmp", dir=path.parent
    )
    try:
        os.fchmod(fd, file_mode())
        with os.fdopen(fd, "wb") as handle:
            handle.write(data)
            handle.flush()
            os.fsync(handle.fileno())
        Path(tmp).replace(path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_text_atomic(path: Path, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` as :func:`write_bytes_atomic` does."""
    write_bytes_atomic(path, text.encode("utf-8"))
