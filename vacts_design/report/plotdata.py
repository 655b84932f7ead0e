"""What each figure of a report shows, computed without matplotlib.

A figure is two steps: its *data* (this module: the reductions over the sweep axes it does
not show, the labels, the colours of its curves, the notes for its caption — numbers and
text only, from the stored results) and its *drawing* (:mod:`vacts_design.report.figures`,
matplotlib).  :class:`PlotData` is the first step's result: everything the drawing reads,
so that :meth:`PlotData.key` — the SHA-256 of that input, of the house style, of the
drawing code and of the versions of the package, matplotlib and Pillow — names the
figure's files: a report whose figures have not changed reuses them
(:mod:`vacts_design.report.drawing`) and never imports matplotlib.

Aggregations run on integer codes (:mod:`vacts_design.report.table`): a table of 10^7 rows
costs a few ``bincount`` passes, never a string per row.  Labels and units
(:func:`axis_label`, :func:`metric_label`, :func:`format_value`), the counts of the limits
section (:func:`limit_counts`, :func:`status_counts`) and the architecture codes live here
too: the report's tables use them without drawing anything.
"""

from __future__ import annotations

import functools
import hashlib
import importlib.util
import re
import struct
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from ..base.version import __version__
from .table import Columns, Grid, as_columns, dense_codes, reduce_groups

if TYPE_CHECKING:
    from matplotlib.typing import RcKeyType

__all__ = [
    "ARCH_STYLE",
    "STYLE",
    "PlotData",
    "arch_codes",
    "axis_columns",
    "axis_label",
    "axis_scale",
    "format_value",
    "heatmap_data",
    "limit_counts",
    "limits_data",
    "line_data",
    "metric_label",
    "nearest_note",
    "resolve_column",
    "spaces_data",
    "status_counts",
]

#: rc parameters of every figure (applied with ``rc_context``; never set globally).
STYLE: dict[RcKeyType, Any] = {
    "font.size": 9.0,
    "axes.titlesize": 10.0,
    "axes.labelsize": 9.0,
    "figure.titlesize": 11.0,
    "legend.fontsize": 8.0,
    "legend.framealpha": 0.9,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "grid.linewidth": 0.6,
    "axes.spines.top": False,
    "axes.spines.right": False,
    "lines.linewidth": 1.6,
    "hatch.linewidth": 0.6,
    "savefig.dpi": 150,
    "svg.hashsalt": "vacts_design",
    "svg.fonttype": "none",
    "image.cmap": "viridis",
}

#: Colour and line style per architecture (same in every figure).
ARCH_STYLE: dict[str, dict[str, Any]] = {
    "acts": {"color": "#1f77b4", "linestyle": "--"},
    "vacts": {"color": "#d62728", "linestyle": "-"},
}

_CYCLE = (
    "#1f77b4",
    "#d62728",
    "#2ca02c",
    "#ff7f0e",
    "#9467bd",
    "#8c564b",
    "#e377c2",
    "#17becf",
    "#bcbd22",
    "#7f7f7f",
)
_LINESTYLES = ("-", "--", ":", "-.")
_INFEASIBLE_COLOR = "#d62728"
_UNIT_SUFFIX = re.compile(r"_(N6|N3|N|Nm|m|kg|deg|s)$")

# leaf name → (label, unit, scale from stored SI/YAML unit to displayed unit)
_LEAVES: dict[str, tuple[str, str, float]] = {
    "drum_radius": ("drum radius", "mm", 1e3),
    "inclination": ("inclination θ", "°", 1.0),
    "azimuth": ("azimuth φ", "°", 1.0),
    "rot_z": ("winch RotZ", "°", 1.0),
    "offset": ("winch offset", "m", 1.0),
    "exit_offset": ("exit offset along the drum", "mm", 1e3),
    "guide_point": ("guide point", "m", 1.0),
    "length": ("cable length", "m", 1.0),
    "mass": ("mass", "kg", 1.0),
    "thrust_max": ("maximum propeller thrust", "N", 1.0),
    "thrust_min": ("minimum propeller thrust", "N", 1.0),
    "torque_max": ("winch torque limit", "N·m", 1.0),
    "arm_length": ("arm length", "m", 1.0),
    "com": ("centre of mass", "m", 1.0),
    "kf": ("thrust coefficient k_f", "N·s²", 1.0),
    "km": ("moment coefficient k_m", "N·m·s²", 1.0),
    "tension_min": ("minimum tension", "N", 1.0),
    "gravity": ("gravity", "m/s²", 1.0),
    "moment_scale": ("moment scale", "m", 1.0),
    "yaw": ("yaw", "°", 1.0),
    "wind": ("winding side", "-", 1.0),
    "layout": ("propeller layout", "-", 1.0),
    "exit": ("cable exit", "-", 1.0),
    "architecture": ("architecture", "-", 1.0),
}

# metric base name → (label, unit); a higher value is better unless listed in _LOWER_BETTER
_METRICS: dict[str, tuple[str, str]] = {
    "capacity_margin": ("capacity margin γ", "N"),
    "reciprocal_manipulability": ("reciprocal manipulability 1/w_s", "-"),
    "manipulability": ("manipulability w_s", "-"),
    "wrench_volume": ("available wrench-set volume", "N³"),
    "tension_max": ("upper tension bound t̄", "N"),
    "tension_min": ("lower tension bound t̲", "N"),
    "thrust_window_max": ("thrust window upper end", "N"),
    "thrust_window_min": ("thrust window lower end", "N"),
    "thrust": ("thrust at t̄", "N"),
    "binding_facet": ("binding facet index", "-"),
}
_LOWER_BETTER = {"reciprocal_manipulability"}


def _leaf(key: str) -> str:
    """Last name of a key path: ``quadrotors[*].winches[0].drum_radius`` → ``drum_radius``."""
    last = key.split(".")[-1]
    return re.sub(r"\[[^\]]*\]$", "", last) if last.endswith("]") else last


def _axis_info(key: str) -> tuple[str, str, float]:
    if key == "architecture":
        return _LEAVES["architecture"]
    leaf = _leaf(key)
    label, unit, scale = _LEAVES.get(leaf, (leaf.replace("_", " "), "-", 1.0))
    first = key.split(".")[0]
    if leaf == "mass":
        if first.startswith("payload"):
            label = "payload mass"
        elif ".winches" in key:
            label = "winch mass"
        elif first.startswith("quadrotors"):
            label = "multirotor mass"
    m = re.match(r"cables\[(\d+)\]", key)
    if m and leaf in ("inclination", "azimuth", "length"):
        label += f" (cable {int(m.group(1)) + 1})"
    m = re.match(r"quadrotors\[(\d+)\]", key)
    if m:
        label += f" (multirotor {int(m.group(1)) + 1})"
    elem = re.search(r"\.\w+\[(\d+)\]$", key)
    if elem and leaf in ("offset", "com", "guide_point"):
        label += f" {'xyz'[int(elem.group(1))] if int(elem.group(1)) < 3 else elem.group(1)}"
    return label, unit, scale


def axis_label(key: str, text: bool = False) -> str:
    """Axis label with its unit in brackets, e.g. ``drum radius [mm]``; ``text``: the axis
    holds text values (``yaw: radial | optimal``), which have no unit: the label alone."""
    label, unit, _ = _axis_info(key)
    return label if text else f"{label} [{unit}]"


def axis_scale(key: str) -> float:
    """Factor from the stored unit of an axis to its displayed unit (drum radius: m → mm)."""
    return _axis_info(key)[2]


def _metric_base(column: str) -> tuple[str, str]:
    """``tension_max_N[0]`` → (``tension_max``, ``[0]``)."""
    m = re.match(r"^(.*?)(\[\d+\])?$", column)
    assert m is not None  # the pattern matches any name without a line break
    base, idx = m.group(1), m.group(2) or ""
    return _UNIT_SUFFIX.sub("", base), idx


def metric_label(column: str) -> str:
    """Axis label of a metric column, e.g. ``capacity margin γ [N]`` or ``1/w_s [-]``."""
    base, idx = _metric_base(column)
    label, unit = _METRICS.get(base, (base.replace("_", " "), "-"))
    if base == "wrench_volume" and "N6" in column:
        unit = "N⁶"
    if idx:
        k = int(idx[1:-1]) + 1
        who = "multirotor" if base.startswith("thrust") else "cable"
        label += f" ({who} {k})"
    return f"{label} [{unit}]"


def _metric_short(column: str) -> str:
    base, idx = _metric_base(column)
    return {"capacity_margin": "γ", "reciprocal_manipulability": "1/w_s"}.get(base, base + idx)


def _metric_unit(column: str) -> str:
    unit = metric_label(column).rsplit("[", 1)[1][:-1]
    return "" if unit == "-" else f" {unit}"


def resolve_column(names: Sequence[str], metric: str) -> str:
    """Results column of a metric named by its base name (STUDIES.md: ``capacity_margin``,
    ``tension_max[0]``) or exactly; units are part of the stored names (``capacity_margin_N``).

    Raises
    ------
    KeyError
        No column matches; the message lists the metric columns that exist.
    """
    names = list(names)
    if metric in names:
        return metric
    m = re.match(r"^(.*?)(\[\d+\])?$", metric)
    assert m is not None  # the pattern matches any name without a line break
    base, idx = m.group(1), m.group(2) or ""
    for suffix in ("_N", "_N3", "_N6", "_Nm", "_m", "_kg"):
        if base + suffix + idx in names:
            return base + suffix + idx
    raise KeyError(f"no results column for metric {metric!r}; columns: {', '.join(names)}")


def axis_columns(names: Iterable[str], key: str) -> list[str]:
    """Result columns of a sweep axis: ``[key]`` or, for a vector leaf, ``[key[0], key[1], …]``."""
    names = list(names)
    if key in names:
        return [key]
    cols: list[str] = []
    while f"{key}[{len(cols)}]" in names:
        cols.append(f"{key}[{len(cols)}]")
    if not cols:
        raise KeyError(f"no results column for sweep axis {key!r}")
    return cols


def _num(v: Any) -> str:
    if isinstance(v, (float, np.floating)):
        v = float(v)
        if v == 0:
            return "0"
        if v.is_integer() and abs(v) < 1e6:
            return str(int(v))
        return f"{v:.4g}"
    return str(v)


def format_value(key: str, value: Any) -> str:
    """``key = value unit`` for legends, e.g. ``RotZ = 90°``, ``offset = [0.02, 0, 0] m``."""
    if key == "architecture":
        return str(value).upper()
    label, unit, scale = _axis_info(key)
    short = label.split(" (")[0].replace("winch ", "") if "winch" in label else label
    if isinstance(value, tuple) and len(value) == 1:
        value = value[0]
    if isinstance(value, tuple):
        text = "[" + ", ".join(_num(_scaled(v, scale)) for v in value) + "]"
    else:
        text = _num(_scaled(value, scale))
    sep = "" if unit in ("°", "-") else " "
    unit_text = "" if unit == "-" or isinstance(value, str) else f"{sep}{unit}"
    return f"{short} = {text}{unit_text}"


def _with_unit(key: str, shown: float) -> str:
    """A displayed (already scaled) axis value with its unit: ``50°``, ``20 mm``."""
    unit = _axis_info(key)[1]
    if unit == "-":
        return _num(shown)
    return f"{_num(shown)}{'' if unit == '°' else ' '}{unit}"


_SUPERSCRIPT = str.maketrans("0123456789", "⁰¹²³⁴⁵⁶⁷⁸⁹")


def _scaled(v: Any, scale: float) -> Any:
    if isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool):
        return float(v) * scale
    return v


# --------------------------------------------------------------------------------------


def _row_count(data: Mapping[str, Any]) -> int:
    if isinstance(data, Columns):
        return data.rows
    for v in data.values():
        return len(v)
    return 0


def _axis_grid(cols: Columns, key: str) -> Grid:
    if key == "architecture":
        return cols.column_grid("architecture")
    return cols.grid(axis_columns(cols.keys(), key))


class _Keys:
    """Rows grouped by the values of several axes (``architecture`` among them)."""

    def __init__(self, cols: Columns, keys: Sequence[str]):
        self.keys = list(keys)
        self.grids = [_axis_grid(cols, k) for k in self.keys]
        if not self.grids:  # no hue: one group
            self.n = 1 if cols.rows else 0
            self.code, self.old = np.zeros(cols.rows, np.int64), np.zeros(self.n, np.int64)
            return
        code = np.zeros(cols.rows, np.int64)
        size = 1
        for g in self.grids:
            code = code * max(len(g), 1) + g.codes
            size *= max(len(g), 1)
        self.code, self.old = dense_codes(code, size)
        self.n = len(self.old)

    def values(self, j: int) -> tuple:
        out = []
        rest = int(self.old[j])
        for g in reversed(self.grids):
            n = max(len(g), 1)
            out.append(g.values[rest % n])
            rest //= n
        return tuple(reversed(out))


def _varies_within(
    cols: Columns, gkey: NDArray[np.int64], G: int, key: str, mask: NDArray[np.bool_]
) -> bool:
    """Does axis ``key`` take several values inside one group (a hidden, reduced axis)?"""
    g = _axis_grid(cols, key)
    na = len(g)
    if na <= 1:
        return False
    if mask.all():
        k, codes = gkey, g.codes
    else:
        k, codes = gkey[mask], g.codes[mask]
    if k.size == 0:
        return False
    # one code per group (any of its rows'): the axis varies within a group iff some row of
    # it has another (two gathers, no count of the distinct (group, value) pairs)
    one = np.zeros(G, codes.dtype)
    one[k] = codes
    return bool(np.any(one[k] != codes))


def _arch_mask(data: Mapping[str, Any], architecture: str | None) -> np.ndarray:
    cols = as_columns(data)
    n = cols.rows
    if architecture is None or "architecture" not in cols:
        return np.ones(n, bool)
    c = cols.coded("architecture")
    hit = np.flatnonzero(c.labels == str(architecture))
    if hit.size == 0 or not np.any(c.codes == hit[0]):
        raise KeyError(f"no results rows for architecture {architecture!r}")
    return np.asarray(c.codes) == hit[0]


def _float(a: np.ndarray) -> np.ndarray:
    a = np.asarray(a, dtype=float)
    return np.where(np.isfinite(a), a, np.nan)


def _numeric_x(values: Sequence[Any] | np.ndarray) -> tuple[np.ndarray, list[str] | None]:
    """Numeric positions for an x axis; text values become categories 0, 1, …"""
    try:
        return np.asarray(values, dtype=float), None
    except (TypeError, ValueError):
        cats = sorted({str(v) for v in values})
        pos = {c: i for i, c in enumerate(cats)}
        return np.array([pos[str(v)] for v in values], dtype=float), cats


def _axis_name(key: str) -> str:
    return axis_label(key).split(" [")[0]


def _nearest(grid: Grid, key: str, value: Any) -> int:
    """Index of the grid value nearest to ``value`` (stored unit; text: equal)."""
    vals = grid.values
    if vals and isinstance(vals[0], str):
        if str(value) not in vals:
            raise KeyError(f"at: {key!r} has no value {value!r} (values: {', '.join(vals)})")
        return vals.index(str(value))
    target = np.atleast_1d(np.asarray(value, dtype=float)).ravel()
    arr = np.asarray([np.atleast_1d(np.asarray(v, dtype=float)) for v in vals], dtype=float)
    if arr.shape[1] != target.size:
        raise KeyError(f"at: {key!r} takes {arr.shape[1]} number(s), got {value!r}")
    return int(np.argmin(np.linalg.norm(arr - target, axis=1)))


def _slice_rows(
    cols: Columns, reduced: Sequence[str], at: Mapping[str, Any] | None
) -> tuple[NDArray[np.bool_], str]:
    """Rows of a ``slice``: the hidden axes at the grid values nearest ``at``; the phrase."""
    at = dict(at or {})
    norm = {re.sub(r"[\s'\"]", "", k): v for k, v in at.items()}
    rows = np.ones(cols.rows, bool)
    parts = []
    for key in reduced:
        value = at.get(key, norm.get(re.sub(r"[\s'\"]", "", key)))
        if value is None:
            raise KeyError(f"reduce: slice needs a value of {key!r} in at")
        g = _axis_grid(cols, key)
        j = _nearest(g, key, value)
        rows &= g.codes == j
        parts.append(format_value(key, g.values[j]) + nearest_note(key, g.values[j], value))
    return rows, ", ".join(parts)


def nearest_note(key: str, got: Any, asked: Any) -> str:
    """What follows ``format_value(key, got)`` when a grid value ``got`` of sweep axis
    ``key`` was taken for the value ``asked`` (``at``): ``" (nearest grid value to 21 mm)"``
    when they differ, else ``""``."""
    got, asked = _tuple(got), _tuple(asked)
    if _same(got, asked):
        return ""
    return f" (nearest grid value to {format_value(key, asked).split(' = ', 1)[-1]})"


def _tuple(v: Any) -> Any:
    return tuple(v) if isinstance(v, list | tuple) else v


def _same(a: Any, b: Any) -> bool:
    try:
        return bool(np.allclose(np.asarray(a, float), np.asarray(b, float), rtol=1e-12, atol=0))
    except (TypeError, ValueError):
        return str(a) == str(b)


#: The end of a reduction's note: the reduction (and a slice) reads only admissible rows.
ADMISSIBLE = "; only admissible designs (status ≠ excluded) count"


def _reduction(
    cols: Columns,
    gkey: NDArray[np.int64],
    G: int,
    hidden: Sequence[str],
    mask: NDArray[np.bool_],
    values: NDArray[np.float64],
    reduce: str | None,
    at: Mapping[str, Any] | None,
    lower_better: bool,
) -> tuple[NDArray[np.float64], NDArray[np.int64], NDArray[np.bool_], str, str]:
    """Reduce ``values`` over the hidden axes in each group; (values, rows, has rows, how,
    phrase): the phrase names the reduction ("best over drum radius, RotZ"), empty when no
    hidden axis varies within a group."""
    reduced = [k for k in hidden if _varies_within(cols, gkey, G, k, mask)]
    best = "min" if lower_better else "max"
    how = reduce or best
    rows = mask & cols.admissible()
    phrase = ""
    if reduced:
        names = ", ".join(_axis_name(k) for k in reduced)
        if how == "slice":
            sel, where = _slice_rows(cols, reduced, at)
            rows &= sel
            mask = mask & sel
            phrase = f"slice at {where}"
        elif how == "mean":
            phrase = f"mean over {names}"
        elif how == best:
            phrase = f"best over {names}"
        else:
            phrase = f"{'maximum' if how == 'max' else 'minimum'} over {names}"
    elif how == "slice":
        how = best
    red, arg = reduce_groups(gkey, G, values, how, rows)
    # a group of excluded rows only is left out (a gap), not drawn as "not computable"
    has = np.bincount(gkey if rows.all() else gkey[rows], minlength=G) > 0
    return red, arg, has, how, phrase


def _drop_arch(keys: Sequence[str], vals: tuple) -> tuple:
    return tuple(v for k, v in zip(keys, vals, strict=True) if k != "architecture")


def _y_column(data: Mapping[str, Any], y: str) -> tuple[str, str, str, str, float]:
    """(column, axis label, short name, unit suffix, display factor) of a line plot's y:
    a metric, or a (scalar) sweep axis."""
    try:
        col = resolve_column(list(data.keys()), y)
        return col, metric_label(col), _metric_short(col), _metric_unit(col), 1.0
    except KeyError:
        try:
            cols = axis_columns(data.keys(), y)
        except KeyError:
            cols = []
        if len(cols) != 1:
            raise
        label, unit, scale = _axis_info(y)
        return cols[0], axis_label(y), label, "" if unit == "-" else f" {unit}", scale


# --------------------------------------------------------------------------------------
# what limits the designs
# --------------------------------------------------------------------------------------
def arch_codes(cols: Columns) -> tuple[NDArray[np.int64], list[str]]:
    """Architecture of each row as a code, the labels in order of first appearance."""
    memo = cols.memo.get("arch_codes")
    if memo is not None:
        return memo
    out = _arch_codes(cols)
    cols.memo["arch_codes"] = out
    return out


def _arch_codes(cols: Columns) -> tuple[NDArray[np.int64], list[str]]:
    if "architecture" not in cols:
        return np.zeros(cols.rows, np.int64), ["design"]
    c = cols.coded("architecture")
    codes = np.asarray(c.codes, dtype=np.int64)
    L = len(c.labels)
    first = np.full(L, cols.rows, np.int64)  # where each label first appears
    if L <= 16:  # a few labels: a pass each (no ufunc.at)
        for j in range(L):
            hit = codes == j
            at = int(np.argmax(hit))
            if hit[at]:
                first[j] = at
    else:
        np.minimum.at(first, codes, np.arange(cols.rows, dtype=np.int64))
    order = [int(j) for j in np.argsort(first, kind="stable") if first[j] < cols.rows]
    if order == list(range(L)):  # labels already in order of appearance
        return codes, [str(c.labels[j]) for j in order]
    rank = np.zeros(len(c.labels), np.int64)
    rank[order] = np.arange(len(order))
    return rank[codes], [str(c.labels[j]) for j in order]


def _count_by(
    cols: Columns, name: str, arch: NDArray[np.int64], archs: list[str], rows: NDArray[np.bool_]
) -> dict[str, dict[str, int]]:
    """``{label: {architecture: rows}}`` of a text column over the selected rows."""
    c = cols.coded(name)
    A = len(archs)
    every = bool(rows.all())
    codes = c.codes if every else c.codes[rows]
    if A == 1:  # one architecture: the label codes are the pairs
        pair = codes
    else:
        pair = np.asarray(codes, dtype=np.int64) * A + (arch if every else arch[rows])
    counts = np.bincount(pair, minlength=len(c.labels) * A).reshape(len(c.labels), A)
    out: dict[str, dict[str, int]] = {}
    for j, label in enumerate(c.labels):
        for i, a in enumerate(archs):
            if counts[j, i]:
                out.setdefault(str(label), {})[a] = int(counts[j, i])
    return out


def status_counts(data: Mapping[str, Any]) -> dict[str, Any]:
    """Rows per architecture and status (any status label, ``excluded`` included).

    Returns ``{'architectures': [...], 'statuses': [...], 'counts': {arch: {status: n}}}``
    with the statuses ``ok, infeasible, error`` first, then any other in sorted order.
    """
    cols = as_columns(data)
    arch, archs = arch_codes(cols)
    if "status" in cols:
        by = _count_by(cols, "status", arch, archs, np.ones(cols.rows, bool))
    else:
        by = {"ok": {a: int(np.count_nonzero(arch == i)) for i, a in enumerate(archs)}}
    known = ["ok", "infeasible", "error"]
    statuses = known + sorted(s for s in by if s not in known)
    counts = {a: {s: by.get(s, {}).get(a, 0) for s in statuses} for a in archs}
    return {"architectures": archs, "statuses": statuses, "counts": counts}


def limit_counts(data: Mapping[str, Any]) -> dict[str, Any]:
    """Counts per reason (non-ok rows) and per binding upper-tension limit, per architecture.

    Returns ``{'architectures': [...], 'reasons': {reason: {arch: n}},
    'limits': {limit: {arch: n}}, 'limits_scope': 'infeasible' | 'all', 'cables': m,
    'rows': n, 'not_ok': k, 'not_ok_text': ...}``; ``limits`` counts (design, cable) pairs
    whose upper tension bound is set by the limit, over the rows that are not ok
    (``limits_scope`` 'infeasible') or all; ``not_ok_text`` says what those rows are:
    ``infeasible``, or ``not ok (excluded, infeasible)`` when some broke a constraint (an
    excluded design may keep γ ≥ 0) or could not be computed.
    Counted on integer codes (one ``bincount`` per column, no string per row).
    """
    cols = as_columns(data)
    n = cols.rows
    arch, archs = arch_codes(cols)
    kinds: list[str] = []
    if "status" in cols:
        st = cols.coded("status")
        ok = np.flatnonzero(st.labels == "ok")
        bad = np.asarray(st.codes) != (ok[0] if ok.size else -1)
        kinds = sorted(set(cols.labels_of("status")) - {"ok"})
    else:
        bad = np.zeros(n, bool)
    reasons: dict[str, dict[str, int]] = {}
    if "reason" in cols and bad.any():
        for r, v in _count_by(cols, "reason", arch, archs, bad).items():
            reasons[r or "(no reason given)"] = v
    limcols = [c for c in cols.keys() if re.fullmatch(r"limit_hi\[\d+\]", c)]
    scope = "infeasible" if bad.any() else "all"
    rows = bad if bad.any() else np.ones(n, bool)
    limits: dict[str, dict[str, int]] = {}
    for c in limcols:
        for name, per in _count_by(cols, c, arch, archs, rows).items():
            d = limits.setdefault(name, {})
            for a, k in per.items():
                d[a] = d.get(a, 0) + k
    reasons = dict(sorted(reasons.items(), key=lambda kv: -sum(kv[1].values())))
    limits = dict(sorted(limits.items(), key=lambda kv: -sum(kv[1].values())))
    return {
        "architectures": archs,
        "reasons": reasons,
        "limits": limits,
        "limits_scope": scope,
        "cables": len(limcols),
        "rows": n,
        "not_ok": int(bad.sum()),
        "not_ok_text": (
            "infeasible" if kinds in ([], ["infeasible"]) else f"not ok ({', '.join(kinds)})"
        ),
    }


# --------------------------------------------------------------------------------------
# the input of a drawing, and its name
# --------------------------------------------------------------------------------------
@dataclass
class PlotData:
    """Everything one figure draws (``kind``: ``line``, ``heatmap``, ``spaces``, ``limits``).

    ``params`` holds numbers, arrays and text only (what the drawing function of
    :mod:`vacts_design.report.figures` reads, nothing else); ``notes`` are the caption's
    sentences known before drawing (the drawing may add its own), ``reduction`` names how the
    hidden sweep axes were reduced, ``argmax`` lists the design behind each point (curve or
    panel, x, (y,) value, results row; not drawn, so not part of :meth:`key`).
    """

    kind: str
    params: dict[str, Any]
    notes: list[str] = field(default_factory=list)
    reduction: str = ""
    argmax: list[dict[str, Any]] = field(default_factory=list)

    def key(self) -> str:
        """SHA-256 (hex) of what the drawing depends on: ``kind`` and ``params``, the house
        style, the drawing code and the versions that shape its bytes (see the module doc)."""
        h = hashlib.sha256(_key_prefix())
        _feed(h, self.kind)
        _feed(h, self.params)
        return h.hexdigest()


def _source_digest(*names: str) -> bytes:
    """SHA-256 of files of installed packages (``pkg/file``), read without importing them."""
    h = hashlib.sha256()
    for name in names:
        pkg, _, rel = name.partition("/")
        try:
            spec = importlib.util.find_spec(pkg)
            base = Path(spec.origin).parent if spec is not None and spec.origin else None
            data = (base / rel).read_bytes() if base is not None else b"?"
        except (ImportError, OSError, ValueError):
            data = b"?"
        h.update(name.encode() + b"\0" + data + b"\0")
    return h.digest()


@functools.cache
def _key_prefix() -> bytes:
    """The part of every key that does not depend on the figure (computed once)."""
    h = hashlib.sha256(b"vacts_design figure v1\0" + __version__.encode() + b"\0")
    h.update(Path(__file__).with_name("figures.py").read_bytes())  # the drawing code
    h.update(_source_digest("matplotlib/_version.py", "PIL/_version.py"))
    _feed(h, {str(k): v for k, v in STYLE.items()})
    _feed(h, ARCH_STYLE)
    return h.digest()


def _feed(h: Any, v: Any) -> None:
    """Feed ``v`` to the hash ``h`` unambiguously (type tags, lengths; dicts in order)."""
    if isinstance(v, np.generic):
        v = v.item()
    if v is None:
        h.update(b"N")
    elif isinstance(v, bool):
        h.update(b"T" if v else b"F")
    elif isinstance(v, int):
        h.update(b"i" + str(v).encode() + b";")
    elif isinstance(v, float):
        h.update(b"f" + struct.pack("<d", v))
    elif isinstance(v, str):
        b = v.encode("utf-8", "surrogatepass")
        h.update(b"s" + str(len(b)).encode() + b":" + b)
    elif isinstance(v, bytes):
        h.update(b"b" + str(len(v)).encode() + b":" + v)
    elif isinstance(v, np.ndarray):
        a = np.ascontiguousarray(v)
        if a.dtype.kind == "O":
            _feed(h, ["a", list(a.shape), a.ravel().tolist()])
            return
        h.update(b"a" + a.dtype.str.encode() + str(a.shape).encode() + b":")
        h.update(a.tobytes())
    elif isinstance(v, Mapping):
        h.update(b"d" + str(len(v)).encode() + b":")
        for k, x in v.items():  # in order: the order of a legend or of bars is drawn
            _feed(h, k)
            _feed(h, x)
    elif isinstance(v, (list, tuple)):
        h.update((b"l" if isinstance(v, list) else b"t") + str(len(v)).encode() + b":")
        for x in v:
            _feed(h, x)
    else:
        raise TypeError(f"cannot hash a figure input of type {type(v).__name__}")


# --------------------------------------------------------------------------------------
# line plots
# --------------------------------------------------------------------------------------
def line_data(
    data: Mapping[str, Any],
    *,
    x: str,
    y: str,
    hue: str | Sequence[str] | None = None,
    axes: Sequence[str] | None = None,
    architecture: str | None = None,
    title: str | None = None,
    study: str | None = None,
    mark: str | None = None,
    reference: Mapping[str, Any] | None = None,
    xscale: str | None = None,
    yscale: str | None = None,
    reduce: str | None = None,
    at: Mapping[str, Any] | None = None,
) -> PlotData:
    """The data of :func:`~vacts_design.report.figures.line_plot` (same parameters)."""
    cols = as_columns(data)
    ycol, ylabel, yshort, yunit, yfactor = _y_column(cols, y)
    mask = _arch_mask(cols, architecture)
    hue_keys = [hue] if isinstance(hue, str) else list(hue or [])
    if (
        "architecture" in cols
        and "architecture" not in hue_keys
        and len(cols.coded("architecture").labels) > 1
        and np.count_nonzero(np.bincount(np.asarray(cols.coded("architecture").codes)[mask])) > 1
    ):
        hue_keys.append("architecture")
    xcols = axis_columns(cols.keys(), x)
    if len(xcols) != 1:
        raise KeyError(f"x axis {x!r} is a vector leaf; plot one component, e.g. {xcols[0]!r}")
    xfactor = axis_scale(x)
    base, _ = _metric_base(ycol)
    is_gamma = base == "capacity_margin"
    lower_better = base in _LOWER_BETTER

    xgrid = cols.column_grid(xcols[0])
    nx = max(len(xgrid), 1)
    keys = _Keys(cols, hue_keys)
    G = keys.n * nx
    gkey = keys.code * nx + xgrid.codes if keys.grids else xgrid.codes.astype(np.int64)
    hidden = [k for k in axes or () if k != x and k not in hue_keys]
    yvals = cols.numeric(ycol)
    red, arg, has, how, phrase = _reduction(
        cols, gkey, G, hidden, mask, yvals, reduce, at, lower_better
    )
    red, arg, has = red.reshape(keys.n, nx), arg.reshape(keys.n, nx), has.reshape(keys.n, nx)
    xs_all, categories = _numeric_x(xgrid.values)
    xs_all = xs_all * (xfactor if categories is None else 1.0)

    notes: list[str] = []
    argmax: list[dict[str, Any]] = []
    if phrase:
        if how in ("max", "min") and phrase.startswith("best"):
            what = "highest" if how == "max" else "lowest"
            notes.append(f"each point is the {what} value ({phrase}; reduce: {how}){ADMISSIBLE}")
        else:
            notes.append(f"each point: {phrase} (reduce: {how}){ADMISSIBLE}")
    curves = [j for j in range(keys.n) if has[j].any()]
    groups = [(keys.values(j), j) for j in curves]
    other = [k for k in hue_keys if k != "architecture"]
    combos = list(dict.fromkeys(_drop_arch(hue_keys, vals) for vals, _ in groups))
    colour_of = {c: _CYCLE[i % len(_CYCLE)] for i, c in enumerate(combos)}
    # two hue axes (e.g. winch offset × RotZ, paper Fig. 6): colour by the first, line
    # style by the second, unless the architecture already takes the line style
    dashes_of: dict = {}
    if len(other) == 2 and len(hue_keys) == 2:
        firsts = list(dict.fromkeys(c[0] for c in combos))
        seconds = list(dict.fromkeys(c[1] for c in combos))
        if len(seconds) <= len(_LINESTYLES):
            colour_of = {c: _CYCLE[firsts.index(c[0]) % len(_CYCLE)] for c in combos}
            dashes_of = {c: _LINESTYLES[seconds.index(c[1])] for c in combos}
    nan_x: list[float] = []
    annotate = mark == "optimum" and len(groups) <= 4
    finite_all: list[np.ndarray] = []
    drawn: list[dict[str, Any]] = []
    for gi, (vals, j) in enumerate(groups):
        named = dict(zip(hue_keys, vals, strict=True))
        arch = named.get("architecture")
        sel = has[j]
        xs = xs_all[sel]
        ys = red[j][sel] * yfactor
        rows_of = arg[j][sel]
        finite_all.append(ys[np.isfinite(ys)])
        combo = _drop_arch(hue_keys, vals)
        style: dict[str, Any] = {}
        if arch is not None and not other:
            style.update(ARCH_STYLE.get(str(arch), {"color": _CYCLE[gi % len(_CYCLE)]}))
        else:
            style["color"] = colour_of[combo]
            if combo in dashes_of:
                style["linestyle"] = dashes_of[combo]
            elif arch is not None:
                style["linestyle"] = ARCH_STYLE.get(str(arch), {}).get("linestyle", "-")
            elif len(combos) > len(_CYCLE):
                style["linestyle"] = _LINESTYLES[(gi // len(_CYCLE)) % len(_LINESTYLES)]
        if xs.size <= 30:
            style.update(marker="o", markersize=3.5)
        label = ", ".join(format_value(k, v) for k, v in named.items()) or yshort
        curve = label
        good = np.isfinite(ys)
        nan_x.extend(xs[~good].tolist())
        if phrase:
            for xv, yv, r in zip(xs[good], ys[good], rows_of[good], strict=True):
                argmax.append({"curve": curve, "x": float(xv), "value": float(yv), "row": int(r)})
        star: list[float] | None = None
        note: dict[str, Any] | None = None
        if good.any() and mark == "optimum":
            k = int(np.nanargmin(ys) if lower_better else np.nanargmax(ys))
            xo, yo = float(xs[k]), float(ys[k])
            opt_text = f"{yshort}* = {yo:.3g}{yunit} at {_with_unit(x, xo)}"
            label += f" (best {yo:.3g}{yunit} at {_with_unit(x, xo)})"
            notes.append(
                f"{', '.join(format_value(k2, v2) for k2, v2 in named.items()) or 'best'}: "
                f"{opt_text}"
            )
            star = [xo, yo]
            if annotate:
                note = {"text": opt_text}
        drawn.append({"x": xs, "y": ys, "label": label, "style": style, "star": star, "note": note})
    ref_x = ref_y = None
    if reference is not None and reference.get("x") is not None:
        xr = float(reference["x"]) * xfactor
        ref_label = str(reference.get("label") or f"reference {_with_unit(x, xr)}")
        ref_x = {"at": xr, "label": ref_label}
        notes.append(f"dotted line: {ref_label}")
    if reference is not None and reference.get("y") is not None:
        yr = float(reference["y"]) * yfactor
        ref_label = str(reference.get("label") or f"reference {yshort} = {_num(yr)}{yunit}")
        if reference.get("x") is not None:
            ref_label = f"{ref_label} ({yshort} = {_num(yr)}{yunit})"
        ref_y = {"at": yr, "label": ref_label}
        notes.append(f"dash-dotted line: {ref_label}")
    if nan_x:
        notes.append(f"{len(nan_x)} points without a value (marked × on the x axis)")
    finite = np.concatenate(finite_all) if finite_all else np.empty(0)
    if yscale is None and finite.size and finite.min() > 0 and finite.max() / finite.min() > 1e3:
        yscale = "log"
    if title is None:
        title = f"{ylabel.split(' [')[0]} against {axis_label(x).split(' [')[0]}"
    params = {
        "figsize": (6.4, 4.3),
        "curves": drawn,
        "categories": categories,
        "ref_x": ref_x,
        "ref_y": ref_y,
        "gamma": is_gamma,
        "nan_x": nan_x,
        "yscale": yscale,
        "xscale": xscale,
        "xlabel": axis_label(x),
        "ylabel": ylabel,
        "legend_title": phrase,
        "title": title,
        "study": study,
    }
    return PlotData("line", params, notes, phrase, argmax)


# --------------------------------------------------------------------------------------
# heatmaps
# --------------------------------------------------------------------------------------
def heatmap_data(
    data: Mapping[str, Any],
    *,
    x: str,
    y: str,
    z: str = "capacity_margin",
    axes: Sequence[str] | None = None,
    architecture: str | None = None,
    title: str | None = None,
    study: str | None = None,
    xscale: str | None = None,
    yscale: str | None = None,
    reduce: str | None = None,
    at: Mapping[str, Any] | None = None,
) -> PlotData:
    """The data of :func:`~vacts_design.report.figures.heatmap_plot` (same parameters)."""
    cols = as_columns(data)
    zcol = resolve_column(list(cols.keys()), z)
    base, _ = _metric_base(zcol)
    lower_better = base in _LOWER_BETTER
    is_gamma = base == "capacity_margin"
    for key in (x, y):
        if len(axis_columns(cols.keys(), key)) != 1:
            raise KeyError(f"heatmap axis {key!r} is a vector leaf; use one component")
    if architecture is None and "architecture" in cols:
        archs: list[str | None] = list(cols.labels_of("architecture"))
    else:
        archs = [architecture]
    xgrid = cols.column_grid(axis_columns(cols.keys(), x)[0])
    ygrid = cols.column_grid(axis_columns(cols.keys(), y)[0])
    nx, ny = max(len(xgrid), 1), max(len(ygrid), 1)
    gkey = ygrid.codes * nx + xgrid.codes
    hidden = [k for k in axes or () if k not in (x, y)]
    zvals = cols.numeric(zcol)
    xv, xcats = _numeric_x(xgrid.values)
    yv, ycats = _numeric_x(ygrid.values)
    xs = xv * (axis_scale(x) if xcats is None else 1)
    ys = yv * (axis_scale(y) if ycats is None else 1)
    grids = []
    voids: list[NDArray[np.bool_]] = []
    phrase = how = ""
    argmax: list[dict[str, Any]] = []
    for arch in archs:
        mask = _arch_mask(cols, arch)
        red, arg, has, how_arch, ph = _reduction(
            cols, gkey, nx * ny, hidden, mask, zvals, reduce, at, lower_better
        )
        if ph and not phrase:
            phrase, how = ph, how_arch
        Z = np.where(has, red, np.nan).reshape(ny, nx)
        voids.append(~has.reshape(ny, nx))  # cells whose every design is excluded
        if ph:
            for cell in np.flatnonzero(np.isfinite(red) & has & (arg >= 0)):
                cy, cx = divmod(int(cell), nx)
                argmax.append(
                    {
                        "curve": (arch or "").upper(),
                        "x": float(xs[cx]),
                        "y": float(ys[cy]),
                        "value": float(red[cell]),
                        "row": int(arg[cell]),
                    }
                )
        grids.append((arch, Z))
    allz = np.concatenate([g[1].ravel() for g in grids])
    finite = allz[np.isfinite(allz)]
    notes: list[str] = []
    if phrase:
        notes.append(f"each cell: {phrase} (reduce: {how}){ADMISSIBLE}")
    if is_gamma or (finite.size and finite.min() < 0 < finite.max()):
        # centred at 0; each side spans its own range so small margins stay visible
        lo = float(finite.min()) if finite.size else -1.0
        hi = float(finite.max()) if finite.size else 1.0
        if lo >= 0:
            lo = -(hi or 1.0)
        if hi <= 0:
            hi = -lo or 1.0
        colours = {"centred": True, "cmap": "RdBu", "lo": lo, "hi": hi}
    else:
        lo = float(finite.min()) if finite.size else 0.0
        hi = float(finite.max()) if finite.size else 1.0
        cmap = "viridis" if not lower_better else "viridis_r"
        colours = {"centred": False, "cmap": cmap, "lo": lo, "hi": hi if hi > lo else lo + 1}
    panels = []
    short, unit = _metric_short(zcol), _metric_unit(zcol)
    for (arch, Z), void in zip(grids, voids, strict=True):
        bad = np.isfinite(Z) & (Z < 0) if is_gamma else np.zeros(Z.shape, bool)
        if bad.any():
            notes.append(
                f"{(arch or '').upper()} {int(bad.sum())} of {Z.size} cells infeasible".strip()
            )
        best = None
        if np.isfinite(Z).any():
            k = int(np.nanargmin(Z) if lower_better else np.nanargmax(Z))
            iy, ix = np.unravel_index(k, Z.shape)
            best = {
                "x": float(xs[ix]),
                "y": float(ys[iy]),
                "label": f"best {short} = {Z[iy, ix]:.3g}{unit}",
            }
            notes.append(
                f"{(arch or '').upper()} best {short} = {Z[iy, ix]:.3g}{unit} at "
                f"{format_value(x, xs[ix] / axis_scale(x))}, "
                f"{format_value(y, ys[iy] / axis_scale(y))}".strip()
            )
        sub = title or f"{metric_label(zcol).split(' [')[0]}"
        panels.append(
            {
                "Z": Z,
                "bad": bad,
                # (only where some cell is void: the other heatmaps' data are unchanged)
                **({"void": void} if void.any() else {}),
                "best": best,
                "title": f"{sub} — {arch.upper()}" if arch else sub,
            }
        )
    params = {
        "figsize": (5.6 * len(panels) + 0.8, 4.4),
        "xs": xs,
        "ys": ys,
        "xcats": xcats,
        "ycats": ycats,
        "panels": panels,
        "colours": colours,
        "xscale": xscale,
        "yscale": yscale,
        "xlabel": axis_label(x),
        "ylabel": axis_label(y),
        "cbar_label": metric_label(zcol) + (f"\n{phrase}" if phrase else ""),
        "study": study,
    }
    return PlotData("heatmap", params, notes, phrase, argmax)


# --------------------------------------------------------------------------------------
# the four spaces (paper Fig. 5) and what limits the designs
# --------------------------------------------------------------------------------------
def spaces_data(
    design: Mapping[str, Any],
    *,
    label: str | None = None,
    title: str | None = None,
    study: str | None = None,
) -> PlotData:
    """The data of :func:`~vacts_design.report.figures.spaces_plot`: the exported design
    itself (its notes come from the drawing: whether W_a has an interior is qhull's say)."""
    return PlotData("spaces", {"design": design, "label": label, "title": title, "study": study})


def limits_data(
    data: Mapping[str, Any], *, study: str | None = None, counts: dict[str, Any] | None = None
) -> PlotData:
    """The data of :func:`~vacts_design.report.figures.limits_plot` (same parameters)."""
    cnt = counts if counts is not None else limit_counts(data)
    return PlotData("limits", {"counts": cnt, "study": study})
