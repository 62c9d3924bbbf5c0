"""Screw-theory mobility check (Eqs. 1-4)."""

import numpy as np
import pytest

from redkin.core.screws import DELTA
from redkin.analysis.mobility import chain_twists, mobility


def paper_twists(model, pose):
    """The three twists of Eq. (4): rotation about X through O, rotation about v through A3,
    translation along (0, -g, f), with v = (0, f, g) = Rx(beta) e_y."""
    z, beta, gamma = pose
    f, g = np.cos(beta), np.sin(beta)
    r = z * np.array([0.0, -np.sin(beta), np.cos(beta)])
    from redkin.core.rotations import rot_x, rot_y

    A3 = r + rot_x(beta) @ rot_y(gamma) @ model.platform_points[2]
    y3, z3 = A3[1], A3[2]
    return np.array(
        [[1, 0, 0, 0, 0, 0], [0, f, g, y3 * g - z3 * f, 0, 0], [0, 0, 0, 0, -g, f]], dtype=float
    )


@pytest.mark.parametrize("name", ["A", "B"])
@pytest.mark.parametrize("pose", [(0.6, 0.0, -0.1), (0.55, 0.12, -0.17), (0.8, -0.2, 0.15)])
def test_three_dof_twist_system_of_eq4(name, pose, request):
    model = request.getfixturevalue(name)
    res = mobility(model, pose)
    assert res.dof == 3
    assert res.spans(paper_twists(model, pose))
    assert res.spans(res.pose_velocity_twists(model))
    # constraint wrenches are reciprocal to every joint twist of their chain, and to the platform twists
    for twists, wrenches in zip(res.chain_twists, res.chain_wrenches):
        assert np.abs(twists @ DELTA @ wrenches.T).max() < 1e-9
    assert res.wrenches.shape[0] == 3
    assert np.abs(res.twists @ DELTA @ res.wrenches.T).max() < 1e-9


def test_paper_eq2_couple_is_a_constraint_of_chain_1(A):
    pose = (0.6, 0.07, -0.12)
    res = mobility(A, pose)
    f, g = np.cos(pose[1]), np.sin(pose[1])
    couple = np.array([0, 0, 0, 0, -g, f])
    W = res.chain_wrenches[0]
    assert np.linalg.matrix_rank(np.vstack((W, couple)), tol=1e-9) == W.shape[0]


def hand_platform_dof(pose, lam=(0.6, 0.4, 1.2, 0.7), l0=0.5, tol=1e-9):
    """Instantaneous DOF of the platform from joint twists written out from conventions.md, without the
    screw code under test: each chain's twists span the motions it allows the platform; the platform's
    twist space is the intersection of the four spans, of dimension 6 - rank of the stacked Euclidean
    orthogonal complements (no reciprocal product involved).

    Twists (omega, v_O): revolute about unit s through P -> (s, P x s); prismatic along d -> (0, d).
    Chains 1, 3: R at B about X; P along the leg; U at A about X, then v. Chains 2, 4: U at B about X,
    then v; P; U at A about v, then u (u, v = R e_x, R e_y)."""
    from scipy.linalg import null_space

    a1, a2, b1, b2 = np.asarray(lam) * l0
    Bp = np.array([[0, b1, 0], [-b2, 0, 0], [0, -b1, 0], [b2, 0, 0]])
    Ap = np.array([[0, a1, 0], [-a2, 0, 0], [0, -a1, 0], [a2, 0, 0]])
    z, b, g = pose
    cb, sb, cg, sg = np.cos(b), np.sin(b), np.cos(g), np.sin(g)
    R = np.array([[1, 0, 0], [0, cb, -sb], [0, sb, cb]]) @ np.array([[cg, 0, sg], [0, 1, 0], [-sg, 0, cg]])
    r = z * np.array([0, -sb, cb])
    X, u, v = np.array([1.0, 0, 0]), R[:, 0], R[:, 1]
    rev = lambda s, P: np.concatenate((s, np.cross(P, s)))  # noqa: E731
    complements = []
    for i in range(4):
        B, Ai = Bp[i], r + R @ Ap[i]
        d = (Ai - B) / np.linalg.norm(Ai - B)
        pris = np.concatenate((np.zeros(3), d))
        if i in (0, 2):
            T = [rev(X, B), pris, rev(X, Ai), rev(v, Ai)]
        else:
            T = [rev(X, B), rev(v, B), pris, rev(v, Ai), rev(u, Ai)]
        complements.append(null_space(np.array(T), rcond=tol).T)
    return 6 - np.linalg.matrix_rank(np.vstack(complements), tol=tol)


@pytest.mark.parametrize("name, lam", [("A", (0.6, 0.4, 1.2, 0.7)), ("B", (0.90, 0.60, 1.54, 0.40))])
def test_gamma_zero_is_a_constraint_singularity(name, lam, request):
    """At gamma = 0 the constraints of chains 2 and 4 become dependent: 4 instantaneous DOF instead of 3.
    The golden DOF comes from the hand-built twist system above, at gamma = 0 and away from it."""
    model = request.getfixturevalue(name)
    for pose in [(0.6, 0.1, 0.0), (0.55, -0.07, 0.0), (0.6, 0.1, -0.1), (0.7, 0.0, 0.12), (0.6, 0.0, 0.0), (0.6, 0.05, 0.003)]:
        expected = hand_platform_dof(pose, lam)
        assert expected == (4 if pose[2] == 0.0 else 3)
        assert mobility(model, pose).dof == expected, pose


def test_six_dof_hexapod(hexa8):
    res = mobility(hexa8)
    assert res.dof == 6
    assert all(w.shape[0] == 0 for w in res.chain_wrenches)


def test_twists_are_unit_screws(A):
    for t in chain_twists(A, (0.6, 0.0, -0.1)):
        omega = np.linalg.norm(t[:, :3], axis=1)
        v = np.linalg.norm(t[:, 3:], axis=1)
        assert np.allclose(np.where(omega > 0, omega, v), 1.0)


def test_screw_check_needs_one_pose(A):
    with pytest.raises(ValueError, match="one pose"):
        mobility(A, [[0.6, 0, 0], [0.6, 0, 0]])
