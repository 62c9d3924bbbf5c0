"""GFNI and optimum-design speed (issue 3 targets).

Run:  python benchmarks/bench_gfni.py
1. one GFNI evaluation of B on the paper grid (15 x 9 x 9), target <= 5 ms;
2. one GFNI evaluation on the dense grid (step 0.01, 71 x 41 x 41), target <= 0.5 s;
3. the global optimisation (differential evolution + polish), target <= 60 s.
Each beside the naive way measured in the same run: a per-pose LFNI loop and a per-window
Python loop (dense grid: timed on a subsample and extrapolated), and for the optimiser a
design-by-design evaluation of one population instead of one batched call.
"""

from __future__ import annotations

import itertools
import time

import numpy as np

from _common import best_time, naive_lfni
from redkin import load_model
from redkin.design import LAMBDA0, DesignProblem, optimize_design
from redkin.analysis.indices import counterpart_subsets
from redkin.analysis.kinematics import inverse_kinematics
from redkin.analysis.workspace import PoseGrid, gfni


def naive_gfni(model, grid, w, subsample=None):
    """Per-pose LFNI loop (stroke check per pose) + per-window max loop; returns (value, seconds)."""
    pts = grid.points().reshape(-1, grid.n)
    subsets = counterpart_subsets(model.m, model.n)
    idx = np.arange(len(pts)) if subsample is None else np.linspace(0, len(pts) - 1, subsample).astype(int)
    t0 = time.perf_counter()
    L = np.full(len(pts), np.inf)
    for k in idx:
        q = inverse_kinematics(model, pts[k])[0]
        if np.all((q >= model.strokes[:, 0]) & (q <= model.strokes[:, 1])):
            L[k] = naive_lfni(model, pts[k], subsets)
    t_pose = (time.perf_counter() - t0) * len(pts) / len(idx)
    L = L.reshape(grid.shape)
    t0 = time.perf_counter()
    best = np.inf
    corners = list(itertools.product(*[range(s - k + 1) for s, k in zip(grid.shape, w)]))
    sub = corners if subsample is None else corners[:: max(1, len(corners) // 2000)]
    for c in sub:
        best = min(best, L[tuple(slice(a, a + k) for a, k in zip(c, w))].max())
    t_win = (time.perf_counter() - t0) * len(corners) / len(sub)
    return best, t_pose + t_win


def line(label, fast, naive, target):
    print(f"{label:38s} redkin {fast * 1e3:9.2f} ms   naive {naive * 1e3:11.1f} ms   ratio {naive / fast:8.1f}x"
          f"   target <= {target * 1e3:g} ms: {'met' if fast <= target else 'NOT met'}", flush=True)


def main():
    B = load_model("B")
    grid = PoseGrid.from_settings(B.workspace)
    w = grid.window_samples(B.workspace.window)
    fast = best_time(lambda: gfni(B, grid), repeat=20)
    value, naive = naive_gfni(B, grid, w)
    assert abs(value - gfni(B, grid)[0].value) < 1e-12, "naive and batched GFNI disagree"
    line(f"GFNI(B), paper grid {grid.shape}", fast, naive, 5e-3)

    dense = PoseGrid(B.workspace.lower, B.workspace.upper, [0.01] * 3)
    wd = dense.window_samples(B.workspace.window)
    fast = best_time(lambda: gfni(B, dense), repeat=5)
    _, naive = naive_gfni(B, dense, wd, subsample=3000)
    line(f"GFNI(B), dense grid {dense.shape}", fast, naive, 0.5)

    problem = DesignProblem()
    pop = LAMBDA0 * np.random.default_rng(0).uniform(0.5, 1.5, size=(60, 4))
    batched = best_time(lambda: problem.gfni_values(pop), repeat=5)
    one_by_one = best_time(lambda: [gfni(problem.model(lam), problem.grid, problem.window) for lam in pop], repeat=3)
    print(f"{'one DE population (60 designs)':38s} batched {batched * 1e3:8.1f} ms   design by design {one_by_one * 1e3:8.1f} ms"
          f"   ratio {one_by_one / batched:5.1f}x", flush=True)
    t0 = time.perf_counter()
    res = optimize_design(problem, "global", seed=0)
    seconds = time.perf_counter() - t0
    naive_est = seconds * one_by_one / batched
    print(f"{'global optimisation (seed 0)':38s} redkin {seconds:9.2f} s    design by design ~{naive_est:7.1f} s (estimated)"
          f"   {res.evaluations} evaluations, GFNI {res.gfni:.6f}   target <= 60 s: {'met' if seconds <= 60 else 'NOT met'}")


if __name__ == "__main__":
    main()
