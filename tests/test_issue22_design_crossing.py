"""Issue 22: every GFNI redkin computes leaves out the windows that straddle a singularity crossing, by
``workspace.gfni``'s rule (analysis.crossing): the design objectives (design.problem's DesignProblem
and ModelDesignProblem), the per-design sweep value (explore.objectives.design_values) and the batched
sweep evaluation (explore.batched), which the atlas plots.

The straddling design: manipulator A with strokes wide enough that reachability hides nothing, on a
box at large tilt, z 0.6..0.8, beta -1.3..-1.1, gamma -1.4..-1.3 (step 0.1), window 2 x 3 x 2 samples.
Along z from 0.6 to 0.7 at beta = -1.2, gamma = -1.4 the determinant of every counterpart's J_be(S)
changes sign (checked here by central finite differences of the inverse kinematics, independently of
the crossing code): the machine crosses a type-II singularity that no sample hits, inside the window
that the unchecked worst-best picks as the best.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from redkin.analysis import workspace as ws
from redkin.analysis.indices import counterpart_subsets
from redkin.analysis.kinematics import kinematic_state_T
from redkin.design import design_problem
from redkin.design.problem import LAMBDA0, DesignProblem
from redkin.design import evaluators
from redkin.explore.objectives import design_values, evaluate_batch
from redkin.io import load_model

LOWER, UPPER, STEP, WINDOW = [0.6, -1.3, -1.4], [0.8, -1.1, -1.3], [0.1, 0.1, 0.1], [0.1, 0.2, 0.1]
STROKE = (0.05, 5.0)
NAMES = ("gfni", "reach")
MODEL_DIR = Path(__file__).resolve().parents[1] / "src" / "redkin" / "models"


@pytest.fixture(scope="module")
def wide(tmp_path_factory):
    """A.toml with every leg's range STROKE and the straddling box as its [workspace]."""
    text = (MODEL_DIR / "A.toml").read_text()
    text = re.sub(r"range = \[[^\]]*\]", f"range = {list(STROKE)}", text)
    old = "[workspace]\nlower = [0.3, -0.2, -0.2]\nupper = [1.0, 0.2, 0.2]\nstep = [0.05, 0.05, 0.05]\nwindow = [0.1, 0.1, 0.1]\n"
    assert old in text
    text = text.replace(old, f"[workspace]\nlower = {LOWER}\nupper = {UPPER}\nstep = {STEP}\nwindow = {WINDOW}\n")
    text = re.sub(r"\n\[(windows|trajectories)\]\n[^\n]*\n", "\n", text).replace('name = "A"', 'name = "A-wide"')
    path = tmp_path_factory.mktemp("wide") / "A-wide.toml"
    path.write_text(text)
    return load_model(str(path))


def _fd_det_signs(model, p, h=1e-6):
    """Signs of det J_be(S) of every counterpart at pose p (3,), J_b = dq/dp by central differences."""
    cols = []
    for k in range(3):
        e = np.zeros(3)
        e[k] = h
        q = kinematic_state_T(model, np.stack([p + e, p - e], axis=1))["q"]
        cols.append((q[:, 0] - q[:, 1]) / (2 * h))
    J = np.stack(cols, axis=1)  # (m, 3)
    return np.array([np.sign(np.linalg.det(J[list(S)])) for S in counterpart_subsets(model.m, model.n)])


def _same(a, b):
    assert a.value == b.value
    np.testing.assert_array_equal(a.lower, b.lower)
    np.testing.assert_array_equal(a.upper, b.upper)


def test_the_unchecked_best_window_straddles_a_machine_crossing(wide):
    """The premise, by finite differences: the window the plain worst-best picks holds an edge across
    which every counterpart's determinant changes sign, and gfni picks another, worse window."""
    ref, wmap = ws.gfni(wide)
    w = wmap.grid.window_samples(WINDOW)
    plain = ws.worst_best(wmap.lfni, wmap.grid, w)
    assert np.isfinite(ref.value) and plain.value < ref.value and ref.straddling >= 1
    lo = np.array([0.6, -1.2, -1.4])
    assert (plain.lower <= lo).all() and (lo + [0.1, 0, 0] <= plain.upper + 1e-12).all()  # the edge is inside
    s0, s1 = _fd_det_signs(wide, lo), _fd_det_signs(wide, lo + [0.1, 0.0, 0.0])
    assert (s0 * s1 == -1).all()  # every counterpart crosses: the machine does


def test_design_objectives_and_the_batched_sweep_leave_the_straddling_window_out(wide):
    ref, _ = ws.gfni(wide)
    problem = design_problem(wide)
    x0 = problem.lambda0
    _same(problem.gfni(x0), ref)
    assert problem.gfni_values(x0[None])[0] == ref.value
    values, lower, upper, _, _ = design_values(problem, x0, NAMES, NAMES)
    assert values["gfni"] == ref.value
    np.testing.assert_array_equal(lower, ref.lower)
    np.testing.assert_array_equal(upper, ref.upper)
    assert evaluators.BatchEvaluator.of(problem, NAMES) is not None  # the batched path is the one under test
    X = np.stack([x0, x0])
    for fast in (True, False):
        out = evaluate_batch("t-cross-wide", wide, X, NAMES, NAMES, batched=fast)
        assert (out["values"][:, 0] == ref.value).all()
        np.testing.assert_array_equal(out["lower"], np.stack([ref.lower] * 2))
        np.testing.assert_array_equal(out["upper"], np.stack([ref.upper] * 2))
    # the paper family's problem (DesignProblem) on the same grid, window and strokes: A at lambda0
    paper = DesignProblem(lambda0=LAMBDA0, stroke=STROKE, grid=ws.PoseGrid(LOWER, UPPER, STEP), window=np.array(WINDOW))
    ref_paper, _ = ws.gfni(paper.model(LAMBDA0))
    _same(ref_paper, ref)
    _same(paper.gfni(LAMBDA0), ref)
    assert paper.gfni_values(np.stack([LAMBDA0, LAMBDA0])).tolist() == [ref.value] * 2


def test_the_batched_summary_with_and_without_straddle_equals_worst_best():
    """kernels.worst_best.worst_best_summary_3d and gfni_compiled.worst_best_min_3d with a straddle
    mask against workspace.worst_best on random maps and masks (NaN samples included)."""
    from redkin.kernels.gfni_compiled import worst_best_min_3d
    from redkin.kernels.worst_best import worst_best_summary_3d

    rng = np.random.default_rng(22)
    shape, w = (5, 4, 6), (2, 3, 2)
    grid = ws.PoseGrid(np.zeros(3), np.array(shape, float) - 1, np.ones(3))
    maps = rng.uniform(1.0, 2.0, size=(6,) + shape)
    maps[1, 2, 1, 3] = np.nan
    maps[5] = np.inf
    pos = tuple(k - v + 1 for k, v in zip(shape, w))
    masks = rng.random((6,) + pos) < 0.4
    masks[2] = True  # every window left out
    masks[3] = False
    best, corner, _, _, _ = worst_best_summary_3d(maps, *w, ws.TIE_ATOL, masks)
    mins = worst_best_min_3d(maps, *w, masks)
    for d in range(6):
        res = ws.worst_best(maps[d], grid, w, masks[d])
        assert best[d] == res.value == mins[d]
        np.testing.assert_array_equal(corner[d], res.lower if np.isfinite(res.value) else [-1, -1, -1])


@pytest.mark.parametrize("name", ["A", "B", "4-RRR", "3-PRS-UPS"])
def test_design_objective_at_the_default_design_is_gfni_bit_for_bit(name):
    """A shipped model with a [design] table: the design objective at its default design is
    ``workspace.gfni`` of the model (value, window and ties), and so is the batched sweep's value."""
    model = load_model(name)
    ref, _ = ws.gfni(model)
    problem = design_problem(model)
    got = problem.gfni(problem.lambda0)
    _same(got, ref)
    np.testing.assert_array_equal(got.ties, ref.ties)
    if evaluators.BatchEvaluator.of(problem, NAMES) is not None:
        out = evaluate_batch(f"t-cross-{name}", model, problem.lambda0[None], NAMES, NAMES)
        assert out["values"][0, 0] == ref.value
        np.testing.assert_array_equal(out["lower"][0], ref.lower)
        np.testing.assert_array_equal(out["upper"][0], ref.upper)
    if name == "A":  # the paper family's objective at lambda0 is A's
        paper = DesignProblem()
        _same(paper.gfni(LAMBDA0), ref)
        assert paper.gfni_values(LAMBDA0[None])[0] == ref.value


def test_design_grid_signs_equal_each_designs_own_signs(wide):
    """analysis.crossing.design_grid_signs_T of two designs (one call, the fused path) equals the signs
    of each design's built model (grid_signs_T), and the NumPy per-design path equals them too."""
    from redkin.analysis.crossing import design_grid_signs_T, grid_signs_T
    from redkin.design.variables import DesignVariables
    from redkin.kernels.backend import set_backend

    problem = design_problem(wide)
    X = np.stack([problem.lambda0, 0.5 * (problem.lower + problem.upper) + 0.05 * (problem.upper - problem.lower)])
    A, B = DesignVariables(wide).points(X)
    grid = ws.PoseGrid([0.1, -1.4, -1.4], [1.0, 1.4, 1.4], [0.1, 0.2, 0.2])
    sub = counterpart_subsets(wide.m, wide.n)
    got = design_grid_signs_T(wide, grid.axes, A, B, sub)
    ref = np.stack([grid_signs_T(problem.model(x), grid.axes, sub) for x in X])
    assert (ref == 1).any() and (ref == -1).any() and not np.array_equal(ref[0], ref[1])
    np.testing.assert_array_equal(got, ref)
    try:
        set_backend("numpy")
        np.testing.assert_array_equal(design_grid_signs_T(wide, grid.axes, A, B, sub), ref)
    finally:
        set_backend(None)
    # within strokes: the reference's signs at the poses in stroke (every leg's q in its range, by the
    # NumPy kinematic state of each design's model), the placeholder +1 elsewhere; the LFNI kernel's
    # signs of the same pass equal them, and its LFNI is the one without signs, bit for bit
    within = design_grid_signs_T(wide, grid.axes, A, B, sub, within_strokes=True)
    pts = grid.points().reshape(-1, 3).T
    in_stroke = []
    for d, x in enumerate(X):
        built = problem.model(x)
        q = kinematic_state_T(built, pts)["q"]
        ok = ((q >= built.strokes[:, :1]) & (q <= built.strokes[:, 1:])).all(axis=0)
        assert 0 < ok.sum() < ok.size
        in_stroke.append(ok)
        np.testing.assert_array_equal(within[d][:, ok], ref[d][:, ok])
        assert (within[d][:, ~ok] == 1).all()
    tables = ws.model_kernel_tables(wide, sub)
    L, bits = ws.distance_lfni_grid_T(wide, grid.axes, A, B, tables, signs=True)
    for d in range(len(X)):  # the sign bits of the poses in stroke, from the reference's signs
        want = [(1 if (r == 1).any() else 0) | (2 if (r == -1).any() else 0) | (4 if (r == 0).any() else 0)
                for r in ref[d][:, in_stroke[d]]]
        assert bits[d].tolist() == want
    np.testing.assert_array_equal(L, ws.distance_lfni_grid_T(wide, grid.axes, A, B, tables))
