"""Monte Carlo against the linear prediction, exact-FK checks, seeds, strategies, control modes."""

import numpy as np
import pytest

from redkin.analysis.control import CRITERIA, control_modes
from redkin.analysis.indices import local_indices
from redkin.analysis.kinematics import inverse_kinematics
from redkin.analysis.joint_errors import JointErrorModel
from redkin.analysis.monte_carlo import linear_rms, perturbed_tcp_errors, simulate_workspace
from redkin.analysis.trajectory import Strategy, simulate_trajectory
from redkin.cases.paper import paper_strategies, paper_trajectory

WINDOWS = {"A": ([0.5, -0.1, -0.15], [0.6, 0.0, -0.05]), "B": ([0.55, -0.05, -0.2], [0.65, 0.05, -0.1])}


@pytest.mark.parametrize("name", ["A", "B"])
def test_monte_carlo_mean_square_matches_linear_prediction(name, request):
    """Per pose and direction: mean of e_k^2 over N_t draws vs the linear sigma_k^2 (Eq. 25).

    Tolerance: the sample mean of e_k^2 has standard error sd(e_k^2) / sqrt(N_t), estimated
    from the same draws; 5 standard errors per (pose, direction) (over 200 x 3 checks a
    false alarm has probability ~ 1e-4), plus 1e-3 relative for the linearisation (joint
    errors of 1e-4 m against leg lengths ~0.6 m). Pooled over all poses the tolerance is 5
    pooled standard errors. The mean square is compared, not the rms, because
    sqrt(mean e^2) is biased low by ~ (kurtosis - 1) / (8 N_t).
    """
    model = request.getfixturevalue(name)
    sim = simulate_workspace(model, WINDOWS[name], n_poses=200, n_draws=400, seed=7)
    assert sim.failed_solves == 0
    e2 = sim.errors**2  # (N_c, N_t, 3)
    predicted = (sim.predicted[:, :3]) ** 2
    mean = e2.mean(axis=1)
    se = e2.std(axis=1, ddof=1) / np.sqrt(e2.shape[1])
    assert np.all(np.abs(mean - predicted) <= 5 * se + 1e-3 * predicted)
    pooled_se = np.sqrt(np.sum(se**2, axis=0)) / len(se)
    assert np.all(np.abs(mean.mean(axis=0) - predicted.mean(axis=0)) <= 5 * pooled_se + 1e-3 * predicted.mean(axis=0))


def test_linear_prediction_is_the_E_of_the_counterpart(B):
    """sum_k predicted_k^2 = E(S)^2 s^2 with s = e / sqrt(3) (Eq. 23 with uniform errors)."""
    p = np.array([[0.6, 0.0, -0.15], [0.58, 0.03, -0.12]])
    li = local_indices(B, p)
    lin = linear_rms(B, p, (1, 2, 3), JointErrorModel())
    np.testing.assert_allclose(np.linalg.norm(lin, axis=-1), li.E[:, 3] * 1e-4 / np.sqrt(3), rtol=1e-12)


def test_exact_fk_reproduces_perturbed_lengths(A):
    rng = np.random.default_rng(1)
    p = rng.uniform(*WINDOWS["A"], size=(50, 3))
    legs = (1, 2, 3)
    dq = rng.uniform(-1e-4, 1e-4, size=(50, 20, 3))
    e, failures, worst = perturbed_tcp_errors(A, p, legs, dq)
    assert failures == 0 and worst <= 1e-12
    assert np.isfinite(e).all()


def test_failed_solves_are_counted_not_averaged(A):
    """A joint error so large that no assembly exists: the solve fails, is counted, and its
    sample is NaN, left out of every statistic."""
    p = np.array([[0.55, -0.05, -0.1]])
    dq = np.zeros((1, 3, 3))
    dq[0, 1] = [5.0, -5.0, 5.0]
    e, failures, _ = perturbed_tcp_errors(A, p, (1, 2, 3), dq)
    assert failures == 1
    assert np.isnan(e[0, 1]).all() and np.isfinite(e[0, [0, 2]]).all()


def test_same_seed_bit_identical_other_seed_close(B):
    kw = dict(n_poses=300, n_draws=50)
    a = simulate_workspace(B, WINDOWS["B"], seed=11, **kw)
    b = simulate_workspace(B, WINDOWS["B"], seed=11, **kw)
    c = simulate_workspace(B, WINDOWS["B"], seed=12, **kw)
    np.testing.assert_array_equal(a.rms, b.rms)
    assert a.summary() == b.summary()
    assert not np.array_equal(a.rms, c.rms)
    ma, mc = a.summary()["per_pose_rms"]["mean"], c.summary()["per_pose_rms"]["mean"]
    for k in ("x", "y", "z", "length"):
        se = a.rms[:, ["x", "y", "z", "length"].index(k)].std() / np.sqrt(300) + 0.707 / np.sqrt(50 * 300) * ma[k]
        assert abs(ma[k] - mc[k]) < 6 * se * np.sqrt(2)


def test_trajectory_table_and_strategies(B):
    t, p = paper_trajectory(WINDOWS["B"], samples=401)
    assert p.shape == (401, 3) and t[-1] == 4.0
    np.testing.assert_allclose(p[:, 0], 0.55 + 0.025 * t)
    sim = simulate_trajectory(B, p, t, runs=40, seed=5)
    assert sim.failed_solves == 0 and sim.fk_residual_max <= 1e-12
    rows = {r["strategy"]: r for r in sim.table()}
    assert list(rows) == ["chain 1", "chain 2", "chain 3", "chain 4", "argmin E", "argmin EX", "argmin EY", "argmin EZ"]
    fixed = [rows[f"chain {h}"] for h in range(1, 5)]
    best = min(fixed, key=lambda r: r["rms_length"])
    # 'argmin E' never worse than the best fixed chain beyond the sampling error (4 standard errors)
    assert rows["argmin E"]["rms_length"] <= best["rms_length"] + 4 * np.hypot(best["se_rms_length"], rows["argmin E"]["se_rms_length"])
    # the direction-selective strategies pick the chain that is best along their direction (Sec. 4.1)
    assert rows["argmin EX"]["rms_x"] <= min(r["rms_x"] for r in fixed) * 1.02
    assert rows["argmin EY"]["rms_y"] <= min(r["rms_y"] for r in fixed) * 1.02


def test_trajectory_seed_reproducible(B):
    t, p = paper_trajectory(WINDOWS["B"], samples=50)
    a = simulate_trajectory(B, p, t, runs=3, seed=2).table()
    b = simulate_trajectory(B, p, t, runs=3, seed=2).table()
    assert a == b


def test_fixed_strategy_uses_its_subset(B):
    t, p = paper_trajectory(WINDOWS["B"], samples=20)
    sim = simulate_trajectory(B, p, t, [Strategy("legs 1,2,3", (0, 1, 2))], runs=2)
    assert (sim.choice == 0).all()
    assert [s.name for s in paper_strategies(B)][:4] == ["chain 1", "chain 2", "chain 3", "chain 4"]


def test_control_modes(B):
    cm = control_modes(B)
    li = local_indices(B, cm.grid.points())
    reach = cm.region
    # where a single chain attains LFNI, that chain is the choice and E(h) = LFNI there
    single = reach & (cm.attains["E"].sum(-1) == 1)
    chosen = np.take_along_axis(li.E, cm.choice["E"][..., None].clip(0), -1)[..., 0]
    np.testing.assert_allclose(chosen[single], li.lfni[single], rtol=1e-12)
    for c in CRITERIA:
        assert cm.frequency[c].sum() >= reach.sum()  # every reachable sample counts once or more (ties)
        assert cm.recommended(c)[0] in cm.choice_set(c)
    # structure: EX never prefers chains 2 or 4 in force control, EY never chains 1 or 3 (paper Sec. 4.2)
    f = {cm.force[k]: cm.frequency["EX"][k] for k in range(4)}
    assert f[(1,)] == f[(3,)] == 0
    f = {cm.force[k]: cm.frequency["EY"][k] for k in range(4)}
    assert f[(0,)] == f[(2,)] == 0


@pytest.mark.parametrize(
    "kwargs, match",
    [(dict(kind="triangular"), "kind"), (dict(scale=-1.0), "scale"), (dict(scale=float("nan")), "scale")],
)
def test_bad_error_model(kwargs, match):
    with pytest.raises(ValueError, match=match):
        JointErrorModel(**kwargs)


def test_bad_simulation_input(A):
    with pytest.raises(ValueError, match="window"):
        simulate_workspace(A, ([0.6, 0, 0], [0.5, 0, 0]), n_poses=10)
    with pytest.raises(ValueError, match="force_legs"):
        simulate_workspace(A, WINDOWS["A"], n_poses=10, force_legs=(0, 1))
    with pytest.raises(ValueError, match="trajectory"):
        simulate_trajectory(A, np.zeros((5, 2)))


def test_unreachable_trajectory_samples_are_data(B):
    """A trajectory wholly outside the stroke limits: no usable data, said plainly (issue #9 item 11)."""
    from redkin.errors import NoUsableDataError

    t, p = paper_trajectory(([0.30, -0.05, -0.2], [0.40, 0.05, -0.1]), samples=41)  # z = 0.3 m: legs too short
    with pytest.raises(NoUsableDataError, match="41 stroke limit violated.*outside the reachable space"):
        simulate_trajectory(B, p, t, runs=2)


def test_non_finite_solve_does_not_stop_the_simulation(A, monkeypatch):
    """A solver returning NaN for one draw (status non_finite): counted, NaN, the rest goes on."""
    import redkin.analysis.monte_carlo as sim_mod
    from redkin.analysis.forward import forward_kinematics as real_fk

    def fk_with_a_nan(*args, **kwargs):
        sol = real_fk(*args, **kwargs)
        p, success = sol.p.copy(), sol.success.copy()
        p.reshape(-1, p.shape[-1])[0] = np.nan
        success.reshape(-1)[0] = False
        return type(sol)(p, success, sol.iterations, sol.residual, sol.status, sol.legs)

    monkeypatch.setattr(sim_mod, "forward_kinematics", fk_with_a_nan)
    monkeypatch.setenv("REDKIN_BACKEND", "numpy")  # the injected solver replaces the reference path (the compiled one is fused)
    p = np.array([[0.55, -0.05, -0.1], [0.56, -0.04, -0.1]])
    e, failures, worst = perturbed_tcp_errors(A, p, (1, 2, 3), np.full((2, 3, 3), 1e-5))
    assert failures == 1 and np.isnan(e[0, 0]).all() and np.isfinite(e.reshape(-1, 3)[1:]).all()
