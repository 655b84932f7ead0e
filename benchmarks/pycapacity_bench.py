"""Time pycapacity's ``hyper_plane_shift_method`` one design at a time (the per-design way).

Runs in the benchmark's own environment (``benchmarks/out/venv-pycapacity``, created by
``benchmarks/run.py``; pycapacity is never a dependency of vacts_design):

    python benchmarks/pycapacity_bench.py SAMPLE.npz OUT.json

SAMPLE.npz holds ``W (N, d, m)``, ``lo, hi (N, m)``, ``p (N, 1, d)`` (written by
``benchmarks/tasks.py margin --save``).  For every design the H-representation
``H w ≤ d`` of the available wrench set is computed by pycapacity and the capacity margin
of the (interior) required wrench is read from it (:func:`benchmarks.reference.
margin_from_hrep`); both are inside the timing.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from benchmarks.reference import margin_from_hrep


def main(argv: list[str]) -> int:
    import pycapacity
    from pycapacity.algorithms import hyper_plane_shift_method

    sample, out = Path(argv[0]), Path(argv[1])
    z = np.load(sample)
    W, lo, hi, p = z["W"], z["lo"], z["hi"], z["p"]
    n = len(W)
    hyper_plane_shift_method(W[0], lo[0], hi[0])  # warm-up
    gamma = np.empty(n)
    t0 = time.perf_counter()
    for b in range(n):
        H, d = hyper_plane_shift_method(W[b], lo[b], hi[b])
        gamma[b] = margin_from_hrep(H, d, p[b])
    wall = time.perf_counter() - t0
    ref = z["gamma"] if "gamma" in z.files else None
    doc = {
        "pycapacity": getattr(pycapacity, "__version__", None) or _dist_version("pycapacity"),
        "numpy": np.__version__,
        "designs": n,
        "seconds": wall,
        "designs_per_s": n / wall,
        "gamma": gamma.tolist(),
        "max_abs_gamma_vs_batched_N": None if ref is None else float(np.max(np.abs(gamma - ref))),
    }
    out.write_text(json.dumps(doc))
    return 0


def _dist_version(name: str) -> str | None:
    try:
        from importlib.metadata import version

        return version(name)
    except Exception:
        return None


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
