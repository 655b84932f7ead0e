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
