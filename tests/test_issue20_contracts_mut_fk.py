"""Contracts of the compiled FK kernels (kernels.fk, fk_newton, fk_zbg) that the earlier tests left open (issue 20).

The earlier tests run the paper family (A, B), whose platform and base points have mostly zero
coordinates, and the parameterisations that models ship with; here: geometry with every coordinate
non-zero and distinct (the arrays views into NaN-padded storage, so a read past a row shows), the
pose codes no shipped model uses (x-y-phi, xyz, xyz-phi), every size of the small solver with its
singularity test exactly at the threshold, every returned field (status, iterations, residual, per-draw
codes and errors) on converging, capped, singular, overflowing, run-away and unreachable solves, and the
branches of the block kernels that the batched entry points never dispatch to.
Golden values: the NumPy reference path (REDKIN_BACKEND numpy), numpy.linalg, the NumPy
parameterisations, or a second kernel whose bit-for-bit agreement is documented.
"""

from __future__ import annotations

import numpy as np
import pytest

from conftest import on_backend

import redkin
from redkin.kernels import fk, fk_newton, fk_zbg, set_backend
from redkin.kernels.backend import readonly
from redkin.core.linalg import SINGULAR_RTOL
from redkin.analysis.forward import (DIVERGE_FACTOR, FK_STATUS, compiled_fk_plan, divergence_size, forward_kinematics,
                                     least_squares_pose)
from redkin.analysis.kinematics import inverse_kinematics
from redkin.analysis.monte_carlo import perturbed_tcp_solves
from redkin.model import Leg, Manipulator, WorkspaceSettings
from redkin.model.pose import PARAMETERISATIONS

HUGE = 1.5e308  # a target length whose Newton step overflows (the bound, 1e3 (size + HUGE), is +inf)


@pytest.fixture(autouse=True)
def _backend_from_environment():
    set_backend(None)
    yield
    set_backend(None)


def both(call):
    """call() under the NumPy reference, then under the compiled backend (overflow warnings silenced)."""
    with np.errstate(all="ignore"):
        return [on_backend(name, call) for name in ("numpy", "numba")]


def padded(X):
    """X (k, 3) as the first k rows of a (k + 1, 3) array whose last row is NaN: an index past X reads NaN."""
    store = np.full((X.shape[0] + 1, 3), np.nan)
    store[:-1] = X
    return store[:-1]


def skew_points(k, seed):
    """(A, B) (k, 3) [m]: platform points on ~0.3 m, base points on ~1 m, every coordinate non-zero and distinct."""
    rng = np.random.default_rng(seed)
    u = 2 * np.pi * np.arange(k) / k + rng.uniform(-0.2, 0.2, k)
    A = np.column_stack((0.3 * np.cos(u + 0.4), 0.3 * np.sin(u + 0.4), rng.uniform(0.05, 0.15, k) * (-1) ** np.arange(k)))
    B = np.column_stack((np.cos(u), np.sin(u), rng.uniform(-0.3, -0.1, k)))
    A += rng.uniform(0.01, 0.03, (k, 3))
    B += rng.uniform(0.01, 0.03, (k, 3))
    return np.round(A * 1024) / 1024, np.round(B * 1024) / 1024  # dyadic: B_i - A_i + A_i - B_i is exactly 0


def machine(par, k, seed=0):
    """k UPS legs on :func:`skew_points`, parameterisation ``par`` (a name of PARAMETERISATIONS)."""
    A, B = skew_points(k, seed)
    legs = tuple(Leg(f"leg {i + 1}", "UPS", B[i], A[i], [0.05, 3.0]) for i in range(k))
    n = PARAMETERISATIONS[par]().n
    ws = WorkspaceSettings(*(np.full(n, v) for v in (-0.1, 0.1, 0.05, 0.1)))
    return Manipulator(f"skew-{par}-{k}", legs, PARAMETERISATIONS[par](), tool=[0.05, -0.02, 0.1], workspace=ws)


def skew_B():
    """Model B with its platform and base points moved off the paper's symmetric geometry (all coordinates non-zero)."""
    B = redkin.load_model("B")
    dA, dB = skew_points(len(B.legs), 11)
    legs = tuple(Leg(l.name, l.joints, l.base_point + 0.1 * dB[i], l.platform_point + 0.1 * dA[i], l.stroke, l.base_axes,
                     l.platform_axes, l.label) for i, l in enumerate(B.distance_legs))
    return B.replace(legs=legs, tool=np.array([0.04, -0.03, 0.12]))  # a tool offset along every axis


def assert_close_solutions(a, b):
    assert a.status.tolist() == b.status.tolist()
    assert a.iterations.tolist() == b.iterations.tolist()
    fin = np.isfinite(a.p)
    assert np.array_equal(fin, np.isfinite(b.p))
    np.testing.assert_allclose(b.p[fin], a.p[fin], rtol=1e-9, atol=1e-12)
    assert np.array_equal(np.isfinite(a.residual), np.isfinite(b.residual))
    ok = np.isfinite(a.residual)
    np.testing.assert_allclose(b.residual[ok], a.residual[ok], rtol=1e-7, atol=1e-12)


# ---------------------------------------------------------------- fk.rms_over_draws


def test_rms_over_draws_counts_the_finite_draws_of_each_component_apart():
    rng = np.random.default_rng(4)
    e = rng.normal(size=(4, 9, 3)) * [1e-3, 1e-2, 1e-1]  # the components of different sizes
    e[0, 2, 0], e[0, 3, 1], e[0, 4, 2], e[0, 5, 2] = np.nan, np.nan, np.nan, np.inf
    e[1, :5, 2] = np.nan
    e[2, :, 1] = np.nan  # no finite y: NaN, the others still counted
    e[3] = np.nan
    got = fk.rms_over_draws(e)
    sq = e * e
    want = np.empty((4, 4))
    for c in range(3):
        for i in range(4):
            ok = np.isfinite(sq[i, :, c])
            want[i, c] = np.sqrt(sq[i, ok, c].mean()) if ok.any() else np.nan
    t = sq.sum(axis=-1)
    for i in range(4):
        ok = np.isfinite(t[i])
        want[i, 3] = np.sqrt(t[i, ok].mean()) if ok.any() else np.nan
    np.testing.assert_allclose(got, want, rtol=1e-14)
    assert np.isnan(got[2, 1]) and np.isnan(got[3]).all() and np.isfinite(got[2, [0, 2]]).all()


# ---------------------------------------------------------------- fk_newton.solve and frames


@pytest.mark.parametrize("n", [1, 2, 3, 4, 6])
def test_solve_every_size_and_its_singularity_test_at_the_threshold(n):
    """step = -M^-1 rhs (numpy.linalg) for n = 1, 2, 3 (closed forms) and 4, 6 (elimination with a pivot
    needed in the first column); singular exactly when |det M| <= rtol prod_i |row_i| (rtol just above /
    below that ratio), on a zero column and on a non-finite right-hand side."""
    rng = np.random.default_rng(30 + n)
    M = rng.normal(size=(n, n)) + np.diag(rng.uniform(1.0, 2.0, n))
    if n > 3:
        M[0, 0] = 1e-3  # the first pivot must come from another row
    rhs = rng.normal(size=n)
    step, work = np.empty(n), np.empty((n, n + 1))
    assert not fk_newton.solve(M, rhs, step, work, SINGULAR_RTOL)
    np.testing.assert_allclose(step, -np.linalg.solve(M, rhs), rtol=1e-12, atol=1e-14)
    ratio = abs(np.linalg.det(M)) / np.prod(np.linalg.norm(M, axis=1))
    assert not fk_newton.solve(M, rhs, step, work, ratio * (1 - 1e-9))
    assert fk_newton.solve(M, rhs, step, work, ratio * (1 + 1e-9))
    bad = rhs.copy()
    bad[-1] = np.inf
    assert fk_newton.solve(M, bad, step, work, SINGULAR_RTOL)
    Z = M.copy()
    Z[:, n // 2] = 0.0
    assert fk_newton.solve(Z, rhs, step, work, SINGULAR_RTOL)


@pytest.mark.parametrize("code", range(6))
def test_frames_of_every_code_are_the_numpy_parameterisations(code):
    from redkin.chains.motion import XYZRxRyRz

    par = XYZRxRyRz() if code == 5 else PARAMETERISATIONS[fk_newton.FRAMES[code]]()
    n = 6 if code == 5 else par.n
    p = np.random.default_rng(code).uniform(-1.0, 1.0, n) + 0.1 * np.arange(1, n + 1)
    r, R, Jr, Jw = np.full(3, np.nan), np.full((3, 3), np.nan), np.full((3, n), np.nan), np.full((3, n), np.nan)
    fk_newton.frames(code, p, r, R, Jr, Jw)
    want = par.frames_T(p[:, None])
    for got, ref in zip((r, R, Jr, Jw), want):
        np.testing.assert_allclose(got, np.asarray(ref)[..., 0], rtol=0, atol=1e-15)


# ---------------------------------------------------------------- FK on machines off the paper geometry


def _poses_with_every_status(model, legs, rng, count=40):
    """(q (N, k), start (N, n)): converging starts, far starts (capped at 2 iterations), a zero-length leg
    at the start (singular), an overflowing start (non_finite), a run-away start (diverged), a length <= 0."""
    n = model.n
    P = rng.uniform(-0.08, 0.08, (count, n))
    q = inverse_kinematics(model, P)[0][:, legs]
    start = P + rng.uniform(-1.0, 1.0, (count, n)) * np.where(np.arange(count) % 2, 1e-3, 0.05)[:, None]
    A, B = model.platform_points[legs[0]], model.base_points[legs[0]]
    start[0] = 0.0
    start[0, :3] = (B - A)[:3] if model.parameterisation.name != "x-y-phi" else [*(B - A)[:2], 0.0]
    if model.parameterisation.name == "x-y-phi":  # planar: a zero leg needs A_z = B_z
        start[0] = P[0]
    start[1, 0] = 1e300
    start[2, 0] = 1e5
    q[3, 1] = -0.01
    return q, start


@pytest.mark.parametrize("par,k", [("xyz", 3), ("xyz", 4), ("x-y-phi", 3), ("x-y-phi", 5), ("xyz-phi", 4), ("xyz-phi", 5),
                                   ("xyz-fixed-angles", 6), ("xyz-fixed-angles", 7)])
def test_fk_of_every_generic_code_equals_the_numpy_path_field_by_field(par, k):
    model = machine(par, k, seed=k)
    legs = tuple(range(k))
    set_backend("numba")
    assert compiled_fk_plan(model, legs)[0] == fk_newton.FRAMES.index(par)
    q, start = _poses_with_every_status(model, legs, np.random.default_rng(k))
    for max_iter in (2, 30):
        a, b = both(lambda: forward_kinematics(model, q, legs=legs, start=start, max_iter=max_iter))
        assert_close_solutions(a, b)
        statuses = set(a.reason.tolist())
        assert {"non_finite", "diverged", "unreachable"} <= statuses
        assert ("max_iterations" if max_iter == 2 else "converged") in statuses
        if k > model.n:
            a, b = both(lambda: least_squares_pose(model, q + 1e-4 * np.sin(np.arange(k)), legs=legs, start=start,
                                                   max_iter=max_iter))
            assert_close_solutions(a, b)
            if max_iter == 30:
                assert "converged" in set(a.reason.tolist())
    assert "singular" in set(a.reason.tolist()) or par == "x-y-phi"


@pytest.mark.parametrize("par,k", [("xyz", 3), ("xyz-phi", 5), ("xyz-fixed-angles", 6)])
def test_perturbed_solves_of_generic_codes_equal_the_numpy_path(par, k):
    """The fused Monte Carlo's generic path (kernels.fk._perturbed_block): per-draw codes, TCP and rotation
    errors (NaN where refused), the largest check, with converged, refused (length <= 0, overflowing) draws."""
    model = machine(par, k, seed=k + 1)
    rng = np.random.default_rng(k)
    poses = rng.uniform(-0.08, 0.08, (7, model.n))
    dq = rng.uniform(-1.0, 1.0, (7, 5, k)) * 10.0 ** rng.uniform(-9, -3, (7, 5, 1))
    dq[1, 2, 0] = -10.0
    dq[2, 1] = HUGE
    dq[3, 0] = 0.0
    dq[4, 3, 1] = -inverse_kinematics(model, poses[4])[0][1]  # a length of exactly 0: unreachable
    a, b = both(lambda: perturbed_tcp_solves(model, poses, tuple(range(k)), dq))
    assert a.code[4, 3] == b.code[4, 3] != 0
    assert a.code.tolist() == b.code.tolist()
    assert len(set(a.code.ravel().tolist())) >= 2 and (a.code == 0).sum() >= 20
    np.testing.assert_allclose(b.e, a.e, rtol=0, atol=1e-13)
    np.testing.assert_allclose(b.rotation, a.rotation, rtol=0, atol=1e-12)
    assert np.array_equal(np.isnan(a.e), np.isnan(b.e)) and np.array_equal(np.isnan(a.rotation), np.isnan(b.rotation))
    assert b.fk_residual_max == pytest.approx(a.fk_residual_max, rel=1e-6, abs=1e-15)


# ---------------------------------------------------------------- the z-beta-gamma kernels off the paper geometry


def test_fk_and_monte_carlo_of_a_skewed_paper_machine_equal_the_numpy_path():
    model = skew_B()
    legs = (1, 2, 3)
    rng = np.random.default_rng(9)
    P = rng.uniform(*model.windows["paper"], size=(60, 3))
    q = inverse_kinematics(model, P)[0][:, legs]
    start = P + rng.uniform(-1.0, 1.0, (60, 3)) * np.where(np.arange(60) % 3, 1e-4, 0.1)[:, None]
    start[0] = 0.0
    start[1, 0] = 1e300
    start[2, 0] = 1e5
    q[3, 1] = -0.01
    q[5] = HUGE
    for max_iter in (1, 30):
        a, b = both(lambda: forward_kinematics(model, q, legs=legs, start=start, max_iter=max_iter))
        assert_close_solutions(a, b)
        assert {"singular", "non_finite", "diverged", "unreachable"} <= set(a.reason.tolist())
    poses = P[:12]
    dq = rng.uniform(-1.0, 1.0, (12, 6, 3)) * 10.0 ** rng.uniform(-9, -2, (12, 6, 1))
    dq[1, 2, 0] = -10.0
    dq[2, 1] = HUGE
    dq[3, 0] = 0.0
    dq[4, 3, 2] = -inverse_kinematics(model, poses[4])[0][legs[2]]  # a length of exactly 0: unreachable
    a, b = both(lambda: perturbed_tcp_solves(model, poses, legs, dq))
    assert a.code[4, 3] == b.code[4, 3] != 0
    assert a.code.tolist() == b.code.tolist()
    np.testing.assert_allclose(b.e, a.e, rtol=0, atol=1e-13)
    np.testing.assert_allclose(b.rotation, a.rotation, rtol=0, atol=1e-12)
    assert b.fk_residual_max == pytest.approx(a.fk_residual_max, rel=1e-6, abs=1e-15)


def _skew_plan():
    A, B = skew_points(3, 5)
    return padded(A), padded(B)


def _zbg_cases(A, B, rng, N):
    """(targets (N, 3), starts (N, 3), impossible (N,)) with every status of newton_zbg3 among them."""
    P = np.column_stack((rng.uniform(0.6, 1.2, N), rng.uniform(-0.4, 0.4, N), rng.uniform(-0.4, 0.4, N)))
    q = np.empty((N, 3))
    for j in range(N):
        frame = fk_zbg._zbg_frame(*P[j])
        r = np.array([0.0, frame[0], frame[1]])
        R = np.array(frame[2:]).reshape(3, 3)
        q[j] = np.linalg.norm(r + A @ R.T - B, axis=1)
    scale = np.array([0.0, 1e-9, 1e-5, 1e-3, 0.1])[np.arange(N) % 5]
    start = P + rng.uniform(-1.0, 1.0, (N, 3)) * scale[:, None]
    start[0] = 0.0  # J_b singular
    start[1, 0] = 1e300  # non_finite
    start[2, 0] = 1e5  # diverged
    q[3, 1] = -0.01  # unreachable
    q[4, 2] = np.nan  # non_finite target
    q[5] = HUGE  # the step overflows: singular
    return q, start, ~(q > 0).all(axis=1)


def test_lockstep_scalar_and_generic_newton_agree_on_skewed_geometry():
    """On A, B with every coordinate non-zero (views of NaN-padded storage): the lockstep FK
    (fk.newton_distance), the scalar Newton (fk_zbg.newton_zbg3) and the generic per-pose Newton of code 0
    (fk_newton.newton_one) agree on every field, bit for bit, and the block kernel's
    z-beta-gamma branch (fk._newton_block, which newton_distance never sends this case to) too."""
    A, B = _skew_plan()
    rng = np.random.default_rng(2)
    N = fk_zbg.LANES + 9
    q, start, impossible = _zbg_cases(A, B, rng, N)
    size = float(np.max(np.linalg.norm(A, axis=1)) + np.max(np.linalg.norm(B, axis=1)))
    zr, zw = PARAMETERISATIONS["z-beta-gamma"]().structural_zeros
    zr, zw = np.ascontiguousarray(zr, bool), np.ascontiguousarray(zw, bool)
    for max_iter in (0, 2, 30):
        P = start.copy()
        status, iterations, residual = fk.newton_distance(*readonly(0, A, B, zr, zw, q), P, 1e-12, max_iter, False, size, False,
                                                          DIVERGE_FACTOR, *readonly(impossible), SINGULAR_RTOL)
        P2 = start.copy()
        st2, it2, res2 = (np.empty(N, np.int8), np.empty(N, np.int32), np.empty(N))
        fk._newton_block(0, N, 0, *readonly(A, B, zr, zw, q), P2, 1e-12, max_iter, False, size, False, DIVERGE_FACTOR,
                         *readonly(impossible), SINGULAR_RTOL, st2, it2, res2)
        assert status.tolist() == st2.tolist() and iterations.tolist() == it2.tolist()
        np.testing.assert_array_equal(residual, res2)
        np.testing.assert_array_equal(P, P2)
        n, k = 3, 3
        scratch = (np.empty(3), np.empty((3, 3)), np.empty((3, n)), np.empty((3, n)), np.empty((k, 3)), np.empty((k, 3)),
                   np.empty(k), np.empty(k), np.empty((k, n)), np.empty((n, n)), np.empty(n), np.empty(n), np.empty((n, n + 1)))
        for j in range(N):
            bound = DIVERGE_FACTOR * (size + max(0.0, *q[j])) if not np.isnan(q[j]).any() else np.nan
            want = fk_zbg.newton_zbg3(*readonly(A, B), *q[j], *start[j], 1e-12, max_iter, bound, impossible[j], SINGULAR_RTOL, 0)
            assert (status[j], iterations[j]) == want[:2], j
            np.testing.assert_array_equal([residual[j], *P[j]], want[2:], err_msg=str(j))
            p = start[j].copy()
            other = fk_newton.newton_one(0, *readonly(A, B, zr, zw), q[j], p, 1e-12, max_iter, False, bound, impossible[j],
                                         SINGULAR_RTOL, *scratch)
            assert other[:2] == want[:2], j  # newton_zbg3 is newton_one(code 0) written out: the same doubles
            np.testing.assert_array_equal([other[2], *p], want[2:], err_msg=str(j))
        codes = {FK_STATUS[s] for s in status}
        assert {"non_finite", "diverged", "unreachable", "converged"} <= codes
        assert max_iter == 30 or "max_iterations" in codes
        if max_iter:
            assert "singular" in codes
            assert status[5] == fk_newton.SINGULAR and iterations[5] == 0  # the overflowing step


@pytest.mark.parametrize("max_iter", [0, 1, 30])
def test_shared_first_pass_lockstep_and_block_monte_carlo_agree_on_skewed_geometry(max_iter):
    """newton_zbg3_shared (pass 0 from zbg3_start) is newton_zbg3 from the pose on every field, the
    overflowing step (status singular after 0 iterations) included; the fused Monte Carlo's lockstep
    (fk.perturbed_solves) equals its scalar block kernel (fk._perturbed_block, z-beta-gamma branch: not
    dispatched to by perturbed_solves) on every output, on skewed geometry."""
    A, B = _skew_plan()
    rng = np.random.default_rng(6)
    Np, D = 9, 6
    poses = np.column_stack((rng.uniform(0.6, 1.2, Np), rng.uniform(-0.4, 0.4, Np), rng.uniform(-0.4, 0.4, Np)))
    poses[0] = 0.0  # J_b singular
    q = np.empty((Np, 3))
    tcp = np.empty((Np, 3))
    tool = np.array([0.05, -0.02, 0.1])
    for j in range(Np):
        frame = fk_zbg._zbg_frame(*poses[j])
        r = np.array([0.0, frame[0], frame[1]])
        R = np.array(frame[2:]).reshape(3, 3)
        q[j] = np.linalg.norm(r + A @ R.T - B, axis=1)
        tcp[j] = r + R @ tool
    dq = rng.uniform(-1.0, 1.0, (Np, D, 3)) * 10.0 ** rng.uniform(-12, -2, (Np, D, 1))
    dq[1, 0] = 0.0
    dq[2, 1, 1] = -10.0
    dq[3, 2] = HUGE
    dq[4, 3, 0] = np.nan
    size = float(np.max(np.linalg.norm(A, axis=1)) + np.max(np.linalg.norm(B, axis=1)))
    seen = set()
    for i in range(Np):
        start = fk_zbg.zbg3_start(*readonly(A, B), *poses[i], SINGULAR_RTOL)
        for d in range(D):
            t = q[i] + dq[i, d]
            bound = DIVERGE_FACTOR * (size + max(0.0, *t)) if not np.isnan(t).any() else np.nan
            args = (*t, *poses[i], 1e-12, max_iter, bound, not (t > 0).all())
            plain = fk_zbg.newton_zbg3(*readonly(A, B), *args, SINGULAR_RTOL, 0)
            shared = fk_zbg.newton_zbg3_shared(*readonly(A, B), *args, SINGULAR_RTOL, start)
            assert plain[:2] == shared[:2], (i, d)
            np.testing.assert_array_equal(plain[2:], shared[2:])
            seen.add((FK_STATUS[plain[0]], plain[1]))
    assert ("unreachable", 0) in seen and (("singular", 0) in seen or max_iter == 0)
    zr = zw = np.zeros((3, 3), bool)
    outs = []
    for kernel in ("lockstep", "block"):
        status, ok, check = np.empty((Np, D), np.int8), np.empty((Np, D), bool), np.empty(Np)
        e, rot = np.empty((Np, D, 3)), np.empty((Np, D, 3))
        args = (*readonly(0, A, B, zr, zw, tool, poses, q, tcp, dq), 1e-12, max_iter, False, size, False, DIVERGE_FACTOR,
                SINGULAR_RTOL, status, ok, e, rot, check)
        if kernel == "lockstep":
            fk.perturbed_solves(*args)
        else:
            fk._perturbed_block(0, Np, *args)
        outs.append((status, ok, check, e, rot))
    for x, y in zip(*outs):
        np.testing.assert_array_equal(x, y)
    status, ok, check, e, rot = outs[0]
    assert status[3, 2] == (fk_newton.SINGULAR if max_iter else fk_newton.MAX_ITERATIONS)  # the overflowing step
    assert not ok[3, 2] and np.isnan(e[3, 2]).all() and np.isnan(rot[3, 2]).all()
    if max_iter == 30:
        assert ok.sum() >= 30 and (check[ok.any(axis=1)] > 0).all()
        # the TCP error of an accepted draw, independently: tcp - (r + R tool) at the returned pose
        t = q[5] + dq[5, 0]
        p = fk_zbg.newton_zbg3(*readonly(A, B), *t, *poses[5], 1e-12, 30, 1e3, False, SINGULAR_RTOL, 0)[3:]
        frame = fk_zbg._zbg_frame(*p)
        R = np.array(frame[2:]).reshape(3, 3)
        np.testing.assert_allclose(e[5, 0], tcp[5] - (np.array([0.0, frame[0], frame[1]]) + R @ tool), rtol=0, atol=1e-15)


# ---------------------------------------------------------------- the divergence bound, exactly at its threshold


def _start_residual(code, A, B, t, p):
    """max_i |q_i(p) - t_i| [m] at the start p, from the NumPy parameterisation (code 0 z-beta-gamma, 3 xyz)."""
    par = PARAMETERISATIONS[fk_newton.FRAMES[code]]()
    r, R = (np.asarray(x)[..., 0] for x in par.frames_T(np.asarray(p, float)[:, None])[:2])
    return float(np.max(np.abs(np.linalg.norm(r + A @ R.T - B, axis=1) - t)))


@pytest.mark.parametrize("absolute", [False, True])
def test_divergence_bound_decides_exactly_at_factor_size_plus_the_largest_target(absolute):
    """Each solve's bound is factor (size + max(0, max_j t_j)) (max_j |t_j| when ``absolute``): with factor a
    hair below res0 / (size + that max) the start residual res0 is beyond it (diverged after 0
    iterations, the start's residual), a hair above it is not (Newton steps). In the lockstep and the generic
    FK kernel, the block kernel's z-beta-gamma branch, and both fused Monte Carlo paths; targets all below 1 m,
    one above, and (``absolute``, FK only: a length <= 0 is unreachable before any bound) one negative."""
    A, B = _skew_plan()
    size = 1.3
    z3 = np.zeros((3, 3), bool)
    cases = [(0, [0.55, 0.7, 0.62], [3.0, 0.1, -0.2]), (0, [0.8, 1.9, 0.9], [4.0, 0.2, 0.1]), (3, [0.5, 0.6, 0.7], [0.2, 0.1, 3.5])]
    if absolute:
        cases += [(0, [-2.5, 0.7, 0.6], [3.0, 0.1, -0.2]), (3, [0.5, -3.0, 0.7], [0.2, 0.1, 3.5])]
    for code, t, p in cases:
        t, p = np.array([t]), np.array([p], float)
        res0 = _start_residual(code, A, B, t[0], p[0])
        big = max(0.0, *(np.abs(t[0]) if absolute else t[0]))
        f0 = res0 / (size + big)
        for factor, diverged in ((f0 * (1 - 1e-9), True), (f0 * (1 + 1e-9), False)):
            P = p.copy()
            st, it, res = fk.newton_distance(*readonly(code, A, B, z3, z3, t), P, 1e-12, 5, False, size, absolute, factor,
                                             *readonly(np.zeros(1, bool)), SINGULAR_RTOL)
            got = [(st[0], it[0])]
            if code == 0:
                st2, it2, res2 = np.empty(1, np.int8), np.empty(1, np.int32), np.empty(1)
                fk._newton_block(0, 1, 0, *readonly(A, B, z3, z3, t), p.copy(), 1e-12, 5, False, size, absolute, factor,
                                 *readonly(np.zeros(1, bool)), SINGULAR_RTOL, st2, it2, res2)
                got.append((st2[0], it2[0]))
            if (t > 0).all():
                for kernel in (fk.perturbed_solves, lambda *a: fk._perturbed_block(0, 1, *a)):
                    status, ok, check = np.empty((1, 1), np.int8), np.empty((1, 1), bool), np.empty(1)
                    e, rot = np.empty((1, 1, 3)), np.empty((1, 1, 3))
                    kernel(*readonly(code, A, B, z3, z3, np.zeros(3), p, t, np.zeros((1, 3)), np.zeros((1, 1, 3))), 1e-12, 5,
                           False, size, absolute, factor, SINGULAR_RTOL, status, ok, e, rot, check)
                    got.append((status[0, 0], it[0]))  # the iterations are not returned: those of the FK kernel
            for s, i in got:
                if diverged:
                    assert (s, i) == (fk_newton.DIVERGED, 0), (code, t, factor)
                else:  # it steps, every kernel to the same status
                    assert i >= 1 and s == st[0], (code, t, factor)
            if diverged:
                assert res[0] == pytest.approx(res0, rel=1e-12)


def test_use_threads_runs_one_thread_below_parallel_min_and_the_pool_from_it():
    import numba

    from redkin.kernels.backend import threads

    before = numba.get_num_threads()
    pool = max(1, min(threads(), numba.config.NUMBA_NUM_THREADS))
    try:
        for work, want in ((0, 1), (fk.PARALLEL_MIN - 1, 1), (fk.PARALLEL_MIN, pool), (None, pool)):
            numba.set_num_threads(numba.config.NUMBA_NUM_THREADS if want == 1 else 1)  # the call must change it
            fk.use_threads(work)
            assert numba.get_num_threads() == want, work
    finally:
        numba.set_num_threads(before)



def test_apply_threads_reads_numbas_count_back_per_thread():
    """backend.apply_threads sets what numba has for the calling thread, whoever set it last (fk.use_threads,
    numba itself): after a one-thread call behind its back a large call gets the pool again; a worker
    thread of share_among_threads runs one thread while the caller keeps its count."""
    import threading

    import numba

    from redkin.kernels.backend import PARALLEL_MIN_POSES, apply_threads, share_among_threads, threads

    before = numba.get_num_threads()
    pool = max(1, min(threads(), numba.config.NUMBA_NUM_THREADS))
    try:
        apply_threads(PARALLEL_MIN_POSES)
        numba.set_num_threads(1)
        assert apply_threads(PARALLEL_MIN_POSES) == pool and numba.get_num_threads() == pool
        fk.use_threads(0)
        apply_threads(PARALLEL_MIN_POSES)
        assert numba.get_num_threads() == pool
        seen, lock = [], threading.Lock()

        def work(items):
            for _ in items:
                with lock:
                    seen.append((threading.get_ident(), numba.get_num_threads()))

        share_among_threads(work, range(8), 2)
        assert len(seen) == 8 and {k for _, k in seen} == {1} and numba.get_num_threads() == pool
    finally:
        numba.set_num_threads(before)

# ---------------------------------------------------------------- tol and rtol, exactly at their thresholds


def _start_jacobian_ratio(code, A, B, p):
    """|det J_b| / prod_i |row_i of J_b| at p (Eq. 14: rows w_i^T J_r + (a_i x w_i)^T J_w), from the NumPy parameterisation."""
    par = PARAMETERISATIONS[fk_newton.FRAMES[code]]()
    r, R, Jr, Jw = (np.asarray(x)[..., 0] for x in par.frames_T(np.asarray(p, float)[:, None]))
    a = A @ R.T
    d = r + a - B
    w = d / np.linalg.norm(d, axis=1)[:, None]
    J = w @ Jr + np.cross(a, w) @ Jw
    return abs(np.linalg.det(J)) / np.prod(np.linalg.norm(J, axis=1))


def _every_kernel(code, A, B, t, p, tol, max_iter, rtol):
    """[(status, iterations or None)] of one solve by every kernel that runs it (code 0: lockstep FK, block
    kernel, scalar, shared first pass, both Monte Carlo paths; code 3: generic FK and Monte Carlo)."""
    z3 = np.zeros((3, 3), bool)
    t2, p2 = np.array([t]), np.array([p], float)
    st, it, _ = fk.newton_distance(*readonly(code, A, B, z3, z3, t2), p2.copy(), tol, max_iter, False, 1.3, False, DIVERGE_FACTOR,
                                   *readonly(np.zeros(1, bool)), rtol)
    out = [(st[0], it[0])]
    if code == 0:
        s2, i2, r2 = np.empty(1, np.int8), np.empty(1, np.int32), np.empty(1)
        fk._newton_block(0, 1, 0, *readonly(A, B, z3, z3, t2), p2.copy(), tol, max_iter, False, 1.3, False, DIVERGE_FACTOR,
                         *readonly(np.zeros(1, bool)), rtol, s2, i2, r2)
        out.append((s2[0], i2[0]))
        args = (*t, *p, tol, max_iter, 1e300, False, rtol)
        out.append(fk_zbg.newton_zbg3(*readonly(A, B), *args, 0)[:2])
        out.append(fk_zbg.newton_zbg3_shared(*readonly(A, B), *args, fk_zbg.zbg3_start(*readonly(A, B), *p, rtol))[:2])
    kernels = (fk.perturbed_solves, lambda *a: fk._perturbed_block(0, 1, *a)) if code == 0 else (fk.perturbed_solves,)
    for kernel in kernels:
        status, ok, check = np.empty((1, 1), np.int8), np.empty((1, 1), bool), np.empty(1)
        e, rot = np.empty((1, 1, 3)), np.empty((1, 1, 3))
        kernel(*readonly(code, A, B, z3, z3, np.zeros(3), p2, t2, np.zeros((1, 3)), np.zeros((1, 1, 3))), tol, max_iter, False, 1.3,
               False, DIVERGE_FACTOR, rtol, status, ok, e, rot, check)
        out.append((status[0, 0], None))
    return out


@pytest.mark.parametrize("code,p", [(0, [0.9, 0.15, -0.1]), (3, [0.05, -0.04, 0.8])])
def test_tol_and_rtol_decide_exactly_at_their_thresholds_in_every_kernel(code, p):
    """Converged means max_i |q_i - t_i| <= tol (tol = the start's residual: converged after 0 iterations; the
    double below it: not); singular means |det J_b| <= rtol prod_i |row_i| (rtol a hair above the start's
    ratio: singular after 0 iterations; a hair below: Newton steps)."""
    A, B = _skew_plan()
    p = np.array(p)
    t = np.array([0.95, 1.02, 0.99]) * np.sqrt(3.0)  # lengths near the start's
    res0 = _start_residual(code, A, B, t, p)
    rtol0 = _start_jacobian_ratio(code, A, B, p)
    assert 1e-3 < res0 < 1.0 and 1e-3 < rtol0 < 1.0
    for s, i in _every_kernel(code, A, B, t, p, res0 * (1 + 1e-12), 0, SINGULAR_RTOL):
        assert s == fk_newton.CONVERGED and i in (0, None)
    z3 = np.zeros((3, 3), bool)
    r0 = fk.newton_distance(*readonly(code, A, B, z3, z3, t[None]), p[None].copy(), 1e-12, 0, False, 1.3, False, DIVERGE_FACTOR,
                            *readonly(np.zeros(1, bool)), SINGULAR_RTOL)[2][0]
    assert r0 == pytest.approx(res0, rel=1e-14)  # every kernel computes this double (bit for bit, test_kernels_fk)
    assert all(s == fk_newton.CONVERGED for s, _ in _every_kernel(code, A, B, t, p, r0, 0, SINGULAR_RTOL))
    assert all(s == fk_newton.MAX_ITERATIONS for s, _ in _every_kernel(code, A, B, t, p, np.nextafter(r0, 0.0), 0, SINGULAR_RTOL))
    for s, i in _every_kernel(code, A, B, t, p, 1e-12, 1, rtol0 * (1 + 1e-9)):
        assert s == fk_newton.SINGULAR and i in (0, None)
    for s, i in _every_kernel(code, A, B, t, p, 1e-12, 1, rtol0 * (1 - 1e-9)):  # one step, then the cap
        assert s == fk_newton.MAX_ITERATIONS and i in (1, None)


# ---------------------------------------------------------------- batches one past a block


def test_batches_one_past_a_block_solve_every_pose():
    """N = LANES + 1 (lockstep FK), BLOCK + 1 (generic FK) and per + 1 poses (per the poses of a block of
    the fused Monte Carlo, lockstep and generic): the last pose is solved as if alone (P updated, every
    output written, preset sentinels gone)."""
    A, B = _skew_plan()
    z3 = np.zeros((3, 3), bool)
    rng = np.random.default_rng(13)
    for code, N in ((0, fk_zbg.LANES + 1), (3, fk.BLOCK + 1)):
        p0 = np.array([0.9, 0.15, -0.1]) if code == 0 else np.array([0.05, -0.04, 0.8])
        P = p0 + rng.uniform(-0.02, 0.02, (N, 3))
        t = np.array([_lengths(code, A, B, p) for p in P])
        start = P + 1e-3
        out = fk.newton_distance(*readonly(code, A, B, z3, z3, t), start.copy(), 1e-12, 30, False, 1.3, False, DIVERGE_FACTOR,
                                 *readonly(np.zeros(N, bool)), SINGULAR_RTOL)
        last = start[-1:].copy()
        alone = fk.newton_distance(*readonly(code, A, B, z3, z3, t[-1:]), last, 1e-12, 30, False, 1.3, False, DIVERGE_FACTOR,
                                   *readonly(np.zeros(1, bool)), SINGULAR_RTOL)
        for x, y in zip(out, alone):
            assert x[-1] == y[0]
        P_out = start.copy()
        fk.newton_distance(*readonly(code, A, B, z3, z3, t), P_out, 1e-12, 30, False, 1.3, False, DIVERGE_FACTOR,
                           *readonly(np.zeros(N, bool)), SINGULAR_RTOL)
        np.testing.assert_array_equal(P_out[-1], last[0])
        np.testing.assert_allclose(P_out[-1], P[-1], atol=1e-10)
        # the fused Monte Carlo: D draws per pose make blocks of 2 poses (4 LANES // D, resp. BLOCK // D); 3 poses
        D = 4 * fk_zbg.LANES // 2 if code == 0 else fk.BLOCK // 2
        poses = P[:3]
        dq = rng.uniform(-1e-6, 1e-6, (3, D, 3))
        res = []
        for rows in (slice(0, 3), slice(2, 3)):
            status, ok, check = np.full((3, D), -7, np.int8), np.zeros((3, D), bool), np.full(3, -7.0)
            e, rot = np.full((3, D, 3), -7.0), np.full((3, D, 3), -7.0)
            n = rows.stop - rows.start
            fk.perturbed_solves(*readonly(code, A, B, z3, z3, np.zeros(3), poses[rows], t[:3][rows], np.zeros((n, 3)), dq[rows]), 1e-12,
                                30, False, 1.3, False, DIVERGE_FACTOR, SINGULAR_RTOL, status[:n], ok[:n], e[:n], rot[:n], check[:n])
            res.append((status[n - 1], ok[n - 1], check[n - 1], e[n - 1], rot[n - 1]))
        for x, y in zip(*res):
            np.testing.assert_array_equal(x, y)
        assert res[0][1].all() and res[0][2] > -1.0


def _lengths(code, A, B, p):
    par = PARAMETERISATIONS[fk_newton.FRAMES[code]]()
    r, R = (np.asarray(x)[..., 0] for x in par.frames_T(np.asarray(p, float)[:, None])[:2])
    return np.linalg.norm(r + A @ R.T - B, axis=1)
