"""Benchmark tasks that run inside one child process each (see :mod:`benchmarks.common`).

Usage: ``python benchmarks/tasks.py TASK --json OUT.json [options]``; the task writes its
figures to OUT.json.  Tasks:

``baseline``  the per-design pipeline with the LP thrust window (and, for context, the
              per-design closed form) on a random sample of a study's grid, plus the check
              "fast path = LP path" on that sample.
``margin``    batched :func:`vacts_design.model.margin.capacity_margin` on random problems, the
              per-design numpy reference on a sample, and the sample saved for pycapacity.
``profile``   cProfile of one chunk through the runner (evaluate + Arrow table + write).
``crossval``  ``vacts_design.validation.crossval.crossvalidate`` on a modest sample, if it exists.
"""

from __future__ import annotations

import argparse
import cProfile
import importlib
import inspect
import io
import json
import pstats
import sys
import time
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np

if __package__ in (None, ""):
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from benchmarks.reference import (
    evaluate_point_lp,
    hyperplane_shift,
    margin_from_hrep,
    random_margin_problems,
)


def _gather(study, points: np.ndarray) -> dict[str, np.ndarray]:
    """Overrides of arbitrary grid points (not a contiguous slice)."""
    parts = [study.overrides(int(i), int(i) + 1) for i in points]
    return {k: np.concatenate([p[k] for p in parts], axis=0) for k in parts[0]}


def _nanmax_abs(a: np.ndarray, b: np.ndarray) -> float:
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    both = np.isfinite(a) & np.isfinite(b)
    if not both.any():
        return 0.0
    return float(np.max(np.abs(a[both] - b[both])))


def compare_results(fast, slow) -> dict[str, Any]:
    """Agreement of two BatchResults of the same designs (fast path vs LP path)."""
    ft, st = fast.tension, slow.tension
    same_nan = bool(np.array_equal(np.isnan(ft.lo), np.isnan(st.lo)))
    same_nan &= bool(np.array_equal(np.isnan(fast.capacity_margin), np.isnan(slow.capacity_margin)))
    return {
        "designs": int(fast.size),
        "max_abs_tension_lo_N": _nanmax_abs(ft.lo, st.lo),
        "max_abs_tension_hi_N": _nanmax_abs(ft.hi, st.hi),
        "max_abs_gamma_N": _nanmax_abs(fast.capacity_margin, slow.capacity_margin),
        "max_abs_thrust_window_N": _nanmax_abs(ft.thrust_window, st.thrust_window),
        "same_nan_pattern": same_nan,
        "status_agree": int(np.sum(fast.status == slow.status)),
        "limit_hi_agree": int(np.sum(np.all(ft.limit_hi == st.limit_hi, axis=1))),
        "limit_lo_agree": int(np.sum(np.all(ft.limit_lo == st.limit_lo, axis=1))),
    }


def take(res, idx) -> SimpleNamespace:
    """The fields :func:`compare_results` reads, for designs ``idx`` of a BatchResult."""
    t = res.tension
    return SimpleNamespace(
        size=len(idx),
        tension=SimpleNamespace(
            **{k: getattr(t, k)[idx] for k in ("lo", "hi", "thrust_window", "limit_hi", "limit_lo")}
        ),
        capacity_margin=res.capacity_margin[idx],
        status=res.status[idx],
    )


def concat_results(results) -> SimpleNamespace:
    """Stack the fields the comparison reads from per-design results."""
    t = [r.tension for r in results]
    tension = SimpleNamespace(
        **{k: np.concatenate([getattr(x, k) for x in t]) for k in ("lo", "hi", "thrust_window")},
        limit_hi=np.concatenate([x.limit_hi for x in t]),
        limit_lo=np.concatenate([x.limit_lo for x in t]),
    )
    return SimpleNamespace(
        size=len(results),
        tension=tension,
        capacity_margin=np.concatenate([r.capacity_margin for r in results]),
        status=np.concatenate([r.status for r in results]),
    )


# --------------------------------------------------------------------------------------
def task_baseline(args) -> dict[str, Any]:
    from vacts_design.model.pipeline import evaluate_batch, evaluate_point
    from vacts_design.study.spec import load_study

    study = load_study(args.study)
    rng = np.random.default_rng(args.seed)
    n = min(args.points, study.size)
    pts = np.sort(rng.choice(study.size, size=n, replace=False))
    metrics = list(study.metrics)
    ovs = [study.overrides(int(i), int(i) + 1) for i in pts]
    # warm-up (imports, scipy's HiGHS, caches) outside the timing
    evaluate_point_lp(study.system, ovs[0], metrics, source=study.source)
    t0 = time.perf_counter()
    lp = [evaluate_point_lp(study.system, ov, metrics, source=study.source) for ov in ovs]
    t_lp = time.perf_counter() - t0

    # the per-design closed form (evaluate_point, default path) on the same points
    values = [{k: v[0].tolist() for k, v in ov.items()} for ov in ovs]
    evaluate_point(study.system, values[0], source=study.source)
    t0 = time.perf_counter()
    for v in values:
        evaluate_point(study.system, v, source=study.source).columns(metrics)
    t_cf = time.perf_counter() - t0

    # fast batched path on the same points (padded to reach the compiled kernel's batch size)
    extra = rng.choice(study.size, size=max(0, 64 - n), replace=True)
    allpts = np.concatenate([pts, extra])
    fast = evaluate_batch(
        study.system, _gather(study, allpts), size=len(allpts), metrics=metrics, source=study.source
    )
    head = take(fast, np.arange(n))
    check = compare_results(head, concat_results(lp))
    status = {s: int(np.sum(head.status == s)) for s in ("ok", "infeasible", "error")}
    return {
        "points": n,
        "lp_seconds": t_lp,
        "lp_points_per_s": n / t_lp,
        "closed_form_seconds": t_cf,
        "closed_form_points_per_s": n / t_cf,
        "check": check,
        "status_counts": status,
    }


def task_margin(args) -> dict[str, Any]:
    from vacts_design.model.margin import capacity_margin

    d, m, B = args.d, args.m, args.batch
    W, lo, hi, p = random_margin_problems(d, m, B, seed=args.seed)
    capacity_margin(W[:256], lo[:256], hi[:256], p[:256])  # warm-up (index tables)
    best = np.inf
    res = None
    for _ in range(max(1, args.repeat)):
        t0 = time.perf_counter()
        res = capacity_margin(W, lo, hi, p)
        best = min(best, time.perf_counter() - t0)
    assert res is not None
    k = min(args.sample, B)
    t0 = time.perf_counter()
    ref = np.array(
        [margin_from_hrep(*hyperplane_shift(W[b], lo[b], hi[b]), p[b]) for b in range(k)]
    )
    t_ref = time.perf_counter() - t0
    if args.save:
        np.savez(args.save, W=W[:k], lo=lo[:k], hi=hi[:k], p=p[:k], gamma=res.gamma[:k])
    return {
        "d": d,
        "m": m,
        "batch": B,
        "seconds": best,
        "designs_per_s": B / best,
        "inside": int(np.sum(res.inside)),
        "status_ok": int(np.sum(res.status == "ok")),
        "reference_designs": k,
        "reference_seconds": t_ref,
        "reference_designs_per_s": k / t_ref,
        "max_abs_gamma_vs_reference_N": float(np.max(np.abs(res.gamma[:k] - ref))),
        "gamma_scale_N": float(np.max(np.abs(ref))),
    }


def task_profile(args) -> dict[str, Any]:
    from vacts_design.study.runner import chunk_table, plan_study
    from vacts_design.study.spec import load_study
    from vacts_design.study.storage import write_chunk

    study = load_study(args.study)
    chunks = Path(args.chunks_dir)
    chunks.mkdir(parents=True, exist_ok=True)
    plan = plan_study(study, chunk_size=study.size, chunks_dir=chunks)
    # warm-up on a small chunk: the compiled kernels' cache, index tables and the modules
    # imported lazily by the first chunk of a process (paid once per worker)
    chunk_table(plan_study(study, chunk_size=64, chunks_dir=chunks), 0)
    prof = cProfile.Profile()
    t0 = time.perf_counter()
    prof.enable()
    table, meta = chunk_table(plan, 0)
    write_chunk(plan.chunks_dir, 0, plan.n_chunks, table, meta)
    prof.disable()
    wall = time.perf_counter() - t0
    st = pstats.Stats(prof)
    total = max(st.total_tt, 1e-12)

    def short(func) -> str:
        file, line, name = func
        path = Path(file)
        where = f"{path.parent.name}/{path.name}" if path.suffix == ".py" else file
        return f"{where}:{line}({name})" if line else name

    rows = []
    for func, (_cc, nc, tt, ct, _) in st.stats.items():
        rows.append({"function": short(func), "calls": nc, "tottime": tt, "cumtime": ct})
    by_tot = sorted(rows, key=lambda r: -r["tottime"])[: args.top]
    by_cum = sorted(rows, key=lambda r: -r["cumtime"])[: args.top]
    # stages: cumulative time of the functions that make up one chunk
    stages_want = {
        "chunk_table": "runner.py:chunk_table",
        "evaluate_batch": "pipeline.py:evaluate_batch",
        "build_system": "system.py:build_system",
        "fused pass (_fused_spaces)": "pipeline.py:_fused_spaces",
        "  fused kernel (compiled)": "dispatch.py:fused_kernel",
        "tension_space (staged)": "pipeline.py:tension_space",
        "tension kernel (compiled)": "dispatch.py:tension_intervals_kernel",
        "kernel pack": "packing.py:pack",
        "capacity_margin": "margin.py:capacity_margin",
        "  hyperplane shifting (_inside_pass)": "margin.py:_inside_pass",
        "  QP distance (outside designs)": "margin.py:distance_to_zonotope",
        "    compiled BVLS (box_ls_active_set)": "dispatch.py:box_ls_active_set",
        "wrench_matrix + required set": "wrench.py:wrench_matrix",
        "BatchResult.columns": "pipeline.py:columns",
        "BatchResult.reasons": "pipeline.py:reasons",
        "Arrow conversion (_to_arrow)": "runner.py:_to_arrow",
        "write_chunk": "storage.py:write_chunk",
    }
    stages = {}
    for label, key in stages_want.items():
        file, name = key.split(":")
        ct = sum(
            r["cumtime"]
            for r in rows
            if r["function"].endswith(f"({name})") and f"/{file}:" in r["function"]
        )
        stages[label] = ct
    buf = io.StringIO()
    pstats.Stats(prof, stream=buf).sort_stats("tottime").print_stats(args.top)
    pstats.Stats(prof, stream=buf).sort_stats("cumulative").print_stats(args.top)
    Path(args.text).write_text(buf.getvalue())
    return {
        "points": study.size,
        "wall_s": wall,
        "profiled_total_s": total,
        "top_tottime": by_tot,
        "top_cumtime": by_cum,
        "stages_s": stages,
        "status": meta.get("status"),
    }


def task_crossval(args) -> dict[str, Any]:
    try:
        mod = importlib.import_module("vacts_design.validation.crossval")
    except ModuleNotFoundError as exc:
        if exc.name != "vacts_design.validation.crossval":
            raise
        return {"available": False, "note": "vacts_design.validation.crossval does not exist"}
    fn = getattr(mod, "crossvalidate", None)
    if fn is None:
        return {"available": False, "note": "vacts_design.validation.crossval has no crossvalidate"}
    sig = inspect.signature(fn)
    wanted = {
        "n_designs": args.samples,
        "n_tension": args.tension,
        "n_rigid": args.rigid,
        "seed": args.seed,
    }
    kwargs = {k: v for k, v in wanted.items() if k in sig.parameters}
    t0 = time.perf_counter()
    out = fn(**kwargs)
    wall = time.perf_counter() - t0
    fmt = getattr(mod, "format_summary", None)
    text = fmt(out) if callable(fmt) else None
    summary = summarize_crossval(out)
    short = {}
    if isinstance(out, dict):
        for key in ("max_abs_dgamma", "max_abs_dt", "tolerance"):
            if key in out:
                short[key] = out[key]
    return {
        "available": True,
        "signature": str(sig),
        "kwargs": kwargs,
        "seconds": wall,
        "text": text,
        "largest": short,
        "summary": summary,
    }


def summarize_crossval(out: Any) -> Any:
    """JSON-ready summary of whatever crossvalidate returns (largest disagreements)."""
    if hasattr(out, "to_dict") and callable(out.to_dict):
        try:
            return json.loads(json.dumps(out.to_dict(), default=str))
        except Exception:
            pass
    if hasattr(out, "__dataclass_fields__"):
        import dataclasses

        out = dataclasses.asdict(out)
    try:
        return json.loads(json.dumps(out, default=str))
    except Exception:
        return str(out)[:2000]


TASKS = {
    "baseline": task_baseline,
    "margin": task_margin,
    "profile": task_profile,
    "crossval": task_crossval,
}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="benchmarks/tasks.py")
    p.add_argument("task", choices=sorted(TASKS))
    p.add_argument("--json", required=True, help="write the figures here")
    p.add_argument("--study", help="study file (baseline, profile)")
    p.add_argument("--points", type=int, default=100)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--d", type=int, default=3)
    p.add_argument("--m", type=int, default=3)
    p.add_argument("--batch", type=int, default=100_000)
    p.add_argument("--repeat", type=int, default=2)
    p.add_argument("--sample", type=int, default=200)
    p.add_argument("--save", help="margin: save the sample (npz) for pycapacity")
    p.add_argument("--chunks-dir", default="benchmarks/out/profile/chunks")
    p.add_argument("--text", default="benchmarks/out/profile.txt")
    p.add_argument("--top", type=int, default=25)
    p.add_argument("--samples", type=int, default=2000, help="crossval: γ designs")
    p.add_argument("--tension", type=int, default=30, help="crossval: LP tension designs")
    p.add_argument("--rigid", type=int, default=20, help="crossval: rigid-body designs")
    args = p.parse_args(argv)
    result = TASKS[args.task](args)
    Path(args.json).write_text(json.dumps(result, indent=1, default=float))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
