"""Compiled (numba) box-constrained least squares: the outside distance of the capacity margin.

``min ‖W t − p‖  s.t.  lo ≤ t ≤ hi`` per design, for the designs whose required wrench lies
outside the available wrench set (:func:`vacts_design.model.margin.distance_to_zonotope`).

* :func:`box_ls_active_set` — a primal active-set method (bounded-variable least squares,
  Stark & Parker 1995): cables are free or at a bound; the free ones solve the normal
  equations of their face (Gaussian elimination with partial pivoting); a step that leaves
  the box stops at the first bound crossed, and at a face optimum the cable with the most
  wrong-signed multiplier is released.  Finite for non-degenerate faces; each design also
  gets the certified bounds ``U ≥ dist ≥ L`` of :func:`vacts_design.model.margin.kkt_gap` (two
  dual directions, as ``margin._bounds``), so the caller accepts only what is certified
  and sends the rest to the slower, more robust path.
* :func:`box_ls_enumerate` — exact face enumeration (3^m faces), for small m.

Both only propose candidates: what the margin reports is decided by the certificate.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit

__all__ = ["LEAF", "box_ls_active_set", "box_ls_enumerate"]

#: numba options of a kernel function that allocates nothing: compiled without numba's
#: reference counting (``_nrt=False``), so that a call does not count references to each of
#: its array arguments (two atomic operations per array and call, which in the inner loops
#: of the fused kernel cost more than the arithmetic).
LEAF: dict[str, Any] = {"cache": True, "error_model": "numpy", "_nrt": False}


@njit(**LEAF)
def _gram(W, b, free, nf, Q):
    """``Q = W_Fᵀ W_F`` of the free cables ``free[:nf]``."""
    d = W.shape[1]
    for a in range(nf):
        ka = free[a]
        for c in range(a, nf):
            kc = free[c]
            q = 0.0
            for r in range(d):
                q += W[b, r, ka] * W[b, r, kc]
            Q[a, c] = q
            Q[c, a] = q  # the same products in the same order: symmetric bit for bit


@njit(**LEAF)
def _gauss(Q, rhs, nf, z, ridge, pivot_tol):
    """Solve ``(Q + ridge·max diag) z = rhs`` (size nf) by Gaussian elimination with partial
    pivoting, in place; False when a pivot is below ``pivot_tol`` · the largest diagonal."""
    scale = 0.0
    for a in range(nf):
        scale = max(scale, abs(Q[a, a]))
    if ridge > 0.0:
        for a in range(nf):
            Q[a, a] += ridge * scale
    for col in range(nf):
        piv = col
        for r in range(col + 1, nf):
            if abs(Q[r, col]) > abs(Q[piv, col]):
                piv = r
        if abs(Q[piv, col]) <= pivot_tol * max(scale, 1e-300):
            return False
        if piv != col:
            for c in range(nf):
                Q[col, c], Q[piv, c] = Q[piv, c], Q[col, c]
            rhs[col], rhs[piv] = rhs[piv], rhs[col]
        for r in range(col + 1, nf):
            f = Q[r, col] / Q[col, col]
            for c in range(col, nf):
                Q[r, c] -= f * Q[col, c]
            rhs[r] -= f * rhs[col]
    for a in range(nf - 1, -1, -1):
        acc = rhs[a]
        for c in range(a + 1, nf):
            acc -= Q[a, c] * z[c]
        z[a] = acc / Q[a, a]
    return True


@njit(**LEAF)
def _solve_free(W, b, t, p, state, free, nf, Q, rhs, z, ridge):
    """Least squares of the free cables with the others fixed: z[:nf] (z of size max(m, d));
    False if singular.

    With ``ridge`` a 1e-13 relative ridge keeps a face with more free cables than its rank
    solvable (a point inside W_a of a system with m > d); the certificate judges the result.
    """
    d, m = W.shape[1], W.shape[2]
    if nf == 1:
        ka = free[0]
        acc = 0.0
        for r in range(d):
            r0 = p[b, r]
            for k in range(m):
                if state[k] != 0:
                    r0 -= W[b, r, k] * t[k]
            acc += W[b, r, ka] * r0
        rhs[0] = acc
    else:  # the residual of the fixed cables once (z holds it until the solve)
        for r in range(d):
            r0 = p[b, r]
            for k in range(m):
                if state[k] != 0:
                    r0 -= W[b, r, k] * t[k]
            z[r] = r0
        for a in range(nf):
            ka = free[a]
            acc = 0.0
            for r in range(d):
                acc += W[b, r, ka] * z[r]
            rhs[a] = acc
    _gram(W, b, free, nf, Q)
    if ridge:
        return _gauss(Q, rhs, nf, z, 1e-13, 1e-15)
    return _gauss(Q, rhs, nf, z, 0.0, 1e-12)


@njit(**LEAF)
def _residual(W, b, t, p, r_out):
    """``r = W t − p`` of design b into ``r_out``; returns ``‖r‖²``."""
    d, m = W.shape[1], W.shape[2]
    sq = 0.0
    for r in range(d):
        acc = -p[b, r]
        for k in range(m):
            acc += W[b, r, k] * t[k]
        r_out[r] = acc
        sq += acc * acc
    return sq


@njit(**LEAF)
def _lower(W, b, lo, hi, p, n):
    """``n·p − h(n)`` for the direction n normalised (−inf when ‖n‖ ≤ 0.5)."""
    d, m = W.shape[1], W.shape[2]
    nn = 0.0
    for r in range(d):
        nn += n[r] * n[r]
    nn = math.sqrt(nn)
    if not nn > 0.5:
        return -math.inf
    val = 0.0
    for r in range(d):
        val += n[r] * p[b, r]
    h = 0.0
    for k in range(m):
        g = 0.0
        for r in range(d):
            g += n[r] * W[b, r, k]
        h += max(g * lo[b, k], g * hi[b, k])
    return (val - h) / nn


@njit(**LEAF)
def _certify(W, b, lo, hi, p, t, Q, rhs, z, free, n, n2):
    """Certified ``(U, L)`` of a feasible t (see ``margin._bounds``)."""
    d, m = W.shape[1], W.shape[2]
    U = math.sqrt(_residual(W, b, t, p, n))
    if not U > 0.0:
        return U, -math.inf
    for r in range(d):
        n[r] = -n[r] / U
    L = _lower(W, b, lo, hi, p, n)
    nf = 0
    for k in range(m):
        if t[k] > lo[b, k] and t[k] < hi[b, k]:
            free[nf] = k
            nf += 1
    if nf > 0:
        # n projected on the orthogonal complement of the free generators' span
        for a in range(nf):
            ka = free[a]
            acc = 0.0
            for r in range(d):
                acc += W[b, r, ka] * n[r]
            rhs[a] = acc
        _gram(W, b, free, nf, Q)
        if _gauss(Q, rhs, nf, z, 0.0, 1e-14):
            for r in range(d):
                acc = n[r]
                for a in range(nf):
                    acc -= W[b, r, free[a]] * z[a]
                n2[r] = acc
            L = max(L, _lower(W, b, lo, hi, p, n2))
    return U, L


@njit(**LEAF)
def _active_set_one(W, b, lo, hi, p, t, state, free, n, n2, g, colnorm, Q, rhs, z):
    """Bounded-variable least squares of design ``b``: the minimiser candidate into ``t``,
    returns the certified ``(U, L)`` (``(inf, -inf)`` when a face was singular)."""
    d, m = W.shape[1], W.shape[2]
    for k in range(m):
        t[k] = lo[b, k]
        state[k] = -1
        acc = 0.0
        for r in range(d):
            acc += W[b, r, k] * W[b, r, k]
        colnorm[k] = math.sqrt(acc)
    pscale = 1.0
    for r in range(d):
        pscale += abs(p[b, r])
    for k in range(m):
        pscale += colnorm[k] * max(abs(lo[b, k]), abs(hi[b, k]))
    failed = False
    for _outer in range(10 * m + 20):
        # multipliers at the current point
        rn = math.sqrt(_residual(W, b, t, p, n))
        if rn <= 1e-15 * pscale:  # the point is in W_a
            break
        for k in range(m):
            acc = 0.0
            for r in range(d):
                acc += W[b, r, k] * n[r]
            g[k] = acc
        worst = 0.0
        kw = -1
        for k in range(m):
            if hi[b, k] <= lo[b, k]:
                continue
            wrong = -g[k] if state[k] == -1 else (g[k] if state[k] == 1 else 0.0)
            if wrong > 1e-13 * colnorm[k] * max(rn, 1e-300) and wrong > worst:
                worst = wrong
                kw = k
        if kw < 0:
            break
        state[kw] = 0
        # inner loop: least squares on the face, stepping back into the box
        for _inner in range(m + 1):
            nf = 0
            for k in range(m):
                if state[k] == 0:
                    free[nf] = k
                    nf += 1
            if nf == 0:
                break
            if not _solve_free(W, b, t, p, state, free, nf, Q, rhs, z, True):
                failed = True
                break
            alpha = 1.0
            hit = -1
            for a in range(nf):
                k = free[a]
                delta = z[a] - t[k]
                if z[a] > hi[b, k] and delta > 0.0:
                    s = (hi[b, k] - t[k]) / delta
                    if s < alpha:
                        alpha = s
                        hit = a
                elif z[a] < lo[b, k] and delta < 0.0:
                    s = (lo[b, k] - t[k]) / delta
                    if s < alpha:
                        alpha = s
                        hit = a
            if hit < 0:
                for a in range(nf):
                    t[free[a]] = z[a]
                break
            alpha = max(alpha, 0.0)
            for a in range(nf):
                k = free[a]
                delta = z[a] - t[k]
                v = min(max(t[k] + alpha * delta, lo[b, k]), hi[b, k])
                # the cable that stopped the step, and any other that reached the bound
                # it moves towards, joins the active set
                if a == hit or (delta > 0.0 and v >= hi[b, k]):
                    if a != hit or z[a] > hi[b, k]:
                        state[k] = 1
                        v = hi[b, k]
                    else:
                        state[k] = -1
                        v = lo[b, k]
                elif delta < 0.0 and v <= lo[b, k]:
                    state[k] = -1
                    v = lo[b, k]
                t[k] = v
        if failed:
            break
    if failed:
        return math.inf, -math.inf
    return _certify(W, b, lo, hi, p, t, Q, rhs, z, free, n, n2)


@njit(cache=True, error_model="numpy")
def box_ls_active_set(W, lo, hi, p, t_out, U_out, L_out):
    """Bounded-variable least squares per design, with its certified bounds.

    Writes a feasible minimiser candidate ``t_out`` (B, m) and ``U_out``/``L_out`` (B,):
    the certified bounds of the distance (``L = -inf`` when no certificate could be
    formed, e.g. a singular face).
    """
    B, d, m = W.shape
    Q = np.empty((m, m))
    rhs = np.empty(m)
    z = np.empty(max(m, d))
    t = np.empty(m)
    state = np.empty(m, dtype=np.int64)
    free = np.empty(m, dtype=np.int64)
    n = np.empty(d)
    n2 = np.empty(d)
    g = np.empty(m)
    colnorm = np.empty(m)
    for b in range(B):
        U, L = _active_set_one(W, b, lo, hi, p, t, state, free, n, n2, g, colnorm, Q, rhs, z)
        for k in range(m):
            t_out[b, k] = t[k]
        U_out[b] = U
        L_out[b] = L


@njit(cache=True, error_model="numpy")
def box_ls_enumerate(W, lo, hi, p, t_out):
    """Exact box-constrained least squares ``min ‖W t − p‖, lo ≤ t ≤ hi`` by face enumeration.

    For small m (3^m faces: every cable at its lower bound, upper bound or free) the optimum
    is the best feasible face solution: on each face the free cables solve the normal
    equations (Gaussian elimination with partial pivoting); a face whose free columns are
    rank-deficient is skipped.  Writes the best t per design; the caller certifies it with
    the duality gap (KKT) and falls back to the iterative path where needed.
    """
    B, d, m = W.shape
    n_faces = 3**m
    Q = np.empty((m, m))
    rhs = np.empty(m)
    z = np.empty(max(m, d))
    t = np.empty(m)
    res = np.empty(d)
    state = np.empty(m, dtype=np.int64)
    free = np.empty(m, dtype=np.int64)
    for b in range(B):
        best = math.inf
        for k in range(m):
            t_out[b, k] = lo[b, k]
        for face in range(n_faces):
            code = face
            nf = 0
            for k in range(m):
                s = code % 3
                code //= 3
                if s == 0:
                    t[k] = lo[b, k]
                    state[k] = -1
                elif s == 1:
                    t[k] = hi[b, k]
                    state[k] = 1
                else:
                    state[k] = 0
                    free[nf] = k
                    nf += 1
            if nf > 0:
                if not _solve_free(W, b, t, p, state, free, nf, Q, rhs, z, False):
                    continue
                ok = True
                for a in range(nf):
                    k = free[a]
                    if z[a] < lo[b, k] or z[a] > hi[b, k]:
                        ok = False
                        break
                if not ok:
                    continue
                for a in range(nf):
                    t[free[a]] = z[a]
            obj = _residual(W, b, t, p, res)
            if obj < best:
                best = obj
                for k in range(m):
                    t_out[b, k] = t[k]
