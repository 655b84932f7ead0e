"""Benchmark of the optimiser (issue 12): its own overhead, and a 10^5-evaluation run.

    python benchmarks/optimize.py --json OUT.json [--de 20000] [--nsga 8000] [--big 100000]

Problem: the Table II VACTS in a 1.6 m corridor (``fits == true``), six variables (the three
inclinations and the three azimuths).

* ``de`` / ``nsga2``: one optimisation through the lockstep driver
  (:func:`vacts_design.optimize.engines.advance`), every batch of rows it evaluates recorded;
  then the same rows through :func:`vacts_design.optimize.evaluate.evaluate_rows` alone, in
  the same batches.  ``ratio`` = (designs/s through the optimiser) / (designs/s of the
  evaluation alone), the best of each over the runs: 1 means the optimiser costs nothing on
  top of the model, the target is >= 0.5 (the optimiser adds no more than the evaluator's
  own time).  ``own_us_per_design``: the optimiser's own time (wall time of the run outside
  the evaluation calls) per design, which does not depend on the model's speed.
* ``big``: the wall time of one DE run of 10^5 evaluations of the six variables (population
  50 per variable: 300 members, 332 generations, polish included), target < 5 s.

Run by ``benchmarks/run.py`` (``--only optimize``) in a child process; timings are the best
of ``--repeat`` runs.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

if __package__ in (None, ""):
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from benchmarks.common import BENCH, CONFIGS, OUT, PY, measured

TARGET_RATIO = 0.5
TARGET_BIG_S = 5.0
#: Budgets per mode of benchmarks/run.py: (de, nsga2, big).
SIZES = {
    "smoke": (600, 400, 3_000),
    "quick": (6_000, 3_000, 100_000),
    "default": (20_000, 8_000, 100_000),
    "full": (20_000, 8_000, 100_000),
}

VARIABLES = {
    **{f"cables[{i}].inclination": {"bounds": [5, 85]} for i in range(3)},
    **{f"cables[{i}].azimuth": {"bounds": [-180, 180]} for i in range(3)},
}


def _problem(tmp: Path, name: str, budget: int, population: int, objectives: list) -> Any:
    import yaml

    from vacts_design.optimize.spec import load_optimization

    doc = {
        "name": name,
        "system": str(CONFIGS / "vacts_table2.yaml"),
        "set": {"environment.bounds.y": [-0.8, 0.8]},
        "compare": ["vacts"],
        "optimize": {
            "variables": VARIABLES,
            "objectives": objectives,
            "budget": budget,
            "population": population,
            "seed": 1,
        },
    }
    p = tmp / f"{name}.yaml"
    p.write_text(yaml.safe_dump(doc, sort_keys=False))
    (problem,) = load_optimization(p).problems
    return problem


def _through_optimiser(problem) -> dict[str, Any]:
    from vacts_design.optimize.engines import advance, make_engine
    from vacts_design.optimize.evaluate import evaluate_rows

    batches: list = []
    inside = [0.0]

    def evaluate(probs, X):
        batches.append([x.copy() for x in X])
        t = time.perf_counter()
        out = evaluate_rows(probs, X)
        inside[0] += time.perf_counter() - t
        return out

    e = {problem.pid: make_engine(problem)}
    t0 = time.perf_counter()
    while not e[problem.pid].done:
        advance(e, {problem.pid: problem}, evaluate)
    wall = time.perf_counter() - t0
    t1 = time.perf_counter()
    for X in batches:  # the same rows, the same batches, the model alone
        evaluate_rows([problem], X)
    alone = time.perf_counter() - t1
    n = sum(len(x) for X in batches for x in X)
    return {
        "designs": n,
        "calls": len(batches),
        "optimizer_s": wall,
        "evaluate_alone_s": alone,
        "own_s": wall - inside[0],
        "optimizer_designs_per_s": n / wall,
        "evaluate_designs_per_s": n / alone,
        "ratio": alone / wall,
    }


def _best(runs: list[dict[str, Any]], key: str) -> dict[str, Any]:
    return min(runs, key=lambda r: r[key])


def _best_of_each(runs: list[dict[str, Any]]) -> dict[str, Any]:
    """The run with the fastest optimisation, with the best of each timing over the runs:
    the ratio is (best evaluation alone) / (best optimisation), so that a slow moment of
    the shared host in one pass does not decide it; ``own_us_per_design``: the optimiser's
    own time (the run's wall time outside the evaluation) per design, the best run."""
    out = dict(_best(runs, "optimizer_s"))
    out["evaluate_alone_s"] = min(r["evaluate_alone_s"] for r in runs)
    out["own_s"] = min(r["own_s"] for r in runs)
    out["evaluate_designs_per_s"] = out["designs"] / out["evaluate_alone_s"]
    out["ratio"] = out["evaluate_alone_s"] / out["optimizer_s"]
    out["own_us_per_design"] = 1e6 * out["own_s"] / out["designs"]
    out["ratios_per_run"] = [r["ratio"] for r in runs]
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="benchmarks/optimize.py")
    p.add_argument("--json", required=True)
    p.add_argument("--de", type=int, default=20_000)
    p.add_argument("--nsga", type=int, default=8_000)
    p.add_argument("--big", type=int, default=100_000)
    p.add_argument("--repeat", type=int, default=3)
    args = p.parse_args(argv)
    from vacts_design.model.pipeline import warmup
    from vacts_design.optimize import nsga2

    warmup()
    nsga2.warmup()  # numba's compile or cache load, not a generation's cost
    out: dict[str, Any] = {}
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        gamma = [{"metric": "capacity_margin", "sense": "max"}]
        two = [*gamma, {"metric": "width_y", "sense": "min"}]
        de = _problem(tmp, "de", args.de, 10, gamma)
        nsga = _problem(tmp, "nsga", args.nsga, 10, two)
        big = _problem(tmp, "big", args.big, 50, gamma)
        out["de"] = _best_of_each([_through_optimiser(de) for _ in range(args.repeat)])
        out["nsga2"] = _best_of_each([_through_optimiser(nsga) for _ in range(args.repeat)])
        runs = []
        for _ in range(args.repeat):
            r = _through_optimiser(big)
            runs.append({"designs": r["designs"], "seconds": r["optimizer_s"], "calls": r["calls"]})
        out["big"] = {**_best(runs, "seconds"), "budget": args.big, "variables": 6}
    Path(args.json).write_text(json.dumps(out, indent=1))
    return 0


def _study_end_to_end(repeat: int) -> dict[str, Any]:
    """``vacts optimize studies/constrained_width_small.yaml --jobs 2`` as a user runs it
    (checkpoints, best-design configs, the report included), the fastest of ``repeat``
    runs; then ``vacts report`` of that run alone."""
    study = BENCH.parent / "studies" / "constrained_width_small.yaml"
    run = OUT / "runs" / "optimize-study"
    best: dict[str, Any] | None = None
    for _ in range(max(1, repeat)):
        import shutil

        shutil.rmtree(run, ignore_errors=True)
        m = measured([PY, "-m", "vacts_design.cli", "optimize", str(study), "--jobs", "2",
                      "--out", str(run), "-q"]).check()  # fmt: skip
        prov = json.loads((run / "provenance.json").read_text())
        r = {"wall_s": m.wall_s, "evaluations": int(prov["evaluations"]),
             "optimizer_wall_s": float(prov["optimizer_wall_s"]),
             "problems": len(prov["evaluations_per_problem"])}  # fmt: skip
        if best is None or r["wall_s"] < best["wall_s"]:
            best = r
    assert best is not None
    rep = [measured([PY, "-m", "vacts_design.cli", "report", str(run)]).check().wall_s
           for _ in range(max(1, repeat))]  # fmt: skip
    best["report_s"] = min(rep)
    return best


def measure_rows(mode: str, row: Any, repeat: int = 3) -> tuple[list[Any], dict[str, Any]]:
    """Run this benchmark in a child process; the rows of benchmarks/run.py's table."""
    de, nsga, big = SIZES.get(mode, SIZES["default"])
    js = OUT / "task-optimize.json"
    cmd = [PY, str(BENCH / "optimize.py"), "--json", str(js)]
    cmd += ["--de", str(de), "--nsga", str(nsga), "--big", str(big), "--repeat", str(repeat)]
    data = measured(cmd, json_out=js).check().data
    rows = []
    for key, label in (("de", "optimizer DE"), ("nsga2", "optimizer NSGA-II")):
        r = data[key]
        rows.append(
            row(
                f"{label} vs evaluate_batch alone",
                r["designs"],
                r["optimizer_s"],
                r["optimizer_designs_per_s"],
                f"{r['ratio']:.2f} (alone {r['evaluate_designs_per_s']:,.0f}/s; "
                f"own {r['own_us_per_design']:.1f} µs/design)",
                "",
                f"ratio >= {TARGET_RATIO}",
                r["ratio"] >= TARGET_RATIO,
                r,
            )
        )
    if mode in ("default", "full"):
        data["study"] = _study_end_to_end(repeat)
        r = data["study"]
        rows.append(
            row(
                "vacts optimize constrained_width_small --jobs 2 (report incl.)",
                r["evaluations"],
                r["wall_s"],
                r["evaluations"] / r["wall_s"],
                f"optimiser {r['optimizer_wall_s']:.2f} s, report {r['report_s']:.2f} s "
                f"({r['problems']} optimisations)",
                "",
                "(context)",
                None,
                r,
            )
        )
    b = data["big"]
    rows.append(
        row(
            "optimizer DE 6 variables, wall",
            b["designs"],
            b["seconds"],
            b["designs"] / b["seconds"],
            f"budget {b['budget']:.0e}, {b['calls']} calls",
            "",
            f"< {TARGET_BIG_S:g} s at 1e5",
            b["seconds"] < TARGET_BIG_S if b["budget"] >= 100_000 else None,
            b,
        )
    )
    return rows, data


if __name__ == "__main__":
    sys.exit(main())
