"""Build the ahead-of-time kernel module.

``python -m vacts_design.kernels.aot [--strict] [--dir D]``.

Compiles the numba kernels listed in :data:`vacts_design.kernels.dispatch.SIGNATURES` with numba's
``pycc`` into the extension module :func:`vacts_design.kernels.dispatch.module_name` (next to this
file unless ``--dir``), for x86-64-v3 (AVX2) where this machine runs it, with the suffix
``_v3``, else for the generic CPU of this architecture (``--cpu`` chooses; a v3 build moved
to a machine without AVX2 is not loaded there, and the JIT takes over).  The exports release
the GIL (:func:`_release_the_gil`), so threads run them in parallel.  The module is written
to a temporary directory and moved into place, so a concurrent build or import never sees
half of it; older builds (other digests) in the same directory are removed.

``make`` runs this after installing.  It needs a C compiler and the Python headers; where
they are missing (or numba's ``pycc``, pending deprecation in numba, is gone) it prints one
warning and exits 0, and the kernels are compiled just in time instead (``--strict``: exit 1).
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
import warnings
from pathlib import Path

from .dispatch import SIGNATURES, V3_SUFFIX, host_is_v3, jit_functions, module_name

__all__ = ["build", "main"]

_HERE = Path(__file__).resolve().parent


def build(
    directory: str | os.PathLike | None = None, *, force: bool = False, cpu: str | None = None
) -> Path:
    """Compile the kernels ahead of time into ``directory`` (default: this package) and
    return the path of the extension module (without ``force``, an existing build of the
    same sources is kept).

    ``cpu``: ``'x86-64-v3'`` (AVX2; the module name gets :data:`~.dispatch.V3_SUFFIX`, and
    :mod:`~vacts_design.kernels.dispatch` loads it only on a CPU that has those
    instructions), ``'generic'``, or None: x86-64-v3 when this machine runs it, else generic.
    Neither allows fast-math (no operation is reordered or contracted into a fused
    multiply-add), so both give the same numbers bit for bit.
    """
    if cpu is None:
        cpu = "x86-64-v3" if host_is_v3() else "generic"
    if cpu not in ("generic", "x86-64-v3"):
        raise ValueError(f"cpu must be 'generic' or 'x86-64-v3', got {cpu!r}")
    name = module_name() + (V3_SUFFIX if cpu == "x86-64-v3" else "")
    target = Path(directory) if directory is not None else _HERE
    done = [p for p in target.glob(f"{name}.*") if p.is_file()]
    if done and not force:
        return done[0]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # pycc's pending-deprecation warning
        from numba.pycc import CC

    _release_the_gil()

    functions = jit_functions()
    _without_disk_cache()
    target.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=target, prefix=".aot-build-") as tmp:
        cc = CC(name)
        cc.output_dir = tmp
        cc.verbose = False
        if cpu != "generic":
            cc.target_cpu = cpu
        for fn, (_, signature) in SIGNATURES.items():
            cc.export(fn, signature)(functions[fn].py_func)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            cc.compile()
        built = [p for p in Path(tmp).iterdir() if p.name.startswith(name + ".")]
        if len(built) != 1:
            raise RuntimeError(f"pycc wrote {[p.name for p in Path(tmp).iterdir()]}")
        final = target / built[0].name
        os.replace(built[0], final)
    for old in target.glob("_aot_*"):  # builds of other sources
        if old.is_file() and not old.name.startswith(module_name()):
            old.unlink(missing_ok=True)
    return final


def _without_disk_cache() -> None:
    """Compile every kernel function from its source, not from numba's on-disk cache.

    The cache of a function is keyed by its own source file only: a function of
    ``fused.py`` cached before an edit of ``box_ls.py`` still holds the old code of the
    ``box_ls`` functions it calls, and the build would link that (the module's digest, of
    every source, would say otherwise).  The dispatchers of the kernel modules get numba's
    null cache for the rest of this process.
    """
    from numba.core.caching import NullCache
    from numba.core.registry import CPUDispatcher

    from . import box_ls, fused, normals, tension_search

    for mod in (box_ls, fused, normals, tension_search):
        for obj in vars(mod).values():
            if isinstance(obj, CPUDispatcher):
                vars(obj)["_cache"] = NullCache()


def _release_the_gil() -> None:
    """Make pycc's Python wrappers release the GIL around the compiled call (numba's
    ``nogil=True``), so that threads run the kernels in parallel.

    pycc compiles every export with a fresh ``numba.core.compiler.Flags()``, whose
    ``release_gil`` is False and which it offers no way to set; the flags class pycc's
    compiler module uses is replaced by one whose ``release_gil`` defaults to True.  The
    kernels touch no Python object, so nothing else changes (the tests check that a thread
    calling a kernel lets another Python thread run).
    """
    from numba.core.compiler import Flags
    from numba.pycc import compiler as pycc_compiler

    if getattr(pycc_compiler.Flags, "_vacts_nogil", False):
        return

    class NoGilFlags(Flags):
        _vacts_nogil = True

        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            self.release_gil = True

    pycc_compiler.Flags = NoGilFlags  # type: ignore[misc]  # replacing pycc's class is the point


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m vacts_design.kernels.aot", description=__doc__)
    ap.add_argument("--dir", help="where to write the module (default: the package)")
    ap.add_argument("--strict", action="store_true", help="exit 1 if the build fails")
    ap.add_argument("--force", action="store_true", help="rebuild an existing module")
    ap.add_argument(
        "--cpu",
        choices=("generic", "x86-64-v3"),
        help="target CPU (default: x86-64-v3 where this machine runs it, else generic)",
    )
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    try:
        path = build(args.dir, force=args.force, cpu=args.cpu)
    except Exception as exc:  # a missing compiler, headers or pycc: the JIT remains
        first = (str(exc).strip().splitlines() or [""])[0][:200]
        print(
            f"vacts: warning: the ahead-of-time build of the kernels failed "
            f"({type(exc).__name__}: {first}); they are compiled just in time instead "
            "(about 0.5 s more per process)",
            file=sys.stderr,
        )
        return 1 if args.strict else 0
    print(f"vacts: kernels compiled ahead of time: {path} ({time.perf_counter() - t0:.0f} s)")
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
