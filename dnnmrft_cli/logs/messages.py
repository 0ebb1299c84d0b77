"""ROS message objects built column-wise from field values (rosbags type stores)."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

from dnnmrft_cli.logs.base import LogError

if TYPE_CHECKING:
    from rosbags.typesys.store import Typestore

__all__ = ["ROS_VERSION", "Message", "message_objects", "ros2_schema", "typestore_for"]

#: Writable ROS format -> ROS version of its type store.
ROS_VERSION = {"bag": "ros1", "ros2-mcap": "ros2", "ros2-sqlite3": "ros2", "mcap": "ros2"}
_DTYPES = {"byte": "uint8", "char": "uint8"}
_SCALARS = (str, bytes, bool, int, float, np.generic)


class Message(NamedTuple):
    """One message to write: topic, type name, log time [ns] and the message object."""

    topic: str
    msgtype: str
    t_ns: int
    data: Any


def message_objects(
    typestore: Typestore, typename: str, columns: Mapping[str, Any], count: int
) -> list[Any]:
    """``count`` message objects of ``typename`` from columns of field values.

    Parameters
    ----------
    typestore : Typestore
        The ``rosbags`` type store the messages belong to.
    typename : str
        The message type (``geometry_msgs/msg/PoseStamped``).
    columns : Mapping[str, Any]
        Nested field tree. A leaf of a number or string field is one value for every
        message or a sequence (array) of ``count`` values. A leaf of an array or sequence
        field is a sequence of ``count`` per-message values: array-likes for fields of
        numbers or strings, lists of column trees for one message each for fields of
        messages. Fields not given are 0, ``False``, empty or zero-filled.
    count : int
        Number of messages.

    Returns
    -------
    list
        The message objects, built once each (no per-message work beyond the type's
        constructors).

    Raises
    ------
    LogError
        For a field the type lacks or a column of the wrong length.

    """
    from rosbags.interfaces import Nodetype

    _, fields = typestore.fielddefs[typename]
    unknown = sorted(set(columns) - {name for name, _ in fields})
    if unknown:
        msg = f"{typename} has no field {', '.join(unknown)}"
        raise LogError(msg)
    values: list[list[Any]] = []
    for name, (kind, rest) in fields:
        given = columns.get(name)
        if kind == Nodetype.NAME:
            assert isinstance(rest, str)  # noqa: S101 - narrows the type
            values.append(message_objects(typestore, rest, given or {}, count))
        elif kind == Nodetype.BASE:
            values.append(_column(given, str(rest[0]), count, name))
        else:
            values.append(_array_column(typestore, given, rest, count, name))
    cls: Callable[..., Any] = typestore.types[typename]
    if not values:
        return [cls() for _ in range(count)]
    return [cls(*row) for row in zip(*values, strict=True)]


def _column(given: Any, base: str, count: int, name: str) -> list[Any]:
    if given is None:
        default: Any = {"string": "", "bool": False, "float32": 0.0, "float64": 0.0}.get(base, 0)
        return [default] * count
    if isinstance(given, np.ndarray) and given.ndim == 0:
        given = given.item()
    if isinstance(given, _SCALARS):
        value = given.item() if isinstance(given, np.generic) else given
        return [value] * count
    column = given.tolist() if isinstance(given, np.ndarray) else list(given)
    if len(column) != count:
        msg = f"field {name}: {len(column)} values for {count} messages"
        raise LogError(msg)
    return column


def _array_column(typestore: Typestore, given: Any, rest: Any, count: int, name: str) -> list[Any]:
    from rosbags.interfaces import Nodetype

    (kind, sub), size = rest
    items: list[Any] = [None] * count if given is None else list(given)
    if len(items) != count:
        msg = f"field {name}: {len(items)} values for {count} messages"
        raise LogError(msg)
    if kind == Nodetype.BASE and sub[0] != "string":
        dtype = np.dtype(_DTYPES.get(sub[0], sub[0]))
        return [np.zeros(size, dtype) if v is None else np.asarray(v, dtype) for v in items]
    if kind == Nodetype.BASE:
        return [[""] * size if v is None else list(v) for v in items]
    return [
        [message_objects(typestore, sub, tree, 1)[0] for tree in (v or [{}] * size)] for v in items
    ]


def typestore_for(fmt: str) -> Typestore:
    """The (shared) type store a format is written with: ROS1 Noetic for ``bag``, else Humble.

    Register nothing into it; build a store of your own for other types.
    """
    from dnnmrft_cli.logs.ros_types import default_typestore

    return default_typestore(ROS_VERSION.get(fmt, "ros2"), {})


def ros2_schema(writer: Any, typestore: Typestore, msgtype: str) -> int:
    """Register ``msgtype``'s ``ros2msg`` schema (with its dependencies) on an MCAP writer."""
    text = typestore.generate_msgdef(msgtype, ros_version=2)[0]
    schema: int = writer.register_schema(msgtype, "ros2msg", text.encode())
    return schema
