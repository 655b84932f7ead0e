"""Units of what the tool stores: config key paths and the columns of its result files.

Config values are SI, angles in degrees, as the YAML takes them (:mod:`.schema`); a metric
column carries its unit in its name (``capacity_margin_N``, ``tension_max_N[0]``,
``width_y_m``).  :func:`column_unit` gives the unit of any column a run writes (sweep
axes by their key path, metrics by their suffix, the columns of the optimiser's and the
simulator's tables), so that every Parquet file can say it in its schema (the field
metadata ``unit``; :func:`~vacts_design.study.storage.with_units`).

Units are written in plain ASCII (``m``, ``deg``, ``N*m``, ``kg*m^2``, ``m/s^2``); ``1``
is a dimensionless quantity.  Text, flags, counts and indices (``status``, ``feasible``,
``point``, ``binding_facet``) have none: :func:`column_unit` returns None.
"""

from __future__ import annotations

import re

__all__ = ["KEY_UNITS", "SUFFIX_UNITS", "column_unit", "key_unit", "metric_unit"]

#: Last name of a config key path → the unit of its value(s) (:mod:`.schema`'s descriptions).
KEY_UNITS: dict[str, str] = {
    "arm_length": "m",
    "azimuth": "deg",
    "clearance": "m",
    "com": "m",
    "drum_inertia": "kg*m^2",
    "drum_radius": "m",
    "exit_offset": "m",
    "gravity": "m/s^2",
    "guide_point": "m",
    "inclination": "deg",
    "inertia": "kg*m^2",
    "kf": "N*s^2",
    "km": "N*m*s^2",
    "length": "m",
    "length_range": "m",
    "mass": "kg",
    "moment_scale": "m",
    "no_load_speed": "rad/s",
    "offset": "m",
    "orientation": "deg",
    "payload_position": "m",
    "position": "m",
    "radius": "m",
    "rot_z": "deg",
    "tension_min": "N",
    "thrust_max": "N",
    "thrust_min": "N",
    "time_constant": "s",
    "torque_max": "N*m",
    "yaw": "deg",
}

#: Unit suffix of a result column's name (before any ``[i]``) → its unit.
SUFFIX_UNITS: dict[str, str] = {
    "N": "N",
    "N3": "N^3",
    "N6": "N^6",
    "Nm": "N*m",
    "m": "m",
    "kg": "kg",
    "deg": "deg",
    "s": "s",
    "mps": "m/s",
    "mps2": "m/s^2",
    "radps": "rad/s",
    "radps2": "rad/s^2",
}

#: Result columns whose names carry no suffix: dimensionless quantities.
_DIMENSIONLESS = frozenset({"manipulability", "reciprocal_manipulability", "feasible_fraction"})
#: Prefixes of the optimiser's columns: ``own:KEY`` / ``own_objective:METRIC`` (the design
#: and objective an optimisation found itself), ``objective:METRIC``.
_OF_KEY = ("own:",)
_OF_METRIC = ("objective:", "own_objective:")
_INDEX = re.compile(r"(\[[^\]]*\])+$")
_SUFFIX = re.compile(r"_(" + "|".join(sorted(SUFFIX_UNITS, key=len, reverse=True)) + r")$")


def _strip_index(name: str) -> str:
    return _INDEX.sub("", name)


def key_unit(key: str) -> str | None:
    """Unit of the value at a config key path (``quadrotors[*].winches[0].drum_radius`` →
    ``m``; ``environment.bounds.y[0]`` → ``m``; ``task.external_wrench[4][0]`` → ``N*m``),
    or None when it has none (text, integers that count or index)."""
    parts = key.replace("[", ".[").split(".")
    names = [p for p in parts if p and not p.startswith("[")]
    if not names:
        return None
    leaf = names[-1]
    if len(names) >= 2 and names[-2] == "bounds":  # environment.bounds.{x,y,z}
        return "m"
    if leaf == "external_wrench":  # rows of forces, then of moments (a rigid body)
        m = re.search(r"external_wrench\[(\d+)\]", key)
        return "N*m" if m and int(m.group(1)) >= 3 else "N"
    return KEY_UNITS.get(leaf)


#: Metrics named without their suffix (an objective, a constraint) → unit.
_METRIC_UNITS: dict[str, str] = {
    "capacity_margin": "N",
    "capacity_margin_dynamic": "N",
    "tension_min": "N",
    "tension_max": "N",
    "thrust": "N",
    "thrust_window_min": "N",
    "thrust_window_max": "N",
    "width_x": "m",
    "width_y": "m",
    "height": "m",
    "clearance_min": "m",
    "environment_margin": "m",
}


def metric_unit(name: str) -> str | None:
    """Unit of a metric named by its column (``capacity_margin_N[0]`` → ``N``) or base name
    (``capacity_margin`` → ``N``, ``width_y`` → ``m``), or None."""
    base = _strip_index(name)
    m = _SUFFIX.search(base)
    if m:
        return SUFFIX_UNITS[m.group(1)]
    if base in _DIMENSIONLESS:
        return "1"
    return _METRIC_UNITS.get(base)


def column_unit(name: str) -> str | None:
    """Unit of a column of a result file (``results.parquet``, ``optima.parquet``,
    ``pareto.parquet``, ``history.parquet``, ``timeseries.parquet``), or None for text,
    flags, counts and indices.

    Sweep axes and design variables are key paths (:func:`key_unit`); metrics carry a unit
    suffix (:func:`metric_unit`); ``objective:M`` and ``own_objective:M`` take the unit of
    the metric M, ``own:KEY`` that of KEY; ``bound:AXIS_lower|upper`` (the walls of a
    design's space) and ``payload_z`` are in m; ``violation:…`` (scaled constraint
    violations, ≤ 0 where the constraint holds) are dimensionless.
    """
    for p in _OF_METRIC:
        if name.startswith(p):
            return metric_unit(name[len(p) :])
    for p in _OF_KEY:
        if name.startswith(p):
            return column_unit(name[len(p) :])
    if name.startswith("bound:") or name == "payload_z":
        return "m"
    if name.startswith("violation:"):
        return "1"
    if "." in name:  # a key path (a sweep axis, a design variable)
        return key_unit(name)
    return metric_unit(name)
