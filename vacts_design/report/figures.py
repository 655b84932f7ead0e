"""Publication figures of a study run: line plots, heatmaps, the four spaces, limit counts.

Every function takes stored results (a mapping column name → 1-D array, as read from
``results.parquet``; or one exported design, ``designs/LABEL-ARCH.json``) and returns a
:class:`matplotlib.figure.Figure`.  Nothing here computes the model: it only draws what the
run directory holds.  No pyplot (no global figure registry); the style is applied through
:func:`matplotlib.rc_context`, so nothing leaks into the caller's matplotlib state.

Each returned figure carries ``fig.vacts_notes``: a list of short sentences (optima,
reductions, infeasible counts) that the report puts in the caption, ``fig.vacts_reduction``
(how the sweep axes the figure does not show were reduced, e.g. "best over drum radius,
winch RotZ", also drawn on the figure) and ``fig.vacts_argmax`` (the design behind each
point).  Aggregations run on integer codes (:mod:`vacts_design.report.table`): a table of
10^7 rows costs a few ``bincount`` passes, never a string per row.
"""

from __future__ import annotations

import functools
import itertools
import re
import textwrap
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import matplotlib
import numpy as np
from matplotlib import colors as mcolors
from matplotlib.artist import Artist
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.layout_engine import ConstrainedLayoutEngine
from matplotlib.lines import Line2D
from matplotlib.patches import Patch, Rectangle
from matplotlib.ticker import MaxNLocator
from matplotlib.transforms import blended_transform_factory
from numpy.typing import NDArray

from .table import Columns, Grid, as_columns, dense_codes, reduce_groups

if TYPE_CHECKING:
    from matplotlib.typing import RcKeyType

__all__ = [
    "ARCH_STYLE",
    "STYLE",
    "arch_codes",
    "axis_columns",
    "axis_label",
    "axis_scale",
    "format_value",
    "heatmap_plot",
    "limit_counts",
    "limits_plot",
    "line_plot",
    "metric_label",
    "resolve_column",
    "save_figure",
    "spaces_plot",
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
    "hatch.color": "#7f0000",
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


# --------------------------------------------------------------------------------------
# names, labels, columns
# --------------------------------------------------------------------------------------
def _styled(func: Callable[..., Figure]) -> Callable[..., Figure]:
    @functools.wraps(func)
    def wrapper(*args, **kwargs):
        with matplotlib.rc_context(STYLE):
            return func(*args, **kwargs)

    return wrapper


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


def axis_label(key: str) -> str:
    """Axis label with its unit in brackets, e.g. ``drum radius [mm]``."""
    label, unit, _ = _axis_info(key)
    return f"{label} [{unit}]"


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
# grouping helpers (integer codes, no string per row: results can hold 10^7 rows)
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


def _count_distinct(code: NDArray[np.int64], size: int) -> int:
    return len(dense_codes(code, size)[1]) if code.size else 0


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
    return _count_distinct(k * na + codes, G * na) > _count_distinct(k, G)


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
        got = g.values[j]
        text = format_value(key, got)
        asked = _tuple(value)
        if not _same(got, asked):
            text += f" (nearest grid value to {format_value(key, asked).split(' = ', 1)[-1]})"
        parts.append(text)
    return rows, ", ".join(parts)


def _tuple(v: Any) -> Any:
    return tuple(v) if isinstance(v, list | tuple) else v


def _same(a: Any, b: Any) -> bool:
    try:
        return bool(np.allclose(np.asarray(a, float), np.asarray(b, float), rtol=1e-12, atol=0))
    except (TypeError, ValueError):
        return str(a) == str(b)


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


def _title(fig: Figure, ax, title: str, study: str | None) -> None:
    ax.set_title(title)
    if study:
        fig.suptitle(f"study: {study}", fontsize=STYLE["figure.titlesize"], fontweight="bold")


class _NotedFigure(Figure):
    """A :class:`~matplotlib.figure.Figure` with ``vacts_notes`` (the caption sentences),
    ``vacts_reduction`` (the reduction over hidden axes, named) and ``vacts_argmax`` (the
    design behind each point: curve or panel, x, (y,) value, results row)."""

    vacts_notes: list[str]
    vacts_reduction: str
    vacts_argmax: list[dict[str, Any]]


def _new_figure(figsize: tuple[float, float]) -> _NotedFigure:
    fig = _NotedFigure(figsize=figsize, layout="constrained")
    FigureCanvasAgg(fig)  # the Agg canvas, explicitly: no pyplot, no global backend
    fig.vacts_notes = []
    fig.vacts_reduction = ""
    fig.vacts_argmax = []
    return fig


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
# line plots
# --------------------------------------------------------------------------------------
@_styled
def line_plot(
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
) -> Figure:
    """A metric against one sweep axis, one curve per value of ``hue``.

    Parameters
    ----------
    data : mapping column → 1-D array, or :class:`~vacts_design.report.table.Columns`
        The results table (or the needed columns of it).
    x : str
        Sweep axis (key path as written in the study).
    y : str
        Metric base name or column (``capacity_margin``, ``tension_max[0]``, …).
    hue : str or list of str, optional
        Axes (or ``architecture``) whose values give one curve each.  The architecture,
        when several are stored, is added so that a curve never mixes designs.
    axes : list of str, optional
        All sweep axes of the study: those that are neither ``x`` nor ``hue`` and vary at a
        given x are *hidden* and reduced per ``reduce``.
    architecture : str, optional
        Draw only this architecture.
    mark : 'optimum' or None
        Mark and annotate the best point of every curve (maximum; minimum for 1/w_s).
    reference : {'x': value, 'y': value, 'label': text}, optional
        Vertical (``x``, in the axis' stored unit) and/or horizontal (``y``) reference line,
        e.g. the paper's optimum.
    xscale, yscale : 'linear' or 'log', optional
        Axis scales (default linear; a positive metric spanning > 3 decades gets log y).
    reduce : 'max', 'min', 'mean' or 'slice', optional
        How the hidden axes are reduced at each x (default: the best design, max — min for
        1/w_s); ``slice`` takes the hidden axes at the grid values nearest ``at``.  Only
        admissible rows (``status != 'excluded'``) count.  The figure says which (legend
        title, ``fig.vacts_reduction``) and lists the design behind each point
        (``fig.vacts_argmax``).
    at : mapping axis → value, optional
        The values of the hidden axes for ``reduce: slice`` (stored units: m, degrees).
    """
    cols = as_columns(data)
    ycol, ylabel, yshort, yunit, yfactor = _y_column(cols, y)
    mask = _arch_mask(cols, architecture)
    hue_keys = [hue] if isinstance(hue, str) else list(hue or [])
    if (
        "architecture" in cols
        and "architecture" not in hue_keys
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
    gkey = keys.code * nx + xgrid.codes
    hidden = [k for k in axes or () if k != x and k not in hue_keys]
    yvals = cols.numeric(ycol)
    red, arg, has, how, phrase = _reduction(
        cols, gkey, G, hidden, mask, yvals, reduce, at, lower_better
    )
    red, arg, has = red.reshape(keys.n, nx), arg.reshape(keys.n, nx), has.reshape(keys.n, nx)
    xs_all, categories = _numeric_x(xgrid.values)
    xs_all = xs_all * (xfactor if categories is None else 1.0)

    fig = _new_figure((6.4, 4.3))
    fig.vacts_reduction = phrase
    if phrase:
        if how in ("max", "min") and phrase.startswith("best"):
            what = "highest" if how == "max" else "lowest"
            fig.vacts_notes.append(f"each point is the {what} value ({phrase}; reduce: {how})")
        else:
            fig.vacts_notes.append(f"each point: {phrase} (reduce: {how})")
    ax = fig.add_subplot()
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
                fig.vacts_argmax.append(
                    {"curve": curve, "x": float(xv), "value": float(yv), "row": int(r)}
                )
        if good.any() and mark == "optimum":
            k = int(np.nanargmin(ys) if lower_better else np.nanargmax(ys))
            xo, yo = xs[k], ys[k]
            opt_text = f"{yshort}* = {yo:.3g}{yunit} at {_with_unit(x, xo)}"
            label += f" (best {yo:.3g}{yunit} at {_with_unit(x, xo)})"
            fig.vacts_notes.append(
                f"{', '.join(format_value(k2, v2) for k2, v2 in named.items()) or 'best'}: "
                f"{opt_text}"
            )
        (line,) = ax.plot(xs, ys, label=label, **style)
        if good.any() and mark == "optimum":
            ax.plot(
                [xo],
                [yo],
                marker="*",
                markersize=11,
                color=line.get_color(),
                markeredgecolor="k",
                markeredgewidth=0.6,
                linestyle="none",
                zorder=5,
            )
            if annotate:
                ax.annotate(
                    opt_text,
                    (xo, yo),
                    xytext=(8, 8 + 12 * (gi % 3)),
                    textcoords="offset points",
                    fontsize=7.5,
                    color=line.get_color(),
                    arrowprops={"arrowstyle": "-", "color": line.get_color(), "lw": 0.6},
                )
    if categories is not None:
        ax.set_xticks(range(len(categories)), categories)
    if reference is not None and reference.get("x") is not None:
        xr = float(reference["x"]) * xfactor
        ref_label = str(reference.get("label") or f"reference {_with_unit(x, xr)}")
        ax.axvline(xr, color="0.35", linestyle=":", linewidth=1.3, label=ref_label, zorder=1)
        fig.vacts_notes.append(f"dotted line: {ref_label}")
    if reference is not None and reference.get("y") is not None:
        yr = float(reference["y"]) * yfactor
        ref_label = str(reference.get("label") or f"reference {yshort} = {_num(yr)}{yunit}")
        if reference.get("x") is not None:
            ref_label = f"{ref_label} ({yshort} = {_num(yr)}{yunit})"
        ax.axhline(yr, color="0.35", linestyle="-.", linewidth=1.2, label=ref_label, zorder=1)
        fig.vacts_notes.append(f"dash-dotted line: {ref_label}")
    if is_gamma:
        ax.axhline(0.0, color="k", linewidth=0.8, zorder=1)
        ylo, yhi = ax.get_ylim()
        if ylo < 0:
            ax.axhspan(
                ylo, 0.0, color=_INFEASIBLE_COLOR, alpha=0.08, zorder=0, label="infeasible (γ < 0)"
            )
            ax.set_ylim(ylo, yhi)
    if nan_x:
        trans = blended_transform_factory(ax.transData, ax.transAxes)
        ax.plot(
            nan_x,
            [0.02] * len(nan_x),
            linestyle="none",
            marker="x",
            color="0.3",
            markersize=4,
            transform=trans,
            label="not computable (e.g. cannot hover)",
            clip_on=False,
        )
        fig.vacts_notes.append(f"{len(nan_x)} points without a value (marked × on the x axis)")
    finite = np.concatenate(finite_all) if finite_all else np.empty(0)
    if yscale is None and finite.size and finite.min() > 0 and finite.max() / finite.min() > 1e3:
        yscale = "log"
    if yscale:
        ax.set_yscale(yscale)
    if xscale:
        ax.set_xscale(xscale)
    ax.set_xlabel(axis_label(x))
    ax.set_ylabel(ylabel)
    handles, _ = ax.get_legend_handles_labels()
    if handles:
        leg = ax.legend(loc="best", ncols=2 if len(handles) > 8 else 1, title=phrase or None)
        if phrase:
            leg.get_title().set_fontsize(7.5)
    if title is None:
        title = f"{ylabel.split(' [')[0]} against {axis_label(x).split(' [')[0]}"
    _title(fig, ax, title, study)
    return fig


# --------------------------------------------------------------------------------------
# heatmaps
# --------------------------------------------------------------------------------------
@_styled
def heatmap_plot(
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
) -> Figure:
    """A metric over two sweep axes; γ < 0 hatched and outlined as infeasible.

    Without ``architecture`` and with several stored, one panel per architecture (shared
    colour scale).  The other sweep axes (``axes``) that vary within a cell are reduced per
    ``reduce`` and ``at`` as in :func:`line_plot` (default: the best design of each cell),
    named on the colour bar and in ``fig.vacts_reduction``.
    """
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
    phrase = ""
    argmax: list[dict[str, Any]] = []
    for arch in archs:
        mask = _arch_mask(cols, arch)
        red, arg, has, _how, ph = _reduction(
            cols, gkey, nx * ny, hidden, mask, zvals, reduce, at, lower_better
        )
        phrase = phrase or ph
        Z = np.where(has, red, np.nan).reshape(ny, nx)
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
        grids.append((arch, xs, xcats, ys, ycats, Z))
    allz = np.concatenate([g[5].ravel() for g in grids])
    finite = allz[np.isfinite(allz)]
    npanel = len(grids)
    fig = _new_figure((5.6 * npanel + 0.8, 4.4))
    fig.vacts_reduction = phrase
    fig.vacts_argmax = argmax
    if phrase:
        fig.vacts_notes.append(f"each cell: {phrase} (reduce: {reduce or 'best'})")

    if is_gamma or (finite.size and finite.min() < 0 < finite.max()):
        cmap = matplotlib.colormaps["RdBu"].with_extremes(bad="#c8c8c8")
        # centred at 0; each side spans its own range so small margins stay visible
        lo = float(finite.min()) if finite.size else -1.0
        hi = float(finite.max()) if finite.size else 1.0
        if lo >= 0:
            lo = -(hi or 1.0)
        if hi <= 0:
            hi = -lo or 1.0
        norm: mcolors.Normalize = mcolors.TwoSlopeNorm(vmin=lo, vcenter=0.0, vmax=hi)
    else:
        cmap = matplotlib.colormaps["viridis" if not lower_better else "viridis_r"]
        cmap = cmap.with_extremes(bad="#c8c8c8")
        lo = float(finite.min()) if finite.size else 0.0
        hi = float(finite.max()) if finite.size else 1.0
        norm = mcolors.Normalize(lo, hi if hi > lo else lo + 1)
    axs = [fig.add_subplot(1, npanel, k + 1) for k in range(npanel)]
    mesh = None
    for ax, (arch, xs, xcats, ys, ycats, Z) in zip(axs, grids, strict=True):
        ax.grid(False)
        mesh = ax.pcolormesh(xs, ys, Z, cmap=cmap, norm=norm, shading="nearest")
        handles: list[Artist] = []
        bad = np.isfinite(Z) & (Z < 0) if is_gamma else np.zeros(Z.shape, bool)
        if bad.any():
            if Z.shape[0] >= 2 and Z.shape[1] >= 2:
                # pad with the cell edges so the hatching covers the border cells fully
                ex, ey = _padded(xs), _padded(ys)
                Zm = np.ma.masked_invalid(np.pad(Z, 1, mode="edge"))
                floor = float(np.nanmin(Z)) - 1.0
                ax.contourf(ex, ey, Zm, levels=[floor, 0.0], colors="none", hatches=["///"])
                if np.nanmax(Z) > 0:
                    ax.contour(ex, ey, Zm, levels=[0.0], colors="k", linewidths=1.2)
            else:
                _hatch_cells(ax, xs, ys, bad)
            handles.append(
                Patch(
                    facecolor="none", edgecolor="#7f0000", hatch="///", label="infeasible (γ < 0)"
                )
            )
            handles.append(Line2D([], [], color="k", lw=1.2, label="γ = 0"))
            fig.vacts_notes.append(
                f"{(arch or '').upper()} {int(bad.sum())} of {Z.size} cells infeasible".strip()
            )
        if np.isnan(Z).any():
            handles.append(Patch(facecolor="#c8c8c8", label="not computable"))
        if np.isfinite(Z).any():
            k = int(np.nanargmin(Z) if lower_better else np.nanargmax(Z))
            iy, ix = np.unravel_index(k, Z.shape)
            ax.plot(
                [xs[ix]],
                [ys[iy]],
                marker="*",
                markersize=12,
                color="gold",
                markeredgecolor="k",
                linestyle="none",
                label=f"best {_metric_short(zcol)} = {Z[iy, ix]:.3g}{_metric_unit(zcol)}",
            )
            handles.append(ax.lines[-1])
            fig.vacts_notes.append(
                f"{(arch or '').upper()} best {_metric_short(zcol)} = {Z[iy, ix]:.3g}"
                f"{_metric_unit(zcol)} at {format_value(x, xs[ix] / axis_scale(x))}, "
                f"{format_value(y, ys[iy] / axis_scale(y))}".strip()
            )
        if xcats:
            ax.set_xticks(range(len(xcats)), xcats)
        if ycats:
            ax.set_yticks(range(len(ycats)), ycats)
        if xscale:
            ax.set_xscale(xscale)
        if yscale:
            ax.set_yscale(yscale)
        ax.set_xlabel(axis_label(x))
        ax.set_ylabel(axis_label(y))
        ax.legend(
            handles=handles,
            loc="upper center",
            bbox_to_anchor=(0.5, -0.13),
            ncols=min(len(handles), 4),
            frameon=False,
        )
        sub = title or f"{metric_label(zcol).split(' [')[0]}"
        ax.set_title(f"{sub} — {arch.upper()}" if arch else sub)
    assert mesh is not None  # grids is not empty (np.concatenate above)
    cbar = fig.colorbar(mesh, ax=axs, shrink=0.95)
    cbar.set_label(metric_label(zcol) + (f"\n{phrase}" if phrase else ""))
    if isinstance(norm, mcolors.TwoSlopeNorm):  # nice ticks on both sides of 0
        loc = MaxNLocator(4)
        vmin, vmax = norm.vmin, norm.vmax
        assert vmin is not None and vmax is not None  # both given to TwoSlopeNorm
        ticks = np.concatenate([loc.tick_values(vmin, 0), loc.tick_values(0, vmax)])
        ticks = np.unique(ticks[(ticks >= vmin) & (ticks <= vmax)])
        cbar.set_ticks(ticks)  # type: ignore[arg-type]  # matplotlib stubs: takes array-likes
    if study:
        fig.suptitle(f"study: {study}", fontweight="bold")
    return fig


def _edges(v: np.ndarray) -> np.ndarray:
    """Cell edges of centres ``v`` (as ``pcolormesh(shading='nearest')`` draws them)."""
    if v.size == 1:
        return np.array([v[0] - 0.5, v[0] + 0.5])
    mid = (v[1:] + v[:-1]) / 2
    return np.concatenate([[2 * v[0] - mid[0]], mid, [2 * v[-1] - mid[-1]]])


def _padded(v: np.ndarray) -> np.ndarray:
    """Centres with the outer cell edges added: ``[edge0, v..., edgeN]``."""
    e = _edges(v)
    return np.concatenate([[e[0]], v, [e[-1]]])


def _hatch_cells(ax, xs, ys, bad) -> None:
    ex, ey = _edges(xs), _edges(ys)
    for iy, ix in zip(*np.nonzero(bad), strict=True):
        ax.add_patch(
            Rectangle(
                (ex[ix], ey[iy]),
                ex[ix + 1] - ex[ix],
                ey[iy + 1] - ey[iy],
                facecolor="none",
                edgecolor="#7f0000",
                hatch="///",
                lw=0.8,
            )
        )


# --------------------------------------------------------------------------------------
# the four spaces (paper Fig. 5)
# --------------------------------------------------------------------------------------
def _box_faces(lo: np.ndarray, hi: np.ndarray) -> list[np.ndarray]:
    # 8 corners, index bits (x, y, z)
    c = np.array(list(itertools.product(*zip(lo, hi, strict=True))))
    faces = []
    for axis in range(3):
        for side in (0, 1):
            sel = [k for k in range(8) if ((k >> (2 - axis)) & 1) == side]
            quad = c[sel][[0, 1, 3, 2]]
            faces.append(quad)
    return faces


def _equal_aspect(ax, lo: np.ndarray, hi: np.ndarray, pad: float = 0.08) -> None:
    """Equal data scale on the three axes; a very thin axis is widened (about its centre) to
    half the largest span, so the shape stays true and the ticks stay readable."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    span = np.maximum(hi - lo, 1e-9)
    want = np.maximum(span, 0.5 * span.max())
    mid = (lo + hi) / 2
    lo, hi = mid - want / 2 - pad * want, mid + want / 2 + pad * want
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_zlim(lo[2], hi[2])
    ax.set_box_aspect(hi - lo, zoom=0.85)
    for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
        axis.set_major_locator(MaxNLocator(5))


def _box_panel(
    fig, pos, lo, hi, point, labels, point_label, box_label, title, colour, extra_points=()
):
    """An interval box of dimension 1-3 with an operating point (2-D axes below three)."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    dim = lo.size
    if dim >= 3:
        from mpl_toolkits.mplot3d.art3d import Poly3DCollection  # only the 3-D figures

        ax = fig.add_subplot(*pos, projection="3d")
        ax.add_collection3d(
            Poly3DCollection(
                _box_faces(lo[:3], hi[:3]),
                facecolor=colour,
                edgecolor="k",
                linewidths=0.8,
                alpha=0.18,
            )
        )
        handles = [Patch(facecolor=colour, edgecolor="k", alpha=0.4, label=box_label)]
        for p, lab, mk, col in [(point, point_label, "o", "k"), *extra_points]:
            if p is not None and np.all(np.isfinite(p[:3])):
                ax.scatter(
                    *np.asarray(p[:3])[:, None], color=col, s=30, marker=mk, depthshade=False
                )
                handles.append(Line2D([], [], marker=mk, color=col, linestyle="none", label=lab))
        lims_lo, lims_hi = np.minimum(lo[:3], 0), hi[:3].copy()
        for p, *_ in [(point,), *extra_points]:
            if p is not None and np.all(np.isfinite(p[:3])):
                lims_lo = np.minimum(lims_lo, np.asarray(p[:3], float))
                lims_hi = np.maximum(lims_hi, np.asarray(p[:3], float))
        _equal_aspect(ax, lims_lo, lims_hi)
        ax.set_xlabel(labels[0])
        ax.set_ylabel(labels[1])
        ax.set_zlabel(labels[2])
        ax.view_init(elev=22, azim=-60)
    else:
        ax = fig.add_subplot(*pos)
        if dim == 2:
            rect = Rectangle(lo, *(hi - lo), facecolor=colour, edgecolor="k", alpha=0.3)
            ax.add_patch(rect)
            pts = [(point, point_label, "o", "k"), *extra_points]
            for p, _lab, mk, col in pts:
                if p is not None and np.all(np.isfinite(p[:2])):
                    ax.plot(p[0], p[1], marker=mk, color=col, linestyle="none")
            ax.set_xlim(min(lo[0], 0) - 0.05 * hi[0], hi[0] * 1.08)
            ax.set_ylim(min(lo[1], 0) - 0.05 * hi[1], hi[1] * 1.08)
            ax.set_xlabel(labels[0])
            ax.set_ylabel(labels[1])
        else:
            ax.plot([lo[0], hi[0]], [0, 0], color=colour, lw=6, alpha=0.5)
            if point is not None:
                ax.plot([point[0]], [0], "ko")
            ax.set_xlabel(labels[0])
            ax.set_ylabel("(one dimension) [-]")
            ax.set_yticks([])
        handles = [Patch(facecolor=colour, edgecolor="k", alpha=0.4, label=box_label)]
        for p, lab, mk, col in [(point, point_label, "o", "k"), *extra_points]:
            if p is not None:
                handles.append(Line2D([], [], marker=mk, color=col, linestyle="none", label=lab))
    ax.set_title(title, fontsize=9.5)
    ax.legend(handles=handles, loc="upper left", fontsize=7)
    return ax


def _merged_facets(points: np.ndarray, hull) -> list[np.ndarray]:
    """Polygons of a 3-D hull with coplanar triangles merged (clean zonotope faces)."""
    eq = hull.equations
    scale = max(np.abs(points).max(), 1e-12)
    keys = np.round(np.column_stack([eq[:, :3], eq[:, 3] / scale]), 6)
    _, inv = np.unique(keys, axis=0, return_inverse=True)
    polys = []
    for g in np.unique(inv):
        verts = np.unique(hull.simplices[inv.ravel() == g].ravel())
        P = points[verts]
        n = eq[np.flatnonzero(inv.ravel() == g)[0], :3]
        c = P.mean(axis=0)
        a = P[0] - c
        if np.linalg.norm(a) < 1e-15:
            continue
        a /= np.linalg.norm(a)
        b = np.cross(n, a)
        ang = np.arctan2((P - c) @ b, (P - c) @ a)
        polys.append(P[np.argsort(ang)])
    return polys


def _sphere(ax, centre, radius, colour, alpha=0.25):
    u = np.linspace(0, 2 * np.pi, 25)
    v = np.linspace(0, np.pi, 13)
    xs = centre[0] + radius * np.outer(np.cos(u), np.sin(v))
    ys = centre[1] + radius * np.outer(np.sin(u), np.sin(v))
    zs = centre[2] + radius * np.outer(np.ones_like(u), np.cos(v))
    ax.plot_surface(xs, ys, zs, color=colour, alpha=alpha, linewidth=0, shade=True)


def _per_multirotor(design: Mapping[str, Any], key: str, n: int) -> np.ndarray | None:
    v = design.get(key)
    if v is None:
        return None
    a = np.asarray(v, dtype=float).ravel()
    if a.size == 1:
        a = np.full(n, a[0])
    return a


@_styled
def spaces_plot(
    design: Mapping[str, Any],
    *,
    label: str | None = None,
    title: str | None = None,
    study: str | None = None,
) -> Figure:
    """The four spaces of wrench analysis of one exported design (paper Fig. 5).

    (a) propeller space P: the hypercube ``[f_min, f_max]^3`` of the first three
    propellers of multirotor 1, with its propeller thrusts (``propeller_thrusts`` when
    exported, else the mean share ``‖f_1‖/n_p`` on the diagonal);
    (b) thrust space H: the box of the multirotors' thrust windows at the upper tension
    bounds, with the thrust each needs there; (c) tension space T: the box
    ``[t̲_i, t̄_i]`` with the upper-bound corner and the minimum-norm tension ``W⁺w_t``
    producing the task wrench; (d) the available wrench set W_a = {W t : t ∈ T} (force
    projection for a rigid body), the task wrench and the capacity-margin ball of radius |γ|.

    ``design`` is ``designs/LABEL-ARCH.json`` of a run directory.
    """
    W = np.asarray(design["W"], dtype=float)
    lo = np.asarray(design["tension_lo"], dtype=float)
    hi = np.asarray(design["tension_hi"], dtype=float)
    req = np.atleast_2d(np.asarray(design.get("required", design.get("required_wrench")), float))
    gamma = design.get("capacity_margin")
    gamma = float(gamma) if gamma is not None else float("nan")
    arch = str(design.get("architecture", "")).upper()
    d, m = W.shape
    quads = list(design.get("quadrotors") or [])
    n = len(quads) or len(np.atleast_1d(design.get("n_propellers", [4])))
    fig = _new_figure((10.5, 8.8))
    engine = fig.get_layout_engine()
    assert isinstance(engine, ConstrainedLayoutEngine)  # as _new_figure makes it
    engine.set(h_pad=0.12, hspace=0.06)  # room for the 3-D axis labels

    # (a) propeller space
    npro = _per_multirotor(design, "n_propellers", n)
    fmin = _per_multirotor(design, "thrust_min", n)
    fmax = _per_multirotor(design, "thrust_max", n)
    np1 = int(npro[0]) if npro is not None else 4
    k3 = min(np1, 3)
    if fmin is not None and fmax is not None:
        plo, phi = np.full(k3, fmin[0]), np.full(k3, fmax[0])
        props = design.get("propeller_thrusts")
        if props is None and quads and quads[0].get("propeller_thrusts_at_max_tension_N"):
            props = [q.get("propeller_thrusts_at_max_tension_N") for q in quads]
        extra: list[tuple[np.ndarray, str, str, str]] = []
        if props is not None and np.asarray(props[0], float).size >= k3:
            op = np.asarray(props[0], float)[:k3]
            op_label = "propeller thrusts at t̄"
        elif quads and quads[0].get("thrust_at_max_tension_N") is not None:
            op = np.full(k3, float(quads[0]["thrust_at_max_tension_N"]) / np1)
            op_label = "mean propeller thrust ‖f₁‖/n_p at t̄"
        else:
            op, op_label = None, "operating point"
        _box_panel(
            fig,
            (2, 2, 1),
            plo,
            phi,
            op,
            [f"f_p{i + 1} [N]" for i in range(3)],
            op_label,
            f"[{_num(fmin[0])}, {_num(fmax[0])}]{str(np1).translate(_SUPERSCRIPT)} N"
            f" (first {k3} shown)",
            f"(a) propeller space P — multirotor 1, propellers 1–{k3}",
            "#2ca02c",
            extra,
        )
    else:
        ax = fig.add_subplot(2, 2, 1)
        ax.text(0.5, 0.5, "propeller bounds not exported", ha="center", va="center")
        ax.set_xlabel("f_p1 [N]")
        ax.set_ylabel("f_p2 [N]")
        ax.set_title("(a) propeller space P")

    # (b) thrust space
    win = np.array(
        [q.get("thrust_window_at_max_tension_N") or [np.nan, np.nan] for q in quads], dtype=float
    ).reshape(-1, 2)
    thr = np.array([q.get("thrust_at_max_tension_N") for q in quads], dtype=float)
    if win.size and np.isfinite(win).all():
        _box_panel(
            fig,
            (2, 2, 2),
            win[:, 0],
            win[:, 1],
            thr,
            [f"f_{j + 1} [N]" for j in range(3)],
            "thrust ‖f_j‖ at t̄",
            "thrust windows [f̲_z, f̄_z] at t̄",
            "(b) thrust space H"
            + (" (constant for the ACTS)" if arch == "ACTS" else " (at the upper tension bounds)"),
            "#1f77b4",
        )
    else:
        ax = fig.add_subplot(2, 2, 2)
        ax.text(
            0.5,
            0.5,
            "no thrust window (multirotor infeasible)",
            ha="center",
            va="center",
            transform=ax.transAxes,
        )
        ax.set_xlabel("f_1 [N]")
        ax.set_ylabel("f_2 [N]")
        ax.set_title("(b) thrust space H")

    # (c) tension space
    t_task = None
    wt = req[int(design.get("binding_vertex") or 0) % len(req)]
    if np.isfinite(W).all() and np.isfinite(wt).all():
        t_task = np.linalg.pinv(W) @ wt
    ok_box = np.isfinite(lo).all() and np.isfinite(hi).all()
    if ok_box:
        extra = []
        if t_task is not None:
            extra.append((t_task, "minimum-norm tension W⁺w_t", "^", "#d62728"))
        _box_panel(
            fig,
            (2, 2, 3),
            lo,
            hi,
            hi,
            [f"t_{i + 1} [N]" for i in range(3)],
            "upper bounds t̄",
            "tension box [t̲_i, t̄_i]",
            "(c) tension space T" + (f" (first 3 of {m} cables)" if m > 3 else ""),
            "#ff7f0e",
            extra,
        )
    else:
        ax = fig.add_subplot(2, 2, 3)
        ax.text(
            0.5, 0.5, "no feasible tension box", ha="center", va="center", transform=ax.transAxes
        )
        ax.set_xlabel("t_1 [N]")
        ax.set_ylabel("t_2 [N]")
        ax.set_title("(c) tension space T")

    # (d) wrench set
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection  # only the 3-D figures

    ax = fig.add_subplot(2, 2, 4, projection="3d")
    F = W[:3]
    handles: list[Artist] = []
    if ok_box and m <= 16:
        corners = np.array(list(itertools.product(*zip(lo, hi, strict=True))))  # (2^m, m)
        pts = corners @ F.T
        try:
            from scipy.spatial import ConvexHull, QhullError

            hull = ConvexHull(pts)
            polys = _merged_facets(pts, hull)
            ax.add_collection3d(
                Poly3DCollection(
                    polys, facecolor="#9467bd", edgecolor="#3f2a56", linewidths=0.6, alpha=0.2
                )
            )
            wlo, whi = pts.min(axis=0), pts.max(axis=0)
        except (QhullError, ValueError):
            ax.scatter(*pts.T, color="#9467bd", s=8)
            wlo, whi = pts.min(axis=0), pts.max(axis=0)
            fig.vacts_notes.append("the available wrench set is flat (no interior)")
        handles.append(
            Patch(
                facecolor="#9467bd",
                edgecolor="#3f2a56",
                alpha=0.4,
                label="W_a" + (" (force projection)" if d == 6 else ""),
            )
        )
    else:
        wlo = whi = req[:, :3].mean(axis=0)
    rq = req[:, :3]
    ax.scatter(*rq.T, color="k", s=30, depthshade=False)
    handles.append(
        Line2D(
            [],
            [],
            marker="o",
            color="k",
            linestyle="none",
            label="task wrench w_t" if len(rq) == 1 else "task wrench set vertices",
        )
    )
    lo3, hi3 = np.minimum(wlo, rq.min(axis=0)), np.maximum(whi, rq.max(axis=0))
    if np.isfinite(gamma) and abs(gamma) > 0:
        centre = wt[:3]
        col = "#2ca02c" if gamma >= 0 else _INFEASIBLE_COLOR
        _sphere(ax, centre, abs(gamma), col)
        handles.append(
            Patch(
                facecolor=col,
                alpha=0.4,
                label=f"capacity-margin ball, γ = {gamma:.3g} N"
                + ("" if gamma >= 0 else " (outside W_a)"),
            )
        )
        lo3 = np.minimum(lo3, centre - abs(gamma))
        hi3 = np.maximum(hi3, centre + abs(gamma))
    _equal_aspect(ax, lo3, hi3)
    ax.set_xlabel("f_x [N]")
    ax.set_ylabel("f_y [N]")
    ax.set_zlabel("f_z [N]")
    ax.view_init(elev=18, azim=-55)
    ax.set_title(
        "(d) available wrench set W_a" + (" — force projection" if d == 6 else ""), fontsize=9.5
    )
    ax.legend(handles=handles, loc="upper left", fontsize=7)
    name = label or design.get("label") or "design"
    head = title or f"Four spaces of design '{name}' ({arch}), γ = {gamma:.3g} N"
    fig.suptitle((f"study: {study} — " if study else "") + head, fontweight="bold")
    fig.vacts_notes.append(f"capacity margin γ = {gamma:.4g} N ({design.get('status', '?')})")
    return fig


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
    first = np.full(len(c.labels), cols.rows, np.int64)
    np.minimum.at(first, codes, np.arange(cols.rows, dtype=np.int64))
    order = [int(j) for j in np.argsort(first, kind="stable") if first[j] < cols.rows]
    rank = np.zeros(len(c.labels), np.int64)
    rank[order] = np.arange(len(order))
    return rank[codes], [str(c.labels[j]) for j in order]


def _count_by(
    cols: Columns, name: str, arch: NDArray[np.int64], archs: list[str], rows: NDArray[np.bool_]
) -> dict[str, dict[str, int]]:
    """``{label: {architecture: rows}}`` of a text column over the selected rows."""
    c = cols.coded(name)
    A = len(archs)
    pair = np.asarray(c.codes, dtype=np.int64)[rows] * A + arch[rows]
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
    'limits': {limit: {arch: n}}, 'limits_scope': 'infeasible' | 'all', 'cables': m}``;
    ``limits`` counts (design, cable) pairs whose upper tension bound is set by the limit.
    Counted on integer codes (one ``bincount`` per column, no string per row).
    """
    cols = as_columns(data)
    n = cols.rows
    arch, archs = arch_codes(cols)
    if "status" in cols:
        st = cols.coded("status")
        ok = np.flatnonzero(st.labels == "ok")
        bad = np.asarray(st.codes) != (ok[0] if ok.size else -1)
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
    }


@_styled
def limits_plot(
    data: Mapping[str, Any], *, study: str | None = None, counts: dict[str, Any] | None = None
) -> Figure:
    """What limits the designs: (a) reasons of the infeasible designs, (b) the binding
    upper-tension limit of each cable (infeasible designs; all designs if none is).
    ``counts``: :func:`limit_counts` of ``data`` when already computed."""
    cnt = counts if counts is not None else limit_counts(data)
    archs = cnt["architectures"]
    fig = _new_figure((11.0, 4.2))
    axa = fig.add_subplot(1, 2, 1)
    axb = fig.add_subplot(1, 2, 2)
    width = 0.8 / max(len(archs), 1)

    def colour(a, i):
        return ARCH_STYLE.get(a, {}).get("color", _CYCLE[i % len(_CYCLE)])

    reasons = cnt["reasons"]
    if reasons:
        labels = [textwrap.fill(r, 38) for r in reasons]
        pos = np.arange(len(labels))
        for i, a in enumerate(archs):
            vals = [reasons[r].get(a, 0) for r in reasons]
            axa.barh(
                pos + (i - (len(archs) - 1) / 2) * width,
                vals,
                height=width,
                color=colour(a, i),
                label=a.upper(),
            )
        axa.set_yticks(pos, labels, fontsize=7)
        axa.invert_yaxis()
    else:
        axa.text(
            0.5, 0.5, "every design is feasible", ha="center", va="center", transform=axa.transAxes
        )
        axa.set_yticks([])
    axa.set_xlabel("number of designs [-]")
    axa.set_ylabel("reason [-]")
    axa.set_title(f"(a) why designs are infeasible ({cnt['not_ok']} of {cnt['rows']} rows)")
    limits = cnt["limits"]
    if limits:
        pos = np.arange(len(limits))
        for i, a in enumerate(archs):
            vals = [limits[k].get(a, 0) for k in limits]
            axb.bar(
                pos + (i - (len(archs) - 1) / 2) * width,
                vals,
                width=width,
                color=colour(a, i),
                label=a.upper(),
            )
        axb.set_xticks(pos, [k.replace("_", "\n") for k in limits], fontsize=7.5)
    else:
        axb.text(
            0.5,
            0.5,
            "binding limits not recorded\n(add metric 'limits')",
            ha="center",
            va="center",
            transform=axb.transAxes,
        )
    axb.set_xlabel("limit setting the upper tension bound t̄ [-]")
    axb.set_ylabel("number of cables [designs × cables]")
    scope = "infeasible designs" if cnt["limits_scope"] == "infeasible" else "all designs"
    axb.set_title(f"(b) binding upper-tension limit, {scope}")
    for ax in (axa, axb):
        if len(archs) > 1 and ax.get_legend_handles_labels()[0]:
            ax.legend()
    if study:
        fig.suptitle(f"study: {study} — what limits the designs", fontweight="bold")
    return fig


# --------------------------------------------------------------------------------------
# output
# --------------------------------------------------------------------------------------
def save_figure(fig: Figure, base: str | Path) -> tuple[Path, Path]:
    """Write ``BASE.png`` (150 dpi) and ``BASE.svg``; returns both paths."""
    base = Path(base)
    base.parent.mkdir(parents=True, exist_ok=True)
    png, svg = base.with_suffix(".png"), base.with_suffix(".svg")
    with matplotlib.rc_context(STYLE):
        fig.savefig(png, dpi=150, metadata={"Software": None})
        # the layout is done: the SVG takes the same positions (no second layout pass)
        engine = fig.get_layout_engine()
        fig.set_layout_engine("none")
        try:
            fig.savefig(svg, metadata={"Date": None})
        finally:
            fig.set_layout_engine(engine)
    return png, svg
