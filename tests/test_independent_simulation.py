"""Simulation and control-mode results against values derived without the code under test.

Eq. (33) written out from the paper, the Theta-weighted linear prediction from an explicit
matrix inverse, and the tie-breaking rule (ties go to the LOWEST force chain) checked at poses
where the mirror symmetry of the paper's designs makes two chains tie exactly.
"""

import numpy as np
import pytest

from redkin.analysis.control import control_modes
from redkin.analysis.indices import counterpart_subsets, local_indices
from redkin.analysis.kinematics import kinematic_state
from redkin.analysis.joint_errors import JointErrorModel
from redkin.analysis.monte_carlo import simulate_workspace
from redkin.analysis.trajectory import Strategy
from redkin.cases.paper import paper_strategies, paper_trajectory

SUBSETS = counterpart_subsets(4, 3)
FORCE = {s: ({0, 1, 2, 3} - set(s)).pop() + 1 for s in SUBSETS}  # 1-based force chain of each subset


def explicit_gains(model, p):
    """E (N, s) and EX, EY, EZ (N, s, 3) of every counterpart by an explicit np.linalg.inv (Eq. 25-26)."""
    st = kinematic_state(model, np.atleast_2d(p))
    E, E_dir = [], []
    for legs in SUBSETS:
        G = st.J_t @ np.linalg.inv(st.J_b[:, list(legs)]) * model.theta[list(legs)]
        E.append(np.sqrt(np.sum(G * G, axis=(1, 2))))
        E_dir.append(np.sqrt(np.sum(G * G, axis=2)))
    return np.stack(E, -1), np.stack(E_dir, 1)


def lowest_tied_force_chain(values, rtol=1e-9):
    """Per pose: the set of force chains attaining the minimum (within rtol) and its lowest chain."""
    out = []
    for row in np.atleast_2d(values):
        tied = {FORCE[s] for s, v in zip(SUBSETS, row) if v <= row.min() * (1 + rtol)}
        out.append((tied, min(tied)))
    return out


# ---------------------------------------------------------------- Eq. (33)


@pytest.mark.parametrize(
    "window",
    [([0.5, -0.1, -0.15], [0.6, 0.0, -0.05]),  # A's paper window: beta and gamma centres differ
     ([0.55, -0.05, -0.2], [0.65, 0.05, -0.1])],  # B's
)
def test_paper_trajectory_is_eq33(window):
    """z = z_min + 0.025 t, beta = mean(beta) + 0.05 sin(pi t), gamma = mean(gamma) + 0.05 cos(pi t)."""
    (z0, b0, g0), (_, b1, g1) = window
    t, p = paper_trajectory(window, samples=401)
    np.testing.assert_allclose(t, np.arange(401) * 0.01, atol=1e-15)
    for k, tk in ((0, 0.0), (50, 0.5), (100, 1.0), (150, 1.5), (400, 4.0)):  # sin / cos at quarter periods
        s, c = {0.0: (0, 1), 0.5: (1, 0), 1.0: (0, -1), 1.5: (-1, 0), 4.0: (0, 1)}[tk]
        expected = [z0 + 0.025 * tk, (b0 + b1) / 2 + 0.05 * s, (g0 + g1) / 2 + 0.05 * c]
        np.testing.assert_allclose(p[k], expected, atol=1e-12)
    np.testing.assert_allclose(p[:, 1], (b0 + b1) / 2 + 0.05 * np.sin(np.pi * t), atol=1e-15)
    np.testing.assert_allclose(p[:, 2], (g0 + g1) / 2 + 0.05 * np.cos(np.pi * t), atol=1e-15)


# ---------------------------------------------------------------- Theta in the Monte Carlo


def test_monte_carlo_errors_scale_with_theta(A):
    """Leg i's error is theta_i times the unit error (Eq. 23): with a non-uniform Theta the MC mean
    square of e_k must match sigma_k^2 = sum_j (J_t J_be^-1 Theta)_kj^2 s^2 from an explicit inverse.

    The check has power: the same MC compared with the prediction for Theta = I misses by far more
    than the tolerance (asserted), so dropping Theta anywhere in the error path fails it.
    """
    theta = np.array([1.0, 3.0, 0.5, 2.0])
    model = A.replace(theta=theta)
    window = ([0.5, -0.1, -0.15], [0.6, 0.0, -0.05])
    sim = simulate_workspace(model, window, n_poses=60, n_draws=300, force_legs=(0,), seed=3)
    assert sim.failed_solves == 0
    legs = [1, 2, 3]
    st = kinematic_state(A, sim.poses)
    G = st.J_t @ np.linalg.inv(st.J_b[:, legs])  # (N, 3, 3) unweighted
    s2 = (1e-4) ** 2 / 3  # variance of U(-0.1 mm, 0.1 mm)
    sigma2 = np.sum((G * theta[legs]) ** 2, axis=-1) * s2  # (N, 3)
    sigma2_unweighted = np.sum(G**2, axis=-1) * s2
    np.testing.assert_allclose(sim.predicted[:, :3] ** 2, sigma2, rtol=1e-9)  # the code's own prediction
    e2 = sim.errors**2
    mean = e2.mean(axis=(0, 1))  # pooled over poses and draws, per direction
    se = e2.reshape(-1, 3).std(axis=0, ddof=1) / np.sqrt(e2.shape[0] * e2.shape[1])
    tol = 5 * se + 2e-3 * sigma2.mean(axis=0)
    assert np.all(np.abs(mean - sigma2.mean(axis=0)) <= tol)
    assert np.all(np.abs(mean - sigma2_unweighted.mean(axis=0)) > 10 * tol)


# ---------------------------------------------------------------- exact ties


def test_mirror_symmetry_makes_exact_ties(A):
    """The independent basis of the tie tests: mirror x -> -x swaps chains 2 and 4 and gamma -> -gamma,
    mirror y -> -y swaps chains 1 and 3 and beta -> -beta. So at gamma = 0, E and EY with chain 2 in force
    control equal those with chain 4; at beta = 0, EX with chain 1 equals EX with chain 3."""
    rng = np.random.default_rng(4)
    p = rng.uniform([0.5, -0.15, -0.15], [0.7, 0.15, 0.15], size=(20, 3))
    E, D = explicit_gains(A, p)
    Em, Dm = explicit_gains(A, p * [1, 1, -1])
    col = {FORCE[s]: k for k, s in enumerate(SUBSETS)}
    np.testing.assert_allclose(E[:, col[2]], Em[:, col[4]], rtol=1e-12)
    Eb, Db = explicit_gains(A, p * [1, -1, 1])
    np.testing.assert_allclose(D[:, col[1], 0], Db[:, col[3], 0], rtol=1e-12)


def tie_poses():
    """Poses with gamma = 0 (E, EY: chains 2 and 4 tie) and beta = 0 (EX: chains 1 and 3 tie)."""
    z, b = np.meshgrid([0.55, 0.6, 0.65], [-0.1, -0.05, 0.0, 0.05, 0.1], indexing="ij")
    g0 = np.stack((z, b, 0 * z), -1).reshape(-1, 3)
    b0 = np.stack((z, 0 * z, b), -1).reshape(-1, 3)  # here the second grid is gamma
    return g0, b0


@pytest.mark.parametrize("criterion, direction, which", [("E", None, 0), ("EY", 1, 0), ("EX", 0, 1)])
def test_strategy_ties_go_to_the_lowest_force_chain(A, criterion, direction, which):
    poses = tie_poses()[which]
    E, D = explicit_gains(A, poses)
    values = E if direction is None else D[..., direction]
    expected = lowest_tied_force_chain(values)
    assert all(len(tied) == 2 for tied, _ in expected)  # a real tie at every pose, and the minimum
    li = local_indices(A, poses)
    strategy = Strategy(f"argmin {criterion}", direction=direction)
    chosen = [FORCE[li.subsets[k]] for k in strategy.choose(li)]
    assert chosen == [low for _, low in expected]
    assert {tuple(t) for t, _ in expected} <= {(2, 4), (1, 3)}


def test_control_mode_ties_go_to_the_lowest_force_chain(A):
    """On A's grid: at every reachable sample the choice is the lowest of the chains that attain the
    minimum, from an explicit inverse; tied samples exist (gamma = 0 / beta = 0) and are counted for
    every tied chain."""
    cm = control_modes(A)
    p = cm.grid.points()[cm.region]
    E, D = explicit_gains(A, p)
    for name, V in (("E", E), ("EX", D[..., 0]), ("EY", D[..., 1]), ("EZ", D[..., 2])):
        expected = lowest_tied_force_chain(V)
        chosen = [cm.force[k][0] + 1 for k in cm.choice[name][cm.region]]
        assert chosen == [low for _, low in expected], name
        ties = sum(len(t) > 1 for t, _ in expected)
        assert cm.ties(name) == ties
        freq = {cm.force[k][0] + 1: int(cm.frequency[name][k]) for k in range(4)}
        assert freq == {h: sum(h in t for t, _ in expected) for h in (1, 2, 3, 4)}
    assert cm.ties("E") > 0 and cm.ties("EX") > 0


def test_paper_strategies_rows_in_chain_order(B):
    names = [s.name for s in paper_strategies(B)]
    assert names == ["chain 1", "chain 2", "chain 3", "chain 4", "argmin E", "argmin EX", "argmin EY", "argmin EZ"]
    fixed = paper_strategies(B)[:4]
    assert [FORCE[s.subset] for s in fixed] == [1, 2, 3, 4]


def test_control_mode_window_choice_set_and_summary(A):
    """Restricted to A's paper window (its faces are grid samples and count): the region is the 3 x 3 x 3
    reachable samples inside, the choice is -1 elsewhere, and S_c (Eq. 35), the recommended chains and
    the 1-based summary follow from the tie sets of an explicit inverse."""
    lo, hi = np.array([0.5, -0.1, -0.15]), np.array([0.6, 0.0, -0.05])
    cm = control_modes(A, window=(lo, hi))
    p = cm.grid.points()
    q = kinematic_state(A, p).q
    inside = np.all((p > lo - 1e-6) & (p < hi + 1e-6), axis=-1) & ((q >= 0.48) & (q <= 0.80)).all(-1)
    assert inside.sum() == 27
    np.testing.assert_array_equal(cm.region, inside)
    summary = cm.summary()
    assert summary["samples"] == 27
    E, D = explicit_gains(A, p[inside])
    for name, V in (("E", E), ("EX", D[..., 0]), ("EY", D[..., 1]), ("EZ", D[..., 2])):
        assert (cm.choice[name][~inside] == -1).all()
        sets = [t for t, _ in lowest_tied_force_chain(V)]
        freq = {h: sum(h in t for t in sets) for h in (1, 2, 3, 4)}
        used = sorted(h for h in freq if freq[h] > 0)
        top = sorted(h for h in freq if freq[h] == max(freq.values()))
        assert cm.choice_set(name) == [(h - 1,) for h in used]
        assert cm.recommended(name) == [(h - 1,) for h in top]
        assert summary[name]["frequency"] == {str(h): freq[h] for h in (1, 2, 3, 4)}
        assert summary[name]["choice_set"] == [[h] for h in used]
        assert summary[name]["recommended"] == [[h] for h in top]
        assert summary[name]["tied_samples"] == sum(len(t) > 1 for t in sets)


def test_control_mode_empty_region_recommends_nothing(A):
    """A window with no reachable sample: no map, no recommendation, but NoUsableDataError saying why,
    with the reasons counted over the window's samples (2 x 9 x 9 at A's 0.05 m step, every one with a
    leg shorter than the conventions' 0.48 m), not over the whole grid."""
    from redkin.errors import NoUsableDataError

    lo, hi = [0.3, -0.2, -0.2], [0.35, 0.2, 0.2]  # z <= 0.35 m: legs too short
    p = np.stack(np.meshgrid([0.3, 0.35], np.linspace(-0.2, 0.2, 9), np.linspace(-0.2, 0.2, 9), indexing="ij"), -1)
    q = kinematic_state(A, p.reshape(-1, 3)).q
    short = ((q < 0.48) | (q > 0.80)).any(-1)
    assert short.all() and short.size == 162
    with pytest.raises(NoUsableDataError, match=r"^control modes \(A\): no reachable sample in the window "
                                                r"of 162 \(162 stroke limit violated\)$"):
        control_modes(A, window=(lo, hi))


def test_error_model_kinds_scale_and_description():
    """Uniform on [-e, e] has std e / sqrt(3); normal has sigma = e; leg i scaled by theta_i; a zero
    scale is refused (no errors is not an error model)."""
    rng = np.random.default_rng(0)
    theta = np.array([1.0, 3.0, 0.0, 0.5])
    for kind, std in (("uniform", 1e-4 / np.sqrt(3)), ("normal", 1e-4)):
        em = JointErrorModel(kind, 1e-4)
        assert em.unit_std == pytest.approx(std, rel=1e-15)
        x = em.sample(rng, (20000,), theta)
        assert x.shape == (20000, 4)
        np.testing.assert_allclose(x.std(axis=0), std * theta, rtol=0.03, atol=1e-12)
        if kind == "uniform":
            assert np.all(np.abs(x) <= 1e-4 * theta)
        else:
            assert np.abs(x[:, 1]).max() > 3e-4 * 1.5  # tails beyond the uniform bound 3e-4 (theta = 3)
    assert JointErrorModel().describe() == "uniform on [-0.1, 0.1] mm"
    assert JointErrorModel("normal", 2e-4).describe() == "normal, sigma 0.2 mm"
    with pytest.raises(ValueError, match="scale"):
        JointErrorModel(scale=0.0)


def test_linear_rms_least_squares_over_all_legs(B):
    """With all four legs in position control the prediction is the least-squares map
    J_t (J_b^T J_b)^-1 J_b^T Theta (rows' norms times the unit std), from an explicit inverse."""
    from redkin.analysis.monte_carlo import linear_rms

    theta = np.array([1.0, 2.0, 0.5, 1.5])
    W = B.replace(theta=theta)
    p = np.array([[0.6, 0.0, -0.15], [0.58, 0.03, -0.12]])
    st = kinematic_state(B, p)
    em = JointErrorModel()
    got = linear_rms(W, p, (0, 1, 2, 3), em)
    for k in range(2):
        J = st.J_b[k]
        G = st.J_t[k] @ np.linalg.inv(J.T @ J) @ J.T @ np.diag(theta)
        np.testing.assert_allclose(got[k], np.linalg.norm(G, axis=1) * 1e-4 / np.sqrt(3), rtol=1e-10)


def test_exact_fk_error_per_draw_is_the_linear_map_to_first_order(A):
    """e = TCP(p) - TCP(p_r), p_r = FK(q(p)[legs] + dq) (conventions): to first order
    e = -J_t J_be^-1 dq, per draw and with its sign; the remainder is second order in |dq|."""
    from redkin.analysis.monte_carlo import perturbed_tcp_errors

    rng = np.random.default_rng(2)
    p = rng.uniform([0.5, -0.1, -0.15], [0.6, 0.0, -0.05], size=(5, 3))
    legs = (0, 2, 3)
    dq = rng.uniform(-1e-4, 1e-4, size=(5, 4, 3))
    e, failures, _ = perturbed_tcp_errors(A, p, legs, dq)
    assert failures == 0
    st = kinematic_state(A, p)
    linear = -np.einsum("nij,ndj->ndi", st.J_t @ np.linalg.inv(st.J_b[:, list(legs)]), dq)
    assert np.max(np.abs(e - linear)) <= 1e-3 * np.max(np.abs(linear))


def test_workspace_rms_and_defaults(A):
    """Per-pose rms (conventions: over the N_t draws, of each direction and of |e|) recomputed from the
    raw errors; chain 1 is the default force chain; one pose, one draw and a zero-size window work."""
    window = ([0.5, -0.1, -0.15], [0.6, 0.0, -0.05])
    sim = simulate_workspace(A, window, n_poses=7, n_draws=9, seed=1)
    assert sim.position_legs == (1, 2, 3)
    e = sim.errors
    np.testing.assert_allclose(sim.rms[:, :3], np.sqrt(np.mean(e**2, axis=1)), rtol=1e-12)
    np.testing.assert_allclose(sim.rms[:, 3], np.sqrt(np.mean(np.sum(e**2, -1), axis=1)), rtol=1e-12)
    p = [0.55, -0.05, -0.1]
    one = simulate_workspace(A, (p, p), n_poses=1, n_draws=1, seed=1)
    np.testing.assert_array_equal(one.poses, [p])
    assert one.errors.shape == (1, 1, 3) and np.isfinite(one.errors).all()


def test_trajectory_minimal_sizes_progress_and_table(B):
    """Two time samples and one run are enough; progress is called once per strategy with 1..S; the
    table is recomputed from the raw errors (rms over time per run, then the mean over runs)."""
    from redkin.analysis.trajectory import simulate_trajectory

    t, p = paper_trajectory(([0.55, -0.05, -0.2], [0.65, 0.05, -0.1]), samples=2)
    assert p.shape == (2, 3)
    assert len(paper_trajectory(([0.55, -0.05, -0.2], [0.65, 0.05, -0.1]))[0]) == 401  # 0.01 s steps
    calls = []
    sim = simulate_trajectory(B, p, t, runs=1, seed=0, progress=calls.append)
    assert calls == list(range(1, len(sim.strategies) + 1))
    t, p = paper_trajectory(([0.55, -0.05, -0.2], [0.65, 0.05, -0.1]), samples=30)
    sim = simulate_trajectory(B, p, t, runs=3, seed=0)
    for row, e in zip(sim.table(), sim.errors):
        per_run = np.sqrt(np.mean(e**2, axis=1))  # (R, 3)
        assert row["rms_x"] == pytest.approx(per_run[:, 0].mean(), rel=1e-12)
        assert row["rms_z"] == pytest.approx(per_run[:, 2].mean(), rel=1e-12)
        assert row["mean_length"] == pytest.approx(np.linalg.norm(e, axis=-1).mean(), rel=1e-12)
        length = np.sqrt(np.mean(np.sum(e**2, -1), axis=1))
        assert row["rms_length"] == pytest.approx(length.mean(), rel=1e-12)
        assert row["se_rms_length"] == pytest.approx(length.std(ddof=1) / np.sqrt(3), rel=1e-10)


def test_control_mode_single_sample_window(A):
    """A window of one grid sample: each chain's frequency is 0 or 1, and S_c is exactly the chains
    attaining the minimum there (explicit inverse)."""
    p = np.array([0.6, 0.0, 0.0])  # gamma = 0: E ties chains 2 and 4
    cm = control_modes(A, window=(p, p))
    assert cm.region.sum() == 1
    E, D = explicit_gains(A, p)
    for name, V in (("E", E), ("EX", D[..., 0]), ("EY", D[..., 1])):
        tied, _ = lowest_tied_force_chain(V)[0]
        assert cm.choice_set(name) == [(h - 1,) for h in sorted(tied)]
        assert cm.recommended(name) == [(h - 1,) for h in sorted(tied)]
    assert cm.choice_set("E") == [(1,), (3,)]


def test_workspace_progress_reports_poses_done(A):
    """progress(poses_done) rises to n_poses, one call per chunk of chunk // n_draws poses solved; the
    poses excluded before solving (here: out of the conventions' stroke [0.48, 0.80] m) count as done
    from the first call on, and nothing is reported twice."""
    calls = []
    simulate_workspace(A, ([0.5, -0.1, -0.15], [0.6, 0.0, -0.05]), n_poses=10, n_draws=4, chunk=12,
                       progress=calls.append)
    assert calls == [3, 6, 9, 10]
    calls = []
    sim = simulate_workspace(A, ([0.3, -0.2, -0.2], [0.6, 0.2, 0.2]), n_poses=20, n_draws=4, chunk=12,
                             progress=calls.append)
    q = kinematic_state(A, sim.drawn).q
    skipped = int(((q < 0.48) | (q > 0.80)).any(-1).sum())
    assert 0 < skipped < 14 and sum(sim.excluded.values()) == skipped
    assert calls == [skipped + k for k in range(3, 20 - skipped, 3)] + [20]


def test_trajectory_counts_failed_solves_and_two_runs_have_a_standard_error(B, monkeypatch):
    """Every failed exact-FK solve is counted (here: one forced failure per FK call, in run 1 of the
    call's first sample) and its sample is left NaN in every run (a sample failing in one run would
    bias the others' rms), nothing else is; with two runs the standard error over runs is defined
    (std with ddof = 1 over sqrt(2))."""
    import redkin.analysis.monte_carlo as sim_mod
    from redkin.analysis.forward import forward_kinematics as real_fk
    from redkin.analysis.trajectory import simulate_trajectory

    calls = []

    def fk_failing_first(*args, **kwargs):
        sol = real_fk(*args, **kwargs)
        success = sol.success.copy()
        success.reshape(-1)[0] = False
        calls.append(1)
        return type(sol)(sol.p, success, sol.iterations, sol.residual, sol.status, sol.legs)

    monkeypatch.setattr(sim_mod, "forward_kinematics", fk_failing_first)
    monkeypatch.setenv("REDKIN_BACKEND", "numpy")  # the injected solver replaces the reference path (the compiled one is fused)
    t, p = paper_trajectory(([0.55, -0.05, -0.2], [0.65, 0.05, -0.1]), samples=12)
    sim = simulate_trajectory(B, p, t, runs=2, seed=0)
    assert len(calls) > 0 and sim.failed_solves == len(calls)
    nan = np.isnan(sim.errors).any(axis=-1)  # (strategies, runs, T)
    np.testing.assert_array_equal(nan[:, 0], nan[:, 1])  # the failed sample leaves both runs
    assert nan[:, 0].sum() == len(calls) and nan.sum() == 2 * len(calls)
    np.testing.assert_array_equal(nan[:, 0], ~sim.valid)
    for row, e in zip(sim.table(), sim.errors):
        length = np.sqrt(np.nanmean(np.sum(e**2, -1), axis=1))
        assert row["se_rms_length"] == pytest.approx(np.std(length, ddof=1) / np.sqrt(2), rel=1e-10)
