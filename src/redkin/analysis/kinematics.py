"""Inverse kinematics, Jacobians and the kinematic state (paper Sec. 2.2, Eqs. 5-18).

Public functions take poses p (..., n) and return, per pose: q (..., m) leg
lengths [m]; w (..., m, 3) unit leg directions; J_b (..., m, n) the inverse
Jacobian (q' = J_b p', Eq. 15); J_t (..., 3, n) the TCP Jacobian (r_t' = J_t p',
Eq. 16). Vectors are in the base frame; velocities follow the order of p.

The ``*_T`` kernels compute the same in the pose-last layout of
:mod:`redkin.core` (N poses last); geometry may carry the pose axis too
(``B (m, 3, N)``), which lets a design study evaluate many designs in one call.

Failure is data: :func:`reachability_T` flags stroke and passive-joint limit violations
per pose (bits :data:`REACH_STROKE`, :data:`REACH_JOINT_LIMIT`; the indices add
:data:`REACH_SINGULAR`), and :func:`redkin.analysis.forward.forward_kinematics` (the pose from
actuator values, built on this module) reports a status per pose whose "converged" means the
lengths are met within ``tol``. Bad input
raises :class:`~redkin.errors.InputError` (a ValueError) naming the field; a model that
is not a :class:`~redkin.model.Manipulator` raises TypeError.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import validate
from ..errors import InputError
from ..core.rotations import cross
from ..kernels.backend import compiled, compiled_for, readonly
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


def rotated_in_order_T(R: np.ndarray, A: np.ndarray) -> np.ndarray:
    """a_i = R A_i (Eq. 7) written out, each entry R[k, 0] A_0 + R[k, 1] A_1 + R[k, 2] A_2 from the left (the
    order of the compiled kernels, :func:`redkin.kernels.lfni.distance_state_T`; BLAS's tensordot sums in
    its own): R (3, 3, N), A (m, 3, 1) or (m, 3, N) -> (m, 3, N) [m]."""
    return np.stack([R[k, 0] * A[:, 0] + R[k, 1] * A[:, 1] + R[k, 2] * A[:, 2] for k in range(3)], axis=1)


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
    # the same Eqs. (7)-(16) compiled (kernels.lfni.distance_state_T): bit for bit (tested), so a small batch
    # may take the reference
    if compiled_for(pT.shape[1]):
        return distance_state_compiled_T(model, pT, r, R, J_r, J_w, A, B)
    a = rotated_in_order_T(R, _geometry_T(np.asarray(A, float)))  # the compiled kernel's order (BLAS's differs for n = 6)
    q, w = legs_T(r, a, B)
    t = rotated_in_order_T(R, np.asarray(model.tool, float)[None, :, None])[0]  # R tool, (3, N)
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


def distance_legs_compiled_T(r, a, B, J_r, J_w) -> tuple:
    """(q, w, J_b rows) of distance legs as :func:`legs_T` and :func:`inverse_jacobian_T` (no structural
    zeros) by the compiled kernel: r (3, N), a = R A (k, 3, N), B (k, 3), J_r, J_w (3, n, N)."""
    from ..kernels.backend import apply_threads
    from ..kernels.lfni_general import distance_legs_T

    apply_threads(r.shape[1])
    full = lambda J: np.ascontiguousarray(np.broadcast_to(J, J.shape[:2] + (r.shape[1],)), float)  # noqa: E731  (3, n, 1) too
    return distance_legs_T(*readonly(np.ascontiguousarray(r, float), np.ascontiguousarray(a, float),
                                     np.ascontiguousarray(B, float), full(J_r), full(J_w)))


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
    constraint each; a tricept's central U-P leg; a planar motion, ``chains.planar``), every actuated leg a distance leg or a chain whose closed form computes its
    actuator row (``actuates``: a PRS slider, an X-P-Y leg along its joint centres, a planar RR leg
    driven at its base), every passive leg one of the motion's constraining legs (an explicit
    pattern: none), and no joint limits (their check needs every joint value)."""
    from ..model.pose import DerivedPose

    par = model.parameterisation
    if not isinstance(par, DerivedPose):  # an explicit pattern: chain legs whose closed forms actuate
        return not model.is_explicit_distance and not model.passive_legs and all(
            getattr(leg, "limits", None) is None and hasattr(leg.chain.closed_form, "actuates")
            and leg.chain.closed_form.actuates(leg.chain)
            for leg, d in zip(model.kernel_legs, model.distance_actuators) if not d)
    if not par.fast:
        return False
    constraining = {id(c) for c in par.motion.chains}
    for leg, d in zip(model.kernel_legs, model.distance_actuators):
        if d:
            continue
        cf = leg.chain.closed_form
        if getattr(leg, "limits", None) is not None or not (hasattr(cf, "actuates") and cf.actuates(leg.chain)):
            return False
    return all(id(leg.chain) in constraining and leg.limits is None for leg in model.passive_legs)


def fast_state_T(model: Manipulator, pT: np.ndarray, block: int = 8192) -> dict:
    """:func:`general_state_T` of a :func:`fast_model` without joint values, pose-last, in blocks of ``block``
    poses (a cache-sized working set; 8192: the Monte Carlo's NumPy chunk in one piece, and at 2^16 poses as fast
    as 4096, measured on tricept-4UPS, 3-PRS-UPS, 4-RRR): the motion by :meth:`~redkin.model.pose.DerivedPose.motion_T` (Newton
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
    dist = [i for i, d in enumerate(model.distance_actuators) if d]
    if dist:
        a_d = platform_points_in_base_T(R, model.platform_points[dist])
        q_d, w_d = legs_T(r, a_d, model.base_points[dist])
        q[dist], a[dist], w[dist] = q_d, a_d, w_d
        J_b[dist] = inverse_jacobian_T(w_d, a_d, J_r, J_w)
    with np.errstate(invalid="ignore", divide="ignore"):
        for i in range(m):
            if i in dist:
                continue
            value, row, status = actuation_T(model.kernel_legs[i].chain, r, R, J_r, J_w)
            # leg status as the general path: a closed leg with a singular row is closed (its row NaN)
            closed = (status == CONVERGED) | (status == SINGULAR)
            leg_status[i] = np.where(ok, np.where(closed, 0, np.where(status == NON_FINITE, 3, 5)), 3)
            q[i] = np.where(closed, value, np.nan)
            J_b[i] = np.where(closed, row, np.nan)
    leg_status[len(model.legs):] = np.where(ok, 0, 3)  # passive legs: constraining legs, closed with the motion
    t = np.tensordot(model.tool, R, axes=(0, 1))
    return dict(
        p=pT, r=r, R=R, J_r=J_r, J_w=J_w, a=a, q=q, w=w, J_b=J_b, t=t, tcp=r + t, J_t=tcp_jacobian_T(J_r, J_w, t),
        motion_status=motion_status, leg_status=leg_status, joints=(None,) * len(legs),
    )


def general_state_T(model: Manipulator, pT: np.ndarray, joints: bool = True) -> dict:
    """The state of any model at pT (n, N), pose-last: the fields of :class:`KinematicState` and

    motion_status (N,) int8, the derived motion's status (chains.STATUS; 0 for an explicit pattern);
    leg_status (L + P, N) int8, every leg's IK status, actuated then passive (0 for a distance leg);
    joints : tuple per leg (actuated, then passive) of (k, N) joint values [m or rad], None for a
    distance leg served by its accelerator.

    q (m, N) are the actuated joint values [m or rad], one per actuator (a leg with several actuated
    joints gives several, from one leg IK); J_b rows by screw theory (Joshi-Tsai, each actuated joint's
    wrench reciprocal to every other joint of its leg) for chain legs, Eq. (14) for distance legs; a, w (m, 3, N) are NaN for chain legs. Everything is NaN at a pose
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
    leg_status = np.zeros((len(legs), N), np.int8)
    joints = [None] * len(legs)
    dist = [i for i, d in enumerate(model.distance_actuators) if d]
    if dist:
        A_d, B_d = model.platform_points[dist], model.base_points[dist]
        a_d = platform_points_in_base_T(R, A_d)
        if compiled_for(N):  # the same operations compiled (kernels.lfni_general.distance_legs_T): bit for bit, tested
            q_d, w_d, J_b_d = distance_legs_compiled_T(r, a_d, B_d, J_r, J_w)
        else:
            q_d, w_d = legs_T(r, a_d, B_d)
            J_b_d = inverse_jacobian_T(w_d, a_d, J_r, J_w)
    if len(dist) == len(legs):  # distance legs only (a 6-UPS): no chain leg below, no NaN arrays to fill
        t = np.tensordot(model.tool, R, axes=(0, 1))
        return dict(p=pT, r=r, R=R, J_r=J_r, J_w=J_w, a=a_d, q=q_d, w=w_d, J_b=J_b_d, t=t, tcp=r + t,
                    J_t=tcp_jacobian_T(J_r, J_w, t), motion_status=motion_status, leg_status=leg_status, joints=tuple(joints))
    q = np.full((m, N), np.nan)
    a = np.full((m, 3, N), np.nan)
    w = np.full((m, 3, N), np.nan)
    J_b = np.full((m, n, N), np.nan)
    if dist:
        q[dist], a[dist], w[dist], J_b[dist] = q_d, a_d, w_d, J_b_d
    ok = np.isfinite(r).all(axis=0)
    Rf, rf = np.moveaxis(R, -1, 0), r.T
    Rf = np.where(ok[:, None, None], Rf, np.eye(3))
    rf = np.where(ok[:, None], rf, 0.0)
    J_rf, J_wf = np.moveaxis(J_r, -1, 0), np.moveaxis(J_w, -1, 0)
    coordinates = model.actuator_coordinates
    for li, (leg, rows) in enumerate(zip(legs, model.leg_actuators + ((),) * len(model.passive_legs))):
        if rows and rows[0] in dist:  # a distance leg by its accelerator (one actuator)
            continue
        chain = leg.chain
        if id(chain) in solved:
            theta = solved[id(chain)]
            st = np.where(ok & np.isfinite(theta).all(axis=-1), 0, np.where(ok, 5, 3)).astype(np.int8)
            ik = LegIKSolution(theta=np.nan_to_num(theta), status=st, iterations=np.zeros(N, np.int32), residual=np.zeros(N))
        else:
            ik = leg_ik(chain, Rf, rf)
        st = np.where(ok, ik.status, 3).astype(np.int8)
        leg_status[li] = st
        closed = st == 0
        theta = np.where(closed[:, None], ik.theta, np.nan)
        joints[li] = chain.values(theta).T
        for i in rows:
            c = coordinates[i]
            q[i] = joints[li][c]
            if isinstance(chain.closed_form, RailLinkIK) and chain.actuated == 0:  # accelerator (== Joshi-Tsai, tested)
                J_b[i] = np.where(closed, rail_link_rows_T(chain.closed_form, theta, r, R, J_r, J_w), np.nan)
                continue
            if isinstance(chain.closed_form, PlanarRRIK) and chain.actuated == 0:  # accelerator (== Joshi-Tsai, tested)
                with np.errstate(invalid="ignore"):
                    J_b[i] = np.where(closed, planar_rr_rows_T(chain, np.nan_to_num(theta), r, R, J_r, J_w), np.nan)
                continue
            with np.errstate(invalid="ignore", divide="ignore"):
                row = actuated_joint_jacobian(chain, np.nan_to_num(theta), rf, J_rf, J_wf, coordinate=c)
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
        distance = np.array(model.distance_actuators, bool)[:, None]
        stroke = np.isfinite(q) & ~((q >= lo) & (q <= hi) & ((q > 0) | ~distance))
    else:
        stroke = ~((q >= lo) & (q <= hi) & (q > 0))
    joint = np.zeros(q.shape[1], bool)
    if "joints" in state:  # passive-joint limits of chain legs; an actuated joint's limits count as its stroke
        own = model.leg_actuators + ((),) * len(model.passive_legs)
        for leg, values, rows in zip(model.legs + model.passive_legs, state["joints"], own):
            if values is not None and getattr(leg, "limits", None) is not None:
                lim = leg.limits
                out = np.isfinite(values) & ((values < lim[:, 0, None]) | (values > lim[:, 1, None]))  # (k, N)
                actuated = list(leg.actuators)
                if actuated:
                    stroke[list(rows)] |= out[actuated]
                    out[actuated] = False
                joint |= out.any(axis=0)
    for i, leg in enumerate(model.kernel_legs):
        if not model.distance_actuators[i]:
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
