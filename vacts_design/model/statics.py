"""Quasi-static equilibrium of a multirotor (eqs. 20-21 at zero acceleration).

Thrust vector (eq. 20):  ``f_j = Σ_k t_k u_k + m_j 9.81 e_z``.
Attitude: body z along f_j, heading ψ by the differential-flatness construction
``x_C = [cψ, sψ, 0]``, ``y_B = z_B × x_C / ‖·‖``, ``x_B = y_B × z_B``.
Propeller moment about the centroid J, body frame (eq. 21):
``m_prop = -x_G × (m_j Rᵀ g) + Σ_k x_Ik × (t_k Rᵀ u_k)``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["attitude", "gravity_moment", "thrust_vector"]


def thrust_vector(
    cable_force: ArrayLike, mass: ArrayLike, gravity: ArrayLike = 9.81
) -> NDArray[np.float64]:
    """Thrust ``f_j = Σ t_k u_k + m_j g e_z`` (eq. 20, zero acceleration), shape (..., 3).

    Parameters
    ----------
    cable_force : array_like, shape (..., 3)
        ``Σ_k t_k u_k``, the pull of the multirotor's cables expressed as the tension times the
        world unit vector from payload to multirotor, N.
    mass : array_like, shape (...)
        m_j = m_q + s_j m_w, kg.
    gravity : array_like
        |g|, m/s².
    """
    f = np.array(cable_force, dtype=float, copy=True)
    f[..., 2] += np.asarray(mass, dtype=float) * np.asarray(gravity, dtype=float)
    return f


def attitude(thrust: ArrayLike, heading: ArrayLike) -> NDArray[np.float64]:
    """Attitude ``R_j = [x_B y_B z_B]`` with z_B along the thrust and heading ψ.

    Parameters
    ----------
    thrust : array_like, shape (..., 3)
        Thrust vector, world frame.
    heading : array_like, shape (...)
        ψ in radians.

    Returns
    -------
    ndarray, shape (..., 3, 3)
        NaN where the thrust is zero (no attitude exists).  Where the thrust is horizontal
        along the heading (the flatness construction is singular) y_B is taken horizontal,
        ``y_B = z_B × e_z / ‖·‖``.
    """
    f = np.asarray(thrust, dtype=float)
    psi = np.asarray(heading, dtype=float)
    norm = np.linalg.norm(f, axis=-1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):  # non-finite: reported by callers
        z = f / norm
        c, s = np.cos(psi), np.sin(psi)
    # y = z × x_C with x_C = [c, s, 0]
    y = np.stack([-z[..., 2] * s, z[..., 2] * c, z[..., 0] * s - z[..., 1] * c], axis=-1)
    ny = np.linalg.norm(y, axis=-1, keepdims=True)
    singular = ny < 1e-12
    if np.any(singular):
        alt = np.stack([z[..., 1], -z[..., 0], np.zeros_like(z[..., 0])], axis=-1)
        alt_n = np.linalg.norm(alt, axis=-1, keepdims=True)
        y = np.where(singular, alt, y)
        ny = np.where(singular, alt_n, ny)
    with np.errstate(invalid="ignore", divide="ignore"):
        y = y / ny
    x = np.cross(y, z)
    return np.stack([x, y, z], axis=-1)


def gravity_moment(
    R: ArrayLike, x_G: ArrayLike, mass: ArrayLike, gravity: ArrayLike = 9.81
) -> NDArray[np.float64]:
    """Moment ``-x_G × (m Rᵀ g)`` the propellers supply against gravity (eq. 21), body frame."""
    R = np.asarray(R, dtype=float)
    g_body = -np.asarray(gravity, dtype=float)[..., None] * R[..., 2, :]  # Rᵀ [0, 0, -g]
    weight = np.asarray(mass, dtype=float)[..., None] * g_body
    return -np.cross(np.asarray(x_G, dtype=float), weight)
