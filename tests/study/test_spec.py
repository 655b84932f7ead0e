"""Study files: grid expansion against hand-written expectations, validation messages."""

import subprocess
import sys

import numpy as np
import pytest
import yaml

from tests.support import ROOT
from vacts_design.base.errors import ConfigError, StudyError
from vacts_design.study.spec import load_study

DATA = ROOT / "tests" / "data" / "studies"
TABLE2 = ROOT / "configs" / "vacts_table2.yaml"


def write_study(tmp_path, doc, name="study.yaml"):
    doc = {"name": "t", "system": str(TABLE2), **doc}
    p = tmp_path / name
    p.write_text(yaml.safe_dump(doc, sort_keys=False))
    return p


# --------------------------------------------------------------------------------------
# grid expansion
# --------------------------------------------------------------------------------------
def test_product_order_first_axis_slowest(tmp_path):
    s = load_study(
        write_study(
            tmp_path,
            {
                "sweep": {
                    "cables[*].inclination": [40, 50],
                    "quadrotors[0].winches[0].drum_radius": [0.01, 0.02, 0.03],
                }
            },
        )
    )
    assert s.size == 6 and s.shape == (2, 3)
    ov = s.overrides(0, 6)
    assert ov["cables[*].inclination"].tolist() == [40, 40, 40, 50, 50, 50]
    assert ov["quadrotors[0].winches[0].drum_radius"].tolist() == [0.01, 0.02, 0.03] * 2
    idx = s.grid_indices(2, 5)
    assert idx["cables[*].inclination"].tolist() == [0, 1, 1]
    assert idx["quadrotors[0].winches[0].drum_radius"].tolist() == [2, 0, 1]
    assert s.axis("cables[*].inclination").targets == tuple(
        f"cables[{i}].inclination" for i in range(3)
    )
    assert s.compare == ("vacts",)  # default: the system's own architecture


def test_zip_wildcard_range_vector_fixture():
    s = load_study(DATA / "grid.yaml")
    # dims: (inclination zip azimuth: 3) x (radius: 3) x (offset: 2)
    assert s.shape == (3, 3, 2) and s.size == 18
    assert s.system["quadrotors"][2]["thrust_max"] == 5.0  # `set` applied
    ov = s.overrides(0, 18)
    inc = [40.0] * 6 + [50.0] * 6 + [60.0] * 6
    assert ov["cables[*].inclination"].tolist() == inc
    assert ov["cables[0].azimuth"].tolist() == [(v - 40.0) for v in inc]  # moves with it
    assert (
        ov["quadrotors[1].winches[0].drum_radius"].tolist()
        == [0.01, 0.01, 0.02, 0.02, 0.03, 0.03] * 3
    )
    off = ov["quadrotors[*].winches[0].offset"]
    assert off.shape == (18, 3)
    assert off[:2].tolist() == [[0, 0, 0], [0.02, 0, -0.01]]
    assert s.columns == (
        "cables[*].inclination",
        "quadrotors[1].winches[0].drum_radius",
        "cables[0].azimuth",
        "quadrotors[*].winches[0].offset[0]",
        "quadrotors[*].winches[0].offset[1]",
        "quadrotors[*].winches[0].offset[2]",
    )
    cols = s.sweep_columns(5, 8)
    assert cols["quadrotors[*].winches[0].offset[2]"].tolist() == [-0.01, 0.0, -0.01]
    assert cols["cables[0].azimuth"].tolist() == [0.0, 10.0, 10.0]
    assert s.axis("quadrotors[1].winches[0].drum_radius").targets == (
        "quadrotors[1].winches[0].drum_radius",
    )
    assert s.point_values(17) == {
        "cables[*].inclination": 60.0,
        "quadrotors[1].winches[0].drum_radius": 0.03,
        "cables[0].azimuth": 20.0,
        "quadrotors[*].winches[0].offset": [0.02, 0.0, -0.01],
    }


@pytest.mark.parametrize(
    "spec, expected",
    [
        ({"linspace": [0.005, 0.05, 4]}, [0.005, 0.02, 0.035, 0.05]),
        ({"logspace": [-2, 0, 3]}, [0.01, 0.1, 1.0]),
        ({"range": [1, 1.3, 0.1]}, [1.0, 1.1, 1.2]),  # numpy.arange gives 4 values
        ({"range": [0, 0.35, 0.1]}, [0.0, 0.1, 0.2, 0.3]),  # 0.3, not 0.30000000000000004
        ({"range": [0, 1, 0.25]}, [0.0, 0.25, 0.5, 0.75]),  # b excluded
        ({"range": [90, 0, -30]}, [90.0, 60.0, 30.0]),
        ([0.02], [0.02]),
    ],
)
def test_generated_values(tmp_path, spec, expected):
    s = load_study(write_study(tmp_path, {"sweep": {"quadrotors[*].winches[0].rot_z": spec}}))
    v = s.axis("quadrotors[*].winches[0].rot_z").values
    assert v.dtype == np.float64
    assert v.tolist() == pytest.approx(expected, rel=1e-15, abs=0)
    if "range" in spec:
        assert v.tolist() == expected  # exactly, after rounding


def test_text_axis_is_grouped(tmp_path):
    s = load_study(DATA / "text_axes.yaml")
    a = s.axis("quadrotors[*].winches[0].exit")
    assert a.kind == "text" and a.grouped and s.grouped_axes == (a,)
    assert s.sweep_columns(0, 6)["quadrotors[*].winches[0].exit"].tolist() == ["drum", "guide"] * 3
    # numbers for a leaf that is text in the config (yaw: radial) are grouped too
    s2 = load_study(write_study(tmp_path, {"sweep": {"quadrotors[*].yaw": ["optimal", 0, 30]}}))
    assert s2.axis("quadrotors[*].yaw").grouped
    assert s2.sweep_columns(0, 3)["quadrotors[*].yaw"].tolist() == ["optimal", "0.0", "30.0"]


def test_large_grid_is_never_materialised(tmp_path):
    s = load_study(
        write_study(
            tmp_path,
            {
                "sweep": {
                    "cables[*].inclination": {"linspace": [30, 70, 1000]},
                    "quadrotors[*].winches[0].drum_radius": {"linspace": [0.005, 0.05, 100]},
                    "quadrotors[*].winches[0].rot_z": {"linspace": [0, 90, 100]},
                }
            },
        )
    )
    assert s.size == 10_000_000
    ov = s.overrides(s.size - 3, s.size)
    assert ov["cables[*].inclination"].tolist() == [70.0] * 3
    assert ov["quadrotors[*].winches[0].rot_z"][-3:].tolist() == pytest.approx(
        [90 - 2 * 90 / 99, 90 - 90 / 99, 90.0]
    )
    # any slice equals the same rows of a direct expansion
    lo, hi = 1_234_567, 1_234_567 + 250
    flat = np.arange(lo, hi)
    i, j, k = np.unravel_index(flat, (1000, 100, 100))
    ov = s.overrides(lo, hi)
    assert np.array_equal(ov["cables[*].inclination"], np.linspace(30, 70, 1000)[i])
    assert np.array_equal(
        ov["quadrotors[*].winches[0].drum_radius"], np.linspace(0.005, 0.05, 100)[j]
    )
    assert np.array_equal(ov["quadrotors[*].winches[0].rot_z"], np.linspace(0, 90, 100)[k])


def test_nearest_point_and_resolved(tmp_path):
    s = load_study(DATA / "table2_small.yaml")
    # inclination 51 -> 50 (index 1), drum radius at its first value
    assert s.nearest_point({"cables[*].inclination": 51}) == 1
    assert (
        s.nearest_point({"cables[*].inclination": 59, "quadrotors[*].winches[0].drum_radius": 0.04})
        == 5
    )
    doc = s.resolved()
    assert doc["system"] == str(TABLE2) and doc["compare"] == ["acts", "vacts"]
    p = tmp_path / "resolved.yaml"
    p.write_text(yaml.safe_dump(doc, sort_keys=False))
    again = load_study(p)
    assert again.size == s.size and again.system == s.system


# --------------------------------------------------------------------------------------
# validation: one line naming the study file and the key path
# --------------------------------------------------------------------------------------
R = "quadrotors[*].winches[0].drum_radius"


@pytest.mark.parametrize(
    "doc, where, expected",
    [
        ({"colour": "red"}, "colour", "expected one of the keys name, description"),
        ({"name": "../../etc"}, "name", "expected a slug"),
        (
            {"sweep": {R: {"linspace": [0, 1]}}},
            f"sweep['{R}'].linspace",
            "expected a list [a, b, n]",
        ),
        ({"sweep": {R: {"linspace": [0, 1, 2.5]}}}, f"sweep['{R}'].linspace[2]", "integer"),
        ({"sweep": {R: {"range": [1, 0, 0.1]}}}, f"sweep['{R}'].range", "non-empty range"),
        ({"sweep": {R: {"arange": [0, 1, 0.1]}}}, f"sweep['{R}']", "linspace"),
        ({"sweep": {R: []}}, f"sweep['{R}']", "a non-empty list"),
        ({"sweep": {R: [0.01, float("nan")]}}, f"sweep['{R}'][1]", "a finite number"),
        ({"sweep": {R: [0.01, "big"]}}, f"sweep['{R}']", "values the system accepts"),
        ({"sweep": {R: [[0.01, 0.02]]}}, f"sweep['{R}']", "single values"),
        (
            {"sweep": {"quadrotors[*].winches[0].offset": [0.01]}},
            "sweep['quadrotors[*].winches[0].offset']",
            "vectors of 3 numbers",
        ),
        (
            {"sweep": {"quadrotors[*].winches[0].drum_radiu": [1]}},
            "sweep[",
            "a key path of the system",
        ),
        (
            {"sweep": {"cables[*].inclination": [40], "cables[0].inclination": [45]}},
            "sweep['cables[0].inclination']",
            "both set cables[0].inclination",
        ),
        ({"sweep": {"architecture": ["acts"]}}, "sweep.architecture", "use compare"),
        (
            {"sweep": {R: {"linspace": [-0.01, 0.05, 5]}}},
            f"sweep['{R}']",
            "values the system accepts (quadrotors[0].winches[0].drum_radius: numbers >= 0), "
            "got -0.01",
        ),
        (
            {"sweep": {"quadrotors[*].layout": ["plus", "hexa"]}},
            "sweep['quadrotors[*].layout']",
            "values the system accepts",
        ),
        (
            {
                "sweep": {"cables[*].inclination": [40, 50], R: [0.01, 0.02, 0.03]},
                "zip": [["cables[*].inclination", R]],
            },
            "zip[0]",
            "expected axes of equal length, got lengths cables[*].inclination: 2",
        ),
        (
            {"sweep": {"cables[*].inclination": [40]}, "zip": [["cables[*].inclination", "x"]]},
            "zip[0][1]",
            "a sweep axis",
        ),
        (
            {"metrics": ["capacity_margin", "speed"]},
            "metrics[1]",
            "expected one of capacity_margin",
        ),
        ({"compare": ["acts", "tacts"]}, "compare[1]", "expected one of acts, vacts"),
        ({"chunk_size": 0}, "chunk_size", "an integer >= 1"),
        (
            {
                "sweep": {"cables[*].inclination": [40]},
                "plots": [{"type": "line", "x": "cables[*].azimuth", "y": "capacity_margin"}],
            },
            "plots[0].x",
            "expected a sweep axis (one of cables[*].inclination)",
        ),
        (
            {
                "sweep": {"cables[*].inclination": [40]},
                "plots": [{"type": "line", "x": "cables[*].inclination", "y": "speed"}],
            },
            "plots[0].y",
            "a metric column name",
        ),
        (
            {
                "sweep": {"cables[*].inclination": [40]},
                "metrics": ["capacity_margin"],
                "plots": [
                    {"type": "line", "x": "cables[*].inclination", "y": "reciprocal_manipulability"}
                ],
            },
            "plots[0].y",
            "add reciprocal_manipulability to metrics",
        ),
        (
            {"plots": [{"type": "spaces", "design": "nope"}]},
            "plots[0].design",
            "a label of designs",
        ),
        ({"plots": [{"type": "pie"}]}, "plots[0].type", "expected one of line, heatmap, spaces"),
        (
            {
                "sweep": {"cables[*].inclination": [40]},
                "designs": [{"label": "a", "select": "best", "at": {"cables[*].inclination": 40}}],
            },
            "designs[0]",
            "exactly one of",
        ),
        (
            {"designs": [{"label": "a", "at": {"cables[*].length": 1}}]},
            "designs[0].at['cables[*].length']",
            "a sweep axis",
        ),
        ({"system": "nope.yaml"}, "system", "expected an existing, readable system config file"),
        (
            {"set": {"cables[*].inclination": -500}},
            "cables[0].inclination",
            "after set cables[*].inclination=-500",
        ),
    ],
)
def test_validation_errors(tmp_path, doc, where, expected):
    p = write_study(tmp_path, doc)
    with pytest.raises(StudyError) as info:
        load_study(p)
    msg = str(info.value)
    assert "\n" not in msg
    assert msg.startswith(str(p)), msg
    assert where in msg, msg
    assert expected in msg, msg


def test_invalid_system_config_names_the_system_file(tmp_path):
    bad = tmp_path / "bad_system.yaml"
    bad.write_text(TABLE2.read_text().replace("mass: 1.05", "mass: -1.05"))
    p = write_study(tmp_path, {"system": "bad_system.yaml"})
    with pytest.raises(ConfigError) as info:
        load_study(p)
    assert str(info.value).startswith(str(bad)) and "quadrotors[0].mass" in str(info.value)


def test_cli_validate_study(tmp_path):
    ok = subprocess.run(
        [sys.executable, "-m", "vacts_design.cli", "validate", str(DATA / "grid.yaml")],
        capture_output=True,
        text=True,
    )
    assert ok.returncode == 0, ok.stderr
    assert "18 design points" in ok.stdout
    p = write_study(tmp_path, {"sweep": {R: {"linspace": [-0.01, 0.05, 5]}}})
    bad = subprocess.run(
        [sys.executable, "-m", "vacts_design.cli", "validate", str(p)],
        capture_output=True,
        text=True,
    )
    assert bad.returncode == 2
    lines = bad.stderr.strip().splitlines()
    assert len(lines) == 1 and str(p) in lines[0] and f"sweep['{R}']" in lines[0]


# --------------------------------------------------------------------------------------
# plot reductions (issue 13): reduce, at, list
# --------------------------------------------------------------------------------------
_AXES3 = {
    "cables[*].inclination": [40, 50],
    "quadrotors[*].winches[0].drum_radius": [0.01, 0.02],
    "quadrotors[*].winches[0].rot_z": [0, 90],
}


def _line(**kw):
    return {"type": "line", "x": "cables[*].inclination", "y": "capacity_margin", **kw}


def test_reduction_keys_are_accepted(tmp_path):
    at = {"quadrotors[*].winches[0].drum_radius": 0.021, "quadrotors[*].winches[0].rot_z": 90}
    plots = [
        _line(reduce="mean", list=True),
        _line(reduce="slice", at=at),
        _line(reduce="slice", hue="quadrotors[*].winches[0].rot_z", at={
            "quadrotors[*].winches[0].drum_radius": 0.02}),
        {"type": "heatmap", "x": "cables[*].inclination", "z": "capacity_margin",
         "y": "quadrotors[*].winches[0].drum_radius", "reduce": "min"},
    ]  # fmt: skip
    s = load_study(write_study(tmp_path, {"sweep": _AXES3, "plots": plots}))
    assert [p.get("reduce") for p in s.plots] == ["mean", "slice", "slice", "min"]


@pytest.mark.parametrize(
    ("plot", "where", "expected"),
    [
        (_line(reduce="median"), "plots[0].reduce", "max, min, mean or slice"),
        (_line(at={"cables[*].inclination": 40}), "plots[0].at", "no 'at' unless reduce: slice"),
        (
            _line(reduce="slice", at={"quadrotors[*].winches[0].drum_radius": 0.02}),
            "plots[0].at",
            "a value of every axis the plot does not show (missing: "
            "quadrotors[*].winches[0].rot_z)",
        ),
        (
            _line(reduce="slice", at={"cables[*].inclination": 40}),
            "plots[0].at.cables[*].inclination",
            "an axis the plot does not show",
        ),
        (
            _line(reduce="slice", at={"cables[*].length": 1}),
            "plots[0].at",
            "a sweep axis (one of cables[*].inclination",
        ),
        (
            _line(
                reduce="slice",
                at={
                    "quadrotors[*].winches[0].drum_radius": "big",
                    "quadrotors[*].winches[0].rot_z": 0,
                },
            ),
            "plots[0].at.quadrotors[*].winches[0].drum_radius",
            "a finite number",
        ),
        (_line(list="yes"), "plots[0].list", "true or false"),
        ({"type": "spaces", "design": "d", "reduce": "max"}, "plots[0].reduce", "no reduction"),
    ],
)
def test_reduction_errors_name_the_key(tmp_path, plot, where, expected):
    doc = {"sweep": _AXES3, "plots": [plot], "designs": [{"label": "d", "select": "best"}]}
    with pytest.raises(StudyError) as err:
        load_study(write_study(tmp_path, doc))
    msg = str(err.value)
    assert msg.startswith(f"{tmp_path / 'study.yaml'}: {where}: expected "), msg
    assert expected in msg and "\n" not in msg


@pytest.mark.parametrize(
    ("sweep", "zipped", "message"),
    [
        # one swept side against the config's other (checked axis by axis)
        (
            {"environment.bounds.y[0]": [2.0, -1.0]},
            False,
            "sweep['environment.bounds.y[0]']: expected values the system accepts "
            "(environment.bounds.y: [lower, upper] with lower < upper in every design), "
            "got [2.0, 1.5]",
        ),
        # both sides swept: their product holds a point with the walls reversed
        (
            {"environment.bounds.y[0]": [-1.0, 0.5], "environment.bounds.y[1]": [0.3, 1.0]},
            False,
            "sweep (environment.bounds.y[0]=0.5, environment.bounds.y[1]=0.3): expected walls "
            "with lower < upper at every grid point (environment.bounds.y), got [0.5, 0.3]",
        ),
        (
            {"environment.bounds.z[0]": [0.0, 2.0], "environment.bounds.z[1]": [1.0, 1.5]},
            True,
            "sweep (environment.bounds.z[0]=2, environment.bounds.z[1]=1.5): expected walls "
            "with lower < upper at every grid point (environment.bounds.z), got [2.0, 1.5]",
        ),
    ],
)
def test_reversed_walls_are_refused_before_anything_runs(tmp_path, sweep, zipped, message):
    """A grid point whose walls are reversed used to run, every design 'excluded: outside
    the y bounds'; vacts point refuses such a config, and so does the study now."""
    doc = {"set": {"environment.bounds.y": [-1.5, 1.5]}, "sweep": sweep}
    if zipped:
        doc["zip"] = [list(sweep)]
    p = write_study(tmp_path, doc)
    with pytest.raises(StudyError) as err:
        load_study(p)
    assert str(err.value) == f"{p}: {message}"
    # the same sides in an order that keeps lower < upper everywhere: a valid study
    fine = {k: sorted(v, reverse=k.endswith("[0]")) for k, v in sweep.items()}
    ok = {
        "set": doc["set"],
        "sweep": {k: [min(v) - 3, min(v) - 2] if k.endswith("[0]") else v for k, v in fine.items()},
    }
    if zipped:
        ok["zip"] = doc["zip"]
    assert load_study(write_study(tmp_path, ok, "ok.yaml")).size in (2, 4)


def test_the_axes_an_at_leaves_at_their_first_value():
    """``nearest_point`` puts the dimensions ``at`` does not name at their first value; an
    axis zipped with a named one moves with it (the list the exported designs record)."""
    from vacts_design.study.runner import _unnamed_axes

    s = load_study(DATA / "grid.yaml")  # (inclination zip azimuth) x radius x offset
    at = {"cables[0].azimuth": 10.0}  # the azimuth of the second inclination
    point = s.nearest_point(at)
    values = s.point_values(point)
    assert values["cables[*].inclination"] == 50.0  # zipped: moved with the azimuth
    assert _unnamed_axes(s, at) == [
        "quadrotors[1].winches[0].drum_radius",
        "quadrotors[*].winches[0].offset",
    ]
    first = s.point_values(0)
    for key in _unnamed_axes(s, at):
        assert values[key] == first[key], key
    every = {
        "cables[ * ].inclination": 40,
        "quadrotors[1].winches[0].drum_radius": 0.02,
        "quadrotors[*].winches[0].offset": [0, 0, 0],
    }
    assert _unnamed_axes(s, every) == []
