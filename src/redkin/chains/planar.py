"""Planar derived motions in closed form (registered accelerators of :class:`~redkin.chains.DerivedMotion`).

A chain whose every screw axis S_i = (omega_i, v_i) is a planar twist (omega_i along the base Z axis,
v_i normal to it: a revolute about Z, a prismatic joint in the X-Y plane) moves its platform frame in
SE(2): T(theta) = exp([S_1] theta_1) ... exp([S_k] theta_k) M with every factor a translation in the
plane and a turn about Z. With M at a reference x0 = (x0, y0, z0, 0, 0, gamma0) of the x-y-z-Rx-Ry-Rz
description, every pose such chains reach has z = z0, alpha = beta = 0, R = Rz(gamma): the dependent
coordinates z, alpha, beta are constant. :func:`planar_motion` recognises such a motion and states it:

* p = (x, y, gamma) (any order): the motion is explicit, r = (x, y, z0), R = Rz(gamma), as
  ``model.pose.XYPhi``; every chain has 3 coordinates and closes wherever its closed form reaches
  (an R-P-R leg wherever its joint centres differ, a planar R-R-R leg inside its links' reach);
* p = (x, y): gamma is fixed by the one chain of 2 coordinates, an R-R arm whose distal link carries
  the platform (``closed_forms.PlanarArmIK``, the x-y machine's arm 1): its elbow E solves the two-link
  problem B -> E -> r (links l1, l2), gamma = gamma0 + the turn of the distal vector r - E.

:func:`planar_motion_T` evaluates it pose-last; ``DerivedPose.motion_T`` takes it. The general Newton
of :meth:`DerivedMotion.solve` solves the same motions; tests/test_planar_motion.py holds them equal.
The arm's leg closed form (:class:`~redkin.chains.closed_forms.PlanarArmIK`) is one of ``closed_forms``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .chain import Chain
from .closed_forms import PLANAR_TOL, DistanceIK, PlanarArmIK, PlanarRRIK
from .motion import XYZRxRyRz
from .solve import NON_FINITE, RANK_RTOL, SINGULAR, UNREACHABLE


# ---------------------------------------------------------------- the motion


@dataclass(frozen=True, eq=False)
class PlanarMotion:
    """A recognised planar motion (:func:`planar_motion`).

    kx, ky, kg : the places of x, y, gamma in p (kg -1: gamma dependent, fixed by the arm); z0 [m],
    gamma0 [rad] the reference's; arm (B_x, B_y, l1, l2, mode, u0_x, u0_y) with u0 = r0 - E0 the
    distal vector at the reference [m] (p = (x, y) only; mode +1: the elbow counter-clockwise of the
    line B -> r); reach : the R-R-R chains' closed forms (:class:`PlanarRRIK`), whose links must reach.
    """

    kx: int
    ky: int
    kg: int
    z0: float
    gamma0: float
    arm: tuple | None
    reach: tuple

    @property
    def explicit(self) -> bool:
        """True for p = (x, y, gamma) with nothing to check but finiteness: the frames of ``XYPhi``."""
        return self.kg >= 0 and not self.reach


def _planar_chain(chain: Chain) -> bool:
    """Whether every screw axis of the chain is a planar twist (omega along Z, v normal to Z)."""
    S = chain.screw_axes
    return bool(np.all(np.abs(S[:, [0, 1, 5]]) <= PLANAR_TOL))


def planar_motion(motion) -> PlanarMotion | None:
    """The closed form of ``motion`` (a :class:`~redkin.chains.DerivedMotion`) when it is planar (module
    docstring): x-y-z-Rx-Ry-Rz with alpha = beta = 0 at the reference, p = (x, y, gamma) or (x, y), every
    constraining chain planar, with 3 coordinates and an R-P-R (:class:`DistanceIK`) or R-R-R
    (:class:`PlanarRRIK`) closed form, and for p = (x, y) exactly one :class:`PlanarArmIK` arm of 2; else None."""
    ind, ref = motion.independent, motion.reference
    if type(motion.description) is not XYZRxRyRz or ref[3] != 0.0 or ref[4] != 0.0 or set(ind) not in ({"x", "y", "gamma"}, {"x", "y"}):
        return None
    arms, reach = [], []
    for chain in motion.chains:
        cf = chain.closed_form
        if not _planar_chain(chain):
            return None
        if chain.n_coords == 3 and type(cf) is DistanceIK:
            continue  # R-P-R: closes wherever its joint centres differ (q = 0: the leg's singularity)
        if chain.n_coords == 3 and type(cf) is PlanarRRIK:
            reach.append(cf)
        elif chain.n_coords == 2 and type(cf) is PlanarArmIK:
            arms.append((chain, cf))
        else:
            return None
    kg = ind.index("gamma") if "gamma" in ind else -1
    if len(arms) != (0 if kg >= 0 else 1):
        return None
    arm = None
    if arms:
        chain, cf = arms[0]
        B, E0, r0 = cf.base_point, chain.joints[1].point, ref[:3]
        u0, c0 = r0 - E0, r0 - B
        l2 = float(np.hypot(u0[0], u0[1]))
        side = c0[0] * (E0 - B)[1] - c0[1] * (E0 - B)[0]
        if l2 == 0.0 or side == 0.0:  # the pin at the elbow, or the arm stretched at the reference
            return None
        arm = (float(B[0]), float(B[1]), cf.l1, l2, 1.0 if side > 0 else -1.0, float(u0[0]), float(u0[1]))
    return PlanarMotion(ind.index("x"), ind.index("y"), kg, float(ref[2]), float(ref[5]), arm, tuple(reach))


def _arm_turn_T(arm, x, y):
    """cos, sin of the distal vector's turn from the reference, d gamma / dx, d gamma / dy [rad/m] (N,)
    each, and the arm's reach (N,) bool, at pin positions x, y (N,) [m]: the elbow E = B + l1 (cos_in u +
    mode sin_in Z x u), u = c / |c|, c = (x, y) - B, cos_in = (l1^2 + |c|^2 - l2^2) / (2 l1 |c|) (the
    planar RR problem without its angles); the pin moves as r' = theta_1' Z x e + gamma' Z x d (e = E - B,
    d = r - E), so gamma' = e . r' / (d x e) (NaN where the arm is stretched or folded, d x e = 0)."""
    bx, by, l1, l2, mode, u0x, u0y = arm
    cx, cy = x - bx, y - by
    d2 = cx * cx + cy * cy
    dist = np.sqrt(d2)
    with np.errstate(invalid="ignore", divide="ignore"):
        cos_in = (l1 * l1 + d2 - l2 * l2) / (2.0 * l1 * dist)
        reach = np.abs(cos_in) <= 1.0
        sin_in = mode * np.sqrt(1.0 - cos_in * cos_in)
        ux, uy = cx / dist, cy / dist
        ex, ey = l1 * (cos_in * ux - sin_in * uy), l1 * (cos_in * uy + sin_in * ux)
        dx, dy = cx - ex, cy - ey
        norm = np.sqrt((u0x * u0x + u0y * u0y) * (dx * dx + dy * dy))
        cos_t, sin_t = (u0x * dx + u0y * dy) / norm, (u0x * dy - u0y * dx) / norm
        cross = dx * ey - dy * ex
        regular = np.abs(cross) > RANK_RTOL * l1 * l2
        g_x, g_y = ex / cross, ey / cross
    return cos_t, sin_t, g_x, g_y, reach, regular


def planar_motion_T(pm: PlanarMotion, p):
    """The planar motion pose-last: p (n, N) in the order of the motion's independent coordinates ->
    r (3, N) [m], R (3, 3, N) = Rz(gamma), J_r, J_w (3, n, N), status (N,) int8 (chains.STATUS): 0,
    non_finite where x or y is not finite, unreachable where the arm or an R-R-R chain cannot reach the
    pose, singular where the arm is stretched or folded. NaN where status != 0. p = (x, y, gamma): the
    frames exactly as ``XYPhi.frames_T`` (the fused kernel's x-y-phi motion)."""
    p = np.asarray(p, dtype=float)
    n, N = p.shape
    x, y = p[pm.kx], p[pm.ky]
    status = np.where(np.isfinite(x) & np.isfinite(y), 0, NON_FINITE).astype(np.int8)
    J_r, J_w = np.zeros((3, n, N)), np.zeros((3, n, N))
    J_r[0, pm.kx] = J_r[1, pm.ky] = 1.0
    if pm.kg >= 0:
        c, s = np.cos(p[pm.kg]), np.sin(p[pm.kg])
        J_w[2, pm.kg] = 1.0
    else:
        ct, st, g_x, g_y, reach, regular = _arm_turn_T(pm.arm, x, y)
        cg, sg = np.cos(pm.gamma0), np.sin(pm.gamma0)
        c, s = ct * cg - st * sg, st * cg + ct * sg  # Rz(turn) Rz(gamma0)
        J_w[2, pm.kx], J_w[2, pm.ky] = g_x, g_y
        status[(status == 0) & ~reach] = UNREACHABLE
        status[(status == 0) & ~regular] = SINGULAR
    r = np.stack((x, y, np.full(N, pm.z0)))
    R = np.zeros((3, 3, N))
    R[0, 0], R[0, 1], R[1, 0], R[1, 1], R[2, 2] = c, -s, s, c, 1.0
    for cf in pm.reach:  # an R-R-R chain closes where its links reach c = r + R A - B (PlanarRRIK.proximal_T's test)
        A = cf.platform_point
        cv = r + (R[:, 0] * A[0] + R[:, 1] * A[1] + R[:, 2] * A[2]) - cf.base_point[:, None]
        d = np.hypot(cv[0], cv[1])
        with np.errstate(invalid="ignore", divide="ignore"):
            cos_in = (cf.l1**2 + d * d - cf.l2**2) / (2.0 * cf.l1 * d)
        status[(status == 0) & ~(np.abs(cos_in) <= 1.0)] = UNREACHABLE
    bad = status != 0
    if bad.any():
        for a in (r, R, J_r, J_w):
            a[..., bad] = np.nan
    return r, R, J_r, J_w, status
