"""Tracking statistics like the paper's (Sec. V) and Monte Carlo summaries.

Errors are *actual − desired*: payload position per axis, cable length per cable (the
length measured as the distance from the payload to the cable's exit point, as the paper
measures it with motion capture).  Means and standard deviations are over every controller
tick of the maneuver (the paper does not say which window it used).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["BAND_PERCENTILES", "bands", "run_statistics", "summary"]

#: Percentiles of the Monte Carlo bands (per controller tick, over runs).
BAND_PERCENTILES = (5.0, 25.0, 50.0, 75.0, 95.0)


def run_statistics(log: dict[str, Any], margin: dict[str, NDArray] | None) -> list[dict]:
    """One record per run: tracking errors (cm), saturation / slack time fractions, γ."""
    e = (log["payload_position"] - log["payload_position_desired"][None]) * 100.0
    el = (log["cable_distance"] - log["cable_length_desired"][None]) * 100.0
    out = []
    for r in range(e.shape[0]):
        rec: dict[str, Any] = {
            "run": int(log["runs"][r]),
            "payload_mass_kg": float(log["payload_mass"][r]),
            "external_force_N": [float(x) for x in log["external_force"][r]],
            "payload_error_mean_cm": e[r].mean(axis=0).tolist(),
            "payload_error_std_cm": e[r].std(axis=0).tolist(),
            "payload_error_max_cm": float(np.max(np.linalg.norm(e[r], axis=-1))),
            "cable_error_mean_cm": el[r].mean(axis=0).tolist(),
            "cable_error_std_cm": el[r].std(axis=0).tolist(),
            "winch_saturated_fraction": log["winch_saturated"][r].mean(axis=0).tolist(),
            "slack_fraction": log["slack"][r].mean(axis=0).tolist(),
            "propeller_saturated_fraction": log["propeller_saturated"][r].mean(axis=0).tolist(),
            "tension_min_N": float(np.min(log["tension"][r])),
            "tension_max_N": float(np.max(log["tension"][r])),
            "constraint_error_max_m": float(np.nanmax(log["constraint_error"][r])),
            "saturated": bool(log["winch_saturated"][r].any()),
            "slack": bool(log["slack"][r].any()),
        }
        if "payload_orientation" in log:
            rec.update(_orientation_errors(log, r))
        if margin is not None:
            g, gd = margin["capacity_margin"][r], margin["capacity_margin_dynamic"][r]
            rec["capacity_margin_min_N"] = _nanmin(g)
            rec["capacity_margin_dynamic_min_N"] = _nanmin(gd)
            rec["margin_negative_fraction"] = float(np.mean(~(g >= 0)))
            rec["margin_dynamic_negative_fraction"] = float(np.mean(~(gd >= 0)))
            rec["lost_margin"] = bool(np.any(~(gd >= 0)))
        out.append(rec)
    return out


def _orientation_errors(log: dict[str, Any], r: int) -> dict[str, Any]:
    """A rigid payload's orientation error of run r: the rotation vector
    ``log(R_p R_dᵀ)^∨`` (world, degrees; actual relative to desired) per axis, mean and std,
    and its largest angle."""
    from ..model.geometry import rpy_matrix
    from .controller import rotation_log

    R = rpy_matrix(np.radians(log["payload_orientation"][r]))
    Rd = rpy_matrix(np.radians(log["payload_orientation_desired"]))
    e = np.degrees(rotation_log(R @ np.swapaxes(Rd, -1, -2)))
    return {
        "orientation_error_mean_deg": e.mean(axis=0).tolist(),
        "orientation_error_std_deg": e.std(axis=0).tolist(),
        "orientation_error_max_deg": float(np.max(np.linalg.norm(e, axis=-1))),
    }


def _nanmin(x: NDArray) -> float | None:
    x = x[np.isfinite(x)]
    return float(x.min()) if x.size else None


def summary(records: list[dict]) -> dict[str, Any]:
    """Across runs: the fraction that saturate, go slack or lose margin, and the 5 / 50 / 95
    percentiles of the per-run statistics."""
    n = len(records)
    out: dict[str, Any] = {
        "runs": n,
        "fraction_saturated": sum(r["saturated"] for r in records) / n,
        "fraction_slack": sum(r["slack"] for r in records) / n,
    }
    if "lost_margin" in records[0]:
        out["fraction_lost_margin"] = sum(r["lost_margin"] for r in records) / n
    pct: dict[str, Any] = {}
    for key in (
        "payload_error_mean_cm",
        "payload_error_std_cm",
        "payload_error_max_cm",
        "cable_error_mean_cm",
        "cable_error_std_cm",
        "orientation_error_max_deg",
        "tension_min_N",
        "tension_max_N",
        "capacity_margin_min_N",
        "capacity_margin_dynamic_min_N",
    ):
        if key not in records[0]:
            continue
        vals = np.array([np.nan if r[key] is None else r[key] for r in records], dtype=float)
        pct[key] = {
            f"p{int(q)}": np.nanpercentile(vals, q, axis=0).tolist()
            if np.isfinite(vals).any()
            else None
            for q in (5, 50, 95)
        }
    out["percentiles"] = pct
    return out


def bands(log: dict[str, Any], margin: dict[str, NDArray] | None) -> dict[str, NDArray]:
    """Per controller tick, the :data:`BAND_PERCENTILES` over runs of the payload error norm
    (cm), each cable's tension (N) and γ (N): arrays (P, K + 1[, m])."""
    e = np.linalg.norm(log["payload_position"] - log["payload_position_desired"][None], axis=-1)
    q = np.array(BAND_PERCENTILES)
    out = {
        "payload_error_cm": np.percentile(e * 100.0, q, axis=0),
        "tension_N": np.percentile(log["tension"], q, axis=0),
    }
    if margin is not None:
        with np.errstate(invalid="ignore"):
            out["capacity_margin_N"] = np.nanpercentile(margin["capacity_margin"], q, axis=0)
            out["capacity_margin_dynamic_N"] = np.nanpercentile(
                margin["capacity_margin_dynamic"], q, axis=0
            )
    return out


def headline(records: list[dict]) -> str:
    """One line of what the runs did (``vacts simulate`` prints it): the largest payload
    error (cm), the orientation error of a rigid payload (deg), the tension range (N), the
    smallest γ along the maneuver (N), and how many runs saturated a winch, let a cable go
    slack or lost the margin."""
    n = len(records)

    def span(key: str, unit: str) -> str:
        vals = [r[key] for r in records if r.get(key) is not None]
        if not vals:
            return "—"
        lo, hi = min(vals), max(vals)
        if n == 1 or lo == hi:
            return f"{lo:.3g}{unit}"
        median = f" (median {float(np.median(vals)):.3g})" if n > 2 else ""
        return f"{lo:.3g}-{hi:.3g}{unit}{median}"

    parts = [f"payload error max {span('payload_error_max_cm', ' cm')}"]
    if "orientation_error_max_deg" in records[0]:
        parts.append(f"orientation error max {span('orientation_error_max_deg', '°')}")
    lo = min(r["tension_min_N"] for r in records)
    hi = max(r["tension_max_N"] for r in records)
    parts.append(f"tension {lo:.3g}-{hi:.3g} N")
    if "capacity_margin_min_N" in records[0]:
        g = [r["capacity_margin_min_N"] for r in records if r["capacity_margin_min_N"] is not None]
        parts.append("smallest γ " + (f"{min(g):.3g} N" if g else "— (not computable)"))
    events = [
        (sum(bool(r["saturated"]) for r in records), "a winch saturated"),
        (sum(bool(r["slack"]) for r in records), "a cable went slack"),
    ]
    if "lost_margin" in records[0]:
        events.append((sum(bool(r["lost_margin"]) for r in records), "the margin was lost"))
    if n == 1:
        what = "; ".join(text for k, text in events if k) or "no winch saturated, no cable slack"
        return ", ".join(parts) + "; " + what
    counts = ", ".join(f"{text} in {k}" for k, text in events)
    return f"{n} runs: " + ", ".join(parts) + f"; {counts} of them"
