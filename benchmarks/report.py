"""Benchmark of issue 13: reports at scale, and manipulability at the price of a determinant.

    python benchmarks/run.py --only report          # the rows below, in the benchmark table
    python benchmarks/report.py manip --json OUT    # the per-design costs alone

The study is the issue's: inclination 10-80°, drum radius 3-50 mm, RotZ 0-180°,
``metrics: [capacity_margin]``, on ``configs/vacts_table2.yaml`` (10^6 = 100^3 points;
"10^7" = 215^3 = 9.94e6).  Rows:

- ``vacts run --jobs 2`` of 10^6 points, report included: designs per second (target
  >= 3e5);
- ``vacts report`` of that run against its sweep phase (provenance: chunks + concat),
  best of ``--repeat`` (target <= 25 %), twice: warm (the run's figures cached by its own
  report, as ``vacts report RUN`` finds them) and cold (``--redraw``: every figure drawn);
- ``vacts report`` of a 10^7-point run (computed with ``--no-report``): peak RSS (target
  <= 1.5 GiB);
- w_s per design, Gram determinants against the SVD reference, and ``evaluate_batch``'s
  cost per design with its default metrics against the same with manipulability (issue:
  30 µs per design, 23 of it the SVD).
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import time
from pathlib import Path
from typing import Any

if __package__ in (None, ""):
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from benchmarks.common import CONFIGS, OUT, PY, measured

GiB = 1 << 30
MiB = 1 << 20
TARGET_REPORT = 0.25  # report / sweep phase
TARGET_E2E = 3e5  # designs/s, vacts run --jobs 2, report included
TARGET_RSS = 1.5 * GiB

#: Points per axis of the issue's three-axis study, per mode.
SIDES = {"smoke": (22,), "quick": (47,), "default": (100, 215), "full": (100, 215)}


def write_issue_study(path: Path, side: int) -> Path:
    """The issue's study with ``side`` values per axis (``side**3`` points)."""
    text = f"""name: report-bench-{side}
description: issue 13 - inclination x drum radius x RotZ, {side}^3 points
system: {json.dumps(str(CONFIGS / "vacts_table2.yaml"))}
sweep:
  'cables[*].inclination': {{linspace: [10, 80, {side}]}}
  'quadrotors[*].winches[0].drum_radius': {{linspace: [0.003, 0.05, {side}]}}
  'quadrotors[*].winches[0].rot_z': {{linspace: [0, 180, {side}]}}
metrics: [capacity_margin]
"""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text, encoding="utf-8")
    return path


def _sweep(run: Path) -> float:
    t = json.loads((run / "provenance.json").read_text()).get("timings") or {}
    return float(t.get("chunks_s", 0.0) + t.get("concat_s", 0.0))


def _row(name, size, seconds, rate, ratio="", rss="", target="", met=None, extra=None) -> dict:
    return {
        "name": name,
        "size": size,
        "seconds": seconds,
        "rate": rate,
        "ratio": ratio,
        "rss": rss,
        "target": target,
        "met": met,
        "extra": extra or {},
    }


def _rss(m) -> str:
    return f"{m.maxrss_bytes / MiB:,.0f} MiB (tree {m.tree_peak_bytes / MiB:,.0f})"


def _vacts(*args: str) -> list[str]:
    return [PY, "-m", "vacts_design.cli", *args]


def report_rows(mode: str, jobs: int, repeat: int, skip_1e7: bool, log) -> list[dict[str, Any]]:
    """The rows of the report benchmark (dicts of the fields of ``benchmarks.run.Row``)."""
    rows: list[dict[str, Any]] = []
    sides = SIDES[mode][:1] if skip_1e7 else SIDES[mode]
    for k, side in enumerate(sides):
        n = side**3
        study = write_issue_study(OUT / "studies" / f"report-{side}.yaml", side)
        run = OUT / "runs" / f"report-{side}"
        big = k > 0  # the 10^7 run: memory, report built afterwards
        best = None
        for _ in range(1 if big else max(1, repeat)):
            shutil.rmtree(run, ignore_errors=True)
            log(f"report: vacts run of {n:,} points --jobs {jobs}{' --no-report' if big else ''}")
            cmd = _vacts("run", str(study), "--jobs", str(jobs), "--out", str(run), "-q")
            m = measured(cmd + (["--no-report"] if big else [])).check()
            if best is None or m.wall_s < best[0].wall_s:
                best = (m, _sweep(run))
        assert best is not None
        m_run, sweep = best
        if not big:
            e2e = n / m_run.wall_s
            target = mode in ("default", "full")
            rows.append(
                _row(f"report study: vacts run --jobs {jobs} (report incl.)", n, m_run.wall_s, e2e,
                     f"sweep phase {sweep:.2f} s", _rss(m_run),
                     f">= {TARGET_E2E:.0e} pt/s" if target else "(context)",
                     (e2e >= TARGET_E2E) if target else None)
            )  # fmt: skip
        if big:  # no report yet: nothing cached, every figure drawn
            log(f"report: vacts report of the {n:,}-point run")
            mr = measured(_vacts("report", str(run))).check()
            ratio = mr.wall_s / sweep if sweep > 0 else float("nan")
            rows.append(
                _row("vacts report (10^7 run): peak memory", n, mr.wall_s, n / mr.wall_s,
                     f"{mr.maxrss_bytes / GiB:.2f} GiB; {ratio:.2f} of sweep {sweep:.1f} s",
                     _rss(mr), "max RSS <= 1.5 GiB", mr.maxrss_bytes <= TARGET_RSS)
            )  # fmt: skip
        else:
            # warm: `vacts report` of the run as `vacts run` left it (its figures are in the
            # run's figure cache: none is drawn, matplotlib is not imported); cold:
            # `--redraw` (every figure drawn, as a report of a run without one).  Alternated.
            runs: dict[str, list] = {"warm": [], "cold": []}
            for _ in range(max(1, repeat)):
                for how, extra in (("warm", []), ("cold", ["--redraw"])):
                    log(f"report: vacts report {' '.join(extra)} of the {n:,}-point run ({how})")
                    runs[how].append(measured(_vacts("report", str(run), *extra)).check())
            target = mode in ("default", "full")
            for how, label in (
                ("warm", "vacts report / sweep phase (warm: figures cached)"),
                ("cold", "vacts report --redraw / sweep (cold: all drawn)"),
            ):
                mr = min(runs[how], key=lambda r: r.wall_s)
                ratio = mr.wall_s / sweep if sweep > 0 else float("nan")
                rows.append(
                    _row(label, n, mr.wall_s, n / mr.wall_s,
                         f"{ratio:.2f} of {sweep:.2f} s; CPU {mr.user_s + mr.sys_s:.2f} s",
                         _rss(mr), f"<= {TARGET_REPORT:.0%}" if target else "(context)",
                         (ratio <= TARGET_REPORT) if target else None,
                         {"walls_s": [r.wall_s for r in runs[how]],
                          "cpu_s": [r.user_s + r.sys_s for r in runs[how]]})
                )  # fmt: skip
        if not (OUT / "keep").exists():
            shutil.rmtree(run, ignore_errors=True)
    log("report: manipulability per design (det / svd) and evaluate_batch's defaults")
    js = OUT / "task-manip.json"
    m = measured([PY, str(Path(__file__).resolve()), "manip", "--json", str(js)], json_out=js)
    d = m.check().data
    rows.append(
        _row("w_s per design, Gram determinants", d["designs"], d["det_s"],
             d["designs"] / d["det_s"], f"{d['det_us']:.1f} us vs SVD {d['svd_us']:.1f} us "
             f"({d['svd_us'] / d['det_us']:.1f}x)", "", "report")
    )  # fmt: skip
    rows.append(
        _row("evaluate_batch per design, defaults", d["batch_designs"], None,
             1e6 / d["batch_default_us"], f"{d['batch_default_us']:.1f} us; with w_s "
             f"{d['batch_manip_us']:.1f} us (SVD {d['batch_manip_svd_us']:.1f} us)", "",
             "report")
    )  # fmt: skip
    return rows


def manip_task(designs: int = 100_000, repeat: int = 5) -> dict[str, Any]:
    """Per-design costs of w_s (det, svd) and of evaluate_batch (defaults, with w_s)."""
    import numpy as np

    from vacts_design.config.loading import load_system
    from vacts_design.model import kinematics as kin
    from vacts_design.model.pipeline import evaluate_batch

    rng = np.random.default_rng(0)
    phi = np.deg2rad([0.0, 120.0, -120.0]) + rng.normal(scale=0.05, size=(designs, 3))
    theta = rng.uniform(np.deg2rad(10), np.deg2rad(80), (designs, 3))
    length = np.ones((designs, 3))

    def best(f) -> float:
        times = []
        for _ in range(repeat):
            t0 = time.perf_counter()
            f()
            times.append(time.perf_counter() - t0)
        return min(times)

    det = best(lambda: kin.manipulability(phi, theta, length, [0, 1, 2], 3, "vacts"))
    svd = best(lambda: kin.manipulability(phi, theta, length, [0, 1, 2], 3, "vacts", method="svd"))
    system = load_system(CONFIGS / "vacts_table2.yaml")
    nb = 20_000
    ov = {"cables[*].inclination": np.linspace(10, 80, nb)}
    evaluate_batch(system, ov)  # warm-up (kernels)
    b0 = best(lambda: evaluate_batch(system, ov))
    b1 = best(lambda: evaluate_batch(system, ov, metrics=["capacity_margin", "manipulability"]))
    real = kin.manipulability_gram

    def svd_gram(A, B, w, rtol=kin.DEFAULT_RANK_RTOL):  # the pre-issue-13 path, for context
        return kin.manipulability_index(w[..., :, None] * kin.jacobian(A, B), rtol)

    kin.manipulability_gram = svd_gram
    try:
        b2 = best(lambda: evaluate_batch(system, ov, metrics=["capacity_margin", "manipulability"]))
    finally:
        kin.manipulability_gram = real
    return {
        "designs": designs,
        "det_s": det,
        "svd_s": svd,
        "det_us": det / designs * 1e6,
        "svd_us": svd / designs * 1e6,
        "batch_designs": nb,
        "batch_default_us": b0 / nb * 1e6,
        "batch_manip_us": b1 / nb * 1e6,
        "batch_manip_svd_us": b2 / nb * 1e6,
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="benchmarks/report.py", description=__doc__.split("\n")[0])
    p.add_argument("task", choices=["manip"])
    p.add_argument("--json", required=True)
    args = p.parse_args(argv)
    Path(args.json).write_text(json.dumps(manip_task(), indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
