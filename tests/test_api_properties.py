"""Property-based tests of the public solver API (issue #9): hypothesis draws poses, leg
orders, perturbations and garbage; the properties are checked against independent facts
(the pose that produced the lengths, the lengths recomputed at the returned pose, the
least-squares gradient), never against another run of the code under test.

Derandomized with modest ``max_examples``, so CI is deterministic and fast.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from redkin import (
    classical_indices,
    forward_kinematics,
    inverse_kinematics,
    kinematic_state,
    lfni,
    load_model,
    local_indices,
    mobility,
    tcp_jacobian,
    tcp_position,
)
from redkin.validate import legs_subset
from redkin.analysis.forward import FK_STATUS

MODELS = {name: load_model(name) for name in ("A", "B", "hexa8")}
SETTINGS = dict(derandomize=True, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def _box(model):
    """The paper's V_work window where the model file names one (A, B), else the workspace box."""
    if "paper" in model.windows:
        lo, hi = model.windows["paper"]
        return np.asarray(lo, float), np.asarray(hi, float)
    return model.workspace.lower, model.workspace.upper


def _regular_at_nominal(model):
    """Counterparts whose J_be is regular at the nominal pose (Newton can start there)."""
    li = local_indices(model, model.nominal_pose())
    return [S for S, E in zip(li.subsets, li.E) if np.isfinite(E)]


REGULAR = {name: _regular_at_nominal(model) for name, model in MODELS.items()}


@st.composite
def pose_in_box(draw, model):
    lo, hi = _box(model)
    u = draw(st.lists(st.floats(0.0, 1.0), min_size=model.n, max_size=model.n))
    return lo + np.asarray(u) * (hi - lo)


@st.composite
def model_pose_and_counterpart_order(draw):
    name = draw(st.sampled_from(sorted(MODELS)))
    model = MODELS[name]
    p = draw(pose_in_box(model))
    subset = draw(st.sampled_from(REGULAR[name]))
    order = tuple(draw(st.permutations(subset)))
    return name, p, order


@settings(max_examples=60, **SETTINGS)
@given(model_pose_and_counterpart_order())
def test_fk_with_legs_in_any_order_returns_the_pose_that_produced_the_lengths(case):
    name, p, order = case
    model = MODELS[name]
    q = inverse_kinematics(model, p)[0][list(order)]
    sol = forward_kinematics(model, q, legs=order)  # starts at the nominal pose
    assert sol.legs == order
    # converged means the lengths are met, whatever the assembly mode found
    back = inverse_kinematics(model, sol.p)[0][list(order)]
    assert bool(sol.success) == (np.max(np.abs(back - q)) <= 1e-12)
    E = local_indices(model, p, subsets=[tuple(sorted(order))]).E[0]
    if E < 1e3:  # a well-conditioned counterpart inside the window: Newton finds this pose
        assert sol.success, (sol.reason, sol.residual)
        np.testing.assert_allclose(sol.p, p, atol=1e-9)


@settings(max_examples=40, **SETTINGS)
@given(st.sampled_from(sorted(MODELS)), st.data())
def test_least_squares_over_all_legs_in_any_order(name, data):
    """Consistent lengths converge (to the pose); one leg off by 1 mm .. 5 cm is 'unreachable',
    with the residual at the returned pose and a vanishing least-squares gradient."""
    model = MODELS[name]
    p = data.draw(pose_in_box(model))
    order = tuple(data.draw(st.permutations(range(model.m))))
    q = inverse_kinematics(model, p)[0][list(order)]
    sol = forward_kinematics(model, q, legs=order)
    assert sol.success and sol.residual <= 1e-12
    np.testing.assert_allclose(sol.p, p, atol=1e-9)

    j = data.draw(st.integers(0, model.m - 1))
    delta = data.draw(st.floats(1e-3, 5e-2)) * data.draw(st.sampled_from([-1.0, 1.0]))
    q_bad = q.copy()
    q_bad[j] += delta
    bad = forward_kinematics(model, q_bad, legs=order, start=p)
    assert not bad.success
    assert bad.reason == "unreachable", (bad.reason, bad.iterations)
    state = kinematic_state(model, bad.p)
    res = state.q[list(order)] - q_bad
    assert float(bad.residual) == pytest.approx(np.max(np.abs(res)), rel=1e-12)
    assert bad.residual > 1e-12
    grad = state.J_b[list(order)].T @ res
    assert np.max(np.abs(grad)) < 1e-9


@settings(max_examples=60, **SETTINGS)
@given(
    st.sampled_from(["A", "hexa8"]),
    st.lists(st.floats(0.05, 3.0), min_size=8, max_size=8),
    st.booleans(),
)
def test_every_status_means_what_it_says(name, lengths, square):
    """Random, mostly impossible lengths: whatever the status, success == converged ==
    'lengths met' by an independent recomputation, and the residual is the true one."""
    model = MODELS[name]
    legs = tuple(range(model.n)) if square else None
    k = model.n if square else model.m
    q = np.asarray(lengths[:k])
    sol = forward_kinematics(model, q, legs=legs)
    assert sol.reason in FK_STATUS
    assert bool(sol.success) == (sol.reason == "converged")
    if np.all(np.isfinite(sol.p)):
        back = inverse_kinematics(model, sol.p)[0][list(sol.legs)]
        true = np.max(np.abs(back - q))
        assert float(sol.residual) == pytest.approx(true, rel=1e-9, abs=1e-15)
        assert bool(sol.success) == (true <= 1e-12)
    assert 0 <= sol.iterations <= 30


@settings(max_examples=80, **SETTINGS)
@given(st.lists(st.one_of(st.integers(-3, 9), st.booleans(), st.floats(-2, 9), st.text(max_size=2)), max_size=6))
def test_legs_subset_returns_the_callers_order_or_names_the_field(legs):
    m = 4
    valid = (
        all(isinstance(i, int) and not isinstance(i, bool) for i in legs)
        and all(0 <= i < m for i in legs)
        and len(set(legs)) == len(legs)
    )
    if valid:
        assert legs_subset(legs, m) == tuple(legs)
    else:
        with pytest.raises(ValueError) as e:
            legs_subset(legs, m)
        message = str(e.value)
        assert message.startswith("legs: ") and "\n" not in message
        # the API's own terms: the expected form, 0-based (issue #20)
        assert message.startswith("legs: expected distinct 0-based leg indices in 0..3")


GARBAGE = st.one_of(
    st.none(),
    st.booleans(),
    st.text(max_size=8),
    st.floats(allow_nan=True, allow_infinity=True),
    st.complex_numbers(max_magnitude=10),
    st.lists(st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.none(), st.booleans(), st.text(max_size=2)),
             max_size=7),
    st.lists(st.lists(st.floats(-2, 2), max_size=4), max_size=3),
    st.lists(st.integers(-(10**400), 10**400), min_size=3, max_size=3),  # beyond the float range
    st.dictionaries(st.text(max_size=2), st.floats(), max_size=2),
)
API = {
    "kinematic_state": kinematic_state,
    "inverse_kinematics": inverse_kinematics,
    "tcp_position": tcp_position,
    "tcp_jacobian": tcp_jacobian,
    "local_indices": local_indices,
    "lfni": lfni,
    "classical_indices": classical_indices,
    "mobility": mobility,
}


@settings(max_examples=150, **SETTINGS)
@given(st.sampled_from(sorted(API)), GARBAGE)
def test_garbage_poses_raise_only_value_or_type_errors_naming_the_field(fn, garbage):
    model = MODELS["A"]
    try:
        API[fn](model, garbage)
    except (ValueError, TypeError) as e:
        message = str(e)
        assert message.startswith("pose: ") and "\n" not in message, message
        assert not isinstance(e, (IndexError, KeyError, np.linalg.LinAlgError))
    else:  # accepted only when it really is a batch of finite poses (or None for mobility's default)
        if not (fn == "mobility" and garbage is None):
            arr = np.asarray(garbage, dtype=float)
            assert arr.shape[-1:] == (3,) and np.isfinite(arr).all()


@settings(max_examples=120, **SETTINGS)
@given(
    GARBAGE,
    st.one_of(st.none(), GARBAGE),
    st.one_of(st.none(), GARBAGE),
    st.one_of(st.just(1e-12), GARBAGE),
    st.one_of(st.just(30), st.integers(-5, 5), GARBAGE),
)
def test_garbage_fk_arguments_raise_only_value_or_type_errors_naming_the_field(q, legs, start, tol, max_iter):
    model = MODELS["A"]
    try:
        sol = forward_kinematics(model, q, legs=legs, start=start, tol=tol, max_iter=max_iter)
    except (ValueError, TypeError) as e:
        message = str(e)
        assert "\n" not in message
        assert message.split(":")[0] in ("q", "legs", "start", "tol", "max_iter"), message
    else:
        assert np.all(np.isin(sol.status, range(len(FK_STATUS))))
