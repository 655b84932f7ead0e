"""The house page (report.page): autoescaping, strict variables, the offline policy."""

from __future__ import annotations

import base64
import math
import re

import jinja2
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from markupsafe import escape

from tests.support import open_in_chromium
from vacts_design.report.page import (
    CSP,
    Markup,
    count,
    data_uri,
    environment,
    fmt,
    render,
    write_page,
)

CHILD = """{% extends "base.html.j2" %}
{% import "macros.html.j2" as m %}
{% block content %}{% call m.section("a", "Section A") %}<p>{{ body }}</p>{% endcall %}
{{ m.table(["x", "γ [N]"], rows) }}{{ m.figure(1, fig) }}{% endblock %}"""


def _page(**kw):
    values = {
        "title": "T",
        "kind": "test page",
        "version": "0",
        "sections": [("a", "Section A")],
        "body": "b",
        "rows": [["1", "2"]],
        "fig": {"name": "f", "title": "F", "caption": "c", "png": b"\x89PNG", "files": []},
        "csp": CSP,
        "lead": "",
    }
    values.update(kw)
    return environment().from_string(CHILD).render(values)


def test_values_are_escaped_and_markup_is_kept():
    html = _page(title="<script>x</script>", body=Markup("<em>kept</em>"))
    assert "<title>&lt;script&gt;x&lt;/script&gt; — vacts_design test page</title>" in html
    assert "<em>kept</em>" in html
    assert '<li><a href="#a">Section A</a></li>' in html
    assert '<section id="a"><h2>Section A</h2>' in html
    assert "γ [N]" in html


def test_the_page_forbids_the_network_and_embeds_its_figures():
    html = _page()
    assert f'content="{escape(CSP)}"' in html and "default-src 'none'" in CSP
    assert 'src="data:image/png;base64,' + base64.b64encode(b"\x89PNG").decode() in html
    assert "document.body.dataset.ready" in html  # the script the browser tests read


def test_a_misspelt_variable_is_an_error_not_an_empty_string():
    with pytest.raises(jinja2.UndefinedError, match="version"):
        render("base.html.j2", title="T", kind="k", sections=[])


def test_a_failed_figure_says_why():
    html = _page(fig={"name": "f", "title": "F", "png": None, "error": "no such axis"})
    assert 'class="failed"' in html and "<code>no such axis</code>" in html


def test_fmt_and_data_uri():
    assert fmt(None) == fmt(math.nan) == "—"
    assert fmt(1.234567) == "1.235" and fmt(3) == "3" and fmt(True) == "yes"
    assert fmt(math.inf) == "∞" and fmt(-math.inf) == "−∞"
    assert data_uri(b"ab", "text/plain") == "data:text/plain;base64,YWI="


def test_counts_have_thousands_separators_and_margins_keep_their_digits():
    assert count(1_000_000) == "1,000,000" and count(0) == "0" and count(999) == "999"
    assert count(860_566.4) == "860,566" and count(-1234) == "-1,234"
    assert environment().from_string("{{ n | count }}").render(n=691559) == "691,559"
    # a column of margins: 4 significant digits each, trailing zeros kept (1.640, not 1.64)
    assert fmt(1.64, zeros=True) == "1.640" and fmt(1.64) == "1.64"
    assert fmt(180.0, zeros=True) == "180.0" and fmt(1234.0, zeros=True) == "1234"
    assert fmt(-0.5, zeros=True) == "-0.5000" and fmt(0.0, zeros=True) == "0"
    assert fmt(2e-4, zeros=True) == "2.000e-04" and fmt(2e-4) == "2e-04"


# --------------------------------------------------------------------------------------
# fmt: the one number formatter of every report
# --------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("value", "kw", "text"),
    [
        # the study report wrote 5.000e-04, the optimisation and maneuver reports 0.0005
        (5e-4, {}, "5e-04"),
        (0.002462, {}, "0.002462"),
        (7.386e-4, {}, "7.386e-04"),
        (0.00099996, {}, "0.001"),  # rounded first: 1.000e-03 is fixed
        (9.9996, {"zeros": True}, "10.00"),
        (9999.6, {}, "1e+04"),
        (15450.0, {}, "1.545e+04"),
        (123456.0, {"digits": 3}, "1.23e+05"),
        (np.float32(0.1), {}, "0.1"),
        (np.float64(1 / 3), {}, "0.3333"),  # the optimisation report wrote 0.3333333333333333
        (-0.0, {}, "0"),  # not -0
        # the study report wrote — for an infinity, the others ∞
        (math.inf, {}, "∞"),
        (np.float64(-math.inf), {}, "−∞"),
        (np.nan, {}, "—"),
        (np.int64(12345678), {}, "12345678"),
        (np.bool_(False), {}, "no"),
        ("text", {}, "text"),
        # vectors: each number formatted, all in one notation
        ([0.0, 0.0, -0.02], {}, "[0, 0, -0.02]"),  # page.fmt wrote [0.0, 0.0, -0.02]
        ((1e-4, 1.0), {}, "[1e-04, 1e+00]"),
        (np.array([1.5, 2.0]), {"zeros": True}, "[1.500, 2.000]"),
        ([1.0, None, math.nan], {}, "[1, —, —]"),
        # a notation imposed (a column's)
        (406.2, {"notation": "scientific"}, "4.062e+02"),
        (1354.0, {"notation": "fixed"}, "1354"),
        # a column in fixed notation holds a number below 1e-3 only where it is negligible
        # (column_notation): it stays in its own notation, not 0.0000000000001
        (7.386e-4, {"notation": "fixed"}, "7.386e-04"),
        (1e-13, {"notation": "fixed"}, "1e-13"),
    ],
)
def test_fmt_writes_a_value_the_same_way_in_every_report(value, kw, text):
    assert fmt(value, **kw) == text
    if not kw:  # the templates' filter is the same function
        assert environment().from_string("{{ v | fmt }}").render(v=value) == text


def test_fmt_keeps_a_markup_fragment_as_markup():
    cell = Markup("<em>2</em>")
    assert fmt(cell) is cell


def _rounded(v: float, digits: int) -> float:
    return float(f"{v:.{digits - 1}e}")


def _exponent(v: float, digits: int) -> int:
    return int(f"{v:.{digits - 1}e}".split("e")[1])


finite = st.floats(allow_nan=False, allow_infinity=False, min_value=-1e300, max_value=1e300)


@given(finite, st.integers(1, 8))
def test_fmt_gives_the_value_to_its_significant_digits(v, digits):
    """Read back, the text is the value rounded to ``digits`` significant digits; it is in
    scientific notation exactly when the rounded value is below 0.001 or has more integer
    digits than ``digits`` (the threshold the study report had; the other two wrote
    0.0005)."""
    text = fmt(v, digits)
    assert float(text) == _rounded(v, digits), text
    if v == 0:
        assert text == "0"
    else:
        e = _exponent(v, digits)
        assert ("e" in text) == (not -3 <= e < digits), f"{v!r} with {digits} digits: {text}"


@given(finite.filter(lambda v: v != 0), st.integers(1, 8))
def test_fmt_with_zeros_shows_every_significant_digit(v, digits):
    text = fmt(v, digits, zeros=True)
    assert float(text) == _rounded(v, digits), text
    mantissa = text.split("e")[0].lstrip("-").replace(".", "").lstrip("0")
    assert len(mantissa) == digits, f"{v!r} with {digits} digits: {text}"


# --------------------------------------------------------------------------------------
# a table column: one notation (fmt_column, fmt_table; imported in the tests, new with them)
# --------------------------------------------------------------------------------------
def test_a_column_of_reciprocal_manipulability_has_one_notation():
    """The VACTS best designs of paper Fig. 7: 1/w_s from 5.2e-04 to 6.3e-03. The study
    report wrote 0.002462 above 7.386e-04 (the exponent from 1e-3 down); a column is now
    in one notation, every cell with its four significant digits."""
    from vacts_design.report.page import fmt_column

    values = [0.002462, 0.001877, 0.00103, 0.0007386, 0.0005156]
    assert fmt_column(values, zeros=True) == [
        "2.462e-03",
        "1.877e-03",
        "1.030e-03",
        "7.386e-04",
        "5.156e-04",
    ]
    assert fmt_column([2.27, 2.396, 406.2, 1354.0], zeros=True) == [
        "2.270",
        "2.396",
        "406.2",
        "1354",
    ]
    # text, None, NaN, infinities and zero are cells too, and decide nothing
    assert fmt_column([1.5, "none", None, math.nan, -math.inf, 0.0, 3]) == [
        "1.5",
        "none",
        "—",
        "—",
        "−∞",
        "0",
        "3",
    ]
    # a column of vectors: every number of the column in one notation
    assert fmt_column([[0.0, 3e-4], [1.0, 2.5]]) == ["[0, 3e-04]", "[1e+00, 2.5e+00]"]


def test_a_negligible_number_does_not_put_its_column_in_scientific_notation():
    """The optimum designs of ``studies/constrained_width.yaml``: one azimuth of 3.2e-05°
    (zero to the optimiser's tolerance) wrote the whole column as ``1.799e+02``,
    ``-4.499e+01``.  A number below 10^-digits of the column's largest keeps its own
    notation and decides nothing."""
    from vacts_design.report.page import column_notation, fmt, fmt_column

    azimuths = [179.9, -44.99, 3.2e-05, 59.15]
    assert column_notation(azimuths) == "fixed"
    assert fmt_column(azimuths) == ["179.9", "-44.99", "3.2e-05", "59.15"]
    assert fmt_column(azimuths, zeros=True) == ["179.9", "-44.99", "3.200e-05", "59.15"]
    # at 10^-digits of the largest it counts: the column is scientific
    assert fmt_column([2.5, 2.5e-4]) == ["2.5e+00", "2.5e-04"]
    assert fmt_column([[0.0, 2e-4], [1.0, 2.5]]) == ["[0, 2e-04]", "[1, 2.5]"]
    assert fmt([179.9, 3.2e-05]) == "[179.9, 3.2e-05]"
    # a large number always counts
    assert fmt_column([12345.0, 1e-9]) == ["1.234e+04", "1e-09"]


def _notation_of(text: str) -> str:
    return "scientific" if "e" in text else "fixed"


@given(st.lists(finite, min_size=1, max_size=12), st.integers(1, 8), st.booleans())
def test_a_column_reads_back_to_its_values_in_one_notation(values, digits, zeros):
    from vacts_design.report.page import column_notation, fmt_column

    cells = fmt_column(values, digits, zeros=zeros)
    top = max(abs(v) for v in values)
    # the numbers that count: all but those below 10^-digits of the largest
    significant = [v != 0 and abs(v) >= top * 10.0**-digits for v in values]
    shown = {_notation_of(c) for c, s in zip(cells, significant, strict=True) if s}
    assert len(shown) <= 1, cells
    # scientific exactly when one of them could not be written in fixed notation
    needs = any(
        s and not -3 <= _exponent(v, digits) < digits
        for v, s in zip(values, significant, strict=True)
    )
    assert column_notation(values, digits) == ("scientific" if needs else "fixed")
    assert shown <= {column_notation(values, digits)}, cells
    for v, c, s in zip(values, cells, significant, strict=True):
        if v != 0 and not s:  # a negligible number: the column's scientific, else its own
            own = _notation_of(fmt(v, digits))
            assert _notation_of(c) == ("scientific" if needs else own), f"{v!r} → {c} in {cells}"
        assert float(c) == _rounded(v, digits), f"{v!r} → {c} in {cells}"
        if zeros and v != 0:
            mantissa = c.split("e")[0].lstrip("-").replace(".", "").lstrip("0")
            assert len(mantissa) == digits, f"{v!r} → {c} in {cells}"


def test_a_table_is_formatted_column_by_column():
    from vacts_design.report.page import fmt_table

    cell = Markup("<em>a</em>")
    rows = [[cell, 0.5, 2e-4, 4.0], ["b", 12.0, 0.3, 4.25]]
    assert fmt_table(rows, zeros={3}) == [
        [cell, "0.5", "2e-04", "4.000"],
        ["b", "12", "3e-01", "4.250"],
    ]
    assert fmt_table(rows)[0][0] is cell and fmt_table([]) == []


WIDE = """{% extends "base.html.j2" %}
{% import "macros.html.j2" as m %}
{% block content %}{{ m.table(headers, rows, "best") }}{{ m.kv(kv) }}{% endblock %}"""


def test_a_table_wider_than_the_page_scrolls_in_its_box(chromium, tmp_path):
    """17 columns and a sentence per row (the optimisation report's best designs), and a
    long unbreakable value in a key-value table: the page keeps the window's width (the
    table scrolls sideways in its own box); without the house rules for them it does not."""
    headers = [f"inclination θ (cable {k}) [°]" for k in range(16)] + ["note"]
    note = "no admissible design: the least-infeasible one breaks fits == true (violation 0.09)"
    rows = [[f"{k}.{j:02d}" for j in range(16)] + [note] for k in range(5)]
    kv = [("values", ",".join(str(0.1 * k) for k in range(80)))]
    html = environment().from_string(WIDE).render(
        title="T", kind="test page", version="0", sections=[], csp=CSP, lead="",
        headers=headers, rows=rows, kv=kv,
    )  # fmt: skip
    assert html.count('<div class="wide"><table class="best">') == 1
    page = tmp_path / "wide.html"
    page.write_text(html)
    attrs, _ = open_in_chromium(chromium, page, tmp_path / "page")
    assert attrs["ready"] == "1" and attrs["overflow"] == "0", attrs
    # control: the same page without the rules for wide tables and key-value cells
    css = re.compile(r"\.wide \{[^}]*\}|table\.kv td \{[^}]*\}")
    assert len(css.findall(html)) == 3  # .wide, its print rule, table.kv td
    control = tmp_path / "control.html"
    control.write_text(css.sub("", html))
    attrs, _ = open_in_chromium(chromium, control, tmp_path / "control")
    assert int(attrs["overflow"]) > 100, attrs


def test_write_page_is_atomic(tmp_path):
    out = write_page(tmp_path / "p.html", "x")
    assert out.read_text() == "x" and [p.name for p in tmp_path.iterdir()] == ["p.html"]


def test_compiled_templates_are_cached_and_an_edited_template_is_compiled_again(
    tmp_path, monkeypatch
):
    from vacts_design.report import page

    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    templates = tmp_path / "templates"
    templates.mkdir()
    (templates / "t.j2").write_text("{{ x }} one", encoding="utf-8")
    cache = page._bytecode_cache()
    assert cache is not None
    where = tmp_path / "cache" / "vacts_design" / "templates"

    def env():
        return jinja2.Environment(loader=jinja2.FileSystemLoader(templates), bytecode_cache=cache)

    assert env().get_template("t.j2").render(x=1) == "1 one"
    entries = sorted(where.iterdir())
    assert len(entries) == 1 and entries[0].stat().st_size > 0
    assert env().get_template("t.j2").render(x=2) == "2 one"  # from the cache
    (templates / "t.j2").write_text("{{ x }} two", encoding="utf-8")
    assert env().get_template("t.j2").render(x=3) == "3 two"  # the checksum changed


def test_no_template_cache_where_none_can_be_made(tmp_path, monkeypatch):
    from vacts_design.report import page

    blocker = tmp_path / "file"
    blocker.write_text("", encoding="utf-8")
    monkeypatch.setenv("XDG_CACHE_HOME", str(blocker))  # a file, not a directory
    assert page._bytecode_cache() is None
    assert render("base.html.j2", title="T", kind="k", version="0", sections=[])  # still renders
