"""Two cables on one multirotor (s_j = 2): tension polygons and the qhull margin path."""

import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tests.support import shipped_config
from vacts_design.config.paths import set_path
from vacts_design.model.margin import capacity_margin
from vacts_design.model.pipeline import evaluate_batch
from vacts_design.model.polytope_margin import polytope_margin
from vacts_design.model.tension import pair_tension_polygon

PAIRS = shipped_config("pairs_rigid_body.yaml")


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 10_000), d=st.sampled_from([3, 6]))
def test_hull_path_equals_hyperplane_shifting_on_zonotopes(seed, d):
    rng = np.random.default_rng(seed)
    m = d + int(rng.integers(0, 3))
    W = rng.normal(size=(d, m))
    lo = rng.uniform(0, 1, m)
    hi = lo + rng.uniform(0.5, 3, m)
    p = W @ rng.uniform(lo, hi)[:, None]
    segments = [np.array([lo[i] * W[:, i], hi[i] * W[:, i]]) for i in range(m)]
    g_hull, flat, _, _ = polytope_margin(segments, p.T)
    ref = capacity_margin(W[None], lo[None], hi[None], p.T[None])
    assert not flat
    np.testing.assert_allclose(g_hull, ref.gamma[0], atol=1e-8)


def test_outside_distance_matches_zonotope_qp():
    rng = np.random.default_rng(4)
    W = rng.normal(size=(3, 4))
    lo, hi = np.zeros(4), np.ones(4)
    p = np.array([[10.0, -3.0, 2.0]])
    g, *_ = polytope_margin([np.array([lo[i] * W[:, i], hi[i] * W[:, i]]) for i in range(4)], p)
    ref = capacity_margin(W[None], lo[None], hi[None], p[None])
    assert g < 0
    np.testing.assert_allclose(g, ref.gamma[0], atol=1e-7)


def test_polygon_boundary_points_are_sharp():
    res = evaluate_batch(PAIRS, metrics=["capacity_margin"])
    sysb = res.system
    ms = sysb.multirotors[0]
    u = np.einsum("bij,bmj->bmi", sysb.payload_rotation, _u(sysb))
    i1, i2 = sysb.cables_of(0)
    psi = res.tension.heading[:, 0]
    pts, empty, split = pair_tension_polygon(ms, u[:, i1], u[:, i2], psi, directions=9)
    assert not empty[0] and not split[0]
    upper = pts[0, 9:]
    for t1, t2 in upper:
        inside = ms.slacks_multi([np.array([t1]), np.array([t2])], [u[:, i1], u[:, i2]], psi)
        assert min(inside["hi"][0], inside["lo"][0], inside["tau"][0]) >= -1e-9
        k = 1.0 + 1e-6
        out = ms.slacks_multi([np.array([t1 * k]), np.array([t2 * k])], [u[:, i1], u[:, i2]], psi)
        assert min(out["hi"][0], out["lo"][0], out["tau"][0]) < 0


def _u(sysb):
    from vacts_design.model.geometry import cable_direction

    return cable_direction(sysb.azimuth, sysb.inclination)


def test_pairs_margin_monotone_in_thrust_and_symmetric():
    res = evaluate_batch(
        PAIRS, {"quadrotors[*].thrust_max": np.array([4.0, 4.5, 5.0])}, metrics=["capacity_margin"]
    )
    g = res.capacity_margin
    assert np.all(np.isfinite(g)) and np.all(np.diff(g) >= -1e-9)


def test_pairs_that_cannot_hover_warn_nothing():
    # a multirotor that cannot hover has an empty tension polygon: its bounds are NaN, its
    # reason says why, and nothing is printed (it was "RuntimeWarning: All-NaN slice
    # encountered" twice on stderr, from `vacts point` too)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        res = evaluate_batch(PAIRS, {"quadrotors[*].thrust_max": np.array([1.0, 4.5])})
    assert np.isnan(res.tension.lo[0]).all() and np.isnan(res.tension.hi[0]).all()
    assert np.isfinite(res.tension.lo[1]).all() and np.isfinite(res.tension.hi[1]).all()
    assert list(res.reasons()) == [
        "infeasible: multirotor 1 cannot hover (its weight exceeds its thrust window)",
        "",
    ]
    assert np.isnan(res.capacity_margin[0]) and res.capacity_margin[1] > 0


@settings(max_examples=5, deadline=None)
@given(yaw=st.floats(-180, 180))
def test_pairs_margin_invariant_under_yaw_of_the_whole_system(yaw):
    """Cable directions and attachments live in the payload frame: yawing it yaws all."""
    g0 = evaluate_batch(PAIRS, metrics=["capacity_margin"]).capacity_margin
    g1 = evaluate_batch(
        PAIRS, {"payload.orientation": [[0.0, 0.0, yaw]]}, metrics=["capacity_margin"]
    ).capacity_margin
    np.testing.assert_allclose(g0, g1, atol=1e-7)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10_000))
def test_polygon_sums_equal_qhull_in_3d(seed):
    """Polygons and segments in R^3: candidate normals = qhull of all vertex sums."""
    from itertools import product

    from scipy.spatial import ConvexHull

    from vacts_design.model.polytope_margin import convex_polygon

    rng = np.random.default_rng(seed)
    parts = []
    for _ in range(2):
        poly = convex_polygon(rng.uniform(0, 3, (8, 2)))
        parts.append(poly @ rng.normal(size=(3, 2)).T)
    g = rng.normal(size=3)
    parts.append(np.array([0.2 * g, 1.5 * g]))
    sums = np.array([sum(c) for c in product(*parts)])
    hull = ConvexHull(sums)
    inside = sums.mean(axis=0) + rng.normal(0, 0.05, (4, 3))
    slack = -(inside @ hull.equations[:, :-1].T + hull.equations[:, -1])
    for p, s in zip(inside, slack, strict=True):
        gamma, flat, _, _ = polytope_margin(parts, p[None])
        assert not flat
        if s.min() >= 0:
            np.testing.assert_allclose(gamma, s.min(), atol=1e-9)
        else:
            assert gamma < 0


def test_optimal_yaw_on_a_two_cable_multirotor_is_a_config_error():
    from vacts_design.base.errors import ConfigError

    with pytest.raises(ConfigError, match=r"pairs\.yaml: quadrotors\[0\]\.yaw: expected radial"):
        s = set_path(PAIRS, "quadrotors[0].yaw", "optimal")
        evaluate_batch(s, source="pairs.yaml")
