"""The `vacts` command line: point, validate, exit codes and one-line errors."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from tests.support import ROOT
from vacts_design.cli import main

CONFIGS = sorted((ROOT / "configs").glob("*.yaml"))


def run(capsys, *argv):
    code = main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


@pytest.mark.parametrize("config", CONFIGS, ids=lambda p: p.name)
def test_point_json_on_every_shipped_config(capsys, config):
    code, out, err = run(capsys, "point", str(config), "--json")
    assert code == 0, err
    data = json.loads(out)
    for key in ("capacity_margin", "feasible", "tension_bounds", "manipulability", "limits"):
        assert key in data
    assert isinstance(data["feasible"], bool)
    assert len(data["tension_bounds"]) == len(data["limits"]) == len(data["cables"])
    for lo, hi in data["tension_bounds"]:
        assert lo is None or lo <= hi


def test_point_human_table(capsys):
    code, out, _ = run(capsys, "point", str(ROOT / "configs/acts_table2.yaml"))
    assert code == 0
    assert "capacity margin γ = 4.41" in out
    assert "propeller saturation" in out
    assert "manipulability" in out


@pytest.mark.parametrize("thrust_max", ["4.5", "12.5"])  # windows of 4 and 5 digits
def test_point_human_tables_put_each_value_under_its_header(capsys, thrust_max):
    cfg = str(ROOT / "configs/vacts_table2.yaml")
    code, out, _ = run(capsys, "point", cfg, "--set", f"quadrotors[*].thrust_max={thrust_max}")
    assert code == 0
    lines = out.splitlines()
    k = next(i for i, line in enumerate(lines) if line.startswith("multirotor  mass"))
    head, rows = lines[k], lines[k + 1 : k + 4]
    starts = [head.index(h) for h in ("hover window", "window at t_max", "thrust at t_max")]
    for row in rows:
        assert [row[s - 1 : s + 1][0] for s in starts] == [" "] * 3, (head, row)
        assert row[starts[0]] == "[" and row[starts[1]] == "[" and row[starts[2]].isdigit()


def test_point_without_gamma_shows_no_binding_facet(capsys):
    """Multirotors that cannot hover have no γ and so no binding facet: no line in the text,
    ``binding_facet`` (and ``binding_vertex``) null in the JSON, not facet 0."""
    cfg = str(ROOT / "configs/vacts_table2.yaml")
    args = ("point", cfg, "--set", "quadrotors[*].thrust_max=1")
    code, out, _ = run(capsys, *args)
    assert code == 0
    assert "capacity margin γ = —  [infeasible]" in out and "cannot hover" in out  # no "— N"
    assert "binding facet" not in out
    code, out, _ = run(capsys, *args, "--json")
    assert code == 0
    data = json.loads(out)
    assert data["capacity_margin"] is None
    assert data["binding_facet"] is None
    assert data["binding_vertex"] is None
    # a design with γ (here negative) keeps its facet
    code, out, _ = run(capsys, "point", cfg)
    assert "binding facet: spanned by cables 1, 2 (positive side)" in out
    code, out, _ = run(capsys, "point", cfg, "--json")
    data = json.loads(out)
    assert data["capacity_margin"] < 0
    assert data["binding_facet"] == {"index": 0, "cables": [0, 1], "side": "positive"}
    assert data["binding_vertex"] == 0


def test_set_paths_and_wildcards(capsys):
    cfg = str(ROOT / "configs/vacts_table2.yaml")
    code, out, _ = run(
        capsys,
        "point",
        cfg,
        "--json",
        "--set",
        "cables[*].inclination=40",
        "--set",
        "quadrotors[0].winches[0].offset=[0.01, 0, -0.02]",
    )
    assert code == 0
    data = json.loads(out)
    # multirotor 0 changed, the others (sharing the YAML anchor) did not
    hi = [b[1] for b in data["tension_bounds"]]
    assert hi[1] == pytest.approx(hi[2]) and hi[0] != pytest.approx(hi[1])


@pytest.mark.parametrize(
    ("sets", "needle"),
    [
        (["quadrotors[1].winches[0].drum_radius=-0.01"], "quadrotors[1].winches[0].drum_radius"),
        (["quadrotors[0].mass=-1"], "quadrotors[0].mass"),
        (["quadrotors[0].winchs=1"], "quadrotors[0].winchs"),
        (["cables[7].inclination=10"], "cables"),
        (["gravity=.nan"], "gravity"),
        (["cables[0].quadrotor=5"], "cables[0].quadrotor"),
        (["payload.mass=heavy"], "payload.mass"),
        (["no-equals-sign"], "--set"),
    ],
)
def test_bad_set_exits_2_with_key_path(capsys, sets, needle):
    argv = ["point", str(ROOT / "configs/vacts_table2.yaml")]
    for s in sets:
        argv += ["--set", s]
    code, out, err = run(capsys, *argv)
    assert code == 2
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0] and "expected" in lines[0]


def test_bad_files_exit_2(capsys, tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("architecture: vacts\nquadrotors: [\n")
    code, _, err = run(capsys, "point", str(bad))
    assert code == 2 and "bad.yaml" in err and len(err.strip().splitlines()) == 1
    code, _, err = run(capsys, "validate", str(tmp_path / "missing.yaml"))
    assert code == 2 and "missing.yaml" in err
    binary = tmp_path / "garbage.yaml"
    binary.write_bytes(bytes(range(256)) * 4)
    code, _, err = run(capsys, "validate", str(binary))
    assert code == 2 and "garbage.yaml" in err


def test_report_of_a_directory_that_is_no_run_names_every_kind_of_run(capsys, tmp_path):
    """vacts report rebuilds the report of vacts run, optimize and simulate: a directory
    holding none of their tables is not called a grid run missing results.parquet."""
    (tmp_path / "notes.txt").write_text("x")
    kinds = "vacts run, vacts optimize or vacts simulate writes one"
    code, out, err = run(capsys, "report", str(tmp_path))
    assert code == 2 and out == ""  # bad input, as a missing file: exit 2
    assert err == (
        f"vacts: error: {tmp_path}: not a run directory (none of results.parquet, "
        f"optima.parquet, timeseries.parquet: {kinds})\n"
    )
    code, out, err = run(capsys, "report", str(tmp_path / "nowhere"))
    assert (code, err) == (
        2,
        f"vacts: error: {tmp_path / 'nowhere'}: no such directory (expected a run directory: "
        f"{kinds})\n",
    )
    code, out, err = run(capsys, "report", str(tmp_path / "notes.txt"))
    assert (code, err) == (
        2,
        f"vacts: error: {tmp_path / 'notes.txt'}: not a directory (expected a run directory: "
        f"{kinds})\n",
    )


def test_validate_ok(capsys):
    code, out, _ = run(capsys, "validate", str(ROOT / "configs/prototype.yaml"))
    assert code == 0 and "valid system config" in out


def test_validate_and_simulate_blame_a_stray_optimize_section_alike(capsys, tmp_path):
    """A maneuver study with an optimize section: vacts validate took it for an optimisation
    study and blamed its maneuver section; both commands must name the stray key."""
    text = (ROOT / "studies/extra/pairs_platform.yaml").read_text()
    system = str(ROOT / "configs/pairs_rigid_body.yaml")
    study = tmp_path / "stray.yaml"
    study.write_text(
        text.replace("../../configs/pairs_rigid_body.yaml", system) + "optimize: {method: de}\n"
    )
    expected = (
        f"vacts: error: {study}: optimize: expected one of the keys name, description, "
        "system, set, maneuver, controller, disturbances, integrator, reference, got "
        "'optimize'\n"
    )
    for argv in (["validate", str(study)], ["simulate", str(study), "--out", str(tmp_path / "o")]):
        code, out, err = run(capsys, *argv)
        assert (code, out, err) == (2, "", expected), argv
    assert not (tmp_path / "o").exists()


def test_console_script_runs_without_traceback(tmp_path):
    """The installed entry point: exit 2 and no traceback on a config error."""
    bad = tmp_path / "neg.yaml"
    text = (ROOT / "configs/vacts_table2.yaml").read_text().replace("mass: 1.0}", "mass: -1.0}")
    bad.write_text(text)
    proc = subprocess.run(
        [sys.executable, "-m", "vacts_design.cli", "point", str(bad)],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    assert "payload.mass" in proc.stderr


def test_config_errors_survive_pickling():
    """Worker processes send errors back pickled: the structured fields must survive."""
    import pickle

    from vacts_design.base.errors import ConfigError, StudyError

    for cls in (ConfigError, StudyError):
        err = pickle.loads(pickle.dumps(cls("a.yaml", "x[0].y", "a number >= 0", -1)))
        assert type(err) is cls
        assert (err.source, err.path, err.got) == ("a.yaml", "x[0].y", -1)
        assert str(err) == "a.yaml: x[0].y: expected a number >= 0, got -1"


@pytest.mark.parametrize(
    "argv",
    [["point"], ["bogus"], ["point", "x.yaml", "--set", "-x=1"], ["run", "s.yaml", "--jobs", "x"]],
)
def test_usage_errors_are_one_line_exit_2(capsys, argv):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    err = capsys.readouterr().err
    assert exc.value.code == 2
    assert len(err.strip().splitlines()) == 1 and "error:" in err


def test_the_package_starts_from_current_bytecode():
    """`make` writes the package's bytecode even under PYTHONDONTWRITEBYTECODE, and again when
    a source changes: otherwise every `vacts` command compiles ~15 000 lines (~70 ms)."""
    import importlib.util

    import vacts_design

    pkg = Path(vacts_design.__file__).parent
    stale = []
    for src in sorted(pkg.glob("*.py")):
        pyc = Path(importlib.util.cache_from_source(str(src)))
        st = src.stat()
        head = pyc.read_bytes()[:16] if pyc.exists() else b""
        current = (
            head[:4] == importlib.util.MAGIC_NUMBER
            and int.from_bytes(head[4:8], "little") == 0  # timestamp-checked
            and int.from_bytes(head[8:12], "little") == int(st.st_mtime) & 0xFFFFFFFF
            and int.from_bytes(head[12:16], "little") == st.st_size & 0xFFFFFFFF
        )
        if not current:
            stale.append(src.name)
    assert not stale, f"no current bytecode for {stale}: `make` writes it (compileall)"


def test_the_command_runs_one_openblas_thread_unless_told_otherwise():
    """``vacts`` sets OPENBLAS_NUM_THREADS=1 before numpy is imported (its spinning threads
    only took the second core from the report's readers); a user's own setting wins."""
    import os

    code = (
        "import vacts_design.cli, os; "
        "print(os.environ['OPENBLAS_NUM_THREADS'], open('/proc/self/status').read()"
        ".split('Threads:')[1].split()[0])"
    )
    env = {k: v for k, v in os.environ.items() if k != "OPENBLAS_NUM_THREADS"}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert out.stdout.split() == ["1", "1"], out.stderr
    env["OPENBLAS_NUM_THREADS"] = "2"
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert out.stdout.split()[0] == "2", out.stderr


@pytest.mark.parametrize(
    ("command", "expected"),
    [
        ("run", "a positive number of workers (or -1: all CPUs)"),
        ("optimize", "a positive number of processes (or -1: all CPUs)"),
        ("simulate", "an integer from 1 to 1024 (or -1: all CPUs)"),
    ],
)
def test_a_bad_jobs_option_names_the_option_not_a_key_path(capsys, tmp_path, command, expected):
    """``--jobs 0`` said ``--jobs: <root>: expected ...``: an option has no key path.  Every
    command that takes ``--jobs`` takes -1 for all CPUs."""
    study = {
        "run": ROOT / "studies" / "inclination.yaml",
        "optimize": ROOT / "studies" / "constrained_width_small.yaml",
        "simulate": ROOT / "studies" / "resize.yaml",
    }[command]
    code = main([command, str(study), "--jobs", "0", "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err.strip()
    assert code == 2 and err == f"vacts: error: --jobs: expected {expected}, got 0", err
    assert not (tmp_path / "o").exists()
