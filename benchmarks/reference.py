"""Reference (slow, per-design) computations the benchmark compares the batched core with.

* :func:`lp_system` — a :class:`~vacts_design.model.system.SystemBatch` whose multirotors use the LP
  thrust window (``ThrustModel(method='lp')``) instead of the closed form; without the
  closed form the tension search runs on the numpy engine, so this is "the per-design way":
  one HiGHS LP pair per multirotor per tension sample.
* :func:`evaluate_point_lp` — one design through the project's per-design API on that path.
* :func:`hyperplane_shift` — an independent per-design hyperplane shifting (Gouttefarde &
  Krut 2010) in plain numpy, the same algorithm as pycapacity's
  ``hyper_plane_shift_method`` (SVD null space of every (d-1)-subset of generators), used
  when pycapacity is not installed (tests) and to cross-check it.
* :func:`margin_from_hrep` — the capacity margin of interior points from an H-representation.
* :func:`random_margin_problems` — random wrench matrices, tension boxes and required
  wrenches strictly inside the available wrench set.
"""

from __future__ import annotations

import dataclasses
import itertools
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "evaluate_point_lp",
    "hyperplane_shift",
    "lp_system",
    "margin_from_hrep",
    "random_margin_problems",
]


def lp_system(sysb):
    """The same batch with every multirotor's thrust window forced to the LP."""
    mrs = tuple(
        dataclasses.replace(ms, thrust=dataclasses.replace(ms.thrust, method="lp"), _cache={})
        for ms in sysb.multirotors
    )
    return dataclasses.replace(sysb, multirotors=mrs)


def evaluate_point_lp(
    system: dict,
    overrides: Mapping[str, Any],
    metrics: Sequence[str],
    source: str = "<system>",
):
    """One design evaluated with the LP thrust window.

    ``overrides``: key path → array of length 1 (as :meth:`vacts_design.study.spec.Study.overrides`
    gives for one point).  Mirrors
    :func:`vacts_design.model.pipeline.evaluate_point` (a batch of one)
    but goes through :func:`~vacts_design.model.system.build_system` so the thrust models can be
    swapped, then :func:`~vacts_design.model.pipeline.evaluate_batch` on the prebuilt batch; the
    results columns are built too, as the runner does.
    """
    from vacts_design.model.pipeline import evaluate_batch
    from vacts_design.model.system import build_system

    sysb = lp_system(build_system(system, overrides, size=1, source=source))
    res = evaluate_batch(sysb, metrics=metrics)
    if any(ms.thrust.closed_form for ms in res.system.multirotors):
        raise RuntimeError("the LP thrust window was not forced")
    res.columns(metrics)
    return res


# --------------------------------------------------------------------------------------
# zonotope margins without vacts_design.model.margin
# --------------------------------------------------------------------------------------
def hyperplane_shift(
    A: NDArray, x_min: NDArray, x_max: NDArray, tol: float = 1e-15
) -> tuple[NDArray, NDArray]:
    """H-representation ``H y ≤ d`` of ``{A x : x_min ≤ x ≤ x_max}`` by hyperplane shifting.

    For every (d-1)-subset of columns of rank d-1, the unit normal ``c`` (last right
    singular vector of the subset's transpose) gives the two facets ``±c``, with offsets
    from the support function ``Σ_k max(c·a_k x_min_k, c·a_k x_max_k)``.  Normals closer
    than ``tol`` to one already found are skipped (as pycapacity does).
    """
    A = np.asarray(A, dtype=float)
    d, m = A.shape
    lo = np.asarray(x_min, dtype=float).ravel()
    hi = np.asarray(x_max, dtype=float).ravel()
    H: list[NDArray] = []
    off: list[float] = []
    for comb in itertools.combinations(range(m), d - 1):
        Ws = A[:, comb]
        _, s, vt = np.linalg.svd(Ws.T)
        rank = int(np.sum(s > max(Ws.shape) * np.finfo(float).eps * (s[0] if len(s) else 0)))
        if d - rank != 1:
            continue
        c = vt[-1]
        if H and np.min(np.linalg.norm(np.asarray(H) - c, axis=1)) < tol:
            continue
        g = c @ A
        H.append(c)
        off.append(float(np.sum(np.maximum(g * lo, g * hi))))
        H.append(-c)
        off.append(float(-np.sum(np.minimum(g * lo, g * hi))))
    return np.asarray(H).reshape(-1, d), np.asarray(off)


def margin_from_hrep(H: NDArray, d: NDArray, points: NDArray) -> float:
    """Capacity margin of points inside ``{H y ≤ d}``: the smallest facet slack over the
    points and facets (rows normalised), i.e. the distance to the boundary when every point is
    inside (negative values are facet violations, a lower bound of the distance outside)."""
    H = np.asarray(H, dtype=float).reshape(-1, np.shape(points)[-1])
    d = np.asarray(d, dtype=float).ravel()
    norms = np.linalg.norm(H, axis=1)
    P = np.atleast_2d(np.asarray(points, dtype=float))
    slack = (d[None, :] - P @ H.T) / norms[None, :]
    return float(slack.min())


def random_margin_problems(
    d: int, m: int, B: int, seed: int = 0
) -> tuple[NDArray, NDArray, NDArray, NDArray]:
    """Random zonotope-margin problems: ``W (B, d, m)``, ``lo, hi (B, m)``, ``p (B, 1, d)``.

    Generators are random unit vectors (cable-like: positive vertical component for the force
    rows) times a random gain, tension boxes ``[lo, hi]`` with ``0 ≤ lo < hi``, and the
    required wrench ``p = W t*`` for a ``t*`` drawn in the middle 60 % of the box, so that it
    is strictly inside W_a (the hyperplane-shifting case that pycapacity covers).
    """
    rng = np.random.default_rng(seed)
    W = rng.normal(size=(B, d, m))
    W[:, 2, :] = np.abs(W[:, 2, :]) + 0.3
    W /= np.linalg.norm(W, axis=1, keepdims=True)
    W *= rng.uniform(0.5, 1.5, size=(B, 1, m))
    lo = rng.uniform(0.0, 2.0, size=(B, m))
    hi = lo + rng.uniform(5.0, 20.0, size=(B, m))
    frac = rng.uniform(0.2, 0.8, size=(B, m))
    t = lo + frac * (hi - lo)
    p = np.einsum("bdm,bm->bd", W, t)[:, None, :]
    return W, lo, hi, p
