"""Closed-loop simulation: the sampled-data loop around the plant, batched over runs.

Time is integer ticks: the controller (eqs. 30-31) runs at ``rate``, the attitude loop at
``attitude_rate`` (a multiple of it); commands are held between ticks, and the integrator
(:func:`scipy.integrate.solve_ivp`) is restarted at every attitude tick, so no adaptive
step spans a discontinuity of the inputs.  Inside a tick a cable whose tension reaches zero
ends the integration (a terminal event): it goes slack and the rest of the tick is
integrated; a slack cable that becomes taut again is caught by an inelastic impulse
(:meth:`~vacts_design.maneuver.plant.Plant.velocity_impulse`).  After every tick the state is
projected back onto the cable constraints (drift control; the error before the projection
is logged as ``constraint_error_m``).

Monte Carlo: run ``r`` draws its disturbances from ``numpy.random.default_rng([seed, r])``
(payload mass error, a constant external force from the box, measurement noise at every
controller tick), so a run's draws do not depend on the other runs or on ``--jobs``.  The
runs of a batch (``integrator.batch``, fixed by the study, never by ``--jobs``) share one
state vector and one step-size sequence; a run's time series therefore depends on the
batch it was integrated in, within the integrator's tolerances, and on nothing else.
"""

from __future__ import annotations

import dataclasses
import itertools
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.integrate import solve_ivp

from ..base.errors import ComputationError
from ..model.dynamics import tension_distribution
from ..model.geometry import cable_direction, rot_z, rpy_matrix
from ..model.statics import attitude
from ..model.system import build_system
from .controller import Controller, PayloadBody, rpy_of
from .plant import Inputs, Plant, quat_to_rot, rot_to_quat
from .rest import (
    cable_exits,
    payload_body,
    radial_headings,
    rigid_rest,
    rigid_start,
    world_directions,
)
from .spec import ManeuverStudy, initial_task
from .trajectory import Trajectory

__all__ = ["Setup", "draw_disturbances", "equilibrium", "setup_from_study", "simulate_batch"]

_Array = NDArray[np.float64]

#: Events (slack / taut switches) allowed in one attitude tick before the run is declared
#: chattering (a Zeno-like sequence of impulses the model cannot resolve).
MAX_EVENTS_PER_TICK = 50
#: A slack cable re-engages when ``|d| − l`` exceeds this (m).
SLACK_TOLERANCE = 1e-12
#: Tension (N) and impulse (N s) below which a taut cable is released at a tick's start.
RELEASE_TOLERANCE = 1e-9


@dataclass
class Setup:
    """Everything a batch of runs needs, built once from a study (:func:`setup_from_study`)."""

    name: str
    n: int
    m: int
    quad: NDArray[np.intp]
    ticks: int
    rate: int
    attitude_rate: int
    trajectory: Trajectory
    controller: Controller
    payload_mass: float
    mass: _Array
    inertia: _Array
    com: _Array
    exit: _Array
    servo_time_constant: _Array
    drum_inertia: _Array
    winched: bool
    gravity: _Array
    heading_mode: tuple[str, ...]
    heading_fixed: _Array
    integrator: dict[str, Any]
    settle_ticks: int
    disturbances: dict[str, Any]
    system: dict = field(repr=False, default_factory=dict)
    payload: PayloadBody | None = None
    """A rigid payload (None: a point mass)."""
    pair_positions: _Array | None = None
    """Rigid payload with two cables on a multirotor: the multirotors' centroids at the
    start (n, 3), where :func:`rigid_rest` holds the multirotors carrying two cables."""

    @property
    def lead(self) -> int:
        """Payload coordinates at the head of the task vector: 3 (point mass) or 6."""
        return 3 if self.payload is None else 6

    @property
    def times(self) -> _Array:
        """Controller tick times (K + 1,), s: exact multiples of 1/rate."""
        return np.arange(self.ticks + 1) / self.rate

    def headings(self, xd: _Array) -> _Array:
        """Heading ψ of each multirotor (T, n) along the desired trajectory ``xd`` (T, k)."""
        return headings(self.quad, self.heading_mode, self.heading_fixed, xd, self.lead)


def headings(
    quad: NDArray[np.intp], modes: Sequence[str], fixed: _Array, xd: _Array, lead: int = 3
) -> _Array:
    """Heading ψ of each multirotor (T, n) along the desired trajectory ``xd`` (T, k):
    ``radial`` follows the desired azimuth of its cable (a rigid payload: the world azimuth
    of its cable, or of its two cables' sum), a fixed yaw stays, ``optimal`` keeps the
    heading the wrench analysis finds at the initial configuration (``fixed``)."""
    out = np.broadcast_to(fixed, (xd.shape[0], len(modes))).copy()
    if lead == 6:
        radial = radial_headings(quad, world_directions(xd, len(quad)), len(modes))
        for j, mode in enumerate(modes):
            if mode == "radial":
                out[:, j] = radial[:, j]
        return out
    for j, mode in enumerate(modes):
        if mode == "radial":
            i = int(np.flatnonzero(quad == j)[0])
            out[:, j] = xd[:, 3 + 2 * i]
    return out


def setup_from_study(study: ManeuverStudy) -> Setup:
    """A :class:`Setup` from a validated maneuver study."""
    x0 = initial_task(study.system)
    for i, v in study.start:
        x0[i] = v
    traj = Trajectory.build(x0, [(s.start, s.duration, s.targets) for s in study.segments])
    return build_setup(
        study.system,
        traj,
        study.controller,
        study.integrator,
        study.disturbances,
        study.ticks,
        name=study.name,
        source=study.source,
        settle_ticks=study.settle_ticks,
    )


def build_setup(
    system: dict,
    trajectory: Trajectory,
    controller: dict,
    integrator: dict,
    disturbances: dict,
    ticks: int,
    *,
    name: str = "maneuver",
    source: str = "<system>",
    settle_ticks: int = 0,
) -> Setup:
    """The plant's and the controller's parameters from a validated system config."""
    sysb = build_system(system, size=1, source=source)
    from ..model.pipeline import evaluate_batch

    n, m = sysb.n_multirotors, sysb.n_cables
    quad = np.array(sysb.cable_quadrotor, dtype=np.intp)
    rigid = sysb.dim == 6
    if len(set(quad.tolist())) != m and not rigid:
        raise ComputationError(
            f"{source}: the maneuver simulator needs one cable per multirotor "
            "(two cables on one multirotor need a rigid-body payload)"
        )
    winched = sysb.architecture == "vacts"
    g = float(sysb.gravity[0])
    gvec = np.array([0.0, 0.0, -g])
    mass = np.array([ms.mass[0] for ms in sysb.multirotors])
    com = np.array([ms.x_G[0] for ms in sysb.multirotors])
    quads = system["quadrotors"]
    inertia = np.array([q["inertia"] for q in quads], dtype=float)
    alloc = np.stack([ms.thrust.M[0] for ms in sysb.multirotors])
    fmin = np.array([ms.thrust.thrust_min[0] for ms in sysb.multirotors])
    fmax = np.array([ms.thrust.thrust_max[0] for ms in sysb.multirotors])
    mp = float(sysb.payload_mass[0])
    # the wrench analysis' headings at the initial configuration (yaw: optimal keeps them)
    heading0 = evaluate_batch(sysb, metrics=("capacity_margin",), source=source).tension.heading[0]
    modes = []
    fixed = np.zeros(n)
    for j in range(n):
        mode = sysb.yaw_mode[j]
        modes.append(mode)
        fixed[j] = sysb.yaw_angle[0, j] if mode == "fixed" else heading0[j]
    body = payload_body(sysb) if rigid else None
    pair_positions = None
    x_t = trajectory.initial
    if not rigid:
        u0 = cable_direction(x_t[3 : 3 + 2 * m : 2], x_t[4 : 4 + 2 * m : 2])
        t0 = _hover_tensions(u0, mp, g)
        psi0 = headings(quad, modes, fixed, x_t[None])[0]
        f0 = t0[:, None] * u0 + (mass * g)[quad][:, None] * np.array([0.0, 0.0, 1.0])
        R0 = attitude(f0, psi0[quad])  # per cable: its multirotor's rest attitude
    else:
        u0 = world_directions(x_t[None], m)[0]
        psi0 = headings(quad, modes, fixed, x_t[None], 6)[0]
        R0 = np.broadcast_to(rot_z(psi0), (n, 3, 3))[quad]  # level: the first guess
    ex = cable_exits(sysb, system, quad, R0, u0)
    if rigid:
        assert body is not None
        delta, pair_positions = rigid_start(ex, body, x_t, quad, mass, modes, fixed, mp, gvec)
        if pair_positions is not None:
            trajectory = trajectory.shifted(delta)
    exit_pt, tpt, drum_r, tmax = ex.point, ex.torque_per_tension, ex.drum_radius, ex.torque_max
    w0, ts, jd = ex.no_load_speed, ex.time_constant, ex.drum_inertia
    c = controller
    ctrl = Controller(
        n=n,
        m=m,
        quad=quad,
        payload_mass=mp,
        mass=mass,
        inertia=inertia,
        com=com,
        exit=exit_pt,
        gravity=gvec,
        kp=float(c["natural_frequency"]) ** 2,
        kd=2.0 * float(c["damping"]) * float(c["natural_frequency"]),
        kc=float(c["winch_gain"]),
        winch_limit=float(c["winch_limit"]),
        attitude_frequency=float(c["attitude_frequency"]),
        attitude_damping=float(c["attitude_damping"]),
        moment_feedforward=bool(c["moment_feedforward"]),
        allocation=alloc,
        thrust_min=fmin,
        thrust_max=fmax,
        drum_radius=drum_r,
        torque_per_tension=tpt,
        torque_max=tmax,
        no_load_speed=w0,
        winched=winched,
        payload=body,
    )
    return Setup(
        name=name,
        n=n,
        m=m,
        quad=quad,
        ticks=int(ticks),
        rate=int(c["rate"]),
        attitude_rate=int(c["attitude_rate"]),
        trajectory=trajectory,
        controller=ctrl,
        payload_mass=mp,
        mass=mass,
        inertia=inertia,
        com=com,
        exit=exit_pt,
        servo_time_constant=ts,
        drum_inertia=jd,
        winched=winched,
        gravity=gvec,
        heading_mode=tuple(modes),
        heading_fixed=fixed,
        integrator=dict(integrator),
        settle_ticks=int(settle_ticks),
        disturbances=dict(disturbances),
        system=system,
        payload=body,
        pair_positions=pair_positions,
    )


def _hover_tensions(u: _Array, mp: Any, g: float) -> _Array:
    """Tensions holding the payload at rest, ``t = W⁺ m_p |g| e_z`` (eq. 14), (..., m)."""
    W = np.swapaxes(u, -1, -2)
    mp = np.asarray(mp, dtype=float)
    c = mp[..., None] * np.array([0.0, 0.0, g])
    return tension_distribution(W, np.eye(3), None, c).tension


# --------------------------------------------------------------------------------------
# disturbances
# --------------------------------------------------------------------------------------
@dataclass
class Draws:
    """The disturbances of N runs."""

    runs: NDArray[np.int64]
    payload_mass: _Array
    external_force: _Array
    noise: _Array | None
    """(N, K + 1, 2, n + 1, 3): position and velocity noise of the payload and the
    multirotors at every controller tick, or None."""


def draw_disturbances(setup: Setup, runs: Sequence[int]) -> Draws:
    """Each run's draws from its own generator ``default_rng([seed, run])``, in a fixed
    order: mass factor, external force, measurement noise."""
    d = setup.disturbances
    seed = int(d["seed"])
    e = float(d["mass_error"])
    force = d["external_force"]
    noise = d["measurement_noise"]
    N = len(runs)
    mass = np.empty(N)
    fe = np.zeros((N, 3))
    nz = None
    if noise is not None and (noise["position"] > 0 or noise["velocity"] > 0):
        nz = np.zeros((N, setup.ticks + 1, 2, setup.n + 1, 3))
    for k, r in enumerate(runs):
        rng = np.random.default_rng([seed, int(r)])
        mass[k] = setup.payload_mass * (1.0 + e * rng.uniform(-1.0, 1.0))
        box = rng.uniform(0.0, 1.0, 3)
        if force is not None:
            f = np.asarray(force, dtype=float)
            fe[k] = f[:, 0] + box * (f[:, 1] - f[:, 0]) if f.ndim == 2 else f
        if nz is not None and noise is not None:
            z = rng.standard_normal((setup.ticks + 1, 2, setup.n + 1, 3))
            nz[k] = z * np.array([noise["position"], noise["velocity"]])[None, :, None, None]
    return Draws(np.asarray(runs, dtype=np.int64), mass, fe, nz)


# --------------------------------------------------------------------------------------
# the initial state
# --------------------------------------------------------------------------------------
def equilibrium(setup: Setup, plant: Plant) -> tuple[_Array, Inputs]:
    """Rest at the start of the trajectory, for each run's true payload mass and external
    force: tensions of eq. (14), thrust vectors of eq. (20), attitudes from thrust and
    heading, propeller moments of eq. (21), every velocity zero."""
    if setup.payload is not None:
        return _rigid_equilibrium(setup, plant)
    m, n, quad = setup.m, setup.n, setup.quad
    x = setup.trajectory.initial
    N = plant.runs
    g = -setup.gravity[2]
    u = cable_direction(x[3 : 3 + 2 * m : 2], x[4 : 4 + 2 * m : 2])  # (m, 3)
    uN = np.broadcast_to(u, (N, m, 3))
    W = np.swapaxes(uN, -1, -2)
    c = plant.payload_mass[:, None] * np.array([0.0, 0.0, g]) - plant.external_force
    t = tension_distribution(W, np.eye(3), None, c).tension  # (N, m)
    tu = t[..., None] * uN
    f = np.einsum("jm,nma->nja", plant.incidence, tu)
    f[..., 2] += setup.mass * g
    psi = setup.headings(x[None])[0]
    R = attitude(f, np.broadcast_to(psi, (N, n)))
    p = np.broadcast_to(x[:3], (N, 3)).copy()
    l = np.broadcast_to(x[3 + 2 * m :], (N, m)).copy()
    # multirotor centroid J from the loop closure (eq. 1), then its centre of mass
    xJ = np.empty((N, n, 3))
    rI = np.einsum("nmab,mb->nma", R[:, quad], setup.exit)
    xJ[:, quad] = p[:, None, :] + l[..., None] * uN - rI
    xG = xJ + np.einsum("njab,jb->nja", R, setup.com)
    q = rot_to_quat(R)
    zeros3 = np.zeros((N, 3))
    Y = plant.layout.join(
        p, zeros3, xG, np.zeros((N, n, 3)), q, np.zeros((N, n, 3)), l, np.zeros((N, m))
    )
    fz = np.sqrt(np.sum(f * f, axis=-1))
    ub = np.einsum("nmba,nmb->nma", R[:, quad], uN)
    cable = np.cross(setup.exit, t[..., None] * ub)
    weight = -(setup.mass * g)[None, :, None] * R[..., 2, :]  # m_j Rᵀ g
    mom = -np.cross(setup.com, weight) + np.einsum("jm,nma->nja", plant.incidence, cable)
    inp = Inputs(fz, mom, np.zeros((N, m)), np.ones((N, m), dtype=bool))
    return Y, inp


def _rigid_equilibrium(setup: Setup, plant: Plant) -> tuple[_Array, Inputs]:
    """:func:`equilibrium` of a rigid payload (:func:`rigid_rest`): the payload at rest in
    its start pose, its centre of mass in the state."""
    assert setup.payload is not None
    m, n, quad = setup.m, setup.n, setup.quad
    x = setup.trajectory.initial
    N = plant.runs
    g = -setup.gravity[2]
    rest = rigid_rest(
        x, setup.payload, quad, setup.mass, setup.exit, setup.gravity, setup.heading_mode,
        setup.heading_fixed, plant.payload_mass, plant.external_force, setup.pair_positions,
    )  # fmt: skip
    t, uw, R, xJ, f = rest["t"], rest["u"], rest["R"], rest["xJ"], rest["f"]
    Rp = rpy_matrix(x[3:6])
    pC = np.broadcast_to(x[:3] + Rp @ setup.payload.com, (N, 3)).copy()
    qp = np.broadcast_to(rot_to_quat(Rp), (N, 4)).copy()
    xG = xJ + np.einsum("njab,jb->nja", R, setup.com)
    z3 = np.zeros((N, 3))
    Y = plant.layout.join(
        pC, z3, xG, np.zeros((N, n, 3)), rot_to_quat(R), np.zeros((N, n, 3)), rest["l"],
        np.zeros((N, m)), qp, z3,
    )  # fmt: skip
    fz = np.sqrt(np.sum(f * f, axis=-1))
    ub = np.einsum("nmba,nmb->nma", R[:, quad], uw)
    cable = np.cross(setup.exit, t[..., None] * ub)
    weight = -(setup.mass * g)[None, :, None] * R[..., 2, :]  # m_j Rᵀ g
    mom = -np.cross(setup.com, weight) + np.einsum("jm,nma->nja", plant.incidence, cable)
    inp = Inputs(fz, mom, np.zeros((N, m)), np.ones((N, m), dtype=bool))
    return Y, inp


def make_plant(setup: Setup, draws: Draws) -> Plant:
    body = setup.payload
    return Plant(
        n=setup.n,
        m=setup.m,
        quad=setup.quad,
        payload_mass=draws.payload_mass,
        external_force=draws.external_force,
        mass=setup.mass,
        inertia=setup.inertia,
        com=setup.com,
        exit=setup.exit,
        servo_time_constant=setup.servo_time_constant,
        winched=setup.winched,
        gravity=setup.gravity,
        payload_inertia=None if body is None else body.inertia,
        payload_com=None if body is None else body.com,
        attachments=None if body is None else body.attachments,
    )


# --------------------------------------------------------------------------------------
# integration of one attitude tick
# --------------------------------------------------------------------------------------
@dataclass
class TickStats:
    events: int = 0
    slack_events: int = 0
    taut_events: int = 0
    impulse: float = 0.0
    released: int = 0
    steps: int = 0
    rhs: int = 0
    last_step: float | None = None


def _with_taut(inp: Inputs, taut: NDArray[np.bool_]) -> Inputs:
    return Inputs(inp.thrust, inp.moment, inp.winch_speed, taut)


def lcp(K: _Array, b: _Array, tol: float = 1e-12) -> NDArray[np.bool_]:
    """Support of the solution of the linear complementarity problem ``x ≥ 0``,
    ``w = K x − b ≥ 0``, ``xᵀw = 0`` (K symmetric positive definite: the solution is
    unique), by enumeration of the supports, largest first.

    With ``b`` the cables' stretch rates this is the inelastic impulse of several cables
    becoming taut at once (no cable pushes, none keeps stretching); with ``b`` their
    stretch accelerations without tension, the set of cables that stay taut."""
    m = b.shape[0]
    scale = tol * max(1.0, float(np.max(np.abs(b)))) if m else tol
    for size in range(m, -1, -1):
        for S in itertools.combinations(range(m), size):
            sel = np.zeros(m, dtype=bool)
            sel[list(S)] = True
            x = np.zeros(m)
            if size:
                x[sel] = np.linalg.solve(K[np.ix_(sel, sel)], b[sel])
            w = K @ x - b
            if np.all(x[sel] >= -scale) and np.all(w[~sel] >= -scale):
                return sel
    raise ComputationError("no consistent set of taut cables (degenerate constraint matrix)")


def settle(plant: Plant, Y: _Array, inp: Inputs, stats: TickStats) -> tuple[_Array, Inputs]:
    """Make the set of taut cables consistent at the start of an integration.

    Where nothing is inconsistent (every taut cable pulls, no slack cable is stretched and
    stretching) nothing is done.  Else, for that run: the cables that are taut or at their
    length (``|d| ≥ l − SLACK_TOLERANCE``) get the inelastic impulse of the impulse
    complementarity problem (:func:`lcp`), then the taut set is that of the acceleration
    complementarity problem (tensions ≥ 0, no slack cable stretching)."""
    taut: NDArray[np.bool_] = inp.taut
    l = plant.layout.split(Y)[6]
    geo = plant.cables(Y)
    gap = geo["dist"] - l
    catch = np.any(~taut & (gap > 0.5 * SLACK_TOLERANCE) & (geo["rate"] > 0.0), axis=1)
    catch = np.asarray(catch, dtype=bool)
    t = plant.evaluate(Y, inp)["tension"]
    release = np.asarray(np.any(taut & (t < -RELEASE_TOLERANCE), axis=1), dtype=bool)
    rows = np.flatnonzero(catch | release)
    if rows.size == 0:
        return Y, inp
    taut = taut.copy()
    Y = Y.copy()
    for r in (int(x) for x in rows):
        sub = _sub_plant(plant, r)
        near = np.asarray(taut[r] | (gap[r] > -SLACK_TOLERANCE), dtype=bool)
        idx = np.flatnonzero(near)
        if catch[r]:
            K = sub.constraint_matrix(Y[r : r + 1], 0)[np.ix_(idx, idx)]
            hit = np.zeros(plant.m, dtype=bool)
            hit[idx[lcp(K, geo["rate"][r, idx])]] = True
            Yr, lam = sub.velocity_impulse(Y[r : r + 1], hit[None])
            stats.impulse = max(stats.impulse, float(np.max(lam)))
            Y[r] = Yr[0]
        # the stretch accelerations without tension, b = K t of the all-near solution
        tn = sub.evaluate(Y[r : r + 1], _with_taut(_row(inp, r), near[None]))["tension"][0]
        K = sub.constraint_matrix(Y[r : r + 1], 0)[np.ix_(idx, idx)]
        keep = np.zeros(plant.m, dtype=bool)
        keep[idx[lcp(K, K @ tn[idx])]] = True
        stats.released += int(np.sum(taut[r] & ~keep))
        taut[r] = keep
    Y = plant.project(Y, taut)
    return Y, _with_taut(inp, taut)


def _row(inp: Inputs, r: int) -> Inputs:
    return Inputs(
        inp.thrust[r : r + 1],
        inp.moment[r : r + 1],
        inp.winch_speed[r : r + 1],
        inp.taut[r : r + 1],
    )


def _sub_plant(plant: Plant, r: int) -> Plant:
    """The plant of run ``r`` alone."""
    return Plant(
        n=plant.n,
        m=plant.m,
        quad=plant.quad,
        payload_mass=plant.payload_mass[r : r + 1],
        external_force=plant.external_force[r : r + 1],
        mass=plant.mass,
        inertia=plant.inertia,
        com=plant.com,
        exit=plant.exit,
        servo_time_constant=plant.servo_time_constant,
        winched=plant.winched,
        gravity=plant.gravity,
        payload_inertia=plant.payload_inertia,
        payload_com=plant.payload_com,
        attachments=plant.attachments,
    )


def integrate_tick(
    plant: Plant,
    Y: _Array,
    inp: Inputs,
    t0: float,
    t1: float,
    options: dict[str, Any],
    stats: TickStats,
) -> tuple[_Array, Inputs]:
    """Integrate ``[t0, t1]`` with the held inputs, handling slack and re-engagement events."""
    t = t0
    method, rtol, atol = options["method"], float(options["rtol"]), float(options["atol"])
    shape = Y.shape
    events = 0
    while True:
        Y, inp = settle(plant, Y, inp, stats)
        fun = plant.rhs_function(inp)
        evs = [plant.tension_event(inp), plant.taut_event(inp, SLACK_TOLERANCE)]
        if t1 - t <= 1e-12 * max(1.0, abs(t1)):
            return Y, inp
        first = stats.last_step
        if first is not None:
            first = min(first, t1 - t) if first > 0 else None
        sol = solve_ivp(
            fun,
            (t, t1),
            Y.reshape(-1),
            method=method,
            rtol=rtol,
            atol=atol,
            events=evs,
            first_step=first,
        )
        stats.rhs += int(sol.nfev)
        steps = np.diff(sol.t)
        stats.steps += int(steps.size)
        if steps.size:
            big = steps[-1] if steps.size == 1 else max(steps[-1], steps[-2])
            stats.last_step = float(big)
        if sol.status == -1:
            raise ComputationError(f"the integrator failed at t = {t:.6g} s: {sol.message}")
        if sol.status == 0:
            return sol.y[:, -1].reshape(shape), inp
        events += 1
        stats.events += 1
        if events > MAX_EVENTS_PER_TICK:
            raise ComputationError(
                f"more than {MAX_EVENTS_PER_TICK} slack/taut switches between "
                f"t = {t0:.6g} s and {t1:.6g} s: a cable chatters (slack tensions near zero "
                "that the inextensible-cable model cannot resolve)"
            )
        taut = inp.taut.copy()
        t_ev, y_ev = sol.t_events, sol.y_events
        assert t_ev is not None and y_ev is not None  # events were given
        if len(t_ev[0]):
            t = float(t_ev[0][0])
            Y = y_ev[0][0].reshape(shape)
            ten = plant.evaluate(Y, inp)["tension"]
            k = np.argmin(np.where(taut, ten, np.inf))
            r, i = np.unravel_index(k, taut.shape)
            taut[r, i] = False
            stats.slack_events += 1
        else:
            t = float(t_ev[1][0])
            Y = y_ev[1][0].reshape(shape)
            stats.taut_events += 1  # settle() applies the impulse
        inp = _with_taut(inp, taut)
        if t >= t1:
            return Y, inp


# --------------------------------------------------------------------------------------
# the closed loop
# --------------------------------------------------------------------------------------
def _columns_shape(setup: Setup, N: int) -> dict[str, tuple[int, ...]]:
    K1, n, m = setup.ticks + 1, setup.n, setup.m
    n_p = setup.controller.allocation.shape[-1]
    shapes = {
        "payload_position": (N, K1, 3),
        "payload_velocity": (N, K1, 3),
        "payload_acceleration": (N, K1, 3),
        "multirotor_position": (N, K1, n, 3),
        "multirotor_tilt": (N, K1, n),
        "cable_length": (N, K1, m),
        "cable_distance": (N, K1, m),
        "azimuth": (N, K1, m),
        "inclination": (N, K1, m),
        "tension": (N, K1, m),
        "thrust_setpoint": (N, K1, n),
        "thrust": (N, K1, n),
        "propeller_command": (N, K1, n, n_p),
        "propeller_thrust": (N, K1, n, n_p),
        "winch_speed_command": (N, K1, m),
        "winch_speed_limit": (N, K1, m),
        "winch_speed_clipped": (N, K1, m),
        "winch_speed": (N, K1, m),
        "winch_torque": (N, K1, m),
        "constraint_error": (N, K1),
    }
    if setup.payload is not None:
        shapes.update(
            {
                "payload_orientation": (N, K1, 3),
                "payload_angular_velocity": (N, K1, 3),
                "payload_angular_acceleration": (N, K1, 3),
                "payload_com_acceleration": (N, K1, 3),
                "attachment_position": (N, K1, m, 3),
            }
        )
    return shapes


_FLAGS = ("winch_saturated", "slack", "propeller_saturated")


def simulate_batch(
    setup: Setup,
    runs: Sequence[int],
    *,
    progress: Callable[[int], None] | None = None,
    draws: Draws | None = None,
    initial: tuple[_Array, Inputs] | None = None,
) -> dict[str, Any]:
    """Simulate the runs ``runs`` together (one state vector) and return their logs.

    Every logged array has the runs first and the K + 1 controller ticks second (see
    :func:`_columns_shape`); flags are true when the event happened at any attitude tick of
    the controller period that starts at that tick.  ``initial`` replaces the rest state of
    :func:`equilibrium` (the tests' perturbations).
    """
    t_start = time.perf_counter()
    draws = draws if draws is not None else draw_disturbances(setup, runs)
    plant = make_plant(setup, draws)
    ctrl = setup.controller
    N, n, m = len(runs), setup.n, setup.m
    K = setup.ticks
    sub = setup.attitude_rate // setup.rate
    times = setup.times
    xd, vd, ad = setup.trajectory(times)
    psi = setup.headings(xd)
    lay = plant.layout
    if initial is None and setup.settle_ticks > 0:
        # hover the start configuration first (the disturbances but no measurement noise):
        # t = 0 is the closed loop's own rest, not the ideal equilibrium of eq. 14
        hold = dataclasses.replace(
            setup,
            ticks=setup.settle_ticks,
            settle_ticks=0,
            trajectory=Trajectory(setup.trajectory.initial, ()),
        )
        quiet = dataclasses.replace(draws, noise=None)
        initial = simulate_batch(hold, runs, draws=quiet)["_final"]
    Y, inp = equilibrium(setup, plant) if initial is None else initial
    log = {k: np.full(shape, np.nan) for k, shape in _columns_shape(setup, N).items()}
    flags = {k: np.zeros((N, K + 1, m if k != "propeller_saturated" else n), bool) for k in _FLAGS}
    stats = TickStats()
    o = setup.lead
    L = slice(o + 2 * m, o + 3 * m)
    rigid = setup.payload is not None
    noise = draws.noise
    drift = np.zeros(N)
    for k in range(K + 1):
        p, vp, xG, vG, q, w, l, ld = lay.split(Y)
        R = quat_to_rot(q)
        rc = np.einsum("njab,jb->nja", R, setup.com)
        xJ = xG - rc
        vJ = vG - np.cross(np.einsum("njab,njb->nja", R, w), rc)
        Rp = wp = None
        if rigid:
            p, vp, Rp, wp = plant.payload_frame(Y)  # the frame origin P, not C
        pm, vpm, xJm, vJm = p, vp, xJ, vJ
        if noise is not None:
            pm, vpm = p + noise[:, k, 0, 0], vp + noise[:, k, 1, 0]
            xJm, vJm = xJ + noise[:, k, 0, 1:], vJ + noise[:, k, 1, 1:]
        meas = ctrl.measure(pm, vpm, xJm, vJm, R, w, Rp, wp)
        tension = plant.evaluate(Y, inp)["tension"]
        f_des = ctrl.thrust_command(meas, xd[k : k + 1], vd[k : k + 1], ad[k : k + 1])
        cmd, limit, clipped = ctrl.winch_command(meas, vd[k, L], xd[k, L], tension)
        if not np.all(np.isfinite(f_des)):
            raise ComputationError(
                f"the simulation diverged at t = {times[k]:.6g} s (non-finite thrust command)"
            )
        log["payload_position"][:, k] = p
        log["payload_velocity"][:, k] = vp
        log["multirotor_position"][:, k] = xJ
        log["multirotor_tilt"][:, k] = np.degrees(np.arccos(np.clip(R[..., 2, 2], -1, 1)))
        log["cable_length"][:, k] = l
        log["winch_speed"][:, k] = ld
        log["thrust_setpoint"][:, k] = np.sqrt(np.sum(f_des * f_des, axis=-1))
        log["winch_speed_command"][:, k] = cmd
        log["winch_speed_limit"][:, k] = limit
        log["winch_speed_clipped"][:, k] = clipped
        flags["winch_saturated"][:, k] = np.abs(cmd) > limit if setup.winched else False
        for s in range(sub):
            if s > 0:
                p, vp, xG, vG, q, w, l, ld = lay.split(Y)
                R = quat_to_rot(q)
            ev = plant.evaluate(Y, inp)
            tension = ev["tension"]
            att = ctrl.attitude_command(
                f_des, np.broadcast_to(psi[k], (N, n)), R, w, tension, ev["u"]
            )
            if setup.winched:
                avail = ctrl.available_speed(tension)
                target = np.clip(clipped, -avail, avail)
            else:
                target = np.zeros((N, m))
            inp = Inputs(att["thrust"], att["moment"], target, inp.taut)
            if s == 0:
                ev = plant.evaluate(Y, inp)
                log["tension"][:, k] = ev["tension"]
                log["payload_acceleration"][:, k] = ev["a_p"]
                log["cable_distance"][:, k] = ev["dist"]
                u = ev["u"]
                if rigid:
                    assert Rp is not None and wp is not None and setup.payload is not None
                    u = np.einsum("nba,nmb->nma", Rp, u)  # the payload frame: the task's angles
                    log["payload_orientation"][:, k] = np.degrees(rpy_of(Rp))
                    log["payload_angular_velocity"][:, k] = wp
                    wdot = lay.payload_attitude(ev["dY"])[1]
                    log["payload_angular_acceleration"][:, k] = np.einsum("nab,nb->na", Rp, wdot)
                    log["payload_com_acceleration"][:, k] = ev["a_p"]
                    rB = np.einsum("nab,mb->nma", Rp, setup.payload.attachments)
                    log["attachment_position"][:, k] = p[:, None, :] + rB
                    log["payload_acceleration"][:, k] = _origin_acceleration(
                        ev["a_p"],
                        Rp,
                        wp,
                        log["payload_angular_acceleration"][:, k],
                        setup.payload.com,
                    )
                log["azimuth"][:, k] = np.degrees(np.arctan2(u[..., 1], u[..., 0]))
                log["inclination"][:, k] = np.degrees(np.arccos(np.clip(u[..., 2], -1, 1)))
                log["thrust"][:, k] = att["thrust"]
                log["propeller_command"][:, k] = att["command"]
                log["propeller_thrust"][:, k] = att["propellers"]
                jr = np.where(ctrl.drum_radius > 0, ctrl.drum_radius, 1.0)
                log["winch_torque"][:, k] = np.where(
                    ctrl.drum_radius > 0,
                    ctrl.torque_per_tension * ev["tension"] + setup.drum_inertia * ev["ldd"] / jr,
                    0.0,
                )
                log["constraint_error"][:, k] = drift
                drift = np.zeros(N)
            flags["propeller_saturated"][:, k] |= att["saturated"]
            flags["slack"][:, k] |= ~inp.taut
            if k == K:
                break
            t0 = (k * sub + s) / setup.attitude_rate
            t1 = (k * sub + s + 1) / setup.attitude_rate
            Y, inp = integrate_tick(plant, Y, inp, t0, t1, setup.integrator, stats)
            flags["slack"][:, k] |= ~inp.taut
            if not np.all(np.isfinite(Y)):
                raise ComputationError(f"the simulation diverged at t = {t1:.6g} s")
            err = np.max(np.abs(plant.constraint_error(Y, inp.taut)), axis=1)
            drift = np.maximum(drift, err)
            Y = plant.project(Y, inp.taut)
        if progress is not None:
            progress(k)
    out: dict[str, Any] = {"time": times, "runs": draws.runs, "_final": (Y, inp)}
    out.update(log)
    out.update(flags)
    out["payload_position_desired"] = xd[:, :3]
    out["cable_length_desired"] = xd[:, L]
    out["azimuth_desired"] = np.degrees(xd[:, o : o + 2 * m : 2])
    out["inclination_desired"] = np.degrees(xd[:, o + 1 : o + 2 * m : 2])
    if rigid:
        out["payload_orientation_desired"] = np.degrees(xd[:, 3:6])
    out["winch_speed_desired"] = vd[:, L]
    out["payload_mass"] = draws.payload_mass
    out["external_force"] = draws.external_force
    out["stats"] = {
        "wall_s": time.perf_counter() - t_start,
        "simulated_s": float(times[-1]),
        "settle_s": setup.settle_ticks / setup.rate,
        "runs": N,
        "attitude_ticks": K * sub,
        "integrator_steps": stats.steps,
        "rhs_evaluations": stats.rhs,
        "events": stats.events,
        "slack_events": stats.slack_events,
        "taut_events": stats.taut_events,
        "released_at_tick_start": stats.released,
        "largest_impulse_Ns": stats.impulse,
    }
    return out


def _origin_acceleration(a_C: _Array, Rp: _Array, w: _Array, alpha: _Array, com: _Array):
    """Acceleration of the payload frame's origin P from its centre of mass's:
    ``a_P = a_C − α × r − ω × (ω × r)``, ``r = R_p x_C`` (world)."""
    r = np.einsum("nab,b->na", Rp, com)
    return a_C - np.cross(alpha, r) - np.cross(w, np.cross(w, r))


def concat_batches(batches: list[dict[str, Any]]) -> dict[str, Any]:
    """Join the logs of several batches (run axis first), in the order given."""
    if len(batches) == 1:
        return batches[0]
    out: dict[str, Any] = {}
    for key, value in batches[0].items():
        if key == "_final":
            continue
        if key in ("time",) or (isinstance(value, np.ndarray) and key.endswith("_desired")):
            out[key] = value
        elif key == "stats":
            st = {
                k: sum(b["stats"][k] for b in batches) for k in value if k != "largest_impulse_Ns"
            }
            st["largest_impulse_Ns"] = max(b["stats"]["largest_impulse_Ns"] for b in batches)
            st["simulated_s"] = value["simulated_s"]
            st["settle_s"] = value["settle_s"]
            out[key] = st
        else:
            out[key] = np.concatenate([b[key] for b in batches], axis=0)
    return out


def batches(runs: int, size: int) -> list[list[int]]:
    """Runs ``0 … runs − 1`` in consecutive batches of ``size`` (the last may be shorter)."""
    return [list(range(a, min(a + size, runs))) for a in range(0, runs, size)]
