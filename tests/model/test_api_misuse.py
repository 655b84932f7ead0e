"""The Python API refuses what a notebook user gets wrong in one line that names it (never
a numpy error from deep inside, never a silently ignored argument)."""

import numpy as np
import pytest

from tests.support import shipped_config
from vacts_design.base.errors import ConfigError
from vacts_design.model.pipeline import evaluate_batch, evaluate_point

VACTS = shipped_config("vacts_table2.yaml")


def test_a_misspelt_metric_is_refused():
    with pytest.raises(ConfigError) as err:
        evaluate_batch(VACTS, size=2, metrics=["capacity_margin", "manipulabilty"])
    assert str(err.value) == (
        "evaluate_batch(): metrics[1]: expected one of capacity_margin, tension_bounds, "
        "thrust_windows, limits, manipulability, reciprocal_manipulability, wrench_volume, "
        "geometry, got 'manipulabilty'"
    )


def test_one_metric_as_a_bare_string_is_refused():
    with pytest.raises(ConfigError) as err:
        evaluate_batch(VACTS, size=2, metrics="wrench_volume")
    assert str(err.value) == (
        "evaluate_batch(): metrics: expected a list of metric names (metrics=['wrench_volume']), "
        "got 'wrench_volume'"
    )


def test_columns_names_a_misspelt_or_uncomputed_metric():
    res = evaluate_batch(VACTS, size=2)  # DEFAULT_METRICS: no manipulability
    with pytest.raises(ConfigError) as err:
        res.columns(["capacity_margn"])
    assert str(err.value).startswith(
        "columns(): metrics[0]: expected one of capacity_margin, tension_bounds, "
    )
    assert str(err.value).endswith(", got 'capacity_margn'")
    with pytest.raises(ConfigError) as err:
        res.columns("capacity_margin")
    assert str(err.value) == (
        "columns(): metrics: expected a list of metric names (metrics=['capacity_margin']), "
        "got 'capacity_margin'"
    )
    with pytest.raises(ConfigError) as err:
        res.columns(["capacity_margin", "manipulability"])
    assert str(err.value) == (
        "columns(): metrics: expected metrics this result computed (evaluate_batch(..., "
        "metrics=[..., 'manipulability']) computes manipulability), got 'manipulability'"
    )
    # the default: every metric computed, the others left out
    assert "manipulability" not in res.columns()
    assert "capacity_margin_N" in res.columns()


def test_overrides_of_unequal_lengths_name_the_odd_one_and_the_batch_size():
    ov = {"quadrotors[*].mass": np.ones(4), "cables[*].inclination": np.linspace(10, 80, 3)}
    with pytest.raises(ConfigError) as err:
        evaluate_batch(VACTS, ov)
    assert str(err.value) == (
        "<system>: cables[*].inclination: expected an array of length 4 (the batch size, set "
        "by quadrotors[*].mass) or 1, got an array of length 3"
    )
    with pytest.raises(ConfigError) as err:
        evaluate_batch(VACTS, {"cables[*].inclination": [30.0, 40.0, 50.0]}, size=5)
    assert str(err.value) == (
        "<system>: cables[*].inclination: expected an array of length 5 (the batch size, "
        "size=5) or 1, got an array of length 3"
    )


@pytest.mark.parametrize("size", [0, -1, 2.0, True])
def test_a_size_that_is_no_positive_whole_number_is_refused(size):
    with pytest.raises(ConfigError) as err:
        evaluate_batch(VACTS, size=size)
    assert str(err.value) == (
        f"evaluate_batch(): size: expected a whole number of designs >= 1 (or None), got {size!r}"
    )


def test_an_empty_override_array_is_refused():
    with pytest.raises(ConfigError) as err:
        evaluate_batch(VACTS, {"cables[*].inclination": np.array([])})
    assert str(err.value) == (
        "<system>: cables[*].inclination: expected one value, or one per design, got no values"
    )


@pytest.mark.parametrize(
    ("path", "holds"),
    [
        ("quadrotors[0].winches", "a list of mappings"),
        ("quadrotors[*].winches[0]", "a mapping"),
        ("payload", "a mapping"),
        ("environment", "a section"),
    ],
)
def test_an_override_of_a_whole_section_is_refused(path, holds):
    """A number there was stored and never read: γ came back unchanged."""
    with pytest.raises(ConfigError) as err:
        evaluate_batch(VACTS, {path: np.array([0.01, 0.02])})
    concrete = path.replace("[*]", "[0]")
    assert str(err.value) == (
        f"<system>: {concrete}: expected a key path to a number or a vector of numbers, "
        f"got a path to {holds}"
    )


def test_a_result_shows_itself_in_one_line():
    """A notebook cell ending in ``res`` printed every array of the result and its system."""
    one = evaluate_batch(VACTS, size=1)
    assert repr(one) == "<BatchResult vacts, 1 design: capacity_margin -2.26787 N; 1 infeasible>"
    radius = np.linspace(0.005, 0.05, 1000)
    many = evaluate_batch(VACTS, {"quadrotors[*].winches[0].drum_radius": radius})
    assert repr(many) == (
        f"<BatchResult vacts, 1000 designs: capacity_margin {many.capacity_margin.min():.6g} to "
        f"{many.capacity_margin.max():.6g} N; "
        f"{np.sum(many.status == 'infeasible')} infeasible, {np.sum(many.status == 'ok')} ok>"
    )


@pytest.mark.parametrize(
    ("kw", "message"),
    [
        ({"threads": 0}, "threads: expected a whole number >= 1 (or None), got 0"),
        ({"threads": "2"}, "threads: expected a whole number >= 1 (or None), got '2'"),
        ({"samples": 1}, "samples: expected a whole number >= 2, got 1"),
        ({"samples": -5}, "samples: expected a whole number >= 2, got -5"),
    ],
)
def test_threads_and_samples_out_of_range_are_refused(kw, message):
    """threads=0 or '2' ran quietly on one or two threads; samples=-5 died in numpy and
    samples=1 (one point of the tension range: no search) was taken."""
    with pytest.raises(ConfigError) as err:
        evaluate_batch(VACTS, size=1, **kw)
    assert str(err.value) == f"evaluate_batch(): {message}"


@pytest.mark.parametrize(
    ("values", "got"), [(np.array(["40", "50"]), "'40'"), (np.array([True, False]), "True")]
)
def test_text_or_booleans_for_a_number_are_refused_as_such(values, got):
    """They were read as a text parameter: 'expected one value for every design of a batch
    (non-numeric parameters are grouped by the study runner)'."""
    with pytest.raises(ConfigError) as err:
        evaluate_batch(VACTS, {"cables[*].inclination": values})
    assert str(err.value) == f"<system>: cables[0].inclination: expected numbers, got {got}"


def test_a_numeric_heading_can_still_become_a_policy():
    """yaw takes a heading in degrees or a text policy."""
    system = {**VACTS, "quadrotors": [{**q, "yaw": 30.0} for q in VACTS["quadrotors"]]}
    res = evaluate_batch(system, {"quadrotors[*].yaw": np.array(["optimal", "optimal"])})
    assert res.system.yaw_mode == ("optimal",) * 3


def test_overrides_beside_a_built_batch_are_refused():
    """They were ignored: γ of the built batch came back, architecture unchanged."""
    from vacts_design.model.system import build_system

    sysb = build_system(VACTS, size=2)
    with pytest.raises(ConfigError) as err:
        evaluate_batch(sysb, {"cables[*].inclination": [30.0, 40.0]})
    assert str(err.value) == (
        "evaluate_batch(): overrides: expected none with a built SystemBatch (pass the config "
        "dict, or give it to build_system), got {'cables[*].inclination': [30.0, 40.0]}"
    )
    with pytest.raises(ConfigError, match=r"^evaluate_batch\(\): architecture: expected none "):
        evaluate_batch(sysb, architecture="acts")
    with pytest.raises(ConfigError, match=r"^evaluate_batch\(\): size: expected none "):
        evaluate_batch(sysb, size=3)
    assert evaluate_batch(sysb, size=2).size == 2  # its own size is no contradiction


def test_point_takes_an_index_of_the_batch():
    """point(-1) died in a numpy broadcast; point(5) of two designs with numpy's
    'index 5 is out of bounds for axis 0 with size 2'."""
    res = evaluate_batch(VACTS, {"cables[*].inclination": [30.0, 40.0]})
    assert res.point(-1) == res.point(1)
    assert res.point(1)["capacity_margin"] == res.capacity_margin[1]
    with pytest.raises(IndexError) as err:
        res.point(5)
    assert str(err.value) == (
        "point(5): expected a design index from 0 to 1 (or -1 for the last), this result "
        "holds 2 designs"
    )


def test_evaluate_point_takes_null_where_the_config_does():
    """None was turned into NaN: 'quadrotors[0].radius: expected finite numbers, got nan'
    for the config's own default (null: arm length + 0.08 m); True became 1.0 (1°)."""
    res = evaluate_point(VACTS, {"quadrotors[*].radius": None, "environment.bounds.y": [None, 2]})
    assert res.status[0] == "infeasible"
    assert res.point(0)["geometry"]["environment"] is True
    with pytest.raises(ConfigError) as err:
        evaluate_point(VACTS, {"cables[*].inclination": True})
    assert str(err.value) == (
        "<system>: cables[0].inclination: expected a number from 0 to 180, got True"
    )


def test_metrics_none_and_overrides_as_text_are_refused_in_one_line():
    """metrics=None died in 'TypeError: 'NoneType' object is not iterable'; overrides as
    vacts point's --set text ('PATH=VALUE') in 'AttributeError: 'str' object has no attribute
    'items'' or a ValueError of dict()."""
    with pytest.raises(ConfigError) as err:
        evaluate_batch(VACTS, size=1, metrics=None)
    assert str(err.value) == "evaluate_batch(): metrics: expected a list of metric names, got None"
    with pytest.raises(ConfigError) as err:
        evaluate_point(VACTS, "cables[*].inclination=40")
    assert str(err.value) == (
        "evaluate_point(): overrides: expected a mapping of key path to value ({path: value}), "
        "got 'cables[*].inclination=40'"
    )
    with pytest.raises(ConfigError, match=r"^build_system\(\): overrides: expected a mapping "):
        evaluate_batch(VACTS, "cables[*].inclination=40")
    pairs = [("cables[*].inclination", [40.0, 50.0])]  # pairs still work, as dict() takes them
    assert evaluate_batch(VACTS, pairs).size == 2
