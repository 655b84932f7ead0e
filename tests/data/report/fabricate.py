"""A fabricated run directory laid out exactly as docs/STUDIES.md describes.

Used by tests/test_plots.py and tests/test_report.py to exercise figures and the report
without the runner or the analysis core.  The numbers come from a small stand-in model
(the ACTS closed-form tension bound, a made-up VACTS derating, hyperplane shifting on the
3-cable point mass), plausible enough that curves and heatmaps have their real shape:
γ peaks near 50° for the ACTS, VACTS designs with large drums become infeasible or cannot
hover.  Nothing here is the package's model.
"""

from __future__ import annotations

import itertools
import json
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import yaml

G = 9.81
MQ = 1.05
F_ACTS = 18.0
AZ = np.deg2rad([0.0, 120.0, -120.0])
INCL = "cables[*].inclination"
RADIUS = "quadrotors[*].winches[0].drum_radius"
OFFSET = "quadrotors[*].winches[0].offset"
REPO = Path(__file__).resolve().parents[3]


def directions(theta_deg: float) -> np.ndarray:
    th = np.deg2rad(theta_deg)
    return np.stack([np.cos(AZ) * np.sin(th), np.sin(AZ) * np.sin(th), np.full(3, np.cos(th))])


def gamma(W: np.ndarray, lo: np.ndarray, hi: np.ndarray, w: np.ndarray) -> float:
    """Hyperplane shifting for a 3x3 wrench matrix (signed: facet distance, negative out)."""
    best = np.inf
    for i, j in itertools.combinations(range(3), 2):
        n = np.cross(W[:, i], W[:, j])
        n /= np.linalg.norm(n)
        p = n @ W
        top = np.sum(np.maximum(p * lo, p * hi))
        bot = np.sum(np.minimum(p * lo, p * hi))
        best = min(best, top - n @ w, n @ w - bot)
    return float(best)


def evaluate(theta: float, radius: float, offset: tuple, arch: str) -> dict:
    F = F_ACTS if arch == "acts" else F_ACTS - 150.0 * radius - 100.0 * float(np.abs(offset).sum())
    w = MQ * G if arch == "acts" else (MQ + 0.15) * G
    th = np.deg2rad(theta)
    W = directions(theta)
    req = np.array([0.0, 0.0, 1.0 * G])
    row: dict = {"architecture": arch}
    if F <= w:
        row.update(status="infeasible", feasible=False, capacity_margin_N=np.nan)
        row["reason"] = (
            "infeasible: multirotor 1 cannot hover (its weight exceeds its thrust window)"
        )
        hi = np.full(3, np.nan)
        lim = "empty"
    else:
        t = -w * np.cos(th) + np.sqrt(F**2 - (w * np.sin(th)) ** 2)
        lim = "propeller_saturation"
        if arch == "vacts" and radius > 0.025:
            t = min(t, 0.5886 / radius * 0.5)
            lim = "winch_torque"
        hi = np.full(3, t)
        g = gamma(W, np.zeros(3), hi, req)
        ok = g >= 0
        row.update(
            status="ok" if ok else "infeasible",
            feasible=bool(ok),
            capacity_margin_N=g,
            reason="" if ok else "infeasible: task wrench outside the available wrench set",
        )
    row["binding_facet"] = 0
    for i in range(3):
        row[f"tension_min_N[{i}]"] = 0.0 if np.isfinite(hi[i]) else np.nan
        row[f"tension_max_N[{i}]"] = hi[i]
        row[f"limit_hi[{i}]"] = lim
        row[f"limit_lo[{i}]"] = "tension_min" if np.isfinite(hi[i]) else "empty"
    s = 1.0 / (np.sin(th) * np.cos(th) + 0.05)
    row["manipulability"] = 1.0 / s if arch == "acts" else 2.0 / s
    row["reciprocal_manipulability"] = 1.0 / row["manipulability"]
    row["_W"], row["_hi"], row["_F"], row["_req"] = W, hi, F, req
    return row


STUDY = {
    "name": "fixture-study",
    "description": "A fabricated study: γ against inclination, drum radius and winch offset.",
    "set": {"quadrotors[*].winches[0].rot_z": 0},
    "sweep": {
        INCL: {"range": [5, 90, 5]},
        RADIUS: [0.01, 0.02, 0.03, 0.05],
        OFFSET: [[0, 0, 0], [0.02, 0, 0]],
    },
    "zip": [],
    "compare": ["acts", "vacts"],
    "metrics": ["capacity_margin", "tension_bounds", "limits", "reciprocal_manipulability"],
    "chunk_size": 20000,
    "designs": [{"label": "nominal", "at": {INCL: 50, RADIUS: 0.02}}],
    "plots": [
        {
            "type": "line",
            "x": INCL,
            "y": "capacity_margin",
            "hue": "architecture",
            "title": "Capacity margin against inclination",
            "mark": "optimum",
            "reference": {"x": 50, "label": "paper: ACTS optimum 50°"},
        },
        {"type": "line", "x": RADIUS, "y": "capacity_margin", "hue": [OFFSET], "mark": None},
        {"type": "line", "x": INCL, "y": "reciprocal_manipulability", "hue": "architecture"},
        {
            "type": "heatmap",
            "x": RADIUS,
            "y": INCL,
            "z": "capacity_margin",
            "architecture": "vacts",
        },
        {"type": "heatmap", "x": RADIUS, "y": INCL, "z": "capacity_margin"},
        {"type": "spaces", "design": "nominal"},
    ],
}


def results(exclude=None) -> tuple[dict[str, list], dict[str, dict]]:
    """Tidy columns (STUDIES.md layout) and the exported designs keyed by LABEL-ARCH.

    ``exclude(theta, radius, offset, arch) -> bool`` marks rows ``excluded`` (a constraint
    of the study broken: the numbers stay, the status and reason say so), as issue 12's
    constraints do."""
    cols: dict[str, list] = {}
    designs = {}
    grid = list(
        itertools.product(range(5, 90, 5), [0.01, 0.02, 0.03, 0.05], [(0, 0, 0), (0.02, 0, 0)])
    )
    for point, (th, r, off) in enumerate(grid):
        for arch in ("acts", "vacts"):
            row = evaluate(th, r, off, arch)
            if exclude is not None and exclude(th, r, off, arch):
                row.update(status="excluded", feasible=False)
                row["reason"] = "excluded: breaks a constraint of the study"
            flat = {"point": point, INCL: float(th), RADIUS: r}
            flat.update({f"{OFFSET}[{k}]": float(v) for k, v in enumerate(off)})
            flat.update({k: v for k, v in row.items() if not k.startswith("_")})
            for k, v in flat.items():
                cols.setdefault(k, []).append(v)
            if th == 50 and r == 0.02 and off == (0, 0, 0):
                designs[f"nominal-{arch}"] = design_json(row, th, r, off)
    return cols, designs


def design_json(row: dict, th, r, off) -> dict:
    hi = row["_hi"]
    F = row["_F"]
    thrust = np.linalg.norm(hi[0] * row["_W"][:, 0] + np.array([0, 0, MQ * G]))
    quads = [
        {
            "index": j,
            "mass_kg": MQ + (0.15 if row["architecture"] == "vacts" else 0.0),
            "heading_deg": float(np.rad2deg(AZ[j])),
            "yaw": "radial",
            "hover_thrust_window_N": [0.0, F],
            "thrust_window_at_max_tension_N": [0.0, F],
            "thrust_at_max_tension_N": float(thrust),
        }
        for j in range(3)
    ]
    return {
        "label": "nominal",
        "architecture": row["architecture"],
        "capacity_margin": float(row["capacity_margin_N"]),
        "capacity_margin_unit": "N",
        "feasible": bool(row["feasible"]),
        "status": row["status"],
        "reason": row["reason"],
        "tension_bounds": [[0.0, float(h)] for h in hi],
        "limits": [row["limit_hi[0]"]] * 3,
        "binding_facet": None,
        "binding_vertex": 0,
        "manipulability": row["manipulability"],
        "wrench_volume": None,
        "cables": [],
        "quadrotors": quads,
        "required_wrench": [row["_req"].tolist()],
        "W": row["_W"].tolist(),
        "tension_lo": [0.0, 0.0, 0.0],
        "tension_hi": hi.tolist(),
        "required": [row["_req"].tolist()],
        "thrust_min": [0.0] * 3,
        "thrust_max": [4.5] * 3,
        "n_propellers": [4] * 3,
        "sweep": {INCL: th, RADIUS: r, OFFSET: list(off)},
        "point": 0,
    }


def make_run_dir(root: Path, plots: list | None = None, exclude=None) -> Path:
    """Write a complete fabricated run directory under ``root`` and return it.

    ``plots`` replaces the study's plot declarations (tests that only need one figure);
    ``exclude`` marks rows ``excluded`` (see :func:`results`).
    """
    run = Path(root)
    (run / "designs").mkdir(parents=True, exist_ok=True)
    (run / "chunks").mkdir(exist_ok=True)
    study = dict(STUDY)
    if plots is not None:
        study["plots"] = plots
    study["system"] = str(REPO / "configs" / "vacts_table2.yaml")
    (run / "study.yaml").write_text(yaml.safe_dump(study, sort_keys=False, allow_unicode=True))
    system = yaml.safe_load((REPO / "configs" / "vacts_table2.yaml").read_text())
    (run / "system.yaml").write_text(yaml.safe_dump(system, sort_keys=False))
    cols, designs = results(exclude)
    table = pa.table(cols)
    pq.write_table(table, run / "results.parquet")
    for name, d in designs.items():
        (run / "designs" / f"{name}.json").write_text(json.dumps(d, indent=2))
    prov = {
        "package": {"name": "vacts_design", "version": "0.1.0"},
        "versions": {"numpy": np.__version__, "pyarrow": pa.__version__, "python": "3.11"},
        "git": {"revision": "0123456789abcdef0123456789abcdef01234567", "dirty": False},
        "platform": "Linux-x86_64",
        "command": ["vacts", "run", "studies/fixture.yaml"],
        "study_sha256": "ab" * 32,
        "start": "2024-01-01T00:00:00+00:00",
        "end": "2024-01-01T00:00:01.5+00:00",
        "wall_time_s": 1.5,
        "points": len(cols["point"]) // 2,
        "points_per_second": len(cols["point"]) / 2 / 1.5,
        "jobs": 2,
        "backend": "loky",
    }
    (run / "provenance.json").write_text(json.dumps(prov, indent=2))
    return run


if __name__ == "__main__":  # pragma: no cover
    import sys

    print(make_run_dir(Path(sys.argv[1])))
