"""Compiled full-output LFNI for n >= 4 (the 6-DOF models): E(S), EX/EY/EZ, LFNI, arg-min, reason
bits (paper Eqs. 24-26, 34; Sec. 4.1), and the distance legs' rows of a derived motion (Eqs. 7-9, 14).

:func:`counterpart_indices_T` is one pass over the poses (``prange``, no pose chunks that would keep a
call on one thread): per pose and counterpart S, J_be(S)^-1 by Gauss-Jordan elimination with partial
pivoting (n = 6 written out in registers, :mod:`redkin.kernels.gauss_jordan6`), G = J_t J_be^-1 Theta_S
(Eq. 25), its row norms and E(S) (Eq. 26), then the first minimiser as ``indices.indices_from_T``. The
elimination performs, entry by entry, the operations of :func:`redkin.kernels.lfni.counterpart_errors_T`
(whose elimination the GFNI kernels share) in their order; it only leaves out the updates of entries
known to be exact zeros or ones (the eliminated columns, the identity columns not yet reached), which
change no value, at most the sign of a zero that E(S) squares away: E, EX/EY/EZ are equal bit for bit
(tests/test_kernels_general.py), and so is the NumPy reference ``general_indices.counterpart_errors_gj_T``,
which performs the same elimination on arrays.

:func:`distance_legs_T` is the distance-leg block of ``kinematics.general_state_T`` (``legs_T``,
``inverse_jacobian_T`` without structural zeros) from a = R A as the caller computed it (BLAS's tensordot).

Layout: pose-last inputs, pose-first E (N, s) and E_dir (N, s, 3) as LocalIndices holds them;
``fastmath`` off; ``cache=True``; ``nogil`` (the caller runs blocks of poses on threads of its own, each
block's NumPy state beside another's kernel); nothing compiles at import.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from .gauss_jordan6 import gauss_jordan6
from .lfni import close_pose

INF = np.inf
#: Poses per parallel work item (scratch arrays are allocated once per block).
BLOCK = 256


@njit(inline="always", error_model="numpy")
def _gauss_jordan(Jp, legs, u, n, A, orig, inv, rtol):
    """inv (n, n) = J_be(S)^-1 for the subset ``legs[u]`` of the pose's rows Jp (m, n) by Gauss-Jordan
    elimination with partial pivoting, in place in the scratch A (n, n) (orig (n,) int scratch). False
    where singular: a zero pivot, |det| <= rtol prod_i |row_i| (Hadamard's bound), or a non-finite entry.
    For n = 6 :func:`redkin.kernels.gauss_jordan6.gauss_jordan6` performs the same operations written out.

    Each entry of the inverse sees the operations of ``kernels.lfni._inverse_small`` on the augmented
    [J_be | I] in their order. Left out are the updates of the eliminated columns (exact 0 and 1) and of
    the identity columns whose row has not been a pivot row yet (x - f * 0): they change no value, at
    most the sign of a zero. So the identity column of the step's pivot row enters at that step, in the
    slot of the column just eliminated (n live entries per row instead of 2n, regular loops).
    """
    hadamard = 1.0
    for i in range(n):
        ss = 0.0
        row = legs[u, i]
        for j in range(n):
            x = Jp[row, j]
            if not math.isfinite(x):
                return False
            A[i, j] = x
            ss += x * x
        hadamard *= math.sqrt(ss)
        orig[i] = i
    det = 1.0
    for col in range(n):
        piv, best = col, abs(A[col, col])
        for i in range(col + 1, n):
            x = abs(A[i, col])
            better = x > best
            piv = i if better else piv
            best = x if better else best
        if not (best > 0.0):
            return False
        if piv != col:
            det = -det
            for j in range(n):
                A[col, j], A[piv, j] = A[piv, j], A[col, j]
            orig[col], orig[piv] = orig[piv], orig[col]
        pv = A[col, col]
        det *= pv
        for j in range(col):  # identity columns already entered
            A[col, j] /= pv
        for j in range(col + 1, n):  # the columns still to eliminate
            A[col, j] /= pv
        A[col, col] = 1.0 / pv  # the pivot row's identity column enters: 1 / pv
        for i in range(n):
            if i != col:
                f_ = A[i, col]
                if f_ != 0.0:
                    for j in range(col):
                        A[i, j] -= f_ * A[col, j]
                    for j in range(col + 1, n):
                        A[i, j] -= f_ * A[col, j]
                    A[i, col] = 0.0 - f_ * A[col, col]  # its identity entry 0 - f / pv
    if not (abs(det) > rtol * hadamard):
        return False
    for k in range(n):  # column k holds the identity column orig[k]
        for i in range(n):
            inv[i, orig[k]] = A[i, k]
    return True


@njit(inline="always", error_model="numpy")
def _row_norm2(Jt, inv, theta, legs, u, n, k):
    """||Lambda_k G(S)||^2 = sum_c (sum_b J_t[k, b] (J_be^-1)[b, c] theta[S_c])^2 (Sec. 4.1), the reference's order."""
    acc = 0.0
    for c in range(n):
        g = Jt[k, 0] * inv[0, c]
        for b in range(1, n):
            g += Jt[k, b] * inv[b, c]
        g = g * theta[legs[u, c]]
        acc += g * g
    return acc


@njit(cache=True, parallel=True, nogil=True, error_model="numpy")
def counterpart_indices_T(J_b, J_t, theta, legs, rtol, code_in, E, E_dir, lfni, argmin, code):
    """E (N, s), EX/EY/EZ (N, s, 3), LFNI (N,), argmin (N,) int64 and reason bits (N,) int8 for any n,
    written into the arrays given (views of the caller's full batch: no copy).

    J_b (m, n, N); J_t (3, n, N); theta (m,); legs (s, n) int64 subsets; rtol the singularity
    tolerance; code_in (N,) int8 the reason bits known before the counterparts (stroke 1, joint limit 4,
    closure 8). E(S) = ||J_t J_be(S)^-1 Theta_S||_F (Eqs. 25-26), +inf where J_be(S) is singular or
    not finite; bit 2 where every E(S) is +inf; LFNI the first minimum (NaN never), +inf and argmin -1
    where the code is not 0 or no E(S) is finite (``indices.indices_from_T``).
    """
    m, n, N = J_b.shape[0], J_b.shape[1], J_b.shape[2]
    s = legs.shape[0]
    for blk in prange((N + BLOCK - 1) // BLOCK):  # scratch once per block of poses
        Jp = np.empty((m, n))
        Jt = np.empty((3, n))
        A = np.empty((n, n))
        inv = np.empty((n, n))
        orig = np.empty(n, np.int64)
        for p in range(blk * BLOCK, min(N, (blk + 1) * BLOCK)):
            for i in range(m):
                for j in range(n):
                    Jp[i, j] = J_b[i, j, p]
            for k in range(3):
                for j in range(n):
                    Jt[k, j] = J_t[k, j, p]
            best, arg, all_inf = INF, 0, True
            for u in range(s):
                if n == 6:  # the 6-DOF models: the same operations written out, in registers
                    regular = gauss_jordan6(Jp, legs, u, rtol, inv)
                else:
                    regular = _gauss_jordan(Jp, legs, u, n, A, orig, inv, rtol)
                if not regular:
                    E[p, u] = INF
                    E_dir[p, u, 0], E_dir[p, u, 1], E_dir[p, u, 2] = INF, INF, INF
                    continue
                if n == 6:
                    e0 = _row_norm2(Jt, inv, theta, legs, u, 6, 0)
                    e1 = _row_norm2(Jt, inv, theta, legs, u, 6, 1)
                    e2 = _row_norm2(Jt, inv, theta, legs, u, 6, 2)
                else:
                    e0 = _row_norm2(Jt, inv, theta, legs, u, n, 0)
                    e1 = _row_norm2(Jt, inv, theta, legs, u, n, 1)
                    e2 = _row_norm2(Jt, inv, theta, legs, u, n, 2)
                Eu = math.sqrt(e0 + e1 + e2)
                E[p, u] = Eu
                E_dir[p, u, 0] = math.sqrt(e0)
                E_dir[p, u, 1] = math.sqrt(e1)
                E_dir[p, u, 2] = math.sqrt(e2)
                if Eu != INF:  # isinf(E).all() of the reference: a NaN is not +inf
                    all_inf = False
                if Eu < best:  # the first minimiser; NaN never
                    best, arg = Eu, u
            close_pose(p, code_in[p], all_inf, best, arg, code, lfni, argmin)


@njit(cache=True, parallel=True, nogil=True, error_model="numpy")
def distance_legs_T(r, a, B, J_r, J_w):
    """q (k, N) [m], w (k, 3, N) and J_b rows (k, n, N) of k distance legs from r (3, N), a = R A (k, 3, N)
    [m], B (k, 3) [m], J_r, J_w (3, n, N): d = r + a - B, q = |d|, w = d / q (Eqs. 7-9), the row
    w^T J_r + (a x w)^T J_w (Eq. 14), each in the order of ``kinematics.legs_T`` and
    ``inverse_jacobian_T`` without structural zeros (bit for bit). Poses innermost (runs, SIMD)."""
    k, n, N = a.shape[0], J_r.shape[1], r.shape[1]
    q = np.empty((k, N))
    w = np.empty((k, 3, N))
    J_b = np.empty((k, n, N))
    for blk in prange((N + BLOCK - 1) // BLOCK):
        lo, hi = blk * BLOCK, min(N, (blk + 1) * BLOCK)
        for i in range(k):
            b0, b1, b2 = B[i, 0], B[i, 1], B[i, 2]
            for p in range(lo, hi):
                d0, d1, d2 = r[0, p] + a[i, 0, p] - b0, r[1, p] + a[i, 1, p] - b1, r[2, p] + a[i, 2, p] - b2
                qi = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
                q[i, p] = qi
                w[i, 0, p], w[i, 1, p], w[i, 2, p] = d0 / qi, d1 / qi, d2 / qi  # IEEE: +-inf or NaN at q = 0, as NumPy
            for j in range(n):
                for p in range(lo, hi):
                    a0, a1, a2 = a[i, 0, p], a[i, 1, p], a[i, 2, p]
                    w0, w1, w2 = w[i, 0, p], w[i, 1, p], w[i, 2, p]
                    c0, c1, c2 = a1 * w2 - a2 * w1, a2 * w0 - a0 * w2, a0 * w1 - a1 * w0  # a x w
                    v = 0.0  # inverse_jacobian_T's accumulation: k = 0, 1, 2, J_r then J_w
                    v += w0 * J_r[0, j, p]
                    v += c0 * J_w[0, j, p]
                    v += w1 * J_r[1, j, p]
                    v += c1 * J_w[1, j, p]
                    v += w2 * J_r[2, j, p]
                    v += c2 * J_w[2, j, p]
                    J_b[i, j, p] = v
    return q, w, J_b
