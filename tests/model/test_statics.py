"""Winch exits (eqs. 18-19) and multirotor statics (eqs. 20-21), against independent checks."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from vacts_design.model.geometry import cable_direction
from vacts_design.model.statics import attitude, gravity_moment, thrust_vector
from vacts_design.model.winch import drum_exit, guide_exit, winch_rotation

unit_angles = st.tuples(st.floats(-np.pi, np.pi), st.floats(0.01, np.pi - 0.01))


@settings(max_examples=60, deadline=None)
@given(
    ang=unit_angles,
    rot=st.floats(-np.pi, np.pi),
    r=st.floats(0.001, 0.08),
    xoff=st.floats(-0.05, 0.05),
    wind=st.sampled_from([-1.0, 1.0]),
)
def test_drum_exit_is_tangent_on_the_drum(ang, rot, r, xoff, wind):
    u = cable_direction(*ang)
    R_w = winch_rotation(rot)
    offset = np.array([0.01, -0.02, 0.03])
    x_I, tau = drum_exit(u, offset, R_w, r, xoff, wind)
    xw = R_w.T @ (x_I - offset)
    uw = R_w.T @ u
    # on the drum circle of radius r, at x_off along the drum axis
    assert np.isclose(xw[0], xoff)
    assert np.isclose(np.hypot(xw[1], xw[2]), r)
    # tangential departure: the radius is perpendicular to the cable's drum-plane projection
    assert abs(xw[1] * uw[1] + xw[2] * uw[2]) < 1e-12
    # eq. (19): τ = (x_I^w × u^w)_x = wind r ‖(u_y, u_z)‖
    assert np.isclose(tau, np.cross(xw, uw)[0])
    assert np.isclose(tau, wind * r * np.hypot(uw[1], uw[2]))


def test_drum_exit_cable_straight_down_leaves_beside_the_drum():
    u = np.array([0.0, 0.0, 1.0])  # payload below: the cable goes down (d = -z)
    x_I, tau = drum_exit(u, np.zeros(3), np.eye(3), 0.02, 0.02, 1.0)
    np.testing.assert_allclose(x_I, [0.02, 0.02, 0.0], atol=1e-15)
    assert np.isclose(tau, 0.02)


def test_drum_exit_along_axis_has_no_torque():
    x_I, tau = drum_exit(np.array([1.0, 0, 0]), np.zeros(3), np.eye(3), 0.02, 0.0, 1.0)
    assert tau == 0.0 and np.all(np.isfinite(x_I))


def test_guide_exit_torque_is_r_times_t():
    x_I, tpt = guide_exit([0, 0, -0.064], np.array([0.015, 0.03]), (2,))
    np.testing.assert_allclose(x_I, [[0, 0, -0.064]] * 2)
    np.testing.assert_allclose(tpt, [0.015, 0.03])


@settings(max_examples=60, deadline=None)
@given(ang=unit_angles, t=st.floats(0, 30), psi=st.floats(-np.pi, np.pi))
def test_attitude_is_rotation_along_thrust_with_heading(ang, t, psi):
    u = cable_direction(*ang)
    f = thrust_vector(t * u, 1.2)
    R = attitude(f, psi)
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
    assert np.isclose(np.linalg.det(R), 1.0)
    np.testing.assert_allclose(R[:, 2], f / np.linalg.norm(f), atol=1e-12)
    # x_B lies in the vertical plane of heading ψ (y_B ⟂ x_C)
    xc = np.array([np.cos(psi), np.sin(psi), 0.0])
    assert abs(R[:, 1] @ xc) < 1e-12


@settings(max_examples=60, deadline=None)
@given(ang=unit_angles, t=st.floats(0, 20), psi=st.floats(-np.pi, np.pi))
def test_moment_balance_in_world_frame(ang, t, psi):
    """Propeller moment + gravity + cable moments about J vanish (eq. 21, zero rates)."""
    m, g = 1.2, 9.81
    x_G = np.array([0.003, -0.002, -0.0175])
    x_I = np.array([0.02, 0.015, -0.01])
    u = cable_direction(*ang)
    R = attitude(thrust_vector(t * u, m, g), psi)
    u_b = R.T @ u
    m_prop = gravity_moment(R, x_G, m, g) + np.cross(x_I, t * u_b)
    world = R @ m_prop + np.cross(R @ x_G, m * np.array([0, 0, -g])) + np.cross(R @ x_I, -t * u)
    np.testing.assert_allclose(world, 0.0, atol=1e-12)


def test_thrust_vector_eq20():
    u = cable_direction(0.3, 0.8)
    f = thrust_vector(5.0 * u, 1.2, 9.81)
    np.testing.assert_allclose(f, 5.0 * u + [0, 0, 1.2 * 9.81])
