"""Legs as joint chains, leg inverse kinematics, derived motion and screw-theory Jacobians (issue #10).

Layers: :mod:`.se3` (rigid-body algebra) -> :mod:`.joints` (R, P, U, S, C, rigid) -> :mod:`.chain`
(product of exponentials, space Jacobian) -> :mod:`.solve` (one batched damped Gauss-Newton,
status per pose) -> :mod:`.ik` (leg IK), :mod:`.subproblems` and :mod:`.closed_forms` (accelerators)
-> :mod:`.motion` (derived motion, implicit Jacobians) -> :mod:`.actuation` (J_b rows, Joshi-Tsai),
:mod:`.mobility` (the platform's DOF from the same twists).
:mod:`.examples` builds the reference machines. Layout: leading batch axes, twists (omega, v_O).
The model builds on it: a :class:`redkin.model.ChainLeg` is a chain, every leg's inverse
kinematics and the screw check of a model run here, and a :class:`redkin.model.DerivedPose` is the
:class:`DerivedMotion` of its legs. This package knows no model: it imports only ``errors``, ``core`` and
``kernels``.

Notation (Modern Robotics / Joshi-Tsai -> identifier -> shape -> unit):

- S_i, screw axis of coordinate i at the reference -> ``Chain.screw_axes`` -> (k, 6) -> (1, m) or (0, 1)
- M, platform frame at the reference -> ``Chain.home_R``, ``Chain.home_r`` -> (3, 3), (3,) -> -, m
- theta, joint coordinates (offsets from the reference) -> ``theta`` -> (..., k) -> rad or m
- joint values -> ``Chain.values(theta)`` = ``home_values + theta`` -> (..., k) -> rad or m
- T(theta) = exp([S_1] theta_1) ... M -> ``Chain.forward`` -> (R, r) -> -, m
- J_s, space Jacobian (twists (omega, v_O)) -> ``Chain.space_jacobian`` -> (..., 6, k)
- x, 6-D pose description; p, its n independent coordinates -> ``DerivedMotion.solve(p).x`` -> (..., 6), (..., n)
- J_r, J_w with r' = J_r p', omega = J_w p' -> ``MotionSolution.J_r``, ``.J_w`` -> (..., 3, n)
- W_a, actuation wrench (f, m_O) -> ``actuation_wrench`` -> (..., 6); a J_b row -> ``actuated_joint_jacobian`` -> (..., n)
"""


from .actuation import actuated_joint_jacobian, actuation_wrench, platform_twist_jacobian
from .chain import Chain
from .closed_forms import distance_leg, planar_rr_leg, rail_link_leg, with_closed_form
from .ik import LegIKSolution, leg_ik, solve_leg_ik
from .joints import JOINT_TYPES, Cylindrical, Helical, Joint, Parallelogram, Prismatic, Revolute, Rigid, Spherical, Universal
from .mobility import MobilityCheck, platform_dof
from .motion import DerivedMotion, MotionSolution, PoseDescription, XYZRxRyRz
from .solve import STATUS, SolveResult, gauss_newton

__all__ = [
    "Chain", "Joint", "Revolute", "Prismatic", "Helical", "Parallelogram", "Universal", "Spherical", "Cylindrical", "Rigid", "JOINT_TYPES",
    "LegIKSolution", "leg_ik", "solve_leg_ik", "distance_leg", "planar_rr_leg", "rail_link_leg", "with_closed_form",
    "DerivedMotion", "MotionSolution", "PoseDescription", "XYZRxRyRz",
    "MobilityCheck", "platform_dof",
    "actuated_joint_jacobian", "actuation_wrench", "platform_twist_jacobian",
    "STATUS", "SolveResult", "gauss_newton",
]
