"""System config loading and validation: shipped configs, every kind of bad input, fuzzing."""

from __future__ import annotations

import copy
import math
import pathlib
import tempfile

import jsonschema
import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tests.support import ROOT
from vacts_design.base.errors import ConfigError
from vacts_design.config.loading import load_system
from vacts_design.config.overrides import override_system
from vacts_design.config.schema import SYSTEM_SCHEMA, leaf_paths, payload_dimension, validate_system
from vacts_design.config.yamlio import MAX_NODES, StrictSafeLoader, dump_yaml, load_yaml, loads_yaml

CONFIGS = sorted((ROOT / "configs").glob("*.yaml"))
VACTS = ROOT / "configs" / "vacts_table2.yaml"

MINIMAL = """\
payload: {mass: 1.0}
quadrotors:
  - {mass: 1.05, thrust_max: 4.5, winches: [{}]}
cables:
  - {quadrotor: 0, azimuth: 0, inclination: 50}
"""

RIGID = """\
architecture: vacts
payload:
  type: rigid_body
  mass: 2.0
  inertia: [[0.1, 0, 0], [0, 0.1, 0], [0, 0, 0.2]]
  orientation: [0, 0, 30]
  attachments: [[0.2, 0, 0], [-0.1, 0.17, 0], [-0.1, -0.17, 0]]
quadrotors:
  - &q {mass: 1.05, thrust_max: 4.5, winches: [{}]}
  - *q
  - *q
cables:
  - {quadrotor: 0, azimuth: 0, inclination: 50, attachment: 0}
  - {quadrotor: 1, azimuth: 120, inclination: 50, attachment: 1}
  - {quadrotor: 2, azimuth: -120, inclination: 50, attachment: 2}
task:
  external_wrench: [[-1, 1], [-1, 1], [-1, 1], [-0.1, 0.1], [-0.1, 0.1], [-0.1, 0.1]]
"""


def write(tmp_path: pathlib.Path, text: str | bytes, name: str = "bad.yaml") -> pathlib.Path:
    p = tmp_path / name
    if isinstance(text, bytes):
        p.write_bytes(text)
    else:
        p.write_text(text, encoding="utf-8")
    return p


def assert_one_line(err: ConfigError, *parts: str) -> str:
    msg = str(err)
    assert "\n" not in msg and "\r" not in msg, msg
    for part in parts:
        assert part in msg, f"{part!r} not in {msg!r}"
    return msg


def shipped_text() -> str:
    return VACTS.read_text(encoding="utf-8")


def all_containers(obj):
    """Every dict/list object reachable from obj (with repetitions)."""
    out = []
    stack = [obj]
    while stack:
        x = stack.pop()
        if isinstance(x, dict):
            out.append(x)
            stack.extend(x.values())
        elif isinstance(x, list):
            out.append(x)
            stack.extend(x)
    return out


# ----------------------------------------------------------------------------------------
# shipped configs and normalization
# ----------------------------------------------------------------------------------------
def test_schema_is_a_valid_json_schema():
    jsonschema.Draft202012Validator.check_schema(SYSTEM_SCHEMA)


@pytest.mark.parametrize("path", CONFIGS, ids=lambda p: p.name)
def test_shipped_configs_validate(path):
    system = load_system(path)
    assert system["quadrotors"] and system["cables"]
    # idempotent: the normalized dict is a valid config that normalizes to itself
    assert validate_system(system) == system
    # no shared sub-objects left from the YAML anchors
    containers = all_containers(system)
    assert len({id(c) for c in containers}) == len(containers)
    # and it round-trips through YAML
    assert validate_system(loads_yaml(dump_yaml(system))) == system


def test_shipped_configs_have_the_table2_values():
    s = load_system(VACTS)
    assert s["architecture"] == "vacts"
    assert [q["mass"] for q in s["quadrotors"]] == [1.05] * 3
    assert [c["azimuth"] for c in s["cables"]] == [0.0, 120.0, -120.0]
    w = s["quadrotors"][0]["winches"][0]
    assert w["torque_max"] == pytest.approx(0.5886)
    acts = load_system(ROOT / "configs" / "acts_table2.yaml")
    assert acts["architecture"] == "acts"
    proto = load_system(ROOT / "configs" / "prototype.yaml")
    assert proto["payload"]["mass"] == pytest.approx(0.67)
    assert {w["exit"] for q in proto["quadrotors"] for w in q["winches"]} == {"guide"}
    assert proto["quadrotors"][0]["winches"][0]["guide_point"] == [0.0, 0.0, -0.064]


def test_defaults_are_filled(tmp_path):
    s = load_system(write(tmp_path, MINIMAL, "min.yaml"))
    assert s == {
        "architecture": "vacts",
        "gravity": 9.81,
        "payload": {"type": "point_mass", "mass": 1.0},
        "tension_min": 0.0,
        "quadrotors": [
            {
                "mass": 1.05,
                "com": [0.0, 0.0, 0.0],
                "inertia": [0.01, 0.01, 0.018],
                "layout": "plus",
                "arm_length": 0.17,
                "kf": 3.55e-6,
                "km": 5.4e-8,
                "thrust_min": 0.0,
                "thrust_max": 4.5,
                "yaw": "radial",
                "winches": [
                    {
                        "mass": 0.15,
                        "drum_radius": 0.02,
                        "no_load_speed": 6.545,
                        "time_constant": 0.03,
                        "drum_inertia": 1e-4,
                        "offset": [0.0, 0.0, 0.0],
                        "rot_z": 0.0,
                        "exit": "drum",
                        "exit_offset": 0.02,
                        "guide_point": [0.0, 0.0, -0.064],
                        "wind": 1,
                        "torque_max": 0.5886,
                        "length_range": [0.3, 1.5],
                    }
                ],
                "radius": None,
                "propellers": None,
            }
        ],
        "cables": [
            {
                "quadrotor": 0,
                "winch": 0,
                "azimuth": 0.0,
                "inclination": 50.0,
                "length": 1.0,
                "attachment": 0,
            }
        ],
        "task": {"external_wrench": None},
        "moment_scale": 1.0,
        "environment": None,
    }
    # types: floats for quantities, ints for indices
    assert isinstance(s["cables"][0]["azimuth"], float)
    assert isinstance(s["cables"][0]["quadrotor"], int)
    assert isinstance(s["quadrotors"][0]["winches"][0]["wind"], int)


def test_defaults_are_not_shared_with_the_schema():
    a = validate_system(loads_yaml(MINIMAL))
    a["quadrotors"][0]["com"][0] = 99.0
    a["task"]["external_wrench"] = [[0, 0, 0]]
    b = validate_system(loads_yaml(MINIMAL))
    assert b["quadrotors"][0]["com"] == [0.0, 0.0, 0.0]
    assert b["task"] == {"external_wrench": None}


def test_validate_does_not_mutate_its_input():
    data = loads_yaml(shipped_text())
    before = copy.deepcopy(data)
    validate_system(data)
    assert data == before


def test_rigid_body_config():
    s = validate_system(loads_yaml(RIGID), "rigid.yaml")
    p = s["payload"]
    assert list(p) == ["type", "mass", "com", "inertia", "orientation", "attachments"]
    assert p["com"] == [0.0, 0.0, 0.0] and p["orientation"] == [0.0, 0.0, 30.0]
    assert payload_dimension(s) == 6
    assert validate_system(s) == s
    # a list of 6-D vertices is also a valid external wrench set
    data = loads_yaml(RIGID)
    data["task"]["external_wrench"] = [[0, 0, -1, 0, 0, 0], [1, 0, 0, 0, 0, 0.1]]
    validate_system(data)


def test_acts_without_winches():
    text = """\
architecture: acts
payload: {mass: 1.0}
quadrotors: [{mass: 1.05, thrust_max: 4.5}, {mass: 1.05, thrust_max: 4.5}]
cables:
  - {quadrotor: 0, azimuth: 0, inclination: 50}
  - {quadrotor: 1, azimuth: 180, inclination: 50}
"""
    s = validate_system(loads_yaml(text), "acts.yaml")
    assert [c["winch"] for c in s["cables"]] == [None, None]
    assert s["quadrotors"][0]["winches"] == []
    assert validate_system(s) == s
    # the same system as a VACTS is refused: a VACTS cable needs a winch
    s2 = dict(s, architecture="vacts")
    with pytest.raises(ConfigError) as e:
        validate_system(s2, "acts.yaml")
    assert_one_line(e.value, "acts.yaml: cables[0].winch: expected", "has no winches")


def test_two_cables_on_one_multirotor():
    text = """\
payload: {mass: 1.0}
quadrotors:
  - {mass: 1.05, thrust_max: 4.5, winches: [{offset: [0.05, 0, 0]}, {offset: [-0.05, 0, 0]}]}
  - {mass: 1.05, thrust_max: 4.5, winches: [{}]}
cables:
  - {quadrotor: 0, winch: 0, azimuth: 0, inclination: 50}
  - {quadrotor: 0, winch: 1, azimuth: 90, inclination: 50}
  - {quadrotor: 1, azimuth: 180, inclination: 50}
"""
    s = validate_system(loads_yaml(text))
    assert [c["winch"] for c in s["cables"]] == [0, 1, 0]


def test_custom_layout_and_yaw():
    data = loads_yaml(MINIMAL)
    data["quadrotors"][0]["layout"] = "custom"
    data["quadrotors"][0]["propellers"] = [
        {"position": [0.17, 0, 0], "spin": 1},
        {"position": [-0.085, 0.147, 0], "spin": -1},
        {"position": [-0.085, -0.147, 0], "spin": +1},
    ]
    for yaw in ("radial", "optimal", 30, -12.5):
        data["quadrotors"][0]["yaw"] = yaw
        s = validate_system(data)
        assert s["quadrotors"][0]["yaw"] == (yaw if isinstance(yaw, str) else float(yaw))
    assert s["quadrotors"][0]["propellers"][1] == {"position": [-0.085, 0.147, 0.0], "spin": -1}


def test_python_inputs_tuples_numpy_and_integral_floats():
    data = loads_yaml(MINIMAL)
    data["quadrotors"][0]["com"] = (0, 0, np.float64(-0.02))
    data["quadrotors"][0]["mass"] = np.float32(1.5)
    data["cables"][0]["quadrotor"] = 0.0  # an integer given as 0.0 is fine
    data["cables"][0]["length"] = np.int64(2)
    s = validate_system(data)
    assert s["quadrotors"][0]["com"] == [0.0, 0.0, -0.02]
    assert s["cables"][0]["quadrotor"] == 0 and isinstance(s["cables"][0]["quadrotor"], int)
    assert s["cables"][0]["length"] == 2.0


def test_yaml_12_floats_are_numbers(tmp_path):
    text = MINIMAL.replace("thrust_max: 4.5", "thrust_max: 45e-1, kf: 4e-6")
    s = load_system(write(tmp_path, text, "exp.yaml"))
    assert s["quadrotors"][0]["thrust_max"] == 4.5
    assert s["quadrotors"][0]["kf"] == 4e-6


def test_anchors_and_merge_keys(tmp_path):
    text = """\
defaults: &w {mass: 0.15, drum_radius: 0.02}
payload: {mass: 1.0}
quadrotors:
  - &q
    mass: 1.05
    thrust_max: 4.5
    winches: [{<<: *w, drum_radius: 0.03}]
  - <<: *q
    mass: 1.2
cables:
  - {quadrotor: 0, azimuth: 0, inclination: 50}
  - {quadrotor: 1, azimuth: 180, inclination: 50}
"""
    data = load_yaml(write(tmp_path, text, "anchors.yaml"))
    assert data["quadrotors"][1]["mass"] == 1.2
    assert data["quadrotors"][1]["winches"][0]["drum_radius"] == 0.03
    # `defaults` is not a system key: refused, naming it
    with pytest.raises(ConfigError) as e:
        validate_system(data, "anchors.yaml")
    assert_one_line(e.value, "anchors.yaml: defaults: expected one of the keys architecture")
    del data["defaults"]
    s = validate_system(data)
    assert [q["mass"] for q in s["quadrotors"]] == [1.05, 1.2]


def test_nested_merge_keys_follow_the_yaml_spec():
    # PyYAML 6.0's own flatten_mapping gets c.x wrong (1 instead of 2)
    text = "a: &a {x: 1, y: 1}\nb: &b {<<: *a, x: 2}\nc: {<<: *b, y: 3}\nd: {<<: [*a, *b]}\n"
    assert loads_yaml(text) == {
        "a": {"x": 1, "y": 1},
        "b": {"x": 2, "y": 1},
        "c": {"x": 2, "y": 3},
        "d": {"x": 1, "y": 1},
    }


def test_leaf_paths():
    s = load_system(VACTS)
    paths = leaf_paths(s)
    assert paths[:3] == ["gravity", "payload.mass", "tension_min"]
    assert "quadrotors[0].com[2]" in paths
    assert "quadrotors[2].winches[0].drum_radius" in paths
    assert "cables[1].inclination" in paths
    assert "quadrotors[0].layout" not in paths  # a string
    assert len(paths) == len(set(paths))
    from vacts_design.config.paths import get_path

    assert all(isinstance(get_path(s, p), (int, float)) for p in paths)


# ----------------------------------------------------------------------------------------
# bad input: every kind raises a one-line ConfigError naming file, key path and expectation
# ----------------------------------------------------------------------------------------
def edit(old: str, new: str) -> str:
    text = shipped_text()
    assert old in text, old
    return text.replace(old, new, 1)


BAD = [
    # (id, yaml text, path, expected text)
    ("wrong type", edit("mass: 1.05 ", "mass: heavy "), "quadrotors[0].mass", "a number > 0"),
    ("bool is not a number", edit("mass: 1.05 ", "mass: true "), "quadrotors[0].mass", "number"),
    (
        "unknown key (top)",
        edit("moment_scale: 1.0", "moment_scale: 1.0\nmoment_scal: 1"),
        "moment_scal",
        "expected one of the keys architecture, gravity, payload",
    ),
    (
        "unknown key (quadrotor)",
        edit("yaw: radial", "yaw: radial\n    winchs: []"),
        "quadrotors[0].winchs",
        "expected one of the keys mass, com, layout",
    ),
    (
        "unknown key (winch)",
        edit("wind: 1,", "wnd: 1,"),
        "quadrotors[0].winches[0].wnd",
        "expected one of the keys mass, drum_radius",
    ),
    (
        "unknown key (cable)",
        edit("length: 1.0, attachment: 0}", "lenght: 1.0, attachment: 0}"),
        "cables[0].lenght",
        "expected one of the keys quadrotor, winch, azimuth",
    ),
    (
        "unknown key (payload)",
        edit("{type: point_mass, mass: 1.0}", "{type: point_mass, mass: 1.0, com: [0, 0, 0]}"),
        "payload.com",
        "point_mass payload has only type and mass",
    ),
    ("missing key", edit("mass: 1.05 ", ""), "quadrotors[0]", "expected key 'mass'"),
    (
        "misspelt required key",  # the typo is named, not only the key it replaces
        edit("mass: 1.05 ", "mas: 1.05 "),
        "quadrotors[0].mas",
        "expected key 'mass', which this section requires (a misspelling of it?), got 'mas'",
    ),
    (
        "missing key beside an unrelated unknown one",
        edit("mass: 1.05 ", "colour: 1.05 "),
        "quadrotors[0]",
        "expected key 'mass'",
    ),
    (
        "missing cable key",
        edit("azimuth: 120, ", ""),
        "cables[1]",
        "expected key 'azimuth'",
    ),
    ("NaN", edit("mass: 1.05 ", "mass: .nan "), "quadrotors[0].mass", "a finite number"),
    ("inf", edit("drum_radius: 0.02", "drum_radius: .inf"), "drum_radius", "a finite number"),
    (
        "-inf",
        edit("azimuth: 120", "azimuth: -.inf"),
        "cables[1].azimuth",
        "expected a finite number, got -inf",
    ),
    (
        "huge",
        edit("thrust_max: 4.5 ", "thrust_max: 1e300 "),
        "quadrotors[0].thrust_max",
        "magnitude at most",
    ),
    (
        "huge int",
        edit("thrust_max: 4.5 ", "thrust_max: " + "9" * 400 + " "),
        "quadrotors[0].thrust_max",
        "a finite number",
    ),
    ("negative mass", edit("mass: 1.05 ", "mass: -1.05 "), "quadrotors[0].mass", "> 0"),
    (
        "negative payload mass",
        edit("mass: 1.0}", "mass: -0.5}"),
        "payload.mass",
        "expected a number >= 0, got -0.5",
    ),
    (
        "negative radius",
        edit("drum_radius: 0.02", "drum_radius: -0.02"),
        "quadrotors[0].winches[0].drum_radius",
        "expected a number >= 0, got -0.02",
    ),
    (
        "negative winch mass",
        edit("{mass: 0.15", "{mass: -0.15"),
        "quadrotors[0].winches[0].mass",
        ">= 0",
    ),
    (
        "zero torque",
        edit("torque_max: 0.5886", "torque_max: 0"),
        "quadrotors[0].winches[0].torque_max",
        "a number > 0 (N m), or null for no limit",
    ),
    ("zero gravity", edit("gravity: 9.81", "gravity: 0"), "gravity", "a number > 0"),
    ("zero length", edit("length: 1.0, attachment: 0}", "length: 0}"), "length", "> 0"),
    ("moment scale", edit("moment_scale: 1.0", "moment_scale: -1"), "moment_scale", "> 0"),
    (
        "inclination range",
        edit("inclination: 50", "inclination: 200"),
        "cables[0].inclination",
        "a number from 0 to 180",
    ),
    ("enum", edit("architecture: vacts", "architecture: vact"), "architecture", "vacts, acts"),
    ("layout", edit("layout: plus", "layout: hex"), "quadrotors[0].layout", "plus, x, custom"),
    ("exit", edit("exit: drum", "exit: hole"), "exit", "one of drum, guide"),
    ("wind", edit("wind: 1", "wind: 2"), "quadrotors[0].winches[0].wind", "one of 1, -1"),
    ("yaw", edit("yaw: radial", "yaw: north"), "quadrotors[0].yaw", "radial, optimal or"),
    (
        "vector length",
        edit("com: [0, 0, -0.02]", "com: [0, -0.02]"),
        "quadrotors[0].com",
        "a list of 3 numbers",
    ),
    (
        "vector entry",
        edit("offset: [0, 0, 0]", "offset: [0, zero, 0]"),
        "quadrotors[0].winches[0].offset[1]",
        "expected a number, got 'zero'",
    ),
    (
        "quadrotor index",
        edit("{quadrotor: 2,", "{quadrotor: 3,"),
        "cables[2].quadrotor",
        "an index of quadrotors, 0 to 2, got 3",
    ),
    (
        "negative index",
        edit("{quadrotor: 2,", "{quadrotor: -1,"),
        "cables[2].quadrotor",
        "an integer >= 0",
    ),
    (
        "fractional index",
        edit("{quadrotor: 2,", "{quadrotor: 1.5,"),
        "cables[2].quadrotor",
        "an integer",
    ),
    (
        "winch index",
        edit("{quadrotor: 1, winch: 0", "{quadrotor: 1, winch: 1"),
        "cables[1].winch",
        "an index of quadrotors[1].winches, 0 to 0, got 1",
    ),
    (
        "attachment index",
        edit(
            "{quadrotor: 1, winch: 0, azimuth: 120, inclination: 50, length: 1.0, attachment: 0",
            "{quadrotor: 1, winch: 0, azimuth: 120, inclination: 50, length: 1.0, attachment: 1",
        ),
        "cables[1].attachment",
        "0 (a point-mass payload has one attachment point)",
    ),
    (
        "cable count: a multirotor without cable",
        edit(
            "  - {quadrotor: 2, winch: 0, azimuth: -120, inclination: 50, length: 1.0, "
            "attachment: 0}\n",
            "",
        ),
        "quadrotors[2]",
        "at least one cable",
    ),
    (
        "cable count: two cables on one winch",
        edit("{quadrotor: 2,", "{quadrotor: 1,"),
        "cables[2].winch",
        "a winch no other cable uses (cables[1] already uses quadrotors[1].winches[0])",
    ),
    (
        "cable count: winch without cable",
        edit("torque_max: 0.5886}", "torque_max: 0.5886}\n      - {}"),
        "quadrotors[0].winches[1]",
        "a cable using this winch",
    ),
    (
        "three cables on one multirotor",
        edit(
            "cables:\n",
            "cables:\n  - {quadrotor: 0, azimuth: 5, inclination: 5}\n"
            "  - {quadrotor: 0, azimuth: 9, inclination: 5}\n",
        ),
        "cables[2].quadrotor",
        "a multirotor with at most 2 cables",
    ),
    (
        "thrust_min above thrust_max",
        edit("thrust_min: 0.0 ", "thrust_min: 5.0 "),
        "quadrotors[0].thrust_min",
        "a number <= thrust_max (4.5), got 5.0",
    ),
    (
        "custom layout without propellers",
        edit("layout: plus", "layout: custom"),
        "quadrotors[0]",
        "key 'propellers' (layout custom needs >= 3 propellers)",
    ),
    (
        "too few propellers",
        edit("layout: plus", "layout: custom\n    propellers: [{position: [0.1, 0, 0], spin: 1}]"),
        "quadrotors[0].propellers",
        "at least 3 propellers",
    ),
    (
        "propeller spin",
        edit(
            "layout: plus",
            "layout: custom\n    propellers: [{position: [0.1, 0, 0], spin: 2},"
            " {position: [0, 0.1, 0], spin: -1}, {position: [0, -0.1, 0], spin: 1}]",
        ),
        "quadrotors[0].propellers[0].spin",
        "one of 1, -1",
    ),
    (
        "propellers without custom layout",
        edit("layout: plus", "layout: plus\n    propellers: []"),
        "quadrotors[0].propellers",
        "unless layout is custom",
    ),
    (
        "external wrench box rows",
        edit("external_wrench: null", "external_wrench: [[-1, 1], [-1, 1]]"),
        "task.external_wrench",
        "a box of 3 rows [lo, hi]",
    ),
    (
        "external wrench lo > hi",
        edit("external_wrench: null", "external_wrench: [[-1, 1], [1, -1], [0, 0]]"),
        "task.external_wrench[1]",
        "lo <= hi",
    ),
    (
        "external wrench vertex size",
        edit("external_wrench: null", "external_wrench: [[0, 0, 1], [0, 1]]"),
        "task.external_wrench[1]",
        "3-vector",
    ),
    (
        "external wrench empty",
        edit("external_wrench: null", "external_wrench: []"),
        "task.external_wrench",
        "null, a box",
    ),
    ("empty list", edit("cables:\n", "cables: []\nxcables:\n"), "cables", "a non-empty list"),
    ("root not a mapping", "- 1\n- 2\n", "<root>", "expected a mapping"),
    ("string keys", edit("gravity: 9.81", "1: 9.81"), "<root>", "expected string keys, got 1"),
    ("date", edit("gravity: 9.81", "gravity: 2020-01-01"), "gravity", "plain data"),
    ("set", edit("gravity: 9.81", "gravity: !!set {a}"), "gravity", "plain data"),
    # YAML-level problems
    ("syntax", edit("yaw: radial", "yaw: radial: x"), "line 17, column 16", "valid YAML syntax"),
    ("unclosed", edit("com: [0, 0, -0.02]", "com: [0, 0, -0.02"), "line ", "valid YAML syntax"),
    ("tab", edit("    yaw: radial", "\tyaw: radial"), "line 17, column 1", "valid YAML syntax"),
    (
        "python object",
        edit("gravity: 9.81", "gravity: !!python/object/apply:os.system ['echo pwned']"),
        "gravity",
        "plain YAML data (no object or custom tags) (line 4, column 10), "
        "got tag '!!python/object/apply:os.system'",
    ),
    ("custom tag", edit("gravity: 9.81", "gravity: !g 9.81"), "gravity", "no object or custom tag"),
    (
        "duplicate key",
        edit("    thrust_max: 4.5 ", "    thrust_max: 4.5\n    thrust_max: 5.0\n   "),
        "quadrotors[0].thrust_max",
        "each key once per mapping (line 17, column 5 repeats the key of line 16, column 5)",
    ),
    (
        "duplicate top key",
        shipped_text() + "gravity: 3.7\n",
        "gravity",
        "each key once per mapping",
    ),
    ("undefined alias", edit("  - *quad\n", "  - *quadd\n"), "line 21", "undefined alias"),
    ("bad int tag", edit("gravity: 9.81", "gravity: !!int nine"), "gravity", "a valid !!int value"),
    ("recursive alias", edit("cables:\n", "x: &r [*r]\ncables:\n"), "x[0]", "recursive alias"),
    ("two documents", shipped_text() + "---\na: 1\n", "line 29", "got a second document"),
    ("empty file", "", "<root>", "expected a YAML document, got an empty file"),
    ("only comments", "# nothing\n\n", "<root>", "empty"),
    ("null document", "~\n", "<root>", "expected a YAML document, got an empty document"),
    ("control character", "a: \x07\n", "line 1, column 4", "unacceptable character"),
]


@pytest.mark.parametrize(
    ("text", "path", "expected"), [b[1:] for b in BAD], ids=[b[0] for b in BAD]
)
def test_bad_input_gives_one_line_error(tmp_path, text, path, expected):
    p = write(tmp_path, text)
    with pytest.raises(ConfigError) as e:
        load_system(p)
    msg = assert_one_line(e.value, str(p), path, expected)
    assert msg.startswith(f"{p}: ")
    assert e.value.source == str(p)


def test_python_object_tag_is_never_executed(tmp_path):
    marker = tmp_path / "pwned"
    text = f"payload: !!python/object/apply:os.system ['touch {marker}']\n"
    for loader in (load_yaml, load_system):
        with pytest.raises(ConfigError):
            loader(write(tmp_path, text))
    assert not marker.exists()
    # the loader class is safe when used directly, too
    with pytest.raises(yaml.YAMLError):
        yaml.load(text, Loader=StrictSafeLoader)
    assert not marker.exists()


def test_duplicate_keys_rejected_by_the_loader_class():
    with pytest.raises(yaml.YAMLError, match="each key once"):
        yaml.load("a: 1\nb: 2\na: 3\n", Loader=StrictSafeLoader)
    # merged keys may be overridden: that is not a duplicate
    assert yaml.load("x: &x {a: 1}\ny: {<<: *x, a: 2}\n", Loader=StrictSafeLoader) == {
        "x": {"a": 1},
        "y": {"a": 2},
    }


@pytest.mark.parametrize(
    ("content", "expected"),
    [
        (b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR\xff\xfe\xfd", "expected a UTF-8 text file"),
        (bytes(range(256)), "expected a UTF-8 text file"),
        (b"payload: {mass: 1}\x00\x00\x01", "NUL byte"),
        ("gravity: 9.81\n".encode("utf-16"), "expected a UTF-8 text file"),
    ],
    ids=["png", "all-bytes", "nul", "utf16"],
)
def test_binary_garbage(tmp_path, content, expected):
    p = write(tmp_path, content, "garbage.yaml")
    with pytest.raises(ConfigError) as e:
        load_system(p)
    assert_one_line(e.value, "garbage.yaml: <file>: ", expected)


def test_missing_file_and_directory(tmp_path):
    with pytest.raises(ConfigError) as e:
        load_system(tmp_path / "nope.yaml")
    assert_one_line(e.value, "nope.yaml: <file>: expected an existing YAML file", "no such file")
    with pytest.raises(ConfigError) as e:
        load_system(tmp_path)
    assert_one_line(e.value, f"{tmp_path}: <file>: expected a YAML file, got a directory")


def test_unreadable_file(tmp_path, monkeypatch):
    p = write(tmp_path, MINIMAL, "secret.yaml")
    real_open = open

    def deny(file, *args, **kwargs):
        if str(file) == str(p):
            raise PermissionError(13, "Permission denied")
        return real_open(file, *args, **kwargs)

    monkeypatch.setattr("builtins.open", deny)
    with pytest.raises(ConfigError) as e:
        load_system(p)
    assert_one_line(e.value, "secret.yaml: <file>: expected a readable YAML file", "denied")


def test_special_file_is_not_read():
    with pytest.raises(ConfigError) as e:
        load_yaml("/dev/zero")
    assert_one_line(e.value, "/dev/zero: <file>: expected a regular YAML file")


def test_alias_bomb_is_refused_quickly():
    lines = ["a0: &a0 [1, 1, 1, 1, 1, 1, 1, 1, 1, 1]"]
    for i in range(1, 9):
        refs = ", ".join([f"*a{i - 1}"] * 10)
        lines.append(f"a{i}: &a{i} [{refs}]")
    with pytest.raises(ConfigError) as e:
        loads_yaml("\n".join(lines), "bomb.yaml")
    assert_one_line(e.value, "bomb.yaml: ", f"at most {MAX_NODES} nodes")


def test_deep_nesting_is_refused():
    for text in ("[" * 10000 + "]" * 10000, "a: " + "{a: " * 100 + "1" + "}" * 100):
        with pytest.raises(ConfigError) as e:
            loads_yaml(text, "deep.yaml")
        assert_one_line(e.value, "deep.yaml: ", "levels of nesting")
    data: dict = {}
    data["self"] = data  # a recursive Python structure
    with pytest.raises(ConfigError) as e:
        validate_system(data, "<dict>")
    assert_one_line(e.value, "<dict>: ", "levels of nesting")


def test_rigid_body_errors():
    def bad(mutate, path, expected):
        data = loads_yaml(RIGID)
        mutate(data)
        with pytest.raises(ConfigError) as e:
            validate_system(data, "rigid.yaml")
        assert_one_line(e.value, f"rigid.yaml: {path}: expected {expected}")

    def asym(d):
        d["payload"]["inertia"][0][1] = 0.05

    def not_psd(d):
        d["payload"]["inertia"] = [[0.1, 0, 0], [0, -0.1, 0], [0, 0, 0.2]]

    def not_3x3(d):
        d["payload"]["inertia"] = [[0.1, 0], [0, 0.1]]

    def missing(d):
        del d["payload"]["inertia"]

    def attach(d):
        d["cables"][2]["attachment"] = 3

    def wrench3(d):
        d["task"]["external_wrench"] = [[-1, 1]] * 3

    def no_attachments(d):
        d["payload"]["attachments"] = []

    bad(asym, "payload.inertia", "a symmetric 3x3 matrix")
    bad(not_psd, "payload.inertia", "a positive semi-definite matrix")
    bad(not_3x3, "payload.inertia", "a 3x3 inertia matrix")
    bad(missing, "payload", "key 'inertia'")
    bad(attach, "cables[2].attachment", "an index of payload.attachments, 0 to 2, got 3")
    bad(wrench3, "task.external_wrench", "a box of 6 rows [lo, hi]")
    bad(no_attachments, "payload.attachments", "a non-empty list of attachment points")


def test_overrides_error_convention():
    with pytest.raises(ConfigError) as e:
        load_system(VACTS, ["quadrotors[0].mass=-1"])
    assert str(e.value) == (
        f"{VACTS} (after --set quadrotors[0].mass=-1): quadrotors[0].mass: "
        "expected a number > 0, got -1"
    )
    # malformed argument: source --set
    with pytest.raises(ConfigError) as e:
        load_system(VACTS, ["quadrotors[0].mass"])
    assert e.value.source == "--set"
    assert_one_line(e.value, "--set: ", "expected PATH=VALUE")
    # unknown new key: refused by validation, naming it
    with pytest.raises(ConfigError) as e:
        load_system(VACTS, {"quadrotors[1].masss": 2.0})
    assert_one_line(e.value, "quadrotors[1].masss: expected one of the keys mass", "'masss'")
    # path that does not exist: names the config, the override and the valid prefix
    with pytest.raises(ConfigError) as e:
        load_system(VACTS, ["quadrotors[7].mass=1"])
    assert_one_line(
        e.value,
        f"{VACTS} (after --set quadrotors[7].mass=1): quadrotors: expected an index from 0 to 2",
    )
    # the culprit among several overrides is named
    with pytest.raises(ConfigError) as e:
        load_system(VACTS, ["cables[*].inclination=40", "quadrotors[1].winches[0].rot_z=x"])
    assert_one_line(e.value, "(after --set quadrotors[1].winches[0].rot_z=x): ")
    assert "inclination" not in e.value.source


def test_overrides_apply_and_keep_siblings():
    s = load_system(VACTS, ["quadrotors[0].mass=2.0", "cables[*].inclination=40"])
    assert [q["mass"] for q in s["quadrotors"]] == [2.0, 1.05, 1.05]
    assert [c["inclination"] for c in s["cables"]] == [40.0] * 3
    base = load_system(VACTS)
    s2 = override_system(base, {"quadrotors[*].winches[0].rot_z": 90}, source="x.yaml")
    assert [q["winches"][0]["rot_z"] for q in s2["quadrotors"]] == [90.0] * 3
    assert [q["winches"][0]["rot_z"] for q in base["quadrotors"]] == [0.0] * 3
    # an unbounded winch torque and switching an ACTS twin to VACTS
    s3 = override_system(base, ["quadrotors[0].winches[0].torque_max=null"])
    assert s3["quadrotors"][0]["winches"][0]["torque_max"] is None
    acts = load_system(ROOT / "configs" / "acts_table2.yaml", ["architecture=vacts"])
    assert acts["architecture"] == "vacts"


# ----------------------------------------------------------------------------------------
# fuzzing
# ----------------------------------------------------------------------------------------
SCALARS = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(min_value=-(10**30), max_value=10**30),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=12),
    st.sampled_from(["vacts", "acts", "plus", "custom", "drum", "guide", "radial", "rigid_body"]),
)
KEYS = st.one_of(
    st.text(max_size=8),
    st.sampled_from(
        [
            "payload",
            "quadrotors",
            "cables",
            "mass",
            "thrust_max",
            "quadrotor",
            "azimuth",
            "inclination",
            "winches",
            "type",
            "task",
            "external_wrench",
            "layout",
            "propellers",
        ]
    ),
)
STRUCTURES = st.recursive(
    SCALARS,
    lambda children: st.one_of(
        st.lists(children, max_size=4), st.dictionaries(KEYS, children, max_size=5)
    ),
    max_leaves=25,
)


def check_outcome(fn, *args):
    try:
        result = fn(*args)
    except ConfigError as e:
        msg = str(e)
        assert msg and "\n" not in msg and "\r" not in msg, msg
        assert ": expected " in msg, msg
        return None
    assert isinstance(result, dict)
    return result


FUZZ = settings(max_examples=250, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@FUZZ
@given(STRUCTURES)
def test_fuzz_random_structures(data):
    check_outcome(validate_system, data, "fuzz.yaml")
    check_outcome(validate_system, {"payload": data, "quadrotors": data, "cables": data})


def _container_paths(obj, prefix=()):
    out = [prefix]
    if isinstance(obj, dict):
        for k, v in obj.items():
            out.extend(_container_paths(v, (*prefix, k)))
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            out.extend(_container_paths(v, (*prefix, i)))
    return out


BASE = validate_system(loads_yaml(shipped_text()))
BASE_RIGID = validate_system(loads_yaml(RIGID))
REPLACEMENTS = st.one_of(
    st.sampled_from(
        [
            "x",
            "",
            math.nan,
            math.inf,
            -math.inf,
            1e308,
            -1e308,
            10**400,
            -1,
            -1e-9,
            0,
            0.0,
            [],
            {},
            None,
            True,
            False,
            [1, 2],
            [[1, 2]],
            [math.nan] * 3,
            2**63,
            3,
            1.5,
        ]
    ),
    SCALARS,
    STRUCTURES,
)


def _fresh(data):
    # a copy: sampled_from hands out the same [] / {} objects, and a second mutation could
    # insert such a list into itself (a recursive config, not an input YAML can produce)
    return copy.deepcopy(data.draw(REPLACEMENTS))


@FUZZ
@given(st.data())
def test_fuzz_mutations_of_valid_configs(data):
    cfg = copy.deepcopy(data.draw(st.sampled_from([BASE, BASE_RIGID])))
    for _ in range(data.draw(st.integers(1, 3))):
        paths = _container_paths(cfg)
        path = data.draw(st.sampled_from(paths))
        kind = data.draw(st.sampled_from(["delete", "insert", "replace"]))
        if not path:
            continue
        parent = cfg
        for tok in path[:-1]:
            parent = parent[tok]
        last = path[-1]
        if kind == "delete":
            del parent[last]
        elif kind == "insert":
            target = parent[last]
            if isinstance(target, dict):
                target[data.draw(KEYS)] = _fresh(data)
            elif isinstance(target, list):
                target.insert(data.draw(st.integers(0, len(target))), _fresh(data))
            else:
                parent[last] = _fresh(data)
        else:
            parent[last] = _fresh(data)
    result = check_outcome(validate_system, cfg, "mutated.yaml")
    if result is not None:
        assert validate_system(result) == result


YAML_ALPHABET = st.sampled_from(
    list("abc:-[]{},&*!<>|#'\"\n\t ?%@`.019eE+~=")
    + ["payload", "mass: ", "!!python/object:os.system", "<<: *a", "&a ", "\x00", "\x07", "é"]
)


@FUZZ
@given(st.lists(YAML_ALPHABET, max_size=40).map("".join))
def test_fuzz_yaml_text(text):
    try:
        data = loads_yaml(text, "fuzz.yaml")
    except ConfigError as e:
        assert "\n" not in str(e) and str(e).startswith("fuzz.yaml: ")
        return
    check_outcome(validate_system, data, "fuzz.yaml")


@settings(max_examples=60, deadline=None)
@given(st.binary(max_size=200))
def test_fuzz_binary_files(blob):
    with tempfile.TemporaryDirectory() as d:
        p = pathlib.Path(d) / "blob.yaml"
        p.write_bytes(blob)
        check_outcome(load_system, p)


def test_validated_configs_are_remembered_as_independent_copies():
    """validate_system remembers valid configs (a sweep validates the same one per chunk):
    the same result, a fresh copy every time, and invalid input is still rejected."""
    from vacts_design.config.schema import validate_system

    raw = yaml.safe_load((ROOT / "configs" / "vacts_table2.yaml").read_text())
    a = validate_system(raw)
    a["quadrotors"][0]["mass"] = -1.0  # the caller's copy: never the remembered one
    b = validate_system(raw)
    assert b["quadrotors"][0]["mass"] == raw["quadrotors"][0]["mass"] and b is not a
    bad = copy.deepcopy(raw)
    bad["quadrotors"][0]["mass"] = -1.0
    with pytest.raises(ConfigError, match=r"quadrotors\[0\]\.mass"):
        validate_system(bad, source="bad.yaml")
    as_int = copy.deepcopy(raw)
    as_int["gravity"] = 10  # another type: another entry, normalized to a float
    assert isinstance(validate_system(as_int)["gravity"], float)


#: Printable text of the Basic Multilingual Plane (names, descriptions, labels): libyaml
#: escapes characters beyond it ("\U00010000") and quotes some control characters otherwise
#: than PyYAML's emitter (both load back the same: the round trip of any text is checked
#: below).
_BMP = st.characters(min_codepoint=0x20, max_codepoint=0xFFFF, exclude_categories=("Cs", "Cc"))
_PLAIN = st.recursive(
    st.none()
    | st.booleans()
    | st.integers(-(2**40), 2**40)
    | st.floats(allow_nan=False, allow_infinity=False)
    | st.text(_BMP, max_size=12),
    lambda inner: (
        st.lists(inner, max_size=4)
        | st.dictionaries(st.text(_BMP, min_size=1, max_size=8), inner, max_size=4)
    ),
    max_leaves=20,
)


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.dictionaries(st.text(_BMP, min_size=1, max_size=8), _PLAIN, max_size=5))
def test_dump_yaml_writes_what_the_pure_python_emitter_writes(data):
    """dump_yaml uses libyaml's emitter where PyYAML has it: the same text as PyYAML's own
    (any mapping of plain data: what it writes are configs and studies), and it loads back
    to the same data."""
    import yaml

    ref = yaml.safe_dump(data, sort_keys=False, default_flow_style=None, allow_unicode=True)
    got = dump_yaml(data)
    assert yaml.safe_load(got) == data
    assert got == ref


@settings(max_examples=200, deadline=None)
@given(st.dictionaries(st.text(min_size=1, max_size=8), st.text(max_size=12), max_size=4))
def test_dump_yaml_round_trips_any_text(data):
    """Any text, control characters, astral characters and lone surrogates included (the
    C emitter refuses those; the pure-Python one writes them)."""
    import yaml

    assert yaml.safe_load(dump_yaml(data)) == data
    assert yaml.safe_load(dump_yaml({"a": "\ud800"})) == {"a": "\ud800"}


@pytest.mark.parametrize("path", CONFIGS, ids=lambda p: p.name)
def test_dump_yaml_of_the_shipped_configs_is_the_pure_python_text(path):
    import yaml

    system = load_system(path)
    ref = yaml.safe_dump(system, sort_keys=False, default_flow_style=None, allow_unicode=True)
    assert dump_yaml(system) == ref
