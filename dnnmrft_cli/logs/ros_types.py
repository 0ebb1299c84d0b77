"""ROS message types: the type stores, embedded and ``.msg`` definitions, field lookup.

What the ROS readers (``rosbag``, ``mcap_log``, the own record readers) share about
message definitions: the default ``rosbags`` type store of a ROS version, types from a
definition embedded in a log or from a folder of ``.msg``/``.idl`` files, and whether a
type (or one of its fields) is defined. A missing definition is a
:class:`~dnnmrft_cli.logs.base.MissingDefinitionError`.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Iterator
from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING, Any

from dnnmrft_cli.logs.base import LogError

if TYPE_CHECKING:
    from rosbags.interfaces.typing import Typesdict
    from rosbags.typesys.store import Typestore

__all__ = [
    "DEFAULT_STORES",
    "MISSING_HINT",
    "check_options",
    "default_typestore",
    "missing_definition",
    "one_line",
    "reason",
    "register_missing",
    "type_has_field",
    "types_from_definition",
    "types_from_msg_dir",
]

#: Default type stores for bags without embedded definitions.
DEFAULT_STORES = {"ros1": "ros1_noetic", "ros2": "ros2_humble"}
#: How a missing definition is reported (``{type}`` and ``{topic}`` are filled in).
MISSING_HINT = "give its .msg file in a message definition folder"


def one_line(err: BaseException | str) -> str:
    """The text of an error (or a message) on one line, whitespace collapsed."""
    text = str(err) if isinstance(err, str) else (str(err) or type(err).__name__)
    return " ".join(text.split())


def reason(err: BaseException) -> str:
    """A short one-line reason for a parser's exception (its type when it says nothing)."""
    text = one_line(str(err)).strip("'\" ")
    text = re.sub(r"\(['\"](.*?)['\"],\)", r"\1", text)  # rosbags wraps inner errors as ('...',)
    name = type(err).__name__
    if not text:
        return name
    if name in {"ReaderError", "AnyReaderError", "SerdeError", "McapError", "LogError"}:
        return text
    return f"{name}: {text}"


@lru_cache(maxsize=8)
def _store(name: str) -> Typestore:
    from rosbags.typesys import Stores, get_typestore

    try:
        return get_typestore(Stores(name))
    except ValueError:
        names = ", ".join(s.value for s in Stores if s.value != "empty")
        msg = f"unknown type store '{name}'; expected one of {names}"
        raise LogError(msg) from None


def default_typestore(ros: str, options: dict[str, Any]) -> Typestore:
    """The default type store for ``ros`` (``ros1``/``ros2``), or ``options["typestore"]``.

    The returned store is shared (cached): register nothing into it.
    """
    name = options.get("typestore") or DEFAULT_STORES[ros]
    return _store(str(name).lower())


def check_options(options: dict[str, Any]) -> None:
    """:class:`LogError` for a ``msg_dir`` that is not a folder or an unknown type store."""
    msg_dir = options.get("msg_dir")
    if msg_dir and not Path(msg_dir).is_dir():
        msg = f"message definition folder {msg_dir} is not a directory"
        raise LogError(msg)
    if options.get("typestore"):
        _store(str(options["typestore"]).lower())


def types_from_definition(encoding: str, data: str, msgtype: str) -> Typesdict:
    """Types from one embedded definition (``encoding`` ``msg`` or ``idl``).

    ``msg`` text may carry its dependencies after ``MSG:`` lines; ``idl`` text may hold
    several ``IDL:`` sections, as ROS2 writes them.
    """
    from rosbags.typesys import get_types_from_idl, get_types_from_msg

    if encoding == "msg":
        return get_types_from_msg(data, msgtype)
    sep = "=" * 80 + "\n"
    types: Typesdict = {}
    if data.startswith(f"{sep}IDL: "):
        for section in data.split(sep)[1:]:
            _, idl = section.split("\n", 1)
            types.update(get_types_from_idl(idl))
    else:
        types.update(get_types_from_idl(data))
    return types


def types_from_msg_dir(msg_dir: str | Path, packages: Iterable[str] = ()) -> Typesdict:
    """Every type defined by the ``.msg``/``.idl`` files below ``msg_dir``.

    ``packages`` are the packages that flat files (directly in ``msg_dir``) are assigned
    to; see the module's docstring for the layouts.
    """
    from rosbags.typesys import TypesysError, get_types_from_idl, get_types_from_msg

    root = Path(msg_dir)
    if not root.is_dir():
        msg = f"message definition folder {root} is not a directory"
        raise LogError(msg)
    flat_packages = sorted(set(packages))
    types: Typesdict = {}
    for file in sorted(root.rglob("*.msg")):
        if file.parent == root and root.name != "msg":
            owners = flat_packages
        elif file.parent.name == "msg":
            owners = [file.parent.parent.name]
        else:
            owners = [file.parent.name]
        text = _read_text(file)
        for package in owners:
            try:
                types.update(get_types_from_msg(text, f"{package}/msg/{file.stem}"))
            except TypesysError as err:
                msg = f"{file}: not a valid .msg definition ({one_line(err)})"
                raise LogError(msg) from None
    for file in sorted(root.rglob("*.idl")):
        try:
            types.update(get_types_from_idl(_read_text(file)))
        except TypesysError as err:
            msg = f"{file}: not a valid .idl definition ({one_line(err)})"
            raise LogError(msg) from None
    return types


def _read_text(file: Path) -> str:
    try:
        return file.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as err:
        msg = f"cannot read {file}: {one_line(err)}"
        raise LogError(msg) from None


def _dependencies(desc: Any) -> Iterator[str]:
    """Type names a field description refers to."""
    from rosbags.interfaces import Nodetype

    kind, rest = desc
    if kind == Nodetype.NAME:
        yield rest
    elif kind in {Nodetype.ARRAY, Nodetype.SEQUENCE}:
        yield from _dependencies(rest[0])


def missing_definition(typestore: Typestore, msgtype: str) -> str | None:
    """The first type needed by ``msgtype`` (itself or a field's) without a definition."""
    seen: set[str] = set()
    todo = [msgtype]
    while todo:
        name = todo.pop()
        if name in seen:
            continue
        seen.add(name)
        definition = typestore.fielddefs.get(name)
        if definition is None:
            return name
        for _, desc in definition[1]:
            todo.extend(_dependencies(desc))
    return None


def type_has_field(typestore: Typestore, msgtype: str, path: str) -> bool | None:
    """Whether messages of ``msgtype`` have the field ``path`` (``None``: type unknown).

    ``path`` is a :func:`~dnnmrft_cli.logs.fields.get_field` path: dotted names and ``[i]``
    indices (into fixed arrays and sequences; a sequence's length is not known here).
    """
    from rosbags.interfaces import Nodetype

    desc: Any = (Nodetype.NAME, msgtype)
    for part in path.split(".") if path else []:
        match = _PATH_PART.match(part)
        if match is None:
            return False
        name, indices = match.group(1), match.group(2)
        if name:
            desc = _member_desc(typestore, desc, name)
            if desc is None or desc is False:
                return desc
        for index in re.findall(r"\[(\d+)\]", indices):
            desc = _element_desc(desc, int(index))
            if desc is False:
                return False
    return True


def _member_desc(typestore: Typestore, desc: Any, name: str) -> Any:
    """The description of field ``name`` of a message type: ``False`` none, ``None`` unknown."""
    from rosbags.interfaces import Nodetype

    if desc[0] != Nodetype.NAME:
        return False
    definition = typestore.fielddefs.get(desc[1])
    if definition is None:
        return None
    return dict(definition[1]).get(name, False)


def _element_desc(desc: Any, index: int) -> Any:
    """The element description of an array or sequence (``False`` where ``[index]`` fails)."""
    from rosbags.interfaces import Nodetype

    if desc[0] not in {Nodetype.ARRAY, Nodetype.SEQUENCE}:
        return False
    element, size = desc[1]
    return False if desc[0] == Nodetype.ARRAY and index >= size else element


_PATH_PART = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)?((?:\[\d+\])*)$")


def register_missing(
    typestore: Typestore, msgtypes: Iterable[str], ros: str, options: dict[str, Any]
) -> None:
    """Complete ``typestore`` for ``msgtypes`` from ``--msg-dir`` and the default store.

    Only types the store lacks are added (what the bag embeds is kept).
    """
    from rosbags.typesys import TypesysError

    needed = {t for t in msgtypes if missing_definition(typestore, t) is not None}
    if not needed:
        return
    pool: Typesdict = dict(default_typestore(ros, options).fielddefs)
    if options.get("msg_dir"):
        packages = {t.split("/", 1)[0] for t in needed}
        pool.update(types_from_msg_dir(options["msg_dir"], packages))
    extra = {name: value for name, value in pool.items() if name not in typestore.fielddefs}
    if not extra:
        return
    try:
        typestore.register(extra)
    except TypesysError as err:  # pragma: no cover - only names the store lacks are added
        msg = f"cannot register message definitions: {one_line(err)}"
        raise LogError(msg) from None
