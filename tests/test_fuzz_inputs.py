"""Property-based fuzzing of every input at the CLI level: study files, ``--set`` values and
system configs, through :func:`vacts_design.cli.main` (``validate``, ``run``, ``point``).

The contract (README "Limits and failure modes", issue 5 item 1): every input ends either in
exit 0 with a result, or in exit 2 with exactly one stderr line that names the file (and, for
schema errors, a key path) and says what was ``expected`` -- never a traceback, never another
exit code, never a hang.  YAML is loaded safely: ``!!python/...`` tags construct nothing.

``tests/test_config.py`` and ``tests/test_paths.py`` fuzz the library functions
(``validate_system``, ``override_system``, ``parse_set_argument``); here the same kinds of
input go through the command line, where valid mutants are also *evaluated* (``point``) or
*run* (``run`` on tiny sweeps), so that a crash of the numerical core on an extreme but valid
value, or a study error found only after computing started, shows up too.

``VACTS_FUZZ_SCALE=10 pytest tests/test_fuzz_inputs.py`` runs ten times more examples.
"""

from __future__ import annotations

import contextlib
import copy
import io
import json
import math
import os
import re
import tempfile
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tests.support import ROOT
from vacts_design.cli import main
from vacts_design.config.loading import load_system
from vacts_design.config.schema import leaf_paths

TABLE2 = ROOT / "configs" / "vacts_table2.yaml"
CONFIG_FILES = sorted((ROOT / "configs").glob("*.yaml"))
STUDY_FILES = sorted((ROOT / "studies").glob("*.yaml")) + sorted(
    (ROOT / "tests" / "data" / "studies").glob("*.yaml")
)
SCALE = max(1, int(os.environ.get("VACTS_FUZZ_SCALE", "1")))
#: Valid mutants with at most this many design points are also run.
MAX_RUN_POINTS = 16


def fuzz(n: int):
    return settings(
        max_examples=n * SCALE,
        deadline=None,
        derandomize=SCALE == 1,  # the default run is reproducible; scaled runs explore
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
        database=None,
    )


# --------------------------------------------------------------------------------------
# running the CLI in-process and checking the outcome
# --------------------------------------------------------------------------------------
def cli(*argv: str) -> tuple[int, str, str]:
    """``main(argv)`` with stdout/stderr captured; Python warnings that the console script
    would print (all but the deprecation kinds Python hides by default) count as stderr
    lines."""
    out, err = io.StringIO(), io.StringIO()
    with (
        contextlib.redirect_stdout(out),
        contextlib.redirect_stderr(err),
        warnings.catch_warnings(record=True) as caught,
    ):
        warnings.simplefilter("always")
        try:
            code = main(list(argv))
        except SystemExit as exc:  # argparse
            code = exc.code
    hidden = (DeprecationWarning, PendingDeprecationWarning, ImportWarning)
    shown = [w for w in caught if not issubclass(w.category, hidden)]
    text = err.getvalue() + "".join(f"{w.category.__name__}: {w.message}\n" for w in shown)
    return code, out.getvalue(), text


def _key_path(line: str, names: tuple[str, ...]) -> str | None:
    """The key path of ``vacts: error: FILE[ (after ...)]: PATH: expected ...``."""
    rest = line.removeprefix("vacts: error: ")
    for n in sorted(names, key=len, reverse=True):
        if not rest.startswith(n):
            continue
        tail = rest[len(n) :]
        if tail.startswith(" (") and "): " in tail:
            tail = tail[tail.index("): ") + 1 :]
        if tail.startswith(": ") and ": expected " in tail:
            return tail[2 : tail.index(": expected ")]
    return None


def check_error(code: int, out: str, err: str, names: tuple[str, ...], *, key_path: bool) -> str:
    """Exit 2, nothing on stdout, one stderr line ``vacts: error: FILE...: PATH: expected ...``
    where FILE is one of ``names``; ``key_path``: PATH is a key path, not ``<file>``."""
    assert code == 2, f"exit {code}: {err!r}"
    assert "Traceback" not in err and "internal error" not in err, err
    assert out == "", out
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    line = lines[0]
    assert line.startswith("vacts: error: "), line
    assert "expected" in line, line
    path = _key_path(line, names)
    assert path, (names, line)
    if key_path:
        assert path != "<file>", line
    return line


def check_outcome(result, names, *, key_path=False, ok_needle=None) -> bool:
    """Exit 0 (and ``ok_needle`` on stdout) or a well-formed exit 2; True if valid."""
    code, out, err = result
    assert "Traceback" not in err and "internal error" not in err, err
    if code == 0:
        if ok_needle is not None:
            assert ok_needle in out, out
        return True
    check_error(code, out, err, names, key_path=key_path)
    return False


# --------------------------------------------------------------------------------------
# base documents: every shipped study, its sweep shrunk to at most 2 values per axis
# --------------------------------------------------------------------------------------
def _shrink(spec):
    if isinstance(spec, dict) and len(spec) == 1:
        kind, args = next(iter(spec.items()))
        if kind in ("linspace", "logspace"):
            return {kind: [args[0], args[1], min(int(args[2]), 2)]}
        return spec
    if isinstance(spec, list):
        return spec[:2]
    return spec


def _base_study(path: Path) -> dict:
    doc = yaml.safe_load(path.read_text(encoding="utf-8"))
    doc["system"] = str((path.parent / doc["system"]).resolve())
    if "maneuver" not in doc:  # a maneuver study (vacts simulate) has no sweep to shrink
        doc["sweep"] = {k: _shrink(v) for k, v in (doc.get("sweep") or {}).items()}
    return doc


BASE_STUDIES = {p.name: _base_study(p) for p in STUDY_FILES}
BASE_CONFIGS = {p.name: yaml.safe_load(p.read_text(encoding="utf-8")) for p in CONFIG_FILES}
TABLE2_LEAVES = leaf_paths(load_system(TABLE2))


def _points(stdout: str) -> int | None:
    m = re.search(r"\((\d+) design points\)", stdout)
    return int(m.group(1)) if m else None


def check_results(out_dir: Path, points: int) -> None:
    """A finished run: the table has one row per (point, architecture), statuses are known
    and every row that is not ``ok`` says why; no lock or temporary file is left."""
    resolved = yaml.safe_load((out_dir / "study.yaml").read_text(encoding="utf-8"))
    compare = resolved["compare"]
    df = pd.read_parquet(out_dir / "results.parquet")
    assert len(df) == points * len(compare)
    assert df["point"].tolist() == [p for p in range(points) for _ in compare]
    assert df["architecture"].astype(str).tolist() == list(compare) * points
    status = df["status"].astype(str)
    assert set(status) <= {"ok", "infeasible", "error"}
    reason = df["reason"].astype(object)
    bad = status != "ok"
    assert reason[bad].map(lambda r: isinstance(r, str) and r.strip() != "").all()
    if "capacity_margin_N" in df:
        nan = df["capacity_margin_N"].isna()
        assert not (nan & ~bad).any(), "a NaN capacity margin with status ok"
    assert not (out_dir / "run.lock").exists()
    assert not [p for p in out_dir.rglob("*") if ".tmp-" in p.name]


def study_names(study: Path, doc) -> tuple[str, ...]:
    """The files an error about ``study`` may name: the study, and its system config (as
    written and as resolved against the study's directory)."""
    system = doc.get("system") if isinstance(doc, dict) else None
    if not isinstance(system, str) or not system:
        return (str(study),)
    return (str(study), system, os.path.normpath(study.parent / Path(system).expanduser()))


def validate_and_run(study: Path, names: tuple[str, ...], *, key_path: bool) -> bool:
    """``vacts validate`` then ``vacts run`` on ``study``: the same verdict, each well-formed;
    a valid study of at most MAX_RUN_POINTS points is run and its table checked."""
    v = cli("validate", str(study))
    valid = check_outcome(v, names, key_path=key_path, ok_needle="valid")
    points = _points(v[1]) if valid else None
    if valid and "valid system config" in v[1]:
        return True  # neither `system` nor `sweep`: validated as a system config
    if valid and (points is None or points > MAX_RUN_POINTS):
        return True  # too large to run here (validation is lazy, a run is not)
    out_dir = study.parent / "out"
    r = cli("run", str(study), "--out", str(out_dir), "-q", "--no-report")
    ran = check_outcome(r, names, key_path=key_path, ok_needle="results:")
    assert ran == valid, f"validate said {v}, run said {r}"
    if ran:
        check_results(out_dir, points)
    else:  # a bad study is refused before the run directory is created
        assert not out_dir.exists(), r
    return ran


# --------------------------------------------------------------------------------------
# strategies: values, keys, sweep specs, plots, designs, special files
# --------------------------------------------------------------------------------------
NAN, INF = math.nan, math.inf


def sample(values: list):
    """sampled_from, each draw a fresh copy (mutations never touch the constants)."""
    return st.sampled_from(values).map(copy.deepcopy)


SPECIAL_VALUES = [
    "x",
    "",
    " ",
    NAN,
    INF,
    -INF,
    1e308,
    -1e308,
    10**400,
    -(10**400),
    2**63,
    -1,
    -1e-9,
    0,
    0.0,
    -0.0,
    5e-324,
    1.5,
    3,
    [],
    {},
    None,
    True,
    False,
    [1, 2],
    [[1, 2]],
    [NAN] * 3,
    [None],
    [[]],
    {"a": 1},
    "acts",
    "vacts",
    "best",
    "line",
    "capacity_margin",
    "cables[*].inclination",
    "../../etc",
    ".nan",
    "1e400",
    "é\u202e",
]
SCALARS = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-(10**6), 10**6),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=8),
)
STUDY_KEYS = st.one_of(
    st.sampled_from(
        [
            "colour",
            "sweeps",
            "Name",
            "name",
            "system",
            "sweep",
            "zip",
            "set",
            "compare",
            "metrics",
            "plots",
            "designs",
            "chunk_size",
            "linspace",
            "range",
            "logspace",
            "type",
            "label",
            "select",
            "at",
            "x",
            "y",
            "z",
            "hue",
            "mark",
            "reference",
            "",
            "cables[*].inclination",
            "quadrotors[*].winches[0].drum_radiu",
        ]
    ),
    st.text(max_size=6),
)
STRUCTURES = st.recursive(
    SCALARS,
    lambda kids: st.one_of(
        st.lists(kids, max_size=4), st.dictionaries(STUDY_KEYS, kids, max_size=4)
    ),
    max_leaves=12,
)
REPLACEMENTS = st.one_of(sample(SPECIAL_VALUES), SCALARS, STRUCTURES)

AXIS_KEYS = [
    "cables[*].inclination",
    "cables[0].azimuth",
    "cables[*].length",
    "quadrotors[*].winches[0].drum_radius",
    "quadrotors[1].winches[0].rot_z",
    "quadrotors[*].winches[0].offset",
    "quadrotors[*].winches[0].exit",
    "quadrotors[*].layout",
    "quadrotors[*].yaw",
    "quadrotors[*].mass",
    "quadrotors[*].thrust_min",
    "payload.mass",
    "gravity",
    "tension_min",
    "moment_scale",
    "task.external_wrench",
    "architecture",
    "payload",
    "quadrotors[7].mass",
    "cables[-1].inclination",
    "cables[*].inclination[0]",
    "quadrotors[*].winches[*].torque_max",
    "quadrotors[*].com",
    "cables[*]",
    "cables[*].attachment",
    "cables[*].quadrotor",
    "cables[**].x",
    "quadrotors[*].winches[0].drum_radiu",
    "",
    "[",
    "a..b",
]
BAD_SPECS = [
    {"linspace": [0, 1, -3]},
    {"linspace": [0, 1, 0]},
    {"linspace": [0, 1]},
    {"linspace": [0, 1, 2.5]},
    {"linspace": [0, 1, True]},
    {"linspace": [0, 1, 10**30]},
    {"linspace": [NAN, 1, 2]},
    {"linspace": [0, INF, 2]},
    {"linspace": [0, 1e300, 2]},
    {"linspace": "0, 1, 3"},
    {"linspace": None},
    {"linspace": [0, 1, 2], "range": [0, 1, 0.5]},
    {"logspace": [0, 400, 2]},
    {"range": [0, 1, 0]},
    {"range": [0, 1, -0.1]},
    {"range": [1, 0, 0.1]},
    {"range": [0, 1e9, 1e-9]},
    {"range": [1e9, -1e9, -1]},
    {"range": [NAN, 1, 0.1]},
    {"range": [0, 1]},
    {"arange": [0, 1, 0.1]},
    {},
    [],
    [[]],
    [None],
    [NAN],
    [INF],
    [1e308],
    [-1e308],
    [True, False],
    ["", "x"],
    ["drum", 0.01],
    [[1, 2, 3], [1, 2]],
    [[1, 2, 3], 4],
    [[NAN, 0, 0]],
    [{}],
    [0.01, "0.02"],
    "0.01",
    0.01,
    None,
    {"logspace": [-400, -300, 2]},  # valid: drum radii 0 and 1e-300
    {"linspace": [0.005, 0.05, 1_000_000]},  # valid, too big to run here
]
#: The specs above that are invalid.
INVALID_SPECS = BAD_SPECS[:-2]
NUMBER = st.one_of(
    st.sampled_from([0, 1, -1, 0.5, 2, 10, 45, 1e9, -1e9, 1e10, 1e-300, NAN, INF, -INF, True]),
    st.floats(-100, 100),
    st.integers(-5, 5),
)
RANDOM_SPECS = st.one_of(
    st.dictionaries(
        st.sampled_from(["linspace", "logspace", "range"]),
        st.lists(NUMBER, min_size=0, max_size=4),
        min_size=1,
        max_size=1,
    ),
    st.lists(
        st.one_of(NUMBER, st.sampled_from(["drum", "guide", "plus", "x", "optimal"])),
        min_size=0,
        max_size=3,
    ),
    st.lists(st.lists(NUMBER, min_size=0, max_size=4), min_size=1, max_size=2),
)
SPECS = st.one_of(sample(BAD_SPECS), RANDOM_SPECS)
METRIC_NAMES = st.sampled_from(
    [
        "capacity_margin",
        "capacity_margin_N",
        "tension_max[0]",
        "tension_max[9]",
        "tension_min",
        "limit_hi[0]",
        "thrust[2]",
        "reciprocal_manipulability",
        "manipulability",
        "wrench_volume",
        "feasible",
        "speed",
        "cables[*].inclination",
        "",
    ]
)


@st.composite
def plots(draw, axes):
    names = (
        st.sampled_from([*axes, "architecture", "nope", "cables[*].azimuth"])
        if axes
        else st.text(max_size=4)
    )
    kind = draw(st.sampled_from(["line", "heatmap", "spaces", "pie", None]))
    plot: dict = {} if kind is None else {"type": kind}
    for key, values in [
        ("x", names),
        ("y", st.one_of(names, METRIC_NAMES)),
        ("z", METRIC_NAMES),
        ("hue", st.one_of(names, st.lists(names, max_size=3), st.none())),
        ("design", st.sampled_from(["best", "nominal", "nope", ""])),
        ("architecture", st.sampled_from(["acts", "vacts", "tacts"])),
        ("mark", st.sampled_from(["optimum", None, "max"])),
        ("reference", sample([None, {"x": 50, "label": "r"}, {"x": NAN}, {"q": 1}, 3])),
        ("name", st.sampled_from(["fig", "../up", "Fig 1", ""])),
        ("xscale", st.sampled_from(["log", "linear", "symlog"])),
        ("colour", REPLACEMENTS),
    ]:
        if draw(st.integers(0, 3)) == 0:
            plot[key] = draw(values)
    return plot


@st.composite
def designs(draw, axes):
    d: dict = {}
    if draw(st.booleans()):
        d["label"] = draw(st.sampled_from(["best", "nominal", "Best!", "", "a/b", "x" * 70]))
    if draw(st.booleans()):
        d["select"] = draw(st.sampled_from(["best", "worst", None]))
    if draw(st.booleans()):
        keys = st.sampled_from([*axes, "nope"]) if axes else st.text(max_size=4)
        d["at"] = draw(st.dictionaries(keys, st.one_of(NUMBER, sample(SPECIAL_VALUES)), max_size=2))
    if draw(st.integers(0, 3)) == 0:
        d[draw(STUDY_KEYS)] = draw(REPLACEMENTS)
    return d


def special_system(kind: str, tmp: Path, study: Path) -> str:
    """A `system:` value pointing at a missing file, a directory, a binary file..."""
    if kind == "missing":
        return str(tmp / "nope.yaml")
    if kind == "relative-missing":
        return "../nope/vacts.yaml"
    if kind == "directory":
        return str(tmp)
    if kind == "self":
        return study.name
    if kind == "dev-zero":
        return "/dev/zero"
    if kind == "empty-string":
        return ""
    if kind.startswith("config:"):
        return str(ROOT / "configs" / kind.split(":", 1)[1])
    if kind == "fifo":  # opening it would block: it must never be opened
        fifo = tmp / "sys-fifo.yaml"
        os.mkfifo(fifo)
        return str(fifo)
    if kind == "symlink-dev-zero":
        link = tmp / "sys-link.yaml"
        link.symlink_to("/dev/zero")
        return str(link)
    if kind == "oversize":  # sparse: 2 MiB + 1 byte of nothing
        big = tmp / "sys-big.yaml"
        with open(big, "wb") as fh:
            fh.truncate(2 * 1024 * 1024 + 1)
        return str(big)
    contents = {
        "binary": bytes(range(256)) * 3,
        "non-utf8": b"architecture: vacts\ngravity: 9.81\xff\xfe\n",
        "utf16": TABLE2.read_text(encoding="utf-8").encode("utf-16"),
        "empty-file": b"",
        "bad-yaml": b"architecture: vacts\nquadrotors: [\n",
        "nul": b"gravity: 9.81\x00\n",
        "invalid-config": TABLE2.read_bytes().replace(b"mass: 1.05", b"mass: -1.05"),
        "python-tag": b"payload: !!python/object/apply:os.system ['true']\n",
        "list": b"- 1\n- 2\n",
    }
    p = tmp / f"sys-{kind}.yaml"
    p.write_bytes(contents[kind])
    return str(p)


SYSTEM_KINDS = [
    "missing",
    "relative-missing",
    "directory",
    "self",
    "dev-zero",
    "empty-string",
    "binary",
    "non-utf8",
    "utf16",
    "empty-file",
    "bad-yaml",
    "nul",
    "invalid-config",
    "python-tag",
    "list",
    "fifo",
    "symlink-dev-zero",
    "oversize",
    *(f"config:{p.name}" for p in CONFIG_FILES),
]


# --------------------------------------------------------------------------------------
# document mutation
# --------------------------------------------------------------------------------------
def _container_paths(obj, prefix=()):
    out = [prefix]
    if isinstance(obj, dict):
        for k, v in obj.items():
            out.extend(_container_paths(v, (*prefix, k)))
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            out.extend(_container_paths(v, (*prefix, i)))
    return out


def _resolve(doc, path):
    parent = doc
    for tok in path[:-1]:
        parent = parent[tok]
    return parent, path[-1]


def mutate_tree(draw, doc, keys, replacements):
    """One generic mutation at any depth: delete a key or item, add an unknown key (or
    item), or replace a value."""
    paths = _container_paths(doc)
    path = draw(st.sampled_from(paths))
    kind = draw(st.sampled_from(["delete", "insert", "replace"]))
    if not path:  # the root: only insertions
        if isinstance(doc, dict):
            doc[draw(keys)] = draw(replacements)
        return
    parent, last = _resolve(doc, path)
    if kind == "delete":
        del parent[last]
    elif kind == "insert" and isinstance(parent[last], dict):
        parent[last][draw(keys)] = draw(replacements)
    elif kind == "insert" and isinstance(parent[last], list):
        target = parent[last]
        target.insert(draw(st.integers(0, len(target))), draw(replacements))
    else:
        parent[last] = draw(replacements)


def mutate_study(draw, doc: dict, tmp: Path, study: Path) -> None:
    axes = list(doc.get("sweep") or {}) if isinstance(doc.get("sweep"), dict) else []
    kind = draw(
        st.sampled_from(
            [
                "tree",
                "tree",
                "spec",
                "axis",
                "zip",
                "plot",
                "design",
                "system",
                "set",
                "lists",
                "chunk_size",
            ]
        )
    )
    if kind == "tree":
        mutate_tree(draw, doc, STUDY_KEYS, REPLACEMENTS)
    elif kind == "spec" and axes:
        doc["sweep"][draw(st.sampled_from(axes))] = draw(SPECS)
    elif kind == "axis":
        sweep = doc["sweep"] if isinstance(doc.get("sweep"), dict) else {}
        if axes and draw(st.booleans()):
            sweep.pop(draw(st.sampled_from(axes)))
        key = draw(
            st.one_of(st.sampled_from(AXIS_KEYS + TABLE2_LEAVES), st.integers(0, 3), st.none())
        )
        sweep[key] = draw(st.one_of(RANDOM_SPECS, sample(BAD_SPECS)))
        doc["sweep"] = sweep
    elif kind == "zip":
        names = (
            st.sampled_from([*axes, "nope", "cables[*].azimuth", ""])
            if axes
            else st.text(max_size=3)
        )
        doc["zip"] = draw(
            st.one_of(
                st.lists(st.lists(names, max_size=3), max_size=2),
                st.lists(names, max_size=2),
                sample(SPECIAL_VALUES),
            )
        )
    elif kind == "plot":
        plist = doc.get("plots") if isinstance(doc.get("plots"), list) else []
        plist.append(draw(plots(axes)))
        doc["plots"] = plist
    elif kind == "design":
        dlist = doc.get("designs") if isinstance(doc.get("designs"), list) else []
        dlist.append(draw(designs(axes)))
        doc["designs"] = dlist
    elif kind == "system":
        doc["system"] = special_system(draw(st.sampled_from(SYSTEM_KINDS)), tmp, study)
    elif kind == "set":
        fixed = doc.get("set") if isinstance(doc.get("set"), dict) else {}
        key = draw(st.sampled_from(AXIS_KEYS + TABLE2_LEAVES))
        fixed[key] = draw(st.one_of(NUMBER, sample(SPECIAL_VALUES)))
        doc["set"] = fixed
    elif kind == "lists":
        key = draw(st.sampled_from(["compare", "metrics"]))
        vocab = ["acts", "vacts", "tacts", "capacity_margin", "wrench_volume", "speed", "", None]
        doc[key] = draw(
            st.one_of(st.lists(st.sampled_from(vocab), max_size=3), sample(SPECIAL_VALUES))
        )
    elif kind == "chunk_size":
        doc["chunk_size"] = draw(
            st.sampled_from([0, -1, 1, 2, 1.5, 10**7 + 1, 10**30, True, "10", None, NAN])
        )


TEXT_GARBAGE = st.sampled_from(
    [
        ":",
        "- ",
        "[",
        "]",
        "{",
        "}",
        "'",
        '"',
        "\t",
        "&a ",
        "*a",
        "*b ",
        "<<: *a\n",
        "!!python/object/apply:os.system ['true'] ",
        "!foo ",
        "%YAML 1.1\n",
        "---\n",
        "...\n",
        "\n  bad indent: 1\n",
        "name: again\n",
        "? ",
        "|",
        ">",
        "@",
        "`",
        "\x07",
        "\u2028",
        "\ufeff",
    ]
)


def mutate_text(draw, data: bytes) -> bytes:
    """A byte-level mutation of a YAML file: garbage inserted, truncation, a flipped byte,
    a non-UTF-8 byte, a NUL, a re-encoding, a second document."""
    kind = draw(
        st.sampled_from(
            ["insert", "truncate", "flip", "non-utf8", "nul", "utf16", "bom", "second-doc"]
        )
    )
    pos = draw(st.integers(0, len(data)))
    if kind == "insert":
        return data[:pos] + draw(TEXT_GARBAGE).encode("utf-8") + data[pos:]
    if kind == "truncate":
        return data[:pos]
    if kind == "flip" and data:
        i = min(pos, len(data) - 1)
        return data[:i] + bytes([data[i] ^ draw(st.integers(1, 255))]) + data[i + 1 :]
    if kind == "non-utf8":
        return (
            data[:pos]
            + draw(st.sampled_from([b"\xff", b"\xc3", b"\xed\xa0\x80", b"\x80"]))
            + data[pos:]
        )
    if kind == "nul":
        return data[:pos] + b"\x00" + data[pos:]
    if kind == "utf16":
        return data.decode("utf-8", "replace").encode("utf-16")
    if kind == "bom":
        return b"\xef\xbb\xbf" + data
    return data + b"\n---\nname: second\n"


def dump(doc) -> bytes:
    return yaml.safe_dump(doc, sort_keys=False, allow_unicode=True).encode("utf-8")


# --------------------------------------------------------------------------------------
# sanity of the bases: every shrunk shipped study validates and runs
# --------------------------------------------------------------------------------------
@pytest.mark.timeout(120)
@pytest.mark.parametrize("name", sorted(BASE_STUDIES))
def test_shrunk_shipped_studies_validate_and_run(tmp_path, name):
    p = tmp_path / "study.yaml"
    p.write_bytes(dump(BASE_STUDIES[name]))
    assert validate_and_run(p, (str(p),), key_path=True)


# --------------------------------------------------------------------------------------
# study files
# --------------------------------------------------------------------------------------
@pytest.mark.timeout(180 * SCALE)
@fuzz(90)
@given(st.data())
def test_fuzz_mutated_studies(data):
    draw = data.draw
    name = draw(st.sampled_from(sorted(BASE_STUDIES)))
    doc = copy.deepcopy(BASE_STUDIES[name])
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        p = tmp / "study.yaml"
        for _ in range(draw(st.integers(1, 3))):
            mutate_study(draw, doc, tmp, p)
        names = study_names(p, doc)
        raw = dump(doc)
        text_level = draw(st.integers(0, 4)) == 0
        if text_level:
            raw = mutate_text(draw, raw)
        p.write_bytes(raw)
        validate_and_run(p, names, key_path=not text_level)


@pytest.mark.timeout(120 * SCALE)
@fuzz(60)
@given(
    st.dictionaries(
        st.sampled_from(
            [
                "name",
                "system",
                "sweep",
                "zip",
                "set",
                "compare",
                "metrics",
                "plots",
                "designs",
                "chunk_size",
                "x",
            ]
        ),
        STRUCTURES,
        max_size=6,
    ),
    st.booleans(),
)
def test_fuzz_random_study_structures(doc, with_system):
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "study.yaml"
        if with_system:
            doc = {"name": "fuzz", "system": str(TABLE2), **doc}
        p.write_bytes(dump(doc))
        validate_and_run(p, study_names(p, doc), key_path=True)


@pytest.mark.timeout(60 * SCALE)
@fuzz(50)
@given(st.one_of(st.binary(max_size=300), st.text(max_size=80).map(lambda s: s.encode("utf-8"))))
def test_fuzz_study_bytes(blob):
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "study.yaml"
        p.write_bytes(blob)
        validate_and_run(p, (str(p),), key_path=False)


#: `system:` values that cannot be read as YAML: the study's `system` key is named.
UNREADABLE_SYSTEMS = {
    "missing",
    "relative-missing",
    "directory",
    "dev-zero",
    "empty-string",
    "binary",
    "non-utf8",
    "utf16",
    "nul",
    "fifo",
    "symlink-dev-zero",
    "oversize",
}


@pytest.mark.timeout(60)
@pytest.mark.parametrize("kind", SYSTEM_KINDS)
def test_study_system_pointing_anywhere(tmp_path, kind):
    p = tmp_path / "study.yaml"
    doc = copy.deepcopy(BASE_STUDIES["table2_small.yaml"])
    doc["system"] = special_system(kind, tmp_path, p)
    p.write_bytes(dump(doc))
    names = study_names(p, doc)
    valid = validate_and_run(p, names, key_path=True)
    assert valid == kind.startswith("config:")
    line = cli("validate", str(p))[2]
    if kind in UNREADABLE_SYSTEMS:
        assert line.startswith(f"vacts: error: {p}: system: expected "), line
    elif not valid:  # a readable but invalid system config: its own file and key path
        assert line.startswith(f"vacts: error: {names[-1]}: "), line


@pytest.mark.timeout(60)
@pytest.mark.parametrize("spec", INVALID_SPECS, ids=repr)
def test_bad_sweep_specs_at_the_cli(tmp_path, spec):
    p = tmp_path / "study.yaml"
    doc = copy.deepcopy(BASE_STUDIES["table2_small.yaml"])
    doc["sweep"]["quadrotors[*].winches[0].drum_radius"] = spec
    p.write_bytes(dump(doc))
    assert not validate_and_run(p, (str(p),), key_path=True)
    line = cli("validate", str(p))[2]
    assert "sweep['quadrotors[*].winches[0].drum_radius']" in line, line


@pytest.mark.timeout(30)
@pytest.mark.parametrize("kind", ["fifo", "symlink-dev-zero", "oversize", "directory", "missing"])
def test_special_files_as_study_or_config_never_hang(tmp_path, kind):
    f = Path(special_system(kind, tmp_path, tmp_path / "unused.yaml"))
    for argv in (
        ("validate", str(f)),
        ("run", str(f), "--out", str(tmp_path / "out"), "-q", "--no-report"),
        ("point", str(f)),
    ):
        line = check_error(*cli(*argv), (str(f),), key_path=False)
        assert f"{f}: <file>: expected " in line, line
    assert not (tmp_path / "out").exists()


@pytest.mark.timeout(60)
@pytest.mark.parametrize(
    "filename", ["my study.yaml", "étude-π.yaml", "a:b.yaml", "-dash.yaml", "line\nbreak.yaml"]
)
def test_odd_file_names_give_one_line(tmp_path, filename):
    doc = copy.deepcopy(BASE_STUDIES["table2_small.yaml"])
    doc["sweep"]["cables[*].inclination"] = {"linspace": [40, 60, 0]}
    p = tmp_path / filename
    p.write_bytes(dump(doc))
    for argv in (("validate", str(p)), ("run", str(p), "--out", str(tmp_path / "o"), "-q")):
        code, out, err = cli(*argv)
        assert code == 2 and out == "", (code, err)
        lines = err.strip().splitlines()
        assert len(lines) == 1 and "expected" in lines[0], err
        assert "sweep['cables[*].inclination'].linspace[2]" in lines[0], err
        assert str(p).replace("\n", "\\n") in lines[0], err  # control characters escaped
    c = tmp_path / ("cfg-" + filename)
    c.write_bytes(TABLE2.read_bytes().replace(b"mass: 1.0}", b"mass: -1.0}"))
    code, out, err = cli("point", str(c))
    assert code == 2 and len(err.strip().splitlines()) == 1 and "payload.mass" in err, err


@pytest.mark.timeout(60)
@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--jobs", "0"], "--jobs"),
        (["--jobs", "-2"], "--jobs"),
        (["--chunk-size", "0"], "--chunk-size"),
        (["--chunk-size", "-5"], "--chunk-size"),
        (["--scheduler", "tcp://127.0.0.1:1"], "--scheduler"),
    ],
)
def test_bad_run_arguments_exit_2_before_anything_is_written(tmp_path, args, needle):
    p = tmp_path / "study.yaml"
    p.write_bytes(dump(BASE_STUDIES["table2_small.yaml"]))
    code, out, err = cli("run", str(p), "--out", str(tmp_path / "out"), "-q", *args)
    assert code == 2 and out == "", (code, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"vacts: error: {needle}"), err
    assert "expected" in lines[0], err
    assert not (tmp_path / "out").exists()


@pytest.mark.timeout(60)
@pytest.mark.parametrize(
    "spec",
    [{"range": [0, 1, 5e-324]}, {"range": [0, 1e9, 1e-300]}, {"range": [-1e9, 1e9, 1e-300]}],
    ids=repr,
)
def test_range_whose_length_overflows_is_a_study_error(tmp_path, spec):
    p = tmp_path / "study.yaml"
    doc = copy.deepcopy(BASE_STUDIES["table2_small.yaml"])
    doc["sweep"]["quadrotors[*].winches[0].drum_radius"] = spec
    p.write_bytes(dump(doc))
    line = check_error(*cli("validate", str(p)), (str(p),), key_path=True)
    assert "sweep['quadrotors[*].winches[0].drum_radius'].range" in line, line
    assert "at most 10000000 values" in line, line


@pytest.mark.timeout(60)
@pytest.mark.parametrize(
    ("key", "values"),
    [
        ("cables[*].inclination", [45, -10]),
        ("cables[*].inclination", [45, 200]),
        ("quadrotors[*].arm_length", [0.17, 0.0]),
        ("quadrotors[*].km", [5.4e-8, 0.0]),
    ],
)
def test_swept_values_the_schema_refuses_are_refused_up_front(tmp_path, key, values):
    p = tmp_path / "study.yaml"
    doc = copy.deepcopy(BASE_STUDIES["table2_small.yaml"])
    doc["sweep"] = {key: values}
    doc["designs"] = [{"label": "best", "select": "best"}]
    p.write_bytes(dump(doc))
    line = check_error(*cli("validate", str(p)), (str(p),), key_path=True)
    assert f"sweep['{key}']" in line and "values the system accepts" in line, line
    # the same verdict as `vacts point --set` on the same value
    single = key.replace("[*]", "[0]")
    check_error(
        *cli("point", str(TABLE2), f"--set={single}={values[1]}"), (str(TABLE2),), key_path=True
    )


@pytest.mark.timeout(120)
def test_console_script_prints_exactly_one_line(tmp_path):
    """The real console (a subprocess): no warning, banner or traceback besides the line."""
    import subprocess
    import sys

    p = tmp_path / "study.yaml"
    doc = copy.deepcopy(BASE_STUDIES["table2_small.yaml"])
    doc["sweep"]["cables[*].inclination"] = {"range": [0, 1, 0]}
    p.write_bytes(dump(doc))
    garbage = tmp_path / "garbage.yaml"
    garbage.write_bytes(bytes(range(256)))
    for argv, needle in [
        (["validate", str(p)], "sweep['cables[*].inclination'].range"),
        (["run", str(p), "--out", str(tmp_path / "o"), "-q"], "sweep['cables[*].inclination']"),
        (["point", str(TABLE2), "--set", "payload.mass=.nan"], "payload.mass"),
        (["point", str(garbage)], "garbage.yaml: <file>: expected a UTF-8 text file"),
    ]:
        r = subprocess.run(
            [sys.executable, "-m", "vacts_design.cli", *argv],
            capture_output=True,
            text=True,
            timeout=60,
            env={**os.environ, "PYTHONWARNINGS": "default"},
        )
        assert r.returncode == 2 and r.stdout == "", (argv, r.returncode, r.stderr)
        lines = r.stderr.splitlines()
        assert len(lines) == 1 and needle in lines[0] and "expected" in lines[0], r.stderr
    assert not (tmp_path / "o").exists()


# --------------------------------------------------------------------------------------
# --set values at the CLI
# --------------------------------------------------------------------------------------
def _wild(path: str) -> str:
    return re.sub(r"\[\d\]", "[*]", path, count=1)


SET_PATHS = st.one_of(
    st.sampled_from(TABLE2_LEAVES),
    st.sampled_from(TABLE2_LEAVES).map(_wild),
    st.sampled_from(AXIS_KEYS),
    st.lists(
        st.sampled_from(
            [
                "quadrotors",
                "cables",
                "winches",
                "payload",
                ".",
                "[0]",
                "[*]",
                "[9]",
                "[-1]",
                "[",
                "]",
                "mass",
                "x",
                " ",
                "'",
                "=",
            ]
        ),
        min_size=1,
        max_size=5,
    ).map("".join),
    st.text(max_size=12),
)


def _yaml_scalar(x) -> str:
    return yaml.safe_dump(x, default_flow_style=True).removesuffix("\n...\n").strip()


SET_VALUES = st.one_of(
    st.sampled_from(
        [
            "1",
            "-1",
            "0",
            "-0.0",
            ".nan",
            ".inf",
            "-.inf",
            "nan",
            "1e400",
            "1e-320",
            "1e308",
            "-1e308",
            "99999999999999999999999",
            "[]",
            "{}",
            "null",
            "~",
            "true",
            "[0.01, 0, -0.02]",
            "[[1, 2]]",
            "[.nan, 0, 0]",
            "[1e308, 1e308, 1e308]",
            "custom",
            "rigid_body",
            "acts",
            "optimal",
            "guide",
            "x",
            "!!python/object/apply:os.system ['true']",
            "!!binary AAAA",
            "[1, 2",
            "{a: 1, a: 2}",
            "&a [*a]",
            "*a",
            "'quoted'",
            "- 1\n- 2",
            "a: b: c",
            "\x07",
            "",
            "=",
        ]
    ),
    st.floats().map(_yaml_scalar),
    st.integers(-(10**20), 10**20).map(str),
    st.lists(st.floats(-1e3, 1e3), min_size=1, max_size=4).map(_yaml_scalar),
    st.text(max_size=10),
)


@pytest.mark.timeout(120 * SCALE)
@fuzz(120)
@given(st.lists(st.tuples(SET_PATHS, SET_VALUES), min_size=1, max_size=3), st.booleans())
def test_fuzz_set_values_at_the_cli(pairs, as_json):
    argv = ["point", str(TABLE2)]
    for path, value in pairs:
        argv.append(f"--set={path}={value}")  # a VALUE or PATH may start with '-'
    if as_json:
        argv.append("--json")
    result = cli(*argv)
    _, out, err = result
    if check_outcome(result, (str(TABLE2), "--set"), key_path=False):
        if as_json:
            check_point_json(out)
        else:
            assert "capacity margin" in out
    else:
        assert "--set" in err or str(TABLE2) in err


def check_point_json(out: str) -> None:
    """`vacts point --json`: strict JSON; a missing margin comes with a status saying why."""
    doc = json.loads(out)
    assert doc["status"] in ("ok", "infeasible", "error")
    if doc["capacity_margin"] is None or doc["status"] != "ok":
        assert doc["status"] != "ok" and doc["reason"], doc
    assert doc["feasible"] == (doc["status"] == "ok")


# --------------------------------------------------------------------------------------
# system configs at the CLI
# --------------------------------------------------------------------------------------
CONFIG_KEYS = st.one_of(
    st.sampled_from(
        [
            "payload",
            "quadrotors",
            "cables",
            "mass",
            "thrust_max",
            "thrust_min",
            "quadrotor",
            "winch",
            "azimuth",
            "inclination",
            "winches",
            "drum_radius",
            "type",
            "task",
            "external_wrench",
            "layout",
            "propellers",
            "attachment",
            "colour",
        ]
    ),
    st.text(max_size=5),
)


@pytest.mark.timeout(60 * SCALE)
@fuzz(50)
@given(st.binary(max_size=300))
def test_fuzz_config_bytes_at_the_cli(blob):
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "config.yaml"
        p.write_bytes(blob)
        for cmd in ("point", "validate"):
            check_outcome(cli(cmd, str(p)), (str(p),), key_path=False)


@pytest.mark.timeout(120 * SCALE)
@fuzz(80)
@given(st.data())
def test_fuzz_mutated_configs_at_the_cli(data):
    draw = data.draw
    doc = copy.deepcopy(BASE_CONFIGS[draw(st.sampled_from(sorted(BASE_CONFIGS)))])
    for _ in range(draw(st.integers(1, 3))):
        mutate_tree(draw, doc, CONFIG_KEYS, REPLACEMENTS)
    raw = dump(doc)
    text_level = draw(st.integers(0, 4)) == 0
    if text_level:
        raw = mutate_text(draw, raw)
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "config.yaml"
        p.write_bytes(raw)
        result = cli("point", str(p), "--json")
        if check_outcome(result, (str(p),), key_path=not text_level):
            check_point_json(result[1])
        v = cli("validate", str(p))
        assert (v[0] == 0) == (result[0] == 0), (v, result)


# --------------------------------------------------------------------------------------
# YAML is loaded safely
# --------------------------------------------------------------------------------------
PYTHON_TAGS = [
    "!!python/object/apply:os.system [{cmd}]",
    "!!python/object/new:os.system [{cmd}]",
    "!<tag:yaml.org,2002:python/object/apply:os.system> [{cmd}]",
    "!!python/object/apply:subprocess.check_output [[sh, -c, {cmd}]]",
    "!!python/name:os.system",
]


@pytest.mark.timeout(60)
@pytest.mark.parametrize("tag", PYTHON_TAGS)
def test_python_tags_construct_nothing(tmp_path, tag):
    marker = tmp_path / "pwned"
    value = tag.format(cmd=json.dumps(f"touch {marker}"))
    base = yaml.safe_dump(BASE_STUDIES["table2_small.yaml"], sort_keys=False)
    studies = {
        "description": base.replace(
            "name: table2-small", f"name: table2-small\ndescription: {value}"
        ),
        "sweep-value": base.replace("- 0.01\n", f"- {value}\n", 1),
        "system": base.replace("system: ", f"system: {value} #"),
        "set": base.replace("set:\n", f"set:\n  'payload.mass': {value}\n"),
        "directive": f"%TAG !p! tag:yaml.org,2002:python/\n---\nname: x\nsystem: {TABLE2}\n"
        f"description: !p!object/apply:os.system [{json.dumps(f'touch {marker}')}]\n",
    }
    for label, text in studies.items():
        assert text != base or label == "directive", label
        p = tmp_path / f"{label}.yaml"
        p.write_text(text, encoding="utf-8")
        assert not validate_and_run(p, (str(p),), key_path=False), label
    config = TABLE2.read_text(encoding="utf-8").replace("mass: 1.0}", f"mass: {value}}}")
    c = tmp_path / "config.yaml"
    c.write_text(config, encoding="utf-8")
    for cmd in ("point", "validate"):
        check_error(*cli(cmd, str(c)), (str(c),), key_path=False)
    check_error(
        *cli("point", str(TABLE2), "--set", f"payload.mass={value}"),
        (str(TABLE2), "--set"),
        key_path=False,
    )
    assert not marker.exists()
    assert not np.any([p.name == "pwned" for p in tmp_path.rglob("*")])
