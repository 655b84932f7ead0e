"""Tension space: intervals to 1e-9 N against closed forms, brute force and the LP oracle."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vacts_design.model.geometry import cable_direction
from vacts_design.model.propellers import allocation_matrix, layout_geometry
from vacts_design.model.statics import attitude, gravity_moment, thrust_vector
from vacts_design.model.tension import (
    LIMITS,
    STATUSES,
    CableExit,
    MultirotorStatics,
    multirotor_tension_interval,
    optimal_heading,
)
from vacts_design.model.thrust import ThrustModel, thrust_window_lp
from vacts_design.model.winch import drum_exit, winch_rotation

KAPPA = 5.4e-8 / 3.55e-6


def make(
    B=1,
    kind="drum",
    mq=1.05,
    mw=0.15,
    com=(0, 0, -0.02),
    fmin=0.0,
    fmax=4.5,
    r=0.02,
    offset=(0, 0, 0),
    rot=0.0,
    xoff=0.02,
    tau_max=0.5886,
    guide=(0, 0, -0.064),
    tmin=0.0,
    layout="plus",
    method="auto",
):
    def arr(x, shape=()):
        return np.array(np.broadcast_to(np.asarray(x, float), (B, *shape)))

    pos, spins = layout_geometry(layout, arr(0.17))
    th = ThrustModel(allocation_matrix(pos, spins, arr(KAPPA)), arr(fmin), arr(fmax), method)
    com = arr(com, (3,))
    if kind == "com":
        mass = arr(mq)
        x_G = com
    else:
        mass = arr(mq + mw)
        x_G = (arr(mq)[:, None] * com + arr(mw)[:, None] * arr(offset, (3,))) / mass[:, None]
    point = x_G if kind == "com" else arr(guide, (3,))
    ex = CableExit(
        kind,
        point,
        arr(offset, (3,)),
        winch_rotation(arr(rot)),
        arr(r),
        arr(xoff),
        arr(1.0),
        arr(np.inf if kind == "com" else tau_max),
    )
    return MultirotorStatics(mass, x_G, arr(9.81), th, [ex], arr(tmin))


def radial(u):
    return np.arctan2(u[:, 1], u[:, 0])


def pointwise_feasible(ms, u, psi, t, b=0):
    """Independent feasibility check at one tension: statics + LP thrust window."""
    cab = ms.exits[0]
    f = thrust_vector(t * u[b], ms.mass[b], 9.81)
    R = attitude(f, psi[b])
    ub = R.T @ u[b]
    if cab.kind == "drum":
        x_I, tpt = drum_exit(
            ub, cab.offset[b], cab.R_w[b], cab.drum_radius[b], cab.exit_offset[b], cab.wind[b]
        )
    elif cab.kind == "guide":
        x_I, tpt = cab.point[b], cab.drum_radius[b]
    else:
        x_I, tpt = cab.point[b], 0.0
    mom = gravity_moment(R, ms.x_G[b], ms.mass[b], 9.81) + np.cross(x_I, t * ub)
    lo, hi = thrust_window_lp(ms.thrust.M[b], mom, ms.thrust.thrust_min[b], ms.thrust.thrust_max[b])
    return (lo <= np.linalg.norm(f) <= hi) and abs(tpt * t) <= cab.torque_max[b]


def test_acts_closed_form_tension_bound():
    """SPEC §3: t_max = -w cos θ + sqrt(F² - w² sin² θ) for the ACTS of Table II."""
    theta = np.deg2rad(np.linspace(0.0, 89.0, 400))
    phi = np.linspace(-np.pi, np.pi, 400)
    u = cable_direction(phi, theta)
    ms = make(B=400, kind="com")
    r = multirotor_tension_interval(ms, u, radial(u))
    w, F = 1.05 * 9.81, 18.0
    expected = -w * np.cos(theta) + np.sqrt(F**2 - w**2 * np.sin(theta) ** 2)
    np.testing.assert_allclose(r.hi, expected, atol=1e-9)
    np.testing.assert_array_equal(r.lo, 0.0)
    assert set(r.limit_hi) == {LIMITS.index("propeller_saturation")}
    assert set(r.limit_lo) == {LIMITS.index("tension_min")}
    assert set(r.status) == {0}


@settings(max_examples=25, deadline=None)
@given(
    phi=st.floats(-np.pi, np.pi),
    theta=st.floats(0.05, 1.45),
    r=st.floats(0.005, 0.06),
    rot=st.floats(-np.pi, np.pi),
    off=st.tuples(*[st.floats(-0.05, 0.05)] * 3),
)
def test_vacts_interval_ends_are_sharp(phi, theta, r, rot, off):
    """Just inside each end is feasible and just outside is not (independent LP check)."""
    u = cable_direction(np.array([phi]), np.array([theta]))
    ms = make(r=r, rot=rot, offset=off)
    psi = radial(u)
    res = multirotor_tension_interval(ms, u, psi)
    if res.status[0] != 0:
        return
    hi = res.hi[0]
    assert pointwise_feasible(ms, u, psi, hi - 1e-9)
    assert not pointwise_feasible(ms, u, psi, hi + 1e-8)
    assert pointwise_feasible(ms, u, psi, 0.5 * (res.lo[0] + hi))


def test_fast_path_equals_lp_path():
    rng = np.random.default_rng(11)
    B = 12
    phi = rng.uniform(-np.pi, np.pi, B)
    theta = rng.uniform(0.1, 1.4, B)
    u = cable_direction(phi, theta)
    kw = dict(B=B, r=0.03, offset=(0.01, -0.005, 0.01), rot=0.4)
    fast = multirotor_tension_interval(make(**kw), u, radial(u))
    lp = multirotor_tension_interval(make(method="lp", **kw), u, radial(u))
    np.testing.assert_allclose(fast.hi, lp.hi, atol=1e-9)
    np.testing.assert_allclose(fast.lo, lp.lo, atol=1e-9)
    np.testing.assert_array_equal(fast.limit_hi, lp.limit_hi)


def test_dense_brute_force_agrees():
    u = cable_direction(np.array([0.7]), np.array([0.9]))
    ms = make(r=0.04, offset=(0.02, 0.01, -0.01))
    psi = radial(u)
    res = multirotor_tension_interval(ms, u, psi)
    ts = np.linspace(0, 25, 2501)
    s = ms.slacks(np.broadcast_to(ts, (1, ts.size)), u, psi[:, None])
    feas = np.minimum(np.minimum(s["hi"], s["lo"]), s["tau"])[0] >= 0
    inside = ts[feas]
    assert inside.min() >= res.lo[0] - 1e-12 and inside.max() <= res.hi[0] + 1e-12
    assert res.hi[0] - inside.max() < 0.01


def test_winch_torque_only_binding_limit_guide():
    """Guide exit: τ = r_d t, so a weak winch binds at exactly τ_max / r_d."""
    u = cable_direction(np.array([0.0]), np.array([np.deg2rad(40)]))
    ms = make(kind="guide", r=0.02, tau_max=0.05)
    res = multirotor_tension_interval(ms, u, radial(u))
    assert res.hi[0] == pytest.approx(0.05 / 0.02, abs=1e-9)
    assert LIMITS[res.limit_hi[0]] == "winch_torque"


def test_thrust_min_makes_the_set_start_above_zero():
    u = cable_direction(np.array([0.0]), np.array([np.deg2rad(30)]))
    ms = make(kind="com", fmin=3.0, mw=0.0)  # 4·3 N > 1.05·9.81 N: slack cable climbs
    res = multirotor_tension_interval(ms, u, radial(u))
    assert res.lo[0] > 0
    assert LIMITS[res.limit_lo[0]] == "minimum_thrust"
    # ‖t u + w e_z‖ = 12 N at the lower end (closed form)
    w, th = 1.05 * 9.81, np.deg2rad(30)
    assert res.lo[0] == pytest.approx(-w * np.cos(th) + np.sqrt(144 - w**2 * np.sin(th) ** 2))
    assert STATUSES[res.status[0]] == "ok"


def test_cannot_hover():
    u = cable_direction(np.array([0.0]), np.array([0.5]))
    ms = make(kind="com", mq=2.0)  # 2 kg · 9.81 > 18 N
    res = multirotor_tension_interval(ms, u, radial(u))
    assert STATUSES[res.status[0]] == "cannot_hover"


def test_split_tension_set_is_reported():
    """A cable pointing down from the payload: ‖f‖ dips below the minimum thrust."""
    u = cable_direction(np.array([0.0]), np.array([np.deg2rad(150)]))
    ms = make(kind="com", fmin=2.2, mw=0.0)
    res = multirotor_tension_interval(ms, u, radial(u))
    assert STATUSES[res.status[0]] == "split"
    assert res.pieces[0] == 2
    # first piece: from 0 to where ‖t u + w e_z‖ = 8.8 N
    w, c = 1.05 * 9.81, np.cos(np.deg2rad(150))
    t1 = -w * c - np.sqrt(w**2 * c**2 - (w**2 - 8.8**2))
    assert res.hi[0] == pytest.approx(t1, abs=1e-9)


def test_larger_drum_radius_lowers_bound():
    u = cable_direction(np.zeros(5), np.full(5, np.deg2rad(50)))
    ms = make(B=5, r=np.linspace(0.005, 0.05, 5))
    hi = multirotor_tension_interval(ms, u, radial(u)).hi
    assert np.all(np.diff(hi) < 0)


def test_optimal_heading_beats_every_grid_heading():
    u = cable_direction(np.array([0.3]), np.array([0.8]))
    ms = make(r=0.03, offset=(0.03, 0.0, 0.0))
    best = optimal_heading(ms, u)
    grid = np.linspace(-np.pi, np.pi, 180, endpoint=False)
    his = multirotor_tension_interval(ms, u, np.broadcast_to(grid, (1, 180))).hi
    at_best = multirotor_tension_interval(ms, u, best).hi
    assert at_best[0] >= np.nanmax(his) - 1e-6
    assert at_best[0] >= multirotor_tension_interval(ms, u, radial(u)).hi[0]


@pytest.mark.parametrize("kind", ["com", "guide", "drum"])
def test_compiled_kernel_equals_numpy_reference(kind):
    """The numba fast path reproduces the numpy path: ends to 1e-9, codes exactly."""
    rng = np.random.default_rng({"com": 1, "guide": 2, "drum": 3}[kind])
    B = 400
    u = cable_direction(rng.uniform(-np.pi, np.pi, B), rng.uniform(0.0, 2.8, B))
    ms = make(
        B=B,
        kind=kind,
        mq=rng.uniform(0.6, 1.9, B),
        fmin=rng.uniform(0.0, 2.5, B),
        fmax=rng.uniform(3.0, 6.0, B),
        r=rng.uniform(0.0, 0.06, B),
        rot=rng.uniform(-np.pi, np.pi, B),
        offset=rng.uniform(-0.04, 0.04, (B, 3)),
        tau_max=rng.uniform(0.05, 1.0, B),
        tmin=rng.uniform(0.0, 1.0, B),
    )
    psi = radial(u) + rng.uniform(-0.5, 0.5, B)
    a = multirotor_tension_interval(ms, u, psi, engine="numpy")
    b = multirotor_tension_interval(ms, u, psi, engine="numba")
    for name in ("lo", "hi", "window", "thrust", "hover_window"):
        x, y = getattr(a, name), getattr(b, name)
        np.testing.assert_array_equal(np.isnan(x), np.isnan(y), err_msg=name)
        np.testing.assert_allclose(x, y, atol=1e-9, rtol=0, err_msg=name)
    for name in ("limit_lo", "limit_hi", "status", "pieces"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    # the sample exercises every status the kernel can produce
    assert {0, 1, 3} <= set(np.unique(a.status))


def test_joint_kernel_equals_one_multirotor_at_a_time_and_solves_symmetric_problems_once():
    """tension_intervals (one compiled pass, heading frame, symmetric problems shared) gives
    what multirotor_tension_interval gives for each multirotor on the numpy reference."""
    from vacts_design.kernels import tension_search as _kernels
    from vacts_design.kernels.packing import RESULT
    from vacts_design.model.tension import tension_intervals

    rng = np.random.default_rng(11)
    B = 300
    theta = rng.uniform(0.1, 1.4, B)
    r = rng.uniform(0.0, 0.05, B)
    off = rng.uniform(-0.03, 0.03, (B, 3))
    mss, us, psis = [], [], []
    for j, phi in enumerate((0.0, 2 * np.pi / 3, -2 * np.pi / 3)):
        u = cable_direction(np.full(B, phi), theta)
        # multirotor 2 differs (another drum): it must not share the others' results
        mss.append(make(B=B, r=r if j < 2 else r + 0.01, offset=off, rot=0.3))
        us.append(u)
        psis.append(radial(u))
    framed = [np.stack([np.sin(theta), np.zeros(B), np.cos(theta)], axis=-1)] * 3
    calls = []
    original = _kernels._interval.py_func
    joint = _kernels.tension_intervals_kernel.py_func

    def counting(*args):
        calls.append(1)
        return original(*args)

    # run the pure-Python body of the kernel once to count the interval searches
    g = joint.__globals__
    g["_interval"], saved = counting, g["_interval"]
    try:
        from vacts_design.model.tension import _pack_one

        packs = [_pack_one(ms, f, 1.0, 0.0) for ms, f in zip(mss, framed, strict=True)]
        res = np.empty((3, len(RESULT), 20))
        joint(
            np.stack([p[0] for p in packs]),
            np.concatenate([p[1] for p in packs]).astype(np.int64),
            np.cumsum([0] + [len(p[1]) for p in packs]).astype(np.int64),
            np.ascontiguousarray(np.concatenate([p[2][:, :20] for p in packs], axis=0)),
            9, 1e-12, res,
        )  # fmt: skip
    finally:
        g["_interval"] = saved
    assert len(calls) == 2 * 20  # multirotors 0 and 1 share every design's search
    fast = tension_intervals(mss, us, psis, framed=framed)
    rotated = tension_intervals(mss, us, psis)  # heading frame by rotation, not given
    for j in range(3):
        ref = multirotor_tension_interval(mss[j], us[j], psis[j], engine="numpy")
        for res_ in (fast[j], rotated[j]):
            for name in ("lo", "hi", "window", "thrust", "hover_window"):
                x, y = getattr(ref, name), getattr(res_, name)
                np.testing.assert_array_equal(np.isnan(x), np.isnan(y), err_msg=name)
                np.testing.assert_allclose(x, y, atol=1e-9, rtol=0, err_msg=name)
            for name in ("limit_lo", "limit_hi", "status", "pieces"):
                np.testing.assert_array_equal(getattr(ref, name), getattr(res_, name), name)
    assert not np.allclose(fast[2].hi, fast[0].hi)


def test_joint_kernel_reports_non_finite_designs_as_errors():
    from vacts_design.model.tension import tension_intervals

    B = 40
    u = cable_direction(np.zeros(B), np.full(B, 0.8))
    mq = np.full(B, 1.05)
    mq[3] = np.nan
    ms = make(B=B, mq=mq)
    psi = radial(u)
    psi_bad = psi.copy()
    psi_bad[5] = np.inf
    a, b = tension_intervals([ms, ms], [u, u], [psi, psi_bad])
    assert STATUSES[a.status[3]] == "error" and LIMITS[a.limit_hi[3]] == "non_finite"
    assert np.isnan(a.hi[3]) and np.isnan(b.hi[3])
    assert STATUSES[b.status[5]] == "error" and np.isnan(b.hi[5])
    ok = np.ones(B, bool)
    ok[[3, 5]] = False
    assert (a.status[ok] == 0).all() and (b.status[ok] == 0).all()
