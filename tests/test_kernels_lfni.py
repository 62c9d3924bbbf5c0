"""The compiled LFNI / GFNI kernels (issue 12) against the NumPy reference path.

Bit for bit where the kernels repeat the reference's operations (kinematic state of distance legs,
E(S) and EX/EY/EZ for n <= 3); 1e-10 relative for n >= 4 (Gauss-Jordan against LAPACK) and
1e-14 for the lean value-only LFNI; GFNI windows and ties identical. Grids are small: the suite
pays numba's compile once (its on-disk cache afterwards).
"""

import json

import numpy as np
import pytest

import redkin
from redkin.analysis import fused as analysis_fused, indices, kinematics, workspace
from redkin.cli import main
from redkin.kernels import backend, set_backend, set_threads
from redkin.kernels.gfni import StreamingWorstBest
from redkin.kernels.tables import kernel_tables

pytest.importorskip("numba")


@pytest.fixture(autouse=True)
def _restore_backend():
    yield
    set_backend(None)
    set_threads(None)


def both(fn):
    """fn() under the NumPy reference, then under the compiled kernels."""
    out = []
    for name in ("numpy", "numba"):
        set_backend(name)
        out.append(fn())
    set_backend(None)
    return out


def poses_with_failures(model, rng, count=400):
    """Poses of the box and beyond it (stroke violations), the nominal pose repeated."""
    ws = model.workspace
    span = np.asarray(ws.upper) - np.asarray(ws.lower)
    P = rng.uniform(np.asarray(ws.lower) - 0.3 * span, np.asarray(ws.upper) + 0.3 * span, size=(count, model.n))
    P[:5] = model.nominal_pose()
    return P


def equal(a, b):
    """Bit for bit: equal values, NaN at the same places, the same sign of zero (a NaN's sign is no value)."""
    number = ~np.isnan(a)
    return np.array_equal(a, b, equal_nan=True) and np.array_equal(np.signbit(a[number]), np.signbit(b[number]))


@pytest.mark.parametrize("name", ["A", "B", "4-RPR"])
def test_distance_state_bit_for_bit(name, rng):
    model = redkin.load_model(name)
    pT = poses_with_failures(model, rng).T.copy()
    pT[:, 7] = np.nan  # a NaN pose (the _T kernels take it; the public API refuses it)
    ref, new = both(lambda: kinematics.kinematic_state_T(model, pT))
    for key in ("a", "q", "w", "J_b", "t", "tcp", "J_t"):
        assert equal(ref[key], new[key]), key


def test_distance_state_per_sample_geometry(A, rng):
    """Design studies pass per-sample joint centres (m, 3, N)."""
    pT = poses_with_failures(A, rng, 50).T.copy()
    Bs = A.base_points[..., None] * rng.uniform(0.8, 1.2, size=(1, 1, 50))
    ref, new = both(lambda: kinematics.kinematic_state_T(A, pT, B=Bs))
    assert equal(ref["J_b"], new["J_b"]) and equal(ref["q"], new["q"])


def singular_cases(J_b):
    """Poses 0-3 made singular or undefined: legs 1 and 2 equal, leg 2 zero, the last leg NaN, an inf entry."""
    J_b = J_b.copy()
    J_b[1, :, 0] = J_b[0, :, 0]
    J_b[1, :, 1] = 0.0
    J_b[-1, :, 2] = np.nan
    J_b[0, 1, 3] = np.inf
    return J_b


def with_leg(subsets, leg):
    return np.array([leg in S for S in subsets])


@pytest.mark.parametrize("name", ["A", "B", "4-RRR", "3-PRS-UPS", "xy-3RR"])
def test_counterpart_errors_n3_bit_for_bit(name, rng):
    model = redkin.load_model(name)
    set_backend("numpy")
    st = kinematics.kinematic_state_T(model, poses_with_failures(model, rng).T.copy())
    st = {"J_b": singular_cases(st["J_b"]), "J_t": st["J_t"]}
    subsets = indices.counterpart_subsets(model.m, model.n)
    (E0, D0), (E1, D1) = both(lambda: indices.counterpart_errors_T(st, model.theta, subsets))
    assert equal(E0, E1) and equal(D0, D1)
    assert np.isinf(E1[0, 0]) and np.isinf(E1[with_leg(subsets, model.m - 1), 2]).all()  # equal rows; the NaN leg
    # a weighted Theta takes the other branch of the kernel
    theta = np.linspace(0.5, 2.0, model.m)
    (E0, D0), (E1, D1) = both(lambda: indices.counterpart_errors_T(st, theta, subsets))
    assert equal(E0, E1) and equal(D0, D1)


@pytest.mark.parametrize("name", ["6-UPS", "6-UPS+2", "xy-2RR"])
def test_counterpart_errors_general_n(name, rng):
    """n = 6: Gauss-Jordan against LAPACK (1e-10 relative); n = 2: the adjugate, bit for bit."""
    model = redkin.load_model(name)
    set_backend("numpy")
    st = kinematics.kinematic_state_T(model, poses_with_failures(model, rng, 300).T.copy())
    st = {"J_b": singular_cases(st["J_b"]), "J_t": st["J_t"]}
    subsets = indices.counterpart_subsets(model.m, model.n)
    (E0, D0), (E1, D1) = both(lambda: indices.counterpart_errors_T(st, model.theta, subsets))
    assert np.array_equal(np.isinf(E0), np.isinf(E1)) and np.isinf(E1[with_leg(subsets, model.m - 1), 2]).all()
    if model.n <= 3:
        assert equal(E0, E1) and equal(D0, D1)
    ok = np.isfinite(E0)
    np.testing.assert_allclose(E1[ok], E0[ok], rtol=1e-10)
    np.testing.assert_allclose(D1[np.broadcast_to(ok[:, None], D1.shape)],
                               D0[np.broadcast_to(ok[:, None], D0.shape)], rtol=1e-10, atol=1e-300)


@pytest.mark.parametrize("name", ["A", "B", "4-RPR", "6-UPS", "4-RRR", "3-PRS-UPS"])
def test_local_indices_both_backends(name, rng):
    model = redkin.load_model(name)
    P = poses_with_failures(model, rng, 300).reshape(20, 15, model.n)
    ref, new = both(lambda: indices.local_indices(model, P))
    assert np.array_equal(ref.reason_code, new.reason_code) and np.array_equal(ref.argmin, new.argmin)
    assert np.array_equal(np.isinf(ref.lfni), np.isinf(new.lfni))
    if model.n == 3:  # A, B: the fused kernel (kernels.lfni.distance_indices_T); the chain models: E kernels
        assert equal(ref.E, new.E) and equal(ref.E_dir, new.E_dir) and equal(ref.lfni, new.lfni)
    ok = np.isfinite(ref.lfni)
    np.testing.assert_allclose(new.lfni[ok], ref.lfni[ok], rtol=1e-12, atol=0)


@pytest.mark.parametrize("name", ["A", "B", "6-UPS", "4-RRR", "3-PRS-UPS"])
@pytest.mark.parametrize("weighted", [False, True])
def test_value_only_lfni(name, weighted, rng):
    """The value-only kernels: exact (bit for bit for n = 3, 1e-12 for n = 6) and lean (min of E^2,
    one root: 1e-14) against the reference's min_S E(S)."""
    model = redkin.load_model(name)
    set_backend("numpy")
    st = kinematics.kinematic_state_T(model, poses_with_failures(model, rng).T.copy())
    J_b = singular_cases(st["J_b"])
    subsets = indices.counterpart_subsets(model.m, model.n)
    theta = np.linspace(0.5, 2.0, model.m) if weighted else model.theta
    ref, new = both(lambda: indices.lfni_value_T(J_b, st["J_t"], theta, subsets))
    set_backend("numba")
    lean = indices.lfni_value_T(J_b, st["J_t"], theta, subsets, lean=True)
    assert np.isfinite(ref).mean() > 0.5
    for value, rtol in ((new, 0 if model.n == 3 else 1e-12), (lean, 1e-14 if model.n == 3 else 1e-12)):
        assert np.array_equal(np.isinf(ref), np.isinf(value))
        ok = np.isfinite(ref)
        np.testing.assert_allclose(value[ok], ref[ok], rtol=rtol, atol=0)


@pytest.mark.parametrize("name", ["A", "B", "6-UPS", "4-RRR", "3-PRS-UPS"])
def test_lfni_values_with_reachability(name, rng):
    """The map the streamed GFNI uses: +inf at the same (unreachable) poses, the values bit for bit
    (n = 3: the fused kernel for A and B; the state and value kernels for the chain model) or 1e-12 (n = 6);
    the lean fused form within 1e-14."""
    model = redkin.load_model(name)
    pT = poses_with_failures(model, rng).T.copy()
    ref, new = both(lambda: workspace.lfni_values_T(model, pT))
    assert np.array_equal(np.isinf(ref), np.isinf(new)) and np.isfinite(ref).any()
    assert np.isinf(ref).any() or name not in ("A", "B")  # the paper's models leave their strokes here
    ok = np.isfinite(ref)
    np.testing.assert_allclose(new[ok], ref[ok], rtol=0 if model.n == 3 else 1e-12, atol=0)
    if model.is_explicit_distance and model.n == 3:
        lean = workspace.distance_lfni_values_T(model, pT, model.platform_points[None], model.base_points[None],
                                                kernel_tables(model.theta, indices.counterpart_subsets(4, 3)), lean=True)[0]
        assert np.array_equal(np.isinf(ref), np.isinf(lean))
        np.testing.assert_allclose(lean[ok], ref[ok], rtol=1e-14, atol=0)


@pytest.mark.parametrize("name", ["A", "B"])
def test_grid_kernel_bit_for_bit(name):
    """lfni_grid_T takes the grid axes (the trig of the axes only, no pose array): the reference's map
    of the meshgrid bit for bit, on a box reaching past the strokes."""
    model = redkin.load_model(name)
    lo, hi = np.asarray(model.workspace.lower), np.asarray(model.workspace.upper)
    span = hi - lo
    axes = tuple(np.linspace(a - 0.25 * s, b + 0.25 * s, k) for a, b, s, k in zip(lo, hi, span, (9, 11, 8)))
    pts = np.stack(np.meshgrid(*axes, indexing="ij"), axis=0).reshape(3, -1)
    set_backend("numpy")
    ref = workspace.lfni_values_T(model, pts)
    set_backend("numba")
    new = workspace.lfni_grid_T(model, axes)
    assert np.isinf(ref).any() and np.isfinite(ref).sum() > 20
    assert equal(ref, new)


@pytest.mark.parametrize("name", ["A", "B"])
def test_frames_array_kernels_still_equal(name, rng, monkeypatch):
    """The kernels that take pose-last frames (models whose frames the kernels do not compute) give the
    fused ones' numbers: the same operations, bit for bit."""
    model = redkin.load_model(name)
    P = poses_with_failures(model, rng, 200)
    set_backend("numba")
    fused_out = indices.local_indices(model, P), workspace.lfni_values_T(model, P.T.copy())
    monkeypatch.setattr(analysis_fused, "fused_frames", lambda m: False)
    frames = indices.local_indices(model, P), workspace.lfni_values_T(model, P.T.copy())
    for key in ("E", "E_dir", "lfni", "argmin", "reason_code"):
        assert equal(getattr(fused_out[0], key), getattr(frames[0], key)), key
    assert equal(fused_out[1], frames[1]) and np.isinf(fused_out[1]).any()


def reference_worst_best(values, w):
    """Worst-best by brute force over every window position (independent of the sliding maxima)."""
    values = np.where(np.isnan(values), np.inf, values)
    shape = tuple(k - v + 1 for k, v in zip(values.shape, w))
    W = np.empty(shape)
    for idx in np.ndindex(*shape):
        W[idx] = values[tuple(slice(i, i + v) for i, v in zip(idx, w))].max()
    return W


@pytest.mark.parametrize("shape,w", [((9, 5, 4), (3, 2, 2)), ((7, 6), (1, 3)), ((6, 4, 3), (6, 1, 3)), ((10,), (4,)),
                                     ((8, 3, 3), (5, 3, 1))])
def test_streaming_worst_best_exact_with_ties(shape, w, rng):
    """Integer-valued maps (many exact ties) with unreachable samples, fed in slabs of every size."""
    values = rng.integers(0, 4, size=shape).astype(float)
    values[rng.random(shape) < 0.15] = np.inf
    values[tuple(0 for _ in shape)] = np.nan
    W = reference_worst_best(values, w)
    best = W.min()
    for rows in (1, 2, shape[0]):
        acc = StreamingWorstBest(shape, w, workspace.TIE_ATOL, keep_windows=True)
        for i in range(0, shape[0], rows):
            acc.push(values[i:i + rows])
        value, ties, windows = acc.result()
        assert value == best and np.array_equal(windows, W)
        assert np.array_equal(ties, np.argwhere(W <= best + workspace.TIE_ATOL) if np.isfinite(best) else np.zeros((0, len(shape))))


@pytest.mark.parametrize("shape,w", [((23, 17, 9), (5, 7, 1)), ((12, 30), (12, 4)), ((40, 3, 5), (1, 3, 2)),
                                     ((6, 7, 8), (6, 7, 8)), ((31,), (6,))])
def test_van_herk_sliding_max_is_the_direct_scan(shape, w, rng):
    """gfni_compiled.sliding_max (blocks of w: prefix and suffix maxima) against brute force, with
    NaN, +inf, windows of 1 and of the whole axis, lengths not a multiple of w."""
    from redkin.kernels.gfni_compiled import sliding_max, window_max_3d

    values = rng.normal(size=shape)
    values[rng.random(shape) < 0.1] = np.inf
    values[rng.random(shape) < 0.05] = np.nan
    W = reference_worst_best(values, w)
    assert equal(sliding_max(values, w), W)
    if len(shape) == 3:
        assert equal(window_max_3d(values, *w), W)


@pytest.mark.parametrize("name", ["A", "B", "4-RRR"])
def test_gfni_streaming_equals_map(name, monkeypatch):
    """Streamed in slabs of one plane (tiny chunks) on both backends: value, windows and ties identical
    to the in-memory GFNI."""
    model = redkin.load_model(name)
    set_backend("numpy")
    ref, wmap = workspace.gfni(model)
    assert len(ref.ties) >= 2  # the models' symmetric ties
    for name_, chunk in (("numpy", None), ("numba", None), ("numpy", 50), ("numba", 50)):  # one slab; slabs of a plane
        set_backend(name_)
        if chunk:
            monkeypatch.setattr(workspace, "STREAM_CHUNK", chunk)
        s = workspace.gfni_streaming(model)
        assert np.array_equal(s.result.ties, ref.ties) and np.array_equal(s.result.lower, ref.lower)
        assert s.reachable == int(np.count_nonzero(wmap.reachable))
        assert s.result.value == ref.value and np.array_equal(s.result.window_values, ref.window_values)


def test_design_gfni_values_both_backends():
    from redkin.design import LAMBDA0, LAMBDA_PAPER, DesignProblem

    prob = DesignProblem()
    lams = np.vstack([LAMBDA0, LAMBDA_PAPER, np.random.default_rng(3).uniform(prob.lower, prob.upper, (6, 4))])
    ref, new = both(lambda: prob.gfni_values(lams))
    assert np.array_equal(ref, new) and np.isfinite(ref).sum() >= 2


def test_environment_selects_numpy(monkeypatch, A):
    """REDKIN_BACKEND=numpy keeps every kernel out: a kernel that raises is never called."""
    from redkin.kernels import lfni as K
    from redkin.kernels import lfni_zbg

    def broken(*args):
        raise AssertionError("compiled kernel called")

    for name in ("counterpart_errors_n3_T", "distance_state_T", "distance_indices_T"):
        monkeypatch.setattr(K, name, broken)
    monkeypatch.setattr(lfni_zbg, "zbg_indices_T", broken)
    monkeypatch.setenv("REDKIN_BACKEND", "numpy")
    set_backend(None)
    assert not backend.compiled()
    indices.local_indices(A, A.nominal_pose())
    monkeypatch.setenv("REDKIN_BACKEND", "numba")
    assert backend.compiled()
    with pytest.raises(AssertionError, match="compiled kernel called"):
        indices.local_indices(A, A.nominal_pose())


def test_cli_threads_and_backend(capsys):
    code = main(["--threads", "1", "--backend", "numpy", "gfni", "A", "--json"])
    out = capsys.readouterr().out
    assert code == 0 and json.loads(out)["gfni"] == pytest.approx(1.8487247458746239, rel=1e-12)
    assert backend.threads() == 1 and backend.backend() == "numpy"
    code = main(["--backend", "numba", "gfni", "A", "--json"])
    assert code == 0 and json.loads(capsys.readouterr().out)["gfni"] == pytest.approx(1.8487247458746239, rel=1e-12)


@pytest.mark.parametrize("argv,field", [(["--threads", "0", "gfni", "A"], "--threads"),
                                        (["--threads", "two", "gfni", "A"], "--threads"),
                                        (["--backend", "fortran", "gfni", "A"], "--backend")])
def test_cli_bad_values_one_line(argv, field, capsys):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    err = capsys.readouterr().err.strip().splitlines()
    assert exc.value.code == 2 and field in err[-1]


def test_bad_environment_one_line(monkeypatch, capsys):
    monkeypatch.setenv("REDKIN_THREADS", "-3")
    assert main(["gfni", "A"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "REDKIN_THREADS" in err[0]


def test_vectorised_blocks(rng):
    """The z-beta-gamma kernels (kernels.lfni_zbg) work on blocks of BLOCK poses, several per parallel
    task: a block with no reachable pose is skipped, one reachable pose among unreachable ones is kept,
    the last block and task are partial, and the designs of one call do not leak into each other. Value (exact and lean), several
    designs and the full output against the reference."""
    from redkin.kernels.lfni_zbg import BLOCK

    model = redkin.load_model("B")
    ws = model.workspace
    inside = rng.uniform(ws.lower, ws.upper, size=(400, 3))
    set_backend("numpy")
    inside = inside[np.isfinite(workspace.lfni_values_T(model, inside.T.copy()))][:42]
    P = np.tile(np.asarray(ws.upper) + [0.5, 0.0, 0.0], (21 * BLOCK + 5, 1))  # beyond the strokes; tasks of 2 blocks
    P[2 * BLOCK - 1] = inside[0]  # the last pose of the second block
    P[2 * BLOCK:2 * BLOCK + 40] = inside[1:41]  # a mixed block
    P[-1] = inside[41]  # the partial last block (and task)
    pT = P.T.copy()
    tables = kernel_tables(model.theta, indices.counterpart_subsets(4, 3))
    far = model.base_points + [0.0, 0.0, -5.0]  # a design no pose reaches
    A = np.stack([model.platform_points] * 3)
    B = np.stack([model.base_points, far, model.base_points])
    ref_full, new_full = both(lambda: indices.local_indices(model, P))
    ref, new = both(lambda: workspace.lfni_values_T(model, pT))
    set_backend("numba")
    designs = workspace.distance_lfni_values_T(model, pT, A, B, tables)
    lean = workspace.distance_lfni_values_T(model, pT, A, B, tables, lean=True)
    assert np.isfinite(ref).sum() == 42 and equal(ref, new)
    assert equal(designs[0], ref) and equal(designs[2], ref) and np.isinf(designs[1]).all()
    assert np.array_equal(np.isinf(lean), np.isinf(designs))
    np.testing.assert_allclose(lean[0][np.isfinite(ref)], ref[np.isfinite(ref)], rtol=1e-14, atol=0)
    for key in ("E", "E_dir", "lfni", "argmin", "reason_code"):
        assert equal(getattr(ref_full, key), getattr(new_full, key)), key


def test_in_kernel_trig_is_numpys(rng):
    """The vectorised kernels take the cos and sin of pose angles themselves (libm): the outputs equal
    the NumPy path's (np.cos, np.sin) bit for bit over whole turns of beta and gamma, not only the box."""
    model = redkin.load_model("B")
    P = rng.uniform([0.4, -np.pi, -np.pi], [0.9, np.pi, np.pi], size=(4000, 3))
    P[:400, 1:] = rng.uniform(-1e-3, 1e-3, size=(400, 2))  # small angles: sin x ~ x, cos x ~ 1
    ref_full, new_full = both(lambda: indices.local_indices(model, P))
    ref, new = both(lambda: workspace.lfni_values_T(model, P.T.copy()))
    assert equal(ref, new) and np.isfinite(ref).sum() > 100
    for key in ("E", "E_dir", "lfni", "argmin", "reason_code"):
        assert equal(getattr(ref_full, key), getattr(new_full, key)), key


def test_vectorised_cone_limits(rng):
    """Passive-joint cone limits in the vectorised kernels (the paper's models have none): a base and a
    platform limit that cut the box, value and full output against the reference."""
    import dataclasses

    B = redkin.load_model("B")
    limited = B.replace(legs=tuple(dataclasses.replace(leg, base_cone_max=0.6, platform_cone_max=0.8 + 0.1 * i)
                                   for i, leg in enumerate(B.distance_legs)))
    P = poses_with_failures(limited, rng, 600)
    ref_full, new_full = both(lambda: indices.local_indices(limited, P))
    ref, new = both(lambda: workspace.lfni_values_T(limited, P.T.copy()))
    assert np.any(ref_full.reason_code & 4) and np.isfinite(ref).sum() > 20
    assert equal(ref, new)
    for key in ("E", "E_dir", "lfni", "argmin", "reason_code"):
        assert equal(getattr(ref_full, key), getattr(new_full, key)), key


SIGNATURES = r"""
import json, numpy as np
from redkin import load_model
from redkin.design import DesignProblem
from redkin.analysis.indices import local_indices
from redkin.kernels import fk, lfni_zbg, set_backend
from redkin.analysis.forward import forward_kinematics
from redkin.analysis.kinematics import inverse_kinematics
from redkin.analysis.monte_carlo import simulate_workspace
from redkin.analysis.workspace import PoseGrid, lfni_grid_T
set_backend("numba")
B = load_model("B")
P = np.random.default_rng(0).uniform(B.workspace.lower, B.workspace.upper, size=(300, 3))
local_indices(B, P), local_indices(B, np.ascontiguousarray(P))  # the model's read-only geometry, the user's poses
lfni_grid_T(B, PoseGrid(B.workspace.lower, B.workspace.upper, [0.05] * 3).axes)
problem = DesignProblem()
problem.lfni_maps(problem.lambda0[None].copy())  # a design's own (writable) geometry
q = inverse_kinematics(B, P[:50])[0][:, 1:]
forward_kinematics(B, q, legs=(1, 2, 3), start=P[:50])
simulate_workspace(B, B.windows["paper"], n_poses=20, n_draws=3, seed=0)
kernels = {"_zbg_lfni_exact": lfni_zbg._zbg_lfni_exact, "_zbg_indices": lfni_zbg._zbg_indices,
           "newton_distance": fk.newton_distance, "perturbed_solves": fk.perturbed_solves}
print(json.dumps({k: [str(s) for s in f.signatures] for k, f in kernels.items()}))
"""


def test_one_compiled_signature_per_kernel_whatever_the_caller():
    """The model's read-only arrays, a design's and a user's writable ones reach each kernel as the same
    argument types (backend.readonly): one compile each, not one per caller (a fresh process: its
    signatures are the ones these calls needed)."""
    import subprocess
    import sys

    out = subprocess.run([sys.executable, "-c", SIGNATURES], capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-3000:]
    seen = json.loads(out.stdout.strip().splitlines()[-1])
    for name, signatures in seen.items():
        assert len(signatures) <= 1, (name, signatures)
    assert seen["_zbg_lfni_exact"] and seen["_zbg_indices"] and seen["newton_distance"]
