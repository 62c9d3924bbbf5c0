"""The objectives of one design of a model's [design] table (issue 13): pure functions, no engine.

Every design x (k,) of :func:`redkin.design.design_problem` is evaluated on the model's whole workspace
grid (one vectorised call) and yields

    gfni               GFNI, Eq. (29), with its window (lower, upper (n,) pose units)   [m / unit error]
    reach              reachable fraction of the grid samples                           [-]
    mean_lfni          mean LFNI over the reachable samples, Eq. (27)                    [m / unit error]
    all_position       mean over the reachable samples of ||J_t J_b^+ Theta||_F, the TCP error gain
                       with every actuator in position control (indices.all_position_indices)
    all_position_gain  mean over the reachable samples of LFNI / all_position            [-]
    travel             largest actuator travel max q - min q over the reachable samples  [m or rad]
    max_lfni           largest LFNI at a reachable sample (distance to singularity)      [m / unit error]

and, for every constraint of the [design.constraints] table, its value and a ``feasible`` flag (the
rules of :meth:`redkin.design.ModelDesignProblem.evaluate`). Failure is data: a design whose geometry
the model refuses is FAILED with the reason; one that violates a constraint, or whose requested
objective is not finite (no fully reachable window: GFNI = +inf), is INFEASIBLE with the reason; its
values are kept as computed (+inf where nothing is reachable), never averaged or ranked as valid.

A worker evaluates a whole batch in one call of the fused LFNI kernel where the model allows it
(:mod:`redkin.explore.batched`: distance legs whose variables scale or offset joint centres, values
that come from the LFNI map alone): the same values bit for bit, without building a model per design.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from .values import (  # noqa: F401 (the status codes and value helpers are re-exported: part of this module's API)
    CONSTRAINT_VALUES, FAILED, INFEASIBLE, OK, PENDING, STATUS_NAMES, actuator_travel, largest_lfni, reachable_mean,
    verdict, violated,
)



@dataclass(frozen=True)
class Objective:
    """One scalar per design: its name, sense ('min' or 'max'), unit and meaning."""

    name: str
    sense: str
    unit: str
    description: str


OBJECTIVES = {o.name: o for o in (
    Objective("gfni", "min", "m per unit actuator error", "GFNI, Eq. (29), over the sliding window"),
    Objective("reach", "max", "-", "reachable fraction of the workspace grid"),
    Objective("mean_lfni", "min", "m per unit actuator error", "mean LFNI over the reachable samples, Eq. (27)"),
    Objective("all_position", "min", "m per unit actuator error",
              "mean over the reachable samples of ||J_t J_b^+ Theta||_F (every actuator in position control)"),
    Objective("all_position_gain", "max", "-", "mean over the reachable samples of LFNI / all-position"),
    Objective("travel", "min", "m or rad", "largest actuator travel over the reachable samples"),
    Objective("max_lfni", "min", "m per unit actuator error", "largest LFNI at a reachable sample"),
)}
DEFAULT_OBJECTIVES = ("gfni", "reach")


def checked_objectives(objectives) -> tuple[str, ...]:
    """Objective names (a tuple, a comma-separated string, or 'all'), known and distinct."""
    if isinstance(objectives, str):
        objectives = tuple(OBJECTIVES) if objectives.strip() == "all" else tuple(
            s.strip() for s in objectives.split(",") if s.strip())
    try:
        names = tuple(objectives)
    except TypeError:
        raise InputError(f"objectives: expected names such as gfni,reach, got {objectives!r}") from None
    unknown = [n for n in names if n not in OBJECTIVES]
    if not names or unknown or len(set(names)) != len(names):
        raise InputError(f"objectives: expected distinct names from {', '.join(OBJECTIVES)} (or 'all'), "
                         f"got {', '.join(map(str, names)) or 'none'}")
    return names


def value_names(objectives, constraints) -> tuple[str, ...]:
    """Every scalar a design carries: the objectives, then the constrained values not among them."""
    extra = [CONSTRAINT_VALUES[c] for c in constraints if CONSTRAINT_VALUES[c] not in objectives]
    return tuple(objectives) + tuple(dict.fromkeys(extra))


def design_values(problem, x, objectives, names) -> tuple[dict, np.ndarray, np.ndarray, int, str]:
    """Evaluate design x (k,) of ``problem`` (:class:`redkin.design.ModelDesignProblem`).

    Returns (values {name: float} for ``names``, window lower (n,), window upper (n,), status, reason).
    GFNI and its window are those of :func:`redkin.analysis.workspace.gfni` on the model built from x.
    """
    from ..analysis.indices import all_position_indices
    from ..analysis.workspace import gfni

    n = problem.grid.n
    nan = np.full(n, np.nan)
    inf = {k: float("inf") for k in names}
    try:
        x = np.asarray(x, float)
        if x.shape != problem.lambda0.shape or not np.isfinite(x).all():
            raise InputError(f"design: expected {problem.lambda0.size} finite values, got {x.tolist()}")
        model = problem.build(x)  # problem.model(x) without its renaming (one validation less per design)
    except InputError as exc:  # a geometry the model refuses is a failed design, never a stop
        return inf, nan, nan, FAILED, f"geometry refused: {' '.join(str(exc).split())}"[:400]
    try:
        res, wmap = gfni(model, problem.grid, problem.base.workspace.window)
        values = {"gfni": res.value, "reach": wmap.reachable_fraction, "mean_lfni": wmap.mean_lfni()}
        if "travel" in names:
            values["travel"] = actuator_travel(wmap.q, wmap.reachable)
        if "max_lfni" in names:
            values["max_lfni"] = largest_lfni(wmap.lfni)
        if "all_position" in names or "all_position_gain" in names:
            ap = all_position_indices(model, problem.grid.points())
            values["all_position"] = reachable_mean(ap.all_position, wmap.reachable)
            values["all_position_gain"] = reachable_mean(ap.gain, wmap.reachable & np.isfinite(ap.gain))
    except Exception as exc:  # one design's failure is data for that design
        return inf, nan, nan, FAILED, f"{type(exc).__name__}: {' '.join(str(exc).split())}"[:400]
    return verdict(problem, values, names, res)


_PROBLEMS: dict = {}


def _problem(key: str, model):
    """The design problem of ``model``, built once per process (a worker serves many batches)."""
    if key not in _PROBLEMS:
        from ..design import design_problem

        _PROBLEMS.clear()
        _PROBLEMS[key] = design_problem(model)
    return _PROBLEMS[key]


_EVALUATORS: dict = {}


def _evaluator(key: str, problem, names):
    """The batched evaluator of ``problem`` for these value names, or None (built once per process)."""
    if (key, names) not in _EVALUATORS:
        from ..design.evaluators import BatchEvaluator

        _EVALUATORS.clear()
        _EVALUATORS[key, names] = BatchEvaluator.of(problem, names)
    return _EVALUATORS[key, names]


def evaluate_batch(key: str, model, X, objectives, names, batched: bool = True, backend: str | None = None) -> dict:
    """Evaluate designs X (B, k): the task one Dask worker runs for one batch.

    backend : the client's kernel backend ('numba' | 'numpy'), applied on the worker for this task
    (a worker process does not see the client's ``--backend`` or ``$REDKIN_BACKEND``); None: the worker's own.

    batched : evaluate the whole batch in one kernel call where the model allows
    (:mod:`redkin.explore.batched`: the same values bit for bit; each design's ``seconds`` is then
    the batch's time shared evenly); False: design by design (:func:`design_values`).

    Returns {"values": (B, len(names)), "lower"/"upper": (B, n), "status": (B,) int8, "reason": (B,) str,
    "seconds": (B,) wall time of each design [s], "evaluations": designs evaluated here}.
    """
    if backend is not None:
        from ..kernels.backend import backend as current, set_backend

        if backend != current():
            previous = current()
            set_backend(backend)
            try:
                return evaluate_batch(key, model, X, objectives, names, batched)
            finally:
                set_backend(previous)
    problem = _problem(key, model)
    X = np.atleast_2d(np.asarray(X, float))
    B, n = X.shape[0], problem.grid.n
    out = {"values": np.empty((B, len(names))), "lower": np.empty((B, n)), "upper": np.empty((B, n)),
           "status": np.empty(B, np.int8), "reason": np.empty(B, object), "seconds": np.empty(B), "evaluations": 0}
    fast = _evaluator(key, problem, tuple(names)) if batched else None
    rows = np.arange(B)
    if fast is not None and np.isfinite(X).all() and X.shape[1] == problem.lambda0.size:
        from .batched import batch_map_values

        t0 = time.perf_counter()
        # a design the builder refuses goes the per-design way (FAILED, its reason); the windows across a
        # singularity crossing (straddle) are left out
        ok, L, straddle = fast.batch(X)
        if ok.any():
            rows = np.flatnonzero(ok)
            (out["values"][rows], out["lower"][rows], out["upper"][rows], out["status"][rows],
             out["reason"][rows]) = batch_map_values(problem, L, tuple(names), straddle)
        out["seconds"][ok] = (time.perf_counter() - t0) / max(1, int(ok.sum()))  # the batch's time, shared evenly
        out["evaluations"] += int(ok.sum())
        rows = np.flatnonzero(~ok)
    for i in rows:
        x = X[i]
        t0 = time.perf_counter()
        values, lo, hi, status, reason = design_values(problem, x, objectives, names)
        out["values"][i] = [values[k] for k in names]
        out["lower"][i], out["upper"][i], out["status"][i], out["reason"][i] = lo, hi, status, reason
        out["seconds"][i] = time.perf_counter() - t0
        out["evaluations"] += 1
    return out
