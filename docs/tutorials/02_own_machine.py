"""Tutorial 2: model your own machine (a planar 4-RRR)

A redundantly actuated planar 4-RRR: four legs, each a revolute actuator at the base, a passive
elbow and a passive revolute joint on the platform; the platform moves in the plane,
p = (x [m], y [m], phi [rad]). You write its model file from scratch (every field is in
[the model-file reference](../model-files.md)), check it with `redkin info`, `redkin pose` and
`redkin draw`, evaluate it (`lfni`, `gfni`, a Monte Carlo with angle errors) and optimise it
(`redkin optimize MODEL` with a `[design]` table). The library's own `4-RRR` is a similar machine
with another geometry.
"""

import subprocess
import sys

import redkin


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
# ## 1. Write the model file
#
# The geometry, at the **reference configuration** p = (0, 0, 0): base joints on a cross at 0.5 m from
# the centre, platform joints at 0.1 m, and one elbow per leg 0.32 m from both (each leg is leg 1
# turned by a multiple of 90 degrees). A leg is a chain of joints from the base to the platform, each
# joint at its point and axis at the reference; `actuated = true` marks the actuator, whose `range` is
# in its own unit (rad for a revolute actuator); `value` (default 0) is a joint's value at the
# reference, so the actuator angles are measured from there. `platform` is where the last joint sits
# in the platform frame.
MODEL_FILE = """\
name = "my-4RRR"
description = "A planar 4-RRR written from scratch in redkin's tutorial 2"
source = "illustrative (tutorial)"
tool = [0.0, 0.0, 0.0]            # [m] platform frame: the TCP is the platform centre
theta = [1.0, 1.0, 1.0, 1.0]      # Eq. (23) weights, dimensionless

[motion]
pattern = "x-y-phi"               # p = (x, y, phi): r = (x, y, 0), R = Rz(phi)
reference = [0.0, 0.0, 0.0]       # the pose at which the joints below are given

[workspace]                       # pose units: m, m, rad
lower = [-0.1, -0.1, -0.3]
upper = [0.1, 0.1, 0.3]
step = [0.05, 0.05, 0.05]         # the grid of LFNI and GFNI; each step divides the box and the window
window = [0.1, 0.1, 0.1]          # the size of V_work (Eq. 29)

[poses]
home = [0.0, 0.0, 0.0]

[[legs]]
name = "RRR 1"
label = "RRR"
range = [-1.0, 1.0]               # [rad] actuator angle, 0 at the reference configuration
platform = [0.1, 0.0, 0.0]        # [m] platform frame
joints = [
  { type = "R", point = [0.5, 0.0, 0.0], axis = [0.0, 0.0, 1.0], actuated = true },
  { type = "R", point = [0.3, 0.25, 0.0], axis = [0.0, 0.0, 1.0] },
  { type = "R", point = [0.1, 0.0, 0.0], axis = [0.0, 0.0, 1.0] },
]

[[legs]]
name = "RRR 2"
label = "RRR"
range = [-1.0, 1.0]
platform = [0.0, 0.1, 0.0]
joints = [
  { type = "R", point = [0.0, 0.5, 0.0], axis = [0.0, 0.0, 1.0], actuated = true },
  { type = "R", point = [-0.25, 0.3, 0.0], axis = [0.0, 0.0, 1.0] },
  { type = "R", point = [0.0, 0.1, 0.0], axis = [0.0, 0.0, 1.0] },
]

[[legs]]
name = "RRR 3"
label = "RRR"
range = [-1.0, 1.0]
platform = [-0.1, 0.0, 0.0]
joints = [
  { type = "R", point = [-0.5, 0.0, 0.0], axis = [0.0, 0.0, 1.0], actuated = true },
  { type = "R", point = [-0.3, -0.25, 0.0], axis = [0.0, 0.0, 1.0] },
  { type = "R", point = [-0.1, 0.0, 0.0], axis = [0.0, 0.0, 1.0] },
]

[[legs]]
name = "RRR 4"
label = "RRR"
range = [-1.0, 1.0]
platform = [0.0, -0.1, 0.0]
joints = [
  { type = "R", point = [0.0, -0.5, 0.0], axis = [0.0, 0.0, 1.0], actuated = true },
  { type = "R", point = [0.25, -0.3, 0.0], axis = [0.0, 0.0, 1.0] },
  { type = "R", point = [0.0, -0.1, 0.0], axis = [0.0, 0.0, 1.0] },
]
"""
with open("my-4rrr.toml", "w") as f:
    f.write(MODEL_FILE)


# %%
# ## 2. Check it: `info`, `pose`, `draw`
#
# Loading checks every field before any work (an error names the file and the field, legs counted
# from 1). `info` runs the screw check: the legs must give exactly n = 3 DOF at the nominal pose.
# `pose` solves every leg at a pose and prints every joint value; `draw` draws the machine.
run("info", "my-4rrr.toml")
run("pose", "my-4rrr.toml", "--pose", "0.05,0.02,0.1")
run("draw", "my-4rrr.toml", "--pose", "0.05,0.02,0.1", "--out", "my-4rrr.png")

# %%
# A mistake is one line, and exit status 2: here the third joint of leg 2 is moved off the
# platform point, so the chain no longer reaches the platform.
with open("broken.toml", "w") as f:
    f.write(MODEL_FILE.replace('{ type = "R", point = [0.0, 0.1, 0.0]', '{ type = "R", point = [0.0, 0.2, 0.0]', 1))
run("info", "broken.toml", expect=2)

# %%
# ## 3. Evaluate it
#
# The local indices at one pose (E(S) of the four counterparts, LFNI per unit actuator error, here
# 1 rad), GFNI over the workspace box and the Monte Carlo of Algorithm 1 with angle errors
# (`--errors uniform:1e-3rad`: the bound of a revolute actuator is an angle; a bare length is
# refused for this machine).
run("lfni", "my-4rrr.toml", "--pose", "0.05,0.02,0.1")
run("gfni", "my-4rrr.toml")
run("simulate", "workspace", "my-4rrr.toml", "--errors", "uniform:1e-3rad", "--poses", "300", "--draws", "20",
    "--seed", "1", "--out", "sim")

# %%
# The same through the Python API: the model is a plain immutable object, every function batched.
from redkin.analysis.workspace import gfni  # noqa: E402

model = redkin.load_model("my-4rrr.toml")
res, wmap = gfni(model)
print(f"GFNI {res.value:.4f}, window {res.lower} .. {res.upper}, reachable {100 * wmap.reachable_fraction:.0f} %")
print("LFNI along x at y = 0, phi = 0:", redkin.lfni(model, [[x, 0.0, 0.0] for x in (-0.1, -0.05, 0.0, 0.05, 0.1)]))

# %%
# ## 4. Optimise it
#
# A `[design]` table names the design variables: each scales (`scale`) or moves (`offset`) numbers of
# the file, addressed by path (legs and list entries counted from 1, `[*]` for every leg). Here two
# variables: the radius of the base joints and the radius of the platform joints; a design that
# reaches less than 90 % of the box is infeasible. `redkin optimize MODEL` minimises GFNI within the
# bounds, writes the optimum as a model file and says which bounds are active.
design = '''
[design.variables.base_radius]
default = 1.0
lower = 0.8
upper = 1.2
scale = ["legs[*].joints[1].point"]
description = "scale of the actuated joints' distance from the centre"

[design.variables.platform_radius]
default = 1.0
lower = 0.5
upper = 1.5
scale = ["legs[*].platform", "legs[*].joints[3].point"]
description = "scale of the platform joints' distance from the centre"

[design.constraints]
min_reachable = 0.9
'''
with open("my-4rrr-design.toml", "w") as f:
    f.write(MODEL_FILE.replace("[workspace]", design.strip() + "\n\n[workspace]", 1))
run("optimize", "my-4rrr-design.toml", "--method", "local", "--maxiter", "60", "--out", "optimum")
run("gfni", "optimum/optimum.toml")
