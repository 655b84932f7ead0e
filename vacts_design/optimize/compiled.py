"""Compiled inner loops of the array NSGA-II (:mod:`vacts_design.optimize.nsga2`; numba,
cached on disk): the binary tournaments, the ranking bookkeeping and crowding distances of
the survival, and the element-wise arithmetic of SBX and polynomial mutation.

Each function does, element by element and in the same order, the arithmetic that
pymoo's numpy code does on whole arrays (``binary_tournament``,
``calc_crowding_distance``, ``cross_sbx``, ``mut_pm``): IEEE additions, products,
quotients and comparisons, which numba compiles without reordering or fusing them
(no fast-math), so the results are the same bits.  What is *not* here: the random draws
and the powers (``np.power``, whose vectorised implementation may differ from a scalar
``pow`` in the last bit on some CPUs) stay numpy calls in :mod:`~.nsga2`, made on arrays
laid out as pymoo's; these functions take their results as arguments.  Where numpy's
per-call overhead (microseconds per operation, ~250 operations per generation) made the
NSGA-II cost as much as the model, this is ~10 calls.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["pm_a", "pm_b", "pm_c", "rank_crowd", "sbx_a", "sbx_b", "sbx_c", "tournament"]

# numba options of every function: cached on disk; error_model="numpy": a float division by
# zero gives inf/NaN as numpy does (instead of raising)


@njit(cache=True, error_model="numpy")
def tournament(P, D, n_var, n_obj):  # pragma: no cover - compiled
    """pymoo's ``binary_tournament`` (``comp_by_dom_and_crowding``) of the pairs
    ``P[2i], P[2i+1]`` of rows of ``D`` (columns: variables, objectives, violations, CV,
    rank, crowding): the winner of each, -1 where pymoo draws (``compare`` tied)."""
    k = len(P) // 2
    S = np.empty(k, np.int64)
    for i in range(k):
        a = P[2 * i]
        b = P[2 * i + 1]
        ca = D[a, -3]
        cb = D[b, -3]
        if ca > 0.0 or cb > 0.0:  # compare(a, a_cv, b, b_cv, 'smaller_is_better')
            if ca < cb:
                S[i] = a
            elif ca > cb:
                S[i] = b
            else:
                S[i] = -1
            continue
        rel = 0  # Dominator.get_relation(a_f, b_f)
        for j in range(n_var, n_var + n_obj):
            if D[a, j] < D[b, j]:
                if rel == -1:
                    rel = 0
                    break
                rel = 1
            elif D[b, j] < D[a, j]:
                if rel == 1:
                    rel = 0
                    break
                rel = -1
        if rel == 1:
            S[i] = a
        elif rel == -1:
            S[i] = b
        else:  # compare(a, cd_a, b, cd_b, 'larger_is_better')
            da = D[a, -1]
            db = D[b, -1]
            if da > db:
                S[i] = a
            elif da < db:
                S[i] = b
            else:
                S[i] = -1
    return S


@njit(cache=True, error_model="numpy")
def _stable_argsort(v, perm, tmp):  # pragma: no cover - compiled
    """Stable argsort of ``v`` into ``perm`` (bottom-up merge sort; ``tmp`` scratch).  A
    stable sort's permutation is unique: numpy's ``kind='stable'``/``'mergesort'``."""
    n = len(v)
    for i in range(n):
        perm[i] = i
    width = 1
    while width < n:
        for lo in range(0, n, 2 * width):
            mid = min(lo + width, n)
            hi = min(lo + 2 * width, n)
            i, j, o = lo, mid, lo
            while i < mid and j < hi:
                if v[perm[j]] < v[perm[i]]:
                    tmp[o] = perm[j]
                    j += 1
                else:
                    tmp[o] = perm[i]
                    i += 1
                o += 1
            while i < mid:
                tmp[o] = perm[i]
                i += 1
                o += 1
            while j < hi:
                tmp[o] = perm[j]
                j += 1
                o += 1
        for i in range(n):
            perm[i] = tmp[i]
        width *= 2


@njit(cache=True, error_model="numpy")
def rank_crowd(F, ranks, n_stop):  # pragma: no cover - compiled
    """The fronts of pymoo's ``NonDominatedSorting`` (rows by ascending Pareto rank, each
    front in ascending rows, up to the front where ``n_stop`` rows are ranked) and the
    terms of pymoo's ``calc_crowding_distance`` of each front.

    Returns ``ranked`` (the rows, front after front), ``terms`` (per ranked row and
    objective: gap to the previous plus gap to the next in the front's stable sort of the
    objective, each over the front's range, NaN → 0; the caller sums them as pymoo does),
    ``small`` (rows of fronts of at most two designs: their distance is inf), and ``lo``,
    ``hi``: the last front is ``ranked[lo:hi]``."""
    n, n_obj = F.shape
    n_ranks = 0
    for i in range(n):
        if ranks[i] + 1 > n_ranks:
            n_ranks = ranks[i] + 1
    counts = np.zeros(n_ranks, np.int64)
    for i in range(n):
        counts[ranks[i]] += 1
    first = np.zeros(n_ranks, np.int64)
    for r in range(1, n_ranks):
        first[r] = first[r - 1] + counts[r - 1]
    order = np.empty(n, np.int64)
    pos = first.copy()
    for i in range(n):
        order[pos[ranks[i]]] = i
        pos[ranks[i]] += 1
    last = n_ranks - 1
    for r in range(n_ranks):
        if first[r] + counts[r] >= n_stop:
            last = r
            break
    hi = first[last] + counts[last]
    lo = first[last]
    terms = np.zeros((hi, n_obj))
    small = np.zeros(hi, np.bool_)
    v = np.empty(n)
    perm = np.empty(n, np.int64)
    tmp = np.empty(n, np.int64)
    for r in range(last + 1):
        s0 = first[r]
        size = counts[r]
        if size <= 2:
            for q in range(size):
                small[s0 + q] = True
            continue
        for j in range(n_obj):
            for q in range(size):
                v[q] = F[order[s0 + q], j]
            _stable_argsort(v[:size], perm[:size], tmp[:size])
            norm = v[perm[size - 1]] - v[perm[0]]  # the column's max - min
            if norm == 0.0:
                norm = np.nan
            for q in range(size):
                x = v[perm[q]]
                prev = v[perm[q - 1]] if q > 0 else -np.inf
                nxt = v[perm[q + 1]] if q < size - 1 else np.inf
                t_last = (x - prev) / norm
                t_next = (nxt - x) / norm
                if np.isnan(t_last):
                    t_last = 0.0
                if np.isnan(t_next):
                    t_next = 0.0
                terms[s0 + perm[q], j] = t_last + t_next
    return order[:hi], terms, small, lo, hi


@njit(cache=True, error_model="numpy")
def sbx_a(X, r, prob_var, eps, xl, xu):  # pragma: no cover - compiled
    """``cross_sbx`` up to its first power: which variables cross (draw ``r`` < prob_var,
    parents not within ``eps``, bounds not equal), the crossed pairs sorted (``Y``: y1, y2)
    and the two ``beta`` of each (``B``)."""
    _, m, n = X.shape
    cross = np.zeros((m, n), np.bool_)
    k = 0
    for i in range(m):
        for j in range(n):
            c = r[i, j] < prob_var
            if np.abs(X[0, i, j] - X[1, i, j]) <= eps:
                c = False
            if xl[j] == xu[j]:
                c = False
            cross[i, j] = c
            if c:
                k += 1
    Y = np.empty((2, k))
    B = np.empty((2, k))
    q = 0
    for i in range(m):
        for j in range(n):
            if cross[i, j]:
                p1 = X[0, i, j]
                p2 = X[1, i, j]
                if p1 < p2:
                    y1, y2 = p1, p2
                else:
                    y1, y2 = p2, p1
                delta = y2 - y1
                Y[0, q] = y1
                Y[1, q] = y2
                B[0, q] = 1.0 + (2.0 * (y1 - xl[j]) / delta)
                B[1, q] = 1.0 + (2.0 * (xu[j] - y2) / delta)
                q += 1
    return cross, Y, B


@njit(cache=True, error_model="numpy")
def sbx_b(PB, rand):  # pragma: no cover - compiled
    """``calc_betaq`` between its powers: ``alpha = 2 - beta^-(eta+1)`` (``PB``: the
    powers), the threshold ``1/alpha`` and the two bases (``rand·alpha`` and
    ``1/(2 - rand·alpha)``) of each beta, rows 0-1 and 2-3 of ``A``."""
    k = PB.shape[1]
    thr = np.empty((2, k))
    A = np.empty((4, k))
    for t in range(2):
        for q in range(k):
            alpha = 2.0 - PB[t, q]
            ra = rand[q] * alpha
            thr[t, q] = 1.0 / alpha
            A[t, q] = ra
            A[2 + t, q] = 1.0 / (2.0 - ra)
    return thr, A


@njit(cache=True, error_model="numpy")
def sbx_c(X, cross, Y, rand, thr, PW, exch, prob_bin, xl, xu, mating):  # pragma: no cover
    """The end of ``cross_sbx`` and of ``Crossover.do``: ``betaq`` (``PW``: the powers of
    the bases of :func:`sbx_b` to 1/(eta+1)), the children, their exchange (draw ``exch``
    < prob_bin, xor the parents' order), the clamp to the bounds; the parents themselves
    where the mating does not cross (``mating`` False)."""
    _, m, n = X.shape
    Q = X.copy()
    q = 0
    for i in range(m):
        for j in range(n):
            if cross[i, j]:
                p1 = X[0, i, j]
                p2 = X[1, i, j]
                y1 = Y[0, q]
                y2 = Y[1, q]
                delta = y2 - y1
                rv = rand[q]
                b0 = 0.0  # betaq of beta 1 (c1) and of beta 2 (c2); 0 where neither mask
                if rv <= thr[0, q]:
                    b0 = PW[0, q]
                elif rv > thr[0, q]:
                    b0 = PW[2, q]
                b1 = 0.0
                if rv <= thr[1, q]:
                    b1 = PW[1, q]
                elif rv > thr[1, q]:
                    b1 = PW[3, q]
                c1 = 0.5 * ((y1 + y2) - b0 * delta)
                c2 = 0.5 * ((y1 + y2) + b1 * delta)
                sm = p1 < p2
                ch1 = c1 if sm else c2
                ch2 = c2 if sm else c1
                if (exch[q] < prob_bin) != (p1 > p2):
                    ch1, ch2 = ch2, ch1
                Q[0, i, j] = ch1
                Q[1, i, j] = ch2
                q += 1
    for s in range(2):
        for i in range(m):
            for j in range(n):
                if Q[s, i, j] < xl[j]:
                    Q[s, i, j] = xl[j]
                if Q[s, i, j] > xu[j]:
                    Q[s, i, j] = xu[j]
    for i in range(m):
        if not mating[i]:
            for s in range(2):
                for j in range(n):
                    Q[s, i, j] = X[s, i, j]
    return Q


@njit(cache=True, error_model="numpy")
def pm_a(X, r, prob, xl, xu):  # pragma: no cover - compiled
    """``mut_pm`` up to its first power: which variables mutate (draw ``r`` < prob, bounds
    not equal) and the two bases ``1 - (x - xl)/(xu - xl)`` and ``1 - (xu - x)/(xu - xl)``
    of each (``BS``)."""
    n, n_var = X.shape
    mut = np.zeros((n, n_var), np.bool_)
    k = 0
    for i in range(n):
        for j in range(n_var):
            c = r[i, j] < prob
            if xl[j] == xu[j]:
                c = False
            mut[i, j] = c
            if c:
                k += 1
    BS = np.empty((2, k))
    q = 0
    for i in range(n):
        for j in range(n_var):
            if mut[i, j]:
                x = X[i, j]
                BS[0, q] = 1.0 - (x - xl[j]) / (xu[j] - xl[j])
                BS[1, q] = 1.0 - (xu[j] - x) / (xu[j] - xl[j])
                q += 1
    return mut, BS


@njit(cache=True, error_model="numpy")
def pm_b(PB, rand):  # pragma: no cover - compiled
    """``mut_pm`` between its powers: the two ``val`` of each mutated variable."""
    k = PB.shape[1]
    V = np.empty((2, k))
    for q in range(k):
        rv = rand[q]
        V[0, q] = 2.0 * rv + (1.0 - 2.0 * rv) * PB[0, q]
        V[1, q] = 2.0 * (1.0 - rv) + 2.0 * (rv - 0.5) * PB[1, q]
    return V


@njit(cache=True, error_model="numpy")
def pm_c(X, mut, PV, rand, xl, xu, keep):  # pragma: no cover - compiled
    """The end of ``mut_pm`` and of ``Mutation.do``: ``deltaq`` (``PV``: the powers of
    :func:`pm_b`'s values to 1/(eta+1)), the mutated value clamped to its bounds, every
    variable clamped again (``set_to_bounds_if_outside``); the row itself where it is not
    kept (``keep`` False)."""
    n, n_var = X.shape
    Xp = X.copy()
    q = 0
    for i in range(n):
        for j in range(n_var):
            if mut[i, j]:
                if rand[q] <= 0.5:
                    dq = PV[0, q] - 1.0
                else:
                    dq = 1.0 - (PV[1, q])
                y = X[i, j] + dq * (xu[j] - xl[j])
                if y < xl[j]:
                    y = xl[j]
                if y > xu[j]:
                    y = xu[j]
                Xp[i, j] = y
                q += 1
    for i in range(n):
        for j in range(n_var):
            if Xp[i, j] < xl[j]:
                Xp[i, j] = xl[j]
            if Xp[i, j] > xu[j]:
                Xp[i, j] = xu[j]
        if not keep[i]:
            for j in range(n_var):
                Xp[i, j] = X[i, j]
    return Xp
