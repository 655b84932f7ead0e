"""Figures of an optimisation run, as a report shows them: "Optimal designs at three spaces"
(``formations``) readable at the report's width, every piece of text clear of the others."""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest

from tests.support import displayed_scale, drawn_texts, overlapping_texts
from vacts_design.optimize import figures as F
from vacts_design.optimize.report import _three_spaces

UNIT = re.compile(r"\[[^\]]+\]")
#: The smallest text a reader of a report should meet (points, as displayed).
SMALLEST_PT = 8.0


def _design(arch: str, width: float, ceiling: float, gamma: float, length: float) -> dict:
    """An optimum row as ``optima.parquet`` holds it: three cables of ``length`` at 60° from
    the vertical (closer in a narrow space), multirotor spheres of 0.25 m at their ends."""
    incl = math.radians(60 if width > 2 else 25)
    p = np.zeros(3)
    ends, centres = [], []
    for az in (0.0, 2 * math.pi / 3, -2 * math.pi / 3):
        e = length * np.array(
            [math.sin(incl) * math.cos(az), 0.3 * math.sin(incl) * math.sin(az), math.cos(incl)]
        )
        ends.append(e.tolist())
        centres.append((e + [0, 0, 0.02]).tolist())
    geo = {
        "payload_position": p.tolist(),
        "cable_ends": ends,
        "multirotor_centres": centres,
        "multirotor_radii": [0.25] * 3,
    }
    return {
        "architecture": arch,
        "kind": "point",
        "chosen": True,
        "admissible": True,
        "capacity_margin_N": gamma,
        "bound:y_lower": -width / 2,
        "bound:y_upper": width / 2,
        "bound:z_upper": ceiling,
        "payload_z": 0.0,
        "quadrotors[*].winches[0].drum_radius": 0.005,
        "formation": json.dumps(geo),
    }


#: Three spaces of the constrained-width study, both architectures in each.
SPACES = [
    _design("acts", 3.0, math.inf, 4.41, 1.0),
    _design("vacts", 3.0, math.inf, 1.22, 0.6),
    _design("acts", 0.8, math.inf, 1.16, 1.0),
    _design("vacts", 0.8, math.inf, 0.51, 0.9),
    _design("acts", 1.2, 0.6, -1.65, 1.0),
    _design("vacts", 1.2, 0.6, 1.14, 0.4),
]


@pytest.fixture(scope="module")
def formations():
    picks, titles = _three_spaces(SPACES, ["quadrotors[*].winches[0].drum_radius"])
    assert len(picks) == 6 and len(set(titles)) == 3  # three spaces, both architectures
    fig = F.formation_views(picks, titles)
    return fig, picks, titles, drawn_texts(fig)


def test_formations_text_is_readable_at_the_report_width(formations):
    fig, _, _, drawn = formations
    scale = displayed_scale(fig)
    smallest = min(drawn, key=lambda td: td[0].get_fontsize())[0]
    shown = smallest.get_fontsize() * scale
    assert shown >= SMALLEST_PT, (
        f"{smallest.get_text()!r}: {smallest.get_fontsize():g} pt drawn, {shown:.1f} pt shown "
        f"(a {fig.get_figwidth():g} in wide figure shown at most 900 px wide)"
    )


def test_formations_texts_overlap_nothing(formations):
    fig, _, _, drawn = formations
    assert not overlapping_texts(drawn)
    frame = fig.bbox
    panels = [ax for ax in fig.axes if ax.axison]
    for text, box in drawn:
        assert frame.x0 <= box.x0 and box.x1 <= frame.x1, text.get_text()
        assert frame.y0 <= box.y0 and box.y1 <= frame.y1, text.get_text()
        for ax in panels:  # a text of one panel (or of the figure) stays off the others
            if ax is not text.axes:
                assert not box.overlaps(ax.get_window_extent()), (text.get_text(), ax.get_title())


def test_formations_keep_every_design_and_space(formations):
    fig, picks, titles, drawn = formations
    texts = " | ".join(t.get_text() for t, _ in drawn)
    for d, title in zip(picks, titles, strict=True):
        assert title in texts
        gamma = f"(?<![A-Z]){d['architecture'].upper()}:? γ\\* = {d['capacity_margin_N']:.2f} N"
        assert re.search(gamma, texts), gamma
    panels = [ax for ax in fig.axes if ax.axison]
    assert len(panels) == 2 * len(picks)  # a top and a side view of each design
    for ax in panels:
        for label in (ax.get_xlabel(), ax.get_ylabel()):
            assert UNIT.search(label), f"axis label without a unit: {label!r}"
    legend = " ".join(t.get_text() for t in fig.legends[0].get_texts())
    assert "ACTS multirotor spheres" in legend and "walls / ceiling" in legend
    assert any("from above" in n for n in fig.vacts_notes)


def test_formations_say_which_architecture_does_not_fit():
    picks = [SPACES[1], SPACES[2], SPACES[3]]  # the widest corridor without its ACTS
    titles = ["width 3.00 m, no ceiling"] + ["width 0.80 m, no ceiling"] * 2
    fig = F.formation_views(picks, titles)
    drawn = drawn_texts(fig)
    texts = [t.get_text() for t, _ in drawn]
    assert "no admissible ACTS design" in texts
    assert sum(ax.axison for ax in fig.axes) == 6
    assert not overlapping_texts(drawn)
