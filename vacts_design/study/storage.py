"""Run directories on disk: atomic writes, chunk files with manifests, the run lock.

Layout (``docs/STUDIES.md``)::

    DIR/study.yaml  system.yaml  provenance.json  results.parquet  run.lock
    DIR/chunks/chunk-NNNNNN.parquet  chunk-NNNNNN.json
    DIR/designs/LABEL-ARCH.json      DIR/meshes/LABEL-ARCH.ply|.glb   DIR/figures/...

Guarantees
----------
- Every file is written to a temporary file in its final directory and moved into place with
  :func:`os.replace`: a reader, or a run killed at any instant, sees either the old file or
  the complete new one.  The run's own files (results, provenance, resolved configs, the lock)
  are also ``fsync``-ed, and so is their directory, before they count as written.  Chunks and
  their manifests are not (two ``fsync`` pairs per chunk were a third of a small chunk's
  storing time): they survive a killed process all the same (the page cache outlives it),
  and after a power cut or kernel crash a chunk whose bytes did not reach the disk fails its
  sha256 check on ``--resume`` and is recomputed.
- A chunk is *finished* when its manifest ``chunk-NNNNNN.json`` exists, names the run's
  fingerprint and matches its Parquet file (byte count, row count, sha256).  Resume
  re-verifies every finished chunk and recomputes any that is missing, truncated, corrupted
  or from another study.
- ``results.parquet`` is streamed from the chunk files (:class:`ResultsWriter`, a
  :class:`pyarrow.parquet.ParquetWriter`; one chunk in memory at a time, its sha256 checked
  again) and committed atomically once every chunk is in.
- ``run.lock`` (``O_CREAT | O_EXCL``, holding pid and hostname) refuses a second concurrent
  run into the same directory; a lock left by a dead process of this host is taken over only
  when resuming.
- Nothing is ever written outside the run directory: sub-directories that are symbolic links,
  and an existing non-empty directory that is not a run directory, are refused.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import re
import socket
import time
from collections.abc import Iterable, Iterator, Mapping
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq

from ..base.errors import ConfigError, RunError
from ..config.units import column_unit

__all__ = [
    "CHUNK_FORMAT",
    "ResultsWriter",
    "RunDirectory",
    "RunLock",
    "arrow_system_allocator",
    "chunk_name",
    "concat_chunks",
    "parquet_options",
    "read_chunk_manifest",
    "resolve_run_dir",
    "verify_chunk",
    "with_units",
    "write_atomic",
    "write_chunk",
    "write_json_atomic",
]

#: Version of the chunk manifest format.
CHUNK_FORMAT = 1
#: Parquet compression of chunks and results.
COMPRESSION = "snappy"
_SLUG = re.compile(r"^[a-z0-9][a-z0-9_.-]*$")
_RUN_MARKERS = ("study.yaml", "chunks", "run.lock", "results.parquet", "provenance.json")


@contextlib.contextmanager
def arrow_system_allocator() -> Iterator[None]:
    """Arrow allocates from the C library's ``malloc`` while the block runs (pyarrow's
    default pool again afterwards).

    The pool pyarrow's wheels default to (mimalloc) made a one-process ``vacts run`` of 10^6
    points ~17 % slower on the benchmark machine: the Parquet encoding of chunks ~20 %, and,
    its allocations interleaved with numpy's, the numpy core of the chunks too
    (``benchmarks/README.md``).  The runner and its chunk jobs run inside this block.
    """
    previous = pa.default_memory_pool()
    pa.set_memory_pool(pa.system_memory_pool())
    try:
        yield
    finally:
        pa.set_memory_pool(previous)


# --------------------------------------------------------------------------------------
# atomic writes
# --------------------------------------------------------------------------------------
def _fsync_dir(directory: Path) -> None:
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:  # pragma: no cover - platforms without directory fds
        return
    try:
        os.fsync(fd)
    except OSError:  # pragma: no cover
        pass
    finally:
        os.close(fd)


def write_atomic(path: str | os.PathLike, data: bytes, *, durable: bool = True) -> None:
    """Write ``data`` to ``path`` atomically (temporary file, :func:`os.replace`); with
    ``durable`` (default) the file is ``fsync``-ed before and its directory after the move."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
    try:
        view = memoryview(data)
        while view:
            n = os.write(fd, view)
            view = view[n:]
        if durable:
            os.fsync(fd)
    except BaseException:
        os.close(fd)
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    os.close(fd)
    os.replace(tmp, path)
    if durable:
        _fsync_dir(path.parent)


def _json_default(x: Any) -> Any:
    import numpy as np

    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, Path):
        return str(x)
    raise TypeError(f"not JSON serializable: {type(x).__name__}")


def _finite(x: Any) -> Any:
    """NaN/inf → None, recursively (JSON has no NaN)."""
    if isinstance(x, float):
        return x if x == x and x not in (float("inf"), float("-inf")) else None
    if isinstance(x, Mapping):
        return {k: _finite(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_finite(v) for v in x]
    return x


def json_bytes(data: Any) -> bytes:
    """Strict JSON (NaN and inf become null), indented, UTF-8."""
    import numpy as np

    def plain(x: Any) -> Any:
        if isinstance(x, np.ndarray):
            return plain(x.tolist())
        if isinstance(x, np.generic):
            return plain(x.item())
        if isinstance(x, Mapping):
            return {str(k): plain(v) for k, v in x.items()}
        if isinstance(x, list | tuple):
            return [plain(v) for v in x]
        return x

    text = json.dumps(_finite(plain(data)), indent=2, allow_nan=False, default=_json_default)
    return (text + "\n").encode("utf-8")


def write_json_atomic(path: str | os.PathLike, data: Any, *, durable: bool = True) -> None:
    """Write ``data`` as strict JSON, atomically (see :func:`write_atomic`)."""
    write_atomic(path, json_bytes(data), durable=durable)


# --------------------------------------------------------------------------------------
# run directory
# --------------------------------------------------------------------------------------
def resolve_run_dir(out: str | os.PathLike | None, name: str, *, base: str = "results") -> Path:
    """The run directory: ``out`` if given, else ``results/<name>`` (``name`` must be a slug)."""
    if not isinstance(name, str) or not _SLUG.match(name) or len(name) > 100:
        raise RunError(
            f"study name {name!r} is not a safe slug [a-z0-9][a-z0-9_.-]*: refusing to use it "
            "as a directory name"
        )
    if out is None:
        return Path(base) / name
    if not isinstance(out, str | os.PathLike) or not os.fspath(out).strip():
        raise RunError(f"--out: expected a directory name, got {out!r}")
    return Path(out)


class RunDirectory:
    """The files of one run directory (nothing is written outside :attr:`root`)."""

    SUBDIRS = ("chunks", "designs", "meshes", "figures")

    def __init__(self, root: str | os.PathLike):
        self.root = Path(root)

    # paths
    @property
    def chunks(self) -> Path:
        return self.root / "chunks"

    @property
    def designs(self) -> Path:
        return self.root / "designs"

    @property
    def meshes(self) -> Path:
        return self.root / "meshes"

    @property
    def figures(self) -> Path:
        return self.root / "figures"

    @property
    def results(self) -> Path:
        return self.root / "results.parquet"

    @property
    def lock_path(self) -> Path:
        return self.root / "run.lock"

    def is_run_directory(self) -> bool:
        return any((self.root / m).exists() for m in _RUN_MARKERS)

    def create(self, study: str | None = None) -> None:
        """Create the directory (and parents); refuse a file, a non-empty directory that is
        not a vacts run directory (so ``--out ~`` cannot litter a home directory), and a run
        directory of another study than ``study`` (its ``study.yaml`` names another: a run
        is replaced only by a run of the same study)."""
        root = self.root
        if root.exists() and not root.is_dir():
            raise RunError(f"{root}: exists and is not a directory")
        if root.is_dir():
            try:
                nonempty = any(root.iterdir())
            except OSError as exc:
                raise RunError(f"{root}: cannot list the run directory ({exc.strerror})") from None
            if nonempty and not self.is_run_directory():
                raise RunError(
                    f"{root}: exists, is not empty and is not a vacts run directory "
                    "(refusing to write into it; choose another --out)"
                )
            other = self.study_name() if nonempty and study is not None else None
            if other is not None and other != study:
                raise RunError(
                    f"{root}: holds the run of study {other!r}, not of {study!r} (refusing "
                    "to replace it; choose another --out, or delete the directory)"
                )
        try:
            root.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise RunError(f"{root}: cannot create the run directory ({exc.strerror})") from None

    def study_name(self) -> str | None:
        """The ``name`` of the study whose run this directory holds (its ``study.yaml``), or
        None when there is none or it cannot be read."""
        from ..config.yamlio import load_yaml

        path = self.root / "study.yaml"
        if not path.is_file():
            return None
        try:
            doc = load_yaml(path)
        except ConfigError:
            return None
        name = doc.get("name") if isinstance(doc, dict) else None
        return name if isinstance(name, str) else None

    def make_subdirs(self) -> None:
        """Create ``chunks/``, ``designs/``, ``meshes/``, ``figures/``; refuse symlinks."""
        for name in self.SUBDIRS:
            p = self.root / name
            if p.is_symlink():
                raise RunError(f"{p}: is a symbolic link (refusing to write outside {self.root})")
            if p.exists() and not p.is_dir():
                raise RunError(f"{p}: exists and is not a directory")
            p.mkdir(exist_ok=True)
        for name in ("study.yaml", "system.yaml", "provenance.json", "results.parquet"):
            p = self.root / name
            if p.is_dir() and not p.is_symlink():
                raise RunError(f"{p}: is a directory (expected a file of the run)")

    def clean(self, *, keep_chunks: bool) -> None:
        """Remove what a new run replaces: temporary files, ``results.parquet`` and
        ``provenance.json`` (written again at the end), exported designs and meshes, and
        (unless ``keep_chunks``) every chunk file."""
        for d in (self.root, self.chunks, self.designs, self.meshes):
            if not d.is_dir():
                continue
            for p in d.iterdir():
                if p.name.startswith(".") and ".tmp-" in p.name:
                    _unlink(p)
        _unlink(self.results)
        _unlink(self.root / "provenance.json")
        for d, patterns in ((self.designs, ("*.json",)), (self.meshes, ("*.ply", "*.glb"))):
            for pat in patterns:
                for p in d.glob(pat):
                    _unlink(p)
        if not keep_chunks:
            for pat in ("chunk-*.parquet", "chunk-*.json"):
                for p in self.chunks.glob(pat):
                    _unlink(p)


def _unlink(p: Path) -> None:
    with contextlib.suppress(FileNotFoundError, IsADirectoryError, PermissionError):
        if p.is_file() or p.is_symlink():
            p.unlink()


# --------------------------------------------------------------------------------------
# lock
# --------------------------------------------------------------------------------------
def _pid_alive(pid: int) -> bool:
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    except OSError:  # pragma: no cover
        return True
    try:  # a zombie (killed, not yet reaped) is dead for our purposes
        with open(f"/proc/{pid}/stat", encoding="ascii", errors="replace") as fh:
            state = fh.read().rsplit(")", 1)[-1].split()[0]
        return state not in ("Z", "X")
    except (OSError, IndexError):
        return True


class RunLock:
    """``run.lock`` of a run directory (context manager).

    Parameters
    ----------
    path : Path
        The lock file.
    takeover : bool
        Take over a lock whose process is dead (same host only); otherwise such a lock is
        refused with a hint to ``--resume``.
    """

    def __init__(self, path: str | os.PathLike, *, takeover: bool = False):
        self.path = Path(path)
        self.takeover = takeover
        self.host = socket.gethostname()
        self.pid = os.getpid()
        self._held = False
        self.took_over: dict | None = None

    def _create(self) -> bool:
        try:
            fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
        except FileExistsError:
            return False
        info = {
            "pid": self.pid,
            "hostname": self.host,
            "started": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        }
        try:
            os.write(fd, json.dumps(info).encode())
            os.fsync(fd)
        finally:
            os.close(fd)
        return True

    def _holder(self) -> dict | None:
        try:
            text = self.path.read_text(encoding="utf-8", errors="replace")
            info = json.loads(text)
            return info if isinstance(info, dict) else {}
        except FileNotFoundError:
            return None
        except (OSError, ValueError):
            return {}

    def acquire(self) -> RunLock:
        for _ in range(3):
            if self._create():
                self._held = True
                return self
            info = self._holder()
            if info is None:  # removed in between: try again
                continue
            pid = info.get("pid")
            host = info.get("hostname")
            who = f"pid {pid} on {host}" if pid else "an unknown process (unreadable lock)"
            dead = (
                isinstance(pid, int)
                and host == self.host
                and pid != self.pid
                and not _pid_alive(pid)
            )
            if not dead:
                raise RunError(
                    f"{self.path.parent}: another run is writing this directory ({who}; "
                    f"lock {self.path}); wait for it or choose another --out"
                )
            if not self.takeover:
                raise RunError(
                    f"{self.path.parent}: a stale lock from a dead run ({who}); rerun with "
                    "--resume to take it over and continue that run"
                )
            stale = self.path.with_name(f".run.lock.stale-{self.pid}")
            try:
                os.rename(self.path, stale)
            except FileNotFoundError:
                continue
            _unlink(stale)
            self.took_over = info
        raise RunError(f"{self.path.parent}: could not take the run lock {self.path}")

    def release(self) -> None:
        if not self._held:
            return
        info = self._holder()
        if info and info.get("pid") == self.pid and info.get("hostname") == self.host:
            _unlink(self.path)
        self._held = False

    def __enter__(self) -> RunLock:
        return self.acquire()

    def __exit__(self, *exc: object) -> None:
        self.release()


# --------------------------------------------------------------------------------------
# chunks
# --------------------------------------------------------------------------------------
def chunk_name(index: int, n_chunks: int) -> str:
    """``chunk-NNNNNN`` (at least 6 digits, more for very many chunks)."""
    width = max(6, len(str(max(n_chunks - 1, 0))))
    return f"chunk-{index:0{width}d}"


def parquet_options(schema: pa.Schema) -> dict[str, Any]:
    """Writer options for a results schema: Parquet dictionary encoding only for the columns
    with few distinct values (dictionary-typed strings, and the columns the schema metadata
    ``vacts.dictionary`` lists, i.e. the sweep axes), and min/max statistics only for
    ``point`` and the numeric ones of those (what a reader filters row groups by).
    Dictionary-encoding every float metric column would triple the writing time; statistics
    of the dictionary-typed text columns (status, reason, limits) were a quarter of it.

    ``point`` (integers, ascending) is delta-encoded (``DELTA_BINARY_PACKED``): 10^6 points
    take 9 KB instead of 4 MB, are written 3x and read 13x faster (a report reads it to
    name the designs of its tables)."""
    listed = set(json.loads((schema.metadata or {}).get(b"vacts.dictionary", b"[]")))
    names = [f.name for f in schema if pa.types.is_dictionary(f.type) or f.name in listed]
    is_number = (pa.types.is_integer, pa.types.is_floating)
    numeric = {f.name for f in schema if any(t(f.type) for t in is_number)}
    stats = [n for n in ("point", *names) if n in numeric]
    delta = [
        f.name for f in schema if f.name == "point" and pa.types.is_integer(f.type)
    ]  # fmt: skip
    out: dict[str, Any] = {
        "compression": COMPRESSION,
        "use_dictionary": [n for n in names if n not in delta] or False,
        "write_statistics": stats or False,
    }
    if delta:
        out["column_encoding"] = dict.fromkeys(delta, "DELTA_BINARY_PACKED")
    return out


def with_units(schema: pa.Schema) -> pa.Schema:
    """``schema`` with the unit of every numeric column as its field metadata ``unit``
    (:func:`~vacts_design.config.units.column_unit`: ``m``, ``deg``, ``N`` …; ``1`` for a
    dimensionless quantity); text, flags, counts and indices get none.  A reader finds it
    with ``pyarrow.parquet.read_schema(path).field(name).metadata[b"unit"]``."""
    is_number = (pa.types.is_floating, pa.types.is_integer)
    fields = []
    for f in schema:
        unit = column_unit(f.name) if any(t(f.type) for t in is_number) else None
        if unit is not None:
            meta: dict[bytes | str, bytes | str] = {b"unit": unit.encode()}
            for k, v in (f.metadata or {}).items():
                meta.setdefault(k, v)
            f = f.with_metadata(meta)
        fields.append(f)
    table_meta: dict[bytes | str, bytes | str] = {}
    for k, v in (schema.metadata or {}).items():
        table_meta[k] = v
    return pa.schema(fields, metadata=table_meta or None)


def table_bytes(table: pa.Table) -> bytes:
    """A Parquet file of ``table`` in memory (deterministic for equal tables)."""
    sink = pa.BufferOutputStream()
    pq.write_table(table, sink, **parquet_options(table.schema))
    return sink.getvalue().to_pybytes()


def write_chunk(
    chunks_dir: str | os.PathLike,
    index: int,
    n_chunks: int,
    table: pa.Table,
    meta: Mapping[str, Any],
) -> dict:
    """Write chunk ``index`` (Parquet, then its manifest, both atomically, neither
    ``fsync``-ed: the sha256 in the manifest is what resume trusts); return the manifest:
    ``meta`` plus format, chunk, file, rows, bytes and sha256."""
    chunks_dir = Path(chunks_dir)
    name = chunk_name(index, n_chunks)
    data = table_bytes(table)
    write_atomic(chunks_dir / f"{name}.parquet", data, durable=False)
    manifest = {
        "format": CHUNK_FORMAT,
        "chunk": int(index),
        "file": f"{name}.parquet",
        "rows": int(table.num_rows),
        "bytes": len(data),
        "sha256": hashlib.sha256(data).hexdigest(),
        **meta,
    }
    manifest["manifest_sha256"] = manifest_digest(manifest)
    write_json_atomic(chunks_dir / f"{name}.json", manifest, durable=False)
    return manifest


def manifest_digest(manifest: Mapping[str, Any]) -> str:
    """sha256 of a manifest's own content (every key but ``manifest_sha256``), so that its
    metadata (best designs, status counts, timings) is verified like the chunk data."""
    body = {k: v for k, v in manifest.items() if k != "manifest_sha256"}
    return hashlib.sha256(json.dumps(body, sort_keys=True).encode()).hexdigest()


def read_chunk_manifest(chunks_dir: str | os.PathLike, index: int, n_chunks: int) -> dict | None:
    """The manifest of chunk ``index``, or None if missing or unreadable."""
    p = Path(chunks_dir) / f"{chunk_name(index, n_chunks)}.json"
    try:
        data = json.loads(p.read_bytes())
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


def _sha256_file(path: Path) -> tuple[str, int]:
    h = hashlib.sha256()
    n = 0
    with open(path, "rb") as fh:
        while block := fh.read(1 << 20):
            h.update(block)
            n += len(block)
    return h.hexdigest(), n


def verify_chunk(
    chunks_dir: str | os.PathLike, index: int, n_chunks: int, expect: Mapping[str, Any]
) -> tuple[dict | None, str]:
    """Check finished chunk ``index``: ``(manifest, '')`` if it is complete and matches
    ``expect`` (keys such as fingerprint, start, stop, rows), else ``(None, why)``."""
    manifest = read_chunk_manifest(chunks_dir, index, n_chunks)
    if manifest is None:
        return None, "no manifest"
    if manifest.get("format") != CHUNK_FORMAT or manifest.get("chunk") != index:
        return None, "manifest of another format or chunk"
    if manifest.get("manifest_sha256") != manifest_digest(manifest):
        return None, "manifest content differs from its sha256 (corrupted)"
    for key, value in expect.items():
        if manifest.get(key) != value:
            return None, f"manifest {key} differs (another study or chunk size)"
    path = Path(chunks_dir) / f"{chunk_name(index, n_chunks)}.parquet"
    if manifest.get("file") != path.name:
        return None, "manifest names another file"
    try:
        digest, size = _sha256_file(path)
    except OSError:
        return None, "chunk file missing"
    if size != manifest.get("bytes"):
        return None, f"chunk file has {size} bytes, manifest says {manifest.get('bytes')}"
    if digest != manifest.get("sha256"):
        return None, "chunk file sha256 differs from its manifest (corrupted)"
    return manifest, ""


class ResultsWriter:
    """Streams chunk files, in grid order, into one Parquet file, committed atomically.

    :meth:`append` reads one chunk (checking its sha256 against the manifest), and writes it
    as a row group of a temporary file; :meth:`commit` fsyncs it and moves it to ``out``;
    :meth:`abort` removes it.  The runner appends chunks as soon as they and all their
    predecessors are finished, so assembling the results overlaps the computation.

    A study of one chunk (``n_chunks=1``) needs no second encoding: its results file is the
    chunk file's bytes (the same table, schema and writer options), checked and copied.
    """

    def __init__(
        self,
        chunks_dir: str | os.PathLike,
        schema: pa.Schema,
        out: str | os.PathLike,
        *,
        n_chunks: int | None = None,
    ):
        self.chunks_dir = Path(chunks_dir)
        self.schema = schema
        self.out = Path(out)
        self.tmp = self.out.with_name(f".{self.out.name}.tmp-{os.getpid()}")
        self.rows = 0
        self.seconds = 0.0
        self._single = n_chunks == 1
        self._copy: bytes | None = None  # the one chunk's file, for a one-chunk study
        if not self._single:
            self._fh = open(self.tmp, "wb")  # closed by commit() or abort()
            self._writer = pq.ParquetWriter(self._fh, schema, **parquet_options(schema))

    def _read(self, manifest: Mapping[str, Any]) -> bytes:
        path = self.chunks_dir / manifest["file"]
        data = path.read_bytes()
        if hashlib.sha256(data).hexdigest() != manifest["sha256"]:
            raise RunError(
                f"{path}: changed while the results were assembled (sha256 differs); "
                "rerun with --resume"
            )
        return data

    def append(self, manifest: Mapping[str, Any], table: pa.Table | None = None) -> None:
        """Append a chunk: read from its file (and checked), or ``table`` when the caller
        holds the table that was just written to that file."""
        t0 = time.perf_counter()
        if table is not None and table.num_rows != manifest["rows"]:
            raise RunError(f"chunk {manifest['chunk']}: table and manifest disagree")
        if self._single:
            if self._copy is not None:
                raise RunError(f"{self.out}: a second chunk for a study of one chunk")
            self._copy = self._read(manifest)
            self.rows = int(manifest["rows"])
        elif table is not None:
            self._write(table)
        else:
            # ParquetFile.read, not read_table: the latter imports pyarrow.dataset and pandas
            # (0.2 s in the parent process of every run)
            data = self._read(manifest)
            self._write(pq.ParquetFile(pa.BufferReader(data)).read(use_threads=False))
        self.seconds += time.perf_counter() - t0

    def _write(self, table: pa.Table) -> None:
        if not table.schema.equals(self.schema):
            table = table.cast(self.schema)
        self._writer.write_table(table)
        self.rows += table.num_rows

    def commit(self) -> int:
        t0 = time.perf_counter()
        try:
            if self._single:
                if self._copy is None:
                    raise RunError(f"{self.out}: the study's one chunk was never appended")
                write_atomic(self.out, self._copy)
            else:
                self._writer.close()
                self._fh.flush()
                os.fsync(self._fh.fileno())
                self._fh.close()
                os.replace(self.tmp, self.out)
                _fsync_dir(self.out.parent)
        except BaseException:
            self.abort()
            raise
        self.seconds += time.perf_counter() - t0
        return self.rows

    def abort(self) -> None:
        if self._single:
            self._copy = None
            return
        with contextlib.suppress(Exception):
            self._writer.close()
        with contextlib.suppress(Exception):
            self._fh.close()
        _unlink(self.tmp)


def concat_chunks(
    chunks_dir: str | os.PathLike,
    manifests: Iterable[Mapping[str, Any]],
    schema: pa.Schema,
    out: str | os.PathLike,
) -> int:
    """Stream the chunk files (in the given order) into one Parquet file ``out``
    (atomically); each chunk's sha256 is checked again as it is read.  Returns the rows."""
    writer = ResultsWriter(chunks_dir, schema, out)
    try:
        for m in manifests:
            writer.append(m)
    except BaseException:
        writer.abort()
        raise
    return writer.commit()
