"""Scalar 3 x 3 building blocks shared by the compiled kernels (inlined where they are called).

Each repeats the reference's operations in its order (``core.linalg.inverse_or_singular_T``: sums
from 0.0, left to right), so the kernels that use them stay equal to the NumPy path bit for bit.
"""

from __future__ import annotations

import math

from numba import njit


@njit(inline="always", error_model="numpy")
def adjugate3(a, b, c, d, e, f, g, h, i_):
    """(Hadamard's bound prod_i |row_i|, det, the adjugate's nine entries row by row) of the matrix
    with rows (a, b, c), (d, e, f), (g, h, i_): M^-1 = adj / det, singular where |det| <= rtol bound."""
    had = math.sqrt(0.0 + a * a + b * b + c * c) * math.sqrt(0.0 + d * d + e * e + f * f)
    had = had * math.sqrt(0.0 + g * g + h * h + i_ * i_)
    a00, a01, a02 = e * i_ - f * h, c * h - b * i_, b * f - c * e
    a10, a11, a12 = f * g - d * i_, a * i_ - c * g, c * d - a * f
    a20, a21, a22 = d * h - e * g, b * g - a * h, a * e - b * d
    return had, a * a00 + b * a10 + c * a20, a00, a01, a02, a10, a11, a12, a20, a21, a22


@njit(inline="always", error_model="numpy")
def row_norm_product(M):
    """prod_i ||row_i|| of a square M (d, d), d >= 1: the scale of core.linalg's singularity test
    |det M| <= rtol prod_i ||row_i|| (Hadamard's bound), each row's sum of squares from 0.0, left to right."""
    had = 1.0
    for i in range(M.shape[0]):
        s = 0.0
        for j in range(M.shape[1]):
            s += M[i, j] * M[i, j]
        had = had * math.sqrt(s) if i else math.sqrt(s)
    return had


@njit(inline="always", error_model="numpy")
def leg_row_entry(zr, zw, j, w0, w1, w2, c0, c1, c2, r0, r1, r2, s0, s1, s2):
    """Entry j of the row J_b,i = w^T J_r + (a x w)^T J_w (Eq. 14) of a distance leg: w (unit vector,
    Eq. 9), c = a x w, column j of J_r (r0, r1, r2) and of J_w (s0, s1, s2); the structural zeros
    zr, zw (3, n) bool of J_r, J_w skipped, as the reference does."""
    v = 0.0
    if not zr[0, j]:
        v += w0 * r0
    if not zw[0, j]:
        v += c0 * s0
    if not zr[1, j]:
        v += w1 * r1
    if not zw[1, j]:
        v += c1 * s1
    if not zr[2, j]:
        v += w2 * r2
    if not zw[2, j]:
        v += c2 * s2
    return v


@njit(inline="always", error_model="numpy")
def zbg_leg_row(w0, w1, w2, a0, a1, a2, cb, sb, zc, zs):
    """The row J_b,i (Eq. 14) of a distance leg with unit vector w and a = R A (Eq. 7) at a z-beta-gamma
    pose (J_r, J_w of Eqs. 10, 12: their nonzero entries only; zc = z cos beta, zs = z sin beta)."""
    c0, c1, c2 = a1 * w2 - a2 * w1, a2 * w0 - a0 * w2, a0 * w1 - a1 * w0  # a x w
    return (0.0 + w1 * -sb) + w2 * cb, ((0.0 + c0 * 1.0) + w1 * -zc) + w2 * -zs, (0.0 + c1 * cb) + c2 * sb


@njit(inline="always", error_model="numpy")
def leg_vector(A0, A1, A2, B0, B1, B2, r1, r2, R00, R01, R02, R10, R11, R12, R20, R21, R22):
    """a = R A (Eq. 7), d = r + a - B with r = (0, r1, r2) (a z-beta-gamma pose, Eq. 5), the length
    q = |d| (Eq. 8) and w = d / q (Eq. 9) of a distance leg, in the reference's order:
    (a0, a1, a2, w0, w1, w2, q)."""
    a0 = A0 * R00 + A1 * R01 + A2 * R02
    a1 = A0 * R10 + A1 * R11 + A2 * R12
    a2 = A0 * R20 + A1 * R21 + A2 * R22
    d0, d1, d2 = 0.0 + a0 - B0, r1 + a1 - B1, r2 + a2 - B2
    q = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
    return a0, a1, a2, d0 / q, d1 / q, d2 / q, q
