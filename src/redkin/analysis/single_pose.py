"""What the machine does at one pose, with the workspace's verdict on whether it can be there.

A pose is *reachable* under the rules of the workspace map (:func:`redkin.analysis.workspace.evaluate_poses`):
every actuator within its range, every passive joint within its limit, the motion and every leg
closing, and some non-redundant counterpart regular. Each function returns a frozen result with
that verdict beside the values, so a caller (the command line, a report) only reads it:

    pose_reachability          the verdict and its reason
    pose_joints                r, R and every joint value of every leg, a status per leg
    pose_indices               E(S), LFNI (Eq. 26), orientation, all-position and classical indices;
                               an unreachable pose has LFNI = +inf and no best counterpart
    verified_forward_kinematics  Newton's answer checked against the lengths (inverse kinematics
                               of the solution) and against the machine (reachable, in the box)

Legs are 0-based here; the reason texts, written for people, count them from 1.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..chains.ik import leg_ik
from ..model import Manipulator
from .indices import (
    AllPositionIndices, ClassicalIndices, ErrorDirections, HomogenisedIndices, LocalIndices, OrientationIndices,
    all_position_indices, classical_indices, error_directions, force_legs, homogenised_indices, local_indices,
    orientation_indices,
)
from .forward import forward_kinematics
from .kinematics import inverse_kinematics, kinematic_state
from .workspace import CLOSURE, REASONS, STROKE, evaluate_poses

#: Forward kinematics is verified when the lengths of its solution (inverse kinematics) match the
#: given ones within this, each in its actuator's unit [m or rad] (Newton's own test is tighter).
FK_CHECK_TOL = 1e-9
#: A pose this far outside the model's workspace box still counts as inside it [pose units].
BOX_SLACK = 1e-9


@dataclass(frozen=True)
class PoseReachability:
    """The workspace's verdict at one pose.

    reachable : bool. reason : "" where reachable, else the reasons joined by "; " (the stroke reason
    names its legs counted from 1). stroke_legs : 0-based legs whose actuator is beyond its range.
    """

    reachable: bool
    reason: str
    stroke_legs: tuple[int, ...]


def pose_reachability(model: Manipulator, pose) -> PoseReachability:
    """Whether ``model`` can take ``pose`` (n,): stroke, passive-joint cone limits, closure, every
    counterpart singular (the rules of :func:`redkin.analysis.workspace.evaluate_poses`)."""
    ev = evaluate_poses(model, pose)
    bits = int(ev.reason)
    legs = tuple(int(i) for i in np.flatnonzero(ev.stroke_violated))
    stroke = f"{REASONS[STROKE]} ({actuator_list(model, legs)})" if legs else REASONS[STROKE]
    texts = {**REASONS, STROKE: stroke, CLOSURE: (bits & CLOSURE and closure_failures(model, pose)) or REASONS[CLOSURE]}
    return PoseReachability(bool(ev.reachable), "; ".join(text for bit, text in texts.items() if bits & bit), legs)


def closure_failures(model: Manipulator, pose) -> str:
    """What does not close at ``pose`` (n,), for people: "the motion does not close (...)" where its
    Newton or pattern has no solution, else the legs whose inverse kinematics has none, e.g. "legs 1, 3
    do not close (arm 1, arm 3: out of reach or singular)"; "" when neither can be told (no chain legs)."""
    state = kinematic_state(model, pose)
    if state.leg_status is None:
        return ""
    if np.any(state.motion_status != 0):
        return "the motion does not close (off its manifold or singular)"
    failed = np.flatnonzero(np.asarray(state.leg_status) != 0)
    if failed.size == 0:
        return ""
    chains = model.legs + model.passive_legs
    names = ", ".join(chains[i].name + (" (passive)" if i >= len(model.legs) else "") for i in failed)
    legs = ", ".join(str(i + 1) for i in failed)
    return (f"legs {legs} do not close" if failed.size > 1 else f"leg {legs} does not close") + f" ({names}: out of reach or singular)"


def actuator_list(model: Manipulator, actuators) -> str:
    """"legs 1, 3" (every leg with one actuator: actuator i is leg i), else "actuators 2 (arm 1 / joint 2), 5 (arm 3)"."""
    plural = "s" if len(actuators) > 1 else ""
    if model.one_actuator_per_leg:
        return f"leg{plural} " + ", ".join(str(i + 1) for i in actuators)
    return f"actuator{plural} " + ", ".join(f"{i + 1} ({model.actuator_names[i]})" for i in actuators)


@dataclass(frozen=True, eq=False)
class LegJoints:
    """One leg at a pose. joints : (joint, values (k,) in its units [m or rad], NaN where the leg does
    not close) for each joint with coordinates, in the chain's order; status : "converged" or why not."""

    name: str
    actuated: bool
    status: str
    joints: tuple


@dataclass(frozen=True, eq=False)
class PoseJoints:
    """The full pose and every joint value at one pose.

    pose (n,); r (3,) [m] and R (3, 3) of the platform, NaN where the motion does not close;
    q (m,) actuator values [m or rad]; closed : the motion closes; legs : one :class:`LegJoints` per
    chain (actuated legs, then passive); reachability : :class:`PoseReachability`.
    """

    pose: np.ndarray
    r: np.ndarray
    R: np.ndarray
    q: np.ndarray
    closed: bool
    legs: tuple[LegJoints, ...]
    reachability: PoseReachability

    @property
    def reachable(self) -> bool:
        """The motion closes and the workspace's rules hold (each leg's own status aside)."""
        return self.closed and self.reachability.reachable

    @property
    def ok(self) -> bool:
        """Reachable, and every leg's joint values found within its range."""
        return self.reachable and all(leg.status == "converged" for leg in self.legs)


def _decimals(x: float) -> str:
    return "inf" if not math.isfinite(x) else f"{x:.6f}"


def pose_joints(model: Manipulator, pose) -> PoseJoints:
    """Every joint value of every leg at ``pose`` (n,): each leg's inverse kinematics on the platform
    pose the motion gives; a leg that closes with its actuator beyond its range says so."""
    st = kinematic_state(model, pose)
    closed = bool(np.isfinite(st.r).all())
    reach = pose_reachability(model, pose)
    legs = []
    for i, chain in enumerate(model.chains()):
        ik = leg_ik(chain, st.R, st.r) if closed else None
        ok = closed and bool(ik.success)
        values = chain.values(ik.theta) if ok else np.full(chain.n_coords, np.nan)
        joints, k = [], 0
        for joint in chain.joints:
            if joint.n_coords:
                joints.append((joint, values[k : k + joint.n_coords]))
            k += joint.n_coords
        status = "converged" if ok else ("motion did not close" if not closed else str(ik.reason))
        beyond = [a for a in reach.stroke_legs if i < len(model.legs) and a in model.leg_actuators[i]]
        if ok and beyond:  # the leg closes, but an actuator would be beyond its range
            texts = []
            for a in beyond:
                lo, hi = model.strokes[a]
                unit = model.actuator_units[a]
                texts.append(f"actuator {_decimals(float(st.q[a]))} {unit} outside [{lo:g}, {hi:g}] {unit}")
            status = f"{REASONS[STROKE]}: " + "; ".join(texts)
        legs.append(LegJoints(chain.name, chain.actuated is not None, status, tuple(joints)))
    return PoseJoints(np.asarray(st.p, dtype=float), st.r, st.R, st.q, closed, tuple(legs), reach)


@dataclass(frozen=True, eq=False)
class PoseIndices:
    """Every index at one pose, and whether it is attainable.

    local, classical, orientation, all_position, homogenised : the indices of :mod:`redkin.analysis.indices`
    (E(S) and E_R(S) per counterpart, whatever the verdict: the values the geometry gives);
    directions : the directions the machine can err in; force : per counterpart, its force-controlled
    legs (0-based); reachable, reason : the verdict of the workspace and of the indices together.
    lfni : LFNI (Eq. 26), +inf where unreachable; best_legs : the best counterpart's legs (0-based),
    None where unreachable or every counterpart is singular.
    """

    local: LocalIndices
    classical: ClassicalIndices
    orientation: OrientationIndices
    all_position: AllPositionIndices
    homogenised: HomogenisedIndices
    directions: ErrorDirections
    force: tuple
    reachable: bool
    reason: str
    lfni: float
    best_legs: tuple[int, ...] | None

    def counterpart(self, k) -> tuple[int, ...] | None:
        """The legs (0-based) of counterpart ``k`` (an index into ``local.subsets``), None where the
        pose is unreachable or ``k`` < 0 (no counterpart)."""
        return tuple(self.local.subsets[int(k)]) if self.reachable and int(k) >= 0 else None

    def attainable(self, value) -> float:
        """``value`` where the pose is reachable, +inf where it is not (an unreachable pose has no index)."""
        return float(value) if self.reachable else math.inf


def pose_indices(model: Manipulator, pose, length=None) -> PoseIndices:
    """The indices at ``pose`` (n,); ``length`` [m] the characteristic length of the combined and
    unit-consistent indices (None: the model's default)."""
    li = local_indices(model, pose)
    ci = classical_indices(model, pose)
    oi = orientation_indices(model, pose, length)
    ap = all_position_indices(model, pose)
    hi = homogenised_indices(model, pose, oi.length)
    dirs = error_directions(model)
    reach = pose_reachability(model, pose)
    reachable = reach.reachable and bool(np.all(li.reachable))
    best = li.argmin_legs() if reachable else None
    return PoseIndices(li, ci, oi, ap, hi, dirs, force_legs(li.subsets, model.m), reachable,
                       reach.reason or str(li.reason or ""), float(li.lfni) if reachable else math.inf,
                       tuple(best) if best is not None else None)


@dataclass(frozen=True, eq=False)
class VerifiedFK:
    """Forward kinematics from actuator values, verified.

    pose (n,); legs : the 0-based legs used, in the caller's order; converged : the lengths of ``pose``
    (inverse kinematics) meet the given values within the tolerance, whatever Newton said;
    status : "converged" or Newton's reason (see :data:`redkin.analysis.forward.FK_STATUS`); iterations;
    residual : max |q_i(pose) - q_i| [m or rad, per actuator]; reachability : the workspace's verdict
    at ``pose`` (None unless converged); inside_box : ``pose`` within the model's workspace box
    (True where the model has none).
    """

    pose: np.ndarray
    legs: tuple[int, ...]
    converged: bool
    status: str
    iterations: int
    residual: float
    reachability: PoseReachability | None
    inside_box: bool

    @property
    def reachable(self) -> bool:
        """Converged to a pose the machine can take: the equations may also be met by another assembly
        mode, beyond an actuator's range or a joint limit, or outside the workspace box."""
        return self.converged and self.reachability.reachable and self.inside_box


def verified_forward_kinematics(model: Manipulator, q, legs=None, start=None, tol: float = FK_CHECK_TOL) -> VerifiedFK:
    """The pose from actuator values ``q`` (k,) of ``legs`` (0-based, default every leg; any order),
    Newton from ``start`` (n,) (default the nominal pose), checked within ``tol``."""
    used = np.arange(model.m) if legs is None else np.asarray(legs, dtype=int)
    order = np.argsort(used)  # the solver gets legs and values sorted together
    q, used_sorted = np.asarray(q, dtype=float)[order], used[order]
    sol = forward_kinematics(model, q, legs=tuple(used_sorted), start=start)
    pose = np.asarray(sol.p, dtype=float)
    if not np.isfinite(pose).all():
        converged, status, residual = False, "non_finite", math.inf
    else:
        residual = float(np.max(np.abs(inverse_kinematics(model, pose)[0][list(used_sorted)] - q)))
        converged = residual <= tol and (bool(sol.success) or str(sol.reason) in ("unreachable", "max_iterations"))
        status = "converged" if converged else "unreachable" if bool(sol.success) else str(sol.reason)
    reach, inside = None, True
    if converged:
        reach = pose_reachability(model, pose)
        ws = model.workspace
        inside = ws is None or bool(np.all((pose >= ws.lower - BOX_SLACK) & (pose <= ws.upper + BOX_SLACK)))
    return VerifiedFK(pose, tuple(int(i) for i in used), converged, status, int(sol.iterations), residual, reach, inside)
