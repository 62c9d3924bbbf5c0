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
import redkin.kernels.small3 as small3
from conftest import on_backend
from redkin.analysis import forward
from redkin.analysis.forward import CONVERGED, DIVERGED, MAX_ITERATIONS, NON_FINITE, SINGULAR, UNREACHABLE
from redkin.chains.solve import RANK_RTOL
from test_issue20_mutation_gaps4 import SHIFT, X, Y, tilted_legs

N = 60
#: Rows of the batch with a chosen failure: lengths out of reach, a NaN and an infinite target, a UPS
#: length <= 0, a huge target, a start off the motion's closure.
FAR, NAN, INF, NEGATIVE, HUGE, OFF = slice(0, 10), 10, 11, 12, 13, 14


@pytest.fixture(scope="module")
def prs_ups():
    """The tilted, shifted 3-PRS-UPS model (test_issue20_mutation_gaps4) and a batch (target q (N, 4), start
    (N, 3)) with every failure of :data:`FAR` .. :data:`OFF`, the rest lengths within 10 % of a pose's."""
    from redkin.analysis.kinematics import inverse_kinematics
    from redkin.chains.closed_forms import distance_leg
    from redkin.chains.motion import DerivedMotion, XYZRxRyRz
    from redkin.model import WorkspaceSettings, from_chains

    legs, home_r = tilted_legs((90.0, 200.0, 335.0))
    mo = DerivedMotion(XYZRxRyRz(), ("z", "alpha", "beta"), legs, tuple(home_r) + (0.0, 0.0, 0.0))
    ups = distance_leg("UPS 4", "U", SHIFT + (0.0, -0.4, 0.0), (X, Y), "S", (0.0, -0.12, 0.0), (), np.eye(3), home_r)
    box = WorkspaceSettings([0.35, -0.25, -0.25], [0.55, 0.25, 0.25], [0.05, 0.05, 0.05], [0.1, 0.1, 0.1])
    model = from_chains("tilted-3-PRS-UPS", legs + (ups,), mo, [[-0.5, 0.8]] * 3 + [[0.1, 1.2]], tool=[0.03, -0.02, 0.1],
                        workspace=box)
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


def test_fk_on_the_3prs_motion_singular_and_handed_back_as_the_numpy_path(prs_ups, monkeypatch):
    """With the singularity threshold raised to 1e-3 (in both paths: core.linalg.SINGULAR_RTOL, read by the
    kernels' callers, and inverse_or_singular_T's default), J_b is singular at some iterates and the
    motion's Newton leaves some iterates to the damped Gauss-Newton (the kernel hands those poses back):
    every status, bit for bit with the NumPy path; a singular pose stopped before the cap."""
    model, q, start = prs_ups
    monkeypatch.setattr(linalg, "SINGULAR_RTOL", 1e-3)
    monkeypatch.setattr(linalg.inverse_or_singular_T, "__defaults__", (1e-3,))
    a = solve(model, q, start, (1, 2, 3), 30, "numpy", monkeypatch)
    b = solve(model, q, start, (1, 2, 3), 30, "numba", monkeypatch)
    assert_same(a, b)
    status, iterations = b[1], b[2]
    assert {CONVERGED, MAX_ITERATIONS, SINGULAR, NON_FINITE, DIVERGED, UNREACHABLE} <= set(status.tolist())
    assert 0 < b[4] < N // 4
    assert (iterations[status == SINGULAR] < 30).all()


def test_fk_on_the_3prs_motion_diverges_beyond_the_bound_as_the_numpy_path(prs_ups, monkeypatch):
    """A residual beyond forward.divergence_bound is diverged. No iterate of a closed 3-PRS motion comes
    near the real bound (1e3 x the model's size), so both paths get a bound of 5 cm: bit for bit with the
    NumPy path, and a pose whose start is closed with max |q(start) - q| > 5 cm is diverged at iteration 0
    with the start kept (q(start) from inverse_kinematics)."""
    from redkin.analysis.kinematics import inverse_kinematics

    model, q, start = prs_ups
    monkeypatch.setattr(forward, "divergence_bound", lambda model, legs, target: np.full(target.shape[1], 0.05))
    legs = [1, 2, 3]
    a = solve(model, q, start, tuple(legs), 30, "numpy", monkeypatch)
    b = solve(model, q, start, tuple(legs), 30, "numba", monkeypatch)
    assert_same(a, b)
    with np.errstate(invalid="ignore"):
        far = np.abs(inverse_kinematics(model, start)[0][:, legs] - q[:, legs]).max(axis=1) > 0.05  # NaN: False
    far &= (q[:, 3] > 0) & np.isfinite(q).all(axis=1)
    assert far.sum() >= 5 and (b[1][far] == DIVERGED).all() and (b[2][far] == 0).all()
    np.testing.assert_array_equal(b[0][far], start[far])
    assert (b[1][~far] != DIVERGED).any() and (b[1] == CONVERGED).sum() >= 5


def test_slider_closes_only_in_its_hinge_plane_and_is_non_finite_on_non_finite_frames():
    """rail_link_actuation at frames built for the purpose (R a rotation about the hinge axis, J_r = I,
    J_w random): the spherical centre c = rho n + h e + off t (n = t x e in the hinge plane, normal to the
    rail). In the plane within tol (|off| <= 1e-12) the slider is s = h + mode sqrt(L^2 - rho^2) for both
    modes, value = home0 + s - slider0, row = (l^T J_r - (l x R A)^T J_w) / (l . e) with l = c - s e;
    off the plane by 2 tol: unreachable (5), a NaN value; NaN or infinite frames: non_finite (3)."""
    e = np.array([0.3, -0.2, 0.9])
    e /= np.linalg.norm(e)
    t = np.cross(e, [1.0, 0.0, 0.0])
    t /= np.linalg.norm(t)
    n = np.cross(t, e)
    B, A, L, home0, slider0, tol = np.array([0.05, -0.02, 0.01]), np.array([0.1, -0.04, 0.03]), 0.4, 0.25, 0.07, 1e-12
    rho = np.array([0.1, 0.3, 0.39, 0.2, 0.2, 0.2, 0.2, 0.2])
    h = np.array([0.2, 0.3, 0.25, 0.1, 0.1, 0.1, 0.3, 0.3])
    off = np.array([0.0, 0.5e-12, -0.5e-12, 2e-12, -2e-12, 0.0, 0.0, 0.0])
    angle = np.linspace(-0.5, 0.5, 8)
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
        value, row, status = km.rail_link_actuation(r, R, J_r, J_w, B, e, t, A, L, L * L, mode, home0, slider0, tol, RANK_RTOL)
        assert status.tolist() == [0, 0, 0, 5, 5, 0, 3, 3]
        ok = status == 0
        s = h + mode * np.sqrt(L * L - rho * rho)
        np.testing.assert_allclose(value[ok], (home0 + s - slider0)[ok], rtol=0, atol=1e-14)
        assert np.isnan(value[~ok]).all()
        for k in np.flatnonzero(ok):
            link = c[:, k] - s[k] * e
            want = (link @ J_r[..., k] - np.cross(link, RA[:, k]) @ J_w[..., k]) / (link @ e)
            np.testing.assert_allclose(row[:, k], want, rtol=1e-11, atol=1e-13)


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
