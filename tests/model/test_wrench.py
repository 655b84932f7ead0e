"""Tests of vacts_design.model.wrench: W (eq. 16), the required wrench set and the zonotope W_a."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial import ConvexHull

from vacts_design.base.errors import ComputationError
from vacts_design.model.geometry import cable_direction, rot_z, rpy_matrix
from vacts_design.model.wrench import (
    corner_images,
    required_wrench_set,
    scale_moments,
    wrench_matrix,
    wrench_set_mesh,
    zonotope_vertices,
    zonotope_volume,
)

SETTINGS = settings(max_examples=25, deadline=None)


def _random_design(seed: int, d: int, m: int, lo_positive: bool = True):
    rng = np.random.default_rng(seed)
    W = rng.normal(size=(d, m))
    lo = rng.uniform(0.0, 2.0, m) if lo_positive else rng.uniform(-1.0, 1.0, m)
    hi = lo + rng.uniform(0.1, 3.0, m)
    return W, lo, hi


# --------------------------------------------------------------------------------------
# wrench_matrix (eq. 16)
# --------------------------------------------------------------------------------------
def test_wrench_matrix_point_mass_columns_are_world_cable_directions():
    rng = np.random.default_rng(0)
    B, m = 4, 3
    u = cable_direction(rng.uniform(-np.pi, np.pi, (B, m)), rng.uniform(0, 1.4, (B, m)))
    R = rpy_matrix(rng.uniform(-1, 1, (B, 3)))
    W = wrench_matrix(u, R_p=R)
    assert W.shape == (B, 3, m)
    for b, i in itertools.product(range(B), range(m)):
        np.testing.assert_allclose(W[b, :, i], R[b] @ u[b, i], atol=1e-15)
    np.testing.assert_allclose(wrench_matrix(u), np.swapaxes(u, 1, 2), atol=0)


def test_wrench_matrix_rigid_body_is_the_net_wrench_about_the_payload_origin():
    # W t = [Σ f_i ; Σ (R x_i) × f_i] with world forces f_i = t_i R u_i: moments taken with
    # world-frame lever arms, a different route from eq. (16)'s R (x_i × u_i).
    rng = np.random.default_rng(1)
    B, m = 5, 4
    u = cable_direction(rng.uniform(-np.pi, np.pi, (B, m)), rng.uniform(0, 1.4, (B, m)))
    x = rng.normal(size=(m, 3))  # shared attachments, broadcast over the batch
    R = rpy_matrix(rng.uniform(-1, 1, (B, 3)))
    t = rng.uniform(0, 5, (B, m))
    W = wrench_matrix(u, attachments=x, R_p=R)
    assert W.shape == (B, 6, m)
    for b in range(B):
        f = t[b, :, None] * (R[b] @ u[b].T).T
        arms = (R[b] @ x.T).T
        expected = np.concatenate([f.sum(0), np.cross(arms, f).sum(0)])
        np.testing.assert_allclose(W[b] @ t[b], expected, atol=1e-12)


def test_wrench_matrix_rejects_bad_shapes():
    with pytest.raises(ValueError):
        wrench_matrix(np.zeros((2, 3, 2)))


# --------------------------------------------------------------------------------------
# required wrench set (eq. 17 at rest)
# --------------------------------------------------------------------------------------
def test_required_wrench_point_mass_balances_gravity():
    w = required_wrench_set([1.0, 2.5], gravity=9.81)
    assert w.shape == (2, 1, 3)
    np.testing.assert_allclose(w[:, 0], [[0, 0, 9.81], [0, 0, 2.5 * 9.81]], atol=1e-15)
    assert required_wrench_set(1.0).shape == (1, 1, 3)


def test_required_wrench_rigid_body_moment_by_hand():
    # x_C = [0.1, 0, 0], m = 2: gravity moment (R x_C) × m g = [0, 1.962, 0] for R = I and
    # [-1.962, 0, 0] after a 90° yaw (R x_C = [0, 0.1, 0]); the cables must cancel it.
    w = required_wrench_set(2.0, com=[0.1, 0, 0], dim=6)
    np.testing.assert_allclose(w[0, 0], [0, 0, 19.62, 0, -1.962, 0], atol=1e-14)
    w = required_wrench_set(2.0, com=[0.1, 0, 0], R_p=rot_z(np.pi / 2), dim=6)
    np.testing.assert_allclose(w[0, 0], [0, 0, 19.62, 1.962, 0, 0], atol=1e-14)


def test_required_wrench_external_box_and_vertices():
    box = np.array([[-1.0, 1.0], [0.0, 0.0], [-2.0, 0.5]])
    w = required_wrench_set(1.0, external=box)
    assert w.shape == (1, 4, 3)  # the fixed row does not double the vertices
    expected = {(-fx, 0.0, 9.81 - fz) for fx in (-1.0, 1.0) for fz in (-2.0, 0.5)}
    assert {tuple(np.round(v, 12)) for v in w[0]} == expected
    verts = np.array([[1.0, 0, 0], [0, 2.0, 0]])
    w = required_wrench_set(np.array([1.0, 2.0]), external=verts)
    assert w.shape == (2, 2, 3)
    np.testing.assert_allclose(w[1], [[-1.0, 0, 19.62], [0, -2.0, 19.62]], atol=1e-14)
    batched_box = np.stack([box, 2 * box])
    w = required_wrench_set(1.0, external=batched_box)
    assert w.shape == (2, 4, 3)
    np.testing.assert_allclose(w[1, :, 0], 2 * w[0, :, 0], atol=1e-14)
    with pytest.raises(ValueError):
        required_wrench_set(1.0, external=np.array([[1.0, -1.0], [0, 0], [0, 0]]))
    with pytest.raises(ValueError):
        required_wrench_set(1.0, dim=4)


def test_scale_moments():
    x = np.arange(12.0).reshape(2, 6)
    y = scale_moments(x, np.array([2.0, 4.0]), axis=-1)
    np.testing.assert_allclose(y[:, :3], x[:, :3])
    np.testing.assert_allclose(y[0, 3:], x[0, 3:] / 2)
    np.testing.assert_allclose(y[1, 3:], x[1, 3:] / 4)
    W = np.ones((3, 6, 4))
    Ws = scale_moments(W, 0.5, axis=-2)
    assert np.all(Ws[:, 3:] == 2.0) and np.all(Ws[:, :3] == 1.0)
    assert np.all(W == 1.0)  # a copy
    np.testing.assert_array_equal(scale_moments(np.ones((2, 3)), 7.0), np.ones((2, 3)))


# --------------------------------------------------------------------------------------
# the zonotope
# --------------------------------------------------------------------------------------
@SETTINGS
@given(
    seed=st.integers(0, 2**32 - 1),
    dm=st.sampled_from([(3, 3), (3, 4), (3, 6), (3, 8), (6, 6), (6, 7), (6, 8), (4, 6)]),
    lo_positive=st.booleans(),
)
def test_volume_matches_qhull(seed, dm, lo_positive):
    d, m = dm
    W, lo, hi = _random_design(seed, d, m, lo_positive)
    expected = ConvexHull(corner_images(W, lo, hi)).volume
    vol = zonotope_volume(W[None], lo[None], hi[None])
    assert vol.shape == (1,)
    assert vol[0] == pytest.approx(expected, rel=1e-9)


def test_volume_batched_and_edge_cases():
    rng = np.random.default_rng(3)
    W = rng.normal(size=(7, 3, 5))
    lo = rng.uniform(0, 1, (7, 5))
    hi = lo + rng.uniform(0, 2, (7, 5))
    vol = zonotope_volume(W, lo, hi)
    for b in range(7):
        assert vol[b] == pytest.approx(ConvexHull(corner_images(W[b], lo[b], hi[b])).volume)
    assert zonotope_volume(W[:, :, :2], lo[:, :2], hi[:, :2]).tolist() == [0.0] * 7  # m < d
    hi_empty = hi.copy()
    hi_empty[0, 1] = lo[0, 1] - 1.0
    assert zonotope_volume(W, lo, hi_empty)[0] == 0.0
    # |det| of a parallelepiped
    assert zonotope_volume(np.diag([1.0, 2.0, 3.0]), 0.0, 1.0)[0] == pytest.approx(6.0)


@SETTINGS
@given(seed=st.integers(0, 2**32 - 1), m=st.integers(3, 7))
def test_zonotope_vertices_are_the_hull_vertices(seed, m):
    W, lo, hi = _random_design(seed, 3, m)
    pts = corner_images(W, lo, hi)
    verts = zonotope_vertices(W, lo, hi)
    expected = pts[ConvexHull(pts).vertices]
    key = lambda a: sorted(map(tuple, np.round(a, 9)))  # noqa: E731
    assert key(verts) == key(expected)
    # in 3-D, m generators in general position give 2 Σ_{i<3} C(m-1, i) = m² - m + 2 vertices
    assert len(verts) == m * (m - 1) + 2


def test_zonotope_vertices_of_a_flat_set():
    W = np.array([[1.0, 0.0, 1.0], [0.0, 1.0, 1.0], [0.0, 0.0, 0.0]])  # coplanar cables
    verts = zonotope_vertices(W, np.zeros(3), np.ones(3))
    assert len(verts) == 6  # a hexagon in the plane z = 0
    assert np.all(verts[:, 2] == 0.0)
    line = zonotope_vertices(np.array([[1.0, 2.0], [0, 0], [0, 0]]), [0, 0], [1, 1])
    assert sorted(line[:, 0].tolist()) == [0.0, 3.0]


@SETTINGS
@given(seed=st.integers(0, 2**32 - 1), m=st.integers(3, 8), d=st.sampled_from([3, 6]))
def test_mesh_is_watertight_with_corner_vertices(seed, m, d):
    W, lo, hi = _random_design(seed, d, m)
    mesh = wrench_set_mesh(W, lo, hi)
    assert mesh.is_watertight
    assert mesh.is_winding_consistent
    corners = corner_images(W[:3], lo, hi)
    dist = np.min(np.linalg.norm(mesh.vertices[:, None, :] - corners[None], axis=-1), axis=1)
    assert np.all(dist == 0.0)  # the very same points
    assert mesh.volume == pytest.approx(zonotope_volume(W[:3], lo, hi)[0], rel=1e-9)


def test_mesh_of_flat_set_raises():
    with pytest.raises(ComputationError):
        wrench_set_mesh(np.array([[1.0, 0.0, 1.0], [0.0, 1.0, 1.0], [0, 0, 0]]), 0.0, 1.0)
