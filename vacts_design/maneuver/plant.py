"""The multibody plant: a payload (point mass or rigid body), n rigid multirotors, m winches
and cables.

State of one run (``Layout``; world frame, SI units)::

    p, v_p            payload position and velocity                     (3, 3)
                      (rigid body: of its centre of mass C)
    x_G, v_G          centre of mass of multirotor j (with its winches)  (n·3, n·3)
    q                 attitude quaternion [w, x, y, z] body → world       (n·4)
    ω                 angular velocity, body frame                        (n·3)
    l, l̇              paid-out cable length of each winch and its rate   (m, m)
    q_p, ω_p          rigid body only: payload attitude quaternion        (4, 3)
                      [w, x, y, z] and angular velocity, payload frame

Physics (Newton-Euler about each centre of mass; the paper's eqs. 12-13, 18-21 without their
simplifications):

* payload (eq. 12): ``m_p p̈ = m_p g + f_e + Σ t_i u_i``; a rigid body (eq. 13, about its
  centre of mass C, payload frame): ``I_C ω̇_p + ω_p × I_C ω_p = Σ ρ_i × (t_i R_pᵀ u_i)``,
  ``ρ_i = x_Bi − x_C`` from C to the attachment B_i, the cable pulling at B_i (f_e acts at
  C).  Its orientation is a unit quaternion, renormalised after every attitude tick
  (:meth:`Plant.project`);
* multirotor j (eqs. 20-21): ``m_j ẍ_G = m_j g + f_z R e_z − Σ t_k u_k`` and
  ``I_j ω̇ + ω × I_j ω = m_prop + (−x_G) × f_z e_z + Σ r_k × (−t_k Rᵀ u_k)``, where
  ``r_k = x_Ik − x_G`` joins the centre of mass to the point where cable k leaves the
  multirotor (the guide point: the cable's moment on the multirotor, the VACTS effect, is in
  the dynamics) and ``m_prop`` is the propellers' moment about the centroid J (eq. 29);
* winch i (eq. 18): a first-order velocity servo, ``l̈ = (l̇* − l̇) / T_s`` towards its
  target speed ``l̇*`` (the speed–torque limit is applied to ``l̇*`` by the caller);
* cables: inextensible while taut, ``|x_I − p| = l``; the tensions are the Lagrange
  multipliers of these constraints, solved at every right-hand side evaluation from their
  second derivatives (``K t = q_free − (l̇² + l l̈ − |ḋ|²) / |d|``, ``K`` the constraint-space
  inverse mass matrix, symmetric positive definite; a rigid payload adds
  ``σ_iᵀ I_C⁻¹ σ_k``, ``σ_i = ρ_i × R_pᵀu_i``); a slack cable exerts no force.  Two cables
  on one multirotor (s_j = 2) are two constraint rows sharing its mass and inertia.

Every array carries a leading axis of runs (N): one state vector holds every run of a batch,
so the Python cost of a step does not grow with N.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from . import compiled as _k

__all__ = [
    "Inputs",
    "Layout",
    "Plant",
    "energy",
    "momentum",
    "quat_to_rot",
    "rot_to_quat",
]

_Array = NDArray[np.float64]


@dataclass(frozen=True)
class Layout:
    """Where each part of a run's state lives in its state vector (length :attr:`size`)."""

    n: int
    m: int
    rigid: bool = False
    """A rigid payload: its attitude ``q_p (4), ω_p (3)`` follow the cables' lengths."""

    @property
    def size(self) -> int:
        return 6 + 13 * self.n + 2 * self.m + (7 if self.rigid else 0)

    @property
    def payload_offset(self) -> int:
        """Where ``q_p`` starts (rigid payload)."""
        return 6 + 13 * self.n + 2 * self.m

    def payload_attitude(self, Y: _Array) -> tuple[_Array, _Array]:
        """Views ``q_p (N, 4)``, ``ω_p (N, 3)`` (payload frame) of a rigid payload."""
        o = self.payload_offset
        return Y[:, o : o + 4], Y[:, o + 4 : o + 7]

    def split(self, Y: _Array) -> tuple[_Array, ...]:
        """Views ``p, v_p (N, 3); x_G, v_G (N, n, 3); q (N, n, 4); ω (N, n, 3); l, l̇ (N, m)``."""
        n, m = self.n, self.m
        N = Y.shape[0]
        a = 6 + 3 * n
        b = a + 3 * n
        c = b + 4 * n
        d = c + 3 * n
        return (
            Y[:, 0:3],
            Y[:, 3:6],
            Y[:, 6:a].reshape(N, n, 3),
            Y[:, a:b].reshape(N, n, 3),
            Y[:, b:c].reshape(N, n, 4),
            Y[:, c:d].reshape(N, n, 3),
            Y[:, d : d + m],
            Y[:, d + m : d + 2 * m],
        )

    def join(self, p, vp, xG, vG, q, w, l, ld, qp=None, wp=None) -> _Array:
        """The state array ``(N, size)`` of its parts (inverse of :meth:`split`; a rigid
        payload's ``q_p, ω_p`` last)."""
        N = p.shape[0]
        parts = [p, vp, xG, vG, q, w, l, ld]
        if self.rigid:
            parts += [qp, wp]
        return np.concatenate([np.reshape(x, (N, -1)) for x in parts], axis=1)


def quat_to_rot(q: _Array) -> _Array:
    """Rotation matrices ``(..., 3, 3)`` of quaternions ``[w, x, y, z]`` (normalised here)."""
    q = q / np.sqrt(np.sum(q * q, axis=-1, keepdims=True))
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    xx, yy, zz = x * x, y * y, z * z
    xy, xz, yz = x * y, x * z, y * z
    wx, wy, wz = w * x, w * y, w * z
    R = np.empty((*q.shape[:-1], 3, 3))
    R[..., 0, 0] = 1 - 2 * (yy + zz)
    R[..., 0, 1] = 2 * (xy - wz)
    R[..., 0, 2] = 2 * (xz + wy)
    R[..., 1, 0] = 2 * (xy + wz)
    R[..., 1, 1] = 1 - 2 * (xx + zz)
    R[..., 1, 2] = 2 * (yz - wx)
    R[..., 2, 0] = 2 * (xz - wy)
    R[..., 2, 1] = 2 * (yz + wx)
    R[..., 2, 2] = 1 - 2 * (xx + yy)
    return R


def rot_to_quat(R: _Array) -> _Array:
    """Quaternions ``[w, x, y, z]`` (w ≥ 0) of rotation matrices ``(..., 3, 3)``."""
    from scipy.spatial.transform import Rotation

    flat = np.asarray(R, dtype=float).reshape(-1, 3, 3)
    xyzw = Rotation.from_matrix(flat).as_quat()
    q = np.concatenate([xyzw[:, 3:], xyzw[:, :3]], axis=1)
    q = np.where(q[:, :1] < 0, -q, q)
    return q.reshape(*np.shape(R)[:-2], 4)


@dataclass
class Inputs:
    """What the controller holds on the plant between two attitude ticks (N runs)."""

    thrust: _Array
    """Total propeller thrust ``f_z`` along body z, (N, n), N."""
    moment: _Array
    """Propeller moment about the centroid J, body frame, (N, n, 3), N·m."""
    winch_speed: _Array
    """Servo target speed ``l̇*`` (after every limit), (N, m), m/s."""
    taut: NDArray[np.bool_]
    """Which cables are taut (constrained), (N, m)."""


@dataclass
class Plant:
    """Parameters of N runs of one system structure (n multirotors, m cables).

    Only the payload mass and the external force differ between runs (Monte Carlo draws);
    every other parameter is the system config's.
    """

    n: int
    m: int
    quad: NDArray[np.intp]
    """Multirotor of each cable, (m,)."""
    payload_mass: _Array
    """True payload mass of each run, (N,), kg."""
    external_force: _Array
    """Constant external force on the payload, (N, 3), N."""
    mass: _Array
    """m_j = m_q + s_j m_w, (n,), kg."""
    inertia: _Array
    """Principal moments about the centre of mass, body axes, (n, 3), kg m²."""
    com: _Array
    """Centre of mass x_G in the multirotor frame (origin the centroid J), (n, 3), m."""
    exit: _Array
    """Cable exit point x_I in its multirotor's frame, (m, 3), m."""
    servo_time_constant: _Array
    """T_s of each winch's speed loop, (m,), s (ignored without winches)."""
    winched: bool
    """VACTS (winches) or ACTS (fixed lengths)."""
    gravity: _Array = field(default_factory=lambda: np.array([0.0, 0.0, -9.81]))
    payload_inertia: _Array | None = None
    """Rigid payload: inertia about its centre of mass, payload frame, (3, 3), kg m²
    (None: a point mass)."""
    payload_com: _Array | None = None
    """Rigid payload: centre of mass x_C in the payload frame (origin P), (3,), m."""
    attachments: _Array | None = None
    """Rigid payload: attachment point x_Bi of each cable, payload frame, (m, 3), m."""

    def __post_init__(self) -> None:
        self.rigid = self.payload_inertia is not None
        self.layout = Layout(self.n, self.m, self.rigid)
        if self.rigid:
            assert self.payload_com is not None and self.attachments is not None
            self.payload_inertia = np.ascontiguousarray(self.payload_inertia, dtype=float)
            self.payload_inertia_inv = np.ascontiguousarray(np.linalg.inv(self.payload_inertia))
            self.payload_com = np.asarray(self.payload_com, dtype=float)
            # ρ_i = x_Bi − x_C, payload frame
            self.rho = np.ascontiguousarray(self.attachments - self.payload_com, dtype=float)
        else:
            self.payload_inertia_inv = np.eye(3)
            self.rho = np.zeros((self.m, 3))
        # never None (the kernels' arguments; identity and zero for a point mass)
        self._Ip: _Array = np.eye(3) if self.payload_inertia is None else self.payload_inertia
        self._xC: _Array = np.zeros(3) if self.payload_com is None else self.payload_com
        E = np.zeros((self.n, self.m))
        E[self.quad, np.arange(self.m)] = 1.0
        self.incidence = E
        self.quad = np.ascontiguousarray(self.quad, dtype=np.intp)
        self.arm = np.ascontiguousarray(self.exit - self.com[self.quad])  # r = x_I − x_G, body
        self._memo: tuple[Inputs, bytes, dict] | None = None

    @property
    def runs(self) -> int:
        return int(self.payload_mass.shape[0])

    # ----------------------------------------------------------------------------------
    # geometry
    # ----------------------------------------------------------------------------------
    def cables(self, Y: _Array) -> dict[str, _Array]:
        """Cable geometry of states ``Y (N, S)``: length ``|d|`` of ``d = x_I − x_B`` (the
        payload point: the point mass, or the attachment B_i of a rigid body), direction
        ``u = d/|d|`` (payload → multirotor), stretch rate ``u·ḋ − l̇``, moment arm
        ``s = r × Rᵀu`` (multirotor body frame) and ``σ = ρ × R_pᵀu`` (payload frame; 0 for a
        point mass)."""
        N, m = Y.shape[0], self.m
        dist = np.empty((N, m))
        u = np.empty((N, m, 3))
        rate = np.empty((N, m))
        s = np.empty((N, m, 3))
        sp = np.empty((N, m, 3))
        _k.geometry(Y, self.n, m, self.quad, self.arm, self.rigid, self.rho, dist, u, rate, s, sp)
        return {"dist": dist, "u": u, "rate": rate, "s": s, "sigma": sp}

    def payload_frame(self, Y: _Array) -> tuple[_Array, _Array, _Array, _Array]:
        """The payload frame of states ``Y``: origin ``x_P`` and its velocity (N, 3), rotation
        ``R_p`` (N, 3, 3) and world angular velocity ``ω_p`` (N, 3); a point mass is its own
        frame (identity, zero rate)."""
        p, vp = self.layout.split(Y)[:2]
        N = Y.shape[0]
        if not self.rigid:
            return p, vp, np.broadcast_to(np.eye(3), (N, 3, 3)), np.zeros((N, 3))
        qp, wb = self.layout.payload_attitude(Y)
        Rp = quat_to_rot(qp)
        w = np.einsum("nab,nb->na", Rp, wb)
        rc = Rp @ self._xC
        return p - rc, vp - np.cross(w, rc), Rp, w

    def constraint_matrix(self, Y: _Array, r: int) -> _Array:
        """``K = J M⁻¹ Jᵀ`` of every cable of run ``r`` (m, m): the impulse a unit tension
        change of cable k makes in the stretch rate of cable i."""
        geo = self.cables(Y)
        u, s = geo["u"][r], geo["s"][r]
        q = self.quad
        uu = u @ u.T
        K = uu / self.payload_mass[r]
        same = q[:, None] == q[None, :]
        rot = (s / self.inertia[q]) @ s.T
        K = K + np.where(same, uu / self.mass[q][:, None] + rot, 0.0)
        if self.rigid:
            sg = geo["sigma"][r]
            K = K + sg @ self.payload_inertia_inv @ sg.T
        return K

    # ----------------------------------------------------------------------------------
    # the right-hand side
    # ----------------------------------------------------------------------------------
    def evaluate(self, Y: _Array, inp: Inputs) -> dict[str, _Array]:
        """State derivative and cable tensions of states ``Y (N, S)`` under ``inp``.

        Returns ``dY (N, S)``, ``tension (N, m)`` (N; 0 for slack cables), the payload
        acceleration ``a_p (N, 3)`` (a rigid body's: of its centre of mass), the winch
        acceleration ``ldd (N, m)``, and ``dist``, ``u`` of :meth:`cables`.
        """
        N, m = Y.shape[0], self.m
        dY = np.empty_like(Y)
        ten = np.empty((N, m))
        ap = np.empty((N, 3))
        ldd = np.empty((N, m))
        dist = np.empty((N, m))
        u = np.empty((N, m, 3))
        _k.evaluate(
            Y, inp.thrust, inp.moment, inp.winch_speed, inp.taut, self.payload_mass,
            self.external_force, self.mass, self.inertia, self.com, self.arm, self.quad,
            self.servo_time_constant, self.winched, self.gravity, self.rigid, self._Ip,
            self.payload_inertia_inv, self.rho, dY, ten, ap, ldd, dist, u,
        )  # fmt: skip
        return {"dY": dY, "tension": ten, "a_p": ap, "ldd": ldd, "dist": dist, "u": u}

    def rhs_function(self, inp: Inputs):
        """``f(t, y)`` for :func:`scipy.integrate.solve_ivp` (flat state of all runs); the
        last evaluation is remembered for the event functions, which ask for the tensions
        at the states the integrator has just evaluated."""
        S = self.layout.size

        def f(_t: float, y: _Array) -> _Array:
            out = self._evaluate_memo(y.reshape(-1, S), inp)
            return out["dY"].reshape(-1)

        return f

    def _evaluate_memo(self, Y: _Array, inp: Inputs) -> dict[str, _Array]:
        key = Y.tobytes()
        memo = self._memo
        if memo is not None and memo[0] is inp and memo[1] == key:
            return memo[2]
        out = self.evaluate(Y, inp)
        self._memo = (inp, key, out)
        return out

    def tension_event(self, inp: Inputs):
        """Event function: the smallest tension of a taut cable over all runs (terminal,
        falling): a cable that reaches zero tension goes slack."""
        S = self.layout.size
        any_taut = bool(inp.taut.any())

        def ev(_t: float, y: _Array) -> float:
            if not any_taut:
                return 1.0
            t = self._evaluate_memo(y.reshape(-1, S), inp)["tension"]
            return float(np.min(np.where(inp.taut, t, np.inf)))

        ev.terminal = True  # type: ignore[attr-defined]  # solve_ivp reads these attributes
        ev.direction = -1.0  # type: ignore[attr-defined]
        return ev

    def taut_event(self, inp: Inputs, slack_tol: float):
        """Event function: the largest ``|d| − l − slack_tol`` of a slack cable (terminal,
        rising): a slack cable that becomes taut again is caught by an impulse."""
        S = self.layout.size
        ol = 6 + 13 * self.n  # where l starts (a rigid payload's q_p, ω_p come after l̇)
        slack = ~inp.taut
        any_slack = bool(slack.any())

        def ev(_t: float, y: _Array) -> float:
            if not any_slack:
                return -1.0
            Y = y.reshape(-1, S)
            gap = self.cables(Y)["dist"] - Y[:, ol : ol + self.m] - slack_tol
            return float(np.max(np.where(slack, gap, -np.inf)))

        ev.terminal = True  # type: ignore[attr-defined]
        ev.direction = 1.0  # type: ignore[attr-defined]
        return ev

    # ----------------------------------------------------------------------------------
    # impulses and projection
    # ----------------------------------------------------------------------------------
    def velocity_impulse(self, Y: _Array, active: NDArray[np.bool_]) -> tuple[_Array, _Array]:
        """Impulses that make the active cables' stretch rate ``u·ḋ − l̇`` zero (inelastic,
        minimal in the kinetic-energy metric ``J M⁻¹ Jᵀ``), applied to a copy of ``Y``:
        returns the new states and the impulses ``(N, m)`` (N·s; positive = the cable pulls,
        as a tension does)."""
        Y = np.array(Y, dtype=float, copy=True, order="C")
        lam = np.zeros(active.shape)
        _k.impulse(
            Y, active, self.payload_mass, self.mass, self.inertia, self.arm, self.quad,
            self.rigid, self.payload_inertia_inv, self.rho, lam,
        )  # fmt: skip
        return Y, lam

    def project(self, Y: _Array, taut: NDArray[np.bool_], iterations: int = 2) -> _Array:
        """Drift control: move the taut cables back onto ``|d| = l`` (translations of the
        payload and multirotors, mass-weighted, Gauss-Newton) and their stretch rate to
        ``l̇`` (:meth:`velocity_impulse`), and renormalise the quaternions (a rigid payload's
        too)."""
        lay = self.layout
        Y = np.array(Y, dtype=float, copy=True, order="C")
        q = lay.split(Y)[4]
        q /= np.sqrt(np.sum(q * q, axis=-1, keepdims=True))
        if self.rigid:
            qp = lay.payload_attitude(Y)[0]
            qp /= np.sqrt(np.sum(qp * qp, axis=-1, keepdims=True))
        if not taut.any():
            return Y
        _k.project_positions(
            Y, taut, self.payload_mass, self.mass, self.arm, self.quad, self.rigid, self.rho,
            iterations,
        )  # fmt: skip
        Y, _ = self.velocity_impulse(Y, taut)
        return Y

    def constraint_error(self, Y: _Array, taut: NDArray[np.bool_]) -> _Array:
        """``|d| − l`` of the taut cables (0 for slack ones), (N, m), m."""
        l = self.layout.split(Y)[6]
        return np.where(taut, self.cables(Y)["dist"] - l, 0.0)


def energy(plant: Plant, Y: _Array) -> _Array:
    """Kinetic + gravitational energy of each run, (N,), J (winch work not included)."""
    p, vp, xG, vG, _, w, _, _ = plant.layout.split(Y)
    g = plant.gravity
    ke = 0.5 * plant.payload_mass * np.sum(vp * vp, axis=-1)
    ke = ke + 0.5 * np.sum(plant.mass * np.sum(vG * vG, axis=-1), axis=-1)
    ke = ke + 0.5 * np.sum(plant.inertia * w * w, axis=(-1, -2))
    if plant.rigid:
        wp = plant.layout.payload_attitude(Y)[1]
        ke = ke + 0.5 * np.einsum("na,ab,nb->n", wp, plant._Ip, wp)
    pe = -plant.payload_mass * (p @ g) - np.sum(plant.mass * (xG @ g), axis=-1)
    return ke + pe


def momentum(plant: Plant, Y: _Array) -> tuple[_Array, _Array]:
    """Linear momentum (N, 3) and angular momentum about the origin (N, 3) of each run."""
    p, vp, xG, vG, q, w, _, _ = plant.layout.split(Y)
    mp = plant.payload_mass[:, None]
    m = plant.mass[None, :, None]
    P = mp * vp + np.sum(m * vG, axis=1)
    R = quat_to_rot(q)
    spin = np.einsum("njab,njb->nja", R, plant.inertia * w)
    L = mp * np.cross(p, vp) + np.sum(m * np.cross(xG, vG) + spin, axis=1)
    if plant.rigid:
        qp, wp = plant.layout.payload_attitude(Y)
        L = L + np.einsum("nab,nb->na", quat_to_rot(qp), wp @ plant._Ip.T)
    return P, L
