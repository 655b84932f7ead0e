"""The optimisation report's best-designs table: one notation a column."""

from __future__ import annotations

from vacts_design.optimize.report import _best_table

STUDY = {
    "compare": ["acts", "vacts"],
    "optimize": {
        "variables": {
            "cables[0].azimuth": {"bounds": [-180, 180]},
            "cables[*].length": {"bounds": [0.3, 1.5]},
        },
        "objectives": [{"metric": "capacity_margin", "sense": "max"}],
    },
}


def _row(problem: str, arch: str, gamma: float, azimuth: float) -> dict:
    return {
        "problem": problem,
        "architecture": arch,
        "chosen": True,
        "kind": "point",
        "capacity_margin_N": gamma,
        "admissible": gamma >= 0,
        "status": "ok" if gamma >= 0 else "infeasible",
        "cables[0].azimuth": azimuth,
        "cables[*].length": 1.0,
        "width_y_m": 0.8667,
    }


def test_each_column_of_the_best_designs_has_one_notation():
    """A column is in one notation, and γ* keeps its four digits (2.350, as the study
    report's γ).  An optimiser that ends at azimuth 3.2e-05° (as good as 0°, below 10^-4 of
    the column's largest) next to one at 176.8° does not make the column scientific
    (1.768e+02, -5.091e+01): that number keeps its own notation."""
    optima = [  # the report's best designs, as optima.parquet holds them
        _row("p0-acts", "acts", 2.35, 3.2e-05),
        _row("p1-acts", "acts", 4.349, 176.8),
        _row("p2-vacts", "vacts", -0.25, -50.91),
    ]
    _lead, head, rows = _best_table(STUDY, optima)
    col = {h: [r[j] for r in rows] for j, h in enumerate(head)}
    assert col["azimuth φ (cable 1) [°]"] == ["3.2e-05", "176.8", "-50.91"]
    assert col["γ* [N]"] == ["2.350", "4.349", "-0.2500"]
    assert col["admissible"] == ["yes", "yes", "no"]
    assert col["width_y [m]"] == ["0.8667"] * 3


def _space(pid, half_width, gamma, *, own=None, found_by=None, admissible=True):
    """A chosen optimum in the corridor of width 2 × half_width (no ceiling)."""
    r = {
        "problem": pid, "kind": "point", "chosen": True, "architecture": "vacts",
        "choices": "{}", "admissible": admissible, "capacity_margin_N": gamma,
        "objective:capacity_margin": gamma,
        "bound:x_lower": float("-inf"), "bound:x_upper": float("inf"),
        "bound:y_lower": -half_width, "bound:y_upper": half_width,
        "bound:z_lower": float("-inf"), "bound:z_upper": 100.0, "payload_z": 0.0,
    }  # fmt: skip
    if own is not None:  # a run with the exchange
        r["found_by"] = found_by or pid
        r["own_objective:capacity_margin"] = own
    return r


def test_how_sure_the_optima_are_says_what_the_exchange_changed_and_checks_the_nesting():
    from vacts_design.optimize.report import certainty

    # a run made before the exchange: the 1.2 m corridor ended below the 1.0 m one
    old = [_space("p0", 0.4, 0.50), _space("p1", 0.5, 0.78), _space("p2", 0.6, 0.70)]
    (nest,) = certainty(old, STUDY, [])
    assert nest.endswith(
        "In 1 of the 2 optimisations whose space contains another's it does, by up to 0.08 N "
        "(p2: γ* = 0.7 N, "
        "while the optimum of p1, γ* = 0.78 N, fits there too): those optima were missed."
    ), nest
    # the same spaces after the exchange: p2 took p1's design
    new = [
        _space("p0", 0.4, 0.50, own=0.50),
        _space("p1", 0.5, 0.78, own=0.78),
        _space("p2", 0.6, 0.78, own=0.70, found_by="p1"),
    ]
    took, nest = certainty(new, STUDY, [])
    assert "In 1 of the 3 optimisations (one per space, architecture and choice) another " in took
    assert "another optimisation's design is better there than its own optimum" in took
    assert "(by more than 0.01 N in 1, more than 0.1 N in 0), by up to 0.08 N" in took
    assert "width 1.20 m, no ceiling: γ = 0.78 N with the design of p1, 0.7 N with its own" in took
    assert "in all 3 pairs of one architecture's nested spaces (2 optimisations have" in nest
    # a study the nesting argument does not cover says why
    minimise = {
        **STUDY,
        "optimize": {"objectives": [{"metric": "capacity_margin", "sense": "min"}]},
    }
    assert certainty(new, minimise, [])[-1] == "Nested spaces are not compared: it minimises γ."
