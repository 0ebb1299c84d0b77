"""Which reader opens a log: decided from the content, not only the name.

The registry maps a format name to its reader class by module path, so that opening a
CSV never imports rosbags or pymavlink. Tests patch :data:`READERS` to add fakes.
"""

from __future__ import annotations

import importlib
from pathlib import Path
from typing import Any

from dnnmrft_cli.logs.base import LogError, LogReader, log_file_size

__all__ = ["FAMILY", "MAGIC", "READERS", "detect_format", "open_log"]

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
    if head.startswith(b"SQLite format 3\x00"):
        msg = f"{path} is a ROS2 bag database: open the bag directory that holds it"
        raise LogError(msg)
    if _looks_like_text(head):
        return "csv"
    msg = f"{path}: unknown log format (not a ROS bag, MCAP, ULog, DataFlash or CSV file)"
    raise LogError(msg)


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
