"""Propeller space P (eq. 32) and the propeller-to-thrust/moment map of eq. (29).

A layout is a set of propeller positions in the multirotor frame F_j (origin at the
centroid J, z up along the thrust) and spin directions ``s_k = ±1``.  Propeller k produces
a thrust ``f_k`` along z_B and a drag moment ``κ s_k f_k`` about z_B (κ = k_m / k_f, eqs. 27-28),
so the total body wrench is

    fz = Σ f_k,   mx = Σ y_k f_k,   my = -Σ x_k f_k,   mz = κ Σ s_k f_k.

The ``plus`` layout reproduces eq. (29) exactly: propeller 1 on +x, 2 on +y, 3 on -x,
4 on -y, spins (-1, +1, -1, +1).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..base.errors import ConfigError

__all__ = ["LAYOUTS", "allocation_matrix", "layout_geometry", "propeller_corners"]

LAYOUTS = ("plus", "x", "custom")
_SPINS4 = np.array([-1.0, 1.0, -1.0, 1.0])


def layout_geometry(
    layout: str,
    arm_length: ArrayLike = 0.17,
    propellers: list[dict[str, Any]] | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Propeller positions ``(..., n_p, 3)`` and spins ``(n_p,)`` of a layout.

    Parameters
    ----------
    layout : {'plus', 'x', 'custom'}
        ``plus``: arms along ±x, ±y (eq. 29); ``x``: arms at 45° + k·90°; ``custom``: the
        given ``propellers`` list of ``{position: [x, y, z], spin: ±1}`` (arm length unused).
    arm_length : array_like
        Distance r from the centroid to each propeller, m (batched).
    propellers : list of dict, optional
        Required for ``custom``.
    """
    r = np.asarray(arm_length, dtype=float)
    if layout == "plus":
        angles = np.deg2rad([0.0, 90.0, 180.0, 270.0])
    elif layout == "x":
        angles = np.deg2rad([45.0, 135.0, 225.0, 315.0])
    elif layout == "custom":
        if not propellers:
            raise ConfigError("<layout>", "propellers", "a non-empty list for layout 'custom'")
        pos = np.array([p["position"] for p in propellers], dtype=float)
        spins = np.array([p["spin"] for p in propellers], dtype=float)
        return np.broadcast_to(pos, r.shape + pos.shape).copy(), spins
    else:
        raise ConfigError("<layout>", "layout", f"one of {', '.join(LAYOUTS)}", layout)
    unit = np.stack([np.cos(angles), np.sin(angles), np.zeros(4)], axis=-1)
    unit[np.abs(unit) < 1e-15] = 0.0
    return r[..., None, None] * unit, _SPINS4.copy()


def allocation_matrix(
    positions: ArrayLike, spins: ArrayLike, kappa: ArrayLike
) -> NDArray[np.float64]:
    """Matrix ``M`` with ``[fz, mx, my, mz] = M f_p`` (eq. 29), shape ``(..., 4, n_p)``.

    Parameters
    ----------
    positions : array_like, shape (..., n_p, 3)
        Propeller positions in F_j, m.
    spins : array_like, shape (n_p,) or (..., n_p)
        Spin directions (+1 / -1); the drag moment of propeller k is ``κ s_k f_k``.
    kappa : array_like, shape (...)
        κ = k_m / k_f, m.
    """
    pos = np.asarray(positions, dtype=float)
    spins = np.asarray(spins, dtype=float)
    kappa = np.asarray(kappa, dtype=float)
    shape = np.broadcast_shapes(pos.shape[:-2], kappa.shape, spins.shape[:-1])
    n_p = pos.shape[-2]
    out = np.empty(shape + (4, n_p))
    out[..., 0, :] = 1.0
    out[..., 1, :] = pos[..., :, 1]
    out[..., 2, :] = -pos[..., :, 0]
    out[..., 3, :] = kappa[..., None] * spins
    return out


def propeller_corners(n_p: int, thrust_min: float, thrust_max: float) -> NDArray[np.float64]:
    """The 2^n_p corners of one multirotor's propeller hypercube (eq. 32), shape (2^n_p, n_p)."""
    bits = (np.arange(2**n_p)[:, None] >> np.arange(n_p)[None, :]) & 1
    return np.where(bits == 1, thrust_max, thrust_min).astype(float)
