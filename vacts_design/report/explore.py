"""The interactive explorer of a run directory: ``explore.html`` (plotly.js, offline).

:func:`build_explorer` writes one self-contained page (template ``templates/explore.html.j2``,
script ``templates/explore.js``, plotly.js embedded inline from the ``plotly`` package):

- parallel coordinates of the sweep axes and the metrics (γ, tension bounds, manipulability,
  status as a numeric code with its labels), coloured by γ, with brushing (drag along an
  axis); the number of designs inside every brush is shown and drives the scatter;
- a scatter of any two columns chosen from menus, coloured by a third, hover giving the
  design's sweep values, status, γ and the three columns shown;
- a rotatable 3-D view of the available wrench set W_a of every exported design (rebuilt
  from ``designs/*.json``: the zonotope ``{W t : t̲ ≤ t ≤ t̄}``, its force projection for a
  rigid body), with the task wrench and the capacity-margin ball of radius |γ|; ACTS and
  VACTS side by side when the study compares them.

Large runs are shown through a deterministic sample of at most :data:`SAMPLE_ROWS` rows that
always holds the best designs by γ of each architecture and rows of every status (the page
says how it was drawn).  Nothing is fetched: the page's Content-Security-Policy
(:data:`EXPLORER_CSP`) allows inline scripts and styles, ``eval`` and ``data:``/``blob:``
images only.  ``eval`` is for regl, the WebGL layer inside plotly.js: it compiles the draw
commands of the parallel coordinates, the WebGL scatter and the 3-D plots with ``new
Function``; without it each of them shows plotly's "WebGL is not supported" notice instead
(a policy without ``'unsafe-eval'`` shipped for a while and left those plots blank).  Where
WebGL is missing, or plotly cannot use it, the page says so and draws the scatter in SVG.
Opened with ``#selftest`` the page brushes its first parallel-coordinates axis, plots its last
two columns in the scatter and records what changed on ``<body>`` (``data-selected-before`` /
``data-selected-after``; ``data-hover-names-xy``: the hover names the columns plotted;
``data-errors`` counts console errors and uncaught exceptions; ``data-plots`` the plots
whose canvases or SVG hold painted marks), which the headless-browser test reads.
"""

from __future__ import annotations

import itertools
import json
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from . import plotdata as plots
from .page import Markup, render, write_page
from .table import Columns, read_json, read_yaml, unique_sorted

__all__ = ["EXPLORER_CSP", "SAMPLE_ROWS", "TOP_ROWS", "build_explorer", "sample_rows"]

#: Rows the explorer shows at most (a deterministic sample of larger runs).
SAMPLE_ROWS = 20_000
#: Best designs by γ of each architecture that the sample always holds.
TOP_ROWS = 200
#: Rows of each status the sample always holds (at most).
STATUS_ROWS = 100
#: Seed of the uniform part of the sample.
SEED = 0
#: Largest number of cables whose wrench set is drawn (2^m box corners).
MAX_CABLES_3D = 12

#: The explorer's policy: the house one (no network), plus ``blob:`` images (plotly's
#: "download plot as PNG") and ``'unsafe-eval'`` (regl's compiled draw commands: see above).
EXPLORER_CSP = (
    "default-src 'none'; img-src data: blob:; style-src 'unsafe-inline'; "
    "script-src 'unsafe-inline' 'unsafe-eval'; base-uri 'none'; form-action 'none'"
)


def _plotly_js() -> tuple[bytes, str]:
    """plotly.js as shipped by the ``plotly`` package (UTF-8, safe inside ``<script>``), and
    its version.

    Found without importing ``plotly`` (its ``__init__`` reads its version through
    ``importlib.metadata``: ~0.1 s) and kept as bytes: 4.8 MB that are copied into the page,
    never decoded."""
    import importlib.util

    spec = importlib.util.find_spec("plotly")
    where = list(spec.submodule_search_locations or []) if spec is not None else []
    path = Path(where[0]) / "package_data" / "plotly.min.js" if where else None
    if path is not None and path.is_file():
        data = path.read_bytes()
    else:  # pragma: no cover - plotly installed as a zip
        import importlib.resources

        data = (importlib.resources.files("plotly") / "package_data" / "plotly.min.js").read_bytes()
    m = re.search(rb"plotly\.js v([0-9][^\s*]*)", data[:400])
    return data.replace(b"</script", b"<\\/script"), (m.group(1).decode() if m else "?")


#: Where plotly.js goes in the rendered page (the page is rendered without it).
_PLOTLY_SLOT = "/*vacts_design: plotly.js*/"


def sample_rows(cols: Columns, limit: int = SAMPLE_ROWS) -> tuple[np.ndarray, str]:
    """Rows shown by the explorer (sorted) and a sentence saying how they were chosen.

    All rows when there are at most ``limit``; else the :data:`TOP_ROWS` best admissible
    designs by γ of each architecture, up to :data:`STATUS_ROWS` rows of each status (evenly
    spaced among them), and a uniform random sample (seed :data:`SEED`) up to ``limit``.
    The same table always gives the same rows.
    """
    n = cols.rows
    if n <= limit:
        return np.arange(n), f"all {n:,} rows (design × architecture) of the run"
    keep: list[np.ndarray] = []
    parts = []
    if "capacity_margin_N" in cols:
        g = cols.numeric("capacity_margin_N")
        arch, archs = plots.arch_codes(cols)
        ok = np.isfinite(g) & cols.admissible()
        for i in range(len(archs)):
            idx = np.flatnonzero(ok & (arch == i))
            k = min(TOP_ROWS, idx.size)
            if k:
                keep.append(idx[np.argpartition(-g[idx], k - 1)[:k]])
        parts.append(f"the {TOP_ROWS} best designs by γ of each architecture")
    if "status" in cols:
        st = cols.coded("status")
        codes = np.asarray(st.codes)
        for j in range(len(st.labels)):
            idx = np.flatnonzero(codes == j)
            if idx.size:
                pick = np.linspace(0, idx.size - 1, min(STATUS_ROWS, idx.size)).round()
                keep.append(idx[pick.astype(np.int64)])
        parts.append(f"up to {STATUS_ROWS} rows of each status")
    # (unique_sorted, not np.unique/np.union1d: those import numpy.ma, ~0.03 s)
    base = unique_sorted(np.concatenate(keep)) if keep else np.empty(0, np.int64)
    rest = limit - base.size
    if rest > 0:
        rng = np.random.default_rng(SEED)
        extra = rng.choice(n, size=min(n, rest + base.size), replace=False)
        taken = np.zeros(n, bool)
        taken[base] = True
        extra = extra[~taken[extra]][:rest]
        base = unique_sorted(np.concatenate([base, extra]))
    parts.append(f"a uniform random sample (seed {SEED})")
    text = f"a deterministic sample of {base.size:,} of the {n:,} rows: " + ", ".join(parts)
    return base.astype(np.int64), text


def _round(v: np.ndarray, digits: int = 6) -> np.ndarray:
    """Numbers rounded to ``digits`` significant digits of the column's largest (NaN kept)."""
    v = np.asarray(v, dtype=float)
    finite = np.isfinite(v)
    if not finite.any():
        return np.full(v.size, np.nan)
    big = float(np.max(np.abs(v[finite]))) or 1.0
    decimals = max(0, digits - 1 - int(np.floor(np.log10(big))))
    return np.where(finite, np.round(np.where(finite, v, 0.0), decimals), np.nan)


def _listed(v: np.ndarray, digits: int = 6) -> list:
    """:func:`_round` as a JSON list (NaN: null): the few numbers of a wrench-set mesh."""
    r = _round(v, digits)
    return [x if np.isfinite(x) else None for x in r.tolist()]


def _packed(v: np.ndarray) -> dict[str, str]:
    """A column of numbers for the page: ``{"f8": base64 of little-endian float64}``.

    Decoded by ``explore.js`` (NaN, infinities: null, "not computable").  Formatting 2×10^4
    floats per column as JSON text cost ~0.05 s of a report; the bytes cost nothing."""
    import base64

    data = np.ascontiguousarray(v, dtype="<f8")
    return {"f8": base64.b64encode(data.tobytes()).decode("ascii")}


_SHORT = {
    "capacity_margin": "γ",
    "tension_max": "t̄",
    "tension_min": "t̲",
    "manipulability": "w_s",
    "reciprocal_manipulability": "1/w_s",
    "wrench_volume": "vol W_a",
    "thrust_window_max": "f̄_z",
    "thrust_window_min": "f̲_z",
    "thrust": "f(t̄)",
}


def _short(label: str, column: str, metric: bool, text: bool = False) -> str:
    """A short axis name for the parallel coordinates (the full label is in the menus),
    with the label's unit: ``[-]`` too (w_s [-]), as the report's tables; none for a
    column of text (its values are the axis's tick labels)."""
    unit = label.rsplit(" [", 1)[1] if " [" in label and not text else ""
    if metric:
        m = re.match(r"^(.*?)(?:_N[36]?|_Nm)?(?:\[(\d+)\])?$", column)
        base, idx = (m.group(1), m.group(2)) if m else (column, None)
        name = _SHORT.get(base, base.replace("_", " "))
        if idx is not None:
            name += f" {int(idx) + 1}"
    else:
        name = re.sub(r" \((cable|multirotor) (\d+)\)", r" \2", label.rsplit(" [", 1)[0])
        name = name.replace("winch ", "")
    return f"{name} [{unit}" if unit else name


def _columns(cols: Columns, rows: np.ndarray, study: Mapping[str, Any]) -> list[dict[str, Any]]:
    """The explorer's columns: sweep axes, architecture, status, metrics (in that order)."""
    out: list[dict[str, Any]] = []
    axes = list((study.get("sweep") or {}).keys())
    for key in axes:
        try:
            names = plots.axis_columns(cols.keys(), key)
        except KeyError:
            continue
        for k, c in enumerate(names):
            label = plots.axis_label(key, text=cols.is_text(c))
            if len(names) > 1:
                label = label.replace(" [", f" {'xyz'[k] if k < 3 else k} [", 1)
            if cols.is_text(c):
                g = cols.column_grid(c)
                if len(g) < 2:
                    continue
                out.append(
                    {
                        "name": c,
                        "label": label.replace(" [-]", ""),
                        "short": _short(label, c, False, text=True),
                        "kind": "axis",
                        "values": g.codes[rows].tolist(),
                        "ticks": list(g.values),
                    }
                )
                continue
            g = cols.column_grid(c)
            if len(g) < 2:
                continue
            scale = plots.axis_scale(key) if len(names) == 1 else 1.0
            out.append(
                {
                    "name": c,
                    "label": label,
                    "short": _short(label, c, False),
                    "kind": "axis",
                    "values": _packed(_round(cols.numeric(c)[rows] * scale)),
                }
            )
    for c in ("architecture", "status"):
        if c in cols and cols.is_text(c):
            coded = cols.coded(c)
            labels = [str(x) for x in coded.labels]
            if c == "architecture" and len(cols.labels_of(c)) < 2:
                continue
            out.append(
                {
                    "name": c,
                    "label": c + (" [code]" if c == "status" else ""),
                    "short": c,
                    "kind": c,
                    "values": np.asarray(coded.codes)[rows].tolist(),
                    "ticks": [s.upper() if c == "architecture" else s for s in labels],
                }
            )
    skip = re.compile(r"^(point|feasible|binding_facet|limit_(hi|lo)\[\d+\])$")
    metrics = [c for c in cols.keys() if not skip.match(c) and not cols.is_text(c)]
    metrics = [c for c in metrics if not any(c == a or c.startswith(a + "[") for a in axes)]
    order = ["capacity_margin_N"]
    metrics = [c for c in order if c in metrics] + [c for c in metrics if c not in order]
    for c in metrics:
        v = cols.numeric(c)[rows]
        finite = v[np.isfinite(v)]
        if c.startswith("tension_min") and (finite.size == 0 or np.ptp(finite) == 0):
            continue  # a constant lower bound (t̲ = tension_min) tells nothing
        out.append(
            {
                "name": c,
                "label": plots.metric_label(c),
                "short": _short(plots.metric_label(c), c, True),
                "kind": "metric",
                "values": _packed(_round(v)),
            }
        )
    return out


def _wrench_set(design: Mapping[str, Any]) -> dict[str, Any] | None:
    """The force part of W_a of one exported design as a triangle mesh (vertices, faces)."""
    try:
        W = np.asarray(design["W"], dtype=float)
        lo = np.asarray(design["tension_lo"], dtype=float)
        hi = np.asarray(design["tension_hi"], dtype=float)
        req = np.atleast_2d(np.asarray(design.get("required"), dtype=float))
    except (KeyError, TypeError, ValueError):
        return None
    if W.ndim != 2 or W.shape[1] != lo.size or lo.size != hi.size:
        return None
    gamma = design.get("capacity_margin")
    out: dict[str, Any] = {
        "label": str(design.get("label", "")),
        "architecture": str(design.get("architecture", "")).upper(),
        "gamma": None if gamma is None else float(gamma),
        "status": str(design.get("status", "")),
        "task": _listed(req[:, :3].ravel()) if req.size else [],
        "centre": None,
        "projection": W.shape[0] == 6,
        "note": "",
        "x": [],
        "y": [],
        "z": [],
        "i": [],
        "j": [],
        "k": [],
    }
    if req.size:
        b = int(design.get("binding_vertex") or 0) % len(req)
        out["centre"] = _listed(req[b, :3])
    m = lo.size
    if not (np.isfinite(W).all() and np.isfinite(lo).all() and np.isfinite(hi).all()):
        out["note"] = "no wrench set: the tension set of this design is empty"
        return out
    if m > MAX_CABLES_3D:
        out["note"] = f"{m} cables: the wrench set is not drawn (at most {MAX_CABLES_3D})"
        return out
    corners = np.array(list(itertools.product(*zip(lo, hi, strict=True))))
    pts = corners @ W[:3].T
    try:
        from scipy.spatial import ConvexHull, QhullError

        hull = ConvexHull(pts)
    except (ImportError, QhullError, ValueError):
        out["note"] = "the available wrench set is flat (no interior): its corners are shown"
        out.update(x=_listed(pts[:, 0]), y=_listed(pts[:, 1]), z=_listed(pts[:, 2]))
        return out
    used = np.unique(hull.simplices)
    remap = np.full(len(pts), -1)
    remap[used] = np.arange(used.size)
    tri = remap[hull.simplices]
    P = pts[used]
    out.update(x=_listed(P[:, 0]), y=_listed(P[:, 1]), z=_listed(P[:, 2]))
    out.update(i=tri[:, 0].tolist(), j=tri[:, 1].tolist(), k=tri[:, 2].tolist())
    return out


def _script_json(value: Any) -> Markup:
    """JSON for a ``<script type="application/json">`` block (no ``</script>`` inside)."""
    text = json.dumps(value, separators=(",", ":"), allow_nan=False, ensure_ascii=False)
    return Markup(text.replace("</", "<\\/"))


def build_explorer(
    run: str | Path,
    *,
    cols: Columns | None = None,
    study: Mapping[str, Any] | None = None,
    designs: Mapping[str, Mapping[str, Any]] | None = None,
    version: str = "",
) -> Path:
    """Write ``explore.html`` of a run directory and return its path (see the module doc).

    ``cols``, ``study`` and ``designs`` are what :func:`~vacts_design.report.html.build_report`
    already read; given none, they are read from the run directory.
    """
    run = Path(run)
    if cols is None:
        cols = Columns(run / "results.parquet")
    if study is None or designs is None:
        study = read_yaml(run / "study.yaml") if study is None else study
        if designs is None:
            ddir = run / "designs"
            found = sorted(ddir.glob("*.json")) if ddir.is_dir() else []
            designs = {p.stem: read_json(p) for p in found}
    rows, how = sample_rows(cols)
    columns = _columns(cols, rows, study)
    axes = [c["name"] for c in columns if c["kind"] == "axis"]
    by_label: dict[str, list[dict[str, Any]]] = {}
    for key in sorted(designs):
        w = _wrench_set({"label": key.rsplit("-", 1)[0], **designs[key]})
        if w is not None:
            by_label.setdefault(w["label"], []).append(w)
    js, plotly_version = _plotly_js()
    if not version:
        from ..base.version import __version__

        version = __version__
    name = str(study.get("name") or run.name)
    data = {
        "columns": columns,
        "axes": axes,
        "rows": int(cols.rows),
        "shown": int(rows.size),
        "colour": "capacity_margin_N" if "capacity_margin_N" in cols else None,
        "designs": [by_label[k] for k in sorted(by_label)],
    }
    n_plots = (2 if columns else 0) + sum(len(v) for v in by_label.values())
    context = {
        "title": name,
        "kind": "design-space explorer",
        "version": version,
        "lead": str(study.get("description") or ""),
        "sections": [
            ("parallel", "Parallel coordinates"),
            ("scatter", "Scatter"),
            ("wrench", "Wrench sets of the exported designs"),
        ],
        "csp": EXPLORER_CSP,
        "sample": how,
        "n_plots": n_plots,
        "data": _script_json(data),
        "plotly": Markup(_PLOTLY_SLOT),
        "plotly_version": plotly_version,
        "has_designs": bool(by_label),
    }
    head, slot, tail = render("explore.html.j2", context).partition(_PLOTLY_SLOT)
    assert slot, "the explorer template lost its plotly.js slot"
    return write_page(run / "explore.html", [head.encode("utf-8"), js, tail.encode("utf-8")])
