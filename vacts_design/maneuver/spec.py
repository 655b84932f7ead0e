"""Maneuver study files: a system, a piecewise-quintic task trajectory, the controller of
Sec. III, disturbances and the integrator (``docs/STUDIES.md``, "Maneuver studies").

:func:`load_maneuver` validates all of it before anything is computed; every problem is one
line ``STUDY_FILE: key.path: expected X, got Y`` (:class:`~vacts_design.base.errors.
StudyError`), or a :class:`~vacts_design.base.errors.ConfigError` naming the system config.

Targets are key paths of the task state (SPEC §6): ``payload.position`` (a vector, world
frame, m; or one component ``payload.position[k]``), ``payload.orientation`` (a rigid
payload: ``[roll, pitch, yaw]`` in degrees, ``R_p = Rz(yaw) Ry(pitch) Rx(roll)`` as the
config's ``payload.orientation``; or one angle ``payload.orientation[k]``),
``cables[I].azimuth``, ``cables[I].inclination`` (degrees; a rigid payload's in its own
frame, eq. 1) and ``cables[I].length`` (m), with ``I`` an index or ``*``.  What a segment
does not name stays where it is.  On a multirotor carrying two cables (s_j = 2) the cables'
angles and lengths follow from the multirotor's pose (:mod:`~vacts_design.maneuver.rest`)
and are not targets.
"""

from __future__ import annotations

import hashlib
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

import numpy as np

from ..base.errors import ConfigError, Prose, StudyError, one_line
from ..config.paths import expand_path, format_path, parse_path
from ..config.schema import (
    MAX_MAGNITUDE,
    is_real,
    schema_validator,
)
from ..config.yamlio import load_yaml
from ..study.spec import load_system_and_set, schema_error
from .trajectory import quintic

__all__ = [
    "MANEUVER_SCHEMA",
    "ManeuverStudy",
    "Segment",
    "is_maneuver_document",
    "length_range",
    "load_maneuver",
]

_SLUG = r"^[a-z0-9][a-z0-9_.-]*$"
_SLUG_TEXT = "a slug [a-z0-9][a-z0-9_.-]* (lower-case letters, digits, _ . -)"
#: Longest maneuver (s): 10^4 s at 50 Hz is 5×10^5 controller ticks.
MAX_DURATION = 10_000.0
#: Largest number of controller ticks of a maneuver.
MAX_TICKS = 2_000_000
#: Intervals along each quintic segment: its end and the 31 configurations between must
#: hold the payload with pulling cables.
_PATH_SAMPLES = 32


def _pos(what: str, **kw: Any) -> dict:
    return {"type": "number", "exclusiveMinimum": 0, "x-expected": f"a number > 0 ({what})", **kw}


_VEC3 = {
    "type": "array",
    "items": {"type": "number"},
    "minItems": 3,
    "maxItems": 3,
    "x-expected": "a list of 3 numbers [x, y, z]",
}
_TARGETS = {
    "type": "object",
    "minProperties": 1,
    "x-expected": "a non-empty mapping of task key paths (payload.position, "
    "payload.orientation, cables[*].azimuth, cables[*].inclination, cables[*].length) to values",
}
_SEGMENT = {
    "type": "object",
    "additionalProperties": False,
    "required": ["at"],
    "x-required": {"at": "key 'at' (the segment's start time, s)"},
    "properties": {
        "at": {"type": "number", "minimum": 0, "x-expected": "a start time >= 0 (s)"},
        "hold": _pos("s: how long everything stays"),
        "to": _TARGETS,
        "duration": _pos("s: the quintic's duration"),
    },
}
_NOISE = {
    "type": ["object", "null"],
    "additionalProperties": False,
    "properties": {
        "position": {"type": "number", "minimum": 0, "x-expected": "a standard deviation >= 0 (m)"},
        "velocity": {
            "type": "number",
            "minimum": 0,
            "x-expected": "a standard deviation >= 0 (m/s)",
        },
    },
    "x-expected": "null or a mapping {position: SIGMA_m, velocity: SIGMA_m/s}",
}
_FORCE = {
    "anyOf": [
        {"type": "null"},
        {"type": "array", "minItems": 3, "maxItems": 3, "items": {"type": "number"}},
        {
            "type": "array",
            "minItems": 3,
            "maxItems": 3,
            "items": {"type": "array", "minItems": 2, "maxItems": 2, "items": {"type": "number"}},
        },
    ],
    "x-expected": "null, a force [fx, fy, fz] (N) or a box [[lo, hi], [lo, hi], [lo, hi]] (N) "
    "from which each run draws a constant force",
}

#: Defaults of the optional sections (the paper's Sec. V values where it gives them).
DEFAULTS: dict[str, dict[str, Any]] = {
    "controller": {
        "rate": 50,
        "attitude_rate": 200,
        "natural_frequency": 2.0,
        "damping": 1.0,
        "winch_gain": 2.0,
        "winch_limit": 0.7,
        "attitude_frequency": 20.0,
        "attitude_damping": 1.0,
        "moment_feedforward": False,
    },
    "disturbances": {
        "external_force": None,
        "mass_error": 0.0,
        "measurement_noise": None,
        "seed": 1,
    },
    "integrator": {"method": "RK45", "rtol": 1e-6, "atol": 1e-9, "batch": 50},
}

MANEUVER_SCHEMA: dict = {
    "$schema": "https://json-schema.org/draft/2020-12/schema",
    "title": "vacts_design maneuver study",
    "type": "object",
    "additionalProperties": False,
    "required": ["name", "system", "maneuver"],
    "x-required": {
        "name": f"key 'name' ({_SLUG_TEXT})",
        "system": "key 'system' (the system config file, relative to the study file)",
        "maneuver": "key 'maneuver' ({duration, segments})",
    },
    "x-unknown-keys": dict.fromkeys(
        ("sweep", "zip", "compare", "metrics"), "a maneuver study has no design sweep"
    ),
    "properties": {
        "name": {"type": "string", "pattern": _SLUG, "maxLength": 100, "x-expected": _SLUG_TEXT},
        "description": {"type": "string", "x-expected": "a string"},
        "system": {
            "type": "string",
            "minLength": 1,
            "x-expected": "a system config file name (relative to the study file)",
        },
        "set": {"type": "object", "x-expected": "a mapping of key paths to values"},
        "maneuver": {
            "type": "object",
            "additionalProperties": False,
            "required": ["duration", "segments"],
            "x-required": {
                "duration": "key 'duration' (s)",
                "segments": "key 'segments' (a list of {at, hold} or {at, to, duration})",
            },
            "properties": {
                "duration": _pos("s"),
                "settle": {
                    "type": "number",
                    "minimum": 0,
                    "x-expected": "a number >= 0 (s of hovering before t = 0)",
                },
                "start": _TARGETS,
                "segments": {
                    "type": "array",
                    "items": _SEGMENT,
                    "x-expected": "a list of segments {at, hold} or {at, to, duration}",
                },
            },
        },
        "controller": {
            "type": "object",
            "additionalProperties": False,
            "properties": {
                "rate": {"type": "integer", "minimum": 1, "maximum": 100_000},
                "attitude_rate": {"type": "integer", "minimum": 1, "maximum": 100_000},
                "natural_frequency": _pos("rad/s"),
                "damping": _pos("damping ratio"),
                "winch_gain": {"type": "number", "minimum": 0, "x-expected": "a number >= 0 (1/s)"},
                "winch_limit": {
                    "type": "number",
                    "exclusiveMinimum": 0,
                    "maximum": 1,
                    "x-expected": "a fraction in (0, 1] of the servo's available speed",
                },
                "attitude_frequency": _pos("rad/s"),
                "attitude_damping": _pos("damping ratio"),
                "moment_feedforward": {"type": "boolean", "x-expected": "true or false"},
            },
        },
        "disturbances": {
            "type": "object",
            "additionalProperties": False,
            "properties": {
                "external_force": _FORCE,
                "mass_error": {
                    "type": "number",
                    "minimum": 0,
                    "exclusiveMaximum": 1,
                    "x-expected": "a relative half-width in [0, 1) of the payload mass draw",
                },
                "measurement_noise": _NOISE,
                "seed": {"type": "integer", "minimum": 0, "maximum": 1_000_000_000},
            },
        },
        "integrator": {
            "type": "object",
            "additionalProperties": False,
            "properties": {
                "method": {"enum": ["RK45", "RK23", "DOP853"]},
                "rtol": {
                    "type": "number",
                    "minimum": 1e-13,
                    "maximum": 1e-2,
                    "x-expected": "a relative tolerance from 1e-13 to 1e-2",
                },
                "atol": {
                    "type": "number",
                    "minimum": 1e-15,
                    "maximum": 1e-2,
                    "x-expected": "an absolute tolerance from 1e-15 to 1e-2",
                },
                "batch": {"type": "integer", "minimum": 1, "maximum": 10_000},
            },
        },
        "reference": {
            "type": "object",
            "additionalProperties": False,
            "properties": {
                "label": {"type": "string", "x-expected": "a string"},
                "payload_error_mean_cm": _VEC3,
                "payload_error_std_cm": _VEC3,
                "cable_error_mean_cm": {"type": "array", "items": {"type": "number"}},
                "cable_error_std_cm": {"type": "array", "items": {"type": "number"}},
            },
        },
    },
}

_VALIDATOR = schema_validator(MANEUVER_SCHEMA)


@dataclass(frozen=True)
class Segment:
    """One segment: from ``start`` for ``duration`` s, a rest-to-rest quintic to ``targets``
    (task index → value, SI: radians and metres), or a hold (no targets)."""

    start: float
    duration: float
    targets: tuple[tuple[int, float], ...]
    where: str

    @property
    def end(self) -> float:
        return self.start + self.duration


@dataclass(frozen=True)
class ManeuverStudy:
    """A validated maneuver study (see the module docstring)."""

    name: str
    description: str
    source: str
    path: Path
    system_path: Path
    system: dict
    set: dict
    duration: float
    start: tuple[tuple[int, float], ...]
    segments: tuple[Segment, ...]
    controller: dict
    disturbances: dict
    integrator: dict
    reference: dict | None
    sha256: str
    raw: dict

    @property
    def ticks(self) -> int:
        """Controller ticks of the maneuver (``duration × rate``)."""
        return round(self.duration * self.controller["rate"])

    @property
    def settle_ticks(self) -> int:
        """Controller ticks of hovering before t = 0 (``maneuver.settle × rate``)."""
        return round(float(self.raw["maneuver"].get("settle", 0.0)) * self.controller["rate"])

    def resolved(self) -> dict:
        """The study with every default filled (written to the run's ``study.yaml``)."""
        out = {
            "name": self.name,
            "description": self.description,
            "system": str(self.system_path),
            "set": dict(self.set),
            "maneuver": dict(self.raw["maneuver"]),
            "controller": dict(self.controller),
            "disturbances": dict(self.disturbances),
            "integrator": dict(self.integrator),
        }
        if self.reference is not None:
            out["reference"] = dict(self.reference)
        return out


def is_maneuver_document(data: Any) -> bool:
    """A study document with a ``maneuver`` section (``vacts simulate``, not ``vacts run``)."""
    return isinstance(data, Mapping) and "maneuver" in data


# --------------------------------------------------------------------------------------
# errors
# --------------------------------------------------------------------------------------
def _describe(schema: Mapping) -> str:
    if "x-expected" in schema:
        return schema["x-expected"]
    if "enum" in schema:
        return "one of " + ", ".join(str(v) for v in schema["enum"])
    t = schema.get("type")
    if t == "integer":
        parts = []
        if "minimum" in schema:
            parts.append(f">= {schema['minimum']}")
        if "maximum" in schema:
            parts.append(f"<= {schema['maximum']}")
        return "an integer" + (" " + " and ".join(parts) if parts else "")
    if t == "object":
        return "a mapping"
    return "a valid value"


def _schema_error(data: Any, source: str) -> StudyError | None:
    """The first schema error in document order (``study.spec.schema_error``, with this
    module's descriptions of a node)."""
    return schema_error(_VALIDATOR, data, source, describe=_describe)


def _check_plain(data: Any, source: str, path: tuple = ()) -> None:
    """Every number finite and of magnitude at most 1e9 (before the schema: a huge integer
    or a NaN must be refused, not converted)."""
    if isinstance(data, Mapping):
        for k, v in data.items():
            _check_plain(v, source, (*path, k))
    elif isinstance(data, list | tuple):
        for i, v in enumerate(data):
            _check_plain(v, source, (*path, i))
    elif is_real(data):
        try:
            f = float(data)
        except (OverflowError, ValueError, TypeError):
            f = math.inf
        if not math.isfinite(f) or abs(f) > MAX_MAGNITUDE:
            raise StudyError(
                source,
                format_path(path),
                f"a finite number of magnitude at most {MAX_MAGNITUDE:g}",
                data,
            )


def _restate(err: ConfigError, source: str, path: str) -> StudyError:
    """A ConfigError about a value of the study, re-attributed to ``source``/``path``."""
    plain = f"{err.source}: {err.path or '<root>'}: expected {err.expected}"
    return StudyError(source, path, err.expected, err.got, show_got=str(err) != plain)


# --------------------------------------------------------------------------------------
# the system
# --------------------------------------------------------------------------------------
def _load_system(raw: dict, source: str, study_path: Path) -> tuple[Path, dict, dict]:
    sys_file, system, fixed = load_system_and_set(raw, source, study_path)
    rigid = system["payload"]["type"] == "rigid_body"
    quads = [c["quadrotor"] for c in system["cables"]]
    for i, q in enumerate(quads):
        if quads.index(q) != i and not rigid:
            raise StudyError(
                source,
                "system",
                "one cable per multirotor with a point-mass payload (two cables on one "
                "multirotor need a rigid-body payload: on a point they would close a rigid "
                "triangle)",
                Prose(f"cables[{quads.index(q)}] and cables[{i}] on quadrotors[{q}] in {sys_file}"),
            )
        if quads.index(q) != i and system["quadrotors"][q].get("yaw") == "optimal":
            raise StudyError(
                source,
                "system",
                "radial or a fixed yaw for a multirotor carrying two cables ('optimal' "
                "maximises one cable's tension bound)",
                Prose(f"quadrotors[{q}].yaw optimal in {sys_file}"),
            )
    props = {4 if q["layout"] != "custom" else len(q["propellers"]) for q in system["quadrotors"]}
    if len(props) > 1:
        raise StudyError(
            source,
            "system",
            "multirotors with the same number of propellers",
            Prose(f"{sorted(props)} propellers in {sys_file}"),
        )
    return sys_file, system, fixed


def length_range(system: Mapping, cable: int) -> tuple[float, float] | None:
    """The ``[min, max]`` cable length the winch of ``cable`` allows
    (``quadrotors[*].winches[*].length_range``, SPEC §5); None for a cable without a winch
    or a config without the key."""
    c = system["cables"][cable]
    w = c.get("winch")
    if w is None:
        return None
    lr = system["quadrotors"][c["quadrotor"]]["winches"][w].get("length_range")
    if isinstance(lr, list | tuple) and len(lr) == 2 and all(is_real(v) for v in lr):
        return float(lr[0]), float(lr[1])
    return None


# --------------------------------------------------------------------------------------
# task targets
# --------------------------------------------------------------------------------------
_CABLE_LEAVES = ("azimuth", "inclination", "length")


def task_names(m: int, lead: int = 3) -> list[str]:
    """Names of the task coordinates in SPEC §6 order (payload position, a rigid payload's
    orientation when ``lead`` is 6, cable angles, lengths)."""
    names = [f"payload.position[{k}]" for k in range(3)]
    names += [f"payload.orientation[{k}]" for k in range(lead - 3)]
    for i in range(m):
        names += [f"cables[{i}].azimuth", f"cables[{i}].inclination"]
    names += [f"cables[{i}].length" for i in range(m)]
    return names


def _index(m: int, cable: int, leaf: str, lead: int = 3) -> int:
    if leaf == "length":
        return lead + 2 * m + cable
    return lead + 2 * cable + (0 if leaf == "azimuth" else 1)


def task_lead(system: Mapping) -> int:
    """Payload coordinates at the head of the task state: 3 (point mass) or 6 (rigid body:
    position and roll/pitch/yaw)."""
    return 6 if system["payload"]["type"] == "rigid_body" else 3


def paired_cables(system: Mapping) -> list[int]:
    """The cables of multirotors that carry two (s_j = 2)."""
    quads = [c["quadrotor"] for c in system["cables"]]
    return [i for i, q in enumerate(quads) if quads.count(q) > 1]


def _orientation(
    tokens: tuple, value: Any, system: dict, source: str, w: str, key: str
) -> list[tuple[int, float, str]]:
    """(task index, radians, path) of a ``payload.orientation`` target."""
    if system["payload"]["type"] != "rigid_body":
        raise StudyError(
            source,
            w,
            "no payload.orientation target (the payload is a point mass: it has no orientation)",
            key,
        )
    rest = tokens[2:]
    names = ("roll", "pitch", "yaw")
    if not rest:
        if (
            not isinstance(value, list | tuple)
            or len(value) != 3
            or not all(is_real(v) and math.isfinite(float(v)) for v in value)
        ):
            raise StudyError(source, w, "an orientation [roll, pitch, yaw] (degrees)", value)
        items = list(enumerate(value))
    elif len(rest) == 1 and isinstance(rest[0], int) and 0 <= rest[0] <= 2:
        _check_number(value, source, w, f"a {names[rest[0]]} angle (degrees)")
        items = [(rest[0], value)]
    else:
        raise StudyError(source, w, "payload.orientation or payload.orientation[0..2]", key)
    out = []
    for k, v in items:
        if k == 1 and not -90 < float(v) < 90:
            raise StudyError(
                source,
                w,
                "a pitch in (-90, 90) degrees (roll/pitch/yaw are singular at ±90°)",
                v,
            )
        if abs(float(v)) > 360:
            raise StudyError(source, w, f"a {names[k]} angle within ±360 degrees", v)
        out.append((3 + k, math.radians(float(v)), f"payload.orientation[{k}]"))
    return out


def _targets(spec: Mapping, system: dict, source: str, where: str) -> list[tuple[int, float, str]]:
    """(task index, value in SI, concrete path) of one ``to``/``start`` mapping."""
    m = len(system["cables"])
    lead = task_lead(system)
    paired = paired_cables(system)
    out: list[tuple[int, float, str]] = []
    for key, value in spec.items():
        if not isinstance(key, str):
            raise StudyError(source, where, "key paths like cables[*].length", key)
        w = format_path((*parse_path(where), key))
        try:
            tokens = parse_path(key, source=source)
        except ConfigError as err:
            raise _restate(err, source, w) from None
        if tokens[:2] == ("payload", "position"):
            rest = tokens[2:]
            if not rest:
                if (
                    not isinstance(value, list | tuple)
                    or len(value) != 3
                    or not all(is_real(v) and math.isfinite(float(v)) for v in value)
                ):
                    raise StudyError(source, w, "a position [x, y, z] (m, world frame)", value)
                out += [(k, float(v), f"payload.position[{k}]") for k, v in enumerate(value)]
                continue
            if len(rest) != 1 or not isinstance(rest[0], int) or not 0 <= rest[0] <= 2:
                raise StudyError(source, w, "payload.position or payload.position[0..2]", key)
            _check_number(value, source, w, "a position (m)")
            out.append((rest[0], float(value), f"payload.position[{rest[0]}]"))
            continue
        if tokens[:2] == ("payload", "orientation"):
            out += _orientation(tokens, value, system, source, w, key)
            continue
        if not tokens or tokens[0] != "cables" or tokens[-1] not in _CABLE_LEAVES:
            raise StudyError(
                source,
                w,
                "a task key path: payload.position, payload.orientation, cables[I].azimuth, "
                "cables[I].inclination or cables[I].length",
                key,
            )
        try:
            concrete = expand_path(system, key, source=source)
        except ConfigError as err:
            raise _restate(err, source, w) from None
        for path in concrete:
            ctoks = parse_path(path)
            if len(ctoks) != 3:
                raise StudyError(source, w, "a path cables[I].LEAF", key)
            i, leaf = int(cast(int, ctoks[1])), str(ctoks[2])
            if i in paired:
                q = system["cables"][i]["quadrotor"]
                raise StudyError(
                    source,
                    w,
                    f"no target on {path}: quadrotors[{q}] carries two cables, whose "
                    "angles and lengths follow from its pose (move the payload instead)",
                    value,
                )
            _check_number(value, source, w, _UNITS[leaf])
            v = float(value)
            if leaf == "inclination" and not 0 < v < 90:
                raise StudyError(
                    source,
                    w,
                    "an inclination in (0, 90) degrees (the multirotors above the payload; "
                    "θ = 0 is a singular task configuration)",
                    value,
                )
            if leaf == "length":
                _check_length(system, i, v, source, w)
            si = math.radians(v) if leaf != "length" else v
            out.append((_index(m, i, leaf, lead), si, path))
    return out


_UNITS = {
    "azimuth": "an azimuth (degrees)",
    "inclination": "an inclination (degrees)",
    "length": "a cable length (m)",
}


def _check_number(value: Any, source: str, where: str, what: str) -> None:
    if not is_real(value) or not math.isfinite(float(value)) or abs(float(value)) > 1e9:
        raise StudyError(source, where, f"a finite number: {what}", value)


def _check_length(system: dict, i: int, v: float, source: str, where: str) -> None:
    if system["architecture"] != "vacts":
        raise StudyError(
            source,
            where,
            "no cable-length target (architecture acts: the cables have fixed lengths)",
            v,
        )
    if v <= 0:
        raise StudyError(source, where, "a cable length > 0 (m)", v)
    lr = length_range(system, i)
    if lr is not None and not lr[0] <= v <= lr[1]:
        c = system["cables"][i]
        raise StudyError(
            source,
            where,
            f"a length in the winch's length_range [{lr[0]:g}, {lr[1]:g}] m "
            f"(quadrotors[{c['quadrotor']}].winches[{c['winch']}].length_range)",
            v,
        )


def _check_start_lengths(
    system: dict, x0: np.ndarray, source: str, origin: str, given: set[int]
) -> None:
    """The cable lengths at t = 0 taken from the system config (those ``maneuver.start`` does
    not give, which :func:`_check_length` has checked) must lie in their winch's
    ``length_range`` too (SPEC §5): the start is a configuration the maneuver reaches."""
    if system["architecture"] != "vacts":
        return  # an ACTS has no winches: its cables keep the config's lengths
    m = len(system["cables"])
    lead = task_lead(system)
    for i, c in enumerate(system["cables"]):
        k = _index(m, i, "length", lead)
        lr = length_range(system, i)
        if k in given or lr is None:
            continue
        v = float(x0[k])
        if not lr[0] - 1e-12 <= v <= lr[1] + 1e-12:
            raise StudyError(
                source,
                "system",
                f"cables[{i}].length at t = 0 ({origin}; maneuver.start may set it) in its "
                f"winch's length_range [{lr[0]:g}, {lr[1]:g}] m "
                f"(quadrotors[{c['quadrotor']}].winches[{c['winch']}].length_range)",
                v,
            )


def initial_task(system: dict) -> np.ndarray:
    """The task state of the system config, SPEC §6 order, SI: the payload at the config's
    ``environment.payload_position`` (SPEC §5), or at the origin without an environment; a
    rigid payload in the config's ``payload.orientation`` (roll, pitch, yaw)."""
    m = len(system["cables"])
    lead = task_lead(system)
    x = np.zeros(lead + 3 * m)
    env = system.get("environment")
    if isinstance(env, Mapping) and env.get("payload_position") is not None:
        x[:3] = env["payload_position"]
    if lead == 6:
        x[3:6] = np.radians(np.asarray(system["payload"]["orientation"], dtype=float))
    for i, c in enumerate(system["cables"]):
        x[_index(m, i, "azimuth", lead)] = math.radians(c["azimuth"])
        x[_index(m, i, "inclination", lead)] = math.radians(c["inclination"])
        x[_index(m, i, "length", lead)] = c["length"]
    return x


def _check_hanging(system: dict, x: np.ndarray, source: str, where: str, when: str) -> None:
    """Every cable must pull (tension ≥ 0) to hold the payload at rest (eq. 14; a rigid
    payload: the 6-D wrench matrix of eq. 16, its weight's moment about P included)."""
    from ..model.dynamics import tension_distribution
    from ..model.geometry import cable_direction, rpy_matrix

    m = len(system["cables"])
    lead = task_lead(system)
    phi = x[lead : lead + 2 * m : 2]
    theta = x[lead + 1 : lead + 2 * m : 2]
    mp = system["payload"]["mass"]
    g = np.array([0.0, 0.0, -system["gravity"]])
    if lead == 6:
        Rp = rpy_matrix(x[3:6])
        att = np.asarray(system["payload"]["attachments"], dtype=float)
        att = att[[int(c.get("attachment", 0)) for c in system["cables"]]]
        uw = cable_direction(phi, theta) @ Rp.T
        W = np.concatenate([uw.T, np.cross(att @ Rp.T, uw).T], axis=0)
        rC = Rp @ np.asarray(system["payload"]["com"], dtype=float)
        c = np.concatenate([-mp * g, -np.cross(rC, mp * g)])
        dim = 6
    else:
        W = np.swapaxes(cable_direction(phi, theta), -1, -2)
        c = -mp * g
        dim = 3
    t = tension_distribution(W, np.eye(dim), None, c).tension
    resid = W @ t - c
    if np.linalg.matrix_rank(W) < dim or np.max(np.abs(resid)) > 1e-6 * max(1.0, mp):
        raise StudyError(
            source,
            where,
            f"cable directions that can hold the payload {when} (the cables span a plane "
            "or a line: no tension holds the weight)"
            if dim == 3
            else f"cable directions that can hold the payload {when} (its weight and its "
            f"moment: the wrench matrix of the {m} cables has rank "
            f"{np.linalg.matrix_rank(W)} or misses the weight's wrench)",
            Prose("a rank-deficient wrench matrix"),
        )
    if np.any(t < -1e-9):
        k = int(np.argmin(t))
        raise StudyError(
            source,
            where,
            f"cable directions where every cable pulls {when} (eq. 14)",
            Prose(f"cable {k + 1} would push with {-t[k]:.3g} N"),
        )


def _pair_start(system: dict, x0: np.ndarray, source: str) -> np.ndarray:
    """The change of the start's task state that makes the cables of two-cable multirotors
    consistent with their pose (:func:`~vacts_design.maneuver.rest.rigid_start`)."""
    from ..model.geometry import rot_z
    from ..model.system import build_system
    from .rest import cable_exits, payload_body, radial_headings, rigid_start, world_directions

    sysb = build_system(system, size=1, source=source)
    n, m = sysb.n_multirotors, sysb.n_cables
    quad = np.array(sysb.cable_quadrotor, dtype=np.intp)
    modes = list(sysb.yaw_mode)
    fixed = np.array([sysb.yaw_angle[0, j] if modes[j] == "fixed" else 0.0 for j in range(n)])
    u0 = world_directions(x0[None], m)[0]
    psi = fixed.copy()
    radial = [j for j, mode in enumerate(modes) if mode == "radial"]
    psi[radial] = radial_headings(quad, u0, n)[radial]
    ex = cable_exits(sysb, system, quad, rot_z(psi)[quad], u0)
    mass = np.array([ms.mass[0] for ms in sysb.multirotors])
    gvec = np.array([0.0, 0.0, -float(sysb.gravity[0])])
    delta, _ = rigid_start(
        ex, payload_body(sysb), x0, quad, mass, modes, fixed, float(sysb.payload_mass[0]), gvec
    )
    return delta


# --------------------------------------------------------------------------------------
# sections
# --------------------------------------------------------------------------------------
def _section(raw: dict, name: str) -> dict:
    out = dict(DEFAULTS[name])
    out.update(raw.get(name) or {})
    return out


def _check_controller(c: dict, duration: float, settle: float, source: str) -> None:
    rate, att = int(c["rate"]), int(c["attitude_rate"])
    c["rate"], c["attitude_rate"] = rate, att
    if att % rate:
        raise StudyError(
            source,
            "controller.rate",
            f"a rate that divides controller.attitude_rate ({att} Hz): the attitude loop "
            "runs a whole number of times per controller tick",
            rate,
        )
    for key, loop in (("natural_frequency", "rate"), ("attitude_frequency", "attitude_rate")):
        limit = 0.5 * c[loop]
        if c[key] > limit:
            raise StudyError(
                source,
                f"controller.{key}",
                f"at most {limit:g} rad/s (0.5 × controller.{loop}: a sampled loop needs "
                "more than 12 samples per natural period)",
                c[key],
            )
    for key, value in (("duration", duration), ("settle", settle)):
        ticks = value * rate
        if abs(ticks - round(ticks)) > 1e-9 * max(1.0, ticks):
            raise StudyError(
                source,
                f"maneuver.{key}",
                f"a whole number of controller ticks (a multiple of 1/{rate} s)",
                value,
            )
    ticks = (duration + settle) * rate
    if round(ticks) > MAX_TICKS:
        raise StudyError(
            source,
            "maneuver.duration",
            f"at most {MAX_TICKS} controller ticks ((settle + duration) × controller.rate)",
            duration,
        )


def _check_disturbances(d: dict, source: str) -> None:
    f = d["external_force"]
    if isinstance(f, list) and f and isinstance(f[0], list):
        for k, row in enumerate(f):
            if row[0] > row[1]:
                raise StudyError(
                    source, f"disturbances.external_force[{k}]", "a row [lo, hi] with lo <= hi", row
                )
    noise = d["measurement_noise"]
    if noise is not None:
        d["measurement_noise"] = {"position": 0.0, "velocity": 0.0, **noise}


def _segments(
    raw: dict, system: dict, duration: float, rate: int, source: str
) -> tuple[Segment, ...]:
    segs: list[Segment] = []
    prev_end, prev_where = 0.0, ""
    for k, s in enumerate(raw["maneuver"]["segments"]):
        where = f"maneuver.segments[{k}]"
        has_hold, has_to = "hold" in s, "to" in s
        if has_hold == has_to:
            raise StudyError(
                source,
                where,
                "exactly one of hold: SECONDS or to: {TARGETS} with duration: SECONDS",
                Prose("both" if has_hold else "neither"),
            )
        if has_to and "duration" not in s:
            raise StudyError(source, where, "key 'duration' (s) with 'to'", None, show_got=False)
        if has_hold and "duration" in s:
            raise StudyError(
                source,
                f"{where}.duration",
                "no duration with 'hold' (hold is the duration)",
                s["duration"],
            )
        start = float(s["at"])
        length = float(s["hold"] if has_hold else s["duration"])
        if has_to and length * rate < 1 - 1e-9:
            raise StudyError(
                source,
                f"{where}.duration",
                f"at least one controller tick ({1 / rate:g} s at controller.rate {rate} Hz: "
                "a shorter quintic is a step the controller never samples)",
                s["duration"],
            )
        if start < prev_end - 1e-12:
            raise StudyError(
                source,
                f"{where}.at",
                f"a start at or after {prev_end:g} s (the end of {prev_where}: segments "
                "may not overlap)",
                s["at"],
            )
        if start + length > duration + 1e-9:
            key = "hold" if has_hold else "duration"
            raise StudyError(
                source,
                f"{where}.{key}",
                f"a segment that ends by maneuver.duration ({duration:g} s)",
                Prose(f"{s[key]!r} (the segment would end at {start + length:g} s)"),
            )
        targets: list[tuple[int, float, str]] = []
        if has_to:
            targets = _targets(s["to"], system, source, f"{where}.to")
        segs.append(Segment(start, length, tuple((i, v) for i, v, _ in targets), where))
        prev_end, prev_where = start + length, f"segments[{k}]"
    return tuple(segs)


def load_maneuver(path: str | os.PathLike) -> ManeuverStudy:
    """Load and validate a maneuver study (see the module docstring and
    ``docs/STUDIES.md``); nothing is simulated.

    Raises
    ------
    StudyError
        One line ``STUDY_FILE: key.path: expected X, got Y`` for any problem of the study.
    ConfigError
        When the system config it names is itself invalid (the message names that file).
    """
    source = one_line(os.fspath(path)) if isinstance(path, str | os.PathLike) else repr(path)
    try:
        raw = load_yaml(path)
    except ConfigError as err:
        raise StudyError(
            err.source, err.path, err.expected, err.got, show_got=err.show_got
        ) from None
    if not isinstance(raw, Mapping):
        raise StudyError(source, "<root>", "a mapping (a study document)", raw)
    if "maneuver" not in raw:  # another kind of study: say which command runs it
        for key, kind, command in (
            ("optimize", "an optimisation study", "vacts optimize"),
            ("sweep", "a grid study", "vacts run"),
        ):
            if key in raw:
                raise StudyError(
                    source,
                    key,
                    f"a maneuver study (maneuver section); this is {kind}: run it with {command}",
                    None,
                    show_got=False,
                )
    _check_plain(raw, source)
    problem = _schema_error(raw, source)
    if problem is not None:
        raise problem
    raw = dict(raw)
    study_path = Path(path).resolve()
    sys_file, system, fixed = _load_system(raw, source, study_path)
    m = len(system["cables"])
    for i, c in enumerate(system["cables"]):
        if not 0 < c["inclination"] < 90:
            raise StudyError(
                source,
                "system",
                "a system whose cables all have inclinations in (0, 90) degrees "
                "(the multirotors above the payload)",
                Prose(f"cables[{i}].inclination = {c['inclination']:g} in {sys_file}"),
            )
    man = raw["maneuver"]
    duration = float(man["duration"])
    if duration > MAX_DURATION:
        raise StudyError(source, "maneuver.duration", f"at most {MAX_DURATION:g} s", duration)
    controller = _section(raw, "controller")
    _check_controller(controller, duration, float(man.get("settle", 0.0)), source)
    disturbances = _section(raw, "disturbances")
    _check_disturbances(disturbances, source)
    integrator = _section(raw, "integrator")
    reference = dict(raw["reference"]) if raw.get("reference") else None
    if reference is not None:
        for key in ("cable_error_mean_cm", "cable_error_std_cm"):
            if key in reference and len(reference[key]) != m:
                raise StudyError(
                    source,
                    f"reference.{key}",
                    f"a list of {m} numbers (one per cable)",
                    reference[key],
                )
    start_list = (
        _targets(man["start"], system, source, "maneuver.start") if man.get("start") else []
    )
    x0 = initial_task(system)
    for i, v, _ in start_list:
        x0[i] = v
    if paired_cables(system):
        x0 = x0 + _pair_start(system, x0, source)
    origin = f"{sys_file} after set" if fixed else str(sys_file)
    _check_start_lengths(system, x0, source, origin, {i for i, _, _ in start_list})
    _check_hanging(system, x0, source, "maneuver.start" if start_list else "system", "at t = 0")
    segments = _segments(raw, system, duration, controller["rate"], source)
    x = x0.copy()
    for seg in segments:
        q0 = x.copy()
        for i, v in seg.targets:
            x[i] = v
        if seg.targets:
            _check_hanging(system, x, source, f"{seg.where}.to", f"at {seg.end:g} s")
            # and on the way: the quintic moves every named coordinate along q0 → x
            for tau in np.arange(1, _PATH_SAMPLES) / _PATH_SAMPLES:
                s_tau = float(quintic(tau)[0])
                when = f"at {seg.start + tau * seg.duration:g} s, on the way to its targets"
                _check_hanging(system, q0 + s_tau * (x - q0), source, f"{seg.where}.to", when)
    return ManeuverStudy(
        name=raw["name"],
        description=raw.get("description", ""),
        source=source,
        path=study_path,
        system_path=sys_file,
        system=system,
        set=fixed,
        duration=duration,
        start=tuple((i, v) for i, v, _ in start_list),
        segments=segments,
        controller=controller,
        disturbances=disturbances,
        integrator=integrator,
        reference=reference,
        sha256=hashlib.sha256(Path(path).read_bytes()).hexdigest(),
        raw=raw,
    )
