"""pymoo's NSGA-II, one generation at a time on arrays.

``pymoo.algorithms.moo.nsga2.NSGA2`` keeps its population as Python ``Individual`` objects:
its ``ask`` and ``tell`` read and write every attribute of every individual one by one
(``Population.get``/``set``, the constraint violation of each, a Python loop per tournament)
and cost 55-85 µs per design and generation on this machine, as much as the model itself.
This module is the same algorithm on numpy arrays: pymoo's own ``randomized_argsort`` and
moocore's ``pareto_rank`` (which pymoo's ``NonDominatedSorting`` calls), and the arithmetic
of pymoo's ``binary_tournament``, ``calc_crowding_distance``, ``cross_sbx`` and ``mut_pm``
done element by element in compiled loops (:mod:`~.compiled`), driven in the order of
pymoo's generation, with every random draw taken from the same generator in the same order
— so that the same seed gives the same populations **bit for bit** as ``NSGA2(pop_size=n,
eliminate_duplicates=False)`` with its default operators (``tests/optimize/test_nsga2.py``
checks it against pymoo, on several seeds, with constraints and with ties).

One generation of pymoo 0.6.2's NSGA-II (``GeneticAlgorithm`` with ``Mating``,
``TournamentSelection(binary_tournament)``, ``SBX(eta=15, prob=0.9)``, ``PM(eta=20)``,
``RankAndCrowding``):

1. *ask* (:func:`offspring`): ``ceil(n/2)`` matings; binary tournaments on random
   permutations of the population (the less violated of two infeasible designs; else
   Pareto dominance, then the larger crowding distance; ties by a draw); SBX on the
   parent pairs (each pair with probability 0.9); polynomial mutation of each child with
   probability 0.9 (each variable with probability 1/n_var); the children of a mating are
   stacked first children first, and cut to n.  The first generation is a uniform sample.
2. *tell* (:func:`survive`): the merged population (parents then children) is split into
   feasible designs (constraint violation CV = Σ max(G, 0) = 0) and the others sorted by
   CV; the feasible ones are ranked by non-dominated sorting up to the front that reaches
   n, each front gets its crowding distances, the front that is cut keeps its least
   crowded designs (``randomized_argsort``, descending); infeasible designs fill what is
   left, least violated first.

The crowding distances of all the fronts are computed in one pass (:func:`fronts`,
:func:`~.compiled.rank_crowd`), with the arithmetic of pymoo's ``calc_crowding_distance``
front by front (the same sorts, differences, norms and sums: the same bits).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from pymoo.core.variable import get as _get
from pymoo.operators.crossover.sbx import SBX
from pymoo.operators.mutation.pm import PM
from pymoo.util.randomized_argsort import randomized_argsort

__all__ = [
    "Population",
    "constraint_violation",
    "fronts",
    "offspring",
    "rows",
    "sample",
    "survive",
    "tournament",
    "warmup",
]

#: NSGA2's default operators in pymoo 0.6.2 (``NSGA2.__init__``), and their parameters as
#: pymoo's ``get`` reads them (a test checks them against a fresh ``NSGA2()``).
_SBX = SBX(eta=15, prob=0.9)
_PM = PM(eta=20)
#: SBX: probability that a mating crosses; distribution index; per-variable probability;
#: probability of exchanging the two children (``prob_exch`` = 1: the test always passes).
SBX_PROB, SBX_ETA, SBX_PROB_VAR, SBX_PROB_BIN = (
    float(_get(v)) for v in (_SBX.prob, _SBX.eta, _SBX.prob_var, _SBX.prob_bin)
)
#: PM: probability that a child mutates; distribution index (per-variable probability:
#: min(0.5, 1/n_var), pymoo's ``get_prob_var``).
PM_PROB, PM_ETA = float(_get(_PM.prob)), float(_get(_PM.eta))


#: Constant exponent arrays (contiguous, as pymoo's operators build them per call), sliced.
_CONST: dict[float, NDArray[np.float64]] = {}


def _const(value: float, n: int) -> NDArray[np.float64]:
    a = _CONST.get(value)
    if a is None or len(a) < n:
        a = _CONST[value] = np.full(max(n, 1024), value)
    return a[:n]


@dataclass
class Population:
    """A population in pymoo's order, as one array ``D`` of columns: the variables ``X``
    (n_var), energies ``F`` (n_obj), violations ``G`` (n_con), the constraint violation
    ``CV``, the ``rank`` (-1: not ranked, an infeasible design) and the ``crowding``
    distance of each design (NaN: not ranked)."""

    D: NDArray[np.float64]
    n_var: int
    n_obj: int

    @property
    def X(self) -> NDArray[np.float64]:
        return self.D[:, : self.n_var]

    @property
    def F(self) -> NDArray[np.float64]:
        return self.D[:, self.n_var : self.n_var + self.n_obj]

    @property
    def G(self) -> NDArray[np.float64]:
        return self.D[:, self.n_var + self.n_obj : -3]

    @property
    def CV(self) -> NDArray[np.float64]:
        return self.D[:, -3]

    @property
    def rank(self) -> NDArray[np.float64]:
        return self.D[:, -2]

    @property
    def crowding(self) -> NDArray[np.float64]:
        return self.D[:, -1]

    @property
    def first_front(self) -> NDArray[np.intp]:
        """Rows of the first front (every feasible non-dominated design, in order)."""
        return np.flatnonzero(self.D[:, -2] == 0.0)

    @property
    def optimum(self) -> NDArray[np.intp]:
        """Rows of pymoo's ``opt`` (``NSGA2._set_optimum``): the first front, or the least
        violated design when none is feasible."""
        k = self.first_front
        return k if len(k) else np.array([int(np.argmin(self.D[:, -3]))])


def rows(X: NDArray, F: NDArray, G: NDArray, CV: NDArray | None = None) -> NDArray[np.float64]:
    """The ``D`` array of new designs (not ranked)."""
    n, a, b, c = len(X), X.shape[1], F.shape[1], G.shape[1]
    D = np.empty((n, a + b + c + 3))
    D[:, :a] = X
    D[:, a : a + b] = F
    D[:, a + b : a + b + c] = G
    D[:, -3] = constraint_violation(G) if CV is None else CV
    D[:, -2] = -1.0
    D[:, -1] = np.nan
    return D


def constraint_violation(G: NDArray[np.float64]) -> NDArray[np.float64]:
    """pymoo's ``calc_cv`` of each row (inequalities only): Σ max(0, g), then + 0.0 (its
    empty equality term).  A row sum of a contiguous array is the row's own ``np.sum``."""
    G = np.ascontiguousarray(G, dtype=np.float64)
    return np.maximum(0.0, G - 0.0).sum(axis=1) + 0.0


def sample(rng: np.random.Generator, n: int, xl: NDArray, xu: NDArray) -> NDArray[np.float64]:
    """``FloatRandomSampling``: the first generation."""
    X = rng.random((n, len(xl)))
    return xl + (xu - xl) * X


def _ranks(F: NDArray[np.float64]) -> NDArray[np.int64]:
    """Pareto rank of every row (0: non-dominated): moocore's ``pareto_rank``, as pymoo's
    ``NonDominatedSorting`` imports and calls it."""
    from pymoo.util.nds.non_dominated_sorting import pareto_rank

    return np.asarray(pareto_rank(F), dtype=np.int64)


def fronts(F: NDArray[np.float64], n_stop: int) -> tuple[NDArray, NDArray, NDArray, int, int]:
    """The fronts of ``F`` up to the one that reaches ``n_stop`` rows, and the crowding
    distance of each of their rows (pymoo's ``calc_crowding_distance`` per front, ``inf``
    for a front of at most two): ``ranked`` (rows, front after front), their ranks, their
    distances, and ``lo``, ``hi``: the last front is ``ranked[lo:hi]``."""
    n_obj = F.shape[1]
    ranks = _ranks(F)
    ranked, terms, small, lo, hi = _compiled().rank_crowd(F, ranks, n_stop)
    cd = np.sum(terms, axis=1) / n_obj  # pymoo's sum over the objectives, row by row
    cd[small] = np.inf
    return ranked, ranks[ranked], cd, int(lo), int(hi)


def survive(
    D: NDArray[np.float64], n_var: int, n_obj: int, n_survive: int, rng: np.random.Generator
) -> Population:
    """pymoo's ``RankAndCrowding`` survival (``Survival.do`` with ``filter_infeasible``) of
    the rows ``D`` (parents then children); the survivors in pymoo's order: the feasible
    ones front by front (``NonDominatedSorting`` stops at the front that reaches
    ``n_survive``; each front in ascending rows, the last one cut to its least crowded
    designs by ``randomized_argsort``), then the infeasible ones by ascending CV."""
    n = len(D)
    n_survive = min(n_survive, n)
    CV = D[:, -3]
    feas = CV <= 0.0
    feasible = np.flatnonzero(feas)
    idx = feasible[:0]
    rank = cd = np.zeros(0)
    if len(feasible):
        k_survive = min(len(feasible), n_survive)
        Ff = D[feasible, n_var : n_var + n_obj]
        ranked, rank, cd, lo, hi = fronts(Ff, k_survive)
        if hi > k_survive:  # the last front is cut
            I = randomized_argsort(cd[lo:], order="descending", method="numpy", random_state=rng)
            keep = np.concatenate([np.arange(lo), lo + I[: k_survive - hi]])
            ranked, rank, cd = ranked[keep], rank[keep], cd[keep]
        idx = feasible[ranked]
    m = len(idx)
    if n_survive > m:
        infeasible = np.flatnonzero(~feas)
        infeasible = infeasible[np.argsort(CV[infeasible])]
        idx = np.concatenate([idx, infeasible[: n_survive - m]])
    out = D[idx]
    out[:m, -2] = rank
    out[:m, -1] = cd
    out[m:, -2] = -1.0
    out[m:, -1] = np.nan
    return Population(out, n_var, n_obj)


def tournament(pop: Population, n_select: int, rng: np.random.Generator) -> NDArray[np.intp]:
    """``TournamentSelection(binary_tournament)`` of pymoo's NSGA-II
    (``comp_by_dom_and_crowding``): ``n_select`` × 2 parents (rows of ``pop``), from
    tournaments between consecutive entries of random permutations of the population.
    Each tournament with an infeasible design goes to the smaller CV; of two feasible ones
    to the one that dominates, else to the larger crowding distance; a tie to a draw
    (pymoo's ``random_state.choice([a, b])``: one integer draw, tie after tie)."""
    n = len(pop.D)
    n_random = n_select * 2 * 2
    n_perms = math.ceil(n_random / n)
    perms = [rng.permutation(n) for _ in range(n_perms)]
    P = (np.concatenate(perms) if n_perms > 1 else perms[0])[:n_random]
    S = _compiled().tournament(P, pop.D, pop.n_var, pop.n_obj)
    for i in np.flatnonzero(S < 0).tolist():
        S[i] = P[2 * i + int(rng.integers(0, 2))]
    return S.reshape(n_select, 2)


def offspring(
    pop: Population, n_offsprings: int, xl: NDArray, xu: NDArray, rng: np.random.Generator
) -> NDArray[np.float64]:
    """pymoo's ``Mating`` of NSGA-II: tournaments, SBX, polynomial mutation; ``n_offsprings``
    children (rows)."""
    C = _compiled()
    m = math.ceil(n_offsprings / 2)
    n_var = pop.n_var
    parents = tournament(pop, m, rng)
    X = np.ascontiguousarray(pop.D[parents.T, :n_var])  # (2, matings, n_var)
    # Crossover.do: each mating crosses with probability 0.9 (then SBX._do draws its
    # exchange test, prob_exch = 1: it changes nothing) through cross_sbx
    mating = rng.random(m) < SBX_PROB
    if mating.any():
        rng.random((m, 1))
        cross, Y, B = C.sbx_a(X, rng.random((m, n_var)), SBX_PROB_VAR, 1.0e-14, xl, xu)
        k = Y.shape[1]
        rand = rng.random(k)
        exch = rng.random(k)  # drawn after cross_sbx's arithmetic, which draws nothing
        thr, A = C.sbx_b(np.power(B, _const(-(SBX_ETA + 1.0), 2 * k).reshape(2, k)), rand)
        PW = np.power(A, _const(1.0 / (SBX_ETA + 1.0), 4 * k).reshape(4, k))
        X = C.sbx_c(X, cross, Y, rand, thr, PW, exch, SBX_PROB_BIN, xl, xu, mating)
    Xc = X.reshape(2 * m, n_var)  # first children, then second children
    # Mutation.do: mut_pm on every child (each variable with probability min(0.5, 1/n)),
    # then each child keeps its mutation with probability 0.9
    mut, BS = C.pm_a(Xc, rng.random((2 * m, n_var)), min(0.5, 1 / n_var), xl, xu)
    k = BS.shape[1]
    rand = rng.random(k)
    V = C.pm_b(np.power(BS, _const(PM_ETA + 1.0, 2 * k).reshape(2, k)), rand)
    with np.errstate(invalid="ignore"):
        PV = np.power(V, _const(1.0 / (PM_ETA + 1.0), 2 * k).reshape(2, k))
    keep = rng.random(2 * m) <= PM_PROB
    return C.pm_c(Xc, mut, PV, rand, xl, xu, keep)[:n_offsprings]


def warmup() -> None:
    """Compile (or load from numba's disk cache) the loops of :mod:`~.compiled` on a tiny
    problem, so that the first generation of a run does not pay for it."""
    rng = np.random.default_rng(0)
    xl, xu = np.zeros(2), np.ones(2)
    X = rng.random((6, 2))
    F = np.column_stack([X[:, 0], 1.0 - X[:, 0] + X[:, 1]])
    G = np.column_stack([X[:, 1] - 0.8])
    pop = survive(rows(X, F, G), 2, 2, 6, rng)
    offspring(pop, 6, xl, xu, rng)


def _compiled() -> Any:
    """:mod:`vacts_design.optimize.compiled`, imported on first use (numba)."""
    global _COMPILED
    if _COMPILED is None:
        from . import compiled

        _COMPILED = compiled
    return _COMPILED


_COMPILED: Any = None
