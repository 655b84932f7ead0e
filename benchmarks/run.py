"""The benchmark of issue 4 in one command: throughputs, ratios and peak memory, as a table.

    python benchmarks/run.py            # everything, 10^7-point run included (~4 min)
    python benchmarks/run.py --quick    # small sizes (~1 min)
    python benchmarks/run.py --full     # larger samples: 200-point LP baseline, bigger
                                        # cross-validation (~7 min)
    python benchmarks/run.py --skip-1e7 # the default without its 10^7-point run (~3 min)
    python benchmarks/run.py --priority -15   # on a shared machine (root): see README

System: configs/vacts_table2.yaml (3 multirotors, point mass, drum winches, radial yaw) and
configs/rigid_body_6.yaml (6 cables, rigid body).  Every measurement runs in its own child
process (``vacts run`` for the end-to-end rows, ``benchmarks/tasks.py`` for the others), whose
peak RSS is read with ``os.wait4`` (see :mod:`benchmarks.common`).  pycapacity is installed
only in ``benchmarks/out/venv-pycapacity`` (created here on first use, from the package
index, with ``python -m venv`` + ``pip install pycapacity``).  Figures are also written to
``benchmarks/out/results-MODE.json``.  See benchmarks/README.md.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import re
import shutil
import subprocess
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

if __package__ in (None, ""):
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from benchmarks.common import (
    BENCH,
    CONFIGS,
    OUT,
    PY,
    ROOT,
    Measured,
    grid_counts,
    load_average,
    measured,
    write_study,
)

GiB = 1 << 30
MiB = 1 << 20

#: Sizes per mode.  ``e2e``: the --jobs 1 / --jobs 2 study; ``linearity``: further sizes run
#: with --jobs 2 (the e2e size is reused); ``margin``: batch size and (3x3, 6x8) sample sizes
#: for the per-design reference / pycapacity.
MODES: dict[str, dict[str, Any]] = {
    "smoke": {
        "e2e": 2_000,
        "baseline": 1,
        "margin_batch": 2_000,
        "margin_sample": (50, 10),
        "rigid": 1_000,
        "linearity": [1_000],
        "profile": None,
        "crossval": (40, 2, 2),
        "warmup": False,
    },
    "quick": {
        "e2e": 100_000,
        "baseline": 10,
        "margin_batch": 10_000,
        "margin_sample": (500, 100),
        "rigid": 20_000,
        "linearity": [10_000],
        "profile": None,
        "crossval": (500, 6, 5),
        "warmup": True,
    },
    "default": {
        "e2e": 1_000_000,
        "baseline": 50,
        "margin_batch": 100_000,
        "margin_sample": (2_000, 300),
        "rigid": 200_000,
        "linearity": [10_000, 100_000, 10_000_000],
        "profile": 100_000,
        "crossval": (5_000, 30, 20),
        "warmup": True,
    },
    "full": {
        "e2e": 1_000_000,
        "baseline": 200,
        "margin_batch": 100_000,
        "margin_sample": (2_000, 300),
        "rigid": 200_000,
        "linearity": [10_000, 100_000, 10_000_000],
        "profile": 100_000,
        "crossval": (20_000, 60, 50),
        "warmup": True,
    },
}

TARGET_E2E = 3e5  # points/s with --jobs 2
TARGET_JOBS = 1.6  # jobs2 / jobs1
TARGET_MARGIN = 100.0  # batched / pycapacity
TARGET_RIGID = 5e4  # designs/s
TARGET_LINEAR = 0.25  # ± relative throughput
TARGET_RSS_1E7 = 1.5 * GiB
TARGET_TOL = 1e-9  # N: fast path vs LP path, batched vs pycapacity


@dataclass
class Row:
    name: str
    size: int | None
    seconds: float | None
    rate: float | None
    ratio: str = ""
    rss: str = ""
    target: str = ""
    met: bool | None = None
    extra: dict[str, Any] = field(default_factory=dict)


def _fmt_rate(x: float | None) -> str:
    if x is None or not math.isfinite(x):
        return "-"
    if x >= 1e4:
        return f"{x:,.0f}"
    if x >= 10:
        return f"{x:,.1f}"
    return f"{x:.3g}"


def _fmt_size(n: int | None) -> str:
    if n is None:
        return "-"
    e = math.log10(n) if n > 0 else 0
    if n >= 10_000 and abs(e - round(e)) < 1e-12:
        return f"1e{round(e)}"
    return f"{n:,}"


def _rss(m: Measured) -> str:
    return f"{m.maxrss_bytes / MiB:,.0f} MiB (tree {m.tree_peak_bytes / MiB:,.0f})"


def print_table(rows: list[Row], file=sys.stdout) -> None:
    head = ["name", "size", "seconds", "points/s", "ratio", "peak RSS", "target", "met?"]
    body = []
    for r in rows:
        met = "-" if r.met is None else ("yes" if r.met else "NO")
        secs = "-" if r.seconds is None else f"{r.seconds:.2f}"
        body.append(
            [r.name, _fmt_size(r.size), secs, _fmt_rate(r.rate), r.ratio, r.rss, r.target, met]
        )
    widths = [max([len(h)] + [len(b[i]) for b in body]) for i, h in enumerate(head)]
    right = {1, 2, 3}

    def line(cells):
        out = [
            c.rjust(w) if i in right else c.ljust(w)
            for i, (c, w) in enumerate(zip(cells, widths, strict=True))
        ]
        return "| " + " | ".join(out) + " |"

    print(line(head), file=file)
    print("|" + "|".join("-" * (w + 2) for w in widths) + "|", file=file)
    for b in body:
        print(line(b), file=file)


# --------------------------------------------------------------------------------------
# environment
# --------------------------------------------------------------------------------------
def machine() -> dict[str, Any]:
    info: dict[str, Any] = {
        "python": platform.python_version(),
        "platform": platform.platform(),
        "cpu_count": os.cpu_count(),
    }
    try:
        out = subprocess.run(["lscpu"], capture_output=True, text=True, check=False).stdout
        for line in out.splitlines():
            k, _, v = line.partition(":")
            if k.strip() in ("Model name", "CPU(s)", "Thread(s) per core", "Core(s) per socket"):
                info[k.strip()] = v.strip()
    except OSError:
        pass
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemTotal:"):
                    info["ram_gib"] = round(int(line.split()[1]) / (1 << 20), 1)
    except OSError:
        pass
    from importlib.metadata import PackageNotFoundError, version

    libs = {}
    for name in ("vacts_design", "numpy", "scipy", "numba", "pyarrow", "joblib", "clarabel"):
        try:
            libs[name] = version(name)
        except PackageNotFoundError:
            libs[name] = None
    info["libraries"] = libs
    how = subprocess.run(
        [
            PY,
            "-c",
            "from vacts_design.kernels import dispatch as c; print(c.backend(), c.module_name())",
        ],
        capture_output=True,
        text=True,
    )
    info["kernels"] = how.stdout.strip() or f"? ({how.stderr.strip()[-200:]})"
    try:
        rev = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--", "vacts_design"],
            cwd=ROOT,
            capture_output=True,
            text=True,
        ).stdout.strip()
        info["git"] = rev + (" (vacts_design modified)" if dirty else "")
    except OSError:
        pass
    return info


def _show(path: Path) -> Path:
    return path.relative_to(ROOT) if path.is_relative_to(ROOT) else path


def ensure_pycapacity(log) -> Path | None:
    """The python of the benchmark's pycapacity environment, created if needed."""
    venv = OUT / "venv-pycapacity"
    py = venv / "bin" / "python"
    probe = [str(py), "-c", "import pycapacity.algorithms"]
    if py.exists() and subprocess.run(probe, capture_output=True).returncode == 0:
        return py
    log(f"creating {_show(venv)} (python -m venv + pip install pycapacity) ...")
    try:
        if venv.exists():
            shutil.rmtree(venv)
        subprocess.run([PY, "-m", "venv", str(venv)], check=True, capture_output=True)
        subprocess.run(
            [str(py), "-m", "pip", "install", "-q", "pycapacity"],
            check=True,
            capture_output=True,
            text=True,
        )
    except (subprocess.CalledProcessError, OSError) as exc:
        err = getattr(exc, "stderr", "") or str(exc)
        log(f"warning: could not install pycapacity ({str(err).strip()[-300:]})")
        return None
    return py if subprocess.run(probe, capture_output=True).returncode == 0 else None


# --------------------------------------------------------------------------------------
# measurements
# --------------------------------------------------------------------------------------
def run_e2e(study: Path, jobs: int, keep: bool) -> tuple[Measured, dict[str, Any]]:
    """``vacts run STUDY --jobs N`` in a child process; its provenance timings."""
    out = OUT / "runs" / f"{study.stem}-j{jobs}"
    if out.exists():
        shutil.rmtree(out)
    cmd = [PY, "-m", "vacts_design.cli", "run", str(study), "--jobs", str(jobs)]
    cmd += ["--out", str(out), "-q", "--no-report"]
    m = measured(cmd).check()
    prov = json.loads((out / "provenance.json").read_text())
    info = {
        "points": prov.get("points"),
        "rows": prov.get("rows"),
        "chunks": prov.get("chunks"),
        "chunk_size": prov.get("chunk_size"),
        "status_counts": prov.get("status_counts"),
        "first_errors": prov.get("first_errors"),
        "wall_time_s_provenance": prov.get("wall_time_s"),
        "timings": prov.get("timings"),
        "results_bytes": (out / "results.parquet").stat().st_size,
        "cpu_s": m.user_s + m.sys_s,
    }
    if not keep:
        shutil.rmtree(out, ignore_errors=True)
    return m, info


def run_e2e_best(
    study: Path, jobs: int, keep: bool, repeat: int, *, by: str = "wall", runs: list | None = None
) -> tuple[Measured, dict[str, Any]]:
    """The fastest (:func:`fastest`) of ``repeat`` runs of :func:`run_e2e`; ``runs``, if
    given, receives every (Measured, info) so that another row can pick from them again."""
    runs = [] if runs is None else runs
    runs.extend(run_e2e(study, jobs, keep) for _ in range(max(1, repeat)))
    return fastest(runs, by)


def fastest(runs: list, by: str = "wall") -> tuple[Measured, dict[str, Any]]:
    """The run of ``runs`` with the least wall time, or (``by='sweep'``) the least sweep
    phase, the quantity the linearity rows measure (other work on a shared machine only
    ever slows a run down); every wall time and sweep phase is kept in ``info['walls_s']``
    and ``info['sweeps_s']``."""
    key = (lambda r: r[0].wall_s) if by == "wall" else (lambda r: _sweep_phase(r[1]))
    m, info = min(runs, key=key)
    info = dict(info, walls_s=[r[0].wall_s for r in runs])
    info["sweeps_s"] = [_sweep_phase(r[1]) for r in runs]
    return m, info


def _repeats(points: int, repeat: int) -> int:
    """Runs of a linearity measurement: cheap ones (≤ 10^5 points, < 1 s) at least 5, as
    timeit repeats short timings; 10^7 points once (45 s)."""
    if points >= 10_000_000:
        return 1
    return max(repeat, 5) if points <= 100_000 else repeat


def run_task(task: str, *args: str) -> Measured:
    js = OUT / f"task-{task}.json"
    cmd = [PY, str(BENCH / "tasks.py"), task, "--json", str(js), *args]
    return measured(cmd, json_out=js).check()


def _linear_ok(r: float) -> bool:
    return abs(r - 1.0) <= TARGET_LINEAR


def _speedup_row(jobs: int, size: int, sp: float) -> Row:
    return Row(
        f"speed-up jobs{jobs}/jobs1", size, None, None, f"{sp:.2f}x", "",
        f">= {TARGET_JOBS}x", sp >= TARGET_JOBS,
    )  # fmt: skip


def _sweep_phase(info: dict[str, Any]) -> float:
    t = info.get("timings") or {}
    return t.get("chunks_s", 0.0) + t.get("concat_s", 0.0)


def _sweep_speedup_row(jobs: int, size: int, info1, infoj) -> Row:
    """The speed-up of the sweep phase alone (for context: the start-up is not parallel)."""
    a, b = _sweep_phase(info1), _sweep_phase(infoj)
    sp = a / b if b > 0 else float("nan")
    return Row(f"  sweep phase only jobs{jobs}/jobs1", size, None, None, f"{sp:.2f}x", "", "", None)


def _linearity_row(jobs, s, m, info, sweep, fixed, n, target: bool = True) -> Row:
    """One linearity row: sweep rate (points / chunk phase) against the e2e size's; with
    ``target`` False a row for context (no target)."""
    ref = sweep.get(n)
    ratio = sweep[s] / ref if ref else None
    extra = dict(info, maxrss_bytes=m.maxrss_bytes, wall_s=m.wall_s, fixed_s=fixed[s])
    return Row(
        f"linearity --jobs {jobs} (sweep)",
        s,
        m.wall_s - fixed[s],
        sweep[s],
        f"{ratio:.2f} of {_fmt_size(n)}; +{fixed[s]:.2f} s fixed" if ratio else "",
        _rss(m),
        f"±{TARGET_LINEAR:.0%} of {_fmt_size(n)}" if target else "(context)",
        (_linear_ok(ratio) if ratio else None) if target else None,
        extra,
    )


def benchmark(mode: str, args, log) -> dict[str, Any]:
    cfg = dict(MODES[mode])
    if args.skip_1e7:
        cfg["linearity"] = [s for s in cfg["linearity"] if s < 10_000_000]
    studies = OUT / "studies"
    rows: list[Row] = []
    checks: list[str] = []
    doc: dict[str, Any] = {"mode": mode, "sizes": cfg, "load_start": load_average()}
    rigid = CONFIGS / "rigid_body_6.yaml"
    only = set(args.only.split(",")) if args.only else None

    def want(name: str) -> bool:
        return only is None or name in only

    if cfg["warmup"] and any(want(x) for x in ("e2e", "baseline", "rigid", "linearity")):
        log("warm-up: a small run (kernels, imports, page cache) ...")
        run_e2e(write_study(studies / "warmup.yaml", 2_000, name="warmup"), 1, False)

    # 1. end to end, --jobs 1 and --jobs 2 ---------------------------------------------
    n = cfg["e2e"]
    ref_rate = None
    e2e_rate = None
    e2e_runs: dict[int, list] = {}  # every e2e run, by --jobs (the linearity rows reuse them)
    if want("e2e") or want("linearity") or want("baseline"):
        study = write_study(studies / f"vacts-{n}.yaml", n, name=f"bench-{n}")
        log(f"end to end: vacts run of {n:,} points ({' x '.join(map(str, grid_counts(n)))}) ...")
        res = {}
        for jobs in (1, args.jobs):
            if jobs == args.jobs and jobs == 1 and 1 in res:
                continue
            e2e_runs[jobs] = []
            m, info = run_e2e_best(study, jobs, args.keep, args.repeat, runs=e2e_runs[jobs])
            res[jobs] = (m, info)
            log(f"  --jobs {jobs}: {m.wall_s:.1f} s, {n / m.wall_s:,.0f} points/s")
        m1, i1 = res[1]
        mj, ij = res[args.jobs]
        r1, rj = n / m1.wall_s, n / mj.wall_s
        e2e_rate = ref_rate = rj
        if args.jobs > 1:
            rows.append(Row("e2e vacts run --jobs 1", n, m1.wall_s, r1, "", _rss(m1), "", None, i1))
        rows.append(
            Row(
                f"e2e vacts run --jobs {args.jobs}",
                n,
                mj.wall_s,
                rj,
                "",
                _rss(mj),
                f">= {TARGET_E2E:.0e} pt/s",
                rj >= TARGET_E2E,
                ij,
            )
        )
        if args.jobs > 1:
            rows.append(_speedup_row(args.jobs, n, rj / r1))
            rows.append(_sweep_speedup_row(args.jobs, n, i1, ij))
        doc["e2e"] = {
            str(k): {"measured": asdict(v[0]) | {"stdout": "", "stderr": ""}, **v[1]}
            for k, v in res.items()
        }

    # 2. per-design baseline with the LP thrust window ---------------------------------
    if want("baseline"):
        study = studies / f"vacts-{n}.yaml"
        if not study.exists():
            write_study(study, n, name=f"bench-{n}")
        k = args.baseline_points or cfg["baseline"]
        log(f"baseline: {k} designs one at a time, LP thrust window ...")
        m = run_task("baseline", "--study", str(study), "--points", str(k))
        b = m.data
        rate = b["lp_points_per_s"]
        ratio = f"e2e/LP {e2e_rate / rate:,.0f}x" if e2e_rate else ""
        rows.append(
            Row(
                "baseline per design, LP",
                k,
                b["lp_seconds"],
                rate,
                ratio,
                _rss(m),
                "report",
                None,
                b,
            )
        )
        cf = b["closed_form_points_per_s"]
        ratio = f"e2e/cf {e2e_rate / cf:,.0f}x" if e2e_rate else ""
        rows.append(
            Row(
                "per design, closed form",
                k,
                b["closed_form_seconds"],
                cf,
                ratio,
                "",
                "report",
                None,
            )
        )
        c = b["check"]
        dt = max(c["max_abs_tension_lo_N"], c["max_abs_tension_hi_N"])
        ok = dt <= TARGET_TOL and c["status_agree"] == c["designs"] and c["same_nan_pattern"]
        checks.append(
            f"fast path = LP path on {c['designs']} designs: max |Δ tension bound| = {dt:.1e} N, "
            f"max |Δγ| = {c['max_abs_gamma_N']:.1e} N, max |Δ thrust window| = "
            f"{c['max_abs_thrust_window_N']:.1e} N, status agree {c['status_agree']}/"
            f"{c['designs']}, binding limits agree {c['limit_hi_agree']}/{c['designs']} "
            f"-> {'OK' if ok else 'MISMATCH'} (tolerance {TARGET_TOL:g} N)"
        )
        doc["baseline"] = b

    # 3. zonotope margin alone ---------------------------------------------------------
    if want("margin"):
        pyc = None if args.no_pycapacity else ensure_pycapacity(log)
        B = cfg["margin_batch"]
        for (d, mm), k in zip(((3, 3), (6, 8)), cfg["margin_sample"], strict=True):
            log(f"margin {d}x{mm}: batched B = {B:,}, per design on {k} ...")
            npz = OUT / f"margin-{d}x{mm}.npz"
            m = run_task(
                "margin",
                "--d", str(d), "--m", str(mm), "--batch", str(B), "--sample", str(k),
                "--save", str(npz),
            )  # fmt: skip
            g = m.data
            rows.append(
                Row(
                    f"margin {d}x{mm} batched",
                    B,
                    g["seconds"],
                    g["designs_per_s"],
                    "",
                    _rss(m),
                    "",
                    None,
                    g,
                )
            )
            if pyc is not None:
                js = OUT / f"pycapacity-{d}x{mm}.json"
                mp = measured(
                    [str(pyc), str(BENCH / "pycapacity_bench.py"), str(npz), str(js)], json_out=js
                ).check()
                p = mp.data
                name, rate, secs, diff = (
                    "pycapacity per design",
                    p["designs_per_s"],
                    p["seconds"],
                    p["max_abs_gamma_vs_batched_N"],
                )
                rss = _rss(mp)
                label = f"pycapacity {p['pycapacity']} hyper_plane_shift_method"
            else:
                name, rate, secs = (
                    "numpy reference per design",
                    g["reference_designs_per_s"],
                    g["reference_seconds"],
                )
                diff, rss = g["max_abs_gamma_vs_reference_N"], ""
                label = "per-design numpy reference (pycapacity not installed)"
            ratio = g["designs_per_s"] / rate
            rows.append(
                Row(
                    f"margin {d}x{mm} {name}",
                    k,
                    secs,
                    rate,
                    f"{ratio:,.0f}x",
                    rss,
                    f">= {TARGET_MARGIN:.0f}x",
                    ratio >= TARGET_MARGIN,
                )
            )
            checks.append(
                f"margin {d}x{mm}: batched vs {label} on {k} designs: max |Δγ| = {diff:.1e} N "
                f"(γ up to {g['gamma_scale_N']:.1f} N; numpy reference "
                f"{g['max_abs_gamma_vs_reference_N']:.1e} N) "
                f"-> {'OK' if diff <= TARGET_TOL else 'MISMATCH'}"
            )
            doc[f"margin_{d}x{mm}"] = {"batched": g, "per_design": label, "per_design_rate": rate}

    # 4. rigid body, 6 cables ----------------------------------------------------------
    if want("rigid"):
        nr = cfg["rigid"]
        study = write_study(studies / f"rigid-{nr}.yaml", nr, system=rigid, name=f"rigid-{nr}")
        log(f"rigid body, 6 cables: vacts run of {nr:,} points --jobs {args.jobs} ...")
        m, info = run_e2e_best(study, args.jobs, args.keep, args.repeat)
        rate = nr / m.wall_s
        rows.append(
            Row(
                f"rigid body 6 cables --jobs {args.jobs}",
                nr,
                m.wall_s,
                rate,
                "",
                _rss(m),
                f">= {TARGET_RIGID:.0e} pt/s",
                rate >= TARGET_RIGID,
                info,
            )
        )

    # 5. linearity ---------------------------------------------------------------------
    # The sweep rate: points / the runner's chunk phase (computing, storing and assembling
    # every chunk; from provenance.json), i.e. the cost that grows with the study; the fixed
    # start-up of a `vacts run` (interpreter, imports, study validation, the probe; ~0.3 s)
    # is reported beside it.  The target is judged on --jobs 1 with the runner's own chunks
    # (the cost per point); the --jobs N rows show how well small studies parallelise.
    if want("linearity"):
        sizes = sorted(set(cfg["linearity"]) | ({n} if ref_rate else set()))
        by_jobs = [1] + ([args.jobs] if args.jobs > 1 else [])
        runs: dict[tuple[int, int], tuple[Measured, dict[str, Any]]] = {}
        for jobs in by_jobs:
            for s in sizes:
                if s == n and e2e_runs.get(jobs):  # for --jobs 1 the runner's chunks (50 000)
                    runs[jobs, s] = fastest(e2e_runs[jobs], by="sweep")
                else:
                    if jobs == 1:
                        study = write_study(
                            studies / f"vacts-{s}-runner.yaml", s, name=f"bench-{s}",
                            runner_chunks=True,
                        )  # fmt: skip
                    else:
                        study = write_study(studies / f"vacts-{s}.yaml", s, name=f"bench-{s}")
                    log(f"linearity: vacts run of {s:,} points --jobs {jobs} ...")
                    repeat = _repeats(s, args.repeat)
                    runs[jobs, s] = run_e2e_best(study, jobs, args.keep, repeat, by="sweep")
        lin_doc: dict[str, Any] = {}
        for jobs in by_jobs:
            sweep: dict[int, float] = {}
            fixed: dict[int, float] = {}
            for s in sizes:
                m, info = runs[jobs, s]
                phase = _sweep_phase(info)
                sweep[s] = s / phase if phase > 0 else float("nan")
                fixed[s] = m.wall_s - phase
            lin_doc[str(jobs)] = {
                "e2e_rate": {str(s): s / runs[jobs, s][0].wall_s for s in sizes},
                "sweep_rate": {str(s): v for s, v in sweep.items()},
                "fixed_s": {str(s): v for s, v in fixed.items()},
            }
            for s in sizes:
                rows.append(
                    _linearity_row(jobs, s, *runs[jobs, s], sweep, fixed, n, target=jobs == 1)
                )
        doc["linearity"] = lin_doc
        big = max(sizes)
        if args.jobs > 1 and big >= 10_000_000:
            (m1, i1), (mj, ij) = runs[1, big], runs[args.jobs, big]
            rows.append(
                Row("e2e vacts run --jobs 1", big, m1.wall_s, big / m1.wall_s, "", _rss(m1),
                    "", None, i1)
            )  # fmt: skip
            rows.append(_speedup_row(args.jobs, big, m1.wall_s / mj.wall_s))
            rows.append(_sweep_speedup_row(args.jobs, big, i1, ij))
        for s in sizes:
            if s >= 10_000_000:
                m, _info = runs[args.jobs, s]
                rows.append(
                    Row(
                        f"peak memory of the {_fmt_size(s)} run",
                        s,
                        None,
                        None,
                        f"{m.maxrss_bytes / GiB:.2f} GiB",
                        _rss(m),
                        "max RSS < 1.5 GiB",
                        m.maxrss_bytes < TARGET_RSS_1E7,
                    )
                )

    # 6. cross-validation --------------------------------------------------------------
    if want("crossval"):
        log("cross-validation ...")
        try:
            cn, ct, cr = cfg["crossval"]
            m = run_task("crossval", "--samples", str(cn), "--tension", str(ct), "--rigid", str(cr))
            cv = m.data
        except RuntimeError as exc:
            cv = {"available": True, "error": str(exc)[-500:]}
        if not cv.get("available"):
            checks.append(f"cross-validation: skipped ({cv.get('note')})")
        elif "error" in cv:
            checks.append(f"cross-validation: FAILED to run: {cv['error'].splitlines()[-1]}")
        else:
            big = cv.get("largest", {})
            tol = big.get("tolerance", TARGET_TOL)
            worst = max(v for k, v in big.items() if k != "tolerance" and v is not None)
            lines = (cv.get("text") or crossval_line(cv["summary"])).strip().splitlines()
            lines = [x for x in lines if not re.fullmatch(r"\s*[\d.]+ s", x)]
            checks.append(
                f"cross-validation ({cv['seconds']:.1f} s, {cv['kwargs']}): "
                + "; ".join(f"{k} = {v:.1e} N" for k, v in big.items() if k != "tolerance")
                + f" -> {'OK' if worst <= tol else 'MISMATCH'} (tolerance {tol:g} N)\n    "
                + "\n    ".join(x.strip() for x in lines[1:])
            )
        doc["crossval"] = cv

    # 7. the optimiser (benchmarks/optimize.py) -------------------------------------------
    if want("optimize"):
        log("optimiser: DE and NSGA-II against evaluate_batch alone, a 1e5-evaluation DE ...")
        from benchmarks.optimize import measure_rows

        opt_rows, doc["optimize"] = measure_rows(mode, Row, args.repeat)
        rows.extend(opt_rows)

    # 8. the fused kernel (issue 15): distinct designs, B = 256, its arithmetic limit -----
    if want("fused"):
        from benchmarks.fused import fused_rows

        log("fused kernel: distinct designs, B = 256, threads vs processes, flops ...")
        js = OUT / "fused.json"
        quick = ["--quick"] if mode in ("quick", "smoke") else []
        m = measured([PY, str(BENCH / "fused.py"), "--json", str(js), *quick], json_out=js).check()
        rows += [Row(**r, rss=_rss(m)) for r in fused_rows(m.data, e2e_rate)]
        doc["fused"] = m.data

    # maneuvers: simulated seconds per wall second (issue 14; benchmarks/maneuver.py) -------
    if want("maneuver"):
        from benchmarks.maneuver import maneuver_rows

        man = maneuver_rows(mode, args.jobs, min(args.repeat, 2), args.keep, log)
        for r in man["rows"]:
            m = r.pop("m", None)
            rows.append(Row(**r, rss=_rss(m) if m else ""))
        checks += man["checks"]
        doc["maneuver"] = man["doc"]

    # profile ----------------------------------------------------------------------------
    if want("profile") and cfg["profile"]:
        s = cfg["profile"]
        study = write_study(studies / f"profile-{s}.yaml", s, name=f"profile-{s}", chunk_size=s)
        log(f"profile: cProfile of one {s:,}-point chunk through the runner ...")
        shutil.rmtree(OUT / "profile", ignore_errors=True)
        m = run_task(
            "profile", "--study", str(study), "--chunks-dir", str(OUT / "profile" / "chunks"),
            "--text", str(OUT / "profile.txt"),
        )  # fmt: skip
        doc["profile"] = m.data
        shutil.rmtree(OUT / "profile", ignore_errors=True)

    # reports at scale, w_s by determinant (issue 13; benchmarks/report.py) ----------------
    if want("report"):
        from benchmarks.report import report_rows

        rows.extend(Row(**r) for r in report_rows(mode, args.jobs, args.repeat, args.skip_1e7, log))

    doc["load_end"] = load_average()
    doc["rows"] = [asdict(r) for r in rows]
    doc["checks"] = checks
    return doc


def crossval_line(summary: Any) -> str:
    """One line: the largest disagreements of a crossvalidate summary (best effort)."""
    if isinstance(summary, dict):
        items = []
        for k, v in summary.items():
            if isinstance(v, int | float) and not isinstance(v, bool):
                items.append(f"{k} = {v:.3g}")
            elif isinstance(v, dict):
                sub = [
                    f"{k2} = {v2:.3g}"
                    for k2, v2 in v.items()
                    if isinstance(v2, int | float) and not isinstance(v2, bool)
                ]
                if sub:
                    items.append(f"{k}: " + ", ".join(sub[:4]))
        if items:
            return "; ".join(items[:8])
    return str(summary)[:300]


def print_phases(rows: list[dict[str, Any]], file=sys.stdout) -> None:
    """Where the wall time of each `vacts run` went (from its provenance.json)."""
    first = True
    for r in rows:
        info = r.get("extra") or {}
        t = info.get("timings")
        if not t or not r.get("seconds"):
            continue
        if first:
            print(
                "\nphases of the vacts runs (s; startup = interpreter + imports + exit):", file=file
            )
            first = False
        prov = info.get("wall_time_s_provenance") or 0.0
        wall = info.get("wall_s", r["seconds"])  # linearity rows: seconds = the sweep only
        startup = wall - prov
        print(
            f"  {r['name']} {_fmt_size(r['size'])}: {wall:.2f} = startup {startup:.2f}"
            f" + setup {t['setup_s']:.2f} + chunks {t['chunks_s']:.2f} + concat "
            f"{t['concat_s']:.2f} + rest {prov - t['setup_s'] - t['chunks_s'] - t['concat_s']:.2f}"
            f"; workers: core {t['worker_core_s']:.2f} (cpu {t['worker_core_cpu_s']:.2f}), write "
            f"{t['worker_write_s']:.2f}; {info['chunks']} chunks of {info['chunk_size']:,}; "
            f"CPU {info['cpu_s']:.1f} s = {r['size'] / max(info['cpu_s'], 1e-9):,.0f} points "
            "per CPU-second",
            file=file,
        )


def print_profile(p: dict[str, Any], file=sys.stdout) -> None:
    total = p["profiled_total_s"]
    print(
        f"\nprofile of one {p['points']:,}-point chunk ({p['wall_s']:.2f} s under cProfile):",
        file=file,
    )
    for k, v in p["stages_s"].items():
        print(f"  {k:40s} {v:7.3f} s  {100 * v / total:5.1f} %", file=file)
    print("  top functions by own time:", file=file)
    for r in p["top_tottime"][:10]:
        print(f"    {r['tottime']:7.3f} s  {r['calls']:6d} calls  {r['function']}", file=file)


def _raise_priority(nice: int) -> str:
    """Set this session's autogroup nice and this process's nice value (children inherit)."""
    done = []
    try:
        Path("/proc/self/autogroup").write_text(f"{nice}\n")
        done.append(f"autogroup nice {nice}")
    except OSError as exc:
        print(f"warning: cannot set the autogroup priority: {exc}", file=sys.stderr)
    try:
        os.nice(nice - os.nice(0))
        done.append(f"nice {os.nice(0)}")
    except OSError as exc:
        print(f"warning: cannot set the nice value: {exc}", file=sys.stderr)
    return ", ".join(done) or "default"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="benchmarks/run.py", description=__doc__.split("\n")[0])
    g = p.add_mutually_exclusive_group()
    g.add_argument("--quick", action="store_true", help="small sizes (~1 minute)")
    g.add_argument(
        "--full",
        action="store_true",
        help="larger samples (200-point LP baseline, bigger cross-validation)",
    )
    g.add_argument("--smoke", action="store_true", help="tiny sizes (tests; seconds)")
    p.add_argument("--skip-1e7", action="store_true", help="leave out the 10^7-point run")
    p.add_argument("--jobs", type=int, default=2, help="workers of the parallel runs (2)")
    p.add_argument(
        "--repeat", type=int, default=3, help="runs of each vacts run measured, fastest kept (3)"
    )
    p.add_argument("--baseline-points", type=int, default=None, help="LP baseline sample size")
    p.add_argument("--no-pycapacity", action="store_true", help="compare with the numpy reference")
    p.add_argument(
        "--only",
        help="comma list: e2e,baseline,margin,rigid,linearity,crossval,fused,optimize,"
        "maneuver,profile,report",
    )
    p.add_argument(
        "--keep", action="store_true", help="keep run directories in benchmarks/out/runs"
    )
    p.add_argument("--strict", action="store_true", help="exit 2 when a target is missed")
    p.add_argument(
        "--json", help="also write the figures here (default benchmarks/out/results-MODE.json)"
    )
    p.add_argument(
        "--priority",
        type=int,
        default=None,
        metavar="NICE",
        help="run in a new session whose scheduler autogroup and nice value are NICE "
        "(negative needs root): figures on a machine shared with other work",
    )
    args = p.parse_args(argv)
    if args.priority is not None and os.environ.get("VACTS_BENCH_SESSION") != "1":
        # a new session gets its own autogroup, so only the benchmark's processes change
        # priority (the kernel shares CPU between autogroups before nice values apply)
        cmd = [sys.executable, str(Path(__file__).resolve()), *(argv or sys.argv[1:])]
        env = dict(os.environ, VACTS_BENCH_SESSION="1")
        return subprocess.Popen(cmd, start_new_session=True, env=env).wait()
    priority = "default"
    if args.priority is not None:
        priority = _raise_priority(args.priority)
    mode = "quick" if args.quick else "full" if args.full else "smoke" if args.smoke else "default"
    OUT.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()

    def log(msg: str) -> None:
        print(f"[{time.perf_counter() - t0:6.1f} s] {msg}", file=sys.stderr, flush=True)

    info = machine()
    doc = benchmark(mode, args, log)
    doc["machine"] = info
    doc["date"] = time.strftime("%Y-%m-%d %H:%M:%S %Z")
    doc["total_s"] = time.perf_counter() - t0
    path = Path(args.json) if args.json else OUT / f"results-{mode}.json"
    path.write_text(json.dumps(doc, indent=1, default=str))

    libs = ", ".join(f"{k} {v}" for k, v in info["libraries"].items() if v)
    print(f"vacts_design benchmark ({mode}), {doc['date']}, git {info.get('git', '?')}")
    print(
        f"machine: {info.get('Model name', '?')}, {info.get('CPU(s)', '?')} CPUs, "
        f"{info.get('ram_gib', '?')} GiB RAM, Python {info['python']}; {libs}"
    )
    print(f"kernels: {info['kernels']} (aot: built ahead of time by make; jit: numba)")
    la0, la1 = doc["load_start"], doc["load_end"]
    print(
        f"load average at start {la0[0]:.2f}, at end {la1[0]:.2f} "
        f"(other processes compete for the CPUs when > 0.5); scheduling priority {priority}"
    )
    print()
    print_table([Row(**r) for r in doc["rows"]])
    print()
    for c in doc["checks"]:
        print(f"check: {c}")
    print_phases(doc["rows"])
    if "profile" in doc:
        print_profile(doc["profile"])
    failed = [r["name"] for r in doc["rows"] if r["met"] is False]
    shown = _show(path)
    print(
        f"\n{len(failed)} target(s) missed{': ' + ', '.join(failed) if failed else ''}; "
        f"figures in {shown} ({doc['total_s']:.0f} s)"
    )
    mismatch = any("MISMATCH" in c or "FAILED" in c for c in doc["checks"])
    if mismatch:
        return 1
    return 2 if (args.strict and failed) else 0


if __name__ == "__main__":
    raise SystemExit(main())
