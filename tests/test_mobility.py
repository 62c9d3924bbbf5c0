"""Screw-theory mobility check (Eqs. 1-4)."""

import numpy as np
import pytest

from redkin.core.screws import DELTA
from redkin.mobility import chain_twists, mobility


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


def test_gamma_zero_is_a_constraint_singularity(A):
    """At gamma = 0 the constraint of chains 2 and 4 becomes the common couple: 4 instantaneous DOF."""
    assert mobility(A, (0.6, 0.1, 0.0)).dof == 4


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
