"""Derived motion: closures, parasitic motion, Jacobians by implicit differentiation, explicit patterns."""

import numpy as np
import pytest

from redkin.chains import DerivedMotion, XYZRxRyRz, examples
from redkin.core.rotations import rot_x, rot_y
from redkin.errors import InputError
from redkin.io import load_model
from redkin.analysis.mobility import mobility
from redkin.model.pose import ZBetaGamma

H = 1e-6


def uniform(rng, lo, hi, N):
    return rng.uniform(lo, hi, size=(N, len(lo)))


def motion_jacobians_fd(motion, p, h=H, method="auto"):
    """J_r, J_w (N, 3, n) by central differences of the derived r and R ([omega x] = R' R^T)."""
    sol = motion.solve(p, method=method)
    Jr, Jw = [], []
    for j in range(p.shape[1]):
        e = np.zeros(p.shape[1])
        e[j] = h
        plus, minus = motion.solve(p + e, method=method), motion.solve(p - e, method=method)
        Jr.append((plus.r - minus.r) / (2 * h))
        W = (plus.R - minus.R) / (2 * h) @ np.swapaxes(sol.R, -1, -2)
        Jw.append(np.stack((W[:, 2, 1], W[:, 0, 2], W[:, 1, 0]), -1))
    return sol, np.stack(Jr, -1), np.stack(Jw, -1)


def rel(a, b):
    return np.max(np.abs(a - b)) / np.max(np.abs(b))


@pytest.mark.parametrize("method", ["general", "reduced"])
def test_3prs_parasitic_motion_closes_every_leg(method, rng):
    motion, legs = examples.prs_ups()
    p = uniform(rng, [0.35, -0.25, -0.25], [0.55, 0.25, 0.25], 100)
    sol = motion.solve(p, method=method)
    assert (sol.reason == "converged").all()
    for i, deg in enumerate((90.0, 210.0, 330.0)):  # docs/reference-machines.md geometry, rebuilt here by hand
        phi = np.radians(deg)
        u, t = np.array([np.cos(phi), np.sin(phi), 0]), np.array([-np.sin(phi), np.cos(phi), 0])
        a = sol.r + sol.R @ (0.15 * u)
        s = legs[i].values(sol.theta[i])[:, 0]
        assert np.max(np.abs((a - 0.3 * u) @ t)) <= 1e-12  # spherical centre in the hinge plane
        link = a - (0.3 * u + s[:, None] * np.array([0, 0, 1.0]))
        assert np.max(np.abs(np.linalg.norm(link, axis=1) - 0.4)) <= 1e-12  # fixed link length
        assert (link[:, 2] > 0).all()  # slider below the spherical joint
        R_l, r_l = legs[i].forward(sol.theta[i])
        assert np.max(np.abs(R_l - sol.R)) <= 1e-12 and np.max(np.abs(r_l - sol.r)) <= 1e-12
    np.testing.assert_allclose(sol.x[:, [2, 3, 4]], p, atol=0)


def test_3prs_parasitic_motion_matches_the_hinge_plane_closed_form(rng):
    """t_i . (r + R A_i) = 0 for i = 1..3 solved by hand: x = -r_p R_12, y = -(r_p / 2)(R_11 - R_22),
    gamma = -atan2(sin a sin b, cos a + cos b) (the symmetric 3-PRS, leg 1 on +Y, r_p = 0.15)."""
    motion, _ = examples.prs_ups()
    p = uniform(rng, [0.35, -0.25, -0.25], [0.55, 0.25, 0.25], 50)
    sol = motion.solve(p)
    a, b = p[:, 1], p[:, 2]
    np.testing.assert_allclose(sol.x[:, 5], -np.arctan2(np.sin(a) * np.sin(b), np.cos(a) + np.cos(b)), atol=1e-13)
    np.testing.assert_allclose(sol.x[:, 0], -0.15 * sol.R[:, 0, 1], atol=1e-13)
    np.testing.assert_allclose(sol.x[:, 1], -0.075 * (sol.R[:, 0, 0] - sol.R[:, 1, 1]), atol=1e-13)
    branch = motion.solve(np.array([0.45, 0.0, 0.0]))
    np.testing.assert_allclose(branch.x, [0, 0, 0.45, 0, 0, 0], atol=1e-15)


@pytest.mark.parametrize(
    "build, lo, hi, method",
    [
        (examples.prs_ups, [0.35, -0.25, -0.25], [0.55, 0.25, 0.25], "general"),
        (examples.prs_ups, [0.35, -0.25, -0.25], [0.55, 0.25, 0.25], "reduced"),
        (examples.tricept, [0.5, -0.3, -0.3], [0.9, 0.3, 0.3], "general"),
        (examples.rrr4, [-0.2, -0.2, -0.3], [0.2, 0.2, 0.3], "general"),
    ],
)
def test_implicit_jacobians_match_central_differences(build, lo, hi, method, rng):
    motion, _ = build()
    p = uniform(rng, lo, hi, 20)
    sol, Jr, Jw = motion_jacobians_fd(motion, p, method=method)
    assert (sol.reason == "converged").all()
    assert rel(sol.J_r, Jr) < 1e-6 and rel(sol.J_w, Jw) < 1e-6


def test_reduced_accelerator_equals_the_general_closure_solve(rng):
    """The 3-PRS hinge-plane constraints (joints eliminated) give the same motion, joints and rates."""
    motion, _ = examples.prs_ups()
    assert motion.reducible and not examples.tricept()[0].reducible
    p = uniform(rng, [0.35, -0.25, -0.25], [0.55, 0.25, 0.25], 60)
    general, reduced = motion.solve(p, method="general"), motion.solve(p, method="reduced")
    assert (general.reason == "converged").all() and (reduced.reason == "converged").all()
    np.testing.assert_allclose(reduced.x, general.x, atol=1e-13)
    np.testing.assert_allclose(reduced.J_r, general.J_r, atol=1e-12)
    np.testing.assert_allclose(reduced.J_w, general.J_w, atol=1e-12)
    for a, b in zip(reduced.theta, general.theta):
        np.testing.assert_allclose(a, b, atol=1e-12)
    for a, b in zip(reduced.joint_rates, general.joint_rates):
        np.testing.assert_allclose(a, b, atol=1e-10)
    with pytest.raises(InputError, match="start: only the 'general' method takes a start"):
        motion.solve(p, method="reduced", start=np.zeros(18))
    with pytest.raises(InputError, match="method: 'reduced' needs a closed-form pose constraint"):
        examples.tricept()[0].solve(p, method="reduced")


def test_tricept_passive_leg_gives_rx_ry_and_r_along_the_leg(rng):
    motion, _ = examples.tricept()
    p = uniform(rng, [0.5, -0.3, -0.3], [0.9, 0.3, 0.3], 60)
    sol = motion.solve(p)
    assert (sol.reason == "converged").all()
    z, a, b = p.T
    s = z / (np.cos(a) * np.cos(b))
    R = rot_x(a) @ rot_y(b)
    np.testing.assert_allclose(sol.R, R, atol=1e-13)
    np.testing.assert_allclose(sol.r, s[:, None] * R[:, :, 2], atol=1e-13)
    np.testing.assert_allclose(sol.theta[0][:, 2] + 0.7, s, atol=1e-13)  # the passive prismatic is s


def test_4rrr_stays_in_its_plane(rng):
    motion, _ = examples.rrr4()
    p = uniform(rng, [-0.2, -0.2, -0.3], [0.2, 0.2, 0.3], 40)
    sol = motion.solve(p)
    assert (sol.reason == "converged").all()
    np.testing.assert_allclose(sol.x[:, [2, 3, 4]], 0.0, atol=1e-14)
    np.testing.assert_allclose(sol.x[:, [0, 1, 5]], p, atol=0)


def paper_A():
    return examples.paper_machine(0.3, 0.2, 0.6, 0.35)  # lambda0 * l0 (conventions.md)


def explicit_A(p):
    """The paper's z-beta-gamma frames at (z_p, beta_p, gamma_p) = (z / cos alpha, alpha, beta), chain-ruled to p."""
    z, a, b = p.T
    r, R, J_r, J_w = ZBetaGamma().frames(np.stack((z / np.cos(a), a, b), -1))
    D = np.zeros((len(z), 3, 3))
    D[:, 0, 0], D[:, 0, 1] = 1 / np.cos(a), z * np.sin(a) / np.cos(a) ** 2
    D[:, 1, 1] = D[:, 2, 2] = 1.0
    return r, R, J_r @ D, J_w @ D


@pytest.mark.parametrize("lengths", [(0.3, 0.2, 0.6, 0.35), (0.45, 0.3, 0.77, 0.2)], ids=["A", "B"])
def test_machines_A_and_B_derived_motion_equals_the_explicit_z_beta_gamma(lengths, rng):
    motion, _ = examples.paper_machine(*lengths)  # lambda0 and lambda* times l0 = 0.5 m
    p = uniform(rng, [0.3, -0.2, 0.02], [0.95, 0.2, 0.2], 80)
    p[::2, 2] *= -1  # both signs of the paper's gamma, away from its constraint-singular plane gamma = 0
    sol = motion.solve(p)
    assert (sol.reason == "converged").all()
    r, R, J_r, J_w = explicit_A(p)
    np.testing.assert_allclose(sol.r, r, atol=1e-12)
    np.testing.assert_allclose(sol.R, R, atol=1e-12)
    assert rel(sol.J_r, J_r) < 1e-8 and rel(sol.J_w, J_w) < 1e-8


def test_machine_A_is_constraint_singular_at_gamma_zero_and_says_so():
    """With the conventions' axes, every pose with gamma_p = 0 has 4 instantaneous DOF (the existing
    screw check says so too): the derived motion must report it singular, never a silent Jacobian."""
    motion, _ = paper_A()
    z, a = 0.6, 0.1
    p = np.array([[z * np.cos(a), a, 0.0], [z * np.cos(a), a, -0.1]])
    sol = motion.solve(p)
    assert list(sol.reason) == ["singular", "converged"]
    assert np.isnan(sol.J_r[0]).all() and np.isfinite(sol.J_r[1]).all()
    A = load_model("A")
    assert mobility(A, (z, a, 0.0)).dof == 4 and mobility(A, (z, a, -0.1)).dof == 3


def test_unreachable_poses_are_flagged_not_averaged(rng):
    motion, _ = examples.rrr4()
    p = np.array([[0.6, 0.0, 0.0], [np.nan, 0.0, 0.0], [0.1, 0.1, 0.1]])  # x = 0.6: out of legs 2 and 3's reach
    sol = motion.solve(p)
    assert sol.reason[0] in ("unreachable", "singular") and sol.reason[1] == "non_finite"
    assert sol.reason[2] == "converged"
    assert np.isnan(sol.J_r[:2]).all() and np.isfinite(sol.J_r[2]).all()


@pytest.mark.parametrize("method", ["general", "reduced"])
def test_3prs_pose_out_of_the_links_reach_is_unreachable_on_both_paths(method):
    """alpha = 3 rad: leg 1's spherical centre ends 0.45 m from its rail, beyond the 0.4 m link.
    The hinge-plane constraints alone can still be met, so the reduced path must check each leg."""
    motion, _ = examples.prs_ups()
    sol = motion.solve(np.array([[0.45, 3.0, 0.0], [0.45, 0.1, 0.0], [np.nan, 0.0, 0.0]]), method=method)
    assert list(sol.reason) == ["unreachable", "converged", "non_finite"]
    assert np.isnan(sol.J_r[[0, 2]]).all() and np.isfinite(sol.J_r[1]).all()


def test_batched_motion_equals_one_by_one(rng):
    motion, _ = examples.prs_ups()
    p = uniform(rng, [0.35, -0.25, -0.25], [0.55, 0.25, 0.25], 4)
    batch = motion.solve(p)
    for i in range(4):
        one = motion.solve(p[i])
        assert one.x.shape == (6,) and one.J_r.shape == (3, 3)
        np.testing.assert_allclose(one.x, batch.x[i], atol=1e-15)


def test_bad_motion_descriptions_name_the_field():
    _, legs = examples.prs_ups()
    with pytest.raises(InputError, match="independent: expected 1 to 6 distinct names"):
        DerivedMotion(XYZRxRyRz(), ("z", "phi"), legs[:3], [0, 0, 0.45, 0, 0, 0])
    with pytest.raises(InputError, match="chain 'PRS 1': home frame differs from the reference pose"):
        DerivedMotion(XYZRxRyRz(), ("z", "alpha", "beta"), legs[:3], [0, 0, 0.5, 0, 0, 0])
    motion, _ = examples.prs_ups()
    with pytest.raises(InputError, match=r"p: expected \(\.\.\., 3\) values of \['z', 'alpha', 'beta'\]"):
        motion.solve(np.zeros((2, 2)))
