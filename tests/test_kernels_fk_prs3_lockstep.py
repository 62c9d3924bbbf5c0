"""FK of 3-PRS-UPS by the lockstep kernel (kernels.motion.newton_prs3: blocks of PRS3_LANES solves, each stage one
loop over the lanes) against the NumPy reference path, bit for bit, on batches whose every block mixes the
hard cases: lengths out of reach, NaN and infinite lengths, a UPS length <= 0, lengths at the strokes' ends,
starts far off the workspace (diverged, halved steps, the motion's Newton not settling: the pose handed back
to the NumPy path), J_b singular at some iterates (a raised singularity threshold, in both paths), and the
well-posed poses beside them: every counterpart, 1 and 2 threads, a partial last block.

The reference is the NumPy path's forward._newton_T (general_state_T per pass, batched), an independent
implementation of the same Newton; a converged pose is also held against the model's inverse kinematics.
"""

from __future__ import annotations

import numpy as np
import pytest

import redkin
import redkin.core.linalg as linalg
import redkin.kernels.motion as km
from bitwise import bit_equal
from redkin.analysis import forward
from redkin.analysis.forward import FK_STATUS
from redkin.analysis.kinematics import inverse_kinematics
from redkin.kernels import set_backend, set_threads


@pytest.fixture(autouse=True)
def _defaults_after():
    yield
    set_backend(None)
    set_threads(None)


@pytest.fixture(scope="module")
def model():
    return redkin.load_model("3-PRS-UPS")


def hard_batch(m, legs, N, seed):
    """(q (N, 3) [m] the lengths of ``legs``, start (N, 3)), the rows shuffled so that each block of lanes mixes
    them: lengths of poses in the box within +-1e-4 m (most), far out of reach (x 1.3-2), NaN, +inf, a UPS length
    <= 0, a length at an end of its stroke, starts 0.5-3 rad and 0.3 m off the pose (some diverge, halve their
    steps or leave the motion's Newton unsettled)."""
    rng = np.random.default_rng(seed)
    P = rng.uniform(m.workspace.lower, m.workspace.upper, (N, 3))
    q = inverse_kinematics(m, P)[0][:, list(legs)] + rng.uniform(-1e-4, 1e-4, (N, 3))
    start = P + rng.uniform(-0.01, 0.01, (N, 3))
    kind = rng.integers(0, 10, N)
    col = rng.integers(0, 3, N)
    rows = np.arange(N)
    far = kind == 1
    q[far] *= rng.uniform(1.3, 2.0, (far.sum(), 3))
    q[rows[kind == 2], col[kind == 2]] = np.nan
    q[rows[kind == 3], col[kind == 3]] = np.inf
    if 3 in legs:  # the UPS leg's length <= 0: never met
        q[kind == 4, legs.index(3)] = -rng.uniform(0.0, 0.1, (kind == 4).sum())
    strokes = np.asarray(m.strokes)[list(legs)]  # (3, 2) [m]
    end = kind == 5
    q[rows[end], col[end]] = strokes[col[end], rng.integers(0, 2, end.sum())]
    wild = kind >= 8
    start[wild] = P[wild] + rng.uniform([-0.3, -3.0, -3.0], [0.3, 3.0, 3.0], (wild.sum(), 3))
    return q, start


def solve(m, q, start, legs, backend, threads=None, max_iter=30):
    """forward._newton_T (forward_kinematics' solve, which refuses non-finite lengths before it) on ``backend``:
    {"p": (N, 3), "status", "iterations", "residual": (N,)}."""
    set_backend(backend)
    set_threads(threads)
    p = np.array(start.T)
    with np.errstate(all="ignore"):
        status, iterations, residual = forward._newton_T(m, np.array(q.T), legs, p, 1e-12, max_iter)
    return {"p": p.T, "status": status, "iterations": iterations, "residual": residual}


def assert_bit_equal(a, b):
    for field in ("status", "iterations", "p", "residual"):
        assert bit_equal(a[field], b[field]), field


def reasons(out):
    return {FK_STATUS[s] for s in out["status"].tolist()}


@pytest.mark.parametrize("legs", [(1, 2, 3), (0, 2, 3), (0, 1, 3), (0, 1, 2)])
def test_lockstep_fk_equals_the_numpy_path_on_mixed_blocks(model, legs, monkeypatch):
    """Every counterpart, 3 blocks and a partial one, each block mixing converged, diverged, unreachable,
    non-finite and capped solves with iteration counts from 0 to the cap and poses handed back: status,
    iterations, pose and residual bit for bit; a converged pose reproduces the lengths."""
    N = 3 * km.PRS3_LANES + 17
    q, start = hard_batch(model, legs, N, seed=sum(legs))
    handed, kernel = [], km.newton_prs3

    def spy(*args):
        out = kernel(*args)
        handed.append(out[3].copy())
        return out

    monkeypatch.setattr(km, "newton_prs3", spy)
    ref = solve(model, q, start, legs, "numpy")
    got = solve(model, q, start, legs, "numba")
    assert handed, "the compiled kernel did not run"
    assert_bit_equal(ref, got)
    seen = reasons(got)
    assert {"converged", "diverged", "non_finite"} <= seen and ("unreachable" in seen or 3 not in legs)
    for b in range(3):  # each full block mixes statuses and iteration counts
        block = slice(b * km.PRS3_LANES, (b + 1) * km.PRS3_LANES)
        assert len(set(got["status"][block].tolist())) >= 3 and len(set(got["iterations"][block].tolist())) >= 3
    done = got["status"] == FK_STATUS.index("converged")
    np.testing.assert_allclose(inverse_kinematics(model, got["p"][done])[0][:, list(legs)], q[done], rtol=0, atol=1e-9)
    assert 0 < handed[0].sum() < N // 4  # the kernel solves most poses itself and hands some back


def test_lockstep_fk_singular_iterates_and_the_cap_equal_the_numpy_path(model, monkeypatch):
    """A singularity threshold raised to 1e-2 (both paths) makes J_b singular at some iterates and the motion's
    Newton hand poses back; with 4 iterations many solves stop at the cap: bit for bit, statuses singular
    and max_iterations among them."""
    monkeypatch.setattr(linalg, "SINGULAR_RTOL", 1e-2)
    monkeypatch.setattr(linalg.inverse_or_singular_T, "__defaults__", (1e-2,))
    legs = (1, 2, 3)
    q, start = hard_batch(model, legs, 2 * km.PRS3_LANES + 5, seed=11)
    ref = solve(model, q, start, legs, "numpy", max_iter=4)
    got = solve(model, q, start, legs, "numba", max_iter=4)
    assert_bit_equal(ref, got)
    assert {"singular", "max_iterations", "converged"} <= reasons(got)


def test_lockstep_fk_one_thread_two_threads_and_the_numpy_path_agree(model):
    """A batch above kernels.fk.PARALLEL_MIN (a two-thread call): one thread, two threads and the NumPy path
    bit for bit."""
    from redkin.kernels.fk import PARALLEL_MIN

    legs = (0, 1, 3)
    N = PARALLEL_MIN + 3 * km.PRS3_LANES + 9
    q, start = hard_batch(model, legs, N, seed=5)
    one = solve(model, q, start, legs, "numba", threads=1)
    two = solve(model, q, start, legs, "numba", threads=2)
    assert_bit_equal(one, two)
    assert_bit_equal(solve(model, q, start, legs, "numpy"), two)


def test_lockstep_fk_streamed_lanes_decided_by_the_bound_equal_the_numpy_path(model, monkeypatch):
    """Solves streamed through the lanes (a lane takes the next solve once its own is decided: here more than
    PRS3_CHUNK solves, so several chunks and many reloaded lanes) with a divergence factor that makes the bound
    about 5 cm (forward.DIVERGE_FACTOR, read by both paths), so that the bound decides many of them (at
    iterations 0 and 1), the reloaded lanes among them: bit for bit with the NumPy path."""
    legs = (1, 2, 3)
    size, _ = forward.divergence_size(model, legs)
    monkeypatch.setattr(forward, "DIVERGE_FACTOR", 0.05 / (size + 0.5))
    N = km.PRS3_CHUNK + 2 * km.PRS3_LANES + 3
    q, start = hard_batch(model, legs, N, seed=8)
    ref = solve(model, q, start, legs, "numpy")
    got = solve(model, q, start, legs, "numba")
    assert_bit_equal(ref, got)
    diverged = got["status"] == FK_STATUS.index("diverged")
    assert diverged[km.PRS3_LANES:].sum() >= 100 and set(got["iterations"][diverged].tolist()) >= {0, 1}
    assert (got["status"] == FK_STATUS.index("converged")).sum() >= 100
