"""The rest of the model library (issue #10) as chain builders, each with its source or marked illustrative.

Every builder returns a :class:`GalleryModel`: what :mod:`.examples` returns (the derived motion with
its named independent coordinates, and the legs, base to platform, at the reference configuration)
plus the study metadata of a model file: name, description, source, tool, nominal pose, workspace box,
step and GFNI window, and illustrative actuator strokes. :data:`GALLERY` maps name -> builder.

Machines (legs numbered from 1; every leg is written at the reference configuration, platform at
the nominal pose; base frame Z up; p in the order of ``motion.independent``, SI units, radians):

- ``4-RPR`` / ``3-RPR``: planar, p = (x, y, gamma), R = Rz(gamma); leg i a base revolute (axis Z)
  at B_i, an actuated prismatic joint along B_i A_i, a platform revolute (axis Z) at A_i;
  q_i = |r + R A_i - B_i| [m]. 3-RPR = 4-RPR without leg 4. Illustrative geometry.
- ``xy-3RR`` / ``xy-2RR``: the x-y machine with actuation redundancy of Kock and Schumacher (1998):
  three arms, each an actuated base revolute (axis Z) at B_i, a proximal link l1, a passive elbow,
  a distal link l2; the three distal links pinned at one end-effector point. The pin's shaft is
  carried by distal link 1 (the platform is that link: leg 1 is RR, legs 2 and 3 RRR with their
  last revolute on the pin), so p = (x, y) and the platform angle gamma is a dependent coordinate
  (the direction of distal link 1). xy-2RR (a five-bar) = xy-3RR without leg 3. Illustrative geometry.
- ``3-PRS``: the 3-PRS-UPS of docs/reference-machines.md without its UPS leg 4 (same motion, box, tool).
- ``6-UPS``, ``6-UPS+1``, ``6-UPS+2``: a Gough-Stewart platform with the joint layout of the
  Wolfram System Modeler StewartPlatform example, and with one / two extra UPS legs (illustrative
  placement); p = (x, y, z, alpha, beta, gamma), R = Rx Ry Rz, no constraining leg.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..errors import InputError
from .chain import Chain
from .closed_forms import distance_leg, planar_rr_leg
from .examples import prs_ups
from .joints import Revolute
from .motion import DerivedMotion, XYZRxRyRz

X, Y, Z = np.eye(3)
_NAME_CHARS = set("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789._+-")


def _circle(radius: float, degrees: float, z: float = 0.0) -> np.ndarray:
    """(3,) [m] the point at ``radius`` and polar angle ``degrees`` in the plane at height z."""
    phi = np.radians(degrees)
    return np.array([radius * np.cos(phi), radius * np.sin(phi), z])


@dataclass(frozen=True, eq=False)
class GalleryModel:
    """One library machine as chains plus the metadata of its model file.

    motion : DerivedMotion, the n named independent coordinates and the constraining legs.
    legs : tuple of Chain, every leg of the machine (actuated and passive), numbered from 1.
    tool : (3,) [m] tool vector in the platform frame (TCP = r + R tool).
    nominal : (n,) the nominal pose p (the legs' reference configuration).
    lower, upper, step : (n,) workspace box and grid step (the step divides every span).
    window : (n,) GFNI sliding-window size (a multiple of the step, inside the box).
    strokes : per actuated leg in leg order, (lo, hi) of the actuated joint's value [m or rad];
        illustrative, generous enough that the box is reachable where the kinematics allows.
    extends : name of the non-redundant machine this one is with the extra leg(s) ``extra_legs``
        (1-based leg indices), "" when none; extended_by : names of the redundant machines this one
        is the non-redundant counterpart of (without their extra legs).
    """

    name: str
    description: str
    source: str
    motion: DerivedMotion
    legs: tuple
    tool: tuple
    nominal: tuple
    lower: tuple
    upper: tuple
    step: tuple
    window: tuple
    strokes: tuple
    extends: str = ""
    extra_legs: tuple = ()
    extended_by: tuple = ()

    def __post_init__(self):
        if not self.name or self.name[0] in "._+-" or not set(self.name) <= _NAME_CHARS:
            raise InputError(f"gallery: name: expected the pattern [A-Za-z0-9][A-Za-z0-9._+-]*, got {self.name!r}")
        n = self.motion.n
        for field in ("nominal", "lower", "upper", "step", "window"):
            value = np.asarray(getattr(self, field), float)
            if value.shape != (n,) or not np.isfinite(value).all():
                raise InputError(f"gallery {self.name}: {field}: expected {n} finite numbers, got {getattr(self, field)!r}")
        if len(self.strokes) != self.m:
            raise InputError(f"gallery {self.name}: strokes: expected one (lo, hi) per actuated leg ({self.m}), got {len(self.strokes)}")

    # ------------------------------------------------------------ what the machine is

    @property
    def n(self) -> int:
        """Degrees of freedom (independent coordinates)."""
        return self.motion.n

    @property
    def actuated_legs(self) -> tuple:
        """The legs with an actuated joint, in leg order."""
        return tuple(leg for leg in self.legs if leg.actuated is not None)

    @property
    def m(self) -> int:
        """Number of actuators."""
        return len(self.actuated_legs)

    @property
    def actuator_kinds(self) -> tuple:
        """'P' or 'R' per actuator: the type of each actuated joint."""
        return tuple("R" if isinstance(leg.primitives[leg.actuated], Revolute) else "P" for leg in self.actuated_legs)

    @property
    def actuator_units(self) -> tuple:
        """'m' (P) or 'rad' (R) per actuator: the unit of its value, stroke and error."""
        return tuple({"P": "m", "R": "rad"}[k] for k in self.actuator_kinds)

    def summary(self) -> dict:
        """One line of ``redkin models``: name, n, m, actuator kinds, motion, source (plain JSON types)."""
        motion = ", ".join(self.motion.independent)
        if self.motion.dependent and self.n < 6:
            motion += f" (derived: {', '.join(self.motion.dependent)})"
        return {
            "name": self.name, "n": self.n, "m": self.m, "actuators": "".join(self.actuator_kinds),
            "motion": motion, "source": self.source,
        }

    def chains(self) -> tuple:
        """(motion, legs), as the builders of :mod:`.examples` return them."""
        return self.motion, self.legs

    def grid(self) -> np.ndarray:
        """(N, n) every sample of the workspace grid, the last coordinate fastest."""
        lo, hi, step = (np.asarray(v, float) for v in (self.lower, self.upper, self.step))
        counts = np.rint((hi - lo) / step).astype(int) + 1
        axes = [lo[k] + step[k] * np.arange(counts[k]) for k in range(self.n)]
        return np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, self.n)


# ---------------------------------------------------------------- planar 4-RPR and 3-RPR


def _rpr_legs(count: int) -> tuple:
    """RPR legs 1..count: B_i = 0.6 (cos t_i, sin t_i, 0), A_i = 0.15 (cos(t_i + 90 deg), sin(...), 0),
    t_i = 45 + 90 (i - 1) deg (illustrative: the legs are not concurrent, each has a moment arm
    of ~0.146 m about the platform centre at the nominal pose)."""
    home = (np.eye(3), np.zeros(3))
    return tuple(
        distance_leg(f"RPR {i + 1}", "R", _circle(0.6, deg), (Z,), "R", _circle(0.15, deg + 90.0), (Z,), *home)
        for i, deg in enumerate((45.0, 135.0, 225.0, 315.0)[:count])
    )


def _planar_motion(legs) -> DerivedMotion:
    """p = (x, y, gamma) of x-y-z / Rx Ry Rz with R = Rz(gamma): z, alpha, beta = 0 follow from the legs."""
    return DerivedMotion(XYZRxRyRz(), ("x", "y", "gamma"), tuple(legs), np.zeros(6))


_RPR_BOX = dict(nominal=(0.0, 0.0, 0.0), lower=(-0.2, -0.2, -0.3), upper=(0.2, 0.2, 0.3), step=(0.05, 0.05, 0.1), window=(0.1, 0.1, 0.2))


def planar_4rpr() -> GalleryModel:
    """Planar 4-RPR: four prismatic actuators between base and platform revolutes (m = 4, n = 3)."""
    legs = _rpr_legs(4)
    return GalleryModel(
        name="4-RPR",
        description="Planar 4-RPR with actuation redundancy: four legs, each a base revolute, an actuated "
        "prismatic joint and a platform revolute (axes along Z); p = (x, y, gamma), R = Rz(gamma).",
        source="illustrative geometry (redkin gallery): base joints on a circle of radius 0.6 m at 45, 135, 225, 315 deg, "
        "platform joints on a circle of radius 0.15 m at 135, 225, 315, 45 deg; strokes illustrative",
        motion=_planar_motion(legs), legs=legs, tool=(0.0, 0.0, 0.0), strokes=((0.25, 1.0),) * 4,
        extends="3-RPR", extra_legs=(4,), **_RPR_BOX,
    )


def planar_3rpr() -> GalleryModel:
    """Planar 3-RPR: the 4-RPR without leg 4 (m = n = 3), the non-redundant machine it extends."""
    legs = _rpr_legs(3)
    return GalleryModel(
        name="3-RPR",
        description="Planar 3-RPR, the non-redundant machine that 4-RPR extends: its legs 1-3 "
        "(base revolute, actuated prismatic joint, platform revolute); p = (x, y, gamma), R = Rz(gamma).",
        source="illustrative geometry (redkin gallery): 4-RPR without leg 4; strokes illustrative",
        motion=_planar_motion(legs), legs=legs, tool=(0.0, 0.0, 0.0), strokes=((0.25, 1.0),) * 3,
        extended_by=("4-RPR",), **_RPR_BOX,
    )


# ---------------------------------------------------------------- x-y machine with three RR arms


_XY_L1, _XY_L2, _XY_RB = 0.25, 0.25, 0.3
_XY_BASE = (90.0, 210.0, 330.0)


def _xy_legs(count: int) -> tuple:
    """Arms 1..count of the x-y machine at the nominal pin position (0, 0, 0), elbows counter-clockwise
    of the line B_i -> pin (working mode +1 of the planar RR pair).

    Arm 1: R(B_1) - R(elbow) with the platform frame (origin at the pin, R = I) fixed to distal link 1;
    arms 2, 3: R(B_i) - R(elbow) - R(pin), :func:`~redkin.chains.closed_forms.planar_rr_leg`.
    Actuated joint value: the proximal link's angle from the base X axis [rad].
    """
    home = (np.eye(3), np.zeros(3))
    legs = []
    for i, deg in enumerate(_XY_BASE[:count]):
        B = _circle(_XY_RB, deg)
        rrr = planar_rr_leg(f"arm {i + 1}", B, _XY_L1, _XY_L2, (0.0, 0.0, 0.0), *home, mode=1.0)
        if i == 0:  # the same base and elbow joints, the platform on the distal link
            base, elbow = rrr.joints[0], rrr.joints[1]
            rrr = Chain((base, elbow), *home, name="arm 1", actuated=0, home_values=rrr.home_values[:2])
        legs.append(rrr)
    return tuple(legs)


def _xy_motion(legs) -> DerivedMotion:
    """p = (x, y) of the pin; z, alpha, beta, gamma follow from the arms (gamma: distal link 1's turn)."""
    return DerivedMotion(XYZRxRyRz(), ("x", "y"), tuple(legs), np.zeros(6))


#: Box +-0.08 m: at +-0.1 m the five-bar xy-2RR crosses its type-II singularity near (-0.085, 0.1) (pin on the
#: line of the elbows; beyond it the other assembly mode, FK from the nominal pose cannot return there).
_XY_BOX = dict(nominal=(0.0, 0.0), lower=(-0.08, -0.08), upper=(0.08, 0.08), step=(0.02, 0.02), window=(0.04, 0.04))
_XY_SOURCE = (
    "architecture after S. Kock and W. Schumacher, 'A parallel x-y manipulator with actuation redundancy for "
    "high-speed and active-stiffness applications', Proc. IEEE ICRA 1998; dimensions illustrative "
    f"(redkin gallery): base joints on a circle of radius {_XY_RB} m at 90, 210, 330 deg, l1 = l2 = {_XY_L1} m, "
    "elbows counter-clockwise of the line base joint -> pin; strokes illustrative"
)


def xy_3rr() -> GalleryModel:
    """The x-y machine with three arms (m = 3, n = 2), actuated base revolutes."""
    legs = _xy_legs(3)
    return GalleryModel(
        name="xy-3RR",
        description="Planar x-y machine with actuation redundancy: three arms, each an actuated base revolute, "
        "a passive elbow and a distal link, all three distal links pinned at one end-effector point; p = (x, y), "
        "the pin's turn gamma (with distal link 1, which carries the pin's shaft) is parasitic.",
        source=_XY_SOURCE, motion=_xy_motion(legs), legs=legs, tool=(0.0, 0.0, 0.0),
        strokes=_xy_strokes(3), extends="xy-2RR", extra_legs=(3,), **_XY_BOX,
    )


def xy_2rr() -> GalleryModel:
    """The five-bar the x-y machine extends: its arms 1 and 2 (m = n = 2)."""
    legs = _xy_legs(2)
    return GalleryModel(
        name="xy-2RR",
        description="Planar five-bar (x-y machine without redundancy): arms 1 and 2 of xy-3RR; p = (x, y).",
        source=_XY_SOURCE.replace("; dimensions", ", without arm 3; dimensions"),
        motion=_xy_motion(legs), legs=legs, tool=(0.0, 0.0, 0.0),
        strokes=_xy_strokes(2), extended_by=("xy-3RR",), **_XY_BOX,
    )


def _xy_strokes(count: int) -> tuple:
    """Actuator ranges [rad]: each arm's proximal angle at the nominal pose +- 1 rad (illustrative;
    over the box it moves by less than 0.65 rad)."""
    return tuple(
        (round(float(leg.home_values[0]) - 1.0, 3), round(float(leg.home_values[0]) + 1.0, 3)) for leg in _xy_legs(count)
    )


# ---------------------------------------------------------------- 3-PRS (the 3-PRS-UPS without its UPS leg)


def prs3() -> GalleryModel:
    """3-PRS (docs/reference-machines.md geometry): the 3-PRS-UPS without its UPS leg 4 (m = n = 3)."""
    motion, legs = prs_ups()
    return GalleryModel(
        name="3-PRS",
        description="3-PRS, the non-redundant machine that 3-PRS-UPS extends: three vertical rails with actuated "
        "sliders, hinges and links of 0.4 m to spherical joints; p = (z, alpha, beta), x, y, gamma parasitic.",
        source="docs/reference-machines.md, 3-PRS-UPS without leg 4 (geometry, box and tool as specified there; grid step, "
        "window and slider ranges those of the shipped 3-PRS-UPS, illustrative)",
        motion=motion, legs=legs[:3], tool=(0.0, 0.0, 0.1), nominal=(0.45, 0.0, 0.0),
        lower=(0.35, -0.25, -0.25), upper=(0.55, 0.25, 0.25), step=(0.02, 0.05, 0.05), window=(0.1, 0.1, 0.1),
        strokes=((-0.3, 0.5),) * 3, extended_by=("3-PRS-UPS",),
    )


# ---------------------------------------------------------------- Gough-Stewart 6-UPS and with extra legs

#: Joint layout of the StewartPlatform example of Wolfram System Modeler (IndustryExamples library):
#: Components.Base legBasePoints (radius 0.15 m), Components.Platform legPlatformRelativePositions
#: (radius 0.1 m) and platformHeight 0.15 m. The source's y axis points up; its (x, z) are our
#: (x, y) and its y our z (a reflection; the layout is symmetric about the x axis, so the machine is
#: the same, legs numbered as there). Angles [deg] of B_i and A_i, leg i joins B_i and A_i.
STEWART_BASE_DEG = (15.0, 105.0, 135.0, 225.0, 255.0, 345.0)
STEWART_PLATFORM_DEG = (45.0, 75.0, 165.0, 195.0, 285.0, 315.0)
STEWART_RB, STEWART_RA, STEWART_HEIGHT = 0.15, 0.1, 0.15
#: Extra legs (illustrative): B at 60 deg -> A at 120 deg, and the point-symmetric B 240 -> A 300 deg,
#: each 0.2 m long at the nominal pose, in the two wide gaps of the base layout.
STEWART_EXTRA_DEG = ((60.0, 120.0), (240.0, 300.0))
_STEWART_SOURCE = (
    "joint layout of the Wolfram System Modeler StewartPlatform example: IndustryExamples.IndustrialManufacturing."
    "StewartPlatform.Components.Base (legBasePoints, radius 0.15 m at 15, 105, 135, 225, 255, 345 deg) and "
    ".Components.Platform (legPlatformRelativePositions, radius 0.1 m at 45, 75, 165, 195, 285, 315 deg; "
    "platformHeight 0.15 m), https://reference.wolfram.com/system-modeler/libraries/IndustryExamples/"
    "IndustryExamples.IndustrialManufacturing.StewartPlatform.Components.Base.html; source axes (x, y up, z) "
    "read as (x, z, y); strokes illustrative"
)


def _stewart_legs(extra: int) -> tuple:
    """UPS legs: the six of the layout, then ``extra`` of :data:`STEWART_EXTRA_DEG`; base U axes:
    the tangent of the base circle then the radial direction (illustrative), platform S about X, Y, Z."""
    home = (np.eye(3), np.array([0.0, 0.0, STEWART_HEIGHT]))
    pairs = tuple(zip(STEWART_BASE_DEG, STEWART_PLATFORM_DEG)) + STEWART_EXTRA_DEG[:extra]
    legs = []
    for i, (b, a) in enumerate(pairs):
        phi = np.radians(b)
        tangent, radial = (-np.sin(phi), np.cos(phi), 0.0), (np.cos(phi), np.sin(phi), 0.0)
        legs.append(distance_leg(
            f"UPS {i + 1}", "U", _circle(STEWART_RB, b), (tangent, radial), "S", _circle(STEWART_RA, a), (), *home
        ))
    return tuple(legs)


def _stewart(extra: int) -> GalleryModel:
    legs = _stewart_legs(extra)
    motion = DerivedMotion(XYZRxRyRz(), XYZRxRyRz.coordinates, (), (0.0, 0.0, STEWART_HEIGHT, 0.0, 0.0, 0.0))
    name = "6-UPS" + (f"+{extra}" if extra else "")
    what = {0: "Gough-Stewart platform, six UPS legs (m = n = 6)",
            1: "Gough-Stewart platform with one extra UPS leg 7 (m = 7, n = 6)",
            2: "Gough-Stewart platform with two extra UPS legs 7 and 8 (m = 8, n = 6)"}[extra]
    extra_note = "" if not extra else "; extra leg(s) illustrative: " + ", ".join(
        f"leg {7 + k} from base {b:g} deg to platform {a:g} deg" for k, (b, a) in enumerate(STEWART_EXTRA_DEG[:extra])
    )
    return GalleryModel(
        name=name,
        description=f"{what}; p = (x, y, z, alpha, beta, gamma), R = Rx(alpha) Ry(beta) Rz(gamma), actuated leg lengths.",
        source=_STEWART_SOURCE + extra_note, motion=motion, legs=legs, tool=(0.0, 0.0, 0.0),
        nominal=(0.0, 0.0, STEWART_HEIGHT, 0.0, 0.0, 0.0),
        lower=(-0.02, -0.02, 0.13, -0.1, -0.1, -0.1), upper=(0.02, 0.02, 0.17, 0.1, 0.1, 0.1),
        step=(0.01, 0.01, 0.01, 0.05, 0.05, 0.05), window=(0.02, 0.02, 0.02, 0.1, 0.1, 0.1),
        strokes=((0.1, 0.28),) * len(legs), extends="6-UPS" if extra else "",
        extra_legs=tuple(range(7, 7 + extra)), extended_by=() if extra else ("6-UPS+1", "6-UPS+2"),
    )


def stewart_6ups() -> GalleryModel:
    """Gough-Stewart 6-UPS (m = n = 6), the non-redundant machine of 6-UPS+1 and 6-UPS+2."""
    return _stewart(0)


def stewart_7ups() -> GalleryModel:
    """6-UPS with one extra UPS leg (m = 7)."""
    return _stewart(1)


def stewart_8ups() -> GalleryModel:
    """6-UPS with two extra UPS legs (m = 8)."""
    return _stewart(2)


#: name -> builder of every gallery machine (the model-file generator loops over it).
GALLERY: dict[str, Callable[[], GalleryModel]] = {
    "4-RPR": planar_4rpr,
    "3-RPR": planar_3rpr,
    "xy-3RR": xy_3rr,
    "xy-2RR": xy_2rr,
    "3-PRS": prs3,
    "6-UPS": stewart_6ups,
    "6-UPS+1": stewart_7ups,
    "6-UPS+2": stewart_8ups,
}
