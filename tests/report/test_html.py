"""report.html: self-contained, complete, rebuilt from stored results only, loads in a browser."""

from __future__ import annotations

import base64
import html
import importlib.util
import json
import re
import shutil
import subprocess
import sys
import types
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from tests.support import DATA, STUDIES, open_in_chromium
from vacts_design.base.errors import RunError
from vacts_design.report.html import build_report, read_results

FABRICATE = DATA / "report" / "fabricate.py"


def _load_fabricate():
    spec = importlib.util.spec_from_file_location("report_fabricate", FABRICATE)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


fab = _load_fabricate()


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory) -> Path:
    return fab.make_run_dir(tmp_path_factory.mktemp("run") / "fixture-study")


@pytest.fixture(scope="module")
def light_run(tmp_path_factory) -> Path:
    """The same run with one declared plot: for the tests of rebuilding (fast)."""
    run = fab.make_run_dir(
        tmp_path_factory.mktemp("light") / "light", plots=[fab.STUDY["plots"][0]]
    )
    build_report(run)
    return run


@pytest.fixture(scope="module")
def report(run_dir) -> Path:
    return build_report(run_dir)


@pytest.fixture(scope="module")
def html_text(report) -> str:
    return report.read_text(encoding="utf-8")


def _imgs(text: str) -> list[str]:
    return re.findall(r"<img\b[^>]*\bsrc=\"([^\"]*)\"", text)


# --------------------------------------------------------------------------------------
# content
# --------------------------------------------------------------------------------------
def test_every_figure_is_written_and_embedded(run_dir, report, html_text):
    assert report == run_dir / "report.html"
    pngs = sorted((run_dir / "figures").glob("*.png"))
    svgs = sorted((run_dir / "figures").glob("*.svg"))
    # 5 line/heatmap plots, the spaces plot once per architecture, the limits chart
    assert len(pngs) == 8 and [p.stem for p in pngs] == [p.stem for p in svgs]
    assert any(p.stem == "limits" for p in pngs)
    assert {p.stem for p in pngs if "spaces" in p.stem} == {
        "06-spaces-nominal-acts",
        "06-spaces-nominal-vacts",
    }
    srcs = _imgs(html_text)
    assert len(srcs) == len(pngs)
    embedded = []
    for src in srcs:
        assert src.startswith("data:image/png;base64,")
        embedded.append(base64.b64decode(src.split(",", 1)[1]))
    for p in pngs:
        assert p.read_bytes() in embedded, f"{p.name} not embedded"
    # every figure has a caption
    assert html_text.count("<figcaption>") == len(pngs)
    assert "could not be drawn" not in html_text


def test_report_names_the_study_and_system(html_text):
    assert "<h1>fixture-study</h1>" in html_text
    assert fab.STUDY["description"] in html_text
    assert "<title>fixture-study" in html_text
    for text in ("point mass, 1 kg", "3 / 3", "drum radius 0.02 m", "torque ≤ 0.5886 N·m"):
        assert text in html_text
    # the sweep axes with their units and sizes
    assert "inclination θ [°]" in html_text and "drum radius [mm]" in html_text
    assert "136 × 2 rows" in html_text


def test_best_designs_table(html_text, run_dir):
    data = read_results(run_dir / "results.parquet")
    section = html_text.split('<section id="best">')[1].split("</section>")[0]
    assert "<h3>ACTS — top 10 of 136 designs by γ</h3>" in section
    # 51 VACTS designs cannot hover (no γ): the table ranks the other 85
    assert "<h3>VACTS — top 10 of the 85 designs with a computed γ (136 designs in all)</h3>" in (
        section
    )
    tables = re.findall(r"<table class=\"best\">(.*?)</table>", section, re.S)
    assert len(tables) == 2
    for t in tables:
        assert len(re.findall(r"<tr>", t.split("<tbody>")[1])) == 10
        assert "γ [N]" in t and "status" in t
        assert "inclination θ [°]" in t and "winch offset [m] (x, y, z)" in t
    # the best ACTS design: γ = 4.412 N at 50°, sorted first
    first = re.search(r"<tbody><tr>(.*?)</tr>", tables[0], re.S).group(1)
    cells = re.findall(r"<td>(.*?)</td>", first)
    assert cells[0] == "1" and cells[2] == "50" and "4.412" in cells[5] and cells[6] == "ok"

    g = np.asarray(data["capacity_margin_N"], float)
    acts = np.asarray(data["architecture"]).astype(str) == "acts"
    assert f"{np.nanmax(g[acts]):.4g}" in first


def test_limits_section(html_text):
    section = html_text.split('<section id="limits">')[1].split("</section>")[0]
    assert "148 of 272 rows" in section
    assert "infeasible: task wrench outside the available wrench set" in section
    assert "cannot hover" in section
    assert re.search(r"<td>winch torque</td><td>0</td><td>51</td><td>51</td>", section)
    assert 'id="limits"' in section and "data:image/png;base64," in section


def test_provenance_and_links(html_text):
    section = html_text.split('<section id="provenance">')[1].split("</section>")[0]
    assert "0123456789abcdef0123456789abcdef01234567" in section
    assert "90.67 points/s" in section and "1.5 s" in section
    assert ", 2 jobs, backend loky" in section  # (not "2 job(s)")
    assert "loky" in section and "numpy" in section
    assert '<a href="results.parquet">results.parquet</a>' in html_text
    assert '<a href="designs/nominal-acts.json">json</a>' in html_text
    assert 'href="figures/01-line-capacity_margin-vs-inclination.svg"' in html_text


def test_report_is_self_contained(html_text):
    # nothing to fetch: no remote (or local) resource, only data: images and inline CSS/JS
    for attr in re.findall(r"\b(?:src|srcset|poster|data)\s*=\s*\"([^\"]*)\"", html_text):
        assert attr.startswith("data:"), attr
    assert not re.search(r"<link\b", html_text)
    assert not re.search(r"<script[^>]*\bsrc=", html_text)
    assert not re.search(r"@import|url\(", html_text)
    assert not re.search(r"(?:src|href)\s*=\s*\"(?:https?:)?//", html_text)
    assert "http://" not in html_text and "https://" not in html_text
    # and the browser is told not to fetch anything even if something slipped in
    csp = re.search(r'http-equiv="Content-Security-Policy" content="([^"]*)"', html_text)
    assert "default-src 'none'; img-src data:" in html.unescape(csp.group(1))


# --------------------------------------------------------------------------------------
# rebuilding
# --------------------------------------------------------------------------------------
def test_rebuild_never_calls_the_analysis(light_run, monkeypatch, tmp_path):
    def boom(*args, **kwargs):
        raise AssertionError("build_report must not evaluate the model")

    fake = types.ModuleType("vacts_design.model.pipeline")
    fake.evaluate_batch = boom
    fake.evaluate_point = boom
    monkeypatch.setitem(sys.modules, "vacts_design.model.pipeline", fake)
    try:
        import vacts_design.model.pipeline as real  # noqa: F401  (the fake, via sys.modules)
    except ImportError:
        pass
    run = tmp_path / "copy"
    shutil.copytree(light_run, run)
    (run / "report.html").unlink()
    out = build_report(run)
    assert out.is_file() and _imgs(out.read_text())


def test_report_module_does_not_import_the_analysis(light_run, tmp_path):
    """In a fresh interpreter where importing the analysis fails, the report still builds."""
    run = tmp_path / "copy"
    shutil.copytree(light_run, run)
    code = f"""
import sys
class Block:
    def find_spec(self, name, path=None, target=None):
        if name in (
            "vacts_design.model.pipeline",
            "vacts_design.study.runner",
            "vacts_design.model.margin",
        ):
            raise ImportError("blocked: " + name)
        return None
sys.meta_path.insert(0, Block())
from vacts_design.report.html import build_report
p = build_report({str(run)!r})
assert "vacts_design.model.pipeline" not in sys.modules
print(p)
"""
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip().endswith("report.html")


def test_cli_report_rebuilds(light_run, tmp_path, capsys):
    from vacts_design.cli import main

    run = tmp_path / "copy"
    shutil.copytree(light_run, run)
    for p in (run / "figures").iterdir():
        p.unlink()
    (run / "report.html").unlink()
    assert main(["report", str(run)]) == 0
    assert f"report: {run / 'report.html'}" in capsys.readouterr().out
    assert len(list((run / "figures").glob("*.png"))) == 2  # the line plot + limits
    # not a run directory: one line, exit 2 (a bad argument, as a missing file)
    assert main(["report", str(tmp_path / "nowhere")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no such directory" in err


def test_bad_plot_declaration_is_reported_not_fatal(light_run, tmp_path):
    run = tmp_path / "copy"
    shutil.copytree(light_run, run)
    study = yaml.safe_load((run / "study.yaml").read_text())
    study["plots"].append({"type": "line", "x": "cables[*].length", "y": "capacity_margin"})
    study["plots"].append({"type": "spaces", "design": "missing"})
    study["plots"].append({"type": "line", "x": fab.INCL, "y": "capacity_margin", "name": "g"})
    (run / "study.yaml").write_text(yaml.safe_dump(study, allow_unicode=True))
    text = build_report(run).read_text()
    assert text.count("could not be drawn") == 2
    assert "no results column for sweep axis" in text
    assert "no exported design &#39;missing&#39;" in text  # escaped by the template
    assert (run / "figures" / "g.png").is_file()  # a plot's `name` is its file name


def test_stale_figures_are_removed(light_run, tmp_path):
    run = tmp_path / "copy"
    shutil.copytree(light_run, run)
    (run / "figures" / "old-figure.png").write_bytes(b"x")
    build_report(run)
    assert not (run / "figures" / "old-figure.png").exists()


def test_not_a_run_directory(tmp_path):
    with pytest.raises(RunError, match="not a directory"):
        build_report(tmp_path / "missing")
    with pytest.raises(RunError, match=r"no results\.parquet"):
        build_report(tmp_path)
    (tmp_path / "results.parquet").write_bytes(b"not parquet")
    with pytest.raises(RunError, match="cannot read the results table"):
        build_report(tmp_path)


def test_minimal_run_directory(tmp_path):
    """Only results.parquet: the report still builds (a default figure, no provenance)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    cols, _ = fab.results()
    pq.write_table(pa.table(cols), tmp_path / "results.parquet")
    (tmp_path / "study.yaml").write_text(
        yaml.safe_dump({"name": "bare", "sweep": {fab.INCL: [5, 10]}})
    )
    text = build_report(tmp_path).read_text()
    assert "<h1>bare</h1>" in text
    assert "No <code>provenance.json</code>" in text
    assert len(_imgs(text)) == 2  # default γ line + limits


# --------------------------------------------------------------------------------------
# a real browser
# --------------------------------------------------------------------------------------
@pytest.mark.timeout(240)
def test_report_in_headless_chromium(chromium, report, tmp_path):
    n_images = len(_imgs(report.read_text()))
    attrs, requests = open_in_chromium(chromium, report, tmp_path / "report")
    assert attrs.get("ready") == "1", attrs
    assert attrs["images-total"] == str(n_images)
    assert attrs["images-ok"] == str(n_images), "an image did not decode"
    assert attrs["fetched"] == "0"
    assert attrs["overflow"] == "0"  # no table pushes the page wider than the window
    remote = [u for u in requests if not u.startswith(("file:", "data:"))]
    assert remote == []

    # control: the same checks see an image that is fetched from the network
    control = tmp_path / "control.html"
    text = report.read_text()
    text = text.replace('<meta http-equiv="Content-Security-Policy"', '<meta name="x"')
    text = text.replace("<main>", '<main><img src="http://example.invalid/x.png">', 1)
    control.write_text(text)
    attrs, requests = open_in_chromium(chromium, control, tmp_path / "control")
    assert attrs["images-total"] == str(n_images + 1)
    assert attrs["images-ok"] == str(n_images)
    assert attrs["fetched"] == "1"
    assert "http://example.invalid/x.png" in requests


# --------------------------------------------------------------------------------------
# real runs of the shipped studies (reduced grids)
# --------------------------------------------------------------------------------------
SHIPPED = tuple(  # grid studies (an optimisation study's report: tests/optimize/test_run.py,
    # a maneuver study's: tests/maneuver/test_run.py)
    sorted(
        p.stem
        for p in STUDIES.glob("*.yaml")
        if "\noptimize:" not in p.read_text() and "\nmaneuver:" not in p.read_text()
    )
)


def _reduced(name: str, tmp: Path) -> Path:
    """The shipped study with a small grid (same axes, plots and designs)."""
    study = yaml.safe_load((STUDIES / f"{name}.yaml").read_text())
    study["system"] = str((STUDIES / study["system"]).resolve())
    for key, spec in list(study["sweep"].items()):
        if isinstance(spec, dict) and "linspace" in spec:
            a, b, n = spec["linspace"]
            study["sweep"][key] = {"linspace": [a, b, min(n, 5)]}
        elif isinstance(spec, list):
            study["sweep"][key] = spec[:2]
    if name == "inclination":  # around the paper's optimum, 1° steps
        study["sweep"]["cables[*].inclination"] = {"linspace": [46, 54, 9]}
    path = tmp / f"{name}.yaml"
    path.write_text(yaml.safe_dump(study, sort_keys=False, allow_unicode=True))
    return path


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_study_reports_from_a_real_run(name, tmp_path):
    runner = pytest.importorskip("vacts_design.study.runner")
    study = yaml.safe_load((STUDIES / f"{name}.yaml").read_text())
    assert study["system"] == "../configs/vacts_table2.yaml"
    run = runner.run_study(_reduced(name, tmp_path), out=tmp_path / "run", report=False)
    text = build_report(run).read_text()
    assert "could not be drawn" not in text
    assert f"<h1>{study['name']}</h1>" in text
    n_png = len(list((Path(run) / "figures").glob("*.png")))
    assert len(_imgs(text)) == n_png >= len(study["plots"])
    kinds = {p["type"] for p in study["plots"]}
    if "spaces" in kinds:
        assert any("spaces" in p.name for p in (Path(run) / "figures").glob("*.png"))
    if name == "inclination":
        # the figure caption carries the optimum: the paper's ACTS optimum at 50°, γ ≈ 4.41 N
        assert "ACTS: γ* = 4.41 N at 50°" in text


def _text(fragment: str) -> str:
    return html.unescape(re.sub(r"<[^>]+>", "", fragment))


def _cells(table: str) -> tuple[list[str], list[list[str]]]:
    """The headers and the body rows of a ``<table>``, as text."""
    head = [_text(h) for h in re.findall(r"<th>(.*?)</th>", table.split("<tbody>")[0])]
    body = re.findall(r"<tr>(.*?)</tr>", table.split("<tbody>")[1], re.S)
    return head, [[_text(c) for c in re.findall(r"<td>(.*?)</td>", r)] for r in body]


def test_the_manipulability_columns_of_paper_fig7_have_one_notation(tmp_path):
    """Paper Fig. 7 (studies/fig7_manipulability.yaml) between 10° and 22°, where the best
    VACTS designs have 1/w_s from 5e-04 to 6e-03: the best-designs table wrote 0.002462
    next to 7.386e-04.  Each column is now in one notation (scientific here), every cell
    with four significant digits, each the stored value."""
    runner = pytest.importorskip("vacts_design.study.runner")
    study = yaml.safe_load((STUDIES / "fig7_manipulability.yaml").read_text())
    study["system"] = str((STUDIES / study["system"]).resolve())
    study["sweep"]["cables[*].inclination"] = {"linspace": [10, 22, 13]}
    path = tmp_path / "fig7.yaml"
    path.write_text(yaml.safe_dump(study, sort_keys=False, allow_unicode=True))
    run = runner.run_study(path, out=tmp_path / "run", report=False)
    best = _section(build_report(run).read_text(), "best")
    data = read_results(Path(run) / "results.parquet")
    row_of = {
        (str(a).upper(), int(p)): i
        for i, (a, p) in enumerate(zip(data["architecture"], data["point"], strict=True))
    }
    columns = {
        "reciprocal manipulability 1/w_s [-]": "reciprocal_manipulability",
        "manipulability w_s [-]": "manipulability",
    }
    seen = {}
    for arch, table in re.findall(
        r"<h3>(\w+) — top.*?<table class=\"best\">(.*?)</table>", best, re.S
    ):
        head, rows = _cells(table)
        assert len(rows) == 10
        for label, col in columns.items():
            cells = [r[head.index(label)] for r in rows]
            seen[arch, col] = cells
            assert len({"e" in c for c in cells}) == 1, f"{arch} {label}: {cells}"
            for r, c in zip(rows, cells, strict=True):
                v = float(data[col][row_of[arch, int(r[head.index("point")])]])
                assert float(c) == float(f"{v:.3e}"), f"{arch} {label}: {c} for {v}"
                digits = c.split("e")[0].lstrip("-").replace(".", "").lstrip("0")
                assert len(digits) == 4, f"{arch} {label}: {c} has not 4 significant digits"
    assert set(seen) == {(a, c) for a in ("ACTS", "VACTS") for c in columns.values()}
    vacts = seen["VACTS", "reciprocal_manipulability"]
    assert vacts[:3] == ["2.462e-03", "1.877e-03", "3.177e-03"] and "7.386e-04" in vacts
    assert all("e" not in c for c in seen["VACTS", "manipulability"])  # 159.2 … 1940


# --------------------------------------------------------------------------------------
# reductions, excluded designs, byte-stable rebuilds (issue 13)
# --------------------------------------------------------------------------------------
def _section(text: str, sid: str) -> str:
    return text.split(f'<section id="{sid}">')[1].split("</section>")[0]


def _figure(text: str, name: str) -> str:
    return text.split(f'<figure id="{name}">')[1].split("</figure>")[0]


def test_captions_name_every_reduction(html_text):
    line = _figure(html_text, "01-line-capacity_margin-vs-inclination")
    # x = inclination, one curve per architecture: drum radius and winch offset are hidden
    caption = line.split("<figcaption>")[1]
    assert (
        "Each point is the highest value (best over drum radius, winch offset; reduce: max);"
        " only admissible designs (status ≠ excluded) count." in caption
    )
    # said once: the title is not repeated as the caption's first sentence, and the
    # reduction is one sentence (it used to come twice, in two wordings)
    assert caption.count("best over") == 1
    assert "</strong> capacity margin γ against inclination θ. Capacity" not in caption
    heat = _figure(html_text, "04-heatmap-capacity_margin-drum_radius-inclination-vacts")
    # the reduction it applied, as the study names it (max | min | mean | slice)
    assert "Each cell: best over winch offset (reduce: max); only admissible" in heat


def test_provenance_summary_counts_one_design_point_in_the_singular():
    """fig5_spaces (one design point) said "1 design points in 1.616 s"."""
    from vacts_design.report.html import _provenance_section

    one = _provenance_section({"points": 1, "wall_time_s": 1.616, "jobs": 1})
    assert one is not None and one["summary"].startswith("1 design point in 1.616 s, 1 job")
    many = _provenance_section({"points": 81, "wall_time_s": 0.5, "jobs": 2})
    assert many is not None and many["summary"].startswith("81 design points in 0.5 s, 2 jobs")


def test_heatmap_caption_keys_only_what_the_heatmap_draws(html_text):
    """The caption of every γ heatmap listed grey (not computable) and dotted (no admissible
    design) cells and the γ = 0 line, whether the heatmap drew them or not
    (heatmap_radius_inclination has neither grey nor dotted cells)."""
    from vacts_design.report.html import _heatmap_key

    heat = _figure(html_text, "04-heatmap-capacity_margin-drum_radius-inclination-vacts")
    assert "dotted" not in heat  # the fixture excludes no design
    assert "hatched: infeasible region (γ &lt; 0) bounded by the black γ = 0 line" in heat

    def key(Z, bad=None, void=None):
        Z = np.asarray(Z, dtype=float)
        panel = {"Z": Z, "bad": Z < 0 if bad is None else bad}
        return _heatmap_key([panel] if void is None else [{**panel, "void": np.asarray(void)}])

    centred = "Colour centred at γ = 0 (blue feasible, red infeasible)"
    assert key([[1.0, 2.0], [3.0, 4.0]]) == centred + "."
    crossed = key([[1.0, -2.0], [3.0, -4.0]])
    assert (
        crossed == centred + "; hatched: infeasible region (γ < 0) bounded by the black γ = 0 line."
    )
    one_row = key([[1.0, -2.0, 3.0]])  # cells hatched one by one, no contour line
    assert "hatched" in one_row and "line" not in one_row
    grey = key([[1.0, np.nan], [3.0, 4.0]])
    assert "grey: not computable" in grey and "dotted" not in grey and "hatched" not in grey
    dotted = key([[1.0, np.nan], [3.0, 4.0]], void=[[False, True], [False, False]])
    assert "dotted: no admissible design" in dotted and "grey" not in dotted


def test_heatmap_caption_says_the_two_sides_of_its_colour_bar_differ_in_scale():
    """heatmap_radius_inclination's colour bar reads 1.2, 0.8, 0.4, 0, −2.5, −5, −7.5: the
    blue and the red half span their own ranges, which the caption did not say (a pale
    blue 0.4 N beside a pale red −2.5 N)."""
    from vacts_design.report.html import _heatmap_key

    panel = {"Z": np.array([[1.2, -9.3], [0.4, -2.5]]), "bad": np.array([[0, 1], [0, 1]], bool)}
    own = _heatmap_key([panel], {"lo": -9.345, "hi": 1.225})
    assert "each side on its own scale (blue up to 1.225 N, red down to -9.345 N)" in own
    assert "own scale" not in _heatmap_key([panel], {"lo": -2.0, "hi": 2.0})


def test_slice_names_the_grid_values_and_lists_its_designs(light_run, tmp_path):
    run = tmp_path / "copy"
    shutil.copytree(light_run, run)
    study = yaml.safe_load((run / "study.yaml").read_text())
    study["plots"] = [
        {
            "type": "line",
            "x": fab.INCL,
            "y": "capacity_margin",
            "hue": "architecture",
            "reduce": "slice",
            "at": {fab.RADIUS: 0.021, fab.OFFSET: [0.02, 0, 0]},
            "list": True,
        },
        {"type": "line", "x": fab.INCL, "y": "capacity_margin", "reduce": "mean"},
    ]
    (run / "study.yaml").write_text(yaml.safe_dump(study, allow_unicode=True))
    text = build_report(run).read_text()
    assert "could not be drawn" not in text
    fig = _figure(text, "01-line-capacity_margin-vs-inclination")
    assert "slice at drum radius = 20 mm (nearest grid value to 21 mm)" in fig
    assert "offset = [0.02, 0, 0] m" in fig
    assert "mean over drum radius, winch offset" in _figure(
        text, "02-line-capacity_margin-vs-inclination"
    )
    table = text.split('id="01-line-capacity_margin-vs-inclination-designs"')[1]
    table = table.split("</details>")[0]
    rows = re.findall(r"<tr><td>(.*?)</td></tr>", table)
    assert len(rows) == 2 * 17  # one design per point: 17 inclinations × 2 architectures
    data = read_results(run / "results.parquet")
    for row in rows:
        cells = row.split("</td><td>")
        arch, x, value, point = cells[0], float(cells[1]), float(cells[2]), int(cells[3])
        assert cells[5] == "20" and cells[6] == "[0.02, 0, 0]"  # the slice, every row
        i = int(
            np.flatnonzero((data["point"] == point) & (data["architecture"] == arch.lower()))[0]
        )
        assert data[fab.INCL][i] == x
        assert float(f"{data['capacity_margin_N'][i]:.4g}") == value


def test_excluded_designs_are_counted_never_picked(tmp_path):
    """Rows with status 'excluded' (issue 12's constraints) keep their numbers, are counted
    under their own status, and are never the best design of a table, curve or cell."""

    def exclude(th, r, off, arch):
        return th == 50 and arch == "acts"

    run = fab.make_run_dir(
        tmp_path / "excl",
        plots=[dict(fab.STUDY["plots"][0], list=True), fab.STUDY["plots"][3]],
        exclude=exclude,
    )
    cols, _ = fab.results(exclude)
    st = [s for s, a in zip(cols["status"], cols["architecture"], strict=True) if a == "acts"]
    want = [str(len(st)), *(str(st.count(s)) for s in ("ok", "infeasible", "error", "excluded"))]
    assert want[-1] == "8"
    text = build_report(run).read_text()
    overview = _section(text, "overview")
    assert "<th>excluded</th>" in overview
    acts = re.search(r"<tr><td>ACTS</td>(.*?)</tr>", overview).group(1)
    assert re.findall(r"<td>(.*?)</td>", acts)[:5] == want
    best = _section(text, "best")
    assert "8 rows with status excluded" in best
    first = re.search(r"<tbody><tr>(.*?)</tr>", best, re.S).group(1)
    assert re.findall(r"<td>(.*?)</td>", first)[2] in ("45", "55")  # not the excluded 50°
    assert "excluded" not in re.findall(r"<td>(.*?)</td>", first)
    line = _figure(text, "01-line-capacity_margin-vs-inclination")
    assert "ACTS: γ* = 4.41 N at 50°" not in line and "ACTS: γ* = " in line
    listing = text.split('id="01-line-capacity_margin-vs-inclination-designs"')[1]
    listing = listing.split("</details>")[0]
    assert "<td>excluded</td>" not in listing
    limits = _section(text, "limits")
    assert "excluded: breaks a constraint of the study" in limits
    # excluded designs may keep γ ≥ 0: the section said "are not feasible" of every row that
    # is not ok, and "infeasible designs" of the rows its limits are counted over
    statuses = sorted(set(cols["status"]) - {"ok"})
    what = f"not ok ({', '.join(statuses)})"
    n_bad = sum(1 for s in cols["status"] if s != "ok")
    assert f"rows (design × architecture) are {what}." in limits
    assert f"{n_bad:,} of {len(cols['status']):,} rows" in limits
    assert "What limits the designs that are not ok" in limits
    assert f"(designs that are {what}; counted per design" in limits
    assert "are not feasible" not in text and "What limits the infeasible designs" not in text


def test_best_designs_headings_count_the_designs_they_rank(tmp_path):
    """The heading of a table of the best designs said "top 10 of 136 designs by γ" with
    8 of those 136 excluded (never ranked) and, for the VACTS, 51 more without a γ: it
    counted every design, not the ones it ranks."""

    def exclude(th, r, off, arch):
        return th == 50 or (arch == "vacts" and th >= 15)

    run = fab.make_run_dir(tmp_path / "excl", plots=[], exclude=exclude)
    best = _section(build_report(run, explorer=False).read_text(), "best")
    headings = re.findall(r"<h3>(.*?)</h3>", best)
    assert headings == [
        "ACTS — top 10 of the 128 admissible designs by γ (136 designs in all)",
        # the 2 × 8 VACTS designs at 5° and 10° are admissible; 6 of them cannot hover
        "VACTS — all 10 admissible designs with a computed γ (136 designs in all)",
    ]
    assert len(re.findall(r"<tr>", best.split("<h3>VACTS")[1].split("<tbody>")[1])) == 10
    # every design of an architecture excluded: the empty table says so
    run = fab.make_run_dir(tmp_path / "all", plots=[], exclude=lambda th, r, off, a: a == "acts")
    best = _section(build_report(run, explorer=False).read_text(), "best")
    assert "<h3>ACTS</h3><p>No admissible design: all 136 designs are excluded.</p>" in best


def test_the_limits_caption_describes_the_panels_drawn(tmp_path):
    """A study whose metrics leave out limits: the limits figure has no panel (b), and its
    caption described one ("(b) The limit that sets each cable's upper tension bound")."""
    import pyarrow.parquet as pq

    run = fab.make_run_dir(tmp_path / "nolim", plots=[])
    table = pq.read_table(run / "results.parquet")
    keep = [c for c in table.column_names if not c.startswith("limit_")]
    pq.write_table(table.select(keep), run / "results.parquet")
    study = yaml.safe_load((run / "study.yaml").read_text())
    study["metrics"] = [m for m in study["metrics"] if m != "limits"]
    (run / "study.yaml").write_text(yaml.safe_dump(study, allow_unicode=True))
    fig = _figure(build_report(run, explorer=False).read_text(), "limits")
    caption = re.sub(r"\s+", " ", fig.split("<figcaption>")[1].split("<a href")[0]).strip()
    assert caption == (  # (plots: [] — the default γ line is figure 1)
        "<strong>Figure 2.</strong> What limits the designs. Number of infeasible designs per "
        "reason, per architecture. Not shown: the limit that sets each cable&#39;s upper "
        "tension bound t̄ (the study&#39;s metrics do not include limits)."
    )
    # with the limits: both panels, both described
    run = fab.make_run_dir(tmp_path / "lim", plots=[])
    fig = _figure(build_report(run, explorer=False).read_text(), "limits")
    assert "(a) Number of infeasible designs per reason" in fig
    assert "(b) The limit that sets each cable&#39;s upper tension bound" in fig


def _design_cells(text: str) -> dict[str, list[str]]:
    """The sweep values of each exported design (label-ARCH → one text a line)."""
    rows = re.findall(r"<tr><td>(.*?)</td></tr>", _section(text, "designs"), re.S)
    out = {}
    for row in rows:
        cells = row.split("</td><td>")
        out[f"{cells[0]}-{cells[1].lower()}"] = re.findall(r"<span[^>]*>(.*?)</span>", cells[2])
    return out


def test_exported_designs_say_when_at_took_the_nearest_grid_value(light_run, tmp_path):
    """A design exported with at: off the grid is the nearest grid point; the table gave
    the grid values only, as if they were the ones asked for."""
    run = tmp_path / "copy"
    shutil.copytree(light_run, run)
    for arch in ("acts", "vacts"):
        path = run / "designs" / f"nominal-{arch}.json"
        d = json.loads(path.read_text())
        assert d["sweep"] == {fab.INCL: 50, fab.RADIUS: 0.02, fab.OFFSET: [0, 0, 0]}
        # as the runner stores it: at as the study spells it (a key may be spelled otherwise)
        at = {"cables[ * ].inclination": 52, fab.RADIUS: 0.02, fab.OFFSET: [0.004, 0, 0]}
        d.update(selection="at", at=at)
        path.write_text(json.dumps(d))
    cells = _design_cells(build_report(run, explorer=False).read_text())
    assert cells == {
        f"nominal-{arch}": [
            "inclination θ = 50° (nearest grid value to 52°)",
            "drum radius = 20 mm",  # the value asked: nothing to say
            "offset = [0, 0, 0] m (nearest grid value to [0.004, 0, 0] m)",
        ]
        for arch in ("acts", "vacts")
    }


def test_exported_designs_of_a_real_run_name_the_values_asked(tmp_path):
    runner = pytest.importorskip("vacts_design.study.runner")
    study = {
        "name": "nearest",
        "system": str(STUDIES.parent / "configs" / "vacts_table2.yaml"),
        "sweep": {fab.RADIUS: [0.01, 0.02], fab.INCL: [40, 50]},
        "compare": ["vacts"],
        "metrics": ["capacity_margin", "tension_bounds"],
        "designs": [
            {"label": "off", "at": {fab.RADIUS: 0.013, fab.INCL: 50}},
            {"label": "part", "at": {fab.INCL: 40}},  # the drum radius left to its first value
            {"label": "best", "select": "best"},
        ],
        "plots": [],
    }
    path = tmp_path / "nearest.yaml"
    path.write_text(yaml.safe_dump(study, sort_keys=False, allow_unicode=True))
    run = runner.run_study(path, out=tmp_path / "run", report=False)
    cells = _design_cells(build_report(run, explorer=False).read_text())
    assert cells["off-vacts"] == [
        "drum radius = 10 mm (nearest grid value to 13 mm)",
        "inclination θ = 50°",
    ]
    assert cells["part-vacts"] == [
        "drum radius = 10 mm (not in at: the first grid value)",
        "inclination θ = 40°",
    ]
    assert not any("nearest" in c or "not in at" in c for c in cells["best-vacts"])


def test_rebuilding_gives_the_same_bytes(light_run, tmp_path):
    run = tmp_path / "copy"
    shutil.copytree(light_run, run)

    def snapshot():
        files = [run / "report.html", run / "explore.html", *sorted((run / "figures").iterdir())]
        return {p.name: p.read_bytes() for p in files}

    build_report(run, jobs=1)
    first = snapshot()
    build_report(run, jobs=3, redraw=True)  # figures drawn in forked children: the same files
    assert snapshot() == first
    assert "report built from the stored results" in first["report.html"].decode()
    assert "2024-01-01T00:00:01.5+00:00" in first["report.html"].decode()  # the run's end


def test_a_failing_figure_child_is_redone_in_the_parent(light_run, tmp_path, monkeypatch):
    import os

    from vacts_design.report import figures

    run = tmp_path / "copy"
    shutil.copytree(light_run, run)
    parent = os.getpid()
    real = figures.save_figure

    def flaky(fig, base):
        if os.getpid() != parent:
            os._exit(3)  # a child that dies without writing anything
        return real(fig, base)

    monkeypatch.setattr(figures, "save_figure", flaky)
    text = build_report(run, jobs=2, redraw=True).read_text()
    assert len(_imgs(text)) == 2 and "could not be drawn" not in text
    assert all(p.stat().st_size > 0 for p in (run / "figures").iterdir())


def test_a_dead_drawing_process_is_redone_in_the_parent(light_run, tmp_path, monkeypatch):
    import os

    from vacts_design.report import drawing

    run = tmp_path / "copy"
    shutil.copytree(light_run, run)
    want = {p.name: p.read_bytes() for p in (run / "figures").iterdir()}
    monkeypatch.setattr(drawing, "_serve", lambda *a: os._exit(1))  # dies before drawing
    text = build_report(run, jobs=2, redraw=True).read_text()
    assert len(_imgs(text)) == 2 and "could not be drawn" not in text
    assert {p.name: p.read_bytes() for p in (run / "figures").iterdir()} == want


def test_the_explorer_is_built_in_a_child_and_again_here_when_that_child_fails(
    light_run, tmp_path, monkeypatch
):
    import os

    from vacts_design.report import explore

    run = tmp_path / "copy"
    shutil.copytree(light_run, run)
    want = (light_run / "explore.html").read_bytes()
    parent = os.getpid()
    real = explore.build_explorer
    pids = tmp_path / "pids"

    def recorded(*a, **k):
        with open(pids, "a", encoding="ascii") as fh:
            fh.write(f"{os.getpid()}\n")
        return real(*a, **k)

    monkeypatch.setattr(explore, "build_explorer", recorded)
    (run / "explore.html").unlink()
    build_report(run, jobs=2)
    (pid,) = {int(x) for x in pids.read_text().split()}
    assert pid != parent and (run / "explore.html").read_bytes() == want  # by the child
    pids.unlink()
    build_report(run, jobs=1)  # one process: here
    assert pids.read_text().split() == [str(parent)]

    def dies(*a, **k):
        if os.getpid() != parent:
            os._exit(3)  # a child that dies without writing anything
        return real(*a, **k)

    monkeypatch.setattr(explore, "build_explorer", dies)
    (run / "explore.html").unlink()
    build_report(run, jobs=2)
    assert (run / "explore.html").read_bytes() == want  # written here instead


# --------------------------------------------------------------------------------------
# the figure cache: a report redraws exactly the figures whose input changed, and a figure
# taken from the cache is byte for byte the one drawn afresh
# --------------------------------------------------------------------------------------
_LINE = "01-line-capacity_margin-vs-inclination"


@pytest.fixture
def draws(monkeypatch) -> list[str]:
    """The kinds of the figures drawn (in this process: ``jobs=1``)."""
    from vacts_design.report import drawing

    seen: list[str] = []
    real = drawing.draw_entry

    def counting(data, cache_dir, key):
        seen.append(data.kind)
        return real(data, cache_dir, key)

    monkeypatch.setattr(drawing, "draw_entry", counting)
    return seen


def _figures(run: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted((run / "figures").iterdir())}


def test_a_warm_rebuild_draws_nothing_and_gives_the_same_bytes(light_run, tmp_path, draws):
    from vacts_design.report.drawing import CACHE_DIR, LOCK_NAME

    run = tmp_path / "copy"
    shutil.copytree(light_run, run)  # light_run's report drew both figures (cold)
    text = build_report(run, jobs=1).read_text()
    assert draws == []
    assert _figures(run) == _figures(light_run)
    assert (run / "explore.html").read_bytes() == (light_run / "explore.html").read_bytes()
    assert _imgs(text) == _imgs((light_run / "report.html").read_text())
    entries = [p for p in (run / CACHE_DIR).iterdir() if p.name != LOCK_NAME]
    assert len(entries) == 6  # two figures: PNG, SVG, notes (beside the cache's lock)


def test_editing_a_plot_spec_or_the_data_redraws(light_run, tmp_path, draws):
    import pyarrow as pa
    import pyarrow.compute as pc
    import pyarrow.parquet as pq

    from vacts_design.report.drawing import CACHE_DIR, LOCK_NAME

    run = tmp_path / "copy"
    shutil.copytree(light_run, run)
    before = _figures(run)
    study = yaml.safe_load((run / "study.yaml").read_text())
    study["plots"][0]["title"] = "Another title"
    (run / "study.yaml").write_text(yaml.safe_dump(study, allow_unicode=True))
    build_report(run, jobs=1)
    assert draws == ["line"]  # the limits chart is taken from the cache
    after = _figures(run)
    assert after[f"{_LINE}.png"] != before[f"{_LINE}.png"]
    assert after["limits.png"] == before["limits.png"]
    entries = [p for p in (run / CACHE_DIR).iterdir() if p.name != LOCK_NAME]
    assert len(entries) == 6  # the stale entry is pruned
    fresh = tmp_path / "fresh"  # the same edit drawn without a cache: the same files
    shutil.copytree(run, fresh)
    shutil.rmtree(fresh / CACHE_DIR)
    build_report(fresh, jobs=1)
    assert _figures(fresh) == after
    draws.clear()
    path = run / "results.parquet"  # now the data: every γ 1.5 times larger
    table = pq.read_table(path)
    i = table.schema.get_field_index("capacity_margin_N")
    table = table.set_column(i, "capacity_margin_N", pc.multiply(table[i], pa.scalar(1.5)))
    pq.write_table(table, path)
    build_report(run, jobs=1)
    assert "line" in draws and _figures(run)[f"{_LINE}.png"] != after[f"{_LINE}.png"]


def test_a_warm_report_does_not_import_matplotlib(light_run, tmp_path):
    run = tmp_path / "copy"
    shutil.copytree(light_run, run)
    code = f"""
import sys
from vacts_design.report.html import build_report
build_report({str(run)!r}, jobs=2)
assert not any(m == "matplotlib" or m.startswith("matplotlib.") for m in sys.modules), "mpl"
"""
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr


def test_a_symlinked_figure_cache_is_refused(light_run, tmp_path):
    from vacts_design.report.drawing import CACHE_DIR

    run = tmp_path / "copy"
    shutil.copytree(light_run, run)
    shutil.rmtree(run / CACHE_DIR)
    (tmp_path / "elsewhere").mkdir()
    (run / CACHE_DIR).symlink_to(tmp_path / "elsewhere")
    with pytest.raises(RunError, match="symbolic link"):
        build_report(run, jobs=1)


def test_a_second_report_of_a_run_waits_for_the_first(light_run, tmp_path):
    """Two reports of one run directory at once (``vacts report`` while ``vacts run`` writes
    its own) take turns on the figure cache, so neither prunes the other's entries: here
    the cache is held, and a report started meanwhile waits until it is released, then
    completes with the same figures; the lock survives the prune."""
    import threading

    from vacts_design.report.drawing import CACHE_DIR, LOCK_NAME, FigureCache

    run = tmp_path / "copy"
    shutil.copytree(light_run, run)
    done: list[Path] = []
    errors: list[BaseException] = []

    def report() -> None:
        try:
            done.append(build_report(run, jobs=1))
        except BaseException as exc:  # pragma: no cover - reported below
            errors.append(exc)

    with FigureCache(run).locked():
        t = threading.Thread(target=report)
        t.start()
        t.join(1.0)
        assert t.is_alive() and not done  # waiting for the cache
    t.join(60)
    assert not errors and done == [run / "report.html"]
    assert "could not be drawn" not in done[0].read_text()
    assert _figures(run) == _figures(light_run)  # every figure, byte for byte
    assert (run / CACHE_DIR / LOCK_NAME).is_file()


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    n=st.integers(1, 3000),
    k=st.integers(1, 12),
    distinct=st.sampled_from([2, 5, 1000]),
    sample=st.sampled_from([8, 64, 4096]),
)
def test_the_top_designs_are_the_brute_force_top_k_ties_by_row(seed, n, k, distinct, sample):
    """``_top`` (the best-design tables): the k largest γ of the admissible rows, by γ then
    row, equal to a sort of every row; with a strided sample bounding the k-th value (a
    small ``TOP_SAMPLE`` makes the sample path run on small tables) and many ties."""
    import vacts_design.report.html as html_mod

    rng = np.random.default_rng(seed)
    g = rng.integers(0, distinct, n).astype(float) - distinct / 2
    idx = np.flatnonzero(rng.random(n) < 0.7)
    want = idx[np.lexsort((idx, -g[idx]))][:k]
    old = html_mod.TOP_SAMPLE
    try:
        html_mod.TOP_SAMPLE = sample
        got = html_mod._top(g, idx, min(k, idx.size))
    finally:
        html_mod.TOP_SAMPLE = old
    np.testing.assert_array_equal(got, want)


def test_a_text_sweep_axis_has_no_unit():
    """studies/yaw_policy.yaml sweeps yaw over radial | optimal: the sweep table and the
    best designs' header said "yaw [°]" (the unit of a numeric yaw) above text."""
    import numpy as np

    from vacts_design.report import explore
    from vacts_design.report.html import _axis_header, _study_section
    from vacts_design.report.table import Columns

    cols = Columns(
        {
            "quadrotors[*].yaw": np.array(["radial", "optimal", "radial"], dtype=object),
            "cables[*].inclination": np.array([40.0, 50.0, 60.0]),
            "capacity_margin_N": np.array([1.0, 2.0, 3.0]),
        }
    )
    study = {"sweep": {"quadrotors[*].yaw": ["radial", "optimal"], "cables[*].inclination": [40]}}
    assert str(_axis_header("quadrotors[*].yaw", cols)) == (
        '<span title="quadrotors[*].yaw">yaw</span>'
    )
    assert str(_axis_header("cables[*].inclination", cols)).endswith(">inclination θ [°]</span>")
    labels = [r[1] for r in _study_section(study, cols, ["vacts"])["axes"]]
    assert labels == ["yaw", "inclination θ [°]"]
    shown = {c["name"]: c["label"] for c in explore._columns(cols, np.arange(3), study)}
    assert shown["quadrotors[*].yaw"] == "yaw"
    assert shown["cables[*].inclination"] == "inclination θ [°]"


def test_the_limits_of_a_run_without_excluded_designs_speak_of_infeasible_ones(html_text, run_dir):
    import pandas as pd

    st = pd.read_parquet(run_dir / "results.parquet", columns=["status"])["status"]
    assert sorted(set(st)) == ["infeasible", "ok"]  # the fixture: no excluded, no error row
    limits = _section(html_text, "limits")
    assert (
        f"{(st != 'ok').sum():,} of {len(st):,} rows (design × architecture) are infeasible."
        in limits
    )
    assert "What limits the infeasible designs" in limits
    assert "(infeasible designs; counted per design" in limits
