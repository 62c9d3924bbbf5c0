"""Issue #10: every named explicit pattern of redkin.model.pose is an accelerator of the derived motion.

For x-y-phi, xyz, xyz-phi (Schoenflies) and xyz-fixed-angles (6-DOF), legs that produce the motion
are built with the public chain API; at seeded random poses the explicit pattern's r, R must equal
the derived motion's (1e-12) and its J_r, J_w the derived motion's implicit Jacobians (1e-9, relative
to the largest entry of the explicit [J_r; J_w]). z-beta-gamma: tests/test_chains_motion.py.

Coordinate maps (pattern p -> derived independent coordinates p_d of x-y-z / Rx Ry Rz, with
M = dp_d/dp so that J_derived(p_d) M is the pattern's Jacobian):

- x-y-phi (x, y, phi) -> (x, y, gamma), gamma = phi: Rz(phi) = Rx(0) Ry(0) Rz(gamma); M = I.
- xyz (x, y, z) -> (x, y, z); R = I is alpha = beta = gamma = 0; M = I.
- xyz-phi (x, y, z, phi) -> (x, y, z, gamma), gamma = phi; M = I.
- xyz-fixed-angles (x, y, z, phi, theta, psi), R = Rz(psi) Ry(theta) Rx(phi) (fixed axes X, Y, Z)
  -> (x, y, z, alpha, beta, gamma) with Rx(alpha) Ry(beta) Rz(gamma) = R: beta = asin R_02,
  alpha = atan2(-R_12, R_22), gamma = atan2(-R_01, R_00) (|beta| < pi/2 in the sampled box), and M
  from the derivatives of those three formulas with dR/dq built here from elementary rotations
  (independent of both model/pose.py and chains.motion).
"""

import numpy as np
import pytest

from redkin.chains import Chain, DerivedMotion, Prismatic, Revolute, Rigid, XYZRxRyRz, examples
from redkin.chains.gallery import stewart_6ups
from redkin.model.pose import XYZ, DerivedPose, Schoenflies, XYPhi, XYZFixedAngles

N_POSES = 60
X, Y, Z = np.eye(3)


def tilted(axis, eps):
    """``axis`` turned by ``eps`` [rad] towards a direction normal to it (a perturbed joint axis)."""
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    normal = np.cross(axis, X if abs(axis[0]) < 0.9 else Y)
    return np.cos(eps) * axis + np.sin(eps) * normal / np.linalg.norm(normal)


# ---------------------------------------------------------------- legs that produce each pattern


def ppr_leg(oblique=False, eps=0.0):
    """Passive P-P-R, platform rigidly on the R: planar x-y-phi. ``oblique``: the sliders not
    orthogonal and the R axis off the platform origin (same motion, a non-trivial closure)."""
    d1, d2, c = ((1.0, 0.3, 0.0), (-0.4, 1.0, 0.0), (0.2, -0.1, 0.0)) if oblique else (X, Y, (0.0, 0.0, 0.0))
    joints = (Prismatic(d1), Prismatic(d2), Revolute(c, tilted(Z, eps)), Rigid())
    return DerivedMotion(XYZRxRyRz(), ("x", "y", "gamma"), (Chain(joints, np.eye(3), np.zeros(3), name="PPR"),), np.zeros(6))


def ppp_leg(oblique=False, eps=0.0):
    """Passive P-P-P, platform rigidly on the last slider: pure translation. Reference (0.1, -0.05, 0.4)."""
    home = np.array([0.1, -0.05, 0.4])
    dirs = ((1.0, 0.2, -0.1), (0.3, 1.0, 0.2), (0.1, -0.4, 1.0)) if oblique else (X, Y, Z)
    joints = tuple(Prismatic(tilted(d, eps) if i == 2 else d) for i, d in enumerate(dirs)) + (Rigid(),)
    chain = Chain(joints, np.eye(3), home, name="PPP")
    return DerivedMotion(XYZRxRyRz(), ("x", "y", "z"), (chain,), np.r_[home, 0.0, 0.0, 0.0])


def pppr_leg(oblique=False, eps=0.0):
    """Passive P-P-P-R (R about Z), platform rigidly on the R: Schoenflies x-y-z-phi."""
    home = np.array([0.1, -0.05, 0.4])
    dirs = ((1.0, 0.2, -0.1), (0.3, 1.0, 0.2), (0.1, -0.4, 1.0)) if oblique else (X, Y, Z)
    c = home + ((0.15, 0.1, -0.2) if oblique else 0.0)
    joints = tuple(Prismatic(d) for d in dirs) + (Revolute(c, tilted(Z, eps)), Rigid())
    chain = Chain(joints, np.eye(3), home, name="PPPR")
    return DerivedMotion(XYZRxRyRz(), ("x", "y", "z", "gamma"), (chain,), np.r_[home, 0.0, 0.0, 0.0])


# ---------------------------------------------------------------- coordinate maps


def identity_map(p):
    return p, np.broadcast_to(np.eye(p.shape[1]), (p.shape[0], p.shape[1], p.shape[1]))


def _rx(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def _ry(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _rz(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def _hat(w):
    return np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])


def fixed_angles_map(p):
    """(x, y, z, phi, theta, psi) -> (x, y, z, alpha, beta, gamma) and M (N, 6, 6), as the module docstring."""
    p_d, M = np.array(p, float), np.zeros((p.shape[0], 6, 6))
    M[:, [0, 1, 2], [0, 1, 2]] = 1.0
    for k, (phi, theta, psi) in enumerate(p[:, 3:]):
        Rz_, Ry_, Rx_ = _rz(psi), _ry(theta), _rx(phi)
        R = Rz_ @ Ry_ @ Rx_
        dR = (Rz_ @ Ry_ @ Rx_ @ _hat(X), Rz_ @ Ry_ @ _hat(Y) @ Rx_, Rz_ @ _hat(Z) @ Ry_ @ Rx_)  # d/dphi, dtheta, dpsi
        p_d[k, 3:] = np.arctan2(-R[1, 2], R[2, 2]), np.arcsin(R[0, 2]), np.arctan2(-R[0, 1], R[0, 0])
        for j, D in enumerate(dR):
            M[k, 3, 3 + j] = (R[1, 2] * D[2, 2] - R[2, 2] * D[1, 2]) / (R[1, 2] ** 2 + R[2, 2] ** 2)
            M[k, 4, 3 + j] = D[0, 2] / np.sqrt(1.0 - R[0, 2] ** 2)
            M[k, 5, 3 + j] = (R[0, 1] * D[0, 0] - R[0, 0] * D[0, 1]) / (R[0, 0] ** 2 + R[0, 1] ** 2)
    return p_d, M


def test_fixed_angles_map_is_the_rotation_it_claims(rng):
    """The map itself, checked against independent facts: Rx(alpha) Ry(beta) Rz(gamma) rebuilds
    Rz(psi) Ry(theta) Rx(phi), and M equals central differences of the map."""
    p = rng.uniform([-0.1] * 3 + [-0.7] * 3, [0.1] * 3 + [0.7] * 3, size=(20, 6))
    p_d, M = fixed_angles_map(p)
    for q, qd in zip(p, p_d):
        np.testing.assert_allclose(_rx(qd[3]) @ _ry(qd[4]) @ _rz(qd[5]), _rz(q[5]) @ _ry(q[4]) @ _rx(q[3]), atol=1e-14)
    h = 1e-6
    fd = np.stack([(fixed_angles_map(p + h * e)[0] - fixed_angles_map(p - h * e)[0]) / (2 * h) for e in np.eye(6)], -1)
    assert np.max(np.abs(fd - M)) < 1e-8


# ---------------------------------------------------------------- the comparison


def mismatch(pattern, motion, to_derived, p, method="general"):
    """(max |r - r_d|, max |R - R_d|, Jacobian error relative to the largest explicit entry), or
    inf where a derived pose did not converge. The explicit side is ``pattern.frames``."""
    r, R, J_r, J_w = pattern.frames(p)
    p_d, M = to_derived(p)
    sol = motion.solve(p_d, method=method)
    if not (sol.status == 0).all():
        return np.inf, np.inf, np.inf
    scale = max(np.max(np.abs(J_r)), np.max(np.abs(J_w)))
    jac = max(np.max(np.abs(sol.J_r @ M - J_r)), np.max(np.abs(sol.J_w @ M - J_w))) / scale
    return np.max(np.abs(sol.r - r)), np.max(np.abs(sol.R - R)), jac


CASES = {
    # name: (pattern, motion builder, coordinate map, box lower, box upper); none of these legs has a
    # closed-form pose constraint (motion.reducible is False), so "general" is the path "auto" takes
    "x-y-phi 4-RRR": (XYPhi, lambda: examples.rrr4()[0], identity_map, [-0.2, -0.2, -0.3], [0.2, 0.2, 0.3]),
    "x-y-phi PPR": (XYPhi, ppr_leg, identity_map, [-0.5, -0.5, -2.0], [0.5, 0.5, 2.0]),
    "x-y-phi PPR oblique": (XYPhi, lambda: ppr_leg(oblique=True), identity_map, [-0.5, -0.5, -2.0], [0.5, 0.5, 2.0]),
    "xyz PPP": (XYZ, ppp_leg, identity_map, [-0.5, -0.5, 0.1], [0.5, 0.5, 0.9]),
    "xyz PPP oblique": (XYZ, lambda: ppp_leg(oblique=True), identity_map, [-0.5, -0.5, 0.1], [0.5, 0.5, 0.9]),
    "xyz-phi PPPR": (Schoenflies, pppr_leg, identity_map, [-0.5, -0.5, 0.1, -2.0], [0.5, 0.5, 0.9, 2.0]),
    "xyz-phi PPPR oblique": (Schoenflies, lambda: pppr_leg(oblique=True), identity_map, [-0.5, -0.5, 0.1, -2.0], [0.5, 0.5, 0.9, 2.0]),
    "xyz-fixed-angles 6-UPS": (XYZFixedAngles, lambda: stewart_6ups().motion, fixed_angles_map,
                               [-0.1, -0.1, 0.05, -0.7, -0.7, -0.7], [0.1, 0.1, 0.25, 0.7, 0.7, 0.7]),
}


@pytest.mark.parametrize("case", list(CASES))
def test_explicit_pattern_equals_the_derived_motion_of_its_legs(case, rng):
    pattern, build, to_derived, lo, hi = CASES[case]
    motion = build()
    p = rng.uniform(lo, hi, size=(N_POSES, len(lo)))
    for method in ("general", "reduced") if motion.reducible else ("general",):
        dr, dR, dJ = mismatch(pattern(), motion, to_derived, p, method)
        assert dr <= 1e-12 and dR <= 1e-12, (method, dr, dR)
        assert dJ <= 1e-9, (method, dJ)
    # the same through the model layer's wrapper of the derived motion (pose.DerivedPose, auto path)
    r, R, J_r, J_w = pattern().frames(p)
    p_d, M = to_derived(p)
    r_d, R_d, J_rd, J_wd = DerivedPose(motion).frames(p_d)
    assert np.max(np.abs(r_d - r)) <= 1e-12 and np.max(np.abs(R_d - R)) <= 1e-12
    assert max(np.max(np.abs(J_rd @ M - J_r)), np.max(np.abs(J_wd @ M - J_w))) <= 1e-9


@pytest.mark.parametrize("pattern, build, lo, hi", [
    (XYPhi, ppr_leg, [-0.5, -0.5, -2.0], [0.5, 0.5, 2.0]),
    (XYPhi, lambda **k: ppr_leg(oblique=True, **k), [-0.5, -0.5, -2.0], [0.5, 0.5, 2.0]),
    (Schoenflies, pppr_leg, [-0.5, -0.5, 0.1, -2.0], [0.5, 0.5, 0.9, 2.0]),
    (Schoenflies, lambda **k: pppr_leg(oblique=True, **k), [-0.5, -0.5, 0.1, -2.0], [0.5, 0.5, 0.9, 2.0]),
], ids=["PPR", "PPR oblique", "PPPR", "PPPR oblique"])
def test_a_revolute_axis_tilted_by_a_micro_radian_is_seen(pattern, build, lo, hi, rng):
    """The comparison has teeth: tilt the leg's R axis by 1e-6 rad and the derived motion gains a
    parasitic tilt ~1e-6 phi that the explicit pattern does not have."""
    p = rng.uniform(lo, hi, size=(N_POSES, len(lo)))
    dr, dR, dJ = mismatch(pattern(), build(eps=1e-6), identity_map, p)
    assert dR > 1e-8 and dJ > 1e-8


def test_a_tilted_slider_of_a_ppp_leg_still_translates(rng):
    """Why the xyz test is not shown failing by an axis tilt: any three independent sliders give
    pure translation, so a tilted P-P-P leg still produces exactly the xyz pattern."""
    p = rng.uniform([-0.5, -0.5, 0.1], [0.5, 0.5, 0.9], size=(N_POSES, 3))
    dr, dR, dJ = mismatch(XYZ(), ppp_leg(eps=1e-6), identity_map, p)
    assert dr <= 1e-12 and dR <= 1e-12 and dJ <= 1e-9
