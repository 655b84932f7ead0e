"""Optimisation studies: the ``optimize:`` section of a study file and the problems it poses.

The study file is a grid study (:mod:`vacts_design.study.spec`: ``system``, ``set``,
``compare``, ``constraints`` ...) with ``optimize:`` instead of — or next to — ``sweep:``::

    optimize:
      variables:                       # key paths, wildcards allowed (one tied value)
        'cables[*].inclination': {bounds: [5, 80]}
        'quadrotors[*].winches[0].exit': {choices: [drum, guide]}
      variables_by_architecture:       # added for one architecture (same key: replaces)
        vacts: {'cables[*].length': {bounds: [0.3, 1.5]}}
      objectives: [{metric: capacity_margin, sense: max}]   # two or more: a Pareto front
      constraints: [{metric: fits, eq: true}]               # with the study's own
      method: auto                     # auto | de | nsga2 | sobol
      budget: 20000                    # design evaluations per problem
      seed: 1
      population: 10                   # de: members per variable; nsga2: population size / 10
      polish: true                     # de: bounded pattern search from the best member
      fronts:                          # extra multi-objective runs (no sweep), per architecture
        - {label: free, set: {...}, objectives: [...], budget: 6000}

A *problem* is one optimisation: a grid point of ``sweep`` (the spaces of a constrained-space
study: every axis a fixed value of that problem), an architecture of ``compare`` and a
combination of the ``choices`` (categorical variables are enumerated: one continuous run
per combination, merged by taking the best).  Each problem's seed derives from the study's
``seed`` and the problem's identity (architecture, combination, grid values), so a problem
gives the same result whatever else runs beside it.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..base.errors import ConfigError, Prose, StudyError, one_line
from ..config.overrides import override_system
from ..config.paths import expand_path, format_path, get_path, parse_path, paths_overlap
from ..config.schema import MAX_MAGNITUDE, is_real, schema_validator
from ..config.yamlio import load_yaml
from ..model.constraints import BOOLEAN_METRICS, Constraint
from ..study.spec import (
    ARCHITECTURES,
    SLUG,
    Study,
    check_metric_name,
    load_study,
    parse_constraint,
    point_text,
    refused_values,
)

__all__ = [
    "METHODS",
    "Front",
    "Objective",
    "OptimizationStudy",
    "Problem",
    "Variable",
    "load_optimization",
]

#: Optimisation methods (``auto``: de for one objective, nsga2 for more).
METHODS = ("auto", "de", "nsga2", "sobol")
#: Largest budget of one problem (design evaluations).
MAX_BUDGET = 100_000_000
#: Largest number of combinations of ``choices``.
MAX_COMBINATIONS = 64
#: Largest number of problems of a study.
MAX_PROBLEMS = 20_000

_OBJECTIVE = {
    "type": "object",
    "additionalProperties": False,
    "required": ["metric"],
    "properties": {
        "metric": {"type": "string"},
        "sense": {"enum": ["max", "min"]},
    },
    "x-expected": "an objective {metric: NAME, sense: max|min}",
}
_VARIABLE = {
    "type": "object",
    "additionalProperties": False,
    "properties": {
        "bounds": {
            "type": "array",
            "minItems": 2,
            "maxItems": 2,
            "items": {"type": "number"},
            "x-expected": "[lower, upper] (numbers)",
        },
        "choices": {
            "type": "array",
            "minItems": 1,
            "x-expected": "a non-empty list of values",
        },
    },
    "x-expected": "a mapping {bounds: [lower, upper]} or {choices: [a, b, ...]}",
}
_VARIABLES = {
    "type": "object",
    "additionalProperties": _VARIABLE,
    "x-expected": "a mapping {key path: {bounds: [lower, upper]} or {choices: [a, b, ...]}}",
}
_SLUG_TEXT = "a slug [a-z0-9][a-z0-9_.-]* (lower-case letters, digits, _ . -)"
_CONSTRAINTS = {
    "type": "array",
    "x-expected": "a list of constraints [{metric: NAME, ge|le|eq: VALUE}, ...]",
}
_FRONT = {
    "type": "object",
    "x-expected": "a front {label: SLUG, objectives: [...], set: {...}, budget: N, ...}",
    "additionalProperties": False,
    "required": ["label"],
    "properties": {
        "label": {"type": "string", "pattern": SLUG, "maxLength": 64, "x-expected": _SLUG_TEXT},
        "set": {"type": "object", "x-expected": "a mapping of key paths to values"},
        "objectives": {
            "type": "array",
            "minItems": 2,
            "items": _OBJECTIVE,
            "x-expected": "two or more objectives [{metric: NAME, sense: max|min}, ...] (a front)",
        },
        "budget": {"type": "integer", "minimum": 1, "maximum": MAX_BUDGET},
        "method": {"enum": ["nsga2", "sobol"]},
        "constraints": _CONSTRAINTS,
    },
}
OPTIMIZE_SCHEMA: dict = {
    "type": "object",
    "additionalProperties": False,
    "required": ["objectives"],
    "x-required": {
        "objectives": "key 'objectives' (a list [{metric: capacity_margin, sense: max}, ...])"
    },
    "properties": {
        "variables": _VARIABLES,
        "variables_by_architecture": {
            "type": "object",
            "additionalProperties": False,
            "properties": {a: _VARIABLES for a in ARCHITECTURES},
            "x-expected": "a mapping {acts|vacts: {key path: {bounds: [lower, upper]}}}",
        },
        "objectives": {
            "type": "array",
            "minItems": 1,
            "items": _OBJECTIVE,
            "x-expected": "a non-empty list of objectives [{metric: NAME, sense: max|min}]",
        },
        "constraints": _CONSTRAINTS,
        "method": {"type": "string", "x-expected": "one of " + ", ".join(METHODS)},
        "budget": {"type": "integer", "minimum": 1, "maximum": MAX_BUDGET},
        "seed": {"type": "integer", "minimum": 0, "maximum": 2**63 - 1},
        "population": {"type": "integer", "minimum": 2, "maximum": 10_000},
        "polish": {"type": "boolean", "x-expected": "true or false"},
        "fronts": {
            "type": "array",
            "items": _FRONT,
            "x-expected": "a list of fronts [{label: SLUG, objectives: [...], ...}, ...]",
        },
    },
}
_VALIDATOR = schema_validator(OPTIMIZE_SCHEMA)


# --------------------------------------------------------------------------------------
# the parts
# --------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Variable:
    """One design variable: a key path (``[*]`` ties every target to one value)."""

    key: str
    targets: tuple[str, ...]
    lo: float = math.nan
    hi: float = math.nan
    choices: tuple[Any, ...] = ()

    @property
    def categorical(self) -> bool:
        return bool(self.choices)


@dataclass(frozen=True)
class Objective:
    """``metric`` to maximise (``sense: max``) or minimise."""

    metric: str
    sense: str = "max"

    def energy(self, values: np.ndarray) -> np.ndarray:
        """What the optimisers minimise: ``-value`` for ``max``."""
        v = np.asarray(values, dtype=np.float64)
        return -v if self.sense == "max" else v


@dataclass(frozen=True)
class Front:
    """An extra multi-objective run of the study (no sweep), once per architecture."""

    label: str
    set: dict
    system: dict
    objectives: tuple[Objective, ...]
    budget: int
    method: str
    constraints: tuple[Constraint, ...] = ()


@dataclass(frozen=True)
class Problem:
    """One optimisation of a study (see the module docstring)."""

    pid: str
    index: int
    kind: str  # 'point' (a grid point of the sweep) or 'front'
    label: str  # the front's label, '' for a point
    point: int | None
    point_values: dict[str, Any]
    architecture: str
    combination: dict[str, Any]
    variables: tuple[Variable, ...]
    objectives: tuple[Objective, ...]
    constraints: tuple[Constraint, ...]
    method: str
    budget: int
    seed: int
    population: int
    polish: bool
    system: dict
    group: str
    #: the problem this one repeats (an ACTS at points that differ only in winch values,
    #: which the ACTS has not): computed once, its result copied
    twin_of: str | None = None

    @property
    def n_var(self) -> int:
        return len(self.variables)

    @property
    def lower(self) -> np.ndarray:
        return np.array([v.lo for v in self.variables], dtype=np.float64)

    @property
    def upper(self) -> np.ndarray:
        return np.array([v.hi for v in self.variables], dtype=np.float64)


@dataclass(frozen=True)
class OptimizationStudy:
    """A validated optimisation study and its problems."""

    study: Study
    variables: dict[str, tuple[Variable, ...]]  # per architecture (common + by architecture)
    objectives: tuple[Objective, ...]
    constraints: tuple[Constraint, ...]
    method: str
    budget: int
    seed: int
    population: int
    polish: bool
    fronts: tuple[Front, ...]
    problems: tuple[Problem, ...]

    @property
    def source(self) -> str:
        return self.study.source

    @property
    def name(self) -> str:
        return self.study.name

    @property
    def multi(self) -> bool:
        return len(self.objectives) > 1

    def resolved(self) -> dict:
        """The study document with the system path made absolute (``study.yaml``)."""
        return self.study.resolved()


# --------------------------------------------------------------------------------------
# validation
# --------------------------------------------------------------------------------------
def _schema_error(doc: Any, source: str) -> StudyError | None:
    """The first schema error of the ``optimize`` section in document order, in the words
    of the study files' errors (``optimize.KEY: expected X, got Y``)."""
    from ..study.spec import schema_error

    return schema_error(_VALIDATOR, doc, source, prefix=("optimize",))


def _leaf_kind(system: dict, targets: tuple[str, ...]) -> str:
    kinds = set()
    for t in targets:
        base = get_path(system, t)
        if isinstance(base, str | bool):
            kinds.add("text")
        elif isinstance(base, list | dict):
            kinds.add("vector")
        else:
            kinds.add("number")  # numbers and null numeric leaves (radius, bounds)
    return kinds.pop() if len(kinds) == 1 else "mixed"


def _parse_variable(
    key: Any, spec: Mapping, system: dict, fixed: Mapping, axes: tuple, source: str, where: str
) -> Variable:
    if not isinstance(key, str):
        raise StudyError(source, where, "a key path like cables[*].inclination", key)
    try:
        parse_path(key, source=source)
        targets = tuple(expand_path(system, key, source=source))
    except ConfigError as err:
        raise StudyError(
            source,
            where,
            f"a key path of the system config ({err.path or '<root>'}: {err.expected})",
            err.got,
        ) from None
    if format_path(parse_path(key)) == "architecture":
        raise StudyError(source, where, "a key path other than architecture (use compare)", key)
    for fk in fixed:
        try:
            fixed_targets = expand_path(system, fk, source=source)
        except ConfigError:
            continue
        if any(paths_overlap(t, f) for t in targets for f in fixed_targets):
            raise StudyError(
                source,
                where,
                f"a key path that set does not fix ({fk!r} is in set)",
                Prose(key),
            )
    for a in axes:
        if any(paths_overlap(t, f) for t in targets for f in a.targets):
            raise StudyError(
                source,
                where,
                f"a key path that sweep does not set ({a.key!r} is a sweep axis)",
                Prose(key),
            )
    kind = _leaf_kind(system, targets)
    has_b, has_c = "bounds" in spec, "choices" in spec
    if has_b == has_c:
        raise StudyError(
            source,
            where,
            "exactly one of bounds: [lower, upper] or choices: [a, b, ...]",
            Prose("both" if has_b else "neither"),
        )
    if has_c:
        if kind != "text":
            raise StudyError(
                source,
                f"{where}.choices",
                f"bounds: [lower, upper] ({key} is a {kind} key; choices apply to text keys "
                "such as exit, layout, yaw)",
                spec["choices"],
            )
        values = tuple(spec["choices"])
        for i, v in enumerate(values):
            if not isinstance(v, str) and not is_real(v):
                raise StudyError(source, f"{where}.choices[{i}]", "a text value", v)
        if len(set(map(str, values))) != len(values):
            raise StudyError(source, f"{where}.choices", "distinct values", list(values))
        return Variable(key, targets, choices=values)
    if kind != "number":
        what = "text key: use choices" if kind == "text" else f"{kind} key: bound one component"
        raise StudyError(
            source, f"{where}.bounds", f"a numeric key ({key} is a {what})", Prose(key)
        )
    lo, hi = (float(x) for x in spec["bounds"])
    if not (math.isfinite(lo) and math.isfinite(hi)) or max(abs(lo), abs(hi)) > MAX_MAGNITUDE:
        raise StudyError(source, f"{where}.bounds", "finite numbers", spec["bounds"])
    if not lo < hi:
        raise StudyError(source, f"{where}.bounds", "[lower, upper] with lower < upper", [lo, hi])
    return Variable(key, targets, lo=lo, hi=hi)


def _check_bounds(study: Study, arch: str, variables: tuple[Variable, ...], where_of) -> None:
    """Build small systems at every bound so that a bound outside the schema's range is
    reported (naming the study file and the variable) before anything is computed."""
    from ..model.system import build_system

    label = f"{study.source} (system {study.system_path.name}, architecture {arch})"
    for v in variables:
        if v.categorical:
            for c in v.choices:
                ov = {v.key: np.array([c], dtype=object)}
                _build_or_fail(build_system, study, ov, 1, arch, label, where_of(v) + ".choices")
            continue
        ov = {v.key: np.array([v.lo, v.hi])}
        _build_or_fail(build_system, study, ov, 2, arch, label, where_of(v) + ".bounds")


def _build_or_fail(build_system, study, ov, size, arch, label, where) -> None:
    try:
        build_system(study.system, ov, size=size, architecture=arch, source=label)
    except ConfigError as err:
        raise StudyError(
            study.source,
            where,
            f"values the system accepts ({err.path or '<root>'}: {err.expected})",
            err.got,
        ) from None


def _objectives(raw: list, system: dict, source: str, where: str) -> tuple[Objective, ...]:
    out = []
    for i, o in enumerate(raw):
        w = f"{where}[{i}]"
        name = check_metric_name(o.get("metric"), system, source, f"{w}.metric")
        base = name.split("[", 1)[0]
        if base in BOOLEAN_METRICS:
            raise StudyError(
                source, f"{w}.metric", "a numeric metric (true-or-false ones are constraints)", name
            )
        out.append(Objective(name, str(o.get("sense", "max"))))
    names = [o.metric for o in out]
    if len(set(names)) != len(names):
        raise StudyError(source, where, "distinct metrics", names)
    return tuple(out)


def _method(raw: Any, n_obj: int, source: str, where: str) -> str:
    if raw is None or raw == "auto":
        return "de" if n_obj == 1 else "nsga2"
    if raw not in METHODS:
        hint = (
            " (NSGA-III is not offered: pymoo 0.6.2's is not reproducible)"
            if "3" in str(raw)
            else ""
        )
        raise StudyError(source, where, "one of " + ", ".join(METHODS) + hint, raw)
    if raw == "de" and n_obj > 1:
        raise StudyError(source, where, "nsga2 or sobol (de takes one objective)", raw)
    if raw == "nsga2" and n_obj == 1:
        raise StudyError(source, where, "de or sobol (nsga2 needs two or more objectives)", raw)
    return str(raw)


def _seed(seed: int, identity: Any) -> int:
    """A 63-bit seed of ``identity`` under the study's ``seed`` (stable across runs)."""
    text = json.dumps([seed, identity], sort_keys=True, default=str)
    return int.from_bytes(hashlib.sha256(text.encode()).digest()[:8], "little") >> 1


def _combinations(variables: tuple[Variable, ...]) -> list[dict[str, Any]]:
    cat = [v for v in variables if v.categorical]
    if not cat:
        return [{}]
    return [
        dict(zip([v.key for v in cat], values, strict=True))
        for values in itertools.product(*(v.choices for v in cat))
    ]


def _with_choices(system: dict, combination: dict, source: str) -> dict:
    if not combination:
        return system
    return override_system(system, combination, source=source, label="choices")


def _parse_constraint_entry(c: Any, system: dict, source: str, where: str) -> Constraint:
    if not isinstance(c, Mapping):
        raise StudyError(source, where, "a mapping {metric: NAME, ge|le|eq: VALUE}", c)
    extra = [k for k in c if k not in ("metric", "ge", "le", "eq")]
    if extra:
        raise StudyError(
            source, f"{where}.{extra[0]}", "one of the keys metric, ge, le, eq", extra[0]
        )
    if "metric" not in c:
        raise StudyError(
            source,
            where,
            "key 'metric' (a metric name: capacity_margin, fits, ...)",
            None,
            show_got=False,
        )
    return parse_constraint(c, system, source, where)


def _winch_only(target: str) -> bool:
    """A parameter the ACTS does not have (it has no winches)."""
    return ".winches[" in target


def _group(kind: str, arch: str, comb: dict, values: dict) -> str:
    """Problems of one group share a system structure: their rows go in one batch."""
    text = {k: v for k, v in values.items() if isinstance(v, str)}
    return json.dumps([kind, arch, comb, text], sort_keys=True, default=str)


def _point_values(study: Study, p: int) -> dict[str, Any]:
    return study.point_values(p) if study.axes else {}


def _check_point(system: dict, values: Mapping[str, Any], source: str) -> None:
    """A grid point's sweep values together must make a config the system accepts (zipped
    walls in order, ``lower < upper``): its best design is written as a complete config
    (``best/PROBLEM.yaml``), so a point the config refuses is refused here, before anything
    is computed, not after every optimisation has run."""
    if not values:
        return
    try:
        override_system(system, dict(values), source=source, label="sweep")
    except ConfigError as err:
        raise refused_values(err, source, point_text(values)) from None


def _refuse_maneuver(path: str | os.PathLike) -> None:
    """A study with a ``maneuver`` section is a maneuver study (``vacts simulate``; vacts
    validate reads it as one), whatever else it holds: said in one line, not as an unknown
    key of a grid study."""
    try:
        data = load_yaml(path)
    except ConfigError:
        return  # load_study reports the file's problem
    if isinstance(data, Mapping) and "maneuver" in data:
        source = one_line(os.fspath(path)) if isinstance(path, str | os.PathLike) else repr(path)
        raise StudyError(
            source,
            "maneuver",
            "an optimisation study (optimize section); this is a maneuver study: run it "
            "with vacts simulate",
            None,
            show_got=False,
        )


def load_optimization(path: str | os.PathLike) -> OptimizationStudy:
    """Load and validate an optimisation study (see the module docstring).

    Raises
    ------
    StudyError
        One line ``STUDY_FILE: key.path: expected X, got Y`` (unknown metric, bounds outside
        the schema's range, ``choices`` on a numeric key, ``eq`` on a float metric, a
        variable that is also in ``set`` or ``sweep``, ...), before anything is computed.
    """
    _refuse_maneuver(path)
    study = load_study(path)
    source = study.source
    raw = study.raw.get("optimize")
    if raw is None:
        raise StudyError(
            source,
            "optimize",
            "an optimize section (variables, objectives, ...; a grid study runs with vacts run)",
            None,
            show_got=False,
        )
    err = _schema_error(raw, source)
    if err is not None:
        raise err
    for key in ("plots", "designs"):
        if study.raw.get(key):
            raise StudyError(
                source,
                key,
                "no plots or designs in an optimisation study (its report draws its own)",
                Prose(key),
            )
    system = study.system
    objectives = _objectives(raw["objectives"], system, source, "optimize.objectives")
    n_obj = len(objectives)
    method = _method(raw.get("method"), n_obj, source, "optimize.method")
    constraints = list(study.constraints)
    for i, c in enumerate(raw.get("constraints") or []):
        constraints.append(_parse_constraint_entry(c, system, source, f"optimize.constraints[{i}]"))
    if system.get("environment") is not None and not any(
        c.metric == "fits" and c.op == "eq" and c.value is True for c in constraints
    ):
        constraints.insert(0, Constraint("fits", "eq", True))  # SPEC §5: implied
    budget = int(raw.get("budget", 10_000))
    seed = int(raw.get("seed", 0))
    population = int(raw.get("population", 10))
    polish = bool(raw.get("polish", True))

    fixed = study.set
    for arch in raw.get("variables_by_architecture") or {}:
        if arch not in study.compare:
            raise StudyError(
                source,
                format_path(("optimize", "variables_by_architecture", arch)),
                f"an architecture the study compares (compare: {', '.join(study.compare)}; "
                f"add {arch} to compare or remove its variables)",
                arch,
            )
    common: dict[str, Variable] = {}
    for key, spec in (raw.get("variables") or {}).items():
        w = format_path(("optimize", "variables", key))
        common[key] = _parse_variable(key, spec, system, fixed, study.axes, source, w)
    variables: dict[str, tuple[Variable, ...]] = {}
    for arch in study.compare:
        mine = dict(common)
        for key, spec in ((raw.get("variables_by_architecture") or {}).get(arch) or {}).items():
            w = format_path(("optimize", "variables_by_architecture", arch, key))
            mine[key] = _parse_variable(key, spec, system, fixed, study.axes, source, w)
            if arch == "acts" and all(_winch_only(t) for t in mine[key].targets):
                raise StudyError(
                    source,
                    w,
                    "a parameter the ACTS has (it has no winches: a winch parameter changes "
                    "only the VACTS)",
                    Prose(key),
                )
        seen: dict[str, str] = {}
        for v in mine.values():
            for t in v.targets:
                for other, okey in seen.items():
                    if paths_overlap(t, other):
                        raise StudyError(
                            source,
                            format_path(("optimize", "variables", v.key)),
                            f"a variable that sets other parameters than {okey!r} (both set {t})",
                            Prose(v.key),
                        )
                seen[t] = v.key
        variables[arch] = tuple(mine.values())
        if not any(not v.categorical for v in variables[arch]):
            raise StudyError(
                source,
                "optimize.variables",
                f"at least one variable with bounds for architecture {arch}",
                Prose("none"),
            )

        def where_of(v: Variable, arch: str = arch) -> str:
            if v.key in common and common[v.key] is v:
                return format_path(("optimize", "variables", v.key))
            return format_path(("optimize", "variables_by_architecture", arch, v.key))

        _check_bounds(study, arch, variables[arch], where_of)
        n_comb = math.prod(len(v.choices) for v in variables[arch] if v.categorical)
        if n_comb > MAX_COMBINATIONS:
            raise StudyError(
                source,
                "optimize.variables",
                f"at most {MAX_COMBINATIONS} combinations of choices",
                Prose(f"{n_comb} combinations"),
            )
    min_budget = 10 * max(sum(not v.categorical for v in vs) for vs in variables.values())
    if budget < min_budget:
        raise StudyError(
            source,
            "optimize.budget",
            f"at least {min_budget} design evaluations (10 per variable)",
            budget,
        )

    fronts = []
    for i, f in enumerate(raw.get("fronts") or []):
        w = f"optimize.fronts[{i}]"
        fset = dict(f.get("set") or {})
        for fk in fset:
            try:
                ftargets = expand_path(system, fk, source=source)
            except ConfigError:
                continue  # override_system below says what is wrong with the key
            for v in (v for vs in variables.values() for v in vs):
                if any(paths_overlap(t, ft) for t in v.targets for ft in ftargets):
                    raise StudyError(
                        source,
                        format_path(("optimize", "fronts", i, "set", fk)),
                        f"a key path that no variable sets ({v.key!r} is a variable: "
                        "the front would optimise it, not keep this value)",
                        Prose(fk),
                    )
        try:
            fsys = (
                override_system(system, fset, source=source, label=f"{w}.set") if fset else system
            )
        except ConfigError as cerr:
            raise StudyError(source, f"{w}.set", cerr.expected, cerr.got) from None
        fobj = _objectives(
            f.get("objectives") or raw["objectives"], fsys, source, f"{w}.objectives"
        )
        if len(fobj) < 2:
            raise StudyError(
                source, f"{w}.objectives", "two or more objectives (a front)", len(fobj)
            )
        fcons = tuple(
            _parse_constraint_entry(c, fsys, source, f"{w}.constraints[{k}]")
            for k, c in enumerate(f.get("constraints") or [])
        )
        fbudget = int(f.get("budget", budget))
        if fbudget < min_budget:
            raise StudyError(
                source,
                f"{w}.budget",
                f"at least {min_budget} design evaluations (10 per variable)",
                fbudget,
            )
        fronts.append(
            Front(
                label=str(f["label"]),
                set=fset,
                system=fsys,
                objectives=fobj,
                budget=fbudget,
                method=str(f.get("method", "nsga2")),
                constraints=fcons,
            )
        )
    if len({f.label for f in fronts}) != len(fronts):
        raise StudyError(
            source, "optimize.fronts", "fronts with distinct labels", [f.label for f in fronts]
        )

    problems: list[Problem] = []
    n_points = study.size if study.axes else 1
    winch_axes = {a.key for a in study.axes if all(_winch_only(t) for t in a.targets)}
    canonical: dict[str, str] = {}
    for p in range(n_points):
        values = _point_values(study, p)
        _check_point(system, values, source)
        for arch in study.compare:
            seen = {k: v for k, v in values.items() if arch == "vacts" or k not in winch_axes}
            for k, comb in enumerate(_combinations(variables[arch])):
                ident = {"arch": arch, "choices": comb, "point": seen}
                key = json.dumps(ident, sort_keys=True, default=str)
                twin = canonical.setdefault(key, f"p{p:05d}-{arch}-c{k}")
                problems.append(
                    Problem(
                        pid=f"p{p:05d}-{arch}-c{k}",
                        index=len(problems),
                        kind="point",
                        label="",
                        point=p,
                        point_values=values,
                        architecture=arch,
                        combination=comb,
                        variables=tuple(v for v in variables[arch] if not v.categorical),
                        objectives=objectives,
                        constraints=tuple(constraints),
                        method=method,
                        budget=budget,
                        seed=_seed(seed, ident),
                        population=population,
                        polish=polish and method == "de",
                        system=_with_choices(system, comb, source),
                        group=_group("point", arch, comb, values),
                        twin_of=None if twin == f"p{p:05d}-{arch}-c{k}" else twin,
                    )
                )
        if len(problems) > MAX_PROBLEMS:
            raise StudyError(
                source, "sweep", f"at most {MAX_PROBLEMS} optimisations", Prose(f"{len(problems)}+")
            )
    for f in fronts:
        for arch in study.compare:
            for k, comb in enumerate(_combinations(variables[arch])):
                ident = {"front": f.label, "arch": arch, "choices": comb}
                problems.append(
                    Problem(
                        pid=f"front-{f.label}-{arch}-c{k}",
                        index=len(problems),
                        kind="front",
                        label=f.label,
                        point=None,
                        point_values={},
                        architecture=arch,
                        combination=comb,
                        variables=tuple(v for v in variables[arch] if not v.categorical),
                        objectives=f.objectives,
                        constraints=(*constraints, *f.constraints),
                        method=f.method,
                        budget=f.budget,
                        seed=_seed(seed, ident),
                        population=population,
                        polish=False,
                        system=_with_choices(f.system, comb, source),
                        group=_group(f"front-{f.label}", arch, comb, {}),
                    )
                )
    return OptimizationStudy(
        study=study,
        variables=variables,
        objectives=objectives,
        constraints=tuple(constraints),
        method=method,
        budget=budget,
        seed=seed,
        population=population,
        polish=polish,
        fronts=tuple(fronts),
        problems=tuple(problems),
    )
