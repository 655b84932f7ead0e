"""Publication figures of a study run: line plots, heatmaps, the four spaces, limit counts.

Every figure is drawn from its :class:`~vacts_design.report.plotdata.PlotData` (the numbers
and text it shows, computed from the stored results without matplotlib) by :func:`draw`;
:func:`line_plot`, :func:`heatmap_plot`, :func:`spaces_plot` and :func:`limits_plot` do both
steps and take stored results (a mapping column name → 1-D array, as read from
``results.parquet``, or :class:`~vacts_design.report.table.Columns`; or one exported design,
``designs/LABEL-ARCH.json``) and return a :class:`matplotlib.figure.Figure`.  Nothing here
computes the model: it only draws what the run directory holds.  No pyplot (no global figure
registry); the style is applied through :func:`matplotlib.rc_context`, so nothing leaks into
the caller's matplotlib state.

Each returned figure carries ``fig.vacts_notes``: a list of short sentences (optima,
reductions, infeasible counts) that the report puts in the caption, ``fig.vacts_reduction``
(how the sweep axes the figure does not show were reduced, e.g. "best over drum radius,
winch RotZ", also drawn on the figure) and ``fig.vacts_argmax`` (the design behind each
point).  The labels, units and counts (:func:`axis_label`, :func:`limit_counts`, …) are those
of :mod:`vacts_design.report.plotdata`, re-exported here.
"""

from __future__ import annotations

import itertools
import textwrap
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import matplotlib
import numpy as np
from matplotlib import colors as mcolors
from matplotlib.artist import Artist
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.layout_engine import ConstrainedLayoutEngine
from matplotlib.legend_handler import HandlerTuple
from matplotlib.lines import Line2D
from matplotlib.patches import Patch, PathPatch, Rectangle
from matplotlib.path import Path as MplPath
from matplotlib.text import Text
from matplotlib.ticker import MaxNLocator, StrMethodFormatter
from matplotlib.transforms import Bbox, blended_transform_factory

from .plotdata import (
    _CYCLE,
    _INFEASIBLE_COLOR,
    _SUPERSCRIPT,
    ARCH_STYLE,
    STYLE,
    PlotData,
    _num,
    arch_codes,
    axis_columns,
    axis_label,
    axis_scale,
    format_value,
    heatmap_data,
    limit_counts,
    limits_data,
    line_data,
    metric_label,
    resolve_column,
    spaces_data,
    status_counts,
)

__all__ = [
    "ARCH_STYLE",
    "STYLE",
    "arch_codes",
    "axis_columns",
    "axis_label",
    "axis_scale",
    "draw",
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


class _NotedFigure(Figure):
    """A :class:`~matplotlib.figure.Figure` with ``vacts_notes`` (the caption sentences),
    ``vacts_reduction`` (the reduction over hidden axes, named) and ``vacts_argmax`` (the
    design behind each point: curve or panel, x, (y,) value, results row)."""

    vacts_notes: list[str]
    vacts_reduction: str
    vacts_argmax: list[dict[str, Any]]


def _new_figure(figsize: tuple[float, float]) -> _NotedFigure:
    fig = _NotedFigure(figsize=(float(figsize[0]), float(figsize[1])), layout="constrained")
    FigureCanvasAgg(fig)  # the Agg canvas, explicitly: no pyplot, no global backend
    fig.vacts_notes = []
    fig.vacts_reduction = ""
    fig.vacts_argmax = []
    return fig


def _title(fig: Figure, ax, title: str, study: str | None) -> None:
    ax.set_title(title)
    if study:
        fig.suptitle(f"study: {study}", fontsize=STYLE["figure.titlesize"], fontweight="bold")


def draw(data: PlotData) -> _NotedFigure:
    """The figure of ``data`` (its notes: those of ``data``, then the drawing's own)."""
    drawer = _DRAWERS.get(data.kind)
    if drawer is None:
        raise ValueError(f"unknown figure kind {data.kind!r}")
    with matplotlib.rc_context(STYLE):
        fig = drawer(data.params)
    fig.vacts_notes = [*data.notes, *fig.vacts_notes]
    fig.vacts_reduction = data.reduction
    fig.vacts_argmax = list(data.argmax)
    return fig


# --------------------------------------------------------------------------------------
# line plots
# --------------------------------------------------------------------------------------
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
    return draw(
        line_data(
            data,
            x=x,
            y=y,
            hue=hue,
            axes=axes,
            architecture=architecture,
            title=title,
            study=study,
            mark=mark,
            reference=reference,
            xscale=xscale,
            yscale=yscale,
            reduce=reduce,
            at=at,
        )
    )


def _draw_line(p: dict[str, Any]) -> _NotedFigure:
    fig = _new_figure(p["figsize"])
    ax = fig.add_subplot()
    notes: list[tuple[str, tuple[float, float], str]] = []  # text, point, colour
    for c in p["curves"]:
        (line,) = ax.plot(c["x"], c["y"], label=c["label"], **c["style"])
        if c["star"] is not None:
            xo, yo = c["star"]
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
            if c["note"] is not None:
                notes.append((c["note"]["text"], (xo, yo), str(line.get_color())))
    categories = p["categories"]
    if categories is not None:
        ax.set_xticks(range(len(categories)), categories)
    if p["ref_x"] is not None:
        r = p["ref_x"]
        ax.axvline(r["at"], color="0.35", linestyle=":", linewidth=1.3, label=r["label"], zorder=1)
    if p["ref_y"] is not None:
        r = p["ref_y"]
        ax.axhline(r["at"], color="0.35", linestyle="-.", linewidth=1.2, label=r["label"], zorder=1)
    if p["gamma"]:
        ax.axhline(0.0, color="k", linewidth=0.8, zorder=1)
        ylo, yhi = ax.get_ylim()
        if ylo < 0:
            ax.axhspan(
                ylo, 0.0, color=_INFEASIBLE_COLOR, alpha=0.08, zorder=0, label="infeasible (γ < 0)"
            )
            ax.set_ylim(ylo, yhi)
    nan_x = p["nan_x"]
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
    if p["yscale"]:
        ax.set_yscale(p["yscale"])
    if p["xscale"]:
        ax.set_xscale(p["xscale"])
    ax.set_xlabel(p["xlabel"])
    ax.set_ylabel(p["ylabel"])
    handles, _ = ax.get_legend_handles_labels()
    phrase = p["legend_title"]
    if handles:
        leg = ax.legend(loc="best", ncols=2 if len(handles) > 8 else 1, title=phrase or None)
        if phrase:
            leg.get_title().set_fontsize(7.5)
    _title(fig, ax, p["title"], p["study"])
    if notes:
        _place_notes(fig, ax, notes)
    return fig


#: Where a note may stand about its point, offsets in points, nearest first (the text's
#: corner or side nearest the point sits there): at each distance the four diagonals (upper
#: right first), above, below, right, left.
_NOTE_OFFSETS = tuple(
    (dx * r, dy * r)
    for r in (8, 16, 28, 44)
    for dx, dy in ((1, 1), (1, -1), (-1, 1), (-1, -1), (0, 1), (0, -1), (1, 0), (-1, 0))
)
_NOTE_ALIGN = {-1: "right", 0: "center", 1: "left"}
_NOTE_VALIGN = {-1: "top", 0: "center", 1: "bottom"}
#: Room (points) kept between a note's text and what it must not touch.
_NOTE_PAD = 2.0
#: A line style or marker that draws nothing.
_NO_LINE = ("None", "none", "", " ", None)


def _place_notes(fig: Figure, ax, notes: Sequence[tuple[str, tuple[float, float], str]]) -> None:
    """Annotate each point with its text where the text touches no line of the axes (curves,
    reference lines), no marker (the stars among them), no other note and not the legend,
    inside the axes: the first such place of :data:`_NOTE_OFFSETS`, else the first of those
    touching the fewest.

    The places are measured on the figure laid out as :func:`save_figure` lays it out (at
    the PNG's dpi; the notes stay inside the axes, so they do not change the layout), and
    the legend, whose ``best`` place would otherwise move once the notes are drawn, is fixed
    where it stands.  Pure geometry on the figure: the same inputs give the same places."""
    canvas = fig.canvas
    assert isinstance(canvas, FigureCanvasAgg)  # as _new_figure makes it
    dpi = fig.get_dpi()
    fig.set_dpi(_PNG_DPI)
    try:
        renderer = canvas.get_renderer()
        engine = fig.get_layout_engine()
        if engine is not None:
            engine.execute(fig)
        paths, boxes = _note_obstacles(ax, renderer)
        frame = ax.get_window_extent(renderer)
        pad = _NOTE_PAD * _PNG_DPI / 72
        for text, point, colour in notes:
            ann = ax.annotate(
                text,
                point,
                xytext=_NOTE_OFFSETS[0],
                textcoords="offset points",
                fontsize=7.5,
                color=colour,
                arrowprops={"arrowstyle": "-", "color": colour, "lw": 0.6},
            )
            best: tuple[int, int] | None = None
            for k, off in enumerate(_NOTE_OFFSETS):
                box = _aim(ann, off, renderer).padded(pad)
                hits = (
                    sum(path.intersects_bbox(box, filled=False) for path in paths)
                    + sum(box.overlaps(b) for b in boxes)
                    + (0 if _inside(box, frame) else 1)
                )
                if best is None or hits < best[0]:
                    best = (hits, k)
                if hits == 0:
                    break
            assert best is not None
            boxes.append(_aim(ann, _NOTE_OFFSETS[best[1]], renderer))
    finally:
        fig.set_dpi(dpi)


def _note_obstacles(ax, renderer) -> tuple[list[MplPath], list[Bbox]]:
    """What a note must not touch, in display pixels: the drawn lines of the axes (paths),
    their markers and the legend (boxes); the legend fixed where ``best`` puts it now."""
    paths: list[MplPath] = []
    boxes: list[Bbox] = []
    px = renderer.points_to_pixels(1.0)
    for ln in ax.get_lines():
        if not ln.get_visible():
            continue
        xy = ln.get_transform().transform(np.asarray(ln.get_xydata(), float))
        if ln.get_linestyle() not in _NO_LINE and len(xy) > 1:
            paths.append(ln.get_transform().transform_path(ln.get_path()))
        if ln.get_marker() not in _NO_LINE:
            r = ln.get_markersize() / 2 * px
            boxes.extend(
                Bbox.from_extents(x - r, y - r, x + r, y + r)
                for x, y in xy
                if np.isfinite(x) and np.isfinite(y)
            )
    leg = ax.get_legend()
    if leg is not None:
        box = leg.get_window_extent(renderer)
        leg.set_loc(tuple(ax.transAxes.inverted().transform((box.x0, box.y0))))
        boxes.append(box)
    return paths, boxes


def _aim(ann, off: tuple[float, float], renderer) -> Bbox:
    """Put an annotation's text at ``off`` (points) from its point, aligned away from it;
    the box of its text (without the line to the point), in display pixels."""
    ann.xyann = off
    ann.set_horizontalalignment(_NOTE_ALIGN[int(np.sign(off[0]))])
    ann.set_verticalalignment(_NOTE_VALIGN[int(np.sign(off[1]))])
    ann.update_positions(renderer)
    return Text.get_window_extent(ann, renderer)


def _inside(box, frame) -> bool:
    return bool(
        box.x0 >= frame.x0 and box.y0 >= frame.y0 and box.x1 <= frame.x1 and box.y1 <= frame.y1
    )


# --------------------------------------------------------------------------------------
# heatmaps
# --------------------------------------------------------------------------------------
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
    return draw(
        heatmap_data(
            data,
            x=x,
            y=y,
            z=z,
            axes=axes,
            architecture=architecture,
            title=title,
            study=study,
            xscale=xscale,
            yscale=yscale,
            reduce=reduce,
            at=at,
        )
    )


def _draw_heatmap(p: dict[str, Any]) -> _NotedFigure:
    c = p["colours"]
    cmap = matplotlib.colormaps[c["cmap"]].with_extremes(bad="#c8c8c8")
    norm: mcolors.Normalize
    if c["centred"]:
        norm = mcolors.TwoSlopeNorm(vmin=c["lo"], vcenter=0.0, vmax=c["hi"])
    else:
        norm = mcolors.Normalize(c["lo"], c["hi"])
    xs, ys, xcats, ycats = p["xs"], p["ys"], p["xcats"], p["ycats"]
    panels = p["panels"]
    fig = _new_figure(p["figsize"])
    axs = [fig.add_subplot(1, len(panels), k + 1) for k in range(len(panels))]
    mesh = None
    for ax, panel in zip(axs, panels, strict=True):
        Z, bad = panel["Z"], panel["bad"]
        void = np.asarray(panel.get("void", np.zeros(Z.shape, bool)), dtype=bool)
        ax.grid(False)
        mesh = ax.pcolormesh(xs, ys, Z, cmap=cmap, norm=norm, shading="nearest")
        labels: list[str] = []
        handles: list[Artist | tuple[Artist, ...]] = []
        # the hatch of a cell in the colour that contrasts with the cell's own (white on the
        # darkest reds, where a dark hatch vanished; black elsewhere)
        faces = cmap(norm(np.ma.masked_invalid(Z)))
        light = _luminance(faces) >= _HATCH_SWITCH
        if bad.any():
            if Z.shape[0] >= 2 and Z.shape[1] >= 2:
                # pad with the cell edges so the hatching covers the border cells fully
                ex, ey = _padded(xs), _padded(ys)
                Zm = np.ma.masked_invalid(np.pad(Z, 1, mode="edge"))
                floor = float(np.nanmin(Z)) - 1.0
                # the region once per hatch colour, clipped to the cells of that colour
                for tone, colour in ((True, _HATCH_ON_LIGHT), (False, _HATCH_ON_DARK)):
                    cells = light == tone
                    if not cells.any():
                        continue
                    cs = ax.contourf(
                        ex, ey, Zm, levels=[floor, 0.0], colors="none", hatches=["///"]
                    )
                    cs.set_hatchcolor(colour)
                    cs.set_clip_path(PathPatch(_cells_path(xs, ys, cells), transform=ax.transData))
                if np.nanmax(Z) > 0:
                    ax.contour(ex, ey, Zm, levels=[0.0], colors="k", linewidths=1.2)
                # the contour runs through cell centres and leaves out the quads touching a
                # masked cell: the infeasible cells beside one are hatched cell by cell
                near = np.pad(~np.isfinite(Z), 1)
                beside = np.zeros(Z.shape, bool)
                for dy in (0, 1, 2):
                    for dx in (0, 1, 2):
                        beside |= near[dy : dy + Z.shape[0], dx : dx + Z.shape[1]]
                _hatch_infeasible(ax, xs, ys, bad & beside, light)
            else:
                _hatch_infeasible(ax, xs, ys, bad, light)
            # the key: a swatch of the infeasible cells of each hatch colour drawn
            keys = []
            for tone in (True, False):
                cells = bad & (light == tone)
                if cells.any():
                    k = np.flatnonzero(cells.ravel())
                    mid = k[np.argsort(Z.ravel()[k], kind="stable")[k.size // 2]]
                    keys.append(
                        Patch(
                            facecolor=faces.reshape(-1, 4)[mid],
                            edgecolor="0.4",
                            lw=0.6,
                            hatch="///",
                            hatchcolor=_HATCH_ON_LIGHT if tone else _HATCH_ON_DARK,
                        )
                    )
            handles.append(tuple(keys))
            labels.append("infeasible (γ < 0)")
            handles.append(Line2D([], [], color="k", lw=1.2))
            labels.append("γ = 0")
        if void.any():  # every design of the cell excluded: nothing to show, not a failure
            grey: dict[str, Any] = {
                "facecolor": "white", "edgecolor": "0.55", "hatch": "..", "hatchcolor": "0.45"
            }  # fmt: skip
            _hatch_cells(ax, xs, ys, void, **grey)
            handles.append(Patch(**grey))
            labels.append("no admissible design")
        if (np.isnan(Z) & ~void).any():
            handles.append(Patch(facecolor="#c8c8c8"))
            labels.append("not computable")
        best = panel["best"]
        if best is not None:
            ax.plot(
                [best["x"]],
                [best["y"]],
                marker="*",
                markersize=12,
                color="gold",
                markeredgecolor="k",
                linestyle="none",
                label=best["label"],
            )
            handles.append(ax.lines[-1])
            labels.append(best["label"])
        if xcats:
            ax.set_xticks(range(len(xcats)), xcats)
        if ycats:
            ax.set_yticks(range(len(ycats)), ycats)
        if p["xscale"]:
            ax.set_xscale(p["xscale"])
        if p["yscale"]:
            ax.set_yscale(p["yscale"])
        ax.set_xlabel(p["xlabel"])
        ax.set_ylabel(p["ylabel"])
        ax.legend(
            handles=handles,
            labels=labels,
            handler_map={tuple: HandlerTuple(ndivide=None, pad=0.0)},
            loc="upper center",
            bbox_to_anchor=(0.5, -0.13),
            ncols=min(len(handles), 4),
            frameon=False,
        )
        ax.set_title(panel["title"])
    assert mesh is not None  # a heatmap has at least one panel
    cbar = fig.colorbar(mesh, ax=axs, shrink=0.95)
    cbar.set_label(p["cbar_label"])
    if isinstance(norm, mcolors.TwoSlopeNorm):  # nice ticks on both sides of 0
        loc = MaxNLocator(4)
        vmin, vmax = norm.vmin, norm.vmax
        assert vmin is not None and vmax is not None  # both given to TwoSlopeNorm
        ticks = np.concatenate([loc.tick_values(vmin, 0), loc.tick_values(0, vmax)])
        ticks = np.unique(ticks[(ticks >= vmin) & (ticks <= vmax)])
        cbar.set_ticks(ticks)  # type: ignore[arg-type]  # matplotlib stubs: takes array-likes
    if p["study"]:
        fig.suptitle(f"study: {p['study']}", fontweight="bold")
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


#: Hatch colours of the infeasible cells: on a light cell, on a dark one.
_HATCH_ON_LIGHT, _HATCH_ON_DARK = "black", "white"
#: The relative luminance below which white contrasts more than black (WCAG 2 contrast
#: ratios, (L1 + 0.05) / (L2 + 0.05), equal: sqrt(1.05 * 0.05) - 0.05).
_HATCH_SWITCH = float(np.sqrt(1.05 * 0.05) - 0.05)


def _luminance(rgba: np.ndarray) -> np.ndarray:
    """Relative luminance (WCAG 2, sRGB) of colours ``[..., 4]``."""
    c = np.asarray(rgba, dtype=np.float64)[..., :3]
    lin = np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)
    return lin @ np.array([0.2126, 0.7152, 0.0722])


def _cells_path(xs, ys, cells) -> MplPath:
    """One compound path of the ``cells`` (a boolean grid) of a heatmap: a rectangle per run
    of cells along a row (a few per row, not one per cell: the SVG stays small)."""
    ex, ey = _edges(xs), _edges(ys)
    step = np.diff(np.pad(np.asarray(cells, bool), ((0, 0), (1, 1))).astype(np.int8), axis=1)
    iy, start = np.nonzero(step == 1)
    _, stop = np.nonzero(step == -1)  # (row-major: the k-th stop ends the k-th start's run)
    x0, x1, y0, y1 = ex[start], ex[stop], ey[iy], ey[iy + 1]
    verts = np.stack(
        [np.stack(v, axis=-1) for v in ((x0, y0), (x1, y0), (x1, y1), (x0, y1), (x0, y0))],
        axis=1,
    ).reshape(-1, 2)
    codes = np.tile(
        [MplPath.MOVETO, MplPath.LINETO, MplPath.LINETO, MplPath.LINETO, MplPath.CLOSEPOLY],
        len(iy),
    )
    return MplPath(verts, codes)


def _hatch_infeasible(ax, xs, ys, cells, light) -> None:
    """Hatch the infeasible ``cells`` one rectangle each, black on the ``light`` cells,
    white on the others."""
    for tone, colour in ((True, _HATCH_ON_LIGHT), (False, _HATCH_ON_DARK)):
        _hatch_cells(ax, xs, ys, cells & (light == tone), hatchcolor=colour)


def _hatch_cells(ax, xs, ys, cells, **style: Any) -> None:
    """Hatch the ``cells`` (a boolean grid) of a heatmap one rectangle each (``style``:
    the rectangles' colours and hatch; default the infeasible region's, without outline)."""
    style = {"facecolor": "none", "edgecolor": "none", "hatch": "///", **style}
    ex, ey = _edges(xs), _edges(ys)
    for iy, ix in zip(*np.nonzero(cells), strict=True):
        ax.add_patch(
            Rectangle((ex[ix], ey[iy]), ex[ix + 1] - ex[ix], ey[iy + 1] - ey[iy], lw=0.8, **style)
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
    # ticks in proportion to the axis's drawn length: five on the longest, so that a short
    # axis does not crowd its labels into one another ("−3.0−1.5 0.0 1.5 3.0")
    share = (hi - lo) / (hi - lo).max()
    for axis, f in zip((ax.xaxis, ax.yaxis, ax.zaxis), share, strict=True):
        axis.set_major_locator(MaxNLocator(max(2, int(np.floor(5 * f)))))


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


# --------------------------------------------------------------------------------------
# the four spaces (paper Fig. 5)
# --------------------------------------------------------------------------------------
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
    return draw(spaces_data(design, label=label, title=title, study=study))


def _draw_spaces(p: dict[str, Any]) -> _NotedFigure:
    design: Mapping[str, Any] = p["design"]
    label, title, study = p["label"], p["title"], p["study"]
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
def limits_plot(
    data: Mapping[str, Any], *, study: str | None = None, counts: dict[str, Any] | None = None
) -> Figure:
    """What limits the designs: (a) reasons of the infeasible designs, (b) the binding
    upper-tension limit of each cable (infeasible designs; all designs if none is), when the
    data records it (metric ``limits``; else panel (a) alone, unlabelled).
    ``counts``: :func:`limit_counts` of ``data`` when already computed."""
    return draw(limits_data(data, study=study, counts=counts))


#: Tick labels of counts: 100,000 rather than 100000 (a formatter per axis: matplotlib
#: binds a formatter to its axis).
_THOUSANDS = "{x:,.0f}"


#: Width of the axis around one or two bar categories, in bar positions: a bar's thickness
#: in a wider slot, not a block that fills the panel (matplotlib scales the axis to the bars).
_CATEGORY_SLOT = {1: 2.2, 2: 1.4}


def _category_limits(n: int) -> tuple[float, float] | None:
    """Axis limits for ``n`` bar categories at 0 .. n-1 (None beyond two: matplotlib's)."""
    if n not in _CATEGORY_SLOT:
        return None
    half = _CATEGORY_SLOT[n] / 2
    return -half, n - 1 + half


def _draw_limits(p: dict[str, Any]) -> _NotedFigure:
    cnt, study = p["counts"], p["study"]
    archs = cnt["architectures"]
    limits = cnt["limits"]
    # (b) only when the run recorded the binding limits (metric 'limits'): no panel that
    # would only say so
    fig = _new_figure((11.0, 4.2) if limits else (6.4, 4.2))
    axa = fig.add_subplot(1, 2 if limits else 1, 1)
    axb = fig.add_subplot(1, 2, 2) if limits else None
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
        if lim := _category_limits(len(pos)):
            axa.set_ylim(*lim)
        axa.invert_yaxis()
    else:
        axa.text(
            0.5, 0.5, "every design is feasible", ha="center", va="center", transform=axa.transAxes
        )
        axa.set_yticks([])
    axa.set_xlabel("number of designs [-]")
    # counts: whole-number ticks (a count of 1 ticked at 0.2, 0.4, … read "0 0 0 1 1 1")
    axa.xaxis.set_major_locator(MaxNLocator(integer=True))
    axa.xaxis.set_major_formatter(StrMethodFormatter(_THOUSANDS))
    axa.set_ylabel("reason [-]")
    what = cnt.get("not_ok_text", "infeasible")
    axa.set_title(
        f"{'(a) ' if axb is not None else ''}why {cnt['not_ok']:,} of {cnt['rows']:,} rows"
        f" are {what}"
    )
    if axb is not None:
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
        if lim := _category_limits(len(pos)):
            axb.set_xlim(*lim)
        axb.yaxis.set_major_locator(MaxNLocator(integer=True))
        axb.yaxis.set_major_formatter(StrMethodFormatter(_THOUSANDS))
        axb.set_xlabel("limit setting the upper tension bound t̄ [-]")
        axb.set_ylabel("number of cables [designs × cables]")
        which = "infeasible designs" if what == "infeasible" else "designs " + what
        scope = which if cnt["limits_scope"] == "infeasible" else "all designs"
        axb.set_title(f"(b) binding upper-tension limit, {scope}")
    for ax in (axa, *([axb] if axb is not None else [])):
        if len(archs) > 1 and ax.get_legend_handles_labels()[0]:
            ax.legend()
    if study:
        fig.suptitle(f"study: {study} — what limits the designs", fontweight="bold")
    return fig


_DRAWERS: dict[str, Callable[[dict[str, Any]], _NotedFigure]] = {
    "line": _draw_line,
    "heatmap": _draw_heatmap,
    "spaces": _draw_spaces,
    "limits": _draw_limits,
}


# --------------------------------------------------------------------------------------
# output
# --------------------------------------------------------------------------------------
#: The resolution of the PNG a report embeds (and of the layout both files are drawn from).
_PNG_DPI = 150


def save_figure(fig: Figure, base: str | Path) -> tuple[Path, Path]:
    """Write ``BASE.png`` (150 dpi) and ``BASE.svg``; returns both paths.

    The layout (constrained, at the PNG's 150 dpi) is computed once and both files are drawn
    from it: ``savefig`` would otherwise run the layout engine in a layout-only draw and again
    in the real one, for each file (four full passes over the text instead of two)."""
    base = Path(base)
    base.parent.mkdir(parents=True, exist_ok=True)
    png, svg = base.with_suffix(".png"), base.with_suffix(".svg")
    engine = fig.get_layout_engine()
    dpi = fig.get_dpi()
    rc = dict(STYLE)
    rc["figure.autolayout"] = rc["figure.constrained_layout.use"] = False  # None: no engine
    with matplotlib.rc_context(rc):
        try:
            if engine is not None and fig.axes:
                fig.set_dpi(_PNG_DPI)
                engine.execute(fig)  # what savefig's layout draw would do, once
            fig.set_layout_engine(None)  # positions stay; no layout-only draws
            fig.savefig(png, dpi=_PNG_DPI, metadata={"Software": None})
            fig.savefig(svg, metadata={"Date": None})
        finally:
            fig.set_dpi(dpi)
            fig.set_layout_engine(engine)
    return png, svg
