"""The arm-with-parallelogram-forearm closed form (chains/parallelogram_forms.py) against the general path.

delta-4 (R-R-Pa-R) and orthoglide-3PRPaR (P-R-Pa-R): the closed form is an accelerator, so the chain
without it (the batched Newton of chains.ik.solve_leg_ik, the SVD actuation wrench of chains.actuation)
is the reference: every joint value, the actuator value and its J_b row, the status (reachable or not,
including poses far out of reach), and the model's LFNI, argmin and reason codes.
"""

import numpy as np
import pytest

import redkin
from redkin.chains import motion as chain_motion
from redkin.chains.chain import Chain
from redkin.chains.closed_forms import with_closed_form
from redkin.chains.ik import solve_leg_ik
from redkin.chains.joints import Parallelogram, Prismatic, Revolute
from redkin.chains.parallelogram_forms import ArmParallelogramIK
from redkin.core.frozen import restore
from redkin.kernels import set_backend

MODELS = ["delta-4", "orthoglide-3PRPaR"]


@pytest.fixture(autouse=True)
def _numpy():
    set_backend("numpy")
    yield
    set_backend(None)


def newton(chain: Chain) -> Chain:
    """The chain as checked and built, without its closed form: the general path."""
    return restore(Chain, {**chain.__dict__, "closed_form": None})


def poses(model, rng, count):
    """Positions 30 % beyond the box, the nominal pose, and a quarter far out (the forearms do not reach)."""
    lo, hi = np.asarray(model.workspace.lower), np.asarray(model.workspace.upper)
    span = hi - lo
    P = rng.uniform(lo - 0.3 * span, hi + 0.3 * span, size=(count, 3))
    P[0] = model.nominal_pose()
    P[-count // 4:] = rng.uniform(lo - 8 * span, hi + 8 * span, size=(count // 4, 3))
    return P


@pytest.mark.parametrize("name", MODELS)
def test_recognised_on_the_library_models(name):
    model = redkin.load_model(name)
    assert all(type(leg.chain.closed_form) is ArmParallelogramIK for leg in model.legs)


@pytest.mark.parametrize("name", MODELS)
def test_joint_values_equal_the_general_newton(name, rng):
    """Every coordinate and the status of the closed form equal Newton's (from the home values) to 1e-11 rad / m."""
    model = redkin.load_model(name)
    P = poses(model, rng, 400)
    R = np.broadcast_to(np.eye(3), (len(P), 3, 3))
    for leg in model.legs:
        fast = leg.chain.closed_form.solve(leg.chain, R, P)
        ref = solve_leg_ik(newton(leg.chain), R, P)
        assert np.array_equal(fast.success, ref.success), leg.name
        assert 0 < fast.success.sum() < len(P)  # reachable and unreachable poses both
        ok = fast.success & (np.abs(P - model.nominal_pose()).max(axis=1) < 0.2)  # Newton's far poses wrap by 2 pi
        np.testing.assert_allclose(fast.theta[ok], ref.theta[ok], rtol=0, atol=1e-11)


@pytest.mark.parametrize("name", MODELS)
def test_actuator_rows_equal_joshi_tsai(name, rng):
    """actuation_T's value, row (q' = J_b p') and status equal the general path's (Newton + SVD wrench)."""
    model = redkin.load_model(name)
    P = poses(model, rng, 400)
    N = len(P)
    R = np.broadcast_to(np.eye(3)[..., None], (3, 3, N)).copy()
    J_r, J_w = R.copy(), np.zeros((3, 3, N))
    for leg in model.legs:
        value, row, status = leg.chain.closed_form.actuation_T(leg.chain, P.T.copy(), R, J_r, J_w)
        v_ref, row_ref, st_ref = chain_motion.actuation_T(newton(leg.chain), P.T.copy(), R, J_r, J_w)
        assert np.array_equal(status == 0, st_ref == 0), leg.name  # far out Newton may also stop or go singular
        assert set(np.unique(status).tolist()) == {0, 5}  # converged, unreachable
        ok = (status == 0) & (np.abs(P - model.nominal_pose()).max(axis=1) < 0.2)
        np.testing.assert_allclose(value[ok], v_ref[ok], rtol=0, atol=1e-11)
        scale = np.abs(row_ref[:, ok]).max(axis=0)
        np.testing.assert_allclose(row[:, ok] / scale, row_ref[:, ok] / scale, rtol=0, atol=1e-11)
        assert np.isnan(value[status != 0]).all() and np.isnan(row[:, status != 0]).all()


@pytest.mark.parametrize("name", MODELS)
def test_lfni_equals_the_model_without_closed_forms(name, rng):
    """local_indices of the model and of the same model whose legs run the general Newton: LFNI to 1e-11
    (relative), the same argmin and reason codes (strokes and closure failures included)."""
    model = redkin.load_model(name)
    legs = tuple(restore(type(leg), {**leg.__dict__, "chain": newton(leg.chain)}) for leg in model.legs)  # not re-recognised
    general = restore(type(model), {**model.__dict__, "legs": legs, "kernel_legs": legs})
    assert all(leg.chain.closed_form is None for leg in general.legs)
    P = poses(model, rng, 120)
    if name == "delta-4":
        P[1:4] = ((-0.259, 0.291, -0.421), (0.05, -0.193, -0.631), (0.0, 0.0, -0.7))  # strokes; one arm, all out of reach
    fast, ref = redkin.local_indices(model, P), redkin.local_indices(general, P)
    # far out, Newton may close a leg on the other branch or 2 pi on (a stroke bit apart); never elsewhere
    near = np.arange(len(P)) < len(P) - len(P) // 4
    assert np.array_equal(fast.reason_code[near], ref.reason_code[near])
    E = np.sort(np.where(np.isfinite(ref.E), ref.E, np.inf), axis=1)
    untied = ~(E[:, 1:2] <= E[:, :1] * (1 + 1e-9)).any(axis=1)  # symmetric poses tie counterparts: a rounding's choice
    assert untied.sum() > 50 and np.array_equal(fast.argmin[untied], ref.argmin[untied])
    assert np.array_equal(fast.reason_code & 8, ref.reason_code & 8)
    codes = set(np.unique(ref.reason_code).tolist())
    assert 0 in codes and any(c & 8 for c in codes) and any(c & 1 for c in codes), codes
    ok = np.isfinite(ref.lfni)
    assert np.array_equal(ok, np.isfinite(fast.lfni)) and ok.sum() > 20
    np.testing.assert_allclose(fast.lfni[ok], ref.lfni[ok], rtol=1e-11)


def test_clavel_mode_is_the_reference_branch():
    """The branch is the reference configuration's: a delta arm and its twin with the elbow mirrored across
    the line shoulder -> wrist (the other root of a cos t + b sin t = c) get opposite modes; each closes at
    the reference with t = 0 and, moved 1 cm, keeps its elbow on its own side (Newton from home agrees)."""
    S, y = np.array([0.2, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])
    W0 = np.array([0.05, 0.0, -0.4])
    line = (W0 - S) / np.linalg.norm(W0 - S)
    u = np.array([0.2165, 0.0, -0.125])
    modes, sides = [], []
    for E0 in (S + u, S + 2 * (u @ line) * line - u):
        link = W0 - E0
        normal = np.cross(y, link) / np.linalg.norm(link)
        chain = with_closed_form(Chain((Revolute(S, y), Revolute(E0, y), Parallelogram(E0, normal, link), Revolute(W0, y)),
                                       np.eye(3), np.zeros(3), actuated=0))
        cf = chain.closed_form
        assert type(cf) is ArmParallelogramIK
        sol = cf.solve(chain, np.eye(3)[None], np.zeros((1, 3)))  # the reference frame (home_r = 0)
        assert sol.success.all() and np.abs(sol.theta).max() <= 1e-12
        moved = cf.solve(chain, np.eye(3)[None], np.array([[0.01, 0.0, -0.01]]))
        ref = solve_leg_ik(newton(chain), np.eye(3)[None], np.array([[0.01, 0.0, -0.01]]))
        assert moved.success.all() and np.abs(moved.theta - ref.theta).max() <= 1e-11
        modes.append(cf.mode)
        sides.append(np.sign(np.cross(line, E0 - S) @ y))
    assert modes[0] == -modes[1] and sides[0] == -sides[1]


def test_recogniser_declines_other_legs():
    """Not the class: an elbow axis not parallel to the shoulder's, bars not ending at the platform hinge,
    the parallelogram's axis along the hinges; each keeps the general Newton."""
    y, z = np.array([0.0, 1.0, 0.0]), np.array([0.0, 0.0, 1.0])
    E0, W0 = np.array([0.3, 0.0, 0.0]), np.zeros(3)
    link = W0 - E0
    good = (Prismatic([-1.0, 0.0, 0.0]), Revolute(E0, y), Parallelogram(E0, z, link), Revolute(W0, y))
    assert type(with_closed_form(Chain(good, np.eye(3), np.zeros(3), actuated=0)).closed_form) is ArmParallelogramIK
    for joints in ((good[0], Revolute(E0, z), Parallelogram(E0, y, link), Revolute(W0, y)),  # hinges not parallel
                   (good[0], good[1], Parallelogram(E0, z, 0.9 * link), good[3]),  # bars short of the hinge
                   (Revolute([0.5, 0, 0], z), good[1], good[2], good[3])):  # shoulder axis not the hinges'
        assert with_closed_form(Chain(joints, np.eye(3), np.zeros(3), actuated=0)).closed_form is None


def test_a_platform_turned_off_the_hinge_axis_does_not_close():
    """The arm lets the platform turn about its hinges' axis only: turned about it (0.1 rad) the closed form
    closes as Newton does, with the same value and row; turned about another axis neither closes."""
    from scipy.spatial.transform import Rotation

    model = redkin.load_model("delta-4")
    leg = model.legs[0]  # hinges along y
    r = np.array([[0.01], [0.02], [-0.4]])
    J_r, J_w = np.eye(3)[..., None], np.zeros((3, 3, 1))
    for axis, closes in (((0.0, 1.0, 0.0), True), ((1.0, 0.0, 0.0), False), ((0.0, 0.0, 1.0), False)):
        R = Rotation.from_rotvec(0.1 * np.array(axis)).as_matrix()[..., None]
        value, row, status = leg.chain.closed_form.actuation_T(leg.chain, r, R, J_r, J_w)
        v_ref, row_ref, st_ref = chain_motion.actuation_T(newton(leg.chain), r, R, J_r, J_w)
        assert (status[0] == 0) == closes and (st_ref[0] == 0) == closes, axis
        if closes:
            np.testing.assert_allclose(value, v_ref, rtol=0, atol=1e-11)
            np.testing.assert_allclose(row, row_ref, rtol=0, atol=1e-10)
