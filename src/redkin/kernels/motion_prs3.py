"""The 3-PRS motion in scalars, one pose at a time: the hinge-plane Newton of three rail-link legs (3-PRS-UPS, 3-PRS).

The platform's dependent coordinates y = (x, y, gamma) at p = (z, alpha, beta) solve the c = 3 hinge-plane
constraints g_l = t_l . (r + R A_l - B_l) = 0 (:mod:`redkin.kernels.motion`'s general Newton, here with every
matrix held in registers as 9-tuples): :func:`prs3_pass` one Newton pass (R, g, G_y^{-1} by the adjugate, the
step), :func:`prs3_settled` the outputs of a settled pass (dx/dp = -G_y^{-1} G_p, J_r, J_w, whether every link
reaches its rail). :func:`motion_prs3_pose` solves one pose; :func:`prs3_column` solves a run of poses
of one (alpha, beta) once where z does not enter the Newton (the chain LFNI kernel's motion,
:mod:`redkin.kernels.lfni_chain`). The per-pose block (``motion._motion_prs3_block``) and the lockstep FK
(``motion.newton_prs3``) run the same passes. The operations and their order are the NumPy reference's
(:meth:`redkin.chains.motion.DerivedMotion._solve_fast_T`): the same doubles, tested bit for bit.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .small3 import adjugate3

CONVERGED, MAX_ITERATIONS, UNREACHABLE = 0, 1, 5


@njit(cache=True, error_model="numpy")
def _dG(t0, t1, t2, W0, W1, W2, jr0, jr1, jr2, jw0, jw1, jw2):
    """One column of dG/dx: t^T J_r6[:, c] + W^T J_w6[:, c], summed as RailLinkStack.pose_constraints_T."""
    v = t0 * jr0 + t1 * jr1 + t2 * jr2 + W0 * jw0
    v += W1 * jw1
    v += W2 * jw2
    return v


@njit(inline="always", error_model="numpy")
def _leg_rows(A0, A1, A2, t0, t1, t2, tbl, x0, x1, x2, R00, R01, R02, R10, R11, R12, R20, R21, R22, c20, c21, c22):
    """g_l of the leg with platform point A and hinge normal t (tbl = t . B_l), its dG/dx entries in the
    dependent columns 0, 1, 5 (x, y, gamma: the Newton's G_y) for the x-y-z-Rx-Ry-Rz description, and
    W = R A_l x t_l (:func:`_leg_columns_p` the other columns), as scalars."""
    RA0 = A0 * R00 + A1 * R01 + A2 * R02
    RA1 = A0 * R10 + A1 * R11 + A2 * R12
    RA2 = A0 * R20 + A1 * R21 + A2 * R22
    g = (t0 * (RA0 + x0) + t1 * (RA1 + x1) + t2 * (RA2 + x2)) - tbl
    W0, W1, W2 = RA1 * t2 - RA2 * t1, RA2 * t0 - RA0 * t2, RA0 * t1 - RA1 * t0
    return (g,
            _dG(t0, t1, t2, W0, W1, W2, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0),
            _dG(t0, t1, t2, W0, W1, W2, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0),
            _dG(t0, t1, t2, W0, W1, W2, 0.0, 0.0, 0.0, c20, c21, c22), W0, W1, W2)


@njit(inline="always", error_model="numpy")
def _leg_columns_p(t0, t1, t2, W0, W1, W2, c10, c11, c12):
    """The dG/dx entries of g_l in the independent columns 2, 3, 4 (z, alpha, beta) from W = R A_l x t_l of
    :func:`_leg_rows` (only a settled pose needs them: dx/dp)."""
    return (_dG(t0, t1, t2, W0, W1, W2, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0),
            _dG(t0, t1, t2, W0, W1, W2, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0),
            _dG(t0, t1, t2, W0, W1, W2, 0.0, 0.0, 0.0, c10, c11, c12))


@njit(inline="always", error_model="numpy")
def nanmax3(a, b, c):
    m = max(a, b, c)
    return np.nan if math.isnan(a) | math.isnan(b) | math.isnan(c) else m


@njit(inline="always", error_model="numpy")
def prs3_geometry(base, hinge, platform, rail, length, tb):
    """The three rail-link legs' B_l, t_l, A_l, e_l (row-major 9-tuples), link lengths and t_l . B_l
    (3-tuples) as values: the compiled loops keep them in registers (no loads that could alias a store)."""
    return ((base[0, 0], base[0, 1], base[0, 2], base[1, 0], base[1, 1], base[1, 2], base[2, 0], base[2, 1], base[2, 2]),
            (hinge[0, 0], hinge[0, 1], hinge[0, 2], hinge[1, 0], hinge[1, 1], hinge[1, 2], hinge[2, 0], hinge[2, 1], hinge[2, 2]),
            (platform[0, 0], platform[0, 1], platform[0, 2], platform[1, 0], platform[1, 1], platform[1, 2], platform[2, 0],
             platform[2, 1], platform[2, 2]),
            (rail[0, 0], rail[0, 1], rail[0, 2], rail[1, 0], rail[1, 1], rail[1, 2], rail[2, 0], rail[2, 1], rail[2, 2]),
            (length[0], length[1], length[2]), (tb[0], tb[1], tb[2]))


@njit(inline="always", error_model="numpy")
def rx_ry(ca, sa, cb, sb):
    """The columns c0, c1, c2 of Rx(alpha) Ry(beta) (J_w6's columns 3..5 are e_x, c1, c2), from cos/sin of
    alpha and beta: (c00, c01, c02, c10, c11, c12, c20, c21, c22)."""
    return cb, sa * sb, -ca * sb, 0.0, ca, sa, sb, -sa * cb, ca * cb


@njit(inline="always", error_model="numpy")
def prs3_pass(z, y0, y1, y2, cg, sg, c00, c01, c02, c10, c11, c12, c20, c21, c22, H, A, TB, rtol):
    """One pass of the 3-PRS motion's Newton at x = (y0, y1, z, alpha, beta, y2) (cg, sg = cos, sin y2; c the
    columns of :func:`rx_ry`; H, A, TB of :func:`prs3_geometry`): (R (9-tuple, row-major), the largest
    |g_l| of the constraints (NaN if any is NaN), singular (G_y = dG[:, (0, 1, 5)] by core.linalg's test),
    its inverse by the adjugate (9-tuple), the step -G_y^{-1} g (3), its largest |entry|, W = R A_l x t_l
    (9-tuple, leg by leg))."""
    R00, R10, R20 = cg * c00 + sg * c10, cg * c01 + sg * c11, cg * c02 + sg * c12
    R01, R11, R21 = cg * c10 - sg * c00, cg * c11 - sg * c01, cg * c12 - sg * c02
    R02, R12, R22 = c20, c21, c22
    g0, a00, a01, a05, W00, W01, W02 = _leg_rows(A[0], A[1], A[2], H[0], H[1], H[2], TB[0], y0, y1, z, R00, R01, R02, R10, R11, R12,
                                                 R20, R21, R22, c20, c21, c22)
    g1, a10, a11, a15, W10, W11, W12 = _leg_rows(A[3], A[4], A[5], H[3], H[4], H[5], TB[1], y0, y1, z, R00, R01, R02, R10, R11, R12,
                                                 R20, R21, R22, c20, c21, c22)
    g2, a20, a21, a25, W20, W21, W22 = _leg_rows(A[6], A[7], A[8], H[6], H[7], H[8], TB[2], y0, y1, z, R00, R01, R02, R10, R11, R12,
                                                 R20, R21, R22, c20, c21, c22)
    res = nanmax3(abs(g0), abs(g1), abs(g2))
    had, det, i00, i01, i02, i10, i11, i12, i20, i21, i22 = adjugate3(a00, a01, a05, a10, a11, a15, a20, a21, a25)
    singular = not abs(det) > rtol * had
    i00, i01, i02, i10, i11, i12, i20, i21, i22 = i00 / det, i01 / det, i02 / det, i10 / det, i11 / det, i12 / det, i20 / det, i21 / det, i22 / det
    s0 = -(i00 * g0 + i01 * g1 + i02 * g2)
    s1 = -(i10 * g0 + i11 * g1 + i12 * g2)
    s2 = -(i20 * g0 + i21 * g1 + i22 * g2)
    size = nanmax3(abs(s0), abs(s1), abs(s2))
    return ((R00, R01, R02, R10, R11, R12, R20, R21, R22), res, singular, (i00, i01, i02, i10, i11, i12, i20, i21, i22), s0, s1, s2, size,
            (W00, W01, W02, W10, W11, W12, W20, W21, W22))


@njit(inline="always", error_model="numpy")
def _jac_entry(e0, e1, e2, w3, w4, w5, x0, x1, x2, x3, x4, x5):
    """Entry (i, j) of J_r = J_r6 dx/dp and J_w = J_w6 dx/dp (J_r6 = [I 0]: row i is e = e_i; J_w6's row i
    is (0, 0, 0, w3, w4, w5)), x column j of dx/dp, summed over the six coordinates in order."""
    vr = e0 * x0
    vr = vr + e1 * x1
    vr = vr + e2 * x2
    vr = vr + 0.0 * x3
    vr = vr + 0.0 * x4
    vr = vr + 0.0 * x5
    vw = 0.0 * x0
    vw = vw + 0.0 * x1
    vw = vw + 0.0 * x2
    vw = vw + w3 * x3
    vw = vw + w4 * x4
    vw = vw + w5 * x5
    return vr, vw


@njit(inline="always", error_model="numpy")
def _jac_column(x0, x1, x5, j3, j4, j5, c10, c11, c12, c20, c21, c22):
    """Column j of J_r and J_w (3 + 3) from column j of dx/dp: rows x, y, gamma (x0, x1, x5) and the identity
    rows z, alpha, beta (j3, j4, j5 = its entries 1.0 or 0.0)."""
    r0, w0 = _jac_entry(1.0, 0.0, 0.0, 1.0, c10, c20, x0, x1, j3, j4, j5, x5)
    r1, w1 = _jac_entry(0.0, 1.0, 0.0, 0.0, c11, c21, x0, x1, j3, j4, j5, x5)
    r2, w2 = _jac_entry(0.0, 0.0, 1.0, 0.0, c12, c22, x0, x1, j3, j4, j5, x5)
    return r0, r1, r2, w0, w1, w2


@njit(inline="always", error_model="numpy")
def _reaches(P0, P1, P2, e0, e1, e2, B0, B1, B2, length, r0, r1, r2, R):
    """Whether the link (length) of the rail-link leg with platform point P, rail e and base B reaches its
    rail at the pose r, R (9-tuple, row-major): |c - (c . e) e| <= length, c = R P + r - B (RailLinkStack.reaches_T)."""
    cc0 = (P0 * R[0] + P1 * R[1] + P2 * R[2]) + (r0 - B0)
    cc1 = (P0 * R[3] + P1 * R[4] + P2 * R[5]) + (r1 - B1)
    cc2 = (P0 * R[6] + P1 * R[7] + P2 * R[8]) + (r2 - B2)
    hh = cc0 * e0 + cc1 * e1 + cc2 * e2
    u0, u1, u2 = cc0 - hh * e0, cc1 - hh * e1, cc2 - hh * e2
    return u0 * u0 + u1 * u1 + u2 * u2 <= length * length


@njit(inline="always", error_model="numpy")
def prs3_jacobians(I, Wl, H, c10, c11, c12, c20, c21, c22):
    """J_r and J_w (row-major 9-tuples, one 18-tuple) of a settled 3-PRS pass (:func:`prs3_pass`'s G_y^{-1} and
    W; H of :func:`prs3_geometry`): dx/dp = -G_y^{-1} G_p in rows x, y, gamma (G_p = dG[:, (2, 3, 4)]), the
    identity in rows z, alpha, beta, times J_r6, J_w6. None of it reads r (z)."""
    i00, i01, i02, i10, i11, i12, i20, i21, i22 = I
    W00, W01, W02, W10, W11, W12, W20, W21, W22 = Wl
    a02, a03, a04 = _leg_columns_p(H[0], H[1], H[2], W00, W01, W02, c10, c11, c12)
    a12, a13, a14 = _leg_columns_p(H[3], H[4], H[5], W10, W11, W12, c10, c11, c12)
    a22, a23, a24 = _leg_columns_p(H[6], H[7], H[8], W20, W21, W22, c10, c11, c12)
    X00, X10, X50 = -(i00 * a02 + i01 * a12 + i02 * a22), -(i10 * a02 + i11 * a12 + i12 * a22), -(i20 * a02 + i21 * a12 + i22 * a22)
    X01, X11, X51 = -(i00 * a03 + i01 * a13 + i02 * a23), -(i10 * a03 + i11 * a13 + i12 * a23), -(i20 * a03 + i21 * a13 + i22 * a23)
    X02, X12, X52 = -(i00 * a04 + i01 * a14 + i02 * a24), -(i10 * a04 + i11 * a14 + i12 * a24), -(i20 * a04 + i21 * a14 + i22 * a24)
    r00, r10, r20, w00, w10, w20 = _jac_column(X00, X10, X50, 1.0, 0.0, 0.0, c10, c11, c12, c20, c21, c22)
    r01, r11, r21, w01, w11, w21 = _jac_column(X01, X11, X51, 0.0, 1.0, 0.0, c10, c11, c12, c20, c21, c22)
    r02, r12, r22, w02, w12, w22 = _jac_column(X02, X12, X52, 0.0, 0.0, 1.0, c10, c11, c12, c20, c21, c22)
    return (r00, r01, r02, r10, r11, r12, r20, r21, r22, w00, w01, w02, w10, w11, w12, w20, w21, w22)


@njit(inline="always", error_model="numpy")
def prs3_reach(z, y0, y1, R, B, A, E, Lk):
    """Whether every link reaches its rail at r = (y0, y1, z), R (RailLinkStack.reaches_T; B, A, E, Lk of
    :func:`prs3_geometry`)."""
    return (_reaches(A[0], A[1], A[2], E[0], E[1], E[2], B[0], B[1], B[2], Lk[0], y0, y1, z, R)
            & _reaches(A[3], A[4], A[5], E[3], E[4], E[5], B[3], B[4], B[5], Lk[1], y0, y1, z, R)
            & _reaches(A[6], A[7], A[8], E[6], E[7], E[8], B[6], B[7], B[8], Lk[2], y0, y1, z, R))


@njit(inline="always", error_model="numpy")
def prs3_settled(z, y0, y1, R, I, Wl, c10, c11, c12, c20, c21, c22, B, H, A, E, Lk):
    """The outputs of a settled 3-PRS pass (:func:`prs3_pass`'s R, G_y^{-1} and W; B, H, A, E, Lk of
    :func:`prs3_geometry`): whether every link reaches its rail (:func:`prs3_reach`) and the motion's
    out[6:36] (r, R, J_r, J_w row-major, :func:`prs3_jacobians`; J_r, J_w NaN where a link does not reach) as a
    30-tuple."""
    reach = prs3_reach(z, y0, y1, R, B, A, E, Lk)
    J = prs3_jacobians(I, Wl, H, c10, c11, c12, c20, c21, c22)
    nan = np.nan
    if not reach:
        J = (nan, nan, nan, nan, nan, nan, nan, nan, nan, nan, nan, nan, nan, nan, nan, nan, nan, nan)
    return reach, (y0, y1, z) + R + J


@njit(inline="always", error_model="numpy")
def _prs3_newton(z, c00, c01, c02, c10, c11, c12, c20, c21, c22, ref, H, A, TB, tol, steps, step_tol, y_max, rtol):
    """The hinge-plane Newton of :func:`motion_prs3_pose` from the reference ref (3,): (settled, iterations, residual,
    y0, y1, y2, and the settled pass's R, G_y^{-1}, W of :func:`prs3_pass`)."""
    y0, y1, y2 = ref[0], ref[1], ref[2]
    for it in range(steps + 1):
        R, res, singular, I, s0, s1, s2, size, Wl = prs3_pass(z, y0, y1, y2, math.cos(y2), math.sin(y2), c00, c01, c02, c10, c11, c12,
                                                                c20, c21, c22, H, A, TB, rtol)
        ybig = nanmax3(abs(y0), abs(y1), abs(y2))
        ok = math.isfinite(res) and not singular and math.isfinite(size) and ybig <= y_max
        if not ok:
            break
        if res <= tol and size <= step_tol:
            return True, it, res, y0, y1, y2, R, I, Wl
        if it == steps:
            break
        y0, y1, y2 = y0 + s0, y1 + s1, y2 + s2
    return False, 0, np.inf, y0, y1, y2, R, I, Wl


@njit(inline="always", error_model="numpy")
def _prs3_out(z, al, be, y0, y1, y2, R, I, Wl, c10, c11, c12, c20, c21, c22, B, H, A, E, Lk, out):
    """A settled pose's out (36,) (:func:`motion_prs3_pose`); returns whether every link reaches its rail."""
    reach, o = prs3_settled(z, y0, y1, R, I, Wl, c10, c11, c12, c20, c21, c22, B, H, A, E, Lk)
    out[0], out[1], out[2], out[3], out[4], out[5] = y0, y1, z, al, be, y2
    for c in range(30):
        out[6 + c] = o[c]
    return reach


@njit(cache=True, error_model="numpy")
def motion_prs3_pose(z, al, be, ref, base, hinge, platform, rail, length, tb, tol, steps, step_tol, y_max, rtol, out):
    """The hinge-plane Newton of ``motion._motion_block`` for one pose p = (z, alpha, beta) of the 3-PRS family
    (three rail-link legs, y = (x, y, gamma)), in scalars. Returns (rest, status, iterations, residual):
    rest True where Newton does not settle (left to the damped Gauss-Newton; out not set); else out (36,)
    holds x (6), r (3) [m], R (9, row-major), J_r (9), J_w (9) (row-major (3, 3); NaN where unreachable)."""
    B, H, A, E, Lk, TB = prs3_geometry(base, hinge, platform, rail, length, tb)
    c00, c01, c02, c10, c11, c12, c20, c21, c22 = rx_ry(math.cos(al), math.sin(al), math.cos(be), math.sin(be))
    settled, it, res, y0, y1, y2, R, I, Wl = _prs3_newton(z, c00, c01, c02, c10, c11, c12, c20, c21, c22, ref, H, A, TB, tol, steps,
                                                          step_tol, y_max, rtol)
    if not settled:
        return True, MAX_ITERATIONS, 0, np.inf
    reach = _prs3_out(z, al, be, y0, y1, y2, R, I, Wl, c10, c11, c12, c20, c21, c22, B, H, A, E, Lk, out)
    return False, CONVERGED if reach else UNREACHABLE, it, res


#: Entries of the scratch of :func:`prs3_column`: valid, alpha, beta, settled, iterations, residual, y (3), then
#: R (9), J_r and J_w (18) at their places in the motion's out (9..35).
PRS3_MEMO = 36


@njit(inline="always", error_model="numpy")
def prs3_column(z, al, be, ref, geometry, tol, steps, step_tol, y_max, rtol, out, memo):
    """:func:`motion_prs3_pose`, the same returns and out, the legs' geometry as :func:`prs3_geometry` gives it (a
    caller that solves many poses unpacks it once), reusing the Newton of the previous call where it solved the
    same (alpha, beta) (memo (PRS3_MEMO,) scratch; memo[0] = 0.0 forgets it) and z does not enter that Newton: every
    hinge normal t_l has t_l,z = 0 (vertical rails, as 3-PRS-UPS's), so z enters g_l only as t_l,z (R A_l + r)_z =
    +-0 for finite z, and the iterates, the settled pass's R, G_y^{-1} and W (none of which reads r) are the
    same doubles at every finite z (a zero's sign aside, which no output keeps). The Jacobians J_r, J_w read no
    r either: they are kept from the Newton's pass; the links' reach and r are computed at this pose's z. A grid
    swept with z fastest (a column of poses per (alpha, beta)) then solves one Newton per column (issue 23: a
    chain design evaluated from its arrays)."""
    B, H, A, E, Lk, TB = geometry
    free = (H[2] == 0.0) & (H[5] == 0.0) & (H[8] == 0.0) & math.isfinite(z)
    if free & (memo[0] == 1.0) & (memo[1] == al) & (memo[2] == be):
        if memo[3] == 0.0:
            return True, MAX_ITERATIONS, 0, np.inf
        y0, y1, y2, it, res = memo[6], memo[7], memo[8], np.int64(memo[4]), memo[5]
        R = (memo[9], memo[10], memo[11], memo[12], memo[13], memo[14], memo[15], memo[16], memo[17])
    else:
        c00, c01, c02, c10, c11, c12, c20, c21, c22 = rx_ry(math.cos(al), math.sin(al), math.cos(be), math.sin(be))
        settled, it, res, y0, y1, y2, R, I, Wl = _prs3_newton(z, c00, c01, c02, c10, c11, c12, c20, c21, c22, ref, H, A, TB, tol, steps,
                                                              step_tol, y_max, rtol)
        memo[0], memo[1], memo[2] = (1.0 if free else 0.0), al, be
        memo[3], memo[4], memo[5], memo[6], memo[7], memo[8] = (1.0 if settled else 0.0), float(it), res, y0, y1, y2
        if not settled:
            return True, MAX_ITERATIONS, 0, np.inf
        J = prs3_jacobians(I, Wl, H, c10, c11, c12, c20, c21, c22)
        for c in range(9):
            memo[9 + c] = R[c]
        for c in range(18):
            memo[18 + c] = J[c]
    reach = prs3_reach(z, y0, y1, R, B, A, E, Lk)  # prs3_settled's outputs, the Jacobians from the scratch
    out[0], out[1], out[2], out[3], out[4], out[5] = y0, y1, z, al, be, y2
    out[6], out[7], out[8] = y0, y1, z
    for c in range(9, 36):
        out[c] = memo[c] if reach or c < 18 else np.nan
    return False, CONVERGED if reach else UNREACHABLE, it, res
