"""The figure cache: a report redraws exactly the figures whose input changed, and a figure
taken from the cache is byte for byte the one drawn afresh."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq
import pytest
import yaml

from vacts_design.report import drawing
from vacts_design.report.drawing import CACHE_DIR
from vacts_design.report.html import build_report

from .test_html import _imgs, fab

LINE = "01-line-capacity_margin-vs-inclination"


@pytest.fixture(scope="module")
def built(tmp_path_factory) -> Path:
    """A run with one line plot (and the limits chart), its report built once (jobs=1)."""
    run = fab.make_run_dir(
        tmp_path_factory.mktemp("cache") / "cached", plots=[fab.STUDY["plots"][0]]
    )
    build_report(run, jobs=1)
    return run


@pytest.fixture
def copy(built, tmp_path) -> Path:
    run = tmp_path / "copy"
    shutil.copytree(built, run)
    return run


@pytest.fixture
def draws(monkeypatch) -> list[str]:
    """The cache keys drawn (in this process: jobs=1)."""
    seen: list[str] = []
    real = drawing.draw_entry

    def counting(data, cache_dir, key):
        seen.append(data.kind)
        return real(data, cache_dir, key)

    monkeypatch.setattr(drawing, "draw_entry", counting)
    return seen


def _snapshot(run: Path) -> dict[str, bytes]:
    files = [run / "report.html", run / "explore.html", *sorted((run / "figures").iterdir())]
    return {p.name: p.read_bytes() for p in files}


def test_a_warm_rebuild_draws_nothing_and_gives_the_cold_bytes(copy, draws):
    build_report(copy, jobs=1, redraw=True)  # --redraw: both drawn again
    assert sorted(draws) == ["limits", "line"]
    cold = _snapshot(copy)
    draws.clear()
    build_report(copy, jobs=1)
    assert draws == [] and _snapshot(copy) == cold
    entries = sorted(p.name for p in (copy / CACHE_DIR).iterdir())
    assert len(entries) == 6  # two figures: PNG, SVG and notes each


def test_editing_a_plot_spec_redraws_that_figure_only(copy, draws):
    before = _snapshot(copy)
    study = yaml.safe_load((copy / "study.yaml").read_text())
    study["plots"][0]["title"] = "Another title"
    (copy / "study.yaml").write_text(yaml.safe_dump(study, allow_unicode=True))
    build_report(copy, jobs=1)
    assert draws == ["line"]  # the limits chart is taken from the cache
    after = _snapshot(copy)
    assert after[f"{LINE}.png"] != before[f"{LINE}.png"]
    assert after["limits.png"] == before["limits.png"]
    # the stale entry is pruned: the cache holds this report's figures only
    assert len(list((copy / CACHE_DIR).iterdir())) == 6
    fresh = copy.parent / "fresh"
    shutil.copytree(copy, fresh)
    shutil.rmtree(fresh / CACHE_DIR)
    build_report(fresh, jobs=1)
    assert _snapshot(fresh) == {**after, "report.html": _snapshot(fresh)["report.html"]}
    assert _imgs(_snapshot(fresh)["report.html"].decode()) == _imgs(after["report.html"].decode())


def test_editing_the_data_redraws(copy, draws):
    before = _snapshot(copy)
    path = copy / "results.parquet"
    table = pq.read_table(path)
    i = table.schema.get_field_index("capacity_margin_N")
    table = table.set_column(i, "capacity_margin_N", pc.multiply(table[i], pa.scalar(1.5)))
    pq.write_table(table, path)
    build_report(copy, jobs=1)
    assert "line" in draws
    after = _snapshot(copy)
    assert after[f"{LINE}.png"] != before[f"{LINE}.png"]
    shutil.rmtree(copy / CACHE_DIR)  # a cold report of the edited data: the same files
    build_report(copy, jobs=1)
    assert _snapshot(copy) == after


def test_a_warm_report_does_not_import_matplotlib(copy):
    code = f"""
import sys
from vacts_design.report.html import build_report
build_report({str(copy)!r}, jobs=2)
assert not any(m == "matplotlib" or m.startswith("matplotlib.") for m in sys.modules), "mpl"
"""
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr


def test_a_symlinked_cache_is_refused(copy, tmp_path):
    from vacts_design.base.errors import RunError

    shutil.rmtree(copy / CACHE_DIR)
    (tmp_path / "elsewhere").mkdir()
    (copy / CACHE_DIR).symlink_to(tmp_path / "elsewhere")
    with pytest.raises(RunError, match="symbolic link"):
        build_report(copy, jobs=1)
