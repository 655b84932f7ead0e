"""Dynamic model of the (V)ACTS: payload Newton-Euler, tension distribution, multirotor forces.

Equation numbers are those of Li, Erskine, Caro, Chriette, RA-L 2020, Sec. II-C:

- payload (eqs. 12-17): ``W t = M_p [ẍ_p; ω̇_p] + c`` and its minimum-norm solution
  ``t = W⁺ (M_p a + c) + N λ`` (eq. 14), ``N`` a basis of the null space of ``W``;
- multirotors (eqs. 20, 22-23): ``f = M_q q̈_a + U t + d``;
- inverse dynamics (eqs. 24-26): ``f = D_q ẍ_t + G_q``.

The wrench matrix ``W`` (eq. 16) is built by :mod:`~vacts_design.model.wrench`; here it is an
argument.

Conventions (``SPEC.md`` §2): ``u_i`` points from the payload to the multirotor, so cable
``i`` pulls the payload with ``+t_i u_i`` and its multirotor with ``−t_i u_i``; gravity
``g = [0, 0, −9.81]`` m/s². The inertia ``I_p`` is the payload inertia tensor about the payload
frame origin P *expressed in the world frame* (``R_p ᵖI_p R_pᵀ``), as eq. (13) multiplies it
with world angular velocities. Point-mass payloads use the 3-D (force-only) versions: pass
``I_p=None``.

Every function broadcasts over leading batch axes ``...``. Designs with a non-finite entry give
NaN results; invalid arguments raise :class:`~vacts_design.base.errors.ConfigError`; an SVD that
fails on finite input raises :class:`~vacts_design.base.errors.ComputationError`.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .geometry import skew
from .kinematics import _bad, _cable_map, _check_last, _f, _mv, _svd, pinv

__all__ = [
    "GRAVITY",
    "InverseDynamics",
    "TensionDistribution",
    "cable_matrix_U",
    "gravity_vector_d",
    "inverse_dynamics",
    "inverse_dynamics_matrices",
    "multirotor_mass_matrix",
    "null_space_basis",
    "payload_bias",
    "payload_mass_matrix",
    "tension_distribution",
    "thrust_forces",
]

#: Gravity vector of SPEC §2 (m/s²).
GRAVITY: tuple[float, float, float] = (0.0, 0.0, -9.81)

_Array = NDArray[np.float64]


class TensionDistribution(NamedTuple):
    """Result of :func:`tension_distribution`."""

    tension: _Array
    """Cable tensions ``t``, shape (..., m)."""
    null_basis: _Array
    """Orthonormal null-space vectors of ``W``, shape (..., m, m − min(d, m))."""


class InverseDynamics(NamedTuple):
    """Result of :func:`inverse_dynamics_matrices`: ``f = D_q ẍ_t + G_q`` (eq. 24)."""

    D_q: _Array
    """Shape (..., 3n, k), eq. (25)."""
    G_q: _Array
    """Shape (..., 3n), eq. (26)."""


# --------------------------------------------------------------------------------------------
# payload (eqs. 12-17)
# --------------------------------------------------------------------------------------------


def payload_mass_matrix(
    m_p: ArrayLike, I_p: ArrayLike | None = None, *, com_offset: ArrayLike | None = None
) -> _Array:
    """Payload mass matrix ``M_p = blockdiag(m_p I_3, I_p)`` of eq. (15).

    Parameters
    ----------
    m_p : array_like, shape (...)
        Payload mass.
    I_p : array_like, shape (..., 3, 3), optional
        Inertia about P, world frame. ``None``: point mass, ``M_p = m_p I_3`` (d = 3).
    com_offset : array_like, shape (..., 3), optional
        World vector ``r = R_p x_C`` from P to the centre of mass C. Eqs. (12-13) write
        Newton-Euler about P as if C = P; when ``com_offset`` is given the exact coupling
        blocks are added, ``M_p = [[m I, −m [r]×], [m [r]×, I_p]]`` (use together with
        ``payload_bias(..., com_coupling=True)``). Default: eq. (15) as printed.

    Returns
    -------
    ndarray, shape (..., 3, 3) or (..., 6, 6)
    """
    m = _f(m_p)
    lin = m[..., None, None] * np.eye(3)
    if I_p is None:
        if com_offset is not None:
            raise _bad("com_offset", "no centre-of-mass offset for a point-mass payload", "given")
        return lin
    I_p = _f(I_p)
    _check_last(I_p, (3, 3), "I_p")
    batch = np.broadcast_shapes(m.shape, I_p.shape[:-2])
    M = np.zeros((*batch, 6, 6))
    M[..., :3, :3] = lin
    M[..., 3:, 3:] = I_p
    if com_offset is not None:
        r = _f(com_offset)
        _check_last(r, (3,), "com_offset")
        S = m[..., None, None] * skew(r)
        M = M + np.zeros((*S.shape[:-2], 6, 6))
        M[..., :3, 3:] = -S
        M[..., 3:, :3] = S
    return M


def payload_bias(
    m_p: ArrayLike,
    I_p: ArrayLike | None = None,
    omega_p: ArrayLike | None = None,
    R_p: ArrayLike | None = None,
    x_C: ArrayLike | None = None,
    g: ArrayLike = GRAVITY,
    w_e: ArrayLike | None = None,
    *,
    com_coupling: bool = False,
) -> _Array:
    """Payload bias vector ``c`` of eq. (17), so that ``W t = M_p [ẍ_p; ω̇_p] + c``.

    ``c = [0; ω_p × (I_p ω_p)] − [m_p g; (R_p x_C) × m_p g] − w_e`` (d = 6), or
    ``c = −m_p g − f_e`` for a point mass (d = 3, ``I_p=None``).

    Parameters
    ----------
    m_p : array_like, shape (...)
    I_p : array_like, shape (..., 3, 3), optional
        Inertia about P, world frame; ``None`` selects the point-mass 3-D version.
    omega_p : array_like, shape (..., 3), optional
        Payload angular velocity, world frame (default zero).
    R_p : array_like, shape (..., 3, 3), optional
        Payload orientation (default identity), used for ``R_p x_C``.
    x_C : array_like, shape (..., 3), optional
        Centre of mass in the payload frame (default P).
    g : array_like, shape (..., 3), default ``[0, 0, −9.81]``
    w_e : array_like, shape (..., d), optional
        External wrench on the payload ``[f_e, m_e]`` (moment about P), or ``f_e`` for d = 3.
    com_coupling : bool, default False
        Add the centripetal term ``m_p ω_p × (ω_p × R_p x_C)`` to the force rows (exact
        Newton-Euler about P, the companion of ``payload_mass_matrix(com_offset=...)``).

    Returns
    -------
    ndarray, shape (..., d)
    """
    m = _f(m_p)
    g = _f(g)
    _check_last(g, (3,), "g")
    mg = m[..., None] * g
    if I_p is None:
        if omega_p is not None or x_C is not None or com_coupling:
            raise _bad("I_p", "an inertia for a rigid-body payload (omega_p/x_C given)", None)
        c = -mg
        if w_e is not None:
            w_e = _f(w_e)
            _check_last(w_e, (3,), "w_e")
            c = c - w_e
        return c
    I_p = _f(I_p)
    _check_last(I_p, (3, 3), "I_p")
    if omega_p is None:
        gyro = np.zeros(3)
        w = np.zeros(3)
    else:
        w = _f(omega_p)
        _check_last(w, (3,), "omega_p")
        gyro = np.cross(w, _mv(I_p, w))
    if x_C is None:
        r = np.zeros(3)
    else:
        x_C = _f(x_C)
        _check_last(x_C, (3,), "x_C")
        r = x_C if R_p is None else _mv(_f(R_p), x_C)
    force = -mg
    if com_coupling:
        force = force + m[..., None] * np.cross(w, np.cross(w, r))
    moment = gyro - np.cross(r, mg)
    force, moment = np.broadcast_arrays(force, moment)
    c = np.concatenate([force, moment], axis=-1)
    if w_e is not None:
        w_e = _f(w_e)
        _check_last(w_e, (6,), "w_e")
        c = c - w_e
    return c


def null_space_basis(W: ArrayLike) -> _Array:
    """Orthonormal vectors spanning the null space ``N(W)`` of eq. (14).

    The last ``m − min(d, m)`` right singular vectors of ``W`` (d × m). They span ``N(W)``
    exactly when ``W`` has full row rank (the generic case); for a rank-deficient ``W`` they
    still satisfy ``W N = 0`` but span only part of the null space (a fixed column count keeps
    the batch rectangular).

    Parameters
    ----------
    W : array_like, shape (..., d, m)

    Returns
    -------
    ndarray, shape (..., m, m − min(d, m))
    """
    W = _f(W)
    if W.ndim < 2:
        raise _bad("W", "an array of shape (..., d, m)", W.shape)
    d, m = W.shape[-2:]
    r = min(d, m)
    if r == m:
        return np.zeros((*W.shape[:-2], m, 0))
    _, _, vh = _svd(W, full_matrices=True)
    return np.swapaxes(vh[..., r:, :], -1, -2)


def tension_distribution(
    W: ArrayLike,
    M_p: ArrayLike,
    acc: ArrayLike | None,
    c: ArrayLike,
    null_coeffs: ArrayLike | None = None,
    *,
    rtol: float | None = None,
) -> TensionDistribution:
    """Cable tensions ``t = W⁺ (M_p a + c) + N λ`` of eq. (14).

    ``W⁺ (M_p a + c)`` is the minimum-norm solution of the Newton-Euler balance
    ``W t = M_p a + c`` (eqs. 12-13), exact when ``W`` has full row rank (least-squares
    otherwise). No sign constraint is imposed (tensions may come out negative).

    Parameters
    ----------
    W : array_like, shape (..., d, m)
        Wrench matrix (eq. 16).
    M_p : array_like, shape (..., d, d)
        Payload mass matrix (eq. 15).
    acc : array_like, shape (..., d) or None
        ``[ẍ_p, ω̇_p]`` (or ``ẍ_p`` for d = 3); ``None`` = quasi-static (zero).
    c : array_like, shape (..., d)
        Bias of eq. (17).
    null_coeffs : array_like, shape (..., m − min(d, m)), optional
        Coefficients ``λ`` of the null-space basis (default zero).
    rtol : float, optional
        Rank tolerance of ``W⁺`` (see :func:`vacts_design.model.kinematics.pinv`).

    Returns
    -------
    TensionDistribution
        ``(tension (..., m), null_basis (..., m, m − min(d, m)))``.
    """
    W = _f(W)
    M_p = _f(M_p)
    c = _f(c)
    if W.ndim < 2:
        raise _bad("W", "an array of shape (..., d, m)", W.shape)
    d = W.shape[-2]
    _check_last(M_p, (d, d), "M_p")
    _check_last(c, (d,), "c")
    rhs = c
    if acc is not None:
        acc = _f(acc)
        _check_last(acc, (d,), "acc")
        rhs = _mv(M_p, acc) + c
    t = _mv(pinv(W, rtol), rhs)
    N = null_space_basis(W)
    if null_coeffs is not None:
        lam = _f(null_coeffs)
        _check_last(lam, (N.shape[-1],), "null_coeffs")
        t = t + _mv(N, lam)
    return TensionDistribution(t, N)


# --------------------------------------------------------------------------------------------
# multirotors (eqs. 20-23)
# --------------------------------------------------------------------------------------------


def cable_matrix_U(
    u_world: ArrayLike, quadrotor_of_cable: Sequence[int] | ArrayLike, n: int
) -> _Array:
    """Matrix ``U`` of eq. (22): block row ``j`` holds ``R_p u_i`` in the columns of its cables.

    ``(U t)_j = Σ_{i on j} t_i R_p u_i`` is the force multirotor ``j``'s thrust must add to
    balance its cables (eq. 20).

    Parameters
    ----------
    u_world : array_like, shape (..., m, 3)
        World cable directions ``R_p u_i``.
    quadrotor_of_cable : sequence of int, length m
        Multirotor index of each cable (every multirotor holds at least one).
    n : int

    Returns
    -------
    ndarray, shape (..., 3n, m)
    """
    u = _f(u_world)
    _check_last(u, (3,), "u_world")
    q = _cable_map(quadrotor_of_cable, n)
    m = q.size
    if u.shape[-2] != m:
        raise _bad("u_world", f"{m} cable directions (one per cable)", u.shape)
    E = np.zeros((n, m))
    E[q, np.arange(m)] = 1.0
    return np.einsum("ji,...ia->...jai", E, u).reshape(*u.shape[:-2], 3 * n, m)


def multirotor_mass_matrix(masses: ArrayLike) -> _Array:
    """``M_q = blockdiag(m_1 I_3, …, m_n I_3)`` of eq. (23), ``m_j = m_q + s_j m_w``.

    Parameters
    ----------
    masses : array_like, shape (..., n)

    Returns
    -------
    ndarray, shape (..., 3n, 3n)
    """
    m = _f(masses)
    if m.ndim < 1:
        raise _bad("masses", "an array of shape (..., n)", m.shape)
    rep = np.repeat(m, 3, axis=-1)
    return rep[..., :, None] * np.eye(rep.shape[-1])


def gravity_vector_d(masses: ArrayLike, g: ArrayLike = GRAVITY) -> _Array:
    """Gravity term ``d`` of eq. (22), ``d_j = −m_j g`` (= ``m_j·9.81·e_z`` for the default g).

    .. note:: Eq. (23) prints ``d = [m_1 g; …; m_n g]``. With eq. (20),
       ``f_j = m_j ẍ_j − m_j g + Σ t_k u_k``, the thrust must *cancel* gravity, so
       ``d_j = −m_j g``; the printed sign is a typo (SPEC §2: hover thrust
       ``Σ t u + m_j·9.81·e_z``). This function returns ``−m_j g``.

    Parameters
    ----------
    masses : array_like, shape (..., n)
    g : array_like, shape (..., 3), default ``[0, 0, −9.81]``

    Returns
    -------
    ndarray, shape (..., 3n)
    """
    m = _f(masses)
    g = _f(g)
    _check_last(g, (3,), "g")
    if m.ndim < 1:
        raise _bad("masses", "an array of shape (..., n)", m.shape)
    d = -m[..., :, None] * g[..., None, :]
    return d.reshape(*d.shape[:-2], -1)


def thrust_forces(
    M_q: ArrayLike, qdd: ArrayLike | None, U: ArrayLike, t: ArrayLike, d: ArrayLike
) -> _Array:
    """Thrust forces of all multirotors ``f = M_q q̈_a + U t + d`` (eq. 22).

    Per multirotor this is eq. (20), ``f_j = m_j ẍ_j − m_j g + Σ_k t_k R_p u_k``, with ``d``
    from :func:`gravity_vector_d` (sign note there).

    Parameters
    ----------
    M_q : array_like, shape (..., 3n, 3n)
    qdd : array_like, shape (..., 3n) or None
        Multirotor accelerations ``[ẍ_1, …, ẍ_n]``; ``None`` = quasi-static (zero).
    U : array_like, shape (..., 3n, m)
    t : array_like, shape (..., m)
    d : array_like, shape (..., 3n)

    Returns
    -------
    ndarray, shape (..., 3n)
        ``[f_1, …, f_n]`` (world frame).
    """
    M_q, U, t, d = _f(M_q), _f(U), _f(t), _f(d)
    k = M_q.shape[-1]
    _check_last(M_q, (k, k), "M_q")
    _check_last(U, (k, t.shape[-1]), "U")
    _check_last(d, (k,), "d")
    f = _mv(U, t) + d
    if qdd is not None:
        qdd = _f(qdd)
        _check_last(qdd, (k,), "qdd")
        f = f + _mv(M_q, qdd)
    return f


# --------------------------------------------------------------------------------------------
# inverse dynamics (eqs. 24-26)
# --------------------------------------------------------------------------------------------


def inverse_dynamics_matrices(
    A: ArrayLike,
    B: ArrayLike,
    W: ArrayLike,
    M_p: ArrayLike,
    M_q: ArrayLike,
    U: ArrayLike,
    c: ArrayLike,
    d: ArrayLike,
    b: ArrayLike | None = None,
    *,
    rtol: float | None = None,
) -> InverseDynamics:
    """Inverse dynamic model ``D_q``, ``G_q`` of eqs. (25-26), derived from eqs. (10, 14, 22).

    ``D_q = M_q B⁺ A + U W⁺ [M_p 0]`` and ``G_q = M_q B⁺ b + U W⁺ c + d``, so that
    ``f = D_q ẍ_t + G_q`` (eq. 24) with the minimum-norm tensions (no null-space part).

    Parameters
    ----------
    A : array_like, shape (..., 3m, k)
        Forward Jacobian (:func:`vacts_design.model.kinematics.forward_jacobian`); its first
        ``d_p`` task coordinates must be the payload accelerations ``[ẍ_p, (ω̇_p)]`` that
        ``M_p`` multiplies.
    B : array_like, shape (..., 3m, 3n)
        Inverse Jacobian of eq. (7) (multirotor accelerations only).
    W : array_like, shape (..., d_p, m)
    M_p : array_like, shape (..., d_p, d_p)
    M_q : array_like, shape (..., 3n, 3n)
    U : array_like, shape (..., 3n, m)
    c : array_like, shape (..., d_p)
    d : array_like, shape (..., 3n)
    b : array_like, shape (..., 3m), optional
        Second-order term of eq. (11) (:func:`vacts_design.model.kinematics.second_order_term`);
        default zero.
    rtol : float, optional
        Rank tolerance of ``B⁺`` and ``W⁺``.

    Returns
    -------
    InverseDynamics
        ``(D_q (..., 3n, k), G_q (..., 3n))``.
    """
    A, B, W, M_p, M_q, U, c, d = (_f(x) for x in (A, B, W, M_p, M_q, U, c, d))
    for name, x in (("A", A), ("B", B), ("W", W), ("M_q", M_q), ("U", U)):
        if x.ndim < 2:
            raise _bad(name, "a matrix (..., rows, cols)", x.shape)
    rows, k = A.shape[-2:]
    if B.shape[-2] != rows:
        raise _bad("B", f"{rows} rows like A", B.shape)
    nq = M_q.shape[-1]
    if B.shape[-1] != nq:
        raise _bad("B", f"{nq} columns (multirotor accelerations, like M_q)", B.shape)
    dp, m = W.shape[-2:]
    _check_last(M_p, (dp, dp), "M_p")
    _check_last(U, (nq, m), "U")
    _check_last(c, (dp,), "c")
    _check_last(d, (nq,), "d")
    if dp > k:
        raise _bad("A", f"at least {dp} task columns (payload accelerations)", A.shape)
    Bp = pinv(B, rtol)
    UWp = U @ pinv(W, rtol)
    Mp0 = np.zeros((*M_p.shape[:-2], dp, k))
    Mp0[..., :, :dp] = M_p
    D_q = M_q @ Bp @ A + UWp @ Mp0
    G_q = _mv(UWp, c) + d
    if b is not None:
        b = _f(b)
        _check_last(b, (rows,), "b")
        G_q = G_q + _mv(M_q @ Bp, b)
    return InverseDynamics(D_q, G_q)


def inverse_dynamics(D_q: ArrayLike, G_q: ArrayLike, xdd_t: ArrayLike) -> _Array:
    """Multirotor thrust forces ``f = D_q ẍ_t + G_q`` of eq. (24).

    Parameters
    ----------
    D_q : array_like, shape (..., 3n, k)
    G_q : array_like, shape (..., 3n)
    xdd_t : array_like, shape (..., k)
        Task acceleration (derivative of ``ẋ_t``, ordered as in eq. 4).

    Returns
    -------
    ndarray, shape (..., 3n)
    """
    D_q, G_q, x = _f(D_q), _f(G_q), _f(xdd_t)
    if D_q.ndim < 2:
        raise _bad("D_q", "a matrix (..., 3n, k)", D_q.shape)
    _check_last(x, (D_q.shape[-1],), "xdd_t")
    _check_last(G_q, (D_q.shape[-2],), "G_q")
    return _mv(D_q, x) + G_q
