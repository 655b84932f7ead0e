"""Compiled (numba) kernel of the single-cable tension interval: the fast path of issue #4.

It evaluates exactly the model of :mod:`vacts_design.model.tension` (same statics, same winch
exits, same closed-form thrust window, same sampling of ``[tension_min, T_up]`` and the same
rules for pieces, binding limits and statuses), one design after the other in compiled code,
with each interval end refined by Brent's method (as scipy's ``brentq``) instead of
bisection.  Brent keeps a bracket and stops when it is narrower than ``xtol``; the end
returned is the feasible side of that bracket, as on the numpy path, so the two agree to
~2·xtol.  The numpy implementation stays the reference; the tests compare the two.

Per-design parameters are packed into one row of a float array
(:data:`~vacts_design.kernels.packing.LAYOUT`); results are rows of
:data:`~vacts_design.kernels.packing.RESULT`.
Import the kernel through :mod:`vacts_design.kernels.dispatch`, which uses the ahead-of-time build
of this module when there is a current one.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .packing import CLASSIFY_STEP, RESULT

__all__ = ["tension_intervals_kernel"]

_INF = math.inf
_BIG = 1e300


@njit(cache=True, error_model="numpy")
def _eval(t, p, out):
    """Slacks at tension t; out = [s_hi, s_lo, s_tau, fz_min, fz_max, ‖f‖, empty]."""
    ux, uy, uz = p[0], p[1], p[2]
    c, s = p[3], p[4]
    fx = t * ux
    fy = t * uy
    fz = t * uz + p[5]
    fn = math.sqrt(fx * fx + fy * fy + fz * fz)
    if fn == 0.0:
        for k in range(7):
            out[k] = math.nan
        return
    ifn = 1.0 / fn
    zx, zy, zz = fx * ifn, fy * ifn, fz * ifn
    yx, yy, yz = -zz * s, zz * c, zx * s - zy * c
    ny = math.sqrt(yx * yx + yy * yy + yz * yz)
    if ny < 1e-12:
        yx, yy, yz = zy, -zx, 0.0
        ny = math.sqrt(yx * yx + yy * yy)
    iny = 1.0 / ny
    yx, yy, yz = yx * iny, yy * iny, yz * iny
    xx = yy * zz - yz * zy
    xy = yz * zx - yx * zz
    xz = yx * zy - yy * zx
    ubx = xx * ux + xy * uy + xz * uz
    uby = yx * ux + yy * uy + yz * uz
    ubz = zx * ux + zy * uy + zz * uz
    mg = p[7] * p[6]
    wx, wy, wz = -mg * xz, -mg * yz, -mg * zz
    gx0, gx1, gx2 = p[8], p[9], p[10]
    mx = -(gx1 * wz - gx2 * wy)
    my = -(gx2 * wx - gx0 * wz)
    mz = -(gx0 * wy - gx1 * wx)
    kind = p[29]
    if kind == 2.0:  # drum
        r00, r01, r02 = p[36], p[37], p[38]
        r10, r11, r12 = p[39], p[40], p[41]
        r20, r21, r22 = p[42], p[43], p[44]
        uwy = r01 * ubx + r11 * uby + r21 * ubz
        uwz = r02 * ubx + r12 * uby + r22 * ubz
        dy, dz = -uwy, -uwz
        n = math.sqrt(dy * dy + dz * dz)
        if n < 1e-12:
            py, pz = 0.0, -1.0
        else:
            inn = 1.0 / n
            py, pz = dy * inn, dz * inn
        rr = p[47] * p[45]
        e0, e1, e2 = p[46], -rr * pz, rr * py
        ix = p[33] + r00 * e0 + r01 * e1 + r02 * e2
        iy = p[34] + r10 * e0 + r11 * e1 + r12 * e2
        iz = p[35] + r20 * e0 + r21 * e1 + r22 * e2
        tpt = e1 * uwz - e2 * uwy
    else:
        ix, iy, iz = p[30], p[31], p[32]
        tpt = p[45] if kind == 1.0 else 0.0
    mx += t * (iy * ubz - iz * uby)
    my += t * (iz * ubx - ix * ubz)
    mz += t * (ix * uby - iy * ubx)
    lo = -_INF
    hi = _INF
    fmin, fmax = p[27], p[28]
    for k in range(4):
        a = p[15 + 3 * k] * mx + p[16 + 3 * k] * my + p[17 + 3 * k] * mz
        ib = p[11 + k]  # 1 / b_k (see _kernel_interval)
        t1 = (fmin - a) * ib
        t2 = (fmax - a) * ib
        if t1 > t2:
            t1, t2 = t2, t1
        if t1 > lo:
            lo = t1
        if t2 < hi:
            hi = t2
    if fmin > fmax:  # no propeller thrust at all: empty window (as the numpy path)
        lo = _INF
        hi = -_INF
    atpt = abs(tpt)
    s_tau = p[48] / atpt - t if atpt > 0.0 else _INF
    out[0] = hi - fn
    out[1] = fn - lo
    out[2] = s_tau
    out[3] = lo
    out[4] = hi
    out[5] = fn
    out[6] = 1.0 if lo > hi else 0.0


@njit(cache=True, error_model="numpy")
def _samples(p, start, step, n, gs, shi, wlo, whi, emp):
    """``_g`` (and the hover quantities of ``_eval``) at ``start + step·k``, k < n.

    The same arithmetic as :func:`_eval` in the same order (so the same values, bit for
    bit), written without branches so that the compiler evaluates several tensions per
    SIMD instruction: the samples of a search are independent, a Brent step is not.
    """
    ux, uy, uz = p[0], p[1], p[2]
    c, s = p[3], p[4]
    mg = p[7] * p[6]
    gx0, gx1, gx2 = p[8], p[9], p[10]
    drum = p[29] == 2.0
    guide = p[29] == 1.0
    r00, r01, r02 = p[36], p[37], p[38]
    r10, r11, r12 = p[39], p[40], p[41]
    r20, r21, r22 = p[42], p[43], p[44]
    rr = p[47] * p[45]
    fmin, fmax = p[27], p[28]
    inverted = fmin > fmax
    for k in range(n):
        t = start + step * k
        fx = t * ux
        fy = t * uy
        fz = t * uz + p[5]
        fn = math.sqrt(fx * fx + fy * fy + fz * fz)
        ifn = 1.0 / fn
        zx, zy, zz = fx * ifn, fy * ifn, fz * ifn
        yx, yy, yz = -zz * s, zz * c, zx * s - zy * c
        ny = math.sqrt(yx * yx + yy * yy + yz * yz)
        small = ny < 1e-12
        yx = zy if small else yx
        yy = -zx if small else yy
        yz = 0.0 if small else yz
        ny2 = math.sqrt(yx * yx + yy * yy)
        ny = ny2 if small else ny
        iny = 1.0 / ny
        yx, yy, yz = yx * iny, yy * iny, yz * iny
        xx = yy * zz - yz * zy
        xy = yz * zx - yx * zz
        xz = yx * zy - yy * zx
        ubx = xx * ux + xy * uy + xz * uz
        uby = yx * ux + yy * uy + yz * uz
        ubz = zx * ux + zy * uy + zz * uz
        wx, wy, wz = -mg * xz, -mg * yz, -mg * zz
        mx = -(gx1 * wz - gx2 * wy)
        my = -(gx2 * wx - gx0 * wz)
        mz = -(gx0 * wy - gx1 * wx)
        # drum exit (selected when the winch is a drum)
        uwy = r01 * ubx + r11 * uby + r21 * ubz
        uwz = r02 * ubx + r12 * uby + r22 * ubz
        dy, dz = -uwy, -uwz
        nd = math.sqrt(dy * dy + dz * dz)
        flat = nd < 1e-12
        inn = 1.0 / nd
        py = 0.0 if flat else dy * inn
        pz = -1.0 if flat else dz * inn
        e0, e1, e2 = p[46], -rr * pz, rr * py
        ix = p[33] + r00 * e0 + r01 * e1 + r02 * e2 if drum else p[30]
        iy = p[34] + r10 * e0 + r11 * e1 + r12 * e2 if drum else p[31]
        iz = p[35] + r20 * e0 + r21 * e1 + r22 * e2 if drum else p[32]
        tpt = e1 * uwz - e2 * uwy if drum else (p[45] if guide else 0.0)
        mx += t * (iy * ubz - iz * uby)
        my += t * (iz * ubx - ix * ubz)
        mz += t * (ix * uby - iy * ubx)
        lo = -_INF
        hi = _INF
        for q in range(4):
            a = p[15 + 3 * q] * mx + p[16 + 3 * q] * my + p[17 + 3 * q] * mz
            ib = p[11 + q]
            t1 = (fmin - a) * ib
            t2 = (fmax - a) * ib
            swap = t1 > t2
            t1, t2 = (t2, t1) if swap else (t1, t2)
            lo = t1 if t1 > lo else lo
            hi = t2 if t2 < hi else hi
        lo = _INF if inverted else lo
        hi = -_INF if inverted else hi
        atpt = abs(tpt)
        s_tau = p[48] / atpt - t if atpt > 0.0 else _INF
        s_hi = hi - fn
        s_lo = fn - lo
        zero = fn == 0.0
        s_hi = math.nan if zero else s_hi
        v = s_hi
        v = s_lo if s_lo < v else v
        v = s_tau if s_tau < v else v
        nan = (s_hi != s_hi) or (s_lo != s_lo) or (s_tau != s_tau)
        v = -_BIG if (nan or v < -_BIG) else v
        v = _BIG if v > _BIG else v
        gs[k] = -_BIG if zero else v
        shi[k] = s_hi
        wlo[k] = math.nan if zero else lo
        whi[k] = math.nan if zero else hi
        emp[k] = math.nan if zero else (1.0 if lo > hi else 0.0)


@njit(cache=True, error_model="numpy")
def _g(t, p, out):
    """The slack g(t) (N): the smallest of the three, -1e300 for NaN (as np.minimum)."""
    _eval(t, p, out)
    a, b, c = out[0], out[1], out[2]
    if a != a or b != b or c != c:
        return -_BIG
    v = a
    if b < v:
        v = b
    if c < v:
        v = c
    if v < -_BIG:
        return -_BIG
    if v > _BIG:
        return _BIG
    return v


@njit(cache=True, error_model="numpy")
def _binding(out):
    a, b, c = out[0], out[1], out[2]
    a = -_INF if math.isnan(a) else a
    b = -_INF if math.isnan(b) else b
    c = -_INF if math.isnan(c) else c
    code = 1
    best = a
    if b < best:
        best = b
        code = 2
    if c < best:
        code = 3
    if out[6] > 0.5:
        code = 5
    return code


@njit(cache=True, error_model="numpy")
def _brent(xa, fa, xb, fb, p, out, xtol):
    """Brent's root bracketing (scipy brentq).

    Returns (feasible end, infeasible end, fresh): ``fresh`` when the feasible end is the
    point evaluated last, so that ``out`` holds its slacks.
    """
    xpre, fpre, xcur, fcur = xa, fa, xb, fb
    xblk, fblk, spre, scur = 0.0, 0.0, 0.0, 0.0
    x_last = math.nan  # the point ``out`` holds the slacks of
    for _ in range(200):
        if fpre != 0.0 and fcur != 0.0 and (fpre < 0.0) != (fcur < 0.0):
            xblk, fblk = xpre, fpre
            spre = scur = xcur - xpre
        if abs(fblk) < abs(fcur):
            xpre, xcur, xblk = xcur, xblk, xcur
            fpre, fcur, fblk = fcur, fblk, fcur
        delta = 0.5 * xtol
        sbis = 0.5 * (xblk - xcur)
        if fcur == 0.0 or abs(sbis) < delta:
            break
        if abs(spre) > delta and abs(fcur) < abs(fpre):
            if xpre == xblk:
                stry = -fcur * (xcur - xpre) / (fcur - fpre)
            else:
                dpre = (fpre - fcur) / (xpre - xcur)
                dblk = (fblk - fcur) / (xblk - xcur)
                stry = -fcur * (fblk * dblk - fpre * dpre) / (dblk * dpre * (fblk - fpre))
            if 2.0 * abs(stry) < min(abs(spre), 3.0 * abs(sbis) - delta):
                spre = scur
                scur = stry
            else:
                spre = sbis
                scur = sbis
        else:
            spre = sbis
            scur = sbis
        xpre, fpre = xcur, fcur
        if abs(scur) > delta:
            xcur += scur
        else:
            xcur += delta if sbis > 0.0 else -delta
        fcur = _g(xcur, p, out)
        x_last = xcur
    # xcur and xblk bracket the boundary (or fcur == 0, xcur feasible)
    if fcur >= 0.0:
        return xcur, xblk, xcur == x_last
    return xblk, xcur, xblk == x_last


_NRES = len(RESULT)


@njit(cache=True, error_model="numpy")
def _interval(p, samples, xtol, out, feas, gs, work, r):
    """Tension interval of one design (parameter row ``p``) into the result row ``r``."""
    hover_ok = True
    start = p[49]
    stop = p[50]
    step = (stop - start) / (samples - 1)
    shi, wlo, whi, emp = work[0], work[1], work[2], work[3]
    _samples(p, start, step, samples, gs, shi, wlo, whi, emp)
    for k in range(samples):
        feas[k] = gs[k] >= 0.0
    if start == 0.0:  # the first sample is the unloaded hover point
        hover_ok = (shi[0] >= 0.0) and (emp[0] < 0.5)
        r[9] = wlo[0]
        r[10] = whi[0]
    else:
        _eval(0.0, p, out)
        hover_ok = (out[0] >= 0.0) and (out[6] < 0.5)
        r[9] = out[3]
        r[10] = out[4]
    k0 = -1
    rising = 0
    for k in range(samples):
        if feas[k]:
            if k0 < 0:
                k0 = k
            if k > 0 and not feas[k - 1]:
                rising += 1
    r[5] = (1 if feas[0] else 0) + rising
    if k0 < 0:
        r[0] = math.nan
        r[1] = math.nan
        r[2] = 6
        r[3] = 6
        r[4] = 1 if hover_ok else 3
        r[6] = math.nan
        r[7] = math.nan
        r[8] = math.nan
        return
    k1 = samples - 1
    for k in range(k0 + 1, samples):
        if not feas[k]:
            k1 = k - 1
            break
    split = False
    for k in range(k1 + 2, samples):
        if feas[k]:
            split = True
            break
    r[4] = 3 if not hover_ok else (2 if split else 0)
    if k0 == 0:
        r[0] = start
        r[2] = 4
    else:
        a = start + step * k0
        c = start + step * (k0 - 1)
        x_in, _, _ = _brent(a, gs[k0], c, gs[k0 - 1], p, out, xtol)
        _eval(x_in - CLASSIFY_STEP, p, out)
        r[0] = x_in
        r[2] = _binding(out)
    fresh = False
    if k1 == samples - 1:
        r[1] = stop
        r[3] = 0
    else:
        a = start + step * k1
        c = start + step * (k1 + 1)
        x_in, _, fresh = _brent(a, gs[k1], c, gs[k1 + 1], p, out, xtol)
        if fresh:  # the window and thrust at the upper end: Brent's last evaluation
            r[6] = out[3]
            r[7] = out[4]
            r[8] = out[5]
        _eval(x_in + CLASSIFY_STEP, p, out)
        r[1] = x_in
        r[3] = _binding(out)
    if not fresh:
        _eval(r[1], p, out)
        r[6] = out[3]
        r[7] = out[4]
        r[8] = out[5]


@njit(cache=True, error_model="numpy")
def tension_intervals_kernel(consts, cols, offsets, varying, samples, xtol, res_out):
    """Tension intervals of the n single-cable multirotors of B designs in one pass.

    ``consts`` (n, width) are the constant rows of the multirotors; the varying entries of
    multirotor j for design b are ``varying[offsets[j]:offsets[j+1], b]`` at the columns
    ``cols[offsets[j]:offsets[j+1]]``.  A multirotor whose complete parameter row equals
    that of an earlier multirotor of the same design (a symmetric system, rows put in the
    heading frame by the caller) copies its result instead of searching again; rows with a
    NaN never compare equal, so they are always searched.  ``res_out`` (n, len(RESULT), B).
    """
    B = res_out.shape[2]
    n, width = consts.shape
    out = np.empty(7)
    feas = np.empty(samples, dtype=np.bool_)
    gs = np.empty(samples)
    work = np.empty((4, samples))
    r = np.empty(_NRES)
    P = consts.copy()
    for b in range(B):
        for j in range(n):
            p = P[j]
            for c in range(offsets[j], offsets[j + 1]):
                p[cols[c]] = varying[c, b]
            dup = -1
            for jj in range(j):
                same = True
                for w in range(width):
                    if P[jj, w] != p[w]:
                        same = False
                        break
                if same:
                    dup = jj
                    break
            if dup >= 0:
                for e in range(_NRES):
                    res_out[j, e, b] = res_out[dup, e, b]
            else:
                _interval(p, samples, xtol, out, feas, gs, work, r)
                for e in range(_NRES):
                    res_out[j, e, b] = r[e]
