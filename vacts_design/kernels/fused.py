"""Fused compiled kernel: tension space, wrench set and capacity margin of a design in one pass.

:func:`fused_kernel` does, design after design, what the staged path does stage after stage
over the whole batch (:mod:`vacts_design.kernels.tension_search`, then
:func:`vacts_design.model.margin.capacity_margin` with its compiled bounded least squares): the
tension interval of every single-cable multirotor (closed-form thrust window, eq. 33; statics,
eqs. 19-21), then, from those intervals and the wrench matrix W (eq. 16), the capacity margin
γ by hyperplane shifting (Sec. IV-A) and, for designs outside W_a, the certified Euclidean
distance.  No array over the designs is written between the stages; each thread works on its
own range of designs.

The same arithmetic in the same order, so the same numbers bit for bit:

* **Tension intervals.**  The slack of a multirotor is sampled at ``samples`` tensions
  (:func:`_samples`: :func:`vacts_design.kernels.tension_search._samples` with every parameter
  read once, so that the compiler evaluates four tensions per SIMD instruction) and the ends
  are refined by Brent's method exactly as :func:`~vacts_design.kernels.tension_search._brent`,
  but many searches at a time: the Brent searches of a block of designs share *lanes*, and one
  call of :func:`_lane_eval` evaluates the slack for every lane at once (a vectorised loop over
  lanes; a search is sequential, different searches are not).  Each lane runs the same
  iteration as ``_brent``, and ``_lane_eval`` is ``tension_search._eval`` written without
  branches, so every search visits the same tensions and ends where the staged kernel ends.
* **Margin.**  The facet normals are the generalized cross products from the same Laplace
  expansion tables (:func:`vacts_design.model.wrench._minor_plan`), every sum is taken in the
  order numpy's batch-last ``einsum`` takes it (sequential over the summed index), the
  scale of the QP tolerance sums like ``numpy.sum`` (pairwise), and the outside distance is
  :func:`vacts_design.kernels.box_ls._active_set_one` with its certificate, accepted exactly
  when :func:`vacts_design.model.margin.distance_to_zonotope` accepts it at its first stage.

What it does not decide is handed back: a design is marked (``state = 1``) when one of its
cables had no feasible sample (the staged path searches those again more densely), when an
input is not finite, when some required vertex is outside W_a and the bounded least squares
did not certify its distance, or when a cable's interval is a single point for every cable.
The caller (:mod:`vacts_design.model.pipeline`) computes those designs on the staged path.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .box_ls import LEAF, _active_set_one
from .normals import unrolled_normals
from .packing import CLASSIFY_STEP, RESULT

__all__ = ["LANES", "fused_kernel"]

_INF = math.inf
_BIG = 1e300
_NRES = len(RESULT)
_WIDTH = 51

#: Brent searches evaluated together (one SIMD loop over the lanes).
LANES = 8
#: Designs per block: their searches share the lanes.
BLOCK = 32

# rows of the lane array S (each row LANES wide)
_X = 51  # the tension evaluated
_O = 52  # 7 outputs: s_hi, s_lo, s_tau, fz_min, fz_max, ‖f‖, window empty
_G = 59  # the slack g (as tension_search._g)
_ROWS = 60


@njit(**LEAF)
def _lane_eval(S):
    """``tension_search._eval`` and ``_g`` for every lane: parameters in rows 0-50 of ``S``
    (row-major, ``LANES`` wide), the tension in row 51, outputs into rows 52-59."""
    for lane in range(LANES):
        t = S[_X * LANES + lane]
        ux = S[0 * LANES + lane]
        uy = S[1 * LANES + lane]
        uz = S[2 * LANES + lane]
        c = S[3 * LANES + lane]
        s = S[4 * LANES + lane]
        w = S[5 * LANES + lane]
        fx = t * ux
        fy = t * uy
        fz = t * uz + w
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
        mg = S[7 * LANES + lane] * S[6 * LANES + lane]
        wx, wy, wz = -mg * xz, -mg * yz, -mg * zz
        gx0 = S[8 * LANES + lane]
        gx1 = S[9 * LANES + lane]
        gx2 = S[10 * LANES + lane]
        mx = -(gx1 * wz - gx2 * wy)
        my = -(gx2 * wx - gx0 * wz)
        mz = -(gx0 * wy - gx1 * wx)
        kind = S[29 * LANES + lane]
        drum = kind == 2.0
        guide = kind == 1.0
        r00 = S[36 * LANES + lane]
        r01 = S[37 * LANES + lane]
        r02 = S[38 * LANES + lane]
        r10 = S[39 * LANES + lane]
        r11 = S[40 * LANES + lane]
        r12 = S[41 * LANES + lane]
        r20 = S[42 * LANES + lane]
        r21 = S[43 * LANES + lane]
        r22 = S[44 * LANES + lane]
        uwy = r01 * ubx + r11 * uby + r21 * ubz
        uwz = r02 * ubx + r12 * uby + r22 * ubz
        dy, dz = -uwy, -uwz
        nd = math.sqrt(dy * dy + dz * dz)
        flat = nd < 1e-12
        inn = 1.0 / nd
        py = 0.0 if flat else dy * inn
        pz = -1.0 if flat else dz * inn
        rd = S[45 * LANES + lane]
        rr = S[47 * LANES + lane] * rd
        e0, e1, e2 = S[46 * LANES + lane], -rr * pz, rr * py
        o0 = S[33 * LANES + lane]
        o1 = S[34 * LANES + lane]
        o2 = S[35 * LANES + lane]
        q0 = S[30 * LANES + lane]
        q1 = S[31 * LANES + lane]
        q2 = S[32 * LANES + lane]
        ix = o0 + r00 * e0 + r01 * e1 + r02 * e2 if drum else q0
        iy = o1 + r10 * e0 + r11 * e1 + r12 * e2 if drum else q1
        iz = o2 + r20 * e0 + r21 * e1 + r22 * e2 if drum else q2
        tpt = e1 * uwz - e2 * uwy if drum else (rd if guide else 0.0)
        mx += t * (iy * ubz - iz * uby)
        my += t * (iz * ubx - ix * ubz)
        mz += t * (ix * uby - iy * ubx)
        fmin = S[27 * LANES + lane]
        fmax = S[28 * LANES + lane]
        lo = -_INF
        hi = _INF
        a = S[15 * LANES + lane] * mx + S[16 * LANES + lane] * my + S[17 * LANES + lane] * mz
        ib = S[11 * LANES + lane]
        t1 = (fmin - a) * ib
        t2 = (fmax - a) * ib
        t1, t2 = (t2, t1) if t1 > t2 else (t1, t2)
        lo = t1 if t1 > lo else lo
        hi = t2 if t2 < hi else hi
        a = S[18 * LANES + lane] * mx + S[19 * LANES + lane] * my + S[20 * LANES + lane] * mz
        ib = S[12 * LANES + lane]
        t1 = (fmin - a) * ib
        t2 = (fmax - a) * ib
        t1, t2 = (t2, t1) if t1 > t2 else (t1, t2)
        lo = t1 if t1 > lo else lo
        hi = t2 if t2 < hi else hi
        a = S[21 * LANES + lane] * mx + S[22 * LANES + lane] * my + S[23 * LANES + lane] * mz
        ib = S[13 * LANES + lane]
        t1 = (fmin - a) * ib
        t2 = (fmax - a) * ib
        t1, t2 = (t2, t1) if t1 > t2 else (t1, t2)
        lo = t1 if t1 > lo else lo
        hi = t2 if t2 < hi else hi
        a = S[24 * LANES + lane] * mx + S[25 * LANES + lane] * my + S[26 * LANES + lane] * mz
        ib = S[14 * LANES + lane]
        t1 = (fmin - a) * ib
        t2 = (fmax - a) * ib
        t1, t2 = (t2, t1) if t1 > t2 else (t1, t2)
        lo = t1 if t1 > lo else lo
        hi = t2 if t2 < hi else hi
        inverted = fmin > fmax  # no propeller thrust at all: empty window
        lo = _INF if inverted else lo
        hi = -_INF if inverted else hi
        tmax = S[48 * LANES + lane]
        atpt = abs(tpt)
        s_tau = tmax / atpt - t if atpt > 0.0 else _INF
        s_hi = hi - fn
        s_lo = fn - lo
        zero = fn == 0.0
        s_hi = math.nan if zero else s_hi
        s_lo = math.nan if zero else s_lo
        s_tau = math.nan if zero else s_tau
        S[_O * LANES + lane] = s_hi
        S[(_O + 1) * LANES + lane] = s_lo
        S[(_O + 2) * LANES + lane] = s_tau
        S[(_O + 3) * LANES + lane] = math.nan if zero else lo
        S[(_O + 4) * LANES + lane] = math.nan if zero else hi
        S[(_O + 5) * LANES + lane] = math.nan if zero else fn
        S[(_O + 6) * LANES + lane] = math.nan if zero else (1.0 if lo > hi else 0.0)
        v = s_hi
        v = s_lo if s_lo < v else v
        v = s_tau if s_tau < v else v
        nan = (s_hi != s_hi) or (s_lo != s_lo) or (s_tau != s_tau)
        v = -_BIG if (nan or v < -_BIG) else v
        v = _BIG if v > _BIG else v
        S[_G * LANES + lane] = v


@njit(**LEAF)
def _samples(rows, i, start, step, n, wk):
    """``tension_search._samples`` of the parameter row ``rows[i]`` into the rows of ``wk``
    (g, s_hi, fz_min, fz_max, empty), with every parameter read before the loop: the same
    values bit for bit, and the loop over the tensions vectorises."""
    ux, uy, uz = rows[i, 0], rows[i, 1], rows[i, 2]
    c, s = rows[i, 3], rows[i, 4]
    w = rows[i, 5]
    mg = rows[i, 7] * rows[i, 6]
    gx0, gx1, gx2 = rows[i, 8], rows[i, 9], rows[i, 10]
    ib0, ib1, ib2, ib3 = rows[i, 11], rows[i, 12], rows[i, 13], rows[i, 14]
    a00, a01, a02 = rows[i, 15], rows[i, 16], rows[i, 17]
    a10, a11, a12 = rows[i, 18], rows[i, 19], rows[i, 20]
    a20, a21, a22 = rows[i, 21], rows[i, 22], rows[i, 23]
    a30, a31, a32 = rows[i, 24], rows[i, 25], rows[i, 26]
    fmin, fmax = rows[i, 27], rows[i, 28]
    drum = rows[i, 29] == 2.0
    guide = rows[i, 29] == 1.0
    q0, q1, q2 = rows[i, 30], rows[i, 31], rows[i, 32]
    o0, o1, o2 = rows[i, 33], rows[i, 34], rows[i, 35]
    r00, r01, r02 = rows[i, 36], rows[i, 37], rows[i, 38]
    r10, r11, r12 = rows[i, 39], rows[i, 40], rows[i, 41]
    r20, r21, r22 = rows[i, 42], rows[i, 43], rows[i, 44]
    rd = rows[i, 45]
    xoff = rows[i, 46]
    rr = rows[i, 47] * rd
    tmax = rows[i, 48]
    inverted = fmin > fmax
    for k in range(n):
        t = start + step * k
        fx = t * ux
        fy = t * uy
        fz = t * uz + w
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
        uwy = r01 * ubx + r11 * uby + r21 * ubz
        uwz = r02 * ubx + r12 * uby + r22 * ubz
        dy, dz = -uwy, -uwz
        nd = math.sqrt(dy * dy + dz * dz)
        flat = nd < 1e-12
        inn = 1.0 / nd
        py = 0.0 if flat else dy * inn
        pz = -1.0 if flat else dz * inn
        e0, e1, e2 = xoff, -rr * pz, rr * py
        ix = o0 + r00 * e0 + r01 * e1 + r02 * e2 if drum else q0
        iy = o1 + r10 * e0 + r11 * e1 + r12 * e2 if drum else q1
        iz = o2 + r20 * e0 + r21 * e1 + r22 * e2 if drum else q2
        tpt = e1 * uwz - e2 * uwy if drum else (rd if guide else 0.0)
        mx += t * (iy * ubz - iz * uby)
        my += t * (iz * ubx - ix * ubz)
        mz += t * (ix * uby - iy * ubx)
        lo = -_INF
        hi = _INF
        a = a00 * mx + a01 * my + a02 * mz
        t1 = (fmin - a) * ib0
        t2 = (fmax - a) * ib0
        t1, t2 = (t2, t1) if t1 > t2 else (t1, t2)
        lo = t1 if t1 > lo else lo
        hi = t2 if t2 < hi else hi
        a = a10 * mx + a11 * my + a12 * mz
        t1 = (fmin - a) * ib1
        t2 = (fmax - a) * ib1
        t1, t2 = (t2, t1) if t1 > t2 else (t1, t2)
        lo = t1 if t1 > lo else lo
        hi = t2 if t2 < hi else hi
        a = a20 * mx + a21 * my + a22 * mz
        t1 = (fmin - a) * ib2
        t2 = (fmax - a) * ib2
        t1, t2 = (t2, t1) if t1 > t2 else (t1, t2)
        lo = t1 if t1 > lo else lo
        hi = t2 if t2 < hi else hi
        a = a30 * mx + a31 * my + a32 * mz
        t1 = (fmin - a) * ib3
        t2 = (fmax - a) * ib3
        t1, t2 = (t2, t1) if t1 > t2 else (t1, t2)
        lo = t1 if t1 > lo else lo
        hi = t2 if t2 < hi else hi
        lo = _INF if inverted else lo
        hi = -_INF if inverted else hi
        atpt = abs(tpt)
        s_tau = tmax / atpt - t if atpt > 0.0 else _INF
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
        wk[0, k] = -_BIG if zero else v
        wk[1, k] = s_hi
        wk[2, k] = math.nan if zero else lo
        wk[3, k] = math.nan if zero else hi
        wk[4, k] = math.nan if zero else (1.0 if lo > hi else 0.0)


# job kinds
_LOWER, _UPPER, _AT_STOP, _HOVER = 0, 1, 2, 3
# columns of a job row: problem, kind, Brent's bracket (x_a, f_a, x_b, f_b), then its
# results: the feasible end, fresh, and the window and thrust of the last evaluation
_J_PROB, _J_KIND, _J_XA, _J_FA, _J_XB, _J_FB, _J_END, _J_FRESH, _J_WLO, _J_WHI, _J_F = range(11)
# Brent state of a lane (columns of the array ``br``)
_XPRE, _FPRE, _XCUR, _FCUR, _XBLK, _FBLK, _SPRE, _SCUR, _XLAST, _ITER = range(10)


@njit(**LEAF)
def _run_jobs(rows, jobs, njobs, res, xtol, S, br, lane_x, lane_job, lane_phase):
    """Every job of a block through the lanes until all are done.

    A job is a Brent search of one interval end (then the evaluation that classifies the
    limit binding there and, for an upper end, the window at it), or one evaluation (the
    window at the search bound, the unloaded hover point).  A lane holds one job at a time;
    each round evaluates every busy lane at once (:func:`_lane_eval`), then each lane takes
    its result and goes on: its Brent iteration (``tension_search._brent``, the same
    operations in the same order), its next evaluation, or the next job.  Written out in
    one function: the helpers a compiler would inline cost reference counting per call.
    """
    nxt = 0
    delta = 0.5 * xtol
    for lane in range(LANES):
        lane_job[lane] = -1
    while True:
        busy = 0
        for lane in range(LANES):
            # 1 consume the last evaluation, 2 start a job, 3 Brent step, 4 Brent done
            act = 1 if lane_job[lane] >= 0 else 2
            while act != 0:
                if act == 2:
                    if nxt >= njobs:
                        break
                    job = nxt
                    nxt += 1
                    lane_job[lane] = job
                    prob = int(jobs[job, _J_PROB])
                    for c in range(_WIDTH):
                        S[c * LANES + lane] = rows[prob, c]
                    kind = int(jobs[job, _J_KIND])
                    if kind == _LOWER or kind == _UPPER:
                        br[lane, _XPRE] = jobs[job, _J_XA]
                        br[lane, _FPRE] = jobs[job, _J_FA]
                        br[lane, _XCUR] = jobs[job, _J_XB]
                        br[lane, _FCUR] = jobs[job, _J_FB]
                        br[lane, _XBLK] = 0.0
                        br[lane, _FBLK] = 0.0
                        br[lane, _SPRE] = 0.0
                        br[lane, _SCUR] = 0.0
                        br[lane, _XLAST] = math.nan
                        br[lane, _ITER] = 0.0
                        act = 3
                    else:
                        lane_x[lane] = rows[prob, 50] if kind == _AT_STOP else 0.0
                        lane_phase[lane] = 1
                        act = 0
                elif act == 1:
                    job = lane_job[lane]
                    kind = int(jobs[job, _J_KIND])
                    prob = int(jobs[job, _J_PROB])
                    phase = lane_phase[lane]
                    act = 2  # the job is done, unless said otherwise
                    if phase == 0:  # a Brent evaluation
                        br[lane, _FCUR] = S[_G * LANES + lane]
                        br[lane, _XLAST] = br[lane, _XCUR]
                        br[lane, _ITER] += 1.0
                        act = 3 if br[lane, _ITER] < 200.0 else 4
                    elif phase == 1 and (kind == _LOWER or kind == _UPPER):
                        # tension_search._binding just outside the end
                        a = S[_O * LANES + lane]
                        b = S[(_O + 1) * LANES + lane]
                        c = S[(_O + 2) * LANES + lane]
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
                        if S[(_O + 6) * LANES + lane] > 0.5:
                            code = 5
                        if kind == _LOWER:
                            res[prob, 0] = jobs[job, _J_END]
                            res[prob, 2] = code
                        else:
                            res[prob, 1] = jobs[job, _J_END]
                            res[prob, 3] = code
                            if jobs[job, _J_FRESH] > 0.5:
                                res[prob, 6] = jobs[job, _J_WLO]
                                res[prob, 7] = jobs[job, _J_WHI]
                                res[prob, 8] = jobs[job, _J_F]
                            else:  # the window and thrust at the end, still to evaluate
                                lane_x[lane] = jobs[job, _J_END]
                                lane_phase[lane] = 2
                                act = 0
                    elif phase == 1 and kind == _HOVER:  # the unloaded hover point
                        ok = (S[_O * LANES + lane] >= 0.0) and (S[(_O + 6) * LANES + lane] < 0.5)
                        res[prob, 9] = S[(_O + 3) * LANES + lane]
                        res[prob, 10] = S[(_O + 4) * LANES + lane]
                        res[prob, _NRES] = 1.0 if ok else 0.0
                    else:  # the window and thrust at the upper end
                        res[prob, 6] = S[(_O + 3) * LANES + lane]
                        res[prob, 7] = S[(_O + 4) * LANES + lane]
                        res[prob, 8] = S[(_O + 5) * LANES + lane]
                    if act == 2:
                        lane_job[lane] = -1
                elif act == 3:  # tension_search._brent up to its next evaluation
                    xpre, fpre = br[lane, _XPRE], br[lane, _FPRE]
                    xcur, fcur = br[lane, _XCUR], br[lane, _FCUR]
                    xblk, fblk = br[lane, _XBLK], br[lane, _FBLK]
                    spre, scur = br[lane, _SPRE], br[lane, _SCUR]
                    if fpre != 0.0 and fcur != 0.0 and (fpre < 0.0) != (fcur < 0.0):
                        xblk, fblk = xpre, fpre
                        spre = scur = xcur - xpre
                    if abs(fblk) < abs(fcur):
                        xpre, xcur, xblk = xcur, xblk, xcur
                        fpre, fcur, fblk = fcur, fblk, fcur
                    sbis = 0.5 * (xblk - xcur)
                    if fcur == 0.0 or abs(sbis) < delta:
                        act = 4
                    else:
                        if abs(spre) > delta and abs(fcur) < abs(fpre):
                            if xpre == xblk:
                                stry = -fcur * (xcur - xpre) / (fcur - fpre)
                            else:
                                dpre = (fpre - fcur) / (xpre - xcur)
                                dblk = (fblk - fcur) / (xblk - xcur)
                                stry = (
                                    -fcur
                                    * (fblk * dblk - fpre * dpre)
                                    / (dblk * dpre * (fblk - fpre))
                                )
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
                        lane_x[lane] = xcur
                        lane_phase[lane] = 0
                        act = 0
                    br[lane, _XPRE], br[lane, _FPRE] = xpre, fpre
                    br[lane, _XCUR], br[lane, _FCUR] = xcur, fcur
                    br[lane, _XBLK], br[lane, _FBLK] = xblk, fblk
                    br[lane, _SPRE], br[lane, _SCUR] = spre, scur
                else:  # the search has ended (``_brent``'s return)
                    job = lane_job[lane]
                    xcur, xblk = br[lane, _XCUR], br[lane, _XBLK]
                    if br[lane, _FCUR] >= 0.0:
                        x_in = xcur
                        fresh = xcur == br[lane, _XLAST]
                    else:
                        x_in = xblk
                        fresh = xblk == br[lane, _XLAST]
                    jobs[job, _J_END] = x_in
                    jobs[job, _J_FRESH] = 1.0 if fresh else 0.0
                    if int(jobs[job, _J_KIND]) == _LOWER:
                        lane_x[lane] = x_in - CLASSIFY_STEP
                    else:
                        if fresh:  # the window at the upper end: Brent's last evaluation
                            jobs[job, _J_WLO] = S[(_O + 3) * LANES + lane]
                            jobs[job, _J_WHI] = S[(_O + 4) * LANES + lane]
                            jobs[job, _J_F] = S[(_O + 5) * LANES + lane]
                        lane_x[lane] = x_in + CLASSIFY_STEP
                    lane_phase[lane] = 1
                    act = 0
            if lane_job[lane] >= 0:
                busy += 1
                S[_X * LANES + lane] = lane_x[lane]
        if busy == 0:
            return
        _lane_eval(S)


@njit(**LEAF)
def _setup(rows, prob, samples, res, jobs, njobs, wk):
    """Sampling of problem ``prob`` (``tension_search._interval`` up to its Brent
    searches): results that need no search into ``res[prob]``, searches and evaluations
    still to do appended to ``jobs``; returns the new number of jobs."""
    start = rows[prob, 49]
    stop = rows[prob, 50]
    step = (stop - start) / (samples - 1)
    _samples(rows, prob, start, step, samples, wk)
    if start == 0.0:  # the first sample is the unloaded hover point
        res[prob, _NRES] = 1.0 if ((wk[1, 0] >= 0.0) and (wk[4, 0] < 0.5)) else 0.0
        res[prob, 9] = wk[2, 0]
        res[prob, 10] = wk[3, 0]
    else:
        jobs[njobs, 0] = prob
        jobs[njobs, 1] = _HOVER
        njobs += 1
    k0 = -1
    rising = 0
    for k in range(samples):
        if wk[0, k] >= 0.0:
            if k0 < 0:
                k0 = k
            if k > 0 and not (wk[0, k - 1] >= 0.0):
                rising += 1
    res[prob, 5] = (1 if wk[0, 0] >= 0.0 else 0) + rising
    res[prob, _NRES + 1] = 0.0
    res[prob, _NRES + 2] = 0.0
    if k0 < 0:
        res[prob, 0] = math.nan
        res[prob, 1] = math.nan
        res[prob, 2] = 6
        res[prob, 3] = 6
        res[prob, 6] = math.nan
        res[prob, 7] = math.nan
        res[prob, 8] = math.nan
        res[prob, _NRES + 2] = 1.0
        return njobs
    k1 = samples - 1
    for k in range(k0 + 1, samples):
        if not (wk[0, k] >= 0.0):
            k1 = k - 1
            break
    for k in range(k1 + 2, samples):
        if wk[0, k] >= 0.0:
            res[prob, _NRES + 1] = 1.0
            break
    if k0 == 0:
        res[prob, 0] = start
        res[prob, 2] = 4
    else:
        jobs[njobs, 0] = prob
        jobs[njobs, 1] = _LOWER
        jobs[njobs, 2] = start + step * k0
        jobs[njobs, 3] = wk[0, k0]
        jobs[njobs, 4] = start + step * (k0 - 1)
        jobs[njobs, 5] = wk[0, k0 - 1]
        njobs += 1
    jobs[njobs, 0] = prob
    if k1 == samples - 1:
        res[prob, 1] = stop
        res[prob, 3] = 0
        jobs[njobs, 1] = _AT_STOP
    else:
        jobs[njobs, 1] = _UPPER
        jobs[njobs, 2] = start + step * k1
        jobs[njobs, 3] = wk[0, k1]
        jobs[njobs, 4] = start + step * (k1 + 1)
        jobs[njobs, 5] = wk[0, k1 + 1]
    return njobs + 1


# --------------------------------------------------------------------------------------
# capacity margin of one design
# --------------------------------------------------------------------------------------
# header of the margin tables (see vacts_design.model.margin.fused_tables)
_T_D, _T_M, _T_NF, _T_Q, _T_NT, _T_N1, _T_NLEV, _T_MSIZE = range(8)
_T_FIRST, _T_LEV, _T_PERM, _T_SIGN, _T_SUB, _T_COMP, _T_TFACE, _T_TCOL, _T_GIDX = range(8, 17)


@njit(**LEAF)
def _pairwise_sum(a, n):
    """``numpy.sum`` of ``a[:n]`` (a reduction over a contiguous last axis: numpy's pairwise
    summation, for n <= 128)."""
    if n < 8:
        res = 0.0
        for i in range(n):
            res += a[i]
        return 0.0 + res
    r0, r1, r2, r3 = a[0], a[1], a[2], a[3]
    r4, r5, r6, r7 = a[4], a[5], a[6], a[7]
    i = 8
    while i < n - (n % 8):
        r0 += a[i]
        r1 += a[i + 1]
        r2 += a[i + 2]
        r3 += a[i + 3]
        r4 += a[i + 4]
        r5 += a[i + 5]
        r6 += a[i + 6]
        r7 += a[i + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += a[i]
        i += 1
    return 0.0 + res


@njit(**LEAF)
def _normals(tab, Wt, N, M1, M2):
    """Unnormalised facet normals ``N`` (d, nF) of the generators ``Wt`` (d·m), from the
    Laplace tables: ``wrench._minors_t`` then ``margin._normals_t`` (``[perm] * sign``)."""
    d, nF = tab[_T_D], tab[_T_NF]
    n1 = tab[_T_N1]
    off = tab[_T_FIRST]
    for e in range(n1):
        M1[e] = Wt[tab[off + e]]
    cur, prev = M2, M1
    pos = tab[_T_LEV]
    for _lev in range(tab[_T_NLEV]):
        k = tab[pos]
        ne = tab[pos + 1]
        # the sign of term j: +1 or -1 (a product by -1 is an exact negation, so
        # acc + (-1)·t is acc - t bit for bit)
        s0 = 1.0 if tab[pos + 2] != 0 else -1.0
        s1 = 1.0 if k > 1 and tab[pos + 3] != 0 else -1.0
        terms = pos + 2 + k  # (iw, im) of term j of entry e at terms + 2 (k e + j)
        for e in range(ne):
            t = terms + 2 * k * e
            # unsigned indices: the compiler need not handle negative ones
            acc = s0 * (Wt[np.uint64(tab[t])] * prev[np.uint64(tab[t + 1])])
            sj = s1
            for j in range(1, k):
                a = Wt[np.uint64(tab[t + 2 * j])] * prev[np.uint64(tab[t + 2 * j + 1])]
                acc += sj * a
                sj = -sj
            cur[e] = acc
        pos = terms + 2 * k * ne
        cur, prev = prev, cur
    # prev holds the top level: (rows of d-1, column subsets); N[i] = top[perm[i]] * sign[i]
    for i in range(d):
        row = tab[tab[_T_PERM] + i]
        sg = float(tab[tab[_T_SIGN] + i])
        for f in range(nF):
            N[i * nF + f] = prev[row * nF + f] * sg


@njit(**LEAF)
def _facets(tab, Wt, rtol, N, M1, M2, aux, G):
    """What ``margin._inside_pass`` computes from W alone, for one design: the facet normals
    ``N``, their norms, validity and reciprocals (``aux`` rows 0, 6, 1), the column norms
    (row 2) and ``G[f, j] = |n̂_f · w_k|`` of the generators k outside facet f; returns
    full rank (W_a has an interior).  The same for every design with the same W, which
    :func:`_margin` then takes from the previous design."""
    d, m, nF, q, nT = tab[_T_D], tab[_T_M], tab[_T_NF], tab[_T_Q], tab[_T_NT]
    if not unrolled_normals(d, m, Wt, N):  # the common shapes written out (kernels.normals)
        _normals(tab, Wt, N, M1, M2)
    norm = aux[0]
    inv = aux[1]
    colnorm = aux[2]
    D = aux[4]
    valid = aux[6]
    for f in range(nF):
        acc = 0.0
        for i in range(d):
            acc += N[i * nF + f] * N[i * nF + f]
        norm[f] = math.sqrt(acc)
    for k in range(m):
        acc = 0.0
        for i in range(d):
            acc += Wt[i * m + k] * Wt[i * m + k]
        colnorm[k] = math.sqrt(acc)
    sub = tab[_T_SUB]
    for f in range(nF):
        bound = colnorm[tab[sub + f * (d - 1)]]
        for j in range(1, d - 1):
            bound = bound * colnorm[tab[sub + f * (d - 1) + j]]
        ok = norm[f] > rtol * bound
        valid[f] = 1.0 if ok else 0.0
        inv[f] = 1.0 / norm[f] if ok else 0.0
    full = False
    if nT > 0 and nF > 0:
        tface, tcol = tab[_T_TFACE], tab[_T_TCOL]
        for T in range(nT):
            fT = tab[tface + T]
            kT = tab[tcol + T]
            acc = 0.0
            for i in range(d):
                acc += N[i * nF + fT] * Wt[i * m + kT]
            D[T] = acc
        gidx, comp = tab[_T_GIDX], tab[_T_COMP]
        for f in range(nF):
            for j in range(q):
                k = tab[comp + f * q + j]
                g = abs(D[tab[gidx + f * q + j]]) * inv[f]
                G[f * q + j] = g
                if valid[f] > 0.5 and g > rtol * colnorm[k]:
                    full = True
    return full


@njit(**LEAF)
def _shift(tab, Wt, lo, hi, P, nv, N, aux, G, gv, fv):
    """Hyperplane shifting of one design from its facets (:func:`_facets`): the smallest
    facet slack ``gv[v]`` of each required vertex and its facet ``fv[v]``
    (``margin._inside_pass``, the same operations in the same order)."""
    d, m, nF, q, nT = tab[_T_D], tab[_T_M], tab[_T_NF], tab[_T_Q], tab[_T_NT]
    inv = aux[1]
    a = aux[3]
    xc = aux[5]
    valid = aux[6]
    if nT > 0 and nF > 0:
        comp = tab[_T_COMP]
        for f in range(nF):
            acc = 0.0
            for j in range(q):
                k = tab[comp + f * q + j]
                acc += G[f * q + j] * (0.5 * (hi[k] - lo[k]))
            a[f] = acc
    else:
        for f in range(nF):
            a[f] = 0.0
    if nF == 0:
        for v in range(nv):
            gv[v] = _INF
            fv[v] = -1
        return
    for f in range(nF):
        if valid[f] < 0.5:
            a[f] = _INF
    for i in range(d):
        acc = 0.0
        for k in range(m):
            acc += Wt[i * m + k] * (0.5 * (lo[k] + hi[k]))
        xc[i] = acc
    for v in range(nv):
        best = 0.0
        bf = -1
        bs = 0.0
        for f in range(nF):
            acc = 0.0
            for i in range(d):
                acc += N[i * nF + f] * (xc[i] - P[v * d + i])
            s = acc * inv[f]
            slack = a[f] - abs(s)
            # np.argmin: the first minimum, or the first NaN
            if bf < 0 or (slack < best and best == best) or (slack != slack and best == best):
                best = slack
                bf = f
                bs = s
        gv[v] = best
        fv[v] = 2 * bf + (1 if bs >= 0 else 0)


@njit(**LEAF)
def _qp_scale(colnorm, d, m, lo, hi, p, work):
    """``margin._scale``: ``max(1, ‖p‖, Σ_k ‖w_k‖ max(|lo_k|, |hi_k|))``; ``colnorm``: the
    ``‖w_k‖`` of :func:`_facets` (the same sums: ``0 + x²`` is ``x²``)."""
    for k in range(m):
        work[k] = colnorm[k] * max(abs(lo[k]), abs(hi[k]))
    s = _pairwise_sum(work, m)
    psq = p[0] * p[0]
    for r in range(1, d):
        psq += p[r] * p[r]
    return max(max(1.0, math.sqrt(psq)), s)


@njit(**LEAF)
def _margin(tab, W, b, Pq, qb, ms, lo_c, hi_c, rtol, tol, mw, qw, iw, out):
    """Capacity margin of design ``b`` (``margin.capacity_margin``) with the tension bounds
    ``lo_c, hi_c``: ``out = [γ, facet, vertex, flat]``; False when the design is left to
    the staged path.  ``mw``: the float scratch of :func:`_margin_scratch`, ``qw`` (1, ...)
    and ``iw`` (int64) the bounded least squares'."""
    d, m = tab[_T_D], tab[_T_M]
    V = Pq.shape[1]
    Wt, P, N, M1, M2, aux, gv, fv, bl, G, memo = mw
    W3, lo2, hi2, p2 = qw
    state, free = iw
    scale = 1.0
    if d == 6:
        scale = ms
        if not (math.isfinite(scale) and scale > 0.0):
            return False
    # the facets of the previous design are kept (memo[0] = 1, memo[1] its full rank): a
    # design with the same W, bit for bit, takes them (a grid sweeps W more slowly than
    # the tension bounds)
    same = memo[0] > 0.5
    for i in range(d):
        for k in range(m):
            x = W[b, i, k]
            if not math.isfinite(x):
                memo[0] = 0.0
                return False
            x = x / scale if i >= 3 else x
            y = Wt[i * m + k]
            if same and (x != y or (x == 0.0 and math.copysign(1.0, x) != math.copysign(1.0, y))):
                same = False
            Wt[i * m + k] = x
            W3[0, i, k] = x
    if not same:
        memo[0] = 0.0
    for k in range(m):
        if not (math.isfinite(lo_c[k]) and math.isfinite(hi_c[k])) or lo_c[k] > hi_c[k]:
            return False
        lo2[0, k] = lo_c[k]
        hi2[0, k] = hi_c[k]
    for v in range(V):
        for i in range(d):
            x = Pq[qb, v, i]
            if not math.isfinite(x):
                return False
            P[v * d + i] = x / scale if i >= 3 else x
    if same:
        full = memo[1] > 0.5
    else:
        full = _facets(tab, Wt, rtol, N, M1, M2, aux, G)
        memo[0] = 1.0
        memo[1] = 1.0 if full else 0.0
    _shift(tab, Wt, lo_c, hi_c, P, V, N, aux, G, gv, fv)
    closed = True
    for k in range(m):
        if hi_c[k] > lo_c[k]:
            closed = False
    for v in range(V):
        if gv[v] != gv[v]:
            return False
        if not (gv[v] < 0.0 or not full):
            continue
        if closed:  # W_a is one point: the staged path's closed form
            return False
        hint = -gv[v] if full else -_INF
        for i in range(d):
            p2[0, i] = P[v * d + i]
        atol = tol * _qp_scale(aux[2], d, m, lo_c, hi_c, p2[0], bl[0])
        U, L = _active_set_one(
            W3, 0, lo2, hi2, p2, bl[1], state, free, bl[2][:d], bl[3][:d], bl[4], bl[5],
            bl[6:6 + m, :m], bl[6 + m], bl[7 + m],
        )  # fmt: skip
        if not math.isfinite(U):
            return False
        L = max(hint, L)
        if not (U - L <= atol or U <= atol):
            return False
        gv[v] = 0.0 if U <= atol else -U
    vb = 0
    for v in range(1, V):
        if gv[v] < gv[vb]:
            vb = v
    out[0] = gv[vb]
    out[1] = fv[vb] if full else -1
    out[2] = vb
    out[3] = 0.0 if full else 1.0
    return True


@njit(**LEAF)
def _search_bound(fmax, w, tmin, uz):
    """``MultirotorStatics.upper_search_bound(u)`` (four propellers), the same operations:
    just beyond the thrust cap ``t_cap = -w u_z + sqrt(F² - w²(1 - u_z²))``, F = 4 f_max."""
    F = 4.0 * fmax
    disc = F * F - (w * w) * (1.0 - uz * uz)
    root = disc if (disc != disc or disc >= 0.0) else 0.0  # np.maximum(disc, 0.0)
    t_cap = -w * uz + math.sqrt(root)
    t_cap = t_cap if disc >= 0 else tmin
    a = t_cap * (1.0 + 1e-9) + 1e-9
    c = tmin + 1e-9
    return a if (a != a or a >= c) else c  # np.maximum(a, c): NaN if either is


# --------------------------------------------------------------------------------------
# the kernel
# --------------------------------------------------------------------------------------
@njit(cache=True, error_model="numpy", nogil=True)
def fused_kernel(
    consts, cols, offsets, varying, src_cable, sin_c, cos_c, src_framed, framed, samples, xtol,
    mr_prob, cable_mr, head_ok, W, Pq, mscale, tab, rtol, tol, b0, b1, lo, hi, limit_lo,
    limit_hi, status, pieces, window, thrust, hover, gamma, ints,
):  # fmt: skip
    """Tension intervals and capacity margin of the designs ``b0 <= b < b1``.

    Parameters
    ----------
    consts, cols, offsets, varying
        The packed tension problems (K distinct multirotor problems), as for
        :func:`vacts_design.kernels.tension_search.tension_intervals_kernel`, but for the
        cable direction and the search bound (columns 0-2 and 50, computed here); a problem
        equal to an earlier one of the same design is copied, not searched.
    src_cable, sin_c, cos_c : int64 (K,), (B, m), (B, m)
        Problem k in its radial heading frame: its direction ``(|sin θ_i|, 0, cos θ_i)`` of
        cable ``i = src_cable[k]`` (-1: given in ``framed``); sines and cosines of the
        inclinations as numpy computed them.
    src_framed, framed : int64 (K,), (G, B, 3)
        Otherwise its direction in the heading frame is ``framed[src_framed[k]]``.
    samples, xtol
        Sampling points of a search and Brent's bracket width (N).
    mr_prob : int64 (n,)
        The problem of multirotor j.
    cable_mr : int64 (m,)
        The multirotor carrying cable i.
    head_ok : int64 (B,)
        0 where a heading is not finite.
    W : (B, d, m)
        Wrench matrices (eq. 16), unscaled.
    Pq : (1 or B, V, d)
        Vertices of the required wrench set.
    mscale : (1 or B,)
        ``moment_scale`` (used for d = 6).
    tab : int64
        Margin tables of (d, m) (:func:`vacts_design.model.margin.fused_tables`).
    rtol, tol
        Degeneracy tolerance of the facet normals and relative tolerance of the QP
        certificate (``margin.RTOL_DEGENERATE``, ``margin.QP_TOL``).
    lo, hi, limit_lo, limit_hi, status, pieces : (B, m)
        Per cable, as :class:`vacts_design.model.tension.TensionResult` (int8 codes; pieces
        int64).
    window, hover : (B, n, 2); thrust : (B, n)
        Per multirotor.
    gamma : (B,)
        γ of the designs whose margin was computed here.
    ints : int64 (B, 4)
        ``[facet, vertex, flat, state]``; state 0: computed here, 1: the margin is left to
        the staged path, 2: the tension intervals too (no feasible sample of a cable, or a
        non-finite input).
    """
    K, width = consts.shape
    n = mr_prob.shape[0]
    m = cable_mr.shape[0]
    d = tab[_T_D]
    V = Pq.shape[1]
    nF = tab[_T_NF]
    B = gamma.shape[0]
    # scratch of a block
    nprob = BLOCK * K
    rows = np.empty((nprob, width))
    res = np.empty((nprob, _NRES + 3))  # + hover ok, split, no feasible sample
    dup = np.empty(nprob, dtype=np.int64)
    jobs = np.empty((3 * nprob, 11))
    wk = np.empty((5, samples))
    S = np.empty(_ROWS * LANES)
    br = np.empty((LANES, 10))
    lane_x = np.empty(LANES)
    lane_job = np.empty(LANES, dtype=np.int64)
    lane_phase = np.empty(LANES, dtype=np.int64)
    bad = np.empty(BLOCK, dtype=np.int64)
    # scratch of a margin
    msize = max(tab[_T_MSIZE], 1)
    wide = max(nF, m, d, tab[_T_NT], 1)
    mw = (
        np.empty(d * m),  # Wt: W (moments scaled), row-major
        np.empty(V * d),  # the required vertices (scaled)
        np.empty(d * max(nF, 1)),  # facet normals
        np.empty(msize),  # Laplace levels
        np.empty(msize),
        np.empty((7, wide)),
        np.empty(V),  # facet slack per vertex
        np.empty(V, dtype=np.int64),  # its facet
        np.empty((8 + m, max(m, d))),  # bounded least squares
        np.empty(max(nF * tab[_T_Q], 1)),  # |n̂_f · w_k| (_facets)
        np.zeros(2),  # the facets of the last W: [kept, full rank]
    )
    qw = (np.empty((1, d, m)), np.empty((1, m)), np.empty((1, m)), np.empty((1, d)))
    iw = (np.empty(m, dtype=np.int64), np.empty(m, dtype=np.int64))
    lo_c = np.empty(m)
    hi_c = np.empty(m)
    mout = np.empty(4)
    P = consts.copy()
    # a parameter that is not finite (NaN anywhere; inf but in 1/b_k and τ_max) leaves the
    # design to the staged path, which reports it (tension._packed_finite)
    const_bad = False
    for j in range(K):
        for w in range(width):
            x = consts[j, w]
            if x != x or (not math.isfinite(x) and not ((11 <= w <= 14) or w == 48)):
                const_bad = True
    for blk in range(b0, b1, BLOCK):
        nb = min(BLOCK, b1 - blk)
        njobs = 0
        for i in range(nb):
            b = blk + i
            bad[i] = 1 if (const_bad or head_ok[b] == 0) else 0
            for j in range(K):
                for c in range(offsets[j], offsets[j + 1]):
                    x = varying[c, b]
                    w = cols[c]
                    P[j, w] = x
                    if x != x or (not math.isfinite(x) and not ((11 <= w <= 14) or w == 48)):
                        bad[i] = 1
                ic = src_cable[j]
                if ic >= 0:  # the radial heading frame, as pipeline._single_inputs
                    P[j, 0] = abs(sin_c[b, ic])
                    P[j, 1] = 0.0
                    P[j, 2] = cos_c[b, ic]
                else:
                    g = src_framed[j]
                    P[j, 0] = framed[g, b, 0]
                    P[j, 1] = framed[g, b, 1]
                    P[j, 2] = framed[g, b, 2]
                P[j, 50] = _search_bound(P[j, 28], P[j, 5], P[j, 49], P[j, 2])
                for w in (0, 1, 2, 50):
                    if not math.isfinite(P[j, w]):
                        bad[i] = 1
                pr = i * K + j
                dup[pr] = -1
                for jj in range(j):
                    same = True
                    for w in range(width):
                        if P[jj, w] != P[j, w]:
                            same = False
                            break
                    if same:
                        dup[pr] = i * K + jj
                        break
                if dup[pr] < 0:
                    for w in range(width):
                        rows[pr, w] = P[j, w]
                    njobs = _setup(rows, pr, samples, res, jobs, njobs, wk)
        _run_jobs(rows, jobs, njobs, res, xtol, S, br, lane_x, lane_job, lane_phase)
        for i in range(nb):
            b = blk + i
            state = 2 if bad[i] else 0
            for j in range(K):
                pr = i * K + j
                if dup[pr] < 0:  # the status, once the hover point is known
                    hover_ok = res[pr, _NRES] > 0.5
                    if res[pr, _NRES + 2] > 0.5:
                        res[pr, 4] = 1 if hover_ok else 3
                        state = 2
                    else:
                        res[pr, 4] = 3 if not hover_ok else (2 if res[pr, _NRES + 1] > 0.5 else 0)
            for j in range(n):
                src = i * K + mr_prob[j]
                if dup[src] >= 0:
                    src = dup[src]
                window[b, j, 0] = res[src, 6]
                window[b, j, 1] = res[src, 7]
                thrust[b, j] = res[src, 8]
                hover[b, j, 0] = res[src, 9]
                hover[b, j, 1] = res[src, 10]
            for k in range(m):
                src = i * K + mr_prob[cable_mr[k]]
                if dup[src] >= 0:
                    src = dup[src]
                lo[b, k] = res[src, 0]
                hi[b, k] = res[src, 1]
                limit_lo[b, k] = int(res[src, 2])
                limit_hi[b, k] = int(res[src, 3])
                status[b, k] = int(res[src, 4])
                pieces[b, k] = int(res[src, 5])
                lo_c[k] = res[src, 0]
                hi_c[k] = res[src, 1]
            if state == 0:
                q = b if Pq.shape[0] == B else 0
                sc = mscale[b] if mscale.shape[0] == B else mscale[0]
                if _margin(tab, W, b, Pq, q, sc, lo_c, hi_c, rtol, tol, mw, qw, iw, mout):
                    gamma[b] = mout[0]
                    ints[b, 0] = int(mout[1])
                    ints[b, 1] = int(mout[2])
                    ints[b, 2] = int(mout[3])
                else:
                    state = 1
            if state != 0:
                gamma[b] = math.nan
                ints[b, 0] = -1
                ints[b, 1] = -1
                ints[b, 2] = 0
            ints[b, 3] = state
