"""Numerical edge cases (issue 5, item 2): each has a defined answer, a status and a reason.

Every case goes through the public pipeline (``evaluate_point``: the numpy tension path)
and, where it matters, through a batch of 40 copies (``evaluate_batch``: the compiled
kernel), which must give the same γ, status and reason.  Closed forms use the Table II
numbers: multirotor weight w = 1.05·9.81 N, thrust window [0, 18] N, θ = 50°.

Conventions checked everywhere (``_invariants``): γ is NaN only with a non-``ok`` status
and a reason; ``ok`` ⇔ feasible ⇔ finite γ ≥ 0 and no ``infeasible:``/``error:`` reason;
``infeasible`` (computed) reasons start with ``infeasible:``, ``error`` (could not be
computed) ones with ``error:``.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from tests.support import shipped_config
from vacts_design.base.errors import ConfigError
from vacts_design.config.paths import set_path
from vacts_design.model.pipeline import REASONS, evaluate_batch, evaluate_point
from vacts_design.model.system import build_system
from vacts_design.model.tension import KERNEL_MIN_BATCH, LIMITS, STATUSES
from vacts_design.validation.crossval import reference_margin

VACTS = shipped_config("vacts_table2.yaml")
ACTS = shipped_config("acts_table2.yaml")
RIGID = shipped_config("rigid_body_6.yaml")

G = 9.81
W_Q = 1.05 * G  # ACTS multirotor weight, N
F_MAX = 18.0  # 4 propellers x 4.5 N
TH50 = np.deg2rad(50.0)

FLAT = "infeasible: the available wrench set is flat (rank-deficient W, no interior)"
OUTSIDE = "infeasible: task wrench outside the available wrench set"
NONFINITE = "error: non-finite input or result"
MARGIN_ERROR = "error: capacity margin could not be computed"


def hover(k):
    return f"infeasible: multirotor {k} cannot hover (its weight exceeds its thrust window)"


def no_moment(k):
    return f"infeasible: multirotor {k} cannot produce the moment"


def split_note(cables):
    return f"warning: tension set of cable {cables} is not one interval; γ uses its first piece"


def acts_hi(theta, F=F_MAX, w=W_Q):
    """SPEC §3: t_max = -w cos θ + sqrt(F² - w² sin² θ) (cable through the COM)."""
    return -w * np.cos(theta) + np.sqrt(F**2 - (w * np.sin(theta)) ** 2)


def _invariants(res) -> None:
    gamma, status, reasons = res.capacity_margin, res.status, res.reasons()
    assert set(status) <= {"ok", "infeasible", "error"}
    nan = np.isnan(gamma)
    assert not np.any(nan & (status == "ok"))
    for g, st, why, feas in zip(gamma, status, reasons, res.feasible, strict=True):
        head = why.split(";")[0]
        if st == "ok":
            assert feas and np.isfinite(g) and g >= 0
            assert not head.startswith(("infeasible:", "error:")), why
        else:
            assert not feas
            assert head.startswith(st + ":"), (st, why)
        if np.isnan(g):
            assert st != "ok" and why, (st, why)
    # a results table: no NaN in a row whose status says 'ok'
    cols = res.columns()
    for name, col in cols.items():
        col = np.asarray(col)
        if col.dtype.kind == "f":
            assert not np.any(np.isnan(col) & (status == "ok")), name


def point(system, overrides=None, **kw):
    res = evaluate_point(system, overrides, **kw)
    _invariants(res)
    return res


def _repeat(overrides, n):
    out = {}
    for k, v in overrides.items():
        arr = np.asarray([v], dtype=object if isinstance(v, str) else float)
        out[k] = np.repeat(arr, n, axis=0)
    return out


def point_and_batch(system, overrides=None, n=40):
    """evaluate_point (numpy engine) and a batch of n copies (kernel): they must agree."""
    assert n >= KERNEL_MIN_BATCH
    overrides = overrides or {}
    one = point(system, overrides)
    many = evaluate_batch(system, _repeat(overrides, n), size=n)
    _invariants(many)
    np.testing.assert_allclose(many.capacity_margin, one.capacity_margin[0], atol=1e-9, rtol=0)
    assert set(many.status) == {one.status[0]}
    assert set(many.reasons()) == {one.reasons()[0]}
    for name in ("lo", "hi"):
        a = getattr(one.tension, name)[0]
        b = getattr(many.tension, name)
        np.testing.assert_allclose(b, np.broadcast_to(a, b.shape), atol=1e-9, rtol=0)
    for name in ("status", "limit_lo", "limit_hi", "pieces"):
        a = getattr(one.tension, name)
        np.testing.assert_array_equal(getattr(many.tension, name), np.broadcast_to(a, (n, 3)))
    return one


def limits(res, which="hi"):
    return list(res.limit_names(which)[0])


def statuses(res):
    return [STATUSES[c] for c in res.tension.status[0]]


def reference(res, b=0):
    ms = float(res.system.moment_scale[b])
    return reference_margin(res.W[b], res.tension.lo[b], res.tension.hi[b], res.required[b], ms)


def test_reason_templates_are_the_documented_ones():
    assert REASONS[6] == FLAT and REASONS[5] == OUTSIDE
    assert REASONS[1] == NONFINITE and REASONS[7] == MARGIN_ERROR
    assert REASONS[2].format(k=2) == hover(2) and REASONS[3].format(k=1) == no_moment(1)


# --------------------------------------------------------------------------------------
# vertical and horizontal cables: W has rank 1 / 2, W_a has no interior
# --------------------------------------------------------------------------------------
@pytest.mark.parametrize("system", [ACTS, VACTS], ids=["acts", "vacts"])
def test_vertical_cables_give_a_flat_set_that_holds_the_weight(system):
    """θ = 0: W_a is a segment of the z axis containing m_p g, so γ = 0 exactly."""
    res = point_and_batch(system, {"cables[*].inclination": 0.0})
    assert res.capacity_margin[0] == 0.0
    assert res.status[0] == "infeasible" and not res.feasible[0]
    assert res.reasons()[0] == FLAT
    assert res.margin.flat[0]
    assert limits(res) == ["propeller_saturation"] * 3
    if system is ACTS:
        np.testing.assert_allclose(res.tension.hi[0], F_MAX - W_Q, atol=1e-9)


def test_vertical_cables_too_heavy_a_payload_is_minus_the_missing_lift():
    res = point(ACTS, {"cables[*].inclination": 0.0, "payload.mass": 3.0})
    assert res.capacity_margin[0] == pytest.approx(-(3.0 * G - 3 * (F_MAX - W_Q)), abs=1e-9)
    assert res.reasons()[0] == FLAT and res.status[0] == "infeasible"


def test_nearly_vertical_cables_are_continuous_with_the_flat_case():
    theta = np.array([1e-6, 1e-3, 0.1, 1.0])
    res = evaluate_batch(ACTS, {"cables[*].inclination": theta})
    _invariants(res)
    g = res.capacity_margin
    assert np.all(g > 0) and np.all(np.diff(g) > 0)
    assert np.all(g <= 0.09 * theta)  # γ ≈ 0.0856 N per degree near θ = 0
    assert list(res.status) == ["ok"] * 4


@pytest.mark.parametrize("system", [ACTS, VACTS], ids=["acts", "vacts"])
def test_horizontal_cables_cannot_lift_anything(system):
    """θ = 90°: W_a lies in the plane z = 0 and contains 0, so γ = -m_p g."""
    res = point_and_batch(system, {"cables[*].inclination": 90.0})
    assert res.capacity_margin[0] == pytest.approx(-G, abs=1e-12)
    assert res.reasons()[0] == FLAT and res.status[0] == "infeasible"
    if system is ACTS:
        np.testing.assert_allclose(res.tension.hi[0], acts_hi(np.pi / 2), atol=1e-9)


def test_nearly_horizontal_and_downward_cables():
    up = point(ACTS, {"cables[*].inclination": 89.999})
    assert up.reasons()[0] == OUTSIDE and -G < up.capacity_margin[0] < -G + 1e-3
    # pointing (slightly) down: the nearest point of W_a is the origin (all cables slack)
    down = point(ACTS, {"cables[*].inclination": 90.001})
    assert down.capacity_margin[0] == pytest.approx(-G, abs=1e-12)
    assert down.reasons()[0] == OUTSIDE


# --------------------------------------------------------------------------------------
# parallel / coincident cables, rank-deficient W
# --------------------------------------------------------------------------------------
def test_two_coincident_cables_give_a_flat_set_and_minus_the_distance():
    res = point_and_batch(ACTS, {"cables[1].azimuth": 0.0})  # cables 1 and 2 coincide
    g_ref, kind = reference(res)
    assert kind == "flat"
    assert res.capacity_margin[0] == pytest.approx(g_ref, abs=1e-9)
    assert res.capacity_margin[0] < 0
    assert res.reasons()[0] == FLAT and res.margin.flat[0]


def test_nearly_coincident_cables_are_continuous_with_the_flat_case():
    flat = point(ACTS, {"cables[1].azimuth": 0.0}).capacity_margin[0]
    for delta in (1e-12, 1e-9, 1e-6, 1e-3):
        res = point(ACTS, {"cables[1].azimuth": delta})
        assert abs(res.capacity_margin[0] - flat) <= 0.1 * delta + 1e-9, delta  # N/deg
        assert res.status[0] == "infeasible"
        assert res.reasons()[0] in (FLAT, OUTSIDE)


def test_three_coincident_cables_closed_form():
    """All along u(0°, 50°): W_a is the segment [0, 3 t_max] u, γ = -m_p g sin θ."""
    res = point(ACTS, {"cables[*].azimuth": 0.0})
    assert res.capacity_margin[0] == pytest.approx(-G * np.sin(TH50), abs=1e-9)
    assert res.reasons()[0] == FLAT


def test_rigid_body_two_coincident_cables_rank_5():
    """Cables 1 and 6 share attachment 0: the same direction makes equal columns of W."""
    res = point(RIGID, {"cables[5].azimuth": 40.0})
    assert np.linalg.matrix_rank(res.W[0]) == 5
    g_ref, kind = reference(res)
    assert kind == "flat" and res.margin.flat[0]
    assert res.capacity_margin[0] == pytest.approx(g_ref, abs=1e-9)
    assert res.capacity_margin[0] <= 0 and res.reasons()[0] == FLAT


@pytest.mark.parametrize("com", [[0.0, 0.0, -0.05], [0.1, 0.0, -0.05]])
def test_rigid_body_vertical_cables_rank_3(com):
    """Vertical cables give only f_z, m_x, m_y: flat, and the weight (and its moment about
    the payload origin) lies in the set, so γ = 0."""
    res = point(RIGID, {"cables[*].inclination": 0.0, "payload.com": com})
    assert np.linalg.matrix_rank(res.W[0]) == 3
    assert res.capacity_margin[0] == 0.0 and reference(res) == (0.0, "flat")
    assert res.reasons()[0] == FLAT and res.status[0] == "infeasible"


# --------------------------------------------------------------------------------------
# payload mass: zero, too heavy
# --------------------------------------------------------------------------------------
@pytest.mark.parametrize("system", [ACTS, VACTS], ids=["acts", "vacts"])
def test_zero_payload_is_a_corner_of_the_wrench_set(system):
    """m_p = 0: the required wrench is 0 = W·lo, a vertex of W_a, so γ = 0 to rounding
    (a facet slack a - |n·(x_c - p)|, ≥ 0: status ok)."""
    res = point(set_path(system, "payload.mass", 0.0))
    assert 0.0 <= res.capacity_margin[0] <= 1e-15
    assert res.status[0] == "ok" and res.feasible[0] and res.reasons()[0] == ""


def test_zero_payload_with_a_minimum_tension_is_outside():
    """tension_min = 0.5 N: the nearest point of W_a to 0 is W·(0.5, 0.5, 0.5)."""
    res = point(set_path(set_path(ACTS, "payload.mass", 0.0), "tension_min", 0.5))
    assert res.capacity_margin[0] == pytest.approx(-1.5 * np.cos(TH50), abs=1e-9)
    assert res.reasons()[0] == OUTSIDE
    np.testing.assert_array_equal(limits(res, "lo"), ["tension_min"] * 3)


@pytest.mark.parametrize(
    "path", ["payload.mass", "quadrotors[0].winches[0].mass"], ids=["payload", "winch"]
)
def test_zero_mass_override_equals_the_config_value(path):
    """The schema allows a zero payload or winch mass; a sweep override must too."""
    via_config = point(set_path(VACTS, path, 0.0))
    via_override = point_and_batch(VACTS, {path: 0.0})
    assert via_override.capacity_margin[0] == pytest.approx(
        via_config.capacity_margin[0], abs=1e-12
    )
    assert via_override.status[0] == via_config.status[0]
    with pytest.raises(ConfigError, match=r"expected numbers >= 0, got -0\.1"):
        evaluate_point(VACTS, {path: -0.1})


def test_payload_heavier_than_the_system_can_lift():
    """100 kg on the ACTS: the nearest point of W_a is all cables at t_max (KKT), so
    γ = -(m_p g - 3 t_max cos θ); the tension intervals are unchanged."""
    res = point_and_batch(ACTS, {"payload.mass": 100.0})
    t_max = acts_hi(TH50)
    np.testing.assert_allclose(res.tension.hi[0], t_max, atol=1e-9)
    assert res.capacity_margin[0] == pytest.approx(-(100 * G - 3 * t_max * np.cos(TH50)), abs=1e-9)
    assert res.status[0] == "infeasible" and res.reasons()[0] == OUTSIDE
    heavy = point(VACTS, {"payload.mass": 30.0})
    assert heavy.capacity_margin[0] == pytest.approx(reference(heavy)[0], abs=1e-9)
    assert heavy.reasons()[0] == OUTSIDE


# --------------------------------------------------------------------------------------
# multirotor limits: hover, winch torque, minimum thrust, moment
# --------------------------------------------------------------------------------------
@pytest.mark.parametrize("j", [0, 1, 2])
def test_multirotor_that_cannot_hover(j):
    """(2 + 0.15) kg · g = 21.1 N > 18 N: γ is undefined and the design infeasible."""
    res = point_and_batch(VACTS, {f"quadrotors[{j}].mass": 2.0})
    assert np.isnan(res.capacity_margin[0])
    assert res.status[0] == "infeasible"  # computed, not an error
    assert res.reasons()[0] == hover(j + 1)
    st = statuses(res)
    assert st[j] == "cannot_hover" and st.count("ok") == 2
    assert res.tension.hover_window[0, j, 1] == pytest.approx(F_MAX)
    assert res.tension.hover_window[0, j, 1] < 2.15 * G


def test_winch_torque_as_the_only_binding_limit():
    """Guide exit: τ = r_d t, so τ_max = 0.02 N·m on r_d = 0.02 m binds at exactly 1 N."""
    guide = set_path(VACTS, "quadrotors[*].winches[0].exit", "guide")
    weak = {"quadrotors[*].winches[0].torque_max": 0.02}
    res = point_and_batch(guide, weak)
    np.testing.assert_allclose(res.tension.hi[0], 1.0, atol=1e-9)
    assert limits(res) == ["winch_torque"] * 3
    # all three cables at 1 N is the nearest point: γ = -(m_p g - 3 cos θ)
    assert res.capacity_margin[0] == pytest.approx(-(G - 3 * np.cos(TH50)), abs=1e-9)
    assert res.reasons()[0] == OUTSIDE
    # only the winch binds: more thrust changes nothing, an unbounded winch does
    strong = point(guide, {**weak, "quadrotors[*].thrust_max": 10.0})
    np.testing.assert_allclose(strong.tension.hi[0], 1.0, atol=1e-9)
    free = point(guide, {"quadrotors[*].winches[0].torque_max": float("inf")})
    assert np.all(free.tension.hi[0] > 3.0)
    assert "winch_torque" not in limits(free)


@pytest.mark.parametrize("system", [ACTS, VACTS], ids=["acts", "vacts"])
def test_thrust_min_makes_the_tension_set_start_above_zero(system):
    """4 · 3 N > the multirotor's weight: with a slack cable it cannot throttle down enough,
    so the set starts where ‖t u + w e_z‖ = 12 N (ACTS).  (VACTS: on the 20 mm drum of
    Table II the set is empty at 3 N, so a 5 mm drum.)"""
    ov = {"quadrotors[*].thrust_min": 3.0}
    if system is VACTS:
        ov["quadrotors[*].winches[0].drum_radius"] = 0.005
    res = point_and_batch(system, ov)
    assert np.all(res.tension.lo[0] > 0)
    assert limits(res, "lo") == ["minimum_thrust"] * 3
    assert statuses(res) == ["ok"] * 3
    if system is ACTS:
        lo = -W_Q * np.cos(TH50) + np.sqrt(12.0**2 - (W_Q * np.sin(TH50)) ** 2)
        np.testing.assert_allclose(res.tension.lo[0], lo, atol=1e-9)
        np.testing.assert_allclose(res.tension.hi[0], acts_hi(TH50), atol=1e-9)
    # γ on a box that does not start at zero: same as qhull on the shifted box
    g_ref, _ = reference(res)
    assert res.capacity_margin[0] == pytest.approx(g_ref, abs=1e-9)


def test_narrow_tension_set_above_zero_is_found():
    """thrust_min = 4.45 N: the ACTS window is [17.8, 18] N, the set a 0.22 N interval."""
    res = point(ACTS, {"quadrotors[*].thrust_min": 4.45})
    lo = -W_Q * np.cos(TH50) + np.sqrt((4 * 4.45) ** 2 - (W_Q * np.sin(TH50)) ** 2)
    np.testing.assert_allclose(res.tension.lo[0], lo, atol=1e-9)
    np.testing.assert_allclose(res.tension.hi[0], acts_hi(TH50), atol=1e-9)


def _split_first_piece(theta, f_floor):
    """First t where ‖t u + w e_z‖ falls to f_floor (u pointing below the horizontal)."""
    c = np.cos(theta)
    return -W_Q * c - np.sqrt((W_Q * c) ** 2 - (W_Q**2 - f_floor**2))


def test_tension_set_that_is_not_one_interval():
    """Cable 3 points 30° below the horizontal: ‖f‖ first falls below 4 · 2.4 N, then rises
    again, so its set is [0, 1.603] ∪ [8.697, ...]; γ uses the first piece, and says so."""
    ov = {"quadrotors[*].thrust_min": 2.4, "cables[2].inclination": 120.0}
    res = point_and_batch(ACTS, ov)
    assert statuses(res) == ["ok", "ok", "split"]
    assert res.tension.pieces[0].tolist() == [1, 1, 2]
    first = _split_first_piece(np.deg2rad(120.0), 9.6)
    assert res.tension.hi[0, 2] == pytest.approx(first, abs=1e-9)
    assert limits(res)[2] == "minimum_thrust"
    assert res.reasons()[0] == f"{OUTSIDE}; {split_note(3)}"
    assert res.capacity_margin[0] == pytest.approx(reference(res)[0], abs=1e-9)
    # a light payload: feasible on the first piece, status ok, the warning stays
    light = point_and_batch(ACTS, {**ov, "payload.mass": 0.1})
    assert light.status[0] == "ok" and light.capacity_margin[0] > 0
    assert light.reasons()[0] == split_note(3)


@pytest.mark.parametrize("j", [0, 2])
def test_propeller_bounds_that_make_the_moment_impossible(j):
    """A 0.15 kg winch 0.3 m off the centroid of a 5 cm-arm quadrotor: m_j g x_G needs
    0.44 N·m, the propellers give at most 0.05 · 4.5 = 0.225 N·m."""
    ov = {
        f"quadrotors[{j}].winches[0].offset": [0.3, 0.0, 0.0],
        f"quadrotors[{j}].arm_length": 0.05,
    }
    res = point_and_batch(VACTS, ov)
    assert np.isnan(res.capacity_margin[0])
    assert res.status[0] == "infeasible"
    assert res.reasons()[0] == no_moment(j + 1)
    window = res.tension.hover_window[0, j]
    assert window[0] > window[1]  # empty thrust window at hover


def test_moment_impossible_at_every_tension_above_tension_min():
    """A guide point 0.3 m off the centroid: from t ≈ 4 N on, t·x_I × u needs more moment
    than the propellers have; with tension_min = 6 N no tension is left for that reason."""
    system = set_path(VACTS, "quadrotors[0].winches[0].exit", "guide")
    ov = {
        "quadrotors[0].winches[0].guide_point": [0.3, 0.0, 0.0],
        "tension_min": 6.0,
        "quadrotors[1].thrust_max": 8.0,
        "quadrotors[2].thrust_max": 8.0,
    }
    res = point(system, ov)
    assert statuses(res) == ["empty", "ok", "ok"]
    sysb = build_system(system, ov)
    ms, u = sysb.multirotors[0], _u_world(sysb)[:, 0]
    ts = np.linspace(6.0, float(ms.upper_search_bound()[0]), 200)[None]
    s = ms.slacks(ts, u, np.arctan2(u[:, 1], u[:, 0])[:, None])
    assert np.all(s["window_empty"])  # the premise: the moment is impossible throughout
    assert res.reasons()[0] == no_moment(1)


def _u_world(sysb):
    from vacts_design.model.geometry import cable_direction

    return cable_direction(sysb.azimuth, sysb.inclination)


def test_thrust_min_above_thrust_max_in_an_override_is_refused():
    with pytest.raises(ConfigError, match=r"quadrotors\[0\]\.thrust_min: expected a number <="):
        evaluate_point(ACTS, {"quadrotors[0].thrust_min": 5.0})


# --------------------------------------------------------------------------------------
# non-finite input: ConfigError at the door, 'error' (not 'infeasible') past it
# --------------------------------------------------------------------------------------
OFFSET1 = "quadrotors[1].winches[0].offset"
TORQUE2 = "quadrotors[2].winches[0].torque_max"


@pytest.mark.parametrize(
    "path, value, where, got",
    [
        ("payload.mass", np.nan, "payload.mass", "nan"),
        ("cables[*].inclination", np.nan, "cables[0].inclination", "nan"),
        ("cables[2].azimuth", np.inf, "cables[2].azimuth", "inf"),
        (OFFSET1, [np.nan, 0.0, 0.0], OFFSET1, "nan"),
        ("quadrotors[0].thrust_max", np.inf, "quadrotors[0].thrust_max", "inf"),
        (TORQUE2, -np.inf, TORQUE2, "-inf"),
    ],
)
def test_non_finite_override_is_a_config_error_naming_the_path(path, value, where, got):
    with pytest.raises(ConfigError) as err:
        evaluate_point(VACTS, {path: value}, source="configs/vacts_table2.yaml")
    msg = str(err.value)
    assert msg == f"configs/vacts_table2.yaml: {where}: expected finite numbers, got {got}"
    assert err.value.path == where and "\n" not in msg


def test_one_nan_in_a_batch_is_refused_with_its_path():
    with pytest.raises(ConfigError, match=r"^s\.yaml: cables\[0\]\.inclination: expected finite"):
        evaluate_batch(VACTS, {"cables[*].inclination": [50.0, np.nan, 40.0]}, source="s.yaml")


def test_infinite_torque_max_means_no_winch_limit():
    weak = {"quadrotors[*].winches[0].torque_max": 0.05}
    free = point(VACTS, {"quadrotors[*].winches[0].torque_max": np.inf})
    assert "winch_torque" in limits(point(VACTS, weak))
    assert "winch_torque" not in limits(free)
    np.testing.assert_allclose(free.tension.hi, point(VACTS).tension.hi, atol=1e-12)


def _nan_batch(n, **fields):
    """A SystemBatch of n Table II designs with NaN put in design 1 (bypassing validation)."""
    sysb = build_system(VACTS, {"cables[0].azimuth": np.zeros(n)})
    changes = {}
    for name, fn in fields.items():
        changes[name] = fn(sysb)
    return dataclasses.replace(sysb, **changes)


def _with_nan(arr, index):
    out = np.array(arr, dtype=float, copy=True)
    out[index] = np.nan
    return out


@pytest.mark.parametrize("n", [2, 40], ids=["numpy", "kernel"])
@pytest.mark.parametrize(
    "fields, reason",
    [
        ({"azimuth": lambda s: _with_nan(s.azimuth, (1, 0))}, NONFINITE),
        ({"inclination": lambda s: _with_nan(s.inclination, (1, 2))}, NONFINITE),
        ({"payload_mass": lambda s: _with_nan(s.payload_mass, 1)}, MARGIN_ERROR),
        ({"gravity": lambda s: _with_nan(s.gravity, 1)}, MARGIN_ERROR),
    ],
    ids=["azimuth", "inclination", "payload_mass", "gravity"],
)
def test_nan_past_validation_is_an_error_not_an_infeasibility(n, fields, reason):
    res = evaluate_batch(_nan_batch(n, **fields))
    _invariants(res)
    assert np.isnan(res.capacity_margin[1])
    assert res.status[1] == "error" and res.reasons()[1] == reason
    good = np.arange(n) != 1
    clean = point(VACTS, {"cables[0].azimuth": 0.0})
    np.testing.assert_allclose(res.capacity_margin[good], clean.capacity_margin[0], atol=1e-9)
    assert set(res.status[good]) == {clean.status[0]}


def _multirotor_nan(field):
    def change(sysb):
        ms = sysb.multirotors[0]
        if field == "thrust_max":
            th = dataclasses.replace(ms.thrust, thrust_max=_with_nan(ms.thrust.thrust_max, 1))
            ms = dataclasses.replace(ms, thrust=th)
        else:
            ms = dataclasses.replace(ms, **{field: _with_nan(getattr(ms, field), 1)})
        return (ms, *sysb.multirotors[1:])

    return change


@pytest.mark.parametrize("n", [2, 40], ids=["numpy", "kernel"])
@pytest.mark.parametrize("field", ["mass", "thrust_max"])
def test_nan_in_multirotor_statics_is_an_error(n, field):
    res = evaluate_batch(_nan_batch(n, multirotors=_multirotor_nan(field)))
    assert res.status[1] == "error" and res.reasons()[1] == NONFINITE


# --------------------------------------------------------------------------------------
# the invariant on a hostile batch, and engine agreement on it
# --------------------------------------------------------------------------------------
def _hostile(n, seed):
    """Table II designs with each parameter, with probability 1/4, replaced by an extreme."""
    rng = np.random.default_rng(seed)

    def mix(mild, wild):
        shape = np.shape(mild)
        pick = rng.random(shape[:1]) < 0.25
        return np.where(pick.reshape((-1,) + (1,) * (len(shape) - 1)), wild, mild)

    def logu(a, b, size=n):
        return np.exp(rng.uniform(np.log(a), np.log(b), size))

    ov = {
        "payload.mass": mix(rng.uniform(0.1, 1.0, n), logu(1e-3, 50.0)),
        "tension_min": mix(np.zeros(n), rng.uniform(0.0, 5.0, n)),
    }
    for i, base in enumerate((0.0, 120.0, -120.0)):
        theta = np.where(rng.random(n) < 0.3, rng.choice([0.0, 90.0, 180.0], n), logu(1.0, 180.0))
        ov[f"cables[{i}].inclination"] = mix(rng.uniform(20.0, 70.0, n), theta)
        ov[f"cables[{i}].azimuth"] = mix(np.full(n, base), rng.uniform(-180.0, 180.0, n))
    for j in range(3):
        q, w = f"quadrotors[{j}]", f"quadrotors[{j}].winches[0]"
        fmax = mix(np.full(n, 4.5), rng.uniform(1.0, 10.0, n))
        ov[f"{q}.thrust_max"] = fmax
        ov[f"{q}.thrust_min"] = mix(np.zeros(n), fmax * rng.uniform(0.0, 1.0, n))
        ov[f"{q}.mass"] = mix(np.full(n, 1.05), rng.uniform(0.2, 3.0, n))
        ov[f"{q}.arm_length"] = mix(np.full(n, 0.17), logu(1e-3, 0.5))
        ov[f"{w}.offset"] = mix(np.zeros((n, 3)), rng.uniform(-0.3, 0.3, (n, 3)))
        ov[f"{w}.drum_radius"] = mix(np.full(n, 0.005), rng.uniform(0.0, 0.1, n))
        ov[f"{w}.torque_max"] = mix(np.full(n, 0.5886), logu(1e-4, 5.0))
    return ov


def test_no_silent_nan_on_a_hostile_batch_and_engines_agree():
    n = 400
    ov = _hostile(n, 5)
    res = evaluate_batch(VACTS, ov)  # the compiled kernel
    _invariants(res)
    assert {"ok", "infeasible"} <= set(res.status)
    reasons = res.reasons()
    seen = {r.split(";")[0].split(" for cable")[0].split(" multirotor")[0] for r in reasons}
    assert len(seen) >= 4, seen  # several kinds of answers, each with its reason
    # the numpy path design by design agrees (first 40)
    for b in range(40):
        one = evaluate_batch(VACTS, {k: v[b : b + 1] for k, v in ov.items()})
        _invariants(one)
        assert one.status[0] == res.status[b], b
        assert one.reasons()[0] == reasons[b], b
        g0, g1 = one.capacity_margin[0], res.capacity_margin[b]
        assert (np.isnan(g0) and np.isnan(g1)) or abs(g0 - g1) <= 1e-9, (b, g0, g1)


def test_limits_and_statuses_are_named():
    res = point(VACTS, {"quadrotors[1].mass": 2.0})
    assert LIMITS[res.tension.limit_hi[0, 1]] == "empty"
    col = res.columns()
    assert col["status"][0] == "infeasible" and col["reason"][0] == hover(2)
    assert np.isnan(col["capacity_margin_N"][0])


def test_the_range_fast_path_agrees_with_the_element_wise_checks(monkeypatch):
    """build_system checks an override's range from its min and max (``_in_range``) and
    falls back to the element-wise checks, which name the bad value: both accept the same."""
    from vacts_design.model import system as sysmod

    paths = ["quadrotors[0].mass", "payload.mass", "quadrotors[0].winches[0].mass",
             "quadrotors[1].winches[0].torque_max", "cables[2].inclination",
             "quadrotors[0].winches[0].drum_radius", "quadrotors[0].winches[0].wind",
             "quadrotors[0].winches[0].offset", "gravity"]  # fmt: skip
    specials = [0.0, -0.0, 1.0, -1.0, 180.0, 180.5, -1e-300, 1e9, 1.5e9, -1e9, np.inf,
                -np.inf, np.nan]  # fmt: skip
    rng = np.random.default_rng(5)

    def element_wise(path, arr):
        try:
            with monkeypatch.context() as mp:
                mp.setattr(sysmod, "_in_range", lambda p, a: False)
                sysmod._check_ranges({path: arr}, "<t>")
        except ConfigError:
            return False
        return True

    for path in paths:
        for _ in range(60):
            arr = rng.uniform(-2.0, 200.0, rng.integers(1, 6)) * rng.choice([1.0, 1e-3])
            if rng.random() < 0.7:
                arr[rng.integers(0, len(arr))] = rng.choice(specials)
            if rng.random() < 0.3:
                arr = np.abs(arr)
            fast = sysmod._in_range(path, arr)
            ok = element_wise(path, arr)
            assert not fast or ok, (path, arr)  # the fast path never accepts a bad value
            if path.endswith(("wind",)):
                continue
            assert fast == ok, (path, arr)


def test_touched_is_the_prefix_test_it_replaces():
    """``_Leaves.touched`` (one set lookup) says what the prefix test over the keys says."""
    from vacts_design.model.system import _Leaves

    keys = ["quadrotors[0].winches[0].drum_radius", "quadrotors[12].mass", "cables[1].inclination",
            "payload.orientation[2]", "environment.bounds.x[0]", "gravity"]  # fmt: skip
    leaves = _Leaves({}, {k: np.zeros(1) for k in keys}, 1)
    probes = {k[:i] for k in keys for i in range(len(k) + 1)} | {"quadrotors[1]", "payload.com"}
    for prefix in probes:
        old = any(k == prefix or k.startswith((prefix + ".", prefix + "[")) for k in keys)
        assert leaves.touched(prefix) == old, prefix


def test_override_expansions_are_kept_per_config_and_bad_paths_still_fail():
    """build_system keeps each override key's concrete paths per config (``_PATHS``): the
    same batch again, another config with the same keys and a bad key behave as before."""
    from vacts_design.model import system as sysmod

    vacts = shipped_config("vacts_table2.yaml")
    ov = {"quadrotors[*].mass": np.array([1.0, 1.1]), "cables[1].inclination": [30.0, 40.0]}
    sysmod._PATHS.clear()
    a = build_system(vacts, ov)
    assert any(k[1] == "quadrotors[*].mass" for k in sysmod._PATHS)
    b = build_system(vacts, ov)
    for j in range(3):
        assert np.array_equal(a.quadrotor_mass[:, j], [1.0, 1.1])
        assert np.array_equal(b.quadrotor_mass[:, j], [1.0, 1.1])
    assert np.array_equal(a.inclination, b.inclination)
    other = set_path(vacts, "quadrotors", vacts["quadrotors"][:2])
    other = set_path(other, "cables", [c for c in vacts["cables"] if c["quadrotor"] < 2])
    c = build_system(other, ov)
    assert c.quadrotor_mass.shape == (2, 2)
    with pytest.raises(ConfigError):
        build_system(vacts, {"quadrotors[7].mass": [1.0]})
