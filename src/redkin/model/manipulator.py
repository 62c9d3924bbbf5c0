"""The manipulator model: immutable data, checked once when it is built.

A :class:`Manipulator` has m actuated joints in its actuated legs (joint chains,
:class:`~redkin.model.ChainLeg`, with one or several actuated P, R or H; a distance
:class:`~redkin.model.Leg` given is stored as the chain it is, its distance form kept as the leg's
compiled closed form in ``kernel_legs``) driving an n-DOF platform described by a :class:`~redkin.model.pose.PoseParameterisation`. Every
actuator-indexed array (q, J_b rows, strokes, theta) has one entry per actuated joint, numbered in leg
order and, within a leg, base to platform (:attr:`Manipulator.actuator_leg`, :attr:`Manipulator.actuator_names`). Algorithms never modify a model; they return
their own result objects (pinocchio's model/data split), so one model can serve a sweep, an optimiser
and a Monte Carlo run at once, in several processes.

Every invariant of a model is checked when it is built (here, not in the file loader), so a model that
breaks one cannot exist in memory: a violation raises :class:`~redkin.model.fields.ModelError` naming
the field. Beyond the field checks, building a model with chain legs, passive legs or a derived motion
computes (once) what the analyses rely on: the legs' kernel forms (:mod:`redkin.model.forms`), that the
motion and every leg close at the nominal pose, and the screw check's DOF. A copy for another process
(pickle, Dask) restores that checked state without computing it again (:class:`~redkin.core.frozen.Frozen`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Mapping

import numpy as np

from .. import validate
from ..chains import Chain, DerivedMotion
from ..chains import closed_forms as _cf
from ..chains.ik import leg_ik, platform_frames
from ..chains.mobility import screw_check
from ..core.frozen import Frozen
from ..errors import InputError
from . import forms
from .fields import ModelError, as_table, frozen_array, numbers, safe_name, show, text
from .legs import ChainLeg, Leg, as_chain_leg
from .pose import DerivedPose, PoseParameterisation, ZBetaGamma
from .settings import WorkspaceSettings, design_table, trajectory_spec
from .stiffness import StiffnessSpec, stiffness_spec


def _angles_in_radians(values, par, field: str) -> None:
    """ModelError when an angle coordinate of ``values`` (n,) leaves [-2 pi, 2 pi]: a box or pose
    written in degrees would otherwise be read, silently, as many turns."""
    for k, (v, unit) in enumerate(zip(values, par.units)):
        if unit == "rad" and abs(float(v)) > 2 * np.pi:
            raise ModelError(field, f"coordinate {k + 1} ({par.coordinates[k]} [rad]) = {float(v)!r} is outside "
                             "[-2 pi, 2 pi]: degrees? (angles are in radians)")


@dataclass(frozen=True, eq=False)
class Manipulator(Frozen):
    """A redundantly actuated parallel manipulator (immutable; every invariant checked here).

    Models compare by identity (``==`` is ``is``): two loads of one file, or a pickled copy, are
    equal in every field and every result but are different objects.

    Attributes
    ----------
    name : str, :data:`NAME_PATTERN` (it goes into output file names).
    legs : tuple[ChainLeg, ...], the actuated legs, names distinct, with m >= n actuated joints in
        all (a leg with one actuator is actuator i in reports; one with several, in-branch actuation,
        gives one actuator per actuated joint, named "LEG / joint j"). Each is a joint chain with one or
        several actuated P, R or H. A distance :class:`Leg` may be given instead: it is stored as the
        ChainLeg it is (:func:`redkin.model.legs.distance_leg`, at the reference pose), and runs through
        the distance kernels (its form in ``kernel_legs``, cone limits included).
    parameterisation : PoseParameterisation, p (..., n) -> r, R, J_r, J_w: an explicit named pattern
        (:data:`redkin.model.pose.PARAMETERISATIONS`) or the motion derived from the legs
        (:class:`redkin.model.pose.DerivedPose`).
    passive_legs : tuple[ChainLeg, ...], legs without an actuator; they only constrain the platform
        (not counted in m, no entry in q, J_b or theta).
    reference : (n,) pose at which the chain legs' joints are given (their reference configuration)
        for an explicit pattern; None for a derived motion (its own reference), or for legs given as
        distance legs only (their chains are then written at the nominal pose, or at the pose of zeros
        for a model without named poses or workspace).
    tool : (3,) [m] tool vector in the platform frame; TCP = r + R tool (Eq. 16).
    theta : (m,) diagonal of the joint-error weighting Theta (Eq. 23), one per actuator, positive, dimensionless relative
        weights; 1 = iid errors. The unit is carried by the error bound (joint_errors.JointErrorModel:
        a length [m] for a P actuator, an angle [rad] for an R one), so actuator i's error is
        theta_i times its unit's bound; E(S) and LFNI are per unit actuator error (1 m or 1 rad).
    workspace : WorkspaceSettings or None, the default grid of global studies (n coordinates).
    poses : mapping name -> (n,) named nominal poses (names: :data:`NAME_PATTERN`).
    windows : mapping name -> (lower (n,), upper (n,)) named pose windows, lower < upper, inside
        the workspace box when there is one, e.g. the V_work a publication reports ("paper").
    description, source : free text; source cites the publication.
    design : mapping, optional provenance: family (str), lambda (tuple of ratios), l0 [m].
    trajectories : mapping name -> :class:`TrajectorySpec` (or its [trajectories.NAME] table): named
        trajectories, a generator such as "paper-eq33" (Eq. 33) or waypoints with times.
    stiffness : :class:`~redkin.model.stiffness.StiffnessSpec` (or its [stiffness] table) or None: the
        actuators' stiffnesses, one or m values [N/m for P, N m/rad for R and H], and their source;
        None: the defaults of :func:`redkin.analysis.stiffness.actuator_stiffness`. Links are rigid.

    Only the constructor makes a model (:meth:`replace` calls it too), so every model in memory passed
    every check. A pickle or a deep copy restores the checked state, derived fields included (kernel
    forms, DOF), without running the checks again (:class:`~redkin.core.frozen.Frozen`).
    """

    name: str
    legs: tuple[ChainLeg, ...]
    parameterisation: PoseParameterisation = field(default_factory=ZBetaGamma)
    tool: np.ndarray = field(default_factory=lambda: np.zeros(3))
    theta: np.ndarray | None = None
    workspace: WorkspaceSettings | None = None
    poses: Mapping[str, np.ndarray] = field(default_factory=dict)
    windows: Mapping[str, tuple] = field(default_factory=dict)
    description: str = ""
    source: str = ""
    design: Mapping[str, object] = field(default_factory=dict)
    passive_legs: tuple = ()
    reference: np.ndarray | None = None
    trajectories: Mapping[str, object] = field(default_factory=dict)
    stiffness: StiffnessSpec | None = None

    def __post_init__(self):
        safe_name(self.name, "name")
        if isinstance(self.legs, (Leg, ChainLeg)) or not isinstance(self.legs, (list, tuple)) or not self.legs or not all(
            isinstance(leg, (Leg, ChainLeg)) for leg in self.legs
        ):
            raise ModelError("legs", f"expected a non-empty list of Leg or ChainLeg, got {show(self.legs)}")
        for i, leg in enumerate(self.legs, start=1):
            if not leg.actuated:
                raise ModelError(f"legs[{i}]", f"leg {leg.name!r} has no actuated joint: give it as a passive leg")
        if isinstance(self.passive_legs, ChainLeg) or not isinstance(self.passive_legs, (list, tuple)) or not all(
            isinstance(leg, ChainLeg) and not leg.actuated for leg in self.passive_legs
        ):
            raise ModelError("passive_legs", f"expected a list of ChainLeg without an actuated joint, got {show(self.passive_legs)}")
        object.__setattr__(self, "passive_legs", tuple(self.passive_legs))
        legs = tuple(self.legs)
        object.__setattr__(self, "legs", legs)
        if not isinstance(self.parameterisation, PoseParameterisation):
            raise ModelError(
                "parameterisation", f"expected a PoseParameterisation, got {show(self.parameterisation)}"
            )
        actuator_leg = tuple(i for i, leg in enumerate(legs) for _ in range(len(leg.ranges)))
        object.__setattr__(self, "actuator_leg", actuator_leg)
        n, m = self.parameterisation.n, len(actuator_leg)
        per = "leg" if self.one_actuator_per_leg else "actuator"  # what m counts, in the messages
        if m < n:
            raise ModelError("legs", f"{m} {per}s cannot drive {validate.a_or_an(f'{n}-DOF')} platform (need m >= n)")
        seen: dict[str, int] = {}
        for i, leg in enumerate(legs + self.passive_legs, start=1):
            if leg.name in seen:
                raise ModelError(f"legs[{i}].name", f"{leg.name!r} is already the name of legs[{seen[leg.name]}]")
            seen[leg.name] = i
        object.__setattr__(self, "tool", frozen_array(numbers(self.tool, "tool", (3,), "3 numbers [m]")))
        if self.theta is None:
            theta = np.ones(m)
        else:
            theta = numbers(self.theta, "theta", (m,), f"{m} positive weights (one per {per})")
            if not (theta > 0).all():
                raise ModelError("theta", f"expected {m} positive weights (one per {per}), got {show(self.theta)}")
        object.__setattr__(self, "theta", frozen_array(theta))
        ws = self.workspace
        if ws is not None:
            if not isinstance(ws, WorkspaceSettings):
                raise ModelError("workspace", f"expected WorkspaceSettings or None, got {show(ws)}")
            if len(ws.lower) != n:
                raise ModelError(
                    "workspace", f"expected {n} coordinates per entry ({self.parameterisation.describe()}), "
                    f"got {len(ws.lower)}"
                )
            for side in ("lower", "upper"):
                _angles_in_radians(getattr(ws, side), self.parameterisation, f"workspace.{side}")
        pose_form = f"{n} numbers ({self.parameterisation.describe()})"
        poses = {}
        for key, value in as_table(self.poses, "poses").items():
            safe_name(key, "poses")
            poses[key] = frozen_array(numbers(value, f"poses.{key}", (n,), pose_form))
            _angles_in_radians(poses[key], self.parameterisation, f"poses.{key}")
        object.__setattr__(self, "poses", MappingProxyType(poses))
        windows = {}
        for key, value in as_table(self.windows, "windows").items():
            safe_name(key, "windows")
            if not isinstance(value, (list, tuple, np.ndarray)) or len(value) != 2:
                raise ModelError(f"windows.{key}", f"expected (lower, upper) pose lists, got {show(value)}")
            lo = frozen_array(numbers(value[0], f"windows.{key}.lower", (n,), pose_form))
            hi = frozen_array(numbers(value[1], f"windows.{key}.upper", (n,), pose_form))
            if not (lo < hi).all():
                k = int(np.argmax(~(lo < hi)))
                raise ModelError(f"windows.{key}", f"expected lower < upper, got {float(lo[k])!r} >= {float(hi[k])!r} for coordinate {k + 1}")
            if ws is not None:
                tol = 1e-9 * np.maximum(1.0, np.abs(ws.upper - ws.lower))
                outside = (lo < ws.lower - tol) | (hi > ws.upper + tol)
                if outside.any():
                    k = int(np.argmax(outside))
                    raise ModelError(
                        f"windows.{key}", f"coordinate {k + 1} [{float(lo[k])!r}, {float(hi[k])!r}] is not inside the workspace "
                        f"box [{float(ws.lower[k])!r}, {float(ws.upper[k])!r}]"
                    )
            windows[key] = (lo, hi)
        object.__setattr__(self, "windows", MappingProxyType(windows))
        trajectories = {key: trajectory_spec(key, value, self.parameterisation, windows, ws)
                        for key, value in as_table(self.trajectories, "trajectories").items()}
        object.__setattr__(self, "trajectories", MappingProxyType(trajectories))
        object.__setattr__(self, "description", text(self.description, "description"))
        object.__setattr__(self, "source", text(self.source, "source"))
        object.__setattr__(self, "design", MappingProxyType(design_table(self.design)))
        stiffness = stiffness_spec(self.stiffness)
        if stiffness is not None and stiffness.actuators.ndim == 1 and stiffness.actuators.shape != (m,):
            raise ModelError("stiffness.actuators", f"expected one stiffness or {m} (one per {per}), got {stiffness.actuators.size}")
        object.__setattr__(self, "stiffness", stiffness)
        _general_checks(self)
        kernels = self.kernel_legs
        object.__setattr__(self, "distance_actuators", tuple(isinstance(k, Leg) for k in kernels))
        nan3 = np.full(3, np.nan)
        # Stacked leg data used by every kernel (read-only); NaN rows for chain legs without a distance form.
        dist = self.distance_actuators
        object.__setattr__(self, "base_points", frozen_array([k.base_point if d else nan3 for k, d in zip(kernels, dist)]))
        object.__setattr__(self, "platform_points", frozen_array([k.platform_point if d else nan3 for k, d in zip(kernels, dist)]))
        object.__setattr__(self, "strokes", frozen_array(np.concatenate([leg.ranges for leg in self.legs])))

    base_points: np.ndarray = field(init=False, repr=False)  # (m, 3) [m] B_i
    platform_points: np.ndarray = field(init=False, repr=False)  # (m, 3) [m] A_i, platform frame
    strokes: np.ndarray = field(init=False, repr=False)  # (m, 2) [m or rad] actuator ranges
    #: (m,) per actuator, the 0-based index of its leg in ``legs``.
    actuator_leg: tuple = field(init=False, repr=False, default=())
    #: Per actuator, the form the kernels use: a Leg (the distance closed form, the accelerator) or its
    #: ChainLeg (the general path; a leg with several actuators appears once per actuator).
    kernel_legs: tuple = field(init=False, repr=False, default=())
    #: (m,) per actuator, whether the distance closed form serves it (its kernel form is a Leg).
    distance_actuators: tuple = field(init=False, repr=False, default=())
    #: The platform's DOF by the screw check at the nominal pose (chains.platform_dof), or None when not run.
    dof: int | None = field(init=False, repr=False, default=None)

    @property
    def is_explicit_distance(self) -> bool:
        """True when the distance kernels serve the whole model: an explicit pattern, no passive leg, and a
        distance closed form for every actuator (:attr:`distance_actuators`)."""
        return (not isinstance(self.parameterisation, DerivedPose) and not self.passive_legs
                and all(self.distance_actuators))

    @property
    def distance_legs(self) -> tuple:
        """Per actuated leg, its distance form (a :class:`~redkin.model.Leg`: what the distance kernels run,
        cone limits included) or None (a leg served by the general path)."""
        return tuple(self.kernel_legs[own[0]] if self.distance_actuators[own[0]] else None for own in self.leg_actuators)

    @property
    def actuator_units(self) -> tuple[str, ...]:
        """'m' or 'rad' per actuator (the unit of q_i, its stroke and its error; Theta weights are dimensionless)."""
        return tuple(u for leg in self.legs for u in leg.actuator_units)

    @property
    def actuator_kinds(self) -> tuple[str, ...]:
        """'P', 'R' or 'H' per actuator."""
        return tuple(k for leg in self.legs for k in leg.actuator_kinds)

    @property
    def one_actuator_per_leg(self) -> bool:
        """Whether every actuated leg has one actuator (then actuator i is leg i, and reports say "legs");
        False once a leg carries several (in-branch actuation: the numbers count actuators)."""
        return len(self.actuator_leg) == len(self.legs)

    @property
    def leg_actuators(self) -> tuple[tuple[int, ...], ...]:
        """Per actuated leg, the 0-based indices of its actuators (into q, J_b rows, strokes, theta)."""
        return tuple(tuple(i for i, l in enumerate(self.actuator_leg) if l == leg) for leg in range(len(self.legs)))

    @property
    def actuator_coordinates(self) -> tuple[int | None, ...]:
        """Per actuator, its coordinate in its leg's chain."""
        return tuple(c for leg in self.legs for c in leg.actuators)

    @property
    def actuator_names(self) -> tuple[str, ...]:
        """Per actuator, what a report calls it: the leg's name for a leg with one actuator, "LEG / joint j"
        (j from 1, the joint's place in the chain) for each of a leg's several."""
        return tuple(leg.name if len(leg.ranges) == 1 else f"{leg.name} / joint {j + 1}"
                     for leg in self.legs for j in (leg.actuated_joints if len(leg.ranges) > 1 else (None,)))

    @property
    def motion_name(self) -> str:
        """The explicit pattern's name, or 'derived: <description> (<independent>)'."""
        par = self.parameterisation
        if isinstance(par, DerivedPose):
            return f"derived {par.description_name} ({', '.join(par.coordinates)})"
        return par.name

    def reference_frame(self) -> tuple[np.ndarray, np.ndarray]:
        """(R (3, 3), r (3,)) of the platform at the chains' reference configuration."""
        return self.legs[0].home_frame

    def chains(self) -> tuple[Chain, ...]:
        """Every leg (actuated, then passive) as its joint chain at the reference configuration."""
        return tuple(leg.chain for leg in self.legs + self.passive_legs)

    @property
    def m(self) -> int:
        """Number of actuators: actuated joints over every leg (passive legs count none)."""
        return len(self.actuator_leg)

    @property
    def n(self) -> int:
        """Number of platform degrees of freedom (pose coordinates)."""
        return self.parameterisation.n

    @property
    def topology(self) -> str:
        """E.g. 'RPU-UPR-UPU-UPU' from the legs' labels (or joint strings)."""
        return "-".join(leg.label or leg.joints for leg in self.legs)

    def nominal_pose(self) -> np.ndarray:
        """The pose named 'home', else the first named pose, else the workspace box centre."""
        if "home" in self.poses:
            return self.poses["home"]
        if self.poses:
            return next(iter(self.poses.values()))
        if self.workspace is not None:
            return 0.5 * (self.workspace.lower + self.workspace.upper)
        raise InputError(f"model {self.name!r}: no named pose and no workspace to start from")

    def replace(self, **changes) -> "Manipulator":
        """A new model with some fields changed (this one is left as is).

        New ``windows`` without new ``trajectories``: a generator trajectory whose named window is gone
        keeps no window (it then needs one given, e.g. --window)."""
        from dataclasses import fields, replace

        init = {f.name for f in fields(self) if f.init}
        unknown = set(changes) - init
        if unknown:
            raise InputError(f"replace: unknown field(s) {sorted(unknown)}; fields: {sorted(init)}")
        if "windows" in changes and "trajectories" not in changes and isinstance(changes["windows"], Mapping):
            changes["trajectories"] = {k: (spec if spec.window is None or spec.window in changes["windows"]
                                           else replace(spec, window=None)) for k, spec in self.trajectories.items()}
        return replace(self, **changes)


def _general_checks(model: Manipulator) -> None:
    """The legs as joint chains at the reference frame (a distance :class:`Leg` converted,
    :func:`~redkin.model.legs.as_chain_leg`), their kernel forms and, for a model with legs not given as
    distance legs, passive legs or a derived motion, the invariants at the nominal pose: the motion and
    every leg close there (the working mode has a solution), and the screw check (passive legs included)
    finds DOF = n. A model of distance legs under an explicit pattern is checked by its fields alone (the
    distance kernels need nothing more), as before the chain models."""
    par, passive = model.parameterisation, model.passive_legs
    derived = isinstance(par, DerivedPose)
    n = model.n
    if derived:
        if not par.motion.chains and par.n < 6:
            raise ModelError("parameterisation", f"the derived motion has no constraining leg, so the platform has 6 DOF, "
                             f"not the {par.n} independent coordinates named")
        if model.reference is not None:
            raise ModelError("reference", "a derived motion states its reference in the motion, not here")
        r0, R0, _, _ = par.motion.description.frames(par.motion.reference)
    else:
        if model.reference is not None:
            ref = frozen_array(numbers(model.reference, "reference", (n,), f"{n} numbers ({par.describe()})"))
            object.__setattr__(model, "reference", ref)
        elif not all(isinstance(leg, Leg) or leg.distance is not None for leg in model.legs) or passive:
            raise ModelError("reference", "expected the pose of the chain legs' reference configuration for an explicit pattern")
        if model.reference is not None:
            r0, R0, _, _ = par.frames(model.reference)
        else:  # distance legs: their chains at the nominal pose (zeros for a model without one)
            try:
                p0 = np.asarray(model.nominal_pose(), float)
            except InputError:
                p0 = np.zeros(n)
            r0, R0, _, _ = par.frames(p0)
    legs = tuple(as_chain_leg(leg, R0, r0) for leg in model.legs)
    object.__setattr__(model, "legs", legs)
    given = all(leg.distance is not None for leg in legs)
    if given and not (derived or passive):  # distance legs under an explicit pattern: the distance kernels
        object.__setattr__(model, "kernel_legs", tuple(leg.distance for leg in legs))
        return
    for i, leg in enumerate(legs + passive, start=1):
        hR, hr = leg.home_frame
        if np.max(np.abs(hR - R0)) > 1e-9 or np.max(np.abs(hr - r0)) > 1e-9:
            raise ModelError(f"legs[{i}].joints", "the joints are not given at the model's reference configuration "
                             "(the chain's home frame differs from the reference pose)", f"leg {leg.name!r}")
    try:
        p0 = np.asarray(model.nominal_pose(), float)
    except InputError as exc:
        raise ModelError("poses", str(exc)) from None
    probes = forms.probe_poses(model)
    kernels = []
    for leg in legs:
        distance_ik = isinstance(leg.chain.closed_form, _cf.DistanceIK)
        if len(leg.actuators) > 1:
            kernels += [leg] * len(leg.actuators)  # in-branch actuation: the general path, one row per actuator
        elif leg.distance is not None:
            kernels.append(leg.distance)
        elif not derived and distance_ik:
            kernels.append(leg.distance_form(forms.axis_frames(leg, par, probes)) or leg)
        elif derived and distance_ik and (not leg.constrains or par.planar is not None):
            # a UPS-like leg: q = |r + R A - B| whatever the motion; an R-P-R leg of a planar motion
            # (chains.planar): closed wherever its joint centres differ
            kernels.append(leg.distance_form(None) or leg)
        else:
            kernels.append(leg)
    object.__setattr__(model, "kernel_legs", tuple(kernels))
    r, R, by_motion = nominal_frames(par, p0)
    if not (np.isfinite(r).all() and np.isfinite(R).all()):
        raise ModelError("poses", f"the motion has no solution at the nominal pose {p0.tolist()} on the branch "
                         "through its reference (a pose off the motion, or a constraint singularity)")
    solved = []  # each leg's IK at the nominal pose, which the screw check below takes as it is
    for i, leg in enumerate(legs + passive, start=1):
        solved.append(by_motion.get(id(leg.chain)))
        if leg.distance is None and solved[-1] is None:  # a distance leg closes wherever its length is positive
            ik = solved[-1] = leg_ik(leg.chain, R, r)
            if not bool(ik.success):
                raise ModelError(f"legs[{i}].mode", f"the working mode has no solution at the nominal pose {p0.tolist()} "
                                 f"(leg inverse kinematics: {ik.reason})", f"leg {leg.name!r}")
    chains = model.chains()
    dof = int(screw_check(chains, *platform_frames(R, r)[:2], solved=solved).dof)  # platform_dof at one frame
    object.__setattr__(model, "dof", dof)
    if dof != n:
        kind = "over-constrained" if dof < n else "under-constrained"
        raise ModelError("legs", f"the screw check (passive legs included) at the nominal pose {p0.tolist()} finds "
                         f"DOF = {dof}, not n = {n}: the legs are {kind}")


def nominal_frames(par, p0) -> tuple[np.ndarray, np.ndarray, dict]:
    """(r (3,) [m], R (3, 3), {id(chain): LegIKSolution}) at the nominal pose p0 (n,): the frames as
    ``par.frames(p0)`` gives them and, for a derived motion its legs' closed forms solve (``reducible``:
    each constraining chain's closed-form IK is part of that solve, which is converged, and the frames
    finite, only where every one of them closed), each constraining chain's IK from that same solve, at
    those frames: what ``leg_ik`` gives there, which the model's checks then take instead of solving the
    chain again. An explicit pattern or another motion: no solution ({})."""
    if not (isinstance(par, DerivedPose) and par.motion.reducible):
        r, R, _, _ = par.frames(p0)
        return r, R, {}
    p = validate.poses(p0, par)
    r, R, _, _, status, thetas = par.solve_T(p.reshape(-1, par.n).T, joints=True)
    r, R = r.T.reshape(p.shape[:-1] + (3,)), np.moveaxis(R, -1, 0).reshape(p.shape[:-1] + (3, 3))
    if p.shape != (par.n,) or status[0] != 0:
        return r, R, {}
    from ..chains.ik import LegIKSolution

    zero = np.zeros((), np.int8)
    return r, R, {id(c): LegIKSolution(theta=t[0], status=zero, iterations=np.zeros((), np.int32), residual=np.zeros(()))
                  for c, t in zip(par.motion.chains, thetas)}


def from_chains(
    name: str,
    chains,
    motion,
    ranges,
    *,
    reference=None,
    limits=None,
    modes=None,
    labels=None,
    **fields,
) -> Manipulator:
    """A model from joint chains (issue #10): actuated chains become legs, passive ones passive legs.

    chains : the legs as :class:`redkin.chains.Chain` at the reference configuration, in order.
    motion : a :class:`PoseParameterisation` (an explicit pattern; then ``reference`` (n,) is the pose of
        the reference configuration) or a :class:`redkin.chains.DerivedMotion` (its own reference).
    ranges : per actuated chain, in order, its actuator range ``[lo, hi]`` [m or rad], or (a, 2) ranges for
        a chain with a actuated coordinates.
    limits, modes, labels : optional per-chain lists (None entries allowed).
    fields : the other :class:`Manipulator` fields (tool, theta, workspace, poses, windows, ...).
    """
    chains = tuple(chains)
    ranges = list(ranges)
    per = lambda values: list(values) if values is not None else [None] * len(chains)  # noqa: E731
    legs, passive, k = [], [], 0
    for c, lim, mode, label in zip(chains, per(limits), per(modes), per(labels)):
        if c.actuated is None:
            passive.append(ChainLeg(c.name, c, None, lim, mode, label))
        else:
            if k >= len(ranges):
                raise ModelError("ranges", f"expected one range per actuated chain, got {len(ranges)}")
            legs.append(ChainLeg(c.name, c, ranges[k], lim, mode, label))
            k += 1
    par = DerivedPose(motion) if isinstance(motion, DerivedMotion) else motion
    return Manipulator(name=name, legs=tuple(legs), parameterisation=par, passive_legs=tuple(passive),
                       reference=reference, **fields)
