"""A ``dnnmrft tune`` result file given by the user (``--gains``), read back as a Tuning.

A lateral tuning holds the gains of its loop and, under ``inner``, those of the inner
loop beneath; :meth:`~dnnmrft_cli.tuning.results.Tuning.gains_of` gives either by loop
name.
"""

from __future__ import annotations

from pathlib import Path

from dnnmrft_cli.errors import UnknownLoopError
from dnnmrft_cli.json_files import read_json_object
from dnnmrft_cli.loops import find_loop
from dnnmrft_cli.tuning.results import Tuning

__all__ = ["read_tuning_file"]


def read_tuning_file(path: str | Path) -> Tuning:
    """The :class:`Tuning` in ``path`` (bounded read, schema, fields and loop checked)."""
    p = Path(path)
    tuning = Tuning.from_dict(read_json_object(p, "gains file"), where=f"gains file {p}")
    if find_loop(tuning.loop) is None:
        msg = f"gains file {p}: unknown loop {tuning.loop!r}"
        raise UnknownLoopError(msg)
    return tuning
