"""ROS1 bags and ROS2 bags (sqlite3 and MCAP storage), and ``ros2`` single-file MCAP.

:class:`RosbagReader` opens a ROS1 ``.bag`` file, a ROS2 bag directory (``metadata.yaml``
with ``.db3`` or ``.mcap`` storage files, uncompressed or zstd-compressed per file or per
message), or, for :class:`dnnmrft_cli.logs.mcap_log.McapReader`, a single ``.mcap`` file
with the ``ros2`` profile. Messages are the ``rosbags`` message objects; timestamps are
the bag's (receive) timestamps in integer nanoseconds.

Reading
-------
The records are read by the package (:mod:`dnnmrft_cli.logs.ros_native`: ROS1 bags, MCAP
files and storage, sqlite3 databases) and the profile's channels decoded in bulk
(:meth:`RosbagReader.extract_sources`, :mod:`dnnmrft_cli.logs.bulk_decode`); topics whose
type or field the bulk decoder does not take are left to the message stream, which
deserialises with ``rosbags``. Only bags compressed per message are read through
``rosbags``' ``AnyReader`` (as is the type store of sqlite3 bags: their definitions, the
default store, ``--msg-dir``). No private attribute of ``rosbags`` is read.

Message definitions
-------------------
ROS1 bags and MCAP files always embed their message definitions, and so do ROS2 sqlite3
bags from Iron on. For the others (ROS2 Humble and older sqlite3 bags) the types come
from a default type store (``options["typestore"]``, a ``rosbags`` store name such as
``ros2_humble``, the default, or ``ros2_jazzy``; ``ros1_noetic`` for ROS1 bags) and from
``options["msg_dir"]`` (``--msg-dir``), a folder of ``.msg`` (and ``.idl``) files laid out
in any of these ways:

- ``MSG_DIR/my_pkg/msg/Foo.msg`` (a workspace ``src`` folder or a copy of it), or
  ``MSG_DIR/my_pkg/Foo.msg``: the package is the folder above ``msg``, or the file's folder;
- ``MSG_DIR`` is a package (``MSG_DIR/msg/Foo.msg``) or its ``msg`` folder
  (``.../my_pkg/msg/Foo.msg``);
- flat files ``MSG_DIR/Foo.msg`` (folder not named ``msg``): ``Foo`` is taken to belong to
  every package of the bag whose types have no definition (so ``ActuatorControl.msg``
  defines ``mavros_msgs/msg/ActuatorControl`` for a bag with that type);
- ``.idl`` files anywhere below ``MSG_DIR`` (they name their own modules).

Definitions embedded in the bag win over ``--msg-dir``, which wins over the default store.
A message type that none of them defines is a :class:`LogError` when its topic is read.
"""

from __future__ import annotations

import shutil
import struct
import tempfile
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path, PurePath
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from dnnmrft_cli.logs.base import LogError, LogReader, MissingDefinitionError, Source, TopicInfo
from dnnmrft_cli.logs.bulk_decode import field_kind
from dnnmrft_cli.logs.fields import transform_columns
from dnnmrft_cli.logs.registry import check_not_lfs_pointer
from dnnmrft_cli.logs.ros_native import NativeLog
from dnnmrft_cli.logs.ros_types import (
    MISSING_HINT,
    check_options,
    default_typestore,
    missing_definition,
    one_line,
    reason,
    register_missing,
    type_has_field,
)

if TYPE_CHECKING:
    from rosbags.highlevel import AnyReader
    from rosbags.typesys.store import Typestore

__all__ = [
    "RosbagReader",
    "mcap_index_spans",
]

#: ROS2 bag compression modes whose MCAP storage the package reads itself.
NATIVE_MODES = frozenset({"none", "file", "storage"})
def _link_with_suffix(path: Path, suffix: str) -> tuple[Path, Path | None]:
    """``path`` itself when it has ``suffix``; else a symlink with that suffix in a temp dir.

    ``rosbags`` picks its ROS1/ROS2 and storage readers from the name; formats here are
    detected from the content, so a bag renamed to ``.csv`` (or a ROS2 bag folder named
    ``*.bag``) must still open.
    """
    if path.is_dir():
        if path.suffix != ".bag":
            return path, None
        suffix = ""  # rosbags takes a folder named *.bag for a ROS1 file
    elif path.suffix == suffix:
        return path, None
    folder = Path(tempfile.mkdtemp(prefix="dnnmrft-log-"))
    link = folder / f"log{suffix}"
    try:
        link.symlink_to(path.resolve())
    except OSError as err:
        shutil.rmtree(folder, ignore_errors=True)
        why = one_line(err)
        need = f"a name ending in {suffix}" if suffix else "a name not ending in .bag"
        msg = f"{path}: rosbags needs {need} for this bag; rename it ({why})"
        raise LogError(msg) from None
    return link, folder


@dataclass
class RosbagReader(LogReader):
    """ROS1 ``.bag`` files and ROS2 bag directories (and ``ros2`` single-file MCAP).

    ROS1 bags, plain MCAP files and ROS2 bags with MCAP storage (uncompressed or
    compressed per file) are read by the package's own record readers and decoded in
    bulk (:mod:`dnnmrft_cli.logs.ros_native`); ROS2 sqlite3 bags and MCAP storage
    compressed per message go through ``rosbags``' ``AnyReader``.

    Options: ``format`` (``rosbag1``, ``rosbag2`` or ``mcap``; set by the registry),
    ``msg_dir`` (folder of ``.msg`` files), ``typestore`` (default store name).
    """

    format: ClassVar[str] = "rosbag"
    _reader: AnyReader | None = field(default=None, init=False, repr=False)
    _native: NativeLog | None = field(default=None, init=False, repr=False)
    _typestore: Typestore | None = field(default=None, init=False, repr=False)
    _tmp: Path | None = field(default=None, init=False, repr=False)
    _types: dict[str, set[str]] = field(default_factory=dict, init=False, repr=False)
    _spans: dict[str, tuple[int, int]] = field(default_factory=dict, init=False, repr=False)
    _counts: dict[str, int] = field(default_factory=dict, init=False, repr=False)

    @property
    def kind(self) -> str:
        """``rosbag1``, ``rosbag2`` or ``mcap`` (from the options, else from the path)."""
        name = self.options.get("format")
        if name in {"rosbag1", "rosbag2", "mcap"}:
            return str(name)
        return "rosbag2" if self.path.is_dir() else "rosbag1"

    @property
    def is_ros1(self) -> bool:
        """True for a ROS1 bag (ROS1 serialisation)."""
        return self.kind == "rosbag1"

    @property
    def native(self) -> bool:
        """True when the log is read by the package's own record readers."""
        return self._native is not None

    def open(self) -> None:
        """Open the bag, build its type store and index its topics."""
        if self._typestore is not None:
            return
        check_options(self.options)
        if not self.path.exists():
            msg = f"{self.path}: no such file or directory"
            raise LogError(msg)
        if self.kind == "rosbag2" and not (self.path / "metadata.yaml").is_file():
            msg = f"{self.path} is not a ROS2 bag directory (it has no metadata.yaml)"
            raise LogError(msg)
        try:
            if self.kind == "rosbag2":
                self._open_rosbag2()
            else:
                self._open_native([self.path])
        except LogError as err:
            self.close()
            if str(err).startswith(str(self.path)):
                raise
            raise self._error(err) from None
        ros = "ros1" if self.is_ros1 else "ros2"
        types = {t for found in self._types.values() for t in found}
        try:
            register_missing(self._require(), types, ros, self.options)
        except LogError:
            self.close()
            raise

    def _open_native(self, paths: list[Path]) -> None:
        from rosbags.typesys import Stores, TypesysError, get_typestore

        store = get_typestore(Stores.EMPTY)
        try:
            if self.is_ros1:
                native = NativeLog.ros1_bag(paths[0], store)
            else:
                native = NativeLog.mcap_files(paths, store)
        except TypesysError as err:
            msg = f"bad message definitions ({one_line(err)})"
            raise LogError(msg) from None
        self._native, self._typestore = native, store
        self._types, self._counts, self._spans = native.topic_types(), native.counts, native.spans

    def _open_rosbag2(self) -> None:
        """A ROS2 bag: MCAP storage natively where it can be; else ``rosbags``."""
        meta = _bag_metadata(self.path)
        storage = meta.get("storage_identifier")
        mode = str(meta.get("compression_mode") or "none").lower()
        names = meta.get("relative_file_paths") or []
        files = [self.path / PurePath(str(name)).name for name in names]
        for file in files:
            if file.is_file():
                check_not_lfs_pointer(file)
        if storage == "mcap" and mode in NATIVE_MODES and files and all(f.is_file() for f in files):
            if mode == "file":
                self._tmp = Path(tempfile.mkdtemp(prefix="dnnmrft-log-"))
                files = [_unzstd(f, self._tmp) for f in files]
            self._open_native(files)
            return
        self._open_anyreader()
        if storage == "sqlite3" and mode in NATIVE_MODES - {"storage"} and files:
            self._open_sqlite(files, compressed=mode == "file")
        elif storage == "sqlite3":
            self._spans = _sqlite_spans(files)
        elif storage == "mcap":
            self._spans = _mcap_spans(files)

    def _open_sqlite(self, files: list[Path], *, compressed: bool) -> None:
        """sqlite3 storage read with SQL, with the type store rosbags built from the bag."""
        reader = self._reader
        if reader is None:  # pragma: no cover - opened just before
            return
        if compressed:
            folder = self._tmp or Path(tempfile.mkdtemp(prefix="dnnmrft-log-"))
            self._tmp = folder
            files = [_unzstd(f, folder) for f in files]
        native = NativeLog.sqlite_files(files, reader.typestore)
        self._native = native
        self._types, self._counts, self._spans = native.topic_types(), native.counts, native.spans

    def _open_anyreader(self) -> None:
        from rosbags.highlevel import AnyReader

        target, self._tmp = _link_with_suffix(self.path, ".mcap")
        try:
            reader = AnyReader([target], default_typestore=default_typestore("ros2", self.options))
            reader.open()
        except Exception as err:  # noqa: BLE001 - corrupt input can raise anything from the parsers
            raise self._error(err) from None
        self._reader, self._typestore = reader, reader.typestore
        for name, info in reader.topics.items():
            self._types[name] = {c.msgtype for c in info.connections}
            self._counts[name] = int(info.msgcount)

    def _error(self, err: BaseException) -> LogError:
        what = {"rosbag1": "ROS1 bag", "rosbag2": "ROS2 bag", "mcap": "MCAP file"}[self.kind]
        why = reason(err)
        if "no type definitions" in why:
            msg = f"{self.path}: it embeds no message definitions; {MISSING_HINT}"
            return MissingDefinitionError(msg)
        return LogError(f"{self.path}: cannot read the {what} (truncated or corrupt?): {why}")

    def close(self) -> None:
        """Close the bag (and remove temporary files)."""
        reader, self._reader = self._reader, None
        native, self._native = self._native, None
        self._typestore = None
        try:
            if reader is not None:
                reader.close()
            if native is not None:
                native.close()
        finally:
            if self._tmp is not None:
                shutil.rmtree(self._tmp, ignore_errors=True)
                self._tmp = None

    def _require(self) -> Typestore:
        if self._typestore is None:
            msg = f"{self.path}: the reader is not open"
            raise LogError(msg)
        return self._typestore

    def topics(self) -> list[TopicInfo]:
        """Every topic with its type, message count and mean rate."""
        self._require()
        out = []
        for name, types in sorted(self._types.items()):
            count = self._counts.get(name, 0)
            first, last = self._spans.get(name, self._whole_span())
            rate = (count - 1) / ((last - first) * 1e-9) if count > 1 and last > first else 0.0
            out.append(TopicInfo(name, ",".join(sorted(types)), count, rate))
        return out

    def _whole_span(self) -> tuple[int, int]:
        self._require()
        if self._spans:
            return min(s[0] for s in self._spans.values()), max(s[1] for s in self._spans.values())
        reader = self._reader
        if reader is None or reader.message_count == 0:
            return 0, 0
        return reader.start_time, max(reader.start_time, reader.end_time - 1)

    def has_field(self, topic: str, path: str) -> bool | None:
        """Whether ``topic``'s message type has ``path`` (from the type store, no reading)."""
        typestore = self._require()
        types = self._types.get(topic)
        if not types:
            return False
        answers = {type_has_field(typestore, t, path) for t in types}
        return True if answers == {True} else (False if answers == {False} else None)

    def start_ns(self) -> int:
        """Timestamp of the first message [ns] (0 for an empty bag)."""
        return self._whole_span()[0]

    def duration_s(self) -> float:
        """Time from the first to the last message [s]."""
        first, last = self._whole_span()
        return (last - first) * 1e-9

    def _check_definitions(self, topics: set[str] | None) -> None:
        typestore = self._require()
        for topic, types in sorted(self._types.items()):
            if topics is not None and topic not in topics:
                continue
            for msgtype in sorted(types):
                missing = missing_definition(typestore, msgtype)
                if missing is not None:
                    what = "" if missing == msgtype else f" (needed by {msgtype})"
                    msg = (
                        f"{self.path}: no definition of message type {missing}{what} on topic "
                        f"{topic}; {MISSING_HINT}"
                    )
                    raise MissingDefinitionError(msg)

    def messages(self, topics: set[str] | None = None) -> Iterator[tuple[str, int, Any]]:
        """Yield ``(topic, t_ns, message)`` in time order for ``topics`` (all if ``None``)."""
        typestore = self._require()
        self._check_definitions(topics)
        deserialize: Callable[[bytes | memoryview, str], object] = (
            typestore.deserialize_ros1 if self.is_ros1 else typestore.deserialize_cdr
        )
        from rosbags.serde import SerdeError

        if self._native is not None:
            try:
                for wire, t_ns, raw in self._native.messages(topics):
                    yield wire.topic, t_ns, deserialize(raw, wire.msgtype)
            except LogError as err:
                raise self._error(err) from None
            except SerdeError as err:
                raise self._error(err) from None
            return
        reader = self._reader
        if reader is None:  # pragma: no cover - one of the two is set while open
            msg = f"{self.path}: the reader is not open"
            raise LogError(msg)
        connections = [c for c in reader.connections if topics is None or c.topic in topics]
        if not connections:
            return
        try:
            for connection, t_ns, data in reader.messages(connections):
                yield connection.topic, t_ns, deserialize(data, connection.msgtype)
        except Exception as err:  # noqa: BLE001 - corrupt data can raise anything from the parsers
            raise self._error(err) from None

    def extract_sources(
        self, sources: dict[str, Source]
    ) -> dict[str, tuple[NDArray[np.int64], NDArray[np.float64]]] | None:
        """The sources of topics whose type decodes in bulk; the others are left to the stream."""
        native = self._native
        if native is None:
            return None
        plans = self._plans(sources)
        requests = {
            topic: sorted({path for _, _, plan in planned for path in plan})
            for topic, planned in plans.items()
        }
        try:
            series = native.series(requests)
        except LogError as err:
            raise self._error(err) from None
        out: dict[str, tuple[NDArray[np.int64], NDArray[np.float64]]] = {}
        for topic, planned in plans.items():
            found = series.get(topic)
            if found is None:
                continue
            stamps, values = found
            for name, source, plan in planned:
                columns: list[Any] = [values[path] for path in plan]
                try:
                    out[name] = (stamps, transform_columns(columns, source))
                except (TypeError, ValueError):
                    continue  # the stream names the value that is not a number
        return out

    def _plans(self, sources: dict[str, Source]) -> dict[str, list[tuple[str, Source, list[str]]]]:
        """Per topic of one type: the columns of each of its sources (all must have them)."""
        typestore = self._require()
        by_topic: dict[str, list[tuple[str, Source]]] = {}
        for name, source in sources.items():
            by_topic.setdefault(source.topic, []).append((name, source))
        plans: dict[str, list[tuple[str, Source, list[str]]]] = {}
        for topic, items in by_topic.items():
            types = self._types.get(topic, set())
            if len(types) != 1:
                continue
            (msgtype,) = types
            self._check_definitions({topic})
            planned = []
            for name, source in items:
                plan = _columns_plan(typestore, msgtype, source)
                if plan is None:
                    break
                planned.append((name, source, plan))
            else:
                plans[topic] = planned
        return plans


def _columns_plan(typestore: Typestore, msgtype: str, source: Source) -> list[str] | None:
    """The field paths whose columns :func:`transform_columns` takes for ``source``."""
    kind = field_kind(typestore, msgtype, source.field)
    if source.transform in {"quaternion_roll", "quaternion_pitch", "quaternion_yaw"}:
        if kind != "message":
            return None
        prefix = f"{source.field}." if source.field else ""
        paths = [prefix + part for part in "wxyz"]
        kinds = {field_kind(typestore, msgtype, path) for path in paths}
        return paths if kinds == {"number"} else None
    if kind == "number" and source.transform is None:
        return [source.field]
    if kind in {"number", "string"} and source.transform == "loop_name":
        return [source.field]
    return None


def _bag_metadata(path: Path) -> dict[str, Any]:
    """``rosbag2_bagfile_information`` of a ROS2 bag's ``metadata.yaml`` (empty when unreadable)."""
    from ruamel.yaml import YAML
    from ruamel.yaml.error import YAMLError

    try:
        info = YAML(typ="safe").load((path / "metadata.yaml").read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, YAMLError):
        return {}
    meta = info.get("rosbag2_bagfile_information") if isinstance(info, dict) else None
    return meta if isinstance(meta, dict) else {}


def _unzstd(path: Path, folder: Path) -> Path:
    """A zstd-compressed storage file decompressed into ``folder``."""
    import zstandard

    target = folder / path.with_suffix("").name
    try:
        with path.open("rb") as source, target.open("wb") as sink:
            zstandard.ZstdDecompressor().copy_stream(source, sink)
    except (OSError, zstandard.ZstdError) as err:
        msg = f"{path.name} does not decompress ({one_line(err)})"
        raise LogError(msg) from None
    return target


def _mcap_spans(files: list[Path]) -> dict[str, tuple[int, int]]:
    """Per-topic first and last log time of MCAP storage files (message indexes, records)."""
    from dnnmrft_cli.logs.mcap_records import McapFile

    spans: dict[str, tuple[int, int]] = {}
    for path in files:
        try:
            log = McapFile(path)
        except LogError:
            continue  # rosbags reported what it could read; rates fall back to the bag's span
        try:
            for ident, (first, last) in log.spans.items():
                channel = log.channels.get(ident)
                if channel is None:
                    continue
                old = spans.get(channel.topic, (first, last))
                spans[channel.topic] = (min(first, old[0]), max(last, old[1]))
        finally:
            log.close()
    return spans


def mcap_index_spans(path: Path, chunks: Iterable[dict[int, int]]) -> dict[int, tuple[int, int]]:
    """First and last ``log_time`` per channel from an MCAP file's message index records.

    ``chunks`` are the chunk indexes' ``message_index_offsets`` (channel -> file offset of
    its MessageIndex record: opcode 0x07, length, channel id, then ``(log_time, offset)``
    pairs). Reads 16 bytes per message, not the messages. :class:`LogError` where an
    offset does not hold a message index.
    """
    spans: dict[int, tuple[int, int]] = {}
    size = path.stat().st_size
    with path.open("rb") as handle:
        for offsets in chunks:
            for channel_id, offset in offsets.items():
                handle.seek(offset)
                head = handle.read(15)
                if len(head) < 15 or head[0] != 0x07:
                    msg = f"{path}: no message index at offset {offset}"
                    raise LogError(msg)
                (length,) = struct.unpack_from("<I", head, 11)
                if length > size - offset - 15:
                    msg = f"{path}: the message index at offset {offset} runs past the end"
                    raise LogError(msg)
                pairs = np.frombuffer(handle.read(length), dtype="<u8")
                times = pairs[: pairs.size - pairs.size % 2 : 2]
                if times.size == 0:
                    continue
                first, last = int(times.min()), int(times.max())
                if channel_id in spans:
                    first, last = min(first, spans[channel_id][0]), max(last, spans[channel_id][1])
                spans[channel_id] = (first, last)
    return spans


def _sqlite_spans(files: list[Path]) -> dict[str, tuple[int, int]]:
    """Per-topic first and last timestamp of rosbag2 sqlite3 databases.

    rosbag2 indexes the timestamps (``timestamp_idx``): walking it from either end finds
    a topic's first and last message at once, where a ``GROUP BY`` reads every row. A
    database without that index is read with one ``GROUP BY``.
    """
    import sqlite3

    spans: dict[str, tuple[int, int]] = {}
    query = (
        "SELECT timestamp FROM messages INDEXED BY timestamp_idx WHERE topic_id = ? "
        "ORDER BY timestamp {} LIMIT 1"
    )
    for path in files:
        try:
            connection = sqlite3.connect(f"{path.resolve().as_uri()}?mode=ro", uri=True)
        except sqlite3.Error:
            continue
        try:
            topics = list(connection.execute("SELECT id, name FROM topics"))
            found: list[tuple[str, int, int]] = []
            try:
                for ident, name in topics:
                    head = list(connection.execute(query.format("ASC"), (ident,)))
                    tail = list(connection.execute(query.format("DESC"), (ident,)))
                    if head and tail:
                        found.append((name, int(head[0][0]), int(tail[0][0])))
            except sqlite3.OperationalError:  # no timestamp index (another writer)
                names = dict(topics)
                rows = connection.execute(
                    "SELECT topic_id, MIN(timestamp), MAX(timestamp) FROM messages "
                    "GROUP BY topic_id"
                )
                found = [
                    (names[i], int(a), int(b)) for i, a, b in rows if i in names and a is not None
                ]
        except sqlite3.Error:
            continue  # rosbags reported what it could read; rates fall back to the bag's span
        finally:
            connection.close()
        for name, first, last in found:
            old = spans.get(name, (first, last))
            spans[name] = (min(first, old[0]), max(last, old[1]))
    return spans
