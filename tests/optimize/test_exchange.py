"""Designs exchanged between the optimisations of a group (optimize.exchange): the picks of
a brute-force oracle (every candidate evaluated alone in every problem), own designs kept on
ties, a candidate that does not fit never taken, the cap on the rows."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from tests.support import CONFIGS
from vacts_design.optimize import exchange as EX
from vacts_design.optimize.engines import better
from vacts_design.optimize.evaluate import evaluate_rows
from vacts_design.optimize.spec import load_optimization


@pytest.fixture(scope="module")
def problems(tmp_path_factory):
    """Three corridors, 0.8, 1.2 and 2 m wide, of one VACTS optimisation over the
    inclination of its three cables and their one length."""
    doc = {
        "name": "exchange",
        "system": str(CONFIGS / "vacts_table2.yaml"),
        "compare": ["vacts"],
        "set": {"environment.bounds.y": [-1.5, 1.5], "environment.clearance": 0.1},
        "sweep": {
            "environment.bounds.y[0]": [-0.4, -0.6, -1.0],
            "environment.bounds.y[1]": [0.4, 0.6, 1.0],
        },
        "zip": [["environment.bounds.y[0]", "environment.bounds.y[1]"]],
        "optimize": {
            "variables": {
                "cables[*].inclination": {"bounds": [5, 85]},
                "cables[*].length": {"bounds": [0.3, 1.5]},
            },
            "objectives": [{"metric": "capacity_margin", "sense": "max"}],
            "budget": 100,
        },
    }
    p = tmp_path_factory.mktemp("exchange") / "study.yaml"
    p.write_text(yaml.safe_dump(doc, sort_keys=False))
    opt = load_optimization(p)
    assert len(opt.problems) == 3 and len({q.group for q in opt.problems}) == 1
    return list(opt.problems)


def _oracle(problems, X):
    """For each problem: the index of the problem whose design it takes, by evaluating every
    distinct design alone there (Lampinen's rule, own design first, TOLERANCE)."""
    picks = []
    for k, p in enumerate(problems):
        ev = [evaluate_rows([p], [np.asarray(x)[None, :]])[0] for x in X]
        f = [float(e.F[0, 0]) for e in ev]
        v = [float(np.maximum(e.G[0], 0).sum()) for e in ev]
        best = k
        for i in range(len(X)):
            if np.array_equal(X[i], X[k]) or any(np.array_equal(X[i], X[j]) for j in range(i)):
                continue
            margin = f[best] - EX.TOLERANCE if v[best] <= 0 and v[i] <= 0 else f[best]
            if better(f[i], v[i], margin, v[best]):
                best = i
        picks.append(best)
    return picks


@pytest.mark.parametrize(
    "designs",
    [  # (inclination °, cable length m) of each problem's optimum
        [[40, 0.4], [30, 0.8], [20, 1.5]],  # fits nothing; the 1.2 and 2 m; the 2 m only
        [[30, 0.8], [30, 0.8], [20, 1.2]],  # two problems, one design
        [[40, 0.4], [40, 0.4], [60, 0.4]],  # nothing fits anywhere: the least infeasible
    ],
)
def test_each_problem_takes_what_a_brute_force_oracle_takes(problems, designs):
    X = [np.asarray(d, dtype=float) for d in designs]
    ex = EX.exchange(problems, X, "<test>")
    assert list(ex.source) == _oracle(problems, X)
    for k, s in enumerate(ex.source):
        assert np.array_equal(ex.x[k], X[s])
    assert ex.candidates == len({x.tobytes() for x in X}) and ex.rows == 3 * ex.candidates
    assert ex.adopted == sum(1 for k, s in enumerate(ex.source) if s != k)
    # own_values: the objective of the problem's own design, evaluated there
    for k, p in enumerate(problems):
        alone = evaluate_rows([p], [X[k][None, :]])[0]
        np.testing.assert_array_equal(ex.own_values[k], alone.values[0])


def test_a_better_design_that_does_not_fit_is_not_taken_and_ties_keep_their_own(problems):
    designs = {"none": [40, 0.4], "short": [30, 0.8], "steep": [20, 1.2], "long": [20, 1.5]}
    X = {k: np.asarray(v, dtype=float) for k, v in designs.items()}
    ev = {k: [evaluate_rows([p], [x[None, :]])[0] for p in problems] for k, x in X.items()}
    fits = {k: [bool((e.G[0] <= 0).all()) for e in evs] for k, evs in ev.items()}
    gamma = {k: float(evs[0].values[0, 0]) for k, evs in ev.items()}
    # the premises (corridors 0.8, 1.2, 2 m): a steeper formation keeps more margin; a
    # longer cable does not change γ but widens the formation
    assert fits == {
        "none": [False, False, False],
        "short": [False, True, True],
        "steep": [False, True, True],
        "long": [False, False, True],
    }
    assert gamma["steep"] == gamma["long"] > gamma["short"]
    ex = EX.exchange(problems, [X["none"], X["short"], X["long"]], "<test>")
    assert ex.source[1:] == (1, 2)  # the 1.2 m corridor does not take what does not fit
    ex = EX.exchange(problems, [X["none"], X["none"], X["steep"]], "<test>")
    assert ex.source[1:] == (2, 2) and ex.adopted >= 1  # it takes what fits and is better
    # equal γ: the widest corridor keeps its own design (also when another problem ended
    # with the same one), the 1.2 m corridor takes the steep design from the 0.8 m one
    ex = EX.exchange(problems, [X["steep"], X["long"], X["long"]], "<test>")
    assert ex.source == (0, 0, 2)
    ex = EX.exchange(problems, [X["short"], X["steep"], X["long"]], "<test>")
    assert ex.source[1:] == (1, 2)


def test_beyond_the_row_cap_the_best_designs_are_the_candidates(problems, monkeypatch):
    X = [np.array([40.0, 0.4]), np.array([30.0, 0.8]), np.array([20.0, 1.5])]
    monkeypatch.setattr(EX, "MAX_ROWS", 3)  # one candidate per problem
    ex = EX.exchange(problems, X, "<test>")
    assert ex.candidates == 1 and ex.rows == 3
    # the candidate: the design whose own evaluation is best (admissible first)
    own = [evaluate_rows([p], [x[None, :]])[0] for p, x in zip(problems, X, strict=True)]
    key = [(float(np.maximum(e.G[0], 0).sum()), float(e.F[0, 0]), i) for i, e in enumerate(own)]
    winner = min(key)[2]
    for k in range(3):  # each problem: its own design or that one, whichever is better there
        assert ex.source[k] in (k, winner)
        np.testing.assert_array_equal(ex.own_values[k], own[k].values[0])
