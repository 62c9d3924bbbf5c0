"""Local-index helpers against explicit per-pose computations (gaps found by benchmarks/mutation.py)."""

import numpy as np
import pytest

from conftest import random_poses
from redkin.analysis.indices import counterpart_subsets, local_indices, tcp_error_gains
from redkin.analysis.kinematics import kinematic_state


def test_tcp_error_gains_batched_equals_explicit_inverse(B, rng):
    """Leading axes (4, 5) kept; every pose and subset equals J_t inv(J_be) Theta from np.linalg.inv."""
    theta = np.array([1.0, 2.0, 0.5, 1.5])
    p = random_poses(B, rng, 20).reshape(4, 5, 3)
    st = kinematic_state(B, p)
    subsets = counterpart_subsets(4, 3)
    G, singular = tcp_error_gains(st.J_b, st.J_t, theta, subsets)
    assert G.shape == (4, 5, 4, 3, 3) and singular.shape == (4, 5, 4) and not singular.any()
    for i in range(4):
        for j in range(5):
            for s, legs in enumerate(subsets):
                expected = st.J_t[i, j] @ np.linalg.inv(st.J_b[i, j][list(legs)]) @ np.diag(theta[list(legs)])
                np.testing.assert_allclose(G[i, j, s], expected, rtol=1e-10, atol=1e-14)


def test_argmin_legs_are_zero_based_and_none_where_unreachable(A, rng):
    """The best counterpart's legs, 0-based (issue #20: one numbering in the API); None where the pose
    is unreachable: a stroke violated (conventions: q_i in [0.48, 0.80] m) or every counterpart singular."""
    from redkin.cases.paper import from_design_vector

    p = random_poses(A, rng, 6)
    li = local_indices(A, p)
    assert li.m == 4
    st = kinematic_state(A, p)
    E = np.stack([[np.linalg.norm(st_J_t @ np.linalg.inv(st_J_b[list(s)])) for s in li.subsets]
                  for st_J_b, st_J_t in zip(st.J_b, st.J_t)])
    stroke = ((st.q < 0.48) | (st.q > 0.80)).any(-1)
    assert 0 < stroke.sum() < len(p)  # the sample holds reachable and out-of-stroke poses
    expected = [None if out else list(li.subsets[int(np.argmin(row))]) for row, out in zip(E, stroke)]
    assert li.argmin_legs() == expected
    degenerate = from_design_vector([1.0, 0.6, 1.0, 0.6], workspace=None)  # zero-length legs at z = 0
    assert local_indices(degenerate, np.zeros((1, 3))).argmin_legs() == [None]


def test_exact_tie_argmin_is_the_first_subset(A):
    """At gamma = 0 the subsets (1,2,3) and (1,3,4) tie bit for bit (mirror x -> -x); LocalIndices.argmin
    is documented as the first minimising subset, i.e. index 0, and the LFNI is the common value. The
    poses are reachable (every q_i in the conventions' stroke [0.48, 0.80] m), else argmin is -1."""
    p = np.array([[0.6, 0.0, 0.0], [0.6, 0.05, 0.0], [0.65, -0.1, 0.0]])
    q = kinematic_state(A, p).q
    assert ((q >= 0.48) & (q <= 0.80)).all()
    li = local_indices(A, p)
    assert (li.E[:, 0] == li.E[:, 2]).all() and (li.E[:, 0] < li.E[:, [1, 3]].min(axis=1)).all()
    assert li.argmin.tolist() == [0, 0, 0] and (li.lfni == li.E[:, 0]).all()


def test_tie_tolerance_and_no_minimiser():
    """attains_minimum: within 1e-12 relative is a tie, 1e-10 apart is not; +inf never attains;
    first_minimiser follows the given order among tied entries and is -1 where all are +inf."""
    from redkin.analysis.indices import attains_minimum, first_minimiser

    V = np.array([[1.0, 1.0 + 1e-13, 2.0, np.inf], [1.0 + 1e-10, 1.0, 3.0, 1.0], [np.inf] * 4])
    np.testing.assert_array_equal(attains_minimum(V), [[True, True, False, False], [False, True, False, True],
                                                       [False, False, False, False]])
    assert first_minimiser(V, [0, 1, 2, 3]).tolist() == [0, 1, -1]
    assert first_minimiser(V, [3, 2, 1, 0]).tolist() == [1, 3, -1]


def test_classical_indices_weighted_and_batched(B, rng):
    """all_position = ||J_t J_b^+ Theta||_F with a non-uniform Theta; manipulability = prod sigma_i;
    leading axes (3, 4) kept."""
    from redkin.analysis.indices import classical_indices

    theta = np.array([1.0, 2.0, 0.5, 1.5])
    W = B.replace(theta=theta)
    p = random_poses(B, rng, 12).reshape(3, 4, 3)
    ci = classical_indices(W, p)
    st = kinematic_state(B, p)
    for i in range(3):
        for j in range(4):
            J = st.J_b[i, j]
            s = np.linalg.svd(J, compute_uv=False)
            lsq = st.J_t[i, j] @ np.linalg.inv(J.T @ J) @ J.T @ np.diag(theta)
            assert np.isclose(ci.all_position[i, j], np.linalg.norm(lsq, "fro"), rtol=1e-10)
            assert np.isclose(ci.manipulability[i, j], np.prod(s), rtol=1e-10)
            assert np.isclose(ci.condition[i, j], s[0] / s[-1], rtol=1e-10)


def test_singularity_verdict_is_scale_free():
    """The verdict |det| <= 1e-10 prod ||rows|| does not change when one leg's row is scaled by 1e3 or
    1e-3 (a leg's units must not matter): rows r1, r2 and r3 = r1 + r2 + eps n with Hadamard ratio
    ~1e-9 are regular, with eps giving ~1e-11 singular, in both kernels (n = 3 and the general one)."""
    from redkin.analysis.indices import counterpart_errors_T

    r1, r2, nrm = np.array([1.0, 0.2, 0.0]), np.array([0.3, 1.0, 0.1]), np.array([0.0, 0.0, 1.0])
    nrm = nrm - (nrm @ np.linalg.qr(np.stack((r1, r2), 1))[0]) @ np.linalg.qr(np.stack((r1, r2), 1))[0].T
    J_t = np.eye(3)
    subsets = ((0, 1, 2),)
    for ratio, singular in ((1e-9, False), (1e-11, True)):
        for scale in (1.0, 1e3, 1e-3):
            r3 = r1 + r2
            eps = ratio * np.linalg.norm(r1) * np.linalg.norm(r2) * np.linalg.norm(r3) / abs(np.linalg.det(np.stack((r1, r2, nrm))))
            J = np.stack((r1, r2 * scale, r3 + eps * nrm))
            h = abs(np.linalg.det(J)) / np.prod(np.linalg.norm(J, axis=1))
            assert h == pytest.approx(ratio, rel=1e-3)
            state = {"J_b": J[:, :, None], "J_t": J_t[:, :, None]}
            E, _ = counterpart_errors_T(state, np.ones(3), subsets)
            assert np.isinf(E[0, 0]) == singular, (ratio, scale)
            G, sing = tcp_error_gains(J, J_t, np.ones(3), subsets)
            assert bool(sing[0]) == singular, (ratio, scale)


def test_batched_singular_mask_and_weights_without_a_unit_entry(A, rng):
    """tcp_error_gains over a batch of two J_b (the second with row 3 = row 1 + row 2): the singular
    mask is per batch element; local_indices with a Theta that has no entry equal to 1 matches the
    explicit J_t J_be^-1 Theta."""
    rows = np.array([[1.0, 0.2, 0.0], [0.3, 1.0, 0.1], [1.3, 1.2, 0.1], [0.2, -0.4, 1.0]])
    regular = rows + np.array([[0, 0, 0], [0, 0, 0], [0, 0, 0.5], [0, 0, 0]])
    J_b = np.stack((regular, rows))
    J_t = np.broadcast_to(np.eye(3), (2, 3, 3))
    G, singular = tcp_error_gains(J_b, J_t, np.ones(4), counterpart_subsets(4, 3))
    assert singular.tolist() == [[False, False, False, False], [True, False, False, False]]
    assert np.isnan(G[1, 0]).all() and np.isfinite(G[0]).all() and np.isfinite(G[1, 1:]).all()
    theta = np.array([2.0, 0.5, 3.0, 1.5])
    p = random_poses(A, rng, 4)
    li = local_indices(A.replace(theta=theta), p)
    st = kinematic_state(A, p)
    for j, legs in enumerate(li.subsets):
        expected = np.linalg.norm(st.J_t @ np.linalg.inv(st.J_b[:, list(legs)]) * theta[list(legs)], axis=(1, 2))
        np.testing.assert_allclose(li.E[:, j], expected, rtol=1e-10)
