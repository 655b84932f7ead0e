"""The optimisers against independent answers: a dense grid (the ACTS of Table II peaks at
50°), scipy's own ``differential_evolution``, a Sobol sample of the same budget,
non-domination of the fronts, a checkpoint in the middle of a run, and batching across
problems; hypothesis: widening the walls never lowers γ*."""

from __future__ import annotations

import dataclasses
import pickle

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tests.support import CONFIGS
from vacts_design.model.pipeline import evaluate_batch
from vacts_design.optimize.engines import advance, make_engine, nondominated
from vacts_design.optimize.evaluate import evaluate_rows
from vacts_design.optimize.spec import load_optimization

ACTS = CONFIGS / "acts_table2.yaml"
VACTS = CONFIGS / "vacts_table2.yaml"


def study(tmp_path, name="s", system=VACTS, **doc):
    doc = {"name": "t", "system": str(system), **doc}
    p = tmp_path / f"{name}.yaml"
    p.write_text(yaml.safe_dump(doc, sort_keys=False))
    return load_optimization(p)


def solve(problems, engines=None):
    """Run engines to the end in lockstep; {pid: engine}."""
    probs = {p.pid: p for p in problems}
    engines = engines or {p.pid: make_engine(p) for p in problems}
    while not all(e.done for e in engines.values()):
        advance(engines, probs, evaluate_rows)
    return engines


def best(problem, engine):
    x = np.asarray(engine.result()["x"], dtype=np.float64)
    ev = evaluate_rows([problem], [x[None, :]])[0]
    return x, float(ev.values[0, 0]), bool(ev.feasible[0])


def test_acts_inclination_alone_is_the_grid_optimum(tmp_path, acts_table2):
    """SPEC §3: the Table II ACTS peaks at 50°; DE + polish find the dense grid's maximum."""
    opt = study(
        tmp_path,
        system=ACTS,
        optimize={
            "variables": {"cables[*].inclination": {"bounds": [5, 80]}},
            "objectives": [{"metric": "capacity_margin"}],
            "budget": 400,
            "seed": 5,
        },
    )
    (p,) = opt.problems
    x, gamma, ok = best(p, solve([p])[p.pid])
    grid = np.linspace(45.0, 55.0, 20001)  # 0.0005° apart
    g = evaluate_batch(acts_table2, {"cables[*].inclination": grid}, metrics=["capacity_margin"])
    k = int(np.argmax(g.capacity_margin))
    assert ok
    assert abs(x[0] - 50.0) <= 0.1
    assert gamma >= g.capacity_margin[k] - 1e-6
    assert gamma == pytest.approx(4.4124, abs=1e-3)


def test_de_steps_are_scipys_differential_evolution(tmp_path):
    """The engine's DE phase gives the x of ``scipy.optimize.differential_evolution`` with the
    same settings and generator, bit for bit."""
    from scipy.optimize import NonlinearConstraint, differential_evolution

    opt = study(
        tmp_path,
        set={"environment.bounds.y": [-0.7, 0.7]},
        optimize={
            "variables": {
                "cables[*].inclination": {"bounds": [5, 80]},
                "cables[0].azimuth": {"bounds": [-180, 180]},
                "cables[*].length": {"bounds": [0.3, 1.5]},
            },
            "objectives": [{"metric": "capacity_margin"}],
            "budget": 300,
            "polish": False,
            "population": 4,
            "seed": 7,
        },
    )
    (p,) = opt.problems
    e = solve([p])[p.pid]

    def f(x):
        return evaluate_rows([p], [np.asarray(x).T])[0].F[:, 0]

    def g(x):
        x = np.asarray(x)
        if x.ndim == 1:
            return evaluate_rows([p], [x[None, :]])[0].G[0]
        return evaluate_rows([p], [x.T])[0].G.T

    from vacts_design.optimize.engines import RECOMBINATION

    r = differential_evolution(
        f,
        list(zip(p.lower, p.upper, strict=True)),
        popsize=4,
        tol=0,
        atol=0,
        maxiter=e.generations,
        rng=np.random.default_rng(p.seed),
        polish=False,
        updating="deferred",
        vectorized=True,
        recombination=RECOMBINATION,
        constraints=NonlinearConstraint(g, -np.inf, 0),
    )
    assert np.array_equal(r.x, e.result()["x"])
    # identical rows of one generation are evaluated once
    assert e.population * (1 + e.generations) * 0.9 <= e.evaluations <= p.budget


@pytest.mark.parametrize("arch", ["acts", "vacts"])
def test_beats_a_sobol_sample_of_the_same_budget(tmp_path, arch):
    common = {
        "set": {"environment.bounds.y": [-0.6, 0.6]},
        "compare": [arch],
    }
    variables = {
        "cables[*].inclination": {"bounds": [5, 80]},
        "cables[0].azimuth": {"bounds": [-60, 60]},
    }
    extra = {"cables[*].length": {"bounds": [0.3, 1.5]}} if arch == "vacts" else {}
    opts = {
        "variables": {**variables, **extra},
        "objectives": [{"metric": "capacity_margin"}],
        "budget": 600,
        "seed": 2,
    }
    de = study(tmp_path, "de", optimize={**opts, "method": "de"}, **common)
    sob = study(tmp_path, "sob", optimize={**opts, "method": "sobol"}, **common)
    (p,), (q,) = de.problems, sob.problems
    _, g_de, ok_de = best(p, solve([p])[p.pid])
    e = solve([q])[q.pid]
    _, g_sob, ok_sob = best(q, e)
    assert e.evaluations == 600
    assert ok_de and ok_sob
    assert g_de >= g_sob - 1e-6


def test_fronts_are_non_dominated_and_admissible(tmp_path):
    opt = study(
        tmp_path,
        compare=["acts", "vacts"],
        optimize={
            "variables": {
                "cables[*].inclination": {"bounds": [5, 80]},
                "cables[0].azimuth": {"bounds": [-60, 60]},
            },
            "objectives": [{"metric": "capacity_margin"}, {"metric": "width_y", "sense": "min"}],
            "constraints": [{"metric": "capacity_margin", "ge": 0}],
            "budget": 480,
            "population": 4,
            "seed": 1,
        },
    )
    engines = solve(opt.problems)
    for p in opt.problems:
        assert engines[p.pid].method == "nsga2"
        X = engines[p.pid].result()["front_X"]
        ev = evaluate_rows([p], [X])[0]
        assert ev.feasible.all() and (ev.values[:, 0] >= 0).all()
        assert nondominated(ev.F).all()  # no point of the front dominates another
        assert len(engines[p.pid].history) == engines[p.pid].generations
        assert np.isfinite([h["hypervolume"] for h in engines[p.pid].history]).all()


def test_nondominated_by_hand():
    F = np.array([[1, 5], [2, 2], [3, 1], [2, 3], [2, 2], [4, 4]], dtype=float)
    assert nondominated(F).tolist() == [True, True, True, False, False, False]


@pytest.mark.parametrize("method", ["de", "sobol", "nsga2"])
def test_a_checkpoint_resumes_to_the_same_result(tmp_path, method):
    two = method == "nsga2"
    opt = study(
        tmp_path,
        set={"environment.bounds.y": [-0.8, 0.8]},
        optimize={
            "variables": {
                "cables[*].inclination": {"bounds": [5, 80]},
                "cables[1].azimuth": {"bounds": [60, 180]},
            },
            "objectives": [{"metric": "capacity_margin"}]
            + ([{"metric": "width_y", "sense": "min"}] if two else []),
            "method": method,
            "budget": 500 if method != "sobol" else 9000,
            "population": 4,
            "seed": 4,
        },
    )
    (p,) = opt.problems
    ref = solve([p])[p.pid]
    e = {p.pid: make_engine(p)}
    for _ in range(4 if method != "de" else 20):  # into the polish for de
        advance(e, {p.pid: p}, evaluate_rows)
    resumed = pickle.loads(pickle.dumps(e))
    out = solve([p], resumed)[p.pid]
    key = "front_X" if two else "x"
    assert np.array_equal(out.result()[key], ref.result()[key])
    assert repr(out.history) == repr(ref.history)  # NaN-aware, bit for bit


def test_batched_with_others_or_alone(tmp_path):
    """A problem gives the same result alone or beside others (one batch per generation)."""
    opt = study(
        tmp_path,
        set={"environment.bounds.y": [-1.0, 1.0]},
        sweep={
            "environment.bounds.y[1]": [0.5, 0.8, 1.0],
            "quadrotors[*].winches[0].drum_radius": [0.01, 0.02],
        },
        compare=["vacts"],
        optimize={
            "variables": {
                "cables[*].inclination": {"bounds": [5, 80]},
                "cables[*].length": {"bounds": [0.3, 1.5]},
            },
            "objectives": [{"metric": "capacity_margin"}],
            "budget": 200,
            "seed": 9,
        },
    )
    together = solve(opt.problems)
    for p in opt.problems[::2]:
        alone = solve([p])[p.pid]
        assert np.array_equal(alone.result()["x"], together[p.pid].result()["x"])


@settings(
    max_examples=4, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(half=st.floats(0.45, 0.9), wider=st.floats(0.02, 0.5))
def test_widening_the_walls_never_lowers_the_optimum(tmp_path, half, wider):
    def gamma_star(h):
        opt = study(
            tmp_path,
            system=ACTS,
            set={"environment.bounds.y": [-h, h]},
            optimize={
                "variables": {"cables[*].inclination": {"bounds": [5, 80]}},
                "objectives": [{"metric": "capacity_margin"}],
                "budget": 200,
                "seed": 3,
            },
        )
        (p,) = opt.problems
        _, g, ok = best(p, solve([p])[p.pid])
        return g if ok else -np.inf

    assert gamma_star(half + wider) >= gamma_star(half) - 1e-6


def test_no_admissible_design_names_the_least_infeasible(tmp_path):
    opt = study(
        tmp_path,
        set={"environment.bounds.y": [-0.2, 0.2]},  # narrower than one sphere
        optimize={
            "variables": {"cables[*].inclination": {"bounds": [5, 80]}},
            "objectives": [{"metric": "capacity_margin"}],
            "budget": 100,
        },
    )
    (p,) = opt.problems
    e = solve([p])[p.pid]
    x, _, ok = best(p, e)
    assert not ok
    from vacts_design.optimize.run import _note

    G = evaluate_rows([p], [x[None, :]])[0].G[0]
    assert _note(p, G).startswith(
        "no admissible design: the least-infeasible one breaks fits == true"
    )
    # dataclasses stay frozen: problems are values
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.budget = 3  # type: ignore[misc]
