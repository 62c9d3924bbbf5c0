"""Design-space exploration on Dask (issue 13): sweeps into a zarr store, Pareto fronts, atlases.

    from redkin.explore import run_sweep, open_sweep, pareto_front, write_atlas

The engine is dask.distributed (a LocalCluster, or an existing cluster by address); the numeric work of
one design is :mod:`redkin.explore.objectives` (GFNI, reach, mean LFNI, the all-position estimate and
the [design.constraints]). :func:`write_atlas` is an outer shell (matplotlib). The sweep, Pareto and
atlas names are imported on first use: ``import redkin.explore`` (``redkin --help`` reads the
objectives' names) loads neither the store nor the engine.
"""

import importlib

from .objectives import DEFAULT_OBJECTIVES, OBJECTIVES, STATUS_NAMES

#: public name -> the module that defines it, imported on first use (PEP 562)
_LAZY = {"SweepResult": "sweep", "open_sweep": "sweep", "run_sweep": "sweep", "pareto_front": "pareto",
         "ParetoResult": "pareto", "write_atlas": "atlas"}


def __getattr__(name):
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(name)
    return getattr(importlib.import_module(f".{module}", __name__), name)


__all__ = ["DEFAULT_OBJECTIVES", "OBJECTIVES", "STATUS_NAMES", "SweepResult", "open_sweep", "run_sweep",
           "pareto_front", "ParetoResult", "write_atlas"]
