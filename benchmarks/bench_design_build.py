"""Per-design build time of a model's [design.variables] (issue 21): the variables applied to the model object.

Run:  python benchmarks/bench_design_build.py [--models B,3-PRS-UPS] [--designs 200] [--seed 0]
For each model, random designs within the bounds are built by ``DesignVariables.model`` (the edited
legs, joints and motion rebuilt, then one Manipulator.replace), beside the model-file round trip the
builder made before issue 21 (copy the design's file structure and read it again with model_from_dict:
that part of its cost alone, the edits themselves left out), measured in the same run. Prints wall and
CPU time per design (best of 3 passes: the machine is shared) and their ratio; for a distance-leg model
also the batched joint centres (``DesignVariables.points``) per design.
"""

from __future__ import annotations

import argparse
import copy
import time

import numpy as np

from redkin.design import DesignVariables, design_form  # noqa: E402
from redkin.io import load_model, model_from_dict, model_to_dict  # noqa: E402


def per_design(fn, items, passes: int = 3) -> tuple[float, float]:
    """Best (wall, CPU) time [ms] per item of ``fn`` over ``items``, of ``passes`` passes."""
    best = (np.inf, np.inf)
    for _ in range(passes):
        t0, c0 = time.perf_counter(), time.process_time()
        for item in items:
            fn(item)
        best = min(best, ((time.perf_counter() - t0) / len(items) * 1e3, (time.process_time() - c0) / len(items) * 1e3))
    return best


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--models", default="B,3-PRS-UPS")
    ap.add_argument("--designs", type=int, default=200, help="designs per model (a chain model: a fifth of them)")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    for name in args.models.split(","):
        model = load_model(name)
        variables = DesignVariables(model)
        count = args.designs if variables.batched else max(10, args.designs // 5)
        variables_table = model.design["variables"]
        lo = np.array([v["lower"] for v in variables_table.values()])
        hi = np.array([v["upper"] for v in variables_table.values()])
        X = lo + rng.random((count, lo.size)) * (hi - lo)
        built = [variables.model(x) for x in X]  # also warms every cache
        form = design_form(model)
        docs = [model_to_dict(m, form) for m in built]
        wall, cpu = per_design(variables.model, X)
        wall0, cpu0 = per_design(lambda doc: model_from_dict(copy.deepcopy(doc), "design"), docs)
        print(f"{name:12s} {count:4d} designs   object edits {wall:8.3f} ms wall {cpu:8.3f} ms CPU   "
              f"file round trip {wall0:8.3f} ms wall {cpu0:8.3f} ms CPU   ratio (CPU) {cpu0 / cpu:5.2f}x", flush=True)
        if variables.batched:
            wall_b, cpu_b = per_design(lambda X: variables.points(X), [X])
            print(f"{'':12s} batched joint centres of all {count}: {wall_b / count * 1e3:8.3f} us wall {cpu_b / count * 1e3:8.3f} us CPU per design")


if __name__ == "__main__":
    main()
