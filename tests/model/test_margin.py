"""Tests of vacts_design.model.margin: capacity margin γ (Sec. IV-A, SPEC §1).

Every exact value is checked against something computed another way: qhull facets,
brute-force support functions over random directions, dense samples of the box image,
scipy's bounded-variable least squares (BVLS, an active-set algorithm unrelated to the
FISTA/Clarabel path) and closed forms.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import brentq, lsq_linear
from scipy.spatial import ConvexHull
from scipy.special import betainc

import vacts_design.model.margin as margin_mod
from vacts_design.model.geometry import cable_direction
from vacts_design.model.margin import (
    capacity_margin,
    capacity_margin_point,
    distance_to_zonotope,
    facet_cables,
    facet_normals,
    facet_subsets,
    hyperplane_shifting,
    kkt_gap,
)
from vacts_design.model.wrench import (
    corner_images,
    required_wrench_set,
    scale_moments,
    wrench_matrix,
)

SETTINGS = settings(max_examples=40, deadline=None)
DM = [(3, 3), (3, 4), (3, 5), (3, 6), (3, 7), (3, 8), (6, 6), (6, 7), (6, 8)]


def _design(seed: int, d: int, m: int, lo_range=(0.0, 2.0)):
    rng = np.random.default_rng(seed)
    W = rng.normal(size=(d, m))
    lo = rng.uniform(*lo_range, m)
    hi = lo + rng.uniform(0.1, 3.0, m)
    return rng, W, lo, hi


def _qhull_margin(W, lo, hi, p):
    """min over qhull facets (A x + b ≤ 0 inside, unit A) of -(A p + b)."""
    eq = ConvexHull(corner_images(W, lo, hi)).equations
    return np.min(-(eq[:, :-1] @ p + eq[:, -1]))


def _bvls_distance(W, lo, hi, p):
    """Distance by scipy's BVLS active-set solver (its iteration cap can stop it early, so
    the trust-region reflective solver is also run and the better feasible point kept)."""
    best = np.inf
    for method in ("bvls", "trf"):
        x = np.clip(lsq_linear(W, p, bounds=(lo, hi), method=method, tol=1e-15).x, lo, hi)
        best = min(best, np.linalg.norm(W @ x - p))
    return best


def _assert_kkt(W, lo, hi, p, t, tol=1e-9):
    """Independent KKT check of min ½‖W t - p‖² on the box."""
    assert np.all(t >= lo) and np.all(t <= hi)
    g = W.T @ (W @ t - p)
    scale = np.linalg.norm(W, axis=0) * max(1.0, np.linalg.norm(W @ t - p))
    at_lo = t <= lo + 1e-12 * (hi - lo)
    at_hi = t >= hi - 1e-12 * (hi - lo)
    free = ~at_lo & ~at_hi
    assert np.all(np.abs(g[free]) <= tol * scale[free])
    assert np.all(g[at_lo & ~at_hi] >= -tol * scale[at_lo & ~at_hi])
    assert np.all(g[at_hi & ~at_lo] <= tol * scale[at_hi & ~at_lo])


# --------------------------------------------------------------------------------------
# facet normals and hyperplane shifting
# --------------------------------------------------------------------------------------
def test_facet_normals_d3_are_normalised_cross_products():
    rng = np.random.default_rng(0)
    W = rng.normal(size=(4, 3, 5))
    N, valid = facet_normals(W)
    subsets = facet_subsets(3, 5)
    assert N.shape == (4, 10, 3) and valid.all()
    for b, (f, (i, j)) in itertools.product(range(4), enumerate(subsets)):
        c = np.cross(W[b, :, i], W[b, :, j])
        np.testing.assert_allclose(N[b, f], c / np.linalg.norm(c), atol=1e-14)


def test_facet_normals_d6_are_orthogonal_and_oriented_by_det():
    rng = np.random.default_rng(1)
    W = rng.normal(size=(3, 6, 8))
    N, valid = facet_normals(W)
    assert N.shape == (3, 56, 6) and valid.all()
    x = rng.normal(size=6)
    for b, (f, S) in itertools.product(range(3), enumerate(facet_subsets(6, 8))):
        n = N[b, f]
        assert np.linalg.norm(n) == pytest.approx(1.0)
        np.testing.assert_allclose(n @ W[b][:, S], 0.0, atol=1e-13)
        # n·x = det[W_S, x] / ‖n_S‖: the generalized cross product's orientation
        det = np.linalg.det(np.column_stack([W[b][:, S], x]))
        assert np.sign(n @ x) == np.sign(det)


def test_facet_normals_flag_degenerate_subsets():
    W = np.array([[1.0, 2.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, 0.0]])  # w1 ∥ w0
    N, valid = facet_normals(W)
    assert valid.tolist() == [[False, True, True]]
    assert np.all(N[0, 0] == 0.0)
    W6 = np.random.default_rng(2).normal(size=(6, 6))
    W6[:, 4] = W6[:, 0] - W6[:, 1]
    _, valid = facet_normals(W6)
    subsets = facet_subsets(6, 6)
    dependent = [set([0, 1, 4]) <= set(S) for S in subsets.tolist()]
    assert valid[0].tolist() == [not dep for dep in dependent]


def test_facet_cables_decoding():
    cables, sign = facet_cables(3, 4, [0, 1, 5, -1])
    assert cables.tolist() == [[0, 1], [0, 1], [0, 3], [-1, -1]]
    assert sign.tolist() == [1, -1, -1, 0]
    with pytest.raises(ValueError):
        facet_cables(3, 4, 12)


@SETTINGS
@given(
    seed=st.integers(0, 2**32 - 1),
    dm=st.sampled_from(DM),
    lo_range=st.sampled_from([(0.0, 2.0), (-1.0, 1.0), (1.0, 3.0)]),
)
def test_hyperplane_shifting_equals_qhull(seed, dm, lo_range):
    d, m = dm
    rng, W, lo, hi = _design(seed, d, m, lo_range)
    P = rng.uniform(lo, hi, (6, m)) @ W.T  # inside points
    A, b, valid = hyperplane_shifting(W, lo, hi)
    res = capacity_margin(np.repeat(W[None], 6, 0), lo, hi, P)
    for k, p in enumerate(P):
        expected = _qhull_margin(W, lo, hi, p)
        assert np.min(b[0] - A[0] @ p) == pytest.approx(expected, abs=1e-9)
        assert res.gamma[k] == pytest.approx(expected, abs=1e-9)
    assert res.inside.all() and not res.flat.any() and (res.status == "ok").all()
    # every half-space of hyperplane shifting contains the whole zonotope
    corners = corner_images(W, lo, hi)
    assert np.all(A[0][valid[0]] @ corners.T <= b[0][valid[0], None] + 1e-9)


def _cap_angle(d: int, n: int, delta: float = 1e-9) -> float:
    """Angle θ such that n uniform directions on S^(d-1) miss a θ-cap with probability δ."""

    def frac(theta):  # area fraction of a cap of angular radius θ ≤ π/2
        return 0.5 * betainc((d - 1) / 2, 0.5, np.sin(theta) ** 2)

    need = -np.log(delta) / n  # (1 - frac)^n ≤ exp(-n frac) ≤ δ
    return brentq(lambda th: frac(th) - need, 1e-9, np.pi / 2)


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), dm=st.sampled_from([(3, 3), (3, 6), (6, 6), (6, 8)]))
def test_inside_margin_vs_brute_force_directions(seed, dm):
    # f(n) = h(n) - n·p ≥ γ for every unit n (the ball of radius γ around p lies in W_a), with
    # equality at the binding facet normal n*.  f is Lipschitz with constant
    # Lip = max_corner ‖x - p‖, so a sample within angle θ of n* gives f ≤ γ + Lip·θ; θ is
    # chosen so that no sample falls within θ of n* with probability ≤ 1e-9.
    d, m = dm
    rng, W, lo, hi = _design(seed, d, m)
    p = W @ rng.uniform(lo, hi)
    n_dir = 20000 if d == 3 else 200000
    n = rng.normal(size=(n_dir, d))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    G = n @ W
    f = np.sum(np.maximum(G * lo, G * hi), axis=1) - n @ p
    gamma = capacity_margin_point(W, lo, hi, p).gamma
    lip = np.max(np.linalg.norm(corner_images(W, lo, hi) - p, axis=1))
    assert f.min() >= gamma - 1e-9
    assert f.min() - gamma <= lip * _cap_angle(d, n_dir)


# --------------------------------------------------------------------------------------
# outside: the QP distance
# --------------------------------------------------------------------------------------
@SETTINGS
@given(seed=st.integers(0, 2**32 - 1), dm=st.sampled_from(DM))
def test_outside_margin_is_minus_bvls_distance_with_kkt(seed, dm):
    d, m = dm
    rng, W, lo, hi = _design(seed, d, m, (-0.5, 2.0))
    corners = corner_images(W, lo, hi)
    centre = W @ (0.5 * (lo + hi))
    radius = np.max(np.linalg.norm(corners - centre, axis=1))
    u = rng.normal(size=(4, d))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    far = centre + radius * rng.uniform(1.01, 2.0, (4, 1)) * u  # surely outside
    near = W @ rng.uniform(lo, hi, (4, m)).T + rng.normal(size=(d, 4)) * 0.5
    P = np.vstack([far, near.T])
    res = capacity_margin(np.repeat(W[None], len(P), 0), lo, hi, P)
    dq = distance_to_zonotope(np.repeat(W[None], len(P), 0), lo, hi, P)
    assert dq.converged.all()
    for k, p in enumerate(P):
        dist = _bvls_distance(W, lo, hi, p)
        if k < 4:
            assert not res.inside[k]
        if not res.inside[k]:
            assert res.gamma[k] == pytest.approx(-dist, abs=1e-9)
            assert res.status[k] == "infeasible" and res.reason[k]
        assert dq.distance[k] == pytest.approx(dist, abs=1e-9)
        assert dq.gap[k] <= 1e-9
        _assert_kkt(W, lo, hi, p, dq.t[k])


def test_outside_distance_vs_dense_box_samples():
    # ‖W t_s - p‖ over a grid of the box (faces and corners included): the QP distance is
    # never above the sample minimum, and the nearest grid point to t* is within
    # h/2 per coordinate, so the sample minimum exceeds the distance by ≤ ‖W‖₂ √m h_max/2.
    for seed, (d, m, k) in enumerate([(3, 3, 41), (3, 4, 21), (6, 6, 7)]):
        rng, W, lo, hi = _design(100 + seed, d, m, (0.0, 1.0))
        axes = [np.linspace(lo[i], hi[i], k) for i in range(m)]
        T = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, m)
        X = T @ W.T
        h = np.max((hi - lo) / (k - 1))
        bound = np.linalg.norm(W, 2) * np.sqrt(m) * h / 2
        for _ in range(3):
            p = W @ rng.uniform(lo, hi) + rng.normal(size=d) * 2.0
            sample_min = np.min(np.linalg.norm(X - p, axis=1))
            res = distance_to_zonotope(W, lo, hi, p)
            dist = res.distance[0]
            assert dist <= sample_min + 1e-12
            assert sample_min - dist <= bound
            assert dist == pytest.approx(np.linalg.norm(W @ res.t[0] - p), abs=1e-12)
            assert np.all((res.t[0] >= lo) & (res.t[0] <= hi))


@SETTINGS
@given(seed=st.integers(0, 2**32 - 1), d=st.sampled_from([3, 6]), m=st.integers(3, 8))
def test_distance_beyond_a_qhull_facet_is_the_offset(seed, d, m):
    # a point on a facet moved by δ along its outward normal projects back onto that point
    # (the normal cone contains the normal), so dist = δ exactly
    m = max(m, d)
    rng, W, lo, hi = _design(seed, d, m)
    hull = ConvexHull(corner_images(W, lo, hi))
    f = rng.integers(len(hull.simplices))
    x = hull.points[hull.simplices[f]].mean(axis=0)
    delta = 10.0 ** rng.uniform(-6, 0)
    p = x + delta * hull.equations[f, :-1]
    assert capacity_margin_point(W, lo, hi, p).gamma == pytest.approx(-delta, abs=1e-9)


def test_clarabel_path_is_exact_too():
    rng = np.random.default_rng(7)
    for d, m in [(3, 3), (3, 6), (6, 8)]:
        W = rng.normal(size=(5, d, m))
        lo = rng.uniform(0, 1, (5, m))
        hi = lo + rng.uniform(0.2, 2, (5, m))
        P = np.einsum("bij,bj->bi", W, rng.uniform(lo, hi)) + rng.normal(size=(5, d)) * 2
        a = distance_to_zonotope(W, lo, hi, P, method="clarabel")
        assert a.converged.all() and set(a.method) <= {"clarabel+newton", "active-set"}
        fast = distance_to_zonotope(W, lo, hi, P)
        # well-conditioned problems: the compiled active set certifies every design
        assert set(fast.method) == {"bvls"}
        for b in range(5):
            dist = _bvls_distance(W[b], lo[b], hi[b], P[b])
            assert a.distance[b] == pytest.approx(dist, abs=1e-9)
            assert fast.distance[b] == pytest.approx(dist, abs=1e-9)
            _assert_kkt(W[b], lo[b], hi[b], P[b], a.t[b])


def test_kkt_gap_certifies_and_detects():
    rng = np.random.default_rng(8)
    W = rng.normal(size=(3, 4))
    lo, hi = np.zeros(4), np.ones(4)
    p = np.array([5.0, -4.0, 3.0])
    t_opt = lsq_linear(W, p, bounds=(lo, hi), method="bvls", tol=1e-15).x
    U, L = kkt_gap(W, lo, hi, p, t_opt)
    assert U[0] - L[0] == pytest.approx(0.0, abs=1e-12)
    U, L = kkt_gap(W, lo, hi, p, np.full(4, 0.5))
    assert U[0] - L[0] > 1e-3
    dist = _bvls_distance(W, lo, hi, p)
    assert L[0] <= dist <= U[0]


def test_distance_rejects_bad_input():
    with pytest.raises(ValueError):
        distance_to_zonotope(np.eye(3), [0, 0, 1], [1, 1, 0], np.zeros(3))
    with pytest.raises(ValueError):
        distance_to_zonotope(np.eye(3), 0.0, 1.0, [np.nan, 0, 0])
    with pytest.raises(ValueError):
        distance_to_zonotope(np.eye(3), 0.0, 1.0, np.zeros(3), method="simplex")


# --------------------------------------------------------------------------------------
# rank-deficient W
# --------------------------------------------------------------------------------------
def _flat_cases():
    rng = np.random.default_rng(11)
    W = rng.normal(size=(3, 4))
    W[:, 2] = 2 * W[:, 0]
    W[:, 3] = -W[:, 1]  # parallel generators, rank 2
    yield "parallel", W
    W = rng.normal(size=(3, 3))
    W[:, 1] = W[:, 0]
    W[:, 2] = W[:, 0]  # coincident, rank 1
    yield "coincident", W
    yield "m<d", rng.normal(size=(3, 2))
    yield "one cable", rng.normal(size=(3, 1))
    u = cable_direction(np.deg2rad([0, 90, 180, 270]), np.full(4, np.pi / 2))
    yield "coplanar", wrench_matrix(u[None])[0]  # four horizontal cables
    yield "zero", np.zeros((3, 3))
    yield "6-D m<d", rng.normal(size=(6, 5))
    W = rng.normal(size=(6, 8))
    W[5] = W[4] - W[3]  # dependent rows: rank 5
    yield "6-D rank 5", W


@pytest.mark.parametrize("name,W", list(_flat_cases()))
def test_rank_deficient_margin_is_never_positive(name, W):
    rng = np.random.default_rng(12)
    d, m = W.shape
    lo = rng.uniform(0, 1, m)
    hi = lo + rng.uniform(0.5, 2, m)
    inside = [W @ rng.uniform(lo, hi) for _ in range(3)] + [W @ hi, W @ lo]
    outside = [W @ rng.uniform(lo, hi) + rng.normal(size=d) * s for s in (1e-4, 1e-1, 3.0)]
    P = np.array(inside + outside)
    res = capacity_margin(np.repeat(W[None], len(P), 0), lo, hi, P)
    assert np.all(np.isfinite(res.gamma)) and np.all(res.gamma <= 0.0)
    assert res.flat.all() and np.all(res.facet == -1)
    for k, p in enumerate(P):
        dist = _bvls_distance(W, lo, hi, p)
        assert res.gamma[k] == pytest.approx(-dist, abs=1e-9), (name, k)
    assert np.all(res.gamma[: len(inside)] == 0.0)
    assert res.inside[: len(inside)].all()


# --------------------------------------------------------------------------------------
# invariances and closed forms
# --------------------------------------------------------------------------------------
@SETTINGS
@given(seed=st.integers(0, 2**32 - 1), dm=st.sampled_from(DM), c=st.floats(0.01, 100.0))
def test_permutation_scaling_and_monotonicity(seed, dm, c):
    d, m = dm
    rng, W, lo, hi = _design(seed, d, m)
    inside = rng.uniform(lo, hi, (3, m)) @ W.T
    near = rng.uniform(lo, hi, (3, m)) @ W.T + rng.normal(size=(3, d)) * 0.3
    far = rng.uniform(lo, hi, (1, m)) @ W.T + rng.normal(size=(1, d)) * 3.0
    P = np.vstack([inside, near, far])
    B = len(P)
    Wb = np.repeat(W[None], B, 0)
    g = capacity_margin(Wb, lo, hi, P).gamma
    perm = rng.permutation(m)
    g_perm = capacity_margin(Wb[:, :, perm], lo[perm], hi[perm], P).gamma
    np.testing.assert_allclose(g_perm, g, atol=1e-9)
    g_scaled = capacity_margin(Wb, c * lo, c * hi, c * P).gamma
    np.testing.assert_allclose(g_scaled, c * g, atol=1e-9 * max(1.0, c))
    hi_big = hi + rng.uniform(0, 1, m) * (rng.uniform(size=m) < 0.5)
    g_big = capacity_margin(Wb, lo, hi_big, P).gamma
    assert np.all(g_big >= g - 1e-9)


def test_identity_box_closed_form():
    rng = np.random.default_rng(13)
    hi = np.array([1.0, 2.0, 3.0])
    P = rng.uniform(0, 1, (50, 3)) * hi
    res = capacity_margin(np.repeat(np.eye(3)[None], 50, 0), 0.0, hi, P)
    expected = np.min(np.concatenate([P, hi - P], axis=1), axis=1)
    np.testing.assert_allclose(res.gamma, expected, atol=1e-12)
    # outside: the distance to a box is the norm of the clipped excess
    Q = P + rng.normal(size=P.shape) * 2
    res = capacity_margin(np.repeat(np.eye(3)[None], 50, 0), 0.0, hi, Q)
    excess = np.linalg.norm(Q - np.clip(Q, 0.0, hi), axis=1)
    outside = excess > 0
    np.testing.assert_allclose(res.gamma[outside], -excess[outside], atol=1e-12)


def test_required_box_on_identity_closed_form():
    # W = I, tensions in [0, H]: with a disturbance box ±e on the weight, the binding vertex
    # is the worst corner, γ = min_i min(p_i - e_i, H_i - p_i - e_i)
    H = np.array([4.0, 5.0, 30.0])
    e = np.array([0.5, 1.0, 2.0])
    w_req = required_wrench_set(1.0, external=np.column_stack([-e, e]))
    p = np.array([0.0, 0.0, 9.81])
    lo = np.array([-2.0, -2.5, 0.0])
    hi = lo + H
    res = capacity_margin(np.eye(3)[None], lo, hi, w_req)
    expected = np.min(np.minimum(p - e - lo, hi - p - e))
    assert res.gamma[0] == pytest.approx(expected, abs=1e-12)
    binding = w_req[0, res.vertex[0]]
    assert capacity_margin_point(np.eye(3), lo, hi, binding).gamma == pytest.approx(expected)


def _acts(theta_deg):
    theta = np.deg2rad(np.atleast_1d(theta_deg))
    u = cable_direction(np.deg2rad([0.0, 120.0, -120.0])[None, :], theta[:, None])
    w, F = 1.05 * 9.81, 18.0
    t_max = -w * np.cos(theta) + np.sqrt(F**2 - w**2 * np.sin(theta) ** 2)
    hi = np.repeat(t_max[:, None], 3, axis=1)
    return wrench_matrix(u), np.zeros_like(hi), hi


def test_acts_reference_capacity_margin():
    # SPEC §3: three cables at 0, ±120°, θ = 50°, t_max from the closed form, 1 kg payload
    W, lo, hi = _acts(50.0)
    res = capacity_margin(W, lo, hi, required_wrench_set(1.0))
    assert res.gamma[0] == pytest.approx(4.41, abs=0.01)
    assert res.gamma[0] == pytest.approx(4.412431761698, abs=5e-3)
    assert res.status[0] == "ok"
    thetas = np.arange(10.0, 81.0, 1.0)
    W, lo, hi = _acts(thetas)
    res = capacity_margin(W, lo, hi, required_wrench_set(1.0))
    assert abs(thetas[np.argmax(res.gamma)] - 50.0) <= 1.0


# --------------------------------------------------------------------------------------
# result bookkeeping: status, facet, vertex, batching, moment scale
# --------------------------------------------------------------------------------------
def test_binding_facet_and_vertex():
    rng = np.random.default_rng(14)
    W = rng.normal(size=(3, 4))
    lo, hi = np.zeros(4), np.ones(4) * 2
    centre = W @ (0.5 * (lo + hi))
    V = centre + rng.normal(size=(5, 3)) * 0.05
    res = capacity_margin(W[None], lo, hi, V[None])
    single = [capacity_margin_point(W, lo, hi, v).gamma for v in V]
    assert res.vertex[0] == int(np.argmin(single))
    assert res.gamma[0] == pytest.approx(min(single), abs=1e-12)
    (i, j), sign = (x[0] for x in facet_cables(3, 4, res.facet))
    n = sign * np.cross(W[:, i], W[:, j])
    n /= np.linalg.norm(n)
    h = np.sum(np.maximum(n @ W * lo, n @ W * hi))
    assert h - n @ V[res.vertex[0]] == pytest.approx(res.gamma[0], abs=1e-12)


def test_status_and_reasons_for_bad_designs():
    rng = np.random.default_rng(15)
    B = 6
    W = rng.normal(size=(B, 3, 3))
    lo = np.zeros((B, 3))
    hi = np.ones((B, 3))
    P = np.einsum("bij,bj->bi", W, np.full((B, 3), 0.5))
    W[1, 0, 0] = np.nan
    hi[2, 2] = np.inf
    hi[3, 1] = -1.0  # empty tension interval for cable 1
    P[4] = P[4] + 100.0  # outside
    res = capacity_margin(W, lo, hi, P)
    assert res.status.tolist() == ["ok", "error", "error", "infeasible", "infeasible", "ok"]
    assert res.reason[1] == res.reason[2] == "non-finite wrench matrix or bounds"
    assert res.reason[3] == "empty tension interval for cable 1"
    assert np.isnan(res.gamma[[1, 2, 3]]).all()
    assert res.gamma[4] < 0 and res.reason[4] and not res.inside[4]
    assert res.reason[0] == "" and res.inside[0] and res.inside[5]
    for b in (0, 4, 5):  # good rows are unaffected by bad neighbours
        one = capacity_margin_point(W[b], lo[b], hi[b], P[b])
        assert res.gamma[b] == pytest.approx(one.gamma, abs=1e-12)
    P[0, 0] = np.nan
    assert capacity_margin(W, lo, hi, P).reason[0] == "non-finite required wrench"


def test_moment_scale_is_applied_before_distances():
    rng = np.random.default_rng(16)
    W = rng.normal(size=(4, 6, 8))
    lo, hi = np.zeros(8), np.full(8, 3.0)
    P = np.einsum("bij,bj->bi", W, rng.uniform(0, 3, (4, 8)))
    P[2:] += rng.normal(size=(2, 6)) * 3
    s = np.array([0.5, 2.0, 0.3, 1.7])
    res = capacity_margin(W, lo, hi, P, moment_scale=s)
    ref = capacity_margin(scale_moments(W, s, -2), lo, hi, scale_moments(P, s, -1))
    np.testing.assert_allclose(res.gamma, ref.gamma, atol=1e-12)
    for b in range(4):  # and equals qhull / BVLS in the scaled space
        Ws, ps = scale_moments(W[b], s[b], -2), scale_moments(P[b], s[b], -1)
        if res.inside[b]:
            assert res.gamma[b] == pytest.approx(_qhull_margin(Ws, lo, hi, ps), abs=1e-9)
        else:
            assert res.gamma[b] == pytest.approx(-_bvls_distance(Ws, lo, hi, ps), abs=1e-9)
    bad = capacity_margin(W, lo, hi, P, moment_scale=np.array([1.0, 0.0, 1.0, np.nan]))
    assert bad.status[[1, 3]].tolist() == ["error", "error"]


def test_batch_across_chunks_matches_single_designs():
    rng = np.random.default_rng(17)
    B = 700  # several chunks for d = 6, m = 8
    W = rng.normal(size=(B, 6, 8))
    lo = rng.uniform(0, 1, (B, 8))
    hi = lo + rng.uniform(0.5, 2, (B, 8))
    P = np.einsum("bij,bj->bi", W, rng.uniform(lo, hi))
    P[::7] += rng.normal(size=P[::7].shape) * 3
    res = capacity_margin(W, lo, hi, P)
    for b in range(0, B, 23):
        one = capacity_margin_point(W[b], lo[b], hi[b], P[b])
        assert one.gamma == pytest.approx(res.gamma[b], abs=1e-12)
        assert (one.facet, one.vertex, one.status) == (res.facet[b], res.vertex[b], res.status[b])


def test_inside_designs_never_reach_the_qp(monkeypatch):
    def boom(*args, **kwargs):
        raise AssertionError("QP called for an inside design")

    monkeypatch.setattr(margin_mod, "distance_to_zonotope", boom)
    rng = np.random.default_rng(18)
    W = rng.normal(size=(200, 6, 7))
    lo, hi = np.zeros(7), np.ones(7)
    P = np.einsum("bij,bj->bi", W, rng.uniform(0.2, 0.8, (200, 7)))
    res = margin_mod.capacity_margin(W, lo, hi, P)
    assert res.inside.all()


def test_point_wrapper_returns_scalars():
    W, lo, hi = _acts(50.0)
    res = capacity_margin_point(W[0], lo[0], hi[0], [0.0, 0.0, 9.81])
    assert isinstance(res.gamma, float) and isinstance(res.status, str)
    assert res.gamma == pytest.approx(4.412431761698, abs=1e-9)
    assert res.inside and res.vertex == 0 and res.facet >= 0


def _near_parallel(seed, d, m, sep):
    rng = np.random.default_rng(seed)
    W = rng.normal(size=(d, m))
    W[:, 1] = W[:, 0] + sep * rng.normal(size=d)  # a thin facet pair
    lo = rng.uniform(0, 1, m)
    hi = lo + rng.uniform(0.2, 2, m)
    return rng, W, lo, hi


@pytest.mark.parametrize("sep", [1e-3, 1e-5, 1e-7])
def test_near_parallel_generators_fall_back_and_stay_exact(sep):
    # ill-conditioned W defeats FISTA + normal equations; Clarabel and then the active-set
    # method must still deliver the distance to 1e-9 with a certificate
    for seed in range(6):
        rng, W, lo, hi = _near_parallel(seed, 6 if seed % 2 else 3, 6, sep)
        d = W.shape[0]
        P = rng.uniform(lo, hi, (4, 6)) @ W.T + rng.normal(size=(4, d)) * 0.05
        res = distance_to_zonotope(np.repeat(W[None], 4, 0), lo, hi, P)
        assert res.converged.all()
        for k, p in enumerate(P):
            assert res.distance[k] == pytest.approx(_bvls_distance(W, lo, hi, p), abs=1e-9)
            assert res.gap[k] <= 1e-9


def test_active_set_method_from_bad_starts():
    for seed in range(10):
        rng, W, lo, hi = _near_parallel(seed, 3 + 3 * (seed % 2), 7, 10.0 ** -(seed % 5))
        p = rng.uniform(lo, hi) @ W.T + rng.normal(size=W.shape[0])
        for start in (lo.copy(), hi.copy(), 0.5 * (lo + hi)):
            t = margin_mod._active_set(W, lo, hi, p, start)
            U, L = kkt_gap(W, lo, hi, p, t)
            assert U[0] == pytest.approx(_bvls_distance(W, lo, hi, p), abs=1e-9)
            assert min(U[0], U[0] - L[0]) <= 1e-9  # in W_a, or KKT certified
            _assert_kkt(W, lo, hi, p, t)


@SETTINGS
@given(
    dm=st.sampled_from(DM),
    seed=st.integers(0, 2**32 - 1),
    pinned=st.booleans(),
    far=st.floats(0.1, 30.0),
)
def test_compiled_bvls_is_certified_and_matches_enumeration_and_scipy(dm, seed, pinned, far):
    """box_ls_active_set: a feasible minimiser, certified bounds that bracket the exact
    distance (face enumeration), and U = L (or U = 0 inside W_a) on
    well-conditioned problems."""
    from vacts_design.kernels.box_ls import box_ls_active_set, box_ls_enumerate

    d, m = dm
    rng = np.random.default_rng(seed)
    B = 6
    W = rng.normal(size=(B, d, m))
    lo = rng.uniform(0.0, 1.0, (B, m))
    hi = lo + rng.uniform(0.1, 2.0, (B, m))
    if pinned:
        hi[:, 0] = lo[:, 0]  # a cable with lo = hi never moves
    P = np.einsum("bij,bj->bi", W, rng.uniform(lo, hi)) + far * rng.normal(size=(B, d))
    t, U, L = np.empty((B, m)), np.empty(B), np.empty(B)
    box_ls_active_set(W, lo, hi, P, t, U, L)
    assert np.all(t >= lo) and np.all(t <= hi)
    Uk, _ = kkt_gap(W, lo, hi, P, t)
    np.testing.assert_allclose(U, Uk, rtol=1e-12, atol=1e-12)
    te = np.empty((B, m))
    box_ls_enumerate(W, lo, hi, P, te)  # 3^m faces: exact
    exact = np.linalg.norm(np.einsum("bij,bj->bi", W, te) - P, axis=-1)
    scale = 1.0 + np.linalg.norm(P, axis=-1)
    assert np.all(L <= exact + 1e-9 * scale) and np.all(exact <= U + 1e-9 * scale)
    # certified: the bounds meet, or the point is in W_a (U = 0, no separating direction)
    assert np.all((U - L <= 1e-9 * scale) | (U <= 1e-9 * scale))
    for b in range(B):
        _assert_kkt(W[b], lo[b], hi[b], P[b], t[b])
