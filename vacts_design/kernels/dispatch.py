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
from pathlib import Path
from types import ModuleType, SimpleNamespace
from typing import Any

import numpy as np

from ..base.errors import VactsError

__all__ = [
    "SIGNATURES",
    "backend",
    "box_ls_active_set",
    "box_ls_enumerate",
    "jit_functions",
    "loaded_backend",
    "module_name",
    "tension_intervals_kernel",
]

#: The kernel modules whose sources the ahead-of-time module is built from.
KERNEL_SOURCES = ("tension_search.py", "box_ls.py", "packing.py")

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


@functools.cache
def _load() -> tuple[str, Any]:
    mode = _mode()
    if mode != "jit":
        try:
            mod: ModuleType = importlib.import_module(f"{__package__}.{module_name()}")
            return "aot", mod
        except ImportError as exc:
            if mode == "aot":
                raise VactsError(
                    f"VACTS_KERNELS=aot, but there is no ahead-of-time build of these kernel "
                    f"sources ({exc}); build it with `python -m vacts_design.kernels.aot`"
                ) from None
    return "jit", SimpleNamespace(**jit_functions())


def jit_functions() -> dict[str, Any]:
    """Entry point name → its numba dispatcher (imports numba; the ahead-of-time build
    compiles their ``py_func``)."""
    from . import box_ls, tension_search

    mods = {"tension_search": tension_search, "box_ls": box_ls}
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
