"""Figures of an optimisation run, from its stored tables only (no model evaluation).

Every function takes rows (lists of dicts, as read from ``optima.parquet``, ``pareto.parquet``,
``history.parquet``, ``sensitivity.parquet``) and returns a matplotlib figure in the house
style (:data:`vacts_design.report.figures.STYLE`, :data:`~vacts_design.report.figures.ARCH_STYLE`),
whose ``vacts_notes`` are the caption's sentences (what each curve is the best of, what is
marked).

Constrained-space studies (a ``sweep`` of ``environment.bounds``): ``width`` is the distance
between the y walls, ``h`` the ceiling's height above the payload (``inf``: a corridor).
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from typing import Any

import matplotlib
import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, Patch, Rectangle
from matplotlib.ticker import MaxNLocator

from ..report.figures import ARCH_STYLE, STYLE, axis_label, metric_label
from ..report.figures import _new_figure as new_figure

__all__ = [
    "convergence_plot",
    "crossover",
    "formation_views",
    "front_plot",
    "gamma_width_plot",
    "sensitivity_plot",
    "space_of",
    "winner_map",
]

_ARCHS = ("acts", "vacts")
_DRAW_ORDER = {"acts": 0, "vacts": 1}


def _styled(fn):
    def wrapper(*args, **kwargs):
        with matplotlib.rc_context(STYLE):
            return fn(*args, **kwargs)

    wrapper.__name__ = fn.__name__
    wrapper.__doc__ = fn.__doc__
    return wrapper


def _color(arch: str) -> str:
    return str(ARCH_STYLE.get(arch, {"color": "#444444"})["color"])


def _ls(arch: str) -> str:
    return str(ARCH_STYLE.get(arch, {"linestyle": "-"})["linestyle"])


def _metric_axis(metric: str) -> str:
    geo = {
        "width_x": "formation extent along x [m]",
        "width_y": "formation width (y extent) [m]",
        "height": "formation height [m]",
        "clearance_min": "smallest gap between spheres [m]",
        "environment_margin": "margin to the nearest wall [m]",
    }
    return geo.get(metric, metric_label(metric))


def space_of(row: Mapping[str, Any]) -> tuple[float, float]:
    """(width, h) of a problem's space: the distance between its y walls and the height of
    its ceiling above the payload (``inf`` when unbounded)."""
    lo, hi = row.get("bound:y_lower", -math.inf), row.get("bound:y_upper", math.inf)
    z = row.get("bound:z_upper", math.inf)
    pz = row.get("payload_z", 0.0)
    return float(hi - lo), float(z - pz)


def _others(row: Mapping[str, Any], keys: Sequence[str]) -> tuple:
    return tuple(row.get(k) for k in keys)


def _other_text(keys: Sequence[str], values: tuple) -> str:
    parts = []
    for k, v in zip(keys, values, strict=True):
        label = axis_label(k)
        name, unit = label.rsplit(" [", 1)
        unit = unit[:-1]
        scale = 1e3 if unit == "mm" else 1.0
        parts.append(
            f"{name} {float(v) * scale:g} {unit}" if isinstance(v, float) else f"{name} {v}"
        )
    return ", ".join(parts)


# --------------------------------------------------------------------------------------
# every run
# --------------------------------------------------------------------------------------
@_styled
def convergence_plot(
    history: Sequence[Mapping[str, Any]], objective: str, *, max_lines: int = 12
) -> Figure:
    """Best admissible objective value against evaluations (top) and the feasible fraction of
    the population (bottom), one line per problem; with more problems, per architecture the
    median and the range over the problems."""
    by: dict[str, list[Mapping[str, Any]]] = {}
    for h in history:
        by.setdefault(str(h["problem"]), []).append(h)
    label_of = {pid: f"{rows[0]['architecture'].upper()} {pid}" for pid, rows in by.items()}
    hv_of = {pid: _floats(rows, "hypervolume") for pid, rows in by.items()}
    hv_of = {pid: v for pid, v in hv_of.items() if np.isfinite(v).any()}
    few = len(by) <= max_lines
    if few and hv_of:  # fronts: the hypervolume too
        fig = new_figure((7.0, 6.4))
        ax, ax_hv, ax2 = fig.subplots(3, 1, sharex=True, height_ratios=(2.2, 1.0, 1.0))
    else:
        fig = new_figure((7.0, 5.2))
        ax, ax2 = fig.subplots(2, 1, sharex=True, height_ratios=(2.2, 1.0))
        ax_hv = None
    if few:
        for pid, rows in by.items():
            arch = str(rows[0]["architecture"])
            ev = np.array([r["evaluations"] for r in rows], float)
            best = np.array([np.nan if r["best"] is None else r["best"] for r in rows], float)
            frac = np.array(
                [
                    np.nan if r["feasible_fraction"] is None else r["feasible_fraction"]
                    for r in rows
                ],
                float,
            )
            ax.plot(ev, best, color=_color(arch), ls=_ls(arch), label=label_of[pid], lw=1.3)
            ax2.plot(ev, frac, color=_color(arch), ls=_ls(arch), lw=1.0)
            hv = hv_of.get(pid)
            if ax_hv is not None and hv is not None:
                last = hv[np.isfinite(hv)][-1]
                ax_hv.plot(ev, hv / last if last > 0 else hv, color=_color(arch), ls=_ls(arch))
        fig.vacts_notes.append("one line per optimisation")
        if ax_hv is not None:
            ax_hv.set_ylabel("hypervolume\n/ final")
            fig.vacts_notes.append(
                "middle: the hypervolume of each front over its final value (reference point: the "
                "first feasible front's worst values plus 10 % of its span, fixed for the run); "
                "the best first objective of a front can stall while the front still grows"
            )
    else:
        for arch in _ARCHS:
            mine = [rows for rows in by.values() if rows[0]["architecture"] == arch]
            if not mine:
                continue
            # progress as a fraction of each problem's own evaluations
            grid = np.linspace(0, 1, 60)
            curves = []
            for rows in mine:
                ev = np.array([r["evaluations"] for r in rows], float)
                best = np.array([np.nan if r["best"] is None else r["best"] for r in rows], float)
                curves.append(
                    np.interp(grid, ev / ev.max(), np.where(np.isnan(best), -np.inf, best))
                )
            C = np.array(curves)
            C = np.where(np.isfinite(C), C, np.nan)
            med = np.nanmedian(C, axis=0)
            ax.plot(grid, med, color=_color(arch), ls=_ls(arch), label=f"{arch.upper()} median")
            ax.fill_between(
                grid, np.nanmin(C, axis=0), np.nanmax(C, axis=0), color=_color(arch), alpha=0.15
            )
        ax2.set_visible(False)
        ax.set_xlabel("fraction of each optimisation's evaluations")
        fig.vacts_notes.append(
            f"{len(by)} optimisations: the median over them per architecture, shaded from the "
            "lowest to the highest"
        )
    ax.set_ylabel(f"best admissible {_metric_axis(objective)}")
    ax.set_title("Convergence")
    ax.legend(loc="lower right", fontsize=7, ncol=2)
    ax2.set_xlabel("design evaluations")
    ax2.set_ylabel("feasible fraction")
    ax2.set_ylim(-0.05, 1.05)
    return fig


def _floats(rows: Sequence[Mapping[str, Any]], key: str) -> np.ndarray:
    return np.array([np.nan if r.get(key) is None else r[key] for r in rows], float)


@_styled
def front_plot(
    pareto: Sequence[Mapping[str, Any]],
    objectives: Sequence[tuple[str, str]],
    *,
    overlay: Sequence[Mapping[str, Any]] = (),
    title: str = "Pareto front",
) -> Figure:
    """The admissible non-dominated designs of each architecture in the plane of the first
    two objectives, knees starred; ``overlay``: optima of a width sweep drawn over it."""
    (m1, s1), (m2, s2) = objectives[0], objectives[1]
    fig = new_figure((6.4, 4.6))
    ax = fig.subplots()
    # one line per architecture, front and combination of choices (one optimisation each)
    groups: dict[tuple[str, str, str], list[Mapping[str, Any]]] = {}
    for r in pareto:
        key = (str(r["architecture"]), str(r.get("front") or ""), str(r.get("choices") or "{}"))
        groups.setdefault(key, []).append(r)
    markers = ["o", "s", "^", "D"]
    fronts = sorted({k[1] for k in groups})
    combos = sorted({k[2] for k in groups})
    for (arch, front, choices), rows in sorted(
        groups.items(), key=lambda kv: (_DRAW_ORDER.get(kv[0][0], 9), kv[0][1], kv[0][2])
    ):
        x = np.array([r[f"objective:{m2}"] for r in rows], float)
        y = np.array([r[f"objective:{m1}"] for r in rows], float)
        o = np.argsort(x)
        mk = markers[(fronts.index(front) + combos.index(choices)) % len(markers)]
        lab = arch.upper() + (f" ({front})" if front else "")
        if sum(1 for k in groups if k[:2] == (arch, front)) > 1:
            lab += " " + _choices_text(choices)
        ax.plot(x[o], y[o], color=_color(arch), ls=_ls(arch), marker=mk, ms=3.5, lw=1.0, label=lab)
        knee = [r for r in rows if r.get("knee")]
        for k in knee:
            ax.plot(
                k[f"objective:{m2}"],
                k[f"objective:{m1}"],
                marker="*",
                ms=13,
                color=_color(arch),
                mec="k",
                mew=0.6,
                ls="none",
            )
    if overlay:
        for arch in _ARCHS:
            pts = [r for r in overlay if r["architecture"] == arch and r.get("admissible")]
            if pts:
                ax.plot(
                    [r["width_y_m"] for r in pts],
                    [r["capacity_margin_N"] for r in pts],
                    ls="none",
                    marker="x",
                    color=_color(arch),
                    ms=5,
                    label=f"{arch.upper()}: corridor optima",
                )
        fig.vacts_notes.append(
            "crosses: the optimum of each corridor of the sweep (its formation's width and γ*); "
            "a corridor's walls stand at ±w/2 about the payload, so an off-centre formation "
            "of the front may not fit the corridor of its width: the crosses can lie below it; "
            "a cross above the front is a design the front's budget did not find (a front is "
            "an estimate from its evaluations, a corridor optimum a single-objective search)"
        )
    ax.axhline(0.0, color="0.3", lw=0.8)
    ax.set_xlabel(_metric_axis(m2) + (" (minimised)" if s2 == "min" else " (maximised)"))
    ax.set_ylabel(_metric_axis(m1) + (" (maximised)" if s1 == "max" else " (minimised)"))
    ax.set_title(title)
    ax.legend(fontsize=7)
    fig.vacts_notes.append(
        "stars: the knee of each front (farthest from the chord of its extremes)"
    )
    return fig


def _choices_text(choices: str) -> str:
    """``{"quadrotors[*].winches[0].exit": "drum"}`` (JSON) → ``exit=drum``."""
    try:
        doc = json.loads(choices)
    except ValueError:
        return choices
    return ", ".join(f"{str(k).rsplit('.', 1)[-1]}={v}" for k, v in doc.items()) or "-"


@_styled
def sensitivity_plot(rows: Sequence[Mapping[str, Any]]) -> Figure:
    """The first objective against each variable, the others at the optimum, per
    architecture; hollow markers: designs that break a constraint."""
    variables = list(dict.fromkeys(str(r["variable"]) for r in rows))
    n = len(variables)
    cols = min(3, n)
    nrows = math.ceil(n / cols)
    fig = new_figure((3.0 * cols + 0.6, 2.5 * nrows + 0.5))
    axes = np.atleast_1d(fig.subplots(nrows, cols, squeeze=False)).ravel()
    objective = str(rows[0]["objective"]) if rows else "capacity_margin"
    for ax, var in zip(axes, variables, strict=False):
        for arch in _ARCHS:
            mine = [r for r in rows if r["variable"] == var and r["architecture"] == arch]
            if not mine:
                continue
            x = np.array([r["value"] for r in mine], float)
            y = np.array([r["objective_value"] for r in mine], float)
            ok = np.array([bool(r["admissible"]) for r in mine])
            ax.plot(x, y, color=_color(arch), ls=_ls(arch), lw=1.0, label=arch.upper())
            ax.plot(x[ok], y[ok], "o", color=_color(arch), ms=2.5)
            ax.plot(x[~ok], y[~ok], "o", mfc="none", color=_color(arch), ms=3)
            ax.axvline(mine[0]["optimum"], color=_color(arch), lw=0.7, ls=":")
        ax.set_xlabel(axis_label(var))
        ax.set_ylabel(_metric_axis(objective))
    for ax in axes[n:]:
        ax.set_visible(False)
    if n:
        axes[0].legend(fontsize=7)
    fig.suptitle("One-at-a-time sensitivity around the optimum")
    fig.vacts_notes.append(
        "each panel varies one variable over its bounds, the others at the optimum (dotted; "
        "the knee of a front); filled markers: admissible designs, hollow: a constraint broken"
    )
    return fig


# --------------------------------------------------------------------------------------
# constrained spaces
# --------------------------------------------------------------------------------------
def crossover(widths: np.ndarray, diff: np.ndarray) -> list[float]:
    """Widths where ``diff`` (γ*_VACTS − γ*_ACTS) changes sign (linear interpolation)."""
    out = []
    for k in range(len(widths) - 1):
        a, b = diff[k], diff[k + 1]
        if np.isfinite(a) and np.isfinite(b) and a * b < 0:
            out.append(float(widths[k] + (widths[k + 1] - widths[k]) * a / (a - b)))
    return out


def _best_rows(rows: Sequence[Mapping[str, Any]]) -> list[Mapping[str, Any]]:
    return [r for r in rows if r.get("chosen") and r.get("kind") == "point"]


@_styled
def gamma_width_plot(
    rows: Sequence[Mapping[str, Any]], others: Sequence[str], *, ceiling: float = math.inf
) -> Figure:
    """γ* of each architecture against the corridor width (the spaces with the ceiling
    ``ceiling``: inf = no ceiling), one panel per value of the other sweep axes; the
    crossover width annotated."""
    best = [r for r in _best_rows(rows) if space_of(r)[1] == ceiling]
    keys = sorted({_others(r, others) for r in best}, key=str)
    fig = new_figure((5.6 * max(1, min(len(keys), 2)), 4.2 * math.ceil(max(len(keys), 1) / 2)))
    axes = np.atleast_1d(
        fig.subplots(math.ceil(max(len(keys), 1) / 2), min(max(len(keys), 1), 2), squeeze=False)
    ).ravel()
    own_note = False
    for ax, key in zip(axes, keys, strict=False):
        mine = [r for r in best if _others(r, others) == key]
        curves = {}
        for arch in _ARCHS:
            pts = sorted((space_of(r)[0], r) for r in mine if r["architecture"] == arch)
            if not pts:
                continue
            w = np.array([p[0] for p in pts])
            g = np.array(
                [p[1]["capacity_margin_N"] if p[1]["admissible"] else np.nan for p in pts], float
            )
            curves[arch] = (w, g)
            ax.plot(
                w, g, color=_color(arch), ls=_ls(arch), marker="o", ms=3, label=f"{arch.upper()} γ*"
            )
            # where another space's design is better: the space's own optimum, hollow
            taken = [
                (p[0], p[1]["own_objective:capacity_margin"])
                for p in pts
                if p[1].get("found_by") not in (None, p[1].get("problem"))
                and p[1].get("own_objective:capacity_margin") is not None
                and p[1]["admissible"]
            ]
            if taken:
                ax.plot(
                    [t[0] for t in taken], [t[1] for t in taken], ls="none", marker="o", ms=5,
                    mfc="none", color=_color(arch),
                    label=f"{arch.upper()}: own optimum",
                )  # fmt: skip
                own_note = True
            none = w[np.isnan(g)]
            if none.size:
                ax.plot(none, np.zeros_like(none), ls="none", marker="x", color=_color(arch), ms=6)
        if set(curves) == set(_ARCHS):
            (w1, g1), (w2, g2) = curves["acts"], curves["vacts"]
            if np.array_equal(w1, w2):
                for xc in crossover(w1, g2 - g1):
                    ax.axvline(xc, color="k", lw=0.8, ls="-.")
                    ax.annotate(f"crossover {xc:.2f} m", (xc, ax.get_ylim()[1]), xytext=(3, -12),
                                textcoords="offset points", fontsize=8)  # fmt: skip
                    fig.vacts_notes.append(
                        f"crossover at a width of {xc:.2f} m ({_other_text(others, key)})"
                    )
        ax.axhline(0.0, color="0.3", lw=0.8)
        ax.set_xlabel("corridor width (distance between the walls) [m]")
        ax.set_ylabel("best admissible capacity margin γ* [N]")
        sub = _other_text(others, key)
        ax.set_title(
            ("corridor" if ceiling == math.inf else f"ceiling {ceiling:g} m")
            + (f", {sub}" if sub else "")
        )
        ax.legend(fontsize=7)
    fig.vacts_notes.append(
        "γ* is the best over the optimisation variables of each space (and over the choices); "
        "crosses on the axis: no admissible design in that space"
    )
    if own_note:
        fig.vacts_notes.append(
            "hollow circles: the γ* a space's own optimisation reached, where the design "
            "another optimisation of the study found is admissible there and better (the "
            "line: the better one)"
        )
    return fig


@_styled
def winner_map(rows: Sequence[Mapping[str, Any]], others: Sequence[str]) -> Figure:
    """Over (width, h): which architecture keeps the larger γ* (colour: by how much), where
    only one fits, where neither fits; one panel per value of the other sweep axes."""
    best = _best_rows(rows)
    keys = sorted({_others(r, others) for r in best}, key=str)
    n = max(len(keys), 1)
    fig = new_figure((5.4 * min(n, 2), 4.3 * math.ceil(n / 2)))
    axes = np.atleast_1d(fig.subplots(math.ceil(n / 2), min(n, 2), squeeze=False)).ravel()
    colors = {
        "acts": _color("acts"),
        "vacts": _color("vacts"),
        "neither": "#bdbdbd",
        "none_holds": "#6d6d6d",
    }
    for ax, key in zip(axes, keys, strict=False):
        mine = [r for r in best if _others(r, others) == key]
        widths = sorted({space_of(r)[0] for r in mine})
        hs = sorted({space_of(r)[1] for r in mine})
        shown = [h if np.isfinite(h) else None for h in hs]
        for i, w in enumerate(widths):
            for j, h in enumerate(hs):
                g = {}
                for r in mine:
                    if space_of(r) == (w, h) and r["admissible"]:
                        g[r["architecture"]] = float(r["capacity_margin_N"])
                if not g:
                    c, txt = colors["neither"], "×"
                elif max(g.values()) < 0:
                    c, txt = colors["none_holds"], "<0"
                else:
                    win = max(g, key=lambda a: g[a])
                    c = colors[win]
                    lose = min(g.values()) if len(g) == 2 else None
                    txt = f"{g[win]:.1f}" if lose is None else f"+{g[win] - lose:.1f}"
                ax.add_patch(Rectangle((i - 0.5, j - 0.5), 1, 1, color=c, alpha=0.85, lw=0))
                ax.text(
                    i,
                    j,
                    txt,
                    ha="center",
                    va="center",
                    fontsize=6.5,
                    color="white" if c != colors["neither"] else "k",
                )
        ax.set_xlim(-0.5, len(widths) - 0.5)
        ax.set_ylim(-0.5, len(hs) - 0.5)
        ax.set_xticks(range(len(widths)), [f"{w:.2g}" for w in widths], fontsize=7)
        ax.set_yticks(
            range(len(hs)), ["none" if s is None else f"{s:.2g}" for s in shown], fontsize=7
        )
        ax.set_xlabel("corridor width [m]")
        ax.set_ylabel("ceiling above the payload h [m]")
        ax.grid(False)
        sub = _other_text(others, key)
        ax.set_title("larger γ*" + (f" ({sub})" if sub else ""))
    handles = [
        Patch(color=colors["acts"], label="ACTS keeps the larger γ*"),
        Patch(color=colors["vacts"], label="VACTS keeps the larger γ*"),
        Patch(color=colors["none_holds"], label="what fits does not hold the payload (γ* < 0)"),
        Patch(color=colors["neither"], label="neither fits (×)"),
    ]
    fig.legend(handles=handles, loc="outside lower center", ncol=2, fontsize=7)
    fig.vacts_notes.append(
        "each cell: the architecture with the larger γ* in that space; its text, by how much (N), "
        "or γ* alone when only one fits; the row 'none' is the corridor without a ceiling"
    )
    return fig


#: The formations figure: its width (inches) is the report's display width (about 900 px at
#: 96 px/in), so its text shows at its nominal size; one row of this height per space.
_FORMATION_WIDTH = 9.0
_FORMATION_ROW = 2.75
#: Margin (m) around the farthest sphere or wall in the formation panels.
_FORMATION_MARGIN = 0.2


def _formation_rows(
    designs: Sequence[Mapping[str, Any]], titles: Sequence[str]
) -> list[tuple[str, dict[str, Mapping[str, Any]]]]:
    """Consecutive designs of one title (one space) form a row, one design per
    architecture."""
    rows: list[tuple[str, dict[str, Mapping[str, Any]]]] = []
    for d, title in zip(designs, titles, strict=True):
        arch = str(d["architecture"])
        if not rows or rows[-1][0] != title or arch in rows[-1][1]:
            rows.append((title, {}))
        rows[-1][1][arch] = d
    return rows


def _geometry(d: Mapping[str, Any]) -> dict[str, Any]:
    return json.loads(d["formation"]) if isinstance(d["formation"], str) else d["formation"]


def _formation_span(designs: Sequence[Mapping[str, Any]]) -> float:
    """Half the side of every panel (m): the farthest sphere from its payload, or a wall or
    ceiling when it is not much farther (one scale for every panel)."""
    reach = 0.5
    for d in designs:
        geo = _geometry(d)
        p = np.array(geo["payload_position"], float)
        cs = np.array(geo["multirotor_centres"], float)
        rs = np.array(geo["multirotor_radii"], float)
        reach = max(reach, float(np.max(np.abs(cs - p) + rs[:, None])))
    span = reach
    for d in designs:
        pz = float(_geometry(d)["payload_position"][2])
        py = float(_geometry(d)["payload_position"][1])
        for key, at in (("bound:y_lower", py), ("bound:y_upper", py), ("bound:z_upper", pz)):
            v = d.get(key)
            if v is not None and np.isfinite(v) and abs(float(v) - at) <= reach + 1.0:
                span = max(span, abs(float(v) - at))
    return span + _FORMATION_MARGIN


def _formation_panel(ax, d: Mapping[str, Any], view: str, span: float) -> None:
    """One design seen from above (``view`` "xy") or along the corridor ("yz")."""
    geo = _geometry(d)
    arch = str(d["architecture"])
    a, b = (0, 1) if view == "xy" else (1, 2)
    p = np.array(geo["payload_position"], float)
    for e in np.array(geo["cable_ends"], float):
        ax.plot([p[a], e[a]], [p[b], e[b]], color="0.25", lw=1.0)
    for c, r in zip(geo["multirotor_centres"], geo["multirotor_radii"], strict=True):
        ax.add_patch(Circle((c[a], c[b]), r, color=_color(arch), alpha=0.3, lw=0.8))
    ax.plot(p[a], p[b], "ks", ms=4)
    walls = [d.get("bound:y_lower", -np.inf), d.get("bound:y_upper", np.inf)]
    walls = [float(w) for w in walls if w is not None and np.isfinite(w)]
    if view == "xy":
        ax.set_xlim(p[0] - span, p[0] + span)
        ax.set_ylim(p[1] - span, p[1] + span)
        for yw in walls:
            ax.axhline(yw, color="k", lw=2.2)
    else:
        ax.set_xlim(p[1] - span, p[1] + span)
        ax.set_ylim(p[2] - _FORMATION_MARGIN, p[2] + 2 * span - _FORMATION_MARGIN)
        for yw in walls:
            ax.axvline(yw, color="k", lw=2.2)
        top = d.get("bound:z_upper", np.inf)
        if top is not None and np.isfinite(top):
            ax.axhline(float(top), color="k", lw=2.2)
    ax.set_aspect("equal")
    ax.xaxis.set_major_locator(MaxNLocator(4, steps=[1, 2, 5, 10]))
    ax.yaxis.set_major_locator(MaxNLocator(4, steps=[1, 2, 5, 10]))
    ax.set_xlabel(f"{view[0]} [m]")
    ax.set_ylabel(f"{view[1]} [m]", labelpad=1)
    ax.set_title(f"{arch.upper()}, " + ("top (x–y)" if view == "xy" else "side (y–z)"))
    ax.grid(alpha=0.2)


@_styled
def formation_views(designs: Sequence[Mapping[str, Any]], titles: Sequence[str]) -> Figure:
    """Top (x–y) and side (y–z) views of optimal designs: walls, ceiling, cables, multirotor
    spheres; one row per space (its designs share a title), the ACTS's two views left of
    the VACTS's, every panel at the same scale."""
    rows = _formation_rows(designs, titles)
    fig = new_figure((_FORMATION_WIDTH, _FORMATION_ROW * max(len(rows), 1) + 0.45))
    subs = np.atleast_1d(fig.subfigures(max(len(rows), 1), 1, squeeze=False)).ravel()
    span = _formation_span(designs)
    for k, (sub, (title, by_arch)) in enumerate(zip(subs, rows, strict=False)):
        axes = sub.subplots(1, 2 * len(_ARCHS))
        gammas = []
        for j, arch in enumerate(_ARCHS):
            d = by_arch.get(arch)
            top, side = axes[2 * j], axes[2 * j + 1]
            if d is None:
                for ax in (top, side):
                    ax.set_axis_off()
                top.text(
                    1.0,
                    0.5,
                    f"no admissible {arch.upper()} design",
                    ha="center",
                    va="center",
                    transform=top.transAxes,
                )
                gammas.append(f"no admissible {arch.upper()}")
                continue
            _formation_panel(top, d, "xy", span)
            _formation_panel(side, d, "yz", span)
            gammas.append(f"{arch.upper()} γ* = {float(d['capacity_margin_N']):.2f} N")
        sub.suptitle(f"({chr(ord('a') + k)}) {title}: " + ", ".join(gammas), fontsize=10)
    handles = [
        Line2D([], [], color="k", lw=2.2, label="walls / ceiling"),
        Line2D([], [], color="0.25", lw=1.0, label="cables"),
        Line2D([], [], color="k", marker="s", ms=4, ls="none", label="payload"),
        Patch(color=_color("acts"), alpha=0.3, label="ACTS multirotor spheres"),
        Patch(color=_color("vacts"), alpha=0.3, label="VACTS multirotor spheres"),
    ]
    fig.legend(handles=handles, loc="outside lower center", ncol=5, fontsize=8)
    fig.vacts_notes.append(
        "one row per space (the distance between the walls and the ceiling's height above "
        "the payload), with the best admissible capacity margin γ* of each architecture; "
        "in each row the ACTS's views, then the VACTS's: seen from above (x–y) and along the "
        "corridor (y–z); every panel at the same scale"
    )
    return fig
