"""The model path's accelerators (issue 10 speed) equal the general path.

* 3-PRS-UPS: :func:`redkin.analysis.kinematics.fast_state_T` (pose-last Newton on the hinge-plane constraints,
  closed-form actuator rows, no joint values) against :func:`general_state_T` with every joint value
  (closed-form leg IK of every joint, J_b rows from the solved slider coordinates), on the workspace grid
  and on a box far beyond it where the motion or a leg does not close; J_b also against central
  differences of q(p) through the fast path (independent of either formula).
* 4-RRR: the closed-form row of a planar RR leg actuated at its base (:func:`planar_rr_rows_T`) against the
  Joshi-Tsai row (:func:`redkin.chains.actuation.actuated_joint_jacobian`, screw theory) and against
  central differences of the actuator angles; its fast path (the actuator angle and row in closed form,
  no other joint value) against the general path, on the grid and far beyond it.
* tricept-4UPS: the closed-form motion of its central U-P leg (:func:`redkin.model.pose.central_up_motion_T`)
  against the general closure solve on the grid, and against docs/reference-machines.md's R = Rx Ry, r = R (0, 0, s) with
  J_r, J_w by central differences (also far from the grid, where the general solve leaves the branch).
* Reach codes of evaluate_workspace identical with the fast path switched off (3-PRS-UPS, tricept, 4-RRR).
"""

from __future__ import annotations

import numpy as np
import pytest

from redkin import inverse_kinematics, kinematic_state, load_model
from redkin.analysis import kinematics
from redkin.chains.actuation import actuated_joint_jacobian
from redkin.analysis.kinematics import fast_model, general_state_T
from redkin.analysis.workspace import PoseGrid, evaluate_workspace, workspace_grid

NAMES = ("3-PRS-UPS", "tricept-4UPS", "4-RRR")


@pytest.fixture(scope="module")
def models():
    return {name: load_model(name) for name in NAMES + ("A", "B")}


def grid_points(model, grid=None):
    return workspace_grid(model, grid).points().reshape(-1, model.n).T


def far_box(model):
    """A box three times the workspace box about its centre (poses where the motion or a leg fails);
    for 3-PRS-UPS, whose links reach far, z in [-0.5, 1.5] m and both angles in [-3, 3] rad."""
    if model.name == "3-PRS-UPS":
        return PoseGrid([-0.5, -3.0, -3.0], [1.5, 3.0, 3.0], [0.25, 0.5, 0.5])
    ws = model.workspace
    mid, half = (ws.upper + ws.lower) / 2, (ws.upper - ws.lower) / 2
    return PoseGrid(mid - 3 * half, mid + 3 * half, half / 2)


def test_fast_path_taken_only_where_it_applies(models):
    assert fast_model(models["3-PRS-UPS"]) and fast_model(models["tricept-4UPS"])
    assert fast_model(models["4-RRR"])  # an explicit pattern whose chain legs' closed forms actuate
    for name in ("A", "B"):  # the paper's machines: distance legs, their own kernels
        assert not fast_model(models[name]), name
    import dataclasses

    limited = models["4-RRR"].replace(legs=(dataclasses.replace(models["4-RRR"].legs[0], limits=((-3.0, 3.0),) * 3),)
                                      + models["4-RRR"].legs[1:])
    assert not fast_model(limited)  # joint limits need every joint value


def _assert_states_equal(general, fast):
    for key in ("motion_status", "leg_status"):
        np.testing.assert_array_equal(general[key], fast[key], err_msg=key)
    for key in ("r", "R", "tcp", "q"):
        np.testing.assert_array_equal(np.isnan(general[key]), np.isnan(fast[key]), err_msg=key)
        np.testing.assert_allclose(fast[key], general[key], rtol=0, atol=1e-12, err_msg=key)
    for key in ("J_b", "J_t", "J_r", "J_w"):
        g, f = general[key], fast[key]
        np.testing.assert_array_equal(np.isnan(g), np.isnan(f), err_msg=key)
        scale = np.nanmax(np.abs(np.nan_to_num(g)), axis=tuple(range(g.ndim - 1)))  # per pose
        assert (np.nan_to_num(np.abs(f - g)) <= 1e-9 * scale).all(), key


@pytest.mark.parametrize("name", NAMES)
def test_model_path_equals_general_path_on_the_workspace_grid(models, name):
    model = models[name]
    pT = grid_points(model)
    _assert_states_equal(general_state_T(model, pT, joints=True), general_state_T(model, pT, joints=False))


@pytest.mark.parametrize("name", ["3-PRS-UPS", "4-RRR"])
def test_fast_path_equals_general_path_where_closures_fail(models, name):
    model = models[name]
    pT = grid_points(model, far_box(model))
    general = general_state_T(model, pT, joints=True)
    fast = general_state_T(model, pT, joints=False)
    if name == "3-PRS-UPS":
        assert 0 < np.count_nonzero(general["motion_status"]) < pT.shape[1]  # the box really holds both
    assert 0 < np.count_nonzero(fast["leg_status"]) < fast["leg_status"].size
    _assert_states_equal(general, fast)


def test_prs_fast_rows_equal_central_differences_of_the_actuators(models):
    model = models["3-PRS-UPS"]
    rng = np.random.default_rng(10)
    ws = model.workspace
    p = rng.uniform(ws.lower, ws.upper, size=(40, model.n))
    h = 1e-6
    J_b = general_state_T(model, p.T, joints=False)["J_b"]  # (m, n, N)
    for j in range(model.n):
        e = np.zeros(model.n)
        e[j] = h
        fd = (inverse_kinematics(model, p + e)[0] - inverse_kinematics(model, p - e)[0]) / (2 * h)  # (N, m)
        np.testing.assert_allclose(J_b[:, j].T, fd, rtol=1e-6, atol=1e-8)


def test_4rrr_closed_form_rows_equal_joshi_tsai_and_central_differences(models):
    model = models["4-RRR"]
    pT = grid_points(model, far_box(model))
    st = kinematic_state(model, pT.T)  # every joint value
    closed = np.isfinite(st.J_b).all(axis=-1)  # (N, m)
    assert closed.any() and not closed.all()
    J_r, J_w = st.J_r, st.J_w
    for i, leg in enumerate(model.legs):
        theta = st.joints[i] - leg.chain.home_values
        ok = closed[:, i]
        ref = actuated_joint_jacobian(leg.chain, theta[ok], st.r[ok], J_r[ok], J_w[ok])
        np.testing.assert_allclose(st.J_b[ok, i], ref, rtol=1e-9, atol=1e-12 * np.abs(ref).max())
    rng = np.random.default_rng(11)
    ws = model.workspace
    p = rng.uniform(ws.lower, ws.upper, size=(40, model.n))
    h = 1e-6
    J_b = kinematic_state(model, p).J_b
    for j in range(model.n):
        e = np.zeros(model.n)
        e[j] = h
        fd = (inverse_kinematics(model, p + e)[0] - inverse_kinematics(model, p - e)[0]) / (2 * h)
        np.testing.assert_allclose(J_b[..., j], fd, rtol=1e-6, atol=1e-8)


@pytest.mark.parametrize("name", NAMES)
def test_workspace_reach_codes_identical_with_the_fast_path_off(models, name, monkeypatch):
    model = models[name]
    grids = [workspace_grid(model)] + ([far_box(model)] if name in ("3-PRS-UPS", "4-RRR") else [])
    for grid in grids:
        fast = evaluate_workspace(model, grid)
        with monkeypatch.context() as mp:
            mp.setattr(kinematics, "fast_model", lambda m: False)
            general = evaluate_workspace(model, grid)
        np.testing.assert_array_equal(fast.reason, general.reason)
        np.testing.assert_array_equal(np.isinf(fast.lfni), np.isinf(general.lfni))
        ok = np.isfinite(general.lfni)
        np.testing.assert_allclose(fast.lfni[ok], general.lfni[ok], rtol=1e-9)


def test_fast_path_is_taken_and_the_public_state_keeps_every_joint(models):
    model = models["3-PRS-UPS"]
    pT = grid_points(model)[:, :50]
    assert general_state_T(model, pT, joints=False)["joints"] == (None,) * 4  # the fast path: no joint values
    st = kinematic_state(model, pT.T)  # the public state asks for them: S and R angles of every PRS leg
    assert all(j is not None and j.shape == (50, k) for j, k in zip(st.joints[:3], (5, 5, 5)))
    assert np.isfinite(np.concatenate(st.joints[:3], axis=-1)).all()


def _rx_ry(alpha, beta):
    ca, sa, cb, sb = np.cos(alpha), np.sin(alpha), np.cos(beta), np.sin(beta)
    Rx = np.array([[1, 0, 0], [0, ca, -sa], [0, sa, ca]])
    Ry = np.array([[cb, 0, sb], [0, 1, 0], [-sb, 0, cb]])
    return Rx @ Ry


def test_tricept_motion_is_library_md_closed_form_with_central_difference_jacobians(models):
    """R = Rx(alpha) Ry(beta), r = R (0, 0, s) (docs/reference-machines.md) at grid poses and far ones such as
    (0.4, 1.4, 1.2), where the general closure solve from the reference lands on the gamma = pi branch."""
    model = models["tricept-4UPS"]
    par = model.parameterisation
    rng = np.random.default_rng(12)
    p = np.vstack([rng.uniform(model.workspace.lower, model.workspace.upper, size=(20, 3)), [[0.4, 1.4, 1.2], [0.9, -2.0, 1.0]]])
    r, R, J_r, J_w, status = par.motion_T(p.T)
    assert (status == 0).all()
    h = 1e-6
    for k, (s, a, b) in enumerate(p):
        R_ref = _rx_ry(a, b)
        np.testing.assert_allclose(R[..., k], R_ref, atol=1e-14)
        np.testing.assert_allclose(r[:, k], R_ref @ [0, 0, s], atol=1e-14)
        for j in range(3):
            e = np.zeros(3)
            e[j] = h
            (s1, a1, b1), (s0, a0, b0) = p[k] + e, p[k] - e
            R1, R0 = _rx_ry(a1, b1), _rx_ry(a0, b0)
            dr = (R1 @ [0, 0, s1] - R0 @ [0, 0, s0]) / (2 * h)
            W = (R1 - R0) / (2 * h) @ R_ref.T  # [omega x]
            np.testing.assert_allclose(J_r[:, j, k], dr, atol=1e-8)
            np.testing.assert_allclose(J_w[:, j, k], [W[2, 1], W[0, 2], W[1, 0]], atol=1e-8)
