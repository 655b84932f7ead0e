"""Whole generations of many problems through one batched evaluation.

Problems of one *group* (same architecture, combination of choices and text values: one
system structure) differ only in numbers — their variables and the sweep values of their
grid point (the walls of their space) — so the rows of all of them go through a single
:func:`~vacts_design.model.pipeline.evaluate_batch` call.  A design's numbers do not depend
on the batch it is evaluated in (elementwise arithmetic and per-design kernels), so a
problem gives the same result alone or beside others.

For each row the optimisers see:

``F`` (rows, objectives)
    Energies to minimise (``-value`` for ``sense: max``); a value that could not be
    computed is :data:`NAN_ENERGY`.
``G`` (rows, constraints + 1)
    Scaled violations ``G ≤ 0`` (:func:`vacts_design.model.constraints.violations`), clipped
    to ±:data:`G_CLIP`; the last column is 1 where the design could not be evaluated
    (status ``error`` or an objective that is NaN), else 0: constraints, not penalties.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..model.constraints import metric_group, metric_values, violations
from ..model.pipeline import BatchResult, evaluate_batch
from .spec import Problem

__all__ = ["G_CLIP", "NAN_ENERGY", "Evaluation", "evaluate_rows", "metrics_of", "overrides_of"]

#: Energy of a design whose objective is NaN (it is also infeasible: last column of G).
NAN_ENERGY = 1e30
#: Violations are clipped to [-G_CLIP, G_CLIP] (an infinite margin is just "far inside").
G_CLIP = 1e6
#: Rows per evaluate_batch call.
MAX_ROWS = 32_768


@dataclass(frozen=True)
class Evaluation:
    """What the optimisers see of the rows of one problem (see the module docstring)."""

    F: NDArray[np.float64]
    G: NDArray[np.float64]
    values: NDArray[np.float64]  # objective values as the metric gives them (rows, objectives)

    @property
    def feasible(self) -> NDArray[np.bool_]:
        return np.asarray((self.G <= 0).all(axis=1))

    @property
    def violation(self) -> NDArray[np.float64]:
        return np.maximum(self.G, 0.0).sum(axis=1)


def metrics_of(problem: Problem) -> list[str]:
    """The metric groups a problem's objectives and constraints need."""
    out = ["capacity_margin"]
    for name in [o.metric for o in problem.objectives] + [c.metric for c in problem.constraints]:
        g = metric_group(name)
        if g is not None and g not in out:
            out.append(g)
    if problem.system.get("environment") is not None and "geometry" not in out:
        out.append("geometry")
    return out


def overrides_of(problems: Sequence[Problem], X: Sequence[NDArray]) -> dict[str, NDArray]:
    """Per-row overrides of rows ``X[k]`` (shape (n_k, n_var)) of ``problems[k]``: the
    variables and the numeric sweep values of each problem's grid point."""
    rows = [
        np.asarray(x, dtype=np.float64).reshape(len(x), p.n_var)
        for p, x in zip(problems, X, strict=True)
    ]
    return _overrides(problems, np.concatenate(rows), np.array([len(x) for x in rows]))


def _overrides(problems: Sequence[Problem], allx: NDArray, counts: NDArray) -> dict[str, NDArray]:
    """:func:`overrides_of` of rows ``allx`` (rows, n_var), the first ``counts[0]`` of them
    of ``problems[0]``, the next ``counts[1]`` of ``problems[1]``, ...: one column per
    variable, each sweep value repeated per problem (no Python loop over rows)."""
    p0 = problems[0]
    out: dict[str, NDArray] = {}
    for k, v in enumerate(p0.variables):
        out[v.key] = np.ascontiguousarray(allx[:, k])
    for key, value in p0.point_values.items():
        if isinstance(value, str):
            arr = np.empty(1, dtype=object)
            arr[0] = value
            out[key] = arr  # a text value: the same for the whole group
            continue
        per = np.array([p.point_values[key] for p in problems], dtype=np.float64)
        out[key] = np.repeat(per.reshape(len(problems), *np.shape(value)), counts, axis=0)
    return out


def _evaluate(problem: Problem, ov: dict[str, NDArray], n: int, source: str) -> BatchResult:
    return evaluate_batch(
        problem.system,
        ov,
        size=n,
        architecture=problem.architecture,
        metrics=metrics_of(problem),
        source=source,
    )


def evaluation_of(problem: Problem, res: BatchResult) -> Evaluation:
    """F, G and objective values of every row of ``res`` for ``problem``."""
    n = res.size
    values = np.empty((n, len(problem.objectives)))
    F = np.empty_like(values)
    for k, o in enumerate(problem.objectives):
        v = np.asarray(metric_values(res, o.metric), dtype=np.float64)
        values[:, k] = v
        F[:, k] = o.energy(v)
    bad = ~np.isfinite(F).all(axis=1) | (res.status == "error")
    F = np.where(np.isfinite(F), F, NAN_ENERGY)
    G = np.zeros((n, len(problem.constraints) + 1))
    if problem.constraints:
        G[:, :-1] = np.clip(violations(res, problem.constraints), -G_CLIP, G_CLIP)
    G[:, -1] = np.where(bad, 1.0, 0.0)
    return Evaluation(F=F, G=G, values=values)


def evaluate_rows(
    problems: Sequence[Problem], X: Sequence[NDArray], source: str = "<study>"
) -> list[Evaluation]:
    """Evaluate rows ``X[k]`` of ``problems[k]`` (all of one group) in as few batches as
    possible; one :class:`Evaluation` per problem."""
    sizes = [len(x) for x in X]
    total = sum(sizes)
    if total == 0:
        return [evaluation_of_empty(p) for p in problems]
    parts: list[Evaluation] = []
    # cut the rows into batches of at most MAX_ROWS (a problem may span two)
    flat_p = np.repeat(np.arange(len(problems)), sizes)
    flat_x = [
        np.asarray(x, dtype=np.float64).reshape(len(x), p.n_var)
        for p, x in zip(problems, X, strict=True)
    ]
    allx = np.concatenate(flat_x) if flat_x else np.zeros((0, problems[0].n_var))
    for start in range(0, total, MAX_ROWS):
        stop = min(start + MAX_ROWS, total)
        # the problems of these rows, in order (flat_p ascends), and how many rows each has
        present, counts = np.unique(flat_p[start:stop], return_counts=True)
        sub_p = [problems[i] for i in present]
        ov = _overrides(sub_p, allx[start:stop], counts)
        res = _evaluate(sub_p[0], ov, stop - start, source)
        parts.append(evaluation_of(sub_p[0], res))
    F = np.concatenate([e.F for e in parts])
    G = np.concatenate([e.G for e in parts])
    V = np.concatenate([e.values for e in parts])
    out = []
    offset = 0
    for n in sizes:
        out.append(
            Evaluation(
                F=F[offset : offset + n], G=G[offset : offset + n], values=V[offset : offset + n]
            )
        )
        offset += n
    return out


def evaluation_of_empty(problem: Problem) -> Evaluation:
    k = len(problem.objectives)
    return Evaluation(
        F=np.zeros((0, k)), G=np.zeros((0, len(problem.constraints) + 1)), values=np.zeros((0, k))
    )
