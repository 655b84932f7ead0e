"""The self-contained HTML report of a run directory (``vacts report RUN_DIR``).

:func:`build_report` reads only what the run stored — the columns of ``results.parquet`` that
its figures and tables need (:class:`~vacts_design.report.table.Columns`: text columns as
integer codes), ``designs/*.json``, ``study.yaml``, ``system.yaml``, ``provenance.json`` —
gives the study's figures (``figures/NAME.png`` at 150 dpi and ``.svg``), writes
``report.html`` from the template ``templates/report.html.j2`` and the interactive explorer
``explore.html`` (:mod:`vacts_design.report.explore`).  It never evaluates the model, so a
report can be rebuilt anywhere the run directory is copied; it is byte-stable (the same run
directory gives the same files: the page carries the run's provenance time, not the build
time).

A figure is drawn only when what it shows changed: its data
(:mod:`vacts_design.report.plotdata`, no matplotlib) names its files in the run's figure
cache (:mod:`vacts_design.report.drawing`, ``.cache/figures/``); the figures the cache lacks
are drawn by a forked drawing process (or here, ``jobs=1``) while the report builds its
tables and the explorer.  A rebuild of an unchanged run directory draws nothing and does not
import matplotlib.

The HTML embeds every image as a base64 ``data:`` URI, carries its CSS inline and a
Content-Security-Policy that forbids fetching anything (``templates/base.html.j2``).
"""

from __future__ import annotations

import difflib
import os
import re
import traceback
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..base.errors import ConfigError, RunError
from ..config.paths import format_path, parse_path
from . import plotdata as plots
from .drawing import PRELOAD, PRELOAD_3D, Drawer, FigureCache, Forked, drawing_jobs
from .page import Markup, column_notation, count, fmt, fmt_column, fmt_table, render, write_page
from .plotdata import PlotData
from .table import _NUMPY_OF, EXCLUDED, Columns, _numpy, bitmap
from .table import read_json as _json
from .table import read_yaml as _yaml

__all__ = ["build_report", "read_results"]

TOP_N = 10
#: Rows of a table of the designs behind a figure's points (``list: true``), at most.
ARGMAX_ROWS = 500


@dataclass
class _Fig:
    name: str
    title: str
    caption: str | Markup  # until the figure is drawn: the caption without its notes
    png: bytes | None = None
    error: str | None = None
    files: list[str] = field(default_factory=list)
    argmax: dict[str, Any] | None = None
    data: PlotData | None = None
    key: str = ""


class _Figures:
    """The figures of one report: taken from the cache or drawn by ``drawer`` (once each)."""

    def __init__(self, run: Path, cache: FigureCache, drawer: Drawer):
        self.figdir = run / "figures"
        self.cache = cache
        self.drawer = drawer
        self.items: list[_Fig] = []
        self.submitted: set[str] = set()

    def add(self, fig: _Fig, data: PlotData) -> _Fig:
        fig.data, fig.key = data, data.key()
        fig.files = [f"figures/{fig.name}.png", f"figures/{fig.name}.svg"]
        if fig.key not in self.submitted and not self.cache.has(fig.key):
            self.drawer.submit(data, self.cache, fig.key)
            self.submitted.add(fig.key)
        self.items.append(fig)
        return fig

    def finish(self) -> None:
        """Wait for the drawings; copy every figure's files into ``figures/``, complete its
        caption with the notes of its drawing, read its PNG."""
        errors = self.drawer.finish()
        for f in self.items:
            assert f.data is not None  # set by add
            if f.key in errors:
                f.png, f.files, f.error = None, [], errors[f.key]
                continue
            notes = _notes([*f.data.notes, *self.cache.notes(f.key)])
            f.caption = f.caption.rstrip() + (" " if f.caption.strip() and notes else "") + notes
            png, _ = self.cache.install(f.key, self.figdir / f.name)
            f.png = png.read_bytes()

    def keys(self) -> set[str]:
        return {f.key for f in self.items if f.error is None}


# --------------------------------------------------------------------------------------
# reading the run directory
# --------------------------------------------------------------------------------------
def read_results(path: str | Path, columns: Sequence[str] | None = None) -> dict[str, np.ndarray]:
    """``results.parquet`` as a mapping column → numpy array (text columns as ``object``).

    ``columns``: the names to read (default all); a name the table lacks is a ConfigError
    that names it and the nearest column names (pyarrow alone would leave it out).

    For large tables prefer :class:`~vacts_design.report.table.Columns` (columns on demand,
    text as integer codes)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    if isinstance(columns, str):
        raise ConfigError(
            "read_results()", "columns", f"a list of column names (columns=[{columns!r}])", columns
        )
    try:  # (ParquetFile.read: read_table imports pyarrow.dataset, to_numpy pandas)
        pf = pq.ParquetFile(path)
        names = pf.schema_arrow.names
        for i, name in enumerate(columns or ()):
            if name not in names:
                near = difflib.get_close_matches(str(name), names, n=3, cutoff=0.5)
                hint = f" (nearest: {', '.join(near)})" if near else ""
                raise ConfigError(
                    "read_results()", f"columns[{i}]", f"a column of {path}{hint}", name
                )
        table = pf.read(columns=list(columns) if columns is not None else None)
    except ConfigError:
        raise
    except Exception as exc:  # pyarrow raises several types for a bad file
        raise RunError(f"{path}: cannot read the results table: {exc}") from exc
    out = {}
    for name in table.column_names:
        col = table.column(name)
        if str(col.type) in _NUMPY_OF:
            arr = _numpy(col)
        elif pa.types.is_boolean(col.type) and not col.null_count:
            arr = _bools(col)
        elif pa.types.is_dictionary(col.type):
            arr = _texts(col)
        else:  # anything else as pyarrow converts it
            arr = col.to_numpy(zero_copy_only=False)
            if arr.dtype == object:
                arr = np.array(["" if v is None else v for v in arr], dtype=object)
        out[name] = arr
    return out


def _bools(col: Any) -> NDArray[np.bool_]:
    """A boolean Arrow column without nulls as numpy: its bit-packed buffers unpacked."""
    parts = [bitmap(c.buffers()[1], c.offset, len(c)) for c in col.chunks]
    return np.concatenate(parts) if parts else np.empty(0, bool)


def _texts(col: Any) -> NDArray[np.object_]:
    """A dictionary-encoded text column as an object array ('' for nulls): each chunk's
    labels gathered by its indices (one Python string per label, not per row)."""
    parts = []
    for chunk in col.chunks:
        labels = ["" if v is None else v for v in chunk.dictionary.to_pylist()]
        table = np.array([*labels, ""], dtype=object)
        idx = _numpy(chunk.indices)
        if idx.dtype.kind == "f":  # nulls: NaN indices, the '' at the end
            idx = np.where(np.isnan(idx), len(labels), idx)
        parts.append(table[idx.astype(np.int64)])
    return np.concatenate(parts) if parts else np.empty(0, object)


# --------------------------------------------------------------------------------------
# formatting helpers
# --------------------------------------------------------------------------------------
def _code(text: Any) -> Markup:
    return Markup("<code>{}</code>").format(text)


def _span(text: Any, title: str = "", cls: str = "") -> Markup:
    if cls:
        return Markup('<span class="{}">{}</span>').format(cls, text)
    return Markup('<span title="{}">{}</span>').format(title, text)


def _slug(text: str) -> str:
    s = re.sub(r"\[\*\]", "", text.lower())
    s = re.sub(r"[^a-z0-9_.-]+", "-", s).strip("-.")
    return s or "figure"


def _leaf(key: str) -> str:
    return re.sub(r"\[[^\]]*\]", "", key.split(".")[-1])


def _axis_value(cols: Columns, key: str, row: int) -> Any:
    """The value of sweep axis ``key`` at ``row`` in the unit of its label (a list for a
    vector axis), for :func:`~vacts_design.report.page.fmt_column`."""
    names = plots.axis_columns(cols.keys(), key)
    scale = plots.axis_scale(key)
    vals = []
    for c in names:
        v = cols.value(c, row)
        if isinstance(v, (int, float)) and not isinstance(v, bool):
            v = float(v) * (scale if len(names) == 1 else 1.0)
        vals.append(v)
    return vals[0] if len(vals) == 1 else vals


def _axis_header(key: str, cols: Columns) -> Markup:
    names = plots.axis_columns(cols.keys(), key)
    label = plots.axis_label(key, text=all(cols.is_text(c) for c in names))
    if len(names) > 1:
        label += " (x, y, z)"
    return _span(label, title=key)


def _limits_text(names: Sequence[str]) -> str:
    names = [str(n).replace("_", " ") for n in names]
    if not names:
        return ""
    if len(set(names)) == 1:
        return names[0] + (f" (all {len(names)} cables)" if len(names) > 1 else "")
    return ", ".join(f"{k + 1}: {n}" for k, n in enumerate(names))


def _has_axis(cols: Mapping[str, Any], key: str) -> bool:
    try:
        plots.axis_columns(cols.keys(), key)
        return True
    except KeyError:
        return False


def _limit_columns(cols: Mapping[str, Any]) -> list[str]:
    return sorted(
        (c for c in cols.keys() if re.fullmatch(r"limit_hi\[\d+\]", c)),
        key=lambda c: int(c[9:-1]),
    )


# --------------------------------------------------------------------------------------
# figures
# --------------------------------------------------------------------------------------
def _hue_words(hue: Any) -> str:
    keys = [hue] if isinstance(hue, str) else list(hue or [])
    names = [
        "architecture" if k == "architecture" else plots.axis_label(k).split(" [")[0] for k in keys
    ]
    return " and ".join(names)


def _make_figures(
    run: Path, study: dict, cols: Columns, designs: dict, figs: _Figures
) -> list[_Fig]:
    figdir = run / "figures"
    figdir.mkdir(exist_ok=True)
    for old in list(figdir.glob("*.png")) + list(figdir.glob("*.svg")):
        old.unlink()
    name = str(study.get("name") or run.name)
    axes = list((study.get("sweep") or {}).keys())
    declared = list(study.get("plots") or [])
    if not declared and axes and "capacity_margin_N" in cols:
        declared = [
            {"type": "line", "x": axes[0], "y": "capacity_margin", "mark": "optimum", "list": True}
        ]
    out: list[_Fig] = []
    for i, spec in enumerate(declared, start=1):
        spec = _canonical_axes(dict(spec), axes)
        kind = str(spec.get("type", "?"))
        try:
            if kind == "line":
                out.append(_line(figs, i, spec, cols, axes, name))
            elif kind == "heatmap":
                out.append(_heatmap(figs, i, spec, cols, axes, name))
            elif kind == "spaces":
                out.extend(_spaces(figs, i, spec, designs, name))
            else:
                out.append(_Fig(f"{i:02d}-{_slug(kind)}", f"plot {i}", "", error="unknown type"))
        except Exception as exc:  # one bad declaration must not lose the whole report
            detail = f"{type(exc).__name__}: {exc}"
            if os.environ.get("VACTS_DEBUG") == "1":
                detail += "\n" + traceback.format_exc()
            out.append(_Fig(f"{i:02d}-{_slug(kind)}", f"plot {i} ({kind})", "", error=detail))
    return out


def _base(spec: Mapping[str, Any], i: int, auto: str) -> str:
    """File name (no suffix) of a figure: the plot's ``name`` or ``NN-auto``."""
    name = spec.get("name")
    return _slug(str(name)) if name else f"{i:02d}-{auto}"


def _canonical_axes(spec: dict, axes: list[str]) -> dict:
    """Plot axis names spelled as the sweep keys (the results column names)."""
    norm = {re.sub(r"[\s'\"]", "", k): k for k in axes}

    def fix(v: Any) -> Any:
        if isinstance(v, str) and v not in axes:
            return norm.get(re.sub(r"[\s'\"]", "", v), v)
        return v

    out = dict(spec)
    for key in ("x", "y"):
        if key in out:
            out[key] = fix(out[key])
    hue = out.get("hue")
    if isinstance(hue, list):
        out["hue"] = [fix(h) for h in hue]
    elif isinstance(hue, str):
        out["hue"] = fix(hue)
    if isinstance(out.get("at"), Mapping):
        out["at"] = {fix(k): v for k, v in out["at"].items()}
    return out


def _notes(notes: Sequence[str]) -> str:
    return " ".join(n[:1].upper() + n[1:].rstrip(".") + "." for n in notes)


def _argmax_table(
    data: PlotData,
    spec: Mapping[str, Any],
    cols: Columns,
    axes: list[str],
    x: str,
    ycol: str,
    y2: str = "",
) -> dict[str, Any] | None:
    """The design behind each point of a figure (``list: true``): curve, x, value, row."""
    if not spec.get("list") or not data.argmax:
        return None
    items = data.argmax
    if spec.get("reduce") == "mean":
        return None
    keys = [k for k in axes if _has_axis(cols, k)]
    head: list[Any] = ["curve" if not y2 else "panel", plots.axis_label(x)]
    if y2:
        head.append(plots.axis_label(y2))
    head += [plots.metric_label(ycol) if ycol in cols else ycol, "point"]
    head += [_axis_header(k, cols) for k in keys]
    head += ["status"]
    rows = []
    for it in items[:ARGMAX_ROWS]:
        r = int(it["row"])
        cells: list[Any] = [it["curve"], it["x"], *([it.get("y")] if y2 else []), it["value"]]
        cells.append(cols.value("point", r) if "point" in cols else str(r))
        cells += [_axis_value(cols, k, r) for k in keys]
        cells.append(cols.value("status", r) if "status" in cols else "ok")
        rows.append(cells)
    rows = fmt_table(rows, zeros={3 if y2 else 2})  # one notation a column; the value's digits
    more = len(items) - len(rows)
    return {"headers": head, "rows": rows, "more": more, "total": len(items)}


def _line(figs: _Figures, i, spec, cols: Columns, axes, study) -> _Fig:
    x, y = spec["x"], spec["y"]
    data = plots.line_data(
        cols,
        x=x,
        y=y,
        hue=spec.get("hue"),
        axes=axes,
        architecture=spec.get("architecture"),
        title=spec.get("title"),
        study=study,
        mark=spec.get("mark"),
        reference=spec.get("reference"),
        xscale=spec.get("xscale"),
        yscale=spec.get("yscale"),
        reduce=spec.get("reduce"),
        at=spec.get("at"),
    )
    try:
        ycol = plots.resolve_column(list(cols.keys()), y)
        metric = plots.metric_label(ycol).split(" [")[0]
    except KeyError:  # y is a sweep axis
        ycol = plots.axis_columns(cols.keys(), y)[0]
        metric = plots.axis_label(y).split(" [")[0]
    xl = plots.axis_label(x).split(" [")[0]
    title = spec.get("title") or f"{metric} against {xl}"
    hue = _hue_words(spec.get("hue"))
    # (the title says "γ against θ" unless the study gave its own; the reduction over the
    # hidden axes is a note of the data, added with the drawing's notes)
    parts = [f"{metric[:1].upper() + metric[1:]} against {xl}."] if spec.get("title") else []
    if hue:
        parts.append(f"One curve per {hue}.")
    if ycol.startswith("capacity_margin"):
        parts.append("Shaded below the γ = 0 line: infeasible designs (γ < 0).")
    if spec.get("mark") == "optimum":
        parts.append("Stars mark the best point of each curve.")
    cap = " ".join(parts)
    base = _base(spec, i, f"line-{_slug(y)}-vs-{_slug(_leaf(x))}")
    table = _argmax_table(data, spec, cols, axes, x, ycol)
    return figs.add(_Fig(base, title, cap, argmax=table), data)


def _heatmap_key(
    panels: Sequence[Mapping[str, Any]], colours: Mapping[str, Any] | None = None
) -> str:
    """The caption's key to a γ heatmap: what its panels draw, nothing they do not (the
    caption listed grey and dotted cells and the γ = 0 line of every heatmap), and whether
    the two sides of the colour bar have their own scales (``colours``: lo, hi)."""
    bad = line = grey = void = False
    for p in panels:
        Z = np.asarray(p["Z"], dtype=float)
        empty = np.asarray(p.get("void", np.zeros(Z.shape, bool)), dtype=bool)
        hatched = bool(np.asarray(p["bad"]).any())
        bad |= hatched
        # as figures._draw_heatmap: the line where a grid of 2 × 2 cells or more crosses 0
        line |= hatched and min(Z.shape) >= 2 and bool(np.nanmax(Z, initial=-np.inf) > 0)
        grey |= bool((np.isnan(Z) & ~empty).any())
        void |= bool(empty.any())
    key = ["Colour centred at γ = 0 (blue feasible, red infeasible)"]
    lo, hi = (colours or {}).get("lo"), (colours or {}).get("hi")
    if lo is not None and hi is not None and not np.isclose(-float(lo), float(hi)):
        key[0] += f", each side on its own scale (blue up to {fmt(hi)} N, red down to {fmt(lo)} N)"
    if bad:
        key.append(
            "hatched: infeasible region (γ < 0)"
            + (" bounded by the black γ = 0 line" if line else "")
        )
    if grey:
        key.append("grey: not computable")
    if void:
        key.append("dotted: no admissible design (every design of the cell excluded)")
    return "; ".join(key) + "."


def _heatmap(figs: _Figures, i, spec, cols: Columns, axes, study) -> _Fig:
    x, y = spec["x"], spec["y"]
    z = spec.get("z", "capacity_margin")
    arch = spec.get("architecture")
    data = plots.heatmap_data(
        cols,
        x=x,
        y=y,
        z=z,
        axes=axes,
        architecture=arch,
        title=spec.get("title"),
        study=study,
        xscale=spec.get("xscale"),
        yscale=spec.get("yscale"),
        reduce=spec.get("reduce"),
        at=spec.get("at"),
    )
    zcol = plots.resolve_column(list(cols.keys()), z)
    metric = plots.metric_label(zcol).split(" [")[0]
    xl = plots.axis_label(x).split(" [")[0]
    yl = plots.axis_label(y).split(" [")[0]
    who = f" ({arch.upper()})" if arch else ""
    title = spec.get("title") or f"{metric} over {xl} and {yl}{who}"
    parts = (
        [f"{metric[:1].upper() + metric[1:]} over {xl} and {yl}{who}."] if spec.get("title") else []
    )
    if zcol.startswith("capacity_margin"):
        parts.append(_heatmap_key(data.params["panels"], data.params["colours"]))
    parts.append("The star marks the best cell.")  # + the notes, once drawn
    cap = " ".join(parts)
    auto = f"heatmap-{_slug(z)}-{_slug(_leaf(x))}-{_slug(_leaf(y))}"
    base = _base(spec, i, auto + (f"-{_slug(arch)}" if arch else ""))
    table = _argmax_table(data, spec, cols, axes, x, zcol, y2=y)
    return figs.add(_Fig(base, title, cap, argmax=table), data)


def _spaces(figs: _Figures, i, spec, designs, study) -> list[_Fig]:
    label = str(spec["design"])
    mine = {k: v for k, v in designs.items() if k.rsplit("-", 1)[0] == label}
    if not mine:
        have = ", ".join(sorted(designs)) or "none"
        raise KeyError(f"no exported design '{label}' in designs/ (exported: {have})")
    out = []
    for key in sorted(mine):
        d = mine[key]
        arch = str(d.get("architecture", key.rsplit("-", 1)[-1]))
        data = plots.spaces_data(d, label=label, study=study)
        where = d.get("sweep") or d.get("values") or d.get("sweep_values") or {}
        at = ", ".join(plots.format_value(k, _tuple(v)) for k, v in where.items())
        cap = (
            f"The four spaces of wrench analysis (paper Fig. 5) of design '{label}' "
            f"({arch.upper()}{', ' + at if at else ''}). "
            "(a) Propeller space P: the thrust hypercube of the first three propellers of "
            "multirotor 1. (b) Thrust space H: the box of the multirotors' thrust windows at the "
            "upper tension bounds, with the thrust each needs there. (c) Tension space T: the "
            "box of tension intervals, its upper corner and the minimum-norm tension producing "
            "the task wrench. (d) The available wrench set W_a (the zonotope image of T), the "
            "task wrench and the ball of radius |γ| around it (green: inside, red: outside). "
        )  # + the notes, once drawn
        base = _base(spec, i, f"spaces-{_slug(label)}") + f"-{_slug(arch)}"
        title = f"Four spaces of design '{label}' ({arch.upper()})"
        out.append(figs.add(_Fig(base, title, cap), data))
    return out


# --------------------------------------------------------------------------------------
# sections (data for templates/report.html.j2)
# --------------------------------------------------------------------------------------
def _system_rows(system: dict) -> list[tuple[str, Any]]:
    if not system:
        return []
    rows: list[tuple[str, Any]] = []
    rows.append(("architecture", str(system.get("architecture", "—")).upper()))
    pay = system.get("payload") or {}
    kind = str(pay.get("type", "—")).replace("_", " ")
    rows.append(("payload", f"{kind}, {fmt(pay.get('mass'))} kg"))
    quads = system.get("quadrotors") or []
    cables = system.get("cables") or []
    rows.append(("multirotors / cables", f"{len(quads)} / {len(cables)}"))
    if quads:
        q = quads[0]
        same = all(qq == q for qq in quads)
        tag = "each" if same else "multirotor 1"
        rows.append(
            (
                f"multirotor ({tag})",
                f"mass {fmt(q.get('mass'))} kg, COM {fmt(q.get('com'))} m, "
                f"layout {q.get('layout', '—')}, arm {fmt(q.get('arm_length'))} m, "
                f"propeller thrust [{fmt(q.get('thrust_min'))}, {fmt(q.get('thrust_max'))}]"
                f" N, yaw {q.get('yaw', '—')}",
            )
        )
        for k, w in enumerate(q.get("winches") or []):
            rows.append(
                (
                    f"winch {k + 1} ({tag})",
                    f"mass {fmt(w.get('mass'))} kg, drum radius {fmt(w.get('drum_radius'))}"
                    f" m, offset {fmt(w.get('offset'))} m, RotZ {fmt(w.get('rot_z'))}°, "
                    f"exit {w.get('exit', '—')}, torque ≤ {fmt(w.get('torque_max'))} N·m",
                )
            )
    if cables:
        rows.append(
            (
                "cables (azimuth / inclination / length)",
                "; ".join(
                    f"{k + 1}: {fmt(c.get('azimuth'))}° / {fmt(c.get('inclination'))}° / "
                    f"{fmt(c.get('length'))} m"
                    for k, c in enumerate(cables)
                ),
            )
        )
    rows.append(("minimum tension", f"{fmt(system.get('tension_min'))} N"))
    task = system.get("task") or {}
    if task.get("external_wrench") is not None:
        rows.append(("external wrench set", fmt(task.get("external_wrench"))))
    return rows


def _points(cols: Columns, archs: list[str]) -> int:
    """Design points: rows / architectures (a run stores every point once per architecture)."""
    a = max(len(archs), 1)
    if cols.rows % a == 0:
        return cols.rows // a
    return len(cols.column_grid("point")) if "point" in cols else cols.rows  # pragma: no cover


def _study_section(study: dict, cols: Columns, archs: list[str]) -> dict[str, Any]:
    rows: list[tuple[str, Any]] = []
    if study.get("system"):
        rows.append(("system config", _code(study["system"])))
    if study.get("set"):
        parts = [Markup("{} = {}").format(_code(k), fmt(v)) for k, v in study["set"].items()]
        rows.append(("fixed overrides", Markup("<br>").join(parts)))
    compare = study.get("compare") or archs
    rows.append(("architectures", ", ".join(str(a).upper() for a in compare)))
    if study.get("metrics"):
        rows.append(("metrics", ", ".join(map(str, study["metrics"]))))
    rows.append(
        ("design points × architectures", f"{count(_points(cols, archs))} × {len(archs) or 1} rows")
    )
    if study.get("zip"):
        rows.append(("zipped axes", "; ".join(" + ".join(g) for g in study["zip"])))
    axes = list((study.get("sweep") or {}).keys())
    arows = []
    for key in axes:
        try:
            names = plots.axis_columns(cols.keys(), key)
        except KeyError:
            arows.append([_code(key), "—", "not in results", ""])
            continue
        g = cols.grid(names)
        n = len(g)
        if len(names) == 1:
            vals = g.values
            try:
                sc = plots.axis_scale(key)
                rng = " … ".join(fmt_column([float(vals[0]) * sc, float(vals[-1]) * sc]))
            except (TypeError, ValueError):
                rng = ", ".join(map(str, vals[:6]))
        else:
            rng = "; ".join(fmt_column([list(r) for r in g.values[:6]])) + (" …" if n > 6 else "")
        text = all(cols.is_text(c) for c in names)
        arows.append([_code(key), plots.axis_label(key, text=text), str(n), rng])
    return {"rows": rows, "axes": arows}


def _overview(cols: Columns) -> dict[str, Any] | None:
    if "architecture" not in cols:
        return None
    sc = plots.status_counts(cols)
    statuses = sc["statuses"]
    best: dict[str, str] = {}
    if "capacity_margin_N" in cols:
        arch, archs = plots.arch_codes(cols)
        g = cols.numeric("capacity_margin_N")
        ok = np.isfinite(g) & cols.admissible()
        top = np.full(len(archs), -np.inf)
        for i in range(len(archs)):  # (few architectures: a masked max each, no ufunc.at)
            sel = g[ok & (arch == i)] if len(archs) > 1 else g[ok]
            if sel.size:
                top[i] = sel.max()
        cells = fmt_column([float(t) for t in top])  # one notation for the architectures
        best = {
            a: (f"{c} N" if np.isfinite(t) else "—")
            for a, t, c in zip(archs, top, cells, strict=True)
        }
    rows = []
    for a in sc["architectures"]:
        c = sc["counts"][a]
        rows.append([a.upper(), count(sum(c.values())), *(count(c[s]) for s in statuses)])
        rows[-1].append(best.get(a, "—"))
    return {"headers": ["architecture", "designs", *statuses, "best admissible γ"], "rows": rows}


def _top(g: NDArray, idx: NDArray, k: int) -> NDArray:
    """The rows of ``idx`` with the ``k`` largest ``g``, by γ then row (ties at the k-th
    value: the first rows).  The k-th largest of a strided sample of the rows bounds the
    k-th largest of all from below: only the rows at or above it are sorted (one comparison
    pass over the rows, no partition of all of them)."""
    gi = g[idx]
    if idx.size > k:
        sample = gi[:: idx.size // TOP_SAMPLE] if idx.size > 16 * TOP_SAMPLE else gi
        if sample.size >= k:
            bound = np.partition(sample, sample.size - k)[sample.size - k]
            keep = np.flatnonzero(gi >= bound)
            idx, gi = idx[keep], gi[keep]
    return idx[np.lexsort((idx, -gi))[:k]]


#: Rows of the strided sample of :func:`_top`.
TOP_SAMPLE = 4096


def _best_tables(cols: Columns, study: dict) -> dict[str, Any]:
    if "capacity_margin_N" not in cols:
        return {"missing": True, "tables": []}
    axes = [k for k in (study.get("sweep") or {}) if _has_axis(cols, k)]
    g = cols.numeric("capacity_margin_N")
    arch, archs = plots.arch_codes(cols)
    extra = [c for c in ("reciprocal_manipulability", "manipulability") if c in cols] + [
        c for c in cols.keys() if c.startswith("wrench_volume")
    ]
    limcols = _limit_columns(cols)
    admissible = cols.admissible()
    n_excluded = int(np.count_nonzero(~admissible))
    tables = []
    for ai, a in enumerate(archs):
        head: list[Any] = ["rank", "point", *(_axis_header(k, cols) for k in axes), "γ [N]"]
        head += ["status", *(plots.metric_label(c) for c in extra)]
        if limcols:
            head.append("limit setting t̄ (per cable)")
        mine = arch == ai
        idx = np.flatnonzero(mine & np.isfinite(g) & admissible)
        total = int(np.count_nonzero(mine))
        n_adm = int(np.count_nonzero(mine & admissible))
        if idx.size == 0:
            tables.append({"arch": a.upper(), "empty": True, "text": _no_ranking(n_adm, total)})
            continue
        k = min(TOP_N, idx.size)
        order = _top(g, idx, k)  # by γ, ties by row
        rows = []
        for rank, r in enumerate(order, start=1):
            r = int(r)
            status = cols.value("status", r) if "status" in cols else "ok"
            cells: list[Any] = [str(rank), cols.value("point", r) if "point" in cols else r]
            cells += [_axis_value(cols, key, r) for key in axes]
            cells += [g[r], status, *(cols.value(c, r) for c in extra)]
            if limcols:
                cells.append(_limits_text([cols.value(c, r) for c in limcols]))
            rows.append(cells)
        # one notation a column; γ and the metrics with all their digits (0.3940, 2.270)
        gi = 2 + len(axes)
        rows = fmt_table(rows, zeros={gi, *range(gi + 2, gi + 2 + len(extra))})
        for cells in rows:
            cells[gi] = _span(cells[gi], cls="ok" if cells[gi + 1] == "ok" else "bad")
        tables.append(
            {
                "arch": a.upper(),
                "empty": False,
                "heading": f"{a.upper()} — {_ranked(len(order), idx.size, n_adm, total)}",
                "headers": head,
                "rows": rows,
            }
        )
    return {"missing": False, "tables": tables, "excluded": n_excluded}


def _ranked(k: int, ranked: int, admissible: int, total: int) -> str:
    """What a table of the best designs ranks: ``k`` of the ``ranked`` rows (admissible,
    with a computed γ) of an architecture's ``total``, ``admissible`` of them not excluded:
    "top 10 of 54 designs by γ" when every design is ranked, else "top 10 of the 18
    admissible designs by γ (54 designs in all)" or "... of the 40 designs with a computed γ
    (54 designs in all)"."""
    if ranked == total:
        what = "design"
    elif ranked == admissible:
        what = "admissible design"
    elif admissible == total:
        what = "design with a computed γ"
    else:
        what = "admissible design with a computed γ"
    noun = what.replace("design", "designs", 1) if ranked != 1 else what
    if k < ranked:
        lead = f"top {k} of {'' if ranked == total else 'the '}{count(ranked)} {noun}"
    else:
        lead = f"{'all ' if ranked > 1 else ''}{count(ranked)} {noun}"
    by = "" if what.endswith("γ") else " by γ"  # (the ranking is by the γ it names)
    return lead + by + ("" if ranked == total else f" ({count(total)} designs in all)")


def _no_ranking(admissible: int, total: int) -> str:
    """Why an architecture's table of the best designs is empty."""
    if admissible == 0:
        return "No admissible design: " + (
            f"all {count(total)} designs are excluded." if total > 1 else "the design is excluded."
        )
    if admissible < total:
        return f"No admissible design with a computed γ ({count(total)} designs in all)."
    return "No design with a computed γ."


def _limits_section(cols: Columns, study_name: str, figs: _Figures) -> dict[str, Any]:
    cnt = plots.limit_counts(cols)
    archs = cnt["architectures"]
    out: dict[str, Any] = {"rows": cnt["rows"], "not_ok": cnt["not_ok"], "fig": None}
    what = out["what"] = cnt["not_ok_text"]  # "infeasible", or "not ok (excluded, ...)"
    out["title"] = (
        "What limits the infeasible designs" if what == "infeasible" else
        "What limits the designs that are not ok"
    )  # fmt: skip
    out["reasons"] = {
        "headers": ["reason", *(a.upper() for a in archs), "total"],
        "rows": [
            [r, *(count(v.get(a, 0)) for a in archs), count(sum(v.values()))]
            for r, v in cnt["reasons"].items()
        ],
    }
    which = "infeasible designs" if what == "infeasible" else "designs that are " + what
    out["scope"] = which if cnt["limits_scope"] == "infeasible" else "all designs"
    out["limits"] = {
        "headers": ["binding limit", *(a.upper() for a in archs), "total"],
        "rows": [
            [k.replace("_", " "), *(count(v.get(a, 0)) for a in archs), count(sum(v.values()))]
            for k, v in cnt["limits"].items()
        ],
    }
    if cnt["not_ok"] or cnt["limits"]:
        data = plots.limits_data(cols, study=study_name, counts=cnt)
        if cnt["limits"]:  # both panels
            cap = (
                f"(a) Number of {which} per reason, per architecture. (b) The limit that "
                "sets each cable's upper tension bound t̄ (propeller saturation, winch torque, "
                f"…), counted over the {out['scope']}."
            )
        else:  # the run did not record the binding limits: panel (a) alone
            cap = (
                f"Number of {which} per reason, per architecture. Not shown: the limit that "
                "sets each cable's upper tension bound t̄ (the study's metrics do not include "
                "limits)."
            )
        out["fig"] = figs.add(_Fig("limits", "What limits the designs", cap), data)
    return out


def _bounds(d: Mapping[str, Any]) -> list[Any]:
    """A design's tension intervals ``[[lo, hi], ...]`` (``tension_bounds``, or the
    ``tension_lo`` and ``tension_hi`` lists)."""
    lo, hi = d.get("tension_lo") or [], d.get("tension_hi") or []
    return list(d.get("tension_bounds") or zip(lo, hi, strict=False))


def _designs_section(run: Path, designs: dict) -> dict[str, Any]:
    keys = sorted(designs)
    bounds = [_bounds(designs[key]) for key in keys]
    nt = column_notation(bounds)  # one notation for the column of tension intervals
    rows = []
    for key, bs in zip(keys, bounds, strict=True):
        d = designs[key]
        label, _, arch = key.rpartition("-")
        where = d.get("sweep") or d.get("values") or d.get("sweep_values") or {}
        asked = _asked(d.get("at"), where)  # (at: the grid point nearest the values asked)
        first = set(d.get("at_first_value") or ())  # axes at left at their first value
        at = Markup("<br>").join(
            _span(
                plots.format_value(k, _tuple(v))
                + (plots.nearest_note(k, v, asked[k]) if k in asked else "")
                + (" (not in at: the first grid value)" if k in first else ""),
                title=k,
            )
            for k, v in where.items()
        )
        links = [Markup('<a href="designs/{}.json">json</a>').format(key)]
        for ext in ("ply", "glb"):
            if (run / "meshes" / f"{key}.{ext}").is_file():
                links.append(Markup('<a href="meshes/{0}.{1}">{1}</a>').format(key, ext))
        rows.append(
            [
                label or key,
                str(d.get("architecture", arch)).upper(),
                at or "—",
                d.get("capacity_margin"),
                d.get("status", "—"),
                d.get("reason") or "",
                "; ".join(fmt(list(b), notation=nt) for b in bs),
                _limits_text(d.get("limits") or []),
                Markup(" ").join(links),
            ]
        )
    return {
        "headers": [
            "label",
            "architecture",
            "sweep values",
            "γ [N]",
            "status",
            "reason",
            "tension intervals [N]",
            "binding limits",
            "files",
        ],
        "rows": fmt_table(rows, zeros={3}),  # one notation a column; γ with all its digits
    }


def _tuple(v: Any) -> Any:
    return tuple(v) if isinstance(v, list) else v


def _asked(at: Any, where: Mapping[str, Any]) -> dict[str, Any]:
    """The values an exported design's ``at`` asked for, keyed by the sweep keys of
    ``where`` (its grid values: ``at`` may spell a key otherwise, ``cables[ * ].x``)."""
    if not isinstance(at, Mapping):
        return {}
    keys = {_path_text(k): k for k in where}
    out = {}
    for k, v in at.items():
        key = k if k in where else keys.get(_path_text(k))
        if key is not None:
            out[key] = v
    return out


def _path_text(key: Any) -> str:
    """The canonical text of a key path (itself when it is none)."""
    try:
        return format_path(parse_path(key))
    except (ConfigError, TypeError):
        return str(key)


def _flatten(d: Any, prefix: str = "") -> list[tuple[str, Any]]:
    if isinstance(d, Mapping):
        out = []
        for k, v in d.items():
            out.extend(_flatten(v, f"{prefix}.{k}" if prefix else str(k)))
        return out
    return [(prefix, d)]


def _find(prov: dict, *patterns: str) -> Any:
    flat = _flatten(prov)
    for pat in patterns:
        for k, v in flat:
            if re.search(pat, k) and v is not None:
                return v
    return None


def _provenance_section(prov: dict) -> dict[str, Any] | None:
    if not prov:
        return None
    wall = _find(prov, r"wall")
    pps = _find(prov, r"per_s", r"points_per")
    pts = _find(prov, r"^points$", r"(^|\.)points$", r"n_points")
    jobs = _find(prov, r"jobs")
    backend = _find(prov, r"backend")
    rev = _find(prov, r"git.*rev", r"revision", r"^git$")
    summary = []
    if pts is not None and wall is not None:
        s = f"{count(pts)} design point{'' if float(pts) == 1 else 's'} in {fmt(wall)} s"
        if pps is not None:
            s += f" ({count(pps) if abs(float(pps)) >= 1000 else fmt(pps)} points/s)"
        if jobs is not None:
            s += f", {fmt(jobs)} job" + ("" if jobs == 1 else "s")
        if backend is not None:
            s += f", backend {backend}"
        summary.append(s)
    if rev is not None:
        summary.append(f"git revision {rev}")
    key_rows = []
    v: Any  # a provenance value (what _find and _flatten give)
    for label, pats in (
        ("vacts_design", (r"versions\.vacts_design", r"package.*version")),
        ("numpy / scipy / matplotlib", ()),
        ("git revision", (r"git.*rev", r"revision")),
        ("uncommitted changes", (r"git.*dirty", r"dirty")),
        ("python", (r"python.*version", r"^python$")),
        ("platform", (r"platform\.platform", r"^platform$")),
        ("command", (r"^command",)),
        ("start / end", ()),
        ("study sha256", (r"study.*sha256",)),
    ):
        if label == "numpy / scipy / matplotlib":
            vs = [_find(prov, rf"versions?\.{m}$") for m in ("numpy", "scipy", "matplotlib")]
            v = " / ".join(str(x) for x in vs) if any(x is not None for x in vs) else None
        elif label == "start / end":
            a, b = _find(prov, r"start"), _find(prov, r"^end", r"end_time")
            v = f"{a} / {b}" if a is not None else None
        else:
            v = _find(prov, *pats)
        if isinstance(v, list):
            v = " ".join(map(str, v))
        if v is not None:
            key_rows.append((label, _code(fmt(v))))
    rows = []
    for k, v in _flatten(prov):
        if isinstance(v, list):
            v = " ".join(map(str, v)) if all(not isinstance(x, (list, dict)) for x in v) else v
        rows.append((k, _code(fmt(v))))
    return {"summary": "; ".join(summary), "key_rows": key_rows, "rows": rows}


def _files_section(run: Path, figs: list[_Fig], explorer: bool) -> list[dict[str, Any]]:
    items: list[dict[str, Any]] = []
    for name, what in (
        ("results.parquet", "tidy results table (pandas.read_parquet)"),
        ("study.yaml", "resolved study"),
        ("system.yaml", "resolved system config"),
        ("provenance.json", "provenance"),
    ):
        if (run / name).is_file():
            items.append({"label": None, "links": [(name, name)], "what": what})
    if explorer:
        items.append(
            {
                "label": None,
                "links": [("explore.html", "explore.html")],
                "what": "interactive explorer (plotly)",
            }
        )
    svgs = [f for fig in figs for f in fig.files if f.endswith(".svg")]
    if svgs:
        items.append(
            {"label": "figures (SVG)", "links": [(f, Path(f).name) for f in svgs], "what": ""}
        )
    return items


def _built_time(prov: dict) -> str:
    """When the results were made (the run's end time): the page never carries its build
    time, so rebuilding it from the same run directory gives the same bytes."""
    end = _find(prov, r"^end_time$", r"^end$", r"end")
    return str(end) if end is not None else ""


def _prefetch(cols: Columns, study: dict) -> None:
    """Read the columns every report needs in one pass over the file."""
    # ``point``: the best-design and argmax tables name each row by it (delta-encoded, the
    # whole column reads faster than the row groups of a few scattered cells)
    want = ["architecture", "status", "reason", "capacity_margin_N", "point"]
    want += ["manipulability", "reciprocal_manipulability", *_limit_columns(cols)]
    for key in study.get("sweep") or {}:
        if _has_axis(cols, key):
            want += plots.axis_columns(cols.keys(), key)
    cols.prefetch(want)


# --------------------------------------------------------------------------------------
# entry point
# --------------------------------------------------------------------------------------
def _spaces_declared(study: Mapping[str, Any]) -> bool:
    plots_ = study.get("plots") or []
    return any(isinstance(p, Mapping) and p.get("type") == "spaces" for p in plots_)


def build_report(
    run_dir: str | Path,
    *,
    explorer: bool = True,
    jobs: int | None = None,
    redraw: bool = False,
) -> Path:
    """Write the figures, ``report.html`` (and ``explore.html``) of a run directory;
    returns the report's path.

    ``jobs``: processes that draw figures at once (default: the CPUs this process may use,
    at most 4; 1: all in this process).  Figures whose data did not change since the last
    report are copied from the run's figure cache (:mod:`vacts_design.report.drawing`);
    ``redraw`` draws every figure again.

    Reads only the stored files (no model evaluation), and of ``results.parquet`` only the
    columns it shows.  Figures whose declaration cannot be drawn (unknown axis, missing
    design) appear in the report as a one-line error instead of aborting it.

    Raises
    ------
    RunError
        ``run_dir`` is not a run directory (no ``results.parquet``) or a file is unreadable.
    """
    run = Path(run_dir)
    results = run / "results.parquet"
    if not run.is_dir():
        raise RunError(f"{run}: not a directory")
    if not results.is_file():
        raise RunError(f"{run}: not a run directory (no results.parquet)")
    study = _yaml(run / "study.yaml")
    cache = FigureCache(run, redraw=redraw)
    n = drawing_jobs(jobs)
    preload = PRELOAD + (PRELOAD_3D if _spaces_declared(study) else ())
    # nothing to reuse: the drawing process imports matplotlib while the results are read
    with cache.locked(), Drawer(n, start=n > 1 and cache.cold(), preload=preload) as drawer:
        return _build(run, study, cache, drawer, explorer)


def _build(run: Path, study: dict, cache: FigureCache, drawer: Drawer, explorer: bool) -> Path:
    results = run / "results.parquet"
    system = _yaml(run / "system.yaml")
    prov = _json(run / "provenance.json")
    cols = Columns(results)
    if not cols.names or cols.rows == 0:
        raise RunError(f"{results}: the results table is empty")
    _prefetch(cols, study)
    designs = {}
    for p in sorted((run / "designs").glob("*.json")) if (run / "designs").is_dir() else []:
        designs[p.stem] = _json(p)
    from ..base.version import __version__

    version = str(_find(prov, r"vacts_design", r"package.*version") or __version__)

    def explore() -> None:
        from .explore import build_explorer

        build_explorer(run, cols=cols, study=study, designs=designs, version=version)

    # the explorer in a forked child while this process makes the figures and the tables
    # (when more than one process may work: ``jobs``); here when that child failed
    child = None
    if explorer and drawer.jobs > 1:
        child = Forked(explore, close=() if drawer.fd is None else (drawer.fd,))
    try:
        out = _page(run, study, system, prov, cols, designs, version, cache, drawer, explorer)
        if explorer and (child is None or not child.wait()):
            explore()
        return out
    finally:
        if child is not None:
            child.kill()


def _page(
    run: Path,
    study: dict,
    system: dict,
    prov: dict,
    cols: Columns,
    designs: dict,
    version: str,
    cache: FigureCache,
    drawer: Drawer,
    explorer: bool,
) -> Path:
    """``report.html`` (and its figures) from what :func:`_build` read."""
    name = str(study.get("name") or run.name)
    desc = str(study.get("description") or "")
    _, archs = plots.arch_codes(cols)

    drawn = _Figures(run, cache, drawer)
    figs = _make_figures(run, study, cols, designs, drawn)
    limits = _limits_section(cols, name, drawn)
    all_figs = [*figs, *([limits["fig"]] if limits["fig"] else [])]
    sections = [
        ("study", "Study and system"),
        ("overview", "Results at a glance"),
        ("best", "Best designs"),
        ("figures", "Figures"),
        ("limits", limits["title"]),
        ("designs", "Exported designs"),
        ("provenance", "Provenance"),
        ("files", "Files"),
    ]
    context = {
        "title": name,
        "kind": "study report",
        "version": version,
        "lead": desc,
        "sections": sections,
        "run_name": run.resolve().name,
        "built": _built_time(prov),
        "explorer": explorer,
        "study": _study_section(study, cols, archs),
        "system": _system_rows(system),
        "overview": _overview(cols),
        "best": _best_tables(cols, study),
        "figures": figs,
        "limits": limits,
        "designs": _designs_section(run, designs) if designs else None,
        "provenance": _provenance_section(prov),
        "excluded": EXCLUDED,
    }
    drawn.finish()
    cache.prune(drawn.keys())
    context["files"] = _files_section(run, all_figs, explorer)
    return write_page(run / "report.html", render("report.html.j2", context))
