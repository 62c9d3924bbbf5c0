"""Batched sweep evaluation (issue 13, round 4): a whole batch of designs through the compiled kernels.

:func:`redkin.io.design_builder` builds each design as a model file (copy the document, apply the
paths, parse and validate it: ~2 ms a design of B, more than half of a design's time). For a model of
distance legs (explicit pattern, n = 3) whose [design.variables] only scale or offset numbers of
``legs[i].base`` / ``legs[i].platform``, the designs differ in their joint centres only, so

    DesignPoints.of(model)(X)  ->  A, B (D, m, 3)     platform / base joint centres of designs X (D, k)

resolves every path once (to a leg, a side and a component) and applies the same scales and offsets,
in the same order and the same float operations, to arrays: the numbers equal those of the built
models bit for bit (tests/test_explore.py compares with design_builder on random designs of every
shipped model with a [design] table). :class:`BatchEvaluator` (what
:func:`redkin.explore.objectives.evaluate_batch` runs on a worker) then evaluates the batch in one call
of the fused value-only LFNI kernel (:func:`redkin.analysis.workspace.distance_lfni_values_T`, equal bit for
bit to the workspace evaluation) and takes GFNI (Eq. 29) with its window, the reachable fraction, the
mean LFNI (Eq. 27) and the largest LFNI of each design from its map (:func:`map_values`), exactly as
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


class DesignPoints:
    """X (D, k) -> (A, B): the joint centres (D, m, 3) [m] of designs X of a distance-leg model.

    ``DesignPoints.of(model)`` is None when the model's variables do more than scale or offset
    base / platform numbers (then :func:`redkin.io.design_builder` is the only builder).
    """

    def __init__(self, model, ops):
        self.A0 = np.array(model.platform_points, float)  # (m, 3)
        self.B0 = np.array(model.base_points, float)
        self.ops = ops  # [(side 0 = A / 1 = B, leg, component, variable, 'scale' | 'offset', default)]

    @classmethod
    def of(cls, model):
        from ..errors import InputError
        from ..io import _path_targets, design_form, model_to_dict

        variables = dict(model.design.get("variables") or {})
        if not variables or not model.is_explicit_distance or design_form(model) != "distance":
            return None
        try:
            doc = model_to_dict(model, "distance")
        except InputError:
            return None
        where = {}
        for i, leg in enumerate(doc.get("legs") or []):
            where[id(leg.get("platform"))] = (0, i)
            where[id(leg.get("base"))] = (1, i)
        A0, B0 = np.array(model.platform_points, float), np.array(model.base_points, float)
        got = {0: np.zeros_like(A0), 1: np.zeros_like(B0)}
        for i, leg in enumerate(doc["legs"]):
            got[0][i], got[1][i] = leg["platform"], leg["base"]
        if not (np.array_equal(got[0], A0) and np.array_equal(got[1], B0)):
            return None  # the document's numbers are not the model's joint centres
        ops = []
        for v, (name, var) in enumerate(variables.items()):
            if var.get("rotate"):
                return None
            for kind in ("scale", "offset"):
                for path in var.get(kind, ()):
                    for c, i in _path_targets(doc, path, name):
                        if id(c) not in where:
                            return None  # a number other than a joint centre
                        side, leg = where[id(c)]
                        ops.append((side, leg, i, v, kind, var["default"]))
        return cls(model, ops)

    def __call__(self, X):
        X = np.atleast_2d(np.asarray(X, float))
        P = [np.repeat(self.A0[None], X.shape[0], axis=0), np.repeat(self.B0[None], X.shape[0], axis=0)]
        factors = []
        for side, leg, i, v, kind, default in self.ops:  # every factor first, as design_builder finds every target first
            factors.append(X[:, v] / default if kind == "scale" else X[:, v] - default)
        for (side, leg, i, v, kind, default), f in zip(self.ops, factors):
            P[side][:, leg, i] = P[side][:, leg, i] * f if kind == "scale" else P[side][:, leg, i] + f
        return P[0], P[1]


class BatchEvaluator:
    """The batched evaluation of one design problem (built once per worker process)."""

    def __init__(self, problem, points: DesignPoints):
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
        points = DesignPoints.of(model)
        return None if points is None else cls(problem, points)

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
