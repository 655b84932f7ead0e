"""`vacts simulate` end to end: the run directory, the time series, --jobs, the report in
a browser with no network, `vacts report` rebuilding it."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from tests.support import DATA, open_in_chromium
from vacts_design.cli import main
from vacts_design.maneuver.output import read_timeseries
from vacts_design.maneuver.simulate import setup_from_study, simulate_batch
from vacts_design.maneuver.spec import load_maneuver

STUDY = DATA / "maneuvers" / "short.yaml"


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("sim") / "run"
    assert (
        main(["simulate", str(STUDY), "--out", str(out), "--runs", "2", "--jobs", "2", "-q"]) == 0
    )
    return out


def test_simulate_prints_what_the_runs_did(tmp_path, capsys):
    import json

    from vacts_design.maneuver.stats import headline

    out = tmp_path / "run"
    assert main(["simulate", str(STUDY), "--out", str(out), "-q", "--no-report"]) == 0
    lines = capsys.readouterr().out.splitlines()
    runs = json.loads((out / "statistics.json").read_text())["runs"]
    assert lines == [f"results: {out}", f"summary: {headline(runs)}"]
    assert lines[1].startswith("summary: payload error max ") and " cm, tension " in lines[1]


def test_run_directory_and_tidy_time_series(run_dir):
    names = {p.name for p in run_dir.iterdir()}
    assert {"study.yaml", "system.yaml", "provenance.json", "statistics.json",
            "timeseries.parquet", "report.html", "figures"} <= names  # fmt: skip
    assert "run.lock" not in names and not [p for p in run_dir.rglob("*") if ".tmp-" in p.name]
    df = pd.read_parquet(run_dir / "timeseries.parquet")
    assert len(df) == 2 * 51 and df["run"].tolist() == [0] * 51 + [1] * 51
    expected = [
        "time_s", "payload_position_m[0]", "payload_position_desired_m[2]", "cable_length_m[1]",
        "cable_length_desired_m[1]", "azimuth_deg[2]", "inclination_deg[0]", "tension_N[0]",
        "tension_max_N[0]", "thrust_N[2]", "propeller_thrust_N[0][3]",
        "propeller_command_N[2][0]", "winch_speed_mps[0]", "winch_speed_command_mps[0]",
        "winch_torque_Nm[1]", "winch_saturated[0]", "slack[2]", "propeller_saturated[1]",
        "capacity_margin_N", "capacity_margin_dynamic_N", "constraint_error_m",
    ]  # fmt: skip
    for col in expected:
        assert col in df.columns, col
    assert df["winch_saturated[0]"].dtype == bool
    import pyarrow.parquet as pq

    units = {
        f.name: (f.metadata or {}).get(b"unit")
        for f in pq.read_schema(run_dir / "timeseries.parquet")
    }
    assert units["time_s"] == b"s" and units["winch_speed_mps[0]"] == b"m/s"
    assert units["propeller_thrust_N[0][3]"] == b"N" and units["winch_torque_Nm[1]"] == b"N*m"
    assert units["run"] is None and units["slack[2]"] is None
    assert df["time_s"].iloc[50] == 1.0
    stats = json.loads((run_dir / "statistics.json").read_text())
    assert [r["run"] for r in stats["runs"]] == [0, 1]
    assert stats["reference"]["payload_error_mean_cm"] == [1.0, 2.0, 3.0]
    assert stats["simulation"]["simulated_seconds_per_wall_second"] > 0
    prov = json.loads((run_dir / "provenance.json").read_text())
    assert prov["kind"] == "maneuver" and prov["jobs"] == 2 and prov["points"] == 2


def test_stored_series_is_the_simulation_bit_for_bit_and_jobs_change_nothing(run_dir, tmp_path):
    ts = read_timeseries(run_dir / "timeseries.parquet")
    study = load_maneuver(STUDY)
    log = simulate_batch(setup_from_study(study), [1])  # batch: 1 in the study
    for key in ("payload_position", "tension", "cable_distance", "propeller_thrust"):
        np.testing.assert_array_equal(ts[key][1], log[key][0], err_msg=key)
    np.testing.assert_array_equal(ts["cable_length_desired"], log["cable_length_desired"])
    one = tmp_path / "one"
    argv = ["simulate", str(STUDY), "--out", str(one), "--runs", "2", "--jobs", "1"]
    assert main([*argv, "-q", "--no-report"]) == 0
    assert (one / "timeseries.parquet").read_bytes() == (
        run_dir / "timeseries.parquet"
    ).read_bytes()
    assert not (one / "report.html").exists()


def test_report_opens_offline_and_rebuilds_the_same(run_dir, tmp_path, chromium):
    page = run_dir / "report.html"
    text = page.read_text()
    assert "could not be drawn" not in text
    assert "<h1>short</h1>" in text and "Tracking statistics" in text
    assert "made-up reference numbers (test)" in text
    # ticks counted as `vacts validate` counts them: duration × rate, one more logged instant
    study = load_maneuver(STUDY)
    assert f"{study.ticks} controller ticks ({study.ticks + 1} logged instants" in text
    assert "for 2 runs)" in text and "run(s)" not in text
    n_png = len(list((run_dir / "figures").glob("*.png")))
    assert n_png == 7  # Fig. 11, Fig. 12, γ, tensions, propellers, 3-D, Monte Carlo
    assert text.count('<img src="data:image/png;base64,') == n_png
    attrs, requests = open_in_chromium(chromium, page, tmp_path / "chromium")
    assert attrs["images-ok"] == attrs["images-total"] == str(n_png)
    assert attrs["fetched"] == "0" and requests == []
    assert attrs["overflow"] == "0"
    figures = {p.name: p.read_bytes() for p in (run_dir / "figures").iterdir()}
    assert main(["report", str(run_dir)]) == 0
    assert page.read_text() == text  # built from the stored files only, byte-stable figures
    assert {p.name: p.read_bytes() for p in (run_dir / "figures").iterdir()} == figures


def test_jobs_minus_one_is_every_cpu_as_for_run_and_optimize(monkeypatch):
    from vacts_design.base.errors import ConfigError
    from vacts_design.maneuver import run as R

    monkeypatch.setattr(R.os, "cpu_count", lambda: 7)
    assert R._check_args(3, -1) == (3, 7)
    with pytest.raises(ConfigError) as err:
        R._check_args(-1, 1)
    assert str(err.value) == "--runs: expected an integer from 1 to 100000, got -1"


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (
            ["--runs", "0"],
            "vacts: error: --runs: expected an integer from 1 to 100000, got 0",
        ),
        (
            ["--jobs", "0"],
            "vacts: error: --jobs: expected an integer from 1 to 1024 (or -1: all CPUs), got 0",
        ),
    ],
)
def test_bad_arguments_are_one_line_exit_2(tmp_path, capsys, args, needle):
    code = main(["simulate", str(STUDY), "--out", str(tmp_path / "o"), *args])
    err = capsys.readouterr().err
    assert code == 2 and err.strip() == needle, err
    assert not (tmp_path / "o").exists()


def test_refuses_to_write_into_a_foreign_directory(tmp_path, capsys):
    (tmp_path / "notes.txt").write_text("mine")
    code = main(["simulate", str(STUDY), "--out", str(tmp_path), "-q"])
    err = capsys.readouterr().err
    assert code == 1 and "is not a vacts run directory" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes.txt"]


def test_the_benchmark_smoke_study_is_a_valid_short_resize(tmp_path, monkeypatch):
    import benchmarks.maneuver as bench

    monkeypatch.setattr(bench, "OUT", tmp_path)
    study = load_maneuver(bench.study_for("smoke"))
    assert study.duration == 2.0 and study.settle_ticks == 0 and study.ticks == 100
    assert load_maneuver(bench.study_for("default")).ticks == 2000
    rigid = load_maneuver(bench.rigid_study_for("smoke"))
    assert rigid.duration == 2.0 and rigid.system["payload"]["type"] == "rigid_body"
    assert load_maneuver(bench.rigid_study_for("default")).ticks == 1500
