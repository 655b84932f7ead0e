"""Capacity margin of a general (non-zonotope) available wrench set.

When a multirotor carries two cables (s_j = 2) its pair of tensions lies in a 2-D convex
set, so the tension space T is no longer a box and ``W_a = {W t : t ∈ T}`` is a general
polytope: the Minkowski sum of the images of every multirotor's tension set (SPEC §1) —
segments ``[lo_i w_i, hi_i w_i]`` for single cables, polygons for pairs.

Facets of a Minkowski sum are sums of faces of the parts sharing one outer normal, so every
facet normal is orthogonal to d−1 independent directions taken from the parts: nothing,
the direction of a segment, an edge of a polygon, or a polygon's whole plane.  This
*generalized hyperplane shifting* enumerates those candidate normals; the support function
is additive, ``h(n) = Σ_j max_{v ∈ P_j} n·v``, so γ inside is ``min_n h(n) − n·p`` exactly,
without qhull and its facet merging.  Outside, γ is minus the Euclidean distance, a QP over
one convex combination per part (Clarabel through qpsolvers).  One design at a time: this is
the general path.
"""

from __future__ import annotations

from itertools import product

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import ConvexHull, QhullError

__all__ = ["convex_polygon", "distance_to_sum", "polytope_margin"]

#: Relative tolerance under which a candidate normal is degenerate.
RTOL = 1e-10


def convex_polygon(points: NDArray) -> NDArray[np.float64]:
    """Vertices of the convex hull of 2-D points in counter-clockwise order (fewer if flat)."""
    pts = np.unique(np.asarray(points, dtype=float), axis=0)
    if len(pts) <= 2:
        return pts
    try:
        return pts[ConvexHull(pts).vertices]
    except (QhullError, ValueError):  # collinear: keep the two extreme points
        c = pts - pts.mean(axis=0)
        axis = np.linalg.svd(c)[2][0]
        s = c @ axis
        return pts[[np.argmin(s), np.argmax(s)]]


def _directions(part: NDArray) -> list[list[NDArray]]:
    """Direction options of one part (vertices in cyclic order): by dimension 0, 1, 2."""
    k = len(part)
    if k == 1:
        return [[]]
    if k == 2:
        return [[], [part[1] - part[0]]]
    edges = [part[(i + 1) % k] - part[i] for i in range(k)]
    options: list[list[NDArray]] = [[]]
    options += [[e] for e in edges]
    options.append([edges[0], edges[1]])  # the plane of the polygon
    return options


def _normal(dirs: list[NDArray], d: int) -> NDArray | None:
    A = np.array(dirs)
    if A.shape[0] != d - 1:
        return None
    _, s, vt = np.linalg.svd(A)
    scale = max(s[0], 1e-300)
    if s[-1] < RTOL * scale:
        return None
    return vt[-1]


def candidate_normals(parts: list[NDArray]) -> NDArray[np.float64]:
    """Unit normals (k, d) of every candidate facet of the Minkowski sum of ``parts``."""
    d = parts[0].shape[1]
    options = [_directions(p) for p in parts]
    normals = []
    for combo in product(*options):
        dirs = [v for group in combo for v in group]
        if len(dirs) != d - 1:
            continue
        n = _normal(dirs, d)
        if n is not None:
            normals.append(n)
    if not normals:
        return np.zeros((0, d))
    return np.array(normals)


def distance_to_sum(parts: list[NDArray], p: NDArray) -> float:
    """Euclidean distance from ``p`` to conv(P_1) + … + conv(P_k) (a QP, Clarabel)."""
    from qpsolvers import solve_qp
    from scipy import sparse

    V = np.concatenate(parts, axis=0)  # (K, d)
    K = len(V)
    P = sparse.csc_matrix(V @ V.T + 1e-12 * np.eye(K))
    q = -V @ p
    A = np.zeros((len(parts), K))
    start = 0
    for j, part in enumerate(parts):
        A[j, start : start + len(part)] = 1.0
        start += len(part)
    lam = solve_qp(
        P,
        q,
        A=sparse.csc_matrix(A),
        b=np.ones(len(parts)),
        lb=np.zeros(K),
        solver="clarabel",
        tol_gap_abs=1e-13,
        tol_gap_rel=1e-13,
        tol_feas=1e-13,
    )
    if lam is None:
        return float("nan")
    lam = np.clip(lam, 0.0, None)
    start = 0
    point = np.zeros(V.shape[1])
    for part in parts:
        w = lam[start : start + len(part)]
        point += (w / w.sum()) @ part
        start += len(part)
    return float(np.linalg.norm(point - p))


def polytope_margin(parts: list[NDArray], points: NDArray) -> tuple[float, bool, int, int]:
    """γ of the required wrench ``points`` (V, d) for W_a = Σ conv(parts).

    Parameters
    ----------
    parts : list of ndarray
        Vertices (k_j, d) of each summand; polygons with their vertices in cyclic order.
    points : ndarray, shape (V, d)

    Returns
    -------
    gamma, flat, facet, vertex
        γ (N), whether W_a has no interior (then γ ≤ 0), the index of the binding candidate
        normal (−1 outside or flat) and of the binding point.
    """
    P = np.atleast_2d(np.asarray(points, dtype=float))
    normals = candidate_normals(parts)
    flat = len(normals) == 0
    gammas = np.empty(len(P))
    facets = np.full(len(P), -1)
    if not flat:
        both = np.concatenate([normals, -normals])
        h = sum(np.max(part @ both.T, axis=0) for part in parts)  # support function
        slack = h[None, :] - P @ both.T  # (V, 2k): ≥ 0 inside
        for i in range(len(P)):
            f = int(np.argmin(slack[i]))
            if slack[i, f] >= 0:
                gammas[i], facets[i] = slack[i, f], f
            else:
                gammas[i] = -distance_to_sum(parts, P[i])
    else:
        for i in range(len(P)):
            gammas[i] = -distance_to_sum(parts, P[i])
    k = int(np.argmin(gammas))
    return float(gammas[k]), flat, int(facets[k]), k
