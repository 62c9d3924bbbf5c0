"""Issue 23: a chain model's design evaluated from array edits of its compiled form (design/chain_form.py),
without building the model, gives the sweep record of the built design bit for bit.

Oracles: the build (``DesignVariables.model``) and what the analyses do with the built model: its kernel arrays
(``analysis.fused.chain_plan``), its workspace evaluation's determinant signs (``crossing.jacobian_signs_T`` of
the reference's J_b) and the per-design sweep path (``evaluate_batch(..., batched=False)``: ``workspace.gfni`` of
each built design, FAILED with the loader's reason where the build refuses it).
"""

import numpy as np
import pytest

from bitwise import bit_equal
from redkin.design import design_problem
from redkin.explore.objectives import FAILED, INFEASIBLE, OK, _evaluator, evaluate_batch, value_names
from redkin.io import load_model
from redkin.kernels.backend import compiled

pytestmark = pytest.mark.skipif(not compiled(), reason="the array-edit path is the compiled backend's")

CHAIN_DESIGN_MODELS = ["3-PRS-UPS", "4-RRR"]


def _records(model, X, batched: bool, key: str):
    out = evaluate_batch(f"{key}-{batched}", model, X, ("gfni", "reach"), ("gfni", "reach"), batched=batched)
    return out


def _same_records(fast, slow):
    for k in ("values", "lower", "upper"):
        assert bit_equal(fast[k], slow[k]), k
    assert (fast["status"] == slow["status"]).all()
    assert list(fast["reason"]) == list(slow["reason"])


@pytest.mark.parametrize("name", CHAIN_DESIGN_MODELS)
def test_the_plan_of_a_design_is_the_built_designs_kernel_arrays(name):
    from redkin.analysis.fused import chain_plan
    from redkin.design.chain_form import ChainDesignForm

    problem = design_problem(load_model(name))
    form = ChainDesignForm.of(problem.build)
    assert form is not None
    X = problem.lower + np.random.default_rng(7).random((10, problem.lower.size)) * (problem.upper - problem.lower)
    for x in X:
        plan, built = form.plan(x), chain_plan(problem.build(x))
        assert plan is not None and plan.keys() == built.keys()
        for k, v in built.items():
            parts = v if isinstance(v, tuple) else (v,)
            mine = plan[k] if isinstance(plan[k], tuple) else (plan[k],)
            assert len(parts) == len(mine) and all(bit_equal(a, b) for a, b in zip(mine, parts)), k


@pytest.mark.parametrize("name", CHAIN_DESIGN_MODELS)
def test_the_fused_signs_are_the_reference_jacobians_signs(name):
    """lfni_signs_T's signs on the model's grid and at poses far out of it (legs that do not close: sign 0)
    against the reference kinematic state's J_b signs, its LFNI on the grid against the workspace evaluation's
    (the NumPy reference path)."""
    from redkin.analysis.crossing import jacobian_signs_T
    from redkin.analysis.fused import chain_plan
    from redkin.analysis.indices import counterpart_subsets
    from redkin.analysis.kinematics import kinematic_state_T
    from redkin.analysis.workspace import evaluate_workspace
    from redkin.design.chain_form import lfni_signs_T
    from redkin.kernels.backend import set_backend

    model = load_model(name)
    problem = design_problem(model)
    built = problem.build(problem.lower + 0.37 * (problem.upper - problem.lower))
    grid = problem.grid.points().reshape(-1, 3)
    centre, half = 0.5 * (grid.max(axis=0) + grid.min(axis=0)), 0.5 * (grid.max(axis=0) - grid.min(axis=0))
    far = centre + 8.0 * half * np.random.default_rng(3).uniform(-1, 1, (600, 3))  # legs that do not close: sign 0
    pT = np.ascontiguousarray(np.vstack([grid, far]).T)
    subsets = counterpart_subsets(model.m, model.n)
    lfni, _, rest, signs = lfni_signs_T(chain_plan(built), built.theta, pT, subsets)
    set_backend("numpy")
    try:
        reference = jacobian_signs_T(kinematic_state_T(built, pT)["J_b"], subsets)
        wmap = evaluate_workspace(built, problem.grid)
    finally:
        set_backend(None)
    G = problem.grid.size
    assert not rest[:G].any()
    keep = ~rest  # a pose the kernel leaves to the reference has placeholders (the array path then builds)
    assert bit_equal(signs[:, keep], reference[:, keep]) and {-1, 0, 1} <= set(np.unique(signs[:, keep]).tolist())
    assert bit_equal(lfni[:G], wmap.lfni.reshape(-1))


def _widened(model):
    """The model with its variables' bounds opened to +-(10 (|default| + |upper|) + 1), so that designs far off
    reach the build's geometric checks (the bounds would refuse them first)."""
    wide = lambda v: 10 * (abs(v["default"]) + abs(v["upper"])) + 1.0  # noqa: E731
    table = {n: {**v, "lower": -wide(v), "upper": wide(v)} for n, v in model.design["variables"].items()}
    return model.replace(design={**model.design, "variables": table})


@pytest.mark.parametrize("name", CHAIN_DESIGN_MODELS)
def test_the_array_path_gives_the_per_design_record_with_refused_designs(name):
    """Designs within the shipped bounds, beyond them (refused by the bounds), and of a widened table down to
    degenerate and mirrored geometry (refused by the build's geometric checks, or near them: the form's guard
    sends them to the build): the batched records equal the per-design ones bit for bit."""
    model = load_model(name)
    problem = design_problem(model)
    rng = np.random.default_rng(23)
    lo, hi, span = problem.lower, problem.upper, problem.upper - problem.lower
    X = np.vstack([lo + rng.random((12, lo.size)) * span, lo - span + rng.random((3, lo.size)) * 3 * span])
    assert _evaluator(f"a-{name}-True", problem, ("gfni", "reach")) is not None
    fast, slow = _records(model, X, True, f"a-{name}"), _records(model, X, False, f"a-{name}")
    _same_records(fast, slow)
    wide = _widened(model)
    W = problem.lambda0 * np.vstack([rng.uniform(-3, 5, (14, lo.size)), rng.uniform(1e-3, 0.3, (4, lo.size))])
    fast, slow = _records(wide, W, True, f"w-{name}"), _records(wide, W, False, f"w-{name}")
    _same_records(fast, slow)
    statuses = set(np.concatenate([fast["status"], _records(model, X, True, f"a-{name}")["status"]]).tolist())
    assert {OK, FAILED} <= statuses
    if name == "4-RRR":
        assert INFEASIBLE in statuses


def test_a_design_the_build_refuses_for_its_leg_fields_is_refused_with_the_builds_reason(tmp_path):
    """A variable that raises the PRS legs' spherical joints (in their hinge planes: the legs are still rail-link
    legs) without their platform points: away from its default the chains no longer reach the platform
    (toml_read.chain_leg's check), so the design is FAILED with the loader's words, never evaluated from its
    arrays; at the default it is evaluated."""
    from redkin.design.chain_form import ChainDesignForm

    model = load_model("3-PRS-UPS")
    variables = dict(model.design["variables"])
    variables["sphere_height"] = {"default": 1.0, "lower": 0.9, "upper": 1.1,
                                  "scale": [f"legs[{i}].joints[3].point[3]" for i in (1, 2, 3)]}
    odd = model.replace(design={**model.design, "variables": variables})
    problem = design_problem(odd)
    form = ChainDesignForm.of(problem.build)
    X = np.array([[1.0, 1.0, 1.0], [1.1, 0.9, 1.05], [0.8, 1.2, 1.0]])
    assert form.plan(X[0]) is not None and form.plan(X[1]) is None
    fast, slow = _records(odd, X, True, "sphere"), _records(odd, X, False, "sphere")
    _same_records(fast, slow)
    assert fast["status"].tolist() == [OK, FAILED, OK]
    assert "does not reach the platform" in fast["reason"][1]


def test_the_guard_sends_a_design_near_degenerate_geometry_to_the_build(monkeypatch):
    """With a guard no design meets (GUARD = 1: every det J_be(S) at least Hadamard's bound), every design takes
    the build, and the records stay those of the per-design path."""
    import redkin.design.chain_form as chain_form

    model = load_model("4-RRR")
    problem = design_problem(model)
    form = chain_form.ChainDesignForm.of(problem.build)
    assert form.plan(problem.lambda0) is not None
    monkeypatch.setattr(chain_form, "GUARD", 1.0)
    assert form.plan(problem.lambda0) is None


def test_the_guard_asks_every_counterparts_determinant_at_the_reference_off_its_bound(monkeypatch):
    """The guard at the reference configuration: min_S |det J_be(S)| / Hadamard's bound there, from the built
    model's reference kinematic state (numpy.linalg.det), is the margin that decides (the rail-link and
    constraint-rank margins of 3-PRS-UPS are larger): just below it the design has a plan, just above it none."""
    import redkin.design.chain_form as chain_form
    from redkin.analysis.indices import counterpart_subsets
    from redkin.analysis.kinematics import kinematic_state_T

    model = load_model("3-PRS-UPS")
    problem = design_problem(model)
    form = chain_form.ChainDesignForm.of(problem.build)
    x = problem.lower + 0.6 * (problem.upper - problem.lower)
    built = problem.build(x)
    J = kinematic_state_T(built, built.nominal_pose()[:, None])["J_b"][:, :, 0]
    M = J[np.asarray(counterpart_subsets(built.m, built.n))]
    rho = float(np.min(np.abs(np.linalg.det(M)) / np.prod(np.linalg.norm(M, axis=2), axis=1)))
    assert 1e-3 < rho < 0.1
    monkeypatch.setattr(chain_form, "GUARD", 0.99 * rho)
    assert form.plan(x) is not None
    monkeypatch.setattr(chain_form, "GUARD", 1.01 * rho)
    assert form.plan(x) is None


def test_a_design_with_a_pose_the_kernel_leaves_to_the_reference_takes_the_build():
    """A pose whose 3-PRS Newton does not settle (the kernel's ``rest``: its outputs placeholders) makes the
    array path give the design back to the build (found among poses far out of the box)."""
    from redkin.design.chain_form import lfni_signs_T
    from redkin.design.evaluators import ChainBatchEvaluator

    model = load_model("3-PRS-UPS")
    problem = design_problem(model)
    ev = ChainBatchEvaluator.of(problem)
    grid = problem.grid.points().reshape(-1, 3)
    far = 0.5 * (grid.max(axis=0) + grid.min(axis=0)) + 4.0 * (grid.max(axis=0) - grid.min(axis=0)) * \
        np.random.default_rng(3).uniform(-1, 1, (600, 3))
    rest = lfni_signs_T(ev.form.plan(problem.lambda0), model.theta, far.T, ev.subsets)[2]
    assert rest.any()
    assert ev.design(problem.lambda0) is not None
    ev.pT = np.ascontiguousarray(np.vstack([grid, far[rest][:1]]).T)
    assert ev.design(problem.lambda0) is None


@pytest.mark.parametrize("name", CHAIN_DESIGN_MODELS)
def test_a_batch_of_designs_is_each_design_alone(name):
    """plans(X) is plan(x) of each design, the guards over designs at once (designs of a widened table, some
    refused), and the kernel pass of a batch of plans (a design per task, two threads) gives each design's
    outputs of a pass of that plan alone, bit for bit, at the grid and at poses where legs do not close."""
    from redkin.analysis.indices import counterpart_subsets
    from redkin.design.chain_form import ChainDesignForm, lfni_signs_T, lfni_signs_designs_T
    from redkin.kernels import set_threads

    model = _widened(load_model(name))
    problem = design_problem(model)
    form = ChainDesignForm.of(problem.build)
    rng = np.random.default_rng(5)
    X = problem.lambda0 * np.vstack([rng.uniform(0.6, 1.4, (14, problem.lambda0.size)), rng.uniform(-3, 5, (8, problem.lambda0.size)),
                                    rng.uniform(1e-3, 0.3, (4, problem.lambda0.size)), np.full((2, problem.lambda0.size), 1e-7)])
    plans = form.plans(X)
    alone = [form.plan(x) for x in X]
    assert [p is None for p in plans] == [p is None for p in alone] and 0 < sum(p is None for p in plans) < len(X) - 4
    for p, q in zip(plans, alone):
        assert p is None or all(bit_equal(p[k], q[k]) if not isinstance(p[k], tuple) else
                                all(bit_equal(a, b) for a, b in zip(p[k], q[k])) for k in p)
    kept = [p for p in plans if p is not None]
    grid = problem.grid.points().reshape(-1, 3)
    far = grid.mean(axis=0) + 3.0 * (grid.max(axis=0) - grid.min(axis=0)) * rng.uniform(-1, 1, (3000, 3))
    pT = np.ascontiguousarray(np.vstack([grid, far]).T)  # D N >= PARALLEL_MIN_POSES: two threads
    subsets = counterpart_subsets(model.m, model.n)
    set_threads(2)
    try:
        batch = lfni_signs_designs_T(kept, model.theta, pT, subsets)
    finally:
        set_threads(None)
    for d, plan in enumerate(kept):
        for got, want in zip(batch, lfni_signs_T(plan, model.theta, pT, subsets)):
            assert bit_equal(got[d], want)
    assert len({batch[0][d].tobytes() for d in range(len(kept))}) == len(kept)  # the designs differ
