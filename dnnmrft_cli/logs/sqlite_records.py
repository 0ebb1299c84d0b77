"""The messages of a ROS2 bag's sqlite3 database, read with SQL in bulk.

:class:`SqliteFile` opens a rosbag2 ``.db3`` file read-only and hands out, per topic, the
timestamps and the payloads of all its messages in one buffer (one query per topic,
``ORDER BY timestamp, id``: ``rosbags``' order, ties in insertion order), for
:func:`~dnnmrft_cli.logs.bulk_decode.decode_fields`. Message counts and first and last
timestamps come from the timestamp index where the database has it.
"""

from __future__ import annotations

import sqlite3
from collections.abc import Iterator
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from dnnmrft_cli.logs.base import LogError
from dnnmrft_cli.logs.bulk_decode import Payloads

__all__ = ["SqliteFile"]


class SqliteFile:
    """One rosbag2 sqlite3 database (see the module's docstring)."""

    def __init__(self, path: Path) -> None:
        self.path = path
        try:
            self.db = sqlite3.connect(f"{path.resolve().as_uri()}?mode=ro", uri=True)
            rows = list(self.db.execute("SELECT id, name, type FROM topics ORDER BY id"))
            counts = dict(
                self.db.execute("SELECT topic_id, COUNT(*) FROM messages GROUP BY topic_id")
            )
            self.topics = {int(i): (str(name), str(msgtype)) for i, name, msgtype in rows}
            self.counts = {int(k): int(v) for k, v in counts.items() if k in self.topics}
            self.spans = self._spans()
        except (sqlite3.Error, TypeError, ValueError) as err:
            msg = f"{path.name} is not a readable rosbag2 database ({err})"
            raise LogError(msg) from None

    def close(self) -> None:
        """Close the database."""
        self.db.close()

    def _spans(self) -> dict[int, tuple[int, int]]:
        query = (
            "SELECT timestamp FROM messages INDEXED BY timestamp_idx WHERE topic_id = ? "
            "ORDER BY timestamp {} LIMIT 1"
        )
        spans = {}
        try:
            for ident in self.counts:
                head = list(self.db.execute(query.format("ASC"), (ident,)))
                tail = list(self.db.execute(query.format("DESC"), (ident,)))
                if head and tail:
                    spans[ident] = (int(head[0][0]), int(tail[0][0]))
        except sqlite3.OperationalError:  # no timestamp index (another writer): one scan
            rows = self.db.execute(
                "SELECT topic_id, MIN(timestamp), MAX(timestamp) FROM messages GROUP BY topic_id"
            )
            spans = {int(i): (int(a), int(b)) for i, a, b in rows if a is not None}
        return spans

    def _rows(self, query: str, args: tuple[int, ...]) -> list[tuple[int, ...]]:
        try:
            return list(self.db.execute(query, args))
        except sqlite3.Error as err:
            msg = f"{self.path.name}: cannot read its messages ({err})"
            raise LogError(msg) from None

    def batches(
        self, idents: set[int]
    ) -> Iterator[tuple[int, dict[int, tuple[NDArray[np.int64], Payloads]]]]:
        """One batch per topic: ``(0, {topic id: (timestamps, payloads)})``."""
        query = "SELECT timestamp, data FROM messages WHERE topic_id = ? ORDER BY timestamp, id"
        for ident in sorted(idents):
            rows = self._rows(query, (ident,))
            if not rows:
                continue
            try:
                stamps = np.array([int(row[0]) for row in rows], dtype=np.int64)
                blobs = [bytes(row[1]) for row in rows]
            except (TypeError, ValueError, OverflowError) as err:
                msg = f"{self.path.name}: a message has no valid timestamp or data ({err})"
                raise LogError(msg) from None
            sizes = np.array([len(blob) for blob in blobs], dtype=np.int64)
            starts = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.int64)
            data = np.frombuffer(b"".join(blobs), dtype=np.uint8)
            yield 0, {ident: (stamps, Payloads(data, starts, sizes))}

    def messages(self, idents: set[int]) -> Iterator[tuple[int, int, memoryview]]:
        """``(topic id, timestamp, payload)`` in timestamp order."""
        if not idents:
            return
        marks = ",".join("?" * len(idents))
        query = (
            f"SELECT topic_id, timestamp, data FROM messages WHERE topic_id IN ({marks}) "  # noqa: S608 - only placeholders
            "ORDER BY timestamp, id"
        )
        for ident, stamp, data in self._rows(query, tuple(sorted(idents))):
            if not isinstance(stamp, int) or not isinstance(data, bytes):
                msg = f"{self.path.name}: a message has no valid timestamp or data"
                raise LogError(msg)
            yield int(ident), stamp, memoryview(data)
