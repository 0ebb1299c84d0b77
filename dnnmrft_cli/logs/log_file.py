"""Which log a result came from: its path and the sha256 of its bytes."""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path

from dnnmrft_cli.serialise import Result

__all__ = ["LogReference", "log_reference", "log_sha256"]

#: Chunk read at a time while hashing a log [bytes].
_CHUNK = 1 << 20


@dataclass(frozen=True)
class LogReference(Result):
    """A log: its path and the sha256 of its bytes (a folder: of its files)."""

    path: str
    sha256: str


def log_sha256(path: Path) -> str:
    """sha256 of a log file, or of a folder's files (relative name and bytes, sorted)."""
    digest = hashlib.sha256()
    files = sorted(p for p in path.rglob("*") if p.is_file()) if path.is_dir() else [path]
    for file in files:
        if path.is_dir():
            digest.update(str(file.relative_to(path)).encode() + b"\0")
        with file.open("rb") as stream:
            while chunk := stream.read(_CHUNK):
                digest.update(chunk)
    return digest.hexdigest()


def log_reference(path: str | Path) -> LogReference:
    """The :class:`LogReference` of the log at ``path``."""
    p = Path(path)
    return LogReference(str(p), log_sha256(p))
