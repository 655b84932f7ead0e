"""The compiled kernels, built ahead of time when possible, else compiled just in time.

The hot loops of the batched core are numba functions: the tension-interval search
(:mod:`vacts_design.kernels.tension_search`) and the certified box-constrained least squares of the
capacity margin (:mod:`vacts_design.kernels.box_ls`).  Called as numba JIT functions they cost
every process about half a second before the first design is computed (importing numba,
which imports ``scipy.linalg``, initialising its typing and lowering registries, loading the
machine code from its cache), which on a two-core machine is the largest part of the serial
start-up of a ``vacts run`` and of every ``vacts point``.

``make`` therefore also compiles them ahead of time (:mod:`vacts_design.kernels.aot`, numba's
``pycc``) into an extension module of this package, which loads in milliseconds and needs no
numba at run time.  It is compiled from the same code for the generic CPU of the
architecture (the JIT targets the host's); neither uses fast-math, so no floating-point
operation is reordered, and the tests find the two bit-identical.  The module's name carries
a digest of the kernels' sources, of the numpy version and of the platform
(:func:`module_name`): a module built from other sources is never loaded, and after an edit of
a kernel the JIT is used until ``make`` (or ``python -m vacts_design.kernels.aot``) builds it again.

Set ``VACTS_KERNELS=jit`` to force the JIT, ``aot`` to require the ahead-of-time module
(an error if there is none for these sources); the default ``auto`` takes the module when
it exists.  Call the kernels through the functions here: they check the arrays (the
ahead-of-time functions accept exactly their signature: C-contiguous float64 or int64).
"""

from __future__ import annotations

import functools
import hashlib
import importlib
import os
import platform
import sys
import threading
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from types import ModuleType, SimpleNamespace
from typing import Any

import numpy as np

from ..base.errors import VactsError

__all__ = [
    "FUSED_OUTPUTS",
    "SIGNATURES",
    "backend",
    "box_ls_active_set",
    "box_ls_enumerate",
    "fused_kernel",
    "fused_outputs",
    "jit_functions",
    "loaded_backend",
    "module_name",
    "tension_intervals_kernel",
    "threads",
]

#: The kernel modules whose sources the ahead-of-time module is built from.
KERNEL_SOURCES = (
    "tension_search.py",
    "box_ls.py",
    "packing.py",
    "normals.py",
    "fused.py",
    "aot.py",
)

#: Entry point → (module, numba signature of the ahead-of-time export).
SIGNATURES: dict[str, tuple[str, str]] = {
    "tension_intervals_kernel": (
        "tension_search",
        "void(f8[:, ::1], i8[::1], i8[::1], f8[:, ::1], i8, f8, f8[:, :, ::1])",
    ),
    "box_ls_active_set": (
        "box_ls",
        "void(f8[:, :, ::1], f8[:, ::1], f8[:, ::1], f8[:, ::1], f8[:, ::1], f8[::1], f8[::1])",
    ),
    "box_ls_enumerate": (
        "box_ls",
        "void(f8[:, :, ::1], f8[:, ::1], f8[:, ::1], f8[:, ::1], f8[:, ::1])",
    ),
    "fused_kernel": (
        "fused",
        "void(f8[:, ::1], i8[::1], i8[::1], f8[:, ::1], i8[::1], f8[:, ::1], f8[:, ::1], i8[::1], "
        "f8[:, :, ::1], i8, f8, i8[::1], i8[::1], i8[::1], "
        "f8[:, :, ::1], f8[:, :, ::1], f8[::1], i8[::1], f8, f8, i8, i8, f8[:, ::1], f8[:, ::1], "
        "i1[:, ::1], i1[:, ::1], i1[:, ::1], i8[:, ::1], f8[:, :, ::1], f8[:, ::1], f8[:, :, ::1], "
        "f8[::1], i8[:, ::1])",
    ),
}

_MODES = ("auto", "aot", "jit")
_HERE = Path(__file__).resolve().parent


def _digest_inputs() -> list[bytes]:
    from .packing import CLASSIFY_STEP  # a global the tension kernel is compiled with

    parts = [(_HERE / name).read_bytes() for name in KERNEL_SOURCES]
    parts.append(repr((CLASSIFY_STEP, SIGNATURES)).encode())
    parts.append(f"{np.__version__} {sys.implementation.cache_tag} {platform.machine()}".encode())
    return parts


@functools.cache
def module_name() -> str:
    """``_aot_<digest>``: the name of the ahead-of-time module built from these kernel
    sources, for this numpy, interpreter and machine architecture."""
    h = hashlib.sha256()
    for part in _digest_inputs():
        h.update(hashlib.sha256(part).digest())
    return f"_aot_{h.hexdigest()[:16]}"


def _mode() -> str:
    mode = os.environ.get("VACTS_KERNELS", "auto").strip().lower() or "auto"
    if mode not in _MODES:
        raise VactsError(f"VACTS_KERNELS={mode!r}: expected one of {', '.join(_MODES)}")
    return mode


#: x86-64-v3 (AVX2, FMA, BMI1/2, F16C, LZCNT, MOVBE): the flags ``/proc/cpuinfo`` lists.
V3_FLAGS = frozenset({"avx", "avx2", "bmi1", "bmi2", "f16c", "fma", "abm", "movbe", "xsave"})
#: Suffix of the module name of a build for x86-64-v3.
V3_SUFFIX = "_v3"


@functools.cache
def host_is_v3() -> bool:
    """Whether this machine runs x86-64-v3 code (Linux on x86-64: its CPU flags)."""
    if platform.machine() not in ("x86_64", "AMD64") or not sys.platform.startswith("linux"):
        return False
    try:
        with open("/proc/cpuinfo", encoding="ascii", errors="replace") as fh:
            for line in fh:
                if line.startswith("flags"):
                    return V3_FLAGS <= set(line.split(":", 1)[1].split())
    except OSError:  # pragma: no cover - no procfs
        pass
    return False


def _candidates() -> list[str]:
    """Names of the ahead-of-time modules this machine can load, best first: the
    x86-64-v3 build where the CPU runs it (the compiler vectorises four doubles per
    instruction instead of two), then the build for the generic CPU of the architecture."""
    name = module_name()
    return ([name + V3_SUFFIX] if host_is_v3() else []) + [name]


@functools.cache
def _load() -> tuple[str, Any]:
    mode = _mode()
    if mode != "jit":
        errors = []
        for name in _candidates():
            try:
                mod: ModuleType = importlib.import_module(f"{__package__}.{name}")
                return "aot", mod
            except ImportError as exc:
                errors.append(str(exc))
        if mode == "aot":
            raise VactsError(
                f"VACTS_KERNELS=aot, but there is no ahead-of-time build of these kernel "
                f"sources ({errors[-1]}); build it with `python -m vacts_design.kernels.aot`"
            ) from None
    return "jit", SimpleNamespace(**jit_functions())


def jit_functions() -> dict[str, Any]:
    """Entry point name → its numba dispatcher (imports numba; the ahead-of-time build
    compiles their ``py_func``)."""
    from . import box_ls, fused, tension_search

    mods = {"tension_search": tension_search, "box_ls": box_ls, "fused": fused}
    return {name: getattr(mods[m], name) for name, (m, _) in SIGNATURES.items()}


def backend() -> str:
    """``'aot'`` or ``'jit'``: how the kernels run in this process (loads them)."""
    return _load()[0]


def loaded_backend() -> str | None:
    """:func:`backend` if the kernels were loaded in this process, else None (loads nothing)."""
    return _load()[0] if _load.cache_info().currsize else None


def _inp(x: Any, ndim: int, dtype: type = np.float64) -> np.ndarray:
    a: np.ndarray = np.ascontiguousarray(x, dtype=dtype)
    if a.ndim != ndim:
        raise ValueError(f"kernel input must have {ndim} dimensions, got shape {a.shape}")
    return a


def _out(x: Any, ndim: int) -> np.ndarray:
    if not (
        isinstance(x, np.ndarray)
        and x.dtype == np.float64
        and x.ndim == ndim
        and x.flags.c_contiguous
        and x.flags.writeable
    ):
        raise ValueError(f"kernel output must be a writeable C-contiguous float64 {ndim}-d array")
    return x


def tension_intervals_kernel(
    consts: np.ndarray,
    cols: np.ndarray,
    offsets: np.ndarray,
    varying: np.ndarray,
    samples: int,
    xtol: float,
    res_out: np.ndarray,
) -> None:
    """:func:`~vacts_design.kernels.tension_search.tension_intervals_kernel` (results into
    ``res_out``)."""
    _load()[1].tension_intervals_kernel(
        _inp(consts, 2),
        _inp(cols, 1, np.int64),
        _inp(offsets, 1, np.int64),
        _inp(varying, 2),
        int(samples),
        float(xtol),
        _out(res_out, 3),
    )


def box_ls_active_set(
    W: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    p: np.ndarray,
    t_out: np.ndarray,
    U_out: np.ndarray,
    L_out: np.ndarray,
) -> None:
    """:func:`vacts_design.kernels.box_ls.box_ls_active_set` (results into the ``*_out`` arrays)."""
    _load()[1].box_ls_active_set(
        _inp(W, 3), _inp(lo, 2), _inp(hi, 2), _inp(p, 2), _out(t_out, 2), _out(U_out, 1),
        _out(L_out, 1),
    )  # fmt: skip


def box_ls_enumerate(
    W: np.ndarray, lo: np.ndarray, hi: np.ndarray, p: np.ndarray, t_out: np.ndarray
) -> None:
    """:func:`vacts_design.kernels.box_ls.box_ls_enumerate` (the minimisers into ``t_out``)."""
    _load()[1].box_ls_enumerate(_inp(W, 3), _inp(lo, 2), _inp(hi, 2), _inp(p, 2), _out(t_out, 2))


# --------------------------------------------------------------------------------------
# threads
# --------------------------------------------------------------------------------------
#: Fewest designs per thread of a fused call (~0.4 ms of work).  The calling thread computes
#: ranges too (:func:`run_ranges`), so a second thread pays off from here: a batch of 256
#: designs (an optimiser's generation) took 1.69 ms with 2 threads and 1.92 ms with one (it
#: took longer with 2 threads when the caller only waited for them).
MIN_DESIGNS_PER_THREAD = 128
#: Ranges of designs per thread: the threads take them one after the other, so that a
#: thread slowed down (designs that cost more, another process on its core) takes fewer.
RANGES_PER_THREAD = 2

_forked = False  # this process was forked from one that imported this module
_pools: dict[int, tuple[int, ThreadPoolExecutor]] = {}


def _after_fork() -> None:
    global _forked
    _forked = True
    _pools.clear()  # the parent's threads do not exist in a forked child


os.register_at_fork(after_in_child=_after_fork)


def threads() -> int:
    """Threads a fused kernel call uses by default: ``VACTS_THREADS`` if set, else the CPUs
    this process may run on, but 1 in a process forked from one that had loaded this module
    (the study runner's workers: ``--jobs`` processes already use the cores)."""
    raw = os.environ.get("VACTS_THREADS", "").strip()
    if raw:
        try:
            n = int(raw)
        except ValueError:
            n = 0
        if n < 1:
            raise VactsError(f"VACTS_THREADS={raw!r}: expected a positive integer")
        return n
    if _forked:
        return 1
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def _pool(n: int) -> ThreadPoolExecutor:
    have = _pools.get(n)
    if have is not None and have[0] == os.getpid():
        return have[1]
    pool = ThreadPoolExecutor(max_workers=n, thread_name_prefix="vacts-kernel")
    _pools[n] = (os.getpid(), pool)
    return pool


def _slices(B: int, n: int) -> list[tuple[int, int]]:
    """``n`` contiguous ranges of designs, as equal as possible."""
    cuts = [B * k // n for k in range(n + 1)]
    return [(cuts[k], cuts[k + 1]) for k in range(n) if cuts[k + 1] > cuts[k]]


def run_ranges(fn: Callable[[int, int], Any], ranges: Sequence[tuple[int, int]], n: int) -> None:
    """``fn(b0, b1)`` for every range, on ``n`` threads of which the calling thread is one:
    each thread takes the next range left, so that a slower thread takes fewer.

    The caller works instead of waiting: waking a pool thread costs ~0.1-0.3 ms on this
    kind of virtual machine, as much as a quarter of a 256-design call, and the ranges the
    caller takes need no waking at all.  Every range is run even when one raises; the first
    exception is raised once all have ended."""
    todo = iter(ranges)
    lock = threading.Lock()

    def work() -> None:
        while True:
            with lock:
                r = next(todo, None)
            if r is None:
                return
            fn(r[0], r[1])

    n = max(1, min(int(n), len(ranges)))
    jobs = [_pool(n - 1).submit(work) for _ in range(n - 1)] if n > 1 else []
    try:
        work()
    finally:
        errors = [j.exception() for j in jobs]
    for e in errors:
        if e is not None:
            raise e


def fused_kernel(
    consts: np.ndarray,
    cols: np.ndarray,
    offsets: np.ndarray,
    varying: np.ndarray,
    src_cable: np.ndarray,
    sin_incl: np.ndarray,
    cos_incl: np.ndarray,
    src_framed: np.ndarray,
    framed: np.ndarray,
    samples: int,
    xtol: float,
    mr_prob: np.ndarray,
    cable_mr: np.ndarray,
    head_ok: np.ndarray,
    W: np.ndarray,
    required: np.ndarray,
    moment_scale: np.ndarray,
    tables: np.ndarray,
    rtol: float,
    tol: float,
    outputs: dict[str, np.ndarray],
    *,
    n_threads: int | None = None,
) -> None:
    """:func:`vacts_design.kernels.fused.fused_kernel` on every design of the batch, its
    designs split into contiguous ranges over ``n_threads`` threads (default
    :func:`threads`; the kernel releases the GIL, and every design is computed alone, so the
    results do not depend on the number of threads).  ``outputs`` holds the arrays it
    writes, by the names of :data:`FUSED_OUTPUTS` (see :func:`fused_outputs`)."""
    args = (
        _inp(consts, 2), _inp(cols, 1, np.int64), _inp(offsets, 1, np.int64), _inp(varying, 2),
        _inp(src_cable, 1, np.int64), _inp(sin_incl, 2), _inp(cos_incl, 2),
        _inp(src_framed, 1, np.int64), _inp(framed, 3), int(samples), float(xtol),
        _inp(mr_prob, 1, np.int64), _inp(cable_mr, 1, np.int64),
        _inp(head_ok, 1, np.int64), _inp(W, 3), _inp(required, 3), _inp(moment_scale, 1),
        _inp(tables, 1, np.int64), float(rtol), float(tol),
    )  # fmt: skip
    outs = tuple(_out_typed(outputs[name], nd, dt) for name, (nd, dt) in FUSED_OUTPUTS.items())
    B = outs[0].shape[0]
    kernel = _load()[1].fused_kernel
    n = threads() if n_threads is None else int(n_threads)
    n = max(1, min(n, B // MIN_DESIGNS_PER_THREAD))
    if n == 1:
        kernel(*args, 0, B, *outs)
        return
    parts = max(n, min(n * RANGES_PER_THREAD, B // (MIN_DESIGNS_PER_THREAD // RANGES_PER_THREAD)))
    run_ranges(lambda b0, b1: kernel(*args, b0, b1, *outs), _slices(B, parts), n)


#: The arrays :func:`fused_kernel` writes: name → (dimensions, dtype).
FUSED_OUTPUTS: dict[str, tuple[int, type]] = {
    "lo": (2, np.float64),
    "hi": (2, np.float64),
    "limit_lo": (2, np.int8),
    "limit_hi": (2, np.int8),
    "status": (2, np.int8),
    "pieces": (2, np.int64),
    "window": (3, np.float64),
    "thrust": (2, np.float64),
    "hover": (3, np.float64),
    "gamma": (1, np.float64),
    "ints": (2, np.int64),
}


def fused_outputs(B: int, m: int, n: int) -> dict[str, np.ndarray]:
    """Empty output arrays of :func:`fused_kernel` for B designs, m cables, n multirotors."""
    shapes = {
        "lo": (B, m), "hi": (B, m), "limit_lo": (B, m), "limit_hi": (B, m), "status": (B, m),
        "pieces": (B, m), "window": (B, n, 2), "thrust": (B, n), "hover": (B, n, 2),
        "gamma": (B,), "ints": (B, 4),
    }  # fmt: skip
    return {k: np.empty(shapes[k], dtype=dt) for k, (_, dt) in FUSED_OUTPUTS.items()}


def _out_typed(x: Any, ndim: int, dtype: type) -> np.ndarray:
    if not (
        isinstance(x, np.ndarray)
        and x.dtype == dtype
        and x.ndim == ndim
        and x.flags.c_contiguous
        and x.flags.writeable
    ):
        name = np.dtype(dtype).name
        raise ValueError(f"kernel output must be a writeable C-contiguous {name} {ndim}-d array")
    return x
