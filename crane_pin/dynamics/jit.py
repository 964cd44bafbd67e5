"""The compiled layers: the decorator of the dynamics kernels, and the notice of their first compilation.

The hot path of each concern of the core is a numba kernel in that concern's own module (ARCHITECTURE.md): a
function decorated with :func:`kernel`, which loops over the states of a batch, so that one code path serves one
state (scipy's scalar call), a Jacobian's columns and Radau's stage batches. Pinocchio is called from Python between
the kernels, through the zero-copy views of data_views.py; a kernel never calls pinocchio.

- ``cache=True``: a kernel is compiled on its first call after an install and then loaded from numba's cache
  (``__pycache__`` beside the module; where that is read-only, numba's user-wide cache directory, or
  ``NUMBA_CACHE_DIR``).
- ``error_model="numpy"``: a division by zero gives inf or nan as numpy does, and the core's finiteness checks
  report it, rather than a ZeroDivisionError from inside a kernel.
- ``NUMBA_DISABLE_JIT=1`` runs the same kernels as plain Python (debugging; tests/test_corpus.py checks that both
  give the same x').

The first compilation costs tens of seconds of CPU time; :func:`compile_notice` says so on stderr, once per process,
with the time it took.

numba keys a cached kernel on its own source file only, not on the kernels it calls in other modules (a kernel of
forces.py inlines those of supports.py): an edit of supports.py alone would load the old compiled physics. So the
kernels of this package are keyed on one stamp, the hash of every module of crane_pin/dynamics, through cache
locators that wrap numba's own (in-tree, NUMBA_CACHE_DIR, user-wide): any change of the core recompiles all of
its kernels, once.
"""

from __future__ import annotations

import hashlib
import sys
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from functools import cache
from pathlib import Path
from typing import Any, TypeVar, cast

from numba import njit
from numba.core import caching, event

__all__ = ["compile_notice", "compiled_seconds", "kernel"]

F = TypeVar("F", bound=Callable[..., Any])


def kernel(function: F) -> F:
    """A dynamics kernel: ``numba.njit(cache=True, error_model="numpy")``."""
    return cast(F, njit(cache=True, error_model="numpy")(function))


_CORE = Path(__file__).resolve().parent  # crane_pin/dynamics: every kernel lives in one of its modules


@cache
def _core_stamp() -> str:
    """The hash of every module of the core (paths and contents): the source stamp of all its kernels."""
    digest = hashlib.sha256()
    for path in sorted(_CORE.rglob("*.py")):
        if path.name.startswith(".") or not path.is_file():  # an editor's lock link, a dangling file
            continue
        digest.update(str(path.relative_to(_CORE)).encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()


def _core_locator(base: Any) -> Any:
    """Numba's locator ``base``, for the core's kernels only, with the core's stamp as their source stamp."""

    class CoreLocator(base):
        @classmethod
        def from_function(cls, py_func: Any, py_file: str) -> Any:
            if not Path(py_file).resolve().is_relative_to(_CORE):
                return None
            return super().from_function(py_func, py_file)

        def get_source_stamp(self) -> str:
            return _core_stamp()

    CoreLocator.__name__ = CoreLocator.__qualname__ = f"Core{base.__name__}"
    return CoreLocator


caching.CacheImpl._locator_classes[:0] = [  # before numba's own, in numba's order of preference
    _core_locator(base) for base in (caching.UserProvidedCacheLocator, caching.InTreeCacheLocator,
                                     caching.UserWideCacheLocator)
]


class _CompileClock(event.Listener):
    """Wall time spent compiling crane-pin's kernels (the outermost compilation of nested ones)."""

    def __init__(self) -> None:
        self.seconds = 0.0
        self._depth = 0
        self._start = 0.0
        self._lock = threading.Lock()

    @staticmethod
    def _ours(ev: event.Event) -> bool:
        data = ev.data or {}
        dispatcher = data.get("dispatcher") if isinstance(data, dict) else None
        module = getattr(getattr(dispatcher, "py_func", None), "__module__", "") or ""
        return module.startswith("crane_pin")

    def on_start(self, event: event.Event) -> None:  # noqa: D102
        if self._ours(event):
            with self._lock:
                if self._depth == 0:
                    self._start = time.perf_counter()
                self._depth += 1

    def on_end(self, event: event.Event) -> None:  # noqa: D102
        if self._ours(event):
            with self._lock:
                self._depth -= 1
                if self._depth == 0:
                    self.seconds += time.perf_counter() - self._start


_CLOCK = _CompileClock()
event.register("numba:compile", _CLOCK)
_NOTIFIED = False


def compiled_seconds() -> float:
    """Wall time this process has spent compiling crane-pin's kernels so far [s]."""
    return _CLOCK.seconds


@contextmanager
def compile_notice() -> Iterator[None]:
    """Around a block that may compile the kernels: say so on stderr, once per process, with the time it took."""
    global _NOTIFIED
    before = _CLOCK.seconds
    yield
    spent = _CLOCK.seconds - before
    if spent > 0.0 and not _NOTIFIED:
        _NOTIFIED = True
        shown = f"{spent:.0f}" if spent >= 10 else f"{spent:.1f}"
        print(f"crane-pin: compiling the dynamics kernels (first run after install): {shown} s", file=sys.stderr,
              flush=True)
