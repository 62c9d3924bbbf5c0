"""The manipulator model: immutable data, nothing computes in here.

A :class:`Manipulator` has m length-actuated legs (base joint - prismatic
actuator - platform joint) driving an n-DOF platform described by a
:class:`~redkin.pose.PoseParameterisation`. Algorithms never modify a model;
they return their own result objects (pinocchio's model/data split), so one
model can serve a sweep, an optimiser and a Monte Carlo run at once.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Mapping

import numpy as np

from . import checks
from .pose import PoseParameterisation, ZBetaGamma

#: Axes per passive joint type.
JOINT_AXES = {"R": 1, "U": 2, "S": 3}
AXIS_FRAMES = ("base", "platform")


def _frozen(a) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class JointAxis:
    """A passive joint axis direction: fixed in the base frame or carried by the platform.

    ``frame="base"``: the direction is ``vector`` in the base frame at every pose.
    ``frame="platform"``: the direction is ``R @ vector`` (a platform-frame axis such as v).
    """

    frame: str
    vector: np.ndarray

    def __post_init__(self):
        if self.frame not in AXIS_FRAMES:
            raise ValueError(f"axis frame: expected one of {AXIS_FRAMES}, got {self.frame!r}")
        v = checks.vector3(self.vector, "axis vector")
        norm = np.linalg.norm(v)
        if norm == 0:
            raise ValueError("axis vector: must be non-zero")
        object.__setattr__(self, "vector", _frozen(v / norm))


_XYZ = (
    JointAxis("base", [1, 0, 0]),
    JointAxis("base", [0, 1, 0]),
    JointAxis("base", [0, 0, 1]),
)


@dataclass(frozen=True, eq=False)
class Leg:
    """One chain B_i - A_i with a prismatic actuator between two passive joints.

    Attributes
    ----------
    name : str
    joints : str, three letters read from the base to the platform, e.g. "RPU", "UPU",
        "UPS": base joint (R/U/S), the actuated P, platform joint (R/U/S).
    base_point : (3,) [m] B_i in the base frame.
    platform_point : (3,) [m] A_i in the platform frame (a_i = R A_i, Eq. 7).
    stroke : (2,) [m] actuator length limits [q_min, q_max].
    base_axes, platform_axes : JointAxis tuples, one per joint axis (1 for R, 2 for U,
        3 for S; S defaults to the base x, y, z). Used by the screw mobility check only.
    label : str, optional name as a publication writes the chain (e.g. "UPR").
    base_cone_max, platform_cone_max : float or None [rad], passive-joint limits: the
        largest angle between the leg axis w_i and the base z axis (at B_i), resp. the
        platform w axis (at A_i).
    """

    name: str
    joints: str
    base_point: np.ndarray
    platform_point: np.ndarray
    stroke: np.ndarray
    base_axes: tuple[JointAxis, ...] = ()
    platform_axes: tuple[JointAxis, ...] = ()
    label: str | None = None
    base_cone_max: float | None = None
    platform_cone_max: float | None = None

    def __post_init__(self):
        where = f"leg {self.name!r}"
        j = str(self.joints).upper()
        if len(j) != 3 or j[1] != "P" or j[0] not in JOINT_AXES or j[2] not in JOINT_AXES:
            raise ValueError(
                f"{where}: joints: expected three letters base-P-platform with R, U or S "
                f"at the ends (e.g. 'RPU', 'UPU', 'UPS'), got {self.joints!r}"
            )
        object.__setattr__(self, "joints", j)
        object.__setattr__(self, "base_point", _frozen(checks.vector3(self.base_point, f"{where}: base")))
        object.__setattr__(
            self, "platform_point", _frozen(checks.vector3(self.platform_point, f"{where}: platform"))
        )
        stroke = checks.interval(self.stroke, f"{where}: stroke", "m")
        if stroke[0] < 0:
            raise ValueError(f"{where}: stroke: lengths must be >= 0 m, got {stroke.tolist()}")
        object.__setattr__(self, "stroke", _frozen(stroke))
        for side, letter in (("base_axes", j[0]), ("platform_axes", j[2])):
            axes = tuple(getattr(self, side))
            if not axes and letter == "S":
                axes = _XYZ
            if axes and len(axes) != JOINT_AXES[letter]:
                raise ValueError(
                    f"{where}: {side}: a {letter} joint has {JOINT_AXES[letter]} axis(es), "
                    f"got {len(axes)}"
                )
            object.__setattr__(self, side, axes)
        for lim in ("base_cone_max", "platform_cone_max"):
            value = getattr(self, lim)
            if value is not None and not (0 < float(value) <= np.pi):
                raise ValueError(f"{where}: {lim}: expected an angle in (0, pi] rad, got {value!r}")

    @property
    def has_axes(self) -> bool:
        """Whether every passive joint axis is given (needed by the screw check)."""
        return bool(self.base_axes) and bool(self.platform_axes)


@dataclass(frozen=True, eq=False)
class WorkspaceSettings:
    """Study settings of the reachable-space grid (Sec. 2.3, 3.1; conventions.md).

    lower, upper : (n,) pose box in pose units [m or rad].
    step : (n,) grid step Delta.
    window : (n,) size of the sliding window V_work (0.1 m x 0.1 rad x 0.1 rad, Eq. 31).
    """

    lower: np.ndarray
    upper: np.ndarray
    step: np.ndarray
    window: np.ndarray

    def __post_init__(self):
        for name in ("lower", "upper", "step", "window"):
            arr = checks.finite_array(getattr(self, name), f"workspace.{name}", None, "(n,)")
            if arr.ndim != 1:
                raise ValueError(f"workspace.{name}: expected a list of n numbers, got shape {arr.shape}")
            object.__setattr__(self, name, _frozen(arr))
        n = {len(self.lower), len(self.upper), len(self.step), len(self.window)}
        if len(n) != 1:
            raise ValueError("workspace: lower, upper, step and window must all have n entries")


@dataclass(frozen=True, eq=False)
class Manipulator:
    """A redundantly actuated parallel manipulator (immutable).

    Attributes
    ----------
    name : str
    legs : tuple[Leg, ...], the m chains, numbered 1..m in reports.
    parameterisation : PoseParameterisation, p (..., n) -> r, R, J_r, J_w.
    tool : (3,) [m] tool vector in the platform frame; TCP = r + R tool (Eq. 16).
    theta : (m,) diagonal of the joint-error weighting Theta (Eq. 23), 1 = iid errors.
    workspace : WorkspaceSettings or None, the default grid of global studies.
    poses : mapping name -> (n,) named nominal poses.
    windows : mapping name -> (lower (n,), upper (n,)) named pose windows, e.g. the V_work a
        publication reports ("paper").
    description, source : free text; source cites the publication.
    design : mapping, optional provenance (family, lambda, l0).
    """

    name: str
    legs: tuple[Leg, ...]
    parameterisation: PoseParameterisation = field(default_factory=ZBetaGamma)
    tool: np.ndarray = field(default_factory=lambda: np.zeros(3))
    theta: np.ndarray | None = None
    workspace: WorkspaceSettings | None = None
    poses: Mapping[str, np.ndarray] = field(default_factory=dict)
    windows: Mapping[str, tuple] = field(default_factory=dict)
    description: str = ""
    source: str = ""
    design: Mapping[str, object] = field(default_factory=dict)

    def __post_init__(self):
        legs = tuple(self.legs)
        if not legs or not all(isinstance(leg, Leg) for leg in legs):
            raise ValueError("legs: expected a non-empty list of Leg")
        object.__setattr__(self, "legs", legs)
        n, m = self.parameterisation.n, len(legs)
        if m < n:
            raise ValueError(f"legs: {m} legs cannot drive an {n}-DOF platform (need m >= n)")
        object.__setattr__(self, "tool", _frozen(checks.vector3(self.tool, "tool")))
        theta = np.ones(m) if self.theta is None else checks.finite_array(self.theta, "theta", m, f"({m},)")
        if theta.shape != (m,) or (theta < 0).any():
            raise ValueError(f"theta: expected {m} non-negative weights, got {np.asarray(theta).tolist()}")
        object.__setattr__(self, "theta", _frozen(theta))
        if self.workspace is not None and len(self.workspace.lower) != n:
            raise ValueError(f"workspace: expected {n} coordinates per entry, got {len(self.workspace.lower)}")
        poses = {}
        for key, value in dict(self.poses).items():
            poses[key] = _frozen(checks.poses(value, self.parameterisation, f"poses.{key}"))
        object.__setattr__(self, "poses", MappingProxyType(poses))
        windows = {}
        for key, value in dict(self.windows).items():
            try:
                lo, hi = value
            except (TypeError, ValueError):
                raise ValueError(f"windows.{key}: expected [lower, upper] pose lists") from None
            lo = _frozen(checks.poses(lo, self.parameterisation, f"windows.{key}.lower"))
            hi = _frozen(checks.poses(hi, self.parameterisation, f"windows.{key}.upper"))
            if lo.shape != (n,) or hi.shape != (n,) or (lo > hi).any():
                raise ValueError(f"windows.{key}: expected lower <= upper, each of shape ({n},)")
            windows[key] = (lo, hi)
        object.__setattr__(self, "windows", MappingProxyType(windows))
        object.__setattr__(self, "design", MappingProxyType(dict(self.design)))
        # Stacked leg data used by every kernel (read-only).
        object.__setattr__(self, "base_points", _frozen([leg.base_point for leg in legs]))
        object.__setattr__(self, "platform_points", _frozen([leg.platform_point for leg in legs]))
        object.__setattr__(self, "strokes", _frozen([leg.stroke for leg in legs]))

    base_points: np.ndarray = field(init=False, repr=False)  # (m, 3) [m] B_i
    platform_points: np.ndarray = field(init=False, repr=False)  # (m, 3) [m] A_i, platform frame
    strokes: np.ndarray = field(init=False, repr=False)  # (m, 2) [m]

    @property
    def m(self) -> int:
        """Number of actuated legs."""
        return len(self.legs)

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
        raise ValueError(f"model {self.name!r}: no named pose and no workspace to start from")

    def replace(self, **changes) -> "Manipulator":
        """A new model with some fields changed (this one is left as is)."""
        from dataclasses import fields, replace

        init = {f.name for f in fields(self) if f.init}
        unknown = set(changes) - init
        if unknown:
            raise ValueError(f"replace: unknown field(s) {sorted(unknown)}")
        return replace(self, **changes)


# --- the paper's symmetric RPU-UPR-2UPU family (Sec. 3.1, Eq. 30; conventions.md) ---

PAPER_L0 = 0.5  # [m] initial limb length l0, the dimensional factor of Eq. (30)
PAPER_TOOL_LENGTH = 0.2  # [m] l, Eq. (31)
PAPER_STROKE = (0.48, 0.80)  # [m] conventions.md
PAPER_WORKSPACE = WorkspaceSettings(
    lower=[0.30, -0.2, -0.2], upper=[1.00, 0.2, 0.2], step=[0.05] * 3, window=[0.1] * 3
)
PAPER_SOURCE = (
    "Kinematic performance evaluation method of a 3-DOF redundantly actuated parallel "
    "manipulator (RPU-UPR-2UPU for friction stir welding); geometry per conventions.md"
)


def family_points(lam, l0: float = PAPER_L0) -> tuple[np.ndarray, np.ndarray]:
    """Joint centres of the symmetric RPU-UPR-2UPU family for design vectors lam (..., 4).

    Returns A (..., 4, 3) platform points (platform frame) and B (..., 4, 3) base points [m]:
    A = (0, a1, 0), (-a2, 0, 0), (0, -a1, 0), (a2, 0, 0); B likewise with b1, b2;
    [a1, a2, b1, b2] = lambda l0 (Eq. 30, conventions.md).
    """
    lam = np.asarray(lam, dtype=float)
    if lam.shape[-1:] != (4,) or not np.isfinite(lam).all() or (lam <= 0).any():
        raise ValueError(f"lambda: expected positive ratios [|a1|, |a2|, |b1|, |b2|] / l0 of shape (..., 4), got {lam.tolist()}")
    if not (np.isfinite(l0) and l0 > 0):
        raise ValueError(f"l0: expected a positive length [m], got {l0!r}")
    a1, a2, b1, b2 = np.moveaxis(np.round(lam * l0, 12), -1, 0)  # 0.6 * 0.5 -> 0.3, not 0.30000000000000004
    zero = np.zeros_like(a1)

    def points(u, v):
        return np.stack(
            [np.stack(c, -1) for c in ((zero, u, zero), (-v, zero, zero), (zero, -u, zero), (v, zero, zero))], -2
        )

    return points(a1, a2), points(b1, b2)


def from_design_vector(
    lam,
    l0: float = PAPER_L0,
    *,
    name: str = "design",
    tool_length: float = PAPER_TOOL_LENGTH,
    stroke=PAPER_STROKE,
    theta=None,
    workspace: WorkspaceSettings | None = PAPER_WORKSPACE,
    description: str = "",
    source: str = PAPER_SOURCE,
) -> Manipulator:
    """The symmetric RPU-UPR-2UPU manipulator of design vector lambda (Eq. 30).

    lambda = [|a1|, |a2|, |b1|, |b2|] / l0 (4,) [-]; l0 [m]. Base joints
    B1 = (0, b1, 0), B2 = (-b2, 0, 0), B3 = (0, -b1, 0), B4 = (b2, 0, 0);
    platform joints A_i likewise with a1, a2 (platform frame). Chains 1 and 3:
    R about X at B_i, U (X, then v) at A_i; chains 2 and 4: U (X, then v) at
    B_i, U (v, then u) at A_i (conventions.md, joint axes).
    """
    lam = checks.finite_array(lam, "lambda", 4, "(4,) [|a1|, |a2|, |b1|, |b2|] / l0")
    if lam.shape != (4,):
        raise ValueError(f"lambda: expected shape (4,), got {lam.shape}")
    A, B = family_points(lam, l0)
    X = JointAxis("base", [1, 0, 0])
    v = JointAxis("platform", [0, 1, 0])
    u = JointAxis("platform", [1, 0, 0])
    rpu = dict(joints="RPU", base_axes=(X,), platform_axes=(X, v), stroke=stroke)
    upu = dict(joints="UPU", base_axes=(X, v), platform_axes=(v, u), stroke=stroke)
    legs = (
        Leg("chain 1", base_point=B[0], platform_point=A[0], label="RPU", **rpu),
        Leg("chain 2", base_point=B[1], platform_point=A[1], label="UPU", **upu),
        # The paper names chain 3 U-P-R: the same chain read from the platform side.
        Leg("chain 3", base_point=B[2], platform_point=A[2], label="UPR", **rpu),
        Leg("chain 4", base_point=B[3], platform_point=A[3], label="UPU", **upu),
    )
    return Manipulator(
        name=name,
        legs=legs,
        parameterisation=ZBetaGamma(),
        tool=[0.0, 0.0, tool_length],
        theta=theta,
        workspace=workspace,
        # gamma = 0 is a constraint singularity of this joint assignment (the wrench of chains
        # 2 and 4 degenerates into the common couple; the screw check finds 4 DOF there), so the
        # nominal pose sits at gamma != 0, inside both paper windows' gamma range.
        poses={"home": [0.6, 0.0, -0.1]},
        description=description or f"RPU-UPR-2UPU, lambda = {lam.tolist()}, l0 = {l0} m",
        source=source,
        design={"family": "rpu-upr-2upu", "lambda": lam.tolist(), "l0": float(l0)},
    )


def design_vector(model: Manipulator) -> np.ndarray:
    """lambda (4,) of an RPU-UPR-2UPU family member, read back from its geometry."""
    l0 = float(model.design.get("l0", PAPER_L0))
    A, B = model.platform_points, model.base_points
    return np.array([A[0, 1], -A[1, 0], B[0, 1], -B[1, 0]]) / l0
