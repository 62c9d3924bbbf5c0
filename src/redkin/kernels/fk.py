"""Compiled batched Newton forward kinematics of distance-leg models, and the fused Monte Carlo solve.

The NumPy reference is :func:`redkin.analysis.forward._newton_T` (Eqs. 7-14, the square Newton of Eq. 20 and
Gauss-Newton on the normal equations for k > n legs) and :func:`redkin.analysis.monte_carlo.perturbed_tcp_solves`
(Algorithm 1, lines 6-9). These entry points run the same per-pose algorithm (same start, tolerances,
iteration bound, decision order and FK_STATUS codes), one pose per iteration (or one lane of a
lockstep pass) of a ``prange`` loop over blocks of poses with per-block scratch (no per-pose allocation,
no BLAS call, no temporaries the size of the batch). They know no model: geometry and the parameterisation
code come in as arrays and integers (``compiled_fk_plan`` of the analysis layer builds them from a model).

The per-pose Newton of any case, its bit-for-bit rules and the parameterisation codes are in
:mod:`redkin.kernels.fk_newton`; the paper family's square case (z-beta-gamma, three legs) runs the
scalar and lockstep Newton of :mod:`redkin.kernels.fk_zbg`, and the fused Monte Carlo runs its draws
through the same lockstep.

Calls between the compiled functions pass counters and flags as ``np.int64(...)`` / ``np.bool_(...)``:
numba compiles a callee once per argument type, and a bare constant is typed as a literal of its value,
which would compile the callee again for each value passed.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from .fk_newton import CONVERGED, frames, newton_one
from .fk_zbg import LANES, ROWS, newton_zbg3, newton_zbg3_shared, perturbed_zbg3_block, zbg3_fk_lanes, zbg3_start, zbg_errors

#: Solves per block of a prange loop (each block allocates its scratch once).
BLOCK = 256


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
        big = 0.0  # np.max(target, initial=0.0) of kinematics.divergence_bound (of |target| when absolute)
        for j in range(k):
            v = abs(target[s, j]) if absolute else target[s, j]
            if v > big or math.isnan(v):
                big = v
        bound = factor * (size + big)
        if zbg3:
            st, it, rs, P[s, 0], P[s, 1], P[s, 2] = newton_zbg3(A, B, target[s, 0], target[s, 1], target[s, 2], P[s, 0], P[s, 1], P[s, 2],
                                                             tol, max_iter, bound, impossible[s], rtol, np.int64(0))
        else:
            st, it, rs = newton_one(code, A, B, zr, zw, target[s], P[s], tol, max_iter, fit, bound, impossible[s], rtol,
                                     r, R, Jr, Jw, a, w, q, res, J, M, g, step, work)
        status[s], iterations[s], residual[s] = st, it, rs


@njit(cache=True, parallel=True, error_model="numpy")
def newton_distance(code, A, B, zr, zw, target, P, tol, max_iter, fit, size, absolute, factor, impossible, rtol):
    """Batched Newton FK of distance legs, pose-first.

    code : parameterisation (:data:`redkin.kernels.fk_newton.FRAMES`); A, B (k, 3) [m] the legs' platform
    (platform frame) and base points in the caller's order; zr, zw (3, n) bool structural zeros of J_r, J_w; target (N, k) [m];
    P (N, n) start poses, overwritten with the solutions; tol [m]; max_iter; fit (least-squares
    stationary point counts as converged); size [m], absolute, factor: the divergence bound of each solve,
    factor (size + max_j t_j) over its targets t (|t_j| when absolute), as kinematics.divergence_bound
    (kinematics.divergence_size; computed here: a strided reduction over the batch cost 15 % of a call); impossible (N,) bool
    (a length <= 0); rtol the singularity threshold. Returns status (N,) int8, iterations (N,) int32,
    residual (N,) [m] max_i |q_i(p) - q_i| at the returned pose.
    """
    N = P.shape[0]
    status = np.empty(N, np.int8)
    iterations = np.empty(N, np.int32)
    residual = np.empty(N)
    if code == 0 and A.shape[0] == 3 and P.shape[1] == 3:  # the paper family's case: lockstep over LANES poses
        for b in prange((N + LANES - 1) // LANES):
            W = np.empty(ROWS * LANES)
            zbg3_fk_lanes(b * LANES, min(N, (b + 1) * LANES), A, B, target, P, tol, max_iter, size, absolute, factor,
                           impossible, rtol, status, iterations, residual, W)
        return status, iterations, residual
    blocks = (N + BLOCK - 1) // BLOCK
    for b in prange(blocks):
        _newton_block(b * BLOCK, min(N, (b + 1) * BLOCK), code, A, B, zr, zw, target, P, tol, max_iter, fit, size, absolute,
                      factor, impossible, rtol, status, iterations, residual)
    return status, iterations, residual


@njit(cache=True, error_model="numpy")
def _rotation_vector(M, out):
    """simulation.rotation_vector of one rotation M (3, 3) into out (3,) [rad]."""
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
        frames(code, poses[i], r, R0, Jr, Jw)
        for x in range(3):
            for y in range(3):
                Q[3 * x + y] = R0[x, y]
        worst = 0.0
        if zbg3:
            start = zbg3_start(A, B, poses[i, 0], poses[i, 1], poses[i, 2], rtol)
        else:
            start = (0.0, 0.0, 0.0, True, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        for d in range(D):
            impossible = np.bool_(False)  # not a literal: one compiled callee (see module docstring)
            big = 0.0  # np.max(target, initial=0.0) of kinematics.divergence_bound (of |target| when absolute)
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
                st, _, chk, p[0], p[1], p[2] = newton_zbg3_shared(A, B, target[0], target[1], target[2], p[0], p[1], p[2], tol,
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
                e[i, d, 0], e[i, d, 1], e[i, d, 2], rot[i, d, 0], rot[i, d, 1], rot[i, d, 2] = zbg_errors(
                    p[0], p[1], p[2], tool, tcp_nom[i], Q)
                continue
            else:
                st, _, chk = newton_one(code, A, B, zr, zw, target, p, tol, max_iter, fit, bound, impossible, rtol,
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


@njit(cache=True, parallel=True, error_model="numpy")
def perturbed_solves(code, A, B, zr, zw, tool, poses, q_nom, tcp_nom, dq, tol, max_iter, fit, size, absolute, factor, rtol,
                     status, accepted, e, rot, check):
    """Exact FK of perturbed lengths (simulation.perturbed_tcp_solves, Algorithm 1 lines 6-9), fused.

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
            perturbed_zbg3_block(b * per, min(N, (b + 1) * per), A, B, tool, poses, q_nom, tcp_nom, dq, tol, max_iter, size,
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
    from .backend import set_numba_threads, threads

    set_numba_threads(1 if work is not None and work < PARALLEL_MIN else threads())


@njit(cache=True, parallel=True, error_model="numpy")
def rms_over_draws(e):
    """simulation._rms(e, axis=1) of e (N, D, 3): (N, 4) rms of e_x, e_y, e_z and |e| over the finite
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
