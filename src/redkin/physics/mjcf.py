"""MJCF export of a redkin model (no MuJoCo import here: plain XML text).

The bodies are built at a reference pose p0 from redkin's inverse kinematics, so every
loop is closed in MuJoCo's reference configuration qpos0 (a ``connect`` constraint takes
its second anchor from that configuration). Every body has the identity orientation at
qpos0 except the platform, whose frame is (r, R) of p0, so that its xpos / xmat read as
the platform pose.

Topology
--------
* the platform is a child of one chain, the carrier (base joint(s) - slide - platform
  joint(s) - platform);
* every other chain ends in a body closed at the platform: a platform-side S joint is one
  ``connect`` at A_i; an R joint is a revolute closure, two ``connect`` constraints at
  A_i +- (s / 2) axis with s about the platform's size; a U joint keeps its first axis as
  a hinge in the chain and closes its second axis as a revolute closure;
* one slide joint per leg along w_i with ``ref`` = q_i(p0), so its position reads as the
  leg length; a position servo and a motor (force mode) per leg.

Solver settings (why): Newton solver with a tight tolerance and many iterations, because
the kinematic checks compare poses to 1e-9; a 1e-3 s step with the implicitfast
integrator and joint damping, so that the stiff servos settle quickly and stably; every
equality gets solref = (2 dt, 1) (the stiffest critically damped reference MuJoCo allows
at this step) and solimp (0.9999, 0.9999, 1e-4), so closures comply by far less than the
tolerances asked of them; contacts are disabled (legs may cross in the geometry, and
contact is not part of the kinematics being checked).
"""

from __future__ import annotations

from dataclasses import dataclass
from xml.sax.saxutils import quoteattr

import numpy as np

from ..errors import InputError
from ..analysis.kinematics import kinematic_state
from ..model import Manipulator

TIMESTEP = 1e-3


@dataclass(frozen=True)
class ExportSettings:
    """Physical parameters of the export (SI). Masses are nominal: the checks run to rest."""

    carrier: int = 0  # 0-based leg carrying the platform
    kp: float = 2e5  # servo stiffness [N/m]
    slide_damping: float = 2e3  # [N s/m]
    hinge_damping: float = 0.05  # [N m s/rad]: light; heavy passive-joint damping makes the loops creep
    platform_mass: float = 5.0  # [kg]
    leg_mass: float = 0.5  # [kg] each of cylinder and rod
    timestep: float = TIMESTEP  # [s]
    closure_spacing: float | None = None  # [m], default the platform size max |A_i|

    def __post_init__(self):
        for name in ("kp", "platform_mass", "leg_mass", "timestep"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0 < value < float("inf"):
                raise InputError(f"ExportSettings.{name}: expected a positive finite number, got {value!r}")
        for name in ("slide_damping", "hinge_damping"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0 <= value < float("inf"):
                raise InputError(f"ExportSettings.{name}: expected a finite number >= 0, got {value!r}")
        if isinstance(self.carrier, bool) or not isinstance(self.carrier, int) or self.carrier < 0:
            raise InputError(f"ExportSettings.carrier: expected a 0-based leg index, got {self.carrier!r}")
        s = self.closure_spacing
        if s is not None and (isinstance(s, bool) or not isinstance(s, (int, float)) or not 0 < s < float("inf")):
            raise InputError(f"ExportSettings.closure_spacing: expected None or a positive length [m], got {s!r}")


def mjcf_vector(v) -> str:
    """The numbers of ``v`` as MJCF writes a vector: separated by spaces, 17 significant digits
    (every float64 read back exactly)."""
    return " ".join(f"{float(x):.17g}" for x in v)


def quaternion(R: np.ndarray) -> np.ndarray:
    """The unit quaternion (4,) (w, x, y, z), MJCF's order, of the rotation matrix R (3, 3)."""
    w = np.sqrt(max(0.0, 1 + R[0, 0] + R[1, 1] + R[2, 2])) / 2
    x = np.sqrt(max(0.0, 1 + R[0, 0] - R[1, 1] - R[2, 2])) / 2
    y = np.sqrt(max(0.0, 1 - R[0, 0] + R[1, 1] - R[2, 2])) / 2
    z = np.sqrt(max(0.0, 1 - R[0, 0] - R[1, 1] + R[2, 2])) / 2
    x = np.copysign(x, R[2, 1] - R[1, 2])
    y = np.copysign(y, R[0, 2] - R[2, 0])
    z = np.copysign(z, R[1, 0] - R[0, 1])
    q = np.array([w, x, y, z])
    return q / np.linalg.norm(q)


def _axes(leg_axes, R) -> list[np.ndarray]:
    return [ax.vector if ax.frame == "base" else R @ ax.vector for ax in leg_axes]


def inertial_element(mass: float, size: float) -> str:
    """An MJCF <inertial> of ``mass`` [kg] at the body's origin with the diagonal inertia of a cube of
    side ``size`` [m], mass size^2 / 6 [kg m^2]."""
    I = mass * size**2 / 6
    return f'<inertial pos="0 0 0" mass="{mass:.6g}" diaginertia="{I:.6g} {I:.6g} {I:.6g}"/>'


def _rotational_joints(prefix, letter, axes, pos_local, to_local, damping) -> list[str]:
    """Hinges (R, U: in order, each later axis carried by the earlier) or a ball (S)."""
    if letter == "S":
        return [f'<joint name="{prefix}_ball" type="ball" pos="{mjcf_vector(pos_local)}" damping="{damping}"/>']
    return [f'<joint name="{prefix}_h{k}" type="hinge" pos="{mjcf_vector(pos_local)}" axis="{mjcf_vector(to_local @ a)}" damping="{damping}"/>'
            for k, a in enumerate(axes)]


def to_mjcf(model: Manipulator, pose=None, settings: ExportSettings = ExportSettings()) -> str:
    """MJCF text of ``model`` built at ``pose`` (default the nominal pose): a model of distance legs
    (or chain legs with a distance form) under an explicit pattern; any other model is refused in one
    line naming the export of its joint chains."""
    if not model.is_explicit_distance:
        raise InputError(f"MJCF export: model {model.name!r} has chain legs without a distance form, passive legs or a "
                         "derived motion: export its joint chains with redkin.physics.chain_models.chain_physics_model"
                         "(model, pose) (what the physics check does)")
    pose = model.nominal_pose() if pose is None else np.asarray(pose, float)
    st = kinematic_state(model, pose)
    r, R, q, w = st.r, st.R, st.q, st.w
    missing = [i + 1 for i, leg in enumerate(model.kernel_legs) if not leg.has_axes]  # a chain leg: its distance form
    if missing:
        raise InputError(f"MJCF export: legs {missing} (counted from 1) of model {model.name!r} need base_axes and "
                         f"platform_axes in the model file")
    if settings.carrier >= model.m:
        raise InputError(f"ExportSettings.carrier: expected a 0-based leg index below {model.m}, got {settings.carrier}")
    A_world = r + st.a  # (m, 3)
    spacing = settings.closure_spacing or float(np.max(np.linalg.norm(model.platform_points, axis=1)))
    c = settings.carrier
    I3 = np.eye(3)
    bodies, equalities, actuators, sensors = [], [], [], []
    for i, leg in enumerate(model.kernel_legs):
        B = model.base_points[i]
        base_axes = _axes(leg.base_axes, R)
        plat_axes = _axes(leg.platform_axes, R)
        base_joints = _rotational_joints(f"leg{i}_base", leg.joints[0], base_axes, [0, 0, 0], I3, settings.hinge_damping)
        slide = (f'<joint name="leg{i}_slide" type="slide" axis="{mjcf_vector(w[i])}" ref="{q[i]:.17g}" '
                 f'damping="{settings.slide_damping}"/>')
        size = q[i]
        xml = [f'<body name="leg{i}_cyl" pos="{mjcf_vector(B)}">', *base_joints, inertial_element(settings.leg_mass, size),
               f'<geom type="capsule" fromto="0 0 0 {mjcf_vector(0.5 * (A_world[i] - B))}" size="0.015" rgba="0.5 0.5 0.6 1"/>',
               f'<body name="leg{i}_rod" pos="{mjcf_vector(A_world[i] - B)}">', slide, inertial_element(settings.leg_mass, size),
               f'<geom type="capsule" fromto="{mjcf_vector(-0.5 * (A_world[i] - B))} 0 0 0" size="0.01" rgba="0.8 0.4 0.2 1"/>']
        letter = leg.joints[2]
        if i == c:  # the platform hangs on this chain
            R_T = R.T
            joints = _rotational_joints(f"leg{i}_plat", letter, plat_axes, model.platform_points[i], R_T, settings.hinge_damping)
            xml += [f'<body name="platform" pos="{mjcf_vector(r - A_world[i])}" quat="{mjcf_vector(quaternion(R))}">', *joints,
                    inertial_element(settings.platform_mass, spacing),
                    f'<geom type="cylinder" size="{spacing:.6g} 0.01" rgba="0.2 0.6 0.8 0.6"/>',
                    f'<site name="tcp" pos="{mjcf_vector(model.tool)}" size="0.01"/>', "</body>"]
            closes, close_axis = None, None
        elif letter == "S":
            closes, close_axis = f"leg{i}_rod", None
        elif letter == "R":
            closes, close_axis = f"leg{i}_rod", plat_axes[0]
        else:  # U: first axis a hinge in the chain, second axis closed at the platform
            xml += [f'<body name="leg{i}_tip" pos="0 0 0">',
                    *_rotational_joints(f"leg{i}_plat", "R", plat_axes[:1], [0, 0, 0], I3, settings.hinge_damping),
                    inertial_element(0.05, 0.05), "</body>"]
            closes, close_axis = f"leg{i}_tip", plat_axes[1]
        xml += ["</body>", "</body>"]
        bodies += xml
        if closes is not None:  # anchors in the closing body's frame (origin A_i, identity orientation)
            anchors = [np.zeros(3)] if close_axis is None else [0.5 * spacing * close_axis, -0.5 * spacing * close_axis]
            for k, anchor in enumerate(anchors):
                equalities.append(f'<connect name="close{i}_{k}" body1="{closes}" body2="platform" anchor="{mjcf_vector(anchor)}"/>')
        lo, hi = leg.stroke
        actuators.append(f'<position name="servo{i}" joint="leg{i}_slide" kp="{settings.kp}" ctrlrange="{lo - 0.1:.6g} {hi + 0.1:.6g}" ctrllimited="true"/>')
        actuators.append(f'<motor name="force{i}" joint="leg{i}_slide" gear="1"/>')
        sensors.append(f'<jointpos name="q{i}" joint="leg{i}_slide"/>')
        sensors.append(f'<actuatorfrc name="f{i}" actuator="servo{i}"/>')
    return mjcf_document(model.name, settings.timestep, bodies, equalities, actuators, sensors)


def mjcf_document(name: str, dt: float, bodies, equalities, actuators, sensors, compiler: str = "") -> str:
    """The MJCF text around the export's elements (both exports): Newton solver at time step
    ``dt`` [s], contacts off, stiff equality constraints (solref 2 dt); empty sections left out."""

    def section(tag, items):
        return [f"  <{tag}>", *("    " + x for x in items), f"  </{tag}>"] if items else []

    return "\n".join([
        f"<mujoco model={quoteattr('redkin_' + str(name))}>",
        *([f"  {compiler}"] if compiler else []),
        f'  <option timestep="{dt}" integrator="implicitfast" solver="Newton" iterations="200" tolerance="1e-15" '
        f'ls_iterations="50" gravity="0 0 -9.81">',
        '    <flag contact="disable"/>',
        "  </option>",
        f'  <default><equality solref="{2 * dt} 1" solimp="0.9999 0.9999 0.0001"/></default>',
        *section("worldbody", bodies),
        *section("equality", equalities),
        *section("actuator", actuators),
        *section("sensor", sensors),
        "</mujoco>",
    ])
