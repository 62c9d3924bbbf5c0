"""The values of one evaluated design and their verdict (issue 13): status codes, the scalar helpers and
:func:`verdict`, shared by the per-design path (:mod:`redkin.explore.objectives`) and the batched one
(:mod:`redkin.explore.batched`). Both take them from here: objectives runs the batched evaluator,
and the batched path judges its designs without importing objectives back (no import circle).
"""

from __future__ import annotations

import numpy as np

#: Per-design status codes (the store's ``status`` array); PENDING = not evaluated yet.
PENDING, OK, INFEASIBLE, FAILED = -1, 0, 1, 2
STATUS_NAMES = {PENDING: "pending", OK: "ok", INFEASIBLE: "infeasible", FAILED: "failed"}

#: Constraint name of [design.constraints] -> the value it bounds.
CONSTRAINT_VALUES = {"min_reachable": "reach", "max_travel": "travel", "max_lfni": "max_lfni"}


def reachable_mean(values, reachable) -> float:
    """Mean of ``values`` over the reachable samples (+inf when none is reachable or a value is not finite)."""
    v = np.asarray(values, float)[np.asarray(reachable, bool)]
    return float(v.mean()) if v.size and np.isfinite(v).all() else float("inf")


def actuator_travel(q, reachable) -> float:
    """Largest travel max q - min q [m or rad] over the reachable samples of q (..., m); 0 if none."""
    q = np.asarray(q, float)[np.asarray(reachable, bool)]
    return float((q.max(axis=0) - q.min(axis=0)).max()) if q.size else 0.0


def largest_lfni(lfni) -> float:
    """Largest finite LFNI (+inf when no sample has one)."""
    finite = np.asarray(lfni, float)[np.isfinite(lfni)]
    return float(finite.max()) if finite.size else float("inf")


def violated(constraints: dict, values: dict) -> list[str]:
    """The [design.constraints] that ``values`` break, as readable text (ModelDesignProblem's rules)."""
    out = []
    for name, bound in constraints.items():
        v = values[CONSTRAINT_VALUES[name]]
        ok = v >= bound if name.startswith("min_") else v <= bound
        if not ok:
            out.append(f"{CONSTRAINT_VALUES[name]} {v:.6g} {'<' if name.startswith('min_') else '>'} {bound:g} ({name})")
    return out


def verdict(problem, values: dict, names, res) -> tuple[dict, np.ndarray, np.ndarray, int, str]:
    """(values for ``names``, window lower, upper, status, reason) of one evaluated design: INFEASIBLE when a
    [design.constraints] entry is violated or a value is not finite (GFNI: no fully reachable window), else OK.
    ``res`` is the design's :class:`redkin.analysis.workspace.GFNIResult`."""
    values = {k: float(values[k]) for k in names}
    broken = violated(problem.constraints, values)
    unusable = [k for k in names if not np.isfinite(values[k])]
    if broken or unusable:
        reason = "; ".join(broken + [f"{k} = {values[k]}" + (" (no fully reachable window)" if k == "gfni" else "")
                                     for k in unusable])
        return values, res.lower, res.upper, INFEASIBLE, reason
    return values, res.lower, res.upper, OK, ""
