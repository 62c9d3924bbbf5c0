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
of :func:`redkin.analysis.forward._newton_T` (general branch, square) around the same motion Newton
(:mod:`redkin.kernels.motion_prs3`: :func:`prs3_pass` and :func:`prs3_settled`), the sliders' closed form
(:mod:`redkin.kernels.rail_link`: :func:`closure`, :func:`slider`, as its :func:`rail_link_actuation`) and the
distance legs (Eqs. 7-9, 14), in the NumPy path's order of operations, run in lockstep over blocks of
:data:`PRS3_LANES` solves (:func:`_prs3_lockstep`: every stage one loop over the lanes, the trig calls in loops
of their own, the rest straight-line code that LLVM turns into SIMD, ~3x the per-pose form per CPU-second; chunks of
:data:`PRS3_CHUNK` solves stream through the lanes, a decided solve's lane taking the next); a pose whose
motion Newton does not settle at some iterate is handed back (``fallback``) to the NumPy path. Bit for
bit with it where each distance leg's platform point has at most one non-zero coordinate (the
reference's R A_i is a BLAS tensordot: exact then; else within rounding), tested.

Inside the lockstep's lane loops flags combine with ``&`` / ``|``, not ``and`` / ``or``: a short-circuit
is a branch, and enough of them in one loop keep LLVM from vectorising it (the same values either way).
Helpers inlined into them take at most 30 arguments (numba's inliner refuses more: geometry in tuples).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from .motion_prs3 import (CONVERGED, MAX_ITERATIONS, UNREACHABLE, motion_prs3_pose, nanmax3, prs3_geometry, prs3_pass,
                          prs3_settled, rx_ry)
from .rail_link import closure, geometry12, slider_at
from .small3 import adjugate3, row_norm_product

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
def _motion_prs3_block(lo, hi, pT, ref, base, hinge, platform, rail, length, tb, tol, steps, step_tol, y_max, rtol,
                       x, r, R, J_r, J_w, status, iterations, residual, rest):
    """:func:`_motion_block` in scalars for three rail-link legs with p = (z, alpha, beta), y = (x, y, gamma)
    (the 3-PRS family): the same operations in the same order (:func:`motion_prs3_pose`)."""
    out = np.empty(36)
    for s in range(lo, hi):
        left, st, it, res = motion_prs3_pose(pT[0, s], pT[1, s], pT[2, s], ref, base, hinge, platform, rail, length, tb, tol,
                                              steps, step_tol, y_max, rtol, out)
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


#: Lanes of the lockstep FK (:func:`_prs3_lockstep`): the solves one pass of each stage runs over.
PRS3_LANES = 64
#: Rows of its structure-of-arrays scratch (PRS3_ROWS x PRS3_LANES, flattened): per lane the outer Newton's
#: iterate (_P0.._P2), targets, divergence bound, impossible flag, status, iterations, residual, fallback,
#: halvings, last step, active mask, backtracked flag and residuals (_E0.._E2), the lane's outer iteration
#: (_ITER) and solve (_IDX, -1: none); the motion's cos/sin of
#: alpha, beta and gamma, its iterate y (_Y0.._Y2), active mask, rest and settled flags; the state's
#: off-closure flag, lengths (_Q0.._Q2), J_b rows (_J: 9 rows, row-major) and the motion's out[6:36] (_O:
#: 30 rows: r, R, J_r, J_w). Codes, counts and flags as floats (exact).
(_P0, _P1, _P2, _T0, _T1, _T2, _BOUND, _IMP, _ST, _IT, _RES, _FB, _HALV, _L0, _L1, _L2, _ACT, _BACK, _E0, _E1, _E2,
 _CA, _SA, _CB, _SB, _CG, _SG, _Y0, _Y1, _Y2, _MACT, _REST, _SET, _OFF, _Q0, _Q1, _Q2, _ITER, _IDX) = range(39)
_J, _O, PRS3_ROWS = 39, 48, 78
#: Solves per chunk of newton_prs3's prange loop: they stream through one set of lanes, a lane taking the next
#: solve as soon as its own is decided (the lanes stay full; a block in plain lockstep ran every pass for its
#: slowest solve).
PRS3_CHUNK = 16 * PRS3_LANES


@njit(inline="always", error_model="numpy")
def _lane_o(W, s):
    """The motion's out[6:36] of lane s (W's 30 rows from _O: r, R, J_r, J_w) as a 30-tuple."""
    L = PRS3_LANES
    return (W[_O * L + s], W[(_O + 1) * L + s], W[(_O + 2) * L + s], W[(_O + 3) * L + s], W[(_O + 4) * L + s],
            W[(_O + 5) * L + s], W[(_O + 6) * L + s], W[(_O + 7) * L + s], W[(_O + 8) * L + s], W[(_O + 9) * L + s],
            W[(_O + 10) * L + s], W[(_O + 11) * L + s], W[(_O + 12) * L + s], W[(_O + 13) * L + s], W[(_O + 14) * L + s],
            W[(_O + 15) * L + s], W[(_O + 16) * L + s], W[(_O + 17) * L + s], W[(_O + 18) * L + s], W[(_O + 19) * L + s],
            W[(_O + 20) * L + s], W[(_O + 21) * L + s], W[(_O + 22) * L + s], W[(_O + 23) * L + s], W[(_O + 24) * L + s],
            W[(_O + 25) * L + s], W[(_O + 26) * L + s], W[(_O + 27) * L + s], W[(_O + 28) * L + s], W[(_O + 29) * L + s])


@njit(inline="always", error_model="numpy")
def _distance_entry(w0, w1, w2, x0, x1, x2, r0, s0, r1, s1, r2, s2):
    """Entry j of a distance leg's J_b row: w^T J_r + (a x w)^T J_w (inverse_jacobian_T, term by term), w its
    unit vector, x = a x w, r = J_r[:, j], s = J_w[:, j]."""
    v = 0.0 + w0 * r0
    v = v + x0 * s0
    v = v + w1 * r1
    v = v + x1 * s1
    v = v + w2 * r2
    v = v + x2 * s2
    return v


@njit(cache=True, error_model="numpy")
def _prs3_lockstep(W, lo, hi, P, target, size, absolute, factor, status, iterations, residual, fallback, motion, length, tb, ref,
                   tol, max_iter, max_halvings, steps, rtol, chain_geo, chain_sc, act_tol, rank_rtol, use, dist_A, dist_B):
    """Solves lo..hi-1 of :func:`newton_prs3` (the outer Newton of forward._newton_T, general branch, square)
    streamed through PRS3_LANES lanes in lockstep, on the structure-of-arrays scratch W (:data:`PRS3_ROWS` x
    :data:`PRS3_LANES`): before each outer pass a lane whose solve is decided writes it out (P, status,
    iterations, residual, fallback) and takes the next one (:func:`_prs3_load`); each lane counts its own
    outer iterations. Each outer pass: the trig of alpha, beta (calls: a scalar loop of its own); the motion's
    hinge-plane Newton (:func:`motion_prs3_pose`) for every lane at once, each of its passes the trig of gamma and one
    straight-line loop (:func:`prs3_pass`, the settle / rest decision, the update of y); one
    straight-line loop of the settled lanes' outputs (:func:`prs3_settled`, their pass recomputed from the
    stored y, cos and sin: the same doubles); per chain leg a loop of its closure or slider and row
    (:func:`closure`, :func:`slider`), per distance leg one of Eqs. 7-9, 14; the decision (halving an
    iterate off the closure, as forward._newton_T) and the step (J_b^-1 by the adjugate). Branches are
    selects and the masks replace the scalar loops' breaks, so LLVM turns the loops into SIMD over the
    lanes; every lane runs exactly the operations of the per-pose Newton in its order (IEEE, no
    contraction): the same doubles, statuses and iteration counts. A lane whose motion Newton rests
    (not settled: the damped Gauss-Newton's case) is flagged _FB and left (the caller's NumPy path).
    No local here takes an argument's name: the loads read the arguments to the end (a motion step size once
    named ``size`` made every reloaded lane's divergence bound wrong)."""
    L = PRS3_LANES
    B, H, A, E, Lk, TB = prs3_geometry(motion[0], motion[1], motion[2], motion[3], length, tb)
    ref0, ref1, ref2 = ref[0], ref[1], ref[2]
    mtol, step_tol, y_max = act_tol[1], act_tol[2], act_tol[3]
    k = use.shape[0]
    for s in range(L * PRS3_ROWS):
        W[s] = 0.0  # no stale bits (denormals) in idle lanes
    for s in range(L):
        W[_IDX * L + s] = -1.0
    nxt = lo
    for _ in range((hi - lo) * (max_iter + 1) + 1):  # a pass advances every busy lane: bounded
        busy = 0
        for s in range(L):  # decided lanes out, the next solves in
            if W[_ACT * L + s] == 0.0 and W[_IDX * L + s] >= 0.0:
                j = np.int64(W[_IDX * L + s])
                P[j, 0], P[j, 1], P[j, 2] = W[_P0 * L + s], W[_P1 * L + s], W[_P2 * L + s]
                status[j], iterations[j], residual[j] = np.int8(W[_ST * L + s]), np.int32(W[_IT * L + s]), W[_RES * L + s]
                fallback[j] = W[_FB * L + s] != 0.0
                W[_IDX * L + s] = -1.0
            if W[_IDX * L + s] < 0.0 and nxt < hi:
                _prs3_load(W, s, nxt, P, target, size, absolute, factor, use)
                nxt += 1
            busy += 1 if W[_ACT * L + s] != 0.0 else 0
        if busy == 0:
            break
        for s in range(L):  # cos, sin of alpha, beta (calls)
            if W[_ACT * L + s] != 0.0:
                al, be = W[_P1 * L + s], W[_P2 * L + s]
                W[_CA * L + s], W[_SA * L + s], W[_CB * L + s], W[_SB * L + s] = math.cos(al), math.sin(al), math.cos(be), math.sin(be)
        for s in range(L):  # the motion's Newton starts at the reference
            W[_Y0 * L + s], W[_Y1 * L + s], W[_Y2 * L + s] = ref0, ref1, ref2
            W[_MACT * L + s] = W[_ACT * L + s]
            W[_REST * L + s], W[_SET * L + s] = 0.0, 0.0
        for mit in range(steps + 1):
            for s in range(L):  # cos, sin of gamma (calls)
                if W[_MACT * L + s] != 0.0:
                    y2 = W[_Y2 * L + s]
                    W[_CG * L + s], W[_SG * L + s] = math.cos(y2), math.sin(y2)
            going = 0
            for s in range(L):  # one pass of the motion's Newton (straight line)
                mact = W[_MACT * L + s] != 0.0
                z, y0, y1, y2 = W[_P0 * L + s], W[_Y0 * L + s], W[_Y1 * L + s], W[_Y2 * L + s]
                c00, c01, c02, c10, c11, c12, c20, c21, c22 = rx_ry(W[_CA * L + s], W[_SA * L + s], W[_CB * L + s], W[_SB * L + s])
                _, res, singular, _, s0, s1, s2, big_step, _ = prs3_pass(z, y0, y1, y2, W[_CG * L + s], W[_SG * L + s], c00, c01, c02, c10, c11,
                                                                      c12, c20, c21, c22, H, A, TB, rtol)
                ybig = nanmax3(abs(y0), abs(y1), abs(y2))
                ok = math.isfinite(res) & (not singular) & math.isfinite(big_step) & (ybig <= y_max)
                settled = ok & (res <= mtol) & (big_step <= step_tol)
                go = mact & ok & (not settled) & (mit != steps)
                W[_SET * L + s] = 1.0 if mact & settled else W[_SET * L + s]
                W[_REST * L + s] = 1.0 if mact & (not settled) & (not go) else W[_REST * L + s]
                W[_Y0 * L + s] = y0 + s0 if go else y0
                W[_Y1 * L + s] = y1 + s1 if go else y1
                W[_Y2 * L + s] = y2 + s2 if go else y2
                W[_MACT * L + s] = 1.0 if go else 0.0
                going += 1 if go else 0
            if going == 0:
                break
        for s in range(L):  # the settled lanes' outputs (the others' rows are not read)
            z, y0, y1, y2 = W[_P0 * L + s], W[_Y0 * L + s], W[_Y1 * L + s], W[_Y2 * L + s]
            c00, c01, c02, c10, c11, c12, c20, c21, c22 = rx_ry(W[_CA * L + s], W[_SA * L + s], W[_CB * L + s], W[_SB * L + s])
            R, _, _, I, _, _, _, _, Wl = prs3_pass(z, y0, y1, y2, W[_CG * L + s], W[_SG * L + s], c00, c01, c02, c10, c11, c12, c20, c21,
                                                    c22, H, A, TB, rtol)
            reach, o = prs3_settled(z, y0, y1, R, I, Wl, c10, c11, c12, c20, c21, c22, B, H, A, E, Lk)
            # DerivedPose.motion_T: the frames are NaN where the motion does not close
            W[_O * L + s] = o[0] if reach else np.nan
            W[(_O + 1) * L + s] = o[1] if reach else np.nan
            W[(_O + 2) * L + s] = o[2] if reach else np.nan
            W[(_O + 3) * L + s] = o[3] if reach else np.nan
            W[(_O + 4) * L + s] = o[4] if reach else np.nan
            W[(_O + 5) * L + s] = o[5] if reach else np.nan
            W[(_O + 6) * L + s] = o[6] if reach else np.nan
            W[(_O + 7) * L + s] = o[7] if reach else np.nan
            W[(_O + 8) * L + s] = o[8] if reach else np.nan
            W[(_O + 9) * L + s] = o[9] if reach else np.nan
            W[(_O + 10) * L + s] = o[10] if reach else np.nan
            W[(_O + 11) * L + s] = o[11] if reach else np.nan
            W[(_O + 12) * L + s] = o[12] if reach else np.nan
            W[(_O + 13) * L + s] = o[13] if reach else np.nan
            W[(_O + 14) * L + s] = o[14] if reach else np.nan
            W[(_O + 15) * L + s] = o[15] if reach else np.nan
            W[(_O + 16) * L + s] = o[16] if reach else np.nan
            W[(_O + 17) * L + s] = o[17] if reach else np.nan
            W[(_O + 18) * L + s] = o[18] if reach else np.nan
            W[(_O + 19) * L + s] = o[19] if reach else np.nan
            W[(_O + 20) * L + s] = o[20] if reach else np.nan
            W[(_O + 21) * L + s] = o[21] if reach else np.nan
            W[(_O + 22) * L + s] = o[22] if reach else np.nan
            W[(_O + 23) * L + s] = o[23] if reach else np.nan
            W[(_O + 24) * L + s] = o[24] if reach else np.nan
            W[(_O + 25) * L + s] = o[25] if reach else np.nan
            W[(_O + 26) * L + s] = o[26] if reach else np.nan
            W[(_O + 27) * L + s] = o[27] if reach else np.nan
            W[(_O + 28) * L + s] = o[28] if reach else np.nan
            W[(_O + 29) * L + s] = o[29] if reach else np.nan
            W[_OFF * L + s] = 0.0 if reach else 1.0
        for c in range(chain_geo.shape[0]):  # every chain leg: its closure counts (fast_state_T's leg_status)
            G = geometry12(chain_geo[c])
            link, L2, mode, home0, slider0 = chain_sc[c, 0], chain_sc[c, 1], chain_sc[c, 2], chain_sc[c, 3], chain_sc[c, 4]
            i_c = -1  # the solved leg it is (the legs are distinct), or -1: its closure alone
            for i in range(k):
                if use[i] == c:
                    i_c = i
            if i_c < 0:
                for s in range(L):
                    o = _lane_o(W, s)
                    closed = closure(o[0], o[1], o[2], o[3], o[4], o[5], o[6], o[7], o[8], o[9], o[10], o[11], G, L2, act_tol[0])[9]
                    W[_OFF * L + s] = W[_OFF * L + s] if closed else 1.0
                continue
            for s in range(L):
                o = _lane_o(W, s)
                value, st, r0, r1, r2 = slider_at(o[0], o[1], o[2], (o[3], o[4], o[5], o[6], o[7], o[8], o[9], o[10], o[11]),
                                                  (o[12], o[13], o[14], o[15], o[16], o[17], o[18], o[19], o[20]),
                                                  (o[21], o[22], o[23], o[24], o[25], o[26], o[27], o[28], o[29]), G,
                                                  (link, L2, mode, home0, slider0), act_tol[0], rank_rtol)
                closed = (st == 0) | (st == 2)
                W[_OFF * L + s] = W[_OFF * L + s] if closed else 1.0
                W[(_Q0 + i_c) * L + s] = value if closed else np.nan
                W[(_J + 3 * i_c) * L + s] = r0 if closed else np.nan
                W[(_J + 3 * i_c + 1) * L + s] = r1 if closed else np.nan
                W[(_J + 3 * i_c + 2) * L + s] = r2 if closed else np.nan
        for i in range(k):  # the distance legs: legs_T (d = r + R A - B, q = |d|, w = d / q), inverse_jacobian_T
            if use[i] >= 0:
                continue
            A0, A1, A2 = dist_A[-1 - use[i], 0], dist_A[-1 - use[i], 1], dist_A[-1 - use[i], 2]
            B0, B1, B2 = dist_B[-1 - use[i], 0], dist_B[-1 - use[i], 1], dist_B[-1 - use[i], 2]
            for s in range(L):
                o = _lane_o(W, s)
                a0 = A0 * o[3] + A1 * o[4] + A2 * o[5]
                a1 = A0 * o[6] + A1 * o[7] + A2 * o[8]
                a2 = A0 * o[9] + A1 * o[10] + A2 * o[11]
                d0, d1, d2 = o[0] + a0 - B0, o[1] + a1 - B1, o[2] + a2 - B2
                qi = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
                w0, w1, w2 = d0 / qi, d1 / qi, d2 / qi
                x0, x1, x2 = a1 * w2 - a2 * w1, a2 * w0 - a0 * w2, a0 * w1 - a1 * w0  # a x w
                W[(_Q0 + i) * L + s] = qi
                W[(_J + 3 * i) * L + s] = _distance_entry(w0, w1, w2, x0, x1, x2, o[12], o[21], o[15], o[24], o[18], o[27])
                W[(_J + 3 * i + 1) * L + s] = _distance_entry(w0, w1, w2, x0, x1, x2, o[13], o[22], o[16], o[25], o[19], o[28])
                W[(_J + 3 * i + 2) * L + s] = _distance_entry(w0, w1, w2, x0, x1, x2, o[14], o[23], o[17], o[26], o[20], o[29])
        going = 0
        for s in range(L):  # the residual and the decision (straight line)
            act = W[_ACT * L + s] != 0.0
            rest = W[_REST * L + s] != 0.0  # a non-finite p rests: the motion's first residual is non-finite
            live = act & (not rest)
            W[_FB * L + s] = 1.0 if act & rest else W[_FB * L + s]
            e0, e1, e2 = W[_Q0 * L + s] - W[_T0 * L + s], W[_Q1 * L + s] - W[_T1 * L + s], W[_Q2 * L + s] - W[_T2 * L + s]
            res_max = max(abs(e0), abs(e1), abs(e2))
            if math.isnan(e0) | math.isnan(e1) | math.isnan(e2):  # NaN propagates, as np.max
                res_max = np.nan
            decided = 1.0
            finite = math.isfinite(res_max)
            if not finite:
                decided = 3.0
            off = W[_OFF * L + s] != 0.0
            halvings = W[_HALV * L + s]
            it = W[_ITER * L + s]
            back = off & (halvings < max_halvings) & (it > 0.0)
            if off & (not back):
                decided = 4.0
            if back:
                decided = 1.0
            if finite & (res_max > W[_BOUND * L + s]):
                decided = 4.0
            if res_max <= tol:
                decided = 0.0
            if W[_IMP * L + s] != 0.0:
                decided = 5.0
            halve = live & back  # half the last step back
            for j in range(3):
                last = W[(_L0 + j) * L + s] * 0.5 if halve else W[(_L0 + j) * L + s]
                W[(_L0 + j) * L + s] = last
                W[(_P0 + j) * L + s] = W[(_P0 + j) * L + s] - last if halve else W[(_P0 + j) * L + s]
            W[_HALV * L + s] = halvings + 1.0 if halve else halvings
            W[_RES * L + s] = res_max if live else W[_RES * L + s]
            W[_IT * L + s] = it if live else W[_IT * L + s]
            W[_ST * L + s] = decided if live else W[_ST * L + s]
            go = live & (decided == 1.0) & (it != max_iter)
            W[_ITER * L + s] = it + 1.0 if go else it
            W[_ACT * L + s] = 1.0 if go else 0.0
            W[_BACK * L + s] = 1.0 if back else 0.0
            W[_E0 * L + s], W[_E1 * L + s], W[_E2 * L + s] = e0, e1, e2
            going += 1 if go else 0
        if going == 0:
            continue
        for s in range(L):  # J_b^-1 by the adjugate (core.linalg) and the step (straight line)
            act = W[_ACT * L + s] != 0.0
            held = W[_BACK * L + s] != 0.0  # a backtracked iterate: J = I, residual 0 (a zero step)
            a, b, c = W[_J * L + s], W[(_J + 1) * L + s], W[(_J + 2) * L + s]
            d, e, f = W[(_J + 3) * L + s], W[(_J + 4) * L + s], W[(_J + 5) * L + s]
            g, h, i_ = W[(_J + 6) * L + s], W[(_J + 7) * L + s], W[(_J + 8) * L + s]
            e0, e1, e2 = W[_E0 * L + s], W[_E1 * L + s], W[_E2 * L + s]
            if held:
                a, b, c, d, e, f, g, h, i_ = 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0
                e0, e1, e2 = 0.0, 0.0, 0.0
            had, det, a00, a01, a02, a10, a11, a12, a20, a21, a22 = adjugate3(a, b, c, d, e, f, g, h, i_)
            s0 = -((a00 / det) * e0 + (a01 / det) * e1 + (a02 / det) * e2)
            s1 = -((a10 / det) * e0 + (a11 / det) * e1 + (a12 / det) * e2)
            s2 = -((a20 / det) * e0 + (a21 / det) * e1 + (a22 / det) * e2)
            ok = (abs(det) > rtol * had) & math.isfinite(s0) & math.isfinite(s1) & math.isfinite(s2)
            step = act & ok
            keep = step & (not held)
            W[_ST * L + s] = 2.0 if act & (not ok) else W[_ST * L + s]
            W[_P0 * L + s] = W[_P0 * L + s] + s0 if step else W[_P0 * L + s]
            W[_P1 * L + s] = W[_P1 * L + s] + s1 if step else W[_P1 * L + s]
            W[_P2 * L + s] = W[_P2 * L + s] + s2 if step else W[_P2 * L + s]
            W[_L0 * L + s] = s0 if keep else W[_L0 * L + s]
            W[_L1 * L + s] = s1 if keep else W[_L1 * L + s]
            W[_L2 * L + s] = s2 if keep else W[_L2 * L + s]
            W[_ACT * L + s] = 1.0 if step else 0.0


@njit(inline="always", error_model="numpy")
def _prs3_load(W, s, j, P, target, size, absolute, factor, use):
    """Solve j of :func:`newton_prs3` into lane s of W: its start, targets, divergence bound factor (size +
    max_i t_i) (|t_i| when absolute: forward.divergence_bound), impossible where a distance leg's length is
    <= 0 (or NaN), status max_iterations, residual inf, no halvings, iteration 0, active."""
    L = PRS3_LANES
    big, impossible = 0.0, False
    for i in range(use.shape[0]):
        v = abs(target[j, i]) if absolute else target[j, i]
        if v > big or math.isnan(v):  # np.max(..., initial=0.0): NaN propagates
            big = v
        if use[i] < 0 and not target[j, i] > 0.0:  # ~(target[distance] > 0).all()
            impossible = True
    W[_BOUND * L + s] = factor * (size + big)
    W[_IMP * L + s] = 1.0 if impossible else 0.0
    W[_T0 * L + s], W[_T1 * L + s], W[_T2 * L + s] = target[j, 0], target[j, 1], target[j, 2]
    W[_P0 * L + s], W[_P1 * L + s], W[_P2 * L + s] = P[j, 0], P[j, 1], P[j, 2]
    W[_ST * L + s], W[_IT * L + s], W[_RES * L + s], W[_FB * L + s] = 1.0, 0.0, np.inf, 0.0
    W[_HALV * L + s], W[_L0 * L + s], W[_L1 * L + s], W[_L2 * L + s] = 0.0, 0.0, 0.0, 0.0
    W[_ITER * L + s], W[_IDX * L + s], W[_ACT * L + s] = 0.0, float(j), 1.0


@njit(cache=True, parallel=True, error_model="numpy")
def newton_prs3(P, target, size, absolute, factor, tol, max_iter, max_halvings, motion, ref, tb, length, steps, rtol, chain_geo,
                chain_sc, act_tol, rank_rtol, use, dist_A, dist_B):
    """Compiled FK of a model on the 3-PRS derived motion (p = (z, alpha, beta); the 3-PRS-UPS family): the
    outer Newton of forward._newton_T (general branch, square) with the motion's hinge-plane Newton
    (:func:`motion_prs3_pose`), the sliders' closed form and the distance legs per pose, pose-first, in
    lockstep over :data:`PRS3_LANES` lanes, chunks of :data:`PRS3_CHUNK` solves streaming through them
    (:func:`_prs3_lockstep`).

    P (N, 3) starts, overwritten; target (N, 3) [m]; size [m], absolute, factor: each solve's divergence bound
    factor (size + max_j t_j) (|t_j| when absolute), as forward.divergence_bound, and a distance leg's
    length <= 0 makes it impossible, as forward._newton_prs3_T did (computed here: two strided reductions
    over the batch were serial beside the parallel kernel); tol [m], max_iter, max_halvings (forward.MAX_HALVINGS) of the outer Newton; motion
    (4, 3, 3) the constraining legs' base, hinge, platform, rail rows; ref (3,) the dependent coordinates'
    reference; tb (3,) t_l . B_l; length (3,) their links; steps the motion's Newton steps; rtol the
    singularity threshold; chain_geo (C, 4, 3), chain_sc (C, 6) every chain leg's slider geometry
    (:func:`redkin.kernels.rail_link.rail_link_actuation_pose`); act_tol (4,): the sliders' hinge-plane tol, the motion's tol,
    step_tol, y_max; rank_rtol; use (3,) the legs solved for (distinct: chain index, or -1 - distance index);
    dist_A, dist_B (D, 3) the distance legs. Returns status (N,) int8, iterations (N,) int32, residual (N,)
    [m], fallback (N,) bool (to be solved by the NumPy path: the motion's Newton did not settle).
    """
    N = P.shape[0]
    C = PRS3_CHUNK
    status = np.empty(N, np.int8)
    iterations = np.empty(N, np.int32)
    residual = np.empty(N)
    fallback = np.empty(N, np.bool_)
    for b in prange((N + C - 1) // C):
        W = np.empty(PRS3_ROWS * PRS3_LANES)
        _prs3_lockstep(W, b * C, min(N, (b + 1) * C), P, target, size, absolute, factor, status, iterations, residual, fallback,
                       motion, length, tb, ref, tol, max_iter, max_halvings, steps, rtol, chain_geo, chain_sc, act_tol, rank_rtol, use,
                       dist_A, dist_B)
    return status, iterations, residual, fallback
