"""The machine model: a manipulator's immutable data and its pose parameterisations.

``manipulator`` holds :class:`Manipulator` and its legs, workspace settings, named trajectories
and design table, every field checked when the model is built (a model that breaks a rule cannot
exist in memory); ``pose`` holds the parameterisations p (..., n) -> r, R, J_r, J_w. Algorithms
never modify a model; they live in :mod:`redkin.analysis` and above. This layer imports only the
layers below it: ``errors``, ``validate``, ``core``, ``kernels`` and ``chains``. The public names
of both modules are re-exported here (``from redkin.model import Manipulator, ZBetaGamma``);
private ones are imported from their own module.
"""

from .manipulator import (
    AXIS_FRAMES, CHAIN_JOINT_TYPES, DESIGN_CONSTRAINTS, DESIGN_FIELDS, DESIGN_ROTATE_FIELDS, DESIGN_VARIABLE_FIELDS,
    JOINT_AXES, MAX_GRID_STEPS, MAX_MAGNITUDE, MAX_TRAJECTORY_SAMPLES, NAME_PATTERN, NAME_RULE, PAPER_L0, PAPER_SOURCE,
    PAPER_STROKE, PAPER_TOOL_LENGTH, PAPER_WORKSPACE, PARALLEL_TOL, PLAUSIBLE_RANGE, TRAJECTORY_GENERATORS,
    TRAJECTORY_INTERPOLATIONS, TRAJECTORY_KEYS, ChainLeg, JointAxis, Leg, Manipulator, ModelError, TrajectorySpec,
    WorkspaceSettings, design_vector, family_points, from_chains, from_design_vector, implausible_range, number,
    numbers, safe_name, show, text, trajectory_spec,
)
from .pose import (
    CENTRAL_UP_SCREWS, DESCRIPTIONS, PARAMETERISATIONS, XYZ, DerivedPose, LocalXYZRxRyRz, PoseParameterisation,
    Schoenflies, XYPhi, XYZFixedAngles, ZBetaGamma, central_up_leg, central_up_motion_T, parameterisation_by_name,
)

__all__ = [
    # manipulator
    "JOINT_AXES", "AXIS_FRAMES", "NAME_PATTERN", "NAME_RULE", "MAX_MAGNITUDE", "MAX_GRID_STEPS", "DESIGN_FIELDS",
    "DESIGN_VARIABLE_FIELDS", "DESIGN_ROTATE_FIELDS", "DESIGN_CONSTRAINTS", "PARALLEL_TOL", "ModelError",
    "PLAUSIBLE_RANGE", "implausible_range", "show", "numbers", "number", "text", "safe_name", "JointAxis", "Leg",
    "CHAIN_JOINT_TYPES", "ChainLeg", "WorkspaceSettings", "TRAJECTORY_GENERATORS", "TRAJECTORY_INTERPOLATIONS",
    "TRAJECTORY_KEYS", "MAX_TRAJECTORY_SAMPLES", "TrajectorySpec", "trajectory_spec", "Manipulator", "PAPER_L0",
    "PAPER_TOOL_LENGTH", "PAPER_STROKE", "PAPER_WORKSPACE", "PAPER_SOURCE", "family_points", "from_design_vector",
    "design_vector", "from_chains",
    # pose
    "PoseParameterisation", "ZBetaGamma", "XYZFixedAngles", "XYPhi", "XYZ", "Schoenflies", "PARAMETERISATIONS",
    "LocalXYZRxRyRz", "DESCRIPTIONS", "DerivedPose", "CENTRAL_UP_SCREWS", "central_up_leg", "central_up_motion_T",
    "parameterisation_by_name",
]
