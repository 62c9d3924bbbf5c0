"""Kinematics against independent math: finite differences, round trips, batching."""

import numpy as np
import pytest

from conftest import random_poses
from redkin.core.rotations import skew
from redkin.analysis.indices import counterpart_subsets
from redkin.analysis.forward import forward_kinematics
from redkin.analysis.kinematics import inverse_kinematics, kinematic_state, tcp_position

H = 1e-6


def central_difference(f, p, h=H):
    """d f / d p (..., out, n) by central differences at each pose of p (N, n)."""
    cols = []
    for j in range(p.shape[-1]):
        e = np.zeros(p.shape[-1])
        e[j] = h
        cols.append((f(p + e) - f(p - e)) / (2 * h))
    return np.stack(cols, axis=-1)


def angular_velocity_jacobian_fd(param, p, h=H):
    """J_w from [omega x] = R' R^T by central differences (vee of the skew part)."""
    R = param.rotation(p)
    cols = []
    for j in range(p.shape[-1]):
        e = np.zeros(p.shape[-1])
        e[j] = h
        dR = (param.rotation(p + e) - param.rotation(p - e)) / (2 * h)
        W = dR @ np.swapaxes(R, -1, -2)
        cols.append(np.stack((W[..., 2, 1], W[..., 0, 2], W[..., 1, 0]), -1))
    return np.stack(cols, axis=-1)


def rel_err(a, b):
    return np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-12)


@pytest.mark.parametrize("name", ["A", "B", "hexa8"])
def test_jacobians_match_finite_differences(name, request, rng):
    model = request.getfixturevalue(name)
    p = random_poses(model, rng, 200)
    st = kinematic_state(model, p)
    param = model.parameterisation
    assert rel_err(st.J_r, central_difference(param.position, p)) < 1e-6
    assert rel_err(st.J_w, angular_velocity_jacobian_fd(param, p)) < 1e-6
    assert rel_err(st.J_b, central_difference(lambda x: inverse_kinematics(model, x)[0], p)) < 1e-6
    assert rel_err(st.J_t, central_difference(lambda x: tcp_position(model, x), p)) < 1e-6
    # Eq. (14) in the paper's own form w^T (J_r - [a x] J_w), per pose
    paper = np.einsum("nik,nikj->nij", st.w, st.J_r[:, None] - skew(st.a) @ st.J_w[:, None])
    assert rel_err(st.J_b, paper) < 1e-12


@pytest.mark.parametrize("name", ["A", "B"])
def test_fk_of_ik_returns_pose_for_every_counterpart(name, request):
    model = request.getfixturevalue(name)
    ws = model.workspace
    axes = [np.arange(lo, hi + 1e-9, 0.05) for lo, hi in zip(ws.lower, ws.upper)]
    p = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
    q = inverse_kinematics(model, p)[0]
    for legs in counterpart_subsets(model.m, model.n):  # every sample of the box, every counterpart
        sol = forward_kinematics(model, q[:, legs], legs=legs, start=p + 0.01)
        assert sol.success.all(), (legs, sol.failures)
        assert np.max(np.abs(sol.p - p)) < 1e-10
        assert np.max(sol.residual) <= 1e-12
    # all legs, least squares, from the nominal pose
    sol = forward_kinematics(model, q)
    assert sol.success.all(), sol.failures
    assert np.max(np.abs(sol.p - p)) < 1e-10


def test_fk_six_dof_round_trip(hexa8, rng):
    from redkin.analysis.indices import local_indices

    p = random_poses(hexa8, rng, 500)
    q = inverse_kinematics(hexa8, p)[0]
    li = local_indices(hexa8, p)
    for legs in [(0, 1, 2, 3, 4, 5), (1, 2, 3, 5, 6, 7), None]:
        # a pose error of 1e-10 needs a well-conditioned counterpart (E amplifies the 1e-12 residual)
        ok = np.ones(len(p), bool) if legs is None else li.E[:, li.subsets.index(legs)] < 100
        sol = forward_kinematics(hexa8, q[ok] if legs is None else q[ok][:, legs], legs=legs, start=p[ok] + 0.002)
        assert ok.mean() > 0.9
        assert sol.success.all()
        assert np.max(np.abs(sol.p - p[ok])) < 1e-10


def test_least_squares_fk_of_inconsistent_lengths(A, rng):
    """Perturbed lengths of all 4 legs: the LS solution has zero gradient J_b^T (q(p) - q)."""
    p = random_poses(A, rng, 50)
    q = inverse_kinematics(A, p)[0] + rng.uniform(-1e-4, 1e-4, (50, 4))
    sol = forward_kinematics(A, q, start=p)
    assert not sol.success.any() and (sol.reason == "unreachable").all()  # the lengths are not met
    st = kinematic_state(A, sol.p)
    grad = np.einsum("nij,ni->nj", st.J_b, st.q - q)
    assert np.max(np.abs(grad)) < 1e-12
    assert np.all(sol.residual > 0)


def test_batched_equals_one_by_one(B, rng):
    p = random_poses(B, rng, 20)
    st = kinematic_state(B, p)
    q = st.q
    sol = forward_kinematics(B, q[:, 1:], legs=(1, 2, 3), start=p + 0.02)
    for i in range(len(p)):
        one = kinematic_state(B, p[i])
        for field in ("q", "J_b", "J_t", "tcp"):
            np.testing.assert_array_equal(getattr(one, field), getattr(st, field)[i])
        s1 = forward_kinematics(B, q[i, 1:], legs=(1, 2, 3), start=p[i] + 0.02)
        np.testing.assert_allclose(s1.p, sol.p[i], atol=1e-13)
        assert s1.iterations == sol.iterations[i]
    # leading axes are kept
    grid = p.reshape(4, 5, 3)
    assert kinematic_state(B, grid).J_b.shape == (4, 5, 4, 3)


def test_fk_reports_failure_per_pose_instead_of_raising(A):
    q_ok = inverse_kinematics(A, [0.6, 0.0, -0.1])[0][1:]
    q_bad = np.array([0.05, 0.05, 5.0])  # no assembly exists
    sol = forward_kinematics(A, np.stack([q_ok, q_bad]), legs=(1, 2, 3), max_iter=25)
    assert sol.success.tolist() == [True, False] and sol.failures == 1
    assert sol.reason[1] in ("max_iterations", "singular", "non_finite")
    assert sol.residual[1] > 1e-6


def test_fk_bad_input(A):
    with pytest.raises(ValueError, match="legs"):
        forward_kinematics(A, [0.6, 0.6], legs=(0, 1))
    with pytest.raises(ValueError, match="q: expected shape"):
        forward_kinematics(A, [0.6, 0.6], legs=(0, 1, 2))
    with pytest.raises(ValueError, match="legs: expected distinct 0-based leg indices in 0..3, got \\(0, 0, 2\\): 0 appears twice"):
        forward_kinematics(A, [0.6, 0.6, 0.6], legs=(0, 0, 2))
    with pytest.raises(ValueError, match="legs: expected distinct 0-based leg indices in 0..3, got \\(0, 1, 5\\): 5 is out of range"):
        forward_kinematics(A, [0.6, 0.6, 0.6], legs=(0, 1, 5))
    with pytest.raises(ValueError, match="non-finite"):
        forward_kinematics(A, [0.6, np.nan, 0.6], legs=(0, 1, 2))


def test_pose_bad_input(A):
    with pytest.raises(ValueError, match=r"pose: expected shape \(\.\.\., 3\)"):
        kinematic_state(A, [0.6, 0.0])
    with pytest.raises(ValueError, match="non-finite"):
        kinematic_state(A, [[0.6, 0.0, 0.0], [np.inf, 0, 0]])
    with pytest.raises(ValueError, match="pose"):
        kinematic_state(A, "zero")


def test_finite_check_sees_every_non_finite_entry_and_accepts_a_sum_that_overflows():
    """validate.finite_array decides by the sum of the entries first: inf - inf (NaN), one NaN among
    large values, and finite values whose sum overflows to inf must each get the right answer."""
    from redkin.validate import finite_array

    big = np.full((4, 3), 1e308)  # finite; its sum is inf
    assert finite_array(big, "pose", 3, "(..., 3)") is not None
    for bad, count, where in (([[np.inf, -np.inf, 0.0]], 2, "(0, 0)"), ([[1e308, 1e308, 1e308], [0.0, np.nan, 0.0]], 1, "(1, 1)"),
                              ([[0.0, 0.0, -np.inf]], 1, "(0, 2)")):
        with pytest.raises(ValueError) as err:
            finite_array(np.array(bad), "pose", 3, "(..., 3)")
        assert f"pose: {count} non-finite value(s) (NaN or inf), first at index {where}" in str(err.value)


def test_rotations_equal_the_elementary_products(A, hexa8, rng):
    """Eq. (6) R = Rx(beta) Ry(gamma); the 6-DOF pose R = Rz(psi) Ry(theta) Rx(phi)."""
    from redkin.core.rotations import rot_x, rot_y, rot_z

    p = random_poses(A, rng, 50)
    np.testing.assert_allclose(A.parameterisation.rotation(p), rot_x(p[:, 1]) @ rot_y(p[:, 2]), atol=1e-15)
    np.testing.assert_allclose(A.parameterisation.position(p)[:, 1:],
                               p[:, :1] * np.stack((-np.sin(p[:, 1]), np.cos(p[:, 1])), -1), atol=1e-15)  # Eq. (5)
    p = random_poses(hexa8, rng, 50)
    np.testing.assert_allclose(hexa8.parameterisation.rotation(p),
                               rot_z(p[:, 5]) @ rot_y(p[:, 4]) @ rot_x(p[:, 3]), atol=1e-15)
