"""Optimisation study files: validation messages (one line naming the file and the key path,
before anything is computed) and the problems a study poses."""

from __future__ import annotations

import contextlib
import io

import pytest
import yaml

from tests.support import CONFIGS, STUDIES
from vacts_design.base.errors import StudyError
from vacts_design.cli import main
from vacts_design.optimize.spec import load_optimization

TABLE2 = CONFIGS / "vacts_table2.yaml"
BASE = {
    "variables": {"cables[*].inclination": {"bounds": [5, 80]}},
    "objectives": [{"metric": "capacity_margin", "sense": "max"}],
    "budget": 200,
}

TWO = [{"metric": "capacity_margin"}, {"metric": "width_y", "sense": "min"}]


def write(tmp_path, optimize=None, **top):
    doc = {"name": "t", "system": str(TABLE2), **top, "optimize": {**BASE, **(optimize or {})}}
    p = tmp_path / "opt.yaml"
    p.write_text(yaml.safe_dump(doc, sort_keys=False))
    return p


@pytest.mark.parametrize(
    ("optimize", "top", "where", "expected"),
    [
        (
            {"objectives": [{"metric": "nonsense"}]},
            {},
            "optimize.objectives[0].metric",
            "expected a metric (capacity_margin",
        ),
        (
            {"variables": {"cables[*].inclination": {"bounds": [-5, 80]}}},
            {},
            "optimize.variables['cables[*].inclination'].bounds",
            "expected values the system accepts (cables[0].inclination: numbers in [0, 180]",
        ),
        (
            {"variables": {"cables[*].inclination": {"choices": [40, 50]}}},
            {},
            "optimize.variables['cables[*].inclination'].choices",
            "expected bounds: [lower, upper] (cables[*].inclination is a number key; choices",
        ),
        (
            {"variables": {"quadrotors[*].winches[0].exit": {"bounds": [0, 1]}}},
            {},
            "optimize.variables['quadrotors[*].winches[0].exit'].bounds",
            "use choices",
        ),
        (
            {"constraints": [{"metric": "width_y", "eq": True}]},
            {},
            "optimize.constraints[0].eq",
            "expected ge or le (width_y is a number; eq applies to fits, feasible)",
        ),
        (
            {},
            {"set": {"cables[*].inclination": 40}},
            "optimize.variables['cables[*].inclination']",
            "expected a key path that set does not fix ('cables[*].inclination' is in set)",
        ),
        (
            {"variables": {"cables[0].inclination": {"bounds": [5, 80]}}},
            {"sweep": {"cables[*].inclination": [30, 40]}},
            "optimize.variables['cables[0].inclination']",
            "expected a key path that sweep does not set",
        ),
        ({"method": "nsga3"}, {}, "optimize.method", "NSGA-III is not offered"),
        (
            {
                "method": "de",
                "objectives": [
                    {"metric": "capacity_margin"},
                    {"metric": "width_y", "sense": "min"},
                ],
            },
            {},
            "optimize.method",
            "de takes one objective",
        ),
        ({"method": "nsga2"}, {}, "optimize.method", "nsga2 needs two or more objectives"),
        ({"budget": 5}, {}, "optimize.budget", "at least 10 design evaluations"),
        (
            {"variables": {"cables[*].inclination": {"bounds": [50, 40]}}},
            {},
            "optimize.variables['cables[*].inclination'].bounds",
            "lower < upper",
        ),
        (
            {"variables": {"cables[9].inclination": {"bounds": [5, 80]}}},
            {},
            "optimize.variables['cables[9].inclination']",
            "a key path of the system config",
        ),
        ({"popsize": 5}, {}, "optimize.popsize", "one of the keys"),
        (
            {"variables": {"cables[*].inclination": 5}},
            {},
            "optimize.variables['cables[*].inclination']",
            "expected a mapping {bounds: [lower, upper]} or {choices: [a, b, ...]}, got 5",
        ),
        (
            {"variables": {"cables[*].inclination": {"bounds": [5, 80], "step": 1}}},
            {},
            "optimize.variables['cables[*].inclination'].step",
            "expected one of the keys bounds, choices, got 'step'",
        ),
        (
            {"variables": [1, 2]},
            {},
            "optimize.variables",
            "expected a mapping {key path: {bounds: [lower, upper]} or {choices: [a, b, ...]}}",
        ),
        ({"fronts": [{"budget": 10}]}, {}, "optimize.fronts[0]", "expected key 'label'"),
        # every node of the section says what it takes (not "expected a valid value")
        ({"polish": "yes"}, {}, "optimize.polish", "expected true or false, got 'yes'"),
        (
            {"objectives": ["capacity_margin"]},
            {},
            "optimize.objectives[0]",
            "expected an objective {metric: NAME, sense: max|min}, got 'capacity_margin'",
        ),
        (
            {"fronts": [{"label": "free", "objectives": [{"metric": "capacity_margin"}]}]},
            {},
            "optimize.fronts[0].objectives",
            "expected two or more objectives [{metric: NAME, sense: max|min}, ...] (a front)",
        ),
        (
            {"fronts": ["free"]},
            {},
            "optimize.fronts[0]",
            "expected a front {label: SLUG, objectives: [...], set: {...}, budget: N, ...}",
        ),
        (
            {"fronts": {"label": "free"}},
            {},
            "optimize.fronts",
            "expected a list of fronts [{label: SLUG, objectives: [...], ...}, ...]",
        ),
        (
            {"fronts": [{"label": "free", "objectives": TWO, "set": 3}]},
            {},
            "optimize.fronts[0].set",
            "expected a mapping of key paths to values, got 3",
        ),
        ({"method": 3}, {}, "optimize.method", "expected one of auto, de, nsga2, sobol, got 3"),
        (
            {"fronts": [{"label": "free", "objectives": TWO, "budget": 3}]},
            {},
            "optimize.fronts[0].budget",
            "expected at least 10 design evaluations (10 per variable), got 3",
        ),
        (
            {
                "fronts": [
                    {"label": "free", "objectives": TWO, "set": {"cables[0].inclination": 30}}
                ]
            },
            {},
            "optimize.fronts[0].set['cables[0].inclination']",
            "expected a key path that no variable sets ('cables[*].inclination' is a variable: "
            "the front would optimise it, not keep this value), got cables[0].inclination",
        ),
        (
            {"variables_by_architecture": {"acts": {"cables[*].length": {"bounds": [0.3, 1.5]}}}},
            {},
            "optimize.variables_by_architecture.acts",
            "expected an architecture the study compares (compare: vacts; add acts to compare "
            "or remove its variables), got 'acts'",
        ),
        (
            {
                "variables_by_architecture": {
                    "acts": {"quadrotors[*].winches[0].drum_radius": {"bounds": [0.01, 0.03]}}
                }
            },
            {"compare": ["acts", "vacts"]},
            "optimize.variables_by_architecture.acts['quadrotors[*].winches[0].drum_radius']",
            "expected a parameter the ACTS has (it has no winches: a winch parameter changes "
            "only the VACTS), got quadrotors[*].winches[0].drum_radius",
        ),
        (
            {"fronts": [{"label": "Free 20mm"}]},
            {},
            "optimize.fronts[0].label",
            "expected a slug [a-z0-9][a-z0-9_.-]* (lower-case letters, digits, _ . -), "
            "got 'Free 20mm'",
        ),
    ],
)
def test_errors_name_the_file_and_key(tmp_path, optimize, top, where, expected):
    p = write(tmp_path, optimize, **top)
    with pytest.raises(StudyError) as err:
        load_optimization(p)
    msg = str(err.value)
    assert msg.startswith(f"{p}: {where}: "), msg
    assert expected in msg, msg
    assert "\n" not in msg


def test_a_grid_point_the_config_refuses_is_refused_before_anything_runs(tmp_path, capsys):
    """Zipped walls whose point puts the lower wall above the upper one: each value alone
    is a number the schema takes, the point's config is not (its best design could not be
    written as a config).  Refused by vacts validate and vacts optimize, naming the point."""
    p = write(
        tmp_path,
        set={"environment.bounds.y": [-1.5, 1.5]},
        sweep={"environment.bounds.y[0]": [-1.0, 0.8], "environment.bounds.y[1]": [1.0, 0.6]},
        zip=[["environment.bounds.y[0]", "environment.bounds.y[1]"]],
    )
    expected = (
        f"{p}: sweep (environment.bounds.y[0]=0.8, environment.bounds.y[1]=0.6): expected "
        "walls with lower < upper at every grid point (environment.bounds.y), got [0.8, 0.6]"
    )
    _refused(p, expected, tmp_path, capsys)


def _refused(p, expected, tmp_path, capsys):
    """``load_optimization`` and ``vacts optimize`` of ``p``: the one-line error
    ``expected``, exit 2, nothing written."""
    with pytest.raises(StudyError) as err:
        load_optimization(p)
    assert str(err.value) == expected
    out = tmp_path / "out"
    assert main(["optimize", str(p), "-q", "--out", str(out)]) == 2
    assert capsys.readouterr().err == f"vacts: error: {expected}\n"
    assert not out.exists()


def test_cli_exit_2_and_validate(tmp_path):
    bad = write(tmp_path, {"objectives": [{"metric": "nonsense"}]})
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        assert main(["optimize", str(bad), "-q"]) == 2
    assert err.getvalue().count("\n") == 1 and "optimize.objectives[0].metric" in err.getvalue()
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert main(["validate", str(STUDIES / "constrained_width.yaml")]) == 0
    assert "valid optimisation study 'constrained-width'" in out.getvalue()


def test_problems_per_architecture_choices_and_twins(tmp_path):
    p = write(
        tmp_path,
        {
            "variables": {
                "cables[*].inclination": {"bounds": [5, 80]},
                "quadrotors[*].winches[0].exit": {"choices": ["drum", "guide"]},
            },
            "variables_by_architecture": {"vacts": {"cables[*].length": {"bounds": [0.3, 1.5]}}},
            "seed": 3,
        },
        compare=["acts", "vacts"],
        sweep={"quadrotors[*].winches[0].drum_radius": [0.01, 0.02]},
    )
    opt = load_optimization(p)
    # 2 points x (acts: 2 combinations + vacts: 2 combinations)
    assert len(opt.problems) == 8
    acts = [q for q in opt.problems if q.architecture == "acts"]
    vacts = [q for q in opt.problems if q.architecture == "vacts"]
    assert all([v.key for v in q.variables] == ["cables[*].inclination"] for q in acts)
    assert all(
        [v.key for v in q.variables] == ["cables[*].inclination", "cables[*].length"] for q in vacts
    )
    assert {q.combination["quadrotors[*].winches[0].exit"] for q in vacts} == {"drum", "guide"}
    guide = next(q for q in vacts if q.combination["quadrotors[*].winches[0].exit"] == "guide")
    assert guide.system["quadrotors"][1]["winches"][0]["exit"] == "guide"
    # the ACTS has no winches: its problems at the second drum radius repeat the first
    assert [q.twin_of for q in acts] == [None, None, "p00000-acts-c0", "p00000-acts-c1"]
    assert all(q.twin_of is None for q in vacts)
    seeds = [q.seed for q in opt.problems if q.twin_of is None]
    assert len(set(seeds)) == len(seeds)
    assert [q.seed for q in load_optimization(p).problems] == [q.seed for q in opt.problems]
    # an environment implies fits == true
    env = write(tmp_path, set={"environment.bounds.y": [-1, 1]})
    assert [c.text for c in load_optimization(env).constraints] == ["fits == true"]


def test_a_missing_objectives_key_says_what_it_takes(tmp_path):
    """The optimize section's schema errors share study.spec.schema_error (its x-required
    text for a missing key)."""
    doc = {"name": "t", "system": str(TABLE2), "optimize": {"budget": 50}}
    p = tmp_path / "opt.yaml"
    p.write_text(yaml.safe_dump(doc, sort_keys=False))
    with pytest.raises(StudyError) as err:
        load_optimization(p)
    assert str(err.value) == (
        f"{p}: optimize: expected key 'objectives' (a list [{{metric: capacity_margin, "
        "sense: max}, ...])"
    )


def test_a_misspelt_required_key_is_named(tmp_path):
    """'objective:' for 'objectives:' said only that 'objectives' is missing."""
    doc = {"name": "t", "system": str(TABLE2),
           "optimize": {"budget": 50, "objective": [{"metric": "capacity_margin"}]}}  # fmt: skip
    p = tmp_path / "opt.yaml"
    p.write_text(yaml.safe_dump(doc, sort_keys=False))
    with pytest.raises(StudyError) as err:
        load_optimization(p)
    assert str(err.value) == (
        f"{p}: optimize.objective: expected key 'objectives' (a list [{{metric: "
        "capacity_margin, sense: max}, ...]), which this section requires (a misspelling of "
        "it?), got 'objective'"
    )


def test_a_maneuver_study_is_pointed_to_vacts_simulate(tmp_path, capsys):
    """vacts optimize of a maneuver study (with or without a stray optimize section): one
    line naming its maneuver section and the command that runs it, nothing written."""
    both = write(tmp_path, maneuver={"duration": 2.0, "segments": [{"at": 0, "hold": 1.0}]})
    for p in (STUDIES / "resize.yaml", both):
        expected = (
            f"{p}: maneuver: expected an optimisation study (optimize section); this is a "
            "maneuver study: run it with vacts simulate"
        )
        _refused(p, expected, tmp_path, capsys)
