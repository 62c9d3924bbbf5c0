"""Physics-check speed (issue 6 targets): one settle of a pose <= 20 ms; `redkin physics B` <= 60 s.

Run:  python benchmarks/bench_physics.py
redkin reaches each pose along a straight pose path, then settles (the timed part); the naive
baseline jumps the servo targets from the reference configuration straight to the pose and
settles from there, in the same run.
"""

from __future__ import annotations

import subprocess
import sys
import time

import numpy as np

from redkin import load_model
from redkin.analysis.kinematics import kinematic_state
from redkin.physics import PhysicsModel
from redkin.physics.experiments import go_to, sample_poses


def main():
    B = load_model("B")
    pm = PhysicsModel(B)
    pm.gravity(False)
    poses = sample_poses(B, 40, seed=0)
    settle, steps, current = [], [], B.nominal_pose()
    for p in poses:
        go_to(pm, B, current, p)
        current = p
        pm.command(kinematic_state(B, p).q)
        s = pm.settle()
        settle.append(s.seconds)
        steps.append(s.steps)
    settle = np.array(settle)
    # naive: every pose settled from the reference configuration by one jump of the servo targets
    naive = []
    for p in poses[:10]:
        pm.reset()
        pm.gravity(False)
        pm.command(kinematic_state(B, p).q)
        naive.append(pm.settle(max_steps=60_000).seconds)
    print(f"settle of one pose (40 poses)   redkin mean {1e3 * settle.mean():6.2f} ms  max {1e3 * settle.max():6.2f} ms "
          f"({np.mean(steps):.0f} steps)   naive jump from qpos0 {1e3 * np.mean(naive):7.2f} ms   "
          f"ratio {np.mean(naive) / settle.mean():5.1f}x   target <= 20 ms: {'met' if settle.max() <= 0.02 else 'NOT met'}",
          flush=True)
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "redkin.cli", "physics", "B"], check=True, capture_output=True)
    seconds = time.perf_counter() - t0
    print(f"redkin physics B (whole command) {seconds:6.1f} s   target <= 60 s: {'met' if seconds <= 60 else 'NOT met'}")


if __name__ == "__main__":
    main()
