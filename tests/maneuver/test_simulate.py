"""The closed loop: hover equilibrium, the error dynamics eq. 30 promises, winch saturation
exactly where the quintic outruns the servo, constraint drift, reproducibility."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import least_squares

from vacts_design.maneuver.simulate import (
    draw_disturbances,
    equilibrium,
    make_plant,
    simulate_batch,
)
from vacts_design.maneuver.trajectory import QUINTIC_PEAK_SPEED
from vacts_design.model.dynamics import tension_distribution
from vacts_design.model.geometry import cable_direction

THETA = np.radians(40.0)
T_HOVER = 0.67 * 9.81 / (3 * np.cos(THETA))  # m_p g / (3 cos θ), eq. 14 for the prototype


def lengths(m=3):
    return [3 + 2 * m + i for i in range(m)]


def test_hover_is_stationary_and_carries_the_eq14_tensions(setup_of):
    setup = setup_of(duration=10.0, controller={"moment_feedforward": True})
    out = simulate_batch(setup, [0])
    p, X = out["payload_position"][0], out["multirotor_position"][0]
    assert np.abs(p - p[0]).max() < 1e-9
    assert np.abs(X - X[0]).max() < 1e-9
    u = cable_direction(np.radians([0.0, 120.0, -120.0]), np.full(3, THETA))
    t14 = tension_distribution(u.T, 0.67 * np.eye(3), None, [0, 0, 0.67 * 9.81]).tension
    np.testing.assert_allclose(out["tension"][0], np.broadcast_to(t14, (501, 3)), rtol=1e-9)
    np.testing.assert_allclose(t14, T_HOVER, rtol=1e-12)
    assert not out["winch_saturated"].any() and not out["slack"].any()


def test_without_feedforward_the_hover_settles_off_target(setup_of):
    """The paper's attitude loop has no cable-moment feed-forward: each multirotor holds a
    tilt error against its cable's moment and the PD law settles with an offset."""
    out = simulate_batch(setup_of(duration=0.5, settle=6.0), [0])
    p = out["payload_position"][0]
    assert 0.01 < p[0, 2] < 0.06  # cm-level, upward, already at t = 0 (after the settling)
    np.testing.assert_allclose(p[-1, :2], 0.0, atol=1e-12)  # symmetric: no lateral error
    assert np.abs(p[-1] - p[0]).max() < 2e-4  # settled
    assert np.abs(out["payload_velocity"][0]).max() < 1e-3
    # at rest the tensions are still those of eq. 14 at the *actual* inclination
    th = np.radians(out["inclination"][0, -1])
    np.testing.assert_allclose(out["tension"][0, -1], 0.67 * 9.81 / (3 * np.cos(th)), rtol=1e-3)


@pytest.mark.parametrize("zeta", [1.0, 0.5])
def test_error_decays_as_the_chosen_second_order_system(setup_of, zeta):
    """Perfect model (centre of mass at the centroid, cable-moment feed-forward, attitude loop
    20× faster): a 5 cm step of the payload decays at σ = ω_n ζ within 5 %."""
    wn = 2.0
    setup = setup_of(
        ["quadrotors[*].com=[0, 0, 0]", "quadrotors[*].winches[0].offset=[0, 0, 0]"],
        duration=4.0,
        controller={
            "moment_feedforward": True,
            "natural_frequency": wn,
            "damping": zeta,
            "attitude_frequency": 40.0,
        },
    )
    plant = make_plant(setup, draw_disturbances(setup, [0]))
    Y, inp = equilibrium(setup, plant)
    lay = plant.layout
    p, vp, xG, *rest = (x.copy() for x in lay.split(Y))
    step = np.array([0.05, 0.0, 0.0])  # every body 5 cm along x: a pure payload-position error
    out = simulate_batch(setup, [0], initial=(lay.join(p + step, vp, xG + step, *rest), inp))
    t = out["time"]
    e = out["payload_position"][0, :, 0] - out["payload_position_desired"][:, 0]
    e0 = e[0]
    if zeta == 1.0:

        def model(x):
            return e0 * (1 + x[0] * t) * np.exp(-x[0] * t) - e

        fit = least_squares(model, [1.0]).x
    else:

        def model(x):
            s, wd = x
            return e0 * np.exp(-s * t) * (np.cos(wd * t) + s / wd * np.sin(wd * t)) - e

        fit = least_squares(model, [0.5, 1.5]).x
    assert fit[0] == pytest.approx(wn * zeta, rel=0.05)
    assert np.abs(model(fit)).max() < 0.03 * abs(e0)  # and the response has that shape


@pytest.mark.parametrize("margin", [0.97, 1.03])
def test_winch_saturates_exactly_when_the_quintic_outruns_the_servo(setup_of, margin):
    """FS5106R-like winches, cable 1's servo at its 4.8 V speed (0.18 s/60°, as a worn or
    under-volted servo): the 70 % clip at the hover tension is
    ``0.7 r_d ω_0 (1 − r_d t / τ_stall)``; a quintic whose peak speed is 3 % above it
    saturates cable 1 only, 3 % below it saturates nothing (as Fig. 12, where only cable 1
    lagged)."""
    w_weak = (np.pi / 3) / 0.18
    limit = 0.7 * 0.02 * w_weak * (1 - 0.02 * T_HOVER / 0.5886)
    dl = 0.1
    T = QUINTIC_PEAK_SPEED * dl / (margin * limit)  # peak = margin × limit
    setup = setup_of(
        [f"quadrotors[0].winches[0].no_load_speed={w_weak}"],
        duration=round(T + 0.5, 1),
        controller={"moment_feedforward": True},
        segments=((0.2, T, [(i, 1.0 + dl) for i in lengths()]),),
    )
    out = simulate_batch(setup, [0])
    sat = out["winch_saturated"][0]
    np.testing.assert_allclose(out["winch_speed_limit"][0, 0, 0], limit, rtol=1e-9)
    if margin > 1:
        assert sat[:, 0].any() and not sat[:, 1:].any()
        # clipped: the cable lags its reference, then catches up at the end
        lag = out["cable_length_desired"][:, 0] - out["cable_distance"][0, :, 0]
        assert lag.max() > 1e-3  # at least a millimetre behind
        # the servo never runs faster than the clip allows (its lag only smooths the corner)
        assert out["winch_speed"][0, :, 0].max() <= out["winch_speed_limit"][0, :, 0].max()
    else:
        assert not sat.any()


def test_constraint_drift_stays_below_1e8_m_over_a_fast_resize(setup_of):
    """The resize maneuver (1.0 → 1.4 → 1.0 m), five times faster than the paper's (winch
    servos fast enough to follow it), with the constraint error an attitude tick leaves
    before its projection logged."""
    L = lengths()
    setup = setup_of(
        ["quadrotors[*].winches[0].no_load_speed=40"],  # a servo fast enough for 0.38 m/s
        duration=6.0,
        segments=((0.5, 2.0, [(i, 1.4) for i in L]), (3.5, 2.0, [(i, 1.0) for i in L])),
    )
    out = simulate_batch(setup, [0])
    assert np.nanmax(out["constraint_error"]) < 1e-8
    assert np.abs(out["cable_distance"][0, -1] - 1.0).max() < 0.01
    assert not out["slack"].any()


def test_same_setup_and_seed_give_the_same_series_bit_for_bit(setup_of):
    kw = {
        "duration": 1.0,
        "disturbances": {
            "mass_error": 0.1,
            "external_force": [[-0.2, 0.2], [-0.2, 0.2], [0, 0]],
            "measurement_noise": {"position": 0.001, "velocity": 0.005},
            "seed": 7,
        },
        "segments": ((0.2, 0.6, [(0, 0.02)]),),
    }
    a = simulate_batch(setup_of(**kw), [0, 1])
    b = simulate_batch(setup_of(**kw), [0, 1])
    for key, v in a.items():
        if isinstance(v, np.ndarray):
            np.testing.assert_array_equal(v, b[key], err_msg=key)
    # each run's draws come from its own generator: run 1 alone has run 1's draws
    c = simulate_batch(setup_of(**kw), [1])
    np.testing.assert_array_equal(c["payload_mass"], a["payload_mass"][1:])
    np.testing.assert_array_equal(c["external_force"], a["external_force"][1:])
    assert a["payload_mass"][0] != a["payload_mass"][1]


def test_closed_loop_agrees_with_the_wrench_analysis_on_table_ii(setup_of):
    """The Table II VACTS has γ = −2.27 N at 50° (its drums' moments saturate the
    propellers): in closed loop it cannot hold the payload, which falls; its ACTS twin
    (γ = 4.41 N) hovers."""
    from tests.support import shipped_config
    from vacts_design.maneuver.margin import margin_along

    vacts, acts = shipped_config("vacts_table2.yaml"), shipped_config("acts_table2.yaml")
    fall = simulate_batch(setup_of(vacts, 1.0), [0])
    hold = simulate_batch(setup_of(acts, 1.0), [0])
    assert margin_along(vacts, fall)["capacity_margin"][0, 0] == pytest.approx(-2.268, abs=1e-3)
    assert margin_along(acts, hold)["capacity_margin"][0, 0] == pytest.approx(4.41, abs=5e-3)
    assert fall["propeller_saturated"][0].mean() > 0.9
    assert fall["payload_position"][0, -1, 2] < -0.2  # fell 20 cm and more in a second
    assert not hold["propeller_saturated"].any()
    assert abs(hold["payload_position"][0, -1, 2]) < 0.02
