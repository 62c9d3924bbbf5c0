"""Issue 20: tests for the survivors of a blind mutation sample (benchmarks/mutation.py, seed 1798080300).

Each test names the line it guards; the expected values come from an independent computation (leg
lengths of a known pose, the sampler's own designs) or from the documented contract.
"""

from __future__ import annotations

import numpy as np
import pytest

from conftest import on_backend


# ---------------------------------------------------------------- kernels/fk_zbg.py: newton_zbg3's base points


def _zbg_frame(z, beta, gamma):
    """r = Rx(beta) (0, 0, z) and R = Rx(beta) Ry(gamma) of z-beta-gamma (Eqs. 5, 6), written anew."""
    cb, sb, cg, sg = np.cos(beta), np.sin(beta), np.cos(gamma), np.sin(gamma)
    Rx = np.array([[1.0, 0.0, 0.0], [0.0, cb, -sb], [0.0, sb, cb]])
    Ry = np.array([[cg, 0.0, sg], [0.0, 1.0, 0.0], [-sg, 0.0, cg]])
    return Rx @ np.array([0.0, 0.0, z]), Rx @ Ry


def test_scalar_zbg_newton_uses_every_base_point_coordinate():
    """The scalar Newton of the paper family (kernels.fk_zbg.newton_zbg3) on B's legs with the base points
    moved off their plane, each leg by another height (B_2z = 0.03 m, B_3z = -0.02 m: a swapped base-point
    entry changes leg 2): from a start near a known pose, it must return that pose, whose leg lengths
    |r + R A_i - B_i| are computed here from Eqs. (5)-(7) written anew; so must the lockstep Newton."""
    import redkin
    from redkin.core.linalg import SINGULAR_RTOL
    from redkin.kernels import fk, fk_zbg
    from redkin.kernels.backend import readonly
    from redkin.kernels.fk_newton import CONVERGED

    model = redkin.load_model("B")
    A, Bp = (np.array(x[1:], float) for x in (model.platform_points, model.base_points))
    Bp[:, 2] += [0.01, 0.03, -0.02]
    Bp[:, 0] += [0.02, -0.01, 0.015]
    pose = np.array([0.62, 0.08, -0.05])
    r, R = _zbg_frame(*pose)
    t = np.linalg.norm(r + A @ R.T - Bp, axis=1)
    start = pose + [0.01, -0.02, 0.015]
    st, it, res, *p = fk_zbg.newton_zbg3(*readonly(A, Bp), t[0], t[1], t[2], *start, 1e-12, 30, 1e3, False,
                                         SINGULAR_RTOL, np.int64(0))
    assert st == CONVERGED and res <= 1e-12
    np.testing.assert_allclose(p, pose, rtol=0, atol=1e-9)
    # the lockstep Newton (fk_zbg._zbg3_lockstep, the same base-point line) through the batched FK entry point
    zeros = np.zeros((3, 3), bool)
    P = np.array([start, start])
    status, _, _ = fk.newton_distance(*readonly(np.int64(0), A, Bp, zeros, zeros, np.array([t, t])), P, 1e-12, 30, False,
                                      1.0, False, 1e3, *readonly(np.zeros(2, bool)), SINGULAR_RTOL)
    assert (status == CONVERGED).all()
    np.testing.assert_allclose(P, [pose, pose], rtol=0, atol=1e-9)


# ---------------------------------------------------------------- kernels/motion.py: the 3-PRS specialisation


def test_the_3prs_motion_takes_the_scalar_kernel_and_another_order_the_array_kernel(monkeypatch):
    """rail_link_motion takes the scalar 3-PRS kernel (rail_link_motion_prs3) exactly for p = (z, alpha, beta)
    with (x, y, gamma) dependent, the array kernel (rail_link_motion_array) otherwise; both equal the NumPy
    path. The dispatcher is Python, so its two compiled entry points can be spied on."""
    import redkin
    from redkin.chains.motion import DerivedMotion
    from redkin.kernels import motion as km

    calls = []

    def spy(name, real):
        def call(*args):
            calls.append(name)
            return real(*args)
        return call

    monkeypatch.setattr(km, "rail_link_motion_prs3", spy("prs3", km.rail_link_motion_prs3))
    monkeypatch.setattr(km, "rail_link_motion_array", spy("array", km.rail_link_motion_array))
    mo = redkin.load_model("3-PRS").parameterisation.motion
    other = DerivedMotion(mo.description, ("beta", "z", "alpha"), mo.chains, mo.reference)
    P = np.random.default_rng(6).uniform([0.4, -0.3, -0.3], [0.55, 0.3, 0.3], (40, 3))
    for motion, p, want in ((mo, P, "prs3"), (other, P[:, [2, 0, 1]], "array")):
        assert motion.fast and list(motion.index_dependent) == [0, 1, 5]
        calls.clear()
        got = on_backend("numba", lambda: motion.solve_T(p.T))
        assert calls == [want]
        ref = on_backend("numpy", lambda: motion.solve_T(p.T))
        assert (ref.status == 0).all()
        for f in ("x", "r", "R", "J_r", "J_w", "status", "iterations", "residual"):
            np.testing.assert_array_equal(getattr(got, f), getattr(ref, f), err_msg=f)


# ---------------------------------------------------------------- explore/store.py: the lock's attempts


def test_a_lock_that_is_never_free_is_given_up_after_50_attempts(tmp_path, monkeypatch):
    """acquire_lock tries at most 50 times (its docstring) when every exclusive create fails and the lock
    is gone again before it can be read (released meanwhile), then StoreError saying it could not."""
    from redkin.explore import store as st

    tries = []

    def busy(path):
        tries.append(path)
        raise FileExistsError(path)

    def gone(lock):
        raise FileNotFoundError(lock)

    monkeypatch.setattr(st, "_write_lock", busy)
    monkeypatch.setattr(st, "_read_lock", gone)
    with pytest.raises(st.StoreError, match="could not take the lock"):
        st.acquire_lock(tmp_path)
    assert len(tries) == 50


# ---------------------------------------------------------------- explore/sweep.py: restoring missing design chunks


def test_missing_design_chunks_after_the_first_are_written_again_from_the_designs(tmp_path):
    """Chunks x/c/1/0 and x/c/2/0 (designs 3-6 of 6, batch 2) deleted: _restore_designs writes each again
    from the settings' designs X, so the store's x is X again, every batch, and both batches pending."""
    pytest.importorskip("zarr")
    from redkin.explore import store as st
    from redkin.explore import sweep
    from redkin.explore.objectives import PENDING

    path = tmp_path / "r.zarr"
    X = np.arange(12.0).reshape(6, 2) + 1.0
    st.release_lock(st.create_store(path, {"a": 1}, X, 2, ["gfni"], 3))
    for b in (1, 2):
        (path / "x" / "c" / str(b) / "0").unlink()
    group = st.open_store(path, mode="r+")
    sweep._restore_designs(group, path, X, 2)
    again = st.open_store(path)
    np.testing.assert_array_equal(again["x"][:], X)
    assert (again["status"][2:] == PENDING).all()


# ---------------------------------------------------------------- design/evaluators.py: designs on a bound


def test_designs_on_their_bounds_go_the_batched_way_with_the_per_design_values(B, monkeypatch):
    """A design exactly on its lower (or upper) bound is inside the design table's bounds: the batched
    evaluator takes it (usable_rows), and its values are those of the per-design path."""
    from redkin.design import design_problem
    from redkin.explore import objectives

    problem = design_problem(B)
    names = objectives.value_names(("gfni",), problem.constraints)
    X = np.array([problem.lower, problem.upper])
    fast = on_backend("numba", lambda: objectives._evaluator("t-bounds", problem, tuple(names)))
    assert fast is not None
    assert fast.usable_rows(X).tolist() == [True, True]
    batched = on_backend("numba", lambda: objectives.evaluate_batch("t-bounds", B, X, ("gfni",), names))
    single = on_backend("numba", lambda: objectives.evaluate_batch("t-bounds", B, X, ("gfni",), names, batched=False))
    np.testing.assert_array_equal(batched["values"], single["values"])
    assert batched["status"].tolist() == single["status"].tolist()


# ---------------------------------------------------------------- explore/samplers.py: at most 10**8 designs


def test_at_most_1e8_designs_checked_before_any_design_is_drawn(B):
    """The sweep's bound (the CLI's --designs N, at most 10**8): 10**8 designs pass the count and reach the
    memory check, 10**8 + 1 are refused naming 'designs' before it; a grid of 101 x 100 x 100 x 100
    designs is refused, 100**4 accepted (grid_counts allocates nothing)."""
    from redkin.design import design_problem
    from redkin.errors import InputError
    from redkin.explore import samplers, sweep

    problem = design_problem(B)

    class Checked(Exception):
        pass

    def check(D):
        raise Checked(D)  # stop before any design is drawn

    with pytest.raises(Checked) as ok:
        sweep._designs(problem, 10**8, None, "sobol", 0, check)
    assert ok.value.args == (10**8,)
    with pytest.raises(InputError, match="designs"):
        sweep._designs(problem, 10**8 + 1, None, "sobol", 0, check)
    assert samplers.grid_counts("100", problem.names) == (100,) * 4
    with pytest.raises(InputError, match="grid: 101 x 100 x 100 x 100"):
        samplers.grid_counts("101,100,100,100", problem.names)


# ---------------------------------------------------------------- design/problem.py: a refused design vs the memory bound


def test_a_memory_limit_stops_the_evaluation_and_a_refused_geometry_is_reported(B, monkeypatch):
    """ModelDesignProblem.evaluate: a ResourceLimitError (the memory bound: no design could be evaluated)
    propagates; any other InputError (this design's geometry refused) is the design's report
    {"refused": message} with no map."""
    import redkin.analysis.workspace as workspace
    from redkin.design import design_problem
    from redkin.errors import InputError, ResourceLimitError

    problem = design_problem(B)
    x = problem.lambda0

    def raising(exc):
        def evaluate_workspace(*args, **kwargs):
            raise exc
        return evaluate_workspace

    monkeypatch.setattr(workspace, "evaluate_workspace", raising(ResourceLimitError("memory: 9 GiB needed")))
    with pytest.raises(ResourceLimitError, match="9 GiB"):
        problem.evaluate(x)
    monkeypatch.setattr(workspace, "evaluate_workspace", raising(InputError("legs: crossing")))
    assert problem.evaluate(x) == (None, {"refused": "legs: crossing"})
