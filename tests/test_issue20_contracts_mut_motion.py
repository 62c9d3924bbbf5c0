"""Issue #20, contracts of kernels.motion's FK kernel (newton_prs3) on its failure paths and of the scalar
3 x 3 blocks of kernels.small3.

The earlier tests of newton_prs3 ran batches that all converge: its decisions (non-finite, diverged off the
closure at the start or after the halvings ran out, unreachable for a length <= 0, the iteration cap,
singular J_b) and its hand-back of a pose to the NumPy path never met a test. Here one batch holds every
case, and the compiled path is held bit for bit against the NumPy path (forward._newton_T on the numpy
backend) in p, status, iterations and residual, with the decided poses checked against what the
decision means (lengths reproduced, start kept, counts at the cap). A raised singularity threshold
(the same in both paths) makes J_b singular at some iterates and the motion's Newton hand poses back.

small3: adjugate3, leg_row_entry, zbg_leg_row and leg_vector called directly against NumPy's
determinant, inverse and row norms, a masked sum, the z-beta-gamma J_r, J_w of Eqs. (10), (12), and
a = R A, d = r + a - B, q = |d|, w = d / q (Eqs. 7-9).
"""

import numpy as np
import pytest

import redkin.core.linalg as linalg
import redkin.kernels.motion as km
import redkin.kernels.rail_link as krl
import redkin.kernels.small3 as small3
from redkin.kernels.backend import readonly
from conftest import on_backend
from redkin.analysis import forward
from redkin.analysis.forward import CONVERGED, DIVERGED, MAX_ITERATIONS, NON_FINITE, SINGULAR, UNREACHABLE
from redkin.chains.solve import RANK_RTOL
from test_issue20_mutation_gaps4 import SHIFT, X, Y, tilted_legs, tilted_prs_ups

N = 60
#: Rows of the batch with a chosen failure: lengths out of reach, a NaN and an infinite target, a UPS
#: length <= 0, a huge target, a start off the motion's closure.
FAR, NAN, INF, NEGATIVE, HUGE, OFF = slice(0, 10), 10, 11, 12, 13, 14


@pytest.fixture(scope="module")
def prs_ups():
    """The tilted, shifted 3-PRS-UPS model (test_issue20_mutation_gaps4) and a batch (target q (N, 4), start
    (N, 3)) with every failure of :data:`FAR` .. :data:`OFF`, the rest lengths within 10 % of a pose's."""
    from redkin.analysis.kinematics import inverse_kinematics

    model = tilted_prs_ups()
    rng = np.random.default_rng(3)
    P = rng.uniform([0.35, -0.3, -0.3], [0.55, 0.3, 0.3], (N, 3))
    q0 = inverse_kinematics(model, P)[0]
    start = P + rng.uniform(-0.05, 0.05, P.shape)
    q = q0 * rng.uniform(0.9, 1.1, q0.shape)
    q[FAR] = q0[FAR] * rng.uniform(1.3, 2.0, (10, 4))
    q[NAN, 3], q[INF, 1], q[NEGATIVE, 3], q[HUGE, 0] = np.nan, np.inf, -0.1, 1e7
    start[OFF, 0] += 0.5
    return model, q, start


def solve(model, q, start, legs, max_iter, backend, monkeypatch):
    """forward._newton_T on ``backend``: (p (N, 3), status, iterations, residual, the number of poses the
    compiled kernel handed back to the NumPy path)."""
    real, handed = forward._newton_T, []

    def spy(model, target, legs, p, tol, max_iter, fit=False, compiled_general=True):
        if not compiled_general:
            handed.append(p.shape[1])
        return real(model, target, legs, p, tol, max_iter, fit, compiled_general)

    monkeypatch.setattr(forward, "_newton_T", spy)
    p = np.ascontiguousarray(start.T)
    with np.errstate(all="ignore"):
        status, iterations, residual = on_backend(backend, lambda: spy(model, q[:, list(legs)].T.copy(), legs, p, 1e-12, max_iter))
    monkeypatch.setattr(forward, "_newton_T", real)
    return p.T, status, iterations, residual, sum(handed)


def assert_same(a, b):
    for name, x, y in zip(("p", "status", "iterations", "residual"), a[:4], b[:4]):
        np.testing.assert_array_equal(x, y, err_msg=name)


@pytest.mark.parametrize("legs", [(0, 1, 2), (1, 2, 3)])
@pytest.mark.parametrize("max_iter", [30, 3])
def test_fk_on_the_3prs_motion_decides_every_failure_as_the_numpy_path(prs_ups, legs, max_iter, monkeypatch):
    """newton_prs3 on a batch with every failure: bit for bit with the NumPy path; the kernel hands few poses
    back (some far ones with the UPS leg); an infinite slider length is non_finite, a UPS length that is
    NaN or <= 0 unreachable (never met), a start off the closure diverged (residual NaN), all at
    iteration 0 with the start kept; a converged pose reproduces the lengths; a pose at the cap took
    exactly max_iter iterations; with 30 iterations some poses halve their steps until the halvings run out (diverged after more than MAX_HALVINGS iterations)."""
    from redkin.analysis.kinematics import inverse_kinematics

    model, q, start = prs_ups
    a = solve(model, q, start, legs, max_iter, "numpy", monkeypatch)
    b = solve(model, q, start, legs, max_iter, "numba", monkeypatch)
    assert_same(a, b)
    assert b[4] < N // 4 and (b[4] > 0) == (3 in legs and max_iter == 30)  # the kernel solves most poses itself
    p, status, iterations, residual = b[:4]
    decided = {INF: NON_FINITE, OFF: DIVERGED} | ({NAN: UNREACHABLE, NEGATIVE: UNREACHABLE} if 3 in legs else {})
    for row, expected in decided.items():
        assert status[row] == expected and iterations[row] == 0, row
        np.testing.assert_array_equal(p[row], start[row])
    assert np.isnan(residual[OFF])  # no lengths off the closure
    done = status == CONVERGED
    assert done.sum() >= 5 and (residual[done] <= 1e-12).all()
    np.testing.assert_allclose(inverse_kinematics(model, p[done])[0][:, list(legs)], q[done][:, list(legs)], rtol=0, atol=1e-9)
    assert (iterations[status == MAX_ITERATIONS] == max_iter).all() and (iterations <= max_iter).all()
    assert (status == MAX_ITERATIONS).any()
    if max_iter == 30:
        assert ((status == DIVERGED) & (iterations > forward.MAX_HALVINGS)).any()  # the halvings ran out


@pytest.mark.parametrize("rtol", [1e-3, 1e-2])
def test_fk_on_the_3prs_motion_singular_and_handed_back_as_the_numpy_path(prs_ups, rtol, monkeypatch):
    """With the singularity threshold raised to 1e-3 or 1e-2 (in both paths: core.linalg.SINGULAR_RTOL, read by the
    kernels' callers, and inverse_or_singular_T's default), J_b is singular at some iterates and the
    motion's Newton leaves some iterates to the damped Gauss-Newton (the kernel hands those poses back):
    every status, bit for bit with the NumPy path; a singular pose stopped before the cap."""
    model, q, start = prs_ups
    monkeypatch.setattr(linalg, "SINGULAR_RTOL", rtol)
    monkeypatch.setattr(linalg.inverse_or_singular_T, "__defaults__", (rtol,))
    a = solve(model, q, start, (1, 2, 3), 30, "numpy", monkeypatch)
    b = solve(model, q, start, (1, 2, 3), 30, "numba", monkeypatch)
    assert_same(a, b)
    status, iterations = b[1], b[2]
    assert {CONVERGED, SINGULAR, NON_FINITE, DIVERGED, UNREACHABLE} <= set(status.tolist())
    assert MAX_ITERATIONS in status or rtol > 1e-3
    assert 0 < b[4] < N // 4
    assert (iterations[status == SINGULAR] < 30).all()


def test_fk_on_the_3prs_motion_diverges_beyond_the_bound_as_the_numpy_path(prs_ups, monkeypatch):
    """A residual beyond forward.divergence_bound is diverged. No iterate of a closed 3-PRS motion comes
    near the real bound (1e3 x the model's size), so both paths get a factor that makes it about 5 cm
    (the kernel computes the bound per solve, the NumPy path by divergence_bound): bit for bit with the
    NumPy path, and a pose whose start is closed with max |q(start) - q| beyond its bound is diverged at
    iteration 0 with the start kept (q(start) from inverse_kinematics)."""
    from redkin.analysis.kinematics import inverse_kinematics

    model, q, start = prs_ups
    legs = [1, 2, 3]
    size, _ = forward.divergence_size(model, legs)
    monkeypatch.setattr(forward, "DIVERGE_FACTOR", 0.05 / (size + 0.5))
    a = solve(model, q, start, tuple(legs), 30, "numpy", monkeypatch)
    b = solve(model, q, start, tuple(legs), 30, "numba", monkeypatch)
    assert_same(a, b)
    with np.errstate(invalid="ignore"):
        bound = forward.divergence_bound(model, legs, q[:, legs].T)
        far = np.abs(inverse_kinematics(model, start)[0][:, legs] - q[:, legs]).max(axis=1) > bound  # NaN: False
    far &= (q[:, 3] > 0) & np.isfinite(q).all(axis=1)
    assert far.sum() >= 5 and (b[1][far] == DIVERGED).all() and (b[2][far] == 0).all()
    np.testing.assert_array_equal(b[0][far], start[far])
    assert (b[1][~far] != DIVERGED).any() and (b[1] == CONVERGED).sum() >= 5


def test_fk_with_a_general_ups_leg_reproduces_the_lengths_over_one_block_and_one_pose(monkeypatch):
    """newton_prs3 with a UPS leg whose platform and base points have three non-zero coordinates (every term
    of a = R A and d = r + a - B counts; the NumPy path then agrees within rounding, not bit for bit), on
    km.BLOCK + 1 poses (a second block of one pose): the statuses of the NumPy path, the same poses within
    1e-12, and every converged pose reproduces its lengths (inverse_kinematics)."""
    from redkin.analysis.kinematics import inverse_kinematics

    model = tilted_prs_ups("general-3-PRS-UPS", (0.06, -0.4, 0.05), (0.05, -0.12, 0.03))
    n_poses = km.BLOCK + 1
    rng = np.random.default_rng(25)
    P = rng.uniform([0.35, -0.3, -0.3], [0.55, 0.3, 0.3], (n_poses, 3))
    q = inverse_kinematics(model, P)[0] * rng.uniform(0.97, 1.03, (n_poses, 4))
    start = P + rng.uniform(-0.03, 0.03, P.shape)
    a = solve(model, q, start, (1, 2, 3), 30, "numpy", monkeypatch)
    b = solve(model, q, start, (1, 2, 3), 30, "numba", monkeypatch)
    np.testing.assert_array_equal(a[1], b[1])
    done = b[1] == CONVERGED
    assert done.sum() >= n_poses // 2 and done[-1]
    np.testing.assert_allclose(b[0][done], a[0][done], rtol=0, atol=1e-12)
    np.testing.assert_allclose(inverse_kinematics(model, b[0][done])[0][:, 1:], q[done][:, 1:], rtol=0, atol=1e-10)


def test_fk_with_two_ups_legs_takes_each_its_own_points(monkeypatch):
    """newton_prs3 with two distance legs among the three solved (use = (chain 1, -1, -2)): each row is its
    own leg's (dist_A, dist_B row -1 - code): bit for bit with the NumPy path (platform points with one
    non-zero coordinate), and the converged poses reproduce both UPS lengths."""
    from redkin.analysis.kinematics import inverse_kinematics
    from redkin.chains.closed_forms import distance_leg
    from redkin.chains.motion import DerivedMotion, XYZRxRyRz
    from redkin.model import WorkspaceSettings, from_chains

    legs, home_r = tilted_legs((90.0, 200.0, 335.0))
    mo = DerivedMotion(XYZRxRyRz(), ("z", "alpha", "beta"), legs, tuple(home_r) + (0.0, 0.0, 0.0))
    ups = (distance_leg("UPS 4", "U", SHIFT + (0.0, -0.4, 0.0), (X, Y), "S", (0.0, -0.12, 0.0), (), np.eye(3), home_r),
           distance_leg("UPS 5", "U", SHIFT + (0.4, 0.0, 0.0), (X, Y), "S", (0.12, 0.0, 0.0), (), np.eye(3), home_r))
    box = WorkspaceSettings([0.35, -0.25, -0.25], [0.55, 0.25, 0.25], [0.05, 0.05, 0.05], [0.1, 0.1, 0.1])
    model = from_chains("3-PRS-2UPS", legs + ups, mo, [[-0.5, 0.8]] * 3 + [[0.1, 1.2]] * 2, tool=[0.03, -0.02, 0.1], workspace=box)
    rng = np.random.default_rng(27)
    P = rng.uniform([0.4, -0.25, -0.25], [0.5, 0.25, 0.25], (40, 3))
    q = inverse_kinematics(model, P)[0] * rng.uniform(0.99, 1.01, (40, 5))
    start = P + rng.uniform(-0.02, 0.02, P.shape)
    a = solve(model, q, start, (1, 3, 4), 30, "numpy", monkeypatch)
    b = solve(model, q, start, (1, 3, 4), 30, "numba", monkeypatch)
    assert_same(a, b)
    done = b[1] == CONVERGED
    assert done.sum() >= 30
    np.testing.assert_allclose(inverse_kinematics(model, b[0][done])[0][:, [1, 3, 4]], q[done][:, [1, 3, 4]], rtol=0, atol=1e-10)


@pytest.mark.parametrize("independent", [("z", "alpha", "beta"), ("beta", "z", "alpha"), ("x", "z", "alpha", "beta")])
def test_motion_newton_settles_within_its_step_cap_else_hands_the_pose_on(independent):
    """rail_link_motion runs at most steps = min(12, max_iter) Newton steps (steps + 1 evaluations); a pose
    not settled by then goes to the damped Gauss-Newton. With max_iter 1..3 (the scalar 3-PRS kernel, the
    array kernel on the same motion, a 2 x 2 one) on km.BLOCK + 1 poses far from the reference: bit for bit with the
    NumPy path; a settled pose took at most max_iter iterations, some exactly max_iter, and (max_iter < 3)
    some are not settled in time (max_iterations, from the Gauss-Newton)."""
    from test_issue20_mutation_gaps4 import assert_same_motion, tilted_motion

    mo = tilted_motion(independent, (90.0, 200.0, 335.0) if len(independent) == 3 else (30.0, 160.0))
    lo = {"x": -0.1, "z": 0.3, "alpha": -0.6, "beta": -0.6}
    hi = {"x": 0.2, "z": 0.7, "alpha": 0.6, "beta": 0.6}
    P = np.random.default_rng(24).uniform([lo[c] for c in independent], [hi[c] for c in independent], (km.BLOCK + 1, len(independent)))  # a last block of one pose
    for max_iter in (1, 2, 3):
        with np.errstate(invalid="ignore"):
            a, b = (on_backend(k, lambda: mo.solve_T(P.T, max_iter=max_iter)) for k in ("numpy", "numba"))
        assert_same_motion(a, b)
        done = b.status == CONVERGED
        assert (b.iterations[done] <= max_iter).all() and (done.any() or max_iter == 1)
        assert (b.iterations[done] == max_iter).any() or max_iter == 1  # settled at the cap
        assert (b.status == MAX_ITERATIONS).any() or max_iter == 3  # a pose the Newton did not settle in time


@pytest.mark.parametrize("independent", [("z", "alpha", "beta"), ("beta", "z", "alpha")])
def test_motion_newton_keeps_a_pose_with_max_abs_y_exactly_y_max(independent):
    """rail_link_motion leaves a pose to the damped Gauss-Newton where max |y| > y_max (running away), not
    where it equals y_max: at the reference pose the Newton starts on the solution (y = ref, every step
    zero), so with y_max = max |ref| it settles at iteration 0, with the next float below it is left
    (both kernels: the scalar 3-PRS one and the array one)."""
    from test_issue20_mutation_gaps4 import tilted_motion

    mo = tilted_motion(independent, (90.0, 200.0, 335.0))
    st = mo._stack
    ref = np.ascontiguousarray(mo.reference[mo.index_dependent], float)
    pT = np.ascontiguousarray(np.repeat(mo.reference[mo.index_independent][:, None], 3, axis=1))
    tb = np.sum(st.hinge * st.base, axis=1)
    y_max = np.abs(ref).max()
    assert y_max > 0
    for bound, left in ((y_max, False), (np.nextafter(y_max, 0.0), True)):
        out = km.rail_link_motion(*readonly(pT, np.array(mo.index_independent, np.int64), np.array(mo.index_dependent, np.int64),
                                            ref, st.base, st.hinge, st.platform, st.rail, st.length, tb),
                                  1e-13, 12, 1e-14, bound, 1e-10)  # readonly: the drivers' signature, compiled once
        assert out[-1].tolist() == [left] * 3
        if not left:
            assert out[5].tolist() == [CONVERGED] * 3 and out[6].tolist() == [0] * 3


def test_fk_on_the_3prs_motion_diverges_strictly_beyond_the_bound(prs_ups, monkeypatch):
    """diverged where the residual > the bound, not where it equals it: per pose, the factor that makes the
    bound (factor (size + max_j |t_j|), formed per solve in the kernel) exactly the pose's own residual at the
    start (from a run with max_iter 0) leaves it undecided there (max_iterations at max_iter 0), the largest
    factor whose bound is below it makes it diverged; as the NumPy path."""
    model, q, start = prs_ups
    legs = (1, 2, 3)
    base = solve(model, q, start, legs, 0, "numba", monkeypatch)
    residual = base[3]
    test = np.flatnonzero(np.isfinite(residual) & (base[1] == MAX_ITERATIONS))
    assert test.size >= 20
    size, _ = forward.divergence_size(model, legs)
    for i in test[:12]:
        span = size + np.max(np.abs(q[i, list(legs)]))
        f = residual[i] / span
        for _ in range(8):  # to the factor whose bound is the residual, then below it
            f = np.nextafter(f, np.inf) if f * span < residual[i] else f
        below = f
        for _ in range(8):
            below = np.nextafter(below, 0.0) if below * span >= residual[i] else below
        assert below * span < residual[i] <= f * span
        for factor, expected in ((f, MAX_ITERATIONS), (below, DIVERGED)):
            monkeypatch.setattr(forward, "DIVERGE_FACTOR", factor)
            a, b = (solve(model, q[i:i + 1], start[i:i + 1], legs, 0, k, monkeypatch) for k in ("numpy", "numba"))
            assert_same(a, b)
            assert b[1][0] == expected, (i, factor)


def test_array_motion_kernel_with_twisted_hinges_equals_the_numpy_path_and_central_differences():
    """The array motion kernel (_motion_block, _constraints: the 3-PRS motion with its coordinates named in
    another order) with hinges that have a z component (gaps6's twisted machine: t_z != 0, which the
    tilted machines lack, so the t_z terms of g and dG/dx count): bit for bit with the NumPy path, the
    frames in every hinge plane, J_r, J_w central differences (gaps4's check_motion)."""
    from redkin.chains.motion import DerivedMotion
    from test_issue20_mutation_gaps4 import check_motion
    from test_issue20_mutation_gaps6 import twisted_motion

    tw = twisted_motion()
    mo = DerivedMotion(tw.description, ("beta", "z", "alpha"), tw.chains, tuple(tw.reference))
    assert all(abs(leg.closed_form.hinge[2]) > 0.1 for leg in mo.chains)
    P = np.random.default_rng(26).uniform([-0.6, 0.3, -0.6], [0.6, 1.0, 0.6], (500, 3))
    check_motion(mo, P)


def test_slider_closes_only_in_its_hinge_plane_and_is_non_finite_on_non_finite_frames():
    """rail_link_actuation at frames built for the purpose (R a rotation about the hinge axis, J_r = I,
    J_w random): the spherical centre c = rho n + h e + off t (n = t x e in the hinge plane, normal to the
    rail). In the plane within tol (|off| <= 1e-12) the slider is s = h + mode sqrt(L^2 - rho^2) for both
    modes, value = home0 + s - slider0, row = (l^T J_r - (l x R A)^T J_w) / (l . e) with l = c - s e;
    off the plane by 2 tol or in it beyond the link's reach (rho > L): unreachable (5), a NaN value; NaN or infinite frames: non_finite (3). The
    per-pose form (rail_link_actuation_pose, newton_prs3's) gives the same value, row and status."""
    e = np.array([0.3, -0.2, 0.9])
    e /= np.linalg.norm(e)
    t = np.cross(e, [1.0, 0.0, 0.0])
    t /= np.linalg.norm(t)
    n = np.cross(t, e)
    B, A, L, home0, slider0, tol = np.array([0.05, -0.02, 0.01]), np.array([0.1, -0.04, 0.03]), 0.4, 0.25, 0.07, 1e-12
    rho = np.array([0.1, 0.3, 0.39, 0.2, 0.2, 0.2, 0.2, 0.2, 0.45])
    h = np.array([0.2, 0.3, 0.25, 0.1, 0.1, 0.1, 0.3, 0.3, 0.2])
    off = np.array([0.0, 0.5e-12, -0.5e-12, 2e-12, -2e-12, 0.0, 0.0, 0.0, 0.0])
    angle = np.linspace(-0.5, 0.5, 9)
    N = rho.size
    R = np.empty((3, 3, N))
    for s, a in enumerate(angle):  # Rodrigues about t
        K = np.cross(np.eye(3), t)
        R[..., s] = np.eye(3) + np.sin(a) * K + (1 - np.cos(a)) * K @ K
    RA = np.einsum("ijn,j->in", R, A)
    c = rho * n[:, None] + h * e[:, None] + off * t[:, None]
    r = B[:, None] + c - RA
    r[0, 6], r[2, 7] = np.nan, np.inf
    J_r = np.repeat(np.eye(3)[:, :, None], N, axis=2)
    J_w = np.random.default_rng(23).normal(size=(3, 3, N))
    for mode in (-1.0, 1.0):
        value, row, status = krl.rail_link_actuation(*readonly(r, R, J_r, J_w, B, e, t, A), L, L * L, mode, home0, slider0, tol,
                                                    RANK_RTOL)
        assert status.tolist() == [0, 0, 0, 5, 5, 0, 3, 3, 5]
        ok = status == 0
        with np.errstate(invalid="ignore"):
            s = h + mode * np.sqrt(L * L - rho * rho)
        np.testing.assert_allclose(value[ok], (home0 + s - slider0)[ok], rtol=0, atol=1e-14)
        assert np.isnan(value[~ok]).all()
        for k in np.flatnonzero(ok):
            link = c[:, k] - s[k] * e
            want = (link @ J_r[..., k] - np.cross(link, RA[:, k]) @ J_w[..., k]) / (link @ e)
            np.testing.assert_allclose(row[:, k], want, rtol=1e-11, atol=1e-13)
        # the per-pose form inside newton_prs3 (the motion's out layout: r, R, J_r, J_w row-major): the same
        geo, sc = np.array([B, e, t, A]), np.array([L, L * L, mode, home0, slider0, 0.0])
        for k in range(N):
            o = np.concatenate((np.zeros(6), r[:, k], R[..., k].ravel(), J_r[..., k].ravel(), J_w[..., k].ravel()))
            row_k = np.empty(3)
            value_k, status_k = krl.rail_link_actuation_pose(o, *readonly(geo, sc), tol, RANK_RTOL, row_k)
            assert status_k == status[k]
            np.testing.assert_array_equal([value_k, *row_k], [value[k], *row[:, k]])


# ---------------------------------------------------------------- kernels/small3.py, called directly


def test_adjugate3_is_hadamards_bound_the_determinant_and_det_times_the_inverse():
    rng = np.random.default_rng(20)
    for M in rng.normal(size=(40, 3, 3)) * rng.uniform(0.1, 10.0, (40, 1, 1)):
        had, det, *adj = small3.adjugate3(*M.ravel())
        np.testing.assert_allclose(had, np.prod(np.linalg.norm(M, axis=1)), rtol=1e-14)
        np.testing.assert_allclose(det, np.linalg.det(M), rtol=1e-12)
        np.testing.assert_allclose(np.reshape(adj, (3, 3)), np.linalg.det(M) * np.linalg.inv(M), rtol=1e-10, atol=1e-12 * had)
    had, det, *_ = small3.adjugate3(1.0, 2.0, 3.0, 2.0, 4.0, 6.0, 0.0, 0.0, 1.0)  # rows 0, 1 dependent
    assert det == 0.0 and had == pytest.approx(np.sqrt(14.0) * np.sqrt(56.0))


def test_leg_row_entry_is_the_masked_sum_of_eq_14():
    """Entry j of w^T J_r + (a x w)^T J_w with the masked entries (zr, zw True) left out, for every mask."""
    rng = np.random.default_rng(21)
    for bits in range(64):
        mask = np.array([(bits >> k) & 1 for k in range(6)], bool)
        zr, zw = np.zeros((3, 2), bool), np.zeros((3, 2), bool)
        zr[:, 1], zw[:, 1] = mask[:3], mask[3:]
        w, c, jr, jw = rng.normal(size=(4, 3))
        expected = np.sum(np.where(mask[:3], 0.0, w * jr)) + np.sum(np.where(mask[3:], 0.0, c * jw))
        got = small3.leg_row_entry(zr, zw, 1, *w, *c, *jr, *jw)
        assert got == pytest.approx(expected, rel=1e-14, abs=1e-15)
        assert small3.leg_row_entry(zr, zw, 0, *w, *c, *jr, *jw) == pytest.approx(w @ jr + c @ jw, rel=1e-14)


def test_zbg_leg_row_and_leg_vector_are_eqs_7_to_14_at_a_z_beta_gamma_pose():
    """leg_vector against a = R A, d = r + a - B, q = |d|, w = d / q and zbg_leg_row against
    w^T J_r + (a x w)^T J_w with the frames of ZBetaGamma (Eqs. 5, 6, 10, 12)."""
    from redkin.model.pose import ZBetaGamma

    rng = np.random.default_rng(22)
    p = rng.uniform([0.3, -0.7, -0.7], [0.8, 0.7, 0.7], (20, 3))
    r, R, J_r, J_w = ZBetaGamma().frames_T(p.T)
    for s in range(20):
        A, B = rng.normal(size=(2, 3)) * 0.3
        out = small3.leg_vector(*A, *B, r[1, s], r[2, s], *R[..., s].ravel())
        a = R[..., s] @ A
        d = r[:, s] + a - B
        np.testing.assert_allclose(out[:3], a, rtol=1e-14, atol=1e-16)
        np.testing.assert_allclose(out[3:6], d / np.linalg.norm(d), rtol=1e-14, atol=1e-16)
        assert out[6] == pytest.approx(np.linalg.norm(d), rel=1e-14)
        w = d / np.linalg.norm(d)
        z, beta = p[s, 0], p[s, 1]
        row = small3.zbg_leg_row(*w, *a, np.cos(beta), np.sin(beta), z * np.cos(beta), z * np.sin(beta))
        np.testing.assert_allclose(row, w @ J_r[..., s] + np.cross(a, w) @ J_w[..., s], rtol=1e-13, atol=1e-15)
