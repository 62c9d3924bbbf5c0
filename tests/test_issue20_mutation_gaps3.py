"""Issue #20, mutation survivors in kernels/fk.py (third sample): the 2x2 Newton step.

The step of a 2-unknown Newton (2-DOF models, x-y planar) is the adjugate solve of
kernels.fk_newton.solve. A wrong sign or a ``/`` turned into ``*`` there still converges from a near
start (more slowly, or along a different path), so the FK tests see nothing; here the step is
checked against np.linalg.solve directly. The other survivors of that sample are declared
equivalent in benchmarks/mutation_equivalent.toml, with their reasons.
"""

import numpy as np

from redkin.kernels import fk_newton


def _step(M, rhs, rtol=1e-12):
    """(singular, step) of kernels.fk_newton.solve for one square M."""
    n = M.shape[0]
    step, work = np.full(n, np.nan), np.empty((n, n + 1))
    singular = fk_newton.solve(np.ascontiguousarray(M), np.ascontiguousarray(rhs), step, work, rtol)
    return bool(singular), step


def test_two_by_two_newton_step_is_minus_the_linear_solve():
    """step = -M^{-1} rhs for well-conditioned 2x2 M (det away from 0 and from 1, |entries| != 1,
    so a dropped sign or det multiplied in place of divided changes every component)."""
    rng = np.random.default_rng(20)
    for _ in range(20):
        M = rng.uniform(-3.0, 3.0, (2, 2)) + np.diag([4.0, -5.0])
        rhs = rng.uniform(-2.0, 2.0, 2)
        singular, step = _step(M, rhs)
        assert not singular
        np.testing.assert_allclose(step, -np.linalg.solve(M, rhs), rtol=1e-12, atol=1e-14)


def test_two_by_two_step_solves_the_linearisation():
    """M step + rhs = 0 for a fixed case worked by hand: M = [[2, 1], [1, 3]], rhs = [1, 2],
    det 5, M^{-1} rhs = [(3 - 2) / 5, (-1 + 4) / 5] = [0.2, 0.6]."""
    M, rhs = np.array([[2.0, 1.0], [1.0, 3.0]]), np.array([1.0, 2.0])
    singular, step = _step(M, rhs)
    assert not singular
    np.testing.assert_allclose(step, [-0.2, -0.6], rtol=1e-14)
    np.testing.assert_allclose(M @ step + rhs, 0.0, atol=1e-14)
