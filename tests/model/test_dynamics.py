"""Tests of vacts_design.model.dynamics (eqs. 12-26) against independent references.

References: the Newton-Euler equations (12-13) and (20) written out term by term, closed-form
tensions of the symmetric Table II hover, the normal equations for the minimum-norm solution,
centre-of-mass Newton-Euler for the exact payload model, and eqs. (10, 14, 22) composed by
hand with least squares.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vacts_design.base.errors import ConfigError, VactsError
from vacts_design.model.dynamics import (
    GRAVITY,
    cable_matrix_U,
    gravity_vector_d,
    inverse_dynamics,
    inverse_dynamics_matrices,
    multirotor_mass_matrix,
    null_space_basis,
    payload_bias,
    payload_mass_matrix,
    tension_distribution,
    thrust_forces,
)
from vacts_design.model.geometry import cable_direction, rpy_matrix
from vacts_design.model.kinematics import (
    forward_jacobian,
    inverse_jacobian,
    second_order_term,
)

G = np.array(GRAVITY)


def wrench_matrix(R_p, x_B, u):
    """W of eq. (16), built by hand (batched): columns [R_p u_i; R_p (x_Bi × u_i)]."""
    top = np.einsum("...ab,...mb->...am", R_p, u)
    bottom = np.einsum("...ab,...mb->...am", R_p, np.cross(x_B, u))
    return np.concatenate([top, bottom], axis=-2)


def random_spd(rng, shape):
    L = rng.normal(size=(*shape, 3, 3))
    return L @ np.swapaxes(L, -1, -2) + 0.1 * np.eye(3)


def random_rigid_case(seed, nb=5, m=8):
    rng = np.random.default_rng(seed)
    R_p = rpy_matrix(rng.normal(size=(nb, 3)))
    x_B = rng.normal(size=(nb, m, 3)) * 0.3
    u = cable_direction(rng.uniform(-3, 3, (nb, m)), rng.uniform(0.1, 1.4, (nb, m)))
    return {
        "rng": rng,
        "R_p": R_p,
        "x_B": x_B,
        "u": u,
        "W": wrench_matrix(R_p, x_B, u),
        "m_p": rng.uniform(0.5, 3, nb),
        "I_p": random_spd(rng, (nb,)),
        "omega": rng.normal(size=(nb, 3)),
        "x_C": rng.normal(size=(nb, 3)) * 0.1,
        "w_e": rng.normal(size=(nb, 6)),
        "acc": rng.normal(size=(nb, 3)),
        "alpha": rng.normal(size=(nb, 3)),
    }


# --------------------------------------------------------------------------------------------
# payload
# --------------------------------------------------------------------------------------------


def test_payload_mass_matrix_eq15():
    I_p = random_spd(np.random.default_rng(0), (2,))
    M = payload_mass_matrix([1.5, 2.0], I_p)
    assert M.shape == (2, 6, 6)
    np.testing.assert_array_equal(M[1, :3, :3], 2.0 * np.eye(3))
    np.testing.assert_array_equal(M[0, 3:, 3:], I_p[0])
    np.testing.assert_array_equal(M[:, :3, 3:], 0.0)
    np.testing.assert_array_equal(payload_mass_matrix(1.0), np.eye(3))
    np.testing.assert_array_equal(payload_bias(2.0), -2.0 * G)
    np.testing.assert_array_equal(payload_bias(2.0, w_e=[1.0, 2, 3]), -2.0 * G - [1, 2, 3])


def test_tension_distribution_satisfies_newton_euler_eqs_12_13():
    c_ = random_rigid_case(1)
    W = c_["W"]
    assert np.all(np.linalg.matrix_rank(W) == 6)
    M_p = payload_mass_matrix(c_["m_p"], c_["I_p"])
    c = payload_bias(c_["m_p"], c_["I_p"], c_["omega"], c_["R_p"], c_["x_C"], G, c_["w_e"])
    acc = np.concatenate([c_["acc"], c_["alpha"]], axis=-1)
    lam = c_["rng"].normal(size=(5, 2))
    t, N = tension_distribution(W, M_p, acc, c, null_coeffs=lam)
    assert t.shape == (5, 8) and N.shape == (5, 8, 2)
    # eq. (12) and (13), term by term
    m_p, R_p, x_B, u, I_p, w = (c_[k] for k in ("m_p", "R_p", "x_B", "u", "I_p", "omega"))
    f_e, m_e = c_["w_e"][:, :3], c_["w_e"][:, 3:]
    cable_force = np.einsum("bij,bmj,bm->bi", R_p, u, t)
    np.testing.assert_allclose(
        f_e + m_p[:, None] * G + cable_force, m_p[:, None] * c_["acc"], atol=1e-9
    )
    r_C = np.einsum("bij,bj->bi", R_p, c_["x_C"])
    cable_moment = np.einsum("bij,bmj,bm->bi", R_p, np.cross(x_B, u), t)
    lhs = m_e + np.cross(r_C, m_p[:, None] * G) + cable_moment
    Iw = np.einsum("bij,bj->bi", I_p, w)
    rhs = np.einsum("bij,bj->bi", I_p, c_["alpha"]) + np.cross(w, Iw)
    np.testing.assert_allclose(lhs, rhs, atol=1e-9)


def test_point_mass_tension_distribution():
    rng = np.random.default_rng(2)
    u = cable_direction(rng.uniform(-3, 3, (6, 4)), rng.uniform(0.1, 1.4, (6, 4)))
    W = np.swapaxes(u, -1, -2)  # point mass: W = [u_1 … u_m]
    acc = rng.normal(size=(6, 3))
    f_e = rng.normal(size=(6, 3))
    t, N = tension_distribution(W, payload_mass_matrix(1.3), acc, payload_bias(1.3, w_e=f_e))
    np.testing.assert_allclose(f_e + 1.3 * G + np.einsum("bmi,bm->bi", u, t), 1.3 * acc, atol=1e-9)
    assert N.shape == (6, 4, 1)


def test_tension_is_minimum_norm_and_null_basis_is_orthonormal():
    c_ = random_rigid_case(3)
    W = c_["W"]
    rhs = c_["rng"].normal(size=(5, 6))
    t, N = tension_distribution(W, np.eye(6), None, rhs)
    # normal equations of the minimum-norm problem: t = Wᵀ (W Wᵀ)⁻¹ rhs
    WWt = W @ np.swapaxes(W, -1, -2)
    expect = np.einsum("bji,bj->bi", W, np.linalg.solve(WWt, rhs[..., None])[..., 0])
    np.testing.assert_allclose(t, expect, atol=1e-10)
    np.testing.assert_allclose(W @ N, 0.0, atol=1e-12)
    np.testing.assert_allclose(
        np.swapaxes(N, -1, -2) @ N, np.broadcast_to(np.eye(2), (5, 2, 2)), atol=1e-12
    )
    np.testing.assert_allclose(np.einsum("bmk,bm->bk", N, t), 0.0, atol=1e-10)
    # together with the row space of W the basis spans R^m
    assert np.all(np.linalg.matrix_rank(np.concatenate([np.swapaxes(W, -1, -2), N], -1)) == 8)


@settings(max_examples=60, deadline=None)
@given(
    lam=st.lists(st.floats(-100, 100), min_size=2, max_size=2),
    seed=st.integers(0, 2**16),
)
def test_any_other_solution_has_a_larger_norm(lam, seed):
    c_ = random_rigid_case(seed, nb=1)
    rhs = c_["rng"].normal(size=(1, 6))
    t0, _ = tension_distribution(c_["W"], np.eye(6), None, rhs)
    t1, _ = tension_distribution(c_["W"], np.eye(6), None, rhs, null_coeffs=[lam])
    np.testing.assert_allclose(c_["W"] @ t1[..., None], c_["W"] @ t0[..., None], atol=1e-8)
    n0, n1 = np.linalg.norm(t0), np.linalg.norm(t1)
    np.testing.assert_allclose(n1**2, n0**2 + np.sum(np.square(lam)), rtol=1e-9, atol=1e-9)
    assert n1 >= n0 * (1 - 1e-12)


def test_null_space_basis_rank_deficient_and_square():
    W = np.array([[1.0, 1.0, 0.0, 0.0], [2.0, 2.0, 0.0, 0.0], [0.0, 0.0, 1.0, 1.0]])
    N = null_space_basis(W)
    assert N.shape == (4, 1)
    np.testing.assert_allclose(W @ N, 0.0, atol=1e-12)
    assert null_space_basis(np.eye(3)).shape == (3, 0)


def test_nan_design_is_isolated():
    c_ = random_rigid_case(4)
    W = c_["W"].copy()
    W[2, 0, 0] = np.nan
    t, N = tension_distribution(W, np.eye(6), None, np.ones((5, 6)))
    assert np.all(np.isnan(t[2])) and np.all(np.isfinite(t[[0, 1, 3, 4]]))
    assert np.all(np.isnan(N[2])) and np.all(np.isfinite(N[[0, 1, 3, 4]]))


def test_exact_com_coupling_matches_newton_euler_about_the_centre_of_mass():
    c_ = random_rigid_case(5)
    m, R_p, w, a_P, alpha = (c_[k] for k in ("m_p", "R_p", "omega", "acc", "alpha"))
    r = np.einsum("bij,bj->bi", R_p, c_["x_C"])
    I_C = c_["I_p"]
    # parallel axis theorem: inertia about P
    rr = np.einsum("bi,bj->bij", r, r)
    I_P = I_C + m[:, None, None] * (np.sum(r * r, -1)[:, None, None] * np.eye(3) - rr)
    # Newton-Euler about C, moments transported to P
    a_C = a_P + np.cross(alpha, r) + np.cross(w, np.cross(w, r))
    F = m[:, None] * a_C
    M_C = np.einsum("bij,bj->bi", I_C, alpha) + np.cross(w, np.einsum("bij,bj->bi", I_C, w))
    M_P = M_C + np.cross(r, F)
    mg = m[:, None] * G
    cables = np.concatenate(
        [F - mg - c_["w_e"][:, :3], M_P - np.cross(r, mg) - c_["w_e"][:, 3:]], -1
    )
    M = payload_mass_matrix(m, I_P, com_offset=r)
    c = payload_bias(m, I_P, w, R_p, c_["x_C"], G, c_["w_e"], com_coupling=True)
    acc = np.concatenate([a_P, alpha], -1)
    np.testing.assert_allclose(np.einsum("bij,bj->bi", M, acc) + c, cables, atol=1e-10)
    # the paper's eqs. (15, 17) miss the coupling: they disagree unless x_C = 0
    M0 = payload_mass_matrix(m, I_P)
    c0 = payload_bias(m, I_P, w, R_p, c_["x_C"], G, c_["w_e"])
    assert np.max(np.abs(np.einsum("bij,bj->bi", M0, acc) + c0 - cables)) > 1e-3
    zero = np.zeros_like(r)
    np.testing.assert_allclose(
        payload_mass_matrix(m, I_C, com_offset=zero), payload_mass_matrix(m, I_C)
    )
    np.testing.assert_allclose(
        payload_bias(m, I_C, w, R_p, zero, G, com_coupling=True), payload_bias(m, I_C, w, R_p)
    )


# --------------------------------------------------------------------------------------------
# multirotors
# --------------------------------------------------------------------------------------------


def test_U_Mq_d_and_thrust_match_eq20_per_multirotor():
    rng = np.random.default_rng(6)
    q, n, m = [0, 2, 1, 2, 0], 3, 5
    u = cable_direction(rng.uniform(-3, 3, (4, m)), rng.uniform(0.1, 1.4, (4, m)))
    t = rng.uniform(0, 10, (4, m))
    masses = rng.uniform(1, 2, (4, n))
    xdd = rng.normal(size=(4, n, 3))
    U = cable_matrix_U(u, q, n)
    assert U.shape == (4, 9, 5)
    f = thrust_forces(
        multirotor_mass_matrix(masses), xdd.reshape(4, -1), U, t, gravity_vector_d(masses)
    ).reshape(4, n, 3)
    for j in range(n):  # eq. (20): f_j + m_j g − Σ_k t_k u_k = m_j ẍ_j
        cables = sum(t[:, i, None] * u[:, i] for i in range(m) if q[i] == j)
        expect = masses[:, j, None] * xdd[:, j] - masses[:, j, None] * G + cables
        np.testing.assert_allclose(f[:, j], expect, atol=1e-12)
    np.testing.assert_allclose(gravity_vector_d([1.2, 2.0]), [0, 0, 1.2 * 9.81, 0, 0, 2 * 9.81])
    np.testing.assert_array_equal(
        multirotor_mass_matrix([2.0, 3.0]), np.diag([2.0] * 3 + [3.0] * 3)
    )


def test_static_hover_table2_point_mass():
    # Table II: m_q = 1.05 kg, m_w = 0.15 kg, m_p = 1 kg, azimuths 0/120/-120 deg
    m_j, m_p = 1.05 + 0.15, 1.0
    theta = np.deg2rad(np.linspace(10, 80, 8))[:, None] * np.ones(3)
    u = cable_direction(np.deg2rad([0.0, 120.0, -120.0]), theta)
    W = np.swapaxes(u, -1, -2)
    t, N = tension_distribution(W, payload_mass_matrix(m_p), None, payload_bias(m_p))
    assert N.shape == (8, 3, 0)
    t_closed = m_p * 9.81 / (3 * np.cos(theta))  # symmetric hover, closed form
    np.testing.assert_allclose(t, t_closed, rtol=1e-12)
    masses = np.full(3, m_j)
    f = thrust_forces(
        multirotor_mass_matrix(masses),
        None,
        cable_matrix_U(u, [0, 1, 2], 3),
        t,
        gravity_vector_d(masses),
    ).reshape(8, 3, 3)
    expect = t_closed[..., None] * u + m_j * 9.81 * np.array([0, 0, 1.0])
    np.testing.assert_allclose(f, expect, atol=1e-12)
    # global balance: the thrusts carry everything
    np.testing.assert_allclose(f.sum(axis=1)[:, 2], (m_p + 3 * m_j) * 9.81)
    np.testing.assert_allclose(f.sum(axis=1)[:, :2], 0.0, atol=1e-12)


# --------------------------------------------------------------------------------------------
# inverse dynamics (eqs. 24-26)
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("rigid", [True, False])
def test_inverse_dynamics_eq24_equals_eq22_composed_by_hand(rigid):
    rng = np.random.default_rng(7 if rigid else 8)
    nb = 4
    q, n = ([0, 0, 1, 1, 2, 2], 3) if rigid else ([0, 1, 2], 3)
    m = len(q)
    phi, theta = rng.uniform(-3, 3, (nb, m)), rng.uniform(0.2, 1.3, (nb, m))
    l = rng.uniform(0.5, 2, (nb, m))
    R_p = rpy_matrix(rng.normal(size=(nb, 3))) if rigid else np.broadcast_to(np.eye(3), (nb, 3, 3))
    x_B = rng.normal(size=(nb, m, 3)) * 0.3 if rigid else np.zeros((nb, m, 3))
    u = cable_direction(phi, theta)
    u_w = np.einsum("bij,bmj->bmi", R_p, u)
    A = forward_jacobian(phi, theta, l, R_p, x_B if rigid else None, angular=rigid)
    B = inverse_jacobian(q, n)
    kw = {"R_p": R_p, "omega_p": rng.normal(size=(nb, 3)), "attachments": x_B} if rigid else {}
    b = second_order_term(
        phi,
        theta,
        l,
        rng.normal(size=(nb, m)),
        rng.normal(size=(nb, m)),
        rng.normal(size=(nb, m)),
        **kw,
    )
    masses = rng.uniform(1, 2, (nb, n))
    m_p = rng.uniform(0.5, 2, nb)
    if rigid:
        W = wrench_matrix(R_p, x_B, u)
        I_p = random_spd(rng, (nb,))
        M_p = payload_mass_matrix(m_p, I_p)
        c = payload_bias(m_p, I_p, kw["omega_p"], R_p, rng.normal(size=(nb, 3)) * 0.1, G)
    else:
        W = np.swapaxes(u_w, -1, -2)
        M_p = payload_mass_matrix(m_p)
        c = payload_bias(m_p)
    M_q, U, d = multirotor_mass_matrix(masses), cable_matrix_U(u_w, q, n), gravity_vector_d(masses)
    D_q, G_q = inverse_dynamics_matrices(A, B, W, M_p, M_q, U, c, d, b)
    xdd_t = rng.normal(size=(nb, A.shape[-1]))
    f = inverse_dynamics(D_q, G_q, xdd_t)
    dp = W.shape[-2]
    for k in range(nb):  # eq. (10) then (14) then (22), with least squares for B⁺ and W⁺
        qdd = np.linalg.lstsq(B, A[k] @ xdd_t[k] + b[k], rcond=None)[0]
        t = np.linalg.lstsq(W[k], M_p[k] @ xdd_t[k, :dp] + c[k], rcond=None)[0]
        f_hand = M_q[k] @ qdd + U[k] @ t + d[k]
        np.testing.assert_allclose(f[k], f_hand, atol=1e-9)
    assert np.max(np.abs(b)) > 0.1  # b contributes, so dropping it would fail


def test_inverse_dynamics_argument_errors():
    A = np.zeros((9, 9))
    B = inverse_jacobian([0, 1, 2], 3)
    W, M_p, M_q = np.zeros((3, 3)), np.eye(3), np.eye(9)
    U, c, d = np.zeros((9, 3)), np.zeros(3), np.zeros(9)
    with pytest.raises(ConfigError):  # VACTS joint matrix has extra l̈ columns
        inverse_dynamics_matrices(A, np.zeros((9, 12)), W, M_p, M_q, U, c, d)
    with pytest.raises(ConfigError):
        inverse_dynamics_matrices(A, B, W, np.eye(6), M_q, U, c, d)
    with pytest.raises(VactsError):
        inverse_dynamics(np.zeros((9, 9)), np.zeros(9), np.zeros(8))
    with pytest.raises(VactsError):
        payload_bias(1.0, omega_p=[0, 0, 1.0])  # angular data for a point mass
    with pytest.raises(VactsError):
        tension_distribution(np.ones((3, 4)), np.eye(3), None, np.zeros(3), null_coeffs=[1, 2])
    with pytest.raises(VactsError):
        cable_matrix_U(np.ones((3, 3)), [0, 1], 2)
