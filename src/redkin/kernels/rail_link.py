"""Compiled closure of a rail-link (PRS) leg: the slider on its rail and its J_b row (RailLinkIK.actuation_T).

A rail-link leg is a slider on a rail (base point B, unit rail e) carrying a hinge (axis t) and a link of
length L to the platform point A. At a platform pose r, R with c = r + R A - B, h = c . e and u = c - h e the
leg closes where L^2 - |u|^2 >= 0 and the centre lies in the hinge plane (|c . t| <= tol); the slider is
s = h + mode sqrt(L^2 - |u|^2), the link l = c - s e, and the leg's J_b row l^T (J_r - [R A x] J_w) / (l . e)
(Eqs. 14-16 for a slider). :func:`rail_link_actuation` is the pose-last array form, :func:`rail_link_actuation_pose`
the form at one pose of :func:`redkin.kernels.motion_prs3.motion_prs3_pose`'s output, and :func:`closure`,
:func:`slider` its inlined stages, which :func:`slider_at` composes for the chain LFNI kernel and the FK kernel's
lockstep (:func:`redkin.kernels.motion.newton_prs3`); all in the NumPy reference's order of operations (bit for
bit, tested).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange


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
def geometry12(geo):
    """A rail-link slider's geometry geo (4, 3) (base B, rail e, hinge t, platform A) as a row-major 12-tuple."""
    return (geo[0, 0], geo[0, 1], geo[0, 2], geo[1, 0], geo[1, 1], geo[1, 2], geo[2, 0], geo[2, 1], geo[2, 2], geo[3, 0], geo[3, 1],
            geo[3, 2])


@njit(inline="always", error_model="numpy")
def closure(r0, r1, r2, R00, R01, R02, R10, R11, R12, R20, R21, R22, G, L2, tol):
    """The closure of a rail-link leg (G of :func:`geometry12`, L2 its link length squared) at the pose r, R:
    R A (3), c = r + R A - B (3), h = c . e, rho2 = L^2 - |c - h e|^2, whether they are finite and whether
    the leg closes (rho2 >= 0 and |c . t| <= tol)."""
    RA0 = R00 * G[9] + R01 * G[10] + R02 * G[11]
    RA1 = R10 * G[9] + R11 * G[10] + R12 * G[11]
    RA2 = R20 * G[9] + R21 * G[10] + R22 * G[11]
    c0 = r0 + RA0 - G[0]
    c1 = r1 + RA1 - G[1]
    c2 = r2 + RA2 - G[2]
    e0, e1, e2 = G[3], G[4], G[5]
    h = e0 * c0 + e1 * c1 + e2 * c2
    u0, u1, u2 = c0 - h * e0, c1 - h * e1, c2 - h * e2
    rho2 = L2 - (u0 * u0 + u1 * u1 + u2 * u2)
    off_plane = abs(c0 * G[6] + c1 * G[7] + c2 * G[8])
    finite = math.isfinite(rho2) & math.isfinite(off_plane)
    return RA0, RA1, RA2, c0, c1, c2, h, rho2, finite, finite & (rho2 >= 0) & (off_plane <= tol)


@njit(inline="always", error_model="numpy")
def slider(RA0, RA1, RA2, c0, c1, c2, h, rho2, closed, e0, e1, e2, length, mode, rank_rtol, Jr, Jw):
    """The slider of a rail-link leg from its :func:`closure` (rail e, link length, mode +-1) and its J_b row
    at the motion's J_r, J_w (row-major 9-tuples): s = h + mode sqrt(rho2) (NaN where the leg does not
    close), link l = c - s e, row = l^T (J_r - [R A x] J_w) / (l . e) (NaN where singular: |l . e| <=
    rank_rtol L). Returns (s [m], row (3), singular)."""
    sl = h + mode * math.sqrt(rho2) if closed else np.nan
    l0, l1, l2 = c0 - sl * e0, c1 - sl * e1, c2 - sl * e2
    power = l0 * e0 + l1 * e1 + l2 * e2
    singular = closed & (not abs(power) > rank_rtol * length)
    x0 = l1 * RA2 - l2 * RA1  # l x R A
    x1 = l2 * RA0 - l0 * RA2
    x2 = l0 * RA1 - l1 * RA0
    v0 = (l0 * Jr[0] - x0 * Jw[0]) + (l1 * Jr[3] - x1 * Jw[3])
    v0 = v0 + (l2 * Jr[6] - x2 * Jw[6])
    v1 = (l0 * Jr[1] - x0 * Jw[1]) + (l1 * Jr[4] - x1 * Jw[4])
    v1 = v1 + (l2 * Jr[7] - x2 * Jw[7])
    v2 = (l0 * Jr[2] - x0 * Jw[2]) + (l1 * Jr[5] - x1 * Jw[5])
    v2 = v2 + (l2 * Jr[8] - x2 * Jw[8])
    return (sl, np.nan if singular else v0 / power, np.nan if singular else v1 / power, np.nan if singular else v2 / power,
            singular)


@njit(inline="always", error_model="numpy")
def slider_at(r0, r1, r2, R, Jr, Jw, G, sc, tol, rank_rtol):
    """A rail-link leg's slider value [m], J_b row (3) and status at the pose r, R (R, J_r, J_w row-major
    9-tuples; G of :func:`geometry12`, sc the leg's length, length**2, mode, home0, slider0): :func:`closure`
    then :func:`slider`. Returns (value, status, row0, row1, row2)."""
    RA0, RA1, RA2, c0, c1, c2, h, rho2, finite, closed = closure(r0, r1, r2, R[0], R[1], R[2], R[3], R[4], R[5], R[6], R[7], R[8],
                                                                 G, sc[1], tol)
    sl, v0, v1, v2, singular = slider(RA0, RA1, RA2, c0, c1, c2, h, rho2, closed, G[3], G[4], G[5], sc[0], sc[2], rank_rtol, Jr, Jw)
    status = (2 if singular else 0) if closed else (5 if finite else 3)
    return sc[3] + sl - sc[4], status, v0, v1, v2


@njit(cache=True, error_model="numpy")
def rail_link_actuation_pose(o, geo, sc, tol, rank_rtol, row):
    """:func:`rail_link_actuation` at one pose whose motion is o (36,) (:func:`motion_prs3_pose`'s out:
    r at 6..8, R at 9..17, J_r at 18..26, J_w at 27..35, row-major), the same operations (:func:`slider_at`).
    geo (4, 3): base B, rail e, hinge t, platform A; sc (6,): length, length**2, mode, home0, slider0. Writes
    row (3,); returns (value [m], status)."""
    R = (o[9], o[10], o[11], o[12], o[13], o[14], o[15], o[16], o[17])
    Jr = (o[18], o[19], o[20], o[21], o[22], o[23], o[24], o[25], o[26])
    Jw = (o[27], o[28], o[29], o[30], o[31], o[32], o[33], o[34], o[35])
    value, status, row[0], row[1], row[2] = slider_at(o[6], o[7], o[8], R, Jr, Jw, geometry12(geo), (sc[0], sc[1], sc[2], sc[3], sc[4]),
                                                      tol, rank_rtol)
    return value, status
