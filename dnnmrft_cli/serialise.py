"""One serialiser for every result object: frozen dataclass -> JSON-ready dict, and back.

Result objects are frozen dataclasses that derive from :class:`Result`.

Writing: ``to_dict()`` walks the fields recursively: nested results, other dataclasses,
mappings, sequences, numpy arrays and scalars, paths and enums. This is the one place
where a non-finite float is encoded: NaN becomes ``None`` (JSON ``null``), +inf and -inf
the strings ``"Infinity"`` and ``"-Infinity"`` (the protobuf JSON convention), so that
"no value" and "unbounded" stay apart in strict JSON. A field whose metadata holds
``{"json": False}`` is left out (bulky arrays kept for plots); a class with a ``SCHEMA``
puts ``"schema": SCHEMA`` first.

Reading: ``Type.from_dict(obj, where)`` is the inverse. It walks the fields' type hints
(nested results and dataclasses, ``tuple[X, ...]``, mappings, ``X | None``, unions of
result types, ``Literal``, enums, numbers, strings, numpy arrays), checks the schema and
every field, and raises one error kind, :class:`~dnnmrft_cli.errors.ResultFormatError`,
whose message names ``where`` (the file) and the field path. A boolean is never a number
(``true`` is no 1), an integer key is ASCII digits. A class refuses values in its own
``__post_init__``; an error it raises with a ``field`` attribute naming one of its fields
is reported at that field (``field process.K: gain K must lie in ...``). What is written
comes back: ``Type.from_dict(r.to_dict()).to_dict() == r.to_dict()`` (NaN compared as NaN). A field
that is not written is filled by its default (each class documents which); a key that is
no field (a derived value a custom ``to_dict`` adds) is ignored.

>>> from dataclasses import dataclass
>>> @dataclass(frozen=True)
... class Demo(Result):
...     SCHEMA = "demo/1"
...     gain: float
...     margin: float
>>> Demo(2.0, float("inf")).to_dict()
{'schema': 'demo/1', 'gain': 2.0, 'margin': 'Infinity'}
>>> Demo.from_dict({"schema": "demo/1", "gain": 2, "margin": None})
Demo(gain=2.0, margin=nan)
>>> Demo.from_dict({"schema": "demo/1", "gain": "abc", "margin": 1.0}, "demo.json")
Traceback (most recent call last):
...
dnnmrft_cli.errors.ResultFormatError: demo.json: field gain: expected a number, got "abc"
"""

from __future__ import annotations

import collections.abc
import dataclasses
import enum
import functools
import json
import math
import re
import types
import typing
from collections.abc import Mapping
from pathlib import PurePath
from typing import Any, ClassVar, Literal, NoReturn, Self, TypeVar, Union

import numpy as np

from dnnmrft_cli.errors import DnnMrftError, ResultFormatError

__all__ = ["INFINITY", "NEG_INFINITY", "Result", "jsonable", "to_json"]

#: How +inf is written (JSON has no infinity; the protobuf JSON convention).
INFINITY = "Infinity"
#: How -inf is written.
NEG_INFINITY = "-Infinity"
#: The strings a float field reads as a non-finite value ("NaN" is accepted, not written).
_NON_FINITE = {INFINITY: math.inf, NEG_INFINITY: -math.inf, "NaN": math.nan}


def _float(value: float) -> float | str | None:
    """A float as JSON: itself when finite, ``None`` for NaN, a string for +-inf."""
    if math.isfinite(value):
        return value
    if math.isnan(value):
        return None
    return INFINITY if value > 0 else NEG_INFINITY


def jsonable(value: object) -> Any:  # noqa: ANN401, C901, PLR0911, PLR0912 (one case per type)
    """``value`` as plain JSON types: NaN as ``None``, +-inf as ``"Infinity"``/``"-Infinity"``."""
    if value is None or isinstance(value, bool | str):
        return value
    if isinstance(value, int):
        return value
    if isinstance(value, float):
        return _float(value)
    if isinstance(value, Result):
        return value.to_dict()
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return _fields(value)
    if isinstance(value, np.ndarray):
        return jsonable(value.tolist())
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.floating):
        return jsonable(float(value))
    if isinstance(value, enum.Enum):
        return jsonable(value.value)
    if isinstance(value, PurePath):
        return str(value)
    if isinstance(value, Mapping):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple | set | frozenset):
        return [jsonable(v) for v in value]
    msg = f"cannot serialise a {type(value).__name__} to JSON"
    raise TypeError(msg)


def _fields(obj: Any) -> dict[str, Any]:  # noqa: ANN401 (any dataclass instance)
    out: dict[str, Any] = {}
    schema = getattr(obj, "SCHEMA", None)
    if schema is not None:
        out["schema"] = schema
    for field in dataclasses.fields(obj):
        if field.metadata.get("json", True):
            out[field.name] = jsonable(getattr(obj, field.name))
    return out


def to_json(value: object, indent: int | None = 2) -> str:
    """``value`` as strict JSON text (no NaN or Infinity literals)."""
    return json.dumps(jsonable(value), indent=indent, allow_nan=False)


# --------------------------------------------------------------------------- reading


@dataclasses.dataclass(frozen=True)
class _At:
    """Where a value is being read: the file (or what) and the field path in it."""

    where: str
    path: str = ""

    def field(self, name: str) -> _At:
        return _At(self.where, f"{self.path}.{name}" if self.path else name)

    def index(self, i: int) -> _At:
        return _At(self.where, f"{self.path}[{i}]")

    def fail(self, text: str) -> NoReturn:
        """Raise the one error kind for the value here."""
        msg = f"{self.where}: field {self.path}: {text}" if self.path else f"{self.where}: {text}"
        raise ResultFormatError(msg)


#: A mapping key read as an integer: ASCII digits, a sign at most (``int()`` takes more).
_INT_KEY = re.compile(r"-?[0-9]{1,18}")


def _show(value: object) -> str:
    """``value`` as it appears in the JSON, shortened."""
    try:
        text = json.dumps(value)
    except (TypeError, ValueError):
        text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _got(value: object) -> str:
    return f"got {_show(value)}"


@functools.cache
def _hints(cls: type) -> dict[str, Any]:
    """The resolved type hints of a dataclass's fields (a bug, not user input, if not)."""
    try:
        return typing.get_type_hints(cls)
    except NameError as err:  # an annotation only imported under TYPE_CHECKING
        msg = f"the fields of {cls.__qualname__} cannot be read: {err}"
        raise TypeError(msg) from err


def _describe(tp: Any) -> str:  # noqa: ANN401, PLR0911 (any type hint)
    """What a value of type ``tp`` looks like in JSON, for an error message."""
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if origin in (Union, types.UnionType):
        arms = [a for a in args if a is not type(None)]
        text = " or ".join(_describe(a) for a in arms)
        return f"{text} or null" if len(arms) < len(args) else text
    if origin is Literal:
        return "one of " + ", ".join(_show(a) for a in args)
    if origin is np.ndarray or tp is np.ndarray:
        return "a list of numbers"
    if origin is not None:
        return "an object" if _is_mapping(origin) else "a list"
    if tp is bool:
        return "true or false"
    if isinstance(tp, type) and issubclass(tp, int | np.integer):
        return "an integer"
    if isinstance(tp, type) and issubclass(tp, float | np.floating):
        return "a number"
    if tp is str or (isinstance(tp, type) and issubclass(tp, PurePath)):
        return "a string"
    if isinstance(tp, type) and dataclasses.is_dataclass(tp):
        return f"a {tp.__name__} object"
    return getattr(tp, "__name__", str(tp))


def _is_mapping(origin: Any) -> bool:  # noqa: ANN401 (any type origin)
    return isinstance(origin, type) and issubclass(origin, collections.abc.Mapping)


def _read_float(value: object, at: _At) -> float:
    if isinstance(value, str) and value in _NON_FINITE:
        return _NON_FINITE[value]
    if value is None:
        return math.nan
    if isinstance(value, bool) or not isinstance(value, int | float):
        at.fail(f"expected a number, {_got(value)}")
    try:
        return float(value)
    except OverflowError:  # an integer of over 308 digits
        at.fail("expected a number, got an integer beyond the range of a float (1.8e308)")


def _read_int(value: object, at: _At) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        at.fail(f"expected an integer, {_got(value)}")
    return value


def _read_bool(value: object, at: _At) -> bool:
    if not isinstance(value, bool):
        at.fail(f"expected true or false, {_got(value)}")
    return value


def _read_str(value: object, at: _At) -> str:
    if not isinstance(value, str):
        at.fail(f"expected a string, {_got(value)}")
    return value


def _array_dtype(tp: Any) -> type:  # noqa: ANN401 (an NDArray hint)
    """The scalar type of an ``NDArray[...]`` hint (float, int or bool; float by default)."""
    args = typing.get_args(tp)
    scalar = typing.get_args(args[1])[0] if len(args) == 2 and typing.get_args(args[1]) else float
    if isinstance(scalar, type) and issubclass(scalar, np.bool_ | bool):
        return bool
    if isinstance(scalar, type) and issubclass(scalar, np.integer | int) and scalar is not bool:
        return int
    return float


def _read_array(tp: Any, value: object, at: _At) -> np.ndarray[Any, Any]:  # noqa: ANN401
    kind = _array_dtype(tp)
    element = {float: _read_float, int: _read_int, bool: _read_bool}[kind]

    def tree(item: object, here: _At) -> object:
        if isinstance(item, list):
            return [tree(v, here.index(i)) for i, v in enumerate(item)]
        return element(item, here)

    try:
        return np.asarray(tree(value, at), dtype=kind)
    except ValueError:
        at.fail("expected a rectangular list of numbers (rows of one length)")


def _read_union(tp: Any, value: object, at: _At) -> Any:  # noqa: ANN401 (any union)
    args = typing.get_args(tp)
    if value is None and type(None) in args:
        return None
    arms = [a for a in args if a is not type(None)]
    if len(arms) == 1:
        return _read(arms[0], value, at)
    if isinstance(value, Mapping):
        claimed = [a for a in arms if _claims(a, value)]
        if len(claimed) == 1:
            return _read(claimed[0], value, at)
        arms = claimed or arms
    if isinstance(value, list):
        lists = [a for a in arms if _is_list_type(a)]
        if len(lists) == 1:  # the one arm a list can be: its error names the bad item
            return _read(lists[0], value, at)
    for arm in arms[:-1]:
        try:
            return _read(arm, value, at)
        except ResultFormatError:
            continue
    try:
        return _read(arms[-1], value, at)
    except ResultFormatError:
        at.fail(f"expected {_describe(tp)}, {_got(value)}")


def _is_list_type(tp: Any) -> bool:  # noqa: ANN401 (any type hint)
    """Whether a ``tp`` is written as a JSON list (an array, tuple, list or set)."""
    origin = typing.get_origin(tp) or tp
    if origin is np.ndarray or origin in (collections.abc.Sequence, collections.abc.Set):
        return True
    return isinstance(origin, type) and issubclass(origin, list | tuple | set | frozenset)


def _claims(tp: Any, value: Mapping[str, Any]) -> bool:  # noqa: ANN401 (any type hint)
    """Whether ``value`` may be a ``tp`` (a union's arms are picked by this)."""
    cls = typing.get_origin(tp) or tp
    if isinstance(cls, type) and issubclass(cls, Result):
        return cls.claims(value)
    if isinstance(cls, type) and dataclasses.is_dataclass(cls):
        return all(name in value for name in _required(cls))
    return False


def _required(cls: type) -> list[str]:
    """The written fields of a dataclass that have no default."""
    return [
        f.name
        for f in dataclasses.fields(cls)
        if f.init
        and f.metadata.get("json", True)
        and f.default is dataclasses.MISSING
        and f.default_factory is dataclasses.MISSING
    ]


def _read_sequence(tp: Any, value: object, at: _At) -> Any:  # noqa: ANN401 (a list type)
    origin, args = typing.get_origin(tp) or tp, typing.get_args(tp)
    if not isinstance(value, list):
        at.fail(f"expected a list, {_got(value)}")
    if origin is tuple and args and not (len(args) == 2 and args[1] is Ellipsis):
        if len(value) != len(args):
            at.fail(f"expected a list of {len(args)} items, got {len(value)}")
        return tuple(
            _read(a, v, at.index(i)) for i, (a, v) in enumerate(zip(args, value, strict=True))
        )
    item = args[0] if args else Any
    items = [_read(item, v, at.index(i)) for i, v in enumerate(value)]
    if origin is list:
        return items
    if origin in (set, frozenset, collections.abc.Set):
        return frozenset(items) if origin is not set else set(items)
    return tuple(items)


def _read_mapping(tp: Any, value: object, at: _At) -> dict[Any, Any]:  # noqa: ANN401
    args = typing.get_args(tp)
    key_type, item_type = args if len(args) == 2 else (str, Any)
    if not isinstance(value, Mapping):
        at.fail(f"expected an object, {_got(value)}")
    out: dict[Any, Any] = {}
    for key, item in value.items():
        here = at.field(str(key))
        if key_type is int:
            if not isinstance(key, str) or not _INT_KEY.fullmatch(key):
                here.fail("expected an integer key")
            name: Any = int(key)
        elif key_type in (str, Any):
            name = key
        else:
            name = _read(key_type, key, here)
        out[name] = _read(item_type, item, here)
    return out


def _read(tp: Any, value: object, at: _At) -> Any:  # noqa: ANN401, C901, PLR0911, PLR0912
    """``value`` (plain JSON) as a ``tp``; :class:`ResultFormatError` at ``at`` otherwise."""
    if tp is Any or tp is object:
        return value
    if isinstance(tp, TypeVar):
        bound = tp.__bound__ or (Union[tp.__constraints__] if tp.__constraints__ else Any)  # noqa: UP007
        return _read(bound, value, at)
    origin = typing.get_origin(tp)
    if origin is typing.Annotated:
        return _read(typing.get_args(tp)[0], value, at)
    if origin in (Union, types.UnionType):
        return _read_union(tp, value, at)
    if origin is Literal:
        for option in typing.get_args(tp):
            if value == option and type(value) is type(option):
                return option
        at.fail(f"expected {_describe(tp)}, {_got(value)}")
    if origin is np.ndarray or tp is np.ndarray:
        return _read_array(tp, value, at)
    if origin is not None:
        if _is_mapping(origin):
            return _read_mapping(tp, value, at)
        if isinstance(origin, type) and issubclass(origin, collections.abc.Iterable):
            return _read_sequence(tp, value, at)
        if isinstance(origin, type) and dataclasses.is_dataclass(origin):
            return _read_dataclass(origin, value, at)
    if not isinstance(tp, type):
        msg = f"cannot read a value of type {tp!r}"
        raise TypeError(msg)
    if tp is bool or issubclass(tp, np.bool_):
        return _read_bool(value, at)
    if issubclass(tp, int | np.integer):
        return _read_int(value, at)
    if issubclass(tp, float | np.floating):
        return _read_float(value, at)
    if tp is str:
        return _read_str(value, at)
    if tp is type(None):
        if value is not None:
            at.fail(f"expected null, {_got(value)}")
        return None
    if issubclass(tp, enum.Enum):
        try:
            return tp(value)
        except ValueError:
            options = ", ".join(_show(m.value) for m in tp)
            at.fail(f"expected one of {options}, {_got(value)}")
    if issubclass(tp, PurePath):
        return tp(_read_str(value, at))
    if dataclasses.is_dataclass(tp):
        return _read_dataclass(tp, value, at)
    if _is_mapping(tp):
        return _read_mapping(tp, value, at)
    if issubclass(tp, list | tuple | set | frozenset):
        return _read_sequence(tp, value, at)
    msg = f"cannot read a value of type {tp.__qualname__}"
    raise TypeError(msg)


def _read_dataclass(cls: type, value: object, at: _At) -> Any:  # noqa: ANN401 (the instance)
    if not isinstance(value, Mapping):
        at.fail(f"expected {_describe(cls)}, {_got(value)}")
    data = dict(value)
    result = issubclass(cls, Result)
    if result:
        data = cls._written(cls._check_schema(data, at))  # type: ignore[attr-defined]
    hints = _hints(cls)
    values: dict[str, Any] = {}
    for f in dataclasses.fields(cls):
        if not f.init:
            continue
        if f.name in data:
            values[f.name] = _read(hints[f.name], data[f.name], at.field(f.name))
        elif (
            f.default is dataclasses.MISSING
            and f.default_factory is dataclasses.MISSING
            and f.metadata.get("json", True)
        ):
            at.field(f.name).fail("missing")
    try:
        return cls._build(values) if result else cls(**values)  # type: ignore[attr-defined]
    except ResultFormatError:
        raise
    except (DnnMrftError, ValueError) as err:
        name = getattr(err, "field", None)
        (at.field(name) if isinstance(name, str) and name in values else at).fail(str(err))


class Result:
    """Base of the package's frozen result dataclasses: ``to_dict``/``to_json`` and back.

    Subclasses may set ``SCHEMA`` (e.g. ``"dnnmrft.tuning/2"``) and ``READS`` (the
    earlier versions still read, passed through :meth:`migrate`), and override
    ``to_dict`` to add derived fields; they call :func:`jsonable` on anything they add.
    A custom ``to_dict`` that renames or drops fields is undone on reading by
    :meth:`_written` (and :meth:`_build` recomputes what is not written).
    """

    SCHEMA: ClassVar[str | None] = None
    #: Earlier schema versions :meth:`from_dict` still reads (through :meth:`migrate`).
    READS: ClassVar[tuple[str, ...]] = ()

    def to_dict(self) -> dict[str, Any]:
        """The result as a JSON-ready dict (NaN as ``None``, +-inf as strings)."""
        return _fields(self)

    def to_json(self, indent: int | None = 2) -> str:
        """The result as strict JSON text."""
        return json.dumps(self.to_dict(), indent=indent, allow_nan=False)

    @classmethod
    def from_dict(cls, obj: object, where: str = "") -> Self:
        """The result ``to_dict`` wrote (schema and every field checked).

        ``where`` names the source in errors (a file's path; the class name by default).
        :class:`~dnnmrft_cli.errors.ResultFormatError` names it and the field path on
        any field of the wrong type, missing, or refused by the class itself, and says
        which version a file of another schema version is.
        """
        return typing.cast("Self", _read_dataclass(cls, obj, _At(where or cls.__name__)))

    @classmethod
    def from_json(cls, text: str, where: str = "") -> Self:
        """:meth:`from_dict` of JSON text (invalid JSON is a ``ResultFormatError`` too)."""
        try:
            obj = json.loads(text)
        except (json.JSONDecodeError, RecursionError) as err:
            msg = f"{where or cls.__name__}: not valid JSON ({err})"
            raise ResultFormatError(msg) from err
        return cls.from_dict(obj, where)

    @classmethod
    def claims(cls, data: Mapping[str, Any]) -> bool:
        """Whether a written dict may be one of this class (picks an arm of a union).

        By default: it holds every written field without a default. A class whose dict
        carries a discriminator (a process's ``kind``) says so here.
        """
        return all(name in data for name in _required(cls))

    @classmethod
    def migrate(cls, data: dict[str, Any], schema: str) -> dict[str, Any]:
        """``data`` of the earlier version ``schema`` (one of ``READS``) as this one writes it.

        The versions raised when +-inf became distinguishable from NaN need nothing: a
        ``null`` float of the earlier version is read as NaN (it meant NaN or +-inf).
        """
        del schema
        return data

    @classmethod
    def _check_schema(cls, data: dict[str, Any], at: _At) -> dict[str, Any]:
        if cls.SCHEMA is None:
            return data
        found = data.get("schema")
        if found == cls.SCHEMA:
            return data
        if not isinstance(found, str) or found not in cls.READS:
            names = (cls.SCHEMA, *cls.READS)
            reads = " and ".join((", ".join(names[:-1]), names[-1])) if len(names) > 1 else names[0]
            if found is None:
                at.fail(f"no schema; this version of dnnmrft reads {reads}")
            if isinstance(found, str) and found.partition("/")[0] == cls.SCHEMA.partition("/")[0]:
                at.fail(f"the result is {found}; this version of dnnmrft reads {reads}")
            at.fail(f"schema {_show(found)} is not that of a {cls.__name__} ({reads})")
        return cls.migrate(data, found)

    @classmethod
    def _written(cls, data: dict[str, Any]) -> dict[str, Any]:
        """The written dict with one key per field (a custom ``to_dict`` undone)."""
        return data

    @classmethod
    def _build(cls, values: dict[str, Any]) -> Self:
        """The object from its read fields.

        A field that is not written and has no default is absent from ``values``: the
        class fills it here (recomputed, or empty), else reading it is a bug.
        """
        return cls(**values)
