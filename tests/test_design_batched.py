"""The optimiser's design values from the batched evaluator (issue 23: design evaluation without a rebuild).

``ModelDesignProblem.gfni_values`` takes the LFNI maps of the designs the batched evaluator serves
(:mod:`redkin.design.evaluators`: distance legs by their joint centres, chain models by their kernel arrays),
then the [design.constraints] on the map and worst-best; the reference is the per-design path it replaced:
each design built, ``evaluate_workspace``, the constraint report and ``worst_best`` (``_evaluate``). The
values must agree bit for bit, +inf included, with constraints that refuse some of the designs.
"""

import dataclasses

import numpy as np
import pytest

from redkin.analysis.workspace import worst_best
from redkin.design import design_problem
from redkin.design.evaluators import BatchEvaluator, ChainBatchEvaluator
from redkin.io import load_model

SERVED = {"B": BatchEvaluator, "3-PRS-UPS": ChainBatchEvaluator, "4-RRR": ChainBatchEvaluator}


def _reference(problem, X):
    out = []
    for x in X:
        lfni, _, straddle = problem._evaluate(x)
        out.append(np.inf if lfni is None else worst_best(lfni, problem.grid, problem.window_samples, straddle).value)
    return np.array(out)


def _designs(problem, count=24, seed=4):
    rng = np.random.default_rng(seed)
    span = problem.upper - problem.lower
    return np.clip(problem.lower - 0.3 * span + 1.6 * span * rng.random((count, span.size)), problem.lower, problem.upper)


def _with_constraints(model, constraints):
    return model.replace(design={**model.design, "constraints": constraints})


@pytest.mark.parametrize("name", sorted(SERVED))
def test_batched_gfni_values_are_the_built_designs(name):
    base = load_model(name)
    X = _designs(design_problem(base))
    reach = []  # each design's reachable fraction and largest LFNI, to set constraints that split the designs
    for x in X:
        lfni, report, _ = design_problem(_with_constraints(base, {}))._evaluate(x)
        finite = lfni[np.isfinite(lfni)]
        reach.append((report["reachable"], finite.max() if finite.size else np.inf))
    reach = np.array(reach)
    # each bound one design's own value (the middle one): that design sits on it, and on it is feasible
    on = lambda v: float(np.sort(v)[len(v) // 2])  # noqa: E731
    variants = [base.design.get("constraints", {}), {"min_reachable": on(reach[:, 0])}, {"max_lfni": on(reach[:, 1])}]
    refused_by_a_constraint = 0
    for constraints in variants:
        problem = design_problem(_with_constraints(base, constraints))
        assert type(problem._batch_evaluator) is SERVED[name]
        got, want = problem.gfni_values(X), _reference(problem, X)
        np.testing.assert_array_equal(got, want, err_msg=str(constraints))
        assert np.isfinite(want).any()
        if constraints and constraints != variants[0]:
            refused_by_a_constraint += int(np.isinf(want).sum())
            (key, bound), = constraints.items()
            sits = reach[:, 0 if key == "min_reachable" else 1] == bound
            assert sits.any() and np.isfinite(got[sits]).all(), (key, bound)
    assert refused_by_a_constraint >= len(X) // 3  # the constraints bite: both branches of the map's checks ran


def test_a_travel_constraint_keeps_the_per_design_path():
    """max_travel needs the actuators' values over the reachable poses, which an LFNI map does not carry."""
    problem = design_problem(_with_constraints(load_model("B"), {"max_travel": 0.2}))
    assert problem._batch_evaluator is None
    X = _designs(problem, 4)
    np.testing.assert_array_equal(problem.gfni_values(X), _reference(problem, X))


def test_designs_the_evaluator_declines_are_built_one_by_one(monkeypatch):
    """A design whose arrays the chain form cannot vouch for (its plan None: near a degenerate geometry) goes the
    built path, in the same call as the served ones: here every other design is declined."""
    problem = design_problem(load_model("3-PRS-UPS"))
    X = _designs(problem, 6)
    form = problem._batch_evaluator.form
    plans, calls = form.plans, []

    def every_other(X):
        calls.extend(X)
        return [None if d % 2 else plan for d, plan in enumerate(plans(X))]

    monkeypatch.setattr(form, "plans", every_other)
    got = problem.gfni_values(X)
    assert len(calls) == len(X) and np.isfinite(got).all()
    np.testing.assert_array_equal(got, _reference(problem, X))


# ---------------------------------------------------------------- gaps of the blind sample seed 1798158333


def test_the_lambda_problem_refuses_a_limit_below_one_design_and_takes_one_above():
    """DesignProblem checks the memory of one design on its grid before any allocation: a limit between what
    one and two designs need is enough, one below one design's is refused (problem.py: design_bytes(1, G) ->
    (2, G) survived; two designs need only ~5 % more, the kernel's scratch and overhead being shared)."""
    from redkin.design import DesignProblem, design_bytes
    from redkin.errors import ResourceLimitError

    G = DesignProblem().grid.size
    one, two = design_bytes(1, G), design_bytes(2, G)
    assert two > one
    DesignProblem(max_memory=int(0.5 * (one + two)))
    with pytest.raises(ResourceLimitError):
        DesignProblem(max_memory=int(0.99 * one))


def test_a_design_with_no_reachable_pose_has_no_travel_to_violate():
    """A design whose grid holds no reachable pose travels 0 (problem.py: the 0.0 of an empty q survived as 1.0):
    its infeasibility is the unreachable grid, not the max_travel constraint."""
    B = load_model("B")
    ws = B.workspace
    far = dataclasses.replace(ws, lower=tuple(np.asarray(ws.lower) + [5.0, 0, 0]), upper=tuple(np.asarray(ws.upper) + [5.0, 0, 0]))
    problem = design_problem(_with_constraints(B, {"max_travel": 0.5}).replace(workspace=far, windows={}))
    _, report = problem.evaluate(problem.lambda0)
    assert report["reachable"] == 0.0 and report["travel"] == 0.0 and report["feasible"]
    assert problem.infeasibility(problem.lambda0).startswith("every window of the grid holds an unreachable sample")
