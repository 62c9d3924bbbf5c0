"""Memory estimates of the analyses against the measured peak (issue 9, item 7).

Run:  python benchmarks/memory_estimates.py
For each analysis, on a few sizes: the estimate the memory guard checks before allocating
(workspace_bytes, monte_carlo_bytes, trajectory_bytes, design_bytes) beside the tracemalloc
peak of the run (NumPy reports its buffers to tracemalloc), and the ratio estimate / peak, which
should stay in [1, 2). Last, what the guard says for `gfni A --step 0.001` (not run: ~48 GiB) and
for an astronomically fine step, and how long it takes to say it.
"""

from __future__ import annotations

import time
import tracemalloc

import numpy as np

from redkin import load_model
from redkin.analysis.control import control_bytes_per_sample, control_modes
from redkin.design import DesignProblem, design_bytes
from redkin.errors import ResourceLimitError
from redkin.analysis.monte_carlo import monte_carlo_bytes, simulate_workspace
from redkin.analysis.trajectory import simulate_trajectory, trajectory_bytes
from redkin.cases.paper import paper_strategies, paper_trajectory
from redkin.analysis.workspace import GFNI_BYTES_PER_SAMPLE, PoseGrid, gfni, workspace_bytes


def peak(fn) -> int:
    tracemalloc.start()
    try:
        fn()
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


def row(label, estimate, measured):
    print(f"{label:44s} estimate {estimate / 2**20:9.1f} MiB   peak {measured / 2**20:9.1f} MiB   ratio {estimate / measured:5.2f}")


def main():
    A, B = load_model("A"), load_model("B")
    for step in (0.02, 0.01, 0.005):
        g = PoseGrid(A.workspace.lower, A.workspace.upper, [step] * 3)
        row(f"gfni A, step {step} ({g.size} samples)", workspace_bytes(A, g, GFNI_BYTES_PER_SAMPLE), peak(lambda: gfni(A, g)))
    g = PoseGrid(A.workspace.lower, A.workspace.upper, [0.01] * 3)
    row(f"control modes A, step 0.01 ({g.size} samples)", workspace_bytes(A, g, control_bytes_per_sample(4, 3, 4)),
        peak(lambda: control_modes(A, g)))
    window = ([0.5, -0.1, -0.15], [0.6, 0.0, -0.05])
    for N, D in ((2000, 100), (500, 1000), (5000, 100)):
        row(f"simulate workspace A, {N} poses x {D} draws", monte_carlo_bytes(A, N, D, 3),
            peak(lambda: simulate_workspace(A, window, N, D).summary()))
    S = len(paper_strategies(B))
    for T, R in ((401, 100), (401, 400)):
        t, p = paper_trajectory(window, T)
        row(f"simulate trajectory B, {T} samples x {R} runs", trajectory_bytes(B, T, R, S),
            peak(lambda: simulate_trajectory(B, p, t, runs=R).table()))
    problem = DesignProblem()
    G = problem.grid.size
    for D in (1, 7, 60):
        lams = problem.lambda0 * np.random.default_rng(0).uniform(0.95, 1.05, (D, 4))
        row(f"design LFNI maps, {D} designs x {G} samples", design_bytes(D, G), peak(lambda: problem.lfni_maps(lams)))
    from redkin.kernels import set_backend
    from redkin.analysis.workspace import gfni_stream_bytes, gfni_streaming

    for backend in ("numpy", "numba"):  # tracemalloc sees NumPy's buffers, not numba's own (bench_kernels: RSS)
        set_backend(backend)
        for step in (0.01, 0.005):
            g = PoseGrid(B.workspace.lower, B.workspace.upper, [step] * 3)
            w = g.window_samples(B.workspace.window)
            gfni_streaming(B, PoseGrid(B.workspace.lower, B.workspace.upper, [0.05] * 3))  # kernels loaded first
            row(f"streamed gfni B ({backend}), step {step} ({g.size} samples)", gfni_stream_bytes(B, g, w, True),
                peak(lambda: gfni_streaming(B, g)))
        set_backend(None)
    for step in (0.001, 1e-9):
        g = PoseGrid(A.workspace.lower, A.workspace.upper, [step] * 3)
        t0 = time.perf_counter()
        try:
            gfni(A, g)
        except ResourceLimitError as exc:
            print(f"gfni A --step {step}: refused in {1e3 * (time.perf_counter() - t0):.2f} ms: {exc}")


if __name__ == "__main__":
    main()
