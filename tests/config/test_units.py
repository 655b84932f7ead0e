"""Units of stored values: config key paths against the schema's own descriptions, result
columns against their unit suffixes, and the ``unit`` field metadata every result file
carries (``results.parquet``, ``optima.parquet``, ``timeseries.parquet``)."""

from __future__ import annotations

import re

import pytest

from vacts_design.config import schema
from vacts_design.config.units import KEY_UNITS, column_unit, key_unit
from vacts_design.study.storage import with_units

#: How the schema's descriptions write a unit, first match wins → the stored unit.
_TEXT = [
    (r"\bkg m\^2\b", "kg*m^2"),
    (r"\bN m s\^2\b", "N*m*s^2"),
    (r"\bN s\^2\b", "N*s^2"),
    (r"\bN m\b", "N*m"),
    (r"\bm/s\^2\b", "m/s^2"),
    (r"\brad/s\b", "rad/s"),
    (r"\(deg\)|\bin degrees\b", "deg"),
    (r"\(kg\)", "kg"),
    (r"\(N\)|^N$", "N"),
    (r"\(s\)", "s"),
    (r"\(m\)|\(m,|, m\)|\bin m\b|^m$|\(m$", "m"),
]


def _schema_texts() -> dict[str, set[str]]:
    """Every property of the system schema → its description and expected-value texts."""
    out: dict[str, set[str]] = {}

    def walk(o):
        if isinstance(o, dict):
            for k, v in (o.get("properties") or {}).items():
                if isinstance(v, dict):
                    text = " | ".join(t for t in (v.get("description"), v.get("x-expected")) if t)
                    out.setdefault(k, set()).add(text)
                walk(v)
            for k in ("items", "then", "else", "oneOf", "anyOf", "allOf"):
                if k in o:
                    walk(o[k])
        elif isinstance(o, list):
            for y in o:
                walk(y)

    walk(schema.SYSTEM_SCHEMA)
    return out


def _unit_in(text: str) -> str | None:
    for part in text.split(" | "):
        for pattern, unit in _TEXT:
            if re.search(pattern, part):
                return unit
    return None


def test_every_key_unit_is_the_one_the_schema_states():
    texts = _schema_texts()
    assert set(KEY_UNITS) <= set(texts), set(KEY_UNITS) - set(texts)  # no stale entry
    for key, unit in KEY_UNITS.items():
        stated = {_unit_in(t) for t in texts[key]}
        assert stated == {unit}, (key, texts[key])
    # and every property whose description states a unit is in the table
    for key, ts in texts.items():
        if any(_unit_in(t) for t in ts) and key not in ("bounds", "x", "y", "z"):
            assert key in KEY_UNITS, key


@pytest.mark.parametrize(
    ("name", "unit"),
    [
        ("quadrotors[*].winches[0].drum_radius", "m"),
        ("quadrotors[1].winches[0].offset[2]", "m"),
        ("cables[0].inclination", "deg"),
        ("cables[*].length", "m"),
        ("payload.orientation[2]", "deg"),
        ("payload.inertia[1][1]", "kg*m^2"),
        ("environment.bounds.y[0]", "m"),
        ("task.external_wrench[1][0]", "N"),
        ("task.external_wrench[4][1]", "N*m"),
        ("quadrotors[0].winches[0].torque_max", "N*m"),
        ("capacity_margin_N", "N"),
        ("tension_max_N[2]", "N"),
        ("wrench_volume_N6", "N^6"),
        ("manipulability", "1"),
        ("reciprocal_manipulability", "1"),
        ("width_y_m", "m"),
        ("objective:capacity_margin", "N"),
        ("own_objective:width_y", "m"),
        ("own:cables[1].azimuth", "deg"),
        ("bound:z_upper", "m"),
        ("payload_z", "m"),
        ("violation:fits == true", "1"),
        ("propeller_thrust_N[0][3]", "N"),
        ("winch_speed_mps[0]", "m/s"),
        ("payload_angular_acceleration_radps2[1]", "rad/s^2"),
        ("winch_torque_Nm[1]", "N*m"),
        ("time_s", "s"),
        ("point", None),
        ("binding_facet", None),
        ("evaluations", None),
        ("quadrotors[0].winches[0].wind", None),
        ("quadrotors[0].spin", None),
    ],
)
def test_column_units(name, unit):
    assert column_unit(name) == unit


def test_key_unit_of_a_path_without_a_known_leaf_is_none():
    assert key_unit("payload.nonsense") is None
    assert key_unit("") is None


def test_every_numeric_metric_column_has_a_unit():
    """Each numeric column ``evaluate_batch`` can produce says its unit (a new metric
    without one fails here); the binding facet is an index."""
    import numpy as np

    from tests.support import CONFIGS
    from vacts_design import evaluate_batch, load_system
    from vacts_design.model.pipeline import METRICS

    for config in ("vacts_table2.yaml", "rigid_body_6.yaml"):
        res = evaluate_batch(load_system(CONFIGS / config), size=2, metrics=METRICS)
        for name, values in res.columns(METRICS).items():
            if np.asarray(values).dtype.kind in "fi" and name != "binding_facet":
                assert column_unit(name) is not None, (config, name)


def test_with_units_marks_numbers_only_and_keeps_the_schema_metadata():
    import pyarrow as pa

    s = pa.schema(
        [pa.field("cables[0].inclination", pa.float64()), pa.field("status", pa.string()),
         pa.field("capacity_margin_N", pa.float64(), metadata={"x": "1"}),
         pa.field("fits", pa.bool_()), pa.field("point", pa.int64())],
        metadata={"vacts.study": "s"},
    )  # fmt: skip
    out = with_units(s)
    assert out.metadata == {b"vacts.study": b"s"}
    assert out.field("cables[0].inclination").metadata == {b"unit": b"deg"}
    assert out.field("capacity_margin_N").metadata == {b"x": b"1", b"unit": b"N"}
    for name in ("status", "fits", "point"):
        assert out.field(name).metadata is None, name
