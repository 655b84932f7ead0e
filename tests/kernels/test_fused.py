"""The fused kernel (issue 15): one compiled pass per design gives what the staged path gives.

The staged path (``evaluate_batch(..., fused=False)``: the tension kernel over the batch, then
numpy hyperplane shifting and the certified QP) is the reference.  The fused pass does the same
arithmetic in the same order, so every column is compared bit for bit: tension ends, binding
limits, statuses, thrust windows, headings, γ, facets, vertices, reasons.  Designs it hands
back (no feasible sample, a distance its bounded least squares does not certify, non-finite
inputs) are computed by the staged path itself, which the same comparison covers.
"""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tests.support import ROOT, shipped_config
from vacts_design.base.errors import VactsError
from vacts_design.config.paths import set_path
from vacts_design.kernels import dispatch
from vacts_design.model import pipeline
from vacts_design.model.margin import fused_tables
from vacts_design.model.pipeline import evaluate_batch

VACTS = shipped_config("vacts_table2.yaml")
ACTS = shipped_config("acts_table2.yaml")
RIGID = shipped_config("rigid_body_6.yaml")
PROTO = shipped_config("prototype.yaml")
PAIRS = shipped_config("pairs_rigid_body.yaml")

TENSION = ("lo", "hi", "limit_lo", "limit_hi", "status", "pieces", "thrust_window", "thrust",
           "hover_window", "heading")  # fmt: skip
MARGIN = ("gamma", "inside", "facet", "vertex", "flat", "status", "reason")


def _same(a, b) -> bool:
    a, b = np.asarray(a), np.asarray(b)
    return a.shape == b.shape and np.array_equal(a, b, equal_nan=a.dtype.kind == "f")


def assert_identical(staged, fused) -> None:
    """Every result of two BatchResults of the same designs, bit for bit."""
    assert fused.extras["path"] == "fused" and staged.extras["path"] == "staged"
    for f in TENSION:
        assert _same(getattr(staged.tension, f), getattr(fused.tension, f)), f
    for f in MARGIN:
        assert _same(getattr(staged.margin, f), getattr(fused.margin, f)), f
    for f in ("capacity_margin", "feasible", "status", "reason_code", "reason_index", "W"):
        assert _same(getattr(staged, f), getattr(fused, f)), f
    assert _same(staged.reasons(), fused.reasons())
    a, b = staged.columns(), fused.columns()
    assert a.keys() == b.keys()
    for k in a:
        assert _same(a[k], b[k]), k


def both(system, overrides, size=None, **kw):
    staged = evaluate_batch(system, overrides, size=size, fused=False, **kw)
    fused = evaluate_batch(system, overrides, size=size, fused=True, **kw)
    assert_identical(staged, fused)
    return staged, fused


def _rng(seed):
    return np.random.default_rng(seed)


def _five(B, rng):
    """The issue's five independent columns on the Table II VACTS."""
    return {
        "quadrotors[0].winches[0].drum_radius": rng.uniform(0.005, 0.05, B),
        "quadrotors[1].winches[0].rot_z": rng.uniform(0, 90, B),
        **{f"cables[{i}].inclination": rng.uniform(20, 70, B) for i in range(3)},
    }


def _asymmetric(B, rng):
    """Every multirotor and cable different in every design."""
    ov = {}
    for j in range(3):
        w = f"quadrotors[{j}].winches[0]"
        ov[f"{w}.drum_radius"] = rng.uniform(0.0, 0.06, B)
        ov[f"{w}.rot_z"] = rng.uniform(0, 180, B)
        ov[f"{w}.exit_offset"] = rng.uniform(-0.03, 0.03, B)
        ov[f"{w}.mass"] = rng.uniform(0, 0.4, B)
        ov[f"{w}.offset"] = rng.uniform(-0.03, 0.03, (B, 3))
        ov[f"quadrotors[{j}].mass"] = rng.uniform(0.5, 2.5, B)
        ov[f"quadrotors[{j}].com"] = rng.uniform(-0.03, 0.03, (B, 3))
        ov[f"cables[{j}].inclination"] = rng.uniform(5, 85, B)
        ov[f"cables[{j}].azimuth"] = rng.uniform(-180, 180, B)
    return ov


def _yaw(system, value):
    for j in range(len(system["quadrotors"])):
        system = set_path(system, f"quadrotors[{j}].yaw", value)
    return system


def _incl(r, B, lo=10, hi=80):
    return {"cables[*].inclination": r.uniform(lo, hi, B)}


RIGID_EXT = [[-1, 1], [0, 0], [0, 0], [0, 0], [-0.1, 0.1], [0, 0]]

#: name → (seeded generator → (system, overrides)); B a few hundred designs each
CASES = {
    "five columns": lambda r: (VACTS, _five(400, r)),
    "fully asymmetric": lambda r: (VACTS, _asymmetric(400, r)),
    "cannot hover": lambda r: (
        VACTS,
        {"quadrotors[*].mass": r.uniform(1.0, 5.0, 300), **_incl(r, 300, 20, 70)},
    ),
    "wide inclinations, flat": lambda r: (
        VACTS,
        {
            "cables[*].inclination": r.choice([0.0, 45.0, 90.0, 180.0], 300),
            "cables[*].azimuth": r.choice([0.0, 120.0], 300),
            "quadrotors[*].winches[0].drum_radius": r.uniform(0.0, 0.1, 300),
        },
    ),
    "tension_min > 0, thrust_min > 0": lambda r: (
        VACTS,
        {
            "tension_min": r.uniform(0, 4, 300),
            "quadrotors[*].thrust_min": r.uniform(0, 2, 300),
            **_incl(r, 300),
        },
    ),
    "small torque": lambda r: (
        VACTS,
        {"quadrotors[*].winches[0].torque_max": r.uniform(0.001, 0.2, 300), **_incl(r, 300)},
    ),
    "fixed yaw": lambda r: (
        _yaw(VACTS, 10.0),
        {"quadrotors[*].yaw": r.uniform(-180, 180, 300), **_incl(r, 300)},
    ),
    "optimal yaw": lambda r: (_yaw(VACTS, "optimal"), _incl(r, 40)),
    "external box": lambda r: (
        set_path(VACTS, "task.external_wrench", [[-1, 1], [-0.5, 0.5], [-2, 2]]),
        _incl(r, 300),
    ),
    "acts": lambda r: (
        ACTS,
        {"quadrotors[*].mass": r.uniform(0.5, 3, 300), **_incl(r, 300, 0, 90)},
    ),
    "guide winches": lambda r: (PROTO, _incl(r, 300, 0, 90)),
    "rigid, six distinct": lambda r: (
        RIGID,
        {
            **{f"cables[{i}].inclination": r.uniform(10, 80, 300) for i in range(6)},
            **{
                f"quadrotors[{j}].winches[0].drum_radius": r.uniform(0, 0.04, 300) for j in range(6)
            },
        },
    ),
    "rigid, turned payload": lambda r: (
        RIGID,
        {"payload.orientation": r.uniform(-20, 20, (300, 3)), **_incl(r, 300)},
    ),
    "rigid, external": lambda r: (
        set_path(RIGID, "task.external_wrench", RIGID_EXT),
        {"moment_scale": r.uniform(0.05, 2, 300), **_incl(r, 300)},
    ),
}


@pytest.mark.parametrize("name", list(CASES))
def test_fused_equals_staged_bit_for_bit(name):
    system, ov = CASES[name](_rng(sorted(CASES).index(name)))
    both(system, ov)


def test_the_cases_cover_inside_outside_flat_and_infeasible_multirotors():
    """The comparisons above are not vacuous: they meet every kind of design."""
    seen = set()
    for name in CASES:
        system, ov = CASES[name](_rng(sorted(CASES).index(name)))
        res = evaluate_batch(system, ov, fused=True)
        seen |= set(res.reasons())
        seen |= {"inside"} if (res.capacity_margin > 0).any() else set()
    joined = " | ".join(sorted(seen))
    for what in ("inside", "outside the available", "flat", "cannot hover", "no feasible"):
        assert what in joined, (what, joined)


def test_ordinary_designs_are_all_computed_by_the_kernel():
    """Random distinct designs (and the benchmark's): none handed back to the staged path."""
    for system, ov in (CASES["five columns"](_rng(1)), CASES["rigid, six distinct"](_rng(2))):
        res = evaluate_batch(system, ov)
        assert res.extras == {"path": "fused", "staged_designs": 0}


def test_heavy_multirotors_are_handed_back_and_counted():
    system, ov = CASES["cannot hover"](_rng(3))
    res = evaluate_batch(system, ov)
    no_sample = np.isnan(res.tension.hi).any(axis=1)  # a second, denser search: staged
    assert 0 < no_sample.sum() <= res.extras["staged_designs"] < res.size


design = st.fixed_dictionaries(
    {
        "inclination": st.lists(st.floats(0.0, 180.0), min_size=3, max_size=3),
        "azimuth": st.lists(st.floats(-180.0, 180.0), min_size=3, max_size=3),
        "drum_radius": st.lists(st.floats(0.0, 0.1), min_size=3, max_size=3),
        "rot_z": st.lists(st.floats(-180.0, 180.0), min_size=3, max_size=3),
        "mass": st.lists(st.floats(0.3, 4.0), min_size=3, max_size=3),
        "payload": st.floats(0.0, 5.0),
    }
)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(design, min_size=1, max_size=4), st.sampled_from(["vacts", "acts"]))
def test_random_designs_bit_for_bit(designs, architecture):
    """Hypothesis: any few designs of the Table II system, VACTS or ACTS (inside, outside,
    flat, multirotors that cannot hover)."""
    ov = {"payload.mass": np.array([d["payload"] for d in designs])}
    for j in range(3):
        ov[f"cables[{j}].inclination"] = np.array([d["inclination"][j] for d in designs])
        ov[f"cables[{j}].azimuth"] = np.array([d["azimuth"][j] for d in designs])
        ov[f"quadrotors[{j}].mass"] = np.array([d["mass"][j] for d in designs])
        if architecture == "vacts":
            w = f"quadrotors[{j}].winches[0]"
            ov[f"{w}.drum_radius"] = np.array([d["drum_radius"][j] for d in designs])
            ov[f"{w}.rot_z"] = np.array([d["rot_z"][j] for d in designs])
    both(VACTS, ov, architecture=architecture)


def test_a_design_alone_is_its_batch_row_bit_for_bit():
    system, ov = CASES["rigid, six distinct"](_rng(4))
    batch = evaluate_batch(system, ov)
    for b in (0, 7, 123):
        one = evaluate_batch(system, {k: v[b : b + 1] for k, v in ov.items()})
        for k, col in batch.columns().items():
            assert _same(np.asarray(col)[b : b + 1], one.columns()[k]), (b, k)


def test_results_do_not_depend_on_the_number_of_threads():
    """Kernel-only threads (a batch of a few thousand designs, in ranges taken one after
    the other) and whole-slice threads (more than 2 · SLICE_MIN designs) give every design's
    numbers bit for bit."""
    for B in (2 * dispatch.MIN_DESIGNS_PER_THREAD + 33, 2 * pipeline.SLICE_MIN + 7):
        ov = _five(B, _rng(B))
        ref = evaluate_batch(VACTS, ov, threads=1)
        for threads in (2, 3):
            res = evaluate_batch(VACTS, ov, threads=threads)
            for k, col in ref.columns().items():
                assert _same(col, res.columns()[k]), (B, threads, k)
            assert _same(ref.W, res.W) and _same(ref.tension.heading, res.tension.heading)


def test_concurrent_callers_get_their_own_results():
    from concurrent.futures import ThreadPoolExecutor

    ovs = [_five(300, _rng(10 + k)) for k in range(4)]
    alone = [evaluate_batch(VACTS, ov, threads=1).capacity_margin for ov in ovs]
    with ThreadPoolExecutor(4) as ex:
        got = list(ex.map(lambda ov: evaluate_batch(VACTS, ov, threads=2).capacity_margin, ovs))
    for a, b in zip(alone, got, strict=True):
        assert _same(a, b)


def test_repeated_calls_reuse_what_no_override_touches_without_mixing_designs():
    """build_system keeps the untouched parts of a batch between calls: other values of the
    same overrides, other sizes and a fresh build give the same numbers."""
    from vacts_design.model import system as sysmod

    first = _five(64, _rng(20))
    second = _five(64, _rng(21))
    a1 = evaluate_batch(VACTS, first).columns()
    evaluate_batch(VACTS, second)
    evaluate_batch(VACTS, _five(17, _rng(22)))
    a2 = evaluate_batch(VACTS, first).columns()
    sysmod._TEMPLATES.clear()
    sysmod._NORMALIZED.clear()
    a3 = evaluate_batch(VACTS, first).columns()
    for k in a1:
        assert _same(a1[k], a2[k]) and _same(a1[k], a3[k]), k


def test_a_replaced_multirotor_is_packed_again():
    """dataclasses.replace copies a multirotor's cache: its packed columns must not follow."""
    import dataclasses

    from vacts_design.model.system import build_system

    ov = _five(50, _rng(30))
    sysb = build_system(VACTS, ov)
    evaluate_batch(sysb)  # packs the multirotors
    heavy = [dataclasses.replace(ms, mass=ms.mass * 1.3) for ms in sysb.multirotors]
    res = evaluate_batch(dataclasses.replace(sysb, multirotors=tuple(heavy)))
    ref = evaluate_batch(dataclasses.replace(sysb, multirotors=tuple(heavy)), fused=False)
    assert_identical(ref, res)
    assert not _same(res.tension.hi, evaluate_batch(sysb).tension.hi)


def test_pairs_take_the_staged_path_and_fused_true_says_why():
    res = evaluate_batch(PAIRS, {"cables[*].inclination": np.array([30.0, 40.0])})
    assert res.extras == {"path": "staged"}
    with pytest.raises(VactsError, match="one cable per multirotor and closed-form thrust"):
        evaluate_batch(PAIRS, {"cables[*].inclination": np.array([30.0])}, fused=True)


def test_vacts_threads_is_checked_and_a_forked_child_uses_one_thread(monkeypatch):
    monkeypatch.setenv("VACTS_THREADS", "two")
    with pytest.raises(VactsError, match=r"VACTS_THREADS='two': expected a positive integer"):
        dispatch.threads()
    monkeypatch.setenv("VACTS_THREADS", "3")
    assert dispatch.threads() == 3
    monkeypatch.delenv("VACTS_THREADS")
    assert dispatch.threads() == len(os.sched_getaffinity(0))
    r, w = os.pipe()
    pid = os.fork()
    if pid == 0:  # the child: report and leave at once
        os.write(w, str(dispatch.threads()).encode())
        os._exit(0)
    os.close(w)
    got = os.read(r, 16).decode()
    os.close(r)
    os.waitpid(pid, 0)
    assert got == "1"


def test_the_ahead_of_time_exports_release_the_gil():
    """The build's wrappers call PyEval_SaveThread (pycc's own do not: aot._release_the_gil),
    so the kernels run in parallel threads."""
    if dispatch._mode() == "jit" or dispatch.backend() != "aot":
        pytest.skip("no ahead-of-time build (VACTS_KERNELS=jit, or not built)")
    mod = dispatch._load()[1]
    assert b"PyEval_SaveThread" in open(mod.__file__, "rb").read()
    assert dispatch.fused_kernel.__module__ == dispatch.__name__


def test_the_v3_build_is_preferred_only_where_the_cpu_runs_it(monkeypatch):
    name = dispatch.module_name()
    monkeypatch.setattr(dispatch, "host_is_v3", lambda: True)
    assert dispatch._candidates() == [name + dispatch.V3_SUFFIX, name]
    monkeypatch.setattr(dispatch, "host_is_v3", lambda: False)
    assert dispatch._candidates() == [name]


def test_margin_tables_hold_the_laplace_plan_read_only():
    from vacts_design.model.margin import facet_subsets
    from vacts_design.model.wrench import _minor_plan

    for d, m in ((3, 3), (3, 8), (6, 6), (6, 8)):
        tab = fused_tables(d, m)
        assert not tab.flags.writeable
        _, _, first, levels, size = _minor_plan(d, m, d - 1)
        assert list(tab[:8]) == [d, m, len(facet_subsets(d, m)), max(m - d + 1, 0),
                                 len(list(__import__("itertools").combinations(range(m), d))),
                                 len(first), len(levels), size]  # fmt: skip


@pytest.mark.skipif(sys.platform != "linux", reason="fork")
def test_a_run_is_bit_identical_across_jobs_with_the_fused_kernel(tmp_path):
    """vacts run --jobs 1 and --jobs 2 (one thread per process) on a sweep the fused kernel
    computes: the same results file."""
    study = ROOT / "tests" / "data" / "studies" / "table2_small.yaml"
    outs = []
    for jobs in (1, 2):
        out = tmp_path / f"j{jobs}"
        subprocess.run(
            [sys.executable, "-m", "vacts_design.cli", "run", str(study), "--jobs", str(jobs),
             "--out", str(out), "-q", "--no-report"],
            check=True, cwd=ROOT, capture_output=True,
        )  # fmt: skip
        outs.append((out / "results.parquet").read_bytes())
    assert outs[0] == outs[1]


def test_the_body_columns_are_packed_once_per_thrust_model_and_values():
    """tension._body_pack keeps the body's columns on the (reused) ThrustModel, keyed by
    the bits of mass, gravity, tension_min and x_G: another value is another entry, and a
    cached pack holds the numbers of a fresh one."""
    import dataclasses

    from vacts_design.model import tension
    from vacts_design.model.system import build_system

    a = build_system(VACTS, _five(64, _rng(40)))
    b = build_system(VACTS, _five(64, _rng(41)))
    ms = b.multirotors[0]
    assert a.multirotors[0].thrust is ms.thrust and a.multirotors[0] is not ms
    assert tension._body_pack(a.multirotors[0], 64) is tension._body_pack(ms, 64)
    heavy = dataclasses.replace(ms, mass=np.broadcast_to(ms.mass[0] * 1.3, (64,)), _cache={})
    hb = tension._body_pack(heavy, 64)
    assert hb is not tension._body_pack(ms, 64) and hb is tension._body_pack(heavy, 64)
    object.__setattr__(ms.thrust, "_body_packs", {})  # fresh packs: the same numbers
    for got, fresh in zip(hb, tension._body_pack(heavy, 64), strict=True):
        assert _same(got, fresh)
    sysb = dataclasses.replace(b, multirotors=(heavy, *b.multirotors[1:]))
    assert_identical(evaluate_batch(sysb, fused=False), evaluate_batch(sysb))
