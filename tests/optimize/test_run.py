"""``vacts optimize``: the run directory, designs that ``vacts point`` reproduces and that
meet their constraints, the same numbers whatever ``--jobs``, a real kill and ``--resume``,
the report offline in a browser, the constrained-space study's figures and verdict."""

from __future__ import annotations

import contextlib
import io
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml

from tests.support import CONFIGS, STUDIES, open_in_chromium
from vacts_design.cli import main
from vacts_design.optimize.engines import better, nondominated
from vacts_design.optimize.run import run_optimization

VACTS = CONFIGS / "vacts_table2.yaml"
CLI = [sys.executable, "-m", "vacts_design.cli"]
VARIABLES = {
    "cables[*].inclination": {"bounds": [5, 80]},
    "cables[0].azimuth": {"bounds": [-60, 60]},
}


def write(tmp_path, name="opt", **doc):
    doc = {"name": name, "system": str(VACTS), "compare": ["acts", "vacts"], **doc}
    p = tmp_path / f"{name}.yaml"
    p.write_text(yaml.safe_dump(doc, sort_keys=False))
    return p


def cli(*args: str) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(list(args))
    return code, out.getvalue(), err.getvalue()


@pytest.fixture(scope="module")
def single_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("single")
    p = write(
        tmp,
        set={"environment.bounds.y": [-0.75, 0.75]},
        constraints=[{"metric": "clearance_min", "ge": 0.15}],
        optimize={
            "variables": VARIABLES,
            "variables_by_architecture": {"vacts": {"cables[*].length": {"bounds": [0.3, 1.5]}}},
            "objectives": [{"metric": "capacity_margin", "sense": "max"}],
            "budget": 300,
            "seed": 3,
        },
    )
    code, _out, err = cli("optimize", str(p), "--out", str(tmp / "run"), "-q")
    assert code == 0, err
    return tmp / "run"


def test_run_directory(single_run):
    run = single_run
    files = ["optima.parquet", "history.parquet", "sensitivity.parquet", "provenance.json"]
    files += ["study.yaml", "system.yaml", "best-acts.yaml", "best-vacts.yaml", "report.html"]
    for name in files:
        assert (run / name).is_file(), name
    assert not (run / "run.lock").exists()
    opt = pd.read_parquet(run / "optima.parquet")
    assert sorted(opt["architecture"]) == ["acts", "vacts"]
    assert opt["chosen"].all() and opt["admissible"].all()
    assert (
        "cables[*].length" in opt
        and np.isnan(opt.loc[opt.architecture == "acts", "cables[*].length"]).all()
    )
    hist = pd.read_parquet(run / "history.parquet")
    assert {"problem", "generation", "evaluations", "best", "feasible_fraction", "hypervolume",
            "phase"} <= set(hist)  # fmt: skip
    assert (hist.groupby("problem")["evaluations"].max() <= 300).all()
    assert set(hist["phase"]) == {"de", "polish"}
    prov = json.loads((run / "provenance.json").read_text())
    assert prov["seed"] == 3 and prov["method"] == "de" and prov["budget"] == 300
    assert prov["optimizer_versions"]["pymoo"] and prov["versions"]["scipy"]
    assert prov["evaluations"] == int(opt["evaluations"].sum())
    sens = pd.read_parquet(run / "sensitivity.parquet")
    assert set(sens["variable"]) >= set(VARIABLES)
    # the sensitivity sweeps pass through the optimum itself
    for arch, g in opt.set_index("architecture")["capacity_margin_N"].items():
        assert sens.loc[sens.architecture == arch, "objective_value"].max() >= g - 1e-3


def test_optima_say_the_unit_of_every_numeric_column(single_run):
    import pyarrow.parquet as pq

    schema = pq.read_schema(single_run / "optima.parquet")
    units = {f.name: (f.metadata or {}).get(b"unit") for f in schema}
    assert units["cables[*].inclination"] == b"deg" and units["cables[*].length"] == b"m"
    assert units["objective:capacity_margin"] == b"N" and units["capacity_margin_N"] == b"N"
    assert units["bound:y_lower"] == b"m" and units["payload_z"] == b"m"
    assert units["own:cables[0].azimuth"] == b"deg"
    assert units["violation:clearance_min >= 0.15"] == b"1"
    assert units["evaluations"] is None and units["architecture"] is None


def test_vacts_point_reproduces_the_best_designs(single_run):
    opt = pd.read_parquet(single_run / "optima.parquet").set_index("architecture")
    for arch in ("acts", "vacts"):
        code, out, err = cli("point", str(single_run / f"best-{arch}.yaml"), "--json")
        assert code == 0, err
        d = json.loads(out)
        assert abs(d["capacity_margin"] - opt.loc[arch, "capacity_margin_N"]) <= 1e-9
        assert d["architecture"] == arch
        geo = d["geometry"]
        assert geo["fits"] and d["status"] != "excluded"  # fits == true (an environment)
        assert geo["clearance_min"] >= 0.15  # the study's own constraint
        assert geo["width_y"] <= 1.5 + 1e-12


def test_report_opens_offline(single_run, chromium, tmp_path):
    attrs, requests = open_in_chromium(chromium, single_run / "report.html", tmp_path)
    assert attrs.get("ready") == "1"
    assert int(attrs["images-total"]) >= 2
    assert attrs["images-ok"] == attrs["images-total"]
    assert attrs["fetched"] == "0" and not [u for u in requests if not u.startswith("file:")]
    assert attrs["overflow"] == "0"
    text = (single_run / "report.html").read_text()
    assert "Content-Security-Policy" in text and "Convergence" in text
    evaluations = json.loads((single_run / "provenance.json").read_text())["evaluations"]
    assert "300 design evaluations per optimisation" in text
    assert f"<td>{evaluations:,}</td>" in text
    code, out, _ = cli("report", str(single_run))
    assert code == 0 and "report.html" in out


def _sweep_study(tmp_path, name="sw", budget=400):
    return write(
        tmp_path,
        name=name,
        set={"environment.bounds.y": [-1.0, 1.0]},
        sweep={"environment.bounds.y[1]": [0.55, 0.7, 0.9]},
        optimize={
            "variables": VARIABLES,
            "variables_by_architecture": {"vacts": {"cables[*].length": {"bounds": [0.3, 1.5]}}},
            "objectives": [{"metric": "capacity_margin"}],
            "budget": budget,
            "seed": 11,
        },
    )


def _numbers(run: Path) -> tuple[pd.DataFrame, pd.DataFrame]:
    return pd.read_parquet(run / "optima.parquet"), pd.read_parquet(run / "history.parquet")


def test_same_numbers_whatever_jobs(tmp_path):
    p = _sweep_study(tmp_path)
    one = run_optimization(p, out=tmp_path / "j1", report=False)
    two = run_optimization(p, out=tmp_path / "j2", jobs=2, report=False)
    for a, b in zip(_numbers(one), _numbers(two), strict=True):
        pd.testing.assert_frame_equal(a, b, check_exact=True)
    assert json.loads((two / "provenance.json").read_text())["jobs"] == 2
    names = sorted(p.name for p in (one / "best").glob("*.yaml"))
    assert names == sorted(f"p0000{k}-{a}.yaml" for k in range(3) for a in ("acts", "vacts"))


def test_each_space_takes_the_best_design_an_optimisation_of_its_group_found(tmp_path):
    """Three corridors (1.55, 1.7, 1.9 m), a small budget so that the optimisations end
    apart: each space's optimum is the best admissible design among the optima of the
    spaces of its architecture, evaluated there (a brute-force check of every pair), with
    the design and value its own optimisation found beside it."""
    from vacts_design.optimize.evaluate import evaluate_rows
    from vacts_design.optimize.nesting import check_nesting
    from vacts_design.optimize.spec import load_optimization

    p = _sweep_study(tmp_path, name="ex", budget=60)
    run = run_optimization(p, out=tmp_path / "ex", report=False)
    opt = pd.read_parquet(run / "optima.parquet").set_index("problem")
    problems = {q.pid: q for q in load_optimization(p).problems}
    ex = json.loads((run / "provenance.json").read_text())["exchange"]
    assert ex["groups"] == 2 and ex["problems"] == 6 and ex["adopted"] == 2  # (this seed)
    assert ex["adopted"] == int((opt["found_by"] != opt.index).sum())
    for pid, r in opt.iterrows():
        q = problems[pid]
        keys = [v.key for v in q.variables]
        src = opt.loc[r["found_by"]]
        assert src["architecture"] == r["architecture"]
        # the design is the one its finder's own optimisation ended with
        assert [r[k] for k in keys] == [src[f"own:{k}"] for k in keys]
        own = np.array([r[f"own:{k}"] for k in keys])
        if r["found_by"] == pid:
            assert r["objective:capacity_margin"] == r["own_objective:capacity_margin"]
        else:  # better by Lampinen's rule: admissible and larger, or less infeasible
            mine = evaluate_rows([q], [own[None, :]])[0]
            taken = evaluate_rows([q], [np.array([r[k] for k in keys])[None, :]])[0]
            v_own, v_taken = (float(np.maximum(e.G[0], 0).sum()) for e in (mine, taken))
            assert bool(r["admissible"]) == (v_taken == 0)
            assert better(float(taken.F[0, 0]), v_taken, float(mine.F[0, 0]) - 1e-9, v_own)
            if v_own == 0:
                assert r["objective:capacity_margin"] > r["own_objective:capacity_margin"]
            assert r["note"].endswith(
                f"the design found by the optimisation of {r['found_by']} (its own "
                f"optimisation reached γ = {r['own_objective:capacity_margin']:.4g} N)"
            )
        # no other optimum of its group is admissible here and better
        for other, o in opt[opt["architecture"] == r["architecture"]].iterrows():
            x = np.array([o[f"own:{k}"] for k in keys])
            e = evaluate_rows([q], [x[None, :]])[0]
            if (e.G[0] <= 0).all():
                assert e.values[0, 0] <= r["objective:capacity_margin"] + 1e-9, (pid, other)
        if np.array_equal(own, [r[k] for k in keys]):
            continue
        code, out, _ = cli("point", str(run / "best" / f"{pid.rsplit('-c', 1)[0]}.yaml"), "--json")
        assert code == 0
        assert json.loads(out)["capacity_margin"] == pytest.approx(r["capacity_margin_N"], abs=1e-9)
    assert check_nesting(opt.reset_index().to_dict("records"), []).shortfalls == ()


@pytest.mark.slow
def test_killed_run_resumes_to_the_uninterrupted_result(tmp_path):
    p = _sweep_study(tmp_path, budget=2500)
    ref = run_optimization(p, out=tmp_path / "ref", report=False)
    out = tmp_path / "killed"
    args = [*CLI, "optimize", str(p), "--out", str(out), "-q", "--no-report"]
    proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    ck = out / "checkpoints" / "checkpoint-0.pkl"
    t0 = time.monotonic()
    while not ck.exists() and time.monotonic() - t0 < 60 and proc.poll() is None:
        time.sleep(0.02)
    time.sleep(0.3)  # a few generations in
    assert proc.poll() is None, "the run ended before it could be killed"
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    assert not (out / "optima.parquet").exists()
    code, _, err = cli("optimize", str(p), "--out", str(out), "-q")  # without --resume: refused
    assert code == 1 and "stale lock" in err and "--resume" in err
    code, _, err = cli("optimize", str(p), "--out", str(out), "-q", "--no-report", "--resume")
    assert code == 0, err
    prov = json.loads((out / "provenance.json").read_text())
    assert prov["resumed"] and prov["problems_resumed"] > 0
    assert prov["evaluations_this_run"] < prov["evaluations"]
    for a, b in zip(_numbers(ref), _numbers(out), strict=True):
        pd.testing.assert_frame_equal(a, b, check_exact=True)


def test_resume_without_checkpoints_says_it_starts_afresh(tmp_path):
    p = _sweep_study(tmp_path, budget=300)
    out = tmp_path / "fresh"
    code, _, err = cli("optimize", str(p), "--out", str(out), "-q", "--no-report", "--resume")
    assert code == 0, err
    assert f"vacts: note: {out}: no checkpoint of this study to resume from; starting afresh" in err
    prov = json.loads((out / "provenance.json").read_text())
    assert prov["problems_resumed"] == 0
    assert "no checkpoint of this study to resume from: started afresh" in prov["checkpoint_notes"]
    code, _, err = cli("optimize", str(p), "--out", str(out), "-q", "--no-report", "--resume")
    assert code == 0 and "starting afresh" not in err  # the finished run's checkpoints


def test_pareto_fronts_and_knees(tmp_path):
    p = write(
        tmp_path,
        name="front",
        optimize={
            "variables": VARIABLES,
            "objectives": [{"metric": "capacity_margin"}, {"metric": "width_y", "sense": "min"}],
            "constraints": [{"metric": "capacity_margin", "ge": 0}],
            "budget": 400,
            "population": 4,
            "seed": 2,
        },
    )
    run = run_optimization(p, out=tmp_path / "run")
    par = pd.read_parquet(run / "pareto.parquet")
    for arch, g in par.groupby("architecture"):
        F = np.column_stack([-g["objective:capacity_margin"], g["objective:width_y"]])
        assert nondominated(F).all()
        assert g["admissible"].all() and g["knee"].sum() == 1
        assert {"violation:capacity_margin >= 0", "active:capacity_margin >= 0"} <= set(g)
        knee = g[g["knee"]].iloc[0]
        _code, out, _ = cli("point", str(run / f"best-{arch}.yaml"), "--json")
        assert abs(json.loads(out)["capacity_margin"] - knee["capacity_margin_N"]) <= 1e-9
    assert (run / "figures" / "front-p00000.png").is_file()  # ACTS and VACTS in one figure
    assert not (run / "figures" / f"front-{par['problem'].iloc[0]}.png").exists()
    html = (run / "report.html").read_text()
    assert "The knee of each front" in html and "Pareto front." in html
    assert "the hypervolume of each front over its final value" in html  # convergence


def test_constrained_study_figures_and_verdict(tmp_path):
    doc = yaml.safe_load((STUDIES / "constrained_width.yaml").read_text())
    doc["system"] = str(VACTS)
    doc["sweep"] = {
        "environment.bounds.y[0]": [-0.5, -1.0],
        "environment.bounds.y[1]": [0.5, 1.0],
        "environment.bounds.z[1]": [0.6, 100],
        "quadrotors[*].winches[0].drum_radius": [0.005],
    }
    doc["optimize"]["budget"] = 150
    doc["optimize"]["fronts"] = doc["optimize"]["fronts"][:1]
    doc["optimize"]["fronts"][0]["budget"] = 160
    p = tmp_path / "cw.yaml"
    p.write_text(yaml.safe_dump(doc, sort_keys=False))
    run = run_optimization(p, out=tmp_path / "cw")
    names = {f.stem for f in (run / "figures").glob("*.png")}
    assert {"gamma-width", "winner-map", "formations", "front-free-20mm", "convergence"} <= names
    text = (run / "report.html").read_text()
    assert "What the model says" in text and "of 4 spaces" in text
    assert "How sure these optima are" in text and "nested spaces" in text
    assert "Assumptions that decide it" in text and "clearance between multirotor spheres" in text
    opt = pd.read_parquet(run / "optima.parquet")
    assert {"bound:y_upper", "bound:z_upper", "formation", "found_by"} <= set(opt)
    from vacts_design.optimize.nesting import check_nesting

    # after the exchange no space keeps less than a space inside it
    assert (
        check_nesting(opt.to_dict("records"), ["quadrotors[*].winches[0].drum_radius"]).shortfalls
        == ()
    )
    # 4 spaces x 2 architectures, and the knee of each architecture's front
    assert sorted(opt["kind"]) == ["front"] * 2 + ["point"] * 8


def test_the_report_carries_the_run_end_time_and_rebuilds_to_the_same_bytes(single_run, tmp_path):
    """The page says when the run ended (provenance.json), never when it was built: an
    older run's report, rebuilt today, gives the same bytes as its first build."""
    import shutil

    run = tmp_path / "run"
    shutil.copytree(single_run, run)
    prov = json.loads((run / "provenance.json").read_text())
    prov["start_time"], prov["end_time"] = "2001-02-03T04:05:00Z", "2001-02-03T04:05:06Z"
    (run / "provenance.json").write_text(json.dumps(prov))
    code, _, err = cli("report", str(run))
    assert code == 0, err
    first = (run / "report.html").read_bytes()
    assert "of the run ended 2001-02-03T04:05:06Z" in first.decode()
    assert time.strftime("%Y-%m-%d", time.gmtime()) not in first.decode()
    code, _, err = cli("report", str(run))
    assert code == 0, err
    assert (run / "report.html").read_bytes() == first
    # the figures drawn in this process or in three forked ones: the same files, in order
    from vacts_design.optimize.report import build_optimization_report

    def snapshot():
        return {p.name: p.read_bytes() for p in sorted((run / "figures").iterdir())}

    build_optimization_report(run, jobs=1)
    alone = snapshot()
    assert len(alone) >= 4 and (run / "report.html").read_bytes() == first
    build_optimization_report(run, jobs=3)
    assert snapshot() == alone and (run / "report.html").read_bytes() == first


@pytest.mark.parametrize(("seconds", "every"), [(0.0, True), (1e9, False)])
def test_checkpoints_after_the_first_generation_then_by_time_and_after_the_last(
    tmp_path, monkeypatch, seconds, every
):
    import vacts_design.optimize.run as R

    written: list[int] = []
    real = R._write_checkpoint

    def spy(path, fp, engines, done=None):
        written.append(max(e.generation for e in engines.values()))
        real(path, fp, engines, done)

    monkeypatch.setattr(R, "CHECKPOINT_SECONDS", seconds)
    monkeypatch.setattr(R, "_write_checkpoint", spy)
    p = _sweep_study(tmp_path, budget=300)
    run_optimization(p, out=tmp_path / "run", report=False, jobs=1)
    hist = pd.read_parquet(tmp_path / "run" / "history.parquet")
    last = int(hist["generation"].max())
    assert written[0] == 1 and written[-1] == last and last > 3
    if every:  # no interval: after every generation
        assert written == list(range(1, last + 1))
    else:  # a long interval: the first and the last only
        assert written == [1, last]


def test_overrides_of_a_generation_are_each_rows_variables_and_its_problems_sweep_values(
    tmp_path,
):
    """The batched construction against the row-by-row one, with a vector sweep value and
    rows split across a batch boundary (evaluate_rows)."""
    from vacts_design.optimize.evaluate import evaluate_rows, overrides_of
    from vacts_design.optimize.spec import load_optimization

    p = write(
        tmp_path,
        name="ov",
        set={"environment.bounds.y": [-1.0, 1.0]},
        sweep={"environment.bounds.y[1]": [0.55, 0.7, 0.9],
               "quadrotors[0].winches[0].offset": [[0, 0, 0], [0.01, 0, -0.02]]},
        compare=["vacts"],
        optimize={"variables": VARIABLES,
                  "objectives": [{"metric": "capacity_margin", "sense": "max"}], "budget": 60},
    )  # fmt: skip
    opt = load_optimization(p)
    probs = [q for q in opt.problems if q.group == opt.problems[0].group]
    assert len(probs) == 6
    rng = np.random.default_rng(0)
    X = [rng.uniform(10, 60, (int(n), len(VARIABLES))) for n in rng.integers(0, 5, len(probs))]
    kept = [(q, x) for q, x in zip(probs, X, strict=True) if len(x)]
    ov = overrides_of([q for q, _ in kept], [x for _, x in kept])
    r = 0
    for q, x in kept:
        for row in x:
            for j, v in enumerate(q.variables):
                assert ov[v.key][r] == row[j]
            for key, value in q.point_values.items():
                np.testing.assert_array_equal(ov[key][r], value)
            r += 1
    assert all(len(a) == r for a in ov.values())
    # and evaluate_rows cut into batches of 3 rows gives each problem its own numbers
    import vacts_design.optimize.evaluate as E

    whole = evaluate_rows(probs, X)
    E_MAX, E.MAX_ROWS = E.MAX_ROWS, 3
    try:
        cut = evaluate_rows(probs, X)
    finally:
        E.MAX_ROWS = E_MAX
    for a, b in zip(whole, cut, strict=True):
        np.testing.assert_array_equal(a.F, b.F)
        np.testing.assert_array_equal(a.G, b.G)
    one = [evaluate_rows([q], [x])[0] for q, x in zip(probs, X, strict=True)]
    for a, b in zip(whole, one, strict=True):
        np.testing.assert_array_equal(a.F, b.F)


def test_provenance_records_the_members_per_generation_as_run(tmp_path):
    """The study's population is members per variable, at least 5 for the DE and reduced to
    what the budget allows: provenance gave the population asked for only."""
    p = write(
        tmp_path,
        name="members",
        compare=["vacts"],
        optimize={"variables": VARIABLES, "population": 40, "budget": 100, "seed": 1,
                  "objectives": [{"metric": "capacity_margin", "sense": "max"}]},
    )  # fmt: skip
    run = tmp_path / "run"
    run_optimization(p, out=run, report=False)
    prov = json.loads((run / "provenance.json").read_text())
    hist = pd.read_parquet(run / "history.parquet")
    (members,) = prov["members_per_problem"].values()
    assert prov["population"] == 40 and members < 40 * len(VARIABLES)
    # the first generation evaluates exactly the members
    first = hist[hist["generation"] == hist["generation"].min()]["evaluations"].iloc[0]
    assert members == first
