"""Which reader opens a log: decided from the content, not only the name.

The registry maps a format name to its reader class by module path, so that opening a
CSV never imports rosbags or pymavlink. Tests patch :data:`READERS` to add fakes.
"""

from __future__ import annotations

import importlib
import string
from pathlib import Path
from typing import Any

from dnnmrft_cli.logs.base import LogError, LogReader, log_file_size

__all__ = [
    "FAMILY",
    "MAGIC",
    "READERS",
    "SUFFIXES",
    "check_not_lfs_pointer",
    "detect_format",
    "open_log",
]

#: Format name -> "module:Class" of its reader.
READERS: dict[str, str] = {
    "rosbag1": "dnnmrft_cli.logs.rosbag:RosbagReader",
    "rosbag2": "dnnmrft_cli.logs.rosbag:RosbagReader",
    "mcap": "dnnmrft_cli.logs.mcap_log:McapReader",
    "ulog": "dnnmrft_cli.logs.ulog:UlogReader",
    "dataflash": "dnnmrft_cli.logs.dataflash:DataflashReader",
    "csv": "dnnmrft_cli.logs.csv_log:CsvReader",
}
#: Format name -> profile family.
FAMILY: dict[str, str] = {
    "rosbag1": "ros",
    "rosbag2": "ros",
    "mcap": "ros",
    "ulog": "ulog",
    "dataflash": "dataflash",
    "csv": "csv",
}

#: Format name -> the bytes its files start with (the one table of them).
MAGIC: dict[str, bytes] = {
    "rosbag1": b"#ROSBAG V2.0",
    "mcap": b"\x89MCAP0\r\n",
    "ulog": b"ULog\x01\x12\x35",
    "dataflash": b"\xa3\x95\x80",  # a FMT record (message id 128) opens every .bin
}
#: The bytes a ROS2 bag's sqlite3 storage file starts with.
SQLITE_MAGIC = b"SQLite format 3\x00"
#: A name suffix (any case) -> what a file so named is, and the bytes it starts with. A
#: file so named that starts with no known magic is refused, naming the magic it lacks
#: (a text file named ``.mcap`` is no CSV log by mistake).
SUFFIXES: dict[str, tuple[str, bytes]] = {
    ".bag": ("ROS1 bag", MAGIC["rosbag1"]),
    ".mcap": ("MCAP file", MAGIC["mcap"]),
    ".ulg": ("PX4 ULog", MAGIC["ulog"]),
    ".bin": ("ArduPilot DataFlash log", MAGIC["dataflash"]),
    ".db3": ("ROS2 sqlite3 database", SQLITE_MAGIC),
}
#: The first line of a Git LFS pointer (what a checkout without LFS leaves of a file).
LFS_POINTER = b"version https://git-lfs.github.com/spec/v1"


def detect_format(path: Path) -> str:
    """The format of ``path``; :class:`LogError` for anything no reader takes.

    Only a regular file (of at most :data:`~dnnmrft_cli.logs.base.MAX_LOG_BYTES`) or a
    ROS2 bag directory is opened: a named pipe, a device or another directory is
    refused at once, without reading from it.
    """
    if path.is_dir():
        if (path / "metadata.yaml").is_file():
            return "rosbag2"
        msg = f"{path} is a directory but not a ROS2 bag (it has no metadata.yaml)"
        raise LogError(msg)
    log_file_size(path)
    try:
        with path.open("rb") as handle:
            head = handle.read(4096)
    except OSError as err:
        msg = f"cannot read {path}: {err.strerror or err}"
        raise LogError(msg) from err
    if not head:
        msg = f"{path} is empty"
        raise LogError(msg)
    for name, magic in MAGIC.items():
        if head.startswith(magic):
            return name
    if head.startswith(SQLITE_MAGIC):
        msg = f"{path} is a ROS2 bag database: open the bag directory that holds it"
        raise LogError(msg)
    named = SUFFIXES.get(path.suffix.lower())
    if named is not None or head.startswith(LFS_POINTER):
        raise LogError(_not_what_it_is_named(path, head, named))
    if _looks_like_text(head):
        return "csv"
    msg = f"{path}: unknown log format (not a ROS bag, MCAP, ULog, DataFlash or CSV file)"
    raise LogError(msg)


def check_not_lfs_pointer(path: Path) -> None:
    """:class:`LogError` when the file ``path`` (a ROS2 bag's storage file) is a Git LFS pointer."""
    try:
        with path.open("rb") as handle:
            head = handle.read(1024)
    except OSError:
        return  # the reader that opens it says why it cannot
    if head.startswith(LFS_POINTER):
        raise LogError(_not_what_it_is_named(path, head, None))


def _not_what_it_is_named(path: Path, head: bytes, named: tuple[str, bytes] | None) -> str:
    """Why ``path`` (which starts with ``head``) is not the log its name or content promises."""
    what = ""
    if named is not None:
        kind, magic = named
        what = f"{path} is no {kind} (it does not start with the magic {_bytes_text(magic)})"
    if head.startswith(LFS_POINTER):
        size = next(
            (line[5:].strip() for line in head.split(b"\n") if line.startswith(b"size ")), b""
        )
        pointed = f" to a file of {int(size)} bytes" if size.isdigit() and len(size) < 20 else ""
        lfs = (
            f"a Git LFS pointer{pointed}, not the log: the repository was checked out "
            "without Git LFS; fetch the file with 'git lfs pull'"
        )
        return f"{what}: it is {lfs}" if what else f"{path} is {lfs}"
    if _looks_like_text(head):
        return f"{what}; it holds text: to read it as a CSV log, name it .csv"
    return f"{what}; it starts with {_bytes_text(head[:8])}"


_SHORT_ESCAPES = {"\r": "\\r", "\n": "\\n", "\t": "\\t"}


def _bytes_text(data: bytes) -> str:
    r"""``data`` as text, other bytes than printable ASCII as ``\xNN`` (``\x89MCAP0\r\n``).

    A hex digit right after an escape is escaped too (``ULog\x01\x12\x35``), so that the
    text reads back as the bytes.
    """
    out: list[str] = []
    escaped = False
    for byte in data:
        char = chr(byte)
        if 0x20 <= byte < 0x7F and char != "\\" and not (escaped and char in string.hexdigits):
            out.append(char)
            escaped = False
        elif char in _SHORT_ESCAPES:
            out.append(_SHORT_ESCAPES[char])
            escaped = False
        else:
            out.append(f"\\x{byte:02x}")
            escaped = True
    return "".join(out)


def _looks_like_text(head: bytes) -> bool:
    try:
        text = head.decode("utf-8")
    except UnicodeDecodeError:
        # A multi-byte character may be cut at the end of the block.
        try:
            text = head[:-4].decode("utf-8")
        except UnicodeDecodeError:
            return False
    return "\x00" not in text and any(d in text for d in (",", ";", "\t", "|", " "))


def reader_class(name: str) -> type[LogReader]:
    """The reader class registered for format ``name``."""
    module_name, _, class_name = READERS[name].partition(":")
    reader: type[LogReader] = getattr(importlib.import_module(module_name), class_name)
    return reader


def open_log(path: str | Path, **options: Any) -> LogReader:
    """An (unopened) reader for ``path``; use it as a context manager."""
    location = Path(path)
    name = detect_format(location)
    return reader_class(name)(location, {"format": name, **options})
