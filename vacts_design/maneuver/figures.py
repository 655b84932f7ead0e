"""Figures of a maneuver run, drawn from the stored time series only (house style of
:mod:`vacts_design.report.figures`: ``STYLE``, PNG + SVG through ``save_figure``).

Each function returns a figure and the caption sentences that name what it shows and every
reduction over hidden axes (which run, which percentiles over how many runs).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import matplotlib
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Patch

from ..report.figures import STYLE

__all__ = ["FIGURES", "draw"]

_COLORS = ("#d62728", "#1f77b4", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b")
_AXES = ("x", "y", "z")
#: Smallest half-span of a position axis (m): round-off must not look like motion.
MIN_HALF_SPAN = 0.02


def _figure(figsize: tuple[float, float]) -> Figure:
    fig = Figure(figsize=figsize, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _intervals(t: np.ndarray, flag: np.ndarray) -> list[tuple[float, float]]:
    """Time intervals where ``flag`` (per tick, the tick's period) is true."""
    out = []
    dt = float(t[1] - t[0]) if t.size > 1 else 0.0
    idx = np.flatnonzero(np.diff(np.concatenate([[0], flag.astype(np.int8), [0]])))
    for a, b in zip(idx[::2], idx[1::2], strict=True):
        out.append((float(t[a]), float(t[b - 1]) + dt))
    return out


def _band(ax, t, values, color, label=None) -> None:
    """5-95 % band of ``values`` (N, T) over runs."""
    lo, hi = np.nanpercentile(values, [5, 95], axis=0)
    ax.fill_between(t, lo, hi, color=color, alpha=0.18, linewidth=0, label=label)


#: Curves equal to this fraction of their size are drawn once, under one legend entry.
COINCIDE_RTOL = 1e-9


def _coincident(curves: list[np.ndarray]) -> list[int]:
    """For each curve, the index of the first curve it coincides with (itself if none):
    the cables or propellers of a symmetric system trace the same line, and a legend entry
    per curve would name lines hidden under the last one drawn."""
    lead = list(range(len(curves)))
    for i in range(len(curves)):
        for j in range(i):
            if lead[j] != j:
                continue
            a, b = np.asarray(curves[i], float), np.asarray(curves[j], float)
            scale = max(1.0, float(np.nanmax(np.abs(b), initial=0.0)))
            if a.shape == b.shape and np.array_equal(np.isnan(a), np.isnan(b)):
                if float(np.nanmax(np.abs(a - b), initial=0.0)) <= COINCIDE_RTOL * scale:
                    lead[i] = j
                    break
    return lead


def _groups(lead: list[int]) -> dict[int, list[int]]:
    """The curves of each group, by its first curve (the values of :func:`_coincident`)."""
    out: dict[int, list[int]] = {}
    for k, first in enumerate(lead):
        out.setdefault(first, []).append(k)
    return out


def _names(prefix: str, group: list[int]) -> str:
    return " = ".join(f"{prefix}_{k + 1}" for k in group)


def _labels(prefix: str, lead: list[int]) -> list[str | None]:
    """Legend labels: ``t_1 = t_2 = t_3`` on the first curve of a group, none on the rest."""
    groups = _groups(lead)
    return [_names(prefix, groups[i]) if i in groups else None for i in range(len(lead))]


def _coincide_note(prefix: str, lead: list[int], what: str) -> list[str]:
    return [
        f"{_names(prefix, g)}: the {what} coincide (drawn once)"
        for g in _groups(lead).values()
        if len(g) > 1
    ]


def _runs_note(ts: dict[str, Any]) -> str:
    n = len(ts["runs"])
    if n == 1:
        return "One run."
    return (
        f"Lines: run {int(ts['runs'][0])}; shaded: 5-95 % over the {n} Monte Carlo runs at "
        "each instant."
    )


def payload_tracking(ts: dict[str, Any], ctx: dict[str, Any]) -> tuple[Figure, list[str]]:
    """Fig. 11: payload position per axis, desired and actual."""
    t = ts["time"]
    fig = _figure((7.0, 5.2))
    axs = fig.subplots(3, 1, sharex=True)
    pos, des = ts["payload_position"], ts["payload_position_desired"]
    for k, ax in enumerate(axs):
        if pos.shape[0] > 1:
            _band(ax, t, pos[:, :, k], _COLORS[1])
        ax.plot(t, des[:, k], "k--", lw=1.2, label="desired")
        ax.plot(t, pos[0, :, k], color=_COLORS[1], label="simulated")
        ax.set_ylabel(f"{_AXES[k]}_p [m]")
        e = (pos[0, :, k] - des[:, k]) * 100
        ax.set_title(
            f"error: mean {e.mean():+.2f} cm, std {e.std():.2f} cm", loc="right", fontsize=7.5
        )
        lo = min(float(np.nanmin(pos[:, :, k])), float(des[:, k].min()))
        hi = max(float(np.nanmax(pos[:, :, k])), float(des[:, k].max()))
        mid, half = 0.5 * (lo + hi), max(0.5 * (hi - lo) * 1.1, MIN_HALF_SPAN)
        ax.set_ylim(mid - half, mid + half)
    axs[0].legend(loc="lower left", ncol=2)
    axs[-1].set_xlabel("time [s]")
    fig.suptitle(f"Payload tracking (paper Fig. 11) — {ctx['name']}")
    notes = [
        "Desired (dashed) and simulated payload position per world axis (each axis spans "
        f"at least {2 * MIN_HALF_SPAN * 100:g} cm).",
        "Errors are actual − desired over the whole maneuver (every controller tick).",
        _runs_note(ts),
    ]
    return fig, notes


def payload_orientation(ts: dict[str, Any], ctx: dict[str, Any]) -> tuple[Figure, list[str]] | None:
    """A rigid payload: roll, pitch, yaw desired and actual (None for a point mass)."""
    if "payload_orientation" not in ts or "payload_orientation_desired" not in ts:
        return None
    t = ts["time"]
    fig = _figure((7.0, 5.2))
    axs = fig.subplots(3, 1, sharex=True)
    rpy, des = ts["payload_orientation"], ts["payload_orientation_desired"]
    for k, (ax, name) in enumerate(zip(axs, ("roll", "pitch", "yaw"), strict=True)):
        if rpy.shape[0] > 1:
            _band(ax, t, rpy[:, :, k], _COLORS[2])
        ax.plot(t, des[:, k], "k--", lw=1.2, label="desired")
        ax.plot(t, rpy[0, :, k], color=_COLORS[2], label="simulated")
        ax.set_ylabel(f"{name} [deg]")
        e = rpy[0, :, k] - des[:, k]
        ax.set_title(f"error: mean {e.mean():+.3f}°, std {e.std():.3f}°", loc="right", fontsize=7.5)
        lo = min(float(np.nanmin(rpy[:, :, k])), float(des[:, k].min()))
        hi = max(float(np.nanmax(rpy[:, :, k])), float(des[:, k].max()))
        mid, half = 0.5 * (lo + hi), max(0.5 * (hi - lo) * 1.1, 1.0)
        ax.set_ylim(mid - half, mid + half)
    axs[0].legend(loc="lower left", ncol=2)
    axs[-1].set_xlabel("time [s]")
    fig.suptitle(f"Payload orientation — {ctx['name']}")
    notes = [
        "Desired (dashed) and simulated orientation of the rigid payload as roll, pitch, yaw "
        "(R_p = Rz(yaw) Ry(pitch) Rx(roll); each axis spans at least 2°).",
        "The controller's orientation error is on SO(3) (log(R_d R_pᵀ)); the statistics give "
        "its angle.",
        _runs_note(ts),
    ]
    return fig, notes


def cable_lengths(ts: dict[str, Any], ctx: dict[str, Any]) -> tuple[Figure, list[str]]:
    """Fig. 12: cable lengths, desired and actual, with the saturation intervals shaded;
    below, the winch speeds against their limit."""
    t = ts["time"]
    fig = _figure((7.0, 5.6))
    ax, axv = fig.subplots(2, 1, sharex=True, height_ratios=[3, 2])
    L, Ld = ts["cable_distance"], ts["cable_length_desired"]
    sat = ts["winch_saturated"][0]
    m = L.shape[-1]
    handles = []
    lead = _coincident([np.concatenate([L[0, :, i], Ld[:, i], ts["winch_speed"][0, :, i]])
                        for i in range(m)])  # fmt: skip
    labels = _labels("l", lead)
    for i in range(m):
        c = _COLORS[lead[i] % len(_COLORS)]
        for a, b in _intervals(t, sat[:, i]):
            ax.axvspan(a, b, color=c, alpha=0.15, linewidth=0)
            axv.axvspan(a, b, color=c, alpha=0.15, linewidth=0)
        if lead[i] != i:
            continue  # the same lines as an earlier cable's
        ax.plot(t, Ld[:, i], "--", color=c, lw=1.1)
        ax.plot(t, L[0, :, i], color=c, label=labels[i])
        axv.plot(t, ts["winch_speed"][0, :, i], color=c, lw=1.2)
        axv.plot(t, ts["winch_speed_limit"][0, :, i], ":", color=c, lw=1.0)
        axv.plot(t, -ts["winch_speed_limit"][0, :, i], ":", color=c, lw=1.0)
    for i in range(m):
        if sat[:, i].any():
            c = _COLORS[lead[i] % len(_COLORS)]
            handles.append(Patch(color=c, alpha=0.3, label=f"cable {i + 1} saturated"))
    ax.set_ylabel("cable length [m]")
    axv.set_ylabel("cable rate l̇ [m/s]")
    axv.set_xlabel("time [s]")
    ax.legend(
        handles=[*ax.get_legend_handles_labels()[0], *handles], loc="upper left", ncol=2, fontsize=7
    )
    fig.suptitle(f"Cable-length tracking (paper Fig. 12) — {ctx['name']}")
    frac = sat.mean(axis=0) * 100
    notes = [
        "Top: desired (dashed) and simulated cable lengths (distance payload → exit point, "
        "as motion capture measures it); shaded: controller ticks where eq. 31's command "
        f"exceeded winch_limit × the servo's available speed ({ctx['winch_limit']:.0%}), "
        "per cable.",
        "Bottom: winch speed l̇ (solid) and ± the clip limit of eq. 31 (dotted).",
        "Time saturated: "
        + ", ".join(f"cable {i + 1} {f:.1f} %" for i, f in enumerate(frac))
        + f" (run {int(ts['runs'][0])}).",
        *_coincide_note("l", lead, "cable lengths and winch speeds"),
    ]
    return fig, notes


def tensions(ts: dict[str, Any], ctx: dict[str, Any]) -> tuple[Figure, list[str]]:
    """Cable tensions with the wrench analysis' tension interval at each instant."""
    t = ts["time"]
    fig = _figure((7.0, 3.6))
    ax = fig.subplots()
    T = ts["tension"]
    m = T.shape[-1]
    has_bounds = "tension_max" in ts
    lead = _coincident([np.concatenate([T[:, :, i].ravel(),
                                        ts["tension_max"][0, :, i] if has_bounds else []])
                        for i in range(m)])  # fmt: skip
    labels = _labels("t", lead)
    for i in range(m):
        for a, b in _intervals(t, ts["slack"][0, :, i]):
            ax.axvspan(a, b, color="k", alpha=0.12, linewidth=0)
        if lead[i] != i:
            continue  # the same lines as an earlier cable's
        c = _COLORS[i % len(_COLORS)]
        if T.shape[0] > 1:
            _band(ax, t, T[:, :, i], c)
        ax.plot(t, T[0, :, i], color=c, label=labels[i])
        if has_bounds:
            ax.plot(t, ts["tension_max"][0, :, i], "--", color=c, lw=0.9)
    ax.axhline(0.0, color="k", lw=0.6)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("tension [N]")
    ax.legend(loc="best", ncol=len(_groups(lead)))
    fig.suptitle(f"Cable tensions — {ctx['name']}")
    notes = [
        "Solid: simulated tension; dashed: the upper end of the cable's tension interval "
        "(wrench analysis, quasi-static, at the instantaneous configuration).",
        "Grey: a cable was slack." if ts["slack"][0].any() else "No cable went slack.",
        *_coincide_note("t", lead, "tensions and their bounds"),
        _runs_note(ts),
    ]
    return fig, notes


def propellers(ts: dict[str, Any], ctx: dict[str, Any]) -> tuple[Figure, list[str]]:
    """Propeller thrusts (commanded and applied) against their limits."""
    t = ts["time"]
    P, C = ts["propeller_thrust"][0], ts["propeller_command"][0]
    n, n_p = P.shape[1], P.shape[2]
    fig = _figure((7.0, 1.9 * n + 0.6))
    axs = np.atleast_1d(fig.subplots(n, 1, sharex=True))
    merged = []
    for j, ax in enumerate(axs):
        lead = _coincident([np.concatenate([P[:, j, k], C[:, j, k]]) for k in range(n_p)])
        labels = _labels("f", lead)
        merged += [f"multirotor {j + 1}: {x}" for x in _coincide_note("f", lead, "thrusts")]
        for k in range(n_p):
            if lead[k] != k:
                continue  # the same lines as an earlier propeller's
            c = _COLORS[k % len(_COLORS)]
            ax.plot(t, C[:, j, k], ":", color=c, lw=0.9)
            ax.plot(t, P[:, j, k], color=c, lw=1.1, label=labels[k])
        ax.legend(loc="upper right", ncol=n_p, fontsize=7)  # (each panel: its own groups)
        ax.axhline(ctx["thrust_min"][j], color="k", lw=0.8, ls="--")
        ax.axhline(ctx["thrust_max"][j], color="k", lw=0.8, ls="--")
        ax.set_ylabel(f"multirotor {j + 1}\n[N]")
    axs[-1].set_xlabel("time [s]")
    fig.suptitle(f"Propeller thrusts — {ctx['name']}")
    frac = ts["propeller_saturated"][0].mean(axis=0) * 100
    notes = [
        "Solid: applied propeller thrusts (clipped); dotted: the allocation's command "
        "(eq. 29); dashed: thrust_min and thrust_max.",
        "Values at each controller tick (the first attitude tick of the period).",
        "Time with a clipped propeller: "
        + ", ".join(f"multirotor {j + 1} {f:.1f} %" for j, f in enumerate(frac))
        + f" (run {int(ts['runs'][0])}).",
        *merged,
    ]
    return fig, notes


def view3d(ts: dict[str, Any], ctx: dict[str, Any]) -> tuple[Figure, list[str]]:
    """A 3-D view: payload and multirotor paths, the cables at a few instants."""
    fig = _figure((6.2, 5.4))
    ax = fig.add_subplot(projection="3d")
    p = ts["payload_position"][0]
    X = ts["multirotor_position"][0]
    n = X.shape[1]
    ax.plot(p[:, 0], p[:, 1], p[:, 2], color="k", lw=1.5, label="payload")
    for j in range(n):
        ax.plot(
            X[:, j, 0],
            X[:, j, 1],
            X[:, j, 2],
            color=_COLORS[j % len(_COLORS)],
            lw=1.0,
            label=f"multirotor {j + 1}",
        )
    T = ts["time"].size
    picks = sorted({0, int(np.argmax(ts["cable_distance"][0].mean(axis=1))), T - 1})
    for k in picks:
        for j in range(n):
            ax.plot(
                [p[k, 0], X[k, j, 0]],
                [p[k, 1], X[k, j, 1]],
                [p[k, 2], X[k, j, 2]],
                color="0.4",
                lw=0.8,
                alpha=0.8,
            )
        ax.scatter(X[k, :, 0], X[k, :, 1], X[k, :, 2], color="0.3", s=10)
    ax.scatter(p[:1, 0], p[:1, 1], p[:1, 2], color="k", s=18)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    lo = np.minimum(p.min(axis=0), X.reshape(-1, 3).min(axis=0))
    hi = np.maximum(p.max(axis=0), X.reshape(-1, 3).max(axis=0))
    ax.set_box_aspect(tuple(np.maximum(hi - lo, 0.05)))
    ax.legend(loc="upper left", fontsize=7)
    times = ", ".join(f"{ts['time'][k]:g} s" for k in picks)
    fig.suptitle(f"The maneuver in 3-D — {ctx['name']}")
    notes = [
        f"Paths of the payload and of the multirotor centroids; grey: cables at {times}.",
        f"Run {int(ts['runs'][0])}; world frame, z up; equal scale on every axis.",
    ]
    return fig, notes


def capacity_margin(ts: dict[str, Any], ctx: dict[str, Any]) -> tuple[Figure, list[str]]:
    """γ along the trajectory: quasi-static and dynamic task wrench, negatives marked."""
    t = ts["time"]
    fig = _figure((7.0, 3.4))
    ax = fig.subplots()
    g, gd = ts["capacity_margin"], ts["capacity_margin_dynamic"]
    if g.shape[0] > 1:
        _band(ax, t, gd, _COLORS[0])
    ax.plot(t, g[0], color=_COLORS[1], label="quasi-static task wrench")
    ax.plot(t, gd[0], color=_COLORS[0], lw=1.1, label="dynamic (+ payload inertia, f_e)")
    neg = ~(gd[0] >= 0)
    if neg.any():
        ax.scatter(t[neg], gd[0][neg], color="#7f0000", s=6, zorder=5, label="γ < 0")
    ax.axhline(0.0, color="k", lw=0.7)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("capacity margin γ [N]")
    ax.legend(loc="best", fontsize=7)
    fig.suptitle(f"Wrench margin along the trajectory — {ctx['name']}")
    n_neg = int(neg.sum())
    notes = [
        "γ of the instantaneous configuration (cable directions of the simulated state), "
        "for the config's task wrench set and for that set shifted by the payload's "
        "inertial force and the run's external force (eq. 14).",
        f"γ < 0 at {n_neg} of {t.size} instants." if n_neg else "γ ≥ 0 at every instant.",
        _runs_note(ts) if g.shape[0] > 1 else "One run.",
    ]
    return fig, notes


def monte_carlo(ts: dict[str, Any], ctx: dict[str, Any]) -> tuple[Figure, list[str]] | None:
    """Percentile bands over the runs: payload error, tensions, dynamic γ."""
    N = len(ts["runs"])
    if N < 2:
        return None
    t = ts["time"]
    fig = _figure((7.0, 6.0))
    axs = fig.subplots(3, 1, sharex=True)
    e = np.linalg.norm(ts["payload_position"] - ts["payload_position_desired"][None], axis=-1)
    series = [
        (axs[0], [e * 100], ["|e_p|"], "payload error [cm]"),
        (
            axs[1],
            [ts["tension"][..., i] for i in range(ts["tension"].shape[-1])],
            [f"t_{i + 1}" for i in range(ts["tension"].shape[-1])],
            "tension [N]",
        ),
        (axs[2], [ts["capacity_margin_dynamic"]], ["γ dynamic"], "γ [N]"),
    ]
    for ax, values, labels, ylabel in series:
        for k, (v, lab) in enumerate(zip(values, labels, strict=True)):
            c = _COLORS[k % len(_COLORS)]
            q = np.nanpercentile(v, [5, 25, 50, 75, 95], axis=0)
            ax.fill_between(t, q[0], q[4], color=c, alpha=0.15, linewidth=0)
            ax.fill_between(t, q[1], q[3], color=c, alpha=0.3, linewidth=0)
            ax.plot(t, q[2], color=c, lw=1.1, label=f"{lab} (median)")
        ax.set_ylabel(ylabel)
        ax.legend(loc="upper right", fontsize=7, ncol=3)
    axs[2].axhline(0.0, color="k", lw=0.7)
    axs[-1].set_xlabel("time [s]")
    fig.suptitle(f"Monte Carlo, {N} runs — {ctx['name']}")
    notes = [
        f"At each instant, over the {N} runs: median (line), 25-75 % (dark) and 5-95 % "
        "(light) bands of the payload position error norm, each cable's tension and the "
        "dynamic capacity margin.",
        ctx.get("draws", ""),
    ]
    return fig, [x for x in notes if x]


Drawer = Callable[[dict[str, Any], dict[str, Any]], "tuple[Figure, list[str]] | None"]

#: name → (title, drawing function), in the report's order.
FIGURES: dict[str, tuple[str, Drawer]] = {
    "payload_tracking": ("Payload tracking (Fig. 11)", payload_tracking),
    "payload_orientation": ("Payload orientation (rigid body)", payload_orientation),
    "cable_lengths": ("Cable-length tracking and winch saturation (Fig. 12)", cable_lengths),
    "capacity_margin": ("Capacity margin along the trajectory", capacity_margin),
    "tensions": ("Cable tensions and their bounds", tensions),
    "propeller_thrusts": ("Propeller thrusts against their limits", propellers),
    "view3d": ("The maneuver in 3-D", view3d),
    "monte_carlo": ("Monte Carlo bands", monte_carlo),
}


def draw(name: str, ts: dict[str, Any], ctx: dict[str, Any]) -> tuple[Figure, list[str]] | None:
    """Draw figure ``name`` in the house style (None when it does not apply)."""
    with matplotlib.rc_context(STYLE):
        return FIGURES[name][1](ts, ctx)


def fig11_12(ts: dict[str, Any], ctx: dict[str, Any]) -> Figure:
    """Figs. 11 and 12 side by side at README size (run 0): payload error per axis (cm),
    cable lengths with the saturation intervals shaded, winch speeds against the clip."""
    t = ts["time"]
    fig = _figure((9.0, 2.9))
    a, b, c = fig.subplots(1, 3)
    e = (ts["payload_position"][0] - ts["payload_position_desired"]) * 100
    # (axes whose error is the same line, x = y = 0 while the payload hovers: drawn once)
    for k, group in _groups(_coincident([e[:, k] for k in range(3)])).items():
        mean = round(float(e[:, k].mean()), 2) or 0.0
        axes = " = ".join(_AXES[j] for j in group)
        a.plot(t, e[:, k], color=_COLORS[k], label=f"{axes}: mean {mean:+.2f} cm")
    a.axhline(0.0, color="k", lw=0.6)
    a.set_xlabel("time [s]")
    a.set_ylabel("actual − desired [cm]")
    a.set_title("Fig. 11: payload error", fontsize=9)
    a.legend(fontsize=7, loc="best")
    sat = ts["winch_saturated"][0]
    L, Ld, V = ts["cable_distance"][0], ts["cable_length_desired"], ts["winch_speed"][0]
    lead = _coincident([np.concatenate([L[:, i], Ld[:, i], V[:, i]]) for i in range(L.shape[-1])])
    for i, (name, speed) in enumerate(zip(_labels("l", lead), _labels("l̇", lead), strict=True)):
        col = _COLORS[lead[i] % len(_COLORS)]
        for x0, x1 in _intervals(t, sat[:, i]):
            b.axvspan(x0, x1, color=col, alpha=0.15, linewidth=0)
            c.axvspan(x0, x1, color=col, alpha=0.15, linewidth=0)
        if lead[i] != i:
            continue  # the same lines as an earlier cable's
        b.plot(t, Ld[:, i], "--", color=col, lw=1.0)
        b.plot(t, L[:, i], color=col, lw=1.2, label=name)
        c.plot(t, V[:, i] * 1000, color=col, lw=1.2, label=speed)
        c.plot(t, ts["winch_speed_limit"][0, :, i] * 1000, ":", color=col, lw=1.0)
        c.plot(t, -ts["winch_speed_limit"][0, :, i] * 1000, ":", color=col, lw=1.0)
    b.set_xlabel("time [s]")
    b.set_ylabel("cable length [m]")
    b.set_title("Fig. 12: cable lengths (dashed: desired)", fontsize=9)
    b.legend(fontsize=7, loc="upper right")
    c.set_xlabel("time [s]")
    c.set_ylabel("winch speed [mm/s]")
    c.set_title("winch speed and the 70 % clip (dotted)", fontsize=9)
    c.legend(fontsize=7, loc="lower left")
    fig.suptitle(f"{ctx['name']}: simulated Figs. 11-12 (shaded: a winch saturated)", fontsize=10)
    return fig


def _main(argv: list[str] | None = None) -> int:  # pragma: no cover - a documentation helper
    """``python -m vacts_design.maneuver.figures RUN_DIR OUT.png``: the README figure."""
    import sys

    from .output import read_timeseries

    args = sys.argv[1:] if argv is None else argv
    run, out = args
    ts = read_timeseries(f"{run}/timeseries.parquet")
    with matplotlib.rc_context(STYLE):
        fig = fig11_12(ts, {"name": run.rstrip("/").split("/")[-1]})
        fig.savefig(out, dpi=90, metadata={"Software": None})
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(_main())
