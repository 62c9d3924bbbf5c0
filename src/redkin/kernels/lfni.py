"""Compiled kinematic state and E(S) / LFNI kernels (paper Eqs. 7-16, 24-26, 34; Sec. 4.1).

Every kernel is a one-to-one port of the NumPy reference (``kinematics.kinematic_state_T``,
``indices._counterpart_errors_n3_T``, ``indices.tcp_error_gains_T``), the same operations in the
same order, so the full outputs are equal bit for bit (tests/test_kernels_lfni.py). Exceptions,
each tested to the tolerance named:

* n >= 4: J_be(S)^-1 by Gauss-Jordan elimination with partial pivoting, which the full-output reference
  (``general_indices.counterpart_errors_gj_T``) performs on arrays (bit for bit, the value-only
  :func:`lfni_value_T` too); ``tcp_error_gains_T`` calls LAPACK's ``np.linalg.inv``: 1e-12 relative.
* the value-only LFNI (:func:`lfni_value_n3_T`, the fused :func:`distance_lfni_T`) is exact by
  default (the same operations: the GFNI and the design search give the reference's numbers);
  ``exact=False`` is the lean form, min_S of E(S)^2 = sum (J_t adj)^2 / det^2 with one square
  root per pose and one division per leg, the singularity test squared: 1e-14 relative (a subset
  whose |det| lies within rounding of the threshold may be judged differently).

The z-beta-gamma family (the paper's A and B and their design family) runs the vectorised kernels
of :mod:`redkin.kernels.lfni_zbg` instead, which hold the same equalities.

Layout: pose-last (N last) as in :mod:`redkin.core`; parallel over poses (``prange``);
``fastmath`` off; ``cache=True`` (numba's on-disk cache, ``$NUMBA_CACHE_DIR``). Numba compiles a
kernel at its first call, for the argument types of that call: importing this module compiles
nothing. Arrays are float64; subsets and their pair tables int64.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from .small3 import adjugate3, leg_row_entry

INF = np.inf
#: Poses per parallel work item (scratch arrays are allocated once per block).
BLOCK = 256

# ---------------------------------------------------------------- kinematic state (distance legs)


@njit(cache=True, parallel=True, error_model="numpy")
def distance_state_T(r, R, J_r, J_w, A, B, tool, zr, zw):
    """a_i = R A_i, q_i, w_i (Eqs. 7-9), J_b (Eq. 14), t = R tool, J_t (Eq. 16), pose-last.

    r (3, N) [m]; R (3, 3, N); J_r, J_w (3, n, N); A, B (m, 3, N) [m] (a broadcast view of one
    model's (m, 3, 1) serves: stride 0 along N); tool (3,) [m]; zr, zw (3, n) bool structural zeros of J_r, J_w (skipped as the
    reference does). Returns a, w (m, 3, N), q (m, N), J_b (m, n, N), t (3, N), J_t (3, n, N).
    """
    m, n, N = A.shape[0], J_r.shape[1], r.shape[1]
    a = np.empty((m, 3, N))
    w = np.empty((m, 3, N))
    q = np.empty((m, N))
    J_b = np.empty((m, n, N))
    t = np.empty((3, N))
    J_t = np.empty((3, n, N))
    for p in prange(N):
        for i in range(m):
            a0 = R[0, 0, p] * A[i, 0, p] + R[0, 1, p] * A[i, 1, p] + R[0, 2, p] * A[i, 2, p]
            a1 = R[1, 0, p] * A[i, 0, p] + R[1, 1, p] * A[i, 1, p] + R[1, 2, p] * A[i, 2, p]
            a2 = R[2, 0, p] * A[i, 0, p] + R[2, 1, p] * A[i, 1, p] + R[2, 2, p] * A[i, 2, p]
            a[i, 0, p], a[i, 1, p], a[i, 2, p] = a0, a1, a2
            d0, d1, d2 = r[0, p] + a0 - B[i, 0, p], r[1, p] + a1 - B[i, 1, p], r[2, p] + a2 - B[i, 2, p]
            qi = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
            q[i, p] = qi
            w0, w1, w2 = _divide(d0, qi), _divide(d1, qi), _divide(d2, qi)
            w[i, 0, p], w[i, 1, p], w[i, 2, p] = w0, w1, w2
            c0, c1, c2 = a1 * w2 - a2 * w1, a2 * w0 - a0 * w2, a0 * w1 - a1 * w0  # a_i x w_i
            for j in range(n):  # Eq. (14), entry by entry in the reference's order
                J_b[i, j, p] = leg_row_entry(zr, zw, j, w0, w1, w2, c0, c1, c2, J_r[0, j, p], J_r[1, j, p], J_r[2, j, p],
                                             J_w[0, j, p], J_w[1, j, p], J_w[2, j, p])
        t0 = tool[0] * R[0, 0, p] + tool[1] * R[0, 1, p] + tool[2] * R[0, 2, p]
        t1 = tool[0] * R[1, 0, p] + tool[1] * R[1, 1, p] + tool[2] * R[1, 2, p]
        t2 = tool[0] * R[2, 0, p] + tool[1] * R[2, 1, p] + tool[2] * R[2, 2, p]
        t[0, p], t[1, p], t[2, p] = t0, t1, t2
        for j in range(n):  # J_t = J_r + (J_w e_j) x t, Eq. (16)
            x, y, z = J_w[0, j, p], J_w[1, j, p], J_w[2, j, p]
            J_t[0, j, p] = J_r[0, j, p] + (y * t2 - z * t1)
            J_t[1, j, p] = J_r[1, j, p] + (z * t0 - x * t2)
            J_t[2, j, p] = J_r[2, j, p] + (x * t1 - y * t0)
    return a, w, q, J_b, t, J_t


@njit(inline="always", error_model="numpy")
def _divide(x, y):
    """x / y as NumPy's errstate-silenced division: +-inf or NaN for y = 0."""
    if y == 0.0:
        if x == 0.0 or x != x:
            return np.nan
        return INF if x > 0.0 else -INF
    return x / y


# ---------------------------------------------------------------- E(S), EX/EY/EZ (full output)


@njit(cache=True, parallel=True, error_model="numpy")
def counterpart_errors_n3_T(J_b, J_t, w2, unweighted, pairs, columns, legs, rtol):
    """E (s, N) and EX, EY, EZ (s, 3, N) for n = 3 from the adjugate (``indices._counterpart_errors_n3_T``).

    J_b (m, 3, N); J_t (3, 3, N); w2 (s, 3) theta^2 of each adjugate column's leg; pairs (P, 2)
    leg pairs; columns (s, 3) the pair of each adjugate column (jk, ik, ij); legs (s, 3) the subsets.
    J_be^-1 = [r_j x r_k, r_k x r_i, r_i x r_j] / det; EX^2 = sum_c theta_c^2 (J_t col_c)_x^2 / det^2.
    +inf where singular (|det| <= rtol prod |r|, or NaN).
    """
    m, N = J_b.shape[0], J_b.shape[2]
    P, s = pairs.shape[0], legs.shape[0]
    E = np.empty((s, N))
    E_dir = np.empty((s, 3, N))
    for blk in prange((N + BLOCK - 1) // BLOCK):  # scratch once per block of poses
        X = np.empty((P, 3))
        Y = np.empty((P, 3))
        norms = np.empty(m)
        for p in range(blk * BLOCK, min(N, (blk + 1) * BLOCK)):
            for i in range(m):
                norms[i] = math.sqrt(J_b[i, 0, p] * J_b[i, 0, p] + J_b[i, 1, p] * J_b[i, 1, p] + J_b[i, 2, p] * J_b[i, 2, p])
            for c in range(P):
                i, j = pairs[c, 0], pairs[c, 1]
                a0, a1, a2 = J_b[i, 0, p], J_b[i, 1, p], J_b[i, 2, p]
                b0, b1, b2 = J_b[j, 0, p], J_b[j, 1, p], J_b[j, 2, p]
                x0, x1, x2 = a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0
                X[c, 0], X[c, 1], X[c, 2] = x0, x1, x2
                for k in range(3):
                    y = J_t[k, 0, p] * x0 + J_t[k, 1, p] * x1 + J_t[k, 2, p] * x2
                    Y[c, k] = y * y
            for u in range(s):
                c0, c1, c2 = columns[u, 0], columns[u, 1], columns[u, 2]
                li = legs[u, 0]
                det = J_b[li, 0, p] * X[c0, 0] + J_b[li, 1, p] * X[c0, 1] + J_b[li, 2, p] * X[c0, 2]
                hadamard = norms[legs[u, 0]] * norms[legs[u, 1]] * norms[legs[u, 2]]
                if not (abs(det) > rtol * hadamard):
                    E[u, p] = INF
                    for k in range(3):
                        E_dir[u, k, p] = INF
                    continue
                inv = 1.0 / abs(det)
                e0 = _column_sum(Y, c0, c1, c2, 0, w2, u, unweighted)
                e1 = _column_sum(Y, c0, c1, c2, 1, w2, u, unweighted)
                e2 = _column_sum(Y, c0, c1, c2, 2, w2, u, unweighted)
                E[u, p] = math.sqrt(e0 + e1 + e2) * inv
                E_dir[u, 0, p] = math.sqrt(e0) * inv
                E_dir[u, 1, p] = math.sqrt(e1) * inv
                E_dir[u, 2, p] = math.sqrt(e2) * inv
    return E, E_dir


@njit(inline="always", error_model="numpy")
def _column_sum(Y, c0, c1, c2, k, w2, u, unweighted):
    if unweighted:
        return Y[c0, k] + Y[c1, k] + Y[c2, k]
    return Y[c0, k] * w2[u, 0] + w2[u, 1] * Y[c1, k] + w2[u, 2] * Y[c2, k]


@njit(inline="always", error_model="numpy")
def _inverse_small(M, n, inv, rtol, W):
    """inv = M^-1 for n x n M (n <= 3 by the adjugate as ``core.linalg.inverse_or_singular_T``, else
    Gauss-Jordan with partial pivoting on the scratch W (n, 2n)); returns False where singular
    (|det| <= rtol prod |rows|)."""
    hadamard = 1.0
    for i in range(n):
        ss = 0.0
        for j in range(n):
            ss += M[i, j] * M[i, j]
        hadamard *= math.sqrt(ss)
    if n == 1:
        det = M[0, 0]
        if not (abs(det) > rtol * hadamard):
            return False
        inv[0, 0] = 1.0 / det
        return True
    if n == 2:
        a, b, c, d = M[0, 0], M[0, 1], M[1, 0], M[1, 1]
        det = a * d - b * c
        if not (abs(det) > rtol * hadamard):
            return False
        inv[0, 0], inv[0, 1], inv[1, 0], inv[1, 1] = d / det, -b / det, -c / det, a / det
        return True
    if n == 3:
        _, det, A00, A01, A02, A10, A11, A12, A20, A21, A22 = adjugate3(
            M[0, 0], M[0, 1], M[0, 2], M[1, 0], M[1, 1], M[1, 2], M[2, 0], M[2, 1], M[2, 2])
        if not (abs(det) > rtol * hadamard):
            return False
        inv[0, 0], inv[0, 1], inv[0, 2] = A00 / det, A01 / det, A02 / det
        inv[1, 0], inv[1, 1], inv[1, 2] = A10 / det, A11 / det, A12 / det
        inv[2, 0], inv[2, 1], inv[2, 2] = A20 / det, A21 / det, A22 / det
        return True
    for i in range(n):
        for j in range(n):
            W[i, j] = M[i, j]
            W[i, n + j] = 1.0 if i == j else 0.0
    det = 1.0
    for col in range(n):
        piv, best = col, abs(W[col, col])
        for i in range(col + 1, n):
            if abs(W[i, col]) > best:
                piv, best = i, abs(W[i, col])
        if not (best > 0.0):
            return False
        if piv != col:
            det = -det
            for j in range(2 * n):
                W[col, j], W[piv, j] = W[piv, j], W[col, j]
        pv = W[col, col]
        det *= pv
        for j in range(2 * n):
            W[col, j] /= pv
        for i in range(n):
            if i != col:
                f_ = W[i, col]
                if f_ != 0.0:
                    for j in range(2 * n):
                        W[i, j] -= f_ * W[col, j]
    if not (abs(det) > rtol * hadamard):
        return False
    for i in range(n):
        for j in range(n):
            inv[i, j] = W[i, n + j]
    return True


@njit(inline="always", error_model="numpy")
def _row_norm2(J_t, inv, theta, legs, u, n, p, k):
    """||Lambda_k G(S)||^2 = sum_c (sum_b J_t[k, b] inv[b, c] theta[S_c])^2, in the reference's order."""
    acc = 0.0
    for c in range(n):
        g = J_t[k, 0, p] * inv[0, c]
        for b in range(1, n):
            g += J_t[k, b, p] * inv[b, c]
        g = g * theta[legs[u, c]]
        acc += g * g
    return acc


@njit(cache=True, parallel=True, error_model="numpy")
def counterpart_errors_T(J_b, J_t, theta, legs, rtol):
    """E (s, N) and EX, EY, EZ (s, 3, N) for any n: G(S) = J_t J_be(S)^-1 Theta_S (Eq. 25),
    E(S) = ||G||_F (Eq. 26), row norms EX, EY, EZ (Sec. 4.1). J_b (m, n, N); J_t (3, n, N);
    theta (m,); legs (s, n). +inf where singular or not finite (``indices.tcp_error_gains_T``)."""
    n, N = J_b.shape[1], J_b.shape[2]
    s = legs.shape[0]
    E = np.empty((s, N))
    E_dir = np.empty((s, 3, N))
    for blk in prange((N + BLOCK - 1) // BLOCK):  # scratch once per block of poses
        M = np.empty((n, n))
        inv = np.empty((n, n))
        W = np.empty((n, 2 * n))
        for p in range(blk * BLOCK, min(N, (blk + 1) * BLOCK)):
            for u in range(s):
                finite = True
                for i in range(n):
                    for j in range(n):
                        M[i, j] = J_b[legs[u, i], j, p]
                        if not math.isfinite(M[i, j]):
                            finite = False
                regular = finite and _inverse_small(M, n, inv, rtol, W)
                if not regular:
                    E[u, p] = INF
                    for k in range(3):
                        E_dir[u, k, p] = INF
                    continue
                e0 = _row_norm2(J_t, inv, theta, legs, u, n, p, 0)
                e1 = _row_norm2(J_t, inv, theta, legs, u, n, p, 1)
                e2 = _row_norm2(J_t, inv, theta, legs, u, n, p, 2)
                E[u, p] = math.sqrt(e0 + e1 + e2)
                E_dir[u, 0, p] = math.sqrt(e0)
                E_dir[u, 1, p] = math.sqrt(e1)
                E_dir[u, 2, p] = math.sqrt(e2)
    return E, E_dir


# ---------------------------------------------------------------- value-only LFNI (exact and lean)


@njit(inline="always", error_model="numpy")
def _lfni_n3(J_b, J_t, p, m, w2, unweighted, pairs, columns, legs, rtol, X, Y, norms, exact):
    """min_S E(S) at pose p for n = 3, the pair cross products shared across subsets; +inf if none regular.

    exact : the reference's operations (E = sqrt(EX^2 + EY^2 + EZ^2) / |det| per subset, the
    singularity test on |det|): equal to the full output's minimum bit for bit. Otherwise lean:
    min of E^2 = sum / det^2 compared without a division per subset, one square root per pose,
    the test squared (1e-14 relative). X (P, 3), Y (P, 3), norms (m,) are scratch.
    """
    for i in range(m):
        ss = J_b[i, 0, p] * J_b[i, 0, p] + J_b[i, 1, p] * J_b[i, 1, p] + J_b[i, 2, p] * J_b[i, 2, p]
        norms[i] = math.sqrt(ss) if exact else ss
    for c in range(pairs.shape[0]):
        i, j = pairs[c, 0], pairs[c, 1]
        a0, a1, a2 = J_b[i, 0, p], J_b[i, 1, p], J_b[i, 2, p]
        b0, b1, b2 = J_b[j, 0, p], J_b[j, 1, p], J_b[j, 2, p]
        x0, x1, x2 = a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0
        X[c, 0], X[c, 1], X[c, 2] = x0, x1, x2
        for k in range(3):
            y = J_t[k, 0, p] * x0 + J_t[k, 1, p] * x1 + J_t[k, 2, p] * x2
            Y[c, k] = y * y
    best = INF
    for u in range(legs.shape[0]):
        c0, c1, c2 = columns[u, 0], columns[u, 1], columns[u, 2]
        li = legs[u, 0]
        det = J_b[li, 0, p] * X[c0, 0] + J_b[li, 1, p] * X[c0, 1] + J_b[li, 2, p] * X[c0, 2]
        volume = norms[legs[u, 0]] * norms[legs[u, 1]] * norms[legs[u, 2]]
        if exact:
            if not (abs(det) > rtol * volume):
                continue
            e0 = _column_sum(Y, c0, c1, c2, 0, w2, u, unweighted)
            e1 = _column_sum(Y, c0, c1, c2, 1, w2, u, unweighted)
            e2 = _column_sum(Y, c0, c1, c2, 2, w2, u, unweighted)
            E = math.sqrt(e0 + e1 + e2) * (1.0 / abs(det))
            if E < best:
                best = E
            continue
        det2 = det * det
        if not (det2 > rtol * rtol * volume):
            continue
        num = 0.0
        for k in range(3):
            if unweighted:
                num += Y[c0, k] + Y[c1, k] + Y[c2, k]
            else:
                num += w2[u, 0] * Y[c0, k] + w2[u, 1] * Y[c1, k] + w2[u, 2] * Y[c2, k]
        if num < best * det2:  # num / det2 < best without a division per subset
            best = num / det2
    if exact or not best < INF:
        return best
    return math.sqrt(best)


@njit(cache=True, parallel=True, error_model="numpy")
def lfni_value_n3_T(J_b, J_t, w2, unweighted, pairs, columns, legs, rtol, exact):
    """min_S E(S) (N,) for n = 3, value only (see :func:`_lfni_n3`); +inf where every subset is singular."""
    m, N = J_b.shape[0], J_b.shape[2]
    out = np.empty(N)
    for blk in prange((N + BLOCK - 1) // BLOCK):  # scratch once per block of poses
        X = np.empty((pairs.shape[0], 3))
        Y = np.empty((pairs.shape[0], 3))
        norms = np.empty(m)
        for p in range(blk * BLOCK, min(N, (blk + 1) * BLOCK)):
            out[p] = _lfni_n3(J_b, J_t, p, m, w2, unweighted, pairs, columns, legs, rtol, X, Y, norms, exact)
    return out


@njit(inline="always", error_model="numpy")
def _distance_value(r, R, J_r, J_w, A, B, d, lo, hi, base_cos, platform_cos, Jt, w2, unweighted, pairs, columns, legs,
                    rtol, exact, J_b, X, Y, norms):
    """LFNI of design d at one pose from its frames r (3,), R (3, 3), J_r, J_w (3, 3) and J_t (3, 3, 1):
    Eqs. (7)-(9), (14) and min_S E(S) (:func:`_lfni_n3`); +inf where unreachable. J_b (m, 3, 1), X, Y,
    norms: scratch."""
    m = A.shape[1]
    for i in range(m):
        a0 = R[0, 0] * A[d, i, 0] + R[0, 1] * A[d, i, 1] + R[0, 2] * A[d, i, 2]
        a1 = R[1, 0] * A[d, i, 0] + R[1, 1] * A[d, i, 1] + R[1, 2] * A[d, i, 2]
        a2 = R[2, 0] * A[d, i, 0] + R[2, 1] * A[d, i, 1] + R[2, 2] * A[d, i, 2]
        d0, d1, d2 = r[0] + a0 - B[d, i, 0], r[1] + a1 - B[d, i, 1], r[2] + a2 - B[d, i, 2]
        qi = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        if not (qi >= lo[i] and qi <= hi[i] and qi > 0.0):
            return INF
        if exact:
            w0, w1, w2_ = d0 / qi, d1 / qi, d2 / qi
        else:
            inv_q = 1.0 / qi
            w0, w1, w2_ = d0 * inv_q, d1 * inv_q, d2 * inv_q
        if base_cos[i] > -2.0 and not (w2_ >= base_cos[i]):
            return INF
        if platform_cos[i] > -2.0 and not (w0 * R[0, 2] + w1 * R[1, 2] + w2_ * R[2, 2] >= platform_cos[i]):
            return INF
        c0, c1, c2 = a1 * w2_ - a2 * w1, a2 * w0 - a0 * w2_, a0 * w1 - a1 * w0
        for j in range(3):  # Eq. (14) in the reference's order (a structural zero adds 0)
            J_b[i, j, 0] = w0 * J_r[0, j] + c0 * J_w[0, j] + w1 * J_r[1, j] + c1 * J_w[1, j] \
                + w2_ * J_r[2, j] + c2 * J_w[2, j]
    return _lfni_n3(J_b, Jt, 0, m, w2, unweighted, pairs, columns, legs, rtol, X, Y, norms, exact)


@njit(inline="always", error_model="numpy")
def _tool_jacobian(tool, R, J_r, J_w, Jt):
    """J_t = J_r + (J_w e_j) x t with t = R tool (Eq. 16), into Jt (3, 3, 1)."""
    t0 = tool[0] * R[0, 0] + tool[1] * R[0, 1] + tool[2] * R[0, 2]
    t1 = tool[0] * R[1, 0] + tool[1] * R[1, 1] + tool[2] * R[1, 2]
    t2 = tool[0] * R[2, 0] + tool[1] * R[2, 1] + tool[2] * R[2, 2]
    for j in range(3):
        x, y, z = J_w[0, j], J_w[1, j], J_w[2, j]
        Jt[0, j, 0] = J_r[0, j] + (y * t2 - z * t1)
        Jt[1, j, 0] = J_r[1, j] + (z * t0 - x * t2)
        Jt[2, j, 0] = J_r[2, j] + (x * t1 - y * t0)


@njit(inline="always", error_model="numpy")
def _copy_frames(r, R, J_r, J_w, p, fr, fR, fJr, fJw):
    """Column p of pose-last frames into the per-pose scratch fr (3,), fR, fJr, fJw (3, 3)."""
    for a in range(3):
        fr[a] = r[a, p]
        for b in range(3):
            fR[a, b] = R[a, b, p]
            fJr[a, b] = J_r[a, b, p]
            fJw[a, b] = J_w[a, b, p]


@njit(cache=True, parallel=True, error_model="numpy")
def distance_lfni_T(r, R, J_r, J_w, A, B, tool, lo, hi, base_cos, platform_cos, w2, unweighted, pairs, columns, legs,
                    rtol, exact):
    """LFNI (D, N) of distance-leg models with n = 3, fused from the frames: Eqs. (7)-(9), (14), (16)
    and min_S E(S) (:func:`_lfni_n3`), +inf where the pose is unreachable (a stroke q_i outside
    [lo_i, hi_i] or not > 0, a passive-joint cone exceeded, every subset singular).

    r (3, N); R (3, 3, N); J_r, J_w (3, 3, N); A, B (D, m, 3) joint centres of D designs [m]
    (D = 1: one model); tool (3,); lo, hi (m,) strokes [m]; base_cos, platform_cos (m,) cosines of
    the cone limits (< -2: no limit). exact : the reference's operations (w_i = d_i / q_i, E per
    subset; equal bit for bit), else lean (one division per leg, :func:`_lfni_n3`'s lean minimum).
    """
    D, m, N = A.shape[0], A.shape[1], r.shape[1]
    out = np.empty((D, N))
    for blk in prange((N + BLOCK - 1) // BLOCK):  # scratch once per block of poses
        X = np.empty((pairs.shape[0], 3))
        Y = np.empty((pairs.shape[0], 3))
        norms = np.empty(m)
        J_b = np.empty((m, 3, 1))
        Jt = np.empty((3, 3, 1))
        fr, fR, fJr, fJw = np.empty(3), np.empty((3, 3)), np.empty((3, 3)), np.empty((3, 3))
        for p in range(blk * BLOCK, min(N, (blk + 1) * BLOCK)):
            _copy_frames(r, R, J_r, J_w, p, fr, fR, fJr, fJw)
            _tool_jacobian(tool, fR, fJr, fJw, Jt)
            for d in range(D):
                out[d, p] = _distance_value(fr, fR, fJr, fJw, A, B, d, lo, hi, base_cos, platform_cos, Jt, w2,
                                            unweighted, pairs, columns, legs, rtol, exact, J_b, X, Y, norms)
    return out


@njit(cache=True, parallel=True, error_model="numpy")
def lfni_value_T(J_b, J_t, theta, legs, rtol):
    """min_S E(S) (N,) for any n, value only: the minimum of :func:`counterpart_errors_T`'s E, the same
    operations (bit for bit; n >= 4 the reference's elimination, tests/test_first_run.py)."""
    n, N = J_b.shape[1], J_b.shape[2]
    s = legs.shape[0]
    out = np.empty(N)
    for blk in prange((N + BLOCK - 1) // BLOCK):  # scratch once per block of poses
        M = np.empty((n, n))
        inv = np.empty((n, n))
        W = np.empty((n, 2 * n))
        for p in range(blk * BLOCK, min(N, (blk + 1) * BLOCK)):
            best = INF
            for u in range(s):
                finite = True
                for i in range(n):
                    for j in range(n):
                        M[i, j] = J_b[legs[u, i], j, p]
                        if not math.isfinite(M[i, j]):
                            finite = False
                if not (finite and _inverse_small(M, n, inv, rtol, W)):
                    continue
                e0 = _row_norm2(J_t, inv, theta, legs, u, n, p, 0)
                e1 = _row_norm2(J_t, inv, theta, legs, u, n, p, 1)
                e2 = _row_norm2(J_t, inv, theta, legs, u, n, p, 2)
                E = math.sqrt(e0 + e1 + e2)
                if E < best:
                    best = E
            out[p] = best
    return out


# ---------------------------------------------------------------- fused full output (distance legs, n = 3)


@njit(inline="always", error_model="numpy")
def _distance_full(p, r, R, J_r, J_w, A, B, tool, zr, zw, lo, hi, base_cos, platform_cos, w2, unweighted, pairs,
                   columns, legs, rtol, J_b, Jt, X, Y, norms, E, E_dir, lfni, argmin, code):
    """Row p of :func:`distance_indices_T`'s outputs from the frames of one pose r (3,), R, J_r, J_w
    (3, 3); J_b (m, 3), Jt (3, 3), X, Y (P, 3), norms (m,) scratch."""
    m, P, s = A.shape[0], pairs.shape[0], legs.shape[0]
    bits = 0
    for i in range(m):
        a0 = R[0, 0] * A[i, 0] + R[0, 1] * A[i, 1] + R[0, 2] * A[i, 2]
        a1 = R[1, 0] * A[i, 0] + R[1, 1] * A[i, 1] + R[1, 2] * A[i, 2]
        a2 = R[2, 0] * A[i, 0] + R[2, 1] * A[i, 1] + R[2, 2] * A[i, 2]
        d0, d1, d2 = r[0] + a0 - B[i, 0], r[1] + a1 - B[i, 1], r[2] + a2 - B[i, 2]
        qi = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        if not (qi >= lo[i] and qi <= hi[i] and qi > 0.0):
            bits |= 1
        w0, w1, w2_ = _divide(d0, qi), _divide(d1, qi), _divide(d2, qi)
        if base_cos[i] > -2.0 and not (w2_ >= base_cos[i]):
            bits |= 4
        if platform_cos[i] > -2.0 and not (w0 * R[0, 2] + w1 * R[1, 2] + w2_ * R[2, 2] >= platform_cos[i]):
            bits |= 4
        c0, c1, c2 = a1 * w2_ - a2 * w1, a2 * w0 - a0 * w2_, a0 * w1 - a1 * w0
        for j in range(3):  # Eq. (14) entry by entry, structural zeros skipped, as the reference
            J_b[i, j] = leg_row_entry(zr, zw, j, w0, w1, w2_, c0, c1, c2, J_r[0, j], J_r[1, j], J_r[2, j],
                                      J_w[0, j], J_w[1, j], J_w[2, j])
        norms[i] = math.sqrt(J_b[i, 0] * J_b[i, 0] + J_b[i, 1] * J_b[i, 1] + J_b[i, 2] * J_b[i, 2])
    t0 = tool[0] * R[0, 0] + tool[1] * R[0, 1] + tool[2] * R[0, 2]
    t1 = tool[0] * R[1, 0] + tool[1] * R[1, 1] + tool[2] * R[1, 2]
    t2 = tool[0] * R[2, 0] + tool[1] * R[2, 1] + tool[2] * R[2, 2]
    for j in range(3):  # Eq. (16)
        x, y, z = J_w[0, j], J_w[1, j], J_w[2, j]
        Jt[0, j] = J_r[0, j] + (y * t2 - z * t1)
        Jt[1, j] = J_r[1, j] + (z * t0 - x * t2)
        Jt[2, j] = J_r[2, j] + (x * t1 - y * t0)
    for c in range(P):
        i, j = pairs[c, 0], pairs[c, 1]
        x0 = J_b[i, 1] * J_b[j, 2] - J_b[i, 2] * J_b[j, 1]
        x1 = J_b[i, 2] * J_b[j, 0] - J_b[i, 0] * J_b[j, 2]
        x2 = J_b[i, 0] * J_b[j, 1] - J_b[i, 1] * J_b[j, 0]
        X[c, 0], X[c, 1], X[c, 2] = x0, x1, x2
        for k in range(3):
            y = Jt[k, 0] * x0 + Jt[k, 1] * x1 + Jt[k, 2] * x2
            Y[c, k] = y * y
    best, arg, all_inf = INF, 0, True
    for u in range(s):
        c0, c1, c2 = columns[u, 0], columns[u, 1], columns[u, 2]
        li = legs[u, 0]
        det = J_b[li, 0] * X[c0, 0] + J_b[li, 1] * X[c0, 1] + J_b[li, 2] * X[c0, 2]
        if not (abs(det) > rtol * (norms[legs[u, 0]] * norms[legs[u, 1]] * norms[legs[u, 2]])):
            E[p, u] = INF
            E_dir[p, u, 0], E_dir[p, u, 1], E_dir[p, u, 2] = INF, INF, INF
            continue
        inv = 1.0 / abs(det)
        e0 = _column_sum(Y, c0, c1, c2, 0, w2, u, unweighted)
        e1 = _column_sum(Y, c0, c1, c2, 1, w2, u, unweighted)
        e2 = _column_sum(Y, c0, c1, c2, 2, w2, u, unweighted)
        Eu = math.sqrt(e0 + e1 + e2) * inv
        E[p, u] = Eu
        E_dir[p, u, 0] = math.sqrt(e0) * inv
        E_dir[p, u, 1] = math.sqrt(e1) * inv
        E_dir[p, u, 2] = math.sqrt(e2) * inv
        if Eu != INF:  # isinf(E).all() of the reference: a NaN is not +inf
            all_inf = False
        if Eu < best:  # the first minimiser; NaN never
            best, arg = Eu, u
    close_pose(p, bits, all_inf, best, arg, code, lfni, argmin)


@njit(inline="always", error_model="numpy")
def close_pose(p, bits, all_inf, best, arg, code, lfni, argmin):
    """Pose p's reason bits (2 added where every counterpart is singular), LFNI and argmin: the minimum
    ``best`` and its counterpart ``arg``, or +inf and -1 where any reason bit is set or none is finite."""
    if all_inf:
        bits |= 2
    code[p] = bits
    if bits != 0 or not (best < INF):
        lfni[p], argmin[p] = INF, -1
    else:
        lfni[p], argmin[p] = best, arg



@njit(inline="always", error_model="numpy")
def close_block(p0, nb, full, Eb, Ed, bits, all_inf, best, arg, E, E_dir, code, lfni, argmin):
    """A block of nb poses from p0 closed (:func:`close_pose` each), and where ``full`` its E(S) Eb (s, BLOCK)
    and EX/EY/EZ Ed (s, 3, BLOCK) stored pose-first in E (N, s), E_dir (N, s, 3), as LocalIndices holds them."""
    if full:
        for j in range(nb):
            for u in range(Eb.shape[0]):
                E[p0 + j, u] = Eb[u, j]
                E_dir[p0 + j, u, 0], E_dir[p0 + j, u, 1], E_dir[p0 + j, u, 2] = Ed[u, 0, j], Ed[u, 1, j], Ed[u, 2, j]
    for j in range(nb):
        close_pose(p0 + j, bits[j], all_inf[j], best[j], arg[j], code, lfni, argmin)

@njit(cache=True, parallel=True, error_model="numpy")
def distance_indices_T(r, R, J_r, J_w, A, B, tool, zr, zw, lo, hi, base_cos, platform_cos,
                       w2, unweighted, pairs, columns, legs, rtol):
    """E (N, s), EX/EY/EZ (N, s, 3) (pose-first, as LocalIndices holds them), LFNI (N,), argmin (N,) and
    reason bits (N,) of a distance-leg model
    with n = 3, fused from the frames: :func:`distance_state_T` and :func:`counterpart_errors_n3_T` per
    pose without storing the state, then the reachability of ``kinematics.reachability_T`` (bit 1 a
    stroke, 2 every subset singular, 4 a cone) and ``indices.indices_from_T``'s minimum (the first
    minimiser; -1 and +inf where unreachable). The same operations as the reference: bit for bit.

    A, B (m, 3) [m]; lo, hi (m,) strokes; base_cos, platform_cos (m,) cone cosines (< -2: none).
    """
    m, N = A.shape[0], r.shape[1]
    P, s = pairs.shape[0], legs.shape[0]
    E = np.empty((N, s))
    E_dir = np.empty((N, s, 3))
    lfni = np.empty(N)
    argmin = np.empty(N, np.int64)
    code = np.empty(N, np.int8)
    for blk in prange((N + BLOCK - 1) // BLOCK):  # scratch once per block of poses
        J_b = np.empty((m, 3))
        Jt = np.empty((3, 3))
        X = np.empty((P, 3))
        Y = np.empty((P, 3))
        norms = np.empty(m)
        fr, fR, fJr, fJw = np.empty(3), np.empty((3, 3)), np.empty((3, 3)), np.empty((3, 3))
        for p in range(blk * BLOCK, min(N, (blk + 1) * BLOCK)):
            _copy_frames(r, R, J_r, J_w, p, fr, fR, fJr, fJw)
            _distance_full(p, fr, fR, fJr, fJw, A, B, tool, zr, zw, lo, hi, base_cos, platform_cos, w2, unweighted,
                           pairs, columns, legs, rtol, J_b, Jt, X, Y, norms, E, E_dir, lfni, argmin, code)
    return E, E_dir, lfni, argmin, code
