"""The multibody plant against conservation laws, the statics of the wrench analysis and
the constraint it enforces; slack cables, impulses and the complementarity solver."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vacts_design.maneuver.plant import Inputs, energy, momentum, quat_to_rot, rot_to_quat
from vacts_design.maneuver.simulate import (
    TickStats,
    draw_disturbances,
    equilibrium,
    integrate_tick,
    lcp,
    make_plant,
)
from vacts_design.model.dynamics import tension_distribution
from vacts_design.model.geometry import cable_direction
from vacts_design.model.statics import attitude, thrust_vector

OPTS = {"method": "RK45", "rtol": 1e-6, "atol": 1e-9}


def spinning(setup, gravity, omega=3.0, kick=0.02, seed=0):
    """Every body turning about the vertical through the payload (a rigid rotation), plus
    random velocity kicks, projected onto the cable constraints; zero thrust and moment."""
    plant = make_plant(setup, draw_disturbances(setup, [0]))
    plant.gravity = np.array([0.0, 0.0, -gravity])
    Y, inp = equilibrium(setup, plant)
    lay = plant.layout
    p, vp, xG, vG, q, w, l, ld = (x.copy() for x in lay.split(Y))
    Om = np.array([0.0, 0.0, omega])
    rng = np.random.default_rng(seed)
    vG = np.cross(Om, xG - p[:, None]) + kick * rng.standard_normal(vG.shape)
    vp = vp + kick * rng.standard_normal(vp.shape)
    w = np.einsum("njba,b->nja", quat_to_rot(q), Om) + 2.5 * kick * rng.standard_normal(w.shape)
    Y = plant.project(lay.join(p, vp, xG, vG, q, w, l, ld), inp.taut)
    n, m = setup.n, setup.m
    free = Inputs(np.zeros((1, n)), np.zeros((1, n, 3)), np.zeros((1, m)), inp.taut)
    return plant, Y, free


def run_free(plant, Y, inp, seconds, dt=0.005):
    stats = TickStats()
    states = [Y]
    drift = 0.0
    for k in range(round(seconds / dt)):
        Y, inp = integrate_tick(plant, Y, inp, k * dt, (k + 1) * dt, OPTS, stats)
        drift = max(drift, float(np.abs(plant.constraint_error(Y, inp.taut)).max()))
        Y = plant.project(Y, inp.taut)
        states.append(Y)
    return states, inp, stats, drift


def assert_momentum_kept_through_slack(plant, Y, inp, seconds):
    """Zero input, no gravity, the payload sent flying up (slack cables, caught by
    impulses): linear and angular momentum are kept at every tick and the inelastic
    impulses only dissipate.  Returns the states (the rigid payload's test reads them)."""
    Y = Y.copy()
    plant.layout.split(Y)[1][...] += np.array([0.0, 0.0, 0.3])  # v_p: the payload flies up
    inp = Inputs(inp.thrust, inp.moment, inp.winch_speed, np.zeros_like(inp.taut))
    P0, L0 = momentum(plant, Y)
    states, inp, stats, _ = run_free(plant, Y, inp, seconds)
    assert stats.taut_events > 0 and stats.impulse > 0  # slack cables caught by impulses
    for Yk in states:
        P, L = momentum(plant, Yk)
        np.testing.assert_allclose(P, P0, rtol=0, atol=1e-11)
        np.testing.assert_allclose(L, L0, rtol=0, atol=1e-9)
    # the inelastic impulses dissipate: the energy never grows
    E = np.array([energy(plant, Yk)[0] for Yk in states])
    assert E[-1] < E[0] and np.all(np.diff(E) < 1e-9 * E[0])
    return states


def test_zero_input_no_gravity_conserves_momentum_through_slack_and_impulses(setup_of):
    assert_momentum_kept_through_slack(*spinning(setup_of(), 0.0, kick=0.05), 2.0)


def test_gravity_controller_off_conserves_energy_over_10_s(setup_of):
    # horizontal cables spun about the vertical: taut for the whole 10 s, in free fall
    plant, Y, inp = spinning(setup_of(["cables[*].inclination=89.9"]), 9.81)
    E0 = energy(plant, Y)[0]
    states, inp, stats, drift = run_free(plant, Y, inp, 10.0)
    assert stats.events == 0 and inp.taut.all()
    E = np.array([energy(plant, Yk)[0] for Yk in states])
    assert np.max(np.abs(E - E0)) / abs(E0) < 1e-6
    assert drift < 1e-8  # constraint error an attitude tick leaves before its projection
    # the system fell: gravity did work, traded for kinetic energy
    pz = np.array([plant.layout.split(Yk)[0][0, 2] for Yk in states])
    assert pz[-1] < pz[0] - 0.5 * 9.81 * 10.0**2 * 0.99


def test_the_tensions_keep_the_cables_inextensible(setup_of):
    """φ̈ = d·d̈ + |ḋ|² − l l̈ − l̇² = 0 from the accelerations of evaluate() (finite
    differences of the state derivative along the flow, independent of the K matrix)."""
    plant, Y, inp = spinning(setup_of(), 9.81, kick=0.05, seed=3)
    inp = Inputs(
        np.full((1, 3), 12.0), np.array([[[0.01, -0.02, 0.0]] * 3]), np.full((1, 3), 0.05), inp.taut
    )
    f = plant.rhs_function(inp)
    y = Y.reshape(-1)
    h = 1e-6
    phidot = []
    for s in (-h, h):
        ys = y + s * f(0.0, y)
        Ys = ys.reshape(1, -1)
        geo = plant.cables(Ys)
        l, ld = plant.layout.split(Ys)[6:8]
        # φ̇ = |d| d/dt|d| − l l̇ = |d| (rate + l̇) − l l̇
        phidot.append(geo["dist"] * (geo["rate"] + ld) - l * ld)
    phiddot = (phidot[1] - phidot[0]) / (2 * h)
    out = plant.evaluate(Y, inp)
    assert np.all(out["tension"] > 0)
    np.testing.assert_allclose(phiddot, 0.0, atol=1e-6)


def test_rest_state_is_the_statics_of_the_wrench_analysis(setup_of):
    setup = setup_of()
    plant = make_plant(setup, draw_disturbances(setup, [0]))
    Y, inp = equilibrium(setup, plant)
    out = plant.evaluate(Y, inp)
    # every acceleration zero: the rest state is an equilibrium of the plant
    np.testing.assert_allclose(out["dY"], 0.0, atol=1e-12)
    # tensions: m_p g / (3 cos θ) for the symmetric prototype, = W⁺ m_p g (eq. 14)
    theta = np.radians(40.0)
    np.testing.assert_allclose(out["tension"], 0.67 * 9.81 / (3 * np.cos(theta)), rtol=1e-12)
    u = cable_direction(np.radians([0.0, 120.0, -120.0]), np.full(3, theta))
    t14 = tension_distribution(u.T, 0.67 * np.eye(3), None, [0, 0, 0.67 * 9.81]).tension
    np.testing.assert_allclose(out["tension"][0], t14, rtol=1e-12)
    # thrust magnitude and attitude: eq. 20 and the flatness construction of model.statics
    f = thrust_vector(t14[:, None] * u, setup.mass, 9.81)
    np.testing.assert_allclose(inp.thrust[0], np.linalg.norm(f, axis=-1), rtol=1e-12)
    R = quat_to_rot(plant.layout.split(Y)[4])[0]
    np.testing.assert_allclose(R, attitude(f, np.radians([0.0, 120.0, -120.0])), atol=1e-12)


def test_impulse_zeroes_the_stretch_rate_and_keeps_momentum(setup_of):
    plant, Y, _ = spinning(setup_of(), 0.0, kick=0.3, seed=5)
    lay = plant.layout
    p, vp, *rest = (x.copy() for x in lay.split(Y))
    vp = vp + np.array([[0.0, 0.0, -0.4]])  # the payload drops away: every cable stretches
    Y = lay.join(p, vp, *rest)
    assert np.all(plant.cables(Y)["rate"] > 0.1)
    active = np.array([[True, False, True]])
    Y2, lam = plant.velocity_impulse(Y, active)
    rate = plant.cables(Y2)["rate"]
    np.testing.assert_allclose(rate[active], 0.0, atol=1e-12)
    np.testing.assert_allclose(lam[~active], 0.0)
    for a, b in zip(momentum(plant, Y), momentum(plant, Y2), strict=True):
        np.testing.assert_allclose(a, b, atol=1e-12)
    assert energy(plant, Y2)[0] <= energy(plant, Y)[0] + 1e-12  # inelastic


def brute_lcp(K, b):
    """Every support whose solution is complementary (the oracle of lcp())."""
    m = len(b)
    found = []
    for S in itertools.product([False, True], repeat=m):
        sel = np.array(S)
        x = np.zeros(m)
        if sel.any():
            x[sel] = np.linalg.solve(K[np.ix_(sel, sel)], b[sel])
        w = K @ x - b
        if np.all(x[sel] >= -1e-12) and np.all(w[~sel] >= -1e-12):
            found.append(x)
    return found


@settings(max_examples=60, deadline=None)
@given(st.integers(1, 5), st.integers(0, 2**31 - 1))
def test_lcp_solves_the_complementarity_problem(m, seed):
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(m, m))
    K = A @ A.T + 0.1 * np.eye(m)
    b = rng.normal(size=m)
    sel = lcp(K, b)
    x = np.zeros(m)
    if sel.any():
        x[sel] = np.linalg.solve(K[np.ix_(sel, sel)], b[sel])
    w = K @ x - b
    assert np.all(x >= -1e-10) and np.all(w >= -1e-10)
    assert abs(x @ w) < 1e-9
    solutions = brute_lcp(K, b)  # unique for K positive definite
    assert all(np.allclose(s, solutions[0], atol=1e-9) for s in solutions)
    np.testing.assert_allclose(x, solutions[0], atol=1e-9)


def test_quaternion_round_trip():
    rng = np.random.default_rng(1)
    q = rng.normal(size=(20, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    q[q[:, 0] < 0] *= -1
    R = quat_to_rot(q)
    np.testing.assert_allclose(
        R @ np.swapaxes(R, 1, 2), np.broadcast_to(np.eye(3), R.shape), atol=1e-14
    )
    np.testing.assert_allclose(rot_to_quat(R), q, atol=1e-12)


@pytest.mark.parametrize("runs", [1, 3])
def test_runs_of_a_batch_do_not_interact(setup_of, runs):
    """The batched right-hand side of N identical runs is N copies of one run's."""
    setup = setup_of()
    plant1 = make_plant(setup, draw_disturbances(setup, [0]))
    Y1, inp1 = equilibrium(setup, plant1)
    Y1 = Y1 + 1e-3 * np.random.default_rng(2).standard_normal(Y1.shape)
    plantN = make_plant(setup, draw_disturbances(setup, [0] * runs))
    YN = np.repeat(Y1, runs, axis=0)
    inpN = Inputs(
        *(
            np.repeat(a, runs, axis=0)
            for a in (inp1.thrust, inp1.moment, inp1.winch_speed, inp1.taut)
        )
    )
    a = plant1.evaluate(Y1, inp1)
    b = plantN.evaluate(YN, inpN)
    for k in ("dY", "tension"):
        np.testing.assert_array_equal(b[k], np.repeat(a[k], runs, axis=0))
