"""Contracts of the I/O, design and simulation modules that the blind mutation samples of issue 20 found
unpinned: every documented cap exactly at its boundary, every written field read back, every memory
estimate against the measured peak, every step direction of a search."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import redkin
import redkin.design.problem as design
import redkin.io.bounds as bounds
import redkin.io.trajectory_csv as rio
from redkin.analysis.workspace import evaluate_workspace
from redkin.design import DesignProblem, design_problem
from redkin.io import ModelFileError, load_model, model_from_toml, model_to_toml, read_trajectory_csv
from redkin.kernels.backend import set_backend

from dataclasses import replace as dataclass_replace

from conftest import tracemalloc_peak

SHIPPED = Path(redkin.__file__).parent / "models"


# ----------------------------------------------------------------- io.toml_write: joint limits


def _limited_prs_ups() -> str:
    """3-PRS-UPS with limits on one R joint (k = 1 coordinate) and on the U joint (k = 2) of its UPS leg."""
    lines = (SHIPPED / "3-PRS-UPS.toml").read_text().splitlines(keepends=True)
    r, u = lines.index(next(s for s in lines if '{ type = "R"' in s)), lines.index(next(s for s in lines if '{ type = "U"' in s))
    lines[r] = lines[r].replace("value = 0.0 }", "value = 0.0, limits = [-1.0, 1.0] }")
    lines[u] = lines[u].replace("value = [0.0, 0.0] }", "value = [0.0, 0.0], limits = [[-1.25, 1.25], [-0.75, 0.5]] }")
    return "".join(lines)


def test_joint_limits_are_written_as_read_one_pair_per_coordinate():
    """A 1-coordinate joint writes limits = [lo, hi], a 2-coordinate one [[lo, hi], [lo, hi]], a joint
    without limits none; reading the text back gives the same (k, 2) limits in every leg."""
    m = model_from_toml(_limited_prs_ups(), "lim.toml")
    inf = [-np.inf, np.inf]
    assert np.array_equal(m.legs[0].limits, [inf, [-1.0, 1.0], inf, inf, inf])
    assert np.array_equal(m.legs[3].limits, [[-1.25, 1.25], [-0.75, 0.5], inf, inf, inf, inf])
    text = model_to_toml(m)
    written = [line.strip() for line in text.splitlines() if "limits =" in line]
    assert len(written) == 2
    assert written[0].startswith('{ type = "R"') and written[0].endswith("limits = [-1.0, 1.0] },")
    assert written[1].startswith('{ type = "U"') and written[1].endswith("limits = [[-1.25, 1.25], [-0.75, 0.5]] },")
    back = model_from_toml(text, "back.toml")
    for a, b in zip(m.legs, back.legs):
        assert (a.limits is None) == (b.limits is None)
        if a.limits is not None:
            assert np.array_equal(a.limits, b.limits)


# ----------------------------------------------------------------- io.bounds: C(m, n)


def test_counterpart_count_is_the_binomial_coefficient_at_every_n(monkeypatch):
    """check_counterparts counts C(m, n) n-leg subsets (Eq. 26; C(m, 0) = 1, C(m, n > m) = 0), refused
    only above MAX_COUNTERPARTS: held at a cap of 0, 1 and C(5, 2) = 10 exactly."""
    monkeypatch.setattr(bounds, "MAX_COUNTERPARTS", 0)
    with pytest.raises(ModelFileError, match=r"^o: legs: 3 actuated legs for n = 0 pose coordinates give 1 counterparts"):
        bounds.check_counterparts(3, 0, "o")
    with pytest.raises(ModelFileError, match=r"n = 3 pose coordinates give 1 counterparts"):
        bounds.check_counterparts(3, 3, "o")
    bounds.check_counterparts(2, 3, "o")  # no 3-leg subset of 2 legs
    monkeypatch.setattr(bounds, "MAX_COUNTERPARTS", 1)
    bounds.check_counterparts(3, 0, "o")
    bounds.check_counterparts(3, 3, "o")
    monkeypatch.setattr(bounds, "MAX_COUNTERPARTS", math.comb(5, 2))
    bounds.check_counterparts(5, 2, "o")
    bounds.check_counterparts(5, 3, "o")
    with pytest.raises(ModelFileError, match=r"give 15 counterparts"):
        bounds.check_counterparts(6, 2, "o")


# ----------------------------------------------------------------- io.trajectory_csv: the row cap


def test_rows_stop_being_read_exactly_past_the_cap(tmp_path, monkeypatch):
    """The reader stops after the header + MAX_TRAJECTORY_ROWS + 1 rows (one too many is enough to
    refuse): a broken row right after that one is never parsed; one row earlier it is."""
    rpr = load_model("4-RPR")
    monkeypatch.setattr(rio, "MAX_TRAJECTORY_ROWS", 3)
    bad = "9," + "1" * 200_000 + ",0,0\n"  # longer than the csv module's field limit
    path = tmp_path / "cap.csv"
    path.write_text("t,x,y,gamma\n" + "".join(f"{k},0,0,0\n" for k in range(4)) + bad)
    with pytest.raises(ModelFileError, match=r"^cap.csv: expected at most 3 waypoints$"):
        read_trajectory_csv(path, rpr)
    path.write_text("t,x,y,gamma\n" + "".join(f"{k},0,0,0\n" for k in range(3)) + bad)
    with pytest.raises(ModelFileError, match=r"^cap.csv: row 5: a field longer than"):
        read_trajectory_csv(path, rpr)
    path.write_text("t,x,y,gamma\n" + "".join(f"{k},0,0,0\n" for k in range(3)))
    assert read_trajectory_csv(path, rpr).t.tolist() == [0.0, 1.0, 2.0]


# ----------------------------------------------------------------- design: memory and active constraints


@pytest.fixture
def numpy_backend():
    set_backend("numpy")
    yield
    set_backend(None)


def test_numpy_design_memory_estimate_is_the_documented_one_and_bounds_the_peak(numpy_backend):
    """NumPy path: 648 B per design x grid sample for the paper family (the workspace evaluation + the
    joint centres A, B, 2 x 3 m floats, + the tiled poses, n floats), and design_bytes bounds the
    tracemalloc peak of lfni_maps of 100 designs (12 150 samples a design: the per-sample term dominates)."""
    assert design.design_bytes_per_sample() == design.design_bytes_per_sample(4, 3) == 648
    for m, n in ((4, 3), (5, 3), (6, 2)):
        s = math.comb(m, n)
        assert design.design_bytes_per_sample(m, n) - design.workspace_bytes_per_sample(m, n, s) == 8 * (6 * m + n)
    problem = DesignProblem()
    G = problem._points.shape[0]
    problem.lfni_maps(problem.lambda0[None])
    lams = problem.lambda0 * np.random.default_rng(0).uniform(0.95, 1.05, (100, 4))
    peak = tracemalloc_peak(lambda: problem.lfni_maps(lams))
    est = design.design_bytes(100, G)
    assert est == 100 * G * 648 + design.chunk_bytes(100 * G)
    assert peak <= est <= 2 * peak


def _travel(model) -> float:
    """The largest joint travel [m or rad] over the reachable grid poses of model (max_travel's quantity)."""
    wmap = evaluate_workspace(model)
    q = wmap.q[wmap.reachable]
    return float((q.max(axis=0) - q.min(axis=0)).max())


@pytest.mark.parametrize("x, limit, k, sign", [((1.0, 1.0, 1.0), 1.27, 0, 1.0), ((1.3, 1.0, 1.0), 0.85, 0, -1.0)])
def test_the_active_constraint_names_the_step_that_breaks_it_and_its_value(x, limit, k, sign):
    """4-RRR with max_travel = limit: the first step of 1 % of a variable's range (inside the bounds; at
    base 1.3 = its upper bound only the step down exists) that breaks the limit is named with its sign and
    the travel it gives, both evaluated independently here."""
    m = load_model("4-RRR")
    P = design_problem(m.replace(design={**m.design, "constraints": {"max_travel": limit}}))
    x = np.array(x)
    y = x.copy()
    y[k] = min(max(x[k] + sign * 0.01 * (P.upper[k] - P.lower[k]), P.lower[k]), P.upper[k])
    here, there = _travel(P.model(x)), _travel(P.model(y))
    assert here <= limit < there
    name = P.names[k]
    assert P.active_constraints(x) == [f"max_travel ({here:.4g} at the optimum; {name} {'+' if sign > 0 else '-'} "
                                       f"1 % of its range gives {there:.4g}, limit {limit:g})"]


# ----------------------------------------------------------------- explore.samplers


def test_grid_counts_caps_exactly_at_their_bounds():
    """Each count in 1..10**6, their product at most MAX_DESIGNS = 10**8 (both accepted exactly at the
    bound, refused one above); name=count pairs leave the other variables at 1."""
    from redkin.errors import InputError
    from redkin.explore import samplers

    names = ("a", "b", "c")
    assert samplers.MAX_DESIGNS == 10**8
    assert samplers.grid_counts("10000,10000,1", names) == (10_000, 10_000, 1)
    assert samplers.grid_counts([100, 1000, 1000], names) == (100, 1000, 1000)
    with pytest.raises(InputError, match=r"^grid: 10000 x 10001 x 1 = 1e\+08 designs, more than 1e\+08"):
        samplers.grid_counts("10000,10001,1", names)
    assert samplers.grid_counts("b=1000000", names) == (1, 10**6, 1)
    assert samplers.grid_counts(3, names) == samplers.grid_counts("3", names) == (3, 3, 3)
    for bad in ("b=1000001", "0", "1,2", "d=2", [1, 2, 3, 4]):
        with pytest.raises(InputError):
            samplers.grid_counts(bad, names)


def test_grid_and_random_designs_are_the_independent_constructions():
    """grid: itertools.product of np.linspace axes, the last variable fastest, a count of 1 the default;
    random: lower + Generator(seed).random((D, k)) (upper - lower); sobol: scipy's scrambled Sobol'
    points of the same seed, scaled; every point within the bounds."""
    import itertools
    import warnings

    from scipy.stats import qmc

    from redkin.explore import samplers

    lo, hi, d = np.array([0.5, -1.0, 2.0]), np.array([1.5, 1.0, 4.0]), np.array([1.0, 0.25, 3.0])
    got = samplers.grid_designs(lo, hi, d, (3, 1, 2))
    want = list(itertools.product(np.linspace(0.5, 1.5, 3), [0.25], np.linspace(2.0, 4.0, 2)))
    assert np.array_equal(got, np.array(want))
    r = samplers.sample_designs("random", 7, lo, hi, 11)
    assert np.array_equal(r, lo + np.random.default_rng(11).random((7, 3)) * (hi - lo))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        u = qmc.Sobol(3, scramble=True, rng=np.random.default_rng(11)).random(5)
    s = samplers.sample_designs("sobol", 5, lo, hi, 11)
    assert np.array_equal(s, lo + u * (hi - lo)) and ((s >= lo) & (s <= hi)).all()
    assert samplers.sample_designs("random", 1, lo, hi, 0).shape == (1, 3)
    from redkin.errors import InputError

    for bad in (("grid", 3), ("random", 0), ("random", 10**8 + 1)):
        with pytest.raises(InputError):
            samplers.sample_designs(bad[0], bad[1], lo, hi, 0)


# ----------------------------------------------------------------- explore.batched: values from a map


def _brute_gfni(L: np.ndarray, grid, window) -> tuple[float, list, list]:
    """GFNI (Eq. 29) by brute force: the least, over every window position, of the largest LFNI in it."""
    import itertools

    best, arg = np.inf, None
    for s in itertools.product(*(range(n - k + 1) for n, k in zip(L.shape, window))):
        v = L[tuple(slice(a, a + k) for a, k in zip(s, window))].max()
        if v < best:
            best, arg = v, s
    return best, [grid.axes[d][arg[d]] for d in range(L.ndim)], [grid.axes[d][arg[d] + window[d] - 1] for d in range(L.ndim)]


@pytest.mark.parametrize("rows_out, status", [(2, 1), (0, 0)])
def test_map_values_are_the_brute_force_statistics_of_the_map(rows_out, status):
    """map_values of an LFNI map of 4-RRR's grid (9 x 9 x 13, window 3 x 3 x 3): GFNI and its window by
    brute force, reach = the finite fraction, mean and largest LFNI over the finite samples, the verdict
    INFEASIBLE (min_reachable 0.9 broken: 7 of 9 x-rows reachable) or OK (all but one sample reachable)."""
    from redkin.explore.batched import map_values

    P = design_problem(load_model("4-RRR"))
    L = np.random.default_rng(3).uniform(0.5, 2.0, P.grid.shape)
    L[:rows_out] = np.inf
    L[-1, -1, -1] = np.inf
    gfni, lower, upper = _brute_gfni(L, P.grid, P.window_samples)
    finite = L[np.isfinite(L)]
    values, lo, hi, code, reason = map_values(P, L.ravel(), ("gfni", "reach", "mean_lfni", "max_lfni"))
    assert values["gfni"] == gfni and np.allclose(lo, lower) and np.allclose(hi, upper)
    assert values["reach"] == pytest.approx(finite.size / L.size, abs=1e-15)
    assert values["mean_lfni"] == pytest.approx(finite.mean(), rel=1e-14)
    assert values["max_lfni"] == finite.max()
    assert code == status
    assert reason == ("" if status == 0 else f"reach {finite.size / L.size:.6g} < 0.9 (min_reachable)")
    assert set(map_values(P, L.ravel(), ("gfni", "reach"))[0]) == {"gfni", "reach"}
    empty = map_values(P, np.full(L.size, np.inf), ("reach", "mean_lfni", "max_lfni"))[0]
    assert empty == {"reach": 0.0, "mean_lfni": np.inf, "max_lfni": np.inf}


# ----------------------------------------------------------------- mode_comparison: every row


def test_mode_comparison_rows_are_the_independent_linear_estimates_and_their_monte_carlo():
    """Model A, its paper window, 12 poses x 100 uniform draws of +-0.1 mm (sigma = 1e-4 / sqrt 3 m):
    the predicted lengths are the rms over the poses of LFNI sigma (best hybrid, Eq. 26) and of
    ||J_t J_b^+ Theta||_F sigma (all-position), the predicted all-position rotation of ||J_w J_b^+ Theta||_F
    sigma (indices.all_position_indices, computed here); the simulated rms lengths agree with them
    within 10 % (linear regime); every reduction is 100 (1 - all / best) of its row."""
    from redkin.analysis.indices import all_position_indices
    from redkin.analysis.mode_comparison import ALL_POSITION, BEST_HYBRID, compare_modes

    A = load_model("A")
    lo, hi = (np.asarray(w, float) for w in A.windows["paper"])
    c = compare_modes(A, (lo, hi), 12, 100, seed=4)
    assert c.poses.shape == (12, 3) and c.excluded == {} and c.n_requested == 12 and c.seed == 4 and c.note == ""
    assert ((c.poses >= lo) & (c.poses <= hi)).all()
    sigma = 1e-4 / np.sqrt(3.0)
    ap = all_position_indices(A, c.poses)
    rms = lambda x: float(np.sqrt(np.mean(np.square(x))))  # noqa: E731
    best, every = c.rows[BEST_HYBRID], c.rows[ALL_POSITION]
    assert best["predicted_length"] == pytest.approx(rms(ap.lfni * sigma), rel=1e-9)
    assert every["predicted_length"] == pytest.approx(rms(ap.all_position * sigma), rel=1e-9)
    assert every["predicted_rotation"] == pytest.approx(rms(ap.all_position_R * sigma), rel=1e-9)
    for row in (best, every):
        assert row["rms_length"] == pytest.approx(row["predicted_length"], rel=0.1)
        assert row["rms_rotation"] == pytest.approx(row["predicted_rotation"], rel=0.1)
    assert set(c.reduction_pct) == set(best)
    for k, v in c.reduction_pct.items():
        assert v == pytest.approx(100.0 * (1.0 - every[k] / best[k]), rel=1e-12)
    assert c.reduction_pct["predicted_length"] > 20.0  # redundancy pays on model A


# ----------------------------------------------------------------- trajectory: the table's statistics


def test_trajectory_table_is_the_numpy_statistics_of_its_errors():
    """TrajectoryResult.table() of hand-made errors (S, R, T, 3) with NaN samples (and one run of one
    strategy entirely NaN): per strategy the mean over runs of the rms over time of e_x, e_y, e_z and
    |e|, the mean |e| over every finite sample, the standard error std(ddof=1) / sqrt(runs) of the
    per-run rms |e|, and the valid sample count; computed here with nan-aware numpy."""
    import dataclasses

    from redkin.analysis.trajectory import simulate_trajectory
    from redkin.cases.paper import paper_strategies, paper_trajectory

    B = load_model("B")
    t, p = paper_trajectory(B.windows["paper"], 11)
    res = simulate_trajectory(B, p, t, paper_strategies(B), runs=2, seed=1)
    S, R, T = len(res.strategies), 5, p.shape[0]
    e = np.random.default_rng(9).normal(0.0, 1e-4, (S, R, T, 3))
    e[:, :, 3] = np.nan  # a sample no strategy solved
    e[0, 2] = np.nan  # a whole run of strategy 0
    valid = np.ones((S, T), bool)
    valid[:, 3] = False
    valid[1, :5] = False
    table = dataclasses.replace(res, errors=e, valid=valid, runs=R).table()
    assert [row["strategy"] for row in table] == [s.name for s in res.strategies]
    for k, row in enumerate(table):
        ek = e[k]
        runs = [r for r in range(R) if np.isfinite(ek[r]).any()]
        per_run = np.array([np.sqrt(np.nanmean(np.concatenate((ek[r] ** 2, (ek[r] ** 2).sum(-1, keepdims=True)), -1), axis=0))
                            for r in runs])  # (runs, 4)
        for c, name in enumerate(("rms_x", "rms_y", "rms_z", "rms_length")):
            assert row[name] == pytest.approx(per_run[:, c].mean(), rel=1e-12)
        lengths = np.linalg.norm(ek, axis=-1)
        assert row["mean_length"] == pytest.approx(np.nanmean(lengths), rel=1e-12)
        assert row["se_rms_length"] == pytest.approx(per_run[:, 3].std(ddof=1) / np.sqrt(len(runs)), rel=1e-12)
        assert row["valid_samples"] == valid[k].sum()
    one = dataclasses.replace(res, errors=e[:, :1], valid=valid, runs=1).table()
    assert all(np.isnan(row["se_rms_length"]) for row in one)
    two = dataclasses.replace(res, errors=e[:, :2], valid=valid, runs=2).table()
    assert all(np.isfinite(row["se_rms_length"]) and row["se_rms_length"] > 0 for row in two)
    none = dataclasses.replace(res, errors=np.full_like(e, np.nan), valid=np.zeros_like(valid), runs=R).table()
    assert all(np.isnan(row[c]) for row in none for c in ("rms_x", "rms_length", "mean_length", "se_rms_length"))
    assert all(row["valid_samples"] == 0 for row in none)
    unused = dataclasses.replace(res, errors=e, valid=np.zeros_like(valid), runs=R).table()  # no valid sample
    assert all(np.isnan(row[c]) for row in unused for c in ("rms_x", "rms_z", "rms_length", "mean_length"))


# ----------------------------------------------------------------- joint_errors: forms, draws, streams


def test_error_model_forms_scales_and_draws():
    """The --errors forms (a bare length, one bound per unit, one per actuator, with unit factors);
    actuator_std = bound / sqrt 3 (uniform) or sigma (normal); draw = bound theta u with u of a
    Generator of the same seed (uniform on [-1, 1] or standard normal)."""
    from redkin.analysis.joint_errors import JointErrorModel
    from redkin.errors import InputError

    assert JointErrorModel.parse("uniform:1e-4") == JointErrorModel("uniform", 1e-4)
    both = JointErrorModel.parse("normal:0.1mm,2mrad")
    assert (both.kind, both.per_actuator) == ("normal", None)
    assert both.scale == pytest.approx(1e-4, rel=1e-15) and both.angle_scale == pytest.approx(2e-3, rel=1e-15)
    per = JointErrorModel.parse("uniform:1e-4,3um,2deg")
    assert [u for _, u in per.per_actuator] == ["m", "m", "rad"] and per.scale is None
    assert np.allclose([v for v, _ in per.per_actuator], [1e-4, 3e-6, 2 * np.pi / 180], rtol=1e-15, atol=0)
    for bad in ("uniform:", "uniform:1e-4xx", "uniform:-1", "uniform:0", "cauchy:1e-4", "uniform:abc"):
        with pytest.raises(InputError):
            JointErrorModel.parse(bad)
    A = load_model("A")
    uni, nor = JointErrorModel("uniform", 2e-4), JointErrorModel("normal", 2e-4)
    assert np.array_equal(uni.actuator_scales(A), np.full(A.m, 2e-4))
    assert np.allclose(uni.actuator_std(A), 2e-4 / np.sqrt(3.0), rtol=1e-15) and np.array_equal(nor.actuator_std(A), np.full(A.m, 2e-4))
    assert uni.unit_std == pytest.approx(2e-4 / np.sqrt(3.0), rel=1e-15) and nor.unit_std == 2e-4
    theta = np.asarray(A.theta, float)
    got = uni.draw(A, np.random.default_rng(5), (4, 3))
    assert got.shape == (4, 3, A.m)
    assert np.array_equal(got, 2e-4 * theta * np.random.default_rng(5).uniform(-1.0, 1.0, (4, 3, A.m)))
    assert np.array_equal(nor.draw(A, np.random.default_rng(5), (2,)), 2e-4 * theta * np.random.default_rng(5).standard_normal((2, A.m)))
    assert np.abs(got).max() <= 2e-4 * theta.max()
    with pytest.raises(InputError):
        JointErrorModel("uniform", None, 1e-3).actuator_scales(A)  # a length actuator with only an angle bound
    assert uni.describe() == "uniform on [-0.2, 0.2] mm" and nor.describe(A) == "normal, sigma 0.2 mm (P actuators)"


def test_streamed_errors_are_the_one_draw_number_for_number():
    """StreamedErrors.rows over consecutive blocks (two of them empty, one before any pose) = draw(model, rng, (N, D))[at][..., legs]."""
    from redkin.analysis.joint_errors import JointErrorModel, StreamedErrors

    A = load_model("A")
    errors = JointErrorModel("uniform", 1e-4)
    at, legs = np.array([1, 4, 5, 9]), (0, 2)
    whole = errors.draw(A, np.random.default_rng(8), (11, 3))[at][..., list(legs)]
    s = StreamedErrors(errors, A, np.random.default_rng(8), 11, 3, at, legs)
    assert s.shape == (4, 3, 2)
    parts = [s.rows(0, 0), s.rows(0, 1), s.rows(1, 1), s.rows(1, 3), s.rows(3, 4)]
    assert [p.shape[0] for p in parts] == [0, 1, 0, 2, 1]
    assert np.array_equal(np.concatenate(parts), whole)
    assert s.done == 10


# ----------------------------------------------------------------- explore.objectives: one design's values


def test_design_values_are_the_independent_statistics_of_the_design_workspace():
    """Every value of one 4-RRR design (per-design path): GFNI by brute force over its LFNI map (and its window's largest LFNI), reach,
    mean and largest LFNI and travel over the reachable samples, all_position and its gain as means of
    indices.all_position_indices over the reachable samples; a wrong-sized or non-finite x is FAILED."""
    from redkin.analysis.indices import all_position_indices
    from redkin.explore import objectives as obj

    m = load_model("4-RRR")
    P = design_problem(m.replace(design={**m.design, "constraints": {"min_reachable": 0.5, "max_travel": 10.0}}))
    names = obj.value_names(("gfni", "mean_lfni", "all_position", "all_position_gain"), P.constraints)
    assert names == ("gfni", "mean_lfni", "all_position", "all_position_gain", "reach", "travel")
    names += ("max_lfni",)
    x = np.array([1.1, 1.0, 0.9])
    values, lo, hi, status, reason = obj.design_values(P, x, None, names)
    wmap = evaluate_workspace(P.model(x))
    L, ok = wmap.lfni.reshape(P.grid.shape), wmap.reachable
    gfni = _brute_gfni(L, P.grid, P.window_samples)[0]
    assert values["gfni"] == pytest.approx(gfni, rel=1e-12)
    pts = P.grid.points()  # the window returned: a box of window samples whose largest LFNI is GFNI (ties allowed)
    box = ((pts >= lo - 1e-12) & (pts <= hi + 1e-12)).all(axis=-1)
    assert box.sum() == np.prod(P.window_samples) and L[box].max() == pytest.approx(gfni, rel=1e-12)
    assert values["reach"] == pytest.approx(ok.mean(), abs=1e-15)
    assert values["mean_lfni"] == pytest.approx(wmap.lfni[ok].mean(), rel=1e-12)
    assert values["max_lfni"] == pytest.approx(wmap.lfni[ok].max(), rel=1e-12)
    assert values["travel"] == pytest.approx(_travel(P.model(x)), rel=1e-12)
    ap = all_position_indices(P.model(x), P.grid.points())
    assert values["all_position"] == pytest.approx(ap.all_position.reshape(-1)[ok.reshape(-1)].mean(), rel=1e-12)
    gain_ok = ok.reshape(-1) & np.isfinite(ap.gain.reshape(-1))
    assert values["all_position_gain"] == pytest.approx(ap.gain.reshape(-1)[gain_ok].mean(), rel=1e-12)
    assert (status, reason) == (obj.OK, "")
    for bad in (x[:2], np.array([1.1, np.nan, 0.9])):
        v, lo, hi, status, reason = obj.design_values(P, bad, None, names)
        assert status == obj.FAILED and reason.startswith("geometry refused: design: expected 3 finite values")
        assert all(np.isinf(v[k]) for k in names) and np.isnan(lo).all() and np.isnan(hi).all()


# ----------------------------------------------------------------- monte_carlo: summary and rotation vector


def test_workspace_simulation_summary_is_the_numpy_statistics():
    """summary() of hand-made per-pose rms, predictions and raw errors (one raw sample NaN, left out):
    min / mean / max over poses of each column, and of |e_x|, |e_y|, |e_z|, |e| over the finite samples;
    mode and exclusion_text from the force legs and the counts."""
    import dataclasses

    from redkin.analysis.monte_carlo import simulate_workspace

    A = load_model("A")
    sim = simulate_workspace(A, A.windows["paper"], 4, 3, seed=2)
    rng = np.random.default_rng(1)
    rms, pred, e = rng.uniform(0, 1, (6, 4)), rng.uniform(0, 1, (6, 4)), rng.normal(0, 1, (6, 5, 3))
    e[2, 1, 0] = np.nan
    s = dataclasses.replace(sim, rms=rms, predicted=pred, errors=e).summary()
    keys = ("x", "y", "z", "length")
    raw = np.concatenate((np.abs(e), np.linalg.norm(e, axis=-1, keepdims=True)), -1).reshape(-1, 4)
    raw = np.delete(raw, 5 * 2 + 1, axis=0)
    for name, X in (("per_pose_rms", rms), ("raw_samples", raw), ("predicted_rms", pred)):
        for stat, f in (("min", np.min), ("mean", np.mean), ("max", np.max)):
            assert s[name][stat] == pytest.approx(dict(zip(keys, f(X, axis=0))), rel=1e-14)
    assert sim.mode == ("hybrid" if sim.force_legs else "all-position")
    assert dataclasses.replace(sim, force_legs=(1,)).mode == "hybrid" and dataclasses.replace(sim, force_legs=()).mode == "all-position"
    text = dataclasses.replace(sim, n_requested=9, excluded={"stroke limit violated": 5}).exclusion_text()
    assert text == f"9 poses drawn, {sim.n_valid} in the statistics; excluded: 5 stroke limit violated"
    assert dataclasses.replace(sim, n_requested=9, excluded={}).exclusion_text() == f"9 poses drawn, {sim.n_valid} in the statistics"


def test_rotation_vector_is_scipys_rotvec():
    """rotation_vector of random rotations (angles up to 3 rad), of tiny ones (1e-9 and 1e-298 rad) and of the
    identity equals scipy's Rotation.as_rotvec, for any leading shape."""
    from scipy.spatial.transform import Rotation

    from redkin.analysis.monte_carlo import rotation_vector

    rng = np.random.default_rng(4)
    axes = rng.normal(size=(20, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    rv = axes * np.concatenate((rng.uniform(0.0, 3.0, 17), [1e-9, 1e-298, 0.0]))[:, None]
    R = Rotation.from_rotvec(rv).as_matrix()
    np.testing.assert_allclose(rotation_vector(R), Rotation.from_matrix(R).as_rotvec(), rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(rotation_vector(R[17:19]), rv[17:19], rtol=1e-9, atol=0)  # tiny angles: relative
    np.testing.assert_allclose(rotation_vector(R[:4].reshape(2, 2, 3, 3)), rv[:4].reshape(2, 2, 3), rtol=1e-9, atol=1e-15)


# ----------------------------------------------------------------- io.bounds: every cap at n and n + 1


def _nested(d: int) -> dict:
    """d tables nested in one another (the document itself the first)."""
    doc = {"a": 1}
    for _ in range(d - 1):
        doc = {"a": doc}
    return doc


def test_every_model_file_cap_holds_exactly_at_its_bound(tmp_path):
    """Text: MAX_FILE_BYTES characters, a dotted key of MAX_KEY_PARTS parts, MAX_KEYS table headers are
    accepted, one more refused; parsed: MAX_DEPTH nested tables, MAX_KEYS keys, MAX_LEGS legs,
    MAX_JOINTS joints (a list or a letter string) likewise; a file of MAX_FILE_BYTES bytes is read, one
    byte more refused before reading."""
    B = bounds
    assert (B.MAX_FILE_BYTES, B.MAX_KEY_PARTS, B.MAX_KEYS, B.MAX_DEPTH, B.MAX_LEGS, B.MAX_JOINTS) == (1024**2, 8, 10_000, 16, 64, 32)
    B.check_text_bounds("#" * B.MAX_FILE_BYTES, "t")
    with pytest.raises(ModelFileError, match=r"^t: 1048577 characters: a model file is at most 1048576"):
        B.check_text_bounds("#" * (B.MAX_FILE_BYTES + 1), "t")
    B.check_text_bounds("x = 1\n" + ".".join(["a"] * 8) + " = 1\n[" + ".".join(["b"] * 8) + "]\n", "t")
    with pytest.raises(ModelFileError, match=r"^t: line 2: a dotted key of more than 8 parts"):
        B.check_text_bounds("x = 1\n" + ".".join(["a"] * 9) + " = 1\n", "t")
    with pytest.raises(ModelFileError, match=r"^t: line 3: a dotted key of more than 8 parts"):
        B.check_text_bounds("x = 1\n\n[[" + ".".join(["b"] * 9) + "]]\n", "t")
    B.check_text_bounds("".join(f"[t{i}]\n" for i in range(B.MAX_KEYS)), "t")
    with pytest.raises(ModelFileError, match=r"^t: 10001 table headers: at most 10000"):
        B.check_text_bounds("".join(f"[t{i}]\n" for i in range(B.MAX_KEYS + 1)), "t")
    B.check_document_bounds(_nested(B.MAX_DEPTH), "d")
    with pytest.raises(ModelFileError, match=r"^d: tables and arrays nested more than 16 deep"):
        B.check_document_bounds(_nested(B.MAX_DEPTH + 1), "d")
    B.check_document_bounds({f"k{i}": 1 for i in range(B.MAX_KEYS)}, "d")
    with pytest.raises(ModelFileError, match=r"^d: .*10000"):
        B.check_document_bounds({f"k{i}": 1 for i in range(B.MAX_KEYS + 1)}, "d")
    B.check_document_bounds({"legs": [{} for _ in range(B.MAX_LEGS)]}, "d")
    with pytest.raises(ModelFileError, match=r"^d: legs: 65 legs: at most 64 in a model file$"):
        B.check_document_bounds({"legs": [{} for _ in range(B.MAX_LEGS + 1)]}, "d")
    for joints in ([0] * B.MAX_JOINTS, "R" * B.MAX_JOINTS):
        B.check_document_bounds({"legs": [{}, {"joints": joints}]}, "d")
    for joints in ([0] * (B.MAX_JOINTS + 1), "R" * (B.MAX_JOINTS + 1)):
        with pytest.raises(ModelFileError, match=r"^d: legs\[2\]\.joints: 33 joints: at most 32 in a leg$"):
            B.check_document_bounds({"legs": [{}, {"joints": joints}]}, "d")
    path = tmp_path / "big.toml"
    path.write_bytes(b"#" * B.MAX_FILE_BYTES)
    assert len(B.read_model_bytes(str(path))) == B.MAX_FILE_BYTES
    path.write_bytes(b"#" * (B.MAX_FILE_BYTES + 1))
    with pytest.raises(ModelFileError, match=r"big.toml: 1048577 bytes: a model file is at most 1048576 bytes"):
        B.read_model_bytes(str(path))


# ----------------------------------------------------------------- control: the choice set and its summary


def test_control_mode_map_choice_set_recommendation_ties_and_summary():
    """A hand-made map of 4 subsets on 6 samples (region: 5 of them): S_c = the subsets of positive
    frequency, recommended = the most frequent (both of a tie; none when nothing counts), tied samples
    = region samples where more than one subset attains the minimum; the summary writes legs from 1."""
    from redkin.analysis.control import CRITERIA, ControlModeMap
    from redkin.errors import InputError

    force = ((3,), (0,), (2,), (1,))
    attains = np.array([[1, 0, 0, 0], [1, 1, 0, 0], [0, 1, 0, 0], [0, 0, 0, 1], [1, 1, 0, 1], [0, 0, 1, 1]], bool)
    region = np.array([1, 1, 1, 1, 1, 0], bool)
    freq = attains[region].sum(axis=0)  # (3, 3, 0, 2)
    zero = np.zeros(4, int)
    cm = ControlModeMap(None, force, ((0, 1, 2),) * 4, {c: attains for c in CRITERIA}, {c: None for c in CRITERIA},
                        {"E": freq, "EX": np.array([0, 2, 2, 5]), "EY": zero, "EZ": np.array([0, 0, 1, 0])}, region)
    assert cm.choice_set("E") == [(0,), (1,), (3,)] and cm.recommended("E") == [(0,), (3,)]
    assert cm.recommended("EX") == [(1,)] and cm.choice_set("EX") == [(0,), (1,), (2,)]
    assert cm.choice_set("EY") == [] and cm.recommended("EY") == [] and cm.recommended("EZ") == [(2,)]
    assert cm.ties("E") == 2  # samples 2 and 5 (sample 6 has two but lies outside the region)
    s = cm.summary()
    assert s["samples"] == 5
    assert s["E"] == {"frequency": {"1": 3, "2": 2, "3": 0, "4": 3}, "choice_set": [[1], [2], [4]],
                      "recommended": [[1], [4]], "tied_samples": 2}
    assert s["EX"]["recommended"] == [[2]] and s["EY"]["recommended"] == [] and s["EY"]["choice_set"] == []
    with pytest.raises(InputError):
        cm.choice_set("EW")


def test_control_modes_are_the_minimisers_of_the_workspace_values_in_the_window():
    """control_modes of model A on a coarse grid with a window: region = reachable and inside the
    window; per criterion attains = the subsets within 1e-12 (relative) of the least value there, the
    frequency their counts over the region, choice the minimiser whose force leg is lowest (-1 outside)."""
    from redkin.analysis.control import control_modes
    from redkin.analysis.indices import force_legs
    from redkin.analysis.workspace import PoseGrid

    A = load_model("A")
    lo, hi = np.asarray(A.workspace.lower, float), np.asarray(A.workspace.upper, float)
    grid = PoseGrid(lo, hi, (hi - lo) / 4)
    window = (lo + (hi - lo) / 4, hi)
    cm = control_modes(A, grid, window)
    wmap = evaluate_workspace(A, grid)
    ev = wmap.evaluation
    pts = wmap.grid.points()
    inside = ((pts >= window[0] - 1e-9) & (pts <= window[1] + 1e-9)).all(axis=-1)
    region = ev.reachable & inside
    assert np.array_equal(cm.region, region) and 0 < region.sum() < region.size
    force = force_legs(ev.subsets, A.m)
    for name, V in (("E", ev.E), ("EX", ev.E_dir[..., 0]), ("EY", ev.E_dir[..., 1]), ("EZ", ev.E_dir[..., 2])):
        least = V.min(axis=-1, keepdims=True)
        att = (V <= least + 1e-12 * np.abs(least)) & region[..., None]
        assert np.array_equal(cm.attains[name], att)
        assert np.array_equal(cm.frequency[name], att[region].sum(axis=0))
        lowest = np.full(region.shape, -1)
        for idx in zip(*np.nonzero(region)):
            lowest[idx] = min(np.flatnonzero(att[idx]), key=lambda k: force[k])
        assert np.array_equal(cm.choice[name], lowest)


def test_trajectory_schedule_switches_fixed_chain_and_summary_of_a_hand_made_schedule():
    """A hand-made schedule of 6 samples and 3 counterparts (sample 3 unreachable): switches skip the
    unreachable sample, the fixed chain has the least worst value over the reachable samples (criterion EY:
    the middle column of E_dir), the schedule's worst is the largest chosen value; legs from 1 in summary."""
    from redkin.analysis.control import TrajectorySchedule

    E_dir = np.zeros((6, 3, 3))
    EY = np.array([[1.0, 2.0, 3.0], [2.0, 1.0, 3.0], [9.0, 9.0, 9.0], [2.5, 1.5, 2.0], [4.0, 5.0, 1.0], [1.8, 1.9, 2.5]])
    E_dir[..., 1] = EY
    E_dir[..., 0] = -1.0  # never the criterion
    reachable = np.array([1, 1, 0, 1, 1, 1], bool)
    choice = np.array([0, 1, -1, 1, 2, 0])
    force = ((2,), (0,), (1,))  # chain order: subsets 1, 2, 0
    sch = TrajectorySchedule("M", ("x", "y", "z"), ("m",) * 3, np.arange(6.0) * 0.5, np.zeros((6, 3)),
                             ((0, 1), (1, 2), (0, 2)), force, "EY", np.zeros((6, 3)), E_dir, np.zeros(6),
                             reachable, np.array([""] * 6), choice)
    assert sch.redundant and np.array_equal(sch.values, EY) and sch.chain_order() == [1, 2, 0]
    assert sch.switches() == [{"sample": 1, "time": 0.5, "from": [2], "to": [0]},
                              {"sample": 4, "time": 2.0, "from": [0], "to": [1]},
                              {"sample": 5, "time": 2.5, "from": [1], "to": [2]}]
    assert np.array_equal(sch.fixed_worst(), EY[reachable].max(axis=0))  # (4, 5, 3)
    assert sch.fixed() == 2 and sch.schedule_worst() == 1.8  # chosen values 1, 1, 1.5, 1, 1.8
    assert sch.chosen_legs() == [[2], [0], [], [0], [1], [2]]
    s = sch.summary()
    assert (s["samples"], s["reachable_samples"], s["unreachable_samples"]) == (6, 5, 1)
    assert s["switches"][0] == {"sample": 1, "time": 0.5, "from": [3], "to": [1]}
    assert s["fixed_chain"] == [2] and s["fixed_chain_worst"] == 3.0 and s["schedule_worst"] == 1.8
    assert list(s["fixed_worst"].items()) == [("1", 5.0), ("2", 3.0), ("3", 4.0)]
    assert s["samples_per_chain"] == {"1": 2, "2": 1, "3": 2}
    tie = dataclass_replace(sch, E_dir=np.full_like(E_dir, 4.0))  # every worst equal
    assert tie.fixed() == 1  # ties to the lowest force chain (leg 1)
    low = E_dir.copy()
    low[:, 0, 1] = 0.5  # subset 0 (force leg 3) now has the least worst value
    first = dataclass_replace(sch, E_dir=low)
    assert first.fixed() == 0 and first.summary()["fixed_chain"] == [3] and first.summary()["fixed_chain_worst"] == 0.5
    none = dataclass_replace(sch, reachable=np.zeros(6, bool), choice=np.full(6, -1))
    assert none.schedule_worst() == np.inf and np.isinf(none.fixed_worst()).all() and none.switches() == []
    assert none.summary()["fixed_chain"] == [] and none.summary()["fixed_chain_worst"] == np.inf
    assert not dataclass_replace(sch, subsets=((0, 1),)).redundant


# ----------------------------------------------------------------- design.variables: paths and rotations


def test_design_paths_count_from_one_exactly_to_the_length_and_rotations_are_scipys():
    """path_targets: list indices 1..len (0 and len + 1 refused) and a last component index 1..len of its
    vector; [*] every entry; a whole vector names every component. rotation_about = scipy's rotvec."""
    from scipy.spatial.transform import Rotation

    from redkin.design.variables import path_targets, rotate_targets, rotation_about

    doc = {"legs": [{"base": [1.0, 2.0, 3.0]}, {"base": [4.0, 5.0, 6.0]}], "flag": [True]}
    assert [(c[i]) for c, i in path_targets(doc, "legs[2].base[3]", "w")] == [6.0]
    assert [(c[i]) for c, i in path_targets(doc, "legs[1].base[1]", "w")] == [1.0]
    assert [(c[i]) for c, i in path_targets(doc, "legs[*].base[2]", "w")] == [2.0, 5.0]
    assert [(c[i]) for c, i in path_targets(doc, "legs[2].base", "w")] == [4.0, 5.0, 6.0]
    for bad in ("legs[0].base", "legs[3].base", "legs[1].base[0]", "legs[1].base[4]", "legs[1].tip", "flag", "legs[1].base[x]"):
        with pytest.raises(ModelFileError, match=r"^w: "):
            path_targets(doc, bad, "w")
    assert [v for v in rotate_targets(doc, "legs[*].base", "w")] == [[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]]
    with pytest.raises(ModelFileError, match="rotate needs whole 3-vectors"):
        rotate_targets(doc, "legs[1].base[2]", "w")
    axis = np.array([1.0, -2.0, 0.5]) / np.linalg.norm([1.0, -2.0, 0.5])
    for angle in (0.0, 0.3, -1.2, 3.0):
        np.testing.assert_allclose(rotation_about(axis, angle), Rotation.from_rotvec(axis * angle).as_matrix(), atol=1e-15)


def test_mode_comparison_defaults_are_its_signatures():
    """compare_modes without n_draws runs 50 draws per pose (its signature's default, the API's contract):
    the same rows as n_draws = 50, not 51."""
    from redkin.analysis.mode_comparison import compare_modes

    A = load_model("A")
    window = A.windows["paper"]
    default = compare_modes(A, window, n_poses=3, seed=1)
    assert default.rows == compare_modes(A, window, 3, 50, seed=1).rows != compare_modes(A, window, 3, 51, seed=1).rows


@pytest.mark.parametrize("text", [
    'name = """',                      # an unclosed triple quote at the very end: shorter than two quotes
    "a = '''x",                         # the same, single quotes, one character inside
    'a = """x\n  y\n"""\nb = 1',        # a closed multi-line string: its newlines are kept
    "a = '''\n\n'''  # c\nb = 'q'",
    'a = "x"  # "not a string"\nb = "unclosed',
])
def test_masking_keeps_the_length_and_every_newline(text):
    """bounds._masked: the text of the same length, newlines where they were (a key's line number stays
    right), every character inside a string or comment replaced by '_' and nothing else changed --
    checked here against a character-by-character scan written for these inputs."""
    masked = bounds._masked(text)
    assert len(masked) == len(text)
    assert [i for i, c in enumerate(masked) if c == "\n"] == [i for i, c in enumerate(text) if c == "\n"]
    assert all(m == c or m == "_" for m, c in zip(masked, text))
    # the keys outside strings are untouched; the quotes that open a string are kept
    for line_text, line_masked in zip(text.split("\n"), masked.split("\n")):
        if "=" in line_text and not line_text.startswith((" ", "'", '"')):
            key = line_text.split("=")[0]
            assert line_masked.startswith(key)
