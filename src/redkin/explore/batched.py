"""Batched sweep evaluation (issue 13, round 4): a whole batch of designs through the compiled kernels.

For a model of distance legs (explicit pattern, n = 3) whose [design.variables] only scale or offset
numbers of ``legs[i].base`` / ``legs[i].platform``, the designs differ in their joint centres only, so

    DesignVariables(model).points(X)  ->  A, B (D, m, 3)     platform / base joint centres of designs X (D, k)

(:mod:`redkin.design.variables`: the batched implementation of the same resolved variables whose
object implementation builds each design's model; equal bit for bit, tests/test_explore.py).
:class:`BatchEvaluator` (what :func:`redkin.explore.objectives.evaluate_batch` runs on a worker) then
evaluates the batch in one call of the fused value-only LFNI kernel
(:func:`redkin.analysis.workspace.distance_lfni_values_T`, equal bit for bit to the workspace evaluation),
the counterparts' determinant signs of every design in one more (:meth:`BatchEvaluator.maps_and_straddles`: the
windows that straddle a singularity crossing, left out by ``gfni``'s rule, analysis.crossing) and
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
    """The batched evaluation of one design problem (built once per worker process): a distance-leg model's
    here, a chain model's by :class:`ChainBatchEvaluator` (:meth:`of` chooses)."""

    def __init__(self, problem, points):
        from ..analysis.indices import counterpart_subsets
        from ..kernels.tables import kernel_tables

        model = problem.base
        self.problem, self.points, self.model = problem, points, model
        self.subsets = counterpart_subsets(model.m, model.n)
        self.tables = kernel_tables(model.theta, self.subsets)
        self.pT = np.ascontiguousarray(problem.grid.points().reshape(-1, problem.grid.n).T)

    @classmethod
    def of(cls, problem, names):
        """The evaluator, or None when the batched path does not apply (see the module docstring)."""
        from ..kernels.backend import compiled

        model = problem.base
        if not compiled() or not set(names) <= MAP_VALUES or model.n != 3:
            return None
        if not model.is_explicit_distance:
            return ChainBatchEvaluator.of(problem)
        from ..design.variables import DesignVariables

        variables = problem.build if isinstance(problem.build, DesignVariables) else DesignVariables(model)
        return cls(problem, variables.points) if variables.batched else None

    def batch(self, X) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(ok (D,) bool: the designs of X (D, k) this path evaluates, LFNI (K, G) and straddle (K, *window
        positions) of those K designs (:meth:`usable_rows`, :meth:`maps_and_straddles`)); the others go
        design by design."""
        ok = self.usable_rows(X)
        if not ok.any():
            return ok, np.empty((0, self.pT.shape[1])), None
        return (ok, *self.maps_and_straddles(X[ok]))

    def maps(self, X) -> np.ndarray:
        """LFNI (D, G) of designs X (D, k) on the grid (+inf where unreachable); the z-beta-gamma pose
        from the grid axes (no trig per sample and batch)."""
        from ..analysis.fused import fused_frames
        from ..analysis.workspace import distance_lfni_grid_T, distance_lfni_values_T

        A, B = self.points(X)
        if fused_frames(self.model):
            return distance_lfni_grid_T(self.model, self.problem.grid.axes, A, B, self.tables)
        return distance_lfni_values_T(self.model, self.pT, A, B, self.tables)

    def maps_and_straddles(self, X) -> tuple[np.ndarray, np.ndarray]:
        """(LFNI (D, G) as :meth:`maps`, straddle (D, *window positions) bool): the windows of each design
        X (D, k) that straddle a singularity crossing of the machine, by ``gfni``'s rule
        (:func:`redkin.analysis.crossing.design_straddles`). The z-beta-gamma kernel reports which
        determinant signs occur at each design's reachable poses in the LFNI's own pass, so only a
        design whose every counterpart changes sign there needs the signs on the grid."""
        from ..analysis.crossing import design_straddles
        from ..analysis.fused import fused_frames
        from ..analysis.workspace import distance_lfni_grid_T

        grid = self.problem.grid
        A, B = self.points(X)
        if fused_frames(self.model):
            L, bits = distance_lfni_grid_T(self.model, grid.axes, A, B, self.tables, signs=True)
        else:
            L, bits = self.maps(X), None
        return L, design_straddles(self.model, grid.axes, A, B, self.subsets, self.problem.window_samples, bits)

    def usable_rows(self, X) -> np.ndarray:
        """(D,) bool: designs the batched path takes; the others (outside the bounds, which the built
        design table refuses, or a non-finite geometry) go design by design, to be FAILED with the reason."""
        A, B = self.points(X)
        inside = ((X >= self.problem.lower) & (X <= self.problem.upper)).all(axis=1)
        return inside & np.isfinite(A).all(axis=(1, 2)) & np.isfinite(B).all(axis=(1, 2))


class ChainBatchEvaluator:
    """The evaluation of a chain model's designs from their arrays (:class:`redkin.design.chain_form.ChainDesignForm`):
    per design its plan, then in one pass of the fused kernel its LFNI on the grid (value only) and the determinant
    signs of its J_b (:func:`redkin.design.chain_form.lfni_signs_T`) for the windows that straddle a singularity crossing,
    the values of ``workspace.gfni`` on the built design bit for bit. A design without a plan (the form
    cannot vouch for the build's checks) or with a pose the kernel leaves to the reference goes design by design."""

    def __init__(self, problem, form):
        from ..analysis.indices import counterpart_subsets

        model = problem.base
        self.problem, self.form, self.model = problem, form, model
        self.subsets = counterpart_subsets(model.m, model.n)
        self.pT = np.ascontiguousarray(problem.grid.points().reshape(-1, problem.grid.n).T)

    @classmethod
    def of(cls, problem):
        """The evaluator, or None where the chain form does not serve the model's variables."""
        from ..design.chain_form import ChainDesignForm
        from ..design.variables import DesignVariables

        variables = problem.build if isinstance(problem.build, DesignVariables) else DesignVariables(problem.base)
        form = ChainDesignForm.of(variables)
        return None if form is None else cls(problem, form)

    def design(self, x) -> tuple[np.ndarray, np.ndarray] | None:
        """(LFNI (G,) +inf where unreachable, signs (s, G) int8 of det J_be(S)) of design x (k,) on the grid,
        or None (no plan, or poses left to the reference)."""
        from ..design.chain_form import lfni_signs_T

        plan = self.form.plan(x)
        if plan is None:
            return None
        lfni, _, rest, signs = lfni_signs_T(plan, self.model.theta, self.pT, self.subsets)
        return None if rest.any() else (lfni, signs)

    def batch(self, X) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """As :meth:`BatchEvaluator.batch`: (ok (D,), LFNI (K, G), straddle (K, *window positions))."""
        from ..analysis.crossing import straddling_of_signs

        grid = self.problem.grid
        inside = ((X >= self.problem.lower) & (X <= self.problem.upper)).all(axis=1)
        done = [self.design(x) if inside[d] else None for d, x in enumerate(X)]
        ok = np.array([r is not None for r in done], bool)
        kept = [r for r in done if r is not None]
        if not kept:
            return ok, np.empty((0, grid.size)), None
        L = np.stack([r[0] for r in kept])
        signs = np.stack([r[1] for r in kept])
        return ok, L, straddling_of_signs(signs, grid.shape, self.problem.window_samples, lead=1)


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
