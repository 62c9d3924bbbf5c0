"""The arm-with-parallelogram-forearm closed form (R-R-Pa-R, P-R-Pa-R legs) over a block of poses, compiled.

:func:`arm_parallelogram_block` repeats ``chains.parallelogram_forms.ArmParallelogramIK.actuation_T`` pose by
pose, operation for operation (so bit for bit, tested through ``tests/test_kernels_lfni_chain.py``), as
straight-line loops over the block that LLVM turns into SIMD (no libm call: the R shoulder's cos t and sin t
are algebraic). The one step it does not repeat is the R shoulder's angle t = atan2(sin t, cos t) (NumPy's
SIMD atan2 is not libm's in the last bit), which the fused kernel needs only for the stroke test: t lies in
[lo, hi] - home exactly where cos(t - mu) = cos t cos mu + sin t sin mu >= cos delta (mu, delta: the range's
middle and half width, the range inside (-pi, pi]); a pose within :data:`ARC_MARGIN` of that boundary is left
to the reference path (``near``). Importing this module compiles nothing.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

#: cos(t - mu) - cos delta within this of 0 (an angle within ~1e-9 rad of a stroke end, far beyond the ulps
#: by which NumPy's atan2 and rounding may move the reference's angle): the stroke test is the reference's.
ARC_MARGIN = 1e-9


def stroke_arc(lo: float, hi: float, home: float) -> tuple[float, float, float] | None:
    """(cos mu, sin mu, cos delta) of an R shoulder's stroke [lo, hi] [rad] for t = value - home in [-pi, pi]:
    (1, 0, -2) when the range holds every angle; None where it wraps past +-pi (no arc test)."""
    a, b = lo - home, hi - home
    if a <= -np.pi and b >= np.pi:
        return 1.0, 0.0, -2.0
    if not (-np.pi < a <= b < np.pi):
        return None
    mu, delta = 0.5 * (a + b), 0.5 * (b - a)
    return float(np.cos(mu)), float(np.sin(mu)), float(np.cos(delta))


@njit(inline="always", error_model="numpy")
def _row(O, j, v, f, d0, d1, d2, g0, g1, g2, RA0, RA1, RA2, solved, Jb):
    """The closure test, the row d^T (J_r - [R A x] J_w) / (d . E_t) into Jb[:, j] (NaN where singular or not
    closed) of one pose; returns closed. E_t = (g0, g1, g2); solved: t finite."""
    hg, hh, tol = v[6], v[7], f[6]
    finite = math.isfinite(O[6, j]) & math.isfinite(O[7, j]) & math.isfinite(O[8, j])
    for k in range(9, 18):
        finite = finite & math.isfinite(O[k, j])
    turned = ((abs(O[9, j] * hh[0] + O[10, j] * hh[1] + O[11, j] * hh[2] - hg[0]) <= tol)
              & (abs(O[12, j] * hh[0] + O[13, j] * hh[1] + O[14, j] * hh[2] - hg[1]) <= tol)
              & (abs(O[15, j] * hh[0] + O[16, j] * hh[1] + O[17, j] * hh[2] - hg[2]) <= tol))
    closed = finite & solved & turned
    power = d0 * g0 + d1 * g1 + d2 * g2
    regular = closed & (abs(power) > f[7])
    x0, x1, x2 = d1 * RA2 - d2 * RA1, d2 * RA0 - d0 * RA2, d0 * RA1 - d1 * RA0  # d x R A
    for k in range(3):
        s = (d0 * O[18 + k, j] - x0 * O[27 + k, j]) + (d1 * O[21 + k, j] - x1 * O[30 + k, j]) \
            + (d2 * O[24 + k, j] - x2 * O[33 + k, j])
        Jb[k, j] = s / power if regular else np.nan
    return closed


@njit(inline="always", error_model="numpy")
def _forearm_end(O, j, v):
    """R A and w = r + R A - S (or - E0) [m] of one pose."""
    A = v[5]
    RA0 = O[9, j] * A[0] + O[10, j] * A[1] + O[11, j] * A[2]
    RA1 = O[12, j] * A[0] + O[13, j] * A[1] + O[14, j] * A[2]
    RA2 = O[15, j] * A[0] + O[16, j] * A[1] + O[17, j] * A[2]
    return RA0, RA1, RA2, O[6, j] + RA0 - v[0, 0], O[7, j] + RA1 - v[0, 1], O[8, j] + RA2 - v[0, 2]


@njit(inline="always", error_model="numpy")
def arm_parallelogram_block(O, nb, v, f, lo, hi, Jb, bits, near):
    """ArmParallelogramIK.actuation_T of one leg at the nb poses of a block whose motion is O (36, BLOCK) (rows
    r 6..8, R 9..17, J_r 18..26, J_w 27..35, row-major). v (8, 3): base point S (or E0), axis omega (or e),
    u_par, u_perp, omega x u, A, hinge, hinge_home; f (11,): slider (1 or 0), mode, L, L^2, (|u|^2 - L^2) / 2,
    home value, closure tol, singular power [m^2], cos mu, sin mu, cos delta (:func:`stroke_arc`); lo, hi the
    stroke. Writes Jb (3, BLOCK), ORs the reason bits 8 (not closed) and 1 (stroke) into bits, and near (BLOCK,)
    True where the stroke test is the reference's."""
    mode = f[1]
    if f[0] != 0.0:  # P shoulder: E = E0 + t e
        e = v[1]
        for j in range(nb):
            RA0, RA1, RA2, w0, w1, w2 = _forearm_end(O, j, v)
            h = w0 * e[0] + w1 * e[1] + w2 * e[2]
            x0, x1, x2 = w0 - h * e[0], w1 - h * e[1], w2 - h * e[2]
            t = h + mode * math.sqrt(f[3] - (x0 * x0 + x1 * x1 + x2 * x2))  # NaN out of reach
            d0, d1, d2 = w0 - t * e[0], w1 - t * e[1], w2 - t * e[2]
            closed = _row(O, j, v, f, d0, d1, d2, e[0], e[1], e[2], RA0, RA1, RA2, math.isfinite(t), Jb)
            value = f[5] + t
            stroke = closed & ~((value >= lo) & (value <= hi))
            near[j] = False
            bits[j] |= (0 if closed else 8) | (1 if stroke else 0)
        return
    up, uq, uo = v[2], v[3], v[4]
    for j in range(nb):  # R shoulder: a cos t + b sin t = c
        RA0, RA1, RA2, w0, w1, w2 = _forearm_end(O, j, v)
        a = w0 * uq[0] + w1 * uq[1] + w2 * uq[2]
        b = w0 * uo[0] + w1 * uo[1] + w2 * uo[2]
        c = 0.5 * (w0 * w0 + w1 * w1 + w2 * w2) + f[4] - (w0 * up[0] + w1 * up[1] + w2 * up[2])
        rho2 = a * a + b * b
        root = math.sqrt(rho2 - c * c)  # NaN out of reach
        ct = (a * c - mode * b * root) / rho2
        st = (b * c + mode * a * root) / rho2
        d0 = w0 - (up[0] + ct * uq[0] + st * uo[0])
        d1 = w1 - (up[1] + ct * uq[1] + st * uo[1])
        d2 = w2 - (up[2] + ct * uq[2] + st * uo[2])
        g0, g1, g2 = ct * uo[0] - st * uq[0], ct * uo[1] - st * uq[1], ct * uo[2] - st * uq[2]
        solved = ~(math.isnan(ct) | math.isnan(st))  # atan2(sin t, cos t) is finite unless NaN
        closed = _row(O, j, v, f, d0, d1, d2, g0, g1, g2, RA0, RA1, RA2, solved, Jb)
        x = ct * f[8] + st * f[9] - f[10]  # cos(t - mu) - cos delta
        stroke = closed & (x < 0.0)
        near[j] = closed & ~(abs(x) > ARC_MARGIN)
        bits[j] |= (0 if closed else 8) | (1 if stroke else 0)
