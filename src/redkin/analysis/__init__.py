"""The analyses of a model: everything computed from a :class:`~redkin.model.Manipulator`.

``kinematics`` (inverse and forward kinematics, Jacobians, Eqs. 5-16, 20), ``indices`` (E(S),
LFNI, direction-selective and classical indices, Eqs. 20-26, 34), ``mobility`` (the screw check,
Eqs. 1-4), ``workspace`` (grids, reachability, mean index, GFNI, Eqs. 27-29), ``single_pose`` (the
workspace's verdict at one pose beside its joint values, indices and a verified FK), ``simulation``
(error models, Monte Carlo, trajectories, Algorithms 1-3) and ``control`` (control modes,
Eq. 35). Each returns its own result objects and never modifies the model. This layer imports
``model`` and the layers below it (``chains``, ``kernels``, ``core``, ``errors``, ``validate``),
never ``design``, ``render``, ``report`` or the command line. Nothing is re-exported here: import
from the module (``from redkin.analysis.workspace import gfni``).
"""
