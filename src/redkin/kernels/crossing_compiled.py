"""Compiled signs of the counterparts' Jacobian determinants (issue 22's singularity-crossing check).

The NumPy reference is ``analysis.crossing.jacobian_signs_T``: sign of det J_be(S), 0 where |det| <=
rtol prod_i ||row_i|| (Hadamard's bound) or NaN; n <= 3 by the cofactor expansion of
core.linalg.determinant_or_singular_T, n >= 4 by Gaussian elimination with partial pivoting, which
``kernels.crossing.elimination_signs`` performs on arrays in this kernel's order. Equal bit for bit
(tests/test_first_run.py), so a small batch may take the reference.
Layout and compilation as :mod:`redkin.kernels.lfni` (pose-last, prange over blocks, cache=True).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from .small3 import adjugate3, row_norm_product

BLOCK = 256


@njit(inline="always", error_model="numpy")
def _sign(M, n, rtol, W):
    """Sign of det M (n, n): +1, -1, or 0 where singular; W (n, n) scratch."""
    scale = row_norm_product(M)
    if n == 1:
        det = M[0, 0]
    elif n == 2:
        det = M[0, 0] * M[1, 1] - M[0, 1] * M[1, 0]
    elif n == 3:
        det = adjugate3(M[0, 0], M[0, 1], M[0, 2], M[1, 0], M[1, 1], M[1, 2], M[2, 0], M[2, 1], M[2, 2])[1]
    else:  # elimination with partial pivoting: det = +- prod of the pivots
        W[:, :] = M
        det = 1.0
        for k in range(n):
            piv = k
            for i in range(k + 1, n):
                if abs(W[i, k]) > abs(W[piv, k]):
                    piv = i
            if piv != k:
                for j in range(n):
                    W[k, j], W[piv, j] = W[piv, j], W[k, j]
                det = -det
            det *= W[k, k]
            if W[k, k] == 0.0 or not math.isfinite(W[k, k]):
                break
            for i in range(k + 1, n):
                f = W[i, k] / W[k, k]
                for j in range(k, n):
                    W[i, j] -= f * W[k, j]
    if not (abs(det) > rtol * scale):  # also NaN
        return 0
    return 1 if det > 0.0 else -1


@njit(cache=True, parallel=True, error_model="numpy")
def counterpart_signs_T(J_b, legs, rtol):
    """Signs (s, N) int8 of det J_be(S) from J_b (m, n, N); legs (s, n) int64 the counterparts."""
    n, N = J_b.shape[1], J_b.shape[2]
    s = legs.shape[0]
    out = np.empty((s, N), np.int8)
    for blk in prange((N + BLOCK - 1) // BLOCK):
        M = np.empty((n, n))
        W = np.empty((n, n))
        for p in range(blk * BLOCK, min(N, (blk + 1) * BLOCK)):
            for u in range(s):
                for i in range(n):
                    for j in range(n):
                        M[i, j] = J_b[legs[u, i], j, p]
                out[u, p] = _sign(M, n, rtol, W)
    return out
