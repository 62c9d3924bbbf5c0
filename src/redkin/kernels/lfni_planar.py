"""Fused LFNI full output of planar x-y machines (n = 2; paper Eqs. 24-26, Sec. 4.1): the x-y machine
whose pin turns with arm 1 (``chains.planar``: p = (x, y), gamma from arm 1's two-link problem).

Two parallel passes over the poses, the NumPy arctan2 / arccos between them (their NumPy SIMD values
differ from libm's in the last bit; cos, sin and hypot are libm's in both):

* :func:`planar_inputs_T`: the motion (``chains.planar.planar_motion_T``: the elbow of arm 1, the turn of
  its distal link, d gamma / dp, the reach of the R-R-R chains, the status) and each leg's arctan2 /
  arccos arguments (``PlanarArmIK.actuation_T``, ``PlanarRRIK.proximal_T``);
* :func:`planar_indices_T`: from the motion and each leg's base angle, the legs' values, rows and
  closure (``PlanarArmIK.actuation_T``, ``PlanarRRIK.actuation_T``), J_t (Eq. 16), the 2 x 2
  counterparts by the adjugate (``indices.tcp_error_gains_T``: E, EX, EY, EZ), the first minimiser and
  the reason bits (1 a stroke, 2 every counterpart singular, 8 the motion or a leg does not close).

Every step repeats the NumPy reference's operations in its order (``REDKIN_BACKEND=numpy``): equal bit for
bit (tests/test_kernels_lfni_planar.py). Layout: p (2, N) pose-last in, outputs pose-first as
``LocalIndices`` holds them; ``prange`` over poses; ``fastmath`` off; ``cache=True``.
Importing this module compiles nothing.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from .lfni import close_block
from .lfni_chain import planar_rr_forearm, wrap

INF = np.inf
BLOCK = 256
#: Leg kinds: the arm carrying the platform (``PlanarArmIK``), a planar R-R-R leg (``PlanarRRIK``).
ARM, PLANAR_RR = 0, 1


@njit(inline="always", error_model="numpy")
def _frames(x, y, z0, c, s, g_x, g_y, st, kx, ky, o):
    """The motion's frames into o (24,): r 0..2, R 3..11, J_r 12..17, J_w 18..23 (row-major (3, 3) and (3, 2))
    from cos, sin gamma and d gamma / dp; NaN throughout where the status st is not 0."""
    for k in range(12, 24):
        o[k] = 0.0
    o[0], o[1], o[2] = x, y, z0
    o[3], o[4], o[5], o[6], o[7], o[8], o[9], o[10], o[11] = c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0
    o[12 + kx], o[14 + ky] = 1.0, 1.0
    o[22 + kx], o[22 + ky] = g_x, g_y
    if st != 0:
        for k in range(24):
            o[k] = np.nan


@njit(inline="always", error_model="numpy")
def _leg_point(o, B, A):
    """R A (plain sums, ``closed_forms._platform_vector_T``) and c = r + R A - B at the frames o."""
    RA0 = (o[3] * A[0] + o[4] * A[1]) + o[5] * A[2]
    RA1 = (o[6] * A[0] + o[7] * A[1]) + o[8] * A[2]
    RA2 = (o[9] * A[0] + o[10] * A[1]) + o[11] * A[2]
    return RA0, RA1, RA2, (o[0] + RA0) - B[0], (o[1] + RA1) - B[1], (o[2] + RA2) - B[2]


@njit(cache=True, parallel=True, error_model="numpy")
def planar_inputs_T(pT, kx, ky, mo, reach, kind, geo):
    """The motion F (5, N) (cos gamma, sin gamma, d gamma / dx, d gamma / dy, status) and each leg's arctan2
    arguments c_y, c_x and arccos argument (m, N) (NaN outside [-1, 1]; 1 for an arm, which has none) at poses
    pT (2, N) [m]. mo (16,): B_x, B_y, l1, l2, mode, u0_x, u0_y, l1 l1, l2 l2, 2 l1, |u0|^2, RANK_RTOL l1 l2,
    cos gamma0, sin gamma0, z0, - of the arm (planar._arm_turn_T); reach (c, 10): an R-R-R chain's B, A (platform frame) [m],
    l1^2, l2^2 [m^2], 2 l1 [m] and the leg it is (-1: none; then its arccos argument is that leg's, the same
    operations); geo (m, 4, 3): B, A, (l1^2, l2^2, 2 l1), - per leg."""
    N, m = pT.shape[1], kind.shape[0]
    F, cy, cx, cos_in = np.empty((5, N)), np.empty((m, N)), np.empty((m, N)), np.empty((m, N))
    bx, by, l1, mode, u0x, u0y, l1l1, l2l2, two_l1, u0n, rank_l1l2, cg, sg = (
        mo[0], mo[1], mo[2], mo[4], mo[5], mo[6], mo[7], mo[8], mo[9], mo[10], mo[11], mo[12], mo[13])
    for blk in prange((N + BLOCK - 1) // BLOCK):  # scratch once per block of poses
        o, lc = np.empty(24), np.empty((m, 3))
        p0, p1 = blk * BLOCK, min(N, (blk + 1) * BLOCK)
        for p in range(p0, p1):  # the arm (planar._arm_turn_T, its order of operations): no libm call, SIMD
            x, y = pT[kx, p], pT[ky, p]
            cx_, cy_ = x - bx, y - by
            d2 = cx_ * cx_ + cy_ * cy_
            dist = math.sqrt(d2)
            ci = (l1l1 + d2 - l2l2) / (two_l1 * dist)
            sin_in = mode * math.sqrt(1.0 - ci * ci)
            ux, uy = cx_ / dist, cy_ / dist
            ex, ey = l1 * (ci * ux - sin_in * uy), l1 * (ci * uy + sin_in * ux)
            dx, dy = cx_ - ex, cy_ - ey
            norm = math.sqrt(u0n * (dx * dx + dy * dy))
            ct, s_t = (u0x * dx + u0y * dy) / norm, (u0x * dy - u0y * dx) / norm
            cross = dx * ey - dy * ex
            st = 0.0 if math.isfinite(x) & math.isfinite(y) else 3.0
            st = 5.0 if (st == 0.0) & ~(abs(ci) <= 1.0) else st
            st = 2.0 if (st == 0.0) & ~(abs(cross) > rank_l1l2) else st
            F[0, p], F[1, p], F[2, p], F[3, p], F[4, p] = ct * cg - s_t * sg, s_t * cg + ct * sg, ex / cross, ey / cross, st
        for p in range(p0, p1):  # the legs' arguments and the R-R-R chains' reach, pose by pose (hypot)
            x, y = pT[kx, p], pT[ky, p]
            f0, f1 = F[0, p], F[1, p]
            _frames(x, y, mo[14], f0, f1, F[2, p], F[3, p], 0, kx, ky, o)  # (the frames before the status)
            for i in range(m):
                _, _, _, c0, c1, _ = _leg_point(o, geo[i, 0], geo[i, 1])
                ci = 1.0
                if kind[i] == PLANAR_RR:
                    d = math.hypot(c0, c1)
                    ci = (geo[i, 2, 0] + d * d - geo[i, 2, 1]) / (geo[i, 2, 2] * d)
                    ci = ci if abs(ci) <= 1.0 else np.nan
                lc[i, 0], lc[i, 1], lc[i, 2] = c1, c0, ci
            st = F[4, p]
            for k in range(reach.shape[0]):  # an R-R-R chain's reach (PlanarRRIK.proximal_T's test)
                leg = np.int64(reach[k, 9])
                if leg >= 0:
                    ci = lc[leg, 2]
                else:
                    A0, A1, A2 = reach[k, 3], reach[k, 4], reach[k, 5]
                    v0 = x + ((f0 * A0 + -f1 * A1) + 0.0 * A2) - reach[k, 0]
                    v1 = y + ((f1 * A0 + f0 * A1) + 0.0 * A2) - reach[k, 1]
                    d = math.hypot(v0, v1)
                    ci = (reach[k, 6] + d * d - reach[k, 7]) / (reach[k, 8] * d)
                if st == 0 and not abs(ci) <= 1.0:
                    st = 5.0
            F[4, p] = st
            for i in range(m):  # the legs see the motion's NaN frames where it does not close
                closed = st == 0
                cy[i, p] = lc[i, 0] if closed else np.nan
                cx[i, p] = lc[i, 1] if closed else np.nan
                cos_in[i, p] = lc[i, 2] if closed or kind[i] != PLANAR_RR else np.nan
    return F, cy, cx, cos_in


@njit(inline="always", error_model="numpy")
def _arm_row(o, B, A, sc, theta1, row):
    """PlanarArmIK.actuation_T at the frames o from its arctan2 theta1 [rad]: row (2,), (value, closed).
    sc: l1 [m], home value, reference angle [rad], closure tol [m]."""
    RA0, RA1, RA2, c0, c1, c2 = _leg_point(o, B, A)
    finite = math.isfinite(c0) and math.isfinite(c1) and math.isfinite(c2)
    for k in range(3, 12):
        if not math.isfinite(o[k]):
            finite = False
    tol = sc[3]
    length = math.sqrt(c0 * c0 + c1 * c1 + c2 * c2)
    closed = finite and abs(length - sc[0]) <= tol and abs(c2) <= tol and abs(o[11] - 1.0) <= tol
    th = wrap(theta1 - sc[2])
    t0, t1 = -c1, c0  # Z x c
    m0, m1, m2 = -RA2 * t1, RA2 * t0, RA0 * t1 - RA1 * t0  # R A x (Z x c)
    den = c0 * c0 + c1 * c1
    for j in range(2):
        v = (t0 * o[12 + j] + t1 * o[14 + j]) + ((m0 * o[18 + j] + m1 * o[20 + j]) + m2 * o[22 + j])
        row[j] = v / den if closed else np.nan
    return (sc[1] + th if closed else np.nan), closed


@njit(inline="always", error_model="numpy")
def _planar_rr_row(o, B, A, v, sc, theta1, row):
    """PlanarRRIK.actuation_T at the frames o from its base angle theta1 (arctan2 + mode arccos) [rad]:
    row (2,), (value, closed). v (3, 3): E0 - B, z x (E0 - B), z; sc: z . (E0 - B), home value,
    1e-12 l1 l2, the closure tol [m], the reference angle [rad] (as ``lfni_chain._planar_rr_row``)."""
    RA0, RA1, RA2, c0, c1, c2 = _leg_point(o, B, A)
    finite = math.isfinite(c0) and math.isfinite(c1) and math.isfinite(c2)
    for k in range(3, 12):
        if not math.isfinite(o[k]):
            finite = False
    th = wrap(theta1 - sc[4])
    tol = sc[3]
    closed = finite and math.isfinite(th) and abs(c2) <= tol and abs(o[11] - 1.0) <= tol
    if not closed:
        th = 0.0
    d0, d1, d2, x0, x1, x2, power = planar_rr_forearm(th, sc[0], v[0], v[1], v[2], RA0, RA1, RA2, c0, c1, c2)
    regular = abs(power) > sc[2]
    for j in range(2):  # the einsums over k (one entry of each J_r, J_w column nonzero: exact in any order)
        w = (d0 * o[12 + j] + d1 * o[14 + j] + d2 * o[16 + j]) + (x0 * o[18 + j] + x1 * o[20 + j] + x2 * o[22 + j])
        row[j] = (w / power if regular else np.nan) if closed else np.nan
    return (sc[1] + th if closed else np.nan), closed


@njit(cache=True, error_model="numpy")
def _planar_block(blk, N, pT, kx, ky, z0, F, theta1, kind, geo, rr_v, sc, lo, hi, tool, theta, legs, rtol, full,
                  E, E_dir, lfni, argmin, code):
    """Block blk (BLOCK poses) of :func:`planar_indices_T`, stage by stage: the frames, legs and J_t pose by pose,
    then each counterpart as a straight-line loop over the block (SIMD), the scratch allocated once here:
    o (24,), row (2,), Jb (m, 2, BLOCK), Jt (6, BLOCK) row-major (3, 2), bits, arg (BLOCK,) int64, best (BLOCK,),
    allinf (BLOCK,) bool, Eb (s, BLOCK), Ed (s, 3, BLOCK)."""
    m, s = kind.shape[0], legs.shape[0]
    o, row, Jb, Jt = np.empty(24), np.empty(2), np.empty((m, 2, BLOCK)), np.empty((6, BLOCK))
    bits, arg, best, allinf = np.empty(BLOCK, np.int64), np.empty(BLOCK, np.int64), np.empty(BLOCK), np.empty(BLOCK, np.bool_)
    Eb, Ed = np.empty((s, BLOCK)), np.empty((s, 3, BLOCK))
    p0 = blk * BLOCK
    nb = min(N, p0 + BLOCK) - p0
    for j in range(nb):
        p = p0 + j
        _frames(pT[kx, p], pT[ky, p], z0, F[0, p], F[1, p], F[2, p], F[3, p], F[4, p], kx, ky, o)
        b_ = 8 if F[4, p] != 0 else 0
        for i in range(m):
            if kind[i] == ARM:
                value, closed = _arm_row(o, geo[i, 0], geo[i, 1], sc[i], theta1[i, p], row)
            else:
                value, closed = _planar_rr_row(o, geo[i, 0], geo[i, 1], rr_v[i], sc[i], theta1[i, p], row)
            if not closed:
                b_ |= 8
            if math.isfinite(value) and not (value >= lo[i] and value <= hi[i]):
                b_ |= 1
            Jb[i, 0, j], Jb[i, 1, j] = row[0], row[1]
        bits[j] = b_
        t0 = (tool[0] * o[3] + tool[1] * o[4]) + tool[2] * o[5]  # t = R tool (a dgemv: the plain sum)
        t1 = (tool[0] * o[6] + tool[1] * o[7]) + tool[2] * o[8]
        t2 = (tool[0] * o[9] + tool[1] * o[10]) + tool[2] * o[11]
        for c in range(2):  # J_t = J_r + J_w x t (Eq. 16)
            wx, wy, wz = o[18 + c], o[20 + c], o[22 + c]
            Jt[c, j] = o[12 + c] + (wy * t2 - wz * t1)
            Jt[2 + c, j] = o[14 + c] + (wz * t0 - wx * t2)
            Jt[4 + c, j] = o[16 + c] + (wx * t1 - wy * t0)
        best[j], arg[j], allinf[j] = INF, 0, True
    for u in range(s):  # indices.tcp_error_gains_T: the 2 x 2 adjugate over det, then _finish; vectorised
        i, k = legs[u, 0], legs[u, 1]
        w0, w1 = theta[i], theta[k]
        for j in range(nb):
            a, b, c, d = Jb[i, 0, j], Jb[i, 1, j], Jb[k, 0, j], Jb[k, 1, j]
            hadamard = math.sqrt(a * a + b * b) * math.sqrt(c * c + d * d)
            det = a * d - b * c
            ok = abs(det) > rtol * hadamard
            inv00, inv01, inv10, inv11 = d / det, -b / det, -c / det, a / det
            g0, g1 = (Jt[0, j] * inv00 + Jt[1, j] * inv10) * w0, (Jt[0, j] * inv01 + Jt[1, j] * inv11) * w1
            e0 = g0 * g0 + g1 * g1
            g0, g1 = (Jt[2, j] * inv00 + Jt[3, j] * inv10) * w0, (Jt[2, j] * inv01 + Jt[3, j] * inv11) * w1
            e1 = g0 * g0 + g1 * g1
            g0, g1 = (Jt[4, j] * inv00 + Jt[5, j] * inv10) * w0, (Jt[4, j] * inv01 + Jt[5, j] * inv11) * w1
            e2 = g0 * g0 + g1 * g1
            Eu = math.sqrt(e0 + e1 + e2) * 1.0  # _finish: times 1 / |scale|, scale 1
            Eu = Eu if ok else INF
            if full:
                Eb[u, j] = Eu
                Ed[u, 0, j] = math.sqrt(e0) * 1.0 if ok else INF
                Ed[u, 1, j] = math.sqrt(e1) * 1.0 if ok else INF
                Ed[u, 2, j] = math.sqrt(e2) * 1.0 if ok else INF
            better = ok & (Eu < best[j])  # indices.min_and_argmin: the first minimiser
            best[j] = Eu if better else best[j]
            arg[j] = u if better else arg[j]
            allinf[j] = allinf[j] & ~(ok & (Eu != INF))  # isinf(E).all(): a NaN is not +inf
    close_block(p0, nb, full, Eb, Ed, bits, allinf, best, arg, E, E_dir, code, lfni, argmin)


@njit(cache=True, parallel=True, error_model="numpy")
def planar_indices_T(pT, kx, ky, z0, F, theta1, kind, geo, rr_v, sc, lo, hi, tool, theta, legs, rtol, full):
    """E (N, s), EX/EY/EZ (N, s, 3), LFNI (N,), argmin (N,) and reason bits (N,) int8 of a planar x-y machine
    at poses pT (2, N) [m] from its motion F (5, N) and the legs' base angles theta1 (m, N) [rad]
    (:func:`planar_inputs_T`, then NumPy's arctan2 + mode arccos).

    kind (m,) ARM or PLANAR_RR; geo (m, 4, 3) as :func:`planar_inputs_T`; rr_v (m, 3, 3) the R-R-R legs'
    E0 - B, z x (E0 - B), z; sc (m, 5): an arm's l1, home value, reference angle, tol; an R-R-R leg's as
    :func:`_planar_rr_row`; lo, hi (m,) strokes [rad]; tool (3,) [m]; theta (m,) the weights; legs (s, 2)
    the counterparts; rtol the singularity tolerance; full False: E, E_dir not written (one row)."""
    N, s = pT.shape[1], legs.shape[0]
    E = np.empty((N if full else 1, s))
    E_dir = np.empty((N if full else 1, s, 3))
    lfni, argmin, code = np.empty(N), np.empty(N, np.int64), np.empty(N, np.int8)
    for blk in prange((N + BLOCK - 1) // BLOCK):  # blk as int64: numba types prange's index uint64 in one pass
        _planar_block(np.int64(blk), N, pT, kx, ky, z0, F, theta1, kind, geo, rr_v, sc, lo, hi, tool, theta, legs,
                      rtol, full, E, E_dir, lfni, argmin, code)
    return E, E_dir, lfni, argmin, code
