"""J_b rows by screw theory (Joshi-Tsai) against central differences of the composite map p -> q."""

import numpy as np
import pytest

from redkin.chains import actuated_joint_jacobian, actuation_wrench, examples, leg_ik
from redkin.errors import InputError
from redkin.io import load_model
from redkin.analysis.kinematics import inverse_jacobian

H = 1e-6


def actuator_values(motion, legs, p):
    """q (N, m): every actuated joint's value at the derived motion, by each leg's inverse kinematics."""
    sol = motion.solve(p)
    assert (sol.reason == "converged").all()
    cols = []
    for leg in legs:
        if leg.actuated is not None:
            ik = leg_ik(leg, sol.R, sol.r)
            assert (ik.reason == "converged").all()
            cols.append(leg.values(ik.theta)[:, leg.actuated])
    return np.stack(cols, -1)


def inverse_jacobian_by_screws(motion, legs, p):
    """J_b (N, m, n), one Joshi-Tsai row per actuated leg."""
    sol = motion.solve(p)
    rows = [
        actuated_joint_jacobian(leg, leg_ik(leg, sol.R, sol.r).theta, sol.r, sol.J_r, sol.J_w)
        for leg in legs if leg.actuated is not None
    ]
    return np.stack(rows, -2)


def central_difference(f, p, h=H):
    cols = []
    for j in range(p.shape[1]):
        e = np.zeros(p.shape[1])
        e[j] = h
        cols.append((f(p + e) - f(p - e)) / (2 * h))
    return np.stack(cols, -1)


def rel(a, b):
    return np.max(np.abs(a - b)) / np.max(np.abs(b))


@pytest.mark.parametrize(
    "build, lo, hi",
    [
        (examples.prs_ups, [0.35, -0.25, -0.25], [0.55, 0.25, 0.25]),  # P on a rail (PRS) and P along a UPS leg
        (examples.rrr4, [-0.2, -0.2, -0.3], [0.2, 0.2, 0.3]),  # revolute actuators: q in rad
        (examples.tricept, [0.5, -0.3, -0.3], [0.9, 0.3, 0.3]),
        (lambda: examples.paper_machine(0.3, 0.2, 0.6, 0.35), [0.3, -0.2, 0.02], [0.95, 0.2, 0.2]),
    ],
)
def test_screw_inverse_jacobian_matches_central_differences(build, lo, hi, rng):
    motion, legs = build()
    p = rng.uniform(lo, hi, size=(15, 3))
    J_b = inverse_jacobian_by_screws(motion, legs, p)
    fd = central_difference(lambda x: actuator_values(motion, legs, x), p)
    assert J_b.shape == fd.shape
    assert rel(J_b, fd) < 1e-6


def test_screw_rows_equal_the_implicit_joint_rates_of_the_constraining_legs(rng):
    """Two routes to d q / d p for the PRS sliders: reciprocal screws, and implicit differentiation."""
    motion, legs = examples.prs_ups()
    p = rng.uniform([0.35, -0.25, -0.25], [0.55, 0.25, 0.25], size=(20, 3))
    sol = motion.solve(p)
    for i in range(3):
        row = actuated_joint_jacobian(legs[i], sol.theta[i], sol.r, sol.J_r, sol.J_w)
        np.testing.assert_allclose(row, sol.joint_rates[i][:, legs[i].actuated], atol=1e-10)


@pytest.mark.parametrize("name, lengths", [("A", (0.3, 0.2, 0.6, 0.35)), ("B", (0.45, 0.3, 0.77, 0.2))])
def test_machines_A_and_B_rows_equal_the_paper_eq14(name, lengths, rng):
    """The chains' J_b equals kinematics.inverse_jacobian (Eq. 14) chain-ruled to p = (z, alpha, beta)."""
    motion, legs = examples.paper_machine(*lengths)
    p = rng.uniform([0.3, -0.2, 0.02], [0.95, 0.2, 0.2], size=(30, 3))
    z, a, b = p.T
    D = np.zeros((30, 3, 3))
    D[:, 0, 0], D[:, 0, 1] = 1 / np.cos(a), z * np.sin(a) / np.cos(a) ** 2
    D[:, 1, 1] = D[:, 2, 2] = 1.0
    model = load_model(name)
    np.testing.assert_allclose(model.platform_points[:, :2], [[0, lengths[0]], [-lengths[1], 0], [0, -lengths[0]], [lengths[1], 0]], atol=1e-12)
    np.testing.assert_allclose(model.base_points[:, :2], [[0, lengths[2]], [-lengths[3], 0], [0, -lengths[2]], [lengths[3], 0]], atol=1e-12)
    paper = inverse_jacobian(model, np.stack((z / np.cos(a), a, b), -1)) @ D
    np.testing.assert_allclose(inverse_jacobian_by_screws(motion, legs, p), paper, atol=1e-9)


def test_passive_leg_has_no_actuation_wrench():
    _, legs = examples.tricept()
    with pytest.raises(InputError, match="chain 'central': actuated: a passive leg has no actuation wrench"):
        actuation_wrench(legs[0], legs[0].space_jacobian(np.zeros(3)))
