"""Issue #20, the blind mutation sample's survivors (second batch): each test below fails with its
named mutant applied by hand and checks the code against a computation of its own (the NumPy
reference path, finite differences, the documented formula), never against the code under test.
"""

import dataclasses
import math

import numpy as np
import pytest

from redkin.errors import ResourceLimitError
from redkin.analysis.indices import counterpart_errors_T, local_indices
from redkin.io import load_model
from conftest import on_backend
from redkin.analysis.monte_carlo import EXCLUDED_FK, FK_CODE, exclusion_label, simulate_workspace
from redkin.analysis.forward import FK_STATUS
from redkin.analysis.workspace import lfni_values_T, workspace_bytes_per_sample


# ---------------------------------------------------------------- monte_carlo.exclusion_label: the code range


def test_exclusion_label_of_the_codes_just_outside_the_fk_status_range():
    """Codes FK_CODE + 1 .. FK_CODE + len(FK_STATUS) - 1 name their FK status; FK_CODE itself
    ("converged" is no failure) and FK_CODE + len(FK_STATUS) (past the table) are the plain label
    (kills `0 < code - FK_CODE` -> `<=` and `< len(FK_STATUS)` -> `<=`, an IndexError)."""
    for status in range(1, len(FK_STATUS)):
        assert exclusion_label(FK_CODE + status) == f"{EXCLUDED_FK}: {FK_STATUS[status]}"
    assert exclusion_label(FK_CODE) == EXCLUDED_FK
    assert exclusion_label(FK_CODE + len(FK_STATUS)) == EXCLUDED_FK


# ---------------------------------------------------------------- monte_carlo.monte_carlo_bytes: the FK chunk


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


# ---------------------------------------------------------------- kernels/lfni.py: the Hadamard bound of the n = 3 kernel


def test_counterpart_errors_n3_singularity_by_the_hadamard_bound_of_unequal_rows():
    """A counterpart is singular where |det J_be| <= 1e-10 |r_0| |r_1| |r_2| (core.linalg). Rows of
    norms 1, 0.1, 0.1 whose det / (product of norms) is 3e-10 (regular) or 3e-11 (singular): the
    compiled kernel flags them as numpy's own det and norms say, and E = ||J_t J_be^-1||_F where
    regular (kills `norms[l0] * norms[l1] * norms[l2]` -> a division: the bound off by 100)."""
    J_t = np.array([[1.0, 0.2, -0.1], [0.3, 0.9, 0.05], [0.0, -0.2, 1.1]])
    mats = []
    for sine in (3e-10, 3e-11, 0.5):
        mats.append(np.array([[1.0, 0.2, 0.0], [0.0, 0.1, 0.0],
                              [0.0, 0.1 * math.sqrt(1 - sine**2), 0.1 * sine]]))
    J_b = np.stack(mats, axis=-1)  # (3, 3, N)
    J_tN = np.repeat(J_t[:, :, None], J_b.shape[-1], axis=-1)
    E, E_dir = on_backend("numba", lambda: counterpart_errors_T({"J_b": J_b, "J_t": J_tN}, np.ones(3), [(0, 1, 2)]))
    for p, M in enumerate(mats):
        singular = not abs(np.linalg.det(M)) > 1e-10 * np.prod(np.linalg.norm(M, axis=1))
        if singular:
            assert E[0, p] == np.inf and (E_dir[0, :, p] == np.inf).all()
        else:
            G = J_t @ np.linalg.inv(M)
            np.testing.assert_allclose(E[0, p], np.linalg.norm(G), rtol=1e-5)
            np.testing.assert_allclose(E_dir[0, :, p], np.linalg.norm(G, axis=1), rtol=1e-5)
    assert [np.isfinite(E[0, p]) for p in range(3)] == [True, False, True]


# ---------------------------------------------------------------- kernels/lfni.py: the fused value kernel past one block


def test_distance_lfni_kernel_over_several_blocks_equals_the_numpy_path(monkeypatch):
    """The value-only kernel from the frames (kernels.lfni.distance_lfni_T: model A with the
    z-beta-gamma kernel turned off) at N = 2 BLOCK + 3 poses equals the NumPy reference pose by
    pose (1e-12: R A through BLAS in the reference; kills `min(N, (blk + 1) * BLOCK)` ->
    `(blk + 1) / BLOCK`: the poses left unwritten). Memory of the output's size is filled with
    NaN and freed just before, so that a value left unwritten cannot pass by chance."""
    from redkin.analysis import fused
    from redkin.kernels.lfni import BLOCK

    model = load_model("A")
    monkeypatch.setattr(fused, "fused_frames", lambda m: False)
    ws = model.workspace
    mid, half = (ws.lower + ws.upper) / 2, (ws.upper - ws.lower) / 2
    N = 2 * BLOCK + 3
    P = np.random.default_rng(11).uniform(mid - 0.8 * half, mid + 0.8 * half, (N, model.n))
    ref = on_backend("numpy", lambda: lfni_values_T(model, P.T.copy()))
    assert np.isfinite(ref).sum() > N // 4

    def compiled_values():
        junk = np.full(N, np.nan)
        del junk
        return lfni_values_T(model, P.T.copy())

    got = on_backend("numba", compiled_values)
    np.testing.assert_array_equal(np.isfinite(got), np.isfinite(ref))
    np.testing.assert_allclose(got, ref, rtol=1e-12)


# ---------------------------------------------------------------- kernels/lfni.py: base points off the base plane


def test_frames_kernel_indices_with_a_translated_base_equal_the_numpy_path(monkeypatch):
    """Model A with its base translated by (0.01, -0.02, 0.015) m (every shipped base point has
    z = 0, where B[i, 2] of d = r + R A - B enters as 0): the fused kernel's E(S), EX/EY/EZ, LFNI,
    arg-min and reason codes (kernels.lfni.distance_indices_T, the z-beta-gamma kernel turned off)
    equal the NumPy reference (kills `r[k] + a_k - B[i, k]` -> `+ B[i, k]` in any component)."""
    from redkin.analysis import fused

    monkeypatch.setattr(fused, "fused_frames", lambda m: False)
    A = load_model("A")
    shift = np.array([0.01, -0.02, 0.015])
    legs = tuple(dataclasses.replace(leg, base_point=leg.base_point + shift) for leg in A.distance_legs)
    model = A.replace(legs=legs)
    np.testing.assert_allclose(model.base_points, A.base_points + shift, rtol=0, atol=1e-15)
    ws = model.workspace
    mid, half = (ws.lower + ws.upper) / 2, (ws.upper - ws.lower) / 2
    P = np.random.default_rng(12).uniform(mid - 0.6 * half, mid + 0.6 * half, (40, model.n))
    ref = on_backend("numpy", lambda: local_indices(model, P))
    got = on_backend("numba", lambda: local_indices(model, P))
    assert np.isfinite(ref.lfni).sum() >= 10
    np.testing.assert_allclose(got.E, ref.E, rtol=1e-12)
    np.testing.assert_allclose(got.lfni, ref.lfni, rtol=1e-12)
    np.testing.assert_array_equal(got.argmin, ref.argmin)
    np.testing.assert_array_equal(got.reason_code, ref.reason_code)
