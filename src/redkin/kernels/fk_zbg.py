"""Compiled Newton forward kinematics of the paper family's square case: z-beta-gamma, three legs.

The Newton of :func:`redkin.kernels.fk_newton.newton_one` written out in scalars (:func:`newton_zbg3`),
the first pass every Monte Carlo draw of a pose shares (:func:`zbg3_start`, :func:`newton_zbg3_shared`),
and the lockstep form (:func:`_zbg3_lockstep`): the same Newton over LANES poses at once in
structure-of-arrays form, each pass a scalar loop of the trig calls and two straight-line loops
(decision, step) that LLVM turns into SIMD over the poses (ymm vsqrtpd/vdivpd; a mask for the poses
already decided), ~2x the scalar Newton per thread. :func:`zbg3_fk_lanes` (FK) and
:func:`perturbed_zbg3_block` (the fused Monte Carlo, its draws flattened into lockstep runs) are the
lockstep's two users; :mod:`redkin.kernels.fk` dispatches to them. The tests hold the lockstep lane by
lane with the scalar Newton and both bit for bit with the NumPy reference.

Calls between the compiled functions pass counters and flags as ``np.int64(...)`` / ``np.bool_(...)``:
numba compiles a callee once per argument type, and a bare constant is typed as a literal of its value,
which would compile the callee again for each value passed.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .fk_newton import CONVERGED, MAX_ITERATIONS, SINGULAR, pass_status
from .small3 import adjugate3, leg_vector, zbg_leg_row


@njit(cache=True, error_model="numpy")
def _zbg_frame(z, beta, gamma):
    """r (0, r1, r2) [m] and R (row-major, 9) of z-beta-gamma (Eqs. 5, 6) as scalars, as pose.ZBetaGamma."""
    return _zbg_frame_trig(z, math.cos(beta), math.sin(beta), math.cos(gamma), math.sin(gamma))


@njit(cache=True, error_model="numpy")
def _zbg_frame_trig(z, cb, sb, cg, sg):
    """:func:`_zbg_frame` from cos/sin of beta and gamma already at hand."""
    return -(z * sb), z * cb, cg, 0.0, sg, sb * sg, cb, -sb * cg, -cb * sg, sb, cb * cg


@njit(cache=True, error_model="numpy")
def zbg_errors(z, beta, gamma, tool, tcp, Q):
    """TCP error tcp - (r + R tool) [m] and the rotation vector of R Q^T [rad] (Q (9,) the nominal R,
    row-major) at a z-beta-gamma pose, as scalars: (e0, e1, e2, v0, v1, v2)."""
    return _zbg_errors_frame(_zbg_frame(z, beta, gamma), tool, tcp, Q)


@njit(cache=True, error_model="numpy")
def _zbg_errors_frame(frame, tool, tcp, Q):
    """:func:`zbg_errors` from the pose's frame (:func:`_zbg_frame`, :func:`_zbg_frame_trig`)."""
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
    v0, v1, v2 = 0.5 * (M21 - M12), 0.5 * (M02 - M20), 0.5 * (M10 - M01)  # simulation.rotation_vector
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
    return pass_status(res_max, bound, tol, impossible, False, False), res_max


@njit(cache=True, error_model="numpy")
def newton_zbg3(A, B, t0, t1, t2, z, beta, gamma, tol, max_iter, bound, impossible, rtol, it0=0):
    """:func:`redkin.kernels.fk_newton.newton_one` written out in scalars for the paper family's case: z-beta-gamma (code 0), three
    legs (square, Eq. 20). The same operations in the same order (J_b with the structural zeros of
    Eqs. 10, 12 skipped as the reference skips them, 0.0 + first term kept), so the same doubles; the
    tests hold it bit for bit with the NumPy path. it0: the iterations already taken (by
    :func:`newton_zbg3_shared`). Returns (status, iterations, residual, z, beta, gamma)."""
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
def zbg3_start(A, B, z, beta, gamma, rtol):
    """What the first pass of :func:`newton_zbg3` computes from the start pose alone, once for every draw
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
def newton_zbg3_shared(A, B, t0, t1, t2, z, beta, gamma, tol, max_iter, bound, impossible, rtol, start):
    """:func:`newton_zbg3` from (z, beta, gamma) whose first pass comes from ``start`` (:func:`zbg3_start`
    at that pose): the per-draw part of pass 0 (residual, decision, step), then the remaining passes.
    The same doubles as :func:`newton_zbg3` from that pose. Returns as :func:`newton_zbg3`."""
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
    return newton_zbg3(A, B, t0, t1, t2, z + s0, beta + s1, gamma + s2, tol, max_iter, bound, impossible, rtol, np.int64(1))


#: Lanes of the lockstep Newton (:func:`_zbg3_lockstep`): the poses one straight-line pass runs over.
LANES = 128
#: Rows of the lockstep's structure-of-arrays scratch W (ROWS x LANES, flattened): the state per lane
#: (pose, targets, bound, impossible flag, status, iterations, residual, active mask), the pass's trig,
#: and what the decision pass hands to the step pass (unit leg vectors w, a = R A_i, residuals e).
(_Z, _BE, _GA, _T0, _T1, _T2, _BOUND, _IMP, _ST, _IT, _RES, _ACT, _CB, _SB, _CG, _SG,
 _X0, _X1, _X2, _XA0, _XA1, _XA2, _Y0, _Y1, _Y2, _YA0, _YA1, _YA2, _U0, _U1, _U2, _UA0, _UA1, _UA2,
 _E0, _E1, _E2, ROWS) = range(38)


@njit(cache=True, error_model="numpy")
def _zbg3_lockstep(W, A, B, tol, max_iter, rtol, it0):
    """:func:`newton_zbg3` over LANES poses at once, in lockstep, on the structure-of-arrays scratch W.

    W (ROWS * LANES,) holds per lane the iterate (_Z, _BE, _GA, updated in place), the targets (_T0.._T2)
    [m], the divergence bound (_BOUND) [m], impossible (_IMP, 1.0 or 0.0), status (_ST), iterations (_IT)
    and residual (_RES) [m] (codes and counts as floats, exact), and the mask _ACT (1.0: still iterating;
    lanes entering with 0.0, padding or decided, are left as they are). Each Newton pass (iterations it0 ..
    max_iter) is three loops over the lanes: the trig of the active lanes (calls to sin/cos, a scalar loop
    of its own), then the legs, residual and decision (Eqs. 7-9), then J_b, its adjugate and the step
    (Eqs. 14, 20). The last two are straight-line code (branches as selects, the mask in place of the
    scalar loop's break, an integer count of the lanes going on) that LLVM turns into SIMD over the lanes;
    every lane runs exactly the operations of :func:`newton_zbg3` in the same order (IEEE, no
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
def zbg3_fk_lanes(lo, hi, A, B, target, P, tol, max_iter, size, absolute, factor, impossible, rtol, status, iterations,
                   residual, W):
    """Solves lo..hi-1 (at most LANES) of :func:`redkin.kernels.fk.newton_distance` in the z-beta-gamma three-leg case: into
    the lanes of W, :func:`_zbg3_lockstep`, back out (lanes past hi - lo are padding, inactive)."""
    L = LANES
    for s in range(L):
        j = lo + s
        if j < hi:
            big = 0.0  # np.max(target, initial=0.0) of kinematics.divergence_bound (of |target| when absolute)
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
def perturbed_zbg3_block(lo, hi, A, B, tool, poses, q_nom, tcp_nom, dq, tol, max_iter, size, absolute, factor, rtol,
                          status, accepted, e, rot, check):
    """Poses lo..hi-1 of :func:`redkin.kernels.fk.perturbed_solves` in the z-beta-gamma three-leg case, their draws flattened
    (pose-major) into LANES-wide lockstep runs (:func:`_zbg3_lockstep`). Per draw the operations of the
    scalar path (:func:`newton_zbg3_shared`: pass 0 from the pose's :func:`zbg3_start`, then Newton from
    iteration 1; :func:`zbg_errors` at the solution, its cos/sin those of Newton's last pass at that
    pose), so the same doubles."""
    D = dq.shape[1]
    L = LANES
    npose = hi - lo
    W = np.empty(ROWS * L)
    S = np.empty((npose, 13))  # per pose: q0..q2, singular, the entries of J_b^-1 (zbg3_start)
    Q = np.empty((npose, 9))  # per pose: R(p), row-major
    for ii in range(npose):
        i = lo + ii
        q0, q1, q2, singular, m00, m01, m02, m10, m11, m12, m20, m21, m22 = zbg3_start(A, B, poses[i, 0], poses[i, 1], poses[i, 2], rtol)
        S[ii, 0], S[ii, 1], S[ii, 2], S[ii, 3] = q0, q1, q2, 1.0 if singular else 0.0
        S[ii, 4], S[ii, 5], S[ii, 6], S[ii, 7], S[ii, 8] = m00, m01, m02, m10, m11
        S[ii, 9], S[ii, 10], S[ii, 11], S[ii, 12] = m12, m20, m21, m22
        frame = _zbg_frame(poses[i, 0], poses[i, 1], poses[i, 2])
        for c in range(9):
            Q[ii, c] = frame[2 + c]
        check[i] = 0.0
    total = npose * D
    for c0 in range(0, total, L):
        for s in range(L):  # pass 0 of each draw from its pose's start, as newton_zbg3_shared
            W[_CB * L + s], W[_SB * L + s], W[_CG * L + s], W[_SG * L + s] = 0.0, 0.0, 0.0, 0.0  # no stale bits in masked lanes
            f = c0 + s
            if f >= total:
                for row in (_BOUND, _T0, _T1, _T2, _Z, _BE, _GA, _IMP, _ACT, _IT):
                    W[row * L + s] = 0.0
                continue
            ii = f // D
            i, d = lo + ii, f - ii * D
            impossible = np.bool_(False)  # not a literal: one compiled callee (see module docstring)
            big = 0.0  # np.max(target, initial=0.0) of kinematics.divergence_bound (of |target| when absolute)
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
