"""Issue #9 (items 4, 7, 11; counts of item 6): workspace, simulation, control and design never
average, plot or optimise an invalid pose, refuse what cannot fit in memory before allocating,
say plainly when nothing usable is left, and validate every count."""

import time

import numpy as np
import pytest

from conftest import tracemalloc_peak
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from redkin.analysis.control import control_bytes_per_sample, control_modes
from redkin.design import DesignProblem, design_bytes, flatness, optimize_design
from redkin.errors import InputError, NoUsableDataError, ResourceLimitError
from redkin.analysis.kinematics import inverse_kinematics, kinematic_state
from redkin.cases.paper import from_design_vector
from redkin.analysis.monte_carlo import (
    EXCLUDED_COUNTERPART,
    EXCLUDED_STROKE,
    monte_carlo_bytes,
    perturbed_tcp_errors,
    simulate_workspace,
)
from redkin.analysis.trajectory import Strategy, simulate_trajectory
from redkin.cases.paper import paper_trajectory
from redkin.analysis.workspace import (
    GFNI_BYTES_PER_SAMPLE,
    PoseGrid,
    evaluate_poses,
    gfni,
    pose_evaluation_from_T,
    workspace_bytes,
    worst_best,
)

WINDOW_A = ([0.5, -0.1, -0.15], [0.6, 0.0, -0.05])
SETTINGS = dict(max_examples=25, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.function_scoped_fixture])


def stroke_ok(model, p):
    """Independent reachability by the stroke: every leg length |B_i - r - R A_i| within its stroke,
    with R = Rx(beta) Ry(gamma), r = Rx(beta) (0, 0, z) for the z-beta-gamma family (paper Eqs. 5-6),
    written out here instead of calling the kinematics."""
    z, b, g = np.moveaxis(np.atleast_2d(p), -1, 0)
    cb, sb, cg, sg = np.cos(b), np.sin(b), np.cos(g), np.sin(g)
    zero, one = np.zeros_like(b), np.ones_like(b)
    Rx = np.stack([np.stack([one, zero, zero], -1), np.stack([zero, cb, -sb], -1), np.stack([zero, sb, cb], -1)], -2)
    Ry = np.stack([np.stack([cg, zero, sg], -1), np.stack([zero, one, zero], -1), np.stack([-sg, zero, cg], -1)], -2)
    R = Rx @ Ry
    r = np.stack([zero, -z * sb, z * cb], -1)
    a = np.einsum("nij,mj->nmi", R, model.platform_points) + r[:, None]
    q = np.linalg.norm(a - model.base_points[None], axis=-1)
    return np.all((q >= model.strokes[:, 0]) & (q <= model.strokes[:, 1]), axis=-1)


def test_independent_stroke_check_agrees_with_the_kinematics(A, rng):
    """The hand-written leg lengths above are the model's (so the reachability tests below rest on
    an independent formula, not on the code under test)."""
    p = rng.uniform(A.workspace.lower, A.workspace.upper, size=(200, 3))
    q = inverse_kinematics(A, p)[0]
    assert np.array_equal(stroke_ok(A, p), np.all((q >= A.strokes[:, 0]) & (q <= A.strokes[:, 1]), axis=-1))


# ---------------------------------------------------------------- item 4: unreachable poses are data


def test_window_outside_the_reachable_space_is_no_usable_data(A):
    """Issue item 4: a window no leg can reach gave error tables; now a plain NoUsableDataError."""
    with pytest.raises(NoUsableDataError, match=r"100 stroke limit violated.*outside the reachable space"):
        simulate_workspace(A, ([1.5, 0.0, -0.15], [1.6, 0.1, -0.05]), n_poses=100, n_draws=5)


def test_partly_reachable_window_keeps_only_reachable_poses(A):
    """Window straddling the lower stroke limit (z from 0.30 m): only poses whose legs are within
    the stroke (independent formula) enter the statistics, the others are counted."""
    window = ([0.30, -0.1, -0.15], [0.60, 0.0, -0.05])
    sim = simulate_workspace(A, window, n_poses=300, n_draws=4, seed=3)
    drawn = np.random.default_rng(3).uniform(*window, size=(300, 3))  # Algorithm 1 draws the poses first
    ok = stroke_ok(A, drawn)
    assert 0 < ok.sum() < 300  # the window really straddles the limit
    np.testing.assert_array_equal(sim.drawn, drawn)
    np.testing.assert_array_equal(sim.poses, drawn[ok])
    assert sim.n_requested == 300 and sim.n_valid == ok.sum()
    assert sim.excluded == {EXCLUDED_STROKE: int((~ok).sum())}
    assert sim.exclusion_text() == f"300 poses drawn, {ok.sum()} in the statistics; excluded: {(~ok).sum()} stroke limit violated"
    assert np.isfinite(sim.errors).all() and np.isfinite(sim.rms).all() and np.isfinite(sim.predicted).all()
    s = sim.summary()
    assert s["predicted_rms"]["max"]["length"] == pytest.approx(float(sim.predicted[:, 3].max()))
    assert s["per_pose_rms"]["mean"]["x"] == pytest.approx(float(np.sqrt((sim.errors[..., 0] ** 2).mean(axis=1)).mean()))


def _singular_pose(model, subset, lo, hi):
    """A pose on the segment lo..hi where det J_b[subset] changes sign, found by bisection on
    numpy's det (independent of redkin's singularity test): |det| / Hadamard ~ 1e-16."""
    def ratio(p):
        J = kinematic_state(model, p).J_b[list(subset)]
        return np.linalg.det(J) / np.prod(np.linalg.norm(J, axis=-1))

    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    assert np.sign(ratio(lo)) != np.sign(ratio(hi))
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if np.sign(ratio(mid)) == np.sign(ratio(lo)):
            lo = mid
        else:
            hi = mid
    return lo, abs(ratio(lo))


@pytest.fixture(scope="module")
def wide():
    """Manipulator A's geometry with a wide stroke, so that counterparts turn singular inside the
    reachable space; p_sing: a pose where counterpart legs 2,3,4 (0-based (1, 2, 3)) is singular."""
    model = from_design_vector([0.6, 0.4, 1.2, 0.7], 0.5, stroke=(0.05, 3.0))
    rng = np.random.default_rng(0)
    g = rng.uniform([0.05, -1.2, -1.2], [1.5, 1.2, 1.2], (4000, 3))
    J = kinematic_state(model, g).J_b[:, [1, 2, 3], :]
    sign = np.sign(np.linalg.det(J))
    reach = evaluate_poses(model, g).reachable
    i = np.flatnonzero(reach & (sign > 0))[0]
    j = np.flatnonzero(reach & (sign < 0))
    j = j[np.argmin(np.linalg.norm(g[j] - g[i], axis=1))]
    p, r = _singular_pose(model, (1, 2, 3), g[i], g[j])
    assert r < 1e-12
    return model, p


def test_singular_position_counterpart_is_excluded(wide):
    """At a pose where the position-controlled counterpart is singular (but the pose reachable with
    another one), the Monte Carlo has nothing to measure: excluded with its reason; with another
    chain in force control the same pose is fine."""
    model, p = wide
    assert evaluate_poses(model, p).reachable
    with pytest.raises(NoUsableDataError, match=EXCLUDED_COUNTERPART):
        simulate_workspace(model, (p, p), n_poses=3, n_draws=2, force_legs=(0,))
    other = next(h for h in (3, 2) if np.isfinite(evaluate_poses(model, p).E[[c for c, s in enumerate(
        evaluate_poses(model, p).subsets) if h not in s][0]]))
    sim = simulate_workspace(model, (p, p), n_poses=3, n_draws=2, force_legs=(other,))
    assert sim.n_valid == 3 and np.isfinite(sim.rms).all()


def test_singular_counterpart_sample_of_a_fixed_strategy_is_excluded(wide):
    """Trajectory through a sample where the fixed counterpart (1, 2, 3) is singular: that
    strategy leaves the sample out (choice -1, counted); argmin E keeps it."""
    model, p = wide
    poses = np.stack([p + [0.03, 0, 0], p, p - [0.03, 0, 0]])  # E ~ 20 beside the singular sample
    sim = simulate_trajectory(model, poses, strategies=[Strategy("chain 1", (1, 2, 3)), Strategy("argmin E")], runs=3)
    assert sim.choice[0].tolist()[1] == -1 and (sim.choice[1] >= 0).all()
    assert sim.valid[0].tolist() == [True, False, True] and sim.valid[1].all()
    assert sim.strategy_excluded[0] == {EXCLUDED_COUNTERPART: 1}
    assert np.isnan(sim.errors[0][:, 1]).all()
    rows = sim.table()
    assert rows[0]["valid_samples"] == 2 and rows[1]["valid_samples"] == 3
    assert sim.exclusion_text() == "3 time samples, 3 reachable; also left out: chain 1: 1 position-controlled counterpart singular"


def test_trajectory_sample_with_a_failed_solve_leaves_every_run(B, monkeypatch):
    """One run's exact FK fails at one sample: the sample leaves that strategy's statistics in every
    run (so every run averages the same samples), counted under the solver's status."""
    import redkin.analysis.monte_carlo as sim_mod
    from redkin.analysis.forward import forward_kinematics as real_fk

    calls = []

    def fk_failing_once(*args, **kwargs):
        sol = real_fk(*args, **kwargs)
        calls.append(1)
        if len(calls) > 1:
            return sol
        success, status = sol.success.copy(), sol.status.copy()
        success[2, 1], status[2, 1] = False, 1  # third sample, second run
        return type(sol)(sol.p, success, sol.iterations, sol.residual, status, sol.legs)

    t, p = paper_trajectory(([0.55, -0.05, -0.2], [0.65, 0.05, -0.1]), samples=6)
    full = simulate_trajectory(B, p, t, strategies=[Strategy("chain 1", (1, 2, 3))], runs=3, seed=2)
    monkeypatch.setattr(sim_mod, "forward_kinematics", fk_failing_once)
    monkeypatch.setenv("REDKIN_BACKEND", "numpy")  # the injected solver replaces the reference path (the compiled one is fused)
    sim = simulate_trajectory(B, p, t, strategies=[Strategy("chain 1", (1, 2, 3))], runs=3, seed=2)
    assert sim.failed_solves == 1
    assert sim.valid[0].tolist() == [True, True, False, True, True, True]
    assert sim.strategy_excluded[0] == {"forward kinematics failed: max_iterations": 1}
    assert np.isnan(sim.errors[0][:, 2]).all()
    keep = [0, 1, 3, 4, 5]
    e = full.errors[0][:, keep]
    assert sim.table()[0]["rms_length"] == pytest.approx(float(np.sqrt((np.linalg.norm(e, axis=-1) ** 2).mean(axis=1)).mean()), rel=1e-12)


def test_trajectory_partly_unreachable_statistics_over_valid_samples(B):
    """A trajectory that leaves the stroke: the unreachable samples (independent formula) are
    excluded from every row and the rows are the statistics over the others."""
    t, p = paper_trajectory(([0.45, -0.05, -0.2], [0.55, 0.05, -0.1]), samples=81)
    ok = stroke_ok(B, p)
    assert 0 < ok.sum() < 81
    sim = simulate_trajectory(B, p, t, runs=4, seed=1)
    assert sim.unreachable_samples == int((~ok).sum())
    assert (sim.valid == ok[None]).all()
    assert np.isnan(sim.errors[:, :, ~ok]).all() and np.isfinite(sim.errors[:, :, ok]).all()
    row = sim.table()[0]
    e = sim.errors[0][:, ok]  # (R, T_valid, 3)
    assert row["rms_x"] == pytest.approx(float(np.sqrt((e[..., 0] ** 2).mean(axis=1)).mean()), rel=1e-12)
    assert row["mean_length"] == pytest.approx(float(np.linalg.norm(e, axis=-1).mean()), rel=1e-12)
    assert row["valid_samples"] == ok.sum()


def test_pose_with_a_failed_solve_is_excluded_not_averaged(A, monkeypatch):
    """One draw's exact FK fails: the pose leaves the statistics (a NaN-skipping mean would keep its
    other draws and bias its rms), counted under the solver's status."""
    import redkin.analysis.monte_carlo as sim_mod
    from redkin.analysis.forward import forward_kinematics as real_fk

    def fk_failing_once(*args, **kwargs):
        sol = real_fk(*args, **kwargs)
        success, status = sol.success.copy(), sol.status.copy()
        success.reshape(-1)[1] = False  # pose 0, draw 1
        status.reshape(-1)[1] = 1  # max_iterations
        return type(sol)(sol.p, success, sol.iterations, sol.residual, status, sol.legs)

    full = simulate_workspace(A, WINDOW_A, n_poses=20, n_draws=3, seed=4)
    monkeypatch.setattr(sim_mod, "forward_kinematics", fk_failing_once)
    monkeypatch.setenv("REDKIN_BACKEND", "numpy")  # the injected solver replaces the reference path (the compiled one is fused)
    sim = simulate_workspace(A, WINDOW_A, n_poses=20, n_draws=3, seed=4)
    assert sim.failed_solves == 1 and sim.n_valid == 19
    assert sim.excluded == {"forward kinematics failed: max_iterations": 1}
    np.testing.assert_array_equal(sim.poses, full.poses[1:])
    np.testing.assert_allclose(sim.rms, full.rms[1:], rtol=1e-12)


@settings(**SETTINGS)
@given(lo=st.lists(st.floats(-1.0, 2.0), min_size=3, max_size=3), size=st.lists(st.floats(0.0, 0.3), min_size=3, max_size=3))
def test_any_window_gives_valid_statistics_or_no_usable_data(A, lo, size):
    """Random windows, in and out of the reachable space: either every statistic is finite and the
    counts add up, or NoUsableDataError; never another exception, never a NaN statistic."""
    lo = np.array(lo)
    try:
        sim = simulate_workspace(A, (lo, lo + np.array(size)), n_poses=12, n_draws=2, seed=0)
    except NoUsableDataError as exc:
        assert "none of the 12 poses" in str(exc)
        return
    assert sim.n_valid + sum(sim.excluded.values()) == sim.n_requested == 12
    assert stroke_ok(A, sim.poses).all()
    s = sim.summary()
    assert all(np.isfinite(v) for part in s.values() for d in part.values() for v in d.values())


# ---------------------------------------------------------------- NaN is never a minimum


def test_nan_index_counts_as_singular_not_reachable():
    """A counterpart index that is NaN (degenerate leg) is no value: the pose is unreachable unless
    another counterpart is regular, and LFNI never NaN."""
    subsets = ((0, 1, 2), (0, 1, 3))
    E = np.array([[np.nan, np.nan, 1.0], [np.nan, 2.0, np.nan]])  # (s, N): pose 0 has no finite E
    E_dir = np.ones((2, 3, 3))
    q, stroke, joint = np.ones((4, 3)), np.zeros((4, 3), bool), np.zeros(3, bool)
    ev = pose_evaluation_from_T(subsets, E, E_dir, q, stroke, joint, (3,))
    assert ev.reachable.tolist() == [False, True, True]
    assert ev.lfni.tolist() == [np.inf, 2.0, 1.0]
    assert ev.argmin.tolist() == [-1, 1, 0]


def test_nan_value_never_wins_or_poisons_gfni():
    """worst_best over values with a NaN: the windows holding it are unreachable, the others are
    compared as usual (brute force)."""
    grid = PoseGrid([0, 0], [4, 3], [1, 1])
    values = np.arange(20, dtype=float).reshape(5, 4) % 7
    values[0, 0] = np.nan
    res = worst_best(values, grid, (2, 2))
    brute = min(np.max(values[i:i + 2, j:j + 2]) for i in range(4) for j in range(3) if not (i == 0 and j == 0))
    assert res.value == brute


def test_design_gfni_never_nan(monkeypatch):
    problem = DesignProblem()
    maps = problem.lfni_maps(problem.lambda0[None])
    poisoned = maps.copy()
    poisoned[0, 0, 0, 0] = np.nan
    monkeypatch.setattr(DesignProblem, "lfni_maps", lambda self, lams: poisoned)
    value = problem.gfni_values(problem.lambda0[None])[0]
    expected = worst_best(np.where(np.isnan(poisoned[0]), np.inf, poisoned[0]), problem.grid, problem.window_samples).value
    assert value == expected and np.isfinite(value)


# ---------------------------------------------------------------- item 7: memory guard


@pytest.mark.parametrize("step", [1e-9, 1e-15, 1e-300])
def test_astronomical_grid_fails_fast_with_the_estimate(A, step):
    t0 = time.thread_time()  # this thread's CPU: not the wall clock of a loaded machine, nor threads left running
    with pytest.raises(ResourceLimitError, match="samples") as info:
        gfni(A, PoseGrid(A.workspace.lower, A.workspace.upper, [step] * 3))
    assert time.thread_time() - t0 < 1.0
    assert "\n" not in str(info.value)


def test_grid_whose_sample_count_overflows_is_refused_at_construction(A):
    """1e-300 steps would overflow the integer shape (to negative counts): refused when the grid is
    built, with the count in the message."""
    with pytest.raises(ResourceLimitError, match=r"^grid step: .* gives 7e\+299 samples along coordinate 1"):
        PoseGrid(A.workspace.lower, A.workspace.upper, [1e-300] * 3)


def test_memory_limit_refuses_and_override_allows(A):
    grid = PoseGrid(A.workspace.lower, A.workspace.upper, [0.05] * 3)  # 1215 samples, ~0.5 MiB
    with pytest.raises(ResourceLimitError, match=r"--max-memory"):
        gfni(A, grid, max_memory=100_000)
    with pytest.raises(ResourceLimitError):
        control_modes(A, grid, max_memory="100K")
    res, _ = gfni(A, grid, max_memory="64M")
    assert res.finite


def test_monte_carlo_and_trajectory_refused_before_drawing(A, B):
    t0 = time.thread_time()  # this thread's CPU: not the wall clock of a loaded machine, nor threads left running
    with pytest.raises(ResourceLimitError, match=r"10000000 poses x 1000000 draws"):
        simulate_workspace(A, WINDOW_A, n_poses=10**7, n_draws=10**6)
    t, p = paper_trajectory(WINDOW_A, samples=1001)
    with pytest.raises(ResourceLimitError, match="trajectory simulation"):
        simulate_trajectory(B, p, t, runs=10**7)
    with pytest.raises(ResourceLimitError, match="design grid"):
        DesignProblem(grid=PoseGrid([0.3, -0.2, -0.2], [1.0, 0.2, 0.2], [1e-4] * 3))
    assert time.thread_time() - t0 < 2.0


def test_memory_estimates_bound_the_measured_peak(A, B):
    """Each estimate is an upper bound of the tracemalloc peak, and not a wild one (< 2x): an
    estimate that drops an array, or a change that allocates more, fails here."""
    grid = PoseGrid(A.workspace.lower, A.workspace.upper, [0.02] * 3)  # 36 x 21 x 21
    # the first call of a compiled kernel loads it from numba's cache (~30 MB of Python objects, once
    # per process, no per-sample cost): the estimates bound the calls after it
    problem = DesignProblem()
    gfni(A, PoseGrid(A.workspace.lower, A.workspace.upper, [0.05] * 3)), problem.lfni_maps(problem.lambda0)
    peak = tracemalloc_peak(lambda: gfni(A, grid))
    est = workspace_bytes(A, grid, GFNI_BYTES_PER_SAMPLE)
    assert peak <= est <= 2 * peak
    peak = tracemalloc_peak(lambda: control_modes(A, grid))
    est = workspace_bytes(A, grid, control_bytes_per_sample(4, 3, 4))
    assert peak <= est <= 2 * peak
    peak = tracemalloc_peak(lambda: simulate_workspace(A, WINDOW_A, 300, 400).summary())
    est = monte_carlo_bytes(A, 300, 400, 3)
    assert peak <= est <= 2 * peak
    lams = problem.lambda0 * np.array([[1.0, 1, 1, 1], [1.05, 1, 1, 1], [1, 0.95, 1, 1]])
    peak = tracemalloc_peak(lambda: problem.lfni_maps(lams))
    est = design_bytes(3, problem._points.shape[0])
    assert peak <= est <= 2 * peak


def test_population_is_streamed_in_batches(monkeypatch):
    """gfni_values of many designs never evaluates more than DESIGN_BATCH_SAMPLES samples at once,
    and gives the same values as one design at a time."""
    import redkin.design.problem as design

    problem = DesignProblem()
    G = problem._points.shape[0]
    monkeypatch.setattr(design, "DESIGN_BATCH_SAMPLES", 2 * G)
    seen = []
    real = DesignProblem.maps  # the maps and their straddling windows, batch by batch
    monkeypatch.setattr(DesignProblem, "maps", lambda self, lams: seen.append(len(lams)) or real(self, lams))
    lams = problem.lambda0 * np.random.default_rng(2).uniform(0.9, 1.1, (5, 4))
    values = problem.gfni_values(lams)
    assert seen == [2, 2, 1]
    np.testing.assert_array_equal(values, [problem.gfni(lam).value for lam in lams])


# ---------------------------------------------------------------- item 11: control window, optimiser start


def test_control_window_outside_the_grid_names_window(A):
    with pytest.raises(InputError, match="^window: .*outside the grid box"):
        control_modes(A, window=([1.5, -0.1, -0.1], [1.6, 0.0, 0.0]))
    with pytest.raises(InputError, match="^window: .*holds no grid sample"):
        control_modes(A, window=([0.51, -0.1, -0.1], [0.52, 0.0, 0.0]))  # between the 0.05 m samples
    with pytest.raises(InputError, match="^window: lower > upper"):
        control_modes(A, window=([0.6, 0.0, 0.0], [0.5, 0.1, 0.1]))
    with pytest.raises(InputError, match="^window"):
        control_modes(A, window=([0.5, 0.0], [0.6, 0.1]))


def test_control_window_with_no_reachable_sample_is_no_usable_data(A):
    lo = [0.3, -0.2, -0.2]
    grid = PoseGrid(A.workspace.lower, A.workspace.upper, [0.05] * 3)
    assert not stroke_ok(A, np.array([[0.3, b, g] for b in (-0.2, -0.15) for g in (-0.2, -0.15)])).any()
    with pytest.raises(NoUsableDataError, match="no reachable sample in the window"):
        control_modes(A, grid, window=(lo, [0.3, -0.15, -0.15]))


def test_control_window_counts_only_reachable_samples_inside(A):
    window = ([0.45, -0.1, -0.1], [0.6, 0.1, 0.1])
    cm = control_modes(A, window=window)
    p = cm.grid.points()
    inside = np.all((p >= np.array(window[0]) - 1e-9) & (p <= np.array(window[1]) + 1e-9), axis=-1)
    assert (cm.region == (inside & stroke_ok(A, p.reshape(-1, 3)).reshape(inside.shape))).all()
    assert cm.summary()["samples"] == int(cm.region.sum())


def test_local_optimisation_from_infeasible_start_names_start():
    problem = DesignProblem(stroke=(0.01, 0.02))
    with pytest.raises(InputError, match="^start: .*--method global"):
        optimize_design(problem, "local")


# ---------------------------------------------------------------- counts and other arguments

BAD_COUNTS = [0, -1, 1.5, True, "3", None, float("nan"), float("inf"), 10**20, [3]]


@pytest.mark.parametrize("bad", BAD_COUNTS)
def test_counts_are_validated_by_name(A, B, bad):
    cases = [
        (lambda: simulate_workspace(A, WINDOW_A, n_poses=bad, n_draws=2), "n_poses"),
        (lambda: simulate_workspace(A, WINDOW_A, n_poses=2, n_draws=bad), "n_draws"),
        (lambda: simulate_workspace(A, WINDOW_A, n_poses=2, n_draws=2, chunk=bad), "chunk"),
        (lambda: simulate_trajectory(B, paper_trajectory(WINDOW_A, 5)[1], runs=bad), "runs"),
        (lambda: paper_trajectory(WINDOW_A, samples=bad), "samples"),
        (lambda: flatness(DesignProblem(), DesignProblem().lambda0, samples=bad), "samples"),
    ]
    if bad is not None:  # None: the default maxiter and a fresh seed
        cases.append((lambda: optimize_design(DesignProblem(), "local", maxiter=bad), "maxiter"))
        cases.append((lambda: simulate_workspace(A, WINDOW_A, n_poses=2, n_draws=2, seed=bad if bad != 0 else -1), "seed"))
    for call, field in cases:
        with pytest.raises(InputError, match=f"^{field}"):
            call()


@settings(**SETTINGS)
@given(value=st.one_of(st.integers(-10**12, 10**12), st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=5),
                       st.booleans(), st.none()))
def test_any_count_is_accepted_or_refused_by_name(A, value):
    ok = isinstance(value, int) and not isinstance(value, bool) and 1 <= value <= 10**7  # 3.0 too is refused (validate.count)
    try:
        t, p = paper_trajectory(WINDOW_A, samples=2)
        simulate_trajectory(A, p[:1], t[:1], strategies=[Strategy("argmin E")], runs=value if not ok else 1)
    except InputError as exc:
        assert str(exc).startswith("runs:") and not ok
    else:
        assert ok


def test_numpy_integer_counts_are_accepted(A):
    sim = simulate_workspace(A, WINDOW_A, n_poses=np.int64(3), n_draws=np.int32(2), seed=np.uint8(1))
    assert sim.n_valid == 3


def test_bad_strategies_and_times(B):
    t, p = paper_trajectory(WINDOW_A, samples=5)
    with pytest.raises(InputError, match="^strategies"):
        simulate_trajectory(B, p, t, strategies=[])
    with pytest.raises(InputError, match="subset"):
        simulate_trajectory(B, p, t, strategies=[Strategy("x", (0, 1))])
    with pytest.raises(InputError, match="direction"):
        simulate_trajectory(B, p, t, strategies=[Strategy("x", direction=3)])
    with pytest.raises(InputError, match="^t:"):
        simulate_trajectory(B, p, t[:3])
    sim = simulate_trajectory(B, p, t, strategies=[Strategy("unsorted", (3, 1, 2))], runs=2)  # same counterpart as (1, 2, 3)
    assert sim.choice[0].tolist() == [sim.subsets.index((1, 2, 3))] * 5


def test_force_legs_message_names_the_callers_0_based_legs(A):
    with pytest.raises(InputError, match=r"force_legs: with the 0-based legs \(0, 1\) in force control"):
        simulate_workspace(A, WINDOW_A, n_poses=2, n_draws=2, force_legs=(0, 1))


def test_perturbed_tcp_errors_keeps_its_tuple_form(A):
    p = np.array([[0.55, -0.05, -0.1]])
    e, failures, worst = perturbed_tcp_errors(A, p, (1, 2, 3), np.zeros((1, 2, 3)))
    assert e.shape == (1, 2, 3) and failures == 0 and np.abs(e).max() < 1e-12 and worst < 1e-12


def test_exclusion_reasons_by_priority():
    """Each excluded pose is counted once, under its first reason: stroke, joint limit, every
    counterpart singular, position counterpart singular, then the solver's status."""
    from redkin.analysis.monte_carlo import EXCLUDED_JOINT, EXCLUDED_SINGULAR, exclusion_counts, exclusion_codes, _fk_codes
    from redkin.analysis.workspace import JOINT_LIMIT, SINGULAR, STROKE

    bits = np.array([0, STROKE, JOINT_LIMIT, SINGULAR, STROKE | JOINT_LIMIT | SINGULAR, 0, 0])
    counterpart = np.array([False, True, True, True, True, True, False])
    code = exclusion_codes(bits, counterpart)
    assert exclusion_counts(code) == {EXCLUDED_STROKE: 2, EXCLUDED_JOINT: 1, EXCLUDED_SINGULAR: 1, EXCLUDED_COUNTERPART: 1}
    assert code[0] == code[6] == 0
    fk = _fk_codes(np.array([0, 1, 2, 3, 0]), np.array([True, False, False, False, False]))
    assert exclusion_counts(fk) == {"forward kinematics failed": 1, "forward kinematics failed: max_iterations": 1,
                           "forward kinematics failed: singular": 1, "forward kinematics failed: non_finite": 1}


def test_solve_claiming_success_with_a_nan_pose_is_refused(A, monkeypatch):
    """A solver saying 'converged' with a NaN pose is not believed: that pose is excluded."""
    import redkin.analysis.monte_carlo as sim_mod
    from redkin.analysis.forward import forward_kinematics as real_fk

    def fk_nan_success(*args, **kwargs):
        sol = real_fk(*args, **kwargs)
        p = sol.p.copy()
        p.reshape(-1, 3)[0] = np.nan  # pose 0, draw 0; success stays True
        return type(sol)(p, sol.success, sol.iterations, sol.residual, sol.status, sol.legs)

    monkeypatch.setattr(sim_mod, "forward_kinematics", fk_nan_success)
    monkeypatch.setenv("REDKIN_BACKEND", "numpy")  # the injected solver replaces the reference path (the compiled one is fused)
    sim = simulate_workspace(A, WINDOW_A, n_poses=5, n_draws=2)
    assert sim.n_valid == 4 and sim.failed_solves == 1 and sim.excluded == {"forward kinematics failed": 1}
    assert np.isfinite(sim.rms).all()


finite_or_not = st.one_of(st.sampled_from([0.0, 0.05, 0.1, 0.25, 1.0, -0.5]), st.floats(-2.0, 2.0),
                          st.sampled_from([1e-300, 1e-15, 1e300, float("nan"), float("inf"), -float("inf")]))


@settings(**{**SETTINGS, "max_examples": 60})
@given(lo=st.lists(finite_or_not, min_size=1, max_size=3), span=st.lists(finite_or_not, min_size=1, max_size=3),
       step=st.lists(finite_or_not, min_size=1, max_size=3))
def test_pose_grid_front_door(lo, span, step):
    """Random boxes and steps: a grid whose shape is the independent count round(span / step) + 1
    per axis, or a ValueError (InputError) naming the grid; never another exception."""
    n = min(len(lo), len(span), len(step))
    lo, span, step = (np.array(x[:n]) for x in (lo, span, step))
    with np.errstate(all="ignore"):
        hi = lo + span
    try:
        grid = PoseGrid(lo, hi, step)
    except ValueError as exc:
        event("refused")
        assert str(exc).split(":")[0] in ("grid", "grid step", "grid lower", "grid upper", "grid alignment (0 must be a sample)")
        assert "\n" not in str(exc)
        return
    event("built")
    expected = [int(round((h - l) / s)) + 1 for l, h, s in zip(lo, hi, step)]
    assert list(grid.shape) == expected and grid.size == int(np.prod(np.array(expected, dtype=object)))


def test_evaluate_poses_checks_subsets(A):
    with pytest.raises(InputError, match="^subsets"):
        evaluate_poses(A, [0.55, 0.0, -0.1], subsets=[(0, 1)])
    with pytest.raises(ValueError, match="^subsets"):
        evaluate_poses(A, [0.55, 0.0, -0.1], subsets=[(0, 1, 7)])


@pytest.mark.parametrize("window", [None, 0.5, [0.5, 0.6], [[0.5, 0, 0]], [[0.5, 0, 0]] * 3, ([0.5, 0, 0], [0.6, 0.1]),
                                    ([0.5, 0, np.nan], [0.6, 0.1, 0.1]), ("a", "b")])
def test_bad_windows_name_window(A, window):
    """One line naming ``window`` (a ValueError: InputError or the shared checks'), never an
    unpacking error or a NumPy message."""
    calls = [lambda: simulate_workspace(A, window, n_poses=2, n_draws=2), lambda: paper_trajectory(window, samples=3)]
    if window is not None:  # None: the whole grid
        calls.append(lambda: control_modes(A, window=window))
    for call in calls:
        with pytest.raises(ValueError, match="^window") as info:
            call()
        assert "\n" not in str(info.value)


def test_a_pose_that_does_not_close_is_excluded_under_its_own_reason():
    """A chain-model pose that only fails to close (reason bit CLOSURE) is never a valid sample."""
    from redkin.analysis.monte_carlo import exclusion_codes, exclusion_label
    from redkin.analysis.workspace import CLOSURE, STROKE

    codes = exclusion_codes(np.array([CLOSURE, STROKE, CLOSURE | STROKE, 0]), np.zeros(4, bool))
    assert codes[3] == 0 and (codes[:3] > 0).all()
    assert exclusion_label(codes[0]) == exclusion_label(codes[2]) == "the motion or a leg does not close"
    assert "stroke" in exclusion_label(codes[1])
