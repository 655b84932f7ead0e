"""Constraints in grid studies: validation messages, ``excluded`` rows that keep their numbers
and say why, the environment's implied ``fits == true``, best admissible designs."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
import yaml

from tests.support import ROOT
from vacts_design.base.errors import StudyError
from vacts_design.study.runner import run_study
from vacts_design.study.spec import load_study

TABLE2 = ROOT / "configs" / "vacts_table2.yaml"
I = "cables[*].inclination"


def write_study(tmp_path, doc, name="study.yaml"):
    doc = {"name": "t", "system": str(TABLE2), **doc}
    p = tmp_path / name
    p.write_text(yaml.safe_dump(doc, sort_keys=False))
    return p


@pytest.mark.parametrize(
    ("constraints", "where", "expected"),
    [
        ([{"metric": "nonsense", "ge": 1}], "constraints[0].metric", "expected a metric"),
        ([{"metric": "limit_hi[0]", "ge": 1}], "constraints[0].metric", "expected a metric"),
        (
            [{"metric": "capacity_margin", "eq": True}],
            "constraints[0].eq",
            "expected ge or le (capacity_margin is a number; eq applies to fits, feasible)",
        ),
        ([{"metric": "fits", "ge": 1}], "constraints[0].ge", "expected eq: true or false"),
        ([{"metric": "fits", "eq": 1}], "constraints[0].eq", "expected true or false, got 1"),
        ([{"metric": "width_y", "ge": 1, "le": 2}], "constraints[0]", "exactly one of ge, le"),
        ([{"metric": "width_y"}], "constraints[0]", "exactly one of ge, le, eq, got none"),
        ([{"metric": "tension_max[7]", "ge": 1}], "constraints[0].metric", "index from 0 to 2"),
        ([{"metric": "width_y", "lt": 2}], "constraints[0].lt", "one of the keys"),
        ([{"ge": 2}], "constraints[0]", "key 'metric'"),
    ],
)
def test_constraint_errors_name_the_key(tmp_path, constraints, where, expected):
    p = write_study(tmp_path, {"sweep": {I: [40, 50]}, "constraints": constraints})
    with pytest.raises(StudyError) as err:
        load_study(p)
    msg = str(err.value)
    assert msg.startswith(f"{p}: {where}: "), msg
    assert expected in msg, msg
    assert "\n" not in msg


def test_constraints_add_the_metrics_they_need(tmp_path):
    p = write_study(
        tmp_path,
        {
            "sweep": {I: [40, 50]},
            "metrics": ["capacity_margin"],
            "constraints": [{"metric": "clearance_min", "ge": 0.1}, {"metric": "fits", "eq": True}],
        },
    )
    s = load_study(p)
    assert s.metrics == ("capacity_margin", "geometry")
    assert [c.text for c in s.constraints] == ["clearance_min >= 0.1", "fits == true"]
    assert s.resolved()["constraints"] == s.raw["constraints"]


def test_excluded_rows_keep_their_numbers(tmp_path):
    p = write_study(
        tmp_path,
        {
            "set": {"environment.bounds.y": [-0.75, 0.75]},
            "sweep": {I: {"linspace": [10, 70, 13]}},
            "compare": ["acts", "vacts"],
            "metrics": ["capacity_margin"],
            "constraints": [{"metric": "capacity_margin", "ge": 0.5}],
            "designs": [{"label": "best", "select": "best"}],
        },
    )
    run = run_study(p, out=tmp_path / "run", report=False)
    df = pd.read_parquet(run / "results.parquet")
    st = df["status"].astype(str)
    reason = df["reason"].astype(str)
    assert {"ok", "excluded"} <= set(st)
    assert (df.loc[st == "excluded", "capacity_margin_N"].notna()).all()  # numbers kept
    assert "width_y_m" in df and df["fits"].dtype == bool
    # the environment's fits == true comes first, with its geometric reason
    out = st.eq("excluded") & ~df["fits"]
    assert out.any()
    assert reason[out].str.match(r"excluded: (multirotors \d and \d (collide|closer)|multirotor \d "
                                 r"outside the y bounds)").all()  # fmt: skip
    weak = st.eq("excluded") & df["fits"]
    assert (df.loc[weak, "capacity_margin_N"] < 0.5).all()
    assert reason[weak].str.startswith("excluded: constraint capacity_margin >= 0.5 not met").all()
    # every admissible row satisfies both
    ok = ~st.eq("excluded") & ~st.eq("error")
    assert df.loc[ok, "fits"].all() and (df.loc[ok, "capacity_margin_N"] >= 0.5).all()
    # the exported best design is the best admissible one, per architecture
    import json

    prov = json.loads((run / "provenance.json").read_text())
    for arch in ("acts", "vacts"):
        assert prov["status_counts"][arch]["excluded"] == int(
            (st.eq("excluded") & df["architecture"].astype(str).eq(arch)).sum()
        )
        sel = ok & df["architecture"].astype(str).eq(arch)
        if sel.any():
            best = df.loc[sel, "capacity_margin_N"].idxmax()
            d = json.loads((run / "designs" / f"best-{arch}.json").read_text())
            assert d["point"] == int(df.loc[best, "point"])
            assert d["capacity_margin"] == pytest.approx(df.loc[best, "capacity_margin_N"])
    # every excluded row, re-evaluated alone, is excluded for the same reason
    from vacts_design import evaluate_batch, load_system

    system = load_system(TABLE2, ["environment.bounds.y=[-0.75, 0.75]"])
    for r in np.flatnonzero(out.to_numpy())[:3]:
        one = evaluate_batch(
            system,
            {I: np.array([df.loc[r, I]])},
            architecture=str(df.loc[r, "architecture"]),
        )
        assert one.status[0] == "excluded" and one.reasons()[0] == reason[r]


def test_vacts_run_refuses_an_optimisation_study(tmp_path):
    p = write_study(tmp_path, {"optimize": {"variables": {}}})
    with pytest.raises(StudyError, match=r"optimize: expected a grid study for vacts run"):
        run_study(p, out=tmp_path / "run", report=False)


def test_an_exported_design_has_the_status_and_reason_of_its_results_row(tmp_path):
    """A design exported ``at`` a point that breaks a constraint was 'infeasible' (or 'ok')
    in designs/*.json while its row said 'excluded': the export now applies the study's
    constraints too."""
    import json

    p = write_study(
        tmp_path,
        {
            "sweep": {I: {"linspace": [10, 70, 7]}},
            "compare": ["acts", "vacts"],
            "metrics": ["capacity_margin"],
            "constraints": [{"metric": "capacity_margin", "ge": 2.0}],
            "designs": [{"label": "low", "at": {I: 10}}, {"label": "mid", "at": {I: 50}}],
        },
    )
    run = run_study(p, out=tmp_path / "run", report=False)
    df = pd.read_parquet(run / "results.parquet")
    seen = set()
    for label in ("low", "mid"):
        for arch in ("acts", "vacts"):
            d = json.loads((run / "designs" / f"{label}-{arch}.json").read_text())
            row = df[(df["point"] == d["point"]) & (df["architecture"].astype(str) == arch)]
            assert len(row) == 1
            assert d["status"] == str(row["status"].iloc[0]), (label, arch)
            assert d["reason"] == str(row["reason"].iloc[0]), (label, arch)
            seen.add(d["status"])
    assert "excluded" in seen  # the case that was wrong
