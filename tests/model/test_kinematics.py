"""Tests of vacts_design.model.kinematics (eqs. 1-11, 34-35) against independent references.

References used: finite differences of the loop closure along random smooth trajectories,
numpy's own pseudo-inverse and determinants, hand-built Jacobians, symmetry (yaw) arguments.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

import vacts_design.model.kinematics as kin
from vacts_design.base.errors import ConfigError, VactsError
from vacts_design.model.geometry import (
    cable_direction,
    cable_direction_derivative,
    rot_z,
    rpy_matrix,
)
from vacts_design.model.kinematics import (
    forward_jacobian,
    inverse_jacobian,
    inverse_jacobian_vacts,
    inverse_manipulability,
    jacobian,
    loop_closure_residual,
    manipulability,
    manipulability_index,
    multirotor_positions,
    normalized_jacobian,
    pinv,
    second_order_term,
    velocity_offset,
)

HYP = settings(max_examples=60, deadline=None)
TABLE2_AZ = np.deg2rad([0.0, 120.0, -120.0])


# --------------------------------------------------------------------------------------------
# random smooth trajectories and finite differences
# --------------------------------------------------------------------------------------------


class Smooth:
    """Random smooth scalar functions ``c0 + c1 τ + a sin(w τ + ph)`` of a given shape."""

    def __init__(self, rng, shape, center=0.0, spread=1.0, amp=0.2):
        self.c0 = center + spread * rng.uniform(-1, 1, shape)
        self.c1 = amp * rng.uniform(-1, 1, shape)
        self.a = amp * rng.uniform(-1, 1, shape)
        self.w = rng.uniform(0.5, 2.0, shape)
        self.ph = rng.uniform(0, 2 * np.pi, shape)

    def __call__(self, tau):
        return self.c0 + self.c1 * tau + self.a * np.sin(self.w * tau + self.ph)


def d_dt(f, tau, h=1e-3):
    """Five-point central difference (error O(h⁴))."""
    return (-f(tau + 2 * h) + 8 * f(tau + h) - 8 * f(tau - h) + f(tau - 2 * h)) / (12 * h)


def vee(S):
    return np.stack([S[..., 2, 1], S[..., 0, 2], S[..., 1, 0]], axis=-1)


def angular_velocity(R_fn, tau):
    """World angular velocity from ``Ṙ Rᵀ`` by finite differences."""
    return vee(d_dt(R_fn, tau) @ np.swapaxes(R_fn(tau), -1, -2))


class Trajectory:
    """Batched random trajectory of payload pose, cable angles/lengths, multirotor attitudes."""

    def __init__(self, seed, nb=6, m=3, rigid=True):
        rng = np.random.default_rng(seed)
        self.m, self.rigid = m, rigid
        base = np.resize(TABLE2_AZ, m) + 0.3 * np.arange(m) // 3
        self.x_p = Smooth(rng, (nb, 3), 0.0, 1.0)
        self.rpy_p = Smooth(rng, (nb, 3), 0.0, 0.5)
        self.phi = Smooth(rng, (nb, m), base, 0.3)
        self.theta = Smooth(rng, (nb, m), 0.8, 0.3)
        self.l = Smooth(rng, (nb, m), 1.5, 0.3)
        self.rpy_j = Smooth(rng, (nb, m, 3), 0.0, 0.4)
        self.x_I = Smooth(rng, (nb, m, 3), 0.0, 0.05, amp=0.02)
        self.x_B = 0.2 * rng.uniform(-1, 1, (nb, m, 3)) if rigid else None

    def R_p(self, tau):
        return rpy_matrix(self.rpy_p(tau)) if self.rigid else np.eye(3)

    def R_j(self, tau):
        return rpy_matrix(self.rpy_j(tau))

    def x_j(self, tau):
        u = cable_direction(self.phi(tau), self.theta(tau))
        return multirotor_positions(
            self.x_p(tau), self.R_p(tau), self.x_B, self.l(tau), u, self.R_j(tau), self.x_I(tau)
        )

    def task_velocity(self, tau, length_rates=True):
        parts = [d_dt(self.x_p, tau)]
        if self.rigid:
            parts.append(angular_velocity(self.R_p, tau))
        cab = [d_dt(self.phi, tau), d_dt(self.theta, tau)]
        if length_rates:
            cab.append(d_dt(self.l, tau))
        parts.append(np.stack(cab, axis=-1).reshape(self.phi.c0.shape[0], -1))
        return np.concatenate(parts, axis=-1)


def per_multirotor(per_cable, q, n):
    """Per-cable (nb, m, 3) → stacked per-multirotor (nb, 3n) (one cable per multirotor)."""
    out = np.zeros((per_cable.shape[0], n, 3))
    out[:, q, :] = per_cable
    return out.reshape(per_cable.shape[0], -1)


TAU = 0.3
PERM = [2, 0, 1]  # cable i is held by multirotor PERM[i]


@pytest.mark.parametrize("rigid", [True, False])
def test_first_order_model_matches_finite_differences_of_loop_closure(rigid):
    tr = Trajectory(seed=1 if rigid else 2, rigid=rigid)
    phi, theta, l = tr.phi(TAU), tr.theta(TAU), tr.l(TAU)
    A = forward_jacobian(phi, theta, l, tr.R_p(TAU), tr.x_B, angular=rigid)
    B = inverse_jacobian(PERM, 3)
    qdot = per_multirotor(d_dt(tr.x_j, TAU), PERM, 3)
    omega_j = angular_velocity(tr.R_j, TAU)
    v = velocity_offset(omega_j, tr.R_j(TAU), tr.x_I(TAU), d_dt(tr.x_I, TAU))
    lhs = np.einsum("bij,bj->bi", A, tr.task_velocity(TAU))
    rhs = qdot @ B.T + v
    assert np.max(np.abs(rhs)) > 0.1  # a non-trivial motion
    np.testing.assert_allclose(lhs, rhs, atol=1e-7)
    # without the multirotor-rotation term eq. (3) would be violated: the check can fail
    assert np.max(np.abs(lhs - qdot @ B.T)) > 1e-3


def test_vacts_joint_matrix_matches_finite_differences():
    tr = Trajectory(seed=3)
    phi, theta, l, R_p = tr.phi(TAU), tr.theta(TAU), tr.l(TAU), tr.R_p(TAU)
    A = forward_jacobian(phi, theta, l, R_p, tr.x_B, length_rates=False)
    u_world = np.einsum("bij,bmj->bmi", R_p, cable_direction(phi, theta))
    Bv = inverse_jacobian_vacts(u_world, PERM, 3)
    joint = np.concatenate([per_multirotor(d_dt(tr.x_j, TAU), PERM, 3), d_dt(tr.l, TAU)], axis=-1)
    v = velocity_offset(angular_velocity(tr.R_j, TAU), tr.R_j(TAU), tr.x_I(TAU), d_dt(tr.x_I, TAU))
    lhs = np.einsum("bij,bj->bi", A, tr.task_velocity(TAU, length_rates=False))
    rhs = np.einsum("bij,bj->bi", Bv, joint) + v
    np.testing.assert_allclose(lhs, rhs, atol=1e-7)
    # the sign of the l̇ block matters
    rhs_wrong = rhs + 2 * np.einsum("bij,bj->bi", Bv[..., 9:], joint[..., 9:])
    assert np.max(np.abs(lhs - rhs_wrong)) > 1e-3


@pytest.mark.parametrize("rigid", [True, False])
def test_second_order_term_matches_finite_differences(rigid):
    tr = Trajectory(seed=4 if rigid else 5, rigid=rigid)
    phi, theta, l = tr.phi(TAU), tr.theta(TAU), tr.l(TAU)
    A = forward_jacobian(phi, theta, l, tr.R_p(TAU), tr.x_B, angular=rigid)
    B = inverse_jacobian(PERM, 3)
    xdd_t = d_dt(tr.task_velocity, TAU)
    qdd = per_multirotor(d_dt(lambda s: d_dt(tr.x_j, s), TAU), PERM, 3)
    kw = {}
    if rigid:
        kw = {"R_p": tr.R_p(TAU), "omega_p": angular_velocity(tr.R_p, TAU), "attachments": tr.x_B}
    b = second_order_term(
        phi,
        theta,
        l,
        d_dt(tr.phi, TAU),
        d_dt(tr.theta, TAU),
        d_dt(tr.l, TAU),
        R_j=tr.R_j(TAU),
        omega_j=angular_velocity(tr.R_j, TAU),
        omega_dot_j=d_dt(lambda s: angular_velocity(tr.R_j, s), TAU),
        x_I=tr.x_I(TAU),
        x_I_dot=d_dt(tr.x_I, TAU),
        x_I_ddot=d_dt(lambda s: d_dt(tr.x_I, s), TAU),
        **kw,
    )
    lhs = qdd @ B.T
    rhs = np.einsum("bij,bj->bi", A, xdd_t) + b
    np.testing.assert_allclose(lhs, rhs, atol=1e-6)
    assert np.max(np.abs(b)) > 1e-2  # b is not negligible, so the check can fail


# --------------------------------------------------------------------------------------------
# loop closure and Jacobian structure
# --------------------------------------------------------------------------------------------


def test_loop_closure_residual():
    rng = np.random.default_rng(7)
    x_p = rng.normal(size=(4, 3))
    R_p = rpy_matrix(rng.normal(size=(4, 3)))
    x_B = rng.normal(size=(4, 3, 3))
    l = rng.uniform(0.5, 2, (4, 3))
    u = cable_direction(rng.uniform(-3, 3, (4, 3)), rng.uniform(0.1, 1.4, (4, 3)))
    R_j = rpy_matrix(rng.normal(size=(4, 3, 3)))
    x_I = rng.normal(size=(4, 3, 3)) * 0.05
    x_j = multirotor_positions(x_p, R_p, x_B, l, u, R_j, x_I)
    # eq. (1) written out for one cable, independently
    b, i = 2, 1
    expect = x_p[b] + R_p[b] @ x_B[b, i] + l[b, i] * R_p[b] @ u[b, i] - R_j[b, i] @ x_I[b, i]
    np.testing.assert_allclose(x_j[b, i], expect, atol=1e-12)
    np.testing.assert_allclose(
        loop_closure_residual(x_p, R_p, x_B, l, u, x_j, R_j, x_I), 0, atol=1e-12
    )
    delta = rng.normal(size=x_j.shape)
    np.testing.assert_allclose(
        loop_closure_residual(x_p, R_p, x_B, l, u, x_j + delta, R_j, x_I), -delta, atol=1e-12
    )
    # point mass defaults
    np.testing.assert_allclose(
        multirotor_positions(x_p, None, None, l, u), x_p[:, None, :] + l[..., None] * u
    )


def test_forward_jacobian_options_are_column_selections():
    rng = np.random.default_rng(8)
    phi, theta = rng.uniform(-3, 3, (5, 4)), rng.uniform(0.1, 1.4, (5, 4))
    l = rng.uniform(0.5, 2, (5, 4))
    R_p = rpy_matrix(rng.normal(size=(5, 3)))
    x_B = rng.normal(size=(5, 4, 3))
    full = forward_jacobian(phi, theta, l, R_p, x_B)
    assert full.shape == (5, 12, 6 + 12)
    lr_cols = [6 + 3 * i + 2 for i in range(4)]
    no_l = np.delete(full, lr_cols, axis=-1)
    np.testing.assert_array_equal(
        forward_jacobian(phi, theta, l, R_p, x_B, length_rates=False), no_l
    )
    np.testing.assert_array_equal(
        forward_jacobian(phi, theta, l, R_p, x_B, angular=False, length_rates=False),
        np.delete(no_l, [3, 4, 5], axis=-1),
    )
    # blocks of eq. (6) for cable 2 of design 3, written out
    b, i = 3, 2
    blk = full[b, 3 * i : 3 * i + 3]
    np.testing.assert_allclose(blk[:, :3], np.eye(3))
    r = R_p[b] @ (x_B[b, i] + l[b, i] * cable_direction(phi[b, i], theta[b, i]))
    w = rng.normal(size=3)
    np.testing.assert_allclose(blk[:, 3:6] @ w, np.cross(w, r), atol=1e-12)
    C = cable_direction_derivative(phi[b, i], theta[b, i])
    np.testing.assert_allclose(blk[:, 6 + 3 * i : 8 + 3 * i], l[b, i] * R_p[b] @ C, atol=1e-12)
    np.testing.assert_allclose(
        blk[:, 8 + 3 * i], R_p[b] @ cable_direction(phi[b, i], theta[b, i]), atol=1e-12
    )
    other = np.delete(blk[:, 6:], [3 * i, 3 * i + 1, 3 * i + 2], axis=-1)
    np.testing.assert_array_equal(other, 0.0)


def test_inverse_jacobian_eq7_example():
    # s_1 = 1, s_2 = 2: cable 0 on multirotor 0, cables 1 and 2 on multirotor 1
    B = inverse_jacobian([0, 1, 1], 2)
    I, Z = np.eye(3), np.zeros((3, 3))
    np.testing.assert_array_equal(B, np.block([[I, Z], [Z, I], [Z, I]]))
    u = cable_direction([0.1, 0.2, 0.3], [0.4, 0.5, 0.6])
    Bv = inverse_jacobian_vacts(u, [0, 1, 1], 2)
    assert Bv.shape == (9, 9)
    np.testing.assert_array_equal(Bv[:, :6], B)
    np.testing.assert_array_equal(Bv[3:6, 7], -u[1])
    np.testing.assert_array_equal(Bv[3:6, [6, 8]], 0.0)


@pytest.mark.parametrize(
    ("q", "n"), [([0, 1, 3], 3), ([0, 0, 1], 3), ([0, 1.5, 2], 3), ([], 1), ([0, 1], 0)]
)
def test_invalid_cable_map_raises_config_error(q, n):
    with pytest.raises(ConfigError):
        inverse_jacobian(q, n)


def test_invalid_arguments_raise_vacts_errors():
    phi = TABLE2_AZ
    with pytest.raises(VactsError):
        manipulability(phi, 0.8, 1.0, [0, 1, 2], 3, architecture="rigid")
    with pytest.raises(VactsError):
        manipulability(phi, 0.8, 1.0, [0, 1], 2)  # 3 cables, 2 in the map
    with pytest.raises(VactsError):
        jacobian(np.eye(3), np.eye(4))
    with pytest.raises(VactsError):
        multirotor_positions(np.zeros(2), None, None, [1.0], [[0, 0, 1.0]])


# --------------------------------------------------------------------------------------------
# J = A⁺ B
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("m", "n", "q", "rigid", "lr"),
    [
        (3, 3, [0, 1, 2], True, False),  # A 9×12
        (3, 3, [1, 2, 0], False, True),  # A 9×12
        (6, 3, [0, 0, 1, 1, 2, 2], True, True),  # A 18×24
    ],
)
def test_jacobian_solves_A_J_equals_B(m, n, q, rigid, lr):
    rng = np.random.default_rng(m + n)
    phi, theta = rng.uniform(-3, 3, (7, m)), rng.uniform(0.2, 1.4, (7, m))
    l = rng.uniform(0.5, 2, (7, m))
    R_p = rpy_matrix(rng.normal(size=(7, 3)))
    x_B = rng.normal(size=(7, m, 3)) * 0.3 if rigid else None
    A = forward_jacobian(phi, theta, l, R_p, x_B, angular=rigid, length_rates=lr)
    assert np.all(np.linalg.matrix_rank(A) == 3 * m)
    B = inverse_jacobian(q, n)
    J = jacobian(A, B)
    np.testing.assert_allclose(A @ J, np.broadcast_to(B, (7, *B.shape)), atol=1e-10)
    np.testing.assert_allclose(J, np.linalg.pinv(A) @ B, atol=1e-10)


def test_pinv_matches_numpy_and_handles_rank_deficiency_and_nan():
    rng = np.random.default_rng(11)
    a = rng.normal(size=(4, 5, 3)) @ rng.normal(size=(4, 3, 6))  # rank 3
    np.testing.assert_allclose(pinv(a), np.linalg.pinv(a, rtol=6 * np.finfo(float).eps))
    a[2, 0, 0] = np.nan
    p = pinv(a)
    assert np.all(np.isnan(p[2])) and np.all(np.isfinite(p[[0, 1, 3]]))


# --------------------------------------------------------------------------------------------
# manipulability (eqs. 34-35)
# --------------------------------------------------------------------------------------------


def hand_point_mass_J_norm(phi, theta, l, q, n, vacts):
    """J_norm of a point-mass (V)ACTS, built from the block formulas by hand (one design)."""
    m = len(phi)
    A = np.zeros((3 * m, 3 + 2 * m))
    Bm = np.zeros((3 * m, 3 * n + (m if vacts else 0)))
    for i in range(m):
        A[3 * i : 3 * i + 3, :3] = np.eye(3)
        A[3 * i : 3 * i + 3, 3 + 2 * i : 5 + 2 * i] = l[i] * cable_direction_derivative(
            phi[i], theta[i]
        )
        Bm[3 * i : 3 * i + 3, 3 * q[i] : 3 * q[i] + 3] = np.eye(3)
        if vacts:
            Bm[3 * i : 3 * i + 3, 3 * n + i] = -cable_direction(phi[i], theta[i])
    J = np.linalg.lstsq(A, Bm, rcond=None)[0]
    D = np.diag(np.concatenate([np.ones(3), np.repeat(l, 2)]))
    return D @ J


def random_point_mass(seed, m=3):
    rng = np.random.default_rng(seed)
    return (
        rng.uniform(-np.pi, np.pi, m),
        rng.uniform(np.deg2rad(5), np.deg2rad(85), m),
        rng.uniform(0.5, 3.0, m),
    )


@pytest.mark.parametrize("arch", ["acts", "vacts"])
@pytest.mark.parametrize("seed", range(5))
def test_manipulability_equals_sqrt_det_when_full_row_rank(arch, seed):
    phi, theta, l = random_point_mass(seed)
    Jn = hand_point_mass_J_norm(phi, theta, l, [0, 1, 2], 3, arch == "vacts")
    assert np.linalg.matrix_rank(Jn) == 9
    expect = np.sqrt(np.linalg.det(Jn @ Jn.T))
    got = manipulability(phi, theta, l, [0, 1, 2], 3, arch)
    np.testing.assert_allclose(got, expect, rtol=1e-9)
    np.testing.assert_allclose(inverse_manipulability(phi, theta, l, [0, 1, 2], 3, arch), 1 / got)


def test_manipulability_of_rigid_body_full_row_rank():
    rng = np.random.default_rng(21)
    m = 6  # six cables on six multirotors: A is 18×18, J_norm 18×18
    phi, theta = rng.uniform(-3, 3, m), rng.uniform(0.2, 1.4, m)
    l = rng.uniform(0.5, 2, m)
    x_B = rng.normal(size=(m, 3)) * 0.3
    R_p = rpy_matrix(rng.normal(size=3))
    A = forward_jacobian(phi, theta, l, R_p, x_B, length_rates=False)
    J = np.linalg.solve(A, np.eye(3 * m))
    D = np.diag(np.concatenate([np.ones(6), np.repeat(l, 2)]))
    expect = abs(np.linalg.det(D @ J))
    got = manipulability(phi, theta, l, range(m), m, attachments=x_B, R_p=R_p)
    np.testing.assert_allclose(got, expect, rtol=1e-9)


def test_manipulability_rank_deficient_is_product_of_nonzero_singular_values():
    # ACTS with 2 multirotors and 3 cables: J is 9×6 of rank 6, J Jᵀ is singular
    phi, theta, l = random_point_mass(31)
    Jn = hand_point_mass_J_norm(phi, theta, l, [0, 1, 1], 2, vacts=False)
    assert np.linalg.matrix_rank(Jn) == 6
    expect = np.sqrt(np.linalg.det(Jn.T @ Jn))  # nonzero eigenvalues of J Jᵀ = those of JᵀJ
    got = manipulability(phi, theta, l, [0, 1, 1], 2)
    np.testing.assert_allclose(got, expect, rtol=1e-9)
    assert np.linalg.det(Jn @ Jn.T) < 1e-12 * expect**2  # sqrt(det) would give 0


def test_manipulability_index_edge_cases():
    assert manipulability_index(np.zeros((4, 3, 5))).tolist() == [0.0] * 4
    J = np.diag([2.0, 3.0, 1e-14])
    np.testing.assert_allclose(manipulability_index(J), 6.0)
    np.testing.assert_allclose(manipulability_index(J, rtol=1e-16), 6e-14)


def test_normalized_jacobian_weights():
    J = np.ones((2, 3 + 4, 5))
    l = np.array([[2.0, 3.0], [4.0, 5.0]])
    Jn = normalized_jacobian(J, l)
    np.testing.assert_array_equal(Jn[1, :, 0], [1, 1, 1, 4, 4, 5, 5])
    Jn = normalized_jacobian(np.ones((6 + 6, 2)), [2.0, 3.0], angular=True, length_rates=True)
    np.testing.assert_array_equal(Jn[:, 0], [1] * 6 + [2, 2, 1, 3, 3, 1])
    with pytest.raises(ConfigError):
        normalized_jacobian(np.ones((8, 2)), [2.0, 3.0])


def _non_degenerate(phi, theta):
    return abs(np.linalg.det(cable_direction(phi, theta))) > 0.05


angles3 = st.lists(st.floats(-np.pi, np.pi), min_size=3, max_size=3)
incl3 = st.lists(st.floats(np.deg2rad(5.0), np.deg2rad(85.0)), min_size=3, max_size=3)
len3 = st.lists(st.floats(0.5, 3.0), min_size=3, max_size=3)


@HYP
@given(phi=angles3, theta=incl3, l=len3)
def test_vacts_manipulability_at_least_acts(phi, theta, l):
    phi, theta, l = map(np.asarray, (phi, theta, l))
    assume(_non_degenerate(phi, theta))
    w_a = manipulability(phi, theta, l, [0, 1, 2], 3, "acts")
    w_v = manipulability(phi, theta, l, [0, 1, 2], 3, "vacts")
    assert w_a > 0
    assert w_v >= w_a * (1 - 1e-9)


@HYP
@given(phi=angles3, theta=incl3, l=len3, yaw=st.floats(-np.pi, np.pi))
def test_manipulability_invariant_under_yaw_of_the_whole_system(phi, theta, l, yaw):
    phi, theta, l = map(np.asarray, (phi, theta, l))
    assume(_non_degenerate(phi, theta))
    for arch in ("acts", "vacts"):
        w0 = manipulability(phi, theta, l, [0, 1, 2], 3, arch)
        w1 = manipulability(phi + yaw, theta, l, [0, 1, 2], 3, arch)
        np.testing.assert_allclose(w1, w0, rtol=1e-8)
    # rigid body: yawing the payload frame (payload-frame data unchanged) is a whole-system yaw
    x_B = 0.2 * np.array([[1.0, 0, 0], [-0.5, 0.8, 0.1], [-0.5, -0.8, -0.1]])
    R_p = rpy_matrix([0.1, -0.2, 0.3])
    w0 = manipulability(phi, theta, l, [0, 1, 2], 3, "vacts", attachments=x_B, R_p=R_p)
    w1 = manipulability(phi, theta, l, [0, 1, 2], 3, "vacts", attachments=x_B, R_p=rot_z(yaw) @ R_p)
    np.testing.assert_allclose(w1, w0, rtol=1e-8)


@HYP
@given(phi=angles3, theta=incl3, l=len3, l2=len3)
def test_point_mass_manipulability_independent_of_lengths(phi, theta, l, l2):
    # eq. (35) normalisation: A = Ā diag(1, l_i, l_i) so J_norm = Ā⁻¹ B does not depend on l
    phi, theta = np.asarray(phi), np.asarray(theta)
    assume(_non_degenerate(phi, theta))
    for arch in ("acts", "vacts"):
        np.testing.assert_allclose(
            manipulability(phi, theta, l, [0, 1, 2], 3, arch),
            manipulability(phi, theta, l2, [0, 1, 2], 3, arch),
            rtol=1e-8,
        )


def test_manipulability_is_batched_and_isolates_nan_designs():
    rng = np.random.default_rng(41)
    phi = TABLE2_AZ + rng.normal(scale=0.2, size=(4, 5, 3))
    theta = rng.uniform(0.2, 1.3, (4, 5, 3))
    l = rng.uniform(0.5, 2, (4, 5, 3))
    theta[1, 2, 0] = np.nan
    w = manipulability(phi, theta, l, [0, 1, 2], 3, "vacts")
    assert w.shape == (4, 5)
    assert np.isnan(w[1, 2]) and np.isfinite(np.delete(w.ravel(), 1 * 5 + 2)).all()
    for a, b in [(0, 0), (3, 4), (2, 1)]:
        np.testing.assert_allclose(
            w[a, b], manipulability(phi[a, b], theta[a, b], l[a, b], [0, 1, 2], 3, "vacts")
        )
    # the same inclination for all cables, broadcast from shape (..., 1)
    th = np.deg2rad(np.linspace(10, 80, 8))[:, None]
    w = inverse_manipulability(TABLE2_AZ, th, 1.0, [0, 1, 2], 3)
    assert w.shape == (8,) and np.all(np.isfinite(w))


# --------------------------------------------------------------------------------------------
# w_s from Gram determinants (issue 13) against the SVD reference
# --------------------------------------------------------------------------------------------
near_singular = st.one_of(
    st.floats(np.deg2rad(5.0), np.deg2rad(85.0)),
    st.floats(1e-9, 1e-3),  # nearly vertical cables
    st.floats(np.pi / 2 - 1e-3, np.pi / 2 - 1e-9),  # nearly horizontal
)


@settings(max_examples=150, deadline=None)
@given(
    phi=angles3,
    theta=st.lists(near_singular, min_size=3, max_size=3),
    l=len3,
    pair=st.floats(0.0, 1e-4),
    arch=st.sampled_from(["acts", "vacts"]),
    rigid=st.booleans(),
)
def test_determinant_manipulability_equals_the_svd_reference(phi, theta, l, pair, arch, rigid):
    """Random configurations, near-singular ones included (vertical, horizontal, two cables
    almost in one vertical plane): equal to the SVD reference to 1e-10 relative, or within
    ~κ(A)·eps, the reference's own error, where A is ill-conditioned.  Where κ(J_norm)
    reaches the reference's rank tolerance (1e10) it drops singular values that the
    determinant keeps: the ACTS value is then checked in exact arithmetic (1/|det A|)."""
    phi, theta, l = map(np.asarray, (phi, theta, l))
    phi = phi.copy()
    phi[1] = phi[0] + pair if pair > 0 else phi[1]
    kw = {}
    if rigid:
        kw = {"attachments": 0.2 * np.array([[1.0, 0, 0], [-0.5, 0.8, 0.1], [-0.5, -0.8, -0.1]])}
    ref = manipulability(phi, theta, l, [0, 1, 2], 3, arch, method="svd", **kw)
    got = manipulability(phi, theta, l, [0, 1, 2], 3, arch, **kw)
    A = forward_jacobian(phi, theta, l, None, kw.get("attachments"), angular=rigid,
                         length_rates=False)  # fmt: skip
    kappa = np.linalg.cond(A @ A.T if rigid else A)  # rigid, 3 cables: A is wide
    rtol = max(1e-10, min(1.0, 100 * kappa * np.finfo(float).eps))  # κ = inf: singular
    Bm = inverse_jacobian([0, 1, 2], 3) if arch == "acts" else inverse_jacobian_vacts(
        cable_direction(phi, theta), [0, 1, 2], 3)  # fmt: skip
    s = np.linalg.svd(normalized_jacobian(jacobian(A, Bm), l, angular=rigid), compute_uv=False)
    if s[-1] > 1e-9 * s[0] or got == ref:  # the reference keeps every singular value
        np.testing.assert_allclose(got, ref, rtol=rtol)
    else:  # κ(J_norm) ~ 1/rtol: the reference drops singular values ≤ 1e-10·σ_max, the
        # determinant keeps them (J_norm has full rank): check the exact value instead
        assert np.isfinite(got) and got > 0
        if arch == "acts" and not rigid:
            exact = np.prod(np.repeat(l, 2)) / abs(_exact_det(A))
            np.testing.assert_allclose(got, exact, rtol=rtol)


def _exact_det(A) -> float:
    """det of a float matrix in exact rational arithmetic (Gaussian elimination)."""
    from fractions import Fraction

    M = [[Fraction(float(x)) for x in row] for row in A]
    n, det = len(M), Fraction(1)
    for c in range(n):
        p = next(r for r in range(c, n) if M[r][c] != 0)
        if p != c:
            M[c], M[p], det = M[p], M[c], -det
        det *= M[c][c]
        for r in range(c + 1, n):
            f = M[r][c] / M[c][c]
            if f:
                M[r] = [a - f * b for a, b in zip(M[r], M[c], strict=True)]
    return float(det)


@pytest.mark.parametrize("theta1", [1e-2, 1e-4, 1e-6])
def test_near_vertical_cable_against_exact_arithmetic(theta1):
    """ACTS, one cable per multirotor: B = I, so w_s = 1/|det A| exactly.  A nearly vertical
    cable makes A ill-conditioned (its azimuth column ~ sin θ): both paths stay within a few
    κ(A)·eps of the exact value (the determinant through QR, never through a Gram matrix)."""
    phi, theta, l = np.array([0.0, 0.0, 1.0]), np.array([1.0, theta1, 1.0]), np.ones(3)
    A = forward_jacobian(phi, theta, l, angular=False, length_rates=False)
    exact = 1.0 / abs(_exact_det(A))
    bound = 50 * np.linalg.cond(A) * np.finfo(float).eps
    got = manipulability(phi, theta, l, [0, 1, 2], 3, "acts")
    ref = manipulability(phi, theta, l, [0, 1, 2], 3, "acts", method="svd")
    np.testing.assert_allclose(got, exact, rtol=bound)
    np.testing.assert_allclose(ref, exact, rtol=bound)


def test_determinant_path_is_taken_and_falls_back_where_it_must():
    rng = np.random.default_rng(7)
    B = 2000
    phi = rng.uniform(-np.pi, np.pi, (B, 3))
    theta = rng.uniform(0.2, 1.4, (B, 3))
    theta[:10] = 1e-8  # nearly vertical: the Gram matrices are ill-conditioned
    l = np.ones((B, 3))
    A = forward_jacobian(phi, theta, l, angular=False, length_rates=False)
    Bm = inverse_jacobian([0, 1, 2], 3)
    w = np.concatenate([np.ones((B, 3)), np.repeat(l, 2, axis=-1)], axis=-1)
    calls = []
    real = kin.manipulability_index

    def spy(J, rtol=kin.DEFAULT_RANK_RTOL):
        calls.append(J.shape[0])
        return real(J, rtol)

    kin.manipulability_index = spy
    try:
        got = kin.manipulability_gram(A, Bm, w)
    finally:
        kin.manipulability_index = real
    assert calls and calls[0] < 100  # only the ill-conditioned designs went to the SVD
    ref = manipulability(phi, theta, l, [0, 1, 2], 3, method="svd")
    np.testing.assert_allclose(got, ref, rtol=1e-10)
    # two cables on one multirotor: B Bᵀ loses rank, every design goes to the SVD
    got = manipulability(phi[:50], theta[:50], l[:50], [0, 1, 1], 2)
    ref = manipulability(phi[:50], theta[:50], l[:50], [0, 1, 1], 2, method="svd")
    np.testing.assert_allclose(got, ref, rtol=1e-10)
    with pytest.raises(ConfigError, match=r"method: expected 'det' or 'svd', got 'qr'"):
        manipulability(phi[:1], theta[:1], l[:1], [0, 1, 2], 3, method="qr")
