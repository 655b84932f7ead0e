"""The optimisers, stepped one generation at a time so that many problems advance in lockstep
and every generation of every problem goes through one batched evaluation.

Each engine holds one problem's state (picklable: a checkpoint between steps is the engine
itself) and offers :meth:`Engine.request`: try to take one step; return the rows (designs)
it still needs evaluated, or None once the step is complete.  The driver
(:func:`advance`) gathers the rows of every problem, evaluates them together
(:func:`vacts_design.optimize.evaluate.evaluate_rows`), hands them to each engine's
:class:`Oracle` (the cache of the step in progress, which raises :class:`Pending` for rows it
has not got) and asks again, until every engine has completed its step.

- :class:`DEEngine` — ``scipy.optimize``'s differential evolution (``best1bin``, dithered
  mutation, crossover :data:`RECOMBINATION`, ``updating='deferred'``, ``vectorized=True``,
  ``polish=False``, constraints as a ``NonlinearConstraint`` ``G ≤ 0``: Lampinen's
  feasibility rules, not penalties), its
  solver stepped one generation at a time with the evaluation taken out (ask the rows, tell
  their energies and violations); then :class:`PolishEngine`, a bounded compass search from
  the best member (2N points per step, halving the step when no point improves), with the
  same feasibility rules.
- :class:`NSGA2Engine` — pymoo's NSGA-II (``NSGA2(eliminate_duplicates=False)``, its
  default operators), one generation per step, on arrays: :mod:`~.nsga2` gives pymoo's
  populations bit for bit without its per-design ``Individual`` objects.
- :class:`SobolEngine` — a scrambled Sobol sample of the budget
  (``scipy.stats.qmc.Sobol(scramble=True)``), evaluated in chunks.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .evaluate import Evaluation
from .spec import Problem

__all__ = [
    "DEEngine",
    "Engine",
    "NSGA2Engine",
    "Oracle",
    "Pending",
    "PolishEngine",
    "SobolEngine",
    "advance",
    "better",
    "hypervolume",
    "make_engine",
    "nondominated",
]

#: DE crossover probability: 0.9 rather than scipy's 0.7, for problems whose variables are
#: coupled (the cables' angles and lengths through the formation's geometry); measured on the
#: constrained-width VACTS: mean γ* over 3 seeds 1.15 N against 0.82 N at 0.7.
RECOMBINATION = 0.9
#: Phases of a history row.
PHASES = ("de", "polish", "nsga2", "sobol")
#: Rows per step of a Sobol sample.
SOBOL_CHUNK = 4096


class Pending(Exception):
    """Raised by an :class:`Oracle` asked for rows it has not got (noted in ``missing``)."""


class Oracle:
    """The evaluated rows of the step in progress of one problem (empty between steps).

    Rows are kept in the blocks they were evaluated in: a lookup of exactly a block (the
    usual case: an engine asks again for the rows it was missing) is one array comparison;
    any other lookup goes row by row.
    """

    def __init__(self, n_obj: int, n_con: int):
        self.n_obj, self.n_con = n_obj, n_con
        self.clear()

    def clear(self) -> None:
        self.blocks: list[tuple[NDArray, NDArray, NDArray, NDArray]] = []
        self._index: dict[bytes, tuple[int, int]] | None = None
        self.missing: NDArray | None = None

    def _rows(self) -> dict[bytes, tuple[int, int]]:
        if self._index is None:
            self._index = {}
            for k, (X, *_) in enumerate(self.blocks):
                for r, row in enumerate(X):
                    self._index.setdefault(row.tobytes(), (k, r))
        return self._index

    def lookup(self, P: NDArray) -> tuple[NDArray, NDArray, NDArray]:
        """(F, G, values) of rows ``P`` (S, N); Pending if some are not evaluated yet."""
        P = np.ascontiguousarray(P, dtype=np.float64)
        for X, F, G, V in self.blocks:
            if X.shape == P.shape and np.array_equal(X, P):
                return F, G, V
        if not self.blocks:  # nothing yet: every row (their block then matches P itself)
            self.missing = P.copy()
            raise Pending(len(P))
        index = self._rows()
        where = [index.get(row.tobytes()) for row in P]
        lost = [r for r, w in enumerate(where) if w is None]
        if lost:
            _, first = np.unique(P[lost], axis=0, return_index=True)
            self.missing = P[lost][np.sort(first)]
            raise Pending(len(self.missing))
        S = len(P)
        F = np.empty((S, self.n_obj))
        G = np.empty((S, self.n_con))
        V = np.empty((S, self.n_obj))
        for s, w in enumerate(where):
            assert w is not None
            _, Fb, Gb, Vb = self.blocks[w[0]]
            F[s], G[s], V[s] = Fb[w[1]], Gb[w[1]], Vb[w[1]]
        return F, G, V

    def take_missing(self) -> NDArray:
        rows = self.missing if self.missing is not None else np.zeros((0, 0))
        self.missing = None
        return rows

    def fill(self, X: NDArray, ev: Evaluation) -> None:
        X = np.ascontiguousarray(X, dtype=np.float64)
        self.blocks.append((X, ev.F, ev.G, ev.values))
        self._index = None

    # scipy's vectorized calling conventions: x has shape (N, S)
    def objective(self, x: NDArray) -> NDArray:
        return self.lookup(np.asarray(x).T)[0][:, 0]

    def constraint(self, x: NDArray) -> NDArray:
        x = np.asarray(x)
        if x.ndim == 1:  # scipy counts the constraint components on one point at set-up
            return np.zeros(self.n_con)
        return self.lookup(x.T)[1].T

    def __getstate__(self) -> dict:  # checkpoints hold no rows
        return {"n_obj": self.n_obj, "n_con": self.n_con}

    def __setstate__(self, state: dict) -> None:
        self.n_obj, self.n_con = state["n_obj"], state["n_con"]
        self.clear()


def better(f1: float, v1: float, f2: float, v2: float) -> bool:
    """Lampinen's rule: is (energy f1, total violation v1) strictly better than (f2, v2)?
    A feasible design (v = 0) beats an infeasible one; two feasible ones compare energies,
    two infeasible ones their violations."""
    if v1 <= 0 and v2 <= 0:
        return f1 < f2
    if v1 <= 0 < v2:
        return True
    if v2 <= 0 < v1:
        return False
    return v1 < v2


def hypervolume(F: NDArray, ref: NDArray) -> float:
    """Hypervolume of points F (minimised) below ``ref``: exact sweep in 2-D (the points by
    the first objective, each adding the strip below the lowest second objective so far,
    summed in that order), pymoo's indicator beyond."""
    F = np.asarray(F, dtype=np.float64)
    F = F[(F < ref).all(axis=1)]
    if len(F) == 0:
        return 0.0
    if F.shape[1] == 2:
        P = F[np.lexsort((F[:, 1], F[:, 0]))]
        x, y = P[:, 0], P[:, 1]
        low = np.minimum.accumulate(np.concatenate(([float(ref[1])], y[:-1])))
        step = y < low
        strips = (float(ref[0]) - x[step]) * (low[step] - y[step])
        return float(np.cumsum(strips)[-1]) if len(strips) else 0.0
    from pymoo.indicators.hv import HV

    return float(HV(ref_point=ref)(F))


def nondominated(F: NDArray) -> NDArray[np.bool_]:
    """Mask of the rows of F (minimised) that no other row dominates (duplicates: the first)."""
    F = np.asarray(F, dtype=np.float64)
    n = len(F)
    keep = np.ones(n, dtype=bool)
    for i in range(n):
        if not keep[i]:
            continue
        le = (F <= F[i]).all(axis=1)
        lt = (F < F[i]).any(axis=1)
        if np.any(le & lt):
            keep[i] = False
            continue
        same = (F == F[i]).all(axis=1)
        same[: i + 1] = False
        keep[same] = False
    return keep


class Engine:
    """One problem's optimiser (see the module docstring)."""

    method = "?"

    @property
    def members(self) -> int | None:
        """Designs per generation as run (the study's ``population`` adjusted to the
        budget and to the method's least), None for a method without generations."""
        return None

    def __init__(self, problem: Problem):
        self.oracle = Oracle(len(problem.objectives), len(problem.constraints) + 1)
        self.budget = problem.budget
        self.evaluations = 0
        self.generation = 0
        self.done = False
        # the history as rows of floats (generation, evaluations, best, feasible fraction,
        # hypervolume, phase code), doubled when full: a checkpoint pickles one array
        self._hist = np.empty((16, 6))
        self._n_hist = 0
        #: objective value = sign * energy (first objective)
        self.sign = -1.0 if problem.objectives[0].sense == "max" else 1.0

    def request(self) -> NDArray | None:
        raise NotImplementedError

    def filled(self, X: NDArray, ev: Evaluation) -> None:
        self.oracle.fill(X, ev)
        self.evaluations += len(X)

    def result(self) -> dict[str, Any]:
        raise NotImplementedError

    def _record(
        self, best: float, feasible_fraction: float, hv: float = float("nan"), phase: str = ""
    ) -> None:
        if self._n_hist == len(self._hist):
            self._hist = np.concatenate([self._hist, np.empty_like(self._hist)])
        code = PHASES.index(phase or self.method)
        row = (self.generation, self.evaluations, best, feasible_fraction, hv, code)
        self._hist[self._n_hist] = row
        self._n_hist += 1

    @property
    def history(self) -> list[dict[str, Any]]:
        """One dict per finished step: generation, evaluations, best (objective of the best
        admissible design, NaN if none), feasible_fraction, hypervolume, phase."""
        out = []
        for g, n, b, f, h, c in self._hist[: self._n_hist].tolist():
            out.append(
                {
                    "generation": int(g),
                    "evaluations": int(n),
                    "best": b,
                    "feasible_fraction": f,
                    "hypervolume": h,
                    "phase": PHASES[int(c)],
                }
            )
        return out

    @property
    def last_best(self) -> float:
        return float(self._hist[self._n_hist - 1, 2]) if self._n_hist else float("nan")


# --------------------------------------------------------------------------------------
# differential evolution
# --------------------------------------------------------------------------------------
#: What changes in scipy's solver from one generation to the next (a checkpoint keeps it).
_DE_STATE = (
    "population",
    "population_energies",
    "feasible",
    "constraint_violation",
    "scale",
    "_random_population_index",
)


def _accept(e_t, f_t, cv_t, e_o, f_o, cv_o) -> NDArray[np.bool_]:
    """scipy's ``_accept_trial`` (Lampinen's rules) for a whole population at once: both
    feasible, the lower energy; a feasible trial over an infeasible member; an infeasible
    trial that violates no constraint more."""
    f_t, f_o = np.asarray(f_t, dtype=bool), np.asarray(f_o, dtype=bool)
    both = f_t & f_o
    return np.where(
        both,
        e_t <= e_o,
        np.where(f_t & ~f_o, True, ~f_t & (cv_t <= cv_o).all(axis=1)),
    )


class DEEngine(Engine):
    """scipy's differential evolution stepped by generation, then the bounded polish.

    The solver (``DifferentialEvolutionSolver``, what ``differential_evolution`` runs) makes
    the trial population of a generation and selects the survivors with its own methods
    (``_mutate_many``, ``_ensure_constraint``, ``_accept_trial``,
    ``_promote_lowest_energy``), in the order of its ``updating='deferred'`` ``__next__``;
    only the evaluation is taken out of it (ask: the rows; tell: their energies and
    violations), so that it can be batched with other problems.  A test checks that the
    result is that of ``differential_evolution`` with the same settings and generator.
    """

    method = "de"

    @property
    def members(self) -> int | None:
        return int(self.population)

    def __init__(self, problem: Problem):
        super().__init__(problem)
        N = problem.n_var
        polish = 0
        if problem.polish:
            polish = min(max(8 * N, problem.budget // 5), 400 * N, problem.budget // 2)
        de_budget = problem.budget - polish
        popsize = max(1, problem.population)
        while popsize > 1 and 2 * max(5, popsize * N) > de_budget:
            popsize -= 1
        S = max(5, popsize * N)
        self.population = S
        #: generations after the initial population
        self.generations = max(1, (de_budget - S) // S)
        self.polish_budget = problem.budget - S * (1 + self.generations)
        self.polish_enabled = problem.polish
        self.lower, self.upper = problem.lower, problem.upper
        self._popsize = popsize
        self._seed = problem.seed
        self.solver = self._build_solver()
        self._trial: NDArray | None = None  # the trial population asked for (unit cube)
        self.polisher: PolishEngine | None = None

    def _build_solver(self) -> Any:
        from scipy.optimize import Bounds, NonlinearConstraint
        from scipy.optimize._differentialevolution import (  # type: ignore[attr-defined]  # scipy-stubs omit the solver class (private: what differential_evolution runs)
            DifferentialEvolutionSolver,
        )

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # no polish: scipy need not warn about it
            return DifferentialEvolutionSolver(
                self.oracle.objective,
                Bounds(self.lower, self.upper),
                popsize=self._popsize,
                tol=0.0,
                atol=0.0,
                maxiter=1 << 30,
                maxfun=np.inf,
                rng=np.random.default_rng(self._seed),
                polish=False,
                init="latinhypercube",
                updating="deferred",
                vectorized=True,
                strategy="best1bin",
                mutation=(0.5, 1.0),
                recombination=RECOMBINATION,
                constraints=NonlinearConstraint(self.oracle.constraint, -np.inf, 0.0),
            )

    # a checkpoint holds the solver's state, not the solver (scipy's holds local functions)
    def __getstate__(self) -> dict[str, Any]:
        state = {k: v for k, v in self.__dict__.items() if k != "solver"}
        s = self.solver
        state["_solver_state"] = {k: np.copy(getattr(s, k)) for k in _DE_STATE}
        state["_solver_state"]["rng"] = s.random_number_generator.bit_generator.state
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        snap = state.pop("_solver_state")
        self.__dict__.update(state)
        self.solver = self._build_solver()
        s = self.solver
        for k in _DE_STATE:
            setattr(s, k, snap[k])
        s.random_number_generator.bit_generator.state = snap["rng"]
        if self.polisher is not None:
            self.polisher.oracle = self.oracle

    def _ask(self) -> NDArray:
        """The rows of this generation: the initial population, then the trials (scipy's
        deferred ``__next__``: dithered scale, mutation and crossover, bounds)."""
        s = self.solver
        if self.generation == 0:
            return s._scale_parameters(s.population)
        if self._trial is None:
            if s.dither is not None:
                s.scale = s.random_number_generator.uniform(s.dither[0], s.dither[1])
            trial = s._mutate_many(np.arange(s.num_population_members))
            s._ensure_constraint(trial)
            self._trial = trial
        return s._scale_parameters(self._trial)

    def _tell(self, F: NDArray, G: NDArray) -> None:
        s = self.solver
        cv = np.maximum(G, 0.0)  # scipy's excess over NonlinearConstraint(-inf, 0)
        feasible = ~(np.sum(cv, axis=1) > 0)
        energies = np.full(s.num_population_members, np.inf)
        energies[feasible] = F[feasible, 0]
        if self.generation == 0:
            s.feasible, s.constraint_violation = feasible, cv
            s.population_energies = energies
            s._promote_lowest_energy()
            return
        loc = _accept(
            energies, feasible, cv, s.population_energies, s.feasible, s.constraint_violation
        )
        assert self._trial is not None
        s.population = np.where(loc[:, np.newaxis], self._trial, s.population)
        s.population_energies = np.where(loc, energies, s.population_energies)
        s.feasible = np.where(loc, feasible, s.feasible)
        s.constraint_violation = np.where(loc[:, np.newaxis], cv, s.constraint_violation)
        s._promote_lowest_energy()
        self._trial = None

    def request(self) -> NDArray | None:
        if self.polisher is not None:
            X = self.polisher.request()
            if X is None:
                self._record_polish()
            return X
        X = self._ask()
        try:
            F, G, _ = self.oracle.lookup(X)
        except Pending:
            return self.oracle.take_missing()
        self._tell(F, G)
        self.oracle.clear()
        self._record_de()
        self.generation += 1
        if self.generation > self.generations:
            if self.polish_enabled and self.polish_budget >= 2 * len(self.lower):
                self._start_polish()
            else:
                self.done = True
        return None

    def filled(self, X: NDArray, ev: Evaluation) -> None:
        if self.polisher is not None:
            self.polisher.filled(X, ev)
            self.evaluations += len(X)
            return
        super().filled(X, ev)

    def best_member(self) -> tuple[NDArray, float, NDArray]:
        """(x, energy, constraint violations) of the population's best member."""
        s = self.solver
        x = s._scale_parameters(s.population[0])
        return (
            np.asarray(x, dtype=np.float64),
            float(s.population_energies[0]),
            s.constraint_violation[0],
        )

    def _record_de(self) -> None:
        s = self.solver
        ok = np.asarray(s.feasible, dtype=bool)
        best = self.sign * float(s.population_energies[0]) if ok[0] else float("nan")
        self._record(best, float(ok.mean()))

    def _start_polish(self) -> None:
        x, f, cv = self.best_member()  # f is inf when no member is feasible
        self.polisher = PolishEngine.start(
            self.oracle, x, f, float(np.sum(cv)), self.lower, self.upper, self.polish_budget
        )
        if self.polisher.done:
            self.done = True

    def _record_polish(self) -> None:
        assert self.polisher is not None
        p = self.polisher
        self.oracle.clear()
        self.generation += 1
        best = self.sign * p.f if p.v <= 0 else float("nan")
        self._record(best, float("nan"), phase="polish")
        if p.done:
            self.done = True

    def result(self) -> dict[str, Any]:
        if self.polisher is not None:
            return {"x": self.polisher.x.copy(), "evaluations": self.evaluations}
        return {"x": self.best_member()[0], "evaluations": self.evaluations}


class PolishEngine:
    """Bounded compass search: polls ``x ± h_i e_i`` (clipped to the bounds, 2N points in one
    batch), moves to the best poll point if it is better (Lampinen's rules), else halves
    every ``h_i``; stops at ``h_i < 1e-10 (upper_i - lower_i)`` or when its budget is spent.
    Starts with ``h_i = 0.05 (upper_i - lower_i)``."""

    def __init__(self, oracle: Oracle, x, f, v, lower, upper, budget):
        self.oracle = oracle
        self.x = np.asarray(x, dtype=np.float64).copy()
        self.f, self.v = float(f), float(v)
        self.lower = np.asarray(lower, dtype=np.float64)
        self.upper = np.asarray(upper, dtype=np.float64)
        self.h = 0.05 * (self.upper - self.lower)
        self.budget = int(budget)
        self.used = 0
        self.done = False

    @classmethod
    def start(cls, oracle, x, f, v, lower, upper, budget) -> PolishEngine:
        out = cls(oracle, x, f, v, lower, upper, budget)
        out._check_done()
        return out

    def _polls(self) -> NDArray:
        N = len(self.x)
        P = np.repeat(self.x[None, :], 2 * N, axis=0)
        for i in range(N):
            P[2 * i, i] = min(self.x[i] + self.h[i], self.upper[i])
            P[2 * i + 1, i] = max(self.x[i] - self.h[i], self.lower[i])
        keep = (P != self.x[None, :]).any(axis=1)
        return P[keep]

    def _check_done(self) -> None:
        tiny = np.all(self.h < 1e-10 * (self.upper - self.lower))
        if tiny or self.budget - self.used < 2 * len(self.x):
            self.done = True

    def request(self) -> NDArray | None:
        P = self._polls()
        if len(P) == 0:
            self.h = self.h / 2
            self._check_done()
            return None
        try:
            F, G, _ = self.oracle.lookup(P)
        except Pending:
            return self.oracle.take_missing()
        viol = np.maximum(G, 0.0).sum(axis=1)
        best = None
        for k in range(len(P)):
            cur = (self.f, self.v) if best is None else (F[best, 0], viol[best])
            if better(F[k, 0], viol[k], *cur):
                best = k
        if best is not None:
            self.x, self.f, self.v = P[best].copy(), float(F[best, 0]), float(viol[best])
        else:
            self.h = self.h / 2
        self._check_done()
        return None

    def filled(self, X: NDArray, ev: Evaluation) -> None:
        self.oracle.fill(X, ev)
        self.used += len(X)


# --------------------------------------------------------------------------------------
# NSGA-II
# --------------------------------------------------------------------------------------
def _nsga2() -> Any:
    """:mod:`vacts_design.optimize.nsga2`, imported on first use (pymoo and moocore)."""
    global _NSGA2
    if _NSGA2 is None:
        from . import nsga2

        _NSGA2 = nsga2
    return _NSGA2


_NSGA2: Any = None


class NSGA2Engine(Engine):
    """pymoo's NSGA-II, one generation per step: the offspring asked
    (:func:`~vacts_design.optimize.nsga2.offspring`, the first generation a uniform sample),
    evaluated in the batch, then the survival (:func:`~vacts_design.optimize.nsga2.survive`).
    :mod:`vacts_design.optimize.nsga2` is pymoo's algorithm on arrays: the populations of
    ``NSGA2(pop_size, eliminate_duplicates=False)`` seeded alike, bit for bit, without its
    per-individual objects (a test runs both)."""

    method = "nsga2"

    @property
    def members(self) -> int | None:
        return int(self.pop_size)

    def __init__(self, problem: Problem):
        super().__init__(problem)
        pop = max(8, problem.population * 10)
        pop = min(pop, max(8, problem.budget // 4))
        self.pop_size = pop
        self.generations = max(1, problem.budget // pop)
        self.lower = np.asarray(problem.lower, dtype=np.float64)
        self.upper = np.asarray(problem.upper, dtype=np.float64)
        # pymoo's Algorithm.setup: default_rng(seed); the seed as NSGA2Engine gave it to pymoo
        self.rng = np.random.default_rng(problem.seed % (2**32))
        # duplicates cost one evaluation each in the oracle (identical rows are evaluated
        # once), so, as before, no duplicate elimination
        self.pop: Any = None  # nsga2.Population after the last survival
        self._X: NDArray | None = None  # the offspring asked for
        self.ref_point: NDArray | None = None

    def request(self) -> NDArray | None:
        ops = _nsga2()
        if self._X is None:
            if self.pop is None:
                self._X = ops.sample(self.rng, self.pop_size, self.lower, self.upper)
            else:
                self._X = ops.offspring(self.pop, self.pop_size, self.lower, self.upper, self.rng)
        try:
            F, G, _ = self.oracle.lookup(self._X)
        except Pending:
            return self.oracle.take_missing()
        new = ops.rows(self._X, F, G)
        n_var, n_obj = len(self.lower), F.shape[1]
        if self.pop is None:
            self.pop = ops.survive(new, n_var, n_obj, len(new), self.rng)
        else:
            D = np.concatenate([self.pop.D, new])
            self.pop = ops.survive(D, n_var, n_obj, self.pop_size, self.rng)
        self._X = None
        self.oracle.clear()
        self.generation += 1
        self._record_front(float((new[:, -3] <= 0.0).mean()) if len(new) else float("nan"))
        if self.generation >= self.generations or self.evaluations + self.pop_size > self.budget:
            self.done = True
        return None

    def front(self) -> tuple[NDArray, NDArray, NDArray]:
        """(X, F, G) of pymoo's ``opt``: the first front of the population (the least
        violated design when none is feasible)."""
        p = self.pop
        if p is None:
            return np.zeros((0, len(self.lower))), np.zeros((0, 0)), np.zeros((0, 0))
        D = p.D[p.optimum]
        return D[:, : p.n_var], D[:, p.n_var : p.n_var + p.n_obj], D[:, p.n_var + p.n_obj : -3]

    def _record_front(self, feasible_fraction: float) -> None:
        """Best first objective and hypervolume of the current front (its feasible designs:
        all of it, or none); the feasible fraction of the generation's offspring."""
        p = self.pop
        k = p.first_front
        hv = best = float("nan")
        if len(k):
            Ff = p.F[k]
            if self.ref_point is None:
                span = np.maximum(Ff.max(axis=0) - Ff.min(axis=0), 1e-9)
                self.ref_point = Ff.max(axis=0) + 0.1 * span
            hv = hypervolume(Ff, self.ref_point)
            best = self.sign * float(Ff[:, 0].min())
        self._record(best, feasible_fraction, hv)

    def result(self) -> dict[str, Any]:
        X, _, _ = self.front()
        _, first = np.unique(X, axis=0, return_index=True)  # a duplicate of pymoo's once
        return {"front_X": X[np.sort(first)], "evaluations": self.evaluations}


# --------------------------------------------------------------------------------------
# Sobol
# --------------------------------------------------------------------------------------
class SobolEngine(Engine):
    """A scrambled Sobol sample of the whole budget, in chunks of :data:`SOBOL_CHUNK`."""

    method = "sobol"

    def __init__(self, problem: Problem):
        super().__init__(problem)
        from scipy.stats import qmc

        self.sampler = qmc.Sobol(d=problem.n_var, scramble=True, rng=problem.seed)
        self.lower, self.upper = problem.lower, problem.upper
        self.multi = len(problem.objectives) > 1
        self._chunk: NDArray | None = None
        self.best: tuple[NDArray, float, float] | None = None  # x, energy, violation
        self.archive: NDArray = np.zeros((0, problem.n_var))
        self.archive_F: NDArray = np.zeros((0, len(problem.objectives)))

    def request(self) -> NDArray | None:
        if self._chunk is None:
            from scipy.stats import qmc

            n = min(SOBOL_CHUNK, self.budget - self.evaluations)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # a sample size that is not a power of 2
                self._chunk = qmc.scale(self.sampler.random(n), self.lower, self.upper)
        try:
            F, G, _ = self.oracle.lookup(self._chunk)
        except Pending:
            return self.oracle.take_missing()
        viol = np.maximum(G, 0.0).sum(axis=1)
        feas = viol <= 0
        if self.multi:
            X = np.concatenate([self.archive, self._chunk[feas]])
            Fa = np.concatenate([self.archive_F, F[feas]])
            keep = nondominated(Fa) if len(Fa) else np.zeros(0, bool)
            self.archive, self.archive_F = X[keep], Fa[keep]
        for k in range(len(self._chunk)):
            cur = self.best
            if cur is None or better(F[k, 0], viol[k], cur[1], cur[2]):
                self.best = (self._chunk[k].copy(), float(F[k, 0]), float(viol[k]))
        self._chunk = None
        self.oracle.clear()
        self.generation += 1
        assert self.best is not None
        value = self.sign * self.best[1] if self.best[2] <= 0 else float("nan")
        self._record(value, float(feas.mean()))
        if self.evaluations >= self.budget:
            self.done = True
        return None

    def result(self) -> dict[str, Any]:
        assert self.best is not None
        out: dict[str, Any] = {"x": self.best[0].copy(), "evaluations": self.evaluations}
        if self.multi:
            out["front_X"] = self.archive.copy()
        return out


def make_engine(problem: Problem) -> Engine:
    """The engine of ``problem.method``."""
    kinds: dict[str, Callable[[Problem], Engine]] = {
        "de": DEEngine,
        "nsga2": NSGA2Engine,
        "sobol": SobolEngine,
    }
    return kinds[problem.method](problem)


def advance(
    engines: Mapping[str, Engine],
    problems: Mapping[str, Problem],
    evaluate: Callable[[list[Problem], list[NDArray]], list[Evaluation]],
) -> int:
    """One step of every engine that is not done; rows of one group are evaluated together.
    Returns the number of rows evaluated."""
    waiting = [pid for pid, e in engines.items() if not e.done]
    rows = 0
    while waiting:
        needs: dict[str, NDArray] = {}
        for pid in waiting:
            X = engines[pid].request()
            if X is not None:
                needs[pid] = X
        waiting = [pid for pid in waiting if pid in needs]
        by_group: dict[str, list[str]] = {}
        for pid in needs:
            by_group.setdefault(problems[pid].group, []).append(pid)
        for pids in by_group.values():
            evs = evaluate([problems[p] for p in pids], [needs[p] for p in pids])
            for p, ev in zip(pids, evs, strict=True):
                engines[p].filled(needs[p], ev)
                rows += len(needs[p])
    return rows
