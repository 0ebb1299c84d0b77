"""What a command prints besides its result: notes, warnings and progress bars (stderr).

The result (table or JSON) goes to stdout; everything here goes to stderr, so
``dnnmrft ... --json > out.json`` stays one JSON object. ``--quiet`` (every command)
drops the progress bars and the ``note:`` lines; warnings and errors stay.

Progress bars are Rich's, drawn on stderr only when it is a terminal and only once a
command has run for :data:`SHOW_AFTER_S` (a command that ends sooner draws nothing);
they are transient: they vanish when the command ends, leaving the result and the notes.
The library reports its stages through :data:`dnnmrft_cli.progress.Steps`.

Text from a log (topic, column and field names, notes, error messages that quote them)
reaches the terminal only through :func:`shown` (plain text) or :func:`markup` (text a
Rich console prints): every control character in it (ESC, BEL, a right-to-left override)
is written as its escape (:func:`dnnmrft_cli.printable.printable`), and Rich markup is
escaped too; ``note``, ``warning`` and ``error_line`` do so themselves.
"""

from __future__ import annotations

import contextlib
import sys
import threading
from collections.abc import Iterator
from typing import Any

from dnnmrft_cli.printable import printable
from dnnmrft_cli.progress import Steps

__all__ = [
    "SHOW_AFTER_S",
    "error_line",
    "markup",
    "note",
    "progress",
    "set_quiet",
    "shown",
    "warning",
]

#: A command that has run this long gets its progress bars [s].
SHOW_AFTER_S = 1.0

_state = {"quiet": False}


def set_quiet(value: bool) -> bool:
    """The ``--quiet`` option's callback: remember it for this command."""
    _state["quiet"] = bool(value)
    return value


def shown(text: object) -> str:
    """``text`` for the terminal: its control characters escaped (one line, as logged)."""
    return printable(text)


def markup(text: object) -> str:
    """``text`` for a Rich console: control characters and Rich markup escaped."""
    from rich.markup import escape

    return escape(printable(text))


def note(text: str) -> None:
    """``note: text`` on stderr, unless ``--quiet``."""
    if not _state["quiet"]:
        print(f"note: {printable(text)}", file=sys.stderr)


def warning(text: str) -> None:
    """``warning: text`` on stderr (also under ``--quiet``)."""
    print(f"warning: {printable(text)}", file=sys.stderr)


def error_line(text: object) -> None:
    """The one ``error: text`` line of a failed command on stderr."""
    print(f"error: {printable(text)}", file=sys.stderr)


class _Bars:
    """Rich progress bars fed by :data:`Steps` calls, started after a delay."""

    def __init__(self, console: Any) -> None:  # noqa: ANN401 - a rich Console
        from rich.progress import (
            BarColumn,
            MofNCompleteColumn,
            Progress,
            SpinnerColumn,
            TextColumn,
            TimeElapsedColumn,
        )

        self.progress = Progress(
            SpinnerColumn(),
            TextColumn("{task.description}"),
            BarColumn(),
            MofNCompleteColumn(),
            TimeElapsedColumn(),
            console=console,
            transient=True,
        )
        self.tasks: dict[str, Any] = {}
        self.current: str | None = None
        self.lock = threading.Lock()
        self.started = False
        self.closed = False

    def steps(self, label: str, done: int, total: int | None) -> None:
        with self.lock:
            if label != self.current and self.current is not None:
                self._finish(self.current)
            self.current = label
            task = self.tasks.get(label)
            if task is None:
                task = self.progress.add_task(markup(label), total=total)
                self.tasks[label] = task
            self.progress.update(task, completed=done, total=total)

    def _finish(self, label: str) -> None:
        task = self.progress.tasks[self.tasks[label]]
        total = task.total if task.total is not None else max(task.completed, 1)
        self.progress.update(self.tasks[label], completed=total, total=total)

    def start(self) -> None:
        with self.lock:
            if not self.closed and not self.started:
                self.progress.start()
                self.started = True

    def close(self) -> None:
        with self.lock:
            self.closed = True
            if self.started:
                self.progress.stop()


@contextlib.contextmanager
def progress() -> Iterator[Steps | None]:
    """A :data:`Steps` callback that draws bars on a terminal; ``None`` otherwise.

    ``None`` under ``--quiet`` or when stderr is not a terminal (a pipe, a file, CI).
    """
    if _state["quiet"]:
        yield None
        return
    from rich.console import Console

    console = Console(stderr=True)
    if not console.is_terminal:
        yield None
        return
    bars = _Bars(console)
    timer = threading.Timer(SHOW_AFTER_S, bars.start)
    timer.daemon = True
    timer.start()
    try:
        yield bars.steps
    finally:
        timer.cancel()
        bars.close()
