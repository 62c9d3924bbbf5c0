"""The chains' DOF count against the existing screw check and against counting constraints by hand."""

import numpy as np
import pytest

from redkin.chains import examples
from redkin.chains.mobility import platform_dof
from redkin.core.rotations import rot_x, rot_y
from redkin.io import load_model
from redkin.analysis.mobility import mobility


@pytest.mark.parametrize("pose", [(0.6, 0.1, -0.1), (0.6, 0.1, 0.0), (0.6, 0.0, 0.0), (0.8, -0.15, 0.12), (0.5, 0.05, 1e-3)])
def test_machine_A_dof_equals_the_model_screw_check(pose):
    """redkin.mobility builds the twists from the conventions' axes directly; the chains via PoE."""
    _, legs = examples.paper_machine(0.3, 0.2, 0.6, 0.35)
    z, b, g = pose
    R = rot_x(b) @ rot_y(g)
    r = z * np.array([0.0, -np.sin(b), np.cos(b)])
    assert int(platform_dof(legs, R, r).dof) == mobility(load_model("A"), pose).dof


def test_dof_counts_of_the_library_machines_and_of_their_parts(rng):
    motion, legs = examples.prs_ups()
    sol = motion.solve(np.array([0.45, 0.1, -0.05]))
    assert platform_dof(legs[:3], sol.R, sol.r).dof == 3  # three PRS: one constraint each
    assert platform_dof(legs, sol.R, sol.r).dof == 3  # a UPS leg adds no constraint
    assert platform_dof(legs[:2], sol.R, sol.r).dof == 4  # two PRS: under-constrained
    assert platform_dof(legs[3:], sol.R, sol.r).dof == 6
    tricept, tlegs = examples.tricept()
    s = tricept.solve(np.array([0.7, 0.1, 0.2]))
    assert platform_dof(tlegs[:1], s.R, s.r).dof == 3 and platform_dof(tlegs, s.R, s.r).dof == 3
    planar, plegs = examples.rrr4()
    s = planar.solve(np.array([0.05, -0.1, 0.2]))
    assert platform_dof(plegs, s.R, s.r).dof == 3


def test_a_leg_that_cannot_close_gives_no_dof():
    _, legs = examples.prs_ups()
    check = platform_dof(legs[:3], np.eye(3), np.array([0.2, 0.0, 0.45]))  # off leg 1's hinge plane
    assert check.dof == -1 and check.reasons()[0] == "unreachable"
