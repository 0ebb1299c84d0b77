"""How the simulator's kernel is compiled: numba, cached on disk where it can be.

numba caches a compiled function beside its source (``__pycache__``), else in the user's
cache folder, or in ``NUMBA_CACHE_DIR`` when that is set. Where none of them is writable
(a system-wide install run by a user without a home folder, say), ``cache=True`` makes
numba raise ``RuntimeError: cannot cache function`` when the module is imported.
:data:`CACHED` says whether caching works here (probed once, with a function of this
folder); without it the kernel is compiled on every run, and :data:`UNCACHED_NOTE` says so.

numba checks only the source file of the cached function itself. The kernel's inlined
helpers live in other modules, so :func:`guard_cache` drops the cached kernel when any of
its modules changed since it was compiled (a digest of their sources beside the cache).
"""

from __future__ import annotations

import hashlib
import pickle
from collections.abc import Callable, Sequence
from pathlib import Path
from types import ModuleType
from typing import Any

from numba import njit  # type: ignore[import-untyped]

__all__ = ["CACHED", "UNCACHED_NOTE", "guard_cache", "jit", "will_compile"]

UNCACHED_NOTE = (
    "no writable folder for numba's cache (beside the package, the user's cache folder or "
    "NUMBA_CACHE_DIR): the simulator is compiled on every run"
)


def _probe() -> None:  # pragma: no cover - never called, only decorated
    return None


def _cache_works() -> bool:
    try:
        njit(cache=True)(_probe)
    except RuntimeError:  # numba: "cannot cache function ...: no locator available"
        return False
    return True


#: Whether numba can cache the kernel on disk in this environment.
CACHED: bool = _cache_works()


def jit(**flags: Any) -> Callable[[Callable[..., Any]], Any]:  # noqa: ANN401 - numba's flags
    """``numba.njit`` with the kernel's common flags, cached where :data:`CACHED`."""
    return njit(cache=CACHED, error_model="numpy", **flags)  # type: ignore[no-any-return]


def _digest(modules: Sequence[ModuleType]) -> str:
    h = hashlib.sha256()
    for module in modules:
        h.update(Path(str(module.__file__)).read_bytes())
    return h.hexdigest()


def guard_cache(dispatcher: Any, modules: Sequence[ModuleType]) -> None:  # noqa: ANN401 - numba
    """Drop ``dispatcher``'s cached code when one of ``modules`` changed since it was cached.

    The digest of the modules' sources is kept beside the cache index; a missing or
    different digest empties the index, so numba compiles afresh (and caches again).
    """
    cache = getattr(dispatcher, "_cache", None)
    path = getattr(cache, "cache_path", None)
    if not CACHED or cache is None or path is None:
        return
    stamp = Path(path) / f"{dispatcher.py_func.__name__}.dnnmrft-sources"
    digest = _digest(modules)
    try:
        if stamp.read_text(encoding="ascii") == digest:
            return
    except OSError:
        pass
    try:
        cache.flush()
        stamp.write_text(digest, encoding="ascii")
    except OSError:  # a read-only cache: numba will not write to it either
        return


def will_compile(dispatcher: Any) -> bool:  # noqa: ANN401 - a numba dispatcher
    """Whether the next call of ``dispatcher`` compiles (no cached code for this source).

    Reads the index of the cache numba will use (``NUMBA_CACHE_DIR`` included); an index
    that is missing, of another numba or of another source counts as no cache.
    """
    if dispatcher.signatures:  # compiled in this process already
        return False
    if not CACHED:
        return True
    try:
        index = dispatcher._cache._cache_file._load_index()  # noqa: SLF001 - numba's own index
    except AttributeError:  # another numba layout (tests/sim/test_jit.py fails on it)
        return True
    except (OSError, EOFError, ValueError, pickle.UnpicklingError):  # a damaged index
        return True
    return not index
