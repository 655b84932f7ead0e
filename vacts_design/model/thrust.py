"""Thrust space H: the thrust window of a multirotor for a required moment (eq. 33).

For a required body moment ``m = (mx, my, mz)`` the multirotor can produce any total thrust
``fz`` in ``[fz_min(m), fz_max(m)]`` with every propeller inside ``[f_min, f_max]`` (eq. 32):

    fz_max(m) = max  1ᵀ f_p   s.t.  M[1:] f_p = m,  f_min ≤ f_p ≤ f_max        (eq. 33)

and fz_min the corresponding minimum.  For four propellers with an invertible allocation
matrix (``plus``, ``x`` and most custom quads) the moment rows fix every propeller up to a
common shift, ``f_p = fz·b + A m`` with ``[b | A] = M⁻¹``, so the window is the intersection
of four intervals: the **closed form** used on the fast path.  Any other layout goes through
the **LP** (HiGHS via scipy), which is also the test oracle of the closed form.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..base.errors import ComputationError, VactsError

__all__ = [
    "ThrustModel",
    "thrust_window_closed_form",
    "thrust_window_lp",
]


def _closed_form_factors(M: NDArray[np.float64]) -> tuple[NDArray, NDArray]:
    Minv = np.linalg.inv(M)
    return Minv[..., :, 0], Minv[..., :, 1:]


def thrust_window_closed_form(
    M: ArrayLike, moment: ArrayLike, thrust_min: ArrayLike, thrust_max: ArrayLike
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Closed-form thrust window of a four-propeller multirotor (eq. 33).

    Parameters
    ----------
    M : array_like, shape (..., 4, 4)
        Invertible allocation matrix of eq. (29).
    moment : array_like, shape (..., 3)
        Required body moment about the centroid, N·m.
    thrust_min, thrust_max : array_like, shape (...)
        Per-propeller bounds, N.

    Returns
    -------
    fz_min, fz_max : ndarray, shape (...)
        The window; ``fz_min > fz_max`` means the moment cannot be produced.
    """
    b, A = _closed_form_factors(np.asarray(M, dtype=float))
    return _window_from_factors(b, A, moment, thrust_min, thrust_max)


def _window_from_factors(b, A, moment, thrust_min, thrust_max):
    moment = np.asarray(moment, dtype=float)
    a = np.einsum("...kj,...j->...k", A, moment)
    fmin = np.asarray(thrust_min, dtype=float)[..., None]
    fmax = np.asarray(thrust_max, dtype=float)[..., None]
    with np.errstate(divide="ignore", invalid="ignore"):
        t1 = (fmin - a) / b
        t2 = (fmax - a) / b
    lo_k = np.minimum(t1, t2)
    hi_k = np.maximum(t1, t2)
    # A propeller whose thrust does not depend on fz (b_k = 0) only checks a_k in bounds.
    flat = np.abs(b) < 1e-12 * np.max(np.abs(b), axis=-1, keepdims=True)
    if np.any(flat):
        inside = (a >= fmin) & (a <= fmax)
        lo_k = np.where(flat, np.where(inside, -np.inf, np.inf), lo_k)
        hi_k = np.where(flat, np.where(inside, np.inf, -np.inf), hi_k)
    lo, hi = lo_k.max(axis=-1), hi_k.min(axis=-1)
    inverted = fmin[..., 0] > fmax[..., 0]  # no propeller thrust at all: empty window
    if np.any(inverted):
        lo = np.where(inverted, np.inf, lo)
        hi = np.where(inverted, -np.inf, hi)
    return lo, hi


def thrust_window_lp(
    M: ArrayLike, moment: ArrayLike, thrust_min: ArrayLike, thrust_max: ArrayLike
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Thrust window by linear programming (eq. 33), any number of propellers.

    The general path and the oracle of :func:`thrust_window_closed_form`.  Loops over the
    batch (one HiGHS LP pair per design), so it is slow by design.

    Parameters
    ----------
    M : array_like, shape (..., 4, n_p)
    moment : array_like, shape (..., 3)
    thrust_min, thrust_max : array_like, shape (...)

    Returns
    -------
    fz_min, fz_max : ndarray, shape (...)
        ``fz_min = +inf, fz_max = -inf`` where the moment is impossible.
    """
    M = np.asarray(M, dtype=float)
    moment = np.asarray(moment, dtype=float)
    shape = np.broadcast_shapes(
        M.shape[:-2], moment.shape[:-1], np.shape(thrust_min), np.shape(thrust_max)
    )
    n_p = M.shape[-1]
    Mb = np.broadcast_to(M, shape + M.shape[-2:]).reshape(-1, 4, n_p)
    mb = np.broadcast_to(moment, shape + (3,)).reshape(-1, 3)
    lo_b = np.broadcast_to(np.asarray(thrust_min, float), shape).ravel()
    hi_b = np.broadcast_to(np.asarray(thrust_max, float), shape).ravel()
    out_lo = np.empty(len(Mb))
    out_hi = np.empty(len(Mb))
    for i in range(len(Mb)):
        c = Mb[i, 0]
        bounds = list(zip(np.full(n_p, lo_b[i]), np.full(n_p, hi_b[i]), strict=True))
        res: list[float | None] = []
        for sign in (1.0, -1.0):
            r = _linprog()(sign * c, A_eq=Mb[i, 1:], b_eq=mb[i], bounds=bounds, method="highs")
            if r.status == 2:  # infeasible: the moment cannot be produced
                res.append(None)
            elif r.status != 0:
                raise ComputationError(f"thrust-window LP failed: {r.message}")
            else:
                res.append(sign * r.fun)
        if res[0] is None:
            out_lo[i], out_hi[i] = np.inf, -np.inf
        else:
            out_lo[i], out_hi[i] = res[0], res[1]
    return out_lo.reshape(shape), out_hi.reshape(shape)


def _linprog():
    """scipy's linprog, imported on first use (the closed-form fast path never needs it)."""
    from scipy.optimize import linprog

    return linprog


@dataclass(frozen=True)
class ThrustModel:
    """Thrust window evaluator of one multirotor slot across a batch of designs.

    With ``method='auto'`` the closed form is used when the layout has four propellers and
    an invertible allocation matrix for every design, else the LP; ``'lp'`` forces the LP
    (the oracle used by the tests and benchmarks).

    Parameters
    ----------
    M : ndarray, shape (B, 4, n_p)
        Allocation matrices (eq. 29).
    thrust_min, thrust_max : ndarray, shape (B,)
        Per-propeller bounds, N.
    """

    M: NDArray[np.float64]
    thrust_min: NDArray[np.float64]
    thrust_max: NDArray[np.float64]
    method: str = "auto"

    @property
    def closed_form(self) -> bool:
        """Whether the fast closed form applies to every design."""
        return self.factors is not None

    @property
    def factors(self) -> tuple[NDArray[np.float64], NDArray[np.float64]] | None:
        """``(b, A)`` with ``[b | A] = M⁻¹`` per design (closed form), or None (LP path)."""
        cached = self.__dict__.get("_cached_factors", False)
        if cached is not False:
            return cached
        factors: tuple[NDArray[np.float64], NDArray[np.float64]] | None = None
        if self.method not in ("auto", "lp"):
            raise VactsError(f"unknown thrust-window method {self.method!r}")
        if self.method == "auto" and self.M.shape[-1] == 4:
            # A sweep rarely changes the layout: then invert one matrix, not B.
            M = self.M
            same = bool(np.all(M == M[:1]))
            base = M[:1] if same else M
            with np.errstate(all="ignore"):
                try:
                    inv: NDArray[np.float64] | None = np.linalg.inv(base)  # type: ignore[assignment]  # numpy stubs: inv() is floating, not float64
                except np.linalg.LinAlgError:
                    inv = None
            if inv is not None:
                # condition number estimate in the max-row-sum norm
                cond = np.abs(base).sum(-1).max(-1) * np.abs(inv).sum(-1).max(-1)
                if np.all(np.isfinite(cond)) and np.all(cond < 1e10):
                    b, A = inv[..., :, 0], inv[..., :, 1:]
                    if same:
                        b = np.broadcast_to(b, (M.shape[0], 4))
                        A = np.broadcast_to(A, (M.shape[0], 4, 3))
                    factors = (b, A)
        object.__setattr__(self, "_cached_factors", factors)
        return factors

    @property
    def n_propellers(self) -> int:
        return int(self.M.shape[-1])

    def window(self, moment: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Thrust window for moments of shape ``(B, ..., 3)`` (extra axes broadcast)."""
        moment = np.asarray(moment, dtype=float)
        extra = moment.ndim - 2
        expand = (slice(None),) + (None,) * extra
        fmin = self.thrust_min[expand]
        fmax = self.thrust_max[expand]
        factors = self.factors
        if factors is not None:  # self.closed_form
            b, A = factors
            return _window_from_factors(b[expand], A[expand], moment, fmin, fmax)
        return thrust_window_lp(self.M[expand], moment, fmin, fmax)

    def total_max(self) -> NDArray[np.float64]:
        """Largest thrust with zero moment requirement ignored: ``n_p · f_max`` (N)."""
        return self.n_propellers * self.thrust_max
