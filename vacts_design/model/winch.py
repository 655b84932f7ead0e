"""Winch model (eqs. 18-19): where the cable leaves the multirotor and the winch torque.

Two cable-exit models (SPEC §2):

``guide``
    The cable leaves through a fixed guide point ``x_I`` of the multirotor frame (the
    prototype of Sec. V: ``[0, 0, -0.064]`` m).  Winch torque ``τ = r_d t``.
``drum``
    The cable leaves the drum tangentially.  In the winch frame (origin ``x_w``, rotated by
    ``rot_z`` about the body z axis, drum axis = winch x axis) let ``d = -u`` (towards the
    payload) and ``p`` the unit projection of d on the drum's y-z plane.  The exit point is
    ``x_I^w = [x_off, 0, 0] + wind · r_d · [0, -p_z, p_y]`` and the torque is the x component
    of ``x_I^w × t u^w`` (eq. 19), i.e. ``τ = wind · r_d · t · ‖(u^w_y, u^w_z)‖``.

All functions broadcast over leading axes.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["EXITS", "drum_exit", "guide_exit", "winch_rotation"]

EXITS = ("drum", "guide")

#: Below this norm of the cable's projection on the drum plane, the cable runs along the drum
#: axis and the tangential exit is undefined; the exit is then taken below the drum (p = -z).
DEGENERATE_PROJECTION = 1e-12


def winch_rotation(rot_z: ArrayLike) -> NDArray[np.float64]:
    """Rotation ``^jR_w`` of the winch frame about the body z axis, shape ``(..., 3, 3)``."""
    a = np.asarray(rot_z, dtype=float)
    c, s = np.cos(a), np.sin(a)
    out = np.zeros(a.shape + (3, 3))
    out[..., 0, 0] = c
    out[..., 0, 1] = -s
    out[..., 1, 0] = s
    out[..., 1, 1] = c
    out[..., 2, 2] = 1.0
    return out


def guide_exit(
    guide_point: ArrayLike, drum_radius: ArrayLike, shape: tuple[int, ...]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Exit point (body frame) and torque per newton of tension of a ``guide`` exit.

    Returns
    -------
    x_I : ndarray, shape ``shape + (3,)``
    torque_per_tension : ndarray, shape ``shape`` (m): ``τ = r_d t`` (eq. 19 with the cable
        wound tangentially at radius r_d).
    """
    x_I = np.broadcast_to(np.asarray(guide_point, dtype=float), shape + (3,))
    return x_I, np.broadcast_to(np.asarray(drum_radius, dtype=float), shape)


def drum_exit(
    u_body: ArrayLike,
    offset: ArrayLike,
    R_w: ArrayLike,
    drum_radius: ArrayLike,
    exit_offset: ArrayLike,
    wind: ArrayLike,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Tangential exit point and torque per newton of tension of a ``drum`` exit (eq. 19).

    Parameters
    ----------
    u_body : array_like, shape (..., 3)
        Cable unit vector (payload → multirotor) in the multirotor frame.
    offset : array_like, shape (..., 3)
        Winch frame origin ``^j x_w`` in the multirotor frame, m.
    R_w : array_like, shape (..., 3, 3)
        Winch frame rotation ``^j R_w``.
    drum_radius, exit_offset, wind : array_like, shape (...)
        r_d (m), x_off (m), winding side ±1.

    Returns
    -------
    x_I : ndarray, shape (..., 3)
        Exit point in the multirotor frame, m.
    torque_per_tension : ndarray, shape (...)
        ``τ / t`` in m, signed (eq. 19).
    """
    u_body = np.asarray(u_body, dtype=float)
    R_w = np.asarray(R_w, dtype=float)
    u_w = np.einsum("...ji,...j->...i", R_w, u_body)  # R_wᵀ u
    dy, dz = -u_w[..., 1], -u_w[..., 2]
    n = np.hypot(dy, dz)
    degenerate = n < DEGENERATE_PROJECTION
    safe = np.where(degenerate, 1.0, n)
    py = np.where(degenerate, 0.0, dy / safe)
    pz = np.where(degenerate, -1.0, dz / safe)
    rw = np.asarray(wind, dtype=float) * np.asarray(drum_radius, dtype=float)
    xw = np.stack(
        np.broadcast_arrays(np.asarray(exit_offset, dtype=float), -rw * pz, rw * py), axis=-1
    )
    x_I = np.asarray(offset, dtype=float) + np.einsum("...ij,...j->...i", R_w, xw)
    torque = xw[..., 1] * u_w[..., 2] - xw[..., 2] * u_w[..., 1]
    return x_I, torque
