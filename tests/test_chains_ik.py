"""Leg inverse kinematics: closed forms against the general Newton, FK round trips, status as data."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from redkin.chains import distance_leg, planar_rr_leg, rail_link_leg, solve_leg_ik
from redkin.chains.solve import STATUS
from redkin.core.rotations import rot_x, rot_y, rot_z

X, Y, Z = np.eye(3)
HOME = (np.eye(3), np.array([0.0, 0.0, 0.5]))


def small_rotations(rng, N, scale=0.3):
    return Rotation.from_rotvec(rng.uniform(-scale, scale, size=(N, 3))).as_matrix()


def assert_closes(chain, theta, R, r, atol=1e-12):
    """Forward kinematics of the solution reproduces the platform frame."""
    R_l, r_l = chain.forward(theta)
    np.testing.assert_allclose(R_l, R, atol=atol, rtol=0)
    np.testing.assert_allclose(r_l, r, atol=atol, rtol=0)


UPS = distance_leg("UPS", "U", (0.4, 0.1, 0.0), (X, Y), "S", (0.15, 0.0, 0.0), (), *HOME)


def test_ups_closed_form_is_the_length_between_centres_and_closes_the_leg(rng):
    N = 100
    R = small_rotations(rng, N)
    r = rng.uniform([-0.1, -0.1, 0.4], [0.1, 0.1, 0.6], size=(N, 3))
    sol = UPS.closed_form.solve(UPS, R, r)
    assert (sol.reason == "converged").all()
    q = np.linalg.norm(r + R @ np.array([0.15, 0.0, 0.0]) - np.array([0.4, 0.1, 0.0]), axis=1)  # Eqs. (7)-(9)
    np.testing.assert_allclose(UPS.values(sol.theta)[:, UPS.actuated], q, atol=1e-15)
    assert_closes(UPS, sol.theta, R, r)


@pytest.mark.parametrize(
    "leg, motion",
    [
        (UPS, "any"),
        # UPU: U (X, Y) at the base, U (Y, X) at the platform: rotations R = Rx(a) Ry(b) (the paper's chains 2, 4)
        (distance_leg("UPU", "U", (-0.35, 0, 0), (X, Y), "U", (-0.2, 0, 0), (Y, X), *HOME), "rxry"),
        # RPU: R about X at the base, U (X, Y) at the platform, leg in the plane x = 0 (chains 1, 3)
        (distance_leg("RPU", "R", (0, 0.6, 0), (X,), "U", (0, 0.3, 0), (X, Y), *HOME), "rpu"),
    ],
)
def test_distance_closed_form_equals_general_newton(leg, motion, rng):
    N = 60
    a, b = rng.uniform(-0.2, 0.2, size=(2, N))
    if motion == "any":
        R = small_rotations(rng, N)
        r = rng.uniform([-0.1, -0.1, 0.4], [0.1, 0.1, 0.6], size=(N, 3))
    else:  # poses the leg can reach: R = Rx(a) Ry(b), and for RPU the platform point on x = 0
        R = rot_x(a) @ rot_y(b)
        z = rng.uniform(0.45, 0.6, size=N)
        r = np.stack((np.zeros(N), -z * np.sin(a), z * np.cos(a)), -1)
    closed = leg.closed_form.solve(leg, R, r)
    newton = solve_leg_ik(leg, R, r)
    assert (closed.reason == "converged").all() and (newton.reason == "converged").all()
    assert_closes(leg, closed.theta, R, r)
    assert_closes(leg, newton.theta, R, r)
    np.testing.assert_allclose(newton.theta, closed.theta, atol=1e-9)


def rrr_leg(mode=1.0):
    B = np.array([0.5, 0.5, 0.0])
    return planar_rr_leg("RRR", B, 0.45, 0.45, 0.1 * B / np.linalg.norm(B), mode=mode), B


def test_planar_rr_closed_form_is_library_formula_and_equals_newton(rng):
    leg, B = rrr_leg()
    N = 80
    phi = rng.uniform(-0.3, 0.3, N)
    R = rot_z(phi)
    r = np.stack((rng.uniform(-0.2, 0.2, N), rng.uniform(-0.2, 0.2, N), np.zeros(N)), -1)
    closed = leg.closed_form.solve(leg, R, r)
    assert (closed.reason == "converged").all()
    c = r + R @ (0.1 * B / np.linalg.norm(B)) - B  # docs/reference-machines.md, 4-RRR working mode
    d = np.hypot(c[:, 0], c[:, 1])
    theta1 = np.arctan2(c[:, 1], c[:, 0]) + np.arccos((0.45**2 + d**2 - 0.45**2) / (2 * 0.45 * d))
    np.testing.assert_allclose(np.exp(1j * leg.values(closed.theta)[:, 0]), np.exp(1j * theta1), atol=1e-13)
    assert_closes(leg, closed.theta, R, r)
    newton = solve_leg_ik(leg, R, r)
    assert (newton.reason == "converged").all()
    np.testing.assert_allclose(newton.theta, closed.theta, atol=1e-9)


def test_planar_rr_working_modes_put_the_elbow_on_either_side(rng):
    up, B = rrr_leg(1.0)
    down, _ = rrr_leg(-1.0)
    R, r = rot_z(np.array([0.1])), np.array([[0.05, -0.1, 0.0]])
    for leg, sign in ((up, 1.0), (down, -1.0)):
        sol = leg.closed_form.solve(leg, R, r)
        assert_closes(leg, sol.theta, R, r)
        t1 = leg.values(sol.theta)[0, 0]
        elbow = B[:2] + 0.45 * np.array([np.cos(t1), np.sin(t1)])
        a = (r[0] + R[0] @ (0.1 * B / np.linalg.norm(B)))[:2]
        cross = (a - B[:2])[0] * (elbow - B[:2])[1] - (a - B[:2])[1] * (elbow - B[:2])[0]  # > 0: elbow counter-clockwise of B -> A
        assert np.sign(cross) == sign


def prs_leg(deg=210.0, mode=-1.0):
    phi = np.radians(deg)
    u = np.array([np.cos(phi), np.sin(phi), 0.0])
    t = np.array([-np.sin(phi), np.cos(phi), 0.0])
    return rail_link_leg("PRS", 0.3 * u, Z, t, 0.4, 0.15 * u, np.eye(3), [0, 0, 0.45], mode=mode), u, t


def prs_reachable_poses(rng, u, t, N):
    """Platform frames with the spherical centre in the hinge plane (the PRS constraint), built by hand."""
    R = small_rotations(rng, N, 0.25)
    a_off = R @ (0.15 * u)
    s = rng.uniform(-0.05, 0.05, size=N)  # radial offset of the spherical centre in the hinge plane
    centre = (0.15 + s)[:, None] * u + rng.uniform(0.35, 0.55, N)[:, None] * Z
    return R, centre - a_off


def test_rail_link_closed_form_is_slider_formula_and_equals_newton(rng):
    leg, u, t = prs_leg()
    R, r = prs_reachable_poses(rng, u, t, 60)
    closed = leg.closed_form.solve(leg, R, r)
    assert (closed.reason == "converged").all()
    c = r + R @ (0.15 * u) - 0.3 * u
    h = c[:, 2]
    s = h - np.sqrt(0.4**2 - np.sum(c[:, :2] ** 2, axis=1))  # slider below the spherical joint
    np.testing.assert_allclose(leg.values(closed.theta)[:, 0], s, atol=1e-14)
    assert_closes(leg, closed.theta, R, r)
    newton = solve_leg_ik(leg, R, r)
    assert (newton.reason == "converged").all()
    np.testing.assert_allclose(newton.theta, closed.theta, atol=1e-9)


def test_batched_solve_equals_one_by_one(rng):
    R = small_rotations(rng, 5)
    r = rng.uniform([-0.1, -0.1, 0.4], [0.1, 0.1, 0.6], size=(5, 3))
    batch = solve_leg_ik(UPS, R, r)
    for i in range(5):
        one = solve_leg_ik(UPS, R[i], r[i])
        assert one.theta.shape == (6,) and one.status.shape == ()
        np.testing.assert_allclose(one.theta, batch.theta[i], atol=1e-15)


def test_unreachable_and_bad_poses_are_data_not_exceptions(rng):
    leg, u, t = prs_leg()
    R = np.stack([np.eye(3)] * 4)
    # off the hinge plane; out of the link's reach; NaN; fine
    centre_off = 0.15 * u + 0.05 * t
    r = np.array([centre_off + [0, 0, 0.45], 0.15 * u + 0.8 * u + [0, 0, 0.45], [np.nan, 0, 0.45], [0, 0, 0.45]]) - 0.15 * u
    closed = leg.closed_form.solve(leg, R, r)
    newton = solve_leg_ik(leg, R, r)
    assert list(closed.reason) == ["unreachable", "unreachable", "non_finite", "converged"]
    assert list(newton.reason) == ["unreachable", "unreachable", "non_finite", "converged"]
    assert newton.residual[0] > 1e-3 and np.isfinite(newton.theta[:2]).all()


def test_iterations_are_bounded_and_reported(rng):
    R = small_rotations(rng, 3)
    r = rng.uniform([-0.1, -0.1, 0.4], [0.1, 0.1, 0.6], size=(3, 3))
    sol = solve_leg_ik(UPS, R, r, max_iter=1)
    assert list(sol.reason) == ["max_iterations"] * 3 and (sol.iterations == 1).all()
    far = solve_leg_ik(UPS, np.eye(3), [0.0, 0.0, 5e3])
    assert far.reason == "diverged"
    assert STATUS.index("diverged") == 4 and STATUS.index("unreachable") == 5


def test_bad_frames_and_starts_name_the_field():
    from redkin.errors import InputError

    with pytest.raises(InputError, match=r"platform frame: R: expected rotation matrices"):
        solve_leg_ik(UPS, 2 * np.eye(3), [0, 0, 0.5])
    with pytest.raises(InputError, match=r"platform frame: expected R \(\.\.\., 3, 3\)"):
        solve_leg_ik(UPS, np.eye(2), [0, 0, 0.5])
    with pytest.raises(InputError, match=r"UPS: start: expected \(6,\) or \(\.\.\., 6\)"):
        solve_leg_ik(UPS, np.eye(3), [0, 0, 0.5], start=np.zeros(4))


def test_status_vocabulary_is_the_forward_kinematics_one():
    from redkin.analysis.forward import FK_STATUS

    assert STATUS[: len(FK_STATUS)] == tuple(FK_STATUS)
    assert STATUS == ("converged", "max_iterations", "singular", "non_finite", "diverged", "unreachable")
