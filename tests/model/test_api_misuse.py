"""The Python API refuses what a notebook user gets wrong in one line that names it (never
a numpy error from deep inside, never a silently ignored argument)."""

import pytest

from tests.support import shipped_config
from vacts_design.base.errors import ConfigError
from vacts_design.model.pipeline import evaluate_batch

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
