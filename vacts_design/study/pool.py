"""Local worker processes forked from the parent: the default parallel backend on Linux.

:func:`map_shared` (what ``vacts run --jobs N`` uses) computes in this process and N - 1
forked workers, all taking items from one shared counter: no process only waits, and a
third process assembling results never competes with two computing ones on two cores.

A worker forked from a parent that has already imported everything and loaded the compiled
kernels (:mod:`vacts_design.kernels.dispatch`) starts in milliseconds with all of it in place; a
fresh interpreter (joblib's loky) spends 0.3-1 s per worker importing numpy and pyarrow and
loading the kernels again (the most with numba's JIT), which on a two-core machine is a
large part of a million-design sweep.  The function and the items are inherited through the
fork (never pickled); only results cross the pipes.

Workers ignore SIGINT (the parent handles Ctrl-C and terminates them) and are killed when
the parent dies (``PR_SET_PDEATHSIG``), so a killed run leaves no orphans behind: every chunk
file is written atomically, so a worker killed mid-chunk loses only that chunk.
"""

from __future__ import annotations

import ctypes
import os
import signal
import sys
from collections.abc import Callable, Iterable, Iterator
from typing import TYPE_CHECKING, Any, cast

from ..base.errors import RunError

if TYPE_CHECKING:
    from multiprocessing.connection import Connection

# (multiprocessing is imported where workers are started: every `vacts` command calls
# tune_malloc, and a report or a point evaluation never forks a pool)

__all__ = ["fork_available", "map_shared", "tune_malloc"]

_PR_SET_PDEATHSIG = 1
# glibc's mallopt parameters
_M_TRIM_THRESHOLD, _M_TOP_PAD, _M_MMAP_THRESHOLD = -1, -2, -3
_MiB = 1 << 20


def tune_malloc() -> bool:
    """Let glibc's ``malloc`` keep the memory of a sweep's numpy temporaries, on huge pages
    (Linux/glibc only; True if applied).  Process-wide and for good: the ``vacts`` command
    calls it.

    A chunk allocates and frees hundreds of arrays of 0.1-4 MB.  By default glibc serves
    blocks above a threshold (128 KiB at start) with fresh ``mmap``-ed pages, and gives the
    top of the heap back to the system beyond 128 KiB, so a chunk keeps page-faulting
    memory it has just freed.  Blocks up to 64 MiB from the heap, 64 MiB of top padding and
    up to 256 MiB kept before trimming made a 10^6-point ``vacts run --jobs 1`` 17 % faster
    here (the numpy core of the chunks 3.6 -> 3.0 s) at the same peak memory.  The heap is
    then grown once and advised onto transparent huge pages (:func:`_huge_heap`).
    """
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(None)
        mallopt = libc.mallopt
    except (OSError, AttributeError):  # pragma: no cover - not glibc
        return False
    ok = mallopt(_M_MMAP_THRESHOLD, 64 * _MiB)
    ok &= mallopt(_M_TOP_PAD, 64 * _MiB)
    ok &= mallopt(_M_TRIM_THRESHOLD, 256 * _MiB)
    if ok:
        _huge_heap(libc)
    return bool(ok)


_MADV_HUGEPAGE = 14
_HUGE = 2 * _MiB


def _heap_range() -> tuple[int, int] | None:
    """(start, end) of this process's ``[heap]`` mapping, from ``/proc/self/maps``."""
    try:
        with open("/proc/self/maps", encoding="ascii") as fh:
            spans = [line.split(None, 1)[0] for line in fh if line.rstrip().endswith("[heap]")]
    except OSError:  # pragma: no cover - no procfs
        return None
    if not spans:
        return None
    bounds = [int(x, 16) for s in spans for x in s.split("-")]
    return min(bounds), max(bounds)


def _huge_heap(libc: Any, grow: int = 32 * _MiB) -> bool:
    """Grow the heap by ``grow`` (+ the 64 MiB top pad) and advise all of it onto
    transparent huge pages (``madvise(MADV_HUGEPAGE)``; the machine's THP mode ``madvise``
    or ``always``); True if the advice was taken.

    Nothing is touched here: memory is still faulted in on first use, but 2 MiB at a
    time.  A 10^4-point study (one chunk, ~11 MB of fresh numpy temporaries) then takes
    ~25 page faults instead of ~2600, and its chunk is computed ~5 ms (15 %) faster; larger
    studies reuse their first chunk's pages anyway.  numpy advises its own arrays of 4 MiB
    or more the same way; this covers the smaller ones, which are most of a chunk's.
    """
    try:
        libc.malloc.restype = ctypes.c_void_p
        libc.malloc.argtypes = [ctypes.c_size_t]
        libc.free.argtypes = [ctypes.c_void_p]
        libc.madvise.argtypes = [ctypes.c_void_p, ctypes.c_size_t, ctypes.c_int]
        block = libc.malloc(grow)  # under the mmap threshold: from the heap, untouched
        libc.free(block)  # stays in the heap (under the trim threshold)
    except AttributeError:  # pragma: no cover - not glibc
        return False
    span = _heap_range()
    if span is None:
        return False
    start = -(-span[0] // _HUGE) * _HUGE
    if span[1] - start < _HUGE:
        return False
    return libc.madvise(start, span[1] - start, _MADV_HUGEPAGE) == 0


def fork_available() -> bool:
    """True where workers can be forked safely (Linux; macOS forbids fork after threads)."""
    import multiprocessing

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


def _shared_worker(fn, items, counter, conn, parent: int) -> None:
    """A forked worker of :func:`map_shared`: take the next item until none is left."""
    _init(parent)
    try:
        while True:
            with counter.get_lock():
                i = counter.value
                counter.value += 1
            if i >= len(items):
                break
            try:
                conn.send((True, fn(items[i])))
            except Exception as exc:  # raised again in the parent
                conn.send((False, exc))
                break
    finally:
        conn.close()


def map_shared(
    fn: Callable[[Any], Any],
    here: Callable[[Any], Any],
    items: Iterable[Any],
    jobs: int,
) -> Iterator[Any]:
    """``fn(item)`` in ``jobs - 1`` forked workers and ``here(item)`` in this process: all
    ``jobs`` processes take the next item from one shared counter, so none waits while
    items are left and none has items queued when the others run out.

    Results are yielded as they complete (this process's own as soon as computed); an
    exception raised by ``fn`` in a worker is raised here, a worker that dies is a
    :class:`~vacts_design.base.errors.RunError`; leaving the iteration early terminates the
    workers.
    """
    items = list(items)
    if jobs < 2 or len(items) < 2:
        yield from (here(item) for item in items)
        return
    import multiprocessing
    from multiprocessing.connection import wait

    ctx = multiprocessing.get_context("fork")
    counter = ctx.Value("q", 0)
    conns, procs = [], []
    try:
        for _ in range(min(jobs - 1, len(items) - 1)):
            recv, send = ctx.Pipe(duplex=False)
            p = ctx.Process(
                target=_shared_worker, args=(fn, items, counter, send, os.getpid()), daemon=True
            )
            p.start()
            send.close()
            conns.append(recv)
            procs.append(p)
        done = 0

        def received(block: bool) -> Iterator[Any]:
            nonlocal done
            # wait() returns some of the objects it is given: here only connections
            ready = cast("list[Connection[Any, Any]]", wait(conns, timeout=None if block else 0))
            for c in ready:
                try:
                    ok, value = c.recv()
                except EOFError:  # the worker finished (or died: checked below)
                    conns.remove(c)
                    continue
                if not ok:
                    raise value
                done += 1
                yield value

        while True:
            yield from received(block=False)
            with counter.get_lock():
                i = counter.value
                counter.value += 1
            if i >= len(items):
                break
            yield here(items[i])
            done += 1
        while done < len(items):
            if not conns:
                raise RunError(
                    f"a worker process died (killed? out of memory?): {len(items) - done} "
                    "chunk(s) not computed; the finished chunks are kept, rerun with --resume"
                )
            yield from received(block=True)
        for p in procs:
            p.join()
    finally:
        for p in procs:
            if p.is_alive():
                p.terminate()
        for p in procs:
            p.join()
