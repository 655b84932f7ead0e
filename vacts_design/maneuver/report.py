"""``report.html`` of a maneuver run, from the stored files only (``vacts report RUN_DIR``
rebuilds it): ``timeseries.parquet``, ``statistics.json``, ``study.yaml``, ``system.yaml``,
``provenance.json``.  Figures go to ``figures/NAME.png`` and ``.svg`` (house style), the page
is ``templates/maneuver.html.j2`` (extends the house ``base.html.j2``: offline
Content-Security-Policy, images embedded as ``data:`` URIs)."""

from __future__ import annotations

import traceback
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..base.errors import RunError
from ..base.version import __version__
from ..report.page import fmt, fmt_column, render, write_page
from ..report.table import read_json, read_yaml

__all__ = ["build_maneuver_report", "is_maneuver_run"]


@dataclass
class _Fig:
    name: str
    title: str
    caption: str
    png: bytes | None = None
    error: str | None = None
    files: list[str] = field(default_factory=list)


def _runs(n: int) -> str:
    return f"{n} run" if n == 1 else f"{n} runs"


def is_maneuver_run(run_dir: str | Path) -> bool:
    """A run directory written by ``vacts simulate``."""
    return (Path(run_dir) / "timeseries.parquet").is_file()


def _cm(v: Any) -> str:
    """A signed error in cm to 0.01 (no "−0.00": a tiny negative rounds to 0.00)."""
    return "—" if v is None else f"{(round(float(v), 2) or 0.0):+.2f}"


def _tracking(stats: dict, ref: dict | None, m: int) -> dict[str, Any]:
    """The tracking table of run 0: payload axes and cables in cm (as the paper); a rigid
    payload's statistics (those holding ``orientation_error_*_deg``) add its orientation
    error in degrees, so its headers leave the unit to each quantity."""
    run = stats["runs"][0]
    ref = ref or {}
    rigid = "orientation_error_mean_deg" in run
    if rigid:  # quantities of two units: each row names its own
        cm, headers = " [cm]", ["quantity", "simulated mean", "simulated std", "simulated max"]
        headers += ["paper mean", "paper std"] if ref else []
    else:
        cm, headers = "", ["quantity", "simulated mean [cm]", "simulated std [cm]"]
        headers += ["paper mean [cm]", "paper std [cm]"] if ref else []
    rows = []

    def row(name, mean, std, rmean, rstd):
        r = [name + cm, _cm(mean), f"{std:.2f}"] + (["—"] if rigid else [])
        if ref:
            r += [_cm(rmean), "—" if rstd is None else f"{rstd:.2f}"]
        rows.append(r)

    for k, ax in enumerate("xyz"):
        row(
            f"payload {ax}",
            run["payload_error_mean_cm"][k],
            run["payload_error_std_cm"][k],
            (ref.get("payload_error_mean_cm") or [None] * 3)[k],
            (ref.get("payload_error_std_cm") or [None] * 3)[k],
        )
    for i in range(m):
        row(
            f"cable {i + 1} length",
            run["cable_error_mean_cm"][i],
            run["cable_error_std_cm"][i],
            (ref.get("cable_error_mean_cm") or [None] * m)[i],
            (ref.get("cable_error_std_cm") or [None] * m)[i],
        )
    note = None
    if rigid:
        paper = ["—", "—"] if ref else []
        means = fmt_column(run["orientation_error_mean_deg"])
        stds = fmt_column(run["orientation_error_std_deg"])
        for k, ax in enumerate("xyz"):
            rows.append([f"orientation error about {ax} [deg]", means[k], stds[k], "—", *paper])
        rows.append(
            ["orientation error angle [deg]", "—", "—", fmt(run["orientation_error_max_deg"])]
            + paper
        )
        note = (
            "The orientation error of the rigid payload is the rotation vector of R_p R_dᵀ "
            "(actual relative to desired, world axes, degrees): its mean and standard "
            "deviation per axis, and the largest angle it reaches."
        )
    return {"headers": headers, "rows": rows, "note": note}


def _saturation_story(ts: dict[str, Any], controller: dict, run: dict, winched: bool = True) -> str:
    """Where the quintic's peak speed stands against the clip limit, per cable (run 0).

    Without a desired cable motion the winches still follow eq. 31's feedback on the length
    errors: the sentence gives run 0's largest drum speed |l̇| (timeseries) and its winch
    saturation fractions (statistics) instead."""
    vd = np.abs(ts["winch_speed_desired"])
    if not np.any(vd > 0):
        if not winched:
            return "The cables keep their lengths (ACTS: no winches): no winch can saturate."
        speed = np.abs(ts["winch_speed"][0])  # (ticks + 1, m), m/s
        i = int(np.argmax(speed.max(axis=0)))
        k = int(np.argmax(speed[:, i]))
        peak = float(speed[k, i]) * 1000
        moved = (
            f"the largest |l̇| is {peak:.1f} mm/s (cable {i + 1} at {ts['time'][k]:g} s)"
            if peak >= 0.05
            else "the winches stay still (|l̇| below 0.05 mm/s throughout)"
        )
        sat = run["winch_saturated_fraction"]
        j = int(np.argmax(sat))
        clipped = (
            f"the speed limit clipped cable {j + 1} the most, {100 * sat[j]:.1f} % of the time"
            if sat[j] > 0
            else "the speed limit clipped none of them (0.0 % of the time on every cable)"
        )
        return (
            "No segment of this maneuver moves a cable length (the desired winch speeds are "
            "zero), so the winches move only by the feedback of eq. 31 on the cable-length "
            f"errors: in run {run['run']} {moved}, and {clipped}."
        )
    k = int(np.argmax(vd.max(axis=1)))
    lim = ts["winch_speed_limit"][0, k]
    parts = []
    for i in range(vd.shape[1]):
        peak = float(vd[:, i].max())
        sat = float(ts["winch_saturated"][0, :, i].mean() * 100)
        verdict = "saturates" if peak > lim[i] else "stays below it"
        parts.append(
            f"cable {i + 1}: peak desired speed {peak * 1000:.1f} mm/s against a limit of "
            f"{lim[i] * 1000:.1f} mm/s at {ts['time'][k]:g} s ({verdict}; clipped "
            f"{sat:.1f} % of the time)"
        )
    return (
        f"Winch limit ({controller.get('winch_limit', 0.7):.0%} of the speed the servo has at "
        "the present tension, eq. 31 and SPEC §6): " + "; ".join(parts) + "."
    )


def _comparison(ts: dict[str, Any], stats: dict, study: dict, winched: bool = True) -> list[str]:
    ref = study.get("reference")
    paras = []
    if ref:
        paras.append(
            f"Reference: {ref.get('label', 'the paper')}. The hardware's errors come from a real "
            "system: motion-capture noise and latency, model errors (masses, inertias, thrust "
            "coefficients, servo calibration), the attitude controller of the flight stack, "
            "downwash and wind. This simulation has a perfect model of itself (the "
            "controller's model differs from the plant only where the paper's model "
            "simplifies: multirotors as point masses at their centroids, no cable moment in "
            "the attitude loop unless moment_feedforward is set) and the disturbances of "
            "the study, so it tracks far better; the disturbances were not tuned to match "
            "the paper."
        )
    paras.append(_saturation_story(ts, study.get("controller", {}), stats["runs"][0], winched))
    s = stats["runs"][0]
    ez = s["payload_error_mean_cm"][2]
    if not study.get("controller", {}).get("moment_feedforward", False) and abs(ez) > 0.1:
        sits = f"The simulated payload sits {abs(ez):.1f} cm {'above' if ez > 0 else 'below'}"
        dist = study.get("disturbances") or {}
        force = dist.get("external_force")
        pushed = force is not None and bool(np.any(np.asarray(force, dtype=float) != 0))
        if pushed or float(dist.get("mass_error") or 0.0) > 0:
            # run 0's drawn force and mass error shift the payload too: not all the feed-forward
            f = s.get("external_force_N") or [0.0, 0.0, 0.0]
            paras.append(
                f"{sits} its target on average in run 0, and not only for want of a "
                f"cable-moment feed-forward: run 0's disturbances (external force "
                f"[{', '.join(f'{v:+.2f}' for v in f)}] N, payload mass "
                f"{float(s.get('payload_mass_kg', float('nan'))):.3f} kg while the controller "
                "keeps the nominal) are constant force errors the PD law of eq. 30 (no "
                "integral term) holds as an offset. The part that remains without them is the "
                "effect the paper blames for its z error (Sec. V): the attitude loop has no "
                "cable-moment feed-forward (as on the paper's hardware); set "
                "controller.moment_feedforward: true to remove that part."
            )
        else:
            paras.append(
                f"{sits} its target on average: the attitude loop has no cable-moment "
                "feed-forward (as on the paper's hardware), so each multirotor holds a small "
                "tilt error against the moment its cable exerts through the guide point, and "
                "the PD law of eq. 30 (no integral term) settles with a matching offset. This "
                "is the effect the paper blames for its z error (Sec. V); set "
                "controller.moment_feedforward: true to remove it."
            )
    return paras


def _limits(rigid: bool = False) -> list[str]:
    payload = (
        "The payload is a rigid body (eqs. 12-13: its inertia about the centre of mass, the "
        "cables pulling at their attachments; orientation a unit quaternion renormalised at "
        "every attitude tick); the controller's orientation error is on SO(3). A multirotor "
        "carrying two cables fixes both cables' angles and lengths by its pose: they are "
        "not targets."
        if rigid
        else "The payload is a point mass; one cable per multirotor."
    )
    return [
        payload,
        "Cables are massless and inextensible while taut; a slack cable exerts no force and "
        "is caught by an inelastic impulse when it becomes taut again.",
        "Drum exits are simulated as a guide at the drum's tangent point of the initial "
        "configuration (the tangent point's motion, at most the drum radius, is neglected).",
        "The winch is an ideal first-order velocity servo: its speed–torque limit is "
        "evaluated at the tension of the last attitude tick; beyond stall it holds (no "
        "back-driving); the drum's reaction torque on the multirotor is neglected.",
        "Propellers produce their commanded thrust instantly (no motor dynamics, no "
        "aerodynamic interference, no downwash on the payload).",
        "The attitude loop measures the true attitude and rate; measurement noise (if any) "
        "is on positions and velocities at the controller ticks.",
        "Headings: yaw radial follows the desired azimuth of the multirotor's cable, a fixed "
        "yaw stays, yaw optimal keeps the heading the wrench analysis finds at t = 0.",
        "γ along the trajectory uses the wrench analysis' tension space (multirotors "
        "quasi-static): the multirotors' own accelerations are not in it.",
    ]


def _figure(run: Path, name: str, ts: dict, ctx: dict) -> _Fig | None:
    from ..report.figures import save_figure
    from .figures import FIGURES, draw

    title = FIGURES[name][0]
    try:
        drawn = draw(name, ts, ctx)
    except Exception as exc:  # a figure that fails is reported, the page still builds
        last = traceback.format_exception_only(type(exc), exc)[-1].strip()
        return _Fig(name, title, "", error=last)
    if drawn is None:
        return None
    fig, notes = drawn
    png, svg = save_figure(fig, run / "figures" / name)
    return _Fig(name, title, " ".join(notes), png.read_bytes(), files=[f"figures/{svg.name}"])


def _kv_settings(study: dict) -> list[tuple[str, str]]:
    c, d, i = (
        study.get("controller", {}),
        study.get("disturbances", {}),
        study.get("integrator", {}),
    )
    noise = d.get("measurement_noise")
    return [
        (
            "controller",
            f"eq. 30 at {c.get('rate')} Hz, ω_n = {c.get('natural_frequency')} rad/s, "
            f"ζ = {c.get('damping')} (k_p = ω_n², k_d = 2ζω_n); eq. 31 k_c = "
            f"{c.get('winch_gain')} 1/s, clip {c.get('winch_limit')} of the available speed",
        ),
        (
            "attitude loop",
            f"{c.get('attitude_rate')} Hz, ω_a = {c.get('attitude_frequency')} "
            f"rad/s, ζ_a = {c.get('attitude_damping')}, cable-moment feed-forward: "
            f"{'yes' if c.get('moment_feedforward') else 'no (as the paper)'}",
        ),
        (
            "disturbances",
            f"payload mass ±{100 * float(d.get('mass_error', 0)):g} % (uniform), "
            f"external force {d.get('external_force')}, measurement noise "
            f"{noise if noise else 'none'}, seed {d.get('seed')}",
        ),
        (
            "integrator",
            f"{i.get('method')} (scipy solve_ivp), rtol {i.get('rtol')}, atol "
            f"{i.get('atol')}, restarted at every attitude tick; runs integrated "
            f"{i.get('batch')} per batch",
        ),
    ]


def build_maneuver_report(run_dir: str | Path) -> Path:
    """Draw the figures and write ``report.html`` of a maneuver run directory."""
    # matplotlib and the figures only here: `vacts report` asks is_maneuver_run first
    from .figures import FIGURES
    from .output import read_timeseries

    run = Path(run_dir)
    if not is_maneuver_run(run):
        raise RunError(f"{run}: not a maneuver run directory (no timeseries.parquet)")
    ts = read_timeseries(run / "timeseries.parquet")
    study = read_yaml(run / "study.yaml")
    system = read_yaml(run / "system.yaml")
    stats = read_json(run / "statistics.json")
    prov = read_json(run / "provenance.json")
    if not stats.get("runs"):
        raise RunError(f"{run}: statistics.json is missing or empty (rerun vacts simulate)")
    name = study.get("name", run.name)
    quads = system.get("quadrotors", [])
    n_runs = len(ts["runs"])
    summ = stats.get("summary", {})
    d = study.get("disturbances", {})
    ctx = {
        "name": name,
        "winch_limit": float(study.get("controller", {}).get("winch_limit", 0.7)),
        "thrust_min": [float(q.get("thrust_min", 0.0)) for q in quads],
        "thrust_max": [float(q.get("thrust_max", np.nan)) for q in quads],
        "draws": f"Draws: payload mass ±{100 * float(d.get('mass_error', 0)):g} %, external "
        f"force {d.get('external_force')}, noise {d.get('measurement_noise')}, seed "
        f"{d.get('seed')}.",
    }
    (run / "figures").mkdir(exist_ok=True)
    figs = [f for f in (_figure(run, k, ts, ctx) for k in FIGURES) if f is not None]
    m = ts["tension"].shape[-1]
    sim = stats.get("simulation", {})
    first = stats["runs"][0]
    summary = [
        ("study", name),
        ("description", study.get("description", "")),
        ("system", str(study.get("system", ""))),
        (
            "maneuver",
            f"{float(ts['time'][-1]):g} s, {len(study.get('maneuver', {}).get('segments', []))} "
            f"segments, {ts['time'].size - 1} controller ticks ({ts['time'].size} logged "
            "instants: t = 0 and after every tick)"
            + (
                f", after {float(study['maneuver']['settle']):g} s of hovering"
                if study.get("maneuver", {}).get("settle")
                else ""
            ),
        ),
        ("runs", str(n_runs)),
        (
            "payload error (run " + str(first["run"]) + ")",
            "mean "
            + ", ".join(
                f"{a} {_cm(v)}" for a, v in zip("xyz", first["payload_error_mean_cm"], strict=True)
            )
            + " cm; max |e| "
            + f"{first['payload_error_max_cm']:.2f} cm",
        ),
        (
            "simulation speed",
            f"{fmt(sim.get('simulated_seconds_per_wall_second'), 3)} simulated s "
            f"per wall s ({fmt(sim.get('wall_s'), 3)} s wall for {_runs(n_runs)})",
        ),
    ]
    g_min = first.get("capacity_margin_min_N")
    gd_min = first.get("capacity_margin_dynamic_min_N")
    margin = [
        ("smallest γ, quasi-static", f"{fmt(g_min)} N"),
        ("smallest γ, dynamic", f"{fmt(gd_min)} N"),
        (
            "time with γ < 0 (dynamic)",
            f"{100 * first.get('margin_dynamic_negative_fraction', 0):.1f} %",
        ),
        (
            "verdict",
            "the design keeps its margin during the maneuver"
            if (gd_min is not None and gd_min >= 0)
            else "the design loses its margin during the maneuver",
        ),
    ]
    events = [
        (
            "winch saturated (time fraction)",
            ", ".join(
                f"cable {i + 1} {100 * v:.1f} %"
                for i, v in enumerate(first["winch_saturated_fraction"])
            ),
        ),
        (
            "cable slack (time fraction)",
            ", ".join(
                f"cable {i + 1} {100 * v:.1f} %" for i, v in enumerate(first["slack_fraction"])
            ),
        ),
        (
            "propeller clipped (time fraction)",
            ", ".join(
                f"multirotor {j + 1} {100 * v:.1f} %"
                for j, v in enumerate(first["propeller_saturated_fraction"])
            ),
        ),
        ("tension range", f"{first['tension_min_N']:.3f} … {first['tension_max_N']:.3f} N"),
        ("slack / taut events", f"{sim.get('slack_events', 0)} / {sim.get('taut_events', 0)}"),
        (
            "constraint error before projection",
            f"{fmt(sim.get('constraint_error_max_m'), 3)} m "
            "(largest over every attitude tick; projected back after each)",
        ),
        (
            "integrator",
            f"{sim.get('integrator_steps')} steps, {sim.get('rhs_evaluations')} "
            "right-hand-side evaluations",
        ),
    ]
    mc = None
    if n_runs > 1:
        pct = summ.get("percentiles", {})
        rows = []
        for key, label in (
            ("payload_error_max_cm", "largest payload error [cm]"),
            ("orientation_error_max_deg", "largest orientation error angle [deg]"),
            ("tension_min_N", "smallest tension [N]"),
            ("tension_max_N", "largest tension [N]"),
            ("capacity_margin_dynamic_min_N", "smallest dynamic γ [N]"),
        ):
            p = pct.get(key)
            if p:
                # every percentile of a statistic to its four digits (2.420, 2.490, 2.506)
                rows.append([label, *fmt_column([p[f"p{q}"] for q in (5, 50, 95)], zeros=True)])
        mc = {
            "kv": [
                ("runs", str(n_runs)),
                ("runs that saturate a winch", f"{100 * summ.get('fraction_saturated', 0):.0f} %"),
                ("runs with a slack cable", f"{100 * summ.get('fraction_slack', 0):.0f} %"),
                (
                    "runs that lose margin (dynamic γ < 0)",
                    f"{100 * summ.get('fraction_lost_margin', 0):.0f} %",
                ),
            ],
            "headers": ["per-run statistic", "5 %", "median", "95 %"],
            "rows": rows,
        }
    files = [
        (
            "timeseries.parquet",
            "one row per (run, controller tick): desired and actual payload "
            "position, cable lengths and angles, tensions and their bounds, thrusts, propeller "
            "thrusts, winch speeds and torques, saturation and slack flags, γ",
        ),
        (
            "statistics.json",
            "tracking statistics per run, Monte Carlo summary, simulation counters",
        ),
        ("study.yaml, system.yaml", "the resolved study and system"),
        ("provenance.json", "versions, git revision, machine, timings"),
        ("figures/", "PNG + SVG of every figure"),
    ]
    git = prov.get("git") or {}
    provenance = [
        ("vacts_design", str(prov.get("package", {}).get("version", __version__))),
        ("git", f"{git.get('revision', '—')}{' (dirty)' if git.get('dirty') else ''}"),
        ("command", " ".join(prov.get("command", []))),
        ("started", str(prov.get("start_time", "—"))),
        ("wall time", f"{fmt(prov.get('wall_time_s'), 3)} s"),
        (
            "machine",
            f"{prov.get('platform', {}).get('node', '—')}, {prov.get('cpu_count', '—')} CPUs",
        ),
    ]
    text = render(
        "maneuver.html.j2",
        title=name,
        kind="maneuver report",
        version=__version__,
        lead=study.get("description", ""),
        meta_line=f"vacts simulate · {_runs(n_runs)} · {prov.get('start_time', '')}",
        sections=[
            ("summary", "Summary"),
            ("tracking", "Tracking statistics"),
            ("figures", "Figures"),
            ("margin", "Wrench margin along the trajectory"),
            *([("monte-carlo", "Monte Carlo")] if mc else []),
            ("events", "Saturation, slack and numerics"),
            ("settings", "Controller, disturbances, integrator"),
            ("limits", "What this simulation does not model"),
            ("files", "Files"),
            ("provenance", "Provenance"),
        ],
        summary=summary,
        tracking=_tracking(stats, study.get("reference"), m),
        comparison=_comparison(
            ts, stats, study, winched=system.get("architecture", "vacts") == "vacts"
        ),
        first_run=first["run"],
        figures=figs,
        margin=margin,
        mc=mc,
        events=events,
        settings=_kv_settings(study),
        limits=_limits(system.get("payload", {}).get("type") == "rigid_body"),
        files=files,
        provenance=provenance,
    )
    return write_page(run / "report.html", text)
