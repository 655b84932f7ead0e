"""The formation in its environment (SPEC §5): positions, extents, gaps, wall margins and the
reasons of excluded designs, against formations computed by hand; hypothesis properties."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from vacts_design.config.schema import validate_system
from vacts_design.model.constraints import Constraint, apply_constraints, violations
from vacts_design.model.pipeline import evaluate_batch

S50, C50 = math.sin(math.radians(50)), math.cos(math.radians(50))


def with_env(system: dict, **env) -> dict:
    s = copy.deepcopy(system)
    s["environment"] = env
    return validate_system(s)


def test_acts_formation_by_hand(acts_table2):
    """ACTS: the cable leaves at the centre of mass [0, 0, -0.02], so each sphere centre is
    its cable end raised by 0.02 m; the Table II formation at 50° with the payload at
    (1, 2, 3)."""
    s = with_env(acts_table2, payload_position=[1, 2, 3], bounds={"y": [1.2, 2.8]})
    res = evaluate_batch(s, size=1)
    g = res.geometry
    p = np.array([1.0, 2.0, 3.0])
    for j, phi in enumerate((0.0, 120.0, -120.0)):
        f = math.radians(phi)
        end = p + [math.cos(f) * S50, math.sin(f) * S50, C50]
        np.testing.assert_allclose(g.cable_end[0, j], end, atol=1e-12)
        np.testing.assert_allclose(g.centre[0, j], end + [0, 0, 0.02], atol=1e-12)
    assert g.radius[0].tolist() == [0.25, 0.25, 0.25]  # arm 0.17 m + propeller 0.08 m
    assert g.width_x[0] == pytest.approx(1.5 * S50 + 0.5, abs=1e-12)
    assert g.width_y[0] == pytest.approx(math.sqrt(3) * S50 + 0.5, abs=1e-12)
    assert g.height[0] == pytest.approx(C50 + 0.02 + 0.25, abs=1e-12)  # payload at the bottom
    assert g.clearance_min[0] == pytest.approx(math.sqrt(3) * S50 - 0.5, abs=1e-12)
    # multirotor 2 (azimuth 120°) reaches y = 2 + sin(120°) sin(50°) + 0.25 > 2.8
    top = 2 + math.sin(math.radians(120)) * S50 + 0.25
    assert g.environment_margin[0] == pytest.approx(2.8 - top, abs=1e-12)
    assert not g.fits[0]
    assert res.status[0] == "excluded"
    assert res.reasons()[0] == "excluded: multirotor 2 outside the y bounds"
    # γ is kept: the ACTS of Table II holds 4.41 N at 50° (SPEC §3)
    assert res.capacity_margin[0] == pytest.approx(4.41, abs=0.01)
    assert g.fit_violation[0] == pytest.approx(top - 2.8, abs=1e-12)


def test_wider_walls_fit(acts_table2):
    s = with_env(acts_table2, bounds={"y": [-1.0, 1.0], "z": [None, 1.2]})
    res = evaluate_batch(s, size=1)
    g = res.geometry
    assert g.fits[0] and res.status[0] == "ok" and res.reasons()[0] == ""
    ceiling = 1.2 - (C50 + 0.02 + 0.25)
    wall = 1.0 - (math.sin(math.radians(120)) * S50 + 0.25)
    assert g.environment_margin[0] == pytest.approx(min(ceiling, wall), abs=1e-12)
    assert g.fit_violation[0] == 0.0


def test_guide_and_drum_exits_by_hand(vacts_table2):
    """VACTS, radial heading, winch frame = body frame: a guide point [0, 0, -0.064] puts the
    centre 0.064 m above the cable end; a drum exit x_I = offset + [x_off, wind·r_d, 0] (the
    cable leaves the drum on its -z side: p = (0, -1)) puts it at e − R_z(φ) x_I."""
    s = copy.deepcopy(vacts_table2)
    for q in s["quadrotors"]:
        q["winches"][0].update(exit="guide")
    res = evaluate_batch(with_env(s), size=1)
    g = res.geometry
    np.testing.assert_allclose(g.centre[0] - g.cable_end[0], [[0, 0, 0.064]] * 3, atol=1e-12)

    s = copy.deepcopy(vacts_table2)
    for q in s["quadrotors"]:
        q["winches"][0].update(exit="drum", offset=[0.01, 0.0, 0.0], exit_offset=0.02)
        q["winches"][0].update(drum_radius=0.015, wind=1)
    res = evaluate_batch(with_env(s), size=1)
    g = res.geometry
    for j, phi in enumerate((0.0, 120.0, -120.0)):
        f = math.radians(phi)
        x_I = np.array([0.01 + 0.02, 0.015, 0.0])
        rz = np.array([[math.cos(f), -math.sin(f), 0], [math.sin(f), math.cos(f), 0], [0, 0, 1]])
        np.testing.assert_allclose(g.centre[0, j], g.cable_end[0, j] - rz @ x_I, atol=1e-12)


def test_collision_clearance_and_length_reasons(vacts_table2):
    s = with_env(vacts_table2, clearance=0.1)
    incl = np.array([50.0, 12.0, 50.0, 50.0, 50.0])
    length = np.array([1.0, 1.0, 0.45, 1.0, 1.0])
    l2 = np.array([1.0, 1.0, 0.45, 1.8, 0.2])
    res = evaluate_batch(
        s,
        {"cables[*].inclination": incl, "cables[0].length": length, "cables[2].length": length,
         "cables[1].length": l2},
    )  # fmt: skip
    g = res.geometry
    assert g.fits[0]
    # at 50° the 2 cm drums leave the Table II VACTS infeasible: its reason follows
    why = [r.split("; ")[0] for r in res.reasons()]
    assert res.reasons()[2].endswith("; infeasible: task wrench outside the available wrench set")
    assert why[1] == "excluded: multirotors 1 and 2 collide"
    assert g.clearance_min[1] < 0
    # 0.45 m cables at 50°: gaps ≈ √3·0.45·sin 50° − 0.5 ≈ 0.1 m less the drum exits' pull
    # towards the centre (~0.03 m): inside the clearance
    assert 0 < g.clearance_min[2] < 0.1
    assert why[2] == "excluded: multirotors 1 and 2 closer than the clearance"
    assert why[3] == "excluded: cable 2 longer than its winch holds"
    assert why[4] == "excluded: cable 2 shorter than its winch allows"
    assert g.fit_violation[3] == pytest.approx(1.8 - 1.5)
    assert res.status[0] != "excluded" and list(res.status[1:]) == ["excluded"] * 4
    # the ACTS has fixed cables: no length range applies
    acts = evaluate_batch(s, {"cables[1].length": l2}, architecture="acts")
    assert not any("winch" in r for r in acts.reasons())


def test_without_environment_nothing_is_excluded(vacts_table2):
    incl = {"cables[*].inclination": np.array([12.0, 50.0])}
    # in free space the geometry is computed only when asked for (not a default metric)
    assert evaluate_batch(vacts_table2, incl).geometry is None
    res = evaluate_batch(vacts_table2, incl, metrics=["capacity_margin", "geometry"])
    assert res.geometry is not None and not res.geometry.fits[0]
    assert "excluded" not in set(res.status)
    cols = res.columns(["geometry"])
    assert {"width_x_m", "width_y_m", "height_m", "clearance_min_m", "environment_margin_m",
            "fits"} <= set(cols)  # fmt: skip
    assert np.isinf(cols["environment_margin_m"]).all()  # free space: no wall


def test_explicit_constraints(vacts_table2):
    incl = np.array([12.0, 30.0, 50.0])
    cons = [Constraint("fits", "eq", True), Constraint("capacity_margin", "ge", 0.5)]
    bare = evaluate_batch(vacts_table2, {"cables[*].inclination": incl})
    with pytest.raises(KeyError, match=r"fits: the geometry was not computed .*'geometry'"):
        apply_constraints(bare, cons)
    res = evaluate_batch(
        vacts_table2, {"cables[*].inclination": incl}, metrics=["capacity_margin", "geometry"]
    )
    out = apply_constraints(res, cons)
    assert out.reasons()[0] == "excluded: multirotors 1 and 2 collide"
    gamma = res.capacity_margin
    want = ["excluded" if gamma[k] < 0.5 else s for k, s in enumerate(res.status)]
    want[0] = "excluded"
    assert list(out.status) == want
    if gamma[2] < 0.5:
        assert out.reasons()[2].startswith("excluded: constraint capacity_margin >= 0.5 not met")
    np.testing.assert_array_equal(out.capacity_margin, res.capacity_margin)  # numbers kept
    G = violations(res, cons)
    assert G.shape == (3, 2)
    np.testing.assert_array_equal(G[:, 0], res.geometry.fit_violation)
    np.testing.assert_allclose(G[:, 1], (0.5 - gamma) / 1.0)
    assert ((G <= 0).all(axis=1) == (out.status != "excluded")).all()


def test_point_reports_geometry(vacts_table2):
    s = with_env(vacts_table2, bounds={"y": [-1, 1]})
    d = evaluate_batch(s, size=1).point(0)
    geo = d["geometry"]
    assert geo["environment"] is True and geo["unit"] == "m"
    assert set(geo) >= {"width_x", "width_y", "height", "clearance_min", "fits"}
    assert isinstance(geo["fits"], bool)
    assert len(geo["multirotor_centres"]) == 3


def test_one_design_alone_equals_its_batch_row(vacts_table2):
    s = with_env(vacts_table2, bounds={"y": [-0.8, 0.8]})
    rng = np.random.default_rng(3)
    ov = {
        "cables[0].inclination": rng.uniform(10, 70, 40),
        "cables[1].azimuth": rng.uniform(60, 180, 40),
        "cables[2].length": rng.uniform(0.3, 1.5, 40),
    }
    batch = evaluate_batch(s, ov).geometry
    for b in (0, 17, 39):
        one = evaluate_batch(s, {k: v[b : b + 1] for k, v in ov.items()}).geometry
        for name in ("width_x", "width_y", "height", "clearance_min", "environment_margin"):
            assert one.metric(name)[0] == batch.metric(name)[b]  # bit for bit


@settings(
    max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    shift=st.tuples(*[st.floats(-5, 5, allow_nan=False)] * 3),
    incl=st.floats(15, 80),
    az=st.floats(-180, 180),
    length=st.floats(0.3, 1.5),
)
def test_translating_payload_and_walls_changes_nothing(vacts_table2, shift, incl, az, length):
    base = {"x": [-1.5, 1.5], "y": [-0.9, 0.9], "z": [None, 1.3]}
    moved = {
        ax: [None if v is None else v + shift[a] for v in base[ax]] for a, ax in enumerate("xyz")
    }
    ov = {"cables[0].inclination": incl, "cables[1].azimuth": az, "cables[2].length": length}
    ov1 = {k: np.array([v]) for k, v in ov.items()}
    r0 = evaluate_batch(with_env(vacts_table2, bounds=base), ov1)
    r1 = evaluate_batch(with_env(vacts_table2, bounds=moved, payload_position=list(shift)), ov1)
    g0, g1 = r0.geometry, r1.geometry
    for name in ("width_x", "width_y", "height", "clearance_min", "environment_margin"):
        assert g1.metric(name)[0] == pytest.approx(g0.metric(name)[0], abs=1e-9)
    assume(abs(g0.environment_margin[0]) > 1e-9 and abs(g0.clearance_min[0] - 0.1) > 1e-9)
    assert g1.fits[0] == g0.fits[0]
    assert r1.reasons()[0] == r0.reasons()[0]
    assert r1.capacity_margin[0] == r0.capacity_margin[0]


def test_walls_an_override_reverses_are_refused_in_every_design(vacts_table2):
    """A config refuses y = [0.8, 0.6]; an override that makes one design's walls so used
    to give that design 'excluded: outside the y bounds'."""
    from vacts_design.base.errors import ConfigError

    s = with_env(vacts_table2, bounds={"x": None, "y": [-1.5, 1.5], "z": None}, clearance=0.1)
    ok = evaluate_batch(s, {"environment.bounds.y[0]": np.array([-1.0, 1.2])})
    assert ok.size == 2
    with pytest.raises(ConfigError) as err:
        evaluate_batch(s, {"environment.bounds.y[0]": np.array([-1.0, 1.5, 2.0])}, source="S")
    assert str(err.value) == (
        "S: environment.bounds.y: expected [lower, upper] with lower < upper in every design, "
        "got [1.5, 1.5]"
    )
    with pytest.raises(ConfigError) as err:
        evaluate_batch(s, {"environment.bounds.z": np.array([[0.5, 0.2]])}, source="S")
    assert str(err.value).endswith("environment.bounds.z: expected [lower, upper] with lower "
                                   "< upper, got [0.5, 0.2]")  # fmt: skip
