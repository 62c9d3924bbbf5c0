"""Compiled batched Newton forward kinematics of distance-leg models, and the fused Monte Carlo solve.

The NumPy reference is :func:`redkin.analysis.forward._newton_T` (Eqs. 7-14, the square Newton of Eq. 20 and
Gauss-Newton on the normal equations for k > n legs) and :func:`redkin.analysis.monte_carlo.perturbed_tcp_solves`
(Algorithm 1, lines 6-9). These kernels run the same per-pose algorithm (same start, tolerances,
iteration bound, decision order and FK_STATUS codes), one pose per iteration (or one lane of a
lockstep pass) of a ``prange`` loop over blocks of poses with per-block scratch (no per-pose allocation,
no BLAS call, no temporaries the size of the batch). They know no model: geometry and the parameterisation code come in as arrays and integers
(:func:`distance_geometry` builds them from a model).

Bit for bit with the reference where the formulas are the same: the parameterisation frames, the leg
vectors and lengths (Eqs. 7-9), J_b (Eq. 14, structural zeros skipped as in the reference), and the
n <= 3 adjugate inverse of :func:`redkin.core.linalg.inverse_or_singular_T` are written out in the
reference's order of operations (numba keeps IEEE order: no fast-math, no FMA contraction). Two places
can differ in the last bit: R A_i where the reference's ``tensordot`` goes through BLAS (exact when each
A_i has at most one non-zero platform-frame coordinate, as in the paper family A/B), and n > 3 (the
reference's LAPACK inverse; here Gaussian elimination with partial pivoting): there the iterates agree
to rounding (~1e-15 relative) and the statuses agree unless a test sits on a threshold.

The paper family's square case (z-beta-gamma, three legs) runs :func:`_zbg3_lockstep`: the Newton of
:func:`_newton_zbg3` (the same Newton written out in scalars) over LANES poses at once in structure-of-arrays
form, each pass a scalar loop of the trig calls and two straight-line loops (decision, step) that LLVM turns
into SIMD over the poses (ymm vsqrtpd/vdivpd; a mask for the poses already decided), ~2x the scalar Newton
per thread; the fused Monte Carlo runs its draws through the same lockstep. The array-generic
:func:`_newton_one` serves every other case. The tests hold the lockstep lane by lane with the scalar
Newton and both bit for bit with the reference.

Calls between the compiled functions pass counters and flags as ``np.int64(...)`` / ``np.bool_(...)``:
numba compiles a callee once per argument type, and a bare constant is typed as a literal of its value,
which would compile the callee again for each value passed.

Parameterisation codes (:data:`FRAMES`): 0 z-beta-gamma (Eqs. 5, 6, 10, 12), 1 xyz-fixed-angles,
2 x-y-phi, 3 xyz, 4 xyz-phi, 5 the 6-D x-y-z-Rx-Ry-Rz description of a derived motion without
constraining legs (6-UPS family: x = p).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from .small3 import adjugate3, leg_row_entry, leg_vector, zbg_leg_row

#: Status codes, as forward.FK_STATUS (converged, max_iterations, singular, non_finite, diverged, unreachable).
CONVERGED, MAX_ITERATIONS, SINGULAR, NON_FINITE, DIVERGED, UNREACHABLE = 0, 1, 2, 3, 4, 5
#: Parameterisation codes of the kernels.
FRAMES = ("z-beta-gamma", "xyz-fixed-angles", "x-y-phi", "xyz", "xyz-phi", "xyz-RxRyRz")
#: Solves per block of a prange loop (each block allocates its scratch once).
BLOCK = 256


@njit(cache=True, error_model="numpy")
def _frames(code, p, r, R, Jr, Jw):
    """r (3,), R (3, 3), J_r, J_w (3, n) at one pose p (n,), in the order of operations of model/pose.py."""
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
def _solve(M, rhs, step, work, rtol):
    """step = -M^{-1} rhs for square M (n, n); returns True where singular (core.linalg's test:
    |det M| <= rtol prod_i ||row_i||, or a non-finite step). n <= 3: the adjugate of
    inverse_or_singular_T in its order of operations; n > 3: elimination with partial pivoting."""
    n = M.shape[0]
    had = 1.0
    for i in range(n):
        s = 0.0
        for j in range(n):
            s += M[i, j] * M[i, j]
        had = had * math.sqrt(s) if i else math.sqrt(s)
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
def _pass_status(res_max, bound, tol, impossible, stalled, fit):
    """Status of a Newton pass from its largest residual res_max [m], forward._newton_T's tests in its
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
def _newton_one(code, A, B, zr, zw, target, p, tol, max_iter, fit, bound, impossible, rtol,
                r, R, Jr, Jw, a, w, q, res, J, M, g, step, work):
    """Newton / Gauss-Newton of forward._newton_T for one pose, in place on p (n,);
    returns (status, iterations, residual at the returned p)."""
    k, n = J.shape
    square = k == n
    stalled = False
    status = MAX_ITERATIONS
    iterations = 0
    residual = np.inf
    for it in range(max_iter + 1):
        _frames(code, p, r, R, Jr, Jw)
        res_max = _legs(r, R, A, B, target, a, w, q, res)
        residual = res_max
        iterations = it
        decided = _pass_status(res_max, bound, tol, impossible, stalled, fit)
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
        if _solve(M, g, step, work, rtol):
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


@njit(cache=True, error_model="numpy")
def _zbg_frame(z, beta, gamma):
    """r (0, r1, r2) [m] and R (row-major, 9) of z-beta-gamma (Eqs. 5, 6) as scalars, as pose.ZBetaGamma."""
    return _zbg_frame_trig(z, math.cos(beta), math.sin(beta), math.cos(gamma), math.sin(gamma))


@njit(cache=True, error_model="numpy")
def _zbg_frame_trig(z, cb, sb, cg, sg):
    """:func:`_zbg_frame` from cos/sin of beta and gamma already at hand."""
    return -(z * sb), z * cb, cg, 0.0, sg, sb * sg, cb, -sb * cg, -cb * sg, sb, cb * cg


@njit(cache=True, error_model="numpy")
def _zbg_errors(z, beta, gamma, tool, tcp, Q):
    """TCP error tcp - (r + R tool) [m] and the rotation vector of R Q^T [rad] (Q (9,) the nominal R,
    row-major) at a z-beta-gamma pose, as scalars: (e0, e1, e2, v0, v1, v2)."""
    return _zbg_errors_frame(_zbg_frame(z, beta, gamma), tool, tcp, Q)


@njit(cache=True, error_model="numpy")
def _zbg_errors_frame(frame, tool, tcp, Q):
    """:func:`_zbg_errors` from the pose's frame (:func:`_zbg_frame`, :func:`_zbg_frame_trig`)."""
    r1, r2, R00, R01, R02, R10, R11, R12, R20, R21, R22 = frame
    e0 = tcp[0] - (0.0 + (R00 * tool[0] + R01 * tool[1] + R02 * tool[2]))
    e1 = tcp[1] - (r1 + (R10 * tool[0] + R11 * tool[1] + R12 * tool[2]))
    e2 = tcp[2] - (r2 + (R20 * tool[0] + R21 * tool[1] + R22 * tool[2]))
    M00 = R00 * Q[0] + R01 * Q[1] + R02 * Q[2]
    M11 = R10 * Q[3] + R11 * Q[4] + R12 * Q[5]
    M22 = R20 * Q[6] + R21 * Q[7] + R22 * Q[8]
    M01 = R00 * Q[3] + R01 * Q[4] + R02 * Q[5]
    M10 = R10 * Q[0] + R11 * Q[1] + R12 * Q[2]
    M02 = R00 * Q[6] + R01 * Q[7] + R02 * Q[8]
    M20 = R20 * Q[0] + R21 * Q[1] + R22 * Q[2]
    M12 = R10 * Q[6] + R11 * Q[7] + R12 * Q[8]
    M21 = R20 * Q[3] + R21 * Q[4] + R22 * Q[5]
    v0, v1, v2 = 0.5 * (M21 - M12), 0.5 * (M02 - M20), 0.5 * (M10 - M01)  # monte_carlo.rotation_vector
    sn = math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
    angle = math.atan2(sn, 0.5 * ((M00 + M11 + M22) - 1.0))
    factor = angle / sn if sn > 1e-300 else 1.0
    return e0, e1, e2, v0 * factor, v1 * factor, v2 * factor


@njit(inline="always", error_model="numpy")
def _decision(e0, e1, e2, bound, tol, impossible):
    """(status, max |e|) of a Newton pass from its residuals e (the NumPy path's tests, in its order:
    max_iterations unless non-finite, diverged past ``bound``, converged within ``tol``, or
    unreachable by the length test; a NaN propagates, as np.max)."""
    res_max = max(abs(e0), abs(e1), abs(e2))
    if math.isnan(e0) or math.isnan(e1) or math.isnan(e2):
        res_max = np.nan
    return _pass_status(res_max, bound, tol, impossible, False, False), res_max


@njit(cache=True, error_model="numpy")
def _newton_zbg3(A, B, t0, t1, t2, z, beta, gamma, tol, max_iter, bound, impossible, rtol, it0=0):
    """:func:`_newton_one` written out in scalars for the paper family's case: z-beta-gamma (code 0), three
    legs (square, Eq. 20). The same operations in the same order (J_b with the structural zeros of
    Eqs. 10, 12 skipped as the reference skips them, 0.0 + first term kept), so the same doubles; the
    tests hold it bit for bit with the NumPy path. it0: the iterations already taken (by
    :func:`_zbg3_first_step`). Returns (status, iterations, residual, z, beta, gamma)."""
    A00, A01, A02, A10, A11, A12, A20, A21, A22 = A[0, 0], A[0, 1], A[0, 2], A[1, 0], A[1, 1], A[1, 2], A[2, 0], A[2, 1], A[2, 2]
    B00, B01, B02, B10, B11, B12, B20, B21, B22 = B[0, 0], B[0, 1], B[0, 2], B[1, 0], B[1, 1], B[1, 2], B[2, 0], B[2, 1], B[2, 2]
    status = MAX_ITERATIONS
    iterations = 0
    residual = np.inf
    for it in range(it0, max_iter + 1):
        cb, sb, cg, sg = math.cos(beta), math.sin(beta), math.cos(gamma), math.sin(gamma)
        zc, zs = z * cb, z * sb
        r1, r2 = -zs, zc  # r = (0, -z sin beta, z cos beta), Eq. (5)
        R00, R01, R02 = cg, 0.0, sg  # Eq. (6)
        R10, R11, R12 = sb * sg, cb, -sb * cg
        R20, R21, R22 = -cb * sg, sb, cb * cg
        # leg 1..3: a = R A_i, d = r + a - B_i, q = |d|, w = d / q (Eqs. 7-9)
        xa0, xa1, xa2, x0, x1, x2, q = leg_vector(A00, A01, A02, B00, B01, B02, r1, r2, R00, R01, R02, R10, R11, R12, R20, R21, R22)
        e0 = q - t0
        ya0, ya1, ya2, y0, y1, y2, q = leg_vector(A10, A11, A12, B10, B11, B12, r1, r2, R00, R01, R02, R10, R11, R12, R20, R21, R22)
        e1 = q - t1
        ua0, ua1, ua2, u0, u1, u2, q = leg_vector(A20, A21, A22, B20, B21, B22, r1, r2, R00, R01, R02, R10, R11, R12, R20, R21, R22)
        e2 = q - t2
        decided, res_max = _decision(e0, e1, e2, bound, tol, impossible)
        residual = res_max
        iterations = it
        status = decided
        if decided != MAX_ITERATIONS or it == max_iter:
            break
        # J_b rows (Eq. 14): J_r non-zero at (1,0) -sb, (1,1) -zc, (2,0) cb, (2,1) -zs; J_w at (0,1) 1, (1,2) cb, (2,2) sb
        a, b, c = zbg_leg_row(x0, x1, x2, xa0, xa1, xa2, cb, sb, zc, zs)
        d, e, f = zbg_leg_row(y0, y1, y2, ya0, ya1, ya2, cb, sb, zc, zs)
        g, h, i_ = zbg_leg_row(u0, u1, u2, ua0, ua1, ua2, cb, sb, zc, zs)
        had, det, a00, a01, a02, a10, a11, a12, a20, a21, a22 = adjugate3(a, b, c, d, e, f, g, h, i_)
        if not abs(det) > rtol * had:
            status = SINGULAR
            break
        s0 = -((a00 / det) * e0 + (a01 / det) * e1 + (a02 / det) * e2)
        s1 = -((a10 / det) * e0 + (a11 / det) * e1 + (a12 / det) * e2)
        s2 = -((a20 / det) * e0 + (a21 / det) * e1 + (a22 / det) * e2)
        if not (math.isfinite(s0) and math.isfinite(s1) and math.isfinite(s2)):
            status = SINGULAR
            break
        z, beta, gamma = z + s0, beta + s1, gamma + s2
    return status, iterations, residual, z, beta, gamma


@njit(cache=True, error_model="numpy")
def _zbg3_start(A, B, z, beta, gamma, rtol):
    """What the first pass of :func:`_newton_zbg3` computes from the start pose alone, once for every draw
    of a Monte Carlo pose (all start there): the leg lengths q_j (Eqs. 7-9) and the entries a_ij / det of
    J_b^-1 (Eqs. 14, 20), in the same operations, so the same doubles. Returns (q0, q1, q2, singular,
    m00, m01, m02, m10, m11, m12, m20, m21, m22); singular as the kernel's test (the m's then unused)."""
    cb, sb, cg, sg = math.cos(beta), math.sin(beta), math.cos(gamma), math.sin(gamma)
    zc, zs = z * cb, z * sb
    r1, r2 = -zs, zc
    R00, R01, R02 = cg, 0.0, sg
    R10, R11, R12 = sb * sg, cb, -sb * cg
    R20, R21, R22 = -cb * sg, sb, cb * cg
    qs = np.empty(3)
    rows = np.empty((3, 3))
    for j in range(3):
        a0, a1, a2, x0, x1, x2, q = leg_vector(A[j, 0], A[j, 1], A[j, 2], B[j, 0], B[j, 1], B[j, 2], r1, r2, R00, R01, R02, R10, R11, R12, R20, R21, R22)
        qs[j] = q
        rows[j, 0], rows[j, 1], rows[j, 2] = zbg_leg_row(x0, x1, x2, a0, a1, a2, cb, sb, zc, zs)
    a, b, c = rows[0, 0], rows[0, 1], rows[0, 2]
    d, e, f = rows[1, 0], rows[1, 1], rows[1, 2]
    g, h, i_ = rows[2, 0], rows[2, 1], rows[2, 2]
    had, det, a00, a01, a02, a10, a11, a12, a20, a21, a22 = adjugate3(a, b, c, d, e, f, g, h, i_)
    singular = not abs(det) > rtol * had
    return (qs[0], qs[1], qs[2], singular, a00 / det, a01 / det, a02 / det, a10 / det, a11 / det, a12 / det,
            a20 / det, a21 / det, a22 / det)


@njit(cache=True, error_model="numpy")
def _newton_zbg3_shared(A, B, t0, t1, t2, z, beta, gamma, tol, max_iter, bound, impossible, rtol, start):
    """:func:`_newton_zbg3` from (z, beta, gamma) whose first pass comes from ``start`` (:func:`_zbg3_start`
    at that pose): the per-draw part of pass 0 (residual, decision, step), then the remaining passes.
    The same doubles as :func:`_newton_zbg3` from that pose. Returns as :func:`_newton_zbg3`."""
    q0, q1, q2, singular, m00, m01, m02, m10, m11, m12, m20, m21, m22 = start
    e0, e1, e2 = q0 - t0, q1 - t1, q2 - t2
    decided, res_max = _decision(e0, e1, e2, bound, tol, impossible)
    if decided != MAX_ITERATIONS or max_iter == 0:
        return decided, 0, res_max, z, beta, gamma
    if singular:
        return SINGULAR, 0, res_max, z, beta, gamma
    s0 = -(m00 * e0 + m01 * e1 + m02 * e2)
    s1 = -(m10 * e0 + m11 * e1 + m12 * e2)
    s2 = -(m20 * e0 + m21 * e1 + m22 * e2)
    if not (math.isfinite(s0) and math.isfinite(s1) and math.isfinite(s2)):
        return SINGULAR, 0, res_max, z, beta, gamma
    return _newton_zbg3(A, B, t0, t1, t2, z + s0, beta + s1, gamma + s2, tol, max_iter, bound, impossible, rtol, np.int64(1))


#: Lanes of the lockstep Newton (:func:`_zbg3_lockstep`): the poses one straight-line pass runs over.
LANES = 128
#: Rows of the lockstep's structure-of-arrays scratch W (_ROWS x LANES, flattened): the state per lane
#: (pose, targets, bound, impossible flag, status, iterations, residual, active mask), the pass's trig,
#: and what the decision pass hands to the step pass (unit leg vectors w, a = R A_i, residuals e).
(_Z, _BE, _GA, _T0, _T1, _T2, _BOUND, _IMP, _ST, _IT, _RES, _ACT, _CB, _SB, _CG, _SG,
 _X0, _X1, _X2, _XA0, _XA1, _XA2, _Y0, _Y1, _Y2, _YA0, _YA1, _YA2, _U0, _U1, _U2, _UA0, _UA1, _UA2,
 _E0, _E1, _E2, _ROWS) = range(38)


@njit(cache=True, error_model="numpy")
def _zbg3_lockstep(W, A, B, tol, max_iter, rtol, it0):
    """:func:`_newton_zbg3` over LANES poses at once, in lockstep, on the structure-of-arrays scratch W.

    W (_ROWS * LANES,) holds per lane the iterate (_Z, _BE, _GA, updated in place), the targets (_T0.._T2)
    [m], the divergence bound (_BOUND) [m], impossible (_IMP, 1.0 or 0.0), status (_ST), iterations (_IT)
    and residual (_RES) [m] (codes and counts as floats, exact), and the mask _ACT (1.0: still iterating;
    lanes entering with 0.0, padding or decided, are left as they are). Each Newton pass (iterations it0 ..
    max_iter) is three loops over the lanes: the trig of the active lanes (calls to sin/cos, a scalar loop
    of its own), then the legs, residual and decision (Eqs. 7-9), then J_b, its adjugate and the step
    (Eqs. 14, 20). The last two are straight-line code (branches as selects, the mask in place of the
    scalar loop's break, an integer count of the lanes going on) that LLVM turns into SIMD over the lanes;
    every lane runs exactly the operations of :func:`_newton_zbg3` in the same order (IEEE, no
    contraction), so the same doubles, statuses and iteration counts; the tests hold this bit for bit.
    """
    A00, A01, A02, A10, A11, A12, A20, A21, A22 = A[0, 0], A[0, 1], A[0, 2], A[1, 0], A[1, 1], A[1, 2], A[2, 0], A[2, 1], A[2, 2]
    B00, B01, B02, B10, B11, B12, B20, B21, B22 = B[0, 0], B[0, 1], B[0, 2], B[1, 0], B[1, 1], B[1, 2], B[2, 0], B[2, 1], B[2, 2]
    L = LANES
    for it in range(it0, max_iter + 1):
        for s in range(L):  # the pass's trig (calls: a scalar loop of its own)
            if W[_ACT * L + s] != 0.0:
                be, ga = W[_BE * L + s], W[_GA * L + s]
                W[_CB * L + s], W[_SB * L + s], W[_CG * L + s], W[_SG * L + s] = math.cos(be), math.sin(be), math.cos(ga), math.sin(ga)
        going = 0
        for s in range(L):  # legs, residual, decision (straight line: SIMD over the lanes)
            act = W[_ACT * L + s] != 0.0
            z = W[_Z * L + s]
            cb, sb, cg, sg = W[_CB * L + s], W[_SB * L + s], W[_CG * L + s], W[_SG * L + s]
            zc, zs = z * cb, z * sb
            r1, r2 = -zs, zc
            R00, R01, R02 = cg, 0.0, sg
            R10, R11, R12 = sb * sg, cb, -sb * cg
            R20, R21, R22 = -cb * sg, sb, cb * cg
            a0, a1, a2, w0, w1, w2, q = leg_vector(A00, A01, A02, B00, B01, B02, r1, r2, R00, R01, R02, R10, R11, R12, R20, R21, R22)
            W[_X0 * L + s], W[_X1 * L + s], W[_X2 * L + s] = w0, w1, w2
            W[_XA0 * L + s], W[_XA1 * L + s], W[_XA2 * L + s] = a0, a1, a2
            e0 = q - W[_T0 * L + s]
            a0, a1, a2, w0, w1, w2, q = leg_vector(A10, A11, A12, B10, B11, B12, r1, r2, R00, R01, R02, R10, R11, R12, R20, R21, R22)
            W[_Y0 * L + s], W[_Y1 * L + s], W[_Y2 * L + s] = w0, w1, w2
            W[_YA0 * L + s], W[_YA1 * L + s], W[_YA2 * L + s] = a0, a1, a2
            e1 = q - W[_T1 * L + s]
            a0, a1, a2, w0, w1, w2, q = leg_vector(A20, A21, A22, B20, B21, B22, r1, r2, R00, R01, R02, R10, R11, R12, R20, R21, R22)
            W[_U0 * L + s], W[_U1 * L + s], W[_U2 * L + s] = w0, w1, w2
            W[_UA0 * L + s], W[_UA1 * L + s], W[_UA2 * L + s] = a0, a1, a2
            e2 = q - W[_T2 * L + s]
            W[_E0 * L + s], W[_E1 * L + s], W[_E2 * L + s] = e0, e1, e2
            res_max = max(abs(e0), abs(e1), abs(e2))
            if math.isnan(e0) or math.isnan(e1) or math.isnan(e2):
                res_max = np.nan
            decided = 1.0
            finite = math.isfinite(res_max)
            if not finite:
                decided = 3.0
            if finite and res_max > W[_BOUND * L + s]:
                decided = 4.0
            if res_max <= tol:
                decided = 0.0
            if W[_IMP * L + s] != 0.0:
                decided = 5.0
            go = act and decided == 1.0 and it != max_iter
            W[_RES * L + s] = res_max if act else W[_RES * L + s]
            W[_IT * L + s] = float(it) if act else W[_IT * L + s]
            W[_ST * L + s] = decided if act else W[_ST * L + s]
            W[_ACT * L + s] = 1.0 if go else 0.0
            going += 1 if go else 0
        if going == 0:
            break
        for s in range(L):  # J_b, its adjugate, the step (straight line)
            act = W[_ACT * L + s] != 0.0
            z = W[_Z * L + s]
            cb, sb = W[_CB * L + s], W[_SB * L + s]
            zc, zs = z * cb, z * sb
            x0, x1, x2, xa0, xa1, xa2 = W[_X0 * L + s], W[_X1 * L + s], W[_X2 * L + s], W[_XA0 * L + s], W[_XA1 * L + s], W[_XA2 * L + s]
            y0, y1, y2, ya0, ya1, ya2 = W[_Y0 * L + s], W[_Y1 * L + s], W[_Y2 * L + s], W[_YA0 * L + s], W[_YA1 * L + s], W[_YA2 * L + s]
            u0, u1, u2, ua0, ua1, ua2 = W[_U0 * L + s], W[_U1 * L + s], W[_U2 * L + s], W[_UA0 * L + s], W[_UA1 * L + s], W[_UA2 * L + s]
            e0, e1, e2 = W[_E0 * L + s], W[_E1 * L + s], W[_E2 * L + s]
            a, b, c = zbg_leg_row(x0, x1, x2, xa0, xa1, xa2, cb, sb, zc, zs)
            d, e, f = zbg_leg_row(y0, y1, y2, ya0, ya1, ya2, cb, sb, zc, zs)
            g, h, i_ = zbg_leg_row(u0, u1, u2, ua0, ua1, ua2, cb, sb, zc, zs)
            had, det, a00, a01, a02, a10, a11, a12, a20, a21, a22 = adjugate3(a, b, c, d, e, f, g, h, i_)
            s0 = -((a00 / det) * e0 + (a01 / det) * e1 + (a02 / det) * e2)
            s1 = -((a10 / det) * e0 + (a11 / det) * e1 + (a12 / det) * e2)
            s2 = -((a20 / det) * e0 + (a21 / det) * e1 + (a22 / det) * e2)
            ok = abs(det) > rtol * had and math.isfinite(s0) and math.isfinite(s1) and math.isfinite(s2)
            step = act and ok
            W[_ST * L + s] = 2.0 if (act and not ok) else W[_ST * L + s]
            W[_Z * L + s] = z + s0 if step else z
            W[_BE * L + s] = W[_BE * L + s] + s1 if step else W[_BE * L + s]
            W[_GA * L + s] = W[_GA * L + s] + s2 if step else W[_GA * L + s]
            W[_ACT * L + s] = 1.0 if step else 0.0


@njit(cache=True, error_model="numpy")
def _zbg3_fk_lanes(lo, hi, A, B, target, P, tol, max_iter, size, absolute, factor, impossible, rtol, status, iterations,
                   residual, W):
    """Solves lo..hi-1 (at most LANES) of :func:`newton_distance` in the z-beta-gamma three-leg case: into
    the lanes of W, :func:`_zbg3_lockstep`, back out (lanes past hi - lo are padding, inactive)."""
    L = LANES
    for s in range(L):
        j = lo + s
        if j < hi:
            big = 0.0  # np.max(target, initial=0.0) of forward.divergence_bound (of |target| when absolute)
            for k in range(3):
                v = abs(target[j, k]) if absolute else target[j, k]
                if v > big or math.isnan(v):
                    big = v
            W[_BOUND * L + s] = factor * (size + big)
            W[_T0 * L + s], W[_T1 * L + s], W[_T2 * L + s] = target[j, 0], target[j, 1], target[j, 2]
            W[_Z * L + s], W[_BE * L + s], W[_GA * L + s] = P[j, 0], P[j, 1], P[j, 2]
            W[_IMP * L + s] = 1.0 if impossible[j] else 0.0
            W[_ACT * L + s] = 1.0
        else:
            for row in (_BOUND, _T0, _T1, _T2, _Z, _BE, _GA, _IMP, _ACT):
                W[row * L + s] = 0.0
        W[_ST * L + s], W[_IT * L + s], W[_RES * L + s] = float(MAX_ITERATIONS), 0.0, np.inf
        W[_CB * L + s], W[_SB * L + s], W[_CG * L + s], W[_SG * L + s] = 0.0, 0.0, 0.0, 0.0  # no stale bits in masked lanes
    _zbg3_lockstep(W, A, B, tol, max_iter, rtol, np.int64(0))
    for s in range(hi - lo):
        j = lo + s
        P[j, 0], P[j, 1], P[j, 2] = W[_Z * L + s], W[_BE * L + s], W[_GA * L + s]
        status[j], iterations[j], residual[j] = np.int8(W[_ST * L + s]), np.int32(W[_IT * L + s]), W[_RES * L + s]


@njit(cache=True, error_model="numpy")
def _newton_block(lo, hi, code, A, B, zr, zw, target, P, tol, max_iter, fit, size, absolute, factor, impossible, rtol, status,
                  iterations, residual):
    """Solves lo..hi-1 of :func:`newton_distance`, with one set of scratch arrays."""
    n = P.shape[1]
    k = A.shape[0]
    r, R, Jr, Jw = np.empty(3), np.empty((3, 3)), np.empty((3, n)), np.empty((3, n))
    a, w, q, res = np.empty((k, 3)), np.empty((k, 3)), np.empty(k), np.empty(k)
    J, M, g, step, work = np.empty((k, n)), np.empty((n, n)), np.empty(n), np.empty(n), np.empty((n, n + 1))
    zbg3 = code == 0 and k == 3 and n == 3
    for s in range(lo, hi):
        big = 0.0  # np.max(target, initial=0.0) of forward.divergence_bound (of |target| when absolute)
        for j in range(k):
            v = abs(target[s, j]) if absolute else target[s, j]
            if v > big or math.isnan(v):
                big = v
        bound = factor * (size + big)
        if zbg3:
            st, it, rs, P[s, 0], P[s, 1], P[s, 2] = _newton_zbg3(A, B, target[s, 0], target[s, 1], target[s, 2], P[s, 0], P[s, 1], P[s, 2],
                                                             tol, max_iter, bound, impossible[s], rtol, np.int64(0))
        else:
            st, it, rs = _newton_one(code, A, B, zr, zw, target[s], P[s], tol, max_iter, fit, bound, impossible[s], rtol,
                                     r, R, Jr, Jw, a, w, q, res, J, M, g, step, work)
        status[s], iterations[s], residual[s] = st, it, rs


@njit(cache=True, parallel=True, error_model="numpy")
def newton_distance(code, A, B, zr, zw, target, P, tol, max_iter, fit, size, absolute, factor, impossible, rtol):
    """Batched Newton FK of distance legs, pose-first.

    code : parameterisation (:data:`FRAMES`); A, B (k, 3) [m] the legs' platform (platform frame) and base
    points in the caller's order; zr, zw (3, n) bool structural zeros of J_r, J_w; target (N, k) [m];
    P (N, n) start poses, overwritten with the solutions; tol [m]; max_iter; fit (least-squares
    stationary point counts as converged); size [m], absolute, factor: the divergence bound of each solve,
    factor (size + max_j t_j) over its targets t (|t_j| when absolute), as forward.divergence_bound
    (forward.divergence_size; computed here: a strided reduction over the batch cost 15 % of a call); impossible (N,) bool
    (a length <= 0); rtol the singularity threshold. Returns status (N,) int8, iterations (N,) int32,
    residual (N,) [m] max_i |q_i(p) - q_i| at the returned pose.
    """
    N = P.shape[0]
    status = np.empty(N, np.int8)
    iterations = np.empty(N, np.int32)
    residual = np.empty(N)
    if code == 0 and A.shape[0] == 3 and P.shape[1] == 3:  # the paper family's case: lockstep over LANES poses
        for b in prange((N + LANES - 1) // LANES):
            W = np.empty(_ROWS * LANES)
            _zbg3_fk_lanes(b * LANES, min(N, (b + 1) * LANES), A, B, target, P, tol, max_iter, size, absolute, factor,
                           impossible, rtol, status, iterations, residual, W)
        return status, iterations, residual
    blocks = (N + BLOCK - 1) // BLOCK
    for b in prange(blocks):
        _newton_block(b * BLOCK, min(N, (b + 1) * BLOCK), code, A, B, zr, zw, target, P, tol, max_iter, fit, size, absolute,
                      factor, impossible, rtol, status, iterations, residual)
    return status, iterations, residual


@njit(cache=True, error_model="numpy")
def _rotation_vector(M, out):
    """monte_carlo.rotation_vector of one rotation M (3, 3) into out (3,) [rad]."""
    v0 = 0.5 * (M[2, 1] - M[1, 2])
    v1 = 0.5 * (M[0, 2] - M[2, 0])
    v2 = 0.5 * (M[1, 0] - M[0, 1])
    s = math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
    c = 0.5 * ((M[0, 0] + M[1, 1] + M[2, 2]) - 1.0)
    angle = math.atan2(s, c)
    factor = angle / s if s > 1e-300 else 1.0
    out[0], out[1], out[2] = v0 * factor, v1 * factor, v2 * factor


@njit(cache=True, error_model="numpy")
def _perturbed_block(lo, hi, code, A, B, zr, zw, tool, poses, q_nom, tcp_nom, dq, tol, max_iter, fit, size, absolute, factor, rtol,
                     status, accepted, e, rot, check):
    """Poses lo..hi-1 of :func:`perturbed_solves`, with one set of scratch arrays."""
    n = poses.shape[1]
    D = dq.shape[1]
    k = A.shape[0]
    r, R, Jr, Jw = np.empty(3), np.empty((3, 3)), np.empty((3, n)), np.empty((3, n))
    R0 = np.empty((3, 3))
    a, w, q, res = np.empty((k, 3)), np.empty((k, 3)), np.empty(k), np.empty(k)
    J, M, g, step, work = np.empty((k, n)), np.empty((n, n)), np.empty(n), np.empty(n), np.empty((n, n + 1))
    target, p, rv, Rd = np.empty(k), np.empty(n), np.empty(3), np.empty((3, 3))
    zbg3 = code == 0 and k == 3 and n == 3 and not fit
    Q = np.empty(9)
    for i in range(lo, hi):
        _frames(code, poses[i], r, R0, Jr, Jw)
        for x in range(3):
            for y in range(3):
                Q[3 * x + y] = R0[x, y]
        worst = 0.0
        if zbg3:
            start = _zbg3_start(A, B, poses[i, 0], poses[i, 1], poses[i, 2], rtol)
        else:
            start = (0.0, 0.0, 0.0, True, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        for d in range(D):
            impossible = np.bool_(False)  # not a literal: one compiled callee (see module docstring)
            big = 0.0  # np.max(target, initial=0.0) of forward.divergence_bound (of |target| when absolute)
            for j in range(k):
                target[j] = q_nom[i, j] + dq[i, d, j]
                impossible = impossible or not target[j] > 0.0  # a length <= 0 is never met
                v = abs(target[j]) if absolute else target[j]
                if v > big or math.isnan(v):
                    big = v
            bound = factor * (size + big)
            for j in range(n):
                p[j] = poses[i, j]
            if zbg3:  # every draw starts at the pose: its first pass is computed once (start)
                st, _, chk, p[0], p[1], p[2] = _newton_zbg3_shared(A, B, target[0], target[1], target[2], p[0], p[1], p[2], tol,
                                                                   max_iter, bound, impossible, rtol, start)
                status[i, d] = st
                ok = st == CONVERGED and math.isfinite(p[0]) and math.isfinite(p[1]) and math.isfinite(p[2])
                accepted[i, d] = ok
                if not ok:
                    for j in range(3):
                        e[i, d, j] = np.nan
                        rot[i, d, j] = np.nan
                    continue
                if not chk <= worst:
                    worst = chk
                e[i, d, 0], e[i, d, 1], e[i, d, 2], rot[i, d, 0], rot[i, d, 1], rot[i, d, 2] = _zbg_errors(
                    p[0], p[1], p[2], tool, tcp_nom[i], Q)
                continue
            else:
                st, _, chk = _newton_one(code, A, B, zr, zw, target, p, tol, max_iter, fit, bound, impossible, rtol,
                                         r, R, Jr, Jw, a, w, q, res, J, M, g, step, work)
            status[i, d] = st
            accepted[i, d] = False
            ok = st == CONVERGED
            for j in range(n):
                ok = ok and math.isfinite(p[j])
            if not ok:
                for j in range(3):
                    e[i, d, j] = np.nan
                    rot[i, d, j] = np.nan
                continue
            accepted[i, d] = True
            # the check max_i |q_i(p_r) - q_r,i|: Newton's last evaluation is the IK of the returned pose (a
            # converged pose takes no further step), so r, R and chk are those of p_r, as a recomputation gives
            if not chk <= worst:
                worst = chk
            for j in range(3):
                e[i, d, j] = tcp_nom[i, j] - (r[j] + (R[j, 0] * tool[0] + R[j, 1] * tool[1] + R[j, 2] * tool[2]))
            for x in range(3):  # R(p_r) R(p)^T
                for y in range(3):
                    Rd[x, y] = R[x, 0] * R0[y, 0] + R[x, 1] * R0[y, 1] + R[x, 2] * R0[y, 2]
            _rotation_vector(Rd, rv)
            rot[i, d, 0], rot[i, d, 1], rot[i, d, 2] = rv[0], rv[1], rv[2]
        check[i] = worst


@njit(cache=True, error_model="numpy")
def _perturbed_zbg3_block(lo, hi, A, B, tool, poses, q_nom, tcp_nom, dq, tol, max_iter, size, absolute, factor, rtol,
                          status, accepted, e, rot, check):
    """Poses lo..hi-1 of :func:`perturbed_solves` in the z-beta-gamma three-leg case, their draws flattened
    (pose-major) into LANES-wide lockstep runs (:func:`_zbg3_lockstep`). Per draw the operations of the
    scalar path (:func:`_newton_zbg3_shared`: pass 0 from the pose's :func:`_zbg3_start`, then Newton from
    iteration 1; :func:`_zbg_errors` at the solution, its cos/sin those of Newton's last pass at that
    pose), so the same doubles."""
    D = dq.shape[1]
    L = LANES
    npose = hi - lo
    W = np.empty(_ROWS * L)
    S = np.empty((npose, 13))  # per pose: q0..q2, singular, the entries of J_b^-1 (_zbg3_start)
    Q = np.empty((npose, 9))  # per pose: R(p), row-major
    for ii in range(npose):
        i = lo + ii
        q0, q1, q2, singular, m00, m01, m02, m10, m11, m12, m20, m21, m22 = _zbg3_start(A, B, poses[i, 0], poses[i, 1], poses[i, 2], rtol)
        S[ii, 0], S[ii, 1], S[ii, 2], S[ii, 3] = q0, q1, q2, 1.0 if singular else 0.0
        S[ii, 4], S[ii, 5], S[ii, 6], S[ii, 7], S[ii, 8] = m00, m01, m02, m10, m11
        S[ii, 9], S[ii, 10], S[ii, 11], S[ii, 12] = m12, m20, m21, m22
        frame = _zbg_frame(poses[i, 0], poses[i, 1], poses[i, 2])
        for c in range(9):
            Q[ii, c] = frame[2 + c]
        check[i] = 0.0
    total = npose * D
    for c0 in range(0, total, L):
        for s in range(L):  # pass 0 of each draw from its pose's start, as _newton_zbg3_shared
            W[_CB * L + s], W[_SB * L + s], W[_CG * L + s], W[_SG * L + s] = 0.0, 0.0, 0.0, 0.0  # no stale bits in masked lanes
            f = c0 + s
            if f >= total:
                for row in (_BOUND, _T0, _T1, _T2, _Z, _BE, _GA, _IMP, _ACT, _IT):
                    W[row * L + s] = 0.0
                continue
            ii = f // D
            i, d = lo + ii, f - ii * D
            impossible = np.bool_(False)  # not a literal: one compiled callee (see module docstring)
            big = 0.0  # np.max(target, initial=0.0) of forward.divergence_bound (of |target| when absolute)
            t0, t1, t2 = q_nom[i, 0] + dq[i, d, 0], q_nom[i, 1] + dq[i, d, 1], q_nom[i, 2] + dq[i, d, 2]
            for t in (t0, t1, t2):
                impossible = impossible or not t > 0.0  # a length <= 0 is never met
                v = abs(t) if absolute else t
                if v > big or math.isnan(v):
                    big = v
            bound = factor * (size + big)
            W[_T0 * L + s], W[_T1 * L + s], W[_T2 * L + s] = t0, t1, t2
            W[_BOUND * L + s], W[_IMP * L + s] = bound, 1.0 if impossible else 0.0
            z, beta, gamma = poses[i, 0], poses[i, 1], poses[i, 2]
            e0, e1, e2 = S[ii, 0] - t0, S[ii, 1] - t1, S[ii, 2] - t2
            decided, res_max = _decision(e0, e1, e2, bound, tol, impossible)
            go = False
            if decided == MAX_ITERATIONS and max_iter > 0:
                if S[ii, 3] != 0.0:
                    decided = SINGULAR
                else:
                    s0 = -(S[ii, 4] * e0 + S[ii, 5] * e1 + S[ii, 6] * e2)
                    s1 = -(S[ii, 7] * e0 + S[ii, 8] * e1 + S[ii, 9] * e2)
                    s2 = -(S[ii, 10] * e0 + S[ii, 11] * e1 + S[ii, 12] * e2)
                    if not (math.isfinite(s0) and math.isfinite(s1) and math.isfinite(s2)):
                        decided = SINGULAR
                    else:
                        go = True
                        z, beta, gamma = z + s0, beta + s1, gamma + s2
            W[_Z * L + s], W[_BE * L + s], W[_GA * L + s] = z, beta, gamma
            W[_ST * L + s], W[_IT * L + s], W[_RES * L + s] = float(decided), 0.0, res_max
            W[_ACT * L + s] = 1.0 if go else 0.0
        _zbg3_lockstep(W, A, B, tol, max_iter, rtol, np.int64(1))
        for s in range(min(L, total - c0)):  # in draw order: the check's running max as the scalar path
            f = c0 + s
            ii = f // D
            i, d = lo + ii, f - ii * D
            st = int(W[_ST * L + s])
            z, beta, gamma = W[_Z * L + s], W[_BE * L + s], W[_GA * L + s]
            status[i, d] = st
            ok = st == CONVERGED and math.isfinite(z) and math.isfinite(beta) and math.isfinite(gamma)
            accepted[i, d] = ok
            if not ok:
                for j in range(3):
                    e[i, d, j] = np.nan
                    rot[i, d, j] = np.nan
                continue
            chk = W[_RES * L + s]
            if not chk <= check[i]:
                check[i] = chk
            if W[_IT * L + s] > 0.0:  # converged in the lockstep: its last pass took cos/sin at this pose
                frame = _zbg_frame_trig(z, W[_CB * L + s], W[_SB * L + s], W[_CG * L + s], W[_SG * L + s])
            else:
                frame = _zbg_frame(z, beta, gamma)
            e[i, d, 0], e[i, d, 1], e[i, d, 2], rot[i, d, 0], rot[i, d, 1], rot[i, d, 2] = _zbg_errors_frame(
                frame, tool, tcp_nom[i], Q[ii])


@njit(cache=True, parallel=True, error_model="numpy")
def perturbed_solves(code, A, B, zr, zw, tool, poses, q_nom, tcp_nom, dq, tol, max_iter, fit, size, absolute, factor, rtol,
                     status, accepted, e, rot, check):
    """Exact FK of perturbed lengths (monte_carlo.perturbed_tcp_solves, Algorithm 1 lines 6-9), fused.

    poses (N, n) nominal poses (each draw's start); q_nom (N, k) [m] their lengths of the legs (A, B);
    tcp_nom (N, 3) [m]; dq (N, D, k) [m] the errors; tool (3,) [m]; size [m], absolute, factor: each
    draw's divergence bound factor (size + max_j t_j), t its target lengths (|t_j| when absolute), as
    :func:`redkin.analysis.forward.divergence_bound` (:func:`redkin.analysis.forward.divergence_size`). Per draw: Newton
    from the pose to q_nom + dq, then for a converged finite solve the check max_i |q_i(p_r) - q_r,i| (the
    IK of the returned pose: Newton's last evaluation), the TCP error tcp_nom - TCP(p_r) and the rotation
    vector of R(p_r) R(p)^T.
    Writes (every entry) status (N, D) int8, accepted (N, D) bool, e (N, D, 3) [m], rot (N, D, 3) [rad]
    (NaN where not accepted), and check (N,) [m] the largest check over the accepted draws of each pose.
    """
    N = poses.shape[0]
    D = dq.shape[1]
    if code == 0 and A.shape[0] == 3 and poses.shape[1] == 3 and not fit:  # lockstep over the draws
        per = max(1, 4 * LANES // max(D, 1))
        for b in prange((N + per - 1) // per):
            _perturbed_zbg3_block(b * per, min(N, (b + 1) * per), A, B, tool, poses, q_nom, tcp_nom, dq, tol, max_iter, size,
                                  absolute, factor, rtol, status, accepted, e, rot, check)
        return
    per = max(1, BLOCK // max(D, 1))
    blocks = (N + per - 1) // per
    for b in prange(blocks):
        _perturbed_block(b * per, min(N, (b + 1) * per), code, A, B, zr, zw, tool, poses, q_nom, tcp_nom, dq, tol, max_iter,
                         fit, size, absolute, factor, rtol, status, accepted, e, rot, check)


#: Below this many solves a kernel runs on one thread: a few milliseconds of work, where waking the pool
#: costs more than it saves (and on a loaded machine one descheduled worker stalls the whole call).
PARALLEL_MIN = 8192


def use_threads(work: int | None = None) -> None:
    """numba's worker threads for a call of ``work`` solves: :func:`redkin.kernels.backend.threads` (at most
    numba's pool), one below :data:`PARALLEL_MIN`."""
    import numba

    from .backend import threads

    count = 1 if work is not None and work < PARALLEL_MIN else threads()
    numba.set_num_threads(max(1, min(count, numba.config.NUMBA_NUM_THREADS)))


@njit(cache=True, parallel=True, error_model="numpy")
def rms_over_draws(e):
    """monte_carlo.error_rms(e, axis=1) of e (N, D, 3): (N, 4) rms of e_x, e_y, e_z and |e| over the finite
    draws (NaN where none), summed over the draws in order as the reference's reduction."""
    N, D = e.shape[0], e.shape[1]
    out = np.empty((N, 4))
    for i in prange(N):
        s0 = s1 = s2 = s3 = 0.0
        n0 = n1 = n2 = n3 = 0
        for d in range(D):
            x, y, z = e[i, d, 0] * e[i, d, 0], e[i, d, 1] * e[i, d, 1], e[i, d, 2] * e[i, d, 2]
            t = x + y + z
            if math.isfinite(x):
                s0 += x
                n0 += 1
            if math.isfinite(y):
                s1 += y
                n1 += 1
            if math.isfinite(z):
                s2 += z
                n2 += 1
            if math.isfinite(t):
                s3 += t
                n3 += 1
        out[i, 0] = math.sqrt(s0 / n0) if n0 else np.nan
        out[i, 1] = math.sqrt(s1 / n1) if n1 else np.nan
        out[i, 2] = math.sqrt(s2 / n2) if n2 else np.nan
        out[i, 3] = math.sqrt(s3 / n3) if n3 else np.nan
    return out
