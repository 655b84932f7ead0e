"""Capacity margin γ of the available wrench set (Sec. IV-A; SPEC §1), batched over designs.

γ is the signed Euclidean distance from the required wrench to the boundary of the
available wrench set ``W_a = {W t : lo ≤ t ≤ hi}`` (a zonotope), minimised over the vertices
of the required wrench set:

* **inside** — the distance to the nearest facet.  The facets of a zonotope in R^d are
  spanned by (d-1)-subsets of generators (*hyperplane shifting*): for a subset S with unit
  normal ``n`` (the generalized cross product of ``W_S``) the two facets are
  ``±n·w ≤ h(±n)`` with the support function ``h(n) = Σ_k max(n·w_k lo_k, n·w_k hi_k)``;
  the distance of an interior point ``p`` to the boundary is ``min_S,± h(±n) ∓ n·p``.
  This is the fast path: array operations over the design axis, a Python loop only over
  the (d-1)-subsets through precomputed index tables.
* **outside** — ``-dist(p, W_a)``, the Euclidean distance, i.e. the value of the QP
  ``min ‖W t - p‖ s.t. lo ≤ t ≤ hi`` (not the largest facet violation, which is only a lower
  bound).  See :func:`distance_to_zonotope` for how this is solved exactly.
* **flat** (rank W < d: no facet normal spans the space) — W_a has no interior, so
  ``γ = 0`` when the point lies in W_a and ``-dist`` otherwise, never positive.

For d = 6 the moment rows of ``W`` and of the wrenches are divided by ``moment_scale`` (m)
before any distance, so γ is in N.

How the QP distance is made exact
---------------------------------
For a feasible ``t`` (inside the box) with residual ``r = W t - p`` the distance is bounded
above by ``U = ‖r‖``; with ``n = -r/‖r‖`` the separating-hyperplane (dual) bound
``L = n·p - h(n)`` bounds it below, because every point of W_a satisfies ``n·x ≤ h(n)``.
At the optimum ``L = U`` (projection theorem), and
``U - L = Σ_k (max(n·w_k lo_k, n·w_k hi_k) - n·w_k t_k) ≥ 0`` is exactly the violation of the
KKT conditions (each ``t_k`` must sit at the bound that the gradient ``Wᵀ r`` points away
from, or the gradient component must vanish).  Refinement stops when this certified gap
is at most ``tol · scale`` (``scale = max(1, ‖p‖, Σ_k ‖w_k‖ max(|lo_k|, |hi_k|))``,
``tol = 1e-12`` by default), well below 1e-9 N for wrench sets up to kN.  Candidates
come from

0. a compiled bounded-variable least squares (Stark-Parker active set, normal equations
   on each face; :mod:`vacts_design.kernels.box_ls`) for every design, then, for m ≤ 4 and the
   designs it has not certified, exact face enumeration (3^m faces, compiled) — between
   them the common case; the designs still not certified go on to
1. a batched accelerated projected gradient (FISTA with adaptive restart, step 1/λ_max(WᵀW))
   that identifies the active set, checked at a few iterations by exact *face Newton*
   steps: the least-squares problem on the free cables with the active ones fixed at their
   bounds (masked normal equations with a 1e-15 relative ridge, three passes, which also
   act as iterative refinement), each followed by a clip to the box;
2. for designs FISTA has not certified after ``max_iter`` iterations (degenerate or badly
   conditioned W): Clarabel through qpsolvers (gap and feasibility tolerances 1e-13 to
   1e-14) on ``min ½ tᵀ WᵀW t - pᵀW t`` (cables with ``lo = hi`` eliminated), its solution
   snapped to the bounds it is within ``s · (hi - lo)`` of, for ``s`` in
   ``0, 1e-9, 1e-7, 1e-5, 1e-3`` (guesses of the active set), each guess polished by the
   same face Newton steps;
3. if still not certified (nearly parallel generators make the normal equations useless):
   a primal active-set method (bounded least squares in the style of Lawson-Hanson /
   Stark-Parker, SVD least squares on each face, finite) started from the best candidate
   and from Clarabel's solution, certified with the face projection computed by SVD.

The certificate uses two dual directions: ``n = -r/‖r‖`` and ``n`` projected onto the
orthogonal complement of the free generators' span, which removes the first-order effect
of rounding in ``r`` when the point is very close to W_a.  ``capacity_margin`` also passes
the largest facet violation (a valid lower bound, exact when the nearest point lies inside
a facet).

The best upper and lower bounds over all candidates are kept.  A distance is *accepted*
when its certified error is ≤ ``max(1e-9 N, tol · scale)``; :func:`capacity_margin` still
reports a distance certified only to ≤ 1e-6 · scale (saying so in ``reason``) and gives
status 'error' beyond that.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from functools import lru_cache
from itertools import combinations
from typing import Generic, TypeAlias, TypeVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .wrench import _as_batch, _batch_last, _minor_plan, _minors_t, scale_moments

__all__ = [
    "DistanceResult",
    "MarginResult",
    "capacity_margin",
    "capacity_margin_point",
    "distance_to_zonotope",
    "facet_cables",
    "facet_normals",
    "facet_subsets",
    "fused_tables",
    "hyperplane_shifting",
    "kkt_gap",
]

#: Relative tolerance below which a generator subset is degenerate (no facet normal).
RTOL_DEGENERATE = 1e-10
#: Relative target of the QP certificate (duality gap / scale).
QP_TOL = 1e-12
#: Absolute acceptance tolerance of a QP distance (N).
QP_ACCEPT = 1e-9
#: Relative certified error (gap / scale) up to which capacity_margin still reports a
#: not-accepted distance, flagged in ``reason``; beyond it the design is an error.
LOOSE_TOL = 1e-6
#: Largest number of cables for which the outside distance is first tried by exact face
#: enumeration (3^m faces, compiled); larger systems start with FISTA.
ENUMERATE_MAX_CABLES = 4
#: Target number of float64 elements per chunk of the batched computations.
_CHUNK_ELEMENTS = 1 << 16

REASON_NONFINITE = "non-finite wrench matrix or bounds"
REASON_NONFINITE_WRENCH = "non-finite required wrench"
REASON_SCALE = "non-finite or non-positive moment_scale"
REASON_OUTSIDE = "required wrench outside the available wrench set"


# --------------------------------------------------------------------------------------
# generator subsets and facet normals
# --------------------------------------------------------------------------------------
@lru_cache(maxsize=128)
def facet_subsets(d: int, m: int) -> NDArray[np.intp]:
    """The (d-1)-subsets of cables spanning the candidate facets, shape ``(C(m, d-1), d-1)``.

    Subset ``f`` carries the facets ``2 f`` (normal ``+n_f``) and ``2 f + 1`` (``-n_f``).
    The array is cached per ``(d, m)`` and read-only.
    """
    if d < 2:
        raise ValueError(f"wrench dimension must be at least 2, got {d}")
    out = np.array(list(combinations(range(m), d - 1)), dtype=np.intp).reshape(-1, d - 1)
    out.flags.writeable = False
    return out


def facet_cables(d: int, m: int, index: ArrayLike) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """Decode facet indices (as in :attr:`MarginResult.facet`) into cables and normal sign.

    Parameters
    ----------
    d, m : int
        Wrench dimension and number of cables.
    index : array_like of int
        Facet indices ``2 f + s`` (``f`` the generator subset of :func:`facet_subsets`,
        ``s = 0`` for ``+n_f``, 1 for ``-n_f``); ``-1`` means "no facet".

    Returns
    -------
    cables : ndarray of int, shape index.shape + (d - 1,)
        The 0-based cable indices spanning the facet (``-1`` for index -1).
    sign : ndarray of int, shape index.shape
        +1 or -1: the facet is ``sign · n_f · w ≤ h(sign · n_f)``; 0 for index -1.
    """
    idx = np.asarray(index, dtype=np.intp)
    subsets = facet_subsets(d, m)
    if np.any(idx >= 2 * len(subsets)) or np.any(idx < -1):
        raise ValueError(f"facet index out of range for d={d}, m={m}")
    none = idx < 0
    f = np.where(none, 0, idx // 2)
    cables = subsets[f] if len(subsets) else np.zeros(idx.shape + (d - 1,), dtype=np.intp)
    cables = np.where(none[..., None], -1, cables)
    sign = np.where(none, 0, 1 - 2 * (idx % 2))
    return cables, sign


@lru_cache(maxsize=128)
def _normal_plan(d: int, m: int):
    """Cached index tables of the facet computation for ``(d, m)``.

    ``perm, sign``: row order and signs turning the (d-1)-minors into generalized cross
    products; ``subsets``: :func:`facet_subsets`; ``comp`` (nF, q): the cables outside each
    subset (q = m - d + 1); ``t_face, t_col``: for every d-subset T, the index of
    ``T \\ max T`` among the subsets and ``max T``; ``g_index, g_sign`` (nF, q): where
    ``n_f · w_k = g_sign · det W_T`` (T = S_f ∪ {k}) is found among the d-subsets.
    """
    rows, *_ = _minor_plan(d, m, d - 1)
    # rows are the (d-1)-subsets of range(d) in lexicographic order: subset j omits row d-1-j
    omitted = [next(i for i in range(d) if i not in r) for r in rows]
    perm = np.array([omitted.index(i) for i in range(d)], dtype=np.intp)
    sign = np.array([(-1.0) ** (i + d - 1) for i in range(d)])
    subsets = facet_subsets(d, m)
    sub_index = {tuple(S): f for f, S in enumerate(subsets.tolist())}
    dsets = list(combinations(range(m), d))
    d_index = {T: j for j, T in enumerate(dsets)}
    t_face = np.array([sub_index[T[:-1]] for T in dsets], dtype=np.intp)
    t_col = np.array([T[-1] for T in dsets], dtype=np.intp)
    q = max(m - d + 1, 0)
    comp = np.zeros((len(subsets), q), dtype=np.intp)
    g_index = np.zeros((len(subsets), q), dtype=np.intp)
    g_sign = np.zeros((len(subsets), q))
    for f, S in enumerate(subsets.tolist()):
        others = [k for k in range(m) if k not in S]
        for j, k in enumerate(others):
            comp[f, j] = k
            g_index[f, j] = d_index[tuple(sorted([*S, k]))]
            # det[W_S, w_k]: moving column k into sorted position passes the larger cables
            g_sign[f, j] = (-1.0) ** sum(s > k for s in S)
    return perm, sign, subsets, comp, t_face, t_col, g_index, g_sign


@lru_cache(maxsize=128)
def fused_tables(d: int, m: int) -> NDArray[np.int64]:
    """The tables of :func:`_normal_plan` and of the Laplace expansion
    (:func:`~vacts_design.model.wrench._minor_plan`) in one int64 array, read by the fused
    kernel (:mod:`vacts_design.kernels.fused`), which computes the facets of one design with
    them in the order the batched path does.

    Layout: a header ``[d, m, nF, q, nT, n1, nlev, msize]`` and the offsets of ``first``,
    the levels, ``perm``, ``sign`` (±1), ``subsets``, ``comp``, ``t_face``, ``t_col``,
    ``g_index``; each level is ``[k, n_k, positive_0..k-1]`` then, entry by entry, the
    ``(iw, im)`` of its k terms (the signs alternate: positive_j = positive_0 xor (j odd)).
    Cached and read-only.
    """
    perm, sign, subsets, comp, t_face, t_col, g_index, _ = _normal_plan(d, m)
    _, _, first, levels, size = _minor_plan(d, m, d - 1)
    lev: list[int] = []
    for k, terms in enumerate(levels, start=2):
        ne = len(terms[0][1])
        lev += [k, ne] + [int(positive) for positive, _, _ in terms]
        pairs = np.stack([np.stack([iw, im], axis=-1) for _, iw, im in terms], axis=1)
        lev += pairs.ravel().tolist()  # (entry, term, [iw, im]): an entry's terms together
    parts = [
        first,
        np.asarray(lev, dtype=np.int64),
        perm,
        np.rint(sign),
        subsets.ravel(),
        comp.ravel(),
        t_face,
        t_col,
        g_index.ravel(),
    ]
    q = comp.shape[1] if comp.ndim == 2 else 0
    head = [d, m, len(subsets), q, len(t_face), len(first), len(levels), size]
    offsets = []
    pos = len(head) + len(parts)
    for part in parts:
        offsets.append(pos)
        pos += len(part)
    out = np.concatenate(
        [np.asarray(head + offsets, dtype=np.int64)]
        + [np.asarray(part, dtype=np.int64) for part in parts]
    )
    out.flags.writeable = False
    return out


def _normals_t(Wt: NDArray[np.float64], d: int, m: int, rtol: float):
    """Batch-last facet normals: raw ``N`` (d, nF, n), norms, validity, column norms."""
    perm, sign, subsets, *_ = _normal_plan(d, m)
    N = _minors_t(Wt, d, m, d - 1)[perm]
    N *= sign[:, None, None]
    norm = np.sqrt(np.einsum("ifn,ifn->fn", N, N))
    W3 = Wt.reshape(d, m, -1)
    colnorm = np.sqrt(np.einsum("ikn,ikn->kn", W3, W3))
    bound = np.prod(colnorm[subsets], axis=1) if len(subsets) else np.zeros_like(norm)
    valid = norm > rtol * bound
    return N, norm, valid, colnorm


def facet_normals(
    W: ArrayLike, rtol: float = RTOL_DEGENERATE
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Unit facet normals of the zonotope ``{W t}`` for every (d-1)-subset of generators.

    For d = 3 the normalised cross products ``w_a × w_b`` of every generator pair; for
    d = 6 the normalised generalized cross products (signed 5×5 minors,
    ``n_i = (-1)^(i+d-1) det(W_S without row i)``, so that ``n·x = det[W_S, x]``) of every
    5-subset; any d ≥ 2 works.  Subsets follow :func:`facet_subsets`; the index tables
    are computed once per ``(d, m)`` and cached.

    Parameters
    ----------
    W : array_like, shape (B, d, m) or (d, m)
        Wrench matrix (eq. 16), moment rows already scaled for d = 6.
    rtol : float
        A subset is degenerate (no normal) when ``‖n_S‖ ≤ rtol · Π_{k∈S} ‖w_k‖`` (the
        Hadamard bound), i.e. its generators are (nearly) linearly dependent.

    Returns
    -------
    normals : ndarray, shape (B, C(m, d-1), d)
        Unit normals (zero rows where degenerate).
    valid : ndarray of bool, shape (B, C(m, d-1))
    """
    W = np.asarray(W, dtype=float)
    if W.ndim == 2:
        W = W[None]
    _, d, m = W.shape
    N, norm, valid, _ = _normals_t(_batch_last(W), d, m, rtol)
    unit = N * np.where(valid, 1.0 / np.where(valid, norm, 1.0), 0.0)[None]
    return np.ascontiguousarray(np.moveaxis(unit, (0, 1, 2), (2, 1, 0))), valid.T.copy()


def hyperplane_shifting(
    W: ArrayLike, lo: ArrayLike, hi: ArrayLike, rtol: float = RTOL_DEGENERATE
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]]:
    """Facets ``A w ≤ b`` of the available wrench set by hyperplane shifting (Sec. IV-A).

    Every valid normal ``n_f`` gives the two facets ``2 f: n·w ≤ h(n)`` and
    ``2 f + 1: -n·w ≤ h(-n)`` with ``h(n) = Σ_k max(n·w_k lo_k, n·w_k hi_k)`` (the support
    function of the zonotope, correct for any ``lo ≤ hi``, including ``lo > 0``).

    Parameters
    ----------
    W : array_like, shape (B, d, m) or (d, m)
    lo, hi : array_like, shape (B, m) or (m,)
    rtol : float
        Degeneracy tolerance of :func:`facet_normals`.

    Returns
    -------
    A : ndarray, shape (B, 2 nF, d)
        Unit outward normals (zero rows for degenerate subsets).
    b : ndarray, shape (B, 2 nF)
        Offsets ``h``; ``+inf`` for degenerate subsets (the constraint is vacuous).
    valid : ndarray of bool, shape (B, 2 nF)
    """
    W, lo, hi = _as_batch(W, lo, hi)
    N, valid = facet_normals(W, rtol)
    G = N @ W  # (B, nF, m): n_f · w_k
    h_plus = np.sum(np.maximum(G * lo[:, None, :], G * hi[:, None, :]), axis=-1)
    h_minus = -np.sum(np.minimum(G * lo[:, None, :], G * hi[:, None, :]), axis=-1)
    B, nF, d = N.shape
    A = np.stack([N, -N], axis=2).reshape(B, 2 * nF, d)
    b = np.stack([h_plus, h_minus], axis=2).reshape(B, 2 * nF)
    v2 = np.repeat(valid, 2, axis=1)
    b[~v2] = np.inf
    return A, b, v2


# --------------------------------------------------------------------------------------
# QP path: exact Euclidean distance to the zonotope
# --------------------------------------------------------------------------------------
@dataclass(frozen=True)
class DistanceResult:
    """Euclidean distances from points to zonotopes (see :func:`distance_to_zonotope`).

    Attributes
    ----------
    distance : ndarray, shape (B,)
        ``‖W t - p‖`` at the returned ``t`` (an upper bound of the true distance).
    t : ndarray, shape (B, m)
        A minimiser, inside the box ``lo ≤ t ≤ hi``; ``W t`` is the nearest point.
    gap : ndarray, shape (B,)
        Certified error: the true distance lies in ``[distance - gap, distance]``.
    atol : ndarray, shape (B,)
        Target tolerance ``tol · scale`` (the solver stops refining below it; distances
        below it mean "the point is in W_a").
    accept : ndarray, shape (B,)
        Acceptance tolerance ``max(accept, atol)``.
    converged : ndarray of bool, shape (B,)
        ``gap ≤ accept`` or ``distance ≤ accept``.
    method : ndarray of str (object), shape (B,)
        What produced the accepted candidate: ``'bvls'`` (the compiled active set),
        ``'enumeration'``, ``'fista+newton'``, ``'clarabel+newton'``,
        ``'active-set'``, ``'closed-form'`` (no free cable) or ``'failed'``.
    """

    distance: NDArray[np.float64]
    t: NDArray[np.float64]
    gap: NDArray[np.float64]
    atol: NDArray[np.float64]
    accept: NDArray[np.float64]
    converged: NDArray[np.bool_]
    method: NDArray[np.object_]


def kkt_gap(
    W: ArrayLike, lo: ArrayLike, hi: ArrayLike, p: ArrayLike, t: ArrayLike
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Upper and lower bounds of ``dist(p, {W t : lo ≤ t ≤ hi})`` certified by a feasible ``t``.

    ``U = ‖W t - p‖``; ``L = n·p - h(n)`` with ``n = -(W t - p)/U`` (separating hyperplane).
    ``U - L ≥ 0`` vanishes exactly when ``t`` satisfies the KKT conditions of the
    projection QP (see the module docstring).  ``t`` must be inside the box.

    Returns
    -------
    U, L : ndarray, shape (B,)
        ``L = -inf`` where ``U = 0`` (no direction; the point is in the set).
    """
    W, lo, hi = _as_batch(W, lo, hi)
    p = np.broadcast_to(np.asarray(p, dtype=float), W.shape[:2])
    t = np.broadcast_to(np.asarray(t, dtype=float), lo.shape)
    return _bounds(W, lo, hi, p, t)


def _masked_solve(Q, free, rhs):
    """Solve ``Q_FF x_F = rhs_F`` (x = 0 off F) for every design, batched.

    A 1e-15 relative ridge keeps rank-deficient free sets solvable (the minimum-norm-like
    solution); results are always judged by the certificate, never trusted blindly.
    """
    m = Q.shape[-1]
    eye = np.eye(m)
    f = free.astype(float)
    ridge = 1e-15 * np.maximum(np.trace(Q, axis1=1, axis2=2), 1e-300)
    M = Q * f[:, :, None] * f[:, None, :] + eye * ((1.0 - f) + ridge[:, None] * f)[:, None, :]
    b = rhs * f
    try:
        x = np.linalg.solve(M, b[..., None])[..., 0]
    except np.linalg.LinAlgError:
        x = np.stack([np.linalg.lstsq(Mi, bi, rcond=None)[0] for Mi, bi in zip(M, b, strict=True)])
    return x * f


def _lower(W, lo, hi, p, n):
    """Separating-hyperplane lower bound ``n·p - h(n)`` for unit ``n`` (``-inf`` if n = 0)."""
    norm = np.linalg.norm(n, axis=-1)
    ok = norm > 0.5
    n = n / np.where(ok, norm, 1.0)[:, None]
    g = np.einsum("bi,bij->bj", n, W)
    h = np.sum(np.maximum(g * lo, g * hi), axis=-1)
    return np.where(ok, np.einsum("bi,bi->b", n, p) - h, -np.inf)


def _bounds(W, lo, hi, p, t, Q=None, exact=False):
    """Certified ``U ≥ dist ≥ L`` from a feasible ``t`` (see the module docstring).

    Two directions give lower bounds: ``n = -r/‖r‖`` and ``n`` projected onto the orthogonal
    complement of the span of the free generators (``lo < t_k < hi``).  At the optimum
    both equal the distance; the projection removes the rounding of ``r`` within the face,
    which otherwise costs ``(facet size) · eps · scale / ‖r‖`` for points very close to W_a.
    The projection solves the masked normal equations, or with ``exact`` uses an SVD of the
    free generators (a loop over designs; ill-conditioned faces).
    """
    r = np.einsum("bij,bj->bi", W, t) - p
    U = np.linalg.norm(r, axis=-1)
    pos = U > 0
    n = -r / np.where(pos, U, 1.0)[:, None]
    L = _lower(W, lo, hi, p, n)
    free = (t > lo) & (t < hi)
    if exact:
        n2 = n.copy()
        for i in np.flatnonzero(np.any(free, axis=1) & pos):
            u, sv, _ = np.linalg.svd(W[i][:, free[i]], full_matrices=False)
            basis = u[:, sv > 1e-13 * sv[0]] if sv.size and sv[0] > 0 else u[:, :0]
            n2[i] = n[i] - basis @ (basis.T @ n[i])
        L = np.maximum(L, _lower(W, lo, hi, p, n2))
    elif np.any(free):
        if Q is None:
            Q = np.swapaxes(W, 1, 2) @ W
        s = _masked_solve(Q, free, np.einsum("bij,bi->bj", W, n))
        n2 = n - np.einsum("bij,bj->bi", W, s)
        L = np.maximum(L, _lower(W, lo, hi, p, n2))
    return U, np.where(pos, L, -np.inf)


def _face_newton(W, Q, lo, hi, p, t, steps=3):
    """Exact least-squares steps on the current face: fixed cables at their bounds."""
    for _ in range(steps):
        r = np.einsum("bij,bj->bi", W, t) - p
        g = np.einsum("bij,bi->bj", W, r)
        fixed = ((t <= lo) & (g > 0)) | ((t >= hi) & (g < 0)) | (hi <= lo)
        t = np.clip(t - _masked_solve(Q, ~fixed, g), lo, hi)
    return t


def _active_set(W, lo, hi, p, t0, max_iter=None):
    """Primal active-set method (bounded least squares, Lawson-Hanson/Stark-Parker style).

    One design, started from a feasible ``t0``: free cables solve the least-squares problem
    on the current face (SVD ``lstsq``, so ill-conditioned faces are handled to working
    accuracy); a step that leaves the box stops at the first bound, which joins the active
    set; at a face optimum the cable whose multiplier has the wrong sign is released.
    """
    m = W.shape[1]
    max_iter = 10 * m + 20 if max_iter is None else max_iter
    t = np.clip(t0, lo, hi).astype(float)
    pinned = hi <= lo
    state = np.zeros(m, dtype=np.int8)  # -1 at lo, +1 at hi, 0 free
    state[(t <= lo) | pinned] = -1
    state[(t >= hi) & ~pinned] = 1
    t[state == -1] = lo[state == -1]
    t[state == 1] = hi[state == 1]
    colnorm = np.linalg.norm(W, axis=0)
    for _ in range(max_iter):
        free = state == 0
        r = W @ t - p
        if np.any(free):
            delta = np.linalg.lstsq(W[:, free], -r, rcond=1e-13)[0]
            tf = t[free]
            target = tf + delta
            lof, hif = lo[free], hi[free]
            if np.any((target < lof) | (target > hif)):
                with np.errstate(divide="ignore", invalid="ignore"):
                    alpha = np.where(
                        delta > 0,
                        (hif - tf) / delta,
                        np.where(delta < 0, (lof - tf) / delta, np.inf),
                    )
                j = int(np.argmin(alpha))
                t[free] = np.clip(tf + np.clip(alpha[j], 0.0, 1.0) * delta, lof, hif)
                k = np.flatnonzero(free)[j]
                state[k] = 1 if delta[j] > 0 else -1
                t[k] = hi[k] if delta[j] > 0 else lo[k]
                continue
            t[free] = target
            r = W @ t - p
        g = W.T @ r
        wrong = np.where(state == -1, -g, np.where(state == 1, g, 0.0))
        wrong[pinned] = 0.0
        k = int(np.argmax(wrong))
        if wrong[k] <= 1e-13 * colnorm[k] * max(np.linalg.norm(r), 1e-300):
            break
        state[k] = 0
    return t


def _each(mask: NDArray[np.bool_]) -> NDArray[np.bool_]:
    """Per design (first axis): are all entries true?  One pass when they all are."""
    if mask.all():
        return np.ones(mask.shape[0], dtype=bool)
    return mask.reshape(mask.shape[0], -1).all(axis=1)  # type: ignore[return-value]  # numpy stubs: np.bool for any ndim; this is 2-d


def _objects(n: int, value: str) -> NDArray[np.object_]:
    """An object array of ``n`` references to ``value`` (np.full is 20x slower for objects)."""
    out = np.empty(n, dtype=object)
    out[:] = value
    return out


def _scale(W, lo, hi, p):
    big = np.maximum(np.abs(lo), np.abs(hi))
    colsq = W[:, 0] * W[:, 0]  # sums over the few rows: faster than a reduction over them
    for r in range(1, W.shape[1]):
        colsq += W[:, r] * W[:, r]
    s = (np.sqrt(colsq) * big).sum(axis=-1)
    psq = p[:, 0] * p[:, 0]
    for r in range(1, p.shape[1]):
        psq += p[:, r] * p[:, r]
    return np.maximum(np.maximum(1.0, np.sqrt(psq)), s)


class _Best:
    """Best certified bounds over several candidate minimisers.

    A later candidate replaces the stored one unless its distance is larger by more than
    ``tie = 1e-3 · atol`` (rounding level): later candidates are the polished ones, whose
    ``t`` is stationary to rounding, while a FISTA iterate can match the distance to
    second order with a ``t`` that is only first-order accurate.
    """

    def __init__(self, B, m, atol):
        self.U = np.full(B, np.inf)
        self.L = np.full(B, -np.inf)
        self.t = np.full((B, m), np.nan)
        self.tie = 1e-3 * atol

    def update(self, idx, W, lo, hi, p, t, Q=None, exact=False):
        U, L = _bounds(W, lo, hi, p, t, Q, exact=exact)
        self.record(idx, t, U, L)

    def record(self, idx, t, U, L):
        """Keep the candidates ``t`` with their certified bounds ``U, L`` (``idx``: indices,
        or ``slice(None)`` for every design)."""
        if isinstance(idx, slice):
            better = U <= self.U + self.tie
            self.U[better] = U[better]
            self.t[better] = t[better]
            np.maximum(self.L, L, out=self.L)
            return
        better = U <= self.U[idx] + self.tie[idx]
        self.U[idx[better]] = U[better]
        self.t[idx[better]] = t[better]
        self.L[idx] = np.maximum(self.L[idx], L)


def _fista(W, lo, hi, p, atol, best, max_iter):
    """Batched FISTA with adaptive restart + face Newton checks; returns certified mask."""
    B = W.shape[0]
    certified = np.zeros(B, dtype=bool)
    if B == 0:
        return certified
    Q = np.swapaxes(W, 1, 2) @ W
    c = np.einsum("bij,bi->bj", W, p)
    lip = np.linalg.eigvalsh(W @ np.swapaxes(W, 1, 2))[:, -1]
    step = 1.0 / np.maximum(lip, np.finfo(float).tiny)
    x = np.clip(0.5 * (lo + hi), lo, hi)
    y = x.copy()
    theta = np.ones(B)
    act = np.arange(B)
    checks = {5, 15, 30, 50, 80, 120}
    for it in range(1, max_iter + 1):
        g = np.einsum("bij,bj->bi", Q[act], y) - c[act]
        x_new = np.clip(y - g * step[act, None], lo[act], hi[act])
        theta_new = 0.5 * (1.0 + np.sqrt(1.0 + 4.0 * theta**2))
        restart = np.einsum("bi,bi->b", y - x_new, x_new - x) > 0
        y = x_new + ((theta - 1.0) / theta_new)[:, None] * (x_new - x)
        y[restart] = x_new[restart]
        theta = np.where(restart, 1.0, theta_new)
        x = x_new
        if it in checks or it % 100 == 0 or it == max_iter:
            Wa, Qa, loa, hia, pa = W[act], Q[act], lo[act], hi[act], p[act]
            best.update(act, Wa, loa, hia, pa, x, Qa)
            tn = _face_newton(Wa, Qa, loa, hia, pa, x)
            best.update(act, Wa, loa, hia, pa, tn, Qa)
            ok = (best.U[act] - best.L[act] <= atol[act]) | (best.U[act] <= atol[act])
            certified[act[ok]] = True
            keep = ~ok
            act, x, y, theta = act[keep], x[keep], y[keep], theta[keep]
            if len(act) == 0:
                break
    return certified


_CLARABEL_SETTINGS = {
    "tol_gap_abs": 1e-14,
    "tol_gap_rel": 1e-14,
    "tol_feas": 1e-13,
    "tol_ktratio": 1e-12,
    "max_iter": 400,
}


#: Relative distances to a bound at which a Clarabel solution is snapped before polishing.
_SNAP = (0.0, 1e-9, 1e-7, 1e-5, 1e-3)


def _clarabel(W, lo, hi, p):
    """Solve ``min ½‖W t - p‖²`` on the box with Clarabel (fixed cables eliminated)."""
    import qpsolvers

    fixed = hi <= lo
    t = np.where(fixed, lo, 0.5 * (lo + hi))
    if np.all(fixed):
        return t, True
    F = ~fixed
    Wf = W[:, F]
    pf = p - W[:, fixed] @ lo[fixed]
    P = Wf.T @ Wf
    q = -(Wf.T @ pf)
    problem = qpsolvers.Problem(P, q, lb=lo[F].copy(), ub=hi[F].copy())
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            sol = qpsolvers.solve_problem(problem, solver="clarabel", **_CLARABEL_SETTINGS)
        except Exception:  # solver build/panic: reported as not converged by the caller
            return t, False
    if sol.x is None or not np.all(np.isfinite(sol.x)):
        return t, False
    t[F] = np.clip(sol.x, lo[F], hi[F])
    return t, True


def distance_to_zonotope(
    W: ArrayLike,
    lo: ArrayLike,
    hi: ArrayLike,
    p: ArrayLike,
    *,
    method: str = "auto",
    tol: float = QP_TOL,
    accept: float = QP_ACCEPT,
    max_iter: int = 600,
    lower_bound: ArrayLike | None = None,
) -> DistanceResult:
    """Euclidean distance from ``p`` to ``{W t : lo ≤ t ≤ hi}``: the QP of the capacity margin.

    Solves ``min ‖W t - p‖² s.t. lo ≤ t ≤ hi`` per design and certifies the result by the
    duality gap (KKT violation) of the projection problem; see the module docstring.

    Parameters
    ----------
    W : array_like, shape (B, d, m) or (d, m)
    lo, hi : array_like, shape (B, m) or (m,)
        Tension bounds with ``lo ≤ hi`` (finite).
    p : array_like, shape (B, d) or (d,)
        Points (moment rows already scaled for d = 6).
    method : {'auto', 'clarabel'}
        ``'auto'``: the compiled bounded-variable least squares
        (:func:`vacts_design.kernels.box_ls.box_ls_active_set`), then for the designs not yet
        certified face enumeration (m ≤ 4), batched FISTA + face Newton, Clarabel + polish
        and the numpy active-set method, in this order; ``'clarabel'``: skip FISTA
        (Clarabel + polish for every design, a loop).
    tol : float
        Relative target of the certificate (stop refining when ``gap ≤ tol · scale``).
    accept : float
        Absolute acceptance tolerance (N): ``converged`` when ``gap ≤ max(accept, tol·scale)``.
    max_iter : int
        FISTA iterations before falling back to Clarabel.
    lower_bound : array_like, shape (B,), optional
        Known valid lower bounds of the distances (e.g. the largest facet violation from
        hyperplane shifting, exact when the nearest point lies inside a facet); they only
        tighten the certificate.

    Returns
    -------
    DistanceResult
    """
    if method not in ("auto", "clarabel"):
        raise ValueError(f"method must be 'auto' or 'clarabel', got {method!r}")
    W, lo, hi = _as_batch(W, lo, hi)
    B, d, m = W.shape
    p = np.ascontiguousarray(np.broadcast_to(np.asarray(p, dtype=float), (B, d)))
    lo, hi = np.ascontiguousarray(lo), np.ascontiguousarray(hi)
    if not (np.all(np.isfinite(W)) and np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
        raise ValueError("non-finite wrench matrix or bounds")
    if not np.all(np.isfinite(p)):
        raise ValueError("non-finite point")
    if np.any(lo > hi):
        raise ValueError("empty tension interval (lo > hi)")
    atol = tol * _scale(W, lo, hi, p)
    acc = np.maximum(accept, atol)
    best = _Best(B, m, atol)
    if lower_bound is not None:
        best.L[:] = np.broadcast_to(np.asarray(lower_bound, dtype=float), (B,))
    how = _objects(B, "failed")
    closed = np.all(hi <= lo, axis=-1)  # no free cable: W_a is one point
    if np.any(closed):
        idx = np.flatnonzero(closed)
        best.update(idx, W[idx], lo[idx], hi[idx], p[idx], lo[idx])
        how[idx] = "closed-form"
    todo = np.flatnonzero(~closed)
    if method == "auto" and len(todo):
        # compiled bounded-variable least squares with its certificate (the common case)
        from ..kernels.dispatch import box_ls_active_set

        k = len(todo)
        t_as, U_as, L_as = np.empty((k, m)), np.empty(k), np.empty(k)
        if k == B:  # every design (the common case): no copies
            box_ls_active_set(W, lo, hi, p, t_as, U_as, L_as)
        else:
            box_ls_active_set(W[todo], lo[todo], hi[todo], p[todo], t_as, U_as, L_as)
        ok = np.isfinite(U_as)
        if ok.all() and k == B:
            best.record(slice(None), t_as, U_as, L_as)
        else:
            best.record(todo[ok], t_as[ok], U_as[ok], L_as[ok])
        Ut, Lt = best.U[todo], best.L[todo]
        cert = (Ut - Lt <= atol[todo]) | (Ut <= atol[todo])
        how[todo[cert]] = "bvls"
        todo = todo[~cert]
    if method == "auto" and len(todo) and m <= ENUMERATE_MAX_CABLES:
        # exact face enumeration (compiled), certified like every other candidate
        from ..kernels.dispatch import box_ls_enumerate

        t_enum = np.empty((len(todo), m))
        box_ls_enumerate(W[todo], lo[todo], hi[todo], p[todo], t_enum)
        best.update(todo, W[todo], lo[todo], hi[todo], p[todo], t_enum)
        cert = (best.U[todo] - best.L[todo] <= atol[todo]) | (best.U[todo] <= atol[todo])
        how[todo[cert]] = "enumeration"
        todo = todo[~cert]
    if method == "auto" and len(todo):
        cert = _fista(
            W[todo], lo[todo], hi[todo], p[todo], atol[todo], _BestView(best, todo), max_iter
        )
        how[todo[cert]] = "fista+newton"
        todo = todo[~cert]

    def done(i):
        return best.U[i] - best.L[i] <= atol[i] or best.U[i] <= atol[i]

    for i in todo:
        ii = np.array([i])
        Wi, loi, hii, pi = W[ii], lo[ii], hi[ii], p[ii]
        Qi = np.swapaxes(Wi, 1, 2) @ Wi
        t, _ = _clarabel(W[i], lo[i], hi[i], p[i])
        best.update(ii, Wi, loi, hii, pi, t[None], Qi)
        width = hii - loi
        for snap in _SNAP:  # guesses of the active set: bounds within snap · width
            start = np.where(t - loi <= snap * width, loi, t[None])
            start = np.where(hii - start <= snap * width, hii, start)
            best.update(ii, Wi, loi, hii, pi, _face_newton(Wi, Qi, loi, hii, pi, start), Qi)
        how[i] = "clarabel+newton"
        if done(i):
            continue
        for start in (best.t[i].copy(), t):
            ta = _active_set(W[i], lo[i], hi[i], p[i], start)
            best.update(ii, Wi, loi, hii, pi, ta[None], Qi, exact=True)
        how[i] = "active-set"
    gap = np.maximum(best.U - best.L, 0.0)
    gap = np.where(best.U <= atol, np.minimum(gap, best.U), gap)
    converged = (gap <= acc) | (best.U <= acc)
    how[~converged] = "failed"
    return DistanceResult(best.U, best.t, gap, atol, acc, converged, how)


class _BestView:
    """A view of :class:`_Best` restricted to the designs ``idx`` (local indices)."""

    def __init__(self, best: _Best, idx: NDArray[np.intp]):
        self._best = best
        self._idx = idx

    @property
    def U(self):
        return self._best.U[self._idx]

    @property
    def L(self):
        return self._best.L[self._idx]

    def update(self, idx, W, lo, hi, p, t, Q=None):
        self._best.update(self._idx[idx], W, lo, hi, p, t, Q)


# --------------------------------------------------------------------------------------
# capacity margin
# --------------------------------------------------------------------------------------
# field types of a MarginResult: arrays for a batch, scalars for one design
_Real = TypeVar("_Real", NDArray[np.float64], float)
_Flag = TypeVar("_Flag", NDArray[np.bool_], bool)
_Index = TypeVar("_Index", NDArray[np.intp], int)
_Text = TypeVar("_Text", NDArray[np.object_], str)


@dataclass(frozen=True)
class MarginResult(Generic[_Real, _Flag, _Index, _Text]):
    """Capacity margin of a batch of designs (all arrays have leading shape (B,)).

    Attributes
    ----------
    gamma : ndarray of float
        Capacity margin (N): distance to the nearest facet when the whole required set is
        inside W_a, minus the largest Euclidean distance of a required vertex otherwise.
        NaN exactly for status ``'error'`` and for an empty tension interval (status
        ``'infeasible'``); ``reason`` says which.
    inside : ndarray of bool
        ``gamma ≥ 0``: the required wrench set lies in W_a.
    facet : ndarray of int
        Facet of the binding vertex (decode with :func:`facet_cables`): for inside designs
        the nearest facet, for outside designs the most violated facet (what hyperplane
        shifting alone would report); -1 for flat designs and errors.
    vertex : ndarray of int
        Binding vertex of the required wrench set (-1 for errors).
    flat : ndarray of bool
        rank W < d: W_a has no interior (γ ≤ 0).
    status : ndarray of str (object)
        ``'ok'`` (γ ≥ 0), ``'infeasible'`` (γ < 0, or γ = NaN for an empty tension
        interval) or ``'error'`` (could not be computed, γ = NaN).
    reason : ndarray of str (object)
        One line for every non-``ok`` design, ``''`` otherwise.
    """

    gamma: _Real
    inside: _Flag
    facet: _Index
    vertex: _Index
    flat: _Flag
    status: _Text
    reason: _Text


#: The :class:`MarginResult` of a batch (array fields), as :func:`capacity_margin` gives it.
MarginBatch: TypeAlias = MarginResult[
    NDArray[np.float64], NDArray[np.bool_], NDArray[np.intp], NDArray[np.object_]
]
#: The :class:`MarginResult` of one design (scalar fields), as :func:`capacity_margin_point`
#: gives it.
MarginPoint: TypeAlias = MarginResult[float, bool, int, str]


def _inside_pass(W, lo, hi, P, rtol):
    """Hyperplane shifting for one chunk (Sec. IV-A), batch-last internally.

    Returns the smallest facet slack of every required vertex, ``(n, V)`` (the capacity
    margin when ≥ 0 and W is full rank), its facet index ``(n, V)`` and the full-rank flag.

    A chunk of one design is computed as two copies of it: numpy's ``einsum`` sums in
    another order when the design axis has length 1, and a design would then get another
    rounding alone than in a batch (and than in the fused kernel, which sums in the batch's
    order, :mod:`vacts_design.kernels.fused`).
    """
    if W.shape[0] == 1:
        two = [0, 0]
        gv, fv, full = _inside_pass(W[two], lo[two], hi[two], P[two], rtol)
        return gv[:1], fv[:1], full[:1]
    n, d, m = W.shape
    V = P.shape[1]
    _, _, subsets, comp, t_face, t_col, g_index, _ = _normal_plan(d, m)  # |G|: no sign
    nF = len(subsets)
    Wt = _batch_last(W)
    N, norm, valid, colnorm = _normals_t(Wt, d, m, rtol)  # (d, nF, n), (nF, n), ...
    inv = np.where(valid, 1.0 / np.where(valid, norm, 1.0), 0.0)
    W3 = Wt.reshape(d, m, n)
    if len(t_face) and nF:
        # n_S · w_k = ± det W_{S∪k}: the d-minors, each from one normal (Laplace)
        D = np.einsum("itn,itn->tn", N[:, t_face, :], W3[:, t_col, :])
        absG = np.abs(D[g_index]) * inv[:, None, :]  # (nF, q, n): |n̂_f · w_k|, k ∉ S_f
        half = 0.5 * (hi - lo).T  # (m, n)
        a = np.einsum("fjn,fjn->fn", absG, half[comp])  # half width of slab f
        full = np.any(valid[:, None, :] & (absG > rtol * colnorm[comp]), axis=(0, 1))
    else:  # m < d: W_a lies in a hyperplane (or less)
        a = np.zeros((nF, n))
        full = np.zeros(n, dtype=bool)
    if nF == 0:
        return np.full((n, V), np.inf), np.full((n, V), -1, dtype=np.intp), full
    a[~valid] = np.inf
    xc = np.einsum("ikn,nk->in", W3, 0.5 * (lo + hi))  # centre of W_a, (d, n)
    y = xc[None, :, :] - np.moveaxis(P, 0, -1)  # (V, d, n)
    s = np.einsum("ifn,vin->fvn", N, y) * inv[:, None, :]  # n̂_f · (x_c - p_v)
    slack = a[:, None, :] - np.abs(s)  # the smaller of the two facet distances
    f = np.argmin(slack, axis=0)  # (V, n)
    gv = np.take_along_axis(slack, f[None], axis=0)[0]
    sv = np.take_along_axis(s, f[None], axis=0)[0]
    facet = 2 * f + (sv >= 0)
    return gv.T, facet.T, full


def capacity_margin(
    W: ArrayLike,
    lo: ArrayLike,
    hi: ArrayLike,
    w_req: ArrayLike,
    moment_scale: ArrayLike = 1.0,
    *,
    rtol: float = RTOL_DEGENERATE,
    tol: float = QP_TOL,
) -> MarginBatch:
    """Capacity margin γ (Sec. IV-A, SPEC §1) of a batch of designs.

    Parameters
    ----------
    W : array_like, shape (B, d, m)
        Wrench matrices (eq. 16), unscaled.
    lo, hi : array_like, shape (B, m) or (m,)
        Tension bounds of each cable (N).
    w_req : array_like, shape (B, V, d), (B, d) or (1, V, d)
        Vertices of the required wrench set (eq. 17; :func:`~vacts_design.model.wrench.
        required_wrench_set`); a 2-D array is one vertex per design.
    moment_scale : float or array_like, shape (B,)
        Characteristic length (m): for d = 6 the moment rows of ``W`` and ``w_req`` are
        divided by it before any distance, so γ is in N.
    rtol : float
        Degeneracy tolerance of the facet normals (:func:`facet_normals`); also the rank
        test (W is flat when no ``|n·w_k| > rtol ‖w_k‖``).
    tol : float
        Relative certificate tolerance of the QP path (:func:`distance_to_zonotope`).

    Returns
    -------
    MarginResult

    Notes
    -----
    Inside designs (the common case) never leave the batched hyperplane-shifting path;
    only vertices with a negative facet slack, and every vertex of a flat design, are sent
    to :func:`distance_to_zonotope`.  Per design, NaN or inf in ``W``, ``lo`` or ``hi``
    gives status ``'error'`` (``'non-finite wrench matrix or bounds'``); ``lo > hi`` for a
    cable gives γ = NaN with status ``'infeasible'`` and reason ``'empty tension interval for
    cable k'`` (k 0-based, the first such cable).
    """
    W = np.asarray(W, dtype=float)
    if W.ndim != 3:
        raise ValueError(f"W must have shape (B, d, m), got {W.shape}")
    B, d, m = W.shape
    lo = np.broadcast_to(np.asarray(lo, dtype=float), (B, m))
    hi = np.broadcast_to(np.asarray(hi, dtype=float), (B, m))
    P = np.asarray(w_req, dtype=float)
    if P.ndim == 2:
        P = P[:, None, :]
    if P.ndim != 3 or P.shape[-1] != d:
        raise ValueError(f"w_req must have shape (B, V, {d}) or (B, {d}), got {P.shape}")
    P = np.broadcast_to(P, (B,) + P.shape[1:])
    V = P.shape[1]
    ms = np.broadcast_to(np.asarray(moment_scale, dtype=float), (B,))

    gamma = np.full(B, np.nan)
    facet = np.full(B, -1, dtype=np.intp)
    vertex = np.full(B, -1, dtype=np.intp)
    flat = np.zeros(B, dtype=bool)
    status = _objects(B, "error")
    reason = _objects(B, "")

    finite = _each(np.isfinite(W)) & _each(np.isfinite(lo) & np.isfinite(hi))
    finite_p = _each(np.isfinite(P))
    good_scale = (np.isfinite(ms) & (ms > 0)) | (d != 6)
    gt = lo > hi
    empty = gt.any(axis=-1) if gt.any() else np.zeros(B, dtype=bool)
    reason[~good_scale] = REASON_SCALE
    reason[~finite_p] = REASON_NONFINITE_WRENCH
    reason[~finite] = REASON_NONFINITE
    bad = ~(finite & finite_p & good_scale)
    emp = empty & ~bad
    if np.any(emp):
        first = np.argmax(lo > hi, axis=-1)
        status[emp] = "infeasible"
        for k in np.unique(first[emp]):
            reason[emp & (first == k)] = f"empty tension interval for cable {k}"
    run = np.flatnonzero(~bad & ~empty)
    if len(run) == 0:
        return MarginResult(gamma, gamma >= 0, facet, vertex, flat, status, reason)

    everything = len(run) == B  # the common case: no copies
    Ws = W if everything else W[run]
    Ps = P if everything else P[run]
    if d == 6:
        Ws = scale_moments(Ws, ms[run], axis=-2)
        Ps = scale_moments(Ps, ms[run], axis=-1)
    los, his = (lo, hi) if everything else (lo[run], hi[run])
    n = len(run)
    nF = len(facet_subsets(d, m))
    gv = np.empty((n, V))
    fv = np.empty((n, V), dtype=np.intp)
    full = np.empty(n, dtype=bool)
    per_design = max(_minor_plan(d, m, d - 1)[-1], nF * max(V, m - d + 1), 1)
    chunk = max(16, _CHUNK_ELEMENTS // per_design)
    for s0 in range(0, n, chunk):
        sl = slice(s0, s0 + chunk)
        gv[sl], fv[sl], full[sl] = _inside_pass(Ws[sl], los[sl], his[sl], Ps[sl], rtol)

    # QP path: outside vertices of full-rank designs, every vertex of flat designs
    need = (gv < 0) | ~full[:, None]
    di, vi = np.nonzero(need)
    err = np.zeros(n)  # certified error of γ where above the acceptance tolerance
    failed = np.zeros(n, dtype=bool)
    if len(di):
        # the largest facet violation -gv is a valid lower bound of the distance
        hint = np.where(full[di], -gv[di, vi], -np.inf)
        res = distance_to_zonotope(Ws[di], los[di], his[di], Ps[di, vi], tol=tol, lower_bound=hint)
        gv[di, vi] = np.where(res.distance <= res.atol, 0.0, -res.distance)
        loose = ~res.converged
        np.maximum.at(err, di[loose], res.gap[loose])
        hopeless = loose & ~(res.gap <= LOOSE_TOL * res.atol / tol)
        failed[di[hopeless]] = True
    vbind = np.argmin(gv, axis=1)
    g = gv[np.arange(n), vbind]
    fb = np.where(full, fv[np.arange(n), vbind], -1)
    gamma[run] = g
    vertex[run] = vbind
    facet[run] = fb
    flat[run] = ~full
    inside_run = (g >= 0).astype(np.intp)
    st = np.array(["infeasible", "ok"], dtype=object)[inside_run]
    rs = np.array([REASON_OUTSIDE, ""], dtype=object)[inside_run]
    for k in np.flatnonzero((err > 0) & ~failed):
        rs[k] = f"{rs[k]} (distance certified only to ±{err[k]:.1e} N: ill-conditioned W)"
    st[failed] = "error"
    rs[failed] = "QP distance could not be certified"
    status[run] = st
    reason[run] = rs
    gamma[run[failed]] = np.nan
    inside = np.zeros(B, dtype=bool)
    inside[run] = (g >= 0) & ~failed
    return MarginResult(gamma, inside, facet, vertex, flat, status, reason)


def capacity_margin_point(
    W: ArrayLike,
    lo: ArrayLike,
    hi: ArrayLike,
    w_req: ArrayLike,
    moment_scale: float = 1.0,
) -> MarginPoint:
    """Capacity margin of one design: :func:`capacity_margin` with a batch of one.

    Parameters
    ----------
    W : array_like, shape (d, m)
    lo, hi : array_like, shape (m,)
    w_req : array_like, shape (d,) or (V, d)
        The required wrench, or the vertices of the required wrench set.
    moment_scale : float

    Returns
    -------
    MarginResult
        With scalar fields (``gamma`` a float, ``status`` a str, ...).
    """
    W = np.asarray(W, dtype=float)
    w = np.asarray(w_req, dtype=float)
    w = w.reshape(1, -1, W.shape[0])
    res = capacity_margin(W[None], np.asarray(lo)[None], np.asarray(hi)[None], w, moment_scale)
    return MarginResult(
        gamma=float(res.gamma[0]),
        inside=bool(res.inside[0]),
        facet=int(res.facet[0]),
        vertex=int(res.vertex[0]),
        flat=bool(res.flat[0]),
        status=str(res.status[0]),
        reason=str(res.reason[0]),
    )
