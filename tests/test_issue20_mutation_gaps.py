"""Issue #20, "tests that can fail, on the newer modules": the assertions the blind mutation sample
found missing. Each test below fails with its named mutant applied by hand and checks the code
against a computation of its own (finite differences, the documented formula, the definition),
never against the code under test.
"""

import itertools
import math
import tomllib

import numpy as np
import pytest

from redkin.chains.joints import Cylindrical, Prismatic, Revolute, Rigid, Spherical, Universal
from redkin.chains.motion import XYZRxRyRz
from redkin.analysis.control import control_modes
from redkin.errors import ResourceLimitError
from redkin.analysis.indices import lfni
from redkin.design import design_problem
from redkin.io import ModelFileError, load_model, model_from_toml, model_to_toml
from conftest import on_backend
from redkin.analysis.kinematics import kinematic_state_T
from redkin.model.pose import PARAMETERISATIONS
from redkin.analysis.workspace import CHUNK, PoseGrid, evaluate_workspace, lfni_values_T


# ---------------------------------------------------------------- kernels/lfni.py: a sideways tool

#: Tools off the platform's z axis (every shipped model has its tool on it, where R[2, 0] and
#: R[2, 1] of the TCP's z component are multiplied by 0 and a swapped index is invisible).
SIDEWAYS = {"hexa8": [0.03, 0.04, 0.1], "B": [0.05, -0.04, 0.2]}


def _sideways(name):
    return load_model(name).replace(tool=SIDEWAYS[name])


def _poses(model, count, seed):
    """count poses (count, n) inside the middle of the model's workspace box (rotated: R is not I)."""
    ws = model.workspace
    mid, half = (ws.lower + ws.upper) / 2, (ws.upper - ws.lower) / 2
    return np.random.default_rng(seed).uniform(mid - 0.8 * half, mid + 0.8 * half, (count, model.n))


def _tcp(model, p):
    """TCP r + R tool (3,) at one pose p (n,) from the pose's frames (model/pose.py, NumPy), Eq. (16)."""
    r, R, _, _ = model.parameterisation.frames(p)
    return r + R @ model.tool


def _lengths(model, p):
    """Leg lengths q_i = |r + R A_i - B_i| (m,) at one pose p (n,), Eqs. (7)-(8)."""
    r, R, _, _ = model.parameterisation.frames(p)
    return np.linalg.norm(r + model.platform_points @ R.T - model.base_points, axis=1)


def _central(f, p, h=1e-6):
    """Central differences (k, n) of f (n,) -> (k,) at p."""
    cols = []
    for j in range(p.size):
        e = np.zeros(p.size)
        e[j] = h
        cols.append((f(p + e) - f(p - e)) / (2 * h))
    return np.stack(cols, axis=1)


def _lfni_by_differences(model, p):
    """LFNI (Eq. 26) = min_S ||J_t J_b[S]^-1 Theta_S||_F (Eq. 25) with J_t = dTCP/dp and
    J_b = dq/dp by central differences, every n-subset S of the m legs."""
    J_t = _central(lambda x: _tcp(model, x), p)
    J_b = _central(lambda x: _lengths(model, x), p)
    best = np.inf
    for S in itertools.combinations(range(model.m), model.n):
        S = list(S)
        G = J_t @ np.linalg.inv(J_b[S]) @ np.diag(model.theta[S])
        best = min(best, float(np.linalg.norm(G)))
    return best


@pytest.mark.parametrize("name", sorted(SIDEWAYS))
@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_tcp_and_tcp_jacobian_with_a_sideways_tool_equal_central_differences(name, backend):
    """kinematic_state_T's TCP = r + R tool and J_t = dTCP/dp (central differences), both backends,
    with the tool off the z axis (kills lfni.py's `tool[1] * R[2, 1]` -> `R[2, 0]`: 14 mm on hexa8)."""
    model = _sideways(name)
    P = _poses(model, 5, seed=20)
    state = on_backend(backend, lambda: kinematic_state_T(model, P.T.copy()))
    for k, p in enumerate(P):
        np.testing.assert_allclose(state["tcp"][:, k], _tcp(model, p), rtol=0, atol=1e-12)
        np.testing.assert_allclose(state["J_t"][:, :, k], _central(lambda x: _tcp(model, x), p), rtol=0, atol=1e-8)


@pytest.mark.parametrize("name", sorted(SIDEWAYS))
def test_lfni_with_a_sideways_tool_backends_agree_and_equal_central_differences(name):
    """LFNI with the sideways tool: numba = NumPy (1e-12) = the LFNI of the finite-difference
    Jacobians (1e-6) at reachable poses."""
    model = _sideways(name)
    P = _poses(model, 40, seed=21)
    fast = on_backend("numba", lambda: lfni(model, P))
    ref = on_backend("numpy", lambda: lfni(model, P))
    np.testing.assert_array_equal(np.isfinite(fast), np.isfinite(ref))
    keep = np.flatnonzero(np.isfinite(ref))[:6]
    assert keep.size == 6
    P, fast, ref = P[keep], fast[keep], ref[keep]
    np.testing.assert_allclose(fast, ref, rtol=1e-12)
    np.testing.assert_allclose(ref, [_lfni_by_differences(model, p) for p in P], rtol=1e-6)


def test_frames_array_kernel_with_platform_points_off_the_platform_plane(monkeypatch):
    """The frames-array kernel (kernels.lfni.distance_indices_T, the n = 3 path of distance-leg models
    whose frames the kernels do not compute) with joint centres off the platform plane (A_z != 0:
    every shipped model has A_z = 0, where R[., 2] A_z is multiplied by 0) and the sideways tool:
    numba = NumPy (1e-12: R A_i through BLAS in the reference) = the finite-difference LFNI.
    Kills e.g. lfni.py's `R[2, 2] * A[i, 2]` -> `R[3, 2]` in _distance_full (found by the trial run)
    and its twin in _distance_value (the value-only kernel)."""
    import dataclasses

    from redkin.analysis import fused, indices

    B = _sideways("B")
    lift = np.array([0.01, -0.02, 0.03])
    model = B.replace(legs=tuple(dataclasses.replace(leg, platform_point=leg.platform_point + lift) for leg in B.distance_legs))
    P = _poses(model, 40, seed=21)
    monkeypatch.setattr(fused, "fused_frames", lambda m: False)
    new = on_backend("numba", lambda: indices.local_indices(model, P))
    ref = on_backend("numpy", lambda: indices.local_indices(model, P))
    np.testing.assert_array_equal(new.reason_code, ref.reason_code)
    np.testing.assert_allclose(new.E, ref.E, rtol=1e-12)
    np.testing.assert_allclose(new.lfni, ref.lfni, rtol=1e-12)
    values = on_backend("numba", lambda: lfni_values_T(model, P.T.copy()))  # the value-only kernel (distance_lfni_T)
    np.testing.assert_allclose(values, ref.lfni, rtol=1e-12)
    keep = np.flatnonzero(np.isfinite(ref.lfni))[:6]
    assert keep.size == 6
    np.testing.assert_allclose(ref.lfni[keep], [_lfni_by_differences(model, p) for p in P[keep]], rtol=1e-6)


@pytest.mark.parametrize("n", [1, 2, 3, 4])
def test_general_n_error_kernels_equal_the_definition(n):
    """kernels.lfni.counterpart_errors_T and lfni_value_T called for n = 1..4 (the public paths send
    n = 3 to the adjugate kernels, so _inverse_small's n = 3 branch had no test: the trial run's
    survivor `inv[0, 2]` -> `inv[1, 2]`, a stale scratch entry): E(S) = ||J_t J_b[S]^-1 Theta_S||_F,
    EX/EY/EZ its row norms and LFNI = min_S E(S) from np.linalg.inv, 1e-10 relative."""
    from redkin.kernels.backend import readonly
    from redkin.kernels.lfni import counterpart_errors_T, lfni_value_T

    rng = np.random.default_rng(n)
    m, N = n + 1, 9
    J_b, J_t = rng.normal(size=(m, n, N)), rng.normal(size=(3, n, N))
    theta = rng.uniform(0.5, 2.0, m)
    legs = np.array(list(itertools.combinations(range(m), n)), np.int64)
    E, E_dir = counterpart_errors_T(*readonly(J_b, J_t, theta, legs, 1e-12))
    value = lfni_value_T(*readonly(J_b, J_t, theta, legs, 1e-12))
    for p in range(N):
        G = [J_t[:, :, p] @ np.linalg.inv(J_b[S, :, p]) @ np.diag(theta[S]) for S in legs]
        np.testing.assert_allclose(E[:, p], [np.linalg.norm(g) for g in G], rtol=1e-10)
        np.testing.assert_allclose(E_dir[:, :, p], [np.linalg.norm(g, axis=1) for g in G], rtol=1e-10)
        assert value[p] == pytest.approx(min(np.linalg.norm(g) for g in G), rel=1e-10)


# ---------------------------------------------------------------- kernels/fk_newton.py: the frame kernel's buffers


def _reference_frames(code, p):
    """(r, R, J_r, J_w) of parameterisation code ``code`` at p (n,): model/pose.py's patterns and
    chains.motion.XYZRxRyRz (code 5), NumPy."""
    from redkin.kernels.fk_newton import FRAMES

    par = XYZRxRyRz() if FRAMES[code] == "xyz-RxRyRz" else PARAMETERISATIONS[FRAMES[code]]()
    return par.frames(p)


N_OF = {0: 3, 1: 6, 2: 3, 3: 3, 4: 4, 5: 6}


@pytest.mark.parametrize("code", sorted(N_OF))
def test_frame_kernel_overwrites_nan_buffers_with_the_reference_frames(code):
    """kernels.fk_newton.frames into NaN-filled r, R, J_r, J_w gives model/pose.py's frames exactly and J_r, J_w
    = the central differences of r and of R (omega x = dR R^T); kills dropping `Jw[:, :] = 0`
    (and `Jr[:, :] = 0`), which only failed by chance through uninitialised memory."""
    from redkin.kernels.fk_newton import frames

    n = N_OF[code]
    p = np.random.default_rng(code).uniform(-0.4, 0.4, n) + np.array([0.0, 0.0, 0.5] + [0.0] * (n - 3))
    r, R, Jr, Jw = np.full(3, np.nan), np.full((3, 3), np.nan), np.full((3, n), np.nan), np.full((3, n), np.nan)
    frames(code, p, r, R, Jr, Jw)
    ref = _reference_frames(code, p)
    for got, want in zip((r, R, Jr, Jw), ref):
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-15)
    np.testing.assert_allclose(Jr, _central(lambda x: _reference_frames(code, x)[0], p), atol=1e-8)
    dR = [(_reference_frames(code, p + h)[1] - _reference_frames(code, p - h)[1]) / 2e-6 for h in 1e-6 * np.eye(n)]
    omega = np.stack([np.array([W[2, 1], W[0, 2], W[1, 0]]) for W in (d @ R.T for d in dR)], axis=1)
    np.testing.assert_allclose(Jw, omega, atol=1e-8)


# ---------------------------------------------------------------- chains/joints.py: screws


def _screws_by_differences(joint, h=1e-6):
    """(n_coords, 6) (omega, v) of d/dtheta_i exp(theta) at theta = 0 (T = I there, so the
    derivative is [S_i] itself: omega = vee(dR), v = dr), central differences."""
    rows = []
    for i in range(joint.n_coords):
        e = np.zeros(joint.n_coords)
        e[i] = h
        (Rp, rp), (Rm, rm) = joint.exp(e), joint.exp(-e)
        W = (Rp - Rm) / (2 * h)
        rows.append(np.concatenate(([W[2, 1], W[0, 2], W[1, 0]], (rp - rm) / (2 * h))))
    return np.array(rows).reshape(joint.n_coords, 6)


def test_rigid_link_has_no_screw():
    """A rigid link: no coordinate, screws (0, 6) floats (kills joints.py's `np.zeros((0, 6))` mutants),
    and its exp is the identity frame."""
    S = Rigid().screws
    assert S.shape == (0, 6) and S.dtype == np.float64
    assert Rigid().n_coords == 0
    R, r = Rigid().exp(np.zeros(0))
    np.testing.assert_array_equal(R, np.eye(3))
    np.testing.assert_array_equal(r, np.zeros(3))


POINT = np.array([0.3, -0.2, 0.5])
AXIS = np.array([1.0, 2.0, 2.0]) / 3.0


@pytest.mark.parametrize("joint, expected", [
    (Revolute(POINT, AXIS), [np.r_[AXIS, -np.cross(AXIS, POINT)]]),  # MR Eq. 3.69: v = -omega x q
    (Prismatic(AXIS), [np.r_[0, 0, 0, AXIS]]),  # MR Eq. 3.70
    (Universal(POINT, ((1, 0, 0), (0, 1, 0))), [np.r_[1, 0, 0, 0, 0.5, 0.2], np.r_[0, 1, 0, -0.5, 0, 0.3]]),
    (Spherical(POINT), [np.r_[1, 0, 0, 0, 0.5, 0.2], np.r_[0, 1, 0, -0.5, 0, 0.3], np.r_[0, 0, 1, -0.2, -0.3, 0]]),
    (Cylindrical(POINT, AXIS), [np.r_[AXIS, -np.cross(AXIS, POINT)], np.r_[0, 0, 0, AXIS]]),
], ids=["R", "P", "U", "S", "C"])
def test_joint_screws_equal_their_definition_and_the_derivative_of_exp(joint, expected):
    """screws (n_coords, 6) = the screw axes written from the definition (omega, q x omega) / (0, d),
    and = d exp / d theta_i at the reference (central differences)."""
    S = joint.screws
    assert S.shape == (joint.n_coords, 6)
    np.testing.assert_allclose(S, np.array(expected, float), rtol=0, atol=1e-15)
    np.testing.assert_allclose(S, _screws_by_differences(joint), rtol=0, atol=1e-8)


# ---------------------------------------------------------------- chains/closed_forms.py: the dead method


def test_rail_link_ik_has_no_dead_pose_last_constraint():
    """RailLinkIK.pose_constraints_T had no caller (RailLinkStack.pose_constraints_T serves the
    pose-last path): removed, so no untested copy of the hinge-plane formula is left."""
    from redkin.chains.closed_forms import RailLinkIK, RailLinkStack

    assert not hasattr(RailLinkIK, "pose_constraints_T")
    assert hasattr(RailLinkIK, "pose_constraints") and hasattr(RailLinkStack, "pose_constraints_T")


def test_rail_link_stack_equals_the_per_leg_constraints_and_their_differences():
    """The pose-last path left, RailLinkStack.pose_constraints_T of the 3-PRS legs: G = each leg's
    pose_constraints g, dG/dx = dg/dx, and dg/dx = the central differences of g along the 6-D
    description x (alpha, beta, gamma: R = Rx Ry Rz) at random poses."""
    from redkin.chains.closed_forms import RailLinkStack

    legs = [c.closed_form for c in load_model("3-PRS").parameterisation.motion.chains]
    stack = RailLinkStack.of(legs)
    X = np.random.default_rng(5).uniform(-0.3, 0.3, (4, 6)) + [0, 0, 0.35, 0, 0, 0]
    desc = XYZRxRyRz()
    r, R, J_r6, J_w6 = desc.frames(X)
    G, dG = stack.pose_constraints_T(r.T.copy(), np.moveaxis(R, 0, -1).copy(), np.moveaxis(J_r6, 0, -1).copy(),
                                     np.moveaxis(J_w6, 0, -1).copy())
    for l, leg in enumerate(legs):
        g, dg = leg.pose_constraints(r, R, J_r6, J_w6)
        np.testing.assert_allclose(G[l], g[:, 0], rtol=0, atol=1e-15)
        np.testing.assert_allclose(np.moveaxis(dG[l], -1, 0), dg[:, 0], rtol=0, atol=1e-15)
        for k, x in enumerate(X):
            value = lambda y: leg.pose_constraints(*desc.frames(y[None]))[0][0]  # noqa: E731
            np.testing.assert_allclose(dg[k], _central(value, x), rtol=0, atol=1e-8)


# ---------------------------------------------------------------- design/problem.py: min_reachable at its boundary


def _with_constraints(model, constraints):
    return model.replace(design={**model.design, "constraints": constraints})


def test_min_reachable_equal_to_the_achieved_fraction_is_feasible():
    """Reachable fractions are k/N: min_reachable = k/N exactly (k, N counted here) is met, the
    next float above is not (kills design/problem.py's `>=` -> `>`)."""
    m = load_model("4-RRR")
    x = np.array([0.7, 1.12, 1.5])  # small base, large platform: part of the box is out of reach
    reachable = evaluate_workspace(design_problem(m).model(x)).reachable
    k, N = int(np.count_nonzero(reachable)), reachable.size
    assert 0 < k < N
    exact = k / N
    for limit, feasible in ((exact, True), (math.nextafter(exact, 1.0), False), (math.nextafter(exact, 0.0), True)):
        P = design_problem(_with_constraints(m, {"min_reachable": limit}))
        _, report = P.evaluate(x)
        assert report["feasible"] is feasible, limit
        assert bool(np.isfinite(P.gfni_values(x[None])[0])) is feasible


def test_min_reachable_one_on_a_fully_reachable_model_is_feasible():
    """3-PRS-UPS reaches every sample of its box (N/N = 1.0): min_reachable = 1.0 holds."""
    m = load_model("3-PRS-UPS")
    P = design_problem(_with_constraints(m, {"min_reachable": 1.0}))
    _, report = P.evaluate(P.lambda0)
    assert report["reachable"] == 1.0 and report["feasible"] is True


# ---------------------------------------------------------------- analysis/control.py: the memory estimate with m != n


def test_control_modes_memory_refusal_threshold_with_more_legs_than_coordinates():
    """control_modes refuses exactly above the documented estimate, here for model A (m 4 != n 3,
    s 4): per sample 8 (2 (n + 4 s + m + 1) + 4) + 2 m + 8 (workspace) + 8 n + 4 (s + 8) + 2 s + 8
    (control) and 1400 B per sample of one chunk. The limit equal to it passes, one byte less is
    refused (kills analysis/control.py's control_bytes_per_sample(m, n, s) called with m and n swapped: 8 B
    more per sample)."""
    model = load_model("A")
    grid = PoseGrid([0.5, -0.1, -0.1], [0.7, 0.1, 0.1], [0.1, 0.1, 0.1])
    m, n, s = 4, 3, 4
    N = grid.size
    assert (model.m, model.n, N) == (m, n, 27)
    per_sample = 8 * (2 * (n + 4 * s + m + 1) + 4) + 2 * m + 8 + 8 * n + 4 * (s + 8) + 2 * s + 8
    threshold = N * per_sample + 1400 * min(N, CHUNK)
    assert control_modes(model, grid, max_memory=threshold).region.any()
    with pytest.raises(ResourceLimitError, match="the control-mode grid of 27 samples"):
        control_modes(model, grid, max_memory=threshold - 1)


# ---------------------------------------------------------------- design.variables: a component index one past the end


def _with_variable(model, path):
    text = model_to_toml(model).replace(
        "[design.constraints]",
        f'[design.variables.v]\ndefault = 1.0\nlower = 0.5\nupper = 1.5\nscale = ["{path}"]\n\n[design.constraints]')
    return model_from_toml(text)


def test_design_path_component_index_one_past_the_end_is_a_model_file_error():
    """A 4-RRR platform point has 3 numbers: platform[3] is the last, platform[4] (one past the
    end, 0-based 3 = len) is refused with the model-file error, not an IndexError (kills design.variables.path_targets'
    `0 <= i < len(node)` -> `<=`); the list index legs[4] / legs[5] likewise."""
    m = load_model("4-RRR")
    assert [len(leg["platform"]) for leg in tomllib.loads(model_to_toml(m))["legs"]] == [3] * 4
    design_problem(_with_variable(m, "legs[1].platform[3]"))  # accepted
    design_problem(_with_variable(m, "legs[4].platform[1]"))
    with pytest.raises(ModelFileError, match=r"'legs\[1\]\.platform\[4\]': index 4 does not name a number"):
        design_problem(_with_variable(m, "legs[1].platform[4]"))
    with pytest.raises(ModelFileError, match=r"index 0 does not name a number"):
        design_problem(_with_variable(m, "legs[1].platform[0]"))
    with pytest.raises(ModelFileError, match=r"index 5 outside 1\.\.4"):
        design_problem(_with_variable(m, "legs[5].platform[1]"))
