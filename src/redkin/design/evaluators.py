"""Batched evaluation of designs (issue 13, round 4; issue 23): a whole batch through the compiled kernels.

For a model of distance legs (explicit pattern, n = 3) whose [design.variables] only scale or offset
numbers of ``legs[i].base`` / ``legs[i].platform``, the designs differ in their joint centres only, so

    DesignVariables(model).points(X)  ->  A, B (D, m, 3)     platform / base joint centres of designs X (D, k)

(:mod:`redkin.design.variables`: the batched implementation of the same resolved variables whose
object implementation builds each design's model; equal bit for bit, tests/test_explore.py).
:class:`BatchEvaluator` then evaluates the batch in one call of the fused value-only LFNI kernel
(:func:`redkin.analysis.workspace.distance_lfni_values_T`, equal bit for bit to the workspace evaluation)
and the counterparts' determinant signs of every design in one more (:meth:`BatchEvaluator.maps_and_straddles`:
the windows that straddle a singularity crossing, left out by ``gfni``'s rule, analysis.crossing). A chain
model's designs go through :class:`ChainBatchEvaluator` (:mod:`redkin.design.chain_form`: the kernel's arrays
of each design without building it). A design outside its bounds (which the built design table refuses) or
of a non-finite geometry goes design by design, to be FAILED with the builder's reason. Anything else
(rotations, other paths, the NumPy backend, values that need more than the LFNI map) keeps the per-design path.

Two users: the sweep (:mod:`redkin.explore.objectives` takes GFNI, reach, mean and largest LFNI from the
maps, :mod:`redkin.explore.batched`) and the optimiser (:meth:`redkin.design.problem.ModelDesignProblem.gfni_values`).
"""

from __future__ import annotations

import numpy as np

#: The values the batched path yields from an LFNI map alone.
MAP_VALUES = frozenset({"gfni", "reach", "mean_lfni", "max_lfni"})

#: Chain designs per kernel call (:meth:`ChainBatchEvaluator.batch`): its outputs take 10 + s bytes a pose and design.
DESIGNS = 256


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
        from .variables import DesignVariables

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
        from ..kernels.lfni_chain import PRS3

        model = problem.base
        self.problem, self.form, self.model = problem, form, model
        self.subsets = counterpart_subsets(model.m, model.n)
        grid = problem.grid
        # a 3-PRS motion's p = (z, alpha, beta): the grid swept with z fastest, a column of poses per (alpha, beta),
        # whose Newton the kernel solves once where z does not enter it (kernels.motion_prs3.prs3_column)
        order = (np.moveaxis(np.arange(grid.size).reshape(grid.shape), 0, -1).ravel()
                 if form.base_plan["motion"][0] == PRS3 else np.arange(grid.size))
        self.pT = np.ascontiguousarray(grid.points().reshape(-1, grid.n).T[:, order])
        self.unsweep = np.argsort(order)  # the swept poses back in the grid's order

    @classmethod
    def of(cls, problem):
        """The evaluator, or None where the chain form does not serve the model's variables."""
        from .chain_form import ChainDesignForm
        from .variables import DesignVariables

        variables = problem.build if isinstance(problem.build, DesignVariables) else DesignVariables(problem.base)
        form = ChainDesignForm.of(variables)
        return None if form is None else cls(problem, form)

    def design(self, x) -> tuple[np.ndarray, np.ndarray] | None:
        """(LFNI (G,) +inf where unreachable, signs (s, G) int8 of det J_be(S)) of design x (k,) on the grid,
        or None (no plan, or poses left to the reference)."""
        ok, L, signs = self._served(np.asarray(x, float)[None])
        return (L[0], signs[0]) if ok[0] else None

    def _served(self, X) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(ok (D,) bool: the designs of X (D, k) with a plan and no pose left to the reference, LFNI (K, G) and
        signs (K, s, G) of those K designs in the grid's order), the plans' kernel passes DESIGNS at a time."""
        from .chain_form import lfni_signs_designs_T

        plans = self.form.plans(X)
        ok = np.array([p is not None for p in plans], bool)
        L, signs = [], []
        served = np.flatnonzero(ok)
        for lo in range(0, served.size, DESIGNS):
            part = served[lo:lo + DESIGNS]
            lfni, _, rest, sg = lfni_signs_designs_T([plans[d] for d in part], self.model.theta, self.pT, self.subsets)
            left = rest.any(axis=1)
            ok[part[left]] = False
            L.append(lfni[~left][:, self.unsweep])
            signs.append(sg[~left][:, :, self.unsweep])
        G, s = self.pT.shape[1], len(self.subsets)
        return ok, np.concatenate(L) if L else np.empty((0, G)), np.concatenate(signs) if signs else np.empty((0, s, G), np.int8)

    def batch(self, X) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """As :meth:`BatchEvaluator.batch`: (ok (D,), LFNI (K, G), straddle (K, *window positions))."""
        from ..analysis.crossing import straddling_of_signs

        grid = self.problem.grid
        inside = ((X >= self.problem.lower) & (X <= self.problem.upper)).all(axis=1)
        ok = np.zeros(len(X), bool)
        ok[inside], L, signs = self._served(X[inside])
        if not ok.any():
            return ok, np.empty((0, grid.size)), None
        return ok, L, straddling_of_signs(signs, grid.shape, self.problem.window_samples, lead=1)
