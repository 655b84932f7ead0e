"""Kinematic model of the (V)ACTS: loop closure, Jacobians and manipulability.

Equation numbers are those of Li, Erskine, Caro, Chriette, RA-L 2020, Sec. II-B and IV-B:

- loop closure of cable ``i`` (eq. 1)::

      x_p + R_p x_Bi + l_i R_p u_i = x_j + R_j x_Ii

- first-order model ``A ẋ_t = B q̇_a + v`` with ``J = A⁺B`` and ``a = A⁺ v`` (eqs. 3-9),
- second-order model ``B q̈_a = A ẍ_t + b`` (eqs. 10-11),
- manipulability ``w_s`` of the normalised Jacobian (eqs. 34-35).

Conventions (``SPEC.md`` §2): ``u_i = [cφ sθ, sφ sθ, cθ]`` in the payload frame, from the payload
attachment ``B_i`` towards the multirotor; angles in radians; world quantities carry no prefix.

Array conventions: every function broadcasts over leading batch axes ``...`` (arrays of
designs). Per-cable quantities have shape ``(..., m)`` (scalars), ``(..., m, 3)`` (vectors) or
``(..., m, 3, 3)`` (rotations); the payload rotation ``R_p`` has shape ``(..., 3, 3)``.
``R_j`` and ``x_j`` are given *per cable*: entry ``i`` is the pose of the multirotor holding
cable ``i`` (use ``x[..., quadrotor_of_cable, :]`` to gather them from per-multirotor arrays).

Ordering of the task velocity (eq. 4)::

    ẋ_t = [ẋ_p, ω_p, φ̇_1, θ̇_1, l̇_1, …, φ̇_m, θ̇_m, l̇_m]

``ω_p`` is dropped for a point-mass payload (``angular=False``) and ``l̇_i`` is dropped for
fixed cable lengths (ACTS) or when the cable rates are joint variables (VACTS, SPEC §2
"Manipulability"); the remaining entries keep the same order. The joint velocity is
``q̇_a = [ẋ_1, …, ẋ_n]`` (eq. 5), extended to ``[ẋ_1, …, ẋ_n, l̇_1, …, l̇_m]`` for the VACTS.

Numerics: designs (batch entries) with a non-finite input give NaN outputs instead of an
exception, so one bad design does not spoil a batch. An SVD that fails to converge on finite
input raises :class:`~vacts_design.base.errors.ComputationError`; invalid arguments (shapes,
cable-to-multirotor maps, option values) raise :class:`~vacts_design.base.errors.ConfigError`
(source ``"<argument>"``).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..base.errors import ComputationError, ConfigError
from .geometry import cable_direction, cable_direction_derivative, skew

__all__ = [
    "DEFAULT_RANK_RTOL",
    "GRAM_RATIO_MIN",
    "forward_jacobian",
    "inverse_jacobian",
    "inverse_jacobian_vacts",
    "inverse_manipulability",
    "jacobian",
    "loop_closure_residual",
    "manipulability",
    "manipulability_gram",
    "manipulability_index",
    "multirotor_positions",
    "normalized_jacobian",
    "pinv",
    "second_order_term",
    "velocity_offset",
]

#: Default relative tolerance under which a singular value counts as zero in
#: :func:`manipulability_index` (relative to the largest singular value of the same design).
DEFAULT_RANK_RTOL: float = 1e-10

_Array = NDArray[np.float64]


# --------------------------------------------------------------------------------------------
# small helpers
# --------------------------------------------------------------------------------------------


def _bad(path: str, expected: str, got: object) -> ConfigError:
    return ConfigError("<argument>", path, expected, got)


def _f(x: ArrayLike) -> _Array:
    return np.asarray(x, dtype=float)


def _check_last(x: _Array, shape: tuple[int, ...], name: str) -> None:
    k = len(shape)
    if x.ndim < k or x.shape[x.ndim - k :] != shape:
        raise _bad(name, f"an array of shape (..., {', '.join(map(str, shape))})", x.shape)


def _mv(R: _Array, v: _Array) -> _Array:
    """Batched matrix-vector product ``R v`` with broadcasting (``R``: (..., 3, 3))."""
    return np.einsum("...ab,...b->...a", R, v)


def _as_per_cable_rotation(R: ArrayLike | None, m_shape: tuple[int, ...], name: str) -> _Array:
    if R is None:
        return np.broadcast_to(np.eye(3), (*m_shape, 3, 3))
    R = _f(R)
    _check_last(R, (3, 3), name)
    return R


def _payload_rotation(R_p: ArrayLike | None) -> _Array:
    if R_p is None:
        return np.eye(3)
    R_p = _f(R_p)
    _check_last(R_p, (3, 3), "R_p")
    return R_p


def _cable_map(quadrotor_of_cable: Sequence[int] | ArrayLike, n: int) -> NDArray[np.intp]:
    """Validate the cable → multirotor map (every multirotor holds at least one cable)."""
    try:
        n_int = int(n)
    except (TypeError, ValueError):
        raise _bad("n", "a positive integer number of multirotors", n) from None
    if n_int != n or n_int < 1:
        raise _bad("n", "a positive integer number of multirotors", n)
    q = np.asarray(quadrotor_of_cable)
    if q.ndim != 1 or q.size == 0:
        raise _bad("quadrotor_of_cable", "a non-empty 1-D sequence of multirotor indices", q)
    if not np.issubdtype(q.dtype, np.integer):
        if not (np.issubdtype(q.dtype, np.floating) and np.all(q == np.round(q))):
            raise _bad("quadrotor_of_cable", "integer multirotor indices", q.tolist())
    q = q.astype(np.intp)
    if np.any(q < 0) or np.any(q >= n_int):
        raise _bad("quadrotor_of_cable", f"indices in [0, {n_int - 1}]", q.tolist())
    missing = np.setdiff1d(np.arange(n_int), q)
    if missing.size:
        raise _bad(
            "quadrotor_of_cable",
            f"every multirotor to hold at least one cable (multirotor {int(missing[0])} has none)",
            q.tolist(),
        )
    return q


def _bad_designs(a: _Array, core_ndim: int) -> NDArray[np.bool_]:
    """Mask over the leading axes of designs with a non-finite entry in their core block."""
    axes = tuple(range(a.ndim - core_ndim, a.ndim))
    return ~np.all(np.isfinite(a), axis=axes) if axes else ~np.isfinite(a)


def _svd(a: _Array, *, full_matrices: bool = False, compute_uv: bool = True):
    """Batched SVD; designs with non-finite entries yield NaN factors instead of an error."""
    bad = _bad_designs(a, 2)
    clean = np.where(bad[..., None, None], 0.0, a) if np.any(bad) else a
    try:
        out = np.linalg.svd(  # type: ignore[call-overload]  # numpy stubs: no bool compute_uv
            clean, full_matrices=full_matrices, compute_uv=compute_uv
        )
    except np.linalg.LinAlgError as exc:  # pragma: no cover - LAPACK failure on finite input
        raise ComputationError(f"singular value decomposition did not converge: {exc}") from exc
    if not np.any(bad):
        return out
    if compute_uv:
        u, s, vh = out
        return (
            np.where(bad[..., None, None], np.nan, u),
            np.where(bad[..., None], np.nan, s),
            np.where(bad[..., None, None], np.nan, vh),
        )
    return np.where(bad[..., None], np.nan, out)


def pinv(a: ArrayLike, rtol: float | None = None) -> _Array:
    """Batched Moore-Penrose pseudo-inverse ``a⁺`` (used for ``A⁺`` of eq. 3, ``B⁺`` of eq. 10).

    Parameters
    ----------
    a : array_like, shape (..., M, N)
    rtol : float, optional
        Singular values ``≤ rtol · σ_max`` (per design) are treated as zero. Default
        ``max(M, N) · eps``, as :func:`numpy.linalg.matrix_rank`.

    Returns
    -------
    ndarray, shape (..., N, M)
        NaN for designs with a non-finite entry.

    Raises
    ------
    ComputationError
        If the SVD does not converge on finite input.
    """
    a = _f(a)
    if a.ndim < 2:
        raise _bad("a", "an array of shape (..., M, N)", a.shape)
    M, N = a.shape[-2:]
    if rtol is None:
        rtol = max(M, N) * np.finfo(float).eps
    if M == 0 or N == 0:
        return np.zeros((*a.shape[:-2], N, M))
    u, s, vh = _svd(a)
    smax = np.max(s, axis=-1, keepdims=True)
    keep = s > rtol * smax
    s_inv = np.where(keep, 1.0 / np.where(keep, s, 1.0), 0.0)
    s_inv = np.where(np.isnan(s), np.nan, s_inv)
    return np.swapaxes(vh, -1, -2) @ (s_inv[..., :, None] * np.swapaxes(u, -1, -2))


# --------------------------------------------------------------------------------------------
# geometry: loop closure (eq. 1)
# --------------------------------------------------------------------------------------------


def _cable_vectors(x_B, l, u):
    """``x_Bi + l_i u_i`` in the payload frame, shape (..., m, 3)."""
    u = _f(u)
    _check_last(u, (3,), "u")
    l = _f(l)
    v = l[..., None] * u
    if x_B is not None:
        x_B = _f(x_B)
        _check_last(x_B, (3,), "x_B")
        v = x_B + v
    return v


def multirotor_positions(
    x_p: ArrayLike,
    R_p: ArrayLike | None,
    x_B: ArrayLike | None,
    l: ArrayLike,
    u: ArrayLike,
    R_j: ArrayLike | None = None,
    x_I: ArrayLike | None = None,
) -> _Array:
    """Position of the multirotor holding each cable, solved from the loop closure (eq. 1).

    ``x_j = x_p + R_p (x_Bi + l_i u_i) − R_j x_Ii``.

    Parameters
    ----------
    x_p : array_like, shape (..., 3)
        Payload frame origin P (world).
    R_p : array_like, shape (..., 3, 3) or None
        Payload orientation; ``None`` means identity (point mass).
    x_B : array_like, shape (..., m, 3) or None
        Attachment points ``B_i`` in the payload frame; ``None`` means all at P.
    l : array_like, shape (..., m)
        Cable lengths.
    u : array_like, shape (..., m, 3)
        Unit cable directions in the payload frame (payload → multirotor).
    R_j : array_like, shape (..., m, 3, 3) or None
        Orientation of the multirotor holding cable ``i``; ``None`` means identity.
    x_I : array_like, shape (..., m, 3) or None
        Cable exit point ``I_i`` in that multirotor's frame; ``None`` means its centroid.

    Returns
    -------
    ndarray, shape (..., m, 3)
        ``x_j`` for each cable (two cables on one multirotor give its position twice; they
        agree when the configuration is consistent, see :func:`loop_closure_residual`).
    """
    x_p = _f(x_p)
    _check_last(x_p, (3,), "x_p")
    R_p = _payload_rotation(R_p)
    v = _cable_vectors(x_B, l, u)
    out = x_p[..., None, :] + _mv(R_p[..., None, :, :], v)
    if x_I is not None:
        x_I = _f(x_I)
        _check_last(x_I, (3,), "x_I")
        R_j = _as_per_cable_rotation(R_j, x_I.shape[:-1], "R_j")
        out = out - _mv(R_j, x_I)
    return out


def loop_closure_residual(
    x_p: ArrayLike,
    R_p: ArrayLike | None,
    x_B: ArrayLike | None,
    l: ArrayLike,
    u: ArrayLike,
    x_j: ArrayLike,
    R_j: ArrayLike | None = None,
    x_I: ArrayLike | None = None,
) -> _Array:
    """Residual of the loop closure equations (eq. 1), one 3-vector per cable.

    ``r_i = x_p + R_p x_Bi + l_i R_p u_i − x_j − R_j x_Ii`` (zero for a consistent pose).

    Parameters
    ----------
    x_p, R_p, x_B, l, u, R_j, x_I
        As in :func:`multirotor_positions`.
    x_j : array_like, shape (..., m, 3)
        Position of the multirotor holding cable ``i`` (per cable).

    Returns
    -------
    ndarray, shape (..., m, 3)
    """
    x_j = _f(x_j)
    _check_last(x_j, (3,), "x_j")
    return multirotor_positions(x_p, R_p, x_B, l, u, R_j, x_I) - x_j


# --------------------------------------------------------------------------------------------
# first-order kinematics (eqs. 3-9)
# --------------------------------------------------------------------------------------------


def _angles(azimuth, inclination, length):
    phi, theta, l = np.broadcast_arrays(_f(azimuth), _f(inclination), _f(length))
    if phi.ndim < 1:
        raise _bad("azimuth", "per-cable arrays of shape (..., m)", phi.shape)
    return phi, theta, l


def forward_jacobian(
    azimuth: ArrayLike,
    inclination: ArrayLike,
    length: ArrayLike,
    R_p: ArrayLike | None = None,
    attachments: ArrayLike | None = None,
    *,
    angular: bool = True,
    length_rates: bool = True,
) -> _Array:
    """Forward Jacobian ``A`` of eq. (6): ``A ẋ_t = B q̇_a + v`` (eqs. 2-3).

    Row block ``i`` (3 rows, cable ``i``) is::

        [ I_3 | A_i2 | 0 … l_i R_p C_i  R_p u_i … 0 ]

    with ``A_i2 = [R_p (x_Bi + l_i u_i)]×ᵀ`` (angular-velocity columns, since
    ``ω × r = [r]×ᵀ ω``) and ``C_i`` of eq. (8).

    Parameters
    ----------
    azimuth, inclination, length : array_like, shape (..., m)
        φ_i, θ_i (radians) and l_i, broadcast together.
    R_p : array_like, shape (..., 3, 3), optional
        Payload orientation (default identity).
    attachments : array_like, shape (..., m, 3), optional
        ``x_Bi`` in the payload frame (default: all at P).
    angular : bool, default True
        Keep the three ``ω_p`` columns (rigid-body payload). ``False`` gives the point-mass
        task ``[ẋ_p, φ̇_1, θ̇_1, (l̇_1,) …]``.
    length_rates : bool, default True
        Keep the ``l̇_i`` columns ``R_p u_i`` (eq. 4 as printed). ``False`` for fixed lengths
        (ACTS) or when the cable rates are joint variables (use
        :func:`inverse_jacobian_vacts`).

    Returns
    -------
    ndarray, shape (..., 3m, k)
        ``k = 3 + 3·angular + m·(2 + length_rates)``, columns ordered as ``ẋ_t`` (module doc).
    """
    phi, theta, l = _angles(azimuth, inclination, length)
    m = phi.shape[-1]
    R_p = _payload_rotation(R_p)
    u = cable_direction(phi, theta)
    C = cable_direction_derivative(phi, theta)
    Ru = _mv(R_p[..., None, :, :], u)
    RC = np.einsum("...ab,...mbc->...mac", R_p, C)
    n_lead = 6 if angular else 3
    k = 3 if length_rates else 2
    batch = np.broadcast_shapes(phi.shape[:-1], R_p.shape[:-2])
    if attachments is not None:
        x_B = _f(attachments)
        _check_last(x_B, (3,), "attachments")
        batch = np.broadcast_shapes(batch, x_B.shape[:-2])
    A = np.zeros((*batch, m, 3, n_lead + k * m))
    A[..., :, :, 0:3] = np.eye(3)
    if angular:
        r = _mv(R_p[..., None, :, :], _cable_vectors(attachments, l, u))
        A[..., :, :, 3:6] = np.swapaxes(skew(r), -1, -2)
    for i in range(m):
        c0 = n_lead + k * i
        A[..., i, :, c0 : c0 + 2] = l[..., i, None, None] * RC[..., i, :, :]
        if length_rates:
            A[..., i, :, c0 + 2] = Ru[..., i, :]
    return A.reshape(*batch, 3 * m, n_lead + k * m)


def inverse_jacobian(quadrotor_of_cable: Sequence[int] | ArrayLike, n: int) -> _Array:
    """Inverse Jacobian ``B`` of eq. (7), shape ``(3m, 3n)`` (structure only, no batch axis).

    Cable ``i``'s three rows hold ``I_3`` in the column block of multirotor
    ``quadrotor_of_cable[i]`` (``s_j`` rows blocks per multirotor ``j``).

    Parameters
    ----------
    quadrotor_of_cable : sequence of int, length m
        Index (0-based) of the multirotor holding each cable.
    n : int
        Number of multirotors; each must hold at least one cable.

    Raises
    ------
    ConfigError
        Indices out of range, or a multirotor holding no cable.
    """
    q = _cable_map(quadrotor_of_cable, n)
    m = q.size
    B = np.zeros((m, 3, n, 3))
    B[np.arange(m), :, q, :] = np.eye(3)
    return B.reshape(3 * m, 3 * n)


def inverse_jacobian_vacts(
    u_world: ArrayLike, quadrotor_of_cable: Sequence[int] | ArrayLike, n: int
) -> _Array:
    """VACTS joint matrix ``B_vacts = [B, −blockdiag(R_p u_i)]`` (SPEC §2 "Manipulability").

    With the cable rates in joint space, ``q̇ = [ẋ_1 … ẋ_n, l̇_1 … l̇_m]``. The sign follows
    from eq. (2): at zero angular rates and constant ``x_I``,
    ``ẋ_p + l_i R_p u̇_i = ẋ_j − l̇_i R_p u_i``, so ``A' ẋ_t' = B ẋ_q − blockdiag(R_p u) l̇``
    where ``A'`` is :func:`forward_jacobian` with ``length_rates=False``.

    Parameters
    ----------
    u_world : array_like, shape (..., m, 3)
        World cable directions ``R_p u_i``.
    quadrotor_of_cable, n
        As in :func:`inverse_jacobian`.

    Returns
    -------
    ndarray, shape (..., 3m, 3n + m)
    """
    u = _f(u_world)
    _check_last(u, (3,), "u_world")
    B = inverse_jacobian(quadrotor_of_cable, n)
    m = B.shape[0] // 3
    if u.shape[-2] != m:
        raise _bad("u_world", f"{m} cable directions (one per cable)", u.shape)
    U = (u[..., :, :, None] * np.eye(m)[:, None, :]).reshape(*u.shape[:-2], 3 * m, m)
    Bb = np.broadcast_to(B, (*u.shape[:-2], *B.shape))
    return np.concatenate([Bb, -U], axis=-1)


def jacobian(A: ArrayLike, B: ArrayLike, rtol: float | None = None) -> _Array:
    """Kinematic Jacobian ``J = A⁺ B`` of eq. (3), batched.

    ``A⁺`` gives the minimum-norm task velocity; when ``A`` has full row rank ``A J = B``.

    Parameters
    ----------
    A : array_like, shape (..., 3m, k)
    B : array_like, shape (..., 3m, p)
    rtol : float, optional
        Passed to :func:`pinv`.

    Returns
    -------
    ndarray, shape (..., k, p)
    """
    A = _f(A)
    B = _f(B)
    if A.ndim < 2 or B.ndim < 2 or A.shape[-2] != B.shape[-2]:
        raise _bad("B", f"as many rows as A {A.shape}", B.shape)
    return pinv(A, rtol) @ B


def velocity_offset(
    omega_j: ArrayLike,
    R_j: ArrayLike | None,
    x_I: ArrayLike,
    x_I_dot: ArrayLike | None = None,
) -> _Array:
    """Multirotor rotation term ``v`` of eq. (9): ``A ẋ_t = B q̇_a + v`` and ``a = A⁺ v``.

    ``v_i = ω_j × (R_j x_Ii) + R_j ẋ_Ii`` for the multirotor ``j`` holding cable ``i``.

    Parameters
    ----------
    omega_j : array_like, shape (..., m, 3)
        World angular velocity of the multirotor holding cable ``i``.
    R_j : array_like, shape (..., m, 3, 3) or None
        Its orientation (default identity).
    x_I : array_like, shape (..., m, 3)
        Exit point in its frame.
    x_I_dot : array_like, shape (..., m, 3), optional
        Rate of the exit point in its frame (default zero).

    Returns
    -------
    ndarray, shape (..., 3m)
    """
    w = _f(omega_j)
    x_I = _f(x_I)
    _check_last(w, (3,), "omega_j")
    _check_last(x_I, (3,), "x_I")
    R_j = _as_per_cable_rotation(R_j, x_I.shape[:-1], "R_j")
    v = np.cross(w, _mv(R_j, x_I))
    if x_I_dot is not None:
        v = v + _mv(R_j, _f(x_I_dot))
    return v.reshape(*v.shape[:-2], -1)


# --------------------------------------------------------------------------------------------
# second-order kinematics (eqs. 10-11)
# --------------------------------------------------------------------------------------------


def second_order_term(
    azimuth: ArrayLike,
    inclination: ArrayLike,
    length: ArrayLike,
    azimuth_rate: ArrayLike,
    inclination_rate: ArrayLike,
    length_rate: ArrayLike = 0.0,
    *,
    R_p: ArrayLike | None = None,
    omega_p: ArrayLike | None = None,
    attachments: ArrayLike | None = None,
    R_j: ArrayLike | None = None,
    omega_j: ArrayLike | None = None,
    omega_dot_j: ArrayLike | None = None,
    x_I: ArrayLike | None = None,
    x_I_dot: ArrayLike | None = None,
    x_I_ddot: ArrayLike | None = None,
) -> _Array:
    """Velocity-product term ``b`` of the second-order model ``B q̈_a = A ẍ_t + b`` (eqs. 10-11).

    From the second time derivative of eq. (1), with ``r_i = R_p (x_Bi + l_i u_i)``,
    ``α_i = [φ̇_i, θ̇_i]`` and ``Ċ_i α_i = φ̇² ∂²u/∂φ² + 2 φ̇ θ̇ ∂²u/∂φ∂θ + θ̇² ∂²u/∂θ²``::

        b_i = ω_p × (ω_p × r_i) + 2 l̇_i ω_p × (R_p u_i) + 2 l̇_i R_p C_i α_i
              + 2 l_i ω_p × (R_p C_i α_i) + l_i R_p Ċ_i α_i
              − ω̇_j × (R_j x_Ii) − ω_j × (ω_j × R_j x_Ii) − 2 ω_j × (R_j ẋ_Ii) − R_j ẍ_Ii

    .. note:: The paper prints ``2 l_i`` in the second and third terms; differentiating
       ``l_i R_p u_i`` twice gives ``2 l̇_i`` there (the printed form is dimensionally
       inconsistent with the other terms). This implementation uses ``2 l̇_i`` and is checked
       against finite differences of eq. (1).

    The same ``b`` serves the VACTS with cable rates in joint space (``l̈_i`` then moves from
    ``A ẍ_t`` to ``B_vacts q̈``).

    Parameters
    ----------
    azimuth, inclination, length : array_like, shape (..., m)
    azimuth_rate, inclination_rate, length_rate : array_like, shape (..., m)
        φ̇_i, θ̇_i, l̇_i.
    R_p : array_like, shape (..., 3, 3), optional
        Payload orientation (default identity).
    omega_p : array_like, shape (..., 3), optional
        Payload angular velocity, world frame (default zero).
    attachments : array_like, shape (..., m, 3), optional
        ``x_Bi`` in the payload frame (default zero).
    R_j, omega_j, omega_dot_j : array_like, optional
        Per cable: orientation ``(..., m, 3, 3)``, angular velocity and acceleration
        ``(..., m, 3)`` (world) of the multirotor holding cable ``i`` (defaults identity / 0).
    x_I, x_I_dot, x_I_ddot : array_like, shape (..., m, 3), optional
        Exit point and its first two rates in the multirotor frame (default zero).

    Returns
    -------
    ndarray, shape (..., 3m)
    """
    phi, theta, l, dphi, dtheta, dl = np.broadcast_arrays(
        _f(azimuth),
        _f(inclination),
        _f(length),
        _f(azimuth_rate),
        _f(inclination_rate),
        _f(length_rate),
    )
    R_p = _payload_rotation(R_p)
    Rp = R_p[..., None, :, :]
    u = cable_direction(phi, theta)
    C = cable_direction_derivative(phi, theta)
    alpha = np.stack([dphi, dtheta], axis=-1)
    sp, cp, st, ct = np.sin(phi), np.cos(phi), np.sin(theta), np.cos(theta)
    zero = np.zeros_like(phi)
    u_pp = np.stack([-cp * st, -sp * st, zero], axis=-1)
    u_pt = np.stack([-sp * ct, cp * ct, zero], axis=-1)
    Cdot_alpha = (dphi**2)[..., None] * u_pp + (2 * dphi * dtheta)[..., None] * u_pt
    Cdot_alpha = Cdot_alpha - (dtheta**2)[..., None] * u
    Ru = _mv(Rp, u)
    RCa = _mv(Rp, np.einsum("...ab,...b->...a", C, alpha))
    b = 2 * dl[..., None] * RCa + l[..., None] * _mv(Rp, Cdot_alpha)
    if omega_p is not None:
        w = _f(omega_p)
        _check_last(w, (3,), "omega_p")
        w = np.broadcast_to(w[..., None, :], np.broadcast_shapes(w[..., None, :].shape, u.shape))
        r = _mv(Rp, _cable_vectors(attachments, l, u))
        b = (
            b
            + np.cross(w, np.cross(w, r))
            + 2 * dl[..., None] * np.cross(w, Ru)
            + 2 * l[..., None] * np.cross(w, RCa)
        )
    if x_I is not None:
        x_I = _f(x_I)
        _check_last(x_I, (3,), "x_I")
        Rj = _as_per_cable_rotation(R_j, x_I.shape[:-1], "R_j")
        rI = _mv(Rj, x_I)
        if omega_dot_j is not None:
            b = b - np.cross(_f(omega_dot_j), rI)
        if omega_j is not None:
            wj = _f(omega_j)
            b = b - np.cross(wj, np.cross(wj, rI))
            if x_I_dot is not None:
                b = b - 2 * np.cross(wj, _mv(Rj, _f(x_I_dot)))
        if x_I_ddot is not None:
            b = b - _mv(Rj, _f(x_I_ddot))
    return b.reshape(*b.shape[:-2], -1)


# --------------------------------------------------------------------------------------------
# manipulability (eqs. 34-35)
# --------------------------------------------------------------------------------------------


def normalized_jacobian(
    J: ArrayLike, length: ArrayLike, *, angular: bool = False, length_rates: bool = False
) -> _Array:
    """Normalised Jacobian ``J_norm = diag(1, 1, 1, l_1, l_1, …, l_m, l_m) J`` of eq. (35).

    Angular rows are multiplied by ``l_i`` so that every task row is a velocity (m/s).

    Parameters
    ----------
    J : array_like, shape (..., k, p)
        Jacobian with task rows ordered as ``ẋ_t`` (module doc).
    length : array_like, shape (..., m)
        Cable lengths.
    angular : bool, default False
        ``J`` has the three ``ω_p`` rows (rigid body): six leading ones instead of three.
    length_rates : bool, default False
        ``J`` has ``l̇_i`` task rows (weight 1, already a velocity).

    Returns
    -------
    ndarray, shape (..., k, p)
    """
    J = _f(J)
    l = _f(length)
    n_lead = 6 if angular else 3
    per = [l, l, np.ones_like(l)] if length_rates else [l, l]
    w_cables = np.stack(per, axis=-1).reshape(*l.shape[:-1], -1)
    w = np.concatenate([np.ones((*l.shape[:-1], n_lead)), w_cables], axis=-1)
    if J.ndim < 2 or J.shape[-2] != w.shape[-1]:
        raise _bad("J", f"{w.shape[-1]} task rows for {l.shape[-1]} cables", J.shape)
    return w[..., :, None] * J


def manipulability_index(J_norm: ArrayLike, rtol: float = DEFAULT_RANK_RTOL) -> _Array:
    """Manipulability ``w_s = λ_1 λ_2 ⋯ λ_r`` of eq. (34): product of non-zero singular values.

    Equals ``sqrt(det(J_norm J_normᵀ))`` when ``J_norm`` has full row rank.

    Parameters
    ----------
    J_norm : array_like, shape (..., k, p)
    rtol : float, default :data:`DEFAULT_RANK_RTOL` (1e-10)
        A singular value counts as zero when ``σ ≤ rtol · σ_max`` of the same design. Note that
        ``w_s`` is therefore discontinuous where the rank drops: at a singular configuration
        the vanishing singular values leave the product instead of sending it to zero.

    Returns
    -------
    ndarray, shape (...)
        0 for an all-zero matrix, NaN for designs with non-finite entries.
    """
    J_norm = _f(J_norm)
    if J_norm.ndim < 2:
        raise _bad("J_norm", "an array of shape (..., k, p)", J_norm.shape)
    if min(J_norm.shape[-2:]) == 0:
        return np.zeros(J_norm.shape[:-2])
    s = _svd(J_norm, compute_uv=False)
    smax = np.max(s, axis=-1, keepdims=True)
    keep = s > rtol * smax
    w = np.prod(np.where(keep, s, 1.0), axis=-1)
    w = np.where(smax[..., 0] > 0, w, 0.0)
    return np.where(np.isnan(smax[..., 0]), np.nan, w)


def manipulability(
    azimuth: ArrayLike,
    inclination: ArrayLike,
    length: ArrayLike,
    quadrotor_of_cable: Sequence[int] | ArrayLike,
    n: int,
    architecture: str = "acts",
    attachments: ArrayLike | None = None,
    R_p: ArrayLike | None = None,
    *,
    rtol: float = DEFAULT_RANK_RTOL,
    method: str = "det",
) -> _Array:
    """Manipulability index ``w_s`` (eqs. 34-35) of an ACTS or a VACTS.

    Task velocity ``[ẋ_p, (ω_p,) φ̇_1, θ̇_1, …, φ̇_m, θ̇_m]``; joint velocity
    ``[ẋ_1 … ẋ_n]`` (ACTS, fixed lengths) or ``[ẋ_1 … ẋ_n, l̇_1 … l̇_m]`` (VACTS, cable rates in
    joint space, SPEC §2). ``J = A⁺B`` (eq. 3) with ``A`` from :func:`forward_jacobian`
    (``length_rates=False``) and ``B`` from :func:`inverse_jacobian` /
    :func:`inverse_jacobian_vacts`; ``J_norm`` of eq. (35); ``w_s`` = product of the singular
    values of ``J_norm`` above ``rtol · σ_max``.

    For a point-mass payload the normalisation makes ``w_s`` independent of the cable lengths.

    Parameters
    ----------
    azimuth, inclination, length : array_like, shape (..., m)
        φ_i, θ_i (radians) and l_i.
    quadrotor_of_cable : sequence of int, length m
        Multirotor index of each cable.
    n : int
        Number of multirotors.
    architecture : {'acts', 'vacts'}
    attachments : array_like, shape (..., m, 3), optional
        ``x_Bi`` in the payload frame. When given, the payload is a rigid body and the
        ``ω_p`` task columns are kept (six leading ones in ``J_norm``); ``None`` = point mass.
    R_p : array_like, shape (..., 3, 3), optional
        Payload orientation (default identity).
    rtol : float, default 1e-10
        Relative rank tolerance, see :func:`manipulability_index`.
    method : {'det', 'svd'}, default 'det'
        ``det``: :func:`manipulability_gram`, the product of the singular values from two
        small Gram determinants (batched QR, no SVD; designs close to rank deficiency fall
        back to the SVD).  ``svd``: the reference, ``J = A⁺B`` by SVD and the singular
        values of ``J_norm`` (:func:`manipulability_index`).  Both agree to 1e-10 relative
        (tested; to ~κ(A)·eps, the reference's own error, when A is ill-conditioned).

    Returns
    -------
    ndarray, shape (...)
        ``w_s``; NaN for designs with non-finite input. Fig. 7 plots
        ``1 / w_s`` (:func:`inverse_manipulability`).

    Raises
    ------
    ConfigError
        Unknown ``architecture`` or invalid cable map.
    """
    arch = str(architecture).lower()
    if arch not in ("acts", "vacts"):
        raise _bad("architecture", "'acts' or 'vacts'", architecture)
    rigid = attachments is not None
    phi, theta, l = _angles(azimuth, inclination, length)
    A = forward_jacobian(phi, theta, l, R_p, attachments, angular=rigid, length_rates=False)
    if arch == "acts":
        B = inverse_jacobian(quadrotor_of_cable, n)
    else:
        u_world = _mv(_payload_rotation(R_p)[..., None, :, :], cable_direction(phi, theta))
        B = inverse_jacobian_vacts(u_world, quadrotor_of_cable, n)
    if B.shape[-2] != A.shape[-2]:
        raise _bad("quadrotor_of_cable", f"{A.shape[-2] // 3} cables", B.shape[-2] // 3)
    if method == "svd":
        J = jacobian(A, B)
        J_norm = normalized_jacobian(J, l, angular=rigid)
        return manipulability_index(J_norm, rtol)
    if method != "det":
        raise _bad("method", "'det' or 'svd'", method)
    return manipulability_gram(A, B, _task_weights(l, angular=rigid), rtol=rtol)


def _task_weights(length: _Array, *, angular: bool) -> _Array:
    """The diagonal of ``diag(1, 1, 1, l_1, l_1, …)`` of eq. (35) (point mass or rigid body)."""
    n_lead = 6 if angular else 3
    w_cables = np.repeat(length, 2, axis=-1)
    return np.concatenate([np.ones((*length.shape[:-1], n_lead)), w_cables], axis=-1)


#: Designs where a triangular factor has ``min |R_ii| < GRAM_RATIO_MIN · max |R_ii|`` (close
#: to rank deficiency) go to the SVD reference, rank tolerance included.
GRAM_RATIO_MIN: float = 1e-7


def _log_gram_det(X: _Array) -> tuple[_Array, NDArray[np.bool_]]:
    """``log sqrt(det(XᵀX))`` of tall matrices X (..., r, c), r ≥ c, from the ``R`` of a
    batched QR (``det(XᵀX) = Π R_ii²``: no Gram matrix is formed, so the error grows with
    κ(X), not κ(X)²), and a mask of the designs far from rank deficiency."""
    R = np.linalg.qr(X, mode="r")
    d = np.abs(np.diagonal(R, axis1=-2, axis2=-1))
    with np.errstate(divide="ignore", invalid="ignore"):
        log_d = np.sum(np.log(d), axis=-1)
        good = np.isfinite(log_d) & (np.min(d, axis=-1) > GRAM_RATIO_MIN * np.max(d, axis=-1))
    return log_d, good


def manipulability_gram(
    A: ArrayLike, B: ArrayLike, weights: ArrayLike, *, rtol: float = DEFAULT_RANK_RTOL
) -> _Array:
    """``w_s`` of eq. (34) for ``J_norm = diag(weights) A⁺ B`` from Gram determinants.

    The product of the non-zero singular values of ``J_norm`` is
    ``sqrt(pdet(J_norm J_normᵀ))``.  With ``D = diag(weights)`` (k × k), ``M = B Bᵀ``:

    - ``A`` (3m × k) of full column rank (point mass, or a rigid body with m ≥ 6 cables):
      ``A⁺ = (AᵀA)⁻¹Aᵀ``, ``J_norm`` has full row rank when ``AᵀMA = (BᵀA)ᵀ(BᵀA)`` is
      invertible, and ``w_s = Π w_i · sqrt(det((BᵀA)ᵀ BᵀA)) / det(AᵀA)``;
    - ``A`` of full row rank (a rigid body with fewer than six cables): ``J_norm`` has rank
      3m and ``w_s = sqrt(det(A D² Aᵀ) · det(BBᵀ)) / det(AAᵀ)``
      (``pdet(P Q Qᵀ Pᵀ) = det(PᵀP) det(QQᵀ)`` with ``P = DAᵀ``, ``Q = (AAᵀ)⁻¹B``).

    Each Gram determinant is the squared product of the diagonal of a batched QR factor (two
    or three small QRs instead of two SVDs).  Designs close to rank deficiency (a factor with
    ``min |R_ii| < GRAM_RATIO_MIN · max |R_ii|``: near-singular configurations, a cable
    within ~1e-7 rad of vertical, two cables on one multirotor so that ``BBᵀ`` loses rank)
    are computed by the SVD reference (:func:`manipulability_index` of :func:`jacobian`),
    its rank tolerance included; elsewhere the two agree to ~κ(A)·eps (tested: 1e-10).
    What it returns where they differ: a QR without pivoting does not reveal every
    near-singularity, so a design with ``κ(J_norm)`` above the reference's ``1/rtol`` (1e10)
    can stay on this path; the reference then counts the singular values below
    ``rtol·σ_max`` as zero and drops them from the product (the discontinuity of
    :func:`manipulability_index`), while this keeps them — ``J_norm`` still has full rank —
    and gives the product of all of them (checked in exact rational arithmetic).

    Parameters
    ----------
    A : array_like, shape (..., 3m, k)
        Forward Jacobian (:func:`forward_jacobian`).
    B : array_like, shape (..., 3m, p)
        Inverse Jacobian (:func:`inverse_jacobian` or :func:`inverse_jacobian_vacts`).
    weights : array_like, shape (..., k)
        Diagonal of the normalisation of eq. (35).
    rtol : float
        Rank tolerance of the SVD fallback (:func:`manipulability_index`).

    Returns
    -------
    ndarray, shape (...)
        NaN for designs with non-finite entries.
    """
    A = _f(A)
    B = _f(B)
    w = _f(weights)
    rows, k = A.shape[-2:]
    p = B.shape[-1]
    batch = np.broadcast_shapes(A.shape[:-2], B.shape[:-2], w.shape[:-1])
    A = np.broadcast_to(A, (*batch, rows, k))
    Bb = np.broadcast_to(B, (*batch, rows, p))
    wb = np.broadcast_to(w, (*batch, k))
    bad_input = ~(np.all(np.isfinite(A), axis=(-2, -1)) & np.all(np.isfinite(wb), axis=-1))
    bad_input |= ~np.all(np.isfinite(Bb), axis=(-2, -1))
    clean = np.where(bad_input[..., None, None], 0.0, A) if np.any(bad_input) else A
    At = np.swapaxes(clean, -1, -2)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        if rows >= k and p >= k:
            ld_a, ok_a = _log_gram_det(clean)
            ld_c, ok_c = _log_gram_det(np.swapaxes(Bb, -1, -2) @ clean)
            log_w = np.sum(np.log(np.abs(wb)), axis=-1)
            out = np.exp(log_w + ld_c - 2.0 * ld_a)
            good = ok_a & ok_c & np.isfinite(out)
        elif rows < k and p >= rows:
            ld_a, ok_a = _log_gram_det(At)
            ld_p, ok_p = _log_gram_det(wb[..., :, None] * At)
            ld_b, ok_b = _log_gram_det(np.swapaxes(Bb, -1, -2))
            out = np.exp(ld_p + ld_b - 2.0 * ld_a)
            good = ok_a & ok_p & ok_b & np.isfinite(out)
        else:  # J_norm cannot have full rank: the SVD decides the rank
            out = np.full(batch, np.nan)
            good = np.zeros(batch, bool)
    good &= ~bad_input
    if np.all(good):
        return out
    out = np.array(out, dtype=float)
    bad = ~good
    J = jacobian(A[bad], Bb[bad])
    out[bad] = manipulability_index(wb[bad][..., :, None] * J, rtol)
    return out


def inverse_manipulability(
    azimuth: ArrayLike,
    inclination: ArrayLike,
    length: ArrayLike,
    quadrotor_of_cable: Sequence[int] | ArrayLike,
    n: int,
    architecture: str = "acts",
    attachments: ArrayLike | None = None,
    R_p: ArrayLike | None = None,
    *,
    rtol: float = DEFAULT_RANK_RTOL,
) -> _Array:
    """Reciprocal ``1 / w_s`` of :func:`manipulability` (the quantity plotted in Fig. 7).

    Same arguments as :func:`manipulability`; ``inf`` where ``w_s = 0``, NaN where ``w_s`` is
    NaN.
    """
    w = manipulability(
        azimuth,
        inclination,
        length,
        quadrotor_of_cable,
        n,
        architecture,
        attachments,
        R_p,
        rtol=rtol,
    )
    return np.where(w == 0, np.inf, 1.0 / np.where(w == 0, 1.0, w))
