"""The compiled FK / Monte Carlo kernels (kernels.fk, fk_newton, fk_zbg; issue 12) against the NumPy reference path.

Both backends run the same algorithm; on the paper family (A, B: each platform point has one non-zero
coordinate, so the reference's BLAS products are exact) every iterate is the same double, so poses,
iterations, residuals and statuses are compared bit for bit. Models with n = 6 (the reference inverts
by LAPACK) agree to rounding: statuses exactly, poses within 1e-14 m or rad.
"""

from __future__ import annotations

import numpy as np
import pytest

import redkin
from redkin.kernels import set_backend
from redkin.kernels.backend import readonly
from redkin.analysis.forward import FK_STATUS, forward_kinematics, least_squares_pose
from redkin.analysis.kinematics import inverse_kinematics
from redkin.analysis.monte_carlo import simulate_workspace
from redkin.analysis.trajectory import simulate_trajectory
from redkin.cases.paper import paper_strategies, paper_trajectory


@pytest.fixture(autouse=True)
def _backend_from_environment():
    set_backend(None)
    yield
    set_backend(None)


def both(call):
    """call() under the NumPy reference, then under the compiled backend."""
    out = []
    for name in ("numpy", "numba"):
        set_backend(name)
        out.append(call())
    return out


def assert_same_solution(a, b, exact=True):
    assert a.status.tolist() == b.status.tolist()
    assert a.iterations.tolist() == b.iterations.tolist()
    if exact:
        np.testing.assert_array_equal(a.p, b.p)
        np.testing.assert_array_equal(a.residual, b.residual)
    else:
        np.testing.assert_allclose(a.p, b.p, rtol=0, atol=1e-14)
        np.testing.assert_allclose(a.residual, b.residual, rtol=1e-6, atol=1e-15)


def test_fk_status_per_pose_equal_bit_for_bit_on_b():
    """One batch with every kind of pose: converged, capped, singular start (z = 0), a start that
    overflows (non_finite), a run-away iterate (diverged) and a length <= 0 (unreachable)."""
    B = redkin.load_model("B")
    legs = (1, 2, 3)
    rng = np.random.default_rng(5)
    P = rng.uniform([0.2, -1.5, -1.5], [1.5, 1.5, 1.5], (400, 3))
    start = rng.uniform([0.2, -1.5, -1.5], [1.5, 1.5, 1.5], (400, 3))
    q = inverse_kinematics(B, P)[0][:, legs] * rng.uniform(0.5, 2.0, (400, 3))
    # index 10671 of this generator's 20000-pose batch diverges; its lengths and start, exactly
    q[0], start[0] = [0.9255457260993702, 0.45280537356661815, 0.22179691975142019], [0.2534908119349052, -1.4703466064836501, -0.8561517499485001]
    start[1] = [0.0, 0.0, 0.0]  # singular J_b at the start
    start[2] = [1e300, 0.0, 0.0]  # the leg lengths overflow
    q[3, 1] = -0.1  # never met
    with np.errstate(over="ignore"):  # the reference squares the overflowing start's leg vectors
        a, b = both(lambda: forward_kinematics(B, q, legs=legs, start=start, max_iter=15))
    assert_same_solution(a, b)
    assert [FK_STATUS[s] for s in a.status[:4]] == ["diverged", "singular", "non_finite", "unreachable"]
    assert {"converged", "max_iterations"} <= set(a.reason.tolist())


def test_least_squares_and_redundant_fk_equal_bit_for_bit_on_a():
    A = redkin.load_model("A")
    rng = np.random.default_rng(1)
    P = rng.uniform(*A.windows["paper"], size=(300, 3))
    q = inverse_kinematics(A, P)[0] + rng.uniform(-1e-4, 1e-4, (300, 4))  # inconsistent for 4 legs
    a, b = both(lambda: least_squares_pose(A, q, start=P))
    assert_same_solution(a, b)
    assert a.success.all()
    a, b = both(lambda: forward_kinematics(A, q, start=P))  # the same lengths are never met: unreachable
    assert_same_solution(a, b)
    assert set(a.reason.tolist()) == {"unreachable"}


def test_six_dof_models_agree_to_rounding():
    """6-UPS (a derived motion without constraining legs, x = p) and the redundant 6-UPS+1."""
    for name in ("6-UPS", "6-UPS+1"):
        m = redkin.load_model(name)
        rng = np.random.default_rng(2)
        P = m.nominal_pose() + rng.uniform(-0.01, 0.01, (200, 6))
        q = inverse_kinematics(m, P)[0] + rng.uniform(-1e-4, 1e-4, (200, m.m))
        solve = forward_kinematics if m.m == m.n else least_squares_pose
        a, b = both(lambda: solve(m, q, start=m.nominal_pose()))
        assert_same_solution(a, b, exact=False)
        assert a.success.all()


def _stats(sim):
    return sim.summary(), sim.excluded, sim.failed_solves, sim.fk_residual_max


@pytest.mark.parametrize("name", ["A", "B", "3-PRS-UPS", "6-UPS"])
def test_monte_carlo_statistics_equal_for_a_seed(name):
    m = redkin.load_model(name)
    window = m.windows.get("paper") if m.windows else None
    if window is None:
        c = m.nominal_pose()
        window = (c - 0.01, c + 0.01)
    force = (0,) if m.m > m.n else ()
    a, b = both(lambda: simulate_workspace(m, window, 60, 20, force_legs=force, seed=7))
    if name in ("A", "B", "3-PRS-UPS"):
        assert _stats(a) == _stats(b)
        np.testing.assert_array_equal(a.errors, b.errors)
        # the rotation vector of R(p_r) R(p)^T ~ I cancels: an ulp of the reference's BLAS product is 1e-12 of it
        np.testing.assert_allclose(a.rotation_rms, b.rotation_rms, rtol=1e-11)
    else:
        assert a.excluded == b.excluded and a.failed_solves == b.failed_solves and a.n_valid == b.n_valid
        np.testing.assert_allclose(a.errors, b.errors, rtol=0, atol=1e-15)
        np.testing.assert_allclose(a.rms, b.rms, rtol=1e-12)
        np.testing.assert_allclose(a.rotation_rms, b.rotation_rms, rtol=1e-11)
    np.testing.assert_array_equal(a.drawn, b.drawn)  # the draws are the same: only the solves change


def test_trajectory_table_equal_for_a_seed():
    B = redkin.load_model("B")
    t, p = paper_trajectory(B.windows["paper"], 21)
    a, b = both(lambda: simulate_trajectory(B, p, t, paper_strategies(B), runs=5, seed=3))
    assert a.table() == b.table()
    np.testing.assert_array_equal(a.errors, b.errors)


def test_backend_numpy_from_the_environment_is_honoured(monkeypatch):
    from redkin.kernels import fk

    def refuse(*args, **kwargs):
        raise AssertionError("compiled kernel called")

    monkeypatch.setattr(fk, "newton_distance", refuse)
    monkeypatch.setattr(fk, "perturbed_solves", refuse)
    B = redkin.load_model("B")
    q = inverse_kinematics(B, B.nominal_pose())[0][1:] + 1e-5
    monkeypatch.setenv("REDKIN_BACKEND", "numpy")
    assert forward_kinematics(B, q, legs=(1, 2, 3)).success
    simulate_workspace(B, B.windows["paper"], 5, 2, seed=0)
    monkeypatch.setenv("REDKIN_BACKEND", "numba")
    with pytest.raises(AssertionError, match="compiled kernel called"):
        forward_kinematics(B, q, legs=(1, 2, 3))
    with pytest.raises(AssertionError, match="compiled kernel called"):
        simulate_workspace(B, B.windows["paper"], 5, 2, seed=0)


def test_derived_motion_and_fast_state_equal_with_every_status():
    """The hinge-plane Newton of 3-PRS-UPS (kernels.motion) and its closed-form slider rows: poses far
    outside the workspace (unreachable, capped, handed to the damped Gauss-Newton) and a NaN pose too."""
    m = redkin.load_model("3-PRS-UPS")
    rng = np.random.default_rng(0)
    P = rng.uniform([-1.0, -3.2, -3.2], [2.0, 3.2, 3.2], (3000, 3))
    P[0], P[1] = [np.inf, 0.0, 0.0], [np.nan, 0.0, 0.0]
    with np.errstate(invalid="ignore"):  # the reference's reach test of the non-finite poses
        a, b = both(lambda: m.parameterisation.motion.solve_T(P.T))
    assert {0, 1, 3, 5} <= set(a.status.tolist())
    for f in ("x", "r", "R", "J_r", "J_w", "status", "iterations", "residual"):
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f), err_msg=f)
    P = rng.uniform([0.0, -1.5, -1.5], [1.0, 1.5, 1.5], (3000, 3))
    with np.errstate(invalid="ignore"):
        a, b = both(lambda: redkin.analysis.kinematics.general_state_T(m, P.T, joints=False))
    assert (a["leg_status"] != 0).any()
    for k in a:
        if k != "joints":
            np.testing.assert_array_equal(a[k], b[k], err_msg=k)


def test_fk_of_a_derived_motion_model_equal():
    m = redkin.load_model("3-PRS-UPS")
    rng = np.random.default_rng(4)
    P = rng.uniform(m.workspace.lower, m.workspace.upper, (300, 3))
    q = inverse_kinematics(m, P)[0] + rng.uniform(-1e-4, 1e-4, (300, 4))
    a, b = both(lambda: forward_kinematics(m, q[:, 1:], legs=(1, 2, 3), start=P))
    assert_same_solution(a, b)
    assert a.success.all()


@pytest.mark.parametrize("kind", ["uniform", "normal"])
def test_streamed_errors_are_the_one_shot_draw(kind):
    from redkin.analysis.joint_errors import JointErrorModel, StreamedErrors

    B = redkin.load_model("B")
    errors = JointErrorModel(kind)
    at, legs = np.array([1, 2, 5, 9, 10, 11, 17]), (1, 2, 3)
    whole = errors.draw(B, np.random.default_rng(3), (20, 4))[at][..., list(legs)]
    streamed = StreamedErrors(errors, B, np.random.default_rng(3), 20, 4, at, legs)
    parts = [streamed.rows(lo, hi) for lo, hi in ((0, 1), (1, 4), (4, 4), (4, 7))]
    np.testing.assert_array_equal(np.concatenate(parts), whole)


def test_workspace_simulation_draws_as_one_shot():
    """simulate_workspace draws its errors chunk by chunk; the errors are those of the one-shot draw of
    Algorithm 1 (poses, then every pose's errors) solved directly."""
    from redkin.analysis.joint_errors import JointErrorModel
    from redkin.analysis.monte_carlo import perturbed_tcp_solves

    A = redkin.load_model("A")
    window = ([0.3, -0.2, -0.2], [0.6, 0.2, 0.2])  # partly unreachable: the excluded poses' draws are skipped over
    sim = simulate_workspace(A, window, 40, 6, seed=11, chunk=18)
    rng = np.random.default_rng(11)
    drawn = rng.uniform(*window, size=(40, 3))
    dq = JointErrorModel().draw(A, rng, (40, 6))[..., [1, 2, 3]]
    at = np.flatnonzero(sim.exclusion == 0)
    assert 0 < at.size < 40
    np.testing.assert_array_equal(sim.drawn, drawn)
    np.testing.assert_array_equal(sim.errors, perturbed_tcp_solves(A, drawn[at], (1, 2, 3), dq[at]).e)


def test_a_nan_leg_length_is_non_finite_whichever_leg():
    """One leg's NaN residual (a NaN target is refused, so a NaN base point of the model's geometry is
    emulated by the kernel directly) is not hidden by the other legs' finite ones: non_finite."""
    from redkin.kernels import fk
    from redkin.analysis.forward import compiled_fk_plan

    set_backend("numba")
    B = redkin.load_model("B")
    code, A_k, B_k, zr, zw = compiled_fk_plan(B, (1, 2, 3))
    for leg in range(3):
        Bn = B_k.copy()
        Bn[leg, 0] = np.nan
        q = inverse_kinematics(B, B.nominal_pose())[0][1:][None]
        status, _, residual = fk.newton_distance(*readonly(code, A_k, Bn, zr, zw, q), B.nominal_pose()[None].copy(), 1e-12,
                                                 30, False, 1e3, False, 1.0, *readonly(np.array([False])), 1e-10)
        assert FK_STATUS[status[0]] == "non_finite" and np.isnan(residual[0])
        code6, A6, B6, zr6, zw6 = compiled_fk_plan(redkin.load_model("6-UPS"), tuple(range(6)))
        B6 = B6.copy()
        B6[leg, 1] = np.nan
        U = redkin.load_model("6-UPS")
        q6 = inverse_kinematics(U, U.nominal_pose())[0][None]
        status, _, residual = fk.newton_distance(*readonly(code6, A6, B6, zr6, zw6, q6), U.nominal_pose()[None].copy(), 1e-12,
                                                 30, False, 1e3, False, 1.0, *readonly(np.array([False])), 1e-10)
        assert FK_STATUS[status[0]] == "non_finite" and np.isnan(residual[0])


def test_derived_motion_in_another_coordinate_order_equal():
    """The array-generic motion kernel (any independent/dependent layout): the 3-PRS motion with its
    independent coordinates named in another order."""
    from redkin.chains.motion import DerivedMotion

    mo = redkin.load_model("3-PRS").parameterisation.motion
    other = DerivedMotion(mo.description, ("beta", "z", "alpha"), mo.chains, mo.reference)
    rng = np.random.default_rng(8)
    P = rng.uniform([-3.2, -1.0, -3.2], [3.2, 2.0, 3.2], (2000, 3))
    with np.errstate(invalid="ignore"):
        a, b = both(lambda: other.solve_T(P.T))
    assert {0, 5} <= set(a.status.tolist())
    for f in ("x", "r", "R", "J_r", "J_w", "status", "iterations", "residual"):
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f), err_msg=f)


@pytest.mark.parametrize("max_iter", [0, 1, 2, 30])
def test_monte_carlo_shared_first_pass_is_the_plain_newton(max_iter):
    """The fused Monte Carlo computes a pose's first Newton pass once for all its draws
    (kernels.fk_zbg.zbg3_start); from there every draw must give the doubles of the plain scalar Newton
    from that pose: after 0, 1 and 2 iterations (the first step exposed) and at convergence, with a
    singular start (z = 0) and a length <= 0 among the draws."""
    from redkin.core.linalg import SINGULAR_RTOL
    from redkin.kernels import fk_zbg

    B = redkin.load_model("B")
    A, Bp = (np.ascontiguousarray(x[1:], float) for x in (B.platform_points, B.base_points))
    rng = np.random.default_rng(3)
    poses = rng.uniform(*B.windows["paper"], size=(20, 3))
    poses[0] = [0.0, 0.0, 0.0]  # J_b singular at the start
    q = inverse_kinematics(B, poses)[0][:, 1:]
    for i, p in enumerate(poses):
        start = fk_zbg.zbg3_start(*readonly(A, Bp), p[0], p[1], p[2], SINGULAR_RTOL)
        for d in range(8):
            t = q[i] + rng.uniform(-1e-3, 1e-3, 3)
            if d == 7:
                t[1] = -0.01
            args = (t[0], t[1], t[2], p[0], p[1], p[2], 1e-12, max_iter, 1e3, not (t > 0).all())
            plain = fk_zbg.newton_zbg3(*readonly(A, Bp), *args, SINGULAR_RTOL, 0)  # the API's argument types (readonly)
            shared = fk_zbg.newton_zbg3_shared(*readonly(A, Bp), *args, SINGULAR_RTOL, start)
            assert plain[:2] == shared[:2]
            np.testing.assert_array_equal(plain[2:], shared[2:])


@pytest.mark.parametrize("backend", ["numpy", "numba"])
def test_trajectory_and_mode_comparison_stream_their_draws(backend):
    """simulate_trajectory draws its errors a block of runs at a time, compare_modes a block of poses at a
    time: the same numbers as one draw (a Generator fills requests in C order), so a chunk that splits the
    runs (5 runs of 21 samples, 2 per block) or the poses (3 per block) gives every figure of the one-block
    run exactly, the failed and excluded counts included."""
    from redkin.analysis.mode_comparison import compare_modes

    set_backend(backend)
    B = redkin.load_model("B")
    t, p = paper_trajectory(B.windows["paper"], 21)
    p = np.vstack((p, [[5.0, 0.0, 0.0]]))  # an unreachable sample: data, counted
    t = np.append(t, t[-1] + 0.01)
    whole, split = (simulate_trajectory(B, p, t, paper_strategies(B), runs=5, seed=3, chunk=c) for c in (None, 44))
    assert whole.table() == split.table()
    np.testing.assert_array_equal(whole.errors, split.errors)
    assert (whole.failed_solves, whole.fk_residual_max, whole.strategy_excluded) == (split.failed_solves, split.fk_residual_max, split.strategy_excluded)
    A = redkin.load_model("A")
    lo, hi = A.windows["paper"]
    window = (lo, np.asarray(hi) + [0.3, 0.0, 0.0])  # some poses out of reach
    whole, split = (compare_modes(A, window, 40, 6, seed=5, chunk=c) for c in (None, 18))
    assert whole.rows == split.rows and whole.excluded == split.excluded
    assert sum(whole.excluded.values()) > 0
    np.testing.assert_array_equal(whole.poses, split.poses)


def test_divergence_bound_counts_the_target_lengths_in_the_kernels():
    """The compiled kernels form forward.divergence_bound per solve: 1e3 (size + the largest target
    length). Lengths of 5 km from the nominal start give a residual of ~5e3 m, beyond 1e3 x size but
    inside the bound: not diverged at the start, the same statuses and iterations as the NumPy path
    (FK and the fused Monte Carlo alike)."""
    from redkin.analysis.monte_carlo import perturbed_tcp_solves

    B = redkin.load_model("B")
    q = np.array([[5e3, 5e3, 5e3], [5e3, 5e3 + 1.0, 5e3 - 1.0]])
    with np.errstate(all="ignore"):
        a, b = both(lambda: forward_kinematics(B, q, legs=(1, 2, 3), max_iter=3))
    assert a.status.tolist() == b.status.tolist() and a.iterations.tolist() == b.iterations.tolist()
    assert (a.iterations > 0).all()  # the start is not declared diverged
    poses = B.nominal_pose()[None]
    dq = np.full((1, 2, 3), 5e3)
    with np.errstate(all="ignore"):
        a, b = both(lambda: perturbed_tcp_solves(B, poses, (1, 2, 3), dq))
    assert a.code.tolist() == b.code.tolist()


def test_lockstep_lanes_that_stop_at_different_passes_are_the_scalar_newton():
    """The lockstep Newton (kernels.fk_zbg._zbg3_lockstep: LANES poses per straight-line pass, a mask for the
    decided ones) against the scalar per-pose Newton (newton_zbg3) and the NumPy path: in every block,
    lanes that converge at the start, after 1, 2 .. several passes, hit the cap, start singular, overflow,
    run away or are unreachable sit side by side (shuffled), and the last block is partial. Every lane
    must stop where its own Newton stops and keep its doubles from then on."""
    from redkin.core.linalg import SINGULAR_RTOL
    from redkin.kernels import fk, fk_zbg
    from redkin.analysis.forward import DIVERGE_FACTOR, compiled_fk_plan, divergence_size

    B = redkin.load_model("B")
    rng = np.random.default_rng(12)
    N = 2 * fk_zbg.LANES + 37
    P = rng.uniform(*B.windows["paper"], size=(N, 3))
    q = inverse_kinematics(B, P)[0][:, 1:]
    start = P.copy()
    kind = rng.integers(0, 8, N)
    scale = np.array([0.0, 1e-9, 1e-6, 1e-4, 1e-2, 0.3, 0.0, 0.0])[kind]
    start += rng.uniform(-1.0, 1.0, (N, 3)) * scale[:, None]  # 0 .. ~6 passes
    start[kind == 6] = [0.0, 0.0, 0.0]  # J_b singular at the start
    q[kind == 7, 1] = -0.05  # a length <= 0: unreachable
    start[5] = [1e300, 0.0, 0.0]  # the leg lengths overflow: non_finite
    start[np.flatnonzero(kind != 7)[3]] = [1e5, 0.0, 0.0]  # residual beyond the divergence bound: diverged
    q[9], start[9] = [0.9255457260993702, 0.45280537356661815, 0.22179691975142019], [0.2534908119349052, -1.4703466064836501, -0.8561517499485001]
    code, A, Bp, zr, zw = compiled_fk_plan(B, (1, 2, 3))
    size, absolute = divergence_size(B, (1, 2, 3))
    impossible = ~(q > 0).all(axis=1)
    for max_iter in (4, 30):  # 4: some lanes capped while others still converge
        got = P_k = start.copy()
        with np.errstate(all="ignore"):
            status, iterations, residual = fk.newton_distance(*readonly(code, A, Bp, zr, zw, q), P_k, 1e-12, max_iter, False, size,
                                                              absolute, DIVERGE_FACTOR, *readonly(impossible), SINGULAR_RTOL)
            for j in range(N):
                big = max(0.0, *q[j]) if not absolute else max(0.0, *np.abs(q[j]))
                want = fk_zbg.newton_zbg3(*readonly(A, Bp), *q[j], *start[j], 1e-12, max_iter, DIVERGE_FACTOR * (size + big),
                                       impossible[j], SINGULAR_RTOL, 0)
                assert (status[j], iterations[j]) == want[:2], j
                np.testing.assert_array_equal([residual[j], *got[j]], want[2:], err_msg=str(j))
        for lo in range(0, N, fk_zbg.LANES):  # each block mixes lanes that stop at different passes
            assert len(set(iterations[lo:lo + fk_zbg.LANES].tolist())) >= 4
        assert {FK_STATUS[c] for c in status} >= {"converged", "singular", "unreachable", "non_finite", "diverged"}
        if max_iter == 4:
            assert "max_iterations" in {FK_STATUS[c] for c in status}
    with np.errstate(all="ignore"):
        a, b = both(lambda: forward_kinematics(B, np.where(q > 0, q, 0.05), legs=(1, 2, 3), start=start, max_iter=4))
    assert_same_solution(a, b)


@pytest.mark.parametrize("max_iter", [0, 1, 2, 30])
def test_monte_carlo_lockstep_is_the_scalar_path_draw_by_draw(max_iter):
    """The fused Monte Carlo runs the draws of a block of poses, flattened, in LANES-wide lockstep Newton
    runs (a run holds draws of several poses; 7 draws per pose do not divide LANES). Each draw must give
    what the scalar path gives it (newton_zbg3_shared from its pose's zbg3_start, then zbg_errors):
    status, the NaN rows of the rejected, TCP and rotation errors and the per-pose check, bit for bit;
    draws of errors from 1e-13 m (converged at the start) to 3 cm (several passes), lengths <= 0 and a
    singular pose (z = 0) among them."""
    from redkin.core.linalg import SINGULAR_RTOL
    from redkin.kernels import fk, fk_zbg
    from redkin.analysis.forward import DIVERGE_FACTOR, divergence_size

    B = redkin.load_model("B")
    A, Bp = (np.ascontiguousarray(x[1:], float) for x in (B.platform_points, B.base_points))
    rng = np.random.default_rng(21)
    N, D = 60, 7
    poses = rng.uniform(*B.windows["paper"], size=(N, 3))
    poses[3] = [0.0, 0.0, 0.0]  # J_b singular at the start
    q = inverse_kinematics(B, poses)[0][:, 1:]
    tcp = redkin.analysis.kinematics.kinematic_state(B, poses).tcp
    scale = 10.0 ** rng.uniform(-13, -1.5, (N, D, 1))
    dq = rng.uniform(-1.0, 1.0, (N, D, 3)) * scale
    dq[5, 2, 1] = -10.0  # a length <= 0
    dq[8, :, 0] = 0.0
    dq[8, 0] = 0.0  # exactly the pose: converged at the start
    size, absolute = divergence_size(B, (1, 2, 3))
    tool = np.ascontiguousarray(B.tool, float)
    status, ok, check = np.empty((N, D), np.int8), np.empty((N, D), bool), np.empty(N)
    e, rot = np.empty((N, D, 3)), np.empty((N, D, 3))
    code, zr, zw = 0, np.zeros((3, 3), bool), np.zeros((3, 3), bool)
    with np.errstate(all="ignore"):
        fk.perturbed_solves(*readonly(code, A, Bp, zr, zw, tool, poses, q, tcp, dq), 1e-12, max_iter, False, size, absolute,
                            DIVERGE_FACTOR, SINGULAR_RTOL, status, ok, e, rot, check)
    seen = set()
    for i in range(N):
        start = fk_zbg.zbg3_start(*readonly(A, Bp), *poses[i], SINGULAR_RTOL)
        frame = fk_zbg._zbg_frame(*poses[i])
        worst = 0.0
        for d in range(D):
            t = q[i] + dq[i, d]
            bound = DIVERGE_FACTOR * (size + max(0.0, *(np.abs(t) if absolute else t)))
            st, it, chk, *p = fk_zbg.newton_zbg3_shared(*readonly(A, Bp), *t, *poses[i], 1e-12, max_iter, bound, not (t > 0).all(),
                                                    SINGULAR_RTOL, start)
            seen.add((FK_STATUS[st], it))
            assert status[i, d] == st, (i, d)
            accepted = st == 0 and np.isfinite(p).all()
            assert ok[i, d] == accepted
            if not accepted:
                assert np.isnan(e[i, d]).all() and np.isnan(rot[i, d]).all()
                continue
            worst = max(worst, chk)
            want = fk_zbg.zbg_errors(*p, tool, tcp[i], np.array(frame[2:]))
            np.testing.assert_array_equal(np.concatenate((e[i, d], rot[i, d])), want, err_msg=str((i, d)))
        assert check[i] == worst
    statuses = {s for s, _ in seen}
    assert "unreachable" in statuses and ("singular" in statuses or max_iter == 0)
    if max_iter == 30:
        assert {it for s, it in seen if s == "converged"} >= {0, 1, 2, 3}


def test_derived_motion_fk_compiled_outer_newton_equal_with_every_status(monkeypatch):
    """FK of 3-PRS-UPS by the compiled outer Newton (kernels.motion.newton_prs3: the motion's hinge-plane
    Newton, the sliders' closed form, the distance leg and the halving of iterates that leave the
    closure, per pose) against the NumPy path, bit for bit: starts far outside the workspace (diverged,
    halved, capped), lengths <= 0 (unreachable), and poses whose motion Newton does not settle at some
    iterate (handed back to the NumPy path: the kernel's fallback)."""
    import redkin.kernels.motion as km

    m = redkin.load_model("3-PRS-UPS")
    rng = np.random.default_rng(3)
    N = 2000
    P = rng.uniform(m.workspace.lower, m.workspace.upper, (N, 3))
    q = inverse_kinematics(m, P)[0][:, [1, 2, 3]]
    start = rng.uniform([-0.5, -3.5, -3.5], [1.5, 3.5, 3.5], (N, 3))
    start[: N // 2] = P[: N // 2] + rng.uniform(-0.05, 0.05, (N // 2, 3))
    q[:20, 2] = -0.1  # the UPS leg's length <= 0
    handed_back = []
    kernel = km.newton_prs3

    def spy(*args):
        out = kernel(*args)
        handed_back.append(int(out[3].sum()))
        return out

    monkeypatch.setattr(km, "newton_prs3", spy)
    with np.errstate(all="ignore"):
        a, b = both(lambda: forward_kinematics(m, q, legs=(1, 2, 3), start=start, max_iter=12))
    assert handed_back and handed_back[0] > 0  # the compiled kernel ran, and handed some poses back
    assert a.status.tolist() == b.status.tolist() and a.iterations.tolist() == b.iterations.tolist()
    np.testing.assert_array_equal(a.p, b.p)
    np.testing.assert_array_equal(a.residual, b.residual)
    assert {"converged", "max_iterations", "diverged", "unreachable"} <= set(a.reason.tolist())


def test_squared_norms_are_numpys_sum_bit_for_bit():
    """monte_carlo.squared_norms (the Monte Carlo's rotation rms) gives the doubles of np.sum(v * v, axis=-1):
    values over 40 decades, NaN and inf among them."""
    from redkin.analysis.monte_carlo import squared_norms

    rng = np.random.default_rng(9)
    v = rng.standard_normal((20000, 7, 3)) * 10.0 ** rng.uniform(-20, 20, (20000, 7, 3))
    v[0, 0, 1], v[1, 2, 0], v[2, 3, 2] = np.nan, np.inf, -np.inf
    np.testing.assert_array_equal(squared_norms(v), np.sum(v * v, axis=-1))
    assert not np.array_equal(v[..., 0] * v[..., 0] + (v[..., 1] * v[..., 1] + v[..., 2] * v[..., 2]), np.sum(v * v, axis=-1))
