"""GFNI-based optimum design (paper Sec. 3.1, Eqs. 30-32).

    min_lambda GFNI(lambda)   s.t.  lower <= lambda <= upper          Eq. (30)

lambda = [|a1|, |a2|, |b1|, |b2|] / l0 of the symmetric RPU-UPR-2UPU family
(:func:`redkin.cases.paper.family_points`); l0, l, Theta, stroke, grid and window
are settings of the :class:`DesignProblem` (Eq. 31). GFNI is piecewise smooth
(a max over window samples, a min over windows), so the local method is
derivative-free (Nelder-Mead within the bounds, started at lambda0 as the paper
started fmincon), and the global one is SciPy's differential evolution, whose
whole population is evaluated in one batched call.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from .. import validate
from ..errors import InputError, NoUsableDataError, require_memory
from ..analysis.fused import fused_frames
from ..analysis.indices import counterpart_subsets
from ..kernels.backend import compiled
from ..model import Manipulator, WorkspaceSettings
from ..cases.paper import PAPER_L0, PAPER_STROKE, PAPER_TOOL_LENGTH, PAPER_WORKSPACE, family_points, from_design_vector
from ..analysis.workspace import (
    PoseGrid, chunk_bytes, evaluate_poses_T, pose_evaluation_from_T, sliding_worst, workspace_bytes_per_sample,
    worst_best,
)
from .variables import DesignVariables

LAMBDA0 = np.array([0.6, 0.4, 1.2, 0.7])  # initial design, the paper's Ref. [16]
LAMBDA_PAPER = np.array([0.90, 0.60, 1.54, 0.40])  # the optimum the paper reports, Eq. (32)


def derived_name(name: str, suffix: str, limit: int = 64) -> str:
    """``name + suffix`` (e.g. 'B-optimum'), a valid model name (model.NAME_RULE) also when ``name`` is
    already near the length limit: the name is then cut and an 8-digit hash of the whole of it keeps
    two long names apart ('<first characters>-<sha256[:8]><suffix>', exactly ``limit`` characters)."""
    import hashlib

    if len(name) + len(suffix) <= limit:
        return name + suffix
    digest = hashlib.sha256(name.encode("utf-8")).hexdigest()[:8]
    return f"{name[:limit - len(suffix) - 9]}-{digest}{suffix}"


#: What the local optimiser sees for GFNI = +inf (every window holds an unreachable sample):
#: a finite plateau above any reachable design's GFNI keeps Nelder-Mead's arithmetic finite.
INFEASIBLE = 1e3

#: Upper bound of ``maxiter`` (iterations of Nelder-Mead or generations of differential evolution).
MAX_ITERATIONS = 10**6

#: Design x grid samples evaluated in one batch by :meth:`DesignProblem.gfni_values` (a
#: population is streamed through in batches of this many samples, bounding the memory).
DESIGN_BATCH_SAMPLES = 1 << 17


#: Bytes per design x grid sample of the compiled :meth:`DesignProblem.lfni_maps`: the map only (the
#: vectorised kernel works on the grid axes, blocks of poses at a time), and a fixed overhead.
COMPILED_DESIGN_BYTES_PER_SAMPLE = 8
COMPILED_DESIGN_OVERHEAD = 8192


def design_bytes_per_sample(m: int = 4, n: int = 3) -> int:
    """Peak bytes per design x grid sample of :meth:`DesignProblem.lfni_maps`: the workspace
    evaluation plus the per-sample joint centres A, B (2 x 3 m floats) and the tiled poses
    (n floats): 648 B for the paper family against a tracemalloc peak of 542 B. The compiled
    path needs only the map (:data:`COMPILED_DESIGN_BYTES_PER_SAMPLE`)."""
    if compiled():
        return COMPILED_DESIGN_BYTES_PER_SAMPLE
    s = len(counterpart_subsets(m, n))
    return workspace_bytes_per_sample(m, n, s) + 8 * (2 * 3 * m + n)


def design_bytes(designs: int, samples: int) -> float:
    """Estimated peak memory [bytes] of the LFNI maps of ``designs`` designs on ``samples`` grid samples
    (the compiled path: the maps; per design its joint centres A, B (2 x 12 floats), its scaled lambdas
    (4) and 2 floats of temporaries, 240 B against a tracemalloc peak of 240 B on a one-sample grid; and
    the kernel's scratch per thread, ``kernels.lfni_zbg.task_scratch_bytes``)."""
    if compiled():
        from ..kernels.backend import threads
        from ..kernels.lfni_zbg import task_scratch_bytes

        return (float(designs) * samples * COMPILED_DESIGN_BYTES_PER_SAMPLE + 8.0 * (2 * 12 + 4 + 2) * designs
                + COMPILED_DESIGN_OVERHEAD + threads() * task_scratch_bytes(4, 6))
    return float(designs) * samples * design_bytes_per_sample() + chunk_bytes(designs * samples)


def crossing_design_bytes(designs: int, samples: int, m: int = 4, n: int = 3) -> float:
    """Memory [bytes] the singularity-crossing check adds to :func:`design_bytes`: per design x sample
    the s determinant signs (int8) and its window's straddle flag (bool), and one design's cuts at a
    time (analysis.crossing.crossing_bytes_per_sample)."""
    from ..analysis.crossing import crossing_bytes_per_sample

    s = len(counterpart_subsets(m, n))
    return float(designs) * samples * (s + 1) + samples * crossing_bytes_per_sample(s, n)


def _family_points_fast(lams: np.ndarray, l0: float) -> tuple[np.ndarray, np.ndarray]:
    """:func:`redkin.cases.paper.family_points` of lams (D, 4), the same numbers written in place (a hot path
    of the design search); bad input goes to family_points for its error."""
    if not (np.isfinite(lams).all() and (lams > 0).all()):
        return family_points(lams, l0)
    v = np.round(lams * l0, 12)  # as family_points: 0.6 * 0.5 -> 0.3
    A, B = np.zeros((lams.shape[0], 4, 3)), np.zeros((lams.shape[0], 4, 3))
    for X, (u, w) in ((A, (v[:, 0], v[:, 1])), (B, (v[:, 2], v[:, 3]))):
        X[:, 0, 1], X[:, 1, 0], X[:, 2, 1], X[:, 3, 0] = u, -w, -u, w
    return A, B


@dataclass(frozen=True, eq=False)
class DesignProblem:
    """Settings of Eq. (30)-(31). Bounds default to [0.5, 1.5] x lambda0 (conventions.md)."""

    lambda0: np.ndarray = field(default_factory=lambda: LAMBDA0.copy())
    lower: np.ndarray | None = None
    upper: np.ndarray | None = None
    l0: float = PAPER_L0
    tool_length: float = PAPER_TOOL_LENGTH
    stroke: tuple = PAPER_STROKE
    theta: np.ndarray | None = None
    grid: PoseGrid = field(default_factory=lambda: PoseGrid.from_settings(PAPER_WORKSPACE))
    window: np.ndarray = field(default_factory=lambda: PAPER_WORKSPACE.window.copy())
    max_memory: int | str | None = None

    def __post_init__(self):
        lam0 = validate.finite_array(self.lambda0, "start", 4, "(4,) lambda")
        if lam0.shape != (4,) or (lam0 <= 0).any():
            raise InputError(f"start: lambda0 must be 4 positive ratios, got {lam0.tolist()}")
        lo = 0.5 * lam0 if self.lower is None else validate.finite_array(self.lower, "bounds lower", 4, "(4,)")
        hi = 1.5 * lam0 if self.upper is None else validate.finite_array(self.upper, "bounds upper", 4, "(4,)")
        if lo.shape != (4,) or hi.shape != (4,):
            raise InputError("bounds: expected 4 lower and 4 upper values")
        if (lo > hi).any():
            k = int(np.argmax(lo > hi))
            raise InputError(f"bounds: lower > upper for lambda_{k + 1} ({lo[k]} > {hi[k]})")
        if (lo <= 0).any():
            raise InputError(f"bounds: lambda must stay > 0, got lower {lo.tolist()}")
        if ((lam0 < lo) | (lam0 > hi)).any():
            raise InputError(f"start: lambda0 {lam0.tolist()} lies outside the bounds [{lo.tolist()}, {hi.tolist()}]")
        if not isinstance(self.grid, PoseGrid) or self.grid.n != 3:
            raise InputError("grid: expected a PoseGrid over (z, beta, gamma) (3 coordinates)")
        G = self.grid.size
        self.grid.require_memory(design_bytes(1, G) / G, "the design grid", self.max_memory)  # one design, before any allocation
        object.__setattr__(self, "lambda0", lam0)
        object.__setattr__(self, "lower", lo)
        object.__setattr__(self, "upper", hi)
        object.__setattr__(self, "window_samples", self.grid.window_samples(self.window))
        object.__setattr__(self, "_template", self.model(lam0))  # legs, joints, stroke shared by every design
        object.__setattr__(self, "_points", self.grid.points().reshape(-1, self.grid.n))

    window_samples: np.ndarray = field(init=False, repr=False)
    _template: Manipulator = field(init=False, repr=False)
    _points: np.ndarray = field(init=False, repr=False)

    def model(self, lam, name: str = "design") -> Manipulator:
        """The manipulator of design vector lam (4,)."""
        ws = WorkspaceSettings(self.grid.lower, self.grid.upper, self.grid.step, self.window)
        return from_design_vector(
            lam, self.l0, name=name, tool_length=self.tool_length, stroke=self.stroke, theta=self.theta, workspace=ws
        )

    def lfni_maps(self, lams) -> np.ndarray:
        """LFNI on the grid for designs lams (D, 4): (D, *grid.shape), +inf where unreachable."""
        return self.maps(lams, straddles=False)[0]

    def maps(self, lams, straddles: bool = True) -> tuple[np.ndarray, np.ndarray | None]:
        """(LFNI (D, *grid.shape), +inf where unreachable; straddle (D, *window positions) bool, the
        windows that straddle a singularity crossing by ``workspace.gfni``'s rule (analysis.crossing),
        None when not ``straddles``) for designs lams (D, 4).

        All D x G samples go through the kernels in one pose-last batch, each sample carrying
        its design's joint centres; the NumPy path takes the determinant signs from the same state.
        """
        from ..analysis.crossing import design_straddles, straddling_of_signs

        lams = np.atleast_2d(np.asarray(lams, float))
        D, G = lams.shape[0], self._points.shape[0]
        model = self._template
        need = design_bytes(D, G) + (crossing_design_bytes(D, G, model.m, model.n) if straddles else 0.0)
        require_memory(need, f"the LFNI maps of {D} designs x {G} grid samples", plural=True, limit=self.max_memory)
        subsets = counterpart_subsets(model.m, model.n)
        if self._compiled_path():  # the fused value-only kernels (equal bit for bit, tested)
            A, B = _family_points_fast(lams, self.l0)
            L, bits = self._maps_compiled(A, B, subsets, straddles)
            if not straddles:
                return L, None
            return L, design_straddles(model, self.grid.axes, A, B, subsets, self.window_samples, bits)
        A, B = family_points(lams, self.l0)  # (D, 4, 3)
        per_sample = lambda X: np.repeat(np.moveaxis(X, 0, -1), G, axis=-1)  # (4, 3, D*G)
        pT = np.tile(self._points.T, (1, D))
        signs = np.empty((len(subsets), D * G), np.int8) if straddles else None
        out = evaluate_poses_T(model, pT, subsets, A=per_sample(A), B=per_sample(B), signs=signs)
        L = pose_evaluation_from_T(subsets, *out, (D,) + self.grid.shape).lfni
        signs = None if signs is None else np.moveaxis(signs.reshape(len(subsets), D, G), 1, 0)
        if signs is None:
            return L, None
        return L, straddling_of_signs(signs, self.grid.shape, self.window_samples, lead=1)

    def gfni_values(self, lams) -> np.ndarray:
        """GFNI (D,) of designs lams (D, 4); +inf where no window is reachable and free of a
        singularity crossing (the windows :meth:`maps` says straddle one are left out).

        The designs go through :meth:`maps` in batches of about DESIGN_BATCH_SAMPLES
        design x grid samples, so a population of any size needs bounded memory.
        """
        lams = np.atleast_2d(np.asarray(lams, float))
        per = max(1, DESIGN_BATCH_SAMPLES // self._points.shape[0])
        out = np.empty(lams.shape[0])
        compiled_path = self._compiled_path()
        for lo in range(0, lams.shape[0], per):
            maps, straddle = self.maps(lams[lo:lo + per])
            if compiled_path:  # the compiled worst-best minimum of the maps (kernels.gfni_compiled; exact)
                from ..kernels.gfni_compiled import worst_best_min_3d

                out[lo:lo + per] = worst_best_min_3d(maps, *map(int, self.window_samples), straddle)
                continue
            maps = np.where(np.isnan(maps), np.inf, maps)  # NaN is no value: never a minimum
            worst = np.where(straddle, np.inf, sliding_worst(maps, self.window_samples, axes=range(1, maps.ndim)))
            out[lo:lo + per] = worst.reshape(worst.shape[0], -1).min(axis=1)
        return out

    def _compiled_path(self) -> bool:
        model = self._template
        return compiled() and fused_frames(model)

    def _maps_compiled(self, A, B, subsets, signs: bool):
        """(LFNI (D, *grid.shape), sign bits (D, s) or None) by the compiled kernels from the designs'
        joint centres A, B (D, 4, 3): the value-only LFNI of every design on the grid axes
        (``workspace.distance_lfni_grid_T``, the vectorised z-beta-gamma kernel, exact: the reference's
        operations; equal to the NumPy path bit for bit, tested) and (``signs``) the determinant signs
        that occur at each design's reachable poses, from the same pass (analysis.crossing.design_straddles)."""
        from ..analysis.workspace import distance_lfni_grid_T, model_kernel_tables

        model = self._template
        tables = model_kernel_tables(model, subsets)
        out = distance_lfni_grid_T(model, self.grid.axes, A, B, tables, signs=signs)
        L, S = out if signs else (out, None)
        return L.reshape((A.shape[0],) + self.grid.shape), S

    def gfni(self, lam):
        """GFNIResult (value, window, ties) of one design (the straddling windows left out)."""
        maps, straddle = self.maps(lam)
        return worst_best(maps[0], self.grid, self.window_samples, straddle[0])


@dataclass(frozen=True, eq=False)
class DesignResult:
    """Outcome of :func:`optimize_design`.

    lam (4,), gfni (float), window lower/upper (n,), ties, evaluations (GFNI evaluations),
    seconds (wall time), history ((k, 2): evaluation count, best GFNI so far), method, seed,
    message, start_gfni.
    """

    lam: np.ndarray
    gfni: float
    lower: np.ndarray
    upper: np.ndarray
    ties: np.ndarray
    evaluations: int
    seconds: float
    history: np.ndarray
    method: str
    seed: int | None
    message: str
    start: np.ndarray
    start_gfni: float


class _Recorder:
    """Counts evaluations and keeps the best-so-far history; optional progress callback."""

    def __init__(self, problem: DesignProblem, progress=None):
        self.problem, self.progress = problem, progress
        self.evaluations, self.best, self.best_lam = 0, np.inf, None
        self.history: list[tuple[int, float]] = []

    def batch(self, lams: np.ndarray) -> np.ndarray:
        values = self.problem.gfni_values(lams)
        for lam, v in zip(lams, values):
            self.evaluations += 1
            if v < self.best:
                self.best, self.best_lam = float(v), np.array(lam)
        self.history.append((self.evaluations, self.best))
        if self.progress is not None:
            self.progress(len(lams), self.best)
        return values


def optimize_design(
    problem: DesignProblem | None = None,
    method: str = "local",
    seed: int | None = 0,
    maxiter: int | None = None,
    progress=None,
    polish: int = 600,
    popsize: int = 15,
) -> DesignResult:
    """Minimise GFNI over lambda within the bounds (Eq. 30).

    method : "local" (Nelder-Mead from lambda0 within the bounds) or "global"
        (differential evolution, population evaluated in one batched call per
        generation, then a Nelder-Mead polish of the best member).
    seed : seeds the global method (numpy Generator); recorded in the result.
    progress : optional callable(evaluations_done_now, best_so_far).
    polish : Nelder-Mead iterations of the global method's polish (per restart).
    popsize : the global method's population per design variable (scipy's popsize).
    problem : a :class:`DesignProblem` (lambda) or a :class:`ModelDesignProblem` (a model's [design]).
    """
    from scipy.optimize import differential_evolution, minimize  # here, not at import: scipy.optimize takes ~0.9 s (sweep, pareto never need it)
    problem = DesignProblem() if problem is None else problem
    if not isinstance(problem, (DesignProblem, ModelDesignProblem)):
        raise InputError(f"problem: expected a DesignProblem, got {type(problem).__name__}")
    if not isinstance(method, str) or method not in ("local", "global"):
        raise InputError(f"method: expected 'local' or 'global', got {method!r}")
    if maxiter is not None:
        maxiter = validate.count(maxiter, "maxiter", 1, MAX_ITERATIONS)
    if seed is not None:
        seed = validate.seed_value(seed)
    polish = validate.count(polish, "polish", 1, MAX_ITERATIONS)
    rec = _Recorder(problem, progress)
    bounds = list(zip(problem.lower, problem.upper))
    t0 = time.perf_counter()
    start_gfni = float(rec.batch(problem.lambda0[None])[0])
    if method == "local" and not np.isfinite(start_gfni):
        # GFNI = +inf at the start: Nelder-Mead would only see the INFEASIBLE plateau
        if isinstance(problem, ModelDesignProblem):
            start = ", ".join(f"{n} = {v:.6g}" for n, v in zip(problem.names, problem.lambda0))
            raise InputError(
                f"start: GFNI is +inf at the [design.variables] defaults ({start}): {problem.infeasibility(problem.lambda0)}; "
                "the local method needs a feasible start: change the defaults or the [design.constraints] "
                "in the model file, or use the global method (--method global)"
            )
        raise InputError(
            f"start: GFNI is +inf at lambda0 = {np.round(problem.lambda0, 6).tolist()} (every window of the grid holds "
            "an unreachable sample); the local method needs a feasible start: choose another start (--start) "
            "or use the global method (--method global)"
        )

    def scalar(lam):
        v = float(rec.batch(np.clip(lam, problem.lower, problem.upper)[None])[0])
        return v if np.isfinite(v) else INFEASIBLE

    def nelder_mead(x0, iters, restarts=6):
        """Nelder-Mead within the bounds, restarted from its best point with a fresh, smaller
        simplex while that still improves (GFNI's kinks stall a single run)."""
        span, best, res = problem.upper - problem.lower, None, None
        for size in np.geomspace(0.1, 0.005, restarts):
            step = size * span
            vertices = [x0] + [
                x0 + np.where(x0 + step * e <= problem.upper, 1, -1) * step * e for e in np.eye(x0.size)
            ]
            res = minimize(
                scalar, x0, method="Nelder-Mead", bounds=bounds,
                options=dict(maxiter=iters, initial_simplex=np.array(vertices), xatol=1e-5, fatol=1e-9),
            )
            if best is not None and res.fun >= best - 1e-12:
                break
            best, x0 = res.fun, np.clip(res.x, problem.lower, problem.upper)
        return res

    if method == "local":
        res = nelder_mead(problem.lambda0, maxiter or 2000)
        message = str(res.message)
    else:
        def population(x):  # x (k, S) -> (S,)
            v = rec.batch(np.asarray(x).T)
            return np.where(np.isfinite(v), v, INFEASIBLE)

        res = differential_evolution(
            population, bounds, vectorized=True, updating="deferred", seed=np.random.default_rng(seed),
            maxiter=maxiter or 200, popsize=validate.count(popsize, "popsize", 1, 1000), tol=1e-8, atol=0, polish=False, x0=problem.lambda0,
        )
        if rec.best_lam is None:
            why = ("every window holds an unreachable sample" if not isinstance(problem, ModelDesignProblem) else
                   "a refused geometry, a violated [design.constraints] entry or no reachable window; at the "
                   f"defaults: {problem.infeasibility(problem.lambda0)}")
            raise NoUsableDataError(
                f"optimize (global): no feasible design in {rec.evaluations} evaluations within the bounds "
                f"{np.round(problem.lower, 6).tolist()} .. {np.round(problem.upper, 6).tolist()} "
                f"(GFNI = +inf everywhere: {why})"
            )
        polished = nelder_mead(np.clip(rec.best_lam, problem.lower, problem.upper), polish)
        message = f"differential evolution: {res.message}; Nelder-Mead polish: {polished.message}"
    seconds = time.perf_counter() - t0
    lam = rec.best_lam if rec.best_lam is not None else problem.lambda0
    best = problem.gfni(lam)
    return DesignResult(
        lam=lam, gfni=best.value, lower=best.lower, upper=best.upper, ties=best.ties,
        evaluations=rec.evaluations, seconds=seconds, history=np.array(rec.history), method=method,
        seed=seed if method == "global" else None, message=message, start=problem.lambda0, start_gfni=start_gfni,
    )


def flatness(problem: DesignProblem, lam, radius: float = 0.01, samples: int = 200, seed: int = 0) -> dict:
    """How flat GFNI is around lam: GFNI of random designs within +-radius (relative) of lam."""
    if not isinstance(problem, DesignProblem):
        raise InputError(f"problem: expected a DesignProblem, got {type(problem).__name__}")
    lam = validate.finite_array(lam, "lambda", 4, "(4,) lambda")
    if lam.shape != (4,) or (lam <= 0).any():
        raise InputError(f"lambda: expected 4 positive ratios, got {lam.tolist()}")
    try:
        ok = not isinstance(radius, (bool, np.bool_)) and bool(0 < radius < 1)
    except TypeError:
        ok = False
    if not ok:
        raise InputError(f"radius: expected a relative radius in (0, 1), got {radius!r}")
    samples = validate.count(samples, "samples", 1, 10**6)
    rng = np.random.default_rng(validate.seed_value(seed))
    pert = lam * (1 + rng.uniform(-radius, radius, size=(samples, 4)))
    pert = np.clip(pert, problem.lower, problem.upper)
    v = problem.gfni_values(pert)
    base = float(problem.gfni_values(lam[None])[0])
    finite = v[np.isfinite(v)]
    return {
        "radius": radius, "samples": samples, "seed": seed, "gfni": base,
        "min": float(finite.min()) if finite.size else float("inf"),
        "max": float(finite.max()) if finite.size else float("inf"),
        "infeasible": int(np.sum(~np.isfinite(v))),
    }


# ---------------------------------------------------------------- design variables of a model file (issue #11)


@dataclass(frozen=True, eq=False)
class ModelDesignProblem:
    """min_x GFNI(model(x)) s.t. lower <= x <= upper and the [design.constraints] (issue #11).

    model : the Manipulator whose ``design["variables"]`` name the variables x (k,) (defaults, bounds);
    build : callable x (k,) -> Manipulator, the model with the variables applied
        (:class:`redkin.design.variables.DesignVariables`: it edits the model objects the variables name);
        a geometry it refuses (InputError) is an infeasible design (GFNI = +inf), never a stop.
    Each design is evaluated on the model's whole grid in one vectorised call; a population
    goes through design by design (every design is a different model).
    Constraints: ``min_reachable`` (fraction of the box reachable), ``max_travel`` (largest
    actuator travel max q - min q over the reachable samples) and ``max_lfni`` (largest LFNI at a
    reachable sample: the distance to singularity); a violated one gives +inf.
    Offers the interface :func:`optimize_design` uses (lambda0, lower, upper, gfni_values, gfni, model).
    """

    base: Manipulator
    build: object
    max_memory: int | str | None = None

    def __post_init__(self):
        if not isinstance(self.base, Manipulator):
            raise InputError(f"model: expected a Manipulator, got {type(self.base).__name__}")
        variables = self.base.design.get("variables")
        if not variables:
            raise InputError(f"model {self.base.name!r}: no [design.variables] table: nothing to optimise")
        if self.base.workspace is None:
            raise InputError(f"model {self.base.name!r}: no [workspace] settings: GFNI needs a grid and a window")
        names = tuple(variables)
        get = lambda k: np.array([float(variables[v][k]) for v in names])  # noqa: E731
        grid = PoseGrid.from_settings(self.base.workspace)
        object.__setattr__(self, "names", names)
        object.__setattr__(self, "lambda0", get("default"))
        object.__setattr__(self, "lower", get("lower"))
        object.__setattr__(self, "upper", get("upper"))
        object.__setattr__(self, "constraints", dict(self.base.design.get("constraints", {})))
        object.__setattr__(self, "grid", grid)
        object.__setattr__(self, "window_samples", grid.window_samples(self.base.workspace.window))

    names: tuple = field(init=False, repr=False)
    lambda0: np.ndarray = field(init=False, repr=False)
    lower: np.ndarray = field(init=False, repr=False)
    upper: np.ndarray = field(init=False, repr=False)
    constraints: dict = field(init=False, repr=False)
    grid: PoseGrid = field(init=False, repr=False)
    window_samples: np.ndarray = field(init=False, repr=False)

    def model(self, x, name: str = "design") -> Manipulator:
        """The manipulator of design x (k,) (InputError when the geometry is refused)."""
        x = np.asarray(x, float)
        if x.shape != self.lambda0.shape or not np.isfinite(x).all():
            raise InputError(f"design: expected {self.lambda0.size} finite values ({', '.join(self.names)}), got {x.tolist()}")
        return self.build(x).replace(name=name)

    def evaluate(self, x):
        """(lfni map on the grid (+inf where unreachable or a constraint fails everywhere), constraint report)."""
        return self._evaluate(x)[:2]

    def _evaluate(self, x):
        """:meth:`evaluate` and the windows that straddle a singularity crossing ((*window positions)
        bool: the workspace map's ``crossing.straddling``, the rule ``workspace.gfni`` leaves out; None
        for a refused geometry)."""
        from ..analysis.workspace import evaluate_workspace

        try:
            wmap = evaluate_workspace(self.model(x), self.grid, self.max_memory)
        except InputError as exc:
            if type(exc).__name__ == "ResourceLimitError":
                raise
            return None, {"refused": str(exc)}, None
        lfni = np.where(np.isnan(wmap.lfni), np.inf, wmap.lfni)
        report = {"reachable": wmap.reachable_fraction}
        ok = True
        if "max_travel" in self.constraints:
            q = wmap.q[wmap.reachable]
            report["travel"] = float((q.max(axis=0) - q.min(axis=0)).max()) if q.size else 0.0
            ok &= report["travel"] <= self.constraints["max_travel"]
        ok &= self._map_constraints(report, lfni)
        report["feasible"] = bool(ok)
        straddle = wmap.crossing.straddling(self.window_samples)
        return (lfni if ok else np.full_like(lfni, np.inf)), report, straddle

    def infeasibility(self, x) -> str:
        """Why design x (k,) has GFNI = +inf, in one clause: the loader's refusal, the violated
        [design.constraints] with their values, or no window of reachable samples free of a
        singularity crossing ('' when finite)."""
        lfni, report, straddle = self._evaluate(np.asarray(x, float))
        if lfni is None:
            return f"the geometry is refused ({report['refused']})"
        if not report["feasible"]:
            keys = {"min_reachable": "reachable", "max_travel": "travel", "max_lfni": "max_lfni"}
            broken = [
                f"{c} = {limit:g} violated ({keys[c]} {report[keys[c]]:.4g})"
                for c, limit in self.constraints.items()
                if (report[keys[c]] < limit if c == "min_reachable" else report[keys[c]] > limit)
            ]
            return "; ".join(broken)
        res = worst_best(lfni, self.grid, self.window_samples, straddle)
        if not np.isfinite(res.value):
            across = (f" or straddles a singularity crossing ({res.straddling} reachable windows left out)"
                      if res.straddling else "")
            return (f"every window of the grid holds an unreachable sample{across} "
                    f"(reachable fraction {report['reachable']:.3f})")
        return ""

    def gfni_values(self, X) -> np.ndarray:
        """GFNI (D,) of designs X (D, k); +inf for a refused geometry, a violated constraint, or no
        reachable window free of a singularity crossing. Designs that the batched evaluator serves
        (:mod:`redkin.design.evaluators`: the LFNI maps from the design's arrays, no model built) take it,
        the others are built one by one (:meth:`_evaluate`); the same values bit for bit (tested)."""
        X = np.atleast_2d(np.asarray(X, float))
        out = np.full(X.shape[0], np.inf)
        rest = np.ones(X.shape[0], bool)
        if self._batch_evaluator is not None:
            served, L, straddle = self._batch_evaluator.batch(X)
            for d, i in enumerate(np.flatnonzero(served)):
                out[i] = self._map_gfni(L[d], None if straddle is None else straddle[d])
            rest = ~served
        for i in np.flatnonzero(rest):
            lfni, _, straddle = self._evaluate(X[i])
            if lfni is not None:
                out[i] = worst_best(lfni, self.grid, self.window_samples, straddle).value
        return out

    @cached_property
    def _batch_evaluator(self):
        """The batched evaluator of this problem's designs, or None: the per-design path (a constraint on the
        actuator travel needs the joint values, which the LFNI maps do not carry)."""
        from .evaluators import BatchEvaluator

        return None if "max_travel" in self.constraints else BatchEvaluator.of(self, ("gfni",))

    def _map_constraints(self, report: dict, lfni) -> bool:
        """Whether the constraints an LFNI map decides hold: ``min_reachable`` on ``report["reachable"]``,
        ``max_lfni`` on the largest finite LFNI of lfni (any shape, +inf where unreachable), written into
        report (``max_travel`` needs the actuator values: :meth:`_evaluate`'s)."""
        ok = True
        if "min_reachable" in self.constraints:
            ok &= report["reachable"] >= self.constraints["min_reachable"]
        if "max_lfni" in self.constraints:
            finite = lfni[np.isfinite(lfni)]
            report["max_lfni"] = float(finite.max()) if finite.size else float("inf")
            ok &= report["max_lfni"] <= self.constraints["max_lfni"]
        return ok

    def _map_gfni(self, L, straddle) -> float:
        """GFNI of one design from its LFNI map L (G,) (+inf where unreachable) as :meth:`gfni_values` takes it
        from the built design: the reachable fraction (the poses of finite LFNI) and the map's constraints
        (:meth:`_map_constraints`, :meth:`_evaluate`'s), then worst-best (Eq. 29)."""
        if not self._map_constraints({"reachable": float(np.mean(np.isfinite(L)))}, L):
            return np.inf
        return worst_best(L.reshape(self.grid.shape), self.grid, self.window_samples, straddle).value

    def gfni(self, x):
        """GFNIResult (value, window, ties) of one design (+inf, no window, when infeasible), the
        windows that straddle a singularity crossing left out as in ``workspace.gfni``."""
        lfni, _, straddle = self._evaluate(np.asarray(x, float))
        if lfni is None:
            return worst_best(np.full(self.grid.shape, np.inf), self.grid, self.window_samples)
        return worst_best(lfni, self.grid, self.window_samples, straddle)

    def active_constraints(self, x, step: float = 1e-2) -> list[str]:
        """The [design.constraints] that hold at x but fail a step of ``step`` x (upper - lower) away
        along one variable (inside the bounds): 'min_reachable (0.905 at x; elbow_radius + 1 % gives
        0.897)'. Two designs per variable are evaluated (none without constraints)."""
        x = np.asarray(x, float)
        if not self.constraints:
            return []
        _, here = self.evaluate(x)
        if not here.get("feasible", False):
            return []
        keys = {"min_reachable": "reachable", "max_travel": "travel", "max_lfni": "max_lfni"}
        ok = lambda c, rep: (rep[keys[c]] >= self.constraints[c]) if c == "min_reachable" else (rep[keys[c]] <= self.constraints[c])  # noqa: E731
        out = {}
        for k, name in enumerate(self.names):
            for sign in (1.0, -1.0):
                y = x.copy()
                y[k] = np.clip(x[k] + sign * step * (self.upper[k] - self.lower[k]), self.lower[k], self.upper[k])
                if y[k] == x[k]:
                    continue
                _, rep = self.evaluate(y)
                for c in self.constraints:
                    if c not in out and keys[c] in rep and not ok(c, rep):
                        out[c] = (f"{c} ({here[keys[c]]:.4g} at the optimum; {name} {'+' if sign > 0 else '-'} "
                                  f"{100 * step:g} % of its range gives {rep[keys[c]]:.4g}, limit {self.constraints[c]:g})")
        return list(out.values())

    def active_bounds(self, x, rtol: float = 1e-3) -> list[str]:
        """'name = lower' / 'name = upper' for each variable within rtol x (upper - lower) of a bound."""
        x = np.asarray(x, float)
        tol = rtol * (self.upper - self.lower)
        out = [f"{n} at its lower bound {lo:g}" for n, v, lo, t in zip(self.names, x, self.lower, tol) if v - lo <= t]
        return out + [f"{n} at its upper bound {hi:g}" for n, v, hi, t in zip(self.names, x, self.upper, tol) if hi - v <= t]


def design_problem(model: Manipulator, max_memory=None) -> ModelDesignProblem:
    """The :class:`ModelDesignProblem` of a model's [design] table, each design built by
    :class:`redkin.design.variables.DesignVariables` (its paths resolved once, here)."""
    return ModelDesignProblem(model, DesignVariables(model), max_memory)
