"""Monte Carlo exact-FK speed of chain models (issue 23: every model first-class): this tree against a baseline.

Run:  python benchmarks/bench_simulation_chain.py --baseline /path/to/old/src [--models A,3-PRS-UPS,tricept-4UPS,4-RRR]
      [--poses 400] [--draws 50] [--repeat 3]

Each model: ``poses`` reachable poses drawn uniformly in its workspace box (seed 0), ``draws`` Gaussian length
errors (sigma 1e-5 m) per pose, and :func:`redkin.analysis.monte_carlo.perturbed_tcp_solves` of a non-redundant
counterpart (legs 0..n-1): the exact FK of every draw, its IK check, TCP and rotation error (Algorithm 1, lines 6-9),
what ``redkin simulate workspace`` spends its time on. In a child process per source tree (PYTHONPATH = this tree's
src or --baseline), the trees alternating ``--repeat`` times (the machine is shared: the best CPU time of each is
kept); a child first solves 8 poses (imports and kernel loads outside the timing). Each row: solves per CPU-s and
per wall-s of both trees, new / old, and the largest difference of the TCP errors between the trees [m].
"""

from __future__ import annotations

import argparse
from pathlib import Path

from _common import run_in_tree

HERE = Path(__file__).resolve().parent

CHILD = r"""
import json, sys, time
import numpy as np
import redkin.kernels as K
K.set_threads(1)
from redkin.io import load_model
from redkin.analysis.kinematics import kinematic_state
from redkin.analysis.monte_carlo import perturbed_tcp_solves
name, N, D = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
m = load_model(name)
rng = np.random.default_rng(0)
lo, hi = np.array(m.workspace.lower), np.array(m.workspace.upper)
p = lo + (hi - lo) * rng.random((20 * N, m.n))
p = p[np.isfinite(kinematic_state(m, p).q).all(axis=1)][:N]
legs = list(range(m.n))
dq = rng.normal(0.0, 1e-5, (len(p), D, m.n))
perturbed_tcp_solves(m, p[:8], legs, dq[:8])
c0, t0 = time.process_time(), time.perf_counter()
r = perturbed_tcp_solves(m, p, legs, dq)
cpu, wall = time.process_time() - c0, time.perf_counter() - t0
print(json.dumps({"solves": dq.shape[0] * D, "cpu": cpu, "wall": wall, "e": r.e.tolist(), "failures": int(r.failures)}))
"""


def main():
    import numpy as np

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--baseline", required=True, help="the src directory of the tree to compare against")
    ap.add_argument("--models", default="A,3-PRS-UPS,tricept-4UPS,4-RRR,xy-3RR")
    ap.add_argument("--poses", type=int, default=400)
    ap.add_argument("--draws", type=int, default=50)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    trees = {"old": str(Path(args.baseline).resolve()), "new": str(HERE.parent / "src")}
    for name in args.models.split(","):
        best = {}
        for _ in range(args.repeat):
            for label, src in trees.items():
                r = run_in_tree(CHILD, src, name, args.poses, args.draws)
                if label not in best or r["cpu"] < best[label]["cpu"]:
                    best[label] = r
        old, new = best["old"], best["new"]
        diff = float(np.nanmax(np.abs(np.array(old["e"], float) - np.array(new["e"], float)), initial=0.0))
        rate = {k: (v["solves"] / v["cpu"], v["solves"] / v["wall"]) for k, v in best.items()}
        print(f"{name:>14}: {new['solves']} solves; old {rate['old'][0] / 1e3:8.1f} k/CPU-s ({rate['old'][1] / 1e3:8.1f} k/s wall), "
              f"new {rate['new'][0] / 1e3:8.1f} k/CPU-s ({rate['new'][1] / 1e3:8.1f} k/s wall); new / old {old['cpu'] / new['cpu']:6.1f}x; "
              f"failures {old['failures']} / {new['failures']}; largest TCP-error difference {diff:.2e} m", flush=True)


if __name__ == "__main__":
    main()
