"""The results table of a run, read column by column and aggregated on integer codes.

A report of 10^7 designs must cost what it shows, not what the run stored: :class:`Columns`
reads from ``results.parquet`` only the columns a figure or a table asks for
(``pq.read_table(columns=[...])``), keeps text columns (``architecture``, ``status``,
``reason``, ``limit_hi[i]``) as integer codes into their labels
(:class:`~vacts_design.base.coded.Coded`, never one Python string per row) and gives each
sweep axis as integer grid codes into its sorted values.  :func:`reduce_groups` reduces a
metric over groups of rows (the best design per x of a line plot, per cell of a heatmap)
with ``numpy.ufunc.at`` / ``bincount`` and returns the row of each group's best design (the
argmax designs a report lists).

The same class wraps an in-memory mapping ``column -> 1-D array`` (tests, library callers), so
figures take either.

*Admissible* rows are the rows a reduction may pick: every row whose ``status`` is not
``excluded`` (rows that break a study's constraints keep their numbers but are never "the best
design"); infeasible rows (γ < 0) stay: a negative margin is information.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any, cast

import numpy as np
from numpy.typing import NDArray

from ..base.coded import Coded
from ..base.errors import RunError

__all__ = [
    "EXCLUDED",
    "REDUCTIONS",
    "Columns",
    "Grid",
    "as_columns",
    "dense_codes",
    "reduce_groups",
]

#: The status of rows that break a study's constraints (never picked by a reduction).
EXCLUDED = "excluded"

#: Cells (rows x columns) :meth:`Columns.prefetch` reads in one call (~64 MB of float64).
READ_TOGETHER = 1 << 23

#: Reductions over the hidden axes of a figure.
REDUCTIONS = ("max", "min", "mean", "slice")


class Grid:
    """A sweep axis as integer codes: ``values[codes]`` are the rows' values.

    ``values`` are sorted (numbers) or sorted text; a vector leaf (several columns) has one
    tuple per value, sorted lexicographically.
    """

    __slots__ = ("codes", "values")
    codes: NDArray[np.integer]

    def __init__(self, codes: NDArray[np.integer], values: list[Any]):
        self.codes = codes
        self.values = values

    def __len__(self) -> int:
        return len(self.values)


def _sorted_codes(codes: NDArray, labels: Sequence[Any]) -> tuple[NDArray[np.int32], list[Any]]:
    """Codes into sorted labels (the order of the first occurrence is not deterministic)."""
    order = sorted(range(len(labels)), key=lambda i: labels[i])
    rank = np.empty(len(labels), np.int32)
    rank[np.asarray(order, dtype=np.int64)] = np.arange(len(labels), dtype=np.int32)
    sorted_codes = rank[codes] if len(labels) else np.zeros(len(codes), np.int32)
    return sorted_codes, [labels[i] for i in order]


_NUMPY_OF = {
    "double": np.float64,
    "float": np.float32,
    "int64": np.int64,
    "int32": np.int32,
    "int16": np.int16,
    "int8": np.int8,
    "uint32": np.uint32,
    "uint8": np.uint8,
}


def _numpy(arr: Any) -> NDArray:
    """An Arrow array (or chunked array) of numbers as numpy, from its data buffer.

    ``Array.to_numpy`` imports pandas on first use (~0.8 s of a report); a primitive array
    without nulls is its buffer, one with nulls a float64 copy with NaN at the nulls."""
    import pyarrow as pa

    if isinstance(arr, pa.ChunkedArray):
        parts = [_numpy(c) for c in arr.chunks]
        if not parts:
            return np.empty(0, _NUMPY_OF.get(str(arr.type), np.float64))
        return parts[0] if len(parts) == 1 else np.concatenate(parts)
    dtype = _NUMPY_OF.get(str(arr.type))
    if dtype is None:
        return np.asarray(arr.to_numpy(zero_copy_only=False))
    validity, buf = arr.buffers()[:2]
    n, first = len(arr), arr.offset
    values = np.frombuffer(buf, dtype=dtype, count=n, offset=first * np.dtype(dtype).itemsize)
    if not arr.null_count:
        return values
    # nulls as NaN (what to_numpy gives, here without pandas): the validity bitmap's bits
    out = values.astype(np.float64)
    out[~bitmap(validity, first, n)] = np.nan
    return out


def bitmap(buf: Any, offset: int, n: int) -> NDArray[np.bool_]:
    """Bits ``offset .. offset + n`` of an Arrow bitmap buffer (validity, booleans)."""
    bits = np.unpackbits(np.frombuffer(buf, np.uint8), bitorder="little")
    return bits[offset : offset + n].astype(bool)


def _py(v: Any) -> Any:
    return v.item() if isinstance(v, np.generic) else v


class Columns(Mapping[str, Any]):
    """Columns of a results table, read on demand and cached.

    ``Columns(path)`` reads ``results.parquet`` lazily; ``Columns(mapping)`` wraps arrays.
    As a mapping it gives numpy arrays (text as ``object``: only for small tables or single
    rows, see :meth:`value`); the aggregating code uses :meth:`numeric`, :meth:`coded` and
    :meth:`grid`.
    """

    def __init__(self, source: str | Path | Mapping[str, Any]):
        self._arrays: dict[str, Any] = {}
        self._coded: dict[str, Coded] = {}
        self._grids: dict[str, Grid] = {}
        self._numeric: dict[str, NDArray[np.float64]] = {}
        #: results of aggregations over the whole table, cached by their users
        self.memo: dict[str, Any] = {}
        self.path: Path | None = None
        if isinstance(source, Mapping):
            self._mem = {k: np.asarray(v) for k, v in source.items()}
            self.names = list(self._mem)
            self.rows = len(next(iter(self._mem.values()))) if self._mem else 0
            self._types: dict[str, str] = {
                k: ("s" if v.dtype.kind in "OUS" else "n") for k, v in self._mem.items()
            }
            #: integer columns (``point``): :meth:`value` gives their cells as ints
            self._ints: set[str] = {k for k, v in self._mem.items() if v.dtype.kind in "iu"}
            return
        import pyarrow.parquet as pq

        self.path = Path(source)
        self._mem = {}
        try:
            self._file = pf = pq.ParquetFile(self.path)
            schema = pf.schema_arrow
        except Exception as exc:  # pyarrow raises several types for a bad file
            raise RunError(f"{self.path}: cannot read the results table: {exc}") from exc
        import pyarrow as pa

        self.names = list(schema.names)
        self.rows = int(pf.metadata.num_rows)
        self._types = {}
        self._ints = set()
        for f in schema:
            t = f.type
            text = pa.types.is_dictionary(t) or pa.types.is_string(t) or pa.types.is_large_string(t)
            self._types[f.name] = "s" if text else "n"
            if pa.types.is_integer(t):
                self._ints.add(f.name)

    # -- the mapping interface -----------------------------------------------------------
    def __getitem__(self, name: str) -> NDArray:
        if name not in self._types:
            raise KeyError(name)
        if name in self._mem:
            return self._mem[name]
        if self.is_text(name):
            return np.asarray(self.coded(name))
        return self.numeric(name)

    def __contains__(self, name: object) -> bool:
        return name in self._types

    def keys(self) -> list[str]:  # type: ignore[override]  # a list: figures index it
        return list(self.names)

    def __iter__(self) -> Iterator[str]:
        return iter(self.names)

    def __len__(self) -> int:
        return len(self.names)

    def is_text(self, name: str) -> bool:
        return self._types.get(name) == "s"

    # -- reading -------------------------------------------------------------------------
    def _read(self, names: Iterable[str]) -> None:
        want = [n for n in names if n not in self._arrays and n not in self._mem]
        if not want or self.path is None:
            return
        import pyarrow as pa

        previous = pa.default_memory_pool()
        # the C library's malloc: the buffers of a decoded column go back for the next one
        # (pyarrow's default pool keeps ~50 % more of a 10^7-row table resident)
        pa.set_memory_pool(pa.system_memory_pool())
        try:  # ParquetFile.read: no pyarrow.dataset (0.5 s of imports for read_table)
            table = self._file.read(columns=want)
        except Exception as exc:  # pyarrow raises several types for a bad file
            raise RunError(f"{self.path}: cannot read the results table: {exc}") from exc
        finally:
            pa.set_memory_pool(previous)
        for n in want:
            self._arrays[n] = table.column(n)

    def prefetch(self, names: Iterable[str]) -> None:
        """Read and decode these columns (those that exist).  Up to :data:`READ_TOGETHER`
        cells in one read (pyarrow decodes the columns on its threads); beyond, one column
        at a time: the Arrow buffers of a column are freed before the next is read (peak
        memory of 10^7 rows)."""
        todo = [
            n
            for n in dict.fromkeys(names)
            if n in self._types and n not in self._mem
            and n not in self._numeric and n not in self._coded
        ]  # fmt: skip
        if len(todo) > 1 and self.rows * len(todo) <= READ_TOGETHER:
            self._read(todo)
        for n in todo:
            if self.is_text(n):
                self.coded(n)
            else:
                self.numeric(n)

    def numeric(self, name: str) -> NDArray[np.float64]:
        """A numeric column as float64 (nulls as NaN)."""
        if name in self._numeric:
            return self._numeric[name]
        if name in self._mem:
            out = np.asarray(self._mem[name], dtype=np.float64)
        else:
            self._read([name])
            col = self._arrays[name]
            if col.null_count and str(col.type) not in _NUMPY_OF:  # (_numpy: NaN at nulls;
                # pyarrow.compute, ~0.05 s of imports, only for other types)
                import pyarrow as pa
                import pyarrow.compute as pc

                col = pc.fill_null(pc.cast(col, pa.float64()), float("nan"))
            out = np.asarray(_numpy(col), dtype=np.float64)
            del col
            self._arrays.pop(name, None)  # one copy of a column in memory, not two
        self._numeric[name] = out
        return out

    def coded(self, name: str) -> Coded:
        """A text column as integer codes into its sorted labels (no string per row)."""
        if name in self._coded:
            return self._coded[name]
        if name in self._mem:
            raw = np.asarray(self._mem[name]).astype(object)
            raw = np.where(raw == None, "", raw)  # noqa: E711  (elementwise)
            labels, inv = np.unique(raw.astype(str), return_inverse=True)
            out = Coded(inv.ravel().astype(np.intp), np.asarray(labels, dtype=object))
        else:
            self._read([name])
            import pyarrow as pa

            col = self._arrays[name]
            if not pa.types.is_dictionary(col.type):  # results.parquet stores dictionaries
                import pyarrow.compute as pc

                col = pc.dictionary_encode(col)
            arr = cast(
                pa.DictionaryArray,
                col.combine_chunks() if isinstance(col, pa.ChunkedArray) else col,
            )
            dictionary = [("" if v is None else str(v)) for v in arr.dictionary.to_pylist()]
            idx = arr.indices
            if idx.null_count:  # a null label: the empty text
                import pyarrow.compute as pc

                dictionary.append("")
                idx = pc.fill_null(idx, pa.scalar(len(dictionary) - 1, idx.type))
            codes = _numpy(idx)  # the indices' buffer (int32), no copy
            # equal labels of several chunks' dictionaries become one code
            uniq = sorted(set(dictionary))
            pos = {v: i for i, v in enumerate(uniq)}
            remap = np.asarray([pos[v] for v in dictionary], dtype=np.int32)
            # int32 codes: half the memory of intp for 10^7 rows (numpy indexes with either);
            # one gather (none when the dictionary is sorted already)
            if len(remap) and not np.array_equal(remap, np.arange(len(remap))):
                small = remap[codes]
            else:
                small = np.array(codes, dtype=np.int32)
            out = Coded(cast(NDArray[np.intp], small), np.asarray(uniq, dtype=object))
            del col, arr, idx, codes
            self._arrays.pop(name, None)
        self._coded[name] = out
        return out

    def _cell(self, name: str, row: int) -> Any:
        md = self._file.metadata
        key = f"cell:{name}"
        groups = self.memo.get("row_groups")
        if groups is None:
            sizes = [md.row_group(i).num_rows for i in range(md.num_row_groups)]
            groups = self.memo["row_groups"] = np.concatenate([[0], np.cumsum(sizes)])
        g = int(np.searchsorted(groups, row, side="right") - 1)
        cache = self.memo.setdefault(key, {})
        if g not in cache and len(cache) >= 8:  # cells all over the file: the column, once
            self.prefetch([name])
            return self.value(name, row)
        if g not in cache:
            try:
                cache[g] = self._file.read_row_group(g, columns=[name]).column(0)
            except Exception as exc:  # pyarrow raises several types for a bad file
                raise RunError(f"{self.path}: cannot read the results table: {exc}") from exc
        v = cache[g][row - int(groups[g])].as_py()
        if self.is_text(name):
            return "" if v is None else str(v)
        return float("nan") if v is None else v

    def labels_of(self, name: str) -> list[str]:
        """The labels of a text column in use, in sorted order."""
        c = self.coded(name)
        used = np.bincount(c.codes, minlength=len(c.labels)) > 0
        return [str(x) for x, u in zip(c.labels, used, strict=True) if u]

    def value(self, name: str, row: int) -> Any:
        """One cell (a Python value); a column not read yet is not read whole for it: the
        row group holding the cell is."""
        loaded = name in self._mem or name in self._coded or name in self._numeric
        if not loaded and self.path is not None and name not in self._arrays:
            return self._cell(name, int(row))
        if self.is_text(name):
            c = self.coded(name)
            return str(c.labels[c.codes[row]])
        v = self.numeric(name)[row]
        if name in self._ints and np.isfinite(v):  # read as float64: exact below 2^53
            return int(v)
        return _py(v)

    def column_grid(self, name: str) -> Grid:
        """Integer codes of one column's values (hash-encoded: no sort of the rows)."""
        if name in self._grids:
            return self._grids[name]
        if self.is_text(name):
            c = self.coded(name)
            used = np.bincount(c.codes, minlength=len(c.labels)) > 0
            remap = (np.cumsum(used) - 1).astype(np.int32)
            grid = Grid(remap[c.codes], [str(x) for x, u in zip(c.labels, used, strict=True) if u])
        elif self.path is None:
            v = self.numeric(name)
            u, inv = np.unique(v, return_inverse=True)
            grid = Grid(inv.ravel().astype(np.int32), [float(x) for x in u])
        else:
            v = self.numeric(name)
            sampled = _sampled_grid(v)
            if sampled is not None:
                self._grids[name] = sampled
                return sampled
            import pyarrow as pa
            import pyarrow.compute as pc

            # a hash table: no sort of the rows
            v = np.ascontiguousarray(v)  # as Arrow without a copy (pa.array imports pandas)
            buf = pa.py_buffer(v)  # type: ignore[arg-type]  # pyarrow-stubs: numpy buffers
            arrow = pa.Array.from_buffers(pa.float64(), len(v), [None, buf])
            enc = cast(pa.DictionaryArray, pc.dictionary_encode(arrow))
            codes = np.asarray(_numpy(enc.indices), dtype=np.int32)
            vals = _numpy(enc.dictionary)
            del enc
            codes, labels = _sorted_codes(codes, [float(x) for x in vals])
            grid = Grid(codes, labels)
        self._grids[name] = grid
        return grid

    def grid(self, columns: Sequence[str]) -> Grid:
        """Codes of a sweep axis stored in ``columns`` (one, or the components of a vector)."""
        if len(columns) == 1:
            return self.column_grid(columns[0])
        key = "\x00".join(columns)
        if key in self._grids:
            return self._grids[key]
        parts = [self.column_grid(c) for c in columns]
        code = np.zeros(self.rows, np.int64)
        size = 1
        for p in parts:
            code = code * max(len(p), 1) + p.codes
            size *= max(len(p), 1)
        dense, old = dense_codes(code, size)
        values = []
        for c in old:  # mixed radix back to the components
            rest, comp = int(c), []
            for p in reversed(parts):
                comp.append(p.values[rest % max(len(p), 1)])
                rest //= max(len(p), 1)
            values.append(tuple(reversed(comp)))
        codes, values = _sorted_codes(dense, values)
        grid = Grid(codes, values)
        self._grids[key] = grid
        return grid

    def admissible(self) -> NDArray[np.bool_]:
        """Rows a reduction may pick: ``status != 'excluded'`` (all rows without a status)."""
        if "status" not in self._types:
            return np.ones(self.rows, bool)
        c = self.coded("status")
        bad = np.flatnonzero(c.labels == EXCLUDED)
        if bad.size == 0:
            return np.ones(self.rows, bool)
        return np.asarray(c.codes) != bad[0]

    def subset(self, rows: NDArray) -> Columns:
        """A small in-memory copy of some rows (every column; for tests and single designs)."""
        return Columns({n: np.asarray(self[n])[rows] for n in self.names})


#: Rows :func:`_sampled_grid` looks at to find the values of a sweep axis.
GRID_SAMPLE = 1 << 14


def _sampled_grid(v: NDArray[np.float64]) -> Grid | None:
    """Codes of a column of few distinct values (a sweep axis) without hashing every row:
    the values are found on a fixed pseudo-random sample of rows, every row is then looked up
    among them and checked bit for bit.  None when a row's value is not among them (a value
    the sample missed, NaN, -0.0 beside 0.0): hash the column instead."""
    n = v.size
    if n <= GRID_SAMPLE:
        return None
    # a multiplicative (Weyl) sequence: spread over the rows, never aligned with a grid's
    # period (a plain stride could see one value of the fastest axis only)
    pick = (np.arange(GRID_SAMPLE, dtype=np.uint64) * np.uint64(0x9E3779B97F4A7C15)) % np.uint64(n)
    cand = unique_sorted(v[pick.astype(np.int64)])
    if cand.size > 4096 or not np.isfinite(cand).all():
        return None
    codes = np.empty(n, np.int32)
    step = (cand[-1] - cand[0]) / (cand.size - 1) if cand.size >= 2 else 0.0
    # in blocks that stay in the cache: no temporaries of the column's size
    x = np.empty(min(n, GRID_BLOCK))
    back = np.empty(min(n, GRID_BLOCK))
    same = np.empty(min(n, GRID_BLOCK), bool)
    bits = cand.view(np.int64)
    for b0 in range(0, n, GRID_BLOCK):
        vb = v[b0 : b0 + GRID_BLOCK]
        k = vb.size
        cb = codes[b0 : b0 + k]
        xb, gb, eq = x[:k], back[:k], same[:k]
        ok = False
        if step > 0:  # evenly spaced values (linspace, range): the code is arithmetic
            np.subtract(vb, cand[0], out=xb)
            xb *= 1.0 / step
            np.rint(xb, out=xb)
            np.clip(xb, 0, cand.size - 1, out=xb)
            with np.errstate(invalid="ignore"):  # NaN: a code of nothing, found out below
                cb[...] = xb
            ok = _equal_bits(bits, cb, vb, gb, eq)
        if not ok:
            cb[...] = np.searchsorted(cand, vb)
            np.minimum(cb, cand.size - 1, out=cb)
            if not _equal_bits(bits, cb, vb, gb, eq):
                return None
    return Grid(codes, [float(x) for x in cand])


#: Rows per block of :func:`_sampled_grid` (its temporaries: two float64 blocks of 512 KiB
#: and a boolean one).
GRID_BLOCK = 1 << 16


def _equal_bits(bits: NDArray, codes: NDArray, v: NDArray, back: NDArray, eq: NDArray) -> bool:
    """Whether the values of ``codes`` (``bits``: the values' int64 views) are ``v`` bit for
    bit (``back``, ``eq``: buffers of v's size)."""
    gathered = back.view(np.int64)
    np.take(bits, codes, out=gathered, mode="wrap")
    np.equal(gathered, v.view(np.int64), out=eq)
    return bool(eq.all())


def unique_sorted(a: NDArray) -> NDArray:
    """The sorted distinct values of ``a`` (``np.unique`` without ``return_*`` imports
    ``numpy.ma``: ~0.03 s of a report)."""
    s = np.sort(a, kind="stable")
    if s.size < 2:
        return s
    keep = np.empty(s.size, bool)
    keep[0] = True
    np.not_equal(s[1:], s[:-1], out=keep[1:])
    return s[keep]


def read_yaml(path: Path) -> dict:
    """A YAML mapping of the run directory (``{}`` when the file does not exist).

    Read with libyaml's safe loader where PyYAML has it (the same documents as
    ``yaml.safe_load``, ~10x faster: a report reads the run's study and system)."""
    import yaml

    if not path.is_file():
        return {}
    loader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
    try:
        data = yaml.load(path.read_text(encoding="utf-8"), Loader=loader)
    except (OSError, yaml.YAMLError, UnicodeDecodeError) as exc:
        raise RunError(f"{path}: cannot read: {' '.join(str(exc).split())}") from exc
    return data if isinstance(data, dict) else {}


def read_json(path: Path) -> dict:
    """A JSON object of the run directory (``{}`` when the file does not exist)."""
    import json

    if not path.is_file():
        return {}
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise RunError(f"{path}: cannot read: {' '.join(str(exc).split())}") from exc
    return data if isinstance(data, dict) else {}


def dense_codes(code: NDArray[np.int64], size: int) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Codes in ``[0, size)`` renumbered ``0, 1, …`` in order: (new codes, old code of each).

    One ``bincount`` (no sort of the rows) while ``size`` is moderate."""
    if size <= 50_000_000:
        present = np.bincount(code, minlength=size) > 0
        remap = np.cumsum(present) - 1
        return remap[code], np.flatnonzero(present)
    u, inv = np.unique(code, return_inverse=True)
    return inv.ravel().astype(np.int64), u


def as_columns(data: Any) -> Columns:
    """``data`` as :class:`Columns` (a mapping of arrays is wrapped, not copied)."""
    return data if isinstance(data, Columns) else Columns(data)


def reduce_groups(
    key: NDArray[np.int64],
    n_groups: int,
    values: NDArray[np.float64],
    how: str,
    rows: NDArray[np.bool_] | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Reduce ``values`` over the rows of each group ``key`` (0 ≤ key < n_groups).

    ``how``: ``max`` / ``min`` (the best design of each group and its row; ties: the first
    row), ``mean`` (the mean, row −1) or ``slice`` (the groups hold one row each: its value;
    several rows: the first).  NaN values (not computable) are skipped; a group without a
    finite value gives NaN and row −1.  ``rows`` restricts the reduction (admissible rows).
    """
    if how not in REDUCTIONS:
        raise ValueError(f"unknown reduction {how!r} (expected one of {', '.join(REDUCTIONS)})")
    n = values.shape[0]
    ok = np.isfinite(values)
    if rows is not None:
        ok &= rows
    idx: NDArray[np.int64] | None = None
    if ok.all():  # no copies of 10^7-row columns when every row counts
        k, v = key, values
    else:
        idx = np.flatnonzero(ok)
        k, v = key[idx], values[idx]
    del ok
    out = np.full(n_groups, np.nan)
    arg = np.full(n_groups, -1, np.int64)
    if v.size == 0:
        return out, arg
    if how == "mean":
        s = np.bincount(k, weights=v, minlength=n_groups)
        c = np.bincount(k, minlength=n_groups)
        with np.errstate(invalid="ignore", divide="ignore"):
            out = np.where(c > 0, s / np.maximum(c, 1), np.nan)
        return out, arg
    if how in ("max", "min"):
        fill = -np.inf if how == "max" else np.inf
        best = np.full(n_groups, fill)
        (np.maximum if how == "max" else np.minimum).at(best, k, v)
        hit = np.flatnonzero(v == best[k])
        first = np.full(n_groups, n, np.int64)
        hit_rows = hit if idx is None else idx[hit]
        np.minimum.at(first, key[hit_rows], hit_rows)
        have = first < n
        out = np.where(have, best, np.nan)
        arg = np.where(have, first, -1)
        return out, arg
    if how == "slice":
        first = np.full(n_groups, n, np.int64)
        np.minimum.at(first, k, np.arange(n) if idx is None else idx)
        have = first < n
        arg = np.where(have, first, -1)
        out = np.where(have, values[np.where(have, first, 0)], np.nan)
        return out, arg
    raise AssertionError(how)  # pragma: no cover - checked above
