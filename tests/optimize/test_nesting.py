"""Nested spaces (optimize.nesting): γ* checked against the spaces a space contains, against
a brute-force oracle, and the studies the argument does not cover."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vacts_design.optimize.nesting import TOLERANCE, applies, check_nesting


def row(pid, lo, hi, gamma, *, ceiling=math.inf, arch="vacts", admissible=True, **kw):
    """An optima.parquet row of a one-objective optimisation in the corridor [lo, hi]."""
    return {
        "problem": pid,
        "kind": "point",
        "chosen": True,
        "architecture": arch,
        "choices": "{}",
        "admissible": admissible,
        "capacity_margin_N": gamma,
        "bound:x_lower": -math.inf,
        "bound:x_upper": math.inf,
        "bound:y_lower": lo,
        "bound:y_upper": hi,
        "bound:z_lower": -math.inf,
        "bound:z_upper": ceiling,
        "payload_z": 0.0,
        **kw,
    }


def test_a_wider_corridor_below_a_narrower_one_is_a_shortfall():
    """paper-like: γ*(width) of 0.8, 1.0, 1.2 m corridors; the 1.2 m optimisation ended
    below the 1.0 m one, whose design fits the wider corridor too."""
    rows = [
        row("p0", -0.4, 0.4, 0.50),
        row("p1", -0.5, 0.5, 0.78),
        row("p2", -0.6, 0.6, 0.70),
    ]
    check = check_nesting(rows, [])
    assert (check.pairs, check.spaces) == (3, 2)  # p0 in p1, p0 and p1 in p2
    (s,) = check.shortfalls
    assert (s.problem, s.source, s.found, s.bound) == ("p2", "p1", 0.70, 0.78)
    assert s.gap == pytest.approx(0.08)


def test_what_is_not_nested_is_not_compared():
    rows = [
        row("shifted", -0.2, 0.6, 2.0),  # not inside [-0.5, 0.5]: a wall beyond it
        row("wide", -0.5, 0.5, 1.0),
        row("lower ceiling", -0.4, 0.4, 3.0, ceiling=1.0),  # inside "wide"
        row("other arch", -0.4, 0.4, 9.0, arch="acts"),
        row("not admissible", -0.3, 0.3, 5.0, admissible=False),
        row("raised payload", -0.4, 0.4, 7.0, payload_z=0.5),
        row("front knee", -0.4, 0.4, 8.0, kind="front"),
        row("not chosen", -0.4, 0.4, 8.0, chosen=False),
    ]
    check = check_nesting(rows, [])
    assert [(s.problem, s.source, s.found, s.bound) for s in check.shortfalls] == [
        ("wide", "lower ceiling", 1.0, 3.0)
    ]


def test_other_sweep_values_are_other_groups_and_no_admissible_design_is_an_infinite_gap():
    rows = [
        row("a5", -0.4, 0.4, 0.9, **{"drum": 0.005}),
        row("b5", -0.6, 0.6, 0.0, admissible=False, **{"drum": 0.005}),
        row("a20", -0.4, 0.4, 0.3, **{"drum": 0.02}),
        row("b20", -0.6, 0.6, 0.4, **{"drum": 0.02}),
    ]
    check = check_nesting(rows, ["drum"])
    (s,) = check.shortfalls
    assert (s.problem, s.found, s.key, s.gap) == ("b5", None, (0.005,), math.inf)
    # missing bounds (None, NaN) are no wall
    assert not check_nesting([row("x", None, 0.5, 1.0), row("y", -0.4, math.nan, 1.0)], []).pairs


def test_equal_optima_up_to_the_tolerance_are_no_shortfall():
    rows = [row("p0", -0.4, 0.4, 1.0 + TOLERANCE / 2), row("p1", -0.5, 0.5, 1.0)]
    assert check_nesting(rows, []).shortfalls == ()


walls = st.tuples(st.integers(-5, 0), st.integers(0, 5), st.sampled_from([1.0, 2.0, math.inf])).map(
    lambda t: (t[0] / 10, t[1] / 10, t[2])
)


@settings(max_examples=150, deadline=None)
@given(st.lists(st.tuples(walls, st.floats(-2, 5), st.booleans()), min_size=1, max_size=9))
def test_the_shortfalls_are_those_a_brute_force_finds(spaces):
    rows = [
        row(f"p{k}", lo, hi, g, ceiling=c, admissible=ok)
        for k, ((lo, hi, c), g, ok) in enumerate(spaces)
    ]
    want = {}
    pairs = 0
    for j, b in enumerate(rows):  # every larger space b against every space a inside it
        inner = [
            a
            for i, a in enumerate(rows)
            if i != j
            and a["admissible"]
            and b["bound:y_lower"] <= a["bound:y_lower"]
            and a["bound:y_upper"] <= b["bound:y_upper"]
            and a["bound:z_upper"] <= b["bound:z_upper"]
        ]
        pairs += len(inner)
        if not inner:
            continue
        best = max(a["capacity_margin_N"] for a in inner)
        mine = b["capacity_margin_N"] if b["admissible"] else -math.inf
        if best > mine + TOLERANCE:
            want[b["problem"]] = best - mine
    check = check_nesting(rows, [])
    assert check.pairs == pairs
    assert {s.problem: s.gap for s in check.shortfalls} == pytest.approx(want)
    assert [s.gap for s in check.shortfalls] == sorted(
        (s.gap for s in check.shortfalls), reverse=True
    )
    # γ* made non-decreasing over the spaces (each the best of what it contains): none
    fixed = []
    for b in rows:
        best = max(
            a["capacity_margin_N"]
            for a in rows
            if b["bound:y_lower"] <= a["bound:y_lower"]
            and a["bound:y_upper"] <= b["bound:y_upper"]
            and a["bound:z_upper"] <= b["bound:z_upper"]
        )
        fixed.append({**b, "admissible": True, "capacity_margin_N": best})
    assert check_nesting(fixed, []).shortfalls == ()


@pytest.mark.parametrize(
    ("optimize", "constraints", "why"),
    [
        ({"objectives": [{"metric": "capacity_margin"}]}, [], None),
        (
            {"objectives": [{"metric": "capacity_margin", "sense": "max"}],
             "constraints": [{"metric": "fits", "eq": True},
                             {"metric": "environment_margin", "ge": 0.05}]},
            [{"metric": "clearance_min", "ge": 0.15}],
            None,
        ),
        ({"objectives": [{"metric": "capacity_margin"}, {"metric": "width_y", "sense": "min"}]},
         [], "its objectives are not γ alone"),
        ({"objectives": [{"metric": "manipulability"}]}, [], "its objectives are not γ alone"),
        ({"objectives": [{"metric": "capacity_margin", "sense": "min"}]}, [], "it minimises γ"),
        ({"objectives": [{"metric": "capacity_margin"}]},
         [{"metric": "environment_margin", "le": 0.2}],
         "it bounds environment_margin from above"),
        ({"objectives": [{"metric": "capacity_margin"}]}, [{"metric": "fits", "eq": False}],
         "it constrains fits otherwise than fits = true"),
    ],
)  # fmt: skip
def test_which_studies_the_argument_covers(optimize, constraints, why):
    assert applies({"optimize": optimize, "constraints": constraints}) == why
