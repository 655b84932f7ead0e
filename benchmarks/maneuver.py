"""Closed-loop simulation speed (issue 14): simulated seconds per wall second of the resize
maneuver (``studies/resize.yaml``: 5 s of settling + 40 s, 50 Hz controller, 200 Hz
attitude loop, 9000 restarts of solve_ivp) for one run and for ``--runs 100``, and of the
rigid-payload study ``studies/extra/rigid_platform_resize.yaml`` (3 s + 30 s, one run).

Each measurement is ``vacts simulate STUDY --out DIR --runs N --jobs J -q --no-report`` in
its own process (:func:`benchmarks.common.measured`); the rate is read from the run's
``statistics.json``: ``runs × simulated seconds / wall seconds of the simulation phase``
(imports, validation, γ along the trajectory and writing the time series are outside it;
the process's wall time is in the table's seconds column).  The fastest of ``repeat`` runs
is kept.  In ``--smoke`` mode the maneuvers are shortened to 2 s (4 runs of the resize).
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any

import yaml

from benchmarks.common import OUT, PY, ROOT, measured

RESIZE = ROOT / "studies" / "resize.yaml"
#: The rigid-body payload (six quadrotors, a 2 kg platform): one run, a row of its own.
RIGID = ROOT / "studies" / "extra" / "rigid_platform_resize.yaml"
#: Monte Carlo runs per mode.
RUNS = {"smoke": 4, "quick": 20, "default": 100, "full": 100}


def study_for(mode: str) -> Path:
    """The resize study; in smoke mode a 2-s version of it (same controller and system)."""
    if mode != "smoke":
        return RESIZE
    doc = yaml.safe_load(RESIZE.read_text(encoding="utf-8"))
    doc["system"] = str((RESIZE.parent / doc["system"]).resolve())
    doc["name"] = "resize-smoke"
    doc["maneuver"] = {
        "duration": 2.0,
        "segments": [{"at": 0.2, "to": {"cables[*].length": 1.05}, "duration": 1.5}],
    }
    path = OUT / "studies" / "resize-smoke.yaml"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(yaml.safe_dump(doc, sort_keys=False), encoding="utf-8")
    return path


def rigid_study_for(mode: str) -> Path:
    """The rigid-platform study; in smoke mode a 2-s version of it (a 5° turn)."""
    if mode != "smoke":
        return RIGID
    doc = yaml.safe_load(RIGID.read_text(encoding="utf-8"))
    doc["system"] = str((RIGID.parent / doc["system"]).resolve())
    doc["name"] = "rigid-platform-smoke"
    doc["maneuver"] = {
        "duration": 2.0,
        "segments": [{"at": 0.2, "to": {"payload.orientation[2]": 5.0}, "duration": 1.5}],
    }
    path = OUT / "studies" / "rigid-platform-smoke.yaml"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(yaml.safe_dump(doc, sort_keys=False), encoding="utf-8")
    return path


def simulate(study: Path, runs: int, jobs: int, repeat: int, keep: bool) -> dict[str, Any]:
    """The fastest of ``repeat`` ``vacts simulate`` runs: wall time, peak RSS, the rate."""
    best: dict[str, Any] | None = None
    for k in range(max(1, repeat)):
        out = OUT / "runs" / f"maneuver-{runs}-{k}"
        shutil.rmtree(out, ignore_errors=True)
        cmd = [PY, "-m", "vacts_design.cli", "simulate", str(study), "--out", str(out)]
        cmd += ["--runs", str(runs), "--jobs", str(jobs), "-q", "--no-report"]
        m = measured(cmd).check()
        stats = json.loads((out / "statistics.json").read_text())
        sim = stats["simulation"]
        worst_drift = max(r["constraint_error_max_m"] for r in stats["runs"])
        got = {
            "measured": m,
            "wall_s": m.wall_s,
            "simulate_s": sim["wall_s"],
            "rate": sim["simulated_seconds_per_wall_second"],
            "simulated_s": sim["simulated_s"] + sim.get("settle_s", 0.0),
            "drift_m": worst_drift,
            "steps": sim["integrator_steps"],
            "rhs": sim["rhs_evaluations"],
            "all_walls_s": [],
        }
        if best is None or got["simulate_s"] < best["simulate_s"]:
            walls = best["all_walls_s"] if best else []
            best = got
            best["all_walls_s"] = walls
        best["all_walls_s"].append(sim["wall_s"])
        if not keep:
            shutil.rmtree(out, ignore_errors=True)
    assert best is not None
    return best


def maneuver_rows(mode: str, jobs: int, repeat: int, keep: bool, log) -> dict[str, Any]:
    """Rows (plain dicts of :class:`benchmarks.run.Row` fields) and checks of the section."""
    study = study_for(mode)
    n = RUNS[mode]
    log(f"maneuver: vacts simulate {study.name}, 1 run ...")
    one = simulate(study, 1, 1, repeat, keep)
    log(f"  {one['simulate_s']:.1f} s, {one['rate']:.2f} simulated s per wall s")
    log(f"maneuver: vacts simulate {study.name} --runs {n} --jobs {jobs} ...")
    many = simulate(study, n, jobs, repeat, keep)
    log(f"  {many['simulate_s']:.1f} s, {many['rate']:.2f} simulated s per wall s")
    rows = []
    for label, r, runs in (("1 run --jobs 1", one, 1), (f"--runs {n} --jobs {jobs}", many, n)):
        rows.append(
            {
                "name": f"maneuver {study.stem} {label} (sim-s/s)",
                "size": runs,
                "seconds": r["wall_s"],
                "rate": r["rate"],
                "ratio": f"sim phase {r['simulate_s']:.1f} s",
                "m": r["measured"],
                "extra": {k: v for k, v in r.items() if k != "measured"},
            }
        )
    rigid_study = rigid_study_for(mode)
    log(f"maneuver: vacts simulate {rigid_study.name} (rigid payload), 1 run ...")
    rig = simulate(rigid_study, 1, 1, repeat, keep)
    log(f"  {rig['simulate_s']:.1f} s, {rig['rate']:.2f} simulated s per wall s")
    cost = many["simulate_s"] / one["simulate_s"]
    rows.append(
        {
            "name": f"  {n} runs / 1 run, simulation phase",
            "size": n,
            "seconds": None,
            "rate": None,
            "ratio": f"{cost:.2f}x the time for {n}x the runs",
        }
    )
    rows.append(
        {
            "name": f"maneuver {rigid_study.stem} 1 run --jobs 1 (sim-s/s)",
            "size": 1,
            "seconds": rig["wall_s"],
            "rate": rig["rate"],
            "ratio": f"sim phase {rig['simulate_s']:.1f} s",
            "m": rig["measured"],
            "extra": {k: v for k, v in rig.items() if k != "measured"},
        }
    )
    drift = max(one["drift_m"], many["drift_m"], rig["drift_m"])
    ok = drift < 1e-8
    checks = [
        f"maneuver constraint drift (largest |d| - l before a projection, every run): "
        f"{drift:.1e} m -> {'OK' if ok else 'MISMATCH'} (< 1e-8 m)"
    ]
    return {
        "rows": rows,
        "checks": checks,
        "doc": {
            "one": one | {"measured": None},
            "many": many | {"measured": None},
            "rigid": rig | {"measured": None},
        },
    }
