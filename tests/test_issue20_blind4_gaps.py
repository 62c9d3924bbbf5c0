"""Issue 20: the real survivors of the blind mutation sample drawn with seed 1798091973 (on f0c7217)."""

from __future__ import annotations

import dataclasses

import numpy as np

from redkin.analysis import trajectory
from redkin.analysis.joint_errors import JointErrorModel


def test_trajectory_table_without_a_validity_mask_counts_every_time_sample():
    """trajectory.py:142 (e.shape[1] -> e.shape[2] survived): with no mask every one of the T samples is
    valid (T = 5 here, not the 3 error components)."""
    rng = np.random.default_rng(4)
    R, T = 3, 5
    errors = rng.normal(scale=1e-4, size=(1, R, T, 3))
    strat = trajectory.Strategy("legs 1,2,3", subset=(0, 1, 2))
    res = trajectory.TrajectorySimulation(
        model="B", t=np.linspace(0.0, 1.0, T), poses=np.zeros((T, 3)), strategies=(strat,), subsets=((0, 1, 2),),
        choice=np.zeros((1, T), int), errors=errors, failed_solves=0, fk_residual_max=0.0,
        error_model=JointErrorModel(), seed=0, runs=R)
    row = res.table()[0]
    assert row["valid_samples"] == T
    rms = np.sqrt(np.mean(errors[0] ** 2, axis=1))  # (R, 3): rms over time per run
    np.testing.assert_allclose([row["rms_x"], row["rms_y"], row["rms_z"]], rms.mean(axis=0), rtol=1e-12)
    masked = dataclasses.replace(res, valid=np.ones((1, T), bool))
    assert masked.table()[0] == row


def test_a_chain_home_rotation_is_checked_to_1e_9():
    """chains/chain.py:25 (_ORTHONORMAL_TOL 1e-9 -> 1e-5 survived): R off orthonormal by 2e-9 (eps = 1e-9 on a diagonal) is refused,
    by 8e-10 accepted."""
    import pytest

    from redkin.chains import chain as chain_module
    from redkin.errors import InputError

    for eps, ok in ((4e-10, True), (1e-9, False), (1e-7, False)):
        R = np.eye(3)
        R[0, 0] += eps  # R^T R - I = 2 eps + eps^2 on the diagonal
        if ok:
            chain_module.Chain((), R, np.zeros(3))
        else:
            with pytest.raises(InputError, match="not orthonormal"):
                chain_module.Chain((), R, np.zeros(3))


def test_planar_rr_closed_form_row_with_the_elbow_off_the_base_plane():
    """chains/closed_forms.py:249 (the Rodrigues term (1 - c)(z . e0) z, '-' -> '+' survived): an RRR leg
    whose elbow and platform joint sit above the base joint (still about base Z) gets the closed form,
    and its actuator row equals the general leg IK's Joshi-Tsai row."""
    from redkin.chains import Chain, Revolute
    from redkin.chains import closed_forms as cf
    from redkin.chains.actuation import actuated_joint_jacobian
    from redkin.chains.ik import solve_leg_ik

    z = (0.0, 0.0, 1.0)
    joints = (Revolute((0.5, 0.5, 0.0), z), Revolute((0.52, 0.05, 0.05), z), Revolute((0.07, 0.07, 0.1), z))
    chain = cf.with_closed_form(Chain(joints, np.eye(3), np.zeros(3), actuated=0))
    assert isinstance(chain.closed_form, cf.PlanarRRIK)
    rng = np.random.default_rng(8)
    N = 12
    x, y, phi = rng.uniform(-0.05, 0.05, N), rng.uniform(-0.05, 0.05, N), rng.uniform(-0.2, 0.2, N)
    R = np.zeros((N, 3, 3))
    R[:, 0, 0], R[:, 0, 1], R[:, 1, 0], R[:, 1, 1], R[:, 2, 2] = np.cos(phi), -np.sin(phi), np.sin(phi), np.cos(phi), 1.0
    r = np.stack([x, y, np.zeros(N)], axis=1)
    J_r = np.broadcast_to(np.array([[1.0, 0, 0], [0, 1.0, 0], [0, 0, 0]]), (N, 3, 3))
    J_w = np.broadcast_to(np.array([[0.0, 0, 0], [0, 0, 0], [0, 0, 1.0]]), (N, 3, 3))
    general = solve_leg_ik(chain, R, r)
    assert (general.status == 0).all()
    want = actuated_joint_jacobian(chain, general.theta, r, J_r, J_w)  # (N, 3)
    theta_1, _ = chain.closed_form.proximal_T(np.moveaxis(R, 0, -1), r.T)
    got = chain.closed_form.actuator_row_T(chain, theta_1, r.T, np.moveaxis(R, 0, -1), np.moveaxis(J_r, 0, -1),
                                           np.moveaxis(J_w, 0, -1))
    np.testing.assert_allclose(got.T, want, rtol=1e-10, atol=1e-12)


def test_rail_link_passive_joints_read_zero_at_the_reference():
    """chains/closed_forms.py:482 (home_values 0.0 -> 1.0 survived): the hinge and the spherical joint of a
    rail-link leg are 0 at the reference configuration (docs/model-files.md: the reference is their zero)."""
    from redkin.chains import examples

    _, legs = examples.prs_ups()
    for leg in legs[:3]:  # the PRS legs
        np.testing.assert_array_equal(leg.home_values[1:], 0.0)
        assert leg.home_values[0] > 0


def test_value_only_lfni_n3_computes_the_pose_past_the_last_full_block():
    """kernels/lfni.py:331 (lfni_value_n3_T's block count, - 1 -> - 2 survived): BLOCK + 1 poses, the last
    one too, equal to the NumPy path (exact and lean forms)."""
    from conftest import on_backend
    from redkin.analysis import indices
    from redkin.kernels import lfni

    rng = np.random.default_rng(2)
    N = lfni.BLOCK + 1
    J_b = rng.normal(size=(4, 3, N))
    J_t = rng.normal(size=(3, 3, N))
    theta = np.ones(4)
    subsets = indices.counterpart_subsets(4, 3)
    want = on_backend("numpy", lambda: indices.lfni_value_T(J_b, J_t, theta, subsets))
    for lean in (False, True):
        got = on_backend("numba", lambda: indices.lfni_value_T(J_b, J_t, theta, subsets, lean=lean))
        np.testing.assert_allclose(got, want, rtol=1e-13)


def test_value_kernel_scratch_is_the_sum_of_its_arrays():
    """kernels/lfni_zbg.py:51 ('*' -> '/' survived): one task of _value_blocks allocates Z (BLOCK), F and G
    (15 x BLOCK each), J_b (m x 3 x BLOCK), norms (m x BLOCK), X and Y (P x 3 x BLOCK each) and four rows of
    BLOCK: 8 bytes each. Four legs, six pairs: 89 088 B (the docstring's 89 kB)."""
    from redkin.kernels import lfni_zbg

    B = lfni_zbg.BLOCK
    for m, P in ((4, 6), (5, 10), (3, 3)):
        floats = B * (1 + 2 * 15 + 3 * m + m + 2 * 3 * P + 4)
        assert lfni_zbg.task_scratch_bytes(m, P) == 8 * floats
    assert lfni_zbg.task_scratch_bytes(4, 6) == 89_088


def test_sliding_max_equals_the_direct_scan_for_every_window_length():
    """kernels/gfni_compiled.py:80 (the suffix blocks' end test (i + 1) % w -> (i - 1) % w survived: the
    same for w = 2, wrong from w = 3): Van Herk / Gil-Werman against the direct scan, NaN as +inf, both
    the parallel and the serial kernel, lengths that are and are not multiples of w."""
    from redkin.kernels import gfni_compiled as gc

    rng = np.random.default_rng(6)
    for k in (7, 9, 12):
        x = rng.normal(size=(k, 5))
        x[rng.random(x.shape) < 0.1] = np.nan
        scan = np.where(np.isnan(x), np.inf, x)
        for w in range(1, 6):
            want = np.stack([scan[i : i + w].max(axis=0) for i in range(k - w + 1)])
            np.testing.assert_array_equal(gc.sliding_max_axis0(x, w), want)
            np.testing.assert_array_equal(gc.sliding_max_axis0_serial(x, w), want)


def test_trajectory_table_with_exactly_one_valid_sample_has_statistics():
    """trajectory.py:145 (n_valid > 0 -> > 1 survived, seed 1798093577): one valid sample is enough for
    the means over it (the standard error over runs needs two runs, not two samples)."""
    rng = np.random.default_rng(5)
    R, T = 4, 3
    errors = np.full((1, R, T, 3), np.nan)
    errors[0, :, 1] = rng.normal(scale=1e-4, size=(R, 3))  # only sample 2 is valid
    valid = np.array([[False, True, False]])
    res = trajectory.TrajectorySimulation(
        model="B", t=np.linspace(0.0, 1.0, T), poses=np.zeros((T, 3)), strategies=(trajectory.Strategy("legs 1,2,3", subset=(0, 1, 2)),),
        subsets=((0, 1, 2),), choice=np.zeros((1, T), int), errors=errors, failed_solves=0, fk_residual_max=0.0,
        error_model=JointErrorModel(), seed=0, runs=R, valid=valid)
    row = res.table()[0]
    assert row["valid_samples"] == 1
    np.testing.assert_allclose(row["rms_x"], np.mean(np.abs(errors[0, :, 1, 0])), rtol=1e-12)  # rms of one sample
    np.testing.assert_allclose(row["mean_length"], np.mean(np.linalg.norm(errors[0, :, 1], axis=-1)), rtol=1e-12)


def test_compiled_design_maps_refuse_a_non_positive_ratio_like_the_reference():
    """design/problem.py:97 ('and' -> 'or' survived, seed 1798093577): a finite but non-positive lambda
    must leave the fast joint-centre path for family_points' error, on the compiled path too."""
    import pytest

    from conftest import on_backend
    from redkin.design.problem import DesignProblem

    problem = DesignProblem()
    bad = problem.lambda0.copy()
    bad[2] = -0.3
    for backend in ("numpy", "numba"):
        with pytest.raises(ValueError, match="lambda"):
            on_backend(backend, lambda: problem.lfni_maps(bad[None]))
