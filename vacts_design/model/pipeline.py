"""The whole pipeline for a batch of designs: propellers → thrust → tension → wrench → γ.

:func:`evaluate_batch` is the batched core used by the CLI and the study runner;
:func:`evaluate_point` is its one-design wrapper.  Results keep their units: tensions and
γ in N, thrust in N, manipulability dimensionless (eqs. 34-35; lengths in m).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..base.coded import Coded
from ..base.errors import ConfigError, VactsError
from .formation import GEOMETRY_METRICS, FormationResult, formation_geometry
from .geometry import cable_direction
from .kinematics import manipulability as _manipulability
from .margin import (
    QP_TOL,
    REASON_OUTSIDE,
    RTOL_DEGENERATE,
    MarginBatch,
    MarginResult,
    _each,
    capacity_margin,
    facet_cables,
    fused_tables,
)
from .system import SystemBatch, _is_number, _lean, build_system, check_size, is_whole
from .tension import (
    DEFAULT_SAMPLES,
    LIMITS,
    STATUSES,
    TensionResult,
    heading_frame,
    optimal_heading,
    pair_tension_polygon,
    statics_pack,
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


#: Bracket width (N) of the tension-interval ends (Brent).
XTOL = 1e-12

#: Design statuses (``BatchResult.status``).  ``excluded``: the design breaks a constraint
#: (it does not fit its environment, SPEC §5, or a study's ``constraints``); its numbers are
#: kept and its reason says which.
DESIGN_STATUSES = ("ok", "infeasible", "excluded", "error")
_STATUS_TEXT = np.array(["infeasible", "ok", "error"], dtype="<U10")


@dataclass(frozen=True)
class BatchResult:
    """Results of :func:`evaluate_batch` for B designs of one architecture.

    ``columns()`` gives them as tidy columns with units in their names, ``point(b)`` one
    design as JSON-ready data, ``reasons()`` the one-line reason of every design.

    Attributes
    ----------
    system : SystemBatch
        The batch that was evaluated (lengths in m, angles in rad).
    architecture : str
        ``acts`` | ``vacts``.
    capacity_margin : ndarray, shape (B,)
        γ in N; NaN where there is no number (a multirotor that cannot hover or produce
        the moment, a cable with no feasible tension, status ``error``: see ``reasons()``).
    feasible : ndarray of bool, shape (B,)
        γ ≥ 0 with a full-dimensional available wrench set.
    status : ndarray of str, shape (B,)
        ``ok`` | ``infeasible`` | ``excluded`` (does not fit the config's environment) |
        ``error`` (:data:`DESIGN_STATUSES`).
    reason_code, reason_index : ndarray of int, shape (B,)
        Index into :data:`REASONS` and the multirotor / cable it names (1-based, 0 if none).
    tension : TensionResult
        Tension intervals ``lo``/``hi`` (B, m) in N, their binding limits, the multirotors'
        thrust windows (N) and headings (rad).
    margin : MarginResult
        The margin pass; ``facet`` and ``vertex`` are -1 (no binding facet) wherever
        ``capacity_margin`` is NaN (cannot hover, tension error, ...), whatever ``gamma``.
    manipulability : ndarray, shape (B,) or None
        w_s (eqs. 34-35), dimensionless; None unless :func:`evaluate_batch` was asked for
        ``manipulability`` or ``reciprocal_manipulability``.
    wrench_volume : ndarray, shape (B,) or None
        Volume of the available wrench set, N³ (a rigid body: the 6-D volume, moments in
        N m); None unless asked for.
    W : ndarray, shape (B, d, m)
        Wrench matrices (eq. 16).
    required : ndarray, shape (B, V, d)
        Vertices of the required wrench set (eq. 17), N (N m for moments); a read-only
        broadcast view when every design has the same one (the fused pass).
    extras : dict
        ``{'path': 'fused', 'staged_designs': k}`` or ``{'path': 'staged'}``.
    geometry : FormationResult or None
        The formation and its room (SPEC §5, lengths in m): with the ``geometry`` metric or
        an environment.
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

    def __repr__(self) -> str:
        # (the dataclass's repr printed every array of the result and of its system: 5 kB
        # for one design, 350 kB for a thousand)
        g = self.capacity_margin
        finite = g[np.isfinite(g)]
        if self.size == 1:
            shown = f"{g[0]:.6g} N"
        elif finite.size:
            shown = f"{finite.min():.6g} to {finite.max():.6g} N"
        else:
            shown = "none"
        labels, counts = np.unique(self.status, return_counts=True)
        statuses = ", ".join(f"{n} {s}" for s, n in zip(labels, counts, strict=True))
        designs = "1 design" if self.size == 1 else f"{self.size} designs"
        return f"<BatchResult {self.architecture}, {designs}: capacity_margin {shown}; {statuses}>"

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
        self, metrics: Iterable[str] | None = None, *, coded: bool = False
    ) -> dict[str, NDArray | Coded]:
        """Tidy columns (one entry per design) for the chosen metrics, with units in names.

        ``metrics``: names from :data:`METRICS` (default: every metric this result
        computed); a name it did not compute (``manipulability``, ``wrench_volume``,
        ``geometry`` are computed only when :func:`evaluate_batch` is asked for them), a
        name outside :data:`METRICS` or a bare string is a ConfigError.
        Text columns are object arrays of str, or :class:`Coded` with ``coded=True``.
        ``binding_facet`` is -1 where a design has none (no γ, or a flat wrench set).
        """
        if metrics is None:
            metrics = set(METRICS)
        else:
            metrics = set(_metric_names(metrics, "columns()"))
            computed = {
                "manipulability": self.manipulability,
                "reciprocal_manipulability": self.manipulability,
                "wrench_volume": self.wrench_volume,
                "geometry": self.geometry,
            }
            for name in sorted(metrics):
                if name in computed and computed[name] is None:
                    raise ConfigError(
                        "columns()",
                        "metrics",
                        f"metrics this result computed (evaluate_batch(..., metrics=[..., "
                        f"{name!r}]) computes {name})",
                        name,
                    )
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
        """JSON-ready summary of design ``b`` (what ``vacts point --json`` prints); ``b``
        from 0 to B - 1, or negative from the end."""
        whole = isinstance(b, int | np.integer) and not isinstance(b, bool)
        if not whole or not -self.size <= b < self.size:
            raise IndexError(
                f"point({b!r}): expected a design index from 0 to {self.size - 1} (or -1 for "
                f"the last), this result holds {self.size} design{'s' * (self.size != 1)}"
            )
        b = int(b) % self.size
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
        facet, vertex = int(self.margin.facet[b]), int(self.margin.vertex[b])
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
            "binding_vertex": vertex if vertex >= 0 else None,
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
    cab, psis, framed = _single_inputs(sysb, singles, u_world)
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


def _single_inputs(
    sysb: SystemBatch, singles: list[int], u_world: NDArray, sin_incl: NDArray | None = None
) -> tuple[list[int], list[NDArray], list[NDArray | None]]:
    """The cable, heading ψ (rad) and heading-frame cable direction (None: rotate the world
    direction) of each single-cable multirotor ``singles``; ``sin_incl`` (B, m), if given,
    is ``np.sin(sysb.inclination)`` (and ``u_world[..., 2]`` its cosine)."""
    B = sysb.size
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
                if sin_incl is None:
                    same = np.stack([np.abs(np.sin(th)), np.zeros(B), np.cos(th)], axis=-1)
                else:  # the same values: np.sin, np.cos of the same inclinations
                    same = np.stack([np.abs(sin_incl[:, i]), np.zeros(B), u_world[:, i, 2]], -1)
                made.append((th, same))
            framed.append(same)
        else:
            framed.append(None)
    return cab, psis, framed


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
    # fmin/fmax skip NaN as nanmin/nanmax do (which reduce with them), and give NaN for a
    # polygon with no point (a multirotor that cannot hover) without a RuntimeWarning
    for k, i in enumerate(mine):
        out["lo"][:, i] = np.where(empty, np.nan, np.fmin.reduce(pts[..., k], axis=1))
        out["hi"][:, i] = np.where(empty, np.nan, np.fmax.reduce(pts[..., k], axis=1))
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


def _directions(sysb: SystemBatch) -> tuple[NDArray, NDArray, NDArray]:
    """:func:`~vacts_design.model.geometry.cable_direction` of every cable (B, m, 3), the
    same operations, and the sines and cosines of the inclinations it computes on the way
    (B, m)."""
    phi, theta = np.broadcast_arrays(sysb.azimuth, sysb.inclination)
    # angles equal in every design (a broadcast view, or a swept column that does not vary
    # here): their sines and cosines once, broadcast (the same numbers)
    B = phi.shape[0]
    st, ct = _trig(theta, B)
    sp, cp = _trig(phi, B)
    shape = phi.shape
    u = np.empty((*shape, 3))  # each product written once, into its component
    np.multiply(cp, st, out=u[..., 0])
    np.multiply(sp, st, out=u[..., 1])
    u[..., 2] = ct
    return u, _full(st, shape), _full(ct, shape)


def _full(x: NDArray, shape: tuple[int, ...]) -> NDArray:
    return x if x.shape == shape else np.ascontiguousarray(np.broadcast_to(x, shape))


def _trig(x: NDArray, B: int) -> tuple[NDArray, NDArray]:
    """``np.sin(x), np.cos(x)`` of (B, m) angles, computed on one row when all are equal,
    on one column when every cable has the same angle in each design (``cables[*]`` swept
    together); the results broadcast like ``x`` (the same numbers)."""
    if B > 1 and (x.strides[0] == 0 or (x[0] == x).all()):
        x1 = x[:1]
        return np.sin(x1), np.cos(x1)
    if x.ndim == 2 and x.shape[1] > 1 and (x[0, 1:] == x[0, 0]).all():
        if (x[:, 1:] == x[:, :1]).all():
            c1 = x[:, :1]
            return np.sin(c1), np.cos(c1)
    return np.sin(x), np.cos(x)


def _wrench(sysb: SystemBatch, u_payload: NDArray) -> tuple[NDArray, NDArray]:
    """Wrench matrix W (eq. 16) and the vertices of the required wrench set (eq. 17)."""
    return _wrench_matrix(sysb, u_payload), _required(sysb)


def _wrench_matrix(sysb: SystemBatch, u_payload: NDArray) -> NDArray:
    """Wrench matrix W (eq. 16), (B, d, m)."""
    if sysb.dim == 3:
        return wrench_matrix(u_payload, None, sysb.payload_rotation)
    att: NDArray[np.float64] | None = sysb.attachments[:, list(sysb.cable_attachment)]
    return wrench_matrix(u_payload, att, sysb.payload_rotation)


def _required(sysb: SystemBatch, lean: bool = False) -> NDArray:
    """Vertices of the required wrench set (eq. 17), (B or 1, V, d).  ``lean``: of the
    payload's mass, gravity, centre of mass and orientation, those equal in every design (a
    broadcast view) count as one, so that a batch with one payload gets one row."""
    one = _lean if lean else (lambda x: x)
    mass, g = _weight(sysb, one)
    if sysb.dim == 3:
        return required_wrench_set(mass, g, None, None, sysb.external, dim=3)
    return required_wrench_set(
        mass, g, one(sysb.payload_com), one(sysb.payload_rotation), sysb.external, dim=6
    )


def fused_applies(sysb: SystemBatch) -> bool:
    """Whether the fused kernel covers this batch's structure: every multirotor carries one
    cable and has a closed-form thrust window (four propellers, an invertible allocation;
    a point mass or a rigid body, any number of cables, any yaw policy).  Two-cable
    multirotors (a polygon tension set) and layouts that need the LP take the staged path."""
    for j, ms in enumerate(sysb.multirotors):
        if len(sysb.cables_of(j)) != 1 or len(ms.exits) != 1 or not ms.thrust.closed_form:
            return False
    return sysb.n_multirotors > 0 and sysb.size > 0


#: Fewest designs per thread for which each thread runs the whole fused pass of its designs
#: (the numpy before the kernel too: directions, W, packing), not only the kernel.
SLICE_MIN = 4096
#: Ranges of designs per thread in that case (more balance the load; each costs the fixed
#: Python work of a pass, which holds the GIL).
SLICES_PER_THREAD = 2


def _fused_spaces(
    sysb: SystemBatch, required: NDArray, samples: int, threads: int | None
) -> tuple[TensionResult, MarginBatch, int, NDArray, NDArray]:
    """Tension space, capacity margin and W of every design by the fused kernel; the designs
    it hands back (no feasible sample, non-finite inputs, a distance its bounded least
    squares did not certify) by the staged path (:func:`_finish` and
    :func:`capacity_margin`), and how many they were; last, where the margin's status is
    ``"error"`` (only a handed-back design's can be: no comparison of B strings).

    With ``threads`` > 1 the designs are split into contiguous ranges: a large batch runs
    each range's whole pass in its own thread (numpy releases the GIL in its loops, the
    kernel releases it), a smaller one only the kernel.  Every design is computed alone,
    so the numbers do not depend on the split.
    """
    from ..kernels.dispatch import _slices, fused_outputs, run_ranges
    from ..kernels.dispatch import threads as default_threads

    B, m, n = sysb.size, sysb.n_cables, sysb.n_multirotors
    n_thr = default_threads() if threads is None else max(1, int(threads))
    out = fused_outputs(B, m, n)
    heading = np.empty((B, n))
    parts = min(n_thr * SLICES_PER_THREAD, B // SLICE_MIN)
    if n_thr > 1 and parts > 1:
        W = np.empty((B, sysb.dim, m))
        run_ranges(
            lambda b0, b1: _fused_slice(sysb, b0, b1, required, samples, out, heading, W, 1),
            _slices(B, parts),
            n_thr,
        )
    else:
        W = _fused_slice(sysb, 0, B, required, samples, out, heading, None, n_thr)
    tension = TensionResult(
        out["lo"], out["hi"], out["limit_lo"], out["limit_hi"], out["status"], out["pieces"],
        out["window"], out["thrust"], out["hover"], heading, {},
    )  # fmt: skip
    gamma = out["gamma"]
    ints = out["ints"]
    inside = gamma >= 0
    flag = inside.astype(np.intp)
    facet = ints[:, 0].astype(np.intp)
    vertex = ints[:, 1].astype(np.intp)
    flat = ints[:, 2] != 0
    m_status = np.array(["infeasible", "ok"], dtype=object)[flag]
    m_reason = np.array([REASON_OUTSIDE, ""], dtype=object)[flag]
    redo = np.flatnonzero(ints[:, 3] != 0)
    m_error = np.zeros(B, dtype=bool)
    if len(redo):  # the staged margin for the designs the kernel handed back
        lo, hi = out["lo"][redo], out["hi"][redo]
        sub = capacity_margin(
            W[redo],
            np.where(np.isnan(lo), 0.0, lo),
            np.where(np.isnan(hi), 0.0, hi),
            required[redo] if required.shape[0] == B else required,
            moment_scale=sysb.moment_scale[redo],
        )
        gamma[redo], inside[redo], facet[redo], vertex[redo] = (
            sub.gamma,
            sub.inside,
            sub.facet,
            sub.vertex,
        )
        flat[redo], m_status[redo], m_reason[redo] = sub.flat, sub.status, sub.reason
        m_error[redo] = np.asarray(sub.status) == "error"
    margin = MarginResult(gamma, inside, facet, vertex, flat, m_status, m_reason)
    return tension, margin, len(redo), W, m_error


def _fused_slice(
    sysb: SystemBatch,
    b0: int,
    b1: int,
    required: NDArray,
    samples: int,
    out: dict[str, NDArray],
    heading: NDArray,
    W_out: NDArray | None,
    kernel_threads: int,
) -> NDArray:
    """The fused pass of designs ``b0 <= b < b1``: their directions, W (into ``W_out``, or
    returned), problems and the kernel, into rows b0:b1 of ``out`` and ``heading``; then the
    staged second look at the intervals the kernel handed back."""
    from ..kernels.dispatch import fused_kernel

    whole = b0 == 0 and b1 == sysb.size
    sub = sysb if whole else _slice_system(sysb, b0, b1)
    m = sub.n_cables
    u_payload, sin_incl, cos_incl = _directions(sub)  # (B, m, 3): cable_direction(φ, θ)
    R = sub.payload_rotation
    if _is_identity(R):
        u_world = u_payload
    else:
        u_world = np.einsum("bij,bmj->bmi", R, u_payload)
    W = _wrench_matrix(sub, u_payload)
    if W_out is not None:
        W_out[b0:b1] = W
    req = required if required.shape[0] == 1 else required[b0:b1]
    problems = _FusedProblems(sub, u_world, sin_incl, cos_incl)
    views = {k: v[b0:b1] for k, v in out.items()}
    scale = sub.moment_scale
    scale = scale[:1] if scale.strides[0] == 0 else scale
    fused_kernel(
        *problems.packed, problems.src_cable, sin_incl, cos_incl, problems.src_framed,
        problems.framed, int(samples), XTOL, problems.mr_prob,
        np.asarray(sub.cable_quadrotor, dtype=np.int64), problems.head_ok, W, req, scale,
        fused_tables(sub.dim, m), RTOL_DEGENERATE, QP_TOL, views, n_threads=kernel_threads,
    )  # fmt: skip
    for j, psi in enumerate(problems.psis):
        heading[b0:b1, j] = psi
    touched = np.flatnonzero(views["ints"][:, 3] == 2)
    if len(touched):  # the staged path's second look at these designs' intervals
        _finish_designs(problems, sub, u_world, views, touched, samples)
    return W


class _FusedProblems:
    """The distinct tension problems of a batch for the fused kernel: what
    :func:`~vacts_design.model.tension.tension_problems` packs, but the cable direction in
    the heading frame and the search bound left to the kernel (computed there from the
    sines and cosines of the inclinations, for the radial heading of a payload turned only
    about the vertical, or given).  Twin multirotors (one statics object, equal
    inclinations) are one problem."""

    def __init__(self, sysb: SystemBatch, u_world: NDArray, sin_incl: NDArray, cos_incl: NDArray):
        B, n = sysb.size, sysb.n_multirotors
        R = _lean(sysb.payload_rotation)
        z_only = bool(np.all(R[:, 2, 2] == 1.0) and np.all(R[:, 2, :2] == 0.0))
        z_only = z_only and bool(np.all(R[:, :2, 2] == 0.0))
        self.cab = [sysb.cables_of(j)[0] for j in range(n)]
        self.statics = list(sysb.multirotors)
        self.psis = [
            np.asarray(_headings(sysb, j, u_world[:, i], sysb.multirotors[j]), dtype=float)
            for j, i in enumerate(self.cab)
        ]
        head_ok = np.ones(B, dtype=np.int64)
        for h in self.psis:
            if not np.isfinite(h).all():
                head_ok &= np.isfinite(h)
        self.head_ok = head_ok
        keys: list[tuple] = []
        classes: list[tuple[NDArray, int]] = []  # (inclinations, first cable): equal share
        self.first: list[int] = []
        slot: list[int] = []
        src_cable: list[int] = []
        src_framed: list[int] = []
        given: list[NDArray] = []
        for j, (ms, i) in enumerate(zip(self.statics, self.cab, strict=True)):
            if sysb.yaw_mode[j] == "radial" and z_only:
                th = sysb.inclination[:, i]
                c = next((c for t, c in classes if t is th or np.array_equal(t, th)), None)
                if c is None:
                    c = i
                    classes.append((th, i))
                key: tuple = (id(ms), "cable", c)
            else:
                key = (id(ms), "given", j)
            if key in keys:
                slot.append(keys.index(key))
                continue
            slot.append(len(keys))
            keys.append(key)
            self.first.append(j)
            if key[1] == "cable":
                src_cable.append(key[2])
                src_framed.append(-1)
            else:
                src_cable.append(-1)
                src_framed.append(len(given))
                given.append(heading_frame(u_world[:, i], self.psis[j]))
        self.slot = slot
        self.mr_prob = np.asarray(slot, dtype=np.int64)
        self.src_cable = np.asarray(src_cable, dtype=np.int64)
        self.src_framed = np.asarray(src_framed, dtype=np.int64)
        self.framed = np.stack(given) if given else np.zeros((1, B, 3))
        self.sin_incl, self.cos_incl = sin_incl, cos_incl
        packs = [statics_pack(self.statics[j]) for j in self.first]
        consts = np.stack([p[0] for p in packs])
        consts[:, 3] = 1.0  # the heading frame: cos ψ = 1, sin ψ = 0
        consts[:, 4] = 0.0
        consts[:, [0, 1, 2, 50]] = 0.0  # the direction and the search bound: the kernel's
        cols = np.concatenate([p[1] for p in packs]).astype(np.int64)
        ends = [0]
        for p in packs:
            ends.append(ends[-1] + len(p[1]))
        offsets = np.array(ends, dtype=np.int64)
        varying = np.concatenate([p[2] for p in packs], axis=0)
        self.packed = (consts, cols, offsets, varying)

    def direction(self, k: int, idx: NDArray) -> NDArray:
        """The heading-frame cable direction of problem k at designs ``idx`` (N, 3)."""
        i = self.src_cable[k]
        if i >= 0:
            s, c = self.sin_incl[idx, i], self.cos_incl[idx, i]
            return np.stack([np.abs(s), np.zeros(len(idx)), c], axis=-1)
        return self.framed[self.src_framed[k]][idx]


def _slice_system(sysb: SystemBatch, b0: int, b1: int) -> SystemBatch:
    """The designs ``b0 <= b < b1`` of a batch (views; twin multirotors stay one object)."""
    from dataclasses import fields

    def cut(x):
        return x[b0:b1] if isinstance(x, np.ndarray) and x.ndim and len(x) == B else x

    def cut_statics(ms):
        th = ms.thrust
        thrust = replace(th, M=cut(th.M), thrust_min=cut(th.thrust_min),
                         thrust_max=cut(th.thrust_max))  # fmt: skip
        factors = th.__dict__.get("_cached_factors", False)
        if factors is not False:
            object.__setattr__(
                thrust, "_cached_factors", None if factors is None else tuple(map(cut, factors))
            )
        exits = [replace(e, **{f.name: cut(getattr(e, f.name)) for f in fields(e)})
                 for e in ms.exits]  # fmt: skip
        arrays = {f.name: cut(getattr(ms, f.name)) for f in fields(ms)
                  if f.name not in ("thrust", "exits", "_cache")}  # fmt: skip
        return replace(ms, thrust=thrust, exits=exits, _cache={}, **arrays)

    B = sysb.size
    done: dict[int, Any] = {}
    multirotors = []
    for ms in sysb.multirotors:
        if id(ms) not in done:
            done[id(ms)] = cut_statics(ms)
        multirotors.append(done[id(ms)])
    values = {f.name: cut(getattr(sysb, f.name)) for f in fields(sysb)
              if f.name not in ("size", "multirotors")}  # fmt: skip
    return replace(sysb, size=b1 - b0, multirotors=tuple(multirotors), **values)


def _finish_designs(problems: _FusedProblems, sysb, u_world, out, idx, samples) -> None:
    """:func:`~vacts_design.model.tension.complete_intervals` (the second look of the staged
    path: a denser search where no sample was feasible, errors for non-finite inputs) for
    the designs ``idx`` of the fused kernel's outputs, in place."""
    from .tension import _finish, _pack_one, _packed_finite, _SingleInterval, _take

    for k, j in enumerate(problems.first):
        i = problems.cab[j]
        single = _SingleInterval(
            lo=out["lo"][idx, i],
            hi=out["hi"][idx, i],
            limit_lo=out["limit_lo"][idx, i],
            limit_hi=out["limit_hi"][idx, i],
            status=out["status"][idx, i],
            pieces=out["pieces"][idx, i],
            window=out["window"][idx, j],
            thrust=out["thrust"][idx, j],
            hover_window=out["hover"][idx, j],
        )
        sub = _take(problems.statics[j], idx)
        head = problems.psis[j][idx]
        ok = _packed_finite(*_pack_one(sub, problems.direction(k, idx), 1.0, 0.0))
        ok &= np.isfinite(head)
        r = _finish(sub, u_world[idx, i], head, single, samples, XTOL, "auto", ok)
        for jj, slot in enumerate(problems.slot):
            if slot != k:
                continue
            ii = problems.cab[jj]
            out["lo"][idx, ii], out["hi"][idx, ii] = r.lo, r.hi
            out["limit_lo"][idx, ii], out["limit_hi"][idx, ii] = r.limit_lo, r.limit_hi
            out["status"][idx, ii], out["pieces"][idx, ii] = r.status, r.pieces
            out["window"][idx, jj], out["thrust"][idx, jj] = r.window, r.thrust
            out["hover"][idx, jj] = r.hover_window


def _any_row(mask: NDArray[np.bool_]) -> NDArray[np.bool_] | None:
    """Per design (first axis): is any entry true?  None when none is, in any design."""
    if not mask.any():
        return None
    return np.asarray(mask.reshape(mask.shape[0], -1).any(axis=1))


def _metric_names(metrics: Iterable[str], source: str) -> tuple[str, ...]:
    """``metrics`` as a tuple of names of :data:`METRICS`; ConfigError for a bare string
    (not a list of one name) or a name that is no metric (``source``: the function whose
    argument it is)."""
    if isinstance(metrics, str):
        raise ConfigError(
            source, "metrics", f"a list of metric names (metrics=[{metrics!r}])", metrics
        )
    if not isinstance(metrics, Iterable):
        raise ConfigError(source, "metrics", "a list of metric names", metrics)
    names = tuple(metrics)
    for i, name in enumerate(names):
        if name not in METRICS:
            raise ConfigError(source, f"metrics[{i}]", f"one of {', '.join(METRICS)}", name)
    return names


def evaluate_batch(
    system: dict | SystemBatch,
    overrides: Mapping[str, ArrayLike] | None = None,
    *,
    size: int | None = None,
    architecture: str | None = None,
    metrics: Sequence[str] = DEFAULT_METRICS,
    source: str = "<system>",
    samples: int = DEFAULT_SAMPLES,
    fused: bool | None = None,
    threads: int | None = None,
) -> BatchResult:
    """Evaluate B designs: tension intervals, capacity margin and, when asked, the
    manipulability, the wrench-set volume and the formation geometry.

    Parameters
    ----------
    system : dict or SystemBatch
        A system config (from :func:`~vacts_design.config.loading.load_system`, or a plain
        dict: validated here) or an already built batch (then ``overrides``,
        ``architecture`` and another ``size`` are refused: they are :func:`build_system`'s).
    overrides : mapping, optional
        Key path → values in the config's units (degrees, m, kg): an array (or list) of
        shape (B,), (B, 3) for a vector leaf, or one value for every design (see
        :func:`vacts_design.model.system.build_system`).
    size : int, optional
        Number of designs when no override gives it.
    architecture : {'acts', 'vacts'}, optional
        Evaluate this architecture instead of the config's.
    metrics : sequence of str
        Which metrics to compute, names from :data:`METRICS` (default
        :data:`DEFAULT_METRICS`: not manipulability nor wrench volume, which cost extra;
        :data:`METRICS` for all of them).  Another name, or one name as a bare string, is
        a ConfigError.
    source : str
        File name for error messages.
    samples : int
        Sampling points of the tension-interval search (at least 2).
    fused : bool, optional
        ``None`` (default): the tension space and the margin of every design in one compiled
        pass (:mod:`vacts_design.kernels.fused`) when the structure allows it (every
        multirotor carries one cable and has a closed-form thrust window), else the staged
        path; ``False``: the staged path (stage after stage over the batch, the reference);
        ``True``: the fused pass, an error where it does not apply.
    threads : int, optional
        Threads of the fused pass, at least 1 (default
        :func:`vacts_design.kernels.dispatch.threads`: ``VACTS_THREADS``, else every CPU, 1
        in a forked worker); the results do not depend on it.
    """
    metrics = _metric_names(metrics, "evaluate_batch()")
    check_size(size, "evaluate_batch()")
    if not is_whole(samples, 2):
        raise ConfigError("evaluate_batch()", "samples", "a whole number >= 2", samples)
    if threads is not None and not is_whole(threads, 1):
        raise ConfigError("evaluate_batch()", "threads", "a whole number >= 1 (or None)", threads)
    if isinstance(system, SystemBatch):
        sysb = system
        given = {"overrides": overrides or None, "architecture": architecture, "size": size}
        for name, value in given.items():
            if value is not None and not (name == "size" and value == sysb.size):
                raise ConfigError(
                    "evaluate_batch()", name, "none with a built SystemBatch (pass the config "
                    "dict, or give it to build_system)", value,
                )  # fmt: skip
    else:
        sysb = build_system(system, overrides, size=size, architecture=architecture, source=source)
    B = sysb.size
    applies = fused_applies(sysb)
    if fused and not applies:
        raise VactsError(
            "fused=True: the fused kernel needs one cable per multirotor and closed-form thrust "
            "windows (four propellers); this system takes the staged path (fused=None)"
        )
    use_fused = applies if fused is None else bool(fused)
    extras: dict[str, Any] = {"path": "staged"}
    u_payload: NDArray[np.float64] | None = None  # the staged path's cable directions
    if use_fused:
        required = _required(sysb, lean=True)  # (1, V, d) for one payload: read once
        tension, margin, handed, W, margin_error = _fused_spaces(sysb, required, samples, threads)
        if required.shape[0] != B:  # the result's (B, V, d), a read-only view
            required = np.broadcast_to(required, (B, *required.shape[1:]))
        extras = {"path": "fused", "staged_designs": handed}
    else:
        u_payload = cable_direction(sysb.azimuth, sysb.inclination)  # (B, m, 3)
        R_p = sysb.payload_rotation
        u_world = u_payload if _is_identity(R_p) else np.einsum("bij,bmj->bmi", R_p, u_payload)
        W, required = _wrench(sysb, u_payload)
        tension = tension_space(sysb, u_world, samples=samples, source=source)

    def bounds() -> tuple[NDArray, NDArray]:  # the tension ends, 0 where there are none
        return (np.where(np.isnan(tension.lo), 0.0, tension.lo),
                np.where(np.isnan(tension.hi), 0.0, tension.hi))  # fmt: skip

    statuses = tension.status
    # (each condition is looked for over the whole batch first: a batch without errors,
    # flat sets or troubled multirotors pays one pass for each)
    tension_error = _any_row(statuses == STATUSES.index("error"))
    tension_ok = _each(~np.isnan(tension.lo))
    if tension_error is not None:
        tension_ok &= ~tension_error
    if use_fused:
        pass
    elif tension.polygons:
        margin = _polytope_margin(sysb, W, tension, required)
    else:
        margin = capacity_margin(W, *bounds(), required, moment_scale=sysb.moment_scale)
    gamma = np.where(tension_ok, margin.gamma, np.nan)

    code = np.zeros(B, np.int8)
    index = np.zeros(B, np.int16)

    def mark(mask, c, k=0):  # the first reason marked is the design's
        if mask is None or not mask.any():
            return
        new = mask & (code == 0)
        code[new] = c
        index[new] = k

    finite_W = np.isfinite(W)
    if not finite_W.all():
        mark(~_each(finite_W), 1)
    mark(tension_error, 1)
    # (the marks of multirotors and cables only act on empty or cannot_hover statuses)
    troubled = bool(np.any(statuses == STATUSES.index("empty")))
    troubled = troubled or bool(np.any(statuses == STATUSES.index("cannot_hover")))
    for j in range(sysb.n_multirotors if troubled else 0):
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
    for i in range(sysb.n_cables if troubled else 0):
        mark(tension.status[:, i] == STATUSES.index("empty"), 4, i + 1)
    if not use_fused:
        margin_error = np.asarray(margin.status) == "error"
    if margin_error.any():
        mark(tension_ok & margin_error, 7)
        mark(tension_ok & margin.flat & ~margin_error, 6)
    elif margin.flat.any():
        mark(tension_ok & margin.flat, 6)
    mark(tension_ok & (gamma < 0), 5)
    cannot_hover = _any_row(statuses == STATUSES.index("cannot_hover")) if troubled else None
    voids = [v for v in (cannot_hover, tension_error) if v is not None]
    if voids:
        gamma = np.where(voids[0] if len(voids) == 1 else voids[0] | voids[1], np.nan, gamma)
    has_gamma = np.isfinite(gamma)
    feasible = (code == 0) & has_gamma & (gamma >= 0)
    if not has_gamma.all():  # no γ (cannot hover, tension error, ...): no binding facet
        void = ~has_gamma  # nor vertex, whatever the margin pass made of the void set
        margin = replace(
            margin,
            facet=np.where(void, -1, margin.facet),
            vertex=np.where(void, -1, margin.vertex),
        )
    which = feasible.astype(np.intp)
    if code.any():
        which[(code == 1) | (code == 7)] = 2
    status = _STATUS_TEXT[which]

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
        volume = np.where(tension_ok, zonotope_volume(W, *bounds()), np.nan)
    geometry = exclusion = None
    if "geometry" in metrics or sysb.has_environment:
        if u_payload is None:  # the fused pass keeps its directions to itself
            u_payload = cable_direction(sysb.azimuth, sysb.inclination)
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
        extras=extras,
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


def _weight(sysb: SystemBatch, one=lambda x: x) -> tuple[NDArray, float]:
    """(mass, gravity) for :func:`required_wrench_set`, which takes one gravity per call."""
    g = sysb.gravity
    if g.strides[0] == 0 or np.all(g == g[0]):
        return one(sysb.payload_mass), float(g[0])
    return sysb.payload_mass * g, 1.0  # only the weight m_p·g enters the required wrench


def _numbers(v: Any) -> bool:
    """Whether ``v`` is a number (not a bool) or a nested list of them."""
    if isinstance(v, list | tuple | np.ndarray):
        return all(_numbers(x) for x in v)
    return _is_number(v)


def _one_value(v: Any) -> NDArray:
    """One design's override value as a batch of one: float for numbers, else the value
    itself (text, ``None``: the config's null, ``True``: the schema says if it is taken)."""
    if _numbers(v):
        return np.asarray([v], dtype=float)
    out = np.empty(1, dtype=object)
    out[0] = v.tolist() if isinstance(v, np.ndarray) else v
    return out


def evaluate_point(
    system: dict,
    overrides: Mapping[str, Any] | None = None,
    *,
    architecture: str | None = None,
    source: str = "<system>",
) -> BatchResult:
    """Evaluate one design: :func:`evaluate_batch` with a batch of one, every metric of
    :data:`METRICS` computed (what ``vacts point`` prints; ``.point(0)`` is its JSON).

    ``overrides`` here map key paths to single values (``{'cables[*].inclination': 45}``,
    a vector leaf to one vector).
    """
    if overrides is not None and not isinstance(overrides, Mapping):
        raise ConfigError(
            "evaluate_point()", "overrides", "a mapping of key path to value ({path: value})",
            overrides,
        )  # fmt: skip
    ov = {k: _one_value(v) for k, v in (overrides or {}).items()}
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
    for fused in (None, False):  # the fused kernel, and the staged kernels it hands back to
        ov = {"cables[*].inclination": incl}
        evaluate_batch(system, ov, metrics=["capacity_margin"], fused=fused)
        ov = {"cables[*].inclination": incl[:1]}
        evaluate_batch(system, ov, metrics=["capacity_margin"], fused=fused)
