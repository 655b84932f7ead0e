"""Study files: a system config, fixed overrides and sweep axes → a lazily expanded grid.

A study (``studies/*.yaml``, see ``docs/STUDIES.md``) names a system config, fixed ``set``
overrides, ``sweep`` axes (key paths of the config with ``[i]``/``[*]``), ``zip`` groups of
axes that move together, the architectures to ``compare``, the ``metrics`` to record, the
``designs`` to export and the ``plots`` to draw.  :func:`load_study` validates all of it
(errors are one line, ``STUDY_FILE: key.path: expected X, got Y``, as
:class:`~vacts_design.base.errors.StudyError`) and returns a :class:`Study`.

Grid
----
The grid is the cartesian product of its *dimensions*, first dimension slowest (C order).
Each sweep axis is a dimension, except that the axes of a ``zip`` group share one dimension
(placed where the group's first axis appears in ``sweep``).  Design point ``p`` (0-based,
the ``point`` column of the results) is the C-order flat index over the dimensions.  The grid
is never materialised: :meth:`Study.grid_indices` and :meth:`Study.overrides` compute any
slice ``[start, stop)`` of it with a few vectorised numpy operations.

Sweep values
------------
``[v, ...]`` (numbers, vectors for a vector leaf such as ``offset``, or text for a text leaf
such as ``layout``/``exit``/``yaw``), ``{linspace: [a, b, n]}``, ``{logspace: [a, b, n]}``
(decades, as numpy) and ``{range: [a, b, step]}``: ``a, a+step, ...`` with ``b`` excluded,
where "excluded" tolerates rounding (``{range: [1, 1.3, 0.1]}`` is ``[1, 1.1, 1.2]``, not
numpy's four values) and every value is rounded to 12 significant digits of the range's
scale (``0.30000000000000004`` becomes ``0.3``).
"""

from __future__ import annotations

import hashlib
import math
import os
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..base.errors import ConfigError, Prose, StudyError, one_line
from ..config.loading import load_system
from ..config.overrides import override_system
from ..config.paths import expand_path, format_path, get_path, parse_path
from ..config.schema import (
    MAX_MAGNITUDE,
    first_error,
    is_integer,
    is_real,
    schema_validator,
)
from ..config.yamlio import load_yaml
from ..model.constraints import BOOLEAN_METRICS, Constraint, metric_group
from ..model.formation import GEOMETRY_METRICS

__all__ = [
    "ARCHITECTURES",
    "DEFAULT_METRICS",
    "MAX_AXIS_VALUES",
    "MAX_POINTS",
    "METRICS",
    "REDUCTIONS",
    "SLUG",
    "STUDY_SCHEMA",
    "Axis",
    "Study",
    "load_study",
    "load_system_and_set",
    "metric_base",
]

#: Metrics a study may record (same names as :data:`vacts_design.model.pipeline.METRICS`).
METRICS = (
    "capacity_margin",
    "tension_bounds",
    "thrust_windows",
    "limits",
    "manipulability",
    "reciprocal_manipulability",
    "wrench_volume",
    "geometry",
)
#: Metrics recorded when a study does not say.
DEFAULT_METRICS = ("capacity_margin", "tension_bounds", "limits", "manipulability")
ARCHITECTURES = ("acts", "vacts")
#: How a line plot or heatmap reduces the sweep axes it does not show (``reduce``; default
#: the best design, ``max`` — ``min`` for 1/w_s); ``slice`` fixes them (``at``).
REDUCTIONS = ("max", "min", "mean", "slice")
#: A safe name: study names become directory names, design labels file names.
SLUG = r"^[a-z0-9][a-z0-9_.-]*$"
_SLUG_RE = re.compile(SLUG)
_SLUG_TEXT = "a slug [a-z0-9][a-z0-9_.-]* (lower-case letters, digits, _ . -)"
#: Largest number of values of one sweep axis.
MAX_AXIS_VALUES = 10_000_000
#: Largest number of design points of a study.
MAX_POINTS = 10_000_000_000
_MAX_COMBOS = 256  # text-value combinations checked one by one up front

# --------------------------------------------------------------------------------------
# schema
# --------------------------------------------------------------------------------------
_STR = {"type": "string", "x-expected": "a string"}
_AXIS_NAME = {"type": "string", "x-expected": "a sweep axis (a key of sweep)"}
_DESIGN = {
    "type": "object",
    "additionalProperties": False,
    "required": ["label"],
    "x-required": {"label": f"key 'label' ({_SLUG_TEXT})"},
    "properties": {
        "label": {"type": "string", "pattern": SLUG, "maxLength": 64, "x-expected": _SLUG_TEXT},
        "select": {"enum": ["best"], "x-expected": "best (max capacity margin)"},
        "at": {
            "type": "object",
            "minProperties": 1,
            "x-expected": "a non-empty mapping of sweep axes to values",
        },
    },
}
_PLOT = {
    "type": "object",
    "additionalProperties": False,
    "required": ["type"],
    "x-required": {"type": "key 'type' (line, heatmap or spaces)"},
    "properties": {
        "type": {"enum": ["line", "heatmap", "spaces"]},
        "name": {"type": "string", "pattern": SLUG, "maxLength": 64, "x-expected": _SLUG_TEXT},
        "title": _STR,
        "x": _AXIS_NAME,
        "y": {"type": "string", "x-expected": "a sweep axis or a metric column name"},
        "z": {"type": "string", "x-expected": "a metric column name"},
        "hue": {
            "type": ["string", "array", "null"],
            "items": _AXIS_NAME,
            "x-expected": "a sweep axis, architecture, a list of them, or null",
        },
        "architecture": {"enum": list(ARCHITECTURES)},
        "design": {"type": "string", "x-expected": "a design label (a label of designs)"},
        "mark": {"enum": ["optimum", None], "x-expected": "optimum or null"},
        "reference": {
            "type": ["object", "null"],
            "additionalProperties": False,
            "properties": {
                "x": {"type": "number"},
                "y": {"type": "number"},
                "label": _STR,
            },
            "x-expected": "null or a mapping {x: NUMBER, label: TEXT}",
        },
        "xscale": {"enum": ["linear", "log"]},
        "yscale": {"enum": ["linear", "log"]},
        "reduce": {
            "enum": list(REDUCTIONS),
            "x-expected": "max, min, mean or slice (how the other sweep axes are reduced)",
        },
        "at": {
            "type": "object",
            "minProperties": 1,
            "x-expected": "a non-empty mapping of sweep axes to values (for reduce: slice)",
        },
        "list": {
            "type": "boolean",
            "x-expected": "true or false (a table of the design behind each point)",
        },
    },
}
_CONSTRAINT = {
    "type": "object",
    "additionalProperties": False,
    "required": ["metric"],
    "x-required": {"metric": "key 'metric' (a metric name: capacity_margin, fits, ...)"},
    "properties": {
        "metric": {"type": "string", "x-expected": "a metric name (capacity_margin, fits, ...)"},
        "ge": {"type": ["number", "boolean"], "x-expected": "a number (metric >= it)"},
        "le": {"type": ["number", "boolean"], "x-expected": "a number (metric <= it)"},
        "eq": {"type": ["boolean", "number"], "x-expected": "true or false (metric == it)"},
    },
}
STUDY_SCHEMA: dict = {
    "$schema": "https://json-schema.org/draft/2020-12/schema",
    "title": "vacts_design study",
    "type": "object",
    "additionalProperties": False,
    "required": ["name", "system"],
    "x-required": {
        "name": f"key 'name' ({_SLUG_TEXT})",
        "system": "key 'system' (the system config file, relative to the study file)",
    },
    "properties": {
        "name": {"type": "string", "pattern": SLUG, "maxLength": 100, "x-expected": _SLUG_TEXT},
        "description": _STR,
        "system": {
            "type": "string",
            "minLength": 1,
            "x-expected": "a system config file name (relative to the study file)",
        },
        "set": {"type": "object", "x-expected": "a mapping of key paths to values"},
        "sweep": {
            "type": "object",
            "x-expected": "a mapping of key paths to sweep values",
        },
        "zip": {
            "type": "array",
            "items": {
                "type": "array",
                "minItems": 2,
                "items": _AXIS_NAME,
                "x-expected": "a list of at least 2 sweep axes",
            },
            "x-expected": "a list of groups of sweep axes ([[axisA, axisB], ...])",
        },
        "compare": {
            "type": "array",
            "minItems": 1,
            "uniqueItems": True,
            "items": {"enum": list(ARCHITECTURES)},
            "x-expected": "a non-empty list of distinct architectures (acts, vacts)",
        },
        "metrics": {
            "type": "array",
            "minItems": 1,
            "uniqueItems": True,
            "items": {"enum": list(METRICS)},
            "x-expected": "a non-empty list of distinct metrics",
        },
        "chunk_size": {"type": "integer", "minimum": 1, "maximum": 10_000_000},
        "constraints": {
            "type": "array",
            "items": _CONSTRAINT,
            "x-expected": "a list of constraints [{metric: NAME, ge|le|eq: VALUE}, ...]",
        },
        "optimize": {
            "type": "object",
            "x-expected": "a mapping (variables, objectives, method, budget, seed, ...)",
        },
        "designs": {"type": "array", "items": _DESIGN},
        "plots": {"type": "array", "items": _PLOT},
    },
}


_VALIDATOR = schema_validator(STUDY_SCHEMA)


def _lit(v: object) -> str:
    return str(v) if isinstance(v, str) else repr(v)


def _describe(schema: Mapping) -> str:
    if "x-expected" in schema:
        return schema["x-expected"]
    if "enum" in schema:
        return "one of " + ", ".join(_lit(v) for v in schema["enum"] if v is not None)
    t = schema.get("type")
    if t == "integer":
        parts = []
        if "minimum" in schema:
            parts.append(f">= {schema['minimum']}")
        if "maximum" in schema:
            parts.append(f"<= {schema['maximum']}")
        return "an integer" + (" " + " and ".join(parts) if parts else "")
    if t == "number":
        return "a number"
    if t == "string":
        return "a string"
    return "a valid value"


def _schema_error(data: Any, source: str) -> StudyError | None:
    return schema_error(_VALIDATOR, data, source)


def schema_error(
    validator: Any,
    data: Any,
    source: str,
    prefix: tuple = (),
    describe: Callable[[Mapping], str] | None = None,
) -> StudyError | None:
    """The first error of ``validator`` on ``data`` in document order
    (:func:`vacts_design.config.schema.first_error`, as the system configs find theirs), as
    a one-line :class:`StudyError` (``SOURCE: key.path: expected X, got Y``); ``describe``
    (default :func:`_describe`: the node's ``x-expected`` text, else its type) says what a
    node expects.  ``prefix``: the key path of ``data`` in the study file
    (``("optimize",)`` for its section).  The study files, their optimize section and
    maneuver studies share it."""
    found = first_error(validator, data, describe or _describe)
    if found is None:
        return None
    tokens, expected, got, show = found
    return StudyError(source, format_path((*prefix, *tokens)), expected, got, show_got=show)


def _study_error(err: ConfigError, source: str, path: str, prefix: str = "") -> StudyError:
    """Re-attribute a ConfigError to ``source``/``path`` of the study file."""
    plain = f"{err.source}: {err.path or '<root>'}: expected {err.expected}"
    show = str(err) != plain
    return StudyError(source, path, prefix + err.expected, err.got, show_got=show)


# --------------------------------------------------------------------------------------
# metric names (plots)
# --------------------------------------------------------------------------------------
_METRIC_BASES: dict[str, str | None] = {
    "capacity_margin": "capacity_margin",
    "binding_facet": "capacity_margin",
    "tension_min": "tension_bounds",
    "tension_max": "tension_bounds",
    "limit_hi": "limits",
    "limit_lo": "limits",
    "thrust_window_min": "thrust_windows",
    "thrust_window_max": "thrust_windows",
    "thrust": "thrust_windows",
    "manipulability": "manipulability",
    "reciprocal_manipulability": "reciprocal_manipulability",
    "wrench_volume": "wrench_volume",
    "feasible": None,
    **{g: "geometry" for g in GEOMETRY_METRICS},
}
_CABLE_BASES = {"tension_min", "tension_max", "limit_hi", "limit_lo"}
_QUAD_BASES = {"thrust_window_min", "thrust_window_max", "thrust"}
_METRIC_RE = re.compile(r"^([a-z_]+?)(_N[36]?|_m)?(?:\[(\d+)\])?$")


def metric_base(name: str) -> tuple[str, int | None] | None:
    """``(base, index)`` of a results column name (``tension_max_N[0]`` → ``('tension_max',
    0)``, ``capacity_margin`` → ``('capacity_margin', None)``), or None if unknown."""
    m = _METRIC_RE.match(name.strip()) if isinstance(name, str) else None
    if m is None or m.group(1) not in _METRIC_BASES:
        return None
    return m.group(1), None if m.group(3) is None else int(m.group(3))


# --------------------------------------------------------------------------------------
# axes
# --------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class Axis:
    """One sweep axis.

    Attributes
    ----------
    key : str
        The sweep key exactly as written in the study (the results column name).
    path : str
        Its canonical form (:func:`vacts_design.config.paths.format_path`).
    targets : tuple of str
        The concrete config paths it sets (``[*]`` expanded).
    kind : {'number', 'vector', 'text'}
        ``number``: values (n,) float64; ``vector``: (n, k) float64 for a vector leaf;
        ``text``: (n,) object (strings, or numbers of a text-or-number leaf such as ``yaw``).
    values : ndarray
    grouped : bool
        True when the runner must group the grid by this axis (a batch has one structure):
        text axes, and numeric values of a leaf that is text in the config.
    dim : int
        Index of the grid dimension it moves along (zip groups share one).
    spec : object
        The sweep value as written.
    """

    key: str
    path: str
    targets: tuple[str, ...]
    kind: str
    values: NDArray
    grouped: bool
    dim: int
    spec: Any

    @property
    def n(self) -> int:
        return int(self.values.shape[0])

    @property
    def columns(self) -> tuple[str, ...]:
        """Results column names: the key, or ``key[0]``, ``key[1]``, ... for a vector leaf."""
        if self.kind == "vector":
            return tuple(f"{self.key}[{i}]" for i in range(self.values.shape[1]))
        return (self.key,)

    def value(self, i: int) -> Any:
        """Plain Python value ``i`` (float, list of floats or str/number)."""
        v = self.values[i]
        if self.kind == "vector":
            return [float(x) for x in v]
        if self.kind == "number":
            return float(v)
        return v.item() if isinstance(v, np.generic) else v


def _round_range(v: NDArray, scale: float) -> NDArray:
    if scale <= 0 or not math.isfinite(scale):
        return v
    decimals = 12 - math.floor(math.log10(scale))
    return np.round(v, decimals) + 0.0  # + 0.0: no negative zeros


def _parse_spec(spec: Any, source: str, where: str) -> tuple[str, NDArray]:
    """(kind, values) of a sweep value as written; kind 'number' | 'vector' | 'text'."""
    gen_expected = (
        "a non-empty list of values or {linspace: [a, b, n]}, {logspace: [a, b, n]}, "
        "{range: [a, b, step]}"
    )

    def fail(expected: str, got: Any, sub: str = "", show: bool = True) -> StudyError:
        return StudyError(source, where + sub, expected, got, show_got=show)

    def finite(x: Any, sub: str) -> float:
        if not is_real(x):
            raise fail("a number", x, sub)
        f = float(x)
        if not math.isfinite(f) or abs(f) > MAX_MAGNITUDE:
            raise fail(f"a finite number of magnitude at most {MAX_MAGNITUDE:g}", x, sub)
        return f

    if isinstance(spec, Mapping):
        if len(spec) != 1 or next(iter(spec)) not in ("linspace", "logspace", "range"):
            raise fail(gen_expected, Prose("a mapping with keys " + ", ".join(map(str, spec))))
        kind = next(iter(spec))
        args = spec[kind]
        third = "step" if kind == "range" else "n"
        sub = f".{kind}"
        if not isinstance(args, list | tuple) or len(args) != 3:
            raise fail(f"a list [a, b, {third}]", args, sub)
        a = finite(args[0], f"{sub}[0]")
        b = finite(args[1], f"{sub}[1]")
        if kind in ("linspace", "logspace"):
            n = args[2]
            if not is_integer(n) or not 1 <= n <= MAX_AXIS_VALUES:
                raise fail(
                    f"an integer number of values from 1 to {MAX_AXIS_VALUES}", n, sub + "[2]"
                )
            if kind == "logspace" and max(a, b) > 300:
                raise fail("an exponent <= 300 (decades, as numpy.logspace)", max(a, b), sub)
            fn = np.linspace if kind == "linspace" else np.logspace
            return "number", np.asarray(fn(a, b, int(n)), dtype=np.float64)
        step = finite(args[2], f"{sub}[2]")
        span = (b - a) / step if step != 0 else -1.0
        if step == 0 or not span > 0:
            raise fail(
                "a non-empty range (a < b with step > 0, or a > b with step < 0)",
                list(args),
                sub,
            )
        if not math.isfinite(span) or span > MAX_AXIS_VALUES + 1:
            raise fail(
                f"a range of at most {MAX_AXIS_VALUES} values", Prose(f"{span:.3g} values"), sub
            )
        n = math.ceil(span - 1e-9 * max(1.0, span))
        if n > MAX_AXIS_VALUES:
            raise fail(f"a range of at most {MAX_AXIS_VALUES} values", Prose(f"{n} values"), sub)
        vals = a + step * np.arange(n, dtype=np.float64)
        return "number", _round_range(vals, max(abs(a), abs(b), abs(step)))
    if not isinstance(spec, list | tuple) or not spec:
        raise fail(gen_expected, spec)
    if len(spec) > MAX_AXIS_VALUES:
        raise fail(f"at most {MAX_AXIS_VALUES} values", Prose(f"{len(spec)} values"))
    if any(isinstance(v, str) for v in spec):
        for i, v in enumerate(spec):
            if isinstance(v, str):
                if not v:
                    raise fail("a non-empty text value", v, f"[{i}]")
                continue
            if isinstance(v, bool) or not is_real(v):
                raise fail("text or numbers (values of a text leaf)", v, f"[{i}]")
            finite(v, f"[{i}]")
        vals = np.empty(len(spec), dtype=object)
        vals[:] = [v if isinstance(v, str) else float(v) for v in spec]
        return "text", vals
    if any(isinstance(v, list | tuple) for v in spec):
        k = None
        for i, v in enumerate(spec):
            if not isinstance(v, list | tuple) or not v:
                raise fail(
                    "vectors (non-empty lists of numbers) like the other values", v, f"[{i}]"
                )
            if k is None:
                k = len(v)
            elif len(v) != k:
                raise fail(f"a vector of {k} numbers like the first value", v, f"[{i}]")
            for c, x in enumerate(v):
                finite(x, f"[{i}][{c}]")
        assert k is not None  # spec is not empty
        return "vector", np.asarray(spec, dtype=np.float64).reshape(len(spec), k)
    for i, v in enumerate(spec):
        finite(v, f"[{i}]")
    return "number", np.asarray([float(v) for v in spec], dtype=np.float64)


_RESERVED = {
    "architecture": "a key path other than architecture (use compare: [acts, vacts])",
}


def _make_axis(
    key: Any, spec: Any, system: dict, source: str
) -> tuple[str, str, tuple[str, ...], str, NDArray, bool]:
    where = format_path(("sweep", key))
    if not isinstance(key, str):
        raise StudyError(source, where, "a key path like cables[*].inclination", key)
    try:
        canonical = format_path(parse_path(key, source=source))
    except ConfigError as err:
        raise _study_error(err, source, where) from None
    try:
        targets = tuple(expand_path(system, key, source=source))
    except ConfigError as err:
        raise StudyError(
            source,
            where,
            f"a key path of the system config ({err.path or '<root>'}: {err.expected})",
            err.got,
        ) from None
    if canonical in _RESERVED:
        raise StudyError(source, where, _RESERVED[canonical], Prose(key))
    kind, values = _parse_spec(spec, source, where)
    grouped = kind == "text"
    for t in targets:
        base = get_path(system, t)
        if isinstance(base, Mapping) or (
            isinstance(base, list) and (not base or not all(is_real(x) for x in base))
        ):
            raise StudyError(
                source,
                where,
                f"a key path to a number, vector or text leaf ({t} is a "
                + ("mapping" if isinstance(base, Mapping) else "list of non-numbers")
                + ")",
                Prose(key),
            )
        if isinstance(base, list):
            if kind != "vector" or values.shape[1] != len(base):
                raise StudyError(
                    source,
                    where,
                    f"vectors of {len(base)} numbers ({t} is a vector leaf; "
                    f"sweep one component with {t}[i])",
                    spec if not isinstance(spec, Mapping) else Prose("a generated range"),
                )
        elif kind == "vector":
            raise StudyError(
                source, where, f"single values ({t} is not a vector leaf)", values[0].tolist()
            )
        elif isinstance(base, str | bool):
            grouped = True
    if grouped and kind == "number":  # numbers for a leaf that is text in the config (yaw)
        obj = np.empty(values.shape[0], dtype=object)
        obj[:] = [float(v) for v in values]
        values, kind = obj, "text"
    return canonical, where, targets, kind, values, grouped


# --------------------------------------------------------------------------------------
# the study
# --------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class Study:
    """A validated study (see the module docstring).

    Attributes
    ----------
    name, description : str
    source : str
        The study file as given (used in error messages).
    path : Path
        The study file, absolute.
    system_path : Path
        The system config file, absolute.
    system : dict
        The validated system config after the study's ``set`` overrides.
    set : dict
        The fixed overrides as written.
    axes : tuple of Axis
        In ``sweep`` order.
    zip : tuple of tuple of str
        The zip groups (axis keys as written).
    compare : tuple of str
        Architectures evaluated on the grid, in results order.
    metrics : tuple of str
    plots, designs : tuple of dict
        As written (``hue`` normalised to a list or None).
    chunk_size : int or None
        The study's own chunk size (None: the runner's default).
    shape : tuple of int
        Length of each grid dimension.
    sha256 : str
        Of the study file's bytes.
    raw : dict
        The study document as loaded.
    """

    name: str
    description: str
    source: str
    path: Path
    system_path: Path
    system: dict
    set: dict
    axes: tuple[Axis, ...]
    zip: tuple[tuple[str, ...], ...]
    compare: tuple[str, ...]
    metrics: tuple[str, ...]
    plots: tuple[dict, ...]
    designs: tuple[dict, ...]
    chunk_size: int | None
    shape: tuple[int, ...]
    sha256: str
    raw: dict = field(repr=False)
    #: ``constraints`` of the study (designs that break one are ``excluded``)
    constraints: tuple[Constraint, ...] = ()

    # -- grid ------------------------------------------------------------------------
    @property
    def size(self) -> int:
        """Number of design points (1 for a study without sweep axes)."""
        return int(math.prod(self.shape))

    @property
    def columns(self) -> tuple[str, ...]:
        """Results column names of the sweep axes, in order."""
        return tuple(c for a in self.axes for c in a.columns)

    @property
    def grouped_axes(self) -> tuple[Axis, ...]:
        """Axes the runner groups by (text values: one structure per batch)."""
        return tuple(a for a in self.axes if a.grouped)

    def axis(self, key: str) -> Axis:
        """The axis named ``key`` (as written or in canonical form); KeyError if none."""
        for a in self.axes:
            if key in (a.key, a.path):
                return a
        try:
            canonical = format_path(parse_path(key))
        except (ConfigError, TypeError):
            raise KeyError(key) from None
        for a in self.axes:
            if a.path == canonical:
                return a
        raise KeyError(key)

    def _check_slice(self, start: int, stop: int) -> None:
        if not (0 <= start <= stop <= self.size):
            raise ValueError(f"grid slice [{start}, {stop}) outside [0, {self.size})")

    def dimension_indices(self, start: int, stop: int) -> tuple[NDArray[np.int64], ...]:
        """Index along every grid dimension of points ``start..stop-1``."""
        self._check_slice(start, stop)
        flat = np.arange(start, stop, dtype=np.int64)
        if not self.shape:
            return ()
        return tuple(
            np.asarray(i, dtype=np.int64) for i in np.unravel_index(flat, self.shape, order="C")
        )

    def grid_indices(self, start: int, stop: int) -> dict[str, NDArray[np.int64]]:
        """Per-axis value index of points ``start..stop-1`` ({axis key: int64 array})."""
        dims = self.dimension_indices(start, stop)
        return {a.key: dims[a.dim] for a in self.axes}

    def overrides(self, start: int, stop: int) -> dict[str, NDArray]:
        """Per-design override values of points ``start..stop-1``: {sweep key as written:
        values}, shape (n,) (float64, or object for text axes) or (n, k) for vector leaves."""
        idx = self.grid_indices(start, stop)
        return {a.key: a.values[idx[a.key]] for a in self.axes}

    def sweep_columns(self, start: int, stop: int) -> dict[str, NDArray]:
        """Results columns of the sweep axes for points ``start..stop-1`` (vector leaves split
        into ``key[0]``, ``key[1]``, ...; text axes as str objects)."""
        idx = self.grid_indices(start, stop)
        out: dict[str, NDArray] = {}
        for a in self.axes:
            v = a.values[idx[a.key]]
            if a.kind == "vector":
                for c, name in enumerate(a.columns):
                    out[name] = np.ascontiguousarray(v[:, c])
            elif a.kind == "text":
                text = np.array([str(x) for x in a.values], dtype=object)
                out[a.key] = text[idx[a.key]]
            else:
                out[a.key] = v
        return out

    def point_values(self, point: int) -> dict[str, Any]:
        """{axis key: plain value} of design point ``point``."""
        idx = self.grid_indices(point, point + 1)
        return {a.key: a.value(int(idx[a.key][0])) for a in self.axes}

    def point_of(self, dims: tuple[int, ...]) -> int:
        """Flat index of a point given its index along every dimension."""
        if not self.shape:
            return 0
        return int(np.ravel_multi_index(tuple(int(d) for d in dims), self.shape))

    def nearest_point(self, at: Mapping[str, Any]) -> int:
        """The grid point nearest to ``at`` ({axis key: value}) on the named axes, every other
        dimension at its first value (text values must match exactly)."""
        dims = [0] * len(self.shape)
        by_dim: dict[int, list[tuple[Axis, Any]]] = {}
        for key, value in at.items():
            a = self.axis(key)
            by_dim.setdefault(a.dim, []).append((a, value))
        for d, items in by_dim.items():
            cost = np.zeros(self.shape[d])
            for a, value in items:
                cost = cost + _axis_distance(a, value)
            dims[d] = int(np.argmin(cost))
        return self.point_of(tuple(dims))

    # -- documents -------------------------------------------------------------------
    def resolved(self) -> dict:
        """The study as a document with the system path made absolute and defaults filled
        (what the run directory's ``study.yaml`` holds; :func:`load_study` accepts it)."""
        out = dict(self.raw)
        out["name"] = self.name
        out["description"] = self.description
        out["system"] = str(self.system_path)
        out["set"] = dict(self.set)
        out["sweep"] = {a.key: a.spec for a in self.axes}
        out["zip"] = [list(g) for g in self.zip]
        out["compare"] = list(self.compare)
        out["metrics"] = list(self.metrics)
        if self.chunk_size is not None:
            out["chunk_size"] = self.chunk_size
        out["designs"] = [dict(d) for d in self.designs]
        out["plots"] = [dict(p) for p in self.raw.get("plots", [])]
        order = [
            "name",
            "description",
            "system",
            "set",
            "sweep",
            "zip",
            "compare",
            "metrics",
            "chunk_size",
            "constraints",
            "optimize",
            "designs",
            "plots",
        ]
        return {k: out[k] for k in order if k in out}


def _axis_distance(a: Axis, value: Any) -> NDArray[np.float64]:
    if a.kind == "text":
        return np.where([str(v) == str(value) for v in a.values], 0.0, np.inf)
    vals = a.values.reshape(a.n, -1)
    target = np.asarray(value, dtype=np.float64).reshape(1, -1)
    span = vals.max(axis=0) - vals.min(axis=0)
    span = np.where(span > 0, span, 1.0)
    return (((vals - target) / span) ** 2).sum(axis=1)


# --------------------------------------------------------------------------------------
# loading
# --------------------------------------------------------------------------------------
def _check_value_for(a: Axis, value: Any, source: str, where: str) -> None:
    """A design's ``at`` value must fit the axis' kind."""
    if a.kind == "text":
        if not any(str(v) == str(value) for v in a.values):
            raise StudyError(
                source,
                where,
                "one of the axis' values " + ", ".join(str(v) for v in a.values[:8]),
                value,
            )
        return
    if a.kind == "vector":
        k = a.values.shape[1]
        if (
            not isinstance(value, list | tuple)
            or len(value) != k
            or not all(is_real(x) and math.isfinite(float(x)) for x in value)
        ):
            raise StudyError(source, where, f"a vector of {k} finite numbers", value)
        return
    if not is_real(value) or not math.isfinite(float(value)):
        raise StudyError(source, where, "a finite number", value)


def _axis_key_lookup(axes: list[Axis], key: Any) -> Axis | None:
    if not isinstance(key, str):
        return None
    for a in axes:
        if key in (a.key, a.path):
            return a
    try:
        canonical = format_path(parse_path(key))
    except ConfigError:
        return None
    for a in axes:
        if a.path == canonical:
            return a
    return None


def _check_metric(
    name: str, metrics: tuple[str, ...], system: dict, source: str, where: str
) -> None:
    parsed = metric_base(name)
    if parsed is None:
        raise StudyError(
            source,
            where,
            "a metric column name (capacity_margin, tension_max[0], limit_hi[0], "
            "thrust_window_max[0], manipulability, reciprocal_manipulability, "
            "wrench_volume, feasible, ...)",
            name,
        )
    base, index = parsed
    needs = _METRIC_BASES[base]
    if needs is not None and needs not in metrics:
        raise StudyError(
            source,
            where,
            f"a recorded metric (add {needs} to metrics: {', '.join(metrics)})",
            name,
        )
    if index is not None:
        if base in _CABLE_BASES:
            n, what = len(system["cables"]), "cable"
        elif base in _QUAD_BASES:
            n, what = len(system["quadrotors"]), "multirotor"
        else:
            raise StudyError(source, where, f"{base} without an index", name)
        if index >= n:
            raise StudyError(source, where, f"a {what} index from 0 to {n - 1}", name)


def _one_of(keys: list[str]) -> str:
    return "a sweep axis (one of " + ", ".join(keys) + ")" if keys else "a sweep axis (none)"


def load_system_and_set(raw: dict, source: str, study_path: Path) -> tuple[Path, dict, dict]:
    """The study's ``system`` file (resolved against the study's folder) with its ``set``
    overrides applied: ``(system file, system, set)``; errors name the study file and key
    (`vacts run`, `vacts optimize` and `vacts simulate` studies share it)."""
    sys_file = Path(raw["system"]).expanduser()
    if not sys_file.is_absolute():
        sys_file = study_path.parent / sys_file
    sys_file = Path(os.path.normpath(sys_file))
    try:
        system = load_system(sys_file)
    except ConfigError as err:
        if err.path == "<file>":
            raise StudyError(
                source,
                "system",
                f"an existing, readable system config file (resolved to {sys_file}: "
                f"{err.expected})",
                raw["system"],
            ) from None
        raise
    fixed = dict(raw.get("set") or {})
    for key in fixed:
        where = format_path(("set", key))
        if not isinstance(key, str):
            raise StudyError(source, where, "a key path like cables[*].inclination", key)
        try:
            parse_path(key, source=source)
        except ConfigError as err:
            raise _study_error(err, source, where) from None
    if fixed:
        try:
            system = override_system(system, fixed, source=source, label="set")
        except ConfigError as err:
            raise _study_error(err, err.source, err.path) from None
    return sys_file, system, fixed


def _build_axes(
    raw: dict, system: dict, source: str
) -> tuple[list[Axis], tuple[tuple[str, ...], ...], tuple[int, ...]]:
    sweep = raw.get("sweep") or {}
    parsed = [(key, spec, *_make_axis(key, spec, system, source)) for key, spec in sweep.items()]
    seen: dict[str, str] = {}
    for key, _, _, where, targets, *_ in parsed:
        for t in targets:
            for other_t, other_key in seen.items():
                if t == other_t or t.startswith(other_t + "[") or other_t.startswith(t + "["):
                    raise StudyError(
                        source,
                        where,
                        f"an axis that sets other parameters than axis {other_key!r} "
                        f"(both set {t})",
                        Prose(key),
                    )
        for t in targets:
            seen[t] = key
    keys = [p[0] for p in parsed]
    lengths = {p[0]: p[6].shape[0] for p in parsed}
    canon = {p[2]: p[0] for p in parsed}

    group_of: dict[str, int] = {}
    groups: list[tuple[str, ...]] = []
    for g, group in enumerate(raw.get("zip") or []):
        members = []
        for j, name in enumerate(group):
            where = f"zip[{g}][{j}]"
            k = name if name in lengths else None
            if k is None:
                try:
                    k = canon.get(format_path(parse_path(name)))
                except ConfigError:
                    k = None
            if k is None:
                raise StudyError(source, where, _one_of(keys), name)
            if k in group_of:
                raise StudyError(
                    source,
                    where,
                    f"an axis in one zip group only (it is in zip[{group_of[k]}])",
                    name,
                )
            group_of[k] = g
            members.append(k)
        if len({lengths[k] for k in members}) != 1:
            text = ", ".join(f"{k}: {lengths[k]}" for k in members)
            raise StudyError(source, f"zip[{g}]", "axes of equal length", Prose(f"lengths {text}"))
        groups.append(tuple(members))

    dim_of: dict[str, int] = {}
    shape: list[int] = []
    group_dim: dict[int, int] = {}
    for k in keys:
        if k in group_of and group_of[k] in group_dim:
            dim_of[k] = group_dim[group_of[k]]
            continue
        if k in group_of:
            group_dim[group_of[k]] = len(shape)
        dim_of[k] = len(shape)
        shape.append(lengths[k])
    size = math.prod(shape)
    if size > MAX_POINTS:
        raise StudyError(
            source,
            "sweep",
            f"a grid of at most {MAX_POINTS:.0e} design points",
            Prose(f"{size:.3e}"),
        )
    axes = []
    for key, spec, canonical, _, targets, kind, values, grouped in parsed:
        values.setflags(write=False)
        axes.append(Axis(key, canonical, targets, kind, values, grouped, dim_of[key], spec))
    return axes, tuple(groups), tuple(int(n) for n in shape)


def _build_designs(raw: dict, axes: list[Axis], source: str) -> list[dict]:
    keys = [a.key for a in axes]
    designs = []
    labels: set[str] = set()
    for i, d in enumerate(raw.get("designs") or []):
        where = f"designs[{i}]"
        if ("select" in d) == ("at" in d):
            raise StudyError(
                source,
                where,
                "exactly one of select: best or at: {AXIS: VALUE, ...}",
                Prose("both" if "select" in d else "neither"),
            )
        if d["label"] in labels:
            raise StudyError(source, f"{where}.label", "a label no other design has", d["label"])
        labels.add(d["label"])
        for key, value in (d.get("at") or {}).items():
            w = format_path(("designs", i, "at", key))
            a = _axis_key_lookup(axes, key)
            if a is None:
                raise StudyError(source, w, _one_of(keys), key)
            _check_value_for(a, value, source, w)
        designs.append(dict(d))
    return designs


_PLOT_NEEDS = {"line": ("x", "y"), "heatmap": ("x", "y", "z"), "spaces": ("design",)}


def _build_plots(
    raw: dict,
    axes: list[Axis],
    designs: list[dict],
    compare: tuple[str, ...],
    metrics: tuple[str, ...],
    system: dict,
    source: str,
) -> list[dict]:
    keys = [a.key for a in axes]
    labels = [d["label"] for d in designs]

    def need_axis(value: Any, where: str, allow_arch: bool = False) -> None:
        if allow_arch and value == "architecture":
            return
        if _axis_key_lookup(axes, value) is None:
            raise StudyError(source, where, _one_of(keys + (["architecture"] * allow_arch)), value)

    plots = []
    for i, p in enumerate(raw.get("plots") or []):
        where = f"plots[{i}]"
        p = dict(p)
        kind = p["type"]
        needs = _PLOT_NEEDS[kind]
        for k in needs:
            if k not in p:
                raise StudyError(
                    source,
                    where,
                    f"key {k!r} (a {kind} plot needs {', '.join(needs)})",
                    None,
                    show_got=False,
                )
        if kind in ("line", "heatmap"):
            need_axis(p["x"], f"{where}.x")
        if kind == "line":
            if _axis_key_lookup(axes, p["y"]) is None:
                _check_metric(p["y"], metrics, system, source, f"{where}.y")
            hue = p.get("hue")
            listed = isinstance(hue, list | tuple)
            hue = [hue] if isinstance(hue, str) else list(hue or [])
            for j, h in enumerate(hue):
                need_axis(h, f"{where}.hue" + (f"[{j}]" if listed else ""), allow_arch=True)
            p["hue"] = hue or None
        if kind == "heatmap":
            need_axis(p["y"], f"{where}.y")
            _check_metric(p["z"], metrics, system, source, f"{where}.z")
            arch = p.get("architecture")
            if arch is not None and arch not in compare:
                raise StudyError(
                    source,
                    f"{where}.architecture",
                    "an architecture of compare (" + ", ".join(compare) + ")",
                    arch,
                )
        if kind in ("line", "heatmap"):
            _check_reduction(p, axes, raw.get("zip") or [], source, where)
        elif any(k in p for k in ("reduce", "at", "list")):
            extra = next(k for k in ("reduce", "at", "list") if k in p)
            raise StudyError(source, f"{where}.{extra}", "no reduction on a spaces plot", p[extra])
        if kind == "spaces" and p["design"] not in labels:
            raise StudyError(
                source,
                f"{where}.design",
                "a label of designs (" + (", ".join(labels) or "none defined") + ")",
                p["design"],
            )
        plots.append(p)
    return plots


def _check_reduction(p: dict, axes: list[Axis], zips: list, source: str, where: str) -> None:
    """``reduce: slice`` needs ``at`` with a value of every hidden axis (the sweep axes the
    plot does not show, other than those zipped with a shown one); ``at`` only with slice."""
    reduce = p.get("reduce")
    at = p.get("at")
    if at is not None and reduce != "slice":
        raise StudyError(source, f"{where}.at", "no 'at' unless reduce: slice", at)
    if reduce != "slice":
        return
    shown = [p["x"], *([p["y"]] if p["type"] == "heatmap" else []), *(p.get("hue") or [])]
    shown_axes = [a for a in (_axis_key_lookup(axes, k) for k in shown) if a is not None]
    dims = {a.dim for a in shown_axes}
    hidden = [a for a in axes if a not in shown_axes and a.dim not in dims]
    given: dict[str, Any] = {}
    for key, value in (at or {}).items():
        a = _axis_key_lookup(axes, key)
        if a is None:
            raise StudyError(source, f"{where}.at", _one_of([x.key for x in axes]), key)
        if a not in hidden:
            raise StudyError(
                source,
                f"{where}.at.{key}",
                "an axis the plot does not show (" + ", ".join(x.key for x in hidden) + ")",
                key,
            )
        _check_value_for(a, value, source, f"{where}.at.{key}")
        given[a.key] = value
    missing = [a.key for a in hidden if a.key not in given]
    if missing:
        raise StudyError(
            source,
            f"{where}.at",
            "a value of every axis the plot does not show (missing: " + ", ".join(missing) + ")",
            at,
        )


def load_study(path: str | os.PathLike) -> Study:
    """Load and validate a study file (see the module docstring).

    Raises
    ------
    StudyError
        One line ``STUDY_FILE: key.path: expected X, got Y`` for any problem of the study
        itself, including sweep values the system refuses (checked here, before any
        computation, by building small systems from each axis' values).
    ConfigError
        When the system config the study names is itself invalid (the message names it).
    """
    from ..model.system import build_system  # local: keeps `import vacts_design.study.spec` light

    source = one_line(os.fspath(path)) if isinstance(path, str | os.PathLike) else repr(path)
    try:
        raw = load_yaml(path)
    except ConfigError as err:
        raise _study_error(err, err.source, err.path) from None
    if not isinstance(raw, Mapping):
        raise StudyError(source, "<root>", "a mapping (a study document)", raw)
    problem = _schema_error(raw, source)
    if problem is not None:
        raise problem
    raw = dict(raw)
    study_path = Path(path).resolve()
    sys_file, system, fixed = load_system_and_set(raw, source, study_path)
    axes, groups, shape = _build_axes(raw, system, source)
    compare = tuple(raw.get("compare") or (system["architecture"],))
    metrics = tuple(raw.get("metrics") or DEFAULT_METRICS)
    constraints = _build_constraints(raw, system, source)
    needed = [metric_group(c.metric) for c in constraints]
    if system.get("environment") is not None:
        needed.append("geometry")  # fits is a constraint of every design (SPEC §5)
    metrics += tuple(dict.fromkeys(g for g in needed if g is not None and g not in metrics))
    designs = _build_designs(raw, axes, source)
    plots = _build_plots(raw, axes, designs, compare, metrics, system, source)
    study = Study(
        name=raw["name"],
        description=raw.get("description", ""),
        source=source,
        path=study_path,
        system_path=sys_file,
        system=system,
        set=fixed,
        axes=tuple(axes),
        zip=groups,
        compare=compare,
        metrics=metrics,
        plots=tuple(plots),
        designs=tuple(designs),
        chunk_size=None if raw.get("chunk_size") is None else int(raw["chunk_size"]),
        shape=shape,
        sha256=hashlib.sha256(Path(path).read_bytes()).hexdigest(),
        raw=raw,
        constraints=constraints,
    )
    _check_values(study, build_system)
    _check_walls(study)
    return study


def _check_walls(study: Study) -> None:
    """Walls whose two sides are swept by two axes keep lower < upper at every grid point
    (one swept side against the config's other, or both sides in one vector axis, is
    :func:`_check_values`' check): the two sides over the grid dimensions they move along,
    StudyError naming the first point."""
    nd = len(study.shape)
    for ax in "xyz":
        path = f"environment.bounds.{ax}"
        sides: list[NDArray] = []
        movers: list[Axis] = []
        for k in (0, 1):
            side = None
            for a in study.axes:
                if a.kind != "text" and f"{path}[{k}]" in a.targets:
                    dims = [1] * nd
                    dims[a.dim] = a.n
                    side = np.asarray(a.values, dtype=float).reshape(dims)
                    movers.append(a)
            if side is None:
                break
            sides.append(side)
        if len(sides) < 2 or movers[0] is movers[1]:
            continue
        lo, hi = np.broadcast_arrays(*sides)
        bad = np.argwhere(~(lo < hi))
        if not len(bad):
            continue
        at = tuple(int(i) for i in bad[0])
        where = point_text({a.key: a.value(at[a.dim]) for a in movers})
        raise StudyError(
            study.source,
            where,
            f"walls with lower < upper at every grid point ({path})",
            [float(lo[at]), float(hi[at])],
        )


def point_text(values: Mapping[str, Any]) -> str:
    """A grid point in an error message's key path: ``sweep (key=value, ...)``, numbers
    as ``%g``."""
    return (
        "sweep ("
        + ", ".join(f"{k}={float(v):g}" if is_real(v) else f"{k}={v}" for k, v in values.items())
        + ")"
    )


def refused_values(err: ConfigError, source: str, where: str) -> StudyError:
    """The StudyError of sweep values the system refuses (``err``: its ConfigError)."""
    return StudyError(
        source,
        where,
        f"values the system accepts ({err.path or '<root>'}: {err.expected})",
        err.got,
    )


def _build_constraints(raw: dict, system: dict, source: str) -> tuple[Constraint, ...]:
    """``constraints: [{metric: NAME, ge|le|eq: VALUE}, ...]`` (ge/le on numbers, eq on the
    true-or-false metrics fits and feasible)."""
    return tuple(
        parse_constraint(c, system, source, f"constraints[{i}]")
        for i, c in enumerate(raw.get("constraints") or [])
    )


#: Metric names a constraint or an objective may use, for error messages.
CONSTRAINT_METRICS_TEXT = (
    "a metric (capacity_margin, tension_min[i], tension_max[i], thrust_window_min[j], "
    "thrust_window_max[j], thrust[j], manipulability, reciprocal_manipulability, "
    "wrench_volume, feasible, " + ", ".join(GEOMETRY_METRICS) + ")"
)


def check_metric_name(name: Any, system: dict, source: str, where: str) -> str:
    """A numeric or boolean metric name a constraint or objective can use (its index in
    range); StudyError naming ``where`` otherwise.  Returns the name."""
    try:
        group = metric_group(name) if isinstance(name, str) else None
    except KeyError:
        group = None
    parsed = metric_base(name) if isinstance(name, str) else None
    if parsed is None or (group is None and parsed[0] != "feasible"):
        raise StudyError(source, where, CONSTRAINT_METRICS_TEXT, name)
    base, index = parsed
    if base in _CABLE_BASES or base in _QUAD_BASES:
        n = len(system["cables"]) if base in _CABLE_BASES else len(system["quadrotors"])
        what = "cable" if base in _CABLE_BASES else "multirotor"
        if index is None or index >= n:
            raise StudyError(
                source, where, f"{base}[i] with a {what} index from 0 to {n - 1}", name
            )
    elif index is not None:
        raise StudyError(source, where, f"{base} without an index", name)
    return name.strip()


def parse_constraint(c: Any, system: dict, source: str, where: str) -> Constraint:
    """One constraint ``{metric: NAME, ge|le|eq: VALUE}`` (already schema-checked as a mapping
    with known keys)."""
    metric = check_metric_name(c.get("metric"), system, source, f"{where}.metric")
    ops = [k for k in ("ge", "le", "eq") if k in c]
    if len(ops) != 1:
        raise StudyError(
            source,
            where,
            "exactly one of ge, le, eq",
            Prose(", ".join(ops) if ops else "none"),
        )
    op = ops[0]
    value = c[op]
    base = metric_base(metric)
    boolean = base is not None and base[0] in BOOLEAN_METRICS
    if op == "eq":
        if not boolean:
            raise StudyError(
                source,
                f"{where}.eq",
                f"ge or le ({metric} is a number; eq applies to "
                + ", ".join(BOOLEAN_METRICS)
                + ")",
                value,
            )
        if not isinstance(value, bool):
            raise StudyError(source, f"{where}.eq", "true or false", value)
        return Constraint(metric, op, bool(value))
    if boolean:
        raise StudyError(
            source, f"{where}.{op}", f"eq: true or false ({metric} is true or false)", value
        )
    if not is_real(value) or not math.isfinite(float(value)):
        raise StudyError(source, f"{where}.{op}", "a finite number", value)
    return Constraint(metric, op, float(value))


def _extreme_rows(values: NDArray) -> NDArray[np.intp]:
    v = values.reshape(values.shape[0], -1)
    if v.shape[0] <= 4096:
        return np.arange(v.shape[0])
    rows = np.concatenate([v.argmin(axis=0), v.argmax(axis=0), [0, v.shape[0] - 1]])
    return np.unique(rows)


def _check_values(study: Study, build_system: Any) -> None:
    """Build small systems from every axis' values (numbers: all values, or the extremes of
    long axes; text: each value and each combination) so that a value the system refuses is
    reported, naming the study file and the axis, before anything is computed."""
    source = study.source
    system = study.system
    for arch in study.compare:
        label = f"{source} (system {study.system_path.name}, architecture {arch})"
        try:
            build_system(system, size=1, architecture=arch, source=label)
        except ConfigError as err:
            raise StudyError(
                source,
                "compare",
                f"architectures the system supports ({err})",
                arch,
                show_got=True,
            ) from None
        for a in study.axes:
            where = format_path(("sweep", a.key))
            if a.grouped:
                for v in dict.fromkeys(a.values.tolist()):
                    ov = {a.key: np.array([v], dtype=object)}
                    _build_checked(build_system, system, ov, 1, arch, label, source, where)
            else:
                rows = _extreme_rows(a.values)
                ov = {a.key: a.values[rows]}
                _build_checked(build_system, system, ov, len(rows), arch, label, source, where)
        grouped = study.grouped_axes
        if len(grouped) > 1:
            combos = math.prod(a.n for a in grouped)
            if combos <= _MAX_COMBOS:
                for flat in range(combos):
                    idx = np.unravel_index(flat, tuple(a.n for a in grouped))
                    ov = {
                        a.key: np.array([a.values[int(i)]], dtype=object)
                        for a, i in zip(grouped, idx, strict=True)
                    }
                    where = (
                        "sweep ("
                        + ", ".join(
                            f"{a.key}={a.values[int(i)]}" for a, i in zip(grouped, idx, strict=True)
                        )
                        + ")"
                    )
                    _build_checked(build_system, system, ov, 1, arch, label, source, where)


def _build_checked(build_system, system, ov, size, arch, label, source, where) -> None:
    try:
        build_system(system, ov, size=size, architecture=arch, source=label)
    except ConfigError as err:
        raise refused_values(err, source, where) from None
