"""Designs per second of an in-process sweep on one core (issue 23): this tree against a baseline tree.

Run:  python benchmarks/bench_design_sweep.py --baseline /path/to/old/src [--models B,4-RRR,3-PRS-UPS]
      [--designs B=4096,4-RRR=256,3-PRS-UPS=256] [--repeat 3]

Each model sweeps its [design] variables on its own workspace grid (objectives gfni,reach, Sobol' seed 0,
``redkin.kernels.set_threads(1)``: one core) in a child process per source tree (PYTHONPATH = this
tree's src, or --baseline), the trees alternating ``--repeat`` times (the machine is shared: the best
CPU time of each is kept). A child first sweeps 8 designs (imports and kernel loads outside the timing).
Each row: designs/s by CPU time and by wall time, and for a chain model the split of a design's CPU time
into its build (``problem.build``: the variables applied and the model checked) and its evaluation
(``analysis.workspace.gfni``) over 24 designs (the per-design path), and where the tree evaluates the
model's designs from array edits (``redkin.design.chain_form``) the CPU of a design's arrays (plan, with
the guard) and of its kernel pass (LFNI and determinant signs) over the same designs (the 24 at once where
the tree plans and passes a batch of designs in one call).
The last lines: new / old per model, and the time per design of each chain model against B's.
Both trees' stores must hold the same values and statuses bit for bit (checked, printed).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from _common import run_in_tree

HERE = Path(__file__).resolve().parent

CHILD = r"""
import json, sys, tempfile, time
from pathlib import Path
import numpy as np
import redkin.kernels as K
K.set_threads(1)
from redkin.analysis.workspace import gfni
from redkin.design import design_problem
from redkin.explore import run_sweep
from redkin.io import load_model
name, D = sys.argv[1], int(sys.argv[2])
model = load_model(name)
tmp = Path(tempfile.mkdtemp(prefix="redkin-bench-design-"))
run_sweep(model, tmp / "warm.zarr", designs=8, batch=4, progress=False)
c0, t0 = time.process_time(), time.perf_counter()
res = run_sweep(model, tmp / "s.zarr", designs=D, progress=False)
cpu, wall = time.process_time() - c0, time.perf_counter() - t0
problem = design_problem(model)
X = problem.lower + np.random.default_rng(1).random((24, problem.lower.size)) * (problem.upper - problem.lower)
build = evaluate = 0.0
for x in X:
    a = time.process_time(); m = problem.build(x); b = time.process_time()
    gfni(m, problem.grid, model.workspace.window); c = time.process_time()
    build += b - a; evaluate += c - b
plan_ms = kernel_ms = None
try:  # the array-edit path of a chain design (issue 23), where this tree has it and it serves the model
    from redkin.design.evaluators import ChainBatchEvaluator
    from redkin.design.chain_form import lfni_signs_T
    ev = ChainBatchEvaluator.of(problem) if not model.is_explicit_distance else None
except ImportError:
    ev = None
if ev is not None:  # a tree that plans and passes a batch of designs at once does so here (plans, lfni_signs_designs_T)
    a = time.process_time()
    plans = ev.form.plans(X) if hasattr(ev.form, "plans") else [ev.form.plan(x) for x in X]
    b = time.process_time()
    plans = [p for p in plans if p is not None]  # a design the form hands to the build
    try:
        from redkin.design.chain_form import lfni_signs_designs_T
        lfni_signs_designs_T(plans, model.theta, ev.pT, ev.subsets)
    except ImportError:
        for p in plans:
            lfni_signs_T(p, model.theta, ev.pT, ev.subsets)
    c = time.process_time()
    plan_ms, kernel_ms = 1e3 * (b - a) / len(X), 1e3 * (c - b) / len(X)
print(json.dumps({"cpu": cpu, "wall": wall, "designs": D, "grid": problem.grid.size,
                  "build_ms": 1e3 * build / len(X), "evaluate_ms": 1e3 * evaluate / len(X),
                  "plan_ms": plan_ms, "kernel_ms": kernel_ms,
                  "counts": res.counts(), "gfni": res.objectives["gfni"].tobytes().hex(),
                  "status": res.status.tobytes().hex()}))
"""


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--baseline", required=True, help="the src directory of the tree to compare against")
    ap.add_argument("--models", default="B,4-RRR,3-PRS-UPS")
    ap.add_argument("--designs", default="B=4096,4-RRR=256,3-PRS-UPS=256", help="designs per model (NAME=COUNT,...)")
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    counts = dict(kv.split("=") for kv in args.designs.split(","))
    trees = {"old": str(Path(args.baseline).resolve()), "new": str(HERE.parent / "src")}
    best: dict = {}
    for name in args.models.split(","):
        D = int(counts.get(name, 256))
        for _ in range(args.repeat):
            for label, src in trees.items():
                r = run_in_tree(CHILD, src, name, D)
                key = (name, label)
                if key not in best or r["cpu"] < best[key]["cpu"]:
                    best[key] = r
        old, new = best[name, "old"], best[name, "new"]
        same = old["gfni"] == new["gfni"] and old["status"] == new["status"]
        for label in trees:
            r = best[name, label]
            split = (f"   per design: build {r['build_ms']:7.3f} ms, evaluation {r['evaluate_ms']:7.3f} ms CPU "
                     f"(build {r['build_ms'] / (r['build_ms'] + r['evaluate_ms']):4.0%})" if name != "B" else "")
            if r.get("plan_ms") is not None:
                split += f"; from its arrays: plan {r['plan_ms']:6.3f} ms, kernel {r['kernel_ms']:6.3f} ms"
            print(f"{name:>10} {label}: {D:5d} designs on {r['grid']} poses: {D / r['cpu']:9.1f} designs/CPU-s "
                  f"{D / r['wall']:9.1f} designs/s wall ({1e3 * r['cpu'] / D:8.3f} ms CPU per design){split}", flush=True)
        print(f"{name:>10} new / old: {old['cpu'] / new['cpu']:5.2f}x; stores equal bit for bit: {same} {new['counts']}", flush=True)
    if ("B", "new") in best:
        for name in args.models.split(","):
            if name != "B":
                for label in trees:
                    per = {k: best[k, label]["cpu"] / best[k, label]["designs"] for k in ("B", name)}
                    print(f"{name:>10} per design against B ({label}): {per[name] / per['B']:7.1f}x B's time", flush=True)


if __name__ == "__main__":
    main()
