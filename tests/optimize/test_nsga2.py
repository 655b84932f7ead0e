"""The array NSGA-II (:mod:`vacts_design.optimize.nsga2`) against pymoo's own
``NSGA2(eliminate_duplicates=False)`` run through ``ask``/``tell``: the same seed gives the
same population after every generation, bit for bit — with and without constraints,
infeasible first generations, tied violations, tied and duplicated objectives, an odd
population, a fixed variable, three objectives — and the NSGA-II engine on a model problem
gives pymoo's front."""

from __future__ import annotations

import numpy as np
import pytest
from pymoo.algorithms.moo.nsga2 import NSGA2
from pymoo.core.problem import Problem as PymooProblem
from pymoo.core.variable import get

from vacts_design.optimize import nsga2 as ops


def zdt(X: np.ndarray, n_obj: int, n_con: int, ties: bool) -> tuple[np.ndarray, np.ndarray]:
    """A ZDT1-like front (three objectives: the first variable split in two), constraints
    that leave the first generations mostly infeasible; ``ties``: objectives on a coarse
    grid (tied and duplicated values) and a violation that is the same 1.0 over half of
    the space."""
    g = 1.0 + 9.0 * X[:, 1:].mean(axis=1)
    f1 = X[:, 0]
    f2 = g * (1.0 - np.sqrt(f1 / g))
    cols = [f1, f2] if n_obj == 2 else [f1 * X[:, 1], f1 * (1 - X[:, 1]), f2]
    F = np.column_stack(cols)
    G = np.zeros((len(X), n_con))
    for k, g_k in enumerate(
        [
            0.6 - X[:, 0] - X[:, 1],  # x0 + x1 >= 0.6
            X[:, 2] - 0.4,  # x2 <= 0.4
            np.where(X[:, -1] > 0.5, 1.0, -1.0) if ties else X[:, -1] - 0.7,
        ][:n_con]
    ):
        G[:, k] = g_k
    if ties:
        F = np.round(F * 4.0) / 4.0
    return F, G


class Zdt(PymooProblem):
    def __init__(self, xl, xu, n_obj, n_con, ties):
        super().__init__(
            n_var=len(xl), n_obj=n_obj, n_ieq_constr=n_con, xl=xl, xu=xu, elementwise=False
        )
        self.args = (n_obj, n_con, ties)

    def _evaluate(self, X, out, *args, **kwargs):
        out["F"], out["G"] = zdt(X, *self.args)


def pymoo_run(seed, n, gens, xl, xu, n_obj, n_con, ties):
    problem = Zdt(xl, xu, n_obj, n_con, ties)
    algorithm = NSGA2(pop_size=n, eliminate_duplicates=False)
    algorithm.setup(problem, termination=("n_gen", gens), seed=seed, verbose=False)
    pops = []
    for _ in range(gens):
        asked = algorithm.ask()
        algorithm.evaluator.eval(problem, asked)
        algorithm.tell(infills=asked)
        pops.append(algorithm.pop.get("X", "F", "CV", "rank", "crowding"))
    return pops, algorithm.opt.get("X")


def array_run(seed, n, gens, xl, xu, n_obj, n_con, ties):
    rng = np.random.default_rng(seed)
    pop = None
    pops = []
    for _ in range(gens):
        X = ops.sample(rng, n, xl, xu) if pop is None else ops.offspring(pop, n, xl, xu, rng)
        new = ops.rows(X, *zdt(X, n_obj, n_con, ties))
        D = new if pop is None else np.concatenate([pop.D, new])
        pop = ops.survive(D, len(xl), n_obj, n, rng)
        rank = np.where(pop.rank < 0, np.nan, pop.rank)  # pymoo: no rank when infeasible
        pops.append((pop.X, pop.F, pop.CV, rank, pop.crowding))
    assert pop is not None
    return pops, pop.X[pop.optimum]


CASES = {
    # n, n_var, n_obj, n_con, ties, a fixed variable
    "unconstrained": (40, 5, 2, 0, False, False),
    "constrained": (60, 6, 2, 2, False, False),
    "ties, odd population": (25, 4, 2, 3, True, False),
    "fixed variable, three objectives": (30, 5, 3, 1, False, True),
}


@pytest.mark.parametrize("case", list(CASES))
@pytest.mark.parametrize("seed", [0, 1, 12345])
def test_the_same_populations_as_pymoo_bit_for_bit(case, seed):
    n, n_var, n_obj, n_con, ties, fixed = CASES[case]
    xl, xu = np.zeros(n_var), np.ones(n_var)
    if fixed:
        xl[1] = xu[1] = 0.5
    args = (seed, n, 12, xl, xu, n_obj, n_con, ties)
    ref, ref_opt = pymoo_run(*args)
    out, opt = array_run(*args)
    for g, (a, b) in enumerate(zip(ref, out, strict=True)):
        for name, u, v in zip(("X", "F", "CV", "rank", "crowding"), a, b, strict=True):
            u = np.asarray(u, dtype=np.float64).reshape(len(u), -1)
            v = np.asarray(v, dtype=np.float64).reshape(len(v), -1)
            assert np.array_equal(u, v, equal_nan=True), f"generation {g}: {name}"
    assert np.array_equal(ref_opt, opt)


def test_infeasible_designs_are_kept_least_violated_first():
    """All infeasible: the survivors are the least violated, ascending, without ranks."""
    rng = np.random.default_rng(3)
    X = rng.random((10, 2))
    G = np.column_stack([X[:, 0] + 1.0])
    pop = ops.survive(ops.rows(X, X.copy(), G), 2, 2, 4, rng)
    assert np.array_equal(pop.CV, np.sort(G[:, 0])[:4])
    assert (pop.rank == -1).all() and np.isnan(pop.crowding).all()
    assert len(pop.first_front) == 0 and pop.optimum.tolist() == [0]


def test_the_operators_are_nsga2s_defaults():
    """The constants this module uses are those of a fresh ``NSGA2()`` in the installed pymoo."""
    from pymoo.operators.survival.rank_and_crowding import RankAndCrowding
    from pymoo.operators.survival.rank_and_crowding.metrics import calc_crowding_distance

    a = NSGA2()
    sbx, pm = a.mating.crossover, a.mating.mutation
    assert type(sbx).__name__ == "SBX" and type(pm).__name__ == "PM"
    assert (get(sbx.prob), get(sbx.eta), get(sbx.prob_var)) == (
        ops.SBX_PROB,
        ops.SBX_ETA,
        ops.SBX_PROB_VAR,
    )
    assert (get(sbx.prob_exch), get(sbx.prob_bin)) == (1.0, ops.SBX_PROB_BIN)
    assert (get(pm.prob), get(pm.eta), pm.prob_var, pm.at_least_once) == (
        ops.PM_PROB,
        ops.PM_ETA,
        None,
        False,
    )
    assert a.mating.selection.func_comp.__name__ == "binary_tournament"
    assert type(a.survival) is RankAndCrowding and a.survival.filter_infeasible
    assert a.survival.crowding_func.function is calc_crowding_distance
