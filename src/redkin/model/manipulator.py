"""The manipulator model: immutable data, nothing computes in here.

A :class:`Manipulator` has m length-actuated legs (base joint - prismatic
actuator - platform joint) driving an n-DOF platform described by a
:class:`~redkin.model.pose.PoseParameterisation`. Algorithms never modify a model;
they return their own result objects (pinocchio's model/data split), so one
model can serve a sweep, an optimiser and a Monte Carlo run at once.

Every invariant of a model is checked when it is built (here, not in the file
loader), so a model that breaks one cannot exist in memory: a violation raises
:class:`ModelError` (an :class:`~redkin.errors.InputError`, hence a ``ValueError``)
whose ``field`` is the path of the offending field (``"theta"``,
``"workspace.step"``, ``"windows.paper.lower"``, ``"legs[2].name"``; legs and list
entries counted from 1) and whose ``detail`` says the rule and the value given.
Numbers must be real numbers: booleans, strings and None are refused, never coerced.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from numbers import Real
from types import MappingProxyType
from typing import Mapping

import numpy as np

from .. import validate
from ..chains import Chain, platform_dof
from ..chains import closed_forms as _cf
from ..chains.ik import leg_ik
from ..chains.joints import Prismatic, Revolute, Spherical, Universal
from ..errors import InputError
from .pose import DerivedPose, PoseParameterisation, ZBetaGamma

#: Axes per passive joint type.
JOINT_AXES = {"R": 1, "U": 2, "S": 3}
AXIS_FRAMES = ("base", "platform")

#: Model, pose and window names: used in output file names and on the command line.
NAME_PATTERN = re.compile(r"[A-Za-z0-9][A-Za-z0-9._+-]{0,63}")
NAME_RULE = "1-64 characters from A-Z a-z 0-9 . _ + -, starting with a letter or digit"
#: No coordinate, length or weight of a model may exceed this in magnitude (SI units): larger
#: values overflow the kernels' squares and products into inf/NaN.
MAX_MAGNITUDE = 1e6
#: A workspace grid may have at most this many steps along one coordinate (beyond it no grid is
#: usable and the sample counts overflow).
MAX_GRID_STEPS = 1e9
#: Provenance fields of ``Manipulator.design``.
DESIGN_FIELDS = ("family", "lambda", "l0", "variables", "constraints")
#: Fields of one design variable of ``[design.variables]`` and of ``[design.constraints]``.
DESIGN_VARIABLE_FIELDS = ("default", "lower", "upper", "scale", "offset", "rotate", "description")
#: Fields of one rotation of a ``rotate`` design variable.
DESIGN_ROTATE_FIELDS = ("axis", "paths")
DESIGN_CONSTRAINTS = ("min_reachable", "max_travel", "max_lfni")
#: Two axes of one joint closer to parallel than this (|sin| of their angle) are one axis.
PARALLEL_TOL = 1e-6


class ModelError(InputError):
    """A model field that breaks an invariant.

    ``field``: its path (``"theta"``, ``"workspace.step"``, ``"base"`` within a leg), ``detail``:
    the rule and the value given, ``owner``: who holds the field (``"leg 'chain 1'"``) or "".
    """

    def __init__(self, field: str, detail: str, owner: str = ""):
        self.field, self.detail, self.owner = field, detail, owner
        super().__init__(f"{owner}: {field}: {detail}" if owner else f"{field}: {detail}")

    def __reduce__(self):  # picklable across processes despite the custom signature
        return type(self), (self.field, self.detail, self.owner)


_PLAIN_KEY = re.compile(r"[A-Za-z0-9_.+-]{1,64}")


#: The largest actuator range a model file may state, per unit: a revolute actuator's angles [rad]
#: within one turn either way (a range in degrees, [-90, 90], is refused, not read as 90 rad), a
#: prismatic actuator's positions or lengths [m] within 100 m (a range in millimetres is refused).
PLAUSIBLE_RANGE = {"rad": (2 * np.pi, "radians within [-2 pi, 2 pi] (revolute actuator)", "degrees?"),
                   "m": (100.0, "metres within [-100, 100] (prismatic actuator)", "millimetres?")}


def implausible_range(rng, unit: str, given, field: str, where: str) -> None:
    """ModelError when the actuator range ``rng`` (2,) [unit] leaves :data:`PLAUSIBLE_RANGE`."""
    bound, expected, hint = PLAUSIBLE_RANGE[unit]
    if np.max(np.abs(rng)) > bound:
        raise ModelError(field, f"expected {expected}, got {show(given)}: {hint}", where)


def show(value, limit: int = 80) -> str:
    """A value as a model file writes it (true/false, quoted strings), cut to ``limit`` characters."""

    def text(v, depth: int = 0) -> str:
        if depth > 4 and isinstance(v, (list, tuple, np.ndarray, Mapping)):
            return "[...]" if not isinstance(v, Mapping) else "{...}"
        if isinstance(v, (bool, np.bool_)):
            return "true" if v else "false"
        if isinstance(v, str):
            return '"' + v.encode("unicode_escape").decode("ascii").replace('"', '\\"') + '"'
        if isinstance(v, np.ndarray):
            return f"<array of shape {v.shape}>" if v.ndim > 1 else text(v.tolist(), depth)
        if isinstance(v, (list, tuple)):
            return "[" + ", ".join(text(x, depth + 1) for x in v[:16]) + (", ...]" if len(v) > 16 else "]")
        if isinstance(v, Mapping):
            items = list(v.items())[:8]
            return "{" + ", ".join(f"{k if isinstance(k, str) and _PLAIN_KEY.fullmatch(k) else text(k, depth + 1)} = {text(x, depth + 1)}" for k, x in items) + "}"
        if isinstance(v, (float, np.floating)):
            return repr(float(v))
        if isinstance(v, (int, np.integer)):
            v = int(v)
            return str(v) if abs(v) < 10**30 else f"{'-' if v < 0 else ''}<an integer of about {int(v.bit_length() * 0.30103) + 1} digits>"
        return f"<{type(v).__name__}>" if v is not None else "nothing"

    s = text(value)
    return s if len(s) <= limit else s[: limit - 3] + "..."


def _is_number(x) -> bool:
    return isinstance(x, Real) and not isinstance(x, (bool, np.bool_))


def _is_numeric_tree(value, depth: int = 0) -> bool:
    """Numbers, or (at most 4 deep) lists of them; never a bool or a string."""
    if isinstance(value, np.ndarray):
        return value.dtype.kind in "iuf"
    if isinstance(value, (list, tuple)):
        return depth < 4 and all(_is_numeric_tree(v, depth + 1) for v in value)
    return _is_number(value)


def numbers(value, field: str, shape: tuple, expected: str, owner: str = "") -> np.ndarray:
    """``value`` as a finite float array of exactly ``shape``, else :class:`ModelError`.

    ``expected`` says the form in the user's terms (``"3 numbers [m]"``). Booleans, strings,
    None and ragged lists are refused; so are entries above :data:`MAX_MAGNITUDE`.
    """
    def bad():
        return ModelError(field, f"expected {expected}, got {show(value)}", owner)

    if not _is_numeric_tree(value):
        raise bad()
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise bad() from None
    if arr.shape != tuple(shape):
        raise bad()
    if not np.isfinite(arr).all():
        raise ModelError(field, f"expected {expected}, all finite, got {show(value)}", owner)
    if (np.abs(arr) > MAX_MAGNITUDE).any():
        raise ModelError(field, f"expected {expected} of magnitude <= {MAX_MAGNITUDE:g}, got {show(value)}", owner)
    return arr


def number(value, field: str, expected: str, owner: str = "") -> float:
    """One finite real number (not a bool or a string)."""
    return float(numbers(value, field, (), expected, owner))


def text(value, field: str, owner: str = "", *, empty: bool = True, one_line: bool = False) -> str:
    """A string (never coerced from a number); ``one_line`` refuses control characters."""
    if not isinstance(value, str):
        raise ModelError(field, f"expected a string, got {show(value)}", owner)
    if not empty and not value.strip():
        raise ModelError(field, "expected a non-empty string", owner)
    if one_line and any(ord(c) < 32 or ord(c) == 127 for c in value):
        raise ModelError(field, f"expected one line of text without control characters, got {show(value)}", owner)
    return value


def safe_name(value, field: str, owner: str = "") -> str:
    """A name that can go into a file name: :data:`NAME_PATTERN` (no path separators, no '..' start)."""
    if not isinstance(value, str) or not NAME_PATTERN.fullmatch(value):
        raise ModelError(field, f"expected a name of {NAME_RULE}, got {show(value)}", owner)
    return value


def _frozen(a) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class JointAxis:
    """A passive joint axis direction: fixed in the base frame or carried by the platform.

    ``frame="base"``: the direction is ``vector`` in the base frame at every pose.
    ``frame="platform"``: the direction is ``R @ vector`` (a platform-frame axis such as v).
    ``vector`` (3,) is stored as a unit vector (a vector within a few ulp of unit length is
    kept as given, so that writing and reading a model returns the same bits).
    """

    frame: str
    vector: np.ndarray

    def __post_init__(self):
        if not isinstance(self.frame, str) or self.frame not in AXIS_FRAMES:
            raise ModelError("frame", f"expected one of {list(AXIS_FRAMES)}, got {show(self.frame)}")
        v = numbers(self.vector, "vector", (3,), "3 numbers (a direction)")
        norm = float(np.linalg.norm(v))
        if not norm > 1e-12:
            raise ModelError("vector", f"expected a non-zero direction, got {show(self.vector)}")
        if abs(norm - 1.0) > 4 * np.finfo(float).eps:
            v = v / norm
        object.__setattr__(self, "vector", _frozen(v))


_XYZ = (
    JointAxis("base", [1, 0, 0]),
    JointAxis("base", [0, 1, 0]),
    JointAxis("base", [0, 0, 1]),
)


def _joint_axes(axes, side: str, letter: str, owner: str) -> tuple[JointAxis, ...]:
    """The axes of one passive joint: none (unknown) or exactly JOINT_AXES[letter] of them."""
    if isinstance(axes, JointAxis) or not isinstance(axes, (list, tuple)) or not all(
        isinstance(a, JointAxis) for a in axes
    ):
        raise ModelError(side, f"expected a list of JointAxis, got {show(axes)}", owner)
    axes = tuple(axes)
    if not axes and letter == "S":
        axes = _XYZ
    if axes and len(axes) != JOINT_AXES[letter]:
        raise ModelError(side, f"a {letter} joint has {JOINT_AXES[letter]} axis(es), got {len(axes)}", owner)
    for k in range(len(axes)):
        for j in range(k):
            a, b = axes[j], axes[k]
            if a.frame == b.frame and 1.0 - abs(float(a.vector @ b.vector)) < 0.5 * PARALLEL_TOL**2:  # |sin| < tol
                raise ModelError(
                    side, f"axes {j + 1} and {k + 1} of the {letter} joint are parallel ({show(a.vector)})", owner
                )
    return axes


@dataclass(frozen=True, eq=False)
class Leg:
    """One chain B_i - A_i with a prismatic actuator between two passive joints.

    Attributes
    ----------
    name : str, one line, unique within a model.
    joints : str, three letters read from the base to the platform, e.g. "RPU", "UPU",
        "UPS": base joint (R/U/S), the actuated P, platform joint (R/U/S).
    base_point : (3,) [m] B_i in the base frame.
    platform_point : (3,) [m] A_i in the platform frame (a_i = R A_i, Eq. 7).
    stroke : (2,) [m] actuator length limits [q_min, q_max], 0 < q_min < q_max.
    base_axes, platform_axes : JointAxis tuples, one per joint axis (1 for R, 2 for U,
        3 for S; S defaults to the base x, y, z), or empty when unknown. Used by the screw
        mobility check only. Two axes of one joint in one frame must not be parallel.
    label : str or None, the name a publication gives the chain (e.g. "UPR"); "" means None.
    base_cone_max, platform_cone_max : float or None [rad], in (0, pi]; passive-joint limits:
        the largest angle between the leg axis w_i and the base z axis (at B_i), resp. the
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
        text(self.name, "name", empty=False, one_line=True)
        where = f"leg {self.name!r}"
        if not isinstance(self.joints, str) or not (
            len(self.joints) == 3 and self.joints[1].upper() == "P"
            and self.joints[0].upper() in JOINT_AXES and self.joints[2].upper() in JOINT_AXES
        ):
            raise ModelError(
                "joints",
                "expected three letters base-P-platform with R, U or S at the ends "
                f"(e.g. 'RPU', 'UPU', 'UPS'), got {show(self.joints)}",
                where,
            )
        j = self.joints.upper()
        object.__setattr__(self, "joints", j)
        object.__setattr__(self, "base_point", _frozen(numbers(self.base_point, "base", (3,), "3 numbers [m]", where)))
        object.__setattr__(
            self, "platform_point", _frozen(numbers(self.platform_point, "platform", (3,), "3 numbers [m]", where))
        )
        stroke = numbers(self.stroke, "stroke", (2,), "[lo, hi] with 0 < lo < hi [m]", where)
        if not 0 < stroke[0] < stroke[1]:
            raise ModelError("stroke", f"expected [lo, hi] with 0 < lo < hi [m], got {show(stroke)}", where)
        implausible_range(stroke, "m", self.stroke, "stroke", where)
        object.__setattr__(self, "stroke", _frozen(stroke))
        for side, letter in (("base_axes", j[0]), ("platform_axes", j[2])):
            object.__setattr__(self, side, _joint_axes(getattr(self, side), side, letter, where))
        if self.label is not None:
            label = text(self.label, "label", where, one_line=True)
            object.__setattr__(self, "label", label or None)
        for lim in ("base_cone_max", "platform_cone_max"):
            value = getattr(self, lim)
            if value is not None:
                angle = number(value, lim, "an angle in (0, pi] [rad]", where)
                if not 0 < angle <= np.pi:
                    raise ModelError(lim, f"expected an angle in (0, pi] [rad], got {show(value)}", where)
                object.__setattr__(self, lim, angle)

    @property
    def has_axes(self) -> bool:
        """Whether every passive joint axis is given (needed by the screw check)."""
        return bool(self.base_axes) and bool(self.platform_axes)

    def to_chain(self, home_R, home_r) -> Chain:
        """The equivalent joint chain (base joint, P along B A, platform joint) with the platform at
        (home_R, home_r) as its reference configuration; the P coordinate's value is the length q [m].

        InputError when the joint axes are not given (they are needed to write the chain).
        """
        if not self.has_axes:
            raise InputError(f"leg {self.name!r}: base_axes and platform_axes are needed to write it as a chain")
        home_R, home_r = np.asarray(home_R, float), np.asarray(home_r, float)
        at_ref = lambda axes: tuple(ax.vector if ax.frame == "base" else home_R @ ax.vector for ax in axes)  # noqa: E731
        try:
            return _cf.distance_leg(
                self.name, self.joints[0], self.base_point, at_ref(self.base_axes), self.joints[2], self.platform_point,
                at_ref(self.platform_axes), home_R, home_r,
            )
        except InputError:  # a spherical base joint: no closed form, the general Newton solves it
            a0 = home_r + home_R @ self.platform_point
            L0 = float(np.linalg.norm(a0 - self.base_point))
            group = lambda letter, point, axes: (  # noqa: E731
                Revolute(point, axes[0]) if letter == "R" else Universal(point, axes) if letter == "U" else Spherical(point, axes)
            )
            first = group(self.joints[0], self.base_point, at_ref(self.base_axes))
            last = group(self.joints[2], a0, at_ref(self.platform_axes))
            hv = np.zeros(first.n_coords + 1 + last.n_coords)
            hv[first.n_coords] = L0
            return Chain((first, Prismatic((a0 - self.base_point) / L0), last), home_R, home_r, name=self.name,
                         actuated=first.n_coords, home_values=hv)

    @property
    def actuator_unit(self) -> str:
        """The actuator's unit: a distance leg's actuator is a length [m]."""
        return "m"


#: The joint letters of a chain leg's joints (rigid links are "rigid").
CHAIN_JOINT_TYPES = ("R", "P", "U", "S", "C", "rigid")


def _coordinate_joints(chain: Chain) -> list[int]:
    """0-based joint index of every coordinate of ``chain``."""
    return [j for j, joint in enumerate(chain.joints) for _ in range(joint.n_coords)]


@dataclass(frozen=True, eq=False)
class ChainLeg:
    """A leg written as a chain of joints from the base to the platform (issue #10).

    Attributes
    ----------
    name : str, one line, unique within a model.
    chain : :class:`redkin.chains.Chain`, joints at the reference configuration (the platform at the
        model's reference pose), ``actuated`` the coordinate of its actuated joint (a P or an R), or
        None for a passive leg that only constrains the platform. A closed-form IK is attached
        when the joints form a leg class that has one (:func:`redkin.chains.with_closed_form`).
    range : (2,) [m for a P actuator, rad for an R actuator] actuator range [lo, hi], lo < hi; None
        for a passive leg.
    limits : (k, 2) [m or rad] or None, limits [lo, hi] of every joint value (the actuated one
        included; +-inf where a coordinate has none).
    mode : str or None, the working mode's name (e.g. "elbow up"); the branch itself is the one
        through the reference configuration, and IK stays on it.
    label : str or None, the name a publication gives the chain.
    """

    name: str
    chain: Chain
    range: np.ndarray | None = None
    limits: np.ndarray | None = None
    mode: str | None = None
    label: str | None = None

    def __post_init__(self):
        text(self.name, "name", empty=False, one_line=True)
        where = f"leg {self.name!r}"
        if not isinstance(self.chain, Chain):
            raise ModelError("joints", f"expected a joint chain (redkin.chains.Chain), got {show(self.chain)}", where)
        chain = _cf.with_closed_form(self.chain)
        object.__setattr__(self, "chain", chain)
        if not [j for j in chain.joints if j.n_coords]:
            raise ModelError("joints", "expected at least one joint with a coordinate between the base and the platform", where)
        k = chain.n_coords
        if chain.actuated is None:
            if self.range is not None:
                raise ModelError("range", f"a passive leg (no actuated joint) has no actuator range, got {show(self.range)}", where)
        else:
            joint = chain.joints[_coordinate_joints(chain)[chain.actuated]]
            if joint.letter not in ("P", "R"):
                raise ModelError(
                    f"joints[{_coordinate_joints(chain)[chain.actuated] + 1}].actuated",
                    f"the actuated joint must be a P or an R, got a {joint.letter}", where,
                )
            unit = self.actuator_unit
            rng = numbers(self.range, "range", (2,), f"[lo, hi] with lo < hi [{unit}]", where)
            if not rng[0] < rng[1]:
                raise ModelError("range", f"expected [lo, hi] with lo < hi [{unit}], got {show(rng)}", where)
            implausible_range(rng, unit, self.range, "range", where)
            # A slider's value is a position on its axis (any sign); the P of a distance leg is the
            # distance of the joint centres (q = |r + R A - B|), a length: 0 < lo.
            cf = chain.closed_form
            if isinstance(cf, _cf.DistanceIK) and chain.actuated == len(cf.base_axes) and not rng[0] > 0:
                raise ModelError("range", f"the actuated P of this {chain.letters} leg is the distance of its joint centres: "
                                 f"expected [lo, hi] with 0 < lo < hi [m], got {show(rng)}", where)
            object.__setattr__(self, "range", _frozen(rng))
        if self.limits is not None:
            lim = np.array(self.limits, dtype=float) if _is_numeric_tree(self.limits) else None
            if lim is None or lim.shape != (k, 2) or np.isnan(lim).any() or not (lim[:, 0] <= lim[:, 1]).all():
                raise ModelError("limits", f"expected {k} pairs [lo, hi] with lo <= hi (one per joint coordinate), got {show(self.limits)}", where)
            object.__setattr__(self, "limits", _frozen(lim))
        for key in ("mode", "label"):
            value = getattr(self, key)
            if value is not None:
                object.__setattr__(self, key, text(value, key, where, one_line=True) or None)

    @property
    def actuated(self) -> bool:
        """Whether the leg has an actuator (False: a passive, constraining leg)."""
        return self.chain.actuated is not None

    @property
    def actuator_kind(self) -> str | None:
        """'P' or 'R' (None for a passive leg)."""
        return None if self.chain.actuated is None else self.chain.primitives[self.chain.actuated].letter

    @property
    def actuator_unit(self) -> str | None:
        """'m' for a P actuator, 'rad' for an R actuator (None for a passive leg)."""
        return {"P": "m", "R": "rad", None: None}[self.actuator_kind]

    @property
    def joints(self) -> str:
        """The chain as a publication writes it (e.g. 'PRS', 'UPS')."""
        return self.chain.letters

    @property
    def constrains(self) -> bool:
        """Whether the leg, its actuator free, constrains the platform (fewer than 6 coordinates)."""
        return self.chain.n_coords < 6

    def distance_form(self, axis_frames) -> "Leg | None":
        """The equivalent distance :class:`Leg` (the accelerator) when this is an X-P-Y leg actuated by its P
        along the line of the joint centres with a range 0 < lo < hi and no joint limits, else None.

        axis_frames : the frame ('base' or 'platform') of each passive axis, base then platform joint, or
        None when some axis is carried by neither (then the Leg has no axes: no screw check by the Leg).
        """
        cf = self.chain.closed_form
        if not isinstance(cf, _cf.DistanceIK) or self.limits is not None or self.range is None:
            return None
        jb = len(cf.base_axes)
        letters = [j.letter for j in self.chain.joints if j.n_coords]
        if self.chain.actuated != jb or not 0 < self.range[0] < self.range[1] or len(letters) != 3:
            return None
        axes = {"base_axes": (), "platform_axes": ()}
        if axis_frames is not None:
            R0 = self.chain.home_R
            vec = lambda a, f: a if f == "base" else R0.T @ a  # noqa: E731
            axes["base_axes"] = tuple(JointAxis(f, vec(a, f)) for a, f in zip(cf.base_axes, axis_frames[:jb]))
            axes["platform_axes"] = tuple(JointAxis(f, vec(a, f)) for a, f in zip(cf.platform_axes, axis_frames[jb:]))
        return Leg(self.name, "".join(letters), cf.base_point, cf.platform_point, self.range, label=self.label, **axes)


@dataclass(frozen=True, eq=False)
class WorkspaceSettings:
    """Study settings of the reachable-space grid (Sec. 2.3, 3.1; conventions.md).

    lower, upper : (n,) pose box in pose units [m or rad], lower <= upper.
    step : (n,) grid step Delta > 0.
    window : (n,) size of the sliding window V_work (0.1 m x 0.1 rad x 0.1 rad, Eq. 31), >= 0
        and no larger than the box.

    That the steps divide the box and the window (the grid rule) is checked by
    :class:`redkin.analysis.workspace.PoseGrid`, which the model file loader builds from these settings.
    """

    lower: np.ndarray
    upper: np.ndarray
    step: np.ndarray
    window: np.ndarray

    def __post_init__(self):
        first = self.lower if isinstance(self.lower, (list, tuple, np.ndarray)) else ()
        n = len(first)
        if n == 0:
            raise ModelError("workspace.lower", f"expected a list of n pose coordinates, got {show(self.lower)}")
        for name in ("lower", "upper", "step", "window"):
            arr = numbers(getattr(self, name), f"workspace.{name}", (n,), f"{n} numbers (one per pose coordinate)")
            object.__setattr__(self, name, _frozen(arr))
        if not (self.step > 0).all():
            raise ModelError("workspace.step", f"expected every step > 0, got {show(self.step)}")
        with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
            counts = (self.upper - self.lower) / self.step
        if (counts > MAX_GRID_STEPS).any():
            k = int(np.argmax(counts > MAX_GRID_STEPS))
            raise ModelError(
                "workspace.step", f"step {float(self.step[k])!r} makes more than {MAX_GRID_STEPS:g} samples along "
                f"coordinate {k + 1} of the box [{float(self.lower[k])!r}, {float(self.upper[k])!r}]"
            )
        if (self.lower > self.upper).any():
            k = int(np.argmax(self.lower > self.upper))
            raise ModelError(
                "workspace", f"lower > upper for coordinate {k + 1} ({float(self.lower[k])!r} > {float(self.upper[k])!r})"
            )
        span = self.upper - self.lower
        if (self.window < 0).any() or (self.window > span + 1e-9 * np.maximum(1.0, span)).any():
            raise ModelError(
                "workspace.window",
                f"expected sizes in [0, upper - lower] = [0, {show(span)}], got {show(self.window)}",
            )


#: Named trajectory generators a model file may use in [trajectories] (see redkin.analysis.simulation.GENERATORS).
TRAJECTORY_GENERATORS = {"paper-eq33": ("z", "beta", "gamma")}  # name -> the coordinates it moves
#: Interpolations of waypoint trajectories, in the model's own coordinates.
TRAJECTORY_INTERPOLATIONS = ("linear", "cubic")
TRAJECTORY_KEYS = ("description", "generator", "window", "duration", "t", "poses", "interpolation", "samples")
MAX_TRAJECTORY_SAMPLES = 1_000_000


@dataclass(frozen=True, eq=False)
class TrajectorySpec:
    """One named trajectory of a model ([trajectories.NAME]), validated against the model.

    Either a generator: ``generator`` (a name of :data:`TRAJECTORY_GENERATORS`, e.g. "paper-eq33",
    Eq. 33), ``window`` (a name of the model's [windows]; None: the caller gives the window) and
    ``duration`` [s]; or waypoints: ``t`` (K,) [s] strictly increasing, K >= 2, ``poses`` (K, n) in
    the model's coordinates and ``interpolation`` ("linear": piecewise linear in every coordinate;
    "cubic": the natural cubic spline through the waypoints, C2). ``samples`` (>= 2) uniform time
    samples on [t_0, t_K] (or [0, duration]); ``outside`` counts waypoints outside the workspace
    box (flagged, not refused).
    """

    name: str
    generator: str | None = None
    window: str | None = None
    duration: float | None = None
    t: np.ndarray | None = None
    poses: np.ndarray | None = None
    interpolation: str = "linear"
    samples: int = 401
    description: str = ""
    outside: int = 0

    def to_dict(self) -> dict:
        """The [trajectories.NAME] table (inverse of :func:`trajectory_spec`)."""
        doc: dict = {}
        if self.description:
            doc["description"] = self.description
        if self.generator is not None:
            doc["generator"] = self.generator
            if self.window is not None:
                doc["window"] = self.window
            doc["duration"] = float(self.duration)
        else:
            doc.update(interpolation=self.interpolation, t=self.t.tolist(), poses=self.poses.tolist())
        doc["samples"] = int(self.samples)
        return doc


def trajectory_spec(name: str, value, par: PoseParameterisation, windows: Mapping, workspace=None) -> TrajectorySpec:
    """A [trajectories.NAME] table (or a TrajectorySpec) checked against the model's coordinates
    ``par``, its ``windows`` and its ``workspace`` box; ModelError naming trajectories.NAME.FIELD."""
    at = f"trajectories.{name}"
    safe_name(name, "trajectories")
    if isinstance(value, TrajectorySpec):
        value = value.to_dict()
    doc = _mapping(value, at)
    extra = sorted(set(doc) - set(TRAJECTORY_KEYS), key=str)
    if extra:
        raise ModelError(at, f"unknown field(s) {extra}; allowed: {list(TRAJECTORY_KEYS)}")
    description = text(doc.get("description", ""), f"{at}.description", one_line=True)
    try:  # a count, as everywhere (validate.count: 3.0 and "3" are refused)
        samples = validate.count(doc.get("samples", 401), f"{at}.samples", 2, MAX_TRAJECTORY_SAMPLES)
    except InputError as exc:
        raise ModelError(f"{at}.samples", str(exc).removeprefix(f"{at}.samples: ")) from None
    if "generator" in doc:
        for k in ("t", "poses", "interpolation"):
            if k in doc:
                raise ModelError(f"{at}.{k}", "give either generator (with window, duration) or waypoints (t, poses, interpolation), not both")
        gen = doc["generator"]
        if gen not in TRAJECTORY_GENERATORS:
            raise ModelError(f"{at}.generator", f"unknown generator {show(gen)}; expected one of {sorted(TRAJECTORY_GENERATORS)}")
        if tuple(par.coordinates) != TRAJECTORY_GENERATORS[gen]:
            raise ModelError(f"{at}.generator", f"{gen} is a ({', '.join(TRAJECTORY_GENERATORS[gen])}) trajectory; this model's "
                             f"coordinates are ({', '.join(par.coordinates)})")
        window = doc.get("window")
        if window is not None and (not isinstance(window, str) or window not in windows):
            raise ModelError(f"{at}.window", f"expected the name of one of the model's windows {sorted(windows)}, got {show(window)}")
        duration = number(doc.get("duration", 4.0), f"{at}.duration", "a positive time [s]")
        if not duration > 0:
            raise ModelError(f"{at}.duration", f"expected a positive time [s], got {show(doc.get('duration'))}")
        return TrajectorySpec(name, gen, window, duration, samples=samples, description=description)
    for k in ("window", "duration"):
        if k in doc:
            raise ModelError(f"{at}.{k}", "only a generator takes a window or a duration; waypoints give t and poses")
    for k in ("t", "poses"):
        if k not in doc:
            raise ModelError(at, f"expected generator = NAME or waypoints t = [...] and poses = [[...], ...]; {k} is missing")
    raw_t = doc["t"]
    size = len(raw_t) if isinstance(raw_t, (list, tuple, np.ndarray)) else -1
    t = numbers(raw_t, f"{at}.t", (max(size, 2),), "a list of at least 2 times [s]")
    if not (np.diff(t) > 0).all():
        k = int(np.argmax(~(np.diff(t) > 0)))
        raise ModelError(f"{at}.t", f"expected strictly increasing times [s], got t[{k + 1}] = {float(t[k])!r} then t[{k + 2}] = {float(t[k + 1])!r} (counted from 1)")
    n = par.n
    poses = numbers(doc["poses"], f"{at}.poses", (t.size, n), f"{t.size} poses (one per time) of {n} numbers ({par.describe()})")
    interpolation = doc.get("interpolation", "linear")
    if interpolation not in TRAJECTORY_INTERPOLATIONS:
        raise ModelError(f"{at}.interpolation", f"expected one of {list(TRAJECTORY_INTERPOLATIONS)}, got {show(interpolation)}")
    outside = 0
    if workspace is not None:
        tol = 1e-9 * np.maximum(1.0, np.abs(workspace.upper - workspace.lower))
        outside = int(np.count_nonzero(((poses < workspace.lower - tol) | (poses > workspace.upper + tol)).any(axis=1)))
    return TrajectorySpec(name, t=_frozen(t), poses=_frozen(poses), interpolation=interpolation, samples=samples,
                          description=description, outside=outside)


def _mapping(value, field: str) -> dict:
    if not isinstance(value, Mapping):
        raise ModelError(field, f"expected a table of name = value, got {show(value)}")
    return dict(value)


def _design(value) -> dict:
    """Provenance: family (str), lambda (positive ratios), l0 (positive length [m])."""
    design = _mapping(value, "design")
    extra = sorted(set(design) - set(DESIGN_FIELDS), key=str)
    if extra:
        raise ModelError("design", f"unknown field(s) {extra}; allowed: {list(DESIGN_FIELDS)}")
    out = {}
    if "family" in design:
        out["family"] = text(design["family"], "design.family", empty=False, one_line=True)
    if "lambda" in design:
        lam = design["lambda"]
        size = len(lam) if isinstance(lam, (list, tuple, np.ndarray)) else -1
        arr = numbers(lam, "design.lambda", (max(size, 1),), "a list of positive ratios [-]")
        if not (arr > 0).all():
            raise ModelError("design.lambda", f"expected a list of positive ratios [-], got {show(lam)}")
        out["lambda"] = tuple(arr.tolist())
    if "l0" in design:
        l0 = number(design["l0"], "design.l0", "a positive length [m]")
        if not l0 > 0:
            raise ModelError("design.l0", f"expected a positive length [m], got {show(design['l0'])}")
        out["l0"] = l0
    if "variables" in design:
        out["variables"] = _design_variables(design["variables"])
    if "constraints" in design:
        out["constraints"] = _design_constraints(design["constraints"])
    return out


def _design_variables(value) -> dict:
    """[design.variables]: name -> {default, lower, upper, scale = [paths], offset = [paths],
    rotate = {axis, paths}} (issue #11).

    A variable x scales (value * x / default) or moves (value + x - default) the model-file numbers
    its paths name (``legs[1].joints[2].point[1]``, ``legs[*].platform``; legs and components from 1),
    or rotates the 3-vectors they name about an axis through the origin by (x - default) [rad]
    (:func:`_design_rotations`).
    """
    table = _mapping(value, "design.variables")
    if not table:
        raise ModelError("design.variables", "expected at least one variable")
    out = {}
    for name, var in table.items():
        where = f"design.variables.{name}"
        safe_name(name, where)
        var = _mapping(var, where)
        extra = sorted(set(var) - set(DESIGN_VARIABLE_FIELDS), key=str)
        if extra:
            raise ModelError(where, f"unknown field(s) {extra}; allowed: {list(DESIGN_VARIABLE_FIELDS)}")
        missing = [k for k in ("default", "lower", "upper") if k not in var]
        if missing:
            raise ModelError(where, f"missing field(s) {missing}")
        d, lo, hi = (number(var[k], f"{where}.{k}", "a number") for k in ("default", "lower", "upper"))
        if not lo <= d <= hi or not lo < hi:
            raise ModelError(where, f"expected lower < upper and lower <= default <= upper, got {lo}, {d}, {hi}")
        entry = {"default": d, "lower": lo, "upper": hi}
        for kind in ("scale", "offset"):
            paths = var.get(kind, [])
            if not isinstance(paths, (list, tuple)) or not all(isinstance(x, str) and x for x in paths):
                raise ModelError(f"{where}.{kind}", f"expected a list of paths such as \"legs[1].platform[2]\", got {show(paths)}")
            if paths:
                entry[kind] = tuple(paths)
        if "rotate" in var:
            entry["rotate"] = _design_rotations(var["rotate"], f"{where}.rotate")
        if not entry.get("scale") and not entry.get("offset") and not entry.get("rotate"):
            raise ModelError(where, "expected scale = [paths] or offset = [paths], or rotate = {axis = [x, y, z], paths = [...]}: "
                             "the numbers the variable changes")
        if entry.get("scale") and d == 0:
            raise ModelError(f"{where}.default", "a variable that scales needs a non-zero default")
        if "description" in var:
            entry["description"] = text(var["description"], f"{where}.description", one_line=True)
        out[name] = entry
    return out


def _design_rotations(value, where: str) -> tuple:
    """``rotate`` of a design variable: one table {axis = [x, y, z], paths = [...]} or a list of them ->
    a tuple of {"axis": (3,) unit direction, "paths": (...)}; each rotates the 3-vectors its paths name
    (points [m], directions) about ``axis`` through the origin by (x - default) [rad], right-handed."""
    tables = [value] if isinstance(value, Mapping) else value
    hint = "a table {axis = [x, y, z], paths = [\"legs[1].joints[1].point\", ...]} or a list of such tables"
    if not isinstance(tables, (list, tuple)) or not tables or not all(isinstance(t, Mapping) for t in tables):
        raise ModelError(where, f"expected {hint}, got {show(value)}")
    out = []
    for k, table in enumerate(tables, start=1):
        at = where if isinstance(value, Mapping) else f"{where}[{k}]"
        extra = sorted(set(table) - set(DESIGN_ROTATE_FIELDS), key=str)
        if extra:
            raise ModelError(at, f"unknown field(s) {extra}; allowed: {list(DESIGN_ROTATE_FIELDS)}")
        missing = [f for f in DESIGN_ROTATE_FIELDS if f not in table]
        if missing:
            raise ModelError(at, f"missing field(s) {missing}; expected {hint}")
        axis = numbers(table["axis"], f"{at}.axis", (3,), "3 numbers (a direction)")
        norm = float(np.linalg.norm(axis))
        if not norm > 0:
            raise ModelError(f"{at}.axis", f"expected a non-zero direction, got {show(table['axis'])}")
        paths = table["paths"]
        if not isinstance(paths, (list, tuple)) or not paths or not all(isinstance(x, str) and x for x in paths):
            raise ModelError(f"{at}.paths", f"expected a non-empty list of paths to 3-vectors such as "
                             f"\"legs[1].joints[1].point\", got {show(paths)}")
        out.append({"axis": tuple((axis / norm).tolist()), "paths": tuple(paths)})
    return tuple(out)


def _design_constraints(value) -> dict:
    """[design.constraints]: min_reachable (fraction of the workspace box in (0, 1]), max_travel
    (the largest actuator travel over the reachable samples, m or rad, > 0) and max_lfni (the largest
    LFNI at a reachable sample: a distance to singularity, where LFNI grows without bound)."""
    table = _mapping(value, "design.constraints")
    extra = sorted(set(table) - set(DESIGN_CONSTRAINTS), key=str)
    if extra:
        raise ModelError("design.constraints", f"unknown field(s) {extra}; allowed: {list(DESIGN_CONSTRAINTS)}")
    out = {}
    if "min_reachable" in table:
        f = number(table["min_reachable"], "design.constraints.min_reachable", "a fraction in (0, 1]")
        if not 0 < f <= 1:
            raise ModelError("design.constraints.min_reachable", f"expected a fraction in (0, 1], got {f}")
        out["min_reachable"] = f
    if "max_travel" in table:
        t = number(table["max_travel"], "design.constraints.max_travel", "a positive travel (m or rad)")
        if not t > 0:
            raise ModelError("design.constraints.max_travel", f"expected a positive travel (m or rad), got {t}")
        out["max_travel"] = t
    if "max_lfni" in table:  # keeps the box away from singularity: LFNI grows without bound towards one
        e = number(table["max_lfni"], "design.constraints.max_lfni", "a positive LFNI bound [m per unit actuator error]")
        if not e > 0:
            raise ModelError("design.constraints.max_lfni", f"expected a positive LFNI bound, got {e}")
        out["max_lfni"] = e
    return out


@dataclass(frozen=True, eq=False)
class Manipulator:
    """A redundantly actuated parallel manipulator (immutable; every invariant checked here).

    Attributes
    ----------
    name : str, :data:`NAME_PATTERN` (it goes into output file names).
    legs : tuple[Leg | ChainLeg, ...], the m >= n actuated legs, numbered 1..m in reports, names
        distinct. A :class:`Leg` is a distance leg (the accelerator form); a :class:`ChainLeg` any chain
        with one actuated P or R.
    parameterisation : PoseParameterisation, p (..., n) -> r, R, J_r, J_w: an explicit named pattern
        (:data:`redkin.model.pose.PARAMETERISATIONS`) or the motion derived from the legs
        (:class:`redkin.model.pose.DerivedPose`).
    passive_legs : tuple[ChainLeg, ...], legs without an actuator; they only constrain the platform
        (not counted in m, no entry in q, J_b or theta).
    reference : (n,) pose at which the chain legs' joints are given (their reference configuration)
        for an explicit pattern; None for a derived motion (its own reference) or distance legs only.
    tool : (3,) [m] tool vector in the platform frame; TCP = r + R tool (Eq. 16).
    theta : (m,) diagonal of the joint-error weighting Theta (Eq. 23), positive, dimensionless relative
        weights; 1 = iid errors. The unit is carried by the error bound (simulation.JointErrorModel:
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
    passive_legs: tuple = ()
    reference: np.ndarray | None = None
    trajectories: Mapping[str, object] = field(default_factory=dict)

    def __post_init__(self):
        safe_name(self.name, "name")
        if isinstance(self.legs, (Leg, ChainLeg)) or not isinstance(self.legs, (list, tuple)) or not self.legs or not all(
            isinstance(leg, (Leg, ChainLeg)) for leg in self.legs
        ):
            raise ModelError("legs", f"expected a non-empty list of Leg or ChainLeg, got {show(self.legs)}")
        for i, leg in enumerate(self.legs, start=1):
            if isinstance(leg, ChainLeg) and not leg.actuated:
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
        n, m = self.parameterisation.n, len(legs)
        if m < n:
            raise ModelError("legs", f"{m} legs cannot drive {validate.a_or_an(f'{n}-DOF')} platform (need m >= n)")
        seen: dict[str, int] = {}
        for i, leg in enumerate(legs + self.passive_legs, start=1):
            if leg.name in seen:
                raise ModelError(f"legs[{i}].name", f"{leg.name!r} is already the name of legs[{seen[leg.name]}]")
            seen[leg.name] = i
        object.__setattr__(self, "tool", _frozen(numbers(self.tool, "tool", (3,), "3 numbers [m]")))
        if self.theta is None:
            theta = np.ones(m)
        else:
            theta = numbers(self.theta, "theta", (m,), f"{m} positive weights (one per leg)")
            if not (theta > 0).all():
                raise ModelError("theta", f"expected {m} positive weights (one per leg), got {show(self.theta)}")
        object.__setattr__(self, "theta", _frozen(theta))
        ws = self.workspace
        if ws is not None:
            if not isinstance(ws, WorkspaceSettings):
                raise ModelError("workspace", f"expected WorkspaceSettings or None, got {show(ws)}")
            if len(ws.lower) != n:
                raise ModelError(
                    "workspace", f"expected {n} coordinates per entry ({self.parameterisation.describe()}), "
                    f"got {len(ws.lower)}"
                )
        pose_form = f"{n} numbers ({self.parameterisation.describe()})"
        poses = {}
        for key, value in _mapping(self.poses, "poses").items():
            safe_name(key, "poses")
            poses[key] = _frozen(numbers(value, f"poses.{key}", (n,), pose_form))
        object.__setattr__(self, "poses", MappingProxyType(poses))
        windows = {}
        for key, value in _mapping(self.windows, "windows").items():
            safe_name(key, "windows")
            if not isinstance(value, (list, tuple, np.ndarray)) or len(value) != 2:
                raise ModelError(f"windows.{key}", f"expected (lower, upper) pose lists, got {show(value)}")
            lo = _frozen(numbers(value[0], f"windows.{key}.lower", (n,), pose_form))
            hi = _frozen(numbers(value[1], f"windows.{key}.upper", (n,), pose_form))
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
                        for key, value in _mapping(self.trajectories, "trajectories").items()}
        object.__setattr__(self, "trajectories", MappingProxyType(trajectories))
        object.__setattr__(self, "description", text(self.description, "description"))
        object.__setattr__(self, "source", text(self.source, "source"))
        object.__setattr__(self, "design", MappingProxyType(_design(self.design)))
        _general_checks(self)
        kernels = self.kernel_legs
        nan3 = np.full(3, np.nan)
        # Stacked leg data used by every kernel (read-only); NaN rows for chain legs without a distance form.
        object.__setattr__(self, "base_points", _frozen([k.base_point if isinstance(k, Leg) else nan3 for k in kernels]))
        object.__setattr__(self, "platform_points", _frozen([k.platform_point if isinstance(k, Leg) else nan3 for k in kernels]))
        object.__setattr__(self, "strokes", _frozen([leg.stroke if isinstance(leg, Leg) else leg.range for leg in legs]))

    base_points: np.ndarray = field(init=False, repr=False)  # (m, 3) [m] B_i
    platform_points: np.ndarray = field(init=False, repr=False)  # (m, 3) [m] A_i, platform frame
    strokes: np.ndarray = field(init=False, repr=False)  # (m, 2) [m or rad] actuator ranges
    #: Per actuated leg, the form the kernels use: a Leg (distance accelerator) or the ChainLeg.
    kernel_legs: tuple = field(init=False, repr=False, default=())
    #: The platform's DOF by the screw check at the nominal pose (chains.platform_dof), or None when not run.
    dof: int | None = field(init=False, repr=False, default=None)

    @property
    def is_explicit_distance(self) -> bool:
        """True when today's kernels serve the model unchanged: an explicit pattern, distance legs only."""
        return (not isinstance(self.parameterisation, DerivedPose) and not self.passive_legs
                and all(isinstance(k, Leg) for k in self.kernel_legs))

    @property
    def actuator_units(self) -> tuple[str, ...]:
        """'m' or 'rad' per actuated leg (the unit of q_i, its stroke and its error; Theta weights are dimensionless)."""
        return tuple(leg.actuator_unit for leg in self.legs)

    @property
    def actuator_kinds(self) -> tuple[str, ...]:
        """'P' or 'R' per actuated leg."""
        return tuple("P" if isinstance(leg, Leg) else leg.actuator_kind for leg in self.legs)

    @property
    def motion_name(self) -> str:
        """The explicit pattern's name, or 'derived: <description> (<independent>)'."""
        par = self.parameterisation
        if isinstance(par, DerivedPose):
            return f"derived {par.description_name} ({', '.join(par.coordinates)})"
        return par.name

    def reference_frame(self) -> tuple[np.ndarray, np.ndarray]:
        """(R (3, 3), r (3,)) of the platform at the chains' reference configuration."""
        par = self.parameterisation
        if isinstance(par, DerivedPose):
            r, R, _, _ = par.motion.description.frames(par.motion.reference)
            return R, r
        chains = [leg.chain for leg in self.legs + self.passive_legs if isinstance(leg, ChainLeg)]
        if chains:
            return chains[0].home_R, chains[0].home_r
        r, R, _, _ = par.frames(self.reference if self.reference is not None else self.nominal_pose())
        return R, r

    def chains(self) -> tuple[Chain, ...]:
        """Every leg (actuated, then passive) as a joint chain at the reference configuration
        (distance legs converted by :meth:`Leg.to_chain`; InputError when one has no axes)."""
        R, r = self.reference_frame()
        return tuple(leg.to_chain(R, r) if isinstance(leg, Leg) else leg.chain for leg in self.legs + self.passive_legs)

    @property
    def m(self) -> int:
        """Number of actuated legs (passive legs are not counted)."""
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
        raise InputError(f"model {self.name!r}: no named pose and no workspace to start from")

    def __reduce__(self):  # picklable (the mapping fields are read-only proxies): rebuilt, hence re-checked
        from dataclasses import fields

        kw = {f.name: getattr(self, f.name) for f in fields(self) if f.init}
        for key in ("poses", "windows", "design", "trajectories"):
            kw[key] = dict(kw[key])
        return (_rebuild_manipulator, (kw,))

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


def _rebuild_manipulator(kw: dict) -> Manipulator:
    return Manipulator(**kw)


def axis_frames(leg: ChainLeg, par: PoseParameterisation, poses: np.ndarray):
    """The frame of each passive axis of an X-P-Y chain leg ('base' if it stays fixed, 'platform' if the
    platform carries it) found from the leg's IK at ``poses`` (k, n) on the motion; None if neither."""
    cf = leg.chain.closed_form
    r, R, _, _ = par.frames(poses)
    ok = np.isfinite(r).all(axis=-1)
    if not ok.any():
        return None
    r, R = r[ok], R[ok]
    ik = leg_ik(leg.chain, R, r)
    if not ik.success.all():
        return None
    _, _, J_s = leg.chain.forward_with_jacobian(ik.theta)
    jb = len(cf.base_axes)
    axes0 = list(cf.base_axes) + list(cf.platform_axes)
    columns = list(range(jb)) + list(range(jb + 1, jb + 1 + len(cf.platform_axes)))
    R0 = leg.chain.home_R
    frames = []
    for a0, col in zip(axes0, columns):
        now = J_s[..., :3, col]
        if np.max(np.abs(now - a0)) < 1e-9:
            frames.append("base")
        elif np.max(np.abs(now - np.einsum("nij,j->ni", R, R0.T @ a0))) < 1e-9:
            frames.append("platform")
        else:
            return None
    return tuple(frames)


def _probe_poses(model) -> np.ndarray:
    """The nominal pose and two poses of the workspace box, (k, n): where axis frames are read."""
    p0 = np.asarray(model.nominal_pose(), float)
    out = [p0]
    if model.workspace is not None:
        ws = model.workspace
        out += [ws.lower + 0.3 * (ws.upper - ws.lower), ws.lower + 0.8 * (ws.upper - ws.lower)]
    return np.array(out)


def _general_checks(model: Manipulator) -> None:
    """Kernel forms of the legs and, for a model with chain legs, passive legs or a derived motion, the
    invariants at the nominal pose: the motion and every leg close there (the working mode has a
    solution), and the screw check (passive legs included) finds DOF = n."""
    par, legs, passive = model.parameterisation, model.legs, model.passive_legs
    derived = isinstance(par, DerivedPose)
    if not (derived or passive or any(isinstance(leg, ChainLeg) for leg in legs)):
        if model.reference is not None:  # distance legs written as chains at this pose (a model file's reference)
            ref = _frozen(numbers(model.reference, "reference", (model.n,), f"{model.n} numbers ({par.describe()})"))
            object.__setattr__(model, "reference", ref)
        object.__setattr__(model, "kernel_legs", legs)
        return
    n = model.n
    if derived:
        if not par.motion.chains and par.n < 6:
            raise ModelError("parameterisation", f"the derived motion has no constraining leg, so the platform has 6 DOF, "
                             f"not the {par.n} independent coordinates named")
        if model.reference is not None:
            raise ModelError("reference", "a derived motion states its reference in the motion, not here")
        R0, r0 = model.reference_frame()
    else:
        if model.reference is not None:
            ref = _frozen(numbers(model.reference, "reference", (n,), f"{n} numbers ({par.describe()})"))
            object.__setattr__(model, "reference", ref)
        chain_legs = [(i, leg) for i, leg in enumerate(legs + passive, start=1) if isinstance(leg, ChainLeg)]
        if chain_legs and model.reference is None:
            raise ModelError("reference", "expected the pose of the chain legs' reference configuration for an explicit pattern")
        r0, R0, _, _ = par.frames(model.reference) if model.reference is not None else par.frames(model.nominal_pose())
    for i, leg in enumerate(legs + passive, start=1):
        if isinstance(leg, ChainLeg) and (np.max(np.abs(leg.chain.home_R - R0)) > 1e-9 or np.max(np.abs(leg.chain.home_r - r0)) > 1e-9):
            raise ModelError(f"legs[{i}].joints", "the joints are not given at the model's reference configuration "
                             "(the chain's home frame differs from the reference pose)", f"leg {leg.name!r}")
    try:
        p0 = np.asarray(model.nominal_pose(), float)
    except InputError as exc:
        raise ModelError("poses", str(exc)) from None
    probes = _probe_poses(model)
    kernels = []
    for leg in legs:
        if isinstance(leg, ChainLeg) and not derived and isinstance(leg.chain.closed_form, _cf.DistanceIK):
            kernels.append(leg.distance_form(axis_frames(leg, par, probes)) or leg)
        elif isinstance(leg, ChainLeg) and derived and isinstance(leg.chain.closed_form, _cf.DistanceIK) and not leg.constrains:
            kernels.append(leg.distance_form(None) or leg)  # a UPS-like leg: q = |r + R A - B| whatever the motion
        else:
            kernels.append(leg)
    object.__setattr__(model, "kernel_legs", tuple(kernels))
    r, R, _, _ = par.frames(p0)
    if not (np.isfinite(r).all() and np.isfinite(R).all()):
        raise ModelError("poses", f"the motion has no solution at the nominal pose {p0.tolist()} on the branch "
                         "through its reference (a pose off the motion, or a constraint singularity)")
    for i, leg in enumerate(legs + passive, start=1):
        if isinstance(leg, ChainLeg):
            ik = leg_ik(leg.chain, R, r)
            if not bool(ik.success):
                raise ModelError(f"legs[{i}].mode", f"the working mode has no solution at the nominal pose {p0.tolist()} "
                                 f"(leg inverse kinematics: {ik.reason})", f"leg {leg.name!r}")
    try:
        chains = model.chains()
    except InputError:
        return  # a distance leg without axes: no screw check (as for such models before issue #10)
    dof = int(platform_dof(chains, R, r).dof)
    object.__setattr__(model, "dof", dof)
    if dof != n:
        kind = "over-constrained" if dof < n else "under-constrained"
        raise ModelError("legs", f"the screw check (passive legs included) at the nominal pose {p0.tolist()} finds "
                         f"DOF = {dof}, not n = {n}: the legs are {kind}")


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
        raise InputError(f"lambda: expected positive ratios [|a1|, |a2|, |b1|, |b2|] / l0 of shape (..., 4), got {lam.tolist()}")
    if not (_is_number(l0) and np.isfinite(l0) and l0 > 0):
        raise InputError(f"l0: expected a positive length [m], got {l0!r}")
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
    lam = validate.finite_array(lam, "lambda", 4, "(4,) [|a1|, |a2|, |b1|, |b2|] / l0")
    if lam.shape != (4,):
        raise InputError(f"lambda: expected shape (4,), got {lam.shape}")
    l0 = number(l0, "l0", "a positive length [m]")
    tool_length = number(tool_length, "tool_length", "a length [m]")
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
    ranges : one actuator range ``[lo, hi]`` [m or rad] per actuated chain, in order.
    limits, modes, labels : optional per-chain lists (None entries allowed).
    fields : the other :class:`Manipulator` fields (tool, theta, workspace, poses, windows, ...).
    """
    from ..chains import DerivedMotion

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
