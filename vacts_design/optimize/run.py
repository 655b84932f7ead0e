"""``vacts optimize STUDY``: every problem of an optimisation study, in lockstep, into a run
directory; checkpoints every generation, ``--resume``, outputs.

Run directory (default ``results/<name>/``):

``study.yaml``, ``system.yaml``
    The resolved study and system (after ``set``).
``optima.parquet``
    One row per problem (grid point × architecture × combination of choices): the sweep
    values, the variables of its best design, its objective and constraint values, every
    metric of that design re-evaluated, ``admissible`` (every ``G ≤ 0``), ``chosen`` (the
    best combination of its point and architecture), ``status``/``reason``, ``note`` (why a
    problem has no admissible design: the least-infeasible one and the constraint it breaks;
    where the design was found by another problem's optimisation) and the formation as JSON.
    One objective: the best design the problem sees among those every optimisation of its
    group ended with (:mod:`vacts_design.optimize.exchange`), ``found_by`` (the problem
    whose optimisation found it), ``own:<variable>`` (the problem's own optimum) and
    ``own_objective:<metric>`` (what that reaches there).  Multi-objective problems give
    their knee design here.
``pareto.parquet``
    Multi-objective problems and ``fronts``: every non-dominated admissible design
    (variables, objectives, constraint values, ``active[...]``: the constraints within
    :data:`ACTIVE_TOL` of their bound, ``knee``).
``history.parquet``
    Per problem and generation: evaluations, best objective, feasible fraction (of the
    population for DE, of the generation's offspring for NSGA-II, of the chunk for Sobol),
    hypervolume of the front (multi-objective).
``sensitivity.parquet``
    One-at-a-time sweeps of each variable around the best design of problems without a
    sweep (the first objective and admissibility), drawn with the batched core.
``best-<architecture>.yaml`` (no sweep) or ``best/<problem>.yaml``
    Complete system configs of the chosen designs: ``vacts point FILE`` gives their numbers.
``provenance.json``, ``figures/``, ``report.html``
``checkpoints/checkpoint-<k>.pkl``
    The engines after the last finished generation (one file per process); ``--resume``
    continues from them and ends with the result an uninterrupted run gives.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
import os
import pickle
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from ..base.errors import ConfigError, RunError
from ..config.overrides import override_system
from ..config.paths import get_path
from ..config.yamlio import dump_yaml
from ..model.constraints import apply_constraints
from ..study.pool import fork_available, map_shared
from ..study.provenance import collect
from ..study.storage import (
    RunDirectory,
    RunLock,
    resolve_run_dir,
    with_units,
    write_atomic,
    write_json_atomic,
)
from .engines import Engine, advance, better, make_engine, nondominated
from .evaluate import Evaluation, evaluate_rows, evaluation_of, metrics_of, overrides_of
from .exchange import exchange
from .spec import OptimizationStudy, Problem, load_optimization

__all__ = ["ACTIVE_TOL", "SENSITIVITY_POINTS", "knee_index", "run_optimization"]

#: A constraint is *active* at a design when its scaled violation is within this of 0.
ACTIVE_TOL = 1e-3
#: Values per variable of the one-at-a-time sensitivity sweeps.
SENSITIVITY_POINTS = 41
_CODE_DIRS = ("base", "config", "kernels", "model", "study", "optimize")


# --------------------------------------------------------------------------------------
# fingerprint, checkpoints
# --------------------------------------------------------------------------------------
def _code_hash() -> str:
    h = hashlib.sha256()
    pkg = Path(__file__).resolve().parents[1]
    for p in sorted(p for d in _CODE_DIRS for p in (pkg / d).glob("*.py")):
        h.update(p.relative_to(pkg).as_posix().encode())
        with contextlib.suppress(OSError):
            h.update(p.read_bytes())
    return h.hexdigest()


def _versions() -> dict[str, str | None]:
    import importlib.metadata

    out: dict[str, str | None] = {}
    for name in ("scipy", "pymoo", "moocore", "numba", "numpy"):
        try:
            out[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            out[name] = None
    return out


def fingerprint(opt: OptimizationStudy) -> str:
    """What a checkpoint must match to be resumed: the resolved study, the system, the
    problems, the code and the optimisers' versions."""
    doc = {
        "study": opt.resolved(),
        "system": opt.study.system,
        "problems": [[p.pid, p.seed, p.budget, p.method] for p in opt.problems],
        "code": _code_hash(),
        "versions": _versions(),
    }
    return hashlib.sha256(json.dumps(doc, sort_keys=True, default=str).encode()).hexdigest()


#: Seconds between two checkpoints of a process's engines (after its first generation,
#: then after the first generation that ends this long after the last checkpoint, and
#: after its last).  Pickling every engine after every generation was a fifth of the
#: optimisation loop (constrained_width_small: 1.1 of 5.7 s); a kill now loses at most
#: this much work, and --resume still ends with the numbers of an uninterrupted run.
CHECKPOINT_SECONDS = 2.0


def _checkpoint_dir(run: Path) -> Path:
    return run / "checkpoints"


def _write_checkpoint(
    path: Path, fp: str, engines: dict[str, Engine], done: dict[str, bytes] | None = None
) -> None:
    """Every engine, pickled one by one (``done``: the bytes of the finished ones, which do
    not change), in one file written atomically."""
    parts = {}
    for pid, e in engines.items():
        b = done.get(pid) if done is not None else None
        if b is None:
            b = pickle.dumps(e, protocol=pickle.HIGHEST_PROTOCOL)
            if e.done and done is not None:
                done[pid] = b
        parts[pid] = b
    data = pickle.dumps({"fingerprint": fp, "engines": parts}, protocol=pickle.HIGHEST_PROTOCOL)
    write_atomic(path, data, durable=False)


def _load_checkpoints(run: Path, fp: str) -> tuple[dict[str, Engine], list[str]]:
    """Engines of every checkpoint file of the same fingerprint (the most advanced state of
    each problem), and notes on the files that were not used."""
    engines: dict[str, Engine] = {}
    notes: list[str] = []
    d = _checkpoint_dir(run)
    for p in sorted(d.glob("checkpoint-*.pkl")) if d.is_dir() else []:
        try:
            data = pickle.loads(p.read_bytes())
        except Exception as exc:  # a damaged file: start those problems again
            notes.append(f"{p.name}: unreadable ({type(exc).__name__})")
            continue
        if not isinstance(data, dict) or data.get("fingerprint") != fp:
            notes.append(f"{p.name}: another study, code or version")
            continue
        for pid, blob in data["engines"].items():
            e = pickle.loads(blob)
            cur = engines.get(pid)
            if cur is None or (e.evaluations, e.generation) > (cur.evaluations, cur.generation):
                engines[pid] = e
    return engines, notes


# --------------------------------------------------------------------------------------
# the lockstep loop
# --------------------------------------------------------------------------------------
def _drive(
    opt: OptimizationStudy,
    pids: Sequence[str],
    engines: dict[str, Engine],
    checkpoint: Path,
    fp: str,
    bar: Any = None,
) -> dict[str, Engine]:
    problems = {p.pid: p for p in opt.problems}
    mine = {pid: engines.get(pid) or make_engine(problems[pid]) for pid in pids}
    source = opt.source

    def evaluate(probs: list[Problem], X: list[np.ndarray]) -> list[Evaluation]:
        return evaluate_rows(probs, X, source=source)

    t0 = time.perf_counter()
    start_evals = sum(e.evaluations for e in mine.values())
    finished: dict[str, bytes] = {}
    saved = -math.inf  # when the last checkpoint was written
    while not all(e.done for e in mine.values()):
        rows = advance(mine, problems, evaluate)
        now = time.perf_counter()
        last = all(e.done for e in mine.values())
        if now - saved >= CHECKPOINT_SECONDS or last:
            _write_checkpoint(checkpoint, fp, mine, finished)
            saved = now
        if bar is not None:
            bar.update(rows)
            done = sum(e.done for e in mine.values())
            gen = max(e.generation for e in mine.values())
            best = max((e.last_best for e in mine.values()), default=math.nan, key=_nan_low)
            rate = (sum(e.evaluations for e in mine.values()) - start_evals) / max(
                time.perf_counter() - t0, 1e-9
            )
            bar.set_postfix_str(
                f"gen {gen}, best {best:.4g}, {rate:.3g} designs/s, {done}/{len(mine)} done"
            )
    return mine


def _nan_low(x: float) -> float:
    return -math.inf if not np.isfinite(x) else x


def _share(opt: OptimizationStudy, jobs: int) -> list[list[str]]:
    """The problems (twins aside) cut into ``jobs`` runs of nearly equal budget, in group
    order: each share batches whole groups but for at most the one it is cut in."""
    probs = sorted((p for p in opt.problems if p.twin_of is None), key=lambda p: (p.group, p.index))
    total = sum(p.budget for p in probs)
    shares: list[list[str]] = [[] for _ in range(jobs)]
    acc = 0
    for p in probs:
        k = min(jobs - 1, int(acc * jobs / max(total, 1)))
        shares[k].append(p.pid)
        acc += p.budget
    return [s for s in shares if s]


# --------------------------------------------------------------------------------------
# results
# --------------------------------------------------------------------------------------
def knee_index(F: np.ndarray) -> int:
    """The knee of a front (objectives minimised, rows): with two objectives the point
    farthest from the chord between the two extremes (objectives scaled to [0, 1]); with more,
    the point nearest the ideal point."""
    F = np.asarray(F, dtype=np.float64)
    if len(F) <= 2:
        return 0
    lo, hi = F.min(axis=0), F.max(axis=0)
    Z = (F - lo) / np.where(hi > lo, hi - lo, 1.0)
    if F.shape[1] == 2:
        a, b = Z[np.argmin(Z[:, 0])], Z[np.argmin(Z[:, 1])]
        d = b - a
        n = np.hypot(*d)
        if n > 0:
            dist = np.abs(d[0] * (Z[:, 1] - a[1]) - d[1] * (Z[:, 0] - a[0])) / n
            return int(np.argmax(dist))
    return int(np.argmin(np.linalg.norm(Z, axis=1)))


def _evaluate_designs(problems: list[Problem], X: list[np.ndarray], source: str):
    """Evaluation and result columns of designs ``X[k]`` of ``problems[k]`` (one group)."""
    from ..model.pipeline import evaluate_batch

    out = []
    ov = overrides_of(problems, X)
    n = sum(len(x) for x in X)
    p0 = problems[0]
    metrics = list(dict.fromkeys([*metrics_of(p0), "geometry", "tension_bounds"]))
    res = evaluate_batch(
        p0.system, ov, size=n, architecture=p0.architecture, metrics=metrics, source=source
    )
    res = apply_constraints(res, p0.constraints)
    ev = evaluation_of(p0, res)
    cols: dict[str, Any] = dict(res.columns(metrics))
    assert res.system.bounds is not None and res.system.payload_position is not None
    bounds = np.broadcast_to(res.system.bounds, (n, 3, 2))
    for a, ax in enumerate("xyz"):
        cols[f"bound:{ax}_lower"] = bounds[:, a, 0]
        cols[f"bound:{ax}_upper"] = bounds[:, a, 1]
    cols["payload_z"] = np.broadcast_to(res.system.payload_position, (n, 3))[:, 2]
    geo = [res.point(b).get("geometry") for b in range(n)]
    off = 0
    for x in X:
        sl = slice(off, off + len(x))
        sub = Evaluation(F=ev.F[sl], G=ev.G[sl], values=ev.values[sl])
        out.append((sub, {k: np.asarray(v)[sl] for k, v in cols.items()}, geo[sl]))
        off += len(x)
    return out


def _by_group(problems: Sequence[Problem]) -> dict[str, list[Problem]]:
    out: dict[str, list[Problem]] = {}
    for p in problems:
        out.setdefault(p.group, []).append(p)
    return out


def _design_config(p: Problem, x: np.ndarray) -> dict:
    """The complete system config of design ``x`` of problem ``p``."""
    values: dict[str, Any] = {"architecture": p.architecture}
    values.update(p.point_values)
    values.update({v.key: float(xi) for v, xi in zip(p.variables, x, strict=True)})
    return override_system(p.system, values, source=p.pid, label="design")


def _constraint_names(p: Problem) -> list[str]:
    return [c.text for c in p.constraints] + ["computable"]


def _note(p: Problem, G: np.ndarray) -> str:
    if (G <= 0).all():
        return ""
    names = _constraint_names(p)
    k = int(np.argmax(G))
    return (
        f"no admissible design: the least-infeasible one breaks {names[k]} "
        f"(scaled violation {G[k]:.3g})"
    )


def _finish(opt: OptimizationStudy, engines: dict[str, Engine]) -> dict[str, Any]:
    """Evaluate the designs every problem returns; the tables of the run."""
    source = opt.source
    axes = opt.study.axes
    singles = [p for p in opt.problems if len(p.objectives) == 1]
    multis = [p for p in opt.problems if len(p.objectives) > 1]
    rows: list[dict[str, Any]] = []
    pareto: list[dict[str, Any]] = []
    knees: dict[str, np.ndarray] = {}
    exchanged: dict[str, Any] = {
        "groups": 0,
        "problems": 0,
        "adopted": 0,
        "rows": 0,
        "seconds": 0.0,
    }
    # single objective: the best design each problem sees, its engine's or another's of its
    # group (exchange)
    for group in _by_group(singles).values():
        own = [np.asarray(engines[p.pid].result()["x"], dtype=np.float64) for p in group]
        t = time.perf_counter()
        ex = exchange(group, own, source)
        exchanged["seconds"] += time.perf_counter() - t
        exchanged["groups"] += 1
        exchanged["problems"] += len(group)
        exchanged["adopted"] += ex.adopted
        exchanged["rows"] += ex.rows
        X = [x[None, :] for x in ex.x]
        for k, (p, x, (ev, cols, geo)) in enumerate(
            zip(group, X, _evaluate_designs(group, X, source), strict=True)
        ):
            row = _row(p, x[0], ev, cols, geo, 0, engines[p.pid], axes)
            row["found_by"] = group[ex.source[k]].pid
            for v, xi in zip(p.variables, own[k], strict=True):
                row[f"own:{v.key}"] = float(xi)
            for o, val in zip(p.objectives, ex.own_values[k], strict=True):
                row[f"own_objective:{o.metric}"] = float(val)
            if ex.source[k] != k:
                row["note"] = _sentence_join(
                    row["note"],
                    f"the design found by the optimisation of {row['found_by']} (its own "
                    f"optimisation reached {_own_text(p, ex.own_values[k])})",
                )
            rows.append(row)
    # several objectives: the admissible non-dominated designs of its front
    for group in _by_group(multis).values():
        X = []
        for p in group:
            r = engines[p.pid].result()
            fx = np.asarray(r.get("front_X", r.get("x")), dtype=np.float64).reshape(-1, p.n_var)
            X.append(fx if len(fx) else np.asarray(r["x"], dtype=np.float64)[None, :])
        for p, x, (ev, cols, geo) in zip(
            group, X, _evaluate_designs(group, X, source), strict=True
        ):
            feas = ev.feasible
            if feas.any():
                idx = np.flatnonzero(feas)
                idx = idx[nondominated(ev.F[idx])]
                idx = idx[np.lexsort(ev.F[idx].T[::-1])]  # sorted by the first objective
            else:  # the least infeasible
                idx = np.array([int(np.argmin(ev.violation))])
            k = idx[knee_index(ev.F[idx])] if feas.any() else idx[0]
            knees[p.pid] = x[k]
            for j in idx:
                pareto.append(_pareto_row(p, x[j], ev, cols, j, bool(j == k), axes))
            rows.append(_row(p, x[k], ev, cols, geo, k, engines[p.pid], axes))
    _choose(rows)
    return {"rows": rows, "pareto": pareto, "knees": knees, "exchange": exchanged}


def _own_text(p: Problem, values: np.ndarray) -> str:
    """``γ = 1.586 N`` (another metric: ``width_y = 0.8``, in the metric's unit)."""
    return ", ".join(
        f"γ = {float(v):.4g} N" if o.metric == "capacity_margin" else f"{o.metric} = {float(v):.4g}"
        for o, v in zip(p.objectives, values, strict=True)
    )


def _sentence_join(a: str, b: str) -> str:
    return f"{a}; {b}" if a else b


def _base(p: Problem, axes: Sequence[Any] = ()) -> dict[str, Any]:
    out: dict[str, Any] = {
        "problem": p.pid,
        "kind": p.kind,
        "front": p.label,
        "point": -1 if p.point is None else p.point,
    }
    values = dict(p.point_values)
    for a in axes:  # a front has no grid point: the values its system has
        if a.key not in values:
            v = get_path(p.system, a.targets[0])
            values[a.key] = v if v is None or isinstance(v, str | list) else float(v)
    for key, v in values.items():
        if isinstance(v, list):
            for i, vi in enumerate(v):
                out[f"{key}[{i}]"] = float(vi)
        else:
            out[key] = v
    out["architecture"] = p.architecture
    out["choices"] = json.dumps(p.combination, sort_keys=True)
    for k, v in p.combination.items():
        out[k] = str(v)
    return out


def _row(p, x, ev, cols, geo, j, engine, axes=()) -> dict[str, Any]:
    out = _base(p, axes)
    for v, xi in zip(p.variables, x, strict=True):
        out[v.key] = float(xi)
    for o, val in zip(p.objectives, ev.values[j], strict=True):
        out[f"objective:{o.metric}"] = float(val)
    for name, g in zip(_constraint_names(p), ev.G[j], strict=True):
        out[f"violation:{name}"] = float(g)
    out["admissible"] = bool((ev.G[j] <= 0).all())
    out["chosen"] = False
    out["evaluations"] = int(engine.evaluations)
    out["method"] = p.method
    out["note"] = _note(p, ev.G[j])
    for k, v in cols.items():
        out[k] = v[j].item() if hasattr(v[j], "item") else v[j]
    out["formation"] = json.dumps(geo[j])
    return out


def _pareto_row(p, x, ev, cols, j, knee, axes=()) -> dict[str, Any]:
    out = _base(p, axes)
    for v, xi in zip(p.variables, x, strict=True):
        out[v.key] = float(xi)
    for o, val in zip(p.objectives, ev.values[j], strict=True):
        out[f"objective:{o.metric}"] = float(val)
    for name, g in zip(_constraint_names(p), ev.G[j], strict=True):
        out[f"violation:{name}"] = float(g)
        out[f"active:{name}"] = bool(g >= -ACTIVE_TOL)
    out["admissible"] = bool((ev.G[j] <= 0).all())
    out["knee"] = knee
    for k in ("capacity_margin_N", "status", "reason"):
        if k in cols:
            v = cols[k][j]
            out[k] = v.item() if hasattr(v, "item") else v
    return out


def _choose(rows: list[dict[str, Any]]) -> None:
    """Mark the best combination of choices of every (point or front, architecture)."""
    best: dict[tuple, int] = {}
    for i, r in enumerate(rows):
        key = (r["kind"], r["front"], r["point"], r["architecture"])
        obj = next(k for k in r if k.startswith("objective:"))
        viol = sum(max(v, 0.0) for k, v in r.items() if k.startswith("violation:"))
        f = -r[obj] if np.isfinite(r[obj]) else math.inf
        cur = best.get(key)
        if cur is None:
            best[key] = i
            continue
        rc = rows[cur]
        fc = -rc[obj] if np.isfinite(rc[obj]) else math.inf
        vc = sum(max(v, 0.0) for k, v in rc.items() if k.startswith("violation:"))
        if better(f, viol, fc, vc):
            best[key] = i
    for i in best.values():
        rows[i]["chosen"] = True


def _sensitivity(opt: OptimizationStudy, rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One-at-a-time sweeps of each variable around the chosen designs of the problems
    without a sweep (the grid of a constrained-space study is its own sensitivity)."""
    problems = {p.pid: p for p in opt.problems}
    out: list[dict[str, Any]] = []
    for r in rows:
        p = problems[r["problem"]]
        if not r["chosen"] or p.point_values or p.kind != "point" or not p.variables:
            continue
        x0 = np.array([r[v.key] for v in p.variables], dtype=np.float64)
        Xs = []
        for k, v in enumerate(p.variables):
            X = np.repeat(x0[None, :], SENSITIVITY_POINTS, axis=0)
            X[:, k] = np.linspace(v.lo, v.hi, SENSITIVITY_POINTS)
            Xs.append(X)
        X = np.concatenate(Xs)
        ev = evaluate_rows([p], [X], source=opt.source)[0]
        for k, v in enumerate(p.variables):
            sl = slice(k * SENSITIVITY_POINTS, (k + 1) * SENSITIVITY_POINTS)
            for x, val, g in zip(X[sl, k], ev.values[sl, 0], ev.G[sl], strict=True):
                out.append(
                    {
                        "problem": p.pid,
                        "architecture": p.architecture,
                        "variable": v.key,
                        "value": float(x),
                        "optimum": float(x0[k]),
                        "objective": p.objectives[0].metric,
                        "objective_value": float(val),
                        "admissible": bool((g <= 0).all()),
                    }
                )
    return out


def _table(rows: list[dict[str, Any]]) -> pa.Table:
    names: list[str] = []
    for r in rows:
        for k in r:
            if k not in names:
                names.append(k)
    table = pa.table({k: [r.get(k) for r in rows] for k in names})
    return table.cast(with_units(table.schema))  # every numeric column's unit, as metadata


def _write_parquet(path: Path, rows: list[dict[str, Any]]) -> None:
    if not rows:
        with contextlib.suppress(FileNotFoundError):
            path.unlink()
        return
    import io

    sink = io.BytesIO()
    pq.write_table(_table(rows), sink, compression="zstd")
    write_atomic(path, sink.getvalue())


def _history(opt: OptimizationStudy, engines: dict[str, Engine]) -> list[dict[str, Any]]:
    out = []
    for p in opt.problems:
        for h in engines[p.pid].history:
            out.append(
                {
                    "problem": p.pid,
                    "kind": p.kind,
                    "front": p.label,
                    "point": -1 if p.point is None else p.point,
                    "architecture": p.architecture,
                    "method": p.method,
                    **h,
                }
            )
    return out


def _write_best(run: Path, opt: OptimizationStudy, result: dict[str, Any]) -> list[str]:
    problems = {p.pid: p for p in opt.problems}
    written = []
    single = not opt.study.axes
    best_dir = run / "best"
    for old in [*run.glob("best-*.yaml"), *(best_dir.glob("*.yaml") if best_dir.is_dir() else [])]:
        old.unlink()
    for r in result["rows"]:
        if not r["chosen"]:
            continue
        p = problems[r["problem"]]
        x = np.array([r[v.key] for v in p.variables], dtype=np.float64)
        config = _design_config(p, x)
        head = (
            f"# {opt.name}: the best design of problem {p.pid} ({p.architecture}"
            + (f", {json.dumps(p.point_values)}" if p.point_values else "")
            + (f", front {p.label} knee" if p.kind == "front" else "")
            + f"); {r['note'] or 'admissible'}\n"
        )
        if single and p.kind == "point":
            path = run / f"best-{p.architecture}.yaml"
        else:
            best_dir.mkdir(exist_ok=True)
            path = best_dir / f"{p.pid.rsplit('-c', 1)[0]}.yaml"
        write_atomic(path, (head + dump_yaml(config)).encode("utf-8"))
        written.append(path.relative_to(run).as_posix())
    return written


# --------------------------------------------------------------------------------------
# the run
# --------------------------------------------------------------------------------------
def run_optimization(
    study_path: str | os.PathLike,
    *,
    out: str | os.PathLike | None = None,
    resume: bool = False,
    jobs: int = 1,
    progress: bool = False,
    report: bool = True,
) -> Path:
    """Run an optimisation study (:mod:`vacts_design.optimize.spec`) into a run directory
    and return its path.

    ``jobs`` processes share the problems (whole groups each; this process is one of them);
    every number is the same whatever ``jobs``, since each problem's seed and batch rows do
    not depend on what runs beside it.  ``resume`` continues from the checkpoints of an
    interrupted run of the same study (and code).
    """
    if isinstance(jobs, bool) or not isinstance(jobs, int) or not (jobs >= 1 or jobs == -1):
        raise ConfigError("--jobs", "", "a positive number of processes (or -1: all CPUs)", jobs)
    if jobs == -1:
        jobs = os.cpu_count() or 1
    t_start = time.time()
    opt = load_optimization(study_path)
    run = resolve_run_dir(out, opt.name)
    rd = RunDirectory(run)
    rd.create(opt.name)
    with RunLock(rd.lock_path, takeover=resume) as lock:
        ck = _checkpoint_dir(run)
        ck.mkdir(exist_ok=True)
        write_atomic(run / "study.yaml", dump_yaml(opt.resolved()).encode("utf-8"))
        write_atomic(run / "system.yaml", dump_yaml(opt.study.system).encode("utf-8"))
        with contextlib.suppress(FileNotFoundError):
            (run / "provenance.json").unlink()
        fp = fingerprint(opt)
        engines: dict[str, Engine] = {}
        notes: list[str] = []
        if resume:
            engines, notes = _load_checkpoints(run, fp)
            if not engines:  # said, not silent: the user asked to continue something
                notes.append("no checkpoint of this study to resume from: started afresh")
                print(f"vacts: note: {run}: no checkpoint of this study to resume from; "
                      "starting afresh", file=sys.stderr)  # fmt: skip
        engines = {pid: e for pid, e in engines.items() if pid in {p.pid for p in opt.problems}}
        reused = {pid: (e.evaluations, e.done) for pid, e in engines.items()}
        for old in ck.glob("checkpoint-*.pkl"):
            old.unlink()
        if engines:
            _write_checkpoint(ck / "checkpoint-0.pkl", fp, engines)
        shares = _share(opt, jobs if fork_available() else 1)
        total = sum(p.budget for p in opt.problems if p.twin_of is None)
        bar = None
        if progress:
            from ..base.progress import progress_bar

            bar = progress_bar(
                total=total,
                initial=sum(e.evaluations for e in engines.values()),
                unit="design",
                unit_scale=True,
                desc=opt.name,
            )
        p0 = time.perf_counter()
        try:
            if len(shares) == 1:
                done = _drive(opt, shares[0], engines, ck / "checkpoint-0.pkl", fp, bar)
            else:

                def job(k: int, here: bool = False) -> dict[str, Engine]:
                    return _drive(
                        opt,
                        shares[k],
                        engines,
                        ck / f"checkpoint-{k}.pkl",
                        fp,
                        bar if here else None,
                    )

                done = {}
                for part in map_shared(
                    job, lambda k: job(k, True), range(len(shares)), len(shares)
                ):
                    done.update(part)
        finally:
            if bar is not None:
                bar.close()
        for p in opt.problems:  # a twin takes its original's result
            if p.twin_of is not None:
                done[p.pid] = done[p.twin_of]
        p1 = time.perf_counter()
        result = _finish(opt, done)
        sens = _sensitivity(opt, result["rows"])
        _write_parquet(run / "optima.parquet", result["rows"])
        _write_parquet(run / "pareto.parquet", result["pareto"])
        _write_parquet(run / "history.parquet", _history(opt, done))
        _write_parquet(run / "sensitivity.parquet", sens)
        best_files = _write_best(run, opt, result)
        evaluations = {
            p.pid: int(done[p.pid].evaluations) for p in opt.problems if p.twin_of is None
        }
        n_eval = sum(evaluations.values())
        n_new = n_eval - sum(v for v, _ in reused.values())
        extra = {
            "run_dir": str(run.resolve()),
            "method": opt.method,
            "seed": opt.seed,
            "budget": opt.budget,
            "population": opt.population,
            # designs per generation as run: the population adjusted to each budget
            "members_per_problem": {
                p.pid: done[p.pid].members for p in opt.problems if p.twin_of is None
            },
            "polish": opt.polish,
            "problems": len(opt.problems),
            "evaluations": n_eval,
            "evaluations_per_problem": evaluations,
            "evaluations_this_run": n_new,
            "optimizer_wall_s": p1 - p0,
            "evaluations_per_second": n_new / (p1 - p0) if p1 > p0 else None,
            "resumed": bool(resume),
            "problems_resumed": len(reused),
            "checkpoint_notes": notes,
            "lock_taken_over": lock.took_over,
            "fingerprint": fp,
            "optimizer_versions": _versions(),
            "exchange": result["exchange"],
            "best_files": best_files,
            "architectures": list(opt.study.compare),
        }
        prov = collect(
            opt.study,
            start=t_start,
            end=time.time(),
            points=len(opt.problems),
            rows=n_eval,
            points_computed=n_new,
            jobs=jobs,
            backend="processes" if len(shares) > 1 else "this process",
            extra=extra,
        )
        write_json_atomic(run / "provenance.json", prov)
        if report:
            try:
                from .report import build_optimization_report

                build_optimization_report(run)
            except RunError:
                raise
            except Exception as exc:
                raise RunError(
                    f"{run}: results written, but the report failed ({type(exc).__name__}: "
                    f"{' '.join(str(exc).split())}); rebuild it with `vacts report {run}`"
                ) from exc
    return run
