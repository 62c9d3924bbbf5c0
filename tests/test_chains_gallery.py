"""The gallery machines (chains.gallery): metadata, DOF by the screw check, leg IK/FK round trips,
J_b against central differences and against each machine's own closed-form actuator formula, the
workspace grid, and each non-redundant machine as its redundant sibling minus the extra leg(s)."""

import re

import numpy as np
import pytest

from redkin.chains import DerivedMotion, XYZRxRyRz, actuated_joint_jacobian, examples, leg_ik, platform_dof
from redkin.chains.gallery import GALLERY, STEWART_BASE_DEG, STEWART_EXTRA_DEG, STEWART_PLATFORM_DEG
from redkin.core.rotations import rot_x, rot_y, rot_z

NAMES = list(GALLERY)
H = 1e-6
#: (n, m, actuator kinds) each machine must have
EXPECTED = {
    "4-RPR": (3, 4, "PPPP"), "3-RPR": (3, 3, "PPP"), "xy-3RR": (2, 3, "RRR"), "xy-2RR": (2, 2, "RR"),
    "3-PRS": (3, 3, "PPP"), "6-UPS": (6, 6, "P" * 6), "6-UPS+1": (6, 7, "P" * 7), "6-UPS+2": (6, 8, "P" * 8),
}


@pytest.fixture(scope="module")
def gallery():
    return {name: build() for name, build in GALLERY.items()}


def random_box_poses(g, rng, count):
    return rng.uniform(g.lower, g.upper, size=(count, g.n))


def actuator_values(g, p):
    """q (N, m) [m or rad]: every actuated joint's value at the derived motion, by each leg's IK."""
    sol = g.motion.solve(p)
    assert sol.success.all(), sol.reason
    cols = []
    for leg in g.actuated_legs:
        ik = leg_ik(leg, sol.R, sol.r)
        assert ik.success.all(), ik.reason
        cols.append(leg.values(ik.theta)[:, leg.actuated])
    return np.stack(cols, -1)


def central_difference(f, p, h=H):
    cols = []
    for j in range(p.shape[1]):
        e = np.zeros(p.shape[1])
        e[j] = h
        cols.append((f(p + e) - f(p - e)) / (2 * h))
    return np.stack(cols, -1)


# ---------------------------------------------------------------- metadata


def test_the_gallery_holds_the_machines_of_the_issue(gallery):
    assert set(gallery) == set(EXPECTED)
    for name, g in gallery.items():
        assert g.name == name and re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9._+-]*", name)
        n, m, kinds = EXPECTED[name]
        assert (g.n, g.m, "".join(g.actuator_kinds)) == (n, m, kinds), name
        assert g.actuator_units == tuple({"P": "m", "R": "rad"}[k] for k in kinds)
        assert len(g.description) > 20 and ("illustrative" in g.source or "docs/reference-machines.md" in g.source)
        assert len(g.legs) == m  # no passive leg among these
        assert len(g.strokes) == m and all(lo < hi for lo, hi in g.strokes)


def test_summary_lines_name_the_motion_and_its_parasitic_coordinates(gallery):
    import json

    rows = {name: g.summary() for name, g in gallery.items()}
    assert json.loads(json.dumps(rows)) == rows
    assert rows["3-PRS"]["motion"] == "z, alpha, beta (derived: x, y, gamma)"
    assert rows["xy-3RR"]["motion"] == "x, y (derived: z, alpha, beta, gamma)" and rows["xy-3RR"]["actuators"] == "RRR"
    assert rows["6-UPS+2"]["motion"] == "x, y, z, alpha, beta, gamma" and (rows["6-UPS+2"]["n"], rows["6-UPS+2"]["m"]) == (6, 8)


@pytest.mark.parametrize("name", NAMES)
def test_box_step_window_and_nominal_pose_follow_the_grid_rule(gallery, name):
    g = gallery[name]
    lo, hi, step, window, nominal = (np.array(v, float) for v in (g.lower, g.upper, g.step, g.window, g.nominal))
    assert (lo < hi).all() and (step > 0).all()
    for size in (hi - lo, window):
        k = size / step
        np.testing.assert_allclose(k, np.rint(k), atol=1e-9)  # the step divides the span and the window
    assert (window > 0).all() and (window <= hi - lo + 1e-12).all()
    assert ((lo <= nominal) & (nominal <= hi)).all()
    grid = g.grid()
    assert grid.shape == (int(np.prod(np.rint((hi - lo) / step) + 1)), g.n)
    np.testing.assert_allclose(grid.min(0), lo, atol=1e-12)
    np.testing.assert_allclose(grid.max(0), hi, atol=1e-12)
    # the legs are written at the nominal pose
    r, R, _, _ = g.motion.description.frames(g.motion.reference)
    np.testing.assert_allclose(g.motion.reference[g.motion.index_independent], nominal, atol=1e-15)
    for leg in g.legs:
        np.testing.assert_allclose(leg.home_r, r, atol=1e-15)
        np.testing.assert_allclose(leg.home_R, R, atol=1e-15)


# ---------------------------------------------------------------- kinematics


@pytest.mark.parametrize("name", NAMES)
def test_dof_by_the_screw_check_equals_n_at_the_nominal_pose(gallery, name):
    g = gallery[name]
    sol = g.motion.solve(np.array(g.nominal))
    assert sol.success
    check = platform_dof(g.legs, sol.R, sol.r)
    assert int(check.dof) == g.n and all((s == 0).all() for s in check.leg_status)


@pytest.mark.parametrize("name", NAMES)
def test_leg_ik_and_leg_forward_kinematics_round_trip(gallery, name, rng):
    g = gallery[name]
    sol = g.motion.solve(random_box_poses(g, rng, 50))
    assert sol.success.all()
    for leg in g.legs:
        ik = leg_ik(leg, sol.R, sol.r)
        assert ik.success.all(), (leg.name, ik.reason)
        R, r = leg.forward(ik.theta)
        assert np.max(np.abs(R - sol.R)) < 1e-12 and np.max(np.abs(r - sol.r)) < 1e-12
        again = leg_ik(leg, R, r)
        assert np.max(np.abs(again.theta - ik.theta)) < 1e-10  # the same branch (working mode) again
    for leg, theta in zip(g.motion.chains, sol.theta):  # the derived motion's own joint values close every chain
        R, r = leg.forward(theta)
        assert np.max(np.abs(R - sol.R)) < 1e-12 and np.max(np.abs(r - sol.r)) < 1e-12


@pytest.mark.parametrize("name", NAMES)
def test_screw_inverse_jacobian_matches_central_differences(gallery, name, rng):
    g = gallery[name]
    p = random_box_poses(g, rng, 50)
    sol = g.motion.solve(p)
    J_b = np.stack(
        [actuated_joint_jacobian(leg, leg_ik(leg, sol.R, sol.r).theta, sol.r, sol.J_r, sol.J_w) for leg in g.actuated_legs], -2
    )
    fd = central_difference(lambda x: actuator_values(g, x), p)
    assert J_b.shape == (50, g.m, g.n)
    assert np.max(np.abs(J_b - fd)) / np.max(np.abs(fd)) < 1e-6


def _points(legs, kind):
    """(m, 3) the base centres B_i and platform points A_i (platform frame, reference R = I) of distance legs."""
    B = np.array([leg.joints[0].point for leg in legs])
    A0 = np.array([leg.joints[-1].point for leg in legs]) - legs[0].home_r
    return B if kind == "B" else A0


@pytest.mark.parametrize("name", ["4-RPR", "3-RPR"])
def test_rpr_lengths_are_the_planar_closed_form(gallery, name, rng):
    """q_i = |(x, y, 0) + Rz(gamma) A_i - B_i| with the stated layout, independent of the chains."""
    g = gallery[name]
    p = random_box_poses(g, rng, 40)
    deg = np.array([45.0, 135.0, 225.0, 315.0])[: g.m]
    B = 0.6 * np.stack((np.cos(np.radians(deg)), np.sin(np.radians(deg)), 0 * deg), -1)
    A = 0.15 * np.stack((np.cos(np.radians(deg + 90)), np.sin(np.radians(deg + 90)), 0 * deg), -1)
    r = np.stack((p[:, 0], p[:, 1], 0 * p[:, 0]), -1)
    q = np.linalg.norm(r[:, None] + np.einsum("nij,mj->nmi", rot_z(p[:, 2]), A) - B, axis=-1)
    np.testing.assert_allclose(actuator_values(g, p), q, atol=1e-12)
    sol = g.motion.solve(p)
    np.testing.assert_allclose(sol.x[:, [2, 3, 4]], 0.0, atol=1e-12)  # the motion is planar


@pytest.mark.parametrize("name", ["xy-3RR", "xy-2RR"])
def test_xy_arm_angles_are_the_planar_rr_closed_form(gallery, name, rng):
    """theta_i = atan2(c_y, c_x) + acos((l1^2 + d^2 - l2^2) / (2 l1 d)), c = pin - B_i (elbow counter-clockwise),
    and the parasitic gamma is the turn of distal link 1."""
    g = gallery[name]
    p = random_box_poses(g, rng, 40)
    deg = np.radians([90.0, 210.0, 330.0][: g.m])
    B = 0.3 * np.stack((np.cos(deg), np.sin(deg)), -1)
    c = p[:, None, :] - B
    d = np.linalg.norm(c, axis=-1)
    theta = np.arctan2(c[..., 1], c[..., 0]) + np.arccos(d / (2 * 0.25))  # l1 = l2 = 0.25
    q = actuator_values(g, p)
    np.testing.assert_allclose(np.angle(np.exp(1j * (q - theta))), 0.0, atol=1e-12)
    sol = g.motion.solve(p)
    np.testing.assert_allclose(sol.x[:, [2, 3, 4]], 0.0, atol=1e-12)
    elbow = B[0] + 0.25 * np.stack((np.cos(theta[:, 0]), np.sin(theta[:, 0])), -1)
    elbow0 = B[0] + 0.25 * np.array([np.cos(np.radians(90) + np.arccos(0.6) + np.pi), np.sin(np.radians(90) + np.arccos(0.6) + np.pi)])
    distal = np.arctan2(*(p - elbow).T[::-1])
    distal0 = np.arctan2(*(-elbow0)[::-1])
    np.testing.assert_allclose(np.angle(np.exp(1j * (sol.x[:, 5] - (distal - distal0)))), 0.0, atol=1e-12)


@pytest.mark.parametrize("name", ["6-UPS", "6-UPS+1", "6-UPS+2"])
def test_stewart_lengths_are_the_distance_closed_form(gallery, name, rng):
    """q_i = |r + Rx Ry Rz A_i - B_i| with the Wolfram layout (radii 0.15 / 0.1 m, height 0.15 m)."""
    g = gallery[name]
    pairs = np.array(list(zip(STEWART_BASE_DEG, STEWART_PLATFORM_DEG)) + list(STEWART_EXTRA_DEG))[: g.m]
    b, a = np.radians(pairs.T)
    B = 0.15 * np.stack((np.cos(b), np.sin(b), 0 * b), -1)
    A = 0.1 * np.stack((np.cos(a), np.sin(a), 0 * a), -1)
    np.testing.assert_allclose(np.linalg.norm(A[:, None] - A[None], axis=-1)[0, 1], 2 * 0.1 * np.sin(np.radians(15)), rtol=1e-12)
    p = random_box_poses(g, rng, 40)
    R = rot_x(p[:, 3]) @ rot_y(p[:, 4]) @ rot_z(p[:, 5])
    q = np.linalg.norm(p[:, None, :3] + np.einsum("nij,mj->nmi", R, A) - B, axis=-1)
    np.testing.assert_allclose(actuator_values(g, p), q, atol=1e-12)
    np.testing.assert_allclose(actuator_values(g, np.array([g.nominal]))[0, :6], 0.170350338674353, rtol=1e-12)  # the source's initialLengths


#: legDirections of the source's Components.Legs (its axes: x, y up, z), leg i from B_i to A_i at the nominal pose
WOLFRAM_LEG_DIRECTIONS = [
    (-0.435444956563936, 0.880538313966868, 0.187189656336606), (0.379833475995148, 0.880538313966868, -0.283511566165877),
    (0.0556114805687882, 0.880538313966868, -0.470701222502483), (0.0556114805687882, 0.880538313966868, 0.470701222502483),
    (0.379833475995148, 0.880538313966868, 0.283511566165877), (-0.435444956563936, 0.880538313966868, -0.187189656336606),
]


def test_stewart_leg_directions_are_the_sources_read_in_our_axes(gallery):
    """The prismatic joints' directions at the nominal pose equal the source's legDirections with (x, y, z) -> (x, z, y)."""
    for extra_legs_too in ("6-UPS", "6-UPS+2"):
        legs = gallery[extra_legs_too].legs
        d = np.array([leg.joints[1].direction for leg in legs[:6]])
        np.testing.assert_allclose(d, np.array(WOLFRAM_LEG_DIRECTIONS)[:, [0, 2, 1]], atol=1e-14)


def test_3prs_derived_motion_closes_every_leg(gallery, rng):
    """docs/reference-machines.md: slider at B_i + s_i Z, hinge axis t_i; the derived x, y, gamma put each S centre in its hinge
    plane at distance L = 0.4 from the slider, to 1e-12."""
    g = gallery["3-PRS"]
    p = random_box_poses(g, rng, 50)
    sol = g.motion.solve(p)
    s = actuator_values(g, p)
    for i, deg in enumerate((90.0, 210.0, 330.0)):
        phi = np.radians(deg)
        B = 0.3 * np.array([np.cos(phi), np.sin(phi), 0.0])
        t = np.array([-np.sin(phi), np.cos(phi), 0.0])
        a = sol.r + sol.R @ (0.15 * np.array([np.cos(phi), np.sin(phi), 0.0]))
        assert np.max(np.abs((a - B) @ t)) < 1e-12
        link = a - B - s[:, i : i + 1] * np.array([0.0, 0.0, 1.0])
        assert np.max(np.abs(np.linalg.norm(link, axis=-1) - 0.4)) < 1e-12
        assert (link[:, 2] > 0).all()  # the slider below its spherical joint


@pytest.mark.parametrize("name", [n for n in NAMES if n not in ("6-UPS", "6-UPS+1")])  # their legs, box and strokes are 6-UPS+2's
def test_every_grid_sample_is_reachable_with_finite_actuator_values_inside_the_strokes(gallery, name):
    g = gallery[name]
    grid = g.grid()
    sol = g.motion.solve(grid)
    assert sol.success.all(), dict(zip(*np.unique(sol.reason, return_counts=True)))
    for leg, (lo, hi) in zip(g.actuated_legs, g.strokes):
        ik = leg_ik(leg, sol.R, sol.r)
        assert ik.success.all()
        q = leg.values(ik.theta)[:, leg.actuated]
        assert np.isfinite(q).all() and (lo < q.min()) and (q.max() < hi), (leg.name, q.min(), q.max())


# ---------------------------------------------------------------- non-redundant siblings


def same_leg(a, b):
    return (
        a.letters == b.letters and a.actuated == b.actuated
        and np.array_equal(a.screw_axes, b.screw_axes) and np.array_equal(a.home_values, b.home_values)
        and np.array_equal(a.home_R, b.home_R) and np.array_equal(a.home_r, b.home_r)
    )


def assert_without_extra_legs(small, big, extra):
    keep = [leg for i, leg in enumerate(big.legs, start=1) if i not in extra]
    assert len(small.legs) == len(keep) == len(big.legs) - len(extra) and small.m == big.m - len(extra)
    assert all(same_leg(a, b) for a, b in zip(small.legs, keep))
    assert small.motion.independent == big.motion.independent
    assert np.array_equal(small.motion.reference, big.motion.reference)
    kept_chains = [c for c in big.motion.chains if any(c is leg for leg in keep) or not any(c is leg for leg in big.legs)]
    assert len(small.motion.chains) == len(kept_chains) and all(same_leg(a, b) for a, b in zip(small.motion.chains, kept_chains))


@pytest.mark.parametrize("name", [n for n in NAMES if GALLERY[n]().extends])
def test_each_redundant_machine_is_its_non_redundant_sibling_plus_the_extra_legs(gallery, name):
    big = gallery[name]
    small = gallery[big.extends]
    assert name in small.extended_by and small.m == small.n
    assert_without_extra_legs(small, big, big.extra_legs)
    for field in ("tool", "nominal", "lower", "upper", "step", "window"):
        assert getattr(small, field) == getattr(big, field)
    assert small.strokes == tuple(s for i, s in enumerate(big.strokes, start=1) if i not in big.extra_legs)


def test_3prs_is_the_library_3prs_ups_without_its_ups_leg(gallery):
    small = gallery["3-PRS"]
    motion, legs = examples.prs_ups()
    assert small.extended_by == ("3-PRS-UPS",)
    assert len(legs) == 4 and legs[3].letters == "UPS"
    assert all(same_leg(a, b) for a, b in zip(small.legs, legs[:3]))
    assert small.motion.independent == motion.independent and all(same_leg(a, b) for a, b in zip(small.motion.chains, motion.chains))


def test_the_redundant_actuator_raises_the_smallest_singular_value_of_J_b(gallery):
    """What the extra leg buys: over the grid, sigma_min(J_b) of the redundant machine >= the non-redundant one's
    at every sample (adding rows to J_b cannot lower it), and strictly above at the worst sample."""
    for big_name in ("4-RPR", "xy-3RR", "6-UPS+1"):
        worst = []
        for g in (gallery[big_name], gallery[gallery[big_name].extends]):
            grid = g.grid()[::7]
            sol = g.motion.solve(grid)
            J = np.stack([actuated_joint_jacobian(leg, leg_ik(leg, sol.R, sol.r).theta, sol.r, sol.J_r, sol.J_w) for leg in g.actuated_legs], -2)
            worst.append(np.linalg.svd(J, compute_uv=False)[:, -1])
        assert (worst[0] >= worst[1] - 1e-12).all() and worst[0].min() > worst[1].min()


# ---------------------------------------------------------------- a 6-DOF motion with no constraining leg


def test_a_six_dof_motion_without_constraining_legs_is_the_pose_description_itself(rng):
    motion = DerivedMotion(XYZRxRyRz(), XYZRxRyRz.coordinates, (), (0.0, 0.0, 0.15, 0.0, 0.0, 0.0))
    p = rng.uniform(-0.3, 0.3, size=(20, 6))
    sol = motion.solve(p)
    assert sol.success.all()
    np.testing.assert_array_equal(sol.x, p)
    np.testing.assert_allclose(sol.J_r, np.broadcast_to(np.eye(3, 6), (20, 3, 6)), atol=0)
    # omega by central differences of R: [omega]x = R' R^T
    dR = central_difference(lambda x: motion.solve(x).R.reshape(-1, 9), p).reshape(20, 3, 3, 6)
    W = np.einsum("nijk,nlj->nilk", dR, sol.R)
    omega = np.stack((W[:, 2, 1], W[:, 0, 2], W[:, 1, 0]), 1)
    np.testing.assert_allclose(sol.J_w, omega, atol=1e-8)
    with np.errstate(invalid="ignore"):  # cos(inf) in the pose description
        bad = motion.solve(np.array([[np.nan, 0, 0.15, 0, 0, 0], [0, 0, 0.15, np.inf, 0, 0]]))
    assert list(bad.reason) == ["non_finite", "non_finite"]
