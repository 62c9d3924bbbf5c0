"""Inverse kinematics, Jacobians and forward kinematics (paper Sec. 2.2, Eqs. 5-18).

Public functions take poses p (..., n) and return, per pose: q (..., m) leg
lengths [m]; w (..., m, 3) unit leg directions; J_b (..., m, n) the inverse
Jacobian (q' = J_b p', Eq. 15); J_t (..., 3, n) the TCP Jacobian (r_t' = J_t p',
Eq. 16). Vectors are in the base frame; velocities follow the order of p.

The ``*_T`` kernels compute the same in the pose-last layout of
:mod:`redkin.core` (N poses last); geometry may carry the pose axis too
(``B (m, 3, N)``), which lets a design study evaluate many designs in one call.

Failure is data: :func:`reachability_T` flags stroke and passive-joint limit violations
per pose (bits :data:`REACH_STROKE`, :data:`REACH_JOINT_LIMIT`; the indices add
:data:`REACH_SINGULAR`), and :func:`forward_kinematics` reports a status per pose
(:data:`FK_STATUS`) whose "converged" means the lengths are met within ``tol``. Bad input
raises :class:`~redkin.errors.InputError` (a ValueError) naming the field; a model that
is not a :class:`~redkin.model.Manipulator` raises TypeError.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import validate
from ..errors import InputError
from ..core.linalg import inverse_or_singular_T
from ..core.rotations import cross
from ..kernels.backend import compiled, readonly
from ..model import Manipulator

# ---------------------------------------------------------------- pose-last kernels


def _geometry_T(G: np.ndarray) -> np.ndarray:
    """(m, 3) -> (m, 3, 1); per-sample geometry (m, 3, N) passes through."""
    return G[..., None] if G.ndim == 2 else G


def platform_points_in_base_T(R: np.ndarray, A: np.ndarray) -> np.ndarray:
    """a_i = R A_i: R (3, 3, N), A (m, 3) or (m, 3, N) -> (m, 3, N) [m]."""
    if A.ndim == 2:
        return np.tensordot(A, R, axes=(1, 1))
    return np.einsum("ikn,jkn->ijn", A, R)


def legs_T(r, a, B) -> tuple[np.ndarray, np.ndarray]:
    """q_i and w_i from r + a_i = b_i + q_i w_i (Eqs. 7-9).

    r (3, N), a (m, 3, N), B (m, 3) or (m, 3, N) -> q (m, N) [m], w (m, 3, N).
    """
    d = r[None] + a - _geometry_T(B)
    q = np.sqrt(np.sum(d * d, axis=1))
    with np.errstate(divide="ignore", invalid="ignore"):
        w = d / q[:, None]
    return q, w


def inverse_jacobian_T(w, a, J_r, J_w, zeros=None) -> np.ndarray:
    """J_b rows w_i^T (J_r - [a_i x] J_w) (Eq. 14) = w_i^T J_r + (a_i x w_i)^T J_w.

    w, a (m, 3, N); J_r, J_w (3, n, N) -> J_b (m, n, N). ``zeros``: the
    parameterisation's structural zeros of (J_r, J_w), skipped.
    """
    c = cross(a, w, axis=1)
    m, n, N = w.shape[0], J_r.shape[1], J_r.shape[2]
    zr, zw = zeros if zeros is not None else (np.zeros((3, n), bool),) * 2
    J_b = np.zeros((m, n, N))
    for k in range(3):  # accumulate entry by entry: no (m, 3, n, N) temporary
        for j in range(n):
            if not zr[k, j]:
                J_b[:, j] += w[:, k] * J_r[k, j]
            if not zw[k, j]:
                J_b[:, j] += c[:, k] * J_w[k, j]
    return J_b


def tcp_jacobian_T(J_r, J_w, t) -> np.ndarray:
    """J_t = J_r - [t x] J_w (Eq. 16): J_r, J_w (3, n, N), t (3, N) -> (3, n, N).

    Column j: J_r e_j - t x (J_w e_j) = J_r e_j + (J_w e_j) x t.
    """
    return J_r + cross(J_w, t[:, None], axis=0)


@dataclass(frozen=True, eq=False)
class KinematicState:
    """Everything the indices need at a batch of poses (one evaluation, shared).

    p (..., n); r (..., 3) [m]; R (..., 3, 3); J_r, J_w (..., 3, n);
    a (..., m, 3) [m] platform joint centres R A_i in the base frame;
    q (..., m) [m]; w (..., m, 3); J_b (..., m, n); t (..., 3) [m] tool vector
    R tool; tcp (..., 3) [m]; J_t (..., 3, n).

    Geometry only: q is what the legs would need, also beyond an actuator's range (motion_status
    and leg_status say only whether the motion and the legs close). Whether the machine can take
    the pose (ranges, passive-joint limits, a regular counterpart) is
    :func:`redkin.analysis.workspace.evaluate_poses` (``reachable``, ``reason``, ``stroke_violated``) or
    ``local_indices(...).reason``, as ``redkin lfni`` and ``redkin pose`` report it.
    """

    p: np.ndarray
    r: np.ndarray
    R: np.ndarray
    J_r: np.ndarray
    J_w: np.ndarray
    a: np.ndarray
    q: np.ndarray
    w: np.ndarray
    J_b: np.ndarray
    t: np.ndarray
    tcp: np.ndarray
    J_t: np.ndarray
    motion_status: np.ndarray | None = None
    leg_status: np.ndarray | None = None
    joints: tuple | None = None


def kinematic_state_T(model: Manipulator, pT: np.ndarray, A=None, B=None, joints: bool = False) -> dict:
    """Pose-last state at pT (n, N): the fields of :class:`KinematicState` with N last.

    A, B override the model's platform / base points, (m, 3) or (m, 3, N) (distance legs only).
    An explicit pattern with distance legs takes today's kernels unchanged; any other model
    (chain legs, passive legs, a derived motion) the chain kernels of :func:`general_state_T`
    (its fast path unless ``joints``: every joint value of every leg is then computed).
    """
    if not model.is_explicit_distance:
        if A is not None or B is not None:
            raise InputError("A, B: joint-centre overrides apply to models of distance legs with an explicit pattern only")
        return general_state_T(model, pT, joints=joints)
    A = model.platform_points if A is None else A
    B = model.base_points if B is None else B
    r, R, J_r, J_w = model.parameterisation.frames_T(pT)
    if compiled():  # the same Eqs. (7)-(16) compiled (kernels.lfni.distance_state_T; equal, tested)
        return distance_state_compiled_T(model, pT, r, R, J_r, J_w, A, B)
    a = platform_points_in_base_T(R, A)
    q, w = legs_T(r, a, B)
    t = np.tensordot(model.tool, R, axes=(0, 1))  # R tool, (3, N)
    return dict(
        p=pT, r=r, R=R, J_r=J_r, J_w=J_w, a=a, q=q, w=w,
        J_b=inverse_jacobian_T(w, a, J_r, J_w, model.parameterisation.structural_zeros), t=t, tcp=r + t, J_t=tcp_jacobian_T(J_r, J_w, t),
    )


def distance_state_compiled_T(model: Manipulator, pT, r, R, J_r, J_w, A, B) -> dict:
    """:func:`kinematic_state_T` of distance legs by the compiled kernel, from the frames at pT (n, N)."""
    from ..kernels.backend import apply_threads
    from ..kernels.lfni import distance_state_T

    apply_threads(pT.shape[1])
    zeros = model.parameterisation.structural_zeros
    n = pT.shape[0]
    zr, zw = zeros if zeros is not None else (np.zeros((3, n), bool),) * 2
    N = pT.shape[1]
    geometry = lambda G: np.broadcast_to(_geometry_T(np.asarray(G, float)), (G.shape[0], 3, N))  # noqa: E731
    a, w, q, J_b, t, J_t = distance_state_T(*readonly(r, R, J_r, J_w, geometry(A), geometry(B), np.asarray(model.tool, float),
                                                      np.asarray(zr, bool), np.asarray(zw, bool)))
    return dict(p=pT, r=r, R=R, J_r=J_r, J_w=J_w, a=a, q=q, w=w, J_b=J_b, t=t, tcp=r + t, J_t=J_t)


def rail_link_rows_T(cf, theta, r, R, J_r, J_w) -> np.ndarray:
    """J_b row (n, N) of a slider on a rail with a fixed-length link (a PRS leg, its slider actuated): the
    accelerator of the Joshi-Tsai row. The link l = c - s e (c = r + R A - B, s the slider position along
    the rail e) keeps its length, l . (c' - s' e) = 0, so s' = l^T (J_r - [R A x] J_w) p' / (l . e).

    cf : the leg's :class:`~redkin.chains.closed_forms.RailLinkIK`; theta (N, k) its coordinates;
    r (3, N), R (3, 3, N), J_r, J_w (3, n, N). NaN where l . e = 0 (the link normal to the rail).
    """
    RA = np.tensordot(cf.platform_point, R, axes=(0, 1))  # (3, N)
    s = cf.slider0 + theta[:, 0]
    link = r + RA - cf.base_point[:, None] - s * cf.rail[:, None]
    along = cf.rail @ link
    row = np.einsum("kn,kjn->jn", link, J_r) + np.einsum("kn,kjn->jn", cross(RA, link, axis=0), J_w)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(np.abs(along) > 1e-12 * cf.length, row / along, np.nan)


def planar_rr_rows_T(chain, theta, r, R, J_r, J_w) -> np.ndarray:
    """J_b row (n, N) of a planar RR leg actuated at its base revolute (a 4-RRR leg) from its
    coordinates theta (N, 3): the accelerator of the Joshi-Tsai row,
    :meth:`~redkin.chains.closed_forms.PlanarRRIK.actuator_row_T`."""
    return chain.closed_form.actuator_row_T(chain, theta[:, 0], r, R, J_r, J_w)


def fast_model(model: Manipulator) -> bool:
    """Whether :func:`general_state_T` may take the pose-last fast path (:func:`fast_state_T`) for the model
    when no joint values are asked for: an explicit pattern or a derived motion with
    :attr:`~redkin.model.pose.DerivedPose.fast` (every constraining leg a rail-link leg, one hinge-plane
    constraint each), every actuated leg a distance leg or a chain whose closed form computes its
    actuator row (``actuates``: a PRS slider, an X-P-Y leg along its joint centres, a planar RR leg
    driven at its base), every passive leg one of the motion's constraining legs (an explicit
    pattern: none), and no joint limits (their check needs every joint value)."""
    from ..model.pose import DerivedPose

    par = model.parameterisation
    if not isinstance(par, DerivedPose):  # an explicit pattern: chain legs whose closed forms actuate
        return not model.is_explicit_distance and not model.passive_legs and all(
            getattr(leg, "limits", None) is None and hasattr(leg.chain.closed_form, "actuates")
            and leg.chain.closed_form.actuates(leg.chain)
            for leg, kernel in zip(model.legs, model.kernel_legs) if hasattr(kernel, "chain"))
    if not par.fast:
        return False
    constraining = {id(c) for c in par.motion.chains}
    for leg, kernel in zip(model.legs, model.kernel_legs):
        if not hasattr(kernel, "chain"):
            continue
        cf = leg.chain.closed_form
        if getattr(leg, "limits", None) is not None or not (hasattr(cf, "actuates") and cf.actuates(leg.chain)):
            return False
    return all(id(leg.chain) in constraining and leg.limits is None for leg in model.passive_legs)


def fast_state_T(model: Manipulator, pT: np.ndarray, block: int = 4096) -> dict:
    """:func:`general_state_T` of a :func:`fast_model` without joint values, pose-last, in blocks of ``block``
    poses (a cache-sized working set): the motion by :meth:`~redkin.model.pose.DerivedPose.motion_T` (Newton
    on the hinge-plane constraints) or the explicit pattern's frames, each chain leg's actuator value and J_b row by its closed form
    (:func:`redkin.chains.motion.actuation_T`), distance legs by Eqs. (7)-(14). ``joints`` is a tuple
    of None. A test holds it equal to the general path (poses, J_b, J_t, reach codes) on the grids.
    """
    N = pT.shape[1]
    if N > block:
        parts = [fast_state_T(model, pT[:, i : i + block], block) for i in range(0, N, block)]
        out = {k: np.concatenate([q[k] for q in parts], axis=-1) for k in parts[0] if k != "joints"}
        out["joints"] = parts[0]["joints"]
        return out
    from ..chains.motion import actuation_T
    from ..chains.solve import CONVERGED, NON_FINITE, SINGULAR

    from ..model.pose import DerivedPose

    par = model.parameterisation
    if isinstance(par, DerivedPose):
        r, R, J_r, J_w, motion_status = par.motion_T(pT)
    else:  # an explicit pattern, as general_state_T
        r, R, J_r, J_w = par.frames_T(pT)
        motion_status = np.where(np.isfinite(r).all(axis=0), 0, 3).astype(np.int8)
    m, n = model.m, model.n
    legs = model.legs + model.passive_legs
    q = np.full((m, N), np.nan)
    a = np.full((m, 3, N), np.nan)
    w = np.full((m, 3, N), np.nan)
    J_b = np.empty((m, n, N))
    leg_status = np.zeros((len(legs), N), np.int8)
    ok = motion_status == 0
    dist = [i for i, k in enumerate(model.kernel_legs) if not hasattr(k, "chain")]
    if dist:
        a_d = platform_points_in_base_T(R, model.platform_points[dist])
        q_d, w_d = legs_T(r, a_d, model.base_points[dist])
        q[dist], a[dist], w[dist] = q_d, a_d, w_d
        J_b[dist] = inverse_jacobian_T(w_d, a_d, J_r, J_w)
    with np.errstate(invalid="ignore", divide="ignore"):
        for i in range(m):
            if i in dist:
                continue
            value, row, status = actuation_T(legs[i].chain, r, R, J_r, J_w)
            # leg status as the general path: a closed leg with a singular row is closed (its row NaN)
            closed = (status == CONVERGED) | (status == SINGULAR)
            leg_status[i] = np.where(ok, np.where(closed, 0, np.where(status == NON_FINITE, 3, 5)), 3)
            q[i] = np.where(closed, value, np.nan)
            J_b[i] = np.where(closed, row, np.nan)
    leg_status[m:] = np.where(ok, 0, 3)  # passive legs: constraining legs, closed with the motion
    t = np.tensordot(model.tool, R, axes=(0, 1))
    return dict(
        p=pT, r=r, R=R, J_r=J_r, J_w=J_w, a=a, q=q, w=w, J_b=J_b, t=t, tcp=r + t, J_t=tcp_jacobian_T(J_r, J_w, t),
        motion_status=motion_status, leg_status=leg_status, joints=(None,) * len(legs),
    )


def general_state_T(model: Manipulator, pT: np.ndarray, joints: bool = True) -> dict:
    """The state of any model at pT (n, N), pose-last: the fields of :class:`KinematicState` and

    motion_status (N,) int8, the derived motion's status (chains.STATUS; 0 for an explicit pattern);
    leg_status (m + P, N) int8, every leg's IK status, actuated then passive (0 for a distance leg);
    joints : tuple per leg (actuated, then passive) of (k, N) joint values [m or rad], None for a
    distance leg served by its accelerator.

    q (m, N) are the actuated joint values [m or rad]; J_b rows by screw theory (Joshi-Tsai) for chain
    legs, Eq. (14) for distance legs; a, w (m, 3, N) are NaN for chain legs. Everything is NaN at a pose
    where the motion or a leg does not close (failure as data, see :func:`closure_failed_T`).

    joints : False allows the fast path :func:`fast_state_T` where :func:`fast_model` holds (then
    ``joints`` is a tuple of None; every other field is equal to the general path's, tested).
    """
    if not joints and fast_model(model):
        return fast_state_T(model, pT)
    from ..chains.actuation import actuated_joint_jacobian
    from ..chains.closed_forms import PlanarRRIK, RailLinkIK
    from ..chains.ik import LegIKSolution, leg_ik
    from ..model.pose import DerivedPose

    par = model.parameterisation
    N = pT.shape[1]
    solved = {}  # id(chain) -> its coordinates from the motion's own closure solve (no second leg IK)
    if isinstance(par, DerivedPose):
        r, R, J_r, J_w, motion_status, thetas = par.solve_T(pT, joints=True)
        solved = {id(c): t for c, t in zip(par.motion.chains, thetas)}
    else:
        r, R, J_r, J_w = par.frames_T(pT)
        motion_status = np.where(np.isfinite(r).all(axis=0), 0, 3).astype(np.int8)
    m, n = model.m, model.n
    legs = model.legs + model.passive_legs
    q = np.full((m, N), np.nan)
    a = np.full((m, 3, N), np.nan)
    w = np.full((m, 3, N), np.nan)
    J_b = np.full((m, n, N), np.nan)
    leg_status = np.zeros((len(legs), N), np.int8)
    joints = [None] * len(legs)
    dist = [i for i, k in enumerate(model.kernel_legs) if not hasattr(k, "chain")]
    if dist:
        A_d, B_d = model.platform_points[dist], model.base_points[dist]
        a_d = platform_points_in_base_T(R, A_d)
        q_d, w_d = legs_T(r, a_d, B_d)
        q[dist], a[dist], w[dist] = q_d, a_d, w_d
        J_b[dist] = inverse_jacobian_T(w_d, a_d, J_r, J_w)
    ok = np.isfinite(r).all(axis=0)
    Rf, rf = np.moveaxis(R, -1, 0), r.T
    Rf = np.where(ok[:, None, None], Rf, np.eye(3))
    rf = np.where(ok[:, None], rf, 0.0)
    J_rf, J_wf = np.moveaxis(J_r, -1, 0), np.moveaxis(J_w, -1, 0)
    for i, leg in enumerate(legs):
        if i < m and i in dist:
            continue
        chain = leg.chain
        if id(chain) in solved:
            theta = solved[id(chain)]
            st = np.where(ok & np.isfinite(theta).all(axis=-1), 0, np.where(ok, 5, 3)).astype(np.int8)
            ik = LegIKSolution(theta=np.nan_to_num(theta), status=st, iterations=np.zeros(N, np.int32), residual=np.zeros(N))
        else:
            ik = leg_ik(chain, Rf, rf)
        st = np.where(ok, ik.status, 3).astype(np.int8)
        leg_status[i] = st
        closed = st == 0
        theta = np.where(closed[:, None], ik.theta, np.nan)
        joints[i] = chain.values(theta).T
        if i < m:
            q[i] = joints[i][chain.actuated]
            if isinstance(chain.closed_form, RailLinkIK) and chain.actuated == 0:  # accelerator (== Joshi-Tsai, tested)
                J_b[i] = np.where(closed, rail_link_rows_T(chain.closed_form, theta, r, R, J_r, J_w), np.nan)
                continue
            if isinstance(chain.closed_form, PlanarRRIK) and chain.actuated == 0:  # accelerator (== Joshi-Tsai, tested)
                with np.errstate(invalid="ignore"):
                    J_b[i] = np.where(closed, planar_rr_rows_T(chain, np.nan_to_num(theta), r, R, J_r, J_w), np.nan)
                continue
            with np.errstate(invalid="ignore", divide="ignore"):
                row = actuated_joint_jacobian(chain, np.nan_to_num(theta), rf, J_rf, J_wf)
            J_b[i] = np.where(closed[:, None], row, np.nan).T
    t = np.tensordot(model.tool, R, axes=(0, 1))
    return dict(
        p=pT, r=r, R=R, J_r=J_r, J_w=J_w, a=a, q=q, w=w, J_b=J_b, t=t, tcp=r + t, J_t=tcp_jacobian_T(J_r, J_w, t),
        motion_status=motion_status, leg_status=leg_status, joints=tuple(joints),
    )


def _pose_first(x: np.ndarray, batch: tuple) -> np.ndarray:
    return np.moveaxis(x, -1, 0).reshape(batch + x.shape[:-1])


# ---------------------------------------------------------------- reachability

#: Reachability flags: bits of a pose's reason code (the workspace map uses the same bits).
REACH_STROKE, REACH_SINGULAR, REACH_JOINT_LIMIT, REACH_CLOSURE = 1, 2, 4, 8
REACH_REASONS = {
    REACH_STROKE: "stroke limit violated",
    REACH_SINGULAR: "every counterpart singular",
    REACH_JOINT_LIMIT: "passive-joint limit violated",
    REACH_CLOSURE: "the motion or a leg does not close (off the motion, out of reach or singular)",
}
#: Text of every reason code 0..15 ("" where reachable; several reasons joined by "; ").
REASON_TEXT = np.array(
    ["; ".join(text for bit, text in REACH_REASONS.items() if code & bit) for code in range(16)], dtype=object
)


def reachability_T(model: Manipulator, state: dict) -> tuple[np.ndarray, np.ndarray]:
    """Stroke violations (m, N) and passive-joint limit violations (N,) of a pose-last state.

    A leg violates its stroke when q_i is outside [q_min, q_max] or not > 0 (a leg of
    length 0 has no direction). A passive-joint limit is violated when the angle between
    w_i and the base z axis exceeds ``base_cone_max``, or the angle between w_i and the
    platform w axis R e_z exceeds ``platform_cone_max``; an undefined w_i (NaN) violates both.
    """
    q = state["q"]
    lo, hi = model.strokes[:, 0, None], model.strokes[:, 1, None]
    if "leg_status" in state:  # a chain model: a leg that does not close is a closure failure, not a stroke one
        distance = np.array([not hasattr(k, "chain") for k in model.kernel_legs])[:, None]
        stroke = np.isfinite(q) & ~((q >= lo) & (q <= hi) & ((q > 0) | ~distance))
    else:
        stroke = ~((q >= lo) & (q <= hi) & (q > 0))
    joint = np.zeros(q.shape[1], bool)
    if "joints" in state:  # passive-joint limits of chain legs (the actuated joint's range is the stroke)
        for leg, values in zip(model.legs + model.passive_legs, state["joints"]):
            if values is not None and getattr(leg, "limits", None) is not None:
                lim = leg.limits
                joint |= (np.isfinite(values) & ((values < lim[:, 0, None]) | (values > lim[:, 1, None]))).any(axis=0)
    for i, leg in enumerate(model.kernel_legs):
        if hasattr(leg, "chain"):
            continue
        w = state["w"][i]  # (3, N)
        if leg.base_cone_max is not None:  # angle between w_i and the base z axis
            joint |= ~(w[2] >= np.cos(leg.base_cone_max))
        if leg.platform_cone_max is not None:  # angle between w_i and the platform w axis R e_z
            joint |= ~(np.sum(w * state["R"][:, 2], axis=0) >= np.cos(leg.platform_cone_max))
    return stroke, joint


def closure_failed_T(state: dict) -> np.ndarray:
    """(N,) bool: the derived motion or some leg's inverse kinematics has no solution at the pose
    (off the motion manifold, out of a leg's reach, or singular there); False for today's kernels."""
    if "leg_status" not in state:
        return np.zeros(state["q"].shape[-1], bool)
    return (state["motion_status"] != 0) | (state["leg_status"] != 0).any(axis=0)


def reason_code_T(stroke: np.ndarray, joint: np.ndarray, singular: np.ndarray | None = None, closure: np.ndarray | None = None) -> np.ndarray:
    """Reason code (N,) int8 from stroke (m, N), joint (N,) and optionally singular, closure (N,) bool."""
    code = np.where(stroke.any(axis=0), REACH_STROKE, 0) | np.where(joint, REACH_JOINT_LIMIT, 0)
    if singular is not None:
        code |= np.where(singular, REACH_SINGULAR, 0)
    if closure is not None:
        code |= np.where(closure, REACH_CLOSURE, 0)
    return code.astype(np.int8)


def reason_text(code) -> np.ndarray:
    """Reason strings shaped like ``code`` ("" where reachable)."""
    return REASON_TEXT[np.asarray(code, dtype=np.intp) & 15]


# ---------------------------------------------------------------- public API


def require_model(model) -> Manipulator:
    """``model`` itself, or TypeError naming the field when it is not a :class:`Manipulator`."""
    if not isinstance(model, Manipulator):
        raise TypeError(
            f"model: expected a redkin Manipulator (e.g. redkin.load_model('A')), got {type(model).__name__}"
        )
    return model


def kinematic_state(model: Manipulator, p) -> KinematicState:
    """Inverse kinematics, J_b, TCP and J_t at poses p (..., n), in one pass."""
    p = validate.poses(p, require_model(model).parameterisation)
    batch = p.shape[:-1]
    state = kinematic_state_T(model, p.reshape(-1, model.n).T, joints=True)
    joints = state.pop("joints", None)
    out = {k: _pose_first(v, batch) for k, v in state.items()}
    if joints is not None:
        out["joints"] = tuple(None if j is None else _pose_first(j, batch) for j in joints)
    return KinematicState(**out)


def inverse_kinematics(model: Manipulator, p) -> tuple[np.ndarray, np.ndarray]:
    """Leg lengths q (..., m) [m] and unit directions w (..., m, 3) at poses p (..., n), Eqs. (7)-(9).

    w_i is NaN where q_i = 0 (the direction of a zero-length leg is undefined). For a chain leg q_i
    is its actuated joint value [m or rad] (NaN where the leg or the motion does not close) and w_i NaN.
    """
    p = validate.poses(p, require_model(model).parameterisation)
    batch = p.shape[:-1]
    if not model.is_explicit_distance:
        st = general_state_T(model, p.reshape(-1, model.n).T, joints=False)
        return _pose_first(st["q"], batch), _pose_first(st["w"], batch)
    r, R, _, _ = model.parameterisation.frames_T(p.reshape(-1, model.n).T)
    q, w = legs_T(r, platform_points_in_base_T(R, model.platform_points), model.base_points)
    return _pose_first(q, batch), _pose_first(w, batch)


def inverse_jacobian(model: Manipulator, p) -> np.ndarray:
    """J_b (..., m, n) with q' = J_b p' (Eqs. 14-15, 18)."""
    return kinematic_state(model, p).J_b


def tcp_position(model: Manipulator, p) -> np.ndarray:
    """TCP r_t = r + R tool (..., 3) [m] in the base frame."""
    p = validate.poses(p, require_model(model).parameterisation)
    r, R, _, _ = model.parameterisation.frames(p)
    return r + R @ model.tool


def tcp_jacobian(model: Manipulator, p) -> np.ndarray:
    """J_t (..., 3, n) with r_t' = J_t p' (Eq. 16)."""
    return kinematic_state(model, p).J_t


# ---------------------------------------------------------------- forward kinematics

#: Per-pose status of :func:`forward_kinematics` (codes in this order; append-only).
FK_STATUS = ("converged", "max_iterations", "singular", "non_finite", "diverged", "unreachable")
CONVERGED, MAX_ITERATIONS, SINGULAR, NON_FINITE, DIVERGED, UNREACHABLE = range(6)

#: An iterate has diverged when its residual exceeds this many times the model's size
#: (max |B_i| + max |A_i| + the largest target length): the platform left any sane range.
DIVERGE_FACTOR = 1e3
#: A chain model's Newton step into a pose where a leg or the motion does not close is halved at most this often.
MAX_HALVINGS = 20


@dataclass(frozen=True, eq=False)
class FKSolution:
    """Per-pose result of :func:`forward_kinematics`.

    p : (..., n) solution; where not converged the last iterate (for ``unreachable`` the
        least-squares stationary point), never to be used as if the lengths were met.
    success : (...,) bool, exactly ``status == converged``: max_i |q_i(p) - q_i| <= tol.
    iterations : (...,) int. residual : (...,) [m], max_i |q_i(p) - q_i| over the legs
    used, at the returned p. status : (...,) int code into :data:`FK_STATUS` (see
    :attr:`reason`). legs : the 0-based legs used, in the caller's order (the order of
    the lengths).
    """

    p: np.ndarray
    success: np.ndarray
    iterations: np.ndarray
    residual: np.ndarray
    status: np.ndarray
    legs: tuple[int, ...]

    @property
    def reason(self):
        """Status names, shaped like the batch (a str for a single pose)."""
        return np.asarray(FK_STATUS, dtype=object)[self.status]

    @property
    def failures(self) -> int:
        """Number of poses that did not converge."""
        return int(np.size(self.success) - np.count_nonzero(self.success))


def forward_kinematics(
    model: Manipulator,
    q,
    legs=None,
    start=None,
    tol: float = 1e-12,
    max_iter: int = 30,
) -> FKSolution:
    """Platform pose from leg lengths by batched Newton on the analytic Jacobian.

    Parameters
    ----------
    q : (..., k) [m] lengths of the legs ``legs``, in that order (all m legs, in model
        order, when ``legs`` is None). Every entry must be finite (else InputError). A
        length <= 0 can never be met (q_i(p) >= 0, and 0 leaves the leg without a
        direction): that pose is reported ``unreachable`` at the start pose, not raised,
        so one bad sample never stops a batch.
    legs : k distinct 0-based leg indices in any order (as every leg in the Python API, e.g.
        :meth:`redkin.analysis.indices.LocalIndices.argmin_legs`; the command
        line's ``--legs`` counts from 1); ``q[..., j]`` is the length of leg ``legs[j]``. k = n: the non-redundant counterpart made of these legs (square Newton,
        Eq. 20). k > n: least squares over these legs (Gauss-Newton on the normal
        equations); for the best fit of lengths that no pose meets, see
        :func:`least_squares_pose`. k < n is underdetermined: error.
    start : start pose (n,) or (..., n) broadcastable to the batch of q (default the model's
        nominal pose); Newton finds the assembly mode nearest to it.
    tol : [m] > 0. Converged means the lengths are met: max_i |q_i(p) - q_i| <= tol, for
        the square and the least-squares solve alike. A least-squares solve whose
        Gauss-Newton step falls below ``tol`` (pose units) with the residual still above
        ``tol`` has reached a stationary point that does not meet the lengths: ``unreachable``.
    max_iter : integer >= 0, iteration cap per pose (the loop is always bounded).

    Notes
    -----
    Status per pose (:data:`FK_STATUS`): converged; max_iterations (cap reached);
    singular (J_b of the legs rank-deficient at an iterate); non_finite (overflow);
    diverged (residual beyond :data:`DIVERGE_FACTOR` x the model's size); unreachable (see
    ``tol``). Every pose is solved in the same vectorised loop; a pose that is decided
    leaves the active set. Non-convergence is reported per pose, never raised.

    Any model (chain legs, R actuators [rad], passive legs, a derived motion): the same Newton on
    q(p) with J_b of :func:`general_state_T`; a step into a pose where the motion or a leg does not
    close is halved (at most :data:`MAX_HALVINGS` times per pose, within ``max_iter``), then ``diverged``.
    """
    return _forward(model, q, legs, start, tol, max_iter, fit=False)


def least_squares_pose(
    model: Manipulator,
    q,
    legs=None,
    start=None,
    tol: float = 1e-12,
    max_iter: int = 30,
) -> FKSolution:
    """The pose that best fits the lengths of k > n legs in the least-squares sense.

    Where :func:`forward_kinematics` asks "which pose has these lengths?" (converged only
    when they are met), this asks "which pose minimises sum_i (q_i(p) - q_i)^2?", the
    all-position-controlled estimate of the redundant machine (the linear map J_t J_b^+,
    beside Eq. 25). Here ``converged`` means a stationary point was reached: the
    Gauss-Newton step fell below ``tol`` (pose units); ``residual`` [m] is the length
    mismatch max_i |q_i(p) - q_i| that remains there, which is expected to be non-zero.
    Arguments, shapes and the other statuses as :func:`forward_kinematics`; k >= n.
    """
    return _forward(model, q, legs, start, tol, max_iter, fit=True)


def _forward(model, q, legs, start, tol, max_iter, fit: bool) -> FKSolution:
    model = require_model(model)
    legs = tuple(range(model.m)) if legs is None else validate.legs_subset(legs, model.m)
    n, k = model.n, len(legs)
    if k < n:
        raise InputError(f"legs: {k} legs cannot fix {validate.a_or_an(f'{n}-DOF')} pose (need at least {n})")
    tol = validate.positive_number(tol, "tol", "m")
    max_iter = validate.count(max_iter, "max_iter", 0, 100_000)
    q = validate.finite_array(q, "q", k, f"(..., {k}) [m], the lengths of the 0-based legs {legs}")
    batch = q.shape[:-1]
    start = model.nominal_pose() if start is None else start
    start = validate.poses(start, model.parameterisation, "start")
    try:
        start = np.broadcast_to(start, batch + (n,))
    except ValueError:
        raise InputError(
            f"start: shape {start.shape} does not match the lengths' batch {batch}; "
            f"give one pose ({n},) or one per set of lengths {batch + (n,)}"
        ) from None
    plan = compiled_fk_plan(model, legs)
    if plan is not None:  # pose-first straight into the kernel (no transposed copies of the batch)
        P = np.array(start.reshape(-1, n), dtype=float)  # (N, n), C order, overwritten with the solutions
        status, iterations, residual = _newton_distance_compiled(model, np.ascontiguousarray(q.reshape(-1, k), dtype=float), legs, P,
                                                                 tol, max_iter, fit, plan)
        pose = P.reshape(batch + (n,))
    else:
        target = q.reshape(-1, k).T  # (k, N)
        p = np.array(start.reshape(-1, n).T, dtype=float)  # (n, N)
        status, iterations, residual = _newton_T(model, target, legs, p, tol, max_iter, fit)
        pose = p.T.reshape(batch + (n,))
    return FKSolution(
        p=pose,
        success=(status == CONVERGED).reshape(batch),
        iterations=iterations.reshape(batch),
        residual=residual.reshape(batch),
        status=status.reshape(batch),
        legs=legs,
    )


def divergence_bound(model, legs, target) -> np.ndarray:
    """(N,) [m] the residual beyond which a Newton iterate has diverged: :data:`DIVERGE_FACTOR` x (the
    model's size + the largest target length), target (k, N) the lengths of ``legs``. The size is
    max |A_i| + max |B_i| for an explicit pattern of distance legs, else the largest joint coordinate
    (A_i, B_i, the chains' joint positions at the reference configuration, at least 1 m)."""
    size, absolute = divergence_size(model, legs)
    return DIVERGE_FACTOR * (size + np.max(np.abs(target) if absolute else target, axis=0, initial=0.0))  # (N,)


def divergence_size(model, legs) -> tuple[float, bool]:
    """(size [m], absolute) of :func:`divergence_bound`: the bound is DIVERGE_FACTOR x (size + max_j t_j),
    over |t_j| when ``absolute`` (models other than an explicit pattern of distance legs)."""
    idx = list(legs)
    A, B = model.platform_points[idx], model.base_points[idx]
    if not model.is_explicit_distance:  # size from the joints' positions at the reference configuration
        points = [np.abs(c.screw_axes[:, 3:]).max(initial=0.0) for c in (leg.chain for leg in model.kernel_legs if hasattr(leg, "chain"))]
        return float(np.nanmax(np.concatenate((np.abs(A).ravel(), np.abs(B).ravel(), points, [1.0])))), True
    return float(np.max(np.linalg.norm(A, axis=1)) + np.max(np.linalg.norm(B, axis=1))), False


def compiled_fk_plan(model, legs):
    """(code, A (k, 3), B (k, 3), zeros of J_r (3, n), zeros of J_w (3, n)) for :func:`redkin.kernels.fk.newton_distance`
    when the compiled backend is on (:func:`redkin.kernels.compiled`) and the model's legs ``legs`` are distance legs
    on a pose the kernels know: an explicit pattern of :data:`redkin.kernels.fk.FRAMES`, or a derived motion without
    constraining legs on the x-y-z-Rx-Ry-Rz description (x = p, the 6-UPS family); else None (the NumPy path)."""
    from ..kernels import compiled

    if not compiled():
        return None
    from ..chains.motion import XYZRxRyRz
    from ..model import Leg
    from ..model.pose import DerivedPose, PARAMETERISATIONS

    par = model.parameterisation
    if model.is_explicit_distance:
        codes = {cls: i for i, cls in enumerate(PARAMETERISATIONS[name] for name in ("z-beta-gamma", "xyz-fixed-angles", "x-y-phi", "xyz", "xyz-phi"))}
        code = codes.get(type(par))
        if code is None:
            return None
    elif (type(par) is DerivedPose and not par.motion.chains and type(par.motion.description) is XYZRxRyRz
          and list(par.motion.index_independent) == list(range(6)) and not model.passive_legs
          and all(type(model.kernel_legs[i]) is Leg for i in range(model.m))):
        code = 5
    else:
        return None
    idx = list(legs)
    zeros = par.structural_zeros if code != 5 else None
    zr, zw = zeros if zeros is not None else (np.zeros((3, model.n), bool),) * 2
    return (code, np.ascontiguousarray(model.platform_points[idx], float), np.ascontiguousarray(model.base_points[idx], float),
            np.ascontiguousarray(zr, bool), np.ascontiguousarray(zw, bool))


def _newton_distance_compiled(model, target_c, legs, P, tol, max_iter, fit, plan):
    """:func:`_newton_T` by :func:`redkin.kernels.fk.newton_distance` (a :func:`compiled_fk_plan` model), pose-first:
    target_c (N, k) [m] C order, P (N, n) C order, overwritten with the solutions. Returns status,
    iterations, residual."""
    from ..core.linalg import SINGULAR_RTOL
    from ..kernels import fk

    fk.use_threads(P.shape[0])
    met = target_c[:, 0] > 0  # a length <= 0 (or NaN) is never met (distance legs only here); column by column:
    for j in range(1, target_c.shape[1]):  # an all(axis=1) over 3 columns costs more than the solve's copies
        met &= target_c[:, j] > 0
    impossible = ~met
    code, A_k, B_k, zr, zw = plan
    size, absolute = divergence_size(model, legs)  # the kernel forms divergence_bound per solve
    return fk.newton_distance(*readonly(code, A_k, B_k, zr, zw, target_c), P, float(tol), int(max_iter), bool(fit), size, absolute,
                              DIVERGE_FACTOR, *readonly(impossible), SINGULAR_RTOL)  # P: in and out


def compiled_prs3_plan(model, legs):
    """The arrays of :func:`redkin.kernels.motion.newton_prs3` when the compiled backend is on and the model is
    a :func:`fast_model` on the 3-PRS derived motion (x-y-z-Rx-Ry-Rz, p = (z, alpha, beta), y = (x, y, gamma),
    three rail-link constraining legs; the 3-PRS-UPS family) whose chain legs are rail-link sliders, solved
    square (three legs); else None (the NumPy path). A tuple (motion, ref, tb, length, chain_geo, chain_sc,
    use, dist_A, dist_B) in the kernel's order."""
    from ..kernels import compiled

    if not compiled() or model.is_explicit_distance or model.n != 3 or len(legs) != 3 or not fast_model(model):
        return None
    from ..chains.closed_forms import RailLinkIK
    from ..chains.motion import XYZRxRyRz
    from ..model.pose import DerivedPose

    par = model.parameterisation
    if type(par) is not DerivedPose:
        return None
    mo = par.motion
    if not (mo.fast and type(mo.description) is XYZRxRyRz and len(mo.chains) == 3
            and list(mo.index_independent) == [2, 3, 4] and list(mo.index_dependent) == [0, 1, 5]):
        return None
    chain_of, geo, sc, dist_of = {}, [], [], {}
    for i, (leg, kernel) in enumerate(zip(model.legs, model.kernel_legs)):
        if not hasattr(kernel, "chain"):
            dist_of[i] = len(dist_of)
            continue
        cf = leg.chain.closed_form
        if not (type(cf) is RailLinkIK and cf.actuates(leg.chain)):
            return None
        chain_of[i] = len(geo)
        geo.append([cf.base_point, cf.rail, cf.hinge, cf.platform_point])
        sc.append([cf.length, cf.length**2, cf.mode, leg.chain.home_values[0], cf.slider0, 0.0])
    use = np.array([chain_of[i] if i in chain_of else -1 - dist_of[i] for i in legs], np.int64)
    dist = sorted(dist_of, key=dist_of.get)
    st = mo._stack
    c = np.ascontiguousarray
    return (c(np.stack((st.base, st.hinge, st.platform, st.rail)), float), c(mo.reference[mo.index_dependent], float),
            c(np.sum(st.hinge * st.base, axis=1), float), c(st.length, float), c(np.array(geo, float).reshape(-1, 4, 3)),
            c(np.array(sc, float).reshape(-1, 6)), use, c(model.platform_points[dist], float).reshape(-1, 3),
            c(model.base_points[dist], float).reshape(-1, 3))


def _newton_prs3_T(model, target, legs, p, tol, max_iter, plan):
    """:func:`_newton_T` of a :func:`compiled_prs3_plan` model by :func:`redkin.kernels.motion.newton_prs3`, in place
    on p (n, N); a pose whose motion Newton does not settle at some iterate (the damped Gauss-Newton's case)
    is solved again by the NumPy path from its start. Returns status, iterations, residual."""
    from ..chains.solve import RANK_RTOL
    from ..core.linalg import SINGULAR_RTOL
    from ..kernels import fk
    from ..kernels.motion import newton_prs3

    distance = np.array([not hasattr(model.kernel_legs[i], "chain") for i in legs])
    bound = divergence_bound(model, legs, target)
    impossible = ~(target[distance] > 0).all(axis=0)
    motion, ref, tb, length, geo, sc, use, dist_A, dist_B = plan
    fk.use_threads(target.shape[1])
    P = np.ascontiguousarray(p.T)
    start = P.copy()
    # the motion as DerivedPose.motion_T solves it (solve_T: tol 1e-13, 60 iterations -> 12 Newton steps, step_tol
    # 1e-14, y_max 1e3); the sliders as fast_state_T (actuation_T: tol 1e-12)
    status, iterations, residual, again = newton_prs3(
        P, *readonly(np.ascontiguousarray(target.T), np.ascontiguousarray(bound, float), impossible), float(tol), int(max_iter),
        MAX_HALVINGS, *readonly(motion, ref, tb, length), 12, SINGULAR_RTOL,
        *readonly(geo, sc, np.array([1e-12, 1e-13, 1e-14, 1e3])), RANK_RTOL, *readonly(use, dist_A, dist_B))  # P: in and out
    p[...] = P.T
    again = np.flatnonzero(again)
    if again.size:
        p_again = np.ascontiguousarray(start[again].T)
        st, it, rs = _newton_T(model, target[:, again], legs, p_again, tol, max_iter, compiled_general=False)
        p[:, again], status[again], iterations[again], residual[again] = p_again, st, it, rs
    return status, iterations, residual


def _newton_T(model, target, legs, p, tol, max_iter, fit: bool = False, compiled_general: bool = True):
    """Batched Newton / Gauss-Newton in place on p (n, N); returns status, iterations, residual.

    Each pass evaluates the residual at the current iterate and decides every active pose
    (converged / non_finite / diverged / unreachable) before stepping, so the residual
    reported is always the one at the returned pose. ``fit``: a least-squares stationary
    point counts as converged (:func:`least_squares_pose`), not as unreachable.
    ``compiled_general``: a model of :func:`compiled_prs3_plan` runs its compiled kernel (tests hold the two equal).
    """
    n, k, N = model.n, len(legs), target.shape[1]
    idx = list(legs)  # the caller's order: row j of everything below is leg legs[j]
    general = not model.is_explicit_distance
    A, B = model.platform_points[idx], model.base_points[idx]
    frames = model.parameterisation.frames_T
    square = k == n
    distance = np.array([not hasattr(model.kernel_legs[i], "chain") for i in idx])
    plan = compiled_fk_plan(model, legs)
    if plan is not None:  # the compiled kernel of the same Newton (kernels.fk; tests hold the two equal)
        P = np.ascontiguousarray(p.T)
        status, iterations, residual = _newton_distance_compiled(model, np.ascontiguousarray(target.T), legs, P, tol, max_iter, fit, plan)
        p[...] = P.T
        return status, iterations, residual
    prs3 = compiled_prs3_plan(model, legs) if compiled_general and square and not fit else None
    if prs3 is not None:
        return _newton_prs3_T(model, target, legs, p, tol, max_iter, prs3)
    bound = divergence_bound(model, legs, target)
    impossible = ~(target[distance] > 0).all(axis=0)  # a length <= 0 is never met
    status = np.full(N, MAX_ITERATIONS, dtype=np.int8)
    iterations = np.zeros(N, dtype=np.int32)
    residual = np.full(N, np.inf)
    stalled = np.zeros(N, bool)  # least squares: the last step was below tol
    active = np.arange(N)
    last_step = np.zeros((n, N))
    halvings = np.zeros(N, np.int32)
    for it in range(max_iter + 1):
        if active.size == 0:
            break
        if general:  # q(p) and J_b of any model; a pose where the motion or a leg does not close has left the region
            st = general_state_T(model, p[:, active], joints=False)
            qa, J_general = st["q"][idx], st["J_b"][idx]
            off = closure_failed_T(st) & np.isfinite(p[:, active]).all(axis=0)
        else:
            r, R, J_r, J_w = frames(p[:, active])
            a = platform_points_in_base_T(R, A)
            qa, w = legs_T(r, a, B)
        res = qa - target[:, active]  # (k, Na)
        res_max = np.max(np.abs(res), axis=0)
        residual[active] = res_max
        iterations[active] = it
        decided = np.full(active.size, MAX_ITERATIONS, dtype=np.int8)
        finite = np.isfinite(res_max)
        decided[~finite] = NON_FINITE
        if general:  # an iterate that left the region where the legs close: halve its last step (bounded)
            back = off & (halvings[active] < MAX_HALVINGS) & (it > 0)
            decided[off & ~back] = DIVERGED
            if back.any():
                ids = active[back]
                last_step[:, ids] *= 0.5
                p[:, ids] -= last_step[:, ids]
                halvings[ids] += 1
                decided[back] = MAX_ITERATIONS
        decided[finite & (res_max > bound[active])] = DIVERGED
        converged = res_max <= tol
        decided[converged] = CONVERGED
        decided[stalled[active] & finite & ~converged & (res_max <= bound[active])] = CONVERGED if fit else UNREACHABLE
        decided[impossible[active]] = UNREACHABLE
        status[active] = decided
        keep = decided == MAX_ITERATIONS
        if it == max_iter or not keep.any():
            break
        if general:  # poses that just backtracked take no Newton step from their undefined iterate
            held = back[keep]
            active, res, J = active[keep], res[:, keep], np.where(back[keep], 0.0, J_general[..., keep])
            res = np.where(held, 0.0, res)
            J = np.where(held, np.eye(J.shape[0], J.shape[1])[..., None], J)
        else:
            if not keep.all():
                active, res, w, a, J_r, J_w = active[keep], res[:, keep], w[..., keep], a[..., keep], J_r[..., keep], J_w[..., keep]
            J = inverse_jacobian_T(w, a, J_r, J_w, model.parameterisation.structural_zeros)  # (k, n, Na)
        if square:
            J_inv, singular = inverse_or_singular_T(J)
            step = -np.sum(J_inv * res[None], axis=1)
        else:
            JtJ = np.einsum("kin,kjn->ijn", J, J)
            N_inv, singular = inverse_or_singular_T(JtJ)
            step = -np.sum(N_inv * np.einsum("kin,kn->in", J, res)[None], axis=1)
        singular |= ~np.isfinite(step).all(axis=0)
        status[active[singular]] = SINGULAR
        if singular.any():
            active, step = active[~singular], step[:, ~singular]
        p[:, active] += step
        if general:
            moved = ~held[~singular] if singular.any() else ~held
            last_step[:, active[moved]] = step[:, moved]
        if not square:  # a negligible Gauss-Newton step: a stationary point of the least squares
            stalled[active] = np.max(np.abs(step), axis=0) <= tol
            if general:  # a pose held after a halving has not reached one
                stalled[active[~moved]] = False
    return status, iterations, residual
