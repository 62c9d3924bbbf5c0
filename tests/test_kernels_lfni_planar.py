"""The planar models on their compiled kernels against the NumPy reference path, bit for bit: 3-RPR and 4-RPR
on the fused chain kernel (the closed-form planar motion as its x-y-phi motion, the R-P-R legs as distance
legs) and xy-2RR, xy-3RR on kernels/lfni_planar.py (gamma from arm 1, NumPy's arctan2 / arccos): E,
EX/EY/EZ, LFNI, argmin and reason codes, including strokes and arms out of reach, the value-only LFNI of
the GFNI, weights, and one thread against two."""

import dataclasses

import numpy as np
import pytest

from bitwise import FIELDS, assert_threads_agree, both, bit_equal as equal

import redkin
from redkin.analysis import fused, fused_planar
from redkin.analysis.workspace import lfni_values_T
from redkin.kernels import set_backend, set_threads

pytest.importorskip("numba")

DRIVER = {"3-RPR": (fused, "chain_local_indices"), "4-RPR": (fused, "chain_local_indices"),
          "xy-2RR": (fused_planar, "planar_local_indices"), "xy-3RR": (fused_planar, "planar_local_indices")}


@pytest.fixture(autouse=True)
def _restore_backend():
    yield
    set_backend(None)
    set_threads(None)


def hard_poses(model, rng, count=600):
    """The box, two spans beyond it (strokes; R-P-R legs through zero length, arms out of reach), the nominal
    pose, and for the x-y machines the pin where arm 1, arm 2 or arm 3 cannot reach."""
    lo, hi = np.asarray(model.workspace.lower), np.asarray(model.workspace.upper)
    span = hi - lo
    P = np.concatenate((rng.uniform(lo, hi, (count // 2, model.n)), rng.uniform(lo - 2 * span, hi + 2 * span, (count - count // 2, model.n))))
    P[:3] = model.nominal_pose()
    if model.n == 2:
        P[3:6] = ((0.0, -0.3), (0.45, 0.3), (-0.45, 0.3))
    return P


def spy(monkeypatch, name):
    """Count the calls of the model's kernel driver."""
    calls = []
    module, attr = DRIVER[name]
    real = getattr(module, attr)

    def counted(*a, **k):
        calls.append(1)
        return real(*a, **k)

    monkeypatch.setattr(module, attr, counted)
    return calls


def test_plans_cover_the_planar_models():
    for name in ("3-RPR", "4-RPR"):
        model = redkin.load_model(name)
        assert fused.chain_plan(model) is not None and fused_planar.planar_plan(model) is None
    for name in ("xy-2RR", "xy-3RR"):
        assert fused_planar.planar_plan(redkin.load_model(name)) is not None
    for name in ("4-RRR", "3-PRS", "B"):
        assert fused_planar.planar_plan(redkin.load_model(name)) is None


@pytest.mark.parametrize("name", list(DRIVER))
def test_planar_models_bit_for_bit(name, rng, monkeypatch):
    model = redkin.load_model(name)
    P = hard_poses(model, rng)
    calls = spy(monkeypatch, name)
    ref, got = both(model, P)
    assert calls, "the compiled kernel did not run"
    for field in FIELDS:
        assert equal(getattr(ref, field), getattr(got, field)), (name, field)
    codes = set(np.unique(ref.reason_code).tolist())
    assert 0 in codes and len(codes) >= 2, codes  # the poses exercise an unreachable branch
    if model.n == 2:
        assert (ref.reason_code[3:5] & 8).all() and any(c & 1 for c in codes)  # arms 1, 2 out of reach; a stroke
    assert np.all(np.isinf(ref.lfni[ref.reason_code != 0]))


@pytest.mark.parametrize("name", list(DRIVER))
def test_value_only_lfni_bit_for_bit(name, rng, monkeypatch):
    """workspace.lfni_values_T (the GFNI's values) on the kernel equals the reference's, +inf at the same poses."""
    model = redkin.load_model(name)
    pT = np.ascontiguousarray(hard_poses(model, rng).T)
    calls = spy(monkeypatch, name)
    set_backend("numpy")
    ref = lfni_values_T(model, pT)
    set_backend("numba")
    got = lfni_values_T(model, pT)
    assert calls and equal(ref, got)
    assert np.isinf(ref).any() and np.isfinite(ref).any()


def test_weights_subsets_and_threads(rng):
    """Non-unit actuator weights, a caller's counterparts (a pair and its reverse: equal E bit for bit, a tie
    that the first minimiser breaks), and one thread against two above the parallel threshold, on the x-y kernel."""
    model = redkin.load_model("xy-3RR")
    weighted = dataclasses.replace(model, theta=np.array([1.0, 2.0, 0.5]))
    P = hard_poses(model, rng, 300)
    for m, kw in ((weighted, {}), (model, {"subsets": [(2, 0), (1, 2)]}), (model, {"subsets": [(1, 2), (2, 1), (0, 1)]})):
        ref, got = both(m, P, **kw)
        for field in FIELDS:
            assert equal(getattr(ref, field), getattr(got, field)), field
    assert equal(ref.E[:, 0], ref.E[:, 1]) and (ref.argmin == 0).any() and not (ref.argmin == 1).any()
    P = hard_poses(model, rng, 70000)
    assert_threads_agree(model, P)
