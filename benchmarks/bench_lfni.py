"""LFNI and batched forward kinematics throughput on manipulator B (issue 2 targets), or A.

Run:  python benchmarks/bench_lfni.py [--poses 100000] [--model A|B]
A and B take the explicit z-beta-gamma accelerator (issue 10: no slower than before the chain models).
Prints poses/s for LFNI with all 4 counterparts and FK solves/s (counterpart legs 2, 3, 4),
each beside a naive per-pose NumPy loop measured in the same run, and the ratio.
"""

from __future__ import annotations

import argparse

import numpy as np

from _common import best_time, naive_fk, naive_lfni, report
from redkin import forward_kinematics, inverse_kinematics, load_model, local_indices
from redkin.analysis.indices import counterpart_subsets


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--poses", type=int, default=100_000)
    ap.add_argument("--naive", type=int, default=2_000, help="poses in the naive loop")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--model", default="B", choices=("A", "B"), help="manipulator A or B of the paper")
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    B = load_model(args.model)
    ws = B.workspace
    p = rng.uniform(ws.lower, ws.upper, size=(args.poses, B.n))
    subsets = counterpart_subsets(B.m, B.n)
    print(f"manipulator {args.model}, {args.poses:,} random poses in the workspace box, seed {args.seed}")

    fast = best_time(lambda: local_indices(B, p))
    naive = best_time(lambda: [naive_lfni(B, x, subsets) for x in p[: args.naive]], repeat=1)
    check = np.array([naive_lfni(B, x, subsets) for x in p[:200]])
    li = local_indices(B, p[:200])  # LFNI is +inf where unreachable; the naive loop knows no strokes
    assert np.allclose(check, li.E.min(axis=-1), rtol=1e-10), "min E(S) disagrees with the naive loop"
    assert np.allclose(check[li.reachable], li.lfni[li.reachable], rtol=1e-10), "LFNI disagrees with the naive loop"
    report("LFNI (4 counterparts)", args.poses, fast, naive, args.naive, target=2e6)

    legs = (1, 2, 3)
    q = inverse_kinematics(B, p)[0][:, legs]
    start = p + rng.uniform(-0.01, 0.01, p.shape)  # Monte Carlo-like start: near the solution
    fast = best_time(lambda: forward_kinematics(B, q, legs=legs, start=start))
    naive = best_time(lambda: [naive_fk(B, q[i], legs, start[i]) for i in range(args.naive)], repeat=1)
    sol = forward_kinematics(B, q, legs=legs, start=start)
    print(f"  FK: {sol.failures} non-converged of {args.poses:,}; mean iterations {sol.iterations.mean():.2f}")
    report("FK (legs 2, 3, 4; Newton)", args.poses, fast, naive, args.naive, target=5e5, unit="solves/s")


if __name__ == "__main__":
    main()
