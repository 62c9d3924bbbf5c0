"""Tests for the survivors of the blind mutation sample (benchmarks/mutation.py, seed 1798080300,
issue 20): the exclusion code table, the trajectory memory estimate against tracemalloc, the closed
window of control_modes, a distance leg of exactly 1 m, and the tool Jacobian of the frames kernel."""


import numpy as np
import pytest

import redkin.analysis.control as control
import redkin.analysis.forward as forward
import redkin.analysis.monte_carlo as monte_carlo
import redkin.analysis.trajectory as trajectory
import redkin.analysis.workspace as workspace
from conftest import on_backend, tracemalloc_peak
from redkin.cases.paper import paper_trajectory
from redkin.chains import Chain, Rigid, Spherical, Universal, Prismatic, solve_leg_ik
from redkin.chains.closed_forms import DistanceIK, with_closed_form


# ---------------------------------------------------------------- exclusion codes


def test_exclusion_code_table():
    """The published table (exclusion_label's docstring; the npz files of `simulate workspace --out`
    store these numbers): 1-6 the reachability reasons, 8 + status for a failed exact FK, so
    9 max_iterations ... 13 unreachable."""
    expected = {9: "max_iterations", 10: "singular", 11: "non_finite", 12: "diverged", 13: "unreachable"}
    status = np.arange(1, 6)
    np.testing.assert_array_equal(monte_carlo._fk_codes(status, np.zeros(5, bool)), list(expected))
    for code, name in expected.items():
        assert monte_carlo.exclusion_label(code) == f"{monte_carlo.EXCLUDED_FK}: {name}"
        assert forward.FK_STATUS[code - 8] == name
    assert monte_carlo.exclusion_label(5) == monte_carlo.EXCLUDED_FK  # converged, refused by the check
    assert monte_carlo.exclusion_label(0) == ""


# ---------------------------------------------------------------- trajectory memory estimate


@pytest.mark.parametrize("samples, runs, factor", [
    (100, 6000, 2.0),  # many runs: the per-(run, sample) term dominates (~240 B measured of 320 B)
    (20000, 1, 6.0),  # one long run: the per-sample term (80 floats per sample and strategy, generous) dominates
])
def test_trajectory_estimate_bounds_the_measured_peak(B, samples, runs, factor):
    """trajectory_bytes is an upper bound of simulate_trajectory's tracemalloc peak (model B, all 8
    strategies), within the stated factor: an estimate that drops or shrinks a term fails here."""
    window = ([0.45, -0.05, -0.2], [0.55, 0.05, -0.1])
    t, p = paper_trajectory(window, samples=50)
    trajectory.simulate_trajectory(B, p, t, runs=20).table()  # the kernels' first load is not per sample
    t, p = paper_trajectory(window, samples=samples)
    peak = tracemalloc_peak(lambda: trajectory.simulate_trajectory(B, p, t, runs=runs).table())
    est = trajectory.trajectory_bytes(B, samples, runs, len(trajectory.all_strategies(B)))
    assert peak <= est <= factor * peak, (peak, est)


# ---------------------------------------------------------------- control window


def test_control_window_is_closed_with_its_slack(A):
    """A window's samples are those within 1e-9 of its closed box: a sample at exactly hi + 1e-9
    (in floating point) still counts."""
    grid = workspace.PoseGrid(A.workspace.lower, A.workspace.upper, [0.05] * 3)
    g = grid.axes[0][4]
    hi0 = g - 1e-9
    for _ in range(200):  # the float whose sum with 1e-9 rounds to the sample exactly
        if hi0 + 1e-9 == g:
            break
        hi0 = np.nextafter(hi0, np.inf if hi0 + 1e-9 < g else -np.inf)
    assert hi0 + 1e-9 == g
    lo, hi = grid.lower.copy(), grid.upper.copy()
    hi[0] = hi0
    inside = control._window_region(grid, (lo, hi), grid.points())
    expected = np.zeros(grid.shape, bool)
    expected[:5] = True  # axis-0 samples 0..4, every sample of the other axes
    np.testing.assert_array_equal(inside, expected)


# ---------------------------------------------------------------- closed-form distance leg of 1 m


def test_distance_leg_of_exactly_one_metre_gets_its_closed_form(rng):
    """A U-P-S leg whose reference length |A0 - B| is exactly 1.0 m (only 0 m refuses the closed
    form): recognised as DistanceIK, and equal to the general Newton solution."""
    X, Y = np.eye(3)[:2]
    B, A0 = np.array([0.0, 0.0, -0.5]), np.array([0.0, 0.0, 0.5])
    assert float(np.linalg.norm(A0 - B)) == 1.0
    leg = with_closed_form(Chain((Universal(B, (X, Y)), Rigid(), Prismatic(A0 - B), Spherical(A0)),
                                 np.eye(3), np.array([0.0, 0.0, 0.5]), name="UPS", actuated=2))
    assert isinstance(leg.closed_form, DistanceIK)
    from scipy.spatial.transform import Rotation

    R = Rotation.from_rotvec(rng.uniform(-0.3, 0.3, (10, 3))).as_matrix()
    r = rng.uniform([-0.1, -0.1, 0.4], [0.1, 0.1, 0.6], (10, 3))
    closed, newton = leg.closed_form.solve(leg, R, r), solve_leg_ik(leg, R, r)
    assert (closed.reason == "converged").all() and (newton.reason == "converged").all()
    np.testing.assert_allclose(closed.theta, newton.theta, atol=1e-9)


# ---------------------------------------------------------------- tool Jacobian of the frames kernel


def test_frames_value_kernel_with_a_sideways_tool():
    """kernels.lfni.distance_lfni_T (distance legs, n = 3, frames passed in: the x-y-phi pose, where
    J_w e_phi = e_z and R tool has a y component, so J_t's x row gets -t_y from Eq. 16) equals the
    NumPy reference's LFNI (1e-12: frames and R A summed in other orders)."""
    from test_issue20_mutation_gaps6 import planar_machine

    model = planar_machine()  # tool (0.05, 0.02, 0.1) m
    P = np.random.default_rng(5).uniform([-0.1, -0.1, -0.5], [0.1, 0.1, 0.5], (200, 3))
    pT = P.T.copy()
    ref, new = (on_backend(b, lambda: workspace.lfni_values_T(model, pT)) for b in ("numpy", "numba"))
    ok = np.isfinite(ref)
    assert ok.sum() >= 50 and np.array_equal(ok, np.isfinite(new))
    np.testing.assert_allclose(new[ok], ref[ok], rtol=1e-12, atol=0)
