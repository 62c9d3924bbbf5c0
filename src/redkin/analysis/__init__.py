"""The analyses of a model: everything computed from a :class:`~redkin.model.Manipulator`.

``kinematics`` (inverse kinematics, Jacobians, the kinematic state, Eqs. 5-16), ``forward``
(forward kinematics and the least-squares pose, Eq. 20), ``indices`` (E(S), LFNI,
direction-selective and classical indices, Eqs. 20-26, 34), ``mobility`` (the screw check,
Eqs. 1-4), ``workspace`` (grids, reachability, mean index, GFNI, Eqs. 27-29), ``single_pose`` (the
workspace's verdict at one pose beside its joint values, indices and a verified FK),
``joint_errors`` (actuator error models, Eq. 23), ``monte_carlo`` (Algorithm 1, the perturbed
solves and memory estimates), ``trajectory`` (trajectories and strategies, Algorithms 2-3),
``mode_comparison`` (the best hybrid mode against all-position control) and ``control`` (control
modes, Eq. 35). Each returns its own result objects and never modifies the model. This layer imports
``model`` and the layers below it (``chains``, ``kernels``, ``core``, ``errors``, ``validate``),
never ``design``, ``render``, ``report`` or the command line. Nothing is re-exported here: import
from the module (``from redkin.analysis.workspace import gfni``).
"""
