"""Issue #20, the blind mutation sample's survivors (second batch): each test below fails with its
named mutant applied by hand and checks the code against a computation of its own (the NumPy
reference path, finite differences, the documented formula), never against the code under test.
"""

import math

import numpy as np
import pytest

from redkin.errors import ResourceLimitError
from redkin.indices import counterpart_errors_T, local_indices
from redkin.io import load_model
from redkin.kernels.backend import compiled, set_backend
from redkin.model import Leg
from redkin.simulation import EXCLUDED_FK, FK_CODE, exclusion_label, simulate_workspace
from redkin.kinematics import FK_STATUS
from redkin.workspace import lfni_values_T, workspace_bytes_per_sample


def _on(backend, fn):
    set_backend(backend)
    try:
        if backend == "numba":
            assert compiled(), "numba backend not in effect"
        return fn()
    finally:
        set_backend(None)


# ---------------------------------------------------------------- simulation.exclusion_label: the code range


def test_exclusion_label_of_the_codes_just_outside_the_fk_status_range():
    """Codes FK_CODE + 1 .. FK_CODE + len(FK_STATUS) - 1 name their FK status; FK_CODE itself
    ("converged" is no failure) and FK_CODE + len(FK_STATUS) (past the table) are the plain label
    (kills `0 < code - FK_CODE` -> `<=` and `< len(FK_STATUS)` -> `<=`, an IndexError)."""
    for status in range(1, len(FK_STATUS)):
        assert exclusion_label(FK_CODE + status) == f"{EXCLUDED_FK}: {FK_STATUS[status]}"
    assert exclusion_label(FK_CODE) == EXCLUDED_FK
    assert exclusion_label(FK_CODE + len(FK_STATUS)) == EXCLUDED_FK


# ---------------------------------------------------------------- simulation.monte_carlo_bytes: the FK chunk


def test_simulate_workspace_memory_refusal_threshold():
    """simulate_workspace refuses exactly above the documented estimate (model A, m 4, n 3, legs
    2-4 in position control: k 3, s 4): per draw 8 (k + 9) + 1 B, per pose the workspace's
    8 (2 (n + 4 s + m + 1) + 4) + 2 m + 8 B and 120 floats, and min(draws, max(chunk, D)) draws of
    one FK chunk at 8 (20 (n + k) + 4 k n) B each. The limit equal to it runs, one byte less is
    refused (kills fk_chunk_bytes' 20 (n + k) -> 20 (n - k))."""
    model = load_model("A")
    m, n, k, s = 4, 3, 3, 4
    N, D, chunk = 6, 2, 5
    window = ([0.55, -0.05, -0.05], [0.65, 0.05, 0.05])
    per_pose = 8 * (2 * (n + 4 * s + m + 1) + 4) + 2 * m + 8 + 8 * 120
    assert workspace_bytes_per_sample(m, n, s) + 8 * 120 == per_pose
    threshold = N * D * (8 * (k + 9) + 1) + N * per_pose + min(N * D, max(chunk, D)) * 8 * (20 * (n + k) + 4 * k * n)
    run = lambda limit: simulate_workspace(model, window, N, D, chunk=chunk, max_memory=limit)  # noqa: E731
    assert run(threshold) is not None
    with pytest.raises(ResourceLimitError, match="the Monte Carlo run of 6 poses x 2 draws"):
        run(threshold - 1)


# ---------------------------------------------------------------- chains/closed_forms.py: RailLinkIK's singular flag


def _prs_frames(model, P):
    r, R, J_r, J_w, status = model.parameterisation.motion_T(np.asarray(P, float).T.copy())
    assert (status == 0).all()
    return r, R, J_r, J_w


def test_rail_link_actuation_status_and_row_at_regular_and_unreachable_poses():
    """RailLinkIK.actuation_T (the NumPy closed form of the 3-PRS slider): at regular interior
    poses every leg is converged (not singular) and its row equals the central differences of its
    slider value; far outside, unreachable with NaN value and row (kills `closed & ~(...)` ->
    `closed | ~(...)`, which flags every closed pose singular)."""
    from redkin.chains.solve import CONVERGED, UNREACHABLE

    model = load_model("3-PRS")
    ws = model.workspace
    mid, half = (ws.lower + ws.upper) / 2, (ws.upper - ws.lower) / 2
    P = np.random.default_rng(3).uniform(mid - 0.5 * half, mid + 0.5 * half, (4, model.n))
    chains = model.parameterisation.motion.chains
    for chain in chains:
        cf = chain.closed_form
        value, row, status = cf.actuation_T(chain, *_prs_frames(model, P))
        assert (status == CONVERGED).all()
        assert np.isfinite(row).all() and np.isfinite(value).all()
        for j in range(model.n):
            h = 1e-6
            e = np.zeros(model.n)
            e[j] = h
            up = cf.actuation_T(chain, *_prs_frames(model, P + e))[0]
            down = cf.actuation_T(chain, *_prs_frames(model, P - e))[0]
            np.testing.assert_allclose(row[j], (up - down) / (2 * h), rtol=0, atol=1e-7)
        r, R, J_r, J_w = _prs_frames(model, P[:1])
        value, row, status = cf.actuation_T(chain, r + 10.0, R, J_r, J_w)  # the link cannot reach the rail
        assert status.tolist() == [UNREACHABLE] and np.isnan(value).all() and np.isnan(row).all()
