"""Maneuver study files: what validates, and the one-line error (file, key path, exit 2) of
each kind of bad input, before anything is simulated."""

from __future__ import annotations

import math

import pytest
import yaml

from tests.support import CONFIGS, STUDIES
from vacts_design.base.errors import StudyError
from vacts_design.cli import main
from vacts_design.maneuver.spec import length_range, load_maneuver, task_names

BASE = {
    "name": "m",
    "system": str(CONFIGS / "prototype.yaml"),
    "maneuver": {
        "duration": 4.0,
        "segments": [
            {"at": 0, "hold": 1},
            {"at": 1, "to": {"cables[*].length": 1.2}, "duration": 2},
        ],
    },
}


def write(tmp_path, doc, name="m.yaml"):
    p = tmp_path / name
    p.write_text(yaml.safe_dump(doc, sort_keys=False))
    return p


def edit(**changes):
    doc = yaml.safe_load(yaml.safe_dump(BASE))
    for key, value in changes.items():
        node = doc
        *parents, last = key.split("__")
        for k in parents:
            node = node.setdefault(k, {}) if not k.isdigit() else node[int(k)]
        if value is ...:
            del node[last]
        else:
            node[int(last) if last.isdigit() else last] = value
    return doc


def test_the_shipped_resize_study_validates():
    s = load_maneuver(STUDIES / "resize.yaml")
    assert s.ticks == 2000 and s.duration == 40.0
    assert [(g.start, g.duration) for g in s.segments] == [(0, 5), (5, 10), (20, 5), (25, 10)]
    lengths = [i for i, n in enumerate(task_names(3)) if n.endswith(".length")]
    assert s.segments[1].targets == tuple((i, 1.4) for i in lengths)
    assert s.controller["rate"] == 50 and s.controller["attitude_rate"] == 200
    assert s.controller["moment_feedforward"] is False  # the default: as the paper's hardware
    assert s.reference["payload_error_mean_cm"] == [1.90, 9.41, 10.67]


def test_targets_are_converted_to_si_in_spec_order(tmp_path):
    doc = edit(
        maneuver__segments__1__to={
            "payload.position": [0.1, 0, 0.2],
            "cables[1].azimuth": 90,
            "cables[0].inclination": 30,
        }
    )
    s = load_maneuver(write(tmp_path, doc))
    names = task_names(3)
    got = {names[i]: v for i, v in s.segments[1].targets}
    assert got["payload.position[0]"] == 0.1 and got["payload.position[2]"] == 0.2
    assert got["cables[1].azimuth"] == pytest.approx(math.pi / 2)
    assert got["cables[0].inclination"] == pytest.approx(math.radians(30))


BAD = [
    (
        "overlapping segments",
        edit(maneuver__segments__1__at=0.5),
        "maneuver.segments[1].at",
        "expected a start at or after 1 s (the end of segments[0]: segments may not overlap)",
    ),
    (
        "rate not dividing the attitude rate",
        edit(controller={"rate": 60}),
        "controller.rate",
        "expected a rate that divides controller.attitude_rate (200 Hz)",
    ),
    (
        "segment beyond the duration",
        edit(maneuver__segments__1__duration=5),
        "maneuver.segments[1].duration",
        "expected a segment that ends by maneuver.duration (4 s)",
    ),
    (
        "both hold and to",
        edit(maneuver__segments__0__to={"cables[*].length": 1.1}),
        "maneuver.segments[0]",
        "expected exactly one of hold: SECONDS or to: {TARGETS}",
    ),
    (
        "unknown target",
        edit(maneuver__segments__1__to={"quadrotors[0].mass": 2}),
        "maneuver.segments[1].to['quadrotors[0].mass']",
        "expected a task key path",
    ),
    (
        "cable index out of range",
        edit(maneuver__segments__1__to={"cables[5].length": 1.1}),
        "maneuver.segments[1].to['cables[5].length']",
        "expected",
    ),
    (
        "negative length",
        edit(maneuver__segments__1__to={"cables[*].length": -1}),
        "maneuver.segments[1].to['cables[*].length']",
        "expected a cable length > 0 (m), got -1",
    ),
    (
        "inclination out of (0, 90)",
        edit(maneuver__segments__1__to={"cables[0].inclination": 95}),
        "maneuver.segments[1].to['cables[0].inclination']",
        "expected an inclination in (0, 90) degrees",
    ),
    (
        "duration not a whole number of ticks",
        edit(maneuver__duration=4.01),
        "maneuver.duration",
        "expected a whole number of controller ticks (a multiple of 1/50 s), got 4.01",
    ),
    (
        "cables that cannot hold the payload",
        edit(
            maneuver__segments__1__to={
                "cables[0].azimuth": 0,
                "cables[1].azimuth": 10,
                "cables[2].azimuth": 20,
            }
        ),
        "maneuver.segments[1].to",
        "expected cable directions where every cable pulls at 3 s (eq. 14), got cable",
    ),
    (
        "targets reached through cables that cannot hold the payload",
        # cables 1 and 2 swing from ±120° to ∓100°: on the way all three point one side
        edit(maneuver__segments__1__to={"cables[1].azimuth": -100, "cables[2].azimuth": 100}),
        "maneuver.segments[1].to",
        "expected cable directions where every cable pulls at 1.5625 s, on the way to its "
        "targets (eq. 14), got cable 1 would push with",
    ),
    (
        "a quintic shorter than a controller tick",
        edit(maneuver__segments__1__duration=0.005),
        "maneuver.segments[1].duration",
        "expected at least one controller tick (0.02 s at controller.rate 50 Hz: a shorter "
        "quintic is a step the controller never samples), got 0.005",
    ),
    (
        "a sweep in a maneuver study",
        edit(sweep={"cables[*].inclination": [40, 50]}),
        "sweep",
        "(a maneuver study has no design sweep)",
    ),
    (
        "an unstable attitude gain",
        edit(controller={"attitude_frequency": 150}),
        "controller.attitude_frequency",
        "expected at most 100 rad/s (0.5 × controller.attitude_rate",
    ),
    (
        "a box row with lo > hi",
        edit(disturbances={"external_force": [[1, 0], [0, 0], [0, 0]]}),
        "disturbances.external_force[0]",
        "expected a row [lo, hi] with lo <= hi",
    ),
    (
        "a target outside the winch's length_range",
        edit(maneuver__segments__1__to={"cables[*].length": 1.6}),
        "maneuver.segments[1].to['cables[*].length']",
        "expected a length in the winch's length_range [0.3, 1.5] m "
        "(quadrotors[0].winches[0].length_range), got 1.6",
    ),
    (
        "a start length outside the winch's length_range",
        edit(set={"cables[*].length": 0.1}),
        "system",
        "expected cables[0].length at t = 0 (",
    ),
    (
        "a NaN",
        edit(maneuver__duration=float("nan")),
        "maneuver.duration",
        "expected a finite number of magnitude at most 1e+09, got nan",
    ),
    (
        "a bad winch limit",
        edit(controller={"winch_limit": 1.5}),
        "controller.winch_limit",
        "expected a fraction in (0, 1]",
    ),
]


@pytest.mark.parametrize(("what", "doc", "path", "expected"), BAD, ids=[b[0] for b in BAD])
def test_bad_input_is_one_line_with_file_and_key_path(tmp_path, capsys, what, doc, path, expected):
    p = write(tmp_path, doc)
    with pytest.raises(StudyError) as e:
        load_maneuver(p)
    msg = str(e.value)
    assert "\n" not in msg
    assert msg.startswith(f"{p}: {path}: "), msg
    assert expected in msg, msg
    # the command line: the same line, exit 2, nothing on stdout, no run directory
    for argv in (["validate", str(p)], ["simulate", str(p), "--out", str(tmp_path / "o")]):
        code = main(argv)
        out = capsys.readouterr()
        assert code == 2 and out.out == "", out
        assert out.err.strip() == f"vacts: error: {msg}"
    assert not (tmp_path / "o").exists()


def test_a_message_naming_the_system_file_keeps_its_whole_path(tmp_path):
    """The file a 'got' sentence names is not cut to 60 characters ('configs/proto...')."""
    deep = tmp_path / ("a-folder-with-a-rather-long-name-" * 2) / "prototype.yaml"
    deep.parent.mkdir()
    deep.write_text((CONFIGS / "prototype.yaml").read_text())
    doc = edit(system=str(deep), set={"cables[*].inclination": 90})
    with pytest.raises(StudyError) as e:
        load_maneuver(write(tmp_path, doc))
    assert str(e.value).endswith(f"got cables[0].inclination = 90 in {deep}"), str(e.value)


def test_a_start_length_outside_the_length_range_is_refused(tmp_path):
    """The config's cable lengths are the configuration at t = 0: inside the winch's
    length_range (SPEC §5), like every length target; maneuver.start may replace them."""
    doc = edit(set={"cables[*].length": 0.1})
    with pytest.raises(StudyError) as e:
        load_maneuver(write(tmp_path, doc))
    assert str(e.value).endswith(
        "after set; maneuver.start may set it) in its winch's length_range [0.3, 1.5] m "
        "(quadrotors[0].winches[0].length_range), got 0.1"
    ), str(e.value)
    doc["maneuver"]["start"] = {"cables[*].length": 1.0}
    s = load_maneuver(write(tmp_path, doc))
    assert s.start[-1][1] == 1.0


def test_acts_lengths_are_refused(tmp_path):
    acts = yaml.safe_load((CONFIGS / "prototype.yaml").read_text())
    acts["architecture"] = "acts"
    (tmp_path / "acts.yaml").write_text(yaml.safe_dump(acts))
    doc = edit(system=str(tmp_path / "acts.yaml"))
    with pytest.raises(StudyError, match=r"no cable-length target \(architecture acts"):
        load_maneuver(write(tmp_path, doc))


RIGID = str(CONFIGS / "rigid_body_6.yaml")


def test_rigid_body_orientation_targets_in_spec_order(tmp_path):
    doc = edit(system=RIGID)
    doc["maneuver"]["segments"][1]["to"] = {
        "payload.orientation": [5.0, -2.0, 10.0],
        "payload.orientation[2]": 12.0,
        "cables[0].azimuth": 45.0,
        "cables[*].length": 1.1,
    }
    s = load_maneuver(write(tmp_path, doc))
    names = task_names(6, 6)
    assert names[3:6] == [f"payload.orientation[{k}]" for k in range(3)]
    got = dict(s.segments[1].targets)
    assert got[3] == pytest.approx(math.radians(5.0)) and got[4] == pytest.approx(-math.radians(2))
    assert got[5] == pytest.approx(math.radians(12.0))  # the later key wins
    assert got[names.index("cables[0].azimuth")] == pytest.approx(math.radians(45.0))
    assert got[names.index("cables[5].length")] == 1.1


RIGID_BAD = [
    ("orientation on a point mass", {"payload.orientation": [0, 0, 5]}, BASE["system"],
     "no payload.orientation target (the payload is a point mass"),
    ("orientation not a triple", {"payload.orientation": [0, 5]}, RIGID,
     "an orientation [roll, pitch, yaw] (degrees)"),
    ("orientation index", {"payload.orientation[3]": 1.0}, RIGID,
     "payload.orientation or payload.orientation[0..2]"),
    ("pitch singular", {"payload.orientation[1]": 90.0}, RIGID, "a pitch in (-90, 90) degrees"),
    ("roll not a number", {"payload.orientation[0]": "x"}, RIGID, "a roll angle (degrees)"),
]  # fmt: skip


@pytest.mark.parametrize(
    ("what", "to", "system", "expected"), RIGID_BAD, ids=[b[0] for b in RIGID_BAD]
)
def test_bad_orientation_targets_are_one_line(tmp_path, capsys, what, to, system, expected):
    doc = edit(system=system)
    doc["maneuver"]["segments"][1]["to"] = to
    p = write(tmp_path, doc)
    with pytest.raises(StudyError) as e:
        load_maneuver(p)
    msg = str(e.value)
    assert msg.startswith(f"{p}: maneuver.segments[1].to"), msg
    assert expected in msg and "\n" not in msg, msg
    assert main(["validate", str(p)]) == 2
    assert capsys.readouterr().out == ""


def test_pairs_need_a_rigid_body_and_their_cables_are_no_targets(tmp_path):
    doc = edit(system=str(CONFIGS / "pairs_rigid_body.yaml"))
    doc["maneuver"]["segments"][1]["to"] = {"cables[2].length": 1.1}
    with pytest.raises(StudyError) as e:
        load_maneuver(write(tmp_path, doc))
    assert "no target on cables[2].length: quadrotors[1] carries two cables" in str(e.value)
    doc["maneuver"]["segments"][1]["to"] = {"payload.position[2]": 0.1}
    s = load_maneuver(write(tmp_path, doc))  # the start: the pairs' consistent geometry
    assert s.segments[1].targets == ((2, 0.1),)
    cfg = yaml.safe_load((CONFIGS / "pairs_rigid_body.yaml").read_text())
    cfg["quadrotors"][0] = {**cfg["quadrotors"][0], "yaw": "optimal"}
    (tmp_path / "opt.yaml").write_text(yaml.safe_dump(cfg))
    with pytest.raises(StudyError, match=r"quadrotors\[0\]\.yaw optimal"):
        load_maneuver(write(tmp_path, edit(system=str(tmp_path / "opt.yaml"))))


def test_length_range_is_the_winch_key():
    from tests.support import shipped_config

    system = shipped_config("prototype.yaml")
    assert length_range(system, 0) == (0.3, 1.5)  # the schema's default (SPEC §5)
    del system["quadrotors"][0]["winches"][0]["length_range"]
    assert length_range(system, 0) is None  # a config without the key: nothing to check
    system["quadrotors"][1]["winches"][0]["length_range"] = [0.5, 1.3]
    assert length_range(system, 1) == (0.5, 1.3)
    from vacts_design.maneuver.spec import _check_length

    with pytest.raises(StudyError) as e:
        _check_length(system, 1, 1.4, "s.yaml", "maneuver.segments[1].to")
    assert str(e.value) == (
        "s.yaml: maneuver.segments[1].to: expected a length in the winch's length_range "
        "[0.5, 1.3] m (quadrotors[1].winches[0].length_range), got 1.4"
    )


def test_vacts_run_on_a_maneuver_study_points_to_simulate(capsys):
    code = main(["run", str(STUDIES / "resize.yaml"), "--out", "/nonexistent/never"])
    out = capsys.readouterr()
    assert code == 2
    assert out.err.strip() == (
        f"vacts: error: {STUDIES / 'resize.yaml'}: maneuver: expected a design study (sweep); "
        "this is a maneuver study: run it with vacts simulate"
    )


@pytest.mark.parametrize(
    ("study", "key", "says"),
    [
        ("constrained_width.yaml", "optimize", "an optimisation study: run it with vacts optimize"),
        ("inclination.yaml", "sweep", "a grid study: run it with vacts run"),
    ],
)
def test_vacts_simulate_on_another_study_points_to_its_command(tmp_path, capsys, study, key, says):
    out = tmp_path / "o"
    code = main(["simulate", str(STUDIES / study), "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2 and not out.exists()
    assert err.strip() == (
        f"vacts: error: {STUDIES / study}: {key}: expected a maneuver study (maneuver section); "
        f"this is {says}"
    )


def test_validate_prints_what_it_validated(capsys):
    assert main(["validate", str(STUDIES / "resize.yaml")]) == 0
    assert capsys.readouterr().out.strip() == (
        f"{STUDIES / 'resize.yaml'}: valid maneuver study 'resize' (40 s, 4 segments, "
        "2000 controller ticks)"
    )


# --------------------------------------------------------------------------------------
# fuzzing: any value anywhere in a maneuver study gives exit 0 or one well-formed line
# --------------------------------------------------------------------------------------
_VALUES = [
    None, True, 0, -1, 0.5, 1e-300, 1e300, 10**400, float("nan"), float("inf"), "", "x",
    "cables[*].length", [], [1, 2], [[0, 1]] * 3, {}, {"a": 1}, {"cables[*].length": "x"},
    {"payload.position": [0, 0]}, {"payload.position[3]": 1}, [{"at": 0}], 60, 200, 2**63,
]  # fmt: skip
_PATHS = [
    ("maneuver",), ("maneuver", "duration"), ("maneuver", "segments"), ("maneuver", "start"),
    ("maneuver", "segments", 0), ("maneuver", "segments", 0, "at"),
    ("maneuver", "segments", 0, "hold"), ("maneuver", "segments", 1, "to"),
    ("maneuver", "segments", 1, "duration"), ("maneuver", "segments", 1, "to", "cables[*].length"),
    ("controller",), ("controller", "rate"), ("controller", "attitude_rate"),
    ("controller", "winch_limit"), ("controller", "moment_feedforward"), ("disturbances",),
    ("disturbances", "external_force"), ("disturbances", "mass_error"),
    ("disturbances", "measurement_noise"), ("disturbances", "seed"), ("integrator",),
    ("integrator", "method"), ("integrator", "rtol"), ("integrator", "batch"), ("reference",),
    ("reference", "cable_error_mean_cm"), ("name",), ("system",), ("set",),
]  # fmt: skip


def _put(doc, path, value):
    node = doc
    for k in path[:-1]:
        if isinstance(node, dict):
            node = node.setdefault(k, {})
        elif isinstance(node, list) and isinstance(k, int) and k < len(node):
            node = node[k]
        else:
            return
    if isinstance(node, dict):
        node[path[-1]] = value
    elif isinstance(node, list) and isinstance(path[-1], int) and path[-1] < len(node):
        node[path[-1]] = value


from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402


@settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    st.lists(
        st.tuples(st.sampled_from(_PATHS), st.sampled_from(range(len(_VALUES)))),
        min_size=1,
        max_size=3,
    )
)
def test_fuzzed_maneuver_studies_validate_or_fail_in_one_line(tmp_path_factory, edits):
    import copy

    doc = copy.deepcopy(BASE)
    for path, k in edits:
        _put(doc, path, copy.deepcopy(_VALUES[k]))
    p = tmp_path_factory.mktemp("fz") / "m.yaml"
    p.write_text(yaml.safe_dump(doc, sort_keys=False))
    import contextlib
    import io

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(["validate", str(p)])
    e = err.getvalue()
    assert "Traceback" not in e and "internal error" not in e, e
    if code == 0:
        assert "valid maneuver study" in out.getvalue()
    else:
        assert code == 2 and out.getvalue() == "", (code, e)
        lines = e.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("vacts: error: ") and "expected" in e, e


def test_two_cables_on_one_multirotor_are_refused(tmp_path):
    cfg = yaml.safe_load((CONFIGS / "prototype.yaml").read_text())
    cfg["cables"][2]["quadrotor"] = 1
    cfg["cables"][2]["winch"] = 1
    cfg["quadrotors"][1] = dict(cfg["quadrotors"][1])
    cfg["quadrotors"][1]["winches"] = cfg["quadrotors"][1]["winches"] * 2
    cfg["quadrotors"] = cfg["quadrotors"][:2]
    (tmp_path / "pair.yaml").write_text(yaml.safe_dump(cfg))
    with pytest.raises(StudyError) as e:
        load_maneuver(write(tmp_path, edit(system=str(tmp_path / "pair.yaml"))))
    assert "system: expected one cable per multirotor" in str(e.value)
    assert "cables[1] and cables[2] on quadrotors[1]" in str(e.value)


def test_the_start_is_the_configs_environment_payload_position():
    from tests.support import shipped_config
    from vacts_design.maneuver.spec import initial_task

    system = shipped_config("prototype.yaml")
    np_x = initial_task(system)
    assert list(np_x[:3]) == [0.0, 0.0, 0.0] and np_x[-1] == 1.0
    system["environment"] = {"payload_position": [0.5, -1.0, 2.0]}
    assert list(initial_task(system)[:3]) == [0.5, -1.0, 2.0]
