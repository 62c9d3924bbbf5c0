"""Workspace grid, reachability and GFNI (Eqs. 27-29) against brute force and the paper's settings."""

import itertools

import numpy as np
import pytest

from redkin.kinematics import inverse_kinematics
from redkin.indices import local_indices
from redkin.workspace import PoseGrid, STROKE, evaluate_poses, evaluate_workspace, gfni, worst_best


def brute_force_gfni(values, w):
    """Explicit loop over every window position: worst inside, best over positions, all ties."""
    shape = values.shape
    best, corners = np.inf, []
    for corner in itertools.product(*[range(s - k + 1) for s, k in zip(shape, w)]):
        block = values[tuple(slice(c, c + k) for c, k in zip(corner, w))]
        worst = block.max()
        if worst < best - 1e-9:
            best, corners = worst, [corner]
        elif worst == best or abs(worst - best) <= 1e-9:
            corners.append(corner)
    return best, corners


@pytest.mark.parametrize(
    "shape, w",
    [((9, 7), (3, 2)), ((6, 5, 7), (3, 3, 3)), ((4, 3, 3, 3, 3, 4), (2, 2, 1, 2, 2, 3))],
)
def test_gfni_equals_brute_force_with_inf_and_ties(shape, w, rng):
    step = np.full(len(shape), 0.05)
    grid = PoseGrid(np.zeros(len(shape)), (np.array(shape) - 1) * step, step)
    for trial in range(5):
        values = np.round(rng.uniform(1, 2, size=shape), 1)  # coarse values: many ties
        values[rng.uniform(size=shape) < 0.1] = np.inf
        result = worst_best(values, grid, w)
        best, corners = brute_force_gfni(values, w)
        assert result.value == best
        if np.isfinite(best):
            expected = np.array([[grid.axes[k][c[k]] for k in range(len(shape))] for c in corners])
            np.testing.assert_allclose(result.ties[:, 0], expected)
            np.testing.assert_allclose(result.lower, expected[0])
            np.testing.assert_allclose(result.upper, expected[0] + (np.array(w) - 1) * step)


def test_all_unreachable_gives_inf(rng):
    grid = PoseGrid([0, 0], [0.2, 0.2], [0.05, 0.05])
    res = worst_best(np.full(grid.shape, np.inf), grid, (3, 3))
    assert res.value == np.inf and not res.finite and len(res.ties) == 0


def test_paper_gfni_and_windows(A, B):
    """Conventions' settings: GFNI within 1 % of the paper's values; B's window as the paper's."""
    rA, _ = gfni(A)
    rB, _ = gfni(B)
    assert abs(rA.value / 1.847 - 1) < 0.01
    assert abs(rB.value / 1.4103 - 1) < 0.01
    np.testing.assert_allclose(rB.lower, [0.55, -0.05, -0.2], atol=1e-12)
    np.testing.assert_allclose(rB.upper, [0.65, 0.05, -0.1], atol=1e-12)
    # A: the paper's z and gamma ranges (conventions.md: beta differs, the exact limits are unknown)
    np.testing.assert_allclose(rA.lower[[0, 2]], [0.5, -0.15], atol=1e-12)
    np.testing.assert_allclose(rA.upper[[0, 2]], [0.6, -0.05], atol=1e-12)
    # mirror symmetry: the gamma-mirrored window is tied
    assert any(np.allclose(t[0], [0.55, -0.05, 0.1]) for t in rB.ties)


def test_grid_alignment_and_samples(A):
    grid = PoseGrid.from_settings(A.workspace)
    assert grid.shape == (15, 9, 9)
    assert np.any(np.isclose(grid.axes[1], 0.0)) and grid.axes[0][0] == 0.3 and grid.axes[0][-1] == 1.0
    np.testing.assert_array_equal(grid.window_samples([0.1, 0.1, 0.1]), [3, 3, 3])


def test_reachability_reasons_match_stroke(A):
    wmap = evaluate_workspace(A)
    q = inverse_kinematics(A, wmap.grid.points())[0]
    violated = (q < 0.48) | (q > 0.80)
    np.testing.assert_array_equal(wmap.stroke_violated, violated)
    np.testing.assert_array_equal(wmap.reachable, ~violated.any(-1))
    assert (wmap.reason[~wmap.reachable] & STROKE).all()
    assert np.isinf(wmap.lfni[~wmap.reachable]).all()
    np.testing.assert_allclose(wmap.lfni[wmap.reachable], local_indices(A, wmap.grid.points()[wmap.reachable]).lfni)
    assert wmap.mean_lfni() == pytest.approx(wmap.lfni[wmap.reachable].mean())


def test_passive_joint_limit_flags(A):
    from redkin.model import Leg

    tight = tuple(
        Leg(leg.name, leg.joints, leg.base_point, leg.platform_point, leg.stroke, leg.base_axes, leg.platform_axes,
            leg.label, base_cone_max=0.05)
        for leg in A.legs
    )
    ev = evaluate_poses(A.replace(legs=tight), [[0.6, 0.0, -0.1], [0.6, 0.0, 0.0]])
    assert not ev.reachable.any() and (ev.reason & 4).all()


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(lower=[0, 0], upper=[0.2, 0.2], step=[0.03, 0.05]), "does not divide"),
        (dict(lower=[0.2, 0], upper=[0.1, 0.2], step=[0.05, 0.05]), "lower > upper"),
        (dict(lower=[-0.12, 0], upper=[0.18, 0.2], step=[0.05, 0.05]), "does not divide|0 must be a sample"),
        (dict(lower=[0, 0], upper=[0.2, 0.2], step=[0.0, 0.05]), "step must be > 0"),
    ],
)
def test_bad_grids(kwargs, match):
    with pytest.raises(ValueError, match=match):
        PoseGrid(**kwargs)


def test_window_larger_than_box():
    grid = PoseGrid([0, 0], [0.2, 0.2], [0.05, 0.05])
    with pytest.raises(ValueError, match="larger than the box"):
        grid.window_samples([0.1, 0.3])
    with pytest.raises(ValueError, match="does not divide"):
        grid.window_samples([0.1, 0.07])
