"""Tutorial 3: choose the force-controlled chain along a trajectory

A redundantly actuated machine has more actuators than DOF: with m = n + 1, one chain can run in
force control (it distributes the load) while the other n hold the position. Which one? The paper's
answer (Sec. 4, Eqs. 34-35): the chain h whose counterpart (the other n chains) has the smallest
TCP error gain E(h) = LFNI, either once for the whole workspace (the chain that attains LFNI most
often, `redkin control-mode`) or switching along the path (at every time sample the chain that
attains LFNI, or its direction-selective variants EX, EY, EZ when one direction matters most).
This tutorial compares these choices on B along the paper's trajectory (Eq. 33) and on your own
path given as a CSV file, from the command line and from Python.
"""

import subprocess
import sys

import numpy as np

import redkin
from redkin.render import plots
from redkin.analysis.control import control_modes, trajectory_schedule
from redkin.analysis.trajectory import Strategy, interpolate_waypoints, simulate_trajectory
from redkin.cases.paper import paper_trajectory


def run(*args, expect=0):
    """Run one redkin command as you would in a shell and show what it printed; stop the script
    when its exit status is not ``expect`` (0: success; 2: bad input)."""
    print("$ redkin " + " ".join(args))
    proc = subprocess.run([sys.executable, "-m", "redkin.cli", *args], capture_output=True, text=True)
    print((proc.stdout + proc.stderr).rstrip())
    print(f"(exit status {proc.returncode})\n")
    if proc.returncode != expect:
        raise SystemExit(f"redkin {' '.join(args)}: exit status {proc.returncode}, expected {expect}")


# %%
# ## 1. Over the whole workspace: Eq. (35)
#
# `redkin control-mode` evaluates E(h) for every chain h on the workspace grid and counts where each
# attains the minimum: the choice set S_c (every chain that attains it somewhere) and the recommended
# chain (most often). With `--out` it writes the table and the maps of Fig. 9.
run("control-mode", "B", "--step", "0.025", "--out", "cm")

# %%
# ## 2. Along the trajectory of Eq. (33): every strategy
#
# `redkin simulate trajectory` runs the Monte Carlo of Algorithms 2-3 along the trajectory for every
# strategy of Table 5: each fixed chain in force control, and the switching strategies argmin E, EX,
# EY, EZ. All strategies see the same joint errors (common random numbers), so the rows differ by the
# strategy only. 20 runs here (the paper: 100).
run("simulate", "trajectory", "B", "--window", "paper", "--runs", "20", "--seed", "1", "--out", "traj")

# %%
# Read the table by the direction you care about: chains 1 and 3 in force control give the smallest
# x error, chains 2 and 4 the smallest y error (the machine's structure), and argmin E switches to the
# chain that attains LFNI at every sample, which gives the smallest error length.
#
# ## 3. The same in Python, with a strategy of your own
#
# A `Strategy` is a fixed counterpart (the n position-controlled legs, 0-based) or a switching rule
# (`direction=None` for E, 0/1/2 for EX/EY/EZ). `choice` says, per strategy and time sample, which
# counterpart ran in position control.
B = redkin.load_model("B")
t, poses = paper_trajectory(B.windows["paper"], samples=401)
strategies = [Strategy("chain 2 in force control", subset=(0, 2, 3)),
              Strategy("argmin E (switching)"),
              Strategy("argmin EX (switching)", direction=0)]
sim = simulate_trajectory(B, poses, t, strategies, runs=20, seed=1)
for row, strategy, choice in zip(sim.table(), strategies, sim.choice):
    force = sorted({next(iter(set(range(B.m)) - set(sim.subsets[c]))) + 1 for c in choice if c >= 0})
    print(f"{strategy.name:26s} rms x {1e6 * row['rms_x']:6.2f}  rms y {1e6 * row['rms_y']:6.2f}  "
          f"mean |e| {1e6 * row['mean_length']:6.2f} um; chains in force control along the path: {force}")
plots.chain_choice(sim, "chain_choice.png")

# %%
# ## 4. Your own path: waypoints in a CSV file
#
# `--trajectory FILE.csv` reads waypoints: a header `t` and the model's coordinate names, one row per
# waypoint (linear interpolation). Here a square in the planar 4-RRR's workspace, turning the
# platform on the way. The model's actuators are revolute, so the error bound is an angle.
model = redkin.load_model("4-RRR")
print("coordinates", model.parameterisation.coordinates)
waypoints = np.array([[0.0, -0.1, -0.1, 0.0], [1.0, 0.1, -0.1, 0.2], [2.0, 0.1, 0.1, 0.0],
                      [3.0, -0.1, 0.1, -0.2], [4.0, -0.1, -0.1, 0.0]])
with open("square.csv", "w") as f:
    f.write("t,x,y,phi\n" + "".join(",".join(f"{v:g}" for v in row) + "\n" for row in waypoints))
run("simulate", "trajectory", "4-RRR", "--trajectory", "square.csv", "--errors", "uniform:1e-3rad",
    "--runs", "10", "--samples", "201", "--seed", "1", "--out", "square")

# %%
# On B the same chain attains LFNI along the whole path, so switching gains nothing over the best
# fixed chain. On the square of the 4-RRR no single chain is best everywhere, and switching (argmin E)
# gives a smaller error length than any fixed chain: compare the rows of the table above.
#
# ## 5. Which chain, pose by pose: `control_modes` on a grid
#
# `control.control_modes` returns the map behind Eq. (35): for every grid sample and criterion, the
# chain in force control that attains the minimum (ties kept), and its frequency over the region. For
# the 4-RRR every chain attains E somewhere, equally often: the machine's symmetry.
cm = control_modes(model)
summary = cm.summary()
print("samples counted:", summary["samples"])
for criterion in ("E", "EX", "EY"):
    c = summary[criterion]
    print(f"{criterion:2s}: per force chain {c['frequency']}; S_c {c['choice_set']}; recommended {c['recommended']}; "
          f"tied samples {c['tied_samples']}")

# %%
# ## 6. The schedule along your path: `control-mode --trajectory`
#
# `control-mode MODEL --trajectory NAME|FILE.csv` answers the planning question directly: at every
# time sample the chain to run in force control (the LFNI arg-min, Eq. 34), the instants where the
# choice switches, and the best fixed chain for the whole path against the switching schedule (their
# worst LFNI along the path). Samples the machine cannot reach are flagged and get no chain.
run("control-mode", "4-RRR", "--trajectory", "square.csv", "--samples", "201", "--out", "schedule")

# %%
# The same through the Python API: `control.trajectory_schedule` takes times and poses in the model's
# coordinates and returns the per-sample choice and the summary the command prints (the summary counts
# chains from 1, as the command does; `sched.force`, `sched.chosen_legs()` and `sched.switches()` are 0-based).
t = np.linspace(0.0, 4.0, 201)
sched = trajectory_schedule(model, t, interpolate_waypoints(waypoints[:, 0], waypoints[:, 1:], t))
summary = sched.summary()
print(f"switches {len(summary['switches'])}; best fixed chain {summary['fixed_chain']} "
      f"worst LFNI {summary['fixed_chain_worst']:.4g}; switching schedule worst {summary['schedule_worst']:.4g}")
