"""Fused LFNI full output of chain models with closed-form legs (paper Eqs. 7-16, 24-26, 34; Sec. 4.1).

One parallel pass from the poses p to E(S), EX/EY/EZ(S), LFNI, its arg-min and the reason code, block by
block of BLOCK poses and stage by stage within a block (:func:`_chain_blocks`: the stages without libm
calls are SIMD over poses), for the models whose fast path (``kinematics.fast_state_T``) has a closed form
at every step:

* the motion (``motion`` code): 0 a tricept's central U-P leg (``pose.central_up_motion_T``: R = Rx(alpha)
  Ry(beta), r = s R e_z), 1 the explicit x-y-phi pattern (``pose.XYPhi.frames_T``), 2 the 3-PRS hinge-plane
  Newton (:func:`redkin.kernels.motion_prs3.prs3_column`, p = (z, alpha, beta): one Newton per run of
  poses of one (alpha, beta) where z does not enter it), 3 the explicit x-y-z pattern
  (``pose.XYZ.frames_T``: r = p, R = I);
* each actuated leg (``kind``): 0 a distance leg (Eqs. 7-9, 14), 1 a rail-link (PRS) slider
  (:func:`redkin.kernels.rail_link.rail_link_actuation_pose`), 2 a planar RR leg driven at its base revolute
  (``closed_forms.PlanarRRIK.actuation_T``), 3 an arm with a parallelogram forearm driven at its shoulder
  (R-R-Pa-R, P-R-Pa-R: :func:`redkin.kernels.arm_parallelogram.arm_parallelogram_block`, vectorised; a pose
  whose shoulder angle lies within ~1e-9 rad of a stroke end is left to the caller);
* then J_t (Eq. 16), the adjugate counterparts of ``indices._counterpart_errors_n3_T`` and the reason bits
  of ``kinematics.reachability_T`` / ``closure_failed_T`` (1 a stroke, 2 every counterpart singular,
  4 a passive-joint cone, 8 the motion or a leg does not close).

Equality with the NumPy reference (``REDKIN_BACKEND=numpy``), bit for bit (tests/test_kernels_lfni_chain.py):
every step repeats the reference's operations in its order, including what BLAS does where the
reference calls it: the distance legs' R A_i (``np.tensordot`` of the (m, 3) points, a dgemm) is
fma(A_2, R_k2, fma(A_1, R_k1, A_0 R_k0)) when two or more distance legs share the call (``ra_fma``),
and the plain sum (a dgemv) for one; t = R tool is the plain sum (a dgemv) (OpenBLAS's Haswell kernels,
which NumPy's wheels run on this x86-64 class of machine; the tests say where another BLAS differs).
Two steps stay in NumPy:
a planar RR leg's arctan2 and arccos, whose NumPy (SIMD) values differ from libm's in the last bit;
:func:`planar_rr_inputs_T` gives their arguments and the caller passes arctan2 + mode arccos back
(cos and sin are libm's in both). A 3-PRS pose whose Newton does not settle is flagged ``rest``
(its outputs unset) for the caller's reference path, as the compiled motion does.

Layout: p (n, N) pose-last in, outputs pose-first as ``LocalIndices`` holds them; ``prange`` over
blocks of poses (:func:`chain_lfni_signs_designs_T`: over the designs of a batch, a design per task);
``fastmath`` off; ``cache=True``. Importing this module compiles nothing.
"""

from __future__ import annotations

import math

import numpy as np
from llvmlite import ir
from numba import njit, prange, types
from numba.extending import intrinsic

from .arm_parallelogram import arm_parallelogram_block
from .lfni import close_block
from .motion_prs3 import PRS3_MEMO, prs3_column, prs3_geometry
from .rail_link import geometry12, slider_at

INF = np.inf
BLOCK = 128
#: Motion codes and leg kinds (see the module docstring).
CENTRAL_UP, XY_PHI, PRS3, XYZ = 0, 1, 2, 3
DISTANCE, RAIL_LINK, PLANAR_RR, ARM_PARALLELOGRAM = 0, 1, 2, 3


@intrinsic
def _fma(typingctx, a, b, c):
    """a b + c rounded once (LLVM's fma): the operation OpenBLAS's dgemm kernels accumulate with."""
    sig = types.float64(types.float64, types.float64, types.float64)

    def codegen(context, builder, signature, args):
        d = ir.DoubleType()
        return builder.call(builder.module.declare_intrinsic("llvm.fma", [d], ir.FunctionType(d, [d, d, d])), args)

    return sig, codegen


@njit(inline="always", error_model="numpy")
def _frames(motion, pT, p, mo_k, prs3, ref3, mo_f, o, memo):
    """The motion at pose p into o (36,): r at 6..8, R at 9..17, J_r at 18..26, J_w at 27..35 (row-major
    (3, 3), NaN where the motion does not close). Returns (rest, status): rest where the 3-PRS Newton does
    not settle (o not set), status the motion's (0 closed). prs3, ref3: the 3-PRS legs' geometry
    (``motion_prs3.prs3_geometry``) and the dependent coordinates' reference; memo: the scratch of
    :func:`~redkin.kernels.motion_prs3.prs3_column` (a pose after one of the same alpha, beta reuses its Newton
    where z does not enter it)."""
    if motion == PRS3:
        rest, st, _, _ = prs3_column(pT[0, p], pT[1, p], pT[2, p], ref3, prs3, mo_f[0], np.int64(mo_f[1]), mo_f[2], mo_f[3],
                                     mo_f[4], o, memo)
        if rest:
            return True, 1
        if st != 0:  # DerivedPose.motion_T: NaN frames where the motion does not close
            for c in range(6, 36):
                o[c] = np.nan
        return False, st
    for c in range(18, 36):
        o[c] = 0.0
    if motion == XY_PHI:  # XYPhi.frames_T
        c, s = math.cos(pT[2, p]), math.sin(pT[2, p])
        o[6], o[7], o[8] = pT[0, p], pT[1, p], 0.0
        o[9], o[10], o[11], o[12], o[13], o[14], o[15], o[16], o[17] = c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0
        o[18], o[22], o[35] = 1.0, 1.0, 1.0
        st = 0 if math.isfinite(pT[0, p]) and math.isfinite(pT[1, p]) else 3
        return False, st
    if motion == XYZ:  # XYZ.frames_T
        o[6], o[7], o[8] = pT[0, p], pT[1, p], pT[2, p]
        o[9], o[10], o[11], o[12], o[13], o[14], o[15], o[16], o[17] = 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0
        o[18], o[22], o[26] = 1.0, 1.0, 1.0
        st = 0 if math.isfinite(pT[0, p]) and math.isfinite(pT[1, p]) and math.isfinite(pT[2, p]) else 3
        return False, st
    ks, ka, kb = mo_k[0], mo_k[1], mo_k[2]  # central_up_motion_T
    s_, a_, b_ = pT[ks, p], pT[ka, p], pT[kb, p]
    ca, sa, cb, sb = math.cos(a_), math.sin(a_), math.cos(b_), math.sin(b_)
    R02, R12, R22 = sb, -sa * cb, ca * cb
    o[9], o[10], o[11] = cb, 0.0, R02
    o[12], o[13], o[14] = sa * sb, ca, R12
    o[15], o[16], o[17] = -ca * sb, sa, R22
    r0, r1, r2 = s_ * R02, s_ * R12, s_ * R22
    o[6], o[7], o[8] = r0, r1, r2
    o[18 + ks], o[21 + ks], o[24 + ks] = R02, R12, R22
    o[18 + ka], o[21 + ka], o[24 + ka] = 0.0 * r2 - 0.0 * r1, 0.0 * r0 - 1.0 * r2, 1.0 * r1 - 0.0 * r0  # X x r
    o[27 + ka] = 1.0
    o[18 + kb], o[21 + kb], o[24 + kb] = ca * r2 - sa * r1, sa * r0 - 0.0 * r2, 0.0 * r1 - ca * r0  # Rx(alpha) Y x r
    o[30 + kb], o[33 + kb] = ca, sa
    finite = math.isfinite(s_) and math.isfinite(a_) and math.isfinite(b_)
    st = (0 if abs(cb) > 1e-10 else 2) if finite else 3
    if st != 0:
        for c in range(6, 36):
            o[c] = np.nan
    return False, st


@njit(inline="always", error_model="numpy")
def wrap(angle):
    """closed_forms._wrap: -np.remainder(pi - angle, 2 pi) + pi. NumPy's remainder is fmod (exact) moved to the
    divisor's sign; for |x| < 4 pi (every planar leg's angle) fmod(x, 2 pi) is x or x -+ 2 pi, exact by
    Sterbenz's lemma, without libm's fmod; beyond (and NaN) Python's float %, as numba compiles it, which
    is NumPy's remainder."""
    two_pi = 2.0 * np.pi
    x = np.pi - angle
    ax = abs(x)
    if not ax < 2.0 * two_pi:
        return -(x % two_pi) + np.pi
    mod = x if ax < two_pi else (x - two_pi if x > 0.0 else x + two_pi)
    if mod < 0.0:  # (a zero's sign, which NumPy sets to the divisor's, is lost in -mod + pi)
        mod += two_pi
    return -mod + np.pi


@njit(inline="always", error_model="numpy")
def planar_rr_forearm(th, z_e0, e0, ze0, z, RA0, RA1, RA2, c0, c1, c2):
    """A planar RR leg's forearm at base angle th [rad] (``PlanarRRIK.actuation_T``): the elbow E - B by
    Rodrigues from e0 = E0 - B, ze0 = z x e0 and z_e0 = z . e0 (z the base axis); d = c - (E - B), the
    forearm from the elbow to the platform joint (c = r + R A - B [m]); R A x d; and the power
    d . (z x (E - B)), the row's denominator. Returns (d0, d1, d2, x0, x1, x2, power)."""
    cc, ss = math.cos(th), math.sin(th)
    k = (1.0 - cc) * z_e0
    e_0 = cc * e0[0] + ss * ze0[0] + k * z[0]
    e_1 = cc * e0[1] + ss * ze0[1] + k * z[1]
    e_2 = cc * e0[2] + ss * ze0[2] + k * z[2]
    d0, d1, d2 = c0 - e_0, c1 - e_1, c2 - e_2
    zx0, zx1, zx2 = z[1] * e_2 - z[2] * e_1, z[2] * e_0 - z[0] * e_2, z[0] * e_1 - z[1] * e_0
    power = d0 * zx0 + d1 * zx1 + d2 * zx2
    return d0, d1, d2, RA1 * d2 - RA2 * d1, RA2 * d0 - RA0 * d2, RA0 * d1 - RA1 * d0, power


@njit(inline="always", error_model="numpy")
def _planar_rr_row(o, i, rr_v, rr_f, theta1, p, row):
    """PlanarRRIK.actuation_T of leg i at pose p from its base angle theta1[i, p] (arctan2 + mode arccos,
    before the reference angle is taken off and the result wrapped): writes row (3,) (NaN where the leg
    does not close); returns (value [rad], closed). rr_v (m, 6, 3): B, A, E0 - B, z x (E0 - B), z;
    rr_f (m, 5): z . (E0 - B), home value, 1e-12 l1 l2, the closure tol [m], the reference angle [rad]."""
    B, A, e0, ze0, z = rr_v[i, 0], rr_v[i, 1], rr_v[i, 2], rr_v[i, 3], rr_v[i, 4]
    RA0 = o[9] * A[0] + o[10] * A[1] + o[11] * A[2]  # _platform_vector_T (and the dgemv of actuator_row_T)
    RA1 = o[12] * A[0] + o[13] * A[1] + o[14] * A[2]
    RA2 = o[15] * A[0] + o[16] * A[1] + o[17] * A[2]
    c0, c1, c2 = o[6] + RA0 - B[0], o[7] + RA1 - B[1], o[8] + RA2 - B[2]
    finite = math.isfinite(c0) and math.isfinite(c1) and math.isfinite(c2)
    for c in range(9, 18):
        if not math.isfinite(o[c]):
            finite = False
    th = wrap(theta1[i, p] - rr_f[i, 4])
    tol = rr_f[i, 3]
    closed = finite and math.isfinite(th) and abs(c2) <= tol and abs(o[17] - 1.0) <= tol
    if not closed:
        th = 0.0
    d0, d1, d2, x0, x1, x2, power = planar_rr_forearm(th, rr_f[i, 0], e0, ze0, z, RA0, RA1, RA2, c0, c1, c2)
    regular = abs(power) > rr_f[i, 2]
    for j in range(3):  # einsum over k in order (x-y-phi: entries 0 and 1, exact in any order)
        v = (d0 * o[18 + j] + d1 * o[21 + j] + d2 * o[24 + j]) + (x0 * o[27 + j] + x1 * o[30 + j] + x2 * o[33 + j])
        row[j] = (v / power if regular else np.nan) if closed else np.nan
    return (rr_f[i, 1] + th if closed else np.nan), closed


@njit(cache=True, error_model="numpy")
def _chain_blocks(b0, b1, N, pT, mot, geo, lim, tab, E, E_dir, lfni, argmin, code, rest, sg):
    """Blocks b0 .. b1 - 1 of :func:`chain_indices_T`, stage by stage over each block of BLOCK poses (structure
    of arrays: the distance legs, J_t, the pair products and the counterparts are straight-line loops over
    the block that LLVM turns into SIMD; the motion and the chain legs pose by pose), the scratch allocated
    once here (a function of its own: LLVM then knows the scratch apart from the outputs). mot, geo, lim,
    tab: the arguments of :func:`chain_indices_T` as it groups them; the outputs as arguments of their own
    (numba's parallel loop lost the writes to outputs passed in a tuple). Scratch: o (36,), row
    (3,), O (36, BLOCK) the frames (rows as o), Jb (m, 3, BLOCK), Jt (9, BLOCK), norms (m, BLOCK), Xp, Yp
    (P, 3, BLOCK), bits, arg (BLOCK,) int64, best (BLOCK,), allinf, near (BLOCK,) bool, Eb (s, BLOCK), Ed (s, 3, BLOCK).
    sg (s, N) int8, unless of size 0: the signs of det J_be(S) (+1, -1, 0 singular by the same test), which are
    ``crossing_compiled.counterpart_signs_T``'s of J_b (its det and bound are these operations: chain_lfni_signs_designs_T)."""
    m, P, s = geo[0].shape[0], tab[2].shape[0], tab[4].shape[0]
    o, row, O, Jb, Jt = np.empty(36), np.empty(3), np.empty((36, BLOCK)), np.empty((m, 3, BLOCK)), np.empty((9, BLOCK))
    norms, Xp, Yp = np.empty((m, BLOCK)), np.empty((P, 3, BLOCK)), np.empty((P, 3, BLOCK))
    bits, arg, best, allinf = np.empty(BLOCK, np.int64), np.empty(BLOCK, np.int64), np.empty(BLOCK), np.empty(BLOCK, np.bool_)
    Eb, Ed, near = np.empty((s, BLOCK)), np.empty((s, 3, BLOCK)), np.empty(BLOCK, np.bool_)
    memo = np.zeros(PRS3_MEMO)
    motion, mo_k, mo_geo, mo_f, mo_s = mot
    # the 3-PRS legs' geometry as values, unpacked once (a view per pose costs its reference counting)
    prs3 = prs3_geometry(mo_geo[0], mo_geo[1], mo_geo[2], mo_geo[3], mo_s[1], mo_s[2])
    ref3 = (mo_s[0, 0], mo_s[0, 1], mo_s[0, 2])
    kind, A, B, ra_fma, rl_geo, rl_sc, rl_tol, rank_rtol, rr_v, rr_f, theta1, pa_v, pa_f = geo
    lo, hi, base_cos, platform_cos, tool = lim
    w2, unweighted, pairs, columns, legs, rtol, full = tab
    for blk in range(b0, b1):
        p0 = blk * BLOCK
        nb = min(N, p0 + BLOCK) - p0
        memo[0] = 0.0  # each block solves on its own (the same doubles either way)
        for j in range(nb):  # the motion, pose by pose (trig, the 3-PRS Newton)
            left, mst = _frames(motion, pT, p0 + j, mo_k, prs3, ref3, mo_f, o, memo)
            rest[p0 + j] = left
            bits[j] = 8 if mst != 0 else 0
            for c in range(6, 36):
                O[c, j] = np.nan if left else o[c]  # a left pose: NaN throughout, its outputs the caller's
        for i in range(m):
            if kind[i] == DISTANCE:  # fast_state_T: legs_T, inverse_jacobian_T (no structural zeros); vectorised
                A0, A1, A2, B0, B1, B2 = A[i, 0], A[i, 1], A[i, 2], B[i, 0], B[i, 1], B[i, 2]
                lo_i, hi_i, bc, pc = lo[i], hi[i], base_cos[i], platform_cos[i]
                for j in range(nb):
                    if ra_fma:  # platform_points_in_base_T: np.tensordot, a dgemm
                        a0 = _fma(A2, O[11, j], _fma(A1, O[10, j], A0 * O[9, j]))
                        a1 = _fma(A2, O[14, j], _fma(A1, O[13, j], A0 * O[12, j]))
                        a2 = _fma(A2, O[17, j], _fma(A1, O[16, j], A0 * O[15, j]))
                    else:
                        a0 = A0 * O[9, j] + A1 * O[10, j] + A2 * O[11, j]
                        a1 = A0 * O[12, j] + A1 * O[13, j] + A2 * O[14, j]
                        a2 = A0 * O[15, j] + A1 * O[16, j] + A2 * O[17, j]
                    d0, d1, d2 = O[6, j] + a0 - B0, O[7, j] + a1 - B1, O[8, j] + a2 - B2
                    qi = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
                    w0, w1, w2_ = d0 / qi, d1 / qi, d2 / qi  # IEEE: NumPy's errstate-silenced division (q >= +0)
                    stroke = (abs(qi) < INF) & ~((qi >= lo_i) & (qi <= hi_i) & (qi > 0.0))  # a NaN q: no stroke
                    cone = ((bc > -2.0) & ~(w2_ >= bc)) | ((pc > -2.0) & ~(w0 * O[11, j] + w1 * O[14, j] + w2_ * O[17, j] >= pc))
                    bits[j] |= (1 if stroke else 0) | (4 if cone else 0)
                    c0, c1, c2 = a1 * w2_ - a2 * w1, a2 * w0 - a0 * w2_, a0 * w1 - a1 * w0  # a x w
                    for k in range(3):
                        Jb[i, k, j] = 0.0 + w0 * O[18 + k, j] + c0 * O[27 + k, j] + w1 * O[21 + k, j] + c1 * O[30 + k, j] \
                            + w2_ * O[24 + k, j] + c2 * O[33 + k, j]
            elif kind[i] == ARM_PARALLELOGRAM:  # vectorised over the block
                arm_parallelogram_block(O, nb, pa_v[i], pa_f[i], lo[i], hi[i], Jb[i], bits, near)
                for j in range(nb):
                    rest[p0 + j] |= near[j]  # the stroke test at a range's end: the reference's
            elif kind[i] == RAIL_LINK:  # a straight-line loop over the block (rail_link_actuation_pose's operations)
                G, sc = geometry12(rl_geo[i]), (rl_sc[i, 0], rl_sc[i, 1], rl_sc[i, 2], rl_sc[i, 3], rl_sc[i, 4])
                lo_i, hi_i = lo[i], hi[i]
                for j in range(nb):
                    R = (O[9, j], O[10, j], O[11, j], O[12, j], O[13, j], O[14, j], O[15, j], O[16, j], O[17, j])
                    Jr = (O[18, j], O[19, j], O[20, j], O[21, j], O[22, j], O[23, j], O[24, j], O[25, j], O[26, j])
                    Jw = (O[27, j], O[28, j], O[29, j], O[30, j], O[31, j], O[32, j], O[33, j], O[34, j], O[35, j])
                    value, st, v0, v1, v2 = slider_at(O[6, j], O[7, j], O[8, j], R, Jr, Jw, G, sc, rl_tol, rank_rtol)
                    closed = (st == 0) | (st == 2)
                    value = value if closed else np.nan
                    stroke = math.isfinite(value) & ~((value >= lo_i) & (value <= hi_i))
                    bits[j] |= (0 if closed else 8) | (1 if stroke else 0)
                    Jb[i, 0, j] = v0 if closed else np.nan
                    Jb[i, 1, j] = v1 if closed else np.nan
                    Jb[i, 2, j] = v2 if closed else np.nan
            else:  # a planar RR leg, pose by pose
                for j in range(nb):
                    for c in range(6, 36):
                        o[c] = O[c, j]
                    value, closed = _planar_rr_row(o, i, rr_v, rr_f, theta1, p0 + j, row)
                    if not closed:
                        bits[j] |= 8
                        value = np.nan
                    if math.isfinite(value) and not (value >= lo[i] and value <= hi[i]):
                        bits[j] |= 1
                    for k in range(3):
                        Jb[i, k, j] = row[k] if closed else np.nan
            for j in range(nb):
                norms[i, j] = math.sqrt(Jb[i, 0, j] * Jb[i, 0, j] + Jb[i, 1, j] * Jb[i, 1, j] + Jb[i, 2, j] * Jb[i, 2, j])
        for j in range(nb):  # t = R tool (np.tensordot(tool, R): a dgemv, the plain sum), J_t (Eq. 16)
            t0 = tool[0] * O[9, j] + tool[1] * O[10, j] + tool[2] * O[11, j]
            t1 = tool[0] * O[12, j] + tool[1] * O[13, j] + tool[2] * O[14, j]
            t2 = tool[0] * O[15, j] + tool[1] * O[16, j] + tool[2] * O[17, j]
            for k in range(3):
                x, y, z = O[27 + k, j], O[30 + k, j], O[33 + k, j]
                Jt[k, j] = O[18 + k, j] + (y * t2 - z * t1)
                Jt[3 + k, j] = O[21 + k, j] + (z * t0 - x * t2)
                Jt[6 + k, j] = O[24 + k, j] + (x * t1 - y * t0)
        for c in range(P):  # indices._counterpart_errors_n3_T: the pair cross products and (J_t X)^2
            i, k = pairs[c, 0], pairs[c, 1]
            for j in range(nb):
                x0 = Jb[i, 1, j] * Jb[k, 2, j] - Jb[i, 2, j] * Jb[k, 1, j]
                x1 = Jb[i, 2, j] * Jb[k, 0, j] - Jb[i, 0, j] * Jb[k, 2, j]
                x2 = Jb[i, 0, j] * Jb[k, 1, j] - Jb[i, 1, j] * Jb[k, 0, j]
                Xp[c, 0, j], Xp[c, 1, j], Xp[c, 2, j] = x0, x1, x2
                y0 = Jt[0, j] * x0 + Jt[1, j] * x1 + Jt[2, j] * x2
                y1 = Jt[3, j] * x0 + Jt[4, j] * x1 + Jt[5, j] * x2
                y2 = Jt[6, j] * x0 + Jt[7, j] * x1 + Jt[8, j] * x2
                Yp[c, 0, j], Yp[c, 1, j], Yp[c, 2, j] = y0 * y0, y1 * y1, y2 * y2
        for j in range(nb):
            best[j], arg[j], allinf[j] = INF, 0, True
        for u in range(s):  # each counterpart: det, the singularity test, E and EX, EY, EZ; the first minimiser
            c0, c1, c2 = columns[u, 0], columns[u, 1], columns[u, 2]
            l0, l1, l2 = legs[u, 0], legs[u, 1], legs[u, 2]
            v0, v1, v2 = w2[u, 0], w2[u, 1], w2[u, 2]
            for j in range(nb):
                det = Jb[l0, 0, j] * Xp[c0, 0, j] + Jb[l0, 1, j] * Xp[c0, 1, j] + Jb[l0, 2, j] * Xp[c0, 2, j]
                ok = abs(det) > rtol * (norms[l0, j] * norms[l1, j] * norms[l2, j])
                if sg.shape[0]:
                    sg[u, p0 + j] = (1 if det > 0.0 else -1) if ok else 0
                inv = 1.0 / abs(det)
                if unweighted:
                    e0 = Yp[c0, 0, j] + Yp[c1, 0, j] + Yp[c2, 0, j]
                    e1 = Yp[c0, 1, j] + Yp[c1, 1, j] + Yp[c2, 1, j]
                    e2 = Yp[c0, 2, j] + Yp[c1, 2, j] + Yp[c2, 2, j]
                else:
                    e0 = Yp[c0, 0, j] * v0 + v1 * Yp[c1, 0, j] + v2 * Yp[c2, 0, j]
                    e1 = Yp[c0, 1, j] * v0 + v1 * Yp[c1, 1, j] + v2 * Yp[c2, 1, j]
                    e2 = Yp[c0, 2, j] * v0 + v1 * Yp[c1, 2, j] + v2 * Yp[c2, 2, j]
                Eu = math.sqrt(e0 + e1 + e2) * inv
                if full:
                    Eb[u, j] = Eu if ok else INF
                    Ed[u, 0, j] = math.sqrt(e0) * inv if ok else INF
                    Ed[u, 1, j] = math.sqrt(e1) * inv if ok else INF
                    Ed[u, 2, j] = math.sqrt(e2) * inv if ok else INF
                better = ok & (Eu < best[j])  # indices.min_and_argmin: the first minimiser; NaN never
                best[j] = Eu if better else best[j]
                arg[j] = u if better else arg[j]
                allinf[j] = allinf[j] & ~(ok & (Eu != INF))  # isinf(E).all(): a NaN is not +inf
        close_block(p0, nb, full, Eb, Ed, bits, allinf, best, arg, E, E_dir, code, lfni, argmin)


@njit(cache=True, parallel=True, error_model="numpy")
def chain_indices_T(pT, motion, mo_k, mo_geo, mo_f, mo_s, kind, A, B, ra_fma, rl_geo, rl_sc, rl_tol, rank_rtol,
                    rr_v, rr_f, theta1, pa_v, pa_f, lo, hi, base_cos, platform_cos, tool, w2, unweighted, pairs, columns,
                    legs, rtol, full):
    """E (N, s), EX/EY/EZ (N, s, 3), LFNI (N,), argmin (N,), reason bits (N,) int8 and rest (N,) bool of a
    chain model with n = 3 from its poses pT (3, N), fused (see the module docstring).

    motion : CENTRAL_UP, XY_PHI, PRS3 or XYZ; mo_k (3,) int64: the places of s, alpha, beta in p (CENTRAL_UP);
    PRS3: mo_geo (4, 3, 3) the constraining legs' base, hinge, platform, rail rows; mo_s (3, 3): the
    dependent coordinates' reference, the link lengths [m], t_l . B_l [m]; mo_f (5,): tol [m], Newton steps,
    step_tol, y_max, rtol (others: any arrays of these shapes).
    kind (m,) int64 per actuated leg (DISTANCE, RAIL_LINK, PLANAR_RR, ARM_PARALLELOGRAM); A, B (m, 3) [m] the distance legs'
    joint centres; ra_fma: R A as a dgemm (two or more distance legs) or a dgemv (one); rl_geo (m, 4, 3),
    rl_sc (m, 6) the sliders (:func:`~redkin.kernels.rail_link.rail_link_actuation_pose`), rl_tol [m] their
    hinge-plane tolerance, rank_rtol their singularity threshold; rr_v (m, 6, 3), rr_f (m, 5) the planar RR
    legs (:func:`_planar_rr_row`), theta1 (m, N) their base angles [rad] (arctan2 + mode arccos); pa_v (m, 8, 3),
    pa_f (m, 11) the parallelogram arms (:func:`~redkin.kernels.arm_parallelogram.arm_parallelogram_block`); lo, hi (m,)
    strokes [m or rad]; base_cos, platform_cos (m,) cone cosines (< -2: none); tool (3,) [m]; w2, unweighted,
    pairs, columns, legs: ``kernels.tables.kernel_tables``; rtol the singularity tolerance; full False: LFNI,
    argmin and codes only (E, E_dir not written; returned with one row: the value path of the GFNI).
    rest: poses left to the caller (the 3-PRS Newton did not settle, an arm's angle at a stroke end; their other
    outputs are placeholders).
    """
    N, s = pT.shape[1], legs.shape[0]
    E = np.empty((N if full else 1, s))
    E_dir = np.empty((N if full else 1, s, 3))
    lfni = np.empty(N)
    argmin = np.empty(N, np.int64)
    code = np.empty(N, np.int8)
    rest = np.empty(N, np.bool_)
    mot = (motion, mo_k, mo_geo, mo_f, mo_s)
    geo = (kind, A, B, ra_fma, rl_geo, rl_sc, rl_tol, rank_rtol, rr_v, rr_f, theta1, pa_v, pa_f)
    lim = (lo, hi, base_cos, platform_cos, tool)
    tab = (w2, unweighted, pairs, columns, legs, rtol, full)
    blocks = (N + BLOCK - 1) // BLOCK
    per = max(1, min(16, blocks // 8))  # blocks per task: at least 8 tasks when there are 8 blocks
    for t in prange((blocks + per - 1) // per):
        _chain_blocks(t * per, min(blocks, (t + 1) * per), N, pT, mot, geo, lim, tab, E, E_dir, lfni, argmin, code, rest,
                      np.empty((0, 0), np.int8))
    return E, E_dir, lfni, argmin, code, rest


@njit(cache=True, parallel=True, error_model="numpy")
def chain_lfni_signs_designs_T(pT, motion, mo_k, mo_geo, mo_f, mo_s, kind, A, B, ra_fma, rl_geo, rl_sc, rl_tol, rank_rtol,
                               rr_v, rr_f, theta1, pa_v, pa_f, lo, hi, base_cos, platform_cos, tool, w2, unweighted, pairs,
                               columns, legs, rtol):
    """LFNI (D, N), reason bits (D, N) int8, rest (D, N) bool and the signs (D, s, N) int8 of det J_be(S) (+1, -1, 0
    where |det| <= rtol x Hadamard's bound or NaN) of D designs of one model at the same poses pT (3, N), in one
    pass (issue 23: chain designs evaluated from their arrays, their GFNI windows checked for singularity
    crossings). The arguments as :func:`chain_indices_T` takes them (without ``full``: value only), those a
    design edits with a leading design axis: mo_geo (D, 4, 3, 3), mo_s (D, 3, 3), rl_geo (D, m, 4, 3), rl_sc
    (D, m, 6), rr_v (D, m, 6, 3), rr_f (D, m, 5), theta1 (D, m, N); rtol is both the LFNI's singularity tolerance
    and the signs'. The det (row l0 . (row l1 x row l2)) and its bound (the row norms' product) are the
    operations of ``crossing_compiled.counterpart_signs_T`` (``small3.adjugate3``, ``row_norm_product``) on the
    same J_b: with rtol = SINGULAR_RTOL the signs of ``crossing.jacobian_signs_T`` of the reference's J_b, bit for
    bit (tests/test_chain_design_form.py). A design per task (:func:`_chain_blocks` over all its blocks); a
    pose's outputs where ``rest`` are placeholders."""
    D, N, s = mo_geo.shape[0], pT.shape[1], legs.shape[0]
    E, E_dir = np.empty((1, s)), np.empty((1, s, 3))
    lfni, argmin, code = np.empty((D, N)), np.empty((D, N), np.int64), np.empty((D, N), np.int8)
    rest, sg = np.empty((D, N), np.bool_), np.empty((D, s, N), np.int8)
    lim = (lo, hi, base_cos, platform_cos, tool)
    full = N < 0  # False, typed bool (not Literal[bool]): one compile of _chain_blocks serves both kernels
    tab = (w2, unweighted, pairs, columns, legs, rtol, full)
    blocks = (N + BLOCK - 1) // BLOCK
    for d in prange(D):
        mot = (motion, mo_k, mo_geo[d], mo_f, mo_s[d])
        geo = (kind, A, B, ra_fma, rl_geo[d], rl_sc[d], rl_tol, rank_rtol, rr_v[d], rr_f[d], theta1[d], pa_v, pa_f)
        _chain_blocks(0, blocks, N, pT, mot, geo, lim, tab, E, E_dir, lfni[d], argmin[d], code[d], rest[d], sg[d])
    return lfni, code, rest, sg


@njit(cache=True, nogil=True, error_model="numpy")
def planar_rr_inputs_T(pT, lo, hi, rr_v, rr_l, cy, cx, cos_in):
    """The arguments of a planar RR leg's arctan2 and arccos at the x-y-phi poses lo .. hi - 1 of pT (3, N)
    (PlanarRRIK.proximal_T), into columns 0 .. hi - lo - 1 of cy, cx, cos_in (m, C), C >= hi - lo: c = r + R A - B
    as c_y, c_x [m] and cos_in = (l1^2 + d^2 - l2^2) / (2 l1 d) with d = hypot(c_x, c_y), NaN where
    |cos_in| > 1. rr_v (m, 6, 3) as :func:`chain_indices_T`; rr_l (m, 3): l1^2, l2^2, 2 l1 [m^2, m^2, m].
    Serial and without the GIL: the caller runs chunks of poses on its own threads, each chunk's NumPy
    arctan2 and arccos beside it (they are NumPy's own, and the chunk's arrays stay in cache)."""
    m = rr_v.shape[0]
    for p in range(lo, hi):
        c, s = math.cos(pT[2, p]), math.sin(pT[2, p])
        j = p - lo
        for i in range(m):
            B, A = rr_v[i, 0], rr_v[i, 1]
            c0 = pT[0, p] + (c * A[0] + -s * A[1] + 0.0 * A[2]) - B[0]
            c1 = pT[1, p] + (s * A[0] + c * A[1] + 0.0 * A[2]) - B[1]
            d = math.hypot(c0, c1)
            ci = (rr_l[i, 0] + d * d - rr_l[i, 1]) / (rr_l[i, 2] * d)  # IEEE: NumPy's errstate-silenced division
            cy[i, j], cx[i, j] = c1, c0
            cos_in[i, j] = ci if abs(ci) <= 1.0 else np.nan
