"""The self-contained HTML report of a run directory (``vacts report RUN_DIR``).

:func:`build_report` reads only what the run stored — ``results.parquet`` (pyarrow),
``designs/*.json``, ``study.yaml``, ``system.yaml``, ``provenance.json`` — draws the study's
figures (``figures/NAME.png`` at 150 dpi and ``.svg``) and writes ``report.html``.  It never
evaluates the model, so a report can be rebuilt anywhere the run directory is copied.

The HTML embeds every image as a base64 ``data:`` URI, carries its CSS inline and a
Content-Security-Policy that forbids fetching anything; a tiny inline script records, on
load, how many images decoded (``data-images-ok`` / ``data-images-total`` on ``<body>``) and
how many resources the page fetched (``data-fetched``), which the browser test reads.
"""

from __future__ import annotations

import base64
import datetime as _dt
import html
import json
import os
import re
import tempfile
import traceback
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from ..base.errors import RunError
from . import figures as plots

__all__ = ["build_report", "read_results"]

TOP_N = 10


@dataclass
class _Fig:
    name: str
    title: str
    caption: str
    png: bytes | None = None
    error: str | None = None
    files: list[str] = field(default_factory=list)


# --------------------------------------------------------------------------------------
# reading the run directory
# --------------------------------------------------------------------------------------
def read_results(path: str | Path, columns: Sequence[str] | None = None) -> dict[str, np.ndarray]:
    """``results.parquet`` as a mapping column → numpy array (text columns as ``object``)."""
    import pyarrow.parquet as pq

    try:
        table = pq.read_table(path, columns=list(columns) if columns is not None else None)
    except Exception as exc:  # pyarrow raises several types for a bad file
        raise RunError(f"{path}: cannot read the results table: {exc}") from exc
    out = {}
    for name in table.column_names:
        col = table.column(name)
        arr = col.to_numpy(zero_copy_only=False)
        if arr.dtype == object:
            arr = np.array(["" if v is None else v for v in arr], dtype=object)
        out[name] = arr
    return out


def _yaml(path: Path) -> dict:
    if not path.is_file():
        return {}
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (OSError, yaml.YAMLError, UnicodeDecodeError) as exc:
        raise RunError(f"{path}: cannot read: {' '.join(str(exc).split())}") from exc
    return data if isinstance(data, dict) else {}


def _json(path: Path) -> dict:
    if not path.is_file():
        return {}
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise RunError(f"{path}: cannot read: {exc}") from exc
    return data if isinstance(data, dict) else {}


# --------------------------------------------------------------------------------------
# formatting helpers
# --------------------------------------------------------------------------------------
def _e(x: Any) -> str:
    return html.escape(str(x), quote=True)


def _fmt(v: Any, digits: int = 4) -> str:
    if v is None:
        return "—"
    if isinstance(v, (bool, np.bool_)):
        return "yes" if v else "no"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        v = float(v)
        if not np.isfinite(v):
            return "—"
        if v == 0:
            return "0"
        if abs(v) >= 1e5 or abs(v) < 1e-3:
            return f"{v:.{digits - 1}e}"
        return f"{v:.{digits}g}"
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_fmt(x, digits) for x in v) + "]"
    return str(v)


def _slug(text: str) -> str:
    s = re.sub(r"\[\*\]", "", text.lower())
    s = re.sub(r"[^a-z0-9_.-]+", "-", s).strip("-.")
    return s or "figure"


def _leaf(key: str) -> str:
    return re.sub(r"\[[^\]]*\]", "", key.split(".")[-1])


def _table(headers: Sequence[str], rows: Sequence[Sequence[str]], cls: str = "") -> str:
    """HTML table; cells are already-escaped HTML."""
    head = "".join(f"<th>{h}</th>" for h in headers)
    body = "".join("<tr>" + "".join(f"<td>{c}</td>" for c in r) + "</tr>" for r in rows)
    c = f' class="{cls}"' if cls else ""
    return f"<table{c}><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def _kv(rows: Sequence[tuple[str, str]]) -> str:
    body = "".join(f"<tr><th>{_e(k)}</th><td>{v}</td></tr>" for k, v in rows)
    return f'<table class="kv"><tbody>{body}</tbody></table>'


def _axis_value(data: Mapping[str, np.ndarray], key: str, row: int) -> str:
    cols = plots.axis_columns(data.keys(), key)
    scale = plots.axis_scale(key)
    vals = []
    for c in cols:
        v = data[c][row]
        if isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool):
            v = float(v) * (scale if len(cols) == 1 else 1.0)
        vals.append(v)
    return _fmt(vals[0]) if len(vals) == 1 else _fmt(vals)


def _axis_header(key: str, data: Mapping[str, np.ndarray]) -> str:
    label = plots.axis_label(key)
    if len(plots.axis_columns(data.keys(), key)) > 1:
        label += " (x, y, z)"
    return f'<span title="{_e(key)}">{_e(label)}</span>'


def _limits_text(names: Sequence[str]) -> str:
    names = [str(n).replace("_", " ") for n in names]
    if not names:
        return ""
    if len(set(names)) == 1:
        return names[0] + (f" (all {len(names)} cables)" if len(names) > 1 else "")
    return ", ".join(f"{k + 1}: {n}" for k, n in enumerate(names))


# --------------------------------------------------------------------------------------
# figures
# --------------------------------------------------------------------------------------
def _png_of(path: Path) -> bytes:
    return path.read_bytes()


def _hue_words(hue: Any) -> str:
    keys = [hue] if isinstance(hue, str) else list(hue or [])
    names = [
        "architecture" if k == "architecture" else plots.axis_label(k).split(" [")[0] for k in keys
    ]
    return " and ".join(names)


def _make_figures(run: Path, study: dict, data: dict, designs: dict) -> list[_Fig]:
    figdir = run / "figures"
    figdir.mkdir(exist_ok=True)
    for old in list(figdir.glob("*.png")) + list(figdir.glob("*.svg")):
        old.unlink()
    name = str(study.get("name") or run.name)
    axes = list((study.get("sweep") or {}).keys())
    declared = list(study.get("plots") or [])
    if not declared and axes and "capacity_margin_N" in data:
        declared = [{"type": "line", "x": axes[0], "y": "capacity_margin", "mark": "optimum"}]
    out: list[_Fig] = []
    for i, spec in enumerate(declared, start=1):
        spec = _canonical_axes(dict(spec), axes)
        kind = str(spec.get("type", "?"))
        try:
            if kind == "line":
                out.append(_line(figdir, i, spec, data, axes, name))
            elif kind == "heatmap":
                out.append(_heatmap(figdir, i, spec, data, axes, name))
            elif kind == "spaces":
                out.extend(_spaces(figdir, i, spec, designs, name))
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
    return out


def _save(figdir: Path, base: str, fig) -> tuple[bytes, list[str]]:
    png, svg = plots.save_figure(fig, figdir / base)
    return _png_of(png), [f"figures/{png.name}", f"figures/{svg.name}"]


def _notes(fig) -> str:
    notes = getattr(fig, "vacts_notes", [])
    return " ".join(_e(n[:1].upper() + n[1:].rstrip(".") + ".") for n in notes)


def _line(figdir, i, spec, data, axes, study) -> _Fig:
    x, y = spec["x"], spec["y"]
    fig = plots.line_plot(
        data,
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
    )
    ycol = plots.resolve_column(list(data.keys()), y)
    metric = plots.metric_label(ycol).split(" [")[0]
    xl = plots.axis_label(x).split(" [")[0]
    title = spec.get("title") or f"{metric} against {xl}"
    hue = _hue_words(spec.get("hue"))
    cap = f"{_e(metric[:1].upper() + metric[1:])} against {_e(xl)}"
    cap = f"One curve per {_e(hue)}." if hue else cap + "."
    if ycol.startswith("capacity_margin"):
        cap += " Shaded below the γ = 0 line: infeasible designs (γ < 0)."
    if spec.get("mark") == "optimum":
        cap += " Stars mark the best point of each curve."
    cap += " " + _notes(fig)
    base = _base(spec, i, f"line-{_slug(y)}-vs-{_slug(_leaf(x))}")
    png, files = _save(figdir, base, fig)
    return _Fig(base, title, cap, png, files=files)


def _heatmap(figdir, i, spec, data, axes, study) -> _Fig:
    x, y = spec["x"], spec["y"]
    z = spec.get("z", "capacity_margin")
    arch = spec.get("architecture")
    fig = plots.heatmap_plot(
        data,
        x=x,
        y=y,
        z=z,
        axes=axes,
        architecture=arch,
        title=spec.get("title"),
        study=study,
        xscale=spec.get("xscale"),
        yscale=spec.get("yscale"),
    )
    zcol = plots.resolve_column(list(data.keys()), z)
    metric = plots.metric_label(zcol).split(" [")[0]
    xl = plots.axis_label(x).split(" [")[0]
    yl = plots.axis_label(y).split(" [")[0]
    who = f" ({arch.upper()})" if arch else ""
    title = spec.get("title") or f"{metric} over {xl} and {yl}{who}"
    cap = f"{_e(metric[:1].upper() + metric[1:])} over {_e(xl)} and {_e(yl)}{_e(who)}."
    if zcol.startswith("capacity_margin"):
        cap += (
            " Colour centred at γ = 0 (blue feasible, red infeasible); hatched: infeasible"
            " region (γ < 0) bounded by the black γ = 0 line; grey: not computable."
        )
    cap += " The star marks the best cell. " + _notes(fig)
    auto = f"heatmap-{_slug(z)}-{_slug(_leaf(x))}-{_slug(_leaf(y))}"
    base = _base(spec, i, auto + (f"-{_slug(arch)}" if arch else ""))
    png, files = _save(figdir, base, fig)
    return _Fig(base, title, cap, png, files=files)


def _spaces(figdir, i, spec, designs, study) -> list[_Fig]:
    label = str(spec["design"])
    mine = {k: v for k, v in designs.items() if k.rsplit("-", 1)[0] == label}
    if not mine:
        have = ", ".join(sorted(designs)) or "none"
        raise KeyError(f"no exported design '{label}' in designs/ (exported: {have})")
    out = []
    for key in sorted(mine):
        d = mine[key]
        arch = str(d.get("architecture", key.rsplit("-", 1)[-1]))
        fig = plots.spaces_plot(d, label=label, study=study)
        where = d.get("sweep") or d.get("values") or d.get("sweep_values") or {}
        at = ", ".join(plots.format_value(k, _tuple(v)) for k, v in where.items())
        cap = (
            f"The four spaces of wrench analysis (paper Fig. 5) of design '{_e(label)}' "
            f"({_e(arch.upper())}{', ' + _e(at) if at else ''}). "
            "(a) Propeller space P: the thrust hypercube of the first three propellers of "
            "multirotor 1. (b) Thrust space H: the box of the multirotors' thrust windows at the "
            "upper tension bounds, with the thrust each needs there. (c) Tension space T: the "
            "box of tension intervals, its upper corner and the minimum-norm tension producing "
            "the task wrench. (d) The available wrench set W_a (the zonotope image of T), the "
            "task wrench and the ball of radius |γ| around it (green: inside, red: outside). "
            + _notes(fig)
        )
        base = _base(spec, i, f"spaces-{_slug(label)}") + f"-{_slug(arch)}"
        png, files = _save(figdir, base, fig)
        out.append(
            _Fig(base, f"Four spaces of design '{label}' ({arch.upper()})", cap, png, files=files)
        )
    return out


# --------------------------------------------------------------------------------------
# sections
# --------------------------------------------------------------------------------------
def _system_summary(system: dict) -> str:
    if not system:
        return "<p>No <code>system.yaml</code> in the run directory.</p>"
    rows: list[tuple[str, str]] = []
    rows.append(("architecture", _e(str(system.get("architecture", "—")).upper())))
    pay = system.get("payload") or {}
    rows.append(
        ("payload", _e(f"{pay.get('type', '—').replace('_', ' ')}, {_fmt(pay.get('mass'))} kg"))
    )
    quads = system.get("quadrotors") or []
    cables = system.get("cables") or []
    rows.append(("multirotors / cables", _e(f"{len(quads)} / {len(cables)}")))
    if quads:
        q = quads[0]
        same = all(qq == q for qq in quads)
        tag = "each" if same else "multirotor 1"
        rows.append(
            (
                f"multirotor ({tag})",
                _e(
                    f"mass {_fmt(q.get('mass'))} kg, COM {_fmt(q.get('com'))} m, "
                    f"layout {q.get('layout', '—')}, arm {_fmt(q.get('arm_length'))} m, "
                    f"propeller thrust [{_fmt(q.get('thrust_min'))}, {_fmt(q.get('thrust_max'))}]"
                    f" N, yaw {q.get('yaw', '—')}"
                ),
            )
        )
        for k, w in enumerate(q.get("winches") or []):
            rows.append(
                (
                    f"winch {k + 1} ({tag})",
                    _e(
                        f"mass {_fmt(w.get('mass'))} kg, drum radius {_fmt(w.get('drum_radius'))}"
                        f" m, offset {_fmt(w.get('offset'))} m, RotZ {_fmt(w.get('rot_z'))}°, "
                        f"exit {w.get('exit', '—')}, torque ≤ {_fmt(w.get('torque_max'))} N·m"
                    ),
                )
            )
    if cables:
        rows.append(
            (
                "cables (azimuth / inclination / length)",
                _e(
                    "; ".join(
                        f"{k + 1}: {_fmt(c.get('azimuth'))}° / {_fmt(c.get('inclination'))}° / "
                        f"{_fmt(c.get('length'))} m"
                        for k, c in enumerate(cables)
                    )
                ),
            )
        )
    rows.append(("minimum tension", _e(f"{_fmt(system.get('tension_min'))} N")))
    task = system.get("task") or {}
    if task.get("external_wrench") is not None:
        rows.append(("external wrench set", _e(_fmt(task.get("external_wrench")))))
    return _kv(rows)


def _study_summary(study: dict, data: dict) -> str:
    rows: list[tuple[str, str]] = []
    if study.get("system"):
        rows.append(("system config", f"<code>{_e(study['system'])}</code>"))
    if study.get("set"):
        rows.append(
            (
                "fixed overrides",
                "<br>".join(
                    f"<code>{_e(k)}</code> = {_e(_fmt(v))}" for k, v in study["set"].items()
                ),
            )
        )
    arch = data.get("architecture")
    archs = list(dict.fromkeys(arch.astype(str).tolist())) if arch is not None else []
    compare = study.get("compare") or archs
    rows.append(("architectures", _e(", ".join(str(a).upper() for a in compare))))
    if study.get("metrics"):
        rows.append(("metrics", _e(", ".join(map(str, study["metrics"])))))
    npoints = len(np.unique(data["point"])) if "point" in data else len(next(iter(data.values())))
    rows.append(("design points × architectures", _e(f"{npoints} × {len(archs) or 1} rows")))
    if study.get("zip"):
        rows.append(("zipped axes", _e("; ".join(" + ".join(g) for g in study["zip"]))))
    table = _kv(rows)
    axes = list((study.get("sweep") or {}).keys())
    arows = []
    for key in axes:
        try:
            cols = plots.axis_columns(data.keys(), key)
        except KeyError:
            arows.append([f"<code>{_e(key)}</code>", "—", "not in results", ""])
            continue
        if len(cols) == 1:
            v = data[cols[0]]
            u = np.unique(v)
            try:
                sc = plots.axis_scale(key)
                rng = f"{_fmt(float(u.min()) * sc)} … {_fmt(float(u.max()) * sc)}"
            except (TypeError, ValueError):
                rng = ", ".join(map(str, u[:6]))
            n = u.size
        else:
            stacked = np.column_stack([data[c].astype(float) for c in cols])
            u = np.unique(stacked, axis=0)
            n = len(u)
            rng = "; ".join(_fmt(list(r)) for r in u[:6]) + (" …" if n > 6 else "")
        arows.append([f"<code>{_e(key)}</code>", _e(plots.axis_label(key)), str(n), _e(rng)])
    if arows:
        table += _table(["sweep axis", "quantity", "values", "range"], arows)
    return table


def _overview(data: dict) -> str:
    if "architecture" not in data:
        return ""
    arch = data["architecture"].astype(str)
    status = data["status"].astype(str) if "status" in data else np.full(arch.size, "ok")
    gcol = "capacity_margin_N" if "capacity_margin_N" in data else None
    rows = []
    for a in dict.fromkeys(arch.tolist()):
        sel = arch == a
        n = int(sel.sum())
        ok = int((status[sel] == "ok").sum())
        inf = int((status[sel] == "infeasible").sum())
        err = int((status[sel] == "error").sum())
        exc = int((status[sel] == "excluded").sum())
        best = "—"
        if gcol:
            g = np.asarray(data[gcol], float)
            gs = np.where(sel & np.isfinite(g) & (status != "excluded"), g, -np.inf)
            if np.isfinite(gs).any():
                best = f"{_fmt(float(gs.max()))} N"
        rows.append([_e(a.upper()), str(n), str(ok), str(inf), str(exc), str(err), _e(best)])
    head = ["architecture", "designs", "ok", "infeasible", "excluded", "error"]
    return _table([*head, "best admissible γ"], rows)


def _best_tables(data: dict, study: dict) -> str:
    if "capacity_margin_N" not in data:
        return "<p>The run did not record the capacity margin; no ranking.</p>"
    axes = [k for k in (study.get("sweep") or {}) if _has_axis(data, k)]
    g = np.asarray(data["capacity_margin_N"], float)
    n = g.size
    arch = data["architecture"].astype(str) if "architecture" in data else np.full(n, "design")
    extra = [c for c in ("reciprocal_manipulability", "manipulability") if c in data] + [
        c for c in data if c.startswith("wrench_volume")
    ]
    limcols = sorted(
        (c for c in data if re.fullmatch(r"limit_hi\[\d+\]", c)),
        key=lambda c: int(c[9:-1]),
    )
    parts = []
    for a in dict.fromkeys(arch.tolist()):
        idx = np.flatnonzero((arch == a) & np.isfinite(g))
        head = ["rank", "point", *(_axis_header(k, data) for k in axes), "γ [N]", "status"]
        head += [_e(plots.metric_label(c)) for c in extra]
        if limcols:
            head.append("limit setting t̄ (per cable)")
        if idx.size == 0:
            parts.append(f"<h3>{_e(a.upper())}</h3><p>No design with a computed γ.</p>")
            continue
        order = idx[np.argsort(-g[idx], kind="stable")][:TOP_N]
        rows = []
        for rank, r in enumerate(order, start=1):
            status = str(data["status"][r]) if "status" in data else "ok"
            cells = [str(rank), _e(_fmt(data["point"][r])) if "point" in data else str(r)]
            cells += [_e(_axis_value(data, k, r)) for k in axes]
            cls = "ok" if status == "ok" else "bad"
            cells += [f'<span class="{cls}">{_e(_fmt(g[r]))}</span>', _e(status)]
            cells += [_e(_fmt(data[c][r])) for c in extra]
            if limcols:
                cells.append(_e(_limits_text([data[c][r] for c in limcols])))
            rows.append(cells)
        total = int((arch == a).sum())
        parts.append(
            f"<h3>{_e(a.upper())} — top {len(order)} of {total} designs by γ</h3>"
            + _table(head, rows, "best")
        )
    return "".join(parts)


def _has_axis(data: dict, key: str) -> bool:
    try:
        plots.axis_columns(data.keys(), key)
        return True
    except KeyError:
        return False


def _limits_section(data: dict, study_name: str, figdir: Path) -> tuple[str, _Fig | None]:
    cnt = plots.limit_counts(data)
    archs = cnt["architectures"]
    parts = []
    if cnt["not_ok"] == 0:
        parts.append(f"<p>All {cnt['rows']} designs are feasible (γ ≥ 0).</p>")
    else:
        parts.append(
            f"<p>{cnt['not_ok']} of {cnt['rows']} rows (design × architecture) are not "
            "feasible. Why, per architecture:</p>"
        )
        rows = [
            [_e(r), *(str(v.get(a, 0)) for a in archs), str(sum(v.values()))]
            for r, v in cnt["reasons"].items()
        ]
        parts.append(_table(["reason", *(_e(a.upper()) for a in archs), "total"], rows))
    if cnt["limits"]:
        scope = "infeasible designs" if cnt["limits_scope"] == "infeasible" else "all designs"
        parts.append(
            f"<p>What sets the upper tension bound t̄ of each cable ({scope}; counted per "
            "design and cable):</p>"
        )
        rows = [
            [_e(k.replace("_", " ")), *(str(v.get(a, 0)) for a in archs), str(sum(v.values()))]
            for k, v in cnt["limits"].items()
        ]
        parts.append(_table(["binding limit", *(_e(a.upper()) for a in archs), "total"], rows))
    fig_entry = None
    if cnt["not_ok"] or cnt["limits"]:
        fig = plots.limits_plot(data, study=study_name)
        png, files = _save(figdir, "limits", fig)
        fig_entry = _Fig(
            "limits",
            "What limits the designs",
            "(a) Number of infeasible designs per reason, per architecture. (b) The limit that "
            "sets each cable's upper tension bound t̄ (propeller saturation, winch torque, …), "
            "counted over the "
            + ("infeasible" if cnt["limits_scope"] == "infeasible" else "all")
            + " designs.",
            png,
            files=files,
        )
    return "".join(parts), fig_entry


def _designs_section(run: Path, designs: dict) -> str:
    if not designs:
        return "<p>No designs were exported (study key <code>designs</code>).</p>"
    rows = []
    for key in sorted(designs):
        d = designs[key]
        label, _, arch = key.rpartition("-")
        bounds = d.get("tension_bounds") or list(
            zip(d.get("tension_lo") or [], d.get("tension_hi") or [], strict=False)
        )
        where = d.get("sweep") or d.get("values") or d.get("sweep_values") or {}
        at = "<br>".join(
            f'<span title="{_e(k)}">{_e(plots.format_value(k, _tuple(v)))}</span>'
            for k, v in where.items()
        )
        links = [f'<a href="designs/{_e(key)}.json">json</a>']
        for ext in ("ply", "glb"):
            if (run / "meshes" / f"{key}.{ext}").is_file():
                links.append(f'<a href="meshes/{_e(key)}.{ext}">{ext}</a>')
        rows.append(
            [
                _e(label or key),
                _e(str(d.get("architecture", arch)).upper()),
                at or "—",
                _e(_fmt(d.get("capacity_margin"))),
                _e(d.get("status", "—")),
                _e(d.get("reason") or ""),
                _e("; ".join(_fmt(list(b)) for b in bounds)),
                _e(_limits_text(d.get("limits") or [])),
                " ".join(links),
            ]
        )
    return _table(
        [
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
        rows,
    )


def _tuple(v: Any) -> Any:
    return tuple(v) if isinstance(v, list) else v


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


def _provenance_section(prov: dict) -> str:
    if not prov:
        return "<p>No <code>provenance.json</code> in the run directory.</p>"
    wall = _find(prov, r"wall")
    pps = _find(prov, r"per_s", r"points_per")
    pts = _find(prov, r"^points$", r"(^|\.)points$", r"n_points")
    jobs = _find(prov, r"jobs")
    backend = _find(prov, r"backend")
    rev = _find(prov, r"git.*rev", r"revision", r"^git$")
    summary = []
    if pts is not None and wall is not None:
        s = f"{_fmt(pts)} design points in {_fmt(wall)} s"
        if pps is not None:
            s += f" ({_fmt(pps)} points/s)"
        if jobs is not None:
            s += f", {_fmt(jobs)} job(s)"
        if backend is not None:
            s += f", backend {backend}"
        summary.append(s)
    if rev is not None:
        summary.append(f"git revision {rev}")
    head = f"<p>{_e('; '.join(summary))}.</p>" if summary else ""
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
            key_rows.append((label, f"<code>{_e(_fmt(v) if not isinstance(v, str) else v)}</code>"))
    rows = []
    for k, v in _flatten(prov):
        if isinstance(v, list):
            v = " ".join(map(str, v)) if all(not isinstance(x, (list, dict)) for x in v) else v
        rows.append((k, f"<code>{_e(_fmt(v) if not isinstance(v, str) else v)}</code>"))
    return (
        head
        + _kv(key_rows)
        + f"<details><summary>All {len(rows)} fields of provenance.json</summary>"
        + _kv(rows)
        + "</details>"
    )


def _files_section(run: Path, figs: list[_Fig]) -> str:
    items = []
    for name, what in (
        ("results.parquet", "tidy results table (pandas.read_parquet)"),
        ("study.yaml", "resolved study"),
        ("system.yaml", "resolved system config"),
        ("provenance.json", "provenance"),
    ):
        if (run / name).is_file():
            items.append(f'<li><a href="{name}">{name}</a> — {_e(what)}</li>')
    svgs = [f for fig in figs for f in fig.files if f.endswith(".svg")]
    if svgs:
        links = ", ".join(f'<a href="{_e(f)}">{_e(Path(f).name)}</a>' for f in svgs)
        items.append(f"<li>figures (SVG): {links}</li>")
    return "<ul>" + "".join(items) + "</ul>"


def _figure_html(k: int, f: _Fig) -> str:
    if f.png is None:
        return (
            f'<figure class="failed" id="{_e(f.name)}"><p><strong>Figure {k}</strong> '
            f"({_e(f.title)}) could not be drawn: <code>{_e(f.error)}</code></p></figure>"
        )
    b64 = base64.b64encode(f.png).decode("ascii")
    svg = next((x for x in f.files if x.endswith(".svg")), None)
    link = f' <a href="{_e(svg)}">SVG</a>' if svg else ""
    return (
        f'<figure id="{_e(f.name)}"><img src="data:image/png;base64,{b64}" '
        f'alt="{_e(f.title)}"><figcaption><strong>Figure {k}.</strong> {_e(f.title)}. '
        f"{f.caption}{link}</figcaption></figure>"
    )


_CSS = """
:root { --fg: #1d232a; --muted: #5b6673; --line: #d9dee4; --accent: #1f5f99; --bg: #fff; }
* { box-sizing: border-box; }
body { margin: 0; background: #f4f6f8; color: var(--fg);
  font: 15px/1.5 system-ui, -apple-system, "Segoe UI", Roboto, "DejaVu Sans", sans-serif; }
main { max-width: 1100px; margin: 0 auto; padding: 1.5rem 2rem 3rem; background: var(--bg); }
h1 { font-size: 1.7rem; margin: 0.2rem 0 0.3rem; }
h2 { font-size: 1.25rem; margin-top: 2.2rem; padding-bottom: 0.2rem;
  border-bottom: 2px solid var(--line); }
h3 { font-size: 1.02rem; margin: 1.3rem 0 0.4rem; }
p.lead { font-size: 1.05rem; margin-top: 0; }
.meta { color: var(--muted); font-size: 0.88rem; }
nav ol { columns: 2; font-size: 0.92rem; padding-left: 1.2rem; }
a { color: var(--accent); }
code { font: 0.85em/1.3 ui-monospace, "DejaVu Sans Mono", monospace; background: #f1f3f5;
  padding: 0 0.2em; border-radius: 3px; word-break: break-all; }
table { border-collapse: collapse; margin: 0.5rem 0 1rem; font-size: 0.88rem; width: 100%; }
th, td { border-bottom: 1px solid var(--line); padding: 0.3rem 0.5rem; text-align: left;
  vertical-align: top; }
thead th { background: #eef1f4; font-weight: 600; }
table.kv th { width: 24%; color: var(--muted); font-weight: 600; }
table.best td:nth-child(n+3) { font-variant-numeric: tabular-nums; }
.ok { color: #1b7a35; font-weight: 600; } .bad { color: #b3261e; font-weight: 600; }
figure { margin: 1.2rem 0 2rem; }
figure img { display: block; max-width: 100%; height: auto; margin: 0 auto;
  border: 1px solid var(--line); }
figcaption { font-size: 0.9rem; color: #333; margin-top: 0.45rem; }
details summary { cursor: pointer; color: var(--accent); margin: 0.4rem 0; }
figure.failed { border-left: 4px solid #b3261e; padding-left: 0.8rem; }
footer { margin-top: 2.5rem; color: var(--muted); font-size: 0.82rem; }
"""

# Counts decoded images and fetched resources; read by the headless-browser test.
_SCRIPT = """
window.addEventListener("load", function () {
  var imgs = document.images, ok = 0;
  for (var i = 0; i < imgs.length; i++) {
    if (imgs[i].complete && imgs[i].naturalWidth > 0) { ok++; }
  }
  var fetched = performance.getEntriesByType("resource").filter(function (e) {
    return e.name.indexOf("data:") !== 0;
  });
  document.body.dataset.imagesOk = String(ok);
  document.body.dataset.imagesTotal = String(imgs.length);
  document.body.dataset.fetched = String(fetched.length);
  document.body.dataset.ready = "1";
});
"""

_CSP = (
    "default-src 'none'; img-src data:; style-src 'unsafe-inline'; "
    "script-src 'unsafe-inline'; base-uri 'none'; form-action 'none'"
)


# --------------------------------------------------------------------------------------
# entry point
# --------------------------------------------------------------------------------------
def build_report(run_dir: str | Path) -> Path:
    """Draw the figures and write ``report.html`` of a run directory; returns its path.

    Reads only the stored files (no model evaluation).  Figures whose declaration cannot be
    drawn (unknown axis, missing design) appear in the report as a one-line error instead
    of aborting it.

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
    system = _yaml(run / "system.yaml")
    prov = _json(run / "provenance.json")
    data = read_results(results)
    if not data or len(next(iter(data.values()))) == 0:
        raise RunError(f"{results}: the results table is empty")
    designs = {}
    for p in sorted((run / "designs").glob("*.json")) if (run / "designs").is_dir() else []:
        designs[p.stem] = _json(p)
    name = str(study.get("name") or run.name)
    desc = str(study.get("description") or "")

    figs = _make_figures(run, study, data, designs)
    limits_html, limits_fig = _limits_section(data, name, run / "figures")
    all_figs = [*figs, *([limits_fig] if limits_fig else [])]

    from ..base.version import __version__

    version = _find(prov, r"vacts_design", r"package.*version") or __version__
    now = _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%d %H:%M UTC")
    fig_html = "".join(_figure_html(k, f) for k, f in enumerate(figs, start=1))
    lim_fig_html = _figure_html(len(figs) + 1, limits_fig) if limits_fig else ""
    sections = [
        (
            "study",
            "Study and system",
            _study_summary(study, data) + "<h3>System</h3>" + _system_summary(system),
        ),
        ("overview", "Results at a glance", _overview(data)),
        ("best", "Best designs", _best_tables(data, study)),
        ("figures", "Figures", fig_html or "<p>The study declares no plots.</p>"),
        ("limits", "What limits the infeasible designs", limits_html + lim_fig_html),
        ("designs", "Exported designs", _designs_section(run, designs)),
        ("provenance", "Provenance", _provenance_section(prov)),
        ("files", "Files", _files_section(run, all_figs)),
    ]
    toc = "".join(f'<li><a href="#{sid}">{_e(title)}</a></li>' for sid, title, _ in sections)
    body = "".join(
        f'<section id="{sid}"><h2>{_e(title)}</h2>{content}</section>'
        for sid, title, content in sections
    )
    doc = f"""<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta http-equiv="Content-Security-Policy" content="{_CSP}">
<meta name="viewport" content="width=device-width, initial-scale=1">
<meta name="generator" content="vacts_design {_e(version)}">
<title>{_e(name)} — vacts_design report</title>
<style>{_CSS}</style>
</head>
<body>
<main>
<p class="meta">vacts_design study report</p>
<h1>{_e(name)}</h1>
<p class="lead">{_e(desc)}</p>
<p class="meta">Run directory <code>{_e(run.resolve().name)}</code> · report built {now}
from the stored results (no recomputation) · vacts_design {_e(version)}</p>
<nav><ol>{toc}</ol></nav>
{body}
<footer>Generated by <code>vacts report</code>. Model: Li, Erskine, Caro, Chriette,
“Design and Control of a Variable Aerial Cable Towed System”, IEEE RA-L 2020.</footer>
</main>
<script>{_SCRIPT}</script>
</body>
</html>
"""
    out = run / "report.html"
    fd, tmp = tempfile.mkstemp(prefix=".report-", suffix=".html", dir=run)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(doc)
        os.chmod(tmp, 0o644)
        os.replace(tmp, out)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return out
