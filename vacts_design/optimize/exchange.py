"""Designs exchanged between the optimisations of one group.

The problems of a group (:mod:`vacts_design.optimize.evaluate`) share their variables,
objectives and constraints and differ only in the numbers of their grid point — in a
constrained-space study, the walls of their space.  The design one of them ends with is a
candidate for all the others: evaluated there, it may be admissible and better than what
that problem's own optimisation found (a design found in a narrow corridor fits every wider
one and keeps its γ; :mod:`vacts_design.optimize.nesting`).  :func:`exchange` evaluates every
candidate in every problem of the group, in one batch, and gives each problem the best
admissible design it sees (Lampinen's rule, :func:`~vacts_design.optimize.engines.better`),
its own unless another's is better by more than :data:`TOLERANCE`.  Deterministic: the
candidates come from the problems' results alone, so ``--jobs`` and ``--resume`` give the
same picks.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .engines import better
from .evaluate import evaluate_rows
from .spec import Problem

__all__ = ["MAX_ROWS", "TOLERANCE", "Exchange", "exchange"]

#: Another problem's design replaces a problem's own when its objective is better by more
#: than this (in the objective's unit: N for γ); closer, the problem keeps its own.
TOLERANCE = 1e-9
#: Rows evaluated per group at most (problems × candidates); beyond, the candidates are the
#: designs of the problems with the best own objectives (admissible first).
MAX_ROWS = 1 << 18


@dataclass(frozen=True)
class Exchange:
    """What :func:`exchange` decided for the problems of one group (in their order)."""

    source: tuple[int, ...]  #: the problem whose design each problem takes (itself: its own)
    x: tuple[NDArray[np.float64], ...]  #: the design each problem takes
    own_values: tuple[NDArray[np.float64], ...]  #: objective values of its own design there
    candidates: int  #: distinct designs evaluated in every problem
    rows: int  #: rows evaluated

    @property
    def adopted(self) -> int:
        """Problems that took another problem's design."""
        return sum(1 for k, s in enumerate(self.source) if s != k)


def exchange(problems: Sequence[Problem], X: Sequence[NDArray], source: str) -> Exchange:
    """The best design each of ``problems`` (one group, one objective each) sees among the
    designs ``X[k]`` (shape ``(n_var,)``) every problem's optimisation ended with."""
    n = len(problems)
    own = [np.asarray(x, dtype=np.float64).reshape(-1) for x in X]
    # distinct designs, in the order of the first problem that found each
    first: dict[bytes, int] = {}
    for k, x in enumerate(own):
        first.setdefault(x.tobytes(), k)
    order = list(first.values())
    if n * len(order) > MAX_ROWS:  # the most promising designs, by their own evaluation
        mine = evaluate_rows([problems[k] for k in order], [own[k][None, :] for k in order], source)
        rank = sorted(
            range(len(order)),
            key=lambda i: (float(mine[i].violation[0]), float(mine[i].F[0, 0]), i),
        )
        keep = max(1, MAX_ROWS // n)
        order = sorted(order[i] for i in rank[:keep])
    cand = np.stack([own[k] for k in order])
    index = {own[k].tobytes(): i for i, k in enumerate(order)}
    evs = evaluate_rows(problems, [cand] * n, source)
    picks: list[int] = []
    xs: list[NDArray[np.float64]] = []
    own_values: list[NDArray[np.float64]] = []
    for k, ev in enumerate(evs):
        viol = ev.violation
        f = ev.F[:, 0]
        mine_i = index.get(own[k].tobytes())
        if mine_i is None:  # its own design was left out of the candidates: evaluate it
            extra = evaluate_rows([problems[k]], [own[k][None, :]], source)[0]
            f_own, v_own = float(extra.F[0, 0]), float(extra.violation[0])
            own_values.append(extra.values[0])
        else:
            f_own, v_own = float(f[mine_i]), float(viol[mine_i])
            own_values.append(ev.values[mine_i])
        best_i, best_f, best_v = None, f_own, v_own
        for i in range(len(order)):
            if i == mine_i:
                continue
            fi, vi = float(f[i]), float(viol[i])
            margin = best_f - TOLERANCE if best_v <= 0 and vi <= 0 else best_f
            if better(fi, vi, margin, best_v):
                best_i, best_f, best_v = i, fi, vi
        if best_i is None:
            picks.append(k)
            xs.append(own[k])
        else:
            picks.append(order[best_i])
            xs.append(cand[best_i])
    return Exchange(
        source=tuple(picks),
        x=tuple(xs),
        own_values=tuple(own_values),
        candidates=len(order),
        rows=n * len(order),
    )
