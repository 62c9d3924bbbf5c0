"""redkin: kinematic performance evaluation, optimum design and control-mode planning
of redundantly actuated parallel manipulators.

Layers (each imports only those before it in this list):
``core`` (array kernels) -> ``pose``, ``model`` (immutable data) -> ``kinematics`` ->
``indices`` -> ``mobility`` / ``workspace`` -> ``design`` / ``simulation`` / ``control``
-> ``physics`` (optional, MuJoCo) -> outer shells ``io``, ``tables``, ``plot``, ``report``, ``cli``.
"""

__version__ = "0.1.0"

import sys as _sys  # noqa: E402

if "--multiprocessing-fork" in getattr(_sys, "orig_argv", ()):  # a process a local Dask cluster spawns (it imports redkin first):
    import signal as _signal  # a Ctrl-C at the terminal reaches it too; the client is the one to handle it

    _signal.signal(_signal.SIGINT, _signal.SIG_IGN)

from .model import JointAxis, Leg, Manipulator, WorkspaceSettings, from_design_vector  # noqa: E402
from .pose import XYZFixedAngles, ZBetaGamma  # noqa: E402
from .kinematics import (  # noqa: E402
    FK_STATUS,
    FKSolution,
    forward_kinematics,
    inverse_jacobian,
    inverse_kinematics,
    kinematic_state,
    least_squares_pose,
    tcp_jacobian,
    tcp_position,
)
from .indices import classical_indices, counterpart_subsets, lfni, local_indices  # noqa: E402
from .mobility import mobility  # noqa: E402
from .io import load_model, model_from_toml, save_model  # noqa: E402

__all__ = [
    "JointAxis", "Leg", "Manipulator", "WorkspaceSettings", "from_design_vector",
    "XYZFixedAngles", "ZBetaGamma",
    "FK_STATUS", "FKSolution", "forward_kinematics", "inverse_jacobian", "inverse_kinematics", "kinematic_state", "least_squares_pose",
    "tcp_jacobian", "tcp_position",
    "classical_indices", "counterpart_subsets", "lfni", "local_indices",
    "mobility", "load_model", "model_from_toml", "save_model",
]
