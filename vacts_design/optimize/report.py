"""``report.html`` of an optimisation run, from its stored tables only (``vacts report`` of an
optimisation run directory rebuilds it).

The page extends the house template (``report/templates/optimize.html.j2``): the study and
its variables, *what the model says* (constrained-space studies: where each architecture
keeps the larger γ*, the corridor crossover, and the assumptions that decide it), the best
designs, the figures (:mod:`vacts_design.optimize.figures`), provenance and files.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow.parquet as pq

from ..base.errors import RunError
from ..base.version import __version__
from ..report.drawing import drawing_jobs
from ..report.figures import axis_label, save_figure
from ..report.page import Markup, count, fmt, fmt_table, render, write_page
from ..report.table import read_json, read_yaml
from . import figures as F
from .nesting import applies, check_nesting

__all__ = ["CORRIDOR_CEILING", "build_optimization_report", "read_rows", "verdict"]

#: A ceiling at least this high above the payload is a corridor (no formation reaches it).
CORRIDOR_CEILING = 50.0
_ARCHS = ("acts", "vacts")


@dataclass
class _Fig:
    name: str
    title: str
    caption: str
    png: bytes | None = None
    error: str | None = None
    files: list[str] = field(default_factory=list)


def read_rows(path: Path) -> list[dict[str, Any]]:
    """A Parquet table of the run as a list of rows (none when the file is absent)."""
    if not path.is_file():
        return []
    try:
        return pq.read_table(path).to_pylist()
    except Exception as exc:
        raise RunError(f"{path}: cannot read: {' '.join(str(exc).split())}") from exc


def _count(v: Any) -> str:
    """An integer count with thousands separators (anything else as :func:`fmt` gives it)."""
    return count(v) if isinstance(v, int) and not isinstance(v, bool) else fmt(v)


def _h(r: Mapping[str, Any]) -> float:
    h = F.space_of(r)[1]
    return math.inf if h >= CORRIDOR_CEILING else h


def _space_rows(rows: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Chosen point rows with ``bound:z_upper`` mapped to inf for corridors."""
    out = []
    for r in rows:
        if not (r.get("chosen") and r.get("kind") == "point"):
            continue
        d = dict(r)
        if F.space_of(d)[1] >= CORRIDOR_CEILING:
            d["bound:z_upper"] = math.inf
        out.append(d)
    return out


def _others(study: Mapping[str, Any]) -> list[str]:
    """Sweep axes that are not walls (their values split the constrained-space figures)."""
    return [k for k in (study.get("sweep") or {}) if not str(k).startswith("environment.bounds")]


def _is_constrained(study: Mapping[str, Any]) -> bool:
    return any(str(k).startswith("environment.bounds") for k in (study.get("sweep") or {}))


def _outcome(g: Mapping[str, float]) -> str:
    """Who keeps the larger γ* in one space: 'acts', 'vacts', 'neither holds' (γ* < 0 for
    every architecture that fits) or 'neither fits'."""
    if not g:
        return "neither fits"
    if max(g.values()) < 0:
        return "neither holds"
    return max(sorted(g), key=lambda a: g[a])


def _spaces(rows: Sequence[Mapping[str, Any]], others: Sequence[str]):
    """{others values: {(width, h): {architecture: γ* of an admissible design}}}."""
    out: dict[tuple, dict[tuple[float, float], dict[str, float]]] = {}
    for r in _space_rows(rows):
        key = tuple(r.get(k) for k in others)
        s = (F.space_of(r)[0], _h(r))
        cell = out.setdefault(key, {}).setdefault(s, {})
        if r["admissible"]:
            cell[r["architecture"]] = float(r["capacity_margin_N"])
    return out


def verdict(rows: Sequence[Mapping[str, Any]], others: Sequence[str]) -> list[str]:
    """What the model says about the constrained spaces: a headline on the paper's claim
    (Sec. IV-B (ii)), then per value of the other sweep axes where each architecture keeps
    the larger γ* (a space counts for an architecture when its γ* is the larger and ≥ 0)."""
    by = _spaces(rows, others)
    out: list[str] = []
    corridor_wins: list[str] = []
    tunnel_wins: list[str] = []
    for key in sorted(by, key=str):
        spaces = by[key]
        sub = F._other_text(others, key) if others else ""
        who = {s: _outcome(g) for s, g in spaces.items()}
        count = {
            o: sum(1 for v in who.values() if v == o)
            for o in (*_ARCHS, "neither holds", "neither fits")
        }
        vw = sorted(s for s, v in who.items() if v == "vacts")
        corridor = sorted((s for s in spaces if math.isinf(s[1])), key=lambda s: s[0])
        tunnel_v = [s for s in vw if not math.isinf(s[1])]
        corridor_v = [s for s in vw if math.isinf(s[1])]
        text = (
            (f"With {sub}: " if sub else "")
            + f"of {len(spaces)} spaces the VACTS keeps the larger γ* (and holds the payload) in "
            f"{count['vacts']}, the ACTS in {count['acts']}; in {count['neither holds']} "
            f"neither holds it (γ* < 0) and in {count['neither fits']} neither fits."
        )
        if vw:

            def lead(s, spaces=spaces):
                g = spaces[s]
                return g["vacts"] - g.get("acts", -math.inf)

            pair = [s for s in vw if "acts" in spaces[s]]  # the lead where both fit first
            b = max(pair or vw, key=lead)
            g = spaces[b]
            text += (
                f" Its largest lead: γ* = {g['vacts']:.2f} N against "
                + (f"{g['acts']:.2f} N" if "acts" in g else "an ACTS that does not fit")
                + f" (width {b[0]:.2f} m, "
                + ("no ceiling" if math.isinf(b[1]) else f"ceiling {b[1]:.2f} m")
                + ")."
            )
        both = [(s[0], spaces[s]) for s in corridor if len(spaces[s]) == 2]
        if both:
            w = np.array([c[0] for c in both])
            d = np.array([c[1]["vacts"] - c[1]["acts"] for c in both])
            xs = F.crossover(w, d)
            if xs:
                text += (
                    " In the corridor the γ*(width) curves cross at "
                    + ", ".join(f"{x:.2f} m" for x in xs)
                    + f": the VACTS keeps the larger γ* in {len(corridor_v)} of its widths."
                )
            else:
                lead_arch = "VACTS" if d[0] > 0 else "ACTS"
                text += (
                    f" In the corridor the curves do not cross: the {lead_arch} keeps the larger "
                    f"γ* at every width from {w.min():.2f} to {w.max():.2f} m."
                )
        if corridor_v:
            corridor_wins.append(sub or "these assumptions")
        if tunnel_v:
            tunnel_wins.append(sub or "these assumptions")
        out.append(text)
    claim = (
        "The paper's claim (Sec. IV-B (ii)) — in a space of limited width the ACTS cannot reach "
        "its optimal inclination while the VACTS reshapes and behaves better — "
    )
    if corridor_wins:
        claim += "holds in corridors here with " + " and ".join(corridor_wins) + "."
    else:
        claim += (
            "does not hold in corridors under these assumptions: the ACTS narrows its formation "
            "(steeper or unevenly spread cables) and still keeps more margin than the VACTS, "
            "whose winches cost it thrust."
        )
    if tunnel_wins:
        claim += (
            " Under a low ceiling the VACTS does keep the larger γ*, with "
            + " and ".join(tunnel_wins)
            + ": there the ACTS's fixed 1 m cables must lie nearly flat."
        )
    elif any(not math.isinf(s[1]) for spaces in by.values() for s in spaces):
        claim += " Under a ceiling it does not either."
    return [claim, *out]


def _assumptions(system: Mapping[str, Any], study: Mapping[str, Any]) -> list[str]:
    """The assumptions that decide the comparison, with their values in this run."""
    env = system.get("environment") or {}
    q = (system.get("quadrotors") or [{}])[0]
    w = (q.get("winches") or [{}])[0]
    sweep = study.get("sweep") or {}

    def swept(leaf: str, text: str, scale: float = 1.0, unit: str = "") -> str:
        for k, v in sweep.items():
            if str(k).split(".")[-1] == leaf and isinstance(v, list):
                return "swept: " + ", ".join(f"{float(x) * scale:g}{unit}" for x in v)
        return text

    radius = q.get("radius")
    rtext = (
        f"{radius:g} m"
        if isinstance(radius, (int, float))
        else f"arm {q.get('arm_length', 0.17):g} m + a 0.08 m propeller = "
        f"{q.get('arm_length', 0.17) + 0.08:g} m"
    )
    return [
        "clearance between multirotor spheres: "
        + swept("clearance", f"{env.get('clearance', 0.1):g} m", unit=" m")
        + " — with the spheres it sets the narrowest formation, for both architectures",
        "multirotor sphere radius: "
        + swept("radius", rtext, unit=" m")
        + " — smaller multirotors let the formation close until the ACTS's 1 m cables are "
        "nearly vertical (studies/constrained_width_small.yaml: 0.12 m spheres 0.05 m apart)",
        f"cable lengths the VACTS winches hold: {w.get('length_range', [0.3, 1.5])} m — a "
        "shorter minimum keeps the VACTS's inclination under a lower ceiling",
        "drum radius: "
        + swept("drum_radius", f"{1e3 * float(w.get('drum_radius', 0.02)):g} mm", 1e3, " mm")
        + " — the drum's torque and exit cost the VACTS thrust; smaller drums cost less",
        f"heading policy: yaw {q.get('yaw', 'radial')} — the heading that maximises each "
        "multirotor's tension bound (yaw: optimal) gives the VACTS more margin, at some 50 "
        "times the cost of an evaluation",
        "the ACTS's cables: 1 m, fixed — longer fixed cables lean less in the same width",
    ]


def certainty(
    rows: Sequence[Mapping[str, Any]], study: Mapping[str, Any], others: Sequence[str]
) -> list[str]:
    """How sure the γ* of the spaces are: what the exchange of designs between the
    optimisations of a group changed (:mod:`vacts_design.optimize.exchange`, from the
    ``found_by`` and ``own_objective`` columns) and the check of nested spaces
    (:mod:`vacts_design.optimize.nesting`)."""
    points = [r for r in rows if r.get("chosen") and r.get("kind") == "point"]
    metric = next(
        (k[len("own_objective:") :] for r in points for k in r if k.startswith("own_objective:")),
        None,
    )
    out: list[str] = []
    if metric is not None:
        taken = [r for r in points if r.get("found_by") not in (None, r.get("problem"))]
        text = (
            f"Each optimum is the best admissible design among those its own optimisation and "
            f"the other optimisations of its architecture (and choice) ended with, evaluated in "
            f"its space. In {len(taken)} of the {len(points)} optimisations (one per space, "
            f"architecture and choice) another optimisation's design is better there than "
            f"its own optimum"
        )
        name, unit = ("γ", " N") if metric == "capacity_margin" else (metric, "")
        if taken:
            gain = [
                float(r[f"objective:{metric}"]) - float(r[f"own_objective:{metric}"]) for r in taken
            ]
            big = taken[int(np.argmax(gain))]
            if metric == "capacity_margin":
                text += (
                    f" (by more than 0.01 N in {sum(1 for g in gain if g > 0.01)}, more than "
                    f"0.1 N in {sum(1 for g in gain if g > 0.1)})"
                )
            w, h = F.space_of(big)
            where = f"width {w:.2f} m, " + (
                "no ceiling" if h >= CORRIDOR_CEILING else f"ceiling {h:.2f} m"
            )
            sub = F._other_text(others, tuple(big.get(k) for k in others)) if others else ""
            text += (
                f", by up to {max(gain):.3g}{unit} ({str(big['architecture']).upper()}, {where}"
                + (f", {sub}" if sub else "")
                + f": {name} = {float(big[f'objective:{metric}']):.4g}{unit} with the design of "
                f"{big['found_by']}, {float(big[f'own_objective:{metric}']):.4g}{unit} with its "
                "own). The optimiser alone misses those optima: an optimum here is the best "
                "design found, a lower bound of the space's best, and the γ* figure marks the "
                "spaces' own optima where another design is better"
            )
        out.append(text + ".")
    why = applies(study)
    if why is None:
        check = check_nesting(rows, others)
        text = (
            "Nested spaces: a design that fits a space fits every space that contains it "
            "(no wall closer) and keeps its γ, so γ* cannot fall as the space grows. "
        )
        if not check.shortfalls:
            text += (
                f"It does not here: in all {check.pairs} pairs of one architecture's nested "
                f"spaces ({check.spaces} optimisations have another's space inside theirs) the "
                "larger space keeps at least the γ* of the smaller."
            )
        else:
            s = check.shortfalls[0]
            text += (
                f"In {len(check.shortfalls)} of the {check.spaces} optimisations whose space "
                f"contains another's it does, by up to {s.gap:.3g} N ({s.problem}: "
                + ("no admissible design" if s.found is None else f"γ* = {s.found:.4g} N")
                + f", while the optimum of {s.source}, γ* = {s.bound:.4g} N, fits there too):"
                " those optima were missed."
            )
        out.append(text)
    else:
        out.append(f"Nested spaces are not compared: {why}.")
    return out


def _sentence(note: str) -> str:
    """A caption sentence: the first letter capitalised unless it is a symbol (γ*, not Γ*)."""
    first = note[:1]
    cap = first.upper() if first.isascii() else first
    return cap + note[1:].rstrip(".") + "."


def _figure(run: Path, name: str, heading: str, make, *args, **kw) -> _Fig:
    try:
        fig = make(*args, **kw)
    except Exception as exc:  # one figure must not lose the report
        return _Fig(name, heading, "", error=f"{type(exc).__name__}: {exc}")
    png, svg = save_figure(fig, run / "figures" / name)
    notes = " ".join(_sentence(n) for n in getattr(fig, "vacts_notes", []))
    files = [f"figures/{png.name}", f"figures/{svg.name}"]
    return _Fig(name, heading, notes, png.read_bytes(), files=files)


#: A figure to draw: (file name, heading, function making it, its args, its keywords).
_Job = tuple[str, str, Any, tuple, dict]


def _job(name: str, heading: str, make, *args, **kw) -> _Job:
    return (name, heading, make, args, kw)


def _draw_all(run: Path, todo: Sequence[_Job], jobs: int | None) -> list[_Fig]:
    """:func:`_figure` of every job, ``jobs`` processes at once (forked: the data is not
    pickled, each figure's files and bytes come back), in ``todo``'s order.  A figure's
    numbers do not depend on the process drawing it: the same files either way."""
    from ..study.pool import map_shared

    n = min(drawing_jobs(jobs), len(todo))

    def draw(i: int) -> tuple[int, _Fig]:
        name, heading, make, args, kw = todo[i]
        return i, _figure(run, name, heading, make, *args, **kw)

    done = dict(map_shared(draw, draw, range(len(todo)), max(1, n)))
    return [done[i] for i in range(len(todo))]


def _objectives(study: Mapping[str, Any]) -> list[tuple[str, str]]:
    opt = study.get("optimize") or {}
    return [(str(o["metric"]), str(o.get("sense", "max"))) for o in opt.get("objectives") or []]


def _figures(run, study, optima, pareto, history, sens, jobs: int | None = None) -> list[_Fig]:
    """The report's figures, drawn ``jobs`` at a time in forked processes (default: the
    CPUs this process may use, at most 4), in the order declared."""
    figdir = run / "figures"
    figdir.mkdir(exist_ok=True)
    for old in [*figdir.glob("*.png"), *figdir.glob("*.svg")]:
        old.unlink()
    out: list[_Job] = []
    objectives = _objectives(study)
    first = objectives[0][0] if objectives else "capacity_margin"
    others = _others(study)
    constrained = _is_constrained(study)
    if constrained:
        spaces = _space_rows(optima)
        if spaces:
            corridor = any(math.isinf(F.space_of(r)[1]) for r in spaces)
            ceiling = math.inf if corridor else max(F.space_of(r)[1] for r in spaces)
            out.append(
                _job(
                    "gamma-width",
                    "γ* against the corridor width",
                    F.gamma_width_plot,
                    spaces,
                    others,
                    ceiling=ceiling,
                )
            )
            if len({F.space_of(r)[1] for r in spaces}) > 1:
                out.append(
                    _job(
                        "winner-map",
                        "Which architecture keeps the larger γ*",
                        F.winner_map,
                        spaces,
                        others,
                    )
                )
            picks, titles = _three_spaces(spaces, others)
            if picks:
                out.append(
                    _job(
                        "formations",
                        "Optimal designs at three spaces",
                        F.formation_views,
                        picks,
                        titles,
                    )
                )
    # one figure per labelled front, else per grid point: its architectures (and choices)
    # overlaid
    fronts: dict[str, list[dict[str, Any]]] = {}
    for r in pareto:
        fronts.setdefault(str(r.get("front") or f"p{int(r.get('point') or 0):05d}"), []).append(r)
    n_points = len({int(r.get("point") or 0) for r in pareto if not r.get("front")})
    if pareto:
        cols = [k[len("objective:") :] for k in pareto[0] if k.startswith("objective:")]
        objs = [(c, dict(objectives).get(c, "max")) for c in cols]
        for ff in (study.get("optimize") or {}).get("fronts") or []:
            objs = [
                (str(o["metric"]), str(o.get("sense", "max"))) for o in ff.get("objectives") or []
            ] or objs
            break
        if len(objs) >= 2:
            for label, rows in fronts.items():
                overlay = []
                if constrained and objs[1][0] == "width_y":
                    key = tuple(rows[0].get(k) for k in others)
                    overlay = [
                        r for r in _space_rows(optima)
                        if math.isinf(F.space_of(r)[1]) and tuple(r.get(k) for k in others) == key
                    ]  # fmt: skip
                sub = (
                    F._other_text(others, tuple(rows[0].get(k) for k in others))
                    if others and rows[0].get(others[0]) is not None
                    else ""
                )
                if rows[0].get("front"):
                    title = f"Pareto front '{label}'"
                elif n_points > 1:
                    title = f"Pareto front, grid point {int(rows[0].get('point') or 0)}"
                else:
                    title = "Pareto front"
                title += f" ({sub})" if sub else ""
                out.append(
                    _job(
                        f"front-{label}",
                        title,
                        F.front_plot,
                        rows,
                        objs,
                        overlay=overlay,
                        title=title,
                    )
                )
    if history:
        out.append(_job("convergence", "Convergence", F.convergence_plot, history, first))
    if sens:
        out.append(_job("sensitivity", "Sensitivity around the optimum", F.sensitivity_plot, sens))
    return _draw_all(run, out, jobs)


def _three_spaces(spaces, others):
    """The optimal ACTS and VACTS designs at three spaces: the widest corridor, the
    narrowest corridor where both fit, and the lowest ceiling where one fits."""
    if not spaces:
        return [], []
    key = sorted({tuple(r.get(k) for k in others) for r in spaces}, key=str)[0]
    mine = [r for r in spaces if tuple(r.get(k) for k in others) == key]
    fits: dict[tuple[float, float], dict[str, Mapping]] = {}
    for r in mine:
        if r["admissible"]:
            fits.setdefault((F.space_of(r)[0], _h(r)), {})[r["architecture"]] = r
    if not fits:
        return [], []
    corridor = sorted(s for s in fits if math.isinf(s[1]))
    chosen = []
    if corridor:
        chosen.append(max(corridor))
        both = [s for s in corridor if len(fits[s]) == 2]
        if both and min(both) != chosen[0]:
            chosen.append(min(both))
    tunnels = [s for s in fits if not math.isinf(s[1])]

    def lead(s):  # how much more the VACTS keeps than the ACTS (-inf: one of them is missing)
        g = {a: float(fits[s][a]["capacity_margin_N"]) for a in fits[s]}
        return g["vacts"] - g["acts"] if len(g) == 2 else -math.inf

    wins = [
        s
        for s in tunnels
        if _outcome({a: float(r["capacity_margin_N"]) for a, r in fits[s].items()}) == "vacts"
    ]
    if wins:
        chosen.append(max(wins, key=lead))
    else:
        held = [
            s for s in tunnels if any(float(r["capacity_margin_N"]) >= 0 for r in fits[s].values())
        ]
        if held:
            chosen.append(min(held, key=lambda s: (s[1], s[0])))
    for s in sorted(fits, key=lambda s: (-len(fits[s]), s)):
        if len(chosen) >= 3:
            break
        if s not in chosen:
            chosen.append(s)
    picks, titles = [], []
    for s in chosen[:3]:
        for arch in _ARCHS:
            if arch in fits[s]:
                picks.append(fits[s][arch])
                titles.append(
                    f"width {s[0]:.2f} m, "
                    + ("no ceiling" if math.isinf(s[1]) else f"ceiling {s[1]:.2f} m")
                )
    return picks, titles


def _variable_rows(study: Mapping[str, Any]) -> list[list[str]]:
    opt = study.get("optimize") or {}
    rows = []
    for key, spec in (opt.get("variables") or {}).items():
        rows.append([key, "all", _range(spec), _unit(key, spec)])
    for arch, vs in (opt.get("variables_by_architecture") or {}).items():
        for key, spec in (vs or {}).items():
            rows.append([key, str(arch).upper(), _range(spec), _unit(key, spec)])
    return rows


def _range(spec: Mapping[str, Any]) -> str:
    if "choices" in spec:
        return "choices: " + ", ".join(map(str, spec["choices"]))
    lo, hi = spec["bounds"]
    return fmt([float(lo), float(hi)])  # the two bounds in one notation


def _unit(key: str, spec: Mapping[str, Any]) -> str:
    if "choices" in spec:
        return "-"
    return axis_label(key).rsplit("[", 1)[1].rstrip("]")


def _best_table(study, optima) -> tuple[str, list[str], list[list[str]]]:
    opt = study.get("optimize") or {}
    keys = list(opt.get("variables") or {}) + [
        k for vs in (opt.get("variables_by_architecture") or {}).values() for k in (vs or {})
    ]
    keys = list(dict.fromkeys(k for k in keys if "choices" not in _spec(opt, k)))
    chosen = [r for r in optima if r.get("chosen")]
    constrained = _is_constrained(study)
    others = _others(study)
    head = ["problem", "architecture"]
    if constrained:
        head += ["width [m]", "ceiling h [m]"] + [axis_label(k) for k in others]
    head += (
        ["γ* [N]", "admissible", "status"] + [axis_label(k) for k in keys] + ["width_y [m]", "note"]
    )
    rows = []
    limit = 60
    for r in chosen[:limit]:
        cells: list[Any] = [str(r["problem"]), str(r["architecture"]).upper()]
        if constrained:
            w, h = F.space_of(r)
            cells += [w, "none" if h >= CORRIDOR_CEILING else h]
            for k in others:
                v = r.get(k)
                scale = 1e3 if axis_label(k).endswith("[mm]") else 1.0
                cells.append(v * scale if isinstance(v, float) else v)
        cells += [r.get("capacity_margin_N"), bool(r.get("admissible")), str(r.get("status"))]
        cells += [r.get(k) for k in keys]
        cells += [r.get("width_y_m"), str(r.get("note") or r.get("reason") or "")]
        rows.append(cells)
    # one notation a column; γ* with all its digits (2.350, as the study report's γ)
    rows = fmt_table(rows, zeros={head.index("γ* [N]")})
    multi = len(opt.get("objectives") or []) > 1
    n_fronts = sum(1 for r in chosen if multi or r.get("kind") == "front")
    knee = (
        "its admissible non-dominated design farthest from the chord of the front's extremes; "
        "every design of the fronts is in pareto.parquet"
    )
    if multi:
        what = f"The knee of each front ({knee})"
    elif n_fronts:
        what = f"The best design ({n_fronts} of them the knee of a front: {knee})"
    else:
        what = "The best design"
    lead = (
        f"{what} of each of the {len(chosen)} optimisations (best over the choices"
        + (f"; the first {limit} shown, all in optima.parquet" if len(chosen) > limit else "")
        + "). A design is admissible when it meets every constraint; γ* is its capacity margin"
        + (" (at a knee: the γ of that trade-off, not the largest γ of the front)." if n_fronts
           else ".")
    )  # fmt: skip
    return lead, head, rows


def _spec(opt: Mapping[str, Any], key: str) -> Mapping[str, Any]:
    if key in (opt.get("variables") or {}):
        return opt["variables"][key]
    for vs in (opt.get("variables_by_architecture") or {}).values():
        if key in (vs or {}):
            return vs[key]
    return {}


def build_optimization_report(run_dir: str | Path, *, jobs: int | None = None) -> Path:
    """Draw the figures and write ``report.html`` of an optimisation run directory;
    ``jobs``: processes that draw figures at once (default: the CPUs this process may use,
    at most 4; 1: all in this process)."""
    run = Path(run_dir)
    if not (run / "optima.parquet").is_file():
        raise RunError(f"{run}: not an optimisation run directory (no optima.parquet)")
    study = read_yaml(run / "study.yaml")
    system = read_yaml(run / "system.yaml")
    prov = read_json(run / "provenance.json")
    optima = read_rows(run / "optima.parquet")
    pareto = read_rows(run / "pareto.parquet")
    history = read_rows(run / "history.parquet")
    sens = read_rows(run / "sensitivity.parquet")
    figs = _figures(run, study, optima, pareto, history, sens, jobs)
    opt = study.get("optimize") or {}
    objectives = _objectives(study)
    constraints = [c for c in (study.get("constraints") or [])] + list(opt.get("constraints") or [])
    if system.get("environment") is not None:
        constraints = [{"metric": "fits", "eq": True}, *constraints]
    ctext = "; ".join(
        dict.fromkeys(  # once each: an environment implies fits = true, a study may repeat it
            f"{c['metric']} {op} {str(c[k]).lower()}"
            for c in constraints
            for k, op in (("ge", "≥"), ("le", "≤"), ("eq", "="))
            if k in c
        )
    )
    study_rows = [
        ("system config", Markup(f"<code>{Markup.escape(str(study.get('system', '—')))}</code>")),
        ("architectures", ", ".join(str(a).upper() for a in study.get("compare") or [])),
        ("method", f"{prov.get('method', opt.get('method', 'auto'))} (seed {opt.get('seed', 0)})"),
        ("budget", f"{_count(opt.get('budget'))} design evaluations per optimisation"),
        (
            "optimisations",
            f"{prov.get('problems', len(optima))} (grid points × architectures × choices)",
        ),
        ("evaluations", _count(prov.get("evaluations"))),
    ]
    if study.get("sweep"):
        study_rows.append(
            ("spaces swept", "; ".join(f"{k}: {v}" for k, v in study["sweep"].items()))
        )
    if study.get("set"):
        study_rows.append(
            ("fixed overrides", "; ".join(f"{k} = {v}" for k, v in study["set"].items()))
        )
    lead, best_headers, best_rows = _best_table(study, optima)
    verdict_text = verdict(optima, _others(study)) if _is_constrained(study) else []
    sure = certainty(optima, study, _others(study)) if _is_constrained(study) else []
    files = [
        (name, what)
        for name, what in (
            ("optima.parquet", "the best design of every optimisation"),
            ("pareto.parquet", "the non-dominated designs of the fronts"),
            ("history.parquet", "convergence: per optimisation and generation"),
            ("sensitivity.parquet", "one-at-a-time sensitivity around the optimum"),
            ("study.yaml", "resolved study"),
            ("system.yaml", "resolved system config"),
            ("provenance.json", "provenance"),
        )
        if (run / name).is_file()
    ]
    files += [
        (p.name, "a complete system config of the best design (vacts point)")
        for p in sorted(run.glob("best-*.yaml"))
    ]
    if (run / "best").is_dir():
        files.append(("best/", "complete system configs of the best designs"))
    files += [(f, "figure (SVG)") for fig in figs for f in fig.files if f.endswith(".svg")]
    prov_rows = [
        (k, fmt(prov.get(k)))
        for k in (
            "start_time",
            "end_time",
            "wall_time_s",
            "optimizer_wall_s",
            "evaluations_per_second",
            "jobs",
            "resumed",
            "fingerprint",
        )
        if k in prov
    ]
    for k, v in (prov.get("versions") or {}).items():
        if v:
            prov_rows.append((f"version {k}", str(v)))
    listed = {k for k, v in (prov.get("versions") or {}).items() if v}
    for k, v in (prov.get("optimizer_versions") or {}).items():
        if v and k not in listed:  # scipy and numpy are in both
            prov_rows.append((f"version {k}", str(v)))
    git = prov.get("git") or {}
    if git:
        prov_rows.append(
            (
                "git revision",
                f"{git.get('revision')}" + (" (uncommitted changes)" if git.get("dirty") else ""),
            )
        )
    text = render(
        "optimize.html.j2",
        title=str(study.get("name") or run.name),
        kind="optimisation report",
        version=__version__,
        lead=str(study.get("description") or ""),
        sections=[
            ("study", "Study and optimisation"),
            *([("verdict", "What the model says")] if verdict_text else []),
            ("best", "Best designs"),
            ("figures", "Figures"),
            ("provenance", "Provenance"),
            ("files", "Files"),
        ],
        run_name=run.resolve().name,
        # the run's end time, never the build time: a rebuild gives the same bytes
        built=str(prov.get("end_time") or ""),
        study_rows=study_rows,
        variable_rows=_variable_rows(study),
        objectives_text=", ".join(f"{s} {m}" for m, s in objectives) or "—",
        constraints_text=ctext or "none",
        verdict=verdict_text,
        assumptions=_assumptions(system, study) if verdict_text else [],
        certainty=sure,
        best_lead=lead,
        best_headers=best_headers,
        best_rows=best_rows,
        figures=figs,
        provenance_rows=prov_rows,
        files=files,
    )
    return write_page(run / "report.html", text)
