"""Small batched geometry helpers: cable directions, rotations, cross-product matrices.

Every function broadcasts over leading axes: an argument of shape ``(..., 3)`` or ``(...,)``
returns an array with the same leading shape.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "cable_direction",
    "cable_direction_derivative",
    "rot_x",
    "rot_y",
    "rot_z",
    "rpy_matrix",
    "skew",
]


def cable_direction(azimuth: ArrayLike, inclination: ArrayLike) -> NDArray[np.float64]:
    """Unit cable vector ``u = [cφ sθ, sφ sθ, cθ]`` from payload towards multirotor (Sec. II-A).

    Parameters
    ----------
    azimuth, inclination : array_like
        φ and θ in **radians**, broadcast together.

    Returns
    -------
    ndarray, shape (..., 3)
    """
    phi = np.asarray(azimuth, dtype=float)
    theta = np.asarray(inclination, dtype=float)
    phi, theta = np.broadcast_arrays(phi, theta)
    st = np.sin(theta)
    return np.stack([np.cos(phi) * st, np.sin(phi) * st, np.cos(theta)], axis=-1)


def cable_direction_derivative(azimuth: ArrayLike, inclination: ArrayLike) -> NDArray[np.float64]:
    """Matrix ``C_i = [∂u/∂φ, ∂u/∂θ]`` of eq. (8), shape ``(..., 3, 2)``."""
    phi = np.asarray(azimuth, dtype=float)
    theta = np.asarray(inclination, dtype=float)
    phi, theta = np.broadcast_arrays(phi, theta)
    sp, cp, st, ct = np.sin(phi), np.cos(phi), np.sin(theta), np.cos(theta)
    zero = np.zeros_like(phi)
    col_phi = np.stack([-sp * st, cp * st, zero], axis=-1)
    col_theta = np.stack([cp * ct, sp * ct, -st], axis=-1)
    return np.stack([col_phi, col_theta], axis=-1)


def _rot(angle: ArrayLike, axis: int) -> NDArray[np.float64]:
    a = np.asarray(angle, dtype=float)
    c, s = np.cos(a), np.sin(a)
    out = np.zeros(a.shape + (3, 3))
    i, j = [k for k in range(3) if k != axis]
    out[..., axis, axis] = 1.0
    out[..., i, i] = c
    out[..., j, j] = c
    out[..., i, j] = -s
    out[..., j, i] = s
    return out


def rot_x(angle: ArrayLike) -> NDArray[np.float64]:
    """Rotation matrices about x by ``angle`` (radians), shape ``(..., 3, 3)``."""
    return _rot(angle, 0)


def rot_y(angle: ArrayLike) -> NDArray[np.float64]:
    """Rotation matrices about y by ``angle`` (radians), shape ``(..., 3, 3)``."""
    # _rot's (i, j) = (0, 2) ordering gives the transpose of the right-handed R_y.
    return np.swapaxes(_rot(angle, 1), -1, -2)


def rot_z(angle: ArrayLike) -> NDArray[np.float64]:
    """Rotation matrices about z by ``angle`` (radians), shape ``(..., 3, 3)``."""
    return _rot(angle, 2)


def rpy_matrix(rpy: ArrayLike) -> NDArray[np.float64]:
    """Rotation ``R = Rz(yaw) Ry(pitch) Rx(roll)`` from ``[roll, pitch, yaw]`` in radians."""
    rpy = np.asarray(rpy, dtype=float)
    return rot_z(rpy[..., 2]) @ rot_y(rpy[..., 1]) @ rot_x(rpy[..., 0])


def skew(v: ArrayLike) -> NDArray[np.float64]:
    """Cross-product matrix ``[v]×`` with ``[v]× w = v × w``, shape ``(..., 3, 3)``."""
    v = np.asarray(v, dtype=float)
    out = np.zeros(v.shape[:-1] + (3, 3))
    out[..., 0, 1] = -v[..., 2]
    out[..., 0, 2] = v[..., 1]
    out[..., 1, 0] = v[..., 2]
    out[..., 1, 2] = -v[..., 0]
    out[..., 2, 0] = -v[..., 1]
    out[..., 2, 1] = v[..., 0]
    return out
