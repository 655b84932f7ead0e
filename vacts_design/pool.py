"""Local worker processes forked from the parent: the default parallel backend on Linux.

A worker forked from a parent that has already imported everything and loaded the compiled
kernels from numba's cache starts in milliseconds with all of it in place; a fresh
interpreter (joblib's loky) spends about a second per worker importing numpy, pyarrow and
numba and loading the kernels again, which on a two-core machine is a large part of a
million-design sweep.  The function the workers run is inherited through the fork (never
pickled); only the task items and results cross the pipes.

Workers ignore SIGINT (the parent handles Ctrl-C and terminates them) and are killed when
the parent dies (``PR_SET_PDEATHSIG``), so a killed run leaves no orphans behind: every chunk
file is written atomically, so a worker killed mid-chunk loses only that chunk.
"""

from __future__ import annotations

import ctypes
import multiprocessing
import os
import signal
import sys
from collections.abc import Callable, Iterable, Iterator
from typing import Any

__all__ = ["fork_available", "map_unordered"]

#: The function of the current pool, inherited by the forked workers.
_TASK: Callable[[Any], Any] | None = None
_PR_SET_PDEATHSIG = 1


def fork_available() -> bool:
    """True where workers can be forked safely (Linux; macOS forbids fork after threads)."""
    return sys.platform.startswith("linux") and "fork" in multiprocessing.get_all_start_methods()


def _init(parent: int) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
    except (OSError, AttributeError):  # pragma: no cover - not Linux
        pass
    if os.getppid() != parent:  # pragma: no cover - the parent died before prctl
        os._exit(1)


def _call(item: Any) -> Any:
    assert _TASK is not None
    return _TASK(item)


def map_unordered(fn: Callable[[Any], Any], items: Iterable[Any], jobs: int) -> Iterator[Any]:
    """``fn(item)`` for every item in ``jobs`` forked worker processes, in completion order.

    An exception raised by ``fn`` in a worker is raised here; leaving the iteration early
    (an exception, Ctrl-C, ``close()``) terminates the workers.
    """
    global _TASK
    if _TASK is not None:
        raise RuntimeError("map_unordered is not re-entrant")
    _TASK = fn
    try:
        pool = multiprocessing.get_context("fork").Pool(
            jobs, initializer=_init, initargs=(os.getpid(),)
        )
    except BaseException:
        _TASK = None
        raise
    try:
        yield from pool.imap_unordered(_call, items)
        pool.close()
        pool.join()
    finally:
        pool.terminate()
        _TASK = None
