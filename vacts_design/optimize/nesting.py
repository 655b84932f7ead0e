"""Nested spaces: each optimum checked against the optima of the spaces it contains.

A design that fits a space fits every space that contains it (no wall closer on any side,
the payload at the same place), and its capacity margin γ does not depend on the walls
(SPEC §5: the environment is a constraint on the formation, never a term of the wrench
model).  So, for one architecture, one choice and the same values of the other sweep axes,
the best admissible γ* of a space is at least the γ* of every space it contains.  Where an
optimisation ended below that, the optimiser missed the optimum of its space: the true best
margin there is at least the contained space's γ*, and the design that reaches it is the
one the contained space's optimisation found (read from the stored tables, nothing is
re-evaluated).

This holds for an objective that does not depend on the walls (``capacity_margin``, one
objective) under constraints that a larger space cannot break: ``fits = true``, limits on
the formation alone (``width_y``, ``clearance_min``, …) and lower limits on
``environment_margin`` (the distance to the nearest wall only grows).  :func:`applies` says
why a study is outside that.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["TOLERANCE", "NestingCheck", "Shortfall", "applies", "check_nesting"]

#: γ* below a contained space's by more than this (N) is a shortfall; closer, the two
#: optimisations found the same optimum up to rounding.
TOLERANCE = 1e-9

#: The bound columns of an optima row (``bound:<axis>_<side>``, m; ±inf: no wall).
_LOWER = ("bound:x_lower", "bound:y_lower", "bound:z_lower")
_UPPER = ("bound:x_upper", "bound:y_upper", "bound:z_upper")


@dataclass(frozen=True)
class Shortfall:
    """A space whose optimum is below that of a space it contains."""

    problem: str  #: the larger space's optimisation (``problem`` of optima.parquet)
    architecture: str
    key: tuple  #: values of the other sweep axes
    found: float | None  #: its γ* (N); None: no admissible design found
    bound: float  #: the largest γ* of a space it contains (N)
    source: str  #: that space's optimisation

    @property
    def gap(self) -> float:
        """How far the found γ* is below the bound (N; inf when nothing admissible was
        found)."""
        return math.inf if self.found is None else self.bound - self.found


@dataclass(frozen=True)
class NestingCheck:
    """What :func:`check_nesting` found."""

    pairs: int  #: (contained space with an admissible optimum, larger space) pairs compared
    spaces: int  #: spaces that contain at least one such space
    shortfalls: tuple[Shortfall, ...]  #: one per space below a contained one, largest gap first


def applies(study: Mapping[str, Any]) -> str | None:
    """None when the nesting argument holds for this optimisation study, else why not."""
    opt = study.get("optimize") or {}
    objectives = list(opt.get("objectives") or [])
    if [str(o.get("metric")) for o in objectives] != ["capacity_margin"]:
        return "its objectives are not γ alone"
    if str(objectives[0].get("sense", "max")) != "max":
        return "it minimises γ"
    for c in [*(study.get("constraints") or []), *(opt.get("constraints") or [])]:
        metric = str(c.get("metric"))
        if metric == "fits" and c.get("eq") is True and len(c) == 2:
            continue
        if metric == "environment_margin":
            if "le" in c or "eq" in c:
                return "it bounds environment_margin from above"
            continue
        if metric == "fits":
            return "it constrains fits otherwise than fits = true"
    return None


def _bounds(row: Mapping[str, Any], names: Sequence[str], missing: float) -> list[float]:
    out = []
    for n in names:
        v = row.get(n)
        out.append(missing if v is None or (isinstance(v, float) and math.isnan(v)) else float(v))
    return out


def check_nesting(
    rows: Sequence[Mapping[str, Any]], others: Sequence[str], tol: float = TOLERANCE
) -> NestingCheck:
    """Compare the optimum of every space with those of the spaces it contains.

    ``rows``: optima.parquet rows; the chosen one-objective optima (``kind == "point"``)
    count, grouped by architecture, choice and the values of ``others``.  Space A is inside
    space B when every wall of B is at A's or farther out and the payload is at the same
    height; a space is inside itself only as another row.
    """
    groups: dict[tuple, list[Mapping[str, Any]]] = {}
    for r in rows:
        if r.get("chosen") and r.get("kind") == "point":
            key = (str(r.get("architecture")), r.get("choices"), tuple(r.get(k) for k in others))
            groups.setdefault(key, []).append(r)
    pairs = spaces = 0
    found: list[Shortfall] = []
    for (arch, _choice, key), mine in sorted(groups.items(), key=lambda kv: str(kv[0])):
        lo = np.array([_bounds(r, _LOWER, -math.inf) for r in mine])
        hi = np.array([_bounds(r, _UPPER, math.inf) for r in mine])
        pz = np.array([float(r.get("payload_z") or 0.0) for r in mine])
        ok = np.array([bool(r.get("admissible")) for r in mine])
        gamma = np.array([float(r.get("capacity_margin_N", math.nan)) for r in mine])
        ok &= np.isfinite(gamma)
        # inside[i, j]: space i lies in space j (i's walls no farther out, same payload)
        inside = (lo[None, :, :] <= lo[:, None, :]).all(-1) & (
            hi[:, None, :] <= hi[None, :, :]
        ).all(-1)
        inside &= pz[:, None] == pz[None, :]
        np.fill_diagonal(inside, False)
        inside &= ok[:, None]  # only a contained space with an admissible optimum bounds
        pairs += int(inside.sum())
        has = inside.any(axis=0)
        spaces += int(has.sum())
        for j in np.flatnonzero(has):
            inner = np.flatnonzero(inside[:, j])
            i = int(inner[np.argmax(gamma[inner])])  # the first of equal bounds
            mine_j = gamma[j] if ok[j] else -math.inf
            if gamma[i] > mine_j + tol:
                found.append(
                    Shortfall(
                        problem=str(mine[j].get("problem")),
                        architecture=arch,
                        key=key,
                        found=float(gamma[j]) if ok[j] else None,
                        bound=float(gamma[i]),
                        source=str(mine[i].get("problem")),
                    )
                )
    found.sort(key=lambda s: (-s.gap, s.problem))
    return NestingCheck(pairs=pairs, spaces=spaces, shortfalls=tuple(found))
