"""One-pose verdicts (redkin.analysis.single_pose) against independent computations: explicit inverses for
E(S), the inverse kinematics for the stroke verdict and for forward kinematics."""

import math

import numpy as np
import pytest

from redkin.analysis.kinematics import inverse_kinematics, kinematic_state
from redkin.analysis.single_pose import pose_indices, pose_joints, pose_reachability, verified_forward_kinematics

POSE = np.array([0.6, 0.05, -0.1])  # inside A's workspace, every leg within its stroke


def test_lfni_at_a_reachable_pose_is_the_least_counterpart_error(A):
    res = pose_indices(A, POSE)
    st = kinematic_state(A, POSE)
    E = [np.linalg.norm(st.J_t @ np.linalg.inv(st.J_b[list(S)]) @ np.diag(A.theta[list(S)])) for S in res.local.subsets]
    assert res.reachable and res.reason == ""
    assert res.lfni == pytest.approx(min(E), rel=1e-10)
    assert res.best_legs == tuple(res.local.subsets[int(np.argmin(E))])
    assert res.attainable(2.5) == 2.5


def test_an_unreachable_pose_has_no_lfni_and_no_best_counterpart(A):
    pose = np.array([5.0, 0.0, 0.0])  # 5 m up: every leg far beyond its stroke
    res = pose_indices(A, pose)
    q = inverse_kinematics(A, pose)[0]
    assert np.all(q > A.strokes[:, 1])  # the independent verdict: no actuator can reach
    assert not res.reachable and res.lfni == math.inf and res.best_legs is None
    assert res.counterpart(0) is None and res.attainable(2.5) == math.inf
    assert res.reason.startswith("stroke limit violated (legs 1, 2, 3, 4)")
    assert np.isfinite(res.local.E).any()  # the geometry's values are still there, flagged as not attainable


def test_the_stroke_verdict_names_exactly_the_legs_beyond_their_range(A):
    for pose in ([0.2, 0.0, 0.0], [0.658, 0.18, -0.142], [0.319, 0.101, 0.015], POSE):  # all, leg 1, legs 2-4, none
        q = inverse_kinematics(A, np.array(pose))[0]
        beyond = tuple(int(i) for i in np.flatnonzero((q < A.strokes[:, 0]) | (q > A.strokes[:, 1])))
        reach = pose_reachability(A, np.array(pose))
        assert reach.stroke_legs == beyond
        assert reach.reachable == (not beyond)
        assert ("leg" in reach.reason) == bool(beyond)
        joints = pose_joints(A, np.array(pose))
        assert [leg.status.startswith("stroke limit violated") for leg in joints.legs] == [i in beyond for i in range(A.m)]
        assert joints.ok == (not beyond)


def test_forward_kinematics_of_the_inverse_returns_the_pose(A):
    q = inverse_kinematics(A, POSE)[0]
    legs = (3, 0, 2)  # three of the four legs, in the caller's order
    res = verified_forward_kinematics(A, q[list(legs)], legs)
    assert res.converged and res.reachable and res.status == "converged" and res.legs == legs
    np.testing.assert_allclose(res.pose, POSE, atol=1e-9)
    assert res.residual <= 1e-9 and res.inside_box


def test_inconsistent_lengths_are_not_called_converged(A):
    q = inverse_kinematics(A, POSE)[0] + np.array([1e-3, 0.0, 0.0, 0.0])  # four lengths, three coordinates
    res = verified_forward_kinematics(A, q)
    back = inverse_kinematics(A, res.pose)[0]
    assert not res.converged and not res.reachable and res.reachability is None
    assert res.residual == pytest.approx(np.max(np.abs(back - q)), rel=1e-12) and res.residual > 1e-4


def test_the_unreachable_reason_names_the_legs_that_do_not_close():
    """4-RRR at x = 0.9 m (in process; the CLI's words are tested in test_cli.py): a leg closes iff its
    platform pin is within l1 + l2 of its base pin (the triangle inequality from the legs' geometry);
    the reason names exactly the legs that cannot, counted from 1, with their names."""
    from redkin import load_model

    model = load_model("4-RRR")
    pose = np.array([0.9, 0.0, 0.0])
    far = [i for i, leg in enumerate(model.legs)
           if np.linalg.norm(pose[:2] + leg.chain.closed_form.platform_point[:2] - leg.chain.closed_form.base_point[:2])
           > leg.chain.closed_form.l1 + leg.chain.closed_form.l2]
    assert 1 < len(far) < model.m
    said = ("legs " + ", ".join(str(i + 1) for i in far) + " do not close ("
            + ", ".join(model.legs[i].name for i in far) + ": out of reach or singular)")
    reach = pose_reachability(model, pose)
    assert not reach.reachable and said in reach.reason
