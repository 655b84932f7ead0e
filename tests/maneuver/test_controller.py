"""The controller of Sec. III against independent references: the loop closure (eq. 1),
the statics (eq. 20), the flatness attitude of model.statics, the allocation (eq. 29) and
the speed–torque characteristic of SPEC §6."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from vacts_design.maneuver.controller import task_order
from vacts_design.maneuver.plant import quat_to_rot
from vacts_design.maneuver.simulate import draw_disturbances, equilibrium, make_plant
from vacts_design.model.geometry import cable_direction
from vacts_design.model.kinematics import multirotor_positions
from vacts_design.model.statics import attitude


def test_task_order_maps_spec_order_to_eq4_order():
    # SPEC §6: [x_p, φ1, θ1, φ2, θ2, l1, l2]; eq. 4: [x_p, φ1, θ1, l1, φ2, θ2, l2]
    np.testing.assert_array_equal(task_order(2), [0, 1, 2, 3, 4, 7, 5, 6, 8])


def test_measured_task_state_inverts_the_loop_closure(setup_of):
    setup = setup_of()
    ctrl = setup.controller
    rng = np.random.default_rng(4)
    N, m = 5, setup.m
    phi = rng.uniform(-np.pi, np.pi, (N, m))
    theta = rng.uniform(0.2, 1.2, (N, m))
    l = rng.uniform(0.8, 1.5, (N, m))
    p = rng.normal(size=(N, 3))
    R = quat_to_rot(rng.normal(size=(N, m, 4)))
    u = cable_direction(phi, theta)
    xJ = multirotor_positions(p, None, None, l, u, R, np.broadcast_to(ctrl.exit, (N, m, 3)))
    # rates: move along a random task velocity and difference the measurement
    w = rng.normal(size=(N, m, 3))
    vp, vJ = rng.normal(size=(N, 3)), rng.normal(size=(N, m, 3))
    meas = ctrl.measure(p, vp, xJ, vJ, R, w)
    np.testing.assert_allclose(meas.x[:, :3], p)
    np.testing.assert_allclose(meas.x[:, 3 : 3 + 2 * m : 2], phi, atol=1e-12)
    np.testing.assert_allclose(meas.x[:, 4 : 4 + 2 * m : 2], theta, atol=1e-12)
    np.testing.assert_allclose(meas.x[:, 3 + 2 * m :], l, atol=1e-12)
    h = 1e-6
    from vacts_design.model.geometry import skew

    def step(s):
        Rs = R + s * R @ skew(w)  # Ṙ = R [ω]×, body rates
        return ctrl.measure(p + s * vp, vp, xJ + s * vJ, vJ, Rs, w).x

    fd = (step(h) - step(-h)) / (2 * h)
    np.testing.assert_allclose(meas.v, fd, atol=1e-6)


def test_rest_command_is_the_statics_thrust_of_eq_20(setup_of):
    """At rest on the desired configuration, eq. 30 reduces to G_q: ``f_j = t u + m_j g e_z``."""
    setup = setup_of()
    ctrl = setup.controller
    plant = make_plant(setup, draw_disturbances(setup, [0]))
    Y, inp = equilibrium(setup, plant)
    p, vp, xG, vG, q, w, _, _ = plant.layout.split(Y)
    R = quat_to_rot(q)
    xJ = xG - np.einsum("njab,jb->nja", R, setup.com)
    meas = ctrl.measure(p, vp, xJ, vG, R, w)
    xd, vd, ad = setup.trajectory(np.zeros(1))
    f = ctrl.thrust_command(meas, xd, vd, ad)
    t = plant.evaluate(Y, inp)["tension"]
    u = plant.cables(Y)["u"]
    expected = t[..., None] * u
    expected[..., 2] += setup.mass * 9.81
    np.testing.assert_allclose(f, expected, atol=1e-10)


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 2**31 - 1), st.booleans())
def test_attitude_loop_targets_the_flatness_attitude_and_allocates_exactly(setup_of, seed, ff):
    setup = setup_of(controller={"moment_feedforward": ff})
    ctrl = setup.controller
    rng = np.random.default_rng(seed)
    N, n = 4, setup.n
    f_des = rng.normal(size=(N, n, 3)) * 0.5 + np.array([0.0, 0.0, 13.0])
    psi = rng.uniform(-np.pi, np.pi, (N, n))
    # attitudes near the desired ones (yaw authority is small: kappa = km/kf = 15 mm)
    R = attitude(f_des + rng.normal(size=(N, n, 3)) * 0.3, psi + rng.normal(size=(N, n)) * 0.002)
    w = rng.normal(size=(N, n, 3)) * 0.01
    tension = rng.uniform(0.0, 4.0, (N, setup.m))
    u = cable_direction(rng.uniform(-3, 3, (N, setup.m)), rng.uniform(0.3, 1.0, (N, setup.m)))
    out = ctrl.attitude_command(f_des, psi, R, w, tension, u)
    np.testing.assert_allclose(out["desired_attitude"], attitude(f_des, psi), atol=1e-12)
    # total thrust = f_des · body z
    fz = np.sum(f_des * R[..., :, 2], axis=-1)
    ok = ~out["saturated"]
    assert ok.any()
    np.testing.assert_allclose(out["thrust"][ok], fz[ok], rtol=1e-12)
    # the applied wrench is the allocation of the applied propeller thrusts (eq. 29)
    wrench = np.einsum("jkp,njp->njk", ctrl.allocation, out["propellers"])
    np.testing.assert_allclose(wrench[..., 0], out["thrust"], atol=1e-12)
    np.testing.assert_allclose(wrench[..., 1:], out["moment"], atol=1e-12)
    assert np.all(out["propellers"] >= ctrl.thrust_min[:, None] - 1e-15)
    assert np.all(out["propellers"] <= ctrl.thrust_max[:, None] + 1e-15)
    np.testing.assert_array_equal(out["propellers"][ok], out["command"][ok])


def test_winch_clip_is_the_speed_torque_characteristic(setup_of):
    """SPEC §6: ``|l̇| ≤ winch_limit · r_d ω_0 (1 − r_d t / τ_stall)`` for a guide exit."""
    setup = setup_of(controller={"winch_limit": 0.7})
    ctrl = setup.controller
    t = np.array([[0.0, 2.86, 40.0]])  # no load, the hover tension, beyond stall
    avail = ctrl.available_speed(t)
    r, w0, stall = 0.02, 6.545, 0.5886
    np.testing.assert_allclose(avail[0, :2], r * w0 * (1 - r * t[0, :2] / stall), rtol=1e-14)
    assert avail[0, 2] == 0.0
    from vacts_design.maneuver.controller import Measurement

    meas = Measurement(np.ones((1, 12)), np.zeros((1, 12)), None, None, None)  # type: ignore[arg-type]
    cmd, limit, clipped = ctrl.winch_command(meas, np.full(3, 0.2), np.ones(3), t)
    np.testing.assert_allclose(limit, 0.7 * avail)
    np.testing.assert_allclose(clipped, np.minimum(cmd, limit))
    # eq. 31: l̇ = l̇^d + k_c (l^d − l)
    cmd, _, _ = ctrl.winch_command(meas, np.full(3, 0.01), np.full(3, 1.05), t)
    np.testing.assert_allclose(cmd, 0.01 + 2.0 * 0.05)
