"""System config schema: validation and defaults -> a plain normalized ``dict`` (no file access).

Entry points
------------
- :func:`validate_system` ``(data, source='<dict>') -> dict``: validate any Python data.
- :data:`SYSTEM_SCHEMA`: the JSON schema (draft 2020-12, with ``default`` annotations and
  ``x-expected`` texts); cross-field rules it cannot express are checked in Python (see
  :func:`validate_system`).
- Loading a file is :func:`vacts_design.config.loading.load_system`; overrides (``--set``)
  are :func:`vacts_design.config.overrides.override_system`.

Errors are :class:`~vacts_design.base.errors.ConfigError` with one line
``SOURCE: key.path: expected WHAT, got VALUE``.

Error source convention for overrides
-------------------------------------
- A malformed ``--set`` argument (no ``=``, bad path syntax, VALUE not valid YAML) names the
  source ``--set``: ``--set: quadrotors[0].mass: expected a valid YAML value ...``.
- A path that does not exist in the config, or a value the validation refuses, names the
  config *and* the override responsible:
  ``configs/vacts_table2.yaml (after --set quadrotors[0].mass=-1): quadrotors[0].mass:
  expected a number > 0, got -1``. When no single override is responsible (a cross-field rule
  broken by several), all of them are listed: ``FILE (after --set A=1, --set B=2)``.

Normalized dict
---------------
Every key present, numbers as ``float``, indices (``quadrotor``, ``winch``, ``attachment``),
``wind`` and propeller ``spin`` as ``int``, vectors as lists of floats, nothing shared between
sub-trees (no anchor sharing survives). Angles stay in degrees. See :func:`validate_system`.
"""

from __future__ import annotations

import difflib
import math
import numbers
from collections.abc import Callable, Mapping
from typing import Any, cast

import jsonschema
import numpy as np

from ..base.errors import ConfigError, Prose, one_line
from .paths import MAX_DEPTH, format_path, tree_copy

__all__ = [
    "DEFAULT_ENVIRONMENT",
    "DEFAULT_LENGTH_RANGE",
    "MAX_MAGNITUDE",
    "PROPELLER_RADIUS",
    "SYSTEM_SCHEMA",
    "default_environment",
    "first_error",
    "leaf_paths",
    "payload_dimension",
    "validate_system",
    "with_environment",
]

#: Largest absolute value of any number in a config (SI units; guards the model against overflow).
MAX_MAGNITUDE = 1e9


# --------------------------------------------------------------------------------------
# schema
# --------------------------------------------------------------------------------------
def _num(default: Any = None, **kw: Any) -> dict:
    out: dict = {"type": "number", **kw}
    if default is not None:
        out["default"] = default
    return out


def _vec3(default: list | None = None, what: str = "[x, y, z] in m") -> dict:
    out: dict = {
        "type": "array",
        "items": {"type": "number"},
        "minItems": 3,
        "maxItems": 3,
        "x-expected": f"a list of 3 numbers {what}",
    }
    if default is not None:
        out["default"] = default
    return out


#: Cable lengths a winch can pay out when its config does not say (m): the prototype's
#: maneuver of Sec. V spans 1.0-1.4 m; 0.3 m (assumed) keeps the multirotors above the
#: payload, 1.5 m (assumed) is a drum of a few turns.
DEFAULT_LENGTH_RANGE = (0.3, 1.5)
#: Propeller radius (m) added to the arm length when a multirotor's ``radius`` is null: a
#: 0.16 m (6.3 in) propeller, assumed (the paper gives no propeller size); for the Table II
#: arm of 0.17 m the sphere has a radius of 0.25 m.
PROPELLER_RADIUS = 0.08

_WINCH = {
    "type": "object",
    "additionalProperties": False,
    "properties": {
        "mass": _num(0.15, minimum=0, description="winch mass (kg), at the winch-frame origin"),
        "drum_radius": _num(0.02, minimum=0, description="drum radius r_d (m)"),
        # the winch as a velocity servo (used by the maneuver simulator, not by the wrench
        # analysis); defaults: the prototype's FS5106R servo at 6 V (0.16 s/60°, 6 kg·cm)
        "no_load_speed": _num(
            6.545, exclusiveMinimum=0, description="servo no-load speed ω_0 (rad/s)"
        ),
        "time_constant": _num(
            0.03, exclusiveMinimum=0, description="first-order servo speed lag (s), assumed"
        ),
        "drum_inertia": _num(
            1e-4, minimum=0, description="drum + reflected rotor inertia (kg m^2), assumed"
        ),
        "offset": _vec3([0.0, 0.0, 0.0], "[x, y, z] (winch offset in the body frame, m)"),
        "rot_z": _num(0.0, description="winch rotation about the body z axis (deg)"),
        "exit": {"type": "string", "enum": ["drum", "guide"], "default": "drum"},
        "exit_offset": _num(0.02, description="exit point offset along the drum axis (m)"),
        "guide_point": _vec3([0.0, 0.0, -0.064], "[x, y, z] (guide point, body frame, m)"),
        "wind": {"type": "integer", "enum": [1, -1], "default": 1},
        "torque_max": {
            "type": ["number", "null"],
            "exclusiveMinimum": 0,
            "default": 0.5886,
            "x-expected": "a number > 0 (N m), or null for no limit",
        },
        "length_range": {
            "type": "array",
            "items": {"type": "number", "exclusiveMinimum": 0},
            "minItems": 2,
            "maxItems": 2,
            "default": list(DEFAULT_LENGTH_RANGE),
            "x-expected": "[shortest, longest] cable the winch can pay out (m, both > 0)",
            "description": "cable lengths the winch can hold (VACTS only; SPEC §5 fits)",
        },
    },
}

_BOUND = {
    "anyOf": [
        {"type": "null"},
        {
            "type": "array",
            "minItems": 2,
            "maxItems": 2,
            "items": {"type": ["number", "null"]},
        },
    ],
    "default": None,
    "x-expected": "null (unbounded) or [lower, upper] in m (either may be null)",
}

_ENVIRONMENT = {
    "type": ["object", "null"],
    "additionalProperties": False,
    "default": None,
    "x-expected": "null (free space) or a mapping {payload_position, bounds, clearance}",
    "properties": {
        "payload_position": _vec3([0.0, 0.0, 0.0], "[x, y, z] (payload, world frame, m)"),
        "bounds": {
            "type": "object",
            "additionalProperties": False,
            "default": {},
            "x-expected": "a mapping {x: [lo, hi], y: [lo, hi], z: [lo, hi]} (null: unbounded)",
            "properties": {"x": _BOUND, "y": _BOUND, "z": _BOUND},
        },
        "clearance": _num(
            0.1, minimum=0, description="smallest gap between two multirotor spheres (m)"
        ),
    },
}

#: The free space an absent ``environment`` stands for (what ``--set environment.KEY=...``
#: starts from): no walls, the payload at the origin, 0.1 m between multirotor spheres.
DEFAULT_ENVIRONMENT: dict = {
    "payload_position": [0.0, 0.0, 0.0],
    "bounds": {"x": [None, None], "y": [None, None], "z": [None, None]},
    "clearance": 0.1,
}

_PROPELLER = {
    "type": "object",
    "additionalProperties": False,
    "required": ["position", "spin"],
    "properties": {
        "position": _vec3(None, "[x, y, z] (propeller position, body frame, m)"),
        "spin": {"type": "integer", "enum": [1, -1]},
    },
}

_QUADROTOR = {
    "type": "object",
    "additionalProperties": False,
    "required": ["mass", "thrust_max"],
    "properties": {
        "mass": _num(exclusiveMinimum=0, description="multirotor mass m_q (kg)"),
        "com": _vec3([0.0, 0.0, 0.0], "[x, y, z] (centre of mass, body frame, m)"),
        "layout": {"type": "string", "enum": ["plus", "x", "custom"], "default": "plus"},
        "arm_length": _num(0.17, exclusiveMinimum=0, description="arm length (m)"),
        "kf": _num(
            3.55e-6, exclusiveMinimum=0, description="thrust coefficient k_f, f = k_f ω² (N s^2)"
        ),
        "km": _num(5.4e-8, exclusiveMinimum=0, description="drag-moment coefficient k_m (N m s^2)"),
        "thrust_min": _num(0.0, minimum=0, description="per propeller (N)"),
        "thrust_max": _num(exclusiveMinimum=0, description="per propeller (N)"),
        # principal moments of inertia of multirotor + winches about their centre of mass,
        # body axes (maneuver simulator only); assumed for a 1.2 kg quadrotor with 0.17 m arms
        "inertia": {
            "type": "array",
            "items": {"type": "number", "exclusiveMinimum": 0},
            "minItems": 3,
            "maxItems": 3,
            "default": [0.01, 0.01, 0.018],
            "x-expected": "a list of 3 numbers > 0 [Ixx, Iyy, Izz] (kg m^2, body axes)",
        },
        "yaw": {
            "anyOf": [
                {"type": "string", "enum": ["radial", "optimal"]},
                {"type": "number"},
            ],
            "default": "radial",
            "x-expected": "radial, optimal or a heading in degrees",
        },
        "winches": {"type": "array", "items": _WINCH, "default": []},
        "radius": {
            "type": ["number", "null"],
            "minimum": 0,
            "default": None,
            "x-expected": "a number >= 0 (m), or null: arm_length + 0.08 m",
            "description": "sphere enclosing the multirotor and its propellers, centred on "
            "the frame origin (SPEC §5); null: the arm length plus PROPELLER_RADIUS",
        },
        "propellers": {
            "type": ["array", "null"],
            "items": _PROPELLER,
            "default": None,
            "x-expected": "a list of propellers {position: [x, y, z], spin: 1 or -1}",
        },
    },
    "if": {"properties": {"layout": {"const": "custom"}}, "required": ["layout"]},
    "then": {
        "required": ["propellers"],
        "x-required": {"propellers": "key 'propellers' (layout custom needs >= 3 propellers)"},
        "properties": {
            "propellers": {
                "type": "array",
                "minItems": 3,
                "x-expected": "a list of at least 3 propellers"
                " {position: [x, y, z], spin: 1 or -1}",
            }
        },
    },
    "else": {
        "properties": {
            "propellers": {
                "type": "null",
                "x-expected": "no propellers (or null) unless layout is custom",
            }
        }
    },
}

_POINT_MASS = {
    "additionalProperties": False,
    "x-keys-hint": "a point_mass payload has only type and mass",
    "properties": {
        "type": {"const": "point_mass", "default": "point_mass"},
        "mass": _num(minimum=0, description="payload mass (kg)"),
    },
}

_RIGID_BODY = {
    "additionalProperties": False,
    "required": ["inertia", "attachments"],
    "properties": {
        "type": {"const": "rigid_body"},
        "mass": _num(minimum=0, description="payload mass (kg)"),
        "com": _vec3([0.0, 0.0, 0.0], "[x, y, z] (centre of mass, payload frame, m)"),
        "inertia": {
            "type": "array",
            "minItems": 3,
            "maxItems": 3,
            "items": {
                "type": "array",
                "minItems": 3,
                "maxItems": 3,
                "items": {"type": "number"},
                "x-expected": "a row of 3 numbers",
            },
            "x-expected": "a 3x3 inertia matrix (3 rows of 3 numbers, kg m^2, about the COM)",
        },
        "orientation": _vec3([0.0, 0.0, 0.0], "[roll, pitch, yaw] in degrees"),
        "attachments": {
            "type": "array",
            "minItems": 1,
            "items": _vec3(None, "[x, y, z] (attachment point, payload frame, m)"),
            "x-expected": "a non-empty list of attachment points [x, y, z]",
        },
    },
}

_PAYLOAD = {
    "type": "object",
    "required": ["mass"],
    "properties": {
        "type": {"type": "string", "enum": ["point_mass", "rigid_body"], "default": "point_mass"}
    },
    "if": {"properties": {"type": {"const": "rigid_body"}}, "required": ["type"]},
    "then": _RIGID_BODY,
    "else": _POINT_MASS,
}

_CABLE = {
    "type": "object",
    "additionalProperties": False,
    "required": ["quadrotor", "azimuth", "inclination"],
    "properties": {
        "quadrotor": {"type": "integer", "minimum": 0},
        "winch": {
            "type": ["integer", "null"],
            "minimum": 0,
            "default": 0,
            "x-expected": "an index >= 0 of a winch of the cable's quadrotor",
            "description": "default 0; null (the default when the quadrotor has no winches) "
            "only for architecture acts",
        },
        "azimuth": _num(description="phi (deg)"),
        "inclination": _num(minimum=0, maximum=180, description="theta from the vertical (deg)"),
        "length": _num(1.0, exclusiveMinimum=0, description="cable length (m)"),
        "attachment": {"type": "integer", "minimum": 0, "default": 0},
    },
}

_EXTERNAL_WRENCH = {
    "anyOf": [
        {"type": "null"},
        {
            "type": "array",
            "minItems": 1,
            "items": {"type": "array", "minItems": 2, "items": {"type": "number"}},
        },
    ],
    "default": None,
    "x-expected": "null, a box [[lo, hi], ...] (one row per wrench component) "
    "or a non-empty list of wrench vectors",
}

#: JSON schema (draft 2020-12) of a system config. ``default`` annotations are the defaults
#: :func:`validate_system` fills in; ``x-expected`` keys give the error texts.
SYSTEM_SCHEMA: dict = {
    "$schema": "https://json-schema.org/draft/2020-12/schema",
    "title": "vacts_design system config",
    "type": "object",
    "additionalProperties": False,
    "required": ["payload", "quadrotors", "cables"],
    "properties": {
        "architecture": {"type": "string", "enum": ["vacts", "acts"], "default": "vacts"},
        "gravity": _num(9.81, exclusiveMinimum=0, description="m/s^2"),
        "payload": _PAYLOAD,
        "tension_min": _num(0.0, minimum=0, description="N"),
        "quadrotors": {
            "type": "array",
            "minItems": 1,
            "items": _QUADROTOR,
            "x-expected": "a non-empty list of quadrotors",
        },
        "cables": {
            "type": "array",
            "minItems": 1,
            "items": _CABLE,
            "x-expected": "a non-empty list of cables",
        },
        "task": {
            "type": "object",
            "additionalProperties": False,
            "properties": {"external_wrench": _EXTERNAL_WRENCH},
            "default": {"external_wrench": None},
        },
        "moment_scale": _num(1.0, exclusiveMinimum=0, description="m"),
        "environment": _ENVIRONMENT,
    },
}


def is_real(x: object) -> bool:
    return isinstance(x, numbers.Real) and not isinstance(x, bool)


def is_integer(x: object) -> bool:
    if isinstance(x, bool):
        return False
    if isinstance(x, numbers.Integral):
        return True
    return isinstance(x, numbers.Real) and math.isfinite(float(x)) and float(x).is_integer()


_TYPE_CHECKER = jsonschema.Draft202012Validator.TYPE_CHECKER.redefine_many(
    {
        "array": lambda _c, x: isinstance(x, (list, tuple)),
        "object": lambda _c, x: isinstance(x, Mapping),
        "number": lambda _c, x: is_real(x),
        "integer": lambda _c, x: is_integer(x),
    }
)
_Validator = jsonschema.validators.extend(
    jsonschema.Draft202012Validator, type_checker=_TYPE_CHECKER
)


def schema_validator(schema: Mapping) -> jsonschema.protocols.Validator:
    """A JSON-schema validator with this package's types: booleans are not numbers, 1.0 is
    an integer, tuples are arrays (shared by system configs and study files)."""
    return _Validator(schema)


_VALIDATOR = schema_validator(SYSTEM_SCHEMA)


# --------------------------------------------------------------------------------------
# error texts
# --------------------------------------------------------------------------------------
def _lit(v: object) -> str:
    return str(v) if isinstance(v, str) else repr(v)


def _g(v: float) -> str:
    return f"{v:g}" if isinstance(v, float) else str(v)


def _describe(schema: Mapping) -> str:
    if "x-expected" in schema:
        return schema["x-expected"]
    if "const" in schema:
        return _lit(schema["const"])
    if "enum" in schema:
        return "one of " + ", ".join(_lit(v) for v in schema["enum"])
    types = schema.get("type", [])
    types = [types] if isinstance(types, str) else list(types)
    words = []
    for t in types:
        if t in ("number", "integer"):
            base = "a number" if t == "number" else "an integer"
            lo = schema.get("minimum")
            hi = schema.get("maximum")
            if lo is not None and hi is not None:
                base += f" from {_g(lo)} to {_g(hi)}"
            else:
                parts = []
                if "minimum" in schema:
                    parts.append(f">= {_g(schema['minimum'])}")
                if "exclusiveMinimum" in schema:
                    parts.append(f"> {_g(schema['exclusiveMinimum'])}")
                if "maximum" in schema:
                    parts.append(f"<= {_g(schema['maximum'])}")
                if "exclusiveMaximum" in schema:
                    parts.append(f"< {_g(schema['exclusiveMaximum'])}")
                if parts:
                    base += " " + " and ".join(parts)
            words.append(base)
        elif t == "string":
            words.append("a string")
        elif t == "array":
            n = schema.get("minItems")
            words.append(
                "a non-empty list" if n == 1 else f"a list of at least {n}" if n else "a list"
            )
        elif t == "object":
            words.append("a mapping")
        elif t == "null":
            words.append("null")
        elif t == "boolean":
            words.append("true or false")
    return " or ".join(words) or "a valid value"


def document_position(root: Any, tokens: tuple) -> tuple:
    """Position of a key path in document order (sorts schema errors: first one wins)."""
    pos: list[int] = []
    node = root
    for t in tokens:
        if isinstance(node, Mapping):
            keys = list(node)
            pos.append(keys.index(t) if t in node else len(keys))
            node = node.get(t)
        elif isinstance(node, (list, tuple)) and isinstance(t, int) and 0 <= t < len(node):
            pos.append(t)
            node = node[t]
        else:
            pos.append(0)
            node = None
    return tuple(pos)


#: Among errors at one place, which a person should read first.
ERROR_RANK: dict[object, int] = {"type": 0, "required": 1, "additionalProperties": 2}


def first_error(
    validator: Any, data: Any, describe: Callable[[Mapping], str] | None = None
) -> tuple[tuple, str, object, bool] | None:
    """The first error of ``validator`` (a jsonschema validator) on ``data`` in document
    order, in the words of the one-line errors: ``(key path, expected, got, show got)``, or
    None when ``data`` is valid.  The system configs and every kind of study file share it.

    An unknown key names the keys allowed there, with the node's ``x-keys-hint`` text and
    its ``x-unknown-keys`` text for that key, if any (the path ends at the unknown key); a
    missing key the node's ``x-required`` text for it (nothing is shown as got); anything
    else what ``describe`` (default: this module's description of a node, its
    ``x-expected`` text else its type) says of the node.  Among errors at one place, the one
    :data:`ERROR_RANK` puts first."""
    describe = describe or _describe
    best = None
    unknown: dict[tuple, list[str]] = {}  # node path → its unknown keys
    for err in validator.iter_errors(data):
        found = _translate(err, describe)
        if err.validator == "additionalProperties":
            unknown.setdefault(tuple(err.absolute_path), []).append(str(found[2]))
        rank = (document_position(data, found[0]), ERROR_RANK.get(err.validator, 9))
        if best is None or rank < best[0]:
            best = (rank, found, err)
    if best is None:
        return None
    _, found, err = best
    if err.validator == "required":  # a missing key beside an unknown one like it: a typo
        path = tuple(err.absolute_path)
        missing = str(found[1])
        for key in unknown.get(path, ()):
            name = _missing_name(err)
            if name is not None and difflib.get_close_matches(key, [name], n=1, cutoff=0.75):
                expected = f"{missing}, which this section requires (a misspelling of it?)"
                return (*path, key), expected, key, True
    return found


def _missing_name(err: jsonschema.ValidationError) -> str | None:
    """The first required key a ``required`` error's node lacks."""
    required = cast("list[str]", err.validator_value)
    if not isinstance(err.instance, Mapping):
        return None
    return next((k for k in required if k not in err.instance), None)


def _translate(
    err: jsonschema.ValidationError, describe: Callable[[Mapping], str]
) -> tuple[tuple, str, object, bool]:
    path = tuple(err.absolute_path)
    v = err.validator
    schema = err.schema if isinstance(err.schema, Mapping) else {}
    if v == "additionalProperties" and isinstance(err.instance, Mapping):
        allowed = list(schema.get("properties", {}))
        extra = [k for k in err.instance if k not in allowed]
        key = extra[0] if extra else "?"
        expected = "one of the keys " + ", ".join(allowed)
        for hint in (schema.get("x-keys-hint"), schema.get("x-unknown-keys", {}).get(key)):
            if hint:
                expected += f" ({hint})"
        return (*path, key), expected, key, True
    if v == "required" and isinstance(err.instance, Mapping):
        required = cast("list[str]", err.validator_value)  # always set by iter_errors
        missing = [k for k in required if k not in err.instance]
        key = missing[0] if missing else "?"
        expected = schema.get("x-required", {}).get(key, f"key {key!r}")
        return path, expected, None, False
    return path, describe(schema), err.instance, True


def _schema_error(data: Any, source: str) -> ConfigError | None:
    found = first_error(_VALIDATOR, data)
    if found is None:
        return None
    tokens, expected, got, show = found
    return ConfigError(source, format_path(tokens), expected, got, show_got=show)


# --------------------------------------------------------------------------------------
# plain-data pre-check (types jsonschema does not know, NaN/inf, depth)
# --------------------------------------------------------------------------------------
def _check_plain(data: Any, source: str) -> None:
    stack: list[tuple[tuple, Any]] = [((), data)]
    while stack:
        path, node = stack.pop()
        if len(path) > MAX_DEPTH:
            raise ConfigError(
                source,
                format_path(path[:MAX_DEPTH]),
                f"at most {MAX_DEPTH} levels of nesting",
                Prose("deeper nesting (a recursive structure?)"),
            )
        if isinstance(node, Mapping):
            for k in node:
                if not isinstance(k, str):
                    raise ConfigError(source, format_path(path), "string keys", k)
            stack.extend(((*path, k), v) for k, v in reversed(list(node.items())))
        elif isinstance(node, (list, tuple)):
            stack.extend(((*path, i), v) for i, v in reversed(list(enumerate(node))))
        elif node is None or isinstance(node, (str, bool)):
            continue
        elif isinstance(node, numbers.Real):
            try:
                f = float(node)
            except (OverflowError, ValueError, TypeError):
                f = math.inf
            if not math.isfinite(f):
                raise ConfigError(source, format_path(path), "a finite number", node)
            if abs(f) > MAX_MAGNITUDE:
                raise ConfigError(
                    source,
                    format_path(path),
                    f"a number of magnitude at most {MAX_MAGNITUDE:g}",
                    node,
                )
        else:
            raise ConfigError(
                source,
                format_path(path),
                "plain data (a mapping, list, string, number, true/false or null)",
                node,
            )


# --------------------------------------------------------------------------------------
# normalization
# --------------------------------------------------------------------------------------
_IF_VALIDATORS: dict[int, Any] = {}


def _branch_props(value: Mapping, schema: Mapping) -> dict:
    props = dict(schema.get("properties", {}))
    if "if" in schema:
        cond = schema["if"]
        check = _IF_VALIDATORS.get(id(cond))
        if check is None:
            check = _IF_VALIDATORS[id(cond)] = _Validator(cond)
        branch = schema["then"] if check.is_valid(value) else schema["else"]
        merged = dict(branch.get("properties", {}))
        merged.update(props)
        # top-level key order first, then the keys only the branch lists
        props = {k: merged[k] for k in [*props, *branch.get("properties", {})]}
    return props


def _conv(value: Any, schema: Mapping) -> Any:
    if value is None or isinstance(value, (str, bool)):
        return value
    if isinstance(value, Mapping):
        props = _branch_props(value, schema)
        out = {}
        for key, sub in props.items():
            if key in value:
                out[key] = _conv(value[key], sub)
            elif "default" in sub:
                out[key] = _conv(sub["default"], sub)
        return out
    if isinstance(value, (list, tuple)):
        items = schema.get("items")
        if items is None:
            for alt in schema.get("anyOf", []):
                if alt.get("type") == "array":
                    items = alt.get("items")
        return [_conv(v, items or {}) for v in value]
    if isinstance(value, numbers.Real):
        t = schema.get("type")
        types = {t} if isinstance(t, str) else set(t or ())
        if "integer" in types and "number" not in types:
            return int(value)  # type: ignore[call-overload]  # typeshed: Real declares no __int__
        return float(value)
    return value  # pragma: no cover - _check_plain refused anything else


def payload_dimension(system: Mapping) -> int:
    """Wrench dimension d: 3 for a point mass, 6 for a rigid body."""
    return 6 if system["payload"]["type"] == "rigid_body" else 3


# --------------------------------------------------------------------------------------
# cross-field checks
# --------------------------------------------------------------------------------------
def _check_inertia(inertia: list, source: str) -> None:
    I = np.asarray(inertia, dtype=float)
    scale = float(np.abs(I).max())
    tol = 1e-9 * scale
    if float(np.abs(I - I.T).max()) > tol:
        raise ConfigError(source, "payload.inertia", "a symmetric 3x3 matrix", inertia)
    eig = np.linalg.eigvalsh(0.5 * (I + I.T))
    if float(eig.min()) < -tol:
        raise ConfigError(
            source,
            "payload.inertia",
            "a positive semi-definite matrix (all eigenvalues >= 0)",
            Prose("eigenvalues " + ", ".join(f"{e:.6g}" for e in eig)),
        )


def _check_cross(s: dict, raw: Mapping, source: str) -> None:
    arch = s["architecture"]
    payload = s["payload"]
    quads = s["quadrotors"]
    nq = len(quads)

    if payload["type"] == "rigid_body":
        _check_inertia(payload["inertia"], source)

    for j, q in enumerate(quads):
        if q["thrust_min"] > q["thrust_max"]:
            raise ConfigError(
                source,
                f"quadrotors[{j}].thrust_min",
                f"a number <= thrust_max ({_g(q['thrust_max'])})",
                q["thrust_min"],
            )

    per_quad: list[list[int]] = [[] for _ in quads]
    winch_user: dict[tuple[int, int], int] = {}
    raw_cables = raw["cables"]
    for i, c in enumerate(s["cables"]):
        here = f"cables[{i}]"
        qi = c["quadrotor"]
        if qi >= nq:
            raise ConfigError(
                source, f"{here}.quadrotor", f"an index of quadrotors, 0 to {nq - 1}", qi
            )
        per_quad[qi].append(i)
        if len(per_quad[qi]) > 2:
            a, b = per_quad[qi][:2]
            raise ConfigError(
                source,
                f"{here}.quadrotor",
                f"a multirotor with at most 2 cables (quadrotors[{qi}] already has "
                f"cables[{a}] and cables[{b}])",
                qi,
            )
    for i, c in enumerate(s["cables"]):
        here = f"cables[{i}]"
        qi = c["quadrotor"]
        winches = quads[qi]["winches"]
        nw = len(winches)
        if "winch" not in raw_cables[i] and nw == 0:
            c["winch"] = None
        w = c["winch"]
        if nw == 0 and arch == "vacts":
            raise ConfigError(
                source,
                f"{here}.winch",
                f"a winch index, but quadrotors[{qi}] has no winches "
                "(architecture vacts needs one winch per cable)",
                w,
            )
        if w is None:
            if arch == "vacts":
                raise ConfigError(
                    source,
                    f"{here}.winch",
                    f"an index of quadrotors[{qi}].winches, 0 to {nw - 1} "
                    "(architecture vacts needs one winch per cable)",
                    w,
                )
        elif w >= nw:
            if nw == 0:
                expected = f"null or no winch key (quadrotors[{qi}] has no winches)"
            else:
                expected = f"an index of quadrotors[{qi}].winches, 0 to {nw - 1}"
            raise ConfigError(source, f"{here}.winch", expected, w)
        elif arch == "vacts":
            if (qi, w) in winch_user:
                raise ConfigError(
                    source,
                    f"{here}.winch",
                    f"a winch no other cable uses (cables[{winch_user[qi, w]}] already uses "
                    f"quadrotors[{qi}].winches[{w}])",
                    w,
                )
            winch_user[qi, w] = i
        att = c["attachment"]
        if payload["type"] == "rigid_body":
            na = len(payload["attachments"])
            if att >= na:
                raise ConfigError(
                    source,
                    f"{here}.attachment",
                    f"an index of payload.attachments, 0 to {na - 1}",
                    att,
                )
        elif att != 0:
            raise ConfigError(
                source,
                f"{here}.attachment",
                "0 (a point-mass payload has one attachment point)",
                att,
            )

    for j in range(nq):
        if not per_quad[j]:
            raise ConfigError(
                source,
                f"quadrotors[{j}]",
                f"at least one cable attached (no cable has quadrotor: {j})",
                Prose("none"),
            )
    if arch == "vacts":
        for j, q in enumerate(quads):
            for w in range(len(q["winches"])):
                if (j, w) not in winch_user:
                    raise ConfigError(
                        source,
                        f"quadrotors[{j}].winches[{w}]",
                        f"a cable using this winch (vacts: each winch carries exactly one cable; "
                        f"quadrotors[{j}] has {len(q['winches'])} winches and "
                        f"{len(per_quad[j])} cable(s))",
                        Prose("no cable"),
                    )

    _check_environment(s, source)
    for j, q in enumerate(quads):
        for w, spec in enumerate(q["winches"]):
            lo, hi = spec["length_range"]
            if lo > hi:
                raise ConfigError(
                    source,
                    f"quadrotors[{j}].winches[{w}].length_range",
                    "[shortest, longest] with shortest <= longest",
                    spec["length_range"],
                )

    ew = s["task"]["external_wrench"]
    if ew is not None:
        d = payload_dimension(s)
        comp = "force" if d == 3 else "force and moment"
        first = len(ew[0])
        if first == 2:
            if len(ew) != d:
                raise ConfigError(
                    source,
                    "task.external_wrench",
                    f"a box of {d} rows [lo, hi] (one per {comp} component)",
                    Prose(f"{len(ew)} rows"),
                )
            for k, row in enumerate(ew):
                if len(row) != 2:
                    raise ConfigError(
                        source, f"task.external_wrench[{k}]", "a row [lo, hi] like the others", row
                    )
                if row[0] > row[1]:
                    raise ConfigError(
                        source, f"task.external_wrench[{k}]", "a row [lo, hi] with lo <= hi", row
                    )
        else:
            for k, row in enumerate(ew):
                if len(row) != d:
                    raise ConfigError(
                        source,
                        f"task.external_wrench[{k}]",
                        f"a row [lo, hi] of a box or a {d}-vector (a vertex of the "
                        f"external {comp} set)",
                        row,
                    )


def _check_environment(s: dict, source: str) -> None:
    """Bounds of the environment: each axis [lo, hi] (null sides unbounded), lo < hi; a null
    axis becomes [null, null] (every leaf present, SPEC §5)."""
    env = s.get("environment")
    if env is None:
        return
    bounds = env["bounds"]
    for ax in ("x", "y", "z"):
        pair = bounds.get(ax)
        if pair is None:
            bounds[ax] = [None, None]
            continue
        lo, hi = pair
        if lo is not None and hi is not None and not lo < hi:
            raise ConfigError(
                source, f"environment.bounds.{ax}", "[lower, upper] with lower < upper", pair
            )
    s["environment"]["bounds"] = {ax: bounds[ax] for ax in ("x", "y", "z")}


def default_environment() -> dict:
    """A fresh copy of :data:`DEFAULT_ENVIRONMENT`."""
    return tree_copy(DEFAULT_ENVIRONMENT)


def with_environment(system: Any, path: str) -> Any:
    """``system`` with the free-space environment filled in when ``path`` sets a key of an
    absent (null) ``environment`` (``--set environment.bounds.y=[-1, 1]`` starts from
    :data:`~vacts_design.config.schema.DEFAULT_ENVIRONMENT`); else ``system`` itself."""
    if (
        path.startswith("environment.")
        and isinstance(system, Mapping)
        and system.get("environment") is None
    ):
        return {**system, "environment": default_environment()}
    return system


# --------------------------------------------------------------------------------------
# public API
# --------------------------------------------------------------------------------------
def validate_system(data: Any, source: str = "<dict>") -> dict:
    """Validate a system config and return a NEW normalized dict with every default filled.

    Checks, in this order: plain data (string keys, finite numbers of magnitude <=
    :data:`MAX_MAGNITUDE`, no exotic objects, nesting <= ``MAX_DEPTH``); :data:`SYSTEM_SCHEMA`
    (the first error in document order is reported); then the cross-field rules: inertia
    symmetric positive semi-definite, ``thrust_min <= thrust_max``, cable indices in range, at
    most 2 cables per multirotor and at least one, in ``vacts`` each winch used by exactly one
    cable (a cable's ``winch`` may be null or omitted only in ``acts``), ``attachment`` in range
    (0 for a point mass), ``external_wrench`` a box of d rows ``[lo, hi]`` with lo <= hi or a
    list of d-vectors (d = 3 point mass, 6 rigid body).

    The result (all numbers float; indices, ``wind``, ``spin`` int; angles in degrees)::

        architecture: 'vacts' | 'acts'          (default 'vacts')
        gravity: 9.81
        payload: {type: 'point_mass', mass}
             or  {type: 'rigid_body', mass, com: [0,0,0], inertia: 3x3,
                  orientation: [0,0,0], attachments: [[x,y,z], ...]}
        tension_min: 0.0
        quadrotors: [{mass, com: [0,0,0], layout: 'plus', arm_length: 0.17, kf: 3.55e-6,
                      km: 5.4e-8, thrust_min: 0.0, thrust_max,
                      inertia: [0.01, 0.01, 0.018], yaw: 'radial',
                      winches: [{mass: 0.15, drum_radius: 0.02, no_load_speed: 6.545,
                                 time_constant: 0.03, drum_inertia: 1e-4,
                                 offset: [0,0,0], rot_z: 0.0,
                                 exit: 'drum', exit_offset: 0.02, guide_point: [0,0,-0.064],
                                 wind: 1, torque_max: 0.5886 (None = unbounded)}],
                      propellers: None | [{position: [x,y,z], spin: 1|-1}]}]
        cables: [{quadrotor, winch: 0 (None if that quadrotor has no winches, acts only),
                  azimuth, inclination, length: 1.0, attachment: 0}]
        task: {external_wrench: None | [[lo, hi]] * d | [[w_1..w_d], ...]}
        moment_scale: 1.0
        environment: None (free space)
                  or {payload_position: [0,0,0], bounds: {x: [lo, hi], y: ..., z: ...}
                      (None for an unbounded side), clearance: 0.1}

    and on every multirotor ``radius: None`` (= arm_length + :data:`PROPELLER_RADIUS`) and on
    every winch ``length_range: [0.3, 1.5]`` (SPEC §5).

    ``yaw`` is 'radial', 'optimal' or a float (deg). The result validates again unchanged.

    A config that validated before (same ``repr``: same keys, values and types) is not
    validated again: the normalized result is remembered (a few dozen configs), and a copy
    is returned.  Every chunk of a sweep builds its batch from the same config.
    """
    try:
        key = repr(data)
    except Exception:  # an object whose repr fails: validated (and rejected) below
        key = None
    if key is not None and key in _VALIDATED:
        return tree_copy(_VALIDATED[key])
    source = one_line(source)
    _check_plain(data, source)
    err = _schema_error(data, source)
    if err is not None:
        raise err
    system = _conv(data, SYSTEM_SCHEMA)
    _check_cross(system, data, source)
    if key is not None:
        if len(_VALIDATED) >= _VALIDATED_MAX:
            _VALIDATED.pop(next(iter(_VALIDATED)))
        _VALIDATED[key] = tree_copy(system)
    return system


#: Normalized results of :func:`validate_system`, by the ``repr`` of their input.
_VALIDATED: dict[str, dict] = {}
_VALIDATED_MAX = 64


def leaf_paths(system: Any) -> list[str]:
    """Concrete key paths of every numeric leaf (int or float, not bool), in document order,
    e.g. ``['gravity', 'payload.mass', ..., 'quadrotors[0].com[2]', ...]``."""
    out: list[str] = []
    stack: list[tuple[tuple, Any]] = [((), system)]
    while stack:
        path, node = stack.pop()
        if isinstance(node, Mapping):
            stack.extend(((*path, k), v) for k, v in reversed(list(node.items())))
        elif isinstance(node, (list, tuple)):
            stack.extend(((*path, i), v) for i, v in reversed(list(enumerate(node))))
        elif is_real(node):
            out.append(format_path(path))
    return out
