"""One serialiser for every result object: frozen dataclass -> JSON-ready dict.

Result objects are frozen dataclasses that derive from :class:`Result`. Their
``to_dict()`` walks the fields recursively: nested results, other dataclasses,
mappings, sequences, numpy arrays and scalars, paths and enums. This is the one place
where a non-finite float (NaN, +-inf) becomes ``None`` (JSON ``null``). A field whose
metadata holds ``{"json": False}`` is left out (bulky arrays kept for plots); a class
with a ``SCHEMA`` puts ``"schema": SCHEMA`` first.

>>> from dataclasses import dataclass
>>> @dataclass(frozen=True)
... class Demo(Result):
...     SCHEMA = "demo/1"
...     gain: float
...     margin: float
>>> Demo(2.0, float("inf")).to_dict()
{'schema': 'demo/1', 'gain': 2.0, 'margin': None}
"""

from __future__ import annotations

import dataclasses
import enum
import json
import math
from collections.abc import Mapping
from pathlib import PurePath
from typing import Any, ClassVar

import numpy as np

__all__ = ["Result", "jsonable", "to_json"]


def jsonable(value: object) -> Any:  # noqa: ANN401, C901, PLR0911, PLR0912 (one case per type)
    """``value`` as plain JSON types, every non-finite float as ``None``."""
    if value is None or isinstance(value, bool | str):
        return value
    if isinstance(value, int):
        return value
    if isinstance(value, float):
        return value if math.isfinite(value) else None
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


class Result:
    """Base of the package's frozen result dataclasses: ``to_dict()`` and ``to_json()``.

    Subclasses may set ``SCHEMA`` (e.g. ``"dnnmrft.tuning/1"``) and override
    ``to_dict`` to add derived fields; they call :func:`jsonable` on anything they add.
    """

    SCHEMA: ClassVar[str | None] = None

    def to_dict(self) -> dict[str, Any]:
        """The result as a JSON-ready dict (non-finite floats as ``None``)."""
        return _fields(self)

    def to_json(self, indent: int | None = 2) -> str:
        """The result as strict JSON text."""
        return json.dumps(self.to_dict(), indent=indent, allow_nan=False)
