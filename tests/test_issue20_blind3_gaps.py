"""Issue 20: the real survivors of the blind mutation sample drawn with seed 1798089889 (on cdd03fb).

- chains/chain.py:38 (``R.setflags(write=False)`` -> True): a chain's home frame must stay read-only
  (the model is immutable data).
- chains/motion.py:285 (``np.tile(..., (L, 1))`` -> (L, 2)): the general derived-motion solve (no
  fast path: the planar 3-RPR) was never held to central differences of its own frames.
- chains/closed_forms.py:393: a rail-link leg's status on a finite pose far away must be
  "unreachable" (it said "non_finite", from the overflowed intermediate values), NaN input
  "non_finite".
"""

from __future__ import annotations

import numpy as np
import pytest

from redkin.chains import chain as chain_module
from redkin.chains import closed_forms, examples
from redkin.chains import motion as chain_motion
from redkin.chains.solve import STATUS
from redkin.io import load_model


def test_a_chain_home_frame_is_read_only():
    chain = chain_module.Chain((), np.eye(3), np.array([0.0, 0.0, 0.5]))
    for array in (chain.home_R, chain.home_r, chain.home_values):
        assert not array.flags.writeable
    with pytest.raises(ValueError):
        chain.home_R[0, 0] = 2.0
    with pytest.raises(ValueError):
        chain.home_r[2] = 0.0


@pytest.mark.parametrize("name", ["3-RPR", "xy-3RR"])
def test_general_derived_motion_rates_are_the_central_differences(name):
    motion = load_model(name).parameterisation.motion
    assert isinstance(motion, chain_motion.DerivedMotion)
    rng = np.random.default_rng(3)
    model = load_model(name)
    p = model.nominal_pose() + 0.3 * (rng.random((4, model.n)) - 0.5) * (model.workspace.upper - model.workspace.lower)
    sol = motion.solve(p)
    assert (sol.status == 0).all()
    h = 1e-6
    for j in range(model.n):
        e = np.zeros(model.n)
        e[j] = h
        plus, minus = motion.solve(p + e), motion.solve(p - e)
        np.testing.assert_allclose(sol.J_r[..., j], (plus.r - minus.r) / (2 * h), atol=1e-8)
        W = np.einsum("nij,nkj->nik", (plus.R - minus.R) / (2 * h), sol.R)  # [omega] = R' R^T
        omega = np.stack([W[:, 2, 1], W[:, 0, 2], W[:, 1, 0]], axis=-1)
        np.testing.assert_allclose(sol.J_w[..., j], omega, atol=1e-8)


def test_rail_link_status_far_away_is_unreachable_and_nan_is_non_finite():
    motion, legs = examples.prs_ups()
    leg = next(c for c in legs if isinstance(c.closed_form, closed_forms.RailLinkIK))
    cf = leg.closed_form
    N = 3
    r = np.array([[0.0, 1e200, np.nan], [0.0, 0.0, 0.0], [0.45, 0.0, 0.45]])  # (3, N): home, far, NaN
    R = np.repeat(np.eye(3)[:, :, None], N, axis=2)
    J = np.zeros((3, 3, N))
    _, _, status = cf.actuation_T(leg, r, R, J, J)
    names = [STATUS[s] for s in status]
    assert names[1] == "unreachable" and names[2] == "non_finite"


def test_compiled_design_memory_estimate_bounds_the_peak_where_the_designs_dominate():
    """design/problem.py:88 ('+' -> '-' survived): with a one-sample grid the designs' joint centres
    (A, B: 2 x 12 floats a design) are most of the peak, which the estimate must still bound."""
    from conftest import tracemalloc_peak
    from redkin.analysis.workspace import PoseGrid
    from redkin.design import problem as design
    from redkin.kernels.backend import compiled

    if not compiled():
        pytest.skip("the compiled path's estimate")
    problem = design.DesignProblem(grid=PoseGrid([0.6, -0.05, -0.1], [0.6, -0.05, -0.1], [0.05, 0.05, 0.05]),
                                   window=np.zeros(3))
    D = 20_000
    lams = problem.lambda0 * np.random.default_rng(1).uniform(0.95, 1.05, (D, 4))
    problem.lfni_maps(lams[:2])  # compile and warm outside the measurement
    peak = tracemalloc_peak(lambda: problem.lfni_maps(lams))
    est = design.design_bytes(D, 1)
    assert 2 * 12 * 8 * D <= peak <= est <= 3 * peak


def test_a_derived_motion_without_constraining_legs_needs_all_six_coordinates():
    """The model loader refused it; the API raised an IndexError from inside the solve."""
    with pytest.raises(Exception, match="no leg constrains the platform, so it has 6 DOF, not the 3"):
        chain_motion.DerivedMotion(chain_motion.XYZRxRyRz(), ("x", "y", "z"), (), np.zeros(6))
    six = chain_motion.DerivedMotion(chain_motion.XYZRxRyRz(), ("x", "y", "z", "alpha", "beta", "gamma"), (), np.zeros(6))
    sol = six.solve(np.array([[0.1, 0.2, 0.3, 0.0, 0.1, 0.0]]))
    assert (sol.status == 0).all() and np.allclose(sol.r, [[0.1, 0.2, 0.3]])
