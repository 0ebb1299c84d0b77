"""Bulk decoding against rosbags' own deserialisers, message by message (the oracle).

Messages of the profiles' types (and a few with arrays, sequences and odd alignments) are
drawn by hypothesis, serialised by rosbags (CDR of both byte orders, ROS1), laid out at
odd offsets of one buffer, and decoded at once; every field must equal what
``deserialize_cdr``/``deserialize_ros1`` gives for that message (NaN where it is NaN).
Damaged messages must be refused exactly where rosbags refuses them.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from rosbags.interfaces import Nodetype
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from dnnmrft_cli.logs import bulk_decode
from dnnmrft_cli.logs.base import LogError
from dnnmrft_cli.logs.bulk_decode import Payloads, Unsupported, decode_fields, field_kind
from dnnmrft_cli.logs.fields import get_field
from tests.logs.test_rosbag import MAVROS_MSGS

TYPES = [
    "geometry_msgs/msg/PoseStamped",
    "geometry_msgs/msg/Vector3Stamped",
    "geometry_msgs/msg/WrenchStamped",
    "geometry_msgs/msg/TwistStamped",
    "geometry_msgs/msg/QuaternionStamped",
    "std_msgs/msg/Float64",
    "std_msgs/msg/Float64MultiArray",
    "std_msgs/msg/UInt8",
    "std_msgs/msg/Int32",
    "std_msgs/msg/String",
    "std_msgs/msg/Bool",
    "std_msgs/msg/Empty",
    "sensor_msgs/msg/Imu",
    "mavros_msgs/msg/ActuatorControl",
    "mavros_msgs/msg/AttitudeTarget",
    "mavros_msgs/msg/PositionTarget",
    "test_msgs/msg/Odd",
]
#: A type of awkward alignments: bytes between wider numbers, sequences of numbers and
#: of messages, a string array, a fixed array of messages.
ODD = """\
uint8 a
float64 b
std_msgs/Header header
int16 c
float32[] d
uint8 e
int64[3] f
string[2] g
geometry_msgs/Point[2] h
geometry_msgs/Point[] i
bool j
float64 k
"""


def _store(ros1: bool) -> Any:
    store = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)
    types: dict[str, Any] = {}
    for name, text in {**MAVROS_MSGS, "test_msgs/msg/Odd": ODD}.items():
        types.update(get_types_from_msg(text, name))
    store.register({k: v for k, v in types.items() if k not in store.fielddefs})
    return store


STORES = {False: _store(ros1=False), True: _store(ros1=True)}
INTS = {
    "int8": (-(2**7), 2**7 - 1), "uint8": (0, 2**8 - 1), "byte": (0, 2**8 - 1),
    "char": (0, 2**8 - 1), "int16": (-(2**15), 2**15 - 1), "uint16": (0, 2**16 - 1),
    "int32": (-(2**31), 2**31 - 1), "uint32": (0, 2**32 - 1), "int64": (-(2**63), 2**63 - 1),
    "uint64": (0, 2**64 - 1),
}  # fmt: skip
NUMPY = {"byte": "uint8", "char": "uint8", "bool": "bool"}


def _base(name: str) -> st.SearchStrategy[Any]:
    if name == "string":
        return st.text(max_size=40)  # non-ASCII too: lengths are in bytes
    if name == "bool":
        return st.booleans()
    if name in {"float32", "float64"}:
        return st.floats(width=32 if name == "float32" else 64)  # NaN and inf included
    low, high = INTS[name]
    return st.integers(low, high)


def _value(store: Any, desc: Any, draw: Any) -> Any:
    kind, rest = desc
    if kind == Nodetype.NAME:
        return _message(store, rest, draw)
    if kind == Nodetype.BASE:
        value = draw(_base(rest[0]))
        if rest[0] == "byte" and not isinstance(value, bool):
            return value
        return value
    sub, size = rest
    count = size if kind == Nodetype.ARRAY else draw(st.integers(0, 3))
    items = [_value(store, sub, draw) for _ in range(count)]
    if sub[0] == Nodetype.BASE and sub[1][0] != "string":
        return np.array(items, dtype=NUMPY.get(sub[1][0], sub[1][0]))
    return items


def _message(store: Any, msgtype: str, draw: Any) -> Any:
    fields = store.fielddefs[msgtype][1]
    return store.types[msgtype](*[_value(store, desc, draw) for _, desc in fields])


def _paths(store: Any, msgtype: str, sample: Any, prefix: str = "") -> list[str]:
    """Every number and string leaf of a message (array elements by index)."""
    out = []
    for name, desc in store.fielddefs[msgtype][1]:
        path = f"{prefix}{name}"
        kind, rest = desc
        if kind == Nodetype.NAME:
            out.extend(_paths(store, rest, getattr(sample, name), f"{path}."))
        elif kind == Nodetype.BASE and name != "structure_needs_at_least_one_member":
            out.append(path)
        elif rest[0][0] == Nodetype.BASE and rest[0][1][0] != "string":
            out.extend(f"{path}[{i}]" for i in range(len(getattr(sample, name))))
    return out


@st.composite
def batches(draw: Any) -> tuple[bool, str, list[Any], list[bytes]]:
    ros1 = draw(st.booleans())
    store = STORES[ros1]
    msgtype = draw(st.sampled_from(TYPES))
    messages = [_message(store, msgtype, draw) for _ in range(draw(st.integers(1, 6)))]
    raws = []
    for message in messages:
        if ros1:
            raws.append(bytes(store.serialize_ros1(message, msgtype)))
        else:
            little = draw(st.booleans())
            raws.append(bytes(store.serialize_cdr(message, msgtype, little_endian=little)))
    return ros1, msgtype, messages, raws


def _layout(raws: list[bytes], gaps: list[int]) -> Payloads:
    """The messages in one buffer, each after a gap (odd starts test unaligned reads)."""
    data, starts = bytearray(), []
    for raw, gap in zip(raws, gaps, strict=True):
        data += b"\xee" * gap
        starts.append(len(data))
        data += raw
    sizes = [len(raw) for raw in raws]
    return Payloads(
        np.frombuffer(bytes(data), dtype=np.uint8),
        np.array(starts, dtype=np.int64),
        np.array(sizes, dtype=np.int64),
    )


def _same(got: Any, want: list[Any]) -> None:
    if isinstance(got, list):
        assert got == want
    else:
        np.testing.assert_array_equal(got, np.array(want, dtype=float))


def _oracle(store: Any, msgtype: str, raw: bytes, *, ros1: bool) -> Any:
    return store.deserialize_ros1(raw, msgtype) if ros1 else store.deserialize_cdr(raw, msgtype)


@pytest.mark.slow
@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(batch=batches(), gaps=st.lists(st.integers(0, 7), min_size=6, max_size=6))
def test_every_field_equals_rosbags(batch: tuple[bool, str, list[Any], list[bytes]], gaps: list[int]) -> None:
    ros1, msgtype, _, raws = batch
    store = STORES[ros1]
    decoded = [_oracle(store, msgtype, raw, ros1=ros1) for raw in raws]
    common = set.intersection(*(set(_paths(store, msgtype, m)) for m in decoded))
    paths = sorted(common) or []
    payloads = _layout(raws, gaps[: len(raws)])
    got = decode_fields(store, msgtype, payloads, paths, ros1=ros1)
    for path in paths:
        _same(got[path], [_plain(get_field(m, path)) for m in decoded])


def _plain(value: Any) -> Any:
    return value if isinstance(value, str) else float(value)


@pytest.mark.slow
@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(batch=batches(), data=st.data())
def test_damaged_messages_refused_where_rosbags_refuses(
    batch: tuple[bool, str, list[Any], list[bytes]], data: Any
) -> None:
    ros1, msgtype, messages, raws = batch
    store = STORES[ros1]
    victim = data.draw(st.integers(0, len(raws) - 1))
    raw = bytearray(raws[victim])
    how = data.draw(st.sampled_from(["cut", "flip", "grow"]))
    if how == "cut" and raw:
        del raw[data.draw(st.integers(0, len(raw) - 1)) :]
    elif how == "flip" and raw:
        for _ in range(data.draw(st.integers(1, 4))):
            raw[data.draw(st.integers(0, len(raw) - 1))] = data.draw(st.integers(0, 255))
    else:
        raw += bytes(data.draw(st.integers(1, 9)))
    raws = [*raws[:victim], bytes(raw), *raws[victim + 1 :]]
    paths = sorted(set.intersection(*(set(_paths(store, msgtype, m)) for m in messages)))
    try:
        decoded = [_oracle(store, msgtype, r, ros1=ros1) for r in raws]
    except Exception:  # noqa: BLE001 - rosbags refuses the message: so must the bulk decoder
        with pytest.raises((LogError, Unsupported)):
            decode_fields(store, msgtype, _layout(raws, [1] * len(raws)), paths, ros1=ros1)
        return
    paths = sorted(set.intersection(*(set(_paths(store, msgtype, m)) for m in decoded)))
    try:
        got = decode_fields(store, msgtype, _layout(raws, [3] * len(raws)), paths, ros1=ros1)
    except Unsupported:
        return
    for path in paths:
        _same(got[path], [_plain(get_field(m, path)) for m in decoded])


@pytest.mark.parametrize("length", [0, 1, 2, 3, 4, 5, 7, 8, 9, 40])
@pytest.mark.parametrize("ros1", [False, True])
def test_frame_id_lengths_move_the_pose(length: int, ros1: bool) -> None:
    store = STORES[ros1]
    header = store.types["std_msgs/msg/Header"]
    stamp = store.types["builtin_interfaces/msg/Time"](sec=1, nanosec=2)
    fields = {"stamp": stamp, "frame_id": "é" * (length // 2) + "x" * (length % 2)}
    if ros1:
        fields["seq"] = 7
    vector = store.types["geometry_msgs/msg/Vector3"](x=1.5, y=float("nan"), z=-float("inf"))
    message = store.types["geometry_msgs/msg/Vector3Stamped"](header=header(**fields), vector=vector)
    msgtype = "geometry_msgs/msg/Vector3Stamped"
    raw = bytes(store.serialize_ros1(message, msgtype) if ros1 else store.serialize_cdr(message, msgtype))
    got = decode_fields(store, msgtype, _layout([raw, raw], [0, 5]), ["vector.x", "vector.y", "vector.z",
                                                                      "header.frame_id"], ros1=ros1)
    np.testing.assert_array_equal(got["vector.x"], [1.5, 1.5])
    assert np.isnan(got["vector.y"]).all()
    np.testing.assert_array_equal(got["vector.z"], [-np.inf, -np.inf])
    assert got["header.frame_id"] == [fields["frame_id"]] * 2


def test_bad_input_is_a_log_error() -> None:
    store = STORES[False]
    msgtype = "std_msgs/msg/Float64"
    good = bytes(store.serialize_cdr(store.types[msgtype](data=2.0), msgtype))
    for bad, why in [(good[:3], "too short"), (b"\x01\x01" + good[2:], "encapsulation"),
                     (good[:-2], "truncated"), (good + bytes(4), "size")]:
        with pytest.raises(LogError, match=why):
            decode_fields(store, msgtype, _layout([good, bad], [0, 0]), ["data"], ros1=False)


def test_paths_that_are_not_numbers_fall_back() -> None:
    store = STORES[False]
    msgtype = "geometry_msgs/msg/PoseStamped"
    payloads = _layout([bytes(store.serialize_cdr(store.types[msgtype](
        header=store.types["std_msgs/msg/Header"](
            stamp=store.types["builtin_interfaces/msg/Time"](sec=0, nanosec=0), frame_id=""),
        pose=store.types["geometry_msgs/msg/Pose"](
            position=store.types["geometry_msgs/msg/Point"](x=0.0, y=0.0, z=0.0),
            orientation=store.types["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0))),
        msgtype))], [0])
    for path in ["pose", "pose.orientation", "pose.nope", "nope.x"]:
        with pytest.raises(Unsupported):
            decode_fields(store, msgtype, payloads, [path], ros1=False)
    assert field_kind(store, msgtype, "pose.orientation") == "message"
    assert field_kind(store, msgtype, "header.frame_id") == "string"
    assert field_kind(store, msgtype, "pose.orientation.w") == "number"
    assert field_kind(store, msgtype, "pose.w") is None
    assert field_kind(store, "std_msgs/msg/Float64MultiArray", "data") == "array"
    with pytest.raises(Unsupported):
        decode_fields(store, "nope_msgs/msg/Nope", payloads, ["x"], ros1=False)


def test_rosbags_type_descriptions_are_what_the_decoder_reads() -> None:
    """Fails loudly when a rosbags upgrade changes the form of its type descriptions."""
    assert (Nodetype.BASE, Nodetype.NAME, Nodetype.ARRAY, Nodetype.SEQUENCE) == (
        bulk_decode._BASE, bulk_decode._NAME, bulk_decode._ARRAY, bulk_decode._SEQUENCE
    )
    store = STORES[False]
    _, fields = store.fielddefs["std_msgs/msg/Float64MultiArray"]
    assert fields[1] == ("data", (Nodetype.SEQUENCE, ((Nodetype.BASE, ("float64", 0)), 0)))
    _, fields = store.fielddefs["std_msgs/msg/Header"]
    assert fields[1] == ("frame_id", (Nodetype.BASE, ("string", 0)))
    assert isinstance(store.max_sequence_length, int)
