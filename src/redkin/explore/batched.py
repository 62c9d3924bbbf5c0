"""Batched sweep evaluation (issue 13, round 4): a whole batch of designs through the compiled kernels.

For a model of distance legs (explicit pattern, n = 3) whose [design.variables] only scale or offset
numbers of ``legs[i].base`` / ``legs[i].platform``, the designs differ in their joint centres only, so

    DesignVariables(model).points(X)  ->  A, B (D, m, 3)     platform / base joint centres of designs X (D, k)

(:mod:`redkin.design.variables`: the batched implementation of the same resolved variables whose
object implementation builds each design's model; equal bit for bit, tests/test_explore.py).
:class:`BatchEvaluator` (what :func:`redkin.explore.objectives.evaluate_batch` runs on a worker) then
evaluates the batch in one call of the fused value-only LFNI kernel
(:func:`redkin.analysis.workspace.distance_lfni_values_T`, equal bit for bit to the workspace evaluation) and
takes GFNI (Eq. 29) with its window, the reachable fraction, the mean LFNI (Eq. 27) and the largest
LFNI of each design from its map (:func:`map_values`), exactly as
:func:`redkin.explore.objectives.design_values` does from :func:`redkin.analysis.workspace.gfni`.
A design outside its bounds (which the built design table refuses) or of a non-finite geometry goes
design by design, to be FAILED with the builder's reason. Anything else (rotations, other paths,
joint chains, the NumPy backend, the objectives travel and all_position that need more than the map)
keeps the per-design path.
"""

from __future__ import annotations

import numpy as np

#: The values the batched path yields from an LFNI map alone.
MAP_VALUES = frozenset({"gfni", "reach", "mean_lfni", "max_lfni"})


class BatchEvaluator:
    """The batched evaluation of one design problem (built once per worker process)."""

    def __init__(self, problem, points):
        from ..analysis.indices import counterpart_subsets
        from ..kernels.tables import kernel_tables

        model = problem.base
        self.problem, self.points, self.model = problem, points, model
        self.tables = kernel_tables(model.theta, counterpart_subsets(model.m, model.n))
        self.pT = np.ascontiguousarray(problem.grid.points().reshape(-1, problem.grid.n).T)

    @classmethod
    def of(cls, problem, names):
        """The evaluator, or None when the batched path does not apply (see the module docstring)."""
        from ..kernels.backend import compiled

        model = problem.base
        if not compiled() or not set(names) <= MAP_VALUES or not model.is_explicit_distance or model.n != 3:
            return None
        from ..design.variables import DesignVariables

        variables = problem.build if isinstance(problem.build, DesignVariables) else DesignVariables(model)
        return cls(problem, variables.points) if variables.batched else None

    def maps(self, X) -> np.ndarray:
        """LFNI (D, G) of designs X (D, k) on the grid (+inf where unreachable); the z-beta-gamma pose
        from the grid axes (no trig per sample and batch)."""
        from ..analysis.indices import fused_frames
        from ..analysis.workspace import distance_lfni_grid_T, distance_lfni_values_T

        A, B = self.points(X)
        if fused_frames(self.model):
            return distance_lfni_grid_T(self.model, self.problem.grid.axes, A, B, self.tables)
        return distance_lfni_values_T(self.model, self.pT, A, B, self.tables)

    def usable_rows(self, X) -> np.ndarray:
        """(D,) bool: designs the batched path takes; the others (outside the bounds, which the built
        design table refuses, or a non-finite geometry) go design by design, to be FAILED with the reason."""
        A, B = self.points(X)
        inside = ((X >= self.problem.lower) & (X <= self.problem.upper)).all(axis=1)
        return inside & np.isfinite(A).all(axis=(1, 2)) & np.isfinite(B).all(axis=(1, 2))


def map_values(problem, L, names) -> tuple[dict, np.ndarray, np.ndarray, int, str]:
    """design_values of one design from its LFNI map L (G,): GFNI, window, reach, mean / largest LFNI."""
    from ..analysis.workspace import worst_best
    from .values import largest_lfni, verdict

    grid = problem.grid
    res = worst_best(L.reshape(grid.shape), grid, problem.window_samples)
    ok = np.isfinite(L)
    Lr = L[ok]
    values = {"gfni": res.value, "reach": float(np.mean(ok)), "mean_lfni": float(Lr.mean()) if Lr.size else float("inf")}
    if "max_lfni" in names:
        values["max_lfni"] = largest_lfni(L)
    return verdict(problem, values, names, res)
