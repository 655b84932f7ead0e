"""explore.html: the sample, the data it embeds, and the page in headless Chromium."""

from __future__ import annotations

import base64
import importlib.util
import json
import os
import re
import shutil

import numpy as np
import pytest

from tests.support import DATA, ROOT, open_in_chromium, screenshot_in_chromium
from vacts_design.report.explore import (
    SAMPLE_ROWS,
    STATUS_ROWS,
    TOP_ROWS,
    build_explorer,
    sample_rows,
)
from vacts_design.report.html import build_report
from vacts_design.report.table import Columns


def _load_fabricate():
    spec = importlib.util.spec_from_file_location(
        "report_fabricate", DATA / "report" / "fabricate.py"
    )
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


fab = _load_fabricate()


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    run = fab.make_run_dir(tmp_path_factory.mktemp("explore") / "fixture-study", plots=[])
    build_report(run)
    return run


def _data(page) -> dict:
    text = page.read_text(encoding="utf-8")
    block = re.search(r'<script type="application/json" id="explorer-data"[^>]*>(.*?)</script>',
                      text, re.S)  # fmt: skip
    data = json.loads(block.group(1))
    for c in data["columns"]:  # numbers are embedded as base64 float64 (explore.js unpacks)
        if isinstance(c["values"], dict):
            raw = np.frombuffer(base64.b64decode(c["values"]["f8"]), dtype="<f8")
            c["values"] = [float(x) if np.isfinite(x) else None for x in raw]
    return data


def test_large_runs_are_sampled_deterministically_with_the_best_and_every_status():
    rng = np.random.default_rng(5)
    n = 60_000
    status = np.where(rng.random(n) < 0.5, "ok", "infeasible").astype(object)
    status[[7, 40_000]] = "error"  # two rare rows
    status[123] = "excluded"
    g = rng.normal(size=n)
    g[123] = 99.0  # the largest γ, but excluded: not among the best
    arch = np.where(np.arange(n) % 2 == 0, "acts", "vacts").astype(object)
    cols = Columns({"capacity_margin_N": g, "status": status, "architecture": arch})
    rows, how = sample_rows(cols)
    again, _ = sample_rows(
        Columns({"capacity_margin_N": g, "status": status, "architecture": arch})
    )
    np.testing.assert_array_equal(rows, again)
    assert rows.size == SAMPLE_ROWS and np.all(np.diff(rows) > 0)
    for a in ("acts", "vacts"):  # the best admissible designs of each architecture
        ok = np.flatnonzero((arch == a) & (status != "excluded"))
        top = ok[np.argsort(-g[ok])[:TOP_ROWS]]
        assert np.isin(top, rows).all()
    assert {7, 40_000, 123} <= set(rows.tolist())  # every status is there
    assert f"{SAMPLE_ROWS:,} of the {n:,} rows" in how and "seed 0" in how
    assert f"up to {STATUS_ROWS} rows of each status" in how
    small, text = sample_rows(Columns({"capacity_margin_N": g[:100]}))
    assert small.tolist() == list(range(100)) and text.startswith("all 100 rows")


def test_explorer_embeds_its_columns_and_designs(run):
    page = run / "explore.html"
    assert page.is_file()
    assert '<a href="explore.html">interactive explorer</a>' in (run / "report.html").read_text()
    data = _data(page)
    assert data["rows"] == data["shown"] == 272
    names = [c["name"] for c in data["columns"]]
    assert names[:4] == [fab.INCL, fab.RADIUS, f"{fab.OFFSET}[0]", "architecture"]
    assert {"status", "capacity_margin_N", "tension_max_N[0]", "manipulability"} <= set(names)
    status = next(c for c in data["columns"] if c["name"] == "status")
    assert status["ticks"] == ["infeasible", "ok"]
    assert len(status["values"]) == 272
    radius = next(c for c in data["columns"] if c["name"] == fab.RADIUS)
    assert sorted(set(radius["values"])) == [10.0, 20.0, 30.0, 50.0]  # mm, as labelled
    (group,) = data["designs"]
    assert [w["architecture"] for w in group] == ["ACTS", "VACTS"]  # side by side
    acts = group[0]
    assert len(acts["i"]) == 12  # the parallelepiped of three cables: 6 faces, 12 triangles
    assert acts["gamma"] == pytest.approx(4.412, abs=1e-3)
    assert acts["task"] == pytest.approx([0, 0, 9.81])
    # W_a's corners are W t over the box corners of t
    d = json.loads((run / "designs" / "nominal-acts.json").read_text())
    W, hi = np.asarray(d["W"]), np.asarray(d["tension_hi"])
    corners = np.array(sorted(tuple(W @ (hi * np.array(b))) for b in np.ndindex(2, 2, 2)))
    got = np.array(sorted(zip(*(acts[k] for k in "xyz"), strict=True)))
    np.testing.assert_allclose(got, corners, atol=1e-3)  # 6 significant digits embedded


def test_every_numeric_parallel_coordinates_axis_carries_its_unit(run):
    """The parallel coordinates named the dimensionless metrics bare ('w_s', '1/w_s')
    beside 'γ [N]' and 't̄ 1 [N]', while the report's tables and the menus say 'w_s [-]';
    every numeric axis now carries its unit, the axes of text values (architecture,
    status, yaw policy) none."""
    columns = _data(run / "explore.html")["columns"]
    unit = re.compile(r" \[[^\]]+\]$")
    for c in columns:
        if c["kind"] in ("metric", "axis") and "ticks" not in c:
            assert unit.search(c["short"]), c["short"]
            assert c["short"].endswith(unit.search(c["label"]).group(0)), (c["short"], c["label"])
        else:
            assert "[" not in c["short"], c["short"]
    shorts = {c["name"]: c["short"] for c in columns}
    assert shorts["manipulability"] == "w_s [-]"
    assert shorts["capacity_margin_N"] == "γ [N]"


def test_explorer_fetches_nothing_and_is_rebuilt_alone(run, tmp_path):
    text = (run / "explore.html").read_text()
    assert not re.search(r"<script[^>]*\bsrc=", text) and not re.search(r"<link\b", text)
    csp = re.search(r'http-equiv="Content-Security-Policy" content="([^"]*)"', text).group(1)
    assert "default-src &#39;none&#39;" in csp and "connect-src" not in csp
    # regl (plotly's WebGL layer) compiles its draw commands with new Function: without
    # 'unsafe-eval' the parallel coordinates and the WebGL/3-D plots are blank (see the
    # browser test's control)
    assert "&#39;unsafe-eval&#39;" in csp
    assert "plotly.js v" in text[:300_000]  # embedded, not fetched
    copy = tmp_path / "copy"
    shutil.copytree(run, copy)
    (copy / "explore.html").unlink()
    assert build_explorer(copy).read_bytes() == (run / "explore.html").read_bytes()


#: Scripts put before plotly.js: a browser without WebGL, and one whose WebGL contexts work
#: for a detached canvas (the page's check) but not for plotly's canvases in the page (what a
#: blocklisted GPU or a context without regl's extensions does: plotly shows its notice).
NO_WEBGL = {
    "none": "if (t === 'webgl' || t === 'experimental-webgl') { return null; }",
    "refused": "if ((t === 'webgl' || t === 'experimental-webgl') && this.isConnected) "
    "{ return null; }",
}


@pytest.mark.timeout(300)
@pytest.mark.parametrize("how", sorted(NO_WEBGL))
def test_explorer_without_usable_webgl_draws_the_svg_scatter(chromium, run, tmp_path, how):
    text = (run / "explore.html").read_text()
    start = text.index("<script>\n/**\n* plotly.js")
    shim = (
        "<script>(function () { var get = HTMLCanvasElement.prototype.getContext;"
        " HTMLCanvasElement.prototype.getContext = function (t) { " + NO_WEBGL[how] +
        " return get.apply(this, arguments); }; })();</script>\n"
    )  # fmt: skip
    page = tmp_path / "explore.html"
    page.write_text(text[:start] + shim + text[start:])
    attrs, _ = open_in_chromium(chromium, page, tmp_path / "page", fragment="#selftest")
    assert attrs.get("explorer-ready") == "1", attrs
    assert attrs["errors"] == "0", attrs.get("error-text")
    assert attrs["webgl"] == "0"
    assert attrs.get("webgl-refused") == ("1" if how == "refused" else None)
    # the scatter alone, drawn in SVG (plotly's no-WebGL notice is not counted as a plot)
    assert attrs["plots-expected"] == "1" and attrs["plots"] == "1"
    assert "selected-after" not in attrs  # no parallel coordinates to brush


@pytest.mark.timeout(300)
def test_explorer_in_headless_chromium(chromium, run, tmp_path):
    page = run / "explore.html"
    attrs, requests = open_in_chromium(
        chromium, page, tmp_path / "page", fragment="#selftest", window=(1100, 1250)
    )  # fmt: skip  (the pair side by side)
    assert attrs.get("explorer-ready") == "1", attrs
    assert attrs["errors"] == "0", attrs.get("error-text")
    assert attrs["webgl"] == "1"
    # parallel coordinates, scatter, and the two wrench sets drawn (non-empty svg + canvas)
    assert attrs["plots-expected"] == "4" and attrs["plots"] == "4"
    assert attrs["clipped"] == "0"  # each plot laid out in its box (the 3-D pair side by side)
    # the scatter is coloured by status: one colour per status, not a gradient
    status = next(c for c in _data(page)["columns"] if c["name"] == "status")
    assert len(status["ticks"]) >= 2
    assert attrs["scatter-colours"] == str(len(status["ticks"]))
    assert attrs["fetched"] == "0" and attrs["overflow"] == "0"
    assert [u for u in requests if not u.startswith(("file:", "data:"))] == []
    # the brush on the first axis highlights fewer lines
    assert attrs["selected-before"] == "272"
    assert 0 < int(attrs["selected-after"]) < 272
    # x and y set to two metrics outside the sweep values, status and γ: the hover names
    # them with their units (it named only the sweep values, status and γ)
    assert attrs["hover-names-xy"] == "1", attrs

    # what a person sees (VACTS_UPDATE_SCREENSHOT=1 writes the README's docs/img/explorer.png)
    from PIL import Image

    shot = screenshot_in_chromium(chromium, page, tmp_path / "explorer.png", tmp_path / "shot",
                                  (1100, 1250))  # fmt: skip
    with Image.open(shot) as im:
        assert im.size == (1100, 1250)
        small = np.asarray(im.convert("RGB").resize((110, 125))).reshape(-1, 3)
        assert len(np.unique(small, axis=0)) > 50  # drawn plots, not a blank page
        if os.environ.get("VACTS_UPDATE_SCREENSHOT") == "1":
            dest = ROOT / "docs" / "img" / "explorer.png"
            dest.parent.mkdir(parents=True, exist_ok=True)
            im.convert("P", palette=Image.Palette.ADAPTIVE, colors=96).save(dest, optimize=True)

    # control: the policy without 'unsafe-eval' (it shipped so for a while): regl cannot
    # compile its draw calls, plotly shows its no-WebGL notice; the page says so and draws the
    # scatter in SVG (a canvas that merely exists is not a drawn plot)
    text = page.read_text()
    no_eval = tmp_path / "no-eval.html"
    no_eval.write_text(text.replace(" &#39;unsafe-eval&#39;", "", 1))
    attrs, _ = open_in_chromium(chromium, no_eval, tmp_path / "no-eval", fragment="#selftest")
    assert attrs["errors"] == "0" and attrs["webgl-refused"] == "1", attrs
    assert attrs["plots-expected"] == "1" and attrs["plots"] == "1"

    # control: without plotly.js the same checks fail (an error, no plot, no brush)
    control = tmp_path / "control.html"
    start = text.index("<script>\n/**\n* plotly.js")
    end = text.index("</script>", start)
    control.write_text(text[:start] + "<script>" + text[end:])
    attrs, _ = open_in_chromium(chromium, control, tmp_path / "control", fragment="#selftest")
    assert int(attrs["errors"]) >= 1 and "Plotly" in attrs["error-text"]
    assert attrs.get("plots", "0") == "0" and "selected-after" not in attrs


@pytest.mark.timeout(300)
def test_parallel_coordinates_keep_room_for_each_axis_in_a_narrow_window(chromium, run, tmp_path):
    """The parallel coordinates squeezed their axes to fit the window (17 axes at 800 px,
    the fixture's 11 at 600 px: ~30 px apart): the axis names and the numbers at their ends
    ran into one another.  Each axis keeps its room and the plot scrolls sideways in its own
    box; the page itself does not get wider."""
    page = run / "explore.html"
    n_axes = len(_data(page)["columns"])
    assert n_axes >= 10  # enough axes to crowd a narrow window
    attrs, _ = open_in_chromium(chromium, page, tmp_path / "page", window=(600, 900))
    assert attrs.get("explorer-ready") == "1" and attrs["errors"] == "0", attrs
    assert int(attrs["axis-spacing"]) >= 44, attrs
    assert attrs["overflow"] == "0" and attrs["clipped"] == "0", attrs
    text = page.read_text(encoding="utf-8")
    assert '<div class="scrollx"><div id="parcoords" class="plot">' in text


def test_wrench_set_view_says_what_its_axes_are_and_shows_them(run):
    """The 3-D wrench sets: the page did not say what f_x, f_y, f_z are, and at plotly's
    camera distance a tall W_a (equal scale) ran out of the bottom of its box, cutting off
    the f_x and f_y axes with their titles."""
    text = (run / "explore.html").read_text(encoding="utf-8")
    section = text[text.index('<section id="wrench">') :]
    section = section[: section.index("</section>")]
    assert "f_x, f_y, f_z of the force the cables apply to the payload, in N" in section
    assert "world frame (z up)" in section
    for axis in "xyz":
        assert f'{axis}axis: {{ title: {{ text: "f_{axis} [N]" }} }}' in text
    eye = re.search(r"camera: \{ eye: \{ x: ([\d.]+), y: ([\d.]+), z: ([\d.]+) \} \}", text)
    assert eye, "the wrench-set scenes keep plotly's default camera"
    assert np.linalg.norm([float(v) for v in eye.groups()]) > 1.2 * np.linalg.norm([1.25] * 3)


@pytest.mark.timeout(300)
def test_scatter_menus_stay_beside_their_names_in_a_narrow_window(chromium, run, tmp_path):
    """At 800 px the menus wrapped between 'colour' and its menu: the name ended one line,
    its menu began the next.  Each name and its menu now wrap as one."""
    text = (run / "explore.html").read_text(encoding="utf-8")
    probe = (
        "<script>window.addEventListener('load', function () {"
        " var split = Array.prototype.filter.call(document.querySelectorAll('.controls label'),"
        " function (l) { return l.getClientRects().length > 1; });"
        " document.body.dataset.splitMenus = String(split.length); });</script></body>"
    )
    page = tmp_path / "explore.html"
    page.write_text(text.replace("</body>", probe, 1), encoding="utf-8")
    for width in (800, 600):
        attrs, _ = open_in_chromium(chromium, page, tmp_path / f"w{width}", window=(width, 900))
        assert attrs.get("split-menus") == "0", (width, attrs)
