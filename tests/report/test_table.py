"""The results table on integer codes: columns on demand, grid codes, reductions (brute force)."""

from __future__ import annotations

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tests.support import ROOT
from vacts_design.base.errors import RunError
from vacts_design.report import table as table_mod
from vacts_design.report.table import Columns, dense_codes, reduce_groups


def _write(tmp_path, table: pa.Table, row_group_size: int | None = None):
    path = tmp_path / "results.parquet"
    pq.write_table(table, path, row_group_size=row_group_size)
    return path


def test_columns_read_only_what_is_asked_and_code_text(tmp_path, monkeypatch):
    status = ["ok", "infeasible", "ok", "excluded", "error", "ok"]
    # two row groups whose dictionaries differ in content and order
    t1 = pa.table(
        {
            "x": [0.3, 0.1, 0.2],
            "status": pa.array(status[:3]).dictionary_encode(),
            "g": [1.0, None, 3.0],
        }
    )
    t2 = pa.table(
        {
            "x": [0.1, 0.3, 0.2],
            "status": pa.array(status[3:]).dictionary_encode(),
            "g": [4.0, 5.0, 6.0],
        }
    )
    path = tmp_path / "results.parquet"
    with pq.ParquetWriter(path, t1.schema) as w:
        w.write_table(t1)
        w.write_table(t2)
    cols = Columns(path)
    assert cols.rows == 6 and list(cols) == ["x", "status", "g"] and "g" in cols
    c = cols.coded("status")
    assert list(c.labels) == sorted(set(status))  # one code per label across row groups
    assert [c.labels[k] for k in c.codes] == status
    assert set(cols._coded) == {"status"} and not cols._numeric  # nothing else read
    g = cols.numeric("g")
    assert np.isnan(g[1]) and g[5] == 6.0
    grid = cols.column_grid("x")
    assert grid.values == [0.1, 0.2, 0.3]
    assert [grid.values[k] for k in grid.codes] == [0.3, 0.1, 0.2, 0.1, 0.3, 0.2]
    np.testing.assert_array_equal(cols.admissible(), [True, True, True, False, True, True])
    # one cell of a column not read yet: from its row group only
    fresh = Columns(path)
    assert fresh.value("status", 4) == "error" and fresh.value("x", 5) == 0.2
    assert not fresh._coded and not fresh._numeric
    # prefetch: one read of every column asked for, or one read per column past the limit
    for limit, reads in ((1 << 23, 1), (6 * 2, 3)):
        monkeypatch.setattr(table_mod, "READ_TOGETHER", limit)
        fresh = Columns(path)
        calls: list = []

        def counted(columns, _read=fresh._file.read, _calls=calls, **kw):
            _calls.append(columns)
            return _read(columns=columns)

        fresh._file.read = counted
        fresh.prefetch(["x", "status", "g", "g", "absent"])
        assert len(calls) == reads
        assert [c.labels[k] for k in fresh.coded("status").codes] == status
        np.testing.assert_array_equal(fresh.numeric("g"), g)
        np.testing.assert_array_equal(fresh.numeric("x"), cols.numeric("x"))
        assert not fresh._arrays  # the Arrow columns are let go once decoded
    # the same answers from an in-memory mapping
    mem = Columns({"x": np.asarray(cols["x"]), "status": np.asarray(status, dtype=object)})
    assert mem.column_grid("x").values == grid.values
    np.testing.assert_array_equal(mem.admissible(), cols.admissible())


def test_vector_axis_grid_and_bad_file(tmp_path):
    a = [0.0, 0.02, 0.0, 0.02, 0.0]
    b = [0.0, 0.0, 0.01, 0.0, 0.0]
    path = _write(tmp_path, pa.table({"off[0]": a, "off[1]": b}))
    g = Columns(path).grid(["off[0]", "off[1]"])
    assert g.values == [(0.0, 0.0), (0.0, 0.01), (0.02, 0.0)]
    assert [g.values[k] for k in g.codes] == list(zip(a, b, strict=True))
    bad = tmp_path / "bad.parquet"
    bad.write_bytes(b"not parquet")
    with pytest.raises(RunError, match=r"bad\.parquet: cannot read the results table"):
        Columns(bad)


def test_dense_codes():
    new, old = dense_codes(np.array([7, 3, 7, 9]), 10)
    assert new.tolist() == [1, 0, 1, 2] and old.tolist() == [3, 7, 9]


def _brute(key, n_groups, values, how, rows):
    out, arg = np.full(n_groups, np.nan), np.full(n_groups, -1)
    for gk in range(n_groups):
        sel = [i for i in range(len(values)) if key[i] == gk and rows[i] and np.isfinite(values[i])]
        if not sel:
            continue
        v = values[sel]
        if how == "mean":
            out[gk] = v.mean()
            continue
        best = v.max() if how == "max" else v.min() if how == "min" else v[0]
        out[gk] = best
        arg[gk] = next(i for i in sel if values[i] == best) if how != "slice" else sel[0]
    return out, arg


@settings(max_examples=60, deadline=None)
@given(
    st.lists(
        st.tuples(
            st.integers(0, 5),
            st.one_of(st.floats(-10, 10), st.just(float("nan")), st.sampled_from([1.0, 2.0])),
            st.booleans(),
        ),
        min_size=1,
        max_size=60,
    ),
    st.sampled_from(["max", "min", "mean", "slice"]),
)
def test_reduce_groups_is_the_brute_force_reduction(items, how):
    key = np.array([k for k, _, _ in items], dtype=np.int64)
    values = np.array([v for _, v, _ in items], dtype=float)
    rows = np.array([r for _, _, r in items])
    got, arg = reduce_groups(key, 6, values, how, rows)
    want, warg = _brute(key, 6, values, how, rows)
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)
    if how != "mean":
        np.testing.assert_array_equal(arg, warg)  # ties: the first row
    with pytest.raises(ValueError, match="unknown reduction 'median'"):
        reduce_groups(key, 6, values, "median")


def test_run_files_read_as_safe_load_reads_them_and_bad_ones_say_which(tmp_path):
    import yaml

    from vacts_design.report.table import read_json, read_yaml

    text = (ROOT / "configs" / "vacts_table2.yaml").read_text(encoding="utf-8")
    p = tmp_path / "system.yaml"
    p.write_text(text + "\nextra: [1.5e-3, .nan, 2024-01-01, 'x: y', ~, yes]\n", encoding="utf-8")
    assert read_yaml(p) == yaml.safe_load(p.read_text(encoding="utf-8"))  # the C loader's
    assert read_yaml(tmp_path / "absent.yaml") == {}
    p.write_text("a: [1,\n  b: 2\n", encoding="utf-8")
    with pytest.raises(RunError, match=r"^.*system\.yaml: cannot read: .+") as e:
        read_yaml(p)
    assert "\n" not in str(e.value)
    j = tmp_path / "provenance.json"
    j.write_text('{"a": \n 1,,}', encoding="utf-8")
    with pytest.raises(RunError, match=r"provenance\.json: cannot read: Expecting") as e:
        read_json(j)
    assert "\n" not in str(e.value)


def test_integer_cells_stay_integers_however_the_column_was_read(tmp_path):
    """``point`` is int64 in results.parquet: a cell of it is an int whether it comes from
    its row group or from the whole column (read as float64), never ``4.605e+05``."""
    points = [460498, 7, 2**52 + 1, 31199]
    path = _write(tmp_path, pa.table({"point": pa.array(points, pa.int64()), "g": [1.0] * 4}))
    fresh = Columns(path)
    assert [fresh.value("point", i) for i in range(4)] == points  # row groups
    whole = Columns(path)
    whole.prefetch(["point", "g"])
    got = [whole.value("point", i) for i in range(4)]
    assert got == points and all(type(v) is int for v in got)
    assert type(whole.value("g", 0)) is float
    mem = Columns({"point": np.array(points), "g": np.ones(4)})
    assert [mem.value("point", i) for i in range(4)] == points


@settings(max_examples=40, deadline=None)
@given(st.lists(st.sampled_from(["vacts", "acts", "b", "c"]), min_size=1, max_size=40))
def test_architecture_codes_number_labels_in_order_of_first_appearance(labels):
    from vacts_design.report.plotdata import arch_codes

    path_free = Columns({"architecture": np.array(labels, dtype=object)})
    codes, names = arch_codes(path_free)
    want = list(dict.fromkeys(labels))
    assert names == want
    assert [names[c] for c in codes] == labels


@settings(max_examples=80, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    n=st.integers(40, 700),
    kind=st.sampled_from(["linspace", "uneven", "nan", "rare", "signed zero"]),
    block=st.sampled_from([7, 64, 1 << 16]),
)
def test_sampled_grid_codes_are_the_distinct_values_or_it_declines(seed, n, kind, block):
    """``_sampled_grid`` (a sweep axis of a large table, in blocks): its values are the
    column's distinct values and each row's code points at its value bit for bit, or it
    returns None (a value the sample missed, NaN, -0.0 beside 0.0) and the column is hashed.
    Small GRID_SAMPLE and GRID_BLOCK make the sampled, blocked path run on small columns."""
    rng = np.random.default_rng(seed)
    values = {
        "linspace": np.linspace(0.003, 0.05, 9),
        "uneven": np.array([-3.0, 0.1, 0.25, 7.0, 1e3]),
        "nan": np.array([1.0, 2.0, np.nan]),
        "rare": np.linspace(10, 80, 5),
        "signed zero": np.array([-0.0, 0.0, 1.0]),
    }[kind]
    v = values[rng.integers(0, values.size, n)]
    if kind == "rare":
        v[rng.integers(0, n)] = 123.456  # one row the sample may miss
    old = table_mod.GRID_SAMPLE, table_mod.GRID_BLOCK
    try:
        table_mod.GRID_SAMPLE, table_mod.GRID_BLOCK = 32, block
        grid = table_mod._sampled_grid(v)
    finally:
        table_mod.GRID_SAMPLE, table_mod.GRID_BLOCK = old
    if grid is None:
        return
    got = np.asarray(grid.values)[grid.codes]
    assert np.array_equal(got.view(np.int64), v.view(np.int64))
    assert grid.values == sorted(set(v.tolist())) and len(set(grid.values)) == len(grid.values)


def test_sampled_grid_takes_the_arithmetic_and_the_lookup_paths(monkeypatch):
    """Not vacuous: an evenly spaced axis and an uneven one both get their codes from the
    sample (no hashing), across several blocks."""
    monkeypatch.setattr(table_mod, "GRID_SAMPLE", 64)
    monkeypatch.setattr(table_mod, "GRID_BLOCK", 100)
    for values in (np.linspace(0.003, 0.05, 7), np.array([-3.0, 0.1, 0.25, 7.0])):
        v = np.tile(values, 150)
        grid = table_mod._sampled_grid(v)
        assert grid is not None and grid.values == sorted(values.tolist())
        assert np.array_equal(np.asarray(grid.values)[grid.codes], v)


def test_read_results_converts_as_pyarrow_does_without_pandas(tmp_path):
    """read_results (the library's convenience reader): the same arrays as pyarrow's
    to_numpy (nulls as NaN) and to_pylist (text, nulls as ''), over row groups whose
    dictionaries differ,
    and without importing pandas or pyarrow.dataset (a fresh interpreter checks)."""
    import subprocess
    import sys

    from vacts_design.report.html import read_results

    t1 = pa.table(
        {
            "point": pa.array([0, 1, 2], pa.int64()),
            "g": [1.5, None, 3.0],
            "n": pa.array([4, None, 6], pa.int64()),
            "ok": [True, False, True],
            "status": pa.array(["ok", None, "infeasible"]).dictionary_encode(),
        }
    )
    t2 = pa.table(
        {
            "point": pa.array([3, 4], pa.int64()),
            "g": [None, -0.0],
            "n": pa.array([7, 8], pa.int64()),
            "ok": [False, False],
            "status": pa.array(["error", "ok"]).dictionary_encode(),
        }
    )
    path = tmp_path / "results.parquet"
    with pq.ParquetWriter(path, t1.schema) as w:
        w.write_table(t1)
        w.write_table(t2)
    got = read_results(path)
    ref = pq.read_table(path)
    for name in ref.column_names:
        col = ref.column(name)
        if pa.types.is_dictionary(col.type):  # (to_numpy of pyarrow 26 puts another chunk's
            # label at a null of a dictionary column: to_pylist is the reference)
            want = np.array(["" if v is None else v for v in col.to_pylist()], dtype=object)
        else:
            want = col.to_numpy(zero_copy_only=False)
        assert got[name].dtype == want.dtype, name
        assert np.array_equal(got[name], want, equal_nan=want.dtype.kind == "f"), name
    assert list(got["status"]) == ["ok", "", "infeasible", "error", "ok"]
    n = Columns(path).numeric("n")  # integers with a null: float64, NaN there
    assert n.dtype == np.float64 and np.array_equal(n, [4, np.nan, 6, 7, 8], equal_nan=True)
    assert set(read_results(path, columns=["g"])) == {"g"}
    code = (
        "import sys; from vacts_design.report.html import read_results; "
        f"read_results({str(path)!r}); "
        "print(sorted(m for m in ('pandas', 'pyarrow.dataset') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_read_results_names_a_column_the_table_lacks(tmp_path):
    """pyarrow leaves an unknown column out without a word: {} for a misspelt name."""
    from vacts_design.base.errors import ConfigError
    from vacts_design.report.html import read_results

    path = _write(tmp_path, pa.table({"capacity_margin_N": [1.0], "tension_max_N[0]": [2.0]}))
    with pytest.raises(ConfigError) as err:
        read_results(path, ["tension_max_N[0]", "capacity_margin"])
    assert str(err.value) == (
        f"read_results(): columns[1]: expected a column of {path} (nearest: capacity_margin_N), "
        "got 'capacity_margin'"
    )
    with pytest.raises(ConfigError) as err:
        read_results(path, "capacity_margin_N")
    assert str(err.value) == (
        "read_results(): columns: expected a list of column names "
        "(columns=['capacity_margin_N']), got 'capacity_margin_N'"
    )
