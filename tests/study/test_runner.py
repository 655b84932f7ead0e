"""Study runner and run directories: results table, parallel backends, kill/resume, locks."""

import hashlib
import json
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml

import vacts_design.model.pipeline as analysis
from tests.support import ROOT
from vacts_design.base.errors import ComputationError, RunError, StudyError
from vacts_design.study.runner import run_study
from vacts_design.study.spec import load_study
from vacts_design.study.storage import resolve_run_dir

DATA = ROOT / "tests" / "data" / "studies"
SMALL = DATA / "table2_small.yaml"
KILL = DATA / "kill_resume.yaml"
R = "quadrotors[*].winches[0].drum_radius"
I = "cables[*].inclination"
CLI = [sys.executable, "-m", "vacts_design.cli"]


def read(run_dir):
    return pd.read_parquet(Path(run_dir) / "results.parquet")


def sha(path):
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("small") / "run"
    return run_study(SMALL, out=out, jobs=1, report=False)


@pytest.fixture(scope="module")
def kill_ref(tmp_path_factory):
    out = tmp_path_factory.mktemp("kill") / "ref"
    return run_study(KILL, out=out, jobs=1, report=False)


# --------------------------------------------------------------------------------------
# the results table
# --------------------------------------------------------------------------------------
def test_results_table_layout_and_values(small_run):
    df = read(small_run)
    study = load_study(SMALL)
    assert len(df) == 12
    assert df["point"].dtype == np.int64
    assert df["point"].tolist() == [p for p in range(6) for _ in range(2)]
    assert df["architecture"].astype(str).tolist() == ["acts", "vacts"] * 6
    metric_cols = list(
        analysis.evaluate_batch(study.system, size=1, metrics=study.metrics).columns(study.metrics)
    )
    assert list(df.columns) == ["point", R, I, *metric_cols]
    assert metric_cols[:4] == ["architecture", "status", "reason", "feasible"]
    assert df[R].tolist() == [0.01] * 6 + [0.03] * 6
    assert df[I].tolist() == [40.0, 40.0, 50.0, 50.0, 60.0, 60.0] * 2
    for col in ("architecture", "status", "reason", "limit_hi[0]"):
        assert isinstance(df[col].dtype, pd.CategoricalDtype), col
    assert set(df["status"].astype(str)) <= {"ok", "infeasible", "error"}
    # every row equals a direct batched evaluation of the same grid
    ov = study.overrides(0, study.size)
    for arch in ("acts", "vacts"):
        direct = analysis.evaluate_batch(
            study.system, ov, size=6, architecture=arch, metrics=study.metrics
        ).columns(study.metrics)
        rows = df[df["architecture"] == arch].reset_index(drop=True)
        for name, values in direct.items():
            got = rows[name].astype(object if values.dtype == object else values.dtype)
            np.testing.assert_array_equal(got.to_numpy(), values, err_msg=name)


def test_results_file_says_the_unit_of_every_numeric_column(small_run):
    import pyarrow.parquet as pq

    schema = pq.read_schema(small_run / "results.parquet")
    units = {f.name: (f.metadata or {}).get(b"unit") for f in schema}
    assert units[R] == b"m" and units[I] == b"deg" and units["capacity_margin_N"] == b"N"
    assert units["tension_max_N[2]"] == b"N"
    assert units["point"] is None and units["status"] is None and units["feasible"] is None
    # the chunk files carry the same schema (a one-chunk study copies its chunk)
    chunk = next((small_run / "chunks").glob("chunk-*.parquet"))
    assert pq.read_schema(chunk).field(R).metadata == {b"unit": b"m"}


def test_designs_meshes_and_provenance(small_run):
    import trimesh

    df = read(small_run)
    for arch in ("acts", "vacts"):
        rows = df[df["architecture"] == arch]
        best_point = int(rows.loc[rows["capacity_margin_N"].idxmax(), "point"])
        d = json.loads((small_run / "designs" / f"best-{arch}.json").read_text())
        assert d["point"] == best_point and d["architecture"] == arch
        assert d["capacity_margin"] == pytest.approx(rows["capacity_margin_N"].max(), abs=1e-12)
        n = json.loads((small_run / "designs" / f"nominal-{arch}.json").read_text())
        assert n["point"] == 1 and n["sweep"] == {R: 0.01, I: 50.0}
        for doc in (d, n):
            assert np.asarray(doc["W"]).shape == (3, 3)
            assert len(doc["tension_lo"]) == len(doc["tension_hi"]) == 3
            assert doc["thrust_max"] == [4.5] * 3 and doc["n_propellers"] == [4] * 3
            assert np.asarray(doc["required"]).shape[1] == 3
        mesh = trimesh.load(small_run / "meshes" / f"best-{arch}.ply")
        assert mesh.is_watertight and mesh.volume > 0
        assert (small_run / "meshes" / f"best-{arch}.glb").stat().st_size > 0
    prov = json.loads((small_run / "provenance.json").read_text())
    for key in (
        "versions",
        "git",
        "platform",
        "python",
        "cpu_count",
        "command",
        "study",
        "start_time",
        "end_time",
        "wall_time_s",
        "points",
        "points_per_second",
        "jobs",
        "backend",
    ):
        assert key in prov, key
    for dist in ("vacts_design", "numpy", "scipy", "qpsolvers", "clarabel", "trimesh"):
        assert dist in prov["versions"]
    for dist in ("matplotlib", "joblib", "PyYAML", "pyarrow"):
        assert prov["versions"][dist]
    assert prov["study"]["sha256"] == sha(SMALL)
    assert prov["points"] == 6 and prov["rows"] == 12 and prov["points_per_second"] > 0
    assert (small_run / "study.yaml").exists() and (small_run / "system.yaml").exists()
    assert yaml.safe_load((small_run / "study.yaml").read_text())["system"] == str(
        (ROOT / "configs" / "vacts_table2.yaml").resolve()
    )
    assert not (small_run / "run.lock").exists()


def test_same_table_with_jobs_2_dask_and_reruns(small_run, tmp_path):
    distributed = pytest.importorskip("distributed")
    ref = read(small_run)
    two = run_study(SMALL, out=tmp_path / "j2", jobs=2, chunk_size=2, report=False)
    pd.testing.assert_frame_equal(ref, read(two))
    # same chunk size: bit-identical files whatever the backend and the number of jobs
    one = run_study(SMALL, out=tmp_path / "j1", jobs=1, chunk_size=2, report=False)
    assert sha(one / "results.parquet") == sha(two / "results.parquet")
    # forked workers and loky hand their tables over in temporary files: none is left
    loky = run_study(SMALL, out=tmp_path / "lk", jobs=2, chunk_size=2, backend="loky", report=False)
    assert sha(loky / "results.parquet") == sha(two / "results.parquet")
    for run in (two, loky):
        assert not [p.name for p in (run / "chunks").iterdir() if ".tmp-" in p.name]
    assert json.loads((two / "provenance.json").read_text())["backend"] == "processes"
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster:
        dk = run_study(
            SMALL,
            out=tmp_path / "dask",
            backend="dask",
            scheduler=cluster.scheduler_address,
            chunk_size=2,
            report=False,
        )
    pd.testing.assert_frame_equal(ref, read(dk))
    assert sha(dk / "results.parquet") == sha(two / "results.parquet")
    assert json.loads((dk / "provenance.json").read_text())["backend"] == "dask"
    # a rerun into the same directory (no --resume) recomputes and gives the same file
    again = run_study(SMALL, out=tmp_path / "j1", jobs=1, chunk_size=2, report=False)
    assert sha(again / "results.parquet") == sha(two / "results.parquet")


def test_a_one_chunk_study_reuses_its_chunk_file_as_results(small_run, tmp_path):
    prov = json.loads((small_run / "provenance.json").read_text())
    assert prov["chunks"] == 1
    chunk = small_run / "chunks" / "chunk-000000.parquet"
    assert sha(small_run / "results.parquet") == sha(chunk)
    # the same table as the streamed (multi-chunk) results; a resume copies the same bytes
    many = run_study(SMALL, out=tmp_path / "many", jobs=1, chunk_size=5, report=False)
    pd.testing.assert_frame_equal(read(small_run), read(many))
    out = tmp_path / "again"
    shutil.copytree(small_run, out)
    run_study(SMALL, out=out, resume=True, report=False)
    assert json.loads((out / "provenance.json").read_text())["chunks_reused"] == 1
    assert sha(out / "results.parquet") == sha(chunk)


def test_one_chunk_results_writer_refuses_a_second_or_missing_chunk(small_run, tmp_path):
    import pyarrow.parquet as pq

    from vacts_design.study.storage import ResultsWriter, read_chunk_manifest

    schema = pq.read_schema(small_run / "results.parquet")
    manifest = read_chunk_manifest(small_run / "chunks", 0, 1)
    w = ResultsWriter(small_run / "chunks", schema, tmp_path / "r.parquet", n_chunks=1)
    w.append(manifest)
    with pytest.raises(RunError, match="a second chunk for a study of one chunk"):
        w.append(manifest)
    assert w.commit() == manifest["rows"]
    empty = ResultsWriter(small_run / "chunks", schema, tmp_path / "e.parquet", n_chunks=1)
    with pytest.raises(RunError, match="the study's one chunk was never appended"):
        empty.commit()
    assert not (tmp_path / "e.parquet").exists()


def test_text_axes_are_grouped_and_reassembled(tmp_path):
    # chunks of 4 points mix both exit models: each chunk is evaluated as two batches
    exit_ = "quadrotors[*].winches[0].exit"
    study = load_study(DATA / "text_axes.yaml")
    run = run_study(DATA / "text_axes.yaml", out=tmp_path / "t", report=False)
    df = read(run)
    assert len(df) == 12 and df["point"].tolist() == [p for p in range(6) for _ in range(2)]
    assert df[exit_].astype(str).tolist()[::2] == ["drum", "guide"] * 3
    for arch in ("acts", "vacts"):
        rows = df[df["architecture"] == arch].reset_index(drop=True)
        for value in ("drum", "guide"):
            sel = rows[exit_] == value
            res = analysis.evaluate_batch(
                study.system,
                {I: rows.loc[sel, I].to_numpy(), exit_: np.array([value], object)},
                architecture=arch,
                metrics=study.metrics,
            )
            np.testing.assert_array_equal(
                rows.loc[sel, "capacity_margin_N"].to_numpy(), res.capacity_margin
            )
    vacts = df[df["architecture"] == "vacts"]
    drum = vacts.loc[vacts[exit_] == "drum", "capacity_margin_N"].to_numpy()
    guide = vacts.loc[vacts[exit_] == "guide", "capacity_margin_N"].to_numpy()
    assert not np.array_equal(drum, guide)  # the exit model matters (for vacts)


def test_failed_evaluations_are_rows_with_status_error(tmp_path, monkeypatch):
    real = analysis.evaluate_batch

    def flaky(system, overrides=None, *, size=None, architecture=None, **kw):
        if architecture == "acts" and size and size > 1:
            raise ComputationError("solver exploded\non two lines")
        return real(system, overrides, size=size, architecture=architecture, **kw)

    monkeypatch.setattr(analysis, "evaluate_batch", flaky)
    run = run_study(SMALL, out=tmp_path / "e", jobs=1, report=False)
    df = read(run)
    assert len(df) == 12
    acts = df[df["architecture"] == "acts"]
    assert (acts["status"] == "error").all()
    assert (acts["reason"] == "error: solver exploded on two lines").all()
    assert acts["capacity_margin_N"].isna().all() and not acts["feasible"].any()
    assert (df[df["architecture"] == "vacts"]["status"] != "error").all()
    prov = json.loads((run / "provenance.json").read_text())
    assert prov["status_counts"]["acts"]["error"] == 6


def test_bad_swept_value_is_reported_before_any_computation(tmp_path):
    doc = yaml.safe_load(SMALL.read_text())
    doc["system"] = str(ROOT / "configs" / "vacts_table2.yaml")
    doc["sweep"][R] = {"linspace": [-0.01, 0.03, 5]}
    p = tmp_path / "neg.yaml"
    p.write_text(yaml.safe_dump(doc))
    with pytest.raises(StudyError, match=r"sweep\['quadrotors\[\*\]\.winches\[0\]\.drum_radius'\]"):
        run_study(p, out=tmp_path / "neg", report=False)
    assert not (tmp_path / "neg").exists()


def test_dask_backend_without_distributed_is_a_clear_error(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)
    with pytest.raises(RunError, match="needs the 'distributed' package"):
        run_study(SMALL, out=tmp_path / "d", backend="dask", report=False)
    assert not (tmp_path / "d").exists()


def test_report_skipped_when_module_missing(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "vacts_design.report.html", None)
    run = run_study(SMALL, out=tmp_path / "r", report=True, progress=True)
    assert (run / "results.parquet").exists() and not (run / "report.html").exists()
    assert "pt" in capsys.readouterr().err  # the tqdm bar went to stderr


# --------------------------------------------------------------------------------------
# robustness: kill/resume, corrupted chunks, locks, unsafe output paths
# --------------------------------------------------------------------------------------
def _manifests(out):
    return sorted((Path(out) / "chunks").glob("chunk-*.json"))


def _wait_for(predicate, proc, timeout=60.0):
    t0 = time.monotonic()
    while not predicate():
        if proc.poll() is not None or time.monotonic() - t0 > timeout:
            return False
        time.sleep(0.002)
    return True


def test_killed_run_resumes_to_identical_results(kill_ref, tmp_path):
    n_chunks = json.loads((kill_ref / "provenance.json").read_text())["chunks"]
    assert n_chunks >= 20
    out = tmp_path / "killed"
    seen = 0
    for attempt in range(2):
        args = [*CLI, "run", str(KILL), "--out", str(out), "-q", "--no-report"]
        proc = subprocess.Popen(
            args + (["--resume"] if attempt else []),
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
        )
        target = seen + (1 if attempt == 0 else 3)
        assert _wait_for(lambda t=target: len(_manifests(out)) >= t, proc), proc.stderr.read()
        if attempt == 0:  # a concurrent second run into the same directory is refused
            with pytest.raises(RunError, match="another run is writing"):
                run_study(KILL, out=out, report=False)
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        proc.stderr.close()
        seen = len(_manifests(out))
        assert seen < n_chunks, "the run finished before it could be killed"
        assert (out / "run.lock").exists()  # left behind by the killed run
        assert not (out / "results.parquet").exists()
    with pytest.raises(RunError, match="--resume"):  # stale lock: only --resume takes it over
        run_study(KILL, out=out, report=False)
    resumed = run_study(KILL, out=out, resume=True, report=False)
    pd.testing.assert_frame_equal(read(kill_ref), read(resumed))
    assert sha(kill_ref / "results.parquet") == sha(resumed / "results.parquet")
    prov = json.loads((resumed / "provenance.json").read_text())
    assert prov["chunks_reused"] >= seen - 1, prov["chunks_rejected"]
    assert prov["chunks_computed"] < n_chunks
    assert prov["lock_taken_over"]["pid"] == proc.pid
    assert not (out / "run.lock").exists()


def test_truncated_or_corrupted_chunks_are_recomputed(kill_ref, tmp_path):
    out = tmp_path / "copy"
    shutil.copytree(kill_ref, out)
    chunks = out / "chunks"
    a = chunks / "chunk-000003.parquet"
    a.write_bytes(a.read_bytes()[: a.stat().st_size // 2])  # truncated
    b = chunks / "chunk-000005.parquet"
    data = bytearray(b.read_bytes())
    data[len(data) // 2] ^= 0xFF  # same size, one byte flipped
    b.write_bytes(bytes(data))
    (chunks / "chunk-000007.json").unlink()  # data without its manifest
    run_study(KILL, out=out, resume=True, report=False)
    prov = json.loads((out / "provenance.json").read_text())
    assert prov["chunks_computed"] == 3 and prov["chunks_reused"] == prov["chunks"] - 3
    for k in (3, 5, 7):
        name = f"chunk-{k:06d}.parquet"
        assert sha(chunks / name) == sha(kill_ref / "chunks" / name)
    assert sha(out / "results.parquet") == sha(kill_ref / "results.parquet")


def test_power_cut_chunk_whose_bytes_never_reached_the_disk_is_recomputed(kill_ref, tmp_path):
    # chunks are not fsync-ed: after a power cut a chunk may be all zeros (or empty) while
    # its manifest survived; resume must see that from the sha256 and recompute it
    out = tmp_path / "copy"
    shutil.copytree(kill_ref, out)
    chunks = out / "chunks"
    a = chunks / "chunk-000002.parquet"
    a.write_bytes(bytes(a.stat().st_size))
    (chunks / "chunk-000004.parquet").write_bytes(b"")
    run_study(KILL, out=out, resume=True, report=False)
    prov = json.loads((out / "provenance.json").read_text())
    assert prov["chunks_computed"] == 2
    assert sorted(prov["chunks_rejected"]) == ["2", "4"]
    assert "sha256" in prov["chunks_rejected"]["2"]
    assert "bytes" in prov["chunks_rejected"]["4"]
    assert sha(out / "results.parquet") == sha(kill_ref / "results.parquet")


def test_run_files_are_fsynced_and_chunks_are_not(tmp_path, monkeypatch):
    synced = []
    real = os.fsync

    def fsync(fd):
        synced.append(os.readlink(f"/proc/self/fd/{fd}"))
        real(fd)

    monkeypatch.setattr(os, "fsync", fsync)
    out = tmp_path / "run"
    run_study(SMALL, out=out, jobs=1, report=False)
    names = {Path(p).name for p in synced}
    for what in ("results.parquet", "provenance.json", "study.yaml", "system.yaml"):
        assert f".{what}.tmp-{os.getpid()}" in names, what
    assert str(out.resolve()) in synced  # the run directory, after the moves
    assert not [p for p in synced if "chunk-" in p or p.endswith("chunks")]
    assert sorted(p.name for p in (out / "chunks").iterdir())[:2] == [
        "chunk-000000.json",
        "chunk-000000.parquet",
    ]


def test_parquet_statistics_only_for_point_and_numeric_axes(small_run):
    import pyarrow.parquet as pq

    md = pq.ParquetFile(small_run / "results.parquet").metadata
    rg = md.row_group(0)
    has = {rg.column(i).path_in_schema: rg.column(i).is_stats_set for i in range(rg.num_columns)}
    assert has["point"] and has[R] and has[I]
    assert not has["status"] and not has["architecture"]
    assert not any(v for k, v in has.items() if k.startswith(("limit", "capacity_margin")))
    enc = {rg.column(i).path_in_schema: rg.column(i).encodings for i in range(rg.num_columns)}
    assert "DELTA_BINARY_PACKED" in enc["point"] and "RLE_DICTIONARY" not in enc["point"]
    assert "RLE_DICTIONARY" in enc[R] and "DELTA_BINARY_PACKED" not in enc[R]
    points = pq.read_table(small_run / "results.parquet", columns=["point"]).column(0)
    assert points.type == "int64" and points.to_pylist() == sorted(points.to_pylist())


def test_runs_allocate_arrow_memory_with_malloc_and_restore_the_pool(tmp_path, monkeypatch):
    import pyarrow as pa

    import vacts_design.study.runner as runner
    from vacts_design.study.storage import arrow_system_allocator

    before = pa.default_memory_pool().backend_name
    seen = []
    real = runner.chunk_table

    def recording(plan, k):
        seen.append(pa.default_memory_pool().backend_name)
        return real(plan, k)

    monkeypatch.setattr(runner, "chunk_table", recording)
    run_study(SMALL, out=tmp_path / "run", jobs=1, report=False)
    assert seen and set(seen) == {"system"}
    assert pa.default_memory_pool().backend_name == before
    with pytest.raises(RuntimeError, match="inside"), arrow_system_allocator():
        assert pa.default_memory_pool().backend_name == "system"
        raise RuntimeError("inside")
    assert pa.default_memory_pool().backend_name == before


def test_lock_refusal_via_cli_and_stale_lock_takeover(tmp_path):
    out = tmp_path / "locked"
    out.mkdir()
    lock = {"pid": os.getpid(), "hostname": socket.gethostname()}
    (out / "run.lock").write_text(json.dumps(lock))
    r = subprocess.run(
        [*CLI, "run", str(SMALL), "--out", str(out), "-q", "--no-report"],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 1
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and str(out) in lines[0] and "another run" in lines[0]
    assert json.loads((out / "run.lock").read_text()) == lock  # untouched
    dead = subprocess.run(
        [sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True
    )
    (out / "run.lock").write_text(
        json.dumps({"pid": int(dead.stdout), "hostname": lock["hostname"]})
    )
    with pytest.raises(RunError, match="stale lock"):
        run_study(SMALL, out=out, report=False)
    run_study(SMALL, out=out, resume=True, report=False)
    assert (out / "results.parquet").exists() and not (out / "run.lock").exists()


def test_unsafe_names_and_output_directories(tmp_path):
    doc = yaml.safe_load(SMALL.read_text())
    doc["system"] = str(ROOT / "configs" / "vacts_table2.yaml")
    doc["name"] = "../../etc"
    p = tmp_path / "evil.yaml"
    p.write_text(yaml.safe_dump(doc))
    work = tmp_path / "cwd"
    work.mkdir()
    r = subprocess.run([*CLI, "run", str(p), "-q"], capture_output=True, text=True, cwd=work)
    assert r.returncode == 2 and "name: expected a slug" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    assert list(work.iterdir()) == []
    with pytest.raises(RunError, match="not a safe slug"):
        resolve_run_dir(None, "../../etc")
    # a non-empty directory that is not a run directory is never written into
    home = tmp_path / "home"
    home.mkdir()
    (home / "notes.txt").write_text("mine")
    with pytest.raises(RunError, match="not a vacts run directory"):
        run_study(SMALL, out=home, report=False)
    assert sorted(x.name for x in home.iterdir()) == ["notes.txt"]
    # sub-directories of a run directory that point elsewhere are refused
    run = tmp_path / "run"
    (run).mkdir()
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (run / "study.yaml").write_text("old")
    (run / "chunks").symlink_to(elsewhere)
    with pytest.raises(RunError, match="symbolic link"):
        run_study(SMALL, out=run, report=False)
    assert list(elsewhere.iterdir()) == []


def test_provenance_records_the_command_as_it_was_typed(tmp_path):
    """Under ``python -m vacts_design.cli`` sys.argv[0] is the path of cli.py: provenance
    said ``.../vacts_design/cli.py run ...``, a command nobody typed."""
    study = tmp_path / "s.yaml"
    study.write_text(
        yaml.safe_dump(
            {
                "name": "cmd",
                "system": str(ROOT / "configs" / "vacts_table2.yaml"),
                "sweep": {"cables[*].inclination": [40, 50]},
            }
        )
    )
    out = tmp_path / "run"
    argv = [sys.executable, "-m", "vacts_design.cli", "run", str(study), "--out", str(out), "-q"]
    subprocess.run([*argv, "--no-report"], check=True, cwd=ROOT, capture_output=True)
    command = json.loads((out / "provenance.json").read_text())["command"]
    assert command[1:] == [*argv[1:], "--no-report"]


def test_a_run_directory_is_replaced_only_by_a_run_of_the_same_study(small_run, tmp_path):
    """--out pointing at another study's run (or --resume of another study there) was
    overwritten, losing it; every command refuses it now, before computing anything."""
    from vacts_design.cli import main

    out = tmp_path / "run"
    shutil.copytree(small_run, out)
    before = sha(out / "results.parquet")
    other = yaml.safe_load(SMALL.read_text())
    other["system"] = str(ROOT / "configs" / "vacts_table2.yaml")
    other["name"] = "another"
    p = tmp_path / "another.yaml"
    p.write_text(yaml.safe_dump(other))
    name = load_study(SMALL).name
    msg = f"{out}: holds the run of study {name!r}, not of 'another' (refusing to replace it"
    with pytest.raises(RunError, match=re.escape(msg)):
        run_study(p, out=out, report=False)
    with pytest.raises(RunError, match=re.escape(msg)):
        run_study(p, out=out, report=False, resume=True)
    opt = tmp_path / "opt.yaml"
    opt.write_text(yaml.safe_dump({
        "name": "opt", "system": str(ROOT / "configs" / "vacts_table2.yaml"),
        "optimize": {"variables": {I: {"bounds": [10, 80]}},
                     "objectives": [{"metric": "capacity_margin"}], "budget": 20},
    }))  # fmt: skip
    maneuver = ROOT / "tests" / "data" / "maneuvers" / "short.yaml"
    for argv in (["simulate", str(maneuver)], ["optimize", str(opt)]):
        assert main([*argv, "--out", str(out), "-q"]) == 1, argv
    assert sha(out / "results.parquet") == before
    run_study(SMALL, out=out, report=False)  # the same study: a rerun replaces it
