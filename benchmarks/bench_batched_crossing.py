"""Cost of the singularity-crossing check in the batched sweep evaluation (issue 22): designs/s of
explore.objectives.evaluate_batch for B with and without BatchEvaluator.maps_and_straddles, in one run, and
where the time goes (LFNI maps with and without the sign bits of the same pass, the sign kernel on
the whole grid that a design with a crossing among its reachable poses needs, the straddle masks
(analysis.crossing.design_straddles), the worst-best summary).

Run:  python benchmarks/bench_batched_crossing.py [--designs 256] [--repeats 5]
The machine is shared: compare the rows of one run (the two variants alternate).
"""

from __future__ import annotations

import argparse
import time

import numpy as np


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--model", default="B")
    ap.add_argument("--designs", type=int, default=256)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()

    from redkin.analysis.crossing import design_grid_signs_T, design_straddles
    from redkin.analysis.workspace import distance_lfni_grid_T
    from redkin.design import design_problem
    from redkin.design import evaluators
    from redkin.explore import batched
    from redkin.explore.objectives import evaluate_batch
    from redkin.io import load_model

    model = load_model(args.model)
    problem = design_problem(model)
    rng = np.random.default_rng(0)
    X = problem.lower + rng.random((args.designs, problem.lambda0.size)) * (problem.upper - problem.lower)
    names = ("gfni", "reach")
    checked = evaluators.BatchEvaluator.maps_and_straddles

    def run(check: bool) -> float:
        evaluators.BatchEvaluator.maps_and_straddles = checked if check else (lambda self, X: (self.maps(X), None))
        try:
            t0 = time.perf_counter()
            evaluate_batch("bench", model, X, names, names)
            return time.perf_counter() - t0
        finally:
            evaluators.BatchEvaluator.maps_and_straddles = checked

    run(True), run(False)  # compile and warm
    times = {False: [], True: []}
    for _ in range(args.repeats):
        for check in (False, True):
            times[check].append(run(check))
    best = {k: min(v) for k, v in times.items()}
    print(f"{args.model}: {args.designs} designs x {problem.grid.size} samples, best of {args.repeats}")
    print(f"  without the crossing check: {args.designs / best[False]:10.1f} designs/s")
    print(f"  with the crossing check:    {args.designs / best[True]:10.1f} designs/s "
          f"(+{100 * (best[True] / best[False] - 1):.1f} % time)")
    fast = evaluators.BatchEvaluator.of(problem, names)
    A, B = fast.points(X)
    parts = {}
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        fast.maps(X)
        t1 = time.perf_counter()
        L, bits = distance_lfni_grid_T(model, problem.grid.axes, A, B, fast.tables, signs=True)
        t2 = time.perf_counter()
        design_grid_signs_T(model, problem.grid.axes, A, B, fast.subsets, within_strokes=True)
        t3 = time.perf_counter()
        S = design_straddles(model, problem.grid.axes, A, B, fast.subsets, problem.window_samples, bits)
        t4 = time.perf_counter()
        batched.batch_map_values(problem, L, names, S)
        t5 = time.perf_counter()
        for k, v in zip(("LFNI maps", "LFNI maps + sign bits", "grid signs alone", "straddle masks", "worst-best summary"),
                        (t1 - t0, t2 - t1, t3 - t2, t4 - t3, t5 - t4)):
            parts[k] = min(parts.get(k, np.inf), v)
    for k, v in parts.items():
        print(f"  {k:20s} {1e3 * v:9.2f} ms")

if __name__ == "__main__":
    main()
