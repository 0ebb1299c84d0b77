"""Writing results without ever losing the old one: stage beside, then rename.

Every output (a workspace JSON, a simulated log) is first written under a staging name
``.NAME.<pid>.<random>.tmp`` in the output's own folder and renamed onto ``NAME`` when it
is complete. A run killed before the rename (SIGKILL, power loss) leaves its staging
entry behind; the next run of the same output removes the entries whose process is gone.
Files get the permissions the user's umask gives a new file (``0o666 & ~umask``), as
other tools' outputs do, not ``mkstemp``'s private ``0o600``.

Only a regular file (or nothing) is ever replaced: renaming a staged output onto a named
pipe, a device (``/dev/null``) or a socket would swap the special file for a regular
one. :func:`not_replaceable` says why an output must not go somewhere, and
:func:`path_problem` why a path cannot name a file at all (a name over
:data:`NAME_MAX` bytes); every command's output check asks both before any work.
"""

from __future__ import annotations

import contextlib
import errno
import os
import shutil
import stat
import tempfile
from collections.abc import Iterator
from pathlib import Path

__all__ = [
    "NAME_MAX",
    "PATH_MAX",
    "apply_umask",
    "file_kind",
    "file_mode",
    "not_replaceable",
    "path_problem",
    "remove_stale_staging",
    "replace_onto",
    "staging_folder",
    "write_bytes_atomic",
    "write_text_atomic",
]


#: The longest name of one path component [bytes]: Linux's and macOS's ``NAME_MAX``, the
#: limit of ext4, xfs, btrfs, tmpfs, APFS and ZFS alike.
NAME_MAX = 255
#: The longest path the kernel takes [bytes] (``PATH_MAX`` less its terminating NUL).
PATH_MAX = 4095


def file_kind(mode: int) -> str:
    """What a file of ``mode`` (``st_mode``) is, in words: ``a regular file``, ``a folder``..."""
    kinds = (
        (stat.S_ISREG, "a regular file"),
        (stat.S_ISDIR, "a folder"),
        (stat.S_ISFIFO, "a named pipe"),
        (stat.S_ISCHR, "a device"),
        (stat.S_ISBLK, "a device"),
        (stat.S_ISSOCK, "a socket"),
    )
    return next((text for test, text in kinds if test(mode)), "not a regular file")


def not_replaceable(path: Path) -> str | None:
    """Why an output staged beside ``path`` must not be renamed onto it; ``None`` if it may.

    It may where nothing is there (a dangling link included) or a regular file (or a
    link to one: the link is replaced). A folder, a named pipe, a device or a socket
    never is: the answer says which it is (``"a named pipe"``).

    >>> not_replaceable(Path("/dev/null"))
    'a device'
    """
    try:
        info = path.stat()
    except (FileNotFoundError, NotADirectoryError):
        return None
    except OSError as err:
        return f"not readable ({err.strerror or err})"
    return None if stat.S_ISREG(info.st_mode) else file_kind(info.st_mode)


def path_problem(path: str | os.PathLike[str]) -> str | None:
    """Why ``path`` cannot name a file at all, or ``None``.

    A name in it over :data:`NAME_MAX` bytes or the whole over :data:`PATH_MAX` (the
    system's ``File name too long``), or a NUL character; checked on the text alone,
    before anything asks the system about the path.

    >>> path_problem("out/" + "a" * 300 + ".html")
    "the name 'aaaaaaaaaaaaaaaaaaaa...' is 305 bytes long; a file name has at most 255"
    """
    text = os.fspath(path)
    if "\x00" in text:
        return "the path holds a NUL character"
    size = len(os.fsencode(text))
    if size > PATH_MAX:
        return f"the path is {size} bytes long; a path has at most {PATH_MAX}"
    for part in Path(text).parts:
        size = len(os.fsencode(part))
        if size > NAME_MAX:
            shown = part if len(part) <= 20 else part[:20] + "..."
            return f"the name '{shown}' is {size} bytes long; a file name has at most {NAME_MAX}"
    return None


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
        replace_onto(Path(tmp), path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def replace_onto(staged: Path, path: Path) -> None:
    """Rename the finished ``staged`` onto ``path``, unless :func:`not_replaceable` says no.

    Checked again at the rename (something may have appeared since the output was
    checked): a :class:`FileExistsError` whose ``strerror`` says what is there.
    """
    why = not_replaceable(path)
    if why is not None:
        raise FileExistsError(errno.EEXIST, f"it is {why}, which is never replaced", str(path))
    staged.replace(path)


def write_text_atomic(path: Path, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` as :func:`write_bytes_atomic` does."""
    write_bytes_atomic(path, text.encode("utf-8"))
