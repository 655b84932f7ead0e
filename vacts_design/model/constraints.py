"""Constraints on the metrics of a batch: which designs are admissible, and by how much the
others miss (pure; used by the study runner and the optimiser).

A constraint is ``metric ≥ value``, ``metric ≤ value`` or ``metric == value`` (booleans:
``fits``, ``feasible``), ``metric`` a results column base name (``capacity_margin``,
``clearance_min``, ``tension_max[0]``, ``width_y``, ...; :func:`metric_values`).

- :func:`apply_constraints`: designs that break one get the status ``excluded`` with a
  reason naming it (they keep every number; ``error`` rows stay ``error``); a value that
  could not be computed (NaN: a multirotor that cannot hover has no γ) breaks nothing, its
  design is already ``infeasible``.
- :func:`violations`: the scaled violation ``G ≤ 0`` of each constraint (an optimiser's
  constraint functions): ``(value - bound) / scale`` with the sign that makes ``G > 0``
  outside, ``scale = max(|bound|, 1)`` in the metric's unit; ``fits == true`` is the
  continuous ``fit_violation`` in m (:mod:`vacts_design.model.formation`), so that a search
  can follow it back inside; a boolean constraint otherwise is 0 or 1.  NaN values count as
  a violation of 1e3 (a search must leave them).
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from ..base.coded import Coded
from .formation import GEOMETRY_METRICS

if TYPE_CHECKING:  # the module stays light: study files import it to validate constraints
    from .pipeline import BatchResult

__all__ = [
    "BOOLEAN_METRICS",
    "GEOMETRY_METRICS",
    "Constraint",
    "apply_constraints",
    "metric_group",
    "metric_values",
    "violations",
]

#: Metrics that are true or false (the only ones ``eq`` applies to).
BOOLEAN_METRICS = ("fits", "feasible")
#: Violation standing for a value that could not be computed.
NAN_VIOLATION = 1e3

#: Metric base name → (metric group a run must compute for it, index kind: None | cable |
#: multirotor).
_BASES: dict[str, tuple[str | None, str | None]] = {
    "capacity_margin": ("capacity_margin", None),
    "tension_min": ("tension_bounds", "cable"),
    "tension_max": ("tension_bounds", "cable"),
    "thrust_window_min": ("thrust_windows", "multirotor"),
    "thrust_window_max": ("thrust_windows", "multirotor"),
    "thrust": ("thrust_windows", "multirotor"),
    "manipulability": ("manipulability", None),
    "reciprocal_manipulability": ("reciprocal_manipulability", None),
    "wrench_volume": ("wrench_volume", None),
    "feasible": (None, None),
    **{g: ("geometry", None) for g in GEOMETRY_METRICS},
}
_NAME = re.compile(r"^([a-z_]+?)(?:_(?:N[36]?|m))?(?:\[(\d+)\])?$")


def _parse(name: str) -> tuple[str, int | None]:
    m = _NAME.match(name.strip())
    if m is None or m.group(1) not in _BASES:
        raise KeyError(name)
    return m.group(1), None if m.group(2) is None else int(m.group(2))


def metric_group(name: str) -> str | None:
    """The metric group (:data:`vacts_design.model.pipeline.METRICS`) that computes the numeric
    or boolean metric ``name`` (None: always there); KeyError for an unknown name."""
    return _BASES[_parse(name)[0]][0]


@dataclass(frozen=True)
class Constraint:
    """``metric op value``; ``op`` one of ``ge``, ``le``, ``eq``."""

    metric: str
    op: str
    value: float | bool

    @property
    def text(self) -> str:
        sym = {"ge": ">=", "le": "<=", "eq": "=="}[self.op]
        v = self.value
        shown = str(v).lower() if isinstance(v, bool) else f"{float(v):g}"
        return f"{self.metric} {sym} {shown}"


def metric_values(res: BatchResult, name: str) -> NDArray:
    """The values of metric ``name`` for every design of ``res`` (shape (B,)); KeyError if
    ``res`` did not compute it."""
    base, index = _parse(name)
    if base == "capacity_margin":
        return res.capacity_margin
    if base == "feasible":
        return res.feasible
    if base in GEOMETRY_METRICS:
        if res.geometry is None:
            raise KeyError(
                f"{name}: the geometry was not computed (a config without an environment "
                "computes it only with evaluate_batch(..., metrics=[..., 'geometry']))"
            )
        return res.geometry.metric(base)
    t = res.tension
    arrays = {
        "tension_min": t.lo,
        "tension_max": t.hi,
        "thrust_window_min": t.thrust_window[..., 0],
        "thrust_window_max": t.thrust_window[..., 1],
        "thrust": t.thrust,
    }
    if base in arrays:
        if index is None or index >= arrays[base].shape[1]:
            raise KeyError(name)
        return arrays[base][:, index]
    if base in ("manipulability", "reciprocal_manipulability"):
        if res.manipulability is None:
            raise KeyError(name)
        if base == "manipulability":
            return res.manipulability
        with np.errstate(divide="ignore"):
            return 1.0 / res.manipulability
    if res.wrench_volume is None:
        raise KeyError(name)
    return res.wrench_volume


def _broken(values: NDArray, c: Constraint) -> NDArray[np.bool_]:
    if c.op == "eq":
        return np.asarray(values, dtype=bool) != bool(c.value)
    v = np.asarray(values, dtype=np.float64)
    with np.errstate(invalid="ignore"):
        return v < float(c.value) if c.op == "ge" else v > float(c.value)


def apply_constraints(res: BatchResult, constraints: Sequence[Constraint]) -> BatchResult:
    """``res`` with the designs that break a constraint ``excluded`` (see the module
    docstring); the reason of the first constraint broken (``fits == true``: the formation's
    own reason, e.g. ``excluded: multirotors 1 and 2 collide``)."""
    if not constraints:
        return res
    B = res.size
    if res.exclusion is not None:
        codes = res.exclusion.codes.copy()
        labels = [str(x) for x in res.exclusion.labels]
    else:
        codes, labels = np.zeros(B, np.intp), [""]
    for c in constraints:
        bad = _broken(metric_values(res, c.metric), c) & (codes == 0)
        if not bad.any():
            continue
        if c.metric == "fits" and c.value is True and res.geometry is not None:
            ex = res.geometry.exclusion
            offset = len(labels)
            labels.extend(str(x) for x in ex.labels)
            codes = np.where(bad, ex.codes + offset, codes)
        else:
            labels.append(f"excluded: constraint {c.text} not met")
            codes = np.where(bad, len(labels) - 1, codes)
    status = np.where((codes != 0) & (res.status != "error"), "excluded", res.status)
    status = status.astype(res.status.dtype)
    codes = np.where(res.status == "error", 0, codes)
    # compact the labels to those in use (label 0 stays '')
    used, inv = np.unique(np.concatenate([[0], codes]), return_inverse=True)
    exclusion = Coded(
        inv[1:].astype(np.intp), np.array([labels[int(u)] for u in used], dtype=object)
    )
    return replace(res, status=status, exclusion=exclusion)


def violations(res: BatchResult, constraints: Sequence[Constraint]) -> NDArray[np.float64]:
    """Scaled violations ``G`` of every constraint, shape (B, k); ``G ≤ 0`` where it holds."""
    B = res.size
    out = np.zeros((B, len(constraints)))
    for k, c in enumerate(constraints):
        geo = res.geometry
        if c.metric == "fits" and c.op == "eq" and geo is not None:
            out[:, k] = geo.fit_violation if c.value is True else np.where(geo.fits, 1.0, 0.0)
            continue
        values = metric_values(res, c.metric)
        if c.op == "eq":
            out[:, k] = np.where(np.asarray(values, bool) == bool(c.value), 0.0, 1.0)
            continue
        v = np.asarray(values, dtype=np.float64)
        bound = float(c.value)
        scale = max(abs(bound), 1.0)
        with np.errstate(invalid="ignore"):
            g = (bound - v) / scale if c.op == "ge" else (v - bound) / scale
        out[:, k] = np.where(np.isnan(g), NAN_VIOLATION, g)
    return out
