"""Contracts of redkin.chains (issue 20): boundaries of the solver's status, closed-form recognition
tolerances, and every returned field, against independent computations."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import redkin.chains.closed_forms
import redkin.chains.ik
import redkin.chains.solve
from redkin.chains.chain import Chain
from redkin.chains.closed_forms import RailLinkIK, with_closed_form
from redkin.chains.ik import solve_leg_ik
from redkin.chains.joints import Prismatic, Revolute, Spherical
from redkin.chains.solve import CONVERGED, UNREACHABLE, gauss_newton

X, Y, Z = np.eye(3)
HOME = (np.eye(3), np.array([0.0, 0.0, 0.5]))


# ---------------------------------------------------------------- solver status at the tolerance


def _floor_at(level, tol_row):
    """e(x) = (level, f(x0)) with f = x0 for x0 > 0.1, else exactly 0; J = [[0], [1]] (rank 1).

    After the first step the residual is exactly ``level`` and normal to the range of J (stationary)."""

    def residual_and_jacobian(x, index):
        f = np.where(x[:, 0] > 0.1, x[:, 0], 0.0)
        e = np.stack((np.full(x.shape[0], level), f), axis=1)
        J = np.broadcast_to(np.array([[0.0], [1.0]]), (x.shape[0], 2, 1)).copy()
        return e, J

    return residual_and_jacobian


def test_a_stationary_residual_exactly_at_tol_is_converged_just_above_unreachable():
    tol = 2.0**-40  # exact in binary: max |e| == tol compares equal
    at = gauss_newton(_floor_at(tol, 0), np.ones((1, 1)), tol=tol)
    assert at.status.tolist() == [CONVERGED] and at.residual.tolist() == [tol]
    # step 1 lands on f = 0 (iteration 1), the check at the top of iteration 1 converges
    assert at.iterations.tolist() == [1]
    above = gauss_newton(_floor_at(tol * (1 + 2**-40), 0), np.ones((1, 1)), tol=tol)
    assert above.status.tolist() == [UNREACHABLE] and above.iterations.tolist() == [1]
    assert above.residual.tolist() == [tol * (1 + 2**-40)]


# ---------------------------------------------------------------- P-R-S recognition tolerances


def _prs(tilt_hinge=0.0, tilt_link=0.0):
    """P (Z) - R (about -X, tilted towards Z by tilt_hinge) - S (link along Y, tilted off the hinge plane)."""
    t = np.array([-1.0, 0.0, tilt_hinge])
    t /= np.linalg.norm(t)
    slider = np.array([0.0, 0.3, 0.5])
    link = np.array([-tilt_link, 0.15, 0.0]) * 1.0
    return Chain((Prismatic(Z), Revolute(slider, t), Spherical(slider + link)), *HOME, actuated=0)


@pytest.mark.parametrize("tilt", [1e-7, 1e-6])
def test_prs_with_hinge_or_link_off_by_more_than_1e_9_keeps_the_general_newton(tilt, rng):
    """The rail-link closed form assumes hinge _|_ rail and link _|_ hinge (to 1e-9); a leg off by 1e-7
    is a different leg, solved by Newton, whose answer closes the chain to 1e-12."""
    for chain in (_prs(tilt_hinge=tilt), _prs(tilt_link=tilt * 0.15)):
        fast = with_closed_form(chain)
        assert fast.closed_form is None
        R = Rotation.from_rotvec(np.c_[rng.uniform(-0.2, 0.2, 5), np.zeros(5), np.zeros(5)]).as_matrix()
        theta = np.c_[rng.uniform(-0.05, 0.05, 5), rng.uniform(-0.2, 0.2, 5), np.zeros((5, 3))]
        R, r = chain.forward(theta)
        sol = redkin.chains.ik.leg_ik(fast, R, r)
        assert sol.success.all()
    # inside the tolerance the closed form is attached
    assert isinstance(with_closed_form(_prs(tilt_hinge=1e-11)).closed_form, RailLinkIK)
    assert isinstance(with_closed_form(_prs(tilt_link=1e-12)).closed_form, RailLinkIK)


# ---------------------------------------------------------------- recognisers that must decline


def test_recognisers_decline_legs_outside_their_class_and_newton_still_solves(rng):
    B, A0 = np.array([0.4, 0.1, 0.0]), np.array([0.15, 0.0, 0.5])
    from redkin.chains.joints import Universal

    reversed_slide = Chain((Universal(B, (X, Y)), Prismatic(B - A0), Spherical(A0)), *HOME)  # P along A -> B
    coincident = Chain((Universal(A0, (X, Y)), Prismatic(Z), Spherical(A0)), *HOME)  # L0 = 0
    folded_elbow = Chain((Revolute([0, 0, 0], Z), Revolute([0, 0, 0], Z), Revolute([0.6, 0, 0], Z)), np.eye(3), np.array([0.6, 0, 0]))
    no_distal = Chain((Revolute([0, 0, 0], Z), Revolute([0.6, 0, 0], Z), Revolute([0.6, 0, 0], Z)), np.eye(3), np.array([0.6, 0, 0]))
    straight = Chain((Revolute([0, 0, 0], Z), Revolute([0.3, 0, 0], Z), Revolute([0.6, 0, 0], Z)), np.eye(3), np.array([0.6, 0, 0]))
    tilted_rrr = Chain((Revolute([0, 0, 0], Z), Revolute([0.3, 0.1, 0], Z), Revolute([0.6, 0, 0], [0, 1e-9, 1])), np.eye(3), np.array([0.6, 0, 0]))
    sphere_on_hinge = Chain((Prismatic(Z), Revolute([0, 0.3, 0.5], X), Spherical([0, 0.3, 0.5])), *HOME)
    for chain in (reversed_slide, coincident, folded_elbow, no_distal, straight, tilted_rrr, sphere_on_hinge):
        assert with_closed_form(chain).closed_form is None, chain.joints
    # the reversed slide is still a distance leg to Newton: q decreases as the platform moves away
    R, r = reversed_slide.forward(np.array([[0.1, -0.05, 0.02, 0.0, 0.0, 0.0]]))
    sol = solve_leg_ik(reversed_slide, R, r)
    assert sol.success.all() and abs(reversed_slide.values(sol.theta)[0, 2] - 0.02) <= 1e-12
    # inside the class (a planar RRR with a tilt of 1e-13 on one axis) the closed form is attached
    near = Chain((Revolute([0, 0, 0], Z), Revolute([0.3, 0.1, 0], Z), Revolute([0.6, 0, 0], [0, 1e-13, 1])), np.eye(3), np.array([0.6, 0, 0]))
    assert with_closed_form(near).closed_form is not None


def _hand_written(chain):
    """The builder's joints without its closed form (and with zero home values): what a user writes."""
    return Chain(chain.joints, chain.home_R, chain.home_r, chain.name, chain.actuated)


def _poses_near_home(chain, rng, N, spread):
    theta = rng.uniform(-spread, spread, (N, chain.n_coords))
    return chain.forward(theta)


@pytest.mark.parametrize("mode", [1.0, -1.0])
def test_recognised_legs_in_general_position_equal_newton_and_read_the_mode(mode, rng):
    """Tilted rail, hinge normal to it, rotated and translated home frame; a planar RRR off the origin with
    a turned home frame: the recognised closed form closes the leg on every pose Newton closes it on."""
    from redkin.chains.closed_forms import PlanarRRIK, planar_rr_leg, rail_link_leg
    from redkin.core.rotations import rot_z

    home_R = Rotation.from_rotvec([0.2, -0.1, 0.3]).as_matrix()
    home_r = np.array([0.05, -0.02, 0.6])
    rail = np.array([0.1, 0.2, 1.0]) / np.linalg.norm([0.1, 0.2, 1.0])
    hinge = np.cross(rail, [1.0, 0.0, 0.0])
    hinge /= np.linalg.norm(hinge)
    A = np.array([0.1, 0.12, -0.03])
    B = home_r + home_R @ A - 0.3 * np.cross(hinge, rail) - 0.2 * rail  # the S centre in the hinge plane, |u| = 0.3 m
    prs = rail_link_leg("PRS", B, rail, hinge, 0.4, A, home_R, home_r, mode=mode)
    rrr = planar_rr_leg("RRR", (0.4, 0.3, 0.1), 0.35, 0.3, (0.05, -0.04, 0.0), rot_z(0.4), (0.1, 0.2, 0.1), mode=mode)
    for built in (prs, rrr):
        hand = with_closed_form(_hand_written(built))
        cf = hand.closed_form
        assert type(cf) is type(built.closed_form) and cf.mode == built.closed_form.mode
        if isinstance(cf, PlanarRRIK):
            np.testing.assert_allclose(cf.reference_angles, built.closed_form.reference_angles, atol=1e-15)
            np.testing.assert_allclose(cf.platform_point, built.closed_form.platform_point, atol=1e-15)
            assert (cf.l1, cf.l2) == pytest.approx((0.35, 0.3), abs=1e-15)
        else:
            np.testing.assert_allclose(cf.platform_point, built.closed_form.platform_point, atol=1e-15)
            np.testing.assert_allclose(cf.link0, built.closed_form.link0, atol=1e-15)
            assert cf.length == pytest.approx(0.4, abs=1e-15)
        R, r = _poses_near_home(hand, rng, 12, 0.15)
        closed = cf.solve(hand, R, r)
        newton = solve_leg_ik(hand, R, r)
        assert closed.success.all() and newton.success.all()
        np.testing.assert_allclose(closed.theta, newton.theta, atol=1e-9)
        R_l, r_l = hand.forward(closed.theta)
        assert np.max(np.abs(R_l - R)) <= 1e-12 and np.max(np.abs(r_l - r)) <= 1e-12
        # joint values of the hand-written chain (zero home values) equal the builder's minus its home values
        np.testing.assert_allclose(hand.values(closed.theta), built.values(built.closed_form.solve(built, R, r).theta) - built.home_values, atol=1e-12)


# ---------------------------------------------------------------- default tolerances of the closed forms


def test_closed_forms_default_tol_flags_a_pose_off_the_leg_by_1e_11(rng):
    """Each closed form's default tol is 1e-13: a frame 1e-11 off the leg's motion manifold is unreachable."""
    from redkin.chains import distance_leg, planar_rr_leg, rail_link_leg
    from redkin.core.rotations import rot_z

    prs = rail_link_leg("PRS", (0.0, 0.3, 0.0), Z, (-1.0, 0.0, 0.0), 0.4, (0.0, 0.15, 0.0), *HOME)
    rpu = distance_leg("RPU", "R", (0, 0.6, 0), (X,), "U", (0, 0.3, 0), (X, Y), *HOME)
    rrr = planar_rr_leg("RRR", (0.5, 0.5, 0.0), 0.45, 0.45, (0.07, 0.07, 0.0))
    cases = ((prs, np.eye(3), HOME[1], X), (rpu, np.eye(3), HOME[1], X), (rrr, rot_z(0.1), np.array([0.02, -0.01, 0.0]), Z))
    for leg, R, r, off in cases:
        on = leg.closed_form.solve(leg, R, r)
        assert on.success and on.residual <= 1e-13
        aside = leg.closed_form.solve(leg, R, r + 1e-11 * off)
        assert aside.reason == "unreachable" and 0.5e-11 <= aside.residual <= 2e-11
        assert leg.closed_form.solve(leg, R, r + 1e-11 * off, tol=1e-10).success


# ---------------------------------------------------------------- home frame against the motion's reference


def test_motion_accepts_a_home_frame_exactly_1e_9_from_the_reference_and_rejects_2e_9():
    from redkin.chains.motion import DerivedMotion, XYZRxRyRz
    from redkin.errors import InputError

    def leg(R, r):
        return Chain((Spherical(r), Prismatic(Z)), R, r)

    ok_r = leg(np.eye(3), np.array([1e-9, 0.0, 0.5]))
    R_off = np.eye(3)
    R_off[0, 1], R_off[1, 0] = 1e-9, -1e-9  # orthonormal to 1e-18
    ok_R = leg(R_off, np.array([0.0, 0.0, 0.5]))
    reference = (0.0, 0.0, 0.5, 0.0, 0.0, 0.0)
    for chain in (ok_r, ok_R):
        DerivedMotion(XYZRxRyRz(), ("x", "y", "z"), (chain,), reference)
    R_far = np.eye(3)
    R_far[0, 1], R_far[1, 0] = 2e-9, -2e-9
    for chain in (leg(np.eye(3), np.array([0.0, 2e-9, 0.5])), leg(R_far, np.array([0.0, 0.0, 0.5]))):
        with pytest.raises(InputError, match="home frame differs from the reference pose"):
            DerivedMotion(XYZRxRyRz(), ("x", "y", "z"), (chain,), reference)


def test_home_frame_with_one_non_finite_part_is_refused():
    from redkin.errors import InputError

    for R, r in ((np.eye(3), [0.0, np.nan, 0.0]), (np.full((3, 3), np.inf), [0.0, 0.0, 0.0])):
        with pytest.raises(InputError, match="of finite numbers"):
            Chain((Prismatic(Z),), R, r)


def test_default_pose_last_frames_move_the_axes_of_frames_for_any_batch(rng):
    """PoseDescription.frames_T (the default, from frames) equals XYZRxRyRz's written-out frames_T."""
    from redkin.chains.motion import PoseDescription, XYZRxRyRz

    class Plain(PoseDescription):
        coordinates, units = XYZRxRyRz.coordinates, XYZRxRyRz.units
        frames = XYZRxRyRz.frames

    for shape in ((6, 5), (6, 2, 3), (6,)):
        x_T = rng.uniform(-0.5, 0.5, shape)
        for a, b in zip(Plain().frames_T(x_T), XYZRxRyRz().frames_T(x_T)):
            np.testing.assert_allclose(a, np.broadcast_to(b, a.shape), atol=1e-15)


# ---------------------------------------------------------------- Joshi-Tsai rows of legs with 0 or 1 passive joint


def test_actuated_rows_of_legs_with_no_and_one_passive_joint():
    """Translations p = (x, y) [m]: a lone slider along X (no passive joint) on a platform moving along X has
    row (1,); a slider along d = (0.6, 0.8, 0) with a passive slider along Y: x' = 0.6 s', row (1 / 0.6, 0)."""
    from redkin.chains.actuation import actuated_joint_jacobian

    J_r = np.array([[1.0, 0.0], [0.0, 1.0], [0.0, 0.0]])
    J_w = np.zeros((3, 2))
    r = np.array([0.1, 0.2, 0.3])
    lone = Chain((Prismatic(X),), np.eye(3), r, actuated=0)
    three = lambda a: np.broadcast_to(a, (3,) + np.shape(a))  # noqa: E731  a batch of 3 equal poses
    np.testing.assert_allclose(actuated_joint_jacobian(lone, np.zeros(1), r, J_r[:, :1], J_w[:, :1]), [1.0], atol=1e-15)
    np.testing.assert_allclose(actuated_joint_jacobian(lone, np.zeros((3, 1)), three(r), three(J_r[:, :1]), three(J_w[:, :1])), [[1.0]] * 3, atol=1e-15)
    d = np.array([0.6, 0.8, 0.0])
    pair = Chain((Prismatic(d), Prismatic(Y)), np.eye(3), r, actuated=0)
    # x' = 0.6 s' (the Y slider takes the rest): s' = x' / 0.6
    np.testing.assert_allclose(actuated_joint_jacobian(pair, np.zeros(2), r, J_r, J_w), [1 / 0.6, 0.0], atol=1e-14)
    np.testing.assert_allclose(actuated_joint_jacobian(pair, np.zeros((3, 2)), three(r), three(J_r), three(J_w)), [[1 / 0.6, 0.0]] * 3, atol=1e-14)


@pytest.mark.parametrize("angle, dependent", [(1.5e-10, True), (3e-10, False)])
def test_passive_twists_count_as_dependent_below_rank_rtol_of_the_largest_singular_value(angle, dependent):
    """Two passive sliders at a small angle: singular values sqrt(1 +- cos angle) ~ (sqrt 2, angle / sqrt 2), so the
    passive twists are dependent (row NaN) below angle = sqrt(2) * 1e-10 * sqrt(2) = 2e-10 and independent above."""
    from redkin.chains.actuation import actuated_joint_jacobian

    b = np.array([0.0, np.cos(angle), np.sin(angle)])
    leg = Chain((Prismatic(X), Prismatic(Y), Prismatic(b)), np.eye(3), np.zeros(3), actuated=0)
    row = actuated_joint_jacobian(leg, np.zeros(3), np.zeros(3), np.eye(3), np.zeros((3, 3)))
    if dependent:
        assert np.isnan(row).all()
    else:
        np.testing.assert_allclose(row, [1.0, 0.0, 0.0], atol=1e-6)


@pytest.mark.parametrize("size", [1.0, 0.5])
def test_damping_schedule_of_the_solver_on_an_ill_conditioned_linear_residual(size):
    """e(x) = diag(s_1, s_2) x - b: every step is accepted and decouples per component,
    error_i *= mu c / (s_i^2 + mu c) with c = max diag J^T J = s_1^2, mu = max(1e-8 / 3^k, 1e-16) after k accepted
    steps (the documented schedule). The iteration count and final residual follow from that scalar recursion alone."""
    sigma = size * np.array([1.0, 1e-6])
    b = size * np.array([0.3, -0.7e-6])
    tol = 1e-13

    def residual_and_jacobian(x, index):
        return x * sigma - b, np.broadcast_to(np.diag(sigma), (x.shape[0], 2, 2)).copy()

    err = np.abs(np.zeros(2) * sigma - b)  # |e| from x0 = 0
    mu, it = 1e-8, 0
    while err.max() > tol:
        err = err * mu * sigma[0] ** 2 / (sigma**2 + mu * sigma[0] ** 2)
        mu, it = max(mu / 3.0, 1e-16), it + 1
    sol = gauss_newton(residual_and_jacobian, np.zeros((1, 2)), tol=tol, max_iter=200)
    assert sol.status.tolist() == [CONVERGED]
    assert sol.iterations.tolist() == [it] and it > 12  # the schedule matters here
    np.testing.assert_allclose(sol.residual, [err.max()], rtol=1e-6)
    capped = gauss_newton(residual_and_jacobian, np.zeros((1, 2)), tol=tol, max_iter=it - 1)
    assert capped.status.tolist() == [redkin.chains.solve.MAX_ITERATIONS] and capped.iterations.tolist() == [it - 1]
    # the reported residual is max |e| at the returned x (also when the cap stops the loop)
    e, _ = residual_and_jacobian(capped.x, np.arange(1))
    assert capped.residual.tolist() == [np.max(np.abs(e))]


def test_rank_deficiency_is_sigma_min_over_sigma_max_below_rank_rtol_or_wide():
    from redkin.chains.solve import rank_deficient

    wide = np.broadcast_to(np.eye(3)[:2], (4, 2, 3))  # full row rank, yet M < K: x is not determined
    assert rank_deficient(wide).tolist() == [True] * 4
    assert rank_deficient(np.eye(3)[None]).tolist() == [False] and rank_deficient(np.ones((1, 3, 3))).tolist() == [True]
    J = np.zeros((3, 3, 2))
    J[:, 0, 0], J[:, 1, 1] = 4.0, [4e-11, 5e-10, 4.0]  # ratios 1e-11, 1.25e-10, 1
    assert rank_deficient(J).tolist() == [True, False, False]


def test_stall_where_de_dx_is_rank_deficient_is_singular_unless_classify_is_off():
    """e = (0.5, f(x0)), de/dx = [[0, 0], [0, 1]] in x = (x1, x0) (x1 has no effect): after the first step the
    residual 0.5 is normal to the range of J, a stationary point with J of rank 1 < 2."""

    def residual_and_jacobian(x, index):
        f = np.where(x[:, 1] > 0.1, x[:, 1], 0.0)
        e = np.stack((np.full(x.shape[0], 0.5), f), axis=1)
        return e, np.broadcast_to(np.array([[0.0, 0.0], [0.0, 1.0]]), (x.shape[0], 2, 2)).copy()

    on = gauss_newton(residual_and_jacobian, np.ones((2, 2)))
    off = gauss_newton(residual_and_jacobian, np.ones((2, 2)), classify=False)
    assert on.status.tolist() == [redkin.chains.solve.SINGULAR] * 2 and off.status.tolist() == [UNREACHABLE] * 2
    assert on.iterations.tolist() == [1, 1] and on.residual.tolist() == [0.5, 0.5]


def test_solver_defaults_and_non_finite_jacobian():
    """Defaults tol 1e-13, max_iter 60, x_max 1e3; a finite residual with a NaN Jacobian is non_finite."""

    def line(target, jac=1.0):
        return lambda x, index: (x - target[index], np.full((x.shape[0], 1, 1), jac))

    far = gauss_newton(line(np.array([[1500.0], [900.0]])), np.zeros((2, 1)))
    assert far.status.tolist() == [redkin.chains.solve.DIVERGED, CONVERGED] and far.iterations.tolist() == [1, 2]
    # a residual floor of 1e-12 (above the default tol): e = (x, 1e-12) stalls unreachable
    floor = gauss_newton(lambda x, i: (np.c_[x, np.full(len(x), 1e-12)], np.tile([[[1.0], [0.0]]], (len(x), 1, 1))), np.ones((1, 1)))
    assert floor.status.tolist() == [UNREACHABLE]
    # a Jacobian 100 times too large: every step is accepted and removes 1 % of e, so the default cap of 60 stops it
    slow = gauss_newton(line(np.array([[1.0]]), jac=100.0), np.zeros((1, 1)))
    assert slow.status.tolist() == [redkin.chains.solve.MAX_ITERATIONS] and slow.iterations.tolist() == [60]
    np.testing.assert_allclose(slow.residual, [0.99**60], rtol=1e-6)
    nan_jac = gauss_newton(line(np.array([[1.0]]), jac=np.nan), np.zeros((1, 1)))
    assert nan_jac.status.tolist() == [redkin.chains.solve.NON_FINITE] and nan_jac.iterations.tolist() == [0]


def test_rejected_steps_raise_the_damping_tenfold_until_it_passes_its_cap():
    """A Jacobian of the wrong sign: every step raises |e| and is rejected, mu = 1e-8 * 10^k passes 1e8 after
    k = 17 rejections; the pose then stalls (unreachable: J has full rank) at x0 with its residual."""
    sol = gauss_newton(lambda x, i: (x - 2.0, -np.ones((x.shape[0], 1, 1))), np.zeros((1, 1)))
    assert sol.status.tolist() == [UNREACHABLE] and sol.iterations.tolist() == [17]
    assert sol.x.tolist() == [[0.0]] and sol.residual.tolist() == [2.0]


def test_planar_rr_actuation_closed_form_equals_the_screw_row_and_pins_its_status():
    """PlanarRRIK.actuation_T against the general route (leg IK + Joshi-Tsai, the same chain without its closed
    form) for p = (x, y, phi), and its status: in reach, out of reach, off the plane by tol and 2 tol [m] (exact
    binary numbers), tilted by 1 - cos = tol and 2 tol, stretched elbow (singular), NaN (non_finite)."""
    from redkin.chains import planar_rr_leg
    from redkin.chains.motion import actuation_T
    from redkin.core.rotations import rot_z

    tol = 2.0**-40
    B, A = np.array([0.25, 0.5, 0.0]), np.array([0.125, -0.25, 0.0])  # exact in binary
    leg = planar_rr_leg("RRR", B, 0.5, 0.5, A, np.eye(3), B + [0.6, 0.0, 0.0] - A)
    general = Chain(leg.joints, leg.home_R, leg.home_r, leg.name, leg.actuated, leg.home_values)
    phi = np.array([0.1, -0.2, 0.3, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    R = rot_z(phi)
    a = B + np.array([[0.6, 0.1, 0.0], [0.5, -0.2, 0.0], [0.3, 0.4, 0.0], [1.2, 0.0, 0.0], [0.6, 0.0, tol], [0.6, 0.0, 2 * tol],
                      [0.6, 0.0, 0.0], [0.6, 0.0, 0.0], [1.0, 0.0, 0.0], [np.nan, 0.0, 0.0]])  # the platform point
    for k, c in ((6, 1.0 - tol), (7, 1.0 - 2 * tol)):  # tilt about X with cos = c exactly
        s = np.sqrt(1.0 - c * c)
        R[k] = [[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]]
    r = a - R @ A
    J_r = np.broadcast_to(np.array([[1.0, 0, 0], [0, 1.0, 0], [0, 0, 0]])[:, :, None], (3, 3, 10))
    J_w = np.broadcast_to(np.array([[0.0, 0, 0], [0, 0, 0], [0, 0, 1.0]])[:, :, None], (3, 3, 10))
    rT, RT = r.T.copy(), np.moveaxis(R, 0, -1).copy()
    with np.errstate(invalid="ignore"):
        value, row, status = leg.closed_form.actuation_T(leg, rT, RT, J_r, J_w, tol=tol)
    assert status.tolist() == [0, 0, 0, UNREACHABLE, 0, UNREACHABLE, 0, UNREACHABLE, redkin.chains.solve.SINGULAR, 3]
    ok = status == 0
    assert np.isnan(value[~ok & (status != 2)]).all() and np.isnan(row[:, ~ok]).all() and np.isfinite(row[:, ok]).all()
    gv, grow, gst = actuation_T(general, rT[:, :3], RT[..., :3], J_r[..., :3], J_w[..., :3])
    assert (gst == 0).all()
    np.testing.assert_allclose(value[:3], gv, atol=1e-12)
    np.testing.assert_allclose(row[:, :3], grow, atol=1e-9)
    # the in-plane pose of the boundary cases: the base angle of the elbow-up branch, a = (0.6, 0): acos(0.6)
    np.testing.assert_allclose(value[4], np.arccos(0.6), atol=1e-12)
