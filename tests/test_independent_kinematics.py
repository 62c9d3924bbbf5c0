"""Forward-kinematics status per pose (gaps found by benchmarks/mutation.py), kept to what the FK
status contract fixes: converged means the lengths are met, one bad pose never spoils another."""

import numpy as np

from redkin.analysis.forward import forward_kinematics
from redkin.analysis.kinematics import inverse_kinematics, kinematic_state


def test_iteration_cap_reports_max_iterations(A):
    p = np.array([0.6, -0.05, -0.1])
    q = inverse_kinematics(A, p)[0][1:]
    sol = forward_kinematics(A, q, legs=(1, 2, 3), start=p + [0.05, 0.05, 0.05], max_iter=1)
    assert not sol.success and sol.reason == "max_iterations" and sol.residual > 1e-12
    sol = forward_kinematics(A, q, legs=(1, 2, 3), start=p + [0.05, 0.05, 0.05])
    assert sol.success and sol.reason == "converged" and np.allclose(sol.p, p, atol=1e-10)


def singular_start(model, legs, z=0.6, beta=0.0):
    """A pose where counterpart ``legs`` is singular: bisection of det J_be along gamma."""
    f = lambda g: np.linalg.det(kinematic_state(model, [z, beta, g]).J_b[list(legs)])  # noqa: E731
    g = np.linspace(-1.5, 1.5, 61)
    d = np.array([f(x) for x in g])
    k = int(np.flatnonzero(np.sign(d[:-1]) != np.sign(d[1:]))[0])
    lo, hi = g[k], g[k + 1]
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if np.sign(f(mid)) == np.sign(f(lo)) else (lo, mid)
    return np.array([z, beta, 0.5 * (lo + hi)])


def test_a_singular_start_does_not_spoil_the_batch(A):
    """Batch of two solves of counterpart (1, 2, 3): one from a regular start, one from a start where
    J_be is singular. The regular one converges to its pose; the other is reported converged only if
    its lengths are met."""
    legs = (0, 1, 2)
    p = np.array([0.6, -0.05, -0.1])
    q = inverse_kinematics(A, p)[0][list(legs)]
    s = singular_start(A, legs)
    ratio = abs(np.linalg.det(kinematic_state(A, s).J_b[list(legs)]))
    assert ratio < 1e-12
    sol = forward_kinematics(A, np.stack((q, q)), legs=legs, start=np.stack((p + 0.02, s)))
    assert sol.success[0] and np.allclose(sol.p[0], p, atol=1e-10)
    q_back = inverse_kinematics(A, sol.p[1])[0][list(legs)] if np.isfinite(sol.p[1]).all() else np.full(3, np.nan)
    assert bool(sol.success[1]) == bool(np.max(np.abs(q_back - q)) <= 1e-9)
    assert sol.reason[1] != "converged" or sol.success[1]


def test_least_squares_counts_its_iterations(A):
    p = np.array([0.6, -0.05, -0.1])
    q = inverse_kinematics(A, p)[0]
    sol = forward_kinematics(A, q, start=p + 0.02)
    assert sol.success and 1 <= sol.iterations <= 30 and np.allclose(sol.p, p, atol=1e-10)
    exact = forward_kinematics(A, q, start=p)  # already at the solution: no negative count
    assert exact.success and 0 <= exact.iterations <= 2
