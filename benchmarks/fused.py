"""Benchmark of issue 15: the fused kernel on distinct designs, small batches, its arithmetic.

    python benchmarks/fused.py [--quick] [--json OUT]      # run.py runs it: --only fused

Everything runs in this process (``run.py`` starts it as a measured child):

* **distinct designs** through ``evaluate_batch(system, overrides, metrics=["capacity_margin"])``,
  B = 65 536, threads 1 and 2, the staged path (``fused=False``) for reference: the issue's
  five independent columns on the Table II VACTS (drum radius of multirotor 1, RotZ of
  multirotor 2, three inclinations), a fully asymmetric 3-multirotor case (every winch, mass,
  centre of mass, azimuth and inclination drawn per multirotor) and the 6-cable rigid body
  (six inclinations, drum radius of multirotor 1, RotZ of multirotor 2).  Rate = B / the
  fastest of ``repeat`` calls.
* **B = 256** (one generation of an optimiser): the fastest call, with 2 threads, and its
  fixed cost = that time − 256 × the per-design time of the B = 65 536 call (same threads).
* **threads against processes**: the five-column batch split over 2 forked processes
  (``multiprocessing``, results sent back) against 2 threads in this process.
* **arithmetic limit**: the operations of one design counted in the kernel itself (its Python
  source run with ``NUMBA_DISABLE_JIT=1`` in a child, every slack evaluation, facet normal and
  bounded-least-squares step counted), the machine's rate of those operations (numba loops
  of independent multiply-adds, square roots and divisions, one core), hence the designs/s a
  core could do at that rate, and each measured figure's fraction of it.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

if __package__ in (None, ""):
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from benchmarks.common import CONFIGS

#: Targets of issue 15.
TARGET_DISTINCT = 5e5  # designs/s, 2 cores
TARGET_B256 = 1.5e-3  # s per call of 256 designs
TARGET_FIXED = 1e-3  # s of fixed cost in that call
TARGET_RIGID = 2e5  # designs/s, 6 cables, 2 cores
TARGET_GRID = 1e6  # points/s, vacts run --jobs 2 of the 10^6 study

#: Operations of one slack evaluation (``kernels.fused._lane_eval``, counted by hand from the
#: source; selections and comparisons not counted): multiplications, additions, square roots,
#: divisions.
EVAL_OPS = {"mul": 99, "add": 59, "sqrt": 4, "div": 4}


def five_columns(B: int, rng: np.random.Generator) -> dict[str, np.ndarray]:
    return {
        "quadrotors[0].winches[0].drum_radius": rng.uniform(0.005, 0.05, B),
        "quadrotors[1].winches[0].rot_z": rng.uniform(0, 90, B),
        **{f"cables[{i}].inclination": rng.uniform(20, 70, B) for i in range(3)},
    }


def asymmetric(B: int, rng: np.random.Generator) -> dict[str, np.ndarray]:
    ov: dict[str, np.ndarray] = {}
    for j in range(3):
        w = f"quadrotors[{j}].winches[0]"
        ov[f"{w}.drum_radius"] = rng.uniform(0.005, 0.05, B)
        ov[f"{w}.rot_z"] = rng.uniform(0, 90, B)
        ov[f"{w}.offset"] = rng.uniform(-0.02, 0.02, (B, 3))
        ov[f"{w}.mass"] = rng.uniform(0.1, 0.2, B)
        ov[f"quadrotors[{j}].mass"] = rng.uniform(0.9, 1.2, B)
        ov[f"quadrotors[{j}].com"] = rng.uniform(-0.02, 0.02, (B, 3))
        ov[f"cables[{j}].inclination"] = rng.uniform(20, 70, B)
        ov[f"cables[{j}].azimuth"] = 120.0 * j + rng.uniform(-20, 20, B)
    return ov


def rigid_distinct(B: int, rng: np.random.Generator) -> dict[str, np.ndarray]:
    return {
        **{f"cables[{i}].inclination": rng.uniform(20, 60, B) for i in range(6)},
        "quadrotors[0].winches[0].drum_radius": rng.uniform(0.005, 0.05, B),
        "quadrotors[1].winches[0].rot_z": rng.uniform(0, 90, B),
    }


CASES = {
    "five columns": ("vacts_table2.yaml", five_columns),
    "fully asymmetric": ("vacts_table2.yaml", asymmetric),
    "rigid 6 cables": ("rigid_body_6.yaml", rigid_distinct),
}


def _fastest(f, repeat: int) -> float:
    f()  # warm: caches, page faults, thread pool
    best = math.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        f()
        best = min(best, time.perf_counter() - t0)
    return best


def distinct(quick: bool) -> dict[str, Any]:
    """Designs/s of every case, staged and fused, 1 and 2 threads; B = 256 calls."""
    from vacts_design import evaluate_batch, load_system

    B = 8192 if quick else 65536
    repeat = 3 if quick else 5
    out: dict[str, Any] = {"B": B}
    for name, (config, make) in CASES.items():
        system = load_system(CONFIGS / config)
        ov = make(B, np.random.default_rng(15))
        row: dict[str, Any] = {}
        for label, kw in (
            ("staged", {"fused": False}),
            ("fused 1 thread", {"threads": 1}),
            ("fused 2 threads", {"threads": 2}),
        ):

            def call(kw=kw, system=system, ov=ov):
                return evaluate_batch(system, ov, metrics=["capacity_margin"], **kw)

            t = _fastest(call, repeat if label != "staged" else 2)
            row[label] = {"seconds": t, "rate": B / t}
        res = evaluate_batch(system, ov, metrics=["capacity_margin"])
        row["extras"] = res.extras
        kinds, counts = np.unique(res.status, return_counts=True)
        row["statuses"] = {str(k): int(v) for k, v in zip(kinds, counts, strict=True)}
        out[name] = row
    # one generation of an optimiser: 256 designs
    system = load_system(CONFIGS / "vacts_table2.yaml")
    small = five_columns(256, np.random.default_rng(16))
    for threads in (1, 2):

        def call_small(th=threads):
            return evaluate_batch(system, small, metrics=["capacity_margin"], threads=th)

        t = _fastest(call_small, 50 if quick else 200)
        per = out["five columns"][f"fused {threads} thread" + ("s" if threads > 1 else "")]
        marginal = per["seconds"] / B
        out[f"B256 {threads}"] = {"seconds": t, "fixed": t - 256 * marginal, "marginal": marginal}
    return out


def tuned(quick: bool) -> dict[str, Any]:
    """The 2-thread rows again after ``tune_malloc()`` (what every ``vacts`` command does
    first; a library caller may call it): freed numpy temporaries reused instead of
    page-faulted afresh.  Process-wide and for good, so it runs last."""
    from vacts_design import evaluate_batch, load_system
    from vacts_design.study.pool import tune_malloc

    applied = tune_malloc()
    B = 8192 if quick else 65536
    out: dict[str, Any] = {"B": B, "applied": applied}
    for name, (config, make) in CASES.items():
        system = load_system(CONFIGS / config)
        ov = make(B, np.random.default_rng(15))

        def call(system=system, ov=ov):
            return evaluate_batch(system, ov, metrics=["capacity_margin"], threads=2)

        t = _fastest(call, 3 if quick else 5)
        out[name] = {"seconds": t, "rate": B / t}
    system = load_system(CONFIGS / "vacts_table2.yaml")
    small = five_columns(256, np.random.default_rng(16))
    out["B256"] = _fastest(
        lambda: evaluate_batch(system, small, metrics=["capacity_margin"], threads=2),
        50 if quick else 200,
    )
    return out


def _half(args) -> int:
    """A forked worker's share: the five-column designs of rows b0:b1, γ sent back."""
    from vacts_design import evaluate_batch, load_system

    b0, b1, B = args
    system = load_system(CONFIGS / "vacts_table2.yaml")
    ov = {k: v[b0:b1] for k, v in five_columns(B, np.random.default_rng(15)).items()}
    return evaluate_batch(system, ov, metrics=["capacity_margin"], threads=1).capacity_margin


def processes(quick: bool) -> dict[str, Any]:
    """The five-column batch over 2 forked processes (each evaluates its half and sends γ
    back), against 2 threads of this process: what the runner's processes cost a caller."""
    import multiprocessing

    from vacts_design import evaluate_batch, load_system

    B = 8192 if quick else 65536
    system = load_system(CONFIGS / "vacts_table2.yaml")
    ov = five_columns(B, np.random.default_rng(15))
    t_threads = _fastest(
        lambda: evaluate_batch(system, ov, metrics=["capacity_margin"], threads=2), 3
    )
    ctx = multiprocessing.get_context("fork")
    with ctx.Pool(2) as pool:
        pool.map(_half, [(0, 64, B), (64, 128, B)])  # the workers are up and warm
        t_proc = _fastest(lambda: pool.map(_half, [(0, B // 2, B), (B // 2, B, B)]), 3)
    t0 = time.perf_counter()
    with ctx.Pool(2) as pool:
        pool.map(_half, [(0, 64, B), (64, 128, B)])
    t_start = time.perf_counter() - t0
    return {"B": B, "threads": t_threads, "processes": t_proc, "process_start": t_start}


def flop_rates(quick: bool) -> dict[str, float]:
    """Operations per second of one core: numba loops over 256 independent values (in L1),
    multiply-add pairs, square roots and divisions (no fast-math: as the kernels)."""
    from numba import njit

    @njit(error_model="numpy")
    def muladd(x, reps):
        acc = np.zeros(x.shape[0])
        for _ in range(reps):
            for i in range(x.shape[0]):
                acc[i] = acc[i] * 0.999999 + x[i]
        return acc

    @njit(error_model="numpy")
    def sqrts(x, reps):
        acc = np.zeros(x.shape[0])
        for _ in range(reps):
            for i in range(x.shape[0]):
                acc[i] += math.sqrt(x[i] + acc[i] * 1e-9)
        return acc

    @njit(error_model="numpy")
    def divs(x, reps):
        acc = np.ones(x.shape[0])
        for _ in range(reps):
            for i in range(x.shape[0]):
                acc[i] = 1.0 / (acc[i] + x[i])
        return acc

    x = np.random.default_rng(0).random(256)
    reps = 20_000 if quick else 200_000
    out = {}
    for name, f, per in (("mul", muladd, 1), ("sqrt", sqrts, 1), ("div", divs, 1)):
        f(x, 10)
        t = _fastest(lambda f=f: f(x, reps), 3)
        out[name] = per * x.shape[0] * reps / t
    out["add"] = out["mul"]  # a multiply-add pair: one of each per element
    return out


_COUNT_CHILD = r"""
import json, os, sys
import numpy as np
sys.path.insert(0, {root!r})
from benchmarks.fused import CASES
from vacts_design import load_system
from vacts_design.kernels import box_ls, dispatch, fused
from vacts_design.model import pipeline
from benchmarks.common import CONFIGS
n = {{"eval": 0, "mul": 0, "add": 0, "sqrt": 0, "div": 0}}
state = {{}}
def add(mul=0, add_=0, sqrt=0, div=0):
    n["mul"] += mul; n["add"] += add_; n["sqrt"] += sqrt; n["div"] += div
orig_samples, orig_lane, orig_run = fused._samples, fused._lane_eval, fused._run_jobs
def samples(rows, i, start, step, k, wk):
    n["eval"] += k
    return orig_samples(rows, i, start, step, k, wk)
def run_jobs(rows, jobs, njobs, res, xtol, S, br, lane_x, lane_job, lane_phase):
    state["lane_job"] = lane_job
    return orig_run(rows, jobs, njobs, res, xtol, S, br, lane_x, lane_job, lane_phase)
def lane_eval(S):
    n["eval"] += int((state["lane_job"] >= 0).sum())
    return orig_lane(S)
fused._samples, fused._lane_eval, fused._run_jobs = samples, lane_eval, run_jobs
orig_unrolled, orig_facets, orig_shift = fused.unrolled_normals, fused._facets, fused._shift
def unrolled(d, m, Wt, N):  # the facet normals: written out or walked, the same products
    tab = state["tab"]
    pos = tab[9]
    for _ in range(tab[6]):
        k, ne = tab[pos], tab[pos + 1]
        add(mul=2 * k * ne, add_=(k - 1) * ne)  # k products and k signs, k - 1 sums
        pos += 2 + k + 2 * k * ne
    add(mul=d * tab[2])
    return orig_unrolled(d, m, Wt, N)
def facets(tab, Wt, rtol, N, M1, M2, aux, G):
    state["tab"] = tab
    d, m, nF, q, nT = tab[0], tab[1], tab[2], tab[3], tab[4]
    add(mul=2 * d * nF + 2 * d * m + (d - 2) * nF + nT * d + nF * q,
        add_=2 * d * nF + 2 * d * m + nT * d, sqrt=nF + m, div=nF)
    return orig_facets(tab, Wt, rtol, N, M1, M2, aux, G)
def shift(tab, Wt, lo, hi, P, nv, N, aux, G, gv, fv):
    d, nF, q = tab[0], tab[2], tab[3]
    add(mul=nF * q * 2 + nv * nF * (d + 1), add_=nF * q * 2 + nv * nF * (2 * d))
    return orig_shift(tab, Wt, lo, hi, P, nv, N, aux, G, gv, fv)
fused.unrolled_normals, fused._facets, fused._shift = unrolled, facets, shift
og = {{k: getattr(box_ls, k) for k in ("_gram", "_gauss", "_residual", "_lower")}}
def gram(W, b, free, nf, Q):
    d = W.shape[1]; add(mul=d * nf * nf, add_=d * nf * nf)
    return og["_gram"](W, b, free, nf, Q)
def gauss(Q, rhs, nf, z, ridge, tol):
    add(mul=nf ** 3 // 3 + nf * nf, add_=nf ** 3 // 3 + nf * nf, div=nf * (nf + 1) // 2 + nf)
    return og["_gauss"](Q, rhs, nf, z, ridge, tol)
def residual(W, b, t, p, r):
    d, m = W.shape[1], W.shape[2]; add(mul=d * m + d, add_=d * m + d)
    return og["_residual"](W, b, t, p, r)
def lower(W, b, lo, hi, p, nn):
    d, m = W.shape[1], W.shape[2]
    add(mul=d * m + 2 * m + 2 * d, add_=d * m + m + 2 * d, sqrt=1, div=1)
    return og["_lower"](W, b, lo, hi, p, nn)
box_ls._gram, box_ls._gauss, box_ls._residual, box_ls._lower = gram, gauss, residual, lower
cap = {{}}
class Stop(Exception):
    pass
def grab(*a, **k):
    cap["a"] = a
    raise Stop
dispatch.fused_kernel = grab
out = {{}}
for name, (config, make) in CASES.items():
    system = load_system(CONFIGS / config)
    B = {designs}
    ov = make(B, np.random.default_rng(15))
    try:
        pipeline.evaluate_batch(system, ov, metrics=["capacity_margin"], threads=1)
    except Stop:  # the kernel's arguments are captured
        pass
    a = cap["a"]
    outs = [a[-1][k] for k in dispatch.FUSED_OUTPUTS]
    for k in n: n[k] = 0
    fused.fused_kernel(*a[:-1], 0, B, *outs)
    e = n["eval"]
    out[name] = {{"designs": B, "evaluations": e / B,
                 "margin": {{k: n[k] / B for k in ("mul", "add", "sqrt", "div")}}}}
print(json.dumps(out))
"""


def operation_counts(quick: bool) -> dict[str, Any]:
    """Operations per design of every case, counted in the kernel's Python source (a child
    with ``NUMBA_DISABLE_JIT=1``): slack evaluations (samples and Brent's, per lane) and the
    multiplications, additions, square roots and divisions of the margin (facet normals by
    their Laplace tables, hyperplane shifting, the bounded least squares step by step)."""
    root = str(Path(__file__).resolve().parent.parent)
    code = _COUNT_CHILD.format(root=root, designs=24 if quick else 96)
    env = dict(os.environ, NUMBA_DISABLE_JIT="1", VACTS_KERNELS="jit")
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True
    )
    counts = json.loads(done.stdout.strip().splitlines()[-1])
    for c in counts.values():
        ops = {k: c["evaluations"] * EVAL_OPS[k] + c["margin"][k] for k in EVAL_OPS}
        c["ops"] = ops
        c["flops"] = sum(ops.values())
    return counts


def limit(counts: dict[str, Any], rates: dict[str, float]) -> dict[str, float]:
    """Seconds per design at the machine's rates of each kind of operation, per case."""
    return {name: sum(c["ops"][k] / rates[k] for k in EVAL_OPS) for name, c in counts.items()}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="benchmarks/fused.py", description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="smaller batches")
    ap.add_argument("--json", help="write the figures here")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    doc: dict[str, Any] = {"quick": args.quick}
    doc["distinct"] = distinct(args.quick)
    doc["processes"] = processes(args.quick)
    doc["rates"] = flop_rates(args.quick)
    doc["counts"] = operation_counts(args.quick)
    doc["limit_s"] = limit(doc["counts"], doc["rates"])
    doc["tuned"] = tuned(args.quick)  # last: tune_malloc is process-wide
    doc["seconds"] = time.perf_counter() - t0
    text = json.dumps(doc, indent=1, default=str)
    if args.json:
        Path(args.json).write_text(text)
    else:
        print(text)
    return 0


def fused_rows(doc: dict[str, Any], grid_rate: float | None) -> list[dict[str, Any]]:
    """The rows of ``run.py``'s table (name, size, seconds, rate, ratio, target, met)."""
    d = doc["distinct"]
    B = d["B"]
    lim = doc["limit_s"]
    rows = []

    def row(name, size, seconds, rate, ratio="", target="", met=None):
        rows.append(dict(name=name, size=size, seconds=seconds, rate=rate, ratio=ratio,
                         target=target, met=met))  # fmt: skip

    for case, target in (
        ("five columns", TARGET_DISTINCT),
        ("fully asymmetric", TARGET_DISTINCT),
        ("rigid 6 cables", TARGET_RIGID),
    ):
        c = d[case]
        per_core_limit = 1.0 / lim[case]
        st, one, two = c["staged"], c["fused 1 thread"], c["fused 2 threads"]
        row(f"distinct {case}, staged", B, st["seconds"], st["rate"],
            f"{st['rate'] * lim[case]:.0%} of limit")  # fmt: skip
        ratio = f"{one['rate'] / st['rate']:.1f}x staged; {one['rate'] * lim[case]:.0%} of limit"
        row(f"distinct {case}, fused 1 thread", B, one["seconds"], one["rate"], ratio)
        row(
            f"distinct {case}, fused 2 threads", B, two["seconds"], two["rate"],
            f"{two['rate'] / one['rate']:.2f}x 1 thread; {two['rate'] / (2 * per_core_limit):.0%}"
            " of 2-core limit",
            f">= {target:.0e} /s", two["rate"] >= target,
        )  # fmt: skip
    for threads in (1, 2):
        s = d[f"B256 {threads}"]
        row(f"B=256 call, fused {threads} thread{'s' if threads > 1 else ''}", 256, s["seconds"],
            256 / s["seconds"], f"fixed {s['fixed'] * 1e3:.2f} ms",
            f"<= {TARGET_B256 * 1e3:.1f} ms, fixed <= {TARGET_FIXED * 1e3:.0f} ms"
            if threads == 2 else "",
            (s["seconds"] <= TARGET_B256 and s["fixed"] <= TARGET_FIXED) if threads == 2
            else None)  # fmt: skip
    tu = doc.get("tuned")
    if tu and tu.get("applied"):
        for case, target in (
            ("five columns", TARGET_DISTINCT),
            ("fully asymmetric", TARGET_DISTINCT),
            ("rigid 6 cables", TARGET_RIGID),
        ):
            c, two = tu[case], d[case]["fused 2 threads"]
            row(f"distinct {case}, 2 threads, tune_malloc", tu["B"], c["seconds"], c["rate"],
                f"{c['rate'] / two['rate']:.2f}x untuned", f">= {target:.0e} /s",
                c["rate"] >= target)  # fmt: skip
        t256 = tu["B256"]
        row("B=256 call, 2 threads, tune_malloc", 256, t256, 256 / t256, "",
            f"<= {TARGET_B256 * 1e3:.1f} ms", t256 <= TARGET_B256)  # fmt: skip
    p = doc["processes"]
    ratio = f"2 threads {p['B'] / p['threads']:,.0f} /s; pool start {p['process_start']:.2f} s"
    row("2 forked processes (five columns)", p["B"], p["processes"], p["B"] / p["processes"], ratio)
    for case, c in doc["counts"].items():
        r = 1.0 / lim[case]
        row(f"arithmetic limit, {case}", None, None, r,
            f"{c['flops']:,.0f} flops/design ({c['evaluations']:.0f} slack evaluations); "
            f"core: {doc['rates']['mul'] / 1e9:.1f}e9 mul+add, {doc['rates']['sqrt'] / 1e9:.2f}e9 "
            f"sqrt, {doc['rates']['div'] / 1e9:.2f}e9 div /s", "(per core)")  # fmt: skip
    if grid_rate is not None:
        r = 1.0 / lim["five columns"]
        row("grid e2e --jobs 2 (issue 15)", 1_000_000, None, grid_rate,
            f"{grid_rate / (2 * r):.0%} of 2-core limit", f">= {TARGET_GRID:.0e} pt/s",
            grid_rate >= TARGET_GRID)  # fmt: skip
    return rows


if __name__ == "__main__":
    raise SystemExit(main())
