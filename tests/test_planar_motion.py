"""The planar motion's closed form (chains/planar.py) against the general Newton it accelerates: 3-RPR, 4-RPR
(p = (x, y, gamma): z, alpha, beta constant) and the x-y machines (p = (x, y): gamma from arm 1's two-link
problem), each model built again with the recognition off (the general path of before: the motion's
damped Gauss-Newton, Joshi-Tsai rows). J_b, LFNI, argmin and reason codes at poses in and far beyond the box
(strokes, arms out of reach), the arm's closed form against the general leg IK and the Joshi-Tsai row,
and what the recognition refuses."""

import numpy as np
import pytest

import redkin
import redkin.chains.planar as planar
from redkin.analysis import indices
from redkin.analysis.fused import chain_plan
from redkin.analysis.fused_planar import planar_plan
from redkin.analysis.kinematics import fast_model, kinematic_state, kinematic_state_T
from redkin.chains import Chain, Revolute, solve_leg_ik
from redkin.chains.actuation import actuated_joint_jacobian
from redkin.chains.closed_forms import PlanarArmIK, with_closed_form
from redkin.chains.motion import DerivedMotion, XYZRxRyRz
from redkin.kernels import set_backend

PLANAR = ["3-RPR", "4-RPR", "xy-2RR", "xy-3RR"]
Z = (0.0, 0.0, 1.0)


@pytest.fixture(autouse=True)
def _numpy():
    set_backend("numpy")  # the reference path on both sides (the kernels: tests/test_kernels_lfni_planar.py)
    yield
    set_backend(None)


def general(name, monkeypatch):
    """The model with the planar recognition off: its motion by the general Newton."""
    with monkeypatch.context() as mp:
        mp.setattr(planar, "planar_motion", lambda motion: None)
        model = redkin.load_model(name)
        assert model.parameterisation.planar is None  # (cached while the recognition is off)
    return model


def poses(model, rng, count=400):
    """The box, three spans beyond it (strokes, legs flipped or arms out of reach), and far poses."""
    lo, hi = np.asarray(model.workspace.lower), np.asarray(model.workspace.upper)
    span = hi - lo
    P = np.concatenate((rng.uniform(lo, hi, (count // 2, model.n)), rng.uniform(lo - 3 * span, hi + 3 * span, (count // 2, model.n))))
    P[0] = model.nominal_pose()
    if model.n == 2:
        P[1:4] = ((0.0, -0.3), (0.45, 0.3), (-0.3, -0.3))  # arm 1 out of reach; arms 2, 3 out of reach
    return P


def on_working_mode(model, P):
    """(N,) bool: the general path's legs on the branch the closed forms keep: every R-P-R length > 0, every
    arm's elbow on the side of its mode (the Newton from the reference may cross to another branch)."""
    st = kinematic_state(model, P)
    if model.n == 3:
        return ~(st.q <= 0).any(axis=-1)
    keep = np.ones(len(P), bool)
    for leg, joints in zip(model.legs, st.joints):
        base, elbow = leg.chain.joints[0].point, leg.chain.joints[1].point
        l1, t1 = np.hypot(*(elbow - base)[:2]), joints[:, 0]
        e = l1 * np.stack((np.cos(t1), np.sin(t1)), axis=-1)
        c = P - base[:2]
        keep &= ~(c[:, 0] * e[:, 1] - c[:, 1] * e[:, 0] < 0)  # mode +1: the elbow counter-clockwise (NaN: kept)
    return keep


@pytest.mark.parametrize("name", PLANAR)
def test_closed_form_motion_equals_the_general_newton(name, monkeypatch, rng):
    fast, slow = redkin.load_model(name), general(name, monkeypatch)
    assert fast.parameterisation.planar is not None and fast_model(fast) and not fast_model(slow)
    P = poses(fast, rng)
    P = P[on_working_mode(slow, P)]
    assert len(P) > 250
    a, b = indices.local_indices(fast, P), indices.local_indices(slow, P)
    np.testing.assert_array_equal(a.reason_code, b.reason_code)
    codes = set(np.unique(a.reason_code).tolist())
    assert 0 in codes and codes - {0}  # reachable and unreachable poses both compared
    finite = np.isfinite(b.E)
    np.testing.assert_array_equal(np.isfinite(a.E), finite)
    np.testing.assert_allclose(a.E[finite], b.E[finite], rtol=1e-10)
    np.testing.assert_allclose(a.lfni[np.isfinite(b.lfni)], b.lfni[np.isfinite(b.lfni)], rtol=1e-10)
    np.testing.assert_array_equal(a.argmin, b.argmin)
    sa, sb = kinematic_state_T(fast, P.T), kinematic_state_T(slow, P.T)
    np.testing.assert_array_equal(np.isfinite(sa["J_b"]), np.isfinite(sb["J_b"]))
    ok = np.isfinite(sb["J_b"])
    np.testing.assert_allclose(sa["J_b"][ok], sb["J_b"][ok], rtol=1e-9, atol=1e-12)
    for key in ("r", "R", "J_r", "J_w"):
        good = np.isfinite(sb[key])
        np.testing.assert_allclose(sa[key][good], sb[key][good], rtol=1e-9, atol=1e-12)


def test_the_fast_paths_serve_the_planar_models():
    for name in ("3-RPR", "4-RPR"):  # the fused chain kernel's x-y-phi motion, the legs as distance legs
        model = redkin.load_model(name)
        assert all(model.distance_actuators) and chain_plan(model) is not None
    for name in ("xy-2RR", "xy-3RR"):
        model = redkin.load_model(name)
        assert type(model.legs[0].chain.closed_form) is PlanarArmIK and planar_plan(model) is not None


def arm(rng):
    """Arm 1 of the x-y machine written joint by joint (B, the elbow at the reference; platform at the origin)."""
    B, E0 = np.array([0.0, 0.3, 0.0]), np.array([0.2, 0.15, 0.0])
    return with_closed_form(Chain((Revolute(B, Z), Revolute(E0, Z)), np.eye(3), np.zeros(3), actuated=0, home_values=(0.4, -1.2)))


def test_arm_closed_form_equals_the_general_leg_ik_and_the_joshi_tsai_row(rng):
    chain = arm(rng)
    cf = chain.closed_form
    assert type(cf) is PlanarArmIK and cf.l1 == pytest.approx(0.25)
    t = rng.uniform(-0.5, 0.5, (40, 2))  # frames the arm reaches: forward kinematics of random joints
    R, r = chain.forward(t)
    closed, newton = cf.solve(chain, R, r), solve_leg_ik(chain, R, r)
    assert closed.success.all() and newton.success.all()
    np.testing.assert_allclose(closed.theta, t, atol=1e-12)
    np.testing.assert_allclose(closed.theta, newton.theta, atol=1e-9)
    _, _, J_s = chain.forward_with_jacobian(t)  # platform rates the arm allows: twists J_s theta', theta' = T p'
    twist = J_s @ rng.normal(size=(40, 2, 3))
    J_w, J_r = np.moveaxis(twist[:, :3], 0, -1), np.moveaxis(twist[:, 3:] + np.cross(twist[:, :3], r[:, :, None], axis=1), 0, -1)
    value, row, status = cf.actuation_T(chain, r.T, np.moveaxis(R, 0, -1), J_r, J_w)
    assert (status == 0).all()
    np.testing.assert_allclose(value, 0.4 + t[:, 0], atol=1e-12)
    joshi_tsai = actuated_joint_jacobian(chain, t, r, np.moveaxis(J_r, -1, 0), np.moveaxis(J_w, -1, 0))
    np.testing.assert_allclose(row.T, joshi_tsai, rtol=1e-10, atol=1e-12)
    off = cf.actuation_T(chain, r.T + [[0.0], [0.0], [1e-6]], np.moveaxis(R, 0, -1), J_r, J_w)[2]
    assert (off == 5).all()  # off the plane: unreachable


def test_arm_turn_by_finite_differences(monkeypatch):
    """d gamma / dp of the closed form against central differences of its own gamma, and gamma against the
    five-bar geometry: the pin at distance l2 from the elbow, the elbow at l1 from B."""
    pm = redkin.load_model("xy-2RR").parameterisation.planar
    P = np.array([[0.03, -0.05, 0.07], [0.02, 0.06, -0.04]])
    r, R, J_r, J_w, status = planar.planar_motion_T(pm, P)
    assert (status == 0).all()
    h = 1e-6
    for k in range(2):
        step = np.zeros((2, 1))
        step[k] = h
        up, down = planar.planar_motion_T(pm, P + step)[1], planar.planar_motion_T(pm, P - step)[1]
        dgamma = (np.arctan2(up[1, 0], up[0, 0]) - np.arctan2(down[1, 0], down[0, 0])) / (2 * h)
        np.testing.assert_allclose(J_w[2, k], dgamma, rtol=1e-7)
    bx, by, l1, l2, _, u0x, u0y = pm.arm
    elbow = r[:2] + np.einsum("ijn,j->in", R[:2, :2], np.array([-u0x, -u0y]))  # E = r - R u0
    np.testing.assert_allclose(np.hypot(elbow[0] - bx, elbow[1] - by), l1, atol=1e-14)
    np.testing.assert_allclose(np.hypot(*(r[:2] - elbow)), l2, atol=1e-14)


def test_recognition_refuses_what_it_cannot_state():
    recognised = lambda *a: planar.planar_motion(DerivedMotion(XYZRxRyRz(), *a, np.zeros(6)))  # noqa: E731
    xy = redkin.load_model("xy-2RR").parameterisation.motion
    assert recognised(("x", "y"), xy.chains[:1]) is not None  # the arm alone
    assert recognised(("x", "y", "gamma"), xy.chains) is None  # gamma fixed twice
    rpr = redkin.load_model("3-RPR").parameterisation.motion
    assert recognised(("x", "y"), rpr.chains) is None  # gamma fixed by no arm
    assert recognised(("x", "y", "z"), rpr.chains) is None
    assert redkin.load_model("3-PRS").parameterisation.planar is None  # twists out of the plane
    assert redkin.load_model("4-RRR").parameterisation.__class__.__name__ == "XYPhi"  # (explicit: nothing to recognise)
