"""Tension space T: the feasible tension interval of each cable (Sec. IV-A, SPEC §2).

For a multirotor j carrying one cable with world direction u (payload → multirotor), a
tension ``t ≥ tension_min`` is feasible when

* the propellers can produce the moment of eq. (21) *and* the total thrust ``‖f_j(t)‖`` of
  eq. (20) at the same time: ``fz_min(m(t)) ≤ ‖f_j(t)‖ ≤ fz_max(m(t))`` (eq. 33), and
* the winch holds the cable: ``|τ(t)| ≤ τ_max`` (eq. 19).

The attitude, the exit point of a ``drum`` winch and hence the moment all depend on t, so the
feasible set is found numerically: the slack ``g(t) = min(fz_max − ‖f‖, ‖f‖ − fz_min,
τ_max/|τ'| − t)`` (all in N) is sampled on ``[tension_min, t_cap]``, where ``t_cap`` is the
tension at which ‖f_j‖ reaches ``n_p f_max`` (no larger tension is feasible, see
:meth:`MultirotorStatics.upper_search_bound`); the runs of ``g ≥ 0`` give the pieces of the
set, and every end is refined (bisection here, Brent in the compiled kernel) to ``xtol``
(1e-12 N by default).  A set of more than one piece is reported (``split``), never hidden:
the bounds then describe its first piece.  Pieces or gaps narrower than the sampling step
``(t_cap − tension_min)/(samples − 1)`` (about 1.2 N for the Table II multirotor at 50°)
can escape detection.
"""

from __future__ import annotations

import weakref
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..base.errors import VactsError
from ..kernels.packing import CLASSIFY_STEP
from .statics import attitude, gravity_moment
from .thrust import ThrustModel
from .winch import drum_exit

__all__ = [
    "DEFAULT_SAMPLES",
    "LIMITS",
    "STATUSES",
    "CableExit",
    "MultirotorStatics",
    "TensionResult",
    "feasible_interval",
    "multirotor_tension_interval",
    "optimal_heading",
    "statics_pack",
]

#: Codes of the limit that binds at an end of a tension interval.
LIMITS = (
    "none",  # 0: not bounded (search bound reached)
    "propeller_saturation",  # 1: fz_max(m) = ‖f‖: a propeller reaches f_max
    "minimum_thrust",  # 2: fz_min(m) = ‖f‖: a propeller reaches f_min
    "winch_torque",  # 3: |τ| = τ_max
    "tension_min",  # 4: the lower end is tension_min itself
    "moment",  # 5: the propellers cannot produce the moment at any thrust
    "empty",  # 6: no feasible tension at all
    "non_finite",  # 7: NaN/inf in the computation
)
#: Per-cable status codes.
STATUSES = ("ok", "empty", "split", "cannot_hover", "error")

#: Sampling points of ``[tension_min, t_cap]`` used to find the pieces of a tension set: a
#: piece (or gap) narrower than ``(t_cap - tension_min) / (DEFAULT_SAMPLES - 1)`` (about
#: 1.2 N for the Table II multirotor at 50°) can escape detection.
DEFAULT_SAMPLES = 9


@dataclass(frozen=True)
class CableExit:
    """Where one cable leaves its multirotor and what its winch can hold (batched, B designs).

    Parameters
    ----------
    kind : {'drum', 'guide', 'com'}
        ``com``: ACTS, the cable is attached at the multirotor's centre of mass, no winch.
    point : ndarray, shape (B, 3)
        Guide point (``guide``) or centre of mass (``com``), body frame, m.
    offset, R_w, drum_radius, exit_offset, wind :
        Winch frame and drum (``drum``; see :func:`vacts_design.model.winch.drum_exit`).
    torque_max : ndarray, shape (B,)
        τ_max in N·m, ``inf`` when unbounded.
    """

    kind: str
    point: NDArray[np.float64]
    offset: NDArray[np.float64]
    R_w: NDArray[np.float64]
    drum_radius: NDArray[np.float64]
    exit_offset: NDArray[np.float64]
    wind: NDArray[np.float64]
    torque_max: NDArray[np.float64]

    def exit(self, u_body: NDArray, expand: tuple) -> tuple[NDArray, NDArray]:
        """Exit point (body frame) and torque per newton for body-frame cable vectors."""
        if self.kind == "drum":
            return drum_exit(
                u_body,
                self.offset[expand],
                self.R_w[expand],
                self.drum_radius[expand],
                self.exit_offset[expand],
                self.wind[expand],
            )
        shape = u_body.shape[:-1]
        x_I = np.broadcast_to(self.point[expand], shape + (3,))
        if self.kind == "guide":
            return x_I, np.broadcast_to(self.drum_radius[expand], shape)
        return x_I, np.zeros(shape)


@dataclass(frozen=True)
class MultirotorStatics:
    """Everything the tension interval of one multirotor needs, for B designs.

    Parameters
    ----------
    mass : ndarray, shape (B,)
        m_j = m_q + s_j m_w (ACTS: m_q), kg.
    x_G : ndarray, shape (B, 3)
        Centre of mass of multirotor and winches in F_j, m.
    gravity : ndarray, shape (B,)
    thrust : ThrustModel
    exits : list of CableExit
        One per cable carried (s_j = len(exits)).
    tension_min : ndarray, shape (B,)
    """

    mass: NDArray[np.float64]
    x_G: NDArray[np.float64]
    gravity: NDArray[np.float64]
    thrust: ThrustModel
    exits: list[CableExit]
    tension_min: NDArray[np.float64]
    _cache: dict = field(default_factory=dict, repr=False, compare=False)

    @property
    def size(self) -> int:
        return int(self.mass.shape[0])

    def upper_search_bound(self, u: NDArray | None = None) -> NDArray[np.float64]:
        """A tension above which no tension of the cable can be feasible.

        Without ``u``: ``T_up = n_p f_max + m_j g + 1`` (since ``‖f_j‖ ≥ t − m_j g``).  With
        the world cable direction ``u`` (B, 3): just beyond the thrust cap ``t_cap``, the
        larger root of ``‖t u + w e_z‖ = F`` (``F = n_p f_max`` bounds every thrust window,
        ``w = m_j g``): ``t_cap = −w u_z + sqrt(F² − w²(1 − u_z²))``, past which ‖f_j‖ > F.
        The bound returned is ``t_cap (1 + 1e-9) + 1e-9`` (never below ``tension_min``), so
        the last sample of a search is always infeasible.
        """
        F = self.thrust.total_max()
        w = self.mass * self.gravity
        if u is None:
            return np.maximum(F + w + 1.0, self.tension_min + 1.0)
        uz = np.asarray(u, dtype=float)[:, 2]
        disc = F**2 - w**2 * (1.0 - uz**2)
        with np.errstate(invalid="ignore"):
            t_cap = -w * uz + np.sqrt(np.maximum(disc, 0.0))
        t_cap = np.where(disc >= 0, t_cap, self.tension_min)
        return np.maximum(t_cap * (1.0 + 1e-9) + 1e-9, self.tension_min + 1e-9)

    def slacks(self, t: NDArray, u: NDArray, heading: NDArray) -> dict[str, NDArray]:
        """Slacks of a single cable at tensions ``t`` (shape (B, ...)).

        ``u`` (B, 3) is the world cable direction and ``heading`` broadcasts against t.
        Returns a dict of arrays shaped like t: ``hi`` (fz_max − ‖f‖), ``lo``
        (‖f‖ − fz_min), ``tau`` (τ_max/|τ'| − t), ``fz_min``, ``fz_max``, ``thrust``, and the
        boolean ``window_empty``.
        """
        return self.slacks_multi([t], [u], heading)

    def slacks_multi(
        self, ts: list[NDArray], us: list[NDArray], heading: NDArray
    ) -> dict[str, NDArray]:
        """Slacks with every cable of the multirotor loaded (s_j = len(ts) cables).

        ``ts[k]`` are the tensions of cable k (all of one shape (B, ...)), ``us[k]`` (B, 3)
        its world direction.  ``tau`` is the smallest winch-torque slack over the cables, in
        N of tension.  ``moment`` (shape + (3,)) is the body moment of eq. (21), N·m.
        """
        ts = [np.asarray(t, dtype=float) for t in ts]
        shape = ts[0].shape
        extra = len(shape) - 1
        ex = (slice(None),) + (None,) * extra
        ex3 = ex + (slice(None),)
        f = np.zeros(shape + (3,))
        for t, u in zip(ts, us, strict=True):
            f = f + t[..., None] * u[ex3]
        f[..., 2] += (self.mass * self.gravity)[ex]
        fn = np.linalg.norm(f, axis=-1)
        R = attitude(f, np.broadcast_to(heading, shape))
        moment = gravity_moment(R, self.x_G[ex3], self.mass[ex], self.gravity[ex])
        tau_slack = np.full(shape, np.inf)
        for t, u, cab in zip(ts, us, self.exits, strict=True):
            u_b = np.einsum("...ji,...j->...i", R, np.broadcast_to(u[ex3], f.shape))
            x_I, tau_pt = cab.exit(u_b, ex)
            moment = moment + t[..., None] * np.cross(x_I, u_b)
            with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
                t_tau = np.where(np.abs(tau_pt) > 0, cab.torque_max[ex] / np.abs(tau_pt), np.inf)
            tau_slack = np.minimum(tau_slack, t_tau - t)
        fz_lo, fz_hi = self.thrust.window(moment.reshape(self.size, -1, 3))
        fz_lo = fz_lo.reshape(shape)
        fz_hi = fz_hi.reshape(shape)
        return {
            "hi": fz_hi - fn,
            "lo": fn - fz_lo,
            "tau": tau_slack,
            "fz_min": fz_lo,
            "fz_max": fz_hi,
            "thrust": fn,
            "window_empty": fz_lo > fz_hi,
            "moment": moment,
        }


def _slack_min(s: dict[str, NDArray]) -> NDArray:
    g = np.minimum(np.minimum(s["hi"], s["lo"]), s["tau"])
    return np.where(np.isnan(g), -np.inf, g)


def _binding(s: dict[str, NDArray]) -> NDArray[np.int8]:
    """Code of the most violated limit (the one that binds just outside the interval)."""
    stack = np.stack([s["hi"], s["lo"], s["tau"]], axis=-1)
    stack = np.where(np.isnan(stack), -np.inf, stack)
    code = np.array([1, 2, 3], dtype=np.int8)[np.argmin(stack, axis=-1)]
    code = np.where(s["window_empty"], np.int8(5), code)
    return code.astype(np.int8)


@dataclass(frozen=True)
class IntervalSearch:
    """Raw result of :func:`feasible_interval` (shapes = leading shape L)."""

    lo: NDArray[np.float64]
    hi: NDArray[np.float64]
    empty: NDArray[np.bool_]
    split: NDArray[np.bool_]
    lo_at_start: NDArray[np.bool_]
    hi_at_end: NDArray[np.bool_]
    lo_outside: NDArray[np.float64]  # lo - CLASSIFY_STEP (or lo itself at the start)
    hi_outside: NDArray[np.float64]  # hi + CLASSIFY_STEP (or hi itself at the end)
    pieces: NDArray[np.int64]


def feasible_interval(
    fun: Callable[[NDArray], NDArray],
    start: NDArray,
    stop: NDArray,
    samples: int = DEFAULT_SAMPLES,
    xtol: float = 1e-12,
    max_iter: int = 200,
) -> IntervalSearch:
    """First piece of ``{t ∈ [start, stop] : fun(t) ≥ 0}`` for a batch of scalar functions.

    ``fun`` maps tensions of shape ``L + (k,)`` to slacks of the same shape, element-wise in L.
    The interval is sampled at ``samples`` points; its ends are refined by bisection until the
    bracket is narrower than ``xtol`` (absolute, N).
    """
    start = np.asarray(start, dtype=float)
    stop = np.asarray(stop, dtype=float)
    frac = np.linspace(0.0, 1.0, samples)
    ts = start[..., None] + (stop - start)[..., None] * frac
    feas = fun(ts) >= 0.0
    any_f: NDArray[np.bool_] = feas.any(axis=-1)  # type: ignore[assignment]  # numpy stubs: np.bool for any ndim; feas is >= 2-d
    k0 = np.argmax(feas, axis=-1)
    idx = np.arange(samples)
    after = (idx > k0[..., None]) & ~feas
    has_end = after.any(axis=-1)
    k1 = np.where(has_end, np.argmax(after, axis=-1) - 1, samples - 1)
    later = (idx > (k1 + 1)[..., None]) & feas
    split = any_f & has_end & later.any(axis=-1)
    rising = np.sum(np.diff(feas.astype(np.int8), axis=-1) == 1, axis=-1)
    pieces = feas[..., 0].astype(np.int64) + rising

    take = np.take_along_axis
    lo_in = take(ts, k0[..., None], -1)[..., 0]
    lo_out = take(ts, np.maximum(k0 - 1, 0)[..., None], -1)[..., 0]
    hi_in = take(ts, k1[..., None], -1)[..., 0]
    hi_out = take(ts, np.minimum(k1 + 1, samples - 1)[..., None], -1)[..., 0]
    need_lo = any_f & (k0 > 0)
    need_hi = any_f & (k1 < samples - 1)
    # Bisection on both ends at once: a = feasible side, b = infeasible side.
    a = np.stack([lo_in, hi_in], axis=-1)
    b = np.stack([lo_out, hi_out], axis=-1)
    active = np.stack([need_lo, need_hi], axis=-1)
    for _ in range(max_iter):
        width = np.abs(b - a)
        if not np.any(active & (width > xtol)):
            break
        mid = 0.5 * (a + b)
        ok = fun(mid) >= 0.0
        upd = active & (width > xtol)
        a = np.where(upd & ok, mid, a)
        b = np.where(upd & ~ok, mid, b)
    lo = np.where(need_lo, a[..., 0], lo_in)
    hi = np.where(need_hi, a[..., 1], hi_in)
    lo = np.where(any_f, lo, np.nan)
    hi = np.where(any_f, hi, np.nan)
    return IntervalSearch(
        lo=lo,
        hi=hi,
        empty=~any_f,
        split=split,
        lo_at_start=any_f & (k0 == 0),
        hi_at_end=any_f & (k1 == samples - 1),
        lo_outside=np.where(need_lo, lo - CLASSIFY_STEP, lo),
        hi_outside=np.where(need_hi, hi + CLASSIFY_STEP, hi),
        pieces=pieces,
    )


@dataclass(frozen=True)
class TensionResult:
    """Tension interval of every cable of a batch of designs.

    Attributes
    ----------
    lo, hi : ndarray, shape (B, m)
        Interval ends in N (NaN where the set is empty).
    limit_lo, limit_hi : ndarray of int8, shape (B, m)
        Codes into :data:`LIMITS` of what binds at each end.
    status : ndarray of int8, shape (B, m)
        Codes into :data:`STATUSES`.
    pieces : ndarray, shape (B, m)
        Number of pieces of the feasible set detected (1 for an interval).
    thrust_window : ndarray, shape (B, n, 2)
        ``[fz_min, fz_max]`` of each multirotor at the upper tension bound, N.
    thrust : ndarray, shape (B, n)
        ‖f_j‖ at the upper tension bound, N.
    hover_window : ndarray, shape (B, n, 2)
        Thrust window with the cable slack (t = 0), N.
    heading : ndarray, shape (B, n)
        Heading used for each multirotor, rad.
    polygons : dict of int to ndarray
        For each multirotor carrying two cables, the points (B, P, 2) of its 2-D tension
        set found by :func:`pair_tension_polygon` (NaN rows for rays without a feasible
        piece); ``lo``/``hi`` of its cables are the set's projections.
    """

    lo: NDArray[np.float64]
    hi: NDArray[np.float64]
    limit_lo: NDArray[np.int8]
    limit_hi: NDArray[np.int8]
    status: NDArray[np.int8]
    pieces: NDArray[np.int64]
    thrust_window: NDArray[np.float64]
    thrust: NDArray[np.float64]
    hover_window: NDArray[np.float64]
    heading: NDArray[np.float64]
    polygons: dict[int, NDArray[np.float64]] = field(default_factory=dict)


#: Smallest batch for which ``engine='auto'`` uses the compiled kernel: every batch, one
#: design included (3.7 ms per design through :func:`vacts_design.model.pipeline.evaluate_point`
#: instead of 75 ms on the numpy path), so a design evaluated alone gets the tension
#: intervals it gets in a sweep bit for bit (and γ to rounding).  It was 32 while the kernels
#: could only be had from numba's JIT, whose loading costs ~0.5 s per process;
#: :mod:`vacts_design.kernels.dispatch` loads the ahead-of-time build in milliseconds.
KERNEL_MIN_BATCH = 1


def _use_kernel(ms: MultirotorStatics, heading: NDArray, engine: str) -> bool:
    if engine == "numpy":
        return False
    applicable = heading.ndim == 1 and len(ms.exits) == 1 and ms.thrust.closed_form
    if engine == "numba":
        if not applicable:
            raise VactsError("the compiled kernel needs one cable and a closed-form layout")
        return True
    if engine != "auto":
        raise VactsError(f"unknown engine {engine!r} (expected auto, numpy or numba)")
    return applicable and ms.size >= KERNEL_MIN_BATCH


_EXIT_KINDS = {"com": 0, "guide": 1, "drum": 2}


def _kernel_interval(ms, u, heading, samples, xtol) -> _SingleInterval:
    """One multirotor on the compiled kernel, in the world frame (heading as given)."""
    from ..kernels.dispatch import tension_intervals_kernel
    from ..kernels.packing import RESULT

    with np.errstate(invalid="ignore"):  # a NaN heading: reported by _finish, not warned
        cos, sin = np.cos(heading), np.sin(heading)
    const, cols, varying = _pack_one(ms, u, cos, sin)
    res = np.empty((1, len(RESULT), ms.size))
    offsets = np.array([0, len(cols)], dtype=np.int64)
    tension_intervals_kernel(const[None], cols, offsets, varying, int(samples), float(xtol), res)
    return _unpack(res[0])


def _unpack(r: NDArray) -> _SingleInterval:
    """A kernel result block (len(RESULT), B) as a :class:`_SingleInterval` (views)."""
    return _SingleInterval(
        lo=r[0],
        hi=r[1],
        limit_lo=r[2].astype(np.int8),
        limit_hi=r[3].astype(np.int8),
        status=r[4].astype(np.int8),
        pieces=r[5].astype(np.int64),
        window=r[6:8].T,
        thrust=r[8],
        hover_window=r[9:11].T,
    )


def _bcast(x: ArrayLike, shape: tuple[int, ...]) -> NDArray:
    """``np.broadcast_to(x, shape)``, or ``x`` itself when it has that shape already (the
    packing only reads it)."""
    return x if type(x) is np.ndarray and x.shape == shape else np.broadcast_to(x, shape)


def _one_value(a: NDArray) -> bool:
    """Whether an array of the batch holds one value for every design (a broadcast view)."""
    return a.ndim == 0 or a.shape[0] == 1 or a.strides[0] == 0


def _body_pack(ms: MultirotorStatics, B: int) -> tuple[NDArray, NDArray, NDArray]:
    """The kernel columns of the multirotor's body: weight, gravity, mass, x_G, the thrust
    factors and bounds, tension_min.

    When mass, x_G, gravity and tension_min are each one value for the whole batch (no
    override touches them), the pack is kept on the multirotor's :class:`ThrustModel` (which
    ``build_system`` reuses while no override touches the thrust), keyed by the bits of those
    values and B: a batch that sweeps only a winch or a cable re-packs its exit columns
    alone (~0.1 ms of a 256-design call per multirotor)."""
    from ..kernels.packing import pack

    th = ms.thrust
    mass, grav, tmin = np.asarray(ms.mass), np.asarray(ms.gravity), np.asarray(ms.tension_min)
    x_G = _bcast(ms.x_G, (B, 3))
    key = None
    if _one_value(mass) and _one_value(grav) and _one_value(tmin) and _one_value(x_G):
        bits = np.array([mass.flat[0], grav.flat[0], tmin.flat[0], *x_G[0]], dtype=float)
        key = (B, bits.tobytes())
        hit = th.__dict__.get("_body_packs", {}).get(key)
        if hit is not None:
            return hit
    factors = th.factors
    assert factors is not None  # the compiled kernels need the closed form
    bvec, amat = factors
    with np.errstate(divide="ignore"):
        if bvec.ndim == 2 and bvec.strides[0] == 0:  # one allocation for every design
            inv_b = np.broadcast_to(1.0 / bvec[:1], bvec.shape)
        else:
            inv_b = 1.0 / bvec
    if mass.ndim == 1 and grav.ndim == 1 and mass.strides[0] == 0 == grav.strides[0]:
        weight = np.broadcast_to(mass[:1] * grav[:1], mass.shape)  # one product: the same
    else:
        weight = mass * grav
    body = pack(
        B,
        w=weight,
        g=ms.gravity,
        mass=ms.mass,
        x_G=x_G,
        b=inv_b,
        A=amat,
        fmin=th.thrust_min,
        fmax=th.thrust_max,
        tmin=ms.tension_min,
    )
    if key is not None:
        memo = th.__dict__.get("_body_packs")
        if memo is None or len(memo) >= 16:
            memo = {}
            object.__setattr__(th, "_body_packs", memo)  # (a frozen dataclass: as factors)
        memo[key] = body
    return body


def statics_pack(ms: MultirotorStatics) -> tuple[NDArray, NDArray, NDArray]:
    """The kernel parameter columns of multirotor ``ms`` alone (everything but the cable
    direction, the heading and the search bound: :data:`~vacts_design.kernels.packing.LAYOUT`),
    packed once per :class:`MultirotorStatics` object and kept in its ``_cache`` (under a
    weak reference to the object, which a copy of the cache does not match): the body's
    columns (:func:`_body_pack`), then the cable exit's."""
    from ..kernels.packing import pack

    # the entry names its owner: dataclasses.replace copies the cache dict into the new
    # object, whose arrays differ
    owner, statics = ms._cache.get("pack", (None, None))
    if statics is None or owner is None or owner() is not ms:
        B = ms.size
        cab = ms.exits[0]
        statics = pack(
            B,
            _body_pack(ms, B),
            kind=_EXIT_KINDS[cab.kind],
            point=_bcast(cab.point, (B, 3)),
            offset=_bcast(cab.offset, (B, 3)),
            R_w=_bcast(cab.R_w, (B, 3, 3)),
            r_d=cab.drum_radius,
            x_off=cab.exit_offset,
            wind=cab.wind,
            tau_max=cab.torque_max,
        )
        ms._cache["pack"] = (weakref.ref(ms), statics)
    return statics


def _pack_one(ms, u, cos, sin):
    """Kernel parameter row (const, varying columns, values) of one single-cable multirotor
    (its own columns from :func:`statics_pack`)."""
    from ..kernels.packing import pack

    return pack(ms.size, statics_pack(ms), u=u, cos=cos, sin=sin, tup=ms.upper_search_bound(u))


#: Packed columns that may legitimately be infinite: the reciprocals 1/b_k (b_k = 0) and
#: an unbounded winch torque.
_MAY_BE_INF = np.zeros(51, dtype=bool)
_MAY_BE_INF[11:15] = True
_MAY_BE_INF[48] = True


def _packed_finite(const, cols, varying) -> NDArray[np.bool_]:
    """Designs whose packed parameters are finite (NaN never; inf only where allowed)."""
    c_ok = np.isfinite(const) | (_MAY_BE_INF & ~np.isnan(const))
    fixed = np.ones(len(const), dtype=bool)
    fixed[cols] = False
    if not c_ok[fixed].all():
        return np.zeros(varying.shape[1], dtype=bool)
    if not len(cols):
        return np.ones(varying.shape[1], dtype=bool)
    ok = np.isfinite(varying)
    allowed = _MAY_BE_INF[cols][:, None]
    if allowed.any():
        ok |= allowed & ~np.isnan(varying)
    return ok.all(axis=0)


def heading_frame(u: NDArray, heading: NDArray) -> NDArray[np.float64]:
    """World cable directions (B, 3) expressed in the heading frame (rotated by -ψ about z).

    The statics of a multirotor is invariant under a common rotation about the vertical of
    its cable direction and its heading (gravity is vertical), so a problem can be solved
    with heading 0 and this direction instead.
    """
    with np.errstate(invalid="ignore"):  # a non-finite heading is reported by the caller
        c, s = np.cos(heading), np.sin(heading)
    return np.stack([c * u[:, 0] + s * u[:, 1], c * u[:, 1] - s * u[:, 0], u[:, 2]], axis=-1)


def tension_intervals(
    statics: list[MultirotorStatics],
    us: list[NDArray],
    headings: list[NDArray],
    samples: int = DEFAULT_SAMPLES,
    xtol: float = 1e-12,
    engine: str = "auto",
    framed: list[NDArray | None] | None = None,
) -> list[_SingleInterval]:
    """Tension intervals of several single-cable multirotors of the same B designs.

    The same results as :func:`multirotor_tension_interval` for each multirotor (to the
    rounding of the heading-frame rotation).  On the compiled path every problem is put in
    its heading frame (:func:`heading_frame`; ``framed[j]`` gives that direction exactly,
    e.g. ``(sin θ, 0, cos θ)`` for a radial heading, or None to rotate ``us[j]``) and all
    multirotors go through one kernel call, in which a problem identical to an earlier
    multirotor's of the same design (a symmetric system) is solved once.
    """
    from ..kernels.dispatch import tension_intervals_kernel
    from ..kernels.packing import RESULT

    n = len(statics)
    heads = [np.asarray(h, dtype=float) for h in headings]
    if n == 0:
        return []
    B = statics[0].size
    use = all(_use_kernel(ms, h, engine) for ms, h in zip(statics, heads, strict=True))
    if not use:
        return [
            multirotor_tension_interval(ms, u, h, samples=samples, xtol=xtol, engine=engine)
            for ms, u, h in zip(statics, us, heads, strict=True)
        ]
    problems = tension_problems(statics, us, heads, framed)
    res = np.empty((len(problems.first), len(RESULT), B))
    # problems of different multirotors that coincide at some designs are still shared there
    tension_intervals_kernel(*problems.packed, int(samples), float(xtol), res)
    return complete_intervals(problems, statics, us, heads, res, samples, xtol, engine)[0]


@dataclass(frozen=True)
class TensionProblems:
    """The distinct single-cable problems of a batch, packed for the compiled kernels.

    ``packs[k]`` is :func:`_pack_one` of problem k (its multirotor in its heading frame),
    ``first[k]`` the multirotor it was first seen in, ``slot[j]`` the problem of multirotor j
    (twins share one); ``packed`` = ``(consts, cols, offsets, varying)``, the kernel's
    arguments.
    """

    packs: list[tuple]
    first: list[int]
    slot: list[int]
    packed: tuple[NDArray[np.float64], NDArray[np.int64], NDArray[np.int64], NDArray[np.float64]]


def tension_problems(
    statics: list[MultirotorStatics],
    us: list[NDArray],
    heads: list[NDArray],
    framed: list[NDArray | None] | None = None,
) -> TensionProblems:
    """The first half of :func:`tension_intervals` on the compiled path: every multirotor's
    problem in its heading frame, twins found, the distinct ones packed."""
    framed = framed or [None] * len(statics)
    # a twin multirotor (the same statics object, an equal cable direction in the heading
    # frame) is the same problem for every design: it is packed and searched once
    packs: list[tuple] = []
    first: list[int] = []  # the multirotor each distinct problem was first seen in
    slot: list[int] = []
    seen: list[tuple[MultirotorStatics, NDArray]] = []
    for j, (ms, u, h, uf) in enumerate(zip(statics, us, heads, framed, strict=True)):
        uf = heading_frame(u, h) if uf is None else uf
        twin = next(
            (
                k
                for k, (m2, u2) in enumerate(seen)
                if m2 is ms and (u2 is uf or np.array_equal(u2, uf))
            ),
            None,
        )
        if twin is None:
            slot.append(len(packs))
            packs.append(_pack_one(ms, uf, 1.0, 0.0))
            first.append(j)
            seen.append((ms, uf))
        else:
            slot.append(twin)
    consts = np.stack([p[0] for p in packs])
    cols = np.concatenate([p[1] for p in packs]).astype(np.int64)
    offsets = np.cumsum([0] + [len(p[1]) for p in packs]).astype(np.int64)
    varying = np.concatenate([p[2] for p in packs], axis=0)
    return TensionProblems(packs, first, slot, (consts, cols, offsets, varying))


def complete_intervals(
    problems: TensionProblems,
    statics: list[MultirotorStatics],
    us: list[NDArray],
    heads: list[NDArray],
    res: NDArray[np.float64],
    samples: int = DEFAULT_SAMPLES,
    xtol: float = 1e-12,
    engine: str = "auto",
) -> tuple[list[_SingleInterval], NDArray[np.bool_]]:
    """The second half of :func:`tension_intervals`: the kernel's result blocks ``res``
    (one per problem) as intervals, with the second look of :func:`_finish` (denser search
    of the designs without a feasible sample, non-finite inputs).  Also returns the designs
    that second look changed (B,)."""
    distinct = []
    touched = np.zeros(res.shape[-1], dtype=bool)
    for k, j in enumerate(problems.first):
        single = _unpack(res[k])
        const, c, v = problems.packs[k]
        ok = _packed_finite(const, c, v) & np.isfinite(heads[j])
        touched |= ~ok | (single.status == STATUSES.index("empty"))
        touched |= (single.status == STATUSES.index("cannot_hover")) & np.isnan(single.hi)
        distinct.append(_finish(statics[j], us[j], heads[j], single, samples, xtol, engine, ok))
    return [distinct[k] for k in problems.slot], touched


@dataclass(frozen=True)
class _SingleInterval:
    lo: NDArray
    hi: NDArray
    limit_lo: NDArray
    limit_hi: NDArray
    status: NDArray
    pieces: NDArray
    window: NDArray
    thrust: NDArray
    hover_window: NDArray


def multirotor_tension_interval(
    ms: MultirotorStatics,
    u: NDArray,
    heading: NDArray,
    samples: int = DEFAULT_SAMPLES,
    xtol: float = 1e-12,
    engine: str = "auto",
) -> _SingleInterval:
    """Tension interval of the single cable of multirotor ``ms`` (world direction ``u``).

    ``heading`` has shape (B,) or (B, H) (several candidate headings per design, as used by
    :func:`optimal_heading`); results then have shape (B, H).

    ``engine``: ``'numpy'`` (the batched array reference), ``'numba'`` (the compiled kernel
    of :mod:`~vacts_design.kernels.tension_search`, closed-form thrust windows only) or
    ``'auto'`` (the kernel for batches of at least :data:`KERNEL_MIN_BATCH` designs when it
    applies).
    """
    heading = np.asarray(heading, dtype=float)
    res = _search(ms, u, heading, samples, xtol, engine)
    if heading.ndim != 1:
        return res
    return _finish(ms, u, heading, res, samples, xtol, engine)


#: Sampling points of the second search given to a cable whose first search found no
#: feasible sample: a narrow tension set can lie between the first samples.
DENSE_SAMPLES = 65


def _finish(
    ms, u, heading, res: _SingleInterval, samples, xtol, engine, finite=None
) -> _SingleInterval:
    """Second look at the designs the first search called empty, and non-finite inputs.

    * A set narrower than the sampling step can fall between samples: designs with no
      feasible sample are searched again with :data:`DENSE_SAMPLES` points.
    * Designs still empty whose thrust window is empty at every dense sample are classified
      as ``moment`` (the propellers cannot produce the moment at any thrust).
    * Designs with non-finite inputs get status ``error`` and limit ``non_finite``.
    """
    empty = res.status == STATUSES.index("empty")
    empty |= (res.status == STATUSES.index("cannot_hover")) & np.isnan(res.hi)
    idx = np.flatnonzero(empty)
    if len(idx) and samples < DENSE_SAMPLES:
        sub = _take(ms, idx)
        again = _search(sub, u[idx], heading[idx], DENSE_SAMPLES, xtol, engine)
        found = ~np.isnan(again.hi)
        for name in _SingleInterval.__dataclass_fields__:
            arr = getattr(res, name)
            arr[idx[found]] = getattr(again, name)[found]
        still = idx[~found]
        if len(still):
            sub = _take(ms, still)
            frac = np.linspace(0.0, 1.0, DENSE_SAMPLES)
            lo_t = sub.tension_min[:, None]
            ts = lo_t + (sub.upper_search_bound(u[still])[:, None] - lo_t) * frac
            sl = sub.slacks(ts, u[still], heading[still][:, None])
            moment = sl["window_empty"].all(axis=1)
            code = np.where(moment, np.int8(LIMITS.index("moment")), np.int8(6))
            res.limit_lo[still] = code
            res.limit_hi[still] = code
    bad = ~(_finite_inputs(ms, u, heading) if finite is None else finite)
    if np.any(bad):
        res.status[bad] = STATUSES.index("error")
        res.limit_lo[bad] = LIMITS.index("non_finite")
        res.limit_hi[bad] = LIMITS.index("non_finite")
        for name in ("lo", "hi", "thrust"):
            getattr(res, name)[bad] = np.nan
        res.window[bad] = np.nan
    return res


def _finite_inputs(ms: MultirotorStatics, u: NDArray, heading: NDArray) -> NDArray[np.bool_]:
    """Designs whose statics inputs are all finite (an unbounded torque may be +inf)."""
    B = ms.size

    def fin(x, allow_inf=False):
        x = np.asarray(x, dtype=float)
        if x.ndim and x.shape[0] == B and x.strides[0] == 0:
            x = x[:1]  # a broadcast constant: check it once
        ok = np.isfinite(x) | (allow_inf & (x == np.inf))
        ok = ok.reshape(len(x), -1).all(axis=1) if x.ndim else np.atleast_1d(ok)
        return np.broadcast_to(ok, (B,))

    ok = fin(ms.mass) & fin(ms.x_G) & fin(ms.gravity) & fin(ms.tension_min)
    ok &= fin(ms.thrust.M) & fin(ms.thrust.thrust_min) & fin(ms.thrust.thrust_max)
    ok &= fin(u) & fin(heading)
    for e in ms.exits:
        ok &= fin(e.point) & fin(e.offset) & fin(e.R_w) & fin(e.drum_radius)
        ok &= fin(e.exit_offset) & fin(e.wind) & fin(e.torque_max, allow_inf=True)
    return ok


def _search(ms, u, heading, samples, xtol, engine) -> _SingleInterval:
    """One interval search (sampling + end refinement) on the chosen engine."""
    if _use_kernel(ms, heading, engine):
        return _kernel_interval(ms, u, heading, samples, xtol)
    extra = heading.ndim - 1

    def fun(t):
        hd = heading[(...,) + (None,) * (t.ndim - heading.ndim)]
        return _slack_min(ms.slacks(t, u, hd))

    lead = heading.shape
    ex = (slice(None),) + (None,) * extra
    start = np.broadcast_to(ms.tension_min[ex], lead)
    stop = np.broadcast_to(ms.upper_search_bound(u)[ex], lead)
    res = feasible_interval(fun, start, stop, samples=samples, xtol=xtol)

    def at(t):
        hd = heading[(...,) + (None,) * (t.ndim - heading.ndim)]
        return ms.slacks(t, u, hd)

    pts = np.stack(
        [
            np.nan_to_num(res.lo_outside, nan=0.0),
            np.nan_to_num(res.hi_outside, nan=0.0),
            np.nan_to_num(res.hi, nan=0.0),
            np.zeros(lead),
        ],
        axis=-1,
    )
    s = at(pts)
    code = _binding(s)
    limit_lo = np.where(res.lo_at_start, np.int8(4), code[..., 0])
    limit_hi = np.where(res.hi_at_end, np.int8(0), code[..., 1])
    limit_lo = np.where(res.empty, np.int8(6), limit_lo).astype(np.int8)
    limit_hi = np.where(res.empty, np.int8(6), limit_hi).astype(np.int8)
    hover_ok = (s["hi"][..., 3] >= 0) & ~s["window_empty"][..., 3]
    status = np.zeros(lead, dtype=np.int8)
    status = np.where(res.split, np.int8(2), status)
    status = np.where(res.empty, np.int8(1), status)
    status = np.where(~hover_ok, np.int8(3), status)
    window = np.stack([s["fz_min"][..., 2], s["fz_max"][..., 2]], axis=-1)
    window = np.where(res.empty[..., None], np.nan, window)
    hover = np.stack([s["fz_min"][..., 3], s["fz_max"][..., 3]], axis=-1)
    return _SingleInterval(
        lo=res.lo,
        hi=res.hi,
        limit_lo=limit_lo,
        limit_hi=limit_hi,
        status=status.astype(np.int8),
        pieces=res.pieces,
        window=window,
        thrust=np.where(res.empty, np.nan, s["thrust"][..., 2]),
        hover_window=hover,
    )


def _take(ms: MultirotorStatics, idx: NDArray) -> MultirotorStatics:
    """The designs ``idx`` of a multirotor batch (repeats allowed)."""
    th = ms.thrust
    exits = [
        CableExit(
            e.kind,
            e.point[idx],
            e.offset[idx],
            e.R_w[idx],
            e.drum_radius[idx],
            e.exit_offset[idx],
            e.wind[idx],
            e.torque_max[idx],
        )
        for e in ms.exits
    ]
    return MultirotorStatics(
        mass=ms.mass[idx],
        x_G=ms.x_G[idx],
        gravity=ms.gravity[idx],
        thrust=ThrustModel(th.M[idx], th.thrust_min[idx], th.thrust_max[idx], th.method),
        exits=exits,
        tension_min=ms.tension_min[idx],
    )


def optimal_heading(
    ms: MultirotorStatics,
    u: NDArray,
    grid: int = 72,
    iterations: int = 40,
    samples: int = DEFAULT_SAMPLES,
    xtol: float = 1e-12,
) -> NDArray[np.float64]:
    """Heading ψ (rad) maximising the upper tension bound of the multirotor's cable.

    A grid of ``grid`` headings over [-π, π) locates the best one, then golden-section search
    refines it inside the neighbouring grid cells (``yaw: optimal``, SPEC §2).  Designs whose
    tension set is empty at every heading keep the radial heading.
    """
    B = ms.size
    psi = np.linspace(-np.pi, np.pi, grid, endpoint=False)
    # every (design, heading) pair as one design of a larger batch: the compiled path applies
    rep = _take(ms, np.repeat(np.arange(B), grid))
    # many small evaluations follow: use the compiled kernel whenever it applies
    engine = "numba" if (len(ms.exits) == 1 and ms.thrust.closed_form) else "numpy"
    his = multirotor_tension_interval(
        rep, np.repeat(u, grid, axis=0), np.tile(psi, B), samples=samples, xtol=xtol,
        engine=engine,
    ).hi.reshape(B, grid)  # fmt: skip
    his = np.where(np.isnan(his), -np.inf, his)
    best = psi[np.argmax(his, axis=-1)]
    step = 2 * np.pi / grid
    a = best - step
    b = best + step
    ratio = (np.sqrt(5.0) - 1.0) / 2.0

    def value(p):
        hi = multirotor_tension_interval(ms, u, p, samples=samples, xtol=xtol, engine=engine).hi
        return np.where(np.isnan(hi), -np.inf, hi)

    c = b - ratio * (b - a)
    d = a + ratio * (b - a)
    fc, fd = value(c), value(d)
    for _ in range(iterations):  # golden section: one new evaluation per iteration
        left = fc >= fd  # the maximum lies in [a, d]
        a, b = np.where(left, a, c), np.where(left, d, b)
        x = np.where(left, b - ratio * (b - a), a + ratio * (b - a))
        fx = value(x)
        c, d, fc, fd = (
            np.where(left, x, d),
            np.where(left, c, x),
            np.where(left, fx, fd),
            np.where(left, fc, fx),
        )
    out = 0.5 * (a + b)
    all_empty = ~np.isfinite(his).any(axis=-1)
    radial = np.arctan2(u[:, 1], u[:, 0])
    out = np.where(all_empty, radial, out)
    return (out + np.pi) % (2 * np.pi) - np.pi


def pair_tension_polygon(
    ms: MultirotorStatics,
    u1: NDArray,
    u2: NDArray,
    heading: NDArray,
    directions: int = 33,
    samples: int = DEFAULT_SAMPLES,
    xtol: float = 1e-12,
) -> tuple[NDArray[np.float64], NDArray[np.bool_], NDArray[np.bool_]]:
    """Feasible tension set of a multirotor carrying two cables (s_j = 2), as a polygon.

    Rays leave the corner ``(tension_min, tension_min)`` at ``directions`` angles in
    [0, π/2]; along each ray the first feasible piece is found as in
    :func:`feasible_interval`.  The polygon spanned by the corner points of every ray is an
    inner approximation of the (convex, SPEC §2) tension set that converges as the number of
    directions grows.

    Returns
    -------
    points : ndarray, shape (B, 2·directions, 2)
        Start and end point of the feasible piece of each ray (NaN for rays with none).
    empty : ndarray of bool, shape (B,)
        No ray meets the feasible set.
    split : ndarray of bool, shape (B,)
        Some ray meets it in more than one piece (the set is not convex).
    """
    alpha = np.linspace(0.0, np.pi / 2, directions)
    d = np.stack([np.cos(alpha), np.sin(alpha)], axis=-1)  # (A, 2)
    B = ms.size
    heading = np.asarray(heading, dtype=float)
    c = ms.tension_min

    def fun(s):  # s: (B, A, k)
        t1 = c[:, None, None] + s * d[None, :, None, 0]
        t2 = c[:, None, None] + s * d[None, :, None, 1]
        sl = ms.slacks_multi([t1, t2], [u1, u2], heading[:, None, None])
        return _slack_min(sl)

    stop = np.broadcast_to((ms.upper_search_bound() - c)[:, None], (B, directions))
    res = feasible_interval(fun, np.zeros((B, directions)), stop, samples=samples, xtol=xtol)
    lo = res.lo[..., None] * d[None]
    hi = res.hi[..., None] * d[None]
    pts = np.concatenate([lo, hi], axis=1) + c[:, None, None]
    return pts, res.empty.all(axis=1), res.split.any(axis=1)  # type: ignore[return-value]  # numpy stubs: np.bool for any ndim; these are 2-d
