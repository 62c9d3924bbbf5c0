"""Issue 20: tests for the survivors of a self-chosen mutation sample (seed 11) over chains/, explore/
and design/. Each expected value comes from a closed form, a finite difference or the documented
contract, not from the code under test."""

from dataclasses import replace

import numpy as np
import pytest

import redkin.analysis.workspace as workspace
from redkin.chains import actuation, examples, mobility, motion, solve
from redkin.chains.chain import Chain
from redkin.chains.joints import Prismatic, Revolute
from redkin.design import problem as design_problem_module
from redkin.errors import InputError, ResourceLimitError
from redkin.explore import objectives, samplers
from redkin.design import design_problem

# ---------------------------------------------------------------- chains/motion.py: the square implicit derivative


class _DuckRailLink:
    """A closed form that states the rail-link pose constraint without being a RailLinkIK: the motion is
    then reducible but not fast (:attr:`DerivedMotion.fast` asks for RailLinkIK), so its reduced solve is
    the damped Gauss-Newton with the square c x c implicit derivative dy/dp = -G_y^{-1} G_p."""

    def __init__(self, cf):
        self.cf = cf

    def solve(self, chain, R, r, tol=1e-13):
        return self.cf.solve(chain, R, r, tol=tol)

    def pose_constraints(self, r, R, J_r6, J_w6):
        return self.cf.pose_constraints(r, R, J_r6, J_w6)


def test_reduced_gauss_newton_square_derivative_matches_central_differences():
    """3-PRS with duck-typed closed forms, five poses (N != d = 3, G_y non-symmetric): J_r and J_w of the
    reduced solve against central differences of the solved r and R (h = 1e-6)."""
    fast, _ = examples.prs_ups()
    legs = tuple(replace(c, closed_form=_DuckRailLink(c.closed_form)) for c in fast.chains)
    mo = motion.DerivedMotion(fast.description, fast.independent, legs, fast.reference)
    assert mo.reducible and not mo.fast
    p = np.random.default_rng(7).uniform([0.38, -0.2, -0.2], [0.52, 0.2, 0.2], (5, 3))
    sol = mo.solve(p, method="reduced")
    assert (sol.status == solve.CONVERGED).all()
    h = 1e-6
    for j in range(3):
        e = np.zeros(3)
        e[j] = h
        plus, minus = mo.solve(p + e, method="reduced"), mo.solve(p - e, method="reduced")
        np.testing.assert_allclose(sol.J_r[:, :, j], (plus.r - minus.r) / (2 * h), atol=1e-7)
        W = (plus.R - minus.R) / (2 * h) @ np.swapaxes(sol.R, -1, -2)  # [omega x] = R' R^T
        np.testing.assert_allclose(sol.J_w[:, :, j], np.stack((W[:, 2, 1], W[:, 0, 2], W[:, 1, 0]), -1), atol=1e-7)


# ---------------------------------------------------------------- chains/actuation.py: a leg without passive joints


def test_actuation_wrench_of_a_leg_without_passive_joints_is_the_swapped_twist():
    """One actuated revolute (axis w through q), no passive joint: every wrench is reciprocal to the
    (empty) passive set, so the wrench along the actuated twist S = (w, q x w) is Pi S = (q x w, w) and
    its power (Pi S) . S = |S|^2 = 1 + |q x w|^2 (reciprocal product W . T = W[:3] T[3:] + W[3:] T[:3])."""
    q, w = np.array([0.3, -0.2, 0.5]), np.array([0.0, 0.6, 0.8])
    leg = Chain((Revolute(q, w),), np.eye(3), np.array([0.1, 0.2, 0.3]), name="R", actuated=0)
    J_s = leg.space_jacobian(np.array([[0.4], [-1.1]]))  # (2, 6, 1): the first joint's column is S at any angle
    W, power = actuation.actuation_wrench(leg, J_s)
    v = np.cross(q, w)
    np.testing.assert_allclose(W, np.tile(np.concatenate((v, w)), (2, 1)), atol=1e-15)
    np.testing.assert_allclose(power, 1.0 + v @ v, rtol=1e-14)


# ---------------------------------------------------------------- chains/mobility.py: the rank threshold


def test_platform_dof_threshold_is_relative_to_the_largest_singular_value():
    """A platform on one prismatic joint along z has 1 DOF. M = [-I_6, J] with J = (0, 0, 0, 0, 0, 1)^T:
    singular values sqrt(2) (once) and 1 (five times), so with rtol = 0.6 the threshold is 0.6 sqrt(2)
    = 0.85 < 1 and only the true null vector counts (a threshold of 0.6 x 2 = 1.2 would count all)."""
    leg = Chain((Prismatic((0.0, 0.0, 1.0)),), np.eye(3), np.zeros(3), name="P", actuated=0)
    R = np.broadcast_to(np.eye(3), (2, 3, 3))
    r = np.array([[0.0, 0.0, 0.2], [0.0, 0.0, -0.4]])
    assert mobility.platform_dof((leg,), R, r, rtol=0.6).dof.tolist() == [1, 1]
    assert mobility.platform_dof((leg,), R, r).dof.tolist() == [1, 1]


# ---------------------------------------------------------------- chains/solve.py: iterations of a decided pose


def test_iterations_count_the_trial_steps_of_stalled_and_diverged_poses():
    """Row 0: e(x) = (x, 1), J = (1, 0)^T from x = 0: J^T e = 0, so the first trial step is zero and the
    pose is stationary after it (unreachable, 1 trial step). Row 1: e(x) = x - 1e4 (x_max 1e3): the first,
    nearly undamped step lands at ~1e4 and diverges (1 trial step). max_iter caps these trial steps."""

    def residual_and_jacobian(x, index):
        e = np.zeros((x.shape[0], 2))
        J = np.zeros((x.shape[0], 2, 1))
        for k, (i, xi) in enumerate(zip(index, x[:, 0])):
            e[k] = (xi, 1.0) if i == 0 else (xi - 1e4, 0.0)
            J[k, 0, 0] = 1.0
        return e, J

    sol = solve.gauss_newton(residual_and_jacobian, np.zeros((2, 1)), x_max=1e3)
    assert sol.status.tolist() == [solve.UNREACHABLE, solve.DIVERGED]
    assert sol.iterations.tolist() == [1, 1]


# ---------------------------------------------------------------- explore/store.py: replacing a store


def test_overwrite_succeeds_when_the_old_copy_cannot_be_fully_removed(tmp_path, monkeypatch):
    """A file of the old store that cannot be deleted (a busy NFS file, here an unlink that fails) must not
    fail the replacement: the new store is already in place when the old copy is removed."""
    pytest.importorskip("zarr")
    import os

    from redkin.explore import store as st

    path = tmp_path / "s.zarr"
    st.release_lock(st.create_store(path, {"a": 1}, np.zeros((4, 2)), 2, ["gfni"], 3))
    (path / ".nfs000busy").write_text("held open elsewhere")
    real_unlink = os.unlink

    def unlink(name, *args, **kwargs):
        if os.path.basename(os.fsdecode(name)) == ".nfs000busy":
            raise OSError(16, "Device or resource busy", os.fsdecode(name))
        return real_unlink(name, *args, **kwargs)

    monkeypatch.setattr(os, "unlink", unlink)
    lock = st.create_store(path, {"a": 2}, np.ones((4, 2)), 2, ["gfni"], 3, overwrite=True)
    monkeypatch.undo()
    st.release_lock(lock)
    assert st.open_store(path).attrs["settings"] == {"a": 2}
    np.testing.assert_array_equal(st.open_store(path)["x"][:], np.ones((4, 2)))


# ---------------------------------------------------------------- explore/sweep.py: restoring the designs on resume


def test_a_missing_chunk_does_not_hide_an_edited_chunk_after_it(tmp_path):
    """Chunk x/c/0/0 (designs 1-2) deleted, chunk x/c/1/0 (designs 3-4) edited: the missing one is written
    again, the edited one is refused (design 3 differs), not skipped."""
    pytest.importorskip("zarr")
    from redkin.explore import store as st
    from redkin.explore import sweep

    path = tmp_path / "r.zarr"
    X = np.arange(12.0).reshape(6, 2)
    st.release_lock(st.create_store(path, {"a": 1}, X, 2, ["gfni"], 3))
    group = st.open_store(path, mode="r+")
    st.write_x(group, 2, X[2:4] + 0.5)
    (path / "x" / "c" / "0" / "0").unlink()
    with pytest.raises(st.StoreError, match=r"x/c/1/0 does not hold the designs .*design 3 differs"):
        sweep._restore_designs(group, path, X, 2)


# ---------------------------------------------------------------- explore/objectives.py: the FAILED reason


def test_failed_reason_is_cut_to_400_characters(B, monkeypatch):
    """An analysis error with a 1200-character message: the FAILED reason is 'RuntimeError: ...' cut
    to exactly 400 characters."""
    problem = design_problem(B)
    message = "word " * 240

    def broken(*args, **kwargs):
        raise RuntimeError(message)

    monkeypatch.setattr(workspace, "gfni", broken)
    values, _, _, status, reason = objectives.design_values(problem, problem.lambda0, ("gfni",), ("gfni",))
    assert status == objectives.FAILED and values == {"gfni": float("inf")}
    assert reason == ("RuntimeError: " + message.strip())[:400] and len(reason) == 400


# ---------------------------------------------------------------- explore/samplers.py: the grid count bound


def test_grid_count_bound_is_one_million_per_variable():
    names = ("lambda1", "lambda2", "lambda3", "lambda4")
    assert samplers.grid_counts("1000000,1,1,1", names) == (10**6, 1, 1, 1)
    with pytest.raises(InputError, match=r"^grid: expected an integer in 1\.\.10\*\*6, got '1000001'$"):
        samplers.grid_counts("1000001,1,1,1", names)


# ---------------------------------------------------------------- design/problem.py: the memory message


def test_lfni_maps_memory_refusal_uses_the_plural_verb():
    """'the LFNI maps of 100 designs x G grid samples need about ...' (a plural subject: need, not needs).
    The limit 1 MiB admits one design (~0.2 MiB, checked when the problem is made), not 100."""
    problem = design_problem_module.DesignProblem(max_memory="1M")
    with pytest.raises(ResourceLimitError, match=r"^the LFNI maps of 100 designs x \d+ grid samples need about "):
        problem.lfni_maps(np.tile(problem.lambda0, (100, 1)))
