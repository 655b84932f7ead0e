"""The paper's centralized controller (Sec. III), batched over runs.

* **Desired thrust** (eq. 30): ``f^d = D_q (ẍ_t^d + k_d (ẋ_t^d − ẋ_t) + k_p (x_t^d − x_t)) + G_q``
  on the full task state ``x_t = [x_p, φ_i, θ_i, l_i]`` (SPEC §6), with ``D_q``, ``G_q`` of
  eqs. (25-26) from :mod:`vacts_design.model.dynamics` evaluated at the measured state
  (``k_p = ω_n²``, ``k_d = 2ζω_n``).  The task state is computed from measured positions and
  velocities through the loop closure (eq. 1), as the paper does from motion capture.
* **Rigid payload**: ``x_t = [x_p, (roll, pitch, yaw), φ_i, θ_i, l_i]`` (SPEC §6: the
  orientation after ``x_p``; angles of the cables in the payload frame, as eq. 1 writes
  them), its rate in eq. (4)'s form ``[ẋ_p, ω_p, φ̇_i, θ̇_i, l̇_i]`` (``ω_p`` the world angular
  velocity).  The orientation's PD term is on SO(3): ``e_R = log(R_d R_pᵀ)^∨`` (the world
  rotation vector that takes the measured attitude to the desired one; exact in angle, so a
  rotation about a fixed axis decays exactly as the chosen second-order system), with
  ``ė = ω_d − ω_p`` and the feed-forward ``ω̇_d``; ``ω_d``, ``ω̇_d`` follow from the desired
  roll/pitch/yaw and their rates (Z-Y-X, :func:`angular_rates`).  ``D_q``, ``G_q`` use the
  6-D wrench matrix (eq. 16), the forward Jacobian with the ``ω_p`` columns (eq. 6) and the
  payload's Newton-Euler about P with its centre-of-mass coupling
  (:func:`~vacts_design.model.dynamics.payload_mass_matrix` with ``com_offset``, its inertia
  moved to P by the parallel-axis theorem): the exact rigid body, where eqs. (15, 17) as
  printed assume C = P.  With two cables on one multirotor (s_j = 2) the task coordinates
  are redundant and ``B⁺`` takes the least-squares multirotor accelerations (eq. 10).
* **Winches** (eq. 31): ``l̇ = l̇^d + k_c (l^d − l)``, clipped to ``± winch_limit · r_d ·
  ω_0 (1 − |τ| / τ_stall)`` — the speed the servo has at the present cable tension (linear
  speed–torque characteristic, SPEC §6; the paper's 70 % safety limit).
* **Attitude** (at ``attitude_rate``): the body z axis is turned towards ``f^d`` with the
  heading of the config's ``yaw`` (Mellinger–Kumar construction,
  :func:`vacts_design.model.statics.attitude`), by a geometric PD on SO(3)
  (``m = I(−ω_a² e_R − 2ζ_a ω_a e_ω) + ω × Iω``, Lee et al. 2010); the total thrust is
  ``f^d · R e_z``; propeller thrusts come from the allocation of eq. (29) and are clipped
  to ``[thrust_min, thrust_max]``.  With ``moment_feedforward`` the moment the cable and the
  thrust offset exert about the centre of mass (from the measured tension) is added — the
  improvement the paper proposes in Sec. V (off by default: the paper's hardware had none).

The controller's model is the paper's: the multirotors as point masses at their centroids
(eqs. 20, 22), the nominal payload mass, no external force.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..model.dynamics import (
    cable_matrix_U,
    gravity_vector_d,
    inverse_dynamics_matrices,
    multirotor_mass_matrix,
    payload_bias,
    payload_mass_matrix,
)
from ..model.geometry import rpy_matrix
from ..model.kinematics import forward_jacobian, inverse_jacobian, second_order_term
from ..model.wrench import wrench_matrix
from . import compiled as _k

__all__ = [
    "Controller",
    "Measurement",
    "PayloadBody",
    "angular_rates",
    "rotation_log",
    "rpy_of",
    "task_order",
]

_Array = NDArray[np.float64]


def task_order(m: int, lead: int = 3) -> NDArray[np.intp]:
    """Indices into the SPEC §6 task vector giving eq. (4)'s order ``[ẋ_p, (ω_p,) φ̇_1, θ̇_1,
    l̇_1, …]`` (the column order of :func:`~vacts_design.model.kinematics.forward_jacobian`);
    ``lead`` is 3 (point mass) or 6 (rigid body: position and orientation first)."""
    idx = list(range(lead))
    for i in range(m):
        idx += [lead + 2 * i, lead + 1 + 2 * i, lead + 2 * m + i]
    return np.array(idx, dtype=np.intp)


@dataclass(frozen=True)
class PayloadBody:
    """A rigid payload as the controller and the plant see it (payload frame, origin P)."""

    inertia: _Array
    """Inertia about the centre of mass C, payload axes, (3, 3), kg m²."""
    com: _Array
    """Centre of mass x_C, (3,), m."""
    attachments: _Array
    """Attachment point x_Bi of each cable, (m, 3), m."""


def rpy_of(R: _Array) -> _Array:
    """``[roll, pitch, yaw]`` (rad) of rotations ``R = Rz(yaw) Ry(pitch) Rx(roll)``
    (:func:`~vacts_design.model.geometry.rpy_matrix`), (..., 3); pitch in [−π/2, π/2]."""
    roll = np.arctan2(R[..., 2, 1], R[..., 2, 2])
    pitch = np.arcsin(np.clip(-R[..., 2, 0], -1.0, 1.0))
    yaw = np.arctan2(R[..., 1, 0], R[..., 0, 0])
    return np.stack([roll, pitch, yaw], axis=-1)


def angular_rates(rpy: _Array, rate: _Array, acc: _Array) -> tuple[_Array, _Array]:
    """World angular velocity and acceleration of ``R(t) = Rz(ψ) Ry(θ) Rx(φ)`` from
    ``[φ, θ, ψ]`` and its first two derivatives (..., 3): ``ω = E ṙ``, ``ω̇ = E r̈ + Ė ṙ``,
    ``E = [Rz Ry e_x | Rz e_y | e_z]``."""
    th, ps = rpy[..., 1], rpy[..., 2]
    dth, dps = rate[..., 1], rate[..., 2]
    ct, st, cp, sp = np.cos(th), np.sin(th), np.cos(ps), np.sin(ps)
    z = np.zeros_like(th)
    o = np.ones_like(th)
    rows = [np.stack([cp * ct, -sp, z], -1), np.stack([sp * ct, cp, z], -1)]
    E = np.stack([*rows, np.stack([-st, z, o], -1)], -2)
    dE = np.stack(
        [
            np.stack([-sp * ct * dps - cp * st * dth, -cp * dps, z], -1),
            np.stack([cp * ct * dps - sp * st * dth, -sp * dps, z], -1),
            np.stack([-ct * dth, z, z], -1),
        ],
        -2,
    )
    w = np.einsum("...ab,...b->...a", E, rate)
    a = np.einsum("...ab,...b->...a", E, acc) + np.einsum("...ab,...b->...a", dE, rate)
    return w, a


def rotation_log(R: _Array) -> _Array:
    """Rotation vectors ``log(R)^∨`` (..., 3): axis × angle, angle in [0, π)."""
    v = 0.5 * np.stack(
        [R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0], R[..., 1, 0] - R[..., 0, 1]],
        axis=-1,
    )
    s = np.sqrt(np.sum(v * v, axis=-1))
    c = 0.5 * (R[..., 0, 0] + R[..., 1, 1] + R[..., 2, 2] - 1.0)
    angle = np.arctan2(s, c)
    scale = np.where(s > 1e-300, angle / np.where(s > 1e-300, s, 1.0), 1.0)
    return v * scale[..., None]


@dataclass
class Measurement:
    """The task state of N runs as the controller measures it (SPEC §6 order)."""

    x: _Array
    """Task state (N, k): payload position, angles (rad), lengths (m)."""
    v: _Array
    """Its rate (N, k)."""
    u: _Array
    """World cable directions (N, m, 3)."""
    R: _Array
    """Multirotor attitudes (N, n, 3, 3)."""
    w_body: _Array
    """Multirotor angular velocities, body frame (N, n, 3)."""
    R_p: _Array | None = None
    """Rigid payload: its orientation (N, 3, 3)."""
    w_p: _Array | None = None
    """Rigid payload: its world angular velocity (N, 3)."""
    u_payload: _Array | None = None
    """Rigid payload: cable directions in the payload frame (N, m, 3)."""


@dataclass
class Controller:
    """Gains and the controller's (nominal) model of the system."""

    n: int
    m: int
    quad: NDArray[np.intp]
    payload_mass: float
    mass: _Array
    inertia: _Array
    com: _Array
    exit: _Array
    gravity: _Array
    kp: float
    kd: float
    kc: float
    winch_limit: float
    attitude_frequency: float
    attitude_damping: float
    moment_feedforward: bool
    allocation: _Array
    """(n, 4, n_p): ``[f_z, m_x, m_y, m_z] = M f_p`` (eq. 29)."""
    thrust_min: _Array
    thrust_max: _Array
    drum_radius: _Array
    torque_per_tension: _Array
    torque_max: _Array
    no_load_speed: _Array
    winched: bool
    payload: PayloadBody | None = None
    """A rigid payload (None: a point mass)."""

    def __post_init__(self) -> None:
        self.lead = 3 if self.payload is None else 6
        self.order = task_order(self.m, self.lead)
        self.B = inverse_jacobian(self.quad, self.n)
        self.M_q = multirotor_mass_matrix(self.mass)
        self.d = gravity_vector_d(self.mass, self.gravity)
        self.M_p = payload_mass_matrix(self.payload_mass)
        self.c = payload_bias(self.payload_mass, g=self.gravity)
        self.allocation = np.ascontiguousarray(self.allocation, dtype=float)
        self.allocation_inv = np.ascontiguousarray(np.linalg.pinv(self.allocation))
        self.quad = np.ascontiguousarray(self.quad, dtype=np.intp)
        self.arm = np.ascontiguousarray(self.exit - self.com[self.quad])
        if self.payload is not None:
            x_C, mp = self.payload.com, self.payload_mass
            # the inertia about P, payload axes (parallel-axis theorem)
            self.inertia_P = self.payload.inertia + mp * (
                np.dot(x_C, x_C) * np.eye(3) - np.outer(x_C, x_C)
            )

    # ----------------------------------------------------------------------------------
    def measure(
        self,
        p: _Array,
        vp: _Array,
        xJ: _Array,
        vJ: _Array,
        R: _Array,
        w_body: _Array,
        R_p: _Array | None = None,
        w_p: _Array | None = None,
    ) -> Measurement:
        """Task state from measured payload and multirotor (centroid) positions and
        velocities and attitudes, through the loop closure (eq. 1) and its rate (eq. 2); a
        rigid payload's ``p``, ``vp`` are those of its frame origin P, ``R_p`` its
        orientation and ``w_p`` its world angular velocity."""
        if self.payload is not None:
            assert R_p is not None and w_p is not None
            return self._measure_rigid(p, vp, xJ, vJ, R, w_body, R_p, w_p)
        Rc = R[:, self.quad]
        rI = np.einsum("nmab,mb->nma", Rc, self.exit)
        ww = np.einsum("nmab,nmb->nma", Rc, w_body[:, self.quad])
        d = xJ[:, self.quad] + rI - p[:, None, :]
        dd = vJ[:, self.quad] + np.cross(ww, rI) - vp[:, None, :]
        l = np.sqrt(np.sum(d * d, axis=-1))
        u = d / l[..., None]
        phi = np.arctan2(u[..., 1], u[..., 0])
        theta = np.arccos(np.clip(u[..., 2], -1.0, 1.0))
        ld = np.sum(u * dd, axis=-1)
        udot = (dd - u * ld[..., None]) / l[..., None]
        cp, sp, ct, st = np.cos(phi), np.sin(phi), np.cos(theta), np.sin(theta)
        phid = (-sp * udot[..., 0] + cp * udot[..., 1]) / st
        thd = cp * ct * udot[..., 0] + sp * ct * udot[..., 1] - st * udot[..., 2]
        N, m = l.shape
        x = np.empty((N, 3 + 3 * m))
        v = np.empty_like(x)
        x[:, :3], v[:, :3] = p, vp
        x[:, 3 : 3 + 2 * m : 2], x[:, 4 : 4 + 2 * m : 2] = phi, theta
        v[:, 3 : 3 + 2 * m : 2], v[:, 4 : 4 + 2 * m : 2] = phid, thd
        x[:, 3 + 2 * m :], v[:, 3 + 2 * m :] = l, ld
        return Measurement(x, v, u, R, w_body)

    def _measure_rigid(self, p, vp, xJ, vJ, R, w_body, R_p, w_p) -> Measurement:
        """:meth:`measure` of a rigid payload: eq. (1) with the attachments ``R_p x_Bi`` and
        the cable directions in the payload frame, eq. (2) with ``ω_p``."""
        assert self.payload is not None
        Rc = R[:, self.quad]
        rI = np.einsum("nmab,mb->nma", Rc, self.exit)
        ww = np.einsum("nmab,nmb->nma", Rc, w_body[:, self.quad])
        rB = np.einsum("nab,mb->nma", R_p, self.payload.attachments)
        wpm = np.broadcast_to(w_p[:, None, :], rB.shape)
        d = xJ[:, self.quad] + rI - (p[:, None, :] + rB)
        dd = vJ[:, self.quad] + np.cross(ww, rI) - (vp[:, None, :] + np.cross(wpm, rB))
        l = np.sqrt(np.sum(d * d, axis=-1))
        uw = d / l[..., None]
        ld = np.sum(uw * dd, axis=-1)
        # d = l R_p u: R_p u̇ = (ḋ − l̇ R_p u − l ω_p × R_p u) / l
        udw = (dd - uw * ld[..., None] - l[..., None] * np.cross(wpm, uw)) / l[..., None]
        u = np.einsum("nba,nmb->nma", R_p, uw)
        udot = np.einsum("nba,nmb->nma", R_p, udw)
        phi = np.arctan2(u[..., 1], u[..., 0])
        theta = np.arccos(np.clip(u[..., 2], -1.0, 1.0))
        cp, sp, ct, st = np.cos(phi), np.sin(phi), np.cos(theta), np.sin(theta)
        phid = (-sp * udot[..., 0] + cp * udot[..., 1]) / st
        thd = cp * ct * udot[..., 0] + sp * ct * udot[..., 1] - st * udot[..., 2]
        N, m = l.shape
        x = np.empty((N, 6 + 3 * m))
        v = np.empty_like(x)
        x[:, :3], v[:, :3] = p, vp
        x[:, 3:6], v[:, 3:6] = rpy_of(R_p), w_p
        x[:, 6 : 6 + 2 * m : 2], x[:, 7 : 7 + 2 * m : 2] = phi, theta
        v[:, 6 : 6 + 2 * m : 2], v[:, 7 : 7 + 2 * m : 2] = phid, thd
        x[:, 6 + 2 * m :], v[:, 6 + 2 * m :] = l, ld
        return Measurement(x, v, uw, R, w_body, R_p, w_p, u)

    # ----------------------------------------------------------------------------------
    def thrust_command(self, meas: Measurement, xd: _Array, vd: _Array, ad: _Array) -> _Array:
        """Desired thrust vectors ``f^d`` of eq. (30), (N, n, 3), world frame, N.

        ``xd, vd, ad`` are the desired task state and its first two derivatives in SPEC §6
        order (a rigid payload's orientation as roll/pitch/yaw and their rates)."""
        if self.payload is not None:
            return self._thrust_rigid(meas, xd, vd, ad)
        m = self.m
        x, v = meas.x, meas.v
        phi, theta = x[:, 3 : 3 + 2 * m : 2], x[:, 4 : 4 + 2 * m : 2]
        l = x[:, 3 + 2 * m :]
        A = forward_jacobian(phi, theta, l, angular=False, length_rates=True)
        Rc = meas.R[:, self.quad]
        w_world = np.einsum("nmab,nmb->nma", Rc, meas.w_body[:, self.quad])
        b = second_order_term(
            phi,
            theta,
            l,
            v[:, 3 : 3 + 2 * m : 2],
            v[:, 4 : 4 + 2 * m : 2],
            v[:, 3 + 2 * m :],
            R_j=Rc,
            omega_j=w_world,
            x_I=np.broadcast_to(self.exit, Rc.shape[:-1]),
        )
        W = np.swapaxes(meas.u, -1, -2)
        U = cable_matrix_U(meas.u, self.quad, self.n)
        D_q, G_q = inverse_dynamics_matrices(A, self.B, W, self.M_p, self.M_q, U, self.c, self.d, b)
        e = xd - x
        e[:, 3 : 3 + 2 * m : 2] = np.angle(np.exp(1j * e[:, 3 : 3 + 2 * m : 2]))  # wrap φ
        acc = ad + self.kd * (vd - v) + self.kp * e
        f = np.einsum("nij,nj->ni", D_q, acc[:, self.order]) + G_q
        return f.reshape(-1, self.n, 3)

    def _thrust_rigid(self, meas: Measurement, xd: _Array, vd: _Array, ad: _Array) -> _Array:
        """Eq. (30) for a rigid payload (module docstring)."""
        body = self.payload
        assert body is not None and meas.R_p is not None and meas.w_p is not None
        assert meas.u_payload is not None
        m = self.m
        x, v, R_p, w_p = meas.x, meas.v, meas.R_p, meas.w_p
        N = x.shape[0]
        phi, theta = x[:, 6 : 6 + 2 * m : 2], x[:, 7 : 7 + 2 * m : 2]
        l = x[:, 6 + 2 * m :]
        x_B = np.broadcast_to(body.attachments, (N, m, 3))
        A = forward_jacobian(phi, theta, l, R_p, x_B, angular=True, length_rates=True)
        Rc = meas.R[:, self.quad]
        w_world = np.einsum("nmab,nmb->nma", Rc, meas.w_body[:, self.quad])
        b = second_order_term(
            phi,
            theta,
            l,
            v[:, 6 : 6 + 2 * m : 2],
            v[:, 7 : 7 + 2 * m : 2],
            v[:, 6 + 2 * m :],
            R_p=R_p,
            omega_p=w_p,
            attachments=x_B,
            R_j=Rc,
            omega_j=w_world,
            x_I=np.broadcast_to(self.exit, Rc.shape[:-1]),
        )
        W = wrench_matrix(meas.u_payload, body.attachments, R_p)
        U = cable_matrix_U(meas.u, self.quad, self.n)
        r_C = R_p @ body.com
        I_P = R_p @ self.inertia_P @ np.swapaxes(R_p, -1, -2)
        M_p = payload_mass_matrix(self.payload_mass, I_P, com_offset=r_C)
        c = payload_bias(
            self.payload_mass, I_P, w_p, R_p, body.com, g=self.gravity, com_coupling=True
        )
        D_q, G_q = inverse_dynamics_matrices(A, self.B, W, M_p, self.M_q, U, c, self.d, b)
        # desired orientation, angular velocity and acceleration from roll/pitch/yaw
        Rd = rpy_matrix(xd[:, 3:6])
        wd, alpha_d = angular_rates(xd[:, 3:6], vd[:, 3:6], ad[:, 3:6])
        e = xd - x
        e[:, 6 : 6 + 2 * m : 2] = np.angle(np.exp(1j * e[:, 6 : 6 + 2 * m : 2]))  # wrap φ
        e[:, 3:6] = rotation_log(Rd @ np.swapaxes(R_p, -1, -2))
        vd = np.broadcast_to(vd, x.shape).copy()
        ad = np.broadcast_to(ad, x.shape).copy()
        vd[:, 3:6], ad[:, 3:6] = wd, alpha_d
        acc = ad + self.kd * (vd - v) + self.kp * e
        f = np.einsum("nij,nj->ni", D_q, acc[:, self.order]) + G_q
        return f.reshape(-1, self.n, 3)

    # ----------------------------------------------------------------------------------
    def available_speed(self, tension: _Array) -> _Array:
        """Servo speed at the load torque of ``tension`` (N, m): ``r_d ω_0 (1 − |τ|/τ_stall)``,
        m/s (linear speed–torque characteristic, SPEC §6; 0 at or beyond stall)."""
        tau = np.abs(self.torque_per_tension * tension)
        frac = np.clip(1.0 - tau / self.torque_max, 0.0, 1.0)
        return self.drum_radius * self.no_load_speed * frac

    def winch_command(
        self, meas: Measurement, ld_des: _Array, l_des: _Array, tension: _Array
    ) -> tuple[_Array, _Array, _Array]:
        """Eq. (31) and its limit: ``(commanded, limit, clipped)`` cable rates (N, m), m/s."""
        l = meas.x[:, self.lead + 2 * self.m :]
        cmd = ld_des + self.kc * (l_des - l)
        if not self.winched:
            z = np.zeros_like(cmd)
            return z, z, z
        limit = self.winch_limit * self.available_speed(tension)
        return cmd, limit, np.clip(cmd, -limit, limit)

    # ----------------------------------------------------------------------------------
    def attitude_command(
        self,
        f_des: _Array,
        heading: _Array,
        R: _Array,
        w_body: _Array,
        tension: _Array,
        u: _Array,
    ) -> dict[str, _Array]:
        """Propeller thrusts realising ``f_des`` (N, n, 3) with heading ψ (N, n).

        Returns ``thrust`` and ``moment`` (the applied wrench after clipping, (N, n) and
        (N, n, 3) about the centroid, body frame), ``command`` and ``propellers`` (propeller
        thrusts before and after clipping, (N, n, n_p)), ``saturated`` (N, n).
        """
        N, n = heading.shape
        n_p = self.allocation.shape[-1]
        out = {
            "thrust": np.empty((N, n)),
            "moment": np.empty((N, n, 3)),
            "command": np.empty((N, n, n_p)),
            "propellers": np.empty((N, n, n_p)),
            "saturated": np.empty((N, n), dtype=bool),
            "desired_attitude": np.empty((N, n, 3, 3)),
        }
        _k.attitude_control(
            np.ascontiguousarray(f_des), np.ascontiguousarray(heading, dtype=float),
            np.ascontiguousarray(R), np.ascontiguousarray(w_body), self.inertia,
            self.attitude_frequency, self.attitude_damping, self.moment_feedforward,
            np.ascontiguousarray(tension), np.ascontiguousarray(u), self.arm, self.com,
            self.quad, self.allocation, self.allocation_inv, self.thrust_min, self.thrust_max,
            out["thrust"], out["moment"], out["command"], out["propellers"], out["saturated"],
            out["desired_attitude"],
        )  # fmt: skip
        return out
