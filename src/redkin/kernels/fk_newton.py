"""Compiled Newton forward kinematics of one pose of a distance-leg model, and its small solvers.

The per-pose algorithm of :func:`redkin.analysis.forward._newton_T` (Eqs. 7-14, the square Newton of
Eq. 20 and Gauss-Newton on the normal equations for k > n legs): the same start, tolerances, iteration
bound, decision order and FK_STATUS codes, on scratch arrays the caller allocates once per block of
poses (no per-pose allocation, no BLAS call). The batched entry points that run it over a ``prange``
loop are in :mod:`redkin.kernels.fk`; the paper family's scalar and lockstep form in
:mod:`redkin.kernels.fk_zbg`.

Bit for bit with the reference where the formulas are the same: the parameterisation frames, the leg
vectors and lengths (Eqs. 7-9), J_b (Eq. 14, structural zeros skipped as in the reference), and the
n <= 3 adjugate inverse of :func:`redkin.core.linalg.inverse_or_singular_T` are written out in the
reference's order of operations (numba keeps IEEE order: no fast-math, no FMA contraction). Two places
can differ in the last bit: R A_i where the reference's ``tensordot`` goes through BLAS (exact when each
A_i has at most one non-zero platform-frame coordinate, as in the paper family A/B), and n > 3 (the
reference's LAPACK inverse; here Gaussian elimination with partial pivoting): there the iterates agree
to rounding (~1e-15 relative) and the statuses agree unless a test sits on a threshold.

Parameterisation codes (:data:`FRAMES`): 0 z-beta-gamma (Eqs. 5, 6, 10, 12), 1 xyz-fixed-angles,
2 x-y-phi, 3 xyz, 4 xyz-phi, 5 the 6-D x-y-z-Rx-Ry-Rz description of a derived motion without
constraining legs (6-UPS family: x = p).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .small3 import adjugate3, leg_row_entry, row_norm_product

#: Status codes, as kinematics.FK_STATUS (converged, max_iterations, singular, non_finite, diverged, unreachable).
CONVERGED, MAX_ITERATIONS, SINGULAR, NON_FINITE, DIVERGED, UNREACHABLE = 0, 1, 2, 3, 4, 5
#: Parameterisation codes of the kernels.
FRAMES = ("z-beta-gamma", "xyz-fixed-angles", "x-y-phi", "xyz", "xyz-phi", "xyz-RxRyRz")


@njit(cache=True, error_model="numpy")
def frames(code, p, r, R, Jr, Jw):
    """r (3,), R (3, 3), J_r, J_w (3, n) at one pose p (n,) of parameterisation ``code`` (:data:`FRAMES`),
    in the order of operations of model/pose.py."""
    Jr[:, :] = 0.0
    Jw[:, :] = 0.0
    if code == 0:  # z-beta-gamma, Eqs. (5), (6), (10), (12)
        z, beta, gamma = p[0], p[1], p[2]
        cb, sb, cg, sg = math.cos(beta), math.sin(beta), math.cos(gamma), math.sin(gamma)
        zc, zs = z * cb, z * sb
        r[0], r[1], r[2] = 0.0, -zs, zc
        R[0, 0], R[0, 1], R[0, 2] = cg, 0.0, sg
        R[1, 0], R[1, 1], R[1, 2] = sb * sg, cb, -sb * cg
        R[2, 0], R[2, 1], R[2, 2] = -cb * sg, sb, cb * cg
        Jr[1, 0], Jr[1, 1], Jr[2, 0], Jr[2, 1] = -sb, -zc, cb, -zs
        Jw[0, 1], Jw[1, 2], Jw[2, 2] = 1.0, cb, sb
    elif code == 1:  # xyz-fixed-angles: R = Rz(psi) Ry(theta) Rx(phi)
        cf, sf = math.cos(p[3]), math.sin(p[3])
        ct, st = math.cos(p[4]), math.sin(p[4])
        cp, sp = math.cos(p[5]), math.sin(p[5])
        r[0], r[1], r[2] = p[0], p[1], p[2]
        R[0, 0], R[0, 1], R[0, 2] = cp * ct, cp * st * sf - sp * cf, cp * st * cf + sp * sf
        R[1, 0], R[1, 1], R[1, 2] = sp * ct, sp * st * sf + cp * cf, sp * st * cf - cp * sf
        R[2, 0], R[2, 1], R[2, 2] = -st, ct * sf, ct * cf
        Jr[0, 0] = Jr[1, 1] = Jr[2, 2] = 1.0
        Jw[0, 3], Jw[1, 3], Jw[2, 3] = cp * ct, sp * ct, -st
        Jw[0, 4], Jw[1, 4] = -sp, cp
        Jw[2, 5] = 1.0
    elif code == 2:  # x-y-phi
        c, s = math.cos(p[2]), math.sin(p[2])
        r[0], r[1], r[2] = p[0], p[1], 0.0
        R[0, 0], R[0, 1], R[0, 2] = c, -s, 0.0
        R[1, 0], R[1, 1], R[1, 2] = s, c, 0.0
        R[2, 0], R[2, 1], R[2, 2] = 0.0, 0.0, 1.0
        Jr[0, 0] = Jr[1, 1] = 1.0
        Jw[2, 2] = 1.0
    elif code == 3:  # xyz
        r[0], r[1], r[2] = p[0], p[1], p[2]
        for i in range(3):
            for j in range(3):
                R[i, j] = 1.0 if i == j else 0.0
        Jr[0, 0] = Jr[1, 1] = Jr[2, 2] = 1.0
    elif code == 4:  # xyz-phi
        c, s = math.cos(p[3]), math.sin(p[3])
        r[0], r[1], r[2] = p[0], p[1], p[2]
        R[0, 0], R[0, 1], R[0, 2] = c, -s, 0.0
        R[1, 0], R[1, 1], R[1, 2] = s, c, 0.0
        R[2, 0], R[2, 1], R[2, 2] = 0.0, 0.0, 1.0
        Jr[0, 0] = Jr[1, 1] = Jr[2, 2] = 1.0
        Jw[2, 3] = 1.0
    else:  # xyz-RxRyRz (chains.motion.XYZRxRyRz.frames_T): R = Rx(alpha) Ry(beta) Rz(gamma)
        ca, sa = math.cos(p[3]), math.sin(p[3])
        cb, sb = math.cos(p[4]), math.sin(p[4])
        cg, sg = math.cos(p[5]), math.sin(p[5])
        c00, c01, c02 = cb, sa * sb, -ca * sb
        c10, c11, c12 = 0.0, ca, sa
        c20, c21, c22 = sb, -sa * cb, ca * cb
        R[0, 0], R[1, 0], R[2, 0] = cg * c00 + sg * c10, cg * c01 + sg * c11, cg * c02 + sg * c12
        R[0, 1], R[1, 1], R[2, 1] = cg * c10 - sg * c00, cg * c11 - sg * c01, cg * c12 - sg * c02
        R[0, 2], R[1, 2], R[2, 2] = c20, c21, c22
        r[0], r[1], r[2] = p[0], p[1], p[2]
        Jr[0, 0] = Jr[1, 1] = Jr[2, 2] = 1.0
        Jw[0, 3] = 1.0
        Jw[0, 4], Jw[1, 4], Jw[2, 4] = c10, c11, c12
        Jw[0, 5], Jw[1, 5], Jw[2, 5] = c20, c21, c22


@njit(cache=True, error_model="numpy")
def _legs(r, R, A, B, target, a, w, q, res):
    """a_i = R A_i, d = r + a_i - B_i, q_i = |d|, w_i = d / q_i (Eqs. 7-9) and res_i = q_i - target_i;
    returns max_i |res_i| (NaN if any is NaN, as np.max)."""
    k = A.shape[0]
    worst = 0.0
    for i in range(k):
        d0 = 0.0
        d1 = 0.0
        d2 = 0.0
        for j in range(3):
            aj = A[i, 0] * R[j, 0] + A[i, 1] * R[j, 1] + A[i, 2] * R[j, 2]
            a[i, j] = aj
        d0 = r[0] + a[i, 0] - B[i, 0]
        d1 = r[1] + a[i, 1] - B[i, 1]
        d2 = r[2] + a[i, 2] - B[i, 2]
        qi = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        q[i] = qi
        w[i, 0], w[i, 1], w[i, 2] = d0 / qi, d1 / qi, d2 / qi
        e = qi - target[i]
        res[i] = e
        ae = abs(e)
        if math.isnan(ae) or math.isnan(worst):  # NaN propagates, as np.max
            worst = np.nan
        elif ae > worst:
            worst = ae
    return worst


@njit(cache=True, error_model="numpy")
def _inverse_jacobian(w, a, Jr, Jw, zr, zw, J):
    """J_b rows w_i^T J_r + (a_i x w_i)^T J_w (Eq. 14), accumulated as kinematics.inverse_jacobian_T."""
    k, n = J.shape
    for i in range(k):
        c0 = a[i, 1] * w[i, 2] - a[i, 2] * w[i, 1]
        c1 = a[i, 2] * w[i, 0] - a[i, 0] * w[i, 2]
        c2 = a[i, 0] * w[i, 1] - a[i, 1] * w[i, 0]
        for j in range(n):
            J[i, j] = leg_row_entry(zr, zw, j, w[i, 0], w[i, 1], w[i, 2], c0, c1, c2, Jr[0, j], Jr[1, j], Jr[2, j],
                                    Jw[0, j], Jw[1, j], Jw[2, j])


@njit(cache=True, error_model="numpy")
def solve(M, rhs, step, work, rtol):
    """step = -M^{-1} rhs for square M (n, n); returns True where singular (core.linalg's test:
    |det M| <= rtol prod_i ||row_i||, or a non-finite step). n <= 3: the adjugate of
    inverse_or_singular_T in its order of operations; n > 3: elimination with partial pivoting."""
    n = M.shape[0]
    had = row_norm_product(M)
    if n == 3:
        _, det, a00, a01, a02, a10, a11, a12, a20, a21, a22 = adjugate3(
            M[0, 0], M[0, 1], M[0, 2], M[1, 0], M[1, 1], M[1, 2], M[2, 0], M[2, 1], M[2, 2])
        if not abs(det) > rtol * had:
            return True
        r0, r1, r2 = rhs[0], rhs[1], rhs[2]
        step[0] = -((a00 / det) * r0 + (a01 / det) * r1 + (a02 / det) * r2)
        step[1] = -((a10 / det) * r0 + (a11 / det) * r1 + (a12 / det) * r2)
        step[2] = -((a20 / det) * r0 + (a21 / det) * r1 + (a22 / det) * r2)
    elif n == 2:
        a, b, c, d = M[0, 0], M[0, 1], M[1, 0], M[1, 1]
        det = a * d - b * c
        if not abs(det) > rtol * had:
            return True
        step[0] = -((d / det) * rhs[0] + (-b / det) * rhs[1])
        step[1] = -((-c / det) * rhs[0] + (a / det) * rhs[1])
    elif n == 1:
        det = M[0, 0]
        if not abs(det) > rtol * had:
            return True
        step[0] = -((1.0 / det) * rhs[0])
    else:
        for i in range(n):
            for j in range(n):
                work[i, j] = M[i, j]
            work[i, n] = rhs[i]
        det = 1.0
        for col in range(n):
            piv = col
            big = abs(work[col, col])
            for i in range(col + 1, n):
                if abs(work[i, col]) > big:
                    big, piv = abs(work[i, col]), i
            if not big > 0.0:
                return True
            if piv != col:
                for j in range(n + 1):
                    work[col, j], work[piv, j] = work[piv, j], work[col, j]
                det = -det
            det *= work[col, col]
            for i in range(col + 1, n):
                f = work[i, col] / work[col, col]
                for j in range(col, n + 1):
                    work[i, j] -= f * work[col, j]
        if not abs(det) > rtol * had:
            return True
        for i in range(n - 1, -1, -1):
            s = work[i, n]
            for j in range(i + 1, n):
                s -= work[i, j] * step[j]
            step[i] = s / work[i, i]
        for i in range(n):
            step[i] = -step[i]
    for i in range(n):
        if not math.isfinite(step[i]):
            return True
    return False


@njit(inline="always", error_model="numpy")
def pass_status(res_max, bound, tol, impossible, stalled, fit):
    """Status of a Newton pass from its largest residual res_max [m], kinematics._newton_T's tests in its
    order: max_iterations unless non-finite, diverged past ``bound``, converged within ``tol``, a
    stalled Gauss-Newton step (``stalled``: converged if ``fit``, else unreachable), unreachable by the
    length test (``impossible``)."""
    decided = MAX_ITERATIONS
    finite = math.isfinite(res_max)
    if not finite:
        decided = NON_FINITE
    if finite and res_max > bound:
        decided = DIVERGED
    converged = res_max <= tol
    if converged:
        decided = CONVERGED
    if stalled and finite and not converged and res_max <= bound:
        decided = CONVERGED if fit else UNREACHABLE
    if impossible:
        decided = UNREACHABLE
    return decided


@njit(cache=True, inline="always", error_model="numpy")
def newton_one(code, A, B, zr, zw, target, p, tol, max_iter, fit, bound, impossible, rtol,
                r, R, Jr, Jw, a, w, q, res, J, M, g, step, work):
    """Newton / Gauss-Newton of kinematics._newton_T for one pose, in place on p (n,);
    returns (status, iterations, residual at the returned p)."""
    k, n = J.shape
    square = k == n
    stalled = False
    status = MAX_ITERATIONS
    iterations = 0
    residual = np.inf
    for it in range(max_iter + 1):
        frames(code, p, r, R, Jr, Jw)
        res_max = _legs(r, R, A, B, target, a, w, q, res)
        residual = res_max
        iterations = it
        decided = pass_status(res_max, bound, tol, impossible, stalled, fit)
        status = decided
        if decided != MAX_ITERATIONS or it == max_iter:
            break
        _inverse_jacobian(w, a, Jr, Jw, zr, zw, J)
        if square:
            for i in range(n):
                g[i] = res[i]
            for i in range(n):
                for j in range(n):
                    M[i, j] = J[i, j]
        else:  # normal equations J^T J x = J^T res, sums over the legs in order
            for i in range(n):
                for j in range(n):
                    s = 0.0
                    for kk in range(k):
                        s += J[kk, i] * J[kk, j]
                    M[i, j] = s
                s = 0.0
                for kk in range(k):
                    s += J[kk, i] * res[kk]
                g[i] = s
        if solve(M, g, step, work, rtol):
            status = SINGULAR
            break
        big = 0.0
        for i in range(n):
            p[i] += step[i]
            if abs(step[i]) > big:
                big = abs(step[i])
        if not square:
            stalled = big <= tol
    return status, iterations, residual
