"""The fused LFNI kernel on the parallelogram-forearm arms (kernels/arm_parallelogram.py through
kernels/lfni_chain.py, issue 23) against the NumPy reference path, bit for bit: delta-4 (R-R-Pa-R, the x-y-z
pattern) and orthoglide-3PRPaR (P-R-Pa-R): E, EX/EY/EZ, LFNI, argmin and reason codes, with strokes, forearms
out of reach, a pose at an arm's stroke end (left to the reference: NumPy's atan2 is not libm's), NaN poses
and two threads.
"""

import numpy as np
import pytest

from bitwise import FIELDS, assert_threads_agree, both, bit_equal as equal

import redkin
from redkin.analysis import fused, indices
from redkin.analysis.kinematics import kinematic_state
from redkin.kernels import set_backend, set_threads

pytest.importorskip("numba")

MODELS = ["delta-4", "orthoglide-3PRPaR"]


@pytest.fixture(autouse=True)
def _restore_backend():
    yield
    set_backend(None)
    set_threads(None)


def hard_poses(model, rng, count=600):
    """The box 30 % beyond (strokes), a fifth far out (forearms out of reach, all counterparts singular),
    the nominal pose."""
    lo, hi = np.asarray(model.workspace.lower), np.asarray(model.workspace.upper)
    span = hi - lo
    P = rng.uniform(lo - 0.3 * span, hi + 0.3 * span, size=(count, 3))
    P[: count // 5] = rng.uniform(lo - 6 * span, hi + 6 * span, size=(count // 5, 3))
    P[-1] = model.nominal_pose()
    return P


def test_plan_serves_the_arms():
    from redkin.kernels.arm_parallelogram import stroke_arc
    from redkin.kernels.lfni_chain import ARM_PARALLELOGRAM, XYZ

    for name in MODELS:
        plan = fused.chain_plan(redkin.load_model(name))
        assert plan is not None and plan["motion"][0] == XYZ and (plan["kind"] == ARM_PARALLELOGRAM).all(), name
    assert stroke_arc(-1.2, 1.2, 0.0) == (1.0, 0.0, np.cos(1.2))
    assert stroke_arc(-4.0, 4.0, 0.0) == (1.0, 0.0, -2.0) and stroke_arc(2.0, 4.0, 0.0) is None  # every angle; past pi


@pytest.mark.parametrize("name", MODELS)
def test_fused_arms_bit_for_bit(name, rng, monkeypatch):
    model = redkin.load_model(name)
    P = hard_poses(model, rng)
    calls = []
    real = fused.chain_local_indices
    monkeypatch.setattr(fused, "chain_local_indices", lambda *a, **k: calls.append(1) or real(*a, **k))
    ref, got = both(model, P)
    assert calls, "the fused kernel did not run"
    for field in FIELDS:
        assert equal(getattr(ref, field), getattr(got, field)), (name, field)
    codes = set(np.unique(ref.reason_code).tolist())
    assert {0, 1} <= codes and any(c & 8 for c in codes) and any(c & 2 for c in codes), codes
    values = []
    for backend in ("numpy", "numba"):  # the GFNI's value path (no E(S))
        set_backend(backend)
        values.append(redkin.analysis.workspace.lfni_values_T(model, np.ascontiguousarray(P.T)))
    assert equal(*values) and equal(values[0], ref.lfni)


def _at_stroke_end(model, target):
    """The two poses either side of the one where the largest arm angle is ``target`` [rad], a bit apart
    (bisection from home towards a pose past it, on the reference's angles)."""
    set_backend("numpy")
    home, far = np.asarray(model.nominal_pose()), np.array([-0.259, 0.291, -0.421])
    a, b = 0.0, 1.0
    for _ in range(200):
        mid = 0.5 * (a + b)
        if mid in (a, b):
            break
        q = kinematic_state(model, (home + mid * (far - home))[None]).q[0].max()
        a, b = (mid, b) if q < target else (a, mid)
    for _ in range(64):  # b may sit on the end itself (in range): the next poses until past it
        if kinematic_state(model, (home + b * (far - home))[None]).q[0].max() > target:
            break
        b = np.nextafter(b, 2.0)
    return np.array([home + s * (far - home) for s in (a, b)])


def test_stroke_end_is_the_references():
    """At a stroke end (1.2 rad, the two poses either side of it in the last bit) the kernel's arc test
    is ambiguous: it leaves the poses to the reference, whose codes (one in stroke, one not) come out; the
    kernel's own test decides angles 1e-7 .. 1e-2 rad either side of the end."""
    model = redkin.load_model("delta-4")
    near = [_at_stroke_end(model, 1.2 + d)[1] for d in (1e-7, 1e-4, 1e-2, -1e-7, -1e-4, -1e-2)]
    P = np.concatenate((_at_stroke_end(model, 1.2), near, hard_poses(model, np.random.default_rng(5), 60)))
    ref, got = both(model, P)
    for field in FIELDS:
        assert equal(getattr(ref, field), getattr(got, field)), field
    assert ref.reason_code[:8].tolist() == [0, 1, 1, 1, 1, 0, 0, 0]  # below and above the end
    set_backend("numba")
    rest = fused.chain_local_indices(model, P.T, indices.counterpart_subsets(4, 3), fused.chain_plan(model))[-1]
    assert rest.tolist() == [0, 1]


@pytest.mark.parametrize("name", MODELS)
def test_nan_poses_are_closure_failures(name, rng):
    model = redkin.load_model(name)
    P = hard_poses(model, rng, 40)
    P[7], P[8, 2] = np.nan, np.inf
    subsets = indices.counterpart_subsets(model.m, model.n)
    set_backend("numpy")
    ref = indices.reference_indices_T(model, P.T.copy(), subsets)
    set_backend("numba")
    out = fused.chain_local_indices(model, P.T, subsets, fused.chain_plan(model))
    assert out[-1].size == 0
    for field, a, b in zip(FIELDS, (getattr(ref, f) for f in FIELDS), out[:5]):
        assert equal(a, b), field
    assert out[4][7] & 8 and out[4][8] & 8 and out[2][7] == np.inf and out[3][8] == -1


def test_two_threads_equal_one(rng):
    model = redkin.load_model("delta-4")
    P = hard_poses(model, rng, 70000)  # above PARALLEL_MIN_POSES: a parallel call
    assert_threads_agree(model, P)
