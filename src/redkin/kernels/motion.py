"""Compiled derived-motion solve of rail-link (PRS) constrained platforms (the 3-PRS of 3-PRS-UPS).

The NumPy reference is :meth:`redkin.chains.motion.DerivedMotion._solve_fast_T`: per pose, Newton on the
c = 6 - n hinge-plane constraints g_l = t_l . (r + R A_l - B_l) = 0 in the dependent coordinates y of the
x-y-z-Rx-Ry-Rz description, from the reference, at most ``steps`` steps, c x c adjugate solves; a pose is
settled where max |g| <= tol and the Newton step <= step_tol; then dy/dp = -G_y^{-1} G_p, the frames,
J_r = J_r6 dx/dp, J_w = J_w6 dx/dp, and status unreachable where a link cannot reach its rail. A pose
that Newton does not settle (singular G_y, non-finite, |y| > y_max, not settled in ``steps``) is left
to the caller (``rest``), which runs the reference's damped Gauss-Newton on it. The formulas and their
order of operations are the reference's (c <= 3); tests hold the two equal within 1e-14.

:func:`newton_prs3` is the forward kinematics of a model on the 3-PRS motion (3-PRS-UPS): the outer Newton
of :func:`redkin.analysis.forward._newton_T` (general branch, square) per pose around the same motion Newton
(:func:`motion_prs3_pose`), the sliders' closed form (:func:`rail_link_actuation_pose`, as
:func:`rail_link_actuation`) and the distance legs (Eqs. 7-9, 14), in the NumPy path's order of
operations; a pose whose motion Newton does not settle at some iterate is handed back (``fallback``) to
the NumPy path. Bit for bit with it where each distance leg's platform point has at most one non-zero
coordinate (the reference's R A_i is a BLAS tensordot: exact then; else within rounding), tested.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from .small3 import adjugate3, row_norm_product

CONVERGED, MAX_ITERATIONS, UNREACHABLE = 0, 1, 5
BLOCK = 256


@njit(cache=True, error_model="numpy")
def _description(x, R, Jw6, c0, c1, c2):
    """R (3, 3) and J_w6 (3, 6) of x = (x, y, z, alpha, beta, gamma), R = Rx Ry Rz (XYZRxRyRz.frames_T)."""
    ca, sa = math.cos(x[3]), math.sin(x[3])
    cb, sb = math.cos(x[4]), math.sin(x[4])
    cg, sg = math.cos(x[5]), math.sin(x[5])
    c0[0], c0[1], c0[2] = cb, sa * sb, -ca * sb
    c1[0], c1[1], c1[2] = 0.0, ca, sa
    c2[0], c2[1], c2[2] = sb, -sa * cb, ca * cb
    for i in range(3):
        R[i, 0] = cg * c0[i] + sg * c1[i]
        R[i, 1] = cg * c1[i] - sg * c0[i]
        R[i, 2] = c2[i]
        for j in range(3):
            Jw6[i, j] = 0.0
        Jw6[i, 3] = 1.0 if i == 0 else 0.0
        Jw6[i, 4] = c1[i]
        Jw6[i, 5] = c2[i]


@njit(cache=True, error_model="numpy")
def _constraints(x, base, hinge, platform, tb, R, Jw6, RA, G, dG, c0, c1, c2):
    """G (L,) [m] = t_l . (R A_l + r) - t_l . B_l and dG/dx (L, 6) = t_l^T J_r6 + (R A_l x t_l)^T J_w6
    (RailLinkStack.pose_constraints_T); returns max_l |G_l| (NaN if any is NaN)."""
    _description(x, R, Jw6, c0, c1, c2)
    L = base.shape[0]
    worst = 0.0
    for l in range(L):
        for i in range(3):
            RA[i] = platform[l, 0] * R[i, 0] + platform[l, 1] * R[i, 1] + platform[l, 2] * R[i, 2]
        t0, t1, t2 = hinge[l, 0], hinge[l, 1], hinge[l, 2]
        g = (t0 * (RA[0] + x[0]) + t1 * (RA[1] + x[1]) + t2 * (RA[2] + x[2])) - tb[l]
        G[l] = g
        if math.isnan(g) or math.isnan(worst):  # NaN propagates, as np.max
            worst = np.nan
        elif abs(g) > worst:
            worst = abs(g)
        W0 = RA[1] * t2 - RA[2] * t1
        W1 = RA[2] * t0 - RA[0] * t2
        W2 = RA[0] * t1 - RA[1] * t0
        for c in range(6):
            jr0 = 1.0 if c == 0 else 0.0
            jr1 = 1.0 if c == 1 else 0.0
            jr2 = 1.0 if c == 2 else 0.0
            v = t0 * jr0 + t1 * jr1 + t2 * jr2 + W0 * Jw6[0, c]
            v += W1 * Jw6[1, c]
            v += W2 * Jw6[2, c]
            dG[l, c] = v
    return worst


@njit(cache=True, error_model="numpy")
def _inverse(M, inv, rtol):
    """inv = M^{-1} (d x d, d <= 3) by the adjugate of core.linalg.inverse_or_singular_T; True where singular."""
    d = M.shape[0]
    had = row_norm_product(M)
    if d == 3:
        _, det, inv[0, 0], inv[0, 1], inv[0, 2], inv[1, 0], inv[1, 1], inv[1, 2], inv[2, 0], inv[2, 1], inv[2, 2] = \
            adjugate3(M[0, 0], M[0, 1], M[0, 2], M[1, 0], M[1, 1], M[1, 2], M[2, 0], M[2, 1], M[2, 2])
    elif d == 2:
        a, b, c, dd = M[0, 0], M[0, 1], M[1, 0], M[1, 1]
        inv[0, 0], inv[0, 1], inv[1, 0], inv[1, 1] = dd, -b, -c, a
        det = a * dd - b * c
    else:
        inv[0, 0] = 1.0
        det = M[0, 0]
    if not abs(det) > rtol * had:
        return True
    for i in range(d):
        for j in range(d):
            inv[i, j] = inv[i, j] / det
    return False


@njit(cache=True, error_model="numpy")
def _motion_block(lo, hi, pT, ind, dep, ref, base, hinge, platform, rail, length, tb, tol, steps, step_tol, y_max, rtol,
                  x, r, R, J_r, J_w, status, iterations, residual, rest):
    n = pT.shape[0]
    d = dep.shape[0]
    L = base.shape[0]
    xs, y, step = np.empty(6), np.empty(d), np.empty(d)
    Rs, Jw6, RA, G, dG = np.empty((3, 3)), np.empty((3, 6)), np.empty(3), np.empty(L), np.empty((L, 6))
    Gy, inv, dxdp = np.empty((L, d)), np.empty((d, d)), np.empty((6, n))
    c0, c1, c2 = np.empty(3), np.empty(3), np.empty(3)
    for s in range(lo, hi):
        for j in range(d):
            y[j] = ref[j]
        for j in range(n):
            xs[ind[j]] = pT[j, s]
        rest[s] = True
        for it in range(steps + 1):
            for j in range(d):
                xs[dep[j]] = y[j]
            res = _constraints(xs, base, hinge, platform, tb, Rs, Jw6, RA, G, dG, c0, c1, c2)
            for l in range(L):
                for j in range(d):
                    Gy[l, j] = dG[l, dep[j]]
            singular = _inverse(Gy, inv, rtol)
            size = 0.0
            for i in range(d):
                v = inv[i, 0] * G[0]
                for kk in range(1, d):
                    v = v + inv[i, kk] * G[kk]
                step[i] = -v
                if math.isnan(step[i]) or math.isnan(size):  # NaN propagates, as np.max
                    size = np.nan
                elif abs(step[i]) > size:
                    size = abs(step[i])
            ybig = 0.0
            for j in range(d):
                if math.isnan(y[j]) or math.isnan(ybig):
                    ybig = np.nan
                elif abs(y[j]) > ybig:
                    ybig = abs(y[j])
            ok = math.isfinite(res) and not singular and math.isfinite(size) and ybig <= y_max
            if not ok:
                break
            if res <= tol and size <= step_tol:  # settled: x, dy/dp, frames, Jacobians, reach
                rest[s] = False
                status[s], iterations[s], residual[s] = CONVERGED, it, res
                for c in range(6):
                    for j in range(n):
                        dxdp[c, j] = 0.0
                for j in range(n):
                    dxdp[ind[j], j] = 1.0
                for i in range(d):
                    for j in range(n):
                        v = inv[i, 0] * dG[0, ind[j]]
                        for kk in range(1, d):
                            v = v + inv[i, kk] * dG[kk, ind[j]]
                        dxdp[dep[i], j] = -v
                for c in range(6):
                    x[c, s] = xs[c]
                reach = True
                for i in range(3):
                    r[i, s] = xs[i]
                    for j in range(3):
                        R[i, j, s] = Rs[i, j]
                for l in range(L):  # RailLinkStack.reaches_T
                    h = 0.0
                    cc0 = (platform[l, 0] * Rs[0, 0] + platform[l, 1] * Rs[0, 1] + platform[l, 2] * Rs[0, 2]) + (xs[0] - base[l, 0])
                    cc1 = (platform[l, 0] * Rs[1, 0] + platform[l, 1] * Rs[1, 1] + platform[l, 2] * Rs[1, 2]) + (xs[1] - base[l, 1])
                    cc2 = (platform[l, 0] * Rs[2, 0] + platform[l, 1] * Rs[2, 1] + platform[l, 2] * Rs[2, 2]) + (xs[2] - base[l, 2])
                    h = cc0 * rail[l, 0] + cc1 * rail[l, 1] + cc2 * rail[l, 2]
                    u0, u1, u2 = cc0 - h * rail[l, 0], cc1 - h * rail[l, 1], cc2 - h * rail[l, 2]
                    if not u0 * u0 + u1 * u1 + u2 * u2 <= length[l] * length[l]:
                        reach = False
                if not reach:
                    status[s] = UNREACHABLE
                for i in range(3):  # J_r = J_r6 dx/dp (J_r6 = [I 0]), J_w = J_w6 dx/dp, sums over k in order
                    for j in range(n):
                        if reach:
                            vr = (1.0 if i == 0 else 0.0) * dxdp[0, j]
                            vw = Jw6[i, 0] * dxdp[0, j]
                            for kk in range(1, 6):
                                vr = vr + (1.0 if i == kk else 0.0) * dxdp[kk, j]
                                vw = vw + Jw6[i, kk] * dxdp[kk, j]
                        else:
                            vr = np.nan
                            vw = np.nan
                        J_r[i, j, s] = vr
                        J_w[i, j, s] = vw
                break
            if it == steps:
                break
            for j in range(d):
                y[j] = y[j] + step[j]


@njit(cache=True, error_model="numpy")
def _dG(t0, t1, t2, W0, W1, W2, jr0, jr1, jr2, jw0, jw1, jw2):
    """One column of dG/dx: t^T J_r6[:, c] + W^T J_w6[:, c], summed as RailLinkStack.pose_constraints_T."""
    v = t0 * jr0 + t1 * jr1 + t2 * jr2 + W0 * jw0
    v += W1 * jw1
    v += W2 * jw2
    return v


@njit(cache=True, error_model="numpy")
def _leg_rows(l, base, hinge, platform, tb, x0, x1, x2, R00, R01, R02, R10, R11, R12, R20, R21, R22, c10, c11, c12, c20, c21, c22):
    """g_l, its dG/dx entries in the dependent columns 0, 1, 5 (x, y, gamma: the Newton's G_y) for the
    x-y-z-Rx-Ry-Rz description, and W = R A_l x t_l (:func:`_leg_columns_p` the other columns), as scalars."""
    A0, A1, A2 = platform[l, 0], platform[l, 1], platform[l, 2]
    RA0 = A0 * R00 + A1 * R01 + A2 * R02
    RA1 = A0 * R10 + A1 * R11 + A2 * R12
    RA2 = A0 * R20 + A1 * R21 + A2 * R22
    t0, t1, t2 = hinge[l, 0], hinge[l, 1], hinge[l, 2]
    g = (t0 * (RA0 + x0) + t1 * (RA1 + x1) + t2 * (RA2 + x2)) - tb[l]
    W0, W1, W2 = RA1 * t2 - RA2 * t1, RA2 * t0 - RA0 * t2, RA0 * t1 - RA1 * t0
    return (g,
            _dG(t0, t1, t2, W0, W1, W2, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0),
            _dG(t0, t1, t2, W0, W1, W2, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0),
            _dG(t0, t1, t2, W0, W1, W2, 0.0, 0.0, 0.0, c20, c21, c22), W0, W1, W2)


@njit(cache=True, error_model="numpy")
def _leg_columns_p(l, hinge, W0, W1, W2, c10, c11, c12):
    """The dG/dx entries of g_l in the independent columns 2, 3, 4 (z, alpha, beta) from W = R A_l x t_l of
    :func:`_leg_rows` (only a settled pose needs them: dx/dp)."""
    t0, t1, t2 = hinge[l, 0], hinge[l, 1], hinge[l, 2]
    return (_dG(t0, t1, t2, W0, W1, W2, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0),
            _dG(t0, t1, t2, W0, W1, W2, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0),
            _dG(t0, t1, t2, W0, W1, W2, 0.0, 0.0, 0.0, c10, c11, c12))


@njit(cache=True, error_model="numpy")
def _nanmax3(a, b, c):
    if math.isnan(a) or math.isnan(b) or math.isnan(c):
        return np.nan
    return max(a, b, c)


@njit(cache=True, error_model="numpy")
def motion_prs3_pose(z, al, be, ref, base, hinge, platform, rail, length, tb, tol, steps, step_tol, y_max, rtol, X, out):
    """The hinge-plane Newton of :func:`_motion_block` for one pose p = (z, alpha, beta) of the 3-PRS family
    (three rail-link legs, y = (x, y, gamma)), in scalars. X (6, 3) scratch. Returns (rest, status,
    iterations, residual): rest True where Newton does not settle (left to the damped Gauss-Newton; out
    not set); else out (36,) holds x (6), r (3) [m], R (9, row-major), J_r (9), J_w (9) (row-major
    (3, 3); NaN where unreachable)."""
    y0, y1, y2 = ref[0], ref[1], ref[2]
    ca, sa = math.cos(al), math.sin(al)
    cb, sb = math.cos(be), math.sin(be)
    c00, c01, c02 = cb, sa * sb, -ca * sb
    c10, c11, c12 = 0.0, ca, sa
    c20, c21, c22 = sb, -sa * cb, ca * cb
    for it in range(steps + 1):
        cg, sg = math.cos(y2), math.sin(y2)
        R00, R10, R20 = cg * c00 + sg * c10, cg * c01 + sg * c11, cg * c02 + sg * c12
        R01, R11, R21 = cg * c10 - sg * c00, cg * c11 - sg * c01, cg * c12 - sg * c02
        R02, R12, R22 = c20, c21, c22
        g0, a00, a01, a05, W00, W01, W02 = _leg_rows(np.int64(0), base, hinge, platform, tb, y0, y1, z, R00, R01, R02, R10, R11, R12, R20, R21, R22, c10, c11, c12, c20, c21, c22)
        g1, a10, a11, a15, W10, W11, W12 = _leg_rows(np.int64(1), base, hinge, platform, tb, y0, y1, z, R00, R01, R02, R10, R11, R12, R20, R21, R22, c10, c11, c12, c20, c21, c22)
        g2, a20, a21, a25, W20, W21, W22 = _leg_rows(np.int64(2), base, hinge, platform, tb, y0, y1, z, R00, R01, R02, R10, R11, R12, R20, R21, R22, c10, c11, c12, c20, c21, c22)
        res = _nanmax3(abs(g0), abs(g1), abs(g2))
        # G_y = dG[:, (0, 1, 5)], inverse by the adjugate (core.linalg.inverse_or_singular_T)
        a, b, c, d, e, f, g, h, i_ = a00, a01, a05, a10, a11, a15, a20, a21, a25
        had, det, i00, i01, i02, i10, i11, i12, i20, i21, i22 = adjugate3(a, b, c, d, e, f, g, h, i_)
        singular = not abs(det) > rtol * had
        i00, i01, i02, i10, i11, i12, i20, i21, i22 = i00 / det, i01 / det, i02 / det, i10 / det, i11 / det, i12 / det, i20 / det, i21 / det, i22 / det
        s0 = -(i00 * g0 + i01 * g1 + i02 * g2)
        s1 = -(i10 * g0 + i11 * g1 + i12 * g2)
        s2 = -(i20 * g0 + i21 * g1 + i22 * g2)
        size = _nanmax3(abs(s0), abs(s1), abs(s2))
        ybig = _nanmax3(abs(y0), abs(y1), abs(y2))
        ok = math.isfinite(res) and not singular and math.isfinite(size) and ybig <= y_max
        if not ok:
            break
        if res <= tol and size <= step_tol:
            status, iterations, residual = CONVERGED, it, res
            a02, a03, a04 = _leg_columns_p(np.int64(0), hinge, W00, W01, W02, c10, c11, c12)
            a12, a13, a14 = _leg_columns_p(np.int64(1), hinge, W10, W11, W12, c10, c11, c12)
            a22, a23, a24 = _leg_columns_p(np.int64(2), hinge, W20, W21, W22, c10, c11, c12)
            # dx/dp: rows x, y, gamma = -G_y^{-1} G_p (G_p = dG[:, (2, 3, 4)]); rows z, alpha, beta the identity
            for j in range(3):
                p0 = a02 if j == 0 else (a03 if j == 1 else a04)
                p1 = a12 if j == 0 else (a13 if j == 1 else a14)
                p2 = a22 if j == 0 else (a23 if j == 1 else a24)
                X[0, j] = -(i00 * p0 + i01 * p1 + i02 * p2)
                X[1, j] = -(i10 * p0 + i11 * p1 + i12 * p2)
                X[5, j] = -(i20 * p0 + i21 * p1 + i22 * p2)
                X[2, j], X[3, j], X[4, j] = (1.0 if j == 0 else 0.0), (1.0 if j == 1 else 0.0), (1.0 if j == 2 else 0.0)
            out[0], out[1], out[2], out[3], out[4], out[5] = y0, y1, z, al, be, y2
            out[6], out[7], out[8] = y0, y1, z
            out[9], out[10], out[11] = R00, R01, R02
            out[12], out[13], out[14] = R10, R11, R12
            out[15], out[16], out[17] = R20, R21, R22
            reach = True
            for l in range(3):  # RailLinkStack.reaches_T
                cc0 = (platform[l, 0] * R00 + platform[l, 1] * R01 + platform[l, 2] * R02) + (y0 - base[l, 0])
                cc1 = (platform[l, 0] * R10 + platform[l, 1] * R11 + platform[l, 2] * R12) + (y1 - base[l, 1])
                cc2 = (platform[l, 0] * R20 + platform[l, 1] * R21 + platform[l, 2] * R22) + (z - base[l, 2])
                hh = cc0 * rail[l, 0] + cc1 * rail[l, 1] + cc2 * rail[l, 2]
                u0, u1, u2 = cc0 - hh * rail[l, 0], cc1 - hh * rail[l, 1], cc2 - hh * rail[l, 2]
                if not u0 * u0 + u1 * u1 + u2 * u2 <= length[l] * length[l]:
                    reach = False
            if not reach:
                status = UNREACHABLE
            for ii in range(3):
                w3, w4, w5 = (1.0, c10, c20) if ii == 0 else ((0.0, c11, c21) if ii == 1 else (0.0, c12, c22))
                for j in range(3):
                    if reach:  # J_r6 = [I 0], J_w6 = [0 | X, Rx(alpha) Y, Rx(alpha) Ry(beta) Z], sums over k in order
                        vr = (1.0 if ii == 0 else 0.0) * X[0, j]
                        vr = vr + (1.0 if ii == 1 else 0.0) * X[1, j]
                        vr = vr + (1.0 if ii == 2 else 0.0) * X[2, j]
                        vr = vr + 0.0 * X[3, j]
                        vr = vr + 0.0 * X[4, j]
                        vr = vr + 0.0 * X[5, j]
                        vw = 0.0 * X[0, j]
                        vw = vw + 0.0 * X[1, j]
                        vw = vw + 0.0 * X[2, j]
                        vw = vw + w3 * X[3, j]
                        vw = vw + w4 * X[4, j]
                        vw = vw + w5 * X[5, j]
                    else:
                        vr = np.nan
                        vw = np.nan
                    out[18 + 3 * ii + j] = vr
                    out[27 + 3 * ii + j] = vw
            return False, status, iterations, residual
        if it == steps:
            break
        y0, y1, y2 = y0 + s0, y1 + s1, y2 + s2
    return True, MAX_ITERATIONS, 0, np.inf


@njit(cache=True, error_model="numpy")
def _motion_prs3_block(lo, hi, pT, ref, base, hinge, platform, rail, length, tb, tol, steps, step_tol, y_max, rtol,
                       x, r, R, J_r, J_w, status, iterations, residual, rest):
    """:func:`_motion_block` in scalars for three rail-link legs with p = (z, alpha, beta), y = (x, y, gamma)
    (the 3-PRS family): the same operations in the same order (:func:`motion_prs3_pose`)."""
    X = np.empty((6, 3))
    out = np.empty(36)
    for s in range(lo, hi):
        left, st, it, res = motion_prs3_pose(pT[0, s], pT[1, s], pT[2, s], ref, base, hinge, platform, rail, length, tb, tol,
                                              steps, step_tol, y_max, rtol, X, out)
        rest[s] = left
        if left:
            continue
        status[s], iterations[s], residual[s] = st, it, res
        for c in range(6):
            x[c, s] = out[c]
        for i in range(3):
            r[i, s] = out[6 + i]
            for j in range(3):
                R[i, j, s] = out[9 + 3 * i + j]
                J_r[i, j, s] = out[18 + 3 * i + j]
                J_w[i, j, s] = out[27 + 3 * i + j]


def rail_link_motion(pT, ind, dep, ref, base, hinge, platform, rail, length, tb, tol, steps, step_tol, y_max, rtol):
    """The derived motion of rail-link constrained platforms, pose-last.

    pT (n, N) independent coordinates; ind (n,), dep (d,) their and the dependent coordinates' places
    in x (6,); ref (d,) the dependent ones at the reference (Newton's start); base, hinge, platform,
    rail (L, 3) and length (L,) the legs' B_l, t_l, A_l, e_l [m] and link lengths; tb (L,) t_l . B_l;
    tol [m], steps, step_tol, y_max, rtol as the reference. Returns x (6, N), r (3, N), R (3, 3, N),
    J_r, J_w (3, n, N), status (N,) int8, iterations (N,) int32, residual (N,) [m], rest (N,) bool:
    the poses left to the damped Gauss-Newton (their other outputs are not set).

    The 3-PRS family (p = (z, alpha, beta), (x, y, gamma) dependent) takes the scalar Newton
    (:func:`rail_link_motion_prs3`), any other the array one (:func:`rail_link_motion_array`): two
    compiled entry points, so that a model compiles only the one it runs (a first command pays for one).
    """
    prs3 = (pT.shape[0] == 3 and base.shape[0] == 3 and list(ind) == [2, 3, 4] and list(dep) == [0, 1, 5])
    if prs3:
        return rail_link_motion_prs3(pT, ref, base, hinge, platform, rail, length, tb, tol, steps, step_tol, y_max, rtol)
    return rail_link_motion_array(pT, ind, dep, ref, base, hinge, platform, rail, length, tb, tol, steps, step_tol,
                                  y_max, rtol)


@njit(cache=True, error_model="numpy")
def _motion_outputs(n, N):
    """The outputs of :func:`rail_link_motion` before the solve: x, r, R, J_r, J_w, status, iterations,
    residual, rest."""
    return (np.empty((6, N)), np.empty((3, N)), np.empty((3, 3, N)), np.empty((3, n, N)), np.empty((3, n, N)),
            np.full(N, MAX_ITERATIONS, np.int8), np.zeros(N, np.int32), np.full(N, np.inf), np.empty(N, np.bool_))


@njit(cache=True, parallel=True, error_model="numpy")
def rail_link_motion_prs3(pT, ref, base, hinge, platform, rail, length, tb, tol, steps, step_tol, y_max, rtol):
    """:func:`rail_link_motion` of the 3-PRS family, p = (z, alpha, beta): the same Newton in scalars."""
    n, N = pT.shape  # n = 3, not the literal: a literal 3 compiled _motion_outputs a second time
    x, r, R, J_r, J_w, status, iterations, residual, rest = _motion_outputs(n, N)
    for b in prange((N + BLOCK - 1) // BLOCK):
        _motion_prs3_block(b * BLOCK, min(N, (b + 1) * BLOCK), pT, ref, base, hinge, platform, rail, length, tb, tol,
                           steps, step_tol, y_max, rtol, x, r, R, J_r, J_w, status, iterations, residual, rest)
    return x, r, R, J_r, J_w, status, iterations, residual, rest


@njit(cache=True, parallel=True, error_model="numpy")
def rail_link_motion_array(pT, ind, dep, ref, base, hinge, platform, rail, length, tb, tol, steps, step_tol, y_max, rtol):
    """:func:`rail_link_motion` of any other rail-link motion (c = 6 - n <= 3 constraints, array Newton)."""
    n, N = pT.shape
    x, r, R, J_r, J_w, status, iterations, residual, rest = _motion_outputs(n, N)
    for b in prange((N + BLOCK - 1) // BLOCK):
        _motion_block(b * BLOCK, min(N, (b + 1) * BLOCK), pT, ind, dep, ref, base, hinge, platform, rail, length, tb, tol,
                      steps, step_tol, y_max, rtol, x, r, R, J_r, J_w, status, iterations, residual, rest)
    return x, r, R, J_r, J_w, status, iterations, residual, rest


@njit(cache=True, parallel=True, error_model="numpy")
def rail_link_actuation(r, R, J_r, J_w, base, rail, hinge, platform, length, length2, mode, home0, slider0, tol, rank_rtol):
    """Slider value, J_b row and status of one rail-link (PRS) leg, pose-last: RailLinkIK.actuation_T.

    r (3, N) [m], R (3, 3, N), J_r, J_w (3, n, N) of the platform motion; base B, rail e, hinge t,
    platform A (3,) [m] of the leg; length L, length2 = L**2, mode (+-1), home0 the slider's home value,
    slider0 its reference position [m]; tol [m] the hinge-plane tolerance; rank_rtol the singularity
    threshold. With c = r + R A - B, h = c . e, u = c - h e: s = h + mode sqrt(L^2 - |u|^2), link l = c - s e,
    row = l^T (J_r - [R A x] J_w) / (l . e). Returns value (N,) [m], row (n, N), status (N,) int8
    (0 converged, 2 singular, 3 non_finite, 5 unreachable), in the reference's order of operations.
    """
    n, N = J_r.shape[1], J_r.shape[2]
    value = np.empty(N)
    row = np.empty((n, N))
    status = np.empty(N, np.int8)
    for s in prange(N):
        RA0 = R[0, 0, s] * platform[0] + R[0, 1, s] * platform[1] + R[0, 2, s] * platform[2]
        RA1 = R[1, 0, s] * platform[0] + R[1, 1, s] * platform[1] + R[1, 2, s] * platform[2]
        RA2 = R[2, 0, s] * platform[0] + R[2, 1, s] * platform[1] + R[2, 2, s] * platform[2]
        c0 = r[0, s] + RA0 - base[0]
        c1 = r[1, s] + RA1 - base[1]
        c2 = r[2, s] + RA2 - base[2]
        h = rail[0] * c0 + rail[1] * c1 + rail[2] * c2
        u0, u1, u2 = c0 - h * rail[0], c1 - h * rail[1], c2 - h * rail[2]
        rho2 = length2 - (u0 * u0 + u1 * u1 + u2 * u2)
        off_plane = abs(c0 * hinge[0] + c1 * hinge[1] + c2 * hinge[2])
        finite = math.isfinite(rho2) and math.isfinite(off_plane)
        closed = finite and rho2 >= 0 and off_plane <= tol
        sl = h + mode * math.sqrt(rho2) if closed else np.nan
        l0, l1, l2 = c0 - sl * rail[0], c1 - sl * rail[1], c2 - sl * rail[2]
        power = l0 * rail[0] + l1 * rail[1] + l2 * rail[2]
        singular = closed and not abs(power) > rank_rtol * length
        x0 = l1 * RA2 - l2 * RA1  # l x R A
        x1 = l2 * RA0 - l0 * RA2
        x2 = l0 * RA1 - l1 * RA0
        for j in range(n):
            v = (l0 * J_r[0, j, s] - x0 * J_w[0, j, s]) + (l1 * J_r[1, j, s] - x1 * J_w[1, j, s])
            v = v + (l2 * J_r[2, j, s] - x2 * J_w[2, j, s])
            row[j, s] = np.nan if singular else v / power
        value[s] = home0 + sl - slider0
        status[s] = (2 if singular else 0) if closed else (5 if finite else 3)
    return value, row, status


@njit(inline="always", error_model="numpy")
def _rail_link_closure(o, geo, sc, tol):
    """The closure of a rail-link leg at one pose (:func:`rail_link_actuation_pose`'s first steps): R A (3),
    c = r + R A - B (3), h = c . e, rho2 = L^2 - |c - h e|^2, whether they are finite and whether the leg
    closes (rho2 >= 0 and |c . t| <= tol)."""
    RA0 = o[9] * geo[3, 0] + o[10] * geo[3, 1] + o[11] * geo[3, 2]
    RA1 = o[12] * geo[3, 0] + o[13] * geo[3, 1] + o[14] * geo[3, 2]
    RA2 = o[15] * geo[3, 0] + o[16] * geo[3, 1] + o[17] * geo[3, 2]
    c0 = o[6] + RA0 - geo[0, 0]
    c1 = o[7] + RA1 - geo[0, 1]
    c2 = o[8] + RA2 - geo[0, 2]
    e0, e1, e2 = geo[1, 0], geo[1, 1], geo[1, 2]
    h = e0 * c0 + e1 * c1 + e2 * c2
    u0, u1, u2 = c0 - h * e0, c1 - h * e1, c2 - h * e2
    rho2 = sc[1] - (u0 * u0 + u1 * u1 + u2 * u2)
    off_plane = abs(c0 * geo[2, 0] + c1 * geo[2, 1] + c2 * geo[2, 2])
    finite = math.isfinite(rho2) and math.isfinite(off_plane)
    return RA0, RA1, RA2, c0, c1, c2, h, rho2, finite, finite and rho2 >= 0 and off_plane <= tol


@njit(cache=True, error_model="numpy")
def rail_link_actuation_pose(o, geo, sc, tol, rank_rtol, row):
    """:func:`rail_link_actuation` at one pose whose motion is o (36,) (:func:`motion_prs3_pose`'s out:
    r at 6..8, R at 9..17, J_r at 18..26, J_w at 27..35, row-major), the same operations. geo (4, 3): base B,
    rail e, hinge t, platform A; sc (6,): length, length**2, mode, home0, slider0. Writes row (3,);
    returns (value [m], status)."""
    length, mode, home0, slider0 = sc[0], sc[2], sc[3], sc[4]
    RA0, RA1, RA2, c0, c1, c2, h, rho2, finite, closed = _rail_link_closure(o, geo, sc, tol)
    e0, e1, e2 = geo[1, 0], geo[1, 1], geo[1, 2]
    sl = h + mode * math.sqrt(rho2) if closed else np.nan
    l0, l1, l2 = c0 - sl * e0, c1 - sl * e1, c2 - sl * e2
    power = l0 * e0 + l1 * e1 + l2 * e2
    singular = closed and not abs(power) > rank_rtol * length
    x0 = l1 * RA2 - l2 * RA1  # l x R A
    x1 = l2 * RA0 - l0 * RA2
    x2 = l0 * RA1 - l1 * RA0
    for j in range(3):
        v = (l0 * o[18 + j] - x0 * o[27 + j]) + (l1 * o[21 + j] - x1 * o[30 + j])
        v = v + (l2 * o[24 + j] - x2 * o[33 + j])
        row[j] = np.nan if singular else v / power
    status = (2 if singular else 0) if closed else (5 if finite else 3)
    return home0 + sl - slider0, status


@njit(cache=True, error_model="numpy")
def _prs3_state(z, al, be, motion, ref, tb, length, steps, rtol, chain_geo, chain_sc, act_tol, rank_rtol, use, dist_A, dist_B,
                X, o, row, q, J):
    """kinematics.fast_state_T at one pose of a 3-PRS-motion model, for the legs ``use`` (k,): code >= 0 the
    chain leg chain_geo[code] (a rail-link slider, :func:`rail_link_actuation_pose`), code < 0 the distance
    leg -1 - code (A, B rows of dist_A, dist_B: Eqs. 7-9, 14). motion (4, 3, 3)... see :func:`newton_prs3`.
    Writes q (k,) and the J_b rows J (k, 3) (NaN where the motion or that leg does not close). Returns
    (rest, off): rest where the motion's Newton does not settle (the damped Gauss-Newton's case, not done
    here), off where the motion or any chain leg (used or not) does not close (closure_failed_T)."""
    base, hinge, platform, rail = motion[0], motion[1], motion[2], motion[3]
    rest, mst, _, _ = motion_prs3_pose(z, al, be, ref, base, hinge, platform, rail, length, tb, act_tol[1], steps, act_tol[2],
                                        act_tol[3], rtol, X, o)
    if rest:
        return True, True
    if mst != 0:  # DerivedPose.motion_T: the frames are NaN where the motion does not close
        for c in range(6, 36):
            o[c] = np.nan
    off = mst != 0
    for c in range(chain_geo.shape[0]):  # every chain leg: its closure counts (fast_state_T's leg_status)
        used = False
        for i in range(use.shape[0]):
            used = used or use[i] == c
        if not used:  # its closure alone (its value and row are not solved for)
            if mst != 0 or not _rail_link_closure(o, chain_geo[c], chain_sc[c], act_tol[0])[9]:
                off = True
            continue
        value, st = rail_link_actuation_pose(o, chain_geo[c], chain_sc[c], act_tol[0], rank_rtol, row)
        closed = st == 0 or st == 2
        if mst != 0 or not closed:
            off = True
        for i in range(use.shape[0]):
            if use[i] == c:
                q[i] = value if closed else np.nan
                for j in range(3):
                    J[i, j] = row[j] if closed else np.nan
    for i in range(use.shape[0]):
        if use[i] >= 0:
            continue
        d_ = -1 - use[i]
        A0, A1, A2 = dist_A[d_, 0], dist_A[d_, 1], dist_A[d_, 2]
        a0 = A0 * o[9] + A1 * o[10] + A2 * o[11]  # a = R A (platform_points_in_base_T)
        a1 = A0 * o[12] + A1 * o[13] + A2 * o[14]
        a2 = A0 * o[15] + A1 * o[16] + A2 * o[17]
        d0 = o[6] + a0 - dist_B[d_, 0]  # legs_T: d = r + a - B, q = |d|, w = d / q
        d1 = o[7] + a1 - dist_B[d_, 1]
        d2 = o[8] + a2 - dist_B[d_, 2]
        qi = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        w0, w1, w2 = d0 / qi, d1 / qi, d2 / qi
        c0, c1, c2 = a1 * w2 - a2 * w1, a2 * w0 - a0 * w2, a0 * w1 - a1 * w0  # a x w
        q[i] = qi
        for j in range(3):  # inverse_jacobian_T, entry by entry
            v = 0.0 + w0 * o[18 + j]
            v = v + c0 * o[27 + j]
            v = v + w1 * o[21 + j]
            v = v + c1 * o[30 + j]
            v = v + w2 * o[24 + j]
            v = v + c2 * o[33 + j]
            J[i, j] = v
    return False, off


@njit(cache=True, error_model="numpy")
def _newton_prs3_pose(p, t, bound, impossible, tol, max_iter, max_halvings, motion, ref, tb, length, steps, rtol, chain_geo,
                      chain_sc, act_tol, rank_rtol, use, dist_A, dist_B, X, o, row, q, J, last):
    """forward._newton_T's general branch (square, k = n = 3) for one pose, in place on p (3,): each pass the
    state (:func:`_prs3_state`), the residual and decision (an iterate off the closure halves its last step,
    at most max_halvings times, and takes no step), then J_b^-1 by the adjugate (core.linalg) and the step.
    Returns (status, iterations, residual, fallback): fallback where the motion's Newton did not settle at
    some iterate (the caller's NumPy path solves that pose again)."""
    status, iterations, residual = 1, 0, np.inf
    halvings = 0
    last[0], last[1], last[2] = 0.0, 0.0, 0.0
    for it in range(max_iter + 1):
        rest, off = _prs3_state(p[0], p[1], p[2], motion, ref, tb, length, steps, rtol, chain_geo, chain_sc, act_tol, rank_rtol,
                                use, dist_A, dist_B, X, o, row, q, J)
        if rest:  # a non-finite p never gets here: the motion's first residual is non-finite, so it rests
            return status, iterations, residual, True
        e0, e1, e2 = q[0] - t[0], q[1] - t[1], q[2] - t[2]
        res_max = max(abs(e0), abs(e1), abs(e2))
        if math.isnan(e0) or math.isnan(e1) or math.isnan(e2):  # NaN propagates, as np.max
            res_max = np.nan
        residual, iterations = res_max, it
        decided = 1
        finite = math.isfinite(res_max)
        if not finite:
            decided = 3
        back = off and halvings < max_halvings and it > 0
        if off and not back:
            decided = 4
        if back:  # half the last step back
            for j in range(3):
                last[j] *= 0.5
                p[j] -= last[j]
            halvings += 1
            decided = 1
        if finite and res_max > bound:
            decided = 4
        if res_max <= tol:
            decided = 0
        if impossible:
            decided = 5
        status = decided
        if decided != 1 or it == max_iter:
            break
        if back:  # held: J = I, residual 0 (a zero step)
            for i in range(3):
                for j in range(3):
                    J[i, j] = 1.0 if i == j else 0.0
            e0, e1, e2 = 0.0, 0.0, 0.0
        a, b, c = J[0, 0], J[0, 1], J[0, 2]
        d, e, f = J[1, 0], J[1, 1], J[1, 2]
        g, h, i_ = J[2, 0], J[2, 1], J[2, 2]
        had, det, a00, a01, a02, a10, a11, a12, a20, a21, a22 = adjugate3(a, b, c, d, e, f, g, h, i_)
        s0 = -((a00 / det) * e0 + (a01 / det) * e1 + (a02 / det) * e2)
        s1 = -((a10 / det) * e0 + (a11 / det) * e1 + (a12 / det) * e2)
        s2 = -((a20 / det) * e0 + (a21 / det) * e1 + (a22 / det) * e2)
        if not (abs(det) > rtol * had and math.isfinite(s0) and math.isfinite(s1) and math.isfinite(s2)):
            status = 2
            break
        p[0], p[1], p[2] = p[0] + s0, p[1] + s1, p[2] + s2
        if not back:
            last[0], last[1], last[2] = s0, s1, s2
    return status, iterations, residual, False


@njit(cache=True, parallel=True, error_model="numpy")
def newton_prs3(P, target, size, absolute, factor, tol, max_iter, max_halvings, motion, ref, tb, length, steps, rtol, chain_geo,
                chain_sc, act_tol, rank_rtol, use, dist_A, dist_B):
    """Compiled FK of a model on the 3-PRS derived motion (p = (z, alpha, beta); the 3-PRS-UPS family): the
    outer Newton of forward._newton_T (general branch, square) with the motion's hinge-plane Newton
    (:func:`motion_prs3_pose`), the sliders' closed form and the distance legs per pose, pose-first.

    P (N, 3) starts, overwritten; target (N, 3) [m]; size [m], absolute, factor: each solve's divergence bound
    factor (size + max_j t_j) (|t_j| when absolute), as forward.divergence_bound, and a distance leg's
    length <= 0 makes it impossible, as forward._newton_prs3_T did (computed here: two strided reductions
    over the batch were serial beside the parallel kernel); tol [m], max_iter, max_halvings (forward.MAX_HALVINGS) of the outer Newton; motion
    (4, 3, 3) the constraining legs' base, hinge, platform, rail rows; ref (3,) the dependent coordinates'
    reference; tb (3,) t_l . B_l; length (3,) their links; steps the motion's Newton steps; rtol the
    singularity threshold; chain_geo (C, 4, 3), chain_sc (C, 6) every chain leg's slider geometry
    (:func:`rail_link_actuation_pose`); act_tol (4,): the sliders' hinge-plane tol, the motion's tol,
    step_tol, y_max; rank_rtol; use (3,) the legs solved for (chain index, or -1 - distance index);
    dist_A, dist_B (D, 3) the distance legs. Returns status (N,) int8, iterations (N,) int32, residual (N,)
    [m], fallback (N,) bool (to be solved by the NumPy path: the motion's Newton did not settle).
    """
    N = P.shape[0]
    status = np.empty(N, np.int8)
    iterations = np.empty(N, np.int32)
    residual = np.empty(N)
    fallback = np.empty(N, np.bool_)
    for b in prange((N + BLOCK - 1) // BLOCK):
        X, o, row, q, J, last = np.empty((6, 3)), np.empty(36), np.empty(3), np.empty(3), np.empty((3, 3)), np.empty(3)
        for s in range(b * BLOCK, min(N, (b + 1) * BLOCK)):
            big, impossible = 0.0, False
            for j in range(use.shape[0]):
                v = abs(target[s, j]) if absolute else target[s, j]
                if v > big or math.isnan(v):  # np.max(..., initial=0.0): NaN propagates
                    big = v
                if use[j] < 0 and not target[s, j] > 0.0:  # ~(target[distance] > 0).all()
                    impossible = True
            st, it, rs, fb = _newton_prs3_pose(P[s], target[s], factor * (size + big), impossible, tol, max_iter, max_halvings, motion, ref, tb,
                                               length, steps, rtol, chain_geo, chain_sc, act_tol, rank_rtol, use, dist_A, dist_B,
                                               X, o, row, q, J, last)
            status[s], iterations[s], residual[s], fallback[s] = st, it, rs, fb
    return status, iterations, residual, fallback
