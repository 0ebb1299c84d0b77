"""Progress of long calls: the callback the library reports to.

A long library call (reading a big log, identifying several loops, flying a replay,
building a report, training) takes ``steps``, a :data:`Steps` callback, and calls it as
it goes: ``steps(label, done, total)`` says that ``done`` of ``total`` parts of the
stage ``label`` are finished (``total`` ``None``: a stage whose size is not known, such
as reading a log). A stage ends when ``done == total``, or when the next stage starts.
The library never draws anything; the command line turns the calls into progress bars
on stderr (``cli/output.py``), and ``None`` (the default everywhere) reports nothing.

This module imports nothing of the package, so every layer may use it.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator, Sequence
from typing import TypeVar

__all__ = ["Steps", "counted", "stage"]

#: ``steps(label, done, total)``: ``done`` of ``total`` parts of ``label`` finished.
Steps = Callable[[str, int, int | None], None]

_T = TypeVar("_T")


def stage(steps: Steps | None, label: str, done: int = 0, total: int | None = None) -> None:
    """Report ``done`` of ``total`` of ``label`` to ``steps`` (nothing when ``None``)."""
    if steps is not None:
        steps(label, done, total)


def counted(steps: Steps | None, label: str, items: Iterable[_T]) -> Iterator[_T]:
    """``items`` one by one, reporting ``label``: i of n before each, n of n at the end."""
    listed: Sequence[_T] = items if isinstance(items, Sequence) else list(items)
    total = len(listed)
    for done, item in enumerate(listed):
        stage(steps, label, done, total)
        yield item
    stage(steps, label, total, total)
