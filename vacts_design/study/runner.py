"""Run a study: the grid in chunks, in parallel, streamed to a run directory.

:func:`run_study` is what ``vacts run`` calls.  The grid (see :mod:`vacts_design.study.spec`) is cut
into chunks of ``chunk_size`` consecutive design points (the chunk size never depends on
``jobs``, so results are bit-identical whatever the parallelism).  Each chunk is evaluated by
:func:`vacts_design.model.pipeline.evaluate_batch` once per architecture of ``compare`` (and once
per combination of text values within the chunk: a batch has one structure), its rows are
put in (point, architecture) order and the worker writes the chunk file and its manifest
itself (:mod:`vacts_design.study.storage`), returning only the small manifest.  The parent streams
each finished chunk into ``results.parquet`` as soon as its predecessors are in (one chunk in
memory at a time, overlapping the computation); then the study's designs are exported,
provenance is written and (if :mod:`vacts_design.report.html` is available) the report is built.

Results columns: ``point`` (int64), the sweep axes (float64 named by their key path as
written, vector leaves as ``key[0]``, ``key[1]``, ...; text axes as strings), then
``BatchResult.columns(study.metrics)``: ``architecture``, ``status``, ``reason``,
``feasible`` and the metric columns.  String columns are dictionary encoded (pandas reads
them as categoricals).  A design that cannot be computed is a row with status ``error`` and
its reason, never a missing row.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
import os
import sys
import time
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Any, cast

import numpy as np
import pyarrow as pa

from ..base.coded import Coded
from ..base.errors import ConfigError, Prose, RunError, StudyError, VactsError
from .pool import fork_available, map_shared
from .spec import Study, load_study
from .storage import (
    ResultsWriter,
    RunDirectory,
    RunLock,
    arrow_system_allocator,
    chunk_name,
    resolve_run_dir,
    verify_chunk,
    with_units,
    write_atomic,
    write_chunk,
    write_json_atomic,
)

__all__ = ["DEFAULT_CHUNK_SIZE", "chunk_table", "plan_study", "run_study"]

#: Design points per chunk when neither the study nor the caller says.
DEFAULT_CHUNK_SIZE = 50_000
_DICT = pa.dictionary(pa.int32(), pa.string())
_STATUSES = ("ok", "infeasible", "excluded", "error")
#: Execution backends of :func:`run_study` (``--backend``).
BACKENDS = ("processes", "loky", "dask")


# --------------------------------------------------------------------------------------
# plan: schema, fingerprint
# --------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class Plan:
    """Everything a worker needs to compute and write a chunk (picklable)."""

    study: Study
    chunk_size: int
    n_chunks: int
    schema: pa.Schema
    metric_fields: tuple[tuple[str, str], ...]  # (name, kind: f|b|i|s)
    fingerprint: str
    chunks_dir: str

    def bounds(self, k: int) -> tuple[int, int]:
        start = k * self.chunk_size
        return start, min(start + self.chunk_size, self.study.size)


def _kind(arr: np.ndarray | Coded) -> str:
    k = np.asarray(arr).dtype.kind
    if k == "f":
        return "f"
    if k == "b":
        return "b"
    if k in "iu":
        return "i"
    return "s"


_ARROW: dict[str, pa.DataType] = {"f": pa.float64(), "b": pa.bool_(), "i": pa.int64(), "s": _DICT}


#: Points the plan's probe evaluates (the first of the grid).
PROBE_POINTS = 64


def _probe_fields(study: Study) -> tuple[tuple[str, str], ...]:
    """Metric column names and kinds, from an evaluation of the first few points (or, if
    they cannot be computed, of the system without sweep values).

    The probe evaluates enough points for the compiled path, so it also loads the kernels
    (:mod:`vacts_design.kernels.dispatch`) and the lazily imported modules in this process: workers
    forked later inherit them, and ``--jobs 1`` finds them loaded."""
    from ..model.pipeline import evaluate_batch

    n = min(study.size, PROBE_POINTS)
    # (overrides, size, config errors count): the first points (text axes may make them a
    # mixed batch: any failure just moves on), then point 0 alone, then no sweep values
    attempts = [(study.overrides(0, 1), 1, True), ({}, 1, True)]
    if n > 1:
        attempts.insert(0, (study.overrides(0, n), n, False))
    fields: dict[str, str] = {}
    for arch in study.compare:
        res = None
        for ov, size, strict in attempts:
            try:
                res = evaluate_batch(
                    study.system,
                    ov,
                    size=size,
                    architecture=arch,
                    metrics=study.metrics,
                    source=study.source,
                )
                break
            except ConfigError:
                if strict:
                    raise
            except Exception:
                continue
        if res is None:
            raise RunError(
                f"{study.source}: cannot evaluate even one design of architecture {arch} "
                "(try `vacts point` on the system config)"
            )
        for name, arr in res.columns(study.metrics).items():
            fields.setdefault(name, _kind(arr))
    for name in ("architecture", "status", "reason"):
        fields[name] = "s"
    fields["feasible"] = "b"
    order = ["architecture", "status", "reason", "feasible"]
    rest = [n for n in fields if n not in order]
    return tuple((n, fields[n]) for n in order + rest)


def _schema(study: Study, metric_fields: tuple[tuple[str, str], ...]) -> pa.Schema:
    cols: list[pa.Field] = [pa.field("point", pa.int64(), nullable=False)]
    for a in study.axes:
        t = _DICT if a.kind == "text" else pa.float64()
        cols.extend(pa.field(c, t) for c in a.columns)
    names = {f.name for f in cols}
    for name, kind in metric_fields:
        if name in names:
            raise RunError(f"{study.source}: results column {name!r} would appear twice")
        cols.append(pa.field(name, _ARROW[kind]))
    meta: dict[bytes | str, bytes | str] = {
        b"vacts.study": study.name.encode(),
        b"vacts.architectures": ",".join(study.compare).encode(),
        b"vacts.sweep": json.dumps([a.key for a in study.axes]).encode(),
        b"vacts.dictionary": json.dumps(list(study.columns)).encode(),
    }
    return with_units(pa.schema(cols, metadata=meta))


_CODE_HASH: str | None = None


#: Modules that cannot change a results table (figures, report, CLI text, provenance).
#: The subpackages whose modules compute a results row, and the modules among them that do not.
_RESULTS_DIRS = ("base", "config", "kernels", "model", "study")
_NOT_RESULTS = frozenset({"study/provenance.py"})


def _code_hash() -> str:
    """sha256 of the package modules that compute results (a resumed run never mixes the
    chunks of two versions of the code)."""
    global _CODE_HASH
    if _CODE_HASH is None:
        h = hashlib.sha256()
        pkg = Path(__file__).resolve().parents[1]
        for p in sorted(p for d in _RESULTS_DIRS for p in (pkg / d).glob("*.py")):
            name = p.relative_to(pkg).as_posix()
            if name in _NOT_RESULTS:
                continue
            h.update(name.encode())
            with contextlib.suppress(OSError):
                h.update(p.read_bytes())
        _CODE_HASH = h.hexdigest()
    return _CODE_HASH


def _fingerprint(study: Study, chunk_size: int, schema: pa.Schema) -> str:
    h = hashlib.sha256()
    doc = {
        "system": study.system,
        "compare": study.compare,
        "metrics": study.metrics,
        "shape": study.shape,
        "zip": study.zip,
        "chunk_size": chunk_size,
        "schema": schema.to_string(show_schema_metadata=False),
    }
    h.update(json.dumps(doc, sort_keys=True, default=str).encode())
    for a in study.axes:
        h.update(f"|{a.key}|{a.kind}|{a.dim}|".encode())
        if a.kind == "text":
            h.update(json.dumps([str(v) for v in a.values]).encode())
        else:
            h.update(np.ascontiguousarray(a.values, dtype=np.float64).tobytes())
    h.update(_code_hash().encode())
    return h.hexdigest()


def plan_study(
    study: Study, *, chunk_size: int | None = None, chunks_dir: str | os.PathLike = "."
) -> Plan:
    """The chunking, results schema and fingerprint of a run of ``study``."""
    cs = int(chunk_size or study.chunk_size or DEFAULT_CHUNK_SIZE)
    cs = max(1, min(cs, study.size))
    n_chunks = math.ceil(study.size / cs)
    fields = _probe_fields(study)
    schema = _schema(study, fields)
    return Plan(
        study=study,
        chunk_size=cs,
        n_chunks=n_chunks,
        schema=schema,
        metric_fields=fields,
        fingerprint=_fingerprint(study, cs, schema),
        chunks_dir=os.fspath(Path(chunks_dir).resolve()),
    )


# --------------------------------------------------------------------------------------
# one chunk
# --------------------------------------------------------------------------------------
class _RemoteConfigError(Exception):
    """A ConfigError raised in a worker, in a form that pickles (ConfigError's constructor
    takes four arguments, which exception pickling does not preserve)."""


def _rebuild_config_error(exc: _RemoteConfigError) -> ConfigError:
    cls_name, message, source, path, expected = exc.args
    cls = StudyError if cls_name == "StudyError" else ConfigError
    err = cls.__new__(cls)
    Exception.__init__(err, message)
    err.source, err.path, err.expected, err.got = source, path, expected, None
    return err


def _fill(kind: str, n: int) -> np.ndarray:
    if kind == "f":
        return np.full(n, np.nan)
    if kind == "b":
        return np.zeros(n, dtype=bool)
    if kind == "i":
        return np.full(n, -1, dtype=np.int64)
    return np.full(n, None, dtype=object)


def _as_kind(arr: Any, kind: str, n: int, keep_coded: bool = False) -> np.ndarray | Coded:
    if isinstance(arr, Coded):
        if keep_coded and kind == "s" and len(arr) == n:
            return arr
        arr = np.asarray(arr)
    a = np.asarray(arr)
    if a.shape != (n,):
        a = np.broadcast_to(a, (n,))
    if kind == "f":
        return a.astype(np.float64, copy=False)
    if kind == "b":
        return a.astype(bool, copy=False)
    if kind == "i":
        return a.astype(np.int64, copy=False)
    return a.astype(object, copy=False)


def _one_line(text: object) -> str:
    return " ".join(str(text).split())


def _groups(study: Study, idx: dict[str, np.ndarray], n: int) -> list[tuple[Any, dict]]:
    """[(selection, {grouped axis key: value})]: selection is a slice (one group) or an
    index array, in grid order within each group; groups by first appearance of the code."""
    grouped = study.grouped_axes
    if not grouped:
        return [(slice(None), {})]
    codes = np.ravel_multi_index([idx[a.key] for a in grouped], [a.n for a in grouped])
    uniq = np.unique(codes)
    if uniq.size == 1:
        first = {a.key: a.values[int(idx[a.key][0])] for a in grouped}
        return [(slice(None), first)]
    order = np.argsort(codes, kind="stable")
    sorted_codes = codes[order]
    cuts = np.flatnonzero(np.diff(sorted_codes)) + 1
    out = []
    for sel in np.split(order, cuts):
        j = int(sel[0])
        out.append((sel, {a.key: a.values[int(idx[a.key][j])] for a in grouped}))
    return out


def chunk_table(plan: Plan, k: int) -> tuple[pa.Table, dict]:
    """Evaluate chunk ``k`` of ``plan``: its results table and manifest metadata."""
    from ..model.constraints import apply_constraints
    from ..model.pipeline import evaluate_batch

    t0 = time.perf_counter()
    c0 = time.process_time()
    study = plan.study
    start, stop = plan.bounds(k)
    n = stop - start
    A = len(study.compare)
    idx = study.grid_indices(start, stop)
    groups = _groups(study, idx, n)
    plain_axes = [a for a in study.axes if not a.grouped]
    per_arch: list[dict[str, np.ndarray | Coded]] = []
    best: dict[str, list | None] = {}
    counts: dict[str, dict[str, int]] = {}
    errors: list[str] = []
    core = core_cpu = 0.0
    for arch in study.compare:
        out: dict[str, np.ndarray | Coded] = {}
        gamma = np.full(n, np.nan)
        whole = len(groups) == 1
        filled: dict[str, np.ndarray] = {}  # the columns of out, filled group by group
        if not whole:
            filled = {name: _fill(kind, n) for name, kind in plan.metric_fields}
            out.update(filled)
        for sel, text in groups:
            m = n if whole else len(sel)
            ov: dict[str, Any] = {}
            for a in plain_axes:
                ii = idx[a.key] if whole else idx[a.key][sel]
                ov[a.key] = a.values[ii]
            for key, value in text.items():
                arr = np.empty(1, dtype=object)
                arr[0] = value
                ov[key] = arr
            tc = time.perf_counter()
            cc = time.process_time()
            try:
                res = evaluate_batch(
                    study.system,
                    ov,
                    size=m,
                    architecture=arch,
                    metrics=study.metrics,
                    source=study.source,
                    threads=1,  # the run's parallelism is its --jobs processes
                )
                if study.constraints:
                    res = apply_constraints(res, study.constraints)
                cols = res.columns(study.metrics, coded=True)
                # the best *admissible* design: excluded rows do not compete
                g = np.where(res.status == "excluded", np.nan, res.capacity_margin)
            except ConfigError as err:
                raise _RemoteConfigError(
                    type(err).__name__, str(err), err.source, err.path, err.expected
                ) from None
            except (MemoryError, KeyboardInterrupt):
                raise
            except Exception as exc:
                what = "" if isinstance(exc, VactsError) else f"{type(exc).__name__}: "
                msg = _one_line(f"{what}{exc}") or type(exc).__name__
                msg = msg if msg.startswith("error") else f"error: {msg}"
                if len(errors) < 5:
                    errors.append(msg)
                cols = {
                    "architecture": np.full(m, arch, dtype=object),
                    "status": np.full(m, "error", dtype=object),
                    "reason": np.full(m, msg, dtype=object),
                    "feasible": np.zeros(m, dtype=bool),
                }
                g = np.full(m, np.nan)
            core += time.perf_counter() - tc
            core_cpu += time.process_time() - cc
            if whole:
                for name, kind in plan.metric_fields:
                    out[name] = (
                        _as_kind(cols[name], kind, m, keep_coded=A == 1)
                        if name in cols
                        else _fill(kind, m)
                    )
                gamma = g
            else:
                for name, kind in plan.metric_fields:
                    if name in cols:
                        filled[name][sel] = _as_kind(cols[name], kind, m)
                gamma[sel] = g
        finite = np.isfinite(gamma)
        if finite.any():
            i = int(np.argmax(np.where(finite, gamma, -np.inf)))
            best[arch] = [float(gamma[i]), start + i]
        else:
            best[arch] = None
        status = out["status"]
        if isinstance(status, Coded):
            per_code = np.bincount(status.codes, minlength=len(status.labels))
            counts[arch] = {s: int(per_code[status.labels == s].sum()) for s in _STATUSES}
        else:
            counts[arch] = {s: int(np.count_nonzero(status == s)) for s in _STATUSES}
        per_arch.append(out)

    points = np.repeat(np.arange(start, stop, dtype=np.int64), A)
    arrays: list[pa.Array] = [_to_arrow(points, pa.int64())]
    for name, col in study.sweep_columns(start, stop).items():
        field = plan.schema.field(name)
        rep = np.repeat(col, A) if A > 1 else col
        arrays.append(_to_arrow(rep, field.type))
    for name, kind in plan.metric_fields:
        if A == 1:
            merged = per_arch[0][name]
        else:
            merged = np.stack([d[name] for d in per_arch], axis=1).reshape(-1)
        arrays.append(_to_arrow(merged, _ARROW[kind]))
    table = pa.Table.from_arrays(arrays, schema=plan.schema)
    meta = {
        "start": start,
        "stop": stop,
        "fingerprint": plan.fingerprint,
        "architectures": list(study.compare),
        "best": best,
        "status": counts,
        "errors": errors,
        "timings": {
            "core_s": core,
            "core_cpu_s": core_cpu,
            "total_s": time.perf_counter() - t0,
            "total_cpu_s": time.process_time() - c0,
        },
    }
    return table, meta


def _buffer(arr: np.ndarray) -> pa.Buffer:
    """``pa.py_buffer(arr)``: a zero-copy Arrow buffer of a contiguous array."""
    # pyarrow-stubs want __buffer__, which numpy's stubs declare only for Python >= 3.12
    return pa.py_buffer(arr)  # type: ignore[arg-type]  # pyarrow-stubs: see the line above


def _strings(labels: list[str]) -> pa.Array:
    """A string array from its UTF-8 buffers (``pa.array`` would import pandas)."""
    data = [x.encode("utf-8") for x in labels]
    offsets = np.zeros(len(data) + 1, dtype=np.int32)
    np.cumsum([len(x) for x in data], out=offsets[1:])
    return pa.Array.from_buffers(
        pa.string(), len(data), [None, _buffer(offsets), pa.py_buffer(b"".join(data))]
    )


#: Arrow types built from numpy buffers without a copy (and without importing pandas,
#: which ``pa.array`` does on first use: a quarter of a second in every process).
_BUFFERED = {"f": (pa.float64(), np.float64), "i": (pa.int64(), np.int64)}


def _read_handoff(path: Path) -> pa.Table:
    """A worker's Arrow IPC copy of its chunk table, memory-mapped (no copy, no decoding)."""
    return pa.ipc.open_file(pa.memory_map(str(path), "r")).read_all()


def _unlink_quietly(path: Path) -> None:
    with contextlib.suppress(OSError):
        path.unlink()


def _to_arrow(values: np.ndarray | Coded, typ: pa.DataType) -> pa.Array:
    if isinstance(values, Coded):  # a dictionary column of the labels in use, in order
        used = np.bincount(values.codes, minlength=len(values.labels)) > 0
        remap = (np.cumsum(used) - 1).astype(np.int32)
        dictionary = _strings([str(x) for x in values.labels[used]])
        idx = np.ascontiguousarray(remap[values.codes])
        indices = pa.Array.from_buffers(pa.int32(), len(idx), [None, _buffer(idx)])
        return pa.DictionaryArray.from_arrays(indices, dictionary)
    kind = next((k for k, (t, _) in _BUFFERED.items() if t == typ), None)
    if kind is not None:
        arr = np.ascontiguousarray(values, dtype=_BUFFERED[kind][1])
        return pa.Array.from_buffers(typ, len(arr), [None, _buffer(arr)])
    if typ == pa.bool_():
        bits = np.packbits(np.asarray(values, dtype=bool), bitorder="little")
        return pa.Array.from_buffers(typ, len(values), [None, _buffer(bits)])
    if pa.types.is_dictionary(typ):
        strings = pa.array(values, type=pa.string(), from_pandas=False)
        return strings.dictionary_encode()
    return pa.array(values, type=typ)


@arrow_system_allocator()  # in a loky or Dask worker too
def _chunk_job(plan: Plan, k: int, with_table: bool = False, handoff: bool = False) -> dict:
    """Worker entry point: compute chunk ``k``, write it, return its manifest.

    So that the runner need not read the Parquet file back (and decode it) to assemble
    ``results.parquet``, the manifest can carry the table itself (``with_table``: in the
    same process) or the path of an uncompressed Arrow IPC copy next to the chunk
    (``handoff``: a worker process; the runner memory-maps it, appends it and deletes it).
    """
    ti = time.process_time()
    import vacts_design.model.pipeline  # noqa: F401  (a fresh worker's imports are not chunk time)

    import_cpu = time.process_time() - ti
    t0 = time.perf_counter()
    c0 = time.process_time()
    table, meta = chunk_table(plan, k)
    t1 = time.perf_counter()
    c1 = time.process_time()
    manifest = write_chunk(plan.chunks_dir, k, plan.n_chunks, table, meta)
    timings = manifest["timings"]
    timings["write_s"] = time.perf_counter() - t1
    timings["write_cpu_s"] = time.process_time() - c1
    timings["total_s"] = time.perf_counter() - t0
    timings["total_cpu_s"] = time.process_time() - c0
    timings["import_cpu_s"] = import_cpu
    if with_table:
        return {**manifest, "_table": table}
    if handoff:
        path = Path(plan.chunks_dir) / f".{chunk_name(k, plan.n_chunks)}.arrow.tmp-{os.getpid()}"
        with pa.OSFile(str(path), "wb") as sink, pa.ipc.new_file(sink, table.schema) as out:
            out.write_table(table)
        return {**manifest, "_arrow": str(path)}
    return manifest


# --------------------------------------------------------------------------------------
# execution backends
# --------------------------------------------------------------------------------------
def _execute(
    plan: Plan, pending: list[int], jobs: int, backend: str, scheduler: str | None
) -> Iterator[dict]:
    if not pending:
        return
    if backend == "dask":
        yield from _execute_dask(plan, pending, jobs, scheduler)
        return
    if jobs == 1 or len(pending) == 1:
        for k in pending:
            yield _chunk_job(plan, k, with_table=True)
        return
    # Workers hand their tables over as Arrow IPC files (memory-mapped here, no decoding):
    # a table sent back through the pipe would block the worker until this process has
    # read it, and re-reading the Parquet chunk costs this process a decode per chunk.
    if backend == "processes" and fork_available():
        # this process computes chunks too (its tables need no handoff) beside jobs - 1
        # forked workers, which inherit the kernels and modules the plan's probe loaded
        yield from map_shared(
            partial(_chunk_job, plan, handoff=True),
            partial(_chunk_job, plan, with_table=True),
            pending,
            jobs,
        )
        return
    from joblib import Parallel, delayed

    par = Parallel(n_jobs=jobs, backend="loky", return_as="generator_unordered")
    yield from par(delayed(_chunk_job)(plan, k, handoff=True) for k in pending)


def resolved_backend(backend: str, jobs: int) -> str:
    """What ``backend`` means on this machine: ``processes`` runs forked workers where
    :func:`vacts_design.study.pool.fork_available`, else loky's fresh interpreters."""
    if backend == "processes" and jobs > 1 and not fork_available():
        return "loky"
    return backend


def _execute_dask(
    plan: Plan, pending: list[int], jobs: int, scheduler: str | None
) -> Iterator[dict]:
    try:
        import distributed
    except ImportError:
        raise RunError(
            "--backend dask needs the 'distributed' package (pip install 'vacts_design[dask]')"
        ) from None
    from joblib import Parallel, delayed, parallel_config

    cluster = None
    try:
        if scheduler:
            client = distributed.Client(scheduler, timeout="15s", set_as_default=False)
        else:
            cluster = distributed.LocalCluster(
                n_workers=jobs,
                threads_per_worker=1,
                processes=True,
                dashboard_address=None,
            )
            client = distributed.Client(cluster, set_as_default=False)
    except (OSError, TimeoutError, ValueError) as exc:
        if cluster is not None:
            cluster.close()
        where = scheduler or "a local cluster"
        raise RunError(f"cannot connect to the Dask scheduler {where}: {_one_line(exc)}") from None
    try:
        with client.as_current(), parallel_config(backend="dask"):
            par = Parallel(n_jobs=-1, return_as="generator_unordered")
            yield from par(delayed(_chunk_job)(plan, k) for k in pending)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


# --------------------------------------------------------------------------------------
# designs
# --------------------------------------------------------------------------------------
def _best_points(manifests: list[dict], compare: tuple[str, ...]) -> dict[str, list | None]:
    best: dict[str, list | None] = {a: None for a in compare}
    for m in manifests:
        for arch, b in (m.get("best") or {}).items():
            if b is None or arch not in best:
                continue
            cur = best[arch]
            if cur is None or b[0] > cur[0] or (b[0] == cur[0] and b[1] < cur[1]):
                best[arch] = [float(b[0]), int(b[1])]
    return best


def _n_propellers(q: dict) -> int:
    if q.get("layout") == "custom":
        return len(q.get("propellers") or [])
    return 4


def _export_design(study: Study, run: RunDirectory, design: dict, arch: str, point: int) -> dict:
    from ..base.errors import ComputationError
    from ..config.overrides import override_system
    from ..model.constraints import apply_constraints
    from ..model.pipeline import METRICS, evaluate_batch
    from ..model.wrench import wrench_set_mesh

    res = evaluate_batch(
        study.system,
        study.overrides(point, point + 1),
        size=1,
        architecture=arch,
        metrics=METRICS,
        source=study.source,
    )
    if study.constraints:  # the status and reason of its results row (excluded, and why)
        res = apply_constraints(res, study.constraints)
    values = study.point_values(point)
    system = override_system(study.system, values, source=study.source, label="sweep")
    quads = system["quadrotors"]
    W = np.asarray(res.W[0], dtype=np.float64)
    lo = np.asarray(res.tension.lo[0], dtype=np.float64)
    hi = np.asarray(res.tension.hi[0], dtype=np.float64)
    label = f"{design['label']}-{arch}"
    info = res.point(0)
    info.update(
        {
            "label": design["label"],
            "study": study.name,
            "selection": "best" if design.get("select") == "best" else "at",
            "at": design.get("at"),
            # the axes at takes at their first grid value (it names none of their dimension)
            "at_first_value": _unnamed_axes(study, design["at"]) if "at" in design else [],
            "point": int(point),
            "sweep": values,
            "dim": int(W.shape[0]),
            "moment_scale": float(np.asarray(res.system.moment_scale).reshape(-1)[0]),
            "W": W,
            "tension_lo": lo,
            "tension_hi": hi,
            "required": np.asarray(res.required[0], dtype=np.float64),
            "thrust_min": [float(q["thrust_min"]) for q in quads],
            "thrust_max": [float(q["thrust_max"]) for q in quads],
            "n_propellers": [_n_propellers(q) for q in quads],
            "mesh": None,
        }
    )
    ok = (
        np.isfinite(W).all()
        and np.isfinite(lo).all()
        and np.isfinite(hi).all()
        and (lo <= hi).all()
    )
    if ok:
        try:
            mesh = wrench_set_mesh(W, lo, hi)
        except ComputationError as exc:
            info["mesh_note"] = _one_line(exc)
        else:
            ply = run.meshes / f"{label}.ply"
            glb = run.meshes / f"{label}.glb"
            write_atomic(ply, cast(bytes, mesh.export(file_type="ply")))  # binary formats
            write_atomic(glb, cast(bytes, mesh.export(file_type="glb")))
            info["mesh"] = {
                "ply": f"meshes/{ply.name}",
                "glb": f"meshes/{glb.name}",
                "projection": "forces" if W.shape[0] == 6 else None,
            }
    else:
        info["mesh_note"] = "no mesh: the tension set of this design is empty"
    write_json_atomic(run.designs / f"{label}.json", info)
    return {"label": design["label"], "architecture": arch, "point": int(point)}


def _unnamed_axes(study: Study, at: Mapping[str, Any]) -> list[str]:
    """The sweep axes of no dimension that ``at`` names (:meth:`Study.nearest_point` puts
    them at their first value; an axis zipped with a named one moves with it)."""
    named = {study.axis(k).dim for k in at}
    return [a.key for a in study.axes if a.dim not in named]


def _export_designs(study: Study, run: RunDirectory, manifests: list[dict]) -> list[dict]:
    best = _best_points(manifests, study.compare)
    out = []
    for d in study.designs:
        for arch in study.compare:
            if d.get("select") == "best":
                b = best.get(arch)
                if b is None:
                    out.append(
                        {
                            "label": d["label"],
                            "architecture": arch,
                            "point": None,
                            "note": "no design with a capacity margin",
                        }
                    )
                    continue
                point = int(b[1])
            else:
                point = study.nearest_point(d["at"])
            out.append(_export_design(study, run, d, arch, point))
    return out


# --------------------------------------------------------------------------------------
# the run
# --------------------------------------------------------------------------------------
def _check_args(jobs: Any, backend: Any, scheduler: Any, chunk_size: Any) -> int:
    if isinstance(jobs, bool) or not isinstance(jobs, int) or not (jobs >= 1 or jobs == -1):
        raise ConfigError("--jobs", "", "a positive number of workers (or -1: all CPUs)", jobs)
    if jobs == -1:
        jobs = os.cpu_count() or 1
    if backend not in BACKENDS:
        raise ConfigError("--backend", "", " or ".join(BACKENDS), backend)
    if backend == "dask":
        try:
            import distributed  # noqa: F401
        except ImportError:
            raise RunError(
                "--backend dask needs the 'distributed' package (pip install 'vacts_design[dask]')"
            ) from None
    if scheduler is not None and backend != "dask":
        raise ConfigError(
            "--scheduler", "", "no scheduler address unless --backend dask", scheduler
        )
    if chunk_size is not None and (
        isinstance(chunk_size, bool) or not isinstance(chunk_size, int) or chunk_size < 1
    ):
        raise ConfigError("--chunk-size", "", "a positive number of design points", chunk_size)
    return jobs


def _existing_chunks(run: RunDirectory) -> dict[int, list[Path]]:
    found: dict[int, list[Path]] = {}
    if not run.chunks.is_dir():
        return found
    for p in run.chunks.iterdir():
        name = p.name
        if name.startswith("chunk-") and name.endswith((".parquet", ".json")):
            stem = name[len("chunk-") :].split(".", 1)[0]
            if stem.isdigit():
                found.setdefault(int(stem), []).append(p)
    return found


def _reusable(plan: Plan, run: RunDirectory) -> tuple[dict[int, dict], dict[int, str]]:
    """Verified finished chunks of a previous run of the same plan, and why the others were
    rejected; every rejected chunk file (missing manifest, truncated or corrupted data,
    another study, chunk size or code version) is removed."""
    done: dict[int, dict] = {}
    rejected: dict[int, str] = {}
    existing = _existing_chunks(run)
    for k, files in sorted(existing.items()):
        ok = False
        why = "outside this run's chunks"
        if 0 <= k < plan.n_chunks and all(
            p.name.startswith(chunk_name(k, plan.n_chunks) + ".") for p in files
        ):
            start, stop = plan.bounds(k)
            expect = {
                "fingerprint": plan.fingerprint,
                "start": start,
                "stop": stop,
                "rows": (stop - start) * len(plan.study.compare),
            }
            manifest, why = verify_chunk(run.chunks, k, plan.n_chunks, expect)
            if manifest is not None:
                done[k] = manifest
                ok = True
        if not ok:
            rejected[k] = why
            for p in files:
                with contextlib.suppress(OSError):
                    p.unlink()
    return done, rejected


def _maybe_report(run_dir: Path, jobs: int = 1) -> None:
    """Figures, ``report.html`` and ``explore.html`` of the run (figures drawn by up to
    ``jobs`` processes: the run's own CPUs, idle once the sweep is done)."""
    try:
        from ..report.html import build_report
    except ModuleNotFoundError as exc:
        if exc.name in ("vacts_design.report.html",):
            return
        raise
    try:
        build_report(run_dir, jobs=jobs)
    except VactsError:
        raise
    except Exception as exc:
        raise RunError(
            f"{run_dir}: results written, but the report failed ({type(exc).__name__}: "
            f"{_one_line(exc)}); rebuild it with `vacts report {run_dir}`"
        ) from exc


def run_study(
    study_path: str | os.PathLike,
    *,
    jobs: int = 1,
    out: str | os.PathLike | None = None,
    resume: bool = False,
    backend: str = "processes",
    scheduler: str | None = None,
    chunk_size: int | None = None,
    progress: bool = False,
    report: bool = True,
) -> Path:
    """Run a study into a run directory and return its path.

    Parameters
    ----------
    study_path : path
        The study file (YAML).
    jobs : int
        Parallel workers (``-1``: all CPUs).  Never changes the results.
    out : path, optional
        Run directory (default ``results/<study name>``).  Nothing is written outside it.
    resume : bool
        Keep the verified finished chunks of a previous (interrupted) run of the same study
        and chunk size, recompute the others; take over a stale lock of a dead run.
    backend : {'processes', 'loky', 'dask'}
        ``processes`` (default): on Linux this process and ``jobs - 1`` workers forked
        from it, all taking chunks from one shared counter (:mod:`vacts_design.study.pool`: no
        second start-up of the interpreter and the compiled kernels), loky's fresh
        interpreters elsewhere; ``loky``: joblib's loky always;
        ``dask`` sends the chunks to a Dask cluster through joblib's dask backend (the
        workers must see the run directory).
    scheduler : str, optional
        Dask scheduler address; default a ``LocalCluster`` of ``jobs`` worker processes.
    chunk_size : int, optional
        Design points per chunk (default the study's ``chunk_size``, else
        :data:`DEFAULT_CHUNK_SIZE`, at most the study size).
    progress : bool
        A tqdm progress bar over design points on stderr.
    report : bool
        Build figures and ``report.html`` (when :mod:`vacts_design.report.html` exists).

    Raises
    ------
    StudyError, ConfigError
        Invalid study or arguments (before anything is computed).
    RunError
        Locked or unsafe run directory, cluster unreachable.
    """
    from ..config.yamlio import dump_yaml

    t_start = time.time()
    p0 = time.perf_counter()
    jobs = _check_args(jobs, backend, scheduler, chunk_size)
    study = load_study(study_path)
    if "optimize" in study.raw:
        raise StudyError(
            study.source,
            "optimize",
            "a grid study for vacts run (this is an optimisation study: vacts optimize FILE)",
            Prose("an optimize section"),
        )
    run = RunDirectory(resolve_run_dir(out, study.name))
    run.create(study.name)
    with arrow_system_allocator(), RunLock(run.lock_path, takeover=resume) as lock:
        run.make_subdirs()
        run.clean(keep_chunks=resume)
        plan = plan_study(study, chunk_size=chunk_size, chunks_dir=run.chunks)
        write_atomic(run.root / "study.yaml", dump_yaml(study.resolved()).encode("utf-8"))
        write_atomic(run.root / "system.yaml", dump_yaml(study.system).encode("utf-8"))
        done, rejected = _reusable(plan, run) if resume else ({}, {})
        pending = [k for k in range(plan.n_chunks) if k not in done]
        manifests = dict(done)
        p1 = time.perf_counter()
        bar = None
        if progress:
            from ..base.progress import progress_bar

            bar = progress_bar(
                total=study.size,
                initial=sum(m["stop"] - m["start"] for m in done.values()),
                unit="pt",
                unit_scale=True,
                desc=study.name,
            )
        writer = ResultsWriter(run.chunks, plan.schema, run.results, n_chunks=plan.n_chunks)
        next_k = 0

        tables: dict[int, pa.Table] = {}  # computed here or by local workers: no re-read
        handed: dict[int, Path] = {}  # their Arrow IPC files, deleted once appended

        def assemble() -> None:  # append every finished chunk whose predecessors are done
            nonlocal next_k
            while next_k < plan.n_chunks and next_k in manifests:
                writer.append(manifests[next_k], table=tables.pop(next_k, None))
                if next_k in handed:
                    _unlink_quietly(handed.pop(next_k))
                next_k += 1

        try:
            assemble()
            for m in _execute(plan, pending, jobs, backend, scheduler):
                if "_table" in m or "_arrow" in m:
                    m = dict(m)
                    if "_table" in m:
                        tables[m["chunk"]] = m.pop("_table")
                    else:
                        handed[m["chunk"]] = path = Path(m.pop("_arrow"))
                        tables[m["chunk"]] = _read_handoff(path)
                manifests[m["chunk"]] = m
                if bar is not None:
                    bar.update(m["stop"] - m["start"])
                assemble()
            p2 = time.perf_counter()
            assemble()
            if next_k != plan.n_chunks:  # pragma: no cover - a backend that drops tasks
                raise RunError(f"{run.root}: chunk {next_k} was not computed")
            rows = writer.commit()
        except _RemoteConfigError as exc:
            writer.abort()
            raise _rebuild_config_error(exc) from None
        except BaseException:
            writer.abort()
            raise
        finally:
            tables.clear()
            for path in handed.values():
                _unlink_quietly(path)
            if bar is not None:
                bar.close()
        ordered = [manifests[k] for k in range(plan.n_chunks)]
        p3 = time.perf_counter()
        designs = _export_designs(study, run, ordered)
        p4 = time.perf_counter()
        computed = [manifests[k] for k in pending]
        counts = {
            arch: {s: sum(m["status"][arch].get(s, 0) for m in ordered) for s in _STATUSES}
            for arch in study.compare
        }
        errors = [e for m in ordered for e in m.get("errors", [])][:5]
        n_computed = sum(m["stop"] - m["start"] for m in computed)

        def total(key: str) -> float:
            return float(sum(m["timings"].get(key, 0.0) for m in computed))

        extra = {
            "run_dir": str(run.root.resolve()),
            "scheduler": scheduler,
            "chunk_size": plan.chunk_size,
            "chunks": plan.n_chunks,
            "chunks_computed": len(pending),
            "chunks_reused": len(done),
            "chunks_rejected": {str(k): why for k, why in list(rejected.items())[:20]},
            "resumed": bool(resume),
            "lock_taken_over": lock.took_over,
            "fingerprint": plan.fingerprint,
            "architectures": list(study.compare),
            "metrics": list(study.metrics),
            "status_counts": counts,
            "first_errors": errors,
            "designs": designs,
            "timings": {
                "setup_s": p1 - p0,
                "chunks_s": p2 - p1,
                "concat_s": p3 - p2,
                "assemble_s": writer.seconds,
                "designs_s": p4 - p3,
                "worker_core_s": total("core_s"),
                "worker_write_s": total("write_s"),
                "worker_total_s": total("total_s"),
                "worker_core_cpu_s": total("core_cpu_s"),
                "worker_write_cpu_s": total("write_cpu_s"),
                "worker_total_cpu_s": total("total_cpu_s"),
                "worker_import_cpu_s": total("import_cpu_s"),
            },
        }
        from .provenance import collect

        prov = collect(
            study,
            start=t_start,
            end=time.time(),
            points=study.size,
            rows=rows,
            points_computed=n_computed,
            jobs=jobs,
            backend=resolved_backend(backend, jobs),
            extra=extra,
        )
        write_json_atomic(run.root / "provenance.json", prov)
        n_err = sum(c["error"] for c in counts.values())
        if n_err:
            print(
                f"vacts: warning: {n_err} results rows have status 'error' "
                f"(first: {errors[0] if errors else '?'})",
                file=sys.stderr,
            )
        if report:
            _maybe_report(run.root, jobs)
    return run.root
