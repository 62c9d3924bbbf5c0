"""Issue #20, contracts of the compiled LFNI / GFNI kernels (kernels.lfni, kernels.lfni_zbg,
kernels.gfni, kernels.gfni_compiled) that the blind mutation samples found unpinned:

* the singularity test |det J_be(S)| <= rtol prod_i |r_i| of every kernel, at rtol values that fall
  between the subsets' own ratios |det| / prod |r| (rows of unequal norms: a swapped row index moves
  the bound), against np.linalg.det and np.linalg.inv;
* Gauss-Jordan's pivot search (n >= 4) on permuted matrices, where a skipped candidate row leaves a
  zero pivot;
* passive-joint cone limits (base and platform) in the frames-array kernels (distance legs, n = 3,
  frames passed in), with a sideways tool and off-plane joint centres: value (exact and lean) and full
  output against the NumPy reference;
* a leg of length 0 (w = 0 / 0) and one whose length underflows (w = +-inf): the state's w as NumPy's
  division, the reason code "stroke" only (no cone bit without a cone limit);
* the worst-best minimum with NaN samples and the streaming accumulator's ties.

Every golden value comes from NumPy's own linear algebra or the NumPy reference path, never from
the kernel under test.
"""

import dataclasses
import itertools

import numpy as np
import pytest

import redkin.kernels.gfni as kgfni
import redkin.kernels.gfni_compiled as kgc
import redkin.kernels.lfni as klfni
import redkin.kernels.lfni_zbg as kzbg
from conftest import on_backend
from redkin.analysis import fused, indices, kinematics, workspace
from redkin.io import load_model
from redkin.kernels.backend import readonly
from redkin.kernels.tables import kernel_tables

pytest.importorskip("numba")


# ---------------------------------------------------------------- an independent E(S) with a given rtol


def reference_errors(J_b, J_t, theta, subsets, rtol):
    """E (s, N), E_dir (s, 3, N) by np.linalg: E(S) = ||J_t J_b[S]^-1 Theta_S||_F (Eq. 25-26), its row
    norms, +inf where |det J_b[S]| <= rtol prod |rows| or not finite; rho (s, N) = |det| / prod |rows|."""
    s, N = len(subsets), J_b.shape[2]
    E, E_dir, rho = np.full((s, N), np.inf), np.full((s, 3, N), np.inf), np.full((s, N), np.nan)
    for u, S in enumerate(subsets):
        for p in range(N):
            M = J_b[list(S), :, p]
            if not np.isfinite(M).all():
                continue
            rho[u, p] = abs(np.linalg.det(M)) / np.prod(np.linalg.norm(M, axis=1))
            if not rho[u, p] > rtol:
                continue
            G = J_t[:, :, p] @ np.linalg.inv(M) @ np.diag(np.asarray(theta)[list(S)])
            E[u, p], E_dir[u, :, p] = np.linalg.norm(G), np.linalg.norm(G, axis=1)
    return E, E_dir, rho


def rtols_between(rho, count=3):
    """``count`` tolerances, each the geometric midpoint of two neighbouring ratios rho (near the
    quartiles) at least 1e-3 apart relatively: no ratio lies within rounding of the bound."""
    r = np.sort(rho[np.isfinite(rho) & (rho > 0)])
    out = []
    for q in np.linspace(0.25, 0.75, count):
        k = int(q * (r.size - 1))
        while k + 1 < r.size and not r[k + 1] > r[k] * 1.001:
            k += 1
        out.append(float(np.sqrt(r[k] * r[k + 1])))
    return out


def unequal_rows(m, n, N, seed):
    """J_b (m, n, N) with rows of norms ~ 1, 7, 0.2, 3, 0.5, ... (every row index matters in a product of
    norms), J_t (3, n, N); pose 0 has two equal rows, pose 1 a NaN row, pose 2 an inf entry."""
    rng = np.random.default_rng(seed)
    scale = np.array([1.0, 7.0, 0.2, 3.0, 0.5, 11.0, 0.05, 2.0])[:m]
    J_b = rng.normal(size=(m, n, N)) * scale[:, None, None] * rng.uniform(0.7, 1.4, size=(m, 1, N))
    J_b[1, :, 0] = J_b[0, :, 0]
    J_b[m - 1, :, 1] = np.nan
    J_b[0, n - 1, 2] = np.inf
    return J_b, rng.normal(size=(3, n, N))


def assert_errors(E, E_dir, E0, D0, rtol=1e-10):
    np.testing.assert_array_equal(np.isinf(E), np.isinf(E0))
    np.testing.assert_array_equal(np.isinf(E_dir), np.isinf(D0))
    ok = np.isfinite(E0)
    np.testing.assert_allclose(E[ok], E0[ok], rtol=rtol)
    okd = np.isfinite(D0)
    np.testing.assert_allclose(E_dir[okd], D0[okd], rtol=rtol, atol=1e-300)


def minimum(E0):
    """min_S E(S) (N,) of E0 (s, N): LFNI, Eq. (26)."""
    return np.min(E0, axis=0)


@pytest.mark.parametrize("weighted", [False, True])
def test_n3_kernels_singular_exactly_below_rtol_times_the_row_norms(weighted):
    """counterpart_errors_n3_T, lfni_value_n3_T (exact, lean), counterpart_errors_T and lfni_value_T
    (n = 3: _inverse_small's adjugate) for m = 5 legs of unequal row norms at three tolerances between
    the subsets' own ratios: +inf exactly where np.linalg says |det| <= rtol prod |r|, else E, EX/EY/EZ
    and the minimum as np.linalg.inv gives them (1e-10). Kills a swapped leg index in any Hadamard
    product (e.g. `norms[legs[u, 1]]` -> `norms[legs[u, 2]]`), rtol squared or not in the lean test."""
    m, N = 5, 60
    J_b, J_t = unequal_rows(m, 3, N, seed=3)
    theta = np.array([1.0, 0.5, 2.0, 1.5, 0.8]) if weighted else np.ones(m)
    subsets = list(itertools.combinations(range(m), 3))
    rho = reference_errors(J_b, J_t, theta, subsets, 0.0)[2]
    tables = kernel_tables(theta, subsets)
    for rtol in rtols_between(rho):
        E0, D0, _ = reference_errors(J_b, J_t, theta, subsets, rtol)
        assert 0.2 < np.isinf(E0).mean() < 0.8
        E, E_dir = klfni.counterpart_errors_n3_T(*readonly(J_b, J_t, *tables, rtol))
        assert_errors(E, E_dir, E0, D0)
        E, E_dir = klfni.counterpart_errors_T(*readonly(J_b, J_t, theta, np.array(subsets, np.int64), rtol))
        assert_errors(E, E_dir, E0, D0)
        want = minimum(E0)
        for value in (klfni.lfni_value_n3_T(*readonly(J_b, J_t, *tables, rtol, True)),
                      klfni.lfni_value_n3_T(*readonly(J_b, J_t, *tables, rtol, False)),
                      klfni.lfni_value_T(*readonly(J_b, J_t, theta, np.array(subsets, np.int64), rtol))):
            np.testing.assert_array_equal(np.isinf(value), np.isinf(want))
            ok = np.isfinite(want)
            np.testing.assert_allclose(value[ok], want[ok], rtol=1e-10)


@pytest.mark.parametrize("n", [1, 2, 4, 5])
def test_general_n_kernels_singular_exactly_below_rtol_times_the_row_norms(n):
    """counterpart_errors_T and lfni_value_T for n = 1, 2 (closed forms) and 4, 5 (Gauss-Jordan) on rows
    of unequal norms at tolerances between the subsets' ratios: +inf where np.linalg says singular,
    E and EX/EY/EZ from np.linalg.inv elsewhere (1e-10)."""
    m, N = n + 2, 40
    J_b, J_t = unequal_rows(m, n, N, seed=10 + n)
    theta = np.linspace(0.6, 1.8, m)
    subsets = list(itertools.combinations(range(m), n))
    legs = np.array(subsets, np.int64)
    rho = reference_errors(J_b, J_t, theta, subsets, 0.0)[2]
    for rtol in rtols_between(rho) if n > 1 else [0.5]:  # n = 1: rho is 1 (regular) or NaN
        E0, D0, _ = reference_errors(J_b, J_t, theta, subsets, rtol)
        E, E_dir = klfni.counterpart_errors_T(*readonly(J_b, J_t, theta, legs, rtol))
        assert_errors(E, E_dir, E0, D0)
        value, want = klfni.lfni_value_T(*readonly(J_b, J_t, theta, legs, rtol)), minimum(E0)
        np.testing.assert_array_equal(np.isinf(value), np.isinf(want))
        np.testing.assert_allclose(value[np.isfinite(want)], want[np.isfinite(want)], rtol=1e-10)


@pytest.mark.parametrize("n", [4, 6])
def test_gauss_jordan_pivots_on_permuted_matrices(n):
    """Gauss-Jordan (n >= 4) on permutation matrices with scaled rows, a zero on every diagonal entry
    met (the pivot must come from a row below, any of them), and one with an exactly zero column
    (singular), and a shear whose elimination factors are exactly 1: E = ||J_t P^-1 Theta||_F by
    np.linalg.inv, +inf for the singular one. Kills a pivot search that skips a candidate row, compares
    the wrong way or does not swap, and an elimination skipped for some factor."""
    rng = np.random.default_rng(n)
    mats = []
    for shift in range(1, n):  # row i holds its entry in column (i + shift) % n: no diagonal entry
        P = np.zeros((n, n))
        P[np.arange(n), (np.arange(n) + shift) % n] = rng.uniform(0.5, 3.0, n) * rng.choice([-1, 1], n)
        mats.append(P)
    rev = np.zeros((n, n))
    rev[np.arange(n), np.arange(n)[::-1]] = np.arange(1.0, n + 1)  # the pivot of column 0 is the last row
    mats.append(rev)
    shear = np.eye(n)
    shear[1:, 0] = 1.0  # an elimination factor of exactly 1.0 in every row below the first pivot
    mats.append(shear)
    dense = rng.normal(size=(n, n))
    dense[:, 2] = 0.0
    mats.append(dense)
    J_b = np.stack(mats, axis=-1)
    N = J_b.shape[-1]
    J_t = rng.normal(size=(3, n, N))
    theta = np.linspace(0.5, 2.0, n)
    legs = np.arange(n, dtype=np.int64)[None]
    E, E_dir = klfni.counterpart_errors_T(*readonly(J_b, J_t, theta, legs, 1e-10))
    value = klfni.lfni_value_T(*readonly(J_b, J_t, theta, legs, 1e-10))
    for p in range(N - 1):
        G = J_t[:, :, p] @ np.linalg.inv(J_b[:, :, p]) @ np.diag(theta)
        np.testing.assert_allclose(E[0, p], np.linalg.norm(G), rtol=1e-12)
        np.testing.assert_allclose(E_dir[0, :, p], np.linalg.norm(G, axis=1), rtol=1e-12)
        np.testing.assert_allclose(value[p], np.linalg.norm(G), rtol=1e-12)
    assert E[0, -1] == np.inf and (E_dir[0, :, -1] == np.inf).all() and value[-1] == np.inf


# ---------------------------------------------------------------- the fused kernels at a chosen rtol


def _poses(model, count, seed, spread=0.8):
    ws = model.workspace
    mid, half = (ws.lower + ws.upper) / 2, (ws.upper - ws.lower) / 2
    return np.random.default_rng(seed).uniform(mid - spread * half, mid + spread * half, (count, model.n))


def _general_b():
    """Model B with a sideways tool, joint centres off the platform and base planes and unequal weights
    (every shipped model has the tool on z, A_z = B_z = 0 and Theta = I)."""
    B = load_model("B")
    legs = tuple(dataclasses.replace(leg, platform_point=leg.platform_point + [0.01, -0.02, 0.03],
                                     base_point=leg.base_point + [0.02, 0.01, -0.015]) for leg in B.distance_legs)
    return B.replace(legs=legs, tool=[0.05, -0.04, 0.2], theta=np.array([1.0, 1.6, 0.7, 1.2]))


@pytest.mark.parametrize("frames", ["zbg", "frames-array"])
def test_fused_kernels_singular_exactly_below_a_chosen_rtol(frames, monkeypatch):
    """The fused kernels (z-beta-gamma: lfni_zbg; frames passed in: lfni.distance_indices_T and
    distance_lfni_T) with the singularity tolerance set between the subsets' own ratios |det| / prod |r|
    of model B's J_b (NumPy state): E(S), LFNI, argmin and the reason code (1 out of stroke, 2 where every
    subset is singular) as np.linalg and the strokes give them; the value kernels exact and lean."""
    import redkin.core.linalg as linalg

    model = _general_b()
    if frames != "zbg":
        monkeypatch.setattr(fused, "fused_frames", lambda m: False)
    P = _poses(model, 60, seed=5)
    subsets = indices.counterpart_subsets(model.m, model.n)
    st = on_backend("numpy", lambda: kinematics.kinematic_state_T(model, P.T.copy()))
    stroke = kinematics.reachability_T(model, st)[0].any(axis=0)
    assert 10 <= stroke.sum() <= 50
    rho = reference_errors(st["J_b"], st["J_t"], model.theta, subsets, 0.0)[2]
    all_singular = 0
    for rtol in rtols_between(rho, 2) + rtols_between(np.max(rho, axis=0), 1):  # the last: every subset at some poses
        E0, D0, _ = reference_errors(st["J_b"], st["J_t"], model.theta, subsets, rtol)
        code = np.where(stroke, 1, 0) | np.where(np.isinf(E0).all(axis=0), 2, 0)
        want = np.where(code == 0, minimum(E0), np.inf)
        assert 0.2 < np.isinf(E0).mean() < 0.9 and np.isfinite(want).any()
        all_singular += (code & 2).astype(bool).sum()
        monkeypatch.setattr(indices, "SINGULAR_RTOL", rtol)
        monkeypatch.setattr(fused, "SINGULAR_RTOL", rtol)  # the distance-leg driver (analysis.fused)
        monkeypatch.setattr(linalg, "SINGULAR_RTOL", rtol)
        got = on_backend("numba", lambda: indices.local_indices(model, P))
        assert_errors(got.E.T, np.moveaxis(got.E_dir, 0, -1), E0, D0)
        np.testing.assert_array_equal(got.reason_code, code)
        np.testing.assert_array_equal(np.isinf(got.lfni), np.isinf(want))
        ok = np.isfinite(want)
        np.testing.assert_allclose(got.lfni[ok], want[ok], rtol=1e-10)
        np.testing.assert_array_equal(got.lfni[ok], got.E[ok].min(axis=1))  # the minimum of its own E(S)
        np.testing.assert_array_equal(got.argmin, np.where(code == 0, np.argmin(E0, axis=0), -1))
        tables = kernel_tables(model.theta, subsets)
        A, B = model.platform_points[None], model.base_points[None]
        for lean in (False, True):
            pT = P.T.copy()
            value = on_backend("numba", lambda: workspace.distance_lfni_values_T(model, pT, A, B, tables, lean))[0]
            np.testing.assert_array_equal(np.isinf(value), np.isinf(want))
            np.testing.assert_allclose(value[np.isfinite(want)], want[np.isfinite(want)], rtol=1e-10)
    assert all_singular >= 10


# ---------------------------------------------------------------- cone limits in the frames-array kernels


#: Cone limits [rad] per leg that cut the poses of the test below (a leg's angles there: base 0.47-0.62,
#: 0.16-0.27, 0.39-0.55, 0.14-0.24; platform about the same), each leg its own.
CONES = {"base": ([0.60, 0.25, 0.53, 0.22], [None] * 4), "platform": ([None] * 4, [0.64, 0.29, 0.55, 0.26]),
         "both": ([0.66, 0.30, 0.60, 0.27], [0.72, 0.35, 0.64, 0.33])}


@pytest.mark.parametrize("which", sorted(CONES))
def test_frames_array_kernels_with_cone_limits_equal_the_numpy_path(which, monkeypatch):
    """Model B (sideways tool, off-plane joint centres, weighted) with base and / or platform cone
    limits through the frames-array kernels (the z-beta-gamma kernels turned off): reason codes, argmin,
    E, EX/EY/EZ and LFNI of distance_indices_T, the value of distance_lfni_T (exact and lean, two designs)
    equal the NumPy reference (1e-12; lean 1e-14 more), and the cone bit 4 is set at some reachable-by-
    stroke poses and not at others. Kills dropping a cone test, a sign or index in w . R e_z, and the
    z-beta-gamma kernels' twins (the same poses through lfni_zbg)."""
    model = _general_b()
    base, platform = CONES[which]
    limited = model.replace(legs=tuple(dataclasses.replace(leg, base_cone_max=b, platform_cone_max=c)
                                       for leg, b, c in zip(model.distance_legs, base, platform)))
    P = _poses(limited, 400, seed=7, spread=0.9)
    ref = on_backend("numpy", lambda: indices.local_indices(limited, P))
    refv = on_backend("numpy", lambda: workspace.lfni_values_T(limited, P.T.copy()))
    codes = np.asarray(ref.reason_code)
    assert ((codes & 4) != 0).sum() >= 20 and (codes == 0).sum() >= 20
    tables = kernel_tables(limited.theta, indices.counterpart_subsets(4, 3))
    A2, B2 = np.stack([limited.platform_points] * 2), np.stack([limited.base_points, limited.base_points * 1.05])
    for mode in ("zbg", "frames-array"):
        with monkeypatch.context() as mp:
            if mode != "zbg":
                mp.setattr(fused, "fused_frames", lambda m: False)
            got = on_backend("numba", lambda: indices.local_indices(limited, P))
            for key in ("reason_code", "argmin"):
                np.testing.assert_array_equal(getattr(got, key), getattr(ref, key), err_msg=f"{mode} {key}")
            for key in ("E", "E_dir", "lfni"):
                g, w = getattr(got, key), getattr(ref, key)
                np.testing.assert_array_equal(np.isinf(g), np.isinf(w), err_msg=f"{mode} {key}")
                np.testing.assert_allclose(g[np.isfinite(w)], w[np.isfinite(w)], rtol=1e-12, err_msg=f"{mode} {key}")
            for lean in (False, True):
                values = on_backend("numba", lambda: workspace.distance_lfni_values_T(limited, P.T.copy(), A2, B2,
                                                                                        tables, lean))
                np.testing.assert_array_equal(np.isinf(values[0]), np.isinf(refv), err_msg=f"{mode} lean={lean}")
                ok = np.isfinite(refv)
                np.testing.assert_allclose(values[0][ok], refv[ok], rtol=1e-12, err_msg=f"{mode} lean={lean}")
            other = limited.replace(legs=tuple(dataclasses.replace(leg, base_point=b)
                                               for leg, b in zip(limited.distance_legs, B2[1])))
            want1 = on_backend("numpy", lambda: workspace.lfni_values_T(other, P.T.copy()))
            np.testing.assert_array_equal(np.isinf(values[1]), np.isinf(want1), err_msg=mode)
            np.testing.assert_allclose(values[1][np.isfinite(want1)], want1[np.isfinite(want1)], rtol=1e-12)


# ---------------------------------------------------------------- legs of length 0 and of underflowing length


def _degenerate_b():
    """Model B whose leg 1 has base point = platform point + (0, 0, 0.7) (length exactly 0 at the pose
    (0.7, 0, 0), R = I) and whose leg 4 has both centres at the origin (length |z| at beta = gamma = 0,
    0 by underflow at z = +-1e-170, where w = d / q is +-inf and NaN)."""
    B = load_model("B")
    legs = list(B.distance_legs)
    A0 = legs[0].platform_point
    legs[0] = dataclasses.replace(legs[0], base_point=np.array([A0[0], A0[1], 0.7 + A0[2]]))
    legs[3] = dataclasses.replace(legs[3], base_point=np.zeros(3), platform_point=np.zeros(3))
    return B.replace(legs=tuple(legs))


def test_zero_length_legs_state_and_reason_codes(monkeypatch):
    """A leg of length 0 (w = 0 / 0 = NaN) and one whose length underflows to 0 (w_z = +-inf): the state's
    q and w as NumPy's division gives them (both backends), and the reason code is the stroke bit (1,
    plus 2 where every subset is singular), never the cone bit 4 (no cone limit: the kernels' `-2`
    sentinel), on the z-beta-gamma and the frames-array kernels; LFNI +inf there."""
    model = _degenerate_b()
    P = np.array([[0.7, 0.0, 0.0], [1e-170, 0.0, 0.0], [-1e-170, 0.0, 0.0], [0.7, 0.05, -0.03]])
    ref, new = (on_backend(b, lambda: kinematics.kinematic_state_T(model, P.T.copy())) for b in ("numpy", "numba"))
    assert ref["q"][0, 0] == 0.0 and np.isnan(ref["w"][0, :, 0]).all()
    assert ref["q"][3, 1] == 0.0 and ref["w"][3, 2, 1] == np.inf and ref["w"][3, 2, 2] == -np.inf
    for key in ("q", "w"):
        np.testing.assert_array_equal(new[key], ref[key], err_msg=key)
    want = on_backend("numpy", lambda: indices.local_indices(model, P))
    assert (np.asarray(want.reason_code[:3]) & 1).all() and not (np.asarray(want.reason_code) & 4).any()
    for mode in ("zbg", "frames-array"):
        with monkeypatch.context() as mp:
            if mode != "zbg":
                mp.setattr(fused, "fused_frames", lambda m: False)
            got = on_backend("numba", lambda: indices.local_indices(model, P))
            np.testing.assert_array_equal(got.reason_code, want.reason_code, err_msg=mode)
            np.testing.assert_array_equal(got.argmin, want.argmin, err_msg=mode)
            assert np.isinf(got.lfni[:3]).all()
            values = on_backend("numba", lambda: workspace.lfni_values_T(model, P.T.copy()))
            assert np.isinf(values[:3]).all()


# ---------------------------------------------------------------- worst-best with NaN samples; streamed ties


def test_worst_best_min_3d_counts_nan_as_inf():
    """gfni_compiled.worst_best_min_3d: NaN samples count as +inf (a window holding one is as bad as
    an unreachable one) along every axis, per design; against the direct window scan with NaN -> inf."""
    rng = np.random.default_rng(2)
    maps = rng.uniform(1.0, 2.0, size=(3, 6, 5, 7))
    maps[0, 2, :, :] = np.nan  # a NaN plane: every window over it is +inf
    maps[1, :, :, 3] = np.nan
    maps[2] = np.nan  # all NaN: +inf
    maps[1, 0, 0, 0] = 0.1  # a low sample next to NaN: only windows without the NaN column count
    w = (2, 2, 3)
    got = kgc.worst_best_min_3d(maps, *w)
    clean = np.where(np.isnan(maps), np.inf, maps)
    for d in range(3):
        best = np.inf
        for i, j, k in itertools.product(*(range(s - v + 1) for s, v in zip(maps.shape[1:], w))):
            best = min(best, clean[d, i:i + w[0], j:j + w[1], k:k + w[2]].max())
        assert got[d] == best
    assert np.isfinite(got[:2]).all() and got[2] == np.inf


def test_streaming_worst_best_drops_stale_ties_and_keeps_exact_ones():
    """StreamingWorstBest: ties found early that a later, better window outdoes are dropped, exact
    ties across planes are all kept, and a window exactly tie_atol above the best is a tie (closed
    interval), in lexicographic order (np.argwhere of the direct window values)."""
    values = np.full((6, 4), 5.0)
    values[0:2, :2] = 3.0  # an early best (window (0, 0)), later beaten
    values[2:4, 2:4] = 1.0  # window (2, 2) of value 1.0 ...
    values[4:, 1:3] = 1.0  # ... and window (4, 1), an exact tie two planes later
    w = (2, 2)
    acc = kgfni.StreamingWorstBest(values.shape, w, tie_atol=0.0)
    acc.push(values)
    best, ties, _ = acc.result()
    direct = np.array([[values[i:i + 2, j:j + 2].max() for j in range(3)] for i in range(5)])
    assert best == direct.min() == 1.0 and len(ties) == 2
    np.testing.assert_array_equal(ties, np.argwhere(direct == best))
    values[0:2, :2] = 1.5  # now the early best lies exactly tie_atol above the final one: kept
    acc = kgfni.StreamingWorstBest(values.shape, w, tie_atol=0.5)
    acc.push(values[:3])  # in slabs
    acc.push(values[3:])
    best, ties, _ = acc.result()
    direct = np.array([[values[i:i + 2, j:j + 2].max() for j in range(3)] for i in range(5)])
    assert best == 1.0 and len(ties) == 3
    np.testing.assert_array_equal(ties, np.argwhere(direct <= best + 0.5))


# ---------------------------------------------------------------- limits exactly at the boundary (inclusive)


def _exact_arccos(c):
    """arccos(c) [rad] whose float64 cosine is c again, or None."""
    x = float(np.arccos(c))
    return x if float(np.cos(x)) == c else None


@pytest.mark.parametrize("mode", ["zbg", "frames-array"])
def test_limits_hold_exactly_at_their_boundary(mode, monkeypatch):
    """A stroke and a cone limit are closed intervals (q_min <= q <= q_max, angle <= cone max: the
    reference's `>=` and `<=`): at a pose where leg 1 sits exactly on its base cone, leg 2 exactly on
    its platform cone, leg 3 on q_min and leg 4 on q_max, the pose is reachable (code 0, LFNI finite),
    on the full and the exact value kernels. The boundary values are the state's own q and w (NumPy's
    for the z-beta-gamma kernels, which equal it bit for bit; the compiled state for the frames-array
    kernels, which repeat its operations). Kills `>=` -> `>` / `<=` -> `<` in any limit test."""
    model = _general_b() if mode == "frames-array" else load_model("B")
    if mode != "zbg":
        monkeypatch.setattr(fused, "fused_frames", lambda m: False)
    source = "numba" if mode == "frames-array" else "numpy"
    P = _poses(model, 200, seed=9, spread=0.5)
    st = on_backend(source, lambda: kinematics.kinematic_state_T(model, P.T.copy()))
    free = on_backend("numpy", lambda: indices.local_indices(model, P)).reason_code
    for k in np.flatnonzero(np.asarray(free) == 0):
        w, q, Rz = st["w"][:, :, k], st["q"][:, k], st["R"][:, 2, k]
        base = _exact_arccos(w[0, 2])
        platform = _exact_arccos(w[1, 0] * Rz[0] + w[1, 1] * Rz[1] + w[1, 2] * Rz[2])
        if base is not None and platform is not None:
            break
    else:
        pytest.fail("no pose with exact cosines")
    legs = list(model.distance_legs)
    legs[0] = dataclasses.replace(legs[0], base_cone_max=base)
    legs[1] = dataclasses.replace(legs[1], platform_cone_max=platform)
    legs[2] = dataclasses.replace(legs[2], stroke=np.array([q[2], legs[2].stroke[1]]))
    legs[3] = dataclasses.replace(legs[3], stroke=np.array([legs[3].stroke[0], q[3]]))
    edge = model.replace(legs=tuple(legs))
    p = P[k:k + 1]
    got = on_backend("numba", lambda: indices.local_indices(edge, p))
    assert got.reason_code.tolist() == [0] and np.isfinite(got.lfni).all()
    value = on_backend("numba", lambda: workspace.lfni_values_T(edge, p.T.copy()))
    assert np.isfinite(value).all()
    if mode == "zbg":  # the reference's own state: its test is inclusive too (frames-array: a few ulps apart)
        ref = on_backend("numpy", lambda: indices.local_indices(edge, p))
        assert ref.reason_code.tolist() == [0]
        np.testing.assert_array_equal(got.lfni, ref.lfni)


# ---------------------------------------------------------------- the state of six-DOF distance legs (hexa8)


def test_six_dof_distance_state_equals_the_numpy_path():
    """kernels.lfni.distance_state_T for the xyz-fixed-angles pose (n = 6, J_r = I and J_w's structural
    zeros skipped) with a sideways tool and joint centres off their planes, poses inside and beyond the
    box: a, q, w, J_b, t, TCP and J_t equal the NumPy reference (1e-13 relative, 1e-15 absolute: the
    reference forms R A_i by BLAS); then E(S) of every 6-subset (Gauss-Jordan against LAPACK, 1e-10)."""
    model = load_model("hexa8")
    legs = tuple(dataclasses.replace(leg, platform_point=leg.platform_point + [0.01, -0.02, 0.015 * (-1) ** i],
                                     base_point=leg.base_point + [-0.01, 0.005, 0.02 * (-1) ** i])
                 for i, leg in enumerate(model.distance_legs))
    model = model.replace(legs=legs, tool=[0.03, -0.04, 0.1])
    P = _poses(model, 60, seed=13, spread=1.3)
    ref, new = (on_backend(b, lambda: kinematics.kinematic_state_T(model, P.T.copy())) for b in ("numpy", "numba"))
    for key in ("a", "q", "w", "J_b", "t", "tcp", "J_t"):
        np.testing.assert_allclose(new[key], ref[key], rtol=1e-13, atol=1e-15, err_msg=key)
    subsets = indices.counterpart_subsets(model.m, model.n)
    (E0, D0), (E1, D1) = (on_backend(b, lambda: indices.counterpart_errors_T(ref, model.theta, subsets))
                          for b in ("numpy", "numba"))
    assert_errors(E1, D1, E0, D0)


# ---------------------------------------------------------------- the first minimiser among exact ties


@pytest.mark.parametrize("mode", ["zbg", "frames-array"])
def test_argmin_is_the_first_of_exactly_tied_subsets(mode, monkeypatch):
    """Model B at gamma = 0 (its mirror subsets give equal E(S), often to the last bit): argmin is the
    first minimising subset, as the reference's min_and_argmin (a strict `<` running minimum), on the
    z-beta-gamma and the frames-array kernels. Ties must occur (else the test could not fail)."""
    model = load_model("B")
    if mode != "zbg":
        monkeypatch.setattr(fused, "fused_frames", lambda m: False)
    ws = model.workspace
    z, beta = np.meshgrid(np.linspace(ws.lower[0], ws.upper[0], 9), np.linspace(ws.lower[1], ws.upper[1], 7))
    P = np.stack([z.ravel(), beta.ravel(), np.zeros(z.size)], axis=1)
    ref = on_backend("numpy", lambda: indices.local_indices(model, P))
    got = on_backend("numba", lambda: indices.local_indices(model, P))
    E = np.asarray(got.E)
    ok = np.isfinite(got.lfni)
    ties = [(E[k] == got.lfni[k]).sum() > 1 for k in np.flatnonzero(ok)]
    assert sum(ties) >= 5
    np.testing.assert_array_equal(got.argmin, ref.argmin)
    first = np.argmax(E == np.asarray(got.lfni)[:, None], axis=1)
    np.testing.assert_array_equal(np.asarray(got.argmin)[ok], first[ok])


# ---------------------------------------------------------------- NaN gains: +inf, argmin -1, not "singular"


def _fused_call(model, P, tool, lo=None):
    """distance_indices_T and zbg_indices_T of model B's legs at poses P (N, 3) with ``tool`` (3,) and the
    strokes' lower ends ``lo`` (m,) passed to the kernels as they are (the model refuses a NaN tool and
    q_min <= 0): (E, E_dir, lfni, argmin, code) of each."""
    subsets = indices.counterpart_subsets(model.m, model.n)
    tables = kernel_tables(model.theta, subsets)
    A, B = np.ascontiguousarray(model.platform_points), np.ascontiguousarray(model.base_points)
    lo = np.ascontiguousarray(model.strokes[:, 0] if lo is None else lo, float)
    hi = np.ascontiguousarray(model.strokes[:, 1])
    none = np.full(model.m, -3.0)  # no cone limit
    pT = np.ascontiguousarray(P.T)
    zr, zw = model.parameterisation.structural_zeros
    r, R, J_r, J_w = model.parameterisation.frames_T(pT)
    frames = klfni.distance_indices_T(*readonly(r, R, J_r, J_w, A, B, tool, np.asarray(zr, bool), np.asarray(zw, bool),
                                                lo, hi, none, none, *tables, 1e-10))
    N, s = P.shape[0], len(subsets)
    out = (np.empty((N, s)), np.empty((N, s, 3)), np.empty(N), np.empty(N, np.intp), np.empty(N, np.int8))
    kzbg.zbg_indices_T(pT[0], pT[1], pT[1], pT[2], pT[2], False, A[None], B[None], tool, lo, hi, none, none, *tables,
                       1e-10, *out)
    return frames, out


def test_nan_gains_give_inf_and_no_minimiser_but_no_singular_bit():
    """A NaN tool makes every regular subset's E(S) NaN (J_t = J_r + (J_w e_j) x R tool): the reference
    counts NaN as +inf in the minimum (LFNI +inf, argmin -1, ``indices.min_and_argmin``) but sets the
    'every subset singular' bit only where every E(S) is +inf (isinf(E).all()), so the code is 0 at a
    pose within its strokes. Both fused kernels, against the NumPy reference's rules applied to the
    kernels' own E (NaN where regular, +inf where singular)."""
    model = load_model("B")
    P = _poses(model, 40, seed=4, spread=0.5)
    P = P[np.asarray(on_backend("numpy", lambda: indices.local_indices(model, P)).reason_code) == 0]
    assert len(P) >= 15
    for E, E_dir, lfni, argmin, code in _fused_call(model, P, np.array([np.nan, 0.0, 0.2])):
        assert np.isnan(E).all() and np.isnan(E_dir).all()
        np.testing.assert_array_equal(code, 0)
        assert np.isinf(lfni).all() and (np.asarray(argmin) == -1).all()
    for E, E_dir, lfni, argmin, code in _fused_call(model, P, np.array([0.01, 0.0, 0.2])):  # the same call, finite
        ref = on_backend("numpy", lambda: indices.local_indices(model.replace(tool=[0.01, 0.0, 0.2]), P))
        np.testing.assert_array_equal(code, ref.reason_code)
        np.testing.assert_array_equal(argmin, ref.argmin)
        np.testing.assert_allclose(lfni, ref.lfni, rtol=1e-12)


def test_streaming_worst_best_keeps_no_ties_while_nothing_is_reachable():
    """An unreachable grid (every LFNI +inf) streamed plane by plane: no ties, best +inf, and the
    accumulator's memory stays within a small multiple of StreamingWorstBest.bytes (measured 2.25x:
    the per-plane temporaries); storing every +inf window as a tie would take 16 bytes per window
    (1.5 MB here, 20x the estimate)."""
    from conftest import tracemalloc_peak

    values = np.full((40, 50, 50), np.inf)
    result = {}

    def run():
        acc = kgfni.StreamingWorstBest(values.shape, (2, 2, 2), tie_atol=0.0)
        acc.push(values)
        result["out"] = acc.result()

    run()  # the first call loads the compiled sliding max (numba's own allocations are not the accumulator's)
    peak = tracemalloc_peak(run)
    best, ties, _ = result["out"]
    assert best == np.inf and ties.shape == (0, 3)
    assert peak < 4 * kgfni.StreamingWorstBest.bytes(values.shape, (2, 2, 2))


def test_a_leg_of_length_zero_is_out_of_stroke_even_from_q_min_zero():
    """The kernels' stroke test is q_min <= q <= q_max and q > 0 (a leg of length 0 has no direction):
    with q_min = 0 passed to the kernels directly, leg 1 of length exactly 0 still sets the stroke bit
    (code 1: the other three legs are regular) and LFNI is +inf, on both fused kernels, while a pose
    where that leg is short but not 0 is reachable (q_min = 0 is in effect)."""
    model = _degenerate_b()
    P = np.array([[0.7, 0.0, 0.0], [0.7, 0.05, -0.03]])
    lo = np.array([0.0] + list(model.strokes[1:, 0]))
    q = on_backend("numpy", lambda: kinematics.kinematic_state_T(model, P.T.copy()))["q"]
    assert q[0, 0] == 0.0 and 0.0 < q[0, 1] < model.strokes[0, 0]  # pose 2: reachable only from q_min = 0
    for E, E_dir, lfni, argmin, code in _fused_call(model, P, np.asarray(model.tool, float), lo):
        assert code[0] == 1 and lfni[0] == np.inf and argmin[0] == -1
        assert code[1] == 0 and np.isfinite(lfni[1]) and argmin[1] >= 0
