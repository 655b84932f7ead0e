"""Wrench matrix (eq. 16), required wrench set (eq. 17) and the available wrench set W_a.

The available wrench set of a design with tension box ``lo ≤ t ≤ hi`` is the zonotope
``W_a = {W t : lo ≤ t ≤ hi} = W c + Σ_k [-r_k, r_k] w_k`` with centre ``c = (lo + hi)/2``
and half widths ``r = (hi - lo)/2`` (Sec. IV-A: "mapping tension space T to wrench space W").

Every batched function takes a leading design axis ``B``; ``W`` has shape ``(B, d, m)``
with ``d = 3`` (point mass: forces) or ``d = 6`` (rigid body: forces then moments about the
payload frame origin, world frame), bounds ``lo, hi`` have shape ``(B, m)`` (or ``(m,)``,
broadcast).  The per-design helpers (:func:`zonotope_vertices`, :func:`wrench_set_mesh`)
work on one ``(d, m)`` matrix.
"""

from __future__ import annotations

from functools import lru_cache
from itertools import combinations
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..base.errors import ComputationError

if TYPE_CHECKING:
    import trimesh

__all__ = [
    "corner_images",
    "required_wrench_set",
    "scale_moments",
    "wrench_matrix",
    "wrench_set_mesh",
    "zonotope_vertices",
    "zonotope_volume",
]

#: Largest number of cables for which the 2**m corner images are enumerated.
MAX_CORNER_CABLES = 20


def _is_identity(R: NDArray) -> bool:
    """``R`` is the identity for every design and stored once (a broadcast view)."""
    one = R.ndim == 2 or (R.shape[0] == 1 or R.strides[0] == 0)
    return bool(one and np.array_equal(R.reshape(-1, 3, 3)[0], np.eye(3)))


# --------------------------------------------------------------------------------------
# eq. (16): the wrench matrix
# --------------------------------------------------------------------------------------
def wrench_matrix(
    u: ArrayLike, attachments: ArrayLike | None = None, R_p: ArrayLike | None = None
) -> NDArray[np.float64]:
    """Wrench matrix ``W`` of eq. (16), batched over designs.

    Parameters
    ----------
    u : array_like, shape (B, m, 3)
        Unit cable directions ``ᵖu_i`` in the payload frame (payload towards multirotor).
    attachments : array_like, shape (B, m, 3) or (m, 3), optional
        Attachment points ``ᵖx_Bi`` in the payload frame.  ``None`` for a point-mass payload.
    R_p : array_like, shape (B, 3, 3) or (3, 3), optional
        Payload orientation ``⁰R_p`` (identity when omitted).

    Returns
    -------
    W : ndarray, shape (B, 3, m) for a point mass, (B, 6, m) for a rigid body
        Columns ``R_p u_i`` (point mass) or ``[R_p u_i; R_p (x_Bi × u_i)]`` (eq. 16).
    """
    u = np.asarray(u, dtype=float)
    if u.ndim == 2:
        u = u[None]
    if u.ndim != 3 or u.shape[-1] != 3:
        raise ValueError(f"u must have shape (B, m, 3), got {u.shape}")
    R = np.eye(3) if R_p is None else np.asarray(R_p, dtype=float)
    if R.shape[-2:] != (3, 3):
        raise ValueError(f"R_p must have shape (B, 3, 3) or (3, 3), got {R.shape}")
    if _is_identity(R):
        forces = np.swapaxes(u, -1, -2)  # (B, 3, m): columns u_k
    else:
        forces = np.einsum("...ij,...kj->...ik", R, u)  # (B, 3, m): columns R_p u_k
    if attachments is None:
        return np.ascontiguousarray(forces)
    x = np.asarray(attachments, dtype=float)
    if x.shape[-1] != 3:
        raise ValueError(f"attachments must have shape (B, m, 3), got {x.shape}")
    moments = np.cross(x, u)
    moments = (
        np.swapaxes(moments, -1, -2)
        if _is_identity(R)
        else np.einsum("...ij,...kj->...ik", R, moments)
    )
    forces, moments = np.broadcast_arrays(forces, moments)
    return np.concatenate([forces, moments], axis=-2)


# --------------------------------------------------------------------------------------
# eq. (17): the wrench the cables must produce
# --------------------------------------------------------------------------------------
def _external_vertices(external: ArrayLike | None, dim: int) -> NDArray[np.float64]:
    """Vertices ``(B or 1, V, dim)`` of the external wrench set (see required_wrench_set)."""
    if external is None:
        return np.zeros((1, 1, dim))
    e = np.asarray(external, dtype=float)
    if e.ndim not in (2, 3):
        raise ValueError(f"external must have 2 or 3 dimensions, got shape {e.shape}")
    if e.shape[-1] == 2 and e.shape[-2] == dim:  # box (…, d, 2) of [lo, hi] rows
        if e.ndim == 2:
            e = e[None]
        lo, hi = e[..., 0], e[..., 1]
        if np.any(lo > hi):
            raise ValueError("external box: a row has lo > hi")
        varying = np.flatnonzero(np.any(lo != hi, axis=0))  # fixed rows give one value
        nv = len(varying)
        bits = (np.arange(2**nv)[:, None] >> np.arange(nv)[None, :]) & 1  # (V, nv)
        verts = np.repeat(lo[:, None, :], 2**nv, axis=1)  # (B, V, d)
        sel = np.where(bits[None].astype(bool), hi[:, None, varying], lo[:, None, varying])
        verts[:, :, varying] = sel
        return verts
    if e.shape[-1] == dim:  # vertex array (…, V, d)
        return e if e.ndim == 3 else e[None]
    raise ValueError(
        f"external must be a box ({dim}, 2) or vertices (V, {dim}) (optionally batched), "
        f"got shape {e.shape}"
    )


def required_wrench_set(
    mass: ArrayLike,
    gravity: float = 9.81,
    com: ArrayLike | None = None,
    R_p: ArrayLike | None = None,
    external: ArrayLike | None = None,
    dim: int = 3,
) -> NDArray[np.float64]:
    """Vertices of the wrench set the cables must produce (eqs. 12-13, 17 at rest).

    ``w_req = -[m_p g; (R_p x_C) × m_p g] - w_e`` with ``g = [0, 0, -gravity]``, for every
    vertex ``w_e`` of the external (disturbance) wrench set.

    Parameters
    ----------
    mass : array_like, shape () or (B,)
        Payload mass ``m_p`` (kg).
    gravity : float
        Magnitude of the gravitational acceleration (m/s²).
    com : array_like, shape (3,) or (B, 3), optional
        Payload centre of mass ``ᵖx_C`` in the payload frame (rigid body only; the moment is
        not part of a point-mass wrench, so ``com`` is ignored when ``dim == 3``).
    R_p : array_like, shape (3, 3) or (B, 3, 3), optional
        Payload orientation ``⁰R_p`` (identity when omitted).
    external : array_like, optional
        External wrench set ``w_e`` (world frame, N and N·m): ``None`` (no disturbance,
        V = 1), a box of ``[lo, hi]`` rows of shape ``(dim, 2)`` or ``(B, dim, 2)``
        (``2**k`` vertices, ``k`` = number of rows with ``lo != hi`` somewhere in the
        batch), or a vertex array ``(V, dim)`` or ``(B, V, dim)``.  The last axis tells
        them apart (2 for a box, ``dim`` for vertices).
    dim : {3, 6}
        Wrench dimension (3: point mass, 6: rigid body).

    Returns
    -------
    ndarray, shape (B, V, dim)
        ``B`` is the broadcast batch size of the inputs (1 when none is batched).
    """
    if dim not in (3, 6):
        raise ValueError(f"dim must be 3 or 6, got {dim}")
    mass = np.asarray(mass, dtype=float)
    if mass.ndim > 1:
        raise ValueError(f"mass must be a scalar or shape (B,), got {mass.shape}")
    g = np.array([0.0, 0.0, -float(gravity)])
    weight = mass.reshape(-1, 1) * g  # (B or 1, 3): m_p g
    w = -weight
    if dim == 6:
        xc = np.zeros(3) if com is None else np.asarray(com, dtype=float)
        R = np.eye(3) if R_p is None else np.asarray(R_p, dtype=float)
        xc_world = np.einsum("...ij,...j->...i", R, xc).reshape(-1, 3)
        moment = -np.cross(xc_world, weight)
        w, moment = np.broadcast_arrays(w, moment)
        w = np.concatenate([w, moment], axis=-1)
    verts = _external_vertices(external, dim)
    return np.ascontiguousarray(w[:, None, :] - verts) + 0.0  # + 0.0: no signed zeros


def scale_moments(x: ArrayLike, moment_scale: ArrayLike, axis: int = -1) -> NDArray[np.float64]:
    """Divide the moment rows (indices 3-5 along ``axis``) by a characteristic length.

    After scaling, 6-D distances are in N (SPEC §1); a 3-D (force-only) array is returned
    unchanged (as a copy).

    Parameters
    ----------
    x : array_like
        Wrenches or wrench matrices; ``x.shape[axis]`` is 3 or 6.
    moment_scale : array_like
        Characteristic length (m), > 0: a scalar or an array matching the leading axes of
        ``x`` (e.g. ``(B,)`` for ``x`` of shape ``(B, 6, m)``).
    axis : int
        Axis holding the wrench components (``-2`` for ``W``, ``-1`` for wrench vectors).

    Returns
    -------
    ndarray
        Scaled copy of ``x``.
    """
    out = np.array(x, dtype=float, copy=True)
    n = out.shape[axis]
    if n == 3:
        return out
    if n != 6:
        raise ValueError(f"axis {axis} must have length 3 or 6, got {n}")
    s = np.asarray(moment_scale, dtype=float)
    s = s.reshape(s.shape + (1,) * (out.ndim - s.ndim))
    index: list[slice] = [slice(None)] * out.ndim
    index[axis] = slice(3, 6)
    out[tuple(index)] /= s
    return out


# --------------------------------------------------------------------------------------
# minors of W (shared with margin.py): Laplace recursion over column subsets
# --------------------------------------------------------------------------------------
@lru_cache(maxsize=128)
def _minor_plan(d: int, m: int, k_top: int) -> tuple:
    """Index tables computing all ``k_top × k_top`` minors of a ``(d, m)`` matrix.

    Level ``k`` holds the minors for every ``k``-subset of rows and a set of ``k``-subsets
    of columns; the top level has every ``k_top``-subset of columns.  A minor is expanded
    along its last (largest) column (Laplace):
    ``det W[R, C] = Σ_j (-1)^(j+k-1) W[R_j, max C] det W[R without R_j, C without max C]``.

    Returns ``(rows, cols, first, levels, size)``: the top-level row and column subsets
    (lexicographic), flat gather indices of level 1 into ``W.reshape(d*m, B)``, per level
    a list of ``(sign, index into W, index into the previous level)`` and the largest
    level size (number of minors).
    """
    cols: list[list[tuple[int, ...]]] = [[] for _ in range(k_top + 1)]
    cols[k_top] = list(combinations(range(m), k_top))
    for k in range(k_top, 1, -1):
        cols[k - 1] = sorted({c[:-1] for c in cols[k]})
    rows = [list(combinations(range(d), k)) for k in range(k_top + 1)]
    row_index = [{r: i for i, r in enumerate(rk)} for rk in rows]
    col_index = [{c: i for i, c in enumerate(ck)} for ck in cols]
    first = np.array([r[0] * m + c[0] for r in rows[1] for c in cols[1]], dtype=np.intp)
    size = len(first)
    levels = []
    for k in range(2, k_top + 1):
        n_prev = len(cols[k - 1])
        terms = []
        for j in range(k):
            iw = [r[j] * m + c[-1] for r in rows[k] for c in cols[k]]
            im = [
                row_index[k - 1][r[:j] + r[j + 1 :]] * n_prev + col_index[k - 1][c[:-1]]
                for r in rows[k]
                for c in cols[k]
            ]
            positive = (j + k - 1) % 2 == 0
            terms.append((positive, np.array(iw, dtype=np.intp), np.array(im, dtype=np.intp)))
        levels.append(terms)
        size = max(size, len(rows[k]) * len(cols[k]))
    top_cols = np.array(cols[k_top], dtype=np.intp).reshape(-1, k_top)
    return rows[k_top], top_cols, first, levels, size


def _minors_t(Wt: NDArray[np.float64], d: int, m: int, k_top: int) -> NDArray[np.float64]:
    """All ``k_top``-minors, batch-last layout.

    Parameters
    ----------
    Wt : ndarray, shape (d * m, n)
        ``W`` with the design axis last: ``Wt[i * m + k] = W[:, i, k]`` (contiguous rows make
        the gathers cheap).

    Returns
    -------
    ndarray, shape (C(d, k_top), C(m, k_top), n)
        Row subsets by column subsets, both lexicographic.
    """
    rows, cols, first, levels, _ = _minor_plan(d, m, k_top)
    n = Wt.shape[-1]
    if len(cols) == 0:
        return np.zeros((len(rows), 0, n))
    M = Wt[first]
    for terms in levels:
        acc = None
        for positive, iw, im in terms:
            term = Wt[iw]
            term *= M[im]
            if acc is None:
                acc = term if positive else np.negative(term, out=term)
            elif positive:
                acc += term
            else:
                acc -= term
        M = acc
    return M.reshape(len(rows), len(cols), n)


def _batch_last(W: NDArray[np.float64]) -> NDArray[np.float64]:
    """``(B, d, m)`` → ``(d * m, B)`` contiguous."""
    B, d, m = W.shape
    return np.ascontiguousarray(W.reshape(B, d * m).T)


def _minors(W: NDArray[np.float64], k_top: int) -> NDArray[np.float64]:
    """All ``k_top``-minors of ``W`` (B, d, m): shape ``(B, C(d, k_top), C(m, k_top))``."""
    _, d, m = W.shape
    return np.moveaxis(_minors_t(_batch_last(W), d, m, k_top), -1, 0)


def _as_batch(
    W: ArrayLike, lo: ArrayLike, hi: ArrayLike
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    W = np.asarray(W, dtype=float)
    if W.ndim == 2:
        W = W[None]
    if W.ndim != 3:
        raise ValueError(f"W must have shape (B, d, m), got {W.shape}")
    B, _, m = W.shape
    lo = np.broadcast_to(np.asarray(lo, dtype=float), (B, m))
    hi = np.broadcast_to(np.asarray(hi, dtype=float), (B, m))
    return W, lo, hi


# --------------------------------------------------------------------------------------
# the zonotope W_a
# --------------------------------------------------------------------------------------
def zonotope_volume(W: ArrayLike, lo: ArrayLike, hi: ArrayLike) -> NDArray[np.float64]:
    """Exact volume of the available wrench set ``{W t : lo ≤ t ≤ hi}``, batched.

    For a zonotope ``Σ_k [lo_k, hi_k] w_k`` in R^d the volume is
    ``Σ_{|S| = d} |det W_S| Π_{k∈S} (hi_k - lo_k)`` (sum over all d-subsets of generators).

    Parameters
    ----------
    W : array_like, shape (B, d, m) or (d, m)
        Wrench matrix (scale the moment rows first with :func:`scale_moments` to get N^6).
    lo, hi : array_like, shape (B, m) or (m,)
        Tension bounds.  A cable with ``hi < lo`` (empty tension set) gives volume 0.

    Returns
    -------
    ndarray, shape (B,)
        Volume (0 when ``m < d``).
    """
    W, lo, hi = _as_batch(W, lo, hi)
    B, d, m = W.shape
    if m < d:
        return np.zeros(B)
    width = hi - lo
    _, subsets, *_ = _minor_plan(d, m, d)
    dets = np.abs(_minors(W, d)[:, 0, :])  # (B, C(m, d)): |det W_S|
    vol = np.sum(dets * np.prod(width[:, subsets], axis=-1), axis=-1)
    return np.where(np.any(width < 0, axis=-1), 0.0, vol)


def corner_images(W: ArrayLike, lo: ArrayLike, hi: ArrayLike) -> NDArray[np.float64]:
    """The ``2**m`` images ``W t`` of the corners of the tension box of one design.

    Row ``j`` uses ``t_k = hi_k`` when bit ``k`` of ``j`` is set, ``lo_k`` otherwise.

    Returns
    -------
    ndarray, shape (2**m, d)
    """
    W = np.asarray(W, dtype=float)
    lo = np.asarray(lo, dtype=float)
    hi = np.asarray(hi, dtype=float)
    if W.ndim != 2:
        raise ValueError(f"W must have shape (d, m) (one design), got {W.shape}")
    m = W.shape[1]
    if m > MAX_CORNER_CABLES:
        raise ValueError(f"too many cables for corner enumeration: {m} > {MAX_CORNER_CABLES}")
    bits = ((np.arange(2**m)[:, None] >> np.arange(m)[None, :]) & 1).astype(bool)
    T = np.where(bits, hi, lo)
    return T @ W.T


def _hull_vertex_indices(points: NDArray[np.float64]) -> NDArray[np.intp]:
    """Indices of the convex-hull vertices of ``points``, also for a flat point set."""
    centred = points - points.mean(axis=0)
    _, s, vt = np.linalg.svd(centred, full_matrices=False)
    scale = max(s[0] if s.size else 0.0, np.finfo(float).tiny)
    rank = int(np.sum(s > 1e-10 * scale))
    if rank == 0 or s[0] == 0.0:
        return np.array([0], dtype=np.intp)
    coords = centred @ vt[:rank].T
    if rank == 1:
        return np.unique([np.argmin(coords[:, 0]), np.argmax(coords[:, 0])])
    from scipy.spatial import ConvexHull  # only the (one-design) vertex/mesh helpers need it

    return np.sort(ConvexHull(coords).vertices)


def zonotope_vertices(W: ArrayLike, lo: ArrayLike, hi: ArrayLike) -> NDArray[np.float64]:
    """Vertices of the available wrench set of one design.

    The ``2**m`` corner images (:func:`corner_images`) reduced to the vertices of their
    convex hull (``scipy.spatial.ConvexHull``; a flat set is handled in its affine hull).

    Parameters
    ----------
    W : array_like, shape (d, m)
    lo, hi : array_like, shape (m,)

    Returns
    -------
    ndarray, shape (n_vertices, d)
    """
    pts = corner_images(W, lo, hi)
    return pts[_hull_vertex_indices(pts)]


def wrench_set_mesh(W: ArrayLike, lo: ArrayLike, hi: ArrayLike) -> trimesh.Trimesh:
    """Closed triangle mesh (``trimesh.Trimesh``) of the available wrench set of one design.

    For ``d = 6`` the mesh is that of the force projection ``{W[:3] t}``.  The facets of the
    zonotope are triangulated; the mesh vertices are corner images.

    Parameters
    ----------
    W : array_like, shape (3, m) or (6, m)
    lo, hi : array_like, shape (m,)

    Returns
    -------
    trimesh.Trimesh
        Watertight, outward-oriented mesh.

    Raises
    ------
    ComputationError
        When the (force) set is flat (rank below 3): it has no volume mesh.
    """
    import trimesh

    W = np.asarray(W, dtype=float)
    if W.ndim != 2 or W.shape[0] not in (3, 6):
        raise ValueError(f"W must have shape (3, m) or (6, m), got {W.shape}")
    pts = corner_images(W[:3], lo, hi)
    if np.linalg.matrix_rank(pts - pts.mean(axis=0), tol=None) < 3:
        raise ComputationError("the wrench set is flat (rank < 3): no volume mesh")
    from scipy.spatial import ConvexHull

    hull = ConvexHull(pts)
    used = np.unique(hull.simplices)
    remap = np.full(len(pts), -1, dtype=np.intp)
    remap[used] = np.arange(len(used))
    faces = hull.simplices.copy()
    a, b, c = (pts[faces[:, i]] for i in range(3))
    flip = np.einsum("ij,ij->i", np.cross(b - a, c - a), hull.equations[:, :3]) < 0
    faces[flip] = faces[flip][:, ::-1]  # qhull's outward normals fix the winding
    return trimesh.Trimesh(vertices=pts[used], faces=remap[faces], process=False)
