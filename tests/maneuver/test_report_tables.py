"""The maneuver report's tables and sentences quote the stored statistics: a short rigid
(pairs) run and a short point-mass run, their reports built from the run directories."""

from __future__ import annotations

import json
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest
import yaml

from tests.support import CONFIGS, DATA, ROOT
from vacts_design.cli import main
from vacts_design.maneuver.output import read_timeseries
from vacts_design.maneuver.report import build_maneuver_report
from vacts_design.report.page import fmt, fmt_column


class _Sections(HTMLParser):
    """Per ``<section id>``: its tables (lists of rows of cell texts, the header row first)
    and its paragraphs' texts."""

    def __init__(self) -> None:
        super().__init__()
        self.tables: dict[str, list[list[list[str]]]] = {}
        self.paragraphs: dict[str, list[str]] = {}
        self._section = ""
        self._cell: list[str] | None = None
        self._para: list[str] | None = None

    def handle_starttag(self, tag, attrs):
        if tag == "section":
            self._section = dict(attrs).get("id") or ""
        elif tag == "table":
            self.tables.setdefault(self._section, []).append([])
        elif tag == "tr":
            self.tables[self._section][-1].append([])
        elif tag in ("td", "th"):
            self._cell = []
        elif tag == "p":
            self._para = []

    def handle_endtag(self, tag):
        if tag in ("td", "th") and self._cell is not None:
            self.tables[self._section][-1][-1].append(" ".join("".join(self._cell).split()))
            self._cell = None
        elif tag == "p" and self._para is not None:
            self.paragraphs.setdefault(self._section, []).append(
                " ".join("".join(self._para).split())
            )
            self._para = None

    def handle_data(self, data):
        for part in (self._cell, self._para):
            if part is not None:
                part.append(data)


def _page(run: Path) -> _Sections:
    parser = _Sections()
    parser.feed(build_maneuver_report(run).read_text())
    return parser


def _simulate(study: Path, out: Path, runs: int) -> Path:
    argv = ["simulate", str(study), "--out", str(out), "--runs", str(runs), "--jobs", "1"]
    assert main([*argv, "-q", "--no-report"]) == 0
    return out


@pytest.fixture(scope="module")
def pairs_run(tmp_path_factory) -> Path:
    """studies/extra/pairs_platform.yaml cut to 1 s (2 cm up, 2° of yaw), two runs."""
    tmp = tmp_path_factory.mktemp("pairs")
    doc = yaml.safe_load((ROOT / "studies/extra/pairs_platform.yaml").read_text())
    doc["system"] = str(CONFIGS / "pairs_rigid_body.yaml")
    doc["maneuver"] = {
        "duration": 1.0,
        "segments": [
            {
                "at": 0.1,
                "to": {"payload.position[2]": 0.02, "payload.orientation[2]": 2.0},
                "duration": 0.8,
            }
        ],
    }
    study = tmp / "pairs.yaml"
    study.write_text(yaml.safe_dump(doc))
    return _simulate(study, tmp / "run", runs=2)


@pytest.fixture(scope="module")
def point_mass_run(tmp_path_factory) -> Path:
    return _simulate(DATA / "maneuvers" / "short.yaml", tmp_path_factory.mktemp("pm") / "run", 1)


def _stats(run: Path) -> dict:
    return json.loads((run / "statistics.json").read_text())


def test_the_tracking_table_of_a_rigid_payload_gives_its_orientation_error(pairs_run):
    """statistics.json holds a rigid payload's orientation error per run; the tracking table
    showed only positions and cables in cm."""
    first = _stats(pairs_run)["runs"][0]
    header, *rows = _page(pairs_run).tables["tracking"][0]
    assert header == ["quantity", "simulated mean", "simulated std", "simulated max"]
    means = fmt_column(first["orientation_error_mean_deg"])
    stds = fmt_column(first["orientation_error_std_deg"])
    assert rows[-4:] == [
        ["orientation error about x [deg]", means[0], stds[0], "—"],
        ["orientation error about y [deg]", means[1], stds[1], "—"],
        ["orientation error about z [deg]", means[2], stds[2], "—"],
        ["orientation error angle [deg]", "—", "—", fmt(first["orientation_error_max_deg"])],
    ]
    assert [r[0] for r in rows[:4]] == [
        "payload x [cm]",
        "payload y [cm]",
        "payload z [cm]",
        "cable 1 length [cm]",
    ]


def test_the_monte_carlo_table_of_a_rigid_payload_gives_its_largest_orientation_error(pairs_run):
    p = _stats(pairs_run)["summary"]["percentiles"]["orientation_error_max_deg"]
    rows = _page(pairs_run).tables["monte-carlo"][-1]
    assert [
        "largest orientation error angle [deg]",
        *fmt_column([p[k] for k in ("p5", "p50", "p95")], zeros=True),
    ] in rows
    # every cell of the table with its four significant digits (2.42 | 2.49 | 2.506 before)
    header, *body = rows
    assert header == ["per-run statistic", "5 %", "median", "95 %"]
    for row in body:
        for cell in row[1:]:
            digits = cell.split("e")[0].lstrip("-").replace(".", "").lstrip("0")
            assert cell == "0" or len(digits) == 4, row


def test_a_point_mass_report_has_no_orientation_error(point_mass_run):
    assert "orientation_error_mean_deg" not in _stats(point_mass_run)["runs"][0]
    page = _page(point_mass_run)
    header, *rows = page.tables["tracking"][0]
    assert header[:3] == ["quantity", "simulated mean [cm]", "simulated std [cm]"]
    assert [r[0] for r in rows] == ["payload x", "payload y", "payload z"] + [
        f"cable {i} length" for i in (1, 2, 3)
    ]
    assert not any("orientation" in p for p in page.paragraphs["tracking"])


def test_the_pairs_report_says_how_far_feedback_moved_the_winches(pairs_run):
    """No segment of the pairs maneuver targets a cable length: the report said "no winch
    can saturate", though eq. 31's feedback drives them; it quotes the stored numbers."""
    first = _stats(pairs_run)["runs"][0]
    ts = read_timeseries(pairs_run / "timeseries.parquet")
    assert not np.any(ts["winch_speed_desired"])
    assert np.abs(ts["winch_speed"][0]).max() < 5e-5 and not any(first["winch_saturated_fraction"])
    story = [p for p in _page(pairs_run).paragraphs["tracking"] if "winch" in p]
    assert story == [
        "No segment of this maneuver moves a cable length (the desired winch speeds are "
        "zero), so the winches move only by the feedback of eq. 31 on the cable-length "
        f"errors: in run {first['run']} the winches stay still (|l̇| below 0.05 mm/s "
        "throughout), and the speed limit clipped none of them (0.0 % of the time on every "
        "cable)."
    ]
