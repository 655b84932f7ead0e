"""The whole pipeline for a batch of designs: propellers → thrust → tension → wrench → γ.

:func:`evaluate_batch` is the batched core used by the CLI and the study runner;
:func:`evaluate_point` is its one-design wrapper.  Results keep their units: tensions and
γ in N, thrust in N, manipulability dimensionless (eqs. 34-35; lengths in m).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..base.coded import Coded
from ..base.errors import ConfigError
from .formation import GEOMETRY_METRICS, FormationResult, formation_geometry
from .geometry import cable_direction
from .kinematics import manipulability as _manipulability
from .margin import MarginBatch, MarginResult, _each, capacity_margin, facet_cables
from .system import SystemBatch, build_system
from .tension import (
    DEFAULT_SAMPLES,
    LIMITS,
    STATUSES,
    TensionResult,
    optimal_heading,
    pair_tension_polygon,
    tension_intervals,
)
from .wrench import _is_identity, required_wrench_set, wrench_matrix, zonotope_volume

__all__ = [
    "DEFAULT_METRICS",
    "DESIGN_STATUSES",
    "METRICS",
    "REASONS",
    "BatchResult",
    "Coded",
    "evaluate_batch",
    "evaluate_point",
    "warmup",
]

#: Metrics a study can record (see :meth:`BatchResult.columns`).
METRICS = (
    "capacity_margin",
    "tension_bounds",
    "thrust_windows",
    "limits",
    "manipulability",
    "reciprocal_manipulability",
    "wrench_volume",
    "geometry",
)

#: What :func:`evaluate_batch` computes when the caller does not say: the four spaces and
#: γ, never the metrics that cost extra (manipulability: a determinant per design; the
#: wrench-set volume).  Ask for them by name, or pass :data:`METRICS`.
DEFAULT_METRICS = ("capacity_margin", "tension_bounds", "thrust_windows", "limits")

#: Reason templates, indexed by ``reason_code``; ``{k}`` is ``reason_index`` (1-based).
REASONS = (
    "",
    "error: non-finite input or result",
    "infeasible: multirotor {k} cannot hover (its weight exceeds its thrust window)",
    "infeasible: multirotor {k} cannot produce the moment",
    "infeasible: no feasible tension for cable {k}",
    "infeasible: task wrench outside the available wrench set",
    "infeasible: the available wrench set is flat (rank-deficient W, no interior)",
    "error: capacity margin could not be computed",
)


#: Design statuses (``BatchResult.status``).  ``excluded``: the design breaks a constraint
#: (it does not fit its environment, SPEC §5, or a study's ``constraints``); its numbers are
#: kept and its reason says which.
DESIGN_STATUSES = ("ok", "infeasible", "excluded", "error")


@dataclass(frozen=True)
class BatchResult:
    """Results of :func:`evaluate_batch` for B designs of one architecture.

    Attributes
    ----------
    capacity_margin : ndarray, shape (B,)
        γ in N (NaN only where ``status`` is not ``ok``/``infeasible`` with a number).
    feasible : ndarray of bool, shape (B,)
        γ ≥ 0 with a full-dimensional available wrench set.
    status : ndarray of str, shape (B,)
        ``ok`` | ``infeasible`` | ``error``.
    reason_code, reason_index : ndarray of int, shape (B,)
        Index into :data:`REASONS` and the multirotor / cable it names (1-based, 0 if none).
    tension : TensionResult
    margin : MarginResult
    manipulability : ndarray, shape (B,) or None
    wrench_volume : ndarray, shape (B,) or None
    """

    system: SystemBatch
    architecture: str
    capacity_margin: NDArray[np.float64]
    feasible: NDArray[np.bool_]
    status: NDArray[np.str_]
    reason_code: NDArray[np.int8]
    reason_index: NDArray[np.int16]
    tension: TensionResult
    margin: MarginBatch
    W: NDArray[np.float64]
    required: NDArray[np.float64]
    manipulability: NDArray[np.float64] | None = None
    wrench_volume: NDArray[np.float64] | None = None
    extras: dict[str, Any] = field(default_factory=dict)
    #: the formation and its room (SPEC §5): with the ``geometry`` metric or an environment
    geometry: FormationResult | None = None
    #: why each design is excluded ('' when it is not), or None when none can be
    exclusion: Coded | None = None

    @property
    def size(self) -> int:
        return int(self.capacity_margin.shape[0])

    def reasons(self) -> NDArray[np.object_]:
        """The one-line reason of every design ('' when ok)."""
        return np.asarray(self._reasons_coded())

    def _reasons_coded(self) -> Coded:
        key = self.reason_code.astype(np.int64) * 100000 + self.reason_index
        if key.size and np.all(key == key[0]):  # one reason for the whole batch
            uniq, inv = key[:1], np.zeros(key.shape, dtype=np.intp)
        else:
            uniq, inv = np.unique(key, return_inverse=True)
        texts = [REASONS[int(u) // 100000].format(k=int(u) % 100000) for u in uniq]
        codes = inv.ravel().astype(np.intp)
        split = self.tension.status == STATUSES.index("split")
        if np.any(split):
            extra: dict[str, int] = {}
            for b in np.flatnonzero(split.any(axis=1)):
                cab = ", ".join(str(i + 1) for i in np.flatnonzero(split[b]))
                note = (
                    f"warning: tension set of cable {cab} is not one interval; "
                    "γ uses its first piece"
                )
                base = texts[codes[b]]
                text = f"{base}; {note}" if base else note
                if text not in extra:
                    extra[text] = len(texts)
                    texts.append(text)
                codes[b] = extra[text]
        if self.exclusion is not None and np.any(self.exclusion.codes != 0):
            return _with_exclusions(codes, texts, self.exclusion)
        return Coded(codes, np.array(texts, dtype=object))

    def limit_names(self, which: str = "hi") -> NDArray[np.object_]:
        """Names (:data:`LIMITS`) of the binding limit per cable, shape (B, m)."""
        codes = self.tension.limit_hi if which == "hi" else self.tension.limit_lo
        return np.asarray(LIMITS, dtype=object)[codes]

    def columns(
        self, metrics: Iterable[str] = METRICS, *, coded: bool = False
    ) -> dict[str, NDArray | Coded]:
        """Tidy columns (one entry per design) for the chosen metrics, with units in names.

        Text columns are object arrays of str, or :class:`Coded` with ``coded=True``.
        """
        metrics = set(metrics)
        n = self.size

        def text(codes, labels):
            c = Coded(np.asarray(codes, dtype=np.intp), np.asarray(labels, dtype=object))
            return c if coded else np.asarray(c)

        statuses = np.array(sorted(DESIGN_STATUSES))  # searchsorted needs them sorted
        cols: dict[str, NDArray | Coded] = {
            "architecture": text(np.zeros(n, np.intp), [self.architecture]),
            "status": text(np.searchsorted(statuses, self.status), statuses),
            "reason": self._reasons_coded() if coded else self.reasons(),
            "feasible": self.feasible,
        }
        if "capacity_margin" in metrics:
            cols["capacity_margin_N"] = self.capacity_margin
            cols["binding_facet"] = self.margin.facet.astype(np.int64)
        m = self.system.n_cables
        if "tension_bounds" in metrics:
            for i in range(m):
                cols[f"tension_min_N[{i}]"] = self.tension.lo[:, i]
                cols[f"tension_max_N[{i}]"] = self.tension.hi[:, i]
        if "limits" in metrics:
            for i in range(m):
                cols[f"limit_hi[{i}]"] = text(self.tension.limit_hi[:, i], LIMITS)
                cols[f"limit_lo[{i}]"] = text(self.tension.limit_lo[:, i], LIMITS)
        if "thrust_windows" in metrics:
            for j in range(self.system.n_multirotors):
                cols[f"thrust_window_min_N[{j}]"] = self.tension.thrust_window[:, j, 0]
                cols[f"thrust_window_max_N[{j}]"] = self.tension.thrust_window[:, j, 1]
                cols[f"thrust_N[{j}]"] = self.tension.thrust[:, j]
        if "manipulability" in metrics and self.manipulability is not None:
            cols["manipulability"] = self.manipulability
        if "reciprocal_manipulability" in metrics and self.manipulability is not None:
            with np.errstate(divide="ignore"):
                cols["reciprocal_manipulability"] = 1.0 / self.manipulability
        if "wrench_volume" in metrics and self.wrench_volume is not None:
            unit = "N3" if self.system.dim == 3 else "N6"
            cols[f"wrench_volume_{unit}"] = self.wrench_volume
        if "geometry" in metrics and self.geometry is not None:
            for name in GEOMETRY_METRICS:
                cols[name if name == "fits" else f"{name}_m"] = self.geometry.metric(name)
        return cols

    def _propellers(self, b: int, j: int) -> list[float] | None:
        """Propeller thrusts (eq. 29) of multirotor j at its cable's upper tension bound.

        At ``‖f_j‖ = fz`` the closed form gives ``f_p = fz b + A m`` (four propellers);
        other layouts and two-cable multirotors give None.
        """
        from .tension import _take

        sysb = self.system
        mine = sysb.cables_of(j)
        ms = sysb.multirotors[j]
        hi = self.tension.hi[b, mine[0]] if len(mine) == 1 else np.nan
        if len(mine) != 1 or not ms.thrust.closed_form or not np.isfinite(hi):
            return None
        one = _take(ms, np.array([b]))
        u = cable_direction(sysb.azimuth[b, mine[0]], sysb.inclination[b, mine[0]])
        u = (sysb.payload_rotation[b] @ u)[None]
        s = one.slacks(np.array([hi]), u, self.tension.heading[b : b + 1, j])
        factors = one.thrust.factors
        assert factors is not None  # one design of ms, whose thrust is closed_form
        bvec, A = factors
        f_p = bvec[0] * s["thrust"][0] + A[0] @ s["moment"][0]
        return [float(x) for x in f_p]

    def point(self, b: int = 0) -> dict[str, Any]:
        """JSON-ready summary of design ``b`` (what ``vacts point --json`` prints)."""
        sysb = self.system
        t = self.tension

        def num(x):
            x = float(x)
            return x if np.isfinite(x) else None

        cables = []
        for i in range(sysb.n_cables):
            cables.append(
                {
                    "index": i,
                    "quadrotor": sysb.cable_quadrotor[i],
                    "tension_bounds_N": [num(t.lo[b, i]), num(t.hi[b, i])],
                    "limit_lo": LIMITS[t.limit_lo[b, i]],
                    "limit_hi": LIMITS[t.limit_hi[b, i]],
                    "status": STATUSES[t.status[b, i]],
                    "pieces": int(t.pieces[b, i]),
                }
            )
        quads = []
        for j in range(sysb.n_multirotors):
            quads.append(
                {
                    "index": j,
                    "mass_kg": num(sysb.multirotor_mass[b, j]),
                    "heading_deg": num(np.rad2deg(t.heading[b, j])),
                    "yaw": sysb.yaw_mode[j],
                    "hover_thrust_window_N": [num(v) for v in t.hover_window[b, j]],
                    "thrust_window_at_max_tension_N": [num(v) for v in t.thrust_window[b, j]],
                    "thrust_at_max_tension_N": num(t.thrust[b, j]),
                    "propeller_thrusts_at_max_tension_N": self._propellers(b, j),
                }
            )
        facet = int(self.margin.facet[b])
        out = {
            "architecture": self.architecture,
            "capacity_margin": num(self.capacity_margin[b]),
            "capacity_margin_unit": "N",
            "feasible": bool(self.feasible[b]),
            "status": str(self.status[b]),
            "reason": str(self.reasons()[b]),
            "tension_bounds": [c["tension_bounds_N"] for c in cables],
            "tension_unit": "N",
            "limits": [c["limit_hi"] for c in cables],
            "limits_lo": [c["limit_lo"] for c in cables],
            "binding_facet": (None if t.polygons else _facet_dict(sysb.dim, sysb.n_cables, facet)),
            "binding_vertex": int(self.margin.vertex[b]),
            "manipulability": None if self.manipulability is None else num(self.manipulability[b]),
            "wrench_volume": None if self.wrench_volume is None else num(self.wrench_volume[b]),
            "cables": cables,
            "quadrotors": quads,
            "required_wrench": self.required[b].tolist(),
        }
        if self.geometry is not None:
            out["geometry"] = _geometry_dict(self.geometry, b, self.system.has_environment)
        return out


def _geometry_dict(g: FormationResult, b: int, environment: bool) -> dict[str, Any]:
    """The formation of design ``b`` (SPEC §5) for :meth:`BatchResult.point`."""

    def num(x) -> float | None:
        x = float(x)
        return x if np.isfinite(x) else None

    out: dict[str, Any] = {
        "environment": environment,
        **{k: num(g.metric(k)[b]) for k in GEOMETRY_METRICS if k != "fits"},
        "fits": bool(g.fits[b]),
        "fit_violation": num(g.fit_violation[b]),
        "exclusion": str(np.asarray(g.exclusion)[b]),
        "unit": "m",
        "payload_position": [float(v) for v in g.payload[b]],
        "cable_ends": g.cable_end[b].tolist(),
        "multirotor_centres": g.centre[b].tolist(),
        "multirotor_radii": g.radius[b].tolist(),
    }
    return out


def _with_exclusions(codes: NDArray, texts: list[str], exclusion: Coded) -> Coded:
    """Reasons with the exclusion first: ``excluded: ...`` (``; `` and the design's own
    reason when it has one)."""
    n_ex = len(exclusion.labels)
    key = codes.astype(np.int64) * n_ex + exclusion.codes
    uniq, inv = np.unique(key, return_inverse=True)
    out = []
    for u in uniq.tolist():
        base, ex = texts[u // n_ex], str(exclusion.labels[u % n_ex])
        out.append("; ".join(t for t in (ex, base) if t))
    return Coded(inv.ravel().astype(np.intp), np.array(out, dtype=object))


def _facet_dict(d: int, m: int, facet: int) -> dict[str, Any] | None:
    if facet < 0:
        return None
    cables, sign = facet_cables(d, m, facet)
    return {
        "index": facet,
        "cables": [int(c) for c in np.atleast_1d(cables)],
        "side": "positive" if int(sign) > 0 else "negative",
    }


def _headings(sysb: SystemBatch, j: int, u_world: NDArray, ms) -> NDArray:
    mode = sysb.yaw_mode[j]
    if mode == "fixed":
        return sysb.yaw_angle[:, j]
    if mode == "optimal":
        return optimal_heading(ms, u_world)
    return np.arctan2(u_world[:, 1], u_world[:, 0])


def tension_space(
    sysb: SystemBatch,
    u_world: NDArray,
    samples: int = DEFAULT_SAMPLES,
    source: str = "<system>",
) -> TensionResult:
    """Tension interval of every cable of the batch (SPEC §2), shape (B, m).

    Parameters
    ----------
    sysb : SystemBatch
    u_world : ndarray, shape (B, m, 3)
        World cable directions (payload → multirotor).
    samples : int
        Sampling points per interval search (see
        :func:`~vacts_design.model.tension.feasible_interval`).
    """
    B, m, n = sysb.size, sysb.n_cables, sysb.n_multirotors
    lo = np.full((B, m), np.nan)
    hi = np.full((B, m), np.nan)
    limit_lo = np.zeros((B, m), np.int8)
    limit_hi = np.zeros((B, m), np.int8)
    status = np.zeros((B, m), np.int8)
    pieces = np.zeros((B, m), np.int64)
    window = np.full((B, n, 2), np.nan)
    thrust = np.full((B, n), np.nan)
    hover = np.full((B, n, 2), np.nan)
    heading = np.zeros((B, n))
    polygons: dict[int, NDArray] = {}
    singles: list[int] = []
    for j, ms in enumerate(sysb.multirotors):
        mine = sysb.cables_of(j)
        if len(mine) == 2:
            acc: dict[str, NDArray | dict[int, NDArray]] = dict(
                lo=lo, hi=hi, limit_lo=limit_lo, limit_hi=limit_hi, status=status
            )
            acc.update(pieces=pieces, hover=hover, heading=heading, polygons=polygons)
            _pair(sysb, j, ms, mine, u_world, samples, acc, source)
        else:
            singles.append(j)
    # every single-cable multirotor in one call: one compiled pass over the designs, in
    # which identical problems of a design (symmetric systems) are solved once
    R = sysb.payload_rotation
    z_only = bool(np.all(R[:, 2, 2] == 1.0) and np.all(R[:, 2, :2] == 0.0))
    z_only = z_only and bool(np.all(R[:, :2, 2] == 0.0))
    cab = [sysb.cables_of(j)[0] for j in singles]
    psis = [
        _headings(sysb, j, u_world[:, i], sysb.multirotors[j])
        for j, i in zip(singles, cab, strict=True)
    ]
    framed: list[NDArray | None] = []
    made: list[tuple[NDArray, NDArray]] = []  # (inclinations, direction): equal cables share
    for j, i in zip(singles, cab, strict=True):
        if sysb.yaw_mode[j] == "radial" and z_only:
            th = sysb.inclination[:, i]  # the radial heading frame, exactly
            same = next((f for t, f in made if np.array_equal(t, th)), None)
            if same is None:
                same = np.stack([np.abs(np.sin(th)), np.zeros(B), np.cos(th)], axis=-1)
                made.append((th, same))
            framed.append(same)
        else:
            framed.append(None)
    results = tension_intervals(
        [sysb.multirotors[j] for j in singles],
        [u_world[:, i] for i in cab],
        psis,
        samples=samples,
        framed=framed,
    )
    for j, i, psi, r in zip(singles, cab, psis, results, strict=True):
        lo[:, i], hi[:, i] = r.lo, r.hi
        limit_lo[:, i], limit_hi[:, i] = r.limit_lo, r.limit_hi
        status[:, i], pieces[:, i] = r.status, r.pieces
        window[:, j], thrust[:, j], hover[:, j] = r.window, r.thrust, r.hover_window
        heading[:, j] = psi
    return TensionResult(
        lo, hi, limit_lo, limit_hi, status, pieces, window, thrust, hover, heading, polygons
    )


#: Rays per two-cable tension polygon (inner approximation; see pair_tension_polygon).
PAIR_DIRECTIONS = 7


def _pair(sysb, j, ms, mine, u_world, samples, out, source) -> None:
    """Tension set of multirotor j carrying two cables (s_j = 2): a polygon (SPEC §1)."""
    i1, i2 = mine
    u1, u2 = u_world[:, i1], u_world[:, i2]
    mode = sysb.yaw_mode[j]
    if mode == "optimal":
        raise ConfigError(
            source,
            f"quadrotors[{j}].yaw",
            "radial or a fixed heading for a multirotor carrying two cables "
            "('optimal' maximises a single cable's tension bound)",
            "optimal",
        )
    if mode == "fixed":
        psi = sysb.yaw_angle[:, j]
    else:
        mean = u1 + u2
        psi = np.arctan2(mean[:, 1], mean[:, 0])
    pts, empty, split = pair_tension_polygon(
        ms, u1, u2, psi, directions=PAIR_DIRECTIONS, samples=samples
    )
    with np.errstate(invalid="ignore"):
        for k, i in enumerate(mine):
            out["lo"][:, i] = np.where(empty, np.nan, np.nanmin(pts[..., k], axis=1))
            out["hi"][:, i] = np.where(empty, np.nan, np.nanmax(pts[..., k], axis=1))
    zero = np.zeros(sysb.size)
    s0 = ms.slacks_multi([zero, zero], [u1, u2], psi)
    hover_ok = (s0["hi"] >= 0) & ~s0["window_empty"]
    st = np.where(split, STATUSES.index("split"), 0)
    st = np.where(empty, STATUSES.index("empty"), st)
    st = np.where(~hover_ok, STATUSES.index("cannot_hover"), st)
    code = np.where(empty, LIMITS.index("empty"), LIMITS.index("none"))
    for i in mine:
        out["status"][:, i] = st
        out["pieces"][:, i] = np.where(empty, 0, np.where(split, 2, 1))
        out["limit_lo"][:, i] = code
        out["limit_hi"][:, i] = code
    out["hover"][:, j] = np.stack([s0["fz_min"], s0["fz_max"]], axis=-1)
    out["heading"][:, j] = psi
    out["polygons"][j] = pts


def evaluate_batch(
    system: dict | SystemBatch,
    overrides: Mapping[str, ArrayLike] | None = None,
    *,
    size: int | None = None,
    architecture: str | None = None,
    metrics: Sequence[str] = DEFAULT_METRICS,
    source: str = "<system>",
    samples: int = DEFAULT_SAMPLES,
) -> BatchResult:
    """Evaluate B designs: tension intervals, capacity margin, manipulability.

    Parameters
    ----------
    system : dict or SystemBatch
        A system config (validated) or an already built batch.
    overrides : mapping, optional
        Key path → per-design values (see :func:`vacts_design.model.system.build_system`).
    size : int, optional
        Number of designs when no override gives it.
    architecture : {'acts', 'vacts'}, optional
        Evaluate this architecture instead of the config's.
    metrics : sequence of str
        Which metrics to compute (default :data:`DEFAULT_METRICS`: not manipulability nor
        wrench volume, which cost extra; :data:`METRICS` for all of them).
    source : str
        File name for error messages.
    samples : int
        Sampling points of the tension-interval search.
    """
    if isinstance(system, SystemBatch):
        sysb = system
    else:
        sysb = build_system(system, overrides, size=size, architecture=architecture, source=source)
    B = sysb.size
    u_payload = cable_direction(sysb.azimuth, sysb.inclination)  # (B, m, 3)
    R_p = sysb.payload_rotation
    u_world = u_payload if _is_identity(R_p) else np.einsum("bij,bmj->bmi", R_p, u_payload)
    tension = tension_space(sysb, u_world, samples=samples, source=source)
    if sysb.dim == 3:
        W = wrench_matrix(u_payload, None, sysb.payload_rotation)
        required = required_wrench_set(*_weight(sysb), None, None, sysb.external, dim=3)
    else:
        att: NDArray[np.float64] | None = sysb.attachments[:, list(sysb.cable_attachment)]
        W = wrench_matrix(u_payload, att, sysb.payload_rotation)
        required = required_wrench_set(
            *_weight(sysb),
            sysb.payload_com,
            sysb.payload_rotation,
            sysb.external,
            dim=6,
        )
    lo = np.where(np.isnan(tension.lo), 0.0, tension.lo)
    hi = np.where(np.isnan(tension.hi), 0.0, tension.hi)
    tension_error = ~_each(tension.status != STATUSES.index("error"))
    tension_ok = _each(~np.isnan(tension.lo)) & ~tension_error
    if tension.polygons:
        margin = _polytope_margin(sysb, W, tension, required)
    else:
        margin = capacity_margin(W, lo, hi, required, moment_scale=sysb.moment_scale)
    gamma = np.where(tension_ok, margin.gamma, np.nan)

    code = np.zeros(B, np.int8)
    index = np.zeros(B, np.int16)

    def mark(mask, c, k=0):
        nonlocal code, index
        if not mask.any():
            return
        new = mask & (code == 0)
        code = np.where(new, np.int8(c), code)
        index = np.where(new, np.int16(k), index)

    mark(~_each(np.isfinite(W)), 1)
    mark(tension_error, 1)
    for j in range(sysb.n_multirotors):
        i = sysb.cables_of(j)[0]
        st = tension.status[:, i]
        moment_bad = tension.limit_lo[:, i] == LIMITS.index("moment")
        hover_bad = st == STATUSES.index("cannot_hover")
        mark(
            hover_bad
            & ~np.isnan(tension.hover_window[:, j, 0])
            & (tension.hover_window[:, j, 0] > tension.hover_window[:, j, 1]),
            3,
            j + 1,
        )
        mark(hover_bad, 2, j + 1)
        mark((st == STATUSES.index("empty")) & moment_bad, 3, j + 1)
    for i in range(sysb.n_cables):
        mark(tension.status[:, i] == STATUSES.index("empty"), 4, i + 1)
    margin_error = np.asarray(margin.status) == "error"
    mark(tension_ok & margin_error, 7)
    mark(tension_ok & margin.flat & ~margin_error, 6)
    mark(tension_ok & (gamma < 0), 5)
    cannot_hover = ~_each(tension.status != STATUSES.index("cannot_hover"))
    gamma = np.where(cannot_hover | tension_error, np.nan, gamma)
    feasible = (code == 0) & np.isfinite(gamma) & (gamma >= 0)
    status = np.where(feasible, "ok", "infeasible").astype("<U10")
    status = np.where((code == 1) | (code == 7), "error", status)

    manip = None
    if "manipulability" in metrics or "reciprocal_manipulability" in metrics:
        att = None
        if sysb.dim == 6:
            att = sysb.attachments[:, list(sysb.cable_attachment)]
        manip = _manipulability(
            sysb.azimuth,
            sysb.inclination,
            sysb.length,
            sysb.cable_quadrotor,
            sysb.n_multirotors,
            architecture=sysb.architecture,
            attachments=att,
            R_p=sysb.payload_rotation if sysb.dim == 6 else None,
        )
    volume = None
    if "wrench_volume" in metrics:
        volume = np.where(tension_ok, zonotope_volume(W, lo, hi), np.nan)
    geometry = exclusion = None
    if "geometry" in metrics or sysb.has_environment:
        geometry = formation_geometry(sysb, u_payload, tension.heading)
    if sysb.has_environment and geometry is not None:  # SPEC §5: fits is a constraint
        exclusion = geometry.exclusion
        status = np.where(~geometry.fits & (status != "error"), "excluded", status)
    return BatchResult(
        system=sysb,
        architecture=sysb.architecture,
        capacity_margin=gamma,
        feasible=feasible,
        status=status,
        reason_code=code,
        reason_index=index,
        tension=tension,
        margin=margin,
        W=W,
        required=required,
        manipulability=manip,
        wrench_volume=volume,
        geometry=geometry,
        exclusion=exclusion,
    )


def _polytope_margin(sysb: SystemBatch, W, tension: TensionResult, required) -> MarginBatch:
    """γ when some multirotor carries two cables: W_a is a general polytope (qhull path)."""
    from .polytope_margin import convex_polygon, polytope_margin

    B = sysb.size
    scale = np.ones((B, sysb.dim))
    if sysb.dim == 6:
        scale[:, 3:] = 1.0 / sysb.moment_scale[:, None]
    Ws = W * scale[:, :, None]
    req = required * scale[:, None, :]
    gamma = np.full(B, np.nan)
    flat = np.zeros(B, bool)
    facet = np.full(B, -1)
    vertex = np.full(B, -1)
    status = np.full(B, "infeasible", dtype=object)
    reason = np.full(B, "", dtype=object)
    for b in range(B):
        if np.isnan(tension.lo[b]).any() or not np.isfinite(Ws[b]).all():
            reason[b] = "empty tension set" if np.isnan(tension.lo[b]).any() else "non-finite"
            status[b] = "infeasible" if reason[b] == "empty tension set" else "error"
            continue
        parts = []
        for j in range(sysb.n_multirotors):
            mine = sysb.cables_of(j)
            if j in tension.polygons:
                pts = tension.polygons[j][b]
                pts = convex_polygon(pts[~np.isnan(pts).any(axis=1)])
                parts.append(pts @ Ws[b][:, mine].T)
            else:
                i = mine[0]
                ends = np.array([[tension.lo[b, i]], [tension.hi[b, i]]])
                parts.append(ends * Ws[b][:, i][None, :])
        g, fl, f, v = polytope_margin(parts, req[b])
        gamma[b], flat[b], facet[b], vertex[b] = g, fl, f, v
        status[b] = "ok" if (g >= 0 and not fl) else "infeasible"
    return MarginResult(
        gamma=gamma,
        inside=gamma >= 0,
        facet=facet,
        vertex=vertex,
        flat=flat,
        status=status,
        reason=reason,
    )


def _weight(sysb: SystemBatch) -> tuple[NDArray, float]:
    """(mass, gravity) for :func:`required_wrench_set`, which takes one gravity per call."""
    g = sysb.gravity
    if np.all(g == g[0]):
        return sysb.payload_mass, float(g[0])
    return sysb.payload_mass * g, 1.0  # only the weight m_p·g enters the required wrench


def evaluate_point(
    system: dict,
    overrides: Mapping[str, Any] | None = None,
    *,
    architecture: str | None = None,
    source: str = "<system>",
) -> BatchResult:
    """Evaluate one design: :func:`evaluate_batch` with a batch of one.

    ``overrides`` here map key paths to single values (``{'cables[*].inclination': 45}``).
    """
    ov = {
        k: np.asarray([v], dtype=object if isinstance(v, str) else float)
        for k, v in (overrides or {}).items()
    }
    return evaluate_batch(
        system, ov, size=1, architecture=architecture, metrics=METRICS, source=source
    )


#: The Table II VACTS (three quadrotors, 2 cm drum winches, 1 kg point mass) that
#: :func:`warmup` evaluates.
_WARMUP_SYSTEM: dict[str, Any] = {
    "architecture": "vacts",
    "payload": {"type": "point_mass", "mass": 1.0},
    "quadrotors": [
        {
            "mass": 1.05,
            "com": [0, 0, -0.02],
            "thrust_max": 4.5,
            "winches": [{"mass": 0.15, "drum_radius": 0.02, "torque_max": 0.5886}],
        }
        for _ in range(3)
    ],
    "cables": [
        {"quadrotor": j, "winch": 0, "azimuth": phi, "inclination": 50.0}
        for j, phi in enumerate((0.0, 120.0, -120.0))
    ],
}


def warmup() -> None:
    """Run every kernel once on a small problem (with ``VACTS_KERNELS=jit``: compile it, or
    load it from numba's cache, so that the first JIT call of a later process is fast).

    ``make`` runs this once after installing.
    """
    from ..config.schema import validate_system

    system = validate_system(_WARMUP_SYSTEM, source="<warmup>")
    incl = np.linspace(10.0, 85.0, 64)  # some designs outside W_a: enumeration kernel
    evaluate_batch(system, {"cables[*].inclination": incl}, metrics=["capacity_margin"])
    evaluate_batch(system, {"cables[*].inclination": incl[:1]}, metrics=["capacity_margin"])
