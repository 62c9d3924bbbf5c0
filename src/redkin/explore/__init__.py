"""Design-space exploration on Dask (issue 13): sweeps into a zarr store, Pareto fronts, atlases.

    from redkin.explore import run_sweep, open_sweep, pareto_front, write_atlas

The engine is dask.distributed (a LocalCluster, or an existing cluster by address); the numeric work of
one design is :mod:`redkin.explore.objectives` (GFNI, reach, mean LFNI, the all-position estimate and
the [design.constraints]). :func:`write_atlas` is an outer shell (matplotlib), imported on first use.
"""

from .objectives import DEFAULT_OBJECTIVES, OBJECTIVES, STATUS_NAMES
from .sweep import SweepResult, open_sweep, run_sweep


def __getattr__(name):
    if name in ("pareto_front", "ParetoResult"):
        from . import pareto

        return getattr(pareto, name)
    if name == "write_atlas":
        from .atlas import write_atlas

        return write_atlas
    raise AttributeError(name)


__all__ = ["DEFAULT_OBJECTIVES", "OBJECTIVES", "STATUS_NAMES", "SweepResult", "open_sweep", "run_sweep",
           "pareto_front", "ParetoResult", "write_atlas"]
