"""The rigid-body payload (eqs. 12-13) and two cables on one multirotor (s_j = 2): the plant
against conservation laws and the statics of eq. 14 with the 6-D wrench matrix, the closed
loop against the second-order system eq. 30 promises on a step of the platform's position and
orientation, reproducibility, and γ along the trajectory with the platform's rotational
inertia in the dynamic task wrench."""

from __future__ import annotations

import numpy as np
import pytest
import yaml
from scipy.optimize import least_squares

from tests.maneuver.test_plant import assert_momentum_kept_through_slack, run_free
from tests.support import CONFIGS, shipped_config
from vacts_design.cli import main
from vacts_design.config.overrides import override_system
from vacts_design.config.paths import set_path
from vacts_design.maneuver.controller import rotation_log, rpy_of
from vacts_design.maneuver.margin import margin_along
from vacts_design.maneuver.output import read_timeseries
from vacts_design.maneuver.plant import Inputs, energy, momentum, quat_to_rot, rot_to_quat
from vacts_design.maneuver.simulate import (
    draw_disturbances,
    equilibrium,
    make_plant,
    simulate_batch,
)
from vacts_design.model.geometry import cable_direction, rpy_matrix
from vacts_design.model.pipeline import evaluate_point
from vacts_design.model.statics import attitude, thrust_vector

SIX, PAIRS = "rigid_body_6.yaml", "pairs_rigid_body.yaml"


def rigid(setup_of, name=SIX, overrides=(), **kw):
    return setup_of(override_system(shipped_config(name), list(overrides)), **kw)


def parts(plant, Y):
    lay = plant.layout
    return [x.copy() for x in (*lay.split(Y), *lay.payload_attitude(Y))]


def spinning(setup, gravity, omega=3.0, kick=0.02, seed=0):
    """Every body (the platform too) turning about the vertical through the platform's
    centre of mass, plus random kicks, projected onto the cables; zero thrust and moment."""
    plant = make_plant(setup, draw_disturbances(setup, [0]))
    plant.gravity = np.array([0.0, 0.0, -gravity])
    Y, inp = equilibrium(setup, plant)
    p, vp, xG, vG, q, w, l, ld, qp, wp = parts(plant, Y)
    Om = np.array([0.0, 0.0, omega])
    rng = np.random.default_rng(seed)
    vG = np.cross(Om, xG - p[:, None]) + kick * rng.standard_normal(vG.shape)
    vp = vp + kick * rng.standard_normal(vp.shape)
    w = np.einsum("njba,b->nja", quat_to_rot(q), Om) + 2.5 * kick * rng.standard_normal(w.shape)
    wp = np.einsum("nba,b->na", quat_to_rot(qp), Om) + 2.5 * kick * rng.standard_normal(wp.shape)
    Y = plant.project(plant.layout.join(p, vp, xG, vG, q, w, l, ld, qp, wp), inp.taut)
    n, m = setup.n, setup.m
    free = Inputs(np.zeros((1, n)), np.zeros((1, n, 3)), np.zeros((1, m)), inp.taut)
    return plant, Y, free


@pytest.mark.parametrize("name", [SIX, PAIRS])
def test_zero_input_no_gravity_conserves_linear_and_angular_momentum(setup_of, name):
    plant, Y, inp = spinning(rigid(setup_of, name), 0.0, kick=0.05)
    states = assert_momentum_kept_through_slack(plant, Y, inp, 1.0)  # the platform flies up
    qp = plant.layout.payload_attitude(states[-1])[0]
    np.testing.assert_allclose(np.sum(qp * qp, axis=-1), 1.0, atol=1e-15)  # renormalised


def test_gravity_controller_off_conserves_energy_over_10_s(setup_of):
    # near-horizontal cables spun about the vertical: taut for 10 s, in free fall
    plant, Y, inp = spinning(rigid(setup_of, SIX, ["cables[*].inclination=89.9"]), 9.81)
    E0 = energy(plant, Y)[0]
    states, inp, stats, drift = run_free(plant, Y, inp, 10.0)
    assert stats.events == 0 and inp.taut.all()
    E = np.array([energy(plant, Yk)[0] for Yk in states])
    assert np.max(np.abs(E - E0)) / abs(E0) < 1e-6
    assert drift < 1e-8  # the constraint error an attitude tick leaves before its projection
    pz = np.array([plant.layout.split(Yk)[0][0, 2] for Yk in states])
    assert pz[-1] < pz[0] - 0.5 * 9.81 * 10.0**2 * 0.99  # it fell: gravity did the work
    wp = plant.layout.payload_attitude(states[-1])[1]
    assert np.linalg.norm(wp) > 1.0  # the platform turned with the formation


@pytest.mark.parametrize("name", [SIX, PAIRS])
def test_the_tensions_keep_the_cables_inextensible(setup_of, name):
    """φ̈ = 0 for every cable from finite differences of the state derivative along the
    flow (independent of the constraint matrix and its rigid-body terms)."""
    setup = rigid(setup_of, name)
    plant, Y, inp = spinning(setup, 9.81, kick=0.05, seed=3)
    n, m = setup.n, setup.m
    rng = np.random.default_rng(1)
    inp = Inputs(
        np.full((1, n), 14.0), 0.02 * rng.standard_normal((1, n, 3)), np.full((1, m), 0.05),
        inp.taut,
    )  # fmt: skip
    f = plant.rhs_function(inp)
    y = Y.reshape(-1)
    h = 1e-6
    phidot = []
    for s in (-h, h):
        Ys = (y + s * f(0.0, y)).reshape(1, -1)
        geo = plant.cables(Ys)
        l, ld = plant.layout.split(Ys)[6:8]
        phidot.append(geo["dist"] * (geo["rate"] + ld) - l * ld)
    out = plant.evaluate(Y, inp)
    assert np.all(out["tension"] > 0)
    np.testing.assert_allclose((phidot[1] - phidot[0]) / (2 * h), 0.0, atol=1e-6)


def test_impulse_zeroes_the_stretch_rate_and_keeps_momentum(setup_of):
    plant, Y, _ = spinning(rigid(setup_of, SIX), 0.0, kick=0.3, seed=5)
    p, vp, *rest = parts(plant, Y)
    Y = plant.layout.join(p, vp + np.array([[0.0, 0.0, -0.4]]), *rest)  # every cable stretches
    assert np.all(plant.cables(Y)["rate"] > 0.05)
    active = np.array([[True, False, True, True, False, True]])
    Y2, lam = plant.velocity_impulse(Y, active)
    np.testing.assert_allclose(plant.cables(Y2)["rate"][active], 0.0, atol=1e-12)
    np.testing.assert_allclose(lam[~active], 0.0)
    for a, b in zip(momentum(plant, Y), momentum(plant, Y2), strict=True):
        np.testing.assert_allclose(a, b, atol=1e-12)
    assert energy(plant, Y2)[0] <= energy(plant, Y)[0] + 1e-12


def eq14_tensions(system, rpy_deg, az_deg, inc_deg, g=9.81):
    """t = W⁻¹ w (eq. 14 with the 6-D wrench matrix of eq. 16, square here): the weight at
    the centre of mass, its moment about P; built from the config alone."""
    pay = system["payload"]
    Rp = rpy_matrix(np.radians(rpy_deg))
    att = np.array(pay["attachments"], dtype=float)[[c["attachment"] for c in system["cables"]]]
    u = cable_direction(np.radians(az_deg), np.radians(inc_deg)) @ Rp.T
    W = np.vstack([u.T, np.cross(att @ Rp.T, u).T])
    F = np.array([0.0, 0.0, pay["mass"] * g])
    w = np.concatenate([F, np.cross(Rp @ np.array(pay["com"], dtype=float), F)])
    return np.linalg.solve(W, w), u


@pytest.mark.parametrize("name", [SIX, PAIRS])
def test_hover_is_stationary_and_carries_the_eq14_tensions(setup_of, name):
    setup = rigid(setup_of, name, duration=4.0, controller={"moment_feedforward": True})
    out = simulate_batch(setup, [0])
    p, X = out["payload_position"][0], out["multirotor_position"][0]
    assert np.abs(p - p[0]).max() < 1e-9 and np.abs(X - X[0]).max() < 1e-9
    R = rpy_matrix(np.radians(out["payload_orientation"][0]))
    assert np.abs(rotation_log(R @ R[0].T)).max() < 1e-9  # rad
    system = setup.system
    az, inc = out["azimuth"][0, 0], out["inclination"][0, 0]  # payload frame
    if name == SIX:  # the config's angles; a pair's follow from its multirotor's pose
        np.testing.assert_allclose(az % 360, [c["azimuth"] for c in system["cables"]], atol=1e-9)
    t14, u = eq14_tensions(system, [0, 0, 0], az, inc)
    np.testing.assert_allclose(out["tension"][0], np.broadcast_to(t14, out["tension"][0].shape),
                               rtol=1e-9)  # fmt: skip
    # the thrusts of the wrench analysis' statics (eq. 20): f_j = Σ t u + m_j g e_z
    E = np.zeros((setup.n, setup.m))
    E[setup.quad, np.arange(setup.m)] = 1.0
    f = thrust_vector(E @ (t14[:, None] * u), setup.mass, 9.81)
    np.testing.assert_allclose(out["thrust"][0, -1], np.linalg.norm(f, axis=-1), rtol=1e-9)
    assert not out["winch_saturated"].any() and not out["slack"].any()


def test_step_of_position_and_orientation_decays_as_the_second_order_system(setup_of):
    """Perfect model (multirotor centres of mass at their centroids, cable-moment
    feed-forward, attitude loop 20× faster): a 4 cm step of the platform along x and a 4°
    rotation about z decay each at σ = ω_n (ζ = 1) within 5 %."""
    wn = 2.0
    setup = rigid(
        setup_of, SIX, ["quadrotors[*].com=[0, 0, 0]"], duration=4.0,
        controller={"moment_feedforward": True, "natural_frequency": wn, "damping": 1.0,
                    "attitude_frequency": 40.0},
    )  # fmt: skip
    plant = make_plant(setup, draw_disturbances(setup, [0]))
    Y, inp = equilibrium(setup, plant)
    p, vp, xG, vG, q, w, l, ld, qp, wp = parts(plant, Y)
    # the whole formation turned 4° about the vertical through P and moved 4 cm along x:
    # a pure error of the platform's pose (cable angles in its frame, lengths unchanged);
    # the multirotors' thrust axes turn with it, their headings stay (a 4° yaw error of a
    # quadrotor would saturate its propellers: its yaw moment is the drag's)
    P = setup.trajectory.initial[:3]
    dR = rpy_matrix(np.radians([0.0, 0.0, 4.0]))
    shift = np.array([0.04, 0.0, 0.0])
    p = P + (p - P) @ dR.T + shift
    xG = P + (xG - P) @ dR.T + shift
    psi = setup.headings(setup.trajectory.initial[None])[0]
    q = rot_to_quat(attitude(quat_to_rot(q)[0][:, :, 2] @ dR.T, psi))[None]
    qp = rot_to_quat(dR @ quat_to_rot(qp))
    # (the exits moved with the attitudes: back onto |d| = l)
    Y0 = plant.project(plant.layout.join(p, vp, xG, vG, q, w, l, ld, qp, wp), inp.taut)
    out = simulate_batch(setup, [0], initial=(Y0, inp))
    assert np.nanmax(out["constraint_error"]) < 1e-8 and not out["slack"].any()
    t = out["time"]
    Rd = rpy_matrix(np.radians(out["payload_orientation_desired"]))
    R = rpy_matrix(np.radians(out["payload_orientation"][0]))
    errors = {
        "position": out["payload_position"][0, :, 0] - out["payload_position_desired"][:, 0],
        "orientation": -rotation_log(Rd @ np.swapaxes(R, -1, -2))[:, 2],
    }
    for what, e in errors.items():
        e0 = e[0]

        def model(x, e=e, e0=e0):
            return e0 * (1 + x[0] * t) * np.exp(-x[0] * t) - e

        fit = least_squares(model, [1.0]).x
        assert fit[0] == pytest.approx(wn, rel=0.05), what
        assert np.abs(model(fit)).max() < 0.03 * abs(e0), what


def test_rpy_and_angular_rates_round_trip():
    from vacts_design.maneuver.controller import angular_rates

    rng = np.random.default_rng(3)
    r = rng.uniform(-1.2, 1.2, (8, 3))
    np.testing.assert_allclose(rpy_of(rpy_matrix(r)), r, atol=1e-12)
    rate, acc = rng.normal(size=(8, 3)), rng.normal(size=(8, 3))
    w, a = angular_rates(r, rate, acc)
    h = 1e-6

    def omega(s):  # [ω]× = Ṙ Rᵀ by central differences along r(t) = r + s ṙ + s²/2 r̈
        Rm = rpy_matrix(r + (s - h) * rate + 0.5 * (s - h) ** 2 * acc)
        Rq = rpy_matrix(r + (s + h) * rate + 0.5 * (s + h) ** 2 * acc)
        S = (Rq - Rm) / (2 * h) @ np.swapaxes(rpy_matrix(r + s * rate + 0.5 * s * s * acc), 1, 2)
        return np.stack([S[:, 2, 1], S[:, 0, 2], S[:, 1, 0]], -1)

    np.testing.assert_allclose(w, omega(0.0), atol=1e-7)
    np.testing.assert_allclose(a, (omega(1e-4) - omega(-1e-4)) / 2e-4, atol=1e-5)


def test_margin_has_the_platforms_rotational_inertia_in_the_dynamic_wrench():
    system = shipped_config(SIX)
    rng = np.random.default_rng(0)
    N, T, m = 1, 2, 6
    az = np.broadcast_to([40.0, 80, 160, 200, 280, 320], (N, T, m)) + rng.normal(size=(N, T, m))
    log = {
        "azimuth": az,
        "inclination": 40.0 + 2 * rng.normal(size=(N, T, m)),
        "cable_distance": np.full((N, T, m), 1.1),
        "payload_mass": np.array([2.0]),
        "payload_acceleration": rng.normal(size=(N, T, 3)),  # of P: not used for a rigid body
        "payload_com_acceleration": rng.normal(size=(N, T, 3)),
        "payload_orientation": 3.0 * rng.normal(size=(N, T, 3)),
        "payload_angular_velocity": rng.normal(size=(N, T, 3)),
        "payload_angular_acceleration": 3.0 * rng.normal(size=(N, T, 3)),
        "external_force": rng.normal(size=(N, 3)) * 0.3,
    }
    g = margin_along(system, log)
    I_C = np.array(system["payload"]["inertia"], dtype=float)
    xC = np.array(system["payload"]["com"], dtype=float)
    mp = 2.0
    for k in range(T):
        ov: dict = {"payload.orientation": log["payload_orientation"][0, k].tolist()}
        for i in range(m):
            ov[f"cables[{i}].azimuth"] = float(log["azimuth"][0, k, i])
            ov[f"cables[{i}].inclination"] = float(log["inclination"][0, k, i])
            ov[f"cables[{i}].length"] = 1.1
        qs = evaluate_point(system, ov)
        assert g["capacity_margin"][0, k] == pytest.approx(qs.capacity_margin[0], abs=1e-9)
        # Newton-Euler about P (parallel-axis form, independent of the margin's about C):
        # the cables supply m a_C − f_e and I_P α + ω × I_P ω + m r_C × a_P − r_C × f_e
        R = rpy_matrix(np.radians(log["payload_orientation"][0, k]))
        r = R @ xC
        I_P = R @ (I_C + mp * (xC @ xC * np.eye(3) - np.outer(xC, xC))) @ R.T
        w, al = log["payload_angular_velocity"][0, k], log["payload_angular_acceleration"][0, k]
        aC = log["payload_com_acceleration"][0, k]
        aP = aC - np.cross(al, r) - np.cross(w, np.cross(w, r))
        fe = log["external_force"][0]
        moment = I_P @ al + np.cross(w, I_P @ w) + mp * np.cross(r, aP) - np.cross(r, fe)
        shift = np.concatenate([fe - mp * aC, -moment])
        dyn = evaluate_point(set_path(system, "task.external_wrench", [shift.tolist()]), ov)
        assert g["capacity_margin_dynamic"][0, k] == pytest.approx(dyn.capacity_margin[0], abs=1e-9)
        still = {**log, "payload_angular_acceleration": np.zeros((N, T, 3))}
        assert margin_along(system, still)["capacity_margin_dynamic"][0, k] != pytest.approx(
            g["capacity_margin_dynamic"][0, k], abs=1e-6
        )  # the rotational inertia matters


def test_rigid_study_is_reproducible_and_jobs_change_nothing(tmp_path):
    doc = yaml.safe_load((CONFIGS.parent / "studies/extra/rigid_platform_resize.yaml").read_text())
    doc["system"] = str(CONFIGS / SIX)
    doc["maneuver"] = {  # slow enough for the quadrotors' yaw authority (no propeller clip)
        "duration": 1.0,
        "segments": [{"at": 0.1, "to": {"payload.orientation[2]": 2.0,
                                         "payload.position[0]": 0.01}, "duration": 0.8}],
    }  # fmt: skip
    doc["disturbances"] = {"mass_error": 0.05, "measurement_noise": {"position": 0.001},
                           "external_force": None, "seed": 3}  # fmt: skip
    study = tmp_path / "s.yaml"
    study.write_text(yaml.safe_dump(doc))
    dirs = []
    for jobs in ("1", "2"):
        out = tmp_path / f"j{jobs}"
        argv = ["simulate", str(study), "--out", str(out), "--runs", "2", "--jobs", jobs]
        assert main([*argv, "-q", "--no-report"]) == 0
        dirs.append(out)
    a, b = ((d / "timeseries.parquet").read_bytes() for d in dirs)
    assert a == b
    ts = read_timeseries(dirs[0] / "timeseries.parquet")
    assert ts["payload_orientation"].shape == (2, 51, 3)
    assert ts["payload_orientation_desired"][-1, 2] == pytest.approx(2.0)
    assert np.isfinite(ts["capacity_margin_dynamic"]).all()
    import json

    stats = json.loads((dirs[0] / "statistics.json").read_text())["runs"]
    assert all(0 < r["orientation_error_max_deg"] < 0.5 for r in stats)  # a 2° turn, tracked
