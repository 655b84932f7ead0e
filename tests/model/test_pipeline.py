"""The whole pipeline: reference numbers of SPEC §3 and properties of the model."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tests.support import ROOT, shipped_config
from vacts_design.config.loading import load_system
from vacts_design.config.paths import set_path
from vacts_design.model.pipeline import evaluate_batch, evaluate_point

VACTS = shipped_config("vacts_table2.yaml")
ACTS = shipped_config("acts_table2.yaml")
RIGID = shipped_config("rigid_body_6.yaml")


def gamma(system, overrides=None, **kw):
    return evaluate_batch(system, overrides, metrics=["capacity_margin"], **kw).capacity_margin


def test_acts_table2_margin_and_optimal_inclination():
    """SPEC §3: the ACTS γ peaks at θ ≈ 50° with γ ≈ 4.41 N."""
    theta = np.arange(10.0, 81.0, 1.0)
    g = gamma(ACTS, {"cables[*].inclination": theta})
    assert theta[np.argmax(g)] == pytest.approx(50.0, abs=1.0)
    assert g.max() == pytest.approx(4.41, abs=0.01)
    assert g[theta == 50.0][0] == pytest.approx(4.41, abs=0.01)


def test_acts_tension_bound_closed_form_in_pipeline():
    theta = np.array([20.0, 35.0, 50.0, 65.0])
    res = evaluate_batch(ACTS, {"cables[*].inclination": theta})
    th = np.deg2rad(theta)
    w, F = 1.05 * 9.81, 18.0
    expected = -w * np.cos(th) + np.sqrt(F**2 - w**2 * np.sin(th) ** 2)
    np.testing.assert_allclose(res.tension.hi, np.repeat(expected[:, None], 3, 1), atol=1e-9)


def test_vacts_below_acts_and_optimum_moves():
    theta = np.arange(10.0, 81.0, 1.0)
    ga = gamma(VACTS, {"cables[*].inclination": theta}, architecture="acts")
    gv = gamma(VACTS, {"cables[*].inclination": theta}, architecture="vacts")
    assert np.all(gv < ga)
    assert abs(theta[np.argmax(gv)] - theta[np.argmax(ga)]) >= 5


def test_margin_falls_with_drum_radius_and_winch_offset():
    r = np.linspace(0.005, 0.05, 10)
    g = gamma(VACTS, {"quadrotors[*].winches[0].drum_radius": r})
    assert np.all(np.diff(g) < 0)
    offsets = np.array([[0.0, 0, 0], [0.01, 0, 0], [0.02, 0, 0], [0.04, 0, 0]])
    g = gamma(VACTS, {"quadrotors[*].winches[0].offset": offsets})
    assert np.all(np.diff(g) < 0)


def _acts_limit(system):
    """VACTS with massless winches, a guide exit at the COM and unbounded torque."""
    s = system
    for j in range(len(s["quadrotors"])):
        s = set_path(s, f"quadrotors[{j}].winches[0].mass", 0.0)
        s = set_path(s, f"quadrotors[{j}].winches[0].exit", "guide")
        s = set_path(s, f"quadrotors[{j}].winches[0].guide_point", s["quadrotors"][j]["com"])
        s = set_path(s, f"quadrotors[{j}].winches[0].torque_max", None)
    return s


@settings(max_examples=15, deadline=None)
@given(theta=st.floats(5, 80), mass=st.floats(0.2, 2.0), fmax=st.floats(3.0, 6.0))
def test_vacts_zero_offset_limit_is_acts(theta, mass, fmax):
    ov = {
        "cables[*].inclination": [theta],
        "payload.mass": [mass],
        "quadrotors[*].thrust_max": [fmax],
    }
    v = evaluate_batch(_acts_limit(VACTS), ov, architecture="vacts")
    a = evaluate_batch(VACTS, ov, architecture="acts")
    np.testing.assert_allclose(v.tension.hi, a.tension.hi, atol=1e-9)
    np.testing.assert_allclose(v.capacity_margin, a.capacity_margin, atol=1e-9)


@settings(max_examples=15, deadline=None)
@given(
    yaw=st.floats(-180, 180),
    theta=st.floats(10, 70),
    radius=st.floats(0.0, 0.04),
    offset=st.tuples(st.floats(-0.03, 0.03), st.floats(-0.03, 0.03), st.floats(-0.03, 0.03)),
)
def test_yaw_of_the_whole_system_leaves_margin_unchanged(yaw, theta, radius, offset):
    base = {
        "cables[*].inclination": [theta],
        "quadrotors[*].winches[0].drum_radius": [radius],
        "quadrotors[*].winches[0].offset": [list(offset)],
    }
    az = np.array([0.0, 120.0, -120.0])
    g0 = gamma(VACTS, base)
    rotated = {f"cables[{i}].azimuth": [az[i] + yaw] for i in range(3)}
    g1 = gamma(VACTS, {**base, **rotated})
    np.testing.assert_allclose(g0, g1, atol=1e-9)


@settings(max_examples=15, deadline=None)
@given(theta=st.floats(10, 70), extra=st.floats(0.0, 3.0), tau=st.floats(0.05, 1.0))
def test_raising_thrust_or_torque_limits_never_lowers_margin(theta, extra, tau):
    ov = {
        "cables[*].inclination": [theta, theta],
        "quadrotors[*].winches[0].torque_max": [tau, tau],
    }
    g = gamma(VACTS, {**ov, "quadrotors[*].thrust_max": [4.5, 4.5 + extra]})
    assert g[1] >= g[0] - 1e-9
    g = gamma(
        VACTS,
        {
            "cables[*].inclination": [theta, theta],
            "quadrotors[*].winches[0].torque_max": [tau, tau + extra],
        },
    )
    assert g[1] >= g[0] - 1e-9


@settings(max_examples=10, deadline=None)
@given(perm=st.permutations([0, 1, 2]), theta=st.floats(10, 70), radius=st.floats(0.0, 0.04))
def test_reordering_cables_leaves_margin_unchanged(perm, theta, radius):
    s = set_path(VACTS, "quadrotors[0].winches[0].drum_radius", radius)
    cables = [dict(s["cables"][i]) for i in perm]
    permuted = set_path(s, "cables", cables)
    g0 = gamma(s, {"cables[*].inclination": [theta]})
    g1 = gamma(permuted, {"cables[*].inclination": [theta]})
    np.testing.assert_allclose(g0, g1, atol=1e-9)


@settings(max_examples=15, deadline=None)
@given(theta=st.floats(5, 85), length=st.floats(0.3, 3.0))
def test_vacts_manipulability_at_least_acts(theta, length):
    ov = {"cables[*].inclination": [theta], "cables[*].length": [length]}
    m = ["manipulability"]
    a = evaluate_batch(VACTS, ov, architecture="acts", metrics=m).manipulability
    v = evaluate_batch(VACTS, ov, architecture="vacts", metrics=m).manipulability
    assert v[0] >= a[0] * (1 - 1e-12)


def test_cannot_hover_and_heavy_payload_reasons():
    res = evaluate_point(VACTS, {"quadrotors[1].mass": 2.0})
    assert res.status[0] == "infeasible"
    assert "multirotor 2 cannot hover" in res.reasons()[0]
    assert np.isnan(res.capacity_margin[0])
    res = evaluate_point(
        VACTS, {"payload.mass": 30.0, "quadrotors[*].winches[0].drum_radius": 0.005}
    )
    assert res.status[0] == "infeasible" and res.capacity_margin[0] < 0
    assert "outside the available wrench set" in res.reasons()[0]


@pytest.mark.parametrize("fused", [None, False])
def test_binding_facet_only_where_gamma_is_finite(fused):
    """A batch of hovering and non-hovering designs (thrust_max 1 N: cannot hover): the
    binding facet and vertex are given exactly where γ is finite, on both paths."""
    thrust_max = np.array([1.0, 4.5, 1.0, 12.5, 2.0, 6.0])
    res = evaluate_batch(VACTS, {"quadrotors[*].thrust_max": thrust_max}, fused=fused)
    has_gamma = np.isfinite(res.capacity_margin)
    assert has_gamma.any() and not has_gamma.all()
    assert all("cannot hover" in r for r in res.reasons()[~has_gamma])
    facet = res.columns()["binding_facet"]
    np.testing.assert_array_equal(facet >= 0, has_gamma)
    np.testing.assert_array_equal(res.margin.vertex >= 0, has_gamma)
    assert np.all(facet[~has_gamma] == -1)
    points = [res.point(b) for b in range(res.size)]
    np.testing.assert_array_equal([p["binding_facet"] is not None for p in points], has_gamma)
    np.testing.assert_array_equal([p["binding_vertex"] is not None for p in points], has_gamma)
    # the designs with γ keep the facet each has alone
    for b in np.flatnonzero(has_gamma):
        one = evaluate_batch(
            VACTS, {"quadrotors[*].thrust_max": thrust_max[b : b + 1]}, fused=fused
        )
        assert one.point(0)["binding_facet"] == points[b]["binding_facet"]
        assert one.point(0)["binding_vertex"] == points[b]["binding_vertex"]


def test_winch_torque_binds():
    res = evaluate_point(VACTS, {"quadrotors[*].winches[0].torque_max": 0.02})
    assert list(res.limit_names()[0]) == ["winch_torque"] * 3


def test_vertical_cables_give_a_flat_wrench_set():
    res = evaluate_point(ACTS, {"cables[*].inclination": 0.0})
    assert res.capacity_margin[0] <= 0
    assert not res.feasible[0]
    assert "flat" in res.reasons()[0]


def test_external_wrench_box_lowers_margin_by_its_half_width():
    """A box of ±δ along z: the worst vertex is δ closer to the binding facet direction."""
    g0 = gamma(ACTS, {"cables[*].inclination": [50.0]})
    boxed = set_path(ACTS, "task.external_wrench", [[0, 0], [0, 0], [-0.5, 0.5]])
    g1 = gamma(boxed, {"cables[*].inclination": [50.0]})
    assert g1[0] < g0[0]
    assert g1[0] >= g0[0] - 0.5 - 1e-9


def test_rigid_body_payload_six_cables():
    res = evaluate_batch(RIGID, {"cables[*].inclination": np.array([30.0, 40.0, 50.0])})
    assert res.W.shape == (3, 6, 6)
    assert np.all(np.isfinite(res.capacity_margin))
    assert res.status.tolist() == ["ok" if g >= 0 else "infeasible" for g in res.capacity_margin]


def test_batch_equals_points(monkeypatch):
    """A design alone takes the compiled path too, and the fused kernel computes every design
    alone: a sweep's row bit for bit, γ included (on the staged path γ of a batch of one
    differs by rounding: numpy sums in another order when the design axis has length 1)."""
    from vacts_design.kernels import dispatch as compiled

    calls = []
    kernel = compiled.fused_kernel

    def counted(*args, **kwargs):
        calls.append(args[13].shape[-1])
        return kernel(*args, **kwargs)

    monkeypatch.setattr(compiled, "fused_kernel", counted)
    rng = np.random.default_rng(3)
    B = 30
    ov = {
        "cables[*].inclination": rng.uniform(20, 70, B),
        "quadrotors[*].winches[0].drum_radius": rng.uniform(0.005, 0.05, B),
        "quadrotors[*].winches[0].rot_z": rng.uniform(0, 90, B),
    }
    batch = evaluate_batch(VACTS, ov).columns()
    assert 0 < np.sum(batch["feasible"]) < B
    for i in range(B):
        one = evaluate_point(VACTS, {k: v[i] for k, v in ov.items()}).columns()
        for k, col in batch.items():
            a, b = np.asarray(col)[i : i + 1], np.asarray(one[k])
            if a.dtype.kind == "f":
                assert np.array_equal(a, b, equal_nan=True), (i, k, a, b)
            else:
                assert a.astype(str).tolist() == b.astype(str).tolist(), (i, k)
    assert calls == [B] + [1] * B  # one kernel pass for the batch, one per design


def test_optimal_yaw_never_worse_than_radial():
    s = set_path(VACTS, "quadrotors[0].yaw", "optimal")
    for j in (1, 2):
        s = set_path(s, f"quadrotors[{j}].yaw", "optimal")
    radial = evaluate_point(VACTS)
    best = evaluate_point(s)
    assert np.all(best.tension.hi >= radial.tension.hi - 1e-9)
    assert best.capacity_margin[0] >= radial.capacity_margin[0] - 1e-9


def test_propeller_thrusts_at_the_upper_bound_saturate_one_propeller():
    d = evaluate_point(VACTS).point(0)
    for q in d["quadrotors"]:
        f = np.array(q["propeller_thrusts_at_max_tension_N"])
        assert f.sum() == pytest.approx(q["thrust_at_max_tension_N"], abs=1e-9)
        assert f.max() == pytest.approx(4.5, abs=1e-9) and f.min() >= -1e-9


def test_coded_columns_hold_the_same_text_as_plain_columns():
    """columns(coded=True) (what the runner stores) = columns() element by element, and the
    runner's Arrow conversion keeps only the labels in use."""
    import pyarrow as pa

    from vacts_design.base.coded import Coded
    from vacts_design.study.runner import _to_arrow

    system = load_system(ROOT / "configs" / "vacts_table2.yaml")
    incl = np.linspace(5.0, 89.0, 80)
    res = evaluate_batch(system, {"cables[*].inclination": incl}, metrics=["limits"])
    plain = res.columns(["limits"])
    coded = res.columns(["limits"], coded=True)
    assert plain.keys() == coded.keys()
    texts = 0
    for name, col in coded.items():
        if isinstance(col, Coded):
            texts += 1
            assert list(np.asarray(col)) == list(plain[name]), name
            arr = _to_arrow(col, pa.dictionary(pa.int32(), pa.string()))
            assert arr.to_pylist() == list(plain[name])
            assert sorted(arr.dictionary.to_pylist()) == sorted(set(plain[name]))
    assert texts == 3 + 2 * len(system["cables"])
    assert len(set(plain["status"])) >= 2 and len(set(plain["reason"])) >= 2


def test_identical_multirotors_share_their_statics_and_results_match_a_perturbed_twin():
    """build_system shares the arrays of twin multirotors (a quadrotors[*] sweep), never
    of multirotors that differ (one swept alone, another config entry); the results are
    those of the same system with the twin broken by a negligible difference."""
    from vacts_design.model.system import build_system

    system = load_system(ROOT / "configs" / "vacts_table2.yaml")
    r = np.linspace(0.005, 0.05, 40)
    both = {"quadrotors[*].winches[0].drum_radius": r, "cables[*].inclination": np.full(40, 45)}
    sysb = build_system(system, both)
    ms = sysb.multirotors
    assert ms[1] is ms[0] and ms[2] is ms[0]
    one = build_system(system, {"quadrotors[0].winches[0].drum_radius": r})
    assert one.multirotors[1] is not one.multirotors[0]
    assert one.multirotors[2] is one.multirotors[1]  # still twins of each other
    other = set_path(system, "quadrotors[2].com", [0.0, 0.001, -0.02])
    assert build_system(other, both).multirotors[2] is not build_system(other, both).multirotors[0]
    # the shared path = the same system with multirotor 2's sweep as a separate (equal) array
    split = {
        "quadrotors[0].winches[0].drum_radius": r,
        "quadrotors[1].winches[0].drum_radius": r,
        "quadrotors[2].winches[0].drum_radius": r.copy(),
        "cables[*].inclination": np.full(40, 45),
    }
    assert build_system(system, split).multirotors[2] is not ms[0]
    a = evaluate_batch(system, both)
    b = evaluate_batch(system, split)
    np.testing.assert_array_equal(a.tension.hi, b.tension.hi)
    np.testing.assert_array_equal(a.capacity_margin, b.capacity_margin)


@pytest.mark.parametrize("heading", ["radial", "fixed"])
def test_yaw_of_the_whole_system_on_the_compiled_path(heading):
    """The batched path (compiled kernel, heading frame, twin sharing) is invariant under a
    common yaw of every cable and heading, for radial and for fixed headings."""
    rng = np.random.default_rng(7 if heading == "radial" else 8)
    B = 96  # above KERNEL_MIN_BATCH: the compiled path
    yaw = rng.uniform(-180.0, 180.0, B)
    base = {
        "cables[*].inclination": rng.uniform(10.0, 70.0, B),
        "quadrotors[*].winches[0].drum_radius": rng.uniform(0.0, 0.04, B),
        "quadrotors[*].winches[0].offset": rng.uniform(-0.03, 0.03, (B, 3)),
    }
    az = np.array([0.0, 120.0, -120.0])
    if heading == "fixed":
        psi = rng.uniform(-180.0, 180.0, (B, 3))  # each multirotor its own heading
        base.update({f"quadrotors[{j}].yaw": psi[:, j] for j in range(3)})
    rotated = dict(base, **{f"cables[{i}].azimuth": az[i] + yaw for i in range(3)})
    if heading == "fixed":
        rotated.update({f"quadrotors[{j}].yaw": psi[:, j] + yaw for j in range(3)})
    system = VACTS
    if heading == "fixed":
        for j in range(3):
            system = set_path(system, f"quadrotors[{j}].yaw", 0.0)
    a = evaluate_batch(system, base, metrics=["capacity_margin"])
    b = evaluate_batch(system, rotated, metrics=["capacity_margin"])
    assert set(a.system.yaw_mode) == {heading}
    np.testing.assert_allclose(a.tension.hi, b.tension.hi, atol=1e-9, rtol=0)
    np.testing.assert_allclose(a.capacity_margin, b.capacity_margin, atol=1e-9, rtol=0)
    np.testing.assert_array_equal(a.tension.limit_hi, b.tension.limit_hi)
    assert (a.status == "ok").any() and (a.status != "ok").any()


def test_untouched_environment_arrays_are_kept_read_only_and_overrides_still_apply():
    """build_system keeps the environment arrays no override touches (per config and size),
    read-only; an override of one of their leaves builds them afresh, and the kept ones
    equal a fresh build of an untouched batch."""
    from vacts_design.model import system as sysmod
    from vacts_design.model.system import build_system

    incl = {"cables[*].inclination": np.linspace(25.0, 60.0, 7)}
    a = build_system(VACTS, incl)
    b = build_system(VACTS, {"cables[*].inclination": np.linspace(30.0, 50.0, 7)})
    assert a.bounds is b.bounds and a.radius is b.radius and a.length_range is b.length_range
    for x in (a.bounds, a.radius, a.length_range, a.payload_position, a.clearance):
        assert not x.flags.writeable
    # the untouched per-cable columns too; a touched one is built afresh
    assert a.azimuth is b.azimuth and a.length is b.length and not a.azimuth.flags.writeable
    assert a.inclination is not b.inclination
    az = build_system(VACTS, {**incl, "cables[1].azimuth": np.full(7, 100.0)})
    assert az.azimuth is not a.azimuth and np.array_equal(
        az.azimuth[:, [0, 2]], a.azimuth[:, [0, 2]]
    )
    assert np.array_equal(az.azimuth[:, 1], np.full(7, np.deg2rad(100.0)))
    sysmod._TEMPLATES.clear()
    fresh = build_system(VACTS, incl)
    assert fresh.bounds is not a.bounds
    for f in ("payload_position", "bounds", "clearance", "radius", "length_range"):
        assert np.array_equal(getattr(a, f), getattr(fresh, f)), f
    arm = build_system(VACTS, {**incl, "quadrotors[1].arm_length": np.full(7, 0.4)})
    assert arm.radius is not a.radius
    assert np.array_equal(arm.radius[:, 1], np.full(7, 0.4 + sysmod.PROPELLER_RADIUS))
    assert np.array_equal(arm.radius[:, [0, 2]], a.radius[:, [0, 2]])
    walls = build_system(VACTS, {**incl, "environment.clearance": np.full(7, 0.3)})
    assert walls.has_environment and np.array_equal(walls.clearance, np.full(7, 0.3))
    assert build_system(VACTS, incl).clearance is not walls.clearance


def test_a_config_changed_in_place_is_validated_again_and_types_are_part_of_its_key():
    """The validated-config cache is keyed by the config's pickle: a nested value changed
    in place between two calls is seen, and 1, 1.0 and True are different keys."""
    import copy
    import pickle

    from vacts_design.base.errors import ConfigError
    from vacts_design.model import system as sysmod
    from vacts_design.model.system import build_system

    cfg = copy.deepcopy(VACTS)
    before = build_system(cfg).payload_mass[0]
    cfg["payload"]["mass"] = float(cfg["payload"]["mass"]) * 2  # in place, same dict object
    assert build_system(cfg).payload_mass[0] == pytest.approx(2 * before)
    keys = {pickle.dumps(v, protocol=pickle.HIGHEST_PROTOCOL) for v in (1, 1.0, True)}
    assert len(keys) == 3
    bad = copy.deepcopy(cfg)
    bad["cables"][0]["quadrotor"] = True  # equal to 1, but not an index
    with pytest.raises(ConfigError, match=r"cables\[0\]\.quadrotor"):
        build_system(bad)
    assert sysmod._normalized(cfg, "<system>")[1] == sysmod._normalized(copy.deepcopy(cfg), "x")[1]
