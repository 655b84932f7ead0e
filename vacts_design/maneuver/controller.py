"""The paper's centralized controller (Sec. III), batched over runs.

* **Desired thrust** (eq. 30): ``f^d = D_q (ẍ_t^d + k_d (ẋ_t^d − ẋ_t) + k_p (x_t^d − x_t)) + G_q``
  on the full task state ``x_t = [x_p, φ_i, θ_i, l_i]`` (SPEC §6), with ``D_q``, ``G_q`` of
  eqs. (25-26) from :mod:`vacts_design.model.dynamics` evaluated at the measured state
  (``k_p = ω_n²``, ``k_d = 2ζω_n``).  The task state is computed from measured positions and
  velocities through the loop closure (eq. 1), as the paper does from motion capture.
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
from ..model.kinematics import forward_jacobian, inverse_jacobian, second_order_term
from . import compiled as _k

__all__ = ["Controller", "Measurement", "task_order"]

_Array = NDArray[np.float64]


def task_order(m: int) -> NDArray[np.intp]:
    """Indices into the SPEC §6 task vector giving eq. (4)'s order ``[ẋ_p, φ̇_1, θ̇_1, l̇_1, …]``
    (the column order of :func:`~vacts_design.model.kinematics.forward_jacobian`)."""
    idx = [0, 1, 2]
    for i in range(m):
        idx += [3 + 2 * i, 4 + 2 * i, 3 + 2 * m + i]
    return np.array(idx, dtype=np.intp)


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

    def __post_init__(self) -> None:
        self.order = task_order(self.m)
        self.B = inverse_jacobian(self.quad, self.n)
        self.M_q = multirotor_mass_matrix(self.mass)
        self.d = gravity_vector_d(self.mass, self.gravity)
        self.M_p = payload_mass_matrix(self.payload_mass)
        self.c = payload_bias(self.payload_mass, g=self.gravity)
        self.allocation = np.ascontiguousarray(self.allocation, dtype=float)
        self.allocation_inv = np.ascontiguousarray(np.linalg.pinv(self.allocation))
        self.quad = np.ascontiguousarray(self.quad, dtype=np.intp)
        self.arm = np.ascontiguousarray(self.exit - self.com[self.quad])

    # ----------------------------------------------------------------------------------
    def measure(
        self,
        p: _Array,
        vp: _Array,
        xJ: _Array,
        vJ: _Array,
        R: _Array,
        w_body: _Array,
    ) -> Measurement:
        """Task state from measured payload and multirotor (centroid) positions and
        velocities and attitudes, through the loop closure (eq. 1) and its rate (eq. 2)."""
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

    # ----------------------------------------------------------------------------------
    def thrust_command(self, meas: Measurement, xd: _Array, vd: _Array, ad: _Array) -> _Array:
        """Desired thrust vectors ``f^d`` of eq. (30), (N, n, 3), world frame, N."""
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
        l = meas.x[:, 3 + 2 * self.m :]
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
