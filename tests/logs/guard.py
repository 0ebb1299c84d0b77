"""A per-case wall-clock guard for tests of readers that must end (fuzz, reproducers)."""

from __future__ import annotations

import contextlib
import signal
from collections.abc import Iterator


class CaseTimeout(BaseException):
    """A case ran past its time guard (a ``BaseException``: no ``except Exception`` eats it)."""


@contextlib.contextmanager
def time_guard(seconds: float) -> Iterator[None]:
    """Raise :class:`CaseTimeout` in the block after ``seconds`` (wall clock, ``SIGALRM``)."""

    def expire(signum: int, frame: object) -> None:
        del signum, frame
        raise CaseTimeout

    previous = signal.signal(signal.SIGALRM, expire)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)
