"""Compiled inner loops of the simulator (numba, cached on disk), for N runs at once: the
plant's right-hand side with the cable tensions, cable geometry, impulses and position
projection, and the attitude controller with the propeller allocation.

The equations are those of :mod:`vacts_design.maneuver.plant` and
:mod:`vacts_design.maneuver.controller` (which document them and call these functions);
everything here is explicit scalar arithmetic on small arrays, where numpy's per-call
overhead (microseconds per operation) would dominate.  State layout of one run:
``p(3) v_p(3) x_G(3n) v_G(3n) q(4n) ω(3n) l(m) l̇(m)``, followed for a rigid payload by its
attitude quaternion and body angular velocity ``q_p(4) ω_p(3)`` (``p, v_p`` are then its
centre of mass).  The ``rigid`` argument selects the payload; with ``rigid`` false the
arithmetic is the point mass's, operation for operation.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["attitude_control", "evaluate", "geometry", "impulse", "project_positions", "warmup"]


@njit(cache=True, inline="always")
def _rotation(y, o, R):  # pragma: no cover - compiled
    w, x, yy, z = y[o], y[o + 1], y[o + 2], y[o + 3]
    s = 1.0 / (w * w + x * x + yy * yy + z * z)
    R[0, 0] = 1 - 2 * s * (yy * yy + z * z)
    R[0, 1] = 2 * s * (x * yy - w * z)
    R[0, 2] = 2 * s * (x * z + w * yy)
    R[1, 0] = 2 * s * (x * yy + w * z)
    R[1, 1] = 1 - 2 * s * (x * x + z * z)
    R[1, 2] = 2 * s * (yy * z - w * x)
    R[2, 0] = 2 * s * (x * z - w * yy)
    R[2, 1] = 2 * s * (yy * z + w * x)
    R[2, 2] = 1 - 2 * s * (x * x + yy * yy)


@njit(cache=True)
def _solve(K, b, m):  # pragma: no cover - compiled
    """Solve ``K x = b`` in place (Gaussian elimination with partial pivoting); x in b."""
    for c in range(m):
        piv = c
        big = abs(K[c, c])
        for r in range(c + 1, m):
            if abs(K[r, c]) > big:
                big = abs(K[r, c])
                piv = r
        if piv != c:
            for k in range(m):
                K[c, k], K[piv, k] = K[piv, k], K[c, k]
            b[c], b[piv] = b[piv], b[c]
        for r in range(c + 1, m):
            f = K[r, c] / K[c, c]
            for k in range(c, m):
                K[r, k] -= f * K[c, k]
            b[r] -= f * b[c]
    for c in range(m - 1, -1, -1):
        acc = b[c]
        for k in range(c + 1, m):
            acc -= K[c, k] * b[k]
        b[c] = acc / K[c, c]


@njit(cache=True)
def _frames(Y, r, n, R_all):  # pragma: no cover - compiled
    oq = 6 + 6 * n
    for j in range(n):
        _rotation(Y[r], oq + 4 * j, R_all[j])


@njit(cache=True)
def _payload_points(y, op, att, Rp, wp, pw, pv):  # pragma: no cover - compiled
    """Rigid payload of one run: its rotation ``Rp``, world angular velocity ``wp`` and, per
    cable, the world vector ``pw = R_p ρ`` from the centre of mass to the attachment and
    its velocity ``pv = ω × pw``."""
    _rotation(y, op, Rp)
    b0, b1, b2 = y[op + 4], y[op + 5], y[op + 6]
    for a in range(3):
        wp[a] = Rp[a, 0] * b0 + Rp[a, 1] * b1 + Rp[a, 2] * b2
    for i in range(att.shape[0]):
        for a in range(3):
            pw[i, a] = Rp[a, 0] * att[i, 0] + Rp[a, 1] * att[i, 1] + Rp[a, 2] * att[i, 2]
        pv[i, 0] = wp[1] * pw[i, 2] - wp[2] * pw[i, 1]
        pv[i, 1] = wp[2] * pw[i, 0] - wp[0] * pw[i, 2]
        pv[i, 2] = wp[0] * pw[i, 1] - wp[1] * pw[i, 0]


@njit(cache=True, inline="always")
def _sigma(Rp, att, i, u0, u1, u2, out, k):  # pragma: no cover - compiled
    """``σ = ρ × R_pᵀu`` (body frame): the payload's moment arm of cable i, into out[k]."""
    b0 = Rp[0, 0] * u0 + Rp[1, 0] * u1 + Rp[2, 0] * u2
    b1 = Rp[0, 1] * u0 + Rp[1, 1] * u1 + Rp[2, 1] * u2
    b2 = Rp[0, 2] * u0 + Rp[1, 2] * u1 + Rp[2, 2] * u2
    out[k, 0] = att[i, 1] * b2 - att[i, 2] * b1
    out[k, 1] = att[i, 2] * b0 - att[i, 0] * b2
    out[k, 2] = att[i, 0] * b1 - att[i, 1] * b0


@njit(cache=True, inline="always")
def _cable(y, R, A0, A1, A2, i, j, ov, ow, rigid, pw, pv):  # pragma: no cover - compiled
    """Cable i of multirotor j (rotation R, arm A in its body frame): ``d`` = its exit minus
    its attachment (world), ``|d|``, ``u = d/|d|`` and ``ḋ``; (|d|, u0, u1, u2, ḋ0, ḋ1, ḋ2).
    The one place both :func:`geometry` and :func:`evaluate` take it from."""
    w0, w1, w2 = y[ow + 3 * j], y[ow + 3 * j + 1], y[ow + 3 * j + 2]
    r0 = R[0, 0] * A0 + R[0, 1] * A1 + R[0, 2] * A2
    r1 = R[1, 0] * A0 + R[1, 1] * A1 + R[1, 2] * A2
    r2 = R[2, 0] * A0 + R[2, 1] * A1 + R[2, 2] * A2
    v0 = R[0, 0] * w0 + R[0, 1] * w1 + R[0, 2] * w2
    v1 = R[1, 0] * w0 + R[1, 1] * w1 + R[1, 2] * w2
    v2 = R[2, 0] * w0 + R[2, 1] * w1 + R[2, 2] * w2
    if rigid:
        d0 = y[6 + 3 * j] + r0 - (y[0] + pw[i, 0])
        d1 = y[6 + 3 * j + 1] + r1 - (y[1] + pw[i, 1])
        d2 = y[6 + 3 * j + 2] + r2 - (y[2] + pw[i, 2])
        e0 = y[ov + 3 * j] + v1 * r2 - v2 * r1 - (y[3] + pv[i, 0])
        e1 = y[ov + 3 * j + 1] + v2 * r0 - v0 * r2 - (y[4] + pv[i, 1])
        e2 = y[ov + 3 * j + 2] + v0 * r1 - v1 * r0 - (y[5] + pv[i, 2])
    else:
        d0 = y[6 + 3 * j] + r0 - y[0]
        d1 = y[6 + 3 * j + 1] + r1 - y[1]
        d2 = y[6 + 3 * j + 2] + r2 - y[2]
        e0 = y[ov + 3 * j] + v1 * r2 - v2 * r1 - y[3]
        e1 = y[ov + 3 * j + 1] + v2 * r0 - v0 * r2 - y[4]
        e2 = y[ov + 3 * j + 2] + v0 * r1 - v1 * r0 - y[5]
    L = np.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
    return L, d0 / L, d1 / L, d2 / L, e0, e1, e2


@njit(cache=True)
def geometry(Y, n, m, quad, arm, rigid, att, dist, u, rate, s, sp):  # pragma: no cover
    """Per run and cable: ``|d|``, ``u = d/|d|``, the stretch rate ``u·ḋ − l̇``,
    ``s = r × Rᵀu`` (the cable's moment arm in the multirotor's body frame) and, for a rigid
    payload, ``σ = ρ × R_pᵀu`` (its moment arm in the payload's body frame; 0 otherwise)."""
    N = Y.shape[0]
    R_all = np.empty((n, 3, 3))
    ov = 6 + 3 * n
    ow = 6 + 10 * n
    ol = 6 + 13 * n
    op = ol + 2 * m
    Rp = np.empty((3, 3))
    wp = np.empty(3)
    pw = np.zeros((m, 3))
    pv = np.zeros((m, 3))
    for r in range(N):
        y = Y[r]
        _frames(Y, r, n, R_all)
        if rigid:
            _payload_points(y, op, att, Rp, wp, pw, pv)
        for i in range(m):
            j = quad[i]
            R = R_all[j]
            A0, A1, A2 = arm[i, 0], arm[i, 1], arm[i, 2]
            L, u0, u1, u2, e0, e1, e2 = _cable(y, R, A0, A1, A2, i, j, ov, ow, rigid, pw, pv)
            dist[r, i] = L
            u[r, i, 0], u[r, i, 1], u[r, i, 2] = u0, u1, u2
            rate[r, i] = u0 * e0 + u1 * e1 + u2 * e2 - y[ol + m + i]
            b0 = R[0, 0] * u0 + R[1, 0] * u1 + R[2, 0] * u2
            b1 = R[0, 1] * u0 + R[1, 1] * u1 + R[2, 1] * u2
            b2 = R[0, 2] * u0 + R[1, 2] * u1 + R[2, 2] * u2
            s[r, i, 0] = A1 * b2 - A2 * b1
            s[r, i, 1] = A2 * b0 - A0 * b2
            s[r, i, 2] = A0 * b1 - A1 * b0
            if rigid:
                _sigma(Rp, att, i, u0, u1, u2, sp[r], i)
            else:
                sp[r, i, 0], sp[r, i, 1], sp[r, i, 2] = 0.0, 0.0, 0.0


@njit(cache=True, inline="always")
def _payload_term(rigid, Ipi, sp, i, k):  # pragma: no cover - compiled
    """``σ_iᵀ I_C⁻¹ σ_k``: the payload rotation's share of the constraint matrix K."""
    if not rigid:
        return 0.0
    acc = 0.0
    for a in range(3):
        for b in range(3):
            acc += sp[i, a] * Ipi[a, b] * sp[k, b]
    return acc


@njit(cache=True)
def evaluate(
    Y, thrust, moment, winch, taut, mp, fe, mass, inertia, com, arm, quad, tau_s, winched, g,
    rigid, Ip, Ipi, att, dY, ten, ap_out, ldd_out, dist_out, u_out,
):  # fmt: skip  # pragma: no cover - compiled
    """State derivative ``dY`` and tensions ``ten`` (see :meth:`Plant.evaluate`)."""
    N = Y.shape[0]
    n = mass.shape[0]
    m = quad.shape[0]
    ov = 6 + 3 * n
    oq = 6 + 6 * n
    ow = 6 + 10 * n
    ol = 6 + 13 * n
    op = ol + 2 * m
    R_all = np.empty((n, 3, 3))
    aG = np.empty((n, 3))
    wd = np.empty((n, 3))
    ub = np.empty((m, 3))
    s = np.empty((m, 3))
    sp = np.zeros((m, 3))
    K = np.empty((m, m))
    rhs = np.empty(m)
    ap0 = np.empty(3)
    Rp = np.empty((3, 3))
    wpw = np.empty(3)
    pw = np.zeros((m, 3))
    pv = np.zeros((m, 3))
    wpd = np.zeros(3)
    for r in range(N):
        y = Y[r]
        out = dY[r]
        _frames(Y, r, n, R_all)
        # accelerations without the cables
        for j in range(n):
            R = R_all[j]
            f = thrust[r, j]
            for a in range(3):
                aG[j, a] = g[a] + R[a, 2] * f / mass[j]
            w0, w1, w2 = y[ow + 3 * j], y[ow + 3 * j + 1], y[ow + 3 * j + 2]
            I0, I1, I2 = inertia[j, 0], inertia[j, 1], inertia[j, 2]
            # M0 = m_prop + (−x_G) × (f e_z) − ω × Iω
            m0 = moment[r, j, 0] - com[j, 1] * f - (w1 * I2 * w2 - w2 * I1 * w1)
            m1 = moment[r, j, 1] + com[j, 0] * f - (w2 * I0 * w0 - w0 * I2 * w2)
            m2 = moment[r, j, 2] - (w0 * I1 * w1 - w1 * I0 * w0)
            wd[j, 0], wd[j, 1], wd[j, 2] = m0 / I0, m1 / I1, m2 / I2
        for a in range(3):
            ap0[a] = g[a] + fe[r, a] / mp[r]
        if rigid:
            # the payload's free rotation (body frame): ω̇ = I⁻¹(−ω × Iω)
            _payload_points(y, op, att, Rp, wpw, pw, pv)
            b0, b1, b2 = y[op + 4], y[op + 5], y[op + 6]
            h0 = Ip[0, 0] * b0 + Ip[0, 1] * b1 + Ip[0, 2] * b2
            h1 = Ip[1, 0] * b0 + Ip[1, 1] * b1 + Ip[1, 2] * b2
            h2 = Ip[2, 0] * b0 + Ip[2, 1] * b1 + Ip[2, 2] * b2
            g0, g1, g2 = -(b1 * h2 - b2 * h1), -(b2 * h0 - b0 * h2), -(b0 * h1 - b1 * h0)
            for a in range(3):
                wpd[a] = Ipi[a, 0] * g0 + Ipi[a, 1] * g1 + Ipi[a, 2] * g2
        # constraint rows of the cables
        for i in range(m):
            j = quad[i]
            R = R_all[j]
            A = arm[i]
            w0, w1, w2 = y[ow + 3 * j], y[ow + 3 * j + 1], y[ow + 3 * j + 2]
            L, u0, u1, u2, e0, e1, e2 = _cable(y, R, A[0], A[1], A[2], i, j, ov, ow, rigid, pw, pv)
            dist_out[r, i] = L
            u_out[r, i, 0], u_out[r, i, 1], u_out[r, i, 2] = u0, u1, u2
            for a in range(3):
                ub[i, a] = R[0, a] * u0 + R[1, a] * u1 + R[2, a] * u2
            s[i, 0] = A[1] * ub[i, 2] - A[2] * ub[i, 1]
            s[i, 1] = A[2] * ub[i, 0] - A[0] * ub[i, 2]
            s[i, 2] = A[0] * ub[i, 1] - A[1] * ub[i, 0]
            l = y[ol + i]
            ld = y[ol + m + i]
            ldd = (winch[r, i] - ld) / tau_s[i] if winched else 0.0
            ldd_out[r, i] = ldd
            # body-frame ω̇0 × r + ω × (ω × r)
            wa0, wa1, wa2 = wd[j, 0], wd[j, 1], wd[j, 2]
            c0 = w1 * A[2] - w2 * A[1]
            c1 = w2 * A[0] - w0 * A[2]
            c2 = w0 * A[1] - w1 * A[0]
            loc0 = wa1 * A[2] - wa2 * A[1] + (w1 * c2 - w2 * c1)
            loc1 = wa2 * A[0] - wa0 * A[2] + (w2 * c0 - w0 * c2)
            loc2 = wa0 * A[1] - wa1 * A[0] + (w0 * c1 - w1 * c0)
            qf = u0 * (aG[j, 0] + R[0, 0] * loc0 + R[0, 1] * loc1 + R[0, 2] * loc2 - ap0[0])
            qf += u1 * (aG[j, 1] + R[1, 0] * loc0 + R[1, 1] * loc1 + R[1, 2] * loc2 - ap0[1])
            qf += u2 * (aG[j, 2] + R[2, 0] * loc0 + R[2, 1] * loc1 + R[2, 2] * loc2 - ap0[2])
            if rigid:
                # minus the attachment's free acceleration beyond the centre of mass's:
                # R_p (ω̇0 × ρ + ω × (ω × ρ)), body-frame terms rotated to the world
                b0, b1, b2 = y[op + 4], y[op + 5], y[op + 6]
                q0 = b1 * att[i, 2] - b2 * att[i, 1]
                q1 = b2 * att[i, 0] - b0 * att[i, 2]
                q2 = b0 * att[i, 1] - b1 * att[i, 0]
                k0 = wpd[1] * att[i, 2] - wpd[2] * att[i, 1] + (b1 * q2 - b2 * q1)
                k1 = wpd[2] * att[i, 0] - wpd[0] * att[i, 2] + (b2 * q0 - b0 * q2)
                k2 = wpd[0] * att[i, 1] - wpd[1] * att[i, 0] + (b0 * q1 - b1 * q0)
                for a in range(3):
                    qf -= u_out[r, i, a] * (Rp[a, 0] * k0 + Rp[a, 1] * k1 + Rp[a, 2] * k2)
                _sigma(Rp, att, i, u0, u1, u2, sp, i)
            target = (ld * ld + l * ldd - (e0 * e0 + e1 * e1 + e2 * e2)) / L
            rhs[i] = qf - target if taut[r, i] else 0.0
        for i in range(m):
            for k in range(m):
                if not (taut[r, i] and taut[r, k]):
                    K[i, k] = 1.0 if i == k else 0.0
                    continue
                dot = (
                    u_out[r, i, 0] * u_out[r, k, 0]
                    + u_out[r, i, 1] * u_out[r, k, 1]
                    + u_out[r, i, 2] * u_out[r, k, 2]
                )
                v = dot / mp[r]
                if quad[i] == quad[k]:
                    j = quad[i]
                    v += dot / mass[j]
                    for a in range(3):
                        v += s[i, a] * s[k, a] / inertia[j, a]
                if rigid:
                    v += _payload_term(rigid, Ipi, sp, i, k)
                K[i, k] = v
        _solve(K, rhs, m)
        # accelerations with the cables
        for a in range(3):
            ap = ap0[a]
            for i in range(m):
                ap += rhs[i] * u_out[r, i, a] / mp[r]
            ap_out[r, a] = ap
            out[a] = y[3 + a]
            out[3 + a] = ap
        for i in range(m):
            t = rhs[i]
            ten[r, i] = t
            j = quad[i]
            A = arm[i]
            for a in range(3):
                aG[j, a] -= t * u_out[r, i, a] / mass[j]
            # arm × (−t ub)
            wd[j, 0] += -t * (A[1] * ub[i, 2] - A[2] * ub[i, 1]) / inertia[j, 0]
            wd[j, 1] += -t * (A[2] * ub[i, 0] - A[0] * ub[i, 2]) / inertia[j, 1]
            wd[j, 2] += -t * (A[0] * ub[i, 1] - A[1] * ub[i, 0]) / inertia[j, 2]
            if rigid:
                # ω̇_p += I⁻¹ (ρ × t R_pᵀu) = t I⁻¹ σ
                for a in range(3):
                    wpd[a] += t * (
                        Ipi[a, 0] * sp[i, 0] + Ipi[a, 1] * sp[i, 1] + Ipi[a, 2] * sp[i, 2]
                    )
        for j in range(n):
            qw, qx, qy, qz = y[oq + 4 * j], y[oq + 4 * j + 1], y[oq + 4 * j + 2], y[oq + 4 * j + 3]
            w0, w1, w2 = y[ow + 3 * j], y[ow + 3 * j + 1], y[ow + 3 * j + 2]
            for a in range(3):
                out[6 + 3 * j + a] = y[ov + 3 * j + a]
                out[ov + 3 * j + a] = aG[j, a]
                out[ow + 3 * j + a] = wd[j, a]
            # q̇ = ½ q ⊗ [0, ω]
            out[oq + 4 * j] = -0.5 * (qx * w0 + qy * w1 + qz * w2)
            out[oq + 4 * j + 1] = 0.5 * (qw * w0 + qy * w2 - qz * w1)
            out[oq + 4 * j + 2] = 0.5 * (qw * w1 + qz * w0 - qx * w2)
            out[oq + 4 * j + 3] = 0.5 * (qw * w2 + qx * w1 - qy * w0)
        for i in range(m):
            out[ol + i] = y[ol + m + i]
            out[ol + m + i] = ldd_out[r, i]
        if rigid:
            qw, qx, qy, qz = y[op], y[op + 1], y[op + 2], y[op + 3]
            w0, w1, w2 = y[op + 4], y[op + 5], y[op + 6]
            out[op] = -0.5 * (qx * w0 + qy * w1 + qz * w2)
            out[op + 1] = 0.5 * (qw * w0 + qy * w2 - qz * w1)
            out[op + 2] = 0.5 * (qw * w1 + qz * w0 - qx * w2)
            out[op + 3] = 0.5 * (qw * w2 + qx * w1 - qy * w0)
            for a in range(3):
                out[op + 4 + a] = wpd[a]


@njit(cache=True)
def impulse(Y, active, mp, mass, inertia, arm, quad, rigid, Ipi, att, lam):  # pragma: no cover
    """Apply the impulses that zero the active cables' stretch rates (in place on ``Y``);
    ``lam`` receives them (N s)."""
    N = Y.shape[0]
    n = mass.shape[0]
    m = quad.shape[0]
    ov = 6 + 3 * n
    ow = 6 + 10 * n
    op = 6 + 13 * n + 2 * m
    dist = np.empty((N, m))
    u = np.empty((N, m, 3))
    rate = np.empty((N, m))
    s = np.empty((N, m, 3))
    sp = np.empty((N, m, 3))
    geometry(Y, n, m, quad, arm, rigid, att, dist, u, rate, s, sp)
    K = np.empty((m, m))
    b = np.empty(m)
    for r in range(N):
        for i in range(m):
            b[i] = rate[r, i] if active[r, i] else 0.0
            for k in range(m):
                if not (active[r, i] and active[r, k]):
                    K[i, k] = 1.0 if i == k else 0.0
                    continue
                dot = u[r, i, 0] * u[r, k, 0] + u[r, i, 1] * u[r, k, 1] + u[r, i, 2] * u[r, k, 2]
                v = dot / mp[r]
                if quad[i] == quad[k]:
                    j = quad[i]
                    v += dot / mass[j]
                    for a in range(3):
                        v += s[r, i, a] * s[r, k, a] / inertia[j, a]
                if rigid:
                    v += _payload_term(rigid, Ipi, sp[r], i, k)
                K[i, k] = v
        _solve(K, b, m)
        y = Y[r]
        for i in range(m):
            L = b[i]
            lam[r, i] = L
            if L == 0.0:
                continue
            j = quad[i]
            for a in range(3):
                y[3 + a] += L * u[r, i, a] / mp[r]
                y[ov + 3 * j + a] -= L * u[r, i, a] / mass[j]
            # Δω = I⁻¹ (arm × (−L Rᵀu)) = −L s / I
            for a in range(3):
                y[ow + 3 * j + a] -= L * s[r, i, a] / inertia[j, a]
            if rigid:
                # Δω_p = I_C⁻¹ (ρ × L R_pᵀu) = L I_C⁻¹ σ
                for a in range(3):
                    y[op + 4 + a] += L * (
                        Ipi[a, 0] * sp[r, i, 0] + Ipi[a, 1] * sp[r, i, 1] + Ipi[a, 2] * sp[r, i, 2]
                    )


@njit(cache=True)
def project_positions(Y, taut, mp, mass, arm, quad, rigid, att, iterations):  # pragma: no cover
    """Move the payload and multirotor centres (mass-weighted) so that the taut cables'
    ``|d| = l`` (Gauss-Newton, ``iterations`` passes), in place."""
    N = Y.shape[0]
    n = mass.shape[0]
    m = quad.shape[0]
    ol = 6 + 13 * n
    dist = np.empty((N, m))
    u = np.empty((N, m, 3))
    rate = np.empty((N, m))
    s = np.empty((N, m, 3))
    sp = np.empty((N, m, 3))
    K = np.empty((m, m))
    b = np.empty(m)
    for _ in range(iterations):
        geometry(Y, n, m, quad, arm, rigid, att, dist, u, rate, s, sp)
        for r in range(N):
            y = Y[r]
            for i in range(m):
                b[i] = -(dist[r, i] - y[ol + i]) if taut[r, i] else 0.0
                for k in range(m):
                    if not (taut[r, i] and taut[r, k]):
                        K[i, k] = 1.0 if i == k else 0.0
                        continue
                    dot = (
                        u[r, i, 0] * u[r, k, 0] + u[r, i, 1] * u[r, k, 1] + u[r, i, 2] * u[r, k, 2]
                    )
                    v = dot / mp[r]
                    if quad[i] == quad[k]:
                        v += dot / mass[quad[i]]
                    K[i, k] = v
            _solve(K, b, m)
            for i in range(m):
                mu = b[i]
                j = quad[i]
                for a in range(3):
                    y[a] -= mu * u[r, i, a] / mp[r]
                    y[6 + 3 * j + a] += mu * u[r, i, a] / mass[j]


@njit(cache=True)
def attitude_control(
    f_des, psi, Rq, w, inertia, wa, za, feedforward, tension, u, arm, com, quad,
    alloc, alloc_inv, fmin, fmax, thrust, moment, command, props, saturated, Rd_out,
):  # fmt: skip  # pragma: no cover - compiled
    """The attitude loop of :meth:`Controller.attitude_command` (outputs filled in place)."""
    N, n = psi.shape
    m = quad.shape[0]
    n_p = alloc.shape[2]
    z = np.empty(3)
    yb = np.empty(3)
    xb = np.empty(3)
    Rd = np.empty((3, 3))
    wr = np.empty(4)
    for r in range(N):
        for j in range(n):
            f0, f1, f2 = f_des[r, j, 0], f_des[r, j, 1], f_des[r, j, 2]
            nf = np.sqrt(f0 * f0 + f1 * f1 + f2 * f2)
            z[0], z[1], z[2] = f0 / nf, f1 / nf, f2 / nf
            c, s = np.cos(psi[r, j]), np.sin(psi[r, j])
            # Mellinger-Kumar: y_B = z × x_C / |.|, x_C = [cψ, sψ, 0]; x_B = y_B × z
            yb[0], yb[1], yb[2] = -z[2] * s, z[2] * c, z[0] * s - z[1] * c
            ny = np.sqrt(yb[0] * yb[0] + yb[1] * yb[1] + yb[2] * yb[2])
            if ny < 1e-12:
                yb[0], yb[1], yb[2] = z[1], -z[0], 0.0
                ny = np.sqrt(yb[0] * yb[0] + yb[1] * yb[1])
            for a in range(3):
                yb[a] /= ny
            xb[0] = yb[1] * z[2] - yb[2] * z[1]
            xb[1] = yb[2] * z[0] - yb[0] * z[2]
            xb[2] = yb[0] * z[1] - yb[1] * z[0]
            for a in range(3):
                Rd[a, 0], Rd[a, 1], Rd[a, 2] = xb[a], yb[a], z[a]
                Rd_out[r, j, a, 0], Rd_out[r, j, a, 1], Rd_out[r, j, a, 2] = xb[a], yb[a], z[a]
            R = Rq[r, j]
            # e_R = ½ (R_dᵀR − RᵀR_d)^∨
            E = np.zeros((3, 3))
            for a in range(3):
                for b in range(3):
                    acc = 0.0
                    for k in range(3):
                        acc += Rd[k, a] * R[k, b]
                    E[a, b] = acc
            e0 = 0.5 * (E[2, 1] - E[1, 2])
            e1 = 0.5 * (E[0, 2] - E[2, 0])
            e2 = 0.5 * (E[1, 0] - E[0, 1])
            w0, w1, w2 = w[r, j, 0], w[r, j, 1], w[r, j, 2]
            I0, I1, I2 = inertia[j, 0], inertia[j, 1], inertia[j, 2]
            k_p, k_d = wa * wa, 2.0 * za * wa
            m0 = I0 * (-k_p * e0 - k_d * w0) + (w1 * I2 * w2 - w2 * I1 * w1)
            m1 = I1 * (-k_p * e1 - k_d * w1) + (w2 * I0 * w0 - w0 * I2 * w2)
            m2 = I2 * (-k_p * e2 - k_d * w2) + (w0 * I1 * w1 - w1 * I0 * w0)
            fz = f0 * R[0, 2] + f1 * R[1, 2] + f2 * R[2, 2]
            if feedforward:
                # x_G × (f_z e_z) + Σ r × (t Rᵀu)
                m0 += com[j, 1] * fz
                m1 -= com[j, 0] * fz
                for i in range(m):
                    if quad[i] != j:
                        continue
                    t = tension[r, i]
                    ub0 = R[0, 0] * u[r, i, 0] + R[1, 0] * u[r, i, 1] + R[2, 0] * u[r, i, 2]
                    ub1 = R[0, 1] * u[r, i, 0] + R[1, 1] * u[r, i, 1] + R[2, 1] * u[r, i, 2]
                    ub2 = R[0, 2] * u[r, i, 0] + R[1, 2] * u[r, i, 1] + R[2, 2] * u[r, i, 2]
                    A = arm[i]
                    m0 += t * (A[1] * ub2 - A[2] * ub1)
                    m1 += t * (A[2] * ub0 - A[0] * ub2)
                    m2 += t * (A[0] * ub1 - A[1] * ub0)
            wr[0], wr[1], wr[2], wr[3] = fz, m0, m1, m2
            sat = False
            for p in range(n_p):
                acc = 0.0
                for k in range(4):
                    acc += alloc_inv[j, p, k] * wr[k]
                command[r, j, p] = acc
                v = acc
                if v < fmin[j]:
                    v = fmin[j]
                    sat = True
                elif v > fmax[j]:
                    v = fmax[j]
                    sat = True
                props[r, j, p] = v
            saturated[r, j] = sat
            for k in range(4):
                acc = 0.0
                for p in range(n_p):
                    acc += alloc[j, k, p] * props[r, j, p]
                if k == 0:
                    thrust[r, j] = acc
                else:
                    moment[r, j, k - 1] = acc


def warmup() -> None:
    """Compile (or load from numba's cache) every function here on a tiny problem (a point
    mass and a rigid payload: the same compiled code, ``rigid`` is an argument)."""
    n = m = 1
    quad = np.zeros(1, dtype=np.intp)
    one = np.ones(1)
    z = np.zeros((1, 3))
    arm = np.zeros((1, 3))
    taut = np.ones((1, 1), dtype=np.bool_)
    g = np.array([0.0, 0.0, -9.81])
    eye = np.eye(3)
    for rigid in (False, True):
        Y = np.zeros((1, 6 + 13 * n + 2 * m + (7 if rigid else 0)))
        Y[0, 2] = -1.0
        Y[0, 6 + 6 * n] = 1.0
        Y[0, 6 + 13 * n] = 1.0
        if rigid:
            Y[0, 6 + 13 * n + 2 * m] = 1.0
        out = [np.empty((1, Y.shape[1])), np.empty((1, 1)), np.empty((1, 3)), np.empty((1, 1))]
        out += [np.empty((1, 1)), np.empty((1, 1, 3))]
        evaluate(
            Y, one[None], z[None], np.zeros((1, 1)), taut, one, z, one, np.ones((1, 3)), z, arm,
            quad, one, True, g, rigid, eye, eye, arm, *out,
        )  # fmt: skip
        impulse(Y.copy(), taut, one, one, np.ones((1, 3)), arm, quad, rigid, eye, arm,
                np.zeros((1, 1)))  # fmt: skip
        project_positions(Y.copy(), taut, one, one, arm, quad, rigid, arm, 1)
    alloc = np.eye(4)[None]
    attitude_control(
        np.array([[[0.0, 0.0, 1.0]]]), np.zeros((1, 1)), np.eye(3)[None, None], z[None],
        np.ones((1, 3)), 1.0, 1.0, True, np.zeros((1, 1)), np.array([[[0.0, 0.0, 1.0]]]),
        arm, z, quad, alloc, alloc, one, one, np.empty((1, 1)), np.empty((1, 1, 3)),
        np.empty((1, 1, 4)), np.empty((1, 1, 4)), np.empty((1, 1), dtype=np.bool_),
        np.empty((1, 1, 3, 3)),
    )  # fmt: skip
