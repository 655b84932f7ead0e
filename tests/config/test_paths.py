"""Key paths, wildcards, copy-on-write set, overrides and --set parsing."""

from __future__ import annotations

import copy
import pickle

import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from tests.support import ROOT
from vacts_design.base.errors import ConfigError
from vacts_design.config.loading import load_system
from vacts_design.config.overrides import (
    apply_overrides,
    iter_overrides,
    override_system,
    parse_set_argument,
)
from vacts_design.config.paths import (
    WILDCARD,
    expand_path,
    format_path,
    get_path,
    parse_path,
    paths_overlap,
    set_path,
)
from vacts_design.config.schema import validate_system
from vacts_design.config.yamlio import load_yaml

VACTS = ROOT / "configs" / "vacts_table2.yaml"


def one_line(err: ConfigError, *parts: str) -> str:
    msg = str(err)
    assert "\n" not in msg and "\r" not in msg, msg
    for part in parts:
        assert part in msg, f"{part!r} not in {msg!r}"
    return msg


@pytest.fixture
def raw():
    """The shipped VACTS config as loaded from YAML: its quadrotors are ONE shared dict."""
    data = load_yaml(VACTS)
    q = data["quadrotors"]
    assert q[0] is q[1] is q[2]  # `- *quad`
    return data


# ----------------------------------------------------------------------------------------
# parsing
# ----------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("text", "tokens"),
    [
        ("quadrotors[1].winches[0].drum_radius", ("quadrotors", 1, "winches", 0, "drum_radius")),
        ("cables[*].inclination", ("cables", WILDCARD, "inclination")),
        ("payload.attachments[2]", ("payload", "attachments", 2)),
        ("quadrotors[0].com[2]", ("quadrotors", 0, "com", 2)),
        ("gravity", ("gravity",)),
        ("  cables[ -1 ].azimuth ", ("cables", -1, "azimuth")),
        ("a['b c']['d.e'][\"f]\"]", ("a", "b c", "d.e", "f]")),
        ("[0].x", (0, "x")),
        ("quadrotors[*].winches[*].rot_z", ("quadrotors", WILDCARD, "winches", WILDCARD, "rot_z")),
    ],
)
def test_parse_path(text, tokens):
    assert parse_path(text) == tokens
    assert parse_path(format_path(tokens)) == tokens


@pytest.mark.parametrize(
    ("text", "problem"),
    [
        ("", "a key path like"),
        ("   ", "a key path like"),
        ("cables[x]", "an index, * or a quoted key"),
        ("cables[0", "a closing ]"),
        ("cables[0]inclination", "'.' or '['"),
        (".gravity", "a key name before '.'"),
        ("gravity.", "a key name after '.'"),
        ("a..b", "a key name after '.'"),
        ("a.0", "a key name after '.'"),
        ("0abc", "a key name"),
        ("a['b]", "a closing quote"),
        ("a b", "'.' or '['"),
        ("a[1.5]", "a closing ]"),
        ("a['\\N{nope}']", "a valid quoted key"),
        ("quadrotors[0].mass\n= 1", "'.' or '['"),
    ],
)
def test_parse_path_errors(text, problem):
    with pytest.raises(ConfigError) as e:
        parse_path(text, source="--set")
    one_line(e.value, "--set: ", problem)


def test_parse_path_cache_keeps_each_callers_source_in_errors():
    # parsed paths are remembered; a bad path is never, and its error names its caller
    for source in ("a.yaml", "b.yaml", "a.yaml"):
        with pytest.raises(ConfigError) as e:
            parse_path("quadrotors[0", source=source)
        one_line(e.value, f"{source}: ", "a closing ]")
    good = parse_path("quadrotors[*].mass", source="a.yaml")
    assert parse_path(" quadrotors[*].mass", source="b.yaml") == good
    assert parse_path("quadrotors[*].mass") is good  # the remembered tuple


def test_format_path():
    assert format_path(("quadrotors", 1, "winches", WILDCARD, "x")) == "quadrotors[1].winches[*].x"
    assert format_path(()) == ""
    assert format_path(("a", "b\nc")) == "a['b\\nc']"  # one line, and parses back
    assert parse_path(format_path(("a", "b\nc"))) == ("a", "b\nc")
    assert pickle.loads(pickle.dumps(WILDCARD)) is WILDCARD


IDENT = st.from_regex(r"[A-Za-z_][A-Za-z0-9_]{0,6}", fullmatch=True)
TOKEN = st.one_of(IDENT, st.integers(-5, 50), st.just(WILDCARD), st.text(max_size=5))


@settings(max_examples=200, deadline=None)
@given(st.lists(TOKEN, min_size=1, max_size=6))
def test_format_parse_round_trip(tokens):
    tokens = tuple(tokens)
    if not isinstance(tokens[0], str) or not tokens[0]:
        tokens = ("root", *tokens)
    assert parse_path(format_path(tokens)) == tokens


def test_paths_overlap():
    assert paths_overlap("quadrotors[0].mass", "quadrotors[0]")
    assert paths_overlap("quadrotors[0]", "quadrotors[0].mass")
    assert paths_overlap("a", "a")
    assert paths_overlap("", "anything")
    assert not paths_overlap("quadrotors[1].mass", "quadrotors[10].mass")
    assert not paths_overlap("cables[1]", "cables[10]")
    assert not paths_overlap("mass", "masses")


# ----------------------------------------------------------------------------------------
# expand / get
# ----------------------------------------------------------------------------------------
def test_expand_path_in_order(raw):
    assert expand_path(raw, "cables[*].inclination") == [
        "cables[0].inclination",
        "cables[1].inclination",
        "cables[2].inclination",
    ]
    data = {"q": [{"w": [1, 2]}, {"w": [3]}, {"w": [4, 5, 6]}]}
    assert expand_path(data, "q[*].w[*]") == [
        "q[0].w[0]",
        "q[0].w[1]",
        "q[1].w[0]",
        "q[2].w[0]",
        "q[2].w[1]",
        "q[2].w[2]",
    ]
    assert get_path(data, "q[*].w[*]") == [1, 2, 3, 4, 5, 6]
    assert expand_path(raw, "cables[-1].azimuth") == ["cables[2].azimuth"]
    assert expand_path(raw, "quadrotors[1].winches[0].drum_radius") == [
        "quadrotors[1].winches[0].drum_radius"
    ]


def test_get_path(raw):
    assert get_path(raw, "quadrotors[1].winches[0].drum_radius") == 0.02
    assert get_path(raw, "quadrotors[0].com[2]") == -0.02
    assert get_path(raw, "cables[*].azimuth") == [0, 120, -120]
    assert get_path(raw, ("cables", 1, "azimuth")) == 120
    s = load_system(VACTS)
    assert get_path(s, "task.external_wrench") is None


_KEYS = ["quadrotors", "cables", "winches", "offset", "mass", "com", "azimuth", "payload",
         "type", "gravity", "task", "external_wrench", "drum_radius", "nope"]  # fmt: skip


@settings(max_examples=300, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.lists(st.sampled_from(_KEYS) | st.integers(-4, 4), min_size=1, max_size=5))
@example(["quadrotors", 1, "winches", 0, "offset"])
@example(["quadrotors", -1, "mass"])  # a negative index: resolved like the generic walk
@example(["quadrotors", 0, "offset"])  # a key missing from the mapping
@example(["gravity", 0])
@example(["cables", 2, "azimuth", "x"])
def test_get_path_fast_walk_equals_the_generic_walk(raw, tokens):
    """A concrete path is walked directly: the same value, or the same error, as _walk."""
    from vacts_design.config import paths

    def generic():
        return paths._walk(raw, tuple(tokens), "cfg.yaml", False)[0][1]

    try:
        want = generic()
    except ConfigError as err:
        with pytest.raises(ConfigError) as e:
            get_path(raw, tokens, source="cfg.yaml")
        assert str(e.value) == str(err)
    else:
        assert get_path(raw, tokens, source="cfg.yaml") is want


@pytest.mark.parametrize(
    ("path", "where", "expected"),
    [
        (
            "quadrotors[0].winchs[0]",
            "quadrotors[0]",
            "one of the keys mass, com, layout, arm_length",
        ),
        ("quadrotors[3].mass", "quadrotors", "an index from 0 to 2 (quadrotors has 3 entries)"),
        ("quadrotors[-4].mass", "quadrotors", "an index from 0 to 2"),
        ("cables.azimuth", "cables", "a mapping to look up key 'azimuth' in, got a list of 3"),
        ("gravity[0]", "gravity", "a list to take [0] from, got 9.81"),
        ("gravity.x", "gravity", "a mapping to look up key 'x' in, got 9.81"),
        ("payload[*]", "payload", "a list to expand [*] over, got a mapping with keys type"),
        ("task.external_wrench[0]", "task.external_wrench", "a list to take [0] from, got None"),
        ("nope", "<root>", "one of the keys architecture, gravity"),
        ("cables[*].foo", "cables[0]", "one of the keys quadrotor, winch"),
    ],
)
def test_expand_path_errors(raw, path, where, expected):
    with pytest.raises(ConfigError) as e:
        expand_path(raw, path, source="cfg.yaml")
    one_line(e.value, f"cfg.yaml: {where}: expected {expected}")


def test_expand_empty_list_is_an_error():
    with pytest.raises(ConfigError) as e:
        expand_path({"q": [{"w": []}]}, "q[*].w[*].x")
    one_line(e.value, "q[0].w: expected a non-empty list to expand [*] over, got []")
    with pytest.raises(ConfigError) as e:
        expand_path({"q": []}, "q[0]")
    one_line(e.value, "q: expected an index, but q is empty, got 0")


def test_missing_ok_only_for_the_last_key(raw):
    assert expand_path(raw, "quadrotors[*].new", missing_ok=True) == [
        "quadrotors[0].new",
        "quadrotors[1].new",
        "quadrotors[2].new",
    ]
    with pytest.raises(ConfigError):
        expand_path(raw, "quadrotors[0].new.deeper", missing_ok=True)


# ----------------------------------------------------------------------------------------
# set: copy-on-write, anchors
# ----------------------------------------------------------------------------------------
def test_set_path_does_not_leak_through_anchors(raw):
    before = copy.deepcopy(raw)
    new = set_path(raw, "quadrotors[0].mass", 2.0)
    assert [q["mass"] for q in new["quadrotors"]] == [2.0, 1.05, 1.05]
    assert raw == before  # the original is untouched
    assert raw["quadrotors"][0] is raw["quadrotors"][1]  # and still shares as it did
    # deeper: a winch of quadrotor 1 only
    new2 = set_path(new, "quadrotors[1].winches[0].drum_radius", 0.04)
    assert [q["winches"][0]["drum_radius"] for q in new2["quadrotors"]] == [0.02, 0.04, 0.02]
    assert [q["mass"] for q in new2["quadrotors"]] == [2.0, 1.05, 1.05]
    assert [q["winches"][0]["drum_radius"] for q in new["quadrotors"]] == [0.02] * 3
    # and the result validates into unshared quadrotors
    s = validate_system(new2)
    assert [q["mass"] for q in s["quadrotors"]] == [2.0, 1.05, 1.05]


def test_set_path_on_the_normalized_config():
    s = load_system(VACTS)
    new = set_path(s, "quadrotors[0].mass", 2.0)
    assert [q["mass"] for q in new["quadrotors"]] == [2.0, 1.05, 1.05]
    assert s["quadrotors"][0]["mass"] == 1.05


def test_set_path_wildcard_gives_independent_copies(raw):
    offset = [0.01, 0.0, -0.02]
    new = set_path(raw, "quadrotors[*].winches[0].offset", offset)
    offsets = [q["winches"][0]["offset"] for q in new["quadrotors"]]
    assert offsets == [offset] * 3
    assert len({id(o) for o in offsets}) == 3 and all(o is not offset for o in offsets)
    offset.append(99)  # the caller's list is not stored
    assert new["quadrotors"][0]["winches"][0]["offset"] == [0.01, 0.0, -0.02]
    new["quadrotors"][0]["winches"][0]["offset"][0] = 5.0  # nor shared between targets
    assert new["quadrotors"][1]["winches"][0]["offset"][0] == 0.01


def test_set_path_new_key_and_errors(raw):
    new = set_path(raw, "task.extra", 1)
    assert new["task"]["extra"] == 1 and "extra" not in raw["task"]
    with pytest.raises(ConfigError) as e:
        validate_system(new, "cfg.yaml")
    one_line(e.value, "cfg.yaml: task.extra: expected one of the keys external_wrench, got 'extra'")
    with pytest.raises(ConfigError) as e:
        set_path(raw, "cables[3].azimuth", 1, source="cfg.yaml")
    one_line(e.value, "cfg.yaml: cables: expected an index from 0 to 2")
    with pytest.raises(ConfigError):
        set_path(raw, "quadrotors[0].nothere.mass", 1)


def test_apply_overrides_forms(raw):
    by_map = apply_overrides(raw, {"cables[*].inclination": 40, "quadrotors[2].mass": 1.5})
    by_str = apply_overrides(raw, ["cables[*].inclination=40", "quadrotors[2].mass=1.5"])
    by_pairs = apply_overrides(raw, [("cables[*].inclination", 40), ("quadrotors[2].mass", 1.5)])
    assert by_map == by_str == by_pairs
    assert [c["inclination"] for c in by_map["cables"]] == [40, 40, 40]
    assert [q["mass"] for q in by_map["quadrotors"]] == [1.05, 1.05, 1.5]
    assert [c["inclination"] for c in raw["cables"]] == [50, 50, 50]
    # later overrides win
    assert apply_overrides(raw, ["gravity=1", "gravity=2"])["gravity"] == 2
    assert apply_overrides(raw, []) == raw
    assert apply_overrides(raw, []) is not raw
    with pytest.raises(ConfigError) as e:
        apply_overrides(raw, [42])
    one_line(e.value, "--set: ", "PATH=VALUE string or a (path, value) pair")


def test_iter_overrides_texts():
    items = list(iter_overrides(["a.b=1", ("c[0]", [1, 2])]))
    assert items == [("a.b", 1, "a.b=1"), ("c[0]", [1, 2], "c[0]=[1, 2]")]


# ----------------------------------------------------------------------------------------
# --set parsing
# ----------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("arg", "path", "value"),
    [
        (
            "quadrotors[0].winches[0].offset=[0.01, 0, -0.02]",
            "quadrotors[0].winches[0].offset",
            [0.01, 0, -0.02],
        ),
        ("cables[*].inclination=50", "cables[*].inclination", 50),
        ("quadrotors[*].winches[0].rot_z=90", "quadrotors[*].winches[0].rot_z", 90),
        ("quadrotors[0].yaw=optimal", "quadrotors[0].yaw", "optimal"),
        ("quadrotors[0].winches[0].torque_max=null", "quadrotors[0].winches[0].torque_max", None),
        (
            "task.external_wrench=[[-1, 1], [-1, 1], [0, 0]]",
            "task.external_wrench",
            [[-1, 1], [-1, 1], [0, 0]],
        ),
        ("gravity = 3.7", "gravity", 3.7),
        ("kf=4e-6", "kf", 4e-6),
        ("a['x=y']=1", "a['x=y']", 1),
        ("name=a=b", "name", "a=b"),
        ("payload={type: point_mass, mass: 2}", "payload", {"type": "point_mass", "mass": 2}),
    ],
)
def test_parse_set_argument(arg, path, value):
    assert parse_set_argument(arg) == (path, value)


@pytest.mark.parametrize(
    ("arg", "parts"),
    [
        ("quadrotors[0].mass", ("--set: quadrotors[0].mass: expected PATH=VALUE",)),
        ("", ("--set: <argument>: expected PATH=VALUE",)),
        ("=1", ("--set: <path>: expected a key path like",)),
        ("cables[x].inclination=5", ("--set: cables[x].inclination: expected a key path",)),
        ("gravity=", ("--set: gravity: expected a YAML value after '=' (write null for none)",)),
        ("gravity=[1, 2", ("--set: gravity: expected a valid YAML value (line 1, column",)),
        ("gravity=a: b: c", ("--set: gravity: expected a valid YAML value",)),
        (
            "gravity=!!python/object/apply:os.system ['echo x']",
            ("--set: gravity: expected plain YAML data", "'!!python/object/apply:os.system'"),
        ),
        ("gravity={a: 1, a: 2}", ("--set: gravity.a: expected each key once",)),
        ("gravity=1\n---\n2", ("--set: gravity: expected a valid YAML value",)),
        ("gravity=\x00", ("--set: gravity: expected a valid YAML value",)),
    ],
)
def test_parse_set_argument_errors(arg, parts):
    with pytest.raises(ConfigError) as e:
        parse_set_argument(arg)
    one_line(e.value, *parts)
    assert e.value.source == "--set"


def test_set_validation_errors_name_the_config_and_the_override():
    with pytest.raises(ConfigError) as e:
        load_system(VACTS, ["quadrotors[0].mass=-1"])
    one_line(
        e.value,
        f"{VACTS} (after --set quadrotors[0].mass=-1): quadrotors[0].mass: "
        "expected a number > 0, got -1",
    )
    with pytest.raises(ConfigError) as e:
        load_system(VACTS, ["quadrotors[0].winches[0].offset=[0.01, 0]"])
    one_line(e.value, "quadrotors[0].winches[0].offset: expected a list of 3 numbers")
    with pytest.raises(ConfigError) as e:
        load_system(VACTS, ["quadrotors[0].winchs=[]"])
    one_line(e.value, "quadrotors[0].winchs: expected one of the keys mass", "got 'winchs'")
    # a cross-field error caused by an override that touched another path lists the override
    with pytest.raises(ConfigError) as e:
        load_system(VACTS, ["cables[2].quadrotor=1"])
    one_line(e.value, "(after --set cables[2].quadrotor=1): cables[2].winch: expected a winch no")
    # setting one multirotor through --set never changes another (the YAML shares them)
    s = load_system(VACTS, ["quadrotors[1].winches[0].rot_z=90"])
    assert [q["winches"][0]["rot_z"] for q in s["quadrotors"]] == [0.0, 90.0, 0.0]


def test_override_system_with_study_label():
    s = load_system(VACTS)
    with pytest.raises(ConfigError) as e:
        override_system(s, {"cables[*].length": 0}, source="study.yaml", label="set")
    one_line(e.value, "study.yaml (after set cables[*].length=0): cables[0].length: expected")


# ----------------------------------------------------------------------------------------
# fuzz: random --set strings never give anything but a dict or a one-line ConfigError
# ----------------------------------------------------------------------------------------
BASE = load_system(VACTS)
PATH_PARTS = st.sampled_from(
    [
        "quadrotors",
        "cables",
        "winches",
        "mass",
        "drum_radius",
        "inclination",
        "azimuth",
        "[0]",
        "[1]",
        "[2]",
        "[3]",
        "[-1]",
        "[*]",
        "[x]",
        ".",
        "[",
        "]",
        "payload",
        "task",
        "external_wrench",
        "com",
        "[2]",
        "yaw",
        "quadrotor",
        "winch",
        "architecture",
        "'",
        "torque_max",
        "layout",
        " ",
        "type",
        "attachments",
        "[ * ]",
        "['a']",
    ]
)
VALUES = st.one_of(
    st.sampled_from(
        [
            "1",
            "-1",
            "0",
            ".nan",
            ".inf",
            "-.inf",
            "1e400",
            "[]",
            "{}",
            "null",
            "~",
            "true",
            "[0.01, 0, -0.02]",
            "[[1, 2]]",
            "custom",
            "rigid_body",
            "acts",
            "optimal",
            "x",
            "!!python/object/apply:os.system ['true']",
            "[1, 2",
            "{a: 1, a: 2}",
            "&a [*a]",
            "'quoted'",
            "99999999999999999999999",
            "1.0",
            "2",
            "- 1\n- 2",
            "\x07",
            "",
        ]
    ),
    st.text(max_size=10),
)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    st.lists(
        st.tuples(st.lists(PATH_PARTS, min_size=1, max_size=6).map("".join), VALUES),
        min_size=1,
        max_size=3,
    ),
    st.booleans(),
)
def test_fuzz_set_arguments(pairs, with_equals):
    args = [f"{p}={v}" if with_equals else f"{p}{v}" for p, v in pairs]
    try:
        result = override_system(BASE, args, source="cfg.yaml")
    except ConfigError as e:
        msg = str(e)
        assert msg and "\n" not in msg and "\r" not in msg, msg
        assert ": expected " in msg
        assert e.source.startswith(("--set", "cfg.yaml")), e.source
        return
    assert isinstance(result, dict)
    assert validate_system(result) == result
    assert BASE == load_system(VACTS)  # the base config was never modified


@settings(max_examples=200, deadline=None)
@given(st.text(max_size=30))
def test_fuzz_raw_set_strings(text):
    try:
        path, _ = parse_set_argument(text)
    except ConfigError as e:
        assert "\n" not in str(e) and str(e).startswith("--set: ")
        return
    assert parse_path(path)
