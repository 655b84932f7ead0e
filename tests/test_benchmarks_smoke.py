"""Correctness checks of the benchmark harness (benchmarks/), on small sizes; no timing.

* the fast path (closed-form thrust window, compiled tension kernel, batched margin) equals
  the per-design LP path on a sample of a benchmark study;
* the batched capacity margin equals an independent per-design hyperplane shifting (the
  algorithm of pycapacity's ``hyper_plane_shift_method``, in plain numpy), and pycapacity
  itself when it happens to be importable;
* ``benchmarks/run.py --smoke`` runs end to end and reports its checks as OK.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from benchmarks.common import grid_counts, write_study
from benchmarks.reference import (
    evaluate_point_lp,
    hyperplane_shift,
    lp_system,
    margin_from_hrep,
    random_margin_problems,
)
from benchmarks.tasks import compare_results, concat_results, take
from tests.support import ROOT
from vacts_design.model.margin import capacity_margin
from vacts_design.model.pipeline import evaluate_batch
from vacts_design.model.system import build_system
from vacts_design.study.spec import load_study

TOL = 1e-9  # N


@pytest.mark.parametrize(
    ("n", "counts"),
    [
        (3, (3, 1, 1, 1)),
        (2_000, (2, 10, 10, 10)),
        (10**4, (10, 10, 10, 10)),
        (10**6, (100, 100, 10, 10)),
        (10**7, (100, 100, 100, 10)),
    ],
)
def test_grid_counts(n, counts):
    assert grid_counts(n) == counts
    assert int(np.prod(counts)) == n


def test_generated_study_has_the_requested_size(tmp_path):
    path = write_study(tmp_path / "s.yaml", 2_000)
    study = load_study(path)
    assert study.size == 2_000
    assert set(study.metrics) == {"capacity_margin", "tension_bounds", "limits"}


def test_lp_system_forces_the_lp_window():
    from vacts_design.config.loading import load_system

    system = load_system(ROOT / "configs" / "vacts_table2.yaml")
    sysb = build_system(system, {}, size=2)
    assert all(ms.thrust.closed_form for ms in sysb.multirotors)
    lp = lp_system(sysb)
    assert not any(ms.thrust.closed_form for ms in lp.multirotors)
    assert all(ms.thrust.method == "lp" for ms in lp.multirotors)
    assert all(ms.thrust.closed_form for ms in sysb.multirotors)  # the original is untouched


def test_fast_path_equals_lp_path_on_a_sample(tmp_path):
    study = load_study(write_study(tmp_path / "s.yaml", 2_000))
    metrics = list(study.metrics)
    fast = evaluate_batch(study.system, study.overrides(0, study.size), metrics=metrics)
    # one feasible and one infeasible design (the compiled kernel ran: B = 2000 ≥ 32)
    ok = np.flatnonzero(fast.status == "ok")
    bad = np.flatnonzero(fast.status == "infeasible")
    assert len(ok) and len(bad)
    idx = np.array([ok[len(ok) // 2], bad[len(bad) // 3]])
    lp = [
        evaluate_point_lp(study.system, study.overrides(int(i), int(i) + 1), metrics) for i in idx
    ]
    c = compare_results(take(fast, idx), concat_results(lp))
    assert c["designs"] == 2
    assert c["same_nan_pattern"]
    assert c["status_agree"] == 2
    assert c["limit_hi_agree"] == 2 and c["limit_lo_agree"] == 2
    assert c["max_abs_tension_lo_N"] <= TOL
    assert c["max_abs_tension_hi_N"] <= TOL
    assert c["max_abs_gamma_N"] <= TOL


def test_reference_hyperplane_shift_on_a_cube():
    H, d = hyperplane_shift(np.eye(3), np.zeros(3), np.ones(3))
    assert H.shape == (6, 3) and d.shape == (6,)
    assert margin_from_hrep(H, d, np.full((1, 3), 0.5)) == pytest.approx(0.5)
    assert margin_from_hrep(H, d, np.array([[0.5, 0.5, 0.9]])) == pytest.approx(0.1)


@pytest.mark.parametrize(("d", "m", "B"), [(3, 3, 200), (3, 5, 50), (6, 8, 20)])
def test_batched_margin_equals_per_design_reference(d, m, B):
    W, lo, hi, p = random_margin_problems(d, m, B, seed=d * 10 + m)
    res = capacity_margin(W, lo, hi, p)
    assert np.all(res.status == "ok")
    ref = np.array(
        [margin_from_hrep(*hyperplane_shift(W[b], lo[b], hi[b]), p[b]) for b in range(B)]
    )
    assert np.all(ref > 0)
    np.testing.assert_allclose(res.gamma, ref, rtol=0, atol=TOL)


def test_batched_margin_equals_pycapacity_when_available():
    algorithms = pytest.importorskip("pycapacity.algorithms")
    W, lo, hi, p = random_margin_problems(6, 8, 10, seed=3)
    res = capacity_margin(W, lo, hi, p)
    for b in range(len(W)):
        H, dd = algorithms.hyper_plane_shift_method(W[b], lo[b], hi[b])
        assert margin_from_hrep(H, dd, p[b]) == pytest.approx(res.gamma[b], abs=TOL)


@pytest.mark.slow
def test_harness_runs_end_to_end_at_tiny_sizes(tmp_path):
    out = tmp_path / "out"
    env = dict(os.environ, VACTS_BENCH_OUT=str(out))
    js = tmp_path / "figures.json"
    cmd = [sys.executable, str(ROOT / "benchmarks" / "run.py"), "--smoke", "--no-pycapacity"]
    cmd += ["--jobs", "1", "--only", "e2e,baseline,margin,rigid,linearity,optimize"]
    cmd += ["--json", str(js)]
    proc = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=240)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "| name" in proc.stdout and "met?" in proc.stdout
    doc = json.loads(js.read_text())
    names = [r["name"] for r in doc["rows"]]
    assert "e2e vacts run --jobs 1" in names
    assert "baseline per design, LP" in names
    assert any(n.startswith("margin 6x8") for n in names)
    assert any(n.startswith("rigid body") for n in names)
    assert any(n.startswith("linearity") for n in names)
    assert "optimizer DE vs evaluate_batch alone" in names
    assert "optimizer NSGA-II vs evaluate_batch alone" in names
    for r in doc["rows"]:
        if r["rate"] is not None:
            assert r["rate"] > 0
    assert doc["checks"] and all("OK" in c for c in doc["checks"]), doc["checks"]
    assert (out / "studies" / "vacts-2000.yaml").exists()  # VACTS_BENCH_OUT was honoured
