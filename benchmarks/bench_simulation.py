"""Error-simulation speed (issue 4 targets).

Run:  python benchmarks/bench_simulation.py
1. the default workspace simulation of B (10^4 poses x 100 draws = 10^6 exact FK solves), target <= 5 s;
2. the default trajectory table of B (8 strategies, 100 runs, 401 samples), target <= 5 s.
Beside each, the naive way in the same run: a per-sample scipy.optimize.fsolve loop on a
subsample, extrapolated to the full count, and the ratio.
"""

from __future__ import annotations

import time
import warnings

import numpy as np
from scipy.optimize import fsolve

from redkin import inverse_kinematics, load_model, tcp_position
from redkin.analysis.joint_errors import JointErrorModel
from redkin.analysis.monte_carlo import simulate_workspace
from redkin.analysis.trajectory import simulate_trajectory
from redkin.cases.paper import paper_strategies, paper_trajectory


def naive_solve_seconds(model, poses, legs, dq):
    """fsolve of q(p)[legs] = q_r per sample (the MATLAB-script way): seconds per solve."""
    legs = list(legs)
    t0 = time.perf_counter()
    for p, d in zip(poses, dq):
        q_r = inverse_kinematics(model, p)[0][legs] + d
        p_r = fsolve(lambda x: inverse_kinematics(model, x)[0][legs] - q_r, p, xtol=1e-12)
        tcp_position(model, p) - tcp_position(model, p_r)
    return (time.perf_counter() - t0) / len(poses)


def main():
    warnings.simplefilter("ignore", RuntimeWarning)  # fsolve's "not making good progress" near its xtol
    B = load_model("B")
    window = B.windows["paper"]
    rng = np.random.default_rng(0)
    sample = rng.uniform(*window, size=(500, 3))
    dq = JointErrorModel().sample(rng, (500,), B.theta)[:, 1:]
    per_solve = naive_solve_seconds(B, sample, (1, 2, 3), dq)

    t0 = time.perf_counter()
    sim = simulate_workspace(B, window, 10_000, 100, seed=0)
    fast = time.perf_counter() - t0
    naive = per_solve * 1e6
    print(f"workspace simulation, 10^6 exact FK   redkin {fast:6.2f} s   naive fsolve ~{naive:8.1f} s (500 solves, extrapolated)"
          f"   ratio {naive / fast:6.1f}x   failed {sim.failed_solves}   target <= 5 s: {'met' if fast <= 5 else 'NOT met'}", flush=True)

    t, p = paper_trajectory(window, 401)
    strategies = paper_strategies(B)
    t0 = time.perf_counter()
    tr = simulate_trajectory(B, p, t, strategies, runs=100, seed=0)
    fast = time.perf_counter() - t0
    naive = per_solve * len(strategies) * 100 * 401
    print(f"trajectory table, 8 x 100 x 401 solves  redkin {fast:6.2f} s   naive fsolve ~{naive:8.1f} s (extrapolated)"
          f"   ratio {naive / fast:6.1f}x   failed {tr.failed_solves}   target <= 5 s: {'met' if fast <= 5 else 'NOT met'}")


if __name__ == "__main__":
    main()
