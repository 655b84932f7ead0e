"""Cross-validation of the fast paths against independent slow paths (issue 5, item 4).

Two checks on seeded random variants of the Table II system (``configs/vacts_table2.yaml``:
inclinations, azimuths, drum radii, winch offsets and orientations, masses, thrust and
torque limits, optionally a box of external wrenches) and of the 6-DOF rigid-body system:

* **capacity margin** — γ of :func:`vacts_design.model.pipeline.evaluate_batch` (hyperplane
  shifting inside, certified QP outside) against a path that shares none of its code:
  ``scipy.spatial.ConvexHull`` of the ``2**m`` corner images ``W t`` of the *same* tension
  bounds; a required vertex ``p`` inside gives ``min_facets -(A p + b)``, one outside gives
  ``-‖W t* - p‖`` with ``t*`` from ``scipy.optimize.lsq_linear(method='bvls')`` (an exact
  active-set bounded least-squares solver).  A flat corner set (qhull fails: W_a has no
  interior) gives 0 inside and ``-dist`` outside, as the fast path promises.
* **tension bounds** — the intervals of the compiled kernel (``engine='auto'`` on a batch
  large enough for it) against the numpy reference path with the thrust window forced
  through the LP (``ThrustModel(method='lp')``, HiGHS), for every multirotor of a design.

:func:`crossvalidate` runs both and returns the largest disagreements with the arguments
of the worst designs; ``python -m vacts_design.validation.crossval`` (``make bench``) prints them.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import lsq_linear
from scipy.spatial import ConvexHull, QhullError

from ..config.loading import load_system
from ..config.paths import set_path
from ..model.geometry import cable_direction
from ..model.pipeline import evaluate_batch
from ..model.system import SystemBatch, build_system
from ..model.tension import KERNEL_MIN_BATCH, LIMITS, STATUSES, multirotor_tension_interval

__all__ = [
    "TOLERANCE",
    "crossvalidate",
    "format_summary",
    "margin_crossvalidation",
    "random_rigid_designs",
    "random_table2_designs",
    "reference_margin",
    "tension_bracket_check",
    "tension_crossvalidation",
]

#: Agreement required between the fast and the slow paths (N).
TOLERANCE = 1e-9

_CONFIGS = Path(__file__).resolve().parents[2] / "configs"


def _config(name: str) -> dict:
    return load_system(_CONFIGS / name)


# --------------------------------------------------------------------------------------
# random designs
# --------------------------------------------------------------------------------------
def random_table2_designs(
    n: int, seed: int, *, architecture: str = "vacts", external: bool = False
) -> tuple[dict, dict[str, NDArray]]:
    """``n`` random variants of the Table II system (3 multirotors, point mass).

    Every multirotor and cable gets its own values (uniform draws): inclination 5-85°,
    azimuth the Table II one ± 35°, payload 0.1-1.2 kg (about 40 % of the designs hold it),
    multirotor 0.8-1.3 kg, winch 0.05-0.3 kg, drum radius 0-45 mm, exit offset ±25 mm,
    winch offset ±40 mm per axis, rot_z ±180°, thrust_max 4-6 N, torque_max 0.1-1 N·m,
    thrust_min 0-0.8 N (one multirotor in ten: 4·thrust_min is 2-20 % above its weight, so
    that its tension set starts above zero, bounded by the minimum thrust).  With
    ``external`` the task carries a box of external forces of random half widths 0-2 N
    (8 required vertices per design).

    Returns
    -------
    system, overrides
        A config and the key-path overrides for :func:`~vacts_design.model.pipeline.evaluate_batch`.
    """
    rng = np.random.default_rng(seed)
    system = _config("vacts_table2.yaml")
    system = set_path(system, "architecture", architecture)
    ov: dict[str, NDArray] = {"payload.mass": rng.uniform(0.1, 1.2, n)}
    for i, base in enumerate((0.0, 120.0, -120.0)):
        ov[f"cables[{i}].inclination"] = rng.uniform(5.0, 85.0, n)
        ov[f"cables[{i}].azimuth"] = base + rng.uniform(-35.0, 35.0, n)
    for j in range(3):
        q = f"quadrotors[{j}]"
        w = f"{q}.winches[0]"
        mq = rng.uniform(0.8, 1.3, n)
        mw = rng.uniform(0.05, 0.3, n)
        fmax = rng.uniform(4.0, 6.0, n)
        # one multirotor in ten: 4 f_min just above its weight, the set starts above zero
        lift = np.minimum(rng.uniform(1.02, 1.2, n) * (mq + mw) * 9.81 / 4.0, fmax - 1.0)
        high = rng.random(n) < 0.1
        ov[f"{q}.mass"] = mq
        ov[f"{q}.thrust_max"] = fmax
        ov[f"{q}.thrust_min"] = np.where(high, lift, rng.uniform(0.0, 0.8, n))
        ov[f"{w}.mass"] = mw
        ov[f"{w}.drum_radius"] = rng.uniform(0.0, 0.045, n)
        ov[f"{w}.exit_offset"] = rng.uniform(-0.025, 0.025, n)
        ov[f"{w}.offset"] = rng.uniform(-0.04, 0.04, (n, 3))
        ov[f"{w}.rot_z"] = rng.uniform(-180.0, 180.0, n)
        ov[f"{w}.torque_max"] = rng.uniform(0.1, 1.0, n)
    if external:
        system = set_path(system, "task.external_wrench", [[-1.0, 1.0]] * 3)
        half = rng.uniform(0.0, 2.0, (n, 3))
        ov["task.external_wrench"] = np.stack([-half, half], axis=-1)
    return system, ov


def random_rigid_designs(n: int, seed: int) -> tuple[dict, dict[str, NDArray]]:
    """``n`` random variants of ``configs/rigid_body_6.yaml`` (6 cables, 6-D wrenches).

    Inclinations 15-70°, azimuths ± 15° around the config's, payload 0.5-3 kg, payload
    orientation ±10° per axis, drum radius 0-20 mm, rot_z ±180°, thrust_max 4-6 N.
    """
    rng = np.random.default_rng(seed)
    system = _config("rigid_body_6.yaml")
    ov: dict[str, NDArray] = {
        "payload.mass": rng.uniform(0.5, 3.0, n),
        "payload.orientation": rng.uniform(-10.0, 10.0, (n, 3)),
    }
    for i, c in enumerate(system["cables"]):
        ov[f"cables[{i}].inclination"] = rng.uniform(15.0, 70.0, n)
        ov[f"cables[{i}].azimuth"] = float(c["azimuth"]) + rng.uniform(-15.0, 15.0, n)
    for j in range(len(system["quadrotors"])):
        q = f"quadrotors[{j}]"
        ov[f"{q}.thrust_max"] = rng.uniform(4.0, 6.0, n)
        ov[f"{q}.winches[0].drum_radius"] = rng.uniform(0.0, 0.02, n)
        ov[f"{q}.winches[0].rot_z"] = rng.uniform(-180.0, 180.0, n)
    return system, ov


def _design_args(overrides: Mapping[str, NDArray], b: int) -> dict[str, Any]:
    """The override values of design ``b`` (what ``vacts point --set`` would take)."""
    out: dict[str, Any] = {}
    for k, v in overrides.items():
        x = np.asarray(v)[b] if np.ndim(v) else v
        out[k] = x.tolist() if isinstance(x, np.ndarray) else float(x)
    return out


def _subset(overrides: Mapping[str, NDArray], idx) -> dict[str, NDArray]:
    return {k: np.asarray(v)[idx] for k, v in overrides.items()}


# --------------------------------------------------------------------------------------
# capacity margin: qhull + BVLS reference
# --------------------------------------------------------------------------------------
def _bvls_distance(W: NDArray, lo: NDArray, hi: NDArray, p: NDArray) -> float:
    """Euclidean distance from ``p`` to ``{W t : lo ≤ t ≤ hi}`` by exact BVLS (scipy)."""
    free = hi > lo
    q = p - W[:, ~free] @ lo[~free]
    if not np.any(free):
        return float(np.linalg.norm(q))
    res = lsq_linear(W[:, free], q, bounds=(lo[free], hi[free]), method="bvls", tol=1e-15)
    t = np.clip(res.x, lo[free], hi[free])
    return float(np.linalg.norm(W[:, free] @ t - q))


def reference_margin(
    W: NDArray, lo: NDArray, hi: NDArray, points: NDArray, moment_scale: float = 1.0
) -> tuple[float, str]:
    """γ of one design by qhull (inside) and BVLS (outside), independent of the fast path.

    Parameters
    ----------
    W : ndarray, shape (d, m)
    lo, hi : ndarray, shape (m,)
    points : ndarray, shape (V, d)
        Vertices of the required wrench set.
    moment_scale : float
        For d = 6 the moment rows are divided by it first (γ in N).

    Returns
    -------
    gamma, kind
        ``kind`` is ``'inside'``, ``'outside'`` or ``'flat'``.
    """
    W = np.array(W, dtype=float)
    P = np.array(np.atleast_2d(points), dtype=float)
    d, m = W.shape
    if d == 6:
        W[3:] /= moment_scale
        P[:, 3:] /= moment_scale
    bits = ((np.arange(2**m)[:, None] >> np.arange(m)[None, :]) & 1).astype(bool)
    corners = np.where(bits, hi, lo) @ W.T
    try:
        eq = ConvexHull(corners).equations
    except (QhullError, ValueError):
        dist = max(_bvls_distance(W, lo, hi, p) for p in P)
        return (0.0 if dist <= TOLERANCE else -dist), "flat"
    slack = -(P @ eq[:, :d].T + eq[:, d])  # (V, facets): ≥ 0 inside
    low = slack.min(axis=1)
    if np.all(low >= 0):
        return float(low.min()), "inside"
    dist = max(_bvls_distance(W, lo, hi, P[v]) for v in np.flatnonzero(low < 0))
    return -dist, "outside"


def margin_crossvalidation(
    system: dict, overrides: Mapping[str, NDArray], *, label: str = "table2"
) -> dict[str, Any]:
    """Compare the fast γ of every design with :func:`reference_margin`.

    Designs without a γ (a multirotor that cannot hover, an empty tension set) are not
    compared; they must carry a non-``ok`` status and a reason (checked here too).

    Returns
    -------
    dict
        ``n``, ``compared``, counts per kind, ``max_abs_diff`` (N), ``worst`` (index,
        both γ, kind, the design's override values), ``invariant_violations`` (NaN γ with
        status ``ok`` or without a reason, ``ok`` with γ < 0, a non-``ok`` design without a
        reason) and ``verdict_mismatch`` (status ``ok`` although the reference γ < -1e-9 N,
        or not ``ok`` although it is > 1e-9 N with a full-dimensional set).
    """
    t0 = time.perf_counter()
    res = evaluate_batch(system, overrides, metrics=["capacity_margin"])
    t_fast = time.perf_counter() - t0
    gamma = res.capacity_margin
    reasons = res.reasons()
    ok = res.status == "ok"
    bad = np.isnan(gamma) & (ok | (reasons == ""))
    bad |= ok & ~(gamma >= 0)
    bad |= ~ok & (reasons == "")
    t0 = time.perf_counter()
    ref = np.full(res.size, np.nan)
    kinds = np.full(res.size, "", dtype=object)
    for b in np.flatnonzero(np.isfinite(gamma)):
        ms = float(res.system.moment_scale[b])
        ref[b], kinds[b] = reference_margin(
            res.W[b], res.tension.lo[b], res.tension.hi[b], res.required[b], ms
        )
    t_ref = time.perf_counter() - t0
    diff = np.abs(gamma - ref)
    done = np.isfinite(diff)
    # the verdict follows the reference's sign (away from the 1e-9 N band around 0)
    verdict = done & (((ref > TOLERANCE) & (kinds != "flat") & ~ok) | ((ref < -TOLERANCE) & ok))
    out: dict[str, Any] = {
        "label": label,
        "n": res.size,
        "compared": int(done.sum()),
        "skipped": int((~done).sum()),
        "kinds": {k: int(np.sum(kinds == k)) for k in ("inside", "outside", "flat")},
        "max_abs_diff": float(diff[done].max()) if done.any() else 0.0,
        "invariant_violations": int(bad.sum()),
        "verdict_mismatch": int(verdict.sum()),
        "seconds_fast": t_fast,
        "seconds_reference": t_ref,
        "worst": None,
    }
    if done.any():
        i = int(np.flatnonzero(done)[np.argmax(diff[done])])
        out["worst"] = {
            "index": i,
            "gamma_fast": float(gamma[i]),
            "gamma_reference": float(ref[i]),
            "kind": str(kinds[i]),
            "status": str(res.status[i]),
            "args": _design_args(overrides, i),
        }
    return out


# --------------------------------------------------------------------------------------
# tension bounds: compiled kernel vs the LP thrust window
# --------------------------------------------------------------------------------------
def _world_directions(sysb: SystemBatch) -> NDArray:
    u = cable_direction(sysb.azimuth, sysb.inclination)
    return np.einsum("bij,bmj->bmi", sysb.payload_rotation, u)


def _lp_intervals(
    system: dict,
    overrides: Mapping[str, NDArray],
    slots: NDArray,
    heading: NDArray,
    xtol: float = 1e-12,
) -> dict[str, NDArray]:
    """LP-path intervals of multirotor ``slots[b]`` of every design b (numpy engine)."""
    sysb = build_system(system, overrides)
    u = _world_directions(sysb)
    B = sysb.size
    out = {
        "lo": np.full(B, np.nan),
        "hi": np.full(B, np.nan),
        "limit_lo": np.zeros(B, np.int8),
        "limit_hi": np.zeros(B, np.int8),
        "status": np.zeros(B, np.int8),
    }
    for j in np.unique(slots):
        rows = np.flatnonzero(slots == j)
        ms = sysb.multirotors[j]
        ms = _take(ms, rows)
        ms = dataclasses.replace(ms, thrust=dataclasses.replace(ms.thrust, method="lp"))
        i = sysb.cables_of(int(j))[0]
        r = multirotor_tension_interval(ms, u[rows, i], heading[rows], xtol=xtol, engine="numpy")
        for k in out:
            out[k][rows] = getattr(r, k)
    return out


def _counts(names: Sequence[str], codes: NDArray) -> dict[str, int]:
    values, counts = np.unique(codes, return_counts=True)
    return {names[int(v)]: int(c) for v, c in zip(values, counts, strict=True)}


def _take(ms, rows):
    """Designs ``rows`` of a MultirotorStatics (every batched array sliced)."""

    def cut(x):
        return np.asarray(x)[rows]

    th = ms.thrust
    thrust = dataclasses.replace(
        th, M=cut(th.M), thrust_min=cut(th.thrust_min), thrust_max=cut(th.thrust_max)
    )
    exits = [
        dataclasses.replace(
            e,
            **{f.name: cut(getattr(e, f.name)) for f in dataclasses.fields(e) if f.name != "kind"},
        )
        for e in ms.exits
    ]
    return dataclasses.replace(
        ms,
        mass=cut(ms.mass),
        x_G=cut(ms.x_G),
        gravity=cut(ms.gravity),
        thrust=thrust,
        exits=exits,
        tension_min=cut(ms.tension_min),
        _cache={},
    )


def tension_crossvalidation(
    system: dict,
    overrides: Mapping[str, NDArray],
    *,
    multirotors: str = "all",
    n_jobs: int = 1,
    lp_xtol: float = 1e-12,
) -> dict[str, Any]:
    """Compare the fast tension intervals with the LP path on every design of a batch.

    The fast path is :func:`~vacts_design.model.tension.multirotor_tension_interval` with
    ``engine='auto'`` on the whole batch, i.e. the compiled kernel (``'numba'`` is asked
    for explicitly below :data:`~vacts_design.model.tension.KERNEL_MIN_BATCH` designs); the slow
    path is the numpy reference with the thrust window of every multirotor forced through
    the LP (``ThrustModel(method='lp')``).  Both use the radial heading of the pipeline.

    Parameters
    ----------
    system, overrides
        The designs (every multirotor with ``yaw: radial`` and one cable).
    multirotors : {'all', 'one'}
        Check every multirotor of every design, or one per design (multirotor ``b mod n``),
        which is n times cheaper: the LP path costs about 0.25 s per interval.
    n_jobs : int
        Processes for the LP path (joblib; the designs are split in chunks).
    lp_xtol : float
        Bisection tolerance of the LP path (N).  The default 1e-12 is the fast path's; 1e-10
        saves about 12 % of the LP solves and still resolves a 1e-9 N disagreement.

    Returns
    -------
    dict
        ``n`` designs, ``intervals`` compared, ``kernel`` (the fast path ran the compiled
        kernel), ``limits_lo`` / ``limits_hi`` / ``statuses`` (how often each limit binds
        and each status occurs, fast path), ``max_abs_diff`` (N, over both ends; NaN
        patterns must match), ``nan_mismatch``, ``limit_mismatch``, ``status_mismatch``,
        ``worst`` (design, multirotor, both intervals, arguments), up to five
        ``mismatches`` and timings.
    """
    sysb = build_system(system, overrides)
    B, n = sysb.size, sysb.n_multirotors
    if any(mode != "radial" for mode in sysb.yaw_mode) or sysb.n_cables != n:
        raise ValueError("tension cross-validation needs one cable and yaw: radial per multirotor")
    if multirotors == "all":
        pairs = [(b, j) for b in range(B) for j in range(n)]
    elif multirotors == "one":
        pairs = [(b, b % n) for b in range(B)]
    else:
        raise ValueError(f"multirotors must be 'all' or 'one', got {multirotors!r}")
    rows = np.array([p[0] for p in pairs])
    slots = np.array([p[1] for p in pairs])
    u = _world_directions(sysb)
    # fast path: the compiled kernel on the whole batch
    t0 = time.perf_counter()
    engine = "auto" if B >= KERNEL_MIN_BATCH else "numba"
    keys = ("lo", "hi", "limit_lo", "limit_hi", "status")
    per_slot = {}
    heading = np.zeros((B, n))
    for j in range(n):
        i = sysb.cables_of(j)[0]
        heading[:, j] = np.arctan2(u[:, i, 1], u[:, i, 0])  # yaw: radial
        per_slot[j] = multirotor_tension_interval(
            sysb.multirotors[j], u[:, i], heading[:, j], engine=engine
        )
    fast = {k: np.array([getattr(per_slot[j], k)[b] for b, j in pairs]) for k in keys}
    t_fast = time.perf_counter() - t0
    sub = _subset(overrides, rows)
    t0 = time.perf_counter()
    n_jobs = max(1, min(int(n_jobs), len(pairs)))
    psi = heading[rows, slots]
    if n_jobs == 1:
        lp = _lp_intervals(system, sub, slots, psi, lp_xtol)
    else:
        from joblib import Parallel, delayed

        parts = np.array_split(np.arange(len(pairs)), 2 * n_jobs)
        got = Parallel(n_jobs=n_jobs)(
            delayed(_lp_intervals)(system, _subset(sub, p), slots[p], psi[p], lp_xtol)
            for p in parts
            if len(p)
        )
        lp = {k: np.concatenate([g[k] for g in got]) for k in got[0]}
    t_lp = time.perf_counter() - t0
    nan_mismatch = np.zeros(len(pairs), bool)
    diff = np.zeros(len(pairs))
    for k in ("lo", "hi"):
        x, y = fast[k], lp[k]
        nan_mismatch |= np.isnan(x) != np.isnan(y)
        both = ~np.isnan(x) & ~np.isnan(y)
        diff = np.maximum(diff, np.where(both, np.abs(x - y), 0.0))
    limit_mismatch = (fast["limit_lo"] != lp["limit_lo"]) | (fast["limit_hi"] != lp["limit_hi"])
    status_mismatch = fast["status"] != lp["status"]
    # the pipeline's intervals (the fused kernel where it applies) against the LP path too
    res = evaluate_batch(system, overrides, metrics=["tension_bounds", "limits"])
    cab = np.array([sysb.cables_of(j)[0] for j in slots])
    t_res = res.tension
    fused = {k: getattr(t_res, k)[rows, cab] for k in keys}
    f_diff = np.zeros(len(pairs))
    f_bad = np.zeros(len(pairs), bool)
    for k in ("lo", "hi"):
        x, y = fused[k], lp[k]
        f_bad |= np.isnan(x) != np.isnan(y)
        both = ~np.isnan(x) & ~np.isnan(y)
        f_diff = np.maximum(f_diff, np.where(both, np.abs(x - y), 0.0))
    for k in ("limit_lo", "limit_hi", "status"):
        f_bad |= fused[k] != lp[k]
    w = int(np.argmax(diff))
    b, j = pairs[w]
    out = {
        "n": B,
        "intervals": len(pairs),
        "empty": int(np.isnan(fast["hi"]).sum()),
        "max_abs_diff": float(diff.max()),
        "nan_mismatch": int(nan_mismatch.sum()),
        "limit_mismatch": int(limit_mismatch.sum()),
        "status_mismatch": int(status_mismatch.sum()),
        "engine": engine,
        "kernel": all(ms.thrust.closed_form and len(ms.exits) == 1 for ms in sysb.multirotors),
        "pipeline_path": res.extras.get("path"),
        "pipeline_max_abs_diff": float(f_diff.max()),
        "pipeline_mismatch": int(f_bad.sum()),
        "limits_lo": _counts(LIMITS, fast["limit_lo"]),
        "limits_hi": _counts(LIMITS, fast["limit_hi"]),
        "statuses": _counts(STATUSES, fast["status"]),
        "seconds_fast": t_fast,
        "seconds_lp": t_lp,
        "worst": {
            "design": int(b),
            "multirotor": int(j),
            "fast": [float(fast["lo"][w]), float(fast["hi"][w])],
            "lp": [float(lp["lo"][w]), float(lp["hi"][w])],
            "limits_fast": [LIMITS[fast["limit_lo"][w]], LIMITS[fast["limit_hi"][w]]],
            "limits_lp": [LIMITS[lp["limit_lo"][w]], LIMITS[lp["limit_hi"][w]]],
            "status": [STATUSES[fast["status"][w]], STATUSES[lp["status"][w]]],
            "args": _design_args(overrides, b),
        },
        "mismatches": [
            {
                "design": int(pairs[k][0]),
                "multirotor": int(pairs[k][1]),
                "fast": [float(fast["lo"][k]), float(fast["hi"][k])],
                "lp": [float(lp["lo"][k]), float(lp["hi"][k])],
            }
            for k in np.flatnonzero(nan_mismatch | limit_mismatch | status_mismatch)[:5]
        ],
    }
    return out


def _lp_statics(ms):
    return dataclasses.replace(ms, thrust=dataclasses.replace(ms.thrust, method="lp"))


def _lp_slack(s: dict[str, NDArray]) -> tuple[NDArray, NDArray]:
    """Smallest slack (N, -inf where NaN) and the code of the limit it belongs to."""
    stack = np.stack([s["hi"], s["lo"], s["tau"]], axis=-1)
    stack = np.where(np.isnan(stack), -np.inf, stack)
    code = np.array([1, 2, 3], dtype=np.int8)[np.argmin(stack, axis=-1)]
    code = np.where(s["window_empty"], np.int8(LIMITS.index("moment")), code)
    return stack.min(axis=-1), code


def _bracket_worker(
    system: dict, overrides: Mapping[str, NDArray], fast: Mapping[str, NDArray], delta: float
) -> dict[str, NDArray]:
    """LP slacks ``delta`` inside and outside every end of the fast intervals (B, n)."""
    sysb = build_system(system, overrides)
    u = _world_directions(sysb)
    B, n = sysb.size, sysb.n_multirotors
    out = {
        "ok_lo": np.ones((B, n), bool),
        "ok_hi": np.ones((B, n), bool),
        "code_lo": np.zeros((B, n), np.int8),
        "code_hi": np.zeros((B, n), np.int8),
        "hover_ok": np.ones((B, n), bool),
        "empty_ok": np.ones((B, n), bool),
    }
    start, none = LIMITS.index("tension_min"), LIMITS.index("none")
    for j in range(n):
        i = sysb.cables_of(j)[0]
        ms = _lp_statics(sysb.multirotors[j])
        psi = np.arctan2(u[:, i, 1], u[:, i, 0])
        lo, hi = fast["lo"][:, j], fast["hi"][:, j]
        at_start = fast["limit_lo"][:, j] == start
        at_end = fast["limit_hi"][:, j] == none
        empty = np.isnan(lo)
        # hi ∓ delta and t = 0 (hover) for every design ...
        pts = np.nan_to_num(np.stack([hi - delta, hi + delta, np.zeros(B)], axis=-1), nan=0.0)
        s = ms.slacks(pts, u[:, i], psi[:, None])
        g, code = _lp_slack(s)
        ok_hi = (g[:, 0] >= 0) & np.where(at_end, hi == ms.upper_search_bound(u[:, i]), g[:, 1] < 0)
        out["ok_hi"][:, j] = empty | ok_hi
        out["code_hi"][:, j] = np.where(at_end, np.int8(none), code[:, 1])
        out["hover_ok"][:, j] = (s["hi"][:, 2] >= 0) & ~s["window_empty"][:, 2]
        # ... lo ∓ delta where lo is not tension_min = 0 (the t = 0 point covers that)
        at_zero = at_start & (lo == 0.0) & (ms.tension_min == 0.0)
        out["ok_lo"][:, j] = empty | ~at_zero | (g[:, 2] >= 0)
        out["code_lo"][:, j] = np.where(at_start, np.int8(start), 0)
        rows = np.flatnonzero(~empty & ~at_zero)
        if len(rows):
            sub = _take(ms, rows)
            pts = np.stack([lo[rows] - delta, lo[rows] + delta], axis=-1)
            gl, cl = _lp_slack(sub.slacks(pts, u[rows, i], psi[rows, None]))
            st = at_start[rows]
            ok_lo = (gl[:, 1] >= 0) & np.where(st, lo[rows] == sub.tension_min, gl[:, 0] < 0)
            out["ok_lo"][rows, j] = ok_lo
            out["code_lo"][rows, j] = np.where(st, np.int8(start), cl[:, 0])
        rows = np.flatnonzero(empty)
        if len(rows):  # no sample of the fast path's grid is LP-feasible either
            sub = _take(ms, rows)
            tmin, tup = sub.tension_min, sub.upper_search_bound(u[rows, i])
            grid = tmin[:, None] + (tup - tmin)[:, None] * np.linspace(0, 1, fast["samples"])
            gg, _ = _lp_slack(sub.slacks(grid, u[rows, i], psi[rows, None]))
            out["empty_ok"][rows, j] = np.all(gg < 0, axis=1)
    return out


def tension_bracket_check(
    system: dict,
    overrides: Mapping[str, NDArray],
    *,
    delta: float = TOLERANCE,
    n_jobs: int = 1,
) -> dict[str, Any]:
    """Certify every end of the fast tension intervals with the LP thrust window.

    For each multirotor of each design, the fast interval ``[lo, hi]`` (compiled kernel)
    is checked against the slack of the numpy reference with ``ThrustModel(method='lp')``:
    feasible at ``lo + delta`` and ``hi - delta``, infeasible at ``lo - delta`` and
    ``hi + delta`` (an end at ``tension_min`` or at the search bound must equal it), so the
    LP-defined end lies within ``delta`` of the fast one.  The limit the LP finds binding
    just outside each end must be the fast path's, the LP hover check (t = 0) must agree
    with ``cannot_hover``, and an empty fast set must have no LP-feasible sample on the
    same grid.  Three LP windows per interval (five when the lower end is not 0), instead
    of about 70 for the LP interval search.

    Returns
    -------
    dict
        ``n`` designs, ``intervals``, ``ends`` certified, ``end_failures``,
        ``limit_mismatch``, ``hover_mismatch``, ``empty_failures``, up to five
        ``failures`` (design, multirotor, fast interval, arguments) and ``seconds``.
    """
    from ..model.tension import DEFAULT_SAMPLES

    t0 = time.perf_counter()
    sysb = build_system(system, overrides)
    B, n = sysb.size, sysb.n_multirotors
    if any(mode != "radial" for mode in sysb.yaw_mode) or sysb.n_cables != n:
        raise ValueError("tension cross-validation needs one cable and yaw: radial per multirotor")
    u = _world_directions(sysb)
    engine = "auto" if B >= KERNEL_MIN_BATCH else "numba"
    keys = ("lo", "hi", "limit_lo", "limit_hi", "status")
    fast = {k: np.zeros((B, n), float if k in ("lo", "hi") else np.int8) for k in keys}
    for j in range(n):
        i = sysb.cables_of(j)[0]
        psi = np.arctan2(u[:, i, 1], u[:, i, 0])
        r = multirotor_tension_interval(sysb.multirotors[j], u[:, i], psi, engine=engine)
        for k in keys:
            fast[k][:, j] = getattr(r, k)
    n_jobs = max(1, min(int(n_jobs), B))
    parts = [p for p in np.array_split(np.arange(B), 2 * n_jobs if n_jobs > 1 else 1) if len(p)]

    def args(p):
        f = {k: v[p] for k, v in fast.items()}
        f["samples"] = DEFAULT_SAMPLES
        return system, _subset(overrides, p), f, delta

    if n_jobs == 1:
        got = [_bracket_worker(*args(p)) for p in parts]
    else:
        from joblib import Parallel, delayed

        got = Parallel(n_jobs=n_jobs)(delayed(_bracket_worker)(*args(p)) for p in parts)
    lp = {k: np.concatenate([g[k] for g in got]) for k in got[0]}
    empty = np.isnan(fast["lo"])
    end_fail = ~(lp["ok_lo"] & lp["ok_hi"])
    limit_bad = ~empty & ((lp["code_lo"] != fast["limit_lo"]) | (lp["code_hi"] != fast["limit_hi"]))
    hover_bad = (fast["status"] == STATUSES.index("cannot_hover")) == lp["hover_ok"]
    empty_bad = ~lp["empty_ok"]
    bad = end_fail | limit_bad | hover_bad | empty_bad
    failures: list[dict[str, Any]] = []
    for b, j in zip(*np.nonzero(bad), strict=True):
        if len(failures) == 5:
            break
        failures.append(
            {
                "design": int(b),
                "multirotor": int(j),
                "fast": [float(fast["lo"][b, j]), float(fast["hi"][b, j])],
                "limits_fast": [LIMITS[fast["limit_lo"][b, j]], LIMITS[fast["limit_hi"][b, j]]],
                "limits_lp": [LIMITS[lp["code_lo"][b, j]], LIMITS[lp["code_hi"][b, j]]],
                "args": _design_args(overrides, int(b)),
            }
        )
    return {
        "n": B,
        "intervals": B * n,
        "ends": int(2 * np.sum(~empty)),
        "empty": int(empty.sum()),
        "delta": delta,
        "end_failures": int(end_fail.sum()),
        "limit_mismatch": int(limit_bad.sum()),
        "hover_mismatch": int(hover_bad.sum()),
        "empty_failures": int(empty_bad.sum()),
        "limits_lo": _counts(LIMITS, fast["limit_lo"].ravel()),
        "limits_hi": _counts(LIMITS, fast["limit_hi"].ravel()),
        "failures": failures,
        "seconds": time.perf_counter() - t0,
    }


# --------------------------------------------------------------------------------------
# both, and a printed summary
# --------------------------------------------------------------------------------------
def crossvalidate(
    n_designs: int = 10_000,
    seed: int = 0,
    *,
    n_tension: int = 300,
    n_tension_full: int | None = None,
    n_rigid: int = 100,
    multirotors: str = "one",
    n_jobs: int | None = None,
    lp_xtol: float = 1e-12,
) -> dict[str, Any]:
    """Run the γ and tension cross-validations on seeded random designs.

    Parameters
    ----------
    n_designs : int
        Table II variants for the γ check: half without, half with a box of external forces.
    seed : int
    n_tension : int
        Designs (the first of the γ batch without external forces) whose every tension
        interval end is certified by the LP (:func:`tension_bracket_check`).
    n_tension_full : int, optional
        Designs (the first ones) also run through the whole LP interval search
        (:func:`tension_crossvalidation`: about 0.3 s of CPU per interval); default
        ``min(60, n_tension)``.
    n_rigid : int
        Extra 6-DOF rigid-body designs for the γ check (6-D qhull, about 5 ms each).
    multirotors : {'all', 'one'}
        For the LP interval search: every multirotor of a design, or multirotor ``b mod 3``.
    n_jobs : int, optional
        Processes for the LP path (default: up to 2).
    lp_xtol : float
        Bisection tolerance of the LP interval search (see :func:`tension_crossvalidation`).

    Returns
    -------
    dict
        ``margin`` (list of :func:`margin_crossvalidation` results), ``bracket``
        (:func:`tension_bracket_check`), ``tension`` (:func:`tension_crossvalidation`),
        ``max_abs_dgamma``, ``max_abs_dt`` (N, LP interval search), ``tension_ok`` and
        ``seconds``.
    """
    t0 = time.perf_counter()
    n_jobs = min(2, os.cpu_count() or 1) if n_jobs is None else n_jobs
    half = n_designs // 2
    plain = random_table2_designs(n_designs - half, seed)
    boxed = random_table2_designs(half, seed + 1, external=True)
    margins = [margin_crossvalidation(*plain, label="table2")]
    if half:
        margins.append(margin_crossvalidation(*boxed, label="table2+external box"))
    if n_rigid:
        margins.append(
            margin_crossvalidation(*random_rigid_designs(n_rigid, seed + 2), label="rigid")
        )
    system, ov = plain
    bracket = tension = None
    if n_tension:
        k = min(n_tension, n_designs - half)
        bracket = tension_bracket_check(system, _subset(ov, slice(0, k)), n_jobs=n_jobs)
    if n_tension_full is None:
        n_tension_full = min(60, n_tension)
    if n_tension_full:
        k = min(n_tension_full, n_designs - half)
        tension = tension_crossvalidation(
            system,
            _subset(ov, slice(0, k)),
            multirotors=multirotors,
            n_jobs=n_jobs,
            lp_xtol=lp_xtol,
        )
    ok = True
    if bracket is not None:
        ok &= not any(bracket[k] for k in _BRACKET_FAILURES)
    if tension is not None:
        ok &= tension["max_abs_diff"] <= TOLERANCE and not any(
            tension[k] for k in ("nan_mismatch", "limit_mismatch", "status_mismatch")
        )
        ok &= tension["pipeline_max_abs_diff"] <= TOLERANCE and not tension["pipeline_mismatch"]
    return {
        "seed": seed,
        "margin": margins,
        "bracket": bracket,
        "tension": tension,
        "max_abs_dgamma": max(m["max_abs_diff"] for m in margins),
        "max_abs_dt": None if tension is None else tension["max_abs_diff"],
        "tension_ok": bool(ok),
        "tolerance": TOLERANCE,
        "seconds": time.perf_counter() - t0,
    }


_BRACKET_FAILURES = ("end_failures", "limit_mismatch", "hover_mismatch", "empty_failures")


def format_summary(result: Mapping[str, Any]) -> str:
    """A few lines saying the largest disagreements and where they occur."""
    lines = [f"cross-validation (seed {result['seed']}, tolerance {result['tolerance']:.0e} N)"]
    for m in result["margin"]:
        k = m["kinds"]
        lines.append(
            f"  γ fast vs qhull/BVLS [{m['label']}]: {m['compared']}/{m['n']} designs "
            f"({k['inside']} inside, {k['outside']} outside, {k['flat']} flat), "
            f"max |Δγ| = {m['max_abs_diff']:.2e} N"
        )
        if m["worst"] is not None:
            w = m["worst"]
            lines.append(
                f"    worst: design {w['index']} ({w['kind']}) γ = {w['gamma_fast']:.12g} vs "
                f"{w['gamma_reference']:.12g}"
            )
    br = result.get("bracket")
    if br is not None:
        fails = ", ".join(f"{br[k]} {k.replace('_', ' ')}" for k in _BRACKET_FAILURES)
        lines.append(
            f"  tension ends (kernel) certified by the LP within ±{br['delta']:.0e} N: "
            f"{br['ends']} ends of {br['intervals']} intervals ({br['n']} designs, "
            f"{br['empty']} empty sets): {fails}"
        )
    t = result.get("tension")
    if t is not None:
        lines.append(
            f"  tension fast (kernel) vs LP interval search: {t['intervals']} intervals of "
            f"{t['n']} designs, max |Δt| = {t['max_abs_diff']:.2e} N, {t['nan_mismatch']} "
            f"empty-set, {t['limit_mismatch']} limit, {t['status_mismatch']} status mismatches"
        )
        w = t["worst"]
        lines.append(
            f"    worst: design {w['design']} multirotor {w['multirotor']}: "
            f"[{w['fast'][0]:.12g}, {w['fast'][1]:.12g}] vs [{w['lp'][0]:.12g}, {w['lp'][1]:.12g}]"
        )
        lines.append(
            f"  tension of the pipeline ({t['pipeline_path']} path) vs LP: max |Δt| = "
            f"{t['pipeline_max_abs_diff']:.2e} N, {t['pipeline_mismatch']} mismatches "
            "(empty set, limit or status)"
        )
    lines.append(f"  {result['seconds']:.1f} s")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m vacts_design.validation.crossval [--designs N] [--tension N] [--seed S]``."""
    ap = argparse.ArgumentParser(
        prog="python -m vacts_design.validation.crossval", description=__doc__
    )
    ap.add_argument("--designs", type=int, default=10_000)
    ap.add_argument("--tension", type=int, default=300, help="designs LP-certified at the ends")
    ap.add_argument(
        "--tension-full", type=int, default=None, help="designs through the LP interval search"
    )
    ap.add_argument("--rigid", type=int, default=100)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--jobs", type=int, default=None)
    ap.add_argument(
        "--all-multirotors", action="store_true", help="LP-check every multirotor of a design"
    )
    a = ap.parse_args(argv)
    result = crossvalidate(
        a.designs,
        a.seed,
        n_tension=a.tension,
        n_tension_full=a.tension_full,
        n_rigid=a.rigid,
        multirotors="all" if a.all_multirotors else "one",
        n_jobs=a.jobs,
    )
    print(format_summary(result))
    ok = result["max_abs_dgamma"] <= TOLERANCE and result["tension_ok"]
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
