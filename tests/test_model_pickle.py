"""A model copied to another process (pickle: Dask and process-pool workers) is the model it was, and
copying it runs none of the checks building it ran (issue 21: a worker no longer re-runs leg inverse
kinematics and the screw check).

The copy is compared with the original field by field through every object it holds (legs, chains,
joints, closed forms, the derived motion and its cached values, the kernel forms, the DOF), and by
what the analyses compute from it (LFNI and GFNI, bit for bit); the checks are counted by patching
the one function that runs them (leg IK at the nominal pose, the axis frames, the screw check).
"""

from __future__ import annotations

import copy
import pickle
from types import MappingProxyType
from unittest import mock

import numpy as np
import pytest

from redkin import load_model
from redkin.analysis.indices import local_indices
from redkin.analysis.workspace import PoseGrid, gfni
from redkin.io import model_to_dict
from redkin.model import Manipulator, WorkspaceSettings
from redkin.model import manipulator as manipulator_module

NAMES = ["A", "B", "3-PRS-UPS", "tricept-4UPS", "4-RRR"]


def assert_same(a, b, path="model"):
    """``b`` holds what ``a`` holds, through every dataclass, tuple, list and mapping: arrays of the same
    dtype, shape and bits (and read-only where ``a``'s are), numbers and strings equal, objects of one type."""
    assert type(a) is type(b), path
    if isinstance(a, np.ndarray):
        assert a.dtype == b.dtype and a.shape == b.shape, path
        assert np.array_equal(a, b, equal_nan=a.dtype.kind in "fc"), path
        assert a.flags.writeable or not b.flags.writeable, f"{path}: writeable after the copy"
    elif isinstance(a, (dict, MappingProxyType)):
        assert list(a) == list(b), path
        for k in a:
            assert_same(a[k], b[k], f"{path}[{k!r}]")
    elif isinstance(a, (tuple, list)):
        assert len(a) == len(b), path
        for k, (x, y) in enumerate(zip(a, b)):
            assert_same(x, y, f"{path}[{k}]")
    elif hasattr(a, "__dict__") and not isinstance(a, type):
        assert a is not b, f"{path}: the same object, not a copy"
        assert list(vars(a)) == list(vars(b)), path
        for k in vars(a):
            assert_same(vars(a)[k], vars(b)[k], f"{path}.{k}")
    elif isinstance(a, float) and np.isnan(a):
        assert np.isnan(b), path
    else:
        assert a == b, path


def probe_poses(model, k: int = 6) -> np.ndarray:
    """The nominal pose and k seeded poses of the workspace box (k + 1, n)."""
    ws = model.workspace
    rng = np.random.default_rng(7)
    return np.vstack([model.nominal_pose(), ws.lower + rng.random((k, model.n)) * (ws.upper - ws.lower)])


def coarse_grid(model) -> tuple[PoseGrid, np.ndarray]:
    """5 samples per coordinate of the workspace box, and a window of half the box."""
    ws = model.workspace
    span = ws.upper - ws.lower
    return PoseGrid.from_settings(WorkspaceSettings(ws.lower, ws.upper, span / 4, span / 2)), span / 2


@pytest.fixture(scope="module")
def built():
    return {name: load_model(name) for name in NAMES}


@pytest.mark.parametrize("protocol", [4, 5])
@pytest.mark.parametrize("name", NAMES)
def test_a_round_trip_gives_the_same_model(built, name, protocol):
    m = built[name]
    p = probe_poses(m)
    before = local_indices(m, p)  # fills the model's caches before it is copied
    again = pickle.loads(pickle.dumps(m, protocol=protocol))
    assert isinstance(again, Manipulator) and again is not m
    assert_same(m, again)  # arrays read-only also from protocol 4, which drops the flag
    assert model_to_dict(again) == model_to_dict(m)
    for key in ("poses", "windows", "design", "trajectories"):
        assert isinstance(getattr(again, key), MappingProxyType), key
    after = local_indices(again, p)
    for field in ("lfni", "E", "reason_code"):
        assert np.array_equal(getattr(after, field), getattr(before, field), equal_nan=True), field
    grid, window = coarse_grid(m)
    (g0, w0), (g1, w1) = gfni(m, grid, window), gfni(again, grid, window)
    assert np.array_equal(w1.lfni, w0.lfni) and np.isfinite(w0.lfni).any()
    assert g1.value == g0.value and np.array_equal(g1.lower, g0.lower, equal_nan=True)


@pytest.mark.parametrize("name", NAMES)
def test_unpickling_does_not_run_the_checks_again(name):
    checks = mock.patch.object(manipulator_module, "_general_checks", wraps=manipulator_module._general_checks)
    with checks as spy:
        m = load_model(name)
        assert spy.call_count == 1  # building checks once
        blob = pickle.dumps(m)
        again = pickle.loads(blob)
        copy.deepcopy(m)
        assert spy.call_count == 1  # neither a pickle nor a deep copy checks again
    assert again.kernel_legs and again.dof == m.dof


def test_a_copy_of_a_copy_is_still_the_model(built):
    m = built["3-PRS-UPS"]
    assert_same(m, pickle.loads(pickle.dumps(pickle.loads(pickle.dumps(m)))))
    assert_same(m, copy.deepcopy(m))
