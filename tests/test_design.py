"""GFNI-based optimum design (Eq. 30)."""

import numpy as np
import pytest

from redkin.design import LAMBDA0, LAMBDA_PAPER, DesignProblem, optimize_design
from redkin.cases.paper import from_design_vector
from redkin.analysis.workspace import gfni


@pytest.fixture(scope="module")
def problem():
    return DesignProblem()


def test_batched_design_gfni_equals_model_by_model(problem, rng):
    lams = problem.lower + rng.uniform(size=(6, 4)) * (problem.upper - problem.lower)
    lams = np.vstack((lams, LAMBDA0, LAMBDA_PAPER))
    batched = problem.gfni_values(lams)
    for lam, value in zip(lams, batched):
        assert gfni(from_design_vector(lam))[0].value == value


def test_local_and_global_reach_the_papers_design(problem):
    target = problem.gfni_values(LAMBDA_PAPER[None])[0]
    local = optimize_design(problem, "local")
    assert local.gfni <= target + 1e-12
    assert local.evaluations == local.history[-1, 0]
    assert np.all(np.diff(local.history[:, 1]) <= 0)  # best-so-far never increases
    glob = optimize_design(problem, "global", seed=3, maxiter=60)
    assert glob.gfni <= target + 1e-12
    assert np.all((glob.lam >= problem.lower) & (glob.lam <= problem.upper))


def test_infeasible_design_is_inf_and_the_optimiser_says_so():
    """A stroke no leg can meet makes every sample unreachable: GFNI = +inf as data; the local
    method refuses the infeasible start (naming it), the global one finds nothing feasible
    and says so (issue #9 item 11), instead of 'optimising' a plateau."""
    from redkin.errors import InputError, NoUsableDataError

    problem = DesignProblem(stroke=(0.01, 0.02))
    assert np.isinf(problem.gfni_values(LAMBDA0[None])[0])
    with pytest.raises(InputError, match="^start: GFNI is \\+inf"):
        optimize_design(problem, "local", maxiter=30)
    with pytest.raises(NoUsableDataError, match="no feasible design"):
        optimize_design(problem, "global", maxiter=2)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(lower=[1, 1, 1, 1], upper=[0.5, 2, 2, 2]), "lower > upper"),
        (dict(lambda0=[0.6, 0.4, 1.2, 9.0], lower=[0.3] * 4, upper=[2.0] * 4), "outside the bounds"),
        (dict(window=[0.1, 0.1, 0.9]), "larger than the box"),
    ],
)
def test_bad_problem(kwargs, match):
    with pytest.raises(ValueError, match=match):
        DesignProblem(**kwargs)


def test_unknown_method(problem):
    with pytest.raises(ValueError, match="method"):
        optimize_design(problem, "newton")
