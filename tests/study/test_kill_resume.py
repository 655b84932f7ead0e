"""Killed and damaged runs lose nothing: SIGKILL at random moments, corrupted chunk files,
bit-identical results across --jobs and reruns (issue 5 item 3).

``tests/test_runner.py`` kills one run twice at chunk boundaries and damages three chunks in
three fixed ways; here a sweep of 24 chunks (``tests/data/fuzz/kill_sweep.yaml``, 4800 points
x [acts, vacts], ``--chunk-size 200``) is killed four times at seeded random moments (during
start-up, mid-chunk, with one and with two workers), its directory checked after every kill,
and finished with ``--resume``; chunk files and manifests are damaged in a dozen seeded ways
at once; and the results are compared byte for byte across ``--jobs 1``/``--jobs 2``,
reruns and chunk sizes.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import json
import os
import random
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from tests.support import ROOT
from vacts_design.cli import main

STUDY = ROOT / "tests" / "data" / "fuzz" / "kill_sweep.yaml"
CHUNK_SIZE = 200
N_CHUNKS = 24
CLI = [sys.executable, "-m", "vacts_design.cli"]

pytestmark = pytest.mark.timeout(240)


def sha(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def read(run_dir: Path) -> pd.DataFrame:
    return pd.read_parquet(Path(run_dir) / "results.parquet")


def provenance(run_dir: Path) -> dict:
    return json.loads((Path(run_dir) / "provenance.json").read_text())


def run_args(out: Path, *extra: str) -> list[str]:
    return [
        *CLI,
        "run",
        str(STUDY),
        "--out",
        str(out),
        "-q",
        "--no-report",
        "--chunk-size",
        str(CHUNK_SIZE),
        *extra,
    ]


def run_cli(out: Path, *extra: str) -> subprocess.CompletedProcess:
    r = subprocess.run(run_args(out, *extra), capture_output=True, text=True, timeout=180)
    assert r.returncode == 0, r.stderr
    assert "Traceback" not in r.stderr, r.stderr
    return r


def run_inprocess(out: Path, *extra: str) -> int:
    err = io.StringIO()
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(err):
        code = main(["run", str(STUDY), "--out", str(out), "-q", "--no-report", *extra])
    assert code == 0, err.getvalue()
    return code


def chunk_files(run_dir: Path) -> dict[str, str]:
    """name -> sha256 of every chunk file (data and manifest)."""
    return {p.name: sha(p) for p in sorted((Path(run_dir) / "chunks").glob("chunk-*"))}


def data_files(run_dir: Path) -> dict[str, str]:
    return {k: v for k, v in chunk_files(run_dir).items() if k.endswith(".parquet")}


def best_points(run_dir: Path) -> dict[str, int]:
    return {
        arch: json.loads((Path(run_dir) / "designs" / f"best-{arch}.json").read_text())["point"]
        for arch in ("acts", "vacts")
    }


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> Path:
    """An uninterrupted run (one worker)."""
    out = tmp_path_factory.mktemp("reference") / "run"
    run_cli(out)
    prov = provenance(out)
    assert prov["chunks"] == N_CHUNKS and prov["chunk_size"] == CHUNK_SIZE
    assert prov["chunks_computed"] == N_CHUNKS and prov["rows"] == 2 * 4800
    df = read(out)
    assert len(df) == 9600 and df["point"].is_monotonic_increasing
    # the best designs are the argmax of the table
    for arch, point in best_points(out).items():
        rows = df[df["architecture"] == arch]
        assert point == int(rows.loc[rows["capacity_margin_N"].idxmax(), "point"])
    return out


def assert_same_run(run_dir: Path, ref: Path) -> None:
    pd.testing.assert_frame_equal(read(ref), read(run_dir), check_exact=True)
    assert sha(run_dir / "results.parquet") == sha(ref / "results.parquet")
    assert data_files(run_dir) == data_files(ref)
    assert best_points(run_dir) == best_points(ref)
    prov, prov_ref = provenance(run_dir), provenance(ref)
    assert prov["status_counts"] == prov_ref["status_counts"]
    assert prov["fingerprint"] == prov_ref["fingerprint"]
    assert not (run_dir / "run.lock").exists()
    assert not [p for p in run_dir.rglob("*") if ".tmp-" in p.name or ".stale-" in p.name]


# --------------------------------------------------------------------------------------
# SIGKILL at random moments
# --------------------------------------------------------------------------------------
def _manifests(out: Path) -> list[Path]:
    return sorted((out / "chunks").glob("chunk-*.json")) if (out / "chunks").is_dir() else []


def _group(pgid: int) -> list[int]:
    """Live processes of process group ``pgid`` (the killed run's orphaned workers)."""
    pids = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            fields = (d / "stat").read_text().rsplit(")", 1)[1].split()
        except (OSError, IndexError):
            continue
        if int(fields[2]) == pgid and fields[0] not in ("Z", "X"):
            pids.append(int(d.name))
    return pids


def _kill_pids(pids: list[int]) -> None:
    for pid in pids:
        with contextlib.suppress(ProcessLookupError):
            os.kill(pid, signal.SIGKILL)


def check_killed_directory(out: Path) -> int:
    """After a SIGKILL: no results table; every chunk that has a manifest is complete (its
    data file has the manifest's size and sha256: atomic writes).  Returns their number."""
    assert not (out / "results.parquet").exists()
    complete = 0
    for m in _manifests(out):
        manifest = json.loads(m.read_text())
        data = out / "chunks" / manifest["file"]
        assert data.stat().st_size == manifest["bytes"], m.name
        assert sha(data) == manifest["sha256"], m.name
        complete += 1
    return complete


def test_sigkill_at_random_moments_then_resume(reference, tmp_path):
    rng = random.Random(20240605)
    out = tmp_path / "killed"
    # (resume?, jobs, how the kill moment is chosen)
    plan = [
        (False, 1, ("after", 0.2)),  # during start-up
        (True, 1, ("chunks", rng.randint(1, 3))),  # the first chunks of a resumed run
        (True, 2, ("chunks", rng.randint(2, 5))),  # two workers, mid-chunk
        (True, 1, ("chunks", rng.randint(2, 5))),
    ]
    orphans: list[int] = []
    mid_run_kills = 0
    complete = 0
    try:
        for resume, jobs, (how, amount) in plan:
            extra = ["--jobs", str(jobs)] + (["--resume"] if resume else [])
            proc = subprocess.Popen(
                run_args(out, *extra),
                stdout=subprocess.DEVNULL,
                stderr=subprocess.PIPE,
                start_new_session=True,  # its workers share its process group
            )
            if how == "after":
                time.sleep(amount)
            else:
                target = complete + amount
                t0 = time.monotonic()
                while len(_manifests(out)) < target and proc.poll() is None:
                    assert time.monotonic() - t0 < 120, "no progress"
                    time.sleep(0.002)
                time.sleep(rng.uniform(0.0, 0.06))  # land inside the next chunk
            assert proc.poll() is None, f"the run ended before the kill: {proc.stderr.read()}"
            proc.send_signal(signal.SIGKILL)  # the run only, as `kill -9 PID` would
            proc.wait()
            proc.stderr.close()
            orphans += _group(proc.pid)
            time.sleep(rng.uniform(0.0, 0.2))  # orphaned workers may still finish a chunk
            _kill_pids(orphans)
            complete = check_killed_directory(out)
            assert complete < N_CHUNKS
            if complete and (out / "run.lock").exists():
                mid_run_kills += 1
        assert mid_run_kills >= 2, "the kills did not interrupt the chunk computation"
        r = run_cli(out, "--resume", "--jobs", "2")
        assert "results:" in r.stdout
    finally:
        _kill_pids(orphans)
    assert_same_run(out, reference)
    prov = provenance(out)
    assert prov["resumed"] and prov["lock_taken_over"] is not None
    assert prov["chunks_reused"] == complete  # every complete chunk is kept
    assert prov["chunks_reused"] + prov["chunks_computed"] == N_CHUNKS


# --------------------------------------------------------------------------------------
# damaged chunk files
# --------------------------------------------------------------------------------------
def _flip(path: Path, rng: random.Random, positions: list[int]) -> None:
    data = bytearray(path.read_bytes())
    for i in positions:
        data[i % len(data)] ^= rng.randint(1, 255)
    path.write_bytes(bytes(data))


def damage(run_dir: Path, rng: random.Random) -> set[int]:
    """Damage a dozen distinct chunks in different ways; returns their indices."""
    chunks = run_dir / "chunks"
    picks = rng.sample(range(N_CHUNKS), 13)

    def data(k: int) -> Path:
        return chunks / f"chunk-{k:06d}.parquet"

    def manifest(k: int) -> Path:
        return chunks / f"chunk-{k:06d}.json"

    a, b, c, d, e, f, g, h, i, j, k, m, n = picks
    size = data(a).stat().st_size
    _flip(data(a), rng, rng.sample(range(size), rng.randint(1, 8)))  # random bytes flipped
    _flip(data(b), rng, [rng.randrange(4)])  # the leading PAR1 magic
    _flip(data(c), rng, [-1 - rng.randrange(8)])  # footer length / trailing magic
    data(d).write_bytes(rng.randbytes(data(d).stat().st_size))  # noise of the same size
    shutil.copyfile(data(f), data(e))  # a valid Parquet file, of another chunk
    manifest(g).unlink()  # data without its manifest
    text = manifest(h).read_text()
    manifest(h).write_text(text[: rng.randrange(1, len(text) - 1)])  # truncated manifest
    doc = json.loads(manifest(i).read_text())
    digest = list(doc["sha256"])
    pos = rng.randrange(len(digest))
    digest[pos] = "0" if digest[pos] != "0" else "1"
    doc["sha256"] = "".join(digest)  # a checksum that does not match
    manifest(i).write_text(json.dumps(doc))
    manifest(j).write_bytes(rng.randbytes(300))  # binary garbage manifest
    data(k).unlink()  # manifest without its data
    data(m).write_bytes(b"")  # empty data file
    doc = json.loads(manifest(n).read_text())
    doc["rows"] += 1
    manifest(n).write_text(json.dumps(doc))  # a manifest that disagrees with the plan
    # stray files: a chunk outside the plan, a foreign name, a temporary file, a broken
    # results table and a missing provenance
    intact = [x for x in range(N_CHUNKS) if x not in picks]  # e.g. not the unlinked one
    (chunks / "chunk-000999.parquet").write_bytes(data(rng.choice(intact)).read_bytes())
    (chunks / "chunk-000999.json").write_text(manifest(a).read_text())
    (chunks / "notes.txt").write_text("mine")
    (chunks / ".chunk-000001.parquet.tmp-4242").write_bytes(b"partial")
    results = run_dir / "results.parquet"
    results.write_bytes(results.read_bytes()[:1000])
    (run_dir / "provenance.json").unlink()
    return {a, b, c, d, e, g, h, i, j, k, m, n}


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_damaged_chunks_are_detected_and_recomputed(reference, tmp_path, seed):
    out = tmp_path / "damaged"
    shutil.copytree(reference, out)
    damaged = damage(out, random.Random(seed))
    run_inprocess(out, "--resume", "--chunk-size", str(CHUNK_SIZE))
    prov = provenance(out)
    assert sorted(int(k) for k in prov["chunks_rejected"]) == sorted(damaged | {999})
    assert prov["chunks_computed"] == len(damaged)
    assert prov["chunks_reused"] == N_CHUNKS - len(damaged)
    assert_same_run(out, reference)
    assert chunk_files(out).keys() == chunk_files(reference).keys()  # every manifest is back
    assert (out / "chunks" / "notes.txt").read_text() == "mine"  # not ours: untouched


def test_whole_chunk_directory_lost(reference, tmp_path):
    out = tmp_path / "lost"
    shutil.copytree(reference, out)
    shutil.rmtree(out / "chunks")
    run_inprocess(out, "--resume", "--chunk-size", str(CHUNK_SIZE))
    assert provenance(out)["chunks_computed"] == N_CHUNKS
    assert_same_run(out, reference)


@pytest.mark.parametrize("field", ["best", "status"])
def test_corrupted_manifest_metadata_is_detected(reference, tmp_path, field):
    out = tmp_path / "meta"
    shutil.copytree(reference, out)
    best = best_points(reference)["acts"]
    other = (best // CHUNK_SIZE + 1) % N_CHUNKS  # a chunk that does not hold the best point
    p = out / "chunks" / f"chunk-{other:06d}.json"
    doc = json.loads(p.read_text())
    if field == "best":  # bit rot in the first digit of the chunk's best margin: 3.9 -> 9.9
        text = json.dumps(doc["best"]["acts"][0])
        doc["best"]["acts"][0] = float("9" + text[1:])
    else:  # a status count off by one hundred
        doc["status"]["acts"]["ok"] -= 100
        doc["status"]["acts"]["error"] += 100
    p.write_text(json.dumps(doc, indent=2))
    run_inprocess(out, "--resume", "--chunk-size", str(CHUNK_SIZE))
    assert sha(out / "results.parquet") == sha(reference / "results.parquet")
    assert best_points(out) == best_points(reference)  # the best design is the table's argmax
    assert provenance(out)["status_counts"] == provenance(reference)["status_counts"]


# --------------------------------------------------------------------------------------
# bit-identical across --jobs, reruns and chunk sizes
# --------------------------------------------------------------------------------------
def test_bit_identical_across_jobs_and_reruns(reference, tmp_path):
    two = tmp_path / "jobs2"
    run_cli(two, "--jobs", "2")
    assert_same_run(two, reference)
    assert chunk_files(two).keys() == chunk_files(reference).keys()
    # a rerun into the same directory (no --resume) recomputes everything, same bytes
    run_cli(two, "--jobs", "1")
    assert provenance(two)["chunks_computed"] == N_CHUNKS
    assert_same_run(two, reference)
    # a resume of a finished run recomputes nothing and changes nothing
    run_inprocess(two, "--resume", "--chunk-size", str(CHUNK_SIZE), "--jobs", "2")
    assert provenance(two)["chunks_reused"] == N_CHUNKS
    assert_same_run(two, reference)


def test_values_do_not_depend_on_the_chunk_size(reference, tmp_path):
    """Not only the same chunk size: the chunk grid is invisible in the values (a batch
    evaluates each design independently)."""
    other = tmp_path / "chunks333"
    run_inprocess(other, "--chunk-size", "333", "--jobs", "2")
    assert provenance(other)["chunks"] == 15
    pd.testing.assert_frame_equal(read(reference), read(other), check_exact=True)
    assert best_points(other) == best_points(reference)
    assert provenance(other)["status_counts"] == provenance(reference)["status_counts"]
    # resuming with another chunk size keeps none of the old chunks, and still agrees
    run_inprocess(other, "--resume", "--chunk-size", str(CHUNK_SIZE))
    prov = provenance(other)
    assert prov["chunks_reused"] == 0 and prov["chunks_computed"] == N_CHUNKS
    assert_same_run(other, reference)
