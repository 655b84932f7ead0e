"""Compiled kernels: the ahead-of-time module equals the numba JIT bit for bit, is what a run
uses (without importing numba), is never loaded for other sources, and fails soft."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tests.support import ROOT
from vacts_design.base.errors import VactsError
from vacts_design.kernels import aot as _aot
from vacts_design.kernels import box_ls as _box_ls
from vacts_design.kernels import dispatch as compiled
from vacts_design.kernels import tension_search as _kernels
from vacts_design.kernels.packing import RESULT

SMALL = ROOT / "tests" / "data" / "studies" / "table2_small.yaml"


def _aot_module():
    if compiled._mode() == "jit":
        pytest.skip("VACTS_KERNELS=jit")
    backend, mod = compiled._load()
    assert backend == "aot", (
        "no ahead-of-time kernels for these sources: `make` builds them "
        "(python -m vacts_design.kernels.aot)"
    )
    return mod


@pytest.fixture
def fresh_loader(monkeypatch):
    """Clear the loader's caches before and after (the digest and the loaded module)."""
    compiled.module_name.cache_clear()
    compiled._load.cache_clear()
    yield monkeypatch
    monkeypatch.undo()
    compiled.module_name.cache_clear()
    compiled._load.cache_clear()


def test_installed_kernels_are_ahead_of_time_and_a_run_never_imports_numba(tmp_path):
    _aot_module()
    code = (
        "import sys\n"
        "from vacts_design.study.runner import run_study\n"
        f"run_study({str(SMALL)!r}, out={str(tmp_path / 'run')!r}, jobs=1, report=False)\n"
        "print('numba' in sys.modules)\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT
    ).stdout.split()
    assert out[-1] == "False"  # numba never imported
    prov = json.loads((tmp_path / "run" / "provenance.json").read_text())
    assert prov["kernels"] == {"backend": "aot", "module": compiled.module_name()}


def _tension_problem(seed, B=400):
    """Packed rows of three multirotors (two twins) from random single-cable statics."""
    from tests.model.test_tension import make
    from vacts_design.model.geometry import cable_direction
    from vacts_design.model.tension import _pack_one

    rng = np.random.default_rng(seed)
    theta = rng.uniform(0.05, 1.5, B)
    r = rng.uniform(0.0, 0.06, B)
    off = rng.uniform(-0.03, 0.03, (B, 3))
    packs = []
    for j in range(3):
        ms = make(B=B, r=r if j < 2 else r + 0.01, offset=off, rot=0.4)
        u = cable_direction(np.zeros(B), theta)
        packs.append(_pack_one(ms, u, 1.0, 0.0))
    consts = np.stack([p[0] for p in packs])
    cols = np.concatenate([p[1] for p in packs]).astype(np.int64)
    offsets = np.cumsum([0] + [len(p[1]) for p in packs]).astype(np.int64)
    varying = np.concatenate([p[2] for p in packs], axis=0)
    varying[:, :7] = np.nan  # rows that cannot be computed
    return consts, cols, offsets, varying, B


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_aot_tension_kernel_equals_the_jit_bit_for_bit(seed):
    mod = _aot_module()
    consts, cols, offsets, varying, B = _tension_problem(seed)
    a = np.empty((3, len(RESULT), B))
    j = np.empty_like(a)
    mod.tension_intervals_kernel(consts, cols, offsets, varying, 9, 1e-12, a)
    _kernels.tension_intervals_kernel(consts, cols, offsets, varying, 9, 1e-12, j)
    assert np.isfinite(a).sum() > a.size // 2
    assert np.array_equal(a, j, equal_nan=True)


@pytest.mark.parametrize("dm", [(3, 3), (3, 4), (6, 6), (6, 8)])
def test_aot_box_least_squares_equal_the_jit_bit_for_bit(dm):
    mod = _aot_module()
    d, m = dm
    rng = np.random.default_rng(d * 10 + m)
    B = 300
    W = rng.normal(size=(B, d, m))
    lo = rng.uniform(0.0, 1.0, (B, m))
    hi = lo + rng.uniform(0.0, 2.0, (B, m))
    hi[::7, 0] = lo[::7, 0]  # pinned cables
    P = np.einsum("bij,bj->bi", W, rng.uniform(lo, hi)) + 5 * rng.normal(size=(B, d))
    W[3] = 0.0  # a degenerate design
    outs = []
    for f in (mod.box_ls_active_set, _box_ls.box_ls_active_set):
        t, U, L = np.empty((B, m)), np.empty(B), np.empty(B)
        f(W, lo, hi, P, t, U, L)
        outs.append((t, U, L))
    for x, y in zip(*outs, strict=True):
        assert np.array_equal(x, y, equal_nan=True)
    if m <= 4:
        ta, tj = np.empty((B, m)), np.empty((B, m))
        mod.box_ls_enumerate(W, lo, hi, P, ta)
        _box_ls.box_ls_enumerate(W, lo, hi, P, tj)
        assert np.array_equal(ta, tj, equal_nan=True)


def test_the_whole_pipeline_gives_the_same_columns_on_the_jit(fresh_loader):
    from vacts_design.config.loading import load_system
    from vacts_design.model.pipeline import evaluate_batch

    _aot_module()
    system = load_system(ROOT / "configs" / "vacts_table2.yaml")
    rng = np.random.default_rng(9)
    ov = {
        "cables[*].inclination": rng.uniform(10, 80, 200),
        "quadrotors[*].winches[0].drum_radius": rng.uniform(0.0, 0.06, 200),
    }
    aot = evaluate_batch(system, ov).columns()
    compiled._load.cache_clear()
    fresh_loader.setenv("VACTS_KERNELS", "jit")
    jit = evaluate_batch(system, ov).columns()
    assert compiled.loaded_backend() == "jit"
    assert aot.keys() == jit.keys()
    for k in aot:
        a, j = np.asarray(aot[k]), np.asarray(jit[k])
        if a.dtype.kind == "f":
            assert np.array_equal(a, j, equal_nan=True), k
        else:
            assert a.astype(str).tolist() == j.astype(str).tolist(), k


def test_wrappers_convert_inputs_and_refuse_unusable_outputs():
    rng = np.random.default_rng(5)
    B, d, m = 50, 3, 3
    W = np.asfortranarray(rng.normal(size=(B, d, m)))  # not C-contiguous
    lo = np.zeros((B, m))
    hi = np.ones((B, m))
    P = rng.normal(size=(B, d)).astype(np.float32)  # another dtype
    t, U, L = np.empty((B, m)), np.empty(B), np.empty(B)
    compiled.box_ls_active_set(W, lo, hi, P, t, U, L)
    t2, U2, L2 = np.empty((B, m)), np.empty(B), np.empty(B)
    _box_ls.box_ls_active_set(np.ascontiguousarray(W), lo, hi, P.astype(float), t2, U2, L2)
    assert np.array_equal(t, t2) and np.array_equal(U, U2, equal_nan=True)
    with pytest.raises(ValueError, match="writeable C-contiguous float64 2-d array"):
        compiled.box_ls_active_set(W, lo, hi, P, np.empty((m, B)).T, U, L)
    with pytest.raises(ValueError, match="must have 3 dimensions, got shape \\(50, 3\\)"):
        compiled.box_ls_active_set(lo, lo, hi, P, t, U, L)


def test_other_sources_never_load_the_module_and_jit_is_the_fallback(fresh_loader):
    real = compiled._digest_inputs
    fresh_loader.setattr(compiled, "_digest_inputs", lambda: [*real(), b"an edited kernel"])
    assert compiled.module_name() != _module_name_of_installed()
    assert compiled.backend() == "jit"
    compiled._load.cache_clear()
    fresh_loader.setenv("VACTS_KERNELS", "aot")
    with pytest.raises(
        VactsError, match=r"VACTS_KERNELS=aot, but .*python -m vacts_design\.kernels\.aot"
    ):
        compiled.backend()


def _module_name_of_installed():
    names = [p.name.split(".")[0] for p in Path(compiled.__file__).parent.glob("_aot_*")]
    return names[0] if names else None


def test_forced_jit_and_bad_mode(fresh_loader):
    fresh_loader.setenv("VACTS_KERNELS", "JIT")
    assert compiled.backend() == "jit"
    assert compiled.loaded_backend() == "jit"
    compiled._load.cache_clear()
    assert compiled.loaded_backend() is None
    fresh_loader.setenv("VACTS_KERNELS", "fast")
    with pytest.raises(VactsError, match="VACTS_KERNELS='fast': expected one of auto, aot, jit"):
        compiled.backend()


def test_build_into_a_directory_replaces_older_builds_and_keeps_a_current_one(
    tmp_path, monkeypatch
):
    """The build's handling of its directory, on a module of one export (~10 s to compile;
    the whole module takes ~90 s, and ``make`` builds it before the tests run:
    ``test_installed_kernels_are_ahead_of_time...`` checks that one)."""
    monkeypatch.setattr(
        _aot,
        "SIGNATURES",
        {"tension_intervals_kernel": _aot.SIGNATURES["tension_intervals_kernel"]},
    )
    stale = tmp_path / "_aot_0123456789abcdef.cpython-311-x86_64-linux-gnu.so"
    stale.write_bytes(b"an old build")
    path = _aot.build(tmp_path)
    name = compiled.module_name() + (compiled.V3_SUFFIX if compiled.host_is_v3() else "")
    assert path.parent == tmp_path and path.name.startswith(name + ".")
    assert not stale.exists()
    assert not list(tmp_path.glob(".aot-build-*"))
    mtime = path.stat().st_mtime_ns
    assert _aot.build(tmp_path) == path and path.stat().st_mtime_ns == mtime
    # the module built there imports and computes (a separate copy of the installed one)
    import importlib.util

    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    consts, cols, offsets, varying, B = _tension_problem(7, B=50)
    a, j = np.empty((3, len(RESULT), B)), np.empty((3, len(RESULT), B))
    mod.tension_intervals_kernel(consts, cols, offsets, varying, 9, 1e-12, a)
    _kernels.tension_intervals_kernel(consts, cols, offsets, varying, 9, 1e-12, j)
    assert np.array_equal(a, j, equal_nan=True)


def test_a_failed_build_is_one_warning_and_the_jit_remains(monkeypatch, capsys):
    def broken(*a, **k):
        raise OSError("gcc: command not found\nmore")

    monkeypatch.setattr(_aot, "build", broken)
    assert _aot.main([]) == 0
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert "ahead-of-time build of the kernels failed (OSError: gcc: command not found)" in err
    assert "compiled just in time instead" in err
    assert _aot.main(["--strict"]) == 1


def test_run_ranges_runs_every_range_once_with_the_caller_as_one_thread():
    import threading

    seen: list[tuple[int, int, int]] = []
    lock = threading.Lock()

    def fn(b0, b1):
        with lock:
            seen.append((b0, b1, threading.get_ident()))

    ranges = compiled._slices(1000, 9)
    compiled.run_ranges(fn, ranges, 2)
    assert sorted((a, b) for a, b, _ in seen) == ranges
    compiled.run_ranges(fn, [(0, 5)], 4)  # one range: the caller alone, no pool thread woken
    assert seen[-1] == (0, 5, threading.get_ident())
    seen.clear()
    compiled.run_ranges(fn, ranges, 1)
    assert {t for *_, t in seen} == {threading.get_ident()}


def test_run_ranges_raises_the_first_error_after_every_range_has_run():
    done: list[int] = []

    def fn(b0, b1):
        done.append(b0)
        if b0 == 0:
            raise ValueError("range 0 failed")

    with pytest.raises(ValueError, match=r"^range 0 failed$"):
        compiled.run_ranges(fn, compiled._slices(100, 10), 2)
    assert sorted(done) == list(range(0, 100, 10))
