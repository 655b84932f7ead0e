"""Cross-validation suite (issue 5, item 4): fast paths against independent slow paths.

* γ: 10^4 seeded random Table II variants (half of them with a box of external forces, 8
  required vertices each), plus 100 rigid-body 6-D designs: ``evaluate_batch`` (hyperplane
  shifting inside, certified QP outside) against qhull facets of the 2^m corner images of
  the same tension bounds (inside) and scipy's exact BVLS distance (outside), to 1e-9 N.
* tension bounds, compiled kernel (``engine='auto'``) against the numpy reference with
  every thrust window solved by the LP (``ThrustModel(method='lp')``, HiGHS):
  - all 900 intervals of 300 designs: each end certified within 1e-9 N by LP slacks
    (feasible 1e-9 N inside, infeasible 1e-9 N outside), same binding limits, same hover
    verdicts, empty sets empty on the LP too;
  - 60 of them (multirotor ``b mod 3`` of design b) through the whole LP interval search
    (``multirotor_tension_interval(..., engine='numpy')``), ends within 1e-9 N.

The LP interval search is slow (about 0.3 s of CPU per interval: two LPs per sampled or
bisected tension), hence the split; the LP work is shared by two processes.
``python -m vacts_design.validation.crossval`` prints the same figures (``make bench``).
"""

from __future__ import annotations

import os

import numpy as np
import pytest

from vacts_design.model.system import build_system
from vacts_design.model.tension import DEFAULT_SAMPLES, multirotor_tension_interval
from vacts_design.validation.crossval import (
    TOLERANCE,
    _bracket_worker,
    _world_directions,
    format_summary,
    margin_crossvalidation,
    random_rigid_designs,
    random_table2_designs,
    reference_margin,
    tension_bracket_check,
    tension_crossvalidation,
)

SEED = 20_200_605
N_DESIGNS = 10_000
N_TENSION = 300
N_TENSION_FULL = 60
N_RIGID = 100
JOBS = min(2, os.cpu_count() or 1)


def _check_margin(summary: dict, min_inside: int, min_outside: int) -> None:
    assert summary["invariant_violations"] == 0
    assert summary["verdict_mismatch"] == 0
    assert summary["compared"] >= 0.75 * summary["n"], summary
    assert summary["kinds"]["inside"] >= min_inside, summary["kinds"]
    assert summary["kinds"]["outside"] >= min_outside, summary["kinds"]
    assert summary["max_abs_diff"] <= TOLERANCE, summary["worst"]


def test_reference_margin_oracle_on_closed_forms():
    """The oracle itself: unit box W = I (γ is a coordinate distance) and a flat W."""
    W, lo, hi = np.eye(3), np.zeros(3), np.ones(3)
    g, kind = reference_margin(W, lo, hi, np.array([[0.5, 0.5, 0.2]]))
    assert kind == "inside" and g == pytest.approx(0.2, abs=1e-15)
    g, kind = reference_margin(W, lo, hi, np.array([[0.5, 0.5, 0.5], [2.0, 0.5, 3.0]]))
    assert kind == "outside" and g == pytest.approx(-np.hypot(1.0, 2.0), abs=1e-15)
    flat = np.array([[1.0, 0.0, 1.0], [0.0, 1.0, 1.0], [0.0, 0.0, 0.0]])
    assert reference_margin(flat, lo, hi, np.array([[0.5, 0.5, 0.0]])) == (0.0, "flat")
    g, kind = reference_margin(flat, lo, hi, np.array([[0.5, 0.5, 0.3]]))
    assert kind == "flat" and g == pytest.approx(-0.3, abs=1e-15)


def test_capacity_margin_fast_path_equals_qhull_path_on_1e4_designs():
    half = N_DESIGNS // 2
    plain = margin_crossvalidation(*random_table2_designs(half, SEED), label="table2")
    _check_margin(plain, min_inside=1000, min_outside=1000)
    boxed = margin_crossvalidation(
        *random_table2_designs(N_DESIGNS - half, SEED + 1, external=True),
        label="table2+external box",
    )
    _check_margin(boxed, min_inside=20, min_outside=1000)
    assert plain["n"] + boxed["n"] == N_DESIGNS
    print(format_summary({"seed": SEED, "tolerance": TOLERANCE, "margin": [plain, boxed],
                          "tension": None, "seconds": 0.0}))  # fmt: skip


def test_capacity_margin_fast_path_equals_qhull_path_rigid_body_6d():
    res = margin_crossvalidation(*random_rigid_designs(N_RIGID, SEED + 2), label="rigid")
    _check_margin(res, min_inside=10, min_outside=10)


def _tension_designs(n):
    system, ov = random_table2_designs(N_DESIGNS // 2, SEED)
    return system, {k: v[:n] for k, v in ov.items()}


def test_tension_ends_of_300_designs_certified_by_the_lp_path():
    res = tension_bracket_check(*_tension_designs(N_TENSION), n_jobs=JOBS)
    assert res["n"] == N_TENSION and res["intervals"] == 3 * N_TENSION
    for key in ("end_failures", "limit_mismatch", "hover_mismatch", "empty_failures"):
        assert res[key] == 0, (key, res["failures"])
    assert res["ends"] >= 1500
    # the sample exercises every limit at both ends, and empty sets
    assert res["limits_lo"].get("minimum_thrust", 0) >= 10, res["limits_lo"]
    for name in ("propeller_saturation", "winch_torque", "minimum_thrust"):
        assert res["limits_hi"].get(name, 0) >= 10, res["limits_hi"]
    assert res["empty"] >= 10


def test_lp_bracket_detects_an_end_off_by_more_than_the_tolerance():
    """The certificate is sharp: an end moved by 3e-9 N fails it, by 3e-10 N passes."""
    system, ov = _tension_designs(100)
    sysb = build_system(system, ov)
    u = _world_directions(sysb)
    keys = ("lo", "hi", "limit_lo", "limit_hi", "status")
    fast = {k: np.zeros((100, 3), float if k in ("lo", "hi") else np.int8) for k in keys}
    for j in range(3):
        psi = np.arctan2(u[:, j, 1], u[:, j, 0])
        r = multirotor_tension_interval(sysb.multirotors[j], u[:, j], psi, engine="numba")
        for k in keys:
            fast[k][:, j] = getattr(r, k)
    raised = np.flatnonzero((fast["lo"] > 0).any(axis=1))[:3]  # lower end above zero
    plain = np.flatnonzero(~np.isnan(fast["hi"]).any(axis=1))[:3]
    rows = np.concatenate([raised, plain])
    assert len(raised) == 3
    sub = {k: v[rows] for k, v in ov.items()}
    base = {k: v[rows] for k, v in fast.items()}
    base["samples"] = DEFAULT_SAMPLES
    finite = ~np.isnan(base["hi"])
    up = base["lo"] > 0
    assert np.all(_bracket_worker(system, sub, base, TOLERANCE)["ok_hi"])
    for shift, ok in ((3e-10, True), (-3e-10, True), (3e-9, False), (-3e-9, False)):
        got = _bracket_worker(system, sub, dict(base, hi=base["hi"] + shift), TOLERANCE)
        assert np.all(got["ok_hi"][finite] == ok), ("hi", shift)
        got = _bracket_worker(system, sub, dict(base, lo=base["lo"] + shift), TOLERANCE)
        assert np.all(got["ok_lo"][up] == ok), ("lo", shift)


def test_tension_kernel_equals_lp_interval_search():
    res = tension_crossvalidation(
        *_tension_designs(N_TENSION_FULL), multirotors="one", n_jobs=JOBS, lp_xtol=1e-10
    )
    assert res["n"] == N_TENSION_FULL and res["intervals"] == N_TENSION_FULL
    assert res["engine"] == "auto" and res["kernel"]
    assert res["nan_mismatch"] == 0, res["mismatches"]
    assert res["limit_mismatch"] == 0, res["mismatches"]
    assert res["status_mismatch"] == 0, res["mismatches"]
    assert res["max_abs_diff"] <= TOLERANCE, res["worst"]
    # the pipeline's intervals (the fused kernel, issue 15) against the LP path as well
    assert res["pipeline_path"] == "fused"
    assert res["pipeline_mismatch"] == 0 and res["pipeline_max_abs_diff"] <= TOLERANCE
    assert res["limits_hi"].get("propeller_saturation", 0) >= 30, res["limits_hi"]
    print(
        f"tension kernel vs LP interval search: max |Δt| = {res['max_abs_diff']:.2e} N over "
        f"{res['intervals']} intervals, LP {res['seconds_lp']:.1f} s"
    )
