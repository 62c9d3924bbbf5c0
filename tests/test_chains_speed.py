"""The pose-last fast path of the derived motion (issue 10 speed target) against the general path.

Fast: DerivedMotion.solve_T (Newton on the hinge-plane constraints, pose-last) and
chains.motion.actuation_T (closed-form J_b rows). References: the general closure solve of every
joint (DerivedMotion.solve(method="general")), the Joshi-Tsai rows of chains.actuation with the
general Newton leg IK, and central differences of the composite p -> q and p -> TCP maps.
"""

import numpy as np
import pytest

from redkin.chains import Chain, DerivedMotion, XYZRxRyRz, actuated_joint_jacobian, examples, rail_link_leg, solve_leg_ik
from redkin.chains.motion import PoseLastMotion, actuation_T
from redkin.errors import InputError

LO, HI = [0.35, -0.25, -0.25], [0.55, 0.25, 0.25]  # docs/reference-machines.md workspace box of 3-PRS-UPS
TOOL = np.array([0.0, 0.0, 0.1])
SUBSETS = ((0, 1, 2), (0, 1, 3), (0, 2, 3), (1, 2, 3))
Z = np.array([0.0, 0.0, 1.0])


@pytest.fixture(scope="module")
def prs():
    return examples.prs_ups()


@pytest.fixture(scope="module")
def poses():
    return np.random.default_rng(20261213).uniform(LO, HI, size=(200, 3))


@pytest.fixture(scope="module")
def general(prs, poses):
    return prs[0].solve(poses, method="general")


def leading(a):
    """Pose-last (..., N) -> (N, ...)."""
    return np.moveaxis(a, -1, 0)


def rel(a, b):
    return np.max(np.abs(a - b)) / np.max(np.abs(b))


def without_closed_form(chain):
    return Chain(chain.joints, chain.home_R, chain.home_r, chain.name, chain.actuated, chain.home_values)


def test_fast_path_equals_the_general_closure_solve(prs, poses, general):
    motion, _ = prs
    assert motion.fast
    assert not examples.tricept()[0].fast and not examples.rrr4()[0].fast  # no rail-link constraint legs
    assert not examples.paper_machine(0.3, 0.2, 0.6, 0.35)[0].fast
    fast = motion.solve_T(poses.T)
    assert (general.reason == "converged").all() and fast.success.all()
    assert np.max(np.abs(leading(fast.x) - general.x)) <= 1e-12
    assert np.max(np.abs(leading(fast.r) - general.r)) <= 1e-12
    assert np.max(np.abs(leading(fast.R) - general.R)) <= 1e-12
    assert rel(leading(fast.J_r), general.J_r) <= 1e-9
    assert rel(leading(fast.J_w), general.J_w) <= 1e-9
    assert fast.residual.max() <= 1e-13
    np.testing.assert_array_equal(fast.x[[2, 3, 4]], poses.T)


def test_blocks_do_not_change_the_result(prs, poses):
    motion, _ = prs
    one, blocks = motion.solve_T(poses.T), motion.solve_T(poses.T, block=7)
    for field in PoseLastMotion.__dataclass_fields__:
        np.testing.assert_array_equal(getattr(blocks, field), getattr(one, field))


def test_closed_form_rows_equal_the_screw_rows_of_the_general_leg_ik(prs, poses, general):
    """PRS sliders (force along the link) and the UPS leg (Eq. 14): value and J_b row."""
    motion, legs = prs
    fast = motion.solve_T(poses.T)
    for leg in legs:
        value, row, status = actuation_T(leg, fast.r, fast.R, fast.J_r, fast.J_w)
        assert (status == 0).all()
        ik = solve_leg_ik(leg, general.R, general.r)  # general Newton, no closed form
        assert ik.success.all()
        ref_row = actuated_joint_jacobian(leg, ik.theta, general.r, general.J_r, general.J_w)
        assert rel(leading(row), ref_row) <= 1e-9, leg.name
        np.testing.assert_allclose(value, leg.values(ik.theta)[:, leg.actuated], atol=1e-12)
        # a leg without a closed form takes the general route inside actuation_T: the same numbers
        v2, row2, status2 = actuation_T(without_closed_form(leg), fast.r, fast.R, fast.J_r, fast.J_w)
        assert (status2 == 0).all()
        assert rel(row2, row) <= 1e-9
        np.testing.assert_allclose(v2, value, atol=1e-12)


def composite_q_and_tcp(motion, legs, p):
    """p (N, 3) -> q (N, 4) actuator values and TCP (N, 3), by the general closure solve and Newton leg IK."""
    sol = motion.solve(p, method="general", joint_rates=False)
    assert (sol.reason == "converged").all()
    q = [legs[i].values(sol.theta[i])[:, 0] for i in range(3)]
    ik = solve_leg_ik(legs[3], sol.R, sol.r)
    assert ik.success.all()
    q.append(legs[3].values(ik.theta)[:, legs[3].actuated])
    return np.stack(q, -1), sol.r + sol.R @ TOOL


def test_lfni_and_every_E_S_equal_those_of_central_differences_of_the_composite_map(prs, poses):
    """E(S) = ||J_t J_bS^-1||_F (Theta = 1) for the four 3-subsets, and LFNI = min E(S)."""
    motion, legs = prs
    h = 1e-6
    J_b, J_t = [], []
    for j in range(3):
        e = np.zeros(3)
        e[j] = h
        (qp, tp), (qm, tm) = composite_q_and_tcp(motion, legs, poses + e), composite_q_and_tcp(motion, legs, poses - e)
        J_b.append((qp - qm) / (2 * h))
        J_t.append((tp - tm) / (2 * h))
    J_b, J_t = np.stack(J_b, -1), np.stack(J_t, -1)  # (N, 4, 3), (N, 3, 3)
    reference = np.array([[np.linalg.norm(J_t[k] @ np.linalg.inv(J_b[k, list(S)])) for S in SUBSETS] for k in range(len(poses))])

    fast = motion.solve_T(poses.T)
    rows = np.stack([actuation_T(leg, fast.r, fast.R, fast.J_r, fast.J_w)[1] for leg in legs])  # (4, 3, N)
    t = np.einsum("ijn,j->in", fast.R, TOOL)
    Jt = fast.J_r - np.cross(t.T[:, :, None], leading(fast.J_w), axis=1).transpose(1, 2, 0)
    E = np.array([[np.linalg.norm(Jt[:, :, k] @ np.linalg.inv(rows[list(S), :, k])) for S in SUBSETS] for k in range(len(poses))])
    assert np.max(np.abs(E - reference) / reference) <= 1e-6
    assert np.max(np.abs(E.min(axis=1) - reference.min(axis=1)) / reference.min(axis=1)) <= 1e-6


def short_link_motion(length=0.16):
    """3-PRS of docs/reference-machines.md with links of ``length`` [m] (0.15 reaches the rail at the reference)."""
    home = (np.eye(3), np.array([0.0, 0.0, 0.45]))
    legs = []
    for i, deg in enumerate((90.0, 210.0, 330.0)):
        phi = np.radians(deg)
        u = np.array([np.cos(phi), np.sin(phi), 0.0])
        legs.append(rail_link_leg(f"PRS {i + 1}", 0.3 * u, Z, (-np.sin(phi), np.cos(phi), 0.0), length, 0.15 * u, *home))
    return DerivedMotion(XYZRxRyRz(), ("z", "alpha", "beta"), tuple(legs), (0.0, 0.0, 0.45, 0.0, 0.0, 0.0))


def test_unreachable_and_non_finite_poses_are_data():
    motion = short_link_motion()
    p = np.random.default_rng(7).uniform([0.35, -0.6, -0.6], [0.55, 0.6, 0.6], size=(40, 3))
    p[0] = np.nan
    fast, general = motion.solve_T(p.T), motion.solve(p, method="general")
    assert fast.status[0] == 3 and general.status[0] == 3  # non_finite
    both = fast.success & general.success
    assert both.sum() >= 5 and (fast.success == general.success).all()
    assert np.max(np.abs(leading(fast.x)[both] - general.x[both])) <= 1e-12
    assert (fast.status[~fast.success] != 0).all() and (fast.status[1:][~fast.success[1:]] == 5).all()  # unreachable
    assert np.isnan(fast.J_r[..., ~fast.success]).all() and np.isnan(fast.J_w[..., ~fast.success]).all()
    reduced = motion.solve(p, method="reduced", joint_rates=False)  # the MotionSolution built on the fast path
    np.testing.assert_array_equal(reduced.success, fast.success)


def test_poses_newton_leaves_go_to_the_damped_solver_with_its_status(prs, poses):
    motion, _ = prs
    capped = motion.solve_T(poses.T, max_iter=2)  # some poses need a third Newton step
    full = motion.solve_T(poses.T)
    left = ~capped.success
    assert 0 < left.sum() < len(poses)
    assert (capped.status[left] == 1).all()  # max_iterations, named by the damped Gauss-Newton
    assert np.isnan(capped.J_r[..., left]).all()
    np.testing.assert_allclose(capped.x[:, ~left], full.x[:, ~left], atol=1e-12)


def test_link_normal_to_the_rail_is_a_singular_actuator():
    """S centre at horizontal distance L from the rail: the slider cannot push, row NaN, status singular.
    (Numbers exact in binary: B = (0.5, 0, 0), A = (0.25, 0, 0), L = 1.)"""
    leg = rail_link_leg("PRS", (0.5, 0.0, 0.0), Z, (0.0, 1.0, 0.0), 1.0, (0.25, 0.0, 0.0), np.eye(3), (0.0, 0.0, 1.0))
    r = np.array([[-0.75, -0.25, 2.0], [0.0, 0.0, 0.0], [1.0, 1.0, 1.0]])  # |u| = 1 (= L), 0.5, 1.75 (> L)
    R = np.repeat(np.eye(3)[:, :, None], 3, axis=2)
    value, row, status = actuation_T(leg, r, R, R.copy(), np.zeros((3, 3, 3)))
    assert status.tolist() == [2, 0, 5]  # singular, converged, unreachable
    assert np.isnan(row[:, 0]).all() and np.isnan(row[:, 2]).all()
    link = np.array([-0.5, 0.0, np.sqrt(0.75)])  # pose 2: s = 1 - sqrt(0.75); row = link / (link . Z)
    np.testing.assert_allclose(row[:, 1], link / link[2], rtol=1e-15)
    np.testing.assert_allclose(value[:2], [1.0, 1.0 - np.sqrt(0.75)], atol=1e-15)
    assert np.isnan(value[2])


def test_bad_input_is_one_clear_error(prs):
    motion, legs = prs
    with pytest.raises(InputError, match=r"motion: p_T: expected \(3, N\) values of \['z', 'alpha', 'beta'\]"):
        motion.solve_T(np.zeros((5, 3)))
    with pytest.raises(InputError, match="motion: block: expected an integer >= 1, got 0"):
        motion.solve_T(np.zeros((3, 5)), block=0)
    with pytest.raises(InputError, match="motion: method: expected"):
        motion.solve_T(np.zeros((3, 5)), method="fast")
    tricept, tlegs = examples.tricept()
    st = tricept.solve_T(np.array([[0.7], [0.0], [0.0]]))
    with pytest.raises(InputError, match="chain 'central': actuated: a passive leg has no actuator row"):
        actuation_T(tlegs[0], st.r, st.R, st.J_r, st.J_w)


def test_pose_last_frames_equal_the_leading_batch_frames():
    """XYZRxRyRz.frames_T written out, and the generic moved-axes default, equal frames()."""
    from redkin.chains.motion import PoseDescription

    x = np.random.default_rng(3).uniform(-2.0, 2.0, size=(50, 6))
    desc = XYZRxRyRz()
    ref = desc.frames(x)
    for out in (desc.frames_T(x.T), PoseDescription.frames_T(desc, x.T)):
        for a, b in zip(out, ref):
            np.testing.assert_allclose(leading(np.broadcast_to(a, a.shape[:-1] + (50,))), b, atol=1e-15)


@pytest.mark.parametrize("lengths", [(0.3, 0.2, 0.6, 0.35), (0.45, 0.3, 0.77, 0.2)], ids=["A", "B"])
def test_distance_leg_rows_of_the_paper_machines_equal_the_screw_rows(lengths):
    """RPU and UPU legs (fewer than 6 coordinates): the closed-form row on the general motion
    (solve_T moves the axes of solve) equals the Joshi-Tsai row; a pose off an RPU leg's
    manifold is unreachable for that leg."""
    motion, legs = examples.paper_machine(*lengths)
    assert not motion.fast
    p = np.random.default_rng(5).uniform([0.3, -0.2, 0.02], [0.95, 0.2, 0.2], size=(30, 3))
    p[::2, 2] *= -1  # away from the constraint-singular plane gamma = 0 (h7 report)
    sol = motion.solve(p)
    st = motion.solve_T(p.T)
    assert st.success.all()
    for i, leg in enumerate(legs):
        value, row, status = actuation_T(leg, st.r, st.R, st.J_r, st.J_w)
        assert (status == 0).all()
        ref = actuated_joint_jacobian(leg, sol.theta[i], sol.r, sol.J_r, sol.J_w)
        assert rel(leading(row), ref) <= 1e-9, leg.name
        np.testing.assert_allclose(value, leg.values(sol.theta[i])[:, leg.actuated], atol=1e-12)
    off = st.r.copy()
    off[0] += 0.01  # x shifted: the RPU leg's base revolute (axis X) can no longer aim at A
    value, row, status = actuation_T(legs[0], off, st.R, st.J_r, st.J_w)
    assert (status == 5).all() and np.isnan(value).all() and np.isnan(row).all()


def test_far_tilts_converged_on_the_fast_path_are_true_closures(prs):
    """At |alpha|, |beta| ~ 1.1 rad (far outside the box) the fast path converges, and the general
    solve started from its joints confirms the closure of every joint at the same pose. (When
    written, the general solve started at the reference stopped at a least-squares local minimum
    there, residual ~ 0.04, status unreachable: a local solver's verdict, not a proof.)"""
    motion, _ = prs
    p = np.array([[0.51878463, -1.18371488, -0.84488909], [0.87415839, -1.09442954, 0.91846237]])
    fast = motion.solve_T(p.T)
    assert fast.success.all()
    reduced = motion.solve(p, method="reduced", joint_rates=False)
    assert reduced.success.all()
    start = np.concatenate([reduced.x[:, [0, 1, 5]], *reduced.theta], axis=1)
    confirmed = motion.solve(p, method="general", start=start)
    assert confirmed.success.all()
    assert np.max(np.abs(confirmed.x - leading(fast.x))) <= 1e-12
