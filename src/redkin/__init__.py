"""redkin: kinematic performance evaluation, optimum design and control-mode planning
of redundantly actuated parallel manipulators.

Layers (each imports only the layers below it; bottom to top):
``errors``, ``validate``, ``interrupts``, ``outputs`` (input checks, errors, atomic files) ->
``core`` (array kernels) -> ``kernels`` (compiled hot paths) -> ``chains`` (joint chains, know no
model) -> ``model`` (the immutable manipulator and its poses) -> ``analysis`` (kinematics, forward,
indices, mobility, workspace, single_pose, the simulations, control) -> ``io`` (model files and outputs) -> ``cases``
(the paper's machine: its family, Eq. 33 trajectory, Table 5 strategies) -> ``design`` ->
``render`` (plots, drawings, tables) -> ``physics`` (optional, MuJoCo) beside ``explore`` (design
sweeps) -> ``report`` -> ``cli``; docs/architecture.md draws it (tests/test_architecture.py holds it).

The public names below are imported on first use (PEP 562): ``import redkin`` itself imports
nothing heavy (the command line installs its signal handlers before NumPy and the kernels load).
"""

import importlib

from . import interrupts as _interrupts

__version__ = "0.1.0"

_interrupts.defer_while_loading()  # only when this process is the redkin program (python -m redkin[.cli])

import sys as _sys  # noqa: E402

if "--multiprocessing-fork" in getattr(_sys, "orig_argv", ()):  # a process a local Dask cluster spawns (it imports redkin first):
    import signal as _signal  # a Ctrl-C at the terminal reaches it too; the client is the one to handle it

    _signal.signal(_signal.SIGINT, _signal.SIG_IGN)

#: public name -> the module that defines it
_EXPORTS = {
    **dict.fromkeys(("JointAxis", "Leg", "Manipulator", "WorkspaceSettings"), "model"),
    "from_design_vector": "cases.paper",
    **dict.fromkeys(("XYZFixedAngles", "ZBetaGamma"), "model.pose"),
    **dict.fromkeys(("FK_STATUS", "FKSolution", "forward_kinematics", "least_squares_pose"), "analysis.forward"),
    **dict.fromkeys(("inverse_jacobian", "inverse_kinematics", "kinematic_state", "tcp_jacobian", "tcp_position"),
                    "analysis.kinematics"),
    **dict.fromkeys(("classical_indices", "counterpart_subsets", "lfni", "local_indices"), "analysis.indices"),
    "mobility": "analysis.mobility",
    **dict.fromkeys(("load_model", "model_from_toml", "save_model"), "io"),
}

__all__ = list(_EXPORTS)


def __getattr__(name: str):
    """A public name, imported from its module on first use (then a plain attribute), or a submodule."""
    module = _EXPORTS.get(name)
    if module is None:  # a submodule (``redkin.io``, ``redkin.analysis``: loaded eagerly before)
        if name.startswith("__"):
            raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
        try:
            return importlib.import_module(f".{name}", __name__)
        except ModuleNotFoundError as exc:
            if exc.name != f"{__name__}.{name}":
                raise
            raise AttributeError(f"module {__name__!r} has no attribute {name!r}") from None
    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))


del _sys
