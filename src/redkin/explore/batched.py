"""The sweep's values of a batch of designs from their LFNI maps (issue 13, round 4).

:class:`redkin.design.evaluators.BatchEvaluator` (what :func:`redkin.explore.objectives.evaluate_batch` runs
on a worker) gives the LFNI maps of a batch and the windows that straddle a singularity crossing;
:func:`batch_map_values` takes GFNI (Eq. 29) with its window, the reachable fraction, the mean LFNI (Eq. 27)
and the largest LFNI of each design from its map, exactly as :func:`redkin.explore.objectives.design_values`
does from :func:`redkin.analysis.workspace.gfni` (:func:`map_values`, the reference, design by design).
"""

from __future__ import annotations

import numpy as np


def map_values(problem, L, names, straddle=None) -> tuple[dict, np.ndarray, np.ndarray, int, str]:
    """design_values of one design from its LFNI map L (G,): GFNI, window, reach, mean / largest LFNI
    (the reference of :func:`batch_map_values`); straddle : optional (*window positions) bool, the
    windows that straddle a singularity crossing (:meth:`BatchEvaluator.maps_and_straddles`), left out."""
    from ..analysis.workspace import worst_best
    from .values import largest_lfni, verdict

    grid = problem.grid
    res = worst_best(L.reshape(grid.shape), grid, problem.window_samples, straddle)
    ok = np.isfinite(L)
    Lr = L[ok]
    values = {"gfni": res.value, "reach": float(np.mean(ok)), "mean_lfni": float(Lr.mean()) if Lr.size else float("inf")}
    if "max_lfni" in names:
        values["max_lfni"] = largest_lfni(L)
    return verdict(problem, values, names, res)


def batch_map_values(problem, L, names, straddle=None) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """:func:`map_values` of every design of a batch from its LFNI maps L (D, G): (values (D, len(names)),
    window lower (D, n), upper (D, n), status (D,) int8, reason (D,) object), the same numbers bit for bit;
    straddle : optional (D, *window positions) bool (:meth:`BatchEvaluator.maps_and_straddles`), left out.

    Compiled (:func:`redkin.kernels.worst_best.worst_best_summary_3d`: GFNI, its window, the reachable
    count, mean and largest LFNI of every map in one call) for a 3-D grid, where
    :func:`redkin.kernels.backend.compiled_for` says so; a design that is not ok gets its reason from
    :func:`redkin.explore.values.verdict` (the same text). Otherwise design by design (:func:`map_values`).
    """
    from ..analysis.workspace import TIE_ATOL
    from ..kernels.backend import apply_threads, compiled_for
    from .values import CONSTRAINT_VALUES, OK, verdict

    grid = problem.grid
    L = np.asarray(L, float)
    D, n = L.shape[0], grid.n
    values, lower, upper = np.empty((D, len(names))), np.empty((D, n)), np.empty((D, n))
    status, reason = np.empty(D, np.int8), np.empty(D, object)
    if n != 3 or not compiled_for(L.size):  # the reference, design by design (same bits)
        for i in range(D):
            v, lower[i], upper[i], status[i], reason[i] = map_values(
                problem, L[i], names, None if straddle is None else straddle[i])
            values[i] = [v[k] for k in names]
        return values, lower, upper, status, reason
    from ..kernels.worst_best import worst_best_summary_3d

    w = [int(x) for x in problem.window_samples]
    apply_threads(L.size)
    best, corner, count, mean, largest = worst_best_summary_3d(
        np.ascontiguousarray(L.reshape((D,) + tuple(grid.shape))), w[0], w[1], w[2], TIE_ATOL, straddle)
    column = {"gfni": best, "reach": count / grid.size, "mean_lfni": mean, "max_lfni": largest}
    for j, name in enumerate(names):
        values[:, j] = column[name]
    found = corner[:, 0] >= 0
    for k, axis in enumerate(grid.axes):
        c = np.where(found, corner[:, k], 0)
        lower[:, k] = np.where(found, axis[c], np.nan)
        upper[:, k] = np.where(found, axis[c + w[k] - 1], np.nan)
    ok = np.isfinite(values).all(axis=1)  # verdict's rules, vectorised; the others get its reason
    for name, bound in problem.constraints.items():
        v = values[:, names.index(CONSTRAINT_VALUES[name])]
        ok &= v >= bound if name.startswith("min_") else v <= bound
    status[ok], reason[ok] = OK, ""
    for i in np.flatnonzero(~ok):
        res = _Window(float(best[i]), lower[i], upper[i])
        _, _, _, status[i], reason[i] = verdict(problem, dict(zip(names, values[i].tolist())), names, res)
    return values, lower, upper, status, reason


class _Window:
    """The part of a GFNIResult that :func:`redkin.explore.values.verdict` reads."""

    def __init__(self, value, lower, upper):
        self.value, self.lower, self.upper = value, lower, upper
